"""Keyframe reduction: the bound in joint space is never exceeded (hypothesis), kinds, CMU figures, the peer."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from animkit.cleanup import body_height, bone_channel_path, greedy_decimate, motion_from_clip, reduce_motion
from animkit.errors import InvalidInputError
from animkit.rig import Skeleton, forward_kinematics
from animkit.rig.motion import Motion


def played_points(motion: Motion, clip) -> np.ndarray:
    """Joints and leaf-bone tips (F, K, 3) of what ``clip`` plays, evaluated independently of the fitter: the
    clip's own sampler at the frame times, quaternions normalized, the rig's forward kinematics."""
    sk = motion.skeleton
    s = clip.sample(motion.times, backend="numpy")
    q = motion.quaternions()
    tr = None if motion.translations is None else motion.translations.copy()
    for j, nm in enumerate(sk.names):
        rp, tp = bone_channel_path(nm, "rotation"), bone_channel_path(nm, "translation")
        if rp in clip:
            v = np.asarray(s[rp])
            q[:, j] = v / np.linalg.norm(v, axis=-1, keepdims=True)
        if tp in clip:
            tr[:, j] = np.asarray(s[tp])  # the translation row (the grammar adds it to the offset)
    return dense_points(sk, q, tr)


def dense_points(sk: Skeleton, pose: np.ndarray, tr) -> np.ndarray:
    fk = forward_kinematics(sk, pose, tr, backend="numpy")
    leaves = [j for j in range(sk.n_bones) if not sk.children[j] and np.linalg.norm(sk.extents[j]) > 0]
    return np.concatenate([fk.positions, fk.tips[:, leaves]], axis=1)


@st.composite
def motions(draw):
    rng = np.random.default_rng(draw(st.integers(0, 2**31)))
    J = draw(st.integers(2, 7))
    parents = [-1] + [int(rng.integers(0, j)) for j in range(1, J)]
    offsets = rng.uniform(-1, 1, (J, 3)) * rng.uniform(0.1, 1.0, (J, 1))
    offsets[0] = 0
    extents = rng.uniform(-0.5, 0.5, (J, 3))
    sk = Skeleton.from_arrays([f"j{k}" for k in range(J)], parents, offsets, extents,
                              joint_kinds=["free"] + ["ball"] * (J - 1))
    F = draw(st.integers(2, 150))
    fps = draw(st.sampled_from([24.0, 30.0, 60.0, 120.0]))
    t = np.arange(F) / fps
    freqs = rng.uniform(0.1, 3.0, (3, J, 3))
    amps = rng.uniform(0, 1.5, (3, J, 3)) * (rng.random((1, J, 3)) < 0.8)  # some channels constant
    phases = rng.uniform(0, 2 * np.pi, (3, J, 3))
    rot = np.sum(amps[:, None] * np.sin(2 * np.pi * freqs[:, None] * t[None, :, None, None] + phases[:, None]),
                 axis=0)
    rot += rng.normal(scale=draw(st.sampled_from([0.0, 1e-3, 2e-2])), size=rot.shape)  # jitter
    tr = np.zeros((F, J, 3))
    tr[:, 0] = rng.normal(size=3) * t[:, None] + 0.2 * np.sin(3 * t)[:, None]
    m = Motion.from_arrays(sk, rot, tr, frame_time=1 / fps)
    tol = draw(st.floats(1e-4, 0.05))
    return m, tol


@given(case=motions(), relax=st.sampled_from([1.0, 3.0]), units=st.sampled_from(["height", "file"]))
@settings(max_examples=40)
def test_reduction_never_exceeds_its_bound(case, relax, units):
    m, tol = case
    clip, rep = reduce_motion(m, tol, units=units, relax=relax, backend="numpy")
    bound = tol * (body_height(m.skeleton) if units == "height" else 1.0)
    d = np.linalg.norm(played_points(m, clip) - dense_points(m.skeleton, m.quaternions(), m.translations), axis=-1)
    assert d.max() <= bound * (1 + 1e-9) + 1e-12
    assert rep.worst_error == pytest.approx(d.max(), abs=1e-9 * max(1.0, bound))
    assert rep.keys <= rep.dense_keys
    assert rep.keys == sum(ch.n_keys for ch in clip.channels)


def test_walk_keeps_at_most_ten_percent_within_one_percent_of_body_height(walk131):
    _, rep = reduce_motion(walk131, 0.01, backend="numpy")
    assert rep.fraction <= 0.10
    assert rep.worst_error <= 0.01 * rep.body_height
    assert rep.kinds["hermite"] > 0 and rep.kinds["linear"] > 0
    # the per-channel greedy peer at 1e-2 keeps fewer keys but moves joints by a fifth of the body or more
    _, peer = greedy_decimate(walk131, 1e-2, backend="numpy")
    assert peer.worst_error_height > 0.2 and peer.fraction < rep.fraction
    # at gltf-transform's default 1e-4 it is accurate, but keeps most of the keys
    _, fine = greedy_decimate(walk131, 1e-4, backend="numpy")
    assert fine.fraction > 0.5


def test_kinds_step_linear_hermite():
    sk = Skeleton.from_arrays(["root", "a", "b", "c"], [-1, 0, 1, 2], [[0, 0, 0], [0, 1, 0], [0, 1, 0], [0, 1, 0]],
                              [[0, 1, 0], [0, 1, 0], [0, 1, 0], [0, 1, 0]])
    F = 121
    t = np.arange(F) / 60.0
    rot = np.zeros((F, 4, 3))
    rot[:, 1, 0] = 0.8 * t  # constant angular velocity about one axis: slerp with two keys
    rot[:, 2, 2] = 0.6 * np.sin(2 * t)  # smooth: cubic Hermite
    m = Motion.from_arrays(sk, rot, None, frame_time=1 / 60)  # root and c stay at rest: step, one key
    clip, rep = reduce_motion(m, 1e-3, backend="numpy")
    assert clip[bone_channel_path("root", "rotation")].kind == "step"
    assert clip[bone_channel_path("c", "rotation")].n_keys == 1
    a = clip[bone_channel_path("a", "rotation")]
    assert a.kind == "slerp" and a.n_keys == 2
    b = clip[bone_channel_path("b", "rotation")]
    assert b.kind == "hermite" and 2 < b.n_keys < 20
    assert rep.kinds == {"step": 2, "linear": 1, "hermite": 1}
    _, rep2 = reduce_motion(m, 1e-3, kinds=["linear"], backend="numpy")
    assert rep2.kinds["hermite"] == 0 and rep2.keys > rep.keys


def test_motion_from_clip_plays_the_reduced_clip(walk):
    clip, rep = reduce_motion(walk, 0.005, backend="numpy")
    played = motion_from_clip(clip, walk, backend="numpy")
    d = np.linalg.norm(played.fk(backend="numpy").positions - walk.fk(backend="numpy").positions, axis=-1)
    assert d.max() <= 0.005 * rep.body_height * (1 + 1e-9)
    assert_allclose(played.rotations[0], walk.rotations[0], atol=1e-9)  # a key: exact


def test_bad_input(walk):
    for bad in (0.0, -0.01, float("nan"), float("inf")):
        with pytest.raises(InvalidInputError, match="tolerance"):
            reduce_motion(walk, bad)
    with pytest.raises(InvalidInputError, match="units"):
        reduce_motion(walk, 0.01, units="metres")
    with pytest.raises(InvalidInputError, match="kinds"):
        reduce_motion(walk, 0.01, kinds=["bezier"])
    with pytest.raises(InvalidInputError, match="step alone"):
        reduce_motion(walk, 0.01, kinds=["step"])
    with pytest.raises(InvalidInputError, match="relax"):
        reduce_motion(walk, 0.01, relax=0.5)
