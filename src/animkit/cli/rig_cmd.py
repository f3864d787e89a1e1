"""``animkit info FILE`` (hierarchy, channels, frames, duration) and ``animkit bake FILE --out OUT``.

``bake`` writes the schema of :mod:`animkit.io.bake` (``docs/dataset.md``): by default ``positions[F, J, 3]``
float32 in file units at the file's rate, plus what the options ask for; ``--matrices`` keeps the pre-schema
layout (BVH ``joint_world[F, J, 4, 4]`` / ``end_world``, glTF ``node_world`` and deformed vertices).  The work is
the library's (:func:`animkit.io.bake.bake_file`); this module parses options and prints.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import click
import numpy as np

from ._bake_opts import bake_options, options_from_cli

_PROGRESS_BYTES = 2 << 20  # files above this size get a progress bar


def _num(x: float) -> str:
    """``x`` with 4 significant digits; ``-0`` prints as ``0``."""
    s = f"{float(x):.4g}"
    return "0" if s in ("-0", "-0.0") else s


def _tree_order(skel: Any) -> list[int]:
    """Bones depth-first (each subtree printed under its root), whatever order the skeleton stores them in."""
    out: list[int] = []
    todo = list(reversed(skel.roots))
    while todo:
        j = todo.pop()
        out.append(j)
        todo.extend(reversed(skel.children[j]))
    return out


def _print_tree(skel: Any, channels: Any = None, end_names: Any = None, end_parents: Any = None) -> None:
    depth = skel.depths
    ends: dict[int, list[str]] = {}
    if end_names is not None:
        for n, p in zip(end_names, end_parents):
            ends.setdefault(int(p), []).append(n)
    cap = 24
    for j in _tree_order(skel):
        d = int(depth[j])
        ind = "  " * min(d, cap) + (f"[{d}] " if d > cap else "")
        info = skel.joint_kinds[j]
        if channels is not None:
            ch = channels[j]
            info += f", {len(ch)} ch: {' '.join(ch)}" if ch else ", 0 ch"
        else:
            if skel.joint_kinds[j] == "ball":
                info += f" ({skel.euler_orders[j]})"
            lim = [f"{'xyz'[k]}[{np.degrees(skel.lower[j, k]):.0f},{np.degrees(skel.upper[j, k]):.0f}]"
                   for k in range(3) if np.isfinite(skel.lower[j, k]) or np.isfinite(skel.upper[j, k])]
            if lim:
                info += " limits " + " ".join(lim)
        off = np.asarray(skel.offsets[j])
        click.echo(f"{ind}{skel.names[j]}  [{info}]  offset ({_num(off[0])}, {_num(off[1])}, {_num(off[2])})")
        for e in ends.get(j, []):
            click.echo("  " * min(d + 1, cap) + f"{e}  [end site]")


@click.command("info")
@click.argument("file", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--no-tree", is_flag=True, help="Only the summary, not every joint.")
def info(file: Path, no_tree: bool) -> None:
    """Print the hierarchy (names, kinds, channels), frame count and duration of FILE (.bvh, .json, .gltf, .glb)."""
    suffix = file.suffix.lower()
    if not file.exists():
        raise FileNotFoundError(2, "No such file", str(file))
    if suffix == ".bvh":
        from ..io.bvh import read_bvh

        d = read_bvh(file)
        sk, m = d.skeleton, d.motion
        click.echo(f"{file}: BVH, {sk.n_bones} joints ({len(sk.roots)} root(s)), {len(d.end_sites)} end sites, "
                   f"{d.n_channels} channels")
        orders = sorted(set(sk.euler_orders[j] for j in range(sk.n_bones) if sk.dof_mask[j].any()))
        click.echo(f"rotation orders: {', '.join(orders) or '-'}; max depth {int(sk.depths.max()) if sk.n_bones else 0}")
        click.echo(f"frames: {m.n_frames}, frame time {m.frame_time:g} s ({m.fps:.6g} fps), "
                   f"duration {m.duration:.4f} s")
        if not no_tree:
            _print_tree(sk, d.channels, d.end_names, d.end_parents)
        return
    from .. import load

    scene = load(file)
    head = f"{file}: {scene.format}, {len(scene.skeletons)} skeleton(s), {len(scene.clips)} clip(s)"
    doc = scene.extras.get("document")
    if doc is not None:  # glTF: meshes and their primitives apart, and what else the file holds
        n_prim = sum(len(m.primitives) for m in doc.meshes)
        head += f", {len(doc.meshes)} mesh(es) ({n_prim} primitive(s))"
        extra = [f"{len(v)} {k}" for k, v in (("material(s)", doc.materials), ("texture(s)", doc.textures),
                                               ("image(s)", doc.images), ("camera(s)", doc.cameras),
                                               ("light(s)", doc.lights)) if v]
        if extra:
            head += ", " + ", ".join(extra)
    elif scene.meshes:
        head += f", {len(scene.meshes)} mesh(es)"
    click.echo(head)
    for k, sk in enumerate(scene.skeletons):
        click.echo(f"skeleton {k}: {sk.n_bones} joints, {len(sk.roots)} root(s), {sk.n_dofs} DoFs")
        if not no_tree:
            _print_tree(sk)
    for c in scene.clips:
        _print_clip(c, tree=not no_tree and scene.format == "clip")


def _print_clip(clip: Any, tree: bool) -> None:
    """One line per clip: duration, channels, keys and key rate; the channels of lights, cameras and materials
    (glTF KHR_animation_pointer, or a clip file's "keyframe anything" paths) by name; every channel with
    ``tree``."""
    from ..animation.paths import parse_path

    chans = list(getattr(clip, "channels", ()))
    keys = [int(ch.n_keys) for ch in chans]
    rates = [(ch.n_keys - 1) / (float(ch.times[-1]) - float(ch.times[0])) for ch in chans
             if ch.n_keys > 1 and float(ch.times[-1]) > float(ch.times[0])]
    rate = f", {_num(float(np.median(rates)))} keys/s" if rates else ""
    per = f" ({_num(sum(keys) / len(keys))}/channel{rate})" if keys else ""
    click.echo(f"clip {clip.name!r}: duration {float(clip.duration):.4f} s, {len(chans)} channels, "
               f"{sum(keys)} keys{per}")
    for ch in chans:
        cp = parse_path(ch.path, strict=False)
        if tree or (cp is not None and cp.family in ("lights", "cameras", "materials")):
            click.echo(f"  {ch.path}  [{ch.kind}, {ch.n_keys} keys, {float(ch.times[0]):.4g}..{float(ch.times[-1]):.4g} s]")


@click.command("bake")
@click.argument("file", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--out", "out", required=True, type=click.Path(dir_okay=False, path_type=Path),
              help="Output .npz, .csv or .parquet (positions only), written atomically.")
@bake_options
@click.option("--quiet", is_flag=True, help="No progress bar, no summary line.")
def bake(file: Path, out: Path, quiet: bool, **kw: Any) -> None:
    """Bake FILE (.bvh, .gltf, .glb) to OUT for machine learning (schema animkit.bake/2, docs/dataset.md).

    Default keys: schema, joint_names, joint_parents, fps, times, positions[F,J,3] (float32, file units, the
    file's frame rate).  --matrices writes the pre-schema joint_world[F,J,4,4] / node_world layout instead.
    """
    from ..io.bake import bake_file, check_output_for

    opts = options_from_cli(kw)
    if not file.exists():
        raise FileNotFoundError(2, "No such file", str(file))
    check_output_for(out, opts)
    big = file.stat().st_size > _PROGRESS_BYTES
    if quiet or not big:
        res = bake_file(file, out, opts)
    else:
        from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

        with Progress(TextColumn("{task.description}"), BarColumn(), TextColumn("{task.completed}/{task.total}"),
                      TimeRemainingColumn(), transient=True) as bar:
            tasks: dict[str, Any] = {}

            def progress(stage: str, done: int, total: int) -> None:
                if stage not in tasks:
                    tasks[stage] = bar.add_task(stage, total=total)
                bar.update(tasks[stage], completed=done, total=total)

            res = bake_file(file, out, opts, progress=progress)
    if quiet:
        return
    F = len(res["times"])
    if "joint_world" in res:
        click.echo(f"wrote {out}: {F} frames x {len(res['joint_names'])} joints, {len(res['end_names'])} end sites")
    elif "node_world" in res:
        click.echo(f"wrote {out} ({F} samples)")
    else:
        keys = [k for k in ("positions", "rotations", "root_translation", "velocities", "foot_contacts",
                            "end_positions") if k in res]
        click.echo(f"wrote {out}: {F} frames x {len(res['joint_names'])} joints at {float(res['fps']):.6g} fps "
                   f"({', '.join(keys)})")
