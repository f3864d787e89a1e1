"""The demo's secondary-motion step: the character's spring bones swing along with the keyed + IK body motion.

:func:`swing_springs` takes the final per-frame body poses (after the IK reach), runs the character's spring
bones (:func:`animkit.dynamics.simulate_spring_bones`, sub-stepped at 240 Hz, one second of pre-roll so the
ponytail starts hanging at rest) and returns the poses with the ponytail's joint angles filled in, plus figures for
the summary.  One call from :func:`animkit.demo.pipeline.run_demo`.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["swing_springs"]


def swing_springs(character: Any, poses: NDArray[Any], translations: NDArray[Any] | None, fps: float
                  ) -> tuple[NDArray[Any], dict[str, Any]]:
    """Poses (F, J, 3) with the spring bones of ``character`` simulated over ``poses`` / ``translations``.

    Returns the new poses and ``{"bones", "max_swing_deg", "min_clearance_m"}`` (largest swing of a spring bone
    away from its rest direction, and the smallest distance of a tail to a collider surface); the poses are
    returned unchanged (and an empty dict) for a character without spring bones.
    """
    from ..dynamics import simulate_spring_bones
    from ..rig.motion import Motion
    from ..transforms import quat_angle_between

    springs = getattr(character, "springs", None)
    if springs is None:
        return poses, {}
    motion = Motion.from_arrays(character.skeleton, poses, translations, frame_time=1.0 / fps)
    res = simulate_spring_bones(springs, motion, preroll=1.0)
    swing = np.degrees(quat_angle_between(res.swing, np.array([0.0, 0.0, 0.0, 1.0])))
    gap = springs.clearance(motion.fk(backend="numpy").local_from_bone, res.tails)
    clear = float(gap.min())
    clear = 0.0 if -1e-6 < clear < 0.0 else clear  # resting on a collider (round-off below 1 um)
    return res.pose(poses), {"bones": springs.bone_names, "max_swing_deg": float(swing.max()),
                             "min_clearance_m": clear}
