"""Out-of-range behaviour shared by every curve: the one time-wrapping function and the extrapolation driver.

:func:`wrap_time` maps query times into a key range for an extrapolation mode (``"hold"`` / ``"linear"`` clamp,
``"cycle"`` wraps, ``"ping-pong"`` reflects every other period).  It is the only implementation of time wrapping in
animkit: float splines, B-splines, eased and rotation curves call it for one range, and the packed clip sampler
calls it for every channel at once (per-channel ranges and modes, as arrays).  Its compiled twin is
:func:`animkit.splines.numba_kernels.wrap_time` (tested equal).

:func:`apply_extrapolation` evaluates a curve given as "values of the ``nu``-th derivative at times inside the
range" under a mode: it wraps, evaluates, and then adds the linear continuation, zeroes held derivatives or flips
odd derivatives on backward ping-pong passes.  A result that would overflow float64 (a linear continuation far
beyond the keys) raises :class:`~animkit.errors.InvalidInputError` instead of returning ``inf``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Literal, overload

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import InvalidInputError
from ._validate import EXTRAPOLATION_MODES, check_mode

__all__ = ["EXTRAPOLATION_MODES", "MODE_CODES", "TimeRanges", "apply_extrapolation", "wrap_time"]

F64 = NDArray[np.float64]

# integer code of each mode (index into EXTRAPOLATION_MODES): hold 0, linear 1, cycle 2, ping-pong 3
MODE_CODES: dict[str, int] = {m: i for i, m in enumerate(EXTRAPOLATION_MODES)}

Evaluator = Callable[[F64], F64]

_FMAX = float(np.finfo(np.float64).max)


def _overflow(what: str, t: F64, bad: Any) -> InvalidInputError:
    i = int(np.argmax(bad.reshape(-1)))
    return InvalidInputError(f"{what} overflows float64 at t={float(t.reshape(-1)[i])!r} (flat index {i}); "
                             "query closer to the keys or rescale the times")


def _distance(tt: F64, a: Any, amax: float) -> F64:
    """``tt - a``, raising :class:`InvalidInputError` where it overflows float64 (checked on the extremes of
    ``tt`` first, so the common case costs two reductions and no error-state switch)."""
    if tt.size == 0 or max(float(tt.max()), -float(tt.min())) + amax < _FMAX:
        return tt - a  # type: ignore[no-any-return]
    with np.errstate(over="ignore", invalid="ignore"):
        rel = tt - a
    bad = ~np.isfinite(rel)
    if bad.any():
        raise _overflow("wrapping (t - t0)", np.broadcast_to(tt, rel.shape), bad)
    return rel  # type: ignore[no-any-return]


@overload
def wrap_time(t: ArrayLike, t0: ArrayLike, t1: ArrayLike, mode: str | ArrayLike, *,
              return_sign: Literal[False] = False) -> F64: ...


@overload
def wrap_time(t: ArrayLike, t0: ArrayLike, t1: ArrayLike, mode: str | ArrayLike, *,
              return_sign: Literal[True]) -> tuple[F64, F64]: ...


def wrap_time(t: ArrayLike, t0: ArrayLike, t1: ArrayLike, mode: str | ArrayLike, *,
              return_sign: bool = False) -> F64 | tuple[F64, F64]:
    """Map times outside ``[t0, t1]`` into the range for an extrapolation mode.

    Parameters
    ----------
    t : array_like
        Times in seconds, any shape.
    t0, t1 : float or array_like
        Range ends, ``t0 <= t1``; arrays broadcast against ``t`` (e.g. ``t`` of shape ``(F, 1)`` against per-channel
        ranges ``(C,)`` gives ``(F, C)``).
    mode : {"hold", "linear", "cycle", "ping-pong"} or array_like of int
        One mode, or integer codes (:data:`MODE_CODES`: hold 0, linear 1, cycle 2, ping-pong 3) broadcasting like
        ``t0``.  ``"hold"`` and ``"linear"`` clamp to the range (a ``"linear"`` caller adds ``slope * (t - wrapped)``
        itself); ``"cycle"`` wraps with period ``t1 - t0``; ``"ping-pong"`` reflects every other period.
    return_sign : bool
        Also return ``d wrapped / d t`` (+1, or -1 on backward ping-pong passes; 0 where hold/linear clamp).

    Returns
    -------
    ndarray (and ndarray of signs when ``return_sign``)
        The broadcast shape of the inputs.  Times inside the range are returned unchanged (so a time equal to
        ``t1`` stays ``t1``).  Computed as ``t0 + mod(t - t0, period)``, so huge offsets (1.5e9 s) stay accurate.

    Raises
    ------
    InvalidInputError
        An unknown mode (name or code), or a time whose distance ``t - t0`` to a wrapped range overflows float64.
    """
    tt = np.asarray(t, dtype=np.float64)
    if isinstance(mode, str) and np.ndim(t0) == 0 and np.ndim(t1) == 0:
        return _wrap_one(tt, float(t0), float(t1), check_mode(mode), return_sign)  # type: ignore[arg-type]
    return TimeRanges(t0, t1, mode).wrap(tt, return_sign=return_sign)


class TimeRanges:
    """Key ranges with their extrapolation modes, prepared once to wrap many query times (:func:`wrap_time` with
    array ranges builds one per call; the packed clip sampler keeps one for all its channels).

    Parameters
    ----------
    t0, t1 : array_like
        Range ends (seconds), broadcasting together, ``t0 <= t1``.
    mode : str or array_like of int
        One mode name, or integer codes (:data:`MODE_CODES`) broadcasting like ``t0``.
    """

    __slots__ = ("_a", "_amax", "_b", "_idx", "_period", "_period_safe", "_pp", "_reflect", "_wraps", "t0", "t1")

    def __init__(self, t0: ArrayLike, t1: ArrayLike, mode: str | ArrayLike) -> None:
        if isinstance(mode, str):
            code: Any = MODE_CODES[check_mode(mode)]
        else:
            code = np.asarray(mode)
            if code.dtype.kind not in "iu" or (code.size and (code.min() < 0 or code.max() > 3)):
                raise InvalidInputError(f"mode codes must be integers 0..3 (hold, linear, cycle, ping-pong), got {code!r}")
        self.t0 = np.asarray(t0, dtype=np.float64)
        self.t1 = np.asarray(t1, dtype=np.float64)
        span = self.t1 - self.t0
        wraps = np.broadcast_to((code >= 2) & (span > 0), np.broadcast_shapes(np.shape(code), span.shape))
        pp = (code == 3) & wraps
        self._wraps = wraps if wraps.any() else None
        self._idx = None
        a, b = self.t0, self.t1
        if self._wraps is not None and wraps.ndim == 1 and a.shape == wraps.shape and b.shape == wraps.shape:
            # ranges along the last axis (a packed clip's channels): clamp all, then wrap only the wrapping ones
            idx = np.flatnonzero(wraps)
            self._idx = idx
            a, b, span, pp = a[idx], b[idx], span[idx], pp[idx]
            wraps = wraps[idx]
        self._a, self._b = a, b
        self._amax = float(np.abs(a).max()) if a.size else 0.0
        self._pp = pp if pp.any() else None
        self._period = np.where(pp, 2.0 * span, span)
        self._period_safe = np.where(wraps, self._period, 1.0)  # (the period of a clamped range is never used)
        self._reflect = np.where(pp, span, np.inf)  # u beyond this: a backward ping-pong pass

    def wrap(self, t: ArrayLike, *, return_sign: bool = False) -> F64 | tuple[F64, F64]:
        """:func:`wrap_time` of ``t`` against these ranges (the broadcast shape)."""
        tt = np.asarray(t, dtype=np.float64)
        wraps = self._wraps
        clamped = np.minimum(np.maximum(tt, self.t0), self.t1)
        if wraps is None:  # every range clamps
            if not return_sign:
                return clamped
            return clamped, ((tt >= self.t0) & (tt <= self.t1)).astype(np.float64)
        a, b = self._a, self._b
        rel = _distance(tt, a, self._amax)
        outside = (rel < 0) | (tt > b)
        if self._idx is None:
            outside &= wraps
        u = np.mod(rel, self._period_safe)
        back = None
        if self._pp is not None:
            back = u > self._reflect
            u = np.where(back, self._period - u, u)
        w = np.minimum(np.maximum(np.where(outside, a + u, tt), a), b)  # (and guards rounding past an end)
        if self._idx is None:
            w = np.where(wraps, w, clamped)
        else:
            clamped[..., self._idx] = w
            w = clamped
        if not return_sign:
            return w
        sign = ((tt >= self.t0) & (tt <= self.t1)).astype(np.float64) * np.ones(w.shape)
        ws = np.where(outside & back, -1.0, 1.0) if back is not None else np.ones(outside.shape)
        if self._idx is None:
            sign = np.where(wraps, ws, sign)
        else:
            sign[..., self._idx] = ws
        return w, sign


def _wrap_one(tt: F64, t0: float, t1: float, mode: str, return_sign: bool) -> F64 | tuple[F64, F64]:
    """:func:`wrap_time` for one range and one mode (the common case: one curve)."""
    span = t1 - t0
    if mode in ("hold", "linear") or span <= 0:
        w = np.minimum(np.maximum(tt, t0), t1)
        if not return_sign:
            return w
        return w, ((tt >= t0) & (tt <= t1)).astype(np.float64)
    outside = (tt < t0) | (tt > t1)
    rel = _distance(tt, t0, abs(t0))
    sign = None
    if mode == "cycle":
        w = np.where(outside, t0 + np.mod(rel, span), tt)
    else:  # ping-pong
        u = np.mod(rel, 2.0 * span)
        back = u > span
        w = np.where(outside, t0 + np.where(back, 2.0 * span - u, u), tt)
        if return_sign:
            sign = np.where(outside & back, -1.0, 1.0)
    w = np.minimum(np.maximum(w, t0), t1)  # guard against rounding just past an end
    if return_sign:
        return w, (np.ones(tt.shape) if sign is None else sign)
    return w


def apply_extrapolation(
    t: F64,
    t0: float,
    t1: float,
    mode: str,
    nu: int,
    lo: float,
    hi: float,
    evaluate: Evaluator,
    end_slopes: Callable[[], tuple[F64, F64]],
    end_value: F64 | None = None,
) -> F64:
    """Evaluate a curve on flat times ``t`` (N,) under an extrapolation mode.

    ``evaluate(w)`` gives the ``nu``-th derivative ``(N, V)`` at times ``w`` inside ``[t0, t1]``; ``lo`` and
    ``hi`` are ``t.min()`` and ``t.max()`` (finite, checked by the caller); ``end_slopes()`` gives the one-sided
    first derivatives ``(V,)`` at both ends (for ``"linear"``); ``end_value`` (V,) overrides the value at and
    after ``t1`` (the last key, returned exactly).  A linear continuation that overflows float64 raises
    :class:`~animkit.errors.InvalidInputError`.
    """
    if lo >= t0 and hi <= t1:
        out = evaluate(t)
        if end_value is not None and hi >= t1:
            out[t >= t1] = end_value
        return out
    if (mode == "hold" and nu > 0) or (mode == "ping-pong" and nu % 2 == 1):
        w, sign = wrap_time(t, t0, t1, mode, return_sign=True)
    else:
        w, sign = wrap_time(t, t0, t1, mode), None
    out = evaluate(w)
    if end_value is not None:
        out[w >= t1] = end_value
    if mode == "hold":
        if nu > 0:
            out[sign == 0.0] = 0.0
    elif mode == "linear":
        before = t < t0
        after = t > t1
        if nu == 0:
            slope0, slope1 = end_slopes()
            with np.errstate(over="ignore", invalid="ignore"):
                out[before] += (t[before] - t0)[:, None] * slope0
                out[after] += (t[after] - t1)[:, None] * slope1
            outside = before | after
            bad = ~np.isfinite(out[outside]).all(axis=1)
            if bad.any():
                raise _overflow("linear extrapolation (end value + slope * distance past the end key)",
                                t[outside], bad)
        elif nu == 1:
            slope0, slope1 = end_slopes()
            out[before] = slope0
            out[after] = slope1
        else:
            out[before | after] = 0.0
    elif mode == "ping-pong" and nu % 2 == 1:
        out *= sign[:, None]  # type: ignore[index]
    return out
