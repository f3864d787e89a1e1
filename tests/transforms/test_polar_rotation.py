"""``polar_rotation``: the rotation of a matrix that may scale, shear, mirror or collapse (scipy's polar as the
reference; rank 2 exact; rank <= 1 flagged)."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.linalg import polar
from scipy.spatial.transform import Rotation

from animkit.errors import InvalidInputError
from animkit.transforms import polar_rotation


def test_general_matrices_match_scipy_polar() -> None:
    rng = np.random.default_rng(5)
    a = rng.normal(size=(200, 3, 3))
    r, undetermined = polar_rotation(a)
    assert not undetermined.any()
    for k in range(a.shape[0]):
        b = a[k].copy()
        if np.linalg.det(b) < 0:  # the mirror is read as a negative x scale (three.js Matrix4.decompose)
            b[:, 0] *= -1
        assert_allclose(r[k], polar(b)[0], atol=1e-12)
    assert_allclose(np.linalg.det(r), 1.0, atol=1e-12)


@pytest.mark.parametrize("scale", [(1, 2, 3), (1e-30, 1e-30, 1e-30), (-1, 2, 3), (0, 2, 3), (2, 0, 1), (1, 1, 0)])
def test_trs_matrices_give_their_rotation(scale: tuple[float, ...]) -> None:
    """R diag(s): R itself, also with one zero scale (rank 2) or a negative x scale."""
    r0 = Rotation.random(50, random_state=2).as_matrix()
    r, undetermined = polar_rotation(r0 * np.asarray(scale, dtype=float))
    assert not undetermined.any()
    assert_allclose(r, r0, atol=1e-12)


@pytest.mark.parametrize("scale", [(0, 0, 0), (0, 0, 1), (0, 5, 0)])
def test_rank_one_or_zero_is_flagged_identity(scale: tuple[float, ...]) -> None:
    r0 = Rotation.random(7, random_state=3).as_matrix()
    r, undetermined = polar_rotation(r0 * np.asarray(scale, dtype=float))
    assert undetermined.all()
    assert_allclose(r, np.broadcast_to(np.eye(3), r.shape))


@pytest.mark.parametrize("batch", [(), (5,), (2, 3)])
def test_batch_shapes(batch: tuple[int, ...]) -> None:
    rng = np.random.default_rng(9)
    a = rng.normal(size=(*batch, 3, 3))
    a[..., 0, :] *= 0 if batch == (2, 3) else 1  # a rank-2 row in some cases
    r, undetermined = polar_rotation(a)
    assert r.shape == (*batch, 3, 3) and undetermined.shape == batch
    assert_allclose(np.swapaxes(r, -1, -2) @ r, np.broadcast_to(np.eye(3), r.shape), atol=1e-12)


def test_bad_input() -> None:
    with pytest.raises(InvalidInputError, match="shape"):
        polar_rotation(np.eye(4))
    with pytest.raises(InvalidInputError, match="finite"):
        polar_rotation(np.full((3, 3), np.nan))


def test_invert_affine_is_the_inverse_or_the_pseudo_inverse() -> None:
    """Invertible transforms: numpy's inverse; a zero scale (whole or on one axis): the Moore-Penrose
    pseudo-inverse (so inv(a) @ a projects onto what a keeps), batched, finite."""
    from animkit.transforms import invert_affine

    rng = np.random.default_rng(4)
    m = np.tile(np.eye(4), (3, 4, 1, 1))
    m[..., :3, :3] = rng.normal(size=(3, 4, 3, 3))
    m[..., :3, 3] = rng.normal(size=(3, 4, 3))
    m[1, 2, :3, :3] = 0.0  # hidden
    m[2, 0, :3, 0] = 0.0  # one axis scaled to 0
    got = invert_affine(m)
    for idx in np.ndindex(3, 4):
        want = np.linalg.pinv(m[idx]) if idx in ((1, 2), (2, 0)) else np.linalg.inv(m[idx])
        assert_allclose(got[idx], want, atol=1e-9)
    assert np.isfinite(got).all()
