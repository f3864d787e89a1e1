"""What the editor's page is sent (no browser: viser's scene handles hold the values the client gets): the
client-skinned mesh of every skinned Khronos model equals ``animkit bake``, bone picking on a rig without a mesh,
onion skins, one active gizmo at a time."""

from __future__ import annotations

import time
import warnings
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("viser")

from _helpers import DATA, SKINNED_GLTF
from animkit.editor import EditorState
from animkit.editor.server import EditorServer
from animkit.editor.viewport import ray_bone_pick
from animkit.io.gltf import bake, read_gltf

SKINNED = SKINNED_GLTF


def _serve(st: EditorState, root: Path) -> EditorServer:
    return EditorServer(st, environment_map=False, warm_numba=False, root=root)


@pytest.fixture()
def humanoid(tmp_path: Path) -> Iterator[EditorServer]:
    srv = _serve(EditorState.from_default(ik_backend="numpy"), tmp_path)
    try:
        yield srv
    finally:
        srv.close()


@pytest.mark.parametrize("name", sorted(SKINNED))
def test_the_mesh_sent_to_the_client_equals_the_bake(name: str, tmp_path: Path) -> None:
    path = SKINNED[name]
    if not path.exists():
        pytest.skip(f"{path} not available (shared data)")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        st = EditorState.from_file(path, ik_backend="numpy")
    srv = _serve(st, tmp_path)
    try:
        keyed = sorted({f for b in range(st.n_bones) for f in st.key_frames(b)}) or [st.start]
        doc = read_gltf(path)
        names = [f"vertices_n{n}_p{p}" for n, nd in enumerate(doc.nodes) if nd.mesh is not None and nd.skin == 0
                 for p in range(len(doc.meshes[nd.mesh].primitives))]
        tol = 1e-4 if name == "BrainStem" else 2e-5  # float32 on the wire (and BrainStem's folded rest matrices)
        for f in (keyed[0], keyed[len(keyed) // 2], keyed[-1]):
            with srv.lock:
                srv.set_frame(f)
            want = np.concatenate([bake(doc, None, times=np.array([f / st.fps]))[k][0] for k in names])
            sent = srv.view.sent_vertices()
            assert sent is not None and sent.shape == want.shape
            np.testing.assert_allclose(sent, want, rtol=0, atol=tol * st.model.size)
    finally:
        srv.close()


def test_bones_are_picked_on_a_rig_without_a_mesh(tmp_path: Path) -> None:
    st = EditorState.from_file(DATA / "bvh" / "cmu_02_01.bvh", ik_backend="numpy")
    assert st.model.positions is None
    srv = _serve(st, tmp_path)
    try:
        joints, tips = st.joints_and_tips()
        b = st.bone_index(next(n for n in st.skeleton.names if "Forearm" in n or "Elbow" in n or "LeftArm" in n))
        mid = 0.5 * (joints[b] + tips[b])
        eye = mid + np.array([0.0, 0.0, 5.0]) * st.model.size
        srv._click(eye, mid - eye)  # a click whose ray passes through the middle of the bone
        assert st.selected == b
        # the pick is the nearest segment to the ray, within 2% of the figure's size
        off = mid + np.array([0.5, 0.0, 0.0]) * st.model.size
        assert ray_bone_pick(off + np.array([0.0, 0.0, 5.0]), np.array([0.0, 0.0, -1.0]), joints, tips, 0.02 * st.model.size) is None
    finally:
        srv.close()


def test_onion_skins_are_the_neighbours_at_the_frames_around(humanoid: EditorServer) -> None:
    srv, st = humanoid, humanoid.state
    with srv.lock:
        b = st.select("forearm_l")
        st.set_kind("linear")
        for f, v in ((0, -0.2), (20, -1.2)):
            st.set_frame(f)
            st.set_dof(0, v)
            st.set_key()
        srv._set_onion(2)
        srv.set_frame(10)
    parents = np.asarray(st.skeleton.parents)
    bones = [b, int(parents[b]), *np.nonzero(parents == b)[0].tolist()]
    pts = np.asarray(srv.view.onion_lines.points, dtype=float).reshape(4, len(bones), 2, 3)
    for k, f in enumerate((8, 9, 11, 12)):
        pose, trans = st.pose_at(np.array([f]))
        fk = st.fk(pose[0], trans[0])
        np.testing.assert_allclose(pts[k, :, 0], np.asarray(fk.positions)[bones], atol=1e-6)
        np.testing.assert_allclose(pts[k, :, 1], np.asarray(fk.tips)[bones], atol=1e-6)
    assert srv.view.onion_lines.visible


def test_one_gizmo_at_a_time(humanoid: EditorServer) -> None:
    srv, st = humanoid, humanoid.state
    v = srv.view

    def shown() -> tuple[bool, bool, bool]:
        return bool(v.fk_gizmo.visible), bool(v.move_gizmo.visible), bool(v.brush.visible)

    with srv.lock:
        st.select("hand_l")
        srv._add_handle()  # a handle: G moves its target
        assert shown() == (False, True, False) and v.move_target == ("ik", st.selected)
        srv.set_gizmo("rotate")
        assert shown() == (True, False, False)
        srv.set_paint_mode(True)
        assert shown() == (False, False, True)
        srv.set_gizmo("translate")  # leaves paint mode
        assert shown() == (False, True, False) and not v.paint_mode
        srv.set_gizmo("none")
        assert shown() == (False, False, False)
        st.select("spine")  # a ball joint without a handle does not translate
        with pytest.raises(Exception, match="does not translate"):
            srv.set_gizmo("translate")
        assert shown() == (False, False, False)


def test_antialias_option_is_checked_and_passed_to_the_page() -> None:
    from animkit.editor.page import PageAddon
    from animkit.errors import InvalidInputError

    with pytest.raises(InvalidInputError, match="antialias"):
        EditorServer(EditorState.from_default(ik_backend="numpy"), antialias="fast", warm_numba=False)
    js = PageAddon({"antialias": "off"}).js.decode()
    assert js.startswith('window.animkitConfig = {"antialias":"off"};\n')
    with pytest.raises(InvalidInputError, match="shading must be one of auto, standard, toon"):
        EditorServer(EditorState.from_default(ik_backend="numpy"), shading="flat", warm_numba=False)


def test_shading_follows_the_tabs_renderers(humanoid: EditorServer, tmp_path: Path) -> None:
    srv = humanoid

    class Tab:
        def __init__(self, cid: int) -> None:
            self.client_id = cid

    assert srv.shading == "auto" and srv.view.mesh.material == "toon5"  # no tab has reported: the cheap one
    srv._renderer(Tab(7), {"software": False})
    assert srv.view.mesh.material == "standard"
    srv._renderer(Tab(8), {"software": True})  # one tab without a GPU: the cheaper material for the shared view
    assert srv.view.mesh.material == "toon5"
    srv._on_disconnect(Tab(8))
    assert srv.view.mesh.material == "standard"
    fixed = EditorServer(EditorState.from_default(ik_backend="numpy"), shading="toon", environment_map=False,
                         warm_numba=False, root=tmp_path)
    try:
        assert fixed.view.mesh.material == "toon5"
        fixed._renderer(Tab(1), {"software": False})
        assert fixed.view.mesh.material == "toon5"
    finally:
        fixed.close()


def _cube() -> tuple[np.ndarray, np.ndarray]:
    v = np.array([[x, y, z] for x in (0.0, 1.0) for y in (0.0, 1.0) for z in (0.0, 1.0)])
    # counter-clockwise seen from outside (index = 4x + 2y + z)
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    t = np.array([[a, b, c] for a, b, c, d in quads] + [[a, c, d] for a, b, c, d in quads], dtype=np.int64)
    return v, t


def test_closed_outward_on_a_cube() -> None:
    from animkit.editor.viewport import closed_outward

    v, t = _cube()
    p = v[t]  # outward normals, checked independently: the normal points away from the centre
    n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    assert np.all(np.einsum("ij,ij->i", n, p.mean(axis=1) - 0.5) > 0)
    assert closed_outward(v, t)
    assert not closed_outward(v, t[:, ::-1])  # inside out
    assert not closed_outward(v, t[1:])  # a hole
    flipped = t.copy()
    flipped[0] = flipped[0, ::-1]
    assert not closed_outward(v, flipped)  # one triangle wound the wrong way
    assert not closed_outward(v, np.zeros((0, 3), np.int64))


def test_xray_mesh_draws_front_faces_of_a_closed_mesh(tmp_path: Path) -> None:
    from animkit.editor.viewport import closed_outward

    st = EditorState.from_default(ik_backend="numpy")
    assert closed_outward(st.model.positions, st.model.triangles)
    srv = EditorServer(st, environment_map=False, warm_numba=False, root=tmp_path)
    try:
        assert srv.view.xray and srv.mesh.side == "front" and srv.mesh.opacity == pytest.approx(0.55)
        srv.view.set_xray(False)
        assert srv.mesh.side == "double" and srv.mesh.opacity is None
        srv.view.set_xray(True)
        assert srv.mesh.side == "front"
    finally:
        srv.close()


def test_floor_grid_lines() -> None:
    from animkit.editor.viewport import floor_grid

    cells, sections = floor_grid(4.0, 16, 4)
    both = np.concatenate([cells, sections])
    assert np.all(both[..., 1] == 0.0)  # on the floor (y up)
    # 17 lines each way, 0.25 apart, from -2 to 2; sections at whole metres
    along_z = both[both[:, 0, 0] == both[:, 1, 0]]
    assert sorted(along_z[:, 0, 0]) == pytest.approx(np.linspace(-2, 2, 17))
    assert np.all(np.abs(along_z[:, :, 2]) == 2.0)
    sec_x = sorted(sections[sections[:, 0, 0] == sections[:, 1, 0]][:, 0, 0])
    assert sec_x == pytest.approx([-2, -1, 0, 1, 2])
    assert len(cells) == 24 and len(sections) == 10


def test_a_drag_places_the_camera_on_the_last_fit_and_refits_when_it_settles(humanoid: EditorServer) -> None:
    from _helpers import wait_for
    from animkit.editor import server as server_mod

    srv, st = humanoid, humanoid.state
    v = srv.view

    def placed() -> np.ndarray:
        return np.asarray(v.frustum.position, dtype=float)

    def fitted() -> np.ndarray:
        return np.asarray(st.camera_at(refit=True).eye, dtype=float)

    with srv.lock:
        st.select("upper_arm_l")
        srv._set_dof(2, 1.4)  # a drag update: the arm out to the side widens the motion the camera frames
        assert st.motion_stale() and srv._refit_due is not None
        stale = placed()
        old = np.asarray(st.camera_at(refit=False).eye, dtype=float)
        np.testing.assert_allclose(stale, old, atol=1e-6)  # the last fit, not resampled
        due = srv._refit_due
    assert np.abs(fitted() - stale).max() > 1e-3  # the edit does move the fitted camera
    assert due - time.monotonic() <= server_mod.CAMERA_REFIT_DELAY
    wait_for(lambda: srv._refit_due is None, what="the camera refit")
    np.testing.assert_allclose(placed(), fitted(), atol=1e-6)
    assert not st.motion_stale()
    with srv.lock:  # an edit from the panel (not a drag) fits at once
        srv._set_prop("cameras/main/zoom", 2.0)
        np.testing.assert_allclose(placed(), fitted(), atol=1e-6)


def test_every_batch_is_sent_when_the_outermost_one_ends(humanoid: EditorServer, monkeypatch: pytest.MonkeyPatch) -> None:
    # viser holds a batch that ends inside its 1/60 s window until the window closes: the editor flushes it
    srv = humanoid
    flushes: list[int] = []
    monkeypatch.setattr(srv.server, "flush", lambda: flushes.append(getattr(srv._batches, "depth", 0)))
    with srv.lock:
        srv.set_frame(4)  # set_frame's batch holds refresh's batch: one flush, after both
        assert flushes == [0]
        srv._set_dof(0, 0.3)
        assert flushes == [0, 0]
        with srv._batch():
            srv.refresh(gui=False)
            srv.refresh(gui=False)
            assert flushes == [0, 0]
        assert flushes == [0, 0, 0]


def test_framing_centres_the_figure_in_the_uncovered_region(humanoid: EditorServer) -> None:
    from animkit.editor.viewport import visible_region

    v, st = humanoid.view, humanoid.state
    fov, aspect = np.radians(75.0), 1280 / 800
    region = visible_region(1280, 800, right=335, bottom=250)
    np.testing.assert_allclose(region, (-1.0, 1 - 2 * 335 / 1280, -1 + 2 * 250 / 800, 1.0))
    assert visible_region(400, 300, right=350, bottom=0) == (-1.0, 1.0, -1.0, 1.0)  # a panel wider than 3/4
    pos, look = v.framing(fov=fov, aspect=aspect, region=region)
    joints, tips = st.joints_and_tips()
    pts = np.concatenate([joints, tips, st.skinned_vertices()])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    centre = 0.5 * (lo + hi)
    # project with a pinhole camera at pos looking at look (y up)
    fwd = (look - pos) / np.linalg.norm(look - pos)
    right = np.cross(fwd, [0.0, 1.0, 0.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, fwd)

    def ndc(p: np.ndarray) -> np.ndarray:
        q = p - pos
        z = q @ fwd
        return np.stack([(q @ right) / (z * np.tan(fov / 2) * aspect), (q @ up) / (z * np.tan(fov / 2))], axis=-1)

    # seen from the front (the eye on the line through the centre along the framing direction) ...
    d = pos - centre
    np.testing.assert_allclose(d / np.linalg.norm(d), np.array([0.0, 0.35, 1.0]) / np.linalg.norm([0.0, 0.35, 1.0]),
                               atol=1e-9)
    # ... the view turned so that the centre lands in the middle of the region
    np.testing.assert_allclose(ndc(centre), [0.5 * (region[0] + region[1]), 0.5 * (region[2] + region[3])],
                               atol=1e-6)
    xy = ndc(pts)
    assert (xy[:, 0] > region[0]).all() and (xy[:, 0] < region[1]).all()
    assert (xy[:, 1] > region[2]).all() and (xy[:, 1] < region[3]).all()
    assert xy[:, 1].max() - xy[:, 1].min() > 0.6 * (region[3] - region[2])  # and fills it
    # the whole view without panels: the centre projects to the middle
    _, look2 = v.framing(fov=fov, aspect=aspect)
    np.testing.assert_allclose(look2, centre, atol=1e-9)


def _shading_passes(index_stream: np.ndarray, size: int = 64, lanes: int = 4) -> int:
    """SwiftShader's vertex cache (src/Pipeline/VertexRoutine.cpp, VertexProcessor.hpp): direct mapped by vertex
    number, 64 entries; a miss shades the next 4 entries of the index stream (one SIMD pass)."""
    tag = np.full(size, -1)
    n = 0
    stream = np.asarray(index_stream).ravel()
    for pos, v in enumerate(stream.tolist()):
        if tag[v & (size - 1)] != v:
            n += 1
            for w in stream[pos:pos + lanes][::-1].tolist():
                tag[w & (size - 1)] = w
    return n


def test_vertex_cache_order_is_the_same_mesh_with_fewer_shading_passes() -> None:
    from animkit.editor.viewport import vertex_cache_order

    st = EditorState.from_default(ik_backend="numpy")
    pos, tri = np.asarray(st.model.positions), np.asarray(st.model.triangles)
    new_tri, order = vertex_cache_order(tri, len(pos))
    assert sorted(order.tolist()) == list(range(len(pos)))  # a permutation of the vertices
    # the same triangles, each with its winding: compare rotations to a canonical start
    def canon(t: np.ndarray) -> set[tuple[int, ...]]:
        return {tuple(np.roll(r, -int(np.argmin(r))).tolist()) for r in t}

    assert canon(order[new_tri]) == canon(tri) and len(new_tri) == len(tri)
    before, after = _shading_passes(tri), _shading_passes(new_tri)
    assert after <= 0.8 * before, (before, after)
    # vertices no triangle uses keep a place (last); an empty mesh and bad indices
    t2, o2 = vertex_cache_order([[2, 3, 4]], 6)
    assert t2.tolist() == [[0, 1, 2]] and o2.tolist()[:3] == [2, 3, 4] and sorted(o2.tolist()[3:]) == [0, 1, 5]
    t3, o3 = vertex_cache_order(np.zeros((0, 3), int), 3)
    assert t3.shape == (0, 3) and o3.tolist() == [0, 1, 2]
    from animkit.errors import InvalidInputError

    with pytest.raises(InvalidInputError, match=r"index vertices 0\.\.2"):
        vertex_cache_order([[0, 1, 3]], 3)
