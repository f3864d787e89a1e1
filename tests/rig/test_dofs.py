"""The DoF view of a skeleton and the one FK walk over it: lecture axes, the numpy / numba twins held equal, the
point Jacobian against central differences, the DoF vector layout, and the reach bounds on sampled poses."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.spatial.transform import Rotation

from _helpers import central_difference
from animkit.rig import (
    Skeleton,
    forward_kinematics,
    numba_available,
    parent_from_bone_transforms,
    point_jacobian,
)
from animkit.rig.dofs import ROTATION, SLIDE, TRANSLATION
from rig._rigref import reference_fk

needs_numba = pytest.mark.skipif(not numba_available(), reason="no numba")
KINDS = ("ball", "hinge", "piston", "fixed", "free")
ORDERS = ("XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX", "ZXZ", "XYX", "YZY")


def random_skeleton(seed: int, n: int = 9) -> Skeleton:
    rng = np.random.default_rng(seed)
    parents = [-1] + [int(rng.integers(-1, j)) for j in range(1, n)]
    return Skeleton.from_arrays(
        [f"j{j}" for j in range(n)], parents, rng.normal(size=(n, 3)), rng.normal(size=(n, 3)) * 0.5,
        axes=Rotation.random(n, random_state=seed).as_matrix(),
        rest_rotations=Rotation.random(n, random_state=seed + 1).as_quat(),
        joint_kinds=[str(rng.choice(KINDS)) for _ in range(n)], euler_orders=[str(rng.choice(ORDERS)) for _ in range(n)],
        joint_axis=rng.normal(size=(n, 3)), lower=-rng.uniform(0.5, 2, (n, 3)), upper=rng.uniform(0.5, 2, (n, 3)))


def two_bone() -> Skeleton:
    return Skeleton.from_lecture([dict(name="root", extent=(1, 0, 0)), dict(name="child", parent="root", extent=(0, 1, 0))],
                                 base=(0, 0, 1))


def test_lecture_axes_as_they_stand_when_each_rotation_acts():
    """Root (90, 0, 0) deg, child (0, 90, 0) deg (the lecture's worked example).

    The root's axes come from the parallel fallback (x = e_z): its x axis is (0, 0, 1) through the base (0, 0, 1).
    The child sits at (0, 1, 1); ZYX order lists z, y, x: z with x and y undone is the parent frame's z, (0, 0, 1);
    y with x undone is the frame after Rz(0), turned by the root: (-1, 0, 0); x through the full frame is
    R_root Ry(90) e_x = (0, 0, -1).
    """
    sk = two_bone()
    fk = forward_kinematics(sk, np.deg2rad([[90, 0, 0], [0, 90, 0]]), dofs=True)
    m = sk.dofs
    assert m.names_of_dofs == ("root.z", "root.y", "root.x", "child.z", "child.y", "child.x")
    assert_allclose(fk.dof_axes[2], [0, 0, 1], atol=1e-12)
    assert_allclose(fk.dof_pivots[:3], np.tile([0, 0, 1], (3, 1)), atol=1e-12)
    assert_allclose(fk.dof_axes[3:], [[0, 0, 1], [-1, 0, 0], [0, 0, -1]], atol=1e-12)
    assert_allclose(fk.dof_pivots[3:], np.tile([0, 1, 1], (3, 1)), atol=1e-12)
    # the lecture's gradient is one product over this output: (axis x (p - r)) . (p - h), h = (0, 0, 1)
    p, h = fk.tips[1], np.array([0.0, 0, 1])
    jac = point_jacobian(fk, [1])[0]                                     # (3, D)
    assert_allclose(jac.T @ (p - h), [0, 0, 0, -1, 0, 1], atol=1e-12)


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("batch", [(), (3,), (40,)])
def test_walk_matches_the_reference_and_its_dofs_the_definition(seed, batch):
    sk = random_skeleton(seed)
    rng = np.random.default_rng(seed)
    pose = rng.uniform(-3, 3, (*batch, sk.n_bones, 3))
    tr = rng.normal(size=(*batch, sk.n_bones, 3))
    fk = forward_kinematics(sk, pose, tr, dofs=True, backend="numpy")
    assert_allclose(fk.local_from_bone, reference_fk(sk, pose, tr), atol=1e-10)
    m = sk.dofs
    assert fk.dof_axes.shape == (*batch, m.n_dofs, 3)
    assert_allclose(np.linalg.norm(fk.dof_axes, axis=-1), 1.0, atol=1e-12)
    # a pivot is on its joint: the joint origin for rotations and slides, the parent's origin for translations
    par = np.asarray(sk.parents)[m.joint]
    origin = np.where((m.kind == TRANSLATION)[:, None],
                      np.where((par >= 0)[:, None], fk.positions[..., np.maximum(par, 0), :], 0.0),
                      fk.positions[..., m.joint, :])
    moved = (m.kind == SLIDE)[:, None]  # a piston's pivot is its origin before it slides
    assert_allclose(np.where(moved, 0.0, fk.dof_pivots), np.where(moved, 0.0, origin), atol=1e-10)
    # parent_from_bone is the same walk without chaining
    ref_local = np.linalg.solve(np.where((np.asarray(sk.parents) >= 0)[:, None, None],
                                         fk.local_from_bone[..., np.maximum(sk.parents, 0), :, :], np.eye(4)),
                                fk.local_from_bone)
    assert_allclose(parent_from_bone_transforms(sk, pose, tr), ref_local, atol=1e-9)


@needs_numba
@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("n", [1, 5, 70])
@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_numba_twin_equals_the_numpy_walk(seed, n, dtype):
    """The compiled walk (animkit.rig.kernels) and the generated numpy walk: frames, DoF axes and pivots."""
    sk = random_skeleton(seed)
    rng = np.random.default_rng(seed)
    pose = rng.uniform(-3, 3, (n, sk.n_bones, 3)).astype(dtype)
    tr = rng.normal(size=(n, sk.n_bones, 3)).astype(dtype)
    for t in (None, tr):
        a = forward_kinematics(sk, pose, t, dofs=True, backend="numpy")
        b = forward_kinematics(sk, pose, t, dofs=True, backend="numba")
        tol = 1e-12 if dtype == np.float64 else 2e-4
        for x, y in ((a.local_from_bone, b.local_from_bone), (a.dof_axes, b.dof_axes), (a.dof_pivots, b.dof_pivots)):
            assert x.dtype == y.dtype == dtype
            assert_allclose(x, y, atol=tol * (1 + np.abs(x).max()))


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("n", [1, 5, 40])
@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_fk_by_levels_equals_the_walk(seed, n, dtype, monkeypatch):
    """The joint-vectorized form (every joint's parent_from_bone, then one product per depth) and the generated
    walk, on Python floats and on batch-last rows, give the same frames; its parent_from_bone is the walk's."""
    import animkit.rig._fk_numpy as fkn

    sk = random_skeleton(seed)
    rng = np.random.default_rng(seed)
    pose = rng.uniform(-3, 3, (n, sk.n_bones, 3)).astype(dtype)
    tr = rng.normal(size=(n, sk.n_bones, 3)).astype(dtype)
    tol = 1e-12 if dtype == np.float64 else 2e-5
    for t in (None, tr):
        by_levels = fkn.fk_by_levels(sk.dofs, pose, t, dtype)
        local = fkn.local_transforms(sk.dofs, pose, t, dtype)
        assert by_levels.dtype == local.dtype == dtype
        for small in (0, 100):  # the walk on batch-last rows, then on Python floats
            monkeypatch.setattr(fkn, "SMALL", small)
            walk = fkn.walk(sk.dofs, pose, t, dtype)[0]
            assert_allclose(by_levels, walk, atol=tol * (1 + np.abs(walk).max()))
            assert_allclose(local, fkn.walk(sk.dofs, pose, t, dtype, chain=False)[0], atol=tol * 10)
        assert_allclose(by_levels, reference_fk(sk, pose.astype(float), None if t is None else t.astype(float)),
                        atol=tol * 10 * (1 + np.abs(walk).max()))
    # forward_kinematics takes this form for a few poses without DoF outputs, and the walk above LEVELS_MAX
    assert fkn.by_levels(n, sk.n_bones, dtype) == (n > 1)
    assert not fkn.by_levels(fkn.LEVELS_MAX[dtype] + 1, sk.n_bones, dtype)


@pytest.mark.parametrize("seed", range(4))
def test_point_jacobian_matches_central_differences(seed):
    sk = random_skeleton(seed, n=7)
    rng = np.random.default_rng(seed)
    pose = rng.uniform(-2, 2, (sk.n_bones, 3))
    tr = rng.normal(size=(sk.n_bones, 3))
    m = sk.dofs
    q0 = m.q_from_pose(pose, tr)
    bones = np.arange(sk.n_bones)

    def tips(q):
        p, t = m.pose_from_q(q, pose, tr)
        return forward_kinematics(sk, p, t).tips

    num = central_difference(tips, q0)                              # (J, 3, D)
    got = point_jacobian(forward_kinematics(sk, pose, tr, dofs=True), bones)
    assert_allclose(got, num, rtol=1e-6, atol=1e-8)


def test_dof_vector_round_trip_and_layout(rng):
    sk = Skeleton.from_arrays(["r", "h", "f", "p", "b"], [-1, 0, 1, 2, 3],
                              joint_kinds=["free", "hinge", "fixed", "piston", "ball"],
                              euler_orders=["XYZ", "ZYX", "ZYX", "ZYX", "ZXZ"])
    m = sk.dofs
    assert m.n_dofs == 3 + 3 + 1 + 1 + 3
    assert list(m.kind) == [TRANSLATION] * 3 + [ROTATION] * 4 + [SLIDE] + [ROTATION] * 3
    assert m.names_of_dofs[:7] == ("r.tx", "r.ty", "r.tz", "r.x", "r.y", "r.z", "h.x")
    assert list(m.axis[-3:]) == [2, 0, 2] and list(m.source[-3:] - 12) == [0, 1, 2]  # ZXZ: sequence order
    pose, tr = rng.normal(size=(2, 5, 3)), rng.normal(size=(2, 5, 3))
    q = m.q_from_pose(pose, tr)
    p2, t2 = m.pose_from_q(q, pose, tr)
    assert_allclose(p2, pose)
    assert_allclose(t2, tr)
    # the skeleton caches its DoF view on itself (frozen dataclass, no global cache)
    assert sk.dofs is m and "dofs" in sk.__dict__


def test_reach_bounds_hold_on_sampled_poses(rng):
    sk = Skeleton.from_lecture([dict(name="a", extent=(0, 1.0, 0)), dict(name="b", parent="a", extent=(0, 0.3, 0)),
                                dict(name="c", parent="b", extent=(0.2, 0, 0.1), joint="hinge")])
    origin, lo, hi = sk.dofs.reach
    assert_allclose(hi, [1.0, 1.3, 1.3 + np.hypot(0.2, 0.1)])
    assert_allclose(lo[:2], [1.0, 0.7])  # a rod of 1 and one of 0.3 fold to no less than 0.7
    tips = forward_kinematics(sk, rng.uniform(-np.pi, np.pi, (4000, 3, 3))).tips
    d = np.linalg.norm(tips - origin, axis=-1)
    assert np.all(d <= hi + 1e-12) and np.all(d >= lo - 1e-12)
    assert d[:, 1].min() < 0.72 and d[:, 1].max() > 1.28  # the bounds are tight on this chain
    for a, b in ((0, 2), (0, 1), (1, 2)):
        bound = sk.dofs.tip_distance_bound(a, b)
        sep = np.linalg.norm(tips[:, a] - tips[:, b], axis=-1)
        assert np.all(sep <= bound + 1e-12) and sep.max() > 0.97 * bound, (a, b)
    assert_allclose(sk.dofs.tip_distance_bound(0, 1), 0.3)  # b's origin is a's tip: only b's rod parts them
    assert sk.dofs.tip_distance_bound(1, 1) == 0.0


def test_large_rig_generated_walk(rng):
    """A 400-joint tree: the generated straight-line code (names reused after each value dies) stays exact."""
    n = 400
    parents = [-1] + [int(rng.integers(max(0, j - 5), j)) for j in range(1, n)]
    sk = Skeleton.from_arrays([f"j{j}" for j in range(n)], parents, rng.normal(size=(n, 3)))
    pose = rng.uniform(-1, 1, (20, n, 3))
    assert_allclose(forward_kinematics(sk, pose, backend="numpy").local_from_bone, reference_fk(sk, pose), atol=1e-9)


@pytest.mark.parametrize("seed", range(5))
def test_bounds_hold_on_random_rigs(seed):
    """Reach and tip-distance bounds on random trees of every joint kind (pistons within their limits): no
    sampled pose breaks them."""
    sk = random_skeleton(seed, n=8)
    rng = np.random.default_rng(seed)
    lo_l, hi_l = np.asarray(sk.lower), np.asarray(sk.upper)
    pose = np.where(np.array([k == "piston" for k in sk.joint_kinds])[:, None],
                    lo_l + (hi_l - lo_l) * rng.random((3000, sk.n_bones, 3)), rng.uniform(-4, 4, (3000, sk.n_bones, 3)))
    tips = forward_kinematics(sk, pose).tips
    origin, lo, hi = sk.dofs.reach
    d = np.linalg.norm(tips - origin, axis=-1)
    assert np.all(d <= hi + 1e-9) and np.all(d >= lo - 1e-9)
    for a in range(sk.n_bones):
        for b in range(sk.n_bones):
            bound = sk.dofs.tip_distance_bound(a, b)
            assert np.all(np.linalg.norm(tips[:, a] - tips[:, b], axis=-1) <= bound + 1e-9), (a, b)
