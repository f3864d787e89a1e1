"""The measured integrator table (``animkit dynamics report``) and its reference solutions."""

from __future__ import annotations

import numpy as np
import pytest

from animkit.dynamics import report as rep
from animkit.errors import InvalidInputError


def test_pendulum_reference_matches_a_tight_ode_solve():
    from scipy.integrate import solve_ivp

    t = np.linspace(0.0, 3.0, 13)
    sol = solve_ivp(lambda tt, y: [y[1], -(rep.G / rep.L_PEND) * np.sin(y[0])], (0, 3), [rep.THETA0, 0.0],
                    rtol=1e-12, atol=1e-12, t_eval=t)
    exact = np.array([rep._pend_exact(float(x)) for x in t])
    np.testing.assert_allclose(exact[:, 0], sol.y[0], atol=1e-8)
    np.testing.assert_allclose(exact[:, 1], sol.y[1], atol=1e-8)


def test_report_measures_the_theoretical_orders_and_energy_behaviour():
    r = rep.integrator_report(n_steps=2000)
    assert r.orders_as_expected()
    by = {(x.problem, x.method): x for x in r.rows}
    assert by["oscillator", "euler"].drift_end == pytest.approx((1 + rep.K_SPRING * 0.01**2) ** 2000 - 1, rel=1e-9)
    for m in ("symplectic-euler", "verlet"):
        assert by["oscillator", m].drift_max < 0.02
    assert abs(by["oscillator", "rk4"].drift_end) < 1e-6
    assert all(x.us_per_step > 0 for x in r.rows)
    assert r.xpbd_length_error < 1e-9 and abs(r.xpbd_period_error) < 1e-3
    text = r.table()
    assert "Orders as theory says (1, 1, 2, 4): yes" in text and "pendulum" in text


def test_cli_report_and_bad_input(capsys):
    from animkit.cli.main import main

    main(["dynamics", "report", "--steps", "500", "--method", "verlet", "--method", "rk4"])
    out = capsys.readouterr().out
    assert "verlet" in out and "rk4" in out and "euler " not in out
    with pytest.raises(SystemExit) as exc:
        main(["dynamics", "report", "--dt", "-1"])
    assert exc.value.code == 1
    err = capsys.readouterr().err
    assert err.startswith("animkit: error: dt must be in") and "Traceback" not in err
    with pytest.raises(InvalidInputError, match="n_steps"):
        rep.integrator_report(n_steps=0)
