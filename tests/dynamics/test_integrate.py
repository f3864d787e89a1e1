"""integrate(): orders of accuracy, energy behaviour and exact cases against analytic solutions."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from animkit.dynamics import METHODS, SimulationDivergedError, integrate
from animkit.errors import InvalidInputError

K = 4.0  # harmonic oscillator a = -k q, omega = 2


def oscillator(q, v, t):
    return -K * q


def exact(t, q0=1.0, v0=0.0):
    w = np.sqrt(K)
    return q0 * np.cos(w * t) + v0 / w * np.sin(w * t), -q0 * w * np.sin(w * t) + v0 * np.cos(w * t)


def energy(q, v):
    return 0.5 * v**2 + 0.5 * K * q**2


@pytest.mark.parametrize(("method", "order"), [("euler", 1), ("symplectic-euler", 1), ("verlet", 2), ("rk4", 4)])
def test_measured_order_of_accuracy(method, order):
    # error at T = 1 s against the analytic solution, with dt and dt / 2: order = log2(e(dt) / e(dt / 2))
    T, dt = 1.0, 1.0 / 64
    errs = []
    for h in (dt, dt / 2):
        t, q, v = integrate(oscillator, 1.0, 0.0, h, round(T / h), method)
        qe, ve = exact(t[-1])
        errs.append(np.hypot(q[-1] - qe, v[-1] - ve))
    measured = np.log2(errs[0] / errs[1])
    assert abs(measured - order) < 0.1, (method, measured)


def test_explicit_euler_energy_grows_by_exactly_1_plus_k_dt2_per_step():
    dt = 0.01
    _, q, v = integrate(oscillator, 0.7, -0.3, dt, 500, "euler")
    e = energy(q, v)
    assert_allclose(e[1:] / e[:-1], 1.0 + K * dt * dt, rtol=1e-12)


@pytest.mark.parametrize("method", ["symplectic-euler", "verlet"])
def test_symplectic_energy_stays_bounded_over_1e5_steps(method):
    dt = 0.05  # omega dt = 0.1
    _, q, v = integrate(oscillator, 1.0, 0.0, dt, 100_000, method)
    if method == "symplectic-euler":
        # its conserved quantity is the modified energy (v^2 + k q^2 - k dt q v) / 2: exact to round-off
        mod = 0.5 * (v**2 + K * q**2 - K * dt * q * v)
        assert np.ptp(mod) < 1e-10
    e = energy(q, v)
    # bounded: oscillates within a band of size O(dt) around E0, no drift between the first and last 1000 steps
    assert np.max(np.abs(e / e[0] - 1.0)) < 0.11
    assert abs(e[-1000:].mean() - e[:1000].mean()) < 1e-3 * e[0]


def test_rk4_drifts_slowly_and_euler_blows_up():
    _, q, v = integrate(oscillator, 1.0, 0.0, 0.05, 10_000, "rk4")
    e = energy(q, v)
    assert 0 < (e[0] - e[-1]) / e[0] < 1e-3  # RK4 loses energy slowly (not symplectic)
    _, q, v = integrate(oscillator, 1.0, 0.0, 0.05, 1000, "euler")
    assert energy(q[-1], v[-1]) / energy(q[0], v[0]) == pytest.approx((1 + K * 0.05**2) ** 1000, rel=1e-9)


@pytest.mark.parametrize("method", ["verlet", "rk4"])
def test_projectile_is_exact_for_verlet_and_rk4(method):
    g = np.array([0.0, -9.81, 0.0])
    q0, v0 = np.array([0.0, 1.0, 0.0]), np.array([3.0, 4.0, -1.0])
    t, q, v = integrate(lambda q, v, t: g, q0, v0, 0.037, 200, method)
    assert_allclose(q, q0 + v0 * t[:, None] + 0.5 * g * t[:, None] ** 2, rtol=0, atol=1e-11)
    assert_allclose(v, v0 + g * t[:, None], rtol=0, atol=1e-11)


def test_batched_states_and_time_dependent_force():
    # a driven, damped oscillator per row: a = -k q - c v + sin(t); rows are independent systems
    rng = np.random.default_rng(3)
    q0 = rng.normal(size=(2, 3, 3))
    v0 = rng.normal(size=(2, 3, 3))

    def acc(q, v, t):
        return -K * q - 0.3 * v + np.sin(t)

    t, q, v = integrate(acc, q0, v0, 0.01, 300, "rk4", t0=0.5)
    assert t.shape == (301,) and q.shape == (301, 2, 3, 3) and v.shape == (301, 2, 3, 3)
    assert t[0] == 0.5 and t[-1] == pytest.approx(3.5)
    one = integrate(acc, q0[1, 2], v0[1, 2], 0.01, 300, "rk4", t0=0.5)
    assert_allclose(q[:, 1, 2], one[1], rtol=0, atol=1e-14)
    # against scipy's solve_ivp at tight tolerance
    from scipy.integrate import solve_ivp

    sol = solve_ivp(lambda tt, y: np.concatenate([y[1:], -K * y[:1] - 0.3 * y[1:] + np.sin(tt)]), (0.5, 3.5),
                    [q0[0, 0, 0], v0[0, 0, 0]], rtol=1e-12, atol=1e-12, t_eval=t)
    assert_allclose(q[:, 0, 0, 0], sol.y[0], atol=1e-8)


@given(q0=st.floats(-3, 3), v0=st.floats(-3, 3), method=st.sampled_from(METHODS))
def test_zero_steps_returns_the_start_and_linearity(q0, v0, method):
    t, q, v = integrate(oscillator, q0, v0, 0.1, 0, method)
    assert t.shape == (1,) and q[0] == q0 and v[0] == v0
    # the oscillator is linear: scaling the start scales the whole trajectory
    _, q1, v1 = integrate(oscillator, q0, v0, 0.05, 20, method)
    _, q2, v2 = integrate(oscillator, 2 * q0, 2 * v0, 0.05, 20, method)
    assert_allclose(q2, 2 * q1, atol=1e-12)
    assert_allclose(v2, 2 * v1, atol=1e-12)


@pytest.mark.parametrize("dt", [0.0, -0.1, float("nan"), float("inf")])
def test_bad_step_is_refused(dt):
    with pytest.raises(InvalidInputError, match="dt must be a positive number"):
        integrate(oscillator, 1.0, 0.0, dt, 10)


def test_bad_inputs_are_clear_errors():
    with pytest.raises(InvalidInputError, match="q0 must be finite"):
        integrate(oscillator, [1.0, np.nan], [0.0, 0.0], 0.1, 10)
    with pytest.raises(InvalidInputError, match="v0 must be finite"):
        integrate(oscillator, 1.0, np.inf, 0.1, 10)
    with pytest.raises(InvalidInputError, match="same shape"):
        integrate(oscillator, [1.0, 2.0], [0.0], 0.1, 10)
    with pytest.raises(InvalidInputError, match="method must be one of"):
        integrate(oscillator, 1.0, 0.0, 0.1, 10, "leapfrog")
    with pytest.raises(InvalidInputError, match="n_steps must be an integer"):
        integrate(oscillator, 1.0, 0.0, 0.1, 2.5)
    with pytest.raises(InvalidInputError, match="n_steps"):
        integrate(oscillator, 1.0, 0.0, 0.1, -1)
    with pytest.raises(InvalidInputError, match="accel"):
        integrate(lambda q, v, t: np.zeros(5), np.zeros(3), np.zeros(3), 0.1, 3)


def test_divergence_is_reported_not_returned():
    with pytest.raises(SimulationDivergedError, match="not finite from step"):
        integrate(lambda q, v, t: q**3 * 1e10, 1.0, 0.0, 0.1, 200, "euler")
