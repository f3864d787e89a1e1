"""File to file conversion (``animkit convert``): BVH -> glb / BVH, glTF -> glb / BVH (the joints of a skin), a
JSON rig -> glb / BVH (its rest pose), with the units options of :mod:`animkit.io.units` applied on the way."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from ..errors import InvalidInputError
from ..rig import Motion
from . import gltf
from .bvh import read_bvh, write_bvh
from .gltf import document_from_motion, motion_from_document
from .rigjson import load_rig_json
from .units import document_in_units, motion_in_units

__all__ = ["convert_file"]


def convert_file(src: str | os.PathLike[str], dst: str | os.PathLike[str], *, animation: str | int | None = None,
                 fps: float | None = None, skin: int = 0, with_mesh: bool = True, scale: float | None = None,
                 to_meters: bool = False, up: str = "y") -> str:
    """Convert ``src`` to ``dst`` (formats from the suffixes) and return what was written, e.g. ``"31
    joints/nodes, 344 frames"``.

    BVH -> glb: one node per joint, a rotation track per joint (translation tracks for position channels), a tip
    joint per End Site, a bone mesh skinned to the joints when ``with_mesh``; ``fps`` resamples (the end key
    kept).  glTF -> glb: the node graph, meshes, skins, animations, materials, textures, images, cameras and
    lights.  glTF -> BVH: the joints of skin ``skin``, ``animation`` sampled at ``fps`` (default 30).  JSON rig ->
    glb / BVH: its rest pose.  ``scale`` / ``to_meters`` / ``up`` (the input's up axis) apply in every direction;
    glTF is in metres by the spec, so ``to_meters`` keeps glTF lengths.  The output is written atomically.
    """
    src, dst = Path(src), Path(dst)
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
        data = read_bvh(src)
        motion = data.motion if fps is None else data.motion.resample(fps)
        motion = motion_in_units(motion, **units) if changed else motion
        if d == ".bvh":
            write_bvh(dst, data if fps is None and not changed else motion)
        else:
            doc = document_from_motion(motion, with_mesh=with_mesh, name=src.stem)
            gltf.save_glb(dst, doc)
        n, what = data.skeleton.n_bones, f"{motion.n_frames} frames"
    elif s == ".json":
        sk = load_rig_json(src)
        rest = Motion.from_arrays(sk, sk.zero_pose()[None], frame_time=1.0 / (fps or 30.0), name=src.stem)
        rest = motion_in_units(rest, **units) if changed else rest
        if d == ".bvh":
            write_bvh(dst, rest)
        else:
            gltf.save_glb(dst, document_from_motion(rest, with_mesh=with_mesh, name=src.stem))
        n, what = sk.n_bones, "rest pose"
    elif s in (".glb", ".gltf"):
        doc = gltf.read_gltf(src)
        if d == ".glb":
            if changed:  # glTF is in metres by the spec: --to-meters keeps its lengths (as animkit bake does)
                doc = document_in_units(doc, **units)
            gltf.save_glb(dst, doc)
            n, what = len(doc.nodes), f"{len(doc.animations)} animation(s)"
        else:
            rate = 30.0 if fps is None else fps
            motion = motion_from_document(doc, skin=skin, animation=animation, fps=rate)
            # glTF is in metres by the spec: --to-meters keeps its lengths (as animkit bake does)
            motion = motion_in_units(motion, meters_per_unit=1.0, **units) if changed else motion
            write_bvh(dst, motion)
            n, what = motion.skeleton.n_bones, f"{motion.n_frames} frames at {rate:g} fps"
    else:
        raise InvalidInputError(f"input must be .bvh, .gltf, .glb or a .json rig, got {src.name!r}")
    return f"{n} joints/nodes, {what}"
