"""Keys: per-bone keys interpolated by each bone's spline kind, keyed scene properties and IK targets, the key
editing of a graph editor and a dope sheet (move, copy, paste, delete, tangents, easing), poses copied, pasted and
mirrored, IK baked into keys, and the timeline that samples it all (:meth:`Keys.set_frame`).

Every key set is a :class:`~animkit.editor.document.Track` (immutable).  A bone's keys are rows of 6 floats (its
pose row, then its translation row), interpolated by one :class:`animkit.animation.Channel` of the bone's spline
kind, which gets what the kind needs: ``hermite`` the keys' tangents, ``bezier`` the control points made from
them (a third of the way along each segment, Blender's handles), ``eased`` the per-segment easings; a kind is
refused (:meth:`Keys.kind_problem`) when the keys cannot make it, never replaced silently.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import InvalidInputError
from .document import PROPERTIES, Track
from .posing import Posing

__all__ = ["DEFAULT_EASING", "DEFAULT_KIND", "MIN_KEYS", "Keys", "mirror_name"]

Array = NDArray[np.float64]

DEFAULT_KIND = "catmull-rom"
DEFAULT_EASING = "sine-in-out"
# kinds that need more than one key to exist at all (a single key holds for every other kind)
MIN_KEYS = {"bspline": 4}
_TANGENT_KINDS = ("hermite", "bezier")

_MIRROR = (("_l", "_r"), (".l", ".r"), (".L", ".R"), ("_L", "_R"), ("Left", "Right"), ("left", "right"),
           ("L_", "R_"), ("l_", "r_"))


def mirror_name(name: str) -> str:
    """The name of a bone's mirror partner (``hand_l`` <-> ``hand_r``, ``LeftArm`` <-> ``RightArm``, Blender's
    ``.L`` / ``.R``...), or ``name`` itself for a bone on the middle line."""
    for a, b in _MIRROR:
        for x, y in ((a, b), (b, a)):
            if name.endswith(x) and x[0] in "._":
                return name[: -len(x)] + y
            if name.startswith(x) and x[-1] == "_":
                return y + name[len(x):]
            if x in ("Left", "Right", "left", "right") and x in name:
                return name.replace(x, y, 1)
    return name


class Keys(Posing):
    """Keys of bones, properties and IK targets; moving the timeline samples them."""

    # ------------------------------------------------------------------ timeline
    def set_frame(self, frame: float) -> None:
        """Move the timeline: keyed bones take their interpolated values at ``frame`` (clamped to the range),
        keyed properties theirs; IK handles with keyed targets then pull their chains from that pose.

        The IK solve starts from the interpolated pose, never from the previous frame's result, so a frame
        shows the same pose whichever way the timeline reached it (the handle's chain is keyed with the
        handle, see :meth:`set_key`).
        """
        self.frame = int(np.clip(round(float(frame)), self.doc.start, self.doc.end))
        self.commit()
        self._resample()

    def _resample(self) -> None:
        """Give the keyed values at the current frame (after the keys changed; no end of gesture)."""
        pose, trans, keyed = self._evaluate(self.frame)
        self.doc.pose[keyed] = pose[keyed]
        self.doc.translations[keyed] = trans[keyed]
        for path, tr in self.doc.prop_keys.items():
            self.doc.props[path] = _linear(tr, self.frame)
        driven = self._driven()
        if driven:
            for b in driven:
                self.doc.handles[b] = self.doc.handles[b].moved(_linear(self.doc.handle_keys[b], self.frame))
            self._solve_ik()

    def _driven(self) -> list[int]:
        return [b for b in self.doc.handle_keys if b in self.doc.handles]

    def step(self, n: int = 1, *, loop: bool = True) -> int:
        """Advance playback by ``n`` frames; wraps around the range, or (``loop=False``) stops at its ends and
        then clears :attr:`playing`.  Returns the new frame."""
        length = self.doc.end - self.doc.start + 1
        if loop:
            self.set_frame(self.doc.start + (self.frame - self.doc.start + n) % length)
        else:
            f = self.frame + n
            if not self.doc.start <= f <= self.doc.end:
                self.playing = False
            self.set_frame(f)
        return self.frame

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
        """Key one property's current value at the current frame."""
        v = self.property(path)
        self._edit()
        tr = self.doc.prop_keys.get(path)
        self.doc.prop_keys[path] = Track.of([self.frame], [v]) if tr is None else tr.with_key(self.frame, v)

    def clear_property(self, path: str) -> None:
        """Remove a property's key at the current frame (no-op when none)."""
        self.property(path)
        tr = self.doc.prop_keys.get(path)
        if tr is not None and tr.index(self.frame) is not None:
            self._edit()
            self._put(self.doc.prop_keys, path, tr.without(self.frame))

    def property_key_frames(self, path: str) -> list[int]:
        tr = self.doc.prop_keys.get(path)
        return [] if tr is None else tr.frames.tolist()

    def handle_key_frames(self, bone: int | str | None = None) -> list[int]:
        """Frames holding a key of ``bone``'s IK handle target."""
        b = self.selected if bone is None else self.bone_index(bone)
        tr = self.doc.handle_keys.get(b)
        return [] if tr is None else tr.frames.tolist()

    @staticmethod
    def _put(d: dict[Any, Track], k: Any, tr: Track | None) -> None:
        if tr is None:
            d.pop(k, None)
        else:
            d[k] = tr

    # ------------------------------------------------------------------ keys
    def key_frames(self, bone: int | str | None = None) -> list[int]:
        """Sorted frames holding a key of ``bone`` (default: the selected bone)."""
        b = self.selected if bone is None else self.bone_index(bone)
        tr = self.doc.keys.get(b)
        return [] if tr is None else tr.frames.tolist()

    def track(self, bone: int | str | None = None) -> Track | None:
        """The keys of ``bone`` (default: selected) as a :class:`Track`, or None."""
        b = self.selected if bone is None else self.bone_index(bone)
        return self.doc.keys.get(b)

    def _bones(self, bones: Any) -> list[int]:
        if bones is None:
            return [self.selected]
        if isinstance(bones, str) and bones == "all":
            return list(range(self.n_bones))
        if isinstance(bones, (str, int, np.integer)):
            return [self.bone_index(bones if isinstance(bones, str) else int(bones))]
        return [self.bone_index(b) for b in bones]

    def _row(self, b: int) -> Array:
        return np.concatenate([self.doc.pose[b], self.doc.translations[b]])

    def set_key(self, bones: Any = None) -> None:
        """Key the current values of ``bones`` (None: the selected bone; ``"all"``: every bone) at the frame.

        A bone with an IK handle keys its handle's target and every bone of its IK chain too (what the handle
        moved), so the solved pose is in the keys.
        """
        bs = self._bones(bones)
        more = [c for b in bs if b in self.doc.handles for c in self.ik_chain(b)]
        self._edit()
        for b in dict.fromkeys([*bs, *more]):
            self._key_bone(b, self.frame, self._row(b))
        for b in bs:
            if b in self.doc.handles:
                t = self.doc.handles[b].target
                tr = self.doc.handle_keys.get(b)
                self.doc.handle_keys[b] = Track.of([self.frame], [t]) if tr is None else tr.with_key(self.frame, t)

    def _key_bone(self, b: int, frame: int, row: Array) -> None:
        tr = self.doc.keys.get(b)
        if tr is None:
            kind = self.kind(b)
            tr = Track.of([frame], [row])
            if kind in _TANGENT_KINDS:
                tr = tr.with_tangents(np.zeros((1, 6)), np.zeros((1, 6)))
            elif kind == "eased":
                tr = tr.with_easing([DEFAULT_EASING])
            self.doc.keys[b] = tr
        else:
            self.doc.keys[b] = tr.with_key(frame, row)

    def set_all(self) -> None:
        """Scotty3D's "Set all": key every bone at the current frame."""
        self.set_key("all")

    def clear(self, bones: Any = None) -> None:
        """Remove the key of ``bones`` (default: the selected bone) at the current frame (no-op when none)."""
        bs = [b for b in self._bones(bones) if self.frame in self.key_frames(b) or self.frame in
              self.handle_key_frames(b)]
        if not bs:
            return
        self._edit()
        for b in bs:
            self._drop_bone_keys(b, [self.frame])

    def _drop_bone_keys(self, b: int, frames: list[int]) -> None:
        tr = self.doc.keys.get(b)
        if tr is not None:
            self._put(self.doc.keys, b, tr.without(frames))
            self._check_kind(b)
        ht = self.doc.handle_keys.get(b)
        if ht is not None:
            self._put(self.doc.handle_keys, b, ht.without(frames))

    def clear_all(self, bones: Any = None) -> None:
        """Remove every key of ``bones`` (default: the selected bone; ``"all"``: every bone)."""
        bs = [b for b in self._bones(bones) if b in self.doc.keys or b in self.doc.handle_keys]
        if not bs:
            return
        self._edit()
        for b in bs:
            self.doc.keys.pop(b, None)
            self.doc.handle_keys.pop(b, None)

    # ------------------------------------------------------------------ spline kinds
    def kind(self, bone: int | str | None = None) -> str:
        """Spline kind interpolating ``bone``'s keys (default ``"catmull-rom"``)."""
        b = self.selected if bone is None else self.bone_index(bone)
        return self.doc.kinds.get(b, DEFAULT_KIND)

    def kind_problem(self, kind: str, bone: int | str | None = None) -> str | None:
        """Why ``kind`` cannot interpolate ``bone``'s keys now (None when it can): the kind is unknown, or it
        needs more keys than the bone has (``bspline``: 4 control points).  The menu refuses such a kind."""
        from ..splines import KINDS

        if kind not in KINDS:
            return f"kind must be one of {KINDS}, got {kind!r}"
        n = len(self.key_frames(bone))
        need = MIN_KEYS.get(kind, 1)
        if 0 < n < need:
            return f"{kind!r} needs at least {need} keys (control points); this bone has {n}"
        return None

    def set_kind(self, kind: str, bones: Any = None) -> None:
        """Choose the spline kind (one of :data:`animkit.splines.KINDS`) for ``bones`` (default: selected).

        ``hermite`` / ``bezier`` give every key tangents (kept when the bone had some; else the slope of the
        current curve at each key, so the curve does not jump); ``eased`` gives every segment an easing
        (:data:`DEFAULT_EASING` unless set).  A kind the keys cannot make (:meth:`kind_problem`) raises
        :class:`InvalidInputError`.
        """
        bs = self._bones(bones)
        for b in bs:
            why = self.kind_problem(kind, b)
            if why is not None:
                raise InvalidInputError(f"{self.skeleton.names[b]}: {why}")
        self._edit()
        for b in bs:
            tr = self.doc.keys.get(b)
            if tr is not None and kind in _TANGENT_KINDS and tr.in_tangents is None:
                slope = self._curve_slopes(b, tr)  # the current curve's slope at its keys, per frame
                tr = tr.with_tangents(slope, slope)
            if tr is not None and kind == "eased" and tr.easing is None:
                tr = tr.with_easing([DEFAULT_EASING] * tr.n_keys)
            if tr is not None:
                self.doc.keys[b] = tr
            self.doc.kinds[b] = kind
        self.set_frame(self.frame)

    def _curve_slopes(self, b: int, tr: Track) -> Array:
        if tr.n_keys < 2:
            return np.zeros_like(tr.values)
        ch = self._channel(b)
        d = np.asarray(ch.spline(tr.frames / self.doc.fps, nu=1), dtype=float)
        return np.asarray(d / self.doc.fps)

    def _check_kind(self, b: int) -> None:
        """After keys were removed: a kind the remaining keys cannot make becomes linear, and says so."""
        kind = self.kind(b)
        why = self.kind_problem(kind, b)
        if why is not None:
            self.doc.kinds[b] = "linear"
            self.notices.append(f"{self.skeleton.names[b]}: {why}; its spline is now linear")

    def set_key_tangent(self, frame: int, component: int, slope: float, bone: int | str | None = None, *,
                        side: str = "both") -> None:
        """Set the tangent of one component of ``bone``'s key at ``frame`` (value units per frame): ``side``
        ``"both"`` (a smooth key), ``"in"`` or ``"out"`` (a broken one).  Only for hermite / bezier bones.
        A drag of the same handle is one undo step."""
        b = self.selected if bone is None else self.bone_index(bone)
        tr = self._tangent_track(b)
        i = tr.index(frame)
        k = int(component)
        s = float(slope)
        if i is None or k not in range(6) or not np.isfinite(s) or side not in ("both", "in", "out"):
            raise InvalidInputError(f"no key of {self.skeleton.names[b]!r} at frame {frame}, or a bad component "
                                    f"{component!r} / slope {slope!r} / side {side!r}")
        assert tr.in_tangents is not None and tr.out_tangents is not None
        tin, tout = tr.in_tangents.copy(), tr.out_tangents.copy()
        if side in ("both", "in"):
            tin[i, k] = s
        if side in ("both", "out"):
            tout[i, k] = s
        self._edit(("tangent", b, int(frame), k, side))
        self.doc.keys[b] = tr.with_tangents(tin, tout)
        self._resample()

    def _tangent_track(self, b: int) -> Track:
        tr = self.doc.keys.get(b)
        if tr is None or self.kind(b) not in _TANGENT_KINDS or tr.in_tangents is None:
            raise InvalidInputError(f"{self.skeleton.names[b]!r} has no tangents: choose the hermite or bezier "
                                    "spline (and key it) first")
        return tr

    def key_tangents(self, frame: int, bone: int | str | None = None) -> tuple[Array, Array]:
        """(in, out) tangents (6,) of ``bone``'s key at ``frame``, value units per frame."""
        b = self.selected if bone is None else self.bone_index(bone)
        tr = self._tangent_track(b)
        i = tr.index(frame)
        if i is None:
            raise InvalidInputError(f"no key of {self.skeleton.names[b]!r} at frame {frame}")
        assert tr.in_tangents is not None and tr.out_tangents is not None
        return tr.in_tangents[i].copy(), tr.out_tangents[i].copy()

    def set_key_easing(self, frame: int, easing: str, bone: int | str | None = None) -> None:
        """The easing of the segment that starts at ``bone``'s key ``frame`` (an ``eased`` bone)."""
        from ..splines import EASINGS

        b = self.selected if bone is None else self.bone_index(bone)
        tr = self.doc.keys.get(b)
        if tr is None or self.kind(b) != "eased" or tr.easing is None:
            raise InvalidInputError(f"{self.skeleton.names[b]!r} is not eased: choose the eased spline first")
        i = tr.index(frame)
        if i is None or easing not in EASINGS:
            raise InvalidInputError(f"no key at frame {frame}, or easing {easing!r} not one of {EASINGS}")
        e = list(tr.easing)
        e[i] = easing
        self._edit()
        self.doc.keys[b] = tr.with_easing(e)
        self._resample()

    def key_easing(self, frame: int, bone: int | str | None = None) -> str:
        b = self.selected if bone is None else self.bone_index(bone)
        tr = self.doc.keys.get(b)
        i = None if tr is None else tr.index(frame)
        if tr is None or i is None or tr.easing is None:
            raise InvalidInputError(f"no eased key of {self.skeleton.names[b]!r} at frame {frame}")
        return tr.easing[i]

    # ------------------------------------------------------------------ evaluation
    def _channel(self, b: int) -> Any:
        """The bone's keys as one 6-float :class:`animkit.animation.Channel` of its kind (cached per track)."""
        tr = self.doc.keys[b]
        kind = self.kind(b)
        fps = self.doc.fps
        hit = self._channels.get(b)
        if hit is not None and hit[0] is tr and hit[1] == kind and hit[2] == fps:
            return hit[3]
        from ..animation import Channel
        from ..animation.paths import escape_name

        times = tr.frames / fps
        # a label of the editor's own family (not a property of the grammar: this channel is never saved)
        path = "/".join(("editor", escape_name(self.skeleton.names[b]), "keys"))
        opts: dict[str, Any] = {}
        if kind in _TANGENT_KINDS:
            if tr.in_tangents is None or tr.out_tangents is None:
                raise InvalidInputError(f"{self.skeleton.names[b]!r}: {kind} keys need tangents")
            if kind == "hermite":
                opts = {"tangents": tr.out_tangents * fps, "in_tangents": tr.in_tangents * fps}
            else:  # Bezier control points a third of the way along each segment (Blender's handles)
                span = np.diff(tr.frames).astype(float)[:, None] / 3.0
                opts = {"controls": np.stack([tr.values[:-1] + tr.out_tangents[:-1] * span,
                                              tr.values[1:] - tr.in_tangents[1:] * span], axis=1)}
        elif kind == "eased":
            if tr.easing is None:
                raise InvalidInputError(f"{self.skeleton.names[b]!r}: eased keys need easings")
            opts = {"easing": list(tr.easing[:-1]) if tr.n_keys > 1 else DEFAULT_EASING}
        ch = Channel(path, times, tr.values, kind if tr.n_keys >= MIN_KEYS.get(kind, 1) else "linear",
                     value_type="float", **opts)
        self._channels[b] = (tr, kind, fps, ch)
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

    def pose_at(self, frame: ArrayLike, *, ik: bool = False) -> tuple[Array, Array]:
        """Interpolated ``(pose, translations)`` at ``frame`` (scalar or array of frames; fractional allowed),
        each ``(..., J, 3)``; bones without keys hold their current values.  ``ik=True``: also what IK handles
        with keyed targets do at each frame (as :meth:`set_frame` shows it; one IK solve per frame)."""
        pose, trans, _ = self._evaluate(frame)
        driven = self._driven()
        if not ik or not driven:
            return pose, trans
        saved = self.doc.pose.copy(), self.doc.translations.copy(), dict(self.doc.handles), self.last_ik
        f = np.asarray(frame, dtype=float)
        flat_p, flat_t = pose.reshape(-1, self.n_bones, 3), trans.reshape(-1, self.n_bones, 3)
        try:
            for i, fr in enumerate(f.reshape(-1)):
                self.doc.pose, self.doc.translations = flat_p[i].copy(), flat_t[i].copy()
                for b in driven:
                    self.doc.handles[b] = self.doc.handles[b].moved(_linear(self.doc.handle_keys[b], fr))
                self._solve_ik()
                flat_p[i] = self.doc.pose
        finally:
            self.doc.pose, self.doc.translations, self.doc.handles, self.last_ik = (
                saved[0], saved[1], saved[2], saved[3])
        return flat_p.reshape(pose.shape), flat_t.reshape(trans.shape)

    def curve(self, bone: int | str | None = None, frames: ArrayLike | None = None) -> tuple[Array, Array]:
        """(frames (F,), values (F, 6)) of ``bone``'s curve as the rig gets it (its kind, clamped to the
        limits), over the range by default: what a graph editor draws."""
        b = self.selected if bone is None else self.bone_index(bone)
        fr = (np.arange(self.doc.start, self.doc.end + 1, dtype=float) if frames is None
              else np.asarray(frames, dtype=float))
        pose, trans, _ = self._evaluate(fr)
        return fr, np.concatenate([pose[:, b], trans[:, b]], axis=1)

    # ------------------------------------------------------------------ editing keys (graph editor, dope sheet)
    def _row_tracks(self, row: Any) -> tuple[dict[Any, Track], Any]:
        """A dope-sheet row -> (the dict of tracks, its key): a bone (name or index), ``"prop:<path>"`` or
        ``"handle:<bone>"``."""
        if isinstance(row, str) and row.startswith("prop:"):
            path = row[5:]
            self.property(path)
            return self.doc.prop_keys, path
        if isinstance(row, str) and row.startswith("handle:"):
            return self.doc.handle_keys, self.bone_index(row[7:])
        return self.doc.keys, self.bone_index(row)

    def _gesture_base(self, gesture: Any) -> None:
        """Start (or continue) a drag gesture that re-applies its edit to the keys as they were when the drag
        began: a continuation puts the key tracks back first, so the drag's calls can give absolute offsets."""
        cont = gesture == self._gesture and bool(self._undo)
        self._edit(gesture)
        if cont:
            base = self._undo[-1]
            self.doc.keys, self.doc.prop_keys = dict(base.keys), dict(base.prop_keys)
            self.doc.handle_keys, self.doc.kinds = dict(base.handle_keys), dict(base.kinds)

    def move_keys(self, moves: Any, offset: int) -> None:
        """Move keys by ``offset`` frames (dope sheet drag): ``moves`` is a list of ``(row, frame)`` (rows as in
        :meth:`delete_keys`); moved keys replace keys where they land.  Repeated calls with the same ``moves``
        are one drag (one undo step), each ``offset`` counted from where the keys were when it began."""
        d = int(offset)
        if d != offset:
            raise InvalidInputError(f"offset must be a whole number of frames, got {offset!r}")
        groups: dict[tuple[str, Any], list[int]] = {}
        for row, frame in moves:
            tracks, key = self._row_tracks(row)
            which = "k" if tracks is self.doc.keys else "p" if tracks is self.doc.prop_keys else "h"
            groups.setdefault((which, key), []).append(int(frame))
        if any(min(fr) + d < 0 for fr in groups.values()):
            raise InvalidInputError(f"keys cannot move before frame 0 (by {d})")
        self._gesture_base(("move-keys", tuple(sorted((str(r), int(f)) for r, f in moves))))
        for (which, key), frames in groups.items():
            tracks = (self.doc.keys if which == "k" else self.doc.prop_keys if which == "p"
                                        else self.doc.handle_keys)  # type: ignore[assignment]
            tr = tracks.get(key)
            if tr is not None and d != 0:
                tracks[key] = tr.moved({f: f + d for f in frames if tr.index(f) is not None})
        self._resample()

    def set_key_value(self, frame: int, component: int, value: float, bone: int | str | None = None, *,
                      new_frame: int | None = None) -> None:
        """Graph editor key drag: set one component of ``bone``'s key at ``frame`` (clamped to the joint's
        limits for pose components) and optionally move the whole key to ``new_frame``.  A drag of the same
        key is one undo step."""
        b = self.selected if bone is None else self.bone_index(bone)
        k = int(component)
        gesture = ("key-drag", b, int(frame), k)
        # a drag re-applies to the key as it was when the drag began
        tr = (self._undo[-1].keys.get(b) if gesture == self._gesture and self._undo else self.doc.keys.get(b))
        i = None if tr is None else tr.index(frame)
        v = float(value)
        if tr is None or i is None or k not in range(6) or not np.isfinite(v):
            raise InvalidInputError(f"no key of {self.skeleton.names[b]!r} at frame {frame}, or a bad component "
                                    f"{component!r} / value {value!r}")
        if k < 3:
            if not self.skeleton.dof_mask[b, k]:
                raise InvalidInputError(f"component {k} of {self.skeleton.names[b]!r} is not a degree of freedom")
            v = float(np.clip(v, self.skeleton.lower[b, k], self.skeleton.upper[b, k]))
        self._gesture_base(gesture)
        tr = self.doc.keys[b]
        row = tr.values[i].copy()
        row[k] = v
        tr = tr.with_key(int(frame), row)
        if new_frame is not None and int(new_frame) != int(frame):
            if int(new_frame) < 0:
                raise InvalidInputError(f"a key cannot move before frame 0, got {new_frame!r}")
            tr = tr.moved({int(frame): int(new_frame)})
        self.doc.keys[b] = tr
        self._resample()

    def delete_keys(self, items: Any) -> int:
        """Delete keys: ``items`` is a list of ``(row, frame)``, a row being a bone (name or index),
        ``"prop:<path>"`` or ``"handle:<bone>"``.  One undo step; returns how many keys were deleted."""
        todo: list[tuple[dict[Any, Track], Any, int]] = []
        for row, frame in items:
            tracks, key = self._row_tracks(row)
            tr = tracks.get(key)
            if tr is not None and tr.index(int(frame)) is not None:
                todo.append((tracks, key, int(frame)))
        if not todo:
            return 0
        self._edit()
        for tracks, key, frame in todo:
            tr = tracks.get(key)
            if tr is not None:
                self._put(tracks, key, tr.without(frame))
        for b in {key for tracks, key, _ in todo if tracks is self.doc.keys}:
            self._check_kind(b)
        self._resample()
        return len(todo)

    def copy_keys(self, items: Any) -> list[tuple[str, int, list[float]]]:
        """The keys ``items`` (as :meth:`delete_keys`) as a clipboard: ``(row, frame, value)`` with rows by name,
        frames as they are (paste shifts them so that the first lands on the current frame)."""
        out = []
        for row, frame in items:
            tracks, key = self._row_tracks(row)
            tr = tracks.get(key)
            v = None if tr is None else tr.row(int(frame))
            if v is not None:
                name = row if isinstance(row, str) and ":" in row else self.skeleton.names[self.bone_index(row)]
                out.append((str(name), int(frame), v.tolist()))
        return out

    def paste_keys(self, clipboard: Any, frame: int | None = None) -> None:
        """Paste a :meth:`copy_keys` clipboard with its earliest key at ``frame`` (default: the current one)."""
        clip = list(clipboard)
        if not clip:
            return
        at = self.frame if frame is None else int(frame)
        first = min(int(f) for _, f, _ in clip)
        self._edit()
        for row, f, v in clip:
            tracks, key = self._row_tracks(row)
            nf = at + int(f) - first
            tr = tracks.get(key)
            vals = np.asarray(v, dtype=float)
            if tracks is self.doc.keys:
                self._key_bone(key, nf, vals)
            else:
                tracks[key] = Track.of([nf], [vals]) if tr is None else tr.with_key(nf, vals)
        self._resample()

    # ------------------------------------------------------------------ poses
    def copy_pose(self, bones: Any = "all") -> dict[str, list[float]]:
        """The current pose rows of ``bones`` (default: all) as ``{bone name: pose row + translation row}``."""
        return {self.skeleton.names[b]: self._row(b).tolist() for b in self._bones(bones)}

    def paste_pose(self, pose: dict[str, Any], *, mirror: bool = False) -> None:
        """Pose the rig from a :meth:`copy_pose` (bones not in it keep their values); ``mirror=True``: the pose
        seen in a mirror through the rig's x = 0 plane (``hand_l`` takes ``hand_r``'s rotation mirrored, as
        Blender's "Paste X-flipped pose").  Clamped to the limits; one undo step (not keyed: press Set key)."""
        rows = {self.bone_index(n): np.asarray(v, dtype=float).reshape(6) for n, v in pose.items()}
        new_p, new_t = self.doc.pose.copy(), self.doc.translations.copy()
        if not mirror:
            for b, r in rows.items():
                new_p[b], new_t[b] = r[:3], r[3:]
        else:
            new_p, new_t = self._mirrored(rows, new_p, new_t)
        self.set_pose(new_p, new_t)

    def _mirrored(self, rows: dict[int, Array], pose: Array, trans: Array) -> tuple[Array, Array]:
        """Rows mirrored through x = 0: bone b gets its partner's local rotation conjugated by the mirror
        ``M = diag(-1, 1, 1)`` in the rig's frame (parents' rest frames taken into account), and its partner's
        translation with x negated."""
        from ..rig import forward_kinematics, joint_angles_from_local

        sk = self.skeleton
        m = np.diag([-1.0, 1.0, 1.0])
        names = list(sk.names)
        src_pose, src_trans = pose.copy(), trans.copy()
        for b, r in rows.items():
            src_pose[b], src_trans[b] = r[:3], r[3:]
        rest = np.asarray(forward_kinematics(sk, sk.zero_pose(), backend="numpy").world_from_bone)[:, :3, :3]
        posed_local = np.asarray(forward_kinematics(sk, src_pose, src_trans, backend="numpy").parent_from_bone)
        zero_local = np.asarray(forward_kinematics(sk, sk.zero_pose(), backend="numpy").parent_from_bone)
        out_p, out_t = pose.copy(), trans.copy()
        for b in range(sk.n_bones):
            partner = names.index(mirror_name(names[b])) if mirror_name(names[b]) in names else b
            if partner not in rows:
                continue
            # the partner's joint rotation, as a rotation in the rig frame at rest (R_w = rest_p Q rest_p^T, with
            # Q the local delta from rest), mirrored, then brought back into this bone's parent rest frame
            q = zero_local[partner, :3, :3].T @ posed_local[partner, :3, :3]  # delta in the partner's bone frame
            rp = rest[partner]
            w = m @ (rp @ q @ rp.T) @ m
            rb = rest[b]
            delta = rb.T @ w @ rb
            local = zero_local[b, :3, :3] @ delta
            if sk.joint_kinds[b] in ("ball", "free", "hinge"):
                row = joint_angles_from_local(sk, local[None], joints=[b], reference=out_p[b][None])[0]
                out_p[b] = np.where(sk.dof_mask[b], row, 0.0)
            elif sk.joint_kinds[b] == "piston":
                out_p[b] = src_pose[partner]
            out_t[b] = src_trans[partner] * np.array([-1.0, 1.0, 1.0])
        return self.skeleton.clamp_pose(out_p), out_t

    # ------------------------------------------------------------------ IK baking
    def bake_ik(self, start: int | None = None, end: int | None = None) -> list[int]:
        """Bake what the IK handles with keyed targets do into keys: at every frame of ``[start, end]`` (default:
        the range) the chains are solved (as :meth:`set_frame` shows them) and keyed; the handles' target keys
        are then removed (the chains are plain keys now, so every frame shows its key whichever way the
        timeline moves).  One undo step; returns the bones keyed."""
        s = self.doc.start if start is None else int(start)
        e = self.doc.end if end is None else int(end)
        if not 0 <= s <= e:
            raise InvalidInputError(f"bake range must be 0 <= start <= end, got [{start}, {end}]")
        driven = self._driven()
        if not driven:
            raise InvalidInputError("no IK handle has keyed targets: key a handle (Set key on its bone) first")
        bones = sorted({c for b in driven for c in self.ik_chain(b)})
        frames = np.arange(s, e + 1)
        pose, trans = self.pose_at(frames, ik=True)
        self._edit()
        for b in bones:
            rows = np.concatenate([pose[:, b], trans[:, b]], axis=1)
            tr = self.doc.keys.get(b)
            self.doc.keys[b] = Track.of(frames, rows) if tr is None else tr.with_keys(frames, rows)
            if self.kind(b) == "bspline" or self.kind(b) == "eased":
                self.doc.kinds[b] = "linear"  # one key per frame: the curve through them is the bake
        for b in driven:
            self.doc.handle_keys.pop(b, None)
        self.set_frame(self.frame)
        return bones


def _linear(tr: Track, frame: Any) -> Array:
    """Linear interpolation of a track at ``frame`` (holding the end keys): (W,) or (F, W)."""
    f = tr.frames.astype(float)
    x = np.asarray(frame, dtype=float)
    return np.stack([np.interp(x, f, tr.values[:, c]) for c in range(tr.width)], axis=-1)


# keep PROPERTIES importable from here for older code
_ = PROPERTIES
