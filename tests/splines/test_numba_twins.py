"""Each compiled twin in animkit.splines.numba_kernels equals its numpy original (the pairs named in its module
docstring): Horner, the segment search, time wrapping and the three rotation evaluators."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.spatial.transform import Rotation

from animkit import backend
from animkit.splines import MODE_CODES, ppoly, wrap_time
from animkit.splines.rotation import eval_segments, make_rotation

pytestmark = pytest.mark.skipif(not backend.numba_available(), reason="numba not installed")


@pytest.fixture(scope="module")
def nk():
    from animkit.splines import numba_kernels

    return numba_kernels


def test_horner_twin(nk, rng):
    c = rng.normal(size=(4, 200)) * 10.0 ** rng.integers(-5, 5, (4, 200))
    s = rng.uniform(0, 3, 200)
    ref = ppoly.horner(c, s)
    got = np.array([nk.horner(*c[:, i], s[i]) for i in range(200)])
    assert np.array_equal(got, ref)  # the same operations in the same order: bit-identical
    assert np.array_equal(ppoly.horner(c, s, np.empty(200)), ref)  # in place rounds alike
    assert ppoly.horner([1.0, 2.0, 3.0, 4.0], 0.5) == ((1.0 * 0.5 + 2.0) * 0.5 + 3.0) * 0.5 + 4.0


def test_find_segment_twin(nk, rng):
    k = np.concatenate([[-7.0, -3.0], np.cumsum(rng.uniform(0.01, 1.0, 40)), [99.0]])  # a padded, offset table
    base, n_seg = 2, 39  # knots k[2:42] hold 40 breakpoints = 39 pieces
    kn = k[base:base + n_seg + 1]
    x = np.concatenate([rng.uniform(kn[0], kn[-1], 300), kn])
    ref = np.clip(np.searchsorted(kn, x, side="right") - 1, 0, n_seg - 1)
    for hint in (0, 5, n_seg - 1):
        got = np.array([nk.find_segment(k, base, n_seg, xi, hint) for xi in x])
        assert np.array_equal(got, ref), hint


def test_wrap_time_twin(nk, rng):
    ranges = [(0.0, 2.0), (0.1, 0.4), (1.5e9, 1.5e9 + 2.0), (3.0, 3.0), (-1.0, 0.30000000000000004)]
    for t0, t1 in ranges:
        x = np.concatenate([rng.uniform(t0 - 20, t1 + 20, 300), [t0, t1],
                            t0 + np.arange(-6, 7) * (t1 - t0)])  # wrapped images of the ends round
        for mode, code in MODE_CODES.items():
            ref = wrap_time(x, t0, t1, mode)
            got = np.array([nk.wrap_time(xi, t0, t1, code) for xi in x])
            assert np.array_equal(got, ref), (t0, t1, mode)


def test_eval_pieces_twin_at_keys_and_between(nk, rng):
    t = np.cumsum(rng.uniform(0.05, 1.0, 30))
    for V in (1, 3):
        c = rng.normal(size=(4, 29, V))
        q = np.concatenate([rng.uniform(t[0], t[-1], 500), t, np.sort(rng.uniform(t[0], t[-1], 500))])
        assert np.array_equal(nk.eval_pieces(t, c, q), ppoly.evaluate(t, c, q, backend="numpy"))


@pytest.mark.parametrize("kind", ["slerp", "squad", "bspline"])
def test_rotation_evaluator_twins(nk, kind, rng):
    t = np.cumsum(rng.uniform(0.2, 1.0, 12))
    s = make_rotation(kind, t, Rotation.random(12, rng=rng).as_quat())
    tabs = s.segment_tables
    n = len(s.breaks) - 1
    rows = rng.integers(0, n, 400)
    u = np.concatenate([rng.uniform(0, 1, 396), [0.0, 1.0, 0.0, 1.0]])
    ref = eval_segments(kind, tabs, rows, u)
    fn = {"slerp": nk.slerp_at, "squad": nk.squad_at, "bspline": nk.kks_at}[kind]
    got = np.array([fn(*(tabs[name] for name in tabs), int(r), float(x)) for r, x in zip(rows, u)])
    assert_allclose(got, ref, rtol=0, atol=2e-15)
