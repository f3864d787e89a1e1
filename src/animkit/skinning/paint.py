"""Weight painting as pure operations: every function returns new weights and leaves its input alone.

A brush stroke touches the vertices within ``radius`` of ``center`` with a factor
``alpha_i = strength * falloff(d_i / radius)`` and changes the painted bone's weight by mode (the names follow
Blender's weight-paint brushes; ``value`` is Blender's brush "weight"):

- ``"add"``: ``w += alpha * value``;  ``"subtract"``: ``w -= alpha * value``;
- ``"set"`` (Blender's "mix"): ``w += alpha * (value - w)``, i.e. ``w = value`` at full strength;
- ``"smooth"`` (Blender's "blur"): ``w += alpha * (mean of w over the vertex's mesh neighbours - w)``, neighbours
  from the triangle adjacency, using the weights from before the stroke.

The new weight is clipped to [0, 1].  With auto-normalize (default, as Blender's "Auto Normalize") every touched
vertex is made to sum to 1 again: locked bones keep their weights exactly, the painted bone is capped at what the
locked ones leave, and the other unlocked bones are rescaled to fill the rest.  When no other unlocked bone has
weight on a vertex, the painted bone takes the whole remainder (so subtracting from a vertex bound to one bone
changes nothing, as in Blender).  Vertices outside the brush, or where ``alpha == 0``, are returned bit-for-bit.

Weights are given and returned either as a dense (V, J) array or as :class:`SkinWeights` (which then grows more
slots when a stroke adds influences: painting never drops a weight; use :func:`limit_influences` to cap them).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Literal, TypeVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._shapes import as_float_array
from ..errors import InvalidInputError
from .mesh import vertex_adjacency
from .weights import SkinWeights

__all__ = ["brush_weights", "normalize_all", "paint", "weight_colors"]

Mode = Literal["add", "subtract", "set", "smooth"]
Falloff = Literal["smooth", "linear", "constant"]
W = TypeVar("W", SkinWeights, NDArray[Any])

_MODES = ("add", "subtract", "set", "smooth")
_FALLOFFS = ("smooth", "linear", "constant")


def brush_weights(
    vertices: ArrayLike, center: ArrayLike, radius: float, *, falloff: Falloff = "smooth", strength: float = 1.0
) -> NDArray[np.float64]:
    """Brush factor ``alpha`` (V,) of each vertex: ``strength * f(1 - d / radius)`` inside the radius, 0 outside.

    ``d`` is the distance from ``center`` (3,).  ``f(x)`` is ``3x^2 - 2x^3`` for ``"smooth"`` (Blender's smooth
    falloff: flat at the centre and at the rim), ``x`` for ``"linear"`` and 1 for ``"constant"`` (which includes
    the rim, ``d == radius``; the other two are 0 there).
    """
    p = as_float_array("vertices", vertices, trailing=(None, 3))
    if p.ndim != 2:
        raise InvalidInputError(f"vertices must have shape (V, 3), got {p.shape}")
    c = as_float_array("center", center, trailing=(3,))
    if c.shape != (3,):
        raise InvalidInputError(f"center must have shape (3,), got {c.shape}")
    radius = _positive("radius", radius)
    strength = float(strength)
    if not 0.0 <= strength <= 1.0:
        raise InvalidInputError(f"strength must lie in [0, 1], got {strength}")
    if falloff not in _FALLOFFS:
        raise InvalidInputError(f"falloff must be one of {_FALLOFFS}, got {falloff!r}")
    d = np.sqrt(((p - c) ** 2).sum(axis=1))
    x = np.clip(1.0 - d / radius, 0.0, 1.0)
    if falloff == "smooth":
        f = x * x * (3.0 - 2.0 * x)
    elif falloff == "linear":
        f = x
    else:
        f = (d <= radius).astype(np.float64)
    result: NDArray[np.float64] = strength * f
    return result


def _positive(name: str, value: Any) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError) as err:
        raise InvalidInputError(f"{name} must be a number, got {value!r}") from err
    if not np.isfinite(v) or v <= 0:
        raise InvalidInputError(f"{name} must be positive and finite, got {v}")
    return v


def _as_dense_or_skin(weights: Any) -> tuple[bool, int, int]:
    """(is SkinWeights, V, J) after checking a dense array's shape and values."""
    if isinstance(weights, SkinWeights):
        return True, weights.n_vertices, weights.n_joints
    w = np.asarray(weights)
    if w.ndim != 2:
        raise InvalidInputError(f"weights must be SkinWeights or a dense (V, J) array, got shape {w.shape}")
    return False, int(w.shape[0]), int(w.shape[1])


