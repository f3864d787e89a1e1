"""The public entry point :func:`render_frames`, and the choice of backend.

``render_frames`` validates its arguments once, fits a camera when none is given, adds the ground grid, and
passes a :class:`~animkit.render._job.Prepared` job to a backend (``_moderngl`` or ``_raster``), which yields
frames in chunks.  The job and the shading model both backends share live in :mod:`animkit.render._job`, below
the backends, so neither backend imports this module.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._shapes import as_float_array
from ..errors import InvalidInputError, MissingDependencyError
from ._job import LinesJob, MeshJob, Prepared
from .camera import Camera, _check_size, fit_camera
from .scene import Lines, Mesh, ground_grid

__all__ = ["BACKENDS", "FrameStream", "Frames", "RenderInfo", "available_backends", "iter_frames", "render_frames"]

FloatArray = NDArray[np.float64]
BACKENDS = ("moderngl", "numpy")
DEFAULT_BACKGROUND = (0.97, 0.97, 0.98)


@dataclass(frozen=True)
class RenderInfo:
    """How a render was made (the CLI prints ``backend`` and ``renderer``).

    Attributes
    ----------
    backend : str
        ``"moderngl"`` or ``"numpy"``: the backend that actually ran.
    renderer : str
        Human-readable device, e.g. ``"llvmpipe (LLVM 15.0.6, 256 bits)"`` or ``"numpy z-buffer rasterizer"``.
    size : (int, int)
        ``(width, height)`` in pixels.
    n_frames : int
    cameras : tuple of Camera
        One per frame (the same object repeated for a static camera).
    fallback_reason : str or None
        With ``backend="auto"``: why moderngl was not used, if it was not.
    seconds : float
        Wall time of the render (0 until a stream is exhausted).
    """

    backend: str
    renderer: str
    size: tuple[int, int]
    n_frames: int
    cameras: tuple[Camera, ...]
    fallback_reason: str | None = None
    seconds: float = 0.0


class Frames(np.ndarray):
    """A ``uint8`` array ``(F, H, W, 3)`` of rendered frames that also carries :class:`RenderInfo` as ``.info``.

    It behaves as a plain ndarray: indexing and slicing keep ``.info``; arithmetic, comparisons and reductions
    return plain arrays and numbers; ``np.asarray(frames)`` drops the extra.
    """

    info: RenderInfo | None

    def __new__(cls, array: NDArray[np.uint8], info: RenderInfo | None = None) -> Frames:
        obj = np.asarray(array).view(cls)
        obj.info = info
        return obj

    def __array_finalize__(self, obj: Any) -> None:
        self.info = getattr(obj, "info", None)

    def __array_wrap__(self, obj: Any, context: Any = None, return_scalar: bool = False) -> Any:
        # arithmetic and reductions give plain arrays / scalars: only the frames themselves carry the info
        arr = np.asarray(obj)
        return arr[()] if return_scalar else arr

    @property
    def backend(self) -> str | None:
        """The backend that made these frames (``"moderngl"`` or ``"numpy"``)."""
        return None if self.info is None else self.info.backend


def _as_list(name: str, value: Any, kind: type) -> list[Any]:
    if value is None:
        return []
    if isinstance(value, kind):
        return [value]
    try:
        items = list(value)
    except TypeError as err:
        raise InvalidInputError(f"{name} must be a {kind.__name__} or a sequence of them, got {type(value).__name__}") \
            from err
    for i, it in enumerate(items):
        if not isinstance(it, kind):
            raise InvalidInputError(f"{name}[{i}] must be a {kind.__name__}, got {type(it).__name__}")
    return items


def _default_light(cam: Camera) -> FloatArray:
    """Towards a light above, slightly left of and behind the camera (a key light over the left shoulder)."""
    view = cam.camera_from_world()
    right, up, back = view[0, :3], view[1, :3], view[2, :3]
    d = -0.45 * right + 0.65 * up + 1.0 * back
    return d / np.linalg.norm(d)


def _prepare(
    meshes: Any,
    lines: Any,
    *,
    camera: Any,
    size: Any,
    grid: Any,
    up: str,
    background: ArrayLike,
    light_dir: ArrayLike | None,
    light_intensity: ArrayLike,
    ambient: float,
    antialias: bool,
) -> Prepared:
    width, height = _check_size(size)
    mesh_list: list[Mesh] = _as_list("meshes", meshes, Mesh)
    line_list: list[Lines] = _as_list("lines", lines, Lines)
    cams: list[Camera] | None = None
    if camera is not None:
        cams = _as_list("camera", camera, Camera)
        if not cams:
            raise InvalidInputError("camera must be a Camera or a non-empty sequence of cameras")
    intensity = as_float_array("light_intensity", light_intensity)
    if intensity.ndim > 1 or (intensity.size and intensity.min() < 0):
        raise InvalidInputError(f"light_intensity must be a number >= 0 or one per frame, got shape {intensity.shape}")
    counts: dict[str, int] = {}
    for i, m in enumerate(mesh_list):
        counts[f"meshes[{i}]"] = max(m.n_frames, m.colors.shape[0])
    for i, ln in enumerate(line_list):
        counts[f"lines[{i}]"] = max(ln.n_frames, ln.colors.shape[0])
    if cams is not None:
        counts["camera"] = len(cams)
    if intensity.ndim == 1:
        counts["light_intensity"] = intensity.shape[0]
    n_frames = max([1, *counts.values()])
    bad = {k: v for k, v in counts.items() if v not in (1, n_frames)}
    if bad:
        desc = ", ".join(f"{k} has {v}" for k, v in counts.items())
        raise InvalidInputError(f"frame counts must all be 1 or the same number; {desc}")
    if not (0.0 <= float(ambient) <= 1.0):
        raise InvalidInputError(f"ambient must be in [0, 1], got {ambient!r}")
    bg = as_float_array("background", background, trailing=(3,))
    if bg.shape != (3,) or bg.min() < 0 or bg.max() > 1:
        raise InvalidInputError(f"background must be an RGB triple in [0, 1], got {np.asarray(background).tolist()}")

    content = [m.positions.reshape(-1, 3) for m in mesh_list] + [ln.segments.reshape(-1, 3) for ln in line_list]
    points = np.concatenate(content) if content else np.zeros((0, 3))
    aspect = width / height
    if cams is None:
        if points.shape[0] == 0:
            raise InvalidInputError("nothing to frame: pass meshes or lines, or a camera")
        cams = [fit_camera(points, aspect=aspect, up=up)]
    if len(cams) == 1:
        cams = cams * n_frames
    grid_lines: Lines | None = None
    if isinstance(grid, Lines):
        grid_lines = grid
    elif grid:
        grid_lines = ground_grid(points if points.shape[0] else np.zeros((1, 3)), up=up)
    clip = np.stack([c.clip_from_world(aspect) for c in cams])
    if light_dir is None:
        ld = np.stack([_default_light(c) for c in cams])
    else:
        ld0 = as_float_array("light_dir", light_dir, trailing=(3,))
        nrm = np.linalg.norm(ld0, axis=-1, keepdims=True)
        if ld0.ndim > 2 or (ld0.ndim == 2 and ld0.shape[0] not in (1, n_frames)) or np.any(nrm < 1e-12):
            raise InvalidInputError(f"light_dir must be a non-zero (3,) or ({n_frames}, 3) direction, got {ld0.shape}")
        ld = np.broadcast_to(ld0 / nrm, (n_frames, 3)).copy()
    inten = np.broadcast_to(intensity, (n_frames,)).astype(np.float64)
    prep = Prepared((width, height), n_frames, tuple(cams), clip, ld, inten, float(ambient), np.array(bg, dtype=np.float64),
                     antialias=bool(antialias))
    prep.meshes = [MeshJob(np.asarray(m.positions), np.asarray(m.triangles), np.asarray(m.colors))
                   for m in mesh_list if m.n_triangles and m.n_vertices]
    all_lines = ([grid_lines] if grid_lines is not None else []) + line_list
    prep.lines = [LinesJob(np.asarray(ln.segments), np.asarray(ln.colors), ln.width, ln.on_top)
                  for ln in all_lines if ln.n_segments]
    return prep


def _backend_module(name: str) -> Any:
    if name == "moderngl":
        from . import _moderngl

        return _moderngl
    from . import _raster

    return _raster


def available_backends() -> dict[str, str | None]:
    """Which backends work here: ``{"moderngl": None or the reason it does not, "numpy": None}``."""
    from . import _moderngl

    return {"moderngl": _moderngl.unavailable_reason(), "numpy": None}


def _choose(backend: str) -> tuple[Any, str | None]:
    if backend not in ("auto", *BACKENDS):
        raise InvalidInputError(f"backend must be 'auto', 'moderngl' or 'numpy', got {backend!r}")
    if backend == "numpy":
        return _backend_module("numpy"), None
    mod = _backend_module("moderngl")
    reason = mod.unavailable_reason()
    if reason is None:
        return mod, None
    if backend == "moderngl":
        raise MissingDependencyError(f"the moderngl backend is not available: {reason}")
    return _backend_module("numpy"), reason


class FrameStream:
    """Frames rendered lazily, in chunks: iterate for ``uint8`` arrays of shape ``(n, H, W, 3)``.

    ``info`` is known before the first chunk (``info.seconds`` is filled in once the stream is exhausted).
    Use it to write long animations without holding every frame in memory (``save_animation`` accepts it).
    """

    def __init__(self, prep: Prepared, module: Any, fallback_reason: str | None) -> None:
        self._prep = prep
        self._module = module
        self.info = RenderInfo(module.NAME, module.renderer_name(), prep.size, prep.n_frames, prep.cameras,
                               fallback_reason)

    def __len__(self) -> int:
        return self._prep.n_frames

    def __iter__(self) -> Iterator[NDArray[np.uint8]]:
        t0 = time.perf_counter()
        yield from self._module.render_chunks(self._prep)
        self.info = dataclasses.replace(self.info, seconds=time.perf_counter() - t0)


_COMMON_DOC = """
    Parameters
    ----------
    meshes : Mesh or sequence of Mesh, optional
        Animated triangle meshes (positions ``(F, V, 3)``, triangles ``(T, 3)``, colours per vertex).
    lines : Lines or sequence of Lines, optional
        Line segments ``(F, S, 2, 3)`` with colours, e.g. a bone overlay (``on_top=True``) or a stick figure.
    camera : Camera or sequence of Camera, optional
        One camera, or one per frame (a keyed camera). Default: :func:`fit_camera` over every point of every
        frame, so the whole motion stays in view.
    size : (int, int)
        ``(width, height)`` in pixels (default 640 x 480).
    backend : {"auto", "moderngl", "numpy"}
        ``"moderngl"`` draws with OpenGL 3.3 through a headless EGL context (Mesa llvmpipe needs no GPU);
        ``"numpy"`` is the pure-numpy z-buffer rasterizer; ``"auto"`` (default) uses moderngl when it works and
        falls back to numpy otherwise (``info.fallback_reason`` says why).
    grid : bool or Lines
        Draw a ground grid under the content (default True), or the given grid.
    up : {"y", "z"}
        World up axis for the default camera and the grid (glTF and BVH are y-up; Blender is z-up).
    background : RGB in [0, 1]
    light_dir : array_like, shape (3,) or (F, 3), optional
        World direction towards a directional light; default: over the camera's left shoulder, per frame.
    light_intensity : float or array_like, shape (F,)
        Multiplies the diffuse term (a keyed light); default 1.
    ambient : float
        Ambient fraction in [0, 1] (default 0.3).
    antialias : bool
        Smooth edges (default False): 4x multisampling with moderngl, 2 x 2 supersampling with numpy (about 4x
        slower there).

    The number of frames ``F`` is the largest frame count among the drawables, cameras and intensities; each
    of them must have that many frames or exactly one (then it is the same in every frame).
