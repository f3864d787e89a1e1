"""Skinning benchmarks: LBS per frame against numpy peers and the memory floor; capsule weights against dense numpy.

Peers, timed in the same run on the same data:

- ``gather+einsum``: ``einsum('vk,vkij,vj->vi', w, M[idx], v_h)``, the obvious numpy LBS;
- ``dense W@M (SMPL)``: a dense (V, J) weight matrix times the (J, 12) matrices, then one per-vertex apply, as
  SMPL's ``lbs`` does;
- ``memory floor``: copying the inputs (vertices, indices, weights) and writing the output once, the least any
  LBS must move through memory;
- capsule weights: the dense (V x J distances) numpy computation of the same formula (chunked over vertices).
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable
from typing import Any

import numpy as np

from _common import Row
from animkit.backend import numba_available
from animkit.skinning import (
    SkinWeights,
    UncoveredVertexWarning,
    capsule_weights,
    dual_quaternion_skinning,
    linear_blend_skinning,
)
from animkit.skinning.weights import _capsule_weights_dense


def _best_interleaved(fns: dict[str, Callable[[], Any]], repeat: int) -> dict[str, float]:
    """Best wall time (s) of each function, timed in turns (round robin) so that a busy spell of the shared
    machine hits animkit and its peers alike, instead of whichever happened to be measured then."""
    for fn in fns.values():
        fn()  # warm-up (JIT, caches)
    best = dict.fromkeys(fns, float("inf"))
    for _ in range(repeat):
        for name, fn in fns.items():
            t0 = time.perf_counter()
            fn()
            best[name] = min(best[name], time.perf_counter() - t0)
    return best


def _lbs_case(n_v: int, n_j: int, k: int, dtype: type, rng: np.random.Generator, repeat: int) -> list[Row]:
    verts = rng.normal(size=(n_v, 3)).astype(dtype)
    idx = rng.integers(0, n_j, (n_v, k)).astype(np.int32)
    w = rng.random((n_v, k))
    w /= w.sum(axis=1, keepdims=True)
    w = w.astype(dtype)
    mats = np.tile(np.eye(4), (n_j, 1, 1))
    mats[:, :3, :] = rng.normal(size=(n_j, 3, 4))
    mats = mats.astype(dtype)
    sw = SkinWeights(idx, w, n_j)
    name = f"LBS {n_v // 1000}k verts, {n_j} bones, {k} infl, {np.dtype(dtype).name}"

    vh = np.concatenate([verts, np.ones((n_v, 1), dtype)], axis=1)

    def einsum_peer() -> np.ndarray:
        return np.einsum("vk,vkij,vj->vi", w, mats[idx][:, :, :3, :], vh)

    dense_w = sw.to_dense()
    m12 = np.ascontiguousarray(mats[:, :3, :].reshape(n_j, 12))

    def dense_peer() -> np.ndarray:
        t = (dense_w @ m12).reshape(n_v, 3, 4)
        return np.einsum("vij,vj->vi", t, vh)

    out = np.empty_like(verts)

    def floor() -> None:
        verts.copy()
        idx.copy()
        w.copy()
        out[...] = verts

    ref = einsum_peer()
    got = linear_blend_skinning(verts, sw, mats, backend="numpy")
    tol = 1e-3 if dtype == np.float32 else 1e-9
    if not np.allclose(got, ref, atol=tol) or not np.allclose(dense_peer(), ref, atol=tol):
        raise RuntimeError("LBS results disagree")
    fns: dict[str, Callable[[], Any]] = {
        "einsum": einsum_peer,
        "dense": dense_peer,
        "floor": floor,
        "np": lambda: linear_blend_skinning(verts, sw, mats, backend="numpy"),
        "raw": lambda: linear_blend_skinning(verts, idx, w, mats, backend="numpy"),
    }
    if numba_available():
        if not np.allclose(linear_blend_skinning(verts, sw, mats, backend="numba"), ref, atol=tol):
            raise RuntimeError("numba LBS disagrees")
        fns["nb"] = lambda: linear_blend_skinning(verts, sw, mats, backend="numba")
    t = _best_interleaved(fns, repeat * 3)
    t_einsum, t_dense, t_floor, t_np, t_raw = t["einsum"], t["dense"], t["floor"], t["np"], t["raw"]
    big = n_v >= 100_000 and dtype == np.float32
    rows = [
        Row(f"{name}: numpy (SkinWeights)", t_np * 1e3, "ms", "gather+einsum", t_einsum * 1e3,
            target="<= 8 ms" if big else ""),
        Row(f"{name}: numpy (SkinWeights)", t_np * 1e3, "ms", "dense W@M (SMPL)", t_dense * 1e3),
        Row(f"{name}: numpy (raw index/weight arrays)", t_raw * 1e3, "ms", "gather+einsum", t_einsum * 1e3),
    ]
    if numba_available():
        t_nb = t["nb"]
        rows += [
            Row(f"{name}: numba", t_nb * 1e3, "ms", "gather+einsum", t_einsum * 1e3,
                target="<= 3.5 ms" if big else ""),
            Row(f"{name}: numba", t_nb * 1e3, "ms", "memory floor (copy in+out)", t_floor * 1e3,
                target="ratio = fraction of the floor reached"),
        ]
    else:
        rows.append(Row(f"{name}: memory floor (copy in+out)", t_floor * 1e3, "ms"))
    return rows


def _dqs_case(n_v: int, n_j: int, k: int, rng: np.random.Generator, repeat: int) -> list[Row]:
    from animkit.transforms import make_transform, matrix_from_euler

    verts = rng.normal(size=(n_v, 3))
    idx = rng.integers(0, n_j, (n_v, k))
    w = rng.random((n_v, k))
    sw = SkinWeights(idx, w / w.sum(axis=1, keepdims=True), n_j)
    mats = make_transform(matrix_from_euler(rng.uniform(-3, 3, (n_j, 3))), rng.normal(size=(n_j, 3)))
    name = f"DQS {n_v // 1000}k verts, {n_j} bones, {k} infl, float64"
    fns: dict[str, Callable[[], Any]] = {
        "np": lambda: dual_quaternion_skinning(verts, sw, mats, backend="numpy"),
        "lbs": lambda: linear_blend_skinning(verts, sw, mats, backend="numpy"),
    }
    if numba_available():
        fns["nb"] = lambda: dual_quaternion_skinning(verts, sw, mats, backend="numba")
    t = _best_interleaved(fns, repeat)
    rows = [Row(f"{name}: numpy", t["np"] * 1e3, "ms", "animkit LBS numpy", t["lbs"] * 1e3,
                target="cost of DQS over LBS")]
    if numba_available():
        rows.append(Row(f"{name}: numba", t["nb"] * 1e3, "ms", "animkit DQS numpy", t["np"] * 1e3))
    return rows


def _tree_rig(n_bones: int, n_verts: int, rng: np.random.Generator, spread: bool) -> tuple[np.ndarray, ...]:
    """A tree of unit bones grown from parents' tips and vertices scattered around them (noise 0.25, r = 0.6).

    ``spread=True`` keeps each child roughly in its parent's direction (a limb-like, spread-out skeleton);
    ``spread=False`` picks random directions (a tangled, heavily overlapping stress case).
    """
    a = np.zeros((n_bones, 3))
    b = np.zeros((n_bones, 3))
    direction = np.zeros((n_bones, 3))
    for j in range(n_bones):
        parent = int(rng.integers(max(0, j - 4), j)) if j else -1
        d = rng.normal(size=3)
        if spread and parent >= 0:
            d = direction[parent] + 0.5 * d / np.linalg.norm(d)
        d /= np.linalg.norm(d)
        a[j] = b[parent] if parent >= 0 else 0.0
        b[j] = a[j] + d
        direction[j] = d
    pick = rng.integers(0, n_bones, n_verts)
    t = rng.random((n_verts, 1))
    verts = a[pick] + t * (b[pick] - a[pick]) + rng.normal(scale=0.25, size=(n_verts, 3))
    return verts, a, b, np.full(n_bones, 0.6)


def _capsule_case(n_v: int, n_j: int, spread: bool, rng: np.random.Generator, repeat: int) -> list[Row]:
    verts, a, b, r = _tree_rig(n_j, n_v, rng, spread)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UncoveredVertexWarning)
        _, ref = _capsule_weights_dense(verts, a, b, r)
        for backend in ("numpy", "numba") if numba_available() else ("numpy",):
            sw = capsule_weights(verts, a, b, r, backend=backend)
            if not (np.array_equal(sw.indices, ref.indices) and np.allclose(sw.weights, ref.weights, atol=1e-14)):
                raise RuntimeError(f"capsule weights ({backend}) differ from the dense computation")
        fns: dict[str, Callable[[], Any]] = {
            "np": lambda: capsule_weights(verts, a, b, r, backend="numpy"),
            "dense": lambda: _capsule_weights_dense(verts, a, b, r),
        }
        if numba_available():
            fns["nb"] = lambda: capsule_weights(verts, a, b, r, backend="numba")
        t = _best_interleaved(fns, repeat)
    t_np, t_dense, t_nb = t["np"], t["dense"], t.get("nb")
    kind = "limb-like tree" if spread else "tangled tree (stress)"
    name = f"capsule weights {n_v // 1000}k x {n_j} bones, k=4, {kind}"
    target = "<= 200 ms" if n_v >= 100_000 else ""
    rows = [Row(f"{name}: numpy", t_np * 1e3, "ms", "dense numpy", t_dense * 1e3, target=target)]
    if t_nb is not None:
        rows.append(Row(f"{name}: numba", t_nb * 1e3, "ms", "dense numpy", t_dense * 1e3, target=target))
    return rows


def run(quick: bool = False) -> list[Row]:
    rng = np.random.default_rng(4)
    repeat = 3 if quick else 7
    rows: list[Row] = []
    sizes = (10_000,) if quick else (10_000, 100_000)
    for n_v in sizes:
        for dtype in (np.float32, np.float64):
            rows += _lbs_case(n_v, 50, 4, dtype, rng, repeat)
    rows += _dqs_case(sizes[-1], 50, 4, rng, repeat)
    n_cap = 10_000 if quick else 100_000
    rows += _capsule_case(n_cap, 50, True, rng, repeat)
    rows += _capsule_case(n_cap, 50, False, rng, repeat)
    return rows


if __name__ == "__main__":
    import sys

    from _common import print_table

    print_table("skinning", run(quick="--quick" in sys.argv))
