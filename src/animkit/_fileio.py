"""Private file helpers: atomic writes (temp file in the same folder, fsync, rename) and their rules, and the one
JSON file reader (:func:`read_json`: every failure an :class:`~animkit.errors.InputFileError` naming the file).

Every file animkit writes goes through :func:`atomic_write` (or :func:`atomic_write_group` for files that belong
together), so these rules hold for every command and API call (``docs/design.md``, "Security"):

* **Only regular files are replaced.**  An output path naming a directory, a device node (``/dev/null``,
  ``/dev/sda``), a FIFO or a socket is refused with :class:`~animkit.errors.InvalidInputError` naming the path and
  what it is, before anything is written (a rename over ``/dev/null`` as root would replace the device).
* **Symlinks are written through.**  When the path (or a folder on it) is a symlink, the link's final target is
  replaced, atomically, and the link itself stays (as ``cp``, ``vim`` and ``open(path, "w")`` do); a dangling link
  creates its target, as ``open`` would.  A symlink loop is refused.
* **Permissions are kept.**  An existing file keeps its permission bits (``0o777``; set-user-ID, set-group-ID and
  sticky bits are not carried over) and, where the process may (root), its owner and group.  A new file gets
  ``0o666`` minus the umask, applied by the kernel when the temporary file is created: the process umask is never
  read or changed, so writes in several threads at once are safe.
* **Temporary files** are named ``.<name>.animkit-<pid>-<random>.tmp`` beside the target and removed when the
  write fails.  A process killed mid-write (``kill -9``) leaves its temporary file: :func:`clean_stale_temps`
  removes those whose process no longer runs (the editor calls it on start for its save folder).
"""

from __future__ import annotations

import contextlib
import os
import re
import secrets
import stat
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import IO, Any

from .errors import InputFileError, InvalidInputError

_TEMP_RE = re.compile(r"^\..*\.animkit-(?P<pid>\d+)-[0-9a-f]{8}\.tmp$")
_NAME_MAX = 120  # characters of the target's name kept in a temporary file's name (NAME_MAX is 255 bytes)


def _kind(mode: int) -> str:
    for test, name in ((stat.S_ISDIR, "a directory"), (stat.S_ISCHR, "a character device"),
                       (stat.S_ISBLK, "a block device"), (stat.S_ISFIFO, "a FIFO (named pipe)"),
                       (stat.S_ISSOCK, "a socket"), (stat.S_ISLNK, "a symlink that cannot be resolved (loop?)")):
        if test(mode):
            return name
    return "not a regular file"


def resolve_output(path: str | os.PathLike[str]) -> tuple[Path, os.stat_result | None]:
    """The file a write to ``path`` replaces (symlinks followed) and its ``lstat``, or None when it is absent.

    Raises :class:`~animkit.errors.InvalidInputError` when that file exists and is not a regular file.
    """
    given = Path(os.fspath(path))
    real = Path(os.path.realpath(given))
    try:
        st = os.lstat(real)
    except FileNotFoundError:
        return real, None
    if not stat.S_ISREG(st.st_mode):
        via = f" (via the symlink {given})" if real != given.absolute() else ""
        raise InvalidInputError(f"refusing to write {real}{via}: it is {_kind(st.st_mode)}, not a regular file")
    return real, st


def _create_temp(target: Path, existing: os.stat_result | None) -> tuple[int, Path]:
    """Create and open (O_EXCL, no symlink following) a temporary file beside ``target`` with the right mode."""
    perm = 0o666 if existing is None else stat.S_IMODE(existing.st_mode) & 0o777
    flags = (os.O_RDWR | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0) | getattr(os, "O_NOFOLLOW", 0)
             | getattr(os, "O_BINARY", 0))
    stem = target.name[:_NAME_MAX]
    for _ in range(100):
        tmp = target.with_name(f".{stem}.animkit-{os.getpid()}-{secrets.token_hex(4)}.tmp")
        try:
            # the kernel applies the umask to a new file's mode; an existing file's exact mode is set below
            fd = os.open(tmp, flags, perm)
        except FileExistsError:
            continue
        except OSError as err:  # name the file the caller asked for, not our temporary one
            raise OSError(err.errno, err.strerror, str(target)) from err
        try:
            if existing is not None:
                st = os.fstat(fd)
                if (st.st_uid, st.st_gid) != (existing.st_uid, existing.st_gid) and hasattr(os, "fchown"):
                    with contextlib.suppress(OSError):  # only root may give a file away: best effort
                        os.fchown(fd, existing.st_uid, existing.st_gid)
                if hasattr(os, "fchmod"):
                    os.fchmod(fd, perm)  # after chown, which may clear mode bits
        except BaseException:
            os.close(fd)
            with contextlib.suppress(OSError):
                os.unlink(tmp)
            raise
        return fd, tmp
    raise FileExistsError(f"could not create a temporary file beside {target}")


def _fsync_folder(folder: Path) -> None:
    # make the rename durable too (best effort: not every platform can fsync a directory)
    with contextlib.suppress(OSError):
        dfd = os.open(folder, os.O_RDONLY)
        try:
            os.fsync(dfd)
        finally:
            os.close(dfd)


