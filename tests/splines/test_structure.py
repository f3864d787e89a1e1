"""The curve core's structure: no import cycle inside animkit.splines (function-level imports count), no private
name of splines used by another package, the Spline protocol and one derivative type per family, and numba never
imported unless a backend chooses it (checked with ``python -X importtime``)."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import animkit
from animkit.animation import Channel
from animkit.errors import InvalidInputError
from animkit.splines import (
    AngularVelocity,
    BSpline,
    EasedSpline,
    PiecewiseCubic,
    QuaternionSpline,
    Spline,
    delete_key,
    insert_key,
    make,
    make_rotation,
    move_key,
    wrap_time,
)

SRC = Path(animkit.__file__).resolve().parent


def _imports(path: Path, package: str) -> list[tuple[str, list[str]]]:
    """(module, names) of every import in a file, function-level ones included, resolved to absolute names."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(a.name, []) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            names = [a.name for a in node.names]
            if node.module is None:  # "from . import x": the submodules x
                out += [(f"{mod}.{n}", []) for n in names]
            else:
                out.append((mod, names))
    return out


def _module_name(path: Path) -> tuple[str, str]:
    rel = path.relative_to(SRC.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
        return ".".join(parts), ".".join(parts)
    return ".".join(parts), ".".join(parts[:-1])


def test_the_splines_package_has_no_import_cycle():
    mods = {}
    for p in sorted((SRC / "splines").glob("*.py")):
        name, pkg = _module_name(p)
        mods[name] = {m for m, _ in _imports(p, pkg) if m.startswith("animkit.splines.")}
    inner = {m: {d for d in deps if d in mods and d != m} for m, deps in mods.items() if m != "animkit.splines"}
    # depth-first search for a cycle among the submodules (the package __init__ only re-exports)
    state: dict[str, int] = {}

    def visit(m: str, path: list[str]) -> None:
        state[m] = 1
        for d in inner.get(m, ()):
            if state.get(d) == 1:
                raise AssertionError(f"import cycle: {' -> '.join([*path, m, d])}")
            if d not in state:
                visit(d, [*path, m])
        state[m] = 2

    for m in inner:
        if m not in state:
            visit(m, [])
    # and no submodule imports the package itself (which would import every kind back)
    for m, deps in mods.items():
        assert "animkit.splines" not in deps or m == "animkit.splines", m


def test_no_private_splines_name_is_used_outside_the_package():
    for p in sorted(SRC.rglob("*.py")):
        name, pkg = _module_name(p)
        if name.startswith("animkit.splines"):
            continue
        for mod, names in _imports(p, pkg):
            if not mod.startswith("animkit.splines"):
                continue
            private_mod = any(part.startswith("_") for part in mod.split(".")[2:])
            private_names = [n for n in names if n.startswith("_")]
            assert not private_mod and not private_names, f"{name} imports {mod} {private_names}"


def test_numba_is_not_imported_unless_chosen():
    code = """
import numpy as np
from animkit.splines import make, make_rotation
from animkit.animation import Channel, Clip
s = make("natural", np.arange(50.0), np.sin(np.arange(50.0)))
s(np.linspace(0, 49, 200_000)); s(3.3)
r = make_rotation("squad", [0, 1, 2], [[0, 0, 0, 1], [0, 0, 1, 1], [0, 1, 0, 1]])
clip = Clip("c", None, [Channel("a/x", [0, 1], [0.0, 1.0]), Channel("a/rotation", [0, 2], [[0, 0, 0, 1], [1, 0, 0, 0]])])
clip.sample(np.linspace(0, 2, 1000)); r(0.5)
import sys
print("numba" in sys.modules)
"""
    env = {"ANIMKIT_BACKEND": "auto", "PATH": "/usr/bin:/bin"}
    import os

    env = {**os.environ, **env}
    r = subprocess.run([sys.executable, "-X", "importtime", "-c", code], capture_output=True, text=True, env=env,
                       timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stdout.strip() == "False"
    imported = [line.rsplit("|", 1)[-1].strip() for line in r.stderr.splitlines() if "|" in line]
    assert not [m for m in imported if m == "numba" or m.startswith("numba.")]
    assert "animkit.splines.ppoly" in imported  # (the check does see animkit's own imports)


def _families(rng):
    t = np.cumsum(rng.uniform(0.2, 1.0, 6))
    v = rng.normal(size=6)
    return {
        "piecewise": make("natural", t, v),
        "eased": make("eased", t, v, easing="sine-in-out"),
        "bspline-class": BSpline(np.concatenate([[t[0]] * 4, t[2:4], [t[-1]] * 4]), rng.normal(size=6), 3),
        "rotation": make_rotation("squad", t, Rotation.random(6, rng=rng).as_quat()),
    }


def test_every_family_follows_the_spline_protocol_with_one_derivative_type(rng):
    fam = _families(rng)
    expected = {"piecewise": PiecewiseCubic, "eased": EasedSpline, "bspline-class": BSpline,
                "rotation": AngularVelocity}
    for name, s in fam.items():
        assert isinstance(s, Spline), name
        d = s.derivative()
        assert type(d) is expected[name], name
        assert isinstance(d, Spline), name
        q = np.linspace(float(s.knots[0]), float(s.knots[-1]), 9)
        np.testing.assert_allclose(d(q), s(q, 1), rtol=1e-12, atol=1e-12, err_msg=name)
        assert s(q, backend="numpy").shape == (9, *s.value_shape)
        with pytest.raises(InvalidInputError, match="backend must be one of"):
            s(q, backend="gpu")
    assert isinstance(make("linear", [0, 1], [0.0, 1.0]), PiecewiseCubic)
    assert isinstance(make("linear", [0, 1], [0.0, 1.0], easing="quad-in"), EasedSpline)
    assert isinstance(make_rotation("slerp", [0, 1], [[0, 0, 0, 1], [0, 0, 1, 0]]), QuaternionSpline)
    with pytest.raises(InvalidInputError, match="no analytic derivative"):
        fam["rotation"].derivative().derivative()
    assert isinstance(Channel("a/b", [0, 1], [0.0, 1.0]).spline, Spline)


def test_eased_derivative_extrapolates_as_a_curve_of_its_own(rng):
    t = np.array([0.0, 1.0, 2.0])
    for mode in ("hold", "linear", "cycle", "ping-pong"):
        s = make("eased", t, [0.0, 1.0, 0.5], easing="quad-in-out", extrapolate=mode)
        d = s.derivative()
        p = make("natural", t, [0.0, 1.0, 0.5], extrapolate=mode)
        dp = p.derivative()
        q = np.array([-0.7, 2.6, 5.3])
        if mode == "hold":  # the derivative curve holds its own end values (as PiecewiseCubic.derivative)
            np.testing.assert_allclose(d(q), s(np.clip(q, 0, 2), 1))
            np.testing.assert_allclose(dp(q), p(np.clip(q, 0, 2), 1))
        elif mode == "linear":  # continues along its own end slope (the second derivative of s)
            np.testing.assert_allclose(d(q[:1]), s(0.0, 1) + (q[0] - 0.0) * s(0.0, 2))
        else:  # replays its own values (no sign flip on backward ping-pong passes, as PiecewiseCubic.derivative)
            w = wrap_time(q, 0.0, 2.0, mode)
            np.testing.assert_allclose(d(q), s(w, 1), atol=1e-12)
            np.testing.assert_allclose(dp(q), p(w, 1), atol=1e-12)


def test_editing_needs_a_recipe_and_keeps_the_input(rng):
    s = make("catmull-rom", [0.0, 1.0, 2.0, 3.0], [0.0, 1.0, 0.0, 1.0])
    assert s.recipe is not None and s.recipe.kind == "catmull-rom"
    m = move_key(s, 1, value=2.0)
    assert s.keys[1][1] == 1.0 and m.keys[1][1] == 2.0
    assert insert_key(s, 0.5).n_keys == 5 and delete_key(s, 0).n_keys == 3
    for no_recipe in (s.derivative(), PiecewiseCubic([0.0, 1.0], np.zeros((4, 1))),
                      make("eased", [0.0, 1.0], [0.0, 1.0], easing="sine-in").derivative()):
        with pytest.raises(InvalidInputError, match="key editing needs a spline made by make"):
            move_key(no_recipe, 0, value=1.0)
