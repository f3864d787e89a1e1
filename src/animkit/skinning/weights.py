"""Skin weights: the sparse :class:`SkinWeights` container and the lecture's capsule weights.

A vertex ``i`` carries up to ``K`` influences stored as padded arrays ``indices`` (V, K) and ``weights`` (V, K);
unused slots have joint index 0 and weight 0 (the glTF ``JOINTS_0`` / ``WEIGHTS_0`` convention).  Slots are sorted
by decreasing weight (ties: lower joint index first) when animkit builds them, so slot 0 is the dominant joint.

Capsule weights follow the lecture: ``d_ij`` is the distance of vertex ``i`` to the closest point of bone ``j``'s
bind-pose segment ``a_j -> b_j`` (``t = <p-a, b-a> / <b-a, b-a>`` clipped to [0, 1]), ``w_hat = max(0, r - d) / r``
and the weights are ``w_hat`` normalized per vertex.  Only the ``k`` largest are kept and renormalized.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import backend as _backend
from .._shapes import as_float_array
from ..errors import AnimkitWarning, InvalidInputError

__all__ = [
    "CAPSULE_KERNEL",
    "SkinWeights",
    "UncoveredVertexWarning",
    "capsule_weights",
    "limit_influences",
    "segment_distance",
    "skeleton_capsule_weights",
]

Fallback = Literal["nearest", "none", "error"]

#: The compiled capsule-weights family (:mod:`animkit.skinning._numba`: Morton codes and the culled top-k pass); a
#: unit of work is one vertex x bone pair.  Measured by ``python benchmarks/run.py backend`` (20000 vertices in
#: the bind-pose box of the 31-bone CMU skeleton, radius 3) on the shared 2-core machine at load ~4.5: numpy
#: 3.9e-8 s and numba 1.5e-8 s per pair, 9.7 s to compile cold, 0.05 s to load from numba's disk
#: cache beyond numba's runtime start (``backend.RUNTIME_SECONDS``, paid once per process).
CAPSULE_KERNEL = _backend.Kernel(
    name="skinning.capsule", module="animkit.skinning._numba", numpy_seconds=3.9e-8, numba_seconds=1.5e-8,
    compile_seconds=9.7, load_seconds=0.05, min_work=0.0)
# Vertices per chunk in the dense (fallback / reference) distance computations: bounds temporaries to ~30 MB.
_CHUNK = 16384


class UncoveredVertexWarning(AnimkitWarning):
    """Some vertices lie inside no bone capsule; ``count`` says how many, the message says what was done."""

    def __init__(self, message: str, count: int) -> None:
        super().__init__(message)
        self.count = count


def _readonly(a: NDArray[Any]) -> NDArray[Any]:
    a = np.array(a, copy=True)
    a.setflags(write=False)
    return a


def _validated(indices: Any, weights: Any, n_joints: Any) -> tuple[NDArray[np.int32], NDArray[Any], int]:
    """Check and convert the three fields of :class:`SkinWeights` (no copies unless a conversion needs one)."""
    idx = np.asarray(indices)
    if idx.ndim != 2:
        raise InvalidInputError(f"indices must have shape (V, K), got {idx.shape}")
    if idx.size and not np.issubdtype(idx.dtype, np.integer):
        if not np.issubdtype(idx.dtype, np.floating) or not np.all(np.mod(idx, 1) == 0):
            raise InvalidInputError(f"indices must be integers, got dtype {idx.dtype}")
    w = np.asarray(weights)
    if not np.issubdtype(w.dtype, np.floating) or w.dtype not in (np.float32, np.float64):
        w = as_float_array("weights", w, finite=False)
    if w.shape != idx.shape:
        raise InvalidInputError(f"weights must have the shape of indices {idx.shape}, got {w.shape}")
    try:
        n = int(n_joints)
    except (TypeError, ValueError) as err:
        raise InvalidInputError(f"n_joints must be a positive integer, got {n_joints!r}") from err
    if n < 1 or n != n_joints:
        raise InvalidInputError(f"n_joints must be a positive integer, got {n_joints!r}")
    if idx.size:
        lo, hi = int(idx.min()), int(idx.max())
        if lo < 0 or hi >= n:
            bad = np.argwhere((idx < 0) | (idx >= n))[0]
            raise InvalidInputError(f"indices must lie in [0, {n}); indices[{bad[0]}, {bad[1]}]={idx[tuple(bad)]}")
        if not np.isfinite(w).all():
            bad = np.argwhere(~np.isfinite(w))[0]
            raise InvalidInputError(f"weights must be finite; weights[{bad[0]}, {bad[1]}]={float(w[tuple(bad)])}")
        if (w < 0).any():
            bad = np.argwhere(w < 0)[0]
            raise InvalidInputError(
                f"weights must be non-negative; weights[{bad[0]}, {bad[1]}]={float(w[tuple(bad)])}"
            )
    return idx.astype(np.int32, copy=False), w, n


@dataclass(frozen=True, eq=False)
class SkinWeights:
    """Per-vertex joint influences in padded sparse form.

    Parameters
    ----------
    indices : (V, K) int array
        Joint index of each slot, in ``[0, n_joints)``; unused slots hold 0 with weight 0.  Stored as int32.
    weights : (V, K) float array
        Non-negative, finite weight of each slot (float64 or float32, kept as given; other types become float64).
        Weights are *not* required to sum to 1 (see :meth:`normalized`); a joint may appear in several slots, its
        weights then add up.
    n_joints : int
        Number of joints J of the skin (columns of the dense / CSR form).

    The arrays are copied and made read-only.  Build one from a dense (V, J) matrix with :meth:`from_dense`, or
    with :func:`capsule_weights`.
    """

    indices: NDArray[np.int32]
    weights: NDArray[np.floating[Any]]
    n_joints: int
    _cache: dict[Any, Any] = field(default_factory=dict, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        idx, w, n_joints = _validated(self.indices, self.weights, self.n_joints)
        object.__setattr__(self, "indices", _readonly(idx))
        object.__setattr__(self, "weights", _readonly(w))
        object.__setattr__(self, "n_joints", n_joints)

    @classmethod
    def _view(cls, indices: ArrayLike, weights: ArrayLike, n_joints: int) -> SkinWeights:
        """Validated like the constructor but without copies (for short-lived internal use by the kernels)."""
        idx, w, n = _validated(indices, weights, n_joints)
        obj = object.__new__(cls)
        object.__setattr__(obj, "indices", idx)
        object.__setattr__(obj, "weights", w)
        object.__setattr__(obj, "n_joints", n)
        object.__setattr__(obj, "_cache", {})
        return obj

    def __repr__(self) -> str:
        return (f"SkinWeights(n_vertices={self.n_vertices}, n_influences={self.n_influences}, "
                f"n_joints={self.n_joints}, dtype={self.weights.dtype})")

    # ------------------------------------------------------------------ properties and conversions
    @property
    def n_vertices(self) -> int:
        """Number of vertices V."""
        return int(self.indices.shape[0])

    @property
    def n_influences(self) -> int:
        """Number of slots K per vertex."""
        return int(self.indices.shape[1])

    def total(self) -> NDArray[np.floating[Any]]:
        """Sum of the weights of each vertex, shape (V,)."""
        return np.asarray(self.weights.sum(axis=1))

    def to_dense(self, dtype: Any = None) -> NDArray[np.floating[Any]]:
        """Dense (V, J) weight matrix (repeated joints of a vertex add up); ``dtype`` defaults to the weights'."""
        out = np.zeros((self.n_vertices, self.n_joints), dtype=dtype or self.weights.dtype)
        rows = np.broadcast_to(np.arange(self.n_vertices)[:, None], self.indices.shape)
        np.add.at(out, (rows, self.indices), self.weights)
        return out

    def to_csr(self, dtype: Any = None) -> Any:
        """(V, J) ``scipy.sparse.csr_array`` with zero weights dropped and repeated joints summed (a new copy)."""

        m = self._csr(np.dtype(dtype or self.weights.dtype)).copy()
        m.sum_duplicates()
        m.eliminate_zeros()
        return m

    def _csr(self, dtype: np.dtype[Any]) -> Any:
        """Cached CSR view of the padded arrays (explicit zeros kept, duplicates not summed) for the kernels."""
        key = ("csr", dtype.str)
        m = self._cache.get(key)
        if m is None:
            import scipy.sparse as sp

            v, k = self.indices.shape
            m = sp.csr_array(
                (self.weights.astype(dtype).ravel(), self.indices.ravel(), np.arange(0, v * k + 1, k, dtype=np.int64)),
                shape=(v, self.n_joints),
            )
            self._cache[key] = m
        return m

    def _cached_weights(self, dtype: Any) -> NDArray[np.floating[Any]]:
        """Contiguous weights in ``dtype`` (cached), for the compiled kernels."""
        key = ("w", np.dtype(dtype).str)
        w = self._cache.get(key)
        if w is None:
            w = np.ascontiguousarray(self.weights, dtype=dtype)
            self._cache[key] = w
        return w

    def _zero_rows(self) -> NDArray[np.bool_]:
        """Cached mask (V,) of vertices whose weights sum to zero."""
        m = self._cache.get("zero")
        if m is None:
            m = np.asarray(~(self.weights > 0).any(axis=1))
            self._cache["zero"] = m
        return np.asarray(m)

    def astype(self, dtype: Any) -> SkinWeights:
        """Copy with the weights converted to ``dtype`` (float32 or float64)."""
        return SkinWeights(self.indices, np.asarray(self.weights, dtype=dtype), self.n_joints)

    def normalized(self) -> SkinWeights:
        """Copy whose weights sum to 1 per vertex; vertices with zero total weight stay all-zero."""
        tot = self.total()
        scale = np.divide(1.0, tot, out=np.zeros_like(tot), where=tot > 0)
        return SkinWeights(self.indices, self.weights * scale[:, None], self.n_joints)

    @classmethod
    def from_dense(cls, dense: ArrayLike, k: int | None = None, *, normalize: bool = False) -> SkinWeights:
        """Padded form of a dense (V, J) weight matrix.

        Parameters
        ----------
        dense : (V, J) array_like
            Non-negative finite weights.
        k : int, optional
            Slots per vertex; defaults to the largest number of non-zero weights in a row (at least 1).  When a row
            has more non-zero weights than ``k``, the ``k`` largest are kept (ties: lower joint index first).
        normalize : bool
            Renormalize the kept weights to sum to 1 per vertex (rows that are all zero stay zero).
        """
        w = as_float_array("dense", dense)
        if w.ndim != 2:
            raise InvalidInputError(f"dense must have shape (V, J), got {w.shape}")
        if (w < 0).any():
            bad = np.argwhere(w < 0)[0]
            raise InvalidInputError(f"dense must be non-negative; dense[{bad[0]}, {bad[1]}]={float(w[tuple(bad)])}")
        v, j = w.shape
        nnz = (w > 0).sum(axis=1)
        if k is None:
            k = max(1, int(nnz.max()) if v else 1)
        k = _check_k(k)
        cand_idx = np.broadcast_to(np.arange(j, dtype=np.int32), (v, j))
        idx, wk = _top_k(cand_idx, w, k)
        out = cls(idx, wk, j)
        return out.normalized() if normalize else out


