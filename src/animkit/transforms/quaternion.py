"""Unit quaternions stored scalar-last ``(x, y, z, w)``, as glTF and scipy store them.

All functions broadcast over leading dimensions: ``q`` is ``(..., 4)``, vectors ``(..., 3)``, rotation matrices
``(..., 3, 3)``.  ``q`` and ``-q`` are the same rotation; functions that compare or interpolate rotations take the
shortest path.  Matrices act on column vectors (``v' = R @ v``).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "axis_angle_from_quat",
    "matrix_from_quat",
    "quat_angle_between",
    "quat_canonical",
    "quat_conjugate",
    "quat_exp",
    "quat_from_axis_angle",
    "quat_from_matrix",
    "quat_from_two_vectors",
    "quat_identity",
    "quat_log",
    "quat_multiply",
    "quat_normalize",
    "quat_rotate",
    "quat_slerp",
]

Array = NDArray[np.float64]

_TINY = 1e-12


def quat_identity(shape: tuple[int, ...] = ()) -> Array:
    """Identity quaternions of batch ``shape``: returns ``shape + (4,)``."""
    q = np.zeros((*shape, 4))
    q[..., 3] = 1.0
    return q


def quat_normalize(q: ArrayLike) -> Array:
    """Scale ``q`` (..., 4) to unit length; a zero quaternion becomes the identity."""
    q = np.asarray(q, dtype=float)
    n = np.linalg.norm(q, axis=-1, keepdims=True)
    out = np.where(n > _TINY, q / np.where(n > _TINY, n, 1.0), 0.0)
    if out.ndim:
        out[..., 3] = np.where(n[..., 0] > _TINY, out[..., 3], 1.0)
    return out


def quat_conjugate(q: ArrayLike) -> Array:
    """Conjugate (= inverse for unit quaternions) of ``q`` (..., 4)."""
    q = np.asarray(q, dtype=float)
    return np.concatenate([-q[..., :3], q[..., 3:]], axis=-1)


def _hamilton_table() -> Array:
    """(16, 4) matrix ``M`` with ``a * b = (a_i b_j)_ij.reshape(16) @ M`` (the Hamilton product, xyzw)."""
    m = np.zeros((4, 4, 4))
    # out_x = aw bx + ax bw + ay bz - az by, etc. (index 3 = w)
    terms = {
        0: [(3, 0, 1), (0, 3, 1), (1, 2, 1), (2, 1, -1)],
        1: [(3, 1, 1), (0, 2, -1), (1, 3, 1), (2, 0, 1)],
        2: [(3, 2, 1), (0, 1, 1), (1, 0, -1), (2, 3, 1)],
        3: [(3, 3, 1), (0, 0, -1), (1, 1, -1), (2, 2, -1)],
    }
    for k, lst in terms.items():
        for i, j, sgn in lst:
            m[i, j, k] = sgn
    return m.reshape(16, 4)


_HAMILTON = _hamilton_table()
_SMALL_PRODUCT = 4096  # elements of a and b together below which one outer product + matmul is faster


def quat_multiply(a: ArrayLike, b: ArrayLike) -> Array:
    """Hamilton product ``a * b`` (rotation ``b`` first, then ``a``); shapes broadcast; returns (..., 4).

    Small batches use one outer product and a ``(16, 4)`` matrix product (few numpy calls: call overhead dominates
    there); large batches use the component formula (memory-bound).  The two agree to rounding.
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    if a.size + b.size <= _SMALL_PRODUCT:
        outer = a[..., :, None] * b[..., None, :]
        result: Array = (outer.reshape(-1, 16) @ _HAMILTON).reshape(*outer.shape[:-2], 4)
        return result
    ax, ay, az, aw = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    bx, by, bz, bw = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    return np.stack(
        [
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz,
        ],
        axis=-1,
    )


def quat_rotate(q: ArrayLike, v: ArrayLike) -> Array:
    """Rotate ``v`` (..., 3) by unit quaternions ``q`` (..., 4); shapes broadcast; returns (..., 3)."""
    q = np.asarray(q, dtype=float)
    v = np.asarray(v, dtype=float)
    u, w = q[..., :3], q[..., 3:]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def quat_canonical(q: ArrayLike) -> Array:
    """Representative with ``w >= 0`` (ties broken on the first non-zero of x, y, z) of each rotation."""
    q = np.asarray(q, dtype=float)
    sign = np.sign(q[..., 3])
    for k in range(3):
        sign = np.where(sign == 0, np.sign(q[..., k]), sign)
    sign = np.where(sign == 0, 1.0, sign)
    return q * sign[..., None]


