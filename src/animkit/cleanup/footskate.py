"""Foot-skate cleanup after Kovar, Schreiner and Gleicher (2002): plant each contact, reach it by two-bone IK.

For every contact span of a foot (:mod:`animkit.cleanup.contacts`):

1. **Plant.**  While the toe is on the ground the toe is pinned, otherwise the heel (the ankle).  The first phase
   of a span pins its point at the average of its positions over the phase (Kovar et al.'s choice: the smallest
   move in the mean); when the pinned point changes (heel strike, then the toe comes down) the new point is
   pinned where it is at that frame, so the correction is continuous.  The foot keeps its world orientation, so
   a pinned toe places the ankle at ``toe_plant - (toe - ankle)``.
2. **Blend.**  Outside the contacts the ankle correction falls to zero over ``blend`` seconds (smoothstep), or
   moves straight from one plant's correction to the next when two contacts are closer than twice that; frames
   further from any contact are not touched.
3. **Floor.**  No foot point goes below the floor: ``floor`` (file units along the up axis) when given, else
   each point's lowest height while it is on the ground in the input (in the pieces between cuts where the
   foot touches the ground at all).
4. **Reach.**  Where a corrected ankle is further from the hip than the leg reaches (more than the input's own
   extension and more than ``max_stretch`` of the leg length), the root is lowered just enough, the drop spread
   over ``blend`` seconds either side (a running maximum with a smoothstep taper, so it never falls short).
5. **IK.**  Each leg (hip -> knee -> ankle) is solved by :func:`animkit.ik.solve_two_bone` with a knee hint in
   the direction the input knee bends, nudged towards the toes (knees keep bending the way they bent, and a leg
   that was straight bends forward, the way its foot points), keeping the foot's world orientation; joints outside
   the legs and the root are unchanged except for the root's drop.

The result is verified by forward kinematics: :class:`FootSkateReport` gives the pinned points' largest drift
(0 to rounding where the leg reaches), the skate before and after (:func:`foot_skate`: mean horizontal toe speed
while the toe is on the ground, file units per second) and how far anything moved outside contacts and blends.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import InvalidInputError
from ..ik import solve_two_bone
from ..rig.motion import Motion
from ._fk import motion_fk
from ._runs import runs
from .body import Foot
from .contacts import FootContacts, foot_contacts, foot_points
from .filters import resolve_cuts

__all__ = ["FootSkateReport", "fix_foot_skate", "foot_skate"]

Array = NDArray[Any]


@dataclass(frozen=True, eq=False)
class FootSkateReport:
    """What :func:`fix_foot_skate` did, measured on the result by forward kinematics.

    Attributes
    ----------
    feet : tuple of str
    skate_before, skate_after : ndarray (n_feet,)
        Mean horizontal toe speed while the toe is on the ground (file units per second), input and output
        (:func:`foot_skate`).
    contact_skate_before, contact_skate_after : ndarray (n_feet,)
        The same over every contact frame of the foot (also counts a toe turning about a planted heel).
    frame_time : float
    body_height : float
    pin_error : float
        Largest distance of a pinned point from its plant over all contact frames (file units).
    unreached_frames : int
        Contact frames whose plant the leg could not reach even after lowering the root.
    root_drop : float
        Largest lowering of the root (file units).
    moved_outside : float
        Largest joint displacement in frames further than two blends from every contact (file units): one blend
        for the feet, one more for a root drop spread around the frames that need it; only the floor constraint
        moves frames further out.
    contacts : FootContacts
        The contacts used.
    """

    feet: tuple[str, ...]
    skate_before: Array
    skate_after: Array
    contact_skate_before: Array
    contact_skate_after: Array
    frame_time: float
    body_height: float
    pin_error: float
    unreached_frames: int
    root_drop: float
    moved_outside: float
    contacts: FootContacts

    def per_frame(self, speed: float) -> float:
        """A speed in file units per second as file units per frame."""
        return speed * self.frame_time


def foot_skate(positions: Array, tips: Array, contacts: FootContacts, up_axis: int = 1, *,
               frames: str = "toe") -> Array:
    """Foot skate (n_feet,): mean horizontal toe speed in file units per second, 0 for a foot without contacts.

    ``frames="toe"`` (the usual measure: the toe is on the ground) averages over frames whose toe and previous
    frame's toe are both on the ground; ``frames="contact"`` over all contact frames of the foot (it then also
    counts a toe turning about a planted heel, which is motion, not skate).
    """
    if frames not in ("toe", "contact"):
        raise InvalidInputError(f"frames must be 'toe' or 'contact', got {frames!r}")
    _, toe = foot_points(positions, tips, contacts.feet)
    hor = np.delete(toe, up_axis, axis=-1)
    if hor.shape[0] < 2:
        return np.zeros(len(contacts.feet))
    v = np.linalg.norm(np.diff(hor, axis=0), axis=-1) / contacts.frame_time  # (F-1, n)
    lab = contacts.toe if frames == "toe" else contacts.contact
    both = lab[1:] & lab[:-1]
    n = both.sum(axis=0)
    return np.asarray(np.where(n > 0, np.sum(np.where(both, v, 0.0), axis=0) / np.maximum(n, 1), 0.0))


def _smoothstep(x: Array) -> Array:
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def _pin_modes(contact: Array, toe_on: Array, heel_on: Array) -> Array:
    """Per frame: True where the toe is the pinned point (toe down), False where the heel is; contact frames with
    neither down keep the previous frame's point, a span starting with neither pins the heel."""
    mode = np.where(toe_on, 1, np.where(heel_on, 0, -1))
    out = np.zeros(contact.size, dtype=bool)
    s, e = runs(contact)
    for a, b in zip(s.tolist(), e.tolist()):
        m = mode[a:b].copy()
        if m[0] < 0:
            m[0] = 0
        for k in range(1, m.size):
            if m[k] < 0:
                m[k] = m[k - 1]
        out[a:b] = m == 1
    return out


