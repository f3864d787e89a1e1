"""Linear blend skinning (the lecture's ``v'_i = sum_j w_ij P_j B_j^-1 v_i``) and the ``skin`` switch.

Skin matrices are ``pose_from_bind = P_j B_j^-1`` (..., J, 4, 4), acting on column vectors, translation in
``[..., :3, 3]``; the last row is ignored (affine transforms).  The numpy path blends the matrices with one
``scipy.sparse`` product ``W (V x J) @ M (J x 12 F)`` and applies them with one ``einsum``; the optional numba
path fuses both in one parallel loop.  A gather + ``einsum`` over (V, K, 3, 4) is avoided: it was 3-5x slower here.
"""

from __future__ import annotations

from typing import Any, Literal, overload

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import backend as _backend
from ..errors import InvalidInputError
from ._common import flat_frames, prepare
from .dqs import dual_quaternion_skinning
from .weights import SkinWeights

__all__ = ["LBS_KERNEL", "linear_blend_skinning", "skin"]

Method = Literal["lbs", "dqs"]

# numpy path: frames per chunk so that the blended (V, F, 12) block stays near 32 MB in float64
_BLOCK = 1 << 22

#: The compiled LBS family (:mod:`animkit.skinning._numba`); a unit of work is one vertex in one frame.
#: Measured by ``python benchmarks/run.py backend`` (5000 vertices, 4 influences of 31 bones, 100 frames,
#: float64) on the shared 2-core machine at load ~4.5: numpy 2.7e-7 s and numba 2.3e-8 s per unit, 3.5 s to
#: compile cold, 0.035 s to load from numba's disk cache beyond numba's runtime start (``backend.RUNTIME_SECONDS``, paid once per
#: process).
LBS_KERNEL = _backend.Kernel(
    name="skinning.lbs", module="animkit.skinning._numba", numpy_seconds=2.7e-7, numba_seconds=2.3e-8,
    compile_seconds=3.5, load_seconds=0.035, min_work=0.0)


@overload
def linear_blend_skinning(
    vertices: ArrayLike,
    joint_indices: SkinWeights,
    joint_weights: ArrayLike,
    skin_matrices: None = None,
    normals: None = None,
    *,
    backend: str | None = None,
) -> NDArray[Any]: ...
@overload
def linear_blend_skinning(
    vertices: ArrayLike,
    joint_indices: ArrayLike | SkinWeights,
    joint_weights: ArrayLike | None,
    skin_matrices: ArrayLike,
    normals: None = None,
    *,
    backend: str | None = None,
) -> NDArray[Any]: ...
@overload
def linear_blend_skinning(
    vertices: ArrayLike,
    joint_indices: ArrayLike | SkinWeights,
    joint_weights: ArrayLike | None,
    skin_matrices: ArrayLike,
    normals: ArrayLike,
    *,
    backend: str | None = None,
) -> tuple[NDArray[Any], NDArray[Any]]: ...
def linear_blend_skinning(
    vertices: ArrayLike,
    joint_indices: ArrayLike | SkinWeights,
    joint_weights: ArrayLike | None = None,
    skin_matrices: ArrayLike | None = None,
    normals: ArrayLike | None = None,
    *,
    backend: str | None = None,
) -> NDArray[Any] | tuple[NDArray[Any], NDArray[Any]]:
    """Deform bind-pose vertices by linear blend skinning: ``v'_i = sum_j w_ij (P_j B_j^-1) v_i``.

    Parameters
    ----------
    vertices : (..., V, 3) array_like
        Bind-pose positions (the same space the skin matrices map from; for glTF: the mesh's own space).  Leading
        dimensions (e.g. per-frame morphed vertices) broadcast against those of ``skin_matrices``.
    joint_indices : (V, K) int array_like or SkinWeights
        Joint of each influence slot, in ``[0, J)``.  A :class:`SkinWeights` may be passed instead of the two
        arrays: ``linear_blend_skinning(vertices, weights, skin_matrices[, normals])``.
    joint_weights : (V, K) array_like
        Non-negative weight of each slot.  They are used as given (the lecture's formula assumes they sum to 1 per
        vertex; see :meth:`SkinWeights.normalized`).  A vertex whose weights are all zero stays where it is.
    skin_matrices : (..., J, 4, 4) array_like
        ``pose_from_bind`` matrices ``P_j B_j^-1`` (glTF: ``world_from_joint @ inverseBindMatrix``), one stack per
        frame; only the top 3x4 block is used.
    normals : (..., V, 3) array_like, optional
        Bind-pose normals.  When given they are transformed by the inverse transpose of each vertex's blended 3x3
        matrix and renormalized (a vertex with a singular blend keeps its normal), and a pair is returned.
    backend : {"auto", "numpy", "numba"} or None
        ``"numba"`` uses the compiled kernel (raises :class:`MissingDependencyError` without numba), ``"numpy"``
        the scipy.sparse blend + einsum; ``"auto"`` lets :mod:`animkit.backend` decide (numba once it pays for
        its import and compilation); None reads ``ANIMKIT_BACKEND``.

    Returns
    -------
    positions : (..., V, 3) ndarray
        Deformed positions; the batch shape is the broadcast of the inputs' leading dimensions.  float32 when the
        vertices, matrices (and normals) are all float32, float64 otherwise.
    normals : (..., V, 3) ndarray
        Only when ``normals`` is given: unit deformed normals.
    """
    return _linear_blend_skinning(vertices, joint_indices, joint_weights, skin_matrices, normals, backend)


