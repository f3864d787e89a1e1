"""Motions shared by the cleanup tests: two real CMU walks (read once per session); ``_synth`` importable."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from _helpers import DATA
from animkit.io.bvh import read_bvh

sys.path.insert(0, str(Path(__file__).resolve().parent))


@pytest.fixture(scope="session")
def walk():
    """CMU 02_01 (walk, 120 fps, 344 frames), without the T-pose frame the conversion put first."""
    m = read_bvh(DATA / "bvh" / "cmu_02_01.bvh").motion
    return m.take(np.arange(1, m.n_frames))


@pytest.fixture(scope="session")
def walk_tpose():
    """CMU 02_01 as the file has it (frame 0 is a T-pose)."""
    return read_bvh(DATA / "bvh" / "cmu_02_01.bvh").motion


@pytest.fixture(scope="session")
def walk131():
    """CMU 131_01 (start, walk, stop; 3ds Max release: two Euler orders, knees clamped straight), 994 frames."""
    return read_bvh(DATA / "bvh" / "cmu_131_01_max.bvh").motion
