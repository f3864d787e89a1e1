"""Cyclic coordinate descent: one DoF at a time, from the leaves towards the root, each set to its exact optimum.

For a rotation about the unit axis ``a`` through ``r`` the loss restricted to that angle is
``const - 2 (C cos d + S sin d)`` with ``C = sum w u_perp . v_perp`` and ``S = sum w a . (u_perp x v_perp)``
(``u = p - r`` the handle's tip, ``v = h - r`` its target, ``perp`` = the part orthogonal to ``a``; orientation
handles add the same terms for the bone frame's axes).  The best angle is ``atan2(S, C)``; with limits, the best
feasible angle is that one (or a 2 pi shift) when it fits, else the better interval end (the function is unimodal
on the circle).  Pistons and translations step by the weighted mean of ``a . (h - p)``, clamped.

Sweeping the DoFs in *descending* index order keeps every DoF's axis and centre exact from one FK per sweep: the
axis of DoF ``d`` depends only on DoFs listed before it (ancestors, and earlier factors of its own joint), which the
sweep has not touched yet; the handles' tips and frames are moved by the exact rigid motions as the sweep goes.
So every coordinate step is exact and the loss never increases.  Stalls restart from random in-limit poses (best
kept); the method is the classic CCD, extended to all joint kinds and many weighted handles.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from ...rig.dofs import ROTATION
from .._model import Handles
from ..objective import dof_frames
from .dls import STALLED, _random_q, _sub

Array = NDArray[Any]


def _rotate(v: Array, a: Array, c: Array, s: Array) -> Array:
    """Rodrigues rotation of vectors v (..., 3) about unit axes a (..., 3) by cos/sin c, s (...)."""
    c = c[..., None]
    s = s[..., None]
    result: Array = v * c + np.cross(a, v) * s + a * np.einsum("...i,...i->...", a, v)[..., None] * (1 - c)
    return result


def best_angle(cc: Array, ss: Array, q0: Array, lo: float, hi: float) -> Array:
    """The step ``d`` maximizing ``cc cos d + ss sin d`` with ``q0 + d`` in ``[lo, hi]`` (0 when nothing gains)."""
    delta = np.arctan2(ss, cc)
    ends = [np.full_like(delta, e) - q0 if np.isfinite(e) else delta for e in (lo, hi)]
    cands = np.stack([delta, delta - 2 * np.pi, delta + 2 * np.pi, *ends], -1)
    feas = (q0[:, None] + cands >= lo) & (q0[:, None] + cands <= hi)
    val = np.where(feas, cc[:, None] * np.cos(cands) + ss[:, None] * np.sin(cands), -np.inf)
    k = np.argmax(val, -1)[:, None]
    best = np.take_along_axis(cands, k, -1)[:, 0]
    gain = np.take_along_axis(val, k, -1)[:, 0] - cc   # value at d = 0 is cc
    return np.where(gain > 0, best, 0.0)


def coordinate_step(model: Any, h: Handles, d: int, q: Array, axis: Array, pivot: Array, p: Array,
                    rh: Array, tg: Array, rt: Array) -> None:
    """Set DoF ``d`` of every problem in the batch to its exact constrained optimum (in place).

    ``q`` (B, D); ``axis``/``pivot`` (B, D, 3) from the FK at the start of the sweep; ``p`` (B, H, 3) and ``rh``
    (B, H, 3, 3) the handles' current tips and frames (updated); ``tg`` (B, H, 3), ``rt`` (B, H, 3, 3) targets.
    """
    if not model.active[d] or not model.lower[d] < model.upper[d]:
        return
    aff = model.affects[h.bones, d]                        # (H,)
    if not aff.any():
        return
    w = (h.sw ** 2) * aff
    wr = (h.sw_rot ** 2) * aff
    a = axis[:, d, :]                                     # (B, 3)
    lo, hi = model.lower[d], model.upper[d]
    if model.kind[d] == ROTATION:
        r = pivot[:, d, None, :]
        u = p - r
        v = tg - r
        ah = a[:, None, :]
        up = u - np.einsum("bhi,bhi->bh", u, ah)[..., None] * ah
        vp = v - np.einsum("bhi,bhi->bh", v, ah)[..., None] * ah
        cc = np.einsum("h,bhi,bhi->b", w, up, vp)
        ss = np.einsum("h,bhi,bhi->b", w, np.cross(up, vp), np.broadcast_to(ah, up.shape))
        if wr.any():
            ak = a[:, None, :, None]                       # columns of the frames: (B, H, 3, 3) axis index -2
            cp = rh - np.einsum("bhik,bhi->bhk", rh, a[:, None, :])[:, :, None, :] * ak
            tp = rt - np.einsum("bhik,bhi->bhk", rt, a[:, None, :])[:, :, None, :] * ak
            cc = cc + np.einsum("h,bhik,bhik->b", wr, cp, tp)
            cr = np.cross(cp, tp, axis=-2)
            ss = ss + np.einsum("h,bhik,bi->b", wr, cr, a)
        q0 = q[:, d].copy()
        best = best_angle(cc, ss, q0, lo, hi)
        q[:, d] = np.clip(q0 + best, lo, hi)
        step = q[:, d] - q0
        c, s = np.cos(step), np.sin(step)
        ab = np.broadcast_to(a[:, None, :], p.shape)
        p[:, aff] = r[:, 0, None, :] + _rotate(u[:, aff], ab[:, aff], c[:, None], s[:, None])
        if h.has_rot.any():
            cols = np.swapaxes(rh[:, aff], -1, -2)          # (B, Ha, 3 columns, 3)
            ac = np.broadcast_to(a[:, None, None, :], cols.shape)
            rot = _rotate(cols, ac, c[:, None, None], s[:, None, None])
            rh[:, aff] = np.swapaxes(rot, -1, -2)
    else:
        wsum = w.sum()
        if wsum <= 0:
            return
        delta = np.einsum("h,bhi,bi->b", w, tg - p, a) / wsum
        q0 = q[:, d].copy()
        q[:, d] = np.clip(q0 + delta, lo, hi)
        step = q[:, d] - q0
        p[:, aff] += (a * step[:, None])[:, None, :]


def _loss(h: Handles, p: Array, rh: Array, tg: Array, rt: Array) -> Array:
    f: Array = 0.5 * np.einsum("h,bhi->b", h.sw ** 2, (p - tg) ** 2)
    if h.has_rot.any():
        f = f + 0.5 * np.einsum("h,bhik->b", h.sw_rot ** 2, (rh - rt) ** 2)
    return f


def _err(prob: Any, h: Handles, p: Array, rh: Array, tg: Array, rt: Array) -> tuple[Array, Array]:
    ep = np.where(h.sw > 0, np.linalg.norm(p - tg, axis=-1), 0.0).max(-1)
    eo = np.where(h.sw_rot > 0, np.linalg.norm((rh - rt).reshape(*rh.shape[:-2], 9), axis=-1), 0.0).max(-1)
    return ep, eo


def run(prob: Any, *, steps: int, record_history: bool = False, restarts: int = 4,
        seed: int = 0) -> tuple[Array, Array, Array, Array, Array | None]:
    """CCD sweeps on the flattened batch; ``steps`` counts sweeps."""
    m = prob.dofs
    kin = prob.kin
    b, nd = prob.q0.shape
    q = prob.q0.copy()
    h0 = prob.handles
    n_steps = np.zeros(b, dtype=np.int64)
    status = np.full(b, 1, dtype=np.int64)
    running = np.ones(b, dtype=bool)
    n_restart = np.zeros(b, dtype=np.int64)
    hist = np.zeros((b, steps + 1 if record_history else 0))
    rng = np.random.default_rng(seed)
    wr_, _, _, _, tips = dof_frames(kin, q)
    f = _loss(h0, tips[:, h0.bones], wr_[:, h0.bones], h0.targets, h0.rot_targets)
    best_f, best_q = f.copy(), q.copy()
    if record_history:
        hist[:] = f[:, None]
    while running.any():
        idx = np.flatnonzero(running)
        hs = _sub(prob, idx)
        qi = q[idx]
        wr, _, axis, pivot, tips = dof_frames(kin, qi, idx)
        p = tips[:, hs.bones].copy()
        rh = wr[:, hs.bones].copy()
        ep, eo = _err(prob, hs, p, rh, hs.targets, hs.rot_targets)
        conv = (ep <= prob.tol) & (eo <= prob.rot_tol)
        best_q[idx[conv]] = qi[conv]
        best_f[idx[conv]] = f[idx[conv]]
        status[idx[conv]] = 0
        running[idx[conv]] = False
        over = ~conv & (n_steps[idx] >= steps)
        running[idx[over]] = False
        go = ~conv & ~over
        if not go.any():
            break
        idx = idx[go]
        qi, axis, pivot, p, rh = qi[go], axis[go], pivot[go], p[go], rh[go]
        tg, rt = hs.targets[go], hs.rot_targets[go]
        for d in range(nd - 1, -1, -1):
            coordinate_step(m, hs, d, qi, axis, pivot, p, rh, tg, rt)
        fn = _loss(hs, p, rh, tg, rt)
        fo = f[idx]
        n_steps[idx] += 1
        q[idx] = qi
        f[idx] = np.minimum(fn, fo)
        better = f[idx] < best_f[idx]
        best_f[idx[better]] = f[idx[better]]
        best_q[idx[better]] = q[idx[better]]
        if record_history:
            ok = n_steps[idx] <= steps
            hist[idx[ok], n_steps[idx[ok]]] = best_f[idx[ok]]
        stalled = (fo - fn) <= 1e-12 * np.maximum(fo, 1e-300)
        ep, eo = _err(prob, hs, p, rh, tg, rt)
        stalled &= ~((ep <= prob.tol) & (eo <= prob.rot_tol))
        if stalled.any():
            tidx = idx[stalled]
            can = (n_restart[tidx] < restarts) & ~prob.provably_out[tidx]
            done = tidx[~can]
            status[done] = STALLED
            running[done] = False
            q[done] = best_q[done]
            f[done] = best_f[done]
            ridx = tidx[can]
            if ridx.size:
                n_restart[ridx] += 1
                q[ridx] = _random_q(prob, q[ridx], rng, n_restart[ridx] == 1)
                hr = _sub(prob, ridx)
                wr2, _, _, _, t2 = dof_frames(kin, q[ridx], ridx)
                f[ridx] = _loss(hr, t2[:, hr.bones], wr2[:, hr.bones], hr.targets, hr.rot_targets)
    if record_history:
        for i in range(b):
            hist[i, n_steps[i] + 1:] = best_f[i]
    return best_q, best_f, n_steps, status, hist if record_history else None
