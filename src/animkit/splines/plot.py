"""Plots of spline kinds side by side (matplotlib, a core dependency, imported lazily)."""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ..errors import InvalidInputError, MissingDependencyError
from .report import _build

__all__ = ["plot_splines"]

_FORMATS = ("png", "svg", "pdf")


def _pyplot() -> Any:
    try:
        import matplotlib

        if not os.environ.get("DISPLAY") and not os.environ.get("MPLBACKEND"):
            matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as err:
        raise MissingDependencyError("plotting needs matplotlib (a core dependency of animkit; this install lacks it): pip install matplotlib") from err
    return plt


def plot_splines(
    kinds: Sequence[str],
    times: ArrayLike | None = None,
    values: ArrayLike | None = None,
    *,
    n_keys: int = 8,
    seed: int = 0,
    out: str | os.PathLike[str] | None = None,
    samples: int = 400,
) -> Any:
    """Draw several kinds on the same scalar keys: one column per kind, value on top, first derivative below.

    Parameters
    ----------
    kinds : sequence of str
        Kinds as accepted by :func:`animkit.splines.make` (plus ``"natural-periodic"``); kinds that need extra
        options (hermite tangents, bezier controls, tcb parameters, eased names) get random ones from ``seed``.
    times, values : array_like, optional
        Scalar keys ``(n_keys,)``; default random keys from ``seed``.
    out : path, optional
        Write the figure there (PNG/SVG/PDF by suffix) and return the path; otherwise return the Figure.
    """
    if not kinds:
        raise InvalidInputError("kinds must name at least one spline kind")
    if isinstance(samples, bool) or not isinstance(samples, (int, np.integer)) or samples < 2:
        raise InvalidInputError(f"samples must be an integer >= 2, got {samples!r}")
    path = None if out is None else Path(out)
    if path is not None and path.suffix.lower().lstrip(".") not in _FORMATS:
        raise InvalidInputError(
            f"out {str(path)!r}: unsupported image format {path.suffix!r}; expected one of "
            + ", ".join("." + f for f in _FORMATS))
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InvalidInputError(f"seed must be a non-negative integer, got {seed!r}")
    if isinstance(samples, (int, np.integer)) and samples > 1_000_000:
        raise InvalidInputError(f"samples must be at most 1000000, got {samples}")
    rng = np.random.default_rng(seed)
    if times is None:
        if isinstance(n_keys, bool) or not isinstance(n_keys, (int, np.integer)) or not 1 <= n_keys <= 10_000:
            raise InvalidInputError(f"n_keys must be an integer in [1, 10000], got {n_keys!r}")
        t = np.cumsum(rng.uniform(0.3, 1.5, n_keys))
    else:
        t = np.asarray(times, dtype=np.float64)
    v = rng.normal(size=t.size) if values is None else np.asarray(values, dtype=np.float64)
    if v.shape != t.shape:
        raise InvalidInputError(f"plot_splines draws scalar channels: times {t.shape} and values {v.shape} differ")
    if t.ndim != 1 or t.size == 0:
        raise InvalidInputError(f"plot_splines needs at least one key: times has shape {t.shape}")
    plt = _pyplot()
    span = t[-1] - t[0]
    q = np.linspace(t[0] - 0.05 * span, t[-1] + 0.05 * span, samples)
    fig, axes = plt.subplots(2, len(kinds), figsize=(3.2 * len(kinds), 4.8), sharex=True, squeeze=False)
    try:
        _draw(fig, axes, kinds, t, v, q, seed)
    except BaseException:
        plt.close(fig)
        raise
    if path is None:
        return fig
    try:
        fig.savefig(path, dpi=110)
    finally:
        plt.close(fig)
    return path


def _draw(fig: Any, axes: Any, kinds: Sequence[str], t: np.ndarray, v: np.ndarray, q: np.ndarray,
          seed: int) -> None:
    for j, kind in enumerate(kinds):
        s = _build(kind, t, v, np.random.default_rng(seed + 1))
        kt, kv = s.keys
        ax, ax1 = axes[0, j], axes[1, j]
        ax.plot(q, s(q), lw=1.6, color="C0")
        ax.plot(kt, kv, "o", ms=4, color="C3", label="keys")
        ax.set_title(kind)
        ax1.plot(q, s(q, nu=1), lw=1.2, color="C2")
        ax1.axhline(0.0, color="0.8", lw=0.6)
        for k in t:
            ax.axvline(k, color="0.92", lw=0.6, zorder=0)
            ax1.axvline(k, color="0.92", lw=0.6, zorder=0)
        ax1.set_xlabel("t [s]")
        if j == 0:
            ax.set_ylabel("value")
            ax1.set_ylabel("d value / dt")
    fig.tight_layout()
