"""The piecewise-cubic curve class shared by every polynomial spline kind (a thin shell around :mod:`.ppoly`).

Interface contract (other areas -- keyframe channels and clips -- rely on exactly this)
--------------------------------------------------------------------------------------
Every piecewise-polynomial spline returned by :func:`animkit.splines.make` (all kinds; ``"bspline"`` is converted
to this form too, and ``"eased"`` is the one kind that is *not* polynomial, see :mod:`animkit.splines.easing`) is a
:class:`PiecewiseCubic` and exposes

``.knots``
    ``(n_keys,)`` float64, strictly increasing key times (seconds), read-only.
``.coeffs``
    ``(4, n_seg, *value_shape)`` float64, read-only, in the scipy ``PPoly`` convention: ``coeffs[m, i]`` multiplies
    ``(t - knots[i]) ** (3 - m)`` on ``knots[i] <= t <= knots[i + 1]``.  Step and linear kinds pad with zeros.
    ``n_seg = n_keys - 1``, except for a single key, which is stored as one zero-length segment holding the
    constant (``n_seg = 1``, ``knots`` has one entry).
``.value_shape``
    ``tuple`` of the trailing value shape (``()`` scalars, ``(3,)`` vectors, ``(4,)`` RGBA, ``(4, 4)`` matrices).
``.extrapolate``
    one of :data:`EXTRAPOLATION_MODES` = ``("hold", "linear", "cycle", "ping-pong")``.
``.kind``
    ``str``, the kind it was made as (``"piecewise"`` when built directly, ``"derivative"`` for a derivative).
``.recipe``
    the :class:`~animkit.splines.Recipe` it was made from by :func:`~animkit.splines.make`, or ``None``.
``s(t, nu=0, *, backend=None)``
    values (``nu=0``) or analytic time derivatives (``nu=1, 2, 3``) at times of any shape ``S``; returns
    ``S + value_shape``.  A time equal to a key returns that key's value (a step curve returns the key it reaches).
    NaN/Inf query times raise :class:`~animkit.errors.InvalidInputError`.  ``backend`` chooses the evaluation
    kernel (:mod:`animkit.backend`; :data:`animkit.splines.ppoly.KERNEL`).
``s.derivative(nu=1)``
    a new :class:`PiecewiseCubic` (kind ``"derivative"``) whose values are the derivative.

``PiecewiseCubic(knots, coeffs, extrapolate="hold")`` may be constructed directly from coefficients.

Extrapolation outside ``[knots[0], knots[-1]]`` (:func:`animkit.splines.wrap_time`)
    ``"hold"`` (default, as glTF): the end values; derivatives are zero outside.
    ``"linear"``: continue along the end tangent (the one-sided first derivative at the end key); ``nu=2`` is 0.
    ``"cycle"``: repeat with period ``knots[-1] - knots[0]``; a periodic spline (``natural`` with
    ``bc="periodic"``) is C2 across the seam.  ``"ping-pong"``: play forward, then backward (odd derivatives flip
    sign on backward passes).

Numbers: evaluation is :func:`animkit.splines.ppoly.evaluate` (local time per piece, float64).  A curve never
returns a non-finite value: coefficients that overflow float64, a piece whose values (or derivatives) would
overflow between its keys, and a linear continuation that overflows far outside the keys all raise
:class:`~animkit.errors.InvalidInputError`.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..backend import choose, requested
from ..errors import InvalidInputError
from ._extrapolation import EXTRAPOLATION_MODES, apply_extrapolation
from ._recipe import Recipe
from ._validate import check_mode, query_range, query_times, validate_times
from .ppoly import KERNEL, derivative_coeffs, evaluate, gather_table, horner

__all__ = ["EXTRAPOLATION_MODES", "PiecewiseCubic"]

F64 = NDArray[np.float64]

_FMAX = float(np.finfo(np.float64).max)


def _first_bad(a: F64) -> tuple[int, ...]:
    return tuple(int(i) for i in np.argwhere(~np.isfinite(a))[0])


def _cheap_bound_ok(knots: F64, cmax: float, cmin: float) -> bool:
    """Sufficient test that no piece (nor its derivatives up to the third) overflows between its keys: every
    coefficient ``|c| <= m`` and every span ``h <= hmax`` (at most the key span) bound each Horner stage by
    ``6 m (1 + hmax)^3``."""
    m = max(abs(cmax), abs(cmin))
    hmax = float(knots[-1] - knots[0])
    return m * 24.0 * (1.0 + hmax) ** 3 < _FMAX if hmax < 1e100 else False


def _check_range(knots: F64, c: F64, kind: str, nu: int) -> None:
    """Raise when a piece of ``c`` (4, n_seg, V) can overflow float64 between its keys (each Horner stage is at
    most ``B1 = |c0| h + |c1|``, ``B2 = B1 h + |c2|``, ``B3 = B2 h + |c3|``)."""
    if knots.size < 2:
        return
    h = np.diff(knots)[:, None]
    a = np.abs(c)
    with np.errstate(over="ignore", invalid="ignore"):
        b = ((a[0] * h + a[1]) * h + a[2]) * h + a[3]
        bad = ~np.isfinite(b * (1.0 + 1e-12))
    if bad.any():
        i = int(np.argmax(bad.any(axis=1)))
        what = "values" if nu == 0 else f"derivative of order {nu}"
        raise InvalidInputError(
            f"the {kind} spline's {what} overflow float64 between knots[{i}]={float(knots[i])!r} and "
            f"knots[{i + 1}]={float(knots[i + 1])!r} (a key span of {float(h[i, 0])!r} s): key values or slopes "
            "are too large for the key spacing; rescale the values or the times"
        )


class PiecewiseCubic:
    """An immutable piecewise-cubic curve in scipy ``PPoly`` convention, callable as ``s(t, nu=0)``.

    Parameters
    ----------
    knots : array_like, shape (n_keys,)
        Strictly increasing breakpoints (seconds).
    coeffs : array_like, shape (4, n_keys - 1, *value_shape)
        ``coeffs[m, i]`` multiplies ``(t - knots[i]) ** (3 - m)``.  For a single knot pass ``(4, 1, ...)``: the
        constant ``coeffs[3, 0]`` is used everywhere.
    extrapolate : {"hold", "linear", "cycle", "ping-pong"}
        Behaviour outside ``[knots[0], knots[-1]]`` (see the module docstring).
    end_value : array_like, optional
        Value returned at (and, when holding, after) the last knot: the last key, so a time equal to it returns
        that key exactly (and a step curve reaches it); default the last piece's end.
    kind : str
        Label kept in ``.kind``.
    recipe : Recipe, optional
        The keys and options it was made from (set by :func:`animkit.splines.make`; kept as ``.recipe``).

    Raises
    ------
    InvalidInputError
        Bad knots (as for key times), coefficients of the wrong shape or not finite, or pieces whose values
        overflow float64 between their keys.

    Notes
    -----
    Attributes ``knots``, ``coeffs``, ``value_shape``, ``extrapolate``, ``kind``, ``recipe``; see the module
    docstring for the contract.  Instances are immutable; :mod:`animkit.splines.editing` builds edited copies.
    """

    __slots__ = (
        "_c",
        "_cache",
        "_end",
        "_lin",
        "coeffs",
        "extrapolate",
        "kind",
        "knots",
        "recipe",
        "value_shape",
    )

    knots: F64
    coeffs: F64
    value_shape: tuple[int, ...]
    extrapolate: str
    kind: str
    recipe: Recipe | None
    _c: F64  # (4, n_seg, V) coefficients, value components flattened
    _end: F64 | None  # (V,) value at and after the last knot
    _lin: F64 | None  # (V, n_keys) key values of a polyline (np.interp)
    _cache: dict[Any, Any]

    def __init__(
        self,
        knots: ArrayLike,
        coeffs: ArrayLike,
        extrapolate: str = "hold",
        *,
        end_value: ArrayLike | None = None,
        kind: str = "piecewise",
        recipe: Recipe | None = None,
        _trusted: bool = False,
    ) -> None:
        if _trusted:  # fresh arrays from a constructor of this package: freeze without copying
            k = np.ascontiguousarray(knots, dtype=np.float64)
            c = np.ascontiguousarray(coeffs, dtype=np.float64)
        else:
            k = validate_times("knots", knots)
            c = np.array(coeffs, dtype=np.float64)
            n_seg = max(k.size - 1, 1)
            if c.ndim < 2 or c.shape[0] != 4 or c.shape[1] != n_seg:
                raise InvalidInputError(
                    f"coeffs must have shape (4, n_seg, *value_shape) with n_seg = {n_seg} for knots of shape "
                    f"{k.shape}; got coeffs of shape {c.shape}"
                )
            if not np.isfinite(c).all():
                raise InvalidInputError(f"coeffs must be finite; coeffs{list(_first_bad(c))}={c[_first_bad(c)]!r}")
            check_mode(extrapolate)
        # finite keys can still overflow float64 in the coefficients (|values| near 1e308, or huge slopes over
        # tiny key spacing), or in the values between keys: two reductions, the full checks only when they fail
        cmax, cmin = (float(c.max()), float(c.min())) if c.size else (0.0, 0.0)
        if not (np.isfinite(cmax) and np.isfinite(cmin)):
            raise InvalidInputError(
                f"the {kind} spline's coefficients overflow float64 (coeffs{list(_first_bad(c))}={c[_first_bad(c)]!r}): "
                "key values or slopes are too large for the key spacing; rescale the values or the times"
            )
        V = int(np.prod(c.shape[2:], dtype=np.int64))
        c3 = c.reshape(4, c.shape[1], V)
        safe = _cheap_bound_ok(k, cmax, cmin)
        if not safe:
            _check_range(k, c3, kind, 0)
        k.setflags(write=False)
        c.setflags(write=False)
        setter = object.__setattr__
        setter(self, "knots", k)
        setter(self, "coeffs", c)
        setter(self, "value_shape", tuple(c.shape[2:]))
        setter(self, "extrapolate", extrapolate)
        setter(self, "kind", kind)
        setter(self, "recipe", recipe)
        setter(self, "_c", np.ascontiguousarray(c3))
        if end_value is None:
            end = None
        else:
            e = np.array(end_value, dtype=np.float64)
            if e.shape != self.value_shape:
                raise InvalidInputError(f"end_value must have the value shape {self.value_shape}, got shape {e.shape}")
            end = e.reshape(V)
        setter(self, "_end", end)
        # polylines evaluate through numpy's compiled interp (same arithmetic: slope * (t - t_i) + f_i)
        lin = None
        if kind == "linear" and k.size > 1 and V <= 16 and not c3[:2].any():
            last = c3[2, -1] * (k[-1] - k[-2]) + c3[3, -1] if end is None else end
            lin = np.ascontiguousarray(np.concatenate([c3[3], last[None]]).T)  # (V, n_keys) key values
            lin.setflags(write=False)
        setter(self, "_lin", lin)
        # derived arrays per derivative order: coefficients (nu >= 0) and gather tables (-1 - nu); "safe" says the
        # cheap bound already covers every derivative
        setter(self, "_cache", {0: self._c, "safe": safe})

    # ---- properties -------------------------------------------------------------------------------------------
    @property
    def n_keys(self) -> int:
        return int(self.knots.size)

    @property
    def domain(self) -> tuple[float, float]:
        """``(knots[0], knots[-1])``."""
        return float(self.knots[0]), float(self.knots[-1])

    @property
    def keys(self) -> tuple[F64, F64]:
        """The (times, values) the spline was built from (for ``bspline``, the control points); without a recipe
        the knots and the curve's values there."""
        if self.recipe is not None:
            return self.recipe.times, self.recipe.values
        return self.knots, self(self.knots)

    def __repr__(self) -> str:
        return (
            f"<{type(self).__name__} kind={self.kind!r} n_keys={self.n_keys} value_shape={self.value_shape} "
            f"extrapolate={self.extrapolate!r} domain={self.domain}>"
        )

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError(f"{type(self).__name__} is immutable; build a new one (animkit.splines.editing)")

    def _table(self, nu: int) -> F64:
        key = -1 - nu  # cache slot of the gather table of derivative nu
        got = self._cache.get(key)
        if got is None:
            got = gather_table(self.knots, self._coef(nu))
            self._cache[key] = got
        return got

    def _coef(self, nu: int) -> F64:
        got = self._cache.get(nu)
        if got is None:
            with np.errstate(over="ignore", invalid="ignore"):  # an overflow is reported by _check_range
                got = np.ascontiguousarray(derivative_coeffs(self._c, nu))
            if not self._cache["safe"]:
                _check_range(self.knots, got, self.kind, nu)
            self._cache[nu] = got
        return got

    # ---- evaluation -------------------------------------------------------------------------------------------
    def __call__(self, t: ArrayLike, nu: int = 0, *, backend: str | None = None) -> F64:
        """Evaluate at times ``t`` (any shape S, seconds); returns ``S + value_shape``.

        ``nu`` = 0 (values), 1, 2 or 3 (analytic time derivatives; derivatives of a step curve are 0).
        ``backend``: ``"numpy"``, ``"numba"``, ``"auto"`` or ``None`` (``$ANIMKIT_BACKEND``), see
        :mod:`animkit.backend`.
        """
        if nu not in (0, 1, 2, 3):
            raise InvalidInputError(f"nu must be 0, 1, 2 or 3, got {nu!r}")
        if backend is not None:
            requested(backend)
        if isinstance(t, (float, int)) and not isinstance(t, bool):
            out1 = self._eval_scalar(float(t), int(nu))
            if out1 is not None:
                return out1
        tq = query_times(t)
        shape = tq.shape
        if tq.size == 1:  # one time in an array: the scalar fast path (latency)
            x = float(tq.reshape(-1)[0])
            if np.isfinite(x):
                out1 = self._eval_scalar(x, int(nu))
                if out1 is not None:
                    return out1.reshape(shape + self.value_shape)
        out = self._eval_flat(tq.reshape(-1), int(nu), backend)
        return out.reshape(shape + self.value_shape)

    def _eval_scalar(self, x: float, nu: int) -> F64 | None:
        """Fast path for one Python float inside the range (latency); None means 'use the general path'."""
        k = self.knots
        if not (k[0] <= x <= k[-1]) or k.size == 1:
            return None
        if nu == 0 and self._end is not None and x == k[-1]:
            return self._end.reshape(self.value_shape).copy()
        c = self._coef(nu)
        i = int(k.searchsorted(x, "right")) - 1
        if i >= c.shape[1]:
            i = c.shape[1] - 1
        if c.shape[2] == 1:  # one component: Python floats (the same IEEE arithmetic, a fraction of the latency)
            return np.array(horner(c[:, i, 0].tolist(), x - float(k[i]))).reshape(self.value_shape)
        return horner(c[:, i], x - k[i]).reshape(self.value_shape)  # type: ignore[no-any-return]

    def _eval_flat(self, t: F64, nu: int, backend: str | None) -> F64:
        knots = self.knots
        t0 = knots[0]
        t1 = knots[-1]
        V = self._c.shape[2]
        if t.size == 0:
            return np.empty((0, V))
        lin = self._lin
        choice = choose(KERNEL, t.size * V, backend) if knots.size > 1 else "numpy"
        if choice == "numba" and V == 1:
            from .numba_kernels import eval_inside_scalar

            # one compiled pass (finite check fused, ~2x np.interp's rate) when all queries are inside, the
            # common case; polylines too (Horner on (0, 0, slope, value) is slope * s + value, exactly)
            end = float(self._end[0]) if (nu == 0 and self._end is not None) else None
            if end is None and lin is not None and nu == 0:
                end = float(lin[0, -1])
            out1, n_out = eval_inside_scalar(knots, self._coef(nu), t, end)
            if n_out == 0:
                return out1
        if lin is not None and nu == 0 and V == 1 and self.extrapolate == "hold":
            # polyline held at the ends is exactly np.interp; one summing pass rejects NaN/Inf
            if np.isfinite(np.add.reduce(t)) or np.isfinite(t).all():
                result: F64 = np.interp(t, knots, lin[0]).reshape(-1, 1)
                return result
        is_sorted = t.size > 64 and bool((t[1:] >= t[:-1]).all())  # (False whenever a NaN is present)
        lo, hi = query_range(t, is_sorted=is_sorted)
        c = self._coef(nu)
        if knots.size == 1:  # one key: a constant in every mode (its derivatives are 0)
            return np.broadcast_to(c[3, 0], (t.size, V)).copy()
        lines = lin if (lin is not None and nu == 0) else None

        def inside(w: F64) -> F64:
            # wrapped times are no longer sorted; unwrapped sorted ones are passed with the hint
            return evaluate(knots, c, w, lines=lines, table=lambda: self._table(nu),
                                  is_sorted=True if (is_sorted and w is t) else None, backend=choice)

        return apply_extrapolation(
            t, t0, t1, self.extrapolate, nu, lo, hi, inside, self._end_slopes,
            self._end if nu == 0 else None,
        )

    def _end_slopes(self) -> tuple[F64, F64]:
        c1 = self._coef(1)
        h = self.knots[-1] - self.knots[-2]
        return c1[3, 0].copy(), horner(c1[:, -1], h)

    def limits(self, nu: int = 0) -> tuple[F64, F64]:
        """One-sided limits at the interior knots: ``(left, right)``, each ``(n_keys - 2, *value_shape)``.

        ``left[j]`` is the piece ending at ``knots[j + 1]`` evaluated there, ``right[j]`` the piece starting there.
        Their difference is the jump of the ``nu``-th derivative (C0/C1/C2 checks).
        """
        c = self._coef(nu)
        h = np.diff(self.knots)[:-1, None]
        left = horner(c[:, :-1], h)
        right = c[3, 1:]
        shp = (left.shape[0], *self.value_shape)
        return left.reshape(shp), right.reshape(shp)

    def derivative(self, nu: int = 1) -> PiecewiseCubic:
        """A new spline whose values are the ``nu``-th time derivative (same knots and extrapolation mode).

        Under ``"hold"`` the derivative spline holds its own end values outside the range, which differs from
        ``s(t, nu=1)`` (zero outside); use ``s(t, nu)`` for derivatives of the extrapolated curve.
        """
        if nu not in (1, 2, 3):
            raise InvalidInputError(f"nu must be 1, 2 or 3, got {nu!r}")
        c = self._coef(nu).reshape((4, self._c.shape[1], *self.value_shape))
        return PiecewiseCubic(self.knots, c, self.extrapolate, kind="derivative", _trusted=True)

    def with_extrapolation(self, extrapolate: str) -> PiecewiseCubic:
        """The same curve with another extrapolation mode."""
        check_mode(extrapolate)
        end = None if self._end is None else self._end.reshape(self.value_shape)
        recipe = None if self.recipe is None else dataclasses.replace(self.recipe, extrapolate=extrapolate)
        return PiecewiseCubic(self.knots, self.coeffs, extrapolate, end_value=end, kind=self.kind, recipe=recipe,
                              _trusted=True)
