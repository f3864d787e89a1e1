"""Linear blend skinning against a per-vertex loop, the rest pose, finite differences; numpy and numba paths."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from _helpers import central_difference
from animkit.backend import numba_available
from animkit.errors import InvalidInputError, MissingDependencyError
from animkit.skinning import SkinWeights, linear_blend_skinning, skin
from animkit.transforms import make_transform, matrix_from_euler

BACKENDS = ["numpy", pytest.param("numba", marks=pytest.mark.skipif(not numba_available(), reason="no numba"))]


def random_rig(rng, n_v=40, n_j=5, k=3, batch=()):
    verts = rng.normal(size=(n_v, 3))
    idx = rng.integers(0, n_j, (n_v, k))
    w = rng.random((n_v, k))
    w /= w.sum(axis=1, keepdims=True)
    rot = matrix_from_euler(rng.uniform(-2, 2, (*batch, n_j, 3)))
    scale = rng.uniform(0.5, 1.5, (*batch, n_j, 1, 3))  # non-rigid too: the formula does not care
    mats = make_transform(rot * scale, rng.normal(size=(*batch, n_j, 3)))
    return verts, idx, w, mats


def loop_lbs(verts, idx, w, mats):
    """The lecture's formula, one vertex and one influence at a time."""
    out = np.zeros_like(verts)
    for i in range(len(verts)):
        if w[i].sum() == 0:
            out[i] = verts[i]
            continue
        m = np.zeros((4, 4))
        for k in range(idx.shape[1]):
            m += w[i, k] * mats[idx[i, k]]
        out[i] = (m @ np.append(verts[i], 1.0))[:3]
    return out


@pytest.mark.parametrize("backend", BACKENDS)
def test_lbs_matches_a_per_vertex_loop(rng, backend):
    verts, idx, w, mats = random_rig(rng)
    w[3] = 0.0  # a vertex without weights stays put
    w[5] *= 0.5  # weights are used as given (no silent renormalization)
    got = linear_blend_skinning(verts, idx, w, mats, backend=backend)
    assert_allclose(got, loop_lbs(verts, idx, w, mats), rtol=1e-12, atol=1e-12)
    assert_allclose(got[3], verts[3])


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("batch", [(), (5,), (2, 3)])
def test_lbs_batches_over_frames(rng, backend, batch):
    verts, idx, w, mats = random_rig(rng, batch=batch)
    got = linear_blend_skinning(verts, idx, w, mats, backend=backend)
    assert got.shape == (*batch, len(verts), 3)
    for f in np.ndindex(batch):
        assert_allclose(got[f], loop_lbs(verts, idx, w, mats[f]), atol=1e-12)
    # per-frame vertices (e.g. after morph targets) broadcast against the matrices
    morphed = verts + rng.normal(scale=0.1, size=(*batch, *verts.shape))
    got2 = linear_blend_skinning(morphed, idx, w, mats, backend=backend)
    for f in np.ndindex(batch):
        assert_allclose(got2[f], loop_lbs(morphed[f], idx, w, mats[f]), atol=1e-12)


@pytest.mark.parametrize("backend", BACKENDS)
def test_numpy_and_numba_agree_in_float32(rng, backend):
    verts, idx, w, mats = random_rig(rng, n_v=3000, n_j=20, k=4, batch=(3,))
    ref = linear_blend_skinning(verts, idx, w, mats, backend="numpy")
    v32, w32, m32 = verts.astype(np.float32), w.astype(np.float32), mats.astype(np.float32)
    got = linear_blend_skinning(v32, idx, w32, m32, backend=backend)
    assert got.dtype == np.float32
    assert_allclose(got, ref, rtol=1e-4, atol=1e-4)
    # mixed precision computes in float64
    assert linear_blend_skinning(v32, idx, w, mats, backend=backend).dtype == np.float64


def test_auto_backend_falls_back_to_numpy_without_numba(rng, monkeypatch):
    verts, idx, w, mats = random_rig(rng, n_v=30000, n_j=4, k=2)
    ref = linear_blend_skinning(verts, idx, w, mats, backend="numpy")
    from animkit import backend

    monkeypatch.setattr(backend, "_available", False)  # as if numba were not installed
    assert_allclose(linear_blend_skinning(verts, idx, w, mats), ref, atol=1e-12)
    with pytest.raises(MissingDependencyError, match="animkit\\[fast\\]"):
        linear_blend_skinning(verts, idx, w, mats, backend="numba")


@pytest.mark.parametrize("backend", BACKENDS)
@given(seed=st.integers(0, 2**32 - 1), n_j=st.integers(1, 6), k=st.integers(1, 4))
def test_rest_pose_gives_the_input_mesh(backend, seed, n_j, k):
    rng = np.random.default_rng(seed)
    verts = rng.normal(size=(25, 3))
    nrm = rng.normal(size=(25, 3))
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    idx = rng.integers(0, n_j, (25, k))
    w = rng.random((25, k))
    w /= w.sum(axis=1, keepdims=True)
    eye = np.broadcast_to(np.eye(4), (n_j, 4, 4))
    pos, n_out = linear_blend_skinning(verts, idx, w, eye, nrm, backend=backend)
    assert_allclose(pos, verts, atol=1e-12)
    assert_allclose(n_out, nrm, atol=1e-12)


