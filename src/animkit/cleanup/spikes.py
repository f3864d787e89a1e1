"""Spikes and gaps: outlier frames found from joint velocity, repaired (and gaps filled) by spline interpolation.

**Spikes.**  For every joint, the *velocity* is the rotation angle between consecutive frames of its local
rotation (and, for joints with translation channels, the distance moved).  A frame-to-frame step is an outlier
when it exceeds ``median + threshold * 1.4826 * MAD`` of that joint's steps over the clip (a robust z-score; 1.4826
MAD is the standard deviation of Gaussian data) and ``min_angle`` degrees (``min_move`` body heights for
translations).  A spike is a run of at most ``max_length`` seconds between an outlier step *in* and an outlier
step *out* that comes back: the rotation after the run is closer to the one before it than half of either jump.
A fast movement that does not return (a turn, a cut) is therefore never taken for a spike, and a run at either
end of the clip is left alone (there is nothing to interpolate from on one side).

**Gaps** are frames marked missing: a mask, NaN rows in arrays (:func:`fill_gaps_array`), or in files a joint
whose channels read exactly zero where it is not zero elsewhere and the frame is not a rest pose
(:func:`find_gaps`; many exporters write lost tracking as zeros, and a T-pose frame has most joints at zero).

**Repair.**  Each joint's bad frames are replaced by a natural cubic spline (:func:`animkit.splines.make`)
through its good frames: quaternion components made hemisphere-continuous and renormalized afterwards, Euler
angles recovered continuous with the neighbours; translations component-wise.  Good frames are not changed.
Gaps at the clip ends hold the nearest good frame.  Every change is reported frame by frame
(:class:`ChangeReport`).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import InvalidInputError
from ..rig import joint_angles_from_local
from ..rig.motion import Motion
from ..transforms import matrix_from_quat, quat_angle_between, quat_normalize
from .filters import hemisphere_continuous

__all__ = ["Change", "ChangeReport", "despike", "fill_gaps", "fill_gaps_array", "find_gaps", "find_spikes",
           "repair"]

Array = NDArray[Any]
BoolArray = NDArray[Any]


@dataclass(frozen=True)
class Change:
    """One repaired value: ``joint``'s ``channel`` (``"rotation"`` or ``"translation"``) at ``frame``.

    ``kind`` is ``"spike"`` or ``"gap"``; ``amount`` how far it moved (degrees of rotation, or file units).
    """

    frame: int
    joint: str
    channel: str
    kind: str
    amount: float


@dataclass(frozen=True, eq=False)
class ChangeReport:
    """What spike repair and gap filling changed, frame by frame (sorted by frame, then joint)."""

    changes: tuple[Change, ...] = ()

    def __len__(self) -> int:
        return len(self.changes)

    def __add__(self, other: ChangeReport) -> ChangeReport:
        return ChangeReport(tuple(sorted(self.changes + other.changes, key=lambda c: (c.frame, c.joint))))

    @property
    def frames(self) -> NDArray[np.int64]:
        """The frames with at least one change, sorted."""
        return np.unique(np.array([c.frame for c in self.changes], dtype=np.int64))

    def by_frame(self) -> dict[int, list[Change]]:
        """Changes grouped by frame."""
        out: dict[int, list[Change]] = {}
        for c in self.changes:
            out.setdefault(c.frame, []).append(c)
        return out

    def summary(self) -> dict[str, int]:
        """Counts: changed values per kind (``"spike"``, ``"gap"``) and changed frames (``"frames"``)."""
        out = {"spike": 0, "gap": 0}
        for c in self.changes:
            out[c.kind] = out.get(c.kind, 0) + 1
        out["frames"] = int(self.frames.size)
        return out


def _robust_threshold(x: Array, k: float, floor: float) -> Array:
    """Per column of ``x`` (S, C): ``median + k * 1.4826 * MAD``, at least ``floor``."""
    med = np.median(x, axis=0)
    mad = np.median(np.abs(x - med), axis=0)
    result: Array = np.maximum(med + k * 1.4826 * mad, floor)
    return result


def _spike_runs(step: Array, thr: float, through: Any, max_len: int) -> list[tuple[int, int]]:
    """Frame runs [a, b] (inclusive) of one channel: outlier step in at a-1 -> a, out at b -> b+1, and back.

    ``through(u, v)`` gives the distances between frames ``u`` and ``v`` (arrays), for every candidate pair at once.
    """
    idx = np.flatnonzero(step > thr)
    if idx.size < 2:
        return []
    i0, i1 = idx[:-1], idx[1:]
    ok = (i1 - i0 <= max_len) & (through(i0, i1 + 1) < 0.5 * np.minimum(step[i0], step[i1]))
    out = []
    k = 0
    while k < ok.size:  # pair consecutive outlier steps, each step used once
        if ok[k]:
            out.append((int(i0[k]) + 1, int(i1[k])))
            k += 2
        else:
            k += 1
    return out


def find_spikes(motion: Motion, *, threshold: float = 8.0, max_length: float = 0.05, min_angle: float = 2.0,
                min_move: float = 0.005, quaternions: Array | None = None) -> tuple[BoolArray, BoolArray]:
    """Spike frames per joint (see the module docstring).

    Parameters
    ----------
    motion : Motion
    threshold : float
        Robust z-score a step must exceed (multiples of 1.4826 MAD above the median step of that joint).
    max_length : float
        Longest spike in seconds (at least one frame).
    min_angle : float
        Smallest rotation step in degrees that can be a spike.
    min_move : float
        Smallest translation step in body heights that can be a spike.
    quaternions : ndarray (F, J, 4), optional
        ``motion.quaternions()``, when already computed.

    Returns
    -------
    rotation_spikes, translation_spikes : ndarray (F, J) of bool
    """
    from .body import body_height

    for name, v in (("threshold", threshold), ("max_length", max_length), ("min_angle", min_angle),
                    ("min_move", min_move)):
        if not (np.isfinite(v) and v > 0):
            raise InvalidInputError(f"{name} must be a positive number, got {v!r}")
    skel = motion.skeleton
    F, J = motion.n_frames, skel.n_bones
    rot_bad = np.zeros((F, J), dtype=bool)
    tr_bad = np.zeros((F, J), dtype=bool)
    if F < 3:
        return rot_bad, tr_bad
    n_max = max(1, round(max_length / motion.frame_time))
    q = hemisphere_continuous(motion.quaternions() if quaternions is None else quaternions)
    ang = quat_angle_between(q[1:], q[:-1])  # (F-1, J)
    thr = _robust_threshold(ang, threshold, np.deg2rad(min_angle))
    for j in range(J):
        if not skel.dof_mask[j].any():
            continue
        qj = q[:, j]
        for a, b in _spike_runs(ang[:, j], float(thr[j]), lambda u, v, qj=qj: quat_angle_between(qj[u], qj[v]),
                                n_max):
            rot_bad[a:b + 1, j] = True
    tr = motion.translations
    if tr is not None:
        bh = body_height(skel)
        moving = [j for j in range(J) if np.any(tr[:, j] != tr[0, j])]
        if moving:
            step = np.linalg.norm(np.diff(tr[:, moving], axis=0), axis=-1)
            tthr = _robust_threshold(step, threshold, min_move * bh)
            for k, j in enumerate(moving):
                tj = tr[:, j]
                for a, b in _spike_runs(step[:, k], float(tthr[k]),
                                        lambda u, v, tj=tj: np.linalg.norm(tj[u] - tj[v], axis=-1), n_max):
                    tr_bad[a:b + 1, j] = True
    return rot_bad, tr_bad


def find_gaps(motion: Motion, *, threshold: float = 8.0, min_angle: float = 2.0, min_move: float = 0.005
              ) -> tuple[BoolArray, BoolArray]:
    """Frames per joint that read as lost tracking in a file: runs where a joint's rotation (or translation)
    channels are exactly zero, entered or left by an outlier step (as :func:`find_spikes` defines one), where the
    joint is non-zero in most frames, in frames that are not a rest pose (a frame where half of the joints or more
    read zero is a rest or T-pose frame, such as the first frame of the CMU conversions).  A joint that comes to
    rest at zero smoothly (a knee straightened against its limit) is not a gap.

    Returns ``rotation_gaps, translation_gaps``, each (F, J) bool.
    """
    from ._runs import runs
    from .body import body_height

    skel = motion.skeleton
    F, J = motion.n_frames, skel.n_bones
    rot = motion.rotations
    active = np.asarray(np.asarray(skel.dof_mask).any(axis=-1), dtype=bool).reshape(J)
    zero = np.all(rot == 0, axis=-1) & active.reshape(1, J)  # (F, J)
    rest = zero.sum(axis=1) >= 0.5 * max(int(active.sum()), 1)
    usual = (~zero).mean(axis=0) > 0.5 if F else np.zeros(J, dtype=bool)
    rg = np.zeros((F, J), dtype=bool)
    tg = np.zeros((F, J), dtype=bool)
    if F < 2:
        return rg, tg

    def mark(out: BoolArray, cand: BoolArray, step: Array, thr: Array, cols: list[int]) -> None:
        for k, j in enumerate(cols):
            s, e = runs(cand[:, j])
            for a, b in zip(s.tolist(), e.tolist()):
                jumps = [step[a - 1, k]] if a > 0 else []
                jumps += [step[b - 1, k]] if b < F else []
                if jumps and max(jumps) > thr[k]:
                    out[a:b, j] = True

    cand = zero & ~rest[:, None] & usual[None, :]
    cols = [j for j in range(J) if cand[:, j].any()]
    if cols:
        q = hemisphere_continuous(motion.quaternions()[:, cols])
        ang = quat_angle_between(q[1:], q[:-1])
        mark(rg, cand, ang, _robust_threshold(ang, threshold, np.deg2rad(min_angle)), cols)
    tr = motion.translations
    if tr is not None:
        tz = np.all(tr == 0, axis=-1)
        tusual = (~tz).mean(axis=0) > 0.5
        tcand = tz & ~rest[:, None] & tusual[None, :]
        tcols = [j for j in range(J) if tcand[:, j].any()]
        if tcols:
            step = np.linalg.norm(np.diff(tr[:, tcols], axis=0), axis=-1)
            mark(tg, tcand, step, _robust_threshold(step, threshold, min_move * body_height(skel)), tcols)
    return rg, tg


def _natural_fill(t: Array, values: Array, bad: BoolArray) -> Array:
    """``values`` (F, C) with the ``bad`` frames replaced by a natural cubic spline through the others."""
    from ..splines import make

    good = ~bad
    if good.sum() < 2:
        raise InvalidInputError(f"cannot interpolate: only {int(good.sum())} good frame(s) of {bad.size}")
    out = values.copy()
    spline = make("natural", t[good], values[good], extrapolate="hold")
    out[bad] = spline(t[bad])
    return out


def _interp_reference(rot: Array, bad: BoolArray) -> Array:
    """Euler angles (F, 3) of the good frames linearly interpolated over the bad ones (the unwrap reference)."""
    f = np.arange(rot.shape[0])
    good = ~bad
    return np.stack([np.interp(f, f[good], rot[good, k]) for k in range(3)], axis=-1)


def repair(motion: Motion, rotation_bad: ArrayLike, translation_bad: ArrayLike | None = None, *,
           kind: str = "spike", quaternions: Array | None = None) -> tuple[Motion, ChangeReport]:
    """Replace the marked frames of each joint by spline interpolation from its good frames.

    Parameters
    ----------
    motion : Motion
    rotation_bad : array_like (F, J) or (F,) of bool
        Frames whose rotations to replace (per joint, or whole frames).
    translation_bad : array_like (F, J) or (F,) of bool, optional
        Frames whose translations to replace.
    kind : str
        Label of the changes in the report (``"spike"`` or ``"gap"``).
    quaternions : ndarray (F, J, 4), optional
        ``motion.quaternions()``, when already computed.

    Returns
    -------
    Motion, ChangeReport
    """
    out, report, _ = _repair(motion, rotation_bad, translation_bad, kind, quaternions)
    return out, report


def _repair(motion: Motion, rotation_bad: ArrayLike, translation_bad: ArrayLike | None, kind: str,
            quaternions: Array | None) -> tuple[Motion, ChangeReport, Array | None]:
    """:func:`repair`, also returning the new joint quaternions (None when no rotation changed)."""
    skel = motion.skeleton
    F, J = motion.n_frames, skel.n_bones

    def mask(m: ArrayLike | None, what: str) -> BoolArray:
        if m is None:
            return np.zeros((F, J), dtype=bool)
        a = np.asarray(m, dtype=bool)
        if a.shape == (F,):
            a = np.repeat(a[:, None], J, axis=1)
        if a.shape != (F, J):
            raise InvalidInputError(f"{what} must have shape ({F},) or ({F}, {J}), got {a.shape}")
        return a

    rotating = np.asarray(np.asarray(skel.dof_mask).any(axis=-1), dtype=bool).reshape(1, J)
    rb = mask(rotation_bad, "rotation_bad") & rotating
    tb = mask(translation_bad, "translation_bad")
    if motion.translations is None:
        tb[:] = False
    t = motion.times
    changes: list[Change] = []
    rot = np.array(motion.rotations, copy=True)
    cols = np.flatnonzero(rb.any(axis=0))
    q_new = None if quaternions is None else np.array(quaternions, copy=True)
    if cols.size:
        q = hemisphere_continuous(motion.quaternions() if quaternions is None else quaternions)
        full = q.copy()
        ref = np.array(motion.rotations, copy=True)
        for j in cols.tolist():
            full[:, j] = quat_normalize(_natural_fill(t, q[:, j], rb[:, j]))
            ref[:, j] = _interp_reference(motion.rotations[:, j], rb[:, j])
        rows = np.flatnonzero(rb.any(axis=1))  # only the frames that change need new Euler angles
        eul = np.zeros(rot.shape)
        eul[np.ix_(rows, cols)] = joint_angles_from_local(skel, matrix_from_quat(full[np.ix_(rows, cols)]),
                                                          frame="joint", joints=cols.tolist(),
                                                          reference=ref[np.ix_(rows, cols)], chain=False)
        if q_new is not None:
            q_new[:, cols] = full[:, cols]
        for j in cols.tolist():
            rot[rb[:, j], j] = eul[rb[:, j], j]
            amount = np.rad2deg(quat_angle_between(q[rb[:, j], j], full[rb[:, j], j]))
            changes += [Change(int(f), skel.names[j], "rotation", kind, float(a))
                        for f, a in zip(np.flatnonzero(rb[:, j]), amount)]
    tr = motion.translations
    tcols = np.flatnonzero(tb.any(axis=0))
    if tr is not None and tcols.size:
        tr = np.array(tr, copy=True)
        for j in tcols.tolist():
            new = _natural_fill(t, tr[:, j], tb[:, j])
            amount = np.linalg.norm(new[tb[:, j]] - tr[tb[:, j], j], axis=-1)
            changes += [Change(int(f), skel.names[j], "translation", kind, float(a))
                        for f, a in zip(np.flatnonzero(tb[:, j]), amount)]
            tr[:, j] = new
    report = ChangeReport(tuple(sorted(changes, key=lambda c: (c.frame, c.joint, c.channel))))
    return replace(motion, rotations=rot, translations=tr), report, q_new


def despike(motion: Motion, **options: float) -> tuple[Motion, ChangeReport]:
    """Find spikes (:func:`find_spikes`, same options) and repair them (:func:`repair`)."""
    out, report, _ = _despike(motion, motion.quaternions(), **options)
    return out, report


def _despike(motion: Motion, q: Array, **options: float) -> tuple[Motion, ChangeReport, Array]:
    """:func:`despike` from known joint quaternions ``q``; also returns the repaired motion's quaternions."""
    rb, tb = find_spikes(motion, quaternions=q, **options)
    out, report, q_new = _repair(motion, rb, tb, "spike", q)
    return out, report, q if q_new is None else q_new


