"""Keyframe reduction with a bound on joint positions in space, and the greedy per-channel peer.

:func:`reduce_motion` fits few keys per channel (each joint's rotation, translation channels) so that no joint
(nor the tip of a leaf bone: head top, toes, fingers) moves more than ``tolerance`` from where the dense motion puts
it, in any original frame.  Per-channel value tolerances alone drift -- errors of a hip, a spine and a shoulder
add up at the hand -- so the per-channel tolerances are derived from the bound in space:

1. **Levers.**  A rotation error of angle ``e`` at joint ``j`` moves a point ``k`` below it by at most
   ``2 sin(e / 2) L[j, k]``, ``L`` the length of the chain from ``j`` to ``k``; a translation error moves its
   subtree by its own size.  Summed down the chain (triangle inequality through the mixed poses) this bounds
   every point's error in every frame: ``B[k, f] = sum_c L[c, k] err_c(f)``.
2. **Fit.**  Each channel starts with the tolerance that would alone reach the bound at its farthest point
   (``tolerance / max_k L[c, k]``).  Keys are placed by splitting: the first and last frames are keys; every
   segment whose worst frame is out of tolerance gets a key there, all segments of all channels at once, until
   none is.  Values at keys are the dense values, tangents the dense central-difference derivatives (so a key
   at every frame reproduces the motion exactly and the loop always ends).
3. **Allocate.**  The lever sum is pessimistic (errors of different joints rarely peak together, nor point
   the same way), so the channels are first tightened only until ``B <= relax * tolerance`` (default 3: divide
   the tolerance of every channel above an out-of-bound point by that point's excess, continue splitting).
   Then forward kinematics of the fitted channels measures the true error at every frame, and each point still
   out of tolerance gets a key at its worst frame in the channel that moves it most there, until no point is out
   (a few rounds; each round recomputes forward kinematics only for the frames whose curves changed).
   ``relax=1`` keeps the lever bound itself (which alone guarantees the tolerance).
4. **Verify.**  The output :class:`animkit.animation.Clip` is sampled at every original frame, run through
   forward kinematics and compared with the dense motion; the report gives the worst error (never above the
   tolerance) and the keys kept.

Long clips are split coarse to fine: the keys found on every fourth frame seed the full-rate pass, which then only
splits the segments that the skipped frames violate.

Per channel the cheapest kind that fits is kept: ``step`` (a constant channel, one key), ``linear`` (slerp for
rotations, glTF LINEAR), else ``hermite`` (cubic Hermite with C1 tangents; rotations as glTF CUBICSPLINE does
them: component-wise on hemisphere-continuous quaternions, then normalized), whichever needs fewer keys.

:func:`greedy_decimate` is the comparison peer, the per-channel decimation of gltf-transform's ``resample()``
(after three.js ``KeyframeTrack.optimize()``): walking the keys, a key is dropped when the interpolation (lerp /
slerp) between the last kept key and the next key reproduces it within ``tolerance`` in every component.  It
bounds nothing in space; the same report measures its worst joint error.

Clip channels are ``bones/<joint>/rotation`` (the joint rotation as forward kinematics applies it, x y z w) and
``bones/<joint>/translation`` (offset + translation, as BVH and glTF store them), named by one function,
:func:`bone_channel_path`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from ..errors import InvalidInputError
from ..rig.motion import Motion
from ..transforms import quat_normalize, quat_slerp, transform_points
from .body import body_height
from .filters import hemisphere_continuous

if TYPE_CHECKING:
    from ..animation import Clip

__all__ = ["KINDS", "ReduceReport", "bone_channel_path", "greedy_decimate", "motion_from_clip", "reduce_motion"]

Array = NDArray[Any]
BoolArray = NDArray[np.bool_]
KINDS = ("step", "linear", "hermite")


def bone_channel_path(bone: str, prop: str) -> str:
    """The clip channel path of a bone property (``"rotation"`` or ``"translation"``), from the channel grammar
    (:func:`animkit.animation.paths.bone_path`)."""
    from ..animation.paths import bone_path

    return bone_path(bone, prop)


@dataclass(frozen=True, eq=False)
class ReduceReport:
    """Outcome of :func:`reduce_motion` or :func:`greedy_decimate`, measured against the dense motion.

    Attributes
    ----------
    method : str
        ``"bounded"`` or ``"greedy"``.
    tolerance : float
        The bound asked for (file units), or for the greedy peer its per-value tolerance (quaternion components,
        file units for translations).
    keys : int
        Keys kept over all channels.
    dense_keys : int
        Keys of the dense motion (frames x channels).
    kinds : dict of str to int
        Channels per kind (``step`` / ``linear`` / ``hermite``).
    keys_per_channel : dict of str to int
    worst_error : float
        Largest joint / leaf-tip distance to the dense motion over all frames (file units).
    worst_point, worst_frame : str, int
        Where it is (a joint name, or ``"<joint>_End"`` for a leaf tip).
    bound : float
        Largest value of the lever bound ``B`` (file units; NaN for the greedy peer).
    body_height : float
    """

    method: str
    tolerance: float
    keys: int
    dense_keys: int
    kinds: dict[str, int]
    keys_per_channel: dict[str, int]
    worst_error: float
    worst_point: str
    worst_frame: int
    bound: float
    body_height: float

    @property
    def fraction(self) -> float:
        """Keys kept as a fraction of the dense keys."""
        return self.keys / max(self.dense_keys, 1)

    @property
    def worst_error_height(self) -> float:
        """``worst_error`` in body heights."""
        return self.worst_error / self.body_height


# ----------------------------------------------------------------------------------------- channels of a motion
@dataclass
class _Channels:
    """The motion's animated channels as dense arrays (rotations first)."""

    rot_joints: list[int]
    tr_joints: list[int]
    q: Array  # (R, F, 4) hemisphere-continuous joint rotations
    x: Array  # (T, F, 3) offset + translation
    dt: float

    @property
    def n(self) -> int:
        return len(self.rot_joints) + len(self.tr_joints)


