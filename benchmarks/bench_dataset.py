"""Datasets: BVH loading, the bake, and ``animkit batch`` on Dask, against pybvh and a shell loop of ``animkit bake``.

Files are generated here: the 45,110-frame BVH is CMU 01_03 repeated ten times (34 MB); the batch folder holds 100
clips cut from the CMU files (1,000 frames each, 31 joints); the memory check of issue #11 writes a 200-joint x
100,000-frame BVH (446 MB; full runs only).

Peers, in the same run: pybvh (``read_bvh_file``, ``joint_positions``, ``read_bvh_directory`` +
``batch_to_numpy``), and ``animkit bake`` called once per file from a shell loop.  Memory is the peak resident size
of a fresh process minus its size after the imports (``ru_maxrss``), against the file size.  The machine is
shared: the 1-minute load average is printed with the table; compare ratios, not absolute times.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

from _common import Row, best_time

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
TESTS_BVH = ROOT / "tests" / "data" / "bvh"
SHARED_BVH = ROOT.parent / "shared" / "data" / "bvh"
SRC = ROOT / "src"


def _env() -> dict[str, str]:
    e = dict(os.environ)
    e["PYTHONPATH"] = os.pathsep.join([str(SRC), e.get("PYTHONPATH", "")])
    return e


def repeated(src: Path, dst: Path, times: int) -> Path:
    data = src.read_bytes()
    i = data.index(b"MOTION")
    head, motion = data[:i], data[i:].split(b"\n")
    frames = [ln for ln in motion[3:] if ln.strip()]
    with open(dst, "wb") as fh:
        fh.write(head + b"MOTION\nFrames: %d\n" % (len(frames) * times) + motion[2] + b"\n")
        for _ in range(times):
            fh.write(b"\n".join(frames) + b"\n")
    return dst


def big_bvh(dst: Path, joints: int = 200, frames: int = 100_000) -> Path:
    """A tree of ``joints`` joints (a spine with limbs), ``frames`` frames of varied 6-decimal angles (~446 MB)."""
    rng = np.random.default_rng(0)
    lines = ["HIERARCHY", "ROOT j0", "{", "\tOFFSET 0 0 0",
             "\tCHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation"]
    depth = 1
    for k in range(1, joints):
        lines += ["\t" * depth + f"JOINT j{k}", "\t" * depth + "{", "\t" * (depth + 1) + "OFFSET 0 1.5 0.25",
                  "\t" * (depth + 1) + "CHANNELS 3 Zrotation Yrotation Xrotation"]
        depth += 1
        if k % 20 == 0:  # close the limb: next joints hang off the root again
            lines += ["\t" * (depth) + "End Site", "\t" * depth + "{", "\t" * (depth + 1) + "OFFSET 0 1 0",
                      "\t" * depth + "}"]
            for d in range(depth - 1, 0, -1):
                lines.append("\t" * d + "}")
            depth = 1
    lines += ["\t" * depth + "End Site", "\t" * depth + "{", "\t" * (depth + 1) + "OFFSET 0 1 0", "\t" * depth + "}"]
    for d in range(depth - 1, -1, -1):
        lines.append("\t" * d + "}")
    C = 6 + 3 * (joints - 1)
    block = rng.uniform(-99.0, 99.0, (500, C))
    text = "\n".join(" ".join(f"{v:.3f}" for v in row) for row in block) + "\n"
    with open(dst, "w") as fh:
        fh.write("\n".join(lines) + f"\nMOTION\nFrames: {frames}\nFrame Time: 0.008333\n")
        for _ in range(frames // 500):
            fh.write(text)
    return dst


_PROBE = r"""
import json, resource, sys, time, warnings
warnings.simplefilter("ignore")
kind, path, trace = sys.argv[1], sys.argv[2], sys.argv[3] == "trace"
if kind == "animkit":
    import animkit, animkit.io.bvh  # imports first: the baseline
    def go():
        return animkit.load(path).motion.n_frames
elif kind == "read_bvh":
    from animkit.io.bvh import read_bvh
    def go():
        return read_bvh(path).motion.n_frames
else:
    import pybvh
    def go():
        return pybvh.read_bvh_file(path, world_up="+y").frame_count
import tracemalloc
base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
if trace:  # a first call traced from the start (a second call could import numba: the policy switches)
    tracemalloc.start()
