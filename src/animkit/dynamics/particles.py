"""Particle systems: masses, forces and constraints, stepped by extended position-based dynamics (XPBD).

The lecture's animation system, literally: a configuration ``q = (x_0, ..., x_n)`` of particle positions, their
velocities, masses, forces ``F`` and constraints ``g(q, q', t) = 0``, with ``q'' = F / m``.

Model and state are separate (as :class:`animkit.rig.Skeleton` and a pose are):

* :class:`ParticleSystem` -- the static model: masses ``(N,)`` (``inf`` = immovable), a particle radius for
  collisions, a tuple of forces and a tuple of constraints.  Immutable; one system serves many states.
* :class:`ParticleState` -- positions and velocities ``(..., N, 3)`` and the time.  Leading dimensions are
  independent systems (a batch of cloths), all stepped at once.

Forces (explicit, evaluated at the start of each sub-step): :class:`Gravity` (m/s^2), :class:`LinearDrag`
(``F = -c v``, kg/s), :class:`QuadraticDrag` (``F = -c |v| v``, kg/m), :class:`Springs` (damped springs between
particle pairs: ``F_i = -(k (|d| - L) + c (v_i - v_j) . n) n``, ``d = x_i - x_j``, ``n = d / |d|``; N/m, kg/s) and
:class:`Attachment` (damped springs from particles to animated points, e.g. bone tips: a ``(A, 3)`` array or a
callable ``t -> (..., A, 3)``).  Stiff force springs need small steps; a constraint with compliance is the stable
way to make something stiff.

Constraints (solved by projection, XPBD, Macklin, Mueller and Chentanez 2016, with the "small steps" scheme of
Macklin et al. 2019: many sub-steps, one iteration each by default): :class:`DistanceConstraints` (``|x_i - x_j|
= L`` with compliance ``alpha`` in m/N, 0 = rigid; ``alpha = 1 / k`` behaves like a spring of stiffness ``k``
independently of the step), :class:`Pin` (particles that follow fixed or animated positions exactly),
:class:`Plane` (a floor: ``n . x >= offset + radius``), :class:`SphereCollider` and :class:`CapsuleCollider`
(fixed or animated, particles pushed out to their surface).  Distance constraints are solved Gauss-Seidel in the
order of a greedy graph colouring (constraints of one colour share no particle, so each colour is one vectorized
update; the compiled kernel visits the same order and gives the same numbers).

One sub-step of length ``h``: ``v += h F / m``; ``x_prev = x``; ``x += h v``; pinned particles move to their
targets; ``iterations`` rounds of projection (distance constraints colour by colour with
``dlambda = (-C - alpha / h^2 lambda) / (w_i + w_j + alpha / h^2)``, then colliders); ``v = (x - x_prev) / h``.
Collisions are inelastic and frictionless.

:func:`simulate` steps on a fixed grid ``t0 + k dt`` (``dt`` split into ``substeps``) whatever times it is asked
to report, and samples the grid (linear interpolation between grid states; exact at grid times), so the
motion does not depend on the frame rate it is sampled at.  Units: SI (metres, seconds, kilograms).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import backend as _backend
from .._shapes import as_float_array
from ..errors import InvalidInputError
from .integrate import SimulationDivergedError, check_count, check_step

__all__ = [
    "XPBD_KERNEL",
    "Attachment",
    "CapsuleCollider",
    "DistanceConstraints",
    "Gravity",
    "LinearDrag",
    "ParticleState",
    "ParticleSystem",
    "ParticleTrajectory",
    "Pin",
    "Plane",
    "QuadraticDrag",
    "SphereCollider",
    "Springs",
    "cloth_grid",
    "simulate",
]

Array = NDArray[np.floating[Any]]
IntArray = NDArray[np.int64]
Points = ArrayLike | Callable[[float], ArrayLike]

# work unit: one constraint projection of one system.  numpy ~140 ns, numba ~20 ns (a 100 x 100 cloth sweep, one
# system, on the shared 2-core benchmark machine under load; numba 0.68; benchmarks/bench_dynamics.py); a cold
# compile took ~3-6 s
XPBD_KERNEL = _backend.Kernel("dynamics.xpbd", "animkit.dynamics._xpbd_numba", numpy_seconds=1.4e-7,
                              numba_seconds=2e-8, compile_seconds=4.0, load_seconds=0.01, min_work=2_000)


def _ro(a: Any, dtype: Any = np.float64) -> Any:
    out = np.array(a, dtype=dtype, copy=True)
    out.setflags(write=False)
    return out


def _indices(name: str, value: ArrayLike, trailing: tuple[int, ...] = ()) -> IntArray:
    arr = np.asarray(value)
    if arr.size == 0:
        return np.zeros((0, *trailing), dtype=np.int64)
    if arr.dtype.kind not in "iu":
        raise InvalidInputError(f"{name} must be integer particle indices, got dtype {arr.dtype}")
    out = arr.astype(np.int64).reshape(-1, *trailing) if trailing else arr.astype(np.int64).reshape(-1)
    return np.asarray(out)


def _per_item(name: str, value: ArrayLike, n: int, *, low: float = 0.0, allow_inf: bool = False) -> Array:
    arr = np.asarray(value, dtype=float)
    try:
        arr = np.broadcast_to(arr, (n,)).astype(float)
    except ValueError as err:
        raise InvalidInputError(f"{name} must be a number or {n} numbers, got shape {arr.shape}") from err
    bad = np.isnan(arr) | (arr < low) | (~np.isfinite(arr) & (not allow_inf))
    if bad.any():
        i = int(np.argmax(bad))
        raise InvalidInputError(f"{name} must be >= {low:g} and finite; {name}[{i}]={float(arr[i])!r}")
    return np.asarray(_ro(arr))


class _Track:
    """Fixed points (K, 3) or a callable ``t -> (..., K, 3)`` (animated), evaluated at sub-step times."""

    def __init__(self, name: str, value: Points, count: int | None = None) -> None:
        self.name = name
        self.fn: Callable[[float], ArrayLike] | None = value if callable(value) else None
        self.fixed: Array | None = None
        if self.fn is None:
            self.fixed = np.asarray(_ro(as_float_array(name, value, trailing=(3,))))  # type: ignore[arg-type]
            if count is not None and self.fixed.shape[-2:] != (count, 3) and self.fixed.shape != (3,):
                raise InvalidInputError(f"{name} must have shape ({count}, 3), got {self.fixed.shape}")

    def __call__(self, t: float) -> Array:
        if self.fixed is not None:
            return self.fixed
        assert self.fn is not None
        return as_float_array(f"{self.name}({t:g})", self.fn(t), trailing=(3,))


# ------------------------------------------------------------------------------------------------ forces
@dataclass(frozen=True)
class Gravity:
    """Uniform gravity: ``F = m g``; ``acceleration`` (3,) in m/s^2 (default ``(0, -9.81, 0)``, y up)."""

    acceleration: tuple[float, float, float] = (0.0, -9.81, 0.0)


@dataclass(frozen=True)
class LinearDrag:
    """Viscous drag ``F = -c v`` on every particle; ``coefficient`` c in kg/s (>= 0)."""

    coefficient: float


@dataclass(frozen=True)
class QuadraticDrag:
    """Air drag ``F = -c |v| v`` on every particle; ``coefficient`` c in kg/m (>= 0)."""

    coefficient: float


@dataclass(frozen=True, eq=False)
class Springs:
    """Damped springs between particle pairs.

    Parameters
    ----------
    pairs : (S, 2) int
        Particle indices.
    rest : (S,)
        Rest lengths in metres (:meth:`between` measures them on positions).
    stiffness : float or (S,)
        k in N/m.
    damping : float or (S,)
        c in kg/s, along the spring.
    """

    pairs: IntArray
    rest: Array
    stiffness: Array
    damping: Array

    @classmethod
    def between(cls, positions: ArrayLike, pairs: ArrayLike, stiffness: ArrayLike, damping: ArrayLike = 0.0,
                rest: ArrayLike | None = None) -> Springs:
        """Springs whose rest lengths are the distances of ``positions`` (N, 3) unless ``rest`` is given."""
        p = _indices("pairs", pairs, (2,))
        x = as_float_array("positions", positions, trailing=(None, 3))
        _check_range("Springs", p, x.shape[-2])
        n = p.shape[0]
        r = np.linalg.norm(x[p[:, 0]] - x[p[:, 1]], axis=-1) if rest is None else rest
        return cls(_ro(p, np.int64), _per_item("rest", r, n), _per_item("stiffness", stiffness, n),
                   _per_item("damping", damping, n))


@dataclass(frozen=True, eq=False)
class Attachment:
    """Damped springs pulling particles towards animated points (bone tips, a hand): ``F = -k (x - p) - c (v - p')``.

    ``targets`` is a fixed ``(A, 3)`` array or a callable ``t -> (A, 3)`` / ``(..., A, 3)`` (metres, world);
    ``p'`` is its forward difference over the sub-step.  ``stiffness`` k in N/m, ``damping`` c in kg/s.
    """

    particles: Any  # (A,) int, stored as a read-only int64 array
    targets: Any
    stiffness: float
    damping: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "particles", _ro(_indices("Attachment particles", self.particles), np.int64))
        _per_item("Attachment stiffness", self.stiffness, 1)
        _per_item("Attachment damping", self.damping, 1)
        object.__setattr__(self, "targets", _Track("Attachment targets", self.targets, len(self.particles)))


# ------------------------------------------------------------------------------------------------ constraints
@dataclass(frozen=True, eq=False)
class DistanceConstraints:
    """``|x_i - x_j| = L`` for particle pairs, with compliance (XPBD).

    Attributes
    ----------
    pairs : (C, 2) int64
    rest : (C,)
        Rest lengths, metres.
    compliance : (C,)
        alpha in m/N (inverse stiffness); 0 = rigid.
    colors : tuple of int64 arrays
        Constraint indices of each colour (no two constraints of a colour share a particle), in solve order.
    """

    pairs: IntArray
    rest: Array
    compliance: Array
    colors: tuple[IntArray, ...] = field(default=())

    @classmethod
    def between(cls, positions: ArrayLike, pairs: ArrayLike, compliance: ArrayLike = 0.0,
                rest: ArrayLike | None = None) -> DistanceConstraints:
        """Constraints with rest lengths measured on ``positions`` (N, 3) unless ``rest`` is given."""
        p = _indices("pairs", pairs, (2,))
        x = as_float_array("positions", positions, trailing=(None, 3))
        _check_range("DistanceConstraints", p, x.shape[-2])
        if np.any(p[:, 0] == p[:, 1]):
            i = int(np.argmax(p[:, 0] == p[:, 1]))
            raise InvalidInputError(f"DistanceConstraints pair {i} joins particle {int(p[i, 0])} to itself")
        n = p.shape[0]
        r = np.linalg.norm(x[p[:, 0]] - x[p[:, 1]], axis=-1) if rest is None else rest
        return cls(_ro(p, np.int64), _per_item("rest", r, n), _per_item("compliance", compliance, n),
                   _color(p, int(x.shape[-2])))


def _color(pairs: IntArray, n_particles: int) -> tuple[IntArray, ...]:
    """Greedy edge colouring: the first colour not yet used at either end of each constraint, in input order."""
    used: list[set[int]] = [set() for _ in range(n_particles)]
    color = np.empty(len(pairs), dtype=np.int64)
    for c, (i, j) in enumerate(pairs.tolist()):
        k = 0
        ui, uj = used[i], used[j]
        while k in ui or k in uj:
            k += 1
        color[c] = k
        ui.add(k)
        uj.add(k)
    n_colors = int(color.max()) + 1 if len(color) else 0
    return tuple(_ro(np.flatnonzero(color == k), np.int64) for k in range(n_colors))


@dataclass(frozen=True, eq=False)
class Pin:
    """Particles held exactly at fixed or animated positions (kinematic: they push, nothing pushes them).

    ``targets``: ``(P, 3)`` metres, or a callable ``t -> (P, 3)`` / ``(..., P, 3)``; default: where the particles
    are in the state the simulation starts from.
    """

    particles: Any  # (P,) int, stored as a read-only int64 array
    targets: Any = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "particles", _ro(_indices("Pin particles", self.particles), np.int64))
        if self.targets is not None:
            object.__setattr__(self, "targets", _Track("Pin targets", self.targets, len(self.particles)))


@dataclass(frozen=True)
class Plane:
    """A half-space floor ``n . x >= offset + radius`` (``normal`` normalized; default the ground y = 0)."""

    normal: tuple[float, float, float] = (0.0, 1.0, 0.0)
    offset: float = 0.0


@dataclass(frozen=True, eq=False)
class SphereCollider:
    """A solid sphere (``center`` (3,) or a callable ``t -> (3,)`` / ``(..., 3)``, ``radius`` m) particles stay
    out of."""

    center: Any
    radius: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", _Track("SphereCollider center", self.center))
        _per_item("SphereCollider radius", self.radius, 1)


@dataclass(frozen=True, eq=False)
class CapsuleCollider:
    """A solid capsule: the points within ``radius`` of the segment ``a``-``b`` (each (3,) or a callable of t)."""

    a: Any
    b: Any
    radius: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "a", _Track("CapsuleCollider a", self.a))
        object.__setattr__(self, "b", _Track("CapsuleCollider b", self.b))
        _per_item("CapsuleCollider radius", self.radius, 1)


_FORCES = (Gravity, LinearDrag, QuadraticDrag, Springs, Attachment)
_CONSTRAINTS = (DistanceConstraints, Pin, Plane, SphereCollider, CapsuleCollider)


def _check_range(what: str, idx: IntArray, n: int) -> None:
    if idx.size and (idx.min() < 0 or idx.max() >= n):
        bad = int(idx.reshape(-1)[np.argmax((idx.reshape(-1) < 0) | (idx.reshape(-1) >= n))])
        raise InvalidInputError(f"{what} refers to particle {bad}, but the system has {n} particles (0..{n - 1})")


# ------------------------------------------------------------------------------------------------ system
@dataclass(frozen=True, eq=False)
class ParticleState:
    """Positions ``x`` and velocities ``v`` (..., N, 3) (m, m/s) at time ``t`` (s)."""

    x: Array
    v: Array
    t: float = 0.0


@dataclass(frozen=True, eq=False)
class ParticleTrajectory:
    """What :func:`simulate` returns: ``times`` (T,), positions ``x`` and velocities ``v`` (T, ..., N, 3)."""

    times: Array
    x: Array
    v: Array


class ParticleSystem:
    """The static model of a particle system: masses, a collision radius, forces and constraints.

    Parameters
    ----------
    masses : array_like (N,)
        kg, > 0; ``inf`` makes a particle immovable (inverse mass 0).
    forces : sequence
        :class:`Gravity`, :class:`LinearDrag`, :class:`QuadraticDrag`, :class:`Springs`, :class:`Attachment`.
    constraints : sequence
        :class:`DistanceConstraints`, :class:`Pin`, :class:`Plane`, :class:`SphereCollider`,
        :class:`CapsuleCollider`.
    radius : float
        Particle radius for the colliders (m, >= 0).

    Raises
    ------
    InvalidInputError
        Zero, negative or NaN masses, an unknown force or constraint, or one that names a missing particle.
    """

    def __init__(self, masses: ArrayLike, forces: Sequence[Any] = (), constraints: Sequence[Any] = (),
                 radius: float = 0.0) -> None:
        m = np.asarray(masses, dtype=float).reshape(-1)
        if m.size == 0:
            raise InvalidInputError("masses must list at least one particle")
        bad = np.isnan(m) | (m <= 0)
        if bad.any():
            i = int(np.argmax(bad))
            raise InvalidInputError(f"masses must be > 0 (inf for an immovable particle); masses[{i}]={float(m[i])!r}")
        n = m.size
        self.masses: Array = _ro(m)
        inv = np.where(np.isinf(m), 0.0, 1.0 / m)
        pinned = np.zeros(n, dtype=bool)
        for f in forces:
            if not isinstance(f, _FORCES):
                raise InvalidInputError(f"unknown force {f!r}; expected one of {', '.join(c.__name__ for c in _FORCES)}")
            if isinstance(f, Springs):
                _check_range("Springs", f.pairs, n)
            if isinstance(f, Attachment):
                _check_range("Attachment", f.particles, n)
            if isinstance(f, (LinearDrag, QuadraticDrag)):
                _per_item(f"{type(f).__name__} coefficient", f.coefficient, 1)
            if isinstance(f, Gravity):
                as_float_array("Gravity acceleration", f.acceleration, trailing=(3,))
        for c in constraints:
            if not isinstance(c, _CONSTRAINTS):
                raise InvalidInputError(
                    f"unknown constraint {c!r}; expected one of {', '.join(k.__name__ for k in _CONSTRAINTS)}")
            if isinstance(c, DistanceConstraints):
                _check_range("DistanceConstraints", c.pairs, n)
            if isinstance(c, Pin):
                _check_range("Pin", c.particles, n)
                pinned[c.particles] = True
            if isinstance(c, Plane):
                nrm = as_float_array("Plane normal", c.normal, trailing=(3,))
                if np.linalg.norm(nrm) < 1e-12:
                    raise InvalidInputError("Plane normal must not be zero")
        inv[pinned] = 0.0
        self.inv_mass: Array = _ro(inv)
        self.forces: tuple[Any, ...] = tuple(forces)
        self.constraints: tuple[Any, ...] = tuple(constraints)
        r = _per_item("radius", radius, 1)
        self.radius = float(r[0])

    @property
    def n_particles(self) -> int:
        return int(self.masses.shape[0])

    def __repr__(self) -> str:
        return (f"ParticleSystem({self.n_particles} particles, {len(self.forces)} forces, "
                f"{len(self.constraints)} constraints)")

    # ------------------------------------------------------------------------------------ state helpers
    def state(self, x: ArrayLike, v: ArrayLike | None = None, t: float = 0.0) -> ParticleState:
        """A validated :class:`ParticleState` (positions (..., N, 3), velocities default 0)."""
        n = self.n_particles
        xx = as_float_array("x", x, trailing=(n, 3))
        vv = np.zeros_like(xx) if v is None else as_float_array("v", v, trailing=(n, 3))
        try:
            xx, vv = (np.array(a) for a in np.broadcast_arrays(xx, vv))
        except ValueError as err:
            raise InvalidInputError(f"x {xx.shape} and v {vv.shape} do not broadcast") from err
        tt = float(t)
        if not math.isfinite(tt):
            raise InvalidInputError(f"t must be finite, got {t!r}")
        return ParticleState(xx, vv, tt)

    def forces_at(self, x: Array, v: Array, t: float, h: float) -> Array:
        """Total force (..., N, 3) in newtons on every particle at positions ``x``, velocities ``v``, time ``t``."""
        f = np.zeros_like(x)
        m = self.masses
        finite = np.isfinite(m)
        for force in self.forces:
            if isinstance(force, Gravity):
                g = np.asarray(force.acceleration, dtype=float)
                f += np.where(finite, m, 0.0)[:, None] * g
            elif isinstance(force, LinearDrag):
                f -= force.coefficient * v
            elif isinstance(force, QuadraticDrag):
                f -= force.coefficient * np.linalg.norm(v, axis=-1, keepdims=True) * v
            elif isinstance(force, Springs):
                i, j = force.pairs[:, 0], force.pairs[:, 1]
                d = x[..., i, :] - x[..., j, :]
                length = np.linalg.norm(d, axis=-1, keepdims=True)
                nrm = d / np.where(length > 1e-12, length, 1.0)
                rel = np.sum((v[..., i, :] - v[..., j, :]) * nrm, axis=-1, keepdims=True)
                mag = force.stiffness[:, None] * (length - force.rest[:, None]) + force.damping[:, None] * rel
                fi = -mag * nrm
                _scatter_add(f, i, fi)
                _scatter_add(f, j, -fi)
            elif isinstance(force, Attachment):
                p0 = force.targets(t)
                p1 = force.targets(t + h)
                idx = force.particles
                fa = -force.stiffness * (x[..., idx, :] - p0) - force.damping * (v[..., idx, :] - (p1 - p0) / h)
                _scatter_add(f, idx, fa)
        return f

    # ------------------------------------------------------------------------------------ stepping
    def step(self, state: ParticleState, dt: float, substeps: int = 1, iterations: int = 1,
             *, backend: str | None = None) -> ParticleState:
        """Advance ``state`` by ``dt`` seconds in ``substeps`` XPBD sub-steps of ``iterations`` rounds each.

        Returns a new :class:`ParticleState` (the input is not modified).  See the module docstring.

        Raises
        ------
        SimulationDivergedError
            The state became non-finite.
        """
        n_sub = check_count(substeps, "substeps", 1, 100_000)
        h = check_step(dt) / n_sub
        iters = check_count(iterations, "iterations", 1, 10_000)
        x = np.array(state.x, dtype=float)
        v = np.array(state.v, dtype=float)
        t = float(state.t)
        pins = self._pin_targets(x)
        with np.errstate(over="ignore", invalid="ignore"):  # a blow-up is reported below
            for _ in range(n_sub):
                x, v = self._substep(x, v, t, h, iters, pins, backend)
                t += h
        if not (np.isfinite(x).all() and np.isfinite(v).all()):
            raise SimulationDivergedError(f"particle simulation diverged by t={t:g} s; use smaller steps, more "
                                          "substeps or compliance instead of stiff force springs")
        return ParticleState(x, v, t)

    def _pin_targets(self, x: Array) -> list[tuple[IntArray, Any]]:
        out = []
        for c in self.constraints:
            if isinstance(c, Pin):
                tgt = c.targets if c.targets is not None else np.array(x[..., c.particles, :])
                out.append((c.particles, tgt))
        return out

    def _substep(self, x: Array, v: Array, t: float, h: float, iters: int, pins: list[tuple[IntArray, Any]],
                 backend: str | None) -> tuple[Array, Array]:
        w = self.inv_mass
        f = self.forces_at(x, v, t, h)
        v = v + h * w[:, None] * f
        x_prev = x
        x = x + h * v
        for idx, tgt in pins:
            x[..., idx, :] = tgt(t + h) if isinstance(tgt, _Track) else tgt
        dist = [c for c in self.constraints if isinstance(c, DistanceConstraints)]
        lams = [np.zeros((*x.shape[:-2], len(c.rest))) for c in dist]
        for _ in range(iters):
            for c, lam in zip(dist, lams):
                _project_distance(x, lam, w, c, h, backend)
            for c in self.constraints:
                if isinstance(c, (Plane, SphereCollider, CapsuleCollider)):
                    _project_collider(x, w, c, t + h, self.radius)
        v = (x - x_prev) / h
        return x, v


def _scatter_add(f: Array, idx: IntArray, values: Array) -> None:
    """``f[..., idx, :] += values`` with repeated indices accumulated (np.add.at on the particle axis)."""
    if f.ndim == 2:
        np.add.at(f, idx, values)
    else:
        moved = np.moveaxis(f, -2, 0)
        np.add.at(moved, idx, np.moveaxis(np.broadcast_to(values, (*f.shape[:-2], len(idx), 3)), -2, 0))


def _project_distance(x: Array, lam: Array, w: Array, c: DistanceConstraints, h: float,
                      backend: str | None) -> None:
    """One Gauss-Seidel sweep over ``c``'s constraints, colour by colour, updating ``x`` and ``lam`` in place."""
    batch = x.shape[:-2]
    n_batch = math.prod(batch)
    work = n_batch * len(c.rest)
    if _backend.choose(XPBD_KERNEL, work, backend) == "numba":
        from ._xpbd_numba import project_distance

        order = np.concatenate(c.colors) if c.colors else np.zeros(0, dtype=np.int64)
        xf = x.reshape(n_batch, -1, 3)
        lf = lam.reshape(n_batch, -1)
        project_distance(xf, lf, w, c.pairs, c.rest, c.compliance, order, h)
        return
    alpha = c.compliance / (h * h)
    for idx in c.colors:
        i, j = c.pairs[idx, 0], c.pairs[idx, 1]
        d = x[..., i, :] - x[..., j, :]
        length = np.sqrt(np.einsum("...k,...k->...", d, d))
        wsum = w[i] + w[j] + alpha[idx]
        ok = (wsum > 0) & (length > 1e-12)
        cval = length - c.rest[idx]
        dl = np.where(ok, (-cval - alpha[idx] * lam[..., idx]) / np.where(ok, wsum, 1.0), 0.0)
        lam[..., idx] += dl
        corr = (dl / np.where(length > 1e-12, length, 1.0))[..., None] * d
        x[..., i, :] += w[i][:, None] * corr
        x[..., j, :] -= w[j][:, None] * corr


def _project_collider(x: Array, w: Array, c: Any, t: float, radius: float) -> None:
    """Push the movable particles out of a plane, sphere or capsule (in place)."""
    free = w > 0
    if isinstance(c, Plane):
        n = np.asarray(c.normal, dtype=float)
        n = n / np.linalg.norm(n)
        depth = (c.offset + radius) - x @ n
        push = np.where((depth > 0) & free, depth, 0.0)
        x += push[..., None] * n
        return
    if isinstance(c, SphereCollider):
        center = c.center(t)[..., None, :]
        r = c.radius + radius
        d = x - center
    else:
        a = c.a(t)[..., None, :]
        b = c.b(t)[..., None, :]
        ab = b - a
        denom = np.maximum(np.sum(ab * ab, axis=-1, keepdims=True), 1e-300)
        u = np.clip(np.sum((x - a) * ab, axis=-1, keepdims=True) / denom, 0.0, 1.0)
        d = x - (a + u * ab)
        r = c.radius + radius
    dist = np.linalg.norm(d, axis=-1, keepdims=True)
    inside = (dist < r) & free[:, None]
    if not inside.any():
        return
    nrm = d / np.where(dist > 1e-12, dist, 1.0)
    # a particle exactly at the centre line has no direction: push it along +y
    nrm = np.where(dist > 1e-12, nrm, np.array([0.0, 1.0, 0.0]))
    x += np.where(inside, (r - dist) * nrm, 0.0)


# ------------------------------------------------------------------------------------------------ driver
def simulate(
    system: ParticleSystem,
    x0: ArrayLike,
    v0: ArrayLike | None = None,
    *,
    times: ArrayLike,
    dt: float = 1.0 / 240.0,
    substeps: int = 1,
    iterations: int = 1,
    t0: float = 0.0,
    backend: str | None = None,
) -> ParticleTrajectory:
    """Simulate from ``(x0, v0)`` at ``t0`` on the fixed grid ``t0 + k dt`` and report the state at ``times``.

    Parameters
    ----------
    system : ParticleSystem
    x0, v0 : array_like (..., N, 3)
        Initial positions (m) and velocities (m/s, default 0); leading dimensions are independent systems.
    times : array_like (T,)
        Non-decreasing report times (s), ``>= t0``.  Between grid points the state is interpolated linearly;
        the simulated motion itself never depends on ``times``.
    dt : float
        Grid step (s).  Each grid step runs ``substeps`` XPBD sub-steps of ``dt / substeps``.
    iterations : int
        Projection rounds per sub-step.
    backend : {"auto", "numpy", "numba"} or None
        Distance-constraint kernel (see :mod:`animkit.backend`).

    Returns
    -------
    ParticleTrajectory
        ``times`` (T,), ``x`` and ``v`` (T, ..., N, 3).
    """
    h = check_step(dt)
    check_count(substeps, "substeps", 1, 100_000)
    ts = as_float_array("times", times, min_ndim=1).reshape(-1)
    start = float(t0)
    if ts.size and (np.any(np.diff(ts) < 0) or ts[0] < start):
        raise InvalidInputError(f"times must be non-decreasing and >= t0={start:g}")
    state = system.state(x0, v0, start)
    out_x = np.empty((ts.size, *state.x.shape))
    out_v = np.empty((ts.size, *state.x.shape))
    k = 0  # grid index of the current state
    prev: tuple[Array, Array] | None = None
    cur = state
    for o, t in enumerate(ts):
        grid = (t - start) / h
        need = math.ceil(grid - 1e-9)
        while k < need:
            prev = (cur.x, cur.v)
            cur = system.step(cur, h, substeps, iterations, backend=backend)
            k += 1
        u = grid - (k - 1) if k > 0 else 1.0
        if prev is None or u >= 1.0 - 1e-9:
            out_x[o], out_v[o] = cur.x, cur.v
        else:
            out_x[o] = prev[0] + u * (cur.x - prev[0])
            out_v[o] = prev[1] + u * (cur.v - prev[1])
    return ParticleTrajectory(ts, out_x, out_v)


def cloth_grid(n_x: int, n_y: int, spacing: float = 0.01, *, compliance: float = 0.0, shear: bool = False,
               origin: ArrayLike = (0.0, 0.0, 0.0)) -> tuple[Array, DistanceConstraints]:
    """A flat ``n_x`` x ``n_y`` particle grid in the x-z plane and its distance constraints (a cloth).

    Returns positions ``(n_x * n_y, 3)`` (particle ``i * n_x + j`` at ``origin + spacing (j, 0, i)``) and
    :class:`DistanceConstraints` between horizontal and vertical neighbours (``2 n_x n_y - n_x - n_y`` of them,
    19,800 for 100 x 100), plus both diagonals of every cell with ``shear=True``.
    """
    nx = check_count(n_x, "n_x", 2, 100_000)
    ny = check_count(n_y, "n_y", 2, 100_000)
    s = check_step(spacing, "spacing")
    o = as_float_array("origin", origin, trailing=(3,))
    jj, ii = np.meshgrid(np.arange(nx), np.arange(ny))
    pos = o + s * np.stack([jj.reshape(-1), np.zeros(nx * ny), ii.reshape(-1)], axis=-1).astype(float)
    idx = np.arange(nx * ny).reshape(ny, nx)
    pairs = [np.stack([idx[:, :-1].reshape(-1), idx[:, 1:].reshape(-1)], -1),
             np.stack([idx[:-1, :].reshape(-1), idx[1:, :].reshape(-1)], -1)]
    if shear:
        pairs += [np.stack([idx[:-1, :-1].reshape(-1), idx[1:, 1:].reshape(-1)], -1),
                  np.stack([idx[:-1, 1:].reshape(-1), idx[1:, :-1].reshape(-1)], -1)]
    return pos, DistanceConstraints.between(pos, np.concatenate(pairs), compliance)
