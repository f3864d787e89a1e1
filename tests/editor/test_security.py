"""The editor's security model, tested with raw requests: forged Host (DNS rebinding), forged WebSocket Origin,
save paths confined to the save root (``..``, absolute paths, symlinks), failed saves reported to the browser with
the document left dirty, a busy --port refused, one editing tab at a time, and the .glb / .clip.json pair after a
kill mid-save."""

from __future__ import annotations

import contextlib
import errno
import http.client
import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
import warnings
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from _helpers import wait_for

viser = pytest.importorskip("viser")
pytest.importorskip("websockets")
import msgspec  # noqa: E402
from websockets.exceptions import InvalidStatus  # noqa: E402
from websockets.sync.client import connect  # noqa: E402

from animkit.editor import EditorState  # noqa: E402
from animkit.editor.security import RequestPolicy, confine_path  # noqa: E402
from animkit.editor.server import EditorServer  # noqa: E402
from animkit.editor.state import EditorPairWarning, check_saved_pair  # noqa: E402
from animkit.errors import InvalidInputError  # noqa: E402

SUBPROTOCOL = f"viser-v{viser.__version__}"


@pytest.fixture(scope="module")
def editor(tmp_path_factory: pytest.TempPathFactory) -> Iterator[EditorServer]:
    root = tmp_path_factory.mktemp("root")
    st = EditorState.from_default(ik_backend="numpy")
    srv = EditorServer(st, environment_map=False, warm_numba=False, root=root)
    try:
        yield srv
    finally:
        srv.close()


def http_get(port: int, host: str | None, path: str = "/") -> tuple[int, dict[str, str], bytes]:
    c = http.client.HTTPConnection("127.0.0.1", port, timeout=10)
    try:
        c.putrequest("GET", path, skip_host=True)
        if host is not None:
            c.putheader("Host", host)
        c.endheaders()
        r = c.getresponse()
        return r.status, {k.lower(): v for k, v in r.getheaders()}, r.read()
    finally:
        c.close()


def raw_request(port: int, text: bytes) -> bytes:
    with socket.create_connection(("127.0.0.1", port), timeout=10) as s:
        s.sendall(text)
        out = b""
        while b"\r\n\r\n" not in out:
            chunk = s.recv(4096)
            if not chunk:
                break
            out += chunk
        return out


class RawClient:
    """A WebSocket client speaking viser's protocol (msgpack messages), reading in the background."""

    def __init__(self, port: int, origin: str | None) -> None:
        self.ws = connect(f"ws://127.0.0.1:{port}", origin=origin, subprotocols=[SUBPROTOCOL],  # type: ignore[list-item]
                          open_timeout=10, max_size=None)
        self._stop = False
        self._reader = threading.Thread(target=self._drain, daemon=True)
        self._reader.start()
        # viser counts a client as connected after its first camera message
        self.send("ViewerCameraMessage", wxyz=(1.0, 0.0, 0.0, 0.0), position=(0.0, 1.0, 3.0), fov=1.0, near=0.01,
                  far=100.0, image_height=480, image_width=640, look_at=(0.0, 1.0, 0.0), up_direction=(0.0, 1.0, 0.0))

    def _drain(self) -> None:
        try:
            while not self._stop:
                self.ws.recv()
        except Exception:
            return

    def send(self, kind: str, **fields: Any) -> None:
        self.ws.send(msgspec.msgpack.encode({"type": kind, **fields}))

    def gui(self, handle: Any, **updates: Any) -> None:
        self.send("GuiUpdateMessage", uuid=handle._impl.uuid, updates=updates)

    def close(self) -> None:
        self._stop = True
        self.ws.close()
        self._reader.join(timeout=5)


def own_origin(srv: EditorServer) -> str:
    return f"http://127.0.0.1:{srv.port}"


# -------------------------------------------------------------------------------------------- Host (rebinding)


