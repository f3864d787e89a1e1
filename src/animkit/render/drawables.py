"""What ``animkit render`` draws for a file: :func:`load_drawables` returns a :class:`RenderSource` (meshes, bone
lines, the output frame times and rate, a one-line description) for a glTF, BVH or JSON rig file.

glTF (``.gltf``/``.glb``): every triangle primitive, skinned and morphed ones deformed per frame (sampled with
:func:`animkit.io.gltf.bake`), static ones placed by their node; ``bones`` overlays the skin joints and
``weights=BONE`` colours skinned vertices by that joint's weight. BVH: the skeleton posed by
:func:`animkit.rig.forward_kinematics` every frame, drawn as capsules around the bones (``style="capsules"``,
radius from the bone lengths) or as a stick figure (``style="sticks"``). A JSON rig: its rest pose.

Output frame ``k`` is the pose at time ``k / fps`` seconds (:func:`animkit.rig.frame_times`, the end key kept);
``frames="START:END"`` picks output frames (end exclusive, Python slice rules), ``frames="N"`` one frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputFileError, InvalidInputError
from ..skinning import weight_colors
from .scene import Lines, Mesh, capsule_mesh

__all__ = ["BODY_COLOR", "BONE_COLOR", "RenderSource", "load_drawables"]

BONE_COLOR = (0.12, 0.35, 0.95)
BODY_COLOR = (0.80, 0.64, 0.52)


@dataclass
class RenderSource:
    """What to draw for a file: meshes, lines, the output frame rate and a one-line description."""

    meshes: list[Any] = field(default_factory=list)
    lines: list[Any] = field(default_factory=list)
    fps: float = 30.0
    times: Any = None
    description: str = ""
    ambient: float = 0.3


def _frames(n: int) -> str:
    return f"{n} frame" + ("" if n == 1 else "s")


def _select(n_total: int, spec: str | None, default_single: bool) -> np.ndarray:
    """Indices of the output frames: all (or the first, for a still), a single N, or START:END."""
    if spec is None:
        return np.arange(1 if default_single else n_total)
    try:
        parts = [int(p) if p.strip() else None for p in spec.split(":")]
    except ValueError as err:
        raise InvalidInputError(f"--frames must be N or START:END (integers), got {spec!r}") from err
    if len(parts) == 2:
        idx = np.arange(n_total)[slice(parts[0], parts[1])]
    elif len(parts) == 1 and parts[0] is not None:
        k = parts[0]
        if not -n_total <= k < n_total:
            raise InvalidInputError(f"--frames {spec}: frame {k} is outside 0..{n_total - 1}")
        idx = np.array([k % n_total])
    else:
        raise InvalidInputError(f"--frames must be N or START:END (integers), got {spec!r}")
    if idx.size == 0:
        raise InvalidInputError(f"--frames {spec} selects no frame of the {n_total} available")
    return idx


def _frame_times(duration: float, fps: float) -> np.ndarray:
    from ..rig import frame_times

    if duration * fps > 200_000:
        raise InvalidInputError(f"{math.ceil(duration * fps)} frames at {fps:g} fps is too many to render; lower "
                                "--fps or pick --frames")
    return frame_times(duration, fps)


def _bvh(path: Path, fps: float | None, frames: str | None, still: bool, bones: bool, style: str,
         weights: str | None, units: dict[str, Any]) -> RenderSource:
    from ..io import load

    if weights is not None:
        raise InvalidInputError("--weights needs a skinned mesh; a BVH file has none (use a glTF file)")
    scene = load(path)
    if (motion := scene.motion) is None:  # the BVH reader always sets it
        raise InputFileError("the BVH file has no motion", path)
    if units:
        from ..io.units import motion_in_units

        motion = motion_in_units(motion, **units)
    skel = motion.skeleton
    src_fps = float(motion.fps)
    out_fps = float(fps) if fps is not None else src_fps / max(1, math.ceil(src_fps / 30.0 - 1e-3))
    times = _frame_times(motion.duration, out_fps)[_select(len(_frame_times(motion.duration, out_fps)), frames,
                                                          still)]
    idx = np.clip(np.rint(times * src_fps).astype(np.int64), 0, motion.n_frames - 1)
    fk = motion.fk(idx)
    segments = np.stack([np.asarray(fk.positions), np.asarray(fk.tips)], axis=-2)  # (F, J, 2, 3)
    src = RenderSource(fps=out_fps, times=times)
    # BVH has no capsule radii: they follow the bones' lengths (a metre-scale file and a CMU-unit one look alike)
    _add_bones(src, segments, None, style, bones, path)
    src.description = (f"BVH {path.name}: {skel.n_bones} joints, {motion.n_frames} frames at {src_fps:g} fps "
                       f"-> {_frames(idx.size)} at {out_fps:.4g} fps ({style})")
    return src


def _add_bones(src: RenderSource, segments: np.ndarray, radii: np.ndarray | None, style: str, bones: bool,
               path: Path) -> None:
    """Capsules (or sticks) around bone segments (F, S, 2, 3); radii (S,) or None: 0.12 x the median length.

    Radii are capped at a quarter of each bone's length, so a rig whose radii are in other units than its
    lengths (or defaults) still reads as limbs, not one blob.
    """
    lengths = np.linalg.norm(segments[0, :, 1] - segments[0, :, 0], axis=-1)
    keep = lengths > 1e-9 * max(1.0, float(lengths.max(initial=0.0)))
    if not keep.any():
        raise InputFileError("the skeleton has no bone with a length to draw", path)
    segments, lengths = segments[:, keep], lengths[keep]
    typical = float(np.median(lengths))
    r = np.full(lengths.shape, 0.12 * typical) if radii is None else np.asarray(radii, dtype=float)[keep]
    r = np.where(r > 0, np.minimum(r, 0.25 * np.maximum(lengths, typical)), 0.12 * typical)
    if style == "capsules":
        src.meshes.append(capsule_mesh(segments, r, BODY_COLOR, n_around=12, n_cap=3))
        if bones:
            src.lines.append(Lines(segments, BONE_COLOR, width=2.5, on_top=True))
    else:
        src.lines.append(Lines(segments, BONE_COLOR if not bones else (0.9, 0.2, 0.1), width=4.0))


def _rig(path: Path, still: bool, bones: bool, style: str, weights: str | None,
         units: dict[str, Any]) -> RenderSource:
    """A JSON rig: its rest pose, capsules with the rig's radii (capped by the bone lengths)."""
    from ..io import load
    from ..rig import forward_kinematics

    if weights is not None:
        raise InvalidInputError("--weights needs a skinned mesh; a JSON rig has none (use a glTF file)")
    skel = load(path).skeleton
    if units:
        from ..io.units import units_factor
        from ..rig.units import scale_skeleton

        f = units_factor(skel, units.get("scale"), bool(units.get("to_meters")))
        skel = scale_skeleton(skel, f) if f != 1.0 else skel
    fk = forward_kinematics(skel, skel.zero_pose()[None])
    segments = np.stack([np.asarray(fk.positions), np.asarray(fk.tips)], axis=-2)
    src = RenderSource(fps=30.0, times=np.zeros(1))
    _add_bones(src, segments, np.asarray(skel.radii, dtype=float), style, bones, path)
    src.description = f"rig {path.name}: {skel.n_bones} bones, rest pose ({style})"
    return src


