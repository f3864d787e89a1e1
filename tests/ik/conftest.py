"""Make the IK test helpers (``_rigs``) importable under ``--import-mode=importlib``; the ``both_backends``
fixture runs a test module once per kernel (``ANIMKIT_BACKEND=numpy``, then ``numba`` when installed), so the
compiled solver and FK are exercised by every test that used to reach them through ``auto``."""

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

from animkit.backend import numba_available


@pytest.fixture(scope="module", params=["numpy", pytest.param("numba", marks=pytest.mark.skipif(
    not numba_available(), reason="no numba"))])
def both_backends(request):
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("ANIMKIT_BACKEND", request.param)
        yield request.param