t0 = time.perf_counter()
n = go()
dt = time.perf_counter() - t0
traced = tracemalloc.get_traced_memory()[1] if trace else 0
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
print(json.dumps({"seconds": dt, "frames": n, "rss_mib": (peak - base) / 1024.0, "traced_mib": traced / 2**20}))
"""


def fresh(kind: str, path: Path) -> dict[str, float]:
    """Seconds of one call in a fresh process, and in another fresh process its peak traced memory."""
    def probe(mode: str) -> dict[str, float]:
        out = subprocess.run([sys.executable, "-c", _PROBE, kind, str(path), mode], env=_env(), capture_output=True,
                             text=True, check=True)
        return dict(json.loads(out.stdout.strip().splitlines()[-1]))

    timed = probe("time")
    timed["traced_mib"] = probe("trace")["traced_mib"]
    return timed


def clips_folder(folder: Path, n: int, frames: int) -> list[Path]:
    from animkit.io.bvh import read_bvh, write_bvh

    folder.mkdir(parents=True, exist_ok=True)
    srcs = [p for p in sorted(SHARED_BVH.glob("cmu_*.bvh")) if "131" not in p.name] or sorted(TESTS_BVH.glob("*.bvh"))
    datas = [read_bvh(p) for p in srcs]
    datas = [d for d in datas if d.motion.n_frames > frames + 40] or datas
    datas = [d for d in datas if d.skeleton.names == datas[0].skeleton.names]  # one skeleton (pybvh stacks)
    out = []
    for k in range(n):
        d = datas[k % len(datas)]
        F = min(frames, d.motion.n_frames - 40)
        p = folder / f"clip_{k:03d}.bvh"
        write_bvh(p, d.with_motion(d.motion.take(np.arange(F) + (k // len(datas)) % 40)))
        out.append(p)
    return out


def run(quick: bool = False) -> list[Row]:
    warnings.simplefilter("ignore")
    import pybvh

    from animkit.io.bake import BakeOptions, bake_file
    from animkit.io.batch import run_batch, usable_cores
    from animkit.io.bvh import read_bvh

    rows: list[Row] = []
    tmp = Path(tempfile.mkdtemp(prefix="animkit-bench-dataset-"))
    load0 = os.getloadavg()[0]
    try:
        src = SHARED_BVH / "cmu_01_03.bvh"
        if not src.exists():
            src = TESTS_BVH / "cmu_131_01_max.bvh"
        big = repeated(src, tmp / "big45k.bvh", 2 if quick else 10)
        size_mib = big.stat().st_size / 2**20
        n_frames = read_bvh(big).motion.n_frames

        # ---- one-shot loads in fresh processes (what a user's script pays), and memory
        a = min((fresh("animkit", big) for _ in range(1 if quick else 3)), key=lambda r: r["seconds"])
        p = min((fresh("pybvh", big) for _ in range(1 if quick else 3)), key=lambda r: r["seconds"])
        rows.append(Row(f"animkit.load, {n_frames}-frame BVH ({size_mib:.0f} MB), fresh process", a["seconds"], "s",
                        "pybvh.read_bvh_file", p["seconds"], target="no slower than pybvh"))
        rows.append(Row("  peak allocated memory of that load (tracemalloc)", a["traced_mib"], "MiB",
                        "pybvh.read_bvh_file", p["traced_mib"], target=f"<= 3x file = {3 * size_mib:.0f} MiB"))
        rows.append(Row("  peak resident growth of that load (ru_maxrss)", a["rss_mib"], "MiB",
                        "pybvh.read_bvh_file", p["rss_mib"]))
        rows.append(Row("  peak allocated memory / file size", a["traced_mib"] / size_mib, "x", target="<= 3"))

        # ---- the same in one process, steady state (the compiled parser once it pays: animkit.backend)
        import animkit

        t_ak = best_time(lambda: animkit.load(big), repeat=5)  # the parser policy switches after the first calls
        t_pb = best_time(lambda: pybvh.read_bvh_file(big, world_up="+y"), repeat=3)
        rows.append(Row("animkit.load, same file, warm process", t_ak, "s", "pybvh.read_bvh_file", t_pb,
                        target="no slower than pybvh"))
        t_np = best_time(lambda: read_bvh(big, backend="numpy"), repeat=3)
        rows.append(Row("  read_bvh, numpy parser only", t_np, "s", "pybvh.read_bvh_file", t_pb))

        # ---- parse + FK + write positions, one worker
        out = tmp / "pos.npz"
        opts = BakeOptions()
        t_bake = best_time(lambda: bake_file(big, out, opts), repeat=3)

        def pybvh_positions() -> None:
            b = pybvh.read_bvh_file(big, world_up="+y")
            np.savez(tmp / "pb.npz", positions=np.asarray(b.joint_positions(), dtype=np.float32))

        t_pbp = best_time(pybvh_positions, repeat=2)
        rows.append(Row("parse + FK + write positions, 31 joints, 1 worker", n_frames / t_bake, "frames/s",
                        "pybvh read + joint_positions + savez", n_frames / t_pbp, higher_is_better=True,
                        target=">= 40,000 frames/s"))

        # ---- batch over 100 clips vs a shell loop of `animkit bake`
        n_clips = 20 if quick else 100
        files = clips_folder(tmp / "clips", n_clips, 1000)
        frames_total = sum(read_bvh(f).motion.n_frames for f in files)
        n_shell = 5 if quick else 20
        t0 = time.perf_counter()
        for f in files[:n_shell]:
            subprocess.run(["animkit", "bake", str(f), "--out", str(tmp / "shell.npz"), "--quiet"], env=_env(),
                           check=True)
        t_shell = (time.perf_counter() - t0) * n_clips / n_shell
        times = {}
        cores = usable_cores()
        for w in sorted({1, 2, cores}):
            shutil.rmtree(tmp / f"out{w}", ignore_errors=True)
            res = run_batch([tmp / "clips"], tmp / f"out{w}", opts, workers=w)
            assert not res.failed
            times[w] = res.seconds
        t2 = times.get(2, times[cores])
        rows.append(Row(f"batch, {n_clips} clips x 1000 frames, 2 workers (cluster start-up included)", t2, "s",
                        f"shell loop of animkit bake ({n_shell} timed, scaled to {n_clips})", t_shell,
                        target=">= 5x faster"))
        rows.append(Row("  2 workers vs 1 worker", t2, "s", "animkit batch, 1 worker", times[1],
                        target="never slower (2-core machine)"))
        for w, t in sorted(times.items()):
            rows.append(Row(f"  scaling: {w} worker(s)", frames_total / t, "frames/s", higher_is_better=True))

        def pybvh_dir() -> None:
            bl = pybvh.read_bvh_directory(tmp / "clips", world_up="+y")
            pybvh.batch_to_numpy(bl, representation="6d")

        t_pdir = best_time(pybvh_dir, repeat=1)
        shutil.rmtree(tmp / "out6d", ignore_errors=True)
        r6 = run_batch([tmp / "clips"], tmp / "out6d", BakeOptions(positions=False, rotations="6d"), workers=2)
        rows.append(Row("batch --rotations 6d --no-positions, 2 workers", r6.seconds, "s",
                        "pybvh read_bvh_directory + batch_to_numpy(6d)", t_pdir))
        per_worker = frames_total / times[1]
        rows.append(Row("on paper: 14 M frames on a 64-worker cluster at the 1-worker rate", 14e6 / (64 * per_worker),
                        "s", target="see docs/dataset.md"))

        # ---- issue #11: 200 joints x 100,000 frames (446 MB), lazy load keeps memory near the motion arrays
        if not quick:
            huge = big_bvh(tmp / "huge.bvh")
            hs = huge.stat().st_size / 2**20
            r = fresh("animkit", huge)
            rr = fresh("read_bvh", huge)
            rows.append(Row(f"animkit.load, 200 joints x 100k frames ({hs:.0f} MB), fresh process", r["seconds"], "s",
                            "read_bvh alone", rr["seconds"], target="close to read_bvh (was 51 s vs 8.3 s)"))
            rows.append(Row("  peak allocated memory of that load", r["traced_mib"], "MiB", "read_bvh alone",
                            rr["traced_mib"], target=f"<= 3x file = {3 * hs:.0f} MiB (was 8.1 GB)"))
            rows.append(Row("  peak resident growth of that load", r["rss_mib"], "MiB", "read_bvh alone",
                            rr["rss_mib"]))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    load1 = os.getloadavg()[0]
    print(f"(machine load average {load0:.1f} before, {load1:.1f} after, {os.cpu_count()} cores)")
    return rows
