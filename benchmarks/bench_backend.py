"""The costs behind the backend policy, measured: for every compiled kernel family (``animkit.backend.Kernel``
declared beside its call site) the numpy and numba seconds per unit of work, the cold compile time and the load
time from numba's disk cache, next to the figures the code declares.

Per-unit times are best-of-N in this process on representative sizes (the unit is the call site's: joint
transforms for FK, problems x DoFs for DLS, vertex-frames for skinning, vertex x bone pairs for capsule weights).
Compile and load times are measured in fresh processes: the first call's time minus ``import numba``, with an
empty ``NUMBA_CACHE_DIR`` (cold) and with the cache that run filled (warm).
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from pathlib import Path

from _common import Row, best_time

HERE = Path(__file__).resolve().parent
BVH = HERE.parent / "tests" / "data" / "bvh" / "cmu_02_01.bvh"

# one workload per kernel family: (setup code, the call, units of work of that call)
SETUP = f"""
import numpy as np
from animkit.io.bvh import read_bvh
BVH_PATH = {str(BVH)!r}
d = read_bvh(BVH_PATH)
sk, m = d.skeleton, d.motion
"""
WORKLOADS = {
    "rig.fk": ("F = 20000; idx = np.arange(F) % m.n_frames; P = m.rotations[idx]; T = m.translations[idx]\n"
               "from animkit.rig import forward_kinematics",
               "forward_kinematics(sk, P, T, backend=B)", "F * sk.n_bones"),
    "ik.dls": ("import animkit.ik as ik\nfrom animkit.rig import forward_kinematics\n"
               "fk = forward_kinematics(sk, m.rotations[100], m.translations[100])\n"
               "eff = [sk.index(n) for n in ('LeftHand', 'RightHand', 'LeftFoot', 'RightFoot')]\n"
               "h = {e: fk.tips[e] + 0.05 for e in eff}",
               "ik.solve(sk, h, m.rotations[90], translations=m.translations[90], backend=B)",
               "sk.dofs.n_dofs"),  # one problem x its DoFs
    "skinning.lbs": ("from animkit.skinning import SkinWeights, linear_blend_skinning\n"
                     "rng = np.random.default_rng(0); V, F = 5000, 100\n"
                     "verts = rng.normal(size=(V, 3)); sw = SkinWeights(rng.integers(0, 31, (V, 4)), "
                     "rng.random((V, 4)), 31)\n"
                     "from animkit.rig import forward_kinematics\n"
                     "mats = forward_kinematics(sk, m.rotations[:F], m.translations[:F]).pose_from_bind",
                     "linear_blend_skinning(verts, sw, mats, backend=B)", "V * F"),
    "skinning.dqs": ("from animkit.skinning import SkinWeights, dual_quaternion_skinning\n"
                     "rng = np.random.default_rng(0); V, F = 5000, 20\n"
                     "verts = rng.normal(size=(V, 3)); sw = SkinWeights(rng.integers(0, 31, (V, 4)), "
                     "rng.random((V, 4)), 31)\n"
                     "from animkit.rig import forward_kinematics\n"
                     "mats = forward_kinematics(sk, m.rotations[:F], m.translations[:F]).pose_from_bind",
                     "dual_quaternion_skinning(verts, sw, mats, backend=B)", "V * F"),
    "skinning.capsule": ("from animkit.skinning import capsule_weights\nfrom animkit.rig import forward_kinematics\n"
                         "fk = forward_kinematics(sk, sk.zero_pose())\nrng = np.random.default_rng(0); V = 20000\n"
                         "lo, hi = fk.positions.min(0), fk.positions.max(0)\n"
                         "verts = lo + (hi - lo) * rng.random((V, 3))",
                         "capsule_weights(verts, fk.positions, fk.tips, 3.0, fallback='none', backend=B)",
                         "V * sk.n_bones"),
    "io.bvh_frames": ("import pathlib, re, tempfile\nfrom animkit.io.bvh import read_bvh\n"
                      "raw = pathlib.Path(BVH_PATH).read_bytes(); i = raw.index(b'\\n', raw.index(b'Frame Time')) + 1\n"
                      "body = raw[i:].rstrip() + b'\\n'; n = int(re.search(rb'Frames:\\s*(\\d+)', raw).group(1))\n"
                      "head = re.sub(rb'Frames:\\s*\\d+', b'Frames: %d' % (30 * n), raw[:i])\n"
                      "big = pathlib.Path(tempfile.gettempdir()) / 'animkit-bench-backend-frames.bvh'\n"
                      "big.write_bytes(head + 30 * body); nbytes = 30 * len(body)",
                      "read_bvh(big, backend=B)", "nbytes"),  # bytes of frame text (the whole read)
}
_PROBE = """
import sys, time, warnings
warnings.simplefilter("ignore")
{setup}
B = "numba"
t0 = time.perf_counter(); import numba; t1 = time.perf_counter()
{call}
t2 = time.perf_counter()
print(t1 - t0, t2 - t1)
"""


def _declared() -> dict[str, object]:
    from animkit.ik.solvers.dls import DLS_KERNEL
    from animkit.io._bvh_read import FRAMES_KERNEL
    from animkit.rig.fk import FK_KERNEL
    from animkit.skinning.dqs import DQS_KERNEL
    from animkit.skinning.lbs import LBS_KERNEL
    from animkit.skinning.weights import CAPSULE_KERNEL

    return {k.name: k for k in (FK_KERNEL, DLS_KERNEL, LBS_KERNEL, DQS_KERNEL, CAPSULE_KERNEL, FRAMES_KERNEL)}


def _fresh_process(name: str, cache: Path) -> tuple[float, float]:
    setup, call, _ = WORKLOADS[name]
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache)}
    env.pop("ANIMKIT_BACKEND", None)
    code = _PROBE.format(setup=SETUP + setup, call=call)
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    imp, first = (float(x) for x in out.stdout.split())
    return imp, first


def run(quick: bool = False) -> list[Row]:
    from animkit.backend import numba_available

    rows: list[Row] = []
    if not numba_available():
        return [Row("backend costs: numba not installed", 0.0, "-")]
    declared = _declared()
    rep = 2 if quick else 5
    for name, (setup, call, units) in WORKLOADS.items():
        ns: dict[str, object] = {}
        exec(SETUP + setup, ns)
        work = float(eval(units, ns))
        per = {}
        for be in ("numpy", "numba"):
            ns["B"] = be
            code = compile(call, name, "eval")
            per[be] = best_time(lambda ns=ns, code=code: eval(code, ns), repeat=rep) / work
        with tempfile.TemporaryDirectory(prefix="animkit-bench-backend-") as td:
            imp, cold = _fresh_process(name, Path(td))
            _, warm = _fresh_process(name, Path(td))
        k = declared[name]
        # a first call also runs the kernel once: subtract that to leave the compile / load time
        run_s = per["numba"] * work
        rows += [
            Row(f"{name}: numpy seconds per unit ({units} = {work:.0f})", per["numpy"], "s", "declared",
                k.numpy_seconds),  # type: ignore[attr-defined]
            Row(f"{name}: numba seconds per unit", per["numba"], "s", "declared", k.numba_seconds),  # type: ignore[attr-defined]
            Row(f"{name}: compile cold (first call minus one run)", max(cold - run_s, 0.0), "s", "declared",
                k.compile_seconds),  # type: ignore[attr-defined]
            Row(f"{name}: load from numba's cache (import numba {imp:.2f} s apart)", max(warm - run_s, 0.0), "s",
                "declared", k.load_seconds),  # type: ignore[attr-defined]
        ]
    return rows


if __name__ == "__main__":  # pragma: no cover
    from _common import print_table

    print_table("backend", run(quick="--quick" in sys.argv))
