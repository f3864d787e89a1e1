"""IK benchmark: 7-DoF iiwa-like arm, 21-DoF ball chain, full-body 31-joint CMU skeleton; ikpy and Pinocchio peers.

* Arm: hinge axes z y z y z y z, joint origins 0.1575, 0.2025, 0.2045, 0.2155, 0.1845, 0.2155, 0.081 m along z
  (joint k sits at the k-th offset from the previous one), a 0.045 m flange as the last bone's tip (the handle);
  limits +-170, +-120, +-170, +-120, +-170, +-120, +-175 deg.
* Ball chain: 7 ball joints (21 DoFs), the same link lengths along y, limits +-100 deg per axis.
* Targets: FK of random in-limit configurations (seeded), fixed start (bind pose), success = tip within 1e-4 m.
* Per-solve times are single calls from Python (median, p95); "batched" is all targets in one call.
* Peers in the same run: ikpy (scipy L-BFGS-B on its own FK) and a Pinocchio DLS loop (the standard
  ``computeJointJacobian`` + damped solve example, damping 1e-6, step 1) when ``pin`` is installed.
"""

from __future__ import annotations

import sys
import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import animkit.ik as ik
from _common import Row
from animkit.rig import numba_available
from animkit.rig.fk import forward_kinematics
from animkit.rig.skeleton import Skeleton

ARM_OFFSETS = [0.1575, 0.2025, 0.2045, 0.2155, 0.1845, 0.2155, 0.081]
ARM_FLANGE = 0.045
ARM_AXES = "zyzyzyz"
ARM_LIMITS_DEG = [170, 120, 170, 120, 170, 120, 175]
SUCCESS = 1e-4
WARM = "numba" if numba_available() else "numpy"
BVH = Path(__file__).resolve().parents[2] / "shared" / "data" / "bvh" / "cmu_02_01.bvh"


def arm_skeleton() -> Skeleton:
    n = 7
    offsets = np.zeros((n, 3))
    offsets[:, 2] = ARM_OFFSETS
    extents = np.zeros((n, 3))
    extents[:-1, 2] = ARM_OFFSETS[1:]
    extents[-1, 2] = ARM_FLANGE
    jax = np.array([[0, 0, 1] if a == "z" else [0, 1, 0] for a in ARM_AXES], dtype=float)
    lim = np.deg2rad(np.array(ARM_LIMITS_DEG, dtype=float))
    lo = np.zeros((n, 3))
    hi = np.zeros((n, 3))
    lo[:, 0], hi[:, 0] = -lim, lim
    return Skeleton.from_arrays([f"j{k}" for k in range(n)], np.arange(-1, n - 1), offsets, extents,
                                joint_kinds="hinge", joint_axis=jax, lower=lo, upper=hi)


def ball_chain_skeleton() -> Skeleton:
    n = 7
    offsets = np.zeros((n, 3))
    offsets[1:, 1] = ARM_OFFSETS[:-1]
    extents = np.zeros((n, 3))
    extents[:, 1] = ARM_OFFSETS
    lim = np.deg2rad(100.0)
    return Skeleton.from_arrays([f"b{k}" for k in range(n)], np.arange(-1, n - 1), offsets, extents,
                                joint_kinds="ball", lower=np.full((n, 3), -lim), upper=np.full((n, 3), lim))


