"""The editor's 3D view: every scene node of the viser page, kept in step with an
:class:`~animkit.editor.EditorState`.

* The mesh is skinned **on the client** when it can be: a viser skinned mesh (three.js ``SkinnedMesh``) whose
  bones are set to the rig's world transforms, so an update sends J bone transforms, not V vertices.  Its bind
  pose is the rig's rest: the client's skin matrix of bone j is ``B_j(pose) B_j(rest)^-1``, the rig's
  ``pose_from_bind`` (:meth:`~animkit.editor.EditorState.skin_matrices`), exactly the editor's own skinning.  A
  file whose joints keep different rest skin matrices (``model.bind_correction``) is sent in its bind space
  with bones ``pose_from_bind @ correction`` (rigid), and a mesh with more than 4 influences per vertex (viser
  keeps 4) or non-rigid corrections falls back to sending posed vertices.  :meth:`Viewport.sent_vertices` is
  what the client draws, computed from what was sent.
* Bones are line segments drawn through the mesh (an X-ray mesh, see ``xray``), joints are points; clicking a
  bone (or, with a mesh, the mesh) selects it.
* One gizmo is active at a time (:attr:`Viewport.mode`): ``"rotate"`` (FK, on the selected joint), ``"translate"``
  (a free joint's translation, or the selected bone's IK target), ``"paint"`` (the brush cursor) or none.  IK
  targets and poles are points; only the active handle has a gizmo.
* Onion skins: the selected bone with its parent and children, ``onion`` frames before (blue) and after
  (green) the current one; the animated camera ``cameras/main`` as a frustum; the motion path of the selected
  bone's tip; the weight heat map in paint mode.
"""

from __future__ import annotations

import contextlib
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import InvalidInputError

__all__ = ["Viewport", "closed_outward", "floor_grid", "ray_bone_pick", "ray_mesh_hit", "vertex_cache_order",
           "visible_region"]

Array = NDArray[np.float64]

_BONE_RGB = np.array([70, 70, 90], dtype=np.uint8)
_SELECTED_RGB = np.array([255, 140, 0], dtype=np.uint8)
_JOINT_RGB = np.array([30, 30, 40], dtype=np.uint8)
_BEFORE_RGB = np.array([60, 120, 230], dtype=np.uint8)
_AFTER_RGB = np.array([40, 170, 80], dtype=np.uint8)
_HANDLE_RGB = np.array([220, 30, 200], dtype=np.uint8)
_POLE_RGB = np.array([30, 160, 220], dtype=np.uint8)
MODES = ("none", "rotate", "translate", "paint")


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


def vertex_cache_order(triangles: ArrayLike, n_vertices: int, *, passes: int = 3) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """A drawing order of a triangle mesh for a software rasteriser's vertex cache: triangles sorted by the mean
    of their vertex numbers, vertices renumbered in order of first use, ``passes`` times.

    SwiftShader (Chrome's software WebGL) keeps shaded vertices in a direct-mapped cache of 64 entries by
    vertex number and shades 4 entries of the index stream at each miss, so a stream whose triangles reuse
    recently numbered vertices is shaded fewer times (the built-in humanoid: 26% fewer shading passes).

    Returns ``(triangles (F, 3), vertices (V,))``: the new triangles index the new vertex numbering, in which
    vertex ``i`` is the old vertex ``vertices[i]`` (per-vertex arrays are sent as ``array[vertices]``).  The
    winding of every triangle is kept; vertices no triangle uses come last."""
    tri = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
    ids = np.arange(int(n_vertices), dtype=np.int64)
    if tri.size == 0:
        return tri.copy(), ids
    if tri.min() < 0 or tri.max() >= n_vertices:
        raise InvalidInputError(f"triangles index vertices 0..{n_vertices - 1}, got {tri.min()}..{tri.max()}")
    for _ in range(max(1, int(passes))):
        tri = tri[np.argsort(tri.mean(axis=1), kind="stable")]
        used, first = np.unique(tri.ravel(), return_index=True)
        new = np.empty(int(n_vertices), dtype=np.int64)
        by_use = used[np.argsort(first, kind="stable")]
        unused = np.setdiff1d(np.arange(int(n_vertices)), used, assume_unique=True)
        new[np.concatenate([by_use, unused])] = np.arange(int(n_vertices))
        tri = new[tri]
        ids = ids[np.argsort(new, kind="stable")]
    return tri, ids