def matrix_from_quat(q: ArrayLike) -> Array:
    """Rotation matrices (..., 3, 3) of unit quaternions ``q`` (..., 4) (normalized first)."""
    q = quat_normalize(q)
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    xx, yy, zz = x * x, y * y, z * z
    xy, xz, yz = x * y, x * z, y * z
    wx, wy, wz = w * x, w * y, w * z
    m = np.empty((*q.shape[:-1], 3, 3))
    m[..., 0, 0] = 1 - 2 * (yy + zz)
    m[..., 0, 1] = 2 * (xy - wz)
    m[..., 0, 2] = 2 * (xz + wy)
    m[..., 1, 0] = 2 * (xy + wz)
    m[..., 1, 1] = 1 - 2 * (xx + zz)
    m[..., 1, 2] = 2 * (yz - wx)
    m[..., 2, 0] = 2 * (xz - wy)
    m[..., 2, 1] = 2 * (yz + wx)
    m[..., 2, 2] = 1 - 2 * (xx + yy)
    return m


def quat_from_matrix(m: ArrayLike) -> Array:
    """Unit quaternions (..., 4) with ``w >= 0`` of rotation matrices ``m`` (..., 3, 3).

    Uses the numerically stable branch choice (largest of trace, m00, m11, m22).  ``m`` should be orthonormal;
    small deviations are absorbed by the final normalization.
    """
    m = np.asarray(m, dtype=float)
    batch = m.shape[:-2]
    f = m.reshape(-1, 9)
    m00, m11, m22 = f[:, 0], f[:, 4], f[:, 8]
    tr = m00 + m11 + m22
    cand = np.stack([tr, m00, m11, m22], axis=-1)
    best = np.argmax(cand, axis=-1)
    q = np.empty((f.shape[0], 4))
    # each entry computes only its own branch (the same arithmetic as computing all four and selecting)
    for b in range(4):
        sel = best == b
        if sel.all():
            g, t = f, tr
        else:
            rows = np.flatnonzero(sel)
            if not rows.size:
                continue
            g, t = f[rows], tr[rows]
        a00, a01, a02, a10, a11, a12, a20, a21, a22 = g.T
        if b == 0:
            s = np.sqrt(np.maximum(1.0 + t, _TINY)) * 2
            r = np.stack([(a21 - a12) / s, (a02 - a20) / s, (a10 - a01) / s, 0.25 * s], axis=-1)
        elif b == 1:
            s = np.sqrt(np.maximum(1.0 + a00 - a11 - a22, _TINY)) * 2
            r = np.stack([0.25 * s, (a01 + a10) / s, (a02 + a20) / s, (a21 - a12) / s], axis=-1)
        elif b == 2:
            s = np.sqrt(np.maximum(1.0 + a11 - a00 - a22, _TINY)) * 2
            r = np.stack([(a01 + a10) / s, 0.25 * s, (a12 + a21) / s, (a02 - a20) / s], axis=-1)
        else:
            s = np.sqrt(np.maximum(1.0 + a22 - a00 - a11, _TINY)) * 2
            r = np.stack([(a02 + a20) / s, (a12 + a21) / s, 0.25 * s, (a10 - a01) / s], axis=-1)
        if sel.all():
            q = r
            break
        q[rows] = r
    return quat_canonical(quat_normalize(q.reshape(*batch, 4)))


def quat_from_axis_angle(axis: ArrayLike, angle: ArrayLike) -> Array:
    """Quaternions (..., 4) rotating by ``angle`` (..., radians) about ``axis`` (..., 3), normalized first."""
    axis = np.asarray(axis, dtype=float)
    angle = np.asarray(angle, dtype=float)
    n = np.linalg.norm(axis, axis=-1, keepdims=True)
    unit = axis / np.where(n > _TINY, n, 1.0)
    half = 0.5 * angle[..., None]
    return np.concatenate([unit * np.sin(half), np.cos(half)], axis=-1)