@pytest.mark.parametrize("backend", BACKENDS)
def test_normals_are_the_inverse_transpose_of_the_blend(rng, backend):
    verts, idx, w, mats = random_rig(rng, n_v=12)
    nrm = rng.normal(size=verts.shape)
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    _, got = linear_blend_skinning(verts, idx, w, mats, nrm, backend=backend)
    for i in range(len(verts)):
        # a surface through v_i with normal n_i: two tangents; deform points along them with v_i's weights and
        # differentiate numerically; the deformed normal is the cross product of the deformed tangents
        t1 = np.cross(nrm[i], [1.0, 0.0, 0.0] if abs(nrm[i, 0]) < 0.9 else [0.0, 1.0, 0.0])
        t1 /= np.linalg.norm(t1)
        t2 = np.cross(nrm[i], t1)

        def deform(uv, i=i, t1=t1, t2=t2):
            p = verts[i] + uv[0] * t1 + uv[1] * t2
            return linear_blend_skinning(p[None], idx[i : i + 1], w[i : i + 1], mats, backend="numpy")[0]

        jac = central_difference(deform, np.zeros(2))  # (3, 2): deformed tangents
        ref = np.cross(jac[:, 0], jac[:, 1])
        ref /= np.linalg.norm(ref)
        assert_allclose(got[i], ref, atol=1e-7)


@pytest.mark.parametrize("backend", BACKENDS)
def test_normals_keep_their_side_under_a_mirror(backend):
    mirror = np.diag([-1.0, 1.0, 1.0, 1.0])[None]
    pos, nrm = linear_blend_skinning([[1.0, 2.0, 3.0]], [[0]], [[1.0]], mirror, [[1.0, 0, 0]], backend=backend)
    assert_allclose(pos, [[-1.0, 2.0, 3.0]])
    assert_allclose(nrm, [[-1.0, 0.0, 0.0]])  # (M^-1)^T n: the outward normal stays outward


@pytest.mark.parametrize("backend", BACKENDS)
def test_zero_weight_vertices_keep_position_and_normal(rng, backend):
    verts, idx, w, mats = random_rig(rng, n_v=10)
    w[[2, 7]] = 0.0
    nrm = np.tile([0.0, 0.0, 1.0], (10, 1))
    pos, n_out = linear_blend_skinning(verts, idx, w, mats[None].repeat(2, 0), nrm, backend=backend)
    assert_allclose(pos[:, [2, 7]], np.broadcast_to(verts[[2, 7]], (2, 2, 3)))
    assert_allclose(n_out[:, [2, 7]], np.broadcast_to(nrm[[2, 7]], (2, 2, 3)))


def test_skin_weights_call_forms_and_the_method_switch(rng):
    verts, idx, w, mats = random_rig(rng)
    sw = SkinWeights(idx, w, mats.shape[0])
    ref = linear_blend_skinning(verts, idx, w, mats)
    assert_allclose(linear_blend_skinning(verts, sw, mats), ref)
    assert_allclose(linear_blend_skinning(verts, sw, skin_matrices=mats), ref)
    nrm = np.tile([0.0, 1.0, 0.0], (len(verts), 1))
    p1, n1 = linear_blend_skinning(verts, sw, mats, nrm)
    p2, n2 = skin(verts, sw, mats, normals=nrm, method="lbs")
    assert_allclose(p1, ref)
    assert_allclose(p2, ref)
    assert_allclose(n1, n2)
    with pytest.raises(InvalidInputError, match="method must be"):
        skin(verts, sw, mats, method="lerp")
    with pytest.raises(InvalidInputError, match="SkinWeights"):
        skin(verts, w, mats)


@pytest.mark.parametrize(
    ("change", "match"),
    [
        ({"vertices": np.zeros((40, 2))}, "vertices must have shape"),
        ({"joint_indices": np.full((40, 3), 5)}, "joint_indices must lie in \\[0, 5\\)"),
        ({"joint_weights": -np.ones((40, 3))}, "non-negative"),
        ({"joint_weights": np.ones((40, 2))}, "shape of indices"),
        ({"skin_matrices": np.zeros((5, 3, 4))}, "skin_matrices must have shape"),
        ({"skin_matrices": np.full((5, 4, 4), np.nan)}, "skin_matrices must be finite"),
        ({"vertices": np.zeros((41, 3))}, "weights cover 40 vertices"),
        ({"normals": np.zeros((39, 3))}, "normals must have shape"),
        ({"skin_matrices": np.zeros((3, 5, 4, 4)), "vertices": np.zeros((2, 40, 3))}, "do not broadcast"),
        ({"backend": "gpu"}, "backend must be"),
    ],
)
def test_lbs_bad_input(rng, change, match):
    verts, idx, w, mats = random_rig(rng)
    args = {"vertices": verts, "joint_indices": idx, "joint_weights": w, "skin_matrices": mats}
    args.update(change)
    with pytest.raises(InvalidInputError, match=match):
        linear_blend_skinning(**args)


@pytest.mark.skipif(not numba_available(), reason="no numba")
def test_numba_one_thread_and_all_threads_agree(rng, monkeypatch):
    verts, idx, w, mats = random_rig(rng, n_v=60000, n_j=8, k=4)
    from animkit import backend
    from animkit.skinning import _numba as kernels

    monkeypatch.setattr(kernels, "use_threads", lambda work: False)
    one = linear_blend_skinning(verts, idx, w, mats, backend="numba")
    monkeypatch.setattr(kernels, "use_threads", lambda work: True)
    assert_allclose(linear_blend_skinning(verts, idx, w, mats, backend="numba"), one, rtol=0, atol=0)
    assert not backend.use_threads(10)  # small work: one thread
