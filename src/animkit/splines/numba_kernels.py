"""Compiled (numba) twins of the splines' numpy kernels.

Importing this module imports numba; :mod:`animkit.backend` decides when (``animkit.splines`` never imports it on
its own).  Each function is the twin of one numpy function, with the same formula in the same order, and a test
holds each pair equal (``tests/splines/test_numba_twins.py``):

=========================  ==========================================================================
compiled                   numpy original
=========================  ==========================================================================
:func:`horner`             :func:`animkit.splines.ppoly.horner`
:func:`find_segment`       ``np.searchsorted(knots, x, side="right") - 1``, clipped to the pieces
:func:`eval_pieces`        :func:`animkit.splines.ppoly.evaluate`
:func:`wrap_time`          :func:`animkit.splines.wrap_time` (one time, one mode code)
:func:`slerp_at`,          :func:`animkit.splines.rotation.eval_segments` for ``"slerp"``,
:func:`squad_at`,          ``"squad"`` and ``"bspline"``
:func:`kks_at`
=========================  ==========================================================================

The scalar helpers are ``inline="always"`` so that the packed clip sampler
(:mod:`animkit.animation._packed_numba`) compiles them into its own loop.  Everything is cached on disk by numba
(``cache=True``): compiled once per machine and source version.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import NDArray

from ..transforms.quaternion_numba import quat_multiply

__all__ = [
    "eval_inside_scalar",
    "eval_pieces",
    "find_segment",
    "horner",
    "kks_at",
    "slerp_at",
    "squad_at",
    "wrap_time",
]


@njit(cache=True, nogil=True, inline="always")
def horner(c0, c1, c2, c3, s):  # pragma: no cover - compiled
    """``((c0 s + c1) s + c2) s + c3``."""
    return ((c0 * s + c1) * s + c2) * s + c3


@njit(cache=True, nogil=True, inline="always")
def find_segment(knots, base, n_seg, x, i):  # pragma: no cover - compiled
    """Largest ``k`` in ``[0, n_seg - 1]`` with ``knots[base + k] <= x`` (0 when ``x`` is before every knot).

    ``i`` is a guess (the previous query's piece): if ``x`` is in that piece or the next one the answer costs
    O(1), otherwise a branch-light bisection, O(log n_seg)."""
    last = n_seg - 1
    if x >= knots[base + i] and (i == last or x < knots[base + i + 1]):
        return i
    if i < last - 1 and x >= knots[base + i + 1] and x < knots[base + i + 2]:
        return i + 1
    lo = 0
    n = n_seg
    while n > 1:
        half = n >> 1
        if knots[base + lo + half] <= x:
            lo += half
        n -= half
    return lo


@njit(cache=True, nogil=True, inline="always")
def wrap_time(x, t0, t1, code):  # pragma: no cover - compiled
    """One time mapped into ``[t0, t1]`` for mode ``code`` (0 hold, 1 linear, 2 cycle, 3 ping-pong)."""
    if t0 <= x <= t1:
        return x
    span = t1 - t0
    if span <= 0.0 or code <= 1:
        return t0 if x < t0 else t1
    per = span if code == 2 else 2.0 * span
    u = (x - t0) % per  # Python's float mod: the sign of the divisor, as np.mod
    if code == 3 and u > span:
        u = per - u
    w = t0 + u
    if w < t0:
        return t0
    if w > t1:
        return t1
    return w


@njit(cache=True, nogil=True)
def _scalar(knots, c0, c1, c2, c3, t, out):  # pragma: no cover - compiled
    n_seg = c0.shape[0]
    i = 0
    for q in range(t.shape[0]):
        x = t[q]
        i = find_segment(knots, 0, n_seg, x, i)
        out[q] = horner(c0[i], c1[i], c2[i], c3[i], x - knots[i])
    return out


@njit(cache=True, nogil=True)
def _scalar_inside(knots, c0, c1, c2, c3, t, out, end, use_end):  # pragma: no cover - compiled
    # one pass for the common case: every query inside [t0, t1]; returns how many were not (or NaN)
    n_seg = c0.shape[0]
    t0 = knots[0]
    t1 = knots[n_seg]
    i = 0
    bad = 0
    for q in range(t.shape[0]):
        x = t[q]
        if not (x >= t0 and x <= t1):
            bad += 1
            out[q] = 0.0
            continue
        if use_end and x == t1:
            out[q] = end
            continue
        i = find_segment(knots, 0, n_seg, x, i)
        out[q] = horner(c0[i], c1[i], c2[i], c3[i], x - knots[i])
    return bad


@njit(cache=True, nogil=True)
def _vector(knots, tab, t, out):  # pragma: no cover - compiled
    n_seg = tab.shape[0]
    V = tab.shape[2]
    i = 0
    for q in range(t.shape[0]):
        x = t[q]
        i = find_segment(knots, 0, n_seg, x, i)
        s = x - knots[i]
        for v in range(V):
            out[q, v] = horner(tab[i, 0, v], tab[i, 1, v], tab[i, 2, v], tab[i, 3, v], s)
    return out


def _w(a: NDArray[np.float64]) -> NDArray[np.float64]:
    # one array type for numba (C-contiguous, writable): small arrays, so copying is cheap and avoids recompiles
    return np.require(a, np.float64, ["C", "W"])


def eval_pieces(knots: NDArray[np.float64], c: NDArray[np.float64], t: NDArray[np.float64]) -> NDArray[np.float64]:
    """Pieces ``c`` (4, n_seg, V) at flat times ``t`` inside the range: ``(N, V)`` (contract of
    :func:`animkit.splines.ppoly.evaluate`)."""
    tt = _w(t) if not t.flags.c_contiguous or not t.flags.writeable else t
    kn = _w(knots)
    if c.shape[2] == 1:
        out = np.empty(t.size)
        _scalar(kn, _w(c[0, :, 0]), _w(c[1, :, 0]), _w(c[2, :, 0]), _w(c[3, :, 0]), tt, out)
        return out.reshape(-1, 1)
    out2 = np.empty((t.size, c.shape[2]))
    _vector(kn, np.ascontiguousarray(c.transpose(1, 0, 2)), tt, out2)
    return out2


def eval_inside_scalar(
    knots: NDArray[np.float64], c: NDArray[np.float64], t: NDArray[np.float64], end: float | None
) -> tuple[NDArray[np.float64], int]:
    """Scalar-valued pieces at queries expected inside the range, in one pass with the range and NaN check fused:
    ``(out (N, 1), n_outside)``; ``end`` (when given) is returned at the last knot.  When ``n_outside > 0`` (or a
    NaN) the caller must take the general path."""
    tt = _w(t) if not t.flags.c_contiguous or not t.flags.writeable else t
    out = np.empty(t.size)
    bad = _scalar_inside(_w(knots), _w(c[0, :, 0]), _w(c[1, :, 0]), _w(c[2, :, 0]), _w(c[3, :, 0]), tt, out,
                         0.0 if end is None else float(end), end is not None)
    return out.reshape(-1, 1), int(bad)


# ---------------------------------------------------------------------------------------------------------------
# rotation curves: the value formulas of animkit.splines.rotation.eval_segments for one segment row ``r`` at the
# local fraction ``u`` in [0, 1]; tables as documented there


@njit(cache=True, nogil=True, inline="always")
def slerp_at(q, p, theta, r, u):  # pragma: no cover - compiled
    """``cos(u theta) q + sin(u theta) p`` of segment row ``r``."""
    ang = u * theta[r]
    cs = math.cos(ang)
    sn = math.sin(ang)
    return (cs * q[r, 0] + sn * p[r, 0], cs * q[r, 1] + sn * p[r, 1], cs * q[r, 2] + sn * p[r, 2],
            cs * q[r, 3] + sn * p[r, 3])


@njit(cache=True, nogil=True, inline="always")
def squad_at(qa, pp, tp, r, u):  # pragma: no cover - compiled
    """Shoemake's squad of segment row ``r``: ``A exp(h log(A^-1 B))``, ``h = 2 (u - u^2)``, with the two inner
    slerps ``A`` (keys) and ``B`` (inner quaternions) stacked in ``qa``, ``pp`` (n, 2, 4) and ``tp`` (n, 2)."""
    ang = u * tp[r, 0]
    cs = math.cos(ang)
    sn = math.sin(ang)
    ax = cs * qa[r, 0, 0] + sn * pp[r, 0, 0]
    ay = cs * qa[r, 0, 1] + sn * pp[r, 0, 1]
    az = cs * qa[r, 0, 2] + sn * pp[r, 0, 2]
    aw = cs * qa[r, 0, 3] + sn * pp[r, 0, 3]
    ang = u * tp[r, 1]
    cs = math.cos(ang)
    sn = math.sin(ang)
    bx = cs * qa[r, 1, 0] + sn * pp[r, 1, 0]
    by = cs * qa[r, 1, 1] + sn * pp[r, 1, 1]
    bz = cs * qa[r, 1, 2] + sn * pp[r, 1, 2]
    bw = cs * qa[r, 1, 3] + sn * pp[r, 1, 3]
    dx, dy, dz, dw = quat_multiply(-ax, -ay, -az, aw, bx, by, bz, bw)
    if math.copysign(1.0, dw) < 0.0:  # shortest path: fold the sign of w into the vector part
        dx, dy, dz, dw = -dx, -dy, -dz, -dw
    s = math.sqrt(dx * dx + dy * dy + dz * dz)
    hang = (2.0 * (u - u * u)) * math.atan2(s, dw)
    k = math.sin(hang) / s if s > 0.0 else 0.0
    return quat_multiply(ax, ay, az, aw, dx * k, dy * k, dz * k, math.cos(hang))


@njit(cache=True, nogil=True, inline="always")
def kks_at(base, axes, half, c, r, x):  # pragma: no cover - compiled
    """Kim-Kim-Shin cumulative B-spline of span row ``r`` at the local fraction ``x``:
    ``base * prod_j (axes_j sin(b_j half_j), cos(b_j half_j))`` with ``b_j`` the cumulative basis cubic."""
    qx = base[r, 0]
    qy = base[r, 1]
    qz = base[r, 2]
    qw = base[r, 3]
    for j in range(3):
        ang = horner(c[r, j, 0], c[r, j, 1], c[r, j, 2], c[r, j, 3], x) * half[r, j]
        sn = math.sin(ang)
        qx, qy, qz, qw = quat_multiply(qx, qy, qz, qw, axes[r, j, 0] * sn, axes[r, j, 1] * sn, axes[r, j, 2] * sn,
                                       math.cos(ang))
    return qx, qy, qz, qw
