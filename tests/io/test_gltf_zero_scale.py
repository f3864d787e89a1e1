"""Singular transforms are valid poses (issue #11): a skin joint under a node of scale 0 (tools hide parts that
way), a joint of scale 0, a scale keyed to 0, and a one-byte change to RiggedSimple.glb (a node matrix entry
1.0 -> 0.0) crashed ``info`` and ``convert`` with a raw ``numpy.linalg.LinAlgError``.  Every command now exits 0;
the values follow the spec's formulas (three.js computes the same: ``boneMatrix = matrixWorld * boneInverse``),
computed here independently with scipy from the file's keys.

Rules (docs/gltf.md, "Zero scale and other singular transforms"): nothing inverts a world matrix; a joint relative to its parent joint is the
product of the local matrices between them; its rotation is the polar rotation of that product, or, where zero
scales leave the product without one, the product of the nodes' own TRS rotations (a warning names the joint);
skinning collapses the vertices a zero-scaled joint weighs, as the formula does."""

from __future__ import annotations

import base64
import json
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.spatial.transform import Rotation, Slerp

from _helpers import DATA
from _helpers import run_cli_captured as run

SIMPLE_SKIN = DATA / "gltf" / "SimpleSkin" / "glTF-Embedded" / "SimpleSkin.gltf"
RIGGED_SIMPLE = DATA / "gltf" / "RiggedSimple" / "glTF-Binary" / "RiggedSimple.glb"
HIDER_T = np.array([1.0, 2.0, 3.0])
HIDER_Q = np.array([np.sqrt(0.5), 0.0, 0.0, np.sqrt(0.5)])  # 90 degrees about x


def simple_skin() -> dict[str, Any]:
    """SimpleSkin: node 0 the skinned mesh, node 1 the root joint (identity TRS), node 2 its child joint (at y = 1,
    its rotation keyed 0 -> 45 -> 90 -> ... degrees about z every 0.5 s); vertex weights go from joint 0 to 1."""
    return dict(json.loads(SIMPLE_SKIN.read_text()))


def hidden_by_parent(tmp: Path) -> Path:
    """The root joint under a new node "hider" of scale 0 (translated and turned 90 degrees about x)."""
    d = simple_skin()
    d["nodes"].append({"name": "hider", "scale": [0, 0, 0], "translation": HIDER_T.tolist(),
                       "rotation": HIDER_Q.tolist(), "children": [1]})
    d["scenes"][0]["nodes"] = [0, 3]
    (tmp / "hidden_by_parent.gltf").write_text(json.dumps(d))
    return tmp / "hidden_by_parent.gltf"


def zero_joint(tmp: Path) -> Path:
    """The root joint itself of scale 0."""
    d = simple_skin()
    d["nodes"][1]["scale"] = [0, 0, 0]
    (tmp / "zero_joint.gltf").write_text(json.dumps(d))
    return tmp / "zero_joint.gltf"


SCALE_KEYS = np.ones((12, 3), dtype=np.float32)
SCALE_KEYS[6:] = 0.0  # 1 until t = 2.5 s, then linearly to 0 at t = 3 s, 0 after


def scale_keyed_to_zero(tmp: Path, node: int = 2) -> Path:
    """A scale channel on ``node`` (sharing the rotation's 12 key times): SCALE_KEYS."""
    d = simple_skin()
    data = SCALE_KEYS.tobytes()
    d["buffers"].append({"byteLength": len(data),
                         "uri": "data:application/octet-stream;base64," + base64.b64encode(data).decode()})
    d["bufferViews"].append({"buffer": len(d["buffers"]) - 1, "byteLength": len(data)})
    d["accessors"].append({"bufferView": len(d["bufferViews"]) - 1, "componentType": 5126, "count": 12,
                           "type": "VEC3"})
    d["animations"][0]["samplers"].append({"input": 5, "output": len(d["accessors"]) - 1})
    d["animations"][0]["channels"].append({"sampler": 1, "target": {"node": node, "path": "scale"}})
    p = tmp / f"scale_keyed_to_zero_{node}.gltf"
    p.write_text(json.dumps(d))
    return p