def _plant(heel: Array, toe: Array, contact: Array, toe_pinned: Array) -> tuple[Array, Array]:
    """Ankle correction d (F, 3) on the contact frames of one foot, and the pinned point's plant (F, 3) (NaN
    outside contacts)."""
    F = heel.shape[0]
    d = np.zeros((F, 3))
    plant = np.full((F, 3), np.nan)
    s, e = runs(contact)
    for a, b in zip(s.tolist(), e.tolist()):
        mode = toe_pinned[a:b]
        starts = np.flatnonzero(np.concatenate([[True], mode[1:] != mode[:-1]]))
        ends = np.concatenate([starts[1:], [mode.size]])
        for k, (u, v) in enumerate(zip(starts.tolist(), ends.tolist())):
            fr = slice(a + u, a + v)
            point = toe if mode[u] else heel
            p = point[fr].mean(axis=0) if k == 0 else point[a + u] + d[a + u - 1]
            plant[fr] = p
            d[fr] = p - point[fr]  # the ankle moves by what the pinned point must move (the foot is rigid)
    return d, plant


def _blend(d: Array, contact: Array, nb: int) -> Array:
    """Extend the ankle correction beyond the contacts: ramps of ``nb`` frames, or a bridge between close ones."""
    F = d.shape[0]
    out = np.where(contact[:, None], d, 0.0)
    s, e = runs(contact)
    if s.size == 0:
        return out
    bounds = [(-1, int(s[0]))] + [(int(e[k]) - 1, int(s[k + 1])) for k in range(s.size - 1)] + [
        (int(e[-1]) - 1, F)]
    for lo, hi in bounds:  # gap frames lo+1 .. hi-1, lo / hi are contact frames (or -1 / F at the clip ends)
        n = hi - lo - 1
        if n <= 0:
            continue
        fr = np.arange(lo + 1, hi)
        if lo >= 0 and hi < F and n <= 2 * nb:
            w = _smoothstep((fr - lo) / (n + 1.0))[:, None]
            out[fr] = (1 - w) * d[lo] + w * d[hi]
            continue
        if lo >= 0:
            k = np.arange(1, min(nb, n) + 1)
            out[lo + k] = d[lo] * (1 - _smoothstep(k / (nb + 1.0)))[:, None]
        if hi < F:
            k = np.arange(1, min(nb, n) + 1)
            out[hi - k] = d[hi] * (1 - _smoothstep(k / (nb + 1.0)))[:, None]
    return out


def _taper_max(x: Array, nb: int) -> Array:
    """Running maximum of ``x`` (F,) with a smoothstep taper over ``nb`` frames: >= x everywhere, smooth ramps."""
    out = x.copy()
    for k in range(1, nb + 1):
        w = 1.0 - _smoothstep(np.array(k / (nb + 1.0)))
        out[k:] = np.maximum(out[k:], w * x[:-k])
        out[:-k] = np.maximum(out[:-k], w * x[k:])
    return out


def _drop_needed(hip: Array, target: Array, limit: Array, up: Array) -> Array:
    """Smallest root drop delta >= 0 (F,) with |target - (hip - delta up)| <= limit (closest approach if none)."""
    v = target - hip
    vu = v @ up
    vv = np.sum(v * v, axis=-1)
    disc = vu * vu - vv + limit * limit
    far = vv > limit * limit
    root = -vu - np.sqrt(np.maximum(disc, 0.0))
    delta = np.where(disc >= 0, root, -vu)
    return np.where(far, np.maximum(delta, 0.0), 0.0)


