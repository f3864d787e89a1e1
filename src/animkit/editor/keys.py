"""Keys: per-bone keys interpolated by each bone's spline kind, keyed scene properties and IK targets, and the
timeline that samples them (:meth:`Keys.set_frame`)."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import InvalidInputError
from .posing import Posing

__all__ = ["Keys"]

Array = NDArray[np.float64]

_DEFAULT_KIND = "catmull-rom"


class Keys(Posing):
    """Keys of bones, properties and IK targets; moving the timeline samples them."""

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

