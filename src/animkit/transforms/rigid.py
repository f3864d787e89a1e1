"""Rigid and affine 4x4 transforms acting on column vectors: ``p' = M @ [p, 1]``.

Translation sits in ``M[..., :3, 3]``.  Names follow the spaces they map: ``world_from_bone`` takes bone-space
points to world space, and ``a_from_b @ b_from_c`` is ``a_from_c``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "compose_trs",
    "invert_rigid",
    "make_transform",
    "transform_directions",
    "transform_points",
    "translation",
]

Array = NDArray[np.float64]


def make_transform(rotation: ArrayLike | None = None, translation_: ArrayLike | None = None) -> Array:
    """Build (..., 4, 4) transforms from rotations (..., 3, 3) and translations (..., 3); either may be omitted."""
    r = np.eye(3) if rotation is None else np.asarray(rotation, dtype=float)
    t = np.zeros(3) if translation_ is None else np.asarray(translation_, dtype=float)
    batch = np.broadcast_shapes(r.shape[:-2], t.shape[:-1])
    m = np.zeros((*batch, 4, 4))
    m[..., :3, :3] = r
    m[..., :3, 3] = t
    m[..., 3, 3] = 1.0
    return m


def translation(t: ArrayLike) -> Array:
    """Pure translations (..., 4, 4) by ``t`` (..., 3) (the lecture's ``T(u)``)."""
    return make_transform(None, t)


def compose_trs(t: ArrayLike, r: ArrayLike, s: ArrayLike) -> Array:
    """``T @ R @ S`` as (..., 4, 4) from translation (..., 3), rotation matrix (..., 3, 3), scale (..., 3) (glTF order)."""
    r = np.asarray(r, dtype=float)
    s = np.asarray(s, dtype=float)
    return make_transform(r * s[..., None, :], t)


def invert_rigid(m: ArrayLike) -> Array:
    """Inverse of rigid transforms (..., 4, 4) (rotation + translation), without a general matrix inverse."""
    m = np.asarray(m, dtype=float)
    r_t = np.swapaxes(m[..., :3, :3], -1, -2)
    out = np.zeros_like(m)
    out[..., :3, :3] = r_t
    out[..., :3, 3] = -np.einsum("...ij,...j->...i", r_t, m[..., :3, 3])
    out[..., 3, 3] = 1.0
    return out


def transform_points(m: ArrayLike, p: ArrayLike) -> Array:
    """Apply (..., 4, 4) transforms to points (..., 3) (w = 1); shapes broadcast."""
    m = np.asarray(m, dtype=float)
    p = np.asarray(p, dtype=float)
    result: Array = np.einsum("...ij,...j->...i", m[..., :3, :3], p) + m[..., :3, 3]
    return result


def transform_directions(m: ArrayLike, d: ArrayLike) -> Array:
    """Apply the linear part of (..., 4, 4) transforms to directions (..., 3) (w = 0); shapes broadcast."""
    m = np.asarray(m, dtype=float)
    d = np.asarray(d, dtype=float)
    result: Array = np.einsum("...ij,...j->...i", m[..., :3, :3], d)
    return result
