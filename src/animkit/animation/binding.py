"""The binding layer: channel paths resolved against a skeleton, clips to poses and poses to clips.

three.js's ``PropertyBinding`` is the model: it owns the track-name grammar and finds what a name points at,
so that nothing else parses a path.  Here:

* the grammar (:data:`PROPERTIES`, :func:`parse_path`, :func:`channel_path`, :func:`bone_path`, the escape rule)
  is :mod:`animkit.animation.paths`, re-exported;
* :func:`bind` resolves a clip's ``bones/...`` and ``handles/...`` channels against a :class:`~animkit.rig.Skeleton`
  (unknown bones, wrong value shapes, a property the joint kind cannot take and two channels driving one joint
  value are errors naming the path) and returns a :class:`ClipBinding`;
* a binding samples the clip into pose arrays (:meth:`ClipBinding.sample`, :func:`sample_pose`: rotations
  ``(..., J, 3)`` in each joint's Euler order and translations ``(..., J, 3)``, the inputs of
  :func:`animkit.rig.forward_kinematics`) or a :class:`~animkit.rig.motion.Motion` (:func:`motion_from_clip`), with
  one packed sample of the clip and array gathers (no loop over frames or channels);
* :func:`clip_from_poses`, :func:`clip_from_motion` and :func:`bone_channels` go the other way: one channel per
  joint value (``euler`` for ball / free joints, or ``rotation`` quaternions; ``angle`` for hinges, ``length``
  for pistons, ``translation`` rows), keyed at every frame or at chosen key times.

Bones without a channel take the rest value (0), or a given base pose's.  Quaternion channels become Euler angles
by :func:`animkit.rig.joint_angles_from_local` (continuous along the sampled times).  A ``bones/<b>/rotation``
channel may also hold its quaternion components as 4 floats on a float curve (glTF CUBICSPLINE rotations, e.g.
the Hermite rotations of :func:`animkit.cleanup.reduce_motion`): its samples are normalized.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._shapes import as_float_array
from ..errors import AnimkitWarning, InvalidInputError
from ..rig.angles import joint_angles_from_local, joint_rotations
from ..rig.motion import Motion
from ..rig.motion import frame_times as _frame_times
from ..rig.skeleton import Skeleton
from ..transforms.quaternion import matrix_from_quat, quat_from_matrix
from .channel import QUAT_KINDS, Channel
from .clip import Clip
from .paths import (
    FAMILIES,
    PROPERTIES,
    ChannelPath,
    PropertySpec,
    bone_path,
    channel_path,
    escape_name,
    legacy_name,
    parse_path,
    unescape_name,
    upgrade_channel,
)

__all__ = [
    "FAMILIES",
    "PROPERTIES",
    "BoundChannel",
    "ChannelPath",
    "ClipBinding",
    "KeyRows",
    "LegacyPathWarning",
    "PropertySpec",
    "bind",
    "bone_channels",
    "bone_path",
    "channel_path",
    "clip_from_motion",
    "clip_from_poses",
    "escape_name",
    "find_bone",
    "motion_from_clip",
    "parse_path",
    "sample_pose",
    "unescape_name",
    "upgrade_channel",
]

Array = NDArray[np.float64]

# bone properties that set the joint's pose row, and those that set its translation row
_POSE_PROPS = ("rotation", "euler", "angle", "length", "pose")
_TRANSLATION_PROPS = ("translation", "position")
_KINDS_OF = {"euler": ("ball", "free"), "angle": ("hinge",), "length": ("piston",),
             "rotation": ("ball", "free", "hinge")}
_PROP_OF_KIND = {"ball": "euler", "free": "euler", "hinge": "angle", "piston": "length"}


class LegacyPathWarning(AnimkitWarning):
    """A channel uses a path form of animkit 0.1 (a float ``bones/<b>/rotation``); it is read as ``pose``."""


class BoundChannel(NamedTuple):
    """One channel of a clip bound to a joint: its ``path``, position in ``clip.channels``, ``joint`` and
    property (``pose`` for a legacy float rotation)."""

    path: str
    position: int
    joint: int
    prop: str


class KeyRows(NamedTuple):
    """A bound channel's keys as pose-row or translation-row values (see :meth:`ClipBinding.key_rows`).

    ``part`` is ``"pose"`` (values are pose rows: the joint's FK values) or ``"translation"`` (Motion translation
    rows); ``values`` (n_keys, 3) at ``times`` (n_keys,); ``kind`` is the channel's interpolation, ``prop`` its
    property (``pose`` for a legacy float rotation).
    """

    joint: int
    part: str
    times: Array
    values: Array
    kind: str
    path: str
    prop: str


def find_bone(skeleton: Skeleton, name: str, path: str) -> int:
    """Index of the bone a path's (unescaped) ``name`` refers to.

    The exact name first; else an animkit 0.1 glTF-style name (whitespace and ``/`` written ``_``) when it
    matches exactly one bone.

    Raises
    ------
    InvalidInputError
        No such bone: the message names ``path`` and close bone names.
    """
    try:
        return skeleton.index(name)
    except InvalidInputError as err:
        alias = [j for j, n in enumerate(skeleton.names) if legacy_name(n) == name]
        if len(alias) == 1:
            return alias[0]
        raise InvalidInputError(f"channel {path!r} names no bone of the skeleton: {err}") from None


def _expect(spec: PropertySpec, ch: Channel) -> None:
    if not spec.accepts(ch.value_type, tuple(ch.value_shape)):
        raise InvalidInputError(
            f"channel {ch.path!r} must hold {spec.value_type} values of shape {spec.shape_text} ({spec.meaning}), "
            f"got {ch.value_type} values of shape {tuple(ch.value_shape)}")


@dataclass(frozen=True, eq=False)
class ClipBinding:
    """A clip's channels resolved against a skeleton (made by :func:`bind`).

    Attributes
    ----------
    clip : Clip
    skeleton : Skeleton
    channels : tuple of BoundChannel
        The ``bones/...`` channels that drive a joint value.
    handles : dict of int to str
        Bone index -> path of its ``handles/<bone>/target`` channel.
    unbound : tuple of str
        Paths of the other channels (scene properties, glTF nodes, bone scales, the caller's own paths).
    """

    clip: Clip
    skeleton: Skeleton
    channels: tuple[BoundChannel, ...]
    handles: dict[int, str]
    unbound: tuple[str, ...]

    # ------------------------------------------------------------------ what is driven
    @cached_property
    def posed(self) -> NDArray[np.bool_]:
        """(J,) bool: joints whose pose row comes from the clip."""
        out = np.zeros(self.skeleton.n_bones, dtype=bool)
        out[[b.joint for b in self.channels if b.prop in _POSE_PROPS]] = True
        return out

    @cached_property
    def translated(self) -> NDArray[np.bool_]:
        """(J,) bool: joints whose translation row comes from the clip."""
        out = np.zeros(self.skeleton.n_bones, dtype=bool)
        out[[b.joint for b in self.channels if b.prop in _TRANSLATION_PROPS]] = True
        return out

    @cached_property
    def _plan(self) -> dict[str, tuple[NDArray[np.int64], NDArray[np.int64]]]:
        """Per property: (joints (n,), packed columns (n, width)) gathered in one indexing each."""
        lay = self.clip.layout
        groups: dict[str, tuple[list[int], list[list[int]]]] = {}
        for b in self.channels:
            js, cs = groups.setdefault(b.prop, ([], []))
            js.append(b.joint)
            cs.append(list(range(lay.starts[b.position], lay.stops[b.position])))
        return {p: (np.asarray(js, dtype=np.int64), np.asarray(cs, dtype=np.int64).reshape(len(js), -1))
                for p, (js, cs) in groups.items()}

    # ------------------------------------------------------------------ clip -> poses
    def sample(self, times: ArrayLike, *, backend: str | None = None,
               base: tuple[ArrayLike, ArrayLike | None] | None = None) -> tuple[Array, Array]:
        """Pose arrays of the clip at ``times`` (shape ``S``, seconds).

        Parameters
        ----------
        times : array_like, shape S
        backend : str, optional
            The clip sampler's (see :meth:`animkit.animation.Clip.sample`).
        base : (rotations, translations), optional
            Pose rows and Motion translation rows, each broadcastable to ``S + (J, 3)`` (``translations`` may be
            None), that the joints without a channel keep (default 0, the rest pose): the clip played over a
            motion, e.g. a reduced clip over the take it came from.  Quaternion channels then start nearest
            ``rotations`` at the first time.

        Returns
        -------
        rotations : ndarray, shape S + (J, 3)
            Pose rows (radians; pistons: length) as :func:`animkit.rig.forward_kinematics` reads them: Euler
            angles in each joint's order, hinge angle / piston length in component 0; bones without a channel 0
            (or ``base``'s).  Quaternion channels are converted by :func:`animkit.rig.joint_angles_from_local`,
            continuous along the first axis of ``times`` (in the order given).
        translations : ndarray, shape S + (J, 3)
            Motion translation rows (added to the offsets); 0 (or ``base``'s) for joints without a translation
            channel.
        """
        t = as_float_array("times", times)
        S = t.shape
        packed = self.clip.sample_packed(t, **({} if backend is None else {"backend": backend}))
        flat = packed.reshape(-1, packed.shape[-1])
        N, J = flat.shape[0], self.skeleton.n_bones
        rot = np.zeros((N, J, 3))
        trans = np.zeros((N, J, 3))
        reference = None
        if base is not None:
            rows = [as_float_array(f"base {k}", v) for k, v in zip(("rotations", "translations"), base)
                    if v is not None]
            try:
                full = [np.broadcast_to(r, (*S, J, 3)) for r in rows]
            except ValueError:
                raise InvalidInputError(f"base arrays must broadcast to {(*S, J, 3)}, got "
                                        f"{[r.shape for r in rows]}") from None
            rot[:] = full[0].reshape(N, J, 3)
            if len(full) > 1:
                trans[:] = full[1].reshape(N, J, 3)
            reference = full[0][0] if S else full[0]  # what quaternion channels start nearest
        plan = self._plan
        for prop in ("euler", "pose"):
            if prop in plan:
                js, cs = plan[prop]
                rot[:, js] = flat[:, cs]
        for prop in ("angle", "length"):
            if prop in plan:
                js, cs = plan[prop]
                rot[:, js] = 0.0
                rot[:, js, 0] = flat[:, cs[:, 0]]
        if "rotation" in plan:
            js, cs = plan["rotation"]
            m = matrix_from_quat(flat[:, cs].reshape(*S, js.size, 4))  # normalized (4-float curves too)
            ref = None if reference is None or N == 0 else reference[..., js, :]
            rot[:, js] = joint_angles_from_local(self.skeleton, m, frame="joint", joints=js.tolist(),
                                                 reference=ref).reshape(N, js.size, 3)
        if "translation" in plan:
            js, cs = plan["translation"]
            trans[:, js] = flat[:, cs]
        if "position" in plan:
            js, cs = plan["position"]
            trans[:, js] = flat[:, cs] - np.asarray(self.skeleton.offsets)[js]
        if "pose" in plan:
            js, _ = plan["pose"]
            rot[:, js] = np.where(np.asarray(self.skeleton.dof_mask)[js], rot[:, js], 0.0)
        return rot.reshape(*S, J, 3), trans.reshape(*S, J, 3)

    def frame_times(self, fps: float | None = None) -> Array:
        """The frame times :meth:`motion` samples: :func:`animkit.rig.frame_times` of the clip's duration at
        ``fps`` (the end key kept); with ``fps=None`` the bound channels' own key times when they are one uniform
        grid from 0 (a clip made from a Motion)."""
        if fps is not None:
            return _frame_times(self.clip.duration, fps)
        keys = [self.clip.channels[b.position].times for b in self.channels]
        if not keys:
            raise InvalidInputError(f"clip {self.clip.name!r} has no bone channel: give fps")
        t = keys[0]
        same = all(k.shape == t.shape and np.array_equal(k, t) for k in keys[1:])
        if same and t.size >= 2 and t[0] == 0.0:
            d = np.diff(t)
            if np.allclose(d, d[0], rtol=1e-9, atol=0.0):
                return np.asarray(t, dtype=float)
        if same and t.size == 1 and t[0] == 0.0:
            return np.asarray(t, dtype=float)
        raise InvalidInputError(f"clip {self.clip.name!r}: the bone channels are not keyed on one uniform frame "
                                "grid from 0; give fps")

    def motion(self, fps: float | None = None, *, name: str | None = None, backend: str | None = None) -> Motion:
        """The clip as a :class:`~animkit.rig.motion.Motion`: sampled at :meth:`frame_times` (``fps``).

        Translations are None when no channel drives one.  A one-frame motion gets a frame time of
        ``1 / fps`` (1/30 s without ``fps``).
        """
        t = self.frame_times(fps)
        rot, trans = self.sample(t, backend=backend)
        # frame k is labelled k / fps; with fps given the last frame holds the end key (frame_times' rule)
        ft = 1.0 / float(fps) if fps else (float(t[1] - t[0]) if t.size > 1 else 1.0 / 30.0)
        return Motion.from_arrays(self.skeleton, rot, trans if self.translated.any() else None, frame_time=ft,
                                  name=self.clip.name if name is None else name)

    def key_rows(self) -> list[KeyRows]:
        """Every bound channel's own keys as pose rows or translation rows (for editors that key per channel).

        Euler / pose channels give their values; angle / length channels ``[v, 0, 0]``; quaternion channels the
        joint angles of their key rotations (:func:`animkit.rig.joint_angles_from_local`, continuous over the
        keys); translation channels their values and position channels ``value - offset``.
        """
        out = []
        sk = self.skeleton
        for b in self.channels:
            ch = self.clip.channels[b.position]
            v = np.asarray(ch.values, dtype=float)
            if b.prop in ("euler", "pose"):
                rows = v.reshape(-1, 3).copy()
            elif b.prop in ("angle", "length"):
                rows = np.zeros((v.shape[0], 3))
                rows[:, 0] = v.reshape(-1)
            elif b.prop == "rotation":
                m = matrix_from_quat(v / np.linalg.norm(v, axis=-1, keepdims=True))[:, None]
                rows = joint_angles_from_local(sk, m, frame="joint", joints=[b.joint])[:, 0]
            elif b.prop == "translation":
                rows = v.reshape(-1, 3).copy()
            else:  # position
                rows = v.reshape(-1, 3) - np.asarray(sk.offsets[b.joint])
            part = "translation" if b.prop in _TRANSLATION_PROPS else "pose"
            out.append(KeyRows(b.joint, part, np.asarray(ch.times, dtype=float), rows, ch.kind, b.path, b.prop))
        return out


def bind(clip: Clip, skeleton: Skeleton, *, strict: bool = True) -> ClipBinding:
    """Resolve ``clip``'s ``bones/<bone>/<property>`` and ``handles/<bone>/target`` channels against ``skeleton``.

    Parameters
    ----------
    clip : Clip
    skeleton : Skeleton
    strict : bool
        True (default): a channel naming no bone of the skeleton is an error.  False: it is left unbound (a glTF
        file's clip animating several skins, bound to one of them).

    Returns
    -------
    ClipBinding

    Raises
    ------
    InvalidInputError
        Naming the path: a malformed path, an unknown bone (with close names), a value type or shape the
        property does not take, a property the joint kind cannot take (``bones/elbow/euler`` on a hinge: key
        ``bones/elbow/angle``), or two channels setting the same joint's pose row (or translation row).

    Warns
    -----
    LegacyPathWarning
        A float ``bones/<b>/rotation`` (animkit 0.1's pose row); it is read as ``bones/<b>/pose``.
    """
    if not isinstance(clip, Clip):
        raise InvalidInputError(f"clip must be an animkit.animation.Clip, got {type(clip).__name__}")
    if not isinstance(skeleton, Skeleton):
        raise InvalidInputError(f"skeleton must be an animkit.rig.Skeleton, got {type(skeleton).__name__}")
    bound: list[BoundChannel] = []
    handles: dict[int, str] = {}
    unbound: list[str] = []
    owner: dict[tuple[int, str], str] = {}
    for i, ch in enumerate(clip.channels):
        family = ch.path.split("/", 1)[0]
        if family not in ("bones", "handles"):  # scene properties and the caller's own paths: not bone values
            unbound.append(ch.path)
            continue
        cp = parse_path(ch.path)
        try:
            j = find_bone(skeleton, cp.name, ch.path)
        except InvalidInputError:
            if strict:
                raise
            unbound.append(ch.path)
            continue
        if family == "handles":
            _expect(cp.spec, ch)
            handles[j] = ch.path
            continue
        prop = cp.prop
        if prop == "scale":
            _expect(cp.spec, ch)
            unbound.append(ch.path)
            continue
        if prop == "rotation" and ch.value_type == "float" and tuple(ch.value_shape) == (3,):
            warnings.warn(f"channel {ch.path!r} holds 3 floats: read as the pose row "
                          f"{bone_path(skeleton.names[j], 'pose')!r} (a bone rotation channel holds quaternions; "
                          f"Euler angles are {bone_path(skeleton.names[j], 'euler')!r})", LegacyPathWarning,
                          stacklevel=2)
            prop = "pose"
        if not (prop == "rotation" and ch.value_type == "float" and tuple(ch.value_shape) == (4,)):
            _expect(PROPERTIES[("bones", prop)], ch)
        # else quaternion components on a float curve (glTF CUBICSPLINE rotations, a reduced clip's Hermite
        # rotations): normalized when sampled
        kind = skeleton.joint_kinds[j]
        allowed = _KINDS_OF.get(prop)
        if allowed is not None and kind not in allowed:
            own = _PROP_OF_KIND.get(kind)
            hint = (f"; key {bone_path(skeleton.names[j], own)!r}" if own else
                    "; a fixed joint has no value to key")
            raise InvalidInputError(f"channel {ch.path!r}: {skeleton.names[j]!r} is a {kind} joint, which has no "
                                    f"{prop}{hint}")
        part = "translation" if prop in _TRANSLATION_PROPS else "pose"
        if (j, part) in owner:
            raise InvalidInputError(f"channels {owner[(j, part)]!r} and {ch.path!r} both set the {part} of "
                                    f"{skeleton.names[j]!r}")
        owner[(j, part)] = ch.path
        bound.append(BoundChannel(ch.path, i, j, prop))
    return ClipBinding(clip, skeleton, tuple(bound), handles, tuple(unbound))


def sample_pose(clip: Clip, skeleton: Skeleton, times: ArrayLike, *, strict: bool = True,
                backend: str | None = None) -> tuple[Array, Array]:
    """``bind(clip, skeleton, strict=strict).sample(times)``: rotations ``S + (J, 3)`` and translations
    ``S + (J, 3)`` (see :meth:`ClipBinding.sample`)."""
    return bind(clip, skeleton, strict=strict).sample(times, backend=backend)


def motion_from_clip(clip: Clip, skeleton: Skeleton, *, fps: float | None = None, strict: bool = True,
                     backend: str | None = None) -> Motion:
    """``bind(clip, skeleton, strict=strict).motion(fps)``: the clip sampled at ``k / fps`` as a Motion (see
    :meth:`ClipBinding.motion`)."""
    return bind(clip, skeleton, strict=strict).motion(fps, backend=backend)


# ---------------------------------------------------------------------------------------------------------------
# poses -> clips


def _quat_kind(kind: str, rotation_kind: str | None) -> str:
    k = rotation_kind if rotation_kind is not None else kind
    if k not in QUAT_KINDS:
        raise InvalidInputError(f"kind {k!r} cannot interpolate quaternion rotation channels; pass rotation_kind= "
                                f"one of {list(QUAT_KINDS)}")
    return k


def bone_channels(
    skeleton: Skeleton,
    bone: int | str,
    times: ArrayLike,
    pose_rows: ArrayLike | None = None,
    translations: ArrayLike | None = None,
    *,
    kind: str = "linear",
    rotation: str = "euler",
    rotation_kind: str | None = None,
    extrapolate: str | None = None,
    **options: Any,
) -> list[Channel]:
    """The channels keying one bone: its pose rows and / or translation rows at ``times``.

    Parameters
    ----------
    skeleton : Skeleton
    bone : int or str
    times : array_like, shape (n,)
        Key times in seconds, strictly increasing.
    pose_rows : array_like, shape (n, 3), optional
        The joint's values (radians; pistons: length) as :func:`animkit.rig.forward_kinematics` reads them.  A
        ball / free joint gives ``bones/<bone>/euler`` (``rotation="euler"``) or ``bones/<bone>/rotation``
        quaternions (``rotation="quat"``), a hinge ``bones/<bone>/angle``, a piston ``bones/<bone>/length``
        (component 0); a fixed joint none.
    translations : array_like, shape (n, 3), optional
        Motion translation rows: ``bones/<bone>/translation``.
    kind : str
        Interpolation of the float channels (any kind of :func:`animkit.splines.make`), with ``options``.
    rotation : {"euler", "quat"}
    rotation_kind : str, optional
        Interpolation of quaternion channels (default ``kind``, which must then be a quaternion kind).
    extrapolate : str, optional
        Every channel's extrapolation mode (default hold).
    """
    if rotation not in ("euler", "quat"):
        raise InvalidInputError(f"rotation must be 'euler' or 'quat', got {rotation!r}")
    j = skeleton.index(bone) if isinstance(bone, str) else int(bone)
    if not 0 <= j < skeleton.n_bones:
        raise InvalidInputError(f"bone must be a name or an index in [0, {skeleton.n_bones}), got {bone!r}")
    name = skeleton.names[j]
    t = as_float_array("times", times)
    out: list[Channel] = []
    jk = skeleton.joint_kinds[j]
    if pose_rows is not None and jk != "fixed":
        rows = as_float_array("pose_rows", pose_rows, trailing=(3,))
        if rows.shape != (t.size, 3):
            raise InvalidInputError(f"pose_rows must have shape ({t.size}, 3) for {t.size} key times, got "
                                    f"{rows.shape}")
        if jk in ("ball", "free") and rotation == "quat":
            full = np.zeros((t.size, skeleton.n_bones, 3))
            full[:, j] = rows
            q = quat_from_matrix(joint_rotations(skeleton, full, joints=[j])[:, 0])
            out.append(Channel(bone_path(name, "rotation"), t, q, _quat_kind(kind, rotation_kind),
                               value_type="quat", extrapolate=extrapolate))
        elif jk in ("ball", "free"):
            out.append(Channel(bone_path(name, "euler"), t, rows, kind, value_type="float",
                               extrapolate=extrapolate, **options))
        else:
            out.append(Channel(bone_path(name, _PROP_OF_KIND[jk]), t, rows[:, 0], kind, value_type="float",
                               extrapolate=extrapolate, **options))
    if translations is not None:
        tr = as_float_array("translations", translations, trailing=(3,))
        if tr.shape != (t.size, 3):
            raise InvalidInputError(f"translations must have shape ({t.size}, 3) for {t.size} key times, got "
                                    f"{tr.shape}")
        out.append(Channel(bone_path(name, "translation"), t, tr, kind, value_type="float",
                           extrapolate=extrapolate, **options))
    return out


def _joint_selection(skeleton: Skeleton, joints: Sequence[int | str] | None) -> list[int]:
    if joints is None:
        return list(range(skeleton.n_bones))
    return [skeleton.index(j) if isinstance(j, str) else int(j) for j in joints]


def clip_from_poses(
    skeleton: Skeleton,
    times: ArrayLike,
    rotations: ArrayLike,
    translations: ArrayLike | None = None,
    *,
    kind: str | Mapping[str, str] = "linear",
    rotation: str = "euler",
    rotation_kind: str | None = None,
    key_times: ArrayLike | None = None,
    joints: Sequence[int | str] | None = None,
    name: str = "clip",
    duration: float | None = None,
    extrapolate: str | None = None,
    **options: Any,
) -> Clip:
    """A clip keying pose arrays: one channel per joint value (see :func:`bone_channels`).

    Parameters
    ----------
    skeleton : Skeleton
    times : array_like, shape (F,)
        Frame times in seconds, strictly increasing.
    rotations : array_like, shape (F, J, 3)
        Pose rows (radians; pistons: length), as :func:`animkit.rig.forward_kinematics` reads them.
    translations : array_like, shape (F, J, 3), optional
        Motion translation rows.  A joint gets a translation channel when it is ``free`` or any of its rows is
        non-zero.
    kind : str or mapping of bone name to str
        Interpolation of the float channels (one for all, or per bone; missing bones ``"linear"``).
    rotation : {"euler", "quat"}
        Ball / free joints as ``bones/<b>/euler`` angles or ``bones/<b>/rotation`` quaternions.
    rotation_kind : str, optional
        Interpolation of quaternion channels (default: the bone's ``kind``).
    key_times : array_like, optional
        Key only these times, each one of ``times`` (default: every frame is a key).
        :func:`clip_from_motion` resamples between frames instead.
    joints : sequence of int or str, optional
        Joints to key (default every joint that has a value: not fixed, with an active DoF).
    name, duration
        As in :class:`Clip` (duration defaults to the last key time).
    extrapolate : str, optional
        Every channel's extrapolation mode.
    **options
        Spline options of the float channels (``tension=...``, ``easing=...``).

    Returns
    -------
    Clip
        Channels in skeleton order, per joint the pose channel then the translation channel.
    """
    t = as_float_array("times", times, min_ndim=1)
    if t.ndim != 1 or t.size == 0:
        raise InvalidInputError(f"times must be a non-empty 1-D array, got shape {t.shape}")
    J = skeleton.n_bones
    rot = as_float_array("rotations", rotations, trailing=(J, 3))
    if rot.shape != (t.size, J, 3):
        raise InvalidInputError(f"rotations must have shape ({t.size}, {J}, 3) for {t.size} times, got {rot.shape}")
    tr = None
    if translations is not None:
        tr = as_float_array("translations", translations, trailing=(J, 3))
        if tr.shape != rot.shape:
            raise InvalidInputError(f"translations must have shape {rot.shape} like rotations, got {tr.shape}")
    if key_times is not None:
        kt = as_float_array("key_times", key_times, min_ndim=1).reshape(-1)
        idx = np.searchsorted(t, kt)
        idx = np.clip(idx, 0, t.size - 1)
        lo = np.clip(idx - 1, 0, t.size - 1)
        idx = np.where(np.abs(t[lo] - kt) < np.abs(t[idx] - kt), lo, idx)
        tol = 1e-9 * max(1.0, float(np.abs(t).max()))
        off = np.flatnonzero(np.abs(t[idx] - kt) > tol)
        if off.size:
            i = int(off[0])
            raise InvalidInputError(f"key_times[{i}]={float(kt[i])!r} is not one of the frame times; "
                                    "clip_from_motion resamples between frames")
        t, rot = t[idx], rot[idx]
        tr = None if tr is None else tr[idx]
    sel = _joint_selection(skeleton, joints)
    mask = np.asarray(skeleton.dof_mask)
    chans: list[Channel] = []
    for j in sel:  # a loop over joints (each one a channel), not over frames
        nm = skeleton.names[j]
        k = kind.get(nm, "linear") if isinstance(kind, Mapping) else kind
        has_pose = skeleton.joint_kinds[j] != "fixed" and bool(mask[j].any())
        has_tr = tr is not None and (skeleton.joint_kinds[j] == "free" or bool(np.any(tr[:, j] != 0)))
        if not (has_pose or has_tr):
            continue
        chans += bone_channels(skeleton, j, t, rot[:, j] if has_pose else None,
                               tr[:, j] if has_tr and tr is not None else None, kind=k, rotation=rotation,
                               rotation_kind=rotation_kind, extrapolate=extrapolate, **options)
    return Clip(name, duration, chans)


def clip_from_motion(
    motion: Motion,
    *,
    kind: str | Mapping[str, str] = "linear",
    rotation: str = "euler",
    rotation_kind: str | None = None,
    key_times: ArrayLike | None = None,
    joints: Sequence[int | str] | None = None,
    name: str | None = None,
    extrapolate: str | None = None,
    **options: Any,
) -> Clip:
    """A clip keying a :class:`~animkit.rig.motion.Motion` (see :func:`clip_from_poses` for the channels).

    Every frame is a key (at ``k * frame_time``), or with ``key_times`` (seconds within the motion) the keys are
    :meth:`Motion.sample` there (rotations by slerp, translations linearly).  The clip lasts the motion's
    duration.  ``name`` defaults to the motion's name (or ``"motion"``).

    Raises
    ------
    InvalidInputError
        A motion of 0 frames, or bad ``key_times``.
    """
    if not isinstance(motion, Motion):
        raise InvalidInputError(f"motion must be an animkit.rig.motion.Motion, got {type(motion).__name__}")
    if motion.n_frames == 0:
        raise InvalidInputError("a motion with 0 frames cannot become a clip")
    if key_times is None:
        t, rot, tr = motion.times, motion.rotations, motion.translations
    else:
        t = as_float_array("key_times", key_times, min_ndim=1).reshape(-1)
        if t.size == 0 or np.any(np.diff(t) <= 0):
            raise InvalidInputError("key_times must be a non-empty strictly increasing array of seconds")
        rot, tr = motion.sample(t)
        if motion.translations is None:
            tr = None
    return clip_from_poses(motion.skeleton, t, rot, tr, kind=kind, rotation=rotation, rotation_kind=rotation_kind,
                           joints=joints, name=name or motion.name or "motion", duration=motion.duration,
                           extrapolate=extrapolate, **options)

