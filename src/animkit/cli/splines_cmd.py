"""``animkit splines report`` (the measured "Splines Review" table) and ``animkit splines plot KIND...``."""

from __future__ import annotations

from pathlib import Path

import click

__all__ = ["splines"]


@click.group("splines")
def splines() -> None:
    """Spline property report and plots."""


@splines.command("report")
@click.option("--keys", "n_keys", type=int, default=12, show_default=True, help="Number of random keys.")
@click.option("--seed", type=int, default=0, show_default=True, help="Seed of the random keys.")
@click.option("--kind", "kinds", multiple=True, help="Kinds to measure (repeatable; default: all).")
def report(n_keys: int, seed: int, kinds: tuple[str, ...]) -> None:
    """Measure interpolation, C0/C1/C2 jumps and locality of each spline kind and print the table."""
    from ..splines.report import property_report

    click.echo(property_report(kinds or None, n_keys=n_keys, seed=seed).table())


@splines.command("plot")
@click.argument("kinds", nargs=-1, required=True)
@click.option("-o", "--out", "out", type=click.Path(dir_okay=False, path_type=Path), default=Path("curve.png"),
              show_default=True, help="Output image (PNG, SVG or PDF).")
@click.option("--keys", "n_keys", type=int, default=8, show_default=True, help="Number of random keys.")
@click.option("--seed", type=int, default=0, show_default=True, help="Seed of the random keys.")
def plot(kinds: tuple[str, ...], out: Path, n_keys: int, seed: int) -> None:
    """Draw each KIND on the same random keys: the curve with its keys, and its first derivative."""
    from ..splines.plot import plot_splines

    path = plot_splines(list(kinds), n_keys=n_keys, seed=seed, out=out)
    click.echo(f"wrote {path}")
