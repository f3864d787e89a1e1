"""The costs behind the backend policy, measured: ``import numba``, numba's runtime start (what the first compiled
kernel of a process costs beyond its own load), and for every compiled kernel family (``animkit.backend.Kernel``
declared beside its call site) the numpy and numba seconds per unit of work, the cold compile time and the load
time from numba's disk cache, next to the figures the code declares.

Per-unit times are best-of-N in this process on representative sizes (the unit is the call site's: joint
transforms for FK, problems x DoFs for DLS, vertex-frames for skinning, vertex x bone pairs for capsule weights,
query x component for splines, channel x frame for clips, bytes of frame text for the BVH reader; the two dynamics kernels count their own work, see
``benchmarks/bench_dynamics.py`` for their per-step figures).  Compile and load times are measured in fresh
processes, each the median of a few: the first call's time minus one run of the kernel, with an empty
``NUMBA_CACHE_DIR`` (cold) and with the cache that run filled (warm), once as the first compiled kernel of the
process and once after another family's kernel was loaded (the difference is numba's runtime start, paid once per
process).
"""

from __future__ import annotations

import os
import shutil
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

from _common import Row, best_time

HERE = Path(__file__).resolve().parent
BVH = HERE.parent / "tests" / "data" / "bvh" / "cmu_02_01.bvh"

# one workload per kernel family: (setup code, the call, units of work of that call or None)
SETUP = f"""
import numpy as np
from animkit.io.bvh import read_bvh
d = read_bvh({str(BVH)!r})
sk, m = d.skeleton, d.motion
"""
_SKIN = ("rng = np.random.default_rng(0); V, F = 5000, {F}\n"
         "verts = rng.normal(size=(V, 3)); sw = SkinWeights(rng.integers(0, 31, (V, 4)), rng.random((V, 4)), 31)\n"
         "from animkit.rig import forward_kinematics\n"
         "mats = forward_kinematics(sk, m.rotations[:F], m.translations[:F], backend='numpy').pose_from_bind")
