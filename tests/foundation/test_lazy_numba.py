"""numba is imported only when the backend policy chooses it: small FK, IK and skinning calls never import it."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import animkit

SRC = Path(animkit.__file__).resolve().parents[1]  # the package under test, wherever it is imported from

SCRIPT = """
import sys
import numpy as np
import animkit, animkit.rig, animkit.ik, animkit.skinning, animkit.io
from animkit.cli import main
assert "numba" not in sys.modules, "imported by an import"
from animkit.rig import Skeleton, forward_kinematics
from animkit.skinning import skeleton_capsule_weights, skin
sk = Skeleton.from_lecture([dict(name="a", extent=(0, 1, 0)), dict(name="b", parent="a", extent=(0, 1, 0))])
fk = forward_kinematics(sk, np.zeros((10, 2, 3)), dofs=True)
r = animkit.ik.solve(sk, {"b": [0.5, 1.2, 0.3]})
verts = np.random.default_rng(0).normal(size=(200, 3))
w = skeleton_capsule_weights(sk, verts, fallback="none")
skin(verts, w, fk.pose_from_bind, method="lbs")
skin(verts, w, fk.pose_from_bind, method="dqs")
print("numba" in sys.modules)
"""


def test_small_calls_never_import_numba():
    env = {**os.environ, "PYTHONPATH": str(SRC), "ANIMKIT_BACKEND": "auto"}
    out = subprocess.run([sys.executable, "-W", "ignore", "-c", SCRIPT], capture_output=True, text=True, env=env,
                         timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "False"
