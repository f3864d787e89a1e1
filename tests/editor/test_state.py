"""EditorState without a browser: keys, interpolation, limits, IK, painting, undo/redo, atomic saves."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest

from animkit.animation import Channel, load_clip
from animkit.editor import EditorState
from animkit.errors import InvalidInputError
from animkit.rig import Skeleton, forward_kinematics


@pytest.fixture(scope="module")
def base() -> EditorState:
    return EditorState.from_default(ik_backend="numpy")


@pytest.fixture
def st(base: EditorState) -> EditorState:
    # a fresh document sharing the (immutable) character model
    m = base.model
    return EditorState(m.skeleton, m.positions, m.triangles, base.weights, m.colors, ik_backend="numpy")


def _arm(st: EditorState) -> int:
    return st.select("forearm_l")


def test_keys_interpolate_linear_between_frames(st: EditorState) -> None:
    b = _arm(st)
    st.set_kind("linear")
    st.set_frame(0)
    st.set_dof(0, -0.2)
    st.set_key()
    st.set_frame(20)
    st.set_dof(0, -1.0)
    st.set_key()
    assert st.key_frames() == [0, 20]
    st.set_frame(5)
    # linear: -0.2 + (5 / 20) * (-0.8)
    assert st.pose[b, 0] == pytest.approx(-0.4, abs=1e-12)
    pose, _ = st.pose_at(np.array([0.0, 10.0, 20.0, 40.0]))
    np.testing.assert_allclose(pose[:, b, 0], [-0.2, -0.6, -1.0, -1.0], atol=1e-12)  # hold after the last key


def test_spline_kind_per_channel_matches_channel(st: EditorState) -> None:
    b = _arm(st)
    frames = [0, 10, 25, 30]
    vals = [-0.1, -1.2, -0.4, -0.9]
    for f, v in zip(frames, vals):
        st.set_frame(f)
        st.set_dof(0, v)
        st.set_key()
    st.set_kind("natural")
    assert st.kind() == "natural"
    ref = Channel("x", np.array(frames) / 30.0, np.array(vals), "natural")
    q = np.array([3.0, 12.0, 27.0])
    want = np.clip(ref.sample(q / 30.0), st.skeleton.lower[b, 0], st.skeleton.upper[b, 0])
    np.testing.assert_allclose(st.pose_at(q)[0][:, b, 0], want, atol=1e-12)
    # another bone keeps its own (default) kind
    assert st.kind("forearm_r") == "catmull-rom"
    with pytest.raises(InvalidInputError, match="kind"):
        st.set_kind("wobbly")


def test_unkeyed_bones_hold_and_clear(st: EditorState) -> None:
    b = _arm(st)
    st.set_dof(0, -0.5)
    st.set_key()
    other = st.bone_index("upper_arm_l")
    st.set_dof(1, 0.3, bone=other)
    st.set_frame(10)
    assert st.pose[other, 1] == pytest.approx(0.3)
    st.set_frame(0)
    st.clear()
    assert st.key_frames(b) == []
    st.set_all()
    assert all(st.key_frames(j) == [0] for j in range(st.n_bones))
    st.clear_all("all")
    assert all(st.key_frames(j) == [] for j in range(st.n_bones))


def test_fk_sliders_respect_limits(st: EditorState) -> None:
    b = _arm(st)  # elbow hinge: flexes one way only
    lo, hi, active = st.dof_limits()
    assert active[0] and not active[1]
    assert st.set_dof(0, 10.0) == pytest.approx(hi[0])
    assert st.set_dof(0, -10.0) == pytest.approx(lo[0])
    assert st.set_dof(1, 0.7) == 0.0  # inactive component stays 0
    with pytest.raises(InvalidInputError, match="finite"):
        st.set_dof(0, float("nan"))
    # a slider drag is one undo step
    st.commit()
    for v in np.linspace(-0.1, -0.5, 5):
        st.set_dof(0, v)
    st.undo()
    assert st.pose[b, 0] == pytest.approx(lo[0])


def test_interpolation_overshoot_is_clamped(st: EditorState) -> None:
    b = _arm(st)
    lo, hi, _ = st.dof_limits()
    for f, v in [(0, hi[0]), (5, hi[0]), (10, lo[0] * 0.5), (15, hi[0])]:
        st.set_frame(f)
        st.set_dof(0, v)
        st.set_key()
    pose, _ = st.pose_at(np.linspace(0, 15, 61))
    assert (pose[:, b, 0] <= hi[0] + 1e-12).all() and (pose[:, b, 0] >= lo[0] - 1e-12).all()


def test_ik_handle_follows_target_and_undo(st: EditorState) -> None:
    b = st.select("hand_l")
    st.set_dof(0, -0.6, bone="forearm_l")  # away from the straight-arm singularity
    st.commit()
    tip0 = st.add_handle()
    before = st.pose
    target = tip0 + np.array([0.04, 0.05, 0.03])
    loss_start = 0.5 * float(np.sum((tip0 - target) ** 2))
    res = st.move_handle(target)
    assert float(res.loss) < 1e-3 * loss_start
    tips = forward_kinematics(st.skeleton, st.pose, st.translations).tips
    np.testing.assert_allclose(tips[b], target, atol=1e-3)
    assert st.handle_loss() == pytest.approx(float(res.loss), abs=1e-9)
    # the root never moves, the other arm is untouched, the pose stays in the limits
    np.testing.assert_array_equal(st.pose[0], before[0])
    np.testing.assert_array_equal(st.pose[st.bone_index("forearm_r")], before[st.bone_index("forearm_r")])
    assert np.array_equal(st.skeleton.clamp_pose(st.pose), st.pose)
    # a drag (several moves) is one undo step; warm start keeps following
    for k in range(1, 4):
        st.move_handle(target + 0.01 * k)
    st.undo()
    np.testing.assert_allclose(st.handles[b], tip0)
    np.testing.assert_allclose(st.pose, before)
    with pytest.raises(InvalidInputError, match="no IK handle"):
        st.move_handle(target, bone="foot_r")


def test_paint_changes_weights_near_brush_and_stays_normalized(st: EditorState) -> None:
    bone = st.bone_index("spine")
    v = st.skinned_vertices()
    assert v is not None
    center = v[int(np.argmin(np.abs(v[:, 1] - 1.05) + np.abs(v[:, 0])))]
    w0 = st.bone_weights(bone)
    st.paint(center, bone=bone, mode="add", radius=0.08, strength=0.8)
    st.paint(center + np.array([0.01, 0, 0]), bone=bone, mode="add", radius=0.08, strength=0.8)
    w1 = st.bone_weights(bone)
    d = np.linalg.norm(st.model.positions - center, axis=1)
    assert (w1[d < 0.04] >= w0[d < 0.04] - 1e-12).all() and (w1[d < 0.04] > w0[d < 0.04] + 1e-3).any()
    np.testing.assert_array_equal(w1[d > 0.2], w0[d > 0.2])
    sums = np.asarray(st.weights.weights).sum(axis=1)
    np.testing.assert_allclose(sums, 1.0, atol=1e-9)
    st.commit()
    st.paint(center, bone=bone, mode="smooth", radius=0.08, strength=0.5)
    np.testing.assert_allclose(np.asarray(st.weights.weights).sum(axis=1), 1.0, atol=1e-9)
    colors = st.weight_colors(bone)
    assert colors.shape == (st.model.positions.shape[0], 3) and colors.min() >= 0 and colors.max() <= 1
    # undo: the smoothing, then the whole add stroke
    st.undo()
    np.testing.assert_allclose(st.bone_weights(bone), w1)
    st.undo()
    np.testing.assert_allclose(st.bone_weights(bone), w0)
    st.redo()
    np.testing.assert_allclose(st.bone_weights(bone), w1)
    with pytest.raises(InvalidInputError, match="mode"):
        st.paint(center, mode="blur")


def test_recompute_capsule_weights(st: EditorState) -> None:
    w = st.recompute_weights(radii=np.asarray(st.skeleton.radii) * 1.5)
    np.testing.assert_allclose(np.asarray(w.weights).sum(axis=1), 1.0, atol=1e-9)
    st.undo()
    assert st.weights is not w


def test_undo_redo_every_edit(st: EditorState) -> None:
    _arm(st)
    snaps = [st.snapshot()]
    st.set_dof(0, -0.3)
    st.commit()
    snaps.append(st.snapshot())
    st.set_key()
    snaps.append(st.snapshot())
    st.set_kind("step")
    snaps.append(st.snapshot())
    st.clear()
    snaps.append(st.snapshot())
    for s in reversed(snaps[:-1]):
        assert st.undo()
        cur = st.snapshot()
        np.testing.assert_array_equal(cur["pose"], s["pose"])
        assert cur["keys"].keys() == s["keys"].keys() and cur["kinds"] == s["kinds"]
    assert not st.undo()
    for s in snaps[1:]:
        assert st.redo()
        assert st.snapshot()["keys"].keys() == s["keys"].keys()
    assert not st.redo()
    # a new edit drops the redo stack
    st.undo()
    st.set_dof(0, -0.1)
    assert not st.can_redo


def test_save_and_reload_clip_and_glb(st: EditorState, tmp_path: os.PathLike[str]) -> None:
    b = _arm(st)
    st.set_frame(12)
    st.set_dof(0, -0.8)
    st.set_key()
    st.set_key("hips")
    glb, cj = st.save(os.path.join(tmp_path, "out.glb"))
    assert glb.stat().st_size > 1000 and glb.read_bytes()[:4] == b"glTF"
    doc = json.loads(cj.read_text())
    assert doc
    clip = load_clip(cj)
    ch = clip["bones/forearm_l/angle"]  # a hinge: its angle (the binding's grammar)
    np.testing.assert_allclose(ch.times, [12 / 30.0])
    np.testing.assert_allclose(ch.values, [-0.8])
    assert "bones/hips/translation" in clip and "bones/hips/euler" in clip
    again = EditorState.from_file(cj, ik_backend="numpy")
    assert again.key_frames(b) == [12]
    again.set_frame(12)
    assert again.pose[b, 0] == pytest.approx(-0.8)
    # atomic: a failing save leaves the previous file intact
    old = cj.read_bytes()
    with pytest.raises(InvalidInputError):
        st.save(os.path.join(tmp_path, "out.txt"))
    assert cj.read_bytes() == old
    from animkit.io import load

    scene = load(glb)
    assert scene.skeleton.names == st.skeleton.names and scene.clips


def test_clip_saved_by_animkit_0_1_opens_with_the_same_poses() -> None:
    """tests/data/clips/editor_v1.clip.json was saved by the editor of animkit 0.1 (float rotation pose rows, the
    hips translation with its offset): it opens with the same interpolated poses as that editor computed."""
    from _helpers import DATA

    exp = np.load(DATA / "clips" / "v1_expected.npz")
    st = EditorState.from_file(DATA / "clips" / "editor_v1.clip.json", ik_backend="numpy")
    pose, trans = st.pose_at(exp["editor_frames"])
    n_old = exp["editor_pose"].shape[-2]  # the file predates the ponytail: the bones it knew, and the new at rest
    np.testing.assert_allclose(pose[..., :n_old, :], exp["editor_pose"], atol=1e-12)
    np.testing.assert_allclose(pose[..., n_old:, :], 0.0, atol=0)
    np.testing.assert_allclose(trans[..., :n_old, :], exp["editor_trans"], atol=1e-12)
    np.testing.assert_allclose(trans[..., n_old:, :], 0.0, atol=0)
    assert st.property_key_frames("lights/key/intensity") == [0, 12]
    # and saving it again writes the current grammar, which reopens the same
    again = EditorState(st.skeleton, ik_backend="numpy")
    again._import_clip(st.to_clip())
    np.testing.assert_allclose(again.pose_at(exp["editor_frames"])[0], pose, atol=1e-12)


def test_quaternion_clip_is_keyed_as_joint_angles() -> None:
    """A clip of joint-rotation quaternions (glTF / BVH style) on every joint kind: keys become pose rows."""
    from animkit.animation import clip_from_poses

    sk = Skeleton.from_arrays(["root", "elbow", "wrist"], [-1, 0, 1], [[0, 0, 0], [0, 1, 0], [0, 1, 0]],
                              joint_kinds=["free", "hinge", "ball"], joint_axis=[[1, 0, 0], [0, 0, 1], [1, 0, 0]],
                              euler_orders=["ZYX", "ZYX", "ZXZ"])
    t = np.array([0.0, 0.5, 1.0])
    rot = np.zeros((3, 3, 3))
    rot[:, 0] = [[0, 0, 0], [0.2, 0.1, 0.3], [0.4, -0.2, 0.1]]
    rot[:, 1, 0] = [0.0, 0.8, 1.5]
    rot[:, 2] = [[0.3, 0.4, 0.1], [0.5, 0.6, -0.2], [0.2, 0.9, 0.3]]
    st = EditorState(sk, ik_backend="numpy")
    st._import_clip(clip_from_poses(sk, t, rot, rotation="quat"))
    assert st.key_frames("elbow") == [0, 15, 30] and st.key_frames("wrist") == [0, 15, 30]
    pose, _ = st.pose_at([0, 15, 30])
    np.testing.assert_allclose(pose, rot, atol=1e-9)


def test_bones_only_document() -> None:
    sk = Skeleton.from_arrays(["root", "a", "b"], [-1, 0, 1], offsets=[[0, 0, 0], [0, 1, 0], [0, 1, 0]],
                              extents=[[0, 1, 0], [0, 1, 0], [0, 1, 0]])
    st = EditorState(sk, ik_backend="numpy")
    assert st.skinned_vertices() is None
    st.select("b")
    st.set_dof(2, 0.5)
    st.set_key()
    assert st.key_frames() == [0]
    with pytest.raises(InvalidInputError, match="no mesh"):
        st.paint([0, 0, 0])


def test_bad_inputs(st: EditorState) -> None:
    with pytest.raises(InvalidInputError, match="bone"):
        st.select(99)
    with pytest.raises(InvalidInputError, match="fps"):
        st.set_fps(0)
    with pytest.raises(InvalidInputError, match="frame range"):
        st.set_range(10, 5)
    st.set_range(0, 10)
    st.set_frame(50)
    assert st.frame == 10
    assert st.step(1) == 0


def test_keyed_scene_properties(st: EditorState, tmp_path: os.PathLike[str]) -> None:
    st.set_frame(0)
    st.set_property("lights/key/intensity", 2.0)
    st.key_property("lights/key/intensity")
    st.set_property("materials/skin/color", [1.0, 0.0, 0.0])
    st.key_property("materials/skin/color")
    st.set_frame(10)
    st.set_property("lights/key/intensity", 4.0)
    st.key_property("lights/key/intensity")
    st.set_property("materials/skin/color", [0.0, 0.0, 1.0])
    st.key_property("materials/skin/color")
    st.set_property("cameras/main/zoom", 1.5)
    st.key_property("cameras/main/zoom")
    st.set_frame(5)
    np.testing.assert_allclose(st.property("lights/key/intensity"), [3.0])
    np.testing.assert_allclose(st.property("materials/skin/color"), [0.5, 0.0, 0.5])
    np.testing.assert_allclose(st.property("cameras/main/zoom"), [1.5])  # one key holds
    cj = st.save_clip(os.path.join(tmp_path, "props.clip.json"))
    clip = load_clip(cj)
    np.testing.assert_allclose(clip["lights/key/intensity"].sample(np.array([5 / 30.0])), [3.0])
    again = EditorState.from_file(cj, ik_backend="numpy")
    assert again.property_key_frames("materials/skin/color") == [0, 10]
    again.set_frame(5)
    np.testing.assert_allclose(again.property("materials/skin/color"), [0.5, 0.0, 0.5])
    with pytest.raises(InvalidInputError, match="property"):
        st.property("lights/fill/intensity")
    with pytest.raises(InvalidInputError, match="3 finite"):
        st.set_property("materials/skin/color", [1.0])
    st.set_frame(10)
    st.clear_property("cameras/main/zoom")
    assert st.property_key_frames("cameras/main/zoom") == []


def test_keyed_ik_targets_drive_the_rig(st: EditorState, tmp_path: os.PathLike[str]) -> None:
    st.set_dof(0, -0.7, bone="forearm_l")
    st.commit()
    b = st.select("hand_l")
    st.set_frame(0)
    t0 = st.add_handle()
    st.set_key()
    st.set_frame(20)
    t1 = t0 + np.array([0.0, 0.08, 0.06])
    st.move_handle(t1)
    st.set_key()
    assert st.handle_key_frames() == [0, 20]
    st.set_frame(10)
    mid = 0.5 * (t0 + t1)
    np.testing.assert_allclose(st.handles[b], mid)
    tips = forward_kinematics(st.skeleton, st.pose, st.translations).tips
    np.testing.assert_allclose(tips[b], mid, atol=2e-3)  # IK followed the interpolated target
    cj = st.save_clip(os.path.join(tmp_path, "ik.clip.json"))
    assert "handles/hand_l/target" in load_clip(cj)
    again = EditorState.from_file(cj, ik_backend="numpy")
    assert again.handle_key_frames(b) == [0, 20] and b in again.handles


def test_glb_reload_imports_keys(st: EditorState, tmp_path: os.PathLike[str]) -> None:
    st.select("upper_arm_l")
    for f, (x, y) in [(12, (-0.5, 0.0)), (30, (-0.2, 0.4))]:
        st.set_frame(f)
        st.set_dof(0, x)
        st.set_dof(1, y)
        st.set_key()
    glb, _ = st.save(os.path.join(tmp_path, "keys.glb"))
    again = EditorState.from_file(glb, ik_backend="numpy")
    frames = again.key_frames("upper_arm_l")
    assert frames[0] == 12 and frames[-1] == 30  # baked quaternion tracks come back as keys
    for f in (12, 21, 30):
        st.set_frame(f)
        again.set_frame(f)
        a = forward_kinematics(st.skeleton, st.pose, st.translations).positions
        b = forward_kinematics(again.skeleton, again.pose, again.translations).positions
        np.testing.assert_allclose(b, a, atol=1e-6)  # joint positions (leaf tips are not stored in glTF)


def test_render_preview(st: EditorState, tmp_path: os.PathLike[str]) -> None:
    pytest.importorskip("PIL")
    from PIL import Image

    st.set_range(0, 4)
    b = _arm(st)
    st.set_key()
    st.set_frame(4)
    st.set_dof(0, -1.3)
    st.set_key()
    st.set_property("materials/skin/color", [0.9, 0.1, 0.1])
    (gif,) = st.render_preview(os.path.join(tmp_path, "p.gif"), size=(64, 48), backend="numpy")
    with Image.open(gif) as im:
        assert im.n_frames == 5 and im.size == (64, 48)
        im.seek(0)
        first = np.asarray(im.convert("RGB"), dtype=float)
        im.seek(4)
        last = np.asarray(im.convert("RGB"), dtype=float)
    assert np.abs(first - last).max() > 30  # the arm moved
    red = (first[..., 0] > 150) & (first[..., 1] < 90)
    assert red.sum() > 20  # the keyed-colour mesh is in the picture
    (png,) = st.render_preview(os.path.join(tmp_path, "p.png"), size=(64, 48), backend="numpy")
    assert png.read_bytes()[:4] == b"\x89PNG"
    assert st.pose[b, 0] == pytest.approx(-1.3)


def test_fk_rotate_gizmo_recovers_joint_angles(st: EditorState) -> None:
    want = st.skeleton.zero_pose()
    shoulder = st.bone_index("upper_arm_l")
    elbow = st.bone_index("forearm_l")
    want[shoulder] = [-0.4, 0.3, 0.2]
    want[elbow, 0] = -0.9
    want[st.bone_index("spine")] = [0.1, -0.2, 0.05]
    rots = np.asarray(forward_kinematics(st.skeleton, want).world_from_bone)[:, :3, :3]
    st.set_pose(want * 0.0 + np.where(np.arange(st.n_bones)[:, None] == st.bone_index("spine"), want, 0.0))
    st.commit()
    np.testing.assert_allclose(st.set_bone_rotation(rots[shoulder], shoulder), want[shoulder], atol=1e-9)
    np.testing.assert_allclose(st.set_bone_rotation(rots[elbow], elbow), want[elbow], atol=1e-9)
    np.testing.assert_allclose(st.bone_world_rotation(elbow), rots[elbow], atol=1e-9)
    # beyond the limit: clamped (an elbow cannot bend backwards)
    back = np.asarray(forward_kinematics(st.skeleton, np.where(np.arange(st.n_bones)[:, None] == elbow,
                                                               [[0.8, 0, 0]], st.pose)).world_from_bone)
    assert st.set_bone_rotation(back[elbow, :3, :3], elbow)[0] == pytest.approx(st.skeleton.upper[elbow, 0])
    with pytest.raises(InvalidInputError, match="reflection"):
        st.set_bone_rotation(-np.eye(3), shoulder)
