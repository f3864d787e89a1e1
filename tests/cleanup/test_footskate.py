"""Foot-skate cleanup: planted feet still to 1e-6, knees bending the right way, floor, blends, root drop."""

from __future__ import annotations

import numpy as np
import pytest
from _synth import leg_skeleton
from numpy.testing import assert_allclose

from animkit.cleanup import FootContacts, clean, find_feet, fix_foot_skate, foot_points
from animkit.errors import InvalidInputError
from animkit.rig import Skeleton
from animkit.rig.motion import Motion

CMU_MM = 56.444  # millimetres per CMU unit


def points(m: Motion, feet):
    fk = m.fk(backend="numpy")
    return fk.positions, foot_points(fk.positions, fk.tips, feet)


def still_runs(mask: np.ndarray, pts: np.ndarray) -> float:
    """Largest displacement between consecutive frames where ``mask`` holds in both."""
    both = mask[1:] & mask[:-1]
    step = np.linalg.norm(np.diff(pts, axis=0), axis=-1)
    return float(step[both].max(initial=0.0))


def bend_normal(pos: np.ndarray, f) -> np.ndarray:
    hip, knee, ankle = pos[:, f.hip], pos[:, f.knee], pos[:, f.ankle]
    return np.cross(knee - hip, ankle - knee)


def test_planted_feet_are_still_and_knees_keep_their_bend(walk_tpose):
    m = walk_tpose
    out, rep = fix_foot_skate(m, backend="numpy")
    c = rep.contacts
    pos0, (_, toe0) = points(m, c.feet)
    pos1, (heel1, toe1) = points(out, c.feet)
    for i, f in enumerate(c.feet):
        assert still_runs(c.toe[:, i], toe1[:, i]) < 1e-6  # toe down: the toe does not move
        assert still_runs(c.heel[:, i] & ~c.toe[:, i], heel1[:, i]) < 1e-6  # heel only: the heel does not move
        assert still_runs(c.toe[:, i], toe0[:, i]) > 0.01  # (the raw take skates)
        n0, n1 = bend_normal(pos0, f), bend_normal(pos1, f)
        l1 = np.linalg.norm(pos0[:, f.knee] - pos0[:, f.hip], axis=-1)
        l2 = np.linalg.norm(pos0[:, f.ankle] - pos0[:, f.knee], axis=-1)
        bent = np.linalg.norm(n0, axis=-1) / (l1 * l2) > np.sin(np.deg2rad(3.0))
        bent[0] = False  # the T-pose frame
        assert np.all(np.sum(n0[bent] * n1[bent], axis=-1) > 0)  # the same bending sense in every frame
    assert rep.pin_error < 1e-6
    # skate inside contacts (all contact frames, toe speed): below 0.25 mm per frame and at most a third
    before = rep.contact_skate_before * rep.frame_time * CMU_MM
    after = rep.contact_skate_after * rep.frame_time * CMU_MM
    assert np.all(after < 0.25) and np.all(after <= before / 3)
    assert np.all(rep.skate_after * rep.frame_time < 1e-9)  # toe-on-the-ground frames: pinned
    assert rep.moved_outside == 0.0  # frames beyond the blends are not touched
    assert np.array_equal(out.rotations[0], m.rotations[0])  # the T-pose frame is its own piece


def test_straight_knees_bend_forward_towards_the_toes(walk131):
    # the 3ds Max release clamps the knees at exactly 0: when a plant needs a bend, it must go forward
    out, rep = fix_foot_skate(walk131, backend="numpy")
    c = rep.contacts
    pos1, (_, toe1) = points(out, c.feet)
    checked = 0
    for i, f in enumerate(c.feet):
        straight = np.abs(walk131.rotations[:, f.knee]).max(axis=-1) == 0  # clamped: the rest geometry
        hip, knee, ankle = pos1[:, f.hip], pos1[:, f.knee], pos1[:, f.ankle]
        axis = (ankle - hip) / np.linalg.norm(ankle - hip, axis=-1, keepdims=True)
        off = (knee - hip) - np.sum((knee - hip) * axis, axis=-1, keepdims=True) * axis
        fwd = toe1[:, i] - ankle
        bent_now = np.linalg.norm(off, axis=-1) > 1e-3
        sel = straight & bent_now
        checked += int(sel.sum())
        assert np.all(np.sum(off[sel] * fwd[sel], axis=-1) > 0)
    assert checked > 40
    assert rep.pin_error < 1e-6


def test_an_out_of_reach_plant_lowers_the_root_and_no_foot_goes_below_the_floor():
    sk = leg_skeleton()
    F = 90
    rot = np.zeros((F, sk.n_bones, 3))
    tr = np.zeros((F, sk.n_bones, 3))
    tr[:, 0, 1] = np.linspace(0.0, 0.04, F)  # the hips rise 4 cm with the legs straight: the feet lift off
    m = Motion.from_arrays(sk, rot, tr, frame_time=1 / 60)
    feet = find_feet(sk)
    every = np.ones((F, 2), dtype=bool)
    contacts = FootContacts(feet, every, every.copy(), every.copy(), m.frame_time, 1.66)
    out, rep = fix_foot_skate(m, contacts, floor=0.0, backend="numpy")
    assert rep.root_drop > 0.005
    assert rep.pin_error < 1e-9
    _, (heel, toe) = points(out, feet)
    assert_allclose(toe, toe[:1].repeat(F, axis=0), atol=1e-9)  # planted where the toes were on average
    assert np.all(heel[..., 1] >= -1e-12) and np.all(toe[..., 1] >= -1e-12)
    pos, _ = points(out, feet)
    for f in feet:  # the knees bend forward (+z, where the toes point)
        assert np.all(pos[:, f.knee, 2] - 0.5 * (pos[:, f.hip, 2] + pos[:, f.ankle, 2]) > -1e-9)


def test_floor_lifts_feet_that_go_below_it(walk):
    out, rep = fix_foot_skate(walk, floor=1.2, backend="numpy")  # a floor above the planted toes
    _, (heel, toe) = points(out, rep.contacts.feet)
    assert toe[..., 1].min() >= 1.2 - 1e-9 and heel[..., 1].min() >= 1.2 - 1e-9


def test_blend_bounds_the_frames_that_move(walk):
    out, rep = fix_foot_skate(walk, blend=0.05, backend="numpy")
    nb = round(0.05 / walk.frame_time)
    moved = np.linalg.norm(out.fk(backend="numpy").positions - walk.fk(backend="numpy").positions, axis=-1)
    near = rep.contacts.contact.any(axis=1)
    for k in range(1, 2 * nb + 1):
        near[k:] |= rep.contacts.contact.any(axis=1)[:-k]
        near[:-k] |= rep.contacts.contact.any(axis=1)[k:]
    assert moved[~near].max(initial=0.0) == 0.0
    assert rep.moved_outside == 0.0


def test_no_identifiable_feet_is_a_clear_error(walk):
    sk = Skeleton.from_arrays(["root", "a", "b"], [-1, 0, 1], [[0, 1, 0], [0, -0.5, 0], [0, -0.5, 0]])
    m = Motion.from_arrays(sk, np.zeros((20, 3, 3)), None, frame_time=1 / 30)
    with pytest.raises(InvalidInputError, match="--feet-joints"):
        fix_foot_skate(m)
    with pytest.raises(InvalidInputError, match="--feet-joints"):
        clean(m, filter=None, feet=True)
    with pytest.raises(InvalidInputError, match="blend"):
        fix_foot_skate(walk, blend=-1.0)
