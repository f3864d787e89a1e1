"""Dual-quaternion skinning (Kavan et al. 2007): blend rigid transforms as unit dual quaternions.

Linear blending of matrices shrinks a limb that twists (the "candy wrapper"): halfway between 0 and 180 degrees
of twist the blended matrix is singular.  Blending dual quaternions instead yields a rigid transform for every
vertex.  Each skin matrix ``M_j = [A_j | t_j]`` is split by a polar decomposition ``A_j = R_j S_j`` (rotation times
symmetric stretch); ``R_j, t_j`` become a unit dual quaternion ``q_j + eps * 0.5 (t_j, 0) q_j``, the stretches are
blended linearly and applied first (Kavan et al. 2008, "scale and shear"), so rigid rigs get pure DQS and scaled
ones stay reasonable.  ``q`` and ``-q`` are the same rotation: every influence is flipped into the hemisphere of the
vertex's dominant influence (the pivot) before blending.
"""

from __future__ import annotations

from typing import Any, overload

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import backend as _backend
from ..transforms.quaternion import quat_from_matrix, quat_multiply
from ._common import flat_frames, prepare
from .weights import SkinWeights

__all__ = ["DQS_KERNEL", "dual_quaternion_skinning"]

#: The compiled DQS family (:mod:`animkit.skinning._numba`); a unit of work is one vertex in one frame.
#: Measured by ``python benchmarks/run.py backend`` (5000 vertices, 4 influences of 31 bones, 20 frames) on the
#: shared 2-core machine at load ~4.5: numpy 7.5e-7 s and numba 8.2e-8 s per unit, 6.0 s to compile cold,
#: 0.07 s to load from numba's disk cache beyond numba's runtime start (``backend.RUNTIME_SECONDS``, paid once per
#: process).
DQS_KERNEL = _backend.Kernel(
    name="skinning.dqs", module="animkit.skinning._numba", numpy_seconds=7.5e-7, numba_seconds=8.2e-8,
    compile_seconds=6.0, load_seconds=0.07, min_work=0.0)

# frames per chunk so that the (F, V, K, 8) gather stays near 32 MB
_BLOCK = 1 << 22


def _polar(a: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """A = R S with R a rotation (det +1) and S symmetric, for (..., 3, 3) stacks (S has det sign of A)."""
    u, sig, vt = np.linalg.svd(a)
    d = np.sign(np.linalg.det(u @ vt))
    d = np.where(d == 0, 1.0, d)
    u = u.copy()
    u[..., :, 2] *= d[..., None]
    sig = sig.copy()
    sig[..., 2] *= d
    r = u @ vt
    s = np.swapaxes(vt, -1, -2) @ (sig[..., :, None] * vt)
    return r, s


def _dq_from_matrices(m: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64] | None]:
    """Unit dual quaternions (..., 8) = (real xyzw, dual xyzw) of (..., 3, 4) blocks, and the stretches or None."""
    a = m[..., :3, :3]
    t = m[..., :3, 3]
    eye = np.eye(3)
    scale = None
    if np.abs(np.swapaxes(a, -1, -2) @ a - eye).max(initial=0.0) > 1e-9 or (np.linalg.det(a) < 0).any():
        r, s = _polar(a)
        scale = s if np.abs(s - eye).max(initial=0.0) > 1e-9 else None
    else:
        r = a
    qr = quat_from_matrix(r)
    tq = np.concatenate([t, np.zeros((*t.shape[:-1], 1))], axis=-1)
    qd = 0.5 * quat_multiply(tq, qr)
    return np.concatenate([qr, qd], axis=-1), scale


