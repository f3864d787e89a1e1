"""glTF materials, textures, images, cameras, KHR_lights_punctual and KHR_animation_pointer: read, clips, write.

Every written file passes the Khronos validator with 0 errors and 0 warnings; round trips keep what the file had.
"""

from __future__ import annotations

import importlib.util
import json
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from _helpers import DATA, SHARED, assert_gltf_clean
from animkit.animation import Channel, Clip
from animkit.errors import InputFileError, InvalidInputError
from animkit.io.gltf import (
    GltfCamera,
    GltfLight,
    GltfMaterial,
    GltfWarning,
    export_glb,
    load_scene,
    read_gltf,
    save_glb,
)
from animkit.rig import Skeleton


def _load(name: str) -> Any:
    spec = importlib.util.spec_from_file_location(f"_p_{name}", Path(__file__).with_name(f"{name}.py"))
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


_feat = _load("test_gltf_features")
Blob = _feat.Blob
FOX = DATA / "gltf" / "Fox" / "glTF-Binary" / "Fox.glb"


def _pointer_doc() -> tuple[bytes, dict[str, Any]]:
    """A triangle with a material, a camera node, a spot light node (extras), and pointer tracks on all three."""
    doc: dict[str, Any] = {
        "asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0, 1, 2]}],
        "extensionsUsed": ["KHR_lights_punctual", "KHR_animation_pointer", "KHR_materials_emissive_strength",
                           "EXT_mesh_gpu_instancing"],
        "extensions": {"KHR_lights_punctual": {"lights": [
            {"name": "key", "type": "spot", "color": [1, 0.9, 0.8], "intensity": 40, "range": 20,
             "spot": {"innerConeAngle": 0.2, "outerConeAngle": 0.6}}]}},
        "extras": {"author": "test"},
        "nodes": [{"name": "tri", "mesh": 0, "extras": {"tag": 7}},
                  {"name": "cam", "camera": 0, "translation": [0, 0, 5]},
                  {"name": "lamp", "extensions": {"KHR_lights_punctual": {"light": 0}}, "translation": [1, 2, 3]}],
        "cameras": [{"name": "main", "type": "perspective", "perspective": {"yfov": 0.7, "znear": 0.1,
                                                                            "zfar": 100, "aspectRatio": 1.5}}],
        "materials": [{"name": "paint", "pbrMetallicRoughness": {"baseColorFactor": [0.5, 0.4, 0.3, 1.0],
                                                                 "metallicFactor": 0.0},
                       "emissiveFactor": [0.1, 0, 0],
                       "extensions": {"KHR_materials_emissive_strength": {"emissiveStrength": 2.0}}}],
        "meshes": [{"primitives": [{"attributes": {}, "material": 0}]}],
    }
    b = Blob(doc)
    pos = b.add(np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], dtype="<f4"), "VEC3", min=[0, 0, 0], max=[1, 1, 0])
    doc["meshes"][0]["primitives"][0]["attributes"]["POSITION"] = pos
    t = b.add(np.array([0, 1, 2], dtype="<f4"), "SCALAR", min=[0], max=[2])
    inten = b.add(np.array([40, 80, 10], dtype="<f4"), "SCALAR")
    yfov = b.add(np.array([0.7, 0.5, 0.9], dtype="<f4"), "SCALAR")
    col = b.add(np.array([[0.5, 0.4, 0.3, 1], [1, 0, 0, 1], [0, 0, 1, 0.5]], dtype="<f4"), "VEC4")
    # a cubic emissive track: (in-tangent, value, out-tangent) per key
    em = b.add(np.array([[0, 0, 0], [0.1, 0, 0], [1, 0, 0], [0, 0, 0], [0.5, 0.5, 0], [0, 0, 0],
                         [0, 0, 0], [0.2, 0, 0.2], [0, 0, 0]], dtype="<f4"), "VEC3")
    rot = b.add(np.array([[0, 0, 0, 1], [0, 0.7071068, 0, 0.7071068], [0, 1, 0, 0]], dtype="<f4"), "VEC4")

    def ptr(p: str) -> dict[str, Any]:
        return {"path": "pointer", "extensions": {"KHR_animation_pointer": {"pointer": p}}}

    doc["animations"] = [{"name": "show", "samplers": [
        {"input": t, "output": inten}, {"input": t, "output": yfov, "interpolation": "STEP"},
        {"input": t, "output": col}, {"input": t, "output": em, "interpolation": "CUBICSPLINE"},
        {"input": t, "output": rot}],
        "channels": [
            {"sampler": 0, "target": ptr("/extensions/KHR_lights_punctual/lights/0/intensity")},
            {"sampler": 1, "target": ptr("/cameras/0/perspective/yfov")},
            {"sampler": 2, "target": ptr("/materials/0/pbrMetallicRoughness/baseColorFactor")},
            {"sampler": 3, "target": ptr("/materials/0/emissiveFactor")},
            {"sampler": 4, "target": ptr("/nodes/1/rotation")}]}]
    return b.finish(), doc


