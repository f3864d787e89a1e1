"""animkit.rig.units: scaling, world rotation / up axis and the metres guess, against independent references
(forward kinematics of the input transformed by hand, scipy rotations, exact unit factors)."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.spatial.transform import Rotation

from _helpers import DATA
from animkit.errors import InvalidInputError
from animkit.io.bvh import read_bvh
from animkit.rig import Skeleton, forward_kinematics
from animkit.rig.motion import Motion
from animkit.rig.units import (
    CMU_METERS_PER_UNIT,
    change_up_axis,
    meters_per_unit,
    rest_height,
    rotate_motion,
    rotate_skeleton,
    scale_motion,
    scale_skeleton,
    up_axis_rotation,
)

CLIP = DATA / "bvh" / "cmu_02_01.bvh"


def world(m: Motion) -> np.ndarray:
    return forward_kinematics(m.skeleton, m.rotations, m.translations).local_from_bone


@pytest.fixture(scope="module")
def motion() -> Motion:
    return read_bvh(CLIP).motion.take(np.arange(0, 344, 7))


def test_scale_motion_scales_every_position(motion: Motion) -> None:
    s = scale_motion(motion, 0.0254)
    a, b = world(motion), world(s)
    assert_allclose(b[..., :3, 3], 0.0254 * a[..., :3, 3], atol=1e-12)
    assert_allclose(b[..., :3, :3], a[..., :3, :3], atol=1e-15)
    assert_allclose(s.skeleton.extents, 0.0254 * motion.skeleton.extents)
    assert s.frame_time == motion.frame_time and s.skeleton.names == motion.skeleton.names
    with pytest.raises(InvalidInputError, match="positive"):
        scale_motion(motion, 0.0)


def test_scale_skeleton_scales_piston_limits_and_slides() -> None:
    sk = Skeleton.from_arrays(["a", "b"], [-1, 0], [[0, 0, 0], [0, 1, 0]], joint_kinds=["ball", "piston"],
                              lower=[[-1, -1, -1], [0.0, 0, 0]], upper=[[1, 1, 1], [2.0, 0, 0]])
    s = scale_skeleton(sk, 3.0)
    assert s.upper[1, 0] == 6.0 and s.upper[0, 0] == 1.0  # lengths scale, angles do not
    m = Motion.from_arrays(sk, np.array([[[0.3, 0.2, 0.1], [0.5, 0, 0]]]))
    a, b = world(m), world(scale_motion(m, 3.0))
    assert_allclose(b[..., :3, 3], 3 * a[..., :3, 3], atol=1e-12)


def test_up_axis_rotation() -> None:
    r = up_axis_rotation("y", "z")
    assert_allclose(r @ [0, 1, 0], [0, 0, 1])
    assert_allclose(r @ [0, 0, 1], [0, -1, 0])  # a Y-up character facing +Z faces -Y in Z-up (Blender)
    assert_allclose(r, Rotation.from_euler("x", 90, degrees=True).as_matrix(), atol=1e-15)
    assert_allclose(up_axis_rotation("z", "y") @ r, np.eye(3), atol=1e-15)
    assert_allclose(up_axis_rotation("y", "y"), np.eye(3))
    with pytest.raises(InvalidInputError, match="up axis"):
        up_axis_rotation("y", "x")


def test_rotate_motion_rotates_the_world_about_a_pivot(motion: Motion) -> None:
    rng = np.random.default_rng(3)
    F = motion.n_frames
    rots = Rotation.random(F, random_state=rng).as_matrix()
    c = np.array([1.0, -2.0, 0.5])
    for r in (rots[0], rots):
        out = rotate_motion(motion, r, pivot=c)
        a, b = world(motion), world(out)
        rr = np.broadcast_to(r, (F, 3, 3))
        want_p = np.einsum("fij,fkj->fki", rr, a[..., :3, 3] - c) + c
        assert_allclose(b[..., :3, 3], want_p, atol=1e-9)
        assert_allclose(b[..., :3, :3], np.einsum("fij,fkjl->fkil", rr, a[..., :3, :3]), atol=1e-9)
        assert out.skeleton is motion.skeleton  # children and offsets untouched: still a plain BVH rig
        assert_allclose(out.rotations[:, 1:], motion.rotations[:, 1:])


def test_rotate_motion_rest_turns_the_rest_pose_and_every_frame(motion: Motion) -> None:
    from animkit.rig import bind_pose

    r = Rotation.random(random_state=11).as_matrix()
    c = np.array([0.5, 1.0, -3.0])
    out = rotate_motion(motion, r, pivot=c, rest=True)
    a, b = world(motion), world(out)
    assert_allclose(b[..., :3, 3], (a[..., :3, 3] - c) @ r.T + c, atol=1e-9)
    assert_allclose(b[..., :3, :3], np.einsum("ij,fkjl->fkil", r, a[..., :3, :3]), atol=1e-9)
    assert_allclose(out.rotations, motion.rotations)  # the pose rows are the file's: only the rest turned
    rest_a = bind_pose(motion.skeleton).local_from_bind
    rest_b = bind_pose(out.skeleton).local_from_bind
    assert_allclose(rest_b[:, :3, 3], rest_a[:, :3, 3] @ r.T, atol=1e-9)  # rotate_skeleton: about the origin
    assert_allclose(rest_b[:, :3, :3], np.einsum("ij,kjl->kil", r, rest_a[:, :3, :3]), atol=1e-9)
    assert rotate_skeleton(motion.skeleton, np.eye(3)) is motion.skeleton
    with pytest.raises(InvalidInputError, match="shape"):
        rotate_motion(motion, np.broadcast_to(r, (motion.n_frames, 3, 3)), rest=True)


def test_rotate_motion_refuses_what_is_not_a_rotation(motion: Motion) -> None:
    with pytest.raises(InvalidInputError, match="proper rotation"):
        rotate_motion(motion, np.diag([1.0, 1.0, -1.0]))
    with pytest.raises(InvalidInputError, match="shape"):
        rotate_motion(motion, np.eye(4))


def test_change_up_axis_round_trip(motion: Motion) -> None:
    z = change_up_axis(motion, "y", "z")
    a, b = world(motion), world(z)
    assert_allclose(b[..., :3, 3], a[..., :3, 3] @ up_axis_rotation("y", "z").T, atol=1e-9)
    back = change_up_axis(z, "z", "y")
    assert_allclose(world(back)[..., :3, 3], a[..., :3, 3], atol=1e-9)
    assert change_up_axis(motion, "y", "y") is motion


def test_meters_per_unit_recognises_cmu_and_exact_units() -> None:
    sk = read_bvh(CLIP).skeleton
    f, unit = meters_per_unit(sk)
    assert unit == "cmu" and f == CMU_METERS_PER_UNIT == (1.0 / 0.45) * 2.54 / 100
    # the same rig without its CMU joint names, made 68 inches tall: exactly 0.0254 m per unit
    renamed = Skeleton.from_arrays([f"j{k}" for k in range(sk.n_bones)], sk.parents, sk.offsets, sk.extents)
    inches = scale_skeleton(renamed, 68.0 / rest_height(renamed))
    assert meters_per_unit(inches) == (0.0254, "inch")
    assert meters_per_unit(scale_skeleton(renamed, 172.0 / rest_height(renamed))) == (0.01, "cm")
    assert meters_per_unit(scale_skeleton(renamed, 1.8 / rest_height(renamed))) == (1.0, "m")
    with pytest.raises(InvalidInputError, match="cannot tell the length unit"):
        meters_per_unit(scale_skeleton(renamed, 0.2 / rest_height(renamed)))


def test_rest_height_of_a_hand_built_rig() -> None:
    sk = Skeleton.from_arrays(["hip", "knee", "head"], [-1, 0, 0], [[0, 1, 0], [0, -0.5, 0], [0, 0.7, 0]],
                              [[0, 0, 0], [0, -0.5, 0], [0, 0.2, 0]])
    # lowest: knee tip at 1 - 0.5 - 0.5 = 0; highest: head tip at 1 + 0.7 + 0.2 = 1.9
    assert rest_height(sk) == pytest.approx(1.9)
    assert rest_height(sk, up_axis=0) == 0.0
