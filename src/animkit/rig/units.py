"""Lengths and axes of a rig and its motion: scale by a factor, rotate the world (e.g. Y-up to Z-up), guess metres.

Everything here returns new objects and keeps the skeleton a plain BVH-writable one where it was: a world rotation
re-expresses each root's own rotation and translation (children keep their local values), so forward kinematics
of the result is the rotated forward kinematics of the input, exactly.

Axis conventions: ``"y"`` up is BVH's and glTF's (characters usually face +Z); ``"z"`` up is Blender's and most
robotics tools' (characters face -Y).  :func:`up_axis_rotation` maps Y-up coordinates to Z-up ones by a rotation of
+90 degrees about X, ``(x, y, z) -> (x, -z, y)``, which is what Blender's glTF importer does; Z-up to Y-up is its
inverse.  Both frames are right-handed, so no axis is mirrored.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import InvalidInputError
from ..transforms import quat_from_matrix, quat_multiply
from .angles import joint_angles_from_local
from .fk import bind_pose, parent_from_bone_transforms
from .motion import Motion
from .skeleton import Skeleton

__all__ = [
    "CMU_METERS_PER_UNIT",
    "UP_AXES",
    "change_up_axis",
    "meters_per_unit",
    "rest_height",
    "rotate_motion",
    "rotate_skeleton",
    "scale_motion",
    "scale_skeleton",
    "up_axis_rotation",
]

Array = NDArray[np.float64]

UP_AXES = ("y", "z")
#: CMU's mocap FAQ: the ASF length unit is 1/0.45 inch, so metres = units * (1.0 / 0.45) * 2.54 / 100.
CMU_METERS_PER_UNIT = (1.0 / 0.45) * 2.54 / 100.0
# joints only the CMU BVH conversions (Bruce Hahne's Motionbuilder and 3dsMax releases) have together
_CMU_JOINTS = frozenset({"LHipJoint", "RHipJoint", "LThumb", "RThumb"})
# file units tried by meters_per_unit, and the height range of a standing human (metres) that decides
_UNITS = (("m", 1.0), ("cm", 0.01), ("mm", 0.001), ("inch", 0.0254), ("ft", 0.3048))
HUMAN_HEIGHT_RANGE = (1.0, 2.5)


def _ro(a: ArrayLike) -> Array:
    out = np.array(a, dtype=float, copy=True)
    out.setflags(write=False)
    return out


def _check_factor(factor: float) -> float:
    f = float(factor)
    if not np.isfinite(f) or f <= 0:
        raise InvalidInputError(f"scale factor must be a positive finite number, got {factor!r}")
    return f


def scale_skeleton(skeleton: Skeleton, factor: float) -> Skeleton:
    """The skeleton with every length multiplied by ``factor`` (> 0): offsets, extents, capsule radii and piston
    limits.  Angles, axes and rest rotations are unchanged."""
    f = _check_factor(factor)
    lower = np.array(skeleton.lower, dtype=float)
    upper = np.array(skeleton.upper, dtype=float)
    piston = np.array([k == "piston" for k in skeleton.joint_kinds], dtype=bool)
    lower[piston, 0] *= f
    upper[piston, 0] *= f
    return dataclasses.replace(skeleton, offsets=_ro(skeleton.offsets * f), extents=_ro(skeleton.extents * f),
                               radii=_ro(skeleton.radii * f), lower=_ro(lower), upper=_ro(upper))


def scale_motion(motion: Motion, factor: float) -> Motion:
    """The motion with every length multiplied by ``factor`` (> 0): its skeleton (:func:`scale_skeleton`), its
    translations and the slide of piston joints.  Joint positions from forward kinematics scale by ``factor``
    exactly (up to rounding)."""
    f = _check_factor(factor)
    rot = motion.rotations
    piston = [j for j, k in enumerate(motion.skeleton.joint_kinds) if k == "piston"]
    if piston:
        rot = rot.copy()
        rot[:, piston, 0] *= f
    tr = None if motion.translations is None else motion.translations * f
    return dataclasses.replace(motion, skeleton=scale_skeleton(motion.skeleton, f), rotations=rot, translations=tr)


def up_axis_rotation(src: str, dst: str) -> Array:
    """The rotation (3, 3) taking coordinates with ``src`` up to coordinates with ``dst`` up (``"y"`` or ``"z"``).

    ``"y"`` -> ``"z"`` is +90 degrees about X: ``(x, y, z) -> (x, -z, y)`` (up +Y goes to +Z, forward +Z to -Y);
    ``"z"`` -> ``"y"`` is its inverse; equal axes give the identity.
    """
    for name, v in (("src", src), ("dst", dst)):
        if v not in UP_AXES:
            raise InvalidInputError(f"{name} up axis must be one of {', '.join(UP_AXES)}, got {v!r}")
    y_to_z = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
    if src == dst:
        return np.eye(3)
    return y_to_z if (src, dst) == ("y", "z") else y_to_z.T


def _check_rotation(rotation: ArrayLike, shapes: tuple[tuple[int, ...], ...]) -> Array:
    m = np.asarray(rotation, dtype=float)
    if m.shape not in shapes:
        raise InvalidInputError(f"rotation must have shape {' or '.join(str(s) for s in shapes)}, got {m.shape}")
    if not np.isfinite(m).all() or not np.allclose(m @ np.swapaxes(m, -1, -2), np.eye(3), atol=1e-9) or \
            not np.allclose(np.linalg.det(m), 1.0, atol=1e-9):
        raise InvalidInputError("rotation must be a proper rotation matrix (orthonormal, determinant +1)")
    return m


def rotate_skeleton(skeleton: Skeleton, rotation: ArrayLike) -> Skeleton:
    """The skeleton standing in a rotated world: each root's offset becomes ``rotation @ offset`` and its rest
    rotation ``rotation @ R_rest``, so its rest pose is the input's rest pose turned by ``rotation`` (3, 3) about
    the origin, exactly.  Non-root joints, pose rows and every length are unchanged (the skeleton may no longer
    be a plain BVH one: its roots carry rest rotations)."""
    m = _check_rotation(rotation, ((3, 3),))
    if np.array_equal(m, np.eye(3)):
        return skeleton
    roots = list(skeleton.roots)
    off = np.array(skeleton.offsets, dtype=float)
    rest = np.array(skeleton.rest_rotations, dtype=float)
    off[roots] = off[roots] @ m.T
    rest[roots] = quat_multiply(quat_from_matrix(m), rest[roots])
    return dataclasses.replace(skeleton, offsets=_ro(off), rest_rotations=_ro(rest))


def rotate_motion(motion: Motion, rotation: ArrayLike, *, pivot: ArrayLike | None = None,
                  rest: bool = False) -> Motion:
    """The motion seen in a rotated world: every world position ``p`` becomes ``rotation @ (p - pivot) + pivot``.

    Parameters
    ----------
    motion : Motion
    rotation : array_like (3, 3) or (F, 3, 3)
        A proper rotation, the same for every frame or one per frame.
    pivot : array_like (3,), optional
        Fixed point of the rotation (default the origin).
    rest : bool
        Turn the rest pose too (``rotation`` (3, 3) only): the skeleton becomes :func:`rotate_skeleton`'s and
        the pose rows stay as they are (only the roots' translations turn), so the rest pose and every frame are
        the input's turned by ``rotation``.  What a retarget needs of a Z-up source, whose rest pose is compared
        with the target's; the default keeps the skeleton (a plain BVH stays BVH-writable).

    Returns
    -------
    Motion
        Same skeleton; each root's rotation becomes ``rotation @ R_root`` (as pose rows in the root's Euler order,
        continuous over frames: :func:`animkit.rig.joint_angles_from_local`) and its translation is moved so that
        the root's origin lands on the rotated point.  Non-root joints are unchanged.

    Raises
    ------
    InvalidInputError
        ``rotation`` is not a rotation, or a root that must turn has fewer than 3 rotational degrees of freedom
        (a hinge, piston or fixed root cannot hold an arbitrary world rotation; with ``rest=True`` any root can).
    """
    F = motion.n_frames
    m = _check_rotation(rotation, ((3, 3),) if rest else ((3, 3), (F, 3, 3)))
    c = np.zeros(3) if pivot is None else np.asarray(pivot, dtype=float).reshape(3)
    if np.array_equal(m, np.eye(3)) and pivot is None:
        return motion
    skel = motion.skeleton
    if rest:  # root position o + t -> m (o + t - c) + c with offset m o: t -> m t + c - m c
        roots_r = list(skel.roots)
        tr_r = np.zeros_like(motion.rotations) if motion.translations is None else \
            np.array(motion.translations, dtype=float)
        tr_r[:, roots_r] = tr_r[:, roots_r] @ m.T + (c - m @ c)
        return dataclasses.replace(motion, skeleton=rotate_skeleton(skel, m), translations=tr_r)
    roots = list(skel.roots)
    for r in roots:
        if skel.joint_kinds[r] not in ("ball", "free") or not np.all(skel.dof_mask[r]):
            raise InvalidInputError(f"root {skel.names[r]!r} ({skel.joint_kinds[r]}) cannot take a world rotation: "
                                    "it needs 3 rotational degrees of freedom")
    mf = np.broadcast_to(m, (F, 3, 3))
    pfb = parent_from_bone_transforms(skel, motion.rotations, motion.translations)[:, roots]  # (F, R, 4, 4)
    new_rot = np.einsum("fij,frjk->frik", mf, pfb[..., :3, :3])
    rot = np.array(motion.rotations, dtype=float, copy=True)
    rot[:, roots] = joint_angles_from_local(skel, new_rot, joints=roots, reference=motion.rotations[0, roots])
    off = np.asarray(skel.offsets, dtype=float)[roots]
    pos = pfb[..., :3, 3]  # offset + translation of each root, in the world
    new_pos = np.einsum("fij,frj->fri", mf, pos - c) + c
    tr = np.zeros_like(rot) if motion.translations is None else np.array(motion.translations, dtype=float)
    tr[:, roots] = new_pos - off
    return dataclasses.replace(motion, rotations=rot, translations=tr)


def change_up_axis(motion: Motion, src: str, dst: str, *, rest: bool = False) -> Motion:
    """The motion with ``dst`` up instead of ``src`` up (``"y"`` / ``"z"``): :func:`rotate_motion` by
    :func:`up_axis_rotation` (``rest=True``: the rest pose turned too)."""
    r = up_axis_rotation(src, dst)
    return motion if src == dst else rotate_motion(motion, r, rest=rest)


def rest_height(skeleton: Skeleton, up_axis: int = 1) -> float:
    """Extent of the rest pose along ``up_axis`` (0, 1, 2 = x, y, z): highest minus lowest joint or bone tip, in
    the skeleton's units.  For a standing character (BVH T-pose) that is its height, toes to the top of the head
    (the End Site above the head)."""
    if skeleton.n_bones == 0:
        raise InvalidInputError("skeleton has no joints")
    if up_axis not in (0, 1, 2):
        raise InvalidInputError(f"up_axis must be 0, 1 or 2, got {up_axis!r}")
    b = bind_pose(skeleton).local_from_bind
    pos = b[:, :3, 3]
    tips = np.einsum("jik,jk->ji", b[:, :3, :3], np.asarray(skeleton.extents)) + pos
    pts = np.concatenate([pos, tips])[:, up_axis]
    return float(pts.max() - pts.min())


def meters_per_unit(skeleton: Skeleton, up_axis: int = 1) -> tuple[float, str]:
    """Metres per file unit of a human skeleton, and why: ``(factor, unit)``.

    The rule (documented in ``docs/dataset.md``):

    1. A CMU skeleton (joints ``LHipJoint``, ``RHipJoint``, ``LThumb``, ``RThumb`` of Bruce Hahne's BVH
       conversions) whose rest height is that of a human in CMU units: :data:`CMU_METERS_PER_UNIT`
       (``(1/0.45) * 2.54 / 100 = 0.05644...``, CMU's own factor); unit ``"cmu"``.
    2. Otherwise the first of metres, centimetres, millimetres, inches and feet in which the rest height
       (:func:`rest_height`) is that of a standing human, 1.0 to 2.5 m.  These ranges do not overlap, so at
       most one unit fits; a factor is then exact (``0.0254`` for inches).

    Raises
    ------
    InvalidInputError
        No unit fits (not a standing human in its rest pose, e.g. a hand or a quadruped): give the factor
        yourself.
    """
    h = rest_height(skeleton, up_axis)
    lo, hi = HUMAN_HEIGHT_RANGE
    if _CMU_JOINTS <= set(skeleton.names) and lo <= h * CMU_METERS_PER_UNIT < hi:
        return CMU_METERS_PER_UNIT, "cmu"
    for unit, f in _UNITS:
        if lo <= h * f < hi:
            return f, unit
    raise InvalidInputError(
        f"cannot tell the length unit: the rest pose is {h:.4g} file units tall, which is no standing human "
        f"({lo:g}-{hi:g} m) in m, cm, mm, inches or feet; give the scale factor (e.g. --scale)")