@pytest.mark.parametrize("host", ["{p}", "localhost:{p}", "LOCALHOST:{p}", "[::1]:{p}", "127.0.0.2:{p}"])
def test_own_host_names_get_the_page(editor: EditorServer, host: str) -> None:
    status, headers, body = http_get(editor.port, ("127.0.0.1:{p}" if host == "{p}" else host).format(p=editor.port))
    assert status == 200 and b"<html" in body.lower()
    # no framing by other sites (clickjacking), no sniffing
    assert headers["x-frame-options"] == "DENY"
    assert "frame-ancestors 'none'" in headers["content-security-policy"]
    assert headers["x-content-type-options"] == "nosniff"


@pytest.mark.parametrize("host", ["evil.example", "evil.example:{p}", "127.0.0.1.evil.example:{p}",
                                  "localhost.evil.example:{p}", "", "a b", "[::1", "127.0.0.1:{p}@evil.example"])
def test_forged_host_is_refused_with_421(editor: EditorServer, host: str) -> None:
    status, headers, body = http_get(editor.port, host.format(p=editor.port))
    assert status == 421, (host, body[:200])
    assert b"<html" not in body.lower()
    assert headers["x-frame-options"] == "DENY"
    # static files too, not just the page
    assert http_get(editor.port, host.format(p=editor.port), "/index.html")[0] == 421


def test_missing_or_doubled_host_is_refused(editor: EditorServer) -> None:
    one = raw_request(editor.port, b"GET / HTTP/1.1\r\nConnection: close\r\n\r\n")
    assert one.startswith((b"HTTP/1.1 421", b"HTTP/1.1 400")), one[:80]
    two = raw_request(editor.port, (f"GET / HTTP/1.1\r\nHost: 127.0.0.1:{editor.port}\r\nHost: evil.example\r\n"
                                    "Connection: close\r\n\r\n").encode())
    assert two.startswith((b"HTTP/1.1 421", b"HTTP/1.1 400")), two[:80]
    assert b"<html" not in two.lower()


def test_policy_table() -> None:
    lo = RequestPolicy("127.0.0.1")
    assert lo.host_ok("127.0.0.1:8080") and lo.host_ok("localhost") and lo.host_ok("[::1]:1")
    assert not lo.host_ok("10.0.0.5:8080")  # loopback bind: only loopback literals
    assert not lo.host_ok("evil.example") and not lo.host_ok(None) and not lo.host_ok("::1")
    assert lo.origin_ok("http://127.0.0.1:8080", "127.0.0.1:8080")
    assert lo.origin_ok("http://localhost:9000", "localhost:9000")  # SSH port forwarding: page and Host agree
    assert not lo.origin_ok("http://localhost:3000", "localhost:8080")  # another local site
    assert not lo.origin_ok("https://127.0.0.1:8080", "127.0.0.1:8080")
    assert not lo.origin_ok("null", "127.0.0.1:8080") and not lo.origin_ok(None, "127.0.0.1:8080")
    assert not lo.origin_ok("http://evil.example", "evil.example")  # Host itself refused
    wide = RequestPolicy("0.0.0.0", extra_hosts=["studio.lan"])
    assert wide.host_ok("10.0.0.5:8080") and wide.host_ok("studio.lan:8080") and wide.host_ok("[fe80::1]:8080")
    assert not wide.host_ok("evil.example:8080")


# ------------------------------------------------------------------------------------------ WebSocket Origin


@pytest.mark.parametrize("origin", ["http://evil.example", "http://localhost:1", "null", "https://127.0.0.1:{p}",
                                    "http://127.0.0.1:{p}.evil.example"])
def test_forged_origin_websocket_is_refused_with_403(editor: EditorServer, origin: str) -> None:
    before = set(editor.server.get_clients())
    with pytest.raises(InvalidStatus) as ei:
        connect(f"ws://127.0.0.1:{editor.port}", origin=origin.format(p=editor.port),  # type: ignore[arg-type]
                subprotocols=[SUBPROTOCOL], open_timeout=10)  # type: ignore[list-item]
    assert ei.value.response.status_code == 403
    assert set(editor.server.get_clients()) == before
    assert editor.policy.refused[-1][0] == 403


