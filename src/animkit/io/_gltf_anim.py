"""glTF animation sampling (STEP, LINEAR with slerp, CUBICSPLINE), node poses, world matrices, skinning.

All functions are vectorized over the query times; the only Python loops run over channels and over nodes in
parent-before-child order.  Sampling costs memory in proportion to ``times x nodes``, never at load: callers that
sample over a whole animation check :data:`MAX_SAMPLE_BYTES` first (:func:`check_sample_bytes`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from ..errors import InvalidInputError
from ..rig import chain_transforms
from ..rig.motion import MAX_SAMPLE_BYTES, check_sample_bytes, sample_limit
from ..splines import make
from ..transforms import matrix_from_quat, quat_normalize, quat_slerp

if TYPE_CHECKING:  # annotations only: the document types call these functions (rest and world matrices)
    from ._gltf_types import GltfDocument, GltfSampler

Array = NDArray[np.float64]

__all__ = [
    "MAX_SAMPLE_BYTES",
    "ancestor_from_node",
    "check_sample_bytes",
    "local_from_trs",
    "local_matrices",
    "pose_bytes",
    "sample_limit",
    "sample_pose",
    "sample_sampler",
    "skin_vertices",
    "trs_matrices",
    "world_from_local",
]

def pose_bytes(doc: GltfDocument, n_times: int) -> int:
    """Bytes of :func:`sample_pose` at ``n_times`` times: node TRS (80 per node) and morph weights, per time."""
    n_morph = sum(doc.meshes[nd.mesh].primitives[0].n_targets for nd in doc.nodes if nd.mesh is not None)
    return int(n_times) * (8 + 80 * len(doc.nodes) + 8 * n_morph)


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


def _sampler_curve(s: GltfSampler) -> Any:
    """The sampler's curve through the one curve core, built once per sampler whose arrays are read-only (as
    the reader leaves them: keys cannot change under the cached curve); a sampler with writable arrays gets a
    fresh curve each call."""
    hit = s.__dict__.get("_curve")
    if hit is not None:
        return hit
    tk, v = s.input, s.output
    if s.interpolation == "CUBICSPLINE" and tk.size > 1:
        assert s.in_tangents is not None and s.out_tangents is not None
        curve = make("hermite", tk, v, tangents=s.out_tangents, in_tangents=s.in_tangents)
    else:
        curve = make("step" if s.interpolation == "STEP" else "linear", tk, v)
    arrays = (tk, v, s.in_tangents, s.out_tangents)
    if all(a is None or not a.flags.writeable for a in arrays):
        object.__setattr__(s, "_curve", curve)  # a cache beside the frozen fields (not part of eq or repr)
    return curve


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
    out = _sampler_curve(s)(t)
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
    return local_from_trs(doc, tr, rot, sc)


def local_from_trs(doc: GltfDocument, tr: Array, rot: Array, sc: Array) -> Array:
    """Local transforms (..., N, 4, 4) of node TRS (..., N, 3 | 4 | 3) (nodes with a matrix keep it)."""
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


def ancestor_from_node(doc: GltfDocument, local: Array, nodes: Any, ancestors: Any) -> Array:
    """``ancestor_from_node`` (..., K, 4, 4): the product of the local transforms (..., N, 4, 4) on the path below
    each ancestor down to its node (``ancestors[k] = -1``: from the scene root, i.e. the node's world matrix).

    Never inverts a matrix, so a zero scale above or on the path (a valid pose) gives the exact, singular
    product where ``solve(world[ancestor], world[node])`` would fail.  Each ancestor must be an ancestor of its
    node (or -1).
    """
    out = np.empty((*local.shape[:-3], len(nodes), 4, 4))
    for k, (node, top) in enumerate(zip(nodes, ancestors)):
        m = local[..., int(node), :, :]
        p = int(doc.parents[int(node)])
        while p != int(top) and p >= 0:
            m = local[..., p, :, :] @ m
            p = int(doc.parents[p])
        if p != int(top):
            raise InvalidInputError(f"node {top} is not an ancestor of node {node}")
        out[..., k, :, :] = m
    return out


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
