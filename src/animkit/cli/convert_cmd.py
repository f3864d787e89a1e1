"""``animkit convert IN OUT``: BVH -> glb, glb/gltf -> glb, glb/gltf -> BVH (where the file has a skin), JSON rig ->
glb / BVH (its rest pose)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import click

from .splines_cmd import OneLineUsageCommand


@click.command("convert", cls=OneLineUsageCommand)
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
    from ..errors import InvalidInputError
    from ..io import gltf
    from ..io._gltf_convert import document_from_motion, motion_from_document
    from ..io.units import document_in_units, motion_in_units

    s, d = src.suffix.lower(), dst.suffix.lower()
    if d not in (".glb", ".bvh"):
        raise InvalidInputError(f"output must be .glb or .bvh, got {dst.name!r}")
    if not dst.resolve().parent.is_dir():
        raise InvalidInputError(f"output folder {str(dst.parent)!r} does not exist")
    if fps is not None and not (fps > 0 and fps <= 10_000):
        raise InvalidInputError(f"--fps must be in (0, 10000], got {fps!r}")
    if scale is not None and not (scale > 0 and scale < 1e12):
        raise InvalidInputError(f"--scale must be a positive number, got {scale!r}")
    units: dict[str, Any] = {"scale": scale, "to_meters": to_meters, "up": up}
    changed = scale is not None or to_meters or up != "y"
    if s == ".bvh":
        from ..io.bvh import read_bvh, write_bvh

        data = read_bvh(src)
        motion = data.motion if fps is None else data.motion.resample(fps)
        motion = motion_in_units(motion, **units) if changed else motion
        if d == ".bvh":
            write_bvh(dst, data if fps is None and not changed else motion)
        else:
            doc = document_from_motion(motion, with_mesh=not no_mesh, name=src.stem)
            gltf.save_glb(dst, doc)
        n, what = data.skeleton.n_bones, f"{motion.n_frames} frames"
    elif s == ".json":
        from .. import load
        from ..io.bvh import write_bvh
        from ..rig.motion import Motion

        sk = load(src).skeleton
        rest = Motion.from_arrays(sk, sk.zero_pose()[None], frame_time=1.0 / (fps or 30.0), name=src.stem)
        rest = motion_in_units(rest, **units) if changed else rest
        if d == ".bvh":
            write_bvh(dst, rest)
        else:
            gltf.save_glb(dst, document_from_motion(rest, with_mesh=not no_mesh, name=src.stem))
        n, what = sk.n_bones, "rest pose"
    elif s in (".glb", ".gltf"):
        doc = gltf.read_gltf(src)
        if d == ".glb":
            if changed:  # glTF is in metres by the spec: --to-meters keeps its lengths (as animkit bake does)
                doc = document_in_units(doc, **units)
            gltf.save_glb(dst, doc)
            n, what = len(doc.nodes), f"{len(doc.animations)} animation(s)"
        else:
            from ..io.bvh import write_bvh

            rate = 30.0 if fps is None else fps
            motion = motion_from_document(doc, skin=skin, animation=animation, fps=rate)
            # glTF is in metres by the spec: --to-meters keeps its lengths (as animkit bake does)
            motion = motion_in_units(motion, meters_per_unit=1.0, **units) if changed else motion
            write_bvh(dst, motion)
            n, what = motion.skeleton.n_bones, f"{motion.n_frames} frames at {rate:g} fps"
    else:
        raise InvalidInputError(f"input must be .bvh, .gltf, .glb or a .json rig, got {src.name!r}")
    click.echo(f"wrote {dst} ({n} joints/nodes, {what})")
