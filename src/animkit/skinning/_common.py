"""Argument handling shared by linear blend and dual-quaternion skinning (validation, frame flattening)."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._shapes import as_float_array, broadcast_shapes
from ..errors import InvalidInputError
from .weights import SkinWeights

__all__ = ["flat_frames", "prepare"]


def _float_dtype(*arrays: Any) -> Any:
    """float32 when every array already is float32, float64 otherwise."""
    if all(isinstance(a, np.ndarray) and a.dtype == np.float32 for a in arrays if a is not None):
        return np.float32
    return np.float64


def prepare(
    vertices: ArrayLike,
    joint_indices: ArrayLike | SkinWeights,
    joint_weights: ArrayLike | None,
    skin_matrices: ArrayLike | None,
    normals: ArrayLike | None,
) -> tuple[NDArray[Any], SkinWeights, NDArray[Any], NDArray[Any] | None, tuple[int, ...], Any]:
    """Validate the shared arguments of LBS / DQS; returns (verts, weights, mats, normals, batch, dtype)."""
    if isinstance(joint_indices, SkinWeights):
        weights = joint_indices
        if joint_weights is not None:  # called as f(vertices, weights, skin_matrices[, normals])
            if skin_matrices is not None:
                if normals is not None:
                    raise InvalidInputError("normals given twice (positionally and by keyword)")
                normals = skin_matrices
            skin_matrices = joint_weights
    else:
        weights = None
    if skin_matrices is None:
        raise InvalidInputError("skin_matrices (..., J, 4, 4) is required")
    dtype = _float_dtype(vertices, skin_matrices, normals)
    verts = as_float_array("vertices", vertices, trailing=(None, 3), min_ndim=2, dtype=dtype)
    mats = as_float_array("skin_matrices", skin_matrices, trailing=(None, 4, 4), min_ndim=3, dtype=dtype)
    n_joints = mats.shape[-3]
    if weights is None:
        if joint_weights is None:
            raise InvalidInputError("joint_weights (V, K) is required with joint_indices")
        idx = np.asarray(joint_indices)
        if idx.ndim == 1:
            idx = idx[:, None]
        w = np.asarray(joint_weights)
        if w.ndim == 1:
            w = w[:, None]
        if idx.size and (idx.min() < 0 or idx.max() >= n_joints):
            bad = np.argwhere((idx < 0) | (idx >= n_joints))[0]
            raise InvalidInputError(
                f"joint_indices must lie in [0, {n_joints}) (J from skin_matrices {mats.shape}); "
                f"joint_indices[{', '.join(map(str, bad))}]={idx[tuple(bad)]}"
            )
        weights = SkinWeights._view(idx, w, n_joints)  # no copies: it does not outlive this call
    elif weights.n_joints > n_joints:
        raise InvalidInputError(
            f"skin_matrices has {n_joints} joints {mats.shape} but the weights refer to {weights.n_joints}"
        )
    elif weights.n_joints < n_joints:
        weights = SkinWeights._view(weights.indices, weights.weights, n_joints)
    n_v = verts.shape[-2]
    if weights.n_vertices != n_v:
        raise InvalidInputError(f"weights cover {weights.n_vertices} vertices but vertices has shape {verts.shape}")
    nrm = None
    if normals is not None:
        nrm = as_float_array("normals", normals, trailing=(None, 3), min_ndim=2, dtype=dtype)
        if nrm.shape[-2] != n_v:
            raise InvalidInputError(f"normals must have shape (..., {n_v}, 3), got {nrm.shape}")
    shapes: dict[str, tuple[int, ...]] = {"vertices": verts.shape[:-2], "skin_matrices": mats.shape[:-3]}
    if nrm is not None:
        shapes["normals"] = nrm.shape[:-2]
    batch = broadcast_shapes(**shapes)
    return verts, weights, mats, nrm, batch, dtype


def flat_frames(a: NDArray[Any], batch: tuple[int, ...], item: tuple[int, ...]) -> NDArray[Any]:
    """``a`` (b..., *item) as (F, *item) over the broadcast ``batch``, or (1, *item) when it has no batch dims."""
    if a.ndim == len(item):
        return a[None]
    return np.ascontiguousarray(np.broadcast_to(a, batch + item)).reshape((-1, *item))
