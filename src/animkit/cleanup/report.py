"""Reports of cleanup and reduction: table rows (for ``animkit clean --report`` / ``reduce --report``) and PNG
figures (matplotlib, imported only when a figure is drawn).

* :func:`clean_rows` / :func:`reduce_rows` -- ``(what, value)`` pairs, file units and body heights side by side.
* :func:`plot_clean` -- the joint that moved most (its position before and after) and each foot's heel and toe
  height with the contact spans shaded.
* :func:`plot_reduce` -- the worst joint's position in the dense motion and in the reduced clip, keys marked.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..animation.paths import bone_path
from ..errors import MissingDependencyError
from ..rig.motion import Motion
from .pipeline import CleanResult
from .reduce import ReduceReport, motion_from_clip

__all__ = ["clean_rows", "plot_clean", "plot_reduce", "reduce_rows"]


def _len(x: float, bh: float) -> str:
    return f"{x:.4g} ({100 * x / bh:.3g}% of body height)"


def clean_rows(result: CleanResult, backend: str | None = None) -> list[tuple[str, str]]:
    """What :func:`animkit.cleanup.clean` did, as ``(what, value)`` rows."""
    m = result.original
    bh = result.body_height
    rows = [("frames", f"{m.n_frames} at {m.fps:.6g} fps, {m.skeleton.n_bones} joints"),
            ("body height", f"{bh:.4g} file units")]
    if result.filter is not None:
        pieces = f", pieces cut at frames {result.cuts.tolist()}" if result.cuts.size else ""
        rows.append(("filter", f"{result.filter} at {result.cutoff:g} Hz{pieces}"))
    else:
        rows.append(("filter", "none"))
    summ = result.changes.summary()
    frames = result.changes.frames
    shown = ", ".join(str(f) for f in frames[:12]) + (", ..." if frames.size > 12 else "")
    rows.append(("spikes repaired", f"{summ['spike']} joint values"))
    rows.append(("gaps filled", f"{summ['gap']} joint values"))
    rows.append(("frames changed by repairs", f"{summ['frames']}" + (f" ({shown})" if frames.size else "")))
    sk = result.skate
    if sk is not None:
        c = sk.contacts
        for i, name in enumerate(sk.feet):
            rows.append((f"{name} foot contacts", f"{len(c.spans(i))} spans, {100 * c.contact[:, i].mean():.1f}% of "
                                                  "frames"))
            rows.append((f"{name} skate, toe on the ground",
                         f"{sk.per_frame(sk.skate_before[i]):.4g} -> {sk.per_frame(sk.skate_after[i]):.4g} file units "
                         "per frame"))
            rows.append((f"{name} skate, all contact frames",
                         f"{sk.per_frame(sk.contact_skate_before[i]):.4g} -> "
                         f"{sk.per_frame(sk.contact_skate_after[i]):.4g} file units per frame"))
        rows.append(("planted points drift", _len(sk.pin_error, bh)))
        rows.append(("root lowered by up to", _len(sk.root_drop, bh)))
        if sk.unreached_frames:
            rows.append(("contact frames out of reach", str(sk.unreached_frames)))
    disp = result.displacement(backend)
    if disp.size:
        f, j = np.unravel_index(int(np.argmax(disp)), disp.shape)
        rows.append(("largest joint move", f"{_len(float(disp[f, j]), bh)}, {m.skeleton.names[j]} at frame {f}"))
        rows.append(("RMS joint move", _len(float(np.sqrt(np.mean(disp ** 2))), bh)))
    return rows


def reduce_rows(reports: Sequence[ReduceReport]) -> list[tuple[str, str, str, str, str]]:
    """Rows ``(method, keys kept, kinds, worst error, where)`` for reduction reports (ours, and the greedy
    per-channel peer of :func:`animkit.cleanup.greedy_decimate`)."""
    out = []
    for r in reports:
        label = (f"bounded, {100 * r.tolerance / r.body_height:.3g}% of body height" if r.method == "bounded"
                 else f"greedy peer, {r.tolerance:g} per value")
        kinds = ", ".join(f"{k} {n}" for k, n in r.kinds.items() if n)
        out.append((label, f"{r.keys} of {r.dense_keys} ({100 * r.fraction:.2f}%)", kinds,
                    _len(r.worst_error, r.body_height), f"{r.worst_point} at frame {r.worst_frame}"))
    return out


def _pyplot() -> Any:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as err:  # pragma: no cover - matplotlib is in the viz extra
        raise MissingDependencyError("PNG reports need matplotlib: pip install 'animkit[viz]'") from err
    return plt


def plot_clean(result: CleanResult, out: str | os.PathLike[str], *, up_axis: int = 1,
               backend: str | None = None) -> Path:
    """Draw the cleanup report figure to ``out`` (PNG); returns the path."""
    from ._fk import motion_points
    from .contacts import foot_points

    plt = _pyplot()
    p0, _ = motion_points(result.original, backend)
    p1, t1 = motion_points(result.motion, backend)
    disp = np.linalg.norm(p1 - p0, axis=-1)
    j = int(np.argmax(np.sqrt(np.mean(disp ** 2, axis=0)))) if disp.size else 0
    times = result.original.times
    sk = result.skate
    n_rows = 2 if sk is not None else 1
    fig, axes = plt.subplots(n_rows, 1, figsize=(10, 3.2 * n_rows), squeeze=False)
    ax = axes[0, 0]
    for k, lab in enumerate("xyz"):
        line = ax.plot(times, p0[:, j, k], lw=0.8, alpha=0.6, label=f"{lab} before")[0]
        ax.plot(times, p1[:, j, k], lw=1.4, color=line.get_color(), label=f"{lab} after")
    ax.set_title(f"{result.original.skeleton.names[j]}: the joint that moved most (file units)")
    ax.set_xlabel("time (s)")
    ax.legend(ncol=3, fontsize=7)
    if sk is not None:
        ax = axes[1, 0]
        h1, to1 = foot_points(p1, t1, sk.contacts.feet)
        for i, name in enumerate(sk.feet):
            line = ax.plot(times, h1[:, i, up_axis], lw=1.2, label=f"{name} heel")[0]
            ax.plot(times, to1[:, i, up_axis], lw=1.2, ls="--", color=line.get_color(), label=f"{name} toe")
            for a, b in sk.contacts.spans(i):
                ax.axvspan(times[a], times[b], color=line.get_color(), alpha=0.12, lw=0)
        ax.set_title("foot heights after cleanup, contact spans shaded")
        ax.set_xlabel("time (s)")
        ax.legend(ncol=4, fontsize=7)
    return _save(plt, fig, out)


def _save(plt: Any, fig: Any, out: str | os.PathLike[str]) -> Path:
    from .._fileio import atomic_write

    fig.tight_layout()
    path = Path(out)
    with atomic_write(path, "wb") as fh:
        fig.savefig(fh, format="png", dpi=110)
    plt.close(fig)
    return path


def plot_reduce(motion: Motion, clip: Any, report: ReduceReport, out: str | os.PathLike[str], *,
                backend: str | None = None) -> Path:
    """Draw the reduction figure (worst joint, dense vs reduced, keys marked) to ``out`` (PNG)."""
    from ._fk import motion_points

    plt = _pyplot()
    p0, t0 = motion_points(motion, backend)
    p1, t1 = motion_points(motion_from_clip(clip, motion, backend=backend), backend)
    names = list(motion.skeleton.names)
    name = report.worst_point
    if name.endswith("_End") and name[:-4] in names:
        j = names.index(name[:-4])
        a, b = t0[:, j], t1[:, j]
    else:
        j = names.index(name) if name in names else 0
        a, b = p0[:, j], p1[:, j]
    times = motion.times
    fig, ax = plt.subplots(figsize=(10, 3.6))
    for k, lab in enumerate("xyz"):
        line = ax.plot(times, a[:, k], lw=2.2, alpha=0.35, label=f"{lab} dense")[0]
        ax.plot(times, b[:, k], lw=0.9, color=line.get_color(), label=f"{lab} reduced")
    path_r = bone_path(names[j], "rotation")
    ch = clip[path_r] if path_r in clip else None
    if ch is not None:
        for t in ch.times:
            ax.axvline(t, color="0.6", lw=0.4, alpha=0.5)
    ax.set_title(f"{name}: worst point, {report.worst_error:.4g} file units "
                 f"({100 * report.worst_error_height:.3g}% of body height); {report.keys} keys, "
                 f"{100 * report.fraction:.2f}% of the dense ones")
    ax.set_xlabel("time (s)")
    ax.legend(ncol=3, fontsize=7)
    return _save(plt, fig, out)
