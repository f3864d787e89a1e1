"""B-splines: the lecture's Cox-de Boor construction, approximating its control points.

The lecture's basis is indexed by the *order* k = degree + 1::

    B_{i,1}(t) = 1 if t_i <= t < t_{i+1} else 0
    B_{i,k}(t) = (t - t_i) / (t_{i+k-1} - t_i) B_{i,k-1}(t) + (t_{i+k} - t) / (t_{i+k} - t_{i+1}) B_{i+1,k-1}(t)

and ``f(t) = sum_i a_i B_{i,k}(t)``.  :class:`BSpline` takes the *degree* (3 = cubic), like
``scipy.interpolate.BSpline``, and agrees with it to rounding.  It is evaluated with de Boor's triangular scheme
(the same recursion, done on the coefficients), which is O(degree^2) per query after an O(log n) interval search.

What a B-spline gives up: interpolation -- the curve does not pass through its interior control points (it does
through the first and last ones on a clamped knot vector).  It keeps C^(degree-1) continuity at simple knots and
locality (a control point moves at most degree + 1 pieces).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import InvalidInputError
from ._extrapolation import apply_extrapolation
from ._recipe import Recipe
from ._validate import check_backend, check_mode, query_range, validate_values
from .piecewise import PiecewiseCubic

__all__ = ["BSpline", "bspline_knots"]

F64 = NDArray[np.float64]


def bspline_knots(times: F64, n_ctrl: int, degree: int, knots: Any = "averaged") -> F64:
    """Clamped knot vector ``(n_ctrl + degree + 1,)`` on ``[times[0], times[-1]]`` for keys used as control points.

    ``"averaged"`` (default): interior knots are running means of ``degree`` consecutive key times (de Boor's
    averaging), so each control point sits near its key's time.  ``"uniform"``: evenly spaced interior knots
    (key times only give the span).  An array is used as given (validated by :class:`BSpline`).
    """
    if not isinstance(knots, str):
        return np.asarray(knots, dtype=np.float64)
    t0, t1 = float(times[0]), float(times[-1])
    n_inner = n_ctrl - degree - 1
    if knots == "uniform":
        inner = t0 + np.linspace(0.0, t1 - t0, n_inner + 2)[1:-1]
    elif knots == "averaged":
        if n_inner > 0:
            rel = times - t0  # average relative to t0: cumulative sums of 1.5e9 s timestamps would lose digits
            c = np.cumsum(np.concatenate([[0.0], rel]))
            if degree > 0:
                inner = t0 + (c[1 + degree : 1 + degree + n_inner] - c[1 : 1 + n_inner]) / degree
            else:
                inner = times[1 : 1 + n_inner]
            inner = np.clip(inner, t0, t1)
        else:
            inner = np.empty(0)
    else:
        raise InvalidInputError(f"knots must be 'averaged', 'uniform' or an array, got {knots!r}")
    return np.concatenate([np.full(degree + 1, t0), inner, np.full(degree + 1, t1)])


class BSpline:
    """B-spline curve ``f(t) = sum_i c_i B_{i,degree}(t)`` (Cox-de Boor), callable as ``f(t, nu=0)``.

    Parameters
    ----------
    knots : array_like, shape (n_ctrl + degree + 1,)
        Non-decreasing knot vector (seconds); no knot may repeat more than ``degree + 1`` times.
    control_points : array_like, shape (n_ctrl, *value_shape)
        Coefficients; ``n_ctrl >= degree + 1``.
    degree : int
        Polynomial degree (3 = cubic), i.e. the lecture's order k minus one.
    extrapolate : {"hold", "linear", "cycle", "ping-pong"}
        Outside the base interval ``[knots[degree], knots[n_ctrl]]``.  (scipy's default continues the end
        polynomials instead; inside the base interval the two agree.)

    Attributes
    ----------
    knots, control_points, degree, value_shape, extrapolate, domain
    """

    kind = "bspline"

    def __init__(self, knots: ArrayLike, control_points: ArrayLike, degree: int = 3, extrapolate: str = "hold") -> None:
        if not isinstance(degree, (int, np.integer)) or isinstance(degree, bool) or degree < 0:
            raise InvalidInputError(f"degree must be a non-negative integer, got {degree!r}")
        degree = int(degree)
        k = np.array(knots, dtype=np.float64)
        if k.ndim != 1:
            raise InvalidInputError(f"knots must be 1-D, got shape {k.shape}")
        if not np.isfinite(k).all():
            i = int(np.argmax(~np.isfinite(k)))
            raise InvalidInputError(f"knots must be finite; knots[{i}]={k[i]!r}")
        c = np.array(control_points, dtype=np.float64)
        if c.ndim == 0:
            raise InvalidInputError("control_points must have shape (n_ctrl, ...), got a scalar")
        n = c.shape[0]
        if n < degree + 1:
            raise InvalidInputError(
                f"a degree-{degree} B-spline needs at least degree + 1 = {degree + 1} control points, got {n} "
                f"(control_points shape {c.shape})"
            )
        if k.size != n + degree + 1:
            raise InvalidInputError(
                f"knots must have n_ctrl + degree + 1 = {n} + {degree} + 1 = {n + degree + 1} entries for "
                f"control_points of shape {c.shape}; got knots of shape {k.shape}"
            )
        dk = np.diff(k)
        if (dk < 0).any():
            i = int(np.argmax(dk < 0)) + 1
            raise InvalidInputError(f"knots must be non-decreasing; knots[{i}]={k[i]!r} after knots[{i - 1}]={k[i - 1]!r}")
        if k[n] <= k[degree]:
            raise InvalidInputError(
                f"the base interval [knots[{degree}], knots[{n}]] = [{k[degree]!r}, {k[n]!r}] is empty"
            )
        validate_values("control_points", c, n, times_name="control_points")
        check_mode(extrapolate)
        k.setflags(write=False)
        c.setflags(write=False)
        self.knots = k
        self.control_points = c
        self.degree = degree
        self.extrapolate = extrapolate
        self.value_shape: tuple[int, ...] = tuple(c.shape[1:])

    @property
    def domain(self) -> tuple[float, float]:
        return float(self.knots[self.degree]), float(self.knots[self.control_points.shape[0]])

    def __repr__(self) -> str:
        return (
            f"<BSpline degree={self.degree} n_ctrl={self.control_points.shape[0]} value_shape={self.value_shape} "
            f"domain={self.domain}>"
        )

    # ---- kernels ----------------------------------------------------------------------------------------------
    @staticmethod
    def _de_boor(knots: F64, c: F64, p: int, t: F64) -> F64:
        """Values at flat times ``t`` (inside the base interval) of coefficients ``c`` (n, V), degree p."""
        n = c.shape[0]
        i = np.searchsorted(knots, t, side="right") - 1
        np.clip(i, p, n - 1, out=i)
        # d[j] = c[i - p + j], j = 0..p
        d = [c[i - p + j] for j in range(p + 1)]
        tt = t[:, None]
        for r in range(1, p + 1):
            for j in range(p, r - 1, -1):
                lo = knots[i - p + j]
                hi = knots[i + 1 + j - r]
                den = hi - lo
                with np.errstate(invalid="ignore", divide="ignore"):
                    a = np.where(den > 0, (t - lo) / np.where(den > 0, den, 1.0), 0.0)[:, None]
                d[j] = d[j - 1] + a * (d[j] - d[j - 1])
        del tt
        return d[p]

    @staticmethod
    def _derivative_ctrl(knots: F64, c: F64, p: int) -> tuple[F64, F64, int]:
        den = (knots[p + 1 : p + c.shape[0]] - knots[1 : c.shape[0]])[:, None]
        with np.errstate(invalid="ignore", divide="ignore"):
            q = np.where(den > 0, p * np.diff(c, axis=0) / np.where(den > 0, den, 1.0), 0.0)
        return knots[1:-1], q, p - 1

    def _flat(self, t: F64, nu: int) -> F64:
        knots = self.knots
        c = self.control_points.reshape(self.control_points.shape[0], -1)
        p = self.degree
        for _ in range(nu):
            if p == 0:
                return np.zeros((t.size, c.shape[1]))
            knots, c, p = self._derivative_ctrl(knots, c, p)
        return self._de_boor(knots, c, p, t)

    def __call__(self, t: ArrayLike, nu: int = 0, *, backend: str | None = None) -> F64:
        """Evaluate at times of shape S; returns ``S + value_shape``; ``nu`` = derivative order (analytic).
        ``backend`` is validated (de Boor's scheme has no compiled kernel; ``make("bspline")`` curves do)."""
        if not isinstance(nu, (int, np.integer)) or nu < 0:
            raise InvalidInputError(f"nu must be a non-negative integer, got {nu!r}")
        check_backend(backend)
        tq = np.asarray(t, dtype=np.float64)
        flat = tq.reshape(-1)
        V = int(np.prod(self.value_shape, dtype=np.int64))
        if flat.size == 0:
            return np.empty(tq.shape + self.value_shape)
        lo, hi = query_range(flat)
        t0, t1 = self.domain

        def end_slopes() -> tuple[F64, F64]:
            ends = self._flat(np.array([t0, t1]), 1)
            return ends[0], ends[1]

        out = apply_extrapolation(flat, t0, t1, self.extrapolate, int(nu), lo, hi,
                                  lambda w: self._flat(w, int(nu)).reshape(w.size, V), end_slopes)
        return out.reshape(tq.shape + self.value_shape)

    def basis(self, t: ArrayLike) -> F64:
        """Basis functions ``B_{i,degree}(t)``: shape ``S + (n_ctrl,)`` (they sum to 1 inside the domain)."""
        tq = np.asarray(t, dtype=np.float64)
        n = self.control_points.shape[0]
        t0, t1 = self.domain
        w = np.clip(tq.reshape(-1), t0, t1)
        return self._de_boor(self.knots, np.eye(n), self.degree, w).reshape((*tq.shape, n))

    def derivative(self, nu: int = 1) -> BSpline:
        """The derivative as a new :class:`BSpline` (degree - nu)."""
        knots, c, p = self.knots, self.control_points.reshape(self.control_points.shape[0], -1), self.degree
        for _ in range(nu):
            if p == 0:
                raise InvalidInputError("cannot differentiate a degree-0 B-spline further")
            knots, c, p = self._derivative_ctrl(knots, c, p)
        return BSpline(knots, c.reshape((c.shape[0], *self.value_shape)), p, self.extrapolate)

    def to_piecewise(self, *, kind: str = "bspline", recipe: Recipe | None = None) -> PiecewiseCubic:
        """The same curve as a :class:`PiecewiseCubic` on the distinct knots of the base interval (degree <= 3)."""
        if self.degree > 3:
            raise InvalidInputError(f"to_piecewise supports degree <= 3, got degree {self.degree}")
        n = self.control_points.shape[0]
        brk = np.unique(self.knots[self.degree : n + 1])
        left = brk[:-1]
        V = int(np.prod(self.value_shape, dtype=np.int64))
        coeffs = np.zeros((4, left.size, V))
        fact = 1.0
        for m in range(self.degree + 1):
            if m > 0:
                fact *= m
            coeffs[3 - m] = self._flat(left, m) / fact
        coeffs = coeffs.reshape((4, left.size, *self.value_shape))
        return PiecewiseCubic(brk, coeffs, self.extrapolate, kind=kind, recipe=recipe, _trusted=True)


def naive_cox_de_boor(knots: F64, i: int, k: int, t: float) -> float:
    """The lecture's recursion B_{i,k}(t) with k the order, literally (slow; a reference for tests/teaching)."""
    if k == 1:
        return 1.0 if knots[i] <= t < knots[i + 1] else 0.0
    a = 0.0
    den = knots[i + k - 1] - knots[i]
    if den > 0:
        a = (t - knots[i]) / den * naive_cox_de_boor(knots, i, k - 1, t)
    b = 0.0
    den = knots[i + k] - knots[i + 1]
    if den > 0:
        b = (knots[i + k] - t) / den * naive_cox_de_boor(knots, i + 1, k - 1, t)
    return a + b
