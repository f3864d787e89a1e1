"""TRAC-IK-style random restarts: a stalled DLS solve (joint limits make local minima) is rescued by a restart."""

from __future__ import annotations

import numpy as np
import pytest
from _rigs import chain

import animkit.ik as ik
from animkit.ik import IKStatus
from animkit.rig.fk import forward_kinematics

pytestmark = pytest.mark.usefixtures("both_backends")  # every test: numpy, then numba


def test_restarts_rescue_stalled_solves():
    """300 reachable targets (FK of random in-limit poses) on a planar 6-hinge chain limited to +-100 deg.

    Without restarts at least one solve stalls in a limit-induced local minimum and ends UNREACHABLE; with the
    default restarts every one converges, inside the limits.
    """
    sk = chain(6, 1.0, limits_deg=100, kind="hinge")
    rng = np.random.default_rng(0)
    lo = np.where(np.isfinite(sk.lower), sk.lower, -np.pi)
    hi = np.where(np.isfinite(sk.upper), sk.upper, np.pi)
    q = rng.uniform(lo, hi, size=(300, *lo.shape))  # hinges read component 0 only
    tips = forward_kinematics(sk, q).tips[:, -1]
    handles = {sk.names[-1]: tips}
    plain = ik.solve(sk, handles, restarts=0)
    assert not plain.converged.all()
    # reachable targets (FK of random poses): a solve that gives up is STALLED, never UNREACHABLE
    assert set(np.asarray(plain.status_code)[~plain.converged].tolist()) <= {int(IKStatus.STALLED)}
    res = ik.solve(sk, handles)
    assert res.converged.all()
    assert (res.pose[..., 0] >= sk.lower[:, 0] - 1e-12).all() and (res.pose[..., 0] <= sk.upper[:, 0] + 1e-12).all()
    err = np.linalg.norm(res.tips[:, -1] - tips, axis=-1)
    assert err.max() < 1e-4 * 6
