"""Time integration of the animation equation ``q'' = F / m = accel(q, q', t)`` (the lecture's "Animation System").

:func:`integrate` advances a configuration ``q`` (any shape: one particle, a stacked vector of many, a batch of
independent systems) and its velocity ``v = q'`` by ``n_steps`` fixed steps ``dt`` with one of four methods:

``"euler"`` (explicit, order 1)
    ``q_{n+1} = q_n + dt v_n``,  ``v_{n+1} = v_n + dt a(q_n, v_n, t_n)``.  Adds energy to an oscillator: on
    ``a = -k q`` the energy ``(v^2 + k q^2) / 2`` grows by exactly ``1 + k dt^2`` per step.
``"symplectic-euler"`` (semi-implicit, order 1)
    ``v_{n+1} = v_n + dt a(q_n, v_n, t_n)``, then ``q_{n+1} = q_n + dt v_{n+1}`` (the new velocity).  Symplectic:
    the energy of an oscillator oscillates but stays bounded for ``dt < 2 / sqrt(k)``.
``"verlet"`` (velocity Verlet, order 2)
    ``q_{n+1} = q_n + dt v_n + dt^2 / 2 a_n``,  ``v_{n+1} = v_n + dt / 2 (a_n + a_{n+1})``, with
    ``a_{n+1} = a(q_{n+1}, v_n + dt a_n, t_{n+1})`` (the velocity argument is a first-order prediction; for
    position-only forces it is unused).  One force evaluation per step (the last one is reused).  Symplectic and
    time-reversible for position-only forces; exact for constant acceleration.
``"rk4"`` (classic Runge-Kutta, order 4)
    On the first-order system ``(q, v)' = (v, a)``; four evaluations per step; exact for constant acceleration;
    not symplectic (an oscillator's energy drifts, slowly).

Units are the caller's (SI: metres, seconds, m/s^2 in the docs).  The orders, the energy factors and the drift are
measured by :func:`animkit.dynamics.report.integrator_report` (``animkit dynamics report``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._shapes import as_float_array
from ..errors import AnimkitError, InvalidInputError

__all__ = ["METHODS", "SimulationDivergedError", "integrate"]

Array = NDArray[np.floating[Any]]
Accel = Callable[[Array, Array, float], ArrayLike]

METHODS = ("euler", "symplectic-euler", "verlet", "rk4")
MAX_STEPS = 100_000_000


class SimulationDivergedError(AnimkitError, FloatingPointError):
    """A simulation produced a non-finite value (it blew up: too large a step for the forces, or a bad force)."""


def check_step(dt: Any, name: str = "dt") -> float:
    """``dt`` as a positive finite float (seconds), or an :class:`InvalidInputError` naming ``name``."""
    try:
        h = float(dt)
    except (TypeError, ValueError) as err:
        raise InvalidInputError(f"{name} must be a positive number of seconds, got {dt!r}") from err
    if not (math.isfinite(h) and h > 0):
        raise InvalidInputError(f"{name} must be a positive number of seconds, got {dt!r}")
    return h


def check_count(n: Any, name: str, low: int = 0, high: int = MAX_STEPS) -> int:
    """``n`` as an int in ``[low, high]`` (bools and non-integral floats refused)."""
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)):
        if not (isinstance(n, float) and n.is_integer()):
            raise InvalidInputError(f"{name} must be an integer, got {n!r}")
    k = int(n)
    if not low <= k <= high:
        raise InvalidInputError(f"{name} must be an integer in [{low}, {high}], got {n!r}")
    return k


def _call(accel: Accel, q: Array, v: Array, t: float, shape: tuple[int, ...]) -> Array:
    a = np.asarray(accel(q, v, t), dtype=float)
    if a.shape != shape:
        try:
            a = np.broadcast_to(a, shape)
        except ValueError as err:
            raise InvalidInputError(f"accel(q, v, t) must return an array of q's shape {shape}, got {a.shape}"
                                    ) from err
    return a


def integrate(
    accel: Accel,
    q0: ArrayLike,
    v0: ArrayLike,
    dt: float,
    n_steps: int,
    method: str = "rk4",
    t0: float = 0.0,
) -> tuple[Array, Array, Array]:
    """Integrate ``q'' = accel(q, v, t)`` from ``(q0, v0)`` at ``t0`` by ``n_steps`` steps of ``dt``.

    Parameters
    ----------
    accel : callable ``(q, v, t) -> a``
        Acceleration (force over mass) of the configuration ``q`` (shape of ``q0``), its velocity ``v`` and the
        time ``t`` (a float, seconds); returns an array of ``q``'s shape (or one that broadcasts to it).  It
        must not keep or modify its arguments.
    q0, v0 : array_like, same shape (any, e.g. ``(3,)``, ``(n_particles, 3)`` or ``(batch, n, 3)``)
        Initial configuration and velocity (finite).
    dt : float
        Step in seconds (> 0).
    n_steps : int
        Number of steps (>= 0).
    method : {"euler", "symplectic-euler", "verlet", "rk4"}
        See the module docstring.
    t0 : float
        Start time in seconds.

    Returns
    -------
    t : ndarray (n_steps + 1,)
        ``t0 + k dt``.
    q : ndarray (n_steps + 1, *q0.shape)
        Configurations, ``q[0] = q0``.
    v : ndarray (n_steps + 1, *v0.shape)
        Velocities, ``v[0] = v0``.

    Raises
    ------
    InvalidInputError
        ``dt <= 0``, a bad step count or method, non-finite or mismatched states, or ``accel`` returning the
        wrong shape.
    SimulationDivergedError
        The trajectory left the finite numbers (the step is too large for the forces): names the step.
    """
    if method not in METHODS:
        raise InvalidInputError(f"method must be one of {', '.join(map(repr, METHODS))}, got {method!r}")
    h = check_step(dt)
    n = check_count(n_steps, "n_steps")
    q = as_float_array("q0", q0)
    v = as_float_array("v0", v0)
    if q.shape != v.shape:
        raise InvalidInputError(f"q0 and v0 must have the same shape, got {q.shape} and {v.shape}")
    try:
        start = float(t0)
    except (TypeError, ValueError) as err:
        raise InvalidInputError(f"t0 must be a number of seconds, got {t0!r}") from err
    if not math.isfinite(start):
        raise InvalidInputError(f"t0 must be finite, got {t0!r}")
    shape = q.shape
    ts = start + h * np.arange(n + 1)
    qs = np.empty((n + 1, *shape))
    vs = np.empty((n + 1, *shape))
    qs[0], vs[0] = q, v
    a = _call(accel, q.copy(), v.copy(), start, shape) if method == "verlet" and n else None
    with np.errstate(over="ignore", invalid="ignore"):  # a blow-up is reported below, once
        for k in range(n):
            t = float(ts[k])
            if method == "euler":
                a_k = _call(accel, q, v, t, shape)
                q, v = q + h * v, v + h * a_k
            elif method == "symplectic-euler":
                v = v + h * _call(accel, q, v, t, shape)
                q = q + h * v
            elif method == "verlet":
                assert a is not None
                q_new = q + h * v + (0.5 * h * h) * a
                a_new = _call(accel, q_new, v + h * a, float(ts[k + 1]), shape)
                v = v + (0.5 * h) * (a + a_new)
                q, a = q_new, a_new
            else:  # rk4 on (q, v)' = (v, a)
                k1v = _call(accel, q, v, t, shape)
                k1q = v
                k2q = v + (0.5 * h) * k1v
                k2v = _call(accel, q + (0.5 * h) * k1q, k2q, t + 0.5 * h, shape)
                k3q = v + (0.5 * h) * k2v
                k3v = _call(accel, q + (0.5 * h) * k2q, k3q, t + 0.5 * h, shape)
                k4q = v + h * k3v
                k4v = _call(accel, q + h * k3q, k4q, t + h, shape)
                q = q + (h / 6.0) * (k1q + 2.0 * k2q + 2.0 * k3q + k4q)
                v = v + (h / 6.0) * (k1v + 2.0 * k2v + 2.0 * k3v + k4v)
            qs[k + 1], vs[k + 1] = q, v
    if not (np.isfinite(qs).all() and np.isfinite(vs).all()):
        bad = int(np.argmax(~(np.isfinite(qs) & np.isfinite(vs)).reshape(n + 1, -1).all(axis=1)))
        raise SimulationDivergedError(
            f"integrate ({method}, dt={h:g} s): the state is not finite from step {bad} (t={ts[bad]:g} s) on; "
            "use a smaller dt or check accel")
    return ts, qs, vs
