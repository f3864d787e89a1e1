"""Validation of key times, key values, extrapolation modes and query times (done once, at the public entry
points; the kernels behind them trust their inputs).

Every curve in :mod:`animkit.splines` (float splines, B-splines, eased and rotation curves) validates through these
functions, so the messages are the same everywhere: they name the argument, the index and the value.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..backend import requested
from ..errors import InvalidInputError

__all__ = [
    "EXTRAPOLATION_MODES",
    "NEAR_DUPLICATE",
    "check_backend",
    "check_mode",
    "query_times",
    "validate_keys",
    "validate_times",
    "validate_values",
]

EXTRAPOLATION_MODES: tuple[str, ...] = ("hold", "linear", "cycle", "ping-pong")

# relative spacing below which two keys count as duplicates (fraction of the key span)
NEAR_DUPLICATE = 1e-9


def validate_times(name: str, times: ArrayLike) -> NDArray[np.float64]:
    """Check key times: 1-D, at least one, finite, strictly increasing, no near-duplicates."""
    t = np.asarray(times)
    if t.dtype == object or not (np.issubdtype(t.dtype, np.number) or t.dtype == bool):
        try:
            t = np.asarray(times, dtype=np.float64)
        except (TypeError, ValueError) as err:
            raise InvalidInputError(f"{name} must be numeric, got {type(times).__name__}") from err
    t = np.array(t, dtype=np.float64)  # copy: we freeze it
    if t.ndim != 1:
        raise InvalidInputError(f"{name} must be a 1-D array of key times, got shape {t.shape}")
    if t.size == 0:
        raise InvalidInputError(f"{name} must hold at least one key: a spline needs at least 1 key, got 0")
    bad = ~np.isfinite(t)
    if bad.any():
        i = int(np.argmax(bad))
        raise InvalidInputError(f"{name} must be finite; {name}[{i}]={float(t[i])!r}")
    if t.size > 1:
        dt = np.diff(t)
        if not (dt > 0).all():
            i = int(np.argmax(dt <= 0)) + 1
            word = "duplicate" if t[i] == t[i - 1] else "unsorted"
            raise InvalidInputError(
                f"{name} must be strictly increasing ({word} key); {name}[{i}]={float(t[i])!r} after "
                f"{name}[{i - 1}]={float(t[i - 1])!r}"
            )
        span = t[-1] - t[0]
        tol = NEAR_DUPLICATE * span
        if (dt < tol).any():
            i = int(np.argmax(dt < tol)) + 1
            raise InvalidInputError(
                f"{name} has near-duplicate keys (gaps must be at least 1e-9 of the span {float(span)!r}); "
                f"{name}[{i}] - {name}[{i - 1}] = {float(dt[i - 1])!r}"
            )
    t.setflags(write=False)
    return t


def validate_values(name: str, values: ArrayLike, n_keys: int, times_name: str = "times") -> NDArray[np.float64]:
    """Check key values: shape ``(n_keys, *value_shape)``, numeric and finite."""
    try:
        v = np.array(values, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise InvalidInputError(f"{name} must be numeric, got {type(values).__name__}: {err}") from err
    if v.ndim == 0 or v.shape[0] != n_keys:
        raise InvalidInputError(
            f"{name} must have shape (n_keys, ...) with n_keys = len({times_name}) = {n_keys}; "
            f"{times_name} has shape ({n_keys},), {name} has shape {v.shape}"
        )
    bad = ~np.isfinite(v)
    if bad.any():
        idx = np.argwhere(bad)[0]
        where = ", ".join(str(int(i)) for i in idx)
        raise InvalidInputError(f"{name} must be finite; {name}[{where}]={float(v[tuple(idx)])!r}")
    return v


def validate_keys(times: ArrayLike, values: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Validate ``times`` (n_keys,) and ``values`` (n_keys, *value_shape); returns float64 copies."""
    t = validate_times("times", times)
    v = validate_values("values", values, t.size)
    return t, v


def check_mode(extrapolate: str) -> str:
    """``extrapolate`` if it is one of :data:`EXTRAPOLATION_MODES`, else an :class:`InvalidInputError`."""
    if extrapolate not in EXTRAPOLATION_MODES:
        raise InvalidInputError(f"extrapolate must be one of {EXTRAPOLATION_MODES}, got {extrapolate!r}")
    return extrapolate


def query_times(t: ArrayLike) -> NDArray[np.float64]:
    """Query times as a float64 array (any shape); non-numeric input is an :class:`InvalidInputError`."""
    try:
        arr = np.asarray(t, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise InvalidInputError(f"t must be numeric times, got {type(t).__name__}: {err}") from err
    return arr


def query_range(t: NDArray[np.float64], *, is_sorted: bool = False) -> tuple[float, float]:
    """``(min, max)`` of flat query times ``t`` (n,), n > 0 (``is_sorted``: the ends); a NaN or infinite time is
    an :class:`InvalidInputError` naming its flat index and value."""
    lo, hi = (t[0], t[-1]) if is_sorted else (t.min(), t.max())
    if not (np.isfinite(lo) and np.isfinite(hi)):
        bad = int(np.argmax(~np.isfinite(t)))
        raise InvalidInputError(f"t must be finite; t[{bad}]={float(t[bad])!r} (flat index)")
    return float(lo), float(hi)


def check_backend(backend: str | None) -> None:
    """Validate a ``backend=`` keyword on a curve without a compiled kernel (the name must still be known)."""
    if backend is not None:
        requested(backend)