def _channels(motion: Motion, q_all: Array) -> _Channels:
    skel = motion.skeleton
    rj = [j for j in range(skel.n_bones) if skel.dof_mask[j].any() and skel.joint_kinds[j] != "fixed"]
    F = motion.n_frames
    q = hemisphere_continuous(q_all[:, rj]).transpose(1, 0, 2) if rj else np.zeros((0, F, 4))
    tr = motion.translations
    tj = [] if tr is None else [j for j in range(skel.n_bones) if np.any(tr[:, j] != 0) or skel.parents[j] < 0]
    # translation channels hold the Motion's translation rows (added to the offsets), as the channel grammar says
    x = np.asarray(tr)[:, tj].transpose(1, 0, 2) if tj else np.zeros((0, F, 3))
    return _Channels(rj, tj, np.ascontiguousarray(q), np.ascontiguousarray(x), motion.frame_time)


def _points(skel: Any) -> tuple[list[int], list[int]]:
    """Measured points: every joint origin, and the tip of every leaf bone with an extent."""
    leaves = [j for j in range(skel.n_bones) if not skel.children[j] and np.linalg.norm(skel.extents[j]) > 0]
    return list(range(skel.n_bones)), leaves


def _levers(skel: Any, ch: _Channels) -> Array:
    """L (C, K): path length from each channel's joint to each measured point below it (1 for translations)."""
    joints, leaves = _points(skel)
    K = len(joints) + len(leaves)
    J = skel.n_bones
    off = np.linalg.norm(np.asarray(skel.offsets, dtype=float), axis=-1)
    # dist[a, b]: chain length from joint a down to joint b (inf when a is not an ancestor of b or b itself)
    dist = np.full((J, J), np.inf)
    for b in range(J):
        d = 0.0
        a = b
        while a >= 0:
            dist[a, b] = d
            d += off[a]
            a = int(skel.parents[a])
    ext = np.linalg.norm(np.asarray(skel.extents, dtype=float), axis=-1)
    lever = np.zeros((ch.n, K))
    for c, j in enumerate(ch.rot_joints):
        row = dist[j, joints]
        lever[c, :len(joints)] = np.where(np.isfinite(row), row, 0.0)
        tips = dist[j, leaves] + ext[leaves]
        lever[c, len(joints):] = np.where(np.isfinite(tips), tips, 0.0)
    for c, j in enumerate(ch.tr_joints):
        row = np.isfinite(dist[j, joints])
        lever[len(ch.rot_joints) + c, :len(joints)] = row
        lever[len(ch.rot_joints) + c, len(joints):] = np.isfinite(dist[j, leaves])
    return lever


