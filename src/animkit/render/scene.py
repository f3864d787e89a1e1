"""What the renderer draws: animated triangle meshes, line segments (bones, stick figures), a ground grid.

Every drawable is batched over frames: positions carry a leading frame axis ``F`` (a drawable with ``F = 1``
is static and is shown in every frame). Colours are linear RGB floats in ``[0, 1]``. Geometry builders here
(:func:`capsule_mesh`, :func:`box_mesh`, :func:`skeleton_segments`, :func:`ground_grid`) are vectorized over
frames and segments.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._shapes import as_float_array
from ..errors import InvalidInputError
from .camera import up_axes

__all__ = [
    "Lines",
    "Mesh",
    "box_mesh",
    "capsule_mesh",
    "ground_grid",
    "skeleton_segments",
    "vertex_normals",
]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

DEFAULT_MESH_COLOR = (0.78, 0.66, 0.55)
DEFAULT_LINE_COLOR = (0.10, 0.35, 0.85)
DEFAULT_GRID_COLOR = (0.62, 0.62, 0.65)


def _frozen(a: NDArray[Any]) -> NDArray[Any]:
    a = np.ascontiguousarray(a)
    a.setflags(write=False)
    return a


def _as_colors(name: str, value: ArrayLike, n_frames: int, n_items: int, item: str) -> FloatArray:
    """Colours as (1 or F, n_items, 3) floats in [0, 1]; accepts (3,), (n, 3), (F, n, 3), uint8 or float."""
    raw = np.asarray(value)
    if raw.dtype == np.uint8:
        arr: FloatArray = raw.astype(np.float64) / 255.0
    else:
        arr = np.asarray(as_float_array(name, raw, trailing=(3,)), dtype=np.float64)
    if arr.ndim == 1:
        arr = np.broadcast_to(arr, (1, n_items, 3))
    elif arr.ndim == 2:
        if arr.shape[0] != n_items:
            raise InvalidInputError(f"{name} must have shape (3,), ({n_items}, 3) or (F, {n_items}, 3) "
                                    f"(one colour per {item}), got {arr.shape}")
        arr = arr[None]
    elif arr.ndim == 3:
        if arr.shape[1] != n_items or (n_frames > 1 and arr.shape[0] not in (1, n_frames)):
            raise InvalidInputError(f"{name} must have shape (3,), ({n_items}, 3) or ({n_frames}, {n_items}, 3), "
                                    f"got {arr.shape}")
    else:
        raise InvalidInputError(f"{name} must have shape (3,), (n, 3) or (F, n, 3), got {arr.shape}")
    if arr.size and (arr.min() < 0.0 or arr.max() > 1.0):
        raise InvalidInputError(f"{name} must lie in [0, 1] (or be uint8), got values in "
                                f"[{arr.min():.3g}, {arr.max():.3g}]")
    return np.asarray(arr, dtype=np.float64)


@dataclass(frozen=True, eq=False)
class Mesh:
    """An animated triangle mesh with per-vertex colours.

    Parameters
    ----------
    positions : array_like, shape (F, V, 3) or (V, 3)
        Vertex positions per frame, world space; ``(V, 3)`` means one static frame.
    triangles : array_like of int, shape (T, 3)
        Vertex indices; winding does not matter (surfaces are lit from both sides).
    colors : array_like, shape (3,), (V, 3) or (F, V, 3)
        Linear RGB in ``[0, 1]`` (uint8 in ``[0, 255]`` is accepted too). Static positions may have animated
        colours (e.g. a heat map that changes per frame).

    Attributes are read-only arrays: ``positions`` (F, V, 3), ``triangles`` (T, 3) int64, ``colors``
    (1 or F, V, 3).
    """

    # typed Any: the constructor takes any array_like and stores the validated read-only ndarray
    positions: Any
    triangles: Any
    colors: Any = DEFAULT_MESH_COLOR

    def __post_init__(self) -> None:
        pos = as_float_array("positions", self.positions, trailing=(3,))
        if pos.ndim == 2:
            pos = pos[None]
        if pos.ndim != 3:
            raise InvalidInputError(f"positions must have shape (F, V, 3) or (V, 3), got {pos.shape}")
        if pos.shape[0] < 1:
            raise InvalidInputError("positions must hold at least one frame")
        tri_raw = np.asarray(self.triangles)
        if tri_raw.size == 0:
            tri_raw = tri_raw.reshape(0, 3)
        if tri_raw.ndim != 2 or tri_raw.shape[1] != 3:
            raise InvalidInputError(f"triangles must have shape (T, 3), got {tri_raw.shape}")
        if not (np.issubdtype(tri_raw.dtype, np.integer) or tri_raw.size == 0):
            raise InvalidInputError(f"triangles must be integer vertex indices, got dtype {tri_raw.dtype}")
        tri = tri_raw.astype(np.int64)
        n_vert = pos.shape[1]
        if tri.size and (tri.min() < 0 or tri.max() >= n_vert):
            bad = int(np.argwhere((tri < 0) | (tri >= n_vert))[0][0])
            raise InvalidInputError(f"triangles[{bad}]={tri[bad].tolist()} indexes outside the {n_vert} vertices")
        cols = _as_colors("colors", self.colors, pos.shape[0], n_vert, "vertex")
        object.__setattr__(self, "positions", _frozen(pos))
        object.__setattr__(self, "triangles", _frozen(tri))
        object.__setattr__(self, "colors", _frozen(cols))

    @property
    def n_frames(self) -> int:
        return int(self.positions.shape[0])

    @property
    def n_vertices(self) -> int:
        return int(self.positions.shape[1])

    @property
    def n_triangles(self) -> int:
        return int(self.triangles.shape[0])


@dataclass(frozen=True, eq=False)
class Lines:
    """Line segments per frame, drawn ``width`` pixels wide (bones, stick figures, grids).

    Parameters
    ----------
    segments : array_like, shape (F, S, 2, 3) or (S, 2, 3)
        Segment end points per frame, world space.
    colors : array_like, shape (3,), (S, 3) or (F, S, 3)
        Linear RGB in ``[0, 1]`` (or uint8).
    width : float
        Width in pixels, ``> 0`` (default 2).
    on_top : bool
        Draw over everything else, ignoring depth (an x-ray bone overlay); default False (hidden by meshes in
        front of it).
    """

    segments: Any
    colors: Any = DEFAULT_LINE_COLOR
    width: float = 2.0
    on_top: bool = False

    def __post_init__(self) -> None:
        seg = as_float_array("segments", self.segments, trailing=(2, 3))
        if seg.ndim == 3:
            seg = seg[None]
        if seg.ndim != 4 or seg.shape[0] < 1:
            raise InvalidInputError(f"segments must have shape (F, S, 2, 3) or (S, 2, 3), got {seg.shape}")
        width = float(self.width)
        if not (0.0 < width <= 64.0):
            raise InvalidInputError(f"width must be in (0, 64] pixels, got {self.width!r}")
        cols = _as_colors("colors", self.colors, seg.shape[0], seg.shape[1], "segment")
        object.__setattr__(self, "segments", _frozen(seg))
        object.__setattr__(self, "colors", _frozen(cols))
        object.__setattr__(self, "width", width)
        object.__setattr__(self, "on_top", bool(self.on_top))

    @property
    def n_frames(self) -> int:
        return int(self.segments.shape[0])

    @property
    def n_segments(self) -> int:
        return int(self.segments.shape[1])


def vertex_normals(positions: FloatArray, triangles: IntArray) -> FloatArray:
    """Area-weighted unit vertex normals per frame.

    Parameters
    ----------
    positions : ndarray, shape (F, V, 3)
    triangles : ndarray of int, shape (T, 3)

    Returns
    -------
    ndarray, shape (F, V, 3)
        Sum of the (unnormalized, i.e. area-weighted) normals of the triangles around each vertex, normalized;
        a vertex used by no triangle (or only by degenerate ones) gets ``(0, 0, 0)``.
    """
    n_frames, n_vert = positions.shape[:2]
    if triangles.shape[0] == 0:
        return np.zeros_like(positions)
    a, b, c = (positions[:, triangles[:, k]] for k in range(3))
    face = np.cross(b - a, c - a)  # (F, T, 3), length = 2 * area
    # scatter-add face normals to their corners for all frames at once with one bincount per component
    idx = (np.arange(n_frames)[:, None, None] * n_vert + triangles[None]).ravel()  # (F*T*3,)
    contrib = np.repeat(face, 3, axis=1).reshape(-1, 3)  # each face normal once per corner, matching idx
    out = np.stack([np.bincount(idx, weights=contrib[:, k], minlength=n_frames * n_vert) for k in range(3)], -1)
    out = out.reshape(n_frames, n_vert, 3)
    norm = np.linalg.norm(out, axis=-1, keepdims=True)
    result: FloatArray = np.divide(out, norm, out=np.zeros_like(out), where=norm > 1e-300)
    return result


def box_mesh(lo: ArrayLike = (-0.5, -0.5, -0.5), hi: ArrayLike = (0.5, 0.5, 0.5),
             colors: ArrayLike = DEFAULT_MESH_COLOR) -> Mesh:
    """An axis-aligned box from corner ``lo`` to corner ``hi``.

    Static, 24 vertices (4 per face, so faces shade flat), 12 triangles wound counter-clockwise seen from
    outside (outward normals).
    """
    lo_a = as_float_array("lo", lo, trailing=(3,))
    hi_a = as_float_array("hi", hi, trailing=(3,))
    corners = np.array([[(hi_a if (i >> k) & 1 else lo_a)[k] for k in range(3)] for i in range(8)])
    quads = [(4, 6, 2, 0), (3, 7, 5, 1), (1, 5, 4, 0), (6, 7, 3, 2), (2, 3, 1, 0), (5, 7, 6, 4)]  # CCW outside
    verts = np.concatenate([corners[list(q)] for q in quads])
    tris = np.array([[4 * f, 4 * f + 1, 4 * f + 2] for f in range(6)] + [[4 * f, 4 * f + 2, 4 * f + 3]
                                                                          for f in range(6)])
    return Mesh(verts, tris, colors)


def _capsule_template(n_around: int, n_cap: int) -> tuple[FloatArray, FloatArray, IntArray]:
    """Unit capsule: per vertex (end 0/1, local unit direction) and triangles (rings from end 0 to end 1)."""
    # ring polar angles from the bottom pole (end 0) to the top pole (end 1); the two equator rings are the
    # cylinder's ends
    theta0 = np.linspace(0.0, math.pi / 2, n_cap + 1)[1:]  # bottom hemisphere rings, excluding the pole
    rings_theta = np.concatenate([theta0, math.pi - theta0[::-1]])
    rings_end = np.concatenate([np.zeros(n_cap), np.ones(n_cap)])
    phi = np.linspace(0.0, 2 * math.pi, n_around, endpoint=False)
    st, ct = np.sin(rings_theta)[:, None], np.cos(rings_theta)[:, None]
    dirs = np.stack([st * np.cos(phi), st * np.sin(phi), -ct * np.ones_like(phi)], -1).reshape(-1, 3)
    ends = np.repeat(rings_end, n_around)
    dirs = np.concatenate([[[0.0, 0.0, -1.0]], dirs, [[0.0, 0.0, 1.0]]])
    ends = np.concatenate([[0.0], ends, [1.0]])
    n_rings = rings_theta.size
    tris = []

    def ring(r: int, j: int) -> int:
        return 1 + r * n_around + (j % n_around)

    for j in range(n_around):
        tris.append([0, ring(0, j + 1), ring(0, j)])
        for r in range(n_rings - 1):
            tris.append([ring(r, j), ring(r, j + 1), ring(r + 1, j + 1)])
            tris.append([ring(r, j), ring(r + 1, j + 1), ring(r + 1, j)])
        top = 1 + n_rings * n_around
        tris.append([ring(n_rings - 1, j), ring(n_rings - 1, j + 1), top])
    return ends, dirs, np.array(tris, dtype=np.int64)


def capsule_mesh(
    segments: ArrayLike,
    radius: ArrayLike = 0.05,
    colors: ArrayLike = DEFAULT_MESH_COLOR,
    *,
    n_around: int = 12,
    n_cap: int = 4,
) -> Mesh:
    """One capsule (cylinder with hemispherical ends) around each segment, per frame.

    Parameters
    ----------
    segments : array_like, shape (F, S, 2, 3) or (S, 2, 3)
        Capsule axes, e.g. from :func:`skeleton_segments`.
    radius : float or array_like, shape (S,)
        Capsule radii, ``>= 0``.
    colors : array_like, shape (3,) or (S, 3)
        One colour per capsule.
    n_around, n_cap : int
        Vertices around the axis, and rings per hemisphere (>= 3 and >= 1).

    Returns
    -------
    Mesh
        ``S * (2 * n_cap * n_around + 2)`` vertices; capsules of zero length are spheres.
    """
    seg = as_float_array("segments", segments, trailing=(2, 3))
    if seg.ndim == 3:
        seg = seg[None]
    if seg.ndim != 4:
        raise InvalidInputError(f"segments must have shape (F, S, 2, 3) or (S, 2, 3), got {seg.shape}")
    n_frames, n_seg = seg.shape[:2]
    rad = as_float_array("radius", radius)
    if rad.ndim == 0:
        rad = np.full(n_seg, float(rad))
    if rad.shape != (n_seg,) or (rad.size and rad.min() < 0):
        raise InvalidInputError(f"radius must be a number or shape ({n_seg},), >= 0, got shape {rad.shape}")
    if int(n_around) < 3 or int(n_cap) < 1:
        raise InvalidInputError(f"need n_around >= 3 and n_cap >= 1, got {n_around}, {n_cap}")
    ends, dirs, tris = _capsule_template(int(n_around), int(n_cap))
    a, b = seg[:, :, 0], seg[:, :, 1]
    axis = b - a
    length = np.linalg.norm(axis, axis=-1, keepdims=True)
    z = np.where(length > 1e-12, axis / np.maximum(length, 1e-300), np.array([0.0, 0.0, 1.0]))
    # a helper axis least aligned with z gives a well-conditioned frame (the capsule is symmetric about z,
    # so a frame that flips between frames does not show)
    helper = np.eye(3)[np.argmin(np.abs(z), axis=-1)]
    x = np.cross(helper, z)
    x /= np.linalg.norm(x, axis=-1, keepdims=True)
    y = np.cross(z, x)
    frame = np.stack([x, y, z], axis=-1)  # (F, S, 3, 3), columns are the local axes
    local = np.einsum("fsij,vj->fsvi", frame, dirs) * rad[None, :, None, None]
    base = np.where(ends[None, None, :, None] > 0.5, b[:, :, None], a[:, :, None])
    verts = (base + local).reshape(n_frames, -1, 3)
    n_tv = dirs.shape[0]
    all_tris = (tris[None] + n_tv * np.arange(n_seg)[:, None, None]).reshape(-1, 3)
    raw_cols = np.asarray(colors)
    cols = _as_colors("colors", raw_cols, 1, n_seg, "segment") if raw_cols.ndim == 2 else \
        _as_colors("colors", raw_cols, 1, 1, "segment")[0]
    vert_cols = np.repeat(cols[0], n_tv, axis=0) if cols.ndim == 3 else np.broadcast_to(cols, (n_seg * n_tv, 3))
    return Mesh(verts, all_tris, vert_cols)


def skeleton_segments(joint_positions: ArrayLike, parents: Sequence[int] | ArrayLike) -> FloatArray:
    """Bone segments from each joint's parent to the joint.

    Parameters
    ----------
    joint_positions : array_like, shape (..., J, 3)
        World positions of the joints, e.g. ``world_from_bone[..., :3, 3]`` from forward kinematics.
    parents : sequence of int, length J
        Parent index per joint, ``-1`` for roots.

    Returns
    -------
    ndarray, shape (..., S, 2, 3)
        ``[parent position, joint position]`` for each of the ``S`` joints that have a parent, in joint order.
    """
    pos = as_float_array("joint_positions", joint_positions, trailing=(None, 3), min_ndim=2)
    par = np.asarray(parents, dtype=np.int64).reshape(-1)
    n_joints = pos.shape[-2]
    if par.shape != (n_joints,):
        raise InvalidInputError(f"parents must have length {n_joints} (one per joint), got {par.shape[0]}")
    if par.size and (par.min() < -1 or par.max() >= n_joints):
        raise InvalidInputError(f"parents must be -1 or a joint index < {n_joints}, got {par.tolist()}")
    child = np.flatnonzero(par >= 0)
    return np.stack([pos[..., par[child], :], pos[..., child, :]], axis=-2)


def _nice_step(x: float) -> float:
    """The number 1, 2 or 5 times a power of ten closest above ``x``."""
    p = 10.0 ** math.floor(math.log10(x))
    for m in (1.0, 2.0, 5.0, 10.0):
        if m * p >= x * 0.999:
            return m * p
    return 10.0 * p


def ground_grid(
    points: ArrayLike,
    *,
    up: str = "y",
    height: float | None = None,
    spacing: float | None = None,
    extent: float = 1.5,
    color: ArrayLike = DEFAULT_GRID_COLOR,
    width: float = 1.0,
) -> Lines:
    """A square grid of lines on the ground plane under ``points`` (static).

    Parameters
    ----------
    points : array_like, shape (..., 3)
        What stands on the ground (all frames); the grid covers its footprint times ``extent``.
    up : {"y", "z"}
        World up axis.
    height : float, optional
        Height of the ground plane along ``up``; default: the lowest point.
    spacing : float, optional
        Distance between lines; default a round number giving about 10 to 25 cells across.
    extent : float
        Half-size of the grid relative to the larger half-size of the footprint (at least ``1``).
    """
    p = as_float_array("points", points, trailing=(3,)).reshape(-1, 3)
    if p.shape[0] == 0:
        raise InvalidInputError("points must hold at least one point, got an empty array")
    up_v, front, right = up_axes(up)
    h = float(np.min(p @ up_v)) if height is None else float(height)
    u, v = p @ right, p @ front
    cu, cv = 0.5 * (u.min() + u.max()), 0.5 * (v.min() + v.max())
    half = max(0.5 * (u.max() - u.min()), 0.5 * (v.max() - v.min()), 0.5 * float(np.ptp(p @ up_v)), 1e-6)
    half *= max(float(extent), 1.0)
    step = _nice_step(2 * half / 20.0) if spacing is None else float(spacing)
    if not (step > 0 and math.isfinite(step)) or 2 * half / step > 1000:
        raise InvalidInputError(f"spacing must be positive and give at most 1000 lines, got {spacing!r}")
    # snap to multiples of the step so the grid does not slide when the motion changes a little
    i0, i1 = math.floor((cu - half) / step), math.ceil((cu + half) / step)
    j0, j1 = math.floor((cv - half) / step), math.ceil((cv + half) / step)
    us, vs = np.arange(i0, i1 + 1) * step, np.arange(j0, j1 + 1) * step

    def world(a: FloatArray, b: FloatArray) -> FloatArray:
        return a[..., None] * right + b[..., None] * front + h * up_v

    seg_u = np.stack([world(us, np.full_like(us, vs[0])), world(us, np.full_like(us, vs[-1]))], axis=1)
    seg_v = np.stack([world(np.full_like(vs, us[0]), vs), world(np.full_like(vs, us[-1]), vs)], axis=1)
    return Lines(np.concatenate([seg_u, seg_v]), color, width=width)
