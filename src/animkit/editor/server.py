"""The editor's browser front end: a viser server showing and editing one :class:`~animkit.editor.EditorState`.

Imports viser lazily (the ``edit`` extra: ``pip install "animkit[edit]"``).  The 3D view is
:class:`~animkit.editor.viewport.Viewport` (the mesh skinned on the client, bones drawn through it, one active
gizmo, onion skins, the animated camera); the page script of :mod:`animkit.editor.page` adds keyboard shortcuts,
the unsaved-changes warning, a graph editor and a dope sheet.  The side panel holds the bone (DoF and position
sliders, spline kind, easing), the timeline (frame slider with key marks, play / pause, loop, fps, range, keys),
the pose (copy / paste / mirror), the scene properties (keyed one at a time), the camera, IK (handles with chain
length and pole, bake), weight paint, and the file (undo / redo, save, preview).

Security (``docs/editor.md``, "Security model"): binds ``127.0.0.1`` unless a host is given; answers only requests
whose ``Host`` names this machine and WebSocket upgrades from the editor's own page (:mod:`animkit.editor.security`,
put in front of viser's handler and of the page add-on); writes only inside the save root (the opened file's
folder, or ``root``), after resolving symlinks; one browser tab edits at a time, the others follow read-only (page
commands included: they travel as the tab's own GUI updates); viser's share tunnel is off.  Every failed action
shows a notification in the browser.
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
from .page import BRIDGE_LABEL, Bridge, PageAddon, state_html
from .security import GuardError, RequestPolicy, confine_path, install_request_guard
from .state import PAINT_MODES, PROPERTIES, EditorState
from .viewport import Viewport, ray_bone_pick, ray_mesh_hit, visible_region

__all__ = ["EditorServer", "free_port", "ray_bone_pick", "ray_mesh_hit"]

Array = NDArray[np.float64]

log = logging.getLogger("animkit.editor")

_COMPONENTS = ("Rot x", "Rot y", "Rot z", "Pos x", "Pos y", "Pos z")
_COLORS = ("#d62728", "#2ca02c", "#1f77b4", "#d62728", "#2ca02c", "#1f77b4")
PLAY_WIDGET_RATE = 10.0  # panel widget updates per second during playback (the view updates every frame)
EDIT_FOV = float(np.radians(45.0))  # vertical field of view of a new tab's editing view (viser's is 75 degrees:
# the figure, framed off-centre in the uncovered part of the view, would look stretched at its edge)
DEFAULT_PAGE = (1280.0, 800.0)  # px: the page framed before it reports its size (see frame_view)
DEFAULT_PANELS = (335.0, 250.0)  # px: viser's side panel ("medium") and the bottom panel covering that page
VIEW_COMMANDS = ("view_insets", "renderer")  # page commands a read-only tab may run (they touch its own view only)
CAMERA_REFIT_DELAY = 0.25  # s after a drag's last update before the animated camera is fitted to the new motion
ANTIALIAS = ("auto", "on", "off")  # the 3D view's multisampling (see EditorServer)
SHADING = ("auto", "standard", "toon")  # the mesh's material (see EditorServer)
_PROP_LABELS = {"lights/key/intensity": "Light", "cameras/main/zoom": "Zoom", "materials/skin/color": "Colour"}
_MAX_SAMPLES = 1500  # points of a curve sent to the graph editor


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


def _viser() -> Any:
    try:
        import viser
    except ImportError as err:  # pragma: no cover - depends on the install
        raise MissingDependencyError('the editor needs viser: pip install "animkit[edit]"') from err
    return viser


def _limit(x: float, fallback: float) -> float:
    return float(x) if np.isfinite(x) else fallback


def _drag_over(event: Any) -> bool:
    """A gizmo's update that ends its drag (viser sends a last update with ``phase == "end"``)."""
    return getattr(event, "phase", None) == "end"


