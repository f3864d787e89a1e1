"""Filters: against scipy.signal on plain channels, -3 dB at the cut-off, rotations on the manifold, bad input."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy import signal

from animkit.cleanup import (
    FILTERS,
    filter_clip,
    filter_min_frames,
    filter_motion,
    filter_rotations,
    filter_signal,
    find_cuts,
    hemisphere_continuous,
)
from animkit.errors import InvalidInputError
from animkit.transforms import quat_from_axis_angle, quat_multiply

FPS = 120.0


def gain(method: str, f: float, cutoff: float = 6.0, fps: float = FPS, seconds: float = 20.0, **kw) -> float:
    """Amplitude gain of a filter on a long sinusoid of ``f`` Hz, measured away from the ends."""
    t = np.arange(int(seconds * fps)) / fps
    x = np.sin(2 * np.pi * f * t)
    y = filter_signal(x, fps, method, cutoff, **kw)
    mid = slice(len(t) // 4, 3 * len(t) // 4)
    return float(np.sqrt(np.mean(y[mid] ** 2) / np.mean(x[mid] ** 2)))


def test_butterworth_is_scipy_sosfiltfilt_with_winters_correction(rng):
    x = rng.normal(size=(500, 7))
    for order in (1, 2, 4):
        c = (math.sqrt(2) - 1) ** (1 / (2 * order))  # Winter's correction on the prewarped frequency
        design = FPS / math.pi * math.atan(math.tan(math.pi * 6.0 / FPS) / c)
        sos = signal.butter(order, design, fs=FPS, output="sos")
        want = signal.sosfiltfilt(sos, x, axis=0, padlen=60)  # padded over three periods of 6 Hz
        assert_allclose(filter_signal(x, FPS, "butterworth", 6.0, order=order), want, atol=1e-12)


def test_savgol_is_scipy_savgol_filter_with_the_window_at_minus_3_db(rng):
    x = rng.normal(size=(400, 3, 2))
    for fps, fc, n in ((120.0, 6.0, 3), (30.0, 6.0, 3), (120.0, 10.0, 2), (120.0, 6.0, 4)):
        def g(window: int, n: int = n, fc: float = fc, fps: float = fps) -> float:
            c = signal.savgol_coeffs(window, n)
            return float(abs(signal.freqz(c, worN=[2 * np.pi * fc / fps])[1][0]))

        windows = [w for w in range(n + 1 + n % 2, 400, 2) if g(w) >= 1 / math.sqrt(2)]
        want = signal.savgol_filter(x, max(windows), n, axis=0, mode="interp")
        assert_allclose(filter_signal(x, fps, "savgol", fc, polyorder=n), want, atol=1e-12)
        # Schafer's rule for even degrees is within a frame or two of it
        if n % 2 == 0:
            assert abs((max(windows) - 1) / 2 - ((n + 1) * fps / 2 / fc + 4.6) / 3.2) < 3


def test_butterworth_gain_is_minus_3_db_at_the_cutoff():
    assert gain("butterworth", 6.0) == pytest.approx(1 / math.sqrt(2), abs=1e-3)
    assert gain("butterworth", 10.0, cutoff=10.0, order=4) == pytest.approx(1 / math.sqrt(2), abs=1e-3)
    assert gain("butterworth", 12.0, cutoff=12.0, fps=30.0) == pytest.approx(1 / math.sqrt(2), abs=1e-3)
    assert gain("butterworth", 1.0) > 0.999
    assert gain("butterworth", 30.0) < 3e-3


def test_gaussian_and_spline_follow_their_frequency_responses():
    for f in (2.0, 6.0, 12.0):
        sigma = math.sqrt(math.log(2)) / (2 * math.pi * 6.0)  # seconds
        assert gain("gaussian", f) == pytest.approx(math.exp(-2 * math.pi**2 * sigma**2 * f**2), abs=5e-3)
        lam_h = (math.sqrt(2) - 1) / (2 * math.pi * 6.0) ** 4
        assert gain("spline", f) == pytest.approx(1 / (1 + lam_h * (2 * math.pi * f) ** 4), abs=5e-3)


def test_every_method_passes_slow_motion_and_stops_jitter():
    for method in FILTERS:
        assert gain(method, 0.5) > 0.99, method
        assert gain(method, 40.0) < 0.06, method
        # -3 dB at the asked cut-off (Savitzky-Golay: the longest window that still passes it)
        assert 0.69 < gain(method, 6.0) < 0.76, method


def test_filters_keep_a_straight_line_and_its_ends(rng):
    t = np.arange(300) / FPS
    line = 2.0 + 3.0 * t
    for method in FILTERS:
        assert_allclose(filter_signal(line, FPS, method, 6.0), line, atol=1e-9, err_msg=method)


def test_rotation_filter_output_is_unit_and_continuous_across_the_q_minus_q_seam(rng):
    F = 600
    t = np.arange(F) / FPS
    axis = np.array([0.3, 0.9, -0.2]) / np.linalg.norm([0.3, 0.9, -0.2])
    angle = 1.5 * t + 0.3 * np.sin(3 * t)  # turns through pi (w changes sign) around t = 1.9 s
    q = quat_from_axis_angle(axis, angle)
    noisy = quat_multiply(q, quat_from_axis_angle(rng.normal(size=(F, 3)), rng.normal(scale=0.01, size=F)))
    flips = rng.random(F) < 0.5
    noisy[flips] *= -1  # q and -q: the same rotations, scattered over both hemispheres
    out = filter_rotations(noisy, FPS, "butterworth", 6.0)
    assert_allclose(np.linalg.norm(out, axis=-1), 1.0, atol=1e-12)
    assert np.all(np.sum(out[1:] * out[:-1], axis=-1) > 0.99)  # no flips, smooth
    ref = filter_rotations(hemisphere_continuous(noisy), FPS, "butterworth", 6.0)
    assert_allclose(np.abs(np.sum(out * ref, axis=-1)), 1.0, atol=1e-12)  # the sign scatter changes nothing
    # about a fixed axis the result is the filtered angle: within the noise of the clean curve
    err = 2 * np.arccos(np.clip(np.abs(np.sum(out * q, axis=-1)), 0, 1))
    assert np.sqrt(np.mean(err[30:-30] ** 2)) < 0.004
    # a plain component filter across the unhandled seam would produce a spurious half-turn
    assert np.degrees(err).max() < 2.0


def test_rotation_filter_reproduces_a_slow_rotation(rng):
    t = np.arange(400) / FPS
    q = quat_from_axis_angle([0.0, 0.0, 1.0], 0.5 * t)
    assert_allclose(np.abs(np.sum(filter_rotations(q, FPS) * q, axis=-1)), 1.0, atol=1e-9)


def test_filter_motion_smooths_rotations_and_keeps_other_joints(walk, rng):
    noisy_rot = walk.rotations + rng.normal(scale=np.deg2rad(1.0), size=walk.rotations.shape) * walk.skeleton.dof_mask
    noisy = replace(walk, rotations=noisy_rot)
    out = filter_motion(noisy, "butterworth", 6.0, joints=["LeftLeg"])
    j = walk.skeleton.index("LeftLeg")
    others = np.setdiff1d(np.arange(walk.skeleton.n_bones), [j])
    assert np.array_equal(out.rotations[:, others], noisy.rotations[:, others])
    assert np.array_equal(out.translations, noisy.translations)  # joints= limits translations too
    # the filtered knee is closer to the clean one than the noisy knee
    e_noisy = np.abs(noisy.rotations[:, j] - walk.rotations[:, j]).mean()
    e_out = np.abs(out.rotations[:, j] - walk.rotations[:, j]).mean()
    assert e_out < 0.5 * e_noisy


def test_cuts_keep_a_t_pose_frame(walk_tpose):
    out = filter_motion(walk_tpose, "butterworth", 6.0)
    assert np.array_equal(out.rotations[0], walk_tpose.rotations[0])  # the T-pose piece is too short to filter
    fk = walk_tpose.fk(backend="numpy").positions
    from animkit.cleanup import body_height

    assert find_cuts(fk, walk_tpose.frame_time, body_height(walk_tpose.skeleton)).tolist() == [1]
    whole = filter_motion(walk_tpose, "butterworth", 6.0, cuts=None)
    # filtered across the cut, the T-pose smears into the first frames of the take
    assert np.abs(whole.rotations[5] - walk_tpose.rotations[5]).max() > 3 * np.abs(
        out.rotations[5] - walk_tpose.rotations[5]).max()


def test_filter_clip_filters_evenly_keyed_channels(walk):
    from animkit.io.bvh import clip_from_motion

    clip = clip_from_motion(walk)
    out = filter_clip(clip, "gaussian", 6.0)
    path = "bones/LeftLeg/rotation"
    q = np.asarray(clip[path].values)
    assert_allclose(np.asarray(out[path].values), filter_rotations(q, walk.fps, "gaussian", 6.0), atol=1e-12)
    assert out[path].value_type == "quat"


@pytest.mark.parametrize("method", FILTERS)
def test_bad_input(method):
    x = np.zeros((200, 2))
    with pytest.raises(InvalidInputError, match="Nyquist"):
        filter_signal(x, 120.0, method, 61.0)
    with pytest.raises(InvalidInputError, match="Nyquist"):
        filter_signal(x, 30.0, method, 15.0)
    n = filter_min_frames(method, 120.0, 6.0)
    with pytest.raises(InvalidInputError, match="too short"):
        filter_signal(np.zeros((n - 1, 2)), 120.0, method, 6.0)
    filter_signal(np.zeros((n, 2)), 120.0, method, 6.0)  # exactly enough frames
    with pytest.raises(InvalidInputError, match="cutoff"):
        filter_signal(x, 120.0, method, -1.0)
    with pytest.raises(InvalidInputError, match="finite"):
        filter_signal(np.full((200, 2), np.nan), 120.0, method, 6.0)


def test_bad_input_specific():
    filter_signal(np.zeros(100), 120.0, "butterworth", 55.0)  # any cut-off below Nyquist can be designed
    with pytest.raises(InvalidInputError, match="filter must be one of"):
        filter_signal(np.zeros(100), 120.0, "median", 6.0)
    with pytest.raises(InvalidInputError, match="zero quaternion"):
        filter_rotations(np.zeros((100, 4)), 120.0)


def test_filter_motion_too_short(walk):
    with pytest.raises(InvalidInputError, match="too short"):
        filter_motion(walk.take(np.arange(8)), "butterworth", 6.0)