def visible_region(width: float, height: float, right: float = 0.0,
                   bottom: float = 0.0) -> tuple[float, float, float, float]:
    """The part of a ``width`` x ``height`` (pixels) view that panels covering its ``right`` and ``bottom`` edges
    leave uncovered, as (left, right, bottom, top) in normalised device coordinates (what
    :meth:`Viewport.framing` takes).  A panel taking more than 3/4 of the view is ignored (the view is too small
    to frame around it)."""
    w, h = max(float(width), 1.0), max(float(height), 1.0)
    r = float(np.clip(right, 0.0, w)) if right <= 0.75 * w else 0.0
    b = float(np.clip(bottom, 0.0, h)) if bottom <= 0.75 * h else 0.0
    return (-1.0, 1.0 - 2.0 * r / w, -1.0 + 2.0 * b / h, 1.0)


def ray_bone_pick(origin: Any, direction: Any, starts: Array, ends: Array, tolerance: float) -> int | None:
    """The bone (index into ``starts`` / ``ends`` (J, 3)) whose segment passes closest to the ray, if within
    ``tolerance`` (world units), the nearest to the eye among near ties; None when no bone is that close."""
    o = np.asarray(origin, dtype=float)
    d = np.asarray(direction, dtype=float)
    d = d / max(float(np.linalg.norm(d)), 1e-300)
    seg = ends - starts
    w0 = starts - o
    a = np.einsum("ij,ij->i", seg, seg)
    b = seg @ d
    c = 1.0
    e = w0 @ d
    f = np.einsum("ij,ij->i", seg, w0)
    den = a * c - b * b
    # closest points: s on the segment (clamped to [0, 1]), t on the ray (t >= 0)
    s = np.where(den > 1e-12, (b * e - c * f) / np.where(den > 1e-12, den, 1.0), 0.0)
    s = np.clip(s, 0.0, 1.0)
    t = np.maximum(b * s + e, 0.0)
    s = np.clip(np.where(a > 1e-12, (t * b - f) / np.where(a > 1e-12, a, 1.0), 0.0), 0.0, 1.0)
    p_seg = starts + s[:, None] * seg
    p_ray = o + t[:, None] * d
    dist = np.linalg.norm(p_seg - p_ray, axis=1)
    ok = dist <= tolerance
    if not ok.any():
        return None
    score = np.where(ok, dist + 1e-3 * tolerance * t, np.inf)
    return int(np.argmin(score))


def closed_outward(positions: Array, triangles: NDArray[np.int64]) -> bool:
    """True when the triangle mesh ``positions`` (V, 3), ``triangles`` (T, 3) is closed and consistently
    oriented (every directed edge appears once and its reverse once) with its normals pointing out (positive
    enclosed volume): seen from outside, its front faces hide every back face."""
    t = np.asarray(triangles, dtype=np.int64)
    if t.ndim != 2 or t.shape[0] == 0 or t.shape[1] != 3:
        return False
    e = np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])
    n = int(t.max()) + 1
    key = e[:, 0] * n + e[:, 1]
    rev = e[:, 1] * n + e[:, 0]
    skey = np.sort(key)
    if np.any(skey[1:] == skey[:-1]):  # an edge used twice in one direction: not consistently oriented
        return False
    i = np.searchsorted(skey, rev)
    if not np.all((i < skey.size) & (skey[np.minimum(i, skey.size - 1)] == rev)):  # a border edge
        return False
    p = np.asarray(positions, dtype=float)[t]
    volume = np.einsum("ij,ij->i", p[:, 0], np.cross(p[:, 1], p[:, 2])).sum() / 6.0
    return bool(volume > 0)


def floor_grid(extent: float, cells: int, every: int) -> tuple[Array, Array]:
    """Line segments ``(N, 2, 3)`` of a square grid on the xz plane centred on the origin, ``extent`` wide with
    ``cells`` cells a side: (the cell lines, the section lines: every ``every``-th line and the border)."""
    h = 0.5 * float(extent)
    k = np.arange(cells + 1)
    x = -h + k * (2 * h / cells)
    along_z = np.stack([np.stack([x, np.zeros_like(x), np.full_like(x, -h)], -1),
                        np.stack([x, np.zeros_like(x), np.full_like(x, h)], -1)], axis=1)
    along_x = along_z[:, :, [2, 1, 0]]
    seg = np.concatenate([along_z, along_x])
    sec = np.concatenate([k % every == 0, k % every == 0]) | np.concatenate([k == cells, k == cells])
    return seg[~sec], seg[sec]


