"""BVH loading in a fresh Python process, as a user's script pays it, against pybvh in the same run.

The file is generated here: CMU 01_03 repeated ten times (45,110 frames, 31 joints, 34 MB).  Each repetition
starts one fresh interpreter per reader, in alternating order (animkit first, then pybvh first), and times the
whole process from the parent (interpreter start, imports, the load, exit); the table reports medians and the
ratio of medians, and the CPU seconds (user + sys) each child used, which a busy machine inflates less.  The child also reports its own import and load times, and which heavy modules the load
imported.  The 1-minute load average before and after is printed: the machine is shared, compare ratios.

Readers: ``import animkit; animkit.load(path)`` (the documented call) against
``import pybvh; pybvh.read_bvh_file(path, world_up="+y")`` (pybvh 0.9).
"""

from __future__ import annotations

import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _common import Row, best_time
from bench_dataset import SHARED_BVH, TESTS_BVH, _env, repeated

HEAVY = ("scipy", "numba", "matplotlib", "rich", "dask", "pandas", "animkit.animation")

_CHILD = r"""
import sys, time
t0 = time.perf_counter()
kind, path = sys.argv[1], sys.argv[2]
if kind == "animkit":
    import animkit
    t1 = time.perf_counter()
    n = animkit.load(path).motion.n_frames
elif kind == "pybvh":
    import pybvh
    t1 = time.perf_counter()
    n = pybvh.read_bvh_file(path, world_up="+y").frame_count
else:
    import numpy
    t1 = time.perf_counter()
    n = 0
t2 = time.perf_counter()
heavy = sorted(m for m in sys.argv[3].split(",") if m in sys.modules)
import resource
ru = resource.getrusage(resource.RUSAGE_SELF)
print(__import__("json").dumps({"import": t1 - t0, "load": t2 - t1, "frames": n, "heavy": heavy,
                                "cpu": ru.ru_utime + ru.ru_stime, "faults": ru.ru_minflt}))
"""


def fresh_process(kind: str, path: Path) -> dict[str, object]:
    """Wall seconds of a whole fresh interpreter running ``kind``'s load of ``path``, and the child's own figures."""
    env = _env()
    env.pop("PYTHONDONTWRITEBYTECODE", None)  # as installed: modules load from their .pyc (written by a warm-up run)
    t0 = time.perf_counter()
    out = subprocess.run([sys.executable, "-c", _CHILD, kind, str(path), ",".join(HEAVY)], env=env,
                         capture_output=True, text=True, check=True)
    wall = time.perf_counter() - t0
    got = dict(json.loads(out.stdout.strip().splitlines()[-1]))
    got["wall"] = wall
    return got


def side_by_side(path: Path, reps: int, kinds: tuple[str, ...] = ("animkit", "pybvh", "numpy")
                 ) -> dict[str, list[dict[str, object]]]:
    """``reps`` interleaved fresh-process runs of every reader (the order alternates between repetitions)."""
    runs: dict[str, list[dict[str, object]]] = {k: [] for k in kinds}
    for k in kinds:  # warm-up, untimed: .pyc files written, the file in the page cache
        fresh_process(k, path)
    for r in range(reps):
        for k in (kinds if r % 2 == 0 else kinds[::-1]):
            runs[k].append(fresh_process(k, path))
    return runs


def _median(runs: list[dict[str, object]], key: str) -> float:
    return statistics.median(float(r[key]) for r in runs)  # type: ignore[arg-type]


def run(quick: bool = False) -> list[Row]:
    import pybvh

    from animkit.io.bvh import read_bvh

    rows: list[Row] = []
    tmp = Path(tempfile.mkdtemp(prefix="animkit-bench-bvh-"))
    try:
        src = SHARED_BVH / "cmu_01_03.bvh"
        if not src.exists():
            src = TESTS_BVH / "cmu_131_01_max.bvh"
        big = repeated(src, tmp / "big45k.bvh", 10)
        size_mb = big.stat().st_size / 1e6
        load0 = os.getloadavg()[0]
        reps = 3 if quick else 7
        runs = side_by_side(big, reps)
        load1 = os.getloadavg()[0]
        a, p, base = runs["animkit"], runs["pybvh"], runs["numpy"]
        n_frames = int(a[0]["frames"])  # type: ignore[call-overload]
        if int(p[0]["frames"]) != n_frames:  # type: ignore[call-overload]
            raise RuntimeError("animkit and pybvh disagree on the frame count")
        tag = f"{n_frames}-frame BVH ({size_mb:.0f} MB)"
        rows.append(Row(f"fresh process: import + load of a {tag}, median of {reps}", _median(a, "wall"), "s",
                        "pybvh.read_bvh_file", _median(p, "wall"), target="no slower than pybvh"))
        rows.append(Row("  of which `import animkit` (lazy: numpy loads with the reader)", _median(a, "import"), "s",
                        "import pybvh",
                        _median(p, "import")))
        rows.append(Row("  of which the load call", _median(a, "load"), "s", "pybvh.read_bvh_file", _median(p, "load")))
        rows.append(Row("  CPU seconds of the whole process (user + sys: less sensitive to a busy machine)",
                        _median(a, "cpu"), "s", "pybvh", _median(p, "cpu"), target="no more than pybvh"))
        rows.append(Row("  minor page faults of the whole process", _median(a, "faults"), "count", "pybvh",
                        _median(p, "faults")))
        rows.append(Row(f"  floor: python -c 'import numpy' (both pay it; CPU {_median(base, 'cpu'):.2f} s)",
                        _median(base, "wall"), "s"))
        wins = sum(float(x["wall"]) <= float(y["wall"]) for x, y in zip(a, p))  # type: ignore[arg-type]
        rows.append(Row(f"  repetitions animkit was faster ({wins}/{reps})", wins / reps, "share"))
        heavy = sorted({m for r in a for m in r["heavy"]})  # type: ignore[attr-defined]
        rows.append(Row(f"  heavy modules the load imported: {', '.join(heavy) or 'none'}", float(len(heavy)), "count",
                        target="0 (no scipy, numba, matplotlib, rich, dask, animkit.animation)"))
        rows.append(Row(f"  1-minute load average before / after: {load0:.2f} / {load1:.2f} (2 cores)", load1, "load"))

        # ---- warm: the same call in this process (the parse alone), numpy parser forced, then pybvh
        t_np = best_time(lambda: read_bvh(big, backend="numpy"), repeat=2 if quick else 3)
        t_pb = best_time(lambda: pybvh.read_bvh_file(big, world_up="+y"), repeat=2 if quick else 3)
        rows.append(Row("warm process: read_bvh (numpy parser)", t_np, "s", "pybvh.read_bvh_file", t_pb))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return rows
