"""joint_angles_from_local: pose rows from local rotations / transforms, for every joint kind and all 12 Euler
orders, with one continuity rule (nearest to the previous frame: 2 pi, the Euler branch flip, gimbal lock)."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.spatial.transform import Rotation

from animkit.errors import InvalidInputError
from animkit.rig import Skeleton, forward_kinematics, joint_angles_from_local, joint_rotations
from animkit.rig.skeleton import ALL_EULER_ORDERS, euler_angle_index

TAIT_BRYAN = ("XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX")


def scipy_matrix(pose_row: np.ndarray, order: str) -> np.ndarray:
    """R of a pose row (..., 3) by scipy: intrinsic upper-case sequence, angles in sequence order."""
    seq = np.asarray(pose_row)[..., list(euler_angle_index(order))]
    return Rotation.from_euler(order, seq.reshape(-1, 3)).as_matrix().reshape(*seq.shape[:-1], 3, 3)


def every_order_rig(rest: bool = True) -> Skeleton:
    """A chain of 12 ball joints, one per Euler order, with random rest rotations and joint axes."""
    n = len(ALL_EULER_ORDERS)
    rng = np.random.default_rng(5)
    kw = {}
    if rest:
        kw = dict(rest_rotations=Rotation.random(n, rng=rng).as_quat(), axes=Rotation.random(n, rng=rng).as_matrix())
    return Skeleton.from_arrays([f"j{k}" for k in range(n)], [-1, *range(n - 1)], rng.normal(size=(n, 3)),
                                euler_orders=ALL_EULER_ORDERS, **kw)


def kinds_rig() -> Skeleton:
    """free, hinge (about an oblique axis), piston, ball, fixed; non-identity rest rotations and axes."""
    rng = np.random.default_rng(8)
    return Skeleton.from_arrays(
        ["root", "hinge", "piston", "ball", "tip"], [-1, 0, 1, 2, 3], rng.normal(size=(5, 3)),
        rest_rotations=Rotation.random(5, rng=rng).as_quat(), axes=Rotation.random(5, rng=rng).as_matrix(),
        joint_kinds=["free", "hinge", "piston", "ball", "fixed"], euler_orders=["ZYX", "ZYX", "ZYX", "YZY", "XYZ"],
        joint_axis=[[1, 0, 0], [0.3, -0.5, 0.8], [0, 0, 1], [1, 0, 0], [1, 0, 0]])


def test_principal_values_match_scipy_for_all_12_orders() -> None:
    sk = every_order_rig(rest=False)
    rng = np.random.default_rng(1)
    mats = Rotation.random(40 * sk.n_bones, rng=rng).as_matrix().reshape(40, sk.n_bones, 3, 3)
    # chain=False without a reference: every entry its principal values
    got = joint_angles_from_local(sk, mats, chain=False)
    for j, order in enumerate(ALL_EULER_ORDERS):
        want = Rotation.from_matrix(mats[:, j]).as_euler(order)  # scipy, sequence order
        assert_allclose(got[:, j][:, list(euler_angle_index(order))], want, atol=1e-9)
        assert_allclose(scipy_matrix(got[:, j], order), mats[:, j], atol=1e-12)


@pytest.mark.parametrize("frame", ["parent", "joint"])
def test_round_trip_through_fk_matrices_every_order(frame: str) -> None:
    sk = every_order_rig()
    rng = np.random.default_rng(2)
    pose = rng.uniform(-3.5, 3.5, (60, sk.n_bones, 3))
    fk = forward_kinematics(sk, pose)
    local = fk.parent_from_bone if frame == "parent" else joint_rotations(sk, pose)
    ang = joint_angles_from_local(sk, local, frame=frame)
    assert_allclose(forward_kinematics(sk, ang).parent_from_bone, fk.parent_from_bone, atol=1e-11)
    # and against scipy: the joint rotation of each order is scipy's Euler product of the returned angles
    r_joint = joint_rotations(sk, pose)
    for j, order in enumerate(ALL_EULER_ORDERS):
        assert_allclose(scipy_matrix(ang[:, j], order), r_joint[:, j], atol=1e-11)


def test_round_trip_every_joint_kind() -> None:
    sk = kinds_rig()
    rng = np.random.default_rng(4)
    pose = rng.uniform(-2.5, 2.5, (30, 5, 3))
    pose = np.where(sk.dof_mask, pose, 0.0)
    fk = forward_kinematics(sk, pose)
    ang = joint_angles_from_local(sk, fk.parent_from_bone)
    assert_allclose(forward_kinematics(sk, ang).parent_from_bone, fk.parent_from_bone, atol=1e-11)
    # hinge angle and piston length come back exactly (hinge: continuous, so equal to the source after frame 0
    # when the source steps are small; here take the reference to pin the branch)
    ang_ref = joint_angles_from_local(sk, fk.parent_from_bone, reference=pose[0])
    assert_allclose(ang_ref[0, 1, 0], pose[0, 1, 0], atol=1e-12)
    assert_allclose(ang[:, 2, 0], pose[:, 2, 0], atol=1e-12)  # piston: the slide along its axis
    assert np.all(ang[:, 4] == 0) and np.all(ang[:, 1:3, 1:] == 0)
    # rotation-only input carries no piston length
    assert np.all(joint_angles_from_local(sk, fk.parent_from_bone[..., :3, :3])[:, 2] == 0)
    # frame="joint" with 4x4: the piston displacement in the joint's axes frame
    m = np.tile(np.eye(4), (30, 5, 1, 1))
    m[:, :, :3, :3] = joint_rotations(sk, pose)
    m[:, 2, :3, 3] = pose[:, 2, :1] * sk.joint_axis[2]
    assert_allclose(joint_angles_from_local(sk, m, frame="joint")[:, 2, 0], pose[:, 2, 0], atol=1e-12)


def test_hinge_twist_drops_swing() -> None:
    sk = Skeleton.from_arrays(["h"], [-1], joint_kinds="hinge", joint_axis=[[0, 0, 1]])
    twist = Rotation.from_rotvec([0, 0, 0.7])
    swing = Rotation.from_rotvec([0.3, -0.2, 0])  # about an axis orthogonal to the hinge
    got = joint_angles_from_local(sk, (swing * twist).as_matrix()[None, None], frame="joint")
    assert_allclose(got[0, 0], [0.7, 0, 0], atol=1e-12)


@pytest.mark.parametrize("order", ALL_EULER_ORDERS)
def test_smooth_motion_is_reproduced_through_pi_and_the_branch_flip(order: str) -> None:
    """Angles that run past +-pi and a middle angle past the principal range come back exactly as keyed."""
    sk = Skeleton.from_arrays(["j"], [-1], euler_orders=order)
    t = np.linspace(0.0, 6.0, 601)
    seq = np.stack([1.5 * t - 2.0, 0.4 + 1.3 * np.sin(t), -2.0 * t + 1.0], -1)  # a, c run over several turns
    if order in TAIT_BRYAN:
        seq[:, 1] = 0.3 + 0.5 * t  # the middle angle leaves [-pi/2, pi/2] (and comes near lock at pi/2)
    pose = np.empty_like(seq)
    pose[:, list(euler_angle_index(order))] = seq
    mats = scipy_matrix(pose, order)[:, None]
    got = joint_angles_from_local(sk, mats, frame="joint", reference=pose[0][None])[:, 0]
    # the keyed curve is the nearest-neighbour chain: it comes back, and steps stay as small as the source's
    near_lock = np.abs(np.cos(seq[:, 1]) if order in TAIT_BRYAN else np.sin(seq[:, 1])) < 1e-3
    assert_allclose(got[~near_lock], pose[~near_lock], atol=1e-6)
    assert np.abs(np.diff(got, axis=0)).max() <= np.abs(np.diff(pose, axis=0)).max() + 1e-6
    assert_allclose(scipy_matrix(got, order), mats[:, 0], atol=1e-9)
    # without a reference the first frame takes the principal values and the rest stays continuous
    free = joint_angles_from_local(sk, mats, frame="joint")[:, 0]
    assert np.abs(np.diff(free, axis=0)).max() < 0.1
    assert_allclose(scipy_matrix(free, order), mats[:, 0], atol=1e-9)


@pytest.mark.parametrize("order", ["ZYX", "XZY", "YXZ", "ZXZ", "YZY"])
def test_continuity_through_exact_gimbal_lock(order: str) -> None:
    """A motion through the lock (middle angle exactly +-pi/2, or 0 / pi for proper orders), and one that stays
    locked while the coupled outer angles turn: every frame is the nearest member of its lock family."""
    sk = Skeleton.from_arrays(["j"], [-1], euler_orders=order)
    proper = len(set(order)) != 3
    lock_b = 0.0 if proper else np.pi / 2
    n = 81
    seq = np.zeros((n, 3))
    seq[:, 0] = np.linspace(-0.5, 0.7, n)
    seq[:, 2] = np.linspace(0.4, -0.3, n)
    seq[:, 1] = lock_b + np.linspace(-0.3, 0.3, n)  # exactly at the lock at the middle frame
    seq[40, 1] = lock_b
    pose = np.empty_like(seq)
    pose[:, list(euler_angle_index(order))] = seq
    mats = scipy_matrix(pose, order)[:, None]
    got = joint_angles_from_local(sk, mats, frame="joint", reference=pose[0][None])[:, 0]
    assert_allclose(scipy_matrix(got, order), mats[:, 0], atol=1e-7)
    step = np.abs(np.diff(pose, axis=0)).max()
    assert np.abs(np.diff(got, axis=0)).max() <= 2 * step + 1e-9  # no jump at the locked frame
    # held at the lock: only a + q c is fixed; it turns by 0.02 rad per frame, split evenly over a and c
    held = np.zeros((50, 3))
    held[:, 1] = lock_b
    held[:, 0] = 0.02 * np.arange(50)
    pose = np.empty_like(held)
    pose[:, list(euler_angle_index(order))] = held
    mats = scipy_matrix(pose, order)[:, None]
    got = joint_angles_from_local(sk, mats, frame="joint", reference=np.zeros((1, 3)))[:, 0]
    # (euler_from_matrix's arcsin of a middle angle at the lock is good to ~1.5e-8 rad)
    assert_allclose(scipy_matrix(got, order), mats[:, 0], atol=5e-8)
    d = np.abs(np.diff(got, axis=0))
    assert d.max() <= 0.0100001 + 1e-9  # each outer angle moves 0.01 per frame, never a jump


def test_hinge_continuity_and_chain_false_reference() -> None:
    sk = Skeleton.from_arrays(["h"], [-1], joint_kinds="hinge", joint_axis=[[0, 1, 0]])
    theta = np.linspace(0, 9.0, 200)  # past pi, 2 pi, 3 pi
    mats = Rotation.from_rotvec(theta[:, None] * [0, 1, 0]).as_matrix()[:, None]
    assert_allclose(joint_angles_from_local(sk, mats, frame="joint")[:, 0, 0], theta, atol=1e-9)
    # chain=False: every entry nearest its own reference
    ref = np.zeros((200, 1, 3))
    ref[:, 0, 0] = theta + 0.5
    got = joint_angles_from_local(sk, mats, frame="joint", reference=ref, chain=False)
    assert_allclose(got[:, 0, 0], theta, atol=1e-9)
    ref[:, 0, 0] = theta + 2 * np.pi - 0.1
    got = joint_angles_from_local(sk, mats, frame="joint", reference=ref, chain=False)
    assert_allclose(got[:, 0, 0], theta + 2 * np.pi, atol=1e-9)


def test_partial_dof_joint_never_takes_the_other_branch() -> None:
    """A BVH joint with Z and X channels only: the other branch would need a non-zero Y, so only 2 pi moves."""
    sk = Skeleton.from_arrays(["j"], [-1], euler_orders="ZXY", dof_mask=[[True, False, True]])
    t = np.linspace(0, 1, 50)
    pose = np.stack([2.9 + 0.5 * t, np.zeros_like(t), 3.0 * t], -1)  # x runs past pi
    mats = scipy_matrix(pose, "ZXY")[:, None]
    got = joint_angles_from_local(sk, mats, frame="joint")[:, 0]
    assert np.all(got[:, 1] == 0)
    assert_allclose(scipy_matrix(got, "ZXY"), mats[:, 0], atol=1e-9)
    assert np.abs(np.diff(got, axis=0)).max() < 0.1


@pytest.mark.parametrize("batch", [(), (5,), (2, 3)])
def test_batch_shapes_and_joint_selection(batch: tuple[int, ...]) -> None:
    sk = kinds_rig()
    rng = np.random.default_rng(9)
    pose = np.where(sk.dof_mask, rng.uniform(-1, 1, (*batch, 5, 3)), 0.0)
    pfb = forward_kinematics(sk, pose).parent_from_bone
    got = joint_angles_from_local(sk, pfb)
    assert got.shape == (*batch, 5, 3)
    assert_allclose(forward_kinematics(sk, got).parent_from_bone, pfb, atol=1e-11)
    near = joint_angles_from_local(sk, pfb, reference=pose, chain=False)
    assert_allclose(near, pose, atol=1e-11)  # each entry nearest its reference: the pose itself
    sub = joint_angles_from_local(sk, pfb[..., [3, 1], :, :], joints=["ball", "hinge"],
                                  reference=pose[..., [3, 1], :], chain=False)
    assert_allclose(sub, pose[..., [3, 1], :], atol=1e-11)


def test_bad_input() -> None:
    sk = kinds_rig()
    with pytest.raises(InvalidInputError, match="local must have shape"):
        joint_angles_from_local(sk, np.zeros((3, 4, 3, 3)))
    with pytest.raises(InvalidInputError, match="frame must be"):
        joint_angles_from_local(sk, np.tile(np.eye(3), (5, 1, 1)), frame="world")
    with pytest.raises(InvalidInputError, match="no joint named"):
        joint_angles_from_local(sk, np.eye(3)[None], joints=["nope"])
    bad = np.tile(np.eye(3), (5, 1, 1))
    bad[0, 0, 0] = np.nan
    with pytest.raises(InvalidInputError, match="finite"):
        joint_angles_from_local(sk, bad)


def test_motion_resample_of_hinges_and_pistons() -> None:
    """Motion.sample goes through the same conversion: a hinge about y and a piston interpolate their values."""
    from animkit.rig.motion import Motion

    sk = Skeleton.from_arrays(["h", "p"], [-1, 0], [[0, 0, 0], [0, 1, 0]], joint_kinds=["hinge", "piston"],
                              joint_axis=[[0, 1, 0], [0, 0, 1]])
    rot = np.zeros((3, 2, 3))
    rot[:, 0, 0] = [0.0, 2.5, 4.0]  # past pi
    rot[:, 1, 0] = [0.0, 0.2, -0.1]
    m = Motion.from_arrays(sk, rot, frame_time=0.5)
    r, _ = m.sample([0.25, 0.5, 0.75])
    assert_allclose(r[:, 0, 0], [1.25, 2.5, 3.25], atol=1e-12)
    assert_allclose(r[:, 1, 0], [0.1, 0.2, 0.05], atol=1e-12)
    assert np.all(r[:, :, 1:] == 0)


@pytest.mark.parametrize("seed", range(3))
def test_unwrap_on_jumping_columns_equals_numpy(seed: int) -> None:
    """The continuity rule's unwrap runs numpy's only on columns with a step of pi or more: the same values."""
    from animkit.rig.angles import _unwrap

    rng = np.random.default_rng(seed)
    x = np.cumsum(rng.normal(scale=0.3, size=(200, 7, 3)), axis=0)
    x[:, 2] = (x[:, 2] + np.pi) % (2 * np.pi) - np.pi  # wrapped columns jump by 2 pi
    x[50:, 4, 1] += 2 * np.pi
    x[:, 5] = 0.0  # constant columns
    got = _unwrap(x)
    assert_allclose(got, np.unwrap(x, axis=0), rtol=0, atol=0)
    assert _unwrap(x[:1]).shape == (1, 7, 3)


def test_joint_rotations_of_a_bvh_rig_are_the_local_rotations() -> None:
    """With identity rest rotations and axes (BVH) R_joint is parent_from_bone's rotation, equal to scipy's."""
    sk = Skeleton.from_arrays(["a", "b"], [-1, 0], [[0, 0, 0], [0, 1, 0]], euler_orders=["ZXY", "YXZ"])
    pose = np.random.default_rng(1).uniform(-3, 3, (40, 2, 3))
    got = joint_rotations(sk, pose)
    for j, o in enumerate(sk.euler_orders):
        want = Rotation.from_euler(o, pose[:, j][:, list(euler_angle_index(o))]).as_matrix()
        assert_allclose(got[:, j], want, atol=1e-12)
