"""The integrator table, measured: order of accuracy, energy drift and cost per step of each method.

:func:`integrator_report` runs every method of :func:`animkit.dynamics.integrate` on two problems with known
solutions:

- the harmonic oscillator ``q'' = -k q`` (k = 4, q0 = 1, v0 = 0; exact ``cos(2 t)``);
- the pendulum ``theta'' = -(g / L) sin(theta)`` (g = 9.81, L = 1, released from rest at ``theta0`` = 1 rad;
  exact through Jacobi's elliptic functions, ``theta(t) = 2 asin(k sn(K - omega t | k^2))``, ``k = sin(theta0 / 2)``).

and measures

- the **order** ``log2(e(dt) / e(dt / 2))`` from the error of (angle, velocity) at ``T`` = 2 s;
- the **energy drift** over ``n_steps`` (default 10^4) steps of ``dt`` (default 0.01 s): the relative energy error at
  the end and its largest magnitude on the way;
- the **cost per step** in microseconds (best of three runs of the whole integration, divided by the steps).

It also measures the XPBD particle pendulum (a particle on a rigid distance constraint to a pin,
:mod:`animkit.dynamics.particles`): the largest length error and the small-angle period against
``2 pi sqrt(L / g)``.  Nothing in the table is typed in.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import InvalidInputError
from .integrate import METHODS, integrate

__all__ = ["IntegratorReport", "IntegratorRow", "integrator_report"]

K_SPRING = 4.0
G, L_PEND, THETA0 = 9.81, 1.0, 1.0
EXPECTED_ORDER = {"euler": 1, "symplectic-euler": 1, "verlet": 2, "rk4": 4}


def _osc(q: Any, v: Any, t: float) -> Any:
    return -K_SPRING * q


def _pend(q: Any, v: Any, t: float) -> Any:
    return -(G / L_PEND) * np.sin(q)


def _osc_exact(t: float) -> tuple[float, float]:
    w = math.sqrt(K_SPRING)
    return math.cos(w * t), -w * math.sin(w * t)


def _pend_exact(t: float) -> tuple[float, float]:
    from scipy.special import ellipj, ellipk

    k = math.sin(THETA0 / 2)
    m = k * k
    w0 = math.sqrt(G / L_PEND)
    u = float(ellipk(m)) - w0 * t
    sn, cn, dn, _ = ellipj(u, m)
    theta = 2 * math.asin(k * sn)
    # d theta / dt = 2 k cn dn * (-w0) / sqrt(1 - k^2 sn^2)
    omega = -2 * k * cn * dn * w0 / math.sqrt(1 - (k * sn) ** 2)
    return theta, float(omega)


PROBLEMS: dict[str, tuple[Any, Any, Any, float]] = {
    # name: (accel, exact, energy(q, v), q0)
    "oscillator": (_osc, _osc_exact, lambda q, v: 0.5 * v**2 + 0.5 * K_SPRING * q**2, 1.0),
    "pendulum": (_pend, _pend_exact, lambda q, v: 0.5 * L_PEND * v**2 + G * (1 - np.cos(q)), THETA0),
}


@dataclass(frozen=True)
class IntegratorRow:
    """Measured figures of one method on one problem."""

    problem: str
    method: str
    order: float
    drift_end: float  # (E_end - E0) / E0 after n_steps
    drift_max: float  # max |E - E0| / E0 over the run
    us_per_step: float


@dataclass(frozen=True)
class IntegratorReport:
    """Rows of :func:`integrator_report` and the XPBD pendulum figures; ``str(report)`` is the printed table."""

    rows: tuple[IntegratorRow, ...]
    dt: float
    n_steps: int
    xpbd_length_error: float
    xpbd_period_error: float

    def orders_as_expected(self) -> bool:
        """Every measured order within 0.2 of its method's theoretical order (1, 1, 2, 4)."""
        return all(abs(r.order - EXPECTED_ORDER[r.method]) < 0.2 for r in self.rows)

    def table(self) -> str:
        head = (f"{'problem':<11}{'method':<18}{'order':>7}{'(theory)':>9}{'energy drift':>14}{'max |dE|/E':>12}"
                f"{'us/step':>9}")
        lines = [f"Integrators on q'' = accel(q, v, t): order from the error at T = 2 s with dt and dt/2; energy "
                 f"over {self.n_steps} steps of {self.dt:g} s",
                 head, "-" * len(head)]
        for r in self.rows:
            lines.append(f"{r.problem:<11}{r.method:<18}{r.order:>7.2f}{EXPECTED_ORDER[r.method]:>9d}"
                         f"{r.drift_end:>14.2e}{r.drift_max:>12.2e}{r.us_per_step:>9.2f}")
        lines.append("")
        lines.append("Orders as theory says (1, 1, 2, 4): " + ("yes" if self.orders_as_expected() else "NO"))
        lines.append("Energy: explicit Euler grows (1 + k dt^2 per step on the oscillator), symplectic Euler and "
                     "Verlet stay bounded, RK4 drifts slowly.")
        lines.append(f"XPBD pendulum (particle + rigid distance constraint, 500 Hz, 2 deg): length error "
                     f"{self.xpbd_length_error:.1e} m, small-angle period error {self.xpbd_period_error:+.2e} "
                     "(relative to 2 pi sqrt(L/g))")
        return "\n".join(lines)

    def __str__(self) -> str:
        return self.table()


