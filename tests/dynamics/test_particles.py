"""Particle systems and XPBD: a pendulum against the analytic period, drag, springs, colliders, the compiled twin."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from animkit import backend
from animkit.dynamics import (
    Attachment,
    CapsuleCollider,
    DistanceConstraints,
    Gravity,
    LinearDrag,
    ParticleSystem,
    Pin,
    Plane,
    QuadraticDrag,
    SimulationDivergedError,
    SphereCollider,
    Springs,
    cloth_grid,
    simulate,
)
from animkit.errors import InvalidInputError

G = 9.81


def pendulum(L: float, theta0: float) -> tuple[ParticleSystem, np.ndarray]:
    x0 = np.array([[0.0, 0.0, 0.0], [L * np.sin(theta0), -L * np.cos(theta0), 0.0]])
    system = ParticleSystem([1.0, 0.5], [Gravity((0.0, -G, 0.0))], [Pin([0]), DistanceConstraints.between(x0, [[0, 1]])])
    return system, x0


def zero_crossing_period(t: np.ndarray, s: np.ndarray) -> float:
    k = np.flatnonzero((s[:-1] > 0) & (s[1:] <= 0))
    tz = t[k] + (t[k + 1] - t[k]) * s[k] / (s[k] - s[k + 1])
    return float(np.diff(tz).mean())


def test_pendulum_keeps_its_length_and_small_angle_period():
    L = 0.8
    system, x0 = pendulum(L, np.radians(2.0))
    T = 2 * np.pi * np.sqrt(L / G)
    tr = simulate(system, x0, times=np.arange(0.0, 6 * T, 1 / 500), dt=1 / 500)
    r = np.linalg.norm(tr.x[:, 1] - tr.x[:, 0], axis=-1)
    assert np.abs(r - L).max() < 1e-9
    assert np.abs(tr.x[:, 0]).max() == 0.0  # the pin does not move
    period = zero_crossing_period(tr.times, tr.x[:, 1, 0])
    assert abs(period / T - 1) < 1e-3


def test_linear_drag_falls_like_the_analytic_solution():
    # m v' = m g - c v  ->  v(t) = v_inf (1 - exp(-c t / m)), v_inf = m g / c
    m, c = 2.0, 1.5
    system = ParticleSystem([m], [Gravity((0.0, -G, 0.0)), LinearDrag(c)])
    t = np.linspace(0.0, 3.0, 31)
    tr = simulate(system, np.zeros((1, 3)), times=t, dt=1 / 2000)
    v_inf = m * G / c
    assert_allclose(tr.v[:, 0, 1], -v_inf * (1 - np.exp(-c * t / m)), atol=2e-3)


def test_quadratic_drag_reaches_its_terminal_velocity():
    m, c = 0.1, 0.05
    system = ParticleSystem([m], [Gravity((0.0, -G, 0.0)), QuadraticDrag(c)])
    tr = simulate(system, np.zeros((1, 3)), times=[6.0], dt=1 / 1000)
    assert tr.v[-1, 0, 1] == pytest.approx(-np.sqrt(m * G / c), rel=1e-4)


def test_damped_spring_oscillates_at_its_frequency():
    # two unit masses joined by a spring k: the relative coordinate oscillates with omega = sqrt(2 k / m)
    k = 40.0
    x0 = np.array([[0.0, 0.0, 0.0], [1.2, 0.0, 0.0]])
    system = ParticleSystem([1.0, 1.0], [Springs.between(x0, [[0, 1]], k, rest=[1.0])])
    tr = simulate(system, x0, times=np.arange(0, 5, 1 / 1000), dt=1 / 1000)
    d = tr.x[:, 1, 0] - tr.x[:, 0, 0] - 1.0
    assert zero_crossing_period(tr.times, d) == pytest.approx(2 * np.pi / np.sqrt(2 * k), rel=1e-3)
    assert_allclose(tr.x[:, :, 0].mean(axis=1), 0.6, atol=1e-12)  # momentum conserved: the centre stays


def test_attachment_pulls_a_particle_to_an_animated_point():
    target = lambda t: np.array([[np.sin(t), 0.0, 0.0]])  # noqa: E731
    system = ParticleSystem([1.0], [Attachment([0], target, stiffness=400.0, damping=40.0)])
    tr = simulate(system, np.zeros((1, 3)), times=np.linspace(2, 4, 5), dt=1 / 1000)
    assert_allclose(tr.x[:, 0, 0], np.sin(tr.times), atol=0.12)  # lags slightly behind, follows


def test_animated_pin_is_followed_exactly():
    x0 = np.array([[0.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
    path = lambda t: np.array([[0.3 * t, 0.0, 0.0]])  # noqa: E731
    system = ParticleSystem([1.0, 1.0], [Gravity()], [Pin([0], path), DistanceConstraints.between(x0, [[0, 1]])])
    tr = simulate(system, x0, times=np.linspace(0, 1, 11), dt=1 / 240)
    assert_allclose(tr.x[:, 0, 0], 0.3 * tr.times, atol=1e-12)
    assert_allclose(np.linalg.norm(tr.x[:, 1] - tr.x[:, 0], axis=-1), 1.0, atol=1e-9)


def test_colliders_keep_particles_out():
    rng = np.random.default_rng(7)
    x0 = rng.uniform(-0.5, 0.5, (200, 3)) * [1.0, 1.0, 1.6] + np.array([0.0, 1.7, 0.1])
    sphere = SphereCollider((0.0, 0.8, 0.0), 0.3)
    capsule = CapsuleCollider(lambda t: np.array([-0.5, 0.4, 0.45]), (0.5, 0.4, 0.45), 0.1)
    system = ParticleSystem(np.full(200, 0.01), [Gravity()], [Plane(), sphere, capsule], radius=0.02)
    tr = simulate(system, x0, times=np.linspace(0, 1.5, 31), dt=1 / 240)
    y = tr.x[..., 1]
    assert y.min() >= 0.02 - 1e-12  # resting on the floor with their radius
    assert (np.linalg.norm(tr.x - np.array([0.0, 0.8, 0.0]), axis=-1) >= 0.32 - 1e-12).all()
    seg = np.clip(tr.x[..., 0], -0.5, 0.5)
    dcap = np.linalg.norm(tr.x - np.stack([seg, np.full_like(seg, 0.4), np.full_like(seg, 0.45)], -1), axis=-1)
    assert (dcap >= 0.12 - 1e-12).all()
    assert (y[-1] < 0.05).mean() > 0.5  # most fell to the floor


def test_result_does_not_depend_on_the_sampling_frame_rate():
    pos, dc = cloth_grid(12, 12, 0.05, compliance=1e-6)
    system = ParticleSystem(np.full(len(pos), 0.01), [Gravity(), LinearDrag(0.001)], [Pin([0, 11]), dc])
    runs = {fps: simulate(system, pos, times=np.arange(0, 1.0 + 1e-9, 1 / fps), dt=1 / 240) for fps in (30, 60, 120)}
    assert_allclose(runs[60].x[::2], runs[30].x, rtol=0, atol=1e-12)
    assert_allclose(runs[120].x[::4], runs[30].x, rtol=0, atol=1e-12)
    # in-between report times are interpolated, the grid keeps running the same way
    mid = simulate(system, pos, times=[1 / 480, 1 / 240, 1.0], dt=1 / 240)
    assert_allclose(mid.x[-1], runs[30].x[-1], atol=1e-12)


def test_cloth_batch_and_compiled_twin_agree(monkeypatch):
    pos, dc = cloth_grid(20, 15, 0.02, compliance=1e-7, shear=True)
    assert len(dc.rest) == 2 * 20 * 15 - 20 - 15 + 2 * 19 * 14
    for color in dc.colors:  # a colour's constraints share no particle
        ends = dc.pairs[color].reshape(-1)
        assert np.unique(ends).size == ends.size
    system = ParticleSystem(np.full(len(pos), 0.002), [Gravity()], [Pin([0, 19]), dc, SphereCollider((0.2, -0.2, 0.15), 0.1)])
    x0 = np.stack([pos, pos + np.array([0.0, 0.0, 0.01])])  # two independent cloths
    st = system.state(x0)
    a = system.step(st, 1 / 30, substeps=8, backend="numpy")
    one = system.step(system.state(x0[1]), 1 / 30, substeps=8, backend="numpy")
    assert_allclose(a.x[1], one.x, atol=1e-15)
    pytest.importorskip("numba")
    b = system.step(st, 1 / 30, substeps=8, backend="numba")
    assert_allclose(b.x, a.x, rtol=0, atol=1e-12)
    assert_allclose(b.v, a.v, rtol=0, atol=1e-9)


def test_auto_backend_starts_with_numpy(monkeypatch):
    monkeypatch.delenv(backend.ENV_VAR, raising=False)
    backend._reset()
    assert backend.choose(__import__("animkit.dynamics.particles", fromlist=["XPBD_KERNEL"]).XPBD_KERNEL, 100) == "numpy"
    backend._reset()


@settings(max_examples=25)
@given(L=st.floats(0.2, 2.0), theta=st.floats(-1.2, 1.2), substeps=st.integers(1, 4))
def test_rigid_distance_constraint_holds_exactly(L, theta, substeps):
    system, x0 = pendulum(L, theta)
    st_ = system.state(x0)
    for _ in range(20):
        st_ = system.step(st_, 1 / 60, substeps=substeps)
    assert abs(np.linalg.norm(st_.x[1] - st_.x[0]) - L) < 1e-9 * max(L, 1.0)


def test_bad_inputs_are_clear_errors():
    with pytest.raises(InvalidInputError, match="masses must be > 0"):
        ParticleSystem([1.0, 0.0])
    with pytest.raises(InvalidInputError, match=r"masses\[1\]=-2.0"):
        ParticleSystem([1.0, -2.0])
    with pytest.raises(InvalidInputError, match="masses must be > 0"):
        ParticleSystem([np.nan])
    x0 = np.zeros((3, 3))
    x0[1, 0] = 1.0
    x0[2, 0] = 2.0
    with pytest.raises(InvalidInputError, match="refers to particle 5, but the system has 3 particles"):
        ParticleSystem([1, 1, 1], constraints=[DistanceConstraints(np.array([[0, 5]]), np.ones(1), np.zeros(1))])
    with pytest.raises(InvalidInputError, match="refers to particle 3"):
        DistanceConstraints.between(x0, [[0, 3]])
    with pytest.raises(InvalidInputError, match="to itself"):
        DistanceConstraints.between(x0, [[1, 1]])
    with pytest.raises(InvalidInputError, match="Pin refers to particle 9"):
        ParticleSystem([1, 1, 1], constraints=[Pin([9])])
    with pytest.raises(InvalidInputError, match="Springs refers to particle -1"):
        ParticleSystem([1, 1, 1], forces=[Springs(np.array([[0, -1]]), np.ones(1), np.ones(1), np.zeros(1))])
    with pytest.raises(InvalidInputError, match="unknown force"):
        ParticleSystem([1.0], forces=["gravity"])
    system = ParticleSystem([1, 1, 1], [Gravity()])
    with pytest.raises(InvalidInputError, match="x must be finite"):
        system.state(np.full((3, 3), np.nan))
    with pytest.raises(InvalidInputError, match=r"x must have shape \(\.\.\., 3, 3\)"):
        system.state(np.zeros((4, 3)))
    with pytest.raises(InvalidInputError, match="dt must be a positive number"):
        system.step(system.state(x0), 0.0)
    with pytest.raises(InvalidInputError, match="dt must be a positive number"):
        simulate(system, x0, times=[0.1], dt=-1.0)
    with pytest.raises(InvalidInputError, match="non-decreasing"):
        simulate(system, x0, times=[0.2, 0.1])
    with pytest.raises(InvalidInputError, match="compliance must be >= 0"):
        DistanceConstraints.between(x0, [[0, 1]], compliance=-1.0)


def test_stiff_explicit_spring_divergence_is_reported():
    x0 = np.array([[0.0, 0.0, 0.0], [1.5, 0.0, 0.0]])
    system = ParticleSystem([1e-3, 1e-3], [Springs.between(x0, [[0, 1]], 1e6, rest=[1.0])])
    with pytest.raises(SimulationDivergedError, match="diverged"):
        simulate(system, x0, times=[5.0], dt=1 / 60)
