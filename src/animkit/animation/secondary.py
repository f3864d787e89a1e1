"""Bake secondary motion (spring bones, :mod:`animkit.dynamics.springbone`) to keyframes.

One function, :func:`spring_clip`: a :class:`~animkit.animation.Clip` with a ``bones/<bone>/rotation`` channel per
spring bone -- the joint rotation as forward kinematics applies it (unit quaternion x y z w in the joint's axes
frame), keyed at every simulated frame, linear (slerp).  Put it on top of the body's clip, or export the whole
motion with :func:`animkit.io.gltf.export_motion_glb` (``SpringResult.motion``).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..errors import InvalidInputError
from .clip import Clip

__all__ = ["spring_clip"]


def spring_clip(result: Any, *, name: str = "springs") -> Clip:
    """Keyframes of a :class:`animkit.dynamics.SpringResult` (unbatched): one quaternion channel per spring bone.

    Channel paths ``bones/<bone>/rotation``, values (F, 4) x y z w, kind ``"linear"`` (slerp); a one-frame result
    holds its frame for one second.
    """
    rot = np.asarray(result.rotations)
    if rot.ndim != 3:
        raise InvalidInputError(f"spring_clip needs an unbatched result (rotations (F, K, 4)), got {rot.shape}")
    times = np.asarray(result.times, dtype=float)
    if times.size == 1:
        times = np.array([times[0], times[0] + 1.0])
        rot = np.concatenate([rot, rot])
    samples = {f"bones/{b}/rotation": rot[:, k] for k, b in enumerate(result.bone_names)}
    return Clip.from_samples(times, samples, kind="linear", name=name)