@overload
def dual_quaternion_skinning(
    vertices: ArrayLike,
    joint_indices: SkinWeights,
    joint_weights: ArrayLike,
    skin_matrices: None = None,
    normals: None = None,
    *,
    backend: str | None = None,
) -> NDArray[Any]: ...
@overload
def dual_quaternion_skinning(
    vertices: ArrayLike,
    joint_indices: ArrayLike | SkinWeights,
    joint_weights: ArrayLike | None,
    skin_matrices: ArrayLike,
    normals: None = None,
    *,
    backend: str | None = None,
) -> NDArray[Any]: ...
@overload
def dual_quaternion_skinning(
    vertices: ArrayLike,
    joint_indices: ArrayLike | SkinWeights,
    joint_weights: ArrayLike | None,
    skin_matrices: ArrayLike,
    normals: ArrayLike,
    *,
    backend: str | None = None,
) -> tuple[NDArray[Any], NDArray[Any]]: ...
@overload
def dual_quaternion_skinning(
    vertices: ArrayLike,
    joint_indices: ArrayLike | SkinWeights,
    joint_weights: ArrayLike | None = None,
    skin_matrices: ArrayLike | None = None,
    normals: ArrayLike | None = None,
    *,
    backend: str | None = None,
) -> NDArray[Any] | tuple[NDArray[Any], NDArray[Any]]: ...
def dual_quaternion_skinning(
    vertices: ArrayLike,
    joint_indices: ArrayLike | SkinWeights,
    joint_weights: ArrayLike | None = None,
    skin_matrices: ArrayLike | None = None,
    normals: ArrayLike | None = None,
    *,
    backend: str | None = None,
) -> NDArray[Any] | tuple[NDArray[Any], NDArray[Any]]:
    """Deform bind-pose vertices by dual-quaternion skinning.

    Same arguments and results as :func:`~animkit.skinning.linear_blend_skinning` (``SkinWeights`` accepted in
    place of the index/weight arrays, batch dimensions broadcast, vertices with zero total weight stay put, a pair
    ``(positions, normals)`` when ``normals`` is given, ``backend`` "auto" | "numpy" | "numba").  Computed in
    float64, returned in the inputs' dtype.

    Notes
    -----
    Per vertex, ``b = sum_k w_k s_k dq_{j_k}`` with ``s_k = sign(<q_{j_k}, q_pivot>)`` (0 counts as +1), the
    pivot being the influence with the largest weight; ``b`` is divided by the norm of its real part and applied
    as ``v' = q v q* + 2 (w_r d - w_d r + r x d)``.  Where a skin matrix is not rigid, its stretch ``S_j`` (polar
    decomposition) is blended linearly and applied before the dual quaternion (normals: by its inverse transpose).
    For rigid matrices two influences at equal weight and ``theta`` apart give the ``theta / 2`` rotation about
    the blended axis, so a twisted cylinder keeps its radius where LBS collapses it.
    """
    verts, weights, mats, nrm, batch, dtype = prepare(vertices, joint_indices, joint_weights, skin_matrices, normals)
    n_v = verts.shape[-2]
    n_j = mats.shape[-3]
    m34 = flat_frames(mats, batch, (n_j, 4, 4))[:, :, :3, :].astype(np.float64)
    vf = flat_frames(verts, batch, (n_v, 3)).astype(np.float64)
    nf = None if nrm is None else flat_frames(nrm, batch, (n_v, 3)).astype(np.float64)
    n_f = m34.shape[0]
    dq, stretch = _dq_from_matrices(m34)  # (F, J, 8), (F, J, 3, 3) or None
    idx = weights.indices
    w = weights.weights.astype(np.float64)
    zero = weights._zero_rows()
    choice = _backend.choose(DQS_KERNEL, n_f * n_v, backend)  # validates ``backend`` in every case
    if weights.n_influences and n_v and choice == "numba":
        out, out_n = _dqs_numba(vf, nf, weights, dq, stretch)
        return _finish(out, out_n, batch, n_v, dtype)
    pivot = idx[np.arange(n_v), np.argmax(w, axis=1)] if weights.n_influences else np.zeros(n_v, np.int32)
    out = np.empty((n_f, n_v, 3))
    out_n = None if nf is None else np.empty((n_f, n_v, 3))
    step = max(1, _BLOCK // max(1, 8 * n_v * max(1, weights.n_influences)))
    for s in range(0, n_f, step):  # frame chunks bound the memory
        e = min(n_f, s + step)
        g = dq[s:e][:, idx]  # (Fc, V, K, 8)
        piv = dq[s:e][:, pivot, :4]  # (Fc, V, 4)
        sign = np.where(np.einsum("fvki,fvi->fvk", g[..., :4], piv) < 0, -1.0, 1.0)
        b = np.einsum("vk,fvk,fvki->fvi", w, sign, g)
        nr = np.linalg.norm(b[..., :4], axis=-1, keepdims=True)
        ok = nr[..., 0] > 1e-12
        b = np.where(ok[..., None], b / np.where(ok, nr[..., 0], 1.0)[..., None], [0, 0, 0, 1, 0, 0, 0, 0])
        r, d = b[..., :4], b[..., 4:]
        p = vf if vf.shape[0] == 1 else vf[s:e]
        n_chunk = None if nf is None else (nf if nf.shape[0] == 1 else nf[s:e])
        if stretch is not None:
            sb = np.einsum("vk,fvkij->fvij", w, stretch[s:e][:, idx])  # blended stretch, (Fc, V, 3, 3)
            sb = np.where(zero[None, :, None, None], np.eye(3), sb)
            p = np.einsum("fvij,fvj->fvi", sb, np.broadcast_to(p, (e - s, n_v, 3)))
            if n_chunk is not None:
                cof = np.linalg.inv(np.where(np.abs(np.linalg.det(sb))[..., None, None] > 1e-300, sb, np.eye(3)))
                n_chunk = np.einsum("fvji,fvj->fvi", cof, np.broadcast_to(n_chunk, (e - s, n_v, 3)))
        rv, rw = r[..., :3], r[..., 3:]
        dv, dw = d[..., :3], d[..., 3:]
        trans = 2.0 * (rw * dv - dw * rv + np.cross(rv, dv))
        out[s:e] = _rotate(rv, rw, p) + trans
        if n_chunk is not None and out_n is not None:
            nn = _rotate(rv, rw, n_chunk)
            ln = np.linalg.norm(nn, axis=-1, keepdims=True)
            out_n[s:e] = np.divide(nn, ln, out=np.broadcast_to(n_chunk, nn.shape).copy(), where=ln > 1e-300)
    if zero.any():
        out[:, zero] = np.broadcast_to(vf, out.shape)[:, zero]
        if nf is not None and out_n is not None:
            out_n[:, zero] = np.broadcast_to(nf, out.shape)[:, zero]
    return _finish(out, out_n, batch, n_v, dtype)


def _finish(
    out: NDArray[np.float64], out_n: NDArray[np.float64] | None, batch: tuple[int, ...], n_v: int, dtype: Any
) -> NDArray[Any] | tuple[NDArray[Any], NDArray[Any]]:
    pos = out.astype(dtype, copy=False).reshape((*batch, n_v, 3))
    if out_n is None:
        return pos
    return pos, out_n.astype(dtype, copy=False).reshape((*batch, n_v, 3))


def _dqs_numba(
    vf: NDArray[np.float64],
    nf: NDArray[np.float64] | None,
    weights: SkinWeights,
    dq: NDArray[np.float64],
    stretch: NDArray[np.float64] | None,
) -> tuple[NDArray[np.float64], NDArray[np.float64] | None]:
    from . import _numba

    n_f, n_j = dq.shape[:2]
    n_v = vf.shape[1]
    out = np.empty((n_f, n_v, 3))
    out_n = None if nf is None else np.empty((n_f, n_v, 3))
    st = np.zeros((0, n_j, 9)) if stretch is None else np.ascontiguousarray(stretch.reshape(n_f, n_j, 9))
    _numba.call(
        "dqs",
        n_f * n_v,
        np.ascontiguousarray(vf),
        np.zeros((0, n_v, 3)) if nf is None else np.ascontiguousarray(nf),
        weights.indices,
        weights._cached_weights(np.float64),
        np.ascontiguousarray(dq),
        st,
        out,
        np.empty((0, n_v, 3)) if out_n is None else out_n,
    )
    return out, out_n


def _rotate(u: NDArray[np.float64], w: NDArray[np.float64], v: NDArray[np.float64]) -> NDArray[np.float64]:
    """Rotate v by the unit quaternion (u, w) (broadcasting)."""
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)