def _material_color(doc: Any, material: int | None) -> tuple[float, float, float]:
    try:
        mats = doc.json.get("materials", [])
        factor = mats[material]["pbrMetallicRoughness"]["baseColorFactor"] if material is not None else None
    except (KeyError, IndexError, TypeError):
        factor = None
    if factor is None or len(factor) < 3 or all(abs(float(c) - 1.0) < 1e-6 for c in factor[:3]):
        return BODY_COLOR  # untextured white (or a texture we do not draw): clay reads better
    rgb = tuple(min(1.0, max(0.0, float(c))) for c in factor[:3])
    return rgb[0], rgb[1], rgb[2]


def _gltf(path: Path, fps: float | None, frames: str | None, still: bool, bones: bool, style: str,
          weights: str | None, animation: str | None, units: dict[str, Any]) -> RenderSource:
    from ..io.gltf import bake, frame_times, read_gltf

    doc = read_gltf(path)
    if units:
        from ..io.units import document_in_units

        doc = document_in_units(doc, **units)  # glTF is in metres by the spec: --to-meters keeps it
    a_idx = doc.animation_index(animation)  # raises InvalidInputError naming the animations there are
    anim = None if a_idx is None else doc.animations[a_idx]
    out_fps = 30.0 if fps is None else float(fps)
    all_times = frame_times(anim, fps=out_fps)
    times = all_times[_select(all_times.size, frames, still)]
    baked = bake(doc, a_idx, times=times)
    world = baked["node_world"]  # (F, N, 4, 4)
    node_of_name = {nd.name: i for i, nd in enumerate(doc.nodes) if nd.name}
    weight_node = None
    if weights is not None:
        weight_node = node_of_name.get(weights)
        if weight_node is None or not any(weight_node in set(sk.joints.tolist()) for sk in doc.skins):
            joint_names = sorted({doc.nodes[j].name for sk in doc.skins for j in sk.joints.tolist()})
            raise InvalidInputError(f"--weights {weights!r} is not a skin joint of {path.name}; joints: "
                                    f"{', '.join(joint_names) or 'none (no skin)'}")
    src = RenderSource(fps=out_fps, times=times, ambient=0.3 if weights is None else 0.6)
    n_tris = 0
    for ni, nd in enumerate(doc.nodes):
        if nd.mesh is None:
            continue
        for ip, pr in enumerate(doc.meshes[nd.mesh].primitives):
            if pr.triangles is None or len(pr.triangles) == 0:
                continue
            key = f"vertices_n{ni}_p{ip}"
            if key in baked:
                pos = baked[key]
            else:
                w = world[:, ni]
                pos = np.einsum("fij,vj->fvi", w[:, :3, :3], pr.positions) + w[:, None, :3, 3]
            color: Any = _material_color(doc, pr.material)
            if weight_node is not None:
                vw = np.zeros(pr.positions.shape[0])
                if nd.skin is not None and pr.joints is not None and pr.weights is not None:
                    skin_joints = doc.skins[nd.skin].joints
                    vw = np.sum(np.where(skin_joints[pr.joints] == weight_node, pr.weights, 0.0), axis=1)
                color = weight_colors(vw)  # Blender's weight-paint colours, blue 0 -> red 1
            src.meshes.append(Mesh(pos, pr.triangles, color))
            n_tris += len(pr.triangles)
    skeleton_only = not src.meshes
    if bones or skeleton_only:
        # bones join each joint to its parent joint (skin joints; a file without skins: every node)
        joints = sorted({j for sk in doc.skins for j in sk.joints.tolist()}) or list(range(len(doc.nodes)))
        joint_set = set(joints)
        pairs = [(doc.nodes[j].parent, j) for j in joints if doc.nodes[j].parent in joint_set]
        if pairs:
            par = np.array([p for p, _ in pairs])
            chi = np.array([c for _, c in pairs])
            seg = np.stack([world[:, par][..., :3, 3], world[:, chi][..., :3, 3]], axis=-2)
            if skeleton_only:  # nothing else to see: the skeleton as capsules (or sticks), like a BVH file
                _add_bones(src, seg, None, style, bones, path)
            else:
                src.lines.append(Lines(seg, BONE_COLOR, width=2.5, on_top=True))
    if not src.meshes and not src.lines:
        raise InputFileError("nothing to draw: no triangle meshes and no joints with a length", path)
    what = f"{n_tris} triangles" + (f", weights of {weights}" if weights else "")
    if skeleton_only:
        what = f"no mesh, the skeleton ({style})"
    anim_name = "rest pose" if anim is None else f"animation {anim.name or a_idx!r}"
    src.description = f"glTF {path.name}: {what}, {anim_name} -> {_frames(times.size)} at {out_fps:g} fps"
    return src


