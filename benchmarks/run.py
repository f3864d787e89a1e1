"""Run every benchmark in this folder and print one table.

Usage::

    python benchmarks/run.py            # all benchmarks
    python benchmarks/run.py splines    # only bench_splines.py
    python benchmarks/run.py cli        # whole-process `animkit bake` with and without numba (bench_cli.py)
    python benchmarks/run.py --quick    # smaller sizes, for a smoke test

Each ``bench_*.py`` module defines ``run(quick: bool) -> list[Row]`` (see ``_common.py``).  Peers are timed in
the same process right beside animkit, and the table reports the ratio, so machine noise cancels out.
"""

from __future__ import annotations

import argparse
import datetime
import importlib
import platform
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from _common import Row, print_table  # noqa: E402


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("only", nargs="*", help="benchmark names (bench_NAME.py) to run")
    parser.add_argument("--quick", action="store_true", help="small sizes (smoke test)")
    args = parser.parse_args()
    names = sorted(p.stem[len("bench_"):] for p in HERE.glob("bench_*.py"))
    if args.only:
        unknown = set(args.only) - set(names)
        if unknown:
            parser.error(f"unknown benchmark(s) {sorted(unknown)}; have {names}")
        names = [n for n in names if n in args.only]
    print(f"# animkit benchmarks, {datetime.date.today()}, {platform.machine()}, {platform.processor() or ''} "
          f"python {platform.python_version()}")
    rows: list[Row] = []
    for name in names:
        mod = importlib.import_module(f"bench_{name}")
        got = mod.run(quick=args.quick)
        rows.extend(got)
        print_table(name, got)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
