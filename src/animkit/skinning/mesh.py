"""Triangle-mesh helpers for skinning and painting: vertex adjacency (CSR) and area-weighted vertex normals."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._shapes import as_float_array
from ..errors import InvalidInputError

__all__ = ["check_triangles", "vertex_adjacency", "vertex_normals"]


def check_triangles(triangles: ArrayLike, n_vertices: int | None = None, name: str = "triangles") -> NDArray[np.intp]:
    """Validate triangle indices (T, 3) (integers in ``[0, n_vertices)``) and return them as an intp array."""
    t = np.asarray(triangles)
    if t.size == 0:
        return np.zeros((0, 3), dtype=np.intp)
    if t.ndim != 2 or t.shape[1] != 3:
        raise InvalidInputError(f"{name} must have shape (T, 3), got {t.shape}")
    if not np.issubdtype(t.dtype, np.integer):
        raise InvalidInputError(f"{name} must hold integer vertex indices, got dtype {t.dtype}")
    if t.min() < 0 or (n_vertices is not None and t.max() >= n_vertices):
        bad = np.argwhere((t < 0) | (t >= (n_vertices if n_vertices is not None else np.iinfo(np.int64).max)))[0]
        raise InvalidInputError(
            f"{name} must index vertices in [0, {n_vertices}); {name}[{bad[0]}, {bad[1]}]={t[tuple(bad)]}"
        )
    return t.astype(np.intp, copy=False)


def vertex_adjacency(triangles: ArrayLike, n_vertices: int | None = None) -> Any:
    """Symmetric vertex adjacency of a triangle mesh as a (V, V) ``scipy.sparse.csr_array`` of ones.

    Vertices ``u != v`` are neighbours when they share a triangle edge; the diagonal is empty.  ``n_vertices``
    defaults to ``triangles.max() + 1``; isolated vertices have empty rows.
    """
    import scipy.sparse as sp

    t = check_triangles(triangles, n_vertices)
    n = int(n_vertices if n_vertices is not None else (t.max() + 1 if t.size else 0))
    i = np.concatenate([t[:, 0], t[:, 1], t[:, 2], t[:, 1], t[:, 2], t[:, 0]])
    j = np.concatenate([t[:, 1], t[:, 2], t[:, 0], t[:, 0], t[:, 1], t[:, 2]])
    keep = i != j  # degenerate triangles (repeated index) add no self loops
    adj = sp.csr_array((np.ones(int(keep.sum())), (i[keep], j[keep])), shape=(n, n))
    adj.sum_duplicates()
    adj.data[:] = 1.0
    return adj


def vertex_normals(vertices: ArrayLike, triangles: ArrayLike) -> NDArray[np.float64]:
    """Area-weighted unit vertex normals of a triangle mesh, batched over leading dimensions.

    Parameters
    ----------
    vertices : (..., V, 3) array_like
        Positions (e.g. one mesh per frame).
    triangles : (T, 3) int array_like
        Counter-clockwise triangles (right-hand rule gives the outward normal).

    Returns
    -------
    (..., V, 3) ndarray
        Sum of the (un-normalized, i.e. area-weighted) face normals around each vertex, normalized.  Vertices in
        no triangle, or whose face normals cancel, get (0, 0, 0).
    """
    import scipy.sparse as sp

    p = as_float_array("vertices", vertices, trailing=(None, 3), min_ndim=2)
    n_v = p.shape[-2]
    t = check_triangles(triangles, n_v)
    batch = p.shape[:-2]
    if t.shape[0] == 0 or n_v == 0:  # no triangles: every vertex is in none (reshape(0, -1) would fail below)
        return np.zeros((*batch, n_v, 3))
    pf = p.reshape(-1, n_v, 3)
    face = np.cross(pf[:, t[:, 1]] - pf[:, t[:, 0]], pf[:, t[:, 2]] - pf[:, t[:, 0]])  # (F, T, 3), |.| = 2 area
    n_t = t.shape[0]
    inc = sp.csr_array(
        (np.ones(3 * n_t), (t.T.ravel(), np.tile(np.arange(n_t), 3))), shape=(n_v, n_t)
    )  # vertex x triangle incidence
    acc = np.asarray(inc @ face.transpose(1, 0, 2).reshape(n_t, -1)).reshape(n_v, -1, 3).transpose(1, 0, 2)
    norm = np.linalg.norm(acc, axis=-1, keepdims=True)
    out = np.divide(acc, norm, out=np.zeros_like(acc), where=norm > 1e-300)
    result: NDArray[np.float64] = out.reshape((*batch, n_v, 3))
    return result
