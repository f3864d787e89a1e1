"""Penner easing curves, usable per segment: ``make("linear", times, values, easing=["sine-in-out", ...])``
(equivalently ``make("eased", ...)``).

Segment ``i`` goes ``f(t) = f_i + (f_{i+1} - f_i) * E_i(x)`` with ``x = (t - t_i) / (t_{i+1} - t_i)``, where
``E_i`` is the segment's easing, named ``"<family>-<in|out|in-out>"`` with family one of sine, quad, cubic, quart,
quint, expo, circ, back, bounce, elastic, or ``"linear"`` / ``"constant"``.  Each family is coded once as its "in"
curve with analytic first and second derivatives; ``out(x) = 1 - in(1 - x)`` and ``in-out`` joins ``in(2x)/2`` and
``1 - in(2 - 2x)/2``, the construction Penner and Blender use (back in-out scales the overshoot by 1.525, as they do).

Parameters follow Blender's F-curve defaults: ``back=1.70158`` (overshoot), ``amplitude=0.8`` and ``period=4.1``
(in frames, with the segment's length in frames = seconds * ``fps``, default 24) for elastic.  Blender compares the
amplitude with the absolute value change of the segment; animkit compares it with 1 (the normalized change), so
every component of a vector eases alike -- identical to Blender for a unit change.  Blender's elastic blend near the
end (``USE_ELASTIC_BLEND``) is reproduced.  Elastic in-out uses the generic join (Blender's own in-out differs
slightly).  ``expo`` is rescaled to ``(2^(10(x-1)) - 2^-10) / (1 - 2^-10)`` so it is continuous (Penner's and Blender's
original jump by about 0.001 at the start of "in").  ``circ`` has an
infinite slope at its vertical end: the derivative there is returned as +-inf (never NaN).

An :class:`EasedSpline` is not polynomial, so it has no ``coeffs``; it has the rest of the spline interface
(``knots``, ``value_shape``, ``extrapolate``, ``kind == "eased"``, ``recipe``, ``s(t, nu)``, ``derivative()``, which
is an :class:`EasedSpline` of higher ``order``) and is edited by :mod:`animkit.splines.editing` like the others.
Key values whose differences overflow float64 are an error when the spline is made, and a value or derivative that
would overflow (a derivative of order 2 over a key span of 1e-300 s) raises instead of returning ``inf``; the one
infinity returned is ``circ``'s true vertical slope.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import InvalidInputError
from ._extrapolation import apply_extrapolation
from ._recipe import Recipe
from ._validate import check_backend, check_mode, query_range, query_times

__all__ = ["EASINGS", "FAMILIES", "EasedSpline", "ease"]

F64 = NDArray[np.float64]

FAMILIES = ("sine", "quad", "cubic", "quart", "quint", "expo", "circ", "back", "bounce", "elastic")
EASINGS: tuple[str, ...] = ("linear", "constant", *(f"{f}-{m}" for f in FAMILIES for m in ("in", "out", "in-out")))

_LN2_10 = 10.0 * np.log(2.0)


def _power(p: int) -> Callable[..., tuple[F64, F64, F64]]:
    def f(x: F64, **_: Any) -> tuple[F64, F64, F64]:
        return x**p, p * x ** (p - 1), p * (p - 1) * x ** max(p - 2, 0) if p >= 2 else np.zeros_like(x)

    return f


def _sine(x: F64, **_: Any) -> tuple[F64, F64, F64]:
    a = 0.5 * np.pi
    return 1.0 - np.cos(a * x), a * np.sin(a * x), a * a * np.cos(a * x)


_EXPO0 = 2.0**-10


def _expo(x: F64, **_: Any) -> tuple[F64, F64, F64]:
    # Penner's 2^(10(x-1)) jumps by 2^-10 at x=0; rescaled so E(0)=0 and E(1)=1 exactly (continuous)
    k = 1.0 / (1.0 - _EXPO0)
    e = np.exp2(10.0 * (x - 1.0)) * k
    return np.where(x == 0.0, 0.0, e - _EXPO0 * k), _LN2_10 * e, _LN2_10**2 * e


def _circ(x: F64, **_: Any) -> tuple[F64, F64, F64]:
    r = np.maximum(1.0 - x * x, 0.0)
    q = np.sqrt(r)
    with np.errstate(divide="ignore", invalid="ignore"):
        d1 = np.where(r > 0, x / np.where(r > 0, q, 1.0), np.inf)
        d2 = np.where(r > 0, 1.0 / np.where(r > 0, r * q, 1.0), np.inf)
    return 1.0 - q, d1, d2


def _back(x: F64, *, back: float = 1.70158, **_: Any) -> tuple[F64, F64, F64]:
    s = back
    return (s + 1) * x**3 - s * x**2, 3 * (s + 1) * x**2 - 2 * s * x, 6 * (s + 1) * x - 2 * s


def _bounce_out(x: F64) -> tuple[F64, F64, F64]:
    k = 7.5625
    c = np.select([x < 1 / 2.75, x < 2 / 2.75, x < 2.5 / 2.75], [0.0, 1.5 / 2.75, 2.25 / 2.75], 2.625 / 2.75)
    d = np.select([x < 1 / 2.75, x < 2 / 2.75, x < 2.5 / 2.75], [0.0, 0.75, 0.9375], 0.984375)
    u = x - c
    return k * u * u + d, 2 * k * u, np.full_like(x, 2 * k)


def _bounce(x: F64, **_: Any) -> tuple[F64, F64, F64]:
    f, d1, d2 = _bounce_out(1.0 - x)
    return 1.0 - f, d1, -d2


def _elastic(
    x: F64, *, amplitude: float = 0.8, period: float = 4.1, frames: F64 | float = 24.0, **_: Any
) -> tuple[F64, F64, F64]:
    """Blender's BLI_easing_elastic_ease_in for a unit change over ``frames`` frames (period in frames).

    Blender returns 0 at x == 0 exactly, leaving a jump of about 2^-10 just after it; animkit removes that offset
    with a linear fade ``(1 - x) * E_raw(0)``, so the curve is continuous and still ends at exactly 1.
    """
    D = np.broadcast_to(np.asarray(frames, dtype=np.float64), x.shape)
    p = np.full_like(x, period) if period else D * 0.3  # Blender: period 0 means 0.3 of the duration
    a = amplitude
    w = 2.0 * np.pi / p
    wd = w * D
    small = (not a) or a < 1.0
    if small:
        s = p / 4.0
        A = 1.0
        f0 = a if a else 0.0
    else:
        s = p / (2 * np.pi) * np.arcsin(1.0 / a)
        A = a
        f0 = 1.0

    def raw(u: F64) -> tuple[F64, F64, F64]:
        if small:  # Blender's elastic_blend: f goes from f0 to 1 over the last |s| frames
            T = np.abs(s)
            ud = np.abs(u * D)
            blend = ud < T
            l = np.where(blend, ud / T, 0.0)
            f = np.where(blend, f0 * l + (1.0 - l), f0)
            df = np.where(blend, -(f0 - 1.0) * D / T, 0.0)  # d l / d u = -D / T for u <= 0
        else:
            f = np.ones_like(u)
            df = np.zeros_like(u)
        e = np.exp2(10.0 * u)
        th = w * (u * D - s)
        sn, cs = np.sin(th), np.cos(th)
        g = f * e * sn
        g1 = df * e * sn + f * e * (_LN2_10 * sn + wd * cs)
        g2 = 2 * df * e * (_LN2_10 * sn + wd * cs) + f * e * (_LN2_10**2 * sn + 2 * _LN2_10 * wd * cs - wd * wd * sn)
        return -A * g, -A * g1, -A * g2

    v, d1, d2 = raw(x - 1.0)
    v0 = raw(np.full_like(x, -1.0))[0]
    val = np.where(x == 1.0, 1.0, v - (1.0 - x) * v0)
    return val, d1 + v0, d2


_IN: dict[str, Callable[..., tuple[F64, F64, F64]]] = {
    "sine": _sine,
    "quad": _power(2),
    "cubic": _power(3),
    "quart": _power(4),
    "quint": _power(5),
    "expo": _expo,
    "circ": _circ,
    "back": _back,
    "bounce": _bounce,
    "elastic": _elastic,
}


def ease(name: str, x: ArrayLike, nu: int = 0, **params: Any) -> F64:
    """Normalized easing ``E(x)`` (``nu=0``) or its derivatives ``d^nu E / dx^nu`` for ``x`` in [0, 1].

    ``params``: ``back``, ``amplitude``, ``period``, ``frames`` (segment length in frames, for elastic).
    """
    xs = np.asarray(x, dtype=np.float64)
    if name == "linear":
        return [xs.copy(), np.ones_like(xs), np.zeros_like(xs)][nu]
    if name == "constant":
        return np.zeros_like(xs)
    fam, _, mode = name.partition("-")
    f_in = _IN[fam]
    if mode == "in":
        return f_in(xs, **params)[nu]
    if mode == "out":
        r = f_in(1.0 - xs, **params)
        return [1.0 - r[0], r[1], -r[2]][nu]
    # in-out
    if fam == "back":
        params = {**params, "back": params.get("back", 1.70158) * 1.525}
    if fam == "elastic" and "frames" in params:
        params = {**params, "frames": np.asarray(params["frames"]) / 2.0}
    first = xs < 0.5
    a = f_in(np.where(first, 2 * xs, 0.0), **params)
    b = f_in(np.where(first, 0.0, 2.0 - 2 * xs), **params)
    if nu == 0:
        return np.where(first, 0.5 * a[0], 1.0 - 0.5 * b[0])
    if nu == 1:
        return np.where(first, a[1], b[1])
    return np.where(first, 2.0 * a[2], -2.0 * b[2])


def normalize_easing(o: dict[str, Any], n_seg: int) -> dict[str, Any]:
    """Validate the ``easing`` option and its parameters; returns the normalized options."""
    e = o.get("easing")
    if e is None:
        raise InvalidInputError(f"kind 'eased' needs easing= (a name or one per segment) from {EASINGS}")
    names = (e,) * n_seg if isinstance(e, str) else tuple(e)
    if len(names) != n_seg:
        raise InvalidInputError(f"easing must give one name per segment: {n_seg} segment(s), got {len(names)} names")
    for i, nm in enumerate(names):
        if nm not in EASINGS:
            raise InvalidInputError(f"easing[{i}]={nm!r} is not an easing; expected one of {EASINGS}")
    out: dict[str, Any] = {"easing": names}
    for key, default in (("back", 1.70158), ("amplitude", 0.8), ("period", 4.1), ("fps", 24.0)):
        val = float(o.get(key, default))
        if not np.isfinite(val) or (key in ("period", "fps") and val <= 0) or (key == "amplitude" and val < 0):
            raise InvalidInputError(f"{key} must be finite{' and positive' if key in ('period', 'fps') else ''}, "
                                    f"got {o.get(key)!r}")
        out[key] = val
    return out


class EasedSpline:
    """Per-segment eased interpolation between keys (see the module docstring).  Built by :func:`make`.

    Parameters
    ----------
    recipe : Recipe
        Validated keys and normalized options (``easing``, ``back``, ``amplitude``, ``period``, ``fps``).
    order : int
        Derivative order this curve gives (0 the values; :meth:`derivative` makes the others): ``s(t, nu)`` is
        the ``order + nu``-th time derivative of the eased curve (at most 2 in all).

    Raises
    ------
    InvalidInputError
        Key values whose differences overflow float64.
    """

    __slots__ = ("_code", "_fps", "_frozen", "_names", "_params", "_v", "easing", "extrapolate", "kind", "knots",
                 "order", "recipe", "value_shape")

    knots: F64
    value_shape: tuple[int, ...]
    extrapolate: str
    kind: str
    order: int
    recipe: Recipe
    easing: tuple[str, ...]
    _v: F64  # (n_keys, V) key values
    _code: NDArray[np.intp]  # easing index of each segment into _names
    _names: list[str]
    _params: dict[str, float]
    _fps: float

    def __init__(self, recipe: Recipe, order: int = 0) -> None:
        set_ = object.__setattr__
        set_(self, "recipe", recipe)
        set_(self, "order", int(order))
        set_(self, "kind", "eased" if order == 0 else "derivative")
        set_(self, "knots", recipe.times)
        set_(self, "value_shape", tuple(recipe.values.shape[1:]))
        set_(self, "extrapolate", check_mode(recipe.extrapolate))
        n = recipe.times.size
        V = int(np.prod(self.value_shape, dtype=np.int64))
        v = recipe.values.reshape(n, V)
        with np.errstate(over="ignore", invalid="ignore"):
            dv = np.diff(v, axis=0)
        if not np.isfinite(dv).all():
            i = int(np.argmax(~np.isfinite(dv).all(axis=1)))
            raise InvalidInputError(
                f"the eased spline's key differences overflow float64 (values[{i + 1}] - values[{i}] between "
                f"{v[i].tolist()} and {v[i + 1].tolist()}): rescale the values"
            )
        set_(self, "_v", v)
        set_(self, "easing", tuple(recipe.options["easing"]))
        set_(self, "_params", {k: recipe.options[k] for k in ("back", "amplitude", "period")})
        set_(self, "_fps", recipe.options["fps"])
        names = sorted(set(self.easing))
        set_(self, "_names", names)
        set_(self, "_code", np.array([names.index(nm) for nm in self.easing], dtype=np.intp))
        set_(self, "_frozen", True)

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError("EasedSpline is immutable; build a new one (animkit.splines.editing)")

    def __repr__(self) -> str:
        extra = f" order={self.order}" if self.order else ""
        return f"<EasedSpline n_keys={self.knots.size} value_shape={self.value_shape} easing={self.easing}{extra}>"

    @property
    def keys(self) -> tuple[F64, F64]:
        """The (times, values) the spline was built from."""
        return self.recipe.times, self.recipe.values

    def _pieces(self, seg: NDArray[np.intp], x: F64, nu: int) -> F64:
        """``nu``-th time derivative on segments ``seg`` at local fractions ``x``: (N, V)."""
        h = np.diff(self.knots)
        dv = self._v[seg + 1] - self._v[seg]
        E = np.empty(x.shape)
        code = self._code[seg]
        frames = h[seg] * self._fps
        for c, nm in enumerate(self._names):  # loop over distinct easings (few), not over queries
            m = code == c
            if m.any():
                E[m] = ease(nm, x[m], nu, frames=frames[m], **self._params)
        out: F64
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            if nu == 0:  # x == 0 / x == 1 return the keys exactly
                out = np.where((x == 1.0)[:, None], self._v[seg + 1], self._v[seg] + dv * E[:, None])
                out = np.where((x == 0.0)[:, None], self._v[seg], out)
            else:
                scale = h[seg] ** nu
                r = E / scale
                under = scale == 0.0  # h ** nu underflowed (key spans near 1e-300): divide step by step
                if under.any():
                    ru = E[under]
                    for _ in range(nu):
                        ru = ru / h[seg][under]
                    r[under] = ru
                out = np.where(dv == 0.0, 0.0, dv * r[:, None])
        # circ's vertical end is a true infinite slope (E = inf); anything else non-finite is an overflow
        bad = ~np.isfinite(out) & np.isfinite(E)[:, None]
        if bad.any():
            j = int(np.argmax(bad.any(axis=1)))
            i = int(seg[j])
            what = "values" if nu == 0 else f"derivative of order {nu}"
            raise InvalidInputError(
                f"the eased spline's {what} overflow float64 between knots[{i}]={float(self.knots[i])!r} and "
                f"knots[{i + 1}]={float(self.knots[i + 1])!r} (a key span of {float(h[i])!r} s): rescale the "
                "values or the times"
            )
        return out

    def _inside(self, w: F64, nu: int) -> F64:
        k = self.knots
        seg = np.clip(np.searchsorted(k, w, side="right") - 1, 0, k.size - 2)
        x = np.clip((w - k[seg]) / (k[seg + 1] - k[seg]), 0.0, 1.0)
        return self._pieces(seg, x, nu)

    def _end_slopes(self) -> tuple[F64, F64]:
        """First derivative of this curve (order + 1 of the eased curve) at both ends; zero beyond order 2."""
        n_seg = self.knots.size - 1
        if self.order + 1 > 2:
            z = np.zeros(self._v.shape[1])
            return z, z.copy()
        r = self._pieces(np.array([0, n_seg - 1]), np.array([0.0, 1.0]), self.order + 1)
        return r[0], r[1]

    def __call__(self, t: ArrayLike, nu: int = 0, *, backend: str | None = None) -> F64:
        """Values (``nu=0``) or analytic time derivatives (``order + nu <= 2``) at times of shape S:
        ``S + value_shape``.  ``backend`` is validated (there is no compiled kernel for easing)."""
        check_backend(backend)
        total = self.order + nu if isinstance(nu, (int, np.integer)) and not isinstance(nu, bool) else -1
        if nu not in (0, 1, 2) or total > 2:
            raise InvalidInputError(
                f"nu must be 0, 1 or 2 for an eased spline (order + nu <= 2, order {self.order}), got {nu!r}")
        tq = query_times(t)
        flat = tq.reshape(-1)
        V = self._v.shape[1]
        if flat.size == 0:
            return np.empty(tq.shape + self.value_shape)
        lo, hi = query_range(flat)
        if self.knots.size == 1:
            out = np.broadcast_to(self._v[0] if total == 0 else np.zeros(V), (flat.size, V)).copy()
        else:
            # this curve is f = (order-th derivative of the eased curve) and extrapolates as a curve of its own
            out = apply_extrapolation(
                flat, float(self.knots[0]), float(self.knots[-1]), self.extrapolate, int(nu), lo, hi,
                lambda w: self._inside(w, total), self._end_slopes,
            )
        return out.reshape(tq.shape + self.value_shape)

    def limits(self, nu: int = 0) -> tuple[F64, F64]:
        """One-sided limits at interior keys, as :meth:`PiecewiseCubic.limits`."""
        n_seg = self.knots.size - 1
        total = self.order + nu
        if n_seg < 2:
            empty = np.empty((0, *self.value_shape))
            return empty, empty.copy()
        left = self._pieces(np.arange(n_seg - 1), np.ones(n_seg - 1), total)
        right = self._pieces(np.arange(1, n_seg), np.zeros(n_seg - 1), total)
        shp = (n_seg - 1, *self.value_shape)
        return left.reshape(shp), right.reshape(shp)

    def derivative(self, nu: int = 1) -> EasedSpline:
        """The ``nu``-th time derivative as an :class:`EasedSpline` of ``order + nu`` (at most 2): the same keys
        and easings.  It extrapolates as a curve of its own, as :meth:`PiecewiseCubic.derivative` does (under
        ``"hold"`` it holds its own end values; an order-2 curve has no slope to continue, so ``"linear"`` holds
        it too)."""
        if nu not in (1, 2) or self.order + nu > 2:
            raise InvalidInputError(f"an eased spline has derivatives up to order 2; order {self.order} + nu={nu!r}")
        return EasedSpline(self.recipe, self.order + nu)

    def with_extrapolation(self, extrapolate: str) -> EasedSpline:
        """The same curve with another extrapolation mode."""
        return EasedSpline(dataclasses.replace(self.recipe, extrapolate=check_mode(extrapolate)), self.order)
