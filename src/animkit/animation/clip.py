"""Clips: named sets of keyframe channels with a duration, sampled all at once, saved as JSON.

``clip.sample(t)`` returns ``{path: values}``; ``clip.sample_packed(t)`` returns one array ``S + (width,)`` whose
columns :attr:`Clip.layout` describes.  Sampling is vectorized over channels (see :mod:`._packed`): a rig of
1,000 channels at one time is one pass of about a dozen numpy calls, not a loop over channels.

Clip time is passed to every channel unchanged: each channel applies its own extrapolation outside its own key
range.  ``duration`` is metadata for players and for :meth:`Clip.resample`; it defaults to the last key time.
"""

from __future__ import annotations

import json
import math
import os
import re
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._fileio import atomic_write, read_json
from .._shapes import as_float_array
from ..errors import InputFileError, InvalidInputError
from ..rig.motion import frame_times
from .channel import VALUE_TYPES, Channel
from .paths import upgrade_channel

__all__ = ["CLIP_FORMAT", "CLIP_VERSION", "Clip", "ClipSample", "Layout", "load_clip", "save_clip"]

CLIP_FORMAT = "animkit.clip"
# 2: the channel-path grammar of animkit.animation.paths (version 1 files are converted on load)
CLIP_VERSION = 2
_MAX_FRAMES = 10_000_000  # resample() refuses more frames than this (a typo in fps must not exhaust memory)


@dataclass(frozen=True)
class Layout:
    """Column layout of a packed sample: channel ``i`` fills columns ``starts[i]:stops[i]``.

    Attributes
    ----------
    paths : tuple of str
    starts, stops : tuple of int
    value_shapes : tuple of tuple
    value_types : tuple of str
    width : int
        Total number of columns.
    """

    paths: tuple[str, ...]
    starts: tuple[int, ...]
    stops: tuple[int, ...]
    value_shapes: tuple[tuple[int, ...], ...]
    value_types: tuple[str, ...]
    width: int

    def slice(self, path: str) -> slice:
        """Columns of ``path`` in a packed sample."""
        i = self.index(path)
        return slice(self.starts[i], self.stops[i])

    def index(self, path: str) -> int:
        try:
            return self.paths.index(path)
        except ValueError:
            raise KeyError(f"no channel {path!r} in this layout") from None


