"""The lecture's solver: gradient descent ``q <- q - tau grad f(q)`` until the loss is under ``threshold`` (or every
handle is within ``tol``) or the ``steps`` run out.

``backtracking=False`` (as taught): a fixed ``tau``; the new pose is projected into the joint limits.  With a too
large tau the loss can grow: that is the method, not a bug; use backtracking for a guarantee.
``backtracking=True``: try ``tau``, halve it until the loss decreases (up to 40 halvings), double it after each
success; the loss never increases.

``tau`` defaults to ``1 / size^2`` (size = the rig's total bone length; for a rig of no length, the largest
start residual), which makes the step scale-free: the gradient is a length squared per radian.  Problems where the gradient vanishes above tolerance (the straight
chain aimed at its root, where the plain gradient is exactly zero) are detected and perturbed once; a stationary
pose above tolerance ends STALLED (UNREACHABLE where a reach bound proves it).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from ...errors import InvalidInputError
from ...rig.dofs import ROTATION
from ..objective import residuals
from .dls import STALLED, _errors, _sub

Array = NDArray[Any]


def run(prob: Any, *, steps: int, record_history: bool = False, tau: float | None = None,
        threshold: float | None = None, backtracking: bool = False, seed: int = 0,
        perturb: bool = True) -> tuple[Array, Array, Array, Array, Array | None]:
    """Gradient descent on the flattened batch; returns ``q``, loss, steps, status, history."""
    m = prob.dofs
    kin = prob.kin
    b, nd = prob.q0.shape
    if tau is not None and not (np.isfinite(float(tau)) and float(tau) > 0):
        raise InvalidInputError(f"tau must be finite and > 0, got {tau!r}")
    thr = None if threshold is None else float(threshold)
    if thr is not None and (not np.isfinite(thr) or thr < 0):
        raise InvalidInputError(f"threshold must be finite and >= 0, got {threshold!r}")
    act = m.active & (m.lower < m.upper)
    lo, hi = m.lower, m.upper
    q = prob.q0.copy()
    n_steps = np.zeros(b, dtype=np.int64)
    status = np.full(b, 1, dtype=np.int64)
    running = np.ones(b, dtype=bool)
    perturbed = np.zeros(b, dtype=bool)
    hist = np.zeros((b, steps + 1 if record_history else 0))
    r, _, _ = residuals(kin, prob.handles, q, jac=False)
    f = 0.5 * np.einsum("bm,bm->b", r, r)
    # tau = 1 / length^2 with the rig's size as the length; a rig of no length (every offset and extent 0, so
    # only root translations move a handle) takes the largest start residual instead: size's floor of 1e-12
    # made tau 1e24, and the steps diverged to infinite translations
    length = m.size if m.size > 1e-12 else max(float(np.sqrt(2.0 * f.max(initial=0.0))), 1e-12)
    t0 = 1.0 / (length * length) if tau is None else float(tau)
    taus = np.full(b, t0)
    best_f, best_q = f.copy(), q.copy()
    if record_history:
        hist[:] = f[:, None]
    rng = np.random.default_rng(seed)
    gtol = 1e-13 * m.size * m.size
    flat = np.zeros(b, dtype=np.int64)
    while running.any():
        idx = np.flatnonzero(running)
        ri, ji, _ = residuals(kin, _sub(prob, idx), q[idx], idx)
        assert ji is not None
        ep, eo = _errors(prob, ri)
        fi = 0.5 * np.einsum("bm,bm->b", ri, ri)
        conv = (ep <= prob.tol) & (eo <= prob.rot_tol)
        if thr is not None:
            conv |= fi <= thr
        status[idx[conv]] = 0
        running[idx[conv]] = False
        over = ~conv & (n_steps[idx] >= steps)
        running[idx[over]] = False
        go = ~conv & ~over
        if not go.any():
            break
        idx, qi, ri, ji, fi = idx[go], q[idx[go]], ri[go], ji[go], fi[go]
        g = np.einsum("bmd,bm->bd", ji, ri)
        # projected gradient: a DoF on a limit pushed outward does not move
        g = np.where(act & ~((qi <= lo) & (g > 0)) & ~((qi >= hi) & (g < 0)), g, 0.0)
        gmax = np.abs(g).max(-1) if nd else np.zeros(len(idx))
        zero = gmax <= gtol
        if zero.any():
            zidx = idx[zero]
            # exactly-zero gradient above tolerance: a singular configuration (or a true stationary point);
            # perturb once, then give up (STALLED)
            can = perturb & ~perturbed[zidx] & ~prob.provably_out[zidx]
            pidx = zidx[can]
            if pidx.size:
                perturbed[pidx] = True
                scale = np.where(m.kind == ROTATION, 1e-2, 1e-2 * m.size)
                qp = q[pidx] + scale * (2 * rng.random((pidx.size, nd)) - 1)
                q[pidx] = np.where(act, np.clip(qp, lo, hi), q[pidx])
                rr, _, _ = residuals(kin, _sub(prob, pidx), q[pidx], pidx, jac=False)
                f[pidx] = 0.5 * np.einsum("bm,bm->b", rr, rr)
            stop = zidx[~can]
            status[stop] = STALLED
            running[stop] = False
        nz = ~zero
        if not nz.any():
            continue
        idx, qi, g, fi = idx[nz], qi[nz], g[nz], fi[nz]
        n_steps[idx] += 1
        if not backtracking:
            qn = np.where(act, np.clip(qi - taus[idx, None] * g, lo, hi), qi)
            rn, _, _ = residuals(kin, _sub(prob, idx), qn, idx, jac=False)
            fn = 0.5 * np.einsum("bm,bm->b", rn, rn)
            q[idx] = qn
            f[idx] = fn
            still = np.abs(fi - fn) <= 1e-15 * np.maximum(fi, 1e-300)
            flat[idx] = np.where(still, flat[idx] + 1, 0)
        else:
            tries = np.zeros(len(idx), dtype=bool)
            cur_t = taus[idx].copy()
            qn = qi.copy()
            fn = fi.copy()
            pending = np.ones(len(idx), dtype=bool)
            for _ in range(40):
                if not pending.any():
                    break
                pi = np.flatnonzero(pending)
                qt = np.where(act, np.clip(qi[pi] - cur_t[pi, None] * g[pi], lo, hi), qi[pi])
                rt, _, _ = residuals(kin, _sub(prob, idx[pi]), qt, idx[pi], jac=False)
                ft = 0.5 * np.einsum("bm,bm->b", rt, rt)
                ok = ft < fi[pi]
                qn[pi[ok]] = qt[ok]
                fn[pi[ok]] = ft[ok]
                tries[pi[ok]] = True
                pending[pi[ok]] = False
                cur_t[pi[~ok]] *= 0.5
            taus[idx] = np.where(tries, cur_t * 2.0, cur_t)
            q[idx] = qn
            f[idx] = fn
            flat[idx] = np.where(tries & (fi - fn > 1e-15 * fi), 0, flat[idx] + 1)
        better = f[idx] < best_f[idx]
        best_f[idx[better]] = f[idx[better]]
        best_q[idx[better]] = q[idx[better]]
        stuck = idx[flat[idx] >= 5]
        status[stuck] = STALLED
        running[stuck] = False
        if record_history:
            hist[idx, n_steps[idx]] = best_f[idx]
    if record_history:
        for i in range(b):
            hist[i, n_steps[i] + 1:] = best_f[i]
    # fixed tau can overshoot: the returned pose is the best one visited (the loss reported is its loss)
    conv_now = status == 0
    best_q[conv_now] = q[conv_now]
    best_f[conv_now] = f[conv_now]
    return best_q, best_f, n_steps, status, hist if record_history else None
