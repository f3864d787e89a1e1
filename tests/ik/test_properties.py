"""Robustness properties over many random problems (hypothesis, derandomized by the CI profile)."""

from __future__ import annotations

import numpy as np
import pytest
from _rigs import random_rig
from hypothesis import given, settings
from hypothesis import strategies as st

import animkit.ik as ik

pytestmark = pytest.mark.usefixtures("both_backends")  # every test: numpy, then numba

problems = st.fixed_dictionaries({
    "seed": st.integers(0, 10_000),
    "n": st.integers(1, 6),
    "limits": st.booleans(),
    "n_handles": st.integers(1, 3),
    "scale": st.sampled_from([0.0, 0.5, 1.0, 3.0, 50.0]),
    "zero_bones": st.booleans(),
})


def _problem(p):
    skel = random_rig(p["seed"], n=p["n"], limits=p["limits"])
    if p["zero_bones"]:
        from animkit.rig.skeleton import Skeleton

        ext = np.array(skel.extents)
        ext[:: 2] = 0.0
        skel = Skeleton.from_arrays(skel.names, skel.parents, skel.offsets, ext, axes=skel.axes,
                                    rest_rotations=skel.rest_rotations, joint_kinds=skel.joint_kinds,
                                    euler_orders=skel.euler_orders, joint_axis=skel.joint_axis, lower=skel.lower,
                                    upper=skel.upper)
    rng = np.random.default_rng(p["seed"])
    bones = rng.integers(0, p["n"], p["n_handles"])
    handles = [(int(b), rng.normal(size=3) * p["scale"], float(rng.uniform(0, 2))) for b in bones]
    start = rng.uniform(-4, 4, (p["n"], 3))
    return skel, handles, start


def _check(skel, res, start_loss):
    assert np.isfinite(res.pose).all() and np.isfinite(res.loss).all() and np.isfinite(res.tips).all()
    m = np.asarray(skel.dof_mask)
    assert np.all((res.pose >= skel.lower - 1e-12)[..., m]) and np.all((res.pose <= skel.upper + 1e-12)[..., m])
    model = skel.dofs
    full = (model.kind == 0) & (model.lower <= -np.pi) & (model.upper >= np.pi)
    q = model.q_from_pose(res.pose)
    assert np.all(q[..., full] >= -np.pi) and np.all(q[..., full] < np.pi)
    assert np.all(res.loss <= start_loss * (1 + 1e-12) + 1e-300)
    if res.history is not None:
        assert np.all(np.diff(res.history, axis=-1) <= 0)


@settings(max_examples=40)
@given(problems)
def test_dls_robust(p):
    skel, handles, start = _problem(p)
    start_loss = ik.loss(skel, handles, np.clip(start, skel.lower, skel.upper))
    res = ik.solve(skel, handles, start, record_history=True)
    _check(skel, res, start_loss)
    assert res.status in (ik.IKStatus.CONVERGED, ik.IKStatus.UNREACHABLE, ik.IKStatus.MAX_STEPS,
                          ik.IKStatus.STALLED)


@settings(max_examples=15)
@given(problems, st.sampled_from(["gradient", "ccd", "fabrik"]))
def test_other_solvers_robust(p, method):
    skel, handles, start = _problem(p)
    start_loss = ik.loss(skel, handles, np.clip(start, skel.lower, skel.upper))
    opts = {"backtracking": True} if method == "gradient" else {}
    res = ik.solve(skel, handles, start, method=method, record_history=True, steps=60, restarts=1, **opts) \
        if method != "gradient" else ik.solve(skel, handles, start, method=method, record_history=True, steps=60,
                                              **opts)
    _check(skel, res, start_loss)