class Clip:
    """A named animation: keyframe channels (each with its own key times) and a duration.

    Parameters
    ----------
    name : str
        Clip name.
    duration : float or None
        Length in seconds (>= 0); ``None`` takes the latest key time of any channel (0 for no channels).
    channels : sequence of Channel
        Distinct paths; the order is kept (it is the packed column order).

    Raises
    ------
    InvalidInputError
        Duplicate paths, a non-Channel item or a bad duration.
    """

    __slots__ = ("__dict__", "channels", "duration", "name")

    name: str
    duration: float
    channels: tuple[Channel, ...]

    def __init__(self, name: str, duration: float | None, channels: Sequence[Channel]) -> None:
        chans = tuple(channels)
        for i, ch in enumerate(chans):
            if not isinstance(ch, Channel):
                raise InvalidInputError(f"channels[{i}] must be a Channel, got {type(ch).__name__}")
        seen: dict[str, int] = {}
        for i, ch in enumerate(chans):
            if ch.path in seen:
                raise InvalidInputError(f"channels[{i}] repeats path {ch.path!r} of channels[{seen[ch.path]}]")
            seen[ch.path] = i
        if duration is None:
            dur = max((ch.end for ch in chans), default=0.0)
            dur = max(dur, 0.0)
        else:
            try:
                dur = float(duration)
            except (TypeError, ValueError) as err:
                raise InvalidInputError(f"duration must be a number of seconds, got {duration!r}") from err
            if not math.isfinite(dur) or dur < 0:
                raise InvalidInputError(f"duration must be finite and >= 0 seconds, got {dur!r}")
        object.__setattr__(self, "name", str(name))
        object.__setattr__(self, "duration", dur)
        object.__setattr__(self, "channels", chans)
        self.__dict__["_index"] = seen

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError("Clip is immutable; build a new one")

    def __reduce__(self) -> tuple[Any, ...]:
        return (Clip, (self.name, self.duration, self.channels))

    def __repr__(self) -> str:
        return f"Clip({self.name!r}, duration={self.duration:g}, n_channels={len(self.channels)})"

    # -- container protocol ----------------------------------------------------------------------------------
    def __len__(self) -> int:
        return len(self.channels)

    def __iter__(self) -> Iterator[Channel]:
        return iter(self.channels)

    def __contains__(self, path: object) -> bool:
        return path in self.__dict__["_index"]

    def __getitem__(self, path: str) -> Channel:
        try:
            i: int = self.__dict__["_index"][path]
            return self.channels[i]
        except KeyError:
            raise KeyError(f"clip {self.name!r} has no channel {path!r}") from None

    @property
    def paths(self) -> tuple[str, ...]:
        return tuple(ch.path for ch in self.channels)

    # -- sampling --------------------------------------------------------------------------------------------
    @cached_property
    def _sampler(self) -> Any:
        from ._packed import PackedSampler

        return PackedSampler(self.channels)

    @cached_property
    def layout(self) -> Layout:
        """Column layout of :meth:`sample_packed`."""
        s = self._sampler
        return Layout(
            paths=self.paths,
            starts=tuple(int(x) for x in s.col0[:-1]),
            stops=tuple(int(x) for x in s.col0[1:]),
            value_shapes=tuple(ch.value_shape for ch in self.channels),
            value_types=tuple(ch.value_type for ch in self.channels),
            width=s.width,
        )

    def sample_packed(self, t: ArrayLike, *, backend: str | None = None) -> NDArray[np.float64]:
        """All channels at times ``t`` (shape ``S``, seconds) in one array ``S + (width,)``.

        Columns follow :attr:`layout`.  Quaternions are unit ``(x, y, z, w)``; bool / int / enum channels give
        their float codes (0/1, the integer, the label index).  Vectorized over channels and times.

        ``backend``: ``"numpy"`` (a fixed number of array operations, whatever the channel count), ``"numba"``
        (one compiled pass; needs the ``fast`` extra), ``"auto"`` (numba once it pays for its import and compile,
        as :mod:`animkit.backend` decides; a failing numba falls back to numpy with an
        :class:`~animkit.errors.AnimkitWarning`) or ``None`` (``$ANIMKIT_BACKEND``, default ``"auto"``).  Both
        give the same numbers to rounding.
        """
        tt = as_float_array("t", t)
        flat = tt.reshape(-1)
        out = self._sampler.sample(flat, backend)
        result: NDArray[np.float64] = out.reshape((*tt.shape, self.layout.width))
        return result

    def sample(self, t: ArrayLike, *, backend: str | None = None) -> ClipSample:
        """All channels at times ``t`` (shape ``S``): a read-only mapping ``{path: S + value_shape}``.

        Float and quaternion channels give float64 arrays (views into the packed sample), bool, int and enum
        channels give bool, int64 and str arrays.  The mapping wraps one :meth:`sample_packed` call and slices
        a channel out when it is looked up, so sampling costs the same whatever number of paths is read;
        ``dict(clip.sample(t))`` or :meth:`unpack` gives a plain dict of every path.  ``backend`` as in
        :meth:`sample_packed`.
        """
        return ClipSample(self, self.sample_packed(t, backend=backend))

    @cached_property
    def _unpack_plan(self) -> tuple[list[tuple[str, int, int, int, tuple[int, ...], Any]], NDArray[np.int64]]:
        """Per channel: (path, source, start, stop, shape, labels); source 0 = floats, 1 = bool, 2 = int, 3 = enum.

        Stepped columns are decoded in bulk (one gather and one comparison / rounding for all of them); their
        start/stop then index the gathered block.
        """
        lay = self.layout
        plan: list[tuple[str, int, int, int, tuple[int, ...], Any]] = []
        cols: list[int] = []
        src = {"float": 0, "quat": 0, "bool": 1, "int": 2, "enum": 3}
        for ch, a, b, shp in zip(self.channels, lay.starts, lay.stops, lay.value_shapes):
            k = src[ch.value_type]
            lab = np.asarray(ch.labels) if ch.labels is not None else None
            if k == 0:
                plan.append((ch.path, 0, a, b, shp, None))
            else:
                plan.append((ch.path, k, len(cols), len(cols) + (b - a), shp, lab))
                cols.extend(range(a, b))
        return plan, np.asarray(cols, dtype=np.int64)

    def unpack(self, packed: NDArray[np.float64]) -> dict[str, NDArray[Any]]:
        """Split a packed sample ``S + (width,)`` into ``{path: S + value_shape}`` (decoding stepped types).

        Float and quaternion values are views into ``packed``.
        """
        S = packed.shape[:-1]
        plan, cols = self._unpack_plan
        stepped = packed[..., cols] if cols.size else packed[..., :0]
        as_bool = stepped > 0.5
        as_int = np.rint(stepped).astype(np.int64)
        out: dict[str, NDArray[Any]] = {}
        for path, k, a, b, shp, lab in plan:
            blk = packed if k == 0 else (as_bool if k == 1 else as_int)
            if not shp:
                v = blk[..., a]
            elif len(shp) == 1:
                v = blk[..., a:b]
            else:
                v = blk[..., a:b].reshape((*S, *shp))
            if k == 3:
                v = lab[np.clip(v, 0, len(lab) - 1)]
            out[path] = v
        return out

    # -- building --------------------------------------------------------------------------------------------
    @classmethod
    def from_samples(
        cls,
        times: ArrayLike,
        samples: Mapping[str, ArrayLike],
        *,
        kind: str | Mapping[str, str] = "linear",
        value_types: Mapping[str, str] | None = None,
        extrapolate: str = "hold",
        name: str = "clip",
        duration: float | None = None,
    ) -> Clip:
        """A clip from per-frame arrays sharing the times ``times`` (F,) (BVH motion, glTF samplers, bakes).

        Parameters
        ----------
        times : array_like, shape (F,)
            Strictly increasing frame times in seconds.
        samples : mapping of path to array_like (F, *value_shape)
            One value per frame for each channel.
        kind : str or mapping of path to str
            Interpolation per channel (one for all, or per path; missing paths use ``"linear"``).  Quaternion
            channels accept ``"linear"`` (slerp), ``"squad"``, ``"catmull-rom"``, ``"bspline"``, ``"step"``.
        value_types : mapping of path to value type, optional
            Overrides the inference rule of :mod:`animkit.animation.channel`.
        extrapolate : str
            Mode for every channel.
        name, duration
            As in :class:`Clip`; ``duration`` defaults to ``times[-1]``.
        """
        vt = dict(value_types or {})
        unknown = set(vt) - set(samples)
        if unknown:
            raise InvalidInputError(f"value_types names paths that are not in samples: {sorted(unknown)}")
        chans = []
        for path, vals in samples.items():
            k = kind.get(path, "linear") if isinstance(kind, Mapping) else kind
            chans.append(Channel(path, times, vals, k, value_type=vt.get(path), extrapolate=extrapolate))
        return cls(name, duration, chans)

    def resample(self, fps: float, *, kind: str = "linear", rotation_kind: str = "slerp",
                 name: str | None = None) -> Clip:
        """Bake every channel at ``fps`` frames per second over ``[0, duration]`` into new keys.

        Frame times are ``k / fps`` for ``k = 0 .. floor(duration * fps)``, plus ``duration`` itself when it is
        not on the frame grid (so the baked clip spans the same range).  Float channels get ``kind``
        (default ``"linear"``), quaternion channels ``rotation_kind`` (default slerp), bool / int / enum
        channels stay stepped.  Each channel keeps its extrapolation mode.
        """
        try:
            f = float(fps)
        except (TypeError, ValueError) as err:
            raise InvalidInputError(f"fps must be a number, got {fps!r}") from err
        if not math.isfinite(f) or f <= 0:
            raise InvalidInputError(f"fps must be finite and > 0, got {fps!r}")
        n = math.floor(self.duration * f + 1e-9)
        if n > _MAX_FRAMES:
            raise InvalidInputError(f"resample({fps!r}) of a {self.duration:g} s clip asks for {n + 1} frames; "
                                    f"at most {_MAX_FRAMES} are allowed")
        frames = frame_times(self.duration, f)
        packed = self.sample_packed(frames)
        vals = self.unpack(packed)
        chans = []
        for ch in self.channels:
            k = rotation_kind if ch.value_type == "quat" else ("step" if ch.kind == "step" else kind)
            chans.append(Channel(ch.path, frames, vals[ch.path], k, value_type=ch.value_type,
                                 extrapolate=ch.extrapolate, labels=ch.labels))
        return Clip(self.name if name is None else name, self.duration, chans)

    # -- JSON ------------------------------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """The JSON document of this clip (schema in ``docs/animation.md``)."""
        return {
            "format": CLIP_FORMAT,
            "version": CLIP_VERSION,
            "name": self.name,
            "duration": self.duration,
            "channels": [ch.to_dict() for ch in self.channels],
        }

    @classmethod
    def from_dict(cls, doc: Any, path: str | os.PathLike[str] | None = None) -> Clip:
        """Build a clip from its JSON document; errors are :class:`InputFileError` with a JSON pointer."""
        return _clip_from_doc(doc, path)

    def save(self, path: str | os.PathLike[str], *, indent: int | None = 1) -> None:
        """Write the clip as JSON, atomically (temp file + fsync + rename)."""
        save_clip(self, path, indent=indent)

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> Clip:
        """Read a clip written by :meth:`save`."""
        return load_clip(path)