def _check_dense(weights: Any) -> NDArray[Any]:
    w = as_float_array("weights", weights)
    if w.size and ((w < 0).any()):
        bad = np.argwhere(w < 0)[0]
        raise InvalidInputError(f"weights must be non-negative; weights[{bad[0]}, {bad[1]}]={float(w[tuple(bad)])}")
    return w


def _lock_mask(locked: Sequence[int] | ArrayLike | None, n_joints: int) -> NDArray[np.bool_]:
    if locked is None:
        return np.zeros(n_joints, dtype=bool)
    arr = np.asarray(locked)
    if arr.dtype == bool:
        if arr.shape != (n_joints,):
            raise InvalidInputError(f"locked as a mask must have shape ({n_joints},), got {arr.shape}")
        return arr.copy()
    arr = arr.ravel()
    if arr.size and (not np.issubdtype(arr.dtype, np.integer) or arr.min() < 0 or arr.max() >= n_joints):
        raise InvalidInputError(f"locked must list bone indices in [0, {n_joints}), got {arr.tolist()}")
    mask = np.zeros(n_joints, dtype=bool)
    mask[arr.astype(np.intp)] = True
    return mask


def _rows_dense(weights: SkinWeights, rows: NDArray[np.intp]) -> NDArray[np.float64]:
    out = np.zeros((rows.size, weights.n_joints))
    r = np.broadcast_to(np.arange(rows.size)[:, None], (rows.size, weights.n_influences))
    np.add.at(out, (r, weights.indices[rows]), weights.weights[rows])
    return out


def _with_rows(weights: SkinWeights, rows: NDArray[np.intp], new_rows: NDArray[np.float64]) -> SkinWeights:
    """``weights`` with the dense rows ``new_rows`` put in place of ``rows`` (other rows keep their slots)."""
    nnz = int((new_rows > 0).sum(axis=1).max(initial=0))
    k = max(weights.n_influences, nnz, 1)
    idx = np.zeros((weights.n_vertices, k), dtype=np.int32)
    w = np.zeros((weights.n_vertices, k), dtype=weights.weights.dtype)
    idx[:, : weights.n_influences] = weights.indices
    w[:, : weights.n_influences] = weights.weights
    if rows.size:
        sub = SkinWeights.from_dense(new_rows, k)
        idx[rows] = sub.indices
        w[rows] = sub.weights.astype(w.dtype)
    return SkinWeights(idx, w, weights.n_joints)


def _renormalize(rows_w: NDArray[np.float64], locked: NDArray[np.bool_], bone: int | None) -> NDArray[np.float64]:
    """Auto-normalize dense rows in place: locked bones fixed, ``bone`` capped, other unlocked bones rescaled."""
    avail = np.maximum(1.0 - rows_w[:, locked].sum(axis=1), 0.0)
    others = ~locked
    if bone is not None:
        others[bone] = False
        rows_w[:, bone] = np.minimum(rows_w[:, bone], avail)
        rest = avail - rows_w[:, bone]
    else:
        rest = avail
    s = rows_w[:, others].sum(axis=1)
    scale = np.divide(rest, s, out=np.zeros_like(s), where=s > 0)
    rows_w[:, others] *= scale[:, None]
    if bone is not None:
        # nobody else to take the remainder: the painted bone does
        lone = ~(s > 0)
        rows_w[lone, bone] = avail[lone]
    return rows_w


