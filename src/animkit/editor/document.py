"""The editor's document: the static model, the editable data (:class:`_Doc`, one undo step each), the undo
machinery, selection and the timeline's frame range and rate.

Every other concept of :class:`animkit.editor.EditorState` builds on :class:`Document`: posing
(:mod:`.posing`), keys (:mod:`.keys`), painting (:mod:`.painting`) and files (:mod:`.files`).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..animation.paths import channel_path
from ..errors import InvalidInputError

__all__ = ["PROPERTIES", "Document", "Handle", "Track", "default_document"]

Array = NDArray[np.float64]

# keyable scene properties besides the bones: path -> default value (linear interpolation)
PROPERTIES: dict[str, tuple[float, ...]] = {
    channel_path("lights", "key", "intensity"): (1.0,),
    channel_path("cameras", "main", "zoom"): (1.0,),
    channel_path("materials", "skin", "color"): (0.75, 0.67, 0.59),
}
_UNDO_LIMIT = 200
# frames x bones the timeline may span: the curves and the motion path evaluate every frame of the range
# (~0.5 KB per frame and bone, so ~1 GiB at the cap); a clip keyed beyond it is refused when opened
MAX_FRAME_BONES = 2_000_000


def _frozen(a: Any, dtype: Any = float) -> Any:
    out = np.array(a, dtype=dtype)
    out.setflags(write=False)
    return out


@dataclass(frozen=True)
class Track:
    """The keys of one animated value, immutable (an undo step shares every track it did not change).

    Attributes
    ----------
    frames : (K,) int64
        Key frames, strictly increasing.
    values : (K, W) float64
        Key values (a bone: its pose row then its translation row, W = 6; a property or an IK target: its value).
    in_tangents, out_tangents : (K, W) float64 or None
        Hermite / Bezier tangents at each key in value units per *frame* (so a change of fps keeps the curve's
        shape, as keys keep their frames); None until the curve needs them.  Equal in and out tangents make the
        curve C1; different ones make a corner ("broken" tangents).
    easing : tuple of str or None
        Per key, the easing (:data:`animkit.splines.EASINGS`) of the segment that starts there (the last one is
        unused); None until the curve needs it.
    """

    frames: NDArray[np.int64]
    values: Array
    in_tangents: Array | None = None
    out_tangents: Array | None = None
    easing: tuple[str, ...] | None = None

    @staticmethod
    def of(frames: ArrayLike, values: ArrayLike, in_tangents: ArrayLike | None = None,
           out_tangents: ArrayLike | None = None, easing: Any = None) -> Track:
        """A validated track (sorted by frame; ``values`` (K, W) or (K,) for W = 1)."""
        f = np.asarray(frames)
        if f.ndim != 1 or f.size == 0 or not np.all(np.asarray(f) == np.rint(np.asarray(f, dtype=float))):
            raise InvalidInputError(f"key frames must be a non-empty list of integers, got {frames!r:.80}")
        f = f.astype(np.int64)
        v = np.asarray(values, dtype=float)
        if v.ndim == 1:
            v = v[:, None]
        if v.ndim != 2 or v.shape[0] != f.size or not np.isfinite(v).all():
            raise InvalidInputError(f"key values must be {f.size} rows of finite numbers, got shape {v.shape}")
        order = np.argsort(f, kind="stable")
        if np.any(np.diff(f[order]) == 0):
            raise InvalidInputError(f"key frames must be distinct, got {sorted(f.tolist())!r:.80}")

        def tangents(t: ArrayLike | None, what: str) -> Array | None:
            if t is None:
                return None
            a = np.asarray(t, dtype=float).reshape(v.shape) if np.size(t) == v.size else None
            if a is None or not np.isfinite(a).all():
                raise InvalidInputError(f"{what} must be {v.shape} finite numbers")
            return _frozen(a[order])

        ease = None
        if easing is not None:
            from ..splines import EASINGS

            ease = tuple(str(e) for e in easing)
            if len(ease) != f.size or any(e not in EASINGS for e in ease):
                raise InvalidInputError(f"easing must be {f.size} names from {EASINGS}, got {easing!r:.120}")
            ease = tuple(ease[i] for i in order)
        return Track(_frozen(f[order], np.int64), _frozen(v[order]), tangents(in_tangents, "in_tangents"),
                     tangents(out_tangents, "out_tangents"), ease)

    @property
    def n_keys(self) -> int:
        return int(self.frames.size)

    @property
    def width(self) -> int:
        return int(self.values.shape[1])

    def index(self, frame: int) -> int | None:
        """Position of the key at ``frame``, or None."""
        i = int(np.searchsorted(self.frames, frame))
        return i if i < self.frames.size and int(self.frames[i]) == int(frame) else None

    def row(self, frame: int) -> Array | None:
        """The key value at ``frame`` (a copy), or None."""
        i = self.index(frame)
        return None if i is None else self.values[i].copy()

    def auto_tangents(self) -> Array:
        """Catmull-Rom tangents at every key, value units per frame (the lecture's
        ``(v[i+1] - v[i-1]) / (f[i+1] - f[i-1])``, one-sided at the ends, 0 for a single key)."""
        f = self.frames.astype(float)
        v = self.values
        if f.size == 1:
            return np.zeros_like(v)
        out = np.empty_like(v)
        out[1:-1] = (v[2:] - v[:-2]) / (f[2:] - f[:-2])[:, None]
        out[0] = (v[1] - v[0]) / (f[1] - f[0])
        out[-1] = (v[-1] - v[-2]) / (f[-1] - f[-2])
        return out

    def with_key(self, frame: int, value: ArrayLike, *, in_tangent: ArrayLike | None = None,
                 out_tangent: ArrayLike | None = None, easing: str | None = None) -> Track:
        """This track with a key at ``frame`` (replaced when one is there).  A new key of a track with tangents
        gets the Catmull-Rom tangent at its place (unless given); with easings, the easing of the segment it
        splits (unless given)."""
        row = np.asarray(value, dtype=float).reshape(self.width)
        i = self.index(frame)
        frames = self.frames.tolist()
        vals = self.values.copy()
        tin = None if self.in_tangents is None else self.in_tangents.copy()
        tout = None if self.out_tangents is None else self.out_tangents.copy()
        ease = None if self.easing is None else list(self.easing)
        if i is None:
            i = int(np.searchsorted(self.frames, frame))
            frames.insert(i, int(frame))
            vals = np.insert(vals, i, row, axis=0)
            if ease is not None:
                ease.insert(i, easing or ease[max(i - 1, 0)])
            if tin is not None and tout is not None:
                probe = Track(np.asarray(frames, np.int64), vals)
                auto = probe.auto_tangents()[i]
                tin = np.insert(tin, i, auto if in_tangent is None else in_tangent, axis=0)
                tout = np.insert(tout, i, auto if out_tangent is None else out_tangent, axis=0)
        else:
            vals[i] = row
            if ease is not None and easing is not None:
                ease[i] = easing
        if tin is not None and in_tangent is not None:
            tin[i] = np.asarray(in_tangent, dtype=float).reshape(self.width)
        if tout is not None and out_tangent is not None:
            tout[i] = np.asarray(out_tangent, dtype=float).reshape(self.width)
        return Track.of(frames, vals, tin, tout, ease)

    def with_keys(self, frames: ArrayLike, values: ArrayLike) -> Track:
        """This track with keys at every one of ``frames`` (K2,) set to ``values`` (K2, W) (replacing keys there);
        tangents of new keys are Catmull-Rom, easings those of the segments they split."""
        fr = np.asarray(frames, dtype=np.int64).reshape(-1)
        vals = np.asarray(values, dtype=float).reshape(fr.size, self.width)
        keep = ~np.isin(self.frames, fr)
        f = np.concatenate([self.frames[keep], fr])
        v = np.concatenate([self.values[keep], vals])
        order = np.argsort(f, kind="stable")
        f, v = f[order], v[order]
        tin = tout = None
        if self.in_tangents is not None and self.out_tangents is not None:
            auto = Track(f, v).auto_tangents()
            old = np.searchsorted(self.frames, f)
            was = np.isin(f, self.frames[keep])
            tin, tout = auto.copy(), auto.copy()
            tin[was] = self.in_tangents[old[was]]
            tout[was] = self.out_tangents[old[was]]
        ease = None
        if self.easing is not None:
            src = np.clip(np.searchsorted(self.frames, f, side="right") - 1, 0, self.n_keys - 1)
            ease = [self.easing[i] for i in src]
        return Track.of(f, v, tin, tout, ease)

    def without(self, frames: Any) -> Track | None:
        """This track without the keys at ``frames`` (an int or an iterable); None when no key is left."""
        drop = {int(f) for f in np.atleast_1d(np.asarray(frames)).reshape(-1)}
        keep = np.array([int(f) not in drop for f in self.frames], dtype=bool)
        if not keep.any():
            return None
        if keep.all():
            return self
        return self._take(keep)

    def _take(self, sel: Any) -> Track:
        ease = None if self.easing is None else tuple(np.asarray(self.easing, dtype=object)[sel].tolist())
        return Track.of(self.frames[sel], self.values[sel],
                        None if self.in_tangents is None else self.in_tangents[sel],
                        None if self.out_tangents is None else self.out_tangents[sel], ease)

    def moved(self, mapping: dict[int, int]) -> Track:
        """Keys moved to other frames (``{old: new}``); a moved key replaces a key already at its new frame."""
        new = np.array([mapping.get(int(f), int(f)) for f in self.frames], dtype=np.int64)
        moved = np.array([int(f) in mapping for f in self.frames], dtype=bool)
        # a key that stays but lands under a moved one is dropped
        keep = moved | ~np.isin(new, new[moved])
        t = self._take(keep)
        return Track.of(new[keep], t.values, t.in_tangents, t.out_tangents, t.easing)

    def with_tangents(self, in_tangents: ArrayLike | None, out_tangents: ArrayLike | None) -> Track:
        return Track.of(self.frames, self.values, in_tangents, out_tangents, self.easing)

    def with_easing(self, easing: Any) -> Track:
        return Track.of(self.frames, self.values, self.in_tangents, self.out_tangents, easing)

    def as_dict(self) -> dict[int, Array]:
        """``{frame: value}`` (copies)."""
        return {int(f): v.copy() for f, v in zip(self.frames, self.values)}


@dataclass(frozen=True)
class Handle:
    """An IK handle: pulls the tip of its bone to ``target`` (3,) (rig-local space), moving ``chain`` bones (the
    bone and its ``chain - 1`` nearest ancestors; never a root); ``pole`` (3,) or None: the point the chain's
    middle joint bends towards (Blender's pole target)."""

    target: Array
    chain: int = 3
    pole: Array | None = None

    def moved(self, target: ArrayLike) -> Handle:
        return Handle(_frozen(target), self.chain, self.pole)


@dataclass
class _Doc:
    """Everything an undo step restores.  Tracks, handles and weights are immutable and shared between
    snapshots, so a snapshot costs the pose and a few dict copies whatever the number of keys."""

    pose: Array
    translations: Array
    keys: dict[int, Track]
    kinds: dict[int, str]
    handles: dict[int, Handle]
    weights: Any
    start: int
    end: int
    fps: float
    props: dict[str, Array] = field(default_factory=dict)
    prop_keys: dict[str, Track] = field(default_factory=dict)
    handle_keys: dict[int, Track] = field(default_factory=dict)

    def copy(self) -> _Doc:
        return _Doc(self.pose.copy(), self.translations.copy(), dict(self.keys), dict(self.kinds),
                    dict(self.handles), self.weights, self.start, self.end, self.fps,
                    {k: v.copy() for k, v in self.props.items()}, dict(self.prop_keys), dict(self.handle_keys))


@dataclass
class _Model:
    """The static model: rig, bind-pose mesh, and how the mesh follows the rig.

    ``bind_correction`` (J, 4, 4) or None: a file's rest skin matrices ``world_rest(joint) @ inverse_bind``
    when they differ between joints (the mesh was bound in another pose than the nodes' rest); the skin matrix
    of bone j is then ``pose_from_bind[j] @ bind_correction[j]`` and ``positions`` are the file's bind-space
    vertices.  None (the usual case): ``positions`` are already the rest-pose mesh.  ``size``: the figure's
    extent (rig units), for framing and for scaling gizmos.
    """

    skeleton: Any
    positions: Array | None
    triangles: NDArray[np.int64] | None
    colors: Array | None
    name: str = "animkit"
    extras: dict[str, Any] = field(default_factory=dict)
    bind_correction: Array | None = None
    size: float = 1.0


def default_document() -> tuple[Any, Array, NDArray[np.int64], Any, Array]:
    """The built-in humanoid (:func:`animkit.characters.default_character`): skeleton, positions, triangles,
    weights, colours."""
    from ..characters import default_character

    ch = default_character()
    return ch.skeleton, ch.positions, ch.triangles, ch.weights, ch.colors


def _figure_size(skeleton: Any, positions: Array | None) -> float:
    """The figure's extent: the diagonal of the box around the rest joints, tips and mesh (at least 1e-6)."""
    from ..rig import forward_kinematics

    fk = forward_kinematics(skeleton, skeleton.zero_pose(), backend="numpy")
    pts = [np.asarray(fk.positions), np.asarray(fk.tips)] + ([positions] if positions is not None else [])
    p = np.concatenate(pts)
    p = p[np.isfinite(p).all(axis=1)]
    return max(float(np.linalg.norm(p.max(axis=0) - p.min(axis=0))) if p.size else 1.0, 1e-6)


class Document:
    """The model, the document data and its undo history (see :class:`animkit.editor.EditorState`)."""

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
        self.model = _Model(skeleton, pos, tri, col, name, size=_figure_size(skeleton, pos))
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
        self._ik_rig: tuple[tuple[int, ...], Any] | None = None  # (free bones, the IK rig), see Posing
        self.notices: list[str] = []  # what an edit changed besides what was asked (shown by the server)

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
        """IK handle targets ``{bone: target (3,)}`` (copies); :meth:`handle` gives chain length and pole."""
        return {b: h.target.copy() for b, h in self.doc.handles.items()}

    def handle(self, bone: int | str | None = None) -> Handle:
        """The IK handle on ``bone`` (default: selected); :class:`InvalidInputError` when it has none."""
        b = self.selected if bone is None else self.bone_index(bone)
        h = self.doc.handles.get(b)
        if h is None:
            raise InvalidInputError(f"bone {self.skeleton.names[b]!r} has no IK handle; add one first")
        return h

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

    def _check_range(self, start: Any, end: Any) -> None:
        if int(start) != start or int(end) != end or int(start) >= int(end) or int(start) < 0:
            raise InvalidInputError(f"frame range must be integers 0 <= start < end, got [{start}, {end}]")
        most = self._max_frame()
        if int(end) > most:
            raise InvalidInputError(f"frame range [{start}, {end}]: the timeline holds at most frame {most:,} "
                                    f"for {self.n_bones} bones")

    def _max_frame(self) -> int:
        return MAX_FRAME_BONES // max(1, self.n_bones)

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

    def snapshot(self) -> dict[str, Any]:
        """A deep copy of the document's editable data (for tests and debugging)."""
        return copy.deepcopy({"pose": self.doc.pose, "translations": self.doc.translations,
                              "keys": {b: t.as_dict() for b, t in self.doc.keys.items()},
                              "kinds": self.doc.kinds, "handles": self.handles, "frame": self.frame})