class ClipSample(Mapping[str, NDArray[Any]]):
    """Values of every channel of a clip at some times, looked up by path (a read-only mapping).

    Attributes
    ----------
    packed : ndarray, shape ``S + (width,)``
        The packed sample (columns as in ``clip.layout``).
    """

    __slots__ = ("_clip", "_index", "_lay", "packed")

    def __init__(self, clip: Clip, packed: NDArray[np.float64]) -> None:
        self._clip = clip
        self._index: dict[str, int] = clip.__dict__["_index"]
        self._lay = clip.layout
        self.packed = packed

    def __getitem__(self, path: str) -> NDArray[Any]:
        try:
            i = self._index[path]
        except KeyError:
            raise KeyError(f"clip {self._clip.name!r} has no channel {path!r}") from None
        lay = self._lay
        a, b, shp = lay.starts[i], lay.stops[i], lay.value_shapes[i]
        p = self.packed
        if not shp:
            v = p[..., a]
        elif len(shp) == 1:
            v = p[..., a:b]
        else:
            v = p[..., a:b].reshape((*p.shape[:-1], *shp))
        ch = self._clip.channels[i]
        return v if ch.value_type in ("float", "quat") else ch.decode(v)

    def __iter__(self) -> Iterator[str]:
        return iter(self._lay.paths)

    def __len__(self) -> int:
        return len(self._lay.paths)

    def __contains__(self, path: object) -> bool:
        return path in self._index

    def __repr__(self) -> str:
        return f"<ClipSample of {self._clip.name!r}: {len(self)} paths, shape {self.packed.shape[:-1]}>"


