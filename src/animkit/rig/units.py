"""Lengths and axes of a rig and its motion: scale by a factor, change the up axis, tell the file's length unit.

Everything returns new objects.  A world rotation re-expresses each root's own rotation and translation (children
keep their local values), so forward kinematics of the result is the rotated forward kinematics of the input.

Axes: ``"y"`` up is BVH's and glTF's; ``"z"`` up is Blender's and most robotics tools'.  :func:`up_axis_rotation`
maps Y-up coordinates to Z-up ones by +90 degrees about X, ``(x, y, z) -> (x, -z, y)`` (what Blender's glTF
importer does); Z-up to Y-up is its inverse.  Both frames are right-handed: nothing is mirrored.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import InvalidInputError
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
    "scale_motion",
    "scale_skeleton",
    "up_axis_rotation",
]

Array = NDArray[np.float64]
UP_AXES = ("y", "z")
#: CMU's mocap FAQ: the ASF length unit is 1/0.45 inch: metres = units * (1 / 0.45) * 2.54 / 100.
CMU_METERS_PER_UNIT = (1.0 / 0.45) * 2.54 / 100.0
_CMU_JOINTS = frozenset({"LHipJoint", "RHipJoint", "LThumb", "RThumb"})  # only CMU's BVH conversions have all four
_UNITS = (("m", 1.0), ("cm", 0.01), ("mm", 0.001), ("inch", 0.0254), ("ft", 0.3048))
HUMAN_HEIGHT_RANGE = (1.0, 2.5)  # metres: a standing human


def _ro(a: ArrayLike) -> Array:
    out = np.array(a, dtype=float, copy=True)
    out.setflags(write=False)
    return out


def _factor(factor: float) -> float:
    try:
        f = float(factor)
    except (TypeError, ValueError) as err:
        raise InvalidInputError(f"scale factor must be a number, got {factor!r}") from err
    if not np.isfinite(f) or f <= 0:
        raise InvalidInputError(f"scale factor must be a positive finite number, got {factor!r}")
    return f


def scale_skeleton(skeleton: Skeleton, factor: float) -> Skeleton:
    """The skeleton with every length multiplied by ``factor`` (> 0): offsets, extents, capsule radii and piston
    limits; angles, axes and rest rotations unchanged."""
    f = _factor(factor)
    lower, upper = np.array(skeleton.lower, dtype=float), np.array(skeleton.upper, dtype=float)
    piston = np.array([k == "piston" for k in skeleton.joint_kinds], dtype=bool)
    lower[piston, 0] *= f
    upper[piston, 0] *= f
    return dataclasses.replace(skeleton, offsets=_ro(skeleton.offsets * f), extents=_ro(skeleton.extents * f),
                               radii=_ro(skeleton.radii * f), lower=_ro(lower), upper=_ro(upper))


def scale_motion(motion: Motion, factor: float) -> Motion:
    """The motion with every length multiplied by ``factor``: its skeleton (:func:`scale_skeleton`), its
    translations and piston slides, so that every joint position scales by ``factor``."""
    f = _factor(factor)
    rot = motion.rotations
    piston = [j for j, k in enumerate(motion.skeleton.joint_kinds) if k == "piston"]
    if piston:
        rot = np.array(rot, dtype=float, copy=True)
        rot[:, piston, 0] *= f
    tr = None if motion.translations is None else np.asarray(motion.translations) * f
    return dataclasses.replace(motion, skeleton=scale_skeleton(motion.skeleton, f), rotations=rot, translations=tr)


def up_axis_rotation(src: str, dst: str) -> Array:
    """The rotation (3, 3) taking ``src``-up coordinates to ``dst``-up ones (``"y"`` or ``"z"``).

    ``"y"`` -> ``"z"``: +90 degrees about X, ``(x, y, z) -> (x, -z, y)``; ``"z"`` -> ``"y"`` its inverse.
    """
    for name, v in (("src", src), ("dst", dst)):
        if v not in UP_AXES:
            raise InvalidInputError(f"{name} up axis must be one of {', '.join(UP_AXES)}, got {v!r}")
    if src == dst:
        return np.eye(3)
    y_to_z = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
    return y_to_z if (src, dst) == ("y", "z") else y_to_z.T


def rotate_motion(motion: Motion, rotation: ArrayLike) -> Motion:
    """The motion in a world rotated by ``rotation`` (3, 3) about the origin: each root's rotation becomes
    ``rotation @ R_root`` (pose rows in the root's order, continuous over frames) and its placement is rotated;
    other joints keep their values.

    Raises
    ------
    InvalidInputError
        ``rotation`` is not a proper rotation, or a root has fewer than three rotational DoFs.
    """
    m = np.asarray(rotation, dtype=float)
    if m.shape != (3, 3) or not np.isfinite(m).all() or not np.allclose(m @ m.T, np.eye(3), atol=1e-9) or \
            not np.isclose(np.linalg.det(m), 1.0, atol=1e-9):
        raise InvalidInputError("rotation must be a proper (3, 3) rotation matrix")
    if np.array_equal(m, np.eye(3)):
        return motion
    skel = motion.skeleton
    roots = list(skel.roots)
    for r in roots:
        if skel.joint_kinds[r] not in ("ball", "free") or not np.all(skel.dof_mask[r]):
            raise InvalidInputError(f"root {skel.names[r]!r} ({skel.joint_kinds[r]}) cannot take a world rotation: "
                                    "it needs 3 rotational degrees of freedom")
    pfb = parent_from_bone_transforms(skel, motion.rotations, motion.translations)[:, roots]  # (F, R, 4, 4)
    rot = np.array(motion.rotations, dtype=float, copy=True)
    rot[:, roots] = joint_angles_from_local(skel, np.einsum("ij,frjk->frik", m, pfb[..., :3, :3]), joints=roots,
                                            reference=motion.rotations[0, roots])
    tr = np.zeros_like(rot) if motion.translations is None else np.array(motion.translations, dtype=float)
    tr[:, roots] = np.einsum("ij,frj->fri", m, pfb[..., :3, 3]) - np.asarray(skel.offsets, dtype=float)[roots]
    return dataclasses.replace(motion, rotations=rot, translations=tr)


def change_up_axis(motion: Motion, src: str, dst: str) -> Motion:
    """The motion with ``dst`` up instead of ``src`` up: :func:`rotate_motion` by :func:`up_axis_rotation`."""
    r = up_axis_rotation(src, dst)
    return motion if src == dst else rotate_motion(motion, r)


def rest_height(skeleton: Skeleton, up_axis: int = 1) -> float:
    """Extent of the rest pose along ``up_axis`` (0, 1, 2): highest minus lowest joint or bone tip (file units)."""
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
    """Metres per file unit of a standing human skeleton, and the unit: ``(factor, unit)``.

    A CMU skeleton (joints LHipJoint, RHipJoint, LThumb, RThumb) of human height in CMU units:
    :data:`CMU_METERS_PER_UNIT`, ``"cmu"``.  Otherwise the first of m, cm, mm, inch, ft in which the rest height
    is 1.0 to 2.5 m (the ranges do not overlap).

    Raises
    ------
    InvalidInputError
        No unit fits (not a standing human in its rest pose): give the factor yourself.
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
        f"({lo:g}-{hi:g} m) in m, cm, mm, inches or feet; give the scale factor (--scale)")
