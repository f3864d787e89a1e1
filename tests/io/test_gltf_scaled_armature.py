"""A skin under a scaled armature (Mixamo's 0.01, a scaled helper node): the loaded Skeleton is in world units.

The file is built here byte by byte (JSON + BIN chunks, nothing of animkit's writer): a joint chain Hips -> Spine
-> (helper node, scale 2, not a joint) -> Head -> HeadTop_End in centimetres, under an ``Armature`` node rotated
+90 degrees about X and scaled 0.01 (metres), with an animation that moves the hips (translation) and bends the
spine (rotation).  Forward kinematics of the loaded skeleton, at rest and along the clip, must put every joint
where the file's own world matrices do.
"""

from __future__ import annotations

import importlib.util
import json
import struct
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.spatial.transform import Rotation

import animkit
from animkit.animation import sample_pose
from animkit.rig import bind_pose, forward_kinematics

_spec = importlib.util.spec_from_file_location("_gltf_export_helpers", Path(__file__).with_name("test_gltf_export.py"))
assert _spec is not None and _spec.loader is not None
_helpers_mod = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_helpers_mod)
validate, problems = _helpers_mod.validate, _helpers_mod.problems

# name, parent, translation (cm), rotation (x, y, z, w), scale
NODES = [
    ("Armature", -1, (0.0, 0.0, 0.0), tuple(Rotation.from_euler("x", 90, degrees=True).as_quat()), (0.01,) * 3),
    ("Hips", 0, (0.0, 2.0, -98.0), tuple(Rotation.from_euler("x", -90, degrees=True).as_quat()), (1.0,) * 3),
    ("Spine", 1, (0.0, 10.0, 1.0), tuple(Rotation.from_euler("z", 10, degrees=True).as_quat()), (1.0,) * 3),
    ("Helper", 2, (0.0, 12.0, 0.0), (0.0, 0.0, 0.0, 1.0), (2.0,) * 3),
    ("Head", 3, (0.0, 9.0, 2.0), tuple(Rotation.from_euler("y", 30, degrees=True).as_quat()), (1.0,) * 3),
    ("HeadTop_End", 4, (0.0, 10.0, 0.0), (0.0, 0.0, 0.0, 1.0), (1.0,) * 3),
]
JOINTS = [1, 2, 4, 5]
TIMES = np.array([0.0, 0.5, 1.0], dtype=np.float32)
HIPS_T = np.array([[0.0, 2.0, -98.0], [30.0, 2.0, -90.0], [60.0, 2.0, -98.0]], dtype=np.float32)  # cm
SPINE_R = Rotation.from_euler("z", np.array([[10], [40], [-20]]), degrees=True).as_quat().astype(np.float32)


def _world_rest() -> np.ndarray:
    """Rest world matrices (N, 4, 4) of the nodes, by scipy: W = W_parent T R S."""
    out = []
    for _name, parent, t, q, s in NODES:
        m = np.eye(4)
        m[:3, :3] = Rotation.from_quat(q).as_matrix() * np.asarray(s)
        m[:3, 3] = t
        out.append(m if parent < 0 else out[parent] @ m)
    return np.array(out)


def build(path: Path) -> Path:
    """Write the .glb: nodes, one skin (inverse bind matrices from the rest pose), one animation."""
    ibm = np.linalg.inv(_world_rest()[JOINTS]).astype(np.float32)
    blobs = [np.ascontiguousarray(np.swapaxes(ibm, -1, -2)).tobytes(), TIMES.tobytes(), HIPS_T.tobytes(),
             SPINE_R.tobytes()]
    views, offset, data = [], 0, b""
    for b in blobs:
        views.append({"buffer": 0, "byteOffset": offset, "byteLength": len(b)})
        data += b
        offset += len(b)
    accessors = [
        {"bufferView": 0, "componentType": 5126, "count": len(JOINTS), "type": "MAT4"},
        {"bufferView": 1, "componentType": 5126, "count": 3, "type": "SCALAR", "min": [0.0], "max": [1.0]},
        {"bufferView": 2, "componentType": 5126, "count": 3, "type": "VEC3"},
        {"bufferView": 3, "componentType": 5126, "count": 3, "type": "VEC4"},
    ]
    nodes = []
    for i, (name, _parent, t, q, s) in enumerate(NODES):
        nd = {"name": name, "translation": list(t), "rotation": [float(x) for x in q], "scale": list(s)}
        kids = [k for k, n in enumerate(NODES) if n[1] == i]
        if kids:
            nd["children"] = kids
        nodes.append(nd)
    doc = {
        "asset": {"version": "2.0", "generator": "tests/io/test_gltf_scaled_armature.py"},
        "scene": 0, "scenes": [{"nodes": [0]}], "nodes": nodes,
        "skins": [{"name": "rig", "joints": JOINTS, "skeleton": 1, "inverseBindMatrices": 0}],
        "animations": [{"name": "move", "samplers": [{"input": 1, "output": 2}, {"input": 1, "output": 3}],
                        "channels": [{"sampler": 0, "target": {"node": 1, "path": "translation"}},
                                     {"sampler": 1, "target": {"node": 2, "path": "rotation"}}]}],
        "buffers": [{"byteLength": len(data)}], "bufferViews": views, "accessors": accessors,
    }
    js = json.dumps(doc).encode()
    js += b" " * (-len(js) % 4)
    data += b"\0" * (-len(data) % 4)
    body = struct.pack("<II", len(js), 0x4E4F534A) + js + struct.pack("<II", len(data), 0x004E4942) + data
    path.write_bytes(struct.pack("<III", 0x46546C67, 2, 12 + len(body)) + body)
    return path


