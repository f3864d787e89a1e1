"""The CMU walk onto characters with other proportions, names, rest poses and bone frames: the built-in humanoid
(a lecture rig in A-pose with hinge knees and elbows and joint limits), CesiumMan and RiggedFigure (glTF, Z-up
armatures, arms 27 degrees down, joints with arbitrary rest rotations, names without a convention).

Each output is validator-clean (0 errors, 0 warnings) and keeps the target's mesh and materials (and CesiumMan's
texture and its own animation); the written clip plays back what the retarget computed; mapped bone directions
follow the source's (medians measured over the walk; the figures asserted are the measured ones rounded up); the
planted feet stay above the floor (at most 1 cm below it).
"""

from __future__ import annotations

import importlib.util
import json
import struct
from pathlib import Path

import numpy as np
import pytest

from _helpers import DATA
from animkit.io.gltf import read_gltf
from animkit.io.retargeting import retarget_file
from animkit.rig import forward_kinematics

_spec = importlib.util.spec_from_file_location("_gltf_export_helpers",
                                               Path(__file__).parents[1] / "io" / "test_gltf_export.py")
assert _spec is not None and _spec.loader is not None
_helpers_mod = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_helpers_mod)
validate, problems = _helpers_mod.validate, _helpers_mod.problems

WALK = DATA / "bvh" / "cmu_02_01.bvh"
CESIUM = DATA / "gltf" / "CesiumMan" / "glTF-Binary" / "CesiumMan.glb"
FIGURE = DATA / "gltf" / "RiggedFigure" / "glTF-Binary" / "RiggedFigure.glb"

# target -> {bone: largest median direction angle (degrees) asserted}; measured medians in the comments
LIMBS = {
    "humanoid": {"thigh_l": 0.5, "thigh_r": 0.5, "shin_l": 0.5, "shin_r": 0.5,  # 0.0 (ball hip, hinge knee)
                 "foot_l": 1.0, "foot_r": 1.0,  # 0.2
                 "upper_arm_l": 1.5, "upper_arm_r": 0.5,  # 1.0 (it hits its limits), 0.0
                 "forearm_l": 1.5, "forearm_r": 0.5},  # 0.7, 0.0: hinge elbows with calibrated axes
    "cesium": {"leg_joint_L_1": 0.1, "leg_joint_R_1": 0.1, "leg_joint_L_2": 0.1, "leg_joint_R_2": 0.1,
               "leg_joint_L_3": 0.1, "Skeleton_arm_joint_L__4_": 0.1, "Skeleton_arm_joint_R": 0.1,
               "Skeleton_arm_joint_L__3_": 0.1, "Skeleton_arm_joint_R__2_": 0.1},  # all 0.0: ball joints
    "figure": {"leg_joint_L_1": 0.1, "leg_joint_R_1": 0.1, "leg_joint_L_2": 0.1, "leg_joint_R_2": 0.1,
               "arm_joint_L_1": 0.1, "arm_joint_R_1": 0.1, "arm_joint_L_2": 0.1, "arm_joint_R_2": 0.1},
}
TARGETS = {"humanoid": "humanoid", "cesium": CESIUM, "figure": FIGURE}


def glb_json(path: Path) -> dict:
    data = path.read_bytes()
    n = struct.unpack_from("<I", data, 12)[0]
    return json.loads(data[20:20 + n])


@pytest.fixture(scope="module", params=sorted(TARGETS))
def retargeted(request, tmp_path_factory):
    out = tmp_path_factory.mktemp("rt") / f"walk_on_{request.param}.glb"
    return request.param, retarget_file(WALK, TARGETS[request.param], out)


def test_output_is_validator_clean(retargeted):
    _, res = retargeted
    (report,) = validate(res.out)
    assert problems(report) == []


