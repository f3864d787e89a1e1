"""``animkit dynamics report``: the measured integrator table (order, energy drift, cost per step)."""

from __future__ import annotations

import click

__all__ = ["dynamics"]


@click.group("dynamics")
def dynamics() -> None:
    """Integrators, particle systems and spring bones."""


@dynamics.command("report")
@click.option("--dt", type=float, default=0.01, show_default=True, help="Step of the energy and cost runs [s].")
@click.option("--steps", "n_steps", type=int, default=10_000, show_default=True,
              help="Steps of the energy and cost runs.")
@click.option("--method", "methods", multiple=True, help="Methods to measure (repeatable; default: all four).")
def report(dt: float, n_steps: int, methods: tuple[str, ...]) -> None:
    """Measure each integrator on a harmonic oscillator and a pendulum and print the table."""
    from ..dynamics.report import integrator_report

    click.echo(integrator_report(methods or None, dt=dt, n_steps=n_steps).table())
