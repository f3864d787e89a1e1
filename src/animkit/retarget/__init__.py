"""Retargeting: a motion recorded on one skeleton played on another (motion capture onto a character).

* :mod:`animkit.retarget.mapping` -- which target bone follows which source bone (:func:`map_bones`): names of
  the common conventions (CMU/BVH, Mixamo, Blender/Rigify, the built-in humanoid), structure as the fallback,
  user maps ``{target: source}`` on top.
* :mod:`animkit.retarget.solve` -- per-bone rest alignment and world-space transfer (:func:`plan_retarget`,
  :meth:`RetargetPlan.apply`, :func:`retarget`), root motion scaled by hip height, joint limits.
* :mod:`animkit.retarget.report` -- the quality report (bone directions, feet, clamps).

Files (BVH, glTF characters, JSON rigs, the built-in humanoid) are read and written by
:func:`animkit.io.retargeting.retarget_file`; the command line is ``animkit retarget``.  See ``docs/retarget.md``.
"""

from .mapping import BoneMapping, BonePair, BoneRoles, bone_roles, load_bone_map, map_bones, name_parts
from .report import BoneQuality, FootQuality, RetargetReport
from .solve import RetargetPlan, RetargetResult, hip_height, leg_length, plan_retarget, retarget

__all__ = [
    "BoneMapping",
    "BonePair",
    "BoneQuality",
    "BoneRoles",
    "FootQuality",
    "RetargetPlan",
    "RetargetReport",
    "RetargetResult",
    "bone_roles",
    "hip_height",
    "leg_length",
    "load_bone_map",
    "map_bones",
    "name_parts",
    "plan_retarget",
    "retarget",
]
