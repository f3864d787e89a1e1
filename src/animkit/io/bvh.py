"""BVH motion capture: streaming reader and writer.

Conventions (see ``docs/bvh.md``):

* HIERARCHY with ROOT / JOINT / End Site blocks, OFFSET, CHANNELS (any of ``X/Y/Zposition`` and
  ``X/Y/Zrotation``, on any joint, in any order), several ROOTs allowed; MOTION with ``Frames:`` and
  ``Frame Time:``.  Degrees in the file, radians inside.
* A joint's rotation is the product of its per-axis rotations in the order its CHANNELS line lists them
  (``Zrotation Yrotation Xrotation`` = Rz Ry Rx = order ``"ZYX"``); joints with 1 or 2 rotation channels map
  exactly (the missing axes are appended to the order and stay 0, outside the joint's ``dof_mask``).
* Local transform = translate(OFFSET + position channels), then rotate (``position_mode="add"``, the default,
  as three.js and fairmotion do).  ``position_mode="replace"`` lets a joint's position channels replace its OFFSET
  on the axes they cover (Blender's importer and most Python readers for the root).  Either way the skeleton's
  ``offsets`` are the file's OFFSETs and the rest pose is all channels zero.
* Skeleton built from a BVH: identity ``axes`` and ``rest_rotations``; ``extents`` = End Site offset (or the
  first child's offset); kinds ``"free"`` (a root with position channels), ``"fixed"`` (no rotation channels) or
  ``"ball"``.  Duplicate joint names are made unique (``name.1``) with a warning; the file's names are kept for
  writing back.

The reader streams the file in 1 MiB chunks (never one string for the whole file), parses the hierarchy
iteratively (depth cap ``max_depth``), bounds every line's length, and always stops at end of file.  Errors are
:class:`~animkit.errors.InputFileError` with ``file:line[:column]``.
"""

from __future__ import annotations

import io
import os
from collections.abc import Callable
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any

from .._fileio import atomic_write
from ..errors import InvalidInputError
from ..rig.motion import Motion
from ._bvh_read import _read
from ._bvh_types import BVHData, BVHWarning
from ._bvh_write import _write, bvh_from_motion
from .scene import LazyClips, Scene

if TYPE_CHECKING:  # animkit.animation (clips, splines) is imported when a clip is first built, not by a load
    from ..animation.clip import Clip

__all__ = [
    "BVHData",
    "BVHWarning",
    "bvh_from_motion",
    "clip_from_motion",
    "load_scene",
    "read_bvh",
    "write_bvh",
]


def read_bvh(
    source: str | os.PathLike[str] | IO[bytes],
    *,
    position_mode: str = "add",
    max_depth: int = 10_000,
    max_joints: int = 1_000_000,
    progress: Callable[[int, int], None] | None = None,
    backend: str | None = None,
) -> BVHData:
    """Read a BVH file.

    Parameters
    ----------
    source : path or binary file object
    position_mode : {"add", "replace"}
        ``"add"`` (default): local = T(OFFSET + position channels) R.  ``"replace"``: position channels replace
        OFFSET on the axes they cover.
    max_depth : int
        Deepest joint nesting accepted (the parser is iterative; this only bounds hostile files).
    max_joints : int
        Most joints accepted.
    progress : callable(frames_done, frames_total), optional
        Called after each parsed block of frame lines.
    backend : {"auto", "numpy", "numba"} or None
        Frame parser (:mod:`animkit.backend`; None reads ``ANIMKIT_BACKEND``).  Both give the same numbers bit
        for bit: numpy parses with ``np.fromstring``, the compiled twin converts the decimals that strtod's
        exact fast path covers and hands anything else to numpy.

    Returns
    -------
    BVHData

    Raises
    ------
    InputFileError
        Any malformed content, with ``file:line[:column]`` (see ``docs/bvh.md`` for the list).

    Warns
    -----
    BVHWarning
        ``Frames`` smaller than the stored frame lines (the extra lines are ignored), duplicate joint names.
    """
    if position_mode not in ("add", "replace"):
        raise InvalidInputError(f"position_mode must be 'add' or 'replace', got {position_mode!r}")
    if hasattr(source, "read"):
        fh = source
        path = str(getattr(source, "name", "<stream>"))
        return _read(fh, path, position_mode, max_depth, max_joints, progress, None, backend)  # type: ignore[arg-type]
    p = Path(source)
    with open(p, "rb") as fh2:
        return _read(fh2, str(p), position_mode, max_depth, max_joints, progress, p, backend)