def rigged_simple_mutation(tmp: Path) -> Path:
    """RiggedSimple.glb with one byte changed: the first entry of node "Bone"'s matrix, 1.0 -> 0.0 (its x axis
    scaled to 0; what fuzzing found)."""
    raw = bytearray(RIGGED_SIMPLE.read_bytes())
    at = raw.index(b'"matrix":[1.0', raw.index(b'"children":[4]')) + len(b'"matrix":[')
    raw[at] = ord("0")
    p = tmp / "RiggedSimple_mutated.glb"
    p.write_bytes(bytes(raw))
    assert sum(a != b for a, b in zip(raw, RIGGED_SIMPLE.read_bytes())) == 1
    return p


CASES = {
    "hidden_by_parent": hidden_by_parent,
    "zero_joint": zero_joint,
    "scale_keyed_to_zero": scale_keyed_to_zero,
    "root_scale_keyed_to_zero": lambda tmp: scale_keyed_to_zero(tmp, node=1),
    "rigged_simple_mutation": rigged_simple_mutation,
}


# ------------------------------------------------------------------------------------------ independent reference


def trs(t: Any, q: Any, s: Any) -> np.ndarray:
    m = np.zeros((*np.shape(q)[:-1], 4, 4))
    m[..., :3, :3] = Rotation.from_quat(np.reshape(q, (-1, 4))).as_matrix().reshape(*np.shape(q)[:-1], 3, 3) \
        * np.asarray(s)[..., None, :]
    m[..., :3, 3] = t
    m[..., 3, 3] = 1.0
    return m


def simple_skin_rotation(t: np.ndarray) -> Rotation:
    """Node 2's keyed rotation at times t (LINEAR = slerp), from the file's keys via scipy."""
    from animkit.io.gltf import read_gltf

    s = read_gltf(SIMPLE_SKIN).animations[0].samplers[0]
    return Slerp(s.input, Rotation.from_quat(s.output))(np.clip(t, s.input[0], s.input[-1]))


def skin_reference(world_joints: np.ndarray) -> np.ndarray:
    """Spec / three.js skinning of SimpleSkin's vertices, per vertex: sum_j w_j (World_j IBM_j) v."""
    from animkit.io.gltf import read_gltf

    doc = read_gltf(SIMPLE_SKIN)
    pr = doc.meshes[0].primitives[0]
    ibm = doc.skins[0].inverse_bind_matrices
    out = np.zeros((world_joints.shape[0], pr.positions.shape[0], 3))
    for v in range(pr.positions.shape[0]):
        for k in range(pr.joints.shape[1]):
            m = world_joints[:, pr.joints[v, k]] @ ibm[pr.joints[v, k]]
            out[:, v] += pr.weights[v, k] * (m[:, :3, :3] @ pr.positions[v] + m[:, :3, 3])
    return out


# ------------------------------------------------------------------------------------------ every command


