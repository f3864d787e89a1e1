"""IK-driven animation: spline-keyed targets, warm starts, no pose flips, clip output."""

from __future__ import annotations

import numpy as np
import pytest
from _rigs import chain
from numpy.testing import assert_allclose

from animkit.backend import numba_available
from animkit.errors import InvalidInputError
from animkit.ik.animate import animate
from animkit.rig.fk import forward_kinematics
from animkit.splines import make


def _keys():
    t = np.linspace(0, 2, 9)
    vals = np.stack([1.5 * np.cos(np.pi * t), 1.5 + 0.5 * np.sin(np.pi * t), 0.5 * np.sin(2 * np.pi * t)], -1)
    return t, vals


@pytest.mark.parametrize("backend", [pytest.param("numba", marks=pytest.mark.skipif(not numba_available(),
                                                                                    reason="no numba")), "numpy"])
def test_animate_follows_spline_without_flips(backend):
    skel = chain(3, limits_deg=170)
    t, vals = _keys()
    anim = animate(skel, {"c2": {"times": t, "values": vals}}, fps=30, backend=backend)
    assert anim.times.shape == (61,)
    assert_allclose(anim.times[[0, -1]], [0.0, 2.0])
    spline = make("catmull-rom", t, vals)
    assert_allclose(anim.targets["c2"], spline(anim.times))
    assert np.all(anim.result.converged)
    tips = forward_kinematics(skel, anim.poses).tips[:, 2]
    assert_allclose(tips, spline(anim.times), atol=1e-5)
    # temporal coherence: consecutive frames stay close (a flip would jump by ~1 rad or more)
    assert np.abs(np.diff(anim.poses, axis=0)).max() < 0.3


@pytest.mark.skipif(not numba_available(), reason="no numba")
def test_animate_matches_between_backends():
    skel = chain(3, limits_deg=170)
    t, vals = _keys()
    a = animate(skel, {"c2": {"times": t, "values": vals}}, fps=10, backend="numba")
    b = animate(skel, {"c2": {"times": t, "values": vals}}, fps=10, backend="numpy")
    assert_allclose(a.poses, b.poses, atol=1e-6)


def test_animate_clip_and_motion():
    skel = chain(3)
    t, vals = _keys()
    anim = animate(skel, {"c2": {"times": t, "values": vals, "kind": "linear"}}, times=np.linspace(0, 2, 21))
    from animkit.animation import clip_from_poses, sample_pose

    clip = clip_from_poses(anim.skeleton, anim.times, anim.poses, anim.translations, name="ik")
    s = clip.sample(anim.times)
    assert_allclose(np.stack([s[f"bones/c{j}/euler"] for j in range(3)], 1), anim.poses, atol=1e-12)
    assert_allclose(sample_pose(clip, skel, anim.times)[0], anim.poses, atol=1e-12)
    assert anim.motion().rotations.shape == (21, 3, 3)
    # unlimited joints are unwrapped in time: no 2 pi jumps
    assert np.abs(np.diff(anim.poses, axis=0)).max() < np.pi


def test_animate_callable_and_errors():
    skel = chain(2)
    anim = animate(skel, {"c1": lambda tt: np.stack([np.sin(tt), 1.0 + 0 * tt, np.cos(tt) * 0.3], -1)},
                   times=np.linspace(0, 1, 5))
    assert anim.poses.shape == (5, 2, 3)
    with pytest.raises(InvalidInputError, match="times"):
        animate(skel, {"c1": lambda tt: np.zeros((*np.shape(tt), 3))})
    with pytest.raises(InvalidInputError, match="needs 'times'"):
        animate(skel, {"c1": {"values": [[0, 1, 0]]}})
    with pytest.raises(InvalidInputError, match="non-empty"):
        animate(skel, {})


def test_animate_full_turns_stay_continuous():
    from _rigs import one_bone

    skel = one_bone()
    tt = np.linspace(0, 2, 121)  # two full turns of the target around the z axis
    anim = animate(skel, {"bone": lambda t: np.stack([np.sin(2 * np.pi * t), np.cos(2 * np.pi * t),
                                                      0 * t], -1)}, times=tt)
    assert np.all(anim.result.converged)
    assert np.abs(np.diff(anim.poses, axis=0)).max() < 0.2   # no 2 pi jumps, no flips
    assert np.ptp(anim.poses[:, 0]) > 2 * np.pi              # the angle keeps turning past +-pi