def fix_foot_skate(
    motion: Motion,
    contacts: FootContacts | None = None,
    *,
    feet: Sequence[Foot] | Sequence[str] | str | None = None,
    blend: float = 0.1,
    floor: float | None = None,
    max_stretch: float = 0.999,
    cuts: Sequence[int] | str | None = "auto",
    up_axis: int = 1,
    backend: str | None = None,
    contact_options: dict[str, float] | None = None,
) -> tuple[Motion, FootSkateReport]:
    """Remove foot skate: plant every contact and reach the plants by two-bone IK (see the module docstring).

    Parameters
    ----------
    motion : Motion
    contacts : FootContacts, optional
        Default: :func:`animkit.cleanup.foot_contacts` of ``motion`` (with ``feet`` and ``contact_options``).
    feet : sequence of Foot or joint names, optional
        The legs (default: found by name).
    blend : float
        Seconds over which a correction fades in and out (at least one frame).
    floor : float, optional
        Floor height along the up axis (file units); default: each foot point's lowest planted height.
    max_stretch : float
        Fraction of the full leg length the IK may use before the root is lowered (a straight knee snaps).
    cuts : "auto", sequence of int or None
        Frames starting a new piece (a T-pose frame before the take, a splice: :func:`animkit.cleanup.find_cuts`
        with ``"auto"``); corrections never blend across a cut.
    up_axis : int
        0, 1 or 2 (1: y up).
    backend : str, optional
        Forward-kinematics backend.
    contact_options : dict, optional
        Thresholds for :func:`animkit.cleanup.detect_contacts` when ``contacts`` is not given.

    Returns
    -------
    Motion
        The corrected motion (same skeleton and frame time; the root gets translations if it is lowered).
    FootSkateReport
    """
    if not (np.isfinite(blend) and blend >= 0):
        raise InvalidInputError(f"blend must be a non-negative number of seconds, got {blend!r}")
    if not (0.5 < max_stretch <= 1.0):
        raise InvalidInputError(f"max_stretch must be in (0.5, 1], got {max_stretch!r}")
    if floor is not None and not np.isfinite(floor):
        raise InvalidInputError(f"floor must be a finite height, got {floor!r}")
    skel = motion.skeleton
    if contacts is None:
        contacts = foot_contacts(motion, feet, up_axis=up_axis, backend=backend, points=None,
                                 **(contact_options or {}))
    elif contacts.contact.shape[0] != motion.n_frames:
        raise InvalidInputError(f"contacts has {contacts.contact.shape[0]} frames, the motion {motion.n_frames}")
    ft = contacts.feet
    F = motion.n_frames
    nb = max(1, round(blend / motion.frame_time)) if blend > 0 else 0
    fk = motion_fk(motion, backend)
    lfb = np.array(fk.local_from_bone, dtype=float)
    pos = lfb[..., :3, 3]
    tips = np.asarray(fk.tips)
    heel, toe = foot_points(pos, tips, ft)
    up = np.zeros(3)
    up[up_axis] = 1.0
    _, pieces = resolve_cuts(cuts, F, lambda: pos, motion.frame_time, contacts.body_height)
    # 1-3: ankle targets
    corr = np.zeros((F, len(ft), 3))
    plants = np.full((F, len(ft), 3), np.nan)
    pinned_toe = np.zeros((F, len(ft)), dtype=bool)
    for i in range(len(ft)):
        c = contacts.contact[:, i]
        pinned_toe[:, i] = _pin_modes(c, contacts.toe[:, i], contacts.heel[:, i])
        d = np.zeros((F, 3))
        plant = np.full((F, 3), np.nan)
        for a, b in pieces:  # plants and blends never reach across a cut
            dp, pp = _plant(heel[a:b, i], toe[a:b, i], c[a:b], pinned_toe[a:b, i])
            d[a:b], plant[a:b] = _blend(dp, c[a:b], nb), pp
        new_heel = heel[:, i] + d
        new_toe = toe[:, i] + d
        if floor is not None:
            fh = ft_ = float(floor)
        else:
            hz, tz = heel[:, i, up_axis], toe[:, i, up_axis]
            fh = float(hz[contacts.heel[:, i]].min()) if contacts.heel[:, i].any() else -np.inf
            ft_ = float(tz[contacts.toe[:, i]].min()) if contacts.toe[:, i].any() else -np.inf
        lift = np.maximum(0.0, np.maximum(fh - new_heel[:, up_axis], ft_ - new_toe[:, up_axis]))
        for a, b in pieces:  # a piece where this foot never touches the ground (a T-pose frame) is left alone
            if not c[a:b].any():
                lift[a:b] = 0.0
        d[:, up_axis] += lift
        plant[:, up_axis] += np.where(np.isnan(plant[:, up_axis]), 0.0, lift)
        corr[:, i] = d
        plants[:, i] = plant
    target = heel + corr
    # 4: root drop where a leg cannot reach
    hip = pos[:, [f.hip for f in ft]]
    knee = pos[:, [f.knee for f in ft]]
    leg = np.linalg.norm(knee - hip, axis=-1) + np.linalg.norm(heel - knee, axis=-1)
    limit = np.maximum(np.linalg.norm(heel - hip, axis=-1), max_stretch * leg)
    drop = np.zeros(F)
    for i in range(len(ft)):
        drop = np.maximum(drop, _drop_needed(hip[:, i], target[:, i], limit[:, i], up))
    if nb:
        for a, b in pieces:
            drop[a:b] = _taper_max(drop[a:b], nb)
    roots = {skel.chain(f.hip)[-1] for f in ft}
    if len(roots) > 1:
        raise InvalidInputError("the feet hang from different roots; cannot lower one root for both")
    shift = -drop[:, None] * up
    rotations = np.array(motion.rotations, copy=True)
    translations = None if motion.translations is None else np.array(motion.translations, copy=True)
    if np.any(drop > 0):
        root = roots.pop()
        if translations is None:
            translations = np.zeros(rotations.shape)
        translations[:, root] += shift
    # 5: IK on the frames that change
    lfb_s = lfb.copy()
    lfb_s[..., :3, 3] += shift[:, None, :]
    unreached = 0
    for i, f in enumerate(ft):
        busy = np.flatnonzero(np.any(corr[:, i] != 0, axis=-1) | (drop > 0))
        if busy.size == 0:
            continue
        sol = solve_two_bone(skel, rotations[busy], (f.hip, f.knee, f.ankle), target[busy, i],
                             pole=_knee_hint(lfb_s[busy, :, :3, 3], f, toe[busy, i] + shift[busy]),
                             keep_tip_orientation=True, local_from_bone=lfb_s[busy])
        rotations[busy] = sol.pose
        unreached += int(np.sum(~sol.reached & contacts.contact[busy, i]))
    out = replace(motion, rotations=rotations, translations=translations)
    # verification by forward kinematics
    fk2 = motion_fk(out, backend)
    pos2 = np.asarray(fk2.positions)
    tips2 = np.asarray(fk2.tips)
    heel2, toe2 = foot_points(pos2, tips2, ft)
    pin = 0.0
    for i in range(len(ft)):
        c = contacts.contact[:, i]
        if not c.any():
            continue
        now = np.where(pinned_toe[:, i, None], toe2[:, i], heel2[:, i])
        err = np.linalg.norm(np.where(c[:, None], now - plants[:, i], 0.0), axis=-1)
        pin = max(pin, float(err.max()))
    near = np.zeros(F, dtype=bool)
    for i in range(len(ft)):  # a root drop spreads one blend beyond the blend frames that may need it
        near |= _dilate(contacts.contact[:, i], 2 * nb)
    moved = np.linalg.norm(pos2 - pos, axis=-1).max(axis=-1) if F else np.zeros(0)
    report = FootSkateReport(
        contacts.names,
        foot_skate(pos, tips, contacts, up_axis),
        foot_skate(pos2, tips2, contacts, up_axis),
        foot_skate(pos, tips, contacts, up_axis, frames="contact"),
        foot_skate(pos2, tips2, contacts, up_axis, frames="contact"),
        motion.frame_time,
        contacts.body_height,
        pin,
        unreached,
        float(drop.max(initial=0.0)),
        float(moved[~near].max(initial=0.0)),
        contacts,
    )
    return out, report



