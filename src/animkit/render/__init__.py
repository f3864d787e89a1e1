"""Off-screen rendering of animated meshes, bones and stick figures to frames, images, GIF and MP4.

:func:`render_frames` draws triangle meshes (:class:`Mesh`, per-frame positions and per-vertex colours) and line
segments (:class:`Lines`, e.g. a bone overlay) over a ground grid, for every frame at once, and returns a
``uint8`` array ``(F, H, W, 3)`` that also reports which backend ran. Two backends: moderngl through a headless
EGL context (fast; Mesa's llvmpipe needs no GPU) and a pure-numpy z-buffer rasterizer used when EGL or
moderngl is missing. :func:`fit_camera` frames a whole motion from a 3/4 view; :func:`save_image` and
:func:`save_animation` write PNG, GIF and MP4 atomically; :func:`load_drawables` is what ``animkit render`` draws
for a glTF, BVH or JSON rig file. Needs the ``viz`` extra for moderngl and the image
writers (``pip install "animkit[viz]"``), plus the ``video`` extra for MP4.
"""

from __future__ import annotations

from ._render import BACKENDS, Frames, FrameStream, RenderInfo, available_backends, iter_frames, render_frames
from .camera import Camera, fit_camera, look_at, perspective
from .drawables import RenderSource, load_drawables
from .heatmap import heat_colors
from .scene import Lines, Mesh, box_mesh, capsule_mesh, ground_grid, skeleton_segments, vertex_normals
from .video import save_animation, save_image

__all__ = [
    "BACKENDS",
    "Camera",
    "FrameStream",
    "Frames",
    "Lines",
    "Mesh",
    "RenderInfo",
    "RenderSource",
    "available_backends",
    "box_mesh",
    "capsule_mesh",
    "fit_camera",
    "ground_grid",
    "heat_colors",
    "iter_frames",
    "load_drawables",
    "look_at",
    "perspective",
    "render_frames",
    "save_animation",
    "save_image",
    "skeleton_segments",
    "vertex_normals",
]
