"""Keyframe reduction with a bound on joint positions in space, and the greedy per-channel peer.

:func:`reduce_motion` fits few keys per channel (each joint's rotation, translation channels) so that no joint
(nor the tip of a leaf bone: head top, toes, fingers) moves more than ``tolerance`` from where the dense motion puts
it, in any original frame.  Per-channel value tolerances alone drift -- errors of a hip, a spine and a shoulder
add up at the hand -- so the per-channel tolerances are derived from the bound in space:

1. **Levers.**  A rotation error of angle ``e`` at joint ``j`` moves a point ``k`` below it by at most
   ``2 sin(e / 2) L[j, k]``, ``L`` the length of the chain from ``j`` to ``k`` (a link with a translation
   channel counts its longest ``|offset + row|`` plus what its fit may stray); a translation error moves its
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
   forward kinematics in float64 and compared with the dense motion.  Should a point still be out (the rounds
   run in float32), the curves are evaluated again from their keys and the rounds repeated in float64; then
   the channels above the offending points get a key at every frame, then every channel (which reproduces the
   motion).  A clip beyond the tolerance is never returned; the report gives the worst error and the keys kept.

Long clips are split coarse to fine: the keys found on every fourth frame seed the full-rate pass, which then only
splits the segments that the skipped frames violate.

Per channel the cheapest kind that fits is kept: ``step`` (a constant channel, one key), ``linear`` (slerp for
rotations, glTF LINEAR), else ``hermite`` (cubic Hermite with C1 tangents; rotations as glTF CUBICSPLINE does
them: component-wise on hemisphere-continuous quaternions, then normalized), whichever needs fewer keys.

:func:`greedy_decimate` is the comparison peer, the per-channel decimation of gltf-transform's ``resample()``
(after three.js ``KeyframeTrack.optimize()``): walking the keys, a key is dropped when the interpolation (lerp /
slerp) between the last kept key and the next key reproduces it within ``tolerance`` in every component.  It
bounds nothing in space; the same report measures its worst joint error.

Clip channels follow the channel grammar (:func:`animkit.animation.paths.bone_path`): ``bones/<joint>/rotation``
(the joint rotation as forward kinematics applies it, x y z w; a Hermite one holds the 4 components on a float
curve, normalized when sampled, as glTF CUBICSPLINE does) and ``bones/<joint>/translation`` (the Motion's
translation row, added to the offset).  Clips are decoded by the binding layer
(:meth:`animkit.animation.binding.ClipBinding.sample`), for the final check as for :func:`motion_from_clip`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from ..animation.paths import bone_path
from ..errors import InvalidInputError
from ..rig.motion import Motion
from ..transforms import (
    quat_canonical,
    quat_conjugate,
    quat_from_matrix,
    quat_multiply,
    quat_normalize,
    quat_slerp,
    transform_points,
)
from .body import body_height
from .filters import hemisphere_continuous

if TYPE_CHECKING:
    from ..animation import Clip

__all__ = ["KINDS", "ReduceReport", "greedy_decimate", "motion_from_clip", "reduce_motion"]

Array = NDArray[Any]
BoolArray = NDArray[np.bool_]
KINDS = ("step", "linear", "hermite")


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


def _levers(skel: Any, ch: _Channels, slack: float = 0.0) -> Array:
    """L (C, K): path length from each channel's joint to each measured point below it (1 for translations).

    A link's length is its offset, or for a joint with a translation channel the largest ``|offset + row|`` over
    the frames plus ``slack`` (how far the fitted translation may stray from the dense one): the bound then holds
    in every mixed pose of dense and fitted values.
    """
    joints, leaves = _points(skel)
    K = len(joints) + len(leaves)
    J = skel.n_bones
    offsets = np.asarray(skel.offsets, dtype=float)
    off = np.linalg.norm(offsets, axis=-1)
    for c, j in enumerate(ch.tr_joints):
        if skel.parents[j] >= 0 and ch.x.shape[1]:
            off[j] = float(np.linalg.norm(offsets[j] + ch.x[c], axis=-1).max()) + slack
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
    C, F, D = v.shape
    i0 = rows * F + prev  # flat (channel, frame) indices: one gather each
    v0: Array = np.ascontiguousarray(v).reshape(C * F, D).take(i0, axis=0)
    if kind == "step":
        return v0
    i1 = rows * F + nxt
    v1 = np.ascontiguousarray(v).reshape(C * F, D).take(i1, axis=0)
    span = nxt - prev
    u = (frames - prev) / np.maximum(span, 1)  # 0 on a key (span 0 only there)
    if kind == "linear":
        if rotation:
            return quat_slerp(v0, v1, u)
        lerp: Array = v0 + u[:, None] * (v1 - v0)
        return lerp
    # cubic Hermite: h00 v0 + h01 v1 + h (h10 m0 + h11 m1), u in [0, 1] over the key interval h
    mf = np.ascontiguousarray(m).reshape(C * F, D)
    u2 = u * u
    h01 = u2 * (3.0 - 2.0 * u)
    h = span * dt
    out = v0 * (1.0 - h01)[:, None]
    out += v1 * h01[:, None]
    out += mf.take(i0, axis=0) * (h * u * (u - 1.0) ** 2)[:, None]
    out += mf.take(i1, axis=0) * (h * u2 * (u - 1.0))[:, None]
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
    v, m = np.ascontiguousarray(v), np.ascontiguousarray(m)  # (fancy-indexed inputs may not be)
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
        if kind == "step":  # one key, as the clip writes it (the value held through the last frame)
            k = np.zeros_like(seeded)
            k[:, 0] = True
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
        prev0, nxt0 = _neighbours(keys)
        was_step = kind == "step"
        if was_step:  # a constant channel that must follow the motion after all: linear from its first frame
            keys[:, -1] = True
            for c in sel.tolist():
                fit.kind[c] = "linear"
            kind = "linear"
        keys[np.searchsorted(sel, chans[pick]), frames[pick]] = True
        prev, nxt = _neighbours(keys)
        if was_step:  # a new curve: every frame
            rows, fr = np.nonzero(np.ones_like(keys))
        else:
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
            path = bone_path(skel.names[j], prop)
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


def _clip_rows(clip: Any, like: Motion, backend: str | None) -> tuple[Array, Array | None]:
    """Pose rows and translation rows (F, J, 3) that ``clip`` plays at ``like``'s frames, through the binding
    (:meth:`animkit.animation.binding.ClipBinding.sample`); joints without a channel keep ``like``'s values.
    Translations are None when neither ``like`` nor the clip has any."""
    from ..animation.binding import bind
    from ._fk import fk_backend

    bound = bind(clip, like.skeleton)
    rot, tr = bound.sample(like.times, backend=fk_backend(backend), base=(like.rotations, like.translations))
    return rot, (tr if like.translations is not None or bound.translated.any() else None)


def motion_from_clip(clip: Any, like: Motion, *, backend: str | None = None) -> Motion:
    """The dense motion a reduced clip plays on ``like``'s skeleton, at ``like``'s frames.

    The clip is decoded by the binding layer (:meth:`animkit.animation.binding.ClipBinding.sample`): rotation
    channels (quaternions, or 4-float Hermite curves, normalized) become Euler angles continuous over the frames
    from ``like``'s first frame on, translation channels the translation rows; joints without a channel keep
    ``like``'s values.  ``backend`` is the clip sampler's (see :meth:`animkit.animation.Clip.sample`).
    """
    rot, tr = _clip_rows(clip, like, backend)
    return Motion(like.skeleton, rot, tr, like.frame_time, like.name)


def _fk_points(motion: Motion, pose: Array, translations: Array | None, backend: str | None,
               relative: bool = False) -> Array:
    """Joint origins and leaf-bone tips (F, K, 3) of a pose (F, J, 4) quaternions or (F, J, 3) pose rows.

    ``relative``: forward kinematics with every root at the origin, its own placement (offset + translation)
    added afterwards in float64 (float32 poses then lose precision only relative to the body, not to how far
    the take walks).
    """
    from ..rig import forward_kinematics
    from ._fk import fk_backend

    skel = motion.skeleton
    _, leaves = _points(skel)
    roots = np.flatnonzero(np.asarray(skel.parents) < 0)
    offsets = np.asarray(skel.offsets, dtype=float)
    place = None
    if relative:
        tr64 = np.zeros((pose.shape[0], skel.n_bones, 3)) if translations is None else translations.astype(float)
        place = offsets[roots] + tr64[:, roots]  # (F, n_roots, 3)
        tr = np.zeros(tr64.shape, dtype=pose.dtype) if translations is None else translations.copy()
        tr[:, roots] = -offsets[roots]
        translations = tr
    lfb = np.asarray(forward_kinematics(skel, pose, translations, backend=fk_backend(backend)).local_from_bone)
    pts = _points_of(skel, lfb)
    if place is not None:
        root_of = np.array(_root_of(skel))
        k_root = np.concatenate([root_of, root_of[leaves]])  # root of every measured point
        pts += place[:, np.searchsorted(roots, k_root)]
    return pts


def _points_of(skel: Any, lfb: Array) -> Array:
    """Measured points (F, K, 3) of bone-to-local transforms (F, J, 4, 4), in float64."""
    _, leaves = _points(skel)
    tips = transform_points(lfb[:, leaves], np.asarray(skel.extents, dtype=lfb.dtype)[leaves])
    return np.concatenate([lfb[..., :3, 3], tips], axis=1).astype(float)


def _dense(motion: Motion, backend: str | None) -> tuple[Array, Array]:
    """The dense motion's joint quaternions (F, J, 4) and measured points (F, K, 3) from one forward-kinematics
    pass of its pose rows.  On a rig without rest rotations and axes (BVH, and the glTF motions of
    :func:`animkit.io.motionfile.load_motion`) the joint rotation is the local rotation FK applied,
    ``q_world[parent]^-1 q_world``; otherwise :meth:`Motion.quaternions`."""
    from ..rig import forward_kinematics
    from ._fk import fk_backend

    skel = motion.skeleton
    fk = forward_kinematics(skel, motion.rotations, motion.translations, backend=fk_backend(backend))
    lfb = np.asarray(fk.local_from_bone, dtype=float)
    plain = (np.array_equal(np.asarray(skel.axes), np.broadcast_to(np.eye(3), np.shape(skel.axes)))
             and np.all(np.asarray(skel.rest_rotations)[:, :3] == 0))
    if not plain:
        return motion.quaternions(), _points_of(skel, lfb)
    qw = quat_from_matrix(lfb[..., :3, :3])  # world rotations; local = parent^-1 world
    par = np.asarray(skel.parents)
    child = np.flatnonzero(par >= 0)
    q = qw.copy()
    q[:, child] = quat_canonical(quat_multiply(quat_conjugate(qw[:, par[child]]), qw[:, child]))
    return q, _points_of(skel, lfb)


def _root_of(skel: Any) -> list[int]:
    out = []
    for j in range(skel.n_bones):
        while skel.parents[j] >= 0:
            j = int(skel.parents[j])
        out.append(j)
    return out


def _point_positions(motion: Motion, q_all: Array, ch: _Channels | None, fits: tuple[_Fit, _Fit] | None,
                     backend: str | None, frames: NDArray[np.int64] | None = None, dtype: Any = np.float64
                     ) -> Array:
    """Measured points (F, K, 3) of the dense motion (``fits`` None) or of the fitted channels (``q_all`` the
    motion's joint quaternions), at every frame or at ``frames``; float32 forward kinematics relative to the
    roots (see :func:`_fk_points`)."""
    sel: Any = slice(None) if frames is None else frames
    q = np.array(q_all[sel], copy=True)
    tr = None if motion.translations is None else np.array(motion.translations[sel], copy=True)
    if ch is not None and fits is not None:
        if ch.rot_joints:
            q[:, ch.rot_joints] = fits[0].val[:, sel].transpose(1, 0, 2)
        if ch.tr_joints:
            tr = np.zeros((*q.shape[:-1], 3)) if tr is None else tr
            tr[:, ch.tr_joints] = fits[1].val[:, sel].transpose(1, 0, 2)
    f32 = np.dtype(dtype) == np.float32
    return _fk_points(motion, q.astype(dtype), None if tr is None else tr.astype(dtype), backend, relative=f32)


def _clip_errors(motion: Motion, clip: Any, dense: Array, backend: str | None) -> Array:
    """Distances (F, K) of joints and leaf tips between the dense points and what ``clip`` plays on ``motion``
    (:func:`motion_from_clip`), in float64."""
    rot, tr = _clip_rows(clip, motion, backend)
    return np.asarray(np.linalg.norm(_fk_points(motion, rot, tr, backend) - dense, axis=-1))


def _worst(skel: Any, d: Array) -> tuple[float, str, int]:
    """The largest distance of ``d`` (F, K) with its point's name and frame."""
    if d.size == 0:
        return 0.0, "", 0
    _, leaves = _points(skel)
    f, k = np.unravel_index(int(np.argmax(d)), d.shape)
    names = list(skel.names) + [f"{skel.names[j]}_End" for j in leaves]
    return float(d[f, k]), names[k], int(f)


def _measure(motion: Motion, clip: Any, backend: str | None) -> tuple[float, str, int]:
    """Worst distance (file units) of joints and leaf tips between ``motion`` and what ``clip`` plays on it."""
    dense = _fk_points(motion, motion.rotations, motion.translations, backend)
    return _worst(motion.skeleton, _clip_errors(motion, clip, dense, backend))


def _resync(fit: _Fit, v: Array, dt: float, rotation: bool) -> None:
    """Evaluate every channel's curve again at every frame from its keys and kind (values, residuals), in place."""
    m = _tangents(v, dt)
    for kind in sorted(set(fit.kind)):
        sel = np.array([c for c in range(len(fit.kind)) if fit.kind[c] == kind], dtype=np.int64)
        if kind == "step":
            fit.keys[sel] = False
            fit.keys[sel, 0] = True
        fit.val[sel] = _evaluate(kind, v[sel], m[sel], fit.keys[sel], dt, rotation)
        fit.err[sel] = _chord(fit.val[sel], v[sel], rotation)
    fit.dirty[:] = True


def _densify(fit: _Fit, v: Array, which: NDArray[np.int64]) -> None:
    """Channels ``which`` keyed at every frame (linear: the dense values exactly), in place."""
    for c in which.tolist():
        fit.kind[c] = "linear"
    fit.keys[which] = True
    fit.val[which] = v[which]
    fit.err[which] = 0.0
    fit.dirty[:] = True


def _fk_rounds(motion: Motion, q_all: Array, ch: _Channels, fits: tuple[_Fit, _Fit], lever: Array, dense: Array,
               tol: float, margin: float, dtype: Any, backend: str | None, max_rounds: int) -> bool:
    """Forward kinematics of the fitted channels; every (frame, point) beyond ``tol - margin`` blames the channel
    that moves that point most in that frame, which gets a key at the worst such frame of each of its segments;
    again until none is (True) or no blamed channel can improve, or after ``max_rounds`` (False).  Each round
    runs forward kinematics only for the frames whose curves changed."""
    fit_r, fit_t = fits
    R = len(ch.rot_joints)
    limit = tol - margin
    pts = np.empty_like(dense)
    fit_r.dirty[:] = True
    for _ in range(max_rounds):
        dirty = np.flatnonzero(fit_r.dirty | fit_t.dirty)
        if dirty.size:
            pts[dirty] = _point_positions(motion, q_all, ch, fits, backend, dirty, dtype)
        fit_r.dirty[:] = False
        fit_t.dirty[:] = False
        e = np.linalg.norm(pts - dense, axis=-1)  # (F, K)
        fv, kv = np.nonzero(e > limit)
        if fv.size == 0:
            return True
        err = np.concatenate([fit_r.err, fit_t.err], axis=0)  # (C, F)
        score = lever[:, kv] * err[:, fv]
        cv = np.argmax(score, axis=0)
        able = score[cv, np.arange(cv.size)] > 0  # a channel already exact there cannot help
        if not able.any():
            return False
        fv, kv, cv = fv[able], kv[able], cv[able]
        keys_all = np.concatenate([fit_r.keys, fit_t.keys], axis=0)
        seg = np.cumsum(keys_all, axis=1)[cv, fv]  # segment of the blamed channel holding each frame
        order = np.lexsort((-e[fv, kv], seg, cv))  # by channel, segment, worst first
        _, first = np.unique(np.stack([cv[order], seg[order]], axis=1), axis=0, return_index=True)
        cv, fv = cv[order][first], fv[order][first]
        for fit, vals, rotation, pick in ((fit_r, ch.q, True, cv < R), (fit_t, ch.x, False, cv >= R)):
            _add_keys(fit, vals, ch.dt, rotation, cv[pick] - (0 if rotation else R), fv[pick])
    return False


def _lever_sum(lever: Array, fits: tuple[_Fit, _Fit]) -> Array:
    """The lever bound ``B`` (K, F): ``sum_c L[c, k] err_c(f)``.  A plain loop in einsum (a BLAS matmul of this
    small size spins its threads on a busy machine: 0.3 ms at best, 5 ms on average, 50 ms at worst)."""
    bound: Array = np.einsum("ck,cf->kf", lever, np.concatenate([fits[0].err, fits[1].err], axis=0))
    return bound


def _height(skel: Any, up_axis: int, units: str) -> float:
    """The body height; NaN for a skeleton flat along ``up_axis`` when the tolerance is in file units."""
    if units == "height":
        return body_height(skel, up_axis)
    try:
        return body_height(skel, up_axis)
    except InvalidInputError:
        return float("nan")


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
    bh = _height(skel, up_axis, units)
    tol = float(tolerance) * (bh if units == "height" else 1.0)
    q_all, dense = _dense(motion, backend)
    ch = _channels(motion, q_all)
    target = tol * relax
    lever = _levers(skel, ch, slack=target)  # (C, K)
    scale = max(bh if np.isfinite(bh) else 0.0, float(lever.max(initial=0.0)),
                float(np.abs(dense).max(initial=0.0)) * 1e-3, tol * 1e-3)
    if tol < 1e-9 * scale:
        raise InvalidInputError(f"tolerance {tol:g} file units is below what float64 playback resolves for this "
                                f"motion (1e-9 of its size {scale:g})")
    R = len(ch.rot_joints)
    reach = lever.max(axis=1) if lever.size else np.zeros(ch.n)
    ctol = np.where(reach > 0, tol / np.where(reach > 0, reach, 1.0), np.inf)
    ctol = np.minimum(ctol, 2.0)  # a chord never exceeds 2
    fit_r = _fit_all(ch.q, ctol[:R], ch.dt, True, kinds)
    fit_t = _fit_all(ch.x, ctol[R:], ch.dt, False, kinds)
    fits = (fit_r, fit_t)

    def tighten(factor: Array) -> Array:
        factor = np.where(factor > 1.0, factor * 1.05, 1.0)
        _refit(fit_r, ch.q, (ctol / factor)[:R], ch.dt, True, np.flatnonzero(factor[:R] > 1.0))
        _refit(fit_t, ch.x, (ctol / factor)[R:], ch.dt, False, np.flatnonzero(factor[R:] > 1.0))
        return ctol / factor

    def below(excess: Array) -> Array:  # per channel: the worst excess of the points it moves
        result: Array = np.max(np.where(lever > 0, excess[None, :], 1.0), axis=1)
        return result

    def lever_bound(limit: float) -> None:  # tighten until the lever sum B is within ``limit``
        nonlocal ctol
        for _ in range(400):
            b = _lever_sum(lever, fits)  # (K, F)
            if b.max(initial=0.0) <= limit * (1 - 1e-9):
                return
            ctol = tighten(below(np.where(b > limit * (1 - 1e-9), b / limit, 1.0).max(axis=1)))

    # the lever sum bounds the error but is pessimistic: allocate against ``relax`` times the bound, then let
    # forward kinematics tighten the channels above the points that still exceed it
    lever_bound(target)
    # float32 rounds (three times faster) while their rounding (about 1e-6 of the body, roots placed in float64)
    # is small against the tolerance; the written clip is verified in float64 below
    margin32 = max(1e-4 * tol, 4e-6 * scale)
    dtype: Any = np.float32 if margin32 <= 0.01 * tol else np.float64
    margin = margin32 if dtype == np.float32 else 1e-9 * tol
    if not _fk_rounds(motion, q_all, ch, fits, lever, dense, tol, margin, dtype, backend, 200):
        lever_bound(tol)  # the lever bound at the tolerance itself holds in every frame
    # verify the clip as written: sampled at every frame by its own curves, forward kinematics in float64; where a
    # point is still out (rounding of the rounds), key again in float64, then key every frame of the channels above
    # it, then of every channel (a key at every frame reproduces the motion)
    clip = _clip_of(motion, ch, fits, name or motion.name or "reduced")
    d = _clip_errors(motion, clip, dense, backend)
    for attempt in range(4):
        if d.max(initial=0.0) <= tol:
            break
        if attempt < 2:
            _resync(fit_r, ch.q, ch.dt, True)
            _resync(fit_t, ch.x, ch.dt, False)
            _fk_rounds(motion, q_all, ch, fits, lever, dense, tol, 1e-9 * tol, np.float64, backend, 50)
        else:
            out = d.max(axis=0) > tol
            which = np.any(lever[:, out] > 0, axis=1) if attempt == 2 else np.ones(ch.n, dtype=bool)
            _densify(fit_r, ch.q, np.flatnonzero(which[:R]))
            _densify(fit_t, ch.x, np.flatnonzero(which[R:]))
        clip = _clip_of(motion, ch, fits, name or motion.name or "reduced")
        d = _clip_errors(motion, clip, dense, backend)
    worst, where, frame = _worst(skel, d)
    if worst > tol:  # pragma: no cover - every frame keyed reproduces the motion to rounding, far below tol
        raise InvalidInputError(f"tolerance {tol:g} cannot be met: the dense clip plays {worst:g} away")
    bound = float(_lever_sum(lever, fits).max(initial=0.0))
    kinds_n: dict[str, int] = {k: 0 for k in KINDS}
    for fit in fits:
        for c, k in enumerate(fit.kind):
            kinds_n["step" if fit.keys[c].sum() == 1 else k] += 1  # as the clip writes it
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
            path = bone_path(skel.names[j], prop)
            if k.size == 1:
                out.append(Channel(path, t[k], vals[c, k], "step", value_type="quat" if rotation else "float"))
                kinds_n["step"] += 1
            else:
                out.append(Channel(path, t[k], vals[c, k], "slerp" if rotation else "linear",
                                   value_type="quat" if rotation else "float"))
                kinds_n["linear"] += 1
    clip = Clip(name or motion.name or "decimated", motion.duration, out)
    worst, where, frame = _measure(motion, clip, backend)
    per = {c.path: c.n_keys for c in clip.channels}
    report = ReduceReport("greedy", float(tolerance), int(sum(per.values())), motion.n_frames * ch.n, kinds_n, per,
                          worst, where, frame, float("nan"), _height(skel, up_axis, "file"))
    return clip, report
