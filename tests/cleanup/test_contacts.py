"""Foot contacts: a synthetic gait with known contact frames, any units and frame rates, real walks, arrays."""

from __future__ import annotations

import numpy as np
import pytest
from _synth import gait_points

from animkit.cleanup import body_height, contact_arrays, detect_contacts, find_feet, foot_contacts
from animkit.errors import InvalidInputError


def test_synthetic_gait_contacts_are_exact():
    heel, toe, truth, height = gait_points()
    hc, tc, c = detect_contacts(heel, toe, 1 / 120, height)
    assert np.array_equal(c, truth)
    assert np.array_equal(hc, truth) and np.array_equal(tc, truth)  # flat feet: both points down together


@pytest.mark.parametrize("scale", [1.0, 100.0, 1 / 0.056444])  # metres, centimetres, CMU units
def test_thresholds_are_in_body_heights(scale):
    heel, toe, truth, height = gait_points()
    _, _, c = detect_contacts(heel * scale, toe * scale, 1 / 120, height * scale)
    assert np.array_equal(c, truth)


def test_other_frame_rates():
    heel, toe, truth, height = gait_points(fps=30.0)
    _, _, c = detect_contacts(heel, toe, 1 / 30, height)
    assert np.array_equal(c, truth)


def test_hysteresis_and_min_durations_with_noise(rng):
    heel, toe, truth, height = gait_points()
    noise = rng.normal(scale=0.002, size=heel.shape)  # 2 mm of marker jitter
    _, _, c = detect_contacts(heel + noise, toe + noise, 1 / 120, height)
    assert (c != truth).sum(axis=0).max() <= 4  # at most two frames at each end of a contact
    starts = np.diff(c.astype(int), axis=0) == 1
    assert starts.sum() == (np.diff(truth.astype(int), axis=0) == 1).sum()  # no chatter


def test_a_sliding_foot_is_cut_into_plants():
    heel, toe, truth, height = gait_points()
    F = heel.shape[0]
    drift = np.zeros((F, 2, 3))
    drift[:, 0, 2] = np.arange(F) * 0.15 / 120  # the left foot slides forward at 15 cm/s, stance or not
    _, _, c = detect_contacts(heel + drift, toe + drift, 1 / 120, height, max_slide=0.03)
    n_plants = (np.diff(c[:, 0].astype(int)) == 1).sum() + int(c[0, 0])
    n_truth = (np.diff(truth[:, 0].astype(int)) == 1).sum() + int(truth[0, 0])
    assert n_plants > n_truth  # long slides are split
    assert np.array_equal(c[:, 1], truth[:, 1])  # the other foot is unchanged


def test_real_walk_alternates_feet(walk):
    fc = foot_contacts(walk, backend="numpy")
    assert fc.names == ("left", "right")
    # a walk: each foot is down about 55-75% of the time, and at least one foot is always down
    assert np.all((fc.contact.mean(axis=0) > 0.5) & (fc.contact.mean(axis=0) < 0.8))
    assert fc.contact.any(axis=1)[10:-10].mean() > 0.97
    assert len(fc.spans("left")) >= 2 and len(fc.spans(1)) >= 2


def test_contact_arrays_for_a_bake(walk):
    arrays = contact_arrays(walk, backend="numpy")
    fc = foot_contacts(walk, backend="numpy")
    assert arrays["foot_names"].tolist() == ["left", "right"]
    assert arrays["foot_contacts"].shape == (walk.n_frames, 2) and arrays["foot_contacts"].dtype == bool
    assert np.array_equal(arrays["foot_contacts"], fc.contact)
    assert np.array_equal(arrays["toe_contacts"], fc.toe) and np.array_equal(arrays["heel_contacts"], fc.heel)
    assert arrays["foot_joints"].tolist() == [["LeftUpLeg", "LeftLeg", "LeftFoot", "LeftToeBase"],
                                              ["RightUpLeg", "RightLeg", "RightFoot", "RightToeBase"]]


def test_given_points_replace_the_forward_kinematics(walk):
    from animkit.rig import forward_kinematics

    fk = forward_kinematics(walk.skeleton, walk.rotations, walk.translations, backend="numpy")
    fc = foot_contacts(walk, backend="numpy")
    given = foot_contacts(walk, points=(fk.positions, fk.tips))
    assert np.array_equal(given.contact, fc.contact) and np.array_equal(given.toe, fc.toe)
    # the points are what is measured: the right foot's points sliding 10 body heights per second from frame 100 on
    pos, tips = fk.positions.copy(), fk.tips.copy()
    right = [walk.skeleton.index(n) for n in ("RightFoot", "RightToeBase")]
    pos[100:, right, 0] += (np.arange(walk.n_frames - 100) * 10 * body_height(walk.skeleton) / 120)[:, None]
    moved = foot_contacts(walk, points=(pos, tips))
    assert np.array_equal(moved.contact[:, 0], fc.contact[:, 0]) and not moved.contact[101:, 1].any()
    with pytest.raises(InvalidInputError, match="points must be two arrays of shape"):
        foot_contacts(walk, points=(fk.positions[:10], fk.tips[:10]))


def test_explicit_feet(walk):
    fc = foot_contacts(walk, "LeftFoot:LeftToeBase", backend="numpy")
    assert fc.contact.shape == (walk.n_frames, 1)
    assert fc.feet == find_feet(walk.skeleton, ["LeftFoot"])


def test_bad_options():
    heel, toe, _, height = gait_points()
    with pytest.raises(InvalidInputError, match="unknown contact option"):
        detect_contacts(heel, toe, 1 / 120, height, sped=0.3)
    with pytest.raises(InvalidInputError, match="at least"):
        detect_contacts(heel, toe, 1 / 120, height, speed=1.0, speed_off=0.5)
    with pytest.raises(InvalidInputError, match="positive"):
        detect_contacts(heel, toe, 1 / 120, height, height=-1.0)
    with pytest.raises(InvalidInputError, match="shape"):
        detect_contacts(heel[:, 0], toe[:, 0], 1 / 120, height)
