"""Solvers: the lecture's unreachable case, reachable/unreachable targets, limits, batches, backends."""

from __future__ import annotations

import numpy as np
import pytest
from _rigs import chain, one_bone, random_rig, two_bone
from numpy.testing import assert_allclose

import animkit.ik as ik
from animkit.backend import numba_available
from animkit.errors import InvalidInputError
from animkit.ik import IKStatus
from animkit.rig.fk import forward_kinematics
from animkit.rig.skeleton import Skeleton

pytestmark = pytest.mark.usefixtures("both_backends")  # every test: numpy, then numba

IMPLEMENTED = list(ik.METHODS)


@pytest.mark.parametrize("method", ik.METHODS)
def test_lecture_unreachable_one_bone(method):
    """Extent (0,1,0), target (0,1,1): the tip (0, cos x, sin x) is closest at x = 45 deg; the base stays."""
    skel = one_bone()
    res = ik.solve(skel, {"bone": [0, 1, 1]}, method=method)
    assert abs(np.rad2deg(res.pose[0, 0]) - 45.0) < 0.1
    assert_allclose(res.pose[0, 1:], 0.0, atol=1e-6)
    assert res.status == IKStatus.UNREACHABLE and not res.converged
    fk = forward_kinematics(skel, res.pose)
    assert_allclose(fk.positions[0], [0, 0, 0])  # base unchanged
    assert_allclose(res.tips[0], [0, np.sqrt(0.5), np.sqrt(0.5)], atol=1e-3)


def test_lecture_gradient_fixed_tau_names():
    res = ik.solve(one_bone(), {"bone": [0, 1, 1]}, method="gradient", tau=0.5, steps=500, threshold=1e-12)
    assert abs(np.rad2deg(res.pose[0, 0]) - 45.0) < 0.1
    assert res.steps <= 500


@pytest.mark.parametrize("seed", range(6))
def test_reachable_targets_are_reached(seed):
    skel = random_rig(seed, n=7, limits=True)
    rng = np.random.default_rng(100 + seed)
    lo = np.where(np.isfinite(skel.lower), skel.lower, -np.pi)
    hi = np.where(np.isfinite(skel.upper), skel.upper, np.pi)
    poses = np.where(skel.dof_mask, lo + (hi - lo) * rng.random((20, skel.n_bones, 3)), 0.0)
    tips = forward_kinematics(skel, poses).tips
    size = float(np.linalg.norm(skel.extents, axis=-1).sum() + np.linalg.norm(skel.offsets, axis=-1).sum())
    leaf = skel.n_bones - 1
    other = int(rng.integers(1, leaf))
    res = ik.solve(skel, {leaf: tips[:, leaf], other: tips[:, other]})
    assert res.pose.shape == (20, skel.n_bones, 3)
    assert np.mean(res.error < 1e-4 * size) >= 0.9  # two handles from random starts: allow a rare miss
    ok1 = ik.solve(skel, {leaf: tips[:, leaf]})
    assert np.all(ok1.error < 1e-4 * size), ok1.error
    assert np.all(ok1.converged)
    _check_limits(skel, ok1.pose)


def _check_limits(skel: Skeleton, pose: np.ndarray) -> None:
    m = np.asarray(skel.dof_mask)
    assert np.all((pose >= skel.lower - 1e-12)[..., m])
    assert np.all((pose <= skel.upper + 1e-12)[..., m])


@pytest.mark.parametrize("method", ik.METHODS)
def test_reachable_lecture_arm(method):
    skel = chain(3, limits_deg=150)
    target = forward_kinematics(skel, np.deg2rad([[30, 10, -40], [60, 0, 20], [-45, 30, 10]])).tips[2]
    res = ik.solve(skel, {"c2": target}, method=method, backtracking=True, steps=20000) if method == "gradient" \
        else ik.solve(skel, {"c2": target})
    assert res.converged and res.error < 1e-4 * 3


@pytest.mark.parametrize("method", ik.METHODS)
def test_unreachable_ends_at_closest_point(method):
    skel = chain(3)
    target = np.array([3.0, 4.0, 0.0])  # distance 5 > reach 3: the closest tip is 3 * (0.6, 0.8, 0)
    opts = {"backtracking": True, "steps": 5000} if method == "gradient" else {}
    res = ik.solve(skel, {"c2": target}, method=method, **opts)
    assert res.status == IKStatus.UNREACHABLE
    assert np.linalg.norm(res.tips[2] - 3 * np.array([0.6, 0.8, 0])) < 1e-3
    assert abs(res.error - 2.0) < 1e-3


def test_two_handles_pulling_apart_compromise():
    skel = chain(2, length=1.0)
    a, b = np.array([0.5, 1.5, 0.0]), np.array([-0.5, 1.0, 0.3])
    res = ik.solve(skel, {"c1": {"target": a, "weight": 1.0}, 1: {"target": b, "weight": 3.0}})
    # same bone, weights 1 and 3: the compromise is (a + 3 b) / 4, which is reachable
    assert_allclose(res.tips[1], (a + 3 * b) / 4, atol=1e-5)
    assert res.status == IKStatus.UNREACHABLE  # the handles cannot both be met