def paint(
    weights: W,
    vertices: ArrayLike,
    bone: int | None,
    center: ArrayLike,
    radius: float,
    *,
    mode: Mode = "add",
    value: float = 1.0,
    strength: float = 1.0,
    falloff: Falloff = "smooth",
    locked: Sequence[int] | ArrayLike | None = None,
    normalize: bool = True,
    adjacency: Any = None,
    triangles: ArrayLike | None = None,
) -> W:
    """One brush dab: change ``bone``'s weights near ``center``; returns new weights of the input's type.

    Parameters
    ----------
    weights : SkinWeights or (V, J) array
        Current weights (non-negative; normalized rows stay normalized with ``normalize=True``).
    vertices : (V, 3) array_like
        Positions the brush measures distances on (usually the bind pose).
    bone : int or None
        Painted bone in ``[0, J)``; it must not be locked.  ``None`` is allowed for ``mode="smooth"`` only and
        smooths every unlocked bone.
    center : (3,) array_like
        Brush centre.
    radius : float
        Brush radius (> 0), in the units of ``vertices``.
    mode : {"add", "subtract", "set", "smooth"}
        See the module docstring.
    value : float
        Brush weight in [0, 1] used by add / subtract / set (default 1).
    strength : float
        Brush strength in [0, 1] (default 1).
    falloff : {"smooth", "linear", "constant"}
        Brush profile, see :func:`brush_weights`.
    locked : sequence of int or (J,) bool, optional
        Bones whose weights must not change.
    normalize : bool
        Auto-normalize the touched vertices (default True).  Without it the painted weight is only clipped to
        [0, 1] and the other bones are left alone.
    adjacency : (V, V) sparse matrix, optional
        Vertex adjacency for ``mode="smooth"`` (see :func:`vertex_adjacency`); or pass ``triangles`` (T, 3).

    Returns
    -------
    SkinWeights or (V, J) ndarray
        New weights; rows of vertices outside the brush are unchanged bit for bit, locked bones too.
    """
    _, n_v, n_j = _as_dense_or_skin(weights)
    if mode not in _MODES:
        raise InvalidInputError(f"mode must be one of {_MODES}, got {mode!r}")
    lock = _lock_mask(locked, n_j)
    if bone is None:
        if mode != "smooth":
            raise InvalidInputError(f"bone is required for mode={mode!r} (None is only allowed for 'smooth')")
    else:
        if isinstance(bone, bool) or not isinstance(bone, int | np.integer) or not 0 <= bone < n_j:
            raise InvalidInputError(f"bone must be an index in [0, {n_j}), got {bone!r}")
        bone = int(bone)
        if lock[bone]:
            raise InvalidInputError(f"bone {bone} is locked; unlock it to paint it")
    value = float(value)
    if not 0.0 <= value <= 1.0:
        raise InvalidInputError(f"value must lie in [0, 1], got {value}")
    p = as_float_array("vertices", vertices, trailing=(None, 3))
    if p.shape != (n_v, 3):
        raise InvalidInputError(f"vertices must have shape ({n_v}, 3) to match the weights, got {p.shape}")
    alpha_all = brush_weights(p, center, radius, falloff=falloff, strength=strength)
    rows = np.flatnonzero(alpha_all > 0)
    alpha = alpha_all[rows]
    sw: SkinWeights | None = weights if isinstance(weights, SkinWeights) else None
    dense_in: NDArray[Any] | None = None
    if sw is not None:
        sub = _rows_dense(sw, rows)
    else:
        dense_in = _check_dense(weights)
        sub = dense_in[rows].copy()
    before = sub.copy()

    if mode == "smooth":
        adj = _adjacency(adjacency, triangles, n_v)
        near = adj[rows] if rows.size else None
        if near is None:
            nbr_sum = np.zeros_like(sub)
        elif sw is not None:
            nbr_sum = np.asarray((near @ sw.to_csr(np.float64)).toarray())
        else:
            nbr_sum = np.asarray(near @ dense_in)
        deg = np.asarray(near.sum(axis=1)).ravel() if near is not None else np.zeros(0)
        has = deg > 0
        mean = np.divide(nbr_sum, deg[:, None], out=sub.copy(), where=has[:, None])
        cols = [bone] if bone is not None else list(np.flatnonzero(~lock))
        sub[:, cols] += alpha[:, None] * (mean[:, cols] - sub[:, cols])
        np.clip(sub, 0.0, 1.0, out=sub)
    else:
        col = sub[:, bone]
        if mode == "add":
            col = col + alpha * value
        elif mode == "subtract":
            col = col - alpha * value
        else:
            col = col + alpha * (value - col)
        sub[:, bone] = np.clip(col, 0.0, 1.0)
    if normalize:
        _renormalize(sub, lock, bone)
    sub[:, lock] = before[:, lock]  # exact, whatever rounding did

    if sw is not None:
        return _with_rows(sw, rows, sub)  # type: ignore[return-value]
    out = np.array(dense_in, copy=True)
    out[rows] = sub
    return out  # type: ignore[return-value]


