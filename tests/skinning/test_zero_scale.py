"""Skinning with a zero-scaled joint collapses what it weighs, as the glTF formula and three.js do (issue #11)."""

from __future__ import annotations

import numpy as np
from numpy.testing import assert_allclose


def test_skinning_collapses_what_a_zero_scaled_joint_weighs() -> None:
    """LBS and DQS (numpy and numba): a joint whose skin matrix has a zero linear part maps every vertex to its
    translation; blended vertices take their weights' share, normals of a singular blend are kept."""
    from animkit.skinning import dual_quaternion_skinning, linear_blend_skinning

    v = np.array([[0.0, 1.0, 0.0], [0.0, 2.0, 0.0], [1.0, 1.0, 0.0]])
    n = np.eye(3)
    j = np.array([[0, 1], [1, 0], [0, 1]])
    w = np.array([[0.5, 0.5], [1.0, 0.0], [0.2, 0.8]])
    m = np.tile(np.eye(4), (2, 1, 1))
    m[1, :3, :3] = 0.0
    m[1, :3, 3] = [0.0, 5.0, 0.0]
    want = np.array([0.5 * v[0] + [0, 2.5, 0], [0, 5, 0], 0.2 * v[2] + [0, 4, 0]])
    for f in (linear_blend_skinning, dual_quaternion_skinning):
        for backend in ("numpy", "numba"):
            pos, nrm = f(v, j, w, m, n, backend=backend)
            assert_allclose(pos, want, atol=1e-12)
            assert_allclose(nrm[1], n[1], atol=1e-12)  # weighed only by the collapsed joint: kept
            assert np.isfinite(nrm).all()
