"""The fuzz targets (fuzz/targets.py) without a fuzzer: seeds and stored crash inputs go through each target,
the harness itself flags foreign exceptions and warnings, and the runner runs a few seconds when atheris is there."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
import time
import warnings
from pathlib import Path
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parents[2]
REGRESSIONS = ROOT / "tests" / "data" / "fuzz"


def _targets() -> Any:
    spec = importlib.util.spec_from_file_location("animkit_fuzz_targets", ROOT / "fuzz" / "targets.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


T = _targets()


@pytest.mark.parametrize("target", T.TARGETS)
def test_seeds_are_built_from_repository_files_and_load(target: str) -> None:
    items = T.seeds(target)
    assert len(items) >= 2
    assert all(len(data) <= T.MAX_SEED_BYTES for _, data in items)
    for name, data in items:
        t0 = time.perf_counter()
        T.TARGET_FUNCTIONS[target](data)
        assert time.perf_counter() - t0 < 10.0, name


# crash inputs whose fix belongs to other work (see tests/data/fuzz/README.md): expected to fail until fixed;
# when one passes, remove it from here (it then guards the fix)
OPEN = {
    "gltf/zero-scale-matrix-riggedsimple.glb": "issue #11, 'Memory and singular matrices on legal files': a node "
                                               "matrix with a zero column (scale 0, legal) makes _skeleton_from_skin's "
                                               "np.linalg.solve raise an untyped LinAlgError",
}


def _regressions() -> list[Any]:
    out = []
    for p in sorted(REGRESSIONS.glob("*/*")):
        if p.parent.name not in T.TARGETS:
            continue
        key = f"{p.parent.name}/{p.name}"
        marks = [pytest.mark.xfail(reason=OPEN[key], strict=False)] if key in OPEN else []
        out.append(pytest.param(p.parent.name, p, id=key, marks=marks))
    return out


def test_there_are_stored_crash_inputs() -> None:
    assert _regressions()
    names = {f"{p.parent.name}/{p.name}" for p in REGRESSIONS.glob("*/*")}
    assert set(OPEN) <= names


@pytest.mark.parametrize(("target", "path"), _regressions())
def test_stored_crash_inputs_stay_fixed(target: str, path: Path) -> None:
    T.check(target, path.read_bytes())  # no known crash skipped here


def test_known_open_crashes_are_skipped_only_while_fuzzing() -> None:
    data = (REGRESSIONS / "gltf" / "zero-scale-matrix-riggedsimple.glb").read_bytes()
    try:
        T.check("gltf", data)
    except Exception as err:  # still open: the fuzz target skips exactly this one
        assert (type(err).__name__, T._innermost_animkit_function(err)) in T.KNOWN_OPEN
        T.target_gltf(data)
    else:  # fixed: drop it from KNOWN_OPEN and OPEN
        pytest.skip("the zero-scale crash is fixed: remove it from fuzz/targets.py KNOWN_OPEN and OPEN here")


def test_the_harness_flags_foreign_exceptions_and_warnings(monkeypatch: pytest.MonkeyPatch) -> None:
    import animkit.io
    from animkit.errors import InputFileError

    def raises(exc: BaseException) -> Any:
        def load(*_a: Any, **_k: Any) -> None:
            raise exc
        return load

    monkeypatch.setattr(animkit.io, "load", raises(InputFileError("bad file")))
    T.target_rig(b"{}")  # animkit's own error: allowed
    monkeypatch.setattr(animkit.io, "load", raises(ValueError("boom")))
    with pytest.raises(ValueError, match="boom"):
        T.target_rig(b"{}")

    def warns(*_a: Any, **_k: Any) -> None:
        warnings.warn("overflow encountered", RuntimeWarning, stacklevel=1)

    monkeypatch.setattr(animkit.io, "load", warns)
    with pytest.raises(RuntimeWarning):
        T.target_bvh(b"HIERARCHY")


def test_runner_runs_a_target_for_a_few_seconds(tmp_path: Path) -> None:
    pytest.importorskip("atheris")
    res = subprocess.run([sys.executable, str(ROOT / "fuzz" / "run.py"), "--seconds", "4", "--target", "rig",
                          "--work", str(tmp_path / "work"), "--crashes", str(tmp_path / "crashes"), "--seed", "1"],
                         capture_output=True, text=True, timeout=180)
    assert res.returncode == 0, res.stderr[-2000:]
    line = res.stdout.strip().splitlines()[-1]
    assert line.startswith("fuzz rig: ") and "crashes 0" in line
    n_exec = int(line.split()[2])
    assert n_exec > 50
    assert len(list((tmp_path / "work" / "rig" / "corpus").iterdir())) > 0
