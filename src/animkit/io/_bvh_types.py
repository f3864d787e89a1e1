"""BVH types shared by the reader and the writer: :class:`BVHData`, :class:`BVHWarning`, the channel table.

See :mod:`animkit.io.bvh` for the conventions.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from ..errors import AnimkitWarning, InvalidInputError
from ..rig.motion import Motion
from ..rig.skeleton import Skeleton

Array = NDArray[np.float64]
_CHANNELS = {
    "XPOSITION": ("Xposition", "pos", 0), "YPOSITION": ("Yposition", "pos", 1), "ZPOSITION": ("Zposition", "pos", 2),
    "XROTATION": ("Xrotation", "rot", 0), "YROTATION": ("Yrotation", "rot", 1), "ZROTATION": ("Zrotation", "rot", 2),
}

class BVHWarning(AnimkitWarning):
    """A BVH file is readable but odd (fewer frames announced than stored, duplicate joint names, ...)."""


@dataclass(frozen=True, eq=False)
class BVHData:
    """A BVH file in animkit's types, plus what is needed to write it back.

    Attributes
    ----------
    skeleton : Skeleton
        Joints in file (hierarchy) order, End Sites excluded.
    motion : Motion
        Rotations (F, J, 3) radians; translations (F, J, 3) to add to the offsets (None without position
        channels); frame time in seconds.
    channels : tuple of tuple of str
        Each joint's CHANNELS names in file order (canonical spelling, e.g. ``"Zrotation"``).
    end_sites : tuple of (int, ndarray (3,))
        End Site parent joint and offset, in file order.
    file_names : tuple of str
        Joint names as written in the file (may repeat; ``skeleton.names`` are made unique).
    position_mode : {"add", "replace"}
        How position channels combine with OFFSET (see the module docstring).
    source : Path or None
    """

    skeleton: Skeleton
    motion: Motion
    channels: tuple[tuple[str, ...], ...]
    end_sites: tuple[tuple[int, Array], ...]
    file_names: tuple[str, ...]
    position_mode: str = "add"
    source: Path | None = None

    @property
    def n_channels(self) -> int:
        """Total number of channels (values per frame line)."""
        return sum(len(c) for c in self.channels)

    @property
    def end_names(self) -> tuple[str, ...]:
        """``"<parent joint>_End"`` for each End Site."""
        return tuple(f"{self.skeleton.names[p]}_End" for p, _ in self.end_sites)

    @property
    def end_parents(self) -> NDArray[np.int64]:
        """Parent joint index of each End Site (E,)."""
        return np.array([p for p, _ in self.end_sites], dtype=np.int64)

    @property
    def end_offsets(self) -> Array:
        """End Site offsets in their parent's frame (E, 3)."""
        return np.array([o for _, o in self.end_sites], dtype=float).reshape(-1, 3)

    def channel_values(self) -> Array:
        """The MOTION table (F, C) in file units (degrees, file lengths), columns in CHANNELS order."""
        return _channel_table(self.skeleton, self.motion, self.channels, self.position_mode)

    def with_motion(self, motion: Motion) -> BVHData:
        """The same hierarchy and layout with another motion of the same skeleton."""
        if motion.skeleton.n_bones != self.skeleton.n_bones:
            raise InvalidInputError(
                f"motion has {motion.skeleton.n_bones} joints, the BVH hierarchy {self.skeleton.n_bones}")
        return BVHData(self.skeleton, motion, self.channels, self.end_sites, self.file_names, self.position_mode,
                       self.source)


def _column_map(chans: Sequence[Sequence[str]]) -> tuple[list[tuple[int, int, int]], list[tuple[int, int, int]]]:
    rot_cols: list[tuple[int, int, int]] = []
    pos_cols: list[tuple[int, int, int]] = []
    c = 0
    for j, ch in enumerate(chans):
        for name in ch:
            _, kind, axis = _CHANNELS[name.upper()]
            (rot_cols if kind == "rot" else pos_cols).append((c, j, axis))
            c += 1
    return rot_cols, pos_cols


def _channel_table(skel: Skeleton, motion: Motion, chans: Sequence[Sequence[str]], position_mode: str) -> Array:
    rot_cols, pos_cols = _column_map(chans)
    C = len(rot_cols) + len(pos_cols)
    F = motion.n_frames
    table = np.zeros((F, C))
    if rot_cols:
        c, j, a = (np.array(v) for v in zip(*rot_cols))
        table[:, c] = np.rad2deg(motion.rotations[:, j, a])
    if pos_cols:
        c, j, a = (np.array(v) for v in zip(*pos_cols))
        tr = motion.translations
        vals = np.zeros((F, len(c))) if tr is None else tr[:, j, a]
        if position_mode == "replace":
            vals = vals + np.asarray(skel.offsets)[j, a]
        table[:, c] = vals
    return table