def _linear_blend_skinning(
    vertices: ArrayLike,
    joint_indices: ArrayLike | SkinWeights,
    joint_weights: ArrayLike | None,
    skin_matrices: ArrayLike | None,
    normals: ArrayLike | None,
    backend: str | None,
) -> NDArray[Any] | tuple[NDArray[Any], NDArray[Any]]:
    verts, weights, mats, nrm, batch, dtype = prepare(vertices, joint_indices, joint_weights, skin_matrices, normals)
    n_v = verts.shape[-2]
    n_j = mats.shape[-3]
    m12 = flat_frames(mats, batch, (n_j, 4, 4))[:, :, :3, :]  # (F, J, 3, 4)
    vf = flat_frames(verts, batch, (n_v, 3))
    nf = None if nrm is None else flat_frames(nrm, batch, (n_v, 3))
    if _backend.choose(LBS_KERNEL, m12.shape[0] * n_v, backend) == "numba":
        pos, nout = _lbs_numba(vf, nf, weights, m12, dtype)
    else:
        pos, nout = _lbs_numpy(vf, nf, weights, m12, dtype)
    pos = pos.reshape((*batch, n_v, 3))
    if nout is None:
        return pos
    return pos, nout.reshape((*batch, n_v, 3))


def _lbs_numba(
    vf: NDArray[Any], nf: NDArray[Any] | None, weights: SkinWeights, m12: NDArray[Any], dtype: Any
) -> tuple[NDArray[Any], NDArray[Any] | None]:
    from . import _numba

    n_f, n_j = m12.shape[:2]
    n_v = vf.shape[1]
    mats = np.ascontiguousarray(m12, dtype=dtype).reshape(n_f, n_j, 12)
    idx = weights.indices
    w = weights._cached_weights(dtype)
    vf = np.ascontiguousarray(vf, dtype=dtype)
    out = np.empty((n_f, n_v, 3), dtype=dtype)
    if n_v == 0 or n_f == 0:
        return out, None if nf is None else np.empty_like(out)
    if weights.n_influences == 0:
        out[...] = vf
        return out, None if nf is None else np.broadcast_to(nf, out.shape).copy()
    if nf is None:
        _numba.call("lbs_positions", n_f * n_v, vf, idx, w, mats, out)
        return out, None
    out_n = np.empty_like(out)
    _numba.call("lbs_positions_normals", n_f * n_v, vf, np.ascontiguousarray(nf, dtype=dtype), idx, w, mats, out,
                out_n)
    return out, out_n


