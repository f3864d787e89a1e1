"""Forward kinematics: the lecture's golden cases, more rigs, batch shapes, backends and dtypes."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.spatial.transform import Rotation

from animkit.errors import InvalidInputError
from animkit.rig import (
    Skeleton,
    bind_pose,
    chain_transforms,
    forward_kinematics,
    local_from_bone_last,
    numba_available,
    parent_from_bone_transforms,
)
from rig._rigref import reference_fk

BACKENDS = ["numpy", pytest.param("numba", marks=pytest.mark.skipif(not numba_available(), reason="no numba"))]


def two_bone(roll0=0.0, roll1=0.0):
    return Skeleton.from_lecture(
        [dict(name="root", extent=(1, 0, 0), roll=roll0), dict(name="child", parent="root", extent=(0, 1, 0), roll=roll1)],
        base=(0, 0, 1))


def test_golden_bind_two_bone():
    """Bind: root extent (1,0,0), child (0,1,0), base (0,0,1): B_root = T(base), B_child = T(base) T(u0)."""
    b = bind_pose(two_bone())
    expect = np.tile(np.eye(4), (2, 1, 1))
    expect[0, :3, 3] = [0, 0, 1]
    expect[1, :3, 3] = [1, 0, 1]
    assert_allclose(b.local_from_bind, expect, atol=1e-15)
    assert_allclose(b.bind_from_local @ b.local_from_bind, np.tile(np.eye(4), (2, 1, 1)), atol=1e-15)


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("batch", [(), (5,), (2, 3), (40,)])
def test_golden_pose_two_bone(backend, batch):
    """Pose (90,0,0) deg on the root, (0,90,0) on the child.

    Root axes come from the parallel fallback: x = e_z, so the root's x-rotation turns about world z:
    P_root = [cols (0,1,0), (-1,0,0), (0,0,1); t (0,0,1)].  The child (axes = identity) turns 90 deg about y
    after that: P_child cols (0,0,-1), (-1,0,0), (0,1,0); t = (0,0,1) + Rz(90)(1,0,0) = (0,1,1).
    """
    sk = two_bone()
    pose = np.broadcast_to(np.deg2rad([[90.0, 0, 0], [0, 90.0, 0]]), (*batch, 2, 3))
    fk = forward_kinematics(sk, pose, backend=backend)
    P = fk.local_from_bone
    assert P.shape == (*batch, 2, 4, 4)
    assert_allclose(P[..., 0, :3, :3], np.broadcast_to(np.column_stack([[0, 1, 0], [-1, 0, 0], [0, 0, 1]]), (*batch, 3, 3)), atol=1e-12)
    assert_allclose(P[..., 0, :3, 3], np.broadcast_to([0, 0, 1], (*batch, 3)), atol=1e-12)
    assert_allclose(P[..., 1, :3, :3], np.broadcast_to(np.column_stack([[0, 0, -1], [-1, 0, 0], [0, 1, 0]]), (*batch, 3, 3)), atol=1e-12)
    assert_allclose(P[..., 1, :3, 3], np.broadcast_to([0, 1, 1], (*batch, 3)), atol=1e-12)
    assert_allclose(P[..., 3, :], np.broadcast_to([0, 0, 0, 1], (*batch, 2, 4)))
    # tips: root tip = child base; child tip = (0,1,1) + R_child (0,1,0) = (0,1,1) + (-1,0,0)
    assert_allclose(fk.tips[..., 0, :], np.broadcast_to([0, 1, 1], (*batch, 3)), atol=1e-12)
    assert_allclose(fk.tips[..., 1, :], np.broadcast_to([-1, 1, 1], (*batch, 3)), atol=1e-12)


def test_roll_hand_derived():
    """Bone extent (0,1,0) with roll 90 deg: x axis becomes (0,0,-1), so pose x = 90 deg turns -90 deg about z."""
    sk = Skeleton.from_lecture([dict(name="b", extent=(0, 1, 0), roll=np.pi / 2)])
    assert_allclose(sk.axes[0][:, 0], [0, 0, -1], atol=1e-15)
    assert_allclose(sk.axes[0][:, 2], [1, 0, 0], atol=1e-15)
    P = forward_kinematics(sk, [[np.pi / 2, 0, 0]]).local_from_bone[0]
    assert_allclose(P[:3, :3], Rotation.from_euler("z", -90, degrees=True).as_matrix(), atol=1e-12)
    assert_allclose(forward_kinematics(sk, [[np.pi / 2, 0, 0]]).tips[0], [1, 0, 0], atol=1e-12)


def scotty_reference(skel, pose):
    """Scotty3D's own formula: angle_axis(z_angle, z) angle_axis(y, y) angle_axis(x, x), T(parent extent)."""
    out = []
    for j in range(skel.n_bones):
        A = skel.axes[j]
        r = (Rotation.from_rotvec(A[:, 2] * pose[j, 2]) * Rotation.from_rotvec(A[:, 1] * pose[j, 1])
             * Rotation.from_rotvec(A[:, 0] * pose[j, 0])).as_matrix()
        m = np.eye(4)
        m[:3, :3] = r
        m[:3, 3] = skel.offsets[j]
        p = skel.parents[j]
        out.append(m if p < 0 else out[p] @ m)
    return np.array(out)


