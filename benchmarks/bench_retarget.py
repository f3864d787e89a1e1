"""Retargeting: the CMU walk (cmu_02_01, 344 frames at 120 fps, 31 joints) repeated to 45,000 frames, onto the
built-in humanoid (21 bones, lecture axes, hinge knees and elbows, joint limits).

The plan (bone mapping, rest alignment, hip-height scale) is made once; ``RetargetPlan.apply`` then runs batched over
frames in chunks.  Figures: frames per second (wall clock, and per CPU-second, which a shared machine disturbs
less) with the numpy forward kinematics (the target: >= 50,000 frames/s) and with the backend's choice; the same
with the quality report; peak memory (tracemalloc) against the size of the motion arrays in and out.

Peers, timed in the same run: the same transfer written as a per-frame Python loop (one-frame FK, then per bone
the world rotation, the local rotation and scipy's ``as_euler``, no limits), on 400 frames; and one numpy forward
kinematics pass of the source over all frames (the floor any retarget of a BVH motion pays).
"""

from __future__ import annotations

import time
import tracemalloc
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from _common import Row, best_time
from animkit.characters import humanoid_skeleton
from animkit.io.bvh import read_bvh
from animkit.retarget import plan_retarget
from animkit.rig import forward_kinematics
from animkit.rig.motion import Motion

HERE = Path(__file__).resolve().parent
WALK = HERE.parent / "tests" / "data" / "bvh" / "cmu_02_01.bvh"
N_FRAMES = 45_000


def _tiled(m: Motion, n: int) -> Motion:
    reps = -(-n // m.n_frames)
    rot = np.tile(m.rotations, (reps, 1, 1))[:n]
    tr = None if m.translations is None else np.tile(m.translations, (reps, 1, 1))[:n]
    return Motion(m.skeleton, rot, tr, m.frame_time, f"{m.name} x{reps}")


def _cpu_time(fn, repeat: int = 3) -> float:
    fn()
    best = float("inf")
    for _ in range(repeat):
        t0 = time.process_time()
        fn()
        best = min(best, time.process_time() - t0)
    return best


def _per_frame_loop(plan, motion: Motion) -> np.ndarray:
    """The transfer as a user writes it without batching: every frame, every bone."""
    src, tgt = plan.source, plan.target
    pairs = {int(k): i for i, k in enumerate(plan.mapping.target_index)}
    six = plan.mapping.source_index
    rest = Rotation.from_quat(np.asarray(tgt.rest_rotations)).as_matrix()
    axes = np.asarray(tgt.axes)
    out = np.zeros((motion.n_frames, tgt.n_bones, 3))
    for f in range(motion.n_frames):
        ws = forward_kinematics(src, motion.rotations[f], motion.translations[f], backend="numpy").local_from_bone
        world = np.empty((tgt.n_bones, 3, 3))
        for k in range(tgt.n_bones):
            p = int(tgt.parents[k])
            parent = np.eye(3) if p < 0 else world[p]
            if k in pairs:
                world[k] = ws[six[pairs[k]], :3, :3] @ plan.offset[pairs[k]]
                m = rest[k] @ axes[k]
                r_joint = m.T @ parent.T @ world[k] @ axes[k]
                out[f, k] = Rotation.from_matrix(r_joint).as_euler("ZYX")[::-1]
            else:
                world[k] = parent @ rest[k]
    return out


def run(quick: bool = False) -> list[Row]:
    walk = read_bvh(WALK).motion
    n = 3000 if quick else N_FRAMES
    motion = _tiled(walk, n)
    hum = humanoid_skeleton()
    t0 = time.perf_counter()
    plan = plan_retarget(walk.skeleton, hum)
    t_plan = time.perf_counter() - t0
    rows: list[Row] = []
    target = ">= 50,000 frames/s (numpy)"

    def numpy_run():
        return plan.apply(motion, report=False, backend="numpy")

    def auto_run():
        return plan.apply(motion, report=False)

    t_np = best_time(numpy_run, repeat=3)
    c_np = _cpu_time(numpy_run)
    loop_frames = 100 if quick else 400
    short = motion.take(np.arange(loop_frames))
    t_loop = best_time(lambda: _per_frame_loop(plan, short), repeat=1) / loop_frames
    c_loop = _cpu_time(lambda: _per_frame_loop(plan, short), repeat=1) / loop_frames
    rows.append(Row(f"retarget {n} frames onto the humanoid, numpy (wall)", n / t_np, "frames/s",
                    "per-frame Python loop + scipy as_euler", 1.0 / t_loop, higher_is_better=True, target=target))
    rows.append(Row("same, per CPU-second", n / c_np, "frames/s", "the per-frame loop, per CPU-second",
                    1.0 / c_loop, higher_is_better=True, target=target))
    c_fk = _cpu_time(lambda: forward_kinematics(walk.skeleton, motion.rotations, motion.translations,
                                                backend="numpy").local_from_bone)
    rows.append(Row(f"one numpy FK pass of the source ({walk.skeleton.n_bones} joints), per CPU-second", n / c_fk,
                    "frames/s", "the retarget, per CPU-second", n / c_np, higher_is_better=True,
                    target=f"retarget = {c_np / c_fk:.2f} FK passes"))
    t_auto = best_time(auto_run, repeat=3)
    rows.append(Row("retarget, backend auto (numba FK when it pays)", n / t_auto, "frames/s", "numpy run above",
                    n / t_np, higher_is_better=True))
    t_rep = best_time(lambda: plan.apply(motion, report=True, backend="numpy"), repeat=2)
    rows.append(Row("retarget + quality report, numpy", n / t_rep, "frames/s", "without the report", n / t_np,
                    higher_is_better=True))
    tracemalloc.start()
    res = numpy_run()
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    io_bytes = motion.rotations.nbytes * 2 + res.motion.rotations.nbytes * 2  # rotations + translations, in and out
    rows.append(Row(f"peak memory, {n} frames", peak / 2**20, "MiB", "motion arrays in + out", io_bytes / 2**20,
                    target="in proportion to the input"))
    rows.append(Row("plan (mapping, rest alignment, scale)", t_plan * 1e3, "ms"))
    # sanity: the loop and the batched transfer agree where no limit or hinge intervenes (the hips' rotation)
    ref = _per_frame_loop(plan, motion.take(np.arange(3)))
    got = numpy_run().motion.rotations[:3]
    h = plan.hips
    assert np.allclose(Rotation.from_euler("ZYX", ref[:, h, ::-1]).as_matrix(),
                       Rotation.from_euler("ZYX", got[:, h, ::-1]).as_matrix(), atol=1e-9)
    return rows
