"""The quality report of a retarget: bone directions, feet on the floor, joint limit clamps.

* **Bone directions.**  Per mapped bone, the angle between the target's and the source's bone direction in world
  space (the segment from the bone's joint to its mapped child's joint, or to its tip for a leaf), per frame; the
  report gives the median over all frames (degrees).  Where the two skeletons' proportions differ (CMU's hip joints
  sit lower and further forward than the humanoid's) a bone's figure includes the rest-pose difference.
* **Feet.**  Per foot of the target, the frames where it is planted, by the motion-capture cleanup's detector
  (:func:`animkit.cleanup.detect_contacts` on the heel and toe points of :func:`animkit.cleanup.foot_points`: the
  foot bone's joint, and the toe bone's joint or the foot bone's tip; thresholds in the target's body heights).
  The report gives the lowest height over those frames of the foot's points (the joints and tips of its foot and
  toe bones; the floor is height 0): negative means the foot sinks into the floor.
* **Clamps.**  Values clamped to the target's joint limits, per joint, and the frames with any clamp.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..cleanup.body import Foot, body_height
from ..cleanup.contacts import detect_contacts, foot_points
from ..rig import forward_kinematics
from ..rig.motion import Motion
from .mapping import BoneMapping

__all__ = ["BoneQuality", "FootQuality", "RetargetReport", "quality_report", "segment_vectors"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class BoneQuality:
    """One mapped bone: ``median_angle_deg`` (NaN when the pair has no segment to compare), ``max_angle_deg``."""

    target: str
    source: str
    confidence: float
    median_angle_deg: float
    max_angle_deg: float


@dataclass(frozen=True)
class FootQuality:
    """One target foot: ``lowest_height`` over its ``contact_frames`` (target units; NaN when it never plants)."""

    side: str
    bones: tuple[str, ...]
    contact_frames: int
    lowest_height: float


@dataclass(frozen=True, eq=False)
class RetargetReport:
    """Quality figures of one retarget (see the module docstring).

    Attributes
    ----------
    bones : tuple of BoneQuality
        In target order.
    feet : tuple of FootQuality
    clamps : dict of str to int
        Clamped values per target joint (joints without clamps left out).
    clamped_frames, n_frames : int
    scale : float
        Root motion scale used.
    unmapped_target, unmapped_source : tuple of str
    """

    bones: tuple[BoneQuality, ...]
    feet: tuple[FootQuality, ...]
    clamps: dict[str, int]
    clamped_frames: int
    n_frames: int
    scale: float
    unmapped_target: tuple[str, ...]
    unmapped_source: tuple[str, ...]

    @property
    def median_angle_deg(self) -> float:
        """Median over the bones of their median direction angle (NaN-free bones only)."""
        v = [b.median_angle_deg for b in self.bones if np.isfinite(b.median_angle_deg)]
        return float(np.median(v)) if v else float("nan")

    @property
    def lowest_foot_height(self) -> float:
        """Lowest foot height over contact frames of all feet (NaN without feet or contacts)."""
        v = [f.lowest_height for f in self.feet if np.isfinite(f.lowest_height)]
        return float(min(v)) if v else float("nan")

    def table(self) -> str:
        """The report as text (what ``animkit retarget --report`` prints)."""
        w = max([len("target")] + [len(b.target) for b in self.bones])
        ws = max([len("source")] + [len(b.source) for b in self.bones])
        lines = [f"{'target':<{w}}  {'source':<{ws}}  confidence  median angle  max angle"]
        for b in self.bones:
            med = "-" if not np.isfinite(b.median_angle_deg) else f"{b.median_angle_deg:.1f} deg"
            mx = "-" if not np.isfinite(b.max_angle_deg) else f"{b.max_angle_deg:.1f} deg"
            lines.append(f"{b.target:<{w}}  {b.source:<{ws}}  {b.confidence:10.2f}  {med:>12}  {mx:>9}")
        lines.append(f"unmapped target bones ({len(self.unmapped_target)}, keep their rest pose): "
                     + (", ".join(self.unmapped_target) or "none"))
        lines.append(f"unmapped source bones ({len(self.unmapped_source)}, folded into mapped descendants): "
                     + (", ".join(self.unmapped_source) or "none"))
        lines.append(f"bone directions: median {self.median_angle_deg:.2f} deg over {len(self.bones)} mapped bones "
                     f"and {self.n_frames} frames")
        for f in self.feet:
            h = "never planted" if not np.isfinite(f.lowest_height) else f"lowest {f.lowest_height:.4g}"
            lines.append(f"foot {f.side} ({', '.join(f.bones)}): {f.contact_frames} contact frames, {h}")
        total = sum(self.clamps.values())
        lines.append(f"joint limits: {total} values clamped in {self.clamped_frames} of {self.n_frames} frames"
                     + (" (" + ", ".join(f"{k} {v}" for k, v in self.clamps.items()) + ")" if total else ""))
        lines.append(f"root motion scale: {self.scale:.6g}")
        return "\n".join(lines)


def _angles_deg(a: Array, b: Array) -> Array:
    """Angle (degrees) between direction arrays (..., 3), NaN where either is zero."""
    na, nb = np.linalg.norm(a, axis=-1), np.linalg.norm(b, axis=-1)
    cross = np.linalg.norm(np.cross(a, b), axis=-1)
    dot = np.sum(a * b, axis=-1)
    ang = np.degrees(np.arctan2(cross, dot))
    return np.asarray(np.where((na > 0) & (nb > 0), ang, np.nan))


def segment_vectors(world: NDArray[np.floating[Any]], extents: Array, directions: list[tuple[int, int]]) -> Array:
    """Segment vectors (f, n, 3) from bone ``a``'s joint to bone ``b``'s joint (``b == a``: its tip) of world
    transforms (f, J, 4, 4); zeros where ``b < 0``."""
    out = np.zeros((world.shape[0], len(directions), 3))
    for i, (a, b) in enumerate(directions):  # a loop over bones, not frames
        if b < 0:
            continue
        if b == a:
            out[:, i] = world[:, a, :3, :3] @ extents[a]
        else:
            out[:, i] = world[:, b, :3, 3] - world[:, a, :3, 3]
    return out


def quality_report(
    mapping: BoneMapping,
    motion: Motion,
    source_segments: Array,
    directions: Sequence[tuple[int, int, int, int]],
    feet: Sequence[Foot],
    *,
    scale: float,
    clamps: NDArray[np.int64],
    clamped_frames: NDArray[np.bool_],
    up_axis: int = 1,
    backend: str = "auto",
) -> RetargetReport:
    """Build the :class:`RetargetReport` of a retargeted ``motion`` (called by
    :meth:`animkit.retarget.RetargetPlan.apply`, which passes its ``directions`` and ``feet``).

    ``source_segments`` (F, n, 3) are the source's segment vectors of ``directions`` per frame (see
    :func:`segment_vectors`); ``feet`` the target's legs (the contact thresholds are in the
    target's body heights, :func:`animkit.cleanup.body_height`).
    """
    tgt = mapping.target
    F = motion.n_frames
    tdirs = [(k, kd) for k, kd, _, _ in directions]
    seg_t = np.zeros((F, len(tdirs), 3))
    tp = np.zeros((F, tgt.n_bones, 3))  # joints and bone tips per frame (the feet's points come from them)
    ttips = np.zeros((F, tgt.n_bones, 3))
    ext_t = np.asarray(tgt.extents, dtype=float)
    chunk = 8192
    for c0 in range(0, F, chunk):
        c1 = min(F, c0 + chunk)
        tr = None if motion.translations is None else motion.translations[c0:c1]
        fk = forward_kinematics(tgt, motion.rotations[c0:c1], tr, backend=backend)
        seg_t[c0:c1] = segment_vectors(fk.local_from_bone, ext_t, tdirs)
        tp[c0:c1] = fk.positions
        ttips[c0:c1] = fk.tips
        del fk
    ang = _angles_deg(seg_t, source_segments)  # (F, n)
    bones = []
    for i, pair in enumerate(mapping.pairs):
        col = ang[:, i]
        if directions[i][1] < 0 or not np.isfinite(col).any():
            bones.append(BoneQuality(pair.target, pair.source, pair.confidence, float("nan"), float("nan")))
        else:
            bones.append(BoneQuality(pair.target, pair.source, pair.confidence, float(np.nanmedian(col)),
                                     float(np.nanmax(col))))
    out_feet = []
    up = up_axis
    if feet:
        heel, toe = foot_points(tp, ttips, feet)
        _, _, contact = detect_contacts(heel, toe, motion.frame_time, body_height(tgt, up), up_axis=up)
    for i, foot in enumerate(feet):
        fb = [foot.ankle] + ([] if foot.toe is None else [foot.toe])
        h = np.concatenate([tp[:, fb, up], ttips[:, fb, up]], axis=1).min(axis=1)  # the foot's lowest point
        c = contact[:, i]
        lowest = float(h[c].min()) if c.any() else float("nan")
        out_feet.append(FootQuality(foot.name, tuple(tgt.names[b] for b in fb), int(c.sum()), lowest))
    cl = {tgt.names[j]: int(clamps[j].sum()) for j in range(tgt.n_bones) if clamps[j].sum()}
    return RetargetReport(tuple(bones), tuple(out_feet), cl, int(np.asarray(clamped_frames).sum()), F, scale,
                          mapping.unmapped_target, mapping.unmapped_source)