WORKLOADS: dict[str, tuple[str, str, str | None]] = {
    "rig.fk": ("F = 20000; idx = np.arange(F) % m.n_frames; P = m.rotations[idx]; T = m.translations[idx]\n"
               "from animkit.rig import forward_kinematics",
               "forward_kinematics(sk, P, T, backend=B)", "F * sk.n_bones"),
    "ik.dls": ("import animkit.ik as ik\nfrom animkit.rig import forward_kinematics\n"
               "fk = forward_kinematics(sk, m.rotations[100], m.translations[100], backend='numpy')\n"
               "eff = [sk.index(n) for n in ('LeftHand', 'RightHand', 'LeftFoot', 'RightFoot')]\n"
               "h = {e: fk.tips[e] + 0.05 for e in eff}",
               "ik.solve(sk, h, m.rotations[90], translations=m.translations[90], backend=B)",
               "sk.dofs.n_dofs"),  # one problem x its DoFs
    "skinning.lbs": ("from animkit.skinning import SkinWeights, linear_blend_skinning\n" + _SKIN.format(F=100),
                     "linear_blend_skinning(verts, sw, mats, backend=B)", "V * F"),
    "skinning.dqs": ("from animkit.skinning import SkinWeights, dual_quaternion_skinning\n" + _SKIN.format(F=20),
                     "dual_quaternion_skinning(verts, sw, mats, backend=B)", "V * F"),
    "skinning.capsule": ("from animkit.skinning import capsule_weights\nfrom animkit.rig import forward_kinematics\n"
                         "fk = forward_kinematics(sk, sk.zero_pose(), backend='numpy')\n"
                         "rng = np.random.default_rng(0); V = 20000\n"
                         "lo, hi = fk.positions.min(0), fk.positions.max(0)\n"
                         "verts = lo + (hi - lo) * rng.random((V, 3))",
                         "capsule_weights(verts, fk.positions, fk.tips, 3.0, fallback='none', backend=B)",
                         "V * sk.n_bones"),
    "splines.ppoly": ("from animkit.splines import make\nkeys = np.arange(1000.0)\n"
                      "s = make('natural', keys, np.sin(keys / 7.0)); q = np.linspace(0.0, 999.0, 1_000_000)",
                      "s(q, backend=B)", "q.size"),
    "animation.packed": ("from animkit.animation import clip_from_motion\nclip = clip_from_motion(m)\n"
                         "times = np.linspace(0.0, clip.duration, 1000)",
                         "clip.sample(times, backend=B)", "times.size * len(clip.channels)"),
    "io.bvh_frames": ("import tempfile\nfrom pathlib import Path\n"
                      f"text = Path({str(BVH)!r}).read_text()\nhead, frames = text.split('Frame Time:', 1)\n"
                      "ft, body = frames.split('\\n', 1)\nrep = 40; n = body.count('\\n') * rep\n"
                      "big = head.replace('Frames: 344', f'Frames: {n}') + 'Frame Time:' + ft + '\\n' + body * rep\n"
                      "tmp = Path(tempfile.mkdtemp()) / 'big.bvh'; tmp.write_text(big)\n"
                      "nbytes = len(body.encode()) * rep",
                      "read_bvh(tmp, backend=B)", "nbytes"),
    "dynamics.springbone": ("from animkit.characters import default_character\nfrom animkit.rig import Motion\n"
                            "from animkit.dynamics import simulate_spring_bones\nch = default_character()\n"
                            "pose = np.zeros((24, ch.skeleton.n_bones, 3))\n"
                            "pose[:, ch.skeleton.index('neck'), 1] = np.linspace(0, 0.6, 24)\n"
                            "mo = Motion.from_arrays(ch.skeleton, pose, frame_time=1 / 24)",
                            "simulate_spring_bones(ch.springs, mo, backend=B)", None),
    "dynamics.xpbd": ("from animkit.dynamics import Gravity, ParticleSystem, Pin, cloth_grid\n"
                      "pos, dc = cloth_grid(40, 40, 0.01)\n"
                      "system = ParticleSystem(np.full(len(pos), 1e-3), [Gravity()], [Pin([0, 39]), dc])\n"
                      "state = system.state(pos)",
                      "system.step(state, 1 / 60, substeps=2, backend=B)", None),
}
# the kernel loaded first in the "after another kernel" runs (from a module the measured family does not use)
_PRELOAD = {"skinning.lbs": "rig.fk", "skinning.dqs": "rig.fk", "skinning.capsule": "rig.fk"}
_PROBE = """
import sys, time, warnings
warnings.simplefilter("ignore")
{setup}
B = "numba"
t0 = time.perf_counter(); import numba; t1 = time.perf_counter()
{pre}
t2 = time.perf_counter()
{call}
t3 = time.perf_counter()
print(t1 - t0, t3 - t2)
"""


def _declared() -> dict[str, object]:
    from animkit.animation._packed import KERNEL as PACKED_KERNEL
    from animkit.dynamics.particles import XPBD_KERNEL
    from animkit.dynamics.springbone import SPRING_KERNEL
    from animkit.ik.solvers.dls import DLS_KERNEL
    from animkit.io._bvh_read import FRAMES_KERNEL
    from animkit.rig.fk import FK_KERNEL
    from animkit.skinning.dqs import DQS_KERNEL
    from animkit.skinning.lbs import LBS_KERNEL
    from animkit.skinning.weights import CAPSULE_KERNEL
    from animkit.splines.ppoly import KERNEL as PPOLY_KERNEL

    kernels = (FK_KERNEL, DLS_KERNEL, LBS_KERNEL, DQS_KERNEL, CAPSULE_KERNEL, PPOLY_KERNEL, PACKED_KERNEL,
               FRAMES_KERNEL, SPRING_KERNEL, XPBD_KERNEL)
    return {k.name: k for k in kernels}


