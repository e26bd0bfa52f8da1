"""sfs.unfold — from a planar-faced surface to flat parts: patterns, tucks, parts and their files."""

from .parts import Fold, Label, Part, UnfoldOptions, default_tuck_width
from .unfolding import UnfoldReport, Unfolding, unfold

__all__ = ["Fold", "Label", "Part", "UnfoldOptions", "UnfoldReport", "Unfolding", "default_tuck_width", "unfold"]