"""


def iter_frames(
    meshes: Mesh | Sequence[Mesh] | None = None,
    lines: Lines | Sequence[Lines] | None = None,
    *,
    camera: Camera | Sequence[Camera] | None = None,
    size: tuple[int, int] = (640, 480),
    backend: str = "auto",
    grid: bool | Lines = True,
    up: str = "y",
    background: ArrayLike = DEFAULT_BACKGROUND,
    light_dir: ArrayLike | None = None,
    light_intensity: ArrayLike = 1.0,
    ambient: float = 0.3,
    antialias: bool = False,
) -> FrameStream:
    prep = _prepare(meshes, lines, camera=camera, size=size, grid=grid, up=up, background=background,
                    light_dir=light_dir, light_intensity=light_intensity, ambient=ambient, antialias=antialias)
    module, reason = _choose(backend)
    return FrameStream(prep, module, reason)


def render_frames(
    meshes: Mesh | Sequence[Mesh] | None = None,
    lines: Lines | Sequence[Lines] | None = None,
    *,
    camera: Camera | Sequence[Camera] | None = None,
    size: tuple[int, int] = (640, 480),
    backend: str = "auto",
    grid: bool | Lines = True,
    up: str = "y",
    background: ArrayLike = DEFAULT_BACKGROUND,
    light_dir: ArrayLike | None = None,
    light_intensity: ArrayLike = 1.0,
    ambient: float = 0.3,
    antialias: bool = False,
) -> Frames:
    stream = iter_frames(meshes, lines, camera=camera, size=size, backend=backend, grid=grid, up=up,
                         background=background, light_dir=light_dir, light_intensity=light_intensity,
                         ambient=ambient, antialias=antialias)
    chunks = list(stream)
    w, h = stream.info.size
    out = np.concatenate(chunks) if chunks else np.zeros((0, h, w, 3), np.uint8)
    return Frames(out, stream.info)


iter_frames.__doc__ = (
    "Render frames lazily; returns a :class:`FrameStream` (iterate for chunks ``(n, H, W, 3)`` uint8, ``.info``)."
    "\n" + _COMMON_DOC
)
render_frames.__doc__ = (
    "Render every frame off-screen into one ``uint8`` array ``(F, H, W, 3)`` (rows top to bottom, RGB)."
    "\n" + _COMMON_DOC + """
    Returns
    -------
    Frames
        An ndarray subclass; ``frames.info`` is a :class:`RenderInfo` and ``frames.backend`` names the backend
        that ran.

    Examples
    --------
    >>> import numpy as np
    >>> from animkit.render import box_mesh, render_frames
    >>> frames = render_frames(box_mesh(), size=(64, 48), backend="numpy")
    >>> frames.shape, frames.dtype, frames.backend
    ((1, 48, 64, 3), dtype('uint8'), 'numpy')
"""
)