def load_drawables(path: str | Path, *, fps: float | None = None, frames: str | None = None, still: bool = False,
                   bones: bool = False, weights: str | None = None, style: str = "capsules",
                   animation: str | None = None, scale: float | None = None,
                   to_meters: bool = False) -> RenderSource:
    """The meshes and lines that ``animkit render`` draws for a glTF, BVH or JSON rig file, and when.

    Parameters mirror the options of ``animkit render`` (see the module docstring): ``fps`` the output rate
    (default the BVH rate divided down to at most 30, or 30), ``frames`` ``"N"`` or ``"START:END"`` output frames,
    ``still`` only the first frame unless ``frames`` says otherwise, ``bones`` a bone overlay, ``weights`` a skin
    joint whose weights colour the skinned vertices (glTF), ``style`` ``"capsules"`` or ``"sticks"`` for a bare
    skeleton, ``animation`` a glTF animation name or index, ``scale`` / ``to_meters`` the units options
    (:mod:`animkit.io.units`).  Errors name the CLI options (``--frames``, ``--fps``, ...).
    """
    p = Path(path)
    if fps is not None and not (0 < fps <= 240):
        raise InvalidInputError(f"--fps must be in (0, 240], got {fps!r}")
    if scale is not None and not (0 < scale < 1e12):
        raise InvalidInputError(f"--scale must be a positive number, got {scale!r}")
    units: dict[str, Any] = {}
    if scale is not None or to_meters:
        units = {"scale": scale, "to_meters": to_meters}
    suffix = p.suffix.lower()
    if suffix == ".bvh":
        return _bvh(p, fps, frames, still, bones, style, weights, units)
    if suffix in (".gltf", ".glb"):
        return _gltf(p, fps, frames, still, bones, style, weights, animation, units)
    if suffix == ".json":
        return _rig(p, still, bones, style, weights, units)
    raise InputFileError(f"animkit render reads .gltf, .glb, .bvh and .json (rig) files, got "
                         f"{suffix or 'no suffix'!r}", p)
