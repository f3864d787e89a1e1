"""Retargeting between files: what ``animkit retarget SRC --onto TARGET --out OUT`` runs.

* :func:`load_retarget_source` -- a BVH motion (its frames, or resampled to ``fps``), or a glTF/GLB animation
  (the joints of the skin it drives, world transforms sampled at ``fps``, default 30).
* :func:`load_retarget_target` -- a glTF/GLB character (the skeleton of its first skin), a BVH file (its
  skeleton), a JSON rig, or ``"humanoid"`` (the built-in character, :func:`animkit.characters.default_character`).
* :func:`skin_animation` -- a motion on a glTF target's skeleton as a :class:`~animkit.io.gltf.GltfAnimation` of
  the file's own joint nodes (local rotation of every joint; translation where it moves: the hips).
* :func:`retarget_file` -- all of it: read, map, retarget (:mod:`animkit.retarget`), write ``OUT``: ``.glb``
  (a glTF target's whole file with the clip added, named after the source, :func:`animkit.io.gltf.add_animation`;
  the humanoid with its skinned mesh; other targets as a skinned rig), ``.bvh`` (the target skeleton), or a clip
  ``.json`` (:func:`animkit.animation.save_clip`).

glTF skeletons are :func:`animkit.io.gltf.load_scene`'s: rest poses from the nodes' rest *world* transforms with
scale removed, so that a rig under a scaled parent (a Mixamo armature at 0.01) has joint positions in world units;
writing back puts each node's scale back.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import InputFileError, InvalidInputError
from ..rig import Skeleton, forward_kinematics
from ..rig.motion import Motion
from ..rig.units import rotate_skeleton, up_axis_rotation
from ..transforms import matrix_from_quat, quat_from_matrix, quat_normalize
from .gltf import GltfAnimation, GltfChannel, GltfDocument, GltfSampler
from .units import document_in_units, motion_in_units, units_factor

__all__ = [
    "RetargetFileResult",
    "RetargetSource",
    "RetargetTarget",
    "load_retarget_source",
    "load_retarget_target",
    "retarget_file",
    "skin_animation",
]

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]
_MAX_SAMPLE_BYTES = 4 << 30


@dataclass(frozen=True, eq=False)
class RetargetSource:
    """A motion to retarget: ``skeleton`` and either ``motion`` (BVH) or ``world_from_bone`` (F, J, 4, 4) (glTF,
    rigid), sampled every ``frame_time`` seconds; ``name`` names the output clip."""

    skeleton: Skeleton
    motion: Motion | None
    world_from_bone: Array | None
    frame_time: float
    name: str
    path: Path

    @property
    def n_frames(self) -> int:
        if self.motion is not None:
            return self.motion.n_frames
        assert self.world_from_bone is not None
        return int(self.world_from_bone.shape[0])


@dataclass(frozen=True, eq=False)
class RetargetTarget:
    """A character to retarget onto.

    Attributes
    ----------
    skeleton : Skeleton
    kind : str
        ``"gltf"``, ``"bvh"``, ``"rig"`` (JSON rig) or ``"humanoid"``.
    path : Path or None
        The file (None for the humanoid).
    document : GltfDocument or None
        glTF targets: the document.
    skin : int or None
        glTF targets: the skin whose joints are the skeleton.
    joint_nodes : (J,) int64 or None
        glTF targets: the node of each bone.
    character : Any
        The humanoid's :class:`animkit.characters.Character`.
    """

    skeleton: Skeleton
    kind: str
    path: Path | None
    document: GltfDocument | None = None
    skin: int | None = None
    joint_nodes: IntArray | None = None
    character: Any = None


def _rigid(m: Array) -> tuple[Array, Array]:
    """Rigid part of transforms (..., 4, 4): rotations (scale columns removed, then through a unit quaternion, so
    that float32 files' not quite orthogonal matrices become rotations) and translations."""
    a = m[..., :3, :3]
    sc = np.linalg.norm(a, axis=-2, keepdims=True)
    r = matrix_from_quat(quat_normalize(quat_from_matrix(a / np.where(sc > 0, sc, 1.0))))
    return np.asarray(r, dtype=float), m[..., :3, 3]


def _skin_skeleton(doc: GltfDocument, skin: int, order: IntArray, skeleton: Skeleton) -> tuple[Skeleton, IntArray]:
    """The loaded skeleton of a skin (:func:`animkit.io.gltf.load_scene`: rest pose from the nodes' rest world
    transforms, scale removed, lengths in world units) and the node of each bone."""
    return skeleton, np.asarray(doc.skins[skin].joints, dtype=np.int64)[order]


def _skin_driven(doc: GltfDocument, anim: int | None) -> int:
    """The skin whose joints the animation moves most (the first skin without an animation)."""
    if anim is None or len(doc.skins) < 2:
        return 0
    moved = {c.node for c in doc.animations[anim].channels}
    counts = [len(moved & {int(j) for j in s.joints}) for s in doc.skins]
    return int(np.argmax(counts))


def load_retarget_source(
    path: str | os.PathLike[str],
    *,
    animation: int | str | None = None,
    fps: float | None = None,
    up: str = "y",
) -> RetargetSource:
    """Read the motion of a BVH file or a glTF animation (see the module docstring).

    Parameters
    ----------
    path : path
        ``.bvh``, ``.glb`` or ``.gltf``.
    animation : int or str, optional
        glTF: the animation (index or name; default the first).
    fps : float, optional
        Resample to this rate (BVH default: its own frames; glTF default 30).
    up : {"y", "z"}
        The file's up axis; the source is turned to Y-up, its rest pose with it
        (:func:`animkit.io.units.motion_in_units` with ``rest=True``, :func:`animkit.rig.units.rotate_skeleton`).

    Raises
    ------
    InvalidInputError
        Unknown file type, a glTF file without skin or animation, bad ``fps``.
    """
    p = Path(os.fspath(path))
    suffix = p.suffix.lower()
    if fps is not None and not (np.isfinite(fps) and fps > 0):
        raise InvalidInputError(f"fps must be a positive number, got {fps!r}")
    up_axis_rotation(up, "y")  # checks up
    if not p.exists():
        raise FileNotFoundError(2, "No such file", str(p))
    if suffix == ".bvh":
        from .bvh import read_bvh

        if animation is not None:
            raise InvalidInputError("--animation picks a glTF animation; a BVH file holds one motion")
        m = read_bvh(p).motion
        if fps is not None:
            m = m.resample(fps)
        m = motion_in_units(m, up=up, rest=True)
        return RetargetSource(m.skeleton, m, None, m.frame_time, p.stem, p)
    if suffix in (".glb", ".gltf"):
        from .gltf import load_scene

        scene = load_scene(p, sample_fps=None)
        doc: GltfDocument = scene.extras["document"]
        if not doc.skins:
            raise InvalidInputError(f"{p.name} has no skin, so no skeleton whose motion could be retargeted")
        ai = doc.animation_index(animation)
        if ai is None:
            raise InvalidInputError(f"{p.name} has no animation to retarget")
        skin = _skin_driven(doc, ai)
        sk, nodes = _skin_skeleton(doc, skin, scene.extras["skeleton_joint_order"][skin], scene.skeletons[skin])
        rate = 30.0 if fps is None else float(fps)
        n = int(np.floor(doc.animations[ai].duration * rate + 1e-9)) + 1
        if n * max(1, len(doc.nodes)) * 128 * 3 > _MAX_SAMPLE_BYTES:
            raise InvalidInputError(f"{n} frames at {rate:g} fps x {len(doc.nodes)} nodes is too much to sample; "
                                    "use a lower --fps")
        world = doc.world_matrices(ai, np.arange(n) / rate)[:, nodes]
        r, t = _rigid(world)
        w = np.zeros_like(world)
        w[..., :3, :3] = r
        w[..., :3, 3] = t
        w[..., 3, 3] = 1.0
        if up != "y":
            q = up_axis_rotation(up, "y")
            sk = rotate_skeleton(sk, q)
            w[..., :3, :] = np.einsum("ij,fbjk->fbik", q, w[..., :3, :])
        return RetargetSource(sk, None, w, 1.0 / rate, doc.animations[ai].name or p.stem, p)
    raise InvalidInputError(f"SRC must be a .bvh, .glb or .gltf file, got {p.name!r}")


def load_retarget_target(spec: str | os.PathLike[str]) -> RetargetTarget:
    """Read the character to retarget onto: a ``.glb``/``.gltf`` (its first skin), ``.bvh``, JSON rig, or
    ``"humanoid"`` (the built-in character)."""
    if str(spec).lower() == "humanoid" and not Path(os.fspath(spec)).exists():
        from ..characters import default_character

        ch = default_character()
        return RetargetTarget(ch.skeleton, "humanoid", None, character=ch)
    p = Path(os.fspath(spec))
    if not p.exists():
        raise FileNotFoundError(2, "No such file (TARGET is a .glb, .gltf, .bvh, JSON rig or 'humanoid')", str(p))
    suffix = p.suffix.lower()
    if suffix in (".glb", ".gltf"):
        from .gltf import load_scene

        scene = load_scene(p, sample_fps=None)
        doc = scene.extras["document"]
        if not doc.skins:
            raise InvalidInputError(f"{p.name} has no skin: a glTF target needs a skinned character")
        sk, nodes = _skin_skeleton(doc, 0, scene.extras["skeleton_joint_order"][0], scene.skeletons[0])
        return RetargetTarget(sk, "gltf", p, doc, 0, nodes)
    if suffix == ".bvh":
        from .bvh import read_bvh

        return RetargetTarget(read_bvh(p).skeleton, "bvh", p)
    if suffix == ".json":
        from .rigjson import load_rig_json

        return RetargetTarget(load_rig_json(p), "rig", p)
    raise InvalidInputError(f"TARGET must be a .glb, .gltf, .bvh or JSON rig file, or 'humanoid'; got {p.name!r}")


def skin_animation(document: GltfDocument, joint_nodes: ArrayLike, world_from_bone: ArrayLike, frame_time: float,
                   name: str) -> GltfAnimation:
    """An animation of ``document``'s joint nodes that puts them at ``world_from_bone``.

    Parameters
    ----------
    document : GltfDocument
    joint_nodes : (J,) int
        The node of each bone.
    world_from_bone : (F, J, 4, 4)
        Rigid world transforms of the bones per frame (e.g. ``forward_kinematics(...).local_from_bone`` of a
        skeleton whose rest pose is the nodes' rest world transforms with scale removed, as
        :func:`load_retarget_target` builds it).
    frame_time : float
        Seconds per frame; frame ``k`` is keyed at ``k * frame_time``.
    name : str

    Returns
    -------
    GltfAnimation
        Per joint node a rotation track and, where its local translation moves, a translation track (LINEAR).
        Node scales stay as they are; non-joint nodes between joints follow their joint parent rigidly.
    """
    doc = document
    nodes = np.asarray(joint_nodes, dtype=np.int64).reshape(-1)
    w = np.asarray(world_from_bone, dtype=float)
    if w.ndim != 4 or w.shape[1:] != (nodes.size, 4, 4):
        raise InvalidInputError(f"world_from_bone must have shape (F, {nodes.size}, 4, 4), got {w.shape}")
    F = w.shape[0]
    rest_w = doc.world_matrices()
    bone_of = {int(n): b for b, n in enumerate(nodes)}
    sigma = np.linalg.norm(rest_w[nodes, :3, :3], axis=-2)  # (J, 3) world scale of each joint node (columns)
    world = np.array(w, copy=True)
    world[..., :3, :3] = w[..., :3, :3] * sigma[None, :, None, :]
    times = np.asarray(np.arange(F) * float(frame_time), dtype=np.float64)
    span = float(np.ptp(rest_w[nodes, :3, 3], axis=0).max()) or 1.0
    samplers: list[GltfSampler] = []
    channels: list[GltfChannel] = []
    interp = "LINEAR" if F > 1 else "STEP"
    for b, node in enumerate(nodes.tolist()):  # a loop over joints
        q = int(doc.parents[node])
        if q < 0:
            local = world[:, b]
        else:
            if q in bone_of:
                wq = world[:, bone_of[q]]
            else:
                jq = int(doc.parents[q])
                while jq >= 0 and jq not in bone_of:
                    jq = int(doc.parents[jq])
                if jq < 0:
                    wq = np.broadcast_to(rest_w[q], (F, 4, 4))
                else:
                    wq = world[:, bone_of[jq]] @ (np.linalg.inv(rest_w[jq]) @ rest_w[q])
            local = np.linalg.solve(wq, world[:, b])
        r, t = _rigid(local)
        quat = quat_from_matrix(r)
        flips = np.sum(quat[1:] * quat[:-1], axis=-1) < 0  # sign-continuous: slerp takes the short way
        sign = np.concatenate([[1.0], np.cumprod(np.where(flips, -1.0, 1.0))])
        quat = quat * sign[:, None]
        samplers.append(GltfSampler(times, quat, interp))
        channels.append(GltfChannel(len(samplers) - 1, node, "rotation"))
        rest_t = doc.nodes[node].local_matrix()[:3, 3]
        if np.abs(t - rest_t).max() > 1e-7 * span:
            samplers.append(GltfSampler(times, t, interp))
            channels.append(GltfChannel(len(samplers) - 1, node, "translation"))
    return GltfAnimation(name, tuple(channels), tuple(samplers))


def _bone_world(skeleton: Skeleton, motion: Motion) -> Array:
    """World transforms (F, J, 4, 4) of the bones of ``motion`` (forward kinematics in chunks of frames)."""
    out = np.empty((motion.n_frames, skeleton.n_bones, 4, 4))
    for c0 in range(0, motion.n_frames, 8192):
        c1 = min(motion.n_frames, c0 + 8192)
        tr = None if motion.translations is None else motion.translations[c0:c1]
        out[c0:c1] = forward_kinematics(skeleton, motion.rotations[c0:c1], tr).local_from_bone
    return out


@dataclass(frozen=True, eq=False)
class RetargetFileResult:
    """What :func:`retarget_file` did: the ``result`` (:class:`animkit.retarget.RetargetResult`: motion as
    written, mapping, report), the ``source`` and ``target`` read, the file written (``out``), the clip ``name``
    and ``length_scale``, the factor ``scale`` / ``to_meters`` multiplied the output's lengths by (1 without;
    the report's figures are in the target's own units, before it)."""

    result: Any
    source: RetargetSource
    target: RetargetTarget
    out: Path
    name: str
    length_scale: float = 1.0

    def summary(self) -> str:
        """One line on what was written."""
        m = self.result.motion
        mp = self.result.mapping
        tname = "humanoid" if self.target.path is None else self.target.path.name
        return (f"wrote {self.out} (clip {self.name!r}, {m.n_frames} frames at {m.fps:.6g} fps onto {tname}: "
                f"{len(mp.pairs)} of {mp.target.n_bones} target bones mapped, root scale "
                f"{self.result.plan.scale:.6g}, {self.result.n_clamped} values clamped to joint limits"
                + ("" if self.length_scale == 1.0 else f"; lengths x {self.length_scale:.6g}") + ")")


def retarget_file(
    src: str | os.PathLike[str],
    onto: str | os.PathLike[str],
    out: str | os.PathLike[str],
    *,
    bone_map: Mapping[str, str | None] | str | os.PathLike[str] | None = None,
    animation: int | str | None = None,
    fps: float | None = None,
    root_scale: float | None = None,
    scale: float | None = None,
    to_meters: bool = False,
    up: str = "y",
    in_place: bool = False,
    limits: bool = True,
    report: bool = True,
    backend: str | None = None,
    postprocess: Callable[[Motion], Motion] | None = None,
) -> RetargetFileResult:
    """Retarget the motion of ``src`` onto ``onto`` and write ``out`` (see the module docstring).

    Parameters
    ----------
    src : path
        ``.bvh`` or ``.glb``/``.gltf`` (with ``animation``).
    onto : path or "humanoid"
        The character.
    out : path
        ``.glb``, ``.bvh`` or ``.json`` (a clip); written atomically.
    bone_map : mapping or path, optional
        ``{target bone: source bone | None}`` overrides, or a JSON file holding one.
    animation, fps, up : optional
        See :func:`load_retarget_source` (``up``: the source's up axis; the target is Y-up, as BVH and glTF are).
    root_scale : float, optional
        Root motion scale, target units per source unit (``scale`` of :func:`animkit.retarget.plan_retarget`;
        default the ratio of the hips' heights).
    scale, to_meters : optional
        The output's lengths, as ``animkit convert`` does (:func:`animkit.io.units.motion_in_units`,
        :func:`~animkit.io.units.document_in_units`): every length of the retargeted result (skeleton, root
        motion, a ``.glb``'s meshes and bind matrices) times ``scale``, or times the target's metres per unit
        (``to_meters``: glTF targets and the humanoid are metres already, factor 1; a BVH or JSON rig target by
        :func:`animkit.rig.units.meters_per_unit` of its rest height, CMU's 0.0564444 for CMU skeletons).
    in_place, limits, report, backend
        See :func:`animkit.retarget.plan_retarget` and :meth:`animkit.retarget.RetargetPlan.apply`.
    postprocess : callable(Motion) -> Motion, optional
        Applied to the retargeted motion before it is written (same skeleton and frames; ``animkit demo
        --mocap`` swings the humanoid's spring bones here); ``result.motion`` is what it returns (the report
        describes the retarget before it).

    Raises
    ------
    InvalidInputError, InputFileError
        Bad files, maps or options (each names what is wrong).
    """
    from ..retarget import load_bone_map, plan_retarget

    o = Path(os.fspath(out))
    suffix = o.suffix.lower()
    if suffix not in (".glb", ".bvh", ".json"):
        raise InvalidInputError(f"OUT must be a .glb, .bvh or .json (clip) file, got {o.name!r}")
    if not o.resolve().parent.is_dir():
        raise InvalidInputError(f"output folder {str(o.parent)!r} does not exist")
    bm: Mapping[str, str | None] | None
    if bone_map is None or isinstance(bone_map, Mapping):
        bm = bone_map
    else:
        bm = load_bone_map(bone_map)
    if scale is not None and not (np.isfinite(scale) and scale > 0):
        raise InvalidInputError(f"scale must be a positive number, got {scale!r}")
    source = load_retarget_source(src, animation=animation, fps=fps, up=up)
    target = load_retarget_target(onto)
    # glTF is in metres by the spec and the humanoid is built in metres: --to-meters keeps their lengths
    f = units_factor(target.skeleton, scale, to_meters, 1.0 if target.kind in ("gltf", "humanoid") else None)
    plan = plan_retarget(source.skeleton, target.skeleton, bm, scale=root_scale)
    name = source.name
    if source.motion is not None:
        res = plan.apply(source.motion, name=name, in_place=in_place, limits=limits, report=report,
                         backend=backend)
    else:
        res = plan.apply(world_from_bone=source.world_from_bone, frame_time=source.frame_time, name=name,
                         in_place=in_place, limits=limits, report=report, backend=backend)
    if postprocess is not None:
        post = postprocess(res.motion)
        if not (isinstance(post, Motion) and post.skeleton.same_as(res.motion.skeleton)
                and post.n_frames == res.motion.n_frames):
            raise InvalidInputError("postprocess must return a Motion of the same skeleton and frames")
        res = replace(res, motion=post)
    motion = res.motion
    if f != 1.0:
        res = replace(res, motion=motion_in_units(motion, scale=f))
    if suffix == ".bvh":
        from .bvh import write_bvh

        write_bvh(o, res.motion)
    elif suffix == ".json":
        from ..animation import clip_from_motion, save_clip

        save_clip(clip_from_motion(res.motion, name=name), o)
    else:  # written in the target's units, then the whole document scaled (meshes, bind matrices, keys)
        world = _bone_world(target.skeleton, motion)
        if target.kind == "gltf":
            from .gltf import add_animation

            assert target.path is not None and target.document is not None and target.joint_nodes is not None
            anim = skin_animation(target.document, target.joint_nodes, world, motion.frame_time, name)
            doc = add_animation(target.path, o, anim)
            name = doc["animations"][-1]["name"]
            if f != 1.0:
                from .gltf import read_gltf, save_glb

                save_glb(o, document_in_units(read_gltf(o), scale=f))
        else:
            from ._gltf_rig import document_from_rig
            from .gltf import save_glb

            meshes: list[Any] = []
            if target.character is not None:
                ch = target.character
                meshes = [{"name": ch.name, "positions": ch.positions, "normals": ch.normals,
                           "triangles": ch.triangles, "weights": ch.weights}]
            rig_doc = document_from_rig(target.skeleton, meshes)
            # the skin lists the bones in order, then the leaves' tip joints (which follow their bones)
            bones = rig_doc.skins[0].joints[: target.skeleton.n_bones]
            anim = skin_animation(rig_doc, bones, world, motion.frame_time, name)
            save_glb(o, document_in_units(replace(rig_doc, animations=(anim,)), scale=f))
    if not o.exists():  # pragma: no cover - every writer above writes or raises
        raise InputFileError("nothing was written", o)
    return RetargetFileResult(res, source, target, o, name, f)
