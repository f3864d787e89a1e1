"""Capsule weights against the lecture's formula (hand cases, a naive per-vertex loop, the dense computation)."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from animkit.backend import numba_available
from animkit.errors import AnimkitWarning, InvalidInputError
from animkit.skinning import (
    SkinWeights,
    UncoveredVertexWarning,
    capsule_weights,
    limit_influences,
    segment_distance,
    skeleton_capsule_weights,
)
from animkit.skinning.weights import _capsule_weights_dense


def naive_capsule_weights(p, a, b, r, k):
    """Per-vertex Python loop straight from the lecture; returns the dense (V, J) top-k renormalized weights."""
    out = np.zeros((len(p), len(a)))
    for i in range(len(p)):
        w_hat = []
        dists = []
        for j in range(len(a)):
            e = [b[j][c] - a[j][c] for c in range(3)]
            q = [p[i][c] - a[j][c] for c in range(3)]
            ee = sum(x * x for x in e)
            t = 0.0 if ee == 0 else min(1.0, max(0.0, sum(q[c] * e[c] for c in range(3)) / ee))
            closest = [a[j][c] + t * e[c] for c in range(3)]
            d = math.dist(p[i], closest)
            dists.append(d)
            w_hat.append(max(0.0, r[j] - d) / r[j])
        total = sum(w_hat)
        if total == 0:  # documented fallback: nearest bone
            out[i, int(np.argmin(dists))] = 1.0
            continue
        w = [x / total for x in w_hat]
        keep = sorted(range(len(a)), key=lambda j: (-w[j], j))[:k]
        s = sum(w[j] for j in keep)
        for j in keep:
            if w[j] > 0:
                out[i, j] = w[j] / s
    return out


def tree_rig(rng, n_bones, n_verts, noise=0.3, radius=0.6):
    """Bones grown from their parents' tips (so joints are shared: exact distance ties), vertices near bones."""
    a = np.zeros((n_bones, 3))
    b = np.zeros((n_bones, 3))
    for j in range(n_bones):
        a[j] = b[rng.integers(0, j)] if j else 0.0
        d = rng.normal(size=3)
        b[j] = a[j] + d / np.linalg.norm(d)
    pick = rng.integers(0, n_bones, n_verts)
    t = rng.random((n_verts, 1))
    verts = a[pick] + t * (b[pick] - a[pick]) + rng.normal(scale=noise, size=(n_verts, 3))
    return verts, a, b, np.full(n_bones, radius)


def test_segment_distance_hand_cases():
    a, b = np.array([0.0, 0, 0]), np.array([0.0, 2, 0])
    assert_allclose(segment_distance([1.0, 1, 0], a, b), 1.0)  # t = 0.5
    assert_allclose(segment_distance([0.0, 2.5, 0], a, b), 0.5)  # t clipped to 1: distance to the tip
    assert_allclose(segment_distance([0.0, -3, 4], a, b), 5.0)  # t clipped to 0: distance to the base
    assert_allclose(segment_distance([3.0, 4, 0], a, a), 5.0)  # zero-length bone: distance to the point
    got = segment_distance(np.tile([1.0, 1, 0], (2, 3, 1)), a, b)
    assert got.shape == (2, 3)


def test_capsule_weights_hand_case_from_the_lecture_formula():
    # bone 0 along +y from the origin (length 2), bone 1 along +x from its tip, both r = 1
    a = [[0, 0, 0], [0, 2, 0]]
    b = [[0, 2, 0], [2, 2, 0]]
    verts = [
        [0.5, 1.0, 0],  # d0 = 0.5 -> w_hat 0.5; bone 1: t = 1/4, closest (0.5, 2, 0), d = 1 -> 0
        [0.2, 1.8, 0],  # d0 = 0.2, d1 = 0.2 -> 0.8 each -> 1/2, 1/2
        [0.3, 1.6, 0],  # d0 = 0.3 -> 0.7; t1 = 0.15, d1 = 0.4 -> 0.6; -> 7/13, 6/13
        [0.0, 2.5, 0],  # beyond bone 0's tip: d0 = 0.5 -> 0.5; t1 = 0, d1 = 0.5 -> 0.5
    ]
    sw = capsule_weights(verts, a, b, [1.0, 1.0], k=4)
    assert_allclose(sw.to_dense(), [[1, 0], [0.5, 0.5], [7 / 13, 6 / 13], [0.5, 0.5]], atol=1e-15)
    assert sw.indices.shape == (4, 4) and sw.weights.shape == (4, 4)
    assert_array_equal(sw.indices[2, :2], [0, 1])  # slots sorted by decreasing weight
    assert_array_equal(sw.indices[:, 2:], 0)  # padding: index 0, weight 0
    assert_array_equal(sw.weights[:, 2:], 0)