@pytest.fixture(scope="module")
def glb(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return build(tmp_path_factory.mktemp("scaled") / "scaled_armature.glb")


def test_the_file_is_valid(glb: Path) -> None:
    assert [p for p in problems(validate(glb)[0]) if p[0] != "UNUSED_OBJECT"] == []


def test_rest_pose_fk_puts_the_joints_at_the_files_world_positions(glb: Path) -> None:
    scene = animkit.load(glb)
    sk = scene.skeletons[0]
    assert sk.names == ("Hips", "Spine", "Head", "HeadTop_End")
    want = _world_rest()[JOINTS, :3, 3]  # metres: the Armature's 0.01 (and the helper's 2) applied
    assert_allclose(want[1] - want[0], [0.0, 0.10, 0.01 * 1.0], atol=1e-12)  # hips -> spine: 10 cm up, 1 cm back
    rest = bind_pose(sk).local_from_bind
    assert_allclose(rest[:, :3, 3], want, atol=1e-7)
    # every offset is a world-unit length: the spine is 10.05 cm from the hips, not 10.05 m
    assert_allclose(np.linalg.norm(sk.offsets[1]), np.hypot(10.0, 1.0) / 100, rtol=1e-7)
    # the head sits (0, 12, 0) + 2 x (0, 9, 2) cm from the spine in its frame (the helper's scale 2): 30.3 cm
    assert_allclose(np.linalg.norm(want[2] - want[1]), 0.01 * np.linalg.norm([0.0, 30.0, 4.0]), rtol=1e-7)
    assert_allclose(np.linalg.norm(sk.offsets[2]), np.linalg.norm(want[2] - want[1]), rtol=1e-7)
    # rotations: the file's with scale removed
    r = _world_rest()[JOINTS, :3, :3]
    assert_allclose(rest[:, :3, :3], r / np.linalg.norm(r, axis=-2, keepdims=True), atol=1e-7)


def test_the_clip_through_fk_follows_the_files_world_matrices(glb: Path) -> None:
    scene = animkit.load(glb)
    sk, clip, doc = scene.skeletons[0], scene.clips[0], scene.extras["document"]
    t = np.linspace(0.0, 1.0, 21)
    rot, trans = sample_pose(clip, sk, t)
    fk = forward_kinematics(sk, rot, trans).local_from_bone
    want = doc.world_matrices(0, t)[:, JOINTS]
    assert_allclose(fk[..., :3, 3], want[..., :3, 3], atol=1e-6)  # metres; the hips move 60 cm sideways
    assert np.ptp(want[:, 0, :3, 3], axis=0).max() == pytest.approx(0.6, abs=1e-6)
    r = want[..., :3, :3] / np.linalg.norm(want[..., :3, :3], axis=-2, keepdims=True)
    assert_allclose(fk[..., :3, :3], r, atol=1e-6)


def test_retarget_onto_itself_reproduces_the_files_animation(glb: Path, tmp_path: Path) -> None:
    """animkit retarget reads source and target through the same world-unit skeleton: the file's clip retargeted
    onto the file itself, appended as a second animation, moves every joint as the original does (metres)."""
    from animkit.io.gltf import read_gltf
    from animkit.io.retargeting import retarget_file

    out = tmp_path / "again.glb"
    res = retarget_file(glb, glb, out, fps=20, report=False)
    assert res.result.plan.scale == pytest.approx(1.0, rel=1e-9)
    doc = read_gltf(out)
    assert [a.name for a in doc.animations] == ["move", "move.001"]
    t = np.linspace(0.0, 1.0, 11)  # on the 20 fps grid: the retargeted keys, exact up to float32
    a = doc.world_matrices(0, t)[:, JOINTS, :3, 3]
    b = doc.world_matrices(1, t)[:, JOINTS, :3, 3]
    assert_allclose(b, a, atol=2e-7)  # 0.2 um on a 0.6 m move
    assert [p for p in problems(validate(out)[0]) if p[0] != "UNUSED_OBJECT"] == []
