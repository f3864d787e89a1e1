"""``animkit batch``: bake folders of motion files on Dask distributed, with a manifest that makes runs resumable.

* Inputs are files, folders (searched recursively) or glob patterns of ``.bvh`` / ``.gltf`` / ``.glb``; each becomes
  ``OUT/<path relative to the inputs' common folder>.npz`` (one :mod:`animkit.io.bake` file per clip).
* The work runs on Dask distributed: by default a :class:`distributed.LocalCluster` of process workers (one
  thread each, as many as the usable cores), or an existing cluster given by its scheduler address (then ``OUT``
  must be a folder the workers can write, e.g. a shared file system).  Dask is imported only here, only when
  :func:`run_batch` runs.
* Inputs go to the workers in groups (:func:`files_per_task`: enough files per Dask task to amortize its cost,
  about 8 tasks per worker to balance); each output is written atomically and gets a record; a file that fails
  is recorded with its error and the others go on.  Records are appended to ``OUT/manifest.jsonl`` as they complete (one JSON object per
  line: path, size, mtime_ns, checksum (sha256), output, frames, joints, fps, status, error, seconds, options
  hash, skeleton hash), and the manifest is rewritten in input order at the end.  ``resume=True`` skips every input
  whose last record is ``ok`` with the same options hash, the same size and modification time, and an output that
  still exists.
* An interrupt (Ctrl-C) cancels the tasks, shuts the local cluster down and removes the temporary files of
  outputs being written; finished outputs and their manifest lines stay, so a resumed run redoes only the rest.
"""

from __future__ import annotations

import contextlib
import dataclasses
import glob
import hashlib
import json
import logging
import multiprocessing
import os
import socket
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .._fileio import atomic_write
from ..errors import AnimkitError, InvalidInputError, MissingDependencyError
from .bake import MOTION_SUFFIXES, BakeOptions, bake, save_bake

__all__ = ["MANIFEST", "BatchResult", "find_inputs", "read_manifest", "run_batch", "usable_cores"]

MANIFEST = "manifest.jsonl"
Record = dict[str, Any]


