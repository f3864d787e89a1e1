"""Test helpers importable from any test module: ``from _helpers import central_difference, DATA``."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

DATA = Path(__file__).resolve().parent / "data"
# ../shared beside the checkout (present on CI and developer machines, not in a user's clone)
SHARED = Path(__file__).resolve().parents[2] / "shared" / "data"


def central_difference(f: Callable[[np.ndarray], np.ndarray], x: np.ndarray, h: float = 1e-6) -> np.ndarray:
    """Jacobian of ``f`` at ``x`` by central differences: shape ``f(x).shape + x.shape``."""
    x = np.asarray(x, dtype=float)
    f0 = np.asarray(f(x))
    out = np.empty(f0.shape + x.shape)
    for idx in np.ndindex(x.shape):
        xp = x.copy()
        xm = x.copy()
        xp[idx] += h
        xm[idx] -= h
        out[(..., *idx)] = (np.asarray(f(xp)) - np.asarray(f(xm))) / (2 * h)
    return out


def shared_file(*parts: str) -> Path:
    """Path under ../shared/data, skipping the test when the shared folder is not beside the checkout."""
    p = SHARED.joinpath(*parts)
    if not p.exists():
        pytest.skip(f"shared data not available: {p}")
    return p


def run_cli(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, str]:
    """Run ``animkit ARGS`` in-process: (exit status, stdout, stderr)."""
    from animkit.cli.main import main

    code = 0
    try:
        main(list(args))
    except SystemExit as e:
        code = int(e.code or 0)
    out = capsys.readouterr()
    return code, out.out, out.err
