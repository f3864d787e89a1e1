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
import re
import warnings
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import numpy as np
from numpy.typing import NDArray

from .._fileio import atomic_write
from ..animation.binding import clip_from_motion as _clip_from_motion
from ..animation.clip import Clip
from ..errors import AnimkitWarning, InputFileError, InvalidInputError
from ..rig.motion import Motion
from ..rig.skeleton import Skeleton
from .scene import Scene

__all__ = [
    "BVHData",
    "BVHWarning",
    "bvh_from_motion",
    "clip_from_motion",
    "load_scene",
    "read_bvh",
    "write_bvh",
]

Array = NDArray[np.float64]
_CHANNELS = {
    "XPOSITION": ("Xposition", "pos", 0), "YPOSITION": ("Yposition", "pos", 1), "ZPOSITION": ("Zposition", "pos", 2),
    "XROTATION": ("Xrotation", "rot", 0), "YROTATION": ("Yrotation", "rot", 1), "ZROTATION": ("Zrotation", "rot", 2),
}
_TOKEN_RE = re.compile(rb"\S+")
_CHUNK = 1 << 20
_MAX_HEADER_LINE = 1 << 16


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


# ============================================================================================ line reader
class _LineReader:
    """Bounded-memory line reader over a binary stream: \\n, \\r\\n and lone \\r all end a line."""

    def __init__(self, fh: IO[bytes], path: str, max_line: int = _MAX_HEADER_LINE) -> None:
        self._fh = fh
        self.path = path
        self.max_line = max_line
        self._lines: deque[bytes] = deque()
        self._tail = b""
        self._eof = False
        self._first = True
        self.lineno = 0  # number of the line last returned
        self.last_unterminated = False
        self.bytes_read = 0

    def _fill(self) -> bool:
        if self._eof:
            return False
        data = self._fh.read(_CHUNK)
        self.bytes_read += len(data)
        if self._first:
            self._first = False
            if data.startswith(b"\xef\xbb\xbf"):
                data = data[3:]
        if not data:
            self._eof = True
            if self._tail:
                self._lines.append(self._tail.rstrip(b"\r"))
                self._tail = b""
                self.last_unterminated = True
            return bool(self._lines)
        data = self._tail + data
        hold = b""
        if data.endswith(b"\r"):
            data, hold = data[:-1], b"\r"
        if b"\r" in data:
            data = data.replace(b"\r\n", b"\n").replace(b"\r", b"\n")
        parts = data.split(b"\n")
        self._tail = parts.pop() + hold
        self._lines.extend(parts)
        if len(self._tail) > self.max_line:
            raise InputFileError(f"line longer than {self.max_line} bytes (no line break found)", self.path,
                                 self.lineno + len(self._lines) + 1)
        return True

    def readline(self) -> bytes | None:
        while not self._lines:
            if not self._fill():
                return None
        self.lineno += 1
        line = self._lines.popleft()
        if len(line) > self.max_line:
            raise InputFileError(f"line longer than {self.max_line} bytes", self.path, self.lineno)
        return line

    def read_batch(self, max_count: int) -> list[bytes]:
        """Up to ``max_count`` lines (fewer at end of file; [] only at end of file)."""
        while not self._lines:
            if not self._fill():
                return []
        k = min(max_count, len(self._lines))
        out = [self._lines.popleft() for _ in range(k)]
        self.lineno += k
        return out

    def at_eof_unterminated(self) -> bool:
        return self._eof and not self._lines and self.last_unterminated


# ============================================================================================ reading
@dataclass
class _Node:
    name: str
    parent: int
    line: int
    offset: Array | None = None
    channels: tuple[str, ...] | None = None
    end_site: bool = False


def _err(msg: str, path: str, line: int | None, column: int | None = None) -> InputFileError:
    return InputFileError(msg, path, line, column)


def _cols(raw: bytes) -> list[int]:
    """1-based column of each whitespace-separated token of ``raw`` (aligned with ``raw.split()``)."""
    return [m.start() + 1 for m in _TOKEN_RE.finditer(raw)]


