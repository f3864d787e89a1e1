"""Loss, the lecture's analytic gradient and the Jacobian: hand-worked lecture cases and central differences."""

from __future__ import annotations

import numpy as np
import pytest
from _rigs import random_rig, two_bone
from numpy.testing import assert_allclose

import animkit.ik as ik
from _helpers import central_difference
from animkit.errors import InvalidInputError
from animkit.rig.fk import forward_kinematics


def test_lecture_gradient_posed():
    """Root (90,0,0) deg, child (0,90,0) deg; child tip = (-1,1,1), p - h = (-1,1,0).

    Root: x axis (0,0,1) through (0,0,1): (x cross (p - r)) . (p - h) = (-1,-1,0).(-1,1,0) = 0; y, z likewise 0.
    Child: r = (0,1,1), p - r = (-1,0,0); x axis (0,0,-1) -> 1, y axis (-1,0,0) -> 0, z axis (0,0,1) -> -1.
    """
    g = ik.gradient_in_current_pose(two_bone(), {"child": [0, 0, 1]}, np.deg2rad([[90, 0, 0], [0, 90, 0]]))
    assert_allclose(g[0], 0.0, atol=1e-12)
    assert_allclose(g[1], [1.0, 0.0, -1.0], atol=1e-12)


def test_lecture_gradient_bind_pose_and_disabled():
    g = ik.gradient_in_current_pose(two_bone(), {"child": [0, 0, 1]})
    assert g[1, 2] < 0
    assert_allclose(g[1] / abs(g[1, 2]), [0.0, 0.0, -1.0], atol=1e-12)
    off = ik.gradient_in_current_pose(two_bone(), {"child": {"target": [0, 0, 1], "enabled": False}},
                                      np.deg2rad([[90, 0, 0], [0, 90, 0]]))
    assert_allclose(off, 0.0)
    off = ik.gradient_in_current_pose(two_bone(), {"child": {"target": [0, 0, 1], "weight": 0.0}})
    assert_allclose(off, 0.0)


def test_loss_value():
    # bind pose: child tip (1,1,1), target (0,0,1): 1/2 |(1,1,0)|^2 = 1
    assert_allclose(ik.loss(two_bone(), {"child": [0, 0, 1]}), 1.0)
    assert_allclose(ik.loss(two_bone(), {"child": {"target": [0, 0, 1], "weight": 3.0}}), 3.0)


@pytest.mark.parametrize("seed", [3, 4, 5, 6])
def test_gradient_and_jacobian_match_central_differences(seed):
    skel = random_rig(seed, n=8)
    rng = np.random.default_rng(seed)
    pose = rng.uniform(-1.5, 1.5, (skel.n_bones, 3))
    bones = [skel.n_bones - 1, int(rng.integers(1, skel.n_bones - 1)), 0]
    handles = {b: {"target": rng.normal(size=3), "weight": w} for b, w in zip(bones, [1.0, 2.5, 0.7])}
    num = central_difference(lambda p: ik.loss(skel, handles, p), pose)
    g = ik.gradient_in_current_pose(skel, handles, pose)
    mask = np.asarray(skel.dof_mask)
    assert_allclose(g[mask], num[mask], rtol=1e-6, atol=1e-8)
    assert_allclose(g[~mask], 0.0)
    def tips(p):
        return forward_kinematics(skel, p, backend="numpy").tips[..., bones, :]

    jn = central_difference(tips, pose)
    ja = ik.jacobian(skel, handles, pose)
    assert ja.shape == (3, 3, skel.n_bones, 3)
    assert_allclose(ja[..., mask], jn[..., mask], rtol=1e-6, atol=1e-8)


def test_orientation_gradient_matches_central_differences(rng):
    skel = random_rig(11, n=6)
    pose = rng.uniform(-1, 1, (skel.n_bones, 3))
    from scipy.spatial.transform import Rotation

    handles = {"b5": {"target": [0.3, 0.2, 0.1], "orientation": Rotation.random(random_state=1).as_quat(),
                      "orientation_weight": 2.0}}
    num = central_difference(lambda p: ik.loss(skel, handles, p), pose)
    g = ik.gradient_in_current_pose(skel, handles, pose)
    mask = np.asarray(skel.dof_mask)
    assert_allclose(g[mask], num[mask], rtol=1e-6, atol=1e-8)


@pytest.mark.parametrize("batch", [(), (5,), (2, 3)])
def test_batch_shapes(batch, rng):
    skel = two_bone()
    pose = rng.uniform(-1, 1, (*batch, 2, 3))
    tgt = rng.normal(size=(*batch, 3))
    g = ik.gradient_in_current_pose(skel, {"child": tgt}, pose)
    assert g.shape == (*batch, 2, 3)
    assert ik.loss(skel, {"child": tgt}, pose).shape == batch
    flat_p = pose.reshape(-1, 2, 3)
    flat_t = tgt.reshape(-1, 3)
    for k in range(flat_p.shape[0]):
        assert_allclose(g.reshape(-1, 2, 3)[k], ik.gradient_in_current_pose(skel, {"child": flat_t[k]}, flat_p[k]))


@pytest.mark.parametrize("bad", [[np.nan, 0, 0], [1e300, 0, 0], [0, np.inf, 0]])
def test_bad_targets_rejected(bad):
    with pytest.raises(InvalidInputError, match="handles"):
        ik.loss(two_bone(), {"child": bad})


def test_bad_handles():
    with pytest.raises(InvalidInputError, match="not in the skeleton"):
        ik.loss(two_bone(), {"elbow": [0, 0, 1]})
    with pytest.raises(InvalidInputError, match="at least one"):
        ik.loss(two_bone(), {})
    with pytest.raises(InvalidInputError, match="out of range"):
        ik.loss(two_bone(), {7: [0, 0, 1]})
    with pytest.raises(InvalidInputError, match=r"shape \(\.\.\., 3\)"):
        ik.loss(two_bone(), {"child": [0, 1]})


def test_gradient_central_differences_on_lecture_rig_with_roll(rng):
    from animkit.rig.skeleton import Skeleton

    skel = Skeleton.from_lecture([
        {"name": "a", "extent": [0.3, 1.0, 0.2], "roll": 0.7},
        {"name": "b", "parent": "a", "extent": [0.0, 0.8, -0.4], "roll": -1.1, "joint": "hinge", "axis": "z"},
        {"name": "c", "parent": "b", "extent": [0.5, 0.1, 0.0], "joint": "piston", "axis": [1, 1, 0]},
        {"name": "d", "parent": "c", "extent": [0.0, 0.0, 0.6], "roll": 2.0},
        {"name": "e", "parent": "a", "extent": [1.0, 0.0, 0.0], "roll": 0.3}], base=[0.1, -0.2, 0.3])
    pose = rng.uniform(-1.2, 1.2, (5, 3))
    handles = {"d": {"target": [0.4, 1.2, -0.3], "weight": 1.5}, "e": [1.0, 0.5, 0.2], "b": [0.0, 1.0, 0.0]}
    num = central_difference(lambda p: ik.loss(skel, handles, p), pose)
    g = ik.gradient_in_current_pose(skel, handles, pose)
    mask = np.asarray(skel.dof_mask)
    assert_allclose(g[mask], num[mask], rtol=1e-6, atol=1e-8)
    assert_allclose(g[~mask], 0.0)
