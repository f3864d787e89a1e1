"""``animkit retarget --scale F / --to-meters / --up z``: the output's units and the source's up axis.

The options are ``animkit convert``'s (:mod:`animkit.io.units`): ``--scale`` / ``--to-meters`` multiply every length
of the output (the target's units otherwise), ``--up z`` reads a Z-up source (its rest pose turned with it).
Values are checked on the real CMU walk: onto its own skeleton (where the retarget is exact) the output in metres is
the file's forward kinematics times CMU's own factor, (1 / 0.45) * 2.54 / 100 = 0.0564444 m per unit.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.spatial.transform import Rotation

from _helpers import DATA, assert_gltf_clean, run_cli
from animkit import load
from animkit.animation import sample_pose
from animkit.errors import InvalidInputError
from animkit.io.bvh import read_bvh, write_bvh
from animkit.io.gltf import read_gltf
from animkit.io.retargeting import retarget_file
from animkit.rig import forward_kinematics, joint_angles_from_local, parent_from_bone_transforms
from animkit.rig.motion import Motion

WALK = DATA / "bvh" / "cmu_02_01.bvh"
CMU_M = (1.0 / 0.45) * 2.54 / 100.0  # CMU's mocap FAQ: one unit is 1/0.45 inch


def positions(motion: Motion) -> np.ndarray:
    return forward_kinematics(motion.skeleton, motion.rotations, motion.translations).positions


@pytest.fixture(scope="module")
def walk() -> Motion:
    return read_bvh(WALK).motion


def test_to_meters_onto_the_cmu_skeleton_is_the_file_times_cmus_factor(walk, tmp_path):
    out = tmp_path / "walk_m.bvh"
    assert run_cli("retarget", WALK, "--onto", WALK, "--out", out, "--to-meters") == 0
    got = read_bvh(out).motion
    raw = positions(walk)
    assert CMU_M == pytest.approx(0.0564444, abs=1e-7)
    # the hips: 16.7048 units above the file's origin on frame 0 (its first MOTION row), 0.94289 m (docs/retarget.md)
    hip_raw = raw[0, 0, 1]
    assert hip_raw == pytest.approx(16.7048, abs=1e-9)
    assert positions(got)[0, 0, 1] == pytest.approx(hip_raw * CMU_M, rel=1e-6)
    assert positions(got)[0, 0, 1] == pytest.approx(0.9428932, abs=2e-6)  # 16.7048 x 0.05644444
    # every joint of every frame (BVH text keeps 6 decimals of the metre-sized values)
    assert_allclose(positions(got), raw * CMU_M, atol=2e-6)
    assert_allclose(got.skeleton.offsets, walk.skeleton.offsets * CMU_M, atol=1e-6)


def test_scale_multiplies_every_output_length_bvh_json_and_glb(tmp_path):
    plain = retarget_file(WALK, "humanoid", tmp_path / "plain.bvh", report=False)
    half = retarget_file(WALK, "humanoid", tmp_path / "half.bvh", scale=0.5, report=False)
    assert half.length_scale == 0.5 and plain.length_scale == 1.0
    assert_allclose(positions(half.result.motion), positions(plain.result.motion) * 0.5, atol=1e-12)
    assert_allclose(positions(read_bvh(tmp_path / "half.bvh").motion),
                    positions(read_bvh(tmp_path / "plain.bvh").motion) * 0.5, atol=2e-6)
    # the same motion on the same root scale: only lengths changed
    assert half.result.plan.scale == plain.result.plan.scale
    # a .glb: the skinned humanoid's mesh, bind matrices and keys all scaled (the file's own world matrices)
    g1 = retarget_file(WALK, "humanoid", tmp_path / "plain.glb", report=False, fps=30)
    g2 = retarget_file(WALK, "humanoid", tmp_path / "half.glb", scale=0.5, report=False, fps=30)
    d1, d2 = read_gltf(g1.out), read_gltf(g2.out)
    assert_allclose(d2.meshes[0].primitives[0].positions, d1.meshes[0].primitives[0].positions * 0.5, atol=1e-6)
    t = np.linspace(0.0, d1.animations[0].duration, 7)
    w1, w2 = d1.world_matrices(0, t), d2.world_matrices(0, t)
    assert_allclose(w2[..., :3, 3], w1[..., :3, 3] * 0.5, atol=1e-6)
    # and animkit reads it back at half size: the loaded clip through forward kinematics
    sc = load(g2.out)
    rot, tr = sample_pose(sc.clips[0], sc.skeletons[0], t)
    fk = forward_kinematics(sc.skeletons[0], rot, tr).positions
    nodes = d2.skins[0].joints[sc.extras["skeleton_joint_order"][0]]
    assert_allclose(fk, w2[:, nodes][..., :3, 3], atol=1e-5)
    assert_gltf_clean(g2.out)


def test_to_meters_keeps_metre_targets_and_scales_a_glb_target(tmp_path):
    # the humanoid and glTF characters are metres already: --to-meters changes nothing
    a = retarget_file(WALK, "humanoid", tmp_path / "a.clip.json", report=False, fps=30)
    b = retarget_file(WALK, "humanoid", tmp_path / "b.clip.json", to_meters=True, report=False, fps=30)
    assert b.length_scale == 1.0
    assert_allclose(b.result.motion.rotations, a.result.motion.rotations)
    cesium = DATA / "gltf" / "CesiumMan" / "glTF-Binary" / "CesiumMan.glb"
    c = retarget_file(WALK, cesium, tmp_path / "c.glb", to_meters=True, report=False, fps=30)
    assert c.length_scale == 1.0
    d = retarget_file(WALK, cesium, tmp_path / "d.glb", scale=2.0, report=False, fps=30)
    dc, dd = read_gltf(c.out), read_gltf(d.out)
    k = len(dc.animations) - 1  # the retargeted clip, appended after CesiumMan's own
    t = np.linspace(0.0, dc.animations[k].duration, 5)
    assert_allclose(dd.world_matrices(k, t)[..., :3, 3], dc.world_matrices(k, t)[..., :3, 3] * 2.0, atol=1e-5)
    assert_gltf_clean(d.out)


def _z_up_copy(motion: Motion) -> Motion:
    """The motion as a Z-up file holds it (by hand, not by animkit.rig.units): every offset and End Site turned
    by Q = +90 degrees about X (Y-up -> Z-up), every joint's local rotation R -> Q R Q^T, the root path Q t."""
    q = Rotation.from_euler("x", 90, degrees=True).as_matrix()
    sk = motion.skeleton
    zsk = dataclasses.replace(sk, offsets=sk.offsets @ q.T, extents=sk.extents @ q.T)
    local = parent_from_bone_transforms(sk, motion.rotations, motion.translations)[..., :3, :3]
    rows = joint_angles_from_local(zsk, q @ local @ q.T)
    tr = motion.translations @ q.T
    return Motion.from_arrays(zsk, rows, tr, frame_time=motion.frame_time, name=motion.name)


