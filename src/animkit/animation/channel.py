"""Keyframe channels: one animated property (a named path) with its own key times and interpolation.

A :class:`Channel` binds key times and values to a property path such as ``"bones/upper_arm/rotation"``,
``"lights/key/intensity"``, ``"cameras/main/zoom"`` or ``"materials/skin/color"``.  The *value type* decides how
the keys may be interpolated (the rule, applied in this order):

1. ``value_type=`` given explicitly wins.
2. Boolean key values give ``"bool"``, strings ``"enum"`` (labels = the sorted distinct strings unless
   ``labels=`` is given).
3. A rotation-only kind (``"slerp"``, ``"squad"``), or 4 numbers per key (floats or integers) on a path that
   holds quaternions (:func:`animkit.animation.paths.holds_quaternions`: ``bones/<b>/rotation``,
   ``nodes/<n>/rotation``, or a path of your own ending in ``rotation``, ``quaternion`` or ``orientation``),
   gives ``"quat"``: unit quaternions
   ``(x, y, z, w)`` interpolated on the sphere.  Quaternion kinds: ``"step"``, ``"linear"``/``"slerp"``,
   ``"catmull-rom"``/``"squad"`` (C1) and ``"bspline"`` (Kim-Kim-Shin, C2); any other kind is an error.
4. Integer arrays give ``"int"`` (pass floats, or ``value_type="float"``, to interpolate integer literals).
5. Everything else is ``"float"`` with any trailing value shape, interpolated by
   :func:`animkit.splines.make` with the channel's ``kind`` and ``options``.

Bool, int and enum channels always **step** (hold each key until the next), whatever ``kind`` asks for: there is
no value halfway between ``False`` and ``True``.

Channels are immutable; their arrays are read-only.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import InvalidInputError
from ..splines import Spline, make, validate_values
from ..splines.rotation import (
    EXTRAPOLATION_MODES,
    QuaternionSpline,
    check_key_times,
    make_rotation,
)
from .paths import holds_quaternions

__all__ = ["QUAT_KINDS", "VALUE_TYPES", "Channel"]

VALUE_TYPES = ("float", "quat", "bool", "int", "enum")
# channel kind -> rotation curve kind
QUAT_KINDS = {
    "step": "step",
    "linear": "slerp",
    "slerp": "slerp",
    "catmull-rom": "squad",
    "squad": "squad",
    "bspline": "bspline",
}
_ROTATION_ONLY = ("slerp", "squad")
_PATH_RE = re.compile(r"^[^\s/][^\s]*$")


def _infer_value_type(path: str, raw: np.ndarray, kind: str) -> str:
    if raw.dtype == bool:
        return "bool"
    if raw.dtype.kind in ("U", "S", "O") and raw.size and isinstance(raw.flat[0], str):
        return "enum"
    if kind in _ROTATION_ONLY:
        return "quat"
    if raw.ndim == 2 and raw.shape[1] == 4 and holds_quaternions(path):
        return "quat"  # before "int": [[0, 0, 0, 1], ...] is a rotation, not four counters
    if np.issubdtype(raw.dtype, np.integer):
        return "int"
    return "float"


def _as_jsonable(x: Any) -> Any:
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, Mapping):
        return {str(k): _as_jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_as_jsonable(v) for v in x]
    return x


class Channel:
    """One animated property: key times, key values and how to interpolate between them.

    Parameters
    ----------
    path : str
        Property path, ``/``-separated (e.g. ``"bones/upper_arm/rotation"``); no whitespace.
    times : array_like, shape (n_keys,)
        Strictly increasing key times in seconds (per channel: channels of a clip need not share them).
    values : array_like, shape (n_keys, *value_shape)
        Key values: floats of any trailing shape, quaternions ``(n_keys, 4)`` (x, y, z, w), booleans, integers,
        or strings (enum).
    kind : str
        Interpolation asked for (default ``"linear"``); see the module docstring for how the value type may
        override it.  Float kinds are those of :func:`animkit.splines.make`.
    value_type : {"float", "quat", "bool", "int", "enum"}, optional
        Inferred when omitted (module docstring).
    extrapolate : {"hold", "linear", "cycle", "ping-pong"}, optional
        Behaviour outside the channel's own key range; default ``"hold"`` (``"cycle"`` for a float channel with
        ``bc="periodic"``, as :func:`animkit.splines.make` decides).
    labels : sequence of str, optional
        Enum labels in code order (default: sorted distinct values).
    **options
        Passed to :func:`animkit.splines.make` (e.g. ``bc="clamped"``, ``tangents=...``, ``tension=...``).

    Attributes
    ----------
    path, kind, value_type, extrapolate, options, labels
        As resolved; ``kind`` is the interpolation actually used (``"step"`` for bool/int/enum channels).
    times : ndarray (n_keys,)
        Read-only key times.
    values : ndarray (n_keys, *value_shape)
        Read-only key values as given (bool / int64 / str arrays for those types; quaternions as given,
        not yet normalized).
    spline : animkit.splines.Spline
        The curve: a :class:`animkit.splines.PiecewiseCubic` (float and stepped types, values as float codes),
        an :class:`animkit.splines.EasedSpline` (kind ``"eased"``) or a :class:`animkit.splines.QuaternionSpline`.
    value_shape : tuple
        Trailing shape of one value (``(4,)`` for quaternions, ``()`` for enums).

    Raises
    ------
    InvalidInputError
        Bad path, kind, value type, key times (0 keys, unsorted/duplicate naming the index, NaN), values
        (NaN, shape not matching the times, both shapes named) or enum value not in ``labels``.
    """

    __slots__ = (
        "_frozen",
        "codes",
        "extrapolate",
        "kind",
        "labels",
        "options",
        "path",
        "spline",
        "times",
        "value_shape",
        "value_type",
        "values",
    )

    path: str
    times: NDArray[np.float64]
    values: NDArray[Any]
    codes: NDArray[np.float64]
    kind: str
    value_type: str
    extrapolate: str
    labels: tuple[str, ...] | None
    options: dict[str, Any]
    spline: Spline
    value_shape: tuple[int, ...]

    def __init__(
        self,
        path: str,
        times: ArrayLike,
        values: ArrayLike,
        kind: str = "linear",
        *,
        value_type: str | None = None,
        extrapolate: str | None = None,
        labels: Any = None,
        **options: Any,
    ) -> None:
        if not isinstance(path, str) or not _PATH_RE.match(path):
            raise InvalidInputError(f"path must be a non-empty '/'-separated name without whitespace, got {path!r}")
        if not isinstance(kind, str):
            raise InvalidInputError(f"kind of channel {path!r} must be a string, got {type(kind).__name__}")
        if extrapolate is not None and extrapolate not in EXTRAPOLATION_MODES:
            raise InvalidInputError(
                f"extrapolate of channel {path!r} must be one of {list(EXTRAPOLATION_MODES)}, got {extrapolate!r}"
            )
        t = np.array(check_key_times(times), dtype=np.float64)  # own copy: it is frozen below
        raw = np.asarray(values)
        if raw.ndim == 0 or raw.shape[0] != t.size:
            raise InvalidInputError(
                f"values must have shape (n_keys, ...) with n_keys = len(times) = {t.size}; times has shape "
                f"{t.shape}, values has shape {raw.shape}"
            )
        vt = value_type if value_type is not None else _infer_value_type(path, raw, kind)
        if vt not in VALUE_TYPES:
            raise InvalidInputError(f"value_type must be one of {list(VALUE_TYPES)}, got {vt!r}")
        lab: tuple[str, ...] | None = None
        # own copies of array options (they are frozen below; the caller's arrays stay writeable)
        opts = {k: (np.array(v) if isinstance(v, np.ndarray) else v) for k, v in options.items()}
        if vt == "quat":
            if kind not in QUAT_KINDS:
                raise InvalidInputError(
                    f"kind {kind!r} cannot interpolate quaternion channel {path!r}; use one of {list(QUAT_KINDS)}"
                )
            if opts:
                raise InvalidInputError(f"quaternion channel {path!r} takes no spline options, got {sorted(opts)}")
            vals = validate_values("values", raw, t.size)
            spline: Spline = make_rotation(QUAT_KINDS[kind], t, vals, extrapolate=extrapolate or "hold")
            res_kind = kind
            codes = vals
        elif vt in ("bool", "int", "enum"):
            res_kind = "step"
            opts = {}
            if vt == "enum":
                strs = np.array(raw, dtype=str)
                if strs.ndim != 1:
                    raise InvalidInputError(f"enum values must be one string per key, got shape {strs.shape}")
                lab = tuple(str(x) for x in (labels if labels is not None else sorted(set(strs.tolist()))))
                index = {name: i for i, name in enumerate(lab)}
                missing = [i for i, s in enumerate(strs.tolist()) if s not in index]
                if missing:
                    i = missing[0]
                    raise InvalidInputError(f"values[{i}]={str(strs[i])!r} is not one of the labels {list(lab)}")
                codes = np.array([index[s] for s in strs.tolist()], dtype=float)
                vals = strs
            else:
                fv = validate_values("values", raw, t.size)
                if vt == "bool":
                    bad = (fv != 0) & (fv != 1)
                    if bad.any():
                        i = int(np.argmax(bad.reshape(len(t), -1).any(axis=1)))
                        raise InvalidInputError(f"values[{i}] must be booleans (0/1) for a bool channel")
                    vals = fv.astype(bool)
                else:
                    bad = fv != np.round(fv)
                    if bad.any():
                        i = int(np.argmax(bad.reshape(len(t), -1).any(axis=1)))
                        raise InvalidInputError(f"values[{i}] must be integers for an int channel, got {raw[i]!r}")
                    vals = fv.astype(np.int64)
                codes = fv
            spline = _make_float("step", t, codes, extrapolate, {})
        else:
            vals = validate_values("values", raw, t.size)
            spline = _make_float(kind, t, vals, extrapolate, opts)
            res_kind = kind
            codes = vals
        for arr in (t, vals, codes):
            if isinstance(arr, np.ndarray):
                arr.flags.writeable = False
        for v in opts.values():
            if isinstance(v, np.ndarray):
                v.flags.writeable = False
        setter = object.__setattr__
        setter(self, "path", path)
        setter(self, "times", t)
        setter(self, "values", vals)
        setter(self, "codes", codes)
        setter(self, "kind", res_kind)
        setter(self, "value_type", vt)
        setter(self, "extrapolate", str(getattr(spline, "extrapolate", extrapolate or "hold")))
        setter(self, "labels", lab)
        setter(self, "options", opts)
        setter(self, "spline", spline)
        setter(self, "value_shape", (4,) if vt == "quat" else tuple(np.shape(vals)[1:]))
        setter(self, "_frozen", True)

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError("Channel is immutable; build a new one")

    def __reduce__(self) -> tuple[Any, ...]:
        # pickle (multiprocessing) rebuilds from the keys, like the JSON file does
        return (_rebuild_channel, (self.path, self.times, self.values, self.kind, self.value_type,
                                   self.extrapolate, self.labels, dict(self.options)))

    def __repr__(self) -> str:
        return (f"Channel({self.path!r}, {self.value_type}, kind={self.kind!r}, n_keys={self.n_keys}, "
                f"range=[{self.times[0]:g}, {self.times[-1]:g}], extrapolate={self.extrapolate!r})")

    @property
    def n_keys(self) -> int:
        return int(self.times.size)

    @property
    def width(self) -> int:
        """Number of floats one value takes in a packed sample."""
        return int(np.prod(self.value_shape, dtype=np.int64))

    @property
    def start(self) -> float:
        return float(self.times[0])

    @property
    def end(self) -> float:
        return float(self.times[-1])

    def sample(self, t: ArrayLike, *, backend: str | None = None) -> NDArray[Any]:
        """Evaluate this channel alone at times ``t`` (shape ``S``); returns ``S + value_shape``.

        Floats and quaternions come back as float64; bool, int and enum channels as bool, int64 and str arrays.
        ``backend`` is passed to the spline (see :mod:`animkit.backend`).
        """
        raw = self.spline(t, backend=backend)
        return self.decode(raw)

    def decode(self, raw: NDArray[np.floating[Any]]) -> NDArray[Any]:
        """Turn float codes (as in a packed sample) into this channel's value type."""
        if self.value_type == "bool":
            return np.asarray(raw) > 0.5
        if self.value_type == "int":
            result: NDArray[Any] = np.rint(raw).astype(np.int64)
            return result
        if self.value_type == "enum":
            assert self.labels is not None
            idx = np.clip(np.rint(raw).astype(np.int64), 0, len(self.labels) - 1)
            labelled: NDArray[Any] = np.asarray(self.labels)[idx]
            return labelled
        return raw

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description (see ``docs/animation.md`` for the schema)."""
        d: dict[str, Any] = {
            "path": self.path,
            "type": self.value_type,
            "kind": self.kind,
            "extrapolate": self.extrapolate,
            "times": self.times.tolist(),
            "values": self.values.tolist(),
        }
        if self.labels is not None:
            d["labels"] = list(self.labels)
        if self.options:
            d["options"] = _as_jsonable(self.options)
        return d

    def with_keys(self, times: ArrayLike, values: ArrayLike) -> Channel:
        """A new channel with the same path, type, kind and options but other keys."""
        return Channel(self.path, times, values, self.kind, value_type=self.value_type,
                       extrapolate=self.extrapolate, labels=self.labels, **dict(self.options))


def _rebuild_channel(path: str, times: Any, values: Any, kind: str, value_type: str, extrapolate: str,
                     labels: Any, options: dict[str, Any]) -> Channel:
    return Channel(path, times, values, kind, value_type=value_type, extrapolate=extrapolate, labels=labels,
                   **options)


def _make_float(kind: str, t: NDArray[Any], v: NDArray[Any], extrapolate: str | None,
                options: dict[str, Any]) -> Spline:
    return make(kind, t, v, extrapolate=extrapolate, **options)


def _is_quat_spline(s: Any) -> bool:
    return isinstance(s, QuaternionSpline)
