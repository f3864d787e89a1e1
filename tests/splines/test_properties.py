"""Hypothesis properties: interpolation at keys, continuity at knots, locality, B-spline partition of unity,
monotone shape preservation."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from animkit.splines import BSpline, make, move_key
from splines._keys import INTERPOLATING, build


@st.composite
def increasing_keys(draw, value_shape=(), min_keys=2, max_keys=12):
    n = draw(st.integers(min_keys, max_keys))
    gaps = draw(st.lists(st.floats(0.05, 5.0), min_size=n - 1, max_size=n - 1))
    t0 = draw(st.floats(-100.0, 100.0))
    t = t0 + np.concatenate([[0.0], np.cumsum(gaps)])
    size = n * int(np.prod(value_shape, dtype=int))
    vals = draw(st.lists(st.floats(-50.0, 50.0), min_size=size, max_size=size))
    return t, np.array(vals, dtype=float).reshape((n, *value_shape))


def _scale(v):
    return max(1.0, float(np.abs(v).max()))


@pytest.mark.parametrize("kind", INTERPOLATING)
@settings(max_examples=12)
@given(keys=increasing_keys(value_shape=(3,), min_keys=4))
def test_interpolating_kinds_hit_their_keys_exactly(kind, keys):
    t, v = keys
    s = build(kind, t, v)
    want = v.copy()
    if kind == "natural-periodic":
        want[-1] = want[0]
    assert_allclose(s(t), want, rtol=0, atol=1e-12 * _scale(v))
    assert np.array_equal(s(t[-1]), want[-1])  # the last key exactly (end_value)


SMOOTH = {  # kind -> highest continuity order guaranteed at interior knots
    "linear": 0, "natural": 2, "natural-clamped": 2, "natural-not-a-knot": 2, "natural-periodic": 2, "hermite": 1,
    "catmull-rom": 1, "centripetal": 0, "chordal-timed": 0, "monotone": 1, "monotone-fc": 1, "bspline": 2,
    "bspline-quadratic": 1, "hermite-broken": 0, "bezier": 0, "tcb": 0, "eased": 0,
}


@pytest.mark.parametrize("kind", sorted(SMOOTH))
@settings(max_examples=12)
@given(keys=increasing_keys(value_shape=(2,), min_keys=5))
def test_continuity_at_knots(kind, keys):
    t, v = keys
    s = build(kind, t, v)
    q = np.linspace(t[0], t[-1], 200)
    for nu in range(SMOOTH[kind] + 1):
        left, right = s.limits(nu)
        scale = _scale(s(q, nu)) * max(1.0, float(np.abs(t).max()) / (t[-1] - t[0]))
        assert_allclose(left, right, rtol=0, atol=1e-9 * scale, err_msg=f"C{nu}")
        # and seen from outside: just before / after each knot
        eps = 1e-7 * (t[-1] - t[0])
        inner = t[1:-1] if not kind.startswith("bspline") else s.knots[1:-1]
        if nu == 0:
            slope = np.maximum(np.abs(s(inner - eps, 1)), np.abs(s(inner + eps, 1)))
            gap = np.abs(s(inner - eps) - s(inner + eps))
            assert (gap <= 4 * eps * slope + 1e-9 * _scale(v)).all()


def test_broken_kinds_really_break():
    rng = np.random.default_rng(3)
    t = np.cumsum(rng.uniform(0.3, 1.0, 8))
    v = rng.normal(size=8)
    for kind, nu in (("linear", 1), ("hermite", 2), ("catmull-rom", 2), ("bezier", 1), ("tcb", 1), ("step", 0)):
        left, right = build(kind, t, v).limits(nu)
        assert np.abs(left - right).max() > 1e-3, kind


WINDOW = {  # kind -> (keys before, keys after) whose segments may change when key i moves: segments i-a .. i+b-1
    "step": (1, 1), "linear": (1, 1), "hermite": (1, 1), "hermite-broken": (1, 1), "bezier": (1, 1),
    "eased": (1, 1), "catmull-rom": (2, 2), "centripetal": (2, 2), "chordal-timed": (2, 2), "monotone": (2, 2),
    "monotone-fc": (3, 3), "tcb": (2, 2),  # Fritsch-Carlson limiting reads one key further
}


@pytest.mark.parametrize("kind", sorted(WINDOW))
@settings(max_examples=15)
@given(keys=increasing_keys(min_keys=6), data=st.data())
def test_locality_only_nearby_segments_change(kind, keys, data):
    t, v = keys
    i = data.draw(st.integers(0, t.size - 1))
    s = build(kind, t, v)
    moved = move_key(s, i, value=v[i] + 3.0)
    a, b = WINDOW[kind]
    n_seg = t.size - 1
    keep = [j for j in range(n_seg) if j < i - a or j > i + b - 1]
    u = np.linspace(0, 1, 9)
    for j in keep:
        q = t[j] + (t[j + 1] - t[j]) * u
        assert np.array_equal(moved(q), s(q)), f"segment {j} changed when key {i} moved"
    if hasattr(s, "coeffs"):
        assert np.array_equal(moved.coeffs[:, keep], s.coeffs[:, keep])


def test_natural_is_not_local(rng):
    t = np.cumsum(rng.uniform(0.3, 1.0, 12))
    v = rng.normal(size=12)
    s = make("natural", t, v)
    moved = move_key(s, 6, value=v[6] + 1.0)
    changed = np.abs(moved.coeffs - s.coeffs).max(axis=0) > 1e-12
    assert changed.all()


@given(keys=increasing_keys(min_keys=6), data=st.data())
def test_bspline_moves_at_most_degree_plus_one_pieces(keys, data):
    t, v = keys
    i = data.draw(st.integers(0, t.size - 1))
    s = make("bspline", t, v)
    moved = move_key(s, i, value=v[i] + 1.0)
    changed = np.flatnonzero(np.abs(moved.coeffs - s.coeffs).max(axis=0) > 0)
    assert changed.size <= 4
    if changed.size:
        assert changed.max() - changed.min() <= 3


@given(degree=st.integers(0, 5), n_extra=st.integers(0, 8), data=st.data())
def test_bspline_basis_is_a_partition_of_unity(degree, n_extra, data):
    n = degree + 1 + n_extra
    inner = np.sort(np.array(data.draw(st.lists(st.floats(0.0, 1.0), min_size=n - degree - 1,
                                                  max_size=n - degree - 1))))
    knots = np.concatenate([np.zeros(degree + 1), inner, np.ones(degree + 1)])
    b = BSpline(knots, np.zeros(n), degree)
    q = np.linspace(0, 1, 97)
    B = b.basis(q)
    assert B.shape == (97, n)
    assert_allclose(B.sum(axis=1), 1.0, atol=1e-12)
    assert (B >= -1e-14).all()


def test_bspline_basis_matches_the_lecture_recursion(rng):
    from animkit.splines.bspline import naive_cox_de_boor

    degree = 3
    knots = np.concatenate([np.zeros(4), np.sort(rng.uniform(0, 5, 6)), np.full(4, 5.0)])
    n = knots.size - degree - 1
    b = BSpline(knots, np.zeros(n), degree)
    q = rng.uniform(0, 5, 50)
    naive = np.array([[naive_cox_de_boor(knots, i, degree + 1, x) for i in range(n)] for x in q])
    assert_allclose(b.basis(q), naive, atol=1e-13)


@pytest.mark.parametrize("method", ["pchip", "fritsch-carlson"])
@given(keys=increasing_keys(min_keys=3))
def test_monotone_never_overshoots(method, keys):
    t, v = keys
    s = make("monotone", t, v, method=method)
    u = np.linspace(0, 1, 33)
    q = t[:-1, None] + np.diff(t)[:, None] * u
    y = s(q)
    lo = np.minimum(v[:-1], v[1:])[:, None]
    hi = np.maximum(v[:-1], v[1:])[:, None]
    tol = 1e-9 * _scale(v)
    assert (y >= lo - tol).all() and (y <= hi + tol).all()


@given(keys=increasing_keys(value_shape=(2,), min_keys=3))
def test_tcb_with_zero_parameters_is_catmull_rom(keys):
    t, v = keys
    assert_allclose(make("tcb", t, v).coeffs, make("catmull-rom", t, v).coeffs, rtol=1e-12, atol=1e-9)


def test_catmull_rom_lecture_tangent_and_mirrored_ends():
    t = np.array([0.0, 1.0, 3.0, 4.0])
    v = np.array([0.0, 2.0, 1.0, 5.0])
    s = make("catmull-rom", t, v)
    # u_i = (f_{i+1} - f_{i-1}) / (t_{i+1} - t_{i-1}); ends: chord slopes (mirrored virtual keys)
    assert_allclose(s(t, nu=1), [2.0, (1 - 0) / 3, (5 - 2) / 3, 4.0])


def test_centripetal_path_without_times_is_c1_in_its_parameter(rng):
    pts = rng.normal(size=(7, 3))
    s = make("centripetal", None, pts)
    d = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    assert_allclose(np.diff(s.knots), np.sqrt(d))
    assert_allclose(s(s.knots), pts, atol=1e-12)
    left, right = s.limits(1)
    assert_allclose(left, right, atol=1e-12)