def test_up_z_reads_a_z_up_source_like_the_y_up_one(walk, tmp_path):
    zup = _z_up_copy(walk)
    q = Rotation.from_euler("x", 90, degrees=True).as_matrix()
    assert_allclose(positions(zup), positions(walk) @ q.T, atol=1e-9)  # the copy is the walk, Z-up
    path = tmp_path / "walk_zup.bvh"
    write_bvh(path, zup)
    y = retarget_file(WALK, "humanoid", tmp_path / "y.clip.json", report=False)
    z = retarget_file(path, "humanoid", tmp_path / "z.clip.json", up="z", report=False)
    py, pz = positions(y.result.motion), positions(z.result.motion)
    assert z.result.plan.scale == pytest.approx(y.result.plan.scale, rel=1e-6)
    assert_allclose(pz, py, atol=1e-5)  # metres (the Z-up file is BVH text: 6 decimals)
    # read as Y-up, the same file retargets lying on its back: the option matters
    wrong = retarget_file(path, "humanoid", tmp_path / "w.clip.json", report=False)
    assert np.abs(positions(wrong.result.motion) - py).max() > 0.3


def test_bad_units_options_are_clear_errors(tmp_path, capsys):
    with pytest.raises(InvalidInputError, match="scale"):
        retarget_file(WALK, "humanoid", tmp_path / "x.bvh", scale=-1.0)
    with pytest.raises(InvalidInputError, match="either --scale or --to-meters"):
        retarget_file(WALK, "humanoid", tmp_path / "x.bvh", scale=2.0, to_meters=True)
    with pytest.raises(InvalidInputError, match="up axis"):
        retarget_file(WALK, "humanoid", tmp_path / "x.bvh", up="x")
    assert not (tmp_path / "x.bvh").exists()
    assert run_cli("retarget", WALK, "--onto", "humanoid", "--out", tmp_path / "x.bvh", "--scale", "0") == 1
    assert "animkit: error:" in capsys.readouterr().err