def _runs(frames: list[int]) -> list[list[int]]:
    """Sorted frames as runs of consecutive frames ``[[first, last], ...]`` (a BVH's 2,752 keys are one run)."""
    out: list[list[int]] = []
    for f in frames:
        if out and f == out[-1][1] + 1:
            out[-1][1] = f
        else:
            out.append([f, f])
    return out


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
    xray : bool
        Draw the mesh see-through so that the bones show through it (the *X-ray* checkbox).
    client_skinning : bool
        Skin the mesh in the browser (an update sends the bone transforms); False sends the posed vertices on
        every update (also the fallback for meshes the client cannot skin, see :mod:`animkit.editor.viewport`).
    antialias : {"auto", "on", "off"}
        Multisampling of the 3D view: ``"auto"`` (default) turns it off when the browser renders WebGL in
        software (SwiftShader, llvmpipe: no GPU), where it costs a large share of every frame, and keeps it on a
        GPU.
    shading : {"auto", "standard", "toon"}
        The mesh's material: viser's physically based ``"standard"``, or ``"toon"`` (diffuse light in five
        steps: about half the cost of a software-rendered mesh).  ``"auto"`` (default) shades toon while a tab
        reports software WebGL (and until the first tab reports its renderer: a software renderer compiles
        every material it is given, slowly), standard when the tabs have GPUs.

    Attributes
    ----------
    server : viser.ViserServer
    view : Viewport
        The scene nodes (``view.mesh``, ``view.bones``, the gizmos, ``view.sent_vertices()``).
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
    loop : bool
        Playback wraps around the range (the *Loop* checkbox); else it stops at the end.

    Raises
    ------
    InvalidInputError
        An explicit ``port`` that is already in use, or a ``save_path`` outside ``root``.
    """

    def __init__(self, state: EditorState, *, host: str = "127.0.0.1", port: int | None = None,
                 environment_map: bool = True, save_path: str | Path | None = None, warm_numba: bool = True,
                 verbose: bool = False, root: str | Path | None = None,
                 allowed_hosts: tuple[str, ...] | list[str] = (), xray: bool = True,
                 client_skinning: bool = True, antialias: str = "auto", shading: str = "auto") -> None:
        from .._fileio import clean_stale_temps

        if antialias not in ANTIALIAS:
            raise InvalidInputError(f"antialias must be one of {', '.join(ANTIALIAS)}, not {antialias!r}")
        if shading not in SHADING:
            raise InvalidInputError(f"shading must be one of {', '.join(SHADING)}, not {shading!r}")
        self.shading = shading
        self._software: dict[int, bool] = {}  # client -> renders WebGL in software (as its page reports)

        viser = _viser()
        self.state = state
        self.lock = threading.RLock()
        self._batches = threading.local()  # depth of nested message batches (see _batch)
        self._refit_due: float | None = None  # when the animated camera is fitted to an edited motion
        self._insets: dict[int, tuple[float, float, float, float]] = {}  # client -> page view and panels (px)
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
        self.updates = 0
        self.loop = True
        self.messages: list[str] = []
        self.notifications: list[tuple[int | None, str, str]] = []  # (client id, title, text) sent, for tests
        self.editor_client: int | None = None
        self.clipboard: dict[str, Any] = {}
        self._notice_at: dict[int, float] = {}
        self._closing = threading.Event()
        self._syncing = False
        self._doc_rev: str | None = None  # the doc state last published
        self.stale_removed = clean_stale_temps(self.root)  # temporary files of killed saves
        explicit = port is not None
        want = int(port) if port is not None else free_port(host)
        if explicit:
            busy = _port_in_use(host, want)
            if busy is not None:
                raise InvalidInputError(f"port {want} on {host} is not available ({busy.strerror or busy}); give "
                                        "another --port, or none for a free one")
        self.policy = RequestPolicy(host, allowed_hosts)
        self.addon = PageAddon({"antialias": antialias})
        with install_request_guard(self.policy, self.addon.handle) as guards:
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
        # software WebGL pays for every shadow pass: the editor's view has none
        self.server.scene.configure_default_lights(True, cast_shadow=False)
        if not environment_map:
            self.server.scene.configure_environment_map(hdri=None)
        if warm_numba and _backend.requested() == "auto" and _backend.numba_available():
            state.ik_backend = "numpy"
            threading.Thread(target=self._warm_numba, daemon=True, name="animkit-ik-warmup").start()
        self.bridge = Bridge(self._commands(), self._command_failed)
        with self.lock:
            self.view = Viewport(self.server, state, xray=xray, client_skinning=client_skinning)
            self._apply_shading()
            self._scene_callbacks()
            self._build_gui()
            self.frame_view(initial=True)
            self.refresh(gui=True)
        self._player = threading.Thread(target=self._play_loop, daemon=True, name="animkit-editor-play")
        self._player.start()

    # compatibility with code written against the first editor
    @property
    def mesh(self) -> Any:
        return self.view.mesh

    @property
    def brush(self) -> Any:
        return self.view.brush

    @property
    def light(self) -> Any:
        return self.view.light

    @property
    def paint_mode(self) -> bool:
        return self.view.paint_mode

    @paint_mode.setter
    def paint_mode(self, on: bool) -> None:
        self.view.paint_mode = bool(on)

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
            self._insets.pop(int(client.client_id), None)
            if self._software.pop(int(client.client_id), None) is not None:
                self._apply_shading()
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
        """Step the timeline at the document's rate while playing (frames are dropped, not delayed, when an
        update takes longer than a frame)."""
        next_at = time.monotonic()
        widgets_at = 0.0  # when the panel's widgets were last synced during playback
        stale = False  # frames played since then
        while not self._closing.is_set():
            st = self.state
            if self._refit_due is not None and time.monotonic() >= self._refit_due:
                with self.lock, self._batch():
                    self._refit_camera()
            if not st.playing:
                if stale:  # stopped: the widgets show the frame it stopped on
                    with self.lock, self._batch():
                        self._sync_timeline()
                    stale = False
                next_at = time.monotonic()
                time.sleep(0.02)
                continue
            now = time.monotonic()
            period = 1.0 / max(st.fps, 1.0)
            if now < next_at:
                time.sleep(min(next_at - now, 0.05))
                continue
            steps = 1 + int((now - next_at) / period)
            next_at += steps * period
            with self.lock, self._batch():
                if st.playing:
                    st.step(steps, loop=self.loop)
                    self.refresh(gui=False)  # the view and the page script's state: every frame
                    # the panel's widgets (frame slider, pose sliders, properties) at most PLAY_WIDGET_RATE per
                    # second: each update re-renders viser's panel, which a software-rendered page pays per frame
                    if now - widgets_at >= 1.0 / PLAY_WIDGET_RATE:
                        widgets_at = now
                        self._sync_timeline()
                        stale = False
                    else:
                        stale = True

    # ------------------------------------------------------------------ notices of the state
    def _flush_notices(self, event: Any = None) -> None:
        """What an edit changed besides what was asked (``state.notices``) goes to the tab as a notification."""
        while self.state.notices:
            text = self.state.notices.pop(0)
            self.messages.append(text)
            client = getattr(event, "client", None)
            if client is None and self.editor_client is not None:
                client = self.server.get_clients().get(self.editor_client)
            if client is not None:
                self._send(client, "animkit", text, auto_close=8.0, color="yellow")
            else:
                self.notifications.append((None, "animkit", text))

    # ------------------------------------------------------------------ scene callbacks
    def _scene_callbacks(self) -> None:
        v = self.view

        @v.fk_gizmo.on_update
        def _(event: Any) -> None:
            if _drag_over(event):
                self._drag_end(event)
                return
            if self._syncing or v.syncing:
                return
            from ..transforms.quaternion import matrix_from_quat

            w, x, y, z = (float(c) for c in v.fk_gizmo.wxyz)
            with self.lock:
                if not self._may_edit(event):
                    return
                v.dragging = "rotate"
                if self._attempt(event, self.state.set_bone_rotation, matrix_from_quat(np.array([x, y, z, w]))):
                    self.refresh(gui=False)
                    self._sync_sliders()
                    self._sync_status()

        @v.move_gizmo.on_update
        def _(event: Any) -> None:
            if _drag_over(event):
                self._drag_end(event)
                return
            if self._syncing or v.syncing:
                return
            with self.lock:
                if not self._may_edit(event):
                    return
                target = v.move_target
                if target is None:
                    return
                v.dragging = "translate"
                p = np.asarray(v.move_gizmo.position, dtype=float)
                kind, b = target
                fn = ((lambda: self.state.move_handle(p, bone=b)) if kind == "ik"
                      else (lambda: self._move_root(b, p)))
                if self._attempt(event, fn):
                    self.refresh(gui=False)
                    self._sync_sliders()
                    self._sync_status()


        # paint mode: a brush cursor; dragging it paints continuously along the surface (one undo step per drag),
        # since viser's scene pointer events report clicks, not drags.  A click on the mesh moves it there.
        @v.brush.on_update
        def _(event: Any) -> None:
            if _drag_over(event):  # its dabs become one undo step
                self._drag_end(event)
                return
            if self._syncing or v.syncing or not v.paint_mode:
                return
            with self.lock:
                if not self._may_edit(event):
                    return
                if not self._attempt(event, lambda: self.state.paint(
                        np.asarray(v.brush.position, dtype=float), mode=self.paint_mode_dd.value,
                        radius=float(self.radius_sl.value), strength=float(self.strength_sl.value))):
                    return
                v.reskin()
                self.refresh(gui=False)
                self._sync_status()

        self.server.scene.on_click()(self._on_scene_click)

    def _drag_end(self, event: Any) -> None:
        with self.lock:
            self.view.dragging = None
            self.state.commit()
            if self._may_edit(event):
                self.refresh(gui=True)

    def _move_root(self, b: int, world_position: Array) -> None:
        """The translate gizmo on a free joint / root: the translation row that puts its joint there."""
        st = self.state
        sk = st.skeleton
        p = int(sk.parents[b])
        world = np.asarray(st.fk().world_from_bone)
        parent = world[p] if p >= 0 else np.eye(4)
        local = np.linalg.solve(parent, np.append(world_position, 1.0))[:3]
        st.set_translation(local - np.asarray(sk.offsets[b]), bone=b)

    # ------------------------------------------------------------------ GUI
    def _build_gui(self) -> None:
        from ..splines import EASINGS

        st, gui = self.state, self.server.gui
        names = list(st.skeleton.names)
        s = self.view.size
        gui.add_html('<b data-animkit-title="1">animkit editor</b> &ndash; click a bone to select it. '
                     '<small>I key, Alt+I clear, Space play, &larr;/&rarr; frame, &uarr;/&darr; next / previous '
                     'key, R rotate, G move, Esc no gizmo, Home frame the figure, Ctrl+Z / Ctrl+Shift+Z.</small>')
        self.bridge_txt = gui.add_text(BRIDGE_LABEL, "")
        self.anim_html = gui.add_html(state_html("anim", {}))
        self.doc_html = gui.add_html(state_html("doc", None))
        with gui.add_folder("Bone"):
            self.bone_dd = gui.add_dropdown("Bone", tuple(names), initial_value=names[st.selected])
            self.dof_sliders = [gui.add_slider(f"Rot {a}", -3.1416, 3.1416, 0.001, 0.0) for a in "xyz"]
            span = max(2.0 * s, 1.0)
            self.pos_sliders = [gui.add_slider(f"Pos {a}", -span, span, span / 1000, 0.0) for a in "xyz"]
            self.gizmo_btns = gui.add_button_group("Gizmo", ("None", "Rotate (R)", "Move (G)"))
            self.kind_dd = gui.add_dropdown("Spline", self._kind_options(), initial_value=st.kind())
            self.easing_dd = gui.add_dropdown("Easing", tuple(EASINGS), initial_value="sine-in-out",
                                              hint="the easing of the segment from the key at (or before) this "
                                                   "frame (an eased bone)")
            self.xray_cb = gui.add_checkbox("X-ray", self.view.xray, hint="see the bones through the mesh")
            self.onion_sl = gui.add_slider("Onion skin", 0, 5, 1, 0,
                                           hint="ghosts of the bone and its neighbours, frames before and after")
        with gui.add_folder("Timeline"):
            self.frame_slider = gui.add_slider("Frame", st.start, st.end, 1, st.frame)
            self.keys_md = gui.add_markdown("")
            self.play_btn = gui.add_button("Play / Pause")
            self.loop_cb = gui.add_checkbox("Loop", True)
            self.fps_num = gui.add_number("FPS", st.fps, min=1.0, max=1000.0, step=1.0)
            self.start_num = gui.add_number("Start", st.start, min=0, step=1)
            self.end_num = gui.add_number("End", st.end, min=1, step=1)
            self.key_btns = gui.add_button_group("Keys", ("Set key", "Set all", "Clear", "Clear all"))
            self.view_btn = gui.add_button("Frame the figure (Home)")
        with gui.add_folder("Pose", expand_by_default=False):
            self.pose_btns = gui.add_button_group("Pose", ("Copy", "Paste", "Paste mirrored"))
        with gui.add_folder("Scene properties", expand_by_default=False):
            self.light_sl = gui.add_slider("Light", 0.0, 5.0, 0.05, float(st.property("lights/key/intensity")[0]))
            self.zoom_sl = gui.add_slider("Zoom", 0.25, 4.0, 0.05, float(st.property("cameras/main/zoom")[0]),
                                          hint="the animated camera's zoom (its frustum in the view; the preview "
                                               "renders through it)")
            rgb = tuple(round(255 * float(c)) for c in st.property("materials/skin/color"))
            self.color_rgb = gui.add_rgb("Skin colour", rgb)  # type: ignore[arg-type]
            self.prop_key_btns = gui.add_button_group("Key", ("Light", "Zoom", "Colour", "All"))
            self.prop_clear_btns = gui.add_button_group("Clear", ("Light", "Zoom", "Colour", "All"))
            self.props_md = gui.add_markdown("")
            self.camera_btns = gui.add_button_group("View", ("Through camera", "Editing view"))
        with gui.add_folder("IK", expand_by_default=False):
            self.ik_add = gui.add_button("Add handle on bone tip")
            self.ik_remove = gui.add_button("Remove handle")
            self.chain_num = gui.add_number("Chain", min(3, max(1, st.n_bones)), min=1, max=max(1, st.n_bones), step=1,
                                            hint="bones the handle moves: this one and its ancestors")
            self.pole_cb = gui.add_checkbox("Pole target", False, hint="bend the chain towards a point")
            self.pole_vec = gui.add_vector3("Pole", (0.0, 0.0, 0.0), step=0.01 * s)
            self.bake_btn = gui.add_button("Bake IK (range)")
            self.ik_md = gui.add_markdown("")
        with gui.add_folder("Weight paint", expand_by_default=False):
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
        self.bridge_txt.on_update(self._on_bridge)
        self.bone_dd.on_update(g(lambda e: self.select(self.bone_dd.value)))
        for k, sl in enumerate(self.dof_sliders):
            sl.on_update(g(lambda e, k=k, sl=sl: self._set_dof(k, sl.value)))
        for k, sl in enumerate(self.pos_sliders):
            sl.on_update(g(lambda e, k=k, sl=sl: self._set_pos(k, sl.value)))
        self.gizmo_btns.on_click(g(lambda e: self.set_gizmo(
            {"None": "none", "Rotate (R)": "rotate", "Move (G)": "translate"}[self.gizmo_btns.value], e)))
        self.kind_dd.on_update(g(lambda e: self._set_kind(self.kind_dd.value)))
        self.easing_dd.on_update(g(lambda e: self._set_easing(self.easing_dd.value)))
        self.xray_cb.on_update(g(lambda e: self.view.set_xray(self.xray_cb.value)))
        self.onion_sl.on_update(g(lambda e: self._set_onion(self.onion_sl.value)))
        self.frame_slider.on_update(g(lambda e: self.set_frame(self.frame_slider.value)))
        self.play_btn.on_click(g(lambda e: self.toggle_play()))
        self.loop_cb.on_update(g(lambda e: setattr(self, "loop", bool(self.loop_cb.value))))
        self.fps_num.on_update(g(lambda e: self._edit(lambda: st.set_fps(self.fps_num.value))))
        self.start_num.on_update(g(lambda e: self._edit(lambda: st.set_range(self.start_num.value, st.end))))
        self.end_num.on_update(g(lambda e: self._edit(lambda: st.set_range(st.start, self.end_num.value))))
        self.key_btns.on_click(g(lambda e: self.key_action(self.key_btns.value)))
        self.view_btn.on_click(g(lambda e: self.frame_view()))
        self.pose_btns.on_click(g(lambda e: self.pose_action(self.pose_btns.value)))
        self.light_sl.on_update(g(lambda e: self._set_prop("lights/key/intensity", self.light_sl.value)))
        self.zoom_sl.on_update(g(lambda e: self._set_prop("cameras/main/zoom", self.zoom_sl.value)))
        self.color_rgb.on_update(g(lambda e: self._set_prop("materials/skin/color",
                                                            np.asarray(self.color_rgb.value) / 255.0)))
        self.prop_key_btns.on_click(g(lambda e: self._edit(lambda: self._key_props(self.prop_key_btns.value, True))))
        self.prop_clear_btns.on_click(g(lambda e: self._edit(
            lambda: self._key_props(self.prop_clear_btns.value, False))))
        self.camera_btns.on_click(g(lambda e: self.look_through_camera(e) if self.camera_btns.value ==
                                    "Through camera" else self.frame_view()))
        self.ik_add.on_click(g(lambda e: self._add_handle()))
        self.ik_remove.on_click(g(lambda e: self._edit(st.remove_handle)))
        self.chain_num.on_update(g(lambda e: self._handle_options(chain=int(self.chain_num.value))))
        self.pole_cb.on_update(g(lambda e: self._toggle_pole(bool(self.pole_cb.value))))
        self.pole_vec.on_update(g(lambda e: self._handle_options(pole=np.asarray(self.pole_vec.value, float))
                                  if self.pole_cb.value else None))
        self.bake_btn.on_click(g(lambda e: self._edit(st.bake_ik)))
        self.paint_cb.on_update(g(lambda e: self.set_paint_mode(self.paint_cb.value)))
        self.recompute_btn.on_click(g(lambda e: self._edit(self._recompute_weights)))
        self.undo_btns.on_click(g(lambda e: self._edit(st.undo if self.undo_btns.value == "Undo" else st.redo)))
        self.save_btn.on_click(g(lambda e: self.save(self.save_path_txt.value)))
        self.preview_btn.on_click(g(lambda e: self.render_preview()))

    def _recompute_weights(self) -> None:
        self.state.recompute_weights()
        self.view.reskin()

    def _kind_options(self) -> tuple[str, ...]:
        """The spline menu: every kind, the ones the bone's keys cannot make marked (and refused when chosen)."""
        from ..splines import KINDS

        st = self.state
        out = []
        for k in KINDS:
            why = st.kind_problem(k)
            out.append(k if why is None else f"{k} (needs 4 keys)" if "4 keys" in why else f"{k} (refused)")
        return tuple(out)

    def _set_kind(self, label: str) -> None:
        kind = label.split(" (")[0]
        if kind == self.state.kind():
            return
        try:
            self._edit(lambda: self.state.set_kind(kind))
        finally:
            with self._sync():
                self.kind_dd.value = self.state.kind()

    def _set_easing(self, easing: str) -> None:
        st = self.state
        frames = [f for f in st.key_frames() if f <= st.frame]
        if st.kind() != "eased" or not frames:
            raise InvalidInputError("choose the eased spline and key the bone first; the easing applies to the "
                                    "segment from the key at or before the current frame")
        self._edit(lambda: st.set_key_easing(frames[-1], easing))

    def _set_onion(self, n: Any) -> None:
        self.view.onion = int(n)
        self.refresh(gui=False)

    def _add_handle(self) -> None:
        st = self.state
        self._edit(lambda: st.add_handle(chain=int(self.chain_num.value)))
        self.view.mode = "translate"
        self.refresh(gui=True)

    def _handle_options(self, **options: Any) -> None:
        st = self.state
        if st.selected not in st.doc.handles:
            return
        st.set_handle_options(**options)
        self.refresh(gui=False)
        self._sync_status()

    def _toggle_pole(self, on: bool) -> None:
        st = self.state
        if st.selected not in st.doc.handles:
            raise InvalidInputError("select a bone with an IK handle first")
        if not on:
            self._edit(lambda: st.set_handle_options(pole=None))
            return
        chain = st.ik_chain()
        joints, tips = st.joints_and_tips()
        if len(chain) < 2:
            raise InvalidInputError("a pole needs a chain of 2 bones or more")
        mid = tips[chain[-1]]
        top = joints[chain[-1]]
        pole = mid + (mid - 0.5 * (top + tips[st.selected])) * 2.0
        self._edit(lambda: st.set_handle_options(pole=pole))

    def _edit(self, fn: Any) -> None:
        self.state.commit()
        fn()
        self.state.commit()
        self.refresh(gui=True)

    def _key_props(self, which: str, key: bool) -> None:
        paths = [p for p in PROPERTIES if which == "All" or _PROP_LABELS[p] == which]
        for p in paths:
            if key:
                self.state.key_property(p)
            else:
                self.state.clear_property(p)

    def _set_prop(self, path: str, value: Any) -> None:
        self.state.set_property(path, value)
        self._apply_props()
        self._sync_status()

    def _apply_props(self, *, refit: bool = True) -> None:
        """Light intensity, mesh colour and the animated camera's frustum from the state (the editing view keeps
        its own camera).  ``refit=False`` (the updates of a drag) places the frustum on the motion as last fitted
        and fits it to the edited motion CAMERA_REFIT_DELAY after the drag's last update (the fit samples the
        whole range: most of a drag update's time otherwise)."""
        st = self.state
        self.view.light.intensity = float(st.property("lights/key/intensity")[0])
        if self.view.mesh is not None:
            self.view.mesh.color = tuple(round(255 * float(c))
                                         for c in np.clip(st.property("materials/skin/color"), 0, 1))
        if refit or not st.motion_stale():
            self._refit_camera()
        else:
            self.view.camera(refit=False)
            self._refit_due = time.monotonic() + CAMERA_REFIT_DELAY

    def _refit_camera(self) -> None:
        self._refit_due = None
        self.view.camera()

    def _set_dof(self, k: int, value: float) -> None:
        self.state.set_dof(k, value)
        self.refresh(gui=False)
        self._sync_status()

    def _set_pos(self, k: int, value: float) -> None:
        self.state.set_translation(value, component=k)
        self.refresh(gui=False)
        self._sync_status()

    def _sync_timeline(self) -> None:
        with self._sync():
            self.frame_slider.value = self.state.frame
            self._sync_props_widgets()
            self._sync_sliders()
        self._publish()

    def _keys_text(self, frames: list[int]) -> str:
        if not frames:
            return "none"
        if len(frames) <= 16:
            return ", ".join(f"**{f}**" for f in frames)
        runs = _runs(frames)
        if len(runs) <= 4:
            return f"{len(frames)} keys: " + ", ".join(f"**{a}-{b}**" if a != b else f"**{a}**" for a, b in runs)
        return f"{len(frames)} keys, frames **{frames[0]}** to **{frames[-1]}**"

    def _sync_status(self) -> None:
        st = self.state
        self.keys_md.content = (f"Frame **{st.frame}** / [{st.start}, {st.end}] at {st.fps:g} fps  \n"
                                f"Keys of `{st.skeleton.names[st.selected]}`: " + self._keys_text(st.key_frames()))
        h = st.doc.handles
        if h:
            hs = [f"{st.skeleton.names[b]} (chain {x.chain}{', pole' if x.pole is not None else ''})"
                  for b, x in h.items()]
            self.ik_md.content = "Handles: " + ", ".join(hs) + f"  \nLoss: {st.handle_loss():.3g}"
        else:
            self.ik_md.content = "No handles"
        self.props_md.content = "Property keys: " + (", ".join(
            f"{_PROP_LABELS[p]} {self._keys_text(st.property_key_frames(p))}" for p in PROPERTIES
            if st.property_key_frames(p)) or "none")
        self.status_md.content = (("**Unsaved changes**" if st.dirty else "Saved")
                                  + f" - undo: {len(st._undo)}, redo: {len(st._redo)}"
                                  + (f"  \n{self.messages[-1]}" if self.messages else ""))
        self._publish()

    def _sync_props_widgets(self) -> None:
        st = self.state
        self.light_sl.value = float(st.property("lights/key/intensity")[0])
        self.zoom_sl.value = float(st.property("cameras/main/zoom")[0])
        self.color_rgb.value = tuple(round(255 * float(c))  # type: ignore[assignment]
                                     for c in np.clip(st.property("materials/skin/color"), 0, 1))

    def _sync_sliders(self) -> None:
        st = self.state
        b = st.selected
        with self._sync():
            for k, sl in enumerate(self.dof_sliders):
                sl.value = float(np.clip(st.doc.pose[b, k], sl.min, sl.max))
            for k, sl in enumerate(self.pos_sliders):
                sl.value = float(np.clip(st.doc.translations[b, k], sl.min, sl.max))

    def _sync_gui(self) -> None:
        st = self.state
        b = st.selected
        lo, hi, active = st.dof_limits()
        pose = st.pose
        movable = self.view.translate_target() is not None and st.skeleton.joint_kinds[b] in ("free", "ball") \
            and (st.skeleton.joint_kinds[b] == "free" or int(st.skeleton.parents[b]) < 0)
        with self._sync():
            self.bone_dd.value = st.skeleton.names[b]
            for k, sl in enumerate(self.dof_sliders):
                sl.min = _limit(lo[k], -np.pi)
                sl.max = _limit(hi[k], np.pi)
                sl.disabled = not bool(active[k])
                sl.value = float(np.clip(pose[b, k], sl.min, sl.max))
            span = max(2.0 * self.view.size, 1.0)
            for k, sl in enumerate(self.pos_sliders):
                c = float(st.doc.translations[b, k])
                sl.min, sl.max = min(-span, c - span), max(span, c + span)
                sl.disabled = not movable
                sl.value = c
            self.kind_dd.options = self._kind_options()
            self.kind_dd.value = next(o for o in self.kind_dd.options if o.split(" (")[0] == st.kind())
            self.frame_slider.min = st.start
            self.frame_slider.max = st.end
            self.frame_slider.value = st.frame
            kf = st.key_frames()
            with contextlib.suppress(Exception):  # viser has no public setter for slider marks
                from viser._gui_api import _build_slider_marks

                self.frame_slider._marks = _build_slider_marks(tuple(kf) if 0 < len(kf) <= 120 else None)
            self.fps_num.value = st.fps
            self.start_num.value = st.start
            self.end_num.value = st.end
            self.paint_cb.value = self.view.paint_mode
            self.xray_cb.value = self.view.xray
            self._sync_props_widgets()
            h = st.doc.handles.get(b)
            if h is not None:
                self.chain_num.value = h.chain
                self.pole_cb.value = h.pole is not None
                if h.pole is not None:
                    self.pole_vec.value = tuple(float(c) for c in h.pole)
        self.view.motion_path()
        self._sync_status()
        self._publish(doc=True)

    # ------------------------------------------------------------------ what the page script sees
    def _publish(self, *, doc: bool = False) -> None:
        """The state the page script reads: frame, playback, dirty flag, acknowledged commands (always); the
        selected bone's curves and the dope sheet rows (``doc=True``, when they may have changed)."""
        st = self.state
        anim = {"frame": st.frame, "playing": bool(st.playing), "dirty": bool(st.dirty), "loop": self.loop,
                "mode": "paint" if self.view.paint_mode else self.view.mode, "acks": dict(self.bridge.acks),
                "updates": self.updates}
        self.anim_html.content = state_html("anim", anim)
        if doc:
            # sent when its content changed: a drag inside one undo step (same revision) still moves the keys
            html = state_html("doc", self.graph_data())
            if html != self._doc_rev:
                self._doc_rev = html
                self.doc_html.content = html

    def graph_data(self) -> dict[str, Any]:
        """What the graph editor and the dope sheet draw (see ``static/editor.js``): the selected bone's
        components (its curve at every frame of the range, at most 1,500 points, and its keys with tangents,
        value units per frame) and every row of keys (bones, properties, IK targets) as runs of frames."""
        st = self.state
        b = st.selected
        sk = st.skeleton
        tr = st.track()
        step = max(1, int(np.ceil((st.end - st.start + 1) / _MAX_SAMPLES)))
        frames = np.arange(st.start, st.end + 1, step, dtype=float)
        _, curve = st.curve(b, frames)
        tangents = st.kind() in ("hermite", "bezier") and tr is not None and tr.in_tangents is not None
        comps = [k for k in range(3) if sk.dof_mask[b, k]]
        if st._has_translation(b, tr) if tr is not None else (sk.joint_kinds[b] == "free" or sk.parents[b] < 0):
            comps += [3, 4, 5]
        out_comps = []
        for c in comps:
            keys = []
            if tr is not None:
                tin = tr.in_tangents[:, c] if tangents and tr.in_tangents is not None else np.zeros(tr.n_keys)
                tout = tr.out_tangents[:, c] if tangents and tr.out_tangents is not None else np.zeros(tr.n_keys)
                keys = [[int(f), float(v), float(a), float(o)]
                        for f, v, a, o in zip(tr.frames, tr.values[:, c], tin, tout)]
            out_comps.append({"name": _COMPONENTS[c], "c": c, "color": _COLORS[c], "keys": keys,
                              "samples": np.round(curve[:, c], 6).tolist()})
        rows: list[dict[str, Any]] = []
        for j in range(st.n_bones):
            kf = st.key_frames(j)
            if kf or j == b:
                rows.append({"id": sk.names[j], "label": sk.names[j], "kind": "bone", "runs": _runs(kf)})
        for p in PROPERTIES:
            kf = st.property_key_frames(p)
            if kf:
                rows.append({"id": f"prop:{p}", "label": _PROP_LABELS[p], "kind": "prop", "runs": _runs(kf)})
        for j in sorted(st.doc.handle_keys):
            rows.append({"id": f"handle:{sk.names[j]}", "label": f"IK {sk.names[j]}", "kind": "handle",
                         "runs": _runs(st.handle_key_frames(j))})
        return {"bone": sk.names[b], "kind": st.kind(), "fps": st.fps, "start": st.start, "end": st.end,
                "step": step, "tangents": bool(tangents), "bezier": st.kind() == "bezier",
                "has_keys": tr is not None, "comps": out_comps, "rows": rows}

    # ------------------------------------------------------------------ the page script's commands
    def _on_bridge(self, event: Any) -> None:
        """A bridge value from a tab: its commands run when that tab edits, else they are acknowledged and
        refused (one notice)."""
        if self._syncing or getattr(event, "client", None) is None:
            return
        text = str(event.target.value) if hasattr(event, "target") else str(self.bridge_txt.value)
        with self.lock:
            if self._may_edit(event):
                self.bridge.run(event.client, text)
            else:  # a read-only tab: only what concerns its own view runs
                saved = self.bridge.handlers
                self.bridge.handlers = {k: saved[k] for k in VIEW_COMMANDS}
                try:
                    self.bridge.run(event.client, text)  # acknowledge, run only VIEW_COMMANDS
                finally:
                    self.bridge.handlers = saved
            self._flush_notices(event)
            self._publish()

    def _command_failed(self, client: Any, err: Exception) -> None:
        class _Event:
            pass

        ev = _Event()
        ev.client = client  # type: ignore[attr-defined]
        self._attempt(ev, self._raise, err)

    @staticmethod
    def _raise(err: Exception) -> None:
        raise err

    def _commands(self) -> dict[str, Any]:
        st = self.state

        def key(_c: Any, a: dict[str, Any]) -> None:
            self.key_action("Set key")

        def clear_key(_c: Any, a: dict[str, Any]) -> None:
            self.key_action("Clear")

        def frame(_c: Any, a: dict[str, Any]) -> None:
            self.set_frame(int(a["frame"]))

        def step(_c: Any, a: dict[str, Any]) -> None:
            n = a.get("n", 1)
            self.set_frame(st.start if n == "start" else st.end if n == "end" else st.frame + int(n))

        def jump(_c: Any, a: dict[str, Any]) -> None:
            kf = st.key_frames()
            if a.get("to") == "next":
                nxt = [f for f in kf if f > st.frame]
            else:
                nxt = [f for f in kf if f < st.frame][::-1]
            if nxt:
                self.set_frame(nxt[0])

        def key_drag(_c: Any, a: dict[str, Any]) -> None:
            st.set_key_value(int(a["frame"]), int(a["comp"]), float(a["value"]), bone=str(a["bone"]),
                             new_frame=int(a["new_frame"]) if a.get("new_frame") is not None else None)
            self.refresh(gui=False)
            self._publish(doc=True)

        def tangent(_c: Any, a: dict[str, Any]) -> None:
            st.set_key_tangent(int(a["frame"]), int(a["comp"]), float(a["slope"]), bone=str(a["bone"]),
                               side=str(a.get("side", "both")))
            self.refresh(gui=False)
            self._publish(doc=True)

        def commit(_c: Any, a: dict[str, Any]) -> None:
            st.commit()
            self.refresh(gui=True)

        def move_keys(_c: Any, a: dict[str, Any]) -> None:
            st.move_keys([(str(r), int(f)) for r, f in a["items"]], int(a["offset"]))
            self.refresh(gui=False)
            self._publish(doc=True)

        def delete_keys(_c: Any, a: dict[str, Any]) -> None:
            self._edit(lambda: st.delete_keys([(str(r), int(f)) for r, f in a["items"]]))

        def copy_keys(_c: Any, a: dict[str, Any]) -> None:
            self.clipboard = {"keys": st.copy_keys([(str(r), int(f)) for r, f in a["items"]])}

        def paste(_c: Any, a: dict[str, Any]) -> None:
            if "keys" in self.clipboard:
                self._edit(lambda: st.paste_keys(self.clipboard["keys"]))
            else:
                self.pose_action("Paste")

        def paste_pose(_c: Any, a: dict[str, Any]) -> None:
            self.pose_action("Paste mirrored" if a.get("mirror") else "Paste")

        return {
            "key": key, "clear_key": clear_key,
            "undo": lambda c, a: self._edit(st.undo), "redo": lambda c, a: self._edit(st.redo),
            "play": lambda c, a: self.toggle_play(), "frame": frame, "step": step, "jump": jump,
            "gizmo": lambda c, a: self.set_gizmo(str(a.get("mode", "none"))),
            "frame_view": lambda c, a: self.frame_view(),
            "select_bone": lambda c, a: self.select(str(a["bone"])),
            "key_drag": key_drag, "tangent": tangent, "commit": commit, "move_keys": move_keys,
            "delete_keys": delete_keys, "copy_keys": copy_keys, "paste": paste,
            "copy_pose": lambda c, a: self.pose_action("Copy"), "paste_pose": paste_pose,
            "view_insets": self._view_insets, "renderer": self._renderer,
        }

    # ------------------------------------------------------------------ actions (also used by tests)
    def refresh(self, *, gui: bool = True) -> None:
        """Push the current pose (bone transforms or vertices, bones, joints, handles, gizmo, onion skins, paint
        colours, properties) and optionally every panel, as one atomic batch of messages (the page applies the
        update at once; one wake-up of viser's sender instead of one per message)."""
        with self._batch():
            self.view.update()
            self._apply_props(refit=gui)
            if gui:
                self._sync_gui()
            else:
                self._publish()
            self._flush_notices()
        self.updates += 1

    def select(self, bone: int | str) -> None:
        self.state.select(bone)
        self.refresh(gui=True)

    @contextlib.contextmanager
    def _batch(self) -> Iterator[None]:
        """One atomic batch of messages (the page applies it at once), sent when the outermost batch of this
        thread ends: viser holds a batch that ended inside its 1/60 s message window until the window closes."""
        depth = getattr(self._batches, "depth", 0)
        self._batches.depth = depth + 1
        try:
            with self.server.atomic():
                yield
        finally:
            self._batches.depth = depth
            if depth == 0:
                self.server.flush()

    def set_frame(self, frame: int) -> None:
        with self._batch():
            self.state.set_frame(frame)
            self.refresh(gui=False)
            self._sync_status()
            self._sync_timeline()

    def toggle_play(self) -> None:
        st = self.state
        if not st.playing and not self.loop and st.frame >= st.end:
            st.set_frame(st.start)  # play again from the start
        st.playing = not st.playing
        self._publish()

    def key_action(self, name: str) -> None:
        st = self.state
        action = {"Set key": st.set_key, "Set all": st.set_all, "Clear": st.clear,
                  "Clear all": st.clear_all}[name]
        self._edit(action)

    def pose_action(self, name: str) -> None:
        """The Pose buttons: copy the pose, paste it, paste it mirrored (Ctrl+C / Ctrl+V / Ctrl+Shift+V)."""
        st = self.state
        if name == "Copy":
            self.clipboard = {"pose": st.copy_pose()}
            self.messages.append("pose copied")
            self._sync_status()
            return
        pose = self.clipboard.get("pose")
        if pose is None:
            raise InvalidInputError("no pose copied yet: press Copy (Ctrl+C) first")
        self._edit(lambda: st.paste_pose(pose, mirror=name == "Paste mirrored"))

    def set_gizmo(self, mode: str, event: Any = None) -> None:
        """One active gizmo: ``"rotate"`` (R), ``"translate"`` (G: the selected bone's IK target, or its
        translation when it is a free joint or a root), ``"none"`` (Esc)."""
        if mode not in ("none", "rotate", "translate"):
            raise InvalidInputError(f"gizmo must be none, rotate or translate, got {mode!r}")
        if mode == "translate":
            self.view.mode = mode
            if self.view.translate_target() is None:
                self.view.mode = "none"
                raise InvalidInputError(f"{self.state.skeleton.names[self.state.selected]!r} does not translate: "
                                        "G moves a free joint or a root, or a bone's IK target (add a handle)")
        if self.view.paint_mode and mode != "none":
            self.set_paint_mode(False)
        self.view.mode = mode
        self.refresh(gui=False)

    def frame_view(self, *, initial: bool = False) -> None:
        """Frame the figure in every tab's view, keeping each view's direction (and for tabs opened later), in
        the part of the view the page's panels leave uncovered (as each page reports it; before that, the
        panels of a 1280 x 800 page)."""
        cam0 = self.server.initial_camera
        cam0.fov = EDIT_FOV
        w, h = DEFAULT_PAGE
        pos, look = self.view.framing(fov=float(cam0.fov), aspect=w / h,
                                      region=visible_region(w, h, *DEFAULT_PANELS))
        cam0.position = tuple(float(c) for c in pos)
        cam0.look_at = tuple(float(c) for c in look)
        if initial:
            return
        for client in self.server.get_clients().values():
            self._frame_client(client)

    def _frame_client(self, client: Any) -> None:
        with contextlib.suppress(Exception):
            cam = client.camera
            w, h, right, bottom = self._insets.get(int(client.client_id), (0.0, 0.0, 0.0, 0.0))
            if not (w > 0 and h > 0):  # not reported yet: the camera's image and the default panels
                w, h = (cam.image_width, cam.image_height) if cam.image_height else DEFAULT_PAGE
                right, bottom = DEFAULT_PANELS
            d = np.asarray(cam.position, dtype=float) - np.asarray(cam.look_at, dtype=float)
            pos, look = self.view.framing(fov=float(cam.fov), aspect=w / h, direction=d,
                                          region=visible_region(w, h, right, bottom))
            # viser moves the look-at point with the position: the position first, then the point to look at
            cam.position = tuple(float(c) for c in pos)
            cam.look_at = tuple(float(c) for c in look)

    def _renderer(self, client: Any, a: dict[str, Any]) -> None:
        """A page's WebGL renderer: software or not (``shading="auto"`` follows it)."""
        self._software[int(client.client_id)] = bool(a.get("software"))
        self._apply_shading()

    def mesh_material(self) -> str:
        """viser's material for the mesh under the ``shading`` option and the tabs connected now."""
        if self.shading == "auto":  # toon until a tab reports a GPU (a software renderer compiles each slowly)
            return "toon5" if not self._software or any(self._software.values()) else "standard"
        return "toon5" if self.shading == "toon" else "standard"

    def _apply_shading(self) -> None:
        if self.view.mesh is not None:
            self.view.mesh.material = self.mesh_material()

    def _view_insets(self, client: Any, a: dict[str, Any]) -> None:
        """A page's view size and the panels covering it (pixels); the first report frames that tab's view."""
        w, h, right, bottom = (float(a.get(k, 0.0)) for k in ("width", "height", "right", "bottom"))
        if not np.isfinite([w, h, right, bottom]).all() or w <= 0 or h <= 0:
            raise InvalidInputError(f"view insets need a positive finite width and height, got {a!r}")
        cid = int(client.client_id)
        first = cid not in self._insets
        self._insets[cid] = (w, h, right, bottom)
        if first:
            self._frame_client(client)

    def look_through_camera(self, event: Any = None) -> None:
        """Put the tab's view where the animated camera is (its field of view included)."""
        client = getattr(event, "client", None)
        clients = [client] if client is not None else list(self.server.get_clients().values())
        for c in clients:
            cam = c.camera
            aspect = cam.image_width / max(cam.image_height, 1) if cam.image_height else 4 / 3
            a = self.state.camera_at(aspect=aspect)
            cam.fov = float(a.fov_y)
            cam.position = tuple(float(x) for x in a.eye)
            cam.look_at = tuple(float(x) for x in a.target)

    def set_paint_mode(self, on: bool) -> None:
        self.view.paint_mode = bool(on) and self.state.weights is not None
        self.refresh(gui=True)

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
        # one scene-level callback for every click: the ray is intersected with the bones, then the mesh, here
        with self.lock:
            if not self._may_edit(event):
                return
        self._click(event.ray_origin, event.ray_direction, event)

    def _click(self, origin: Any, direction: Any, event: Any = None) -> None:
        """A click: paint mode paints a dab on the mesh; else the bone under the ray is selected (the nearest
        bone segment, then the bone weighing most on the mesh point hit)."""
        st = self.state
        if origin is None or direction is None:
            return
        with self.lock:
            try:
                v = st.skinned_vertices() if st.model.triangles is not None else None
                hit = None if v is None or st.model.triangles is None else ray_mesh_hit(origin, direction, v,
                                                                                          st.model.triangles)
                if self.view.paint_mode:
                    if hit is None:
                        return
                    st.paint(hit, mode=self.paint_mode_dd.value, radius=float(self.radius_sl.value),
                             strength=float(self.strength_sl.value))
                    st.commit()
                    with self._sync():  # the brush cursor jumps to the dab, ready to be dragged on from there
                        self.view.brush.position = tuple(float(c) for c in hit)
                    self.view.reskin()
                    self.refresh(gui=False)
                    self._sync_status()
                    return
                bone = self.view.pick_bone(origin, direction)
                if bone is None and hit is not None and v is not None:
                    vi = int(np.argmin(((v - hit) ** 2).sum(axis=1)))
                    w = st.weights
                    row = int(np.argmax(np.asarray(w.weights)[vi]))
                    bone = int(np.asarray(w.indices)[vi, row])
                if bone is not None:
                    self.select(bone)
            except AnimkitError as err:
                self._notify(event, str(err))
