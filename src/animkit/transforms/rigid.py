"""Rigid and affine 4x4 transforms acting on column vectors: ``p' = M @ [p, 1]``.

Translation sits in ``M[..., :3, 3]``.  Names follow the spaces they map: ``world_from_bone`` takes bone-space
points to world space, and ``a_from_b @ b_from_c`` is ``a_from_c``.  :func:`polar_rotation` is the one place that
takes the rotation out of a matrix that may scale, shear, mirror or collapse (a zero scale is a valid pose).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "compose_trs",
    "invert_affine",
    "invert_rigid",
    "make_transform",
    "polar_rotation",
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


def invert_affine(m: ArrayLike) -> Array:
    """Inverses of affine transforms (..., 4, 4) that may scale; where one is singular (a zero scale: a valid
    pose, e.g. a hidden part) its Moore-Penrose pseudo-inverse, so relative transforms ``inv(a) @ b`` stay
    finite (collapsing along the zero axes, as the pose does).  Singular: ``|det A| <= 1e-12 max|A|^3`` for the
    3x3 part ``A``."""
    m = np.asarray(m, dtype=float)
    a = m[..., :3, :3]
    size = np.abs(a).max(axis=(-2, -1), initial=0.0)
    singular = ~(np.abs(np.linalg.det(a)) > 1e-12 * size**3)
    out = np.linalg.inv(np.where(singular[..., None, None], np.eye(4), m))
    if singular.any():
        out[singular] = np.linalg.pinv(m[singular])
    return np.asarray(out)


def polar_rotation(a: ArrayLike, *, rtol: float = 1e-9) -> tuple[Array, NDArray[np.bool_]]:
    """The rotation of linear maps ``a`` (..., 3, 3), and where ``a`` does not determine it.

    ``R`` is the orthogonal factor of the polar decomposition ``a = R P`` (``P`` symmetric positive
    semi-definite): the rotation nearest to ``a``.  For ``a = R0 diag(s)`` with every ``s > 0`` (a TRS node) it is
    ``R0`` exactly (then computed as ``a / |columns|``, no SVD).  A mirror (``det a < 0``) is read as glTF and
    three.js ``Matrix4.decompose`` read it, a negative x scale: the first column is negated first.

    Singular maps (a zero scale is a valid pose: tools hide parts that way):

    * rank 2 (one axis scaled to zero): ``R`` is still unique (the missing axis completes a right-handed frame);
    * rank 1 or 0 (all axes, or all but one, scaled to zero; singular values ``s1 <= rtol * s0``): the rotation
      is not determined; ``R`` is the identity and ``undetermined`` is True there, for the caller to substitute
      what it knows (e.g. the node's own TRS rotation) or to warn.

    Returns
    -------
    rotations : (..., 3, 3) float64, det +1
    undetermined : (...,) bool
    """
    a = np.array(a, dtype=float)
    if a.shape[-2:] != (3, 3):
        from ..errors import InvalidInputError

        raise InvalidInputError(f"a must have shape (..., 3, 3), got {a.shape}")
    if not np.isfinite(a).all():
        from ..errors import InvalidInputError

        raise InvalidInputError("a must be finite (a non-finite matrix has no rotation)")
    det = np.linalg.det(a)
    a[..., :, 0] *= np.where(det < 0, -1.0, 1.0)[..., None]
    norms = np.linalg.norm(a, axis=-2)  # column lengths = scales of a TRS matrix
    big = norms.max(axis=-1, initial=0.0)
    gram = np.swapaxes(a, -1, -2) @ a
    off = np.abs(gram - norms[..., :, None] * norms[..., None, :] * np.eye(3)).max(axis=(-2, -1))
    simple = (norms.min(axis=-1) > rtol * big) & (off <= 1e-12 * big * big) & (big > 0)
    r = a / np.where(simple[..., None], norms, 1.0)[..., None, :]
    undetermined = np.zeros(a.shape[:-2], dtype=bool)
    hard = ~simple
    if hard.any():
        u, sig, vt = np.linalg.svd(a[hard])
        d = np.sign(np.linalg.det(u @ vt))
        u[..., :, 2] *= np.where(d < 0, -1.0, 1.0)[..., None]  # det +1: flip the axis of the smallest value
        rh = u @ vt
        und = ~(sig[..., 1] > rtol * sig[..., 0])
        rh[und] = np.eye(3)
        r[hard] = rh
        undetermined[hard] = und
    return r, undetermined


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
