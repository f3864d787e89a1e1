"""Writing rendered frames: PNG (one image or a numbered sequence), GIF (Pillow) and MP4 (imageio-ffmpeg).

Every file is written atomically (:func:`animkit._fileio.atomic_write`: a temporary file beside the target,
fsync, rename), so an interrupted render never leaves a truncated image or video behind. Pillow is part of the
``viz`` extra; MP4 needs the ``video`` extra (``imageio-ffmpeg``, which ships its own ffmpeg binary).
"""

from __future__ import annotations

import math
import os
import tempfile
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._fileio import atomic_write
from ..errors import InvalidInputError, MissingDependencyError

__all__ = ["gif_durations_ms", "save_animation", "save_image"]

_IMAGE_SUFFIXES = {".png": "PNG", ".jpg": "JPEG", ".jpeg": "JPEG"}
_ANIMATION_SUFFIXES = (".gif", ".mp4", ".png")


def _pil() -> Any:
    try:
        from PIL import Image
    except ImportError as err:
        raise MissingDependencyError("writing images needs Pillow (a core dependency of animkit; this install lacks it): pip install pillow") from err
    return Image


def _as_frames(name: str, frames: ArrayLike, *, single: bool = False) -> NDArray[np.uint8]:
    """(F, H, W, 3) uint8 from uint8 or float-in-[0, 1] input; (H, W, 3) is one frame."""
    arr = np.asarray(frames)
    if arr.ndim == 3:
        arr = arr[None]
    if arr.ndim != 4 or arr.shape[-1] != 3 or 0 in arr.shape[1:]:
        want = "(H, W, 3)" if single else "(F, H, W, 3) or (H, W, 3)"
        raise InvalidInputError(f"{name} must be RGB frames of shape {want}, got {arr.shape}")
    if single and arr.shape[0] != 1:
        raise InvalidInputError(f"{name} must be one frame (H, W, 3), got {arr.shape[0]} frames")
    if arr.dtype == np.uint8:
        return arr
    if not (np.issubdtype(arr.dtype, np.floating) or np.issubdtype(arr.dtype, np.integer)):
        raise InvalidInputError(f"{name} must be uint8 or float in [0, 1], got dtype {arr.dtype}")
    if not np.isfinite(arr).all():
        raise InvalidInputError(f"{name} must be finite")
    if np.issubdtype(arr.dtype, np.integer):
        if arr.min() < 0 or arr.max() > 255:
            raise InvalidInputError(f"{name}: integer frames must lie in [0, 255]")
        return arr.astype(np.uint8)
    return np.clip(np.rint(arr * 255.0), 0, 255).astype(np.uint8)


def save_image(path: str | os.PathLike[str], frame: ArrayLike) -> Path:
    """Write one RGB frame as PNG or JPEG (chosen by the suffix), atomically.

    Parameters
    ----------
    path : path-like
        ``.png``, ``.jpg`` or ``.jpeg``.
    frame : array_like, shape (H, W, 3) or (1, H, W, 3)
        ``uint8``, or floats in ``[0, 1]``.

    Returns
    -------
    pathlib.Path
        The file written.
    """
    target = Path(path)
    fmt = _IMAGE_SUFFIXES.get(target.suffix.lower())
    if fmt is None:
        raise InvalidInputError(f"{target}: image suffix must be one of {sorted(_IMAGE_SUFFIXES)}, got "
                                f"{target.suffix or 'none'!r}")
    img = _as_frames("frame", frame, single=True)[0]
    image_cls = _pil()
    with atomic_write(target, "wb") as fh:
        image_cls.fromarray(img, "RGB").save(fh, format=fmt)
    return target


def gif_durations_ms(n_frames: int, fps: float) -> list[int]:
    """Per-frame GIF delays in ms that keep the average rate at ``fps``.

    GIF stores delays in hundredths of a second, so 24 fps (41.7 ms) cannot be stored exactly; rounding the
    *cumulative* time instead of each delay alternates 40 and 50 ms and keeps the clip's duration right.
    """
    ticks = [round(k * 100.0 / fps) for k in range(n_frames + 1)]
    return [max(1, ticks[k + 1] - ticks[k]) * 10 for k in range(n_frames)]