@pytest.mark.parametrize("case", sorted(CASES))
def test_every_command_exits_0_without_traceback(case: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    src = CASES[case](tmp_path)
    frame = "160" if "keyed" in case else "0"  # a frame where the scale is 0
    commands = [
        ("info", str(src)),
        ("convert", str(src), str(tmp_path / "out.glb")),
        ("convert", str(src), str(tmp_path / "out.bvh")),
        ("bake", str(src), "--out", str(tmp_path / "out.npz")),
        ("render", str(src), "-o", str(tmp_path / "out.png"), "--backend", "numpy", "--size", "48x36",
         "--frames", frame),
    ]
    for cmd in commands:
        code, out, err = run(capsys, *cmd)
        assert code == 0, (cmd, err)
        assert "Traceback" not in out + err and "LinAlgError" not in out + err, (cmd, err)
    for name in ("out.glb", "out.bvh", "out.npz", "out.png"):
        assert (tmp_path / name).stat().st_size > 0
    code, out, err = run(capsys, "info", str(tmp_path / "out.glb"))  # the converted file reads back
    assert code == 0 and "1 skeleton(s)" in out, err
    z = np.load(tmp_path / "out.npz")
    assert all(np.isfinite(z[k]).all() for k in z.files if z[k].dtype.kind == "f")


# ------------------------------------------------------------------------------------------ values


def test_hidden_by_parent_skeleton_bake_and_bvh(tmp_path: Path) -> None:
    """Under the hider, both joints' world matrices have a zero linear part and its translation: every vertex
    collapses onto (1, 2, 3).  The skeleton keeps the hider's rotation (the TRS fallback, with a warning naming
    the joint) and translation, its child's offset is 0 (world units); the BVH root turns 90 degrees about x at every frame."""
    import animkit
    from animkit.io._gltf_convert import motion_from_document
    from animkit.io.gltf import bake, read_gltf

    src = hidden_by_parent(tmp_path)
    with pytest.warns(animkit.io.gltf.GltfWarning, match="'node_1'.*zero scale"):
        sk = animkit.load(src).skeleton
    # lengths are world units (main's scaled-armature rule): under the hider both joints sit at HIDER_T, so the
    # child's offset is 0 and forward kinematics of the rest pose puts the joints where the file does
    assert_allclose(sk.offsets, [HIDER_T, [0, 0, 0]], atol=1e-12)
    assert_allclose(np.abs(np.sum(np.asarray(sk.rest_rotations) * [HIDER_Q, [0, 0, 0, 1]], axis=-1)), 1, atol=1e-12)
    z = bake(src, fps=10)
    (key,) = [k for k in z if k.startswith("vertices_")]
    assert_allclose(z[key], np.broadcast_to(HIDER_T, z[key].shape), atol=1e-12)
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        motion = motion_from_document(read_gltf(src), fps=10)
    assert any("joint 'node_1': a zero scale" in str(w.message) for w in seen)
    rot = Rotation.from_euler("ZYX", np.asarray(motion.rotations)[..., ::-1].reshape(-1, 3)).as_quat().reshape(
        *motion.rotations.shape[:-1], 4)
    assert_allclose(np.abs(np.sum(rot[:, 0] * HIDER_Q, axis=-1)), 1, atol=1e-9)
    # the child keeps its own animated rotation (relative to a parent that is only hidden)
    t = np.arange(motion.n_frames) / 10
    want = simple_skin_rotation(t)
    got = Rotation.from_quat(rot[:, 1])
    assert np.degrees((got.inv() * want).magnitude()).max() < 1e-6


def test_scale_keyed_to_zero_bake_matches_the_spec_formula(tmp_path: Path) -> None:
    """Joint 2's world = T(0, 1, 0) R(t) S(t), S from SCALE_KEYS: after t = 3 s the vertices it weighs fully
    collapse onto its origin (0, 1, 0); mixed ones blend (spec and three.js formula, computed here)."""
    from animkit.io.gltf import bake

    z = bake(scale_keyed_to_zero(tmp_path), fps=10)
    t = z["times"]
    s = np.array([np.interp(t, np.arange(12) * 0.5, SCALE_KEYS[:, c]) for c in range(3)]).T
    world = np.zeros((t.size, 2, 4, 4))
    world[:, 0] = np.eye(4)
    world[:, 1] = trs([0, 1, 0], simple_skin_rotation(t).as_quat(), s)
    (key,) = [k for k in z if k.startswith("vertices_")]
    assert_allclose(z[key], skin_reference(world), atol=1e-6)
    late = t >= 3.0
    assert late.sum() > 10
    assert_allclose(z[key][late][:, 8:], np.broadcast_to([0.0, 1.0, 0.0], (late.sum(), 2, 3)), atol=1e-6)


@pytest.mark.parametrize("node", [1, 2])
def test_scale_keyed_to_zero_bvh_keeps_the_keyed_rotation(tmp_path: Path, node: int) -> None:
    """Where the scale is 0 the matrix holds no rotation: the joint's own keyed rotation is used (a warning
    counts the frames); elsewhere the polar rotation, equal to it.  Node 2's BVH rotation is the file's slerp at
    every frame; the root's (identity TRS) is the identity."""
    from animkit.io._gltf_convert import motion_from_document
    from animkit.io.gltf import GltfWarning, read_gltf

    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        motion = motion_from_document(read_gltf(scale_keyed_to_zero(tmp_path, node)), fps=10)
    zero_frames = [w for w in seen if issubclass(w.category, GltfWarning) and "a zero scale" in str(w.message)]
    assert len(zero_frames) == 1 and f"'node_{node}'" in str(zero_frames[0].message)
    assert " 26 of 56 frames" in str(zero_frames[0].message)  # t = 3.0 .. 5.5 s at 10 fps
    t = np.arange(motion.n_frames) / 10
    r = Rotation.from_euler("ZYX", np.asarray(motion.rotations)[:, :, ::-1].reshape(-1, 3)).as_quat().reshape(
        t.size, 2, 4)
    assert_allclose(np.abs(r[:, 0, 3]), 1.0, atol=1e-9)
    assert np.degrees((Rotation.from_quat(r[:, 1]).inv() * simple_skin_rotation(t)).magnitude()).max() < 1e-6


def test_zero_joint_bvh_and_skeleton(tmp_path: Path) -> None:
    import animkit

    with pytest.warns(animkit.io.gltf.GltfWarning, match="'node_1'"):
        sk = animkit.load(zero_joint(tmp_path)).skeleton
    assert_allclose(sk.offsets, [[0, 0, 0], [0, 0, 0]], atol=1e-12)  # world units: both joints at the origin
    assert_allclose(np.abs(np.asarray(sk.rest_rotations)[:, 3]), 1.0, atol=1e-12)


def test_rigged_simple_mutation_keeps_the_rotations(tmp_path: Path) -> None:
    """One axis scaled to 0 leaves the rotation determined (rank 2): the skeleton and the BVH equal those of the
    unchanged file (which differs only by that scale); the bake follows the spec with Bone's x axis collapsed:
    World'_Bone = World_Bone D, World'_Bone.001 = World_Bone D World_Bone^-1 World_Bone.001 (D = diag(0, 1, 1)),
    from the unchanged file's bake."""
    import animkit
    from animkit.io._gltf_convert import motion_from_document
    from animkit.io.gltf import bake, read_gltf

    mut = rigged_simple_mutation(tmp_path)
    a, b = animkit.load(RIGGED_SIMPLE).skeleton, animkit.load(mut).skeleton
    # world units: the collapsed x axis zeroes the x of Bone.001's offset (1.2e-11 in the unchanged file)
    assert_allclose(a.offsets, b.offsets, atol=1e-10)
    assert_allclose(np.abs(np.sum(np.asarray(a.rest_rotations) * np.asarray(b.rest_rotations), -1)), 1, atol=1e-12)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ma = motion_from_document(read_gltf(RIGGED_SIMPLE), fps=30)
        mb = motion_from_document(read_gltf(mut), fps=30)
    assert_allclose(mb.rotations, ma.rotations, atol=1e-9)
    za, zb = bake(RIGGED_SIMPLE, fps=30), bake(mut, fps=30)
    doc = read_gltf(mut)
    names = list(za["node_names"])
    bone, child = names.index("Bone"), names.index("Bone.001")
    d = np.diag([0.0, 1.0, 1.0, 1.0])
    wa = za["node_world"]
    world = np.stack([wa[:, bone] @ d, wa[:, bone] @ d @ np.linalg.inv(wa[:, bone]) @ wa[:, child]], axis=1)
    assert_allclose(zb["node_world"][:, [bone, child]], world, atol=1e-9)
    (key,) = [k for k in zb if k.startswith("vertices_")]
    pr = doc.meshes[0].primitives[0]
    ibm = doc.skins[0].inverse_bind_matrices
    mats = world[:, pr.joints] @ ibm[pr.joints]  # (T, V, K, 4, 4): the skin's joints are [Bone, Bone.001]
    want = np.einsum("vk,tvkij,vj->tvi", pr.weights, mats[..., :3, :3], pr.positions) + np.einsum(
        "vk,tvki->tvi", pr.weights, mats[..., :3, 3])
    assert_allclose(zb[key], want, atol=1e-6)


def test_converted_glb_bakes_like_its_source(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """glTF -> glb keeps the zero scales: the written file deforms exactly as its source."""
    from animkit.io.gltf import bake

    for make in (hidden_by_parent, scale_keyed_to_zero):
        src = make(tmp_path)
        out = tmp_path / (src.stem + ".glb")
        assert run(capsys, "convert", str(src), str(out))[0] == 0
        za, zb = bake(src, fps=10), bake(out, fps=10)
        va = [za[k] for k in sorted(za) if k.startswith("vertices_")]
        vb = [zb[k] for k in sorted(zb) if k.startswith("vertices_")]
        assert len(va) == len(vb) == 1
        assert_allclose(vb[0], va[0], atol=1e-6)


def test_node_matrix_with_one_zero_scale_decomposes_exactly(tmp_path: Path) -> None:
    """A node matrix R diag(0, 2, 3): scale (0, 2, 3) and the rotation R (the polar rotation; rank 2), where
    the old decomposition gave the identity."""
    from animkit.io.gltf import read_gltf

    r = Rotation.from_euler("xyz", [0.3, -0.7, 1.1])
    m = np.eye(4)
    m[:3, :3] = r.as_matrix() * [0.0, 2.0, 3.0]
    m[:3, 3] = [4, 5, 6]
    d = {"asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}],
         "nodes": [{"name": "m", "matrix": m.T.reshape(-1).tolist()}]}
    (tmp_path / "m.gltf").write_text(json.dumps(d))
    nd = read_gltf(tmp_path / "m.gltf").nodes[0]
    assert_allclose(nd.scale, [0, 2, 3], atol=1e-12)
    assert_allclose(nd.translation, [4, 5, 6])
    assert abs(abs(float(np.dot(nd.rotation, r.as_quat()))) - 1) < 1e-12


def test_ancestor_products_equal_the_inverse_where_it_exists() -> None:
    """On Fox (invertible everywhere) the product of locals below an ancestor is solve(world[a], world[n])."""
    from animkit.io._gltf_anim import ancestor_from_node, local_matrices, world_from_local
    from animkit.io.gltf import read_gltf

    doc = read_gltf(DATA / "gltf" / "Fox" / "glTF-Binary" / "Fox.glb")
    local = local_matrices(doc, 0, np.array([0.0, 0.37, 1.2]))
    world = world_from_local(doc, local)
    nodes = [int(j) for j in doc.skins[0].joints]
    anc = [int(doc.parents[n]) for n in nodes]
    anc = [int(doc.parents[a]) if a >= 0 and doc.parents[a] >= 0 else a for a in anc]  # two levels up where there
    got = ancestor_from_node(doc, local, nodes, anc)
    for k, (n, a) in enumerate(zip(nodes, anc)):
        want = world[:, n] if a < 0 else np.linalg.solve(world[:, a], world[:, n])
        assert_allclose(got[:, k], want, atol=1e-9)


FOX = DATA / "gltf" / "Fox" / "glTF-Binary" / "Fox.glb"
WALK = DATA / "bvh" / "cmu_02_01.bvh"


def fox_with_zero_scale(tmp: Path, node_name: str) -> Path:
    """Fox.glb with one joint node scaled to 0 (its JSON chunk rewritten; the BIN chunk as it was)."""
    import struct

    raw = FOX.read_bytes()
    n = struct.unpack("<I", raw[12:16])[0]
    d = json.loads(raw[20:20 + n])
    names = [nd.get("name") for nd in d["nodes"]]
    d["nodes"][names.index(node_name)]["scale"] = [0, 0, 0]
    js = json.dumps(d).encode()
    js += b" " * (-len(js) % 4)
    rest = raw[20 + n:]
    p = tmp / f"fox_{node_name}.glb"
    p.write_bytes(b"glTF" + struct.pack("<II", 2, 20 + len(js) + len(rest)) + struct.pack("<I", len(js)) + b"JSON"
                  + js + rest)
    return p


@pytest.mark.parametrize("hidden", ["b_Neck_04", "b_Tail02_013"])
def test_fox_with_a_hidden_joint_through_every_command(hidden: str, tmp_path: Path,
                                                       capsys: pytest.CaptureFixture[str]) -> None:
    """``info``, ``convert`` (glb, BVH), ``bake``, ``clean``, ``reduce`` and ``retarget --onto`` on Fox with a
    joint scaled to 0 (each raised LinAlgError).  The retargeted clip of every bone outside the hidden subtree is
    the one the unchanged Fox gets; the hidden ones get no translation track (they keep their rest offsets)."""
    from animkit.io.gltf import read_gltf

    src = fox_with_zero_scale(tmp_path, hidden)
    for cmd in (["info", str(src)], ["convert", str(src), str(tmp_path / "o.glb")],
                ["convert", str(src), str(tmp_path / "o.bvh")], ["bake", str(src), "--out", str(tmp_path / "o.npz")],
                ["clean", str(src), "--out", str(tmp_path / "c.glb")],
                ["reduce", str(src), "--out", str(tmp_path / "r.glb"), "--tolerance", "0.01"],
                ["retarget", str(WALK), "--onto", str(src), "--out", str(tmp_path / "hidden.glb")],
                ["retarget", str(WALK), "--onto", str(FOX), "--out", str(tmp_path / "plain.glb")]):
        code, _, err = run(capsys, *cmd)
        assert code == 0 and "Traceback" not in err, (cmd, err)
    a, b = read_gltf(tmp_path / "plain.glb"), read_gltf(tmp_path / "hidden.glb")
    below = set()  # the hidden node and its descendants
    for i, nd in enumerate(b.nodes):
        p = i
        while p >= 0 and b.nodes[p].name != hidden:
            p = int(b.parents[p])
        if p >= 0:
            below.add(nd.name)

    def tracks(doc: Any) -> dict[tuple[str, str], np.ndarray]:
        an = doc.animations[-1]
        return {(doc.nodes[c.node].name, c.path): an.samplers[c.sampler].output for c in an.channels}

    ta, tb = tracks(a), tracks(b)
    assert {k for k in tb if k[0] in below and k[1] == "translation"} == set()
    for key, va in ta.items():
        if key[0] in below:
            continue
        vb = tb[key]
        if key[1] == "rotation":
            assert_allclose(np.abs(np.sum(va * vb, axis=-1)), 1.0, atol=1e-6)
        else:
            assert_allclose(vb, va, atol=1e-6)


@pytest.mark.parametrize("case", ["hidden_by_parent", "zero_joint"])
def test_retarget_from_and_onto_a_skin_collapsed_at_rest(case: str, tmp_path: Path,
                                                         capsys: pytest.CaptureFixture[str]) -> None:
    """A skin whose rest pose is collapsed by a zero scale has no hip height: retargeting from it raised
    ZeroDivisionError in ``plan_retarget``; now the same animkit error as any motion whose scale cannot be
    measured (give ``--root-scale``), and with it both directions write finite files."""
    from animkit.io.bvh import read_bvh
    from animkit.io.gltf import read_gltf

    src = CASES[case](tmp_path)
    (tmp_path / "from.json").write_text(json.dumps({"hips": "node_1", "spine": "node_2"}))
    (tmp_path / "onto.json").write_text(json.dumps({"node_1": "Hips", "node_2": "LowerBack"}))
    args = ["retarget", str(src), "--onto", "humanoid", "--map", str(tmp_path / "from.json")]
    code, _, err = run(capsys, *args, "--out", str(tmp_path / "a.bvh"))
    assert code == 1 and "animkit: error: cannot scale the root motion" in err and "--root-scale" in err, err
    assert "Traceback" not in err
    code, _, err = run(capsys, *args, "--out", str(tmp_path / "a.bvh"), "--root-scale", "1")
    assert code == 0, err
    m = read_bvh(tmp_path / "a.bvh").motion
    assert m.n_frames == 166 and np.isfinite(np.asarray(m.rotations)).all()
    code, _, err = run(capsys, "retarget", str(WALK), "--onto", str(src), "--map", str(tmp_path / "onto.json"),
                       "--out", str(tmp_path / "b.glb"), "--root-scale", "0.05")
    assert code == 0, err
    an = read_gltf(tmp_path / "b.glb").animations[-1]
    assert an.channels and all(np.isfinite(s.output).all() for s in an.samplers)
