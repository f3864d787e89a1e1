"""``animkit convert IN OUT``: BVH -> glb, glb/gltf -> glb, glb/gltf -> BVH (where the file has a skin)."""

from __future__ import annotations

from pathlib import Path

import click


@click.command("convert")
@click.argument("src", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.argument("dst", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--animation", default=None, help="glTF animation name or index (glTF -> BVH; default the first).")
@click.option("--fps", type=float, default=30.0, show_default=True, help="Frame rate of BVH output.")
@click.option("--skin", type=int, default=0, show_default=True, help="Skin whose joints become the BVH skeleton.")
@click.option("--no-mesh", is_flag=True, help="BVH -> glb: write the skeleton without the octahedral bone mesh.")
def convert(src: Path, dst: Path, animation: str | None, fps: float, skin: int, no_mesh: bool) -> None:
    """Convert SRC to DST; the formats follow the suffixes (.bvh, .gltf, .glb).

    \b
    BVH  -> glb : one node per joint, a rotation track per joint (and translation tracks for position
                  channels), plus a bone mesh skinned to the joints (unless --no-mesh).
    glTF -> glb : the node graph, meshes, skins and animations (materials and textures are not kept).
    glTF -> BVH : the joints of --skin, --animation sampled at --fps (channels ZYX, full local rotations).
    """
    from ..errors import InvalidInputError
    from ..io import gltf
    from ..io.gltf import document_from_motion, motion_from_document

    s, d = src.suffix.lower(), dst.suffix.lower()
    if d not in (".glb", ".bvh"):
        raise InvalidInputError(f"output must be .glb or .bvh, got {dst.name!r}")
    if not dst.resolve().parent.is_dir():
        raise InvalidInputError(f"output folder {str(dst.parent)!r} does not exist")
    if s == ".bvh":
        from ..io.bvh import read_bvh, write_bvh

        data = read_bvh(src)
        if d == ".bvh":
            write_bvh(dst, data)
        else:
            doc = document_from_motion(data.motion, with_mesh=not no_mesh, name=src.stem)
            gltf.save_glb(dst, doc)
        n, what = data.skeleton.n_bones, f"{data.motion.n_frames} frames"
    elif s in (".glb", ".gltf"):
        doc = gltf.read_gltf(src)
        if d == ".glb":
            gltf.save_glb(dst, doc)
            n, what = len(doc.nodes), f"{len(doc.animations)} animation(s)"
        else:
            from ..io.bvh import write_bvh

            motion = motion_from_document(doc, skin=skin, animation=animation, fps=fps)
            write_bvh(dst, motion)
            n, what = motion.skeleton.n_bones, f"{motion.n_frames} frames at {fps:g} fps"
    else:
        raise InvalidInputError(f"input must be .bvh, .gltf or .glb, got {src.name!r}")
    click.echo(f"wrote {dst} ({n} joints/nodes, {what})")