def fill_gaps(motion: Motion, missing: ArrayLike | None = None, *,
              translation_missing: ArrayLike | None = None) -> tuple[Motion, ChangeReport]:
    """Fill frames marked missing by spline interpolation from the good neighbours.

    ``missing`` is (F,) (whole frames) or (F, J) (per joint) bool for rotations; ``translation_missing`` the same
    for translations (default: as ``missing`` when that is given).  With neither, the gaps are
    :func:`find_gaps` (channels reading exactly zero).
    """
    rb: Any
    tb: Any
    if missing is None and translation_missing is None:
        rb, tb = find_gaps(motion)
    else:
        rb = missing if missing is not None else np.zeros(motion.n_frames, dtype=bool)
        tb = translation_missing if translation_missing is not None else missing
    return repair(motion, rb, tb, kind="gap")


def fill_gaps_array(values: ArrayLike, missing: ArrayLike | None = None, *, fps: float = 1.0,
                    quaternions: bool = False) -> Array:
    """Fill missing frames of plain arrays by natural cubic spline interpolation from the good frames.

    Parameters
    ----------
    values : array_like (F, ...)
        Per-frame samples; NaN marks missing values.
    missing : array_like of bool, optional
        (F,) whole frames, or ``values.shape`` (``values.shape[:-1]`` for quaternions) per value; default the
        NaN entries.
    fps : float
        Frame rate (only scales time; the fill does not depend on it).
    quaternions : bool
        ``values`` are quaternions (F, ..., 4): filled on the sphere (hemisphere-continuous components,
        renormalized); a quaternion is missing when any component is.

    Returns
    -------
    ndarray (F, ...)
        Finite everywhere; the given frames unchanged, leading and trailing gaps holding the nearest good frame.

    Raises
    ------
    InvalidInputError
        Fewer than two good frames in a column, inf values, or a mask of the wrong shape.
    """
    try:
        v = np.array(values, dtype=float, copy=True)
    except (TypeError, ValueError) as err:
        raise InvalidInputError(f"values must be numeric: {err}") from err
    if v.ndim < 1 or v.shape[0] == 0:
        raise InvalidInputError(f"values must be (F, ...) with F >= 1, got shape {v.shape}")
    if np.isinf(v).any():
        raise InvalidInputError("values must not contain inf (NaN marks a missing value)")
    if quaternions and (v.ndim < 2 or v.shape[-1] != 4):
        raise InvalidInputError(f"quaternions must have shape (F, ..., 4), got {v.shape}")
    item = v.shape[:-1] if quaternions else v.shape
    if missing is None:
        miss = np.isnan(v).any(axis=-1) if quaternions else np.isnan(v)
    else:
        m = np.asarray(missing, dtype=bool)
        if m.shape == (v.shape[0],):
            m = np.broadcast_to(m.reshape((-1,) + (1,) * (len(item) - 1)), item)
        if m.shape != item:
            raise InvalidInputError(f"missing must have shape ({v.shape[0]},) or {item}, got {m.shape}")
        miss = m | (np.isnan(v).any(axis=-1) if quaternions else np.isnan(v))
    t = np.arange(v.shape[0]) / float(fps)
    F = v.shape[0]
    if quaternions:
        flat = v.reshape(F, -1, 4)
        mflat = miss.reshape(F, -1)
        for c in np.flatnonzero(mflat.any(axis=0)).tolist():
            good = ~mflat[:, c]
            qc = flat[:, c].copy()
            qc[good] = hemisphere_continuous(quat_normalize(qc[good]))
            qc[~good] = 0.0
            flat[:, c] = quat_normalize(_natural_fill(t, qc, ~good))
        return flat.reshape(v.shape)
    flat2 = v.reshape(F, -1)
    mflat = miss.reshape(F, -1)
    for c in np.flatnonzero(mflat.any(axis=0)).tolist():
        col = flat2[:, c:c + 1].copy()
        col[mflat[:, c]] = 0.0
        flat2[:, c:c + 1] = _natural_fill(t, col, mflat[:, c])
    return flat2.reshape(v.shape)

