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


def run_cli(*args: object) -> int:
    """Run ``animkit ARGS...`` in-process (arguments turned to strings); returns the exit status."""
    from animkit.cli.main import main

    try:
        main([str(a) for a in args])
    except SystemExit as e:
        return int(e.code or 0)
    return 0


def assert_gltf_clean(*paths: Path) -> None:
    """The Khronos validator reports 0 errors and 0 warnings on every file (skips when it is not installed,
    fails then under ANIMKIT_REQUIRE_GLTF_VALIDATOR=1; see tests/io/test_gltf_export.py)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("_gltf_export_for_helpers",
                                                  Path(__file__).resolve().parent / "io" / "test_gltf_export.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    for p, r in zip(paths, mod.validate(*paths)):
        assert r["issues"]["numErrors"] == 0 and r["issues"]["numWarnings"] == 0, (Path(p).name, mod.problems(r))