def test_read_properties_and_pointer_channels() -> None:
    data, _ = _pointer_doc()
    with pytest.warns(GltfWarning, match="EXT_mesh_gpu_instancing"):
        d = read_gltf(data)
    assert [m.name for m in d.materials] == ["paint"]
    assert_allclose(d.materials[0].base_color, [0.5, 0.4, 0.3, 1.0])
    assert_allclose(d.materials[0].emissive, [0.1, 0, 0])
    cam = d.cameras[0]
    assert (cam.name, cam.type, cam.yfov, cam.znear, cam.zfar, cam.aspect_ratio) == ("main", "perspective", 0.7,
                                                                                      0.1, 100.0, 1.5)
    lt = d.lights[0]
    assert (lt.name, lt.type, lt.intensity, lt.range, lt.inner_cone_angle, lt.outer_cone_angle) == (
        "key", "spot", 40.0, 20.0, 0.2, 0.6)
    assert (d.nodes[1].camera, d.nodes[2].light, d.nodes[0].extras, d.extras) == (0, 0, {"tag": 7},
                                                                                  {"author": "test"})
    a = d.animations[0]
    assert [c.pointer.rsplit("/", 1)[-1] for c in a.pointer_channels] == ["intensity", "yfov", "baseColorFactor",
                                                                         "emissiveFactor"]
    # a node pointer is an ordinary channel
    assert [(c.node, c.path) for c in a.channels] == [(1, "rotation")]
    assert_allclose(d.world_matrices("show", [2.0])[0, 1, :3, :3], np.diag([-1.0, 1, -1]), atol=1e-6)


def test_pointer_channels_become_clip_channels() -> None:
    data, _ = _pointer_doc()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", GltfWarning)
        clip = _scene_of(data).clips[0]
    by = {c.path: c for c in clip.channels}
    assert set(by) >= {"lights/key/intensity", "cameras/main/yfov", "materials/paint/color",
                       "materials/paint/emissive"}
    assert_allclose(by["lights/key/intensity"].sample([0.5, 1.5]), [60, 45])        # linear
    assert by["lights/key/intensity"].value_shape == ()
    assert_allclose(by["cameras/main/yfov"].sample([0.99, 1.0, 1.5]), [0.7, 0.5, 0.5], rtol=1e-6)   # step
    assert_allclose(by["materials/paint/color"].sample(1.5), [0.5, 0, 0.5, 0.75])
    # cubic: the glTF formula at s = 0.5 of [0, 1]: (v0 + v1)/2 + td (b0 - a1)/8
    v0, v1, b0, a1 = np.array([0.1, 0, 0]), np.array([0.5, 0.5, 0]), np.array([1.0, 0, 0]), np.zeros(3)
    assert_allclose(by["materials/paint/emissive"].sample(0.5), (v0 + v1) / 2 + (b0 - a1) / 8, atol=1e-7)


def _scene_of(data: bytes) -> Any:
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "x.glb"
        p.write_bytes(data)
        return load_scene(p)


