"""``add_animation``: a glTF file written back as .glb with one animation more and everything else kept (materials,
textures, images, samplers, the other animations, mesh data), external buffers and images moved into the BIN
chunk, skinned mesh nodes moved to the scene root; validator-clean."""

from __future__ import annotations

import importlib.util
import json
import struct
from pathlib import Path

import numpy as np
import pytest

from _helpers import DATA
from animkit.errors import InvalidInputError
from animkit.io.gltf import (
    GltfAnimation,
    GltfChannel,
    GltfSampler,
    add_animation,
    deformed_vertices,
    read_gltf,
    sample_sampler,
)

_spec = importlib.util.spec_from_file_location("_gltf_export_helpers", Path(__file__).with_name("test_gltf_export.py"))
assert _spec is not None and _spec.loader is not None
_helpers_mod = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_helpers_mod)
validate, problems = _helpers_mod.validate, _helpers_mod.problems

G = DATA / "gltf"
FOX = G / "Fox" / "glTF-Binary" / "Fox.glb"


def glb_parts(path: Path) -> tuple[dict, bytes]:
    raw = path.read_bytes()
    n = struct.unpack_from("<I", raw, 12)[0]
    doc = json.loads(raw[20:20 + n])
    binlen = struct.unpack_from("<I", raw, 20 + n)[0]
    return doc, raw[28 + n: 28 + n + binlen]


def view_bytes(doc: dict, blob: bytes, iv: int) -> bytes:
    v = doc["bufferViews"][iv]
    o = v.get("byteOffset", 0)
    return blob[o: o + v["byteLength"]]


def turn(node: int, n: int = 5, name: str = "turn") -> GltfAnimation:
    t = np.linspace(0.0, 1.0, n)
    q = np.stack([np.zeros(n), np.sin(t), np.zeros(n), np.cos(t)], axis=-1)  # about y, up to 2 rad
    return GltfAnimation(name, (GltfChannel(0, node, "rotation"),), (GltfSampler(t, q, "LINEAR"),))


def test_fox_keeps_everything_and_plays_the_new_clip(tmp_path):
    out = tmp_path / "fox.glb"
    src_doc, src_bin = glb_parts(FOX)
    node = src_doc["nodes"].index(next(n for n in src_doc["nodes"] if n.get("name") == "b_Head_05"))
    doc = add_animation(FOX, out, turn(node))
    (report,) = validate(out)
    assert problems(report) == []
    got, blob = glb_parts(out)
    assert got == doc
    for key in ("materials", "textures", "samplers", "images", "skins", "meshes", "scenes", "scene"):
        assert got[key] == src_doc[key], key
    assert got["animations"][:3] == src_doc["animations"]
    assert got["nodes"] == src_doc["nodes"]  # Fox's skinned mesh node is already a root without transform
    # every old accessor reads the same bytes (texture image included)
    for ia, acc in enumerate(src_doc["accessors"]):
        assert got["accessors"][ia] == acc
        assert view_bytes(got, blob, acc["bufferView"]) == view_bytes(src_doc, src_bin, acc["bufferView"])
    iv = src_doc["images"][0]["bufferView"]
    assert view_bytes(got, blob, iv) == view_bytes(src_doc, src_bin, iv)
    a, b = read_gltf(FOX), read_gltf(out)
    assert [x.name for x in b.animations] == ["Survey", "Walk", "Run", "turn"]
    t = np.linspace(0, a.animations[1].duration, 9)
    assert np.array_equal(a.world_matrices("Walk", t), b.world_matrices("Walk", t))
    s = b.animations[3].samplers[0]
    q = sample_sampler(s, np.array([0.5]), rotation=True)
    want = np.array([0, np.sin(0.5), 0, np.cos(0.5)])
    assert np.abs(np.abs(q[0] @ want) - 1) < 1e-6  # slerp of float32 keys at a key time
    # a second clip of the same name gets a suffix
    doc2 = add_animation(out, out, turn(node))
    assert [x["name"] for x in doc2["animations"]][-2:] == ["turn", "turn.001"]