def _error(accel: Any, exact: Any, q0: float, h: float, T: float, method: str) -> float:
    n = round(T / h)
    _, q, v = integrate(accel, q0, 0.0, h, n, method)
    qe, ve = exact(n * h)
    return float(math.hypot(q[-1] - qe, v[-1] - ve))


def _xpbd_pendulum() -> tuple[float, float]:
    from .particles import DistanceConstraints, Gravity, ParticleSystem, Pin, simulate

    th = math.radians(2.0)
    x0 = np.array([[0.0, 0.0, 0.0], [L_PEND * math.sin(th), -L_PEND * math.cos(th), 0.0]])
    system = ParticleSystem([1.0, 1.0], [Gravity((0.0, -G, 0.0))], [Pin([0]), DistanceConstraints.between(x0, [[0, 1]])])
    T = 2 * math.pi * math.sqrt(L_PEND / G)
    tr = simulate(system, x0, times=np.arange(0.0, 4 * T, 1 / 500), dt=1 / 500)
    length = np.linalg.norm(tr.x[:, 1] - tr.x[:, 0], axis=-1)
    s = tr.x[:, 1, 0]
    k = np.flatnonzero((s[:-1] > 0) & (s[1:] <= 0))
    tz = tr.times[k] + (tr.times[k + 1] - tr.times[k]) * s[k] / (s[k] - s[k + 1])
    return float(np.abs(length - L_PEND).max()), float(np.diff(tz).mean() / T - 1)


def integrator_report(methods: Any = None, *, dt: float = 0.01, n_steps: int = 10_000) -> IntegratorReport:
    """Measure order, energy drift and cost per step of each method on the oscillator and the pendulum.

    Parameters
    ----------
    methods : sequence of str, optional
        Subset of :data:`animkit.dynamics.METHODS` (default all four).
    dt : float
        Step of the energy and cost runs (seconds; the order uses dt = 1/64 and 1/128 s).
    n_steps : int
        Steps of the energy and cost runs (1 .. 10^6).
    """
    ms = tuple(methods) if methods else METHODS
    for m in ms:
        if m not in METHODS:
            raise InvalidInputError(f"method must be one of {', '.join(METHODS)}, got {m!r}")
    if not (isinstance(dt, (int, float)) and math.isfinite(dt) and 0 < dt <= 0.1):
        raise InvalidInputError(f"dt must be in (0, 0.1] seconds, got {dt!r}")
    if isinstance(n_steps, bool) or not isinstance(n_steps, int) or not 1 <= n_steps <= 1_000_000:
        raise InvalidInputError(f"n_steps must be an integer in [1, 1000000], got {n_steps!r}")
    rows = []
    for name, (accel, exact, energy, q0) in PROBLEMS.items():
        for m in ms:
            e1 = _error(accel, exact, q0, 1 / 64, 2.0, m)
            e2 = _error(accel, exact, q0, 1 / 128, 2.0, m)
            order = math.log2(e1 / e2) if e2 > 0 else math.inf
            best = math.inf
            for _ in range(3):
                t0 = time.perf_counter()
                _, q, v = integrate(accel, q0, 0.0, dt, n_steps, m)
                best = min(best, time.perf_counter() - t0)
            e = energy(q, v)
            rel = (e - e[0]) / e[0]
            rows.append(IntegratorRow(name, m, order, float(rel[-1]), float(np.abs(rel).max()),
                                      best / n_steps * 1e6))
    length_err, period_err = _xpbd_pendulum()
    return IntegratorReport(tuple(rows), float(dt), int(n_steps), length_err, period_err)
