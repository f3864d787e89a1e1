"""Damped least squares (Levenberg-Marquardt) with adaptive damping, projected limits and random restarts.

Each iteration solves ``(J^T J + mu I) dq = -J^T r`` with ``mu = lambda |J|_F^2 / n`` on the *free* DoFs (a DoF sitting on a
limit with the gradient pushing outward is held: an active set), clips ``q + dq`` into the limits and evaluates
the loss.  A step that lowers the loss is accepted and the damping shrinks (x 0.25); otherwise the step is
rejected, the pose kept and the damping grows (x 8), so the loss never increases.  A tiny *fixed* damping would
oscillate on unreachable targets; the adaptive one converges to the closest point.

When the solver stalls above tolerance (projected gradient ~0, e.g. the straight singular chain where the
gradient is exactly zero, no decrease, or less than 1 % decrease over 6 steps) it restarts, like TRAC-IK: first from a small random
perturbation of the current pose, then from uniformly random in-limit poses; the best pose over all attempts is
returned.  Targets that are provably out of reach (farther from the chain's fixed origin than the chain is long)
skip the restarts and end as UNREACHABLE.
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ... import backend as _backend
from ...errors import InvalidInputError
from ...rig.dofs import ROTATION
from .._model import Handles
from ..objective import residuals

Array = NDArray[Any]

# damping at the start and after a restart (relative to |J|_F^2 / n), and the stall window: less than PROGRESS
# relative decrease of the loss over WINDOW steps counts as stalled (tuned on the benchmark arm and ball chain;
# the compiled kernel uses the same numbers)
LAM0 = 1e-2
WINDOW = 6
PROGRESS = 1e-2
STALLED = 3  # animkit.ik.IKStatus.STALLED (solve.finish turns it into UNREACHABLE when that is proven)

#: The compiled damped-least-squares family (:mod:`animkit.ik._dls_numba`, FK from :mod:`animkit.rig.kernels`);
#: a unit of work is one problem x one DoF.  Measured by ``python benchmarks/run.py backend`` (one full-body solve
#: of the 31-joint CMU skeleton, 96 DoFs, 4 handles, whole ``ik.solve`` calls) on the shared 2-core machine at
#: load ~4.5: numpy 9.5e-5 s and numba 1.2e-5 s per unit, 41 s to compile cold (with the rig's walk and FK),
#: 0.07 s to load from numba's disk cache beyond numba's runtime start (``backend.RUNTIME_SECONDS``, paid once per
#: process).
DLS_KERNEL = _backend.Kernel(
    name="ik.dls", module="animkit.ik._dls_numba", numpy_seconds=9.5e-5, numba_seconds=1.2e-5, compile_seconds=41.0,
    load_seconds=0.07, min_work=0.0)


_compiled: Any = None  # (animkit.ik._dls_numba, animkit.rig.kernels) once imported: they import numba


def _kernels() -> Any:
    return _modules()[0]


def _modules() -> Any:
    global _compiled
    if _compiled is None:  # only once the policy chose numba
        from ...rig import kernels as rig_kernels
        from .. import _dls_numba

        _compiled = (_dls_numba, rig_kernels)
    return _compiled


def _work(prob: Any, steps: int) -> float:
    """Work of a solve in units of :data:`DLS_KERNEL`: problems x DoFs (none when no step may be taken)."""
    return float(prob.n * max(prob.dofs.n_dofs, 1)) if steps > 0 else 0.0


def run(prob: Any, *, steps: int, record_history: bool = False, restarts: int = 20, seed: int = 0,
        parallel: bool | None = None) -> tuple[Any, ...]:
    """Solve the flattened batch ``prob``; returns ``q`` (B, D), loss, steps, status and the history, and from
    the compiled kernel also the bone frames (B, J, 4, 4) of the returned poses (so :func:`finish` needs no FK).

    The compiled kernel or the numpy twin is chosen by :mod:`animkit.backend` (``solve(..., backend=)``).
    """
    if restarts < 0:
        raise InvalidInputError(f"restarts must be >= 0, got {restarts}")
    if _backend.choose(DLS_KERNEL, _work(prob, steps), prob.kin.backend) == "numba":
        return _run_numba(prob, steps, record_history, restarts, seed, parallel)
    return _run_numpy(prob, steps, record_history, restarts, seed)


def _kernel_args(prob: Any) -> tuple[Any, ...]:
    """The rig and problem arrays of the compiled kernels (see :mod:`animkit.ik._dls_numba`); the rig's part is
    built once per skeleton (cached on its DoF model)."""
    m = prob.dofs
    h = prob.handles

    def rig_args() -> tuple[Any, ...]:
        ip, fp, dp, js = _modules()[1].params(m)
        return (ip, fp, dp, js, np.ascontiguousarray(m.extents), np.ascontiguousarray(m.affects), m.active,
                m.lower, m.upper, np.zeros((1, m.n_joints, 3)))

    ip, fp, dp, js, ext, aff, act, lo, hi, no_t = m.memo(("ik.dls", "kernel args"), rig_args)
    t = prob.kin.translations
    has_t = t is not None or m.reads_translations
    tb = np.ascontiguousarray(t, dtype=float) if t is not None else no_t
    return (h.targets, h.rot_targets, h.bones, h.sw, h.sw_rot, bool(h.has_rot.any()), ip, fp, dp, js, ext, aff,
            act, lo, hi, tb, t is not None, has_t)


def _run_numba(prob: Any, steps: int, record_history: bool, restarts: int, seed: int,
               parallel: bool | None) -> tuple[Array, Array, Array, Array, Array | None, Array]:
    k = _kernels()
    b = prob.n
    q = prob.q0.copy()
    hist = np.zeros((b, steps + 1 if record_history else 0))
    out_f = np.empty(b)
    out_s = np.empty(b, dtype=np.int64)
    out_st = np.empty(b, dtype=np.int64)
    # threads pay off only with cores to spare: on 2 shared cores the threaded kernel measured slower than one
    # thread (the benchmark reports both), so "auto" uses them from 256 problems on machines with > 2 cores
    use_par = (b >= 256 and (os.cpu_count() or 1) > 2 and _backend.use_threads(b, 256)) if parallel is None \
        else bool(parallel)
    fn = k.lm_batch_parallel if use_par else k.lm_batch
    frames = np.empty((b, prob.dofs.n_joints, 4, 4))
    fn(q, *_kernel_args(prob), int(steps), float(prob.tol), float(prob.rot_tol), int(restarts), int(seed),
       prob.provably_out, float(prob.dofs.size), hist, out_f, out_s, out_st, frames)
    return q, out_f, out_s, out_st, hist if record_history else None, frames


def run_sequence(prob: Any, steps: int, restarts: int,
                 seed: int) -> tuple[Array, Array, Array, Array, Array | None]:
    """Frames in order, each warm-started from the previous frame's solution (IK-driven animation).

    ``prob`` holds one problem per frame (its start pose is the first frame's); returns ``q`` (F, D), loss,
    steps and status per frame, and the bone frames (F, J, 4, 4) of the solutions from the compiled kernel
    (None from numpy).  Compiled (one call for the whole sequence) or numpy, by the backend policy.
    """
    nf = prob.n
    out_f = np.empty(nf)
    out_s = np.empty(nf, dtype=np.int64)
    out_st = np.empty(nf, dtype=np.int64)
    if _backend.choose(DLS_KERNEL, _work(prob, steps), prob.kin.backend) == "numba":
        q = np.repeat(prob.q0[:1], nf, axis=0)
        frames = np.empty((nf, prob.dofs.n_joints, 4, 4))
        _kernels().lm_sequence(q, *_kernel_args(prob), int(steps), float(prob.tol), float(prob.rot_tol),
                               int(restarts), int(seed), prob.provably_out, float(prob.dofs.size),
                               np.zeros((nf, 0)), out_f, out_s, out_st, frames)
        return q, out_f, out_s, out_st, frames
    q = np.empty((nf, prob.dofs.n_dofs))
    prev = prob.q0[:1]
    for f in range(nf):  # warm starts chain the frames: sequential by nature (numpy fallback only)
        sub = prob.sub(slice(f, f + 1), np.array(prev, dtype=float))
        qf, lf, sf, stf, _ = _run_numpy(sub, steps, False, restarts, seed + f)
        q[f], out_f[f], out_s[f], out_st[f] = qf[0], lf[0], sf[0], stf[0]
        prev = qf
    return q, out_f, out_s, out_st, None


def _errors(prob: Any, r: Array) -> tuple[Array, Array]:
    h = prob.handles
    b = r.shape[0]
    rp = r[:, : 3 * h.n].reshape(b, h.n, 3)
    with np.errstate(divide="ignore", invalid="ignore"):
        ep = np.where(h.sw > 0, np.linalg.norm(rp, axis=-1) / np.where(h.sw > 0, h.sw, 1.0), 0.0).max(-1)
        if r.shape[1] > 3 * h.n:
            ro = r[:, 3 * h.n:].reshape(b, h.n, 9)
            eo = np.where(h.sw_rot > 0, np.linalg.norm(ro, axis=-1) / np.where(h.sw_rot > 0, h.sw_rot, 1.0),
                          0.0).max(-1)
        else:
            eo = np.zeros(b)
    return ep, eo


def _sub(prob: Any, idx: NDArray[np.int64]) -> Handles:
    h = prob.handles
    return Handles(bones=h.bones, targets=h.targets[idx], sw=h.sw, has_rot=h.has_rot,
                   rot_targets=h.rot_targets[idx], sw_rot=h.sw_rot)


def _random_q(prob: Any, q: Array, rng: np.random.Generator, small: NDArray[np.bool_]) -> Array:
    m = prob.dofs
    lo, hi = m.lower, m.upper
    rot = m.kind == ROTATION
    a0 = np.where(rot, np.maximum(lo, -np.pi), q)
    b0 = np.where(rot, np.minimum(hi, np.pi), q)
    bad = a0 > b0
    a0, b0 = np.where(bad, lo, a0), np.where(bad, hi, b0)
    uni = a0 + (b0 - a0) * rng.random(q.shape)
    scale = np.where(rot, 1.0, m.size)
    pert = q + 0.1 * (2 * rng.random(q.shape) - 1) * scale
    out = np.where(small[:, None], pert, uni)
    out = np.where(m.active, np.clip(out, lo, hi), q)
    return out


def _run_numpy(prob: Any, steps: int, record_history: bool, restarts: int,
               seed: int) -> tuple[Array, Array, Array, Array, Array | None]:
    """The same algorithm as the compiled kernel, advancing all problems together (batched einsum + solve).

    The Levenberg system is solved in DoF space here; the compiled kernel switches to the equivalent
    residual-space form when there are fewer residuals than DoFs (same step up to rounding).
    """
    m = prob.dofs
    kin = prob.kin
    b, nd = prob.q0.shape
    act = m.active
    lo, hi = m.lower, m.upper
    q = prob.q0.copy()
    r, _, _ = residuals(kin, prob.handles, q, jac=False)
    f = 0.5 * np.einsum("bm,bm->b", r, r)
    best_q, best_f = q.copy(), f.copy()
    lam = np.full(b, LAM0)
    stall = np.zeros(b, dtype=np.int64)
    n_restart = np.zeros(b, dtype=np.int64)
    polished = np.zeros(b, dtype=bool)
    ck_f = f.copy()
    ck_step = np.zeros(b, dtype=np.int64)
    n_steps = np.zeros(b, dtype=np.int64)
    status = np.full(b, 1, dtype=np.int64)
    running = np.ones(b, dtype=bool)
    hist = np.zeros((b, steps + 1 if record_history else 0))
    if record_history:
        hist[:] = f[:, None]
    rng = np.random.default_rng(seed)
    gtol = 1e-13 * m.size * m.size
    eye = np.eye(nd)
    while running.any():
        idx = np.flatnonzero(running)
        hs = _sub(prob, idx)
        qi = q[idx]
        ri, ji, _ = residuals(kin, hs, qi, idx)
        assert ji is not None
        ep, eo = _errors(prob, ri)
        conv = (ep <= prob.tol) & (eo <= prob.rot_tol)
        upd = conv & (f[idx] <= best_f[idx])
        best_f[idx[upd]] = f[idx[upd]]
        best_q[idx[upd]] = qi[upd]
        status[idx[conv]] = 0
        running[idx[conv]] = False
        out_of_steps = ~conv & (n_steps[idx] >= steps)
        running[idx[out_of_steps]] = False
        go = ~conv & ~out_of_steps
        if not go.any():
            continue
        idx, qi, ri, ji = idx[go], qi[go], ri[go], ji[go]
        g = np.einsum("bmd,bm->bd", ji, ri)
        a = np.einsum("bmd,bme->bde", ji, ji)
        free = act & (lo < hi) & ~((qi <= lo) & (g > 0)) & ~((qi >= hi) & (g < 0))
        gmax = np.where(free, np.abs(g), 0.0).max(-1) if nd else np.zeros(len(idx))
        stalled = gmax <= gtol
        st = ~stalled
        if st.any():
            sidx = idx[st]
            n_steps[sidx] += 1
            fa = free[st]
            aa = a[st]
            tr = np.trace(aa, axis1=-2, axis2=-1)
            mu = lam[sidx] * (tr / max(nd, 1) + 1e-30 * m.size * m.size) + 1e-300
            ff = fa[:, :, None] & fa[:, None, :]
            mat = np.where(ff, aa, 0.0)
            diag = np.diagonal(aa, axis1=-2, axis2=-1)
            dvals = np.where(fa, diag + mu[:, None], 1.0)
            mat = mat * (1 - eye) + dvals[:, :, None] * eye
            rhs = np.where(fa, -g[st], 0.0)
            dq = np.linalg.solve(mat, rhs[..., None])[..., 0]
            qs = qi[st]
            fin = np.isfinite(dq).all(-1)
            qn = np.where(fa & fin[:, None], np.clip(qs + np.where(np.isfinite(dq), dq, 0.0), lo, hi), qs)
            hsub = _sub(prob, sidx)
            rn, _, _ = residuals(kin, hsub, qn, sidx, jac=False)
            fn = 0.5 * np.einsum("bm,bm->b", rn, rn)
            fo = f[sidx]
            acc = np.isfinite(fn) & (fn < fo)
            tiny = acc & (fo - fn <= 1e-14 * fo)
            stall[sidx] = np.where(acc, np.where(tiny, stall[sidx] + 1, 0), stall[sidx])
            aidx = sidx[acc]
            q[aidx] = qn[acc]
            f[aidx] = fn[acc]
            lam[aidx] = np.maximum(lam[aidx] * 0.25, 1e-10)
            ridx = sidx[~acc]
            lam[ridx] *= 8.0
            better = f[sidx] < best_f[sidx]
            best_f[sidx[better]] = f[sidx[better]]
            best_q[sidx[better]] = q[sidx[better]]
            dn = np.abs(qn - qs).max(-1) if nd else np.zeros(len(sidx))
            give_up = (~acc & ((lam[sidx] > 1e10) | (dn < 1e-15))) | (stall[sidx] >= 4)
            stalled[np.flatnonzero(st)[give_up]] = True
            if record_history:
                ok = n_steps[sidx] <= steps
                hist[sidx[ok], n_steps[sidx[ok]]] = best_f[sidx[ok]]
        window = np.zeros(len(idx), dtype=bool)
        chk = n_steps[idx] - ck_step[idx] >= WINDOW
        if chk.any():
            cidx = idx[chk]
            window[chk] = f[cidx] > (1.0 - PROGRESS) * ck_f[cidx]
            ck_f[cidx] = f[cidx]
            ck_step[cidx] = n_steps[cidx]
        trig = stalled | window
        if trig.any():
            tidx = idx[trig]
            tst = stalled[trig]
            can = (n_restart[tidx] < restarts) & ~prob.provably_out[tidx]
            pol = ~can & (f[tidx] > best_f[tidx]) & ~polished[tidx]
            done = ~can & ~pol & tst
            status[tidx[done]] = STALLED
            running[tidx[done]] = False
            ridx = tidx[can]
            if ridx.size:
                n_restart[ridx] += 1
                q[ridx] = _random_q(prob, q[ridx], rng, n_restart[ridx] == 1)
            pidx = tidx[pol]
            polished[pidx] = True
            q[pidx] = best_q[pidx]
            widx = np.concatenate([ridx, pidx])
            if widx.size:
                rr, _, _ = residuals(kin, _sub(prob, widx), q[widx], widx, jac=False)
                f[widx] = 0.5 * np.einsum("bm,bm->b", rr, rr)
                lam[widx] = LAM0
                stall[widx] = 0
                ck_f[widx] = f[widx]
                ck_step[widx] = n_steps[widx]
    if record_history:
        for i in range(b):
            hist[i, n_steps[i] + 1:] = best_f[i]
    return best_q, best_f, n_steps, status, hist if record_history else None
