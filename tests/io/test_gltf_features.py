"""Reader features on small synthetic files: sparse accessors, two JOINTS/WEIGHTS sets, strided views, strips,
matrix nodes, morph-then-skin order, the skinned-mesh-node rule; plus the `animkit bake` CLI on glTF."""

from __future__ import annotations

import importlib.util
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from _helpers import DATA
from animkit.io.gltf import bake, read_gltf, save_glb


def _load(name: str) -> Any:
    spec = importlib.util.spec_from_file_location(f"_h_{name}", Path(__file__).with_name(f"{name}.py"))
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


_bad = _load("test_gltf_bad_input")
_exp = _load("test_gltf_export")
glb, triangle_doc = _bad.glb, _bad.triangle_doc


class Blob:
    """Builds one buffer with views/accessors for a hand-made document."""

    def __init__(self, doc: dict[str, Any]) -> None:
        self.doc = doc
        self.data = bytearray()
        doc.setdefault("bufferViews", [])
        doc.setdefault("accessors", [])

    def add(self, arr: np.ndarray, atype: str, ctype: int = 5126, stride: int | None = None, **extra: Any) -> int:
        self.data += b"\0" * (-len(self.data) % 4)
        raw = np.ascontiguousarray(arr).tobytes()
        view: dict[str, Any] = {"buffer": 0, "byteOffset": len(self.data), "byteLength": len(raw)}
        if stride:
            view["byteStride"] = stride
        self.data += raw
        self.doc["bufferViews"].append(view)
        acc = {"bufferView": len(self.doc["bufferViews"]) - 1, "componentType": ctype,
               "count": int(extra.pop("count", arr.shape[0])), "type": atype, **extra}
        self.doc["accessors"].append(acc)
        return len(self.doc["accessors"]) - 1

    def finish(self) -> bytes:
        self.doc["buffers"] = [{"byteLength": len(self.data)}]
        return glb(self.doc, bytes(self.data))


def base_doc() -> dict[str, Any]:
    return {"asset": {"version": "2.0"}, "scenes": [{"nodes": [0]}], "scene": 0,
            "nodes": [{"mesh": 0}], "meshes": [{"primitives": [{"attributes": {}}]}]}


def test_sparse_accessor_with_and_without_view() -> None:
    doc = base_doc()
    b = Blob(doc)
    pos = np.zeros((5, 3), dtype="<f4")
    ip = b.add(pos, "VEC3")
    idx = np.array([1, 3], dtype="<u2")
    val = np.array([[1, 2, 3], [4, 5, 6]], dtype="<f4")
    b.add(idx, "SCALAR", 5123)
    b.add(val, "VEC3")
    doc["accessors"][ip]["sparse"] = {"count": 2, "indices": {"bufferView": 1, "componentType": 5123},
                                      "values": {"bufferView": 2}}
    # a second, view-less sparse accessor used as a morph target
    doc["accessors"].append({"componentType": 5126, "count": 5, "type": "VEC3",
                             "sparse": {"count": 2, "indices": {"bufferView": 1, "componentType": 5123},
                                        "values": {"bufferView": 2}}})
    doc["meshes"][0]["primitives"][0] = {"attributes": {"POSITION": ip}, "targets": [{"POSITION": 3}]}
    d = read_gltf(b.finish())
    pr = d.meshes[0].primitives[0]
    assert_array_equal(pr.positions, [[0, 0, 0], [1, 2, 3], [0, 0, 0], [4, 5, 6], [0, 0, 0]])
    assert_array_equal(pr.morph_positions[0], pr.positions)
    # sparse indices out of order are refused
    doc2 = base_doc()
    b2 = Blob(doc2)
    ip = b2.add(pos, "VEC3")
    b2.add(np.array([3, 1], dtype="<u2"), "SCALAR", 5123)
    b2.add(val, "VEC3")
    doc2["accessors"][ip]["sparse"] = {"count": 2, "indices": {"bufferView": 1, "componentType": 5123},
                                       "values": {"bufferView": 2}}
    doc2["meshes"][0]["primitives"][0] = {"attributes": {"POSITION": ip}}
    with pytest.raises(Exception, match="increase strictly"):
        read_gltf(b2.finish())


