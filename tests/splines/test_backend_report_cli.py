"""numpy and numba kernels agree (both paths run, chosen per call with backend=); the property report and the CLI
commands."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from numpy.testing import assert_allclose

from animkit import backend as backend_policy
from animkit.errors import InvalidInputError, MissingDependencyError
from animkit.splines import make, ppoly
from animkit.splines.report import LECTURE_TABLE, property_report

NUMBA = backend_policy.numba_available()


def _coef(s):
    """The spline's (4, n_seg, V) coefficient table, from its public coeffs."""
    return np.ascontiguousarray(s.coeffs.reshape(4, s.coeffs.shape[1], -1))


@pytest.fixture(params=["numpy", "numba"])
def backend(request):
    if request.param == "numba" and not NUMBA:
        pytest.skip("numba not installed")
    return request.param


@pytest.mark.parametrize("vshape", [(), (3,)])
def test_backends_agree_sorted_random_and_at_keys(backend, vshape, rng):
    t = np.cumsum(rng.uniform(0.1, 1.0, 300))
    v = rng.normal(size=(300, *vshape))
    s = make("natural", t, v)
    sorted_q = np.linspace(t[0] - 5, t[-1] + 5, 200_003)  # > one numpy chunk
    random_q = rng.uniform(t[0], t[-1], 5000)
    c = _coef(s)
    for q in (np.clip(sorted_q, t[0], t[-1]), random_q, t):
        # (the last key is returned exactly; the raw kernel rounds there)
        assert_allclose(s(q, backend=backend).reshape(q.size, -1), ppoly.evaluate(s.knots, c, q, backend="numpy"),
                        rtol=1e-14, atol=1e-14)
    assert np.array_equal(s(t, backend=backend), v)
    big = np.linspace(t[0], t[-1], 5000)
    big[1234] = np.nan
    with pytest.raises(InvalidInputError, match=r"t must be finite; t\[1234\]"):
        s(big, backend=backend)
    assert_allclose(s(sorted_q, 1, backend=backend).reshape(sorted_q.size, -1)[100_000],
                    s(np.array([sorted_q[100_000]]), 1, backend=backend).reshape(-1))


def test_numba_kernel_matches_numpy_kernel(rng):
    if not NUMBA:
        pytest.skip("numba not installed")
    from animkit.splines import numba_kernels

    t = np.cumsum(rng.uniform(0.1, 1.0, 50))
    for V in (1, 2):
        c = rng.normal(size=(4, 49, V))
        for q in (np.sort(rng.uniform(t[0], t[-1], 999)), rng.uniform(t[0], t[-1], 999), t):
            assert np.array_equal(numba_kernels.eval_pieces(t, c, q), ppoly.evaluate(t, c, q, backend="numpy"))
            assert np.array_equal(ppoly.evaluate(t, c, q, backend="numba"), ppoly.evaluate(t, c, q, backend="numpy"))


def test_property_report_reproduces_the_lecture_table():
    rep = property_report(n_keys=10, seed=3)
    assert rep.lecture_mismatches() == []
    rows = {r.kind: r for r in rep.rows}
    for kind, (interp, c2, local) in LECTURE_TABLE.items():
        r = rows[kind]
        assert (r.interpolates, r.c2, r.local) == (interp, c2, local), kind
    assert rows["natural"].changed == 9  # every interval moves
    assert rows["linear"].changed == 2
    assert rows["catmull-rom"].changed == 4
    assert rows["bspline"].interp_error > 1e-3
    assert rows["hermite"].continuity == (True, True, False)
    assert rows["step"].continuity == (False, False, False)
    text = rep.table()
    assert "Lecture table reproduced" in text and ": yes" in text
    assert "\u2713" in text and "\u2717" in text


def test_cli_report_and_plot(tmp_path, capsys):
    from animkit.cli.main import main

    main(["splines", "report", "--keys", "8"])
    out = capsys.readouterr().out
    assert "catmull-rom" in out and "Lecture table reproduced" in out
    png = tmp_path / "curve.png"
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        pytest.skip("matplotlib missing")
    main(["splines", "plot", "linear", "natural", "bspline", "-o", str(png)])
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    capsys.readouterr()
    with pytest.raises(SystemExit) as exc:
        main(["splines", "plot", "wobbly", "-o", str(png)])
    assert exc.value.code == 1
    err = capsys.readouterr().err
    assert "unknown spline kind" in err and "Traceback" not in err


def test_cli_bad_input_is_one_line_in_a_subprocess(tmp_path):
    r = subprocess.run([sys.executable, "-m", "animkit.cli.main", "splines", "report", "--keys", "3"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 1
    assert r.stderr.strip().startswith("animkit: error: n_keys must be at least 6") and "Traceback" not in r.stderr


def test_plot_without_matplotlib_raises_missing_dependency(monkeypatch):
    import builtins

    from animkit.errors import MissingDependencyError
    from animkit.splines import plot

    real = builtins.__import__

    def fake(name, *a, **k):
        if name.startswith("matplotlib"):
            raise ImportError("no matplotlib")
        return real(name, *a, **k)

    monkeypatch.setattr(builtins, "__import__", fake)
    with pytest.raises(MissingDependencyError, match=r"pip install matplotlib"):
        plot.plot_splines(["linear"])


def test_auto_falls_back_to_numpy_without_numba(monkeypatch, rng):
    monkeypatch.setattr(backend_policy, "_available", False)
    monkeypatch.setenv(backend_policy.ENV_VAR, "auto")
    t = np.cumsum(rng.uniform(0.1, 1.0, 50))
    v = rng.normal(size=50)
    s = make("natural", t, v)
    q = np.linspace(t[0], t[-1], 10_000)
    assert_allclose(s(q).reshape(-1, 1), ppoly.evaluate(s.knots, _coef(s), q, backend="numpy"), rtol=1e-14,
                    atol=1e-14)
    with pytest.raises(MissingDependencyError, match=r"animkit\[fast\]"):
        s(q, backend="numba")
    with pytest.raises(InvalidInputError, match="backend must be one of"):
        s(q, backend="gpu")
    monkeypatch.setenv(backend_policy.ENV_VAR, "cuda")
    with pytest.raises(InvalidInputError, match="ANIMKIT_BACKEND"):
        s(q)


def test_environment_variable_picks_the_kernel_per_call(monkeypatch, rng):
    if not NUMBA:
        pytest.skip("numba not installed")
    from animkit.splines import numba_kernels

    calls = []
    real = numba_kernels.eval_inside_scalar

    def spy(*args):
        calls.append(1)
        return real(*args)

    monkeypatch.setattr(numba_kernels, "eval_inside_scalar", spy)
    s = make("natural", np.arange(10.0), rng.normal(size=10))
    q = np.linspace(0, 9, 5000)
    monkeypatch.setenv(backend_policy.ENV_VAR, "numba")
    a = s(q)
    assert len(calls) == 1
    monkeypatch.setenv(backend_policy.ENV_VAR, "numpy")
    b = s(q)
    assert len(calls) == 1
    assert s(q, backend="numba") is not None and len(calls) == 2  # the keyword wins over the environment
    assert_allclose(a, b, rtol=1e-14, atol=1e-14)
