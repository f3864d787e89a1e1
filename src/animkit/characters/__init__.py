"""Built-in characters that ship with animkit (no download): the procedural humanoid the demo animates.

:func:`default_character` returns a :class:`Character` (rig + swept skin mesh + capsule weights); see
:mod:`animkit.characters.humanoid` for the rig's axes, limits and units.
"""

from .humanoid import (
    BONE_NAMES,
    LIMB_SIGNS,
    PONYTAIL,
    Character,
    default_character,
    humanoid_bones,
    humanoid_mesh,
    humanoid_rig_path,
    humanoid_skeleton,
    humanoid_springs,
)

__all__ = [
    "BONE_NAMES",
    "LIMB_SIGNS",
    "PONYTAIL",
    "Character",
    "default_character",
    "humanoid_bones",
    "humanoid_mesh",
    "humanoid_rig_path",
    "humanoid_skeleton",
    "humanoid_springs",
]
