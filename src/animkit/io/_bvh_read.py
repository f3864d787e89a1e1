"""The BVH reader: a bounded-memory line reader, the iterative hierarchy parser and the MOTION block parser.

See :mod:`animkit.io.bvh` for the conventions and :func:`animkit.io.bvh.read_bvh` for the public entry point.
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

from .. import backend as _backend
from ..errors import InputFileError
from ..rig.motion import Motion
from ..rig.skeleton import Skeleton
from ._bvh_types import _CHANNELS, BVHData, BVHWarning, _column_map

Array = NDArray[np.float64]
_TOKEN_RE = re.compile(rb"\S+")
_CHUNK = 1 << 20
_MAX_HEADER_LINE = 1 << 16
_MIN_FRAME_TIME = 1e-9  # 1 GHz sampling; smaller values are corrupt headers (1 / 1e-320 overflows to inf fps)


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

    def _chunk(self) -> tuple[bytes, bytes] | None:
        """The next ``_CHUNK`` bytes after the held tail, line endings normalized to ``\\n``, and a trailing
        ``\\r`` held back (it may be half of a ``\\r\\n``); None at end of file (the tail is then the last,
        unterminated line)."""
        data = self._fh.read(_CHUNK)
        self.bytes_read += len(data)
        if self._first:
            self._first = False
            if data.startswith(b"\xef\xbb\xbf"):
                data = data[3:]
        if not data:
            self._eof = True
            return None
        data = self._tail + data
        hold = b""
        if data.endswith(b"\r"):
            data, hold = data[:-1], b"\r"
        if b"\r" in data:
            data = data.replace(b"\r\n", b"\n").replace(b"\r", b"\n")
        return data, hold

    def _take_tail(self) -> bytes | None:
        """At end of file: the unterminated last line, if any."""
        if not self._tail:
            return None
        tail, self._tail = self._tail.rstrip(b"\r"), b""
        self.last_unterminated = True
        return tail

    def _check_tail(self, n_before: int) -> None:
        if len(self._tail) > self.max_line:
            raise InputFileError(f"line longer than {self.max_line} bytes (no line break found)", self.path,
                                 self.lineno + n_before + 1)

    def _fill(self) -> bool:
        if self._eof:
            return False
        got = self._chunk()
        if got is None:
            tail = self._take_tail()
            if tail is not None:
                self._lines.append(tail)
            return bool(self._lines)
        data, hold = got
        parts = data.split(b"\n")
        self._tail = parts.pop() + hold
        self._lines.extend(parts)
        self._check_tail(len(self._lines))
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

    def at_eof_unterminated(self) -> bool:
        return self._eof and not self._lines and self.last_unterminated

    def read_block(self, target: int) -> tuple[bytes, int, int] | None:
        """Whole lines, about ``target`` bytes (at least one line), as one ``bytes`` with every line ending in
        ``\\n`` (line endings normalized); returns ``(block, first line number, number of lines)``, or None at
        end of file.  Reads ``_CHUNK`` bytes at a time; a line longer than ``max_line`` raises."""
        parts: list[bytes] = []
        first = self.lineno + 1
        n = 0
        size = 0
        if self._lines:
            buffered = b"\n".join(self._lines) + b"\n"
            n += len(self._lines)
            self._lines.clear()
            parts.append(buffered)
            size += len(buffered)
        while size < max(1, target - _CHUNK // 2) and not self._eof:  # one chunk per block at most
            got = self._chunk()
            if got is None:
                tail = self._take_tail()
                if tail is not None:
                    parts.append(tail + b"\n")
                    n += 1
                break
            data, hold = got
            cut = data.rfind(b"\n") + 1
            self._tail = data[cut:] + hold
            if cut:
                part = data[:cut]
                parts.append(part)
                n += part.count(b"\n")
                size += cut
            self._check_tail(n)
        if not parts:
            return None
        self.lineno += n
        return (parts[0] if len(parts) == 1 else b"".join(parts)), first, n

    def remaining_bytes(self) -> int | None:
        """Bytes not yet consumed (buffered lines included), or None for a stream that cannot tell."""
        try:
            if not self._fh.seekable():
                return None
            pos = self._fh.tell()
            end = self._fh.seek(0, os.SEEK_END)
            self._fh.seek(pos)
        except (OSError, AttributeError, ValueError):
            return None
        return int(end - pos) + sum(len(b) + 1 for b in self._lines) + len(self._tail)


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


def _read(fh: IO[bytes], path: str, position_mode: str, max_depth: int, max_joints: int,
          progress: Callable[[int, int], None] | None, src: Path | None, backend: str | None = None) -> BVHData:
    rd = _LineReader(fh, path)
    nodes, _ = _parse_hierarchy(rd, path, max_depth, max_joints)
    n_frames, frame_time = _parse_motion_header(rd, path)
    skel, chans, end_sites, file_names = _skeleton(nodes, path)
    C = sum(len(c) for c in chans)
    # the motion arrays are allocated once: never more frames than the file's bytes can hold (a value takes at
    # least 2 bytes), so a lying header costs no memory; a stream that cannot tell its size grows them instead
    left = rd.remaining_bytes()
    bound = n_frames if left is None or C == 0 else min(n_frames, left // (2 * C) + 1)
    sink = _MotionSink(skel, chans, position_mode, bound, grow=left is None)
    _parse_frames(rd, path, n_frames, C, sink, progress, backend)
    rotations, translations = sink.result()
    motion = Motion(skel, rotations, translations, frame_time, src.stem if src is not None else "")
    return BVHData(skel, motion, chans, end_sites, file_names, position_mode, src)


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


_BLOCK = 1 << 20  # bytes of frame lines parsed at once (peak memory is a few times this, never the file)
# work unit: bytes of frame text (the whole read_bvh call per byte); measured by `python benchmarks/run.py backend`
# on the 2-core benchmark machine (10 MB CMU text, load average 2.7; import numba 0.20 s and the runtime start
# 0.57 s in that run): numpy 1.7e-8 s/B (the vectorized parser), numba 3.7e-9 s/B, a cold compile 0.6 s and a load
# from numba's disk cache 0.02 s beyond the runtime start.  So one 34 MB CMU file in a fresh process stays on
# numpy (numba would save ~0.45 s; importing it and starting its runtime cost more), and a process that keeps
# reading (a batch, the editor) moves to the compiled parser once the saving covers backend.readying_seconds.
FRAMES_KERNEL = _backend.Kernel("io.bvh_frames", "animkit.io._bvh_numba", numpy_seconds=1.7e-8,
                                numba_seconds=3.7e-9, compile_seconds=0.6, load_seconds=0.02, min_work=200_000)


class _MotionSink:
    """Preallocated rotations (cap, J, 3) radians and translations (cap, J, 3) that parsed frame rows
    (n, C) in file units are scattered into, block by block (no (F, C) table is kept)."""

    def __init__(self, skel: Skeleton, chans: Sequence[Sequence[str]], position_mode: str, capacity: int,
                 grow: bool) -> None:
        J = skel.n_bones
        self.J = J
        self.grow = grow
        cap = min(capacity, 4096) if grow else capacity
        rot_cols, pos_cols = _column_map(chans)
        self.rot_src = np.array([c for c, _, _ in rot_cols], dtype=np.int64)
        self.rot_dst = np.array([3 * j + a for _, j, a in rot_cols], dtype=np.int64)
        self.pos_src = np.array([c for c, _, _ in pos_cols], dtype=np.int64)
        self.pos_dst = np.array([3 * j + a for _, j, a in pos_cols], dtype=np.int64)
        self.pos_shift = None
        if position_mode == "replace" and pos_cols:
            off = np.asarray(skel.offsets, dtype=float)
            self.pos_shift = np.array([off[j, a] for _, j, a in pos_cols])
        # every rotation slot fed by one channel (the usual file): gather the columns straight into place
        self.rot_gather = None
        if self.rot_dst.size == 3 * J:
            g = np.empty(3 * J, dtype=np.int64)
            g[self.rot_dst] = self.rot_src
            self.rot_gather = g
        self.rotations = np.zeros((cap, J, 3))
        self.translations = np.zeros((cap, J, 3)) if pos_cols else None
        self.n = 0

    def _reserve(self, n: int) -> None:
        cap = self.rotations.shape[0]
        if self.n + n <= cap:
            return
        new = max(self.n + n, 2 * cap)
        for name in ("rotations", "translations"):
            old = getattr(self, name)
            if old is not None:
                arr = np.zeros((new, self.J, 3))
                arr[:self.n] = old[:self.n]
                setattr(self, name, arr)

    def add(self, rows: Array) -> None:
        k = rows.shape[0]
        self._reserve(k)
        a, b = self.n, self.n + k
        if self.rot_gather is not None:
            dst = self.rotations[a:b].reshape(k, 3 * self.J)
            np.take(rows, self.rot_gather, axis=1, out=dst, mode="clip")
            np.deg2rad(dst, out=dst)
        elif self.rot_src.size:
            self.rotations[a:b].reshape(k, 3 * self.J)[:, self.rot_dst] = np.deg2rad(rows[:, self.rot_src])
        if self.translations is not None:
            vals = rows[:, self.pos_src]
            if self.pos_shift is not None:
                vals -= self.pos_shift
            self.translations[a:b].reshape(k, 3 * self.J)[:, self.pos_dst] = vals
        self.n = b

    def add_zeros(self, k: int) -> None:
        self._reserve(k)
        self.n += k

    def result(self) -> tuple[Array, Array | None]:
        n = self.n
        rot, tr = self.rotations, self.translations
        if rot.shape[0] != n:
            rot = rot[:n].copy()
            tr = None if tr is None else tr[:n].copy()
        return rot, tr


def _parse_frames(rd: _LineReader, path: str, n_frames: int, C: int, sink: _MotionSink,
                  progress: Callable[[int, int], None] | None, backend: str | None = None) -> None:
    rd.max_line = max(1 << 20, 64 * C)
    # memory grows with the frame lines actually read, never with the Frames header
    if C == 0:
        sink.add_zeros(n_frames)
        return
    left = rd.remaining_bytes()
    kernel: Any = None
    if _backend.choose(FRAMES_KERNEL, _BLOCK if left is None else left, backend) == "numba":
        from ._bvh_numba import parse_block as kernel
    done = 0
    scratch: dict[str, NDArray[Any]] = {}  # the vectorized parser's work arrays, reused block to block
    pending: tuple[bytes, int, int] | None = None  # lines read but not parsed yet
    while done < n_frames:
        got = pending if pending is not None else rd.read_block(_BLOCK)
        pending = None
        if got is None:
            raise _err(f"Frames: {n_frames} but the file ends after {done} frame lines", path, rd.lineno or None)
        block, first_line, n_lines = got
        need = n_frames - done
        if n_lines > need:  # lines after the announced frames may not be frames: parse them only when needed
            cut = int(np.flatnonzero(np.frombuffer(block, dtype=np.uint8) == 10)[need - 1]) + 1
            pending = (block[cut:], first_line + need, n_lines - need)
            block, n_lines = block[:cut], need
        rows = None
        if kernel is not None:  # the compiled twin takes exact fast-path numbers only; else the numpy path
            buf = np.empty((n_lines, C))
            got_rows, status = kernel(np.frombuffer(block, dtype=np.uint8), C, buf)
            if status == 0:
                rows = buf[:got_rows]
        if rows is None and not _blank(block):
            rows = _parse_plain(block, C, scratch)
        if rows is None and not _blank(block):
            rows = _parse_rows(block)
            if rows is not None and rows.shape[1] != C:
                rows = None
        elif rows is None:
            rows = np.zeros((0, C))
        if rows is None or not np.isfinite(rows).all():
            lines = block.split(b"\n")[:-1]
            pairs = [(first_line + k, b) for k, b in enumerate(lines) if b.strip()]
            _locate_bad_line([b for _, b in pairs], [k for k, _ in pairs], C, path, rd, n_frames, done)
            raise _err("could not parse frame data", path, first_line)  # pragma: no cover
        if rows.shape[0]:
            sink.add(rows)
            done += rows.shape[0]
            if progress is not None:
                progress(done, n_frames)
    # more frame lines than announced: a warning, and the rest of the file is not parsed
    while True:
        got = pending if pending is not None else rd.read_block(_BLOCK)
        pending = None
        if got is None or _warn_extra_lines(got[0], got[1], path, n_frames):
            return


def _warn_extra_lines(block: bytes, first_line: int, path: str, n_frames: int) -> bool:
    for k, line in enumerate(block.split(b"\n")):
        if line.strip():
            warnings.warn(f"{path}:{first_line + k}: more frame lines than 'Frames: {n_frames}'; the extra lines are "
                          "ignored", BVHWarning, stacklevel=5)
            return True
    return False


def _blank(block: bytes) -> bool:
    """Only whitespace (``isspace`` stops at the first other byte; ``strip`` would copy the block)."""
    return not block or block.isspace()


_POW10 = np.array([10.0 ** k for k in range(16)])
_IPOW10 = np.array([10 ** k for k in range(16)], dtype=np.int64)


def _scratch(scratch: dict[str, NDArray[Any]], name: str, size: int, dtype: Any) -> NDArray[Any]:
    """A work array of ``size`` items kept in ``scratch`` for the next block (grown when too small): a fresh
    array per block would fault its pages in again each time, which cost more than the parsing itself."""
    a = scratch.get(name)
    if a is None or a.size < size:
        a = np.empty(size + size // 8, dtype=dtype)  # (blocks differ by a line or so: little headroom)
        scratch[name] = a
    return a[:size]


def _parse_plain(block: bytes, C: int, scratch: dict[str, NDArray[Any]] | None = None) -> Array | None:
    """The frame rows (n, C) of ``block`` when every number is plain, ``[+-]digits[.digits]`` with at most 15
    digits, separated by spaces or tabs, every line holding exactly C numbers or none; else None (the caller then
    uses :func:`_parse_rows`).

    Vectorized over the block (no per-number Python or C-library call): a number's digits form an integer
    ``m < 10**15`` (exact in float64) and its ``k`` digits after the point make ``10**k`` exact too, so one IEEE
    division ``m / 10**k`` is the correctly rounded value of the decimal: bit for bit what ``float()``, strtod
    and ``np.loadtxt`` return (Clinger's fast path, the same rule as the compiled twin in ``_bvh_numba``).
    With ``scratch`` (one dict per file) the work arrays are reused from block to block, and the rows returned
    live in it: valid until the next call.
    """
    b = np.frombuffer(block, dtype=np.uint8)
    n = b.size
    if n == 0 or C <= 0:
        return None
    keep = scratch is not None
    work: dict[str, NDArray[Any]] = scratch if scratch is not None else {}
    padded = _scratch(work, "padded", n + 2, bool)
    padded[0] = padded[-1] = False
    in_token = padded[1:-1]
    np.greater(b, 32, out=in_token)
    flag = _scratch(work, "flag", n + 1, bool)
    byte = _scratch(work, "byte", n, np.uint8)
    is_digit = _scratch(work, "digit", n, bool)
    np.less_equal(np.subtract(b, 48, out=byte), 9, out=is_digit)  # uint8 wraps: only '0'..'9' stay below 10
    is_dot = _scratch(work, "dot", n, bool)
    np.equal(b, 46, out=is_dot)

    def count(code: int) -> int:
        return int(np.count_nonzero(np.equal(b, code, out=flag[:n])))

    n_digits = int(np.count_nonzero(is_digit))
    n_dots = int(np.count_nonzero(is_dot))
    n_signs = count(45) + count(43)
    n_space = count(32) + count(9)
    newlines = np.flatnonzero(np.equal(b, 10, out=flag[:n]))
    n_space += newlines.size
    # every byte is a digit, '.', '-', '+', a space, a tab or a newline (no exponent, nan, '#', \v, \f, ...)
    if n_digits + n_dots + n_signs + n_space != n or int(np.count_nonzero(in_token)) != n - n_space:
        return None
    edges = np.flatnonzero(np.not_equal(padded[1:], padded[:-1], out=flag))
    starts, ends = edges[0::2], edges[1::2]  # tokens [start, end)
    T = starts.size
    if T == 0 or T % C:
        return None
    # row r is tokens r*C .. r*C+C-1: they must share one line, and rows must lie on distinct lines
    first = np.searchsorted(newlines, starts[::C])
    if (first != np.searchsorted(newlines, ends[C - 1::C] - 1)).any() or (np.diff(first) <= 0).any():
        return None
    lead = b[starts]
    negative = lead == 45
    signed = negative | (lead == 43)
    if int(np.count_nonzero(signed)) != n_signs:  # a sign anywhere but in front of a number
        return None
    digits = np.subtract(ends, starts, out=_scratch(work, "digits", T, np.intp))
    digits -= signed
    dotted = None
    if n_dots:
        # dots per token: the running count of dots at each token's last byte, differenced (no dot between
        # tokens); counted modulo 256 (one byte per byte of text), which still tells every token of one dot from
        # the others: the tokens found must hold all n_dots dots
        running = np.cumsum(is_dot.view(np.uint8), dtype=np.uint8, out=byte)
        per = np.diff(running[ends - 1], prepend=np.uint8(0))
        dotted = np.flatnonzero(per)
        if dotted.size != n_dots:  # a token with two dots
            return None
        digits[dotted] -= 1
    if int(digits.min()) < 1 or int(digits.max()) > 15:
        return None
    # m: each digit times 10**(digits after it in its number), summed per number as a difference of one int64
    # running sum (wrap-around cancels in the difference: every m is below 10**15).  The powers are a running sum
    # too: -1 from digit to digit, and at each number's first digit a jump to its digit count minus one.
    last = np.cumsum(digits, out=_scratch(work, "last", T, np.intp))
    firsts = np.subtract(last, digits, out=_scratch(work, "firsts", T, np.intp))
    last -= 1
    power = _scratch(work, "power", n_digits, np.intp)
    power.fill(-1)
    power[firsts] = digits - 1
    np.cumsum(power, out=power)
    weight = np.take(_IPOW10, power, out=_scratch(work, "weight", n_digits, np.int64))
    values = np.compress(is_digit, b, out=_scratch(work, "values", n_digits, np.uint8))
    values -= 48
    weight *= values
    total = np.take(np.cumsum(weight, out=weight), last, out=_scratch(work, "total", T, np.int64))
    m = _scratch(work, "m", T, np.float64) if keep else np.empty(T)
    m[0] = total[0]
    np.subtract(total[1:], total[:-1], out=m[1:])
    if dotted is not None:
        m[dotted] /= _POW10[ends[dotted] - np.flatnonzero(is_dot) - 1]
    if n_signs:
        np.negative(m, out=m, where=negative)
    return m.reshape(-1, C)


def _parse_rows(block: bytes) -> Array | None:
    """The frame rows (n, C) of ``block`` (whole lines, each ending in ``\\n``; blank lines dropped) by numpy's C
    reader (``np.loadtxt``: correctly rounded numbers, every row the same length), or None when it refuses
    (the caller then locates the culprit and checks the row length)."""
    if _blank(block):
        return None
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return np.loadtxt(io.BytesIO(block), dtype=float, ndmin=2, comments=None)
    except ValueError:
        return None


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


def _skeleton(nodes: list[_Node], path: str
              ) -> tuple[Skeleton, tuple[tuple[str, ...], ...], tuple[tuple[int, Array], ...], tuple[str, ...]]:
    """The skeleton, channels, End Sites and file names of a parsed hierarchy (before the frames are read)."""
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
    return skel, chans, end_sites, file_names


