"""The curve core's structure: the Spline protocol and one derivative type per family, key editing outside the
classes, and numba never imported unless a backend chooses it (checked with ``python -X importtime``).  Import
cycles and private names across packages are checked for every package by ``tests/test_architecture.py``."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from animkit.animation import Channel
from animkit.errors import InvalidInputError
from animkit.splines import (
    AngularVelocity,
    BSpline,
    EasedSpline,
    PiecewiseCubic,
    QuaternionSpline,
    Spline,
    delete_key,
    insert_key,
    make,
    make_rotation,
    move_key,
    wrap_time,
)


def test_numba_is_not_imported_unless_chosen():
    code = """
import numpy as np
from animkit.splines import make, make_rotation
from animkit.animation import Channel, Clip
s = make("natural", np.arange(50.0), np.sin(np.arange(50.0)))
s(np.linspace(0, 49, 200_000)); s(3.3)
r = make_rotation("squad", [0, 1, 2], [[0, 0, 0, 1], [0, 0, 1, 1], [0, 1, 0, 1]])
clip = Clip("c", None, [Channel("a/x", [0, 1], [0.0, 1.0]), Channel("a/rotation", [0, 2], [[0, 0, 0, 1], [1, 0, 0, 0]])])
clip.sample(np.linspace(0, 2, 1000)); r(0.5)
import sys
print("numba" in sys.modules)
"""
    env = {"ANIMKIT_BACKEND": "auto", "PATH": "/usr/bin:/bin"}
    import os

    env = {**os.environ, **env}
    r = subprocess.run([sys.executable, "-X", "importtime", "-c", code], capture_output=True, text=True, env=env,
                       timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stdout.strip() == "False"
    imported = [line.rsplit("|", 1)[-1].strip() for line in r.stderr.splitlines() if "|" in line]
    assert not [m for m in imported if m == "numba" or m.startswith("numba.")]
    assert "animkit.splines.ppoly" in imported  # (the check does see animkit's own imports)


def _families(rng):
    t = np.cumsum(rng.uniform(0.2, 1.0, 6))
    v = rng.normal(size=6)
    return {
        "piecewise": make("natural", t, v),
        "eased": make("eased", t, v, easing="sine-in-out"),
        "bspline-class": BSpline(np.concatenate([[t[0]] * 4, t[2:4], [t[-1]] * 4]), rng.normal(size=6), 3),
        "rotation": make_rotation("squad", t, Rotation.random(6, rng=rng).as_quat()),
    }


def test_every_family_follows_the_spline_protocol_with_one_derivative_type(rng):
    fam = _families(rng)
    expected = {"piecewise": PiecewiseCubic, "eased": EasedSpline, "bspline-class": BSpline,
                "rotation": AngularVelocity}
    for name, s in fam.items():
        assert isinstance(s, Spline), name
        d = s.derivative()
        assert type(d) is expected[name], name
        assert isinstance(d, Spline), name
        q = np.linspace(float(s.knots[0]), float(s.knots[-1]), 9)
        np.testing.assert_allclose(d(q), s(q, 1), rtol=1e-12, atol=1e-12, err_msg=name)
        assert s(q, backend="numpy").shape == (9, *s.value_shape)
        with pytest.raises(InvalidInputError, match="backend must be one of"):
            s(q, backend="gpu")
    assert isinstance(make("linear", [0, 1], [0.0, 1.0]), PiecewiseCubic)
    assert isinstance(make("linear", [0, 1], [0.0, 1.0], easing="quad-in"), EasedSpline)
    assert isinstance(make_rotation("slerp", [0, 1], [[0, 0, 0, 1], [0, 0, 1, 0]]), QuaternionSpline)
    with pytest.raises(InvalidInputError, match="no analytic derivative"):
        fam["rotation"].derivative().derivative()
    assert isinstance(Channel("a/b", [0, 1], [0.0, 1.0]).spline, Spline)


def test_eased_derivative_extrapolates_as_a_curve_of_its_own(rng):
    t = np.array([0.0, 1.0, 2.0])
    for mode in ("hold", "linear", "cycle", "ping-pong"):
        s = make("eased", t, [0.0, 1.0, 0.5], easing="quad-in-out", extrapolate=mode)
        d = s.derivative()
        p = make("natural", t, [0.0, 1.0, 0.5], extrapolate=mode)
        dp = p.derivative()
        q = np.array([-0.7, 2.6, 5.3])
        if mode == "hold":  # the derivative curve holds its own end values (as PiecewiseCubic.derivative)
            np.testing.assert_allclose(d(q), s(np.clip(q, 0, 2), 1))
            np.testing.assert_allclose(dp(q), p(np.clip(q, 0, 2), 1))
        elif mode == "linear":  # continues along its own end slope (the second derivative of s)
            np.testing.assert_allclose(d(q[:1]), s(0.0, 1) + (q[0] - 0.0) * s(0.0, 2))
        else:  # replays its own values (no sign flip on backward ping-pong passes, as PiecewiseCubic.derivative)
            w = wrap_time(q, 0.0, 2.0, mode)
            np.testing.assert_allclose(d(q), s(w, 1), atol=1e-12)
            np.testing.assert_allclose(dp(q), p(w, 1), atol=1e-12)


def test_editing_needs_a_recipe_and_keeps_the_input(rng):
    s = make("catmull-rom", [0.0, 1.0, 2.0, 3.0], [0.0, 1.0, 0.0, 1.0])
    assert s.recipe is not None and s.recipe.kind == "catmull-rom"
    m = move_key(s, 1, value=2.0)
    assert s.keys[1][1] == 1.0 and m.keys[1][1] == 2.0
    assert insert_key(s, 0.5).n_keys == 5 and delete_key(s, 0).n_keys == 3
    for no_recipe in (s.derivative(), PiecewiseCubic([0.0, 1.0], np.zeros((4, 1))),
                      make("eased", [0.0, 1.0], [0.0, 1.0], easing="sine-in").derivative()):
        with pytest.raises(InvalidInputError, match="key editing needs a spline made by make"):
            move_key(no_recipe, 0, value=1.0)
