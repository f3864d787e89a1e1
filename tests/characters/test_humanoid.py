"""The default humanoid: lecture rig with human-like limits, a closed swept skin, capsule weights that skin it."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from animkit.characters import BONE_NAMES, PONYTAIL, default_character, humanoid_mesh, humanoid_skeleton
from animkit.errors import InvalidInputError
from animkit.rig import forward_kinematics, lecture_axes


@pytest.fixture(scope="module")
def char():
    return default_character()


def test_rig_is_a_lecture_rig_with_human_limits():
    sk = humanoid_skeleton()
    assert sk.n_bones == len(BONE_NAMES) == 26
    # 21 body bones, then the ponytail: a fixed connector and four ball joints hanging from the head
    assert BONE_NAMES[21:] == ("hair", *PONYTAIL) and PONYTAIL == tuple(f"ponytail_{k}" for k in (1, 2, 3, 4))
    assert sk.joint_kinds[sk.index("hair")] == "fixed" and sk.parents[sk.index("hair")] == sk.index("head")
    assert sk.roots == (0,) and sk.joint_kinds[0] == "free"
    # lecture rig: every bone starts at its parent's tip, axes from extent + roll
    for j in range(1, sk.n_bones):
        assert_allclose(sk.offsets[j], sk.extents[sk.parents[j]])
    assert_allclose(sk.axes, lecture_axes(sk.extents, sk.rolls), atol=1e-12)
    for side in "lr":
        for hinge, lo, hi in ((f"forearm_{side}", -150, 0), (f"shin_{side}", 0, 140)):
            j = sk.index(hinge)
            assert sk.joint_kinds[j] == "hinge"
            assert_allclose(np.degrees([sk.lower[j, 0], sk.upper[j, 0]]), [lo, hi])
            assert sk.dof_mask[j].tolist() == [True, False, False]
        assert sk.joint_kinds[sk.index(f"pelvis_{side}")] == "fixed"
    for j, kind in enumerate(sk.joint_kinds):
        if kind == "ball":  # every ball joint is limited, the neck and head tightly
            assert np.isfinite(sk.lower[j]).all() and np.isfinite(sk.upper[j]).all()
    neck = sk.index("neck")
    assert np.all(sk.upper[neck] - sk.lower[neck] <= np.radians(100) + 1e-12)
    # mirrored limbs are mirror images in rest pose
    fk = forward_kinematics(sk, sk.zero_pose())
    for a in ("hand", "foot", "shoulder"):
        assert_allclose(fk.tips[sk.index(f"{a}_l")] * [-1, 1, 1], fk.tips[sk.index(f"{a}_r")], atol=1e-12)
    assert 1.7 < fk.tips[sk.index("head")][1] < 1.8


@pytest.mark.parametrize(("bone", "value", "of", "axis", "sign"), [
    ("forearm_l", -1.0, "forearm_l", 2, +1),   # elbow flexion brings the hand forward (+z)
    ("shin_r", 1.0, "shin_r", 2, -1),          # knee flexion brings the foot back (-z)
    ("thigh_l", -1.0, "thigh_l", 2, +1),       # hip flexion lifts the leg forward
    ("spine", 0.5, "head", 2, +1),             # spine x > 0 bends forward
])
def test_flexion_signs(bone, value, of, axis, sign):
    sk = humanoid_skeleton()
    p = sk.zero_pose()
    p[sk.index(bone), 0] = value
    rest = forward_kinematics(sk, sk.zero_pose()).tips[sk.index(of)]
    moved = forward_kinematics(sk, p).tips[sk.index(of)]
    assert sign * (moved[axis] - rest[axis]) > 0.05


def _edges(tris):
    e = np.sort(np.concatenate([tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]]), axis=1)
    _, counts = np.unique(e, axis=0, return_counts=True)
    return counts


def test_mesh_is_closed_outward_and_a_few_thousand_vertices():
    pos, tris, nrm, col = humanoid_mesh()
    assert 2000 <= pos.shape[0] <= 8000
    assert tris.min() >= 0 and tris.max() < pos.shape[0]
    assert np.all(_edges(tris) == 2), "every edge is shared by exactly two triangles (closed surfaces)"
    a, b, c = pos[tris[:, 0]], pos[tris[:, 1]], pos[tris[:, 2]]
    volume = np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0
    assert 0.03 < volume < 0.12  # outward winding; a 1.75 m person is ~0.06-0.08 m^3
    assert_allclose(np.linalg.norm(nrm, axis=1), 1.0, atol=1e-9)
    assert col.shape == pos.shape and col.min() >= 0 and col.max() <= 1
    assert pos[:, 1].min() > -0.01 and pos[:, 1].min() < 0.02  # standing on the ground
    with pytest.raises(InvalidInputError, match="detail"):
        humanoid_mesh(detail=0)


def test_capsule_weights_cover_and_follow_the_bones(char):
    w = char.weights
    assert w.n_vertices == char.n_vertices and w.n_joints == 26 and w.n_influences == 4
    assert_allclose(w.total(), 1.0, atol=1e-12)
    sk = char.skeleton
    fk = forward_kinematics(sk, sk.zero_pose())
    # a vertex whose nearest bone is clearly the forearm's middle is dominated by the forearm
    j = sk.index("forearm_l")
    mid = 0.5 * (fk.positions[j] + fk.tips[j])
    near = np.linalg.norm(char.positions - mid, axis=1) < 0.06
    assert near.sum() > 10
    assert np.all(char.bone_weights("forearm_l")[near] > 0.5)
    assert char.bone_weights("forearm_l").sum() > 50
    with pytest.raises(InvalidInputError):
        char.bone_weights("tail")


def test_ponytail_is_skinned_by_its_own_bones_only(char):
    sk = char.skeleton
    hair = [sk.index(n) for n in ("hair", *PONYTAIL)]
    on_hair = np.isin(np.asarray(char.weights.indices), hair) & (np.asarray(char.weights.weights) > 0)
    tail = on_hair.any(axis=1)
    assert tail.sum() > 50
    # a vertex is either all ponytail or all body, and the ponytail vertices sit behind the head
    assert np.array_equal(tail, on_hair.sum(axis=1) == (np.asarray(char.weights.weights) > 0).sum(axis=1))
    fk = forward_kinematics(sk, sk.zero_pose())
    assert (char.positions[tail, 2] < fk.positions[sk.index("head"), 2]).all()
    assert_allclose(char.colors[tail], np.broadcast_to([0.25, 0.16, 0.10], (int(tail.sum()), 3)), atol=1e-12)
    # swinging the ponytail moves the ponytail and nothing else
    p = sk.zero_pose()
    p[sk.index("ponytail_1")] = (0.8, 0.0, 0.5)
    v = char.skin(p, backend="numpy")
    assert_allclose(v[~tail], char.positions[~tail], atol=1e-12)
    assert np.linalg.norm(v[tail] - char.positions[tail], axis=1).max() > 0.1
    # and the spring bones are the ponytail's, colliding with the head, neck and upper back
    assert char.springs.bone_names == PONYTAIL
    assert [c.bone for c in char.springs.colliders] == ["head", "neck", "chest"]


def test_rest_pose_skins_to_the_bind_mesh_and_bending_moves_the_hand(char):
    sk = char.skeleton
    rest = char.skin(sk.zero_pose())
    assert_allclose(rest, char.positions, atol=1e-12)
    p = sk.zero_pose((2,))
    p[1, sk.index("forearm_l"), 0] = -np.pi / 2
    v = char.skin(p, backend="numpy")
    hand = char.bone_weights("hand_l") > 0.9
    torso = char.bone_weights("chest") > 0.9
    assert v.shape == (2, char.n_vertices, 3)
    assert np.linalg.norm(v[1, hand] - v[0, hand], axis=1).min() > 0.1
    assert_allclose(v[1, torso], v[0, torso], atol=1e-12)
    assert default_character() is char  # cached, immutable
    assert not char.positions.flags.writeable


def test_package_data_json_rig_matches_the_code():
    import warnings

    import animkit
    from animkit.characters import humanoid_rig_path

    path = humanoid_rig_path()
    assert path.is_file(), "regenerate with python scripts/make_humanoid_rig.py"
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no unknown-key warnings
        sk = animkit.load(path).skeleton
    ref = humanoid_skeleton()
    assert sk.names == ref.names
    assert sk.joint_kinds[1:] == ref.joint_kinds[1:] and sk.joint_kinds[0] == "ball"
    for f in ("parents", "offsets", "extents", "axes", "joint_axis", "radii"):
        assert_allclose(getattr(sk, f), getattr(ref, f), atol=1e-12, err_msg=f)
    fin = np.isfinite(ref.lower)
    assert_allclose(sk.lower[fin], ref.lower[fin], atol=1e-12)
    assert_allclose(sk.upper[fin], ref.upper[fin], atol=1e-12)
