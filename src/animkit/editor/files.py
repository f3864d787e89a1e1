"""Files: opening glTF / BVH / JSON rigs and clip JSON, the session record, the keys as a
:class:`animkit.animation.Clip`, saving the ``.glb`` + ``.clip.json`` pair atomically (with the hash that ties
them), the animated camera and an off-screen preview.

Opening a file (``docs/editor.md``, "Opening files"): the first skin's skeleton; every mesh primitive bound to that
skin, in its rest pose as the glTF bake computes it (:func:`animkit.io.gltf.deformed_vertices`: the file's inverse
bind matrices, morph defaults), concatenated into one mesh; the file's frame rate (BVH: its frame time; glTF: the
rate on whose frame grid every key time lies) and range; the keys of its first (or the named) animation at their
own frames, as joint angles continuous from key to key (:func:`animkit.rig.joint_angles_from_local` through the
binding).

The session record (:meth:`Files.session`, key ``"animkit_editor"`` of the clip JSON and of the glb's root
``extras``) holds everything :class:`~animkit.editor.EditorState` edits -- the rig (kinds, axes, limits), keys with
kinds, tangents and easings, properties and their keys, IK handles (chain, pole) and their keys, the skin weights,
the pose, the timeline -- so that reopening either file of a saved pair gives the same document.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Self

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import AnimkitWarning, InvalidInputError
from .document import PROPERTIES, Handle, Track, _frozen, default_document
from .keys import DEFAULT_EASING, MIN_KEYS, _linear
from .painting import Painting

__all__ = ["SESSION_KEY", "SESSION_VERSION", "EditorPairWarning", "Files", "check_saved_pair", "infer_fps"]

Array = NDArray[np.float64]

_PAIR_KEY = "editor_pair"  # top-level key of a saved clip JSON: {"glb": name, "sha256": hex digest of that .glb}
SESSION_KEY = "animkit_editor"  # the session record: a top-level key of the clip JSON, and of the glb's root extras
SESSION_VERSION = 1
_RATES = (24.0, 25.0, 30.0, 60.0, 50.0, 48.0, 120.0, 100.0, 240.0, 12.0, 15.0)


def infer_fps(times: ArrayLike, *, tol: float = 1e-2) -> float | None:
    """The frame rate of key times (seconds): the first common rate (24, 25, 30, 60, 50, 48, 120, ...) on whose
    grid every time lies within ``tol`` frames (float32 key times jitter by a few thousandths of a frame), else
    the rate of evenly spaced keys, ``(n - 1) / (t_last - t_first)``, when every time lies on its grid
    (BrainStem's 1309 keys are 1/37.5 s apart); None for fewer than two distinct times or when none fits."""
    t = np.unique(np.asarray(times, dtype=float).reshape(-1))
    if t.size < 2:
        return None

    def fits(fps: float) -> bool:
        x = t * fps
        return bool(np.max(np.abs(x - np.rint(x))) <= tol)

    for fps in _RATES:
        if fits(fps):
            return fps
    own = round((t.size - 1) / float(t[-1] - t[0]), 3)
    return own if 0 < own <= 1000 and fits(own) else None


def _num(a: Any) -> Any:
    """An array as JSON lists, +-inf as the strings "inf" / "-inf" (JSON has no infinity)."""
    x = np.asarray(a, dtype=float)
    if np.isfinite(x).all():
        return x.tolist()
    return np.where(np.isfinite(x), x, np.where(x > 0, "inf", "-inf")).astype(object).tolist()


def _arr(v: Any, what: str, dtype: Any = float) -> Any:
    try:
        return np.asarray(v if dtype is not float else np.asarray(v, dtype=object), dtype=dtype)
    except (TypeError, ValueError) as err:
        raise InvalidInputError(f"session field {what} is not an array of numbers: {err}") from err


def _rig_json(sk: Any) -> dict[str, Any]:
    """Every field of a Skeleton (exact float64, limits with infinities)."""
    return {"names": list(sk.names), "parents": [int(p) for p in sk.parents], "offsets": _num(sk.offsets),
            "extents": _num(sk.extents), "axes": _num(sk.axes), "rest_rotations": _num(sk.rest_rotations),
            "joint_kinds": list(sk.joint_kinds), "euler_orders": list(sk.euler_orders),
            "joint_axis": _num(sk.joint_axis), "lower": _num(sk.lower), "upper": _num(sk.upper),
            "radii": _num(sk.radii), "dof_mask": np.asarray(sk.dof_mask, dtype=bool).tolist(),
            "rolls": _num(sk.rolls)}


def _rig_from_json(d: Any) -> Any:
    from ..rig import Skeleton

    if not isinstance(d, dict) or not isinstance(d.get("names"), list):
        raise InvalidInputError("session field rig must be an object with the skeleton's fields")
    try:
        return Skeleton.from_arrays(
            d["names"], d["parents"], _arr(d["offsets"], "rig.offsets"), _arr(d["extents"], "rig.extents"),
            axes=_arr(d["axes"], "rig.axes"), rest_rotations=_arr(d["rest_rotations"], "rig.rest_rotations"),
            joint_kinds=d["joint_kinds"], euler_orders=d["euler_orders"],
            joint_axis=_arr(d["joint_axis"], "rig.joint_axis"), lower=_arr(d["lower"], "rig.lower"),
            upper=_arr(d["upper"], "rig.upper"), radii=_arr(d["radii"], "rig.radii"),
            dof_mask=np.asarray(d["dof_mask"], dtype=bool), rolls=_arr(d["rolls"], "rig.rolls"))
    except KeyError as err:
        raise InvalidInputError(f"session field rig misses {err}") from err


def _track_json(tr: Track) -> dict[str, Any]:
    out: dict[str, Any] = {"frames": tr.frames.tolist(), "values": tr.values.tolist()}
    if tr.in_tangents is not None and tr.out_tangents is not None:
        out["in_tangents"] = tr.in_tangents.tolist()
        out["out_tangents"] = tr.out_tangents.tolist()
    if tr.easing is not None:
        out["easing"] = list(tr.easing)
    return out


def _track_from_json(d: Any, what: str) -> Track:
    if not isinstance(d, dict):
        raise InvalidInputError(f"session field {what} must be an object with frames and values")
    try:
        return Track.of(d["frames"], d["values"], d.get("in_tangents"), d.get("out_tangents"), d.get("easing"))
    except KeyError as err:
        raise InvalidInputError(f"session field {what} misses {err}") from err
    except InvalidInputError as err:
        raise InvalidInputError(f"session field {what}: {err}") from err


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
    def from_file(cls, path: str | os.PathLike[str], *, fps: float | None = None, start: int | None = None,
                  end: int | None = None, animation: int | str | None = None, **options: Any) -> Self:
        """Open a glTF / BVH / JSON-rig file (:func:`animkit.io.load`) or a clip JSON (``*.clip.json``).

        A file the editor saved (its session record in the glb's extras or the clip JSON, see :meth:`session`)
        reopens to the same document; a clip JSON of a pair takes the mesh from its ``.glb``, one without a pair
        (or of animkit 0.1) keys the built-in humanoid.  Any other file opens as the module docstring says.
        ``fps`` / ``start`` / ``end`` override the file's rate and range; ``animation``: which glTF animation
        (index or name; default the first).
        """
        import warnings

        p = Path(path)
        mixed = check_saved_pair(p)
        if mixed is not None:
            warnings.warn(f"{mixed}; opening {p} as it is", EditorPairWarning, stacklevel=2)
        if p.name.endswith(".clip.json"):
            st = cls._from_clip_file(p, **options)
        elif p.suffix.lower() in (".glb", ".gltf"):
            st = cls._from_gltf(p, animation, fps, **options)
        else:
            st = cls._from_scene(p, fps, **options)
        if fps is not None:
            st.doc.fps = st._check_fps(fps)
            st._channels.clear()
        if start is not None or end is not None:
            s, e = st.doc.start if start is None else int(start), st.doc.end if end is None else int(end)
            st._check_range(s, e)
            st.doc.start, st.doc.end = s, e
        st.frame = int(np.clip(st.frame, st.doc.start, st.doc.end))
        st.set_frame(st.frame)
        st.source = p
        st._undo.clear()
        st._redo.clear()
        st._saved_revision = st._revision
        return st

    @classmethod
    def _from_clip_file(cls, p: Path, **options: Any) -> Self:
        import json

        from ..animation import load_clip

        clip = load_clip(p)
        try:
            raw = json.loads(p.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            raw = {}
        session = raw.get(SESSION_KEY) if isinstance(raw, dict) else None
        pair = raw.get(_PAIR_KEY) if isinstance(raw, dict) else None
        glb = None
        if isinstance(pair, dict) and isinstance(pair.get("glb"), str) and Path(pair["glb"]).name == pair["glb"]:
            glb = p.with_name(pair["glb"])
        if session is not None and glb is not None and glb.is_file():
            st = cls._from_gltf(glb, None, None, session=session, **options)
            return st
        st = cls.from_default(**options)
        if session is not None:
            st._apply_session(session, p)
        else:
            st._import_clip(clip, adopt_rate=False)
        return st

    @classmethod
    def _from_scene(cls, p: Path, fps: float | None, **options: Any) -> Self:
        from ..io import load

        scene = load(p)
        st = cls(scene.skeleton, name=p.stem, **options)
        if scene.clips:
            rate = fps
            if rate is None and scene.motion is not None:
                rate = float(scene.motion.fps)
                if abs(rate - round(rate)) < 1e-3 * rate:
                    rate = float(round(rate))
            if rate is not None:
                st.doc.fps = st._check_fps(rate)
            st._import_clip(scene.clips[0], adopt_rate=fps is None and scene.motion is None)
        return st

    @classmethod
    def _from_gltf(cls, p: Path, animation: int | str | None, fps: float | None, *, session: Any = None,
                   **options: Any) -> Self:
        import dataclasses

        from ..io import load
        from ..io.gltf import deformed_vertices
        from ..rig import frame_count
        from ..skinning import SkinWeights

        scene = load(p)
        doc = scene.extras["document"]
        if session is None:
            session = ((doc.json or {}).get("extras") or {}).get(SESSION_KEY)
        sk = scene.skeleton
        order = np.asarray(scene.extras["skeleton_joint_order"][0])
        bone_of_joint = np.empty(order.size, dtype=np.int64)
        bone_of_joint[order] = np.arange(order.size)
        meshes = [m for m in scene.meshes if m.skin == 0 and m.weights is not None and m.joints is not None]
        if not meshes:
            st = cls(sk, name=p.stem, **options)
        else:
            skin = doc.skins[0]
            rest = deformed_vertices(dataclasses.replace(doc, animations=()), None, [0.0])
            # the rest skin matrices world_rest(joint) @ IBM, per bone
            corr = (doc.world_matrices()[skin.joints] @ skin.inverse_bind_matrices)[order]
            # equal up to the float32 noise of the file's matrices: one bind-shape matrix for every joint
            uniform = bool(np.allclose(corr, corr[0], rtol=0, atol=1e-4 * max(1.0, float(np.abs(corr).max()))))
            pos, tri, idx, wts = [], [], [], []
            n = 0
            k = max(m.joints.shape[1] for m in meshes if m.joints is not None)
            for m in meshes:
                assert m.joints is not None and m.weights is not None
                v = rest[f"vertices_n{m.node}_p{m.primitive}"][0] if uniform else m.positions
                pos.append(v)
                t = m.triangles if m.triangles is not None else np.zeros((0, 3), np.int64)
                tri.append(np.asarray(t, dtype=np.int64) + n)
                n += v.shape[0]
                j = np.zeros((v.shape[0], k), np.int64)
                w = np.zeros((v.shape[0], k))
                j[:, : m.joints.shape[1]] = bone_of_joint[m.joints]
                w[:, : m.weights.shape[1]] = m.weights
                idx.append(j)
                wts.append(w)
            weights = SkinWeights(np.concatenate(idx).astype(np.int32), np.concatenate(wts), sk.n_bones).normalized()
            st = cls(sk, np.concatenate(pos), np.concatenate(tri), weights, name=p.stem, **options)
            if not uniform:
                st.model.bind_correction = _frozen(corr)
        if session is not None:
            st._apply_session(session, p)
            return st
        a = doc.animation_index(animation)
        if a is not None:
            clip = scene.clips[a]
            rate = fps
            if rate is None:
                times = np.concatenate([np.asarray(ch.times, dtype=float) for ch in clip.channels] or [np.zeros(1)])
                rate = infer_fps(times)
                if rate is None:
                    rate = 30.0
                    st.notices.append(f"{p.name}: key times are on no common frame grid; rounded to 30 fps frames")
            st.doc.fps = st._check_fps(rate)
            st._import_clip(clip, adopt_rate=False)
            st.doc.start, st.doc.end = 0, max(1, frame_count(float(clip.duration), st.doc.fps) - 1)
        return st

    # ------------------------------------------------------------------ the session record
    def session(self) -> dict[str, Any]:
        """Everything the editor edits, as JSON-ready data (exact: float64 as JSON numbers, infinities as
        strings).  Saved in the clip JSON and in the glb's extras under :data:`SESSION_KEY`; see
        ``docs/editor.md`` for the fields."""
        sk = self.skeleton
        names = sk.names
        w = self.doc.weights
        return {
            "version": SESSION_VERSION,
            "name": self.model.name,
            "rig": _rig_json(sk),
            "fps": self.doc.fps, "start": self.doc.start, "end": self.doc.end,
            "frame": self.frame, "selected": names[self.selected],
            "pose": self.doc.pose.tolist(), "translations": self.doc.translations.tolist(),
            "kinds": {names[b]: k for b, k in sorted(self.doc.kinds.items())},
            "keys": [{"bone": names[b], **_track_json(tr)} for b, tr in sorted(self.doc.keys.items())],
            "properties": {k: v.tolist() for k, v in sorted(self.doc.props.items())},
            "property_keys": [{"path": k, **_track_json(tr)} for k, tr in sorted(self.doc.prop_keys.items())],
            "handles": [{"bone": names[b], "target": h.target.tolist(), "chain": h.chain,
                         "pole": None if h.pole is None else h.pole.tolist()}
                        for b, h in sorted(self.doc.handles.items())],
            "handle_keys": [{"bone": names[b], **_track_json(tr)} for b, tr in sorted(self.doc.handle_keys.items())],
            "weights": None if w is None else {"indices": np.asarray(w.indices).tolist(),
                                               "weights": np.asarray(w.weights, dtype=float).tolist()},
        }

    def _apply_session(self, d: Any, source: Path | None = None) -> None:
        """Replace the document by a :meth:`session` record (the rig must have this model's bones)."""
        from ..skinning import SkinWeights

        where = f"{source}: " if source is not None else ""
        try:
            if not isinstance(d, dict):
                raise InvalidInputError("the session record must be an object")
            ver = d.get("version")
            if not isinstance(ver, int) or ver > SESSION_VERSION:
                raise InvalidInputError(f"session version {ver!r} is not one this animkit reads "
                                        f"(<= {SESSION_VERSION})")
            sk = _rig_from_json(d["rig"])
            if tuple(sk.names) != tuple(self.skeleton.names):
                raise InvalidInputError(f"the session's rig has bones {list(sk.names)[:5]}..., the file "
                                        f"{list(self.skeleton.names)[:5]}...")
            j = sk.n_bones
            self.model.skeleton = sk
            self._ik_rig = None
            self.doc.fps = self._check_fps(d["fps"])
            self._check_range(d["start"], d["end"])
            self.doc.start, self.doc.end = int(d["start"]), int(d["end"])
            pose = np.asarray(d["pose"], dtype=float).reshape(j, 3)
            trans = np.asarray(d["translations"], dtype=float).reshape(j, 3)
            self.doc.pose, self.doc.translations = sk.clamp_pose(pose), trans
            self.doc.kinds = {sk.index(n): str(k) for n, k in dict(d.get("kinds", {})).items()}
            self.doc.keys = {sk.index(e["bone"]): _track_from_json(e, f"keys[{i}]")
                             for i, e in enumerate(d.get("keys", []))}
            for i, e in enumerate(d.get("keys", [])):
                if _track_from_json(e, f"keys[{i}]").width != 6:
                    raise InvalidInputError(f"session keys[{i}] must hold 6 values per key")
            props = {k: np.asarray(v, dtype=float).reshape(-1) for k, v in dict(d.get("properties", {})).items()}
            for k, v in props.items():
                if k not in PROPERTIES or v.size != len(PROPERTIES[k]):
                    raise InvalidInputError(f"session property {k!r} is not one of {sorted(PROPERTIES)}")
                self.doc.props[k] = v
            self.doc.prop_keys = {e["path"]: _track_from_json(e, f"property_keys[{i}]")
                                  for i, e in enumerate(d.get("property_keys", []))}
            self.doc.handles = {}
            for e in d.get("handles", []):
                b = sk.index(e["bone"])
                pole = e.get("pole")
                self.doc.handles[b] = Handle(_frozen(self._point(e["target"], "handle target")),
                                             self._check_chain(b, e.get("chain", 3)),
                                             None if pole is None else _frozen(self._point(pole, "pole")))
            self.doc.handle_keys = {sk.index(e["bone"]): _track_from_json(e, f"handle_keys[{i}]")
                                    for i, e in enumerate(d.get("handle_keys", []))}
            w = d.get("weights")
            if w is not None and self.model.positions is not None:
                sw = SkinWeights(np.asarray(w["indices"], dtype=np.int32), np.asarray(w["weights"], dtype=float), j)
                if sw.n_vertices != self.model.positions.shape[0]:
                    raise InvalidInputError(f"session weights are for {sw.n_vertices} vertices, the mesh has "
                                            f"{self.model.positions.shape[0]}")
                self.doc.weights = sw
            self.model.name = str(d.get("name", self.model.name))
            self.selected = sk.index(d.get("selected", sk.names[0]))
            self.frame = int(np.clip(int(d.get("frame", self.doc.start)), self.doc.start, self.doc.end))
        except (KeyError, TypeError, ValueError) as err:
            if isinstance(err, InvalidInputError):
                raise InvalidInputError(f"{where}{err}") from err
            raise InvalidInputError(f"{where}the editor session record is malformed: {err!r}") from err
        self._channels.clear()
        self._revision += 1

    # ------------------------------------------------------------------ clips
    def to_clip(self, *, scene: bool = True) -> Any:
        """The keys as an :class:`animkit.animation.Clip` (seconds), through the binding's grammar
        (:func:`animkit.animation.bone_channels`): each bone's channels take its spline kind with what the kind
        needs (tangents in value units per second, Bezier controls, easings).

        With ``scene=True`` the clip also holds the keyed properties (``lights/key/intensity``, ...) and the keyed IK
        targets (``handles/<bone>/target``), interpolated linearly.
        """
        from ..animation import Channel, Clip, bone_channels, channel_path

        sk = self.skeleton
        fps = self.doc.fps
        chans = []
        for b in sorted(self.doc.keys):
            tr = self.doc.keys[b]
            t = tr.frames / fps
            kind = self.kind(b)
            if tr.n_keys < max(2, MIN_KEYS.get(kind, 1)):
                kind = "linear"  # one key holds whatever the kind (and needs no tangents or controls)
            scalar = sk.joint_kinds[b] in ("hinge", "piston")
            for part, cols in (("pose", slice(0, 3)), ("translation", slice(3, 6))):
                if part == "translation" and not self._has_translation(b, tr):
                    continue
                opts = self._channel_options(b, tr, kind, cols, scalar and part == "pose")
                vals = tr.values[:, cols]
                chans += (bone_channels(sk, b, t, vals, None, kind=kind, **opts) if part == "pose"
                          else bone_channels(sk, b, t, None, vals, kind=kind, **opts))
        if scene:
            for path, tr in sorted(self.doc.prop_keys.items()):
                vals = tr.values if tr.width > 1 else tr.values[:, 0]
                chans.append(Channel(path, tr.frames / fps, vals, "linear", value_type="float"))
            for b, tr in sorted(self.doc.handle_keys.items()):
                chans.append(Channel(channel_path("handles", sk.names[b], "target"), tr.frames / fps, tr.values,
                                     "linear", value_type="float"))
        duration = self.doc.end / fps
        return Clip(self.model.name, duration, chans)

    def _has_translation(self, b: int, tr: Track) -> bool:
        """Whether a bone's translation row is animated: a free joint, a root, or keys that move it."""
        sk = self.skeleton
        return sk.joint_kinds[b] == "free" or int(sk.parents[b]) < 0 or bool(np.any(tr.values[:, 3:] != 0))

    def _channel_options(self, b: int, tr: Track, kind: str, cols: slice, scalar: bool) -> dict[str, Any]:
        """Spline options of one part (pose / translation columns) of a bone's keys, in clip units (seconds)."""
        fps = self.doc.fps

        def part(a: Array) -> Array:
            x = a[..., cols]
            return x[..., 0] if scalar else x

        if kind == "hermite" and tr.in_tangents is not None and tr.out_tangents is not None:
            return {"tangents": part(tr.out_tangents) * fps, "in_tangents": part(tr.in_tangents) * fps}
        if kind == "bezier" and tr.in_tangents is not None and tr.out_tangents is not None:
            span = np.diff(tr.frames).astype(float)[:, None] / 3.0
            c = np.stack([tr.values[:-1] + tr.out_tangents[:-1] * span, tr.values[1:] - tr.in_tangents[1:] * span],
                         axis=1)
            return {"controls": part(c)}
        if kind == "eased" and tr.easing is not None:
            return {"easing": list(tr.easing[:-1]) if tr.n_keys > 1 else DEFAULT_EASING}
        return {}

    def _import_clip(self, clip: Any, *, replace: bool = True, adopt_rate: bool = False) -> None:
        """Keys from a clip, through the binding (:func:`animkit.animation.bind`, bones of other skeletons
        skipped): every bone is keyed at the frames of its channels' own keys (times at this document's fps,
        rounded; ``adopt_rate``: first take the rate the key times lie on, :func:`infer_fps`), with its pose rows
        and translation rows sampled there by the binding (quaternion rotations become joint angles continuous
        from key to key, clamped into the limits); scene properties and IK handle targets are keyed too.  A
        channel's kind becomes the bone's (quaternion kinds: ``slerp`` -> ``linear``, ``squad`` ->
        ``catmull-rom``; a cubic-spline channel gives ``hermite`` with the curve's one-sided slopes as
        tangents)."""
        from ..animation import bind
        from ..rig import frame_count
        from ..splines import KINDS

        sk = self.skeleton
        binding = bind(clip, sk, strict=False)
        rows = binding.key_rows()
        if adopt_rate:
            every = [np.asarray(kr.times) for kr in rows] + [np.asarray(clip[pth].times) for pth in binding.unbound]
            rate = infer_fps(np.concatenate(every)) if every else None
            if rate is not None:
                self.doc.fps = rate
        fps = self.doc.fps

        # the one sampling rule (frame_times): the clip's end key is its last frame at this rate, not rounded
        # onto the frame before (a 0.7083 s clip at 30 fps ends on frame 22)
        duration = float(clip.duration)
        # (counted, not built: a clip keyed at 333,333 s must be refused by the timeline cap, not by 80 MB of times)
        end_frame = frame_count(duration, fps) - 1

        def frames_of(times: Any) -> NDArray[np.int64]:
            t = np.asarray(times, dtype=float)
            f = np.rint(t * fps).astype(np.int64)
            return np.where(np.abs(t - duration) <= 1e-9 * max(1.0, duration), end_frame, f).astype(np.int64)

        prop_keys: dict[str, Track] = {}
        handle_keys: dict[int, Track] = {}
        for path in binding.unbound:
            ch = clip[path]
            vals = np.asarray(ch.values, dtype=float).reshape(ch.n_keys, -1)
            if path in PROPERTIES and vals.shape[1] == len(PROPERTIES[path]):
                prop_keys[path] = _track_at_frames(frames_of(ch.times), vals)
        for b, path in binding.handles.items():
            ch = clip[path]
            handle_keys[b] = _track_at_frames(frames_of(ch.times), np.asarray(ch.values, dtype=float))
        bone_frames: dict[int, set[int]] = {}
        kinds: dict[int, str] = {}
        time_of: dict[int, float] = {}  # each key frame's own time in the file (sampled there, exactly)
        for kr in rows:
            fr = frames_of(kr.times)
            bone_frames.setdefault(kr.joint, set()).update(fr.tolist())
            for f, t in zip(fr.tolist(), np.asarray(kr.times, dtype=float).tolist()):
                time_of.setdefault(f, t)
            k = {"slerp": "linear", "squad": "catmull-rom"}.get(kr.kind, kr.kind)
            if k in KINDS and k not in ("bezier", "eased"):
                kinds[kr.joint] = k
        keys: dict[int, Track] = {}
        if bone_frames:
            all_frames = np.array(sorted(set().union(*bone_frames.values())), dtype=np.int64)
            rot, trans = binding.sample(np.array([time_of[int(f)] for f in all_frames]))
            rot = sk.clamp_pose(rot)
            for b, fs in bone_frames.items():
                sel = np.searchsorted(all_frames, np.array(sorted(fs), dtype=np.int64))
                vals = np.concatenate([rot[sel, b], trans[sel, b]], axis=1)
                tr = Track.of(all_frames[sel], vals)
                if kinds.get(b) == "hermite":
                    h = 1e-4
                    tt = np.array([time_of[int(f)] for f in all_frames[sel]])
                    before = np.concatenate([*(x[:, b] for x in binding.sample(tt - h))], axis=-1)
                    after = np.concatenate([*(x[:, b] for x in binding.sample(tt + h))], axis=-1)
                    tr = tr.with_tangents((vals - before) / h / fps, (after - vals) / h / fps)
                if MIN_KEYS.get(kinds.get(b, ""), 1) > tr.n_keys:
                    kinds[b] = "linear"
                keys[b] = tr
        every_tr = [*keys.values(), *prop_keys.values(), *handle_keys.values()]
        last = max((int(t.frames[-1]) for t in every_tr), default=0)
        if last > self._max_frame():  # refused before the document changes
            raise InvalidInputError(
                f"clip {getattr(clip, 'name', '')!r} has keys up to {last / fps:g} s (frame {last:,} at {fps:g} "
                f"fps); the editor's timeline holds at most frame {self._max_frame():,} for {self.n_bones} bones")
        if replace:
            self._edit()
            self.doc.keys = keys
            self.doc.kinds.update(kinds)
            self.doc.prop_keys = prop_keys
            self.doc.handle_keys = handle_keys
            for b, hk in handle_keys.items():  # keyed IK targets come back as handles
                old = self.doc.handles.get(b)
                self.doc.handles[b] = Handle(_frozen(hk.values[0]), old.chain if old else 3,
                                             old.pole if old else None)
        self._channels.clear()
        if every_tr and last > self.doc.end:
            self.doc.end = last
        self.set_frame(self.frame)

    def load_clip(self, path: str | os.PathLike[str]) -> None:
        """Replace the keys by those of a clip JSON file (:func:`animkit.animation.load_clip`; a clip with a
        session record of this rig restores the whole session); one undo step."""
        import json

        from ..animation import load_clip

        clip = load_clip(path)
        try:
            raw = json.loads(Path(path).read_text(encoding="utf-8"))
        except (OSError, ValueError):
            raw = {}
        session = raw.get(SESSION_KEY) if isinstance(raw, dict) else None
        if session is not None:
            self._edit()
            self._apply_session(session, Path(path))
            self.set_frame(self.frame)
        else:
            self._import_clip(clip)

    def save_clip(self, path: str | os.PathLike[str]) -> Path:
        """Write the keys as clip JSON with the session record, atomically; returns the path."""
        import json

        from .._fileio import atomic_write

        text = json.dumps(self._clip_document(), indent=1, allow_nan=False)
        with atomic_write(path, "w", encoding="utf-8") as fh:
            fh.write(text + "\n")
        return Path(path)

    def _clip_document(self) -> dict[str, Any]:
        doc: dict[str, Any] = self.to_clip().to_dict()
        doc[SESSION_KEY] = self.session()
        return doc

    def glb_clip(self) -> Any:
        """The clip the ``.glb`` carries: the bone keys as :meth:`to_clip` makes them, except for the bones IK
        handles with keyed targets drive: those are sampled on every frame of the range with the IK solved (what
        the editor shows), so that other programs play the IK motion."""
        from ..animation import Clip, bone_channels
        from ..animation.paths import parse_path

        clip = self.to_clip(scene=False)
        driven = self._driven()
        if not driven:
            return clip
        bones = sorted({c for b in driven for c in self.ik_chain(b)})
        frames = np.arange(self.doc.start, self.doc.end + 1, dtype=float)
        pose, _ = self.pose_at(frames, ik=True)
        sk = self.skeleton
        redone = {sk.names[b] for b in bones}

        def kept(path: str) -> bool:
            cp = parse_path(path)
            return not (cp.family == "bones" and cp.name in redone and cp.prop != "translation")

        chans = [c for c in clip.channels if kept(c.path)]
        for b in bones:
            chans += bone_channels(sk, b, frames / self.doc.fps, pose[:, b], None, kind="linear")
        return Clip(clip.name, clip.duration, chans)

    def save_glb(self, path: str | os.PathLike[str]) -> Path:
        """Write rig + skinned mesh + :meth:`glb_clip` as ``.glb`` (:func:`animkit.io.gltf.export_glb`,
        atomic), the session record in the root ``extras``."""
        from ..io.gltf import export_glb
        from ..skinning import vertex_normals

        meshes = []
        if self.model.positions is not None and self.model.triangles is not None:
            pos = self.model.positions
            if self.model.bind_correction is not None:  # the glb's bind pose is the rig's rest: bake the rest
                rest = self.skinned_vertices(self.skeleton.zero_pose(), np.zeros((self.n_bones, 3)))
                assert rest is not None
                pos = rest
                self.notices.append("the file's bind pose differs from its rest pose; the .glb is bound at rest")
            meshes.append({"name": self.model.name, "positions": pos,
                           "normals": vertex_normals(pos, self.model.triangles),
                           "triangles": self.model.triangles, "weights": self.doc.weights})
        clip = self.glb_clip()
        export_glb(path, self.skeleton, meshes, [clip] if len(clip) else [], fps=self.doc.fps,
                   extras={SESSION_KEY: self.session()})
        return Path(path)

    def save(self, path: str | os.PathLike[str]) -> list[Path]:
        """Save ``path`` (``.glb``) and the clip beside it (``<stem>.clip.json``) as one pair; returns both paths.

        Both files are written in full to temporary files first, then renamed into place, the clip last; the clip
        records the SHA-256 of the ``.glb`` (key ``editor_pair``), so a reader can tell a pair that a kill between
        the two renames left mixed (:func:`check_saved_pair`; :meth:`from_file` warns).  On any error nothing is
        renamed (or only the ``.glb``), the error propagates and the document stays :attr:`dirty`.  Both files
        hold the session record.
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
            doc = self._clip_document()
            doc[_PAIR_KEY] = {"glb": p.name, "sha256": hashlib.sha256(tmp_glb.read_bytes()).hexdigest()}
            text = json.dumps(doc, indent=1, allow_nan=False)
            with atomic_write(tmp_clip, "w", encoding="utf-8") as fh:
                fh.write(text + "\n")
        self._saved_revision = self._revision
        return [p, clip_path]

    # ------------------------------------------------------------------ the animated camera, preview
    def camera_at(self, frame: float | None = None, *, aspect: float = 4 / 3, refit: bool = True) -> Any:
        """The animated camera ``cameras/main`` at ``frame`` (default: current): a 3/4 view fitted to the whole
        motion (:func:`animkit.render.fit_camera`), its field of view divided by the keyed zoom.  Separate from
        the editing view (the browser's camera); the preview renders through it.

        ``refit=False`` frames the motion as it was last fitted when edits were made since (no resampling of the
        range: what the editor uses during a drag; :meth:`motion_stale` says whether a refit is due)."""
        from ..render import fit_camera

        f = self.frame if frame is None else float(frame)
        zoom = float(self._prop_at("cameras/main/zoom", f)[0])
        fov = float(2 * np.arctan(np.tan(np.radians(17.5)) / max(zoom, 1e-3)))
        return fit_camera(self._motion_points(refit=refit), aspect=aspect, fov_y=fov)

    def motion_stale(self) -> bool:
        """True when the motion the animated camera frames predates the last edit (see :meth:`camera_at`)."""
        cached = getattr(self, "_motion_cache", None)
        return cached is None or cached[0] != self._motion_key()

    def _motion_key(self) -> tuple[int, int, int]:
        return (self._revision, self.doc.start, self.doc.end)

    def _prop_at(self, path: str, frame: float) -> Array:
        tr = self.doc.prop_keys.get(path)
        return self.doc.props[path].copy() if tr is None else _linear(tr, frame)

    def _motion_points(self, *, refit: bool = True) -> Array:
        """Joint and tip positions over the range (at most 60 frames sampled): what the camera frames.  Cached
        until the next edit (every edit, undo and redo bumps the revision; moving the timeline is not one), or
        kept after edits with ``refit=False``."""
        key = self._motion_key()
        cached = getattr(self, "_motion_cache", None)
        if cached is not None and (cached[0] == key or not refit):
            return np.asarray(cached[1])
        n = self.doc.end - self.doc.start + 1
        fr = np.linspace(self.doc.start, self.doc.end, min(n, 60))
        pose, trans = self.pose_at(fr)
        fk = self.fk(pose, trans)
        pts = np.concatenate([np.asarray(fk.positions), np.asarray(fk.tips)], axis=1).reshape(-1, 3)
        self._motion_cache = (key, _frozen(pts))
        return np.asarray(pts)

    def render_preview(self, path: str | os.PathLike[str], *, size: tuple[int, int] = (320, 240),
                       frames: ArrayLike | None = None, backend: str = "auto") -> list[Path]:
        """Render the animation off-screen (:func:`animkit.render.render_frames`) through the animated camera
        and write it, atomically.

        ``path``: ``.gif`` / ``.mp4`` (every frame of the range, or ``frames``) or ``.png`` (the current frame
        unless ``frames`` is given).  The mesh takes the keyed skin colour and the light its keyed intensity per
        frame; the camera is :meth:`camera_at` (fitted to the mesh over the motion; the zoom of the first
        frame).  IK handles with keyed targets are solved per frame.  Returns the files written.  Needs the
        ``viz`` extra for the image writers.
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

        p = Path(path)
        if frames is None:
            fr = (np.array([self.frame], dtype=float) if p.suffix.lower() in (".png", ".jpg", ".jpeg")
                  else np.arange(self.doc.start, self.doc.end + 1, dtype=float))
        else:
            fr = np.atleast_1d(np.asarray(frames, dtype=float))
        pose, trans = self.pose_at(fr, ik=True)
        fk = self.fk(pose, trans)
        props = {k: np.stack([self._prop_at(k, f) for f in fr]) for k in PROPERTIES}
        meshes, lines = [], []
        if self.model.positions is not None and self.model.triangles is not None:
            v = self.skinned_vertices(pose, trans)
            assert v is not None
            colors = np.broadcast_to(props["materials/skin/color"][:, None, :], (fr.size, v.shape[1], 3))
            meshes.append(Mesh(v, self.model.triangles, np.clip(colors, 0.0, 1.0)))
            pts = v
        else:
            seg = skeleton_segments(np.asarray(fk.positions), self.skeleton.parents)
            lines.append(Lines(seg))
            pts = np.asarray(fk.positions)
        aspect = size[0] / size[1]
        zoom = float(props["cameras/main/zoom"][0, 0])
        cam = fit_camera(pts, aspect=aspect, fov_y=float(2 * np.arctan(np.tan(np.radians(17.5)) / max(zoom, 1e-3))))
        img = render_frames(meshes or None, lines or None, camera=cam, size=size, backend=backend,
                            light_intensity=props["lights/key/intensity"][:, 0])
        if p.suffix.lower() in (".png", ".jpg", ".jpeg") and img.shape[0] == 1:
            return [save_image(p, img[0])]
        return save_animation(p, img, fps=self.doc.fps)


def _track_at_frames(frames: NDArray[np.int64], values: Array) -> Track:
    """A track from keys whose times rounded onto the same frame: the last one wins."""
    vals = np.asarray(values, dtype=float).reshape(frames.size, -1)
    last = {int(f): i for i, f in enumerate(frames.tolist())}
    idx = np.array(sorted(last.values()))
    return Track.of(frames[idx], vals[idx])
