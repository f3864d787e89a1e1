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

__all__ = ["PROPERTIES", "Document", "default_document"]

Array = NDArray[np.float64]

# keyable scene properties besides the bones: path -> default value (linear interpolation)
PROPERTIES: dict[str, tuple[float, ...]] = {
    channel_path("lights", "key", "intensity"): (1.0,),
    channel_path("cameras", "main", "zoom"): (1.0,),
    channel_path("materials", "skin", "color"): (0.75, 0.67, 0.59),
}
_UNDO_LIMIT = 200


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


    def snapshot(self) -> dict[str, Any]:
        """A deep copy of the document's editable data (for tests and debugging)."""
        return copy.deepcopy({"pose": self.doc.pose, "translations": self.doc.translations, "keys": self.doc.keys,
                              "kinds": self.doc.kinds, "handles": self.doc.handles, "frame": self.frame})