@pytest.mark.parametrize("backend", BACKENDS)
def test_lecture_random_rig_matches_scotty_formula(backend, rng):
    bones = [dict(name="b0", extent=rng.normal(size=3), roll=rng.uniform(-3, 3))]
    for j in range(1, 12):
        bones.append(dict(name=f"b{j}", parent=f"b{int(rng.integers(0, j))}" if j % 5 else None,
                          extent=rng.normal(size=3), roll=rng.uniform(-3, 3)))
    bones[3]["extent"] = (2.0, 0.0, 0.0)  # a parallel-fallback bone
    bones[4]["extent"] = (0.0, 0.0, 0.0)  # a zero-length bone
    sk = Skeleton.from_lecture(bones, base=rng.normal(size=3))
    pose = rng.uniform(-np.pi, np.pi, (12, 3))
    P = forward_kinematics(sk, pose, backend=backend).local_from_bone
    assert_allclose(P, scotty_reference(sk, pose), atol=1e-12)


@pytest.mark.parametrize("backend", BACKENDS)
def test_several_roots_and_base_offset(backend):
    sk = Skeleton.from_lecture(
        [dict(name="l", extent=(0, 1, 0)), dict(name="r", extent=(0, 2, 0)), dict(name="rc", parent="r", extent=(0, 1, 0))],
        base=(1, 2, 3))
    fk = forward_kinematics(sk, np.zeros((3, 3)), backend=backend)
    assert_allclose(fk.positions, [[1, 2, 3], [1, 2, 3], [1, 4, 3]])
    # base_offset: an animatable translation on the roots moves every bone
    off = np.zeros((3, 3))
    off[[0, 1]] = [0.5, 0, 0]
    fk2 = forward_kinematics(sk, np.zeros((3, 3)), translations=off, backend=backend)
    assert_allclose(fk2.positions, [[1.5, 2, 3], [1.5, 2, 3], [1.5, 4, 3]])
    # rotating one root leaves the other in place
    pose = np.zeros((3, 3))
    pose[1, 2] = np.pi / 2  # r about its z (= e_z)
    fk3 = forward_kinematics(sk, pose, backend=backend)
    assert_allclose(fk3.positions[0], [1, 2, 3])
    assert_allclose(fk3.positions[2], [-1, 2, 3], atol=1e-12)


