"""The editor's browser front end: a viser server showing and editing one :class:`~animkit.editor.EditorState`.

Imports viser lazily (the ``edit`` extra: ``pip install "animkit[edit]"``).  The page shows the skinned mesh (skinned
in numpy and sent as one vertex array per update), the bones (line segments, the selected one highlighted), the
joints (points), the motion path of the selected bone's tip, IK handles (a translate gizmo each) and, in paint mode,
the selected bone's weights as a heat-map point cloud on the mesh.  The side panel holds the timeline (frame slider
with key marks, play / pause, fps, range), the key buttons (Set key / Set all / Clear / Clear all), per-DoF
sliders inside the joint limits, the spline kind, IK, weight paint (bone = the selected one, mode, radius,
strength, recompute capsule weights), undo / redo and save.

Clicking the mesh selects the bone with the largest weight under the cursor (paint mode: paints a dab there
and moves the brush cursor to it; dragging the brush cursor paints a stroke, one undo step per drag).

Security (``docs/editor.md``, "Security model"): binds ``127.0.0.1`` unless a host is given; answers only requests
whose ``Host`` names this machine and WebSocket upgrades from the editor's own page (:mod:`animkit.editor.security`,
put in front of viser's handler); writes only inside the save root (the opened file's folder, or ``root``), after
resolving symlinks; one browser tab edits at a time, the others follow read-only; viser's share tunnel is off
(button hidden, requests ignored).  Every failed action shows a notification in the browser.
"""

from __future__ import annotations

import contextlib
import logging
import os
import socket
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .. import backend as _backend
from ..errors import AnimkitError, InvalidInputError, MissingDependencyError
from .security import GuardError, RequestPolicy, confine_path, install_request_guard
from .state import PAINT_MODES, PROPERTIES, EditorState

__all__ = ["EditorServer", "free_port", "ray_mesh_hit"]

Array = NDArray[np.float64]

_BONE_RGB = np.array([200, 200, 210], dtype=np.uint8)
_SELECTED_RGB = np.array([255, 140, 0], dtype=np.uint8)
_JOINT_RGB = np.array([30, 30, 40], dtype=np.uint8)


log = logging.getLogger("animkit.editor")


