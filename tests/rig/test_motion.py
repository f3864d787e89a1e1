"""Motion arrays: resampling by slerp, frame selection (retargeting is tested in tests/retarget/)."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.spatial.transform import Rotation, Slerp

from _helpers import DATA
from animkit.errors import InvalidInputError
from animkit.io.bvh import read_bvh
from animkit.rig import Skeleton
from animkit.rig.motion import Motion, frame_times


@pytest.fixture(scope="module")
def walk():
    return read_bvh(DATA / "bvh" / "cmu_02_01.bvh")


@pytest.fixture(scope="module")
def max131():
    return read_bvh(DATA / "bvh" / "cmu_131_01_max.bvh")


def test_motion_arrays(walk):
    m = walk.motion
    assert m.rotations.shape == (344, 31, 3)
    assert m.translations.shape == (344, 31, 3)
    assert m.root_translation.shape == (344, 3)
    assert_allclose(m.root_translation, walk.channel_values()[:, :3])
    assert_allclose(m.fps, 1 / 0.0083333)
    assert_allclose(m.duration, 343 * 0.0083333)
    assert_allclose(m.times[:3], [0, 0.0083333, 2 * 0.0083333])
    assert m.take([0, 5]).n_frames == 2
    with pytest.raises(InvalidInputError, match="frames must lie"):
        m.take([400])


def test_resample_half_rate_keeps_even_frames(max131):
    m = max131.motion
    r = m.resample(m.fps / 2)
    # every second frame, and the end key kept as the last frame (994 frames: 0, 2, ..., 992, then 993)
    assert m.n_frames % 2 == 0 and r.n_frames == m.n_frames // 2 + 1
    assert_allclose(r.frame_time, 2 * m.frame_time)
    assert_allclose(r.rotations[:-1], m.rotations[::2], atol=1e-9)
    assert_allclose(r.translations[:-1], m.translations[::2], atol=1e-9)
    assert_allclose(r.rotations[-1], m.rotations[-1], atol=1e-9)


def test_resample_slerp_matches_scipy(max131):
    m = max131.motion
    r = m.resample(50.0)
    t = frame_times(m.duration, 50.0)  # the samples; frame k is labelled k / 50, the last holds the end key
    assert t.size == r.n_frames and t[-1] == m.duration
    assert_allclose(r.times[:-1], t[:-1], rtol=1e-12, atol=0)
    sk = m.skeleton
    for j in (0, sk.index("LeftShoulder"), sk.index("RightElbow")):
        order = sk.euler_orders[j]
        key = Rotation.from_euler(order, m.rotations[:, j, ["XYZ".index(c) for c in order]])
        ref = Slerp(m.times, key)(t).as_matrix()
        got = Rotation.from_euler(order, r.rotations[:, j, ["XYZ".index(c) for c in order]]).as_matrix()
        assert_allclose(got, ref, atol=1e-9)
    # translations: linear
    assert_allclose(r.root_translation, np.stack([np.interp(t, m.times, m.root_translation[:, k]) for k in range(3)], -1),
                    atol=1e-9)
    # Euler curves stay as continuous as the source (the file itself wraps some angles past 180 degrees)
    assert np.abs(np.diff(r.rotations, axis=0)).max() <= np.abs(np.diff(m.rotations, axis=0)).max()


def test_resample_up_and_two_channel_joint():
    sk = Skeleton.from_arrays(["r"], [-1], euler_orders="ZXY", dof_mask=[[True, False, True]])
    rot = np.zeros((3, 1, 3))
    rot[:, 0, 2] = [0.0, 1.0, 3.0]  # z only
    rot[:, 0, 0] = [0.0, 0.5, 0.5]
    m = Motion.from_arrays(sk, rot, frame_time=0.5)
    r = m.resample(4)
    assert r.n_frames == 5
    assert np.all(r.rotations[:, 0, 1] == 0.0)  # masked y stays exactly 0
    assert_allclose(r.rotations[[0, 2, 4]], rot, atol=1e-12)
    with pytest.raises(InvalidInputError, match="fps"):
        m.resample(0)