def test_handles_as_list_and_indices():
    skel = two_bone()
    t = forward_kinematics(skel, np.deg2rad([[20, 10, 5], [0, 40, 30]])).tips[1]
    r1 = ik.solve(skel, [("child", t)])
    r2 = ik.solve(skel, {1: t})
    assert r1.converged and r2.converged
    assert_allclose(r1.pose, r2.pose)


def test_singular_straight_chain_gradient_zero_then_solved():
    skel = chain(3)
    target = {"c2": [0.0, 1.5, 0.0]}  # on the straight rest chain, closer than the tip
    g = ik.gradient_in_current_pose(skel, target)
    assert np.all(g == 0.0)  # exactly zero: the singular configuration
    for method in ik.METHODS:
        opts = {"backtracking": True, "steps": 5000} if method == "gradient" else {}
        res = ik.solve(skel, target, method=method, **opts)
        assert res.converged, (method, res)
        assert res.error < 1e-4 * 3


@pytest.mark.parametrize("target", [[0, 0, 0], [0, 1, 0], [0, 2, 0]])
def test_target_at_root_and_joints(target):
    skel = chain(3, limits_deg=170)
    res = ik.solve(skel, {"c2": target})
    assert np.isfinite(res.pose).all() and np.isfinite(res.loss)
    _check_limits(skel, res.pose)
    # the tip is at distance 1 from the second joint; it can reach the root's base (two folds) and both joints
    assert res.error < 1e-3, res


def test_zero_length_bones():
    skel = Skeleton.from_lecture([{"name": "a", "extent": [0, 1, 0]}, {"name": "z", "parent": "a", "extent": [0, 0, 0]},
                                  {"name": "b", "parent": "z", "extent": [0, 1, 0]}])
    t = forward_kinematics(skel, np.deg2rad([[30, 0, 20], [10, 20, 30], [40, 0, 0]])).tips[2]
    res = ik.solve(skel, {"b": t})
    assert res.converged
    res = ik.solve(skel, {"z": [5.0, 0, 0]})
    assert np.isfinite(res.pose).all() and res.status == IKStatus.UNREACHABLE


def test_all_bones_zero():
    skel = Skeleton.from_arrays(["a", "b"], [-1, 0], np.zeros((2, 3)), np.zeros((2, 3)))
    for method in IMPLEMENTED:
        res = ik.solve(skel, {"b": [1.0, 0.0, 0.0]}, method=method)
        assert np.isfinite(res.pose).all()
        assert_allclose(res.pose, 0.0)
        assert res.status == IKStatus.UNREACHABLE
        res = ik.solve(skel, {"b": [0.0, 0.0, 0.0]}, method=method)
        assert res.converged


def test_locked_limits_and_bad_limits():
    lim = np.deg2rad(30.0)
    skel = Skeleton.from_lecture([{"name": "a", "extent": [0, 1, 0], "limits": {"x": (lim, lim), "y": (0, 0),
                                                                                 "z": (-1, 1)}},
                                  {"name": "b", "parent": "a", "extent": [0, 1, 0]}])
    res = ik.solve(skel, {"b": [1.0, 1.0, 0.5]}, pose=np.zeros((2, 3)))
    assert res.pose[0, 0] == lim and res.pose[0, 1] == 0.0
    with pytest.raises(InvalidInputError, match="lower"):
        Skeleton.from_lecture([{"name": "a", "extent": [0, 1, 0], "limits": {"x": (1.0, -1.0)}}])


def test_start_pose_clamped_and_angles_wrapped():
    skel = chain(2, limits_deg=90)
    start = np.deg2rad([[170, -200, 0], [0, 0, 95]])
    res = ik.solve(skel, {"c1": [0.5, 1.5, 0.2]}, start, steps=0)
    assert_allclose(res.pose, np.clip(start, skel.lower, skel.upper))
    free = chain(2)
    t = forward_kinematics(free, np.array([[1.0, 0.5, 2.0], [0.2, 1.0, -0.5]])).tips[1]
    res = ik.solve(free, {"c1": t}, np.full((2, 3), 7.0))
    assert np.all(res.pose >= -np.pi) and np.all(res.pose < np.pi)
    assert res.converged


def test_batch_equals_individual_solves(rng):
    skel = chain(4, limits_deg=120)
    poses = rng.uniform(-1, 1, (6, 4, 3))
    tips = forward_kinematics(skel, poses).tips[:, 3]
    batch = ik.solve(skel, {"c3": tips.reshape(2, 3, 3)})
    assert batch.pose.shape == (2, 3, 4, 3) and batch.status_code.shape == (2, 3)
    for k in range(6):
        one = ik.solve(skel, {"c3": tips[k]}, seed=k)
        assert_allclose(batch.pose.reshape(6, 4, 3)[k], one.pose, atol=1e-12)


