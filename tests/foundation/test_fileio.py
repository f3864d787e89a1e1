"""atomic_write: all or nothing, only regular files replaced, symlinks written through, modes kept, umask untouched."""

from __future__ import annotations

import os
import stat
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from animkit._fileio import atomic_write, atomic_write_group, clean_stale_temps, resolve_output
from animkit.errors import InvalidInputError


def _mode(p: Path) -> int:
    return stat.S_IMODE(p.stat().st_mode)


def _with_umask(mask: int, fn):  # test-only: the code under test never touches the umask
    old = os.umask(mask)
    try:
        return fn()
    finally:
        os.umask(old)


def _write(p: Path, text: str) -> None:
    with atomic_write(p, "w", encoding="utf-8") as fh:
        fh.write(text)


def test_atomic_write_replaces_and_new_files_get_umask_permissions(tmp_path):
    p = tmp_path / "out.txt"
    _with_umask(0o022, lambda: _write(p, "new"))
    assert p.read_text() == "new"
    assert _mode(p) == 0o644
    q = tmp_path / "secret.txt"
    _with_umask(0o077, lambda: _write(q, "s"))
    assert _mode(q) == 0o600
    assert sorted(x.name for x in tmp_path.iterdir()) == ["out.txt", "secret.txt"]


def test_atomic_write_failure_keeps_previous_file(tmp_path):
    p = tmp_path / "out.txt"
    p.write_text("old")
    with pytest.raises(RuntimeError), atomic_write(p, "w", encoding="utf-8") as fh:
        fh.write("half")
        raise RuntimeError("crash mid-write")
    assert p.read_text() == "old"
    assert [x.name for x in tmp_path.iterdir()] == ["out.txt"]


@pytest.mark.parametrize("mode", [0o600, 0o640, 0o755, 0o444])
def test_existing_file_keeps_its_mode(tmp_path, mode):
    p = tmp_path / "keep.txt"
    p.write_text("old")
    p.chmod(mode)
    _with_umask(0o022, lambda: _write(p, "new"))
    assert p.read_text() == "new"
    assert _mode(p) == mode


def test_setuid_bit_is_not_carried_over(tmp_path):
    p = tmp_path / "tool"
    p.write_text("old")
    p.chmod(0o4755)
    _write(p, "new")
    assert _mode(p) == 0o755


@pytest.mark.skipif(not hasattr(os, "geteuid") or os.geteuid() != 0, reason="needs root to chown")
def test_existing_file_keeps_its_owner_when_root(tmp_path):
    p = tmp_path / "theirs.txt"
    p.write_text("old")
    os.chown(p, 12345, 23456)
    _write(p, "new")
    st = p.stat()
    assert (st.st_uid, st.st_gid) == (12345, 23456)
    assert p.read_text() == "new"


def test_fifo_is_refused_and_left_alone(tmp_path):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    with pytest.raises(InvalidInputError, match=r"pipe.*FIFO"), atomic_write(fifo, "wb") as fh:
        fh.write(b"x")  # pragma: no cover - never reached
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)
    assert [x.name for x in tmp_path.iterdir()] == ["pipe"]


def test_device_node_is_refused(tmp_path):
    node = tmp_path / "null"
    try:
        os.mknod(node, stat.S_IFCHR | 0o666, os.makedev(1, 3))  # a /dev/null twin, needs CAP_MKNOD
    except (PermissionError, AttributeError, OSError):
        pytest.skip("cannot create a device node here")
    with pytest.raises(InvalidInputError, match="character device"), atomic_write(node, "wb") as fh:
        fh.write(b"x")  # pragma: no cover
    assert stat.S_ISCHR(os.lstat(node).st_mode)
    # the real /dev/null is refused by the same check (resolution only: nothing is opened for writing)
    with pytest.raises(InvalidInputError, match=r"/dev/null.*character device"):
        resolve_output("/dev/null")


def test_directory_is_refused(tmp_path):
    d = tmp_path / "folder"
    d.mkdir()
    with pytest.raises(InvalidInputError, match="directory"), atomic_write(d, "wb"):
        pass  # pragma: no cover
    assert d.is_dir()


def test_symlink_is_written_through_to_its_target(tmp_path):
    target = tmp_path / "real" / "data.txt"
    target.parent.mkdir()
    target.write_text("old")
    target.chmod(0o600)
    link = tmp_path / "link.txt"
    link.symlink_to(target)
    _write(link, "new")
    assert link.is_symlink() and os.readlink(link) == str(target)
    assert target.read_text() == "new"  # the target is not left stale
    assert _mode(target) == 0o600
    assert sorted(x.name for x in target.parent.iterdir()) == ["data.txt"]


def test_dangling_symlink_creates_its_target_and_symlink_loop_is_refused(tmp_path):
    link = tmp_path / "dangling"
    link.symlink_to(tmp_path / "created.txt")
    _write(link, "hello")
    assert (tmp_path / "created.txt").read_text() == "hello" and link.is_symlink()
    a, b = tmp_path / "a", tmp_path / "b"
    a.symlink_to(b)
    b.symlink_to(a)
    with pytest.raises(InvalidInputError, match="symlink"):
        _write(a, "x")


def test_write_mode_is_checked(tmp_path):
    with pytest.raises(InvalidInputError, match="write mode"), atomic_write(tmp_path / "x", "rb"):
        pass  # pragma: no cover