def _knee_hint(pos: Array, f: Foot, toe: Array) -> Array:
    """Knee hint (F, 3): the knee pushed away from the hip-ankle line the way it bends, plus 5% of the leg length
    towards the toes (so a straight leg, whose bend is undefined, bends forward, the way its foot points)."""
    hip, knee, ankle = pos[:, f.hip], pos[:, f.knee], pos[:, f.ankle]
    axis = ankle - hip
    axis = axis / np.maximum(np.linalg.norm(axis, axis=-1, keepdims=True), 1e-12)

    def perp(v: Array) -> Array:
        result: Array = v - np.sum(v * axis, axis=-1, keepdims=True) * axis
        return result

    bend = perp(knee - hip)
    fwd = perp(toe - ankle)
    fwd = fwd / np.maximum(np.linalg.norm(fwd, axis=-1, keepdims=True), 1e-12)
    leg = np.linalg.norm(knee - hip, axis=-1, keepdims=True) + np.linalg.norm(ankle - knee, axis=-1, keepdims=True)
    result: Array = knee + bend + 0.05 * leg * fwd
    return result


def _dilate(mask: Array, n: int) -> Array:
    out = mask.copy()
    for k in range(1, n + 1):
        out[k:] |= mask[:-k]
        out[:-k] |= mask[k:]
    return out