@pytest.mark.parametrize("backend", BACKENDS)
def test_deep_chain(backend, rng):
    n = 300
    sk = Skeleton.from_lecture([dict(name="b0", extent=(0, 1, 0))]
                               + [dict(name=f"b{j}", parent=f"b{j - 1}", extent=(0, 1, 0)) for j in range(1, n)])
    fk = forward_kinematics(sk, np.zeros((n, 3)), backend=backend)
    assert_allclose(fk.tips[-1], [0, n, 0])
    # every joint turns 2*pi/n about z: the chain closes into a regular polygon, tip returns to the base
    pose = np.zeros((n, 3))
    pose[:, 2] = 2 * np.pi / n
    fk = forward_kinematics(sk, pose, backend=backend)
    assert_allclose(fk.tips[-1], [0, 0, 0], atol=1e-9)
    pose = rng.uniform(-0.3, 0.3, (n, 3))
    assert_allclose(forward_kinematics(sk, pose, backend=backend).local_from_bone, reference_fk(sk, pose), atol=1e-9)


def mixed_skeleton(rng):
    J = 9
    q = Rotation.random(J, random_state=1).as_quat()
    q[:3] = [0, 0, 0, 1]
    axes = Rotation.random(J, random_state=2).as_matrix()
    axes[1] = np.eye(3)
    return Skeleton.from_arrays(
        [f"j{j}" for j in range(J)], [-1, 0, 1, 2, 1, 4, -1, 6, 7], rng.normal(size=(J, 3)),
        axes=axes, rest_rotations=q,
        joint_kinds=["free", "ball", "hinge", "piston", "ball", "fixed", "ball", "hinge", "ball"],
        euler_orders=["ZYX", "XYZ", "ZYX", "ZYX", "ZXY", "ZYX", "YZX", "ZYX", "XZY"],
        joint_axis=rng.normal(size=(J, 3)))


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("batch", [(), (5,), (2, 3), (33,)])
@pytest.mark.parametrize("with_t", [False, True])
def test_mixed_kinds_match_reference(backend, batch, with_t, rng):
    sk = mixed_skeleton(rng)
    pose = rng.uniform(-np.pi, np.pi, (*batch, 9, 3))
    tr = rng.normal(size=(*batch, 9, 3)) if with_t else None
    fk = forward_kinematics(sk, pose, tr, backend=backend)
    ref = reference_fk(sk, pose, tr)
    assert fk.local_from_bone.shape == (*batch, 9, 4, 4)
    assert_allclose(fk.local_from_bone, ref, atol=1e-10)
    # parent_from_bone chained equals local_from_bone
    assert_allclose(chain_transforms(sk.parents, fk.parent_from_bone), ref, atol=1e-10)


@pytest.mark.parametrize("backend", BACKENDS)
def test_float32_path(backend, rng):
    sk = mixed_skeleton(rng)
    pose = rng.uniform(-np.pi, np.pi, (50, 9, 3))
    f32 = forward_kinematics(sk, pose.astype(np.float32), backend=backend).local_from_bone
    assert f32.dtype == np.float32
    assert_allclose(f32, reference_fk(sk, pose), atol=2e-5)


@pytest.mark.parametrize("backend", BACKENDS)
def test_quaternion_pose(backend, rng):
    sk = mixed_skeleton(rng)
    sk = Skeleton.from_arrays(sk.names, sk.parents, sk.offsets, axes=sk.axes, rest_rotations=sk.rest_rotations)
    q = Rotation.random(36, random_state=3).as_quat().reshape(4, 9, 4)
    fk = forward_kinematics(sk, q, backend=backend)
    assert_allclose(fk.local_from_bone, reference_fk(sk, q), atol=1e-10)


def test_translation_broadcast(rng):
    sk = mixed_skeleton(rng)
    pose = rng.normal(size=(2, 3, 9, 3))
    tr = rng.normal(size=(9, 3))
    assert_allclose(forward_kinematics(sk, pose, tr).local_from_bone, reference_fk(sk, pose, np.broadcast_to(tr, (2, 3, 9, 3))),
                    atol=1e-10)
    # pose without batch, translations with batch
    out = forward_kinematics(sk, pose[0, 0], rng.normal(size=(4, 9, 3)))
    assert out.local_from_bone.shape == (4, 9, 4, 4)


