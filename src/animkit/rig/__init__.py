"""Rigs and forward kinematics: :class:`Skeleton` (static), poses as plain arrays, :func:`forward_kinematics`,
and :class:`Motion` (a skeleton with sampled frames of poses, e.g. a BVH take).

See :mod:`animkit.rig.skeleton` for the model, :mod:`animkit.rig.dofs` for its degree-of-freedom view,
:mod:`animkit.rig.fk` for the transform formula and :mod:`animkit.rig.angles` for its inverse
(:func:`joint_angles_from_local`, with the one continuity rule).  ``numba_available`` is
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
    parent_from_bone_transforms,
    point_jacobian,
)
from .motion import Motion
from .skeleton import JOINT_KINDS, Skeleton, lecture_axes

__all__ = [
    "JOINT_KINDS",
    "BindPose",
    "DofModel",
    "FKResult",
    "Motion",
    "Skeleton",
    "bind_pose",
    "chain_transforms",
    "forward_kinematics",
    "joint_angles_from_local",
    "joint_rotations",
    "lecture_axes",
    "numba_available",
    "parent_from_bone_transforms",
    "point_jacobian",
]
