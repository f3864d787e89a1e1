"""Compiled (numba) twins of :mod:`animkit.transforms.quaternion`, for kernels that work on one quaternion at a time.

Importing this module imports numba: only compiled kernels chosen by :mod:`animkit.backend` import it (never
``animkit.transforms`` itself).  Quaternions are passed as scalar components ``(x, y, z, w)`` and returned as
tuples, so the functions inline into the calling loop without allocating.  Each function computes the same
formula as its numpy original (tested equal to rounding in ``tests/transforms/test_quaternion_numba.py``).
"""

from __future__ import annotations

import math

from numba import njit

__all__ = ["quat_exp", "quat_multiply"]


@njit(cache=True, nogil=True, inline="always")
def quat_multiply(ax, ay, az, aw, bx, by, bz, bw):  # pragma: no cover - compiled
    """Hamilton product ``a * b`` (twin of :func:`animkit.transforms.quat_multiply`)."""
    return (
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    )


@njit(cache=True, nogil=True, inline="always")
def quat_exp(vx, vy, vz):  # pragma: no cover - compiled
    """Unit quaternion of the rotation vector ``(vx, vy, vz)`` (twin of :func:`animkit.transforms.quat_exp`:
    the same series below 1e-6 rad and the same overflow-free angle for huge finite vectors)."""
    th = math.sqrt(vx * vx + vy * vy + vz * vz)
    if math.isinf(th):
        m = max(abs(vx), abs(vy), abs(vz))
        if math.isfinite(m) and m > 0.0:
            sx, sy, sz = vx / m, vy / m, vz / m
            th = math.sqrt(sx * sx + sy * sy + sz * sz) * m
    if th < 1e-6:
        k = 0.5 - th * th / 48.0
    else:
        k = math.sin(0.5 * th) / th
    return vx * k, vy * k, vz * k, math.cos(0.5 * th)
