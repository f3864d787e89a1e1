"""The transfer itself: rest alignment (T-pose onto A-pose, other bone axes), the earlier ``retarget`` call form,
hinges, joint limits (clamped and counted), root motion (scale, ``in_place``), glTF sources, output formats and
the command line."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.spatial.transform import Rotation

from _helpers import DATA
from animkit.animation import load_clip, motion_from_clip
from animkit.characters import humanoid_skeleton
from animkit.cli.main import main
from animkit.errors import InvalidInputError
from animkit.io.bvh import read_bvh
from animkit.io.retargeting import load_retarget_source, load_retarget_target, retarget_file
from animkit.retarget import hip_height, leg_length, plan_retarget, retarget
from animkit.rig import Skeleton, bind_pose, forward_kinematics
from animkit.rig.motion import Motion

WALK = DATA / "bvh" / "cmu_02_01.bvh"
CESIUM = DATA / "gltf" / "CesiumMan" / "glTF-Binary" / "CesiumMan.glb"


@pytest.fixture(scope="module")
def walk():
    return read_bvh(WALK).motion


def arm_rig(direction, rest_seed=None, names=("root", "upper_arm.L", "forearm.L")) -> Skeleton:
    """A root and a two-bone arm along ``direction`` (ball joints); optionally random rest frames."""
    d = np.asarray(direction, dtype=float)
    d /= np.linalg.norm(d)
    world_pos = np.array([[0, 1.5, 0], [0.2, 1.5, 0], [0.2, 1.5, 0] + 0.3 * d])
    ext_w = np.array([[0.2, 0, 0], 0.3 * d, 0.25 * d])
    q = np.eye(3)[None].repeat(3, 0) if rest_seed is None else Rotation.random(3, random_state=rest_seed).as_matrix()
    par = [-1, 0, 1]
    offsets, local, ext = [], [], []
    for j, p in enumerate(par):
        qp = np.eye(3) if p < 0 else q[p]
        pp = np.zeros(3) if p < 0 else world_pos[p]
        offsets.append(qp.T @ (world_pos[j] - pp))
        local.append(qp.T @ q[j])
        ext.append(q[j].T @ ext_w[j])
    return Skeleton.from_arrays(list(names), par, offsets, ext, rest_rotations=Rotation.from_matrix(local).as_quat())


def bone_dirs(sk: Skeleton, pose, trans=None):
    fk = forward_kinematics(sk, pose, trans)
    return fk.tips - fk.positions


def test_t_pose_source_onto_a_pose_target_follows_the_directions(rng):
    src = arm_rig([1, 0, 0])  # T-pose arm
    tgt = arm_rig([np.sin(np.radians(18)), -np.cos(np.radians(18)), 0], rest_seed=5,
                  names=("Hips", "mixamorig:LeftArm", "mixamorig:LeftForeArm"))  # arm 18 degrees out of vertical
    pose = rng.uniform(-0.8, 0.8, (50, 3, 3))
    m = Motion.from_arrays(src, pose, frame_time=0.1)
    plan = plan_retarget(src, tgt, {"Hips": "root", "mixamorig:LeftArm": "upper_arm.L",
                                    "mixamorig:LeftForeArm": "forearm.L"})
    # the arms' alignment is the 72-degree turn between the rest poses (about the frontal normal, z)
    ang = np.degrees(np.linalg.norm(Rotation.from_matrix(plan.alignment[1:]).as_rotvec(), axis=-1))
    assert_allclose(ang, 72.0, atol=1e-9)
    out = plan.apply(m).motion
    ds, dt = bone_dirs(src, pose), bone_dirs(tgt, out.rotations, out.translations)
    cos = np.sum(ds[:, 1:] * dt[:, 1:], -1) / np.linalg.norm(ds[:, 1:], axis=-1) / np.linalg.norm(dt[:, 1:], axis=-1)
    assert_allclose(cos, 1.0, atol=1e-12)
    # at the source's rest pose the target arm is horizontal: the A-pose turned into the T-pose
    rest = plan.apply(Motion.from_arrays(src, np.zeros((1, 3, 3)))).motion
    d = bone_dirs(tgt, rest.rotations, rest.translations)[0, 1]
    assert_allclose(d / np.linalg.norm(d), [1, 0, 0], atol=1e-12)


def test_hinge_axis_calibrated_to_the_sources_elbow(rng):
    """A source elbow bending about an axis 30 degrees off the target hinge's: with the calibration the target's
    upper arm rolls about its length so that the hinge takes the whole bend (directions exact); without it the
    hinge takes only the bend's part about its own axis."""
    src = arm_rig([1, 0, 0])  # T-pose arm, ball joints
    F = 40
    omega = np.array([0.0, -np.cos(np.radians(30)), np.sin(np.radians(30))])  # perpendicular to the arm (+x)
    theta = np.linspace(0.0, 1.4, F)
    pose = np.zeros((F, 3, 3))
    pose[:, 1] = rng.uniform(-0.4, 0.4, (F, 3))
    pose[:, 2] = Rotation.from_rotvec(theta[:, None] * omega).as_euler("ZYX")[:, ::-1]  # (x, y, z) of Rz Ry Rx
    m = Motion.from_arrays(src, pose, frame_time=0.1)
    d = np.array([np.sin(np.radians(18)), -np.cos(np.radians(18)), 0.0])
    tgt = Skeleton.from_lecture([dict(name="root", extent=(0.2, 0, 0)),
                                 dict(name="upper", parent="root", extent=list(0.3 * d)),
                                 dict(name="fore", parent="upper", extent=list(0.25 * d), joint="hinge", axis="x")],
                                base=(0, 1.5, 0))
    plan = plan_retarget(src, tgt, {"root": "root", "upper": "upper_arm.L", "fore": "forearm.L"})
    ds = bone_dirs(src, pose)[:, 2]

    def fore_angle(res):
        dt = bone_dirs(tgt, res.motion.rotations, res.motion.translations)[:, 2]
        c = np.sum(ds * dt, -1) / np.linalg.norm(ds, axis=-1) / np.linalg.norm(dt, axis=-1)
        return np.degrees(np.arccos(np.clip(c, -1, 1)))

    plain = plan.apply(m, calibrate=False)
    cal = plan.apply(m)
    assert fore_angle(plain).max() > 5.0
    assert fore_angle(cal).max() < 1e-5  # degrees (arccos round-off)
    # the upper arm keeps its direction; only its roll changed (by the 30 degrees between the axes)
    assert_allclose(bone_dirs(tgt, cal.motion.rotations, cal.motion.translations)[:, 1],
                    bone_dirs(tgt, plain.motion.rotations, plain.motion.translations)[:, 1], atol=1e-12)
    roll = Rotation.from_matrix(cal.plan.alignment[1] @ plain.plan.alignment[1].T).magnitude()
    assert_allclose(np.degrees(roll), 30.0, atol=1e-6)
    no_hinge = plan_retarget(src, src)
    assert plan.calibrated(m) is not plan and no_hinge.calibrated(m) is no_hinge


