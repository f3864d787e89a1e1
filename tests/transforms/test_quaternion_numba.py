"""The compiled quaternion twins (animkit.transforms.quaternion_numba) equal transforms/quaternion.py; the small-
and large-batch paths of quat_multiply agree; quat_exp of huge finite rotation vectors stays unit (no NaN)."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.spatial.transform import Rotation

from animkit import backend
from animkit.transforms import quat_exp, quat_multiply
from animkit.transforms import quaternion as quaternion_mod

needs_numba = pytest.mark.skipif(not backend.numba_available(), reason="numba not installed")


def test_quat_multiply_small_and_large_batches_agree(rng, monkeypatch):
    a = rng.normal(size=(300, 4))
    b = rng.normal(size=(300, 4))
    small = quat_multiply(a, b)  # 2400 elements: the outer-product path
    monkeypatch.setattr(quaternion_mod, "_SMALL_PRODUCT", 0)
    large = quat_multiply(a, b)  # the component formula
    assert_allclose(small, large, rtol=0, atol=1e-14)
    ra, rb = Rotation.from_quat(a), Rotation.from_quat(b)
    assert_allclose(Rotation.from_quat(small).as_matrix(), (ra * rb).as_matrix(), atol=1e-12)
    # broadcasting: one quaternion against a batch, and batch shapes (), (2, 3)
    assert quat_multiply(a[0], b[:5].reshape(5, 1, 4)).shape == (5, 1, 4)
    assert quat_multiply(a[0], b[0]).shape == (4,)
    assert_allclose(quat_multiply(a[:6].reshape(2, 3, 4), b[:6].reshape(2, 3, 4)).reshape(6, 4), small[:6],
                    rtol=0, atol=1e-15)


@pytest.mark.parametrize("scale", [1e100, 1e154, 1e155, 1e200, 1e307])
def test_quat_exp_of_huge_rotation_vectors_is_a_unit_quaternion(scale):
    v = np.array([[1.0, -2.0, 0.5], [0.0, 0.0, 3.0]]) * scale
    q = quat_exp(v)
    assert np.isfinite(q).all()
    assert_allclose(np.linalg.norm(q, axis=-1), 1.0, atol=1e-12)
    # the axis survives: the vector part is parallel to v
    cross = np.cross(q[:, :3], v / np.linalg.norm(v / scale, axis=-1, keepdims=True) / scale)
    assert_allclose(cross, 0.0, atol=1e-12)


@needs_numba
def test_quat_multiply_twin(rng):
    from animkit.transforms.quaternion_numba import quat_multiply as nb_mul

    a = rng.normal(size=(50, 4))
    b = rng.normal(size=(50, 4))
    ref = quat_multiply(a, b)
    got = np.array([nb_mul(*x, *y) for x, y in zip(a, b)])
    assert_allclose(got, ref, rtol=0, atol=1e-15)


@needs_numba
def test_quat_exp_twin(rng):
    from animkit.transforms.quaternion_numba import quat_exp as nb_exp

    v = np.concatenate([rng.normal(size=(40, 3)), rng.normal(size=(5, 3)) * 1e-7, [[0.0, 0.0, 0.0]],
                        rng.normal(size=(4, 3)) * 1e200])
    ref = quat_exp(v)
    got = np.array([nb_exp(*x) for x in v])
    assert_allclose(got, ref, rtol=0, atol=4e-16)