def quat_from_two_vectors(a: ArrayLike, b: ArrayLike) -> Array:
    """Shortest-arc rotations (..., 4) taking the directions ``a`` to ``b`` (..., 3) (normalized first).

    ``q = normalize((a x b, 1 + a . b))`` for unit ``a``, ``b``: the rotation about ``a x b`` by the angle between
    them (three.js ``setFromUnitVectors``).  Opposite directions turn by pi about an axis perpendicular to ``a``
    (``a x e_x``, or ``a x e_y`` when ``a`` is nearly parallel to ``e_x``); a zero vector gives the identity.
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    na = np.linalg.norm(a, axis=-1, keepdims=True)
    nb = np.linalg.norm(b, axis=-1, keepdims=True)
    ua = a / np.where(na > _TINY, na, 1.0)
    ub = b / np.where(nb > _TINY, nb, 1.0)
    w = 1.0 + np.sum(ua * ub, axis=-1, keepdims=True)
    xyz = np.cross(ua, ub)
    opposite = w < 1e-12
    if np.any(opposite):
        alt = np.cross(ua, np.array([1.0, 0.0, 0.0]))
        alt = np.where(np.linalg.norm(alt, axis=-1, keepdims=True) > 1e-6, alt,
                       np.cross(ua, np.array([0.0, 1.0, 0.0])))
        xyz = np.where(opposite, alt, xyz)
        w = np.where(opposite, 0.0, w)
    return quat_normalize(np.concatenate([xyz, w], axis=-1))


def quat_exp(rotvec: ArrayLike) -> Array:
    """Quaternions (..., 4) of rotation vectors (..., 3) (axis times angle in radians).

    Finite rotation vectors of any size give unit quaternions: the angle is computed without overflowing
    ``|v|^2`` (beyond about 1e154 rad the float64 angle itself is far coarser than a turn, so the rotation is
    exact for that float angle, but the angle no longer carries information).
    """
    v = np.asarray(rotvec, dtype=float)
    theta = np.sqrt(np.einsum("...i,...i->...", v, v))[..., None]  # (einsum raises no overflow warning)
    if theta.size and not theta.max() < np.inf:  # (one pass; NaN fails the comparison too)
        # |v|^2 overflowed (or v holds inf/nan): scale finite vectors by their largest component
        m = np.max(np.abs(v), axis=-1, keepdims=True)
        big = np.isfinite(m) & (m > 0)
        vs = v / np.where(big, m, 1.0)
        scaled = np.sqrt(np.einsum("...i,...i->...", vs, vs))[..., None] * m
        theta = np.where(big & ~np.isfinite(theta), scaled, theta)
    half = 0.5 * theta
    # sin(half)/theta, with its series near 0
    small = theta < 1e-6
    tiny = np.minimum(theta, 1e-6)  # the series branch only (no overflow in the unused branch)
    k = np.where(small, 0.5 - tiny * tiny / 48.0, np.sin(half) / np.where(small, 1.0, theta))
    return np.concatenate([v * k, np.cos(half)], axis=-1)


def quat_log(q: ArrayLike) -> Array:
    """Rotation vectors (..., 3), angle in [0, pi], of unit quaternions ``q`` (..., 4) (shortest rotation)."""
    q = quat_canonical(quat_normalize(q))
    u, w = q[..., :3], q[..., 3]
    s = np.linalg.norm(u, axis=-1)
    angle = 2.0 * np.arctan2(s, w)
    small = s < 1e-8
    k = np.where(small, 2.0 / np.where(small, np.maximum(w, _TINY), 1.0), angle / np.where(small, 1.0, s))
    return u * k[..., None]


def axis_angle_from_quat(q: ArrayLike) -> tuple[Array, Array]:
    """Split unit quaternions into unit axes (..., 3) and angles (...) in [0, pi]; identity gives axis (1, 0, 0)."""
    rv = quat_log(q)
    angle = np.linalg.norm(rv, axis=-1)
    axis = np.where(angle[..., None] > _TINY, rv / np.where(angle > _TINY, angle, 1.0)[..., None], 0.0)
    if axis.ndim:
        axis[..., 0] = np.where(angle > _TINY, axis[..., 0], 1.0)
    return axis, angle


def quat_angle_between(a: ArrayLike, b: ArrayLike) -> Array:
    """Rotation angle (radians, in [0, pi]) between rotations ``a`` and ``b`` (..., 4); ``q`` equals ``-q``."""
    a = quat_normalize(a)
    b = quat_normalize(b)
    d = np.abs(np.sum(a * b, axis=-1))
    result: Array = 2.0 * np.arccos(np.clip(d, 0.0, 1.0))
    return result


def quat_slerp(a: ArrayLike, b: ArrayLike, u: ArrayLike) -> Array:
    """Spherical linear interpolation from ``a`` to ``b`` (..., 4) at fractions ``u`` (...), shortest path.

    ``b`` is flipped to ``-b`` where ``a . b < 0``; nearly equal rotations use normalized lerp, which matches
    slerp to second order there.  ``u`` outside [0, 1] extrapolates along the same great circle.  Returns unit
    quaternions (..., 4).
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    u = np.asarray(u, dtype=float)[..., None]
    d = np.sum(a * b, axis=-1, keepdims=True)
    b = np.where(d < 0, -b, b)
    d = np.abs(d)
    near = d > 1.0 - 1e-10
    theta = np.arccos(np.clip(d, -1.0, 1.0))
    sin_t = np.sin(theta)
    safe = np.where(near, 1.0, sin_t)
    wa = np.where(near, 1.0 - u, np.sin((1.0 - u) * theta) / safe)
    wb = np.where(near, u, np.sin(u * theta) / safe)
    return quat_normalize(wa * a + wb * b)
