"""Dual-quaternion skinning: the twisted cylinder (LBS collapses, DQS keeps the radius), antipodal quaternions."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from animkit.backend import numba_available
from animkit.skinning import SkinWeights, dual_quaternion_skinning, linear_blend_skinning, skin
from animkit.transforms import make_transform, matrix_from_euler, rotation_about_axis

BACKENDS = ["numpy", pytest.param("numba", marks=pytest.mark.skipif(not numba_available(), reason="no numba"))]


def twisted_cylinder(twist):
    """Cylinder of radius 1 along y in [0, 2]; bone 0 = [0, 1], bone 1 = [1, 2] twisted by ``twist`` about y."""
    ang = np.linspace(0, 2 * np.pi, 16, endpoint=False)
    ys = np.linspace(0.0, 2.0, 21)
    yy, aa = np.meshgrid(ys, ang, indexing="ij")
    verts = np.stack([np.cos(aa), yy, np.sin(aa)], axis=-1).reshape(-1, 3)
    w1 = np.clip(verts[:, 1] - 0.5, 0.0, 1.0)  # linear blend over y in [0.5, 1.5]
    idx = np.tile([0, 1], (len(verts), 1))
    w = np.stack([1 - w1, w1], axis=1)
    pivot = np.array([0.0, 1.0, 0.0])
    twist_m = make_transform(rotation_about_axis(1, twist), pivot - rotation_about_axis(1, twist) @ pivot)
    mats = np.stack([np.eye(4), twist_m])
    return verts, SkinWeights(idx, w, 2), mats


@pytest.mark.parametrize("backend", BACKENDS)
def test_twisted_cylinder_lbs_collapses_dqs_keeps_radius(backend):
    verts, sw, mats = twisted_cylinder(np.pi)
    middle = np.isclose(verts[:, 1], 1.0)
    lbs = linear_blend_skinning(verts, sw, mats)
    dqs = dual_quaternion_skinning(verts, sw, mats, backend=backend)
    r_lbs = np.hypot(lbs[:, 0], lbs[:, 2])
    r_dqs = np.hypot(dqs[:, 0], dqs[:, 2])
    assert r_lbs[middle].max() < 1e-9  # the candy wrapper: the middle ring collapses onto the axis
    assert_allclose(r_dqs, 1.0, rtol=0.03)  # DQS: every ring keeps its radius (here exactly)
    assert_allclose(dqs[:, 1], verts[:, 1], atol=1e-12)  # and its height
    # the middle ring is rotated by half the twist
    ang0 = np.arctan2(verts[middle, 2], verts[middle, 0])
    ang1 = np.arctan2(dqs[middle, 2], dqs[middle, 0])
    assert_allclose(np.cos(ang1 - ang0), np.cos(-np.pi / 2), atol=1e-9)
    assert_allclose(skin(verts, sw, mats, method="dqs", backend=backend), dqs, atol=1e-12)


@pytest.mark.parametrize("backend", BACKENDS)
def test_antipodal_quaternions_are_aligned_to_the_pivot(backend):
    # +170 and -170 degrees about z: canonical quaternions (w >= 0) are almost antipodal; the blend must take the
    # short way (through 180 degrees), not the long way (through 0, the identity)
    m = np.stack([make_transform(rotation_about_axis(2, np.radians(a))) for a in (170.0, -170.0)])
    sw = SkinWeights([[0, 1]], [[0.5, 0.5]], 2)
    got = dual_quaternion_skinning([[1.0, 0.0, 0.0]], sw, m, backend=backend)
    assert_allclose(got, [[-1.0, 0.0, 0.0]], atol=1e-12)
    # and the result does not depend on which influence comes first
    got2 = dual_quaternion_skinning([[1.0, 0.0, 0.0]], SkinWeights([[1, 0]], [[0.5, 0.5]], 2), m, backend=backend)
    assert_allclose(got2, got, atol=1e-12)


def test_single_influence_and_equal_transforms_match_lbs(rng):
    n_v, n_j = 30, 4
    verts = rng.normal(size=(n_v, 3))
    mats = make_transform(matrix_from_euler(rng.uniform(-3, 3, (3, n_j, 3))), rng.normal(size=(3, n_j, 3)))
    one = SkinWeights(rng.integers(0, n_j, (n_v, 1)), np.ones((n_v, 1)), n_j)
    assert_allclose(dual_quaternion_skinning(verts, one, mats), linear_blend_skinning(verts, one, mats), atol=1e-12)
    # every joint with the same transform: any blend is that transform
    same = np.broadcast_to(mats[:, :1], mats.shape)
    idx = rng.integers(0, n_j, (n_v, 3))
    w = rng.random((n_v, 3))
    w /= w.sum(axis=1, keepdims=True)
    assert_allclose(
        dual_quaternion_skinning(verts, idx, w, same), linear_blend_skinning(verts, idx, w, same), atol=1e-12
    )


def test_dqs_normals_rigid_and_scaled(rng):
    verts, sw, mats = twisted_cylinder(np.pi / 2)
    radial = verts * [1.0, 0.0, 1.0]
    pos, nrm = dual_quaternion_skinning(verts, sw, mats, radial)
    # a rigidly rotated ring keeps its normals radial
    assert_allclose(np.linalg.norm(nrm, axis=1), 1.0)
    assert_allclose(nrm, pos * [1.0, 0.0, 1.0] / np.hypot(pos[:, 0], pos[:, 2])[:, None], atol=1e-9)
    # with a uniform scale on every joint the stretch is blended linearly and applied first: same as LBS
    scaled = mats @ np.diag([2.0, 2.0, 2.0, 1.0])
    one = SkinWeights(np.zeros((len(verts), 1), int), np.ones((len(verts), 1)), 2)
    p_lbs, n_lbs = linear_blend_skinning(verts, one, scaled, radial)
    p_dqs, n_dqs = dual_quaternion_skinning(verts, one, scaled, radial)
    assert_allclose(p_dqs, p_lbs, atol=1e-12)
    assert_allclose(n_dqs, n_lbs, atol=1e-12)


@pytest.mark.parametrize("batch", [(), (4,), (2, 3)])
def test_dqs_batches_zero_weights_and_dtype(rng, batch):
    verts, sw, _ = twisted_cylinder(0.0)
    angles = rng.uniform(-np.pi, np.pi, batch)
    mats = np.broadcast_to(np.eye(4), (*batch, 2, 4, 4)).copy()
    mats[..., 1, :3, :3] = rotation_about_axis(1, angles)[..., None, :, :][..., 0, :, :]
    got = dual_quaternion_skinning(verts, sw, mats)
    assert got.shape == (*batch, len(verts), 3)
    for f in np.ndindex(batch):
        assert_allclose(got[f], dual_quaternion_skinning(verts, sw, mats[f]), atol=1e-12)
    idx = np.zeros((2, 1), int)
    w = np.array([[0.0], [1.0]])
    moved = dual_quaternion_skinning(np.ones((2, 3), np.float32), idx, w, (2 * np.eye(4)).astype(np.float32)[None])
    assert moved.dtype == np.float32
    assert_allclose(moved[0], [1, 1, 1])  # zero weight: stays put


@pytest.mark.skipif(not numba_available(), reason="no numba")
@pytest.mark.parametrize("scaled", [False, True])
def test_numba_dqs_matches_numpy(rng, scaled):
    n_v, n_j = 500, 6
    verts = rng.normal(size=(n_v, 3))
    nrm = rng.normal(size=(n_v, 3))
    idx = rng.integers(0, n_j, (n_v, 4))
    w = rng.random((n_v, 4)) * (rng.random((n_v, 4)) < 0.8)
    w[:5] = 0.0
    mats = make_transform(matrix_from_euler(rng.uniform(-3, 3, (3, n_j, 3))), rng.normal(size=(3, n_j, 3)))
    if scaled:
        mats = mats @ np.diag([*rng.uniform(0.5, 2.0, 3), 1.0])
    ref_p, ref_n = dual_quaternion_skinning(verts, idx, w, mats, nrm, backend="numpy")
    got_p, got_n = dual_quaternion_skinning(verts, idx, w, mats, nrm, backend="numba")
    assert_allclose(got_p, ref_p, atol=1e-10)
    assert_allclose(got_n, ref_n, atol=1e-10)
    assert_allclose(got_p[:, :5], np.broadcast_to(verts[:5], (3, 5, 3)))
    assert_allclose(dual_quaternion_skinning(verts, idx, w, mats, backend="numba"), ref_p, atol=1e-10)
