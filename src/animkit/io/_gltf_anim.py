"""glTF animation sampling (STEP, LINEAR with slerp, CUBICSPLINE), node poses, world matrices, skinning.

All functions are vectorized over the query times; the only Python loops run over channels and over nodes in
parent-before-child order.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from ..rig import chain_transforms
from ..splines import make
from ..transforms import matrix_from_quat, quat_normalize, quat_slerp

if TYPE_CHECKING:  # annotations only: the document types call these functions (rest and world matrices)
    from ._gltf_types import GltfDocument, GltfSampler

Array = NDArray[np.float64]

__all__ = ["local_matrices", "sample_pose", "sample_sampler", "skin_vertices", "trs_matrices", "world_from_local"]


def trs_matrices(t: Any, q: Any, s: Any) -> Array:
    """``T @ R @ S`` (..., 4, 4) from translations (..., 3), unit quaternions (..., 4) (x, y, z, w), scales (..., 3)."""
    t = np.asarray(t, dtype=float)
    r = matrix_from_quat(q)
    s = np.asarray(s, dtype=float)
    batch = np.broadcast_shapes(t.shape[:-1], r.shape[:-2], s.shape[:-1])
    m = np.zeros((*batch, 4, 4))
    m[..., :3, :3] = r * s[..., None, :]
    m[..., :3, 3] = t
    m[..., 3, 3] = 1.0
    return m


def sample_sampler(s: GltfSampler, times: Array, rotation: bool = False) -> Array:
    """Values (T, C) of sampler ``s`` at ``times`` (T,) seconds, per the glTF spec.

    Times before the first key / after the last clamp to the end values.  STEP holds v_k (``splines.make("step")``);
    LINEAR lerps (``splines.make("linear")``), and slerps rotations on the shortest path
    (:func:`animkit.transforms.quat_slerp`); CUBICSPLINE is the Hermite spline ``splines.make("hermite")`` with the
    file's out-tangents b_k and in-tangents a_k, which glTF stores in units per second (its formula scales them by
    the key interval t_d, exactly as a Hermite piece with those slopes does).  Rotations come back normalized.
    """
    tk = s.input
    v = s.output
    k = tk.size
    t = np.asarray(times, dtype=float)
    if rotation and s.interpolation == "LINEAR" and k > 1:
        t = np.clip(t, tk[0], tk[-1])
        i = np.clip(np.searchsorted(tk, t, side="right") - 1, 0, k - 2)
        u = (t - tk[i]) / (tk[i + 1] - tk[i])
        out = quat_slerp(v[i], v[i + 1], u)
        # a time on a key returns that key exactly
        on = u == 0.0
        out[on] = v[i][on]
        return out
    if s.interpolation == "CUBICSPLINE" and k > 1:
        assert s.in_tangents is not None and s.out_tangents is not None
        curve = make("hermite", tk, v, tangents=s.out_tangents, in_tangents=s.in_tangents)
    else:
        curve = make("step" if s.interpolation == "STEP" else "linear", tk, v)
    out = curve(t)
    return quat_normalize(out) if rotation and (s.interpolation != "STEP" or k == 1) else out


def sample_pose(
    doc: GltfDocument, animation: int | None, times: Array
) -> tuple[Array, Array, Array, dict[int, Array]]:
    """Per-node TRS at ``times``: translations (T, N, 3), rotations (T, N, 4), scales (T, N, 3), and morph
    weights {node: (T, M)} for every node with a morphed mesh (rest weights where not animated)."""
    n = len(doc.nodes)
    nt = times.size
    tr = np.empty((nt, n, 3))
    rot = np.empty((nt, n, 4))
    sc = np.empty((nt, n, 3))
    if n:
        tr[:] = np.array([nd.translation for nd in doc.nodes])
        rot[:] = np.array([nd.rotation for nd in doc.nodes])
        sc[:] = np.array([nd.scale for nd in doc.nodes])
    weights: dict[int, Array] = {}
    for i, nd in enumerate(doc.nodes):
        if nd.mesh is None:
            continue
        m = doc.meshes[nd.mesh]
        nmorph = m.primitives[0].n_targets
        if nmorph == 0:
            continue
        w = nd.weights if nd.weights is not None else m.weights
        if w is None or w.size != nmorph:
            w = np.zeros(nmorph)
        weights[i] = np.broadcast_to(w, (nt, nmorph)).copy()
    if animation is not None:
        anim = doc.animations[animation]
        for c in anim.channels:
            val = sample_sampler(anim.samplers[c.sampler], times, rotation=c.path == "rotation")
            if c.path == "translation":
                tr[:, c.node] = val
            elif c.path == "rotation":
                rot[:, c.node] = val
            elif c.path == "scale":
                sc[:, c.node] = val
            elif c.path == "weights" and c.node in weights:
                weights[c.node] = val
    return tr, rot, sc, weights


def local_matrices(doc: GltfDocument, animation: int | None, times: Array) -> Array:
    """Local transforms ``parent_from_node`` (T, N, 4, 4) at ``times`` (nodes with a matrix keep it)."""
    tr, rot, sc, _ = sample_pose(doc, animation, np.atleast_1d(times))
    m = trs_matrices(tr, rot, sc)
    for i, nd in enumerate(doc.nodes):
        if nd.matrix is not None:
            m[:, i] = nd.matrix
    return m


def world_from_local(doc: GltfDocument, local: Array) -> Array:
    """World transforms (..., N, 4, 4) from local ones, chained down the hierarchy by :func:`animkit.rig.chain_transforms`
    (nodes taken in ``doc.order``, parents before children)."""
    order = np.asarray(doc.order, dtype=np.int64)
    if order.size == 0:
        return np.array(local, copy=True)
    rank = np.empty_like(order)
    rank[order] = np.arange(order.size)
    par = np.asarray(doc.parents, dtype=np.int64)[order]
    world = np.empty_like(local)
    world[..., order, :, :] = chain_transforms(np.where(par >= 0, rank[np.maximum(par, 0)], -1),
                                               local[..., order, :, :])
    return world


def morph(base: Array, deltas: Array | None, w: Array) -> Array:
    """``base + sum_k w_k delta_k``: base (V, 3), deltas (M, V, 3), weights (T, M) -> (T, V, 3)."""
    if deltas is None or deltas.shape[0] == 0:
        return np.broadcast_to(base, (w.shape[0], *base.shape)).copy()
    result: Array = base + np.einsum("tm,mvc->tvc", w, deltas)
    return result


def skin_vertices(vertices: Array, joints: NDArray[np.int64], weights: Array, skin_matrices: Array) -> Array:
    """Linear blend skinning (:func:`animkit.skinning.linear_blend_skinning`, the one skinning kernel): vertices
    (T, V, 3) (e.g. morphed per frame) or (V, 3), joints / weights (V, K), skin matrices (T, J, 4, 4) -> (T, V, 3).

    The weights are used as the file gives them (the reader renormalized them); a vertex with zero total weight
    keeps its input position.
    """
    from ..skinning import linear_blend_skinning

    return np.asarray(linear_blend_skinning(vertices, joints, weights, skin_matrices), dtype=np.float64)
    # blend the matrices per vertex (T, V, 3, 4), then apply; chunks over T bound the memory to ~32 MB
    nt = skin_matrices.shape[0]
    nv = joints.shape[0]
    out = np.empty((nt, nv, 3))
    step = max(1, (32 << 20) // max(1, nv * 96))
    for a in range(0, nt, step):
        s = skin_matrices[a : a + step, :, :3, :]
        m = np.zeros((s.shape[0], nv, 3, 4))
        for k in range(joints.shape[1]):
            m += weights[None, :, k, None, None] * s[:, joints[:, k]]
        v = vertices if vertices.ndim == 2 else vertices[a : a + step]
        sub = "vj" if v.ndim == 2 else "tvj"
        out[a : a + step] = np.einsum(f"tvij,{sub}->tvi", m[..., :3], v) + m[..., 3]
    none = weights.sum(axis=1) <= 0
    if none.any():
        v = np.broadcast_to(vertices, (nt, nv, 3))
        out[:, none] = v[:, none]
    return out
