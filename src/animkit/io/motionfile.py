"""Motions in and out of files, keeping what the file had: BVH layouts, glTF documents.

* :func:`load_motion` reads a BVH take (its :class:`~animkit.io.bvh.BVHData` kept for writing back with the same
  channel layout) or a glTF skin's animation sampled at its own key rate (the document kept).
* :func:`save_motion` writes a (cleaned) motion: ``.bvh`` with the input's channel layout when it came from a
  BVH file; ``.glb`` into the input's glTF document (meshes, skins, materials of the file and its other
  animations kept, the skin's joint tracks replaced, see :func:`animkit.io.gltf.replace_skin_animation`), or as
  a skeleton with a bone mesh (:func:`animkit.io.gltf` conversion) when the input was BVH.
* :func:`save_clip_file` writes a keyframe clip (e.g. a reduced one): ``.glb`` (STEP / LINEAR / CUBICSPLINE
  samplers reproducing the clip's curves) or ``.json`` (:func:`animkit.animation.save_clip`).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import InvalidInputError
from ..rig.motion import Motion

if TYPE_CHECKING:
    from ..animation import Clip
    from ._gltf_types import GltfDocument

__all__ = ["MotionFile", "load_motion", "save_clip_file", "save_motion"]


@dataclass(frozen=True, eq=False)
class MotionFile:
    """A motion and where it came from.

    Attributes
    ----------
    motion : Motion
    format : {"bvh", "gltf"}
    source : Path
    bvh : BVHData or None
        The BVH file's layout (channels, End Sites, names) for writing back.
    document : GltfDocument or None
        The glTF document; ``skin`` and ``animation`` say which skin and animation the motion samples, ``fps``
        at what rate.
    """

    motion: Motion
    format: str
    source: Path
    bvh: Any = None
    document: Any = None
    skin: int = 0
    animation: int | None = None
    fps: float = 30.0


def _key_rate(doc: Any, ai: int | None) -> float:
    """Frames per second of an animation's densest sampler (30 when it has none or they are irregular)."""
    if ai is None:
        return 30.0
    best = None
    for s in doc.animations[ai].samplers:
        t = np.asarray(s.input, dtype=float)
        if t.size >= 3 and (best is None or t.size > best.size):
            best = t
    if best is None:
        return 30.0
    dt = np.diff(best)
    step = float(np.median(dt))
    if step <= 0 or np.ptp(dt) > 0.01 * step:
        return 30.0
    fps = 1.0 / step
    return float(round(fps)) if abs(fps - round(fps)) < 1e-3 * fps else fps


def load_motion(path: str | os.PathLike[str], *, skin: int = 0, animation: int | str | None = None,
                fps: float | None = None) -> MotionFile:
    """Read a motion from ``.bvh``, ``.glb`` or ``.gltf``.

    Parameters
    ----------
    path : path
    skin : int
        glTF: the skin whose joints are the skeleton.
    animation : int or str, optional
        glTF: animation index or name (default the first).
    fps : float, optional
        glTF: sampling rate (default the animation's own key rate, 30 when its keys are irregular).

    Raises
    ------
    InputFileError
        A file that does not parse (with file, line or field).
    InvalidInputError
        Another suffix, a glTF file without a skin, or no frames.
    """
    p = Path(path)
    if not p.exists():
        raise FileNotFoundError(2, "No such file", str(p))
    suffix = p.suffix.lower()
    if suffix == ".bvh":
        from .bvh import read_bvh

        data = read_bvh(p)
        if data.motion.n_frames == 0:
            raise InvalidInputError(f"{p} has no frames")
        return MotionFile(data.motion, "bvh", p, bvh=data, fps=data.motion.fps)
    if suffix in (".glb", ".gltf"):
        from ._gltf_convert import motion_from_document
        from .gltf import read_gltf

        doc = read_gltf(p)
        ai = doc.animation_index(animation)
        rate = _key_rate(doc, ai) if fps is None else float(fps)
        motion = motion_from_document(doc, skin=skin, animation=ai, fps=rate)
        return MotionFile(motion, "gltf", p, document=doc, skin=skin, animation=ai, fps=rate)
    raise InvalidInputError(f"input must be .bvh, .glb or .gltf, got {p.name!r}")


def _check_out(path: Path, allowed: tuple[str, ...]) -> str:
    suffix = path.suffix.lower()
    if suffix not in allowed:
        raise InvalidInputError(f"output must be {' or '.join(allowed)}, got {path.name!r}")
    if not path.resolve().parent.is_dir():
        raise InvalidInputError(f"output folder {str(path.parent)!r} does not exist")
    return suffix


def save_motion(path: str | os.PathLike[str], motion: Motion, source: MotionFile | None = None) -> None:
    """Write ``motion`` to ``.bvh`` or ``.glb`` (written atomically; see the module docstring)."""
    from .bvh import bvh_from_motion, write_bvh
    from .gltf import save_glb

    p = Path(path)
    suffix = _check_out(p, (".bvh", ".glb"))
    if suffix == ".bvh":
        data = None
        if source is not None and source.bvh is not None:
            data = source.bvh.with_motion(motion)
            covered = [any(c.endswith("position") for c in ch) for ch in data.channels]
            tr = motion.translations
            if tr is not None and any(np.any(tr[:, j] != 0) and not covered[j] for j in range(tr.shape[1])):
                data = None  # new translations (a lowered root without position channels): the default layout
        write_bvh(p, data if data is not None else bvh_from_motion(motion))
        return
    if source is not None and source.document is not None:
        from .bvh import clip_from_motion

        clip = clip_from_motion(motion, name=motion.name)
        save_glb(p, replace_in_document(source, clip))
        return
    from ._gltf_convert import document_from_motion

    save_glb(p, document_from_motion(motion, with_mesh=True, name=motion.name))


def replace_in_document(source: MotionFile, clip: Clip) -> GltfDocument:
    """The source glTF document with its skin's joint tracks taken from ``clip`` (see :func:`save_motion`)."""
    from .gltf import replace_skin_animation

    return replace_skin_animation(source.document, clip, skin=source.skin, animation=source.animation)


def save_clip_file(path: str | os.PathLike[str], clip: Any, skeleton: Any = None,
                   source: MotionFile | None = None) -> None:
    """Write a keyframe clip to ``.glb`` (into the source's glTF document, or with ``skeleton`` as a skeleton-only
    file) or to a clip ``.json``."""
    p = Path(path)
    suffix = _check_out(p, (".glb", ".json"))
    if suffix == ".json":
        from ..animation import save_clip

        save_clip(clip, p)
        return
    from .gltf import export_glb, save_glb

    if source is not None and source.document is not None:
        save_glb(p, replace_in_document(source, clip))
        return
    if skeleton is None:
        raise InvalidInputError("writing a clip to .glb needs its skeleton")
    export_glb(p, skeleton, clips=[clip])
