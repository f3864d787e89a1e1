"""Out-of-range behaviour: hold (default), linear, cycle, ping-pong, wrap_time, periodic seam, exact keys."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from animkit.errors import InvalidInputError
from animkit.splines import EXTRAPOLATION_MODES, PiecewiseCubic, insert_key, make, wrap_time
from splines._keys import ALL_KINDS, INTERPOLATING, build, keys


def test_modes():
    assert EXTRAPOLATION_MODES == ("hold", "linear", "cycle", "ping-pong")


@pytest.mark.parametrize("kind", INTERPOLATING)
@pytest.mark.parametrize("mode", EXTRAPOLATION_MODES)
def test_exactly_at_every_key(kind, mode, rng):
    t, v = keys(rng, 7, (2,))
    s = build(kind, t, v, extrapolate=mode)
    want = v.copy()
    if kind == "natural-periodic":
        want[-1] = want[0]
    assert np.array_equal(s(t), want)
    for i in range(t.size):
        assert np.array_equal(s(float(t[i])), want[i])


@pytest.mark.parametrize("kind", ALL_KINDS)
def test_hold_is_the_default_and_holds_end_values(kind, rng):
    t, v = keys(rng, 7, (3,))
    s = build(kind, t, v)
    if kind != "natural-periodic":
        assert s.extrapolate == "hold"
        before = np.array([t[0] - 100.0, t[0] - 1e-9])
        after = np.array([t[-1] + 1e-9, t[-1] + 1e6])
        assert_allclose(s(before), np.broadcast_to(s(t[0]), (2, 3)), atol=1e-15)
        assert_allclose(s(after), np.broadcast_to(s(t[-1]), (2, 3)), atol=1e-15)
        assert_allclose(s(before, 1), 0.0)
        assert_allclose(s(after, 2), 0.0)
    else:
        assert s.extrapolate == "cycle"


@pytest.mark.parametrize("kind", ["linear", "natural", "catmull-rom", "hermite", "bspline", "eased", "step"])
def test_linear_continues_along_the_end_tangent(kind, rng):
    t, v = keys(rng, 6, ())
    s = build(kind, t, v, extrapolate="linear")
    lo, hi = s.knots[0], s.knots[-1]
    d0, d1 = s(np.array([lo, hi]), 1) if kind != "step" else (0.0, 0.0)
    if kind != "step":  # the one-sided end derivatives
        d0 = s(np.array([lo + 1e-9]), 1)[0]
        d1 = s(np.array([hi - 1e-9]), 1)[0]
    assert_allclose(s(lo - 2.5), s(lo) - 2.5 * d0, rtol=1e-6, atol=1e-6)
    assert_allclose(s(hi + 1.5), s(hi) + 1.5 * d1, rtol=1e-6, atol=1e-6)
    assert_allclose(s(hi + 1.5, 1), d1, rtol=1e-6, atol=1e-6)
    assert_allclose(s(hi + 1.5, 2), 0.0)


@pytest.mark.parametrize("kind", ["natural", "catmull-rom", "monotone", "bspline", "eased"])
def test_cycle_and_ping_pong(kind, rng):
    t, v = keys(rng, 6, (2,))
    base = build(kind, t, v)
    lo, hi = base.knots[0], base.knots[-1]
    P = hi - lo
    q = np.linspace(lo, hi, 37)[1:-1]
    cyc = base.with_extrapolation("cycle") if hasattr(base, "with_extrapolation") else build(
        kind, t, v, extrapolate="cycle")
    for k in (-3, -1, 1, 2, 50):
        assert_allclose(cyc(q + k * P), base(q), rtol=1e-9, atol=1e-9)
        assert_allclose(cyc(q + k * P, 1), base(q, 1), rtol=1e-7, atol=1e-7)
    pp = build(kind, t, v, extrapolate="ping-pong")
    d = q - lo
    assert_allclose(pp(hi + d), base(hi - d), rtol=1e-9, atol=1e-9)
    assert_allclose(pp(hi + d, 1), -base(hi - d, 1), rtol=1e-7, atol=1e-7)
    assert_allclose(pp(hi + d, 2), base(hi - d, 2), rtol=1e-6, atol=1e-6)
    assert_allclose(pp(lo - d), base(lo + d), rtol=1e-9, atol=1e-9)
    assert_allclose(pp(hi + P + d), base(lo + d), rtol=1e-9, atol=1e-9)


def test_periodic_spline_is_c2_across_the_loop_seam(rng):
    t, v = keys(rng, 8, (3,))
    v[-1] = v[0]
    s = make("natural", t, v, bc="periodic")
    assert s.extrapolate == "cycle"
    eps = 1e-7
    for nu in (0, 1, 2):
        a = s(np.array([t[-1] - eps]), nu)
        b = s(np.array([t[-1] + eps]), nu)
        c = s(np.array([t[0] + eps]), nu)
        scale = max(1.0, float(np.abs(s(np.linspace(t[0], t[-1], 200), nu)).max()))
        assert_allclose(a, b, atol=1e-4 * scale)
        assert_allclose(b, c, atol=1e-9 * scale)
    # the exact one-sided limits at the seam (last piece end vs first piece start)
    d = s.derivative
    for nu, f in ((1, d(1)), (2, d(2))):
        end = f(np.array([t[-1]]))[0]
        start = f(np.array([t[0]]))[0]
        assert_allclose(end, start, rtol=1e-10, atol=1e-10, err_msg=f"seam C{nu}")


def test_wrap_time():
    t = np.array([-2.5, -0.5, 0.0, 0.7, 2.0, 2.5, 4.5, 6.2])
    assert_allclose(wrap_time(t, 0.0, 2.0, "hold"), [0, 0, 0, 0.7, 2, 2, 2, 2])
    assert_allclose(wrap_time(t, 0.0, 2.0, "linear"), [0, 0, 0, 0.7, 2, 2, 2, 2])
    assert_allclose(wrap_time(t, 0.0, 2.0, "cycle"), [1.5, 1.5, 0, 0.7, 2.0, 0.5, 0.5, 0.2], atol=1e-12)
    w, sign = wrap_time(t, 0.0, 2.0, "ping-pong", return_sign=True)
    assert_allclose(w, [1.5, 0.5, 0, 0.7, 2.0, 1.5, 0.5, 1.8], atol=1e-12)
    assert_allclose(sign, [1, -1, 1, 1, 1, -1, 1, -1])  # [-2, 0] and [6, 8] are backward passes
    assert_allclose(wrap_time(1.5e9 + 2.25, 1.5e9, 1.5e9 + 2.0, "cycle"), 1.5e9 + 0.25)
    with pytest.raises(InvalidInputError, match="extrapolate must be one of"):
        wrap_time(t, 0, 1, "loop")


def test_piecewise_cubic_direct_construction_contract():
    # p(t) = t^3 on [0, 1] then 1 + 3 (t - 1) on [1, 2]
    c = np.zeros((4, 2))
    c[0, 0] = 1.0
    c[2, 1] = 3.0
    c[3, 1] = 1.0
    s = PiecewiseCubic([0.0, 1.0, 2.0], c, extrapolate="linear")
    assert s.kind == "piecewise" and s.value_shape == () and s.coeffs.shape == (4, 2)
    assert_allclose(s([0.5, 1.5, 3.0, -1.0]), [0.125, 2.5, 7.0, 0.0])
    assert_allclose(s([0.5, 1.5], nu=1), [0.75, 3.0])
    assert not s.coeffs.flags.writeable and not s.knots.flags.writeable
    with pytest.raises(AttributeError):
        s.kind = "x"
    with pytest.raises(InvalidInputError, match="key editing needs a spline made by make"):
        insert_key(s, 0.5)


@pytest.mark.parametrize("shape", [(), (5,), (2, 3)])
def test_query_shapes(shape, rng):
    t, v = keys(rng, 6, (4, 4))
    s = make("catmull-rom", t, v)
    q = rng.uniform(t[0] - 1, t[-1] + 1, shape)
    out = s(q)
    assert out.shape == (*shape, 4, 4)
    assert_allclose(out.reshape(-1, 16), s(q.reshape(-1)).reshape(-1, 16))


def test_wrap_time_with_per_range_modes_equals_one_range_at_a_time(rng):
    # the packed clip sampler wraps every channel at once (TimeRanges); each column must equal the one-range call
    from animkit.splines import MODE_CODES, TimeRanges

    C = 50
    t0 = rng.uniform(-1, 1, C)
    t1 = t0 + rng.uniform(0, 2, C)
    t1[::7] = t0[::7]  # single-key ranges clamp in every mode
    codes = rng.integers(0, 4, C)
    T = np.concatenate([rng.uniform(-10, 10, (200, 1)), t0[:, None], t1[:, None]])
    w, sign = TimeRanges(t0, t1, codes).wrap(T, return_sign=True)
    names = list(MODE_CODES)
    for c in range(C):
        ref, ref_sign = wrap_time(T[:, 0], t0[c], t1[c], names[codes[c]], return_sign=True)
        assert np.array_equal(w[:, c], ref) and np.array_equal(sign[:, c], ref_sign), c
    # ranges of any shape broadcast too (the general path)
    w2, s2 = wrap_time(T[:, :, None], t0.reshape(5, 10), t1.reshape(5, 10), codes.reshape(5, 10), return_sign=True)
    assert np.array_equal(w2.reshape(-1, C), w) and np.array_equal(s2.reshape(-1, C), sign)
    with pytest.raises(InvalidInputError, match=r"mode codes must be integers 0\.\.3"):
        wrap_time(T, t0, t1, codes + 4)
