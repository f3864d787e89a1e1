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

Security: binds ``127.0.0.1`` unless a host is given, hides viser's share button (an external tunnel).
"""

from __future__ import annotations

import contextlib
import socket
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .. import backend as _backend
from ..errors import AnimkitError, MissingDependencyError
from .state import PAINT_MODES, PROPERTIES, EditorState

__all__ = ["EditorServer", "free_port", "ray_mesh_hit"]

Array = NDArray[np.float64]

_BONE_RGB = np.array([200, 200, 210], dtype=np.uint8)
_SELECTED_RGB = np.array([255, 140, 0], dtype=np.uint8)
_JOINT_RGB = np.array([30, 30, 40], dtype=np.uint8)


def free_port(host: str = "127.0.0.1") -> int:
    """A TCP port that is free on ``host`` right now (the OS picks it)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((host, 0))
        return int(s.getsockname()[1])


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
        ``<source stem>.edit.glb`` or ``animkit_edit.glb`` in the working folder.
    warm_numba : bool
        Compile the IK kernel in a background thread and use it once ready (IK runs on numpy until then); only
        when ``ANIMKIT_BACKEND`` is ``auto`` (the default) and numba is installed.

    Attributes
    ----------
    server : viser.ViserServer
    url : str
    lock : threading.RLock
        Held while the state is edited and the scene updated (GUI callbacks run on viser's threads).
    """

    def __init__(self, state: EditorState, *, host: str = "127.0.0.1", port: int | None = None,
                 environment_map: bool = True, save_path: str | Path | None = None, warm_numba: bool = True,
                 verbose: bool = False) -> None:
        viser = _viser()
        self.state = state
        self.lock = threading.RLock()
        self.host = host
        self.port = int(port) if port is not None else free_port(host)
        src = state.source
        self.save_path = Path(save_path) if save_path is not None else (
            Path(f"{src.stem}.edit.glb") if src is not None else Path("animkit_edit.glb"))
        self.paint_mode = False
        self.updates = 0
        self.messages: list[str] = []
        self._closing = threading.Event()
        self._syncing = False
        self._handles: dict[int, Any] = {}
        self.server = viser.ViserServer(host=host, port=self.port, verbose=verbose)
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
        return f"http://{self.host}:{self.port}"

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
        """Run a GUI action under the lock; animkit errors become a notification instead of a dead callback."""
        def run(event: Any) -> None:
            if not self._user(event):
                return
            with self.lock:
                try:
                    fn(event)
                except AnimkitError as err:
                    self._notify(event, str(err))
        return run

    def _notify(self, event: Any, text: str) -> None:
        self.messages.append(text)
        client = getattr(event, "client", None)
        if client is not None:
            with contextlib.suppress(Exception):
                client.add_notification("animkit", text, auto_close_seconds=5.0)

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
                self._in_fk_gizmo = True
                try:
                    self.state.set_bone_rotation(matrix_from_quat(np.array([x, y, z, w])))
                    self.refresh(gui=False)
                    self._sync_sliders()
                    self._sync_status()
                except AnimkitError as err:
                    self.messages.append(str(err))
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
                if getattr(event, "phase", None) == "end":  # the drag is over: its dabs become one undo step
                    self.state.commit()
                    return
                try:
                    self.state.paint(np.asarray(self.brush.position, dtype=float), mode=self.paint_mode_dd.value,
                                     radius=float(self.radius_sl.value), strength=float(self.strength_sl.value))
                except AnimkitError as err:
                    self.messages.append(str(err))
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
                try:
                    self.state.move_handle(np.asarray(gz.position, dtype=float), bone=bone)
                except AnimkitError as err:
                    self.messages.append(str(err))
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
            self.save_path_txt = gui.add_text("Save as", str(self.save_path))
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
        self.status_md.content = (f"Undo: {len(st._undo)}, redo: {len(st._redo)}"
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

    def save(self, path: str | Path) -> list[Path]:
        out = self.state.save(path)
        self.messages.append("saved " + ", ".join(map(str, out)))
        self._sync_status()
        return out

    def render_preview(self, path: str | Path | None = None) -> list[Path]:
        """Render the animation as a GIF beside the save path (``<stem>.preview.gif``)."""
        if path is None:
            sp = Path(self.save_path_txt.value)
            path = sp.with_name(sp.stem + ".preview.gif")
        out = self.state.render_preview(path)
        self.messages.append("rendered " + ", ".join(map(str, out)))
        self._sync_status()
        return out

    def _on_scene_click(self, event: Any) -> None:
        # one scene-level callback for every click: the ray is intersected with the skinned mesh here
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