def test_capsule_weights_zero_length_bone_is_a_sphere():
    sw = capsule_weights([[5.5, 0, 0], [5, 0.25, 0]], [[5.0, 0, 0]], [[5.0, 0, 0]], 1.0, k=1)
    assert_allclose(sw.weights, [[1.0], [1.0]])
    w_hat_check = capsule_weights([[5.5, 0, 0]], [[5.0, 0, 0], [0, 0, 0]], [[5.0, 0, 0], [0, 0, 0]], [1.0, 5.0 / 4])
    # w_hat = 0.5 for the sphere at 5 and (1.25 - 5.5)/1.25 < 0 for the one at the origin
    assert_allclose(w_hat_check.to_dense(), [[1.0, 0.0]])


BACKENDS = ["numpy", pytest.param("numba", marks=pytest.mark.skipif(not numba_available(), reason="no numba"))]


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("k", [1, 2, 3, 8])
def test_capsule_weights_match_a_naive_per_vertex_loop(rng, k, backend):
    verts, a, b, r = tree_rig(rng, 7, 150)
    r = r * rng.uniform(0.7, 1.5, len(r))
    verts[:3] = b[[0, 2, 4]] + [0.05, 0, 0]  # right next to shared joints: exact ties
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UncoveredVertexWarning)
        sw = capsule_weights(verts, a, b, r, k=k, backend=backend)
    ref = naive_capsule_weights(verts.tolist(), a.tolist(), b.tolist(), r.tolist(), k)
    assert sw.n_influences == k
    assert_allclose(sw.to_dense(), ref, atol=1e-12)


@pytest.mark.parametrize("backend", BACKENDS)
def test_capsule_weights_equal_the_dense_computation(rng, backend):
    verts, a, b, r = tree_rig(rng, 30, 6000, noise=0.35)
    r[7] = 0.0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UncoveredVertexWarning)
        sw = capsule_weights(verts, a, b, r, k=4, backend=backend)
    dense, ref = _capsule_weights_dense(verts, a, b, r, k=4)
    assert_array_equal(sw.indices, ref.indices)
    assert_allclose(sw.weights, ref.weights, rtol=0, atol=1e-15)
    # and the dense matrix itself is the lecture's normalized w (partition of unity before the top-k)
    assert_allclose(dense.sum(axis=1), 1.0)


def test_partition_of_unity_and_top_k_ordering(rng):
    verts, a, b, r = tree_rig(rng, 12, 2000, noise=0.2, radius=0.8)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UncoveredVertexWarning)
        sw = capsule_weights(verts, a, b, r, k=3)
    assert_allclose(sw.weights.sum(axis=1), 1.0, atol=1e-12)
    assert (sw.weights >= 0).all() and (sw.weights <= 1).all()
    assert (np.diff(sw.weights, axis=1) <= 0).all()  # slots sorted by decreasing weight
    # top-k keeps the k largest of the full normalized row
    full = _capsule_weights_dense(verts, a, b, r, k=12)[0]
    kth = -np.sort(-full, axis=1)[:, 2]
    kept_min = np.where(sw.weights > 0, np.take_along_axis(full, sw.indices, 1), np.inf)
    assert (kept_min.min(axis=1) >= kth - 1e-15).all()


@pytest.mark.parametrize("backend", BACKENDS)
def test_fallback_nearest_warns_with_a_count(backend):
    a, b = [[0, 0, 0], [10, 0, 0]], [[1, 0, 0], [11, 0, 0]]
    verts = [[0.5, 0.1, 0], [3, 5, 0], [9, -5, 0], [10.5, 0, 0.2]]
    with pytest.warns(UncoveredVertexWarning, match="2 of 4 vertices") as rec:
        sw = capsule_weights(verts, a, b, [0.5, 0.5], backend=backend)
    assert rec[0].message.count == 2
    assert issubclass(UncoveredVertexWarning, AnimkitWarning)
    assert_allclose(sw.to_dense(), [[1, 0], [1, 0], [0, 1], [0, 1]])


def test_fallback_none_and_error():
    a, b = [[0, 0, 0]], [[1, 0, 0]]
    with pytest.warns(UncoveredVertexWarning, match="stay zero"):
        sw = capsule_weights([[0, 0, 0], [5, 5, 5]], a, b, 0.5, fallback="none")
    assert_allclose(sw.to_dense(), [[1], [0]])
    with pytest.raises(InvalidInputError, match="vertex 1"):
        capsule_weights([[0, 0, 0], [5, 5, 5]], a, b, 0.5, fallback="error")


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"radii": [1.0, -0.5]}, "radii must be >= 0; radii\\[1\\]=-0.5"),
        ({"radii": [0.0, 0.0]}, "at least one bone needs a positive radius"),
        ({"radii": [1.0]}, "radii must be a scalar or have shape \\(2,\\)"),
        ({"vertices": [[0, 0]]}, "vertices must have shape"),
        ({"vertices": [[0, np.nan, 0]]}, "vertices must be finite"),
        ({"bone_b": [[0, 1, 0]]}, "bone_b must have the shape of bone_a"),
        ({"k": 0}, "k must be a positive integer"),
        ({"fallback": "closest"}, "fallback must be"),
        ({"backend": "gpu"}, "backend must be"),
        # squared distances would overflow to inf and give NaN-driven, silently wrong weights
        ({"vertices": [[0, 1e300, 0]]}, "vertices must be at most 1e\\+150"),
        ({"radii": [1e200, 1.0]}, "radii must be at most"),
    ],
)
def test_capsule_weights_bad_input(kwargs, match):
    args = {"vertices": [[0, 0, 0]], "bone_a": [[0, 0, 0], [0, 1, 0]], "bone_b": [[0, 1, 0], [0, 2, 0]],
            "radii": [1.0, 1.0]}
    args.update(kwargs)
    with pytest.raises(InvalidInputError, match=match):
        capsule_weights(**args)


