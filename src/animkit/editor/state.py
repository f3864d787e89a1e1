"""The editor's document and every edit on it, as plain Python + numpy (no viser, no browser).

:class:`EditorState` holds one rig with its skin and its keyframes, in the lecture's (Scotty3D's) terms:

* the static model: a :class:`animkit.rig.Skeleton`, bind-pose vertices ``(V, 3)``, triangles ``(F, 3)``, skin
  weights (:class:`animkit.skinning.SkinWeights`) and vertex colours;
* the pose being edited: joint values ``pose (J, 3)`` (radians; pistons: length) and joint translations
  ``translations (J, 3)`` (used by free roots), always inside the joint limits;
* keys: per bone, ``{frame: (6,) values}`` = the bone's pose row then its translation row; each bone has a spline
  kind (any of :data:`animkit.splines.KINDS`) used to interpolate its keys (one :class:`animkit.animation.Channel`
  of 6 floats per bone);
* the timeline: current ``frame`` (int), ``fps``, the frame range ``[start, end]``;
* the selected bone, the IK handles (``{bone: target (3,)}`` pulling the bone's tip, rig-local space);
* undo and redo stacks: every edit is undoable; consecutive edits of the same gesture (a slider drag, an IK drag,
  one brush stroke) merge into one undo step until :meth:`EditorState.commit` or another kind of edit.

Moving the timeline (:meth:`EditorState.set_frame`) sets every keyed bone to its interpolated value; bones without
keys keep their current value (as in Scotty3D).  Saving writes the clip as JSON (:func:`animkit.animation.save_clip`)
and the rig + skin + clip as ``.glb`` (:func:`animkit.io.gltf.export_glb`); both writes are atomic (temp file,
fsync, rename).  A saved clip keys each bone through the binding (:func:`animkit.animation.bone_channels`):
``bones/<bone>/euler`` (ball / free), ``bones/<bone>/angle`` (hinge), ``bones/<bone>/length`` (piston), radians,
and for free roots ``bones/<bone>/translation`` (the translation row); opening a clip reads any bone channel the
binding resolves (quaternion rotations included).
"""

from __future__ import annotations

import copy
import dataclasses
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..animation.paths import channel_path
from ..errors import AnimkitWarning, InvalidInputError

__all__ = ["PAINT_MODES", "PROPERTIES", "EditorPairWarning", "EditorState", "check_saved_pair", "default_document"]

Array = NDArray[np.float64]

PAINT_MODES = ("add", "subtract", "smooth", "set")
# keyable scene properties besides the bones: path -> default value (linear interpolation)
PROPERTIES: dict[str, tuple[float, ...]] = {
    channel_path("lights", "key", "intensity"): (1.0,),
    channel_path("cameras", "main", "zoom"): (1.0,),
    channel_path("materials", "skin", "color"): (0.75, 0.67, 0.59),
}
_DEFAULT_KIND = "catmull-rom"
_UNDO_LIMIT = 200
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


@dataclass
class _Doc:
    """Everything an undo step restores (weights are immutable SkinWeights, shared between snapshots)."""

    pose: Array
    translations: Array
    keys: dict[int, dict[int, Array]]
    kinds: dict[int, str]
    handles: dict[int, Array]
    weights: Any
    start: int
    end: int
    fps: float
    props: dict[str, Array] = field(default_factory=dict)
    prop_keys: dict[str, dict[int, Array]] = field(default_factory=dict)
    handle_keys: dict[int, dict[int, Array]] = field(default_factory=dict)

    def copy(self) -> _Doc:
        def keys(d: dict[Any, dict[int, Array]]) -> dict[Any, dict[int, Array]]:
            return {b: {f: v.copy() for f, v in fd.items()} for b, fd in d.items()}

        return _Doc(self.pose.copy(), self.translations.copy(), keys(self.keys),
                    dict(self.kinds), {b: t.copy() for b, t in self.handles.items()},
                    self.weights, self.start, self.end, self.fps,
                    {k: v.copy() for k, v in self.props.items()}, keys(self.prop_keys), keys(self.handle_keys))


@dataclass
class _Model:
    skeleton: Any
    positions: Array | None
    triangles: NDArray[np.int64] | None
    colors: Array | None
    name: str = "animkit"
    extras: dict[str, Any] = field(default_factory=dict)