def test_umask_is_never_touched_and_threads_write_safely(tmp_path, monkeypatch):
    mask = os.umask(0o022)
    os.umask(mask)

    def boom(*_a):
        raise AssertionError("atomic_write called os.umask")

    monkeypatch.setattr(os, "umask", boom)
    errors: list[BaseException] = []

    def worker(k: int) -> None:
        try:
            for i in range(40):
                _write(tmp_path / f"t{k}_{i}.txt", f"{k}:{i}")
        except BaseException as e:  # pragma: no cover - reported below
            errors.append(e)

    threads = [threading.Thread(target=worker, args=(k,)) for k in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors
    files = sorted(tmp_path.iterdir())
    assert len(files) == 8 * 40
    assert {_mode(f) for f in files} == {0o666 & ~mask}
    assert all(f.read_text() == f.name[1:-4].replace("_", ":") for f in files)


def test_group_renames_only_after_every_file_is_written(tmp_path):
    a, b = tmp_path / "a.bin", tmp_path / "b.json"
    a.write_bytes(b"old a")
    b.write_text("old b")
    with pytest.raises(RuntimeError), atomic_write_group([a, b]) as (ta, tb):
        ta.write_bytes(b"new a")
        raise RuntimeError("crash before b is written")
    assert a.read_bytes() == b"old a" and b.read_text() == "old b"
    assert sorted(x.name for x in tmp_path.iterdir()) == ["a.bin", "b.json"]
    order: list[str] = []
    real_replace = os.replace

    def spy(src, dst):
        order.append(Path(dst).name)
        real_replace(src, dst)

    os_replace = os.replace
    try:
        os.replace = spy
        with atomic_write_group([a, b]) as (ta, tb):
            with atomic_write(ta, "wb") as fh:  # writers that are themselves atomic work inside a group
                fh.write(b"new a")
            tb.write_text("new b")
            assert order == [ta.name]  # nothing replaced yet but the inner write's own temporary file
    finally:
        os.replace = os_replace
    assert order[-2:] == ["a.bin", "b.json"]
    assert a.read_bytes() == b"new a" and b.read_text() == "new b"
    assert sorted(x.name for x in tmp_path.iterdir()) == ["a.bin", "b.json"]


def test_group_refuses_non_regular_targets_before_writing(tmp_path):
    fifo = tmp_path / "p.json"
    os.mkfifo(fifo)
    with pytest.raises(InvalidInputError, match="FIFO"), atomic_write_group([tmp_path / "a.glb", fifo]):
        pass  # pragma: no cover
    assert sorted(x.name for x in tmp_path.iterdir()) == ["p.json"]


def test_clean_stale_temps_removes_only_dead_processes_files(tmp_path):
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True,
                          text=True, check=True)
    dead_pid = int(dead.stdout)
    names = {
        "stale": f".walk.glb.animkit-{dead_pid}-0123abcd.tmp",
        "mine": f".walk.glb.animkit-{os.getpid()}-0123abcd.tmp",
        "init": ".walk.glb.animkit-1-0123abcd.tmp",  # pid 1 runs
        "other": ".walk.glb.tmp",  # not ours
    }
    for n in names.values():
        (tmp_path / n).write_text("x")
    link = tmp_path / f".x.animkit-{dead_pid}-deadbeef.tmp"
    link.symlink_to(tmp_path / "other-target")
    if dead_pid == os.getpid() or dead_pid == 1:  # pragma: no cover - pid reuse, vanishingly rare
        pytest.skip("pid reused")
    removed = clean_stale_temps(tmp_path)
    assert [p.name for p in removed] == [names["stale"]]
    left = {p.name for p in tmp_path.iterdir()}
    assert left == {names["mine"], names["init"], names["other"], link.name}
    assert clean_stale_temps(tmp_path / "missing") == []


def test_bake_refuses_a_device_or_fifo_output(tmp_path, capsys):
    from _helpers import DATA
    from animkit.cli.main import main

    fifo = tmp_path / "out.npz"
    os.mkfifo(fifo)
    with pytest.raises(SystemExit) as e:
        main(["bake", str(DATA / "bvh" / "cmu_131_01_max.bvh"), "--out", str(fifo), "--quiet"])
    assert e.value.code == 1
    err = capsys.readouterr().err
    assert err.startswith("animkit: error: refusing to write") and "FIFO" in err and str(fifo) in err
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)


def test_errors_name_the_target_not_the_temporary_file(tmp_path):
    target = tmp_path / "missing" / "out.txt"
    with pytest.raises(FileNotFoundError) as ei:
        _write(target, "x")
    assert ei.value.filename == str(target) and ".tmp" not in str(ei.value)


def test_read_json_names_the_file_in_every_failure(tmp_path):
    from animkit._fileio import read_json
    from animkit.errors import InputFileError

    good = tmp_path / "a.json"
    good.write_bytes(b'\xef\xbb\xbf{"k": [1, 2]}')  # a byte-order mark is allowed
    assert read_json(good) == {"k": [1, 2]}
    with pytest.raises(InputFileError, match=r"missing\.json: cannot read clip file: No such file") as e:
        read_json(tmp_path / "missing.json", "clip file")
    assert isinstance(e.value.__cause__, FileNotFoundError)
    with pytest.raises(InputFileError, match="larger than 8 bytes, the limit for a JSON rig"):
        read_json(good, "JSON rig", max_bytes=8)
    bad = tmp_path / "b.json"
    bad.write_bytes(b'{"k": "\xff"}')
    with pytest.raises(InputFileError, match="not UTF-8 text: invalid start byte at byte 7") as e:
        read_json(bad)
    assert e.value.offset == 7
    bad.write_text('{\n  "k": [1,,2]\n}', encoding="utf-8")
    with pytest.raises(InputFileError, match=r"b\.json:2:\d+: invalid JSON") as e:
        read_json(bad)
    assert e.value.line == 2
