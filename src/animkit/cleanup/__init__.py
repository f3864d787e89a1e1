"""Motion-capture cleanup: filtering, spikes and gaps, foot contacts and skate, keyframe reduction.

* :func:`clean` -- the steps in order (gaps, spikes, filter, foot skate) with one :class:`CleanResult`.
* Filters (:mod:`animkit.cleanup.filters`): zero-phase Butterworth, Savitzky-Golay, Gaussian, smoothing spline,
  cut-off in Hz; rotations on the manifold (:func:`filter_rotations`, :func:`filter_motion`, :func:`filter_clip`).
* Spikes and gaps (:mod:`animkit.cleanup.spikes`): :func:`find_spikes` (joint velocity, median / MAD),
  :func:`despike`, :func:`fill_gaps`, :func:`fill_gaps_array`; a frame-by-frame :class:`ChangeReport`.
* Feet (:mod:`animkit.cleanup.contacts`, :mod:`animkit.cleanup.footskate`): :func:`foot_contacts` (arrays, and
  :func:`contact_arrays` for a bake), :func:`fix_foot_skate` (Kovar et al. 2002 with analytic two-bone IK).
* Reduction (:mod:`animkit.cleanup.reduce`): :func:`reduce_motion` (keys per channel with a bound on joint
  positions in space, verified by forward kinematics), :func:`greedy_decimate` (the gltf-transform-style peer).
* The body (:mod:`animkit.cleanup.body`): :func:`body_height` (the unit of every threshold), :func:`find_feet`.

See ``docs/cleanup.md``.  Layer: above rig, ik and animation; below io.
"""

from .body import Foot, body_height, find_feet
from .contacts import FootContacts, contact_arrays, detect_contacts, foot_contacts, foot_points
from .filters import (
    DEFAULT_CUTOFF,
    FILTERS,
    filter_clip,
    filter_min_frames,
    filter_motion,
    filter_rotations,
    filter_signal,
    find_cuts,
    hemisphere_continuous,
)
from .footskate import FootSkateReport, fix_foot_skate, foot_skate
from .pipeline import CleanResult, clean
from .reduce import ReduceReport, greedy_decimate, motion_from_clip, reduce_motion
from .spikes import Change, ChangeReport, despike, fill_gaps, fill_gaps_array, find_gaps, find_spikes, repair

__all__ = [
    "DEFAULT_CUTOFF",
    "FILTERS",
    "Change",
    "ChangeReport",
    "CleanResult",
    "Foot",
    "FootContacts",
    "FootSkateReport",
    "ReduceReport",
    "body_height",
    "clean",
    "contact_arrays",
    "despike",
    "detect_contacts",
    "fill_gaps",
    "fill_gaps_array",
    "filter_clip",
    "filter_min_frames",
    "filter_motion",
    "filter_rotations",
    "filter_signal",
    "find_cuts",
    "find_feet",
    "find_gaps",
    "find_spikes",
    "fix_foot_skate",
    "foot_contacts",
    "foot_points",
    "foot_skate",
    "greedy_decimate",
    "hemisphere_continuous",
    "motion_from_clip",
    "reduce_motion",
    "repair",
]