def _fresh_process(name: str, cache: Path, preload: Path | None = None) -> tuple[float, float]:
    """(``import numba`` seconds, first-call seconds) in a new process with numba's cache in ``cache``;
    ``preload``: a cache holding the kernels loaded first (copied in), so that they load, not compile."""
    setup, call, _ = WORKLOADS[name]
    pre = ""
    if preload is not None:
        other = _PRELOAD.get(name, "skinning.lbs")
        setup = setup + "\n" + WORKLOADS[other][0]
        pre = WORKLOADS[other][1]
        shutil.copytree(preload, cache, dirs_exist_ok=True)
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache)}
    env.pop("ANIMKIT_BACKEND", None)
    code = _PROBE.format(setup=SETUP + setup, pre=pre, call=call)
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    imp, first = (float(x) for x in out.stdout.split())
    return imp, first


def run(quick: bool = False) -> list[Row]:
    from animkit import backend

    rows: list[Row] = []
    if not backend.numba_available():
        return [Row("backend costs: numba not installed", 0.0, "-")]
    declared = _declared()
    rep = 2 if quick else 5
    fresh = 1 if quick else 3
    imports: list[float] = []
    starts: list[float] = []
    per_kernel: list[Row] = []
    pre_cache = Path(tempfile.mkdtemp(prefix="animkit-bench-backend-pre-"))
    for other in set(_PRELOAD.values()) | {"skinning.lbs"}:  # compile the preloaded kernels once
        _fresh_process(other, pre_cache)
    for name, (setup, call, units) in WORKLOADS.items():
        ns: dict[str, object] = {}
        exec(SETUP + setup, ns)
        k = declared[name]
        run_s = 0.0
        if units is not None:
            work = float(eval(units, ns))
            per = {}
            for be in ("numpy", "numba"):
                ns["B"] = be
                code = compile(call, name, "eval")
                per[be] = best_time(lambda ns=ns, code=code: eval(code, ns), repeat=rep) / work
            run_s = per["numba"] * work
            per_kernel += [
                Row(f"{name}: numpy seconds per unit ({units} = {work:.0f})", per["numpy"], "s", "declared",
                    k.numpy_seconds),  # type: ignore[attr-defined]
                Row(f"{name}: numba seconds per unit", per["numba"], "s", "declared", k.numba_seconds),  # type: ignore[attr-defined]
            ]
        else:  # one run of the compiled kernel, warm, to subtract from the first calls
            ns["B"] = "numba"
            code = compile(call, name, "eval")
            run_s = best_time(lambda ns=ns, code=code: eval(code, ns), repeat=rep)
        colds, firsts, afters = [], [], []
        for _ in range(fresh):
            with tempfile.TemporaryDirectory(prefix="animkit-bench-backend-") as td:
                imp, cold = _fresh_process(name, Path(td))
                imports.append(imp)
                colds.append(cold)
                imp, first = _fresh_process(name, Path(td))
                imports.append(imp)
                firsts.append(first)
                _, after = _fresh_process(name, Path(td), preload=pre_cache)
                afters.append(after)
        cold, first, after = (statistics.median(x) for x in (colds, firsts, afters))
        start = max(first - after, 0.0)
        starts.append(start)
        per_kernel += [
            Row(f"{name}: compile cold, beyond the runtime start", max(cold - start - run_s, 0.0), "s", "declared",
                k.compile_seconds),  # type: ignore[attr-defined]
            Row(f"{name}: load from numba's cache, after another kernel", max(after - run_s, 0.0), "s",
                "declared", k.load_seconds),  # type: ignore[attr-defined]
            Row(f"{name}: load as the first kernel of a process (runtime start {start:.2f} s included)",
                max(first - run_s, 0.0), "s", "declared load + runtime start",
                k.load_seconds + backend.RUNTIME_SECONDS),  # type: ignore[attr-defined]
        ]
    shutil.rmtree(pre_cache, ignore_errors=True)
    rows.append(Row(f"import numba (median of {len(imports)} fresh processes)", statistics.median(imports), "s",
                    "declared IMPORT_SECONDS", backend.IMPORT_SECONDS))
    rows.append(Row(f"numba's runtime start, first kernel of a process (median over {len(starts)} families)",
                    statistics.median(starts), "s", "declared RUNTIME_SECONDS", backend.RUNTIME_SECONDS))
    return rows + per_kernel


if __name__ == "__main__":  # pragma: no cover
    from _common import print_table

    print_table("backend", run(quick="--quick" in sys.argv))