def test_earlier_call_form_and_leg_length(walk):
    src = walk.skeleton
    # same names, bones 1.5 times longer: the same motion 1.5 times larger
    tgt = Skeleton.from_arrays(src.names, src.parents, np.asarray(src.offsets) * 1.5,
                               np.asarray(src.extents) * 1.5, euler_orders=src.euler_orders,
                               joint_kinds=src.joint_kinds)
    assert_allclose(leg_length(tgt) / leg_length(src), 1.5)
    assert hip_height(src) == leg_length(src) == pytest.approx(16.345, abs=0.001)
    out = retarget(walk, tgt)
    assert_allclose(out.fk().positions, walk.fk().positions * 1.5, atol=1e-9)
    assert_allclose(out.root_translation, walk.root_translation * 1.5, atol=1e-9)
    # {source: target} as before (the earlier form), here onto the 3ds Max release's names and orders
    mx = read_bvh(DATA / "bvh" / "cmu_131_01_max.bvh").skeleton
    out2 = retarget(walk, mx, {"Hips": "Hips", "LeftUpLeg": "LeftHip", "LeftLeg": "LeftKnee"})
    assert out2.skeleton is mx and out2.rotations.shape == (344, 31, 3)
    assert np.all(out2.rotations[:, mx.index("RightKnee")] == 0)  # only the map's pairs: the rest keep their rest
    ds = walk.fk().positions
    dm = out2.fk().positions
    # the knee-to-ankle direction follows the source's (ball joints, same rest directions up to proportions)
    a = ds[:, src.index("LeftFoot")] - ds[:, src.index("LeftLeg")]
    b = dm[:, mx.index("LeftAnkle")] - dm[:, mx.index("LeftKnee")]
    ang = np.degrees(np.arccos(np.clip(np.sum(a * b, -1) / np.linalg.norm(a, axis=-1) / np.linalg.norm(b, axis=-1),
                                       -1, 1)))
    assert np.median(ang) < 0.5


