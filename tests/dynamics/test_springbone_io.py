"""Spring bones to keyframes (clip) and glTF: VRMC_springBone written validator-clean and read back."""

from __future__ import annotations

import importlib.util
import json
import struct
import warnings
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from animkit.animation.secondary import spring_clip
from animkit.dynamics import SpringBones, SpringChain, simulate_spring_bones
from animkit.errors import InputFileError, InvalidInputError
from animkit.io.gltf import GltfWarning, export_glb, export_motion_glb, load_scene
from animkit.rig import forward_kinematics
from animkit.rig.motion import Motion
from dynamics._rigs import HIT, body_pose, hair_rig, hair_springs

# the validator helpers live in tests/io/test_gltf_export.py (not importable by name under --import-mode=importlib)
_spec = importlib.util.spec_from_file_location(
    "_gltf_export_helpers_dyn", Path(__file__).resolve().parents[1] / "io" / "test_gltf_export.py")
assert _spec is not None and _spec.loader is not None
_helpers = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_helpers)
validate, problems = _helpers.validate, _helpers.problems


def _json(path) -> dict:
    data = path.read_bytes()
    (n,) = struct.unpack_from("<I", data, 12)
    return json.loads(data[20:20 + n])


def _motion(sk, fps=30, seconds=1.5):
    ts = np.arange(0.0, seconds + 1e-9, 1 / fps)
    p, tr = body_pose(ts)
    return Motion.from_arrays(sk, p, tr, frame_time=1 / fps, name="sway")


def test_spring_clip_keys_the_joint_rotations(tmp_path):
    sk = hair_rig()
    base = _motion(sk)
    res = simulate_spring_bones(hair_springs(sk), base)
    clip = spring_clip(res)
    assert clip.paths == tuple(f"bones/{b}/rotation" for b in ("h1", "h2", "h3", "h4"))
    got = clip.sample(res.times, backend="numpy")
    q = np.stack([got[f"bones/{b}/rotation"] for b in ("h1", "h2", "h3", "h4")], axis=1)
    dots = np.abs(np.sum(q * res.rotations, axis=-1))
    assert_allclose(dots, 1.0, atol=1e-12)
    # posed by the clip's quaternions, the chain's tips are the simulated tails
    full = np.concatenate([base.quaternions()[:, :2], q], axis=1)
    tips = forward_kinematics(sk, full, base.translations).tips[:, 2:]
    assert_allclose(tips, res.tails, atol=1e-9)
    # the clip format round-trips the bake
    from animkit.animation import load_clip, save_clip

    save_clip(clip, tmp_path / "springs.clip.json")
    again = load_clip(tmp_path / "springs.clip.json").sample(res.times, backend="numpy")
    for b in ("h1", "h4"):
        assert_allclose(np.abs(np.sum(again[f"bones/{b}/rotation"] * got[f"bones/{b}/rotation"], -1)), 1.0,
                        atol=1e-12)
    with pytest.raises(InvalidInputError, match="unbatched"):
        spring_clip(type(res)(res.springs, res.times, res.swing[None], res.rotations[None], res.tails[None], "x"))


def test_gltf_round_trip_of_the_extension_and_the_bake(tmp_path):
    sk = hair_rig()
    springs = hair_springs(sk)
    base = _motion(sk)
    res = simulate_spring_bones(springs, base)
    out = tmp_path / "springs.glb"
    export_motion_glb(out, res.motion(base), spring_bones=springs)
    doc = _json(out)
    assert "VRMC_springBone" in doc["extensionsUsed"]
    ext = doc["extensions"]["VRMC_springBone"]
    assert ext["specVersion"] == "1.0" and len(ext["springs"]) == 1
    joints = ext["springs"][0]["joints"]
    names = [doc["nodes"][j["node"]]["name"] for j in joints]
    assert names == ["h1", "h2", "h3", "h4", "h4_spring_tail"]
    assert joints[0]["stiffness"] == 1.0 and joints[0]["dragForce"] == 0.4 and joints[0]["hitRadius"] == HIT
    assert ext["colliders"][1]["shape"]["capsule"]["tail"] == [0.0, 0.45, 0.0]
    (report,) = validate(out)
    assert problems(report) == []
    infos = {m["code"] for m in report["issues"]["messages"]}
    assert infos <= {"UNSUPPORTED_EXTENSION", "NODE_EMPTY", "UNUSED_OBJECT"}
    # read back: same chains, colliders and parameters, and the same simulation
    scene = load_scene(out)
    back = scene.extras["spring_bones"]
    assert isinstance(back, SpringBones)
    assert back.bone_names == springs.bone_names
    for attr in ("stiffness", "gravity_power", "drag_force", "hit_radius", "gravity_dir", "tail_local",
                 "collider_offset", "collider_tail", "collider_radius", "collider_kind"):
        assert_allclose(getattr(back, attr), getattr(springs, attr), atol=1e-6, err_msg=attr)
    sk2 = scene.skeletons[0]
    w = forward_kinematics(sk2, np.zeros((1, sk2.n_bones, 3))).local_from_bone
    a = simulate_spring_bones(back, (np.zeros(1), w), np.arange(0, 1, 1 / 30))
    w1 = forward_kinematics(sk, np.zeros((1, 6, 3))).local_from_bone
    b = simulate_spring_bones(springs, (np.zeros(1), w1), np.arange(0, 1, 1 / 30))
    assert_allclose(a.tails, b.tails, atol=1e-6)
    # and the baked animation plays the simulated tails back (float32 keys)
    gdoc = scene.extras["document"]
    wm = gdoc.world_matrices(0, res.times)
    node = {nd.name: i for i, nd in enumerate(gdoc.nodes)}
    tips = wm[:, node["h4_spring_tail"], :3, 3]
    assert_allclose(tips, res.tails[:, 3], atol=2e-5)


