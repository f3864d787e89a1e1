"""Conversions between the lecture's spaces for points and directions.

* **world** -- absolute; ``world_from_local`` is the object transform (identity when not given).
* **local** -- the model's space (the rig's frame); FK results live here.
* **bind** -- bone space of bone ``j`` in the bind pose: translations only for lecture and BVH rigs
  (bind-to-local ``T(u0) T(u1) ...`` = ``B_j``, :func:`animkit.rig.bind_pose`).
* **pose** (alias **bone**) -- bone space of bone ``j`` as posed: origin at the bone's base, axes turned by its
  rotation and all its parents' (pose-to-local ``R T R T ...`` = ``P_j`` = ``local_from_bone``).

``space_transform(fk, "local", "bind", bone)`` returns ``local_from_bind``; in general ``dst_from_src``.  With
``bone=None`` the result has one transform per joint (..., J, 4, 4).  Points use w = 1, directions w = 0.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._shapes import as_float_array
from ..errors import InvalidInputError
from ..transforms.rigid import invert_rigid
from .fk import FKResult

__all__ = ["SPACES", "convert_directions", "convert_points", "space_transform"]

SPACES = ("world", "local", "bind", "pose", "bone")
Array = NDArray[np.floating[Any]]


def _local_from(fk: FKResult, space: str, bone: int | None, world_from_local: Array | None) -> Array:
    lfb = fk.local_from_bone
    batch = lfb.shape[:-3]
    if space == "local":
        return np.broadcast_to(np.eye(4), (*batch, 4, 4) if bone is not None else (*batch, lfb.shape[-3], 4, 4))
    if space == "world":
        w = np.eye(4) if world_from_local is None else world_from_local
        inv = np.linalg.inv(w)  # the object transform may scale: a general inverse
        shape = (*batch, 4, 4) if bone is not None else (*batch, lfb.shape[-3], 4, 4)
        return np.broadcast_to(inv if bone is not None or inv.ndim == 2 else inv[..., None, :, :], shape)
    if space == "bind":
        b = fk.bind.local_from_bind
        m = b if bone is None else b[bone]
        return np.broadcast_to(m, (*batch, *m.shape))
    # pose / bone
    return lfb if bone is None else lfb[..., bone, :, :]


def space_transform(fk: FKResult, dst: str, src: str, bone: int | str | None = None, *,
                    world_from_local: ArrayLike | None = None) -> Array:
    """Transform ``dst_from_src`` (..., 4, 4), or (..., J, 4, 4) for every bone when ``bone`` is None.

    Parameters
    ----------
    fk : FKResult
        Posed skeleton (:func:`animkit.rig.forward_kinematics`).
    dst, src : {"world", "local", "bind", "pose", "bone"}
        Spaces; "bone" means "pose".
    bone : int or str, optional
        The bone whose bind / pose space is meant.
    world_from_local : array_like (4, 4) or (..., 4, 4), optional
        Object transform; defaults to ``fk.world_from_local`` or the identity.
    """
    for name, s in (("dst", dst), ("src", src)):
        if s not in SPACES:
            raise InvalidInputError(f"{name} must be one of {', '.join(SPACES)}, got {s!r}")
    j: int | None
    if bone is None:
        j = None
    elif isinstance(bone, str):
        j = fk.skeleton.index(bone)
    else:
        j = int(bone)
        if not 0 <= j < fk.skeleton.n_bones:
            raise InvalidInputError(f"bone must be in 0..{fk.skeleton.n_bones - 1}, got {bone}")
    w = world_from_local if world_from_local is not None else fk.world_from_local
    wa = None if w is None else as_float_array("world_from_local", w, trailing=(4, 4))
    loc_src = _local_from(fk, "pose" if src == "bone" else src, j, wa)
    loc_dst = _local_from(fk, "pose" if dst == "bone" else dst, j, wa)
    dst_from_local: Array
    if dst in ("pose", "bone", "bind"):
        dst_from_local = invert_rigid(loc_dst)
    elif dst == "world":
        wl = np.eye(4) if wa is None else wa
        dst_from_local = np.broadcast_to(wl if j is not None or wl.ndim == 2 else wl[..., None, :, :], loc_dst.shape)
    else:
        dst_from_local = loc_dst  # identity
    return np.asarray(dst_from_local @ loc_src)


def convert_points(points: ArrayLike, fk: FKResult, src: str, dst: str, bone: int | str | None = None, *,
                   world_from_local: ArrayLike | None = None) -> Array:
    """Points (..., 3) from space ``src`` to ``dst`` (w = 1); see :func:`space_transform` for the arguments.

    With ``bone=None`` the points must carry a joint axis (..., J, 3).
    """
    m = space_transform(fk, dst, src, bone, world_from_local=world_from_local)
    p = as_float_array("points", points, trailing=(3,))
    result: Array = np.einsum("...ij,...j->...i", m[..., :3, :3], p) + m[..., :3, 3]
    return result


def convert_directions(directions: ArrayLike, fk: FKResult, src: str, dst: str, bone: int | str | None = None, *,
                       world_from_local: ArrayLike | None = None) -> Array:
    """Directions (..., 3) from space ``src`` to ``dst`` (w = 0: translations do not apply)."""
    m = space_transform(fk, dst, src, bone, world_from_local=world_from_local)
    d = as_float_array("directions", directions, trailing=(3,))
    result: Array = np.einsum("...ij,...j->...i", m[..., :3, :3], d)
    return result
