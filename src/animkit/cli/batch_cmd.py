"""``animkit batch INPUTS... --out DIR``: bake many files on Dask distributed (:mod:`animkit.io.batch`)."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import click

from ._bake_opts import bake_options, options_from_cli


@click.command("batch")
@click.argument("inputs", nargs=-1, required=True)
@click.option("--out", "out", required=True, type=click.Path(file_okay=False, path_type=Path),
              help="Output folder: one .npz per input, and manifest.jsonl.")
@click.option("--workers", type=int, default=None, help="Local process workers (default: the usable cores).")
@click.option("--scheduler", default=None, help="Address of a running Dask scheduler, e.g. tcp://host:8786.")
@click.option("--connect-timeout", type=float, default=5.0, show_default=True,
              help="Seconds to wait for --scheduler.")
@click.option("--resume", is_flag=True, help="Skip inputs the manifest shows done with the same options.")
@click.option("--pack", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Also pack every clip into one HDF5 file (ragged clips, offsets index).")
@click.option("--require-same-skeleton", is_flag=True, help="Clips whose joint layout differs are errors.")
@bake_options
@click.option("--quiet", is_flag=True, help="No progress bar (the summary is still printed).")
def batch(inputs: tuple[str, ...], out: Path, workers: int | None, scheduler: str | None, connect_timeout: float,
          resume: bool, pack: Path | None, require_same_skeleton: bool, quiet: bool, **kw: Any) -> None:
    """Bake INPUTS (files, folders, globs of .bvh/.gltf/.glb) into OUT with the options of `animkit bake`.

    Runs on a Dask LocalCluster of process workers, or on the cluster behind --scheduler.  A file that fails is
    listed with its error and the rest go on; the exit status is 1 when any file failed.
    """
    from ..io.batch import run_batch

    opts = options_from_cli(kw)
    bar: Any = None
    task: Any = None
    state = {"frames": 0, "baked": 0, "t0": time.perf_counter()}

    def on_start(total: int, to_do: int, n_workers: int) -> None:
        nonlocal bar, task
        where = scheduler or "local cluster"
        click.echo(f"batch: {total} file(s), {to_do} to bake, {n_workers} worker(s) on {where}", err=True)
        if quiet:
            return
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

        bar = Progress(TextColumn("baking"), BarColumn(), MofNCompleteColumn(),
                       TextColumn("{task.fields[rate]}"), TimeRemainingColumn(), transient=True)
        bar.start()
        # the bar counts every input; skipped ones (done before, --resume) start it, so rate and ETA are the bakes'
        task = bar.add_task("baking", total=total, completed=total - to_do, rate="")
        state["t0"] = time.perf_counter()

    def on_record(rec: dict[str, Any]) -> None:
        if rec["status"] == "skipped":
            return
        if rec["status"] == "ok":
            state["frames"] += int(rec.get("frames") or 0)
        state["baked"] += 1
        if bar is not None:
            dt = max(time.perf_counter() - state["t0"], 1e-9)
            bar.update(task, advance=1, rate=f"{state['baked'] / dt:.1f} files/s, {state['frames'] / dt:,.0f} frames/s")

    try:
        res = run_batch(inputs, out, opts, workers=workers, scheduler=scheduler, resume=resume, pack=pack,
                        require_same_skeleton=require_same_skeleton, connect_timeout=connect_timeout,
                        on_start=on_start, on_record=on_record)
    finally:
        if bar is not None:
            bar.stop()
    failed = res.failed
    rate = res.frames / res.seconds if res.seconds > 0 else 0.0
    click.echo(f"batch: {res.n_ok} baked, {res.n_skipped} skipped (done before), {len(failed)} failed; "
               f"{res.frames} frames in {res.seconds:.2f} s ({rate:,.0f} frames/s, {res.workers} worker(s)); "
               f"manifest {res.out / 'manifest.jsonl' if res.out else ''}")
    if res.pack is not None:
        click.echo(f"packed {res.n_ok + res.n_skipped} clip(s) into {res.pack}")
    for r in failed:
        click.echo(f"failed: {r['path']}: {r['error']}", err=True)
    if failed:
        raise SystemExit(1)
