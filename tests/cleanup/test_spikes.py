"""Spikes found from joint velocity at the injected frames; gaps filled by splines; the change report."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from _synth import add_mocap_noise
from numpy.testing import assert_allclose

from animkit.cleanup import despike, fill_gaps, fill_gaps_array, find_gaps, find_spikes, repair
from animkit.errors import InvalidInputError
from animkit.splines import make
from animkit.transforms import quat_angle_between, quat_from_axis_angle


def test_injected_spikes_are_found_exactly(walk, rng):
    noisy, truth = add_mocap_noise(walk, rng, sigma=0.002, spike_fraction=0.03)
    # min_angle 3 degrees: the take itself has a 2.4-degree three-frame glitch in Spine1 near frame 329
    rot_bad, tr_bad = find_spikes(noisy, min_angle=3.0)
    assert truth.sum() >= 27
    assert np.array_equal(rot_bad, truth)
    assert not tr_bad.any()


def test_multi_frame_spikes_and_a_root_translation_spike(walk):
    rot = walk.rotations.copy()
    j = walk.skeleton.index("RightForeArm")
    rot[100:103, j] += np.deg2rad([30.0, 0.0, 0.0])  # a three-frame glitch
    tr = walk.translations.copy()
    tr[200, 0] += [0.0, 3.0, 0.0]  # the root jumps 3 units up for one frame
    m = replace(walk, rotations=rot, translations=tr)
    rb, tb = find_spikes(m)
    assert np.flatnonzero(rb[:, j]).tolist() == [100, 101, 102]
    assert np.argwhere(tb).tolist() == [[200, 0]]
    assert rb.sum() == 3


def test_a_fast_turn_that_does_not_come_back_is_no_spike(walk):
    rot = walk.rotations.copy()
    j = walk.skeleton.index("Head")
    rot[150:, j, 1] += np.deg2rad(40.0)  # a sudden head turn that stays: a jump, not a spike
    rb, _ = find_spikes(replace(walk, rotations=rot))
    assert not rb[:, j].any()


def test_repair_restores_the_clean_values(walk, rng):
    noisy, truth = add_mocap_noise(walk, rng, sigma=0.0, spike_fraction=0.02)
    fixed, report = despike(noisy)
    q0 = walk.quaternions()
    err = np.rad2deg(quat_angle_between(fixed.quaternions(), q0))
    assert err[truth].max() < 2.0  # back to within 2 degrees of the clean take (was 15-45)
    assert np.array_equal(fixed.rotations[~truth], noisy.rotations[~truth])  # good frames untouched
    # the report lists every repaired value, frame by frame, with the angle it moved
    assert len(report) == truth.sum()
    assert report.frames.tolist() == np.flatnonzero(truth.any(axis=1)).tolist()
    by = report.by_frame()
    f = int(report.frames[0])
    names = sorted(c.joint for c in by[f])
    assert names == sorted(walk.skeleton.names[j] for j in np.flatnonzero(truth[f]))
    assert all(c.kind == "spike" and c.channel == "rotation" and 10.0 < c.amount < 50.0 for c in report.changes)
    assert report.summary() == {"spike": int(truth.sum()), "gap": 0, "frames": int(truth.any(axis=1).sum())}


def test_repair_is_a_natural_spline_through_the_good_frames(walk):
    j = walk.skeleton.index("LeftArm")
    bad = np.zeros(walk.n_frames, dtype=bool)
    bad[120:130] = True
    fixed, _ = repair(walk, np.repeat(bad[:, None], walk.skeleton.n_bones, axis=1) & (
        np.arange(walk.skeleton.n_bones) == j))
    from animkit.cleanup import hemisphere_continuous

    q = hemisphere_continuous(walk.quaternions()[:, j])
    ref = make("natural", walk.times[~bad], q[~bad])(walk.times[bad])
    ref /= np.linalg.norm(ref, axis=-1, keepdims=True)
    got = fixed.quaternions()[bad, j]
    assert_allclose(np.abs(np.sum(got * ref, axis=-1)), 1.0, atol=1e-12)


def test_zeroed_dropouts_are_gaps_but_a_t_pose_and_a_straight_knee_are_not(walk_tpose, walk131):
    assert not find_gaps(walk_tpose)[0].any()  # frame 0 is a T-pose: most joints zero
    assert not find_gaps(walk131)[0].any()  # the Max release clamps knees at exactly 0, smoothly
    rot = walk_tpose.rotations.copy()
    j = walk_tpose.skeleton.index("LeftForeArm")
    rot[60:75, j] = 0.0
    tr = walk_tpose.translations.copy()
    tr[90:92, 0] = 0.0  # the root dropped to the origin for two frames
    m = replace(walk_tpose, rotations=rot, translations=tr)
    rg, tg = find_gaps(m)
    assert np.argwhere(rg).tolist() == [[f, j] for f in range(60, 75)]
    assert np.argwhere(tg).tolist() == [[90, 0], [91, 0]]
    fixed, report = fill_gaps(m)
    assert report.summary()["gap"] == 17
    err = np.rad2deg(quat_angle_between(fixed.quaternions()[60:75, j], walk_tpose.quaternions()[60:75, j]))
    assert err.max() < 5.0
    assert_allclose(fixed.translations[90:92, 0], walk_tpose.translations[90:92, 0], atol=0.05)


def test_fill_gaps_with_a_mask(walk):
    missing = np.zeros(walk.n_frames, dtype=bool)
    missing[40:50] = True
    fixed, report = fill_gaps(walk, missing)
    assert report.summary()["frames"] == 10
    assert np.array_equal(fixed.rotations[~missing], walk.rotations[~missing])


def test_fill_gaps_array_nan_rows(rng):
    t = np.arange(200) / 60.0
    x = np.stack([np.sin(2 * t), np.cos(3 * t)], axis=1)
    holes = x.copy()
    holes[50:60] = np.nan
    holes[0:3, 1] = np.nan  # a leading gap in one column holds the first good value
    out = fill_gaps_array(holes, fps=60.0)
    assert np.isfinite(out).all()
    assert_allclose(out[50:60], x[50:60], atol=2e-3)
    assert_allclose(out[0:3, 1], x[3, 1])
    good = ~np.isnan(holes)
    assert np.array_equal(out[good], x[good])


def test_fill_gaps_array_quaternions_stay_unit_across_signs(rng):
    t = np.arange(100) / 30.0
    q = quat_from_axis_angle([0.0, 1.0, 0.0], 0.8 * t)
    q[1::2] *= -1  # alternating signs: the same rotations
    holes = q.copy()
    holes[40:45] = np.nan
    out = fill_gaps_array(holes, fps=30.0, quaternions=True)
    assert_allclose(np.linalg.norm(out, axis=-1), 1.0, atol=1e-12)
    truth = quat_from_axis_angle([0.0, 1.0, 0.0], 0.8 * t)
    assert np.rad2deg(quat_angle_between(out[40:45], truth[40:45])).max() < 0.01


def test_bad_input(walk):
    with pytest.raises(InvalidInputError, match="good frame"):
        fill_gaps_array(np.full((10, 2), np.nan))
    with pytest.raises(InvalidInputError, match="inf"):
        fill_gaps_array(np.array([[0.0], [np.inf]]))
    with pytest.raises(InvalidInputError, match="shape"):
        fill_gaps(walk, np.zeros(5, dtype=bool))
    with pytest.raises(InvalidInputError, match="threshold"):
        find_spikes(walk, threshold=0)
