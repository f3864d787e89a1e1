"""Run animkit's fuzz targets: ``python fuzz/run.py --seconds N [--target T] [options]``.

Each target runs in its own subprocess (``fuzz/targets.py`` under atheris / libFuzzer), in rounds of at most
``--round-seconds``: atheris' coverage bookkeeping grows by about 11 KB per execution on the glTF target, so a
fresh process per round keeps the resident memory bounded while the corpus carries over.  Every process gets
libFuzzer's ``-rss_limit_mb`` (an input that makes the reader take more memory is an ``oom-`` crash), a per-input
``-timeout`` (a hang is a ``timeout-`` crash) and an address-space limit (``RLIMIT_AS``) as a backstop.

Crash inputs are written to ``--crashes`` (default ``fuzz/crashes``) as ``<target>-crash-<sha1>`` (or ``oom-`` /
``timeout-``); the corpus grows in ``--work`` (default ``fuzz/work/<target>/corpus``), seeded from the
repository's data files at every start.  Prints one summary line per target (executions, coverage, corpus
size, crashes) and exits 1 when any target crashed.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from targets import TARGETS, write_seeds  # noqa: E402

_STAT = re.compile(r"^stat::(\w+):\s*(\d+)", re.M)
_COV = re.compile(r"cov: (\d+) ft: (\d+)")


def _limit_memory(as_mb: int) -> None:
    import resource

    limit = as_mb << 20
    resource.setrlimit(resource.RLIMIT_AS, (limit, limit))


def run_target(target: str, seconds: float, *, work: Path, crashes: Path, round_seconds: float, rss_mb: int,
               as_mb: int, timeout: int, seed: int | None, max_len: int, jobs_log: Path | None) -> dict[str, object]:
    corpus = work / target / "corpus"
    seed_dir = work / target / "seeds"
    corpus.mkdir(parents=True, exist_ok=True)
    crashes.mkdir(parents=True, exist_ok=True)
    n_seeds = write_seeds(target, seed_dir)
    execs = 0
    cov = ft = 0
    found: list[str] = []
    rounds = 0
    end = time.monotonic() + seconds
    while True:
        left = end - time.monotonic()
        if left < 1.0:
            break
        chunk = int(max(1, min(round_seconds, left)))
        before = set(os.listdir(crashes))
        tmp = Path(tempfile.mkdtemp(prefix=f"animkit-fuzz-{target}-", dir="/dev/shm" if os.path.isdir("/dev/shm")
                                    else None))
        cmd = [sys.executable, str(HERE / "targets.py"), target, str(corpus), str(seed_dir),
               f"-max_total_time={chunk}", f"-rss_limit_mb={rss_mb}", f"-timeout={timeout}",
               f"-max_len={max_len}", f"-artifact_prefix={crashes}/{target}-", "-print_final_stats=1"]
        if seed is not None:
            cmd.append(f"-seed={seed + rounds}")
        env = dict(os.environ, ANIMKIT_FUZZ_TMP=str(tmp), PYTHONDONTWRITEBYTECODE="1")
        try:
            proc = subprocess.run(cmd, capture_output=True, text=True, errors="replace", env=env,
                                  preexec_fn=(lambda: _limit_memory(as_mb)) if as_mb else None,
                                  timeout=chunk + timeout + 120)
            out = proc.stderr
            code = proc.returncode
        except subprocess.TimeoutExpired as err:  # libFuzzer itself stuck: report and go on
            out = err.stderr.decode(errors="replace") if isinstance(err.stderr, bytes) else (err.stderr or "")
            code = -1
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
        rounds += 1
        if jobs_log is not None:
            with open(jobs_log, "a", encoding="utf-8") as fh:
                fh.write(f"==== {target} round {rounds} exit {code}\n{out}\n")
        stats = dict(_STAT.findall(out))
        execs += int(stats.get("number_of_executed_units", 0))
        covs = _COV.findall(out)
        if covs:
            cov, ft = max(cov, int(covs[-1][0])), max(ft, int(covs[-1][1]))
        new = sorted(n for n in set(os.listdir(crashes)) - before if "-slow-unit-" not in n)  # slow != crash
        if code != 0:
            if not new:  # e.g. a crash in the harness before libFuzzer wrote an artifact
                tail = "\n".join(out.strip().splitlines()[-15:])
                print(f"[{target}] round {rounds} exited {code} without an artifact:\n{tail}", file=sys.stderr)
                new = [f"(exit {code}, no artifact)"]
            else:
                tail = "\n".join(out.strip().splitlines()[-25:])
                print(f"[{target}] crash in round {rounds}: {', '.join(new)}\n{tail}", file=sys.stderr)
            found.extend(new)
            if len(found) >= 3:
                break
    n_corpus = len(os.listdir(corpus))
    return {"target": target, "seconds": seconds, "rounds": rounds, "executions": execs, "cov": cov, "ft": ft,
            "seeds": n_seeds, "corpus": n_corpus, "crashes": found}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, required=True, help="Fuzzing time per target.")
    ap.add_argument("--target", choices=TARGETS, action="append", help="Target(s) to run (default: all).")
    ap.add_argument("--work", type=Path, default=HERE / "work", help="Corpus folders (per target).")
    ap.add_argument("--crashes", type=Path, default=HERE / "crashes", help="Where crash inputs are written.")
    ap.add_argument("--round-seconds", type=float, default=120.0, help="Restart the fuzzer process this often.")
    ap.add_argument("--rss-mb", type=int, default=2048, help="libFuzzer -rss_limit_mb per process.")
    ap.add_argument("--as-mb", type=int, default=8192, help="Address-space limit per process (0: none).")
    ap.add_argument("--timeout", type=int, default=25,
                    help="Seconds one input may take (hang = crash); generous, as a shared machine can stall a "
                         "process for seconds (inputs here take milliseconds).")
    ap.add_argument("--max-len", type=int, default=64 << 10, help="Largest input libFuzzer makes, in bytes.")
    ap.add_argument("--seed", type=int, default=None, help="libFuzzer -seed of the first round (reproducible CI).")
    ap.add_argument("--log", type=Path, default=None, help="Append every round's full libFuzzer output here.")
    args = ap.parse_args(argv)
    try:
        import atheris  # noqa: F401
    except ImportError:
        print('fuzz: atheris is not installed: pip install -e ".[fuzz]"', file=sys.stderr)
        return 2
    bad = False
    for t in args.target or TARGETS:
        r = run_target(t, args.seconds, work=args.work, crashes=args.crashes, round_seconds=args.round_seconds,
                       rss_mb=args.rss_mb, as_mb=args.as_mb, timeout=args.timeout, seed=args.seed,
                       max_len=args.max_len, jobs_log=args.log)
        crashes = r["crashes"]
        assert isinstance(crashes, list)
        bad = bad or bool(crashes)
        print(f"fuzz {t}: {r['executions']} executions in {r['seconds']:g} s ({r['rounds']} rounds), "
              f"cov {r['cov']} ft {r['ft']}, corpus {r['corpus']} (seeds {r['seeds']}), "
              f"crashes {len(crashes)}" + (f": {', '.join(crashes)}" if crashes else ""), flush=True)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