def test_websocket_without_origin_is_refused(editor: EditorServer) -> None:
    with pytest.raises(InvalidStatus) as ei:
        connect(f"ws://127.0.0.1:{editor.port}", subprotocols=[SUBPROTOCOL], open_timeout=10)  # type: ignore[list-item]
    assert ei.value.response.status_code == 403


def test_websocket_with_the_editors_origin_connects(editor: EditorServer) -> None:
    c = RawClient(editor.port, own_origin(editor))
    try:
        assert c.ws.subprotocol == SUBPROTOCOL
        wait_for(lambda: len(editor.server.get_clients()) >= 1, what="the client to register")
    finally:
        c.close()
    wait_for(lambda: not editor.server.get_clients(), what="the client to leave")


def test_share_url_requests_are_ignored(editor: EditorServer) -> None:
    # viser's share button opens a public tunnel; the button is hidden and the request has no handler
    from viser import _messages

    handlers = editor.server._websock_server._incoming_handlers
    assert _messages.ShareUrlRequest not in handlers


# ----------------------------------------------------------------------------------------- save confinement


def test_confine_path_rules(tmp_path: Path) -> None:
    root = tmp_path / "root"
    (root / "sub").mkdir(parents=True)
    outside = tmp_path / "outside"
    outside.mkdir()
    assert confine_path("a.glb", root) == root.resolve() / "a.glb"
    assert confine_path("sub/a.glb", root) == root.resolve() / "sub" / "a.glb"
    for bad, why in [("../escape/owned.glb", r"'\.\.'"), ("sub/../../x.glb", r"'\.\.'"), ("..\\x.glb", r"'\.\.'"),
                     (str(outside / "x.glb"), "absolute"), ("/etc/x.glb", "absolute"), ("C:\\x.glb", "absolute"),
                     ("~/x.glb", "absolute"), ("", "empty"), ("  ", "empty"), ("a\x00.glb", "NUL")]:
        with pytest.raises(InvalidInputError, match=why):
            confine_path(bad, root)
    (root / "link_dir").symlink_to(outside, target_is_directory=True)
    (root / "link.glb").symlink_to(outside / "x.glb")
    (root / "inside.glb").symlink_to(root / "sub" / "real.glb")
    for bad in ("link_dir/x.glb", "link.glb"):
        with pytest.raises(InvalidInputError, match="outside the save folder"):
            confine_path(bad, root)
    assert confine_path("inside.glb", root) == root.resolve() / "inside.glb"  # a link that stays inside
    loop = root / "loop.glb"
    loop.symlink_to(loop)
    with pytest.raises(InvalidInputError):
        confine_path("loop.glb", root)


def test_save_outside_the_root_refused_and_nothing_written(editor: EditorServer, tmp_path: Path) -> None:
    outside = tmp_path / "escape"
    outside.mkdir()
    (editor.root / "out_link").symlink_to(outside, target_is_directory=True)
    try:
        for bad in ("../escape/owned.glb", str(outside / "owned.glb"), "out_link/owned.glb"):
            with pytest.raises(InvalidInputError):
                editor.save(bad)
        # a clip path that is a symlink out of the root is refused too, before the glb is written
        (editor.root / "evil.clip.json").symlink_to(outside / "stolen.json")
        with pytest.raises(InvalidInputError, match="clip path"):
            editor.save("evil.glb")
        assert not (editor.root / "evil.glb").exists()
        assert list(outside.iterdir()) == []
    finally:
        (editor.root / "out_link").unlink()
        (editor.root / "evil.clip.json").unlink()