def usable_cores() -> int:
    """Cores this process may run on (its CPU affinity), at least 1."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - platforms without sched_getaffinity
        return max(1, os.cpu_count() or 1)


# ================================================================================================ inputs
def find_inputs(inputs: Sequence[str | os.PathLike[str]]) -> list[Path]:
    """The motion files named by ``inputs`` (files, folders searched recursively, glob patterns), resolved, in
    sorted order without duplicates.

    Raises
    ------
    InvalidInputError
        No inputs, a glob that matches nothing, a folder without motion files, a missing path, or a file that is
        not ``.bvh`` / ``.gltf`` / ``.glb``.
    """
    if not inputs:
        raise InvalidInputError("no inputs: give files, folders or glob patterns of .bvh / .gltf / .glb")
    found: dict[Path, None] = {}
    for raw in inputs:
        s = os.fspath(raw)
        p = Path(s)
        if p.is_dir():
            files = [f for f in sorted(p.rglob("*")) if f.is_file() and f.suffix.lower() in MOTION_SUFFIXES]
            if not files:
                raise InvalidInputError(f"folder {s!r} holds no {' / '.join(MOTION_SUFFIXES)} files")
        elif p.is_file():
            if p.suffix.lower() not in MOTION_SUFFIXES:
                raise InvalidInputError(f"{s!r} is not a {' / '.join(MOTION_SUFFIXES)} file")
            files = [p]
        elif glob.has_magic(s):
            hits = [Path(h) for h in sorted(glob.glob(s, recursive=True))]
            files = [f for f in hits if f.is_file() and f.suffix.lower() in MOTION_SUFFIXES]
            if not files:
                raise InvalidInputError(f"no {' / '.join(MOTION_SUFFIXES)} files match {s!r}")
        else:
            raise InvalidInputError(f"{s!r}: no such file or folder")
        for f in files:
            found.setdefault(f.resolve(), None)
    return sorted(found)


def output_names(files: Sequence[Path]) -> list[str]:
    """Output path of each input, relative to the output folder: the input's path below the inputs' common
    folder with ``.npz`` for its suffix (``walk.bvh.npz`` style names where two inputs would collide)."""
    if not files:
        return []
    root = Path(os.path.commonpath([str(f.parent) for f in files]))
    rel = [f.relative_to(root) for f in files]
    names = [str(r.with_suffix(".npz")) for r in rel]
    seen: dict[str, int] = {}
    for n in names:
        seen[n] = seen.get(n, 0) + 1
    return [str(r) + ".npz" if seen[n] > 1 else n for r, n in zip(rel, names)]


def check_out_dir(out: str | os.PathLike[str]) -> Path:
    """Create ``out`` (and parents) and prove it writable, or raise :class:`InvalidInputError` before any work."""
    p = Path(out)
    try:
        p.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=".animkit-probe.", dir=p)
        os.close(fd)
        os.unlink(probe)
    except OSError as err:
        raise InvalidInputError(f"--out {str(p)!r} is not a writable folder: {err.strerror or err}") from err
    return p.resolve()


# ================================================================================================ manifest
def read_manifest(path: str | os.PathLike[str]) -> dict[str, Record]:
    """The last record per input path of a manifest (a missing file is empty; a torn last line is ignored)."""
    out: dict[str, Record] = {}
    p = Path(path)
    if not p.exists():
        return out
    with open(p, encoding="utf-8") as fh:
        for line in fh:
            try:
                rec = json.loads(line)
            except ValueError:
                continue
            if isinstance(rec, dict) and isinstance(rec.get("path"), str):
                out[rec["path"]] = rec
    return out


def _append(fh: Any, rec: Record) -> None:
    # flushed, not fsynced: a line lost to a power cut only makes --resume bake that file again (the outputs
    # themselves are fsynced by atomic_write), and an fsync per file costs more than baking a short clip
    fh.write(json.dumps(rec, sort_keys=True) + "\n")
    fh.flush()


def _sweep_temp_files(out: Path, names: Sequence[str]) -> None:
    """Remove the temporary files :func:`animkit._fileio.atomic_write` leaves when a writer is killed."""
    folders = {(out / n).parent for n in names} | {out}
    for d in folders:
        for n in {Path(x).name for x in names if (out / x).parent == d} | {MANIFEST}:
            for tmp in d.glob(f".{glob.escape(n)}.*.tmp"):
                with contextlib.suppress(OSError):
                    tmp.unlink()


# ================================================================================================ the task
def skeleton_digest(arrays: dict[str, np.ndarray]) -> str:
    """Hash of a bake's joint layout (names, parents, End Sites): clips with equal digests stack."""
    h = hashlib.sha256()
    for k in ("joint_names", "joint_parents", "end_names", "end_parents"):
        if k in arrays:
            a = np.asarray(arrays[k])
            h.update(k.encode())
            h.update(json.dumps(a.tolist()).encode())
    return h.hexdigest()[:16]


def bake_task(src: str, out: str, options: dict[str, Any]) -> Record:
    """Bake one file into ``out`` (atomically) and return its manifest record; never raises for a bad input
    (the error is in the record).  Runs on a Dask worker."""
    t0 = time.perf_counter()
    rec: Record = {"path": src, "output": out, "status": "error", "error": None, "frames": None, "joints": None,
                   "fps": None, "size": None, "mtime_ns": None, "checksum": None, "skeleton": None,
                   "options": None, "worker": f"{socket.gethostname()}:{os.getpid()}"}
    try:
        opts = options_from_dict(options)
        rec["options"] = opts.digest()
        st = os.stat(src)
        rec["size"], rec["mtime_ns"] = st.st_size, st.st_mtime_ns
        with open(src, "rb") as fh:
            rec["checksum"] = hashlib.file_digest(fh, "sha256").hexdigest()
        arrays = bake(src, opts)
        Path(out).parent.mkdir(parents=True, exist_ok=True)
        save_bake(out, arrays, compress=opts.compress)
        rec.update(status="ok", frames=len(arrays["times"]),
                   joints=len(arrays["joint_names"] if "joint_names" in arrays else arrays["node_names"]),
                   fps=float(arrays["fps"]) if "fps" in arrays else None, skeleton=skeleton_digest(arrays))
    except Exception as err:  # any failure of one file is that file's record; the batch goes on
        rec["error"] = str(err) if isinstance(err, AnimkitError) else f"{type(err).__name__}: {err}"
    rec["seconds"] = round(time.perf_counter() - t0, 6)
    return rec