def test_export_glb_with_a_rig_and_spring_bones(tmp_path):
    sk = hair_rig()
    springs = SpringBones(sk, [SpringChain(("h1", "h2", "h3"), tail="h4", center="head", gravity_power=0.5)])
    out = tmp_path / "rig.glb"
    export_glb(out, sk, spring_bones=springs)
    ext = _json(out)["extensions"]["VRMC_springBone"]
    nodes = _json(out)["nodes"]
    assert [nodes[j["node"]]["name"] for j in ext["springs"][0]["joints"]] == ["h1", "h2", "h3", "h4"]
    assert nodes[ext["springs"][0]["center"]]["name"] == "head"
    assert "colliders" not in ext and "colliderGroups" not in ext  # the schema wants none rather than []
    assert problems(validate(out)[0]) == []
    back = load_scene(out).extras["spring_bones"]
    assert back.chains[0].tail == "h4" and back.chains[0].center == "head"
    other = SpringBones(hair_rig(), [SpringChain(("h1",))])
    with pytest.raises(InvalidInputError, match="exported skeleton"):
        export_glb(tmp_path / "x.glb", sk.__class__.from_arrays(["a", "b"], [-1, 0]), spring_bones=other)


def _write_with_extension(tmp_path, ext) -> object:
    sk = hair_rig()
    out = tmp_path / "base.glb"
    export_glb(out, sk)
    data = out.read_bytes()
    (n,) = struct.unpack_from("<I", data, 12)
    doc = json.loads(data[20:20 + n])
    rest = data[20 + n:]
    doc["extensionsUsed"] = ["VRMC_springBone"]
    doc["extensions"] = {"VRMC_springBone": ext}
    j = json.dumps(doc).encode()
    j += b" " * (-len(j) % 4)
    body = struct.pack("<II", len(j), 0x4E4F534A) + j + rest
    bad = tmp_path / "bad.glb"
    bad.write_bytes(struct.pack("<III", 0x46546C67, 2, 12 + len(body)) + body)
    return bad


def test_malformed_extension_is_a_clear_file_error(tmp_path):
    ok_joint = [{"node": 2}, {"node": 3}]
    cases = [
        ({"specVersion": "1.0", "springs": [{"joints": [{"node": 99}, {"node": 3}]}]}, "/springs/0/joints/0/node"),
        ({"specVersion": "1.0", "springs": [{"joints": [{"node": 2, "dragForce": 3}, {"node": 3}]}]},
         "/springs/0/joints/0/dragForce"),
        ({"specVersion": "1.0", "colliders": [{"node": 1, "shape": {"cube": {}}}], "springs": [{"joints": ok_joint}]},
         "/colliders/0/shape"),
        ({"specVersion": "1.0", "springs": [{"joints": ok_joint, "colliderGroups": [4]}]},
         "/springs/0/colliderGroups/0"),
        ({"specVersion": "1.0", "springs": "many"}, "/springs"),
    ]
    for ext, ptr in cases:
        bad = _write_with_extension(tmp_path, ext)
        with pytest.raises(InputFileError) as info:
            load_scene(bad)
        assert info.value.pointer == "/extensions/VRMC_springBone" + ptr, ext
    # a chain animkit cannot represent is skipped with a warning, the file still loads
    bad = _write_with_extension(tmp_path, {"specVersion": "1.0", "springs": [{"joints": [{"node": 2}]}]})
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        scene = load_scene(bad)
    assert scene.extras["spring_bones"] is None
    assert any(issubclass(r.category, GltfWarning) and "fewer than 2 joints" in str(r.message) for r in rec)
