"""Spring bones: rest, the analytic one-bone equilibrium, frame-rate independence, colliders, twins, bad input."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from animkit.dynamics import (
    ColliderGroup,
    SpringBones,
    SpringChain,
    SpringCollider,
    simulate_spring_bones,
)
from animkit.errors import InvalidInputError
from animkit.rig import Skeleton, forward_kinematics
from animkit.rig.motion import Motion
from animkit.transforms import quat_angle_between, quat_rotate
from dynamics._rigs import HEAD_SPHERE, HIT, body_pose, hair_rig, hair_springs, world_fn


@pytest.fixture(scope="module")
def sk() -> Skeleton:
    return hair_rig()


def test_at_rest_without_gravity_stays_at_rest(sk):
    springs = hair_springs(sk, gravity_power=0.0, stiffness=0.7)
    still = Motion.from_arrays(sk, np.zeros((90, 6, 3)), np.zeros((90, 6, 3)), frame_time=1 / 30)
    for mode in ("spec", "substep"):
        res = simulate_spring_bones(springs, still, mode=mode, backend="numpy")
        assert_allclose(res.swing, np.broadcast_to([0.0, 0.0, 0.0, 1.0], res.swing.shape), atol=1e-12)
        assert_allclose(res.pose(still.rotations), still.rotations, atol=1e-12)
        rest_tails = forward_kinematics(sk, np.zeros((6, 3))).tips[2:]
        assert_allclose(res.tails, np.broadcast_to(rest_tails, res.tails.shape), atol=1e-12)


@pytest.mark.parametrize("mode", ["spec", "substep"])
@pytest.mark.parametrize(("stiffness", "gravity"), [(2.0, 1.0), (0.5, 1.5), (1.0, 0.0)])
def test_one_bone_settles_at_the_analytic_equilibrium(mode, stiffness, gravity):
    # a bone pointing along +x; at rest the tail sits where stiffness * x_rest + gravity * (0, -1, 0) points
    # along the bone: the droop below horizontal is atan(gravity / stiffness)
    one = Skeleton.from_arrays(["base", "b"], [-1, 0], [[0, 0, 0], [0, 0, 0]], [[0, 0, 0], [0.5, 0, 0]])
    springs = SpringBones(one, [SpringChain(("b",), stiffness=stiffness, gravity_power=gravity, drag_force=0.3)])
    still = Motion.from_arrays(one, np.zeros((900, 2, 3)), frame_time=1 / 60)
    res = simulate_spring_bones(springs, still, mode=mode, backend="numpy")
    tail = res.tails[-1, 0]
    assert np.arctan2(-tail[1], tail[0]) == pytest.approx(np.arctan2(gravity, stiffness), abs=1e-7)
    assert np.linalg.norm(tail) == pytest.approx(0.5, abs=1e-12)
    # the joint rotation is a turn about -z by that angle
    assert_allclose(quat_rotate(res.rotations[-1, 0], [0.5, 0, 0]), tail, atol=1e-9)


def _shared_angles(res, fps: int) -> np.ndarray:
    return res.swing[:: fps // 30]


def test_substep_mode_is_frame_rate_independent_and_spec_mode_is_not(sk):
    springs = hair_springs(sk)
    world = world_fn(sk)
    runs = {}
    for fps in (30, 60, 120, 240):
        ts = np.arange(0.0, 3.0 + 1e-9, 1 / fps)
        p, tr = body_pose(ts)
        baked = Motion.from_arrays(sk, p, tr, frame_time=1 / fps)  # the motion as a file would hold it at fps
        for mode in ("substep", "spec"):
            runs[fps, mode, "baked"] = simulate_spring_bones(springs, baked, mode=mode)
            runs[fps, mode, "continuous"] = simulate_spring_bones(springs, world, ts, mode=mode)
    worst = {}
    for mode in ("substep", "spec"):
        for src in ("baked", "continuous"):
            ref = _shared_angles(runs[240, mode, src], 240)
            worst[mode, src] = max(
                float(np.degrees(quat_angle_between(_shared_angles(runs[fps, mode, src], fps), ref)).max())
                for fps in (30, 60, 120))
    assert worst["substep", "baked"] < 0.1
    assert worst["substep", "continuous"] < 1e-9
    assert worst["spec", "continuous"] > 1.0  # the standing complaint: the spec's update depends on the fps
    # and the swing is not trivial: the ponytail moves by tens of degrees
    assert np.degrees(quat_angle_between(runs[240, "substep", "continuous"].swing, [0, 0, 0, 1])).max() > 20


def test_substep_at_the_reference_rate_is_the_spec_update(sk):
    springs = hair_springs(sk)
    ts = np.arange(0.0, 2.0 + 1e-9, 1 / 60)
    a = simulate_spring_bones(springs, world_fn(sk), ts, mode="spec")
    b = simulate_spring_bones(springs, world_fn(sk), ts, mode="substep", rate=60.0, collision_passes=1)
    assert_allclose(b.swing, a.swing, atol=1e-12)
    assert_allclose(b.tails, a.tails, atol=1e-12)


def test_no_tip_inside_a_collider(sk):
    springs = hair_springs(sk, gravity_power=2.0, stiffness=0.3)
    world = world_fn(sk)
    ts = np.arange(0.0, 3.0, 1 / 60)
    res = simulate_spring_bones(springs, world, ts)
    w = world(ts)
    head = w[:, 1, :3, 3] + np.einsum("fij,j->fi", w[:, 1, :3, :3], HEAD_SPHERE[1])
    clear = np.linalg.norm(res.tails - head[:, None], axis=-1) - HEAD_SPHERE[0] - HIT
    a = w[:, 0, :3, 3] + w[:, 0, :3, :3] @ [0.0, 0.2, 0.0]
    b = w[:, 0, :3, 3] + w[:, 0, :3, :3] @ [0.0, 0.45, 0.0]
    ab = b - a
    u = np.clip(np.einsum("fki,fi->fk", res.tails - a[:, None], ab) / np.sum(ab * ab, -1)[:, None], 0, 1)
    cap = np.linalg.norm(res.tails - (a[:, None] + u[..., None] * ab[:, None]), axis=-1) - 0.1 - HIT
    assert clear.min() > -1e-9 and cap.min() > -1e-9
    assert_allclose(springs.clearance(w, res.tails), np.minimum(clear, cap), atol=1e-12)
    assert clear.min() < 0.01  # the hair does touch the head
    # without colliders the same motion puts tips inside the head
    free = simulate_spring_bones(SpringBones(sk, [SpringChain(("h1", "h2", "h3", "h4"), stiffness=0.3,
                                                              gravity_power=2.0, drag_force=0.4)]), world, ts)
    assert (np.linalg.norm(free.tails - head[:, None], axis=-1) - HEAD_SPHERE[0] - HIT).min() < -0.01
    # the spec's single push may leave a tip slightly inside, as in every VRM runtime
    spec = simulate_spring_bones(springs, world, ts, mode="spec")
    assert (np.linalg.norm(spec.tails - head[:, None], axis=-1) - HEAD_SPHERE[0] - HIT).min() > -0.005


def test_bone_lengths_and_joint_rotations_match_forward_kinematics(sk):
    springs = hair_springs(sk)
    ts = np.arange(0.0, 1.5, 1 / 30)
    p, tr = body_pose(ts)
    base = Motion.from_arrays(sk, p, tr, frame_time=1 / 30)
    res = simulate_spring_bones(springs, base)
    out = res.motion(base)
    fk = out.fk(backend="numpy")
    # the chain posed by its new Euler angles puts every tail where the simulation did
    ends = np.asarray(fk.tips)[:, springs.joint_bone]
    assert_allclose(ends, res.tails, atol=1e-9)
    # and the joint quaternions are what FK applies
    fkq = forward_kinematics(sk, np.concatenate([base.quaternions()[:, :2], res.rotations], axis=1), tr)
    assert_allclose(np.asarray(fkq.tips)[:, 2:], res.tails, atol=1e-9)
    # other bones untouched
    assert_allclose(out.rotations[:, :2], base.rotations[:, :2], atol=0)


def test_animated_rest_follows_the_keys(sk):
    # a still rig whose ponytail is keyed to a fixed bend: with rest="animated" the spring rests at the key
    springs = hair_springs(sk, gravity_power=0.0)
    rot = np.zeros((60, 6, 3))
    rot[:, 2] = (0.4, 0.0, 0.2)
    keyed = Motion.from_arrays(sk, rot, np.zeros((60, 6, 3)), frame_time=1 / 30)
    res = simulate_spring_bones(springs, keyed, rest="animated")
    assert_allclose(res.pose(keyed.rotations), keyed.rotations, atol=1e-9)
    bind = simulate_spring_bones(springs, keyed, rest="bind")
    assert np.abs(bind.pose(keyed.rotations)[-1, 2] - rot[-1, 2]).max() > 0.1


def test_center_space_removes_the_root_motion(sk):
    # the whole character slides: in the root's (center) space the hair does not swing at all
    springs = SpringBones(sk, [SpringChain(("h1", "h2", "h3", "h4"), gravity_power=0.0, center="hips")])
    ts = np.arange(0.0, 1.0, 1 / 60)
    tr = np.zeros((ts.size, 6, 3))
    tr[:, 0, 0] = 0.5 * np.sin(2 * np.pi * ts)
    slide = Motion.from_arrays(sk, np.zeros((ts.size, 6, 3)), tr, frame_time=1 / 60)
    res = simulate_spring_bones(springs, slide)
    assert_allclose(res.swing, np.broadcast_to([0, 0, 0, 1.0], res.swing.shape), atol=1e-9)
    world = simulate_spring_bones(SpringBones(sk, [SpringChain(("h1", "h2", "h3", "h4"), gravity_power=0.0)]), slide)
    assert np.degrees(quat_angle_between(world.swing, [0, 0, 0, 1])).max() > 5


def test_batched_world_transforms_and_compiled_twin_agree(sk):
    pytest.importorskip("numba")
    springs = hair_springs(sk)
    ts = np.arange(0.0, 1.0, 1 / 60)
    w1 = world_fn(sk)(ts)
    w2 = world_fn(sk)(ts + 0.37)
    batch = np.stack([w1, w2])  # (2, F, J, 4, 4): two independent systems
    for mode in ("spec", "substep"):
        a = simulate_spring_bones(springs, (ts, batch), mode=mode, backend="numpy")
        b = simulate_spring_bones(springs, (ts, batch), mode=mode, backend="numba")
        assert a.swing.shape == (2, ts.size, 4, 4)
        assert_allclose(b.swing, a.swing, atol=1e-12)
        assert_allclose(b.tails, a.tails, atol=1e-12)
        one = simulate_spring_bones(springs, (ts, w2), mode=mode, backend="numpy")
        assert_allclose(a.swing[1], one.swing, atol=1e-14)


@settings(max_examples=20, deadline=None)
@given(stiffness=st.floats(0.0, 4.0), gravity=st.floats(0.0, 2.0), drag=st.floats(0.05, 1.0),
       fps=st.sampled_from([24, 30, 60]))
def test_properties_unit_quaternions_and_lengths(sk, stiffness, gravity, drag, fps):
    springs = hair_springs(sk, stiffness=stiffness, gravity_power=gravity, drag_force=drag)
    ts = np.arange(0.0, 0.5, 1 / fps)
    res = simulate_spring_bones(springs, world_fn(sk), ts, backend="numpy", rate=120.0)
    assert_allclose(np.linalg.norm(res.swing, axis=-1), 1.0, atol=1e-12)
    # each bone keeps its length: consecutive tails are one bone apart
    assert_allclose(np.linalg.norm(res.tails[:, 1:] - res.tails[:, :-1], axis=-1), 0.08, atol=1e-9)


def test_bad_input_is_a_clear_error(sk):
    chain = ("h1", "h2", "h3", "h4")
    with pytest.raises(InvalidInputError, match="no bone 'tail9'"):
        SpringBones(sk, [SpringChain(("h1", "tail9"))])
    with pytest.raises(InvalidInputError, match="not an ancestor"):
        SpringBones(sk, [SpringChain(("h3", "h2"))])
    with pytest.raises(InvalidInputError, match="starts at the root bone"):
        SpringBones(sk, [SpringChain(("hips", "head"))])
    with pytest.raises(InvalidInputError, match="in two springs"):
        SpringBones(sk, [SpringChain(("h1", "h2")), SpringChain(("h2", "h3"))])
    with pytest.raises(InvalidInputError, match=r"drag_force must be \[0, 1\]"):
        SpringBones(sk, [SpringChain(chain, drag_force=1.5)])
    with pytest.raises(InvalidInputError, match="stiffness must be >= 0"):
        SpringBones(sk, [SpringChain(chain, stiffness=[1, 1, -1, 1])])
    with pytest.raises(InvalidInputError, match="gravity_dir must not be zero"):
        SpringBones(sk, [SpringChain(chain, gravity_dir=(0, 0, 0))])
    with pytest.raises(InvalidInputError, match="collider group 3"):
        SpringBones(sk, [SpringChain(chain, collider_groups=(3,))])
    with pytest.raises(InvalidInputError, match="names collider 5"):
        SpringBones(sk, [SpringChain(chain)], [SpringCollider("head", 0.1)], [ColliderGroup((5,))])
    with pytest.raises(InvalidInputError, match="collider 0: the skeleton has no bone 'neck'"):
        SpringBones(sk, [SpringChain(chain)], [SpringCollider("neck", 0.1)])
    with pytest.raises(InvalidInputError, match="center 'h2' must be its first bone or an ancestor"):
        SpringBones(sk, [SpringChain(chain, center="h2")])
    hinge = Skeleton.from_arrays(["a", "b"], [-1, 0], extents=[[0, 1, 0], [0, 1, 0]], joint_kinds=["ball", "hinge"])
    with pytest.raises(InvalidInputError, match="hinge joint"):
        SpringBones(hinge, [SpringChain(("b",))])
    flat = Skeleton.from_arrays(["a", "b"], [-1, 0], extents=[[0, 1, 0], [0, 0, 0]])
    with pytest.raises(InvalidInputError, match="zero length"):
        SpringBones(flat, [SpringChain(("b",))])
    springs = hair_springs(sk)
    still = Motion.from_arrays(sk, np.zeros((5, 6, 3)), frame_time=1 / 30)
    with pytest.raises(InvalidInputError, match="rate must be a positive number"):
        simulate_spring_bones(springs, still, rate=0.0)
    with pytest.raises(InvalidInputError, match="mode must be one of"):
        simulate_spring_bones(springs, still, mode="fast")
    with pytest.raises(InvalidInputError, match="strictly increasing"):
        simulate_spring_bones(springs, still, times=[0.0, 0.1, 0.1])
    with pytest.raises(InvalidInputError, match="callable source needs times"):
        simulate_spring_bones(springs, world_fn(sk))
    bad = world_fn(sk)(np.arange(5) / 30)
    bad[2, 1, 0, 3] = np.nan
    with pytest.raises(InvalidInputError, match="must be finite"):
        simulate_spring_bones(springs, (np.arange(5) / 30, bad))
    other = Skeleton.from_arrays(["x"], [-1])
    with pytest.raises(InvalidInputError, match="not the springs' skeleton"):
        simulate_spring_bones(springs, Motion.from_arrays(other, np.zeros((3, 1, 3))))


def test_preroll_starts_the_springs_settled():
    one = Skeleton.from_arrays(["base", "b"], [-1, 0], [[0, 0, 0], [0, 0, 0]], [[0, 0, 0], [0.5, 0, 0]])
    springs = SpringBones(one, [SpringChain(("b",), stiffness=1.0, gravity_power=1.0, drag_force=0.3)])
    still = Motion.from_arrays(one, np.zeros((10, 2, 3)), frame_time=1 / 30)
    for mode in ("spec", "substep"):
        res = simulate_spring_bones(springs, still, mode=mode, preroll=20.0)
        droop = np.arctan2(-res.tails[:, 0, 1], res.tails[:, 0, 0])
        assert_allclose(droop, np.pi / 4, atol=1e-6)  # settled at atan(1 / 1) from the first frame on
    with pytest.raises(InvalidInputError, match="preroll"):
        simulate_spring_bones(springs, still, preroll=-1.0)