def random_targets(skel: Skeleton, n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    lo = np.where(np.isfinite(skel.lower), skel.lower, -np.pi)
    hi = np.where(np.isfinite(skel.upper), skel.upper, np.pi)
    poses = np.where(skel.dof_mask, lo + (hi - lo) * rng.random((n, skel.n_bones, 3)), 0.0)
    tips = forward_kinematics(skel, poses).tips[:, -1]
    return poses, tips


def within_limits(skel: Skeleton, pose: np.ndarray) -> bool:
    m = skel.dof_mask
    return bool(np.all((pose >= skel.lower - 1e-12) | ~m) and np.all((pose <= skel.upper + 1e-12) | ~m))


# ----------------------------------------------------------------------------------------------- peers
def ikpy_chain(skel: Skeleton, kind: str) -> Any:
    from ikpy.chain import Chain
    from ikpy.link import OriginLink, URDFLink

    links: list[Any] = [OriginLink()]
    mask = [False]
    for j in range(skel.n_bones):
        axes = [skel.joint_axis[j]] if kind == "hinge" else [np.eye(3)[2], np.eye(3)[1], np.eye(3)[0]]
        for k, ax in enumerate(axes):
            comp = 0 if kind == "hinge" else 2 - k
            links.append(URDFLink(name=f"{skel.names[j]}_{k}",
                                  origin_translation=skel.offsets[j] if k == 0 else np.zeros(3),
                                  origin_orientation=np.zeros(3), rotation=np.asarray(ax, dtype=float),
                                  bounds=(float(skel.lower[j, comp]), float(skel.upper[j, comp]))))
            mask.append(True)
    links.append(URDFLink(name="tip", origin_translation=skel.extents[-1], origin_orientation=np.zeros(3),
                          joint_type="fixed"))
    mask.append(False)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return Chain(links, active_links_mask=mask)


def pin_model(skel: Skeleton, kind: str) -> Any:
    import pinocchio as pin

    model = pin.Model()
    parent = 0
    for j in range(skel.n_bones):
        placement = pin.SE3(np.eye(3), np.asarray(skel.offsets[j], dtype=float))
        if kind == "hinge":
            jm = pin.JointModelRZ() if skel.joint_axis[j, 2] > 0.5 else pin.JointModelRY()
            lo, hi = skel.lower[j, :1], skel.upper[j, :1]
        else:
            jm = pin.JointModelSphericalZYX()
            lo, hi = skel.lower[j, ::-1], skel.upper[j, ::-1]  # pinocchio's ZYX config is (z, y, x)
        parent = model.addJoint(parent, jm, placement, skel.names[j], np.full(jm.nv, 1e3), np.full(jm.nv, 1e3),
                                np.asarray(lo, dtype=float), np.asarray(hi, dtype=float))
        model.appendBodyToJoint(parent, pin.Inertia.Random(), pin.SE3.Identity())
    model.addFrame(pin.Frame("tip", parent, 0, pin.SE3(np.eye(3), np.asarray(skel.extents[-1], dtype=float)),
                             pin.FrameType.OP_FRAME))
    return model


def pin_dls(model: Any, data: Any, target: np.ndarray, q0: np.ndarray, it_max: int = 1000) -> tuple[np.ndarray, int]:
    import pinocchio as pin

    fid = model.getFrameId("tip")
    q = q0.copy()
    damp = 1e-6
    for i in range(it_max):
        pin.framesForwardKinematics(model, data, q)
        err = data.oMf[fid].translation - target
        if np.linalg.norm(err) < SUCCESS * 0.1:
            return q, i
        jac = pin.computeFrameJacobian(model, data, q, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)[:3]
        v = -jac.T @ np.linalg.solve(jac @ jac.T + damp * np.eye(3), err)
        q = pin.integrate(model, q, v)
        q = np.clip(q, model.lowerPositionLimit, model.upperPositionLimit)
    return q, it_max


# ----------------------------------------------------------------------------------------------- cases
def _percentiles(times: list[float]) -> tuple[float, float]:
    t = np.asarray(times) * 1e3
    return float(np.median(t)), float(np.percentile(t, 95))


def _timed(fn: Any) -> tuple[Any, float, float]:
    """(result, wall seconds, CPU seconds of this process).  On a loaded shared machine the wall time of a short
    call includes waiting for a core; the CPU time does not, so both are reported."""
    c0 = time.process_time()
    t0 = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t0, time.process_time() - c0


def _case(name: str, skel: Skeleton, kind: str, n: int, n_peer: int, rows: list[Row]) -> None:
    _, targets = random_targets(skel, n, seed=7 if kind == "hinge" else 8)
    tip = skel.names[-1]
    start = np.zeros((skel.n_bones, 3))
    # compile / load the kernels once and mark them ready, so that "auto" measures the compiled solver from the
    # first solve on (the backend policy would otherwise run numpy until the kernel pays for its loading)
    ik.solve(skel, {tip: targets[0]}, start, backend=WARM)
    times, cpu, ok, inlim, steps = [], [], 0, True, []
    for k in range(n):
        res, wall, c = _timed(lambda k=k: ik.solve(skel, {tip: targets[k]}, start))
        times.append(wall)
        cpu.append(c)
        ok += float(res.error) < SUCCESS
        inlim &= within_limits(skel, res.pose)
        steps.append(int(res.steps))
    med, p95 = _percentiles(times)
    cmed, cp95 = _percentiles(cpu)

    # ikpy
    peer_med = peer_cmed = peer_cp95 = None
    try:
        chain = ikpy_chain(skel, kind)
        q0 = np.zeros(len(chain.links))
        pt, pc, pok = [], [], 0
        for k in range(n_peer):
            sol, wall, c = _timed(lambda k=k: chain.inverse_kinematics(targets[k], initial_position=q0))
            pt.append(wall)
            pc.append(c)
            pok += np.linalg.norm(chain.forward_kinematics(sol)[:3, 3] - targets[k]) < SUCCESS
        peer_med, peer_p95 = _percentiles(pt)
        peer_cmed, peer_cp95 = _percentiles(pc)
        peer_rate = 100.0 * pok / n_peer
    except ImportError:
        peer_rate = peer_p95 = None  # type: ignore[assignment]
    rows.append(Row(f"{name}: success rate ({n} targets, 1e-4 m)", 100.0 * ok / n, "%", "ikpy", peer_rate,
                    higher_is_better=True, target=">= 99.5%, all within limits: " + ("yes" if inlim else "NO")))
    rows.append(Row(f"{name}: median time per solve", med, "ms", "ikpy", peer_med, target="<= 1 ms, >= 30x ikpy"))
    rows.append(Row(f"{name}: p95 time per solve", p95, "ms", "ikpy", peer_p95, target="<= 5 ms"))
    rows.append(Row(f"{name}: median CPU time per solve", cmed, "ms", "ikpy", peer_cmed, target="<= 1 ms"))
    rows.append(Row(f"{name}: p95 CPU time per solve", cp95, "ms", "ikpy", peer_cp95, target="<= 5 ms"))
    rows.append(Row(f"{name}: median / p95 DLS iterations", float(np.median(steps)), "steps",
                    target=f"p95 {np.percentile(steps, 95):.0f} steps"))

    # Pinocchio DLS loop
    try:
        import pinocchio as pin

        model = pin_model(skel, kind)
        data = model.createData()
        qp0 = pin.neutral(model)
        pt, pc, pok = [], [], 0
        for k in range(n_peer):
            (qs, _), wall, c = _timed(lambda k=k: pin_dls(model, data, targets[k], qp0))
            pt.append(wall)
            pc.append(c)
            pin.framesForwardKinematics(model, data, qs)
            pok += np.linalg.norm(data.oMf[model.getFrameId("tip")].translation - targets[k]) < SUCCESS
        pm, pp = _percentiles(pt)
        rows.append(Row(f"{name}: median time per solve", med, "ms", "pinocchio DLS loop", pm))
        rows.append(Row(f"{name}: p95 time per solve", p95, "ms", "pinocchio DLS loop", pp))
        pcm, pcp = _percentiles(pc)
        rows.append(Row(f"{name}: median CPU time per solve", cmed, "ms", "pinocchio DLS loop", pcm))
        rows.append(Row(f"{name}: p95 CPU time per solve", cp95, "ms", "pinocchio DLS loop", pcp))
        rows.append(Row(f"{name}: success rate", 100.0 * ok / n, "%", "pinocchio DLS loop", 100.0 * pok / n_peer,
                        higher_is_better=True))
    except ImportError:
        pass

    # batched: all targets in one call
    for par in (False, True):
        ik.solve(skel, {tip: targets[:8]}, start, parallel=par)
        best_wall = best_cpu = np.inf
        for _ in range(3):
            res, wall, c = _timed(lambda par=par: ik.solve(skel, {tip: targets}, start, parallel=par))
            best_wall, best_cpu = min(best_wall, wall), min(best_cpu, c)
        okb = float(np.mean(res.error < SUCCESS)) * 100
        label = "2 threads" if par else "1 thread"
        rows.append(Row(f"{name}: batched solves/s, {label} ({n} in one call, {okb:.1f}% ok)", n / best_wall,
                        "solves/s", "ikpy", None if peer_med is None else 1e3 / peer_med, higher_is_better=True,
                        target=">= 20,000/s"))
        if not par:
            rows.append(Row(f"{name}: batched solves per CPU-second, 1 thread", n / best_cpu, "solves/s",
                            "ikpy", None if peer_cmed is None else 1e3 / peer_cmed, higher_is_better=True,
                            target=">= 20,000/s"))

    # lecture mode: backtracking gradient descent, iteration counts
    nl = min(n, 100)
    resg = ik.solve(skel, {tip: targets[:nl]}, start, method="gradient", backtracking=True, steps=5000)
    rows.append(Row(f"{name}: lecture backtracking GD median iterations ({nl} targets, "
                    f"{100 * float(np.mean(resg.error < SUCCESS)):.0f}% ok)", float(np.median(resg.steps)), "steps"))


def cmu_skeleton() -> tuple[Skeleton, Any]:
    """The 31-joint CMU skeleton from cmu_02_01.bvh via animkit's BVH reader, else a hand-built 31-joint tree."""
    try:
        import animkit

        scene = animkit.load(BVH)
        return scene.skeleton, scene
    except Exception:
        names, parents, offs = [], [], []

        def add(name: str, parent: int, off: tuple[float, float, float]) -> int:
            names.append(name)
            parents.append(parent)
            offs.append(off)
            return len(names) - 1

        hips = add("Hips", -1, (0, 0, 0))
        for side, sx in (("Left", 1.0), ("Right", -1.0)):
            a = add(f"{side}HipJoint", hips, (0, 0, 0))
            a = add(f"{side}UpLeg", a, (1.65 * sx, -1.8, 0.8))
            a = add(f"{side}Leg", a, (2.6 * sx, -7.1, 0))
            a = add(f"{side}Foot", a, (0, -7.5, 0))
            a = add(f"{side}ToeBase", a, (0, -0.6, 2.0))
        a = add("LowerBack", hips, (0, 0, 0))
        a = add("Spine", a, (0, 2.0, -0.1))
        a = spine1 = add("Spine1", a, (0, 2.0, 0.05))
        a = add("Neck", spine1, (0, 2.0, 0))
        a = add("Neck1", a, (0, 1.6, 0.2))
        add("Head", a, (0, 1.6, 0.1))
        for side, sx in (("Left", 1.0), ("Right", -1.0)):
            a = add(f"{side}Shoulder", spine1, (0, 0, 0))
            a = add(f"{side}Arm", a, (3.0 * sx, 1.8, 0))
            a = add(f"{side}ForeArm", a, (5.0 * sx, 0, 0))
            a = hand = add(f"{side}Hand", a, (3.4 * sx, 0, 0))
            add(f"{side}FingerBase", hand, (0.6 * sx, 0, 0))
            a = add(f"{side}HandIndex1", hand, (0.5 * sx, 0, 0))
            add(f"{side}HandThumb", hand, (0.4 * sx, 0, 0.4))
        names_t = names[:31]
        return Skeleton.from_arrays(names_t, parents[:31], np.array(offs[:31]) * 0.9), None


def _full_body(n_frames: int, rows: list[Row]) -> None:
    """Hands and feet of real mocap frames as 4 handles; each frame solved from the previous solution."""
    skel, scene = cmu_skeleton()
    names = list(skel.names)

    def pick(*cands: str) -> str:
        for c in cands:
            if c in names:
                return c
        raise KeyError(cands)

    eff = [pick("LeftHand", "lhand"), pick("RightHand", "rhand"), pick("LeftFoot", "lfoot"),
           pick("RightFoot", "rfoot")]
    idx = [names.index(e) for e in eff]
    if scene is not None:
        motion = scene.extras["motion"]
        poses = motion.rotations[1: n_frames + 1]          # frame 0 of the CMU conversions is a T-pose
        trans = None if motion.translations is None else motion.translations[1: n_frames + 1]
        src = "cmu_02_01.bvh frames"
    else:
        rng = np.random.default_rng(3)
        poses = np.where(skel.dof_mask, rng.uniform(-0.6, 0.6, (n_frames, skel.n_bones, 3)), 0.0)
        trans = None
        src = "hand-built tree, random poses"
    n_frames = poses.shape[0]
    fk = forward_kinematics(skel, poses, trans)
    targets = fk.tips[:, idx]
    size = float(np.linalg.norm(skel.offsets, axis=-1).sum())
    warm = np.zeros((skel.n_bones, 3))
    warm_t = None if trans is None else np.zeros((skel.n_bones, 3))
    ik.solve(skel, {e: targets[0, k] for k, e in enumerate(eff)}, warm, translations=warm_t, backend=WARM)
    times, cpu, oks = [], [], 0
    for f in range(n_frames):
        res, wall, c = _timed(lambda f=f, warm=warm, warm_t=warm_t: ik.solve(
            skel, {e: targets[f, k] for k, e in enumerate(eff)}, warm, translations=warm_t))
        times.append(wall)
        cpu.append(c)
        oks += float(res.error) < 1e-4 * size
        warm = res.pose
        warm_t = res.translations
    med, p95 = _percentiles(times)
    rows.append(Row(f"full body {skel.n_bones} joints ({src}), 4 handles: median time per frame "
                    f"({n_frames} frames, {100 * oks / n_frames:.0f}% within 1e-4 of rig size)", med, "ms",
                    target="<= 5 ms"))
    rows.append(Row("full body: p95 time per frame", p95, "ms", target="<= 5 ms"))
    cm, cp = _percentiles(cpu)
    rows.append(Row("full body: median / p95 CPU time per frame", cm, "ms", target=f"p95 {cp:.3f} ms"))
    from animkit.ik.animate import animate

    tt = np.arange(n_frames) / 120.0
    keys = {e: {"times": tt, "values": targets[:, k], "kind": "linear"} for k, e in enumerate(eff)}
    animate(skel, keys, times=tt[:2])
    t0 = time.perf_counter()
    anim = animate(skel, keys, times=tt)
    dt = time.perf_counter() - t0
    rows.append(Row(f"full body: ik.animate, {n_frames} frames in one call "
                    f"({100 * float(np.mean(anim.result.converged)):.0f}% converged)", 1e3 * dt / n_frames,
                    "ms/frame"))


def run(quick: bool = False) -> list[Row]:
    rows: list[Row] = []
    n = 100 if quick else 1000
    n_peer = 10 if quick else 50
    _case("7-DoF arm", arm_skeleton(), "hinge", n, n_peer, rows)
    _case("21-DoF ball chain", ball_chain_skeleton(), "ball", n, n_peer, rows)
    _full_body(30 if quick else 200, rows)
    return rows


if __name__ == "__main__":
    from _common import print_table

    print_table("ik", run(quick="--quick" in sys.argv))
