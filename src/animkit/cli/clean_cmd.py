"""``animkit clean IN --out OUT`` (filters, spikes, gaps, foot skate) and ``animkit reduce IN --out OUT``.

Thin: parse, call :mod:`animkit.cleanup` and :mod:`animkit.io.motionfile`, print.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import click

_FILTERS = ("butterworth", "savgol", "gaussian", "spline", "none")


def _gltf_options(f: Any) -> Any:
    f = click.option("--fps", type=float, default=None,
                     help="glTF: sample rate (default the animation's own key rate).")(f)
    f = click.option("--animation", default=None, help="glTF: animation name or index (default the first).")(f)
    f = click.option("--skin", type=int, default=0, show_default=True, help="glTF: skin whose joints are the "
                                                                             "skeleton.")(f)
    return f


def _report_path(report: str | None) -> Path | None:
    from ..errors import InvalidInputError

    if report is None or report == "-":
        return None
    p = Path(report)
    if p.suffix.lower() != ".png":
        raise InvalidInputError(f"--report writes a .png figure, got {report!r} (use --report alone for the table)")
    if not p.resolve().parent.is_dir():
        raise InvalidInputError(f"--report: folder {str(p.parent)!r} does not exist")
    return p


def _table(title: str, headers: tuple[str, ...], rows: Sequence[tuple[str, ...]], caption: str | None = None
           ) -> None:
    from rich.console import Console
    from rich.table import Table

    table = Table(title=title, caption=caption, show_lines=False)
    for h in headers:
        table.add_column(h, no_wrap=True)
    for r in rows:
        table.add_row(*r)
    import shutil

    Console(width=max(160, shutil.get_terminal_size().columns)).print(table)


def _anim(animation: str | None) -> int | str | None:
    if animation is not None and animation.strip().lstrip("-").isdigit():
        return int(animation)
    return animation


@click.command("clean")
@click.argument("src", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option("--out", "out", required=True, type=click.Path(dir_okay=False, path_type=Path),
              help="Output .bvh or .glb (written atomically).")
@click.option("--filter", "filter_", type=click.Choice(_FILTERS), default="butterworth", show_default=True,
              help="Low-pass filter ('none' to skip).")
@click.option("--cutoff", type=float, default=None, help="Filter cut-off in Hz, -3 dB [default: 6].")
@click.option("--order", type=int, default=2, show_default=True, help="Butterworth order (each pass).")
@click.option("--despike", is_flag=True, help="Find and repair spike frames (joint velocity, median/MAD).")
@click.option("--fill-gaps", is_flag=True, help="Fill channels that read exactly zero (lost tracking).")
@click.option("--feet", is_flag=True, help="Fix foot skate (contacts, plants, two-bone IK).")
@click.option("--feet-joints", default=None,
              help="Ankle joints, comma-separated, optionally ankle:toe (e.g. LeftFoot,RightFoot).")
@click.option("--blend", type=float, default=0.1, show_default=True, help="Seconds a foot correction fades.")
@click.option("--floor", type=float, default=None, help="Floor height along y (file units) [default: from the "
                                                        "planted feet].")
@click.option("--report", default=None, is_flag=False, flag_value="-", metavar="[PNG]",
              help="Print a table; with a .png path also draw the figure.")
@_gltf_options
def clean(src: Path, out: Path, filter_: str, cutoff: float | None, order: int, despike: bool, fill_gaps: bool,
          feet: bool, feet_joints: str | None, blend: float, floor: float | None, report: str | None, skin: int,
          animation: str | None, fps: float | None) -> None:
    """Clean the motion capture in SRC (.bvh, .glb, .gltf) and write it to OUT (.bvh or .glb).

    \b
    Steps, in order: --fill-gaps, --despike, the --filter (default 6 Hz zero-phase Butterworth; rotations on
    the rotation manifold), --feet (plants every foot contact and reaches it by two-bone IK).  Thresholds are in
    body heights, so any file units work.  A glTF input keeps its meshes, skins and other animations.
    """
    from ..cleanup import clean as run_clean
    from ..errors import InvalidInputError
    from ..io.motionfile import load_motion, save_motion

    png = _report_path(report)
    if out.suffix.lower() not in (".bvh", ".glb"):
        raise InvalidInputError(f"--out must be .bvh or .glb, got {out.name!r}")
    if not out.resolve().parent.is_dir():
        raise InvalidInputError(f"--out: folder {str(out.parent)!r} does not exist")
    source = load_motion(src, skin=skin, animation=_anim(animation), fps=fps)
    result = run_clean(source.motion, filter=None if filter_ == "none" else filter_, cutoff=cutoff, order=order,
                       despike=despike, fill_gaps=fill_gaps, feet=feet, feet_joints=feet_joints, blend=blend,
                       floor=floor)
    save_motion(out, result.motion, source)
    if report is not None:
        from ..cleanup.report import clean_rows

        _table(f"animkit clean {src.name}", ("step", "result"), clean_rows(result))
        if png is not None:
            from ..cleanup.report import plot_clean

            click.echo(f"wrote {plot_clean(result, png)}")
    click.echo(f"wrote {out} ({result.motion.n_frames} frames, {result.motion.skeleton.n_bones} joints)")


@click.command("reduce")
@click.argument("src", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option("--out", "out", required=True, type=click.Path(dir_okay=False, path_type=Path),
              help="Output .glb (STEP / LINEAR / CUBICSPLINE samplers) or clip .json.")
@click.option("--tolerance", type=float, required=True,
              help="Largest joint position error allowed in any frame (see --units).")
@click.option("--units", type=click.Choice(["height", "file"]), default="height", show_default=True,
              help="--tolerance in body heights (0.01 = 1%) or in file units.")
@click.option("--kinds", default="step,linear,hermite", show_default=True,
              help="Channel kinds allowed, comma-separated.")
@click.option("--report", default=None, is_flag=False, flag_value="-", metavar="[PNG]",
              help="Print a table (with the greedy per-channel peer); with a .png path also draw the figure.")
@_gltf_options
def reduce(src: Path, out: Path, tolerance: float, units: str, kinds: str, report: str | None, skin: int,
           animation: str | None, fps: float | None) -> None:
    """Keep few keys per channel of SRC so that no joint moves more than --tolerance; write OUT (.glb, .json).

    \b
    Every joint (and leaf-bone tip) stays within the tolerance of the dense motion in every frame, checked by
    forward kinematics of the written clip.  A glTF input keeps its meshes, skins and other animations.
    """
    from ..cleanup import greedy_decimate, reduce_motion
    from ..errors import InvalidInputError
    from ..io.motionfile import load_motion, save_clip_file

    png = _report_path(report)
    if out.suffix.lower() == ".bvh":
        raise InvalidInputError("BVH stores every frame, so it cannot hold reduced keys; write .glb "
                                "(CUBICSPLINE / LINEAR samplers) or a clip .json")
    if out.suffix.lower() not in (".glb", ".json"):
        raise InvalidInputError(f"--out must be .glb or .json, got {out.name!r}")
    if not out.resolve().parent.is_dir():
        raise InvalidInputError(f"--out: folder {str(out.parent)!r} does not exist")
    kind_list = [k.strip() for k in kinds.split(",") if k.strip()]
    if not (tolerance > 0):  # before reading the file: a bad bound is a usage error
        raise InvalidInputError(f"--tolerance must be positive, got {tolerance!r}")
    source = load_motion(src, skin=skin, animation=_anim(animation), fps=fps)
    clip, rep = reduce_motion(source.motion, tolerance, units=units, kinds=kind_list)
    save_clip_file(out, clip, source.motion.skeleton, source)
    if report is not None:
        from ..cleanup.report import reduce_rows

        peers = [greedy_decimate(source.motion, t)[1] for t in (1e-4, 1e-2)]
        rows = reduce_rows([rep, *peers])
        _table(f"animkit reduce {src.name}", ("method", "keys kept", "kinds", "worst joint error", "where"), rows,
               caption="greedy peer: gltf-transform-style per-channel decimation of every frame's keys (resample)")
        if png is not None:
            from ..cleanup.report import plot_reduce

            click.echo(f"wrote {plot_reduce(source.motion, clip, rep, png)}")
    click.echo(f"wrote {out} ({rep.keys} of {rep.dense_keys} keys, {100 * rep.fraction:.2f}%; worst joint error "
               f"{rep.worst_error:.4g} file units, {100 * rep.worst_error_height:.3g}% of body height)")
