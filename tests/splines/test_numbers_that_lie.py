"""Issue #11, "Numbers that lie": a curve never returns a non-finite value silently.  Overflow raises
InvalidInputError (as the polynomial kinds always did for overflowing coefficients), for every kind, the eased kind,
derivatives, linear extrapolation far from the keys, rotation curves and the packed clip sampler."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.spatial.transform import Rotation

from animkit import backend
from animkit.animation import Channel, Clip
from animkit.errors import InvalidInputError
from animkit.splines import PiecewiseCubic, make, make_rotation, wrap_time
from splines._keys import ALL_KINDS, build

BACKENDS = ["numpy"] + (["numba"] if backend.numba_available() else [])


def test_eased_keys_at_plus_minus_float_max_raise_instead_of_minus_inf():
    # the case: halfway between keys of +-1.7e308 the eased kind returned -inf (the others raise)
    with pytest.raises(InvalidInputError, match="eased spline's key differences overflow float64"):
        make("eased", [0.0, 1.0], [1.7e308, -1.7e308], easing="sine-in-out")
    for kind in ("linear", "natural", "catmull-rom", "hermite"):
        opts = {"tangents": [0.0, 0.0]} if kind == "hermite" else {}
        with pytest.raises(InvalidInputError, match="overflow float64"):
            make(kind, [0.0, 1.0], [1.7e308, -1.7e308], **opts)


def test_eased_overshoot_beyond_float_max_raises():
    s = make("eased", [0.0, 1.0], [1.7e308, 0.0], easing="back-in")  # back-in overshoots above the first key
    with pytest.raises(InvalidInputError, match="eased spline's values overflow float64"):
        s(np.linspace(0.0, 1.0, 11))
    assert np.isfinite(make("eased", [0.0, 1.0], [1e307, 0.0], easing="back-in")(np.linspace(0, 1, 11))).all()


def test_second_derivative_on_a_key_span_of_1e_300_raises():
    t = np.array([0.0, 1e-300, 2e-300])
    s = make("eased", t, [0.0, 1.0, 0.0], easing="sine-in-out")
    q = np.array([0.5e-300, 1.5e-300])
    assert np.isfinite(s(q)).all()
    with pytest.raises(InvalidInputError, match=r"derivative of order 2 overflow float64 .*key span of 1e-300"):
        s(q, nu=2)
    with pytest.raises(InvalidInputError, match="derivative of order 2"):
        s.derivative(2)(q)
    # circ's vertical end is a true infinite slope, still returned as inf (documented), never NaN
    c = make("eased", [0.0, 1.0], [0.0, 1.0], easing="circ-out")
    assert np.isposinf(c(0.0, nu=1))


def test_polynomial_derivative_and_in_range_overflow_raise():
    # finite coefficients whose derivative (3 * 1e308) overflows: raised when the derivative is asked for
    c = np.zeros((4, 1))
    c[0, 0] = 1e308
    s = PiecewiseCubic([0.0, 0.5], c)
    assert np.isfinite(s([0.0, 0.25, 0.5])).all()
    with pytest.raises(InvalidInputError, match="derivative of order 1 overflow float64"):
        s(0.25, nu=1)
    with pytest.raises(InvalidInputError, match="derivative of order 1"):
        s.derivative()
    # a piece whose values overflow between its keys (1e308 * 2^3): refused when it is built
    with pytest.raises(InvalidInputError, match="values overflow float64 between knots"):
        PiecewiseCubic([0.0, 2.0], c)


@pytest.mark.parametrize("kind", ALL_KINDS)
def test_linear_extrapolation_that_overflows_raises(kind, rng):
    t = np.cumsum(rng.uniform(0.2, 1.0, 8))
    v = rng.normal(size=8) * 1e3
    s = build(kind, t, v, extrapolate="linear")
    far = np.array([t[-1] + 1e200, t[0] - 1e200])
    slopes = np.array([s(t[-1], nu=1), s(t[0], nu=1)])
    out = s(far)
    assert np.isfinite(out).all()
    assert_allclose(out, [s(t[-1]) + 1e200 * slopes[0], s(t[0]) - 1e200 * slopes[1]], rtol=1e-12)
    huge = np.array([0.5, 1.79e308, -1.79e308])
    if np.abs(slopes).max() <= 1.0:  # flat ends (step, clamped) or gentle slopes: slope * 1.79e308 stays finite
        assert np.isfinite(s(huge)).all()
        return
    with pytest.raises(InvalidInputError, match=r"linear extrapolation .*overflows float64"):
        s(huge)


def test_wrapping_a_time_whose_distance_overflows_raises():
    with pytest.raises(InvalidInputError, match=r"wrapping \(t - t0\) overflows float64"):
        wrap_time(np.array([1.7e308]), -1.7e308, -1.6e308, "cycle")
    for mode in ("cycle", "ping-pong"):
        s = make("linear", [-1.7e308, -1.6e308], [0.0, 1.0], extrapolate=mode)
        assert np.isfinite(s([-1.7e308, -1e308, 0.0])).all()
        with pytest.raises(InvalidInputError, match="overflows float64"):
            s(1.7e308)
    assert np.isfinite(wrap_time(np.array([1e300, -1e300]), 0.0, 2.0, "ping-pong")).all()


@pytest.mark.parametrize("kind", ["slerp", "squad", "bspline"])
@pytest.mark.parametrize("dt", [1e154, 1e155, -1e200, 1e300])
def test_rotation_linear_extrapolation_far_away_is_a_unit_quaternion(kind, dt, rng):
    # the case: NaN for |t| >= 1e155 (|omega t|^2 overflowed); now the float-exact rotation by that angle
    t = np.array([0.0, 1.0, 2.0, 3.0])
    s = make_rotation(kind, t, Rotation.random(4, rng=rng).as_quat(), extrapolate="linear")
    q = s(np.array([t[-1] + dt if dt > 0 else t[0] + dt]))
    assert np.isfinite(q).all()
    assert_allclose(np.linalg.norm(q, axis=-1), 1.0, atol=1e-12)
    w = s(np.array([t[-1] + abs(dt)]), nu=1)
    assert_allclose(w, s(t[-1:], nu=1), rtol=1e-12)  # constant angular velocity past the end


def test_rotation_linear_extrapolation_whose_angle_overflows_raises(rng):
    t = np.array([0.0, 0.001])  # a quarter turn in a millisecond: 1571 rad/s
    s = make_rotation("slerp", t, [[0, 0, 0, 1.0], [0, 0, np.sin(np.pi / 4), np.cos(np.pi / 4)]],
                      extrapolate="linear")
    with pytest.raises(InvalidInputError, match="linear extrapolation of a rotation overflows float64"):
        s(1.7e308)


@pytest.mark.parametrize("be", BACKENDS)
def test_packed_sampler_raises_on_overflowing_extrapolation(be):
    lin = Channel("a/x", [0.0, 1.0], [0.0, 10.0], "linear", extrapolate="linear")
    rot = Channel("a/rotation", [0.0, 0.001], [[0, 0, 0, 1.0], [0, 0, 0.70710678, 0.70710678]], "slerp",
                  extrapolate="linear")
    held = Channel("a/y", [0.0, 1.0], [0.0, 1.0], "linear")
    for chans in ([lin, held], [rot, held]):
        clip = Clip("c", None, chans)
        ok = clip.sample_packed(np.array([0.5, 1e200]), backend=be)
        assert np.isfinite(ok).all()
        with pytest.raises(InvalidInputError, match="overflows float64"):
            clip.sample_packed(np.array([0.5, 1.79e308]), backend=be)


EXTREMES = {
    "huge values": (np.array([0.0, 1.0, 2.0, 3.0]), np.array([1e308, -1e308, 1e308, -1e308])),
    "near-max keys": (np.array([0.0, 1.0, 2.5, 4.0]), np.array([0.0, 1.5e308, -1.5e308, 1.5e308])),
    "tiny spans": (np.array([0.0, 1e-300, 2e-300, 3e-300]), np.array([0.0, 1.0, -1.0, 0.5])),
    "two tiny keys": (np.array([0.0, 1e-300]), np.array([0.0, 1.0])),
}


@pytest.mark.parametrize(("kind", "case"), [
    (k, c) for c in EXTREMES for k in ALL_KINDS
    if EXTREMES[c][0].size >= 4 or not (k.startswith("bspline") or k == "natural-not-a-knot")  # enough keys
])
def test_every_kind_raises_or_returns_finite_numbers(kind, case):
    t, v = EXTREMES[case]
    q = np.concatenate([np.linspace(t[0], t[-1], 7), [t[0] - 1.0, t[-1] + 1.0, t[-1] + 1e300]])
    for mode in ("hold", "linear", "cycle", "ping-pong"):
        try:
            s = build(kind, t, v, extrapolate=mode)
        except InvalidInputError:
            continue
        for nu in (0, 1, 2):
            try:
                out = s(q, nu)
            except InvalidInputError:
                continue
            finite = np.isfinite(out)
            if kind == "eased":  # circ's true vertical slope is the one documented infinity
                finite |= np.isinf(out) & (nu > 0)
            assert finite.all(), (kind, case, mode, nu, out)
