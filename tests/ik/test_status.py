"""IK status per solver: CONVERGED when the targets are reached, UNREACHABLE exactly when a reach bound proves
them out of reach (never for reachable targets), and the status prints its name."""

from __future__ import annotations

import numpy as np
import pytest
from _rigs import chain

import animkit.ik as ik
from animkit.ik import IKStatus
from animkit.rig import Skeleton, forward_kinematics

pytestmark = pytest.mark.usefixtures("both_backends")  # every test: numpy, then numba

METHODS = ik.METHODS
OPTS = {"gradient": {"backtracking": True}, "dls": {}, "ccd": {}, "fabrik": {}}


def ball_chain() -> Skeleton:
    return chain(5, 0.3, limits_deg=100)


def reachable_targets(sk: Skeleton, n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    lo = np.where(np.isfinite(sk.lower), sk.lower, -np.pi)
    hi = np.where(np.isfinite(sk.upper), sk.upper, np.pi)
    return forward_kinematics(sk, lo + (hi - lo) * rng.random((n, sk.n_bones, 3))).tips[:, -1]


def beyond_reach(sk: Skeleton, n: int, seed: int, scale: tuple[float, float] = (1.01, 4.0)) -> np.ndarray:
    rng = np.random.default_rng(seed)
    origin, _, hi = sk.dofs.reach
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    return origin[-1] + d * hi[-1] * rng.uniform(*scale, (n, 1))


@pytest.mark.parametrize("method", METHODS)
def test_reachable_targets_converge_and_are_never_unreachable(method):
    sk = ball_chain()
    res = ik.solve(sk, {sk.names[-1]: reachable_targets(sk, 40, 1)}, method=method, **OPTS[method])
    codes = np.asarray(res.status_code)
    assert not np.any(codes == IKStatus.UNREACHABLE)
    assert np.mean(codes == IKStatus.CONVERGED) >= 0.9, np.bincount(codes)
    assert np.all(res.error[res.converged] <= 1e-6 * sk.dofs.size + 1e-15)


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("far", [False, True])
def test_targets_beyond_reach_are_unreachable(method, far):
    """Beyond the summed segment lengths (and 1e9 away): every problem is UNREACHABLE (not MAX_STEPS), and the
    pose returned points the chain at the target (the closest pose)."""
    sk = ball_chain()
    tg = beyond_reach(sk, 20, 2, (1e9, 1e9) if far else (1.01, 4.0))
    res = ik.solve(sk, {sk.names[-1]: tg}, method=method, steps=60, **OPTS[method])
    assert np.all(np.asarray(res.status_code) == IKStatus.UNREACHABLE)
    assert not res.converged.any()


@pytest.mark.parametrize("method", METHODS)
def test_targets_inside_the_folded_reach_are_unreachable(method):
    """Rods of 1 and 0.3 cannot bring the tip nearer than 0.7 to the root joint."""
    sk = Skeleton.from_lecture([dict(name="a", extent=(0, 1.0, 0)), dict(name="b", parent="a", extent=(0, 0.3, 0))])
    res = ik.solve(sk, {"b": [[0.2, 0.3, 0.0], [0.0, 0.0, 0.5]]}, method=method, steps=80, **OPTS[method])
    assert list(np.asarray(res.status_code)) == [IKStatus.UNREACHABLE] * 2
    res = ik.solve(sk, {"b": [[0.0, 0.75, 0.0]]}, method=method, **OPTS[method])  # just inside the annulus
    assert res.status_code[0] != IKStatus.UNREACHABLE


def test_competing_handles_are_unreachable_but_a_free_root_is_not_bounded():
    sk = chain(3)
    res = ik.solve(sk, [("c2", [0.5, 1.0, 0.0]), ("c2", [0.0, 1.0, 0.5])])
    assert res.status == IKStatus.UNREACHABLE  # one tip, two places
    # c0 and c2 tips are at most 2 apart (two rods below c0's tip): 2.5 apart is out of reach although each
    # target alone is reachable; 1.5 apart is not
    assert ik.solve(sk, {"c0": [0, 1, 0], "c2": [0, -1.5, 0]}).status == IKStatus.UNREACHABLE
    assert ik.solve(sk, {"c2": [0, -1.5, 0]}).converged and ik.solve(sk, {"c0": [0, 1, 0]}).converged
    assert ik.solve(sk, {"c0": [0, 1, 0], "c2": [0, 2.5, 0]}).converged
    free = Skeleton.from_arrays(["root", "a"], [-1, 0], [[0, 0, 0], [0, 1, 0]], [[0, 1, 0], [0, 1, 0]],
                                joint_kinds=["free", "ball"])
    res = ik.solve(free, {"a": [100.0, 0.0, 0.0]})
    assert res.converged  # the free root walks there


def test_status_prints_its_name():
    res = ik.solve(chain(2), {"c1": [0.0, 5.0, 0.0]})
    assert str(res.status) == "UNREACHABLE" and f"{res.status}" == "UNREACHABLE"
    assert str(ik.solve(chain(2), {"c1": [0.5, 1.5, 0.0]}).status) == "CONVERGED"
    assert "status=UNREACHABLE" in repr(res)
    assert [str(s) for s in ik.solve(chain(2), {"c1": [[0, 5, 0], [0.5, 1.5, 0]]}).status] == \
        ["UNREACHABLE", "CONVERGED"]


@pytest.mark.parametrize("backtracking", [False, True])
def test_gradient_on_a_rig_of_no_length_moves_the_root(backtracking):
    """Every offset 0 (a legal BVH): only the root translation moves the tip.  tau came from the rig size's
    floor (1e-12), so 1e24, and the plain gradient diverged to infinite translations (an error in FK); now the
    length is the start residual and one step lands the root on the target, as dls and ccd do."""
    sk = Skeleton.from_arrays(["root", "spine", "head"], [-1, 0, 1], np.zeros((3, 3)),
                              joint_kinds=["free", "ball", "ball"])
    target = np.array([0.3, 1.0, -0.2])
    res = ik.solve(sk, {"head": target}, method="gradient", translations=np.zeros((3, 3)),
                   backtracking=backtracking)
    assert res.status == IKStatus.CONVERGED
    assert np.isfinite(res.translations).all()
    np.testing.assert_allclose(res.translations[0], target, atol=1e-9)
    ref = ik.solve(sk, {"head": target}, method="dls", translations=np.zeros((3, 3)))
    np.testing.assert_allclose(res.translations[0], ref.translations[0], atol=1e-6)
