"""``make(kind, times, values, **options)``: validation, the kind registry, and building from a recipe.

:func:`make` validates its arguments into a :class:`~animkit.splines.Recipe` (kind, keys, per-key / per-segment
options) and :func:`build` turns a recipe into a curve: each kind only computes coefficients (its module's
``*_coeffs`` / ``*_tangents`` functions) and hands them to :class:`~animkit.splines.PiecewiseCubic`, which
evaluates them with the one evaluator of :mod:`animkit.splines.ppoly` (``"eased"`` is the one kind that is not
polynomial).  Key editing (:mod:`animkit.splines.editing`) edits a recipe and calls :func:`build` again, so for local
kinds the untouched pieces come out bit-identical.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Literal, overload

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import InvalidInputError
from ._recipe import Recipe
from ._validate import check_mode, validate_times, validate_values
from .bspline import BSpline, bspline_knots
from .easing import EasedSpline, normalize_easing
from .hermite import (
    catmull_rom_alpha,
    catmull_rom_tangents,
    chord_times,
    hermite_coeffs,
    hermite_from_bezier,
    monotone_tangents,
    tcb_tangents,
)
from .linear import linear_coeffs, step_coeffs
from .natural import natural_coeffs
from .piecewise import PiecewiseCubic

__all__ = ["KINDS", "PolynomialKind", "build", "make", "make_recipe"]

F64 = NDArray[np.float64]

KINDS: tuple[str, ...] = (
    "step",
    "linear",
    "natural",
    "hermite",
    "bezier",
    "catmull-rom",
    "centripetal",
    "chordal",
    "monotone",
    "tcb",
    "bspline",
    "eased",
)

# the kinds (and aliases) that make() returns as a PiecewiseCubic ("linear" only without easing=)
PolynomialKind = Literal["step", "linear", "natural", "hermite", "bezier", "catmull-rom", "centripetal", "chordal",
                         "monotone", "tcb", "bspline", "catmullrom", "catmull_rom", "cubic", "pchip",
                         "kochanek-bartels", "b-spline", "constant"]

_ALIASES = {"catmullrom": "catmull-rom", "catmull_rom": "catmull-rom", "cubic": "natural", "pchip": "monotone",
            "kochanek-bartels": "tcb", "b-spline": "bspline", "constant": "step"}

_ALLOWED = {
    "step": set(),
    "linear": set(),
    "natural": {"bc", "end_slopes"},
    "hermite": {"tangents", "in_tangents"},
    "bezier": {"controls", "tangents", "in_tangents"},
    "catmull-rom": {"alpha"},
    "centripetal": set(),
    "chordal": set(),
    "monotone": {"method"},
    "tcb": {"tension", "continuity", "bias"},
    "bspline": {"knots", "degree"},
    "eased": {"easing", "back", "amplitude", "period", "fps"},
}


def _same_shape(name: str, arr: ArrayLike, values: F64) -> F64:
    a = np.array(arr, dtype=np.float64)
    if a.shape != values.shape:
        raise InvalidInputError(f"{name} must have the shape of values {values.shape}, got shape {a.shape}")
    if not np.isfinite(a).all():
        idx = tuple(int(i) for i in np.argwhere(~np.isfinite(a))[0])
        raise InvalidInputError(f"{name} must be finite; {name}{list(idx)}={a[idx]!r}")
    return a


def _per_key_scalar(name: str, arr: ArrayLike, n: int) -> F64:
    a = np.array(arr, dtype=np.float64)
    if a.ndim == 0:
        a = np.full(n, float(a))
    if a.shape != (n,):
        raise InvalidInputError(f"{name} must be a scalar or have shape (n_keys,) = ({n},), got shape {a.shape}")
    if not np.isfinite(a).all():
        raise InvalidInputError(f"{name} must be finite, got {a.tolist()}")
    return a


@overload
def make(kind: Literal["eased"], times: ArrayLike | None, values: ArrayLike, *, extrapolate: str | None = None,
         **options: Any) -> EasedSpline: ...


@overload
def make(kind: Literal["linear"], times: ArrayLike | None, values: ArrayLike, *, extrapolate: str | None = None,
         easing: str | Sequence[str], **options: Any) -> EasedSpline: ...


@overload
def make(kind: PolynomialKind, times: ArrayLike | None, values: ArrayLike, *, extrapolate: str | None = None,
         easing: None = None, **options: Any) -> PiecewiseCubic: ...


@overload
def make(kind: str, times: ArrayLike | None, values: ArrayLike, *, extrapolate: str | None = None,
         **options: Any) -> PiecewiseCubic | EasedSpline: ...


def make(kind: str, times: ArrayLike | None, values: ArrayLike, *, extrapolate: str | None = None,
         **options: Any) -> PiecewiseCubic | EasedSpline:
    """Build an immutable spline through (or, for ``"bspline"``, near) keyframes.

    Parameters
    ----------
    kind : str
        ``"step"``, ``"linear"``, ``"natural"``, ``"hermite"``, ``"bezier"``, ``"catmull-rom"``,
        ``"centripetal"``, ``"chordal"``, ``"monotone"``, ``"tcb"``, ``"bspline"`` or ``"eased"`` (see below).
    times : array_like, shape (n_keys,)
        Strictly increasing key times in seconds (no two closer than 1e-9 of the span).  May be ``None`` for
        ``"centripetal"``/``"chordal"`` (and ``"catmull-rom"`` with ``alpha``): the parameter is then the
        accumulated chord length ** alpha.
    values : array_like, shape (n_keys, *value_shape)
        Key values of any trailing shape (scalars, vec3, RGBA, 4x4 matrices...).
    extrapolate : {"hold", "linear", "cycle", "ping-pong"}, optional
        Outside the key range; default ``"hold"`` (``"cycle"`` for ``bc="periodic"``).
    **options
        Per kind:

        - ``natural``: ``bc`` = ``"natural"`` (default, f''=0), ``"clamped"`` (``end_slopes=(d0, d1)``, default
          zero), ``"not-a-knot"``, ``"periodic"`` (needs ``values[-1] == values[0]``), or a ``(start, end)`` pair.
        - ``hermite``: ``tangents`` (n_keys, *value_shape) in value units per second; optional ``in_tangents``
          for broken tangents (then ``tangents`` are the outgoing ones).
        - ``bezier``: ``controls`` (n_keys - 1, 2, *value_shape), the two inner control points of each piece
          (see :func:`~animkit.splines.hermite.bezier_from_hermite`).
        - ``catmull-rom``: ``alpha`` (None: the lecture's tangents in time; 0/0.5/1: uniform/centripetal/chordal
          Barry-Goldman tangents for spatial paths).  ``centripetal`` = alpha 0.5, ``chordal`` = alpha 1.
        - ``monotone``: ``method`` = ``"pchip"`` (scipy's PCHIP) or ``"fritsch-carlson"``.
        - ``tcb``: ``tension``, ``continuity``, ``bias`` (scalars or per key; 0 gives Catmull-Rom).
        - ``bspline``: ``degree`` (1..3, default 3), ``knots`` = ``"averaged"`` (default), ``"uniform"`` or a
          knot vector of length n_keys + degree + 1; the keys are the control points.
        - ``eased`` (also ``make("linear", ..., easing=...)``): ``easing`` = a name or one name per segment,
          e.g. ``"sine-in-out"``; ``back`` (1.70158), ``amplitude`` (0.8), ``period`` (4.1 frames), ``fps`` (24).

    Returns
    -------
    PiecewiseCubic, or EasedSpline for ``"eased"`` (and ``"linear"`` with ``easing=``)
        Callable ``s(t, nu=0)``; both follow the :class:`~animkit.splines.Spline` protocol; see
        :mod:`animkit.splines.piecewise` for the attribute contract.  ``s.recipe`` is the validated
        :class:`~animkit.splines.Recipe`; :mod:`animkit.splines.editing` edits keys.

    Raises
    ------
    InvalidInputError
        0 keys, unsorted / duplicate / near-duplicate times (naming the index), NaN/Inf, mismatched shapes (both
        shapes in the message), unknown kind or option, too few keys for a B-spline's degree.
    """
    return build(make_recipe(kind, times, values, extrapolate=extrapolate, **options))


def make_recipe(kind: str, times: ArrayLike | None, values: ArrayLike, *, extrapolate: str | None = None,
                **options: Any) -> Recipe:
    """Validate the arguments of :func:`make` into a :class:`~animkit.splines.Recipe` (nothing is built)."""
    if not isinstance(kind, str):
        raise InvalidInputError(f"kind must be a string, one of {KINDS}; got {kind!r}")
    k = kind.lower().strip()
    k = _ALIASES.get(k, k)
    if k == "linear" and options.get("easing") is not None:
        k = "eased"
    elif k == "linear":
        options.pop("easing", None)
    if k not in KINDS:
        raise InvalidInputError(f"unknown spline kind {kind!r}; expected one of {KINDS}")
    unknown = set(options) - _ALLOWED[k]
    if unknown:
        raise InvalidInputError(
            f"unknown option(s) {sorted(unknown)} for kind {k!r}; allowed: {sorted(_ALLOWED[k]) or 'none'}"
        )
    if k in ("centripetal", "chordal"):
        options = {"alpha": 0.5 if k == "centripetal" else 1.0}
        k = "catmull-rom"
    vals_in = values
    if times is None:
        if not (k == "catmull-rom" and options.get("alpha") is not None):
            raise InvalidInputError(f"times may be None only for centripetal/chordal paths, not for kind {k!r}")
        v = validate_values("values", vals_in, int(np.shape(vals_in)[0]) if np.ndim(vals_in) else 0)
        if v.shape[0] == 0:
            raise InvalidInputError("values is empty: a spline needs at least 1 key, got 0")
        t = None
    else:
        t = validate_times("times", times)
        v = validate_values("values", vals_in, t.size)
    if extrapolate is None:
        bc = options.get("bc")
        periodic = bc == "periodic" or (isinstance(bc, (tuple, list)) and "periodic" in bc)
        extrapolate = "cycle" if (k == "natural" and periodic) else "hold"
    check_mode(extrapolate)
    opts = _normalize_options(k, t, v, dict(options))
    if t is None:
        alpha = float(opts["alpha"])
        t = chord_times(v, alpha)
        t.setflags(write=False)
        opts["_param"] = "chord"
    return Recipe(k, t, v, extrapolate, opts)


def _normalize_options(k: str, t: F64 | None, v: F64, o: dict[str, Any]) -> dict[str, Any]:
    n = v.shape[0]
    if k == "hermite":
        if o.get("tangents") is None:
            raise InvalidInputError("kind 'hermite' needs tangents= (n_keys, *value_shape), value units per second")
        o["tangents"] = _same_shape("tangents", o["tangents"], v)
        if o.get("in_tangents") is not None:
            o["in_tangents"] = _same_shape("in_tangents", o["in_tangents"], v)
        else:
            o.pop("in_tangents", None)
    elif k == "bezier":
        controls = o.pop("controls", None)
        if controls is None:
            if o.get("tangents") is None:
                raise InvalidInputError("kind 'bezier' needs controls= (n_keys - 1, 2, *value_shape)")
            o["tangents"] = _same_shape("tangents", o["tangents"], v)
            o["in_tangents"] = _same_shape("in_tangents", o.get("in_tangents", o["tangents"]), v)
        else:
            c = np.array(controls, dtype=np.float64)
            want = (max(n - 1, 0), 2, *v.shape[1:])
            if c.shape != want:
                raise InvalidInputError(
                    f"controls must have shape (n_keys - 1, 2, *value_shape) = {want} for values of shape "
                    f"{v.shape}; got shape {c.shape}"
                )
            if not np.isfinite(c).all():
                raise InvalidInputError("controls must be finite")
            if n == 1:
                out = inn = np.zeros_like(v)
            else:
                assert t is not None
                out, inn = hermite_from_bezier(t, v, c)
            o["tangents"], o["in_tangents"] = out, inn
    elif k == "tcb":
        for name in ("tension", "continuity", "bias"):
            o[name] = _per_key_scalar(name, o.get(name, 0.0), n)
    elif k == "catmull-rom":
        a = o.get("alpha")
        if a is not None:
            a = float(a)
            if not np.isfinite(a) or a < 0 or a > 1:
                raise InvalidInputError(f"alpha must be in [0, 1] (0.5 centripetal, 1 chordal), got {a!r}")
            o["alpha"] = a
    elif k == "monotone":
        m = o.get("method", "pchip")
        if m not in ("pchip", "fritsch-carlson"):
            raise InvalidInputError(f"method must be 'pchip' or 'fritsch-carlson', got {m!r}")
        o["method"] = m
    elif k == "natural":
        o.setdefault("bc", "natural")
    elif k == "bspline":
        deg = o.get("degree", 3)
        if not isinstance(deg, (int, np.integer)) or isinstance(deg, bool) or not 1 <= deg <= 3:
            raise InvalidInputError(f"degree must be 1, 2 or 3 for make('bspline'), got {deg!r}")
        o["degree"] = int(deg)
        if n < deg + 1:
            raise InvalidInputError(
                f"a degree-{deg} B-spline needs at least degree + 1 = {deg + 1} keys (control points), got {n}"
            )
        kn = o.get("knots", "averaged")
        if not isinstance(kn, str):
            kn = np.array(kn, dtype=np.float64)
            if kn.shape != (n + deg + 1,):
                raise InvalidInputError(
                    f"knots must have shape (n_keys + degree + 1,) = ({n + deg + 1},) for {n} keys of degree {deg}; "
                    f"got shape {kn.shape}"
                )
        o["knots"] = kn
    elif k == "eased":
        o.update(normalize_easing(o, max(n - 1, 1)))
    return o


def build(r: Recipe) -> PiecewiseCubic | EasedSpline:
    """Build a spline from a recipe (no validation of the keys; coefficients that overflow raise)."""
    # overflow on near-float64-max keys is caught as non-finite coefficients by PiecewiseCubic (one clear error,
    # no RuntimeWarning noise before it)
    with np.errstate(over="ignore", invalid="ignore"):
        return _build(r)


def _build(r: Recipe) -> PiecewiseCubic | EasedSpline:
    k, t, v, o = r.kind, r.times, r.values, r.options
    t.setflags(write=False)  # the recipe is what ``keys`` returns: callers must not be able to edit it in place
    v.setflags(write=False)
    vshape = v.shape[1:]
    n = t.size
    if k == "eased":
        return EasedSpline(r)
    if k == "bspline":
        knots = bspline_knots(t, n, o["degree"], o["knots"])
        return BSpline(knots, v, o["degree"], r.extrapolate).to_piecewise(kind="bspline", recipe=r)
    V = int(np.prod(vshape, dtype=np.int64))
    v2 = v.reshape(n, V)
    end_value: F64 | None = None
    if n == 1:
        c = np.zeros((4, 1, V))
        c[3, 0] = v2[0]
    elif k == "step":
        c = step_coeffs(t, v2)
        end_value = v[-1]
    elif k == "linear":
        c = linear_coeffs(t, v2)
    elif k == "natural":
        c = natural_coeffs(t, v2, o.get("bc", "natural"), o.get("end_slopes"))
    elif k in ("hermite", "bezier"):
        out = o["tangents"].reshape(n, V)
        inn = o.get("in_tangents")
        c = hermite_coeffs(t, v2, out, None if inn is None else inn.reshape(n, V))
    elif k == "catmull-rom":
        if o.get("alpha") is None:
            c = hermite_coeffs(t, v2, catmull_rom_tangents(t, v2))
        else:
            _, out, inn = catmull_rom_alpha(None if o.get("_param") == "chord" else t, v2, o["alpha"])
            c = hermite_coeffs(t, v2, out, inn)
    elif k == "monotone":
        c = hermite_coeffs(t, v2, monotone_tangents(t, v2, o.get("method", "pchip")))
    elif k == "tcb":
        out, inn = tcb_tangents(t, v2, o["tension"], o["continuity"], o["bias"])
        c = hermite_coeffs(t, v2, out, inn)
    else:  # pragma: no cover
        raise InvalidInputError(f"unknown kind {k!r}")
    c = c.reshape((4, c.shape[1], *vshape))
    if n > 1:
        end_value = v[-1] if not (k == "natural" and "periodic" in str(o.get("bc"))) else v[0]
    return PiecewiseCubic(t, c, r.extrapolate, end_value=end_value, kind=k, recipe=r, _trusted=True)


def rebuild(r: Recipe, times: ArrayLike, values: ArrayLike, options: dict[str, Any]) -> PiecewiseCubic | EasedSpline:
    """Build ``r``'s kind again on new (validated here) keys and options, keeping its extrapolation mode."""
    t = validate_times("times", times)
    v = validate_values("values", values, t.size)
    return build(Recipe(r.kind, t, v, r.extrapolate, options))