# ----------------------------------------------------------------------------------------- vectorized fitting
def _neighbours(keys: BoolArray) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Previous key (<= f) and next key (>= f) of every frame, per channel (C, F)."""
    C, F = keys.shape
    idx = np.broadcast_to(np.arange(F), (C, F))
    prev = np.maximum.accumulate(np.where(keys, idx, 0), axis=1)
    nxt = np.minimum.accumulate(np.where(keys, idx, F - 1)[:, ::-1], axis=1)[:, ::-1]
    return prev, nxt


def _eval_at(kind: str, v: Array, m: Array, rows: NDArray[np.int64], frames: NDArray[np.int64],
             prev: NDArray[np.int64], nxt: NDArray[np.int64], dt: float, rotation: bool) -> Array:
    """Curve values (N, D) of channels ``rows`` at ``frames``, between their keys ``prev`` and ``nxt``."""
    v0, v1 = v[rows, prev], v[rows, nxt]
    span = (nxt - prev).astype(float)
    u = np.where(span > 0, (frames - prev) / np.where(span > 0, span, 1.0), 0.0)
    if kind == "step":
        return v0
    if kind == "linear":
        if rotation:
            return quat_slerp(v0, v1, u)
        result: Array = v0 + u[:, None] * (v1 - v0)
        return result
    h = (span * dt)[:, None]
    uu = u[:, None]
    u2, u3 = uu * uu, uu * uu * uu
    out = ((2 * u3 - 3 * u2 + 1) * v0 + (u3 - 2 * u2 + uu) * h * m[rows, prev] + (-2 * u3 + 3 * u2) * v1
           + (u3 - u2) * h * m[rows, nxt])
    return quat_normalize(out) if rotation else out


def _evaluate(kind: str, v: Array, m: Array, keys: BoolArray, dt: float, rotation: bool) -> Array:
    """Values (C, F, D) of the curves through ``v`` at the ``keys`` frames, at every frame."""
    C, F = keys.shape
    prev, nxt = _neighbours(keys)
    rows = np.repeat(np.arange(C), F)
    frames = np.tile(np.arange(F), C)
    return _eval_at(kind, v, m, rows, frames, prev.reshape(-1), nxt.reshape(-1), dt, rotation).reshape(v.shape)


def _chord(fit: Array, v: Array, rotation: bool) -> Array:
    """Error per value: chord ``2 sin(angle / 2)`` between unit quaternions, or the distance."""
    if not rotation:
        return np.asarray(np.linalg.norm(fit - v, axis=-1))
    d = np.minimum(np.abs(np.sum(fit * v, axis=-1)), 1.0)  # cos(angle / 2)
    return np.asarray(2.0 * np.sqrt(np.maximum(0.0, 1.0 - d * d)))


def _split(kind: str, v: Array, m: Array, keys: BoolArray, tol: Array, dt: float, rotation: bool,
           fit: Array | None = None, err: Array | None = None, max_iter: int = 2000
           ) -> tuple[BoolArray, Array, Array, BoolArray]:
    """Insert keys at the worst frame of every out-of-tolerance segment until none is.

    Returns the keys (C, F), the residual (C, F), the fitted values (C, F, D) and the frames (F,) whose fitted
    value changed.  ``fit`` / ``err`` are the current curve's values and residual when known.  After each
    insertion only the frames whose neighbouring keys changed are evaluated again.
    """
    keys = keys.copy()
    changed = np.zeros(v.shape[1], dtype=bool)
    if fit is None or err is None:
        changed[:] = True
        fit = _evaluate(kind, v, m, keys, dt, rotation)
        err = _chord(fit, v, rotation)
    else:
        fit, err = fit.copy(), err.copy()
    prev, nxt = _neighbours(keys)
    for _ in range(max_iter):
        bad = err > tol[:, None]
        if not bad.any():
            return keys, err, fit, changed
        # segments start at keys; the worst frame of each segment with a violation becomes a key
        flat_keys = np.flatnonzero(keys.reshape(-1))
        seg_max = np.maximum.reduceat(err.reshape(-1), flat_keys)
        seg_of = np.cumsum(keys.reshape(-1)) - 1
        cand = np.flatnonzero((err.reshape(-1) == seg_max[seg_of]) & bad.reshape(-1))
        _, first = np.unique(seg_of[cand], return_index=True)
        keys.reshape(-1)[cand[first]] = True
        new_prev, new_nxt = _neighbours(keys)
        rows, frames = np.nonzero((new_prev != prev) | (new_nxt != nxt))
        changed[frames] = True
        prev, nxt = new_prev, new_nxt
        val = _eval_at(kind, v, m, rows, frames, prev[rows, frames], nxt[rows, frames], dt, rotation)
        fit[rows, frames] = val
        err[rows, frames] = _chord(val, v[rows, frames], rotation)
    keys[:] = True  # pragma: no cover - a key at every frame reproduces the channel
    return keys, np.zeros_like(err), v.copy(), np.ones(v.shape[1], dtype=bool)


def _split_coarse_to_fine(kind: str, v: Array, m: Array, keys: BoolArray, tol: Array, dt: float,
                          rotation: bool, step: int = 4, min_frames: int = 200
                          ) -> tuple[BoolArray, Array, Array, BoolArray]:
    """:func:`_split` run first on every ``step``-th frame (keys found there seed the full-rate pass, which
    then only splits the segments that the skipped frames still violate): a similar key set for far fewer
    evaluations on long clips (every frame is still checked by the full-rate pass)."""
    F = v.shape[1]
    if F < min_frames * step:
        return _split(kind, v, m, keys, tol, dt, rotation)
    sub = np.arange(0, F, step)
    ck, _, _, _ = _split_coarse_to_fine(kind, v[:, sub], m[:, sub], keys[:, sub], tol, dt * step, rotation, step,
                                     min_frames)
    seeded = keys.copy()
    seeded[:, sub] |= ck
    return _split(kind, v, m, seeded, tol, dt, rotation)


def _tangents(v: Array, dt: float) -> Array:
    if v.shape[1] < 2:
        return np.zeros_like(v)
    return np.gradient(v, dt, axis=1)


@dataclass
class _Fit:
    kind: list[str]
    keys: BoolArray  # (C, F)
    err: Array  # (C, F) chord / distance residuals
    val: Array  # (C, F, D) fitted values at every frame
    dirty: BoolArray  # (F,) frames whose values changed since the last forward-kinematics check


def _fit_all(v: Array, tol: Array, dt: float, rotation: bool, kinds: Sequence[str], step: int = 4,
             min_frames: int = 200) -> _Fit:
    """Best kind per channel (fewest keys, ties to the simpler kind) with its keys, residual and values.

    On long clips the kinds compete on every ``step``-th frame only; the winner is then fitted at the full rate,
    seeded with its coarse keys.
    """
    C, F = v.shape[:2]
    m = _tangents(v, dt)
    keys0 = np.zeros((C, F), dtype=bool)
    if F:
        keys0[:, 0] = True
        keys0[:, -1] = True
    best = _Fit(["linear"] * C, np.ones((C, F), dtype=bool), np.zeros((C, F)), v.copy(), np.ones(F, dtype=bool))
    coarse = F >= min_frames * step
    sub = np.arange(0, F, step) if coarse else np.arange(F)
    vs, ms, ks = v[:, sub], m[:, sub], keys0[:, sub]
    if coarse:
        ks[:, -1] = True
    best_n = np.full(C, F + 2)
    chosen_keys = np.zeros((C, sub.size), dtype=bool)
    for kind in KINDS:
        if kind not in kinds:
            continue
        if kind == "step":
            k = np.zeros((C, F), dtype=bool)
            if F:
                k[:, 0] = True
            err = _chord(_evaluate("step", v, m, k, dt, rotation), v, rotation)
            n = np.where(np.all(err <= tol[:, None], axis=1), 1, F + 2)
            kc = np.zeros_like(chosen_keys)
            kc[:, 0] = True
        else:
            kc, _, _, _ = (_split_coarse_to_fine(kind, vs, ms, ks, tol, dt * step, rotation, step, min_frames)
                           if coarse else _split(kind, vs, ms, ks, tol, dt, rotation))
            n = kc.sum(axis=1)
        better = n < best_n
        best_n = np.where(better, n, best_n)
        chosen_keys[better] = kc[better]
        best.kind = [kind if b else bk for b, bk in zip(better, best.kind)]
    for kind in set(best.kind):
        sel = np.array([c for c in range(C) if best.kind[c] == kind], dtype=np.int64)
        seeded = keys0[sel].copy()
        seeded[:, sub] |= chosen_keys[sel]
        if kind == "step":
            k = seeded
            val = _evaluate("step", v[sel], m[sel], k, dt, rotation)
            err = _chord(val, v[sel], rotation)
        else:
            k, err, val, _ = _split(kind, v[sel], m[sel], seeded, tol[sel], dt, rotation)
        best.keys[sel], best.err[sel], best.val[sel] = k, err, val
    return best


def _refit(fit: _Fit, v: Array, tol: Array, dt: float, rotation: bool, which: NDArray[np.int64]) -> None:
    """Continue splitting channels ``which`` (keeping their kind and keys) to a tighter tolerance, in place."""
    if which.size == 0:
        return
    for kind in sorted(set(fit.kind[c] for c in which.tolist())):
        sel = np.array([c for c in which.tolist() if fit.kind[c] == kind], dtype=np.int64)
        keys = fit.keys[sel]
        old = kind != "step"  # the stored curve is this kind's: continue from it
        if kind == "step":  # a constant that no longer fits becomes linear
            keys = np.zeros_like(keys)
            keys[:, 0] = keys[:, -1] = True
            for c in sel.tolist():
                fit.kind[c] = "linear"
            kind = "linear"
        k, err, val, changed = _split(kind, v[sel], _tangents(v[sel], dt), keys, tol[sel], dt, rotation,
                                      fit.val[sel] if old else None, fit.err[sel] if old else None)
        fit.dirty |= changed
        fit.keys[sel] = k
        fit.err[sel] = err
        fit.val[sel] = val


def _add_keys(fit: _Fit, v: Array, dt: float, rotation: bool, chans: NDArray[np.int64],
              frames: NDArray[np.int64]) -> None:
    """Key channels ``chans`` at ``frames`` (pairs) and re-evaluate the segments that changed, in place."""
    if chans.size == 0:
        return
    for kind in sorted(set(fit.kind[c] for c in chans.tolist())):
        pick = np.array([fit.kind[c] == kind for c in chans.tolist()])
        sel = np.unique(chans[pick])
        keys = fit.keys[sel].copy()
        if kind == "step":  # a constant channel that must follow the motion after all
            keys[:, -1] = True
            for c in sel.tolist():
                fit.kind[c] = "linear"
            kind = "linear"
        prev0, nxt0 = _neighbours(keys)
        keys[np.searchsorted(sel, chans[pick]), frames[pick]] = True
        prev, nxt = _neighbours(keys)
        rows, fr = np.nonzero((prev != prev0) | (nxt != nxt0) | keys & ~fit.keys[sel])
        m = _tangents(v[sel], dt)
        val = _eval_at(kind, v[sel], m, rows, fr, prev[rows, fr], nxt[rows, fr], dt, rotation)
        fit.keys[sel] = keys
        fit.val[sel[rows], fr] = val
        fit.err[sel[rows], fr] = _chord(val, v[sel][rows, fr], rotation)
        fit.dirty[fr] = True


# ----------------------------------------------------------------------------------------- clip in / out
def _clip_of(motion: Motion, ch: _Channels, fits: tuple[_Fit, _Fit], name: str) -> Any:
    from ..animation import Channel, Clip

    skel = motion.skeleton
    t = motion.times
    out = []
    for fit, vals, joints, prop, rotation in ((fits[0], ch.q, ch.rot_joints, "rotation", True),
                                              (fits[1], ch.x, ch.tr_joints, "translation", False)):
        if not joints:
            continue
        m = _tangents(vals, ch.dt)
        for c, j in enumerate(joints):
            k = np.flatnonzero(fit.keys[c])
            path = bone_channel_path(skel.names[j], prop)
            kind = fit.kind[c]
            if kind == "step" or k.size == 1:
                out.append(Channel(path, t[k[:1]], vals[c, k[:1]], "step",
                                   value_type="quat" if rotation else "float"))
            elif kind == "linear":
                out.append(Channel(path, t[k], vals[c, k], "slerp" if rotation else "linear",
                                   value_type="quat" if rotation else "float"))
            else:
                out.append(Channel(path, t[k], vals[c, k], "hermite", value_type="float", tangents=m[c, k]))
    return Clip(name, motion.duration, out)


def _clip_pose(clip: Any, like: Motion, q_all: Array, backend: str | None) -> tuple[Array, Array | None]:
    """Joint quaternions (F, J, 4) and translations a clip plays at ``like``'s frames (``q_all``: ``like``'s)."""
    from ._fk import fk_backend

    skel = like.skeleton
    sample = clip.sample(like.times, backend=fk_backend(backend))
    q = np.array(q_all, copy=True)
    tr = None if like.translations is None else np.array(like.translations, copy=True)
    for j, nm in enumerate(skel.names):
        rp = bone_channel_path(nm, "rotation")
        if rp in clip:
            q[:, j] = quat_normalize(np.asarray(sample[rp], dtype=float))
        tp = bone_channel_path(nm, "translation")
        if tp in clip:
            if tr is None:
                tr = np.zeros(like.rotations.shape)
            tr[:, j] = np.asarray(sample[tp], dtype=float)
    return q, tr


def motion_from_clip(clip: Any, like: Motion, *, backend: str | None = None) -> Motion:
    """The dense motion a reduced clip plays on ``like``'s skeleton, at ``like``'s frames.

    Rotation channels (quaternion or 4-float Hermite, normalized) become each joint's Euler angles (continuous
    with ``like``'s), translation channels the translation rows; joints without a channel keep ``like``'s values.
    ``backend`` is the clip sampler's (see :meth:`animkit.animation.Clip.sample`).
    """
    from ..rig.motion import euler_from_quat_per_joint

    skel = like.skeleton
    q, tr = _clip_pose(clip, like, like.quaternions(), backend)
    rot = euler_from_quat_per_joint(skel, q, reference=like.rotations)
    fixed = ~skel.dof_mask.any(axis=-1)
    rot[:, fixed] = like.rotations[:, fixed]
    return Motion(skel, rot, tr, like.frame_time, like.name)


def _fk_points(motion: Motion, quats: Array, translations: Array | None, backend: str | None) -> Array:
    """Joint origins and leaf-bone tips (F, K, 3) of a quaternion pose (F, J, 4) on ``motion``'s skeleton."""
    from ..rig import forward_kinematics
    from ._fk import fk_backend

    skel = motion.skeleton
    _, leaves = _points(skel)
    lfb = np.asarray(forward_kinematics(skel, quats, translations, backend=fk_backend(backend)).local_from_bone)
    tips = transform_points(lfb[:, leaves], np.asarray(skel.extents, dtype=float)[leaves])
    return np.concatenate([lfb[..., :3, 3].astype(float), tips], axis=1)


