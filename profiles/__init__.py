"""Material and machine profiles: the TOML files sfs-cam ships (in this folder), what they
are (:mod:`profiles.spec`), how they are found and checked (:mod:`profiles.load`) and
written back (:mod:`profiles.toml_text`)."""

from pathlib import Path

from sfs_base.errors import ProfileError

from .load import list_profiles, load_machine, load_material, load_profile, profile_dirs, user_profile_dir
from .spec import (
    ROTATIONS,
    Fastener,
    MachineProfile,
    MaterialProfile,
    Operation,
    Perforation,
    SheetStock,
    rotation_angles,
    spec,
)
from .toml_text import profile_toml

__all__ = ["SHIPPED", "ProfileError", "Fastener", "Operation", "Perforation", "SheetStock", "MaterialProfile",
           "MachineProfile", "ROTATIONS", "rotation_angles", "spec", "load_profile", "load_material", "load_machine",
           "profile_dirs", "list_profiles", "user_profile_dir", "profile_toml"]

#: the folder of the shipped profiles
SHIPPED = Path(__file__).resolve().parent