def test_interleaved_strided_view_and_strip() -> None:
    doc = base_doc()
    b = Blob(doc)
    # positions and normals interleaved: 24-byte stride
    inter = np.zeros((4, 6), dtype="<f4")
    inter[:, :3] = [[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]]
    inter[:, 5] = 1
    ip = b.add(inter, "VEC3", stride=24, count=4)
    doc["accessors"].append({"bufferView": 0, "byteOffset": 12, "componentType": 5126, "count": 4, "type": "VEC3"})
    doc["meshes"][0]["primitives"][0] = {"attributes": {"POSITION": ip, "NORMAL": 1}, "mode": 5}
    d = read_gltf(b.finish())
    pr = d.meshes[0].primitives[0]
    assert_array_equal(pr.positions[3], [1, 1, 0])
    assert_array_equal(pr.normals, np.tile([0, 0, 1], (4, 1)))
    # strip 0 1 2 3 -> the spec's {p_i, p_(i+1+i%2), p_(i+2-i%2)}: (0 1 2), (1 3 2)
    assert_array_equal(pr.triangles, [[0, 1, 2], [1, 3, 2]])


def skinned_doc(n_sets: int = 2) -> tuple[dict[str, Any], Blob]:
    """One vertex row per joint count: 8 influences over two sets, 3 joints in a chain."""
    doc = base_doc()
    b = Blob(doc)
    pos = np.array([[0, 0, 0], [0, 1, 0], [0, 2, 0]], dtype="<f4")
    ip = b.add(pos, "VEC3", min=[0, 0, 0], max=[0, 2, 0])
    j0 = np.array([[0, 1, 2, 0], [1, 0, 0, 0], [2, 1, 0, 0]], dtype="<u1")
    w0 = np.array([[0.25, 0.25, 0.25, 0], [0.5, 0, 0, 0], [1, 0, 0, 0]], dtype="<f4")
    j1 = np.array([[0, 0, 0, 0], [2, 0, 0, 0], [0, 0, 0, 0]], dtype="<u1")
    w1 = np.array([[0, 0, 0, 0], [0.5, 0, 0, 0], [0, 0, 0, 0]], dtype="<f4")
    w0[0, 3] = 0.25
    j0[0, 3] = 0  # joint 0 repeated in slot 3: the reader warns (glTF: MUST NOT) and adds the weights up
    if n_sets == 1:
        w0[1, 0] = 1.0
    attrs = {"POSITION": ip, "JOINTS_0": b.add(j0, "VEC4", 5121), "WEIGHTS_0": b.add(w0, "VEC4")}
    if n_sets == 2:
        attrs |= {"JOINTS_1": b.add(j1, "VEC4", 5121), "WEIGHTS_1": b.add(w1, "VEC4")}
    ibm = np.stack([np.linalg.inv(np.array([[1, 0, 0, 0], [0, 1, 0, y], [0, 0, 1, 0], [0, 0, 0, 1.0]]))
                    for y in (0, 1, 2)]).astype("<f4")
    iibm = b.add(np.ascontiguousarray(ibm.transpose(0, 2, 1)).reshape(3, 16), "MAT4")
    doc["meshes"][0]["primitives"][0] = {"attributes": attrs}
    doc["nodes"] = [{"mesh": 0, "skin": 0, "translation": [5, 5, 5]},  # ignored for skinning (spec)
                    {"children": [2]}, {"translation": [0, 1, 0], "children": [3]}, {"translation": [0, 1, 0]}]
    doc["skins"] = [{"joints": [1, 2, 3], "inverseBindMatrices": iibm}]
    doc["scenes"] = [{"nodes": [0, 1]}]
    return doc, b