def test_save_as_from_a_connected_tab_cannot_escape(editor: EditorServer, tmp_path: Path) -> None:
    """The issue's attack: a connected client types ../escape/owned.glb into Save as and presses Save."""
    c = RawClient(editor.port, own_origin(editor))
    try:
        wait_for(lambda: editor.editor_client in editor.server.get_clients(), what="the editing client")
        n = len(editor.notifications)
        c.gui(editor.save_path_txt, value="../escape/owned.glb")
        wait_for(lambda: editor.save_path_txt.value == "../escape/owned.glb", what="the Save as field")
        c.gui(editor.save_btn, value=True)
        wait_for(lambda: len(editor.notifications) > n, what="a notification")
        cid, _title, text = editor.notifications[-1]
        assert cid == editor.editor_client and "'..' is not allowed" in text
        assert not (editor.root.parent / "escape").exists()
    finally:
        with editor.lock:
            editor.save_path_txt.value = "animkit_edit.glb"
        c.close()
    wait_for(lambda: not editor.server.get_clients(), what="the client to leave")


# --------------------------------------------------------------------------------- failed saves: notification


class FakeClient:
    def __init__(self, cid: int) -> None:
        self.client_id = cid
        self.shown: list[tuple[str, str]] = []

    def add_notification(self, title: str, body: str, **_kw: Any) -> None:
        self.shown.append((title, body))


class FakeEvent:
    def __init__(self, client: FakeClient) -> None:
        self.client = client


def _click_save(editor: EditorServer, path: str) -> FakeClient:
    """Press Save as the editing tab would (through the same guard as the button's callback)."""
    client = FakeClient(0)
    old = editor.editor_client
    editor.editor_client = 0
    try:
        with editor.lock:
            editor.save_path_txt.value = path
        editor._guard(lambda e: editor.save(editor.save_path_txt.value))(FakeEvent(client))
    finally:
        editor.editor_client = old
    return client


def _dirty(editor: EditorServer) -> None:
    with editor.lock:
        editor.state.select("forearm_l")
        editor.state.set_dof(0, -0.3)
        editor.state.commit()
    assert editor.state.dirty


@pytest.mark.parametrize("case", ["missing folder", "full disk", "read-only folder"])
def test_failed_save_notifies_the_tab_and_stays_dirty(editor: EditorServer, monkeypatch: pytest.MonkeyPatch,
                                                      case: str) -> None:
    _dirty(editor)
    before = set(os.listdir(editor.root))
    if case == "missing folder":
        path, want = "no/such/folder/out.glb", "No such file or directory"
    elif case == "full disk":
        def full(*_a: Any, **_k: Any) -> None:
            raise OSError(errno.ENOSPC, "No space left on device")

        monkeypatch.setattr(type(editor.state), "save_glb", full)
        path, want = "full.glb", "No space left on device"
    else:
        import animkit._fileio as fio

        def read_only(target: Path, _existing: Any) -> Any:
            raise OSError(errno.EROFS, "Read-only file system", str(target))

        monkeypatch.setattr(fio, "_create_temp", read_only)
        path, want = "ro.glb", "Read-only file system"
    client = _click_save(editor, path)
    assert client.shown, "no notification"
    _title, text = client.shown[-1]
    assert "save failed" in text and want in text and "unsaved changes" in text
    assert editor.state.dirty
    assert "Unsaved changes" in editor.status_md.content
    assert set(os.listdir(editor.root)) == before  # nothing written, no temporary file left


def test_successful_save_clears_dirty_and_writes_the_pair(editor: EditorServer) -> None:
    _dirty(editor)
    client = _click_save(editor, "ok.glb")
    assert not client.shown
    assert not editor.state.dirty and "Saved" in editor.status_md.content
    assert check_saved_pair(editor.root / "ok.glb") is None
    doc = json.loads((editor.root / "ok.clip.json").read_text())
    assert doc["editor_pair"]["glb"] == "ok.glb" and len(doc["editor_pair"]["sha256"]) == 64


def test_bad_action_notifies_instead_of_a_traceback(editor: EditorServer) -> None:
    client = FakeClient(0)
    old = editor.editor_client
    editor.editor_client = 0
    try:
        editor._guard(lambda e: editor.state.set_fps(-5))(FakeEvent(client))
        editor._guard(lambda e: 1 / 0)(FakeEvent(client))
    finally:
        editor.editor_client = old
    assert "fps" in client.shown[0][1]
    assert "internal error: ZeroDivisionError" in client.shown[1][1]