def test_hinge_takes_the_twist_about_its_axis():
    src = Skeleton.from_arrays(["hip", "knee"], [-1, 0], [[0, 1, 0], [0, -1, 0]], [[0, -1, 0], [0, -1, 0]])
    rot = np.zeros((4, 2, 3))
    rot[:, 1, 0] = [0.0, 0.3, 0.6, -0.2]  # the knee bends about x
    rot[:, 1, 1] = 0.1  # a little twist the hinge cannot take
    m = Motion.from_arrays(src, rot, frame_time=0.1)
    tgt = Skeleton.from_lecture([dict(name="hip", extent=(0, -1, 0)),
                                 dict(name="knee", parent="hip", extent=(0, -1, 0), joint="hinge", axis="x")],
                                base=(0, 1, 0))
    out = plan_retarget(src, tgt).apply(m, calibrate=False).motion  # the hinge axis as the rig has it
    q = Rotation.from_euler("ZYX", rot[:, 1, ::-1]).as_quat()  # scipy: Rz Ry Rx
    twist = 2 * np.arctan2(q[:, 0], q[:, 3])  # swing-twist about x (the lecture knee's x axis is world x)
    assert_allclose(out.rotations[:, 1, 0], twist, atol=1e-12)
    assert np.all(out.rotations[:, 1, 1:] == 0)


def test_limits_are_clamped_and_counted(walk):
    hum = humanoid_skeleton()
    plan = plan_retarget(walk.skeleton, hum)
    res = plan.apply(walk)
    lo, hi = np.asarray(hum.lower), np.asarray(hum.upper)
    a = res.motion.rotations
    assert np.all(a >= lo - 1e-12) and np.all(a <= hi + 1e-12)
    assert res.n_clamped == sum(res.report.clamps.values()) > 0
    assert 0 < res.clamped_frames <= walk.n_frames
    free = plan.apply(walk, limits=False)
    assert free.n_clamped == 0
    over = (free.motion.rotations < lo - 1e-9) | (free.motion.rotations > hi + 1e-9)
    assert over.any()
    # the root level has no achieved-parent correction: there, clamped values are exactly those beyond the limits
    top = [hum.index(n) for n in ("spine",)]
    assert res.clamps[top].sum() == over[:, top].sum()


def test_in_place_and_scale(walk):
    hum = humanoid_skeleton()
    plan = plan_retarget(walk.skeleton, hum)
    moving = plan.apply(walk, report=False).motion.fk().positions[:, plan.hips]
    still = plan.apply(walk, in_place=True, report=False).motion.fk().positions[:, plan.hips]
    rest = bind_pose(hum).positions[plan.hips]
    assert_allclose(still[:, [0, 2]], np.broadcast_to(rest[[0, 2]], (walk.n_frames, 2)), atol=1e-12)
    assert_allclose(still[:, 1], moving[:, 1], atol=1e-12)
    assert np.ptp(moving[:, 2]) > 2.0
    doubled = plan_retarget(walk.skeleton, hum, scale=2 * plan.scale).apply(walk, report=False).motion
    assert_allclose(doubled.fk().positions[:, plan.hips], 2 * moving, atol=1e-12)