def test_output_keeps_the_targets_file(retargeted):
    name, res = retargeted
    out = glb_json(res.out)
    assert out["animations"][-1]["name"] == "cmu_02_01"
    if name == "humanoid":
        doc = read_gltf(res.out)
        (mesh,) = doc.meshes
        assert mesh.primitives[0].positions.shape[0] == res.target.character.n_vertices
        return
    src = glb_json(Path(TARGETS[name]))
    for key in ("materials", "textures", "samplers", "skins"):
        assert out.get(key) == src.get(key), key
    assert out["animations"][:-1] == src["animations"]  # the same channels, samplers and accessors
    a, b = read_gltf(Path(TARGETS[name])), read_gltf(res.out)
    for ma, mb in zip(a.meshes, b.meshes):
        for pa, pb in zip(ma.primitives, mb.primitives):
            assert np.array_equal(pa.positions, pb.positions) and np.array_equal(pa.triangles, pb.triangles)
            assert np.array_equal(pa.texcoords, pb.texcoords) if pa.texcoords is not None else True
    assert [m.get("material") for m in src["meshes"][0]["primitives"]] == \
        [m.get("material") for m in out["meshes"][0]["primitives"]]
    # the target's own animation still plays as before
    t = np.linspace(0, a.animations[0].duration, 7)
    assert np.abs(a.world_matrices(0, t) - b.world_matrices(0, t)[:, : len(a.nodes)]).max() < 1e-6
    if name == "cesium":  # the texture image, byte for byte
        img_a, img_b = src["images"][0], out["images"][0]
        va, vb = src["bufferViews"][img_a["bufferView"]], out["bufferViews"][img_b["bufferView"]]
        raw_a, raw_b = Path(TARGETS[name]).read_bytes(), res.out.read_bytes()
        bin_a = 20 + struct.unpack_from("<I", raw_a, 12)[0] + 8
        bin_b = 20 + struct.unpack_from("<I", raw_b, 12)[0] + 8
        ia = raw_a[bin_a + va.get("byteOffset", 0): bin_a + va.get("byteOffset", 0) + va["byteLength"]]
        ib = raw_b[bin_b + vb.get("byteOffset", 0): bin_b + vb.get("byteOffset", 0) + vb["byteLength"]]
        assert ia == ib and img_b["mimeType"] == "image/jpeg"


def test_written_clip_plays_the_retargeted_motion(retargeted):
    _, res = retargeted
    m = res.result.motion
    doc = read_gltf(res.out)
    frames = np.arange(0, m.n_frames, 5)
    fk = forward_kinematics(res.target.skeleton, m.rotations[frames], m.translations[frames]).local_from_bone
    if res.target.joint_nodes is not None:
        nodes = res.target.joint_nodes
    else:
        nodes = doc.skins[0].joints[: res.target.skeleton.n_bones]  # the bones; the leaves' tip joints follow
    world = doc.world_matrices(len(doc.animations) - 1, frames * m.frame_time)[:, nodes]
    scale = float(np.ptp(fk[..., :3, 3].reshape(-1, 3), axis=0).max())
    assert np.abs(world[..., :3, 3] - fk[..., :3, 3]).max() < 1e-5 * scale
    r = world[..., :3, :3] / np.linalg.norm(world[..., :3, :3], axis=-2, keepdims=True)
    assert np.abs(r - fk[..., :3, :3]).max() < 1e-5


def test_bone_directions_follow_the_source(retargeted):
    name, res = retargeted
    rep = res.result.report
    med = {b.target: b.median_angle_deg for b in rep.bones}
    for bone, limit in LIMBS[name].items():
        assert med[bone] <= limit, (bone, med[bone])
    assert len(res.result.mapping.pairs) == res.target.skeleton.n_bones - (2 if name == "humanoid" else 0) or \
        name == "humanoid"


def test_feet_stay_on_the_floor(retargeted):
    _, res = retargeted
    rep = res.result.report
    assert len(rep.feet) == 2
    for f in rep.feet:
        assert f.contact_frames > 50, f  # the walk plants each foot about half the time
        assert f.lowest_height >= -0.01, f  # metres
    # the contacts are animkit.cleanup's on the target's legs, and the lowest height is over them
    from animkit.cleanup import foot_contacts

    m = res.result.motion
    fc = foot_contacts(m, list(res.result.plan.feet))
    fk = m.fk()
    for i, f in enumerate(rep.feet):
        assert f.contact_frames == int(fc.contact[:, i].sum())
        leg = res.result.plan.feet[i]
        bones = [leg.ankle] + ([] if leg.toe is None else [leg.toe])
        assert [m.skeleton.names[b] for b in bones] == list(f.bones)
        low = np.minimum(fk.positions[:, bones, 1].min(1), fk.tips[:, bones, 1].min(1))
        assert f.lowest_height == pytest.approx(low[fc.contact[:, i]].min(), abs=1e-12)
    # the hips follow the source's hips scaled by the hip heights: metre-sized (the CMU file's unit is ~5.6 cm)
    plan = res.result.plan
    hips = res.result.motion.fk().positions[:, plan.hips]
    src = res.source.motion.fk().positions[:, plan.hips_source]
    np.testing.assert_allclose(hips, plan.scale * src, atol=1e-12)
    assert 0.03 < plan.scale < 0.06
