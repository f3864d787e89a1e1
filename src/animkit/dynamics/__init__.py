"""Dynamics: the lecture's animation equation ``q'' = F / m`` with constraints ``g(q, q', t) = 0``.

* :func:`integrate` -- explicit Euler, symplectic Euler, velocity Verlet and RK4 for ``q'' = accel(q, v, t)``.
* Particle systems (:class:`ParticleSystem`, forces, constraints, XPBD, :func:`simulate`).
* Secondary motion on rigs: spring bones with VRMC_springBone 1.0 parameters (:mod:`animkit.dynamics.springbone`).
* :func:`animkit.dynamics.report.integrator_report` -- the measured integrator table (``animkit dynamics report``).

Layer: above :mod:`animkit.rig`, below :mod:`animkit.animation`.  See ``docs/dynamics.md``.
"""

from .integrate import METHODS, SimulationDivergedError, integrate
from .particles import (
    Attachment,
    CapsuleCollider,
    DistanceConstraints,
    Gravity,
    LinearDrag,
    ParticleState,
    ParticleSystem,
    ParticleTrajectory,
    Pin,
    Plane,
    QuadraticDrag,
    SphereCollider,
    Springs,
    cloth_grid,
    simulate,
)
from .springbone import (
    ColliderGroup,
    SpringBones,
    SpringChain,
    SpringCollider,
    SpringResult,
    simulate_spring_bones,
)

__all__ = [
    "METHODS",
    "Attachment",
    "CapsuleCollider",
    "ColliderGroup",
    "DistanceConstraints",
    "Gravity",
    "LinearDrag",
    "ParticleState",
    "ParticleSystem",
    "ParticleTrajectory",
    "Pin",
    "Plane",
    "QuadraticDrag",
    "SimulationDivergedError",
    "SphereCollider",
    "SpringBones",
    "SpringChain",
    "SpringCollider",
    "SpringResult",
    "Springs",
    "cloth_grid",
    "integrate",
    "simulate",
    "simulate_spring_bones",
]