def _lbs_numpy(
    vf: NDArray[Any], nf: NDArray[Any] | None, weights: SkinWeights, m12: NDArray[Any], dtype: Any
) -> tuple[NDArray[Any], NDArray[Any] | None]:
    n_f, n_j = m12.shape[:2]
    n_v = vf.shape[1]
    csr = weights._csr(np.dtype(dtype))
    zero = weights._zero_rows()
    # column layout per frame: [c, d] = M[d, c], so the blend of vertex i reshapes to (F, 4 columns, 3 rows)
    cols = np.ascontiguousarray(m12.transpose(1, 0, 3, 2), dtype=dtype).reshape(n_j, n_f * 12)
    out = np.empty((n_f, n_v, 3), dtype=dtype)
    out_n = None if nf is None else np.empty((n_f, n_v, 3), dtype=dtype)
    step = max(1, _BLOCK // max(1, 12 * n_v))
    one = np.ones((*vf.shape[:-1], 1), dtype=dtype)
    vh = np.concatenate([vf.astype(dtype, copy=False), one], axis=-1)  # (Fv, V, 4)
    for s in range(0, n_f, step):  # chunks of frames bound the memory, not a per-frame loop
        e = min(n_f, s + step)
        blend = np.asarray(csr @ cols[:, s * 12 : e * 12]).reshape(n_v, e - s, 4, 3)
        v_chunk = vh if vh.shape[0] == 1 else vh[s:e]
        if v_chunk.shape[0] == 1:
            out[s:e] = np.einsum("vfcd,vc->fvd", blend, v_chunk[0])
        else:
            out[s:e] = np.einsum("vfcd,fvc->fvd", blend, v_chunk)
        if nf is not None and out_n is not None:
            a0 = blend[:, :, 0, :].transpose(1, 0, 2)  # columns of the 3x3 part, (F, V, 3)
            a1 = blend[:, :, 1, :].transpose(1, 0, 2)
            a2 = blend[:, :, 2, :].transpose(1, 0, 2)
            n_chunk = nf if nf.shape[0] == 1 else nf[s:e]
            c12, c20, c01 = np.cross(a1, a2), np.cross(a2, a0), np.cross(a0, a1)
            # inverse transpose = cofactor / det; the cofactor columns are these cross products
            m = c12 * n_chunk[..., 0:1] + c20 * n_chunk[..., 1:2] + c01 * n_chunk[..., 2:3]
            det = np.einsum("fvi,fvi->fv", a0, c12)
            norm = np.sqrt(np.einsum("fvi,fvi->fv", m, m)) * np.where(det < 0, -1.0, 1.0).astype(dtype)
            good = norm != 0
            out_n[s:e] = np.where(
                good[..., None], m / np.where(good, norm, 1.0)[..., None], np.broadcast_to(n_chunk, m.shape)
            )
    if zero.any():
        out[:, zero] = np.broadcast_to(vf, out.shape)[:, zero]
        if nf is not None and out_n is not None:
            out_n[:, zero] = np.broadcast_to(nf, out.shape)[:, zero]
    return out, out_n


@overload
def skin(
    vertices: ArrayLike,
    weights: SkinWeights,
    skin_matrices: ArrayLike,
    *,
    normals: None = None,
    method: Method = "lbs",
    backend: str | None = None,
) -> NDArray[Any]: ...
@overload
def skin(
    vertices: ArrayLike,
    weights: SkinWeights,
    skin_matrices: ArrayLike,
    *,
    normals: ArrayLike,
    method: Method = "lbs",
    backend: str | None = None,
) -> tuple[NDArray[Any], NDArray[Any]]: ...
@overload
def skin(
    vertices: ArrayLike,
    weights: SkinWeights,
    skin_matrices: ArrayLike,
    *,
    normals: ArrayLike | None = None,
    method: Method = "lbs",
    backend: str | None = None,
) -> NDArray[Any] | tuple[NDArray[Any], NDArray[Any]]: ...
def skin(
    vertices: ArrayLike,
    weights: SkinWeights,
    skin_matrices: ArrayLike,
    *,
    normals: ArrayLike | None = None,
    method: Method = "lbs",
    backend: str | None = None,
) -> NDArray[Any] | tuple[NDArray[Any], NDArray[Any]]:
    """Skin ``vertices`` with ``weights`` by ``method="lbs"`` (linear blend) or ``"dqs"`` (dual quaternions).

    Same arguments and results as :func:`linear_blend_skinning` / :func:`dual_quaternion_skinning`: positions
    (..., V, 3), or (positions, normals) when ``normals`` is given.
    """
    if not isinstance(weights, SkinWeights):
        raise InvalidInputError(f"weights must be a SkinWeights, got {type(weights).__name__}")
    if method == "lbs":
        return _linear_blend_skinning(vertices, weights, None, skin_matrices, normals, backend)
    if method == "dqs":
        return dual_quaternion_skinning(vertices, weights, None, skin_matrices, normals, backend=backend)
    raise InvalidInputError(f"method must be 'lbs' or 'dqs', got {method!r}")
