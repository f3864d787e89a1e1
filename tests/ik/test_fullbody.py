"""Full-body IK on the 31-joint CMU skeleton (real BVH data): two hands and both feet as handles at once."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

import animkit.ik as ik
from _helpers import DATA
from animkit.ik import IKStatus
from animkit.io.bvh import read_bvh
from animkit.rig.fk import forward_kinematics

pytestmark = pytest.mark.usefixtures("both_backends")  # every test: numpy, then numba

HANDLES = ("LeftHand", "RightHand", "LeftFoot", "RightFoot")


@pytest.fixture(scope="module")
def cmu():
    return read_bvh(DATA / "bvh" / "cmu_02_01.bvh")


@pytest.mark.parametrize("frame", [120, 300])
def test_full_body_four_handles_reach_mocap_pose(cmu, frame):
    """Targets = tips of the hands and feet in a real mocap frame (root translation at rest); solved from rest."""
    sk = cmu.skeleton
    names = list(sk.names)
    tips = forward_kinematics(sk, cmu.motion.rotations[frame]).tips
    size = float(np.ptp(forward_kinematics(sk, np.zeros((sk.n_bones, 3))).tips, axis=0).max())
    handles = {n: tips[names.index(n)] for n in HANDLES}
    res = ik.solve(sk, handles)
    assert res.status == IKStatus.CONVERGED and res.converged
    assert np.isfinite(res.pose).all()
    for n in HANDLES:
        assert np.linalg.norm(res.tips[names.index(n)] - handles[n]) < 1e-4 * size, n
    # the reported tips are the FK of the returned pose (and root translation)
    again = forward_kinematics(sk, res.pose, res.translations).tips
    assert_allclose(res.tips, again, atol=1e-9 * size)


def test_full_body_weighted_handles_compromise(cmu):
    """An unreachable hand target with weight 4 against a foot target: both errors finite, weighted loss reported."""
    sk = cmu.skeleton
    names = list(sk.names)
    rest_tips = forward_kinematics(sk, np.zeros((sk.n_bones, 3))).tips
    far = rest_tips[names.index("LeftHand")] + np.array([0.0, 500.0, 0.0])
    res = ik.solve(sk, {"LeftHand": {"target": far, "weight": 4.0},
                        "RightFoot": rest_tips[names.index("RightFoot")]})
    assert np.isfinite(res.pose).all() and np.isfinite(res.loss)
    # the hand gets as close as the chain allows: strictly closer than at rest
    d_rest = np.linalg.norm(rest_tips[names.index("LeftHand")] - far)
    assert np.linalg.norm(res.tips[names.index("LeftHand")] - far) < d_rest
