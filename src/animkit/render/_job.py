"""What :func:`animkit.render.render_frames` hands to a backend, and the shading model both backends share.

A :class:`Prepared` job holds everything a backend draws: frame count, image size, one camera and light per
frame, the meshes and line sets (each with per-frame or constant data, broadcast chunk by chunk).  Shading is
two-sided Lambert with a directional light plus ambient, ``shade = ambient + (1 - ambient) * intensity * |n . l|``,
colour ``= clip(vertex_colour * shade, 0, 1)`` (:func:`shade`; the moderngl backend's fragment shader computes
the same per fragment).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .camera import Camera
from .scene import vertex_normals

__all__ = ["LinesJob", "MeshJob", "Prepared", "shade", "to_uint8"]

FloatArray = NDArray[np.float64]


@dataclass
class MeshJob:
    positions: FloatArray  # (1 or F, V, 3)
    triangles: NDArray[np.int64]  # (T, 3)
    colors: FloatArray  # (1 or F, V, 3)

    def chunk(self, f0: int, f1: int) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Positions, vertex normals and colours for frames f0:f1, broadcast to f1 - f0 frames."""
        n = f1 - f0
        pos = self.positions[f0:f1] if self.positions.shape[0] > 1 else self.positions
        nrm = vertex_normals(pos, self.triangles)
        col = self.colors[f0:f1] if self.colors.shape[0] > 1 else self.colors
        v = pos.shape[1]
        return (np.broadcast_to(pos, (n, v, 3)), np.broadcast_to(nrm, (n, v, 3)), np.broadcast_to(col, (n, v, 3)))


@dataclass
class LinesJob:
    segments: FloatArray  # (1 or F, S, 2, 3)
    colors: FloatArray  # (1 or F, S, 3)
    width: float
    on_top: bool

    def chunk(self, f0: int, f1: int) -> tuple[FloatArray, FloatArray]:
        n = f1 - f0
        seg = self.segments[f0:f1] if self.segments.shape[0] > 1 else self.segments
        col = self.colors[f0:f1] if self.colors.shape[0] > 1 else self.colors
        s = seg.shape[1]
        return np.broadcast_to(seg, (n, s, 2, 3)), np.broadcast_to(col, (n, s, 3))


@dataclass
class Prepared:
    size: tuple[int, int]
    n_frames: int
    cameras: tuple[Camera, ...]
    clip_from_world: FloatArray  # (F, 4, 4)
    light_dir: FloatArray  # (F, 3) unit, towards the light
    light_intensity: FloatArray  # (F,)
    ambient: float
    background: FloatArray  # (3,)
    meshes: list[MeshJob] = field(default_factory=list)
    lines: list[LinesJob] = field(default_factory=list)
    antialias: bool = False


def shade(normals: FloatArray, colors: FloatArray, light_dir: FloatArray, intensity: FloatArray,
           ambient: float) -> FloatArray:
    """Two-sided Lambert per vertex: normals/colours (n, V, 3), light_dir (n, 3), intensity (n,)."""
    lam = np.abs(np.einsum("fvk,fk->fv", normals, light_dir))
    shade = ambient + (1.0 - ambient) * intensity[:, None] * lam
    result: FloatArray = np.clip(colors * shade[..., None], 0.0, 1.0)
    return result


def to_uint8(rgb: NDArray[Any]) -> NDArray[np.uint8]:
    return np.clip(np.rint(np.asarray(rgb) * 255.0), 0, 255).astype(np.uint8)