# ================================================================================================ the run
@dataclass
class BatchResult:
    """What :func:`run_batch` did.

    ``records`` holds one manifest record per input in input order (``status``: ``"ok"``, ``"skipped"`` (resumed:
    done before with the same options) or ``"error"``); ``seconds`` is the wall time including the cluster
    start-up; ``workers`` the number of Dask workers used.
    """

    records: list[Record] = field(default_factory=list)
    seconds: float = 0.0
    workers: int = 0
    out: Path | None = None
    pack: Path | None = None

    @property
    def n_ok(self) -> int:
        return sum(r["status"] == "ok" for r in self.records)

    @property
    def n_skipped(self) -> int:
        return sum(r["status"] == "skipped" for r in self.records)

    @property
    def failed(self) -> list[Record]:
        return [r for r in self.records if r["status"] == "error"]

    @property
    def frames(self) -> int:
        """Frames baked in this run (skipped files not counted)."""
        return sum(int(r["frames"] or 0) for r in self.records if r["status"] == "ok")


def _dask() -> Any:
    try:
        import distributed
    except ImportError as err:
        raise MissingDependencyError("animkit batch needs Dask distributed: pip install 'dask[distributed]' "
                                     "(or pip install 'animkit[datasets]')") from err
    return distributed


def run_batch(
    inputs: Sequence[str | os.PathLike[str]],
    out: str | os.PathLike[str],
    options: BakeOptions | None = None,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    resume: bool = False,
    pack: str | os.PathLike[str] | None = None,
    require_same_skeleton: bool = False,
    connect_timeout: float = 5.0,
    on_start: Callable[[int, int, int], None] | None = None,
    on_record: Callable[[Record], None] | None = None,
) -> BatchResult:
    """Bake every input into ``out`` on Dask distributed (see the module docstring).

    Parameters
    ----------
    inputs : sequence of str or path
        Files, folders (recursive) or glob patterns.
    out : path
        Output folder (created; refused before any work when it cannot be written).
    options : BakeOptions
        The bake (default: positions, float32).  ``.npz`` outputs; ``matrices`` works too.
    workers : int, optional
        Local process workers (default: the usable cores).  Ignored with ``scheduler``.
    scheduler : str, optional
        Address of a running Dask scheduler (``tcp://host:8786``); its workers do the work.
    resume : bool
        Skip inputs done before with the same options (per the manifest).
    pack : path, optional
        Also write every clip into one HDF5 file (:func:`animkit.io.pack.write_pack`).
    require_same_skeleton : bool
        Clips whose joint layout differs from the first clip's become errors (their outputs are removed).
    connect_timeout : float
        Seconds to wait for ``scheduler`` before a clear error.
    on_start : callable(total, to_do, workers), optional
        Called once the cluster is up.
    on_record : callable(record), optional
        Called for every finished (or skipped) input, in completion order (feeds a progress bar).

    Returns
    -------
    BatchResult

    Raises
    ------
    InvalidInputError
        Bad inputs or options, an unwritable ``out``, ``workers < 1``.
    AnimkitError
        The scheduler does not answer within ``connect_timeout``.
    MissingDependencyError
        Dask (or h5py for ``pack``) is not installed.
    """
    t0 = time.perf_counter()
    opts = (options or BakeOptions()).check()
    if workers is not None and workers < 1:
        raise InvalidInputError(f"workers must be >= 1, got {workers}")
    if not (np.isfinite(connect_timeout) and connect_timeout > 0):
        raise InvalidInputError(f"connect timeout must be positive seconds, got {connect_timeout!r}")
    files = find_inputs(inputs)
    out_dir = check_out_dir(out)
    pack_path = None
    if pack is not None:
        from .pack import check_pack_path

        pack_path = check_pack_path(pack)
    distributed = _dask()
    names = output_names(files)
    _sweep_temp_files(out_dir, names)
    digest = opts.digest()
    manifest_path = out_dir / MANIFEST
    previous = read_manifest(manifest_path)
    records: dict[str, Record] = {}
    todo: list[tuple[str, str]] = []
    for f, n in zip(files, names):
        key = str(f)
        rec = previous.get(key)
        if resume and rec is not None and _still_done(rec, f, out_dir / n, digest):
            records[key] = dict(rec, status="skipped")
        else:
            todo.append((key, n))
    opts_dict = opts.to_dict()
    client = cluster = None
    n_workers = 0
    try:
        if todo:  # a resumed run with nothing left starts no cluster
            cluster, client = _connect(distributed, scheduler, workers, connect_timeout)
            n_workers = len(client.scheduler_info().get("workers", {})) if scheduler else (workers or usable_cores())
        if on_start is not None:
            on_start(len(files), len(todo), n_workers)
        for key in records:
            if on_record is not None:
                on_record(records[key])
        if todo:
            _run_tasks(distributed, client, todo, out_dir, opts_dict, digest, manifest_path, records, on_record,
                       n_workers)
    finally:
        _close(client, cluster)
        _sweep_temp_files(out_dir, names)
    ordered = [records[str(f)] for f in files if str(f) in records]
    if require_same_skeleton:
        _enforce_same_skeleton(ordered, out_dir)
    _rewrite_manifest(manifest_path, ordered)
    result = BatchResult(ordered, 0.0, n_workers, out_dir, None)
    if pack_path is not None:
        from .pack import write_pack

        write_pack(pack_path, out_dir, ordered, opts)
        result.pack = pack_path
    result.seconds = time.perf_counter() - t0
    return result


