"""``clean``: the cleanup steps in the order a mocap artist runs them, with one report.

1. fill gaps (frames marked missing, or channels reading exactly zero in a file);
2. repair spikes (outlier frames from joint velocity);
3. low-pass filter rotations (on the manifold) and translations, piece by piece between cuts;
4. fix foot skate (contacts, plants, two-bone IK), on the filtered motion.

Each step is optional; :class:`CleanResult` keeps the input, the output and what every step did.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import InvalidInputError
from ..rig.motion import Motion
from . import spikes as _spikes
from .contacts import FootContacts
from .filters import DEFAULT_CUTOFF, FILTERS, filter_motion, find_cuts
from .footskate import FootSkateReport, fix_foot_skate
from .spikes import ChangeReport

__all__ = ["CleanResult", "clean"]


@dataclass(frozen=True, eq=False)
class CleanResult:
    """Output of :func:`clean`.

    Attributes
    ----------
    motion : Motion
        The cleaned motion.
    original : Motion
        The input.
    filter : str or None
        Filter used (None: not filtered).
    cutoff : float or None
        Its cut-off in Hz.
    cuts : ndarray of int
        Frames that started a new piece (filtered separately).
    changes : ChangeReport
        Spike repairs and gap fills, frame by frame.
    skate : FootSkateReport or None
        Foot-skate cleanup report (None without ``feet``).
    body_height : float
    """

    motion: Motion
    original: Motion
    filter: str | None
    cutoff: float | None
    cuts: NDArray[np.int64]
    changes: ChangeReport
    skate: FootSkateReport | None
    body_height: float
    extras: dict[str, Any] = field(default_factory=dict)

    @property
    def contacts(self) -> FootContacts | None:
        """The foot contacts used by the foot-skate step (None without ``feet``)."""
        return None if self.skate is None else self.skate.contacts

    def displacement(self, backend: str | None = None) -> NDArray[np.float64]:
        """How far every joint moved, (F, J) file units (forward kinematics of input and output)."""
        from ._fk import motion_points

        p0, _ = motion_points(self.original, backend)
        p1, _ = motion_points(self.motion, backend)
        return np.asarray(np.linalg.norm(p1 - p0, axis=-1))


def clean(
    motion: Motion,
    *,
    filter: str | None = "butterworth",
    cutoff: float | None = None,
    order: int = 2,
    despike: bool = False,
    fill_gaps: bool | ArrayLike = False,
    feet: bool = False,
    feet_joints: Sequence[str] | str | None = None,
    blend: float = 0.1,
    floor: float | None = None,
    cuts: Sequence[int] | str | None = "auto",
    up_axis: int = 1,
    backend: str | None = None,
    spike_options: dict[str, float] | None = None,
    contact_options: dict[str, float] | None = None,
) -> CleanResult:
    """Clean a motion-capture take: gaps, spikes, filtering, foot skate (see the module docstring).

    Parameters
    ----------
    motion : Motion
    filter : {"butterworth", "savgol", "gaussian", "spline"} or None
        Low-pass filter (:mod:`animkit.cleanup.filters`); None skips filtering.
    cutoff : float, optional
        -3 dB cut-off in Hz (default 6 Hz, body capture at 30-120 fps).
    order : int
        Butterworth order.
    despike : bool
        Repair spikes (:func:`animkit.cleanup.despike`; options in ``spike_options``).
    fill_gaps : bool or array_like of bool
        True: fill the channels that read exactly zero (:func:`animkit.cleanup.find_gaps`); a mask (F,) or
        (F, J) marks the missing frames.
    feet : bool
        Fix foot skate (:func:`animkit.cleanup.fix_foot_skate`).
    feet_joints : sequence of str or str, optional
        Ankle joints (``"LeftFoot,RightFoot"``, optionally ``ankle:toe``) when the names are not recognized.
    blend : float
        Seconds over which foot corrections fade in and out.
    floor : float, optional
        Floor height (file units along the up axis).
    cuts : "auto", sequence of int or None
        Pieces filtered separately (see :func:`animkit.cleanup.filter_motion`).
    up_axis : int
        1 for y-up files (BVH, glTF).
    backend : str, optional
        Forward-kinematics backend.
    spike_options, contact_options : dict, optional
        Passed to :func:`animkit.cleanup.find_spikes` and :func:`animkit.cleanup.detect_contacts`.

    Returns
    -------
    CleanResult
    """
    from ._fk import motion_points
    from .body import body_height

    if filter is not None and filter not in FILTERS:
        raise InvalidInputError(f"filter must be one of {', '.join(FILTERS)} or None, got {filter!r}")
    if cutoff is not None and filter is None:
        raise InvalidInputError("cutoff needs a filter")
    fc = DEFAULT_CUTOFF if cutoff is None else float(cutoff)
    bh = body_height(motion.skeleton, up_axis)
    if feet:  # refuse a skeleton without feet before the long steps
        from .body import find_feet

        find_feet(motion.skeleton, feet_joints, up_axis=up_axis)
    m = motion
    changes = ChangeReport()
    if fill_gaps is not False and fill_gaps is not None:
        mask = None if fill_gaps is True else fill_gaps
        m, rep = _spikes.fill_gaps(m, mask)
        changes = changes + rep
    q = None
    if despike:
        m, rep, q = _spikes._despike(m, m.quaternions(), **(spike_options or {}))
        changes = changes + rep
    if cuts == "auto":
        pos, _ = motion_points(m, backend)
        cut_frames = find_cuts(pos, m.frame_time, bh)
    elif cuts is None:
        cut_frames = np.zeros(0, dtype=np.int64)
    else:
        cut_frames = np.asarray(cuts, dtype=np.int64)
    if filter is not None:
        m = filter_motion(m, filter, fc, order=order, cuts=cut_frames.tolist(), backend=backend, quaternions=q)
    skate = None
    if feet:
        m, skate = fix_foot_skate(m, feet=feet_joints, blend=blend, floor=floor, up_axis=up_axis, backend=backend,
                                  contact_options=contact_options)
    return CleanResult(m, motion, filter, fc if filter is not None else None, cut_frames, changes, skate, bh)

