"""Whole-process figures: ``animkit bake`` of two CMU BVH files, with the ``fast`` extra (numba importable) and
without it (numba made unimportable by a ``sitecustomize`` shim), first run and warm run; wall time and peak RSS.

Each run is a fresh ``python`` process (the console script's ``main``).  A "first run" gets an empty
``NUMBA_CACHE_DIR`` (nothing compiled yet); a "warm run" reuses the cache the previous run filled.  Target: with
``fast`` never slower than without.  The rows also say whether the process imported numba.

``ANIMKIT_BENCH_SRC`` may point at another checkout's ``src`` (e.g. main's) to measure it the same way.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _common import Row

HERE = Path(__file__).resolve().parent
SRC = Path(os.environ.get("ANIMKIT_BENCH_SRC", HERE.parent / "src"))
# (file, where to look): the small clip ships with the tests, the 3.4 MB one lives in the shared data folder
FILES = [("cmu_02_01.bvh", [HERE.parent / "tests" / "data" / "bvh"]),
         ("cmu_01_03.bvh", [HERE.parents[1] / "shared" / "data" / "bvh", Path("/work/shared/data/bvh")])]

# sitecustomize shims: one blocks `import numba` (the process behaves as without the extra), both report at exit
# whether numba ended up imported
_REPORT = """
import atexit, os, sys
def _report():
    with open(os.environ["ANIMKIT_BENCH_REPORT"], "w") as fh:
        fh.write("1" if "numba" in sys.modules else "0")
atexit.register(_report)
"""
_BLOCK = """
import sys
class _NoNumba:
    def find_spec(self, name, path=None, target=None):
        if name == "numba" or name.startswith("numba."):
            raise ImportError("numba is made unimportable for this benchmark run")
        return None
sys.meta_path.insert(0, _NoNumba())
"""
_MAIN = "import sys; from animkit.cli.main import main; sys.exit(main())"


def _run(args: list[str], env: dict[str, str]) -> tuple[float, float, bool]:
    """Wall seconds, peak RSS (MB) and whether numba was imported, for one ``animkit`` process."""
    report = Path(env["ANIMKIT_BENCH_REPORT"])
    report.unlink(missing_ok=True)
    t0 = time.perf_counter()
    proc = subprocess.Popen([sys.executable, "-c", _MAIN, *args], env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    proc.returncode = os.waitstatus_to_exitcode(status)
    err = proc.stderr.read().decode() if proc.stderr else ""
    if proc.returncode != 0:
        raise RuntimeError(f"animkit {' '.join(args)} failed: {err.strip()[-300:]}")
    return wall, usage.ru_maxrss / 1024.0, report.read_text() == "1"


def _measure(path: Path, fast: bool, tmp: Path, repeat: int) -> dict[str, tuple[float, float, bool]]:
    shim = tmp / ("shim_fast" if fast else "shim_nonumba")
    shim.mkdir(exist_ok=True)
    (shim / "sitecustomize.py").write_text(_REPORT + ("" if fast else _BLOCK))
    base = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "ANIMKIT_BACKEND")}
    base.update(PYTHONPATH=f"{shim}{os.pathsep}{SRC}", ANIMKIT_BENCH_REPORT=str(tmp / "report"))
    args = ["bake", str(path), "--out", str(tmp / "out.npz"), "--quiet"]
    firsts = []
    for k in range(repeat):  # each first run with an empty numba cache
        cache = tmp / f"cache_{int(fast)}_{k}"
        shutil.rmtree(cache, ignore_errors=True)
        cache.mkdir()
        firsts.append(_run(args, {**base, "NUMBA_CACHE_DIR": str(cache)}))
    warm_env = {**base, "NUMBA_CACHE_DIR": str(tmp / f"cache_{int(fast)}_0")}
    warms = [_run(args, warm_env) for _ in range(repeat)]
    return {"first": min(firsts), "warm": min(warms)}


def run(quick: bool = False) -> list[Row]:
    rows: list[Row] = []
    repeat = 1 if quick else 3
    with tempfile.TemporaryDirectory(prefix="animkit-bench-cli-") as td:
        tmp = Path(td)
        for name, folders in FILES:
            path = next((f / name for f in folders if (f / name).exists()), None)
            if path is None:
                print(f"bench_cli: {name} not found in {', '.join(map(str, folders))}: skipped", file=sys.stderr)
                rows.append(Row(f"animkit bake {name}: skipped (file not found)", 0.0, "s"))
                continue
            with_fast = _measure(path, True, tmp, repeat)
            without = _measure(path, False, tmp, repeat)
            for when in ("first", "warm"):
                (tf, mf, nf), (tn, mn, _) = with_fast[when], without[when]
                note = "numba imported" if nf else "numba not imported"
                rows.append(Row(f"animkit bake {name}, {when} run, with fast ({note})", tf, "s",
                                "without numba", tn, target="with fast never slower"))
                rows.append(Row(f"animkit bake {name}, {when} run, peak RSS with fast", mf, "MB",
                                "without numba", mn, target="-"))
    return rows


if __name__ == "__main__":  # pragma: no cover
    from _common import print_table

    print_table("cli", run(quick="--quick" in sys.argv))