def files_per_task(n_files: int, n_workers: int) -> int:
    """Inputs baked by one Dask task: enough to amortize the per-task cost of the scheduler (tens of ms on a busy
    machine, more than baking a short clip), few enough that every worker still gets about 8 tasks to balance."""
    return max(1, min(32, n_files // (8 * max(1, n_workers))))


def bake_tasks(items: list[tuple[str, str]], options: dict[str, Any]) -> list[Record]:
    """:func:`bake_task` for each ``(source, output)``; one Dask task."""
    return [bake_task(src, out, options) for src, out in items]


def _run_tasks(distributed: Any, client: Any, todo: list[tuple[str, str]], out_dir: Path, opts_dict: dict[str, Any],
               digest: str, manifest_path: Path, records: dict[str, Record],
               on_record: Callable[[Record], None] | None, n_workers: int) -> None:
    """Submit the inputs in groups of :func:`files_per_task`, collect the records as the groups complete
    (appending each to the manifest)."""
    k = files_per_task(len(todo), n_workers)
    groups = [todo[i:i + k] for i in range(0, len(todo), k)]
    with open(manifest_path, "a", encoding="utf-8") as log:
        futures = [client.submit(bake_tasks, [(key, str(out_dir / n)) for key, n in g], opts_dict, pure=False,
                                 key=f"animkit-bake-{i}-{hashlib.sha1(g[0][0].encode()).hexdigest()[:12]}")
                   for i, g in enumerate(groups)]
        group_of = {f.key: g for f, g in zip(futures, groups)}
        try:
            for fut in distributed.as_completed(futures, loop=client.loop):
                g = group_of[fut.key]
                try:
                    recs = fut.result()
                except Exception as err:  # a worker died or the task was lost: record it, go on
                    recs = [{"path": key, "output": n, "status": "error", "error": f"{type(err).__name__}: {err}",
                             "options": digest} for key, n in g]
                for (key, n), rec in zip(g, recs):
                    rec["output"] = n
                    records[key] = rec
                    _append(log, rec)
                    if on_record is not None:
                        on_record(rec)
        except BaseException:
            with contextlib.suppress(Exception):
                client.cancel(futures, force=True)
            raise


def _still_done(rec: Record, src: Path, out: Path, digest: str) -> bool:
    if rec.get("status") not in ("ok", "skipped") or rec.get("options") != digest or not out.exists():
        return False
    try:
        st = src.stat()
    except OSError:
        return False
    return bool(rec.get("size") == st.st_size and rec.get("mtime_ns") == st.st_mtime_ns)


def _connect(distributed: Any, scheduler: str | None, workers: int | None, timeout: float) -> tuple[Any, Any]:
    if scheduler is not None:
        try:
            client = distributed.Client(scheduler, timeout=timeout, set_as_default=False)
        except (OSError, TimeoutError, ValueError) as err:
            raise AnimkitError(f"cannot reach the Dask scheduler at {scheduler} within {timeout:g} s: "
                               f"{type(err).__name__}: {err}") from None
        return None, client
    import dask

    n = workers or usable_cores()
    # worker processes forked from a server that has imported the bake once (where the platform has one): the
    # imports are paid once, not per worker, and a cluster starts in a fraction of a second after the first
    method = "forkserver" if "forkserver" in multiprocessing.get_all_start_methods() else "spawn"
    # the workers ignore a terminal's Ctrl-C (it reaches the whole process group): the command stops them
    with dask.config.set({"distributed.worker.multiprocessing-method": method,
                          "distributed.worker.preload": ["animkit.io._batch_signals"]}):
        if method == "forkserver":
            from distributed.utils import get_mp_context

            from .. import backend

            get_mp_context()  # type: ignore[no-untyped-call]  # distributed sets its own preload list once; ours (with distributed first) replaces it
            preload = ["distributed", "numpy", "animkit.io.batch", "animkit.io.bvh"]
            if backend.numba_available():  # the compiled kernels, ready before the workers fork
                preload.append("animkit.io._batch_worker")
            multiprocessing.get_context("forkserver").set_forkserver_preload(preload)
        cluster = distributed.LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                           dashboard_address=None, silence_logs=logging.ERROR)
    try:
        client = distributed.Client(cluster, set_as_default=False)
    except BaseException:
        cluster.close()
        raise
    return cluster, client


def _close(client: Any, cluster: Any) -> None:
    if client is not None:
        with contextlib.suppress(Exception):
            client.close(timeout=10)
    if cluster is not None:
        with contextlib.suppress(Exception):
            cluster.close(timeout=10)


def _enforce_same_skeleton(records: list[Record], out_dir: Path) -> None:
    ok = [r for r in records if r["status"] in ("ok", "skipped") and r.get("skeleton")]
    if not ok:
        return
    ref = ok[0]
    for r in ok[1:]:
        if r["skeleton"] != ref["skeleton"]:
            r.update(status="error", error=f"skeleton differs from {ref['path']}'s ({r.get('joints')} joints vs "
                                           f"{ref.get('joints')}; --require-same-skeleton)")
            with contextlib.suppress(OSError):
                (out_dir / r["output"]).unlink()


def _rewrite_manifest(path: Path, records: list[Record]) -> None:
    with atomic_write(path, "w", encoding="utf-8", newline="\n") as fh:
        for r in records:
            fh.write(json.dumps(dict(r, status="ok" if r["status"] == "skipped" else r["status"]),
                                sort_keys=True) + "\n")


def options_from_dict(d: dict[str, Any]) -> BakeOptions:
    """The :class:`BakeOptions` of :meth:`BakeOptions.to_dict` output (what travels to the workers)."""
    fields: dict[str, Any] = {k: (tuple(v) if k in ("frames", "times") and v is not None else v)
                              for k, v in d.items()}
    return dataclasses.replace(BakeOptions(), **fields)