def default_document() -> tuple[Any, Array, NDArray[np.int64], Any, Array]:
    """The built-in humanoid (:func:`animkit.characters.default_character`): skeleton, positions, triangles,
    weights, colours."""
    from ..characters import default_character

    ch = default_character()
    return ch.skeleton, ch.positions, ch.triangles, ch.weights, ch.colors


class EditorState:
    """One editable document: rig, skin, pose, keys, handles, timeline, undo history.

    Parameters
    ----------
    skeleton : animkit.rig.Skeleton
    positions : (V, 3) array_like, optional
        Bind-pose vertices (rig-local space).  Without a mesh the editor shows bones only and cannot paint.
    triangles : (F, 3) int array_like, optional
    weights : SkinWeights or (V, J) array, optional
        Skin weights; default: the lecture's capsule weights from the bone radii.
    colors : (V, 3) array_like, optional
        Vertex colours in [0, 1] (default light grey).
    fps : float
        Frames per second (> 0).
    start, end : int
        Frame range (``start < end``).
    name : str
        Document name (used for the clip and the glb).
    ik_backend : {"auto", "numba", "numpy"}
        Backend of :func:`animkit.ik.solve` (attribute ``ik_backend``, may be changed at any time; the first
        numba call compiles for seconds, so the server starts on numpy and switches once numba is warm).
    """

    def __init__(self, skeleton: Any, positions: ArrayLike | None = None, triangles: ArrayLike | None = None,
                 weights: Any = None, colors: ArrayLike | None = None, *, fps: float = 30.0, start: int = 0,
                 end: int = 60, name: str = "animkit", ik_backend: str = "auto") -> None:
        from ..skinning import SkinWeights, skeleton_capsule_weights

        j = skeleton.n_bones
        pos = None if positions is None else np.array(positions, dtype=float)
        if pos is not None and (pos.ndim != 2 or pos.shape[1] != 3):
            raise InvalidInputError(f"positions must have shape (V, 3), got {pos.shape}")
        tri = None if triangles is None else np.array(triangles, dtype=np.int64)
        if tri is not None and pos is not None and (tri.ndim != 2 or tri.shape[1] != 3 or (tri.size and (
                tri.min() < 0 or tri.max() >= pos.shape[0]))):
            raise InvalidInputError(f"triangles must be (F, 3) indices into {pos.shape[0]} vertices")
        w = weights
        if pos is not None:
            if w is None:
                w = skeleton_capsule_weights(skeleton, pos, 4)
            elif not isinstance(w, SkinWeights):
                w = SkinWeights.from_dense(np.asarray(w, dtype=float), min(4, j))
            if w.n_vertices != pos.shape[0] or w.n_joints != j:
                raise InvalidInputError(f"weights must be for {pos.shape[0]} vertices and {j} bones, got "
                                        f"{w.n_vertices} vertices and {w.n_joints} bones")
        col = None
        if pos is not None:
            col = (np.full(pos.shape, 0.8) if colors is None else np.array(colors, dtype=float))
            if col.shape != pos.shape:
                raise InvalidInputError(f"colors must have shape {pos.shape}, got {col.shape}")
        self.model = _Model(skeleton, pos, tri, col, name)
        self.doc = _Doc(skeleton.zero_pose(), np.zeros((j, 3)), {}, {}, {}, w, 0, 60, 30.0,
                        {k: np.array(v, dtype=float) for k, v in PROPERTIES.items()})
        self._check_range(start, end)
        self.doc.start, self.doc.end = int(start), int(end)
        self.doc.fps = self._check_fps(fps)
        self.frame = int(start)
        self.selected = 0
        self.playing = False
        self._undo: list[_Doc] = []
        self._redo: list[_Doc] = []
        self._gesture: Any = None
        self._revision = 0  # every edit, undo and redo counts; saved when it equals _saved_revision
        self._saved_revision = 0
        self._channels: dict[int, Any] = {}
        self._adjacency: Any = None
        self.last_ik: Any = None
        self.source: Path | None = None
        self.ik_backend = ik_backend

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_default(cls, **options: Any) -> EditorState:
        """The built-in humanoid with its capsule weights."""
        sk, pos, tri, w, col = default_document()
        return cls(sk, pos, tri, w, col, name="humanoid", **options)

    @classmethod
    def from_file(cls, path: str | os.PathLike[str], **options: Any) -> EditorState:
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

    # ------------------------------------------------------------------ properties
    @property
    def skeleton(self) -> Any:
        return self.model.skeleton

    @property
    def n_bones(self) -> int:
        return int(self.model.skeleton.n_bones)

    @property
    def pose(self) -> Array:
        """Current joint values (J, 3), radians (a copy)."""
        return self.doc.pose.copy()

    @property
    def translations(self) -> Array:
        """Current joint translations (J, 3) (a copy)."""
        return self.doc.translations.copy()

    @property
    def weights(self) -> Any:
        """Current skin weights (:class:`animkit.skinning.SkinWeights`) or None without a mesh."""
        return self.doc.weights

    @property
    def fps(self) -> float:
        return self.doc.fps

    @property
    def start(self) -> int:
        return self.doc.start

    @property
    def end(self) -> int:
        return self.doc.end

    @property
    def handles(self) -> dict[int, Array]:
        """IK handles ``{bone: target (3,)}`` (copies)."""
        return {b: t.copy() for b, t in self.doc.handles.items()}

    def bone_index(self, bone: int | str) -> int:
        """Index of ``bone`` (a name or an index); :class:`InvalidInputError` when unknown."""
        if isinstance(bone, str):
            return int(self.skeleton.index(bone))
        b = int(bone)
        if not 0 <= b < self.n_bones:
            raise InvalidInputError(f"bone must be an index in [0, {self.n_bones}) or a name, got {bone!r}")
        return b

    @property
    def dirty(self) -> bool:
        """True when the document has changed (edit, undo or redo) since it was opened or last saved."""
        return self._revision != self._saved_revision

    # ------------------------------------------------------------------ undo machinery
    def _edit(self, gesture: Any = None) -> None:
        """Record the document before an edit; edits with the same non-None ``gesture`` merge into one step."""
        self._revision += 1
        if gesture is not None and gesture == self._gesture:
            return
        self._undo.append(self.doc.copy())
        del self._undo[:-_UNDO_LIMIT]
        self._redo.clear()
        self._gesture = gesture

    def commit(self) -> None:
        """End the current gesture: the next edit starts a new undo step."""
        self._gesture = None

    @property
    def can_undo(self) -> bool:
        return bool(self._undo)

    @property
    def can_redo(self) -> bool:
        return bool(self._redo)

    def undo(self) -> bool:
        """Restore the document before the last edit; False when there is nothing to undo."""
        if not self._undo:
            return False
        self._redo.append(self.doc)
        self.doc = self._undo.pop()
        self._after_restore()
        return True

    def redo(self) -> bool:
        """Re-apply the last undone edit; False when there is nothing to redo."""
        if not self._redo:
            return False
        self._undo.append(self.doc)
        self.doc = self._redo.pop()
        self._after_restore()
        return True

    def _after_restore(self) -> None:
        self._revision += 1
        self._gesture = None
        self._channels.clear()
        self.frame = int(np.clip(self.frame, self.doc.start, self.doc.end))

    # ------------------------------------------------------------------ selection, timeline
    def select(self, bone: int | str) -> int:
        """Select a bone (not an edit: no undo step); returns its index."""
        self.selected = self.bone_index(bone)
        return self.selected

    @staticmethod
    def _check_fps(fps: Any) -> float:
        f = float(fps)
        if not np.isfinite(f) or f <= 0:
            raise InvalidInputError(f"fps must be positive and finite, got {fps!r}")
        return f

    @staticmethod
    def _check_range(start: Any, end: Any) -> None:
        if int(start) != start or int(end) != end or int(start) >= int(end) or int(start) < 0:
            raise InvalidInputError(f"frame range must be integers 0 <= start < end, got [{start}, {end}]")

    def set_fps(self, fps: float) -> None:
        """Change the frame rate (keys stay on their frames)."""
        f = self._check_fps(fps)
        self._edit()
        self.doc.fps = f
        self._channels.clear()

    def set_range(self, start: int, end: int) -> None:
        """Change the frame range ``[start, end]``; the current frame is clamped into it."""
        self._check_range(start, end)
        self._edit()
        self.doc.start, self.doc.end = int(start), int(end)
        self.frame = int(np.clip(self.frame, start, end))

    def set_frame(self, frame: float) -> None:
        """Move the timeline: keyed bones take their interpolated values at ``frame`` (clamped to the range)."""
        self.frame = int(np.clip(round(float(frame)), self.doc.start, self.doc.end))
        self.commit()
        pose, trans, keyed = self._evaluate(self.frame)
        self.doc.pose[keyed] = pose[keyed]
        self.doc.translations[keyed] = trans[keyed]
        for path in self.doc.prop_keys:
            self.doc.props[path] = self._sample_keys(self.doc.prop_keys[path], self.frame)
        driven = [b for b in self.doc.handle_keys if b in self.doc.handles]
        if driven:
            # keyed IK targets drive the rig: interpolate them, then solve from the interpolated pose
            for b in driven:
                self.doc.handles[b] = self._sample_keys(self.doc.handle_keys[b], self.frame)
            self._solve_ik()

    def step(self, n: int = 1) -> int:
        """Advance playback by ``n`` frames, wrapping around the range; returns the new frame."""
        length = self.doc.end - self.doc.start + 1
        self.set_frame(self.doc.start + (self.frame - self.doc.start + n) % length)
        return self.frame

    def _sample_keys(self, keys: dict[int, Array], frame: float) -> Array:
        """Linear interpolation of ``{frame: value}`` keys at ``frame`` (holding the end keys)."""
        frames = np.array(sorted(keys), dtype=float)
        vals = np.stack([keys[int(f)] for f in frames])
        return np.stack([np.interp(frame, frames, vals[:, c]) for c in range(vals.shape[1])])

    # ------------------------------------------------------------------ other keyable properties
    def property(self, path: str) -> Array:
        """Current value of a scene property (one of :data:`PROPERTIES`), a copy."""
        if path not in self.doc.props:
            raise InvalidInputError(f"property must be one of {sorted(self.doc.props)}, got {path!r}")
        return self.doc.props[path].copy()

    def set_property(self, path: str, value: ArrayLike) -> None:
        """Set a scene property (light intensity, camera zoom, material colour); a drag is one undo step."""
        cur = self.property(path)
        v = np.array(value, dtype=float).reshape(-1)
        if v.shape != cur.shape or not np.isfinite(v).all():
            raise InvalidInputError(f"{path} takes {cur.size} finite number(s), got {value!r}")
        self._edit(("prop", path))
        self.doc.props[path] = v

    def key_property(self, path: str) -> None:
        """Key a property's current value at the current frame."""
        v = self.property(path)
        self._edit()
        self.doc.prop_keys.setdefault(path, {})[self.frame] = v

    def clear_property(self, path: str) -> None:
        """Remove a property's key at the current frame (no-op when none)."""
        self.property(path)
        if self.frame in self.doc.prop_keys.get(path, {}):
            self._edit()
            del self.doc.prop_keys[path][self.frame]
            if not self.doc.prop_keys[path]:
                del self.doc.prop_keys[path]

    def property_key_frames(self, path: str) -> list[int]:
        return sorted(self.doc.prop_keys.get(path, {}))

    def handle_key_frames(self, bone: int | str | None = None) -> list[int]:
        """Frames holding a key of ``bone``'s IK handle target."""
        b = self.selected if bone is None else self.bone_index(bone)
        return sorted(self.doc.handle_keys.get(b, {}))

    # ------------------------------------------------------------------ keys
    def key_frames(self, bone: int | str | None = None) -> list[int]:
        """Sorted frames holding a key of ``bone`` (default: the selected bone)."""
        b = self.selected if bone is None else self.bone_index(bone)
        return sorted(self.doc.keys.get(b, {}))

    def _bones(self, bones: Any) -> list[int]:
        if bones is None:
            return [self.selected]
        if isinstance(bones, str) and bones == "all":
            return list(range(self.n_bones))
        if isinstance(bones, (str, int, np.integer)):
            return [self.bone_index(bones if isinstance(bones, str) else int(bones))]
        return [self.bone_index(b) for b in bones]

    def set_key(self, bones: Any = None) -> None:
        """Key the current values of ``bones`` (None: the selected bone; ``"all"``: every bone) at the frame."""
        bs = self._bones(bones)
        self._edit()
        for b in bs:
            row = np.concatenate([self.doc.pose[b], self.doc.translations[b]])
            self.doc.keys.setdefault(b, {})[self.frame] = row
            self._channels.pop(b, None)
            if b in self.doc.handles:  # a bone with an IK handle keys its target too
                self.doc.handle_keys.setdefault(b, {})[self.frame] = self.doc.handles[b].copy()

    def set_all(self) -> None:
        """Scotty3D's "Set all": key every bone at the current frame."""
        self.set_key("all")

    def clear(self, bones: Any = None) -> None:
        """Remove the key of ``bones`` (default: the selected bone) at the current frame (no-op when none)."""
        bs = [b for b in self._bones(bones) if self.frame in self.doc.keys.get(b, {})]
        if not bs:
            return
        self._edit()
        for b in bs:
            del self.doc.keys[b][self.frame]
            if not self.doc.keys[b]:
                del self.doc.keys[b]
            self._channels.pop(b, None)
            self.doc.handle_keys.get(b, {}).pop(self.frame, None)
            if b in self.doc.handle_keys and not self.doc.handle_keys[b]:
                del self.doc.handle_keys[b]

    def clear_all(self, bones: Any = None) -> None:
        """Remove every key of ``bones`` (default: the selected bone; ``"all"``: every bone)."""
        bs = [b for b in self._bones(bones) if b in self.doc.keys]
        if not bs:
            return
        self._edit()
        for b in bs:
            del self.doc.keys[b]
            self._channels.pop(b, None)
            self.doc.handle_keys.pop(b, None)

    def kind(self, bone: int | str | None = None) -> str:
        """Spline kind interpolating ``bone``'s keys (default ``"catmull-rom"``)."""
        b = self.selected if bone is None else self.bone_index(bone)
        return self.doc.kinds.get(b, _DEFAULT_KIND)

    def set_kind(self, kind: str, bones: Any = None) -> None:
        """Choose the spline kind (one of :data:`animkit.splines.KINDS`) for ``bones`` (default: selected)."""
        from ..splines import KINDS

        if kind not in KINDS:
            raise InvalidInputError(f"kind must be one of {KINDS}, got {kind!r}")
        bs = self._bones(bones)
        self._edit()
        for b in bs:
            self.doc.kinds[b] = kind
            self._channels.pop(b, None)
        self.set_frame(self.frame)

    def _channel(self, b: int) -> Any:
        ch = self._channels.get(b)
        if ch is None:
            from ..animation import Channel

            keys = self.doc.keys[b]
            frames = sorted(keys)
            times = np.asarray(frames, dtype=float) / self.doc.fps
            vals = np.stack([keys[f] for f in frames])
            path = f"editor/{b}/pose"
            try:
                ch = Channel(path, times, vals, self.kind(b), value_type="float")
            except InvalidInputError:  # too few keys for this kind: fall back to linear
                ch = Channel(path, times, vals, "linear", value_type="float")
            self._channels[b] = ch
        return ch

    def _evaluate(self, frames: Any) -> tuple[Array, Array, NDArray[np.bool_]]:
        """(pose (..., J, 3), translations (..., J, 3), keyed (J,)) at ``frames``; unkeyed bones: current values."""
        f = np.asarray(frames, dtype=float)
        pose = np.broadcast_to(self.doc.pose, (*f.shape, self.n_bones, 3)).copy()
        trans = np.broadcast_to(self.doc.translations, (*f.shape, self.n_bones, 3)).copy()
        keyed = np.zeros(self.n_bones, dtype=bool)
        t = f / self.doc.fps
        for b in self.doc.keys:
            v = np.asarray(self._channel(b).sample(t), dtype=float)
            pose[..., b, :] = v[..., :3]
            trans[..., b, :] = v[..., 3:]
            keyed[b] = True
        # splines may overshoot between keys: the rig's limits still hold
        pose = self.skeleton.clamp_pose(pose)
        return pose, trans, keyed

    def pose_at(self, frame: ArrayLike) -> tuple[Array, Array]:
        """Interpolated ``(pose, translations)`` at ``frame`` (scalar or array of frames; fractional allowed),
        each ``(..., J, 3)``; bones without keys hold their current values."""
        pose, trans, _ = self._evaluate(frame)
        return pose, trans

    # ------------------------------------------------------------------ FK posing
    def dof_limits(self, bone: int | str | None = None) -> tuple[Array, Array, NDArray[np.bool_]]:
        """(lower (3,), upper (3,), active (3,)) of ``bone``'s pose components."""
        b = self.selected if bone is None else self.bone_index(bone)
        sk = self.skeleton
        return np.asarray(sk.lower[b]), np.asarray(sk.upper[b]), np.asarray(sk.dof_mask[b])

    def set_dof(self, component: int, value: float, bone: int | str | None = None) -> float:
        """Set one pose component of ``bone`` (default: selected) clamped to its limits; returns the value set.

        A drag of the same slider merges into one undo step.
        """
        b = self.selected if bone is None else self.bone_index(bone)
        k = int(component)
        if k not in (0, 1, 2):
            raise InvalidInputError(f"component must be 0, 1 or 2, got {component!r}")
        v = float(value)
        if not np.isfinite(v):
            raise InvalidInputError(f"value must be finite, got {value!r}")
        lo, hi, active = self.dof_limits(b)
        if not active[k]:
            return float(self.doc.pose[b, k])
        self._edit(("dof", b, k))
        self.doc.pose[b, k] = float(np.clip(v, lo[k], hi[k]))
        return float(self.doc.pose[b, k])

    def bone_world_rotation(self, bone: int | str | None = None) -> Array:
        """World rotation (3, 3) of ``bone``'s frame in the current pose (what an FK rotate gizmo shows)."""
        b = self.selected if bone is None else self.bone_index(bone)
        return np.asarray(self.fk().world_from_bone)[b, :3, :3].copy()

    def set_bone_rotation(self, world_rotation: ArrayLike, bone: int | str | None = None) -> Array:
        """FK with a rotate gizmo: give ``bone`` (default: selected) the world rotation (3, 3) as far as its
        joint allows; returns the new pose row (3,).

        The joint rotation is ``A^T R_rest^T R_parent^T R A`` (``A`` the joint axes); ball / free joints take its
        Euler angles in their order, hinges the twist about their axis (the rest of the rotation is dropped), the
        pose row nearest the current one (:func:`animkit.rig.joint_angles_from_local`); the result is clamped to
        the limits.  A gizmo drag is one undo step.
        """
        from ..rig import joint_angles_from_local

        b = self.selected if bone is None else self.bone_index(bone)
        r = np.asarray(world_rotation, dtype=float)
        if r.shape != (3, 3) or not np.isfinite(r).all():
            raise InvalidInputError(f"world_rotation must be a finite (3, 3) matrix, got shape {r.shape}")
        u, _, vt = np.linalg.svd(r)  # the nearest rotation: gizmo values arrive rounded
        r = u @ vt
        if np.linalg.det(r) < 0:
            raise InvalidInputError("world_rotation must be a rotation (det > 0), got a reflection")
        sk = self.skeleton
        kind = sk.joint_kinds[b]
        if kind not in ("ball", "free", "hinge"):
            return self.doc.pose[b].copy()
        fk = self.fk()
        p = int(sk.parents[b])
        r_parent = np.asarray(fk.world_from_bone)[p, :3, :3] if p >= 0 else np.eye(3)
        # the joint's local rotation; its pose row nearest the current one (a drag moves smoothly)
        row = joint_angles_from_local(sk, (r_parent.T @ r)[None], joints=[b], reference=self.doc.pose[b][None])[0]
        row = np.where(sk.dof_mask[b], np.clip(row, sk.lower[b], sk.upper[b]), 0.0)
        self._edit(("rot", b))
        self.doc.pose[b] = row
        return row.copy()

    def set_pose(self, pose: ArrayLike, translations: ArrayLike | None = None) -> None:
        """Replace the whole pose (clamped to the limits); one undo step."""
        p = self.skeleton.clamp_pose(np.asarray(pose, dtype=float))
        if p.shape != (self.n_bones, 3):
            raise InvalidInputError(f"pose must have shape ({self.n_bones}, 3), got {p.shape}")
        self._edit()
        self.doc.pose = p
        if translations is not None:
            t = np.array(translations, dtype=float)
            if t.shape != (self.n_bones, 3):
                raise InvalidInputError(f"translations must have shape ({self.n_bones}, 3), got {t.shape}")
            self.doc.translations = t

    # ------------------------------------------------------------------ geometry
    def fk(self, pose: ArrayLike | None = None, translations: ArrayLike | None = None) -> Any:
        """:func:`animkit.rig.forward_kinematics` of the current (or given) pose."""
        from ..rig import forward_kinematics

        return forward_kinematics(self.skeleton, self.doc.pose if pose is None else pose,
                                  self.doc.translations if translations is None else translations, backend="numpy")

    def skinned_vertices(self) -> Array | None:
        """Posed vertices (V, 3) by linear blend skinning, or None without a mesh."""
        if self.model.positions is None:
            return None
        from ..skinning import linear_blend_skinning

        fk = self.fk()
        return np.asarray(linear_blend_skinning(self.model.positions, self.doc.weights, fk.pose_from_bind,
                                                backend="numpy"))

    def joints_and_tips(self) -> tuple[Array, Array]:
        """Joint origins (J, 3) and bone tips (J, 3) of the current pose, rig-local space."""
        fk = self.fk()
        return np.asarray(fk.positions), np.asarray(fk.tips)

    # ------------------------------------------------------------------ IK
    def _ik_skeleton(self, bone: int) -> Any:
        """The rig with only the handle's chain free (the root held: IK never slides the character)."""
        sk = self.skeleton
        mask = np.zeros_like(np.asarray(sk.dof_mask))
        for bones in (sk.chain(b) for b in self.doc.handles):
            for c in bones:
                mask[c] = sk.dof_mask[c]
        for r in sk.roots:
            mask[r] = False
        kinds = tuple("ball" if k == "free" else k for k in sk.joint_kinds)
        return dataclasses.replace(sk, dof_mask=mask, joint_kinds=kinds)

    def add_handle(self, bone: int | str | None = None, target: ArrayLike | None = None) -> Array:
        """Add (or move) an IK handle on ``bone``'s tip (default: selected bone, at its current tip)."""
        b = self.selected if bone is None else self.bone_index(bone)
        if target is None:
            tgt = self.joints_and_tips()[1][b].copy()
        else:
            tgt = np.array(target, dtype=float)
            if tgt.shape != (3,) or not np.isfinite(tgt).all():
                raise InvalidInputError(f"handle target must be 3 finite numbers, got {target!r}")
        self._edit()
        self.doc.handles[b] = tgt
        return tgt.copy()

    def remove_handle(self, bone: int | str | None = None) -> None:
        b = self.selected if bone is None else self.bone_index(bone)
        if b in self.doc.handles:
            self._edit()
            del self.doc.handles[b]

    def handle_loss(self) -> float:
        """The lecture's IK loss ``sum 1/2 |tip - target|^2`` over the handles at the current pose."""
        if not self.doc.handles:
            return 0.0
        tips = self.joints_and_tips()[1]
        return float(sum(0.5 * np.sum((tips[b] - t) ** 2) for b, t in self.doc.handles.items()))

    def move_handle(self, target: ArrayLike, bone: int | str | None = None, *, steps: int = 50) -> Any:
        """Move a handle's target and re-solve IK warm-started from the current pose (:func:`animkit.ik.solve`,
        DLS); returns the :class:`animkit.ik.IKResult`.  A drag of the same handle merges into one undo step."""
        b = self.selected if bone is None else self.bone_index(bone)
        if b not in self.doc.handles:
            raise InvalidInputError(f"bone {self.skeleton.names[b]!r} has no IK handle; add one first")
        tgt = np.array(target, dtype=float)
        if tgt.shape != (3,) or not np.isfinite(tgt).all():
            raise InvalidInputError(f"handle target must be 3 finite numbers, got {target!r}")
        self._edit(("ik", b))
        self.doc.handles[b] = tgt
        return self._solve_ik(steps)

    def _solve_ik(self, steps: int = 50) -> Any:
        from ..ik import solve

        b = next(iter(self.doc.handles))
        res = solve(self._ik_skeleton(b), dict(self.doc.handles), pose=self.doc.pose,
                    translations=self.doc.translations, steps=steps, restarts=0, seed=0,
                    backend=self.ik_backend)
        self.doc.pose = self.skeleton.clamp_pose(np.asarray(res.pose))
        self.last_ik = res
        return res

    # ------------------------------------------------------------------ weight painting
    def bone_weights(self, bone: int | str | None = None) -> Array:
        """Weight of ``bone`` (default: selected) at every vertex (V,)."""
        if self.doc.weights is None:
            raise InvalidInputError("this document has no mesh: no weights")
        b = self.selected if bone is None else self.bone_index(bone)
        w = self.doc.weights
        return np.asarray(np.where(np.asarray(w.indices) == b, np.asarray(w.weights), 0.0).sum(axis=1))

    def weight_colors(self, bone: int | str | None = None) -> Array:
        """Heat-map colours (V, 3) of ``bone``'s weights (:func:`animkit.skinning.weight_colors`)."""
        from ..skinning import weight_colors

        return np.asarray(weight_colors(self.bone_weights(bone)))

    def paint(self, point: ArrayLike, *, bone: int | str | None = None, mode: str = "add", radius: float = 0.05,
              strength: float = 0.5, space: str = "pose") -> Any:
        """One brush dab at ``point`` (3,); returns the new weights (rows keep summing to 1).

        ``space="pose"``: the point lies on the posed mesh (a click); the brush is centred on the bind position
        of the nearest posed vertex, so it paints what the user sees.  ``space="bind"``: ``point`` is in bind
        space.  Dabs of one stroke (same bone and mode) merge into one undo step until :meth:`commit`.
        """
        from ..skinning import paint, vertex_adjacency

        if self.doc.weights is None or self.model.positions is None:
            raise InvalidInputError("this document has no mesh to paint")
        if mode not in PAINT_MODES:
            raise InvalidInputError(f"mode must be one of {PAINT_MODES}, got {mode!r}")
        b = self.selected if bone is None else self.bone_index(bone)
        p = np.asarray(point, dtype=float)
        if p.shape != (3,) or not np.isfinite(p).all():
            raise InvalidInputError(f"point must be 3 finite numbers, got {point!r}")
        if space == "pose":
            v = self.skinned_vertices()
            assert v is not None
            center = self.model.positions[int(np.argmin(((v - p) ** 2).sum(axis=1)))]
        elif space == "bind":
            center = p
        else:
            raise InvalidInputError(f"space must be 'pose' or 'bind', got {space!r}")
        if self._adjacency is None and self.model.triangles is not None:
            self._adjacency = vertex_adjacency(self.model.triangles, self.model.positions.shape[0])
        self._edit(("paint", b, mode))
        self.doc.weights = paint(self.doc.weights, self.model.positions, b, center, radius, mode=mode,  # type: ignore[arg-type]
                                 strength=strength, adjacency=self._adjacency)
        return self.doc.weights

    def recompute_weights(self, radii: ArrayLike | None = None) -> Any:
        """Replace the weights by the lecture's capsule weights from the bone radii (or ``radii`` (J,))."""
        from ..skinning import skeleton_capsule_weights

        if self.model.positions is None:
            raise InvalidInputError("this document has no mesh")
        w = skeleton_capsule_weights(self.skeleton, self.model.positions, 4, radii=radii)
        self._edit()
        self.doc.weights = w
        return w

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

        from ..animation import frame_times

        # the one sampling rule: the clip's frames at the editor's rate keep its end key as the last frame
        end_frame = len(frame_times(float(clip.duration), self.doc.fps)) - 1

        def frames_of(times: Any) -> list[int]:
            t = np.asarray(times, dtype=float)
            f = np.rint(t * self.doc.fps).astype(int)
            f = np.where(np.abs(t - float(clip.duration)) <= 1e-9 * max(1.0, float(clip.duration)), end_frame, f)
            return [int(x) for x in f.tolist()]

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

    def snapshot(self) -> dict[str, Any]:
        """A deep copy of the document's editable data (for tests and debugging)."""
        return copy.deepcopy({"pose": self.doc.pose, "translations": self.doc.translations, "keys": self.doc.keys,
                              "kinds": self.doc.kinds, "handles": self.doc.handles, "frame": self.frame})