def _check_mode(mode: str) -> None:
    # "w+b" too: h5py reads back what it writes (the temporary file is ours alone either way)
    if "w" not in mode or any(c in mode for c in "rax"):
        raise InvalidInputError(f"atomic_write needs a write mode ('w', 'wb', 'wt', 'w+b'), got {mode!r}")


@contextlib.contextmanager
def atomic_write(path: str | os.PathLike[str], mode: str = "wb", **open_kwargs: Any) -> Iterator[IO[Any]]:
    """Open a temporary file beside ``path``; on success fsync it and rename it over ``path``.

    If the body raises, the temporary file is removed and ``path`` is left as it was, so a crash mid-write
    never leaves a half-written file or loses the previous one.  See the module docstring for the rules on
    non-regular files, symlinks and permissions.
    """
    _check_mode(mode)
    target, existing = resolve_output(path)
    fd, tmp = _create_temp(target, existing)
    try:
        try:
            fh = os.fdopen(fd, mode, **open_kwargs)
        except BaseException:
            os.close(fd)
            raise
        with fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    _fsync_folder(target.parent)


@contextlib.contextmanager
def atomic_write_group(paths: Sequence[str | os.PathLike[str]]) -> Iterator[list[Path]]:
    """Write several files that belong together: yields one temporary path per path, then renames them in order.

    The body writes each file in full to its temporary path (by any writer, e.g. one that itself writes
    atomically); nothing is renamed until the body has returned, then the temporary files replace their targets
    in the order given, and the folders are fsynced.  If the body raises, every temporary file is removed and
    every target is left as it was.  A kill between two renames leaves the first files new and the others old:
    record in the last file what it belongs to (e.g. a hash of the others) so that a reader can tell.
    """
    resolved = [resolve_output(p) for p in paths]
    temps: list[Path] = []
    try:
        for target, existing in resolved:
            fd, tmp = _create_temp(target, existing)
            os.close(fd)
            temps.append(tmp)
        yield list(temps)
        for tmp in temps:  # the body may have replaced the temporary file: fsync what is there now
            fd = os.open(tmp, os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0))
            try:
                st = os.fstat(fd)
                if not stat.S_ISREG(st.st_mode):
                    raise InvalidInputError(f"{tmp} is not a regular file any more")
                os.fsync(fd)
            finally:
                os.close(fd)
        for tmp, (target, _) in zip(temps, resolved):
            os.replace(tmp, target)
    except BaseException:
        for tmp in temps:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
        raise
    for folder in dict.fromkeys(t.parent for t, _ in resolved):
        _fsync_folder(folder)


def _pid_alive(pid: int) -> bool:
    if pid <= 0:
        return True  # not ours to judge
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # EPERM: a process of another user runs with that pid
        return True
    return True


def clean_stale_temps(folder: str | os.PathLike[str]) -> list[Path]:
    """Remove animkit's temporary files in ``folder`` left by processes that no longer run; returns them.

    Only names of the form ``.<name>.animkit-<pid>-<8 hex>.tmp`` are considered, only regular files (not symlinks)
    owned by the current user, and only when no process with that pid runs (``kill(pid, 0)``).  A temporary file
    of this process, or of another process sharing the folder from another PID namespace (a container), is
    left alone in the first case and may be removed in the second.
    """
    removed: list[Path] = []
    me = os.getpid()
    uid = os.geteuid() if hasattr(os, "geteuid") else None
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return removed
    for e in entries:
        m = _TEMP_RE.match(e.name)
        if m is None:
            continue
        pid = int(m.group("pid"))
        if pid == me or _pid_alive(pid):
            continue
        try:
            st = e.stat(follow_symlinks=False)
        except OSError:
            continue
        if not stat.S_ISREG(st.st_mode) or (uid is not None and st.st_uid != uid):
            continue
        with contextlib.suppress(OSError):
            os.unlink(e.path)
            removed.append(Path(e.path))
    return removed


def read_json(path: str | os.PathLike[str], what: str = "JSON file", *, max_bytes: int | None = None) -> Any:
    """The JSON value of a UTF-8 text file (a leading byte-order mark is allowed).

    Every failure is an :class:`~animkit.errors.InputFileError` naming ``path``: unreadable (``cannot read
    <what>: <reason>``), larger than ``max_bytes``, not UTF-8 (with the byte offset), or invalid JSON (with line
    and column).  The caller checks what the value holds (with JSON pointers).
    """
    import json

    p = Path(path)
    try:
        with open(p, "rb") as fh:
            raw = fh.read() if max_bytes is None else fh.read(max_bytes + 1)
    except OSError as err:
        raise InputFileError(f"cannot read {what}: {err.strerror or err}", p) from err
    if max_bytes is not None and len(raw) > max_bytes:
        raise InputFileError(f"file is larger than {max_bytes} bytes, the limit for a {what}", p)
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as err:
        raise InputFileError(f"not UTF-8 text: {err.reason} at byte {err.start}", p, offset=err.start) from err
    try:
        return json.loads(text)
    except json.JSONDecodeError as err:
        raise InputFileError(f"invalid JSON: {err.msg}", p, err.lineno, err.colno) from err