def test_two_weight_sets_and_mesh_node_transform_ignored(tmp_path: Path) -> None:
    _doc, b = skinned_doc()
    d = read_gltf(b.finish())
    pr = d.meshes[0].primitives[0]
    assert pr.joints.shape == (3, 8) and pr.weights.shape == (3, 8)
    # rest pose: skinning gives the bind positions, although the mesh node is translated by (5, 5, 5)
    v = bake(d, times=[0.0])["vertices_n0_p0"][0]
    assert_allclose(v, pr.positions, atol=1e-6)
    # export: 8 influences -> JOINTS_0/1, WEIGHTS_0/1, validator-clean, same blend
    out = tmp_path / "two_sets.glb"
    save_glb(out, d)
    back = read_gltf(out)
    pb = back.meshes[0].primitives[0]
    dense = np.zeros((2, 3, 3))
    for k, p in enumerate((pr, pb)):
        np.add.at(dense[k], (np.arange(3)[:, None], p.joints), p.weights)
    assert_allclose(dense[1], dense[0], atol=1e-7)
    moved = next(i for i, n in enumerate(back.nodes) if n.skin is not None)
    assert_allclose(bake(back, times=[0.0])[f"vertices_n{moved}_p0"][0], v, atol=1e-6)
    r = _exp.validate(out)[0]
    assert r["issues"]["numErrors"] == 0 and r["issues"]["numWarnings"] == 0, _exp.problems(r)


def test_morph_before_skinning() -> None:
    doc, b = skinned_doc(n_sets=1)
    delta = np.array([[1, 0, 0], [0, 0, 0], [0, 0, 0]], dtype="<f4")
    it = b.add(delta, "VEC3", min=[0, 0, 0], max=[1, 0, 0])
    doc["meshes"][0]["primitives"][0]["targets"] = [{"POSITION": it}]
    doc["meshes"][0]["weights"] = [0.5]
    # pose: rotate joint 0 (node 1) by 90 degrees about z
    doc["nodes"][1]["rotation"] = [0, 0, np.sin(np.pi / 4), np.cos(np.pi / 4)]
    d = read_gltf(b.finish())
    v = bake(d, times=[0.0])["vertices_n0_p0"][0]
    # vertex 0: weights 0.5 on joint 0 (0.25 + 0.25 repeated), 0.25 joint 1, 0.25 joint 2;
    # morphed position (0.5, 0, 0) first, then every joint rotates it about the origin: (0, 0.5, 0) from joint 0,
    # joints 1 and 2 rotate about their own origins after the rotation of joint 0
    rz = np.array([[0, -1, 0], [1, 0, 0], [0, 0, 1.0]])
    p = np.array([0.5, 0, 0])
    world_joint = [np.eye(3), rz, rz]
    origins = [np.zeros(3), rz @ [0, 1, 0], rz @ [0, 2, 0]]
    bind = [np.zeros(3), np.array([0, 1, 0]), np.array([0, 2, 0])]
    want = sum(w * (world_joint[j] @ (p - bind[j]) + origins[j] if j else rz @ p)
               for j, w in ((0, 0.5), (1, 0.25), (2, 0.25)))
    assert_allclose(v[0], want, atol=1e-6)


def test_matrix_nodes_and_pointer_channels_are_handled() -> None:
    doc, b = skinned_doc(n_sets=1)
    doc["nodes"][1]["matrix"] = [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 2, 0, 0, 1]
    t = b.add(np.array([0, 1], dtype="<f4"), "SCALAR", min=[0], max=[1])
    o = b.add(np.array([1, 2], dtype="<f4"), "SCALAR")
    doc["animations"] = [{"samplers": [{"input": t, "output": o}],
                          "channels": [{"sampler": 0, "target": {"path": "pointer",
                                                                 "extensions": {"KHR_animation_pointer": {}}}}]}]
    d = read_gltf(b.finish())
    assert_allclose(d.nodes[1].translation, [2, 0, 0])
    assert_allclose(d.world_matrices()[3, :3, 3], [2, 2, 0])
    assert d.animations[0].channels == ()


def test_animkit_bake_cli_on_gltf(tmp_path: Path) -> None:
    from animkit.cli.main import _COMMANDS, main

    if "bake" not in _COMMANDS:
        pytest.skip("the bake command is not registered yet")
    src = DATA / "gltf" / "RiggedSimple" / "glTF-Binary" / "RiggedSimple.glb"
    out = tmp_path / "b.npz"
    try:
        main(["bake", str(src), "--out", str(out), "--matrices", "--times", "0,0.5,1.0"])
    except SystemExit as e:
        assert not e.code
    z = np.load(out)
    assert_allclose(z["times"], [0, 0.5, 1.0])
    assert z["node_world"].shape == (3, 5, 4, 4) and "vertices_n2_p0" in z.files
