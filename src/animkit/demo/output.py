"""What the demos write and how they report: :class:`DemoResult`, PNG / GIF / MP4 writers, the curve plot, the
progress bar.

Shared by :func:`animkit.demo.run_demo`, the ``--model`` run (:mod:`animkit.demo.model`) and the ``--mocap`` run
(:mod:`animkit.demo.mocap`).  Every file is written atomically; without Pillow a PNG sequence replaces the GIF,
without imageio-ffmpeg there is no MP4, and the notes say so.
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._fileio import atomic_write
from ..animation.paths import parse_path
from ..errors import InvalidInputError, MissingDependencyError

__all__ = ["DemoResult", "channel_label", "has_module", "plot_curves", "progress_stages", "write_animation",
           "write_png"]

Array = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class DemoResult:
    """What :func:`run_demo` made.

    Attributes
    ----------
    out_dir : Path
    files : dict of str to Path
        Output files by role: ``"glb"``, ``"gif"`` (or ``"frames"``: first PNG of a sequence), ``"mp4"``,
        ``"curves"``, ``"weights"``, ``"report"``, ``"clip"``, ``"summary"`` (only those written).
    n_frames, fps, size, spline
        As run.
    backend : str
        Render backend that ran (``"moderngl"`` or ``"numpy"``).
    timings : dict of str to float
        Seconds per stage, and ``"total"``.
    notes : list of str
        What was skipped or adapted, and why.
    times : (F,)
        Frame times, seconds.
    poses, translations : (F, J, 3)
        Final joint values (radians) and joint translations of every frame (demo on the built-in character).
    key_frames : (K,) int
        Frames that carry the keys.
    targets : (F, 3)
        IK handle target of every frame (world space).
    hand_tips : (F, 3)
        The handle bone's tip after IK.
    summary : str
        The text of ``summary.txt``.
    """

    out_dir: Path
    files: dict[str, Path]
    n_frames: int
    fps: float
    size: tuple[int, int]
    spline: str
    backend: str
    timings: dict[str, float]
    notes: list[str]
    times: Array
    poses: Array | None = None
    translations: Array | None = None
    key_frames: NDArray[np.int64] | None = None
    targets: Array | None = None
    hand_tips: Array | None = None
    ik_errors: Array | None = None
    summary: str = ""
    extras: dict[str, Any] = field(default_factory=dict)


def write_png(path: str | Path, image: NDArray[Any]) -> Path:
    """Write an RGB image ``(H, W, 3)`` (uint8, or floats in [0, 1]) as PNG with Pillow, or without it.

    The fallback is a minimal encoder (zlib, filter 0, 8-bit RGB), so the demo writes pictures even after a
    bare ``pip install animkit``.  Atomic either way.
    """
    img = np.asarray(image)
    if img.ndim != 3 or img.shape[-1] != 3:
        raise InvalidInputError(f"image must have shape (H, W, 3), got {img.shape}")
    if img.dtype != np.uint8:
        img = np.clip(np.rint(np.asarray(img, dtype=float) * 255.0), 0, 255).astype(np.uint8)
    target = Path(path)
    try:
        from ..render import save_image

        return save_image(target, img)
    except MissingDependencyError:
        pass
    h, w = img.shape[:2]
    raw = np.concatenate([np.zeros((h, 1), dtype=np.uint8), img.reshape(h, w * 3)], axis=1).tobytes()

    def chunk(tag: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF)

    png = (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
           + chunk(b"IDAT", zlib.compress(raw, 6)) + chunk(b"IEND", b""))
    with atomic_write(target, "wb") as fh:
        fh.write(png)
    return target


def has_module(module: str) -> bool:
    """True when ``module`` imports (an optional dependency of the viz / video extras)."""
    import importlib

    try:
        importlib.import_module(module)
    except ImportError:
        return False
    return True


@contextmanager
def progress_stages(total: int, enabled: bool) -> Iterator[Callable[..., None]]:
    """A rich progress bar over the demo's stages; yields ``step(label, advance=True)`` to call as each stage
    starts (``advance=False`` only updates the label, e.g. frames rendered so far)."""
    if not enabled:
        yield lambda label, advance=True: None
        return
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    with Progress(TextColumn("[bold blue]animkit demo"), BarColumn(), TextColumn("{task.completed}/{task.total}"),
                  TextColumn("{task.description}"), TimeElapsedColumn(), transient=False) as prog:
        task = prog.add_task("starting", total=total)
        started = [False]

        def step(label: str, advance: bool = True) -> None:
            if started[0] and advance:
                prog.advance(task)
            started[0] = True
            prog.update(task, description=label)

        yield step
        prog.update(task, completed=total, description="done")


def write_animation(files: dict[str, Path], out: Path, frames: Any, fps: float, notes: list[str],
                     stem: str = "demo") -> None:
    from ..render import save_animation

    if has_module("PIL"):
        files["gif"] = save_animation(out / f"{stem}.gif", frames, fps)[0]
    else:
        seq = out / "frames"
        seq.mkdir(exist_ok=True)
        paths = [write_png(seq / f"frame_{k:04d}.png", fr) for k, fr in enumerate(np.asarray(frames))]
        files["frames"] = paths[0]
        notes.append("GIF skipped (Pillow missing: pip install pillow); wrote a PNG sequence in frames/")
    if has_module("imageio_ffmpeg"):
        files["mp4"] = save_animation(out / f"{stem}.mp4", frames, fps)[0]
    else:
        notes.append("MP4 skipped (imageio-ffmpeg missing: pip install 'animkit[video]')")


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_curves(clip: Any, path: str | Path, *, channels: Any = None, title: str = "") -> Path:
    """Keyed curves of ``clip`` with their keys (dots) and first derivatives, one column per channel.

    ``channels``: ``[(path, component or None, label), ...]`` (default: up to six float channels).  Needs
    matplotlib (``viz`` extra).
    """
    plt = _pyplot()
    if channels is None:
        channels = []
        for ch in clip.channels:
            if ch.value_type == "float" and len(channels) < 6:
                channels.append((ch.path, 0 if ch.value_shape else None, ch.path))
    n = len(channels)
    if n == 0:
        raise InvalidInputError("plot_curves needs at least one float channel")
    t = np.linspace(0.0, clip.duration, 400)
    fig, axes = plt.subplots(2, n, figsize=(2.6 * n, 4.4), sharex=True, squeeze=False)
    for j, (p, comp, label) in enumerate(channels):
        ch = clip[p]
        sp = ch.spline
        v = np.asarray(sp(t))
        d = np.asarray(sp(t, nu=1))
        kv = np.asarray(ch.values, dtype=float)
        if comp is not None:
            v, d, kv = v[..., comp], d[..., comp], kv[..., comp]
        ax, ax1 = axes[0, j], axes[1, j]
        ax.plot(t, v, lw=1.6, color="C0")
        ax.plot(ch.times, kv, "o", ms=4, color="C3")
        ax.set_title(label, fontsize=9)
        ax1.plot(t, d, lw=1.2, color="C2")
        ax1.axhline(0.0, color="0.8", lw=0.6)
        for k in ch.times:
            ax.axvline(k, color="0.9", lw=0.6, zorder=0)
            ax1.axvline(k, color="0.9", lw=0.6, zorder=0)
        ax1.set_xlabel("t [s]")
        ax.tick_params(labelsize=7)
        ax1.tick_params(labelsize=7)
    axes[0, 0].set_ylabel("value")
    axes[1, 0].set_ylabel("d/dt")
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    out = Path(path)
    with atomic_write(out, "wb") as fh:
        fig.savefig(fh, dpi=90, format="png")
    plt.close(fig)
    return out


def channel_label(path: str) -> str:
    """A plot label for a channel path: ``"<name> <property>"`` for the grammar's paths."""
    cp = parse_path(path, strict=False)
    return path if cp is None else f"{cp.name} {cp.prop}"
