"""Key editing: ``insert_key``, ``move_key`` and ``delete_key`` return a new spline; the input is untouched.

An edit takes the :class:`~animkit.splines.Recipe` a spline was made from (``spline.recipe``, set by
:func:`animkit.splines.make`), edits its keys and per-key / per-segment options, and builds the kind again with the
same arithmetic, so for local kinds the untouched pieces come out bit-identical.  A spline built directly from
coefficients (``PiecewiseCubic(knots, coeffs)``, a ``derivative()``) has no recipe and cannot be edited.

>>> from animkit.splines import make, insert_key, move_key, delete_key
>>> s = make("catmull-rom", [0.0, 1.0, 2.0], [0.0, 1.0, 0.0])
>>> s2 = move_key(s, 1, value=2.0)          # only the pieces near key 1 change
>>> s3 = insert_key(s, 0.5)                  # on the curve: the value defaults to s(0.5)
>>> s4 = delete_key(s3, 1)
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ..errors import InvalidInputError
from ._recipe import Recipe
from ._registry import make, rebuild
from .easing import EasedSpline, normalize_easing
from .piecewise import PiecewiseCubic

__all__ = ["delete_key", "insert_key", "move_key"]

EditableSpline = PiecewiseCubic | EasedSpline

# options whose first axis runs over keys (edited along with the keys)
_PER_KEY = {"hermite": ("tangents", "in_tangents"), "bezier": ("tangents", "in_tangents"),
            "tcb": ("tension", "continuity", "bias")}


def _recipe_of(s: Any) -> Recipe:
    r = getattr(s, "recipe", None)
    order = int(getattr(s, "order", 0))  # an eased derivative keeps the recipe of the curve it differentiates
    if not isinstance(r, Recipe) or order != 0:
        raise InvalidInputError(
            "this spline was built from coefficients, not keys; key editing needs a spline made by make()"
        )
    return r


def _index(r: Recipe, index: int) -> int:
    n = r.times.size
    if not isinstance(index, (int, np.integer)) or isinstance(index, bool):
        raise InvalidInputError(f"index must be an integer, got {index!r}")
    i = int(index)
    if i < 0:
        i += n
    if not 0 <= i < n:
        raise InvalidInputError(f"index {index} is out of range for {n} keys")
    return i


def insert_key(spline: EditableSpline, time: float, value: ArrayLike | None = None, **options: Any) -> EditableSpline:
    """A new spline with a key inserted at ``time``.

    Parameters
    ----------
    spline : PiecewiseCubic or EasedSpline
        A spline made by :func:`~animkit.splines.make`.
    time : float
        Seconds; not equal to an existing key time.
    value : array_like, shape value_shape, optional
        Default: the curve's value there, so the curve's shape is kept where the kind allows it (an inserted
        Hermite / Bezier key also takes the curve's slope, which splits the cubic exactly).
    **options
        Per-key options of the new key: ``tangent=`` / ``in_tangent=`` (hermite, bezier), ``tension=``,
        ``continuity=``, ``bias=`` (tcb), ``easing=`` (eased: the easing of the new segment).

    Raises
    ------
    InvalidInputError
        A spline without a recipe, a duplicate time, a value of the wrong shape, an unknown option, or a
        chord-parametrized path (it has no key times).
    """
    r = _recipe_of(spline)
    if r.options.get("_param") == "chord":
        raise InvalidInputError("keys of a chord-parametrized path cannot be inserted by time; rebuild it")
    tm = float(time)
    if not np.isfinite(tm):
        raise InvalidInputError(f"time must be finite, got {time!r}")
    j = int(np.searchsorted(r.times, tm))
    vshape = r.values.shape[1:]
    if value is None:
        val = np.asarray(spline(tm), dtype=np.float64)
    else:
        val = np.array(value, dtype=np.float64)
        if val.shape != vshape:
            raise InvalidInputError(f"value must have the value shape {vshape}, got shape {val.shape}")
    times = np.insert(r.times, j, tm)
    values = np.insert(r.values, j, val, axis=0)
    o = dict(r.options)
    unknown = set(options) - {"tangent", "in_tangent", "tension", "continuity", "bias", "easing"}
    if unknown:
        raise InvalidInputError(f"unknown option(s) {sorted(unknown)} for insert_key")
    if r.kind in ("hermite", "bezier"):
        tan = options.get("tangent")
        tan = np.asarray(spline(tm, nu=1)) if tan is None else np.asarray(tan, dtype=np.float64)
        if tan.shape != vshape:
            raise InvalidInputError(f"tangent must have the value shape {vshape}, got shape {tan.shape}")
        tin = options.get("in_tangent")
        tin = tan if tin is None else np.asarray(tin, dtype=np.float64)
        o["tangents"] = np.insert(o["tangents"], j, tan, axis=0)
        if "in_tangents" in o or options.get("in_tangent") is not None:
            base = o.get("in_tangents", r.options["tangents"])
            o["in_tangents"] = np.insert(base, j, tin, axis=0)
    elif r.kind == "tcb":
        for name in ("tension", "continuity", "bias"):
            o[name] = np.insert(o[name], j, float(options.get(name, 0.0)))
    elif r.kind == "eased":
        names = list(o["easing"])
        seg = min(max(j - 1, 0), len(names) - 1) if names else 0
        new = options.get("easing", names[seg] if names else "linear")
        if times.size == 2 and len(names) == 1 and r.times.size == 1:
            names = [new]
        else:
            names.insert(seg + 1 if j > 0 else 0, new)
        o["easing"] = tuple(names)
        o.update(normalize_easing(o, max(times.size - 1, 1)))
    return rebuild(r, times, values, o)


def move_key(spline: EditableSpline, index: int, time: float | None = None,
             value: ArrayLike | None = None) -> EditableSpline:
    """A new spline with key ``index`` moved to ``time`` and/or given ``value``.

    The key may not pass a neighbour (the key times must stay strictly increasing).  A chord-parametrized path
    has no key times: move its values only.

    Raises
    ------
    InvalidInputError
        A spline without a recipe, an index out of range, a time that passes a neighbour, a value of the wrong
        shape.
    """
    r = _recipe_of(spline)
    i = _index(r, index)
    times = r.times.copy()
    values = r.values.copy()
    if time is not None:
        if r.options.get("_param") == "chord":
            raise InvalidInputError("a chord-parametrized path has no key times to move; move the value")
        times[i] = float(time)
    if value is not None:
        val = np.array(value, dtype=np.float64)
        if val.shape != values.shape[1:]:
            raise InvalidInputError(f"value must have the value shape {values.shape[1:]}, got shape {val.shape}")
        values[i] = val
    o = dict(r.options)
    if o.get("_param") == "chord":
        return make("catmull-rom", None, values, extrapolate=r.extrapolate, alpha=o["alpha"])
    return rebuild(r, times, values, o)


def delete_key(spline: EditableSpline, index: int) -> EditableSpline:
    """A new spline without key ``index`` (its per-key options go with it; an eased spline loses the easing of
    the segment the key started, or of the last segment for the last key).

    Raises
    ------
    InvalidInputError
        A spline without a recipe, an index out of range, or deleting the only key.
    """
    r = _recipe_of(spline)
    i = _index(r, index)
    n = r.times.size
    if n == 1:
        raise InvalidInputError("cannot delete the only key: a spline needs at least 1 key")
    times = np.delete(r.times, i)
    values = np.delete(r.values, i, axis=0)
    o = dict(r.options)
    for name in _PER_KEY.get(r.kind, ()):
        if name in o:
            o[name] = np.delete(o[name], i, axis=0)
    if r.kind == "eased":
        names = list(o["easing"])
        del names[min(i, len(names) - 1)]
        o["easing"] = tuple(names) if names else ("linear",)
        o.update(normalize_easing(o, max(n - 2, 1)))
    if o.get("_param") == "chord":
        return make("catmull-rom", None, values, extrapolate=r.extrapolate, alpha=o["alpha"])
    return rebuild(r, times, values, o)
