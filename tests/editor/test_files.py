"""Opening real files in the editor (no browser): skinned glTF models look as the glTF bake computes them, files
keep their frame rate, range and keys, and a saved session reopens to the same document."""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np
import pytest

from _helpers import DATA, SKINNED_GLTF
from animkit.editor import EditorState
from animkit.editor.files import SESSION_KEY, infer_fps
from animkit.errors import InvalidInputError
from animkit.io import load
from animkit.io.gltf import bake, read_gltf
from animkit.rig import Skeleton, forward_kinematics

SKINNED = SKINNED_GLTF


def _path(name: str) -> Path:
    p = SKINNED[name]
    if not p.exists():
        pytest.skip(f"{p} not available (shared data)")
    return p


def baked_skin0_vertices(path: Path, times: np.ndarray) -> np.ndarray:
    """``animkit bake``'s deformed vertices (T, V, 3) of every primitive bound to the first skin, in file order."""
    doc = read_gltf(path)
    b = bake(doc, None, times=times)
    keys = [f"vertices_n{n}_p{p}" for n, nd in enumerate(doc.nodes) if nd.mesh is not None and nd.skin == 0
            for p in range(len(doc.meshes[nd.mesh].primitives))]
    return np.concatenate([b[k] for k in keys], axis=1)


@pytest.mark.parametrize("name", sorted(SKINNED))
def test_skinned_model_vertices_equal_the_bake_at_key_frames(name: str) -> None:
    path = _path(name)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        st = EditorState.from_file(path, ik_backend="numpy")
    keyed = sorted({f for b in range(st.n_bones) for f in st.key_frames(b)}) or [st.start]
    frames = np.array(keyed)[np.unique(np.linspace(0, len(keyed) - 1, 4).round().astype(int))]
    want = baked_skin0_vertices(path, frames / st.fps)
    pose, trans = st.pose_at(frames)
    got = st.skinned_vertices(pose, trans)
    assert got is not None and got.shape == want.shape
    # float32 file data: the rest skin matrices of BrainStem's joints differ by 2e-5 (the rest mesh folds them into
    # one); within 1e-4 of the figure's size (0.2 mm on a 2 m figure), the others within 1e-6
    tol = 1e-4 if name == "BrainStem" else 1e-6
    np.testing.assert_allclose(got, want, rtol=0, atol=tol * st.model.size)
    # the rest of the mesh is the bind shape the file's inverse bind matrices give, not its raw vertices
    assert st.model.bind_correction is None


def test_cesium_man_opens_upright_at_24_fps_with_its_own_keys() -> None:
    st = EditorState.from_file(_path("CesiumMan"), ik_backend="numpy")
    assert st.fps == 24.0 and (st.start, st.end) == (0, 48)
    # its 48 keys land on frames 1..48 (at 30 fps they landed on 1, 2, 4, 5, ...)
    assert st.key_frames(0) == list(range(1, 49))
    v = st.skinned_vertices()
    assert v is not None
    ext = v.max(axis=0) - v.min(axis=0)
    assert ext[1] > 1.5 * max(ext[0], ext[2]) or ext[1] > max(ext[0], ext[2]) + 0.5  # standing, not lying


def test_bvh_opens_at_its_rate_every_frame_a_key_angles_continuous() -> None:
    path = DATA / "bvh" / "cmu_02_01.bvh"
    st = EditorState.from_file(path, ik_backend="numpy")
    motion = load(path).motion
    assert motion is not None
    assert st.fps == 120.0 and (st.start, st.end) == (0, motion.n_frames - 1)
    assert st.key_frames(0) == list(range(motion.n_frames))  # the file's keys: every frame
    fk = motion.fk()
    for f in (0, 57, motion.n_frames - 1):
        st.set_frame(f)
        np.testing.assert_allclose(st.joints_and_tips()[0], np.asarray(fk.positions)[f], atol=1e-9)
    # joint angles continuous from frame to frame: no +-pi flips
    tr = st.track(0)
    assert tr is not None
    assert np.abs(np.diff(tr.values[:, :3], axis=0)).max() < 0.5


def test_infer_fps_from_key_times() -> None:
    assert infer_fps(np.arange(1, 49) / 24.0 + 1e-7) == 24.0
    assert infer_fps([0.0, 1.25]) == 24.0
    assert infer_fps(np.arange(0, 1309) / 37.5) == 37.5  # BrainStem's rate
    assert infer_fps([0.0, 0.1, 0.1037]) is None
    assert infer_fps([2.0]) is None


def _hinge_rig() -> Skeleton:
    return Skeleton.from_arrays(["root", "upper", "fore", "hand"], [-1, 0, 1, 2],
                                [[0, 0, 0], [0, 1, 0], [0, 1, 0], [0, 1, 0]],
                                joint_kinds=["free", "ball", "hinge", "ball"],
                                joint_axis=[[1, 0, 0], [1, 0, 0], [0, 0, 1], [1, 0, 0]],
                                lower=[[-np.inf] * 3, [-1, -0.5, -0.5], [-2.0, 0, 0], [-0.4, -0.4, -0.4]],
                                upper=[[np.inf] * 3, [1, 0.5, 0.5], [0.1, 0, 0], [0.4, 0.4, 0.4]])