# ---------------------------------------------------------------------------------------------- one editor


def test_second_tab_is_read_only(editor: EditorServer) -> None:
    a = RawClient(editor.port, own_origin(editor))
    wait_for(lambda: editor.editor_client in editor.server.get_clients(), what="the first tab")
    first = editor.editor_client
    b = RawClient(editor.port, own_origin(editor))
    try:
        wait_for(lambda: len(editor.server.get_clients()) == 2, what="the second tab")
        second = next(c for c in editor.server.get_clients() if c != first)
        wait_for(lambda: any(n[0] == second and n[1] == "Read-only" for n in editor.notifications),
                 what="the read-only notice")
        st = editor.state
        with editor.lock:
            st.select("hips")
            st.set_frame(0)
            editor.refresh(gui=True)
        keys = st.key_frames("hips")
        n = len(editor.notifications)
        b.gui(editor.key_btns, value="Set key")  # the read-only tab presses Set key
        wait_for(lambda: len(editor.notifications) > n, what="the refusal")
        assert editor.notifications[-1][0] == second and "ignored" in editor.notifications[-1][2]
        assert st.key_frames("hips") == keys
        a.gui(editor.key_btns, value="Set key")  # the editing tab may
        wait_for(lambda: 0 in st.key_frames("hips"), what="the key from the editing tab")
        a.close()  # the editing tab closes: the other one takes over
        wait_for(lambda: editor.editor_client == second, what="the second tab to be promoted")
        assert any(x[0] == second and "edits the document now" in x[2] for x in editor.notifications)
    finally:
        with editor.lock:
            st.clear_all("hips")
        b.close()
        with contextlib.suppress(Exception):
            a.close()
    wait_for(lambda: not editor.server.get_clients(), what="the clients to leave")


# ----------------------------------------------------------------------------------------------- busy port


def test_busy_explicit_port_is_refused(tmp_path: Path) -> None:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen(1)
        port = s.getsockname()[1]
        st = EditorState.from_default(ik_backend="numpy")
        with pytest.raises(InvalidInputError, match=f"port {port} on 127.0.0.1 is not available"):
            EditorServer(st, port=port, environment_map=False, warm_numba=False, root=tmp_path)


def test_cli_busy_port_error_and_real_url(tmp_path: Path) -> None:
    code = "import sys; from animkit.cli.main import main; sys.exit(main())"
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen(1)
        port = s.getsockname()[1]
        res = subprocess.run([sys.executable, "-c", code, "edit", "--no-env-map", "--port", str(port)],
                             capture_output=True, text=True, cwd=str(tmp_path), timeout=120)
    assert res.returncode == 1
    assert f"animkit: error: port {port} on 127.0.0.1 is not available" in res.stderr
    assert "Traceback" not in res.stderr
    # a free explicit port: the printed URL is the one served
    port = __import__("animkit.editor.server", fromlist=["free_port"]).free_port()
    proc = subprocess.Popen([sys.executable, "-c", code, "edit", "--no-env-map", "--port", str(port),
                             "--allow-host", "studio.test"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=str(tmp_path))
    try:
        assert proc.stdout is not None
        line = ""
        end = time.monotonic() + 90
        while time.monotonic() < end and not line.startswith("animkit editor: "):
            line = proc.stdout.readline()
        assert line.split()[2] == f"http://127.0.0.1:{port}"
        assert f"saves go to {tmp_path.resolve()}" in line
        assert http_get(port, f"127.0.0.1:{port}")[0] == 200
        assert http_get(port, f"studio.test:{port}")[0] == 200  # --allow-host
        assert http_get(port, f"evil.test:{port}")[0] == 421
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=10)


# ------------------------------------------------------------------------------------- the pair after a kill