def write_bvh(path: str | os.PathLike[str] | IO[str], data: BVHData | Motion, *, precision: int = 6) -> None:
    """Write ``data`` as a BVH file (atomically when ``path`` is a path).

    Parameters
    ----------
    path : path or text file object
    data : BVHData or Motion
        A Motion gets the default layout of :func:`bvh_from_motion`.
    precision : int
        Decimals of the MOTION values (degrees and file lengths).  OFFSETs use the shortest exact decimal up to
        9 digits.  Writing what was read from a written file reproduces it byte for byte.

    Notes
    -----
    Rotations are written in each joint's CHANNELS order; the values follow ``data.position_mode``.  Lines end in
    ``\\n``, indentation is one tab per level.  BVH nests every subtree, so joints are written depth-first: a
    skeleton stored in another parents-first order (e.g. from glTF) reads back with its joints reordered.
    """
    if isinstance(data, Motion):
        data = bvh_from_motion(data)
    if not isinstance(data, BVHData):
        raise InvalidInputError(f"data must be BVHData or Motion, got {type(data).__name__}")
    if hasattr(path, "write"):
        _write(path, data, precision)  # type: ignore[arg-type]
        return
    with atomic_write(path, "w", encoding="utf-8", newline="\n") as fh:
        _write(fh, data, precision)


# ============================================================================================ Scene
def load_scene(path: str | os.PathLike[str], *, clip: bool = True, **options: Any) -> Scene:
    """Read a BVH file into a :class:`Scene`.

    ``skeletons[0]`` is the hierarchy, ``motion`` (also ``extras["motion"]``) the :class:`~animkit.rig.motion.Motion`,
    ``extras["bvh"]`` the :class:`BVHData` (layout for writing back), and with ``clip=True`` ``clips[0]`` an
    :class:`animkit.animation.Clip` with channels ``bones/<joint>/rotation`` (joint-rotation quaternions, x y z
    w, linear = slerp) for every joint with rotation channels and ``bones/<joint>/translation`` (the position
    channels: the Motion translation rows) for the root and joints whose translations move, keyed at every frame
    (:func:`clip_from_motion`).  Other options are those of :func:`read_bvh`.

    The clip is built lazily (:class:`~animkit.io.scene.LazyClips`): the first access to ``clips[0]`` (or any
    iteration) builds it, ``len(scene.clips)`` does not.  Loading therefore costs the time and memory of
    :func:`read_bvh` (about twice the file size), not those of a spline per joint and frame.
    """
    data = read_bvh(path, **options)
    motion = data.motion
    n = 1 if clip and motion.n_frames > 0 else 0  # a 0-frame file has a skeleton but nothing to play
    clips: list[Clip] = LazyClips(n, lambda: [clip_from_motion(motion)] if n else [])
    return Scene(skeletons=[data.skeleton], clips=clips, source=Path(path), format="bvh", motion=data.motion,
                 extras={"motion": data.motion, "bvh": data})


def clip_from_motion(motion: Motion, *, name: str | None = None) -> Clip:
    """An :class:`animkit.animation.Clip` keying ``motion`` at its frames (see :func:`load_scene`).

    :func:`animkit.animation.clip_from_motion` with ``rotation="quat"``: ``bones/<joint>/rotation`` quaternions
    (slerp) for the joints that rotate, ``bones/<joint>/translation`` rows (position channels) for the root and
    joints whose translations move.
    """
    from ..animation.binding import clip_from_motion as _clip_from_motion

    return _clip_from_motion(motion, rotation="quat", name=name)


def _as_stream(text: str | bytes) -> IO[bytes]:
    """Binary stream of ``text`` (tests and small in-memory files)."""
    return io.BytesIO(text.encode("utf-8") if isinstance(text, str) else text)