def test_pose_from_bind_identity_at_rest_and_moves_points(rng):
    sk = two_bone(0.3, -0.7)
    fk = forward_kinematics(sk, np.zeros((2, 3)))
    assert_allclose(fk.pose_from_bind, np.tile(np.eye(4), (2, 1, 1)), atol=1e-12)
    pose = rng.normal(size=(6, 2, 3))
    fk = forward_kinematics(sk, pose)
    # the bind-space tip of the child, moved by pose_from_bind, lands on the posed tip
    bind_tip = np.array([1.0, 1.0, 1.0, 1.0])
    assert_allclose((fk.pose_from_bind[:, 1] @ bind_tip)[:, :3], fk.tips[:, 1], atol=1e-12)


def test_world_from_local():
    sk = two_bone()
    w = np.eye(4)
    w[:3, 3] = [10, 0, 0]
    fk = forward_kinematics(sk, np.zeros((2, 3)), world_from_local=w)
    assert_allclose(fk.world_from_bone[:, :3, 3], [[10, 0, 1], [11, 0, 1]])


def test_parent_from_bone_function(rng):
    sk = mixed_skeleton(rng)
    pose = rng.normal(size=(3, 9, 3))
    assert_allclose(chain_transforms(sk.parents, parent_from_bone_transforms(sk, pose)), reference_fk(sk, pose), atol=1e-10)


def test_chain_transforms_rejects():
    with pytest.raises(InvalidInputError, match="shape"):
        chain_transforms([-1, 0], np.zeros((3, 4, 4)))
    with pytest.raises(InvalidInputError, match="parent"):
        chain_transforms([-1, 2, 0], np.zeros((3, 4, 4)))


def test_fk_rejects_bad_input():
    sk = two_bone()
    with pytest.raises(InvalidInputError, match="pose must have shape"):
        forward_kinematics(sk, np.zeros((3, 3)))
    with pytest.raises(InvalidInputError, match="finite"):
        forward_kinematics(sk, [[np.nan, 0, 0], [0, 0, 0]])
    with pytest.raises(InvalidInputError, match="translations"):
        forward_kinematics(sk, np.zeros((2, 3)), np.zeros((2, 2)))
    with pytest.raises(InvalidInputError, match="broadcast"):
        forward_kinematics(sk, np.zeros((4, 2, 3)), np.zeros((3, 2, 3)))
    with pytest.raises(InvalidInputError, match="backend"):
        forward_kinematics(sk, np.zeros((2, 3)), backend="gpu")


def test_numpy_when_the_environment_says_so(monkeypatch, rng):
    """ANIMKIT_BACKEND=numpy: FK never asks for the compiled kernel (and still gives the reference numbers)."""
    from animkit import backend
    from animkit.rig.fk import FK_KERNEL

    monkeypatch.setenv("ANIMKIT_BACKEND", "numpy")
    calls = []
    real = backend.choose
    monkeypatch.setattr(backend, "choose", lambda k, w, b=None: calls.append(real(k, w, b)) or calls[-1])
    sk = mixed_skeleton(rng)
    pose = rng.normal(size=(20, 9, 3))
    assert_allclose(forward_kinematics(sk, pose).local_from_bone, reference_fk(sk, pose), atol=1e-10)
    assert calls == ["numpy"]
    assert backend.choose(FK_KERNEL, 1e12) == "numpy"