def _iter_chunks(frames: Any) -> Iterable[NDArray[np.uint8]]:
    """Chunks (n, H, W, 3) uint8 from an array or an iterable of frames/chunks (e.g. a FrameStream)."""
    if isinstance(frames, np.ndarray):
        yield _as_frames("frames", frames)
        return
    try:
        it = iter(frames)
    except TypeError as err:
        raise InvalidInputError(f"frames must be an array (F, H, W, 3) or an iterable of frames, got "
                                f"{type(frames).__name__}") from err
    for chunk in it:
        yield _as_frames("frames", chunk)


def save_animation(
    path: str | os.PathLike[str],
    frames: Any,
    fps: float = 24.0,
    *,
    loop: int = 0,
    quality: int = 8,
) -> list[Path]:
    """Write frames as an animated GIF, an MP4 video or a numbered PNG sequence, chosen by the suffix.

    Parameters
    ----------
    path : path-like
        ``.gif`` (Pillow; a 256-colour octree palette per frame, no dithering), ``.mp4`` (H.264 via imageio-ffmpeg, the
        ``video`` extra), or ``.png``: with more than one frame, ``name_0000.png``, ``name_0001.png``, ... beside
        ``path`` (one frame is written to ``path`` itself).
    frames : array_like (F, H, W, 3) or iterable of (n, H, W, 3) / (H, W, 3) arrays
        ``uint8`` or floats in ``[0, 1]``; e.g. :func:`render_frames`' result or an :func:`iter_frames` stream
        (then MP4 and PNG are written without holding every frame in memory).
    fps : float
        Frames per second, in ``(0, 240]``. GIF delays are stored in 10 ms steps (see
        :func:`gif_durations_ms`); browsers slow down GIFs faster than 50 fps.
    loop : int
        GIF repeat count, 0 = forever.
    quality : int
        MP4 quality 0..10 (imageio-ffmpeg's scale; 8 is visually lossless for renders).

    Returns
    -------
    list of pathlib.Path
        The files written.

    Raises
    ------
    MissingDependencyError
        For ``.mp4`` without imageio-ffmpeg (``pip install 'animkit[video]'``), or without Pillow.
    """
    target = Path(path)
    suffix = target.suffix.lower()
    if suffix not in _ANIMATION_SUFFIXES:
        raise InvalidInputError(f"{target}: animation suffix must be one of {list(_ANIMATION_SUFFIXES)}, got "
                                f"{target.suffix or 'none'!r}")
    if not (isinstance(fps, (int, float)) and math.isfinite(fps) and 0 < fps <= 240):
        raise InvalidInputError(f"fps must be a number in (0, 240], got {fps!r}")
    if suffix == ".mp4":
        return [_save_mp4(target, frames, float(fps), int(quality))]
    image_cls = _pil()
    if suffix == ".png":
        return _save_png_sequence(target, frames, image_cls)
    images = _gif_frames(image_cls, (f for chunk in _iter_chunks(frames) for f in chunk))
    if not images:
        raise InvalidInputError("frames is empty: nothing to write")
    _check_same_size(images)
    with atomic_write(target, "wb") as fh:
        images[0].save(fh, format="GIF", save_all=True, append_images=images[1:],
                       duration=gif_durations_ms(len(images), float(fps)), loop=int(loop), optimize=False)
    return [target]