def _rigid(m: Array, tol: float = 1e-5) -> bool:
    r = m[..., :3, :3]
    return bool(np.allclose(r @ np.swapaxes(r, -1, -2), np.eye(3), atol=tol) and np.all(np.linalg.det(r) > 0))


def _wxyz(m: Array) -> Array:
    from ..transforms import quat_from_matrix

    q = np.asarray(quat_from_matrix(m[..., :3, :3]))
    return np.concatenate([q[..., 3:], q[..., :3]], axis=-1)


class Viewport:
    """The scene nodes of one editor page (see the module docstring); ``server`` is the viser server;
    ``client_skinning=False`` always sends posed vertices (the fallback, and the benchmark's peer)."""

    def __init__(self, server: Any, state: Any, *, xray: bool = True, client_skinning: bool = True) -> None:
        self.server = server
        self._want_client_skinning = bool(client_skinning)
        self.state = state
        self.size = float(state.model.size)
        self.mode = "none"
        self.dragging: str | None = None  # the gizmo being dragged (it is not moved back while dragged)
        self.onion = 0
        self.onion_step = 1
        self.xray = xray
        self.paint_mode = False
        self.syncing = False
        self.client_skinning = False
        self.mesh: Any = None
        self._xray_side = "double"  # the X-ray mesh's faces (see _build_mesh)
        self._sent_bind: Array | None = None
        self._sent_pos: Array | None = None
        self._order: NDArray[np.int64] = np.zeros(0, dtype=np.int64)  # sent vertex i is the model's _order[i]
        self._last_bones: tuple[Array, Array] | None = None  # (wxyz, positions) last sent to the skinned mesh
        self._build()

    # ------------------------------------------------------------------ construction
    def _build(self) -> None:
        st, sc = self.state, self.server.scene
        s = self.size
        self._build_mesh()
        joints, tips = st.joints_and_tips()
        self.bones = sc.add_line_segments("/character/bones", np.stack([joints, tips], axis=1).astype(np.float32),
                                          self._bone_colors(), thickness=3.0, thickness_units="screen")
        self.joints = sc.add_point_cloud("/character/joints", joints.astype(np.float32), _JOINT_RGB,
                                         point_size=0.012 * s, point_shape="circle")
        self.path = sc.add_line_segments("/character/path", np.zeros((1, 2, 3), np.float32),
                                         np.array([40, 160, 60], np.uint8), thickness=1.5, thickness_units="screen",
                                         visible=False)
        self.onion_lines = sc.add_line_segments("/character/onion", np.zeros((1, 2, 3), np.float32),
                                                _BEFORE_RGB, thickness=2.0, thickness_units="screen", visible=False)
        self.heat = None
        if st.model.positions is not None:
            self.heat = sc.add_point_cloud("/character/weights", st.model.positions.astype(np.float32),
                                           np.zeros((st.model.positions.shape[0], 3), np.uint8),
                                           point_size=0.005 * s, point_shape="circle", visible=False)
        self.targets = sc.add_point_cloud("/ik/targets", np.zeros((1, 3), np.float32), _HANDLE_RGB,
                                          point_size=0.02 * s, point_shape="diamond", visible=False)
        self.fk_gizmo = sc.add_transform_controls("/gizmo/rotate", scale=0.12 * s, disable_axes=True,
                                                  disable_sliders=True, depth_test=False, visible=False)
        self.move_gizmo = sc.add_transform_controls("/gizmo/translate", scale=0.12 * s, disable_rotations=True,
                                                    depth_test=False, visible=False)
        self.brush = sc.add_transform_controls("/paint/brush", scale=0.08 * s, disable_rotations=True,
                                               visible=False)
        self.move_target: tuple[str, int] | None = None  # what the translate gizmo moves: ("root"|"ik", bone)
        extent = max(2.0, 2.0 * float(np.ceil(s)))
        # the floor grid as lines (viser's shader grid shades every pixel of its plane: a fifth of a software
        # WebGL frame); cells light grey, every fourth line (sections) darker, on the xz plane (y up)
        cells, sections = floor_grid(extent, 16, 4)
        self.grid = (sc.add_line_segments("/grid/cells", cells.astype(np.float32), np.array([200, 200, 200], np.uint8),
                                          thickness=1.0, thickness_units="screen"),
                     sc.add_line_segments("/grid/sections", sections.astype(np.float32),
                                          np.array([140, 140, 140], np.uint8), thickness=1.5, thickness_units="screen"))
        self.light = sc.add_light_directional("/lights/key", intensity=float(st.property("lights/key/intensity")[0]),
                                              position=(1.5 * s, 3.0 * s, 3.0 * s))
        self.frustum = sc.add_camera_frustum("/cameras/main", fov=0.6, aspect=4 / 3, scale=0.08 * s,
                                             color=(90, 90, 200), thickness=0.003 * s, visible=True)

    def _build_mesh(self) -> None:
        st, sc = self.state, self.server.scene
        m = st.model
        if m.positions is None or m.triangles is None:
            return
        w = st.weights
        dense = np.asarray(w.to_dense(), dtype=float)
        fk = st.fk(st.skeleton.zero_pose(), np.zeros((st.n_bones, 3)))
        rest = np.asarray(fk.world_from_bone)
        corr = m.bind_correction
        many = bool(((dense > 0).sum(axis=1) > 4).any())
        rigid = corr is None or _rigid(np.asarray(corr))
        color = tuple(round(255 * float(c)) for c in np.clip(st.property("materials/skin/color"), 0, 1))
        opacity = 0.55 if self.xray else None
        # X-ray draws a see-through mesh; double-sided that is two passes (back faces, then front faces).  A
        # closed, outward mesh shows the same figure with its front faces only, in one pass (software WebGL pays
        # for every pass over the figure's pixels); an open one (cloth, planes) stays double-sided.
        self._xray_side = "front" if closed_outward(m.positions, m.triangles) else "double"
        side = self._side()
        # the mesh is sent in a vertex-cache friendly order (see vertex_cache_order); per-vertex arrays follow it
        tris, self._order = vertex_cache_order(m.triangles, len(m.positions))
        order = self._order
        if self._want_client_skinning and not many and rigid:
            # the client's bind pose: the rig's rest (or, with corrections, identity bones over bind vertices)
            init = rest if corr is None else np.broadcast_to(np.eye(4), rest.shape).copy()
            self._sent_bind = init
            self._sent_pos = np.asarray(m.positions)[order].astype(np.float32)
            self.mesh = sc.add_mesh_skinned(
                "/character/mesh", self._sent_pos, tris.astype(np.uint32),
                bone_wxyzs=_wxyz(init).astype(np.float32), bone_positions=init[:, :3, 3].astype(np.float32),
                skin_weights=dense[order].astype(np.float32), color=color, opacity=opacity, side=side,
                cast_shadow=False, receive_shadow=False)
            self.client_skinning = True
        else:
            v = st.skinned_vertices()
            assert v is not None
            self.mesh = sc.add_mesh_simple("/character/mesh", v[order].astype(np.float32), tris.astype(np.uint32),
                                           color=color, opacity=opacity, side=side, cast_shadow=False,
                                           receive_shadow=False)
            self.client_skinning = False

    def _side(self) -> str:
        """The mesh's faces drawn: opaque, both sides (one pass); X-ray, see ``_build_mesh``."""
        return self._xray_side if self.xray else "double"

    def set_xray(self, on: bool) -> None:
        self.xray = bool(on)
        if self.mesh is not None:
            self.mesh.opacity = 0.55 if self.xray else None
            self.mesh.side = self._side()

    def reskin(self) -> None:
        """The weights changed (painting): send the skinned mesh's influences again."""
        if self.mesh is None or not self.client_skinning:
            return
        dense = np.asarray(self.state.weights.to_dense(), dtype=float)[self._order]
        k = min(4, dense.shape[1])
        idx = np.argsort(dense, axis=-1)[:, -k:]
        wts = np.take_along_axis(dense, idx, axis=-1)
        if k < 4:
            idx = np.pad(idx, ((0, 0), (0, 4 - k)))
            wts = np.pad(wts, ((0, 0), (0, 4 - k)))
        self.mesh.skin_indices = idx.astype(np.uint16)
        self.mesh.skin_weights = wts.astype(np.float32)

    # ------------------------------------------------------------------ what the client draws
    def bone_transforms(self, pose: Array | None = None, translations: Array | None = None) -> Array:
        """The bone matrices (J, 4, 4) sent to the client skinned mesh for a pose (default: current)."""
        st = self.state
        fk = st.fk(pose, translations)
        if st.model.bind_correction is None:
            return np.asarray(fk.world_from_bone)
        return np.asarray(np.asarray(fk.pose_from_bind) @ st.model.bind_correction)

    def sent_vertices(self) -> Array | None:
        """The mesh the client draws now, from what was sent: client skinning of the sent vertices, weights
        (the 4 largest per vertex, as viser keeps them) and bone transforms (float32, as sent); or the posed
        vertices sent."""
        if self.mesh is None:
            return None
        out = np.empty((len(self._order), 3))
        if not self.client_skinning:
            out[self._order] = np.asarray(self.mesh.vertices, dtype=float)
            return out
        from ..skinning import SkinWeights, linear_blend_skinning
        from ..transforms import matrix_from_quat

        assert self._sent_bind is not None and self._sent_pos is not None
        bones = self.mesh.bones
        wxyz = np.array([np.asarray(b.wxyz, dtype=np.float32) for b in bones], dtype=float)
        pos = np.array([np.asarray(b.position, dtype=np.float32) for b in bones], dtype=float)
        now = np.broadcast_to(np.eye(4), (len(bones), 4, 4)).copy()
        q = wxyz[:, [1, 2, 3, 0]]
        now[:, :3, :3] = np.asarray(matrix_from_quat(q / np.linalg.norm(q, axis=1, keepdims=True)))
        now[:, :3, 3] = pos
        init = self._sent_bind.astype(np.float32).astype(float)
        skin = now @ np.linalg.inv(init)
        w = SkinWeights(np.asarray(self.mesh.skin_indices, dtype=np.int32),
                        np.asarray(self.mesh.skin_weights, dtype=float), len(bones))
        out[self._order] = np.asarray(linear_blend_skinning(self._sent_pos.astype(float), w, skin, backend="numpy"))
        return out

    # ------------------------------------------------------------------ updates
    def _bone_colors(self) -> NDArray[np.uint8]:
        c = np.broadcast_to(_BONE_RGB, (self.state.n_bones, 2, 3)).copy()
        c[self.state.selected] = _SELECTED_RGB
        return c

    def update(self) -> None:
        """Push the current pose: bone transforms (or vertices), bones, joints, IK points, the gizmo, onion
        skins, the paint heat map."""
        st = self.state
        if self.mesh is not None:
            if self.client_skinning:
                m = self.bone_transforms()
                q = _wxyz(m)
                p = m[:, :3, 3]
                # only the bones that moved (one message per property and bone: viser 1.1 has no batch setter)
                last = self._last_bones
                if last is None:
                    moved = np.ones(len(q), dtype=bool)
                else:
                    moved = (np.abs(q - last[0]).max(axis=1) > 1e-9) | (np.abs(p - last[1]).max(axis=1) > 1e-12)
                bones = self.mesh.bones
                for j in np.nonzero(moved)[0].tolist():
                    bones[j].wxyz = q[j]
                    bones[j].position = p[j]
                self._last_bones = (q, p)
            else:
                v = st.skinned_vertices()
                assert v is not None
                self.mesh.vertices = v[self._order].astype(np.float32)
        joints, tips = st.joints_and_tips()
        self.bones.points = np.stack([joints, tips], axis=1).astype(np.float32)
        self.bones.colors = self._bone_colors()
        self.joints.points = joints.astype(np.float32)
        self._update_targets()
        self._update_gizmos(joints)
        self._update_onion()
        if self.heat is not None:
            self.heat.visible = self.paint_mode
            if self.paint_mode:
                v = st.skinned_vertices()
                assert v is not None
                self.heat.points = v.astype(np.float32)
                self.heat.colors = (st.weight_colors() * 255).astype(np.uint8)

    def _update_targets(self) -> None:
        st = self.state
        pts, cols = [], []
        for b, h in st.doc.handles.items():
            pts.append(h.target)
            cols.append(_SELECTED_RGB if b == st.selected else _HANDLE_RGB)
            if h.pole is not None:
                pts.append(h.pole)
                cols.append(_POLE_RGB)
        self.targets.visible = bool(pts)
        if pts:
            self.targets.points = np.asarray(pts, dtype=np.float32)
            self.targets.colors = np.asarray(cols, dtype=np.uint8)

    def translate_target(self) -> tuple[str, int] | None:
        """What the translate gizmo moves for the selected bone: its IK target, else its translation when it
        is a free joint or a root; None when it has neither."""
        st = self.state
        b = st.selected
        if b in st.doc.handles:
            return ("ik", b)
        if st.skeleton.joint_kinds[b] == "free" or int(st.skeleton.parents[b]) < 0:
            return ("root", b)
        return None

    def _update_gizmos(self, joints: Array) -> None:
        """Show the one active gizmo where it belongs (not while the user drags it: ``dragging``)."""
        from ..transforms.quaternion import quat_from_matrix

        st = self.state
        mode = "paint" if self.paint_mode else self.mode
        dragging = self.dragging
        self.syncing = True
        try:
            self.brush.visible = mode == "paint"
            self.fk_gizmo.visible = mode == "rotate"
            if mode == "rotate" and dragging != "rotate":
                q = np.asarray(quat_from_matrix(st.bone_world_rotation()))
                self.fk_gizmo.position = tuple(float(c) for c in joints[st.selected])
                self.fk_gizmo.wxyz = (float(q[3]), float(q[0]), float(q[1]), float(q[2]))
            target = self.translate_target() if mode == "translate" else None
            self.move_target = target
            self.move_gizmo.visible = target is not None
            if target is not None and dragging != "translate":
                kind, b = target
                p = st.doc.handles[b].target if kind == "ik" else joints[b]
                self.move_gizmo.position = tuple(float(c) for c in p)
        finally:
            self.syncing = False

    def _update_onion(self) -> None:
        st = self.state
        n = int(self.onion)
        if n <= 0 or (not st.key_frames() and not any(st.key_frames(c) for c in self._onion_bones())):
            self.onion_lines.visible = False
            return
        k = np.arange(1, n + 1) * max(1, int(self.onion_step))
        frames = np.concatenate([st.frame - k[::-1], st.frame + k]).astype(float)
        frames = np.clip(frames, st.start, st.end)
        pose, trans = st.pose_at(frames)
        fk = st.fk(pose, trans)
        bones = self._onion_bones()
        p = np.asarray(fk.positions)[:, bones]
        t = np.asarray(fk.tips)[:, bones]
        seg = np.stack([p, t], axis=2).reshape(-1, 2, 3)
        fade = np.concatenate([np.linspace(0.35, 0.85, n), np.linspace(0.85, 0.35, n)])
        base = np.concatenate([np.broadcast_to(_BEFORE_RGB, (n, 3)), np.broadcast_to(_AFTER_RGB, (n, 3))])
        col = (255 - fade[:, None] * (255 - base.astype(float))).astype(np.uint8)
        col = np.repeat(np.repeat(col[:, None, None, :], len(bones), axis=1), 2, axis=2).reshape(-1, 2, 3)
        self.onion_lines.points = seg.astype(np.float32)
        self.onion_lines.colors = col
        self.onion_lines.visible = True

    def _onion_bones(self) -> list[int]:
        """The selected bone and its neighbours: its parent and its children."""
        st = self.state
        b = st.selected
        parents = np.asarray(st.skeleton.parents)
        out = [b] + ([int(parents[b])] if parents[b] >= 0 else []) + np.nonzero(parents == b)[0].tolist()
        return out

    def motion_path(self) -> None:
        st = self.state
        if not st.key_frames():
            self.path.visible = False
            return
        frames = np.linspace(st.start, st.end, min(st.end - st.start + 1, 400))
        pose, trans = st.pose_at(frames)
        tips = np.asarray(st.fk(pose, trans).tips)[:, st.selected]
        self.path.points = np.stack([tips[:-1], tips[1:]], axis=1).astype(np.float32)
        self.path.visible = True

    def camera(self, aspect: float = 4 / 3, *, refit: bool = True) -> None:
        """Place the frustum of the animated camera ``cameras/main`` at the current frame (``refit``: see
        :meth:`EditorState.camera_at`)."""
        cam = self.state.camera_at(aspect=aspect, refit=refit)
        pos, look = np.asarray(cam.eye, dtype=float), np.asarray(cam.target, dtype=float)
        # viser frustums look along +z (OpenCV): z = forward, y = down
        fwd = look - pos
        fwd /= max(float(np.linalg.norm(fwd)), 1e-12)
        up = np.array([0.0, 1.0, 0.0])
        right = np.cross(fwd, up)
        if np.linalg.norm(right) < 1e-9:
            right = np.array([1.0, 0.0, 0.0])
        right /= np.linalg.norm(right)
        down = np.cross(fwd, right)
        rot = np.stack([right, down, fwd], axis=1)
        with contextlib.suppress(Exception):
            self.frustum.fov = float(cam.fov_y)
            self.frustum.aspect = float(aspect)
            self.frustum.position = tuple(float(c) for c in pos)
            self.frustum.wxyz = tuple(float(c) for c in _wxyz(np.pad(rot, ((0, 1), (0, 1)))[None])[0])

    # ------------------------------------------------------------------ picking, framing
    def pick_bone(self, origin: Any, direction: Any) -> int | None:
        """The bone under a click ray: the nearest bone segment within 2% of the figure's size."""
        joints, tips = self.state.joints_and_tips()
        return ray_bone_pick(origin, direction, joints, tips, 0.02 * self.size)

    def framing(self, fov: float, aspect: float = 1.6, direction: Any = None,
                region: tuple[float, float, float, float] = (-1.0, 1.0, -1.0, 1.0)) -> tuple[Array, Array]:
        """(camera position, look-at) that fits the current figure (joints, tips, mesh) in view ``fov``
        (vertical, radians) from ``direction`` (eye minus look-at; default from the front, a bit above).

        ``region`` (left, right, bottom, top), in normalised device coordinates (-1..1, y up), is the part of
        the view the figure is fitted into and centred in: the part the page's panels leave uncovered (see
        :func:`visible_region`); the camera stays where it sees the figure from ``direction`` and looks past its
        centre accordingly."""
        st = self.state
        joints, tips = st.joints_and_tips()
        pts = [joints, tips]
        if self.mesh is not None:
            v = st.skinned_vertices()
            if v is not None:
                pts.append(v)
        p = np.concatenate(pts)
        p = p[np.isfinite(p).all(axis=1)]
        lo, hi = p.min(axis=0), p.max(axis=0)
        center = 0.5 * (lo + hi)
        radius = max(0.5 * float(np.linalg.norm(hi - lo)), 1e-3)
        d = np.array([0.0, 0.35, 1.0]) if direction is None else np.asarray(direction, dtype=float)
        n = float(np.linalg.norm(d))
        d = d / n if n > 1e-9 else np.array([0.0, 0.0, 1.0])
        left, right, bottom, top = (float(c) for c in region)
        if not (-1.0 <= left < right <= 1.0 and -1.0 <= bottom < top <= 1.0):
            left, right, bottom, top = -1.0, 1.0, -1.0, 1.0
        tv = np.tan(fov / 2)  # half height of the view at unit depth
        th = tv * aspect
        half = np.arctan(min(th * 0.5 * (right - left), tv * 0.5 * (top - bottom)))
        dist = 1.1 * radius / np.sin(half)
        # the eye stays on the line from the figure's centre along the direction (the figure is seen from
        # there); the view turns so that the centre projects to the region's centre: in the turned camera's
        # axes (right R, up U from world y, forward F) the centre's direction is (a, b, 1) with a, b the region
        # centre's offsets at unit depth (found by a few fixed-point steps)
        u0, v0 = 0.5 * (left + right), 0.5 * (bottom + top)
        a, b = u0 * th, v0 * tv
        c = -d
        fwd = c.copy()
        for _ in range(8):
            side = np.cross(fwd, np.array([0.0, 1.0, 0.0]))
            if np.linalg.norm(side) < 1e-9:
                side = np.array([1.0, 0.0, 0.0])
            side /= np.linalg.norm(side)
            up = np.cross(side, fwd)
            fwd = c * float(np.sqrt(a * a + b * b + 1.0)) - a * side - b * up
            fwd /= np.linalg.norm(fwd)
        eye = center + d * dist
        return eye, eye + fwd * dist
