"""Compiled twin of the XPBD distance-constraint sweep (imported only when :mod:`animkit.backend` picks numba).

Module-level ``njit(cache=True)`` functions so numba's on-disk cache is reused across processes.  The sweep visits
the constraints in ``order`` (the colours of :class:`animkit.dynamics.particles.DistanceConstraints`, one after
the other), which is the numpy path's order: constraints of one colour share no particle, so the two give the
same numbers.
"""

from __future__ import annotations

import math

from numba import njit


@njit(cache=True, boundscheck=False)
def project_distance(x, lam, w, pairs, rest, compliance, order, h):  # type: ignore[no-untyped-def]
    """One Gauss-Seidel sweep: x (B, N, 3), lam (B, C) updated in place."""
    inv_h2 = 1.0 / (h * h)
    for b in range(x.shape[0]):
        for k in range(order.shape[0]):
            c = order[k]
            i = pairs[c, 0]
            j = pairs[c, 1]
            dx = x[b, i, 0] - x[b, j, 0]
            dy = x[b, i, 1] - x[b, j, 1]
            dz = x[b, i, 2] - x[b, j, 2]
            length = math.sqrt(dx * dx + dy * dy + dz * dz)
            alpha = compliance[c] * inv_h2
            wsum = w[i] + w[j] + alpha
            if wsum <= 0.0 or length <= 1e-12:
                continue
            dl = (-(length - rest[c]) - alpha * lam[b, c]) / wsum
            lam[b, c] += dl
            s = dl / length
            wi = w[i] * s
            wj = w[j] * s
            x[b, i, 0] += wi * dx
            x[b, i, 1] += wi * dy
            x[b, i, 2] += wi * dz
            x[b, j, 0] -= wj * dx
            x[b, j, 1] -= wj * dy
            x[b, j, 2] -= wj * dz
