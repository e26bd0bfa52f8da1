"""Argument types shared by the subcommands."""

from __future__ import annotations

import argparse

__all__ = ["size", "positive", "unit", "tuck_width", "numbers"]


def size(text: str) -> tuple[float, float]:
    """``WxH`` in millimetres."""
    try:
        w, h = (float(x) for x in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected WxH in mm, got {text!r}") from None
    if w <= 0 or h <= 0:
        raise argparse.ArgumentTypeError("sizes must be positive")
    return w, h


def positive(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not v > 0:
        raise argparse.ArgumentTypeError("must be positive")
    return v


def unit(text: str) -> float:
    """A number in (0, 1]."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not 0 < v <= 1:
        raise argparse.ArgumentTypeError("must be in (0, 1]")
    return v


def tuck_width(text: str) -> float | str:
    """A tuck width in mm, or "force": widths from the member forces."""
    return "force" if text == "force" else positive(text)


def numbers(text: str) -> list[float]:
    """A comma-separated list of positive numbers, such as ``40,50,60``."""
    vals = [positive(x) for x in text.split(",") if x.strip()]
    if not vals:
        raise argparse.ArgumentTypeError(f"expected numbers separated by commas, got {text!r}")
    return vals
