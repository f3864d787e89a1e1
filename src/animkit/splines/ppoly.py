"""The one piecewise-polynomial evaluator (scipy ``PPoly`` convention).

Who computes, who evaluates
---------------------------
Spline kinds only compute coefficients: ``c`` of shape ``(4, n_seg, V)`` on strictly increasing breakpoints
``knots`` ``(n_seg + 1,)``, where ``c[m, i]`` multiplies ``(t - knots[i]) ** (3 - m)`` on
``knots[i] <= t <= knots[i + 1]`` (step and linear pieces pad with zeros).  This module evaluates them, for every
caller: :class:`~animkit.splines.PiecewiseCubic` (all polynomial kinds of :func:`~animkit.splines.make`, glTF
samplers through it), the packed clip sampler of :mod:`animkit.animation` (many channels' rows gathered at once)
and the cumulative basis of the rotation B-spline.

- :func:`horner` is the arithmetic, ``((c0 s + c1) s + c2) s + c3`` in the local time ``s = t - knots[i]`` (never in
  absolute time, so keys at 1.5e9 s keep full relative accuracy).  Every numpy path calls it, so all of them round
  alike; its compiled twin is :func:`animkit.splines.numba_kernels.horner`.
- :func:`evaluate` searches the piece of each query and applies :func:`horner`: sorted queries search the knots
  into the queries (O(n_seg log N)) and expand each piece's coefficients over its run of queries with
  ``np.repeat``, in cache-sized chunks; unsorted queries do one ``searchsorted`` (O(log n_seg) each) and one gather
  per query from a row-major table; polylines (every piece of degree <= 1) go through numpy's compiled
  ``np.interp``.  With the compiled backend (:data:`KERNEL`, chosen by :mod:`animkit.backend`) the search and the
  Horner pass are one loop that remembers the previous piece (O(1) per sorted query).
- :func:`derivative_coeffs` differentiates the coefficients (the derivative of a cubic piece is a cubic piece with
  a zero leading row), so derivatives evaluate through the same code.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..backend import Kernel, choose

__all__ = ["KERNEL", "derivative_coeffs", "evaluate", "gather_table", "horner"]

F64 = NDArray[np.float64]

_CHUNK = 1 << 16  # queries per chunk in the numpy kernel: keeps the temporaries in L2 cache

# The compiled evaluator (animkit.splines.numba_kernels); one unit of work is one query times one value component.
# Measured on the 2-core benchmark machine (numba 0.68, numpy 2.4, load ~5): numpy 6.1 ms per 1e6 sorted
# queries on 1e3 keys, numba 2.0 ms (benchmarks/run.py splines); a cold compile of the scalar and vector kernels
# 3.3 s (first call with an empty NUMBA_CACHE_DIR); a load from numba's disk cache 0.09 s beyond numba's runtime
# start (backend.RUNTIME_SECONDS, paid once per process; benchmarks/run.py backend).  Below ~2000 queries the call
# overhead of the compiled path (argument checks, copies to C order) eats its gain.
KERNEL = Kernel(
    name="splines.ppoly",
    module="animkit.splines.numba_kernels",
    numpy_seconds=6.1e-9,
    numba_seconds=2.0e-9,
    compile_seconds=3.3,
    load_seconds=0.09,
    min_work=2048,
)


def horner(c: Any, s: Any, out: Any = None) -> Any:
    """``((c[0] s + c[1]) s + c[2]) s + c[3]``: cubic pieces at local times ``s``.

    Parameters
    ----------
    c : array_like, shape (4, ...), or anything whose items ``c[0]`` .. ``c[3]`` are arrays
        Coefficients, highest power first (``c[0]`` multiplies ``s ** 3``); each row broadcasts against ``s``.
    s : array_like
        Local times ``t - knots[i]`` (seconds).
    out : ndarray, optional
        Where to write (shape of the broadcast result), in place; default a new array (or a float when ``c`` and
        ``s`` are Python floats).  Both ways round identically.

    Returns
    -------
    ndarray or float
        The broadcast shape of ``c`` and ``s``.
    """
    if out is None:  # Python floats stay floats (latency); arrays broadcast
        return ((c[0] * s + c[1]) * s + c[2]) * s + c[3]
    np.multiply(c[0], s, out=out)
    out += c[1]
    out *= s
    out += c[2]
    out *= s
    out += c[3]
    return out


def derivative_coeffs(c: ArrayLike, nu: int) -> F64:
    """Coefficients ``(4, n_seg, ...)`` of the ``nu``-th time derivative of cubic pieces in PPoly convention."""
    d = np.array(c, dtype=np.float64)
    for _ in range(nu):
        d = np.stack([np.zeros_like(d[0]), 3.0 * d[0], 2.0 * d[1], d[2]])
    return d


def gather_table(knots: F64, c: F64) -> F64:
    """Row-major ``(n_seg, 1 + 4 V)`` table ``[knot_i, c0_i, c1_i, c2_i, c3_i]`` of pieces ``c`` (4, n_seg, V):
    one gather per random query fetches a whole piece (one or two cache lines) instead of five scattered loads."""
    n_seg, V = c.shape[1], c.shape[2]
    tab = np.empty((n_seg, 1 + 4 * V))
    tab[:, 0] = knots[:n_seg]
    for m in range(4):
        tab[:, 1 + m * V : 1 + (m + 1) * V] = c[m]
    return tab


class _Runs:
    """Coefficient rows expanded over each piece's run of queries, one row at a time (when :func:`horner` reads
    it), so only one expanded row is alive at once."""

    __slots__ = ("c", "cnt")

    def __init__(self, c: F64, cnt: NDArray[np.intp]) -> None:
        self.c = c
        self.cnt = cnt

    def __getitem__(self, m: int) -> F64:
        return np.repeat(self.c[m], self.cnt, axis=0)


def _is_sorted(t: F64) -> bool:
    return bool((t[1:] >= t[:-1]).all())


def evaluate(
    knots: F64,
    c: F64,
    t: F64,
    *,
    lines: F64 | None = None,
    table: Callable[[], F64] | None = None,
    is_sorted: bool | None = None,
    backend: str | None = None,
) -> F64:
    """Evaluate pieces ``c`` (4, n_seg, V) at flat times ``t`` (N,) inside ``[knots[0], knots[-1]]``: (N, V).

    Parameters
    ----------
    knots : ndarray, shape (n_seg + 1,)
        Breakpoints; a single knot (with ``n_seg = 1``) is a constant ``c[3, 0]``.
    c : ndarray, shape (4, n_seg, V)
        Coefficients (PPoly convention, see the module docstring).
    t : ndarray, shape (N,)
        Query times already inside the range and finite (the caller validates and wraps them).  A time equal to
        an inner knot opens the piece starting there.
    lines : ndarray, shape (V, n_seg + 1), optional
        Key values when every piece has degree <= 1 (a polyline): evaluated with ``np.interp``.
    table : callable, optional
        Returns a cached :func:`gather_table` of ``c`` (built on demand, for many unsorted queries).
    is_sorted : bool, optional
        Whether ``t`` is non-decreasing, if the caller knows; checked here otherwise (for N > 64).
    backend : {"auto", "numpy", "numba"} or None
        As :func:`animkit.backend.choose` for :data:`KERNEL` (work = N * V).

    Returns
    -------
    ndarray, shape (N, V)
    """
    n = t.size
    n_seg = c.shape[1]
    V = c.shape[2]
    if n == 0:
        return np.empty((0, V))
    if knots.size == 1:
        return np.broadcast_to(c[3, 0], (n, V)).copy()
    if lines is not None:
        if V == 1:
            result: F64 = np.interp(t, knots, lines[0]).reshape(-1, 1)
            return result
        out = np.empty((n, V))
        for j in range(V):  # V is small (the caller passes lines only for <= 16 components)
            out[:, j] = np.interp(t, knots, lines[j])
        return out
    if backend != "numpy" and choose(KERNEL, n * V, backend) == "numba":
        from .numba_kernels import eval_pieces

        return eval_pieces(knots, c, t)
    out = np.empty((n, V))
    left = knots[:n_seg]
    if is_sorted or (is_sorted is None and n > 64 and _is_sorted(t)):
        # start of each piece's run of queries: the first query >= its knot (side="left"), so a time equal to a
        # knot opens the next piece and returns that key's value exactly
        bounds = np.empty(n_seg + 1, dtype=np.intp)
        bounds[0] = 0
        bounds[n_seg] = n
        bounds[1:n_seg] = np.searchsorted(t, knots[1:n_seg], side="left")
        for a0 in range(0, n, _CHUNK):
            a1 = min(a0 + _CHUNK, n)
            i0 = int(np.searchsorted(bounds, a0, side="right")) - 1
            i1 = int(np.searchsorted(bounds, a1, side="left"))
            cnt = np.minimum(bounds[i0 + 1 : i1 + 1], a1) - np.maximum(bounds[i0:i1], a0)
            s = t[a0:a1] - np.repeat(left[i0:i1], cnt)
            if V == 1:
                horner(_Runs(c[:, i0:i1, 0], cnt), s, out[a0:a1, 0])
            else:
                horner(_Runs(c[:, i0:i1], cnt), s[:, None], out[a0:a1])
        return out
    inner = knots[1:n_seg]  # searching the inner knots gives the piece index 0..n_seg-1 directly (no clip)
    if table is None or n < 64:  # few queries: gather from the coefficient arrays directly (no table build)
        i = inner.searchsorted(t, side="right")
        return horner(c[:, i], (t - left[i])[:, None], out)  # type: ignore[no-any-return]
    tab = table()
    for a0 in range(0, n, _CHUNK):
        a1 = min(a0 + _CHUNK, n)
        tt = t[a0:a1]
        r = tab.take(inner.searchsorted(tt, side="right"), axis=0)
        s = tt - r[:, 0]
        if V == 1:
            horner(r[:, 1:5].T, s, out[a0:a1, 0])
        else:
            horner([r[:, 1 + m * V : 1 + (m + 1) * V] for m in range(4)], s[:, None], out[a0:a1])
    return out
