"""Inputs a user throws at the spline layer: tiny / near-overflow values, float32, empty and NaN queries, the
keys tuple being read-only, and ``animkit splines plot`` on bad options (one-line errors, no traceback)."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from numpy.testing import assert_allclose

from animkit.errors import InvalidInputError
from animkit.splines import make, move_key

KINDS = ["step", "linear", "natural", "catmull-rom", "monotone", "tcb", "bspline"]


def test_monotone_subnormal_secants_match_scipy_without_overflow():
    scipy_interp = pytest.importorskip("scipy.interpolate")
    t = np.arange(9.0)
    t[-1] = 9.0
    v = np.zeros((9, 2))
    v[-1, 1] = 2.73457183e-308  # the hypothesis case that overflowed 1/secant
    s = make("monotone", t, v)
    q = np.linspace(0, 9, 50)
    assert np.isfinite(s(q)).all() and np.isfinite(s(q, 1)).all()
    assert_allclose(s(t), v, rtol=0, atol=0)
    # tiny but normal values: the tangent is the harmonic mean, not 0 (scipy's 1/m form overflows to 0 here)
    v2 = np.linspace(1e-300, 2e-300, 9)
    d = make("monotone", t, v2)(t[1:-1], 1)
    assert_allclose(d[:-1], 1.25e-301, rtol=1e-12)
    # and over a wide range of magnitudes it is still scipy's PCHIP
    rng = np.random.default_rng(5)
    for e in (-290, -150, 0, 150, 290):
        vv = rng.normal(size=(10,)) * 10.0**e
        tt = np.cumsum(rng.uniform(0.1, 2, 10))
        qq = np.linspace(tt[0], tt[-1], 301)
        with np.errstate(all="ignore"):  # scipy's own overflow warnings
            ref = scipy_interp.PchipInterpolator(tt, vv)
            want, want1 = ref(qq), ref(qq, 1)
        got = make("monotone", tt, vv)
        assert_allclose(got(qq), want, rtol=0, atol=1e-12 * np.abs(vv).max())
        assert_allclose(got(qq, 1), want1, rtol=0, atol=1e-11 * np.abs(want1).max())


@pytest.mark.parametrize("kind", [k for k in KINDS if k != "step"])
def test_near_overflow_values_raise_instead_of_returning_nan(kind):
    t = np.array([0.0, 1.0, 2.5, 4.0])
    v = np.array([0.0, 1.5e308, -1.5e308, 1.5e308])  # finite keys whose differences overflow
    with pytest.raises(InvalidInputError, match="overflow float64"):
        make(kind, t, v)


def test_step_with_near_overflow_values_is_exact():
    t = np.array([0.0, 1.0, 2.5, 4.0])
    v = np.array([0.0, 1.5e308, -1.5e308, 1.5e308])
    assert np.array_equal(make("step", t, v)(t), v)


@pytest.mark.parametrize("kind", KINDS)
def test_float32_keys_and_queries_give_float64_equal_to_the_float64_build(kind, rng):
    t = np.cumsum(rng.uniform(0.2, 1.0, 8))
    v = rng.normal(size=(8, 3))
    t32, v32 = t.astype(np.float32), v.astype(np.float32)
    q32 = np.linspace(t32[0], t32[-1], 97, dtype=np.float32)
    s32 = make(kind, t32, v32)
    s64 = make(kind, t32.astype(np.float64), v32.astype(np.float64))
    out = s32(q32)
    assert out.dtype == np.float64 and out.shape == (97, 3)
    assert np.array_equal(out, s64(q32.astype(np.float64)))


@pytest.mark.parametrize("kind", KINDS)
def test_empty_and_non_finite_queries(kind, rng):
    t = np.cumsum(rng.uniform(0.2, 1.0, 8))
    s = make(kind, t, rng.normal(size=(8, 2)))
    assert s(np.empty((0, 4))).shape == (0, 4, 2)
    for bad in (np.nan, np.inf, -np.inf):
        q = np.linspace(t[0], t[-1], 500)
        q[321] = bad
        with pytest.raises(InvalidInputError, match=r"t\[321\]"):
            s(q)
        with pytest.raises(InvalidInputError, match="finite"):
            s(bad)


def test_keys_are_read_only_and_the_spline_cannot_be_corrupted(rng):
    t = np.cumsum(rng.uniform(0.2, 1.0, 6))
    v = rng.normal(size=6)
    s = make("catmull-rom", t, v)
    kt, kv = s.keys
    for a in (kt, kv):
        with pytest.raises(ValueError):
            a[0] = 123.0
    assert np.array_equal(s.keys[1], v)
    edited = move_key(s, 2, value=5.0)
    assert np.array_equal(edited.keys[1], np.r_[v[:2], 5.0, v[3:]])
    assert np.array_equal(s.keys[1], v)  # the original is untouched


def _animkit(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "animkit.cli.main", *args], capture_output=True, text=True,
                          timeout=300, cwd=cwd)


def test_splines_plot_bad_options_are_one_line_errors(tmp_path):
    cases = [
        (["splines", "plot", "nosuch", "-o", str(tmp_path / "a.png")], "unknown spline kind 'nosuch'"),
        (["splines", "plot", "linear", "-o", str(tmp_path / "a.txt")], "unsupported image format '.txt'"),
        (["splines", "plot", "linear", "--keys", "0", "-o", str(tmp_path / "b.png")], "n_keys must be"),
        (["splines", "plot", "linear", "--keys", "-3", "-o", str(tmp_path / "b.png")], "n_keys must be"),
        (["splines", "plot", "linear", "-o", str(tmp_path / "missing" / "c.png")], "No such file or directory"),
        (["splines", "plot", "linear", "--keys", "100000000", "-o", str(tmp_path / "d.png")], "[1, 10000]"),
        (["splines", "plot", "linear", "--seed", "-5", "-o", str(tmp_path / "d.png")], "seed must be"),
        (["splines", "report", "--keys", "100000000"], "at most 100000"),
        (["splines", "report", "--seed", "-1"], "seed must be"),
    ]
    for args, text in cases:
        r = _animkit(*args)
        assert r.returncode == 1, (args, r.stderr)
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("animkit: error: ") and text in lines[0], (args, r.stderr)
    assert not list(tmp_path.iterdir())  # nothing half-written
    for args, text in ((["splines", "plot"], "Missing argument 'KINDS...'"),
                       (["splines", "plot", "linear", "--keys", "x"], "'x' is not a valid integer"),
                       (["splines", "nosuch"], "No such command 'nosuch'")):
        r = _animkit(*args)
        lines = r.stderr.strip().splitlines()
        assert r.returncode == 2 and len(lines) == 1 and lines[0].startswith("animkit: error: "), (args, r.stderr)
        assert text in lines[0] and "--help" in lines[0]


def test_plot_splines_validates_before_drawing(tmp_path):
    from animkit.splines.plot import plot_splines

    with pytest.raises(InvalidInputError, match="samples"):
        plot_splines(["linear"], samples=1)
    with pytest.raises(InvalidInputError, match="at least one key"):
        plot_splines(["linear"], times=[], values=[])
    with pytest.raises(InvalidInputError, match="unsupported image format"):
        plot_splines(["linear"], out=tmp_path / "x.jpg")


def test_plot_draws_each_kinds_curve_keys_and_derivative_side_by_side():
    pytest.importorskip("matplotlib")
    import matplotlib.pyplot as plt

    from animkit.splines.plot import plot_splines

    t = np.array([0.0, 0.7, 1.5, 2.0, 3.1, 4.0])
    v = np.array([0.0, 1.0, -0.5, 0.3, 1.2, 0.0])
    kinds = ["linear", "natural", "catmull-rom", "bspline"]  # the lecture's comparison figure
    fig = plot_splines(kinds, t, v, samples=101)
    try:
        axes = np.array(fig.axes).reshape(2, len(kinds))
        for j, kind in enumerate(kinds):
            s = make(kind, t, v)
            top, bottom = axes[0, j], axes[1, j]
            assert top.get_title() == kind
            curve, keys = top.lines[0], top.lines[1]
            q = curve.get_xdata()
            assert q[0] < t[0] and q[-1] > t[-1] and q.size == 101  # a margin outside the keys
            assert_allclose(curve.get_ydata(), s(q), atol=1e-12)
            kt, kv = s.keys
            assert_allclose(keys.get_xdata(), kt) and keys.get_marker() == "o"
            assert_allclose(keys.get_ydata(), kv)
            assert_allclose(bottom.lines[0].get_ydata(), s(q, 1), atol=1e-12)
    finally:
        plt.close(fig)


def test_tcb_parameters_follow_kochanek_bartels():
    # unit key spacing, so the per-second scale 2 / (t_{i+1} - t_{i-1}) is 1 and the tangents are the paper's
    t = np.arange(6.0)
    v = np.array([0.0, 1.0, 0.0, 2.0, 1.5, 0.0])
    D = np.diff(v)
    rng = np.random.default_rng(11)
    T, C, B = rng.uniform(-0.8, 0.8, (3, 6))
    s = make("tcb", t, v, tension=T, continuity=C, bias=B)
    eps = 1e-7
    for i in range(1, 5):
        out = (1 - T[i]) * ((1 + C[i]) * (1 + B[i]) * D[i - 1] + (1 - C[i]) * (1 - B[i]) * D[i]) / 2
        inn = (1 - T[i]) * ((1 - C[i]) * (1 + B[i]) * D[i - 1] + (1 + C[i]) * (1 - B[i]) * D[i]) / 2
        assert_allclose(s(t[i] + eps, 1), out, atol=1e-5)  # the piece leaving key i
        assert_allclose(s(t[i] - eps, 1), inn, atol=1e-5)  # the piece arriving at key i
    # the named effects: C = -1 box corners (each piece is its chord), T = +1 tight (flat at every key)
    box = make("tcb", t, v, continuity=-1.0)
    q = np.linspace(1, 4, 61)
    assert_allclose(box(q), np.interp(q, t, v), atol=1e-12)
    tight = make("tcb", t, v, tension=1.0)
    assert_allclose(tight(t[1:-1], 1), 0.0, atol=1e-12)
    post = make("tcb", t, v, bias=1.0)  # B = +1: both tangents follow the previous chord
    assert_allclose(post(t[2:5] + eps, 1), D[1:4], atol=1e-5)
    assert_allclose(post(t[2:5] - eps, 1), D[1:4], atol=1e-5)


@pytest.mark.parametrize("kind, alpha", [("centripetal", 0.5), ("chordal", 1.0)])
def test_centripetal_and_chordal_paths_equal_the_barry_goldman_pyramid(kind, alpha, rng):
    # independent reference: the Barry-Goldman recursive (pyramid) evaluation of a non-uniform Catmull-Rom piece
    pts = rng.normal(size=(7, 3)) * np.array([3.0, 1.0, 0.2])
    s = make(kind, None, pts)
    tau = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1) ** alpha)])
    assert_allclose(s.knots, tau, rtol=1e-13)

    def lerp(a, b, ta, tb, x):
        return ((tb - x)[:, None] * a + (x - ta)[:, None] * b) / (tb - ta)

    for i in range(1, 5):  # interior pieces P_i -> P_{i+1} (the ends use mirrored virtual keys)
        t0, t1, t2, t3 = tau[i - 1:i + 3]
        p0, p1, p2, p3 = pts[i - 1:i + 3]
        x = np.linspace(t1, t2, 41)
        a1, a2, a3 = lerp(p0, p1, t0, t1, x), lerp(p1, p2, t1, t2, x), lerp(p2, p3, t2, t3, x)
        b1, b2 = lerp(a1, a2, t0, t2, x), lerp(a2, a3, t1, t3, x)
        want = lerp(b1, b2, t1, t2, x)
        assert_allclose(s(x), want, atol=1e-10 * np.abs(pts).max())
