"""Foot contacts per foot per frame, from heel and toe speed and height, with hysteresis and minimum durations.

A point (the ankle as the heel, the toe joint as the toe) is *on the ground* in a frame when it is both low and
slow:

* **height** above the local ground, where the ground is the point's lowest height within ``ground_window``
  seconds either side (a running minimum of a 5-frame running median, so a sloped floor, stairs or a drifting
  calibration do not defeat a fixed threshold, and a one- or two-frame glitch or T-pose frame is not taken for
  the ground);
* **speed** -- the smaller of the backward and forward one-frame speeds (a still frame next to a moving one is
  still; a single-frame spike does not make a still foot move).

Thresholds are in body heights (:func:`animkit.cleanup.body_height`) and body heights per second, so they work
in any units: a contact starts where height < ``height`` and speed < ``speed`` and lasts while height <
``height_off`` and speed < ``speed_off`` (hysteresis: noise at the threshold does not chatter).  A foot is in
contact when its heel or its toe is; gaps shorter than ``min_gap`` seconds are closed.  A contact is a plant, so
where the point on the ground (the toe while it is down, else the heel) has slid more than ``max_slide`` body
heights since the contact began (a shuffle, a dance slide) the contact is cut there, ``min_gap`` seconds
released around the cut; contacts shorter than ``min_contact`` seconds are dropped.

Defaults (0.02 / 0.04 body heights, 0.3 / 0.6 body heights per second, 0.08 s, 0.06 body heights of slide) were
set on the CMU walks at 120 fps: planted feet there move 0.01-0.2 body heights per second, sit within 0.02 of the
local ground and skate up to 0.05 body heights over a stance; swinging feet move 1-3 body heights per second.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._shapes import as_float_array
from ..errors import InvalidInputError
from ..rig.motion import Motion
from ._runs import drop_short, fill_short_gaps, hysteresis, runs
from .body import Foot, body_height, find_feet

__all__ = ["FootContacts", "contact_arrays", "detect_contacts", "foot_contacts", "foot_points"]

Array = NDArray[Any]
BoolArray = NDArray[Any]

DEFAULTS: dict[str, float] = {"height": 0.02, "height_off": 0.04, "speed": 0.3, "speed_off": 0.6,
                              "min_contact": 0.08, "min_gap": 0.08, "ground_window": 1.0, "max_slide": 0.06}


@dataclass(frozen=True, eq=False)
class FootContacts:
    """Foot contact labels of a motion.

    Attributes
    ----------
    feet : tuple of Foot
        The legs, in column order.
    contact, heel, toe : ndarray (F, n_feet) of bool
        Foot in contact (heel or toe), heel on the ground, toe on the ground.
    frame_time : float
        Seconds per frame.
    body_height : float
        The unit of the thresholds, in file units.
    """

    feet: tuple[Foot, ...]
    contact: BoolArray
    heel: BoolArray
    toe: BoolArray
    frame_time: float
    body_height: float

    @property
    def names(self) -> tuple[str, ...]:
        """Foot names (``"left"``, ``"right"``, ...)."""
        return tuple(f.name for f in self.feet)

    def spans(self, foot: int | str) -> list[tuple[int, int]]:
        """Contact spans of one foot as (first frame, last frame) pairs, inclusive."""
        i = self.names.index(foot) if isinstance(foot, str) else int(foot)
        s, e = runs(self.contact[:, i])
        return [(int(a), int(b) - 1) for a, b in zip(s, e)]

    def to_arrays(self, skeleton: Any = None) -> dict[str, NDArray[Any]]:
        """The labels as named arrays (what ``bake`` writes): ``foot_names[n]``, ``foot_contacts[F, n]``,
        ``heel_contacts[F, n]``, ``toe_contacts[F, n]`` (bool), and with a skeleton ``foot_joints[n, 4]`` (hip,
        knee, ankle, toe names; "" when the foot has no toe joint)."""
        out: dict[str, NDArray[Any]] = {
            "foot_names": np.array(self.names, dtype=str),
            "foot_contacts": self.contact.copy(),
            "heel_contacts": self.heel.copy(),
            "toe_contacts": self.toe.copy(),
        }
        if skeleton is not None:
            nm = skeleton.names
            out["foot_joints"] = np.array([[nm[f.hip], nm[f.knee], nm[f.ankle], "" if f.toe is None else nm[f.toe]]
                                           for f in self.feet], dtype=str).reshape(len(self.feet), 4)
        return out


def foot_points(positions: Array, tips: Array, feet: Sequence[Foot]) -> tuple[Array, Array]:
    """Heel and toe points (F, n_feet, 3) from joint positions and bone tips (F, J, 3).

    The heel is the ankle joint; the toe is the toe joint, or the ankle bone's tip when the foot has no toe joint.
    """
    heel = positions[:, [f.ankle for f in feet]]
    toe = np.stack([positions[:, f.toe] if f.toe is not None else tips[:, f.ankle] for f in feet], axis=1)
    return heel, toe


def _speed(x: Array, frame_time: float) -> Array:
    if x.shape[0] < 2:
        return np.zeros(x.shape[:-1])
    step = np.linalg.norm(np.diff(x, axis=0), axis=-1) / frame_time
    back = np.concatenate([step[:1], step])
    fwd = np.concatenate([step, step[-1:]])
    result: Array = np.minimum(back, fwd)
    return result


def _check_params(params: dict[str, float]) -> dict[str, float]:
    unknown = set(params) - set(DEFAULTS)
    if unknown:
        raise InvalidInputError(f"unknown contact option(s) {sorted(unknown)}; allowed: {sorted(DEFAULTS)}")
    p = {**DEFAULTS, **{k: float(v) for k, v in params.items() if v is not None}}
    for k, v in p.items():
        if not (np.isfinite(v) and v > 0):
            raise InvalidInputError(f"contact option {k} must be a positive number, got {v!r}")
    if p["height_off"] < p["height"] or p["speed_off"] < p["speed"]:
        raise InvalidInputError("height_off / speed_off (leaving contact) must be at least height / speed "
                                f"(entering), got {p['height_off']} < {p['height']} or {p['speed_off']} < {p['speed']}")
    return p


def detect_contacts(heel: Any, toe: Any, frame_time: float, body_height: float, *, up_axis: int = 1,
                    **params: float) -> tuple[BoolArray, BoolArray, BoolArray]:
    """Contact labels from heel and toe trajectories.

    Parameters
    ----------
    heel, toe : array_like (F, n_feet, 3)
        Point positions per frame (file units).
    frame_time : float
        Seconds per frame.
    body_height : float
        File units per body height (the unit of the thresholds).
    up_axis : int
        0, 1 or 2 (1: y up, as BVH and glTF).
    **params
        ``height``, ``height_off``, ``max_slide`` (body heights), ``speed``, ``speed_off`` (body heights per
        second), ``min_contact``, ``min_gap``, ``ground_window`` (seconds); defaults in :data:`DEFAULTS` and the
        module docstring.

    Returns
    -------
    heel_contact, toe_contact, contact : ndarray (F, n_feet) of bool
    """
    from scipy.ndimage import median_filter, minimum_filter1d

    p = _check_params(params)
    h = as_float_array("heel", heel, trailing=(None, 3))
    t = as_float_array("toe", toe, trailing=(None, 3))
    if h.ndim != 3 or h.shape != t.shape:
        raise InvalidInputError(f"heel and toe must both have shape (F, n_feet, 3), got {h.shape} and {t.shape}")
    dt = float(frame_time)
    bh = float(body_height)
    if not (dt > 0 and np.isfinite(dt) and bh > 0 and np.isfinite(bh)):
        raise InvalidInputError(f"frame_time and body_height must be positive, got {frame_time!r}, {body_height!r}")
    F = h.shape[0]
    win = max(1, round(p["ground_window"] / dt))
    labels = []
    for x in (h, t):
        z = x[..., up_axis]
        # running minimum of a 5-frame median (a glitch or a T-pose frame of one or two frames is not the ground)
        zm = median_filter(z, size=(min(5, 2 * (F // 2) - 1 if F > 2 else 1), 1), mode="reflect") if F > 2 else z
        ground = minimum_filter1d(zm, size=2 * win + 1, axis=0, mode="nearest") if F else z
        above = (z - ground) / bh
        v = _speed(x, dt) / bh
        on = (above < p["height"]) & (v < p["speed"])
        hold = (above < p["height_off"]) & (v < p["speed_off"])
        labels.append(np.stack([hysteresis(on[:, i], hold[:, i]) for i in range(h.shape[1])], axis=1)
                      if F else on)
    heel_c, toe_c = labels
    n_min = max(1, round(p["min_contact"] / dt))
    n_gap = max(1, round(p["min_gap"] / dt))
    contact = heel_c | toe_c
    for i in range(contact.shape[1]):
        c = drop_short(fill_short_gaps(contact[:, i], n_gap), n_min)
        c = _split_slides(c, toe_c[:, i], h[:, i], t[:, i], p["max_slide"] * bh, max(2, n_gap), up_axis)
        contact[:, i] = drop_short(c, n_min)
    return heel_c & contact, toe_c & contact, contact


def _split_slides(contact: BoolArray, toe_on: BoolArray, heel: Array, toe: Array, max_slide: float, gap: int,
                  up_axis: int) -> BoolArray:
    """Cut contacts where the point on the ground (the toe while it is down, else the heel) has slid more than
    ``max_slide`` (horizontally, file units) since the contact (or the last cut) began; ``gap`` frames around
    each cut are released, so each piece is one plant."""
    out = contact.copy()
    s, e = runs(contact)
    for a, b in zip(s.tolist(), e.tolist()):
        inc = np.zeros((b - a, 3))
        # displacement of the same point from one frame to the next (the pinned point may change)
        same = np.where(toe_on[a + 1:b, None], toe[a + 1:b] - toe[a:b - 1], heel[a + 1:b] - heel[a:b - 1])
        inc[1:] = same
        inc[:, up_axis] = 0.0
        start = 0
        while start < b - a:
            drift = np.linalg.norm(np.cumsum(inc[start:], axis=0) - inc[start], axis=-1)
            over = np.flatnonzero(drift > max_slide)
            if over.size == 0:
                break
            cut = start + int(over[0])
            lo, hi = max(start, cut - gap // 2), min(b - a, cut + (gap + 1) // 2)
            out[a + lo:a + hi] = False
            start = hi
    return out


def foot_contacts(motion: Motion, feet: Sequence[Foot] | Sequence[str] | str | None = None, *, up_axis: int = 1,
                  backend: str | None = None, points: tuple[Any, Any] | None = None, **params: float
                  ) -> FootContacts:
    """Foot contacts of a motion (see the module docstring for the rule and :func:`detect_contacts` for options).

    Parameters
    ----------
    motion : Motion
        Its frames are taken as evenly spaced, ``motion.frame_time`` seconds apart.
    feet : sequence of Foot, or joint names for :func:`animkit.cleanup.find_feet`, optional
        Default: found by name.
    up_axis : int
        Up axis of the file (1 for BVH / glTF).
    backend : str, optional
        Forward-kinematics backend.
    points : (positions, tips), optional
        Joint positions and bone tips (F, J, 3) of every frame of ``motion`` in rig-local space, when the caller
        has them already (the bake runs forward kinematics in chunks): no second forward kinematics.
    """
    skel = motion.skeleton
    ft = _resolve_feet(skel, feet, up_axis)
    bh = body_height(skel, up_axis)
    pos: Array
    tips: Array
    if points is None:
        from ._fk import motion_points

        pos, tips = motion_points(motion, backend)
    else:
        want = (motion.n_frames, skel.n_bones, 3)
        pos = as_float_array("points[0] (positions)", points[0], trailing=(None, 3))
        tips = as_float_array("points[1] (tips)", points[1], trailing=(None, 3))
        if pos.shape != want or tips.shape != want:
            raise InvalidInputError(f"points must be two arrays of shape {want} (positions, tips), got {pos.shape} "
                                    f"and {tips.shape}")
    heel, toe = foot_points(pos, tips, ft)
    hc, tc, c = detect_contacts(heel, toe, motion.frame_time, bh, up_axis=up_axis, **params)
    return FootContacts(ft, c, hc, tc, motion.frame_time, bh)


def _resolve_feet(skel: Any, feet: Any, up_axis: int) -> tuple[Foot, ...]:
    if feet is None or isinstance(feet, str):
        return find_feet(skel, feet, up_axis=up_axis)
    items = list(feet)
    if items and all(isinstance(f, Foot) for f in items):
        return tuple(items)
    return find_feet(skel, [str(f) for f in items], up_axis=up_axis)


def contact_arrays(motion: Motion, feet: Sequence[Foot] | Sequence[str] | str | None = None, **options: Any
                   ) -> dict[str, NDArray[Any]]:
    """Foot contacts of ``motion`` as named arrays for a bake (see :meth:`FootContacts.to_arrays`)."""
    return foot_contacts(motion, feet, **options).to_arrays(motion.skeleton)