def _check_k(k: Any) -> int:
    if isinstance(k, bool) or not isinstance(k, int | np.integer) or k < 1:
        raise InvalidInputError(f"k must be a positive integer, got {k!r}")
    return int(k)


def _top_k(
    cand_idx: NDArray[Any], cand_w: NDArray[np.floating[Any]], k: int
) -> tuple[NDArray[np.int32], NDArray[np.floating[Any]]]:
    """Keep the ``k`` largest candidates per row, sorted by decreasing weight; pad with (index 0, weight 0).

    Candidates must be listed in increasing joint order within a row (the stable sort then breaks ties on the
    lower joint index); entries with weight <= 0 are never kept.
    """
    v, c = cand_w.shape
    order = np.argsort(-cand_w, axis=1, kind="stable")[:, :k]
    w = np.take_along_axis(cand_w, order, axis=1)
    idx = np.take_along_axis(np.asarray(cand_idx), order, axis=1).astype(np.int32)
    if c < k:
        w = np.concatenate([w, np.zeros((v, k - c), dtype=w.dtype)], axis=1)
        idx = np.concatenate([idx, np.zeros((v, k - c), dtype=np.int32)], axis=1)
    empty = ~(w > 0)
    w = np.where(empty, 0.0, w).astype(cand_w.dtype, copy=False)
    idx[empty] = 0
    return idx, w


