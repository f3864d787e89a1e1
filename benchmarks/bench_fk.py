"""Forward kinematics throughput on the 31-joint CMU skeleton, one-call latency, and BVH parse speed.

Peers, timed in the same run: a per-frame Python loop over animkit's FK, a level-wise ``np.matmul`` chain (the
"slow path" of the issue), and Pinocchio's ``forwardKinematics`` called once per frame (``pip install pin``; the
rows say so when it is missing).  FK throughput counts joint transforms (frames x joints) per second.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np

from _common import Row, best_time
from animkit.io.bvh import read_bvh
from animkit.rig import (
    chain_transforms,
    forward_kinematics,
    joint_angles_from_local,
    numba_available,
    parent_from_bone_transforms,
)

HERE = Path(__file__).resolve().parent
CANDIDATES = [HERE.parent / "tests" / "data" / "bvh", HERE.parents[1] / "shared" / "data" / "bvh"]


def _clip(name: str) -> Path:
    for c in CANDIDATES:
        if (c / name).exists():
            return c / name
    raise FileNotFoundError(name)


def _pinocchio_model(data):  # type: ignore[no-untyped-def]
    import pinocchio as pin

    sk = data.skeleton
    model = pin.Model()
    ids = []
    for j in range(sk.n_bones):
        parent = 0 if sk.parents[j] < 0 else ids[sk.parents[j]]
        place = pin.SE3(np.eye(3), np.asarray(sk.offsets[j], dtype=float))
        jm = pin.JointModelFreeFlyer() if sk.parents[j] < 0 else pin.JointModelSphericalZYX()
        ids.append(model.addJoint(parent, jm, place, sk.names[j]))
    return pin, model, ids


def _pin_configs(data, frames):  # type: ignore[no-untyped-def]
    from scipy.spatial.transform import Rotation

    m = data.motion
    sk = data.skeleton
    F = len(frames)
    qs = np.zeros((F, 7 + 3 * (sk.n_bones - 1)))
    qs[:, :3] = m.translations[frames, 0] + sk.offsets[0]
    qs[:, 3:7] = Rotation.from_euler("ZYX", m.rotations[frames, 0, ::-1]).as_quat()  # x y z w, as pinocchio
    qs[:, 7:] = m.rotations[frames, 1:, ::-1].reshape(F, -1)  # SphericalZYX: (z, y, x)
    return qs


def run(quick: bool = False) -> list[Row]:
    rows: list[Row] = []
    data = read_bvh(_clip("cmu_02_01.bvh"))
    sk = data.skeleton
    J = sk.n_bones
    F = 10_000 if quick else 100_000
    rep = 2 if quick else 7  # best of N: this box is shared, the minimum is the honest figure
    m = data.motion
    idx = np.arange(F) % m.n_frames
    pose64 = np.ascontiguousarray(m.rotations[idx])
    tr64 = np.ascontiguousarray(m.translations[idx])
    pose32, tr32 = pose64.astype(np.float32), tr64.astype(np.float32)

    # per-frame Python loop (peer of the batched numpy path)
    n_loop = 500 if quick else 2000
    t_loop = best_time(lambda: [forward_kinematics(sk, pose64[f], tr64[f], backend="numpy")
                                for f in range(n_loop)], repeat=2)
    loop_rate = n_loop * J / t_loop
    # level-wise np.matmul chain of precomputed parent_from_bone (the slow batched path)
    n_mm = min(F, 20_000)
    pfb = parent_from_bone_transforms(sk, pose64[:n_mm], tr64[:n_mm])
    t_mm = best_time(lambda: chain_transforms(sk.parents, pfb), repeat=rep)
    mm_rate = n_mm * J / t_mm

    # Pinocchio per-call loop
    pin_rate = None
    pin_call = None
    pin_note = "Pinocchio per-call loop"
    try:
        pin, model, ids = _pinocchio_model(data)
        pdata = model.createData()
        n_pin = 2000 if quick else 10_000
        qs = _pin_configs(data, idx[:n_pin])
        # correctness: same joint positions as animkit on a few frames
        ours = forward_kinematics(sk, pose64[:5], tr64[:5]).positions
        for f in range(5):
            pin.forwardKinematics(model, pdata, qs[f])
            theirs = np.array([pdata.oMi[i].translation for i in ids])
            if not np.allclose(theirs, ours[f], atol=1e-9):
                raise RuntimeError("pinocchio model does not reproduce the BVH FK")

        def pin_loop() -> None:
            fk_ = pin.forwardKinematics
            for f in range(n_pin):
                fk_(model, pdata, qs[f])

        t_pin = best_time(pin_loop, repeat=2)
        pin_rate = n_pin * J / t_pin
        q0 = qs[0]
        pin_call = best_time(lambda: pin.forwardKinematics(model, pdata, q0), repeat=5, number=200)
    except ImportError:
        pin_note = "Pinocchio (not installed)"
    except RuntimeError as err:  # pragma: no cover
        pin_note = f"Pinocchio ({err})"

    for dt_name, pose, tr in (("f32", pose32, tr32), ("f64", pose64, tr64)):
        t = best_time(lambda pose=pose, tr=tr: forward_kinematics(sk, pose, tr, backend="numpy"), repeat=rep)
        rate = F * J / t
        if dt_name == "f32":
            rows.append(Row(f"FK numpy {dt_name}, {F} frames x {J} joints", rate / 1e6, "M joint tf/s",
                            "per-frame Python loop", loop_rate / 1e6, True, ">= 10 M/s"))
        else:
            rows.append(Row(f"FK numpy {dt_name}, {F} frames x {J} joints", rate / 1e6, "M joint tf/s",
                            "np.matmul level chain", mm_rate / 1e6, True, "-"))
    if numba_available():
        for dt_name, pose, tr in (("f32", pose32, tr32), ("f64", pose64, tr64)):
            forward_kinematics(sk, pose[:10], tr[:10], backend="numba")  # compile
            t = best_time(lambda pose=pose, tr=tr: forward_kinematics(sk, pose, tr, backend="numba"), repeat=rep)
            rate = F * J / t
            rows.append(Row(f"FK numba {dt_name}, {F} frames x {J} joints", rate / 1e6, "M joint tf/s",
                            pin_note, None if pin_rate is None else pin_rate / 1e6, True,
                            ">= 20 M/s" if dt_name == "f32" else "-"))
    else:  # pragma: no cover
        rows.append(Row("FK numba (not installed)", 0.0, "M joint tf/s"))

    # one call, 31 joints, from Python
    p1, t1 = pose64[7], tr64[7]
    for be in (["numba"] if numba_available() else []) + ["numpy"]:
        forward_kinematics(sk, p1, t1, backend=be)
        tc = best_time(lambda be=be: forward_kinematics(sk, p1, t1, backend=be), repeat=5, number=200)
        rows.append(Row(f"one FK call, {J} joints, backend={be}", tc * 1e6, "us",
                        pin_note.replace("per-call loop", "one call"), None if pin_call is None else pin_call * 1e6,
                        False, "<= 40 us"))

    # a handful of poses in one call (2-16: joint-vectorized by levels) against a per-pose loop of one-pose calls,
    # and against the batch-last walk (the form these sizes took after the kinematics consolidation)
    from animkit.rig import _fk_numpy

    for k in (2, 4, 8, 16):
        pk, tk = pose64[:k].copy(), tr64[:k].copy()
        tb = best_time(lambda pk=pk, tk=tk: forward_kinematics(sk, pk, tk, backend="numpy"), repeat=5, number=50)
        tl = best_time(lambda pk=pk, tk=tk, k=k: [forward_kinematics(sk, pk[i], tk[i], backend="numpy")
                                                  for i in range(k)], repeat=5, number=max(5, 50 // k))
        rows.append(Row(f"FK numpy, {k} poses x {J} joints, one call", tb * 1e6, "us",
                        "per-pose loop of one-pose calls", tl * 1e6, False, "-"))
        if k in (4, 16):
            tw = best_time(lambda pk=pk, tk=tk: _fk_numpy.walk(sk.dofs, pk, tk, np.float64), repeat=5, number=50)
            rows.append(Row(f"FK numpy, {k} poses, kernel only (by levels)",
                            best_time(lambda pk=pk, tk=tk: _fk_numpy.fk_by_levels(sk.dofs, pk, tk, np.float64),
                                      repeat=5, number=50) * 1e6, "us",
                            "batch-last walk, same poses", tw * 1e6, False, "-"))

    # rotation outputs on the largest clip: quaternion poses, Motion.quaternions, joint angles from local rotations
    try:
        big_data = read_bvh(_clip("cmu_01_03.bvh"))
    except FileNotFoundError:
        big_data = read_bvh(_clip("cmu_05_06_reexport.bvh"))
    bm, bsk = big_data.motion, big_data.skeleton
    nf = bm.n_frames
    bq = bm.quaternions()
    t_q = best_time(lambda: forward_kinematics(bsk, bq, bm.translations, backend="numpy"), repeat=rep)
    t_e = best_time(lambda: forward_kinematics(bsk, bm.rotations, bm.translations, backend="numpy"), repeat=rep)
    rows.append(Row(f"FK numpy, quaternion poses, {bm.name} ({nf} frames x {bsk.n_bones} joints)", t_q * 1e3, "ms",
                    "Euler poses, same frames", t_e * 1e3, False, "-"))
    from scipy.spatial.transform import Rotation

    from animkit.rig.skeleton import euler_angle_index

    groups: dict[str, list[int]] = {}
    for j, o in enumerate(bsk.euler_orders):
        groups.setdefault(o, []).append(j)

    def scipy_quats() -> np.ndarray:
        out = np.empty((nf, bsk.n_bones, 4))
        for o, js in groups.items():
            seq = bm.rotations[:, js][..., list(euler_angle_index(o))]
            out[:, js] = Rotation.from_euler(o, seq.reshape(-1, 3)).as_quat().reshape(nf, len(js), 4)
        return out

    ref_q = scipy_quats()
    if not np.allclose(np.abs(np.sum(ref_q * bq, axis=-1)), 1.0, atol=1e-9):  # pragma: no cover
        raise RuntimeError("Motion.quaternions disagrees with scipy")
    t_mq = best_time(bm.quaternions, repeat=rep)
    t_sq = best_time(scipy_quats, repeat=rep)
    rows.append(Row(f"Motion.quaternions, {bm.name}", t_mq * 1e3, "ms", "scipy from_euler.as_quat per order",
                    t_sq * 1e3, False, "-"))
    pfb_big = parent_from_bone_transforms(bsk, bm.rotations, bm.translations)
    rot_big = np.ascontiguousarray(pfb_big[..., :3, :3])

    def scipy_angles() -> np.ndarray:
        out = np.empty((nf, bsk.n_bones, 3))
        for j, o in enumerate(bsk.euler_orders):
            out[:, j] = Rotation.from_matrix(rot_big[:, j]).as_euler(o)
        return out

    t_ja = best_time(lambda: joint_angles_from_local(bsk, pfb_big), repeat=rep)
    t_sa = best_time(scipy_angles, repeat=rep)
    rows.append(Row(f"joint_angles_from_local, {bm.name} (continuity rule included)", t_ja * 1e3, "ms",
                    "scipy as_euler per joint (no continuity)", t_sa * 1e3, False, "-"))

    # BVH parse speed, largest clip
    try:
        big = _clip("cmu_01_03.bvh")
    except FileNotFoundError:
        big = _clip("cmu_05_06_reexport.bvh")
    size = os.path.getsize(big)
    t_parse = best_time(lambda: read_bvh(big), repeat=2 if quick else 3)

    def naive() -> None:
        with open(big) as fh:
            lines = fh.read().splitlines()
        k = next(i for i, ln in enumerate(lines) if ln.strip().startswith("Frame Time"))
        _ = [[float(x) for x in ln.split()] for ln in lines[k + 1:] if ln.strip()]

    t_naive = best_time(naive, repeat=2)
    rows.append(Row(f"BVH parse {big.name} ({size / 1e6:.1f} MB)", size / t_parse / 1e6, "MB/s",
                    "naive split+float (no checks)", size / t_naive / 1e6, True, "-"))
    return rows


if __name__ == "__main__":  # pragma: no cover
    from _common import print_table

    t0 = time.perf_counter()
    print_table("fk", run(quick=False))
    print(f"({time.perf_counter() - t0:.1f} s)")
