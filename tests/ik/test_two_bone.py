"""Analytic two-bone IK: the lecture rig's FK reaches the targets, knee hints, hinges, degenerate input, shapes."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from _helpers import central_difference
from animkit.characters import humanoid_skeleton
from animkit.errors import InvalidInputError
from animkit.ik import solve_two_bone, two_bone_ik
from animkit.rig import Skeleton, forward_kinematics
from animkit.transforms import quat_rotate


def lecture_leg() -> Skeleton:
    """Thigh 0.45, shin 0.42 pointing down, a 0.15 foot pointing forward (+z), hip at (0.1, 1, 0)."""
    return Skeleton.from_lecture([dict(name="thigh", extent=(0, -0.45, 0)),
                                  dict(name="shin", parent="thigh", extent=(0, -0.42, 0)),
                                  dict(name="foot", parent="shin", extent=(0, 0, 0.15))], base=(0.1, 1.0, 0.0))


def apply(res, a, b, c):
    """Positions after the documented application order: mid rotation about b first, then root rotation about a."""
    c1 = b + quat_rotate(res.mid_rotation, c - b)
    return a + quat_rotate(res.root_rotation, b - a), a + quat_rotate(res.root_rotation, c1 - a)


def test_hand_worked_right_angle():
    # unit bones, chain straight along +x; target at distance sqrt(2): the knee's interior angle is 90 degrees
    a, b, c = np.zeros(3), np.array([1.0, 0, 0]), np.array([2.0, 0, 0])
    target = np.array([1.0, 1.0, 0.0])
    res = two_bone_ik(a, b, c, target, pole=[0.0, -5.0, 0.0])
    assert res.reached
    assert_allclose(res.tip, target, atol=1e-12)
    # knee on the pole's side of the root-target line: the 90-degree corner is at (1, 0, 0)
    assert_allclose(res.mid, [1.0, 0.0, 0.0], atol=1e-12)
    res2 = two_bone_ik(a, b, c, target, pole=[0.0, 5.0, 0.0])
    assert_allclose(res2.mid, [0.0, 1.0, 0.0], atol=1e-12)
    assert_allclose(apply(res2, a, b, c), (res2.mid, res2.tip), atol=1e-12)


def test_lecture_fk_reaches_targets_keeps_foot_and_follows_pole(rng):
    leg = lecture_leg()
    F = 500
    pose = rng.uniform(-1.0, 1.0, (F, 3, 3))
    fk = forward_kinematics(leg, pose)
    hip = fk.positions[:, 0]
    d = rng.normal(size=(F, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    target = hip + d * rng.uniform(0.05, 0.86, (F, 1))  # inside [|l1 - l2|, l1 + l2] = [0.03, 0.87]
    pole = hip + rng.normal(size=(F, 3))
    sol = solve_two_bone(leg, pose, ("thigh", "shin", "foot"), target, pole=pole)
    assert sol.reached.all()
    fk2 = forward_kinematics(leg, sol.pose)  # the rig's own FK, independent of the solver's arithmetic
    assert_allclose(fk2.positions[:, 2], target, atol=1e-12)
    assert_allclose(sol.tip, target, atol=1e-12)
    # the foot keeps its world orientation, so its tip moves with the ankle only
    assert_allclose(fk2.local_from_bone[:, 2, :3, :3], fk.local_from_bone[:, 2, :3, :3], atol=1e-12)
    # the knee lies in the pole's half-plane
    m = (target - hip) / np.linalg.norm(target - hip, axis=1, keepdims=True)
    k = fk2.positions[:, 1] - hip
    k -= np.sum(k * m, axis=1, keepdims=True) * m
    p = pole - hip
    p -= np.sum(p * m, axis=1, keepdims=True) * m
    cos = np.sum(k * p, axis=1) / np.linalg.norm(k, axis=1) / np.linalg.norm(p, axis=1)
    bent = np.minimum(np.linalg.norm(k, axis=1), np.linalg.norm(p, axis=1)) >= 0.05 * 0.87
    assert bent.mean() > 0.8
    assert_allclose(cos[bent], 1.0, atol=1e-9)
    # bone lengths are kept
    assert_allclose(np.linalg.norm(fk2.positions[:, 1] - hip, axis=1), 0.45, atol=1e-12)


def test_without_pole_the_knee_keeps_its_bend_plane_and_side(rng):
    a = np.zeros(3)
    b = np.array([0.0, -0.5, 0.1])  # knee forward of the hip-ankle line
    c = np.array([0.0, -1.0, 0.0])
    res = two_bone_ik(a, b, c, [0.0, -0.9, 0.0])
    normal0 = np.cross(b - a, c - b)
    normal1 = np.cross(res.mid - a, res.tip - res.mid)
    assert np.dot(normal0, normal1) > 0  # same bending sense
    assert res.mid[2] > 0.1  # bends further forward, not backwards
    assert abs(res.mid[0]) < 1e-12  # stays in its plane


def test_straightening_leg_does_not_spin_about_its_axis():
    # the knee hint is the current knee; as the leg straightens the swivel fades out instead of flipping
    a = np.zeros(3)
    bends = np.linspace(0.3, 1e-6, 200)
    b = np.stack([np.zeros_like(bends), -0.45 * np.cos(bends), 0.45 * np.sin(bends)], axis=1)
    c = b + np.array([0.0, -0.42, 0.0])
    t = c + np.array([0.0, 0.002, 0.001])
    pole = b + np.array([0.0, 0.0, 1e-9])  # the pole is at the knee, on the axis when straight
    res = two_bone_ik(a, b, c, t, pole=pole)
    # consecutive root rotations stay close: no half-turn about the leg between frames
    d = np.abs(np.sum(res.root_rotation[1:] * res.root_rotation[:-1], axis=1))
    assert np.all(2 * np.degrees(np.arccos(np.clip(d, 0, 1))) < 2.0)
    assert_allclose(res.tip, t, atol=1e-12)


def test_target_at_current_tip_is_the_identity(rng):
    a, b, c = rng.normal(size=(3, 20, 3))
    res = two_bone_ik(a, b, c, c, pole=b)
    assert_allclose(np.abs(res.root_rotation[:, 3]), 1.0, atol=1e-12)
    assert_allclose(np.abs(res.mid_rotation[:, 3]), 1.0, atol=1e-12)
    assert_allclose(res.tip, c, atol=1e-12)


def test_tip_follows_target_with_unit_jacobian(rng):
    a, b, c = np.zeros(3), np.array([0.0, -0.45, 0.05]), np.array([0.0, -0.87, 0.1])
    x0 = np.array([0.1, -0.7, 0.2])
    jac = central_difference(lambda x: two_bone_ik(a, b, c, x, pole=[0, 0, 1.0]).tip, x0, h=1e-6)
    assert_allclose(jac, np.eye(3), atol=1e-7)


def test_knee_angle_is_the_law_of_cosines_and_its_derivative(rng):
    l1, l2 = 0.45, 0.42
    a, b, c = np.zeros(3), np.array([0.0, -l1, 0.0]), np.array([0.0, -l1, l2])

    def interior(dist: np.ndarray) -> np.ndarray:
        res = two_bone_ik(a, b, c, np.array([0.0, -float(dist[0]), 0.0]))
        u, w = a - res.mid, res.tip - res.mid
        return np.array([np.arccos(np.dot(u, w) / np.linalg.norm(u) / np.linalg.norm(w))])

    for d in (0.2, 0.5, 0.8):
        beta = np.arccos((l1 * l1 + l2 * l2 - d * d) / (2 * l1 * l2))
        assert_allclose(interior(np.array([d])), [beta], atol=1e-12)
        numeric = central_difference(interior, np.array([d]), h=1e-6)
        assert_allclose(numeric[0, 0], d / (l1 * l2 * np.sin(beta)), rtol=1e-6)


def test_out_of_reach_stretches_towards_target_and_reports_it():
    a, b, c = np.zeros(3), np.array([1.0, 0, 0]), np.array([1.0, 1.0, 0])
    res = two_bone_ik(a, b, c, [0.0, 5.0, 0.0])
    assert not res.reached
    assert_allclose(res.tip, [0.0, 2.0, 0.0], atol=1e-12)  # fully stretched along the ray
    res = two_bone_ik(a, np.array([1.0, 0, 0]), np.array([1.0, 0.5, 0]), [0.1, 0.0, 0.0])  # closer than 1 - 0.5
    assert not res.reached
    assert_allclose(np.linalg.norm(res.tip), 0.5, atol=1e-12)


@pytest.mark.parametrize("case", ["straight", "folded", "target_at_root", "zero_bone", "pole_on_axis"])
def test_degenerate_input_gives_finite_output(case):
    a = np.zeros(3)
    b = np.array([0.0, -1.0, 0.0])
    c = np.array([0.0, -2.0, 0.0])
    t = np.array([0.3, -1.5, 0.2])
    pole = np.array([0.0, 0.0, 1.0])
    if case == "folded":
        c = np.zeros(3)
    elif case == "target_at_root":
        t = np.zeros(3)
    elif case == "zero_bone":
        c = b.copy()
    elif case == "pole_on_axis":
        pole = t * 2
    res = two_bone_ik(a, b, c, t, pole=pole)
    for arr in (res.root_rotation, res.mid_rotation, res.mid, res.tip):
        assert np.isfinite(arr).all()
    assert_allclose(np.linalg.norm(res.root_rotation), 1.0, atol=1e-12)
    assert_allclose(np.linalg.norm(res.mid - a), 1.0, atol=1e-12)  # the thigh keeps its length
    if case == "straight":
        assert res.reached
        assert_allclose(res.tip, t, atol=1e-12)
        assert res.mid[2] > 0  # bent towards the pole (+z)


@pytest.mark.parametrize("batch", [(), (5,), (2, 3)])
def test_batch_shapes(batch, rng):
    a = rng.normal(size=(*batch, 3))
    b = a + np.array([0.0, -0.5, 0.0])
    c = b + np.array([0.0, -0.5, 0.1])
    t = a + np.array([0.1, -0.8, 0.1])
    res = two_bone_ik(a, b, c, t, pole=a + np.array([0, 0, 1.0]))
    assert res.root_rotation.shape == (*batch, 4)
    assert res.tip.shape == (*batch, 3)
    assert res.reached.shape == batch
    assert_allclose(res.tip, t, atol=1e-12)


def test_hinge_knee_moves_only_its_hinge_angle(rng):
    sk = humanoid_skeleton()
    chain = [sk.index(n) for n in ("thigh_l", "shin_l", "foot_l")]
    F = 200
    pose = np.zeros((F, sk.n_bones, 3))
    pose[:, chain[0]] = rng.uniform(-0.5, 0.5, (F, 3))
    pose[:, chain[1], 0] = rng.uniform(0.2, 1.5, F)
    fk = forward_kinematics(sk, pose)
    target = fk.positions[:, chain[2]] + rng.normal(scale=0.04, size=(F, 3))
    sol = solve_two_bone(sk, pose, chain, target, pole=fk.positions[:, chain[1]] + [0.0, 0.0, 0.3])
    fk2 = forward_kinematics(sk, sol.pose)
    err = np.linalg.norm(fk2.positions[:, chain[2]] - target, axis=1)
    assert sol.reached.mean() > 0.6
    assert err[sol.reached].max() < 1e-12
    hip = fk.positions[:, chain[0]]
    reach = 0.41 + 0.42
    far = np.linalg.norm(target - hip, axis=1) - reach
    assert_allclose(err[~sol.reached], far[~sol.reached], atol=1e-9)  # unreached: fully stretched
    assert np.all(sol.pose[:, chain[1], 1:] == 0)  # a hinge keeps its other components at zero
    others = np.setdiff1d(np.arange(sk.n_bones), chain)
    assert np.array_equal(sol.pose[:, others], pose[:, others])


def test_bad_chains_are_refused():
    leg = lecture_leg()
    pose = np.zeros((3, 3))
    with pytest.raises(InvalidInputError, match="ancestor"):
        solve_two_bone(leg, pose, ("shin", "thigh", "foot"), [0, 0, 0])
    with pytest.raises(InvalidInputError, match="3 joints"):
        solve_two_bone(leg, pose, ("thigh", "foot"), [0, 0, 0])
    hinged = Skeleton.from_arrays(["a", "b", "c"], [-1, 0, 1], [[0, 0, 0], [0, -1, 0], [0, -1, 0]],
                                  joint_kinds=["hinge", "ball", "ball"])
    with pytest.raises(InvalidInputError, match="ball or free"):
        solve_two_bone(hinged, pose, ("a", "b", "c"), [0, 0, 0])
    with pytest.raises(InvalidInputError, match="broadcast"):
        two_bone_ik(np.zeros((2, 3)), np.zeros((3, 3)), np.zeros(3), np.zeros(3))
    with pytest.raises(InvalidInputError, match="finite"):
        two_bone_ik(np.zeros(3), np.zeros(3), np.zeros(3), [np.nan, 0, 0])
