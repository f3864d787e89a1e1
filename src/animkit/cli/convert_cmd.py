"""``animkit convert IN OUT``: BVH -> glb, glb/gltf -> glb, glb/gltf -> BVH (where the file has a skin), JSON rig ->
glb / BVH (its rest pose)."""

from __future__ import annotations

from pathlib import Path

import click


@click.command("convert")
@click.argument("src", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.argument("dst", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--animation", default=None, help="glTF animation name or index (glTF -> BVH; default the first).")
@click.option("--fps", type=float, default=None,
              help="Frame rate: glTF -> BVH samples at it (default 30); BVH -> glb resamples to it (default: the "
                   "file's own frames). Either way the end key is kept.")
@click.option("--skin", type=int, default=0, show_default=True, help="Skin whose joints become the BVH skeleton.")
@click.option("--no-mesh", is_flag=True, help="BVH -> glb: write the skeleton without the octahedral bone mesh.")
@click.option("--scale", type=float, default=None, help="Multiply every length by this factor.")
@click.option("--to-meters", is_flag=True,
              help="Scale to metres, the factor from the rest height (CMU units, m, cm, mm, inch or ft).")
@click.option("--up", type=click.Choice(["y", "z"]), default="y", show_default=True,
              help="The input's up axis; the output is Y-up (as BVH and glTF expect).")
def convert(src: Path, dst: Path, animation: str | None, fps: float | None, skin: int, no_mesh: bool,
            scale: float | None, to_meters: bool, up: str) -> None:
    """Convert SRC to DST; the formats follow the suffixes (.bvh, .gltf, .glb, .json rig).

    \b
    BVH  -> glb : one node per joint, a rotation track per joint (and translation tracks for position
                  channels), a tip joint per End Site, plus a bone mesh skinned to the joints (unless
                  --no-mesh); --fps resamples.
    glTF -> glb : the node graph, meshes, skins, animations, materials, textures, images, cameras and
                  lights (other extensions are dropped with a warning naming them).
    glTF -> BVH : the joints of --skin, --animation sampled at --fps (channels ZYX, full local rotations;
                  position channels only where OFFSET is 0, so every BVH reader agrees).
    rig  -> glb / BVH : the JSON rig's rest pose.
    --scale F / --to-meters and --up z (a Z-up input) apply to every direction (glTF -> glb: baked into the
    node translations, meshes, bind matrices and tracks); glTF is in metres by the spec, so --to-meters leaves
    glTF lengths as they are (as animkit bake does).
    """
    from ..io.convert import convert_file

    what = convert_file(src, dst, animation=animation, fps=fps, skin=skin, with_mesh=not no_mesh, scale=scale,
                        to_meters=to_meters, up=up)
    click.echo(f"wrote {dst} ({what})")