# ---------------------------------------------------------------------------------------------------------------
# JSON file format


def save_clip(clip: Clip, path: str | os.PathLike[str], *, indent: int | None = 1) -> None:
    """Write ``clip`` to ``path`` as JSON (UTF-8), atomically; see ``docs/animation.md`` for the schema."""
    text = json.dumps(clip.to_dict(), indent=indent, allow_nan=False)
    with atomic_write(path, "w", encoding="utf-8") as fh:
        fh.write(text)
        fh.write("\n")


def load_clip(path: str | os.PathLike[str]) -> Clip:
    """Read a clip JSON file.

    Files of an older version are converted to the current channel-path grammar on load
    (:func:`animkit.animation.paths.upgrade_channel`): version 1's float ``bones/<b>/rotation`` becomes
    ``bones/<b>/pose`` and its ``bones/<b>/translation`` (offset included) ``bones/<b>/position``.

    Raises
    ------
    InputFileError
        Unreadable file, invalid JSON (with line and column), wrong format/version, or a bad field: the error's
        ``pointer`` is the JSON pointer of the field (e.g. ``/channels/3/times/5``).
    """
    return _clip_from_doc(read_json(path, "clip file"), path)


_INDEX_RE = re.compile(r"\b(times|values|quats|labels)\[(\d+)((?:, \d+)*)\]")


