"""Files: opening glTF / BVH / JSON rigs and clip JSON, the keys as a :class:`animkit.animation.Clip`, saving the
``.glb`` + ``.clip.json`` pair atomically (with the hash that ties them), and an off-screen preview."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Self

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import AnimkitWarning, InvalidInputError
from .document import PROPERTIES, default_document
from .painting import Painting

__all__ = ["EditorPairWarning", "Files", "check_saved_pair"]

Array = NDArray[np.float64]

_PAIR_KEY = "editor_pair"  # top-level key of a saved clip JSON: {"glb": name, "sha256": hex digest of that .glb}


class EditorPairWarning(AnimkitWarning):
    """A saved ``.glb`` and its ``.clip.json`` come from different saves (a save was killed between its two
    renames, or one file was replaced since); the file opened is used as it is."""


def check_saved_pair(path: str | os.PathLike[str]) -> str | None:
    """Why the pair that ``path`` (a ``.glb`` or ``.clip.json`` saved by the editor) belongs to is not one save.

    :meth:`EditorState.save` writes ``X.glb`` and ``X.clip.json`` and records in the clip the SHA-256 of the
    ``.glb`` it was saved with, the clip being renamed into place last.  Returns None when the pair matches
    (or ``path`` was not saved as a pair), otherwise a sentence naming both files.
    """
    import hashlib
    import json

    p = Path(path)
    if p.name.endswith(".clip.json"):
        clip_path, glb_path = p, p.with_name(p.name[: -len(".clip.json")] + ".glb")
    elif p.suffix.lower() == ".glb":
        clip_path, glb_path = p.with_name(p.stem + ".clip.json"), p
    else:
        return None
    try:
        with open(clip_path, "rb") as fh:
            doc = json.loads(fh.read())
    except (OSError, ValueError):
        return None  # no clip beside it (or not one of ours): nothing to compare
    rec = doc.get(_PAIR_KEY) if isinstance(doc, dict) else None
    if not isinstance(rec, dict) or not isinstance(rec.get("sha256"), str):
        return None
    name = rec.get("glb")
    if p == clip_path and isinstance(name, str) and name and Path(name).name == name and name not in (".", ".."):
        glb_path = glb_path.with_name(name)  # a plain file name beside the clip, never a path elsewhere
    try:
        digest = hashlib.sha256(glb_path.read_bytes()).hexdigest()
    except OSError:
        return f"{clip_path} was saved with {glb_path}, which cannot be read"
    if digest != rec["sha256"]:
        return (f"{clip_path} and {glb_path} come from different saves (the save was interrupted, or one of them "
                "was replaced since)")
    return None




class Files(Painting):
    """Open, convert and save documents."""

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_default(cls, **options: Any) -> Self:
        """The built-in humanoid with its capsule weights."""
        sk, pos, tri, w, col = default_document()
        return cls(sk, pos, tri, w, col, name="humanoid", **options)

    @classmethod
    def from_file(cls, path: str | os.PathLike[str], **options: Any) -> Self:
        """Open a glTF / BVH / JSON-rig file (:func:`animkit.io.load`) or a clip JSON (``*.clip.json`` keys on the
        default character).

        The first skeleton and the first skinned mesh of the file are edited (BVH and rigs without mesh: bones
        only).  Keys of the file's first clip are imported when its bone channels are Euler ``(3,)`` floats
        (animkit's own clips); quaternion rotation channels (glTF) of ball / free joints are turned into Euler keys
        at their key times.
        """
        import warnings

        p = Path(path)
        mixed = check_saved_pair(p)
        if mixed is not None:
            warnings.warn(f"{mixed}; opening {p} as it is", EditorPairWarning, stacklevel=2)
        if p.name.endswith(".clip.json"):
            st = cls.from_default(**options)
            st.load_clip(p)
            st.source = p
            st._saved_revision = st._revision
            return st
        from ..io import load

        scene = load(p)
        sk = scene.skeleton
        mesh = next((m for m in scene.meshes if getattr(m, "weights", None) is not None
                     and getattr(m, "positions", None) is not None), None)
        if mesh is not None:
            from ..skinning import SkinWeights

            w = SkinWeights(np.asarray(mesh.joints, dtype=np.int32), np.asarray(mesh.weights), sk.n_bones)
            st = cls(sk, mesh.positions, mesh.triangles, w.normalized(), name=p.stem, **options)
        else:
            st = cls(sk, name=p.stem, **options)
        st.source = p
        if scene.clips:
            st._import_clip(scene.clips[0])
            st._undo.clear()
        st._saved_revision = st._revision
        return st

    # ------------------------------------------------------------------ clips and files
    def to_clip(self, *, scene: bool = True) -> Any:
        """The keys as an :class:`animkit.animation.Clip` (seconds; bone channels by :func:`animkit.animation.bone_channels`).

        With ``scene=True`` the clip also holds the keyed properties (``lights/key/intensity``, ...) and the keyed IK
        targets (``handles/<bone>/target``), interpolated linearly.
        """
        from ..animation import Channel, Clip, bone_channels, channel_path

        sk = self.skeleton
        chans = []
        for b in sorted(self.doc.keys):
            keys = self.doc.keys[b]
            frames = sorted(keys)
            t = np.asarray(frames, dtype=float) / self.doc.fps
            vals = np.stack([keys[f] for f in frames])
            tr = vals[:, 3:] if sk.joint_kinds[b] == "free" else None
            try:
                chans += bone_channels(sk, b, t, vals[:, :3], tr, kind=self.kind(b))
            except InvalidInputError:  # too few keys for this kind: fall back to linear
                chans += bone_channels(sk, b, t, vals[:, :3], tr, kind="linear")
        if scene:
            fps = self.doc.fps
            for path, keys in sorted(self.doc.prop_keys.items()):
                frames = sorted(keys)
                vals = np.stack([keys[f] for f in frames])
                chans.append(Channel(path, np.asarray(frames, float) / fps, vals if vals.shape[1] > 1 else vals[:, 0],
                                     "linear", value_type="float"))
            for b, keys in sorted(self.doc.handle_keys.items()):
                frames = sorted(keys)
                chans.append(Channel(channel_path("handles", sk.names[b], "target"), np.asarray(frames, float) / fps,
                                     np.stack([keys[f] for f in frames]), "linear", value_type="float"))
        duration = self.doc.end / self.doc.fps
        return Clip(self.model.name, duration, chans)

    def _import_clip(self, clip: Any, *, replace: bool = True) -> None:
        """Keys from a clip, through the binding (:func:`animkit.animation.bind`, bones of other skeletons
        skipped): every bone channel is keyed at its own key frames (times rounded to frames) as the bone's pose
        row or translation row (:meth:`animkit.animation.ClipBinding.key_rows`; quaternion rotations become joint
        angles within the limits); scene properties and IK handle targets are keyed too."""
        from ..animation import bind
        from ..splines import KINDS

        sk = self.skeleton
        binding = bind(clip, sk, strict=False)
        keys: dict[int, dict[int, Array]] = {}
        kinds: dict[int, str] = {}
        prop_keys: dict[str, dict[int, Array]] = {}
        handle_keys: dict[int, dict[int, Array]] = {}

        def frames_of(times: Any) -> list[int]:
            return [int(f) for f in np.rint(np.asarray(times) * self.doc.fps).astype(int).tolist()]

        for path in binding.unbound:
            ch = clip[path]
            vals = np.asarray(ch.values, dtype=float).reshape(ch.n_keys, -1)
            if path in PROPERTIES and vals.shape[1] == len(PROPERTIES[path]):
                prop_keys[path] = {f: v.copy() for f, v in zip(frames_of(ch.times), vals)}
        for b, path in binding.handles.items():
            ch = clip[path]
            handle_keys[b] = {f: v.copy() for f, v in zip(frames_of(ch.times), np.asarray(ch.values, dtype=float))}
        for kr in binding.key_rows():
            b = kr.joint
            col = slice(3, 6) if kr.part == "translation" else slice(0, 3)
            vals = kr.values
            if kr.prop == "rotation":  # rotations from quaternions: the joint angles within the limits
                vals = np.clip(vals, sk.lower[b], sk.upper[b])
            d = keys.setdefault(b, {})
            for f, v in zip(frames_of(kr.times), vals):
                row = d.setdefault(f, np.concatenate([self.doc.pose[b], self.doc.translations[b]]))
                row[col] = v
            if kr.kind in KINDS:
                kinds[b] = kr.kind
        if replace:
            self._edit()
            self.doc.keys = keys
            self.doc.kinds.update(kinds)
            self.doc.prop_keys = prop_keys
            self.doc.handle_keys = handle_keys
            for b, hk in handle_keys.items():  # keyed IK targets come back as handles
                self.doc.handles[b] = hk[min(hk)].copy()
        self._channels.clear()
        every = [*keys.values(), *prop_keys.values(), *handle_keys.values()]
        if every:
            last = max(max(d) for d in every)
            if last > self.doc.end:
                self.doc.end = int(last)
        self.set_frame(self.frame)

    def load_clip(self, path: str | os.PathLike[str]) -> None:
        """Replace the keys by those of a clip JSON file (:func:`animkit.animation.load_clip`); one undo step."""
        from ..animation import load_clip

        self._import_clip(load_clip(path))

    def save_clip(self, path: str | os.PathLike[str]) -> Path:
        """Write the keys as clip JSON, atomically; returns the path."""
        from ..animation import save_clip

        save_clip(self.to_clip(), path)
        return Path(path)

    def save_glb(self, path: str | os.PathLike[str]) -> Path:
        """Write rig + skinned mesh + the keyed clip as ``.glb`` (:func:`animkit.io.gltf.export_glb`, atomic)."""
        from ..io.gltf import export_glb
        from ..skinning import vertex_normals

        meshes = []
        if self.model.positions is not None and self.model.triangles is not None:
            meshes.append({"name": self.model.name, "positions": self.model.positions,
                           "normals": vertex_normals(self.model.positions, self.model.triangles),
                           "triangles": self.model.triangles, "weights": self.doc.weights})
        clip = self.to_clip(scene=False)
        export_glb(path, self.skeleton, meshes, [clip] if len(clip) else [], fps=self.doc.fps)
        return Path(path)

    def save(self, path: str | os.PathLike[str]) -> list[Path]:
        """Save ``path`` (``.glb``) and the clip beside it (``<stem>.clip.json``) as one pair; returns both paths.

        Both files are written in full to temporary files first, then renamed into place, the clip last; the clip
        records the SHA-256 of the ``.glb`` (key ``editor_pair``), so a reader can tell a pair that a kill between
        the two renames left mixed (:func:`check_saved_pair`; :meth:`from_file` warns).  On any error nothing is
        renamed (or only the ``.glb``), the error propagates and the document stays :attr:`dirty`.
        """
        import hashlib
        import json

        from .._fileio import atomic_write, atomic_write_group

        p = Path(path)
        if p.suffix.lower() != ".glb":
            raise InvalidInputError(f"save path must end in .glb, got {str(path)!r}")
        clip_path = p.with_name(p.stem + ".clip.json")
        with atomic_write_group([p, clip_path]) as (tmp_glb, tmp_clip):
            self.save_glb(tmp_glb)
            doc = self.to_clip().to_dict()
            doc[_PAIR_KEY] = {"glb": p.name, "sha256": hashlib.sha256(tmp_glb.read_bytes()).hexdigest()}
            text = json.dumps(doc, indent=1, allow_nan=False)
            with atomic_write(tmp_clip, "w", encoding="utf-8") as fh:
                fh.write(text + "\n")
        self._saved_revision = self._revision
        return [p, clip_path]

    def render_preview(self, path: str | os.PathLike[str], *, size: tuple[int, int] = (320, 240),
                       frames: ArrayLike | None = None, backend: str = "auto") -> list[Path]:
        """Render the animation off-screen (:func:`animkit.render.render_frames`) and write it, atomically.

        ``path``: ``.gif`` / ``.mp4`` (every frame of the range, or ``frames``) or ``.png`` (the current frame
        unless ``frames`` is given).  The mesh takes the keyed skin colour and the light its keyed intensity per
        frame; the camera is fitted to the whole motion (3/4 view) and its field of view divided by the zoom.
        Returns the files written.  Needs the ``viz`` extra for the image writers.
        """
        from ..render import (
            Lines,
            Mesh,
            fit_camera,
            render_frames,
            save_animation,
            save_image,
            skeleton_segments,
        )
        from ..skinning import linear_blend_skinning

        p = Path(path)
        if frames is None:
            fr = (np.array([self.frame], dtype=float) if p.suffix.lower() in (".png", ".jpg", ".jpeg")
                  else np.arange(self.doc.start, self.doc.end + 1, dtype=float))
        else:
            fr = np.atleast_1d(np.asarray(frames, dtype=float))
        pose, trans = self.pose_at(fr)
        fk = self.fk(pose, trans)
        props = {k: np.stack([self._sample_keys(self.doc.prop_keys[k], f) if k in self.doc.prop_keys
                              else self.doc.props[k] for f in fr]) for k in PROPERTIES}
        meshes, lines = [], []
        if self.model.positions is not None and self.model.triangles is not None:
            v = np.asarray(linear_blend_skinning(self.model.positions, self.doc.weights, fk.pose_from_bind,
                                                 backend="numpy"))
            colors = np.broadcast_to(props["materials/skin/color"][:, None, :], (fr.size, v.shape[1], 3))
            meshes.append(Mesh(v, self.model.triangles, np.clip(colors, 0.0, 1.0)))
            pts = v
        else:
            seg = skeleton_segments(np.asarray(fk.positions), self.skeleton.parents)
            lines.append(Lines(seg))
            pts = np.asarray(fk.positions)
        aspect = size[0] / size[1]
        zoom = float(props["cameras/main/zoom"][0, 0])
        cam = fit_camera(pts, aspect=aspect, fov_y=float(np.radians(35.0)))
        if zoom != 1.0:
            cam = fit_camera(pts, aspect=aspect, fov_y=float(2 * np.arctan(np.tan(np.radians(17.5)) / zoom)))
        img = render_frames(meshes or None, lines or None, camera=cam, size=size, backend=backend,
                            light_intensity=props["lights/key/intensity"][:, 0])
        if p.suffix.lower() in (".png", ".jpg", ".jpeg") and img.shape[0] == 1:
            return [save_image(p, img[0])]
        return save_animation(p, img, fps=self.doc.fps)