def test_round_trip_keeps_properties_and_is_validator_assert_gltf_clean(tmp_path: Path) -> None:
    data, _ = _pointer_doc()
    src = tmp_path / "src.glb"
    src.write_bytes(data)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", GltfWarning)
        d = read_gltf(src)
    out = tmp_path / "out.glb"
    save_glb(out, d)
    assert_gltf_clean(out)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the dropped extension is not declared again: no warning the second time
        e = read_gltf(out)
    assert e.materials[0].json["extensions"] == {"KHR_materials_emissive_strength": {"emissiveStrength": 2.0}}
    assert e.materials[0].json["pbrMetallicRoughness"]["metallicFactor"] == 0.0
    assert_allclose(e.materials[0].base_color, d.materials[0].base_color)
    assert e.cameras == d.cameras and e.lights[0].name == "key" and e.lights[0].type == "spot"
    assert_allclose(e.lights[0].color, d.lights[0].color)
    assert [n.name for n in e.nodes] == [n.name for n in d.nodes]
    assert (e.nodes[0].extras, e.nodes[1].camera, e.nodes[2].light, e.extras) == ({"tag": 7}, 0, 0,
                                                                                  {"author": "test"})
    assert e.meshes[0].primitives[0].material == 0
    j = json.loads(out.read_bytes()[20:20 + int.from_bytes(out.read_bytes()[12:16], "little")])
    assert "EXT_mesh_gpu_instancing" not in j["extensionsUsed"]
    for a, b in zip(d.animations[0].pointer_channels, e.animations[0].pointer_channels):
        assert a.pointer == b.pointer
        sa, sb = d.animations[0].samplers[a.sampler], e.animations[0].samplers[b.sampler]
        assert sa.interpolation == sb.interpolation
        assert_allclose(sa.output, sb.output, rtol=1e-7)


@pytest.mark.parametrize("model", ["Fox", "CesiumMan", "InterpolationTest"])
def test_sample_models_keep_materials_textures_images(tmp_path: Path, model: str) -> None:
    src = DATA / "gltf" / model / "glTF-Binary" / f"{model}.glb"
    if not src.exists():
        src = SHARED / "gltf" / model / "glTF-Binary" / f"{model}.glb"
        if not src.exists():
            pytest.skip(f"{model} not available")
    d = read_gltf(src)
    assert d.materials and d.textures and d.images  # each of these models has at least one of each
    out = tmp_path / f"{model}.glb"
    save_glb(out, d)
    assert_gltf_clean(out)
    e = read_gltf(out)
    assert [m.name for m in e.materials] == [m.name for m in d.materials]
    assert [m.json.get("pbrMetallicRoughness", {}).get("baseColorTexture") for m in e.materials] == [
        m.json.get("pbrMetallicRoughness", {}).get("baseColorTexture") for m in d.materials]
    assert [(t.source, t.sampler) for t in e.textures] == [(t.source, t.sampler) for t in d.textures]
    assert e.texture_samplers == d.texture_samplers
    assert [(i.mime_type, i.data) for i in e.images] == [(i.mime_type, i.data) for i in d.images]
    assert [p.material for m in e.meshes for p in m.primitives] == [p.material for m in d.meshes
                                                                     for p in m.primitives]
    for pa, pb in zip((p for m in d.meshes for p in m.primitives), (p for m in e.meshes for p in m.primitives)):
        assert_array_equal(pa.texcoords.astype(np.float32), pb.texcoords)