def _clip_from_doc(doc: Any, path: str | os.PathLike[str] | None) -> Clip:
    def fail(msg: str, pointer: str) -> InputFileError:
        return InputFileError(msg, path, pointer=pointer or "/")

    if not isinstance(doc, dict):
        raise fail(f"a clip document must be a JSON object, got {type(doc).__name__}", "")
    if doc.get("format") != CLIP_FORMAT:
        raise fail(f"format must be {CLIP_FORMAT!r}, got {doc.get('format')!r}", "/format")
    ver = doc.get("version")
    if not isinstance(ver, int) or isinstance(ver, bool) or ver < 1:
        raise fail(f"version must be a positive integer, got {ver!r}", "/version")
    if ver > CLIP_VERSION:
        raise fail(f"version {ver} is newer than this animkit reads (up to {CLIP_VERSION})", "/version")
    name = doc.get("name", "clip")
    if not isinstance(name, str):
        raise fail(f"name must be a string, got {type(name).__name__}", "/name")
    duration = doc.get("duration")
    if duration is not None and (not isinstance(duration, (int, float)) or isinstance(duration, bool)):
        raise fail(f"duration must be a number of seconds or null, got {duration!r}", "/duration")
    chans_doc = doc.get("channels")
    if not isinstance(chans_doc, list):
        raise fail(f"channels must be a list, got {type(chans_doc).__name__}", "/channels")
    chans: list[Channel] = []
    seen: dict[str, int] = {}
    for i, cd in enumerate(chans_doc):
        ptr = f"/channels/{i}"
        if not isinstance(cd, dict):
            raise fail(f"a channel must be a JSON object, got {type(cd).__name__}", ptr)
        cd = upgrade_channel(cd, ver)
        for key, typ in (("path", str), ("times", list), ("values", list)):
            if key not in cd:
                raise fail(f"channel is missing {key!r}", ptr)
            if not isinstance(cd[key], typ):
                raise fail(f"{key} must be a {typ.__name__} in JSON, got {type(cd[key]).__name__}", f"{ptr}/{key}")
        for key in ("type", "kind", "extrapolate"):
            if key in cd and not isinstance(cd[key], str):
                raise fail(f"{key} must be a string, got {type(cd[key]).__name__}", f"{ptr}/{key}")
        vt = cd.get("type")
        if vt is not None and vt not in VALUE_TYPES:
            raise fail(f"type must be one of {list(VALUE_TYPES)}, got {vt!r}", f"{ptr}/type")
        opts = cd.get("options", {})
        if not isinstance(opts, dict):
            raise fail(f"options must be an object, got {type(opts).__name__}", f"{ptr}/options")
        labels = cd.get("labels")
        if labels is not None and not (isinstance(labels, list) and all(isinstance(x, str) for x in labels)):
            raise fail("labels must be a list of strings", f"{ptr}/labels")
        if cd["path"] in seen:
            raise fail(f"path {cd['path']!r} repeats channel {seen[cd['path']]}", f"{ptr}/path")
        seen[cd["path"]] = i
        times = cd["times"]
        bad_t = [j for j, x in enumerate(times) if not isinstance(x, (int, float)) or isinstance(x, bool)]
        if bad_t:
            raise fail(f"times must be numbers, got {times[bad_t[0]]!r}", f"{ptr}/times/{bad_t[0]}")
        try:
            values: Any = cd["values"]
            if vt is None and not _has_bool_or_str(values):
                # JSON has no int/float distinction: untyped numbers are floats (or quaternions by the path rule)
                values = _numeric_values(values, f"{ptr}/values", fail)
            elif vt in ("float", "quat", "int"):
                values = _numeric_values(values, f"{ptr}/values", fail)
            chans.append(Channel(cd["path"], times, values, cd.get("kind", "linear"), value_type=vt,
                                 extrapolate=cd.get("extrapolate", "hold"), labels=labels, **opts))
        except InvalidInputError as err:
            msg = str(err)
            m = _INDEX_RE.search(msg)
            sub = ""
            if m:
                field = "values" if m.group(1) == "quats" else m.group(1)
                rest = [x for x in m.group(3).split(", ") if x]
                sub = "/" + field + "/" + m.group(2) + "".join("/" + x for x in rest)
            else:
                named = [o for o in opts if re.search(rf"\b{re.escape(o)}\b", msg)]
                if named:
                    sub = "/options/" + named[0]
                else:
                    for key in ("extrapolate", "kind", "path", "type", "labels", "values", "times"):
                        if msg.startswith(key) or f" {key} " in msg:
                            sub = "/" + key
                            break
            raise fail(msg, ptr + sub) from err
        except TypeError as err:  # unexpected option names
            raise fail(f"bad options: {err}", f"{ptr}/options") from err
    try:
        return Clip(name, duration, chans)
    except InvalidInputError as err:
        raise fail(str(err), "/duration") from err


def _has_bool_or_str(values: list[Any]) -> bool:
    first: Any = values[0] if values else None
    while isinstance(first, list) and first:
        first = first[0]
    return isinstance(first, (bool, str))


def _numeric_values(values: list[Any], ptr: str, fail: Any) -> NDArray[np.float64]:
    try:
        arr = np.array(values, dtype=np.float64)
    except (TypeError, ValueError) as err:
        # find the first entry that is not a number or a rectangular list of numbers
        first = np.asarray(values[0], dtype=object).shape if values else ()
        for j, v in enumerate(values):
            try:
                a = np.array(v, dtype=np.float64)
            except (TypeError, ValueError):
                raise fail(f"values[{j}] must be numbers, got {v!r}", f"{ptr}/{j}") from err
            if a.shape != first:
                raise fail(f"values[{j}] has shape {a.shape}, values[0] has shape {first}", f"{ptr}/{j}") from err
        raise fail(f"values must be numbers: {err}", ptr) from err
    return arr