def limit_influences(weights: SkinWeights, k: int = 4, *, normalize: bool = True) -> SkinWeights:
    """Keep the ``k`` largest influences of each vertex (ties: lower joint index), renormalized by default.

    The result has exactly ``k`` slots (padded with index 0, weight 0), sorted by decreasing weight.
    """
    k = _check_k(k)
    # sort each row's candidates by joint index first so that ties go to the lower index
    by_joint = np.argsort(weights.indices, axis=1, kind="stable")
    ci = np.take_along_axis(weights.indices, by_joint, axis=1)
    cw = np.take_along_axis(weights.weights, by_joint, axis=1)
    if weights.n_influences > 1 and (ci[:, 1:] == ci[:, :-1]).any():
        # repeated joints in a row: merge them first through the dense form of those rows
        return SkinWeights.from_dense(weights.to_dense(), k, normalize=normalize)
    idx, w = _top_k(ci, cw, k)
    out = SkinWeights(idx, w, weights.n_joints)
    return out.normalized() if normalize else out


# ---------------------------------------------------------------------------------------------------- capsules
def segment_distance(points: ArrayLike, a: ArrayLike, b: ArrayLike) -> NDArray[np.float64]:
    """Distance of ``points`` (..., 3) to the segments ``a -> b`` (..., 3); shapes broadcast.

    The closest point is ``a + t (b - a)`` with ``t = <p - a, b - a> / <b - a, b - a>`` clipped to [0, 1] (the
    lecture's "closest point on a line segment"); a zero-length segment gives the distance to ``a``.
    """
    p = np.asarray(points, dtype=np.float64)
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    return _segment_distance(p, a, b)


