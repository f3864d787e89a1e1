"""``animkit render FILE -o OUT.(png|gif|mp4)``: render a glTF or BVH animation off-screen.

glTF (``.gltf``/``.glb``): every triangle primitive, skinned and morphed ones deformed per frame (sampled with
:func:`animkit.io.gltf.bake`), static ones placed by their node; ``--bones`` overlays the skin joints and
``--weights BONE`` colours skinned vertices by that joint's weight. BVH: the skeleton posed by
:func:`animkit.rig.forward_kinematics` every frame, drawn as capsules around the bones (``--style capsules``,
radius from the skeleton) or as a stick figure (``--style sticks``).

Frame ``k`` of the output is the pose at time ``k / fps`` seconds; ``--frames START:END`` picks output frames
(end exclusive, Python slice rules), ``--frames N`` one frame. The default fps is the BVH file's rate divided
down to at most 30 (120 Hz mocap renders at 30), or 30 for glTF. A ``.png`` output renders the first frame
unless ``--frames`` selects more (then ``name_0000.png``, ...).
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import click

from ..errors import InvalidInputError
from ..render.drawables import load_drawables
from ._options import parse_size

__all__ = ["render"]


@click.command("render")
@click.argument("file", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option("-o", "--output", "out", required=True, type=click.Path(dir_okay=False, path_type=Path),
              help="Output file: .png (still or numbered sequence), .gif or .mp4 (needs animkit[video]).")
@click.option("--frames", "frame_spec", default=None, metavar="N|START:END",
              help="Output frames to render (frame k is at time k/fps; end exclusive). Default: all (.png: 0).")
@click.option("--fps", type=float, default=None,
              help="Output frame rate. Default: the BVH rate divided down to <= 30, or 30 for glTF.")
@click.option("--size", "size_text", default="640x480", show_default=True, metavar="WxH", help="Image size.")
@click.option("--bones", is_flag=True, help="Overlay the bones (drawn over the body).")
@click.option("--weights", "weight_bone", default=None, metavar="BONE",
              help="Colour skinned vertices by this joint's skin weight (glTF).")
@click.option("--style", type=click.Choice(["capsules", "sticks"]), default="capsules", show_default=True,
              help="How to draw a BVH skeleton.")
@click.option("--animation", default=None, metavar="NAME|INDEX", help="glTF animation (default: the first).")
@click.option("--backend", type=click.Choice(["auto", "moderngl", "numpy"]), default="auto", show_default=True,
              help="Renderer: moderngl (headless EGL) or the pure-numpy fallback.")
@click.option("--grid/--no-grid", default=True, show_default=True, help="Ground grid.")
@click.option("--up", type=click.Choice(["y", "z"]), default="y", show_default=True,
              help="World up axis (glTF and BVH are y-up).")
@click.option("--scale", type=float, default=None, help="Multiply every length by this factor (the grid is 1 unit).")
@click.option("--to-meters", is_flag=True, help="Scale to metres (factor from the rest height).")
@click.option("--antialias/--no-antialias", default=None,
              help="Smooth edges. Default: on with moderngl, off with the (then 4x slower) numpy fallback.")
def render(file: Path, out: Path, frame_spec: str | None, fps: float | None, size_text: str, bones: bool,
           weight_bone: str | None, style: str, animation: str | None, backend: str, grid: bool, up: str,
           scale: float | None, to_meters: bool, antialias: bool | None) -> None:
    """Render FILE (glTF skinned/animated, or BVH) to OUT: a PNG, a GIF or an MP4, camera fitted to the motion."""
    from ..render import available_backends, iter_frames, save_animation, save_image

    size = parse_size(size_text, "640x480")
    suffix = out.suffix.lower()
    if suffix not in (".png", ".gif", ".mp4"):
        raise InvalidInputError(f"-o must end in .png, .gif or .mp4, got {out.name!r}")
    _check_writable_dir(out)
    if suffix == ".mp4":
        try:
            import imageio_ffmpeg  # noqa: F401
        except ImportError as err:
            from ..errors import MissingDependencyError

            raise MissingDependencyError(
                "writing MP4 needs imageio-ffmpeg: pip install 'animkit[video]' (or write a .gif)") from err
    t0 = time.perf_counter()
    src = load_drawables(file, fps=fps, frames=frame_spec, still=(suffix == ".png"), bones=bones,
                         weights=weight_bone, style=style, animation=animation, scale=scale, to_meters=to_meters)
    click.echo(src.description, err=True)
    if antialias is None:
        antialias = backend == "moderngl" or (backend == "auto" and available_backends()["moderngl"] is None)
    stream = iter_frames(src.meshes, src.lines, size=size, backend=backend, grid=grid, up=up, antialias=antialias,
                         ambient=src.ambient)
    n = len(stream)
    info = stream.info
    if suffix == ".png" and n == 1:
        chunk = next(iter(stream))
        written = [save_image(out, chunk[0])]
    else:
        written = save_animation(out, _progress(stream, n), fps=src.fps)
    seconds = time.perf_counter() - t0
    backend_text = info.backend + (f" ({info.renderer})" if info.renderer else "")
    if info.fallback_reason:
        backend_text += f"; moderngl unavailable: {info.fallback_reason}"
    where = written[0] if len(written) == 1 else f"{written[0]} .. {written[-1].name}"
    click.echo(f"rendered {n} frame{'s' if n != 1 else ''} {size[0]}x{size[1]} with {backend_text} in "
               f"{seconds:.1f} s -> {where}")


def _check_writable_dir(out: Path) -> None:
    """Fail before rendering when the output's folder is missing or not writable."""
    import os

    parent = out.parent if str(out.parent) else Path(".")
    if not parent.is_dir():
        raise InvalidInputError(f"-o {str(out)!r}: the folder {str(parent)!r} does not exist")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise InvalidInputError(f"-o {str(out)!r}: the folder {str(parent)!r} is not writable")
    if out.is_dir():
        raise InvalidInputError(f"-o {str(out)!r} is a folder; give a file name ending in .png, .gif or .mp4")


def _progress(stream: Any, n: int) -> Any:
    """Pass the chunks through, with a progress bar on an interactive terminal."""
    import sys

    if n < 30 or not sys.stderr.isatty():
        yield from stream
        return
    from rich.progress import Progress

    with Progress(transient=True) as bar:
        task = bar.add_task("rendering", total=n)
        for chunk in stream:
            bar.advance(task, len(chunk))
            yield chunk