def _point_positions(motion: Motion, q_all: Array, ch: _Channels | None, fits: tuple[_Fit, _Fit] | None,
                     backend: str | None, frames: NDArray[np.int64] | None = None, dtype: Any = np.float64
                     ) -> Array:
    """Measured points (F, K, 3) of the dense motion (``fits`` None) or of the fitted channels (``q_all`` the
    motion's joint quaternions), at every frame or at ``frames``."""
    sel: Any = slice(None) if frames is None else frames
    q = np.array(q_all[sel], copy=True)
    tr = None if motion.translations is None else np.array(motion.translations[sel], copy=True)
    if ch is not None and fits is not None:
        if ch.rot_joints:
            q[:, ch.rot_joints] = fits[0].val[:, sel].transpose(1, 0, 2)
        if ch.tr_joints:
            tr = np.zeros((*q.shape[:-1], 3)) if tr is None else tr
            tr[:, ch.tr_joints] = fits[1].val[:, sel].transpose(1, 0, 2)
    return _fk_points(motion, q.astype(dtype), None if tr is None else tr.astype(dtype), backend)


def _measure(motion: Motion, clip: Any, backend: str | None, q_all: Array | None = None,
             dense: Array | None = None) -> tuple[float, str, int]:
    """Worst distance (file units) of joints and leaf tips between ``motion`` and what ``clip`` plays on it."""
    skel = motion.skeleton
    _, leaves = _points(skel)
    if q_all is None:
        q_all = motion.quaternions()
    if dense is None:
        dense = _fk_points(motion, q_all, motion.translations, backend)
    q, tr = _clip_pose(clip, motion, q_all, backend)
    d = np.linalg.norm(_fk_points(motion, q, tr, backend) - dense, axis=-1)
    if d.size == 0:
        return 0.0, "", 0
    f, k = np.unravel_index(int(np.argmax(d)), d.shape)
    names = list(skel.names) + [f"{skel.names[j]}_End" for j in leaves]
    return float(d[f, k]), names[k], int(f)