def _segment_distance(p: NDArray[np.float64], a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    # Written component-wise so that the culled and the dense paths do the very same float operations.
    ex, ey, ez = b[..., 0] - a[..., 0], b[..., 1] - a[..., 1], b[..., 2] - a[..., 2]
    px, py, pz = p[..., 0] - a[..., 0], p[..., 1] - a[..., 1], p[..., 2] - a[..., 2]
    ee = ex * ex + ey * ey + ez * ez
    pe = px * ex + py * ey + pz * ez
    t = np.clip(np.divide(pe, ee, out=np.zeros(np.broadcast_shapes(pe.shape, ee.shape)), where=ee > 0), 0.0, 1.0)
    # closest point a + t (b - a), taken as exactly b when t == 1: a vertex nearest to a joint shared by a parent's
    # tip and a child's base is then at bit-identical distances from both bones (a true tie).
    end = t >= 1.0
    dx = p[..., 0] - np.where(end, b[..., 0], a[..., 0] + t * ex)
    dy = p[..., 1] - np.where(end, b[..., 1], a[..., 1] + t * ey)
    dz = p[..., 2] - np.where(end, b[..., 2], a[..., 2] + t * ez)
    return np.sqrt(dx * dx + dy * dy + dz * dz)


def _check_capsules(
    vertices: ArrayLike, bone_a: ArrayLike, bone_b: ArrayLike, radii: ArrayLike
) -> tuple[NDArray[Any], NDArray[Any], NDArray[Any], NDArray[Any]]:
    p = as_float_array("vertices", vertices, trailing=(None, 3))
    if p.ndim != 2:
        raise InvalidInputError(f"vertices must have shape (V, 3), got {p.shape}")
    a = as_float_array("bone_a", bone_a, trailing=(None, 3))
    b = as_float_array("bone_b", bone_b, trailing=(None, 3))
    if a.ndim != 2 or a.shape[0] < 1:
        raise InvalidInputError(f"bone_a must have shape (J, 3) with J >= 1, got {a.shape}")
    if b.shape != a.shape:
        raise InvalidInputError(f"bone_b must have the shape of bone_a {a.shape}, got {b.shape}")
    r = as_float_array("radii", radii)
    if r.ndim == 0:
        r = np.full(a.shape[0], float(r))
    if r.shape != (a.shape[0],):
        raise InvalidInputError(f"radii must be a scalar or have shape ({a.shape[0]},), got {r.shape}")
    if (r < 0).any():
        bad = int(np.argmax(r < 0))
        raise InvalidInputError(f"radii must be >= 0; radii[{bad}]={float(r[bad])}")
    if not (r > 0).any():
        raise InvalidInputError("radii: at least one bone needs a positive radius")
    # squared distances must not overflow (they would turn into inf - inf = NaN and silently wrong weights)
    for name, arr in (("vertices", p), ("bone_a", a), ("bone_b", b), ("radii", r)):
        if arr.size and max(float(arr.max()), -float(arr.min())) > _MAX_COORD:
            raise InvalidInputError(f"{name} must be at most {_MAX_COORD:g} in magnitude (squared distances would "
                                    f"overflow float64), got {max(float(arr.max()), -float(arr.min())):g}")
    return p, a, b, r


_MAX_COORD = 1e150


def capsule_weights(
    vertices: ArrayLike,
    bone_a: ArrayLike,
    bone_b: ArrayLike,
    radii: ArrayLike,
    k: int = 4,
    *,
    fallback: Fallback = "nearest",
    backend: str | None = None,
) -> SkinWeights:
    """Capsule skin weights of the lecture, keeping the ``k`` largest influences per vertex.

    Parameters
    ----------
    vertices : (V, 3) array_like
        Bind-pose vertex positions.
    bone_a, bone_b : (J, 3) array_like
        Base and tip of each bone's segment in bind pose, in the space of ``vertices``.  A zero-length bone
        (``a == b``) is a sphere around ``a``.
    radii : (J,) array_like or float
        Capsule radius ``r_j >= 0`` of each bone; a bone with radius 0 gets no weight (and is not used by the
        fallback), at least one radius must be positive.
    k : int
        Influences kept per vertex (default 4; the result always has ``k`` slots, padded with index 0 / weight 0).
    fallback : {"nearest", "none", "error"}
        What a vertex inside no capsule (all ``w_hat = 0``) gets: ``"nearest"`` (default) binds it fully to the
        bone with the smallest distance ``d_ij`` (ties: lower index); ``"none"`` leaves its weights zero, so
        skinning leaves it in place; ``"error"`` raises :class:`InvalidInputError`.  With "nearest" and "none" an
        :class:`UncoveredVertexWarning` reports how many vertices were affected.
    backend : {"auto", "numpy", "numba"} or None
        ``"numpy"``: bones loop over a grid of vertex columns (below); ``"numba"``: one compiled parallel pass over
        the vertices with a bounding-box test per bone (raises :class:`MissingDependencyError` without numba);
        ``"auto"``: :mod:`animkit.backend` decides (numba once it pays for its import and compilation); None
        reads ``ANIMKIT_BACKEND``.  Both give the same result.

    Returns
    -------
    SkinWeights
        float64 weights, summing to 1 per covered vertex, slots sorted by decreasing weight.

    Notes
    -----
    ``w_hat_ij = max(0, r_j - d_ij) / r_j`` and ``w_ij = w_hat_ij / sum_j w_hat_ij``; keeping the ``k`` largest and
    renormalizing them equals the top-k of ``w_hat`` divided by their sum, which is what is computed.  Distances are
    only computed where a capsule's bounding box reaches: the numpy path buckets the vertices into columns of a 2-D
    grid (sorted along the third axis) and each bone (a loop over bones, not vertices) gathers the columns its box
    touches; the numba path walks the vertices in Morton order in chunks of 256 and skips, per chunk, the bones
    whose box misses the chunk's box.  So the cost follows the number of close vertex/bone pairs, not ``V * J``.
    Both use the float operations of the dense computation in the same order, and equal it (see ``tests/skinning``).
    """
    k = _check_k(k)
    if fallback not in ("nearest", "none", "error"):
        raise InvalidInputError(f"fallback must be 'nearest', 'none' or 'error', got {fallback!r}")
    p, a, b, r = _check_capsules(vertices, bone_a, bone_b, radii)
    n_v, n_j = p.shape[0], a.shape[0]

    lo_box = np.minimum(a, b) - r[:, None]
    hi_box = np.maximum(a, b) + r[:, None]
    # widen the boxes a hair so that rounding can never cull a vertex the dense computation would keep
    pad = 1e-9 * (r + np.abs(lo_box).max(axis=1) + np.abs(hi_box).max(axis=1))
    lo_box -= pad[:, None]
    hi_box += pad[:, None]
    if _backend.choose(CAPSULE_KERNEL, n_v * n_j, backend) == "numba":
        from . import _numba

        idx = np.zeros((n_v, k), dtype=np.int32)
        w = np.zeros((n_v, k))
        counts = np.zeros(n_v, dtype=np.int64)
        _numba.call("capsule_topk", n_v * n_j, p, _morton_order(p, True), 256, a, b, r, lo_box, hi_box, idx, w,
                    counts)
    else:
        idx, w, counts = _capsule_top_k_numpy(p, a, b, r, lo_box, hi_box, k)

    uncovered = np.flatnonzero(counts == 0)
    if uncovered.size:
        msg = f"{uncovered.size} of {n_v} vertices lie inside no bone capsule"
        if fallback == "error":
            raise InvalidInputError(f"{msg} (first: vertex {uncovered[0]} at {p[uncovered[0]].tolist()})")
        if fallback == "nearest":
            idx[uncovered, 0] = _nearest_bone(p[uncovered], a, b, r > 0)
            w[uncovered, 0] = 1.0
            warnings.warn(UncoveredVertexWarning(f"{msg}; each was bound to its nearest bone", int(uncovered.size)),
                          stacklevel=2)
        else:
            warnings.warn(UncoveredVertexWarning(f"{msg}; their weights stay zero", int(uncovered.size)),
                          stacklevel=2)
    tot = w.sum(axis=1, keepdims=True)
    w = np.divide(w, tot, out=np.zeros_like(w), where=tot > 0)
    return SkinWeights(idx, w, n_j)


class _Grid:
    """Vertices bucketed in columns of a 2-D grid over two axes and sorted along the third inside each column.

    ``query(lo, hi)`` returns positions in ``order`` / ``points`` (the vertices sorted by column, then by the third
    coordinate) of the vertices in the columns the box [lo, hi] touches whose third coordinate lies in [lo, hi]:
    a superset of the vertices inside the box (column edges quantize the first two axes), found with one
    vectorized ``searchsorted`` over those columns.
    """

    def __init__(self, p: NDArray[np.float64], box_sizes: NDArray[np.float64]) -> None:
        n_v = p.shape[0]
        lo = p.min(axis=0) if n_v else np.zeros(3)
        hi = p.max(axis=0) if n_v else np.ones(3)
        extent = np.maximum(hi - lo, 1e-300)
        self.axes = np.argsort(-extent, kind="stable")  # grid over the two longest axes, sort along the third
        u, v_, w = self.axes
        # columns a quarter of a typical capsule box wide, at most ~V/8 columns and 512 per axis
        h = max(float(np.median(box_sizes[:, [u, v_]].max(axis=1))) / 4.0, float(extent[u]) / 512.0, 1e-300)
        while (np.floor(extent[u] / h) + 1) * (np.floor(extent[v_] / h) + 1) > max(4.0, n_v / 8.0):
            h *= 1.25
        self.h = h
        self.lo = lo
        self.nu = int(np.floor(extent[u] / h)) + 1
        self.nv = int(np.floor(extent[v_] / h)) + 1
        self.w_lo = float(lo[w])
        self.w_scale = 1.0 / (float(extent[w]) * (1.0 + 1e-6))  # third coordinate -> [0, 1)
        col = self._col(p[:, u], 0, self.nu) * self.nv + self._col(p[:, v_], 1, self.nv)
        key = col + np.clip((p[:, w] - self.w_lo) * self.w_scale, 0.0, 0.999999)
        self.order = np.argsort(key, kind="stable")
        self.key = key[self.order]
        self.points = p[self.order]

    def _col(self, x: NDArray[np.float64] | float, k: int, n: int) -> Any:
        ax = self.axes[k]
        return np.clip(np.floor((np.asarray(x) - self.lo[ax]) / self.h), 0, n - 1).astype(np.int64)

    def query(self, lo: NDArray[np.float64], hi: NDArray[np.float64]) -> NDArray[np.intp]:
        u, v_, w = self.axes
        if (hi < self.lo).any() or self.key.size == 0:
            return np.zeros(0, dtype=np.intp)
        iu = np.arange(self._col(lo[u], 0, self.nu), self._col(hi[u], 0, self.nu) + 1)
        iv = np.arange(self._col(lo[v_], 1, self.nv), self._col(hi[v_], 1, self.nv) + 1)
        col = (iu[:, None] * self.nv + iv[None, :]).ravel()
        # a margin of 1e-9 in the [0, 1) coordinate: the exact distance test follows, so a superset is fine
        zl = np.clip((lo[w] - self.w_lo) * self.w_scale - 1e-9, 0.0, 0.999999)
        zh = np.clip((hi[w] - self.w_lo) * self.w_scale + 1e-9, 0.0, 0.999999)
        starts = np.searchsorted(self.key, col + zl, side="left")
        ends = np.searchsorted(self.key, col + zh, side="right")
        lengths = ends - starts
        total = int(lengths.sum())
        if total == 0:
            return np.zeros(0, dtype=np.intp)
        # concatenated ranges starts[i] : ends[i]
        pos = np.repeat(starts - (np.cumsum(lengths) - lengths), lengths) + np.arange(total)
        return pos


def _capsule_top_k_numpy(
    p: NDArray[Any], a: NDArray[Any], b: NDArray[Any], r: NDArray[Any], lo_box: NDArray[Any], hi_box: NDArray[Any],
    k: int,
) -> tuple[NDArray[np.int32], NDArray[Any], NDArray[np.intp]]:
    """Top-k ``w_hat`` per vertex (unnormalized), slots by decreasing weight, and the influence count per vertex."""
    n_v, n_j = p.shape[0], a.shape[0]
    grid = _Grid(p, hi_box - lo_box)

    vi_parts: list[NDArray[np.intp]] = []
    rank_parts: list[NDArray[np.intp]] = []
    j_parts: list[NDArray[np.int32]] = []
    w_parts: list[NDArray[np.float64]] = []
    counts = np.zeros(n_v, dtype=np.intp)  # influences found so far per vertex = slot of the next one
    for j in range(n_j):  # loop over bones: J is small
        if r[j] == 0:
            continue
        pos = grid.query(lo_box[j], hi_box[j])  # grid positions of a superset of the vertices in the box
        if pos.size == 0:
            continue
        d = _segment_distance(grid.points[pos], a[j], b[j])
        w_hat = np.maximum(0.0, r[j] - d) / r[j]
        keep = w_hat > 0
        verts = grid.order[pos[keep]]
        vi_parts.append(verts)
        rank_parts.append(counts[verts])
        counts[verts] += 1
        j_parts.append(np.full(verts.size, j, dtype=np.int32))
        w_parts.append(w_hat[keep])

    width = max(1, int(counts.max()) if n_v else 1)
    cand_w = np.zeros((n_v, width))
    cand_j = np.zeros((n_v, width), dtype=np.int32)
    if vi_parts:
        # candidates of a vertex sit in increasing bone order, as _top_k's tie rule needs
        vi = np.concatenate(vi_parts)
        rank = np.concatenate(rank_parts)
        cand_w[vi, rank] = np.concatenate(w_parts)
        cand_j[vi, rank] = np.concatenate(j_parts)
    idx, w = _top_k(cand_j, cand_w, k)

    return idx, w, counts


def _morton_order(p: NDArray[Any], compiled: bool = False) -> NDArray[np.int64]:
    """Vertex order along a 3-D Morton (Z-order) curve of 10 bits per axis: consecutive vertices are close."""
    if p.shape[0] == 0:
        return np.zeros(0, dtype=np.int64)
    lo = p.min(axis=0)
    scale = 1023.0 / np.maximum(p.max(axis=0) - lo, 1e-300)
    code = np.zeros(p.shape[0], dtype=np.int64)
    if compiled:
        from . import _numba

        _numba.call("morton_codes", p.shape[0], p, lo, scale, code)
    else:
        q = np.clip(((p - lo) * scale).astype(np.int64), 0, 1023)
        for bit in range(10):
            for ax in range(3):
                code |= ((q[:, ax] >> bit) & 1) << (3 * bit + ax)
    return np.argsort(code).astype(np.int64)


def skeleton_capsule_weights(
    skeleton: Any, vertices: ArrayLike, k: int = 4, *, radii: ArrayLike | None = None, fallback: Fallback = "nearest"
) -> SkinWeights:
    """:func:`capsule_weights` of a :class:`animkit.rig.Skeleton`'s bones in its bind pose.

    Each bone's segment runs from its joint origin to its tip in bind pose (model space, the space of the
    vertices), with the skeleton's ``radii`` unless ``radii`` is given.  Weights index the skeleton's bones.
    """
    from ..rig import forward_kinematics

    fk = forward_kinematics(skeleton, skeleton.zero_pose())
    return capsule_weights(vertices, fk.positions, fk.tips, skeleton.radii if radii is None else radii, k,
                           fallback=fallback)


def _nearest_bone(
    p: NDArray[np.float64], a: NDArray[np.float64], b: NDArray[np.float64], usable: NDArray[np.bool_]
) -> NDArray[np.intp]:
    """Index of the ``usable`` bone segment closest to each point (ties: lower index), chunked over points."""
    out = np.empty(p.shape[0], dtype=np.intp)
    for s in range(0, p.shape[0], _CHUNK):
        d = _segment_distance(p[s : s + _CHUNK, None, :], a[None], b[None])
        d[:, ~usable] = np.inf
        out[s : s + _CHUNK] = np.argmin(d, axis=1)
    return out


def _capsule_weights_dense(
    vertices: ArrayLike, bone_a: ArrayLike, bone_b: ArrayLike, radii: ArrayLike, k: int = 4
) -> tuple[NDArray[np.float64], SkinWeights]:
    """Dense reference: the full normalized (V, J) capsule weight matrix and its top-k ``SkinWeights``.

    Computes all V x J distances (chunked over vertices to bound memory).  Vertices inside no capsule get the
    "nearest" fallback, as :func:`capsule_weights` does by default (without the warning).  Used by the tests and
    the benchmark as the baseline.
    """
    p, a, b, r = _check_capsules(vertices, bone_a, bone_b, radii)
    dense = np.empty((p.shape[0], a.shape[0]))
    w_hat_all = np.empty_like(dense)
    safe_r = np.where(r > 0, r, 1.0)
    for s in range(0, p.shape[0], _CHUNK):
        d = _segment_distance(p[s : s + _CHUNK, None, :], a[None], b[None])
        w_hat = np.where(r > 0, np.maximum(0.0, r - d) / safe_r, 0.0)
        tot = w_hat.sum(axis=1, keepdims=True)
        nearest = np.argmin(np.where(r > 0, d, np.inf), axis=1)
        none = tot[:, 0] == 0
        w_hat[none, nearest[none]] = 1.0
        tot[none] = 1.0
        w_hat_all[s : s + _CHUNK] = w_hat
        dense[s : s + _CHUNK] = w_hat / tot
    # top-k ranked on w_hat (the same order as w, which only divides by a positive per-row constant)
    return dense, SkinWeights.from_dense(w_hat_all, _check_k(k), normalize=True)