def test_external_buffers_and_images_move_into_the_glb(tmp_path):
    """SimpleSkin with four .bin files, plus a texture image file given to it here."""
    folder = tmp_path / "model"
    folder.mkdir()
    for p in (G / "SimpleSkin" / "glTF").iterdir():
        (folder / p.name).write_bytes(p.read_bytes())
    gltf = json.loads((folder / "SimpleSkin.gltf").read_text())
    png = (b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR\x00\x00\x00\x01\x00\x00\x00\x01\x08\x02\x00\x00\x00\x90wS\xde"
           b"\x00\x00\x00\x0cIDATx\x9cc\xf8\xcf\xc0\x00\x00\x03\x01\x01\x00\xc9\xfe\x92\xef\x00\x00\x00\x00IEND"
           b"\xaeB`\x82")
    (folder / "tex.png").write_bytes(png)
    gltf["images"] = [{"uri": "tex.png"}]
    gltf["samplers"] = [{"magFilter": 9729}]
    gltf["textures"] = [{"source": 0, "sampler": 0}]
    gltf["materials"] = [{"name": "skin", "pbrMetallicRoughness": {"baseColorFactor": [1, 0.5, 0.5, 1]}}]
    gltf["meshes"][0]["primitives"][0]["material"] = 0
    (folder / "SimpleSkin.gltf").write_text(json.dumps(gltf))
    out = tmp_path / "simple.glb"
    doc = add_animation(folder / "SimpleSkin.gltf", out, turn(1, name="bend"))
    got, blob = glb_parts(out)
    assert len(got["buffers"]) == 1 and "uri" not in got["buffers"][0]
    assert got["images"] == [{"bufferView": got["images"][0]["bufferView"], "mimeType": "image/png"}]
    assert view_bytes(got, blob, got["images"][0]["bufferView"]) == png
    assert got["materials"] == gltf["materials"] and got["textures"] == gltf["textures"]
    a, b = read_gltf(folder / "SimpleSkin.gltf"), read_gltf(out)
    for pa, pb in zip(a.meshes[0].primitives, b.meshes[0].primitives):
        assert np.array_equal(pa.positions, pb.positions) and np.array_equal(pa.weights, pb.weights)
    t = np.linspace(0, a.animations[0].duration, 11)
    assert np.array_equal(a.world_matrices(0, t), b.world_matrices(0, t))
    assert [x.name for x in b.animations][-1] == "bend" and doc["animations"][-1]["name"] == "bend"
    (report,) = validate(out)
    assert problems(report) == []


def test_skinned_mesh_node_moves_to_the_root(tmp_path):
    """RiggedFigure's skinned mesh node sits under a Z-up node (the validator warns); the mesh and skin move to a
    new root node and the skinned vertices stay where they were."""
    src = G / "RiggedFigure" / "glTF-Binary" / "RiggedFigure.glb"
    out = tmp_path / "fig.glb"
    add_animation(src, out, turn(3))
    (report,) = validate(out)
    assert problems(report) == []
    got, _ = glb_parts(out)
    old = glb_parts(src)[0]
    n = len(old["nodes"])
    mesh_nodes = [i for i, nd in enumerate(got["nodes"]) if "mesh" in nd]
    assert mesh_nodes == [n] and got["nodes"][n]["skin"] == 0 and n in got["scenes"][0]["nodes"]
    a, b = read_gltf(src), read_gltf(out)
    t = np.linspace(0, a.animations[0].duration, 5)
    va = next(iter(deformed_vertices(a, 0, t).values()))
    vb = next(iter(deformed_vertices(b, 0, t).values()))
    assert np.abs(va - vb).max() < 1e-6


def test_bad_animations(tmp_path):
    out = tmp_path / "x.glb"
    with pytest.raises(InvalidInputError, match=r"targets node 999; Fox\.glb has 26 nodes"):
        add_animation(FOX, out, turn(999))
    bad = GltfAnimation("w", (GltfChannel(0, 1, "weights"),), (GltfSampler(np.zeros(1), np.zeros((1, 1))),))
    with pytest.raises(InvalidInputError, match="translation, rotation or scale"):
        add_animation(FOX, out, bad)
    shape = GltfAnimation("s", (GltfChannel(0, 3, "rotation"),), (GltfSampler(np.arange(3.0), np.zeros((3, 3))),))
    with pytest.raises(InvalidInputError, match=r"output must have shape \(3, 4\)"):
        add_animation(FOX, out, shape)
    assert not out.exists()
