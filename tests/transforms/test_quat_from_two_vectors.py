"""quat_from_two_vectors: the shortest-arc rotation taking one direction to another."""

from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from animkit.transforms import quat_angle_between, quat_from_two_vectors, quat_rotate

vec = st.lists(st.floats(-10, 10), min_size=3, max_size=3).filter(lambda v: np.linalg.norm(v) > 1e-3)


@given(a=vec, b=vec)
def test_rotates_a_onto_b_by_the_angle_between(a, b):
    a, b = np.asarray(a), np.asarray(b)
    q = quat_from_two_vectors(a, b)
    ua, ub = a / np.linalg.norm(a), b / np.linalg.norm(b)
    assert_allclose(np.linalg.norm(q), 1.0, atol=1e-12)
    assert_allclose(quat_rotate(q, ua), ub, atol=1e-9)
    angle = np.arccos(np.clip(ua @ ub, -1, 1))
    assert_allclose(quat_angle_between(q, [0, 0, 0, 1]), angle, atol=1e-6)


def test_opposite_parallel_zero_and_batched():
    for a in ([1.0, 0, 0], [0, 1.0, 0], [0.3, -0.2, 0.9]):
        q = quat_from_two_vectors(a, -np.asarray(a))
        assert_allclose(quat_rotate(q, a), -np.asarray(a), atol=1e-12)
    assert_allclose(quat_from_two_vectors([0, 2.0, 0], [0, 5.0, 0]), [0, 0, 0, 1], atol=0)
    assert_allclose(quat_from_two_vectors([0, 0, 0], [1.0, 0, 0]), [0, 0, 0, 1], atol=0)
    rng = np.random.default_rng(1)
    a, b = rng.normal(size=(2, 3, 3)), rng.normal(size=(2, 3, 3))
    q = quat_from_two_vectors(a, b)
    assert q.shape == (2, 3, 4)
    assert_allclose(quat_rotate(q, a / np.linalg.norm(a, axis=-1, keepdims=True)),
                    b / np.linalg.norm(b, axis=-1, keepdims=True), atol=1e-12)
