"""``animkit batch`` on real Dask clusters: a LocalCluster of 2 process workers, and a scheduler + worker started
from the ``dask`` command line; outputs equal to one-file bakes, per-file errors, resume after a kill, mixed
skeletons, packing, interrupts and bad input."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

import animkit
from _helpers import DATA
from animkit.cli.main import main
from animkit.errors import AnimkitError, InvalidInputError
from animkit.io.bake import BakeOptions, bake, load_bake
from animkit.io.batch import find_inputs, read_manifest, run_batch

pytest.importorskip("distributed")
h5py = pytest.importorskip("h5py")

SRC = Path(animkit.__file__).resolve().parents[1]  # the animkit the workers must import
WALK = DATA / "bvh" / "cmu_02_01.bvh"  # Motionbuilder release skeleton
MAX = DATA / "bvh" / "cmu_131_01_max.bvh"  # 3dsMax release: other joint names


def env() -> dict[str, str]:
    e = dict(os.environ)
    e["PYTHONPATH"] = os.pathsep.join([str(SRC), e.get("PYTHONPATH", "")])
    return e


def variations(folder: Path, n: int, src: Path = WALK, frames: int = 60) -> list[Path]:
    """``n`` different short clips: the first ``frames`` frames of ``src`` from a different start each."""
    from animkit.io.bvh import read_bvh, write_bvh

    d = read_bvh(src)
    folder.mkdir(parents=True, exist_ok=True)
    out = []
    for k in range(n):
        p = folder / f"{src.stem}_{k:03d}.bvh"
        write_bvh(p, d.with_motion(d.motion.take(np.arange(frames) + 3 * k)))
        out.append(p)
    return out


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _kill(proc: subprocess.Popen[bytes]) -> None:
    if proc.poll() is None:
        try:
            os.killpg(proc.pid, signal.SIGTERM)
            proc.wait(timeout=10)
        except (ProcessLookupError, subprocess.TimeoutExpired):
            pass
    if proc.poll() is None:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        proc.wait(timeout=10)


@pytest.fixture(scope="module")
def dask_cli_cluster() -> Iterator[str]:
    """``dask scheduler`` and ``dask worker`` as separate processes (own process groups), killed at the end."""
    from distributed import Client

    port = free_port()
    addr = f"tcp://127.0.0.1:{port}"
    procs: list[subprocess.Popen[bytes]] = []
    try:
        procs.append(subprocess.Popen([sys.executable, "-m", "dask", "scheduler", "--host", "127.0.0.1",
                                       "--port", str(port), "--no-dashboard"], env=env(), start_new_session=True,
                                      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        procs.append(subprocess.Popen([sys.executable, "-m", "dask", "worker", addr, "--nworkers", "1",
                                       "--nthreads", "1", "--no-dashboard", "--host", "127.0.0.1"], env=env(),
                                      start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        with Client(addr, timeout=60, set_as_default=False) as c:
            c.wait_for_workers(1, timeout=90)
        yield addr
    finally:
        for p in reversed(procs):
            _kill(p)


def same_arrays(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> None:
    assert set(a) == set(b)
    for k in a:
        assert a[k].dtype == b[k].dtype, k
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)


def test_local_cluster_matches_one_file_bakes_errors_and_pack(tmp_path: Path) -> None:
    """A real LocalCluster of 2 process workers: each output equals `bake` of the same file (all arrays,
    bit for bit), a broken file is listed with its error while the rest go on, and the pack holds every clip,
    grouped by skeleton (mixed Motionbuilder / 3dsMax CMU skeletons), readable with h5py alone."""
    inp = tmp_path / "in"
    files = variations(inp / "walks", 3) + variations(inp / "max", 2, src=MAX)
    (inp / "broken.bvh").write_text("HIERARCHY\nROOT a\n{\nOFFSET 0 0\n}\n")
    opts = BakeOptions(rotations="6d", velocities=True, to_meters=True)
    res = run_batch([inp], tmp_path / "out", opts, workers=2, pack=tmp_path / "set.h5")
    assert res.workers == 2
    by = {Path(r["path"]).name: r for r in res.records}
    assert by["broken.bvh"]["status"] == "error" and "OFFSET needs 3 numbers" in by["broken.bvh"]["error"]
    assert res.n_ok == 5 and len(res.failed) == 1
    for f in files:
        rec = by[f.name]
        got = load_bake(tmp_path / "out" / rec["output"])
        same_arrays(got, bake(f, opts))
        assert rec["frames"] == 60 and rec["joints"] == 31 and rec["size"] == f.stat().st_size
    manifest = read_manifest(tmp_path / "out" / "manifest.jsonl")
    assert len(manifest) == 6 and {r["options"] for r in manifest.values()} == {opts.digest()}
    with h5py.File(tmp_path / "set.h5", "r") as h:
        assert h.attrs["schema"] == "animkit.pack/1" and h.attrs["n_skeletons"] == 2
        sources = [s.decode() if isinstance(s, bytes) else s for s in h["clips/source"][:]]
        for i, src in enumerate(sources):
            k = int(h["clips/skeleton"][i])
            a, b = int(h["clips/start"][i]), int(h["clips/stop"][i])
            ref = bake(src, opts)
            np.testing.assert_array_equal(h[f"skeletons/{k}/positions"][a:b], ref["positions"])
            np.testing.assert_array_equal(h[f"skeletons/{k}/rotations"][a:b], ref["rotations"])
            names = [n.decode() if isinstance(n, bytes) else n for n in h[f"skeletons/{k}/joint_names"][:]]
            assert names == list(ref["joint_names"])
        g = h["skeletons/0"]
        assert g["offsets"][-1] == g["positions"].shape[0] == 60 * len(g["clips"])


def test_dask_command_line_cluster_resume_and_same_skeleton(tmp_path: Path, dask_cli_cluster: str,
                                                            capsys: pytest.CaptureFixture[str]) -> None:
    inp = tmp_path / "in"
    walks = variations(inp, 3)
    variations(inp, 1, src=MAX)
    out = tmp_path / "out"
    args = ["batch", str(inp / "*.bvh"), "--out", str(out), "--scheduler", dask_cli_cluster, "--quiet"]
    code = run(args[:-1])  # with the progress bar
    cap = capsys.readouterr()
    assert code == 0, cap.err
    assert "4 baked, 0 skipped" in cap.out and "1 worker(s) on tcp://" in cap.err
    same_arrays(load_bake(out / f"{walks[1].stem}.npz"), bake(walks[1]))
    # --resume: nothing to do; a touched file is baked again
    assert run([*args, "--resume"]) == 0
    assert "0 baked, 4 skipped" in capsys.readouterr().out
    os.utime(walks[0], ns=(time.time_ns(), time.time_ns()))
    assert run([*args, "--resume"]) == 0
    assert "1 baked, 3 skipped" in capsys.readouterr().out
    # other options: a new hash, everything again
    assert run([*args, "--resume", "--float64"]) == 0
    assert "4 baked, 0 skipped" in capsys.readouterr().out
    # mixed skeletons are fine per clip, an error with --require-same-skeleton (the odd one's output removed)
    code = run([*args, "--require-same-skeleton"])
    cap = capsys.readouterr()
    assert code == 1 and "skeleton differs" in cap.err and "cmu_131_01_max_000" in cap.err
    assert not (out / "cmu_131_01_max_000.npz").exists() and (out / "cmu_02_01_000.npz").exists()


def run(args: list[str]) -> int:
    try:
        main(args)
    except SystemExit as e:
        return int(e.code or 0)
    return 0


def _batch_until_done(inp: Path, out: Path, n_done: int) -> subprocess.Popen[bytes]:
    """`animkit batch INP --out OUT --workers 1` in its own process group (stderr piped), returned once its
    manifest lists ``n_done`` files (or it ended, or 120 s passed); the caller stops it."""
    cmd = [sys.executable, "-m", "animkit.cli.main", "batch", str(inp), "--out", str(out), "--workers", "1",
           "--quiet"]
    proc = subprocess.Popen(cmd, env=env(), start_new_session=True, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and proc.poll() is None:
            m = out / "manifest.jsonl"
            if m.exists() and len(m.read_text().splitlines()) >= n_done:
                break
            time.sleep(0.02)
    except BaseException:
        _kill_now(proc)
        raise
    return proc


def test_resume_after_a_kill_redoes_only_the_missing_files(tmp_path: Path, dask_cli_cluster: str) -> None:
    """Kill a run (SIGKILL to its whole process group, local cluster included) once some files are done; the
    finished outputs are whole, and --resume bakes only the others."""
    inp, out = tmp_path / "in", tmp_path / "out"
    files = variations(inp, 24, src=MAX, frames=900)
    proc = _batch_until_done(inp, out, 3)
    _kill_now(proc)
    done = read_manifest(out / "manifest.jsonl")
    assert 3 <= len(done) < len(files), "the run should have been killed half-way"
    for r in done.values():  # every output written is whole
        assert load_bake(out / r["output"])["positions"].shape == (900, 31, 3)
    res = run_batch([inp], out, resume=True, scheduler=dask_cli_cluster)
    assert res.n_skipped == len(done) and res.n_ok == len(files) - len(done) and not res.failed
    assert {Path(r["path"]).name for r in res.records if r["status"] == "ok"} == \
        {f.name for f in files} - {Path(p).name for p in done}
    assert not list(out.rglob("*.tmp"))


def test_progress_bar_counts_every_input_and_ends_full(tmp_path: Path, dask_cli_cluster: str,
                                                        capsys: pytest.CaptureFixture[str],
                                                        monkeypatch: pytest.MonkeyPatch) -> None:
    """The bar's total is the number of inputs; it ends at total (100 %) with a broken file among them and on a
    --resume whose skipped files start it (rate and ETA then count the bakes only)."""
    from rich.progress import Progress

    seen: list[dict[str, object]] = []
    real_stop = Progress.stop

    def stop(self: Progress) -> None:
        t = self.tasks[0]
        seen.append({"total": t.total, "completed": t.completed, "rate": t.fields.get("rate")})
        real_stop(self)

    monkeypatch.setattr(Progress, "stop", stop)
    inp = tmp_path / "in"
    walks = variations(inp, 3, frames=40)
    (inp / "broken.bvh").write_text("HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0\n")
    out = tmp_path / "out"
    args = ["batch", str(inp), "--out", str(out), "--scheduler", dask_cli_cluster]
    assert run(args) == 1  # the broken file fails, the rest are baked
    cap = capsys.readouterr()
    assert "3 baked, 0 skipped (done before), 1 failed" in cap.out
    assert seen[-1]["total"] == seen[-1]["completed"] == 4
    assert "files/s" in str(seen[-1]["rate"]) and "frames/s" in str(seen[-1]["rate"])
    os.utime(walks[0], ns=(time.time_ns(), time.time_ns()))
    assert run([*args, "--resume"]) == 1  # walk 0 again, walks 1 and 2 skipped, the broken file tried again
    cap = capsys.readouterr()
    assert "1 baked, 2 skipped (done before), 1 failed" in cap.out
    assert seen[-1]["total"] == seen[-1]["completed"] == 4


def _kill_now(proc: subprocess.Popen[bytes]) -> None:
    if proc.poll() is None:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    proc.wait(timeout=30)
    if proc.stderr is not None:
        proc.stderr.close()


def test_interrupt_cancels_and_leaves_no_half_file(tmp_path: Path, dask_cli_cluster: str) -> None:
    inp = tmp_path / "in"
    variations(inp, 8, frames=300)
    out = tmp_path / "out"
    seen = []

    def stop(rec: dict) -> None:
        seen.append(rec)
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_batch([inp], out, scheduler=dask_cli_cluster, on_record=stop)
    assert len(seen) == 1
    assert not list(out.rglob("*.tmp"))
    for p in out.glob("*.npz"):
        load_bake(p)  # whole files only
    lines = (out / "manifest.jsonl").read_text().splitlines()
    assert len(lines) == 1 and json.loads(lines[0])["status"] == "ok"


def _group_alive(pgid: int) -> bool:
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return False
    return True


def test_ctrl_c_stops_the_local_cluster_and_leaves_no_half_file(tmp_path: Path) -> None:
    """A real Ctrl-C (SIGINT to the command's whole process group, as a terminal sends it) on `animkit batch`
    with its default local cluster: exit 130 with one line, whole outputs only, no temp file, no worker left."""
    inp, out = tmp_path / "in", tmp_path / "out"
    files = variations(inp, 24, src=MAX, frames=900)
    proc = _batch_until_done(inp, out, 2)
    try:
        assert proc.poll() is None, "the run ended before it could be interrupted"
        os.killpg(proc.pid, signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        _kill_now(proc)
    text = err.decode()
    assert proc.returncode == 130 and "animkit: interrupted" in text and "Traceback" not in text, text
    deadline = time.monotonic() + 30
    while _group_alive(proc.pid) and time.monotonic() < deadline:  # the cluster's processes go with it
        time.sleep(0.1)
    assert not _group_alive(proc.pid), "worker processes outlived the interrupted command"
    done = read_manifest(out / "manifest.jsonl")
    assert 2 <= len(done) < len(files)
    for r in done.values():
        assert load_bake(out / r["output"])["positions"].shape == (900, 31, 3)
    assert not list(out.rglob("*.tmp"))
    # a task already running when the command stopped may finish its file (whole, not in the manifest: --resume
    # bakes it again); nothing else is written
    written = {p.name for p in out.glob("*.npz")}
    assert {r["output"] for r in done.values()} <= written
    for name in written:
        assert load_bake(out / name)["positions"].shape == (900, 31, 3)


@pytest.mark.parametrize(
    ("make", "match"),
    [(lambda d: [str(d / "nothing-*.bvh")], "no .bvh / .gltf / .glb files match"),
     (lambda d: [str(d / "empty")], "holds no .bvh"),
     (lambda d: [str(d / "missing.bvh")], "no such file"),
     (lambda d: [str(d / "notes.txt")], "is not a .bvh")],
)
def test_bad_inputs_are_refused_before_any_work(tmp_path: Path, make, match: str) -> None:
    (tmp_path / "empty").mkdir()
    (tmp_path / "empty" / "readme.txt").write_text("no motion here")
    (tmp_path / "notes.txt").write_text("x")
    with pytest.raises(InvalidInputError, match=match):
        find_inputs(make(tmp_path))


def test_bad_options_and_outputs_are_clear(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    cases = [(["--fps", "0"], 1, "fps must be a positive number"),
             (["--rotations", "euler"], 2, "'euler' is not one of"),
             (["--workers", "0"], 1, "workers must be >= 1"),
             (["--pack", str(tmp_path / "x.zip")], 1, "--pack must name an .h5 file")]
    for extra, want_code, match in cases:
        code = run(["batch", str(WALK), "--out", str(tmp_path / "o"), *extra])
        err = capsys.readouterr().err
        assert code == want_code and match in err and "Traceback" not in err, (extra, err)
    blocker = tmp_path / "file"
    blocker.write_text("x")
    code = run(["batch", str(WALK), "--out", str(blocker / "sub")])
    assert code == 1 and "is not a writable folder" in capsys.readouterr().err


def test_unreachable_scheduler_is_a_clear_error_within_seconds(tmp_path: Path) -> None:
    t0 = time.perf_counter()
    with pytest.raises(AnimkitError, match=r"cannot reach the Dask scheduler at tcp://127\.0\.0\.1:"):
        run_batch([WALK], tmp_path / "o", scheduler=f"tcp://127.0.0.1:{free_port()}", connect_timeout=1.0)
    assert time.perf_counter() - t0 < 15
    assert not list((tmp_path / "o").glob("*.npz"))


def test_files_per_task_amortizes_and_still_balances() -> None:
    from animkit.io.batch import files_per_task

    assert files_per_task(100, 2) == 6  # 17 tasks: about 8 per worker
    assert files_per_task(5, 2) == 1 and files_per_task(0, 2) == 1
    assert files_per_task(100_000, 2) == 32  # capped: a lost task loses little, progress stays smooth
    assert files_per_task(2500, 64) == 4
