"""The animator's tools without a browser: real Hermite / Bezier / eased curves, refused kinds, key editing (graph
editor and dope sheet), poses copied / pasted / mirrored, IK chain length, pole, baking, root translation."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.interpolate import CubicHermiteSpline

from animkit.editor import EditorState
from animkit.errors import InvalidInputError
from animkit.rig import forward_kinematics
from animkit.splines import ease


@pytest.fixture(scope="module")
def base() -> EditorState:
    return EditorState.from_default(ik_backend="numpy")


@pytest.fixture
def st(base: EditorState) -> EditorState:
    m = base.model
    return EditorState(m.skeleton, m.positions, m.triangles, base.weights, m.colors, ik_backend="numpy")


def _key_spine(st: EditorState, keys: list[tuple[int, float]]) -> int:
    b = st.select("spine")
    for f, v in keys:
        st.set_frame(f)
        st.set_dof(0, v)
        st.set_key()
    return b


def test_hermite_uses_the_keys_tangents(st: EditorState) -> None:
    b = _key_spine(st, [(0, 0.1), (10, 0.4), (30, -0.2)])
    st.set_kind("hermite")
    st.set_key_tangent(10, 0, 0.03, side="in")
    st.set_key_tangent(10, 0, -0.02, side="out")  # a broken key
    st.set_key_tangent(0, 0, 0.01)
    tin, tout = st.key_tangents(10)
    assert tin[0] == 0.03 and tout[0] == -0.02
    frames = np.array([0.0, 3.0, 9.9, 10.1, 17.0, 30.0])
    got = st.pose_at(frames)[0][:, b, 0]
    # scipy's Hermite per segment, tangents per frame, on the frame axis
    t0_out = st.key_tangents(0)[1][0]
    t2_in = st.key_tangents(30)[0][0]
    left = CubicHermiteSpline([0, 10], [0.1, 0.4], [t0_out, 0.03])
    right = CubicHermiteSpline([10, 30], [0.4, -0.2], [-0.02, t2_in])
    want = np.where(frames <= 10, left(np.minimum(frames, 10)), right(np.maximum(frames, 10)))
    np.testing.assert_allclose(got, want, atol=1e-12)
    with pytest.raises(InvalidInputError, match="tangents"):
        st.set_key_tangent(10, 0, 0.1, bone="forearm_l")


def test_bezier_control_points_are_a_third_along_each_segment(st: EditorState) -> None:
    b = _key_spine(st, [(0, 0.0), (12, 0.5)])
    st.set_kind("bezier")
    st.set_key_tangent(0, 0, 0.1)
    st.set_key_tangent(12, 0, 0.0)
    # control points 0 + 0.1 * 4 = 0.4 and 0.5 - 0 * 4 = 0.5: Bernstein form at u = 0.25
    u = 0.25
    want = 3 * (1 - u) ** 2 * u * 0.4 + 3 * (1 - u) * u**2 * 0.5 + u**3 * 0.5
    assert st.pose_at(3.0)[0][b, 0] == pytest.approx(want, abs=1e-12)


def test_eased_segments_follow_their_easing(st: EditorState) -> None:
    b = _key_spine(st, [(0, 0.0), (10, 0.4), (20, 0.0)])
    st.set_kind("eased")
    assert st.key_easing(0) == "sine-in-out"
    st.set_key_easing(10, "quad-in")
    x = 0.3
    assert st.pose_at(13.0)[0][b, 0] == pytest.approx(0.4 - 0.4 * float(ease("quad-in", x)), abs=1e-12)
    assert st.pose_at(3.0)[0][b, 0] == pytest.approx(0.4 * float(ease("sine-in-out", x)), abs=1e-12)


def test_bspline_is_refused_below_four_keys_and_never_falls_back_silently(st: EditorState) -> None:
    _key_spine(st, [(0, 0.0), (10, 0.3), (20, 0.1)])
    assert "4 keys" in (st.kind_problem("bspline") or "")
    with pytest.raises(InvalidInputError, match="4 keys"):
        st.set_kind("bspline")
    st.set_frame(30)
    st.set_dof(0, 0.2)
    st.set_key()
    st.set_kind("bspline")
    st.notices.clear()
    st.set_frame(30)
    st.clear()  # 3 keys left: the kind changes, and says so
    assert st.kind() == "linear" and any("bspline" in n for n in st.notices)
    st.undo()
    assert st.kind() == "bspline" and len(st.key_frames()) == 4


def test_graph_editor_drags_a_key_and_a_tangent_in_one_undo_step_each(st: EditorState) -> None:
    b = _key_spine(st, [(0, 0.0), (10, 0.3), (20, 0.0)])
    st.set_kind("hermite")
    for v, f in [(0.32, 10), (0.35, 11), (0.38, 12)]:  # a drag: absolute values from where it started
        st.set_key_value(10, 0, v, new_frame=f)
    st.commit()
    assert st.key_frames() == [0, 12, 20]
    assert st.track().row(12)[0] == pytest.approx(0.38)
    for s in (0.01, 0.02):
        st.set_key_tangent(12, 0, s)
    st.commit()
    assert st.key_tangents(12)[1][0] == pytest.approx(0.02)
    st.undo()
    assert st.key_tangents(12)[1][0] != pytest.approx(0.02)
    st.undo()
    assert st.key_frames() == [0, 10, 20] and st.track().row(10)[0] == pytest.approx(0.3)
    # pose components are clamped into the limits; a key dragged out of the DoFs is refused
    st.set_key_value(10, 0, 99.0)
    assert st.track().row(10)[0] == pytest.approx(st.skeleton.upper[b, 0])
    st.select("forearm_l")
    st.set_frame(0)
    st.set_key()
    with pytest.raises(InvalidInputError, match="degree of freedom"):
        st.set_key_value(0, 1, 0.1)  # a hinge has component 0 only


def test_dope_sheet_moves_copies_pastes_and_deletes_keys(st: EditorState) -> None:
    _key_spine(st, [(0, 0.1), (10, 0.2), (20, 0.3)])
    st.set_frame(10)
    st.set_property("lights/key/intensity", 3.0)
    st.key_property("lights/key/intensity")
    sel = [("spine", 10), ("prop:lights/key/intensity", 10)]
    for off in (1, 2, 3):  # one drag
        st.move_keys(sel, off)
    st.commit()
    assert st.key_frames("spine") == [0, 13, 20] and st.property_key_frames("lights/key/intensity") == [13]
    clip = st.copy_keys([("spine", 13), ("spine", 20)])
    st.paste_keys(clip, 40)
    assert st.key_frames("spine") == [0, 13, 20, 40, 47]
    np.testing.assert_allclose(st.track("spine").row(47), st.track("spine").row(20))
    assert st.delete_keys([("spine", 13), ("prop:lights/key/intensity", 13), ("spine", 99)]) == 2
    assert st.key_frames("spine") == [0, 20, 40, 47] and st.property_key_frames("lights/key/intensity") == []
    st.undo()
    assert st.key_frames("spine") == [0, 13, 20, 40, 47]


def test_mirrored_pose_is_the_mirror_image(st: EditorState) -> None:
    pose = st.skeleton.zero_pose()
    rng = np.random.default_rng(7)
    for name in ("upper_arm_l", "shoulder_l", "thigh_l", "spine", "neck"):
        b = st.bone_index(name)
        pose[b] = np.where(st.skeleton.dof_mask[b], rng.uniform(-0.4, 0.4, 3), 0.0)
    pose[st.bone_index("forearm_l"), 0] = -0.9
    pose = st.skeleton.clamp_pose(pose)
    st.set_pose(pose, np.zeros((st.n_bones, 3)))
    st.paste_pose(st.copy_pose(), mirror=True)
    a = np.asarray(forward_kinematics(st.skeleton, pose).positions)
    b = np.asarray(forward_kinematics(st.skeleton, st.pose).positions)
    names = list(st.skeleton.names)
    from animkit.editor.keys import mirror_name

    partner = [names.index(mirror_name(n)) for n in names]
    np.testing.assert_allclose(b[partner] * [-1, 1, 1], a, atol=1e-9)
    assert mirror_name("LeftUpLeg") == "RightUpLeg" and mirror_name("Arm.L") == "Arm.R"


def test_ik_chain_length_leaves_the_spine_alone(st: EditorState) -> None:
    st.set_dof(0, -0.7, bone="forearm_l")
    st.commit()
    hand = st.select("hand_l")
    t0 = st.add_handle(chain=3)
    assert st.ik_chain() == [hand, st.bone_index("forearm_l"), st.bone_index("upper_arm_l")]
    before = st.pose
    st.move_handle(t0 + np.array([0.05, 0.06, 0.04]))
    moved = np.nonzero(np.any(st.pose != before, axis=1))[0]
    assert set(moved.tolist()) <= set(st.ik_chain())
    assert st.handle_loss() < 1e-6
    with pytest.raises(InvalidInputError, match="root"):
        st.add_handle("hips")


def test_pole_target_chooses_the_bend_plane(st: EditorState) -> None:
    hand = st.select("hand_l")
    st.set_dof(0, -1.0, bone="forearm_l")
    st.commit()
    tip = st.joints_and_tips()[1][hand]
    elbow = st.bone_index("forearm_l")
    for pole in ([0.6, 1.1, -0.8], [0.6, 1.1, 0.8]):
        st.add_handle(hand, tip, chain=3)
        st.set_handle_options(pole=pole)
        joints = st.joints_and_tips()[0]
        shoulder = joints[st.bone_index("upper_arm_l")]
        axis = (st.joints_and_tips()[1][hand] - shoulder)
        axis /= np.linalg.norm(axis)
        u = joints[elbow] - shoulder
        w = np.asarray(pole) - shoulder
        u -= axis * (u @ axis)
        w -= axis * (w @ axis)
        assert u @ w / (np.linalg.norm(u) * np.linalg.norm(w)) > 0.8  # the elbow points to the pole
        assert st.handle_loss() < 1e-5


def test_baked_ik_keys_reproduce_the_pose_from_either_scrub_direction(st: EditorState) -> None:
    st.set_dof(0, -0.8, bone="forearm_l")
    st.commit()
    hand = st.select("hand_l")
    st.set_range(0, 20)
    st.set_frame(0)
    t0 = st.add_handle(chain=3)
    st.set_key()
    st.set_frame(20)
    st.move_handle(t0 + np.array([0.06, 0.1, 0.05]))
    st.set_key()
    # live: the same frame shows the same pose from either side (IK starts from the keys, not the last frame)
    st.set_frame(3)
    st.set_frame(10)
    fwd = st.pose
    st.set_frame(19)
    st.set_frame(10)
    np.testing.assert_array_equal(st.pose, fwd)
    bones = st.bake_ik()
    assert set(bones) == set(st.ik_chain(hand)) and st.handle_key_frames(hand) == []
    assert st.key_frames(hand) == list(range(0, 21))
    forward = []
    for f in range(0, 21):
        st.set_frame(f)
        forward.append(st.pose)
    for f in range(20, -1, -1):
        st.set_frame(f)
        np.testing.assert_array_equal(st.pose, forward[f])
    st.set_frame(10)
    np.testing.assert_allclose(st.pose, fwd, atol=1e-12)  # the bake is what the live IK showed


def test_root_translation_is_keyable(st: EditorState) -> None:
    hips = st.select("hips")
    st.set_frame(0)
    st.set_translation([0.0, 0.0, 0.0])
    st.set_key()
    st.set_frame(10)
    st.set_translation(0.5, component=2)
    st.set_key()
    st.set_frame(5)
    assert 0.0 < st.translations[hips, 2] < 0.5
    with pytest.raises(InvalidInputError, match="free joint"):
        st.set_translation([0, 0, 1], bone="spine")
