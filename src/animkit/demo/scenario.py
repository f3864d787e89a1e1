"""The demo's scene: a door with its knob, five body poses, a camera zoom, a light and the IK handle's path.

:func:`demo_keys` keys it all in one :class:`animkit.animation.Clip` on the paths of the binding's grammar
(:mod:`animkit.animation.paths`): ``bones/<bone>/euler`` and ``bones/<hinge>/angle`` (radians),
``bones/hips/translation``, ``cameras/main/zoom``, ``lights/key/intensity`` and ``handles/hand_r/target``.
Lengths are metres, the character faces ``+z`` with the door on its right.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..animation.paths import channel_path

__all__ = ["DEG", "DEMO_SPLINES", "DOOR", "HAND", "HEAT_BONE", "KNOB_COLOR", "KNOB_COLORS", "LIGHT", "TARGET", "ZOOM",
           "demo_keys", "key_frames", "spline_options"]

# spline kinds the demo accepts (float kinds of animkit.splines.make that need no per-key extra data)
DEMO_SPLINES = ("step", "linear", "natural", "catmull-rom", "monotone", "tcb", "bspline", "eased")
_INTERPOLATING = ("step", "linear", "natural", "catmull-rom", "monotone", "tcb", "eased")

# the door (a slab facing +x on the character's right) and its knob (centre, radius), metres
DOOR: dict[str, Any] = {"lo": (-0.70, 0.0, -0.55), "hi": (-0.66, 2.05, 0.45), "knob": (-0.56, 1.02, 0.30),
                        "knob_radius": 0.035}
HAND = "hand_r"
HEAT_BONE = "forearm_l"

# the five keys at these fractions of the clip; camera magnification and light intensity at each
_KEY_U = (0.0, 0.28, 0.52, 0.76, 1.0)
_ZOOM = (1.0, 1 / 0.96, 1 / 0.84, 1 / 0.8, 1 / 0.92)  # magnification (the camera distance divides by it)
_LIGHT = (0.55, 0.85, 1.05, 1.15, 0.75)
# the knob's colour (linear RGB): gold, lit up green while the hand turns it, back to gold
KNOB_COLORS = ((0.85, 0.7, 0.2), (0.85, 0.7, 0.2), (0.95, 0.8, 0.3), (0.35, 0.85, 0.35), (0.85, 0.7, 0.2))

DEG = math.pi / 180.0  # radians per degree (the keys below are in degrees)
ZOOM = channel_path("cameras", "main", "zoom")
LIGHT = channel_path("lights", "key", "intensity")
KNOB_COLOR = channel_path("materials", "knob", "color")
TARGET = channel_path("handles", HAND, "target")


def _body_keys() -> dict[str, list[tuple[float, float, float]]]:
    """Euler (x, y, z) keys in degrees per bone, one per key time (see humanoid's axis conventions)."""
    z = (0.0, 0.0, 0.0)
    return {
        "spine": [z, (3, -14, 3), (9, -22, 6), (11, -24, 7), (5, -12, 3)],
        "chest": [(1, 0, 0), (2, -10, 2), (4, -12, 3), (5, -14, 4), (2, -6, 1)],
        "neck": [z, (2, -22, 0), (4, -26, 2), (5, -28, 2), (2, -16, 0)],
        "head": [(-3, 0, 0), (4, -10, 0), (8, -12, -4), (9, -14, -5), (2, -6, 0)],
        "shoulder_l": [z, z, (0, 0, -6), (0, 0, -8), z],
        "upper_arm_l": [(4, 0, 6), (24, 10, 4), (34, 14, -6), (36, 16, -10), (14, 4, 2)],
        "forearm_l": [(-12, 0, 0), (-38, 0, 0), (-62, 0, 0), (-70, 0, 0), (-30, 0, 0)],
        "hand_l": [(6, 0, 0), (10, 0, 4), (14, 0, 6), (12, 0, 6), (8, 0, 2)],
        "upper_arm_r": [(2, 0, -6), z, z, z, z],
        "forearm_r": [(-16, 0, 0), z, z, z, z],
        "thigh_l": [z, (-6, 0, 2), (-12, -6, 4), (-14, -6, 4), (-4, 0, 0)],
        "shin_l": [(2, 0, 0), (12, 0, 0), (22, 0, 0), (26, 0, 0), (8, 0, 0)],
        "foot_l": [z, (-4, 0, 0), (-10, 0, 0), (-12, 0, 0), (-3, 0, 0)],
        "thigh_r": [z, (-10, 0, 8), (-20, 8, 12), (-22, 10, 12), (-8, 4, 4)],
        "shin_r": [(2, 0, 0), (16, 0, 0), (30, 0, 0), (34, 0, 0), (12, 0, 0)],
        "foot_r": [z, (-6, 0, 0), (-14, 0, 0), (-16, 0, 0), (-6, 0, 0)],
    }


_HIPS = ((0.0, 0.0, 0.0), (-0.03, -0.015, 0.02), (-0.07, -0.04, 0.04), (-0.08, -0.05, 0.05), (-0.03, -0.015, 0.02))


def spline_options(kind: str) -> dict[str, Any]:
    return {"easing": "sine-in-out"} if kind == "eased" else {}


def key_frames(n_frames: int) -> NDArray[Any]:
    """The frames (int64) that carry the five keys, or sub-frame positions (float64) when there are too few frames
    for five distinct ones."""
    k: NDArray[Any] = np.rint(np.asarray(_KEY_U) * (n_frames - 1)).astype(np.int64)
    if np.any(np.diff(k) <= 0):
        # too few frames for five distinct key frames: spread the keys over sub-frame times instead
        return np.asarray(_KEY_U) * (n_frames - 1)
    return k


def demo_keys(character: Any, duration: float, spline: str = "catmull-rom", key_times: Any = None) -> Any:
    """The demo's keyed :class:`animkit.animation.Clip` for ``character`` (the default humanoid).

    Channels (times in seconds, ``key_times`` default: five keys spread over ``[0, duration]``), made by
    :func:`animkit.animation.bone_channels`: ``bones/<bone>/euler`` (3,) and ``bones/<hinge>/angle`` radians for
    the keyed bones, ``bones/hips/translation`` (3,) (the keyed shift from the rest offset), ``cameras/main/zoom``
    (magnification), ``lights/key/intensity``, ``materials/knob/color`` (linear RGB), and
    ``handles/hand_r/target`` (3,) world-space IK target (from the hand's rest position to the doorknob, a turn
    of the knob, back on the knob).  Every channel uses ``spline`` except the handle path, which uses
    Catmull-Rom when ``spline`` does not interpolate its keys (B-spline): the hand has to reach the knob.
    """
    from ..animation import Channel, Clip, bone_channels
    from ..rig import forward_kinematics

    sk = character.skeleton
    kind = str(spline).lower()
    opts = spline_options(kind)
    kt = np.asarray(_KEY_U) * duration if key_times is None else np.asarray(key_times, dtype=float)
    chans = []
    pose0 = sk.zero_pose()
    for bone, keys in _body_keys().items():
        vals = np.asarray(keys, dtype=float) * DEG
        chans += bone_channels(sk, bone, kt, vals, kind=kind, **opts)
        pose0[sk.index(bone)] = vals[0]
    chans += bone_channels(sk, "hips", kt, None, np.asarray(_HIPS), kind=kind, **opts)
    chans.append(Channel(ZOOM, kt, np.asarray(_ZOOM), kind, **opts))
    chans.append(Channel(LIGHT, kt, np.asarray(_LIGHT), kind, **opts))
    chans.append(Channel(KNOB_COLOR, kt, np.asarray(KNOB_COLORS), kind, **opts))
    # the handle path: hand's start position -> above the knob -> knob -> knob turned down -> knob
    tip0 = forward_kinematics(sk, pose0, backend="numpy").tips[sk.index(HAND)]
    knob = np.asarray(DOOR["knob"])
    path = np.array([tip0, 0.45 * tip0 + 0.55 * knob + np.array([0.04, 0.10, 0.06]), knob,
                     knob + np.array([0.0, -0.045, -0.01]),
                     knob])
    hkind = kind if kind in _INTERPOLATING else "catmull-rom"
    chans.append(Channel(TARGET, kt, path, hkind, **spline_options(hkind)))
    return Clip("demo-keys", duration, chans)
