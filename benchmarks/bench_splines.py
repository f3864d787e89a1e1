"""Spline benchmarks: evaluation throughput and construction time against scipy / numpy in the same run.

Cases (issue #2): 1e6 sorted queries on 1e3 keys (vs scipy CubicSpline, CubicHermiteSpline, BSpline and
np.interp), 1e6 random queries on 1e5 keys, natural-spline construction for 1e3 / 1e5 / 1e6 keys, and the latency
of one scalar evaluation.  animkit is timed with its pure-numpy kernel and with the optional numba kernel.
"""

from __future__ import annotations

import time

import numpy as np
from scipy import interpolate as si

from _common import Row, best_time
from animkit.backend import numba_available
from animkit.splines import make


def _interleaved(fns: dict, rounds: int) -> dict:
    """Best wall time of each callable, measured round-robin (A, B, C, A, B, C, ...) so that load changes on a
    shared machine hit animkit and its peers alike."""
    best = dict.fromkeys(fns, float("inf"))
    for fn in fns.values():  # warm up (JIT, caches)
        fn()
    for _ in range(rounds):
        for name, fn in fns.items():
            t0 = time.perf_counter()
            fn()
            best[name] = min(best[name], time.perf_counter() - t0)
    return best


def _throughput_rows(case, n_q, ak_fn, peer, peer_fn, repeat):
    """``ak_fn(backend)`` evaluates animkit with that backend keyword."""
    fns = {"peer": peer_fn, "numpy": lambda: ak_fn("numpy")}
    if numba_available():
        fns["numba"] = lambda: ak_fn("numba")
    best = _interleaved(fns, repeat)
    rate = {k: n_q / v / 1e6 for k, v in best.items()}
    rows = [Row(f"{case} (numpy)", rate["numpy"], "Mq/s", peer, rate["peer"], True, ">= 1.0x")]
    if "numba" in rate:
        rows.append(Row(f"{case} (numba)", rate["numba"], "Mq/s", peer, rate["peer"], True, ">= 3x"))
    return rows


def run(quick: bool = False) -> list[Row]:
    rng = np.random.default_rng(0)
    rows: list[Row] = []
    rep = 3 if quick else 15
    n_keys, n_q = (100, 100_000) if quick else (1_000, 1_000_000)
    t = np.cumsum(rng.uniform(0.5, 1.5, n_keys))
    v = rng.normal(size=n_keys)
    d = rng.normal(size=n_keys)
    q = np.linspace(t[0], t[-1], n_q)
    tag = f"{n_q:.0e} sorted q, {n_keys:.0e} keys"

    nat = make("natural", t, v)
    cs = si.CubicSpline(t, v, bc_type="natural")
    rows += _throughput_rows(f"natural eval, {tag}", n_q, lambda be: nat(q, backend=be), "scipy CubicSpline",
                             lambda: cs(q), rep)
    her = make("hermite", t, v, tangents=d)
    chs = si.CubicHermiteSpline(t, v, d)
    rows += _throughput_rows(f"hermite eval, {tag}", n_q, lambda be: her(q, backend=be), "scipy CubicHermiteSpline",
                             lambda: chs(q), rep)
    bsp = make("bspline", t, v)
    from animkit.splines.bspline import bspline_knots

    sbs = si.BSpline(bspline_knots(t, n_keys, 3), v, 3)
    qb = np.linspace(bsp.knots[0], bsp.knots[-1], n_q)
    rows += _throughput_rows(f"bspline eval, {tag}", n_q, lambda be: bsp(qb, backend=be), "scipy BSpline",
                             lambda: sbs(qb), rep)
    lin = make("linear", t, v)
    rows += _throughput_rows(f"linear eval, {tag}", n_q, lambda be: lin(q, backend=be), "np.interp",
                             lambda: np.interp(q, t, v), rep)

    # random queries on many keys
    n_big = 10_000 if quick else 100_000
    tb = np.cumsum(rng.uniform(0.5, 1.5, n_big))
    vb = rng.normal(size=n_big)
    qr = rng.uniform(tb[0], tb[-1], n_q)
    natb = make("natural", tb, vb)
    csb = si.CubicSpline(tb, vb, bc_type="natural")
    rows += _throughput_rows(f"natural eval, {n_q:.0e} random q, {n_big:.0e} keys", n_q,
                             lambda be: natb(qr, backend=be),
                             "scipy CubicSpline", lambda: csb(qr), rep)

    # construction
    sizes = (1_000, 10_000, 100_000) if quick else (1_000, 100_000, 1_000_000)
    for n in sizes:
        tc = np.cumsum(rng.uniform(0.5, 1.5, n))
        vc = rng.normal(size=n)
        best = _interleaved({"ak": lambda tc=tc, vc=vc: make("natural", tc, vc),
                             "sp": lambda tc=tc, vc=vc: si.CubicSpline(tc, vc, bc_type="natural")},
                            5 if n >= 1_000_000 else rep)
        rows.append(Row(f"natural construction, {n:.0e} keys", best["ak"] * 1e3, "ms", "scipy CubicSpline",
                        best["sp"] * 1e3, False, "<= scipy at 1e6"))

    # latency of one scalar evaluation
    x = float(q[len(q) // 3])
    xa = np.array([x])
    t_sp = best_time(lambda: cs(x), repeat=rep, number=200)
    t_ak = best_time(lambda: nat(x), repeat=rep, number=200)
    rows.append(Row("one scalar evaluation (python float)", t_ak * 1e6, "us", "scipy CubicSpline", t_sp * 1e6))
    t_ak = best_time(lambda: nat(xa), repeat=rep, number=200)
    rows.append(Row("one-element array evaluation (auto: numpy)", t_ak * 1e6, "us", "scipy CubicSpline",
                    t_sp * 1e6))
    return rows