@pytest.mark.parametrize("backend", BACKENDS)
def test_chunk_boundaries(backend, rng, monkeypatch):
    import animkit.rig._fk_numpy as fkn
    import animkit.rig.fk as fkm

    monkeypatch.setattr(fkn, "CHUNK", 7)
    monkeypatch.setattr(fkn, "SMALL", 3)
    monkeypatch.setattr(fkn, "LEVELS_MAX", {np.float64: 0, np.float32: 0})  # the batch-last walk, not by levels
    monkeypatch.setattr(fkm, "_NUMBA_CHUNK", 5)
    monkeypatch.setattr(fkm, "_NUMBA_SMALL", 3)
    sk = mixed_skeleton(rng)
    pose = rng.uniform(-np.pi, np.pi, (53, 9, 3))
    tr = rng.normal(size=(53, 9, 3))
    assert_allclose(forward_kinematics(sk, pose, tr, backend=backend).local_from_bone, reference_fk(sk, pose, tr),
                    atol=1e-10)
    sparse = np.zeros_like(tr)
    sparse[20:30, 3] = tr[20:30, 3]  # translations in a few chunks on one joint only
    sparse[:, 0] = tr[:, 0]
    assert_allclose(forward_kinematics(sk, pose, sparse, backend=backend).local_from_bone,
                    reference_fk(sk, pose, sparse), atol=1e-10)


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("n", [1, 3, 5, 53])
@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_local_from_bone_last_is_fk_batch_last(backend, n, dtype, rng, monkeypatch):
    """local_from_bone_last holds forward_kinematics' values bit for bit, batch axes last, whichever form runs
    (Python floats, by levels, one batch-last chunk or several), for Euler and quaternion poses."""
    import animkit.rig._fk_numpy as fkn

    monkeypatch.setattr(fkn, "SMALL", 2)
    monkeypatch.setattr(fkn, "LEVELS_MAX", {np.float64: 4, np.float32: 4})
    monkeypatch.setattr(fkn, "CHUNK", 16)
    sk = mixed_skeleton(rng)
    pose = rng.uniform(-np.pi, np.pi, (n, 9, 3)).astype(dtype)
    tr = rng.normal(size=(n, 9, 3)).astype(dtype)
    for t in (None, tr):
        want = forward_kinematics(sk, pose, t, backend=backend).local_from_bone
        got = local_from_bone_last(sk, pose, t, backend=backend)
        assert got.shape == (9, 4, 4, n) and got.dtype == want.dtype
        np.testing.assert_array_equal(np.moveaxis(got, -1, 0), want)
        assert_allclose(np.moveaxis(got, -1, 0), reference_fk(sk, pose.astype(float), None if t is None
                                                              else t.astype(float)),
                        atol=1e-10 if dtype == np.float64 else 1e-4)
    grid = pose[: min(n, 4)].reshape(-1, 1, 9, 3)  # batch axes (b, 1) last
    np.testing.assert_array_equal(np.moveaxis(local_from_bone_last(sk, grid, backend=backend), (-2, -1), (0, 1)),
                                  forward_kinematics(sk, grid, backend=backend).local_from_bone)
    q = Rotation.from_rotvec(rng.normal(size=(n * 9, 3))).as_quat().reshape(n, 9, 4)
    np.testing.assert_array_equal(np.moveaxis(local_from_bone_last(sk, q, backend=backend), -1, 0),
                                  forward_kinematics(sk, q, backend=backend).local_from_bone)


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("order", ["ZXZ", "XYX", "YZY"])
def test_proper_euler_orders(backend, order, rng):
    """Proper Euler ball joints take their angles in sequence order: R = R_o0(a0) R_o1(a1) R_o2(a2)."""
    sk = Skeleton.from_arrays(["a", "b"], [-1, 0], [[0, 0, 0], [0, 1, 0]], euler_orders=[order, "ZYX"])
    pose = rng.uniform(-3, 3, (25, 2, 3))
    P = forward_kinematics(sk, pose, backend=backend).local_from_bone
    assert_allclose(P[:, 0, :3, :3], Rotation.from_euler(order, pose[:, 0]).as_matrix(), atol=1e-12)
    assert_allclose(P, reference_fk(sk, pose), atol=1e-12)
    small = forward_kinematics(sk, pose[:3], backend=backend).local_from_bone
    assert_allclose(small, P[:3], atol=1e-12)


def test_proper_euler_motion_round_trip(rng):
    from animkit.rig.motion import Motion

    sk = Skeleton.from_arrays(["a"], [-1], euler_orders="ZXZ")
    rot = rng.uniform(-1, 1, (4, 1, 3))
    rot[:, 0, 1] = np.abs(rot[:, 0, 1]) + 0.2  # away from the proper-Euler singularity
    m = Motion.from_arrays(sk, rot, frame_time=0.1)
    assert_allclose(m.resample(10).rotations, rot, atol=1e-9)