def _decode(raw: bytes, path: str, line: int) -> str:
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError:
        return raw.decode("latin-1")


def read_bvh(
    source: str | os.PathLike[str] | IO[bytes],
    *,
    position_mode: str = "add",
    max_depth: int = 10_000,
    max_joints: int = 1_000_000,
    progress: Callable[[int, int], None] | None = None,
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
        return _read(fh, path, position_mode, max_depth, max_joints, progress, None)  # type: ignore[arg-type]
    p = Path(source)
    with open(p, "rb") as fh2:
        return _read(fh2, str(p), position_mode, max_depth, max_joints, progress, p)


def _read(fh: IO[bytes], path: str, position_mode: str, max_depth: int, max_joints: int,
          progress: Callable[[int, int], None] | None, src: Path | None) -> BVHData:
    rd = _LineReader(fh, path)
    nodes, _ = _parse_hierarchy(rd, path, max_depth, max_joints)
    n_frames, frame_time = _parse_motion_header(rd, path)
    joints = [n for n in nodes if not n.end_site]
    chans = [n.channels or () for n in joints]
    C = sum(len(c) for c in chans)
    table = _parse_frames(rd, path, n_frames, C, progress)
    return _assemble(nodes, table, frame_time, position_mode, path, src)


def _parse_hierarchy(rd: _LineReader, path: str, max_depth: int, max_joints: int) -> tuple[list[_Node], int]:
    # first non-blank line: HIERARCHY
    while True:
        raw = rd.readline()
        if raw is None:
            if rd.lineno == 0:
                raise _err("empty file (expected HIERARCHY)", path, None)
            raise _err("no HIERARCHY section (file has only blank lines)", path, rd.lineno)
        if raw.strip():
            break
    toks = raw.split()
    if toks[0].upper() != b"HIERARCHY":
        raise _err(f"expected HIERARCHY, got {_decode(toks[0], path, rd.lineno)!r}", path, rd.lineno, _cols(raw)[0])
    header_line = rd.lineno
    rest = toks[1:]
    nodes: list[_Node] = []
    stack: list[int] = []  # node indices of open blocks
    pending: int | None = None  # node waiting for its "{"
    n_roots = 0
    n_joints = 0
    while True:
        if rest:
            toks, raw = rest, b" ".join(rest)
            rest = []
        else:
            raw_l = rd.readline()
            if raw_l is None:
                if pending is not None:
                    raise _err(f"missing '{{' after {_what(nodes[pending])} (end of file)", path, nodes[pending].line)
                if stack:
                    n = nodes[stack[-1]]
                    raise _err(f"missing '}}' for {_what(n)} opened at line {n.line} (end of file)", path, rd.lineno)
                if n_roots == 0:
                    raise _err("no ROOT in HIERARCHY (end of file)", path, rd.lineno or None)
                raise _err("no MOTION section (end of file)", path, rd.lineno)
            raw = raw_l
            toks = raw.split()
        line = rd.lineno
        cols = _cols(raw)
        i = 0
        while i < len(toks):
            tok = toks[i]
            kw = tok.upper()
            col = cols[i]
            if pending is not None and tok != b"{":
                raise _err(f"expected '{{' after {_what(nodes[pending])}, got {_decode(tok, path, line)!r}",
                           path, line, col)
            if kw in (b"ROOT", b"JOINT"):
                name_toks = toks[i + 1:]
                if name_toks and name_toks[-1] == b"{":
                    name_toks = name_toks[:-1]
                    i = len(toks) - 1
                else:
                    i = len(toks)
                if not name_toks:
                    raise _err(f"{kw.decode()} needs a name", path, line, col)
                name = _decode(b" ".join(name_toks), path, line)
                if kw == b"ROOT":
                    if stack:
                        raise _err(f"ROOT {name!r} inside {_what(nodes[stack[-1]])} (missing '}}' before it?)",
                                   path, line, col)
                    parent = -1
                    n_roots += 1
                else:
                    if not stack:
                        raise _err(f"JOINT {name!r} outside any ROOT (extra '}}' before it?)", path, line, col)
                    top = nodes[stack[-1]]
                    if top.end_site:
                        raise _err(f"JOINT {name!r} inside an End Site", path, line, col)
                    parent = stack[-1]
                n_joints += 1
                if n_joints > max_joints:
                    raise _err(f"more than max_joints={max_joints} joints", path, line, col)
                nodes.append(_Node(name, parent, line))
                pending = len(nodes) - 1
                continue
            if kw == b"END":
                if i + 1 >= len(toks) or toks[i + 1].upper() != b"SITE":
                    raise _err("expected 'End Site'", path, line, col)
                if not stack or nodes[stack[-1]].end_site:
                    raise _err("End Site outside a joint", path, line, col)
                nodes.append(_Node("End Site", stack[-1], line, end_site=True))
                pending = len(nodes) - 1
                i += 2
                continue
            if tok == b"{":
                if pending is None:
                    raise _err("unexpected '{' (no ROOT, JOINT or End Site before it)", path, line, col)
                stack.append(pending)
                pending = None
                if len(stack) > max_depth:
                    raise _err(f"hierarchy deeper than max_depth={max_depth}", path, line, col)
                i += 1
                continue
            if tok == b"}":
                if not stack:
                    raise _err("extra '}' (no open block)", path, line, col)
                n = nodes[stack.pop()]
                if n.offset is None:
                    raise _err(f"{_what(n)} (line {n.line}) has no OFFSET", path, line, col)
                i += 1
                continue
            if kw == b"OFFSET":
                if not stack:
                    raise _err("OFFSET outside a joint", path, line, col)
                n = nodes[stack[-1]]
                vals = toks[i + 1:]
                if len(vals) != 3:
                    raise _err(f"OFFSET needs 3 numbers, got {len(vals)}", path, line, col)
                n.offset = _floats(vals, cols[i + 1:], path, line, "OFFSET")
                if n.offset is not None and not np.isfinite(n.offset).all():
                    raise _err("OFFSET values must be finite", path, line, col)
                i = len(toks)
                continue
            if kw == b"CHANNELS":
                if not stack:
                    raise _err("CHANNELS outside a joint", path, line, col)
                n = nodes[stack[-1]]
                if n.end_site:
                    raise _err("CHANNELS inside an End Site", path, line, col)
                if n.channels is not None:
                    raise _err(f"second CHANNELS line for {_what(n)}", path, line, col)
                if i + 1 >= len(toks):
                    raise _err("CHANNELS needs a count", path, line, col)
                try:
                    count = int(toks[i + 1])
                except ValueError:
                    raise _err(f"CHANNELS count must be an integer, got {_decode(toks[i + 1], path, line)!r}",
                               path, line, cols[i + 1]) from None
                names = toks[i + 2:]
                if count < 0 or count != len(names):
                    raise _err(f"CHANNELS says {count} channels but lists {len(names)}", path, line, col)
                canon = []
                seen = set()
                for k_t, t in enumerate(names):
                    key = t.upper().decode("latin-1")
                    if key not in _CHANNELS:
                        raise _err(f"unknown channel {_decode(t, path, line)!r} (expected X/Y/Zposition or "
                                   "X/Y/Zrotation)", path, line, cols[i + 2 + k_t])
                    if key in seen:
                        raise _err(f"duplicate channel {_decode(t, path, line)!r}", path, line, cols[i + 2 + k_t])
                    seen.add(key)
                    canon.append(_CHANNELS[key][0])
                n.channels = tuple(canon)
                i = len(toks)
                continue
            if kw == b"MOTION":
                if stack:
                    n = nodes[stack[-1]]
                    raise _err(f"MOTION before the '}}' closing {_what(n)} opened at line {n.line}", path, line, col)
                if n_roots == 0:
                    raise _err("MOTION but no ROOT in HIERARCHY", path, line, col)
                if i + 1 < len(toks):
                    rest = toks[i + 1:]
                    rd._lines.appendleft(b" ".join(rest))
                    rd.lineno -= 1
                return nodes, header_line
            raise _err(f"unexpected {_decode(tok, path, line)!r} in HIERARCHY", path, line, col)


def _what(n: _Node) -> str:
    return "End Site" if n.end_site else f"joint {n.name!r}"


def _floats(vals: Sequence[bytes], cols: Sequence[int], path: str, line: int, what: str) -> Array:
    out = np.empty(len(vals))
    for k, v in enumerate(vals):
        try:
            out[k] = float(v)
        except ValueError:
            raise _err(f"{what}: {_decode(v, path, line)!r} is not a number", path, line, cols[k]) from None
    return out


def _parse_motion_header(rd: _LineReader, path: str) -> tuple[int, float]:
    def next_nonblank(what: str) -> tuple[bytes, int]:
        while True:
            raw = rd.readline()
            if raw is None:
                raise _err(f"end of file where {what} was expected", path, rd.lineno)
            if raw.strip():
                return raw, rd.lineno

    raw, line = next_nonblank("'Frames: <count>'")
    s = raw.strip()
    if not s.upper().startswith(b"FRAMES:"):
        raise _err(f"expected 'Frames: <count>', got {_decode(s[:40], path, line)!r}", path, line, 1)
    val = s[7:].strip()
    try:
        n_frames = int(val)
    except ValueError:
        raise _err(f"Frames must be an integer, got {_decode(val[:40], path, line)!r}", path, line) from None
    if n_frames < 0:
        raise _err(f"Frames must be >= 0, got {n_frames}", path, line)
    raw, line = next_nonblank("'Frame Time: <seconds>'")
    s = raw.strip()
    if not b"".join(s.upper().split()).startswith(b"FRAMETIME:"):
        raise _err(f"expected 'Frame Time: <seconds>', got {_decode(s[:40], path, line)!r}", path, line, 1)
    val = s.split(b":", 1)[1].strip()
    try:
        ft = float(val)
    except ValueError:
        raise _err(f"Frame Time must be a number, got {_decode(val[:40], path, line)!r}", path, line) from None
    if not np.isfinite(ft) or ft <= 0:
        raise _err(f"Frame Time must be a positive number of seconds, got {_decode(val[:40], path, line)}",
                   path, line)
    if ft < _MIN_FRAME_TIME:
        raise _err(f"Frame Time {_decode(val[:40], path, line)} s is below {_MIN_FRAME_TIME:g} s (fps would be "
                   f"{1.0 / ft:g})", path, line)
    return n_frames, ft


def _parse_frames(rd: _LineReader, path: str, n_frames: int, C: int,
                  progress: Callable[[int, int], None] | None) -> Array:
    rd.max_line = max(1 << 20, 64 * C)
    # memory grows with the frame lines actually read, never with the Frames header
    if C == 0:
        return np.zeros((n_frames, 0))
    chunks: list[Array] = []
    done = 0
    while done < n_frames:
        batch = rd.read_batch(min(n_frames - done, 1 << 14))
        if not batch:
            raise _err(f"Frames: {n_frames} but the file ends after {done} frame lines", path, rd.lineno or None)
        first_line = rd.lineno - len(batch) + 1
        arr = _parse_block(batch, C)  # fast path: every line a full frame
        if arr is None:
            # blank lines are tolerated (dropped); anything else is located and reported
            pairs = [(first_line + k, b) for k, b in enumerate(batch) if b.strip()]
            lines = [b for _, b in pairs]
            if not lines:
                continue
            arr = _parse_block(lines, C)
            if arr is None:
                _locate_bad_line(lines, [k for k, _ in pairs], C, path, rd, n_frames, done)
                raise _err("could not parse frame data", path, first_line)  # pragma: no cover
        if not np.isfinite(arr).all():
            pairs = [(first_line + k, b) for k, b in enumerate(batch) if b.strip()]
            _locate_bad_line([b for _, b in pairs], [k for k, _ in pairs], C, path, rd, n_frames, done)
        chunks.append(arr)
        done += arr.shape[0]
        if progress is not None:
            progress(done, n_frames)
    # check for more frame lines than announced
    while True:
        raw = rd.readline()
        if raw is None:
            break
        if raw.strip():
            warnings.warn(f"{path}:{rd.lineno}: more frame lines than 'Frames: {n_frames}'; the extra lines are "
                          "ignored", BVHWarning, stacklevel=4)
            break
    if not chunks:
        return np.zeros((0, C))
    return chunks[0] if len(chunks) == 1 else np.concatenate(chunks)


def _parse_block(lines: list[bytes], C: int) -> Array | None:
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            arr = np.loadtxt(lines, dtype=float, ndmin=2, comments=None)
    except ValueError:
        return None
    if arr.shape != (len(lines), C):
        return None
    return arr


def _locate_bad_line(lines: list[bytes], numbers: list[int], C: int, path: str, rd: _LineReader,
                     n_frames: int, done: int) -> None:
    last_number = numbers[-1]
    for k, (raw, ln) in enumerate(zip(lines, numbers)):
        toks = raw.split()
        cols = _cols(raw)
        vals = np.empty(len(toks))
        for c, t in enumerate(toks):
            try:
                vals[c] = float(t)
            except ValueError:
                raise _err(f"frame {done + k}: {_decode(t[:40], path, ln)!r} is not a number", path, ln,
                           cols[c]) from None
            if not np.isfinite(vals[c]):
                raise _err(f"frame {done + k}: non-finite value {_decode(t, path, ln)!r} (channel {c + 1})", path,
                           ln, cols[c])
        if len(toks) != C:
            trunc = ln == last_number and rd.at_eof_unterminated() and len(toks) < C
            hint = " (truncated last line?)" if trunc else ""
            raise _err(f"frame {done + k}: expected {C} values, got {len(toks)}{hint}", path, ln)


def _assemble(nodes: list[_Node], table: Array, frame_time: float, position_mode: str, path: str,
              src: Path | None) -> BVHData:
    joint_ids = [i for i, n in enumerate(nodes) if not n.end_site]
    remap = {nid: j for j, nid in enumerate(joint_ids)}
    J = len(joint_ids)
    file_names = tuple(nodes[i].name for i in joint_ids)
    names = list(file_names)
    seen: dict[str, int] = {}
    used = set(names)
    for j, nm in enumerate(names):
        if nm in seen:
            k = 1
            while f"{nm}.{k}" in used:
                k += 1
            names[j] = f"{nm}.{k}"
            used.add(names[j])
            warnings.warn(f"{path}:{nodes[joint_ids[j]].line}: duplicate joint name {nm!r} renamed {names[j]!r}",
                          BVHWarning, stacklevel=4)
        seen.setdefault(nm, j)
    parents = np.array([-1 if nodes[i].parent < 0 else remap[nodes[i].parent] for i in joint_ids], dtype=np.int64)
    offsets = np.array([nodes[i].offset for i in joint_ids], dtype=float).reshape(J, 3)
    chans = tuple(nodes[i].channels or () for i in joint_ids)
    end_sites = tuple((remap[n.parent], np.asarray(n.offset, dtype=float)) for n in nodes if n.end_site)
    extents = np.zeros((J, 3))
    has_ext = np.zeros(J, dtype=bool)
    for p, off in end_sites:
        if not has_ext[p]:
            extents[p] = off
            has_ext[p] = True
    first_child = np.full(J, -1)
    for j in range(J):
        p = parents[j]
        if p >= 0 and first_child[p] < 0:
            first_child[p] = j
    for j in range(J):
        if not has_ext[j] and first_child[j] >= 0:
            extents[j] = offsets[first_child[j]]
    kinds, orders, mask = [], [], np.zeros((J, 3), dtype=bool)
    for j, ch in enumerate(chans):
        rot = [_CHANNELS[c.upper()][2] for c in ch if _CHANNELS[c.upper()][1] == "rot"]
        has_pos = any(_CHANNELS[c.upper()][1] == "pos" for c in ch)
        order = "".join("XYZ"[a] for a in rot)
        order += "".join(a for a in "XYZ" if a not in order)
        orders.append(order)
        mask[j, rot] = True
        kinds.append("free" if (parents[j] < 0 and has_pos) else ("ball" if rot else "fixed"))
    skel = Skeleton.from_arrays(names, parents, offsets, extents, joint_kinds=kinds, euler_orders=orders,
                                dof_mask=mask)
    rotations, translations = _motion_arrays(skel, chans, table, position_mode)
    motion = Motion(skel, rotations, translations, frame_time, src.stem if src is not None else "")
    return BVHData(skel, motion, chans, end_sites, file_names, position_mode, src)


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


def _motion_arrays(skel: Skeleton, chans: Sequence[Sequence[str]], table: Array,
                   position_mode: str) -> tuple[Array, Array | None]:
    F = table.shape[0]
    J = skel.n_bones
    rot_cols, pos_cols = _column_map(chans)
    rotations = np.zeros((F, J, 3))
    if rot_cols:
        c, j, a = (np.array(v) for v in zip(*rot_cols))
        rotations[:, j, a] = np.deg2rad(table[:, c])
    translations = None
    if pos_cols:
        translations = np.zeros((F, J, 3))
        c, j, a = (np.array(v) for v in zip(*pos_cols))
        vals = table[:, c]
        if position_mode == "replace":
            vals = vals - np.asarray(skel.offsets)[j, a]
        translations[:, j, a] = vals
    return rotations, translations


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


# ============================================================================================ writing
def bvh_from_motion(motion: Motion, *, channels: Sequence[Sequence[str]] | None = None,
                    end_sites: Sequence[tuple[int, Any]] | None = None, position_mode: str = "add") -> BVHData:
    """A :class:`BVHData` layout for ``motion`` (for writing motions that did not come from a BVH file).

    Default channels: each joint's rotations in its Euler order (only the axes of its ``dof_mask``; fixed joints
    none), with ``Xposition Yposition Zposition`` first on roots and on any joint with non-zero translations.
    Default End Sites: one per leaf joint at its ``extent``.
    """
    if channels is None and _needs_plain(motion.skeleton):
        motion = _plain_motion(motion)
    skel = motion.skeleton
    if channels is None:
        chans = []
        tr = motion.translations
        for j in range(skel.n_bones):
            ch = []
            if skel.parents[j] < 0 or (tr is not None and np.any(tr[:, j] != 0)):
                ch += ["Xposition", "Yposition", "Zposition"]
            if skel.joint_kinds[j] != "fixed":
                if len(set(skel.euler_orders[j])) != 3:
                    raise InvalidInputError(
                        f"joint {skel.names[j]!r}: BVH cannot store the proper Euler order {skel.euler_orders[j]} "
                        "(a CHANNELS line cannot repeat an axis)")
                ch += [f"{a}rotation" for a in skel.euler_orders[j] if skel.dof_mask[j, "XYZ".index(a)]]
            chans.append(tuple(ch))
    else:
        chans = [tuple(_CHANNELS[c.upper()][0] for c in ch) for ch in channels]
    if end_sites is None:
        es = tuple((j, np.asarray(skel.extents[j], dtype=float)) for j in range(skel.n_bones)
                   if not skel.children[j])
    else:
        es = tuple((int(p), np.asarray(o, dtype=float)) for p, o in end_sites)
    return BVHData(skel, motion, tuple(chans), es, skel.names, position_mode, None)


def _needs_plain(skel: Skeleton) -> bool:
    """Whether ``skel`` has what a CHANNELS line cannot say: joint axes frames, rest rotations, hinges, pistons."""
    eye = np.eye(3)
    axes = np.asarray(skel.axes)
    rest = np.asarray(skel.rest_rotations)
    return bool(any(k in ("hinge", "piston") for k in skel.joint_kinds)
                or not np.allclose(axes, eye, atol=1e-15) or not np.allclose(rest[:, 3], 1.0, atol=1e-15))


def _plain_motion(motion: Motion) -> Motion:
    """``motion`` re-expressed on a BVH-plain skeleton (identity axes and rest rotations; hinges and pistons as
    ball joints with position channels): each joint's parent-from-bone transform from forward kinematics becomes
    ``translate(offset + position) rotate(Euler in the joint's order)``, so world transforms are unchanged."""
    from ..rig.angles import joint_angles_from_local
    from ..rig.fk import forward_kinematics

    skel = motion.skeleton
    pfb = forward_kinematics(skel, motion.rotations, motion.translations).parent_from_bone  # (F, J, 4, 4)
    offsets = np.asarray(skel.offsets, dtype=float)
    orders = tuple(o if len(set(o)) == 3 else "ZYX" for o in skel.euler_orders)
    # every joint a 3-DoF ball of the plain rig first: its Euler angles, continuous over the frames
    balls = Skeleton.from_arrays(skel.names, skel.parents, offsets, skel.extents, euler_orders=orders)
    rot = joint_angles_from_local(balls, pfb[..., :3, :3])
    pos = pfb[..., :3, 3] - offsets
    scale = 1.0 + float(np.abs(offsets).max(initial=0.0))
    pos[np.abs(pos) < 1e-12 * scale] = 0.0  # no position channels from rounding noise
    rot[np.abs(rot) < 1e-15] = 0.0
    still = np.all(rot == 0, axis=(0, 2))
    kinds = tuple("fixed" if k == "fixed" and still[j] else ("free" if k == "free" else "ball")
                  for j, k in enumerate(skel.joint_kinds))
    plain = Skeleton.from_arrays(skel.names, skel.parents, offsets, skel.extents, joint_kinds=kinds,
                                 euler_orders=orders, radii=skel.radii)
    trans = pos if motion.translations is not None or np.any(pos != 0) else None
    return Motion.from_arrays(plain, rot, trans, frame_time=motion.frame_time, name=motion.name)


_MIN_FRAME_TIME = 1e-9  # 1 GHz sampling; smaller values are corrupt headers (1 / 1e-320 overflows to inf fps)


def _fmt_num(x: float) -> str:
    s = np.format_float_positional(float(x), trim="-", precision=9)
    return "0" if s in ("-0", "0") else s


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


def _depth_first(data: BVHData) -> BVHData:
    """``data`` with joints reordered depth-first (BVH nests each subtree), unchanged when already so."""
    skel = data.skeleton
    order: list[int] = []
    todo = list(reversed(skel.roots))
    while todo:
        j = todo.pop()
        order.append(j)
        todo.extend(reversed(skel.children[j]))
    if order == list(range(skel.n_bones)):
        return data
    perm = np.array(order)
    inv = np.empty_like(perm)
    inv[perm] = np.arange(len(perm))
    par = np.asarray(skel.parents)[perm]
    par = np.where(par >= 0, inv[np.maximum(par, 0)], -1)
    sk = Skeleton.from_arrays([skel.names[j] for j in order], par, skel.offsets[perm], skel.extents[perm],
                              axes=skel.axes[perm], rest_rotations=skel.rest_rotations[perm],
                              joint_kinds=[skel.joint_kinds[j] for j in order],
                              euler_orders=[skel.euler_orders[j] for j in order], joint_axis=skel.joint_axis[perm],
                              lower=skel.lower[perm], upper=skel.upper[perm], radii=skel.radii[perm],
                              dof_mask=skel.dof_mask[perm], rolls=skel.rolls[perm])
    m = data.motion
    motion = Motion(sk, m.rotations[:, perm], None if m.translations is None else m.translations[:, perm],
                    m.frame_time, m.name)
    return BVHData(sk, motion, tuple(data.channels[j] for j in order),
                   tuple((int(inv[p]), o) for p, o in data.end_sites), tuple(data.file_names[j] for j in order),
                   data.position_mode, data.source)


def _write(fh: IO[str], data: BVHData, precision: int) -> None:
    data = _depth_first(data)
    skel = data.skeleton
    J = skel.n_bones
    ends_of: dict[int, list[Array]] = {}
    for p, off in data.end_sites:
        ends_of.setdefault(p, []).append(off)
    out: list[str] = ["HIERARCHY"]
    # iterative depth-first walk in index order (children sorted), closing blocks as we go
    stack: list[tuple[int, int]] = []  # (joint, depth)

    def off_line(o: Any, depth: int) -> str:
        return "\t" * depth + "OFFSET " + " ".join(_fmt_num(v) for v in o)

    depth_of = np.asarray(skel.depths)
    for j in range(J):
        d = int(depth_of[j])
        while stack and stack[-1][1] >= d:
            jj, dd = stack.pop()
            for e in ends_of.get(jj, []):
                ind = "\t" * (dd + 1)
                out += [f"{ind}End Site", f"{ind}{{", off_line(e, dd + 2), f"{ind}}}"]
            out.append("\t" * dd + "}")
        ind = "\t" * d
        out.append(f"{ind}{'ROOT' if skel.parents[j] < 0 else 'JOINT'} {data.file_names[j]}")
        out.append(f"{ind}{{")
        out.append(off_line(skel.offsets[j], d + 1))
        ch = data.channels[j]
        out.append(f"{ind}\tCHANNELS {len(ch)}" + "".join(f" {c}" for c in ch))
        stack.append((j, d))
    while stack:
        jj, dd = stack.pop()
        for e in ends_of.get(jj, []):
            ind = "\t" * (dd + 1)
            out += [f"{ind}End Site", f"{ind}{{", off_line(e, dd + 2), f"{ind}}}"]
        out.append("\t" * dd + "}")
    m = data.motion
    out += ["MOTION", f"Frames: {m.n_frames}", f"Frame Time: {_fmt_num(m.frame_time)}"]
    fh.write("\n".join(out) + "\n")
    table = data.channel_values()
    if table.shape[1] == 0:
        fh.write("\n" * m.n_frames)
        return
    table = np.round(table, precision) + 0.0  # + 0.0 turns -0.0 into 0.0
    fmt = " ".join([f"%.{precision}f"] * table.shape[1]) + "\n"
    step = 4096
    for a in range(0, table.shape[0], step):
        fh.write("".join(fmt % tuple(row) for row in table[a:a + step].tolist()))


# ============================================================================================ Scene
def load_scene(path: str | os.PathLike[str], *, clip: bool = True, **options: Any) -> Scene:
    """Read a BVH file into a :class:`Scene`.

    ``skeletons[0]`` is the hierarchy, ``motion`` (also ``extras["motion"]``) the :class:`~animkit.rig.motion.Motion`,
    ``extras["bvh"]`` the :class:`BVHData` (layout for writing back), and with ``clip=True`` ``clips[0]`` an
    :class:`animkit.animation.Clip` with channels ``bones/<joint>/rotation`` (joint-rotation quaternions, x y z
    w, linear = slerp) for every joint with rotation channels and ``bones/<joint>/translation`` (the position
    channels: the Motion translation rows) for the root and joints whose translations move, keyed at every frame
    (:func:`clip_from_motion`).  Other options are those of :func:`read_bvh`.
    """
    data = read_bvh(path, **options)
    clips: list[Clip] = []
    if clip and data.motion.n_frames > 0:  # a 0-frame file has a skeleton but nothing to play
        clips.append(clip_from_motion(data.motion))
    return Scene(skeletons=[data.skeleton], clips=clips, source=Path(path), format="bvh", motion=data.motion,
                 extras={"motion": data.motion, "bvh": data})


def clip_from_motion(motion: Motion, *, name: str | None = None) -> Clip:
    """An :class:`animkit.animation.Clip` keying ``motion`` at its frames (see :func:`load_scene`).

    :func:`animkit.animation.clip_from_motion` with ``rotation="quat"``: ``bones/<joint>/rotation`` quaternions
    (slerp) for the joints that rotate, ``bones/<joint>/translation`` rows (position channels) for the root and
    joints whose translations move.
    """
    return _clip_from_motion(motion, rotation="quat", name=name)


def _as_stream(text: str | bytes) -> IO[bytes]:
    """Binary stream of ``text`` (tests and small in-memory files)."""
    return io.BytesIO(text.encode("utf-8") if isinstance(text, str) else text)