# ----------------------------------------------------------------------------------------- public
def reduce_motion(motion: Motion, tolerance: float, *, units: str = "height", kinds: Sequence[str] = KINDS,
                  up_axis: int = 1, name: str | None = None, relax: float = 3.0, backend: str | None = None
                  ) -> tuple[Clip, ReduceReport]:
    """Fewest keys per channel such that every joint stays within ``tolerance`` of the dense motion.

    Parameters
    ----------
    motion : Motion
        The dense motion (a BVH take, a baked animation).
    tolerance : float
        Largest allowed distance of any joint (or leaf-bone tip) from its dense position, in any frame.
    units : {"height", "file"}
        ``tolerance`` in body heights (:func:`animkit.cleanup.body_height`; 0.01 = 1% of the body) or in the
        file's length units.
    kinds : sequence of str
        Channel kinds allowed (``"step"``, ``"linear"``, ``"hermite"``).
    up_axis : int
        For the body height.
    name : str, optional
        Clip name (default the motion's).
    relax : float
        Start the allocation at ``relax`` times the bound on the (pessimistic) lever sum and tighten it until
        forward kinematics is within ``tolerance`` (1 keeps the lever bound itself, more keys).
    backend : str, optional
        Forward-kinematics backend for the checks.

    Returns
    -------
    Clip
        ``bones/<joint>/rotation`` and ``bones/<joint>/translation`` channels (see the module docstring).
    ReduceReport
        Keys kept, kinds, worst error measured by forward kinematics of the clip against the dense motion.

    Raises
    ------
    InvalidInputError
        ``tolerance <= 0`` (or not finite), an unknown unit or kind, or a motion with no frames.
    """
    if not (isinstance(tolerance, (int, float, np.floating)) and np.isfinite(tolerance) and tolerance > 0):
        raise InvalidInputError(f"tolerance must be a positive number, got {tolerance!r}")
    if units not in ("height", "file"):
        raise InvalidInputError(f"units must be 'height' or 'file', got {units!r}")
    bad = [k for k in kinds if k not in KINDS]
    if bad or not kinds:
        raise InvalidInputError(f"kinds must be a non-empty subset of {KINDS}, got {list(kinds)}")
    if "linear" not in kinds and "hermite" not in kinds:
        raise InvalidInputError("kinds needs 'linear' or 'hermite' (step alone cannot fit a moving channel)")
    if not (np.isfinite(relax) and relax >= 1.0):
        raise InvalidInputError(f"relax must be a number >= 1, got {relax!r}")
    if motion.n_frames < 1:
        raise InvalidInputError("the motion has no frames")
    skel = motion.skeleton
    bh = body_height(skel, up_axis)
    tol = float(tolerance) * (bh if units == "height" else 1.0)
    q_all = motion.quaternions()
    ch = _channels(motion, q_all)
    lever = _levers(skel, ch)  # (C, K)
    R = len(ch.rot_joints)
    reach = lever.max(axis=1) if lever.size else np.zeros(ch.n)
    ctol = np.where(reach > 0, tol / np.where(reach > 0, reach, 1.0), np.inf)
    ctol = np.minimum(ctol, 2.0)  # a chord never exceeds 2
    fit_r = _fit_all(ch.q, ctol[:R], ch.dt, True, kinds)
    fit_t = _fit_all(ch.x, ctol[R:], ch.dt, False, kinds)
    dense = _point_positions(motion, q_all, None, None, backend)

    def tighten(factor: Array) -> Array:
        factor = np.where(factor > 1.0, factor * 1.05, 1.0)
        _refit(fit_r, ch.q, (ctol / factor)[:R], ch.dt, True, np.flatnonzero(factor[:R] > 1.0))
        _refit(fit_t, ch.x, (ctol / factor)[R:], ch.dt, False, np.flatnonzero(factor[R:] > 1.0))
        return ctol / factor

    def below(excess: Array) -> Array:  # per channel: the worst excess of the points it moves
        result: Array = np.max(np.where(lever > 0, excess[None, :], 1.0), axis=1)
        return result

    # the lever sum bounds the error but is pessimistic: allocate against ``relax`` times the bound, then let
    # forward kinematics tighten the channels above the points that still exceed it
    target = tol * relax
    bound = 0.0
    for _ in range(400):
        b = lever.T @ np.concatenate([fit_r.err, fit_t.err], axis=0)  # (K, F)
        bound = float(b.max(initial=0.0))
        if bound <= target * (1 - 1e-9):
            break
        ctol = tighten(below(np.where(b > target * (1 - 1e-9), b / target, 1.0).max(axis=1)))
    pts = np.empty_like(dense)
    fit_r.dirty[:] = True
    for _ in range(200):
        # forward kinematics again only for the frames whose fitted values changed since the last check
        dirty = np.flatnonzero(fit_r.dirty | fit_t.dirty)
        if dirty.size:
            # float32 for the rounds (three times faster); the clip is verified in float64 at the end
            pts[dirty] = _point_positions(motion, q_all, ch, (fit_r, fit_t), backend, dirty, np.float32)
        fit_r.dirty[:] = False
        fit_t.dirty[:] = False
        e = np.linalg.norm(pts - dense, axis=-1)  # (F, K)
        if e.max(initial=0.0) <= tol * (1 - 1e-4):  # margin for float32 rounding (~1e-6 of the body)
            break
        # every (frame, point) still out of tolerance blames the channel that moves that point most in that
        # frame; each blamed channel gets a key at the worst such frame of each of its segments
        fv, kv = np.nonzero(e > tol * (1 - 1e-4))
        err = np.concatenate([fit_r.err, fit_t.err], axis=0)  # (C, F)
        cv = np.argmax(lever[:, kv] * err[:, fv], axis=0)
        keys_all = np.concatenate([fit_r.keys, fit_t.keys], axis=0)
        seg = np.cumsum(keys_all, axis=1)[cv, fv]  # segment of the blamed channel holding each frame
        order = np.lexsort((-e[fv, kv], seg, cv))  # by channel, segment, worst first
        _, first = np.unique(np.stack([cv[order], seg[order]], axis=1), axis=0, return_index=True)
        cv, fv = cv[order][first], fv[order][first]
        for fit, vals, rotation, sel in ((fit_r, ch.q, True, cv < R), (fit_t, ch.x, False, cv >= R)):
            _add_keys(fit, vals, ch.dt, rotation, cv[sel] - (0 if rotation else R), fv[sel])
    else:  # pragma: no cover - fall back on the lever bound at the tolerance itself, which always holds
        for _ in range(400):
            b = lever.T @ np.concatenate([fit_r.err, fit_t.err], axis=0)
            if b.max(initial=0.0) <= tol * (1 - 1e-9):
                break
            ctol = tighten(below(np.where(b > tol * (1 - 1e-9), b / tol, 1.0).max(axis=1)))
    bound = float((lever.T @ np.concatenate([fit_r.err, fit_t.err], axis=0)).max(initial=0.0))
    clip = _clip_of(motion, ch, (fit_r, fit_t), name or motion.name or "reduced")
    worst, where, frame = _measure(motion, clip, backend, q_all, dense)
    if worst > tol and relax > 1.0:  # pragma: no cover - rounding between the fit and the clip's own curves
        return reduce_motion(motion, tolerance, units=units, kinds=kinds, up_axis=up_axis, name=name, relax=1.0,
                             backend=backend)
    kinds_n: dict[str, int] = {k: 0 for k in KINDS}
    for k in fit_r.kind + fit_t.kind:
        kinds_n[k] += 1
    per = {c.path: c.n_keys for c in clip.channels}
    report = ReduceReport("bounded", tol, int(sum(per.values())), motion.n_frames * ch.n, kinds_n, per, worst, where,
                          frame, bound, bh)
    return clip, report


