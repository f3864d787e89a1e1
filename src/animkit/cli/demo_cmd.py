"""``animkit demo``: run the end-to-end demo (:func:`animkit.demo.run_demo`) and print where the outputs went."""

from __future__ import annotations

from pathlib import Path

import click

from ..demo.scenario import DEMO_SPLINES
from ..errors import InvalidInputError
from ._options import parse_size


@click.command("demo")
@click.option("--out", "out", type=click.Path(file_okay=False, path_type=Path), default=Path("animkit-demo"),
              show_default=True, help="Output folder.")
@click.option("--spline", "spline", type=click.Choice(DEMO_SPLINES, case_sensitive=False), default="catmull-rom",
              show_default=True, help="Interpolation of every keyed channel.")
@click.option("--frames", "frames", type=int, default=48, show_default=True, help="Number of frames.")
@click.option("--fps", "fps", type=float, default=24.0, show_default=True, help="Frames per second.")
@click.option("--size", "size_text", default="480x360", show_default=True, metavar="WxH", help="Image size.")
@click.option("--model", "model", type=click.Path(exists=True, dir_okay=False, path_type=Path), default=None,
              help="Demo on a glTF (.gltf/.glb) or BVH file instead of the built-in character.")
@click.option("--backend", type=click.Choice(["auto", "moderngl", "numpy"]), default="auto", show_default=True,
              help="Renderer: moderngl (headless EGL) or the pure-numpy fallback.")
@click.option("--no-progress", "no_progress", is_flag=True, help="No progress bar.")
@click.option("--mocap", "mocap", type=click.Path(exists=True, dir_okay=False, path_type=Path), default=None,
              metavar="FILE.bvh", help="Play a motion capture clip on the built-in humanoid (retargeted).")
@click.pass_context
def demo(ctx: click.Context, out: Path, spline: str, frames: int, fps: float, size_text: str, model: Path | None,
         backend: str, no_progress: bool, mocap: Path | None) -> None:
    """Animate the built-in humanoid end to end (keys, IK reach, skinning) and write glb, GIF, plots, report.

    Outputs in --out: demo.glb, demo.gif (demo.mp4 with the video extra), curves.png, weights_<bone>.png,
    spline_report.txt, demo_keys.clip.json and summary.txt.  With --mocap FILE.bvh: the clip retargeted onto
    the humanoid as mocap.gif (mocap.mp4), mocap.glb and summary.txt (the whole clip unless --frames is given).
    """
    size = parse_size(size_text, "480x360")
    if mocap is not None:
        from ..demo.mocap import run_mocap_demo

        if model is not None:
            raise InvalidInputError("--mocap and --model are exclusive")
        given = ctx.get_parameter_source("frames") != click.core.ParameterSource.DEFAULT
        res = run_mocap_demo(mocap, out, fps=fps, frames=frames if given else None, size=size,
                             progress=not no_progress, backend=backend)
        click.echo(res.summary.split("\n\nbone mapping")[0].rstrip())
        return
    from ..demo.pipeline import run_demo

    result = run_demo(out, spline=spline, frames=frames, fps=fps, size=size, model=model,
                      progress=not no_progress, backend=backend)
    click.echo(result.summary.rstrip())
