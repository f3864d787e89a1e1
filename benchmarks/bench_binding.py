"""The binding layer on a real motion: the 344-frame, 31-joint CMU walk as a clip of quaternion channels (what a
BVH scene holds) turned back into pose arrays, and pose arrays into a clip.

Peers, timed in the same run: the per-frame, per-joint loop a user writes without the binding (sample every
channel at one time, then scipy's ``Rotation.as_euler`` for each joint's order), and
``joint_angles_from_local`` against scipy's ``as_euler`` on the same matrices (no continuity rule in scipy).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from _common import Row, best_time
from animkit.animation import bind, clip_from_motion, clip_from_poses, parse_path
from animkit.io.bvh import read_bvh
from animkit.rig import joint_angles_from_local, joint_rotations

HERE = Path(__file__).resolve().parent
WALK = HERE.parent / "tests" / "data" / "bvh" / "cmu_02_01.bvh"


def run(quick: bool = False) -> list[Row]:
    m = read_bvh(WALK).motion
    if quick:
        m = m.take(np.arange(60))
    sk = m.skeleton
    clip = clip_from_motion(m, rotation="quat")
    t = m.times
    n = t.size * sk.n_bones
    rows: list[Row] = []

    binding = bind(clip, sk)
    paths = [(sk.index(parse_path(p).name), p) for p in clip.paths if parse_path(p).prop == "rotation"]

    def loop() -> np.ndarray:
        out = np.zeros((t.size, sk.n_bones, 3))
        for f, tf in enumerate(t):
            s = clip.sample(tf)
            for j, p in paths:
                o = sk.euler_orders[j]
                seq = Rotation.from_quat(s[p]).as_euler(o)
                out[f, j, ["XYZ".index(c) for c in o]] = seq
        return out

    tb = best_time(lambda: binding.sample(t, backend="numpy"), repeat=5)
    tl = best_time(loop, repeat=1)
    rows.append(Row(f"clip -> poses, {t.size} frames x {sk.n_bones} joints (quaternion channels)",
                    n / tb / 1e6, "M joint values/s", "per-frame loop + scipy as_euler", n / tl / 1e6,
                    higher_is_better=True))
    tm = best_time(lambda: binding.motion(backend="numpy"), repeat=5)
    rows.append(Row("clip -> Motion (same clip)", tm * 1e3, "ms", "per-frame loop + scipy as_euler", tl * 1e3))
    local = joint_rotations(sk, m.rotations)
    tj = best_time(lambda: joint_angles_from_local(sk, local, frame="joint"), repeat=5)

    def scipy_euler() -> np.ndarray:
        out = np.empty((t.size, sk.n_bones, 3))
        for j, o in enumerate(sk.euler_orders):  # one call per joint (scipy has one order per call)
            out[:, j] = Rotation.from_matrix(local[:, j]).as_euler(o)
        return out

    ts = best_time(scipy_euler, repeat=5)
    rows.append(Row("joint_angles_from_local (continuity rule included)", n / tj / 1e6, "M joint values/s",
                    "scipy as_euler per joint (no continuity)", n / ts / 1e6, higher_is_better=True))
    tc = best_time(lambda: clip_from_poses(sk, t, m.rotations, m.translations), repeat=3)
    rows.append(Row(f"poses -> clip (Euler channels, {t.size} keys each)", tc * 1e3, "ms"))
    return rows
