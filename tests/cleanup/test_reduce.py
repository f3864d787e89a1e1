"""Keyframe reduction: the bound in joint space is never exceeded (hypothesis), kinds, CMU figures, the peer."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose
from scipy.spatial.transform import Rotation

from animkit.animation.paths import bone_path
from animkit.cleanup import body_height, greedy_decimate, motion_from_clip, reduce_motion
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
        rp, tp = bone_path(nm, "rotation"), bone_path(nm, "translation")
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


def test_a_step_key_held_to_the_last_frame_is_measured_there():
    """Regression: a 2-frame motion whose free root moves in frame 1.  The fitter kept the root translation and
    the child's rotation as one STEP key each but measured them with a key at the last frame too, so it never
    saw their error there (0.032 against a bound of 0.027), and the final check returned the clip anyway."""
    sk = Skeleton.from_arrays(["j0", "j1"], [-1, 0], [[0, 0, 0], [0.0160141, -0.09059244, -0.24913504]],
                              extents=[[0.00979893, 0.38660591, -0.4412722], [0.29121243, -0.38087275, -0.19214578]],
                              joint_kinds=["free", "ball"])
    rot = np.array([[[-0.91283759, 1.22899486, -1.31498833], [0.03381228, 1.26698195, 0.0048172]],
                    [[-1.03186053, 1.42305401, -1.53935541], [0.02952514, 1.22292832, 0.01215382]]])
    tr = np.zeros((2, 2, 3))
    tr[1, 0] = [0.01701128, 0.01594575, -0.00678762]
    m = Motion.from_arrays(sk, rot, tr, frame_time=1 / 60)
    bound = 0.03125 * body_height(sk)
    for relax in (1.0, 3.0):
        clip, rep = reduce_motion(m, 0.03125, units="height", relax=relax, backend="numpy")
        d = np.linalg.norm(played_points(m, clip) - dense_points(sk, m.quaternions(), m.translations), axis=-1)
        assert d.max() <= bound
        assert rep.worst_error == pytest.approx(d.max(), abs=1e-12)
        # the root moves 0.024 and its child's rotation adds more at the leaf tip: neither can stay one key
        assert clip[bone_path("j0", "translation")].n_keys == 2


@st.composite
def tiny_motions(draw):
    """2-4 frames, translation rows on the root and on some non-roots (up to the size of the bones, so the
    translated links are longer than their offsets), constant channels, big and small jumps, plain rigs and
    rigs with rest rotations and axes."""
    rng = np.random.default_rng(draw(st.integers(0, 2**31)))
    J = draw(st.integers(1, 5))
    parents = [-1] + [int(rng.integers(0, j)) for j in range(1, J)]
    offsets = rng.uniform(-1, 1, (J, 3)) * rng.uniform(0.05, 1.0, (J, 1))
    offsets[0] = 0
    extents = rng.uniform(-0.5, 0.5, (J, 3)) * (rng.random((J, 1)) < 0.8)
    frames = {}
    if draw(st.booleans()):  # a rig with rest rotations and joint axes (glTF-like): R_joint in the axes frame
        frames = {"rest_rotations": Rotation.random(J, rng=rng).as_quat(),
                  "axes": Rotation.random(J, rng=rng).as_matrix()}
    sk = Skeleton.from_arrays([f"j{k}" for k in range(J)], parents, offsets, extents,
                              joint_kinds=["free"] + ["ball"] * (J - 1), **frames)
    F = draw(st.integers(2, 4))
    step = draw(st.sampled_from([1e-3, 0.05, 0.5]))  # how far a frame moves
    rot = rng.normal(size=(1, J, 3)) + np.cumsum(rng.normal(scale=step, size=(F, J, 3)), axis=0)
    rot *= rng.random((1, J, 3)) < 0.8  # some channels constant (zero)
    tr = np.cumsum(rng.normal(scale=step, size=(F, J, 3)), axis=0)
    tr[:, 1:] *= rng.random((1, J - 1, 1)) < 0.5  # translation rows on some non-roots
    tr -= tr[:1] * (rng.random((1, J, 1)) < 0.5)  # some start at 0 (a translation that only moves later)
    m = Motion.from_arrays(sk, rot, tr, frame_time=1 / draw(st.sampled_from([24.0, 60.0, 120.0])))
    return m, draw(st.floats(1e-3, 0.1))


@given(case=tiny_motions(), relax=st.sampled_from([1.0, 3.0]), units=st.sampled_from(["height", "file"]),
       kinds=st.sampled_from([("step", "linear", "hermite"), ("step", "linear"), ("hermite",), ("step", "hermite")]))
@settings(max_examples=150, deadline=None)
def test_tiny_clips_with_translations_never_exceed_the_bound(case, relax, units, kinds):
    m, tol = case
    sk = m.skeleton
    if units == "height":
        try:
            body_height(sk)
        except InvalidInputError:  # a flat skeleton has no body height: only file units
            with pytest.raises(InvalidInputError, match="no height"):
                reduce_motion(m, tol, units=units)
            return
    clip, rep = reduce_motion(m, tol, units=units, relax=relax, kinds=kinds, backend="numpy")
    bound = tol * (body_height(sk) if units == "height" else 1.0)
    d = np.linalg.norm(played_points(m, clip) - dense_points(sk, m.quaternions(), m.translations), axis=-1)
    assert d.max() <= bound * (1 + 1e-9) + 1e-12
    assert rep.worst_error == pytest.approx(d.max(), abs=1e-9 * max(1.0, bound))
    assert rep.keys == sum(ch.n_keys for ch in clip.channels) <= rep.dense_keys
    assert all(ch.kind in ("step", "slerp", "linear", "hermite") for ch in clip.channels)


@pytest.mark.parametrize("broken", ["first", "always"])
def test_the_final_check_repairs_a_clip_the_rounds_got_wrong(walk, monkeypatch, broken):
    """The written clip is verified whatever the forward-kinematics rounds concluded: with the rounds claiming
    success without looking (once: the float64 repair rounds fix it; always: the channels above the offending
    points, then every channel, get a key at every frame), the clip still keeps the bound."""
    import animkit.cleanup.reduce as red

    real = red._fk_rounds
    calls = []

    def lying(*args, **kwargs):
        calls.append(1)
        return True if broken == "always" or len(calls) == 1 else real(*args, **kwargs)

    monkeypatch.setattr(red, "_fk_rounds", lying)
    m = walk.take(np.arange(60))
    clip, rep = reduce_motion(m, 0.002, backend="numpy")
    d = np.linalg.norm(played_points(m, clip) - dense_points(m.skeleton, m.quaternions(), m.translations), axis=-1)
    assert len(calls) >= 2  # the first clip was out of bound
    assert d.max() <= 0.002 * rep.body_height and rep.worst_error == pytest.approx(d.max(), abs=1e-12)
    assert rep.keys < rep.dense_keys if broken == "first" else rep.keys <= rep.dense_keys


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
    assert clip[bone_path("root", "rotation")].kind == "step"
    assert clip[bone_path("c", "rotation")].n_keys == 1
    a = clip[bone_path("a", "rotation")]
    assert a.kind == "slerp" and a.n_keys == 2
    b = clip[bone_path("b", "rotation")]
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


def test_reduced_clip_of_a_rig_with_rest_rotations_exports_to_gltf(tmp_path):
    """Hermite rotations (4 floats on a cubic) of a rig with rest rotations and joint axes: the glTF node rotation
    is R_rest A R_joint A^T, so the written CUBICSPLINE keys and tangents carry those constant factors, and the
    file plays what the clip plays (to float32 storage)."""
    from animkit.io.gltf import export_glb, read_gltf

    rng = np.random.default_rng(1)
    sk = Skeleton.from_arrays(["a", "b", "c"], [-1, 0, 1], [[0, 0, 0], [0, 1, 0], [0, 1, 0]], [[0, 1, 0]] * 3,
                              rest_rotations=Rotation.random(3, rng=rng).as_quat(),
                              axes=Rotation.random(3, rng=rng).as_matrix())
    t = np.arange(120) / 60
    rot = np.zeros((120, 3, 3))
    rot[:, 1] = np.stack([np.sin(2 * t), 0.5 * np.cos(3 * t), 0.3 * t], -1)
    rot[:, 2, 0] = np.sin(5 * t)
    m = Motion.from_arrays(sk, rot, None, frame_time=1 / 60)
    clip, rep = reduce_motion(m, 0.001, backend="numpy")
    assert rep.kinds["hermite"] == 2
    export_glb(tmp_path / "r.glb", sk, clips=[clip])
    doc = read_gltf(tmp_path / "r.glb")
    got = doc.world_matrices(0, m.times)[:, doc.skins[0].joints[: sk.n_bones]]  # the bones (then the leaf tips)
    want = forward_kinematics(sk, motion_from_clip(clip, m, backend="numpy").rotations).local_from_bone
    assert_allclose(got, want, atol=1e-6)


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