@pytest.mark.skipif(not numba_available(), reason="no numba")
def test_numpy_and_numba_backends_agree(rng):
    skel = random_rig(21, n=6, limits=True)
    poses = np.where(skel.dof_mask, rng.uniform(-0.3, 0.3, (8, 6, 3)), 0.0)
    tips = forward_kinematics(skel, poses).tips
    h = {5: tips[:, 5], 3: {"target": tips[:, 3], "weight": 0.5}}
    a = ik.solve(skel, h, backend="numpy", restarts=0)
    b = ik.solve(skel, h, backend="numba", restarts=0)
    assert_allclose(a.pose, b.pose, atol=1e-6)
    assert_allclose(a.loss, b.loss, rtol=1e-6, atol=1e-14)
    assert np.array_equal(a.status_code, b.status_code)


def test_orientation_target():
    from scipy.spatial.transform import Rotation

    skel = chain(3)
    pose = np.deg2rad([[20, 10, 30], [40, -20, 10], [10, 30, -20]])
    fk = forward_kinematics(skel, pose)
    r_t = fk.local_from_bone[2, :3, :3]
    res = ik.solve(skel, {"c2": {"target": fk.tips[2], "orientation": Rotation.from_matrix(r_t).as_quat()}})
    assert res.converged
    got = forward_kinematics(skel, res.pose).local_from_bone[2, :3, :3]
    assert_allclose(got, r_t, atol=1e-5)


def test_history_never_increases(rng):
    skel = random_rig(5, n=6, limits=True)
    res = ik.solve(skel, {5: rng.normal(size=(10, 3)) * 2}, record_history=True)
    assert res.history is not None and np.all(np.diff(res.history, axis=-1) <= 0)
    g = ik.solve(skel, {5: rng.normal(size=(4, 3)) * 2}, method="gradient", backtracking=True,
                 record_history=True, steps=150)
    assert np.all(np.diff(g.history, axis=-1) <= 0)


def test_bad_arguments():
    skel = two_bone()
    with pytest.raises(InvalidInputError, match="method"):
        ik.solve(skel, {"child": [0, 0, 1]}, method="newton")
    with pytest.raises(InvalidInputError, match="pose"):
        ik.solve(skel, {"child": [0, 0, 1]}, np.zeros((3, 3)))
    with pytest.raises(InvalidInputError, match="finite"):
        ik.solve(skel, {"child": [np.nan, 0, 1]})
    with pytest.raises(InvalidInputError, match="1e150"):
        ik.solve(skel, {"child": [1e300, 0, 1]})
    with pytest.raises(InvalidInputError, match="tau"):
        ik.solve(skel, {"child": [0, 0, 1]}, method="gradient", tau=-1.0)
    with pytest.raises(InvalidInputError, match="bogus"):
        ik.solve(skel, {"child": [0, 0, 1]}, bogus=1)
    with pytest.raises(InvalidInputError, match="tau"):
        ik.solve(skel, {"child": [0, 0, 1]}, method="dls", tau=0.1)


@pytest.mark.parametrize("method", ["ccd", "fabrik"])
def test_positional_solvers_on_ball_chains(method, rng):
    skel = random_rig(2, n=7, kinds=("ball",))
    poses = rng.uniform(-np.pi, np.pi, (6, 7, 3))
    tips = forward_kinematics(skel, poses).tips[:, 6]
    res = ik.solve(skel, {6: tips}, method=method, record_history=True)
    assert np.mean(res.converged) >= 0.8
    assert np.all(np.diff(res.history, axis=-1) <= 0)
    limited = chain(4, limits_deg=60)
    res = ik.solve(limited, {"c3": rng.normal(size=(4, 3)) * 3}, method=method, steps=100, restarts=1)
    _check_limits(limited, res.pose)
    assert np.isfinite(res.pose).all()


def test_ccd_orientation_and_hinges():
    from scipy.spatial.transform import Rotation

    skel = chain(3)
    pose = np.deg2rad([[20, 10, 30], [40, -20, 10], [10, 30, -20]])
    fk = forward_kinematics(skel, pose)
    res = ik.solve(skel, {"c2": {"target": fk.tips[2], "orientation": Rotation.from_matrix(
        fk.local_from_bone[2, :3, :3]).as_quat()}}, method="ccd", steps=1000, tol=1e-4, rot_tol=1e-4,
        restarts=0)
    assert res.converged
    hinge = chain(3, kind="hinge", limits_deg=120)
    t = forward_kinematics(hinge, np.deg2rad([[30, 0, 0], [-50, 0, 0], [70, 0, 0]])).tips[2]
    res = ik.solve(hinge, {"c2": t}, method="ccd", steps=1000, tol=1e-5, restarts=0)
    assert res.error < 1e-4
