"""The one backend policy (animkit.backend): explicit choices, the environment variable, and auto's accounting."""

from __future__ import annotations

import os
import sys
import time

import pytest

from animkit import backend
from animkit.errors import InvalidInputError, MissingDependencyError

K = backend.Kernel("test.kernel", "animkit.backend", numpy_seconds=1e-6, numba_seconds=1e-7,
                   compile_seconds=2.0, load_seconds=0.1, min_work=100)


@pytest.fixture(autouse=True)
def _fresh(monkeypatch):
    monkeypatch.delenv(backend.ENV_VAR, raising=False)
    backend._reset()
    yield
    backend._reset()


def test_explicit_numpy_never_compiles():
    assert backend.choose(K, 1e12, "numpy") == "numpy"


def test_explicit_numba_needs_numba(monkeypatch):
    monkeypatch.setattr(backend, "_available", False)
    with pytest.raises(MissingDependencyError, match="animkit\\[fast\\]"):
        backend.choose(K, 1, "numba")


def test_unknown_names_are_errors(monkeypatch):
    with pytest.raises(InvalidInputError, match="backend must be one of"):
        backend.choose(K, 1, "gpu")
    monkeypatch.setenv(backend.ENV_VAR, "cuda")
    with pytest.raises(InvalidInputError, match="ANIMKIT_BACKEND"):
        backend.choose(K, 1)


def test_environment_variable_is_read_per_call(monkeypatch):
    monkeypatch.setattr(backend, "_available", True)
    monkeypatch.setenv(backend.ENV_VAR, "numpy")
    assert backend.choose(K, 1e12) == "numpy"
    monkeypatch.setenv(backend.ENV_VAR, "numba")
    assert backend.choose(K, 1) == "numba"


def test_auto_pays_back_the_cold_compile_before_switching(monkeypatch):
    # cold: readying costs import (if numba is not imported yet) + 2 s compile; each unit of work saves 0.9 us
    monkeypatch.setattr(backend, "_available", True)
    monkeypatch.setattr(backend, "cached_on_disk", lambda kernel: False)
    cost = backend.readying_seconds(K)
    assert cost == pytest.approx((0.0 if "numba" in sys.modules else backend.IMPORT_SECONDS)
                                 + backend.RUNTIME_SECONDS + K.compile_seconds)
    per_unit = K.numpy_seconds - K.numba_seconds
    calls = int(cost / per_unit / 1e5)  # calls of 1e5 units each before the saving covers the cost
    choices = [backend.choose(K, 1e5) for _ in range(calls + 2)]
    first = choices.index("numba")
    assert first in (calls - 1, calls, calls + 1)
    assert set(choices[:first]) == {"numpy"} and set(choices[first:]) == {"numba"}
    assert backend.choose(K, 50) == "numpy"  # below min_work even a ready kernel loses


def test_auto_with_a_disk_cache_switches_sooner(monkeypatch):
    monkeypatch.setattr(backend, "_available", True)
    monkeypatch.setattr(backend, "cached_on_disk", lambda kernel: True)
    cost = backend.readying_seconds(K)
    assert cost == pytest.approx((0.0 if "numba" in sys.modules else backend.IMPORT_SECONDS)
                                 + backend.RUNTIME_SECONDS + K.load_seconds)
    needed = cost / (K.numpy_seconds - K.numba_seconds)
    assert backend.choose(K, needed * 0.9) == "numpy"
    assert backend.choose(K, needed * 0.2) == "numba"  # the work done so far counts


def test_auto_without_numba_is_numpy(monkeypatch):
    monkeypatch.setattr(backend, "_available", False)
    assert backend.choose(K, 1e15) == "numpy"


def test_the_runtime_start_is_paid_once_per_process(monkeypatch):
    monkeypatch.setattr(backend, "_available", True)
    monkeypatch.setattr(backend, "cached_on_disk", lambda kernel: True)
    other = backend.Kernel("test.other", "animkit.backend", 1e-6, 1e-7, 2.0, 0.1)
    first = backend.readying_seconds(K)
    backend.mark_ready(other)  # another kernel is ready: numba's runtime has started
    assert backend.readying_seconds(K) == pytest.approx(first - backend.RUNTIME_SECONDS)


def test_mark_ready_makes_auto_use_numba(monkeypatch):
    monkeypatch.setattr(backend, "_available", True)
    backend.mark_ready(K)
    assert backend.choose(K, 100) == "numba"


def test_cached_on_disk_finds_numba_index_files(tmp_path, monkeypatch):
    pkg = tmp_path / "fakepkg_for_backend"
    (pkg / "__pycache__").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    src = pkg / "_kern.py"
    src.write_text("x = 1\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    kern = backend.Kernel("fake", "fakepkg_for_backend._kern", 1.0, 0.1, 1.0)
    assert not backend.cached_on_disk(kern)
    backend._reset()

    nbi = pkg / "__pycache__" / f"_kern.fn-3.py{sys.version_info[0]}{sys.version_info[1]}.nbi"
    nbi.write_bytes(b"")
    assert backend.cached_on_disk(kern)
    backend._reset()
    later = time.time() + 100
    os.utime(src, (later, later))  # source edited after the cache was written: stale
    assert not backend.cached_on_disk(kern)


def test_use_threads_small_work_is_single_threaded():
    assert backend.use_threads(10, min_work=1000) is False