def test_export_glb_writes_keyed_light_camera_and_colour(tmp_path: Path) -> None:
    sk = Skeleton.from_arrays(["root", "tip"], [-1, 0], [[0, 0, 0], [0, 1, 0]], [[0, 1, 0], [0, 1, 0]])
    mat = GltfMaterial("paint", np.array([0.8, 0.2, 0.2, 0.5]))
    place = np.eye(4)
    place[:3, 3] = (0, 1, 4)
    t = [0.0, 0.5, 1.0]
    clip = Clip("show", 1.0, [
        Channel("lights/key/intensity", t, [1.0, 2.0, 0.5], "catmull-rom"),
        Channel("lights/key/color", t, [[1, 1, 1], [1, 0.5, 0.2], [1, 1, 1]], "linear"),
        Channel("cameras/main/zoom", t, [1.0, 2.0, 1.0], "linear"),
        Channel("materials/paint/color", t, [[0.8, 0.2, 0.2], [0.2, 0.8, 0.2], [0.2, 0.2, 0.8]], "linear"),
        Channel("materials/paint/emissive", t, [[0, 0, 0], [0.3, 0.3, 0], [0, 0, 0]], "step"),
        Channel("bones/tip/euler", t, [[0, 0, 0], [0, 0, 0.5], [0, 0, 0]], "linear"),
    ])
    tri = {"name": "tri", "positions": [[0, 0, 0], [1, 0, 0], [0, 1, 0]], "triangles": [[0, 1, 2]],
           "material": "paint"}
    out = tmp_path / "keyed.glb"
    export_glb(out, sk, [tri], [clip], materials=[mat], cameras=[(GltfCamera("main", yfov=0.8), place)],
               lights=[GltfLight("key", "directional", intensity=1.0)])
    assert_gltf_clean(out)
    scene = load_scene(out)
    by = {c.path: c for c in scene.clips[0].channels}
    f = np.arange(31) / 30  # cubic pointer curves are baked at fps (three.js's pointer plugin misreads CUBICSPLINE)
    assert_allclose(by["lights/key/intensity"].sample(f), clip.channels[0].sample(f), atol=1e-6)
    assert by["lights/key/intensity"].kind == "linear"
    assert_allclose(by["lights/key/color"].sample(0.25), [1, 0.75, 0.6], atol=1e-7)
    # zoom 2 at t = 0.5: yfov = 2 atan(tan(0.4) / 2)
    assert_allclose(by["cameras/main/yfov"].sample(0.5), 2 * np.arctan(np.tan(0.4) / 2), atol=1e-6)
    assert_allclose(by["materials/paint/color"].sample(0.5), [0.2, 0.8, 0.2, 0.5], atol=1e-7)  # alpha kept
    assert_allclose(by["materials/paint/emissive"].sample(0.7), [0.3, 0.3, 0], atol=1e-7)
    doc = scene.extras["document"]
    cam_node = next(n for n in doc.nodes if n.camera is not None)
    assert cam_node.name == "main"
    assert_allclose(cam_node.translation, [0, 1, 4])
    assert doc.meshes[0].primitives[0].material == 0


def test_bad_properties_are_input_file_errors() -> None:
    for field, value in (("cameras", [{"type": "fisheye"}]), ("cameras", [{"type": "perspective",
                                                                           "perspective": {"yfov": -1,
                                                                                           "znear": 0.1}}]),
                         ("materials", [{"pbrMetallicRoughness": {"baseColorTexture": {"index": 3}}}]),
                         ("textures", [{"source": 5}]), ("images", [{"uri": "../x.png"}])):
        doc = _feat.base_doc()
        b = Blob(doc)
        doc["meshes"][0]["primitives"][0]["attributes"]["POSITION"] = b.add(np.zeros((3, 3), dtype="<f4"),
                                                                            "VEC3")
        doc[field] = value
        with pytest.raises(InputFileError):
            read_gltf(b.finish())
    data, doc = _pointer_doc()
    doc["animations"][0]["channels"][0]["target"]["extensions"]["KHR_animation_pointer"]["pointer"] = (
        "/extensions/KHR_lights_punctual/lights/4/intensity")
    n = int.from_bytes(data[12:16], "little")
    with pytest.raises(InputFileError, match="light 4"):
        read_gltf(_feat.glb(doc, data[20 + n + 8:]))


def test_clip_channel_naming_no_light_is_an_error(tmp_path: Path) -> None:
    clip = Clip("c", 1.0, [Channel("lights/nope/intensity", [0.0, 1.0], [1.0, 2.0], "linear")])
    with pytest.raises(InvalidInputError, match="names no light"):
        export_glb(tmp_path / "x.glb", None, [], [clip], lights=[GltfLight("key")])