def test_skin_weights_container():
    sw = SkinWeights([[0, 2], [1, 1], [0, 0]], [[0.25, 0.75], [0.5, 0.5], [0, 0]], 3)
    assert sw.indices.dtype == np.int32 and not sw.indices.flags.writeable and not sw.weights.flags.writeable
    dense = sw.to_dense()
    assert_allclose(dense, [[0.25, 0, 0.75], [0, 1.0, 0], [0, 0, 0]])  # repeated joint 1 adds up
    csr = sw.to_csr()
    assert_allclose(csr.toarray(), dense)
    assert csr.nnz == 3  # zeros dropped, duplicates summed
    back = SkinWeights.from_dense(dense)
    assert back.n_influences == 2
    assert_allclose(back.to_dense(), dense)
    assert_allclose(sw.total(), [1, 1, 0])
    one = limit_influences(sw, 1)
    assert_allclose(one.to_dense(), [[0, 0, 1], [0, 1, 0], [0, 0, 0]])
    assert_allclose(SkinWeights([[1, 0]], [[2.0, 2.0]], 2).normalized().weights, [[0.5, 0.5]])
    assert repr(sw) == "SkinWeights(n_vertices=3, n_influences=2, n_joints=3, dtype=float64)"


def test_limit_influences_ties_go_to_the_lower_joint():
    sw = SkinWeights([[3, 1, 2]], [[0.4, 0.4, 0.2]], 4)
    got = limit_influences(sw, 1)
    assert_array_equal(got.indices, [[1]])
    assert_allclose(got.weights, [[1.0]])
    wide = limit_influences(sw, 5, normalize=False)
    assert_array_equal(wide.indices, [[1, 3, 2, 0, 0]])
    assert_allclose(wide.weights, [[0.4, 0.4, 0.2, 0, 0]])


@pytest.mark.parametrize(
    ("indices", "weights", "n_joints", "match"),
    [
        ([[0, 3]], [[0.5, 0.5]], 3, "indices must lie in \\[0, 3\\); indices\\[0, 1\\]=3"),
        ([[0, -1]], [[0.5, 0.5]], 3, "indices must lie in"),
        ([[0, 1]], [[0.5, -0.5]], 3, "non-negative; weights\\[0, 1\\]=-0.5"),
        ([[0, 1]], [[0.5, np.inf]], 3, "weights must be finite"),
        ([[0, 1]], [[0.5]], 3, "shape of indices"),
        ([0, 1], [0.5, 0.5], 3, "shape \\(V, K\\)"),
        ([[0, 1]], [[0.5, 0.5]], 0, "n_joints must be a positive integer"),
        ([[0.5, 1]], [[0.5, 0.5]], 3, "indices must be integers"),
    ],
)
def test_skin_weights_bad_input(indices, weights, n_joints, match):
    with pytest.raises(InvalidInputError, match=match):
        SkinWeights(np.asarray(indices), np.asarray(weights), n_joints)


def test_zero_radius_bones_get_no_weight_and_are_not_a_fallback(rng):
    verts, a, b, r = tree_rig(rng, 6, 400)
    r[[1, 4]] = 0.0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UncoveredVertexWarning)
        sw = capsule_weights(verts, a, b, r)
    dense = sw.to_dense()
    assert (dense[:, [1, 4]] == 0).all()
    assert_allclose(dense.sum(axis=1), 1.0)
    ref = _capsule_weights_dense(verts, a, b, r)[1]
    assert_allclose(dense, ref.to_dense(), atol=1e-15)


def test_skeleton_capsule_weights_use_the_bind_pose_segments():
    rig = pytest.importorskip("animkit.rig")
    skel = rig.Skeleton.from_arrays(["a", "b"], [-1, 0], [[0.0, 0, 0], [0.0, 2, 0]], radii=[1.0, 1.0])
    tips = rig.forward_kinematics(skel, skel.zero_pose()).tips
    got = skeleton_capsule_weights(skel, [[0.2, 1.8, 0.0]])
    ref = capsule_weights([[0.2, 1.8, 0.0]], [[0.0, 0, 0], [0.0, 2, 0]], tips, [1.0, 1.0])
    assert_allclose(got.to_dense(), ref.to_dense())