_KILL_SCRIPT = r"""
import os, signal, sys
import animkit._fileio as fio
from animkit.editor import EditorState
st = EditorState.from_default(ik_backend="numpy")
st.select("forearm_l"); st.set_dof(0, -0.5); st.set_key()
out = sys.argv[1]
kill_at = int(sys.argv[2])
real = os.replace
calls = []
def replace(src, dst):
    calls.append(dst)
    if len(calls) == kill_at:
        os.kill(os.getpid(), signal.SIGKILL)
    real(src, dst)
fio.os.replace = replace
st.save(out)
"""


def _save_then_killed_save(tmp_path: Path, kill_at: int) -> Path:
    out = tmp_path / "walk.glb"
    st = EditorState.from_default(ik_backend="numpy")
    st.save(out)  # the first, complete pair
    assert check_saved_pair(out) is None
    res = subprocess.run([sys.executable, "-c", _KILL_SCRIPT, str(out), str(kill_at)], capture_output=True,
                         text=True, timeout=120)
    assert res.returncode == -signal.SIGKILL, res.stderr
    return out


def test_kill_between_the_two_renames_is_detected(tmp_path: Path) -> None:
    # renames: the glb's inner write, the clip's inner write, the glb into place, then the clip (killed)
    out = _save_then_killed_save(tmp_path, kill_at=4)
    clip = tmp_path / "walk.clip.json"
    msg = check_saved_pair(out)
    assert msg is not None and "different saves" in msg
    assert check_saved_pair(clip) == msg
    with pytest.warns(EditorPairWarning, match="different saves"):
        EditorState.from_file(out, ik_backend="numpy")
    with pytest.warns(EditorPairWarning, match="different saves"):
        EditorState.from_file(clip, ik_backend="numpy")
    stale = [p.name for p in tmp_path.iterdir() if p.name.endswith(".tmp")]
    assert stale, "the killed save left its temporary clip"
    # the editor cleans them on start
    srv = EditorServer(EditorState.from_default(ik_backend="numpy"), environment_map=False, warm_numba=False,
                       root=tmp_path)
    try:
        assert sorted(p.name for p in srv.stale_removed) == sorted(stale)
        assert sorted(p.name for p in tmp_path.iterdir()) == ["walk.clip.json", "walk.glb"]
    finally:
        srv.close()


def test_kill_before_the_renames_leaves_the_old_pair(tmp_path: Path) -> None:
    out = _save_then_killed_save(tmp_path, kill_at=3)
    assert check_saved_pair(out) is None  # both old: still one save
    with warnings.catch_warnings():
        warnings.simplefilter("error", EditorPairWarning)
        again = EditorState.from_file(out, ik_backend="numpy")
    assert again.key_frames("forearm_l") == []  # the old save had no key


def test_dirty_flag_follows_edits_undo_and_save(tmp_path: Path) -> None:
    st = EditorState.from_default(ik_backend="numpy")
    assert not st.dirty
    st.set_dof(0, 0.1)
    assert st.dirty
    st.save(tmp_path / "a.glb")
    assert not st.dirty
    st.undo()
    assert st.dirty
    again = EditorState.from_file(tmp_path / "a.clip.json", ik_backend="numpy")
    assert not again.dirty


def test_editor_refuses_to_serve_when_the_guard_cannot_be_installed(tmp_path: Path,
                                                                   monkeypatch: pytest.MonkeyPatch) -> None:
    import animkit.editor.server as server_mod
    from animkit.editor.security import GuardError

    @contextlib.contextmanager
    def never_called(_policy: Any, _extra: Any = None) -> Iterator[list[Any]]:
        yield []  # as if viser no longer served through websockets' serve()

    monkeypatch.setattr(server_mod, "install_request_guard", never_called)
    port = server_mod.free_port()
    with pytest.raises(GuardError, match="refusing to serve"):
        EditorServer(EditorState.from_default(ik_backend="numpy"), port=port, environment_map=False,
                     warm_numba=False, root=tmp_path)
    time.sleep(0.5)
    with socket.socket() as s, pytest.raises(OSError):
        s.settimeout(2.0)
        s.connect(("127.0.0.1", port))  # nothing listens