def _greedy_keys(v: Array, tol: float, rotation: bool) -> BoolArray:
    """gltf-transform's resample() pass over one value track per channel: (C, F, D) -> kept keys (C, F)."""
    C, F = v.shape[:2]
    keep = np.zeros((C, F), dtype=bool)
    if F == 0:
        return keep
    keep[:, 0] = True
    keep[:, -1] = True
    last = np.zeros(C, dtype=np.int64)  # last kept key per channel
    rows = np.arange(C)
    for i in range(1, F - 1):
        prev = v[rows, last]
        u = (i - last) / (i + 1.0 - last)
        if rotation:
            sample = quat_slerp(prev, v[:, i + 1], u)
            ang = (2 * np.arccos(np.clip(np.abs(np.sum(prev * v[:, i], axis=-1)), 0, 1))
                   + 2 * np.arccos(np.clip(np.abs(np.sum(v[:, i] * v[:, i + 1], axis=-1)), 0, 1)))
            k = ~np.all(np.abs(v[:, i] - sample) <= tol, axis=-1) | (ang + np.finfo(float).eps >= np.pi)
        else:
            sample = prev + u[:, None] * (v[:, i + 1] - prev)
            k = ~np.all(np.abs(v[:, i] - sample) <= tol, axis=-1)
        keep[:, i] = k
        last = np.where(k, i, last)
    return keep