def _adjacency(adjacency: Any, triangles: ArrayLike | None, n_v: int) -> Any:
    import scipy.sparse as sp

    if adjacency is None:
        if triangles is None:
            raise InvalidInputError("mode='smooth' needs the mesh: pass adjacency= or triangles=")
        return vertex_adjacency(triangles, n_v)
    if not sp.issparse(adjacency) and not isinstance(adjacency, np.ndarray):
        raise InvalidInputError(f"adjacency must be a (V, V) sparse matrix, got {type(adjacency).__name__}")
    if adjacency.shape != (n_v, n_v):
        raise InvalidInputError(f"adjacency must have shape ({n_v}, {n_v}), got {adjacency.shape}")
    return sp.csr_array(adjacency)


def normalize_all(weights: W, locked: Sequence[int] | ArrayLike | None = None) -> W:
    """Blender's "Normalize All": make every vertex's weights sum to 1 without changing locked bones.

    The unlocked weights of each vertex are rescaled to ``1 - sum(locked)`` (to 0 when the locked ones already
    reach 1 or more).  Vertices without unlocked weight are left as they are (all-zero rows stay zero: they have
    no bone to give the weight to).  Returns new weights of the input's type.
    """
    is_skin, n_v, n_j = _as_dense_or_skin(weights)
    lock = _lock_mask(locked, n_j)
    if is_skin:
        sw: SkinWeights = weights  # type: ignore[assignment]
        if not lock.any():
            return sw.normalized()  # type: ignore[return-value]
        rows = np.arange(n_v)
        dense = _rows_dense(sw, rows)
        before = dense.copy()
        _renormalize(dense, lock, None)
        dense[:, lock] = before[:, lock]
        return _with_rows(sw, rows, dense)  # type: ignore[return-value]
    dense = _check_dense(weights).copy()
    before = dense.copy()
    _renormalize(dense, lock, None)
    dense[:, lock] = before[:, lock]
    return dense  # type: ignore[return-value]


# Blender's weight ramp: 0 blue, 0.25 cyan, 0.5 green, 0.75 yellow, 1 red
_RAMP_X = np.array([0.0, 0.25, 0.5, 0.75, 1.0])
_RAMP_RGB = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 1.0], [0.0, 1.0, 0.0], [1.0, 1.0, 0.0], [1.0, 0.0, 0.0]])


def weight_colors(
    weights: SkinWeights | ArrayLike, bone: int | None = None, *, zero_color: ArrayLike | None = None
) -> NDArray[np.float64]:
    """Heat-map colour (V, 3) of one bone's weight per vertex, RGB floats in [0, 1], as Blender's weight paint.

    Parameters
    ----------
    weights : SkinWeights, (V, J) array or (V,) array
        The weights; a 1-D array is taken as the values to colour directly (``bone`` must then be None).
    bone : int, optional
        Bone whose weight is shown (required unless ``weights`` is 1-D).
    zero_color : (3,) array_like, optional
        Colour for vertices whose weight is exactly 0 (Blender's "Zero Weights: Active" shows black); by default
        they get the ramp's blue.

    Notes
    -----
    Piecewise linear ramp: 0 blue (0, 0, 1), 0.25 cyan, 0.5 green (0, 1, 0), 0.75 yellow, 1 red (1, 0, 0);
    weights outside [0, 1] are clipped.
    """
    if isinstance(weights, SkinWeights):
        if bone is None or not 0 <= int(bone) < weights.n_joints:
            raise InvalidInputError(f"bone must be an index in [0, {weights.n_joints}), got {bone!r}")
        vals = np.where(weights.indices == int(bone), weights.weights, 0.0).sum(axis=1)
    else:
        arr = as_float_array("weights", weights)
        if arr.ndim == 1:
            if bone is not None:
                raise InvalidInputError("bone must be None when weights is a 1-D array of values")
            vals = arr
        elif arr.ndim == 2:
            if bone is None or not 0 <= int(bone) < arr.shape[1]:
                raise InvalidInputError(f"bone must be an index in [0, {arr.shape[1]}), got {bone!r}")
            vals = arr[:, int(bone)]
        else:
            raise InvalidInputError(f"weights must have shape (V,) or (V, J), got {arr.shape}")
    x = np.clip(vals, 0.0, 1.0)
    rgb = np.stack([np.interp(x, _RAMP_X, _RAMP_RGB[:, c]) for c in range(3)], axis=-1)
    if zero_color is not None:
        zc = as_float_array("zero_color", zero_color, trailing=(3,))
        rgb[vals == 0] = zc
    return rgb
