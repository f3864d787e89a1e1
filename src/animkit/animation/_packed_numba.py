"""The compiled packed clip sampler: the twin of :meth:`PackedSampler._sample_numpy` in one pass over
(frame, channel).

Importing this module imports numba; :class:`~animkit.animation._packed.PackedSampler` imports it only when
:mod:`animkit.backend` chose the compiled sampler (:data:`~animkit.animation._packed.KERNEL`).  Every step is the
splines' compiled twin of the numpy step: :func:`~animkit.splines.numba_kernels.wrap_time` maps the time,
:func:`~animkit.splines.numba_kernels.find_segment` finds the piece among the channel's breakpoints,
:func:`~animkit.splines.numba_kernels.horner` evaluates float lanes, ``slerp_at`` / ``squad_at`` / ``kks_at``
evaluate quaternion channels, and the ``"linear"`` continuation of a rotation is
``quat_multiply(quat_exp(dt omega), q)`` from :mod:`animkit.transforms.quaternion_numba`.

A module-level function, so numba's on-disk cache (``cache=True``) is reused across processes.
"""

from __future__ import annotations

import math

from numba import njit

from ..splines.numba_kernels import find_segment, horner, kks_at, slerp_at, squad_at, wrap_time
from ..transforms.quaternion_numba import quat_exp, quat_multiply

__all__ = ["sample"]


@njit(cache=True, nogil=True)
def sample(t, ctype, mode, t0, t1, kb, maxidx, col0, width, kp,
           rowbase, nrows, table, slope0, slope1,
           qbase, om0, om1,
           sl_q, sl_p, sl_th, sl_h,
           sq_qa, sq_pp, sq_tp, sq_h,
           kk_base, kk_axes, kk_half, kk_c, kk_h, out):  # pragma: no cover - compiled
    """Fill ``out`` (F, width) with every channel at times ``t`` (F,); ``ctype`` per channel: 0 float lanes,
    1 slerp, 2 squad, 3 bspline, 4 opaque (left to the caller).  Tables as built by ``PackedSampler``.  Returns the
    number of linear continuations that overflowed float64 (the caller raises)."""
    bad = 0
    F = t.shape[0]
    C = ctype.shape[0]
    for f in range(F):
        tt = t[f]
        for c in range(C):
            ty = ctype[c]
            if ty == 4:
                continue
            a = t0[c]
            md = mode[c]
            tm = wrap_time(tt, a, t1[c], md)
            extra = tt - tm if (md == 1 and t1[c] > a) else 0.0
            base = kb[c]
            lo = find_segment(kp, base, maxidx[c] + 1, tm, 0)
            x = tm - kp[base + lo]
            c0 = col0[c]
            if ty == 0:
                nr = nrows[c]
                rb = rowbase[c] + lo
                for j in range(width[c]):
                    r = rb + j * nr
                    v = horner(table[r, 0], table[r, 1], table[r, 2], table[r, 3], x)
                    if extra != 0.0:
                        v += extra * (slope0[c0 + j] if extra < 0.0 else slope1[c0 + j])
                        if not math.isfinite(v):
                            bad += 1
                    out[f, c0 + j] = v
                continue
            r = qbase[c] + lo
            if ty == 1:
                qx, qy, qz, qw = slerp_at(sl_q, sl_p, sl_th, r, x / sl_h[r])
            elif ty == 2:
                qx, qy, qz, qw = squad_at(sq_qa, sq_pp, sq_tp, r, x / sq_h[r])
            else:
                qx, qy, qz, qw = kks_at(kk_base, kk_axes, kk_half, kk_c, r, x / kk_h[r])
            if extra != 0.0:
                if extra < 0.0:
                    ex, ey, ez, ew = quat_exp(extra * om0[c, 0], extra * om0[c, 1], extra * om0[c, 2])
                else:
                    ex, ey, ez, ew = quat_exp(extra * om1[c, 0], extra * om1[c, 1], extra * om1[c, 2])
                qx, qy, qz, qw = quat_multiply(ex, ey, ez, ew, qx, qy, qz, qw)
                if not (math.isfinite(qx) and math.isfinite(qw)):
                    bad += 1
            out[f, c0] = qx
            out[f, c0 + 1] = qy
            out[f, c0 + 2] = qz
            out[f, c0 + 3] = qw
    return bad
