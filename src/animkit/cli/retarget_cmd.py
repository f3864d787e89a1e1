"""``animkit retarget SRC --onto TARGET --out OUT``: put a motion (BVH, glTF animation) on another character.

The library does the work (:func:`animkit.io.retargeting.retarget_file`, :mod:`animkit.retarget`); this module parses the
options and prints what was written (and with ``--report`` the bone mapping and the quality figures).
"""

from __future__ import annotations

from pathlib import Path

import click


@click.command("retarget")
@click.argument("src", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option("--onto", "onto", required=True, metavar="TARGET",
              help="The character: a .glb/.gltf (skin + mesh), a .bvh (its skeleton), a JSON rig, or 'humanoid'.")
@click.option("--out", "out", required=True, type=click.Path(dir_okay=False, path_type=Path),
              help=".glb (TARGET's file with the clip added), .bvh, or .json (a clip).")
@click.option("--map", "map_path", type=click.Path(exists=True, dir_okay=False, path_type=Path), default=None,
              metavar="MAP.json", help='Bone map {"<target bone>": "<source bone>" | null} over the automatic one.')
@click.option("--animation", default=None, help="glTF SRC: the animation (name or index; default the first).")
@click.option("--fps", type=float, default=None,
              help="Resample to this rate (default: BVH frames as they are, glTF 30 fps).")
@click.option("--root-scale", "root_scale", type=float, default=None,
              help="Root motion scale (target units per source unit; default: ratio of hip heights).")
@click.option("--scale", type=float, default=None, help="Multiply every length of the output by this factor.")
@click.option("--to-meters", is_flag=True,
              help="Output in metres, the factor from the target's rest height (CMU units, m, cm, mm, inch or ft; "
                   "glTF targets and the humanoid are metres already).")
@click.option("--up", type=click.Choice(["y", "z"]), default="y", show_default=True,
              help="SRC's up axis (turned to Y-up, rest pose included, before retargeting); the target is Y-up.")
@click.option("--in-place", "in_place", is_flag=True, help="No horizontal root motion (height and facing kept).")
@click.option("--no-limits", "no_limits", is_flag=True, help="Do not clamp to the target's joint limits.")
@click.option("--report", "report", is_flag=True,
              help="Print the bone mapping (confidence per pair, unmapped bones) and the quality figures.")
def retarget(src: Path, onto: str, out: Path, map_path: Path | None, animation: str | None, fps: float | None,
             root_scale: float | None, scale: float | None, to_meters: bool, up: str, in_place: bool,
             no_limits: bool, report: bool) -> None:
    """Retarget the motion of SRC (.bvh, .glb, .gltf) onto TARGET and write OUT.

    \b
    Bones pair by name (CMU/BVH, Mixamo, Blender/Rigify, the built-in humanoid) and by structure; --map
    overrides.  Orientations transfer in world space through a per-bone rest alignment (T-pose onto A-pose,
    other bone axes); the root motion scales by the hip heights (--root-scale overrides).  --scale F /
    --to-meters scale the output's lengths as animkit convert does; --up z reads a Z-up SRC.
    See docs/retarget.md.
    """
    from ..io.retargeting import retarget_file

    anim: str | int | None = animation
    if animation is not None and animation.lstrip("-").isdigit():
        anim = int(animation)
    res = retarget_file(src, onto, out, bone_map=map_path, animation=anim, fps=fps, root_scale=root_scale,
                        scale=scale, to_meters=to_meters, up=up, in_place=in_place, limits=not no_limits,
                        report=report)
    if report:
        click.echo(res.result.mapping.table())
        click.echo("")
        assert res.result.report is not None
        click.echo(res.result.report.table())
    click.echo(res.summary())
