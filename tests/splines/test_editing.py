"""Key editing: insert / move / delete return new splines; local kinds change only nearby pieces."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from animkit.errors import InvalidInputError
from animkit.splines import bezier_from_hermite, delete_key, hermite_from_bezier, insert_key, make, move_key
from splines._keys import ALL_KINDS, build, keys


@pytest.mark.parametrize("kind", [k for k in ALL_KINDS if k != "chordal-timed" or True])
def test_insert_move_delete_round_trip(kind, rng):
    t, v = keys(rng, 8, (2,))
    s = build(kind, t, v)
    tm = 0.5 * (t[3] + t[4])
    s2 = insert_key(s, tm)
    assert s2 is not s and s2.keys[0].size == 9
    assert s.keys[0].size == 8  # the original is untouched
    s3 = delete_key(s2, 4)
    assert_allclose(s3.keys[0], t)
    q = np.linspace(t[0], t[-1], 97)
    if kind.startswith(("hermite", "bezier")):
        # inserting a key on the curve with its own slope keeps the curve (the cubic splits exactly)
        assert_allclose(s2(q), s(q), rtol=1e-10, atol=1e-10)
    if kind not in ("tcb",):
        assert_allclose(s3(q), s(q), rtol=1e-10, atol=1e-10)
    s4 = move_key(s, 2, time=0.5 * (t[1] + t[2]), value=v[2] + 1.0)
    assert_allclose(s4.keys[0][2], 0.5 * (t[1] + t[2]))
    assert_allclose(s4.keys[1][2], v[2] + 1.0)


def test_move_past_a_neighbour_is_an_error(rng):
    t, v = keys(rng, 5, ())
    s = make("linear", t, v)
    with pytest.raises(InvalidInputError, match=r"times\[3\]"):
        move_key(s, 2, time=t[3] + 0.1)
    with pytest.raises(InvalidInputError, match="out of range"):
        move_key(s, 9, value=0.0)
    with pytest.raises(InvalidInputError, match="only key"):
        delete_key(make("linear", [0.0], [1.0]), 0)
    with pytest.raises(InvalidInputError, match="duplicate"):
        insert_key(s, t[1])


def test_catmull_rom_move_changes_exactly_four_pieces(rng):
    t, v = keys(rng, 12, (3,))
    s = make("catmull-rom", t, v)
    m = move_key(s, 6, value=v[6] + 1.0)
    changed = np.flatnonzero(np.abs(m.coeffs - s.coeffs).reshape(4, 11, -1).max(axis=(0, 2)) > 0)
    assert changed.tolist() == [4, 5, 6, 7]


def test_hermite_insert_with_given_tangent(rng):
    t, v = keys(rng, 4, ())
    s = make("hermite", t, v, tangents=np.zeros(4))
    s2 = insert_key(s, 0.5 * (t[1] + t[2]), 7.0, tangent=2.0)
    assert_allclose(s2(0.5 * (t[1] + t[2])), 7.0)
    assert_allclose(s2(0.5 * (t[1] + t[2]), nu=1), 2.0)


def test_bezier_hermite_conversion_both_ways(rng):
    t, v = keys(rng, 6, (2,))
    d_out = rng.normal(size=v.shape)
    d_in = rng.normal(size=v.shape)
    ctrl = bezier_from_hermite(t, v, d_out, d_in)
    assert ctrl.shape == (5, 2, 2)
    o, i = hermite_from_bezier(t, v, ctrl)
    assert_allclose(o[:-1], d_out[:-1])
    assert_allclose(i[1:], d_in[1:])
    bz = make("bezier", t, v, controls=ctrl)
    hm = make("hermite", t, v, tangents=d_out, in_tangents=d_in)
    q = np.linspace(t[0], t[-1], 200)
    assert_allclose(bz(q), hm(q), rtol=1e-12, atol=1e-12)
    # de Casteljau on piece 2 at u = 0.3 equals the curve
    u = 0.3
    p0, p1, p2, p3 = v[2], ctrl[2, 0], ctrl[2, 1], v[3]
    bern = (1 - u) ** 3 * p0 + 3 * (1 - u) ** 2 * u * p1 + 3 * (1 - u) * u**2 * p2 + u**3 * p3
    assert_allclose(bz(t[2] + u * (t[3] - t[2])), bern, rtol=1e-12)


def test_eased_insert_splits_a_segment(rng):
    t, v = keys(rng, 4, ())
    s = make("linear", t, v, easing=["sine-in", "quad-out", "back-in-out"])
    s2 = insert_key(s, 0.5 * (t[1] + t[2]))
    assert s2.easing == ("sine-in", "quad-out", "quad-out", "back-in-out")
    assert delete_key(s2, 2).easing == ("sine-in", "quad-out", "back-in-out")