def _rich_session(st: EditorState) -> None:
    """Keys of several kinds with tangents and easings, properties, an IK handle with a pole, painted weights."""
    arm = st.select("forearm_l")
    for f, v in [(0, -0.2), (10, -1.1), (25, -0.4)]:
        st.set_frame(f)
        st.set_dof(0, v)
        st.set_key()
    st.set_kind("hermite")
    st.set_key_tangent(10, 0, 0.05, side="out")
    st.select("upper_arm_l")
    for f, v in [(0, 0.1), (12, -0.3), (25, 0.2)]:
        st.set_frame(f)
        st.set_dof(2, v)
        st.set_key()
    st.set_kind("eased")
    st.set_key_easing(12, "back-out")
    st.select("spine")
    st.set_frame(5)
    st.set_dof(1, 0.2)
    st.set_key()
    st.set_kind("bezier")
    st.select("hips")
    st.set_translation([0.1, 0.0, 0.2])
    st.set_key()
    st.set_property("lights/key/intensity", 2.5)
    st.key_property("lights/key/intensity")
    hand = st.select("hand_r")
    st.set_dof(0, -0.8, bone="forearm_r")
    st.commit()
    st.add_handle(chain=2, pole=[0.0, 1.0, -1.0])
    st.set_frame(0)
    st.set_key()
    st.set_frame(20)
    st.move_handle(st.handles[hand] + [0.02, 0.05, 0.04])
    st.set_key()
    v = st.skinned_vertices()
    assert v is not None
    st.paint(v[100], bone="chest", mode="add", radius=0.1, strength=0.7)
    st.commit()
    st.select(arm)
    st.set_frame(7)


def _same_session(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for k in a:
        assert a[k] == b[k], k


def test_save_then_reopen_either_file_restores_the_whole_session(tmp_path: Path) -> None:
    st = EditorState.from_default(ik_backend="numpy")
    _rich_session(st)
    before = st.session()
    glb, cj = st.save(tmp_path / "take.glb")
    assert not st.dirty
    for path in (glb, cj):
        again = EditorState.from_file(path, ik_backend="numpy")
        _same_session(again.session(), before)
        assert not again.dirty
        np.testing.assert_allclose(again.pose_at(np.arange(0, 26))[0], st.pose_at(np.arange(0, 26))[0], atol=0)
        assert again.kind("forearm_l") == "hermite" and again.skeleton.joint_kinds == st.skeleton.joint_kinds
        assert again.handle("hand_r").chain == 2
    # the session record is in both files
    assert SESSION_KEY in json.loads(cj.read_text())
    assert SESSION_KEY in read_gltf(glb).json["extras"]


def test_session_of_a_custom_rig_keeps_kinds_axes_limits(tmp_path: Path) -> None:
    sk = _hinge_rig()
    st = EditorState(sk, ik_backend="numpy")
    st.select("fore")
    st.set_dof(0, -1.5)
    st.set_key()
    glb, _ = st.save(tmp_path / "rig.glb")
    again = EditorState.from_file(glb, ik_backend="numpy")
    assert again.skeleton.joint_kinds == ("free", "ball", "hinge", "ball")  # the hinge stays a hinge
    np.testing.assert_array_equal(again.skeleton.joint_axis, sk.joint_axis)
    np.testing.assert_array_equal(again.skeleton.lower, sk.lower)
    np.testing.assert_array_equal(again.skeleton.upper, sk.upper)
    assert again.key_frames("fore") == [0]


def test_glb_plays_the_ik_motion_and_other_readers_see_it(tmp_path: Path) -> None:
    st = EditorState.from_default(ik_backend="numpy")
    st.set_dof(0, -0.8, bone="forearm_l")
    st.commit()
    hand = st.select("hand_l")
    st.set_frame(0)
    t0 = st.add_handle(chain=3)
    st.set_key()
    st.set_frame(30)
    st.move_handle(t0 + np.array([0.05, 0.08, 0.05]))
    st.set_key()
    glb, _ = st.save(tmp_path / "ik.glb")
    doc = read_gltf(glb)
    node = doc.node_names.index("hand_l")
    frames = np.array([0, 7, 15, 30])
    world = doc.world_matrices(0, frames / st.fps)[:, node, :3, 3]
    pose, trans = st.pose_at(frames, ik=True)
    want = np.asarray(forward_kinematics(st.skeleton, pose, trans).positions)[:, hand]
    np.testing.assert_allclose(world, want, atol=2e-4)  # the IK solved per frame, in the file


def test_malformed_session_is_a_clear_error(tmp_path: Path) -> None:
    st = EditorState.from_default(ik_backend="numpy")
    cj = st.save_clip(tmp_path / "s.clip.json")
    doc = json.loads(cj.read_text())
    doc[SESSION_KEY]["keys"] = [{"bone": "spine", "frames": [3, 3], "values": [[0] * 6, [0] * 6]}]
    cj.write_text(json.dumps(doc))
    with pytest.raises(InvalidInputError, match="distinct"):
        EditorState.from_file(cj, ik_backend="numpy")
    doc[SESSION_KEY]["version"] = 99
    cj.write_text(json.dumps(doc))
    with pytest.raises(InvalidInputError, match="version"):
        EditorState.from_file(cj, ik_backend="numpy")
