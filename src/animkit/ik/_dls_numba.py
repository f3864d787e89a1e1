"""Compiled (numba) Levenberg-Marquardt kernel: one problem per loop iteration, scalar code, no allocation in the
inner loops.  The algorithm is exactly the one of :func:`animkit.ik.solvers.dls._run_numpy` (one trial step per
iteration, the same damping schedule, active-set limits, stall detection and restarts); the tests check the two
agree.  Forward kinematics is the rig's compiled walk (:func:`animkit.rig.kernels.walk`), called once per trial
step.  Imported only when the backend policy chose numba.

Rig arguments (see :func:`animkit.ik.solvers.dls._kernel_args`): ``ip, fp, dp, js`` from
:func:`animkit.rig.kernels.params`; ``ext`` (J, 3) bone extents; ``aff`` (J, D) DoF d moves bone i; ``act``,
``lo``, ``hi`` (D,); ``tb`` (B or 1, J, 3) held translations (``per_t``: one row per problem); ``has_t``: FK reads
translations (held ones or a free joint's).
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from ..rig.kernels import walk

CONVERGED, MAX_STEPS, UNREACHABLE, STALLED = 0, 1, 2, 3


@njit(cache=True)
def _fk(q, dp, ip, fp, js, ext, pose, trans, cs, sn, has_t, F, AX, PV, tips):  # pragma: no cover
    """Scatter the DoF vector ``q`` into the pose / translation scratch, run the rig's walk into ``F`` (J, 4, 4),
    ``AX``/``PV`` (D, 3), and the bone tips into ``tips`` (J, 3)."""
    for d in range(q.shape[0]):
        j = dp[d, 3]
        if dp[d, 0] == 2:
            trans[j, dp[d, 1]] = q[d]
        else:
            pose[j, dp[d, 2]] = q[d]
            if dp[d, 0] == 0:
                cs[j, dp[d, 2]] = np.cos(q[d])
                sn[j, dp[d, 2]] = np.sin(q[d])
    walk(cs, sn, pose, trans, has_t, ip, fp, dp, js, F, AX, PV, True)
    for j in range(ip.shape[0]):
        for a in range(3):
            tips[j, a] = F[j, a, 3] + F[j, a, 0] * ext[j, 0] + F[j, a, 1] * ext[j, 1] + F[j, a, 2] * ext[j, 2]


@njit(cache=True)
def _resid(hb, tg, sw, rt, swr, any_rot, F, tips, r):  # pragma: no cover
    nh = hb.shape[0]
    for h in range(nh):
        i = hb[h]
        for a in range(3):
            r[3 * h + a] = sw[h] * (tips[i, a] - tg[h, a])
    if any_rot:
        base = 3 * nh
        for h in range(nh):
            i = hb[h]
            for a in range(3):
                for k in range(3):
                    r[base + 9 * h + 3 * a + k] = swr[h] * (F[i, a, k] - rt[h, a, k])
    f = 0.0
    for m in range(r.shape[0]):
        f += r[m] * r[m]
    return 0.5 * f


@njit(cache=True)
def _jac(hb, sw, swr, any_rot, aff, dp, F, tips, AX, PV, Jm):  # pragma: no cover
    nh = hb.shape[0]
    nd = dp.shape[0]
    for h in range(nh):
        i = hb[h]
        for d in range(nd):
            if not aff[i, d]:
                for a in range(3):
                    Jm[3 * h + a, d] = 0.0
                continue
            ax, ay, az = AX[d, 0], AX[d, 1], AX[d, 2]
            if dp[d, 0] == 0:
                dx = tips[i, 0] - PV[d, 0]
                dy = tips[i, 1] - PV[d, 1]
                dz = tips[i, 2] - PV[d, 2]
                Jm[3 * h, d] = sw[h] * (ay * dz - az * dy)
                Jm[3 * h + 1, d] = sw[h] * (az * dx - ax * dz)
                Jm[3 * h + 2, d] = sw[h] * (ax * dy - ay * dx)
            else:
                Jm[3 * h, d] = sw[h] * ax
                Jm[3 * h + 1, d] = sw[h] * ay
                Jm[3 * h + 2, d] = sw[h] * az
    if any_rot:
        base = 3 * nh
        for h in range(nh):
            i = hb[h]
            for d in range(nd):
                use = aff[i, d] and dp[d, 0] == 0
                ax, ay, az = AX[d, 0], AX[d, 1], AX[d, 2]
                for k in range(3):
                    cx, cy, cz = F[i, 0, k], F[i, 1, k], F[i, 2, k]
                    if use:
                        Jm[base + 9 * h + 0 + k, d] = swr[h] * (ay * cz - az * cy)
                        Jm[base + 9 * h + 3 + k, d] = swr[h] * (az * cx - ax * cz)
                        Jm[base + 9 * h + 6 + k, d] = swr[h] * (ax * cy - ay * cx)
                    else:
                        Jm[base + 9 * h + 0 + k, d] = 0.0
                        Jm[base + 9 * h + 3 + k, d] = 0.0
                        Jm[base + 9 * h + 6 + k, d] = 0.0


@njit(cache=True)
def _chol(L, n):  # pragma: no cover
    """In-place lower Cholesky of the lower triangle of L[:n, :n]; False if not positive definite."""
    ok = True
    for a in range(n):
        for b in range(a + 1):
            s = L[a, b]
            for k in range(b):
                s -= L[a, k] * L[b, k]
            if a == b:
                if s <= 0.0:
                    ok = False
                    s = 1e-300
                L[a, a] = np.sqrt(s)
            else:
                L[a, b] = s / L[b, b]
    return ok


@njit(cache=True)
def _chol_solve(L, n, x):  # pragma: no cover
    for a in range(n):
        s = x[a]
        for k in range(a):
            s -= L[a, k] * x[k]
        x[a] = s / L[a, a]
    for a in range(n - 1, -1, -1):
        s = x[a]
        for k in range(a + 1, n):
            s -= L[k, a] * x[k]
        x[a] = s / L[a, a]


@njit(cache=True)
def _errors(hb, tg, sw, rt, swr, any_rot, F, tips):  # pragma: no cover
    """Largest position error and largest orientation error (Frobenius) over enabled handles."""
    ep = 0.0
    eo = 0.0
    for h in range(hb.shape[0]):
        i = hb[h]
        if sw[h] > 0.0:
            e = 0.0
            for a in range(3):
                e += (tips[i, a] - tg[h, a]) ** 2
            ep = max(ep, np.sqrt(e))
        if any_rot and swr[h] > 0.0:
            e = 0.0
            for a in range(3):
                for k in range(3):
                    e += (F[i, a, k] - rt[h, a, k]) ** 2
            eo = max(eo, np.sqrt(e))
    return ep, eo


@njit(cache=True)
def _copy_frames(src, dst):  # pragma: no cover
    for j in range(src.shape[0]):
        for a in range(4):
            for b in range(4):
                dst[j, a, b] = src[j, a, b]


@njit(cache=True)
def _lm_one(q, tg, rt, hb, sw, swr, any_rot, ip, fp, dp, js, ext, aff, act, lo, hi, t0, has_t, max_steps, tol,
            rot_tol, n_restarts, seed, provably_out, size, hist, best_frames):  # pragma: no cover
    """One problem; returns (loss, steps, status) and leaves the best pose in ``q`` and its bone frames
    (``local_from_bone``) in ``best_frames`` (J, 4, 4)."""
    nj = ip.shape[0]
    nd = q.shape[0]
    nh = hb.shape[0]
    m = 3 * nh + (9 * nh if any_rot else 0)
    pose = np.zeros((nj, 3))
    trans = np.empty((nj, 3))
    for j in range(nj):
        for a in range(3):
            trans[j, a] = t0[j, a]
    cs = np.ones((nj, 3))
    sn = np.zeros((nj, 3))
    WR = np.empty((nj, 4, 4))
    tips = np.empty((nj, 3))
    AX = np.empty((max(nd, 1), 3))
    PV = np.empty((max(nd, 1), 3))
    r = np.empty(m)
    WR2 = np.empty((nj, 4, 4))
    tips2 = np.empty((nj, 3))
    AX2 = np.empty((max(nd, 1), 3))
    PV2 = np.empty((max(nd, 1), 3))
    r2 = np.empty(m)
    Jm = np.zeros((m, max(nd, 1)))
    A = np.empty((nd, nd))
    L = np.empty((max(nd, m), max(nd, m)))
    y = np.empty(m)
    g = np.empty(nd)
    dq = np.empty(nd)
    qn = np.empty(nd)
    best_q = np.empty(nd)
    free = np.empty(nd, dtype=np.bool_)
    seeded = False
    for d in range(nd):
        if act[d]:
            q[d] = min(max(q[d], lo[d]), hi[d])
    _fk(q, dp, ip, fp, js, ext, pose, trans, cs, sn, has_t, WR, AX, PV, tips)
    f = _resid(hb, tg, sw, rt, swr, any_rot, WR, tips, r)
    best_f = f
    for d in range(nd):
        best_q[d] = q[d]
    _copy_frames(WR, best_frames)
    lam = 1e-2
    stall = 0
    restarts = 0
    polished = False
    ck_f = f
    ck_step = 0
    steps = 0
    status = MAX_STEPS
    nhist = hist.shape[0]
    if nhist > 0:
        hist[0] = f
    gtol = 1e-13 * size * size
    while True:
        ep, eo = _errors(hb, tg, sw, rt, swr, any_rot, WR, tips)
        if ep <= tol and eo <= rot_tol:
            if f <= best_f:
                best_f = f
                for d in range(nd):
                    best_q[d] = q[d]
                _copy_frames(WR, best_frames)
            status = CONVERGED
            break
        if steps >= max_steps:
            break
        _jac(hb, sw, swr, any_rot, aff, dp, WR, tips, AX, PV, Jm)
        gmax = 0.0
        tr = 0.0
        for d in range(nd):
            s = 0.0
            for k in range(m):
                s += Jm[k, d] * r[k]
            g[d] = s
        for a in range(nd):
            s = 0.0
            for k in range(m):
                s += Jm[k, a] * Jm[k, a]
            tr += s
            if m >= nd:
                A[a, a] = s
                for b in range(a):
                    s = 0.0
                    for k in range(m):
                        s += Jm[k, a] * Jm[k, b]
                    A[a, b] = s
        for d in range(nd):
            free[d] = act[d] and lo[d] < hi[d] and not (q[d] <= lo[d] and g[d] > 0.0) and not (q[d] >= hi[d] and g[d] < 0.0)
            if free[d]:
                gmax = max(gmax, abs(g[d]))
        stalled = gmax <= gtol
        if not stalled:
            steps += 1
            # Levenberg step (J^T J + mu I) dq = -J^T r on the free DoFs, mu = lam * |J|_F^2 / n + tiny;
            # solved in DoF space (n x n) or, when there are fewer residuals than DoFs, in residual space:
            # dq = -J^T (J J^T + mu I)^-1 r  (the same step, a smaller system)
            mu = lam * (tr / max(nd, 1) + 1e-30 * size * size) + 1e-300
            ok = True
            if m < nd:
                for a in range(m):
                    for b in range(a + 1):
                        s = 0.0
                        for d in range(nd):
                            if free[d]:
                                s += Jm[a, d] * Jm[b, d]
                        L[a, b] = s
                    L[a, a] += mu
                ok = _chol(L, m)
                for a in range(m):
                    y[a] = r[a]
                _chol_solve(L, m, y)
                for d in range(nd):
                    s = 0.0
                    if free[d]:
                        for a in range(m):
                            s -= Jm[a, d] * y[a]
                    dq[d] = s
            else:
                for a in range(nd):
                    for b in range(a + 1):
                        L[a, b] = A[a, b] if (free[a] and free[b]) else 0.0
                    L[a, a] = A[a, a] + mu if free[a] else 1.0
                ok = _chol(L, nd)
                for a in range(nd):
                    dq[a] = -g[a] if free[a] else 0.0
                _chol_solve(L, nd, dq)
            dn = 0.0
            for d in range(nd):
                if not np.isfinite(dq[d]):
                    ok = False
            for d in range(nd):
                qn[d] = min(max(q[d] + dq[d], lo[d]), hi[d]) if (free[d] and ok) else q[d]
                dn = max(dn, abs(qn[d] - q[d]))
            # trial state in the second set of buffers; swapped in when accepted
            _fk(qn, dp, ip, fp, js, ext, pose, trans, cs, sn, has_t, WR2, AX2, PV2, tips2)
            fn = _resid(hb, tg, sw, rt, swr, any_rot, WR2, tips2, r2)
            if ok and fn < f:
                WR, WR2 = WR2, WR
                AX, AX2 = AX2, AX
                PV, PV2 = PV2, PV
                tips, tips2 = tips2, tips
                r, r2 = r2, r
                if f - fn <= 1e-14 * f:
                    stall += 1
                else:
                    stall = 0
                f = fn
                for d in range(nd):
                    q[d] = qn[d]
                lam = max(lam * 0.25, 1e-10)
                if f < best_f:
                    best_f = f
                    for d in range(nd):
                        best_q[d] = q[d]
                    _copy_frames(WR, best_frames)
            else:
                lam *= 8.0
                if lam > 1e10 or dn < 1e-15:
                    stalled = True
            if nhist > 0 and steps < nhist:
                hist[steps] = best_f
            if stall >= 4:
                stalled = True
        window = False
        if steps - ck_step >= 6:
            window = f > (1.0 - 1e-2) * ck_f
            ck_f = f
            ck_step = steps
        if stalled or window:
            if restarts < n_restarts and not provably_out:
                if not seeded:  # seeding costs microseconds: only when a restart is needed
                    np.random.seed(seed)  # noqa: NPY002 - numba has only the legacy per-thread generator
                    seeded = True
                restarts += 1
                for d in range(nd):
                    if not act[d]:
                        continue
                    lod = lo[d]
                    hid = hi[d]
                    if restarts == 1:
                        v = q[d] + 0.1 * (2.0 * np.random.random() - 1.0) * (1.0 if dp[d, 0] == 0 else size)  # noqa: NPY002
                    elif dp[d, 0] == 0:
                        a0 = max(lod, -np.pi)
                        b0 = min(hid, np.pi)
                        if a0 > b0:
                            a0 = lod
                            b0 = hid
                        v = a0 + (b0 - a0) * np.random.random()  # noqa: NPY002
                    else:
                        v = q[d]
                    q[d] = min(max(v, lod), hid)
            elif f > best_f and not polished:
                # restarts used up: resume from the best pose found and polish it
                polished = True
                for d in range(nd):
                    q[d] = best_q[d]
            elif stalled:
                status = STALLED
                break
            else:
                continue
            _fk(q, dp, ip, fp, js, ext, pose, trans, cs, sn, has_t, WR, AX, PV, tips)
            f = _resid(hb, tg, sw, rt, swr, any_rot, WR, tips, r)
            lam = 1e-2
            stall = 0
            ck_f = f
            ck_step = steps
    for d in range(nd):
        q[d] = best_q[d]
    if nhist > 0:
        for k in range(min(steps + 1, nhist), nhist):
            hist[k] = best_f
    return best_f, steps, status


@njit(cache=True)
def lm_batch(q, tg, rt, hb, sw, swr, any_rot, ip, fp, dp, js, ext, aff, act, lo, hi, tb, per_t, has_t, max_steps,
             tol, rot_tol, n_restarts, seed, provably_out, size, hist, out_f, out_steps, out_status,
             out_frames):  # pragma: no cover
    for b in range(q.shape[0]):
        f, s, st = _lm_one(q[b], tg[b], rt[b], hb, sw, swr, any_rot, ip, fp, dp, js, ext, aff, act, lo, hi,
                           tb[b] if per_t else tb[0], has_t, max_steps, tol, rot_tol, n_restarts, seed + b,
                           provably_out[b], size, hist[b], out_frames[b])
        out_f[b] = f
        out_steps[b] = s
        out_status[b] = st


@njit(cache=True, parallel=True)
def lm_batch_parallel(q, tg, rt, hb, sw, swr, any_rot, ip, fp, dp, js, ext, aff, act, lo, hi, tb, per_t, has_t,
                      max_steps, tol, rot_tol, n_restarts, seed, provably_out, size, hist, out_f, out_steps,
                      out_status, out_frames):  # pragma: no cover
    for b in prange(q.shape[0]):
        f, s, st = _lm_one(q[b], tg[b], rt[b], hb, sw, swr, any_rot, ip, fp, dp, js, ext, aff, act, lo, hi,
                           tb[b] if per_t else tb[0], has_t, max_steps, tol, rot_tol, n_restarts, seed + b,
                           provably_out[b], size, hist[b], out_frames[b])
        out_f[b] = f
        out_steps[b] = s
        out_status[b] = st


@njit(cache=True)
def lm_sequence(q, tg, rt, hb, sw, swr, any_rot, ip, fp, dp, js, ext, aff, act, lo, hi, tb, per_t, has_t, max_steps,
                tol, rot_tol, n_restarts, seed, provably_out, size, hist, out_f, out_steps,
                out_status, out_frames):  # pragma: no cover
    """Frames in order, each warm-started from the previous frame's solution (IK-driven animation)."""
    for b in range(q.shape[0]):
        if b > 0:
            for d in range(q.shape[1]):
                q[b, d] = q[b - 1, d]
        f, s, st = _lm_one(q[b], tg[b], rt[b], hb, sw, swr, any_rot, ip, fp, dp, js, ext, aff, act, lo, hi,
                           tb[b] if per_t else tb[0], has_t, max_steps, tol, rot_tol, n_restarts, seed + b,
                           provably_out[b], size, hist[b], out_frames[b])
        out_f[b] = f
        out_steps[b] = s
        out_status[b] = st
