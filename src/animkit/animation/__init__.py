"""animkit.animation: keyframe channels (a property path + a curve), clips (channels sampled together) and the
binding of clips to rigs.

Public names: :class:`Channel`, :class:`Clip`, :class:`ClipSample`, :class:`Layout`, :func:`save_clip`, :func:`load_clip`,
:data:`VALUE_TYPES`; the channel-path grammar (:mod:`.paths`: :func:`channel_path`, :func:`bone_path`,
:func:`parse_path`) and the binding (:mod:`.binding`: :func:`bind`, :func:`sample_pose`, :func:`motion_from_clip`,
:func:`clip_from_poses`, :func:`clip_from_motion`).  See ``docs/animation.md``.
"""

from ..rig.motion import frame_times
from .binding import (
    ClipBinding,
    bind,
    bone_channels,
    clip_from_motion,
    clip_from_poses,
    motion_from_clip,
    sample_pose,
)
from .channel import QUAT_KINDS, VALUE_TYPES, Channel
from .clip import CLIP_FORMAT, CLIP_VERSION, Clip, ClipSample, Layout, load_clip, save_clip
from .paths import PROPERTIES, ChannelPath, bone_path, channel_path, parse_path

__all__ = [
    "CLIP_FORMAT",
    "CLIP_VERSION",
    "PROPERTIES",
    "QUAT_KINDS",
    "VALUE_TYPES",
    "Channel",
    "ChannelPath",
    "Clip",
    "ClipBinding",
    "ClipSample",
    "Layout",
    "bind",
    "bone_channels",
    "bone_path",
    "channel_path",
    "clip_from_motion",
    "clip_from_poses",
    "frame_times",
    "load_clip",
    "motion_from_clip",
    "parse_path",
    "sample_pose",
    "save_clip",
]
