"""FABRIK (Aristidou & Lasenby 2011) on joint positions, with the angle recovery that turns positions into a pose.

One iteration, for each handle in turn (several handles are handled sequentially, each on its chain root -> bone
-> tip):

1. take the chain's points from FK of the current pose (joint origins, then the bone tip) and its segment lengths;
2. FABRIK's backward pass (tip onto the target, each point pulled to its successor at the segment length) and
   forward pass (root back at its origin);
3. *angle recovery*, top-down along the chain: each joint's DoFs are set, by the exact constrained coordinate
   steps of :mod:`animkit.ik.solvers.ccd`, to swing its successor point onto the FABRIK position (two passes per
   joint; hinge, piston and limits respected, since only the joint's own DoFs move).

The recovered pose is FK-consistent, so limits hold exactly; its loss is compared with the previous one and the
iteration is accepted only when it decreased (the loss never increases).  A rejected iteration counts as a stall:
random restarts follow, as in the other solvers, then STALLED (UNREACHABLE where a reach bound proves it).
Orientation targets are not used by the position passes (they still count in the loss).  Pistons and translations keep their values in the FABRIK passes
(FABRIK assumes rigid segments) and move only through the recovery step.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from ...rig.dofs import ROTATION
from ..objective import Kinematics, dof_frames
from .ccd import _err, _loss, _rotate, best_angle
from .dls import STALLED, _random_q, _sub

Array = NDArray[Any]


def _unit(v: Array, fallback: Array) -> Array:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.where(n > 1e-15, v / np.where(n > 1e-15, n, 1.0), fallback)


def _chain(model: Any, bone: int) -> list[int]:
    out = []
    j = bone
    while j >= 0:
        out.append(j)
        j = int(model.parents[j])
    return out[::-1]


def _fabrik_points(x: Array, lengths: Array, target: Array, origin: Array, passes: int = 1) -> Array:
    """FABRIK passes on points x (B, n+1, 3), segment lengths (B, n); returns the new points."""
    x = x.copy()
    n = lengths.shape[1]
    for _ in range(passes):
        x[:, n] = target
        for k in range(n - 1, -1, -1):
            x[:, k] = x[:, k + 1] + lengths[:, k, None] * _unit(x[:, k] - x[:, k + 1], x[:, k] - x[:, k + 1])
        x[:, 0] = origin
        for k in range(n):
            x[:, k + 1] = x[:, k] + lengths[:, k, None] * _unit(x[:, k + 1] - x[:, k], x[:, k + 1] - x[:, k])
    return x


def _recover_joint(kin: Kinematics, q: Array, joint: int, succ: tuple[str, int], goal: Array) -> None:
    """Move joint ``joint``'s DoFs so that its successor point (``("origin", j)`` or ``("tip", j)``) approaches
    ``goal`` (B, 3)."""
    model = kin.dofs
    d0, d1 = int(model.joint_start[joint]), int(model.joint_start[joint + 1])
    if d0 == d1:
        return
    for _ in range(2):
        _, wt, axis, pivot, tips = dof_frames(kin, q)
        p = wt[:, succ[1]] if succ[0] == "origin" else tips[:, succ[1]]
        for d in range(d1 - 1, d0 - 1, -1):
            if not model.active[d] or not model.lower[d] < model.upper[d]:
                continue
            a = axis[:, d]
            lo, hi = model.lower[d], model.upper[d]
            q0 = q[:, d].copy()
            if model.kind[d] == ROTATION:
                r = pivot[:, d]
                u, v = p - r, goal - r
                up = u - np.einsum("bi,bi->b", u, a)[:, None] * a
                vp = v - np.einsum("bi,bi->b", v, a)[:, None] * a
                cc = np.einsum("bi,bi->b", up, vp)
                ss = np.einsum("bi,bi->b", np.cross(up, vp), a)
                q[:, d] = np.clip(q0 + best_angle(cc, ss, q0, lo, hi), lo, hi)
                st = q[:, d] - q0
                p = r + _rotate(u, a, np.cos(st), np.sin(st))
            else:
                q[:, d] = np.clip(q0 + np.einsum("bi,bi->b", goal - p, a), lo, hi)
                p = p + a * (q[:, d] - q0)[:, None]


def _iterate(kin: Kinematics, h: Any, q: Array) -> Array:
    """One FABRIK + recovery iteration for every handle (sequentially); returns the new DoF vectors."""
    q = q.copy()
    for k, bone in enumerate(h.bones):
        if h.sw[k] <= 0:
            continue
        ch = _chain(kin.dofs, int(bone))
        _, wt, _, _, tips = dof_frames(kin, q)
        x = np.concatenate([wt[:, ch], tips[:, int(bone), None]], axis=1)      # (B, n+1, 3)
        lengths = np.linalg.norm(np.diff(x, axis=1), axis=-1)
        xn = _fabrik_points(x, lengths, h.targets[:, k], x[:, 0])
        for i, j in enumerate(ch):
            # the successor point: the next chain joint's origin, or the handle bone's tip
            succ = ("origin", ch[i + 1]) if i + 1 < len(ch) else ("tip", int(bone))
            _recover_joint(kin, q, j, succ, xn[:, i + 1])
    return q


def run(prob: Any, *, steps: int, record_history: bool = False, restarts: int = 4,
        seed: int = 0) -> tuple[Array, Array, Array, Array, Array | None]:
    """FABRIK iterations on the flattened batch; ``steps`` counts iterations."""
    kin = prob.kin
    b = prob.n
    q = prob.q0.copy()
    n_steps = np.zeros(b, dtype=np.int64)
    status = np.full(b, 1, dtype=np.int64)
    running = np.ones(b, dtype=bool)
    n_restart = np.zeros(b, dtype=np.int64)
    hist = np.zeros((b, steps + 1 if record_history else 0))
    rng = np.random.default_rng(seed)

    def loss_err(idx: Array, qq: Array) -> tuple[Array, Array, Array]:
        hs = _sub(prob, idx)
        wr, _, _, _, tips = dof_frames(kin, qq, idx)
        p, rh = tips[:, hs.bones], wr[:, hs.bones]
        ep, eo = _err(prob, hs, p, rh, hs.targets, hs.rot_targets)
        return _loss(hs, p, rh, hs.targets, hs.rot_targets), ep, eo

    f, ep, eo = loss_err(np.arange(b), q)
    best_f, best_q = f.copy(), q.copy()
    if record_history:
        hist[:] = f[:, None]
    conv = (ep <= prob.tol) & (eo <= prob.rot_tol)
    status[conv] = 0
    running[conv] = False
    while running.any():
        idx = np.flatnonzero(running)
        over = n_steps[idx] >= steps
        running[idx[over]] = False
        idx = idx[~over]
        if not idx.size:
            break
        qn = _iterate(prob.sub(idx).kin, _sub(prob, idx), q[idx])
        fn, ep, eo = loss_err(idx, qn)
        n_steps[idx] += 1
        acc = fn < f[idx]
        q[idx[acc]] = qn[acc]
        f[idx[acc]] = fn[acc]
        better = f[idx] < best_f[idx]
        best_f[idx[better]] = f[idx[better]]
        best_q[idx[better]] = q[idx[better]]
        if record_history:
            ok = n_steps[idx] <= steps
            hist[idx[ok], n_steps[idx[ok]]] = best_f[idx[ok]]
        conv = acc & (ep <= prob.tol) & (eo <= prob.rot_tol)
        status[idx[conv]] = 0
        running[idx[conv]] = False
        stalled = ~conv & ~acc
        if stalled.any():
            tidx = idx[stalled]
            can = (n_restart[tidx] < restarts) & ~prob.provably_out[tidx]
            done = tidx[~can]
            status[done] = STALLED
            running[done] = False
            ridx = tidx[can]
            if ridx.size:
                n_restart[ridx] += 1
                q[ridx] = _random_q(prob, q[ridx], rng, n_restart[ridx] == 1)
                f[ridx] = loss_err(ridx, q[ridx])[0]
    if record_history:
        for i in range(b):
            hist[i, n_steps[i] + 1:] = best_f[i]
    return best_q, best_f, n_steps, status, hist if record_history else None
