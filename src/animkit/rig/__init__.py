"""Rigs and forward kinematics: :class:`Skeleton` (static), poses as plain arrays, :func:`forward_kinematics`,
and :class:`Motion` (a skeleton with sampled frames of poses, e.g. a BVH take).

See :mod:`animkit.rig.skeleton` for the model, :mod:`animkit.rig.dofs` for its degree-of-freedom view,
:mod:`animkit.rig.fk` for the transform formula, :mod:`animkit.rig.angles` for its inverse
(:func:`joint_angles_from_local`, with the one continuity rule) and :mod:`animkit.rig.units` for lengths and axes
(scale a rig and its motion, Y-up <-> Z-up, metres per file unit).  ``numba_available`` is
:func:`animkit.backend.numba_available` (kept here because it has been public); :mod:`animkit.rig.kernels` holds
the compiled building blocks.
"""

from ..backend import numba_available
from .angles import joint_angles_from_local, joint_rotations
from .dofs import DofModel
from .fk import (
    BindPose,
    FKResult,
    bind_pose,
    chain_transforms,
    forward_kinematics,
    local_from_bone_last,
    parent_from_bone_transforms,
    point_jacobian,
)
from .motion import Motion, frame_times
from .skeleton import JOINT_KINDS, Skeleton, lecture_axes
from .units import (
    change_up_axis,
    meters_per_unit,
    rest_height,
    rotate_motion,
    rotate_skeleton,
    scale_motion,
    scale_skeleton,
    up_axis_rotation,
)

__all__ = [
    "JOINT_KINDS",
    "BindPose",
    "DofModel",
    "FKResult",
    "Motion",
    "Skeleton",
    "bind_pose",
    "chain_transforms",
    "change_up_axis",
    "forward_kinematics",
    "frame_times",
    "joint_angles_from_local",
    "joint_rotations",
    "lecture_axes",
    "local_from_bone_last",
    "meters_per_unit",
    "numba_available",
    "parent_from_bone_transforms",
    "point_jacobian",
    "rest_height",
    "rotate_motion",
    "rotate_skeleton",
    "scale_motion",
    "scale_skeleton",
    "up_axis_rotation",
]