def test_gltf_source_onto_itself_reproduces_its_world_transforms():
    """CesiumMan's own animation onto CesiumMan: every joint's world rotation and the hips' world position are the
    file's (its animation also slides a few joints by up to 4 mm, which retargeting does not transfer: the target
    keeps its proportions)."""
    src = load_retarget_source(CESIUM, fps=24)
    tgt = load_retarget_target(CESIUM)
    res = plan_retarget(src.skeleton, tgt.skeleton).apply(world_from_bone=src.world_from_bone,
                                                          frame_time=src.frame_time)
    got = forward_kinematics(tgt.skeleton, res.motion.rotations, res.motion.translations).local_from_bone
    H = float(np.ptp(bind_pose(tgt.skeleton).positions[:, 1]))
    assert np.abs(got[..., :3, :3] - src.world_from_bone[..., :3, :3]).max() < 1e-9
    hips = res.plan.hips
    assert np.abs(got[:, hips, :3, 3] - src.world_from_bone[:, hips, :3, 3]).max() < 1e-9 * H
    assert np.abs(got[..., :3, 3] - src.world_from_bone[..., :3, 3]).max() < 5e-3
    assert res.motion.n_frames == 49 and res.motion.frame_time == pytest.approx(1 / 24)


def test_bvh_and_clip_outputs_read_back(walk, tmp_path):
    r1 = retarget_file(WALK, "humanoid", tmp_path / "walk.bvh")
    back = read_bvh(tmp_path / "walk.bvh").motion
    ref = r1.result.motion.fk().positions
    # BVH has no hinges or lecture axes: the file holds the same world motion on a plain skeleton (its joints in
    # the file's depth-first order: the ponytail, appended last to the rig, comes right after the head there)
    order = [back.skeleton.index(n) for n in r1.result.motion.skeleton.names]
    assert np.abs(back.fk().positions[:, order] - ref).max() < 1e-5
    r2 = retarget_file(WALK, "humanoid", tmp_path / "walk.clip.json", fps=30)
    clip = load_clip(tmp_path / "walk.clip.json")
    m = motion_from_clip(clip, humanoid_skeleton(), fps=30)
    assert m.n_frames == r2.result.motion.n_frames == 87  # 2.858 s at 30 fps: 86 grid frames and the end key
    assert_allclose(m.fk().positions, r2.result.motion.fk().positions, atol=1e-9)


def test_postprocess_runs_before_the_file_is_written(tmp_path):
    from dataclasses import replace

    head = humanoid_skeleton().index("head")

    def nod(m):  # 0.3 rad about x on the head, every frame
        rot = m.rotations.copy()
        rot[:, head, 0] += 0.3
        return replace(m, rotations=rot)

    plain = retarget_file(WALK, "humanoid", tmp_path / "plain.clip.json", fps=30)
    post = retarget_file(WALK, "humanoid", tmp_path / "post.clip.json", fps=30, postprocess=nod)
    assert_allclose(post.result.motion.rotations[:, head, 0], plain.result.motion.rotations[:, head, 0] + 0.3,
                    atol=1e-12)
    m = motion_from_clip(load_clip(tmp_path / "post.clip.json"), humanoid_skeleton(), fps=30)
    assert_allclose(m.fk().positions, post.result.motion.fk().positions, atol=1e-9)  # the file has the nod
    with pytest.raises(InvalidInputError, match="postprocess must return a Motion of the same skeleton and frames"):
        retarget_file(WALK, "humanoid", tmp_path / "bad.bvh", postprocess=lambda m: m.take([0, 1]))
    assert not (tmp_path / "bad.bvh").exists()


def test_command_line_report(tmp_path, capsys):
    out = tmp_path / "walk.glb"
    code = main(["retarget", str(WALK), "--onto", "humanoid", "--out", str(out), "--report", "--in-place",
                 "--fps", "30"])
    assert code in (None, 0)
    text = capsys.readouterr().out
    assert "thigh_l      LeftUpLeg" in text and "confidence" in text
    assert "unmapped source bones (10, folded into mapped descendants): LeftToeBase" in text
    assert "bone directions: median" in text and "foot l (foot_l):" in text and "joint limits:" in text
    assert text.strip().splitlines()[-1].startswith(f"wrote {out} (clip 'cmu_02_01', 87 frames at 30 fps")
    assert out.exists()