def greedy_decimate(motion: Motion, tolerance: float = 1e-4, *, up_axis: int = 1, name: str | None = None,
                    backend: str | None = None) -> tuple[Clip, ReduceReport]:
    """The comparison peer: gltf-transform-style greedy per-channel decimation of LINEAR tracks.

    Every channel is a LINEAR track keyed at every frame (slerp for rotations); walking the keys, a key is
    dropped when interpolating between the last kept key and the next key reproduces it within ``tolerance`` in
    every component (quaternion components, or file units for translations; gltf-transform's default is 1e-4).
    Returns the clip and the same report as :func:`reduce_motion` (worst joint error by forward kinematics).
    """
    if not (np.isfinite(tolerance) and tolerance >= 0):
        raise InvalidInputError(f"tolerance must be a non-negative number, got {tolerance!r}")
    from ..animation import Channel, Clip

    skel = motion.skeleton
    q_all = motion.quaternions()
    ch = _channels(motion, q_all)
    t = motion.times
    out = []
    kinds_n = {k: 0 for k in KINDS}
    for vals, joints, prop, rotation in ((ch.q, ch.rot_joints, "rotation", True),
                                         (ch.x, ch.tr_joints, "translation", False)):
        if not joints:
            continue
        keep = _greedy_keys(vals, float(tolerance), rotation)
        for c, j in enumerate(joints):
            k = np.flatnonzero(keep[c])
            path = bone_channel_path(skel.names[j], prop)
            if k.size == 1:
                out.append(Channel(path, t[k], vals[c, k], "step", value_type="quat" if rotation else "float"))
                kinds_n["step"] += 1
            else:
                out.append(Channel(path, t[k], vals[c, k], "slerp" if rotation else "linear",
                                   value_type="quat" if rotation else "float"))
                kinds_n["linear"] += 1
    clip = Clip(name or motion.name or "decimated", motion.duration, out)
    worst, where, frame = _measure(motion, clip, backend, q_all)
    per = {c.path: c.n_keys for c in clip.channels}
    report = ReduceReport("greedy", float(tolerance), int(sum(per.values())), motion.n_frames * ch.n, kinds_n, per,
                          worst, where, frame, float("nan"), body_height(skel, up_axis))
    return clip, report
