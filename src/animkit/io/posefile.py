"""Pose files: the JSON pose of ``animkit ik`` (a start pose in, a solved pose out) and a solved pose written as a
posed rig (``.bvh`` / ``.glb``).

The JSON pose is ``{"pose": {BONE: [x, y, z]}}`` (or the bare mapping): degrees for rotations, one value for hinges
and pistons (pistons in length units), fixed joints left out; free roots may add ``"translations": {BONE: [x, y,
z]}``.  An IK result file (:func:`write_ik_result`) adds ``"tips"``, ``"loss"``, ``"steps"``, ``"status"``,
``"error"`` and ``"method"``, and is itself a valid start pose.  Errors are :class:`~animkit.errors.InputFileError`
with the JSON pointer of the entry at fault.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from .._fileio import atomic_write, read_json
from ..errors import InputFileError, InvalidInputError
from ..rig import Skeleton

if TYPE_CHECKING:
    from ..ik import IKResult
    from .scene import Scene

__all__ = ["frame_pose", "pose_from_json", "pose_to_json", "read_pose_file", "translations_from_json",
           "write_ik_result"]

Array = NDArray[np.float64]
_MAX_BYTES = 64 << 20


def _is_angle(skel: Skeleton, j: int) -> bool:
    return str(skel.joint_kinds[j]) != "piston"


def pose_to_json(skel: Skeleton, pose: Array) -> dict[str, list[float]]:
    """Pose (J, 3) radians -> {bone: [x, y, z] degrees} (hinge: [deg], piston: [length]; fixed joints left out)."""
    out: dict[str, list[float]] = {}
    for j, name in enumerate(skel.names):
        kind = str(skel.joint_kinds[j])
        if kind == "fixed":
            continue
        vals = pose[j, :1] if kind in ("hinge", "piston") else pose[j]
        vals = np.rad2deg(vals) if _is_angle(skel, j) else vals
        out[name] = [float(v) for v in vals]
    return out


def pose_from_json(skel: Skeleton, doc: Any, path: str | os.PathLike[str] | None) -> Array:
    """Inverse of :func:`pose_to_json`: (J, 3) radians; unknown bones and bad values raise ``InputFileError``."""
    data = doc.get("pose", doc) if isinstance(doc, dict) else None
    if not isinstance(data, dict):
        raise InputFileError("expected an object {\"pose\": {BONE: [x, y, z]}}", path, pointer="")
    pose = np.zeros((skel.n_bones, 3))
    names = list(skel.names)
    for bone, vals in data.items():
        ptr = f"/pose/{bone}" if "pose" in doc else f"/{bone}"
        if bone not in names:
            raise InputFileError(f"unknown bone {bone!r}", path, pointer=ptr)
        j = names.index(bone)
        if not isinstance(vals, list) or not all(isinstance(v, (int, float)) and not isinstance(v, bool)
                                                 for v in vals):
            raise InputFileError("expected a list of numbers", path, pointer=ptr)
        arr = np.asarray(vals, dtype=float)
        want = 1 if str(skel.joint_kinds[j]) in ("hinge", "piston") else 3
        if arr.shape not in ((want,), (3,)) or not np.isfinite(arr).all():
            raise InputFileError(f"expected {want} finite number(s), got {vals!r}", path, pointer=ptr)
        pose[j, : arr.shape[0]] = np.deg2rad(arr) if _is_angle(skel, j) else arr
    return pose


def translations_from_json(skel: Skeleton, doc: Any, path: str | os.PathLike[str] | None) -> Array | None:
    """Free-root translations (J, 3) from ``"translations": {BONE: [x, y, z]}`` (None if the file has none)."""
    data = doc.get("translations") if isinstance(doc, dict) else None
    if data is None:
        return None
    if not isinstance(data, dict):
        raise InputFileError("expected an object {BONE: [x, y, z]}", path, pointer="/translations")
    names = list(skel.names)
    out = np.zeros((skel.n_bones, 3))
    for bone, vals in data.items():
        ptr = f"/translations/{bone}"
        if bone not in names:
            raise InputFileError(f"unknown bone {bone!r}", path, pointer=ptr)
        j = names.index(bone)
        if str(skel.joint_kinds[j]) != "free":
            raise InputFileError(f"bone {bone!r} is a {skel.joint_kinds[j]} joint; only free roots translate",
                                 path, pointer=ptr)
        ok = isinstance(vals, list) and len(vals) == 3 and all(
            isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in vals)
        if not ok:
            raise InputFileError(f"expected 3 finite numbers, got {vals!r}", path, pointer=ptr)
        out[j] = vals
    return out


def read_pose_file(path: str | os.PathLike[str], skel: Skeleton) -> tuple[Array, Array | None]:
    """The pose (J, 3) and free-root translations (J, 3) or None of a JSON pose file for ``skel``."""
    doc = read_json(path, "pose file", max_bytes=_MAX_BYTES)
    return pose_from_json(skel, doc, path), translations_from_json(skel, doc, path)


def frame_pose(scene: Scene, frame: int, fps: float = 30.0) -> tuple[Array, Array | None]:
    """Pose and translations (J, 3) of frame ``frame`` of a scene: of its motion (BVH), else of its first clip
    sampled at ``frame / fps`` seconds (:func:`animkit.animation.sample_pose`)."""
    from ..animation import frame_times, sample_pose

    if scene.motion is not None:
        m = scene.motion
        if not 0 <= frame < m.n_frames:
            raise InvalidInputError(f"--frame {frame} is outside 0..{m.n_frames - 1}")
        return np.asarray(m.rotations[frame]), None if m.translations is None else np.asarray(m.translations[frame])
    if not scene.clips:
        raise InvalidInputError("--frame needs a file with a motion or an animation")
    clip = scene.clips[0]
    t = frame_times(clip.duration, fps)
    if not 0 <= frame < t.size:
        raise InvalidInputError(f"--frame {frame} is outside 0..{t.size - 1} (the first clip at {fps:g} fps)")
    pose, tr = sample_pose(clip, scene.skeleton, t[frame], strict=False)
    return np.asarray(pose), np.asarray(tr)


def write_ik_result(path: str | os.PathLike[str], scene: Scene, result: IKResult, *, method: str,
                    name: str = "") -> None:
    """Write a solved pose of ``scene``'s skeleton, atomically, by the suffix of ``path``.

    ``.json``: the pose file of the module docstring with the tips, loss, steps, status, error and method;
    ``.bvh``: a one-frame motion; ``.glb``: a glTF scene keeps everything it has (mesh, materials, ...) with its
    joints set to the pose (:func:`animkit.io.gltf.posed_document`), any other rig is written with the pose held
    for one frame (the binding's channels).  ``name`` names the motion or document (default the file's stem).
    """
    out = Path(path)
    suffix = out.suffix.lower()
    if suffix not in (".json", ".glb", ".bvh"):
        raise InvalidInputError(f"--out must end in .json, .glb or .bvh, got {out.name!r}")
    skel = scene.skeleton
    pose, tr = np.asarray(result.pose), None if result.translations is None else np.asarray(result.translations)
    if suffix == ".json":
        doc: dict[str, Any] = {
            "pose": pose_to_json(skel, pose),
            "tips": {n: [float(v) for v in result.tips[j]] for j, n in enumerate(skel.names)},
            "loss": float(result.loss), "steps": int(result.steps), "status": result.status.name,
            "error": float(result.error), "method": method,
        }
        if tr is not None:
            doc["translations"] = {skel.names[j]: [float(v) for v in tr[j]]
                                   for j in range(skel.n_bones) if skel.joint_kinds[j] == "free"}
        with atomic_write(out, "w") as fh:
            json.dump(doc, fh, indent=1)
            fh.write("\n")
    elif suffix == ".bvh":
        from ..rig import Motion
        from .bvh import write_bvh

        write_bvh(out, Motion.from_arrays(skel, pose[None], None if tr is None else tr[None], name=name))
    elif scene.format == "gltf":
        from .gltf import posed_document, save_glb

        save_glb(out, posed_document(scene, pose, tr))
    else:
        from ..animation import clip_from_poses
        from .gltf import export_glb

        # the solved pose held for one frame: bones/<b>/euler, .../angle, .../length (the binding's channels)
        clip = clip_from_poses(skel, [0.0, 1.0 / 30.0], np.stack([pose, pose]),
                               None if tr is None else np.stack([tr, tr]), name="ik")
        export_glb(out, skel, clips=[clip], name=name or None)