def free_port(host: str = "127.0.0.1") -> int:
    """A TCP port that is free on ``host`` right now (the OS picks it)."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    with socket.socket(family, socket.SOCK_STREAM) as s:
        s.bind((host, 0))
        return int(s.getsockname()[1])


def _port_in_use(host: str, port: int) -> OSError | None:
    """The error binding ``port`` on ``host`` gives now (as asyncio would bind it), or None when it is free."""
    try:
        infos = socket.getaddrinfo(host or None, port, type=socket.SOCK_STREAM, flags=socket.AI_PASSIVE)
    except OSError as err:
        return err
    for family, kind, proto, _, addr in infos:
        with socket.socket(family, kind, proto) as s:
            s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # asyncio's default on POSIX
            try:
                s.bind(addr)
            except OSError as err:
                return err
    return None


def _os_message(err: OSError) -> str:
    what = err.strerror or str(err)
    return f"{what}: {err.filename}" if err.filename else what


def ray_mesh_hit(origin: Any, direction: Any, vertices: Array, triangles: NDArray[np.int64]) -> Array | None:
    """First intersection (3,) of a ray with a triangle mesh (Moller-Trumbore, all triangles at once), or None."""
    o = np.asarray(origin, dtype=float)
    d = np.asarray(direction, dtype=float)
    d = d / max(float(np.linalg.norm(d)), 1e-300)
    a, b, c = (vertices[triangles[:, k]] for k in range(3))
    e1, e2 = b - a, c - a
    p = np.cross(d, e2)
    det = np.einsum("ij,ij->i", e1, p)
    ok = np.abs(det) > 1e-12
    inv = np.divide(1.0, det, out=np.zeros_like(det), where=ok)
    s = o - a
    u = np.einsum("ij,ij->i", s, p) * inv
    q = np.cross(s, e1)
    v = (q @ d) * inv
    t = np.einsum("ij,ij->i", e2, q) * inv
    hit = ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 0)
    if not hit.any():
        return None
    k = int(np.argmin(np.where(hit, t, np.inf)))
    return np.asarray(o + t[k] * d)


def _viser() -> Any:
    try:
        import viser
    except ImportError as err:  # pragma: no cover - depends on the install
        raise MissingDependencyError('the editor needs viser: pip install "animkit[edit]"') from err
    return viser


def _limit(x: float, fallback: float) -> float:
    return float(x) if np.isfinite(x) else fallback


class EditorServer:
    """Serve ``state`` in the browser.

    Parameters
    ----------
    state : EditorState
    host : str
        Interface to bind (default loopback only).
    port : int, optional
        TCP port (default: a free one).
    environment_map : bool
        viser's HDRI environment lighting (costs ~20 s per page load in software WebGL: tests turn it off).
    save_path : path, optional
        Where the Save button writes (``.glb``, plus ``<stem>.clip.json`` beside it); default
        ``<source stem>.edit.glb`` or ``animkit_edit.glb`` in the save root.  A relative path is taken inside
        ``root``; an absolute one must lie inside it.
    warm_numba : bool
        Compile the IK kernel in a background thread and use it once ready (IK runs on numpy until then); only
        when ``ANIMKIT_BACKEND`` is ``auto`` (the default) and numba is installed.
    root : path, optional
        The save root: the browser's "Save as" path (and the preview) must lie inside it, after resolving
        symlinks (:func:`animkit.editor.security.confine_path`).  Default: the folder of ``save_path`` if given,
        else of the opened file, else the working folder.  Stale temporary files of animkit's in it are removed
        on start.
    allowed_hosts : iterable of str
        Host names to answer to besides ``localhost``, loopback addresses and the bound address.

    Attributes
    ----------
    server : viser.ViserServer
    url : str
        ``http://host:port`` with the port actually bound.
    root : Path
        The save root (resolved).
    policy : animkit.editor.security.RequestPolicy
        The Host / Origin rules; ``policy.refused`` lists refused requests.
    editor_client : int or None
        viser client id of the tab that may edit (the first to connect); the others are read-only.
    lock : threading.RLock
        Held while the state is edited and the scene updated (GUI callbacks run on viser's threads).

    Raises
    ------
    InvalidInputError
        An explicit ``port`` that is already in use, or a ``save_path`` outside ``root``.
    """

    def __init__(self, state: EditorState, *, host: str = "127.0.0.1", port: int | None = None,
                 environment_map: bool = True, save_path: str | Path | None = None, warm_numba: bool = True,
                 verbose: bool = False, root: str | Path | None = None,
                 allowed_hosts: tuple[str, ...] | list[str] = ()) -> None:
        from .._fileio import clean_stale_temps

        viser = _viser()
        self.state = state
        self.lock = threading.RLock()
        self.host = host
        src = state.source
        # the save root: every path the browser names must stay inside it
        if root is not None:
            base = Path(root)
        elif save_path is not None:
            base = Path(save_path).absolute().parent
        elif src is not None:
            base = Path(src).absolute().parent
        else:
            base = Path.cwd()
        if not base.is_dir():
            raise InvalidInputError(f"the save root {str(base)!r} is not a folder")
        self.root = base.resolve()
        if save_path is not None:
            self.save_path = self.confine(save_path, "save path")
        else:
            self.save_path = self.root / (f"{src.stem}.edit.glb" if src is not None else "animkit_edit.glb")
        self.paint_mode = False
        self.updates = 0
        self.messages: list[str] = []
        self.notifications: list[tuple[int | None, str, str]] = []  # (client id, title, text) sent, for tests
        self.editor_client: int | None = None
        self._notice_at: dict[int, float] = {}
        self._closing = threading.Event()
        self._syncing = False
        self._handles: dict[int, Any] = {}
        self.stale_removed = clean_stale_temps(self.root)  # temporary files of killed saves
        explicit = port is not None
        want = int(port) if port is not None else free_port(host)
        if explicit:
            busy = _port_in_use(host, want)
            if busy is not None:
                raise InvalidInputError(f"port {want} on {host} is not available ({busy.strerror or busy}); give "
                                        "another --port, or none for a free one")
        self.policy = RequestPolicy(host, allowed_hosts)
        with install_request_guard(self.policy) as guards:
            self.server = viser.ViserServer(host=host, port=want, verbose=verbose)
        if not guards:
            with contextlib.suppress(Exception):
                self.server.stop()
            raise GuardError(f"viser {getattr(viser, '__version__', '?')} did not serve through "
                             "websockets.asyncio.server.serve: cannot check Host / Origin, refusing to serve")
        self.port = int(self.server.get_port())
        if explicit and self.port != want:  # taken between the check and viser's bind: viser moved on silently
            with contextlib.suppress(Exception):
                self.server.stop()
            raise InvalidInputError(f"port {want} on {host} was taken; give another --port, or none for a free one")
        self._disable_share_tunnel()
        self.server.on_client_connect(self._on_connect)
        self.server.on_client_disconnect(self._on_disconnect)
        self.server.gui.configure_theme(show_share_button=False, control_width="medium")
        self.server.scene.set_up_direction("+y")
        self.server.initial_camera.position = (0.0, 1.3, 3.2)
        self.server.initial_camera.look_at = (0.0, 0.9, 0.0)
        if not environment_map:
            self.server.scene.configure_environment_map(hdri=None)
        if warm_numba and _backend.requested() == "auto" and _backend.numba_available():
            state.ik_backend = "numpy"
            threading.Thread(target=self._warm_numba, daemon=True, name="animkit-ik-warmup").start()
        with self.lock:
            self._build_scene()
            self._build_gui()
            self.refresh(gui=True)
        self._player = threading.Thread(target=self._play_loop, daemon=True, name="animkit-editor-play")
        self._player.start()

    # ------------------------------------------------------------------ lifecycle
    @property
    def url(self) -> str:
        h = "localhost" if self.host in ("0.0.0.0", "::", "") else self.host
        return f"http://[{h}]:{self.port}" if ":" in h else f"http://{h}:{self.port}"

    def _disable_share_tunnel(self) -> None:
        """The share button is hidden; also ignore a client's request for a share URL (an external tunnel)."""
        with contextlib.suppress(Exception):
            from viser import _messages

            ws = self.server._websock_server
            for msg in (_messages.ShareUrlRequest, _messages.ShareUrlDisconnect):
                ws.unregister_handler(msg)

    # ------------------------------------------------------------------ clients: one editor at a time
    def _on_connect(self, client: Any) -> None:
        cid = int(client.client_id)
        with self.lock:
            if self.editor_client is None or self.editor_client not in self.server.get_clients():
                self.editor_client = cid
                promoted = True
            else:
                promoted = False
        if promoted:
            self._send(client, "animkit", "This tab edits the document.", auto_close=4.0)
        else:
            self._send(client, "Read-only", f"Another tab (client {self.editor_client}) is editing this document; "
                       "this one follows it. Close that tab to edit here.", auto_close=None)

    def _on_disconnect(self, client: Any) -> None:
        with self.lock:
            if self.editor_client != int(client.client_id):
                return
            rest = sorted(c for c in self.server.get_clients() if c != int(client.client_id))
            self.editor_client = rest[0] if rest else None
            nxt = self.server.get_clients().get(self.editor_client) if rest else None
        if nxt is not None:
            self._send(nxt, "animkit", "The editing tab closed: this tab edits the document now.", auto_close=6.0)

    def _may_edit(self, event: Any) -> bool:
        """True for the editing tab; a read-only tab gets a notice (at most every 3 s) and its change undone."""
        client = getattr(event, "client", None)
        if client is None:
            return False
        cid = int(client.client_id)
        if self.editor_client is None:
            self.editor_client = cid
        if cid == self.editor_client:
            return True
        now = time.monotonic()
        if now - self._notice_at.get(cid, -1e9) > 3.0:
            self._notice_at[cid] = now
            self._send(client, "Read-only", "Another tab is editing this document; changes here are ignored.",
                       auto_close=5.0)
        self.refresh(gui=True)  # put back what this tab changed in the shared widgets
        return False

    def close(self) -> None:
        """Stop playback and the server."""
        self._closing.set()
        with contextlib.suppress(Exception):
            self.server.stop()

    def __enter__(self) -> EditorServer:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def _warm_numba(self) -> None:
        """Compile or load the IK kernels off the GUI threads: an explicit ``backend="numba"`` call goes through
        :func:`animkit.backend.choose`, which marks them ready, so ``auto`` uses them from then on."""
        try:
            from ..ik import solve

            sk = self.state.skeleton
            solve(sk, {sk.n_bones - 1: np.asarray(self.state.joints_and_tips()[1][-1])}, pose=sk.zero_pose(),
                  steps=2, restarts=0, backend="numba")
        except Exception:  # numba missing or failing: stay on numpy
            return
        self.state.ik_backend = "auto"

    def _play_loop(self) -> None:
        while not self._closing.is_set():
            st = self.state
            if st.playing:
                with self.lock:
                    st.step(1)
                    self.refresh(gui=False)
                    self._sync_timeline()
            time.sleep(1.0 / max(st.fps, 1.0) if st.playing else 0.05)

    @contextlib.contextmanager
    def _sync(self) -> Iterator[None]:
        """Programmatic GUI updates inside: their callbacks must not edit the document."""
        old = self._syncing
        self._syncing = True
        try:
            yield
        finally:
            self._syncing = old

    def _user(self, event: Any) -> bool:
        return not self._syncing and getattr(event, "client", None) is not None

    def _guard(self, fn: Any) -> Any:
        """Run a GUI action under the lock, for the editing tab only; every failure becomes a notification."""
        def run(event: Any) -> None:
            if not self._user(event):
                return
            with self.lock:
                if not self._may_edit(event):
                    return
                self._attempt(event, fn, event)
        return run

    def _attempt(self, event: Any, fn: Any, *args: Any) -> bool:
        """Call ``fn(*args)``; an error becomes a notification to the event's tab (and a log line). True if done."""
        try:
            fn(*args)
            return True
        except AnimkitError as err:
            self._notify(event, str(err))
        except OSError as err:
            self._notify(event, _os_message(err))
        except Exception as err:  # a bug: keep the editor alive, tell the user, keep the traceback in the log
            log.exception("animkit editor: action failed")
            self._notify(event, f"internal error: {type(err).__name__}: {err}")
        return False

    def _send(self, client: Any, title: str, text: str, *, auto_close: float | None = 5.0,
              color: str | None = None) -> None:
        self.notifications.append((int(client.client_id), title, text))
        with contextlib.suppress(Exception):
            client.add_notification(title, text, auto_close_seconds=auto_close, color=color)

    def _notify(self, event: Any, text: str, title: str = "animkit") -> None:
        self.messages.append(text)
        client = getattr(event, "client", None)
        if client is not None:
            self._send(client, title, text, auto_close=8.0, color="red")
        else:
            self.notifications.append((None, title, text))
        with contextlib.suppress(Exception):
            self._sync_status()

    # ------------------------------------------------------------------ scene
    def _build_scene(self) -> None:
        st, sc = self.state, self.server.scene
        self.mesh = None
        if st.model.positions is not None and st.model.triangles is not None:
            v = st.skinned_vertices()
            assert v is not None
            self.mesh = sc.add_mesh_simple("/character/mesh", v.astype(np.float32),
                                           st.model.triangles.astype(np.uint32), color=(190, 170, 150),
                                           flat_shading=False, side="double")
        joints, tips = st.joints_and_tips()
        self.bones = sc.add_line_segments("/character/bones", np.stack([joints, tips], axis=1).astype(np.float32),
                                          self._bone_colors(), thickness=0.012)
        self.joints = sc.add_point_cloud("/character/joints", joints.astype(np.float32), _JOINT_RGB,
                                         point_size=0.03, point_shape="circle")
        self.path = sc.add_line_segments("/character/path", np.zeros((1, 2, 3), np.float32),
                                         np.array([40, 160, 60], np.uint8), thickness=0.006)
        self.heat = None
        if st.model.positions is not None:
            self.heat = sc.add_point_cloud("/character/weights", st.model.positions.astype(np.float32),
                                           np.zeros((st.model.positions.shape[0], 3), np.uint8),
                                           point_size=0.012, point_shape="circle", visible=False)
        self.fk_gizmo = sc.add_transform_controls("/fk/gizmo", scale=0.2, disable_axes=True, disable_sliders=True,
                                                  visible=False)
        self._in_fk_gizmo = False

        @self.fk_gizmo.on_update
        def _(event: Any) -> None:
            if self._syncing:
                return
            from ..transforms.quaternion import matrix_from_quat

            w, x, y, z = (float(c) for c in self.fk_gizmo.wxyz)
            with self.lock:
                if not self._may_edit(event):
                    return
                self._in_fk_gizmo = True
                try:
                    if self._attempt(event, self.state.set_bone_rotation, matrix_from_quat(np.array([x, y, z, w]))):
                        self.refresh(gui=False)
                        self._sync_sliders()
                        self._sync_status()
                finally:
                    self._in_fk_gizmo = False

        # paint mode: a brush cursor; dragging it paints continuously along the surface (one undo step per drag),
        # since viser's scene pointer events report clicks, not drags.  A click on the mesh moves it there.
        self.brush = sc.add_transform_controls("/paint/brush", scale=0.15, disable_rotations=True, visible=False)

        @self.brush.on_update
        def _(event: Any) -> None:
            if self._syncing or not self.paint_mode:
                return
            with self.lock:
                if not self._may_edit(event):
                    return
                if getattr(event, "phase", None) == "end":  # the drag is over: its dabs become one undo step
                    self.state.commit()
                    return
                if not self._attempt(event, lambda: self.state.paint(
                        np.asarray(self.brush.position, dtype=float), mode=self.paint_mode_dd.value,
                        radius=float(self.radius_sl.value), strength=float(self.strength_sl.value))):
                    return
                self.refresh(gui=False)
                self._sync_status()

        sc.add_grid("/grid", width=4.0, height=4.0, plane="xz")
        self.light = sc.add_light_directional("/lights/key", intensity=float(st.property("lights/key/intensity")[0]),
                                              position=(1.5, 3.0, 3.0))
        self.server.scene.on_click()(self._on_scene_click)

    def _bone_colors(self) -> NDArray[np.uint8]:
        c = np.broadcast_to(_BONE_RGB, (self.state.n_bones, 2, 3)).copy()
        c[self.state.selected] = _SELECTED_RGB
        return c

    def _add_handle_gizmo(self, bone: int, target: Array) -> None:
        gz = self.server.scene.add_transform_controls(f"/ik/{self.state.skeleton.names[bone]}", scale=0.18,
                                                      disable_rotations=True, position=tuple(target))

        @gz.on_update
        def _(event: Any) -> None:
            if self._syncing:
                return
            with self.lock:
                if not self._may_edit(event):
                    return
                if not self._attempt(event, lambda: self.state.move_handle(np.asarray(gz.position, dtype=float),
                                                                           bone=bone)):
                    return
                # a drag sends many updates: push the pose only, the panels are refreshed cheaply
                self.refresh(gui=False)
                self._sync_status()

        self._handles[bone] = gz

    def _sync_handles(self) -> None:
        want = self.state.handles
        for b in list(self._handles):
            if b not in want:
                self._handles.pop(b).remove()
        with self._sync():
            for b, t in want.items():
                if b not in self._handles:
                    self._add_handle_gizmo(b, t)
                elif not np.allclose(self._handles[b].position, t):
                    self._handles[b].position = tuple(t)

    def refresh(self, *, gui: bool = True) -> None:
        """Push the current pose (mesh vertices, bones, joints, handles, paint colours) and optionally the GUI."""
        st = self.state
        if self.mesh is not None:
            v = st.skinned_vertices()
            assert v is not None
            self.mesh.vertices = v.astype(np.float32)
        joints, tips = st.joints_and_tips()
        self.bones.points = np.stack([joints, tips], axis=1).astype(np.float32)
        self.bones.colors = self._bone_colors()
        self.joints.points = joints.astype(np.float32)
        with self._sync():
            self.brush.visible = self.paint_mode
        if self.heat is not None:
            self.heat.visible = self.paint_mode
            if self.paint_mode:
                v = st.skinned_vertices()
                assert v is not None
                self.heat.points = v.astype(np.float32)
                self.heat.colors = (st.weight_colors() * 255).astype(np.uint8)
        self._sync_handles()
        self._sync_fk_gizmo()
        self._apply_props()
        if gui:
            self._sync_gui()
        self.updates += 1

    def _sync_fk_gizmo(self) -> None:
        """The rotate gizmo sits on the selected joint with the bone's world orientation (not while it is dragged)."""
        on = bool(getattr(self, "fk_cb", None) is not None and self.fk_cb.value)
        with self._sync():
            self.fk_gizmo.visible = on
            if on and not self._in_fk_gizmo:
                from ..transforms.quaternion import quat_from_matrix

                st = self.state
                joints, _ = st.joints_and_tips()
                q = np.asarray(quat_from_matrix(st.bone_world_rotation()))
                self.fk_gizmo.position = tuple(float(c) for c in joints[st.selected])
                self.fk_gizmo.wxyz = (float(q[3]), float(q[0]), float(q[1]), float(q[2]))

    def _sync_sliders(self) -> None:
        st = self.state
        with self._sync():
            for k, sl in enumerate(self.dof_sliders):
                sl.value = float(np.clip(st.pose[st.selected, k], sl.min, sl.max))

    def _motion_path(self) -> None:
        st = self.state
        frames = np.arange(st.start, st.end + 1, dtype=float)
        if not st.key_frames():
            self.path.visible = False
            return
        pose, trans = st.pose_at(frames)
        tips = np.asarray(st.fk(pose, trans).tips)[:, st.selected]
        self.path.points = np.stack([tips[:-1], tips[1:]], axis=1).astype(np.float32)
        self.path.visible = True

    # ------------------------------------------------------------------ GUI
    def _build_gui(self) -> None:
        from ..splines import KINDS

        st, gui = self.state, self.server.gui
        names = list(st.skeleton.names)
        gui.add_markdown("**animkit editor** - click the mesh to select a bone")
        with gui.add_folder("Bone"):
            self.bone_dd = gui.add_dropdown("Bone", tuple(names), initial_value=names[st.selected])
            self.dof_sliders = [gui.add_slider(f"Rot {a}", -3.1416, 3.1416, 0.001, 0.0) for a in "xyz"]
            self.fk_cb = gui.add_checkbox("Rotate gizmo", False)
            self.kind_dd = gui.add_dropdown("Spline", tuple(KINDS), initial_value=st.kind())
            self.curve = None
            with contextlib.suppress(Exception):  # the plot panel is a nicety: never block the editor on it
                from viser import uplot

                x, ys = self._curve_data()
                self.curve = gui.add_uplot(
                    (x, *ys), (uplot.Series(label="frame"),
                               *(uplot.Series(label=a, stroke=c, width=2)
                                 for a, c in zip("xyz", ("#d62728", "#2ca02c", "#1f77b4"))),
                               uplot.Series(label="keys", stroke="#000000", width=0,
                                            points=uplot.Series_Points(show=True, size=7))),
                    title="channel (rad)", aspect=2.0)
        with gui.add_folder("Timeline"):
            self.frame_slider = gui.add_slider("Frame", st.start, st.end, 1, st.frame)
            self.keys_md = gui.add_markdown("")
            self.play_btn = gui.add_button("Play / Pause")
            self.fps_num = gui.add_number("FPS", st.fps, min=1.0, max=240.0, step=1.0)
            self.start_num = gui.add_number("Start", st.start, min=0, step=1)
            self.end_num = gui.add_number("End", st.end, min=1, step=1)
            self.key_btns = gui.add_button_group("Keys", ("Set key", "Set all", "Clear", "Clear all"))
        with gui.add_folder("Scene properties"):
            self.light_sl = gui.add_slider("Light", 0.0, 5.0, 0.05, float(st.property("lights/key/intensity")[0]))
            self.zoom_sl = gui.add_slider("Zoom", 0.25, 4.0, 0.05, float(st.property("cameras/main/zoom")[0]))
            rgb = tuple(round(255 * float(c)) for c in st.property("materials/skin/color"))
            self.color_rgb = gui.add_rgb("Skin colour", rgb)  # type: ignore[arg-type]
            self.prop_btns = gui.add_button_group("Props", ("Key props", "Clear props"))
            self.props_md = gui.add_markdown("")
        with gui.add_folder("IK"):
            self.ik_add = gui.add_button("Add handle on bone tip")
            self.ik_remove = gui.add_button("Remove handle")
            self.ik_md = gui.add_markdown("")
        with gui.add_folder("Weight paint"):
            self.paint_cb = gui.add_checkbox("Paint mode", False)
            self.paint_mode_dd = gui.add_dropdown("Brush", PAINT_MODES[:3], initial_value="add")
            self.radius_sl = gui.add_slider("Radius", 0.01, 0.5, 0.005, 0.06)
            self.strength_sl = gui.add_slider("Strength", 0.0, 1.0, 0.01, 0.5)
            self.recompute_btn = gui.add_button("Recompute capsule weights")
        with gui.add_folder("Edit"):
            self.undo_btns = gui.add_button_group("History", ("Undo", "Redo"))
            self.save_path_txt = gui.add_text("Save as", self._shown_path(self.save_path))
            self.save_btn = gui.add_button("Save .glb + clip")
            self.preview_btn = gui.add_button("Render preview (.gif)")
            self.status_md = gui.add_markdown("")

        g = self._guard
        self.bone_dd.on_update(g(lambda e: self.select(self.bone_dd.value)))
        for k, sl in enumerate(self.dof_sliders):
            sl.on_update(g(lambda e, k=k, sl=sl: self._set_dof(k, sl.value)))
        self.fk_cb.on_update(g(lambda e: self.refresh(gui=False)))
        self.kind_dd.on_update(g(lambda e: self._edit(lambda: st.set_kind(self.kind_dd.value))))
        self.frame_slider.on_update(g(lambda e: self.set_frame(self.frame_slider.value)))
        self.play_btn.on_click(g(lambda e: self.toggle_play()))
        self.fps_num.on_update(g(lambda e: self._edit(lambda: st.set_fps(self.fps_num.value))))
        self.start_num.on_update(g(lambda e: self._edit(lambda: st.set_range(self.start_num.value, st.end))))
        self.end_num.on_update(g(lambda e: self._edit(lambda: st.set_range(st.start, self.end_num.value))))
        self.key_btns.on_click(g(lambda e: self.key_action(self.key_btns.value)))
        self.light_sl.on_update(g(lambda e: self._set_prop("lights/key/intensity", self.light_sl.value)))
        self.zoom_sl.on_update(g(lambda e: self._set_prop("cameras/main/zoom", self.zoom_sl.value)))
        self.color_rgb.on_update(g(lambda e: self._set_prop("materials/skin/color",
                                                            np.asarray(self.color_rgb.value) / 255.0)))
        self.prop_btns.on_click(g(lambda e: self._edit(lambda: self._key_props(self.prop_btns.value == "Key props"))))
        self.ik_add.on_click(g(lambda e: self._edit(st.add_handle)))
        self.ik_remove.on_click(g(lambda e: self._edit(st.remove_handle)))
        self.paint_cb.on_update(g(lambda e: self.set_paint_mode(self.paint_cb.value)))
        self.recompute_btn.on_click(g(lambda e: self._edit(st.recompute_weights)))
        self.undo_btns.on_click(g(lambda e: self._edit(st.undo if self.undo_btns.value == "Undo" else st.redo)))
        self.save_btn.on_click(g(lambda e: self.save(self.save_path_txt.value)))
        self.preview_btn.on_click(g(lambda e: self.render_preview()))

    def _edit(self, fn: Any) -> None:
        self.state.commit()
        fn()
        self.state.commit()
        self.refresh(gui=True)

    def _key_props(self, key: bool) -> None:
        for p in PROPERTIES:
            if key:
                self.state.key_property(p)
            else:
                self.state.clear_property(p)

    def _set_prop(self, path: str, value: Any) -> None:
        self.state.set_property(path, value)
        self._apply_props()
        self._sync_status()

    def _apply_props(self) -> None:
        """Light intensity, camera zoom (field of view / zoom) and the mesh colour from the state."""
        st = self.state
        self.light.intensity = float(st.property("lights/key/intensity")[0])
        if self.mesh is not None:
            self.mesh.color = tuple(round(255 * float(c)) for c in np.clip(st.property("materials/skin/color"), 0, 1))
        zoom = float(st.property("cameras/main/zoom")[0])
        fov = 2.0 * np.arctan(np.tan(np.radians(75.0) / 2.0) / max(zoom, 1e-3))
        for client in self.server.get_clients().values():
            with contextlib.suppress(Exception):
                client.camera.fov = float(fov)

    def _curve_data(self) -> tuple[Array, list[Array]]:
        st = self.state
        x = np.arange(st.start, st.end + 1, dtype=float)
        pose, _ = st.pose_at(x)
        ys = [pose[:, st.selected, k] for k in range(3)]
        keys = np.full(x.shape, np.nan)
        kf = [f for f in st.key_frames() if st.start <= f <= st.end]
        if kf:
            keys[np.asarray(kf) - st.start] = pose[np.asarray(kf) - st.start, st.selected, 0]
        return x, [*ys, keys]

    def _set_dof(self, k: int, value: float) -> None:
        self.state.set_dof(k, value)
        self.refresh(gui=False)
        self._sync_status()

    def _sync_timeline(self) -> None:
        with self._sync():
            self.frame_slider.value = self.state.frame

    def _sync_status(self) -> None:
        st = self.state
        keys = st.key_frames()
        self.keys_md.content = (f"Frame **{st.frame}** / [{st.start}, {st.end}] at {st.fps:g} fps  \n"
                                f"Keys of `{st.skeleton.names[st.selected]}`: "
                                + (", ".join(f"**{f}**" for f in keys) if keys else "none"))
        h = st.handles
        self.ik_md.content = ("Handles: " + ", ".join(st.skeleton.names[b] for b in h)
                              + f"  \nLoss: {st.handle_loss():.3g}") if h else "No handles"
        self.props_md.content = "Property keys: " + (", ".join(
            f"`{p.split('/')[0]}` {st.property_key_frames(p)}" for p in PROPERTIES if st.property_key_frames(p))
            or "none")
        self.status_md.content = (("**Unsaved changes**" if st.dirty else "Saved")
                                  + f" - undo: {len(st._undo)}, redo: {len(st._redo)}"
                                  + (f"  \n{self.messages[-1]}" if self.messages else ""))

    def _sync_gui(self) -> None:
        st = self.state
        b = st.selected
        lo, hi, active = st.dof_limits()
        pose = st.pose
        with self._sync():
            self.bone_dd.value = st.skeleton.names[b]
            for k, sl in enumerate(self.dof_sliders):
                sl.min = _limit(lo[k], -np.pi)
                sl.max = _limit(hi[k], np.pi)
                sl.disabled = not bool(active[k])
                sl.value = float(np.clip(pose[b, k], sl.min, sl.max))
            self.kind_dd.value = st.kind()
            self.frame_slider.min = st.start
            self.frame_slider.max = st.end
            self.frame_slider.value = st.frame
            with contextlib.suppress(Exception):  # viser has no public setter for slider marks
                from viser._gui_api import _build_slider_marks

                self.frame_slider._marks = _build_slider_marks(tuple(st.key_frames()) or None)
            self.fps_num.value = st.fps
            self.start_num.value = st.start
            self.end_num.value = st.end
            self.paint_cb.value = self.paint_mode
            self.light_sl.value = float(st.property("lights/key/intensity")[0])
            self.zoom_sl.value = float(st.property("cameras/main/zoom")[0])
            self.color_rgb.value = tuple(round(255 * float(c))  # type: ignore[assignment]
                                         for c in np.clip(st.property("materials/skin/color"), 0, 1))
        if self.curve is not None:
            x, ys = self._curve_data()
            with contextlib.suppress(Exception):
                self.curve.data = (x, *ys)
        self._motion_path()
        self._sync_status()

    # ------------------------------------------------------------------ actions (also used by tests)
    def select(self, bone: int | str) -> None:
        self.state.select(bone)
        self.refresh(gui=True)

    def set_frame(self, frame: int) -> None:
        self.state.set_frame(frame)
        self.refresh(gui=False)
        self._sync_status()
        self._sync_sliders()

    def toggle_play(self) -> None:
        self.state.playing = not self.state.playing

    def key_action(self, name: str) -> None:
        st = self.state
        action = {"Set key": st.set_key, "Set all": st.set_all, "Clear": st.clear,
                  "Clear all": st.clear_all}[name]
        self._edit(action)

    def set_paint_mode(self, on: bool) -> None:
        self.paint_mode = bool(on) and self.state.weights is not None
        self.refresh(gui=True)

    def _shown_path(self, p: Path) -> str:
        """A path as the "Save as" field shows it: relative to the save root."""
        try:
            return str(Path(p).absolute().relative_to(self.root))
        except ValueError:
            return str(p)

    def confine(self, path: str | Path, what: str = "save path") -> Path:
        """The file ``path`` names inside the save root (:func:`animkit.editor.security.confine_path`).

        A path given as absolute is accepted only when it already lies inside the root.
        """
        p = Path(path)
        if p.is_absolute():
            a = Path(os.path.abspath(p))
            if not (a.is_relative_to(self.root) or a.is_relative_to(self.root.absolute())):
                raise InvalidInputError(f"{what} {str(path)!r:.200} is outside the save folder {self.root}; give a "
                                        "path relative to it")
            rel = a.relative_to(self.root if a.is_relative_to(self.root) else self.root.absolute())
            return confine_path(str(rel), self.root, what=what)
        return confine_path(str(path), self.root, what=what)

    def save(self, path: str | Path) -> list[Path]:
        """Save the ``.glb`` + ``.clip.json`` pair at ``path``, confined to the save root (:meth:`confine`).

        Raises :class:`InvalidInputError` for a path outside the root, ``OSError`` when writing fails (missing
        folder, full disk, read-only folder); the document then stays :attr:`EditorState.dirty`.
        """
        target = self.confine(path)
        self.confine(target.with_name(target.stem + ".clip.json"), "clip path")  # a symlinked clip must stay in
        try:
            out = self.state.save(target)
        except OSError as err:
            raise OSError(err.errno, f"save failed, the document still has unsaved changes ({_os_message(err)})",
                          err.filename) from err
        self.messages.append("saved " + ", ".join(self._shown_path(p) for p in out))
        self._sync_status()
        return out

    def render_preview(self, path: str | Path | None = None) -> list[Path]:
        """Render the animation as a GIF beside the save path (``<stem>.preview.gif``), inside the save root."""
        if path is None:
            sp = Path(self.save_path_txt.value)
            path = sp.with_name(sp.stem + ".preview.gif")
        out = self.state.render_preview(self.confine(path, "preview path"))
        self.messages.append("rendered " + ", ".join(map(str, out)))
        self._sync_status()
        return out

    def _on_scene_click(self, event: Any) -> None:
        # one scene-level callback for every click: the ray is intersected with the skinned mesh here
        with self.lock:
            if not self._may_edit(event):
                return
        self._click(event.ray_origin, event.ray_direction, event)

    def _click(self, origin: Any, direction: Any, event: Any = None) -> None:
        st = self.state
        with self.lock:
            v = st.skinned_vertices()
            if v is None or st.model.triangles is None:
                return
            hit = ray_mesh_hit(origin, direction, v, st.model.triangles)
            if hit is None:
                return
            try:
                if self.paint_mode:
                    st.paint(hit, mode=self.paint_mode_dd.value, radius=float(self.radius_sl.value),
                             strength=float(self.strength_sl.value))
                    st.commit()
                    with self._sync():  # the brush cursor jumps to the dab, ready to be dragged on from there
                        self.brush.position = tuple(float(c) for c in hit)
                    self.refresh(gui=False)
                    self._sync_status()
                else:
                    vi = int(np.argmin(((v - hit) ** 2).sum(axis=1)))
                    w = st.weights
                    row = int(np.argmax(np.asarray(w.weights)[vi]))
                    self.select(int(np.asarray(w.indices)[vi, row]))
            except AnimkitError as err:
                self._notify(event, str(err))