def _gif_frames(image_cls: Any, frames: Iterable[NDArray[np.uint8]]) -> list[Any]:
    """Palette images for a GIF, one per frame, that Pillow will not merge even when two frames are equal.

    Pillow's default GIF palette (median cut) costs ~100 ms per 640x480 frame; the fast octree is ~7x faster and,
    on renders (few, smooth colours), within 0.1 levels of it on average. Pillow drops a frame identical to the
    previous one (adding its delay to it), which keeps timing but not the frame count a reader expects; so every
    palette keeps slot 255 as a copy of the first pixel's colour, and a repeated frame points that pixel at the
    copy: the indices differ, the picture does not.
    """
    fast = image_cls.Quantize.FASTOCTREE
    out: list[Any] = []
    prev: NDArray[np.uint8] | None = None
    flipped = False
    for f in frames:
        q = image_cls.fromarray(f, "RGB").quantize(255, method=fast, dither=image_cls.Dither.NONE)
        pal = (list(q.getpalette() or []) + [0] * 768)[:768]
        first = q.getpixel((0, 0))
        pal[765:768] = pal[3 * first:3 * first + 3]
        q.putpalette(pal)
        same = prev is not None and prev.shape == f.shape and np.array_equal(prev, f)
        flipped = (not flipped) if same else False
        if flipped:
            q.putpixel((0, 0), 255)
        out.append(q)
        prev = f
    return out


def _check_same_size(images: list[Any]) -> None:
    sizes = {im.size for im in images}
    if len(sizes) > 1:
        raise InvalidInputError(f"all frames must have the same size, got {sorted(sizes)}")


def _save_png_sequence(target: Path, frames: Any, image_cls: Any) -> list[Path]:
    chunks = _iter_chunks(frames)
    written: list[Path] = []
    pending: list[NDArray[np.uint8]] = []
    # a single frame goes to `target`; only once a second one arrives do we know names need numbers
    for chunk in chunks:
        for f in chunk:
            pending.append(f)
            if len(pending) == 2 or written:
                for g in pending:
                    name = target.with_name(f"{target.stem}_{len(written):04d}{target.suffix}")
                    with atomic_write(name, "wb") as fh:
                        image_cls.fromarray(g, "RGB").save(fh, format="PNG")
                    written.append(name)
                pending = []
    if pending:
        with atomic_write(target, "wb") as fh:
            image_cls.fromarray(pending[0], "RGB").save(fh, format="PNG")
        written.append(target)
    if not written:
        raise InvalidInputError("frames is empty: nothing to write")
    return written


def _save_mp4(target: Path, frames: Any, fps: float, quality: int) -> Path:
    try:
        import imageio_ffmpeg
    except ImportError as err:
        raise MissingDependencyError(
            f"{target}: writing MP4 needs imageio-ffmpeg: pip install 'animkit[video]' (or write a .gif)"
        ) from err
    if not (0 <= quality <= 10):
        raise InvalidInputError(f"quality must be in 0..10, got {quality!r}")
    with tempfile.TemporaryDirectory(prefix="animkit-mp4-") as tmp:
        tmp_path = os.path.join(tmp, "out.mp4")
        writer = None
        size = None
        n = 0
        try:
            for chunk in _iter_chunks(frames):
                for f in chunk:
                    h, w = f.shape[:2]
                    if size is None:
                        size = (w, h)
                        # H.264 with yuv420p needs even sizes: pad by repeating the last row/column
                        writer = imageio_ffmpeg.write_frames(tmp_path, (w + w % 2, h + h % 2), fps=fps,
                                                             quality=quality, macro_block_size=2,
                                                             pix_fmt_out="yuv420p")
                        writer.send(None)
                    elif size != (w, h):
                        raise InvalidInputError(f"all frames must have the same size, got {size} and {(w, h)}")
                    if w % 2 or h % 2:
                        f = np.pad(f, ((0, h % 2), (0, w % 2), (0, 0)), mode="edge")
                    assert writer is not None
                    writer.send(np.ascontiguousarray(f))
                    n += 1
        finally:
            if writer is not None:
                writer.close()
        if n == 0:
            raise InvalidInputError("frames is empty: nothing to write")
        with open(tmp_path, "rb") as src, atomic_write(target, "wb") as dst:
            while True:
                block = src.read(1 << 20)
                if not block:
                    break
                dst.write(block)
    return target

