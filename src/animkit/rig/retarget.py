"""Mocap retargeting: play a :class:`~animkit.rig.motion.Motion` on another skeleton.

The method is the simple one the lecture's motion-capture slide implies: joints are matched by name (or by a
``joint_map``), each matched joint gets the source joint's *local rotation relative to its rest pose*, expressed
in the parent frame, and the root translation is scaled by the ratio of leg lengths.  It assumes both skeletons
share a rest-pose convention (e.g. two T-posed BVH skeletons, or a lecture rig built to match); it does not
correct for different rest orientations or bone directions.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from numpy.typing import NDArray

from ..errors import InvalidInputError
from .angles import joint_angles_from_local, joint_rotations
from .fk import bind_pose
from .motion import Motion
from .skeleton import Skeleton

__all__ = ["leg_length", "retarget"]

Array = NDArray[np.float64]


def leg_length(skeleton: Skeleton, up_axis: int = 1) -> float:
    """Height of the first root above the lowest bone tip or joint in the bind pose, along ``up_axis``.

    For a standing character that is the hip height (CMU: about 17 units).  Returns the largest joint-to-root
    distance instead when the root is not above anything (e.g. a rig that hangs down or lies flat).
    """
    if skeleton.n_bones == 0:
        raise InvalidInputError("skeleton has no joints")
    b = bind_pose(skeleton).local_from_bind
    pos = b[:, :3, 3]
    tips = np.einsum("jik,jk->ji", b[:, :3, :3], np.asarray(skeleton.extents)) + pos
    pts = np.concatenate([pos, tips])
    root = pos[skeleton.roots[0]]
    h = float(root[up_axis] - pts[:, up_axis].min())
    if h > 1e-9:
        return h
    return float(np.linalg.norm(pts - root, axis=-1).max())


def retarget(
    motion: Motion,
    target: Skeleton,
    joint_map: Mapping[str, str] | None = None,
    *,
    scale: float | None = None,
    up_axis: int = 1,
) -> Motion:
    """The motion on ``target``: copied local rotations, root translation scaled by leg length.

    Parameters
    ----------
    motion : Motion
        Source motion (e.g. from a BVH file).
    target : Skeleton
        Skeleton to drive.  Its ball / free joints take the full rotation (converted to their own Euler order
        and axes); hinges take the rotation's component about their axis (swing-twist); pistons and fixed joints
        stay at 0.
    joint_map : mapping of str to str, optional
        Source joint name -> target joint name.  Without it, joints with the same name match.  Target joints
        without a source keep the rest pose.
    scale : float, optional
        Root-translation scale; default ``leg_length(target) / leg_length(source)``.
    up_axis : int
        Up axis for :func:`leg_length` (1 = y, as in BVH / CMU).

    Returns
    -------
    Motion
        Same frame time; translations (scaled) only on target joints whose source had translations.

    Raises
    ------
    InvalidInputError
        No joint matched, or a name in ``joint_map`` is unknown.
    """
    src = motion.skeleton
    if joint_map is None:
        pairs = [(src.index(n), target.index(n)) for n in src.names if n in set(target.names)]
    else:
        pairs = [(src.index(a), target.index(b)) for a, b in joint_map.items()]
    if not pairs:
        raise InvalidInputError("no joint of the source motion matches a joint of the target skeleton "
                                "(pass joint_map={source_name: target_name})")
    if scale is None:
        scale = leg_length(target, up_axis) / leg_length(src, up_axis)
    F = motion.n_frames
    rot = np.zeros((F, target.n_bones, 3))
    # delta rotation of each matched source joint in its parent frame, after its rest: D = A R A^T
    src_r = joint_rotations(src, motion.rotations, joints=[sj for sj, _ in pairs])  # (F, k, 3, 3)
    a_src = np.asarray(src.axes)[[sj for sj, _ in pairs]]
    a_tgt = np.asarray(target.axes)[[tj for _, tj in pairs]]
    delta = a_src @ src_r @ np.swapaxes(a_src, -1, -2)
    local = np.swapaxes(a_tgt, -1, -2) @ delta @ a_tgt  # in each target joint's axes frame
    tjs = [tj for _, tj in pairs]
    rot[:, tjs] = joint_angles_from_local(target, local, frame="joint", joints=tjs)
    for sj, tj in pairs:
        same = (target.joint_kinds[tj] in ("ball", "free") and src.joint_kinds[sj] in ("ball", "free")
                and target.euler_orders[tj] == src.euler_orders[sj] and np.allclose(target.axes[tj], src.axes[sj]))
        if same:
            rot[:, tj] = motion.rotations[:, sj]  # exact copy, no Euler round trip
        elif target.joint_kinds[tj] not in ("ball", "free", "hinge"):
            rot[:, tj] = 0.0  # pistons and fixed joints stay at rest
    rot = np.where(target.dof_mask, rot, 0.0)
    trans: Array | None = None
    if motion.translations is not None:
        moving = [(sj, tj) for sj, tj in pairs if np.any(motion.translations[:, sj] != 0)]
        if moving:
            trans = np.zeros((F, target.n_bones, 3))
            for sj, tj in moving:
                trans[:, tj] = motion.translations[:, sj] * scale
    return Motion(target, rot, trans, motion.frame_time, motion.name)
