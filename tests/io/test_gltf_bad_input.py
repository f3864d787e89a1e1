"""Hostile and broken glTF files: each must raise InputFileError with a byte offset or JSON pointer (or warn and
repair), quickly and with bounded memory."""

from __future__ import annotations

import base64
import copy
import json
import os
import struct
import time
import tracemalloc
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from animkit.errors import InputFileError
from animkit.io.gltf import GltfWarning, read_gltf


def glb(doc: dict[str, Any], bin_chunk: bytes | None = None) -> bytes:
    j = json.dumps(doc).encode()
    j += b" " * (-len(j) % 4)
    out = struct.pack("<II", len(j), 0x4E4F534A) + j
    if bin_chunk is not None:
        b = bin_chunk + b"\0" * (-len(bin_chunk) % 4)
        out += struct.pack("<II", len(b), 0x004E4942) + b
    return struct.pack("<III", 0x46546C67, 2, 12 + len(out)) + out


def glb_text(text: str, bin_chunk: bytes) -> bytes:
    j = text.encode()
    j += b" " * (-len(j) % 4)
    b = bin_chunk + b"\0" * (-len(bin_chunk) % 4)
    out = struct.pack("<II", len(j), 0x4E4F534A) + j + struct.pack("<II", len(b), 0x004E4942) + b
    return struct.pack("<III", 0x46546C67, 2, 12 + len(out)) + out


def triangle_doc(extra_pos: np.ndarray | None = None) -> tuple[dict[str, Any], bytes]:
    """One triangle (3 float32 VEC3 = 36 bytes), a node, a scene."""
    pos = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], dtype="<f4") if extra_pos is None else extra_pos
    data = pos.astype("<f4").tobytes()
    doc = {
        "asset": {"version": "2.0"},
        "buffers": [{"byteLength": len(data)}],
        "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": len(data)}],
        "accessors": [{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3"}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}}]}],
        "nodes": [{"mesh": 0}],
        "scenes": [{"nodes": [0]}],
        "scene": 0,
    }
    return doc, data


def load(doc: dict[str, Any], data: bytes | None = None) -> Any:
    return read_gltf(glb(doc, data))


def err_of(raw: bytes | dict[str, Any], data: bytes | None = None) -> InputFileError:
    with pytest.raises(InputFileError) as ei:
        read_gltf(raw if isinstance(raw, bytes) else glb(raw, data))
    return ei.value


def test_valid_triangle_loads() -> None:
    doc, data = triangle_doc()
    d = load(doc, data)
    np.testing.assert_array_equal(d.meshes[0].primitives[0].positions[1], [1, 0, 0])


# ------------------------------------------------------------------------------------------------ container


def test_glb_empty_and_short_header(tmp_path: Path) -> None:
    p = tmp_path / "empty.glb"
    p.write_bytes(b"")
    with pytest.raises(InputFileError) as ei:
        read_gltf(p)
    assert ei.value.offset == 0 and "12 bytes" in str(ei.value)
    e = err_of(b"glTF\x02\x00\x00")
    assert e.offset == 0


def test_glb_bad_magic_and_version() -> None:
    doc, data = triangle_doc()
    raw = bytearray(glb(doc, data))
    bad = bytes(b"gLTF" + raw[4:])
    assert err_of(bad).offset == 0 and "magic" in str(err_of(bad))
    v1 = bytes(raw[:4] + struct.pack("<I", 1) + raw[8:])
    e = err_of(v1)
    assert e.offset == 4 and "version" in e.message


@pytest.mark.parametrize("delta", [-4, 4, 1000])
def test_glb_declared_length_wrong_either_way(delta: int) -> None:
    doc, data = triangle_doc()
    raw = bytearray(glb(doc, data))
    raw[8:12] = struct.pack("<I", len(raw) + delta)
    e = err_of(bytes(raw))
    assert e.offset == 8 and "declares length" in e.message


def test_glb_chunk_past_the_end() -> None:
    doc, data = triangle_doc()
    raw = bytearray(glb(doc, data))
    jlen = struct.unpack_from("<I", raw, 12)[0]
    binpos = 12 + 8 + jlen
    raw[binpos : binpos + 4] = struct.pack("<I", 4096)
    e = err_of(bytes(raw))
    assert e.offset == binpos and "past the end" in e.message


def test_glb_json_not_first() -> None:
    doc, data = triangle_doc()
    raw = glb(doc, data)
    jlen = struct.unpack_from("<I", raw, 12)[0]
    json_chunk = raw[12 : 20 + jlen]
    bin_chunk = raw[20 + jlen :]
    swapped = raw[:12] + bin_chunk + json_chunk
    e = err_of(swapped)
    assert e.offset == 12 and "first GLB chunk must be JSON" in e.message


# ---------------------------------------------------------------------------------------------------- JSON


def test_json_not_utf8() -> None:
    body = b'{"asset": {"version": "2.0", "generator": "\xff\xfe"}}'
    body += b" " * (-len(body) % 4)
    raw = struct.pack("<III", 0x46546C67, 2, 20 + len(body)) + struct.pack("<II", len(body), 0x4E4F534A) + body
    e = err_of(raw)
    assert "UTF-8" in e.message and e.offset == 20 + body.index(b"\xff")


def test_json_root_not_object(tmp_path: Path) -> None:
    p = tmp_path / "list.gltf"
    p.write_text("[1, 2, 3]")
    with pytest.raises(InputFileError) as ei:
        read_gltf(p)
    assert ei.value.pointer == "" and "object" in ei.value.message


def test_json_nesting_over_64(tmp_path: Path) -> None:
    p = tmp_path / "deep.gltf"
    deep: Any = 0
    for _ in range(70):
        deep = [deep]
    p.write_text(json.dumps({"asset": {"version": "2.0"}, "extras": deep}))
    with pytest.raises(InputFileError) as ei:
        read_gltf(p)
    assert "nesting deeper than 64" in ei.value.message and ei.value.offset is not None
    # a million brackets: refused quickly, no RecursionError
    p.write_text('{"a":' + "[" * 1_000_000 + "]" * 1_000_000 + "}")
    t = time.perf_counter()
    with pytest.raises(InputFileError):
        read_gltf(p)
    assert time.perf_counter() - t < 5
    # 64 levels are fine (brackets inside strings do not count)
    ok: Any = "[[[[{{{{"
    for _ in range(62):
        ok = [ok]
    p.write_text(json.dumps({"asset": {"version": "2.0"}, "extras": ok}))
    read_gltf(p)


def test_json_nan_literal_refused(tmp_path: Path) -> None:
    p = tmp_path / "nan.gltf"
    p.write_text('{"asset": {"version": "2.0"}, "nodes": [{"translation": [NaN, 0, 0]}]}')
    with pytest.raises(InputFileError):
        read_gltf(p)


def test_json_number_with_thousands_of_digits(tmp_path: Path) -> None:
    """Python refuses int strings over 4300 digits; the error names the byte, not sys.set_int_max_str_digits."""
    p = tmp_path / "big.gltf"
    head = '{"asset": {"version": "2.0"}, "nodes": [{"mesh": '
    p.write_text(head + "9" * 5000 + "}]}")
    with pytest.raises(InputFileError) as ei:
        read_gltf(p)
    assert ei.value.offset == len(head) and "4000 digits" in ei.value.message
    assert "set_int_max_str_digits" not in str(ei.value)


def test_unknown_required_extension() -> None:
    doc, data = triangle_doc()
    doc["extensionsUsed"] = doc["extensionsRequired"] = ["KHR_draco_mesh_compression"]
    e = err_of(doc, data)
    assert e.pointer == "/extensionsRequired/0" and "draco" in e.message
    # material-only extensions change nothing animkit reads
    doc["extensionsUsed"] = doc["extensionsRequired"] = ["KHR_materials_unlit"]
    load(doc, data)


def test_version_not_2() -> None:
    doc, data = triangle_doc()
    doc["asset"]["version"] = "1.0"
    assert err_of(doc, data).pointer == "/asset/version"


# ------------------------------------------------------------------------------------------ buffers/accessors


def test_view_past_buffer() -> None:
    doc, data = triangle_doc()
    doc["bufferViews"][0]["byteLength"] = 40
    e = err_of(doc, data)
    assert e.pointer == "/bufferViews/0" and "past buffer" in e.message


def test_buffer_longer_than_bin_chunk() -> None:
    doc, data = triangle_doc()
    doc["buffers"][0]["byteLength"] = 100
    assert err_of(doc, data).pointer == "/buffers/0/byteLength"


def test_accessor_past_view_uses_stride_formula() -> None:
    # 3 VEC3 float with stride 16: needs 0 + 16*2 + 12 = 44 bytes > 36
    pos = np.zeros((4, 3), dtype="<f4")
    doc, data = triangle_doc(pos)
    doc["bufferViews"][0]["byteLength"] = 44
    doc["buffers"][0]["byteLength"] = 48
    data = data + b"\0" * 12
    doc["bufferViews"][0]["byteStride"] = 16
    load(doc, data)  # exactly fits
    doc["accessors"][0]["byteOffset"] = 4
    e = err_of(doc, data)
    assert e.pointer == "/accessors/0" and "48 bytes" in e.message


def test_misaligned_accessor() -> None:
    doc, data = triangle_doc(np.zeros((4, 3), dtype="<f4"))
    doc["accessors"][0]["byteOffset"] = 2
    e = err_of(doc, data)
    assert "multiple of the component size 4" in e.message and e.pointer == "/accessors/0/byteOffset"


def test_wrong_component_type_for_semantic() -> None:
    doc, data = triangle_doc()
    doc["accessors"][0]["componentType"] = 5123  # POSITION as unsigned short
    e = err_of(doc, data)
    assert e.pointer == "/accessors/0" and "POSITION" in e.message


def test_huge_count_fails_by_arithmetic_before_allocating() -> None:
    doc, data = triangle_doc()
    doc["accessors"][0]["count"] = 10**9
    tracemalloc.start()
    try:
        t = time.perf_counter()
        e = err_of(doc, data)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert e.pointer == "/accessors/0" and "bufferView 0 has 36" in e.message
    assert peak < 64 << 20 and time.perf_counter() - t < 2


def test_data_uri_huge_bytelength(tmp_path: Path) -> None:
    doc, data = triangle_doc()
    doc["buffers"][0] = {"byteLength": 2**62, "uri": "data:application/octet-stream;base64,"
                         + base64.b64encode(data).decode()}
    p = tmp_path / "huge.gltf"
    p.write_text(json.dumps(doc))
    tracemalloc.start()
    try:
        with pytest.raises(InputFileError) as ei:
            read_gltf(p)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert ei.value.pointer == "/buffers/0/uri" and peak < 64 << 20
    # and the honest data: URI loads
    doc["buffers"][0]["byteLength"] = len(data)
    p.write_text(json.dumps(doc))
    assert read_gltf(p).meshes[0].primitives[0].positions.shape == (3, 3)


def test_hostile_headers_memory_bounded() -> None:
    doc, data = triangle_doc()
    cases = []
    for count in (10**9, 2**40):
        d = copy.deepcopy(doc)
        d["accessors"][0]["count"] = count
        cases.append(glb(d, data))
    raw = bytearray(glb(doc, data))
    raw[8:12] = struct.pack("<I", 2**32 - 1)
    cases.append(bytes(raw))
    d = copy.deepcopy(doc)
    d["accessors"].append({"componentType": 5126, "count": 10**9, "type": "MAT4"})  # no bufferView: zeros
    d["skins"] = [{"joints": [0], "inverseBindMatrices": 1}]
    d["nodes"][0]["skin"] = 0
    cases.append(glb(d, data))
    tracemalloc.start()
    try:
        for c in cases:
            with pytest.raises(InputFileError):
                read_gltf(c)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 64 << 20


@pytest.mark.parametrize("what", ["targets", "primitives"])
def test_repeated_accessor_references_do_not_amplify_memory(what: str) -> None:
    """A 125 KB file whose 10k-vertex POSITION accessor is referenced by 3000 morph targets (or 3000 morphed
    primitives) would decode to 0.7-1.4 GiB (it did: 138 MiB peak at 300 targets); it is refused by a budget
    of 16 MiB + 4x the input size, with the pointer, and bake is never reached."""
    pos = np.random.default_rng(0).random((10_000, 3)).astype("<f4")
    doc, data = triangle_doc(pos)
    doc["accessors"][0]["count"] = 10_000
    if what == "targets":
        doc["meshes"][0]["primitives"][0]["targets"] = [{"POSITION": 0}] * 3000
        where = "/meshes/0/primitives/0/targets"
    else:
        doc["meshes"][0]["primitives"] = [{"attributes": {"POSITION": 0}, "targets": [{"POSITION": 0}]}] * 3000
        where = "/meshes/0/primitives/"
    raw = glb(doc, data)
    tracemalloc.start()
    try:
        e = err_of(raw)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert e.pointer is not None and e.pointer.startswith(where) and "MiB" in e.message, (e.pointer, e.message)
    assert peak < 64 << 20
    # a few honest references still load (MorphStressTest-like: distinct data, or a handful of shared ones)
    doc["meshes"][0]["primitives"] = [{"attributes": {"POSITION": 0}, "targets": [{"POSITION": 0}] * 4}]
    assert read_gltf(glb(doc, data)).meshes[0].primitives[0].morph_positions.shape == (4, 10_000, 3)


# ---------------------------------------------------------------------------------------------------- data


def test_nan_in_positions() -> None:
    pos = np.array([[0, 0, 0], [np.nan, 0, 0], [0, 1, 0]], dtype="<f4")
    doc, data = triangle_doc(pos)
    e = err_of(doc, data)
    assert e.pointer == "/accessors/0" and "non-finite" in e.message


def test_inf_in_matrix_accessor_and_node_matrix() -> None:
    doc, data = triangle_doc()
    ibm = np.eye(4, dtype="<f4")
    ibm[0, 3] = np.inf
    data2 = data + ibm.T.tobytes()
    doc["buffers"][0]["byteLength"] = len(data2)
    doc["bufferViews"].append({"buffer": 0, "byteOffset": 36, "byteLength": 64})
    doc["accessors"].append({"bufferView": 1, "componentType": 5126, "count": 1, "type": "MAT4"})
    doc["nodes"] = [{"mesh": 0, "skin": 0}, {"name": "j"}]
    doc["skins"] = [{"joints": [1], "inverseBindMatrices": 1}]
    doc["scenes"][0]["nodes"] = [0, 1]
    e = err_of(doc, data2)
    assert e.pointer == "/accessors/1"
    d2, dat = triangle_doc()
    d2["nodes"][0]["matrix"] = [1e400] + [0.0] * 15  # json.dumps writes the literal Infinity
    assert err_of(d2, dat).offset is not None
    # a number that overflows float64 is caught by field
    d2["nodes"][0]["matrix"] = [7.0] + [0.0] * 15
    text = json.dumps(d2).replace("[7.0,", "[1e999,")
    e = err_of(glb_text(text, dat))
    assert e.pointer == "/nodes/0/matrix" and "finite" in e.message


def anim_doc(times: list[float], values: np.ndarray, path: str = "rotation", interp: str = "LINEAR"
             ) -> tuple[dict[str, Any], bytes]:
    doc, data = triangle_doc()
    t = np.array(times, dtype="<f4").tobytes()
    v = values.astype("<f4").tobytes()
    off_t = len(data)
    off_v = off_t + len(t)
    data = data + t + v
    doc["buffers"][0]["byteLength"] = len(data)
    doc["bufferViews"] += [{"buffer": 0, "byteOffset": off_t, "byteLength": len(t)},
                           {"buffer": 0, "byteOffset": off_v, "byteLength": len(v)}]
    n_comp = values.shape[-1]
    doc["accessors"] += [
        {"bufferView": 1, "componentType": 5126, "count": len(times), "type": "SCALAR",
         "min": [min(times)], "max": [max(times)]},
        {"bufferView": 2, "componentType": 5126, "count": values.shape[0], "type": {3: "VEC3", 4: "VEC4"}[n_comp]},
    ]
    doc["animations"] = [{"samplers": [{"input": 1, "output": 2, "interpolation": interp}],
                          "channels": [{"sampler": 0, "target": {"node": 0, "path": path}}]}]
    return doc, data


def test_nan_in_keys() -> None:
    doc, data = anim_doc([0.0, float("nan")], np.array([[0, 0, 0, 1], [0, 0, 0, 1]]))
    e = err_of(doc, data)
    assert e.pointer == "/accessors/1"


def test_keys_not_increasing() -> None:
    doc, data = anim_doc([0.0, 1.0, 1.0], np.array([[0, 0, 0, 1]] * 3))
    e = err_of(doc, data)
    assert "increase strictly" in e.message and e.pointer == "/accessors/1"


def test_zero_and_non_unit_quaternions_normalized_with_warning() -> None:
    doc, data = anim_doc([0.0, 1.0], np.array([[0, 0, 0, 0], [0, 0, 0, 2.0]]))
    doc["nodes"][0]["rotation"] = [0.0, 0.0, 3.0, 0.0]
    with pytest.warns(GltfWarning) as rec:
        d = load(doc, data)
    msgs = " | ".join(str(r.message) for r in rec)
    assert "zero quaternion" in msgs and "non-unit" in msgs and "/nodes/0/rotation" in msgs
    np.testing.assert_allclose(d.nodes[0].rotation, [0, 0, 1, 0])
    np.testing.assert_allclose(d.animations[0].samplers[0].output, [[0, 0, 0, 1], [0, 0, 0, 1]])
    # nearly unit (0.707 for 1/sqrt2, as sample files store it): normalized silently
    doc["nodes"][0]["rotation"] = [0.707, 0.0, 0.0, 0.707]
    doc2, data2 = triangle_doc()
    doc2["nodes"][0]["rotation"] = [0.707, 0.0, 0.0, 0.707]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        d2 = load(doc2, data2)
    assert abs(np.linalg.norm(d2.nodes[0].rotation) - 1) < 1e-15


def skin_doc(joints: np.ndarray, weights: np.ndarray, n_joints: int = 2, wtype: int = 5126) -> tuple[dict, bytes]:
    doc, data = triangle_doc()
    j = joints.astype("<u1").tobytes()
    w = weights.astype("<f4").tobytes() if wtype == 5126 else weights.astype("<u1").tobytes()
    ibm = np.tile(np.eye(4, dtype="<f4"), (n_joints, 1, 1)).tobytes()
    oj = len(data)
    ow = oj + len(j)
    oi = ow + len(w)
    data = data + j + w + ibm
    doc["buffers"][0]["byteLength"] = len(data)
    doc["bufferViews"] += [{"buffer": 0, "byteOffset": oj, "byteLength": len(j)},
                           {"buffer": 0, "byteOffset": ow, "byteLength": len(w)},
                           {"buffer": 0, "byteOffset": oi, "byteLength": len(ibm)}]
    doc["accessors"] += [
        {"bufferView": 1, "componentType": 5121, "count": 3, "type": "VEC4"},
        {"bufferView": 2, "componentType": wtype, "count": 3, "type": "VEC4", "normalized": wtype != 5126},
        {"bufferView": 3, "componentType": 5126, "count": n_joints, "type": "MAT4"},
    ]
    doc["meshes"][0]["primitives"][0]["attributes"].update({"JOINTS_0": 1, "WEIGHTS_0": 2})
    doc["nodes"] = [{"mesh": 0, "skin": 0}] + [{"name": f"j{k}"} for k in range(n_joints)]
    doc["skins"] = [{"joints": list(range(1, n_joints + 1)), "inverseBindMatrices": 3}]
    doc["scenes"][0]["nodes"] = list(range(n_joints + 1))
    return doc, data


def test_weights_not_summing_to_one_renormalized_with_warning() -> None:
    j = np.array([[0, 1, 0, 0]] * 3)
    w = np.array([[0.5, 0.25, 0, 0], [1, 0, 0, 0], [0.3, 0.7, 0, 0]])
    doc, data = skin_doc(j, w)
    with pytest.warns(GltfWarning, match="do not sum to 1"):
        d = load(doc, data)
    np.testing.assert_allclose(d.meshes[0].primitives[0].weights[0], [2 / 3, 1 / 3, 0, 0], rtol=1e-6)


def test_negative_weights_refused() -> None:
    doc, data = skin_doc(np.array([[0, 1, 0, 0]] * 3), np.array([[1.5, -0.5, 0, 0]] * 3))
    e = err_of(doc, data)
    assert "negative" in e.message and e.pointer.endswith("WEIGHTS_0")


def test_joint_index_beyond_skin() -> None:
    doc, data = skin_doc(np.array([[0, 5, 0, 0]] * 3), np.array([[0.5, 0.5, 0, 0]] * 3))
    e = err_of(doc, data)
    assert "beyond skin 0 (2 joints)" in e.message and e.pointer.endswith("JOINTS_0")


def test_unorm_weights_dequantized() -> None:
    doc, data = skin_doc(np.array([[0, 1, 0, 0]] * 3), np.array([[255, 0, 0, 0]] * 3), wtype=5121)
    d = load(doc, data)
    np.testing.assert_array_equal(d.meshes[0].primitives[0].weights[:, 0], 1.0)


# --------------------------------------------------------------------------------------------------- graph


def test_self_parent() -> None:
    doc, data = triangle_doc()
    doc["nodes"][0]["children"] = [0]
    e = err_of(doc, data)
    assert e.pointer == "/nodes/0/children/0" and "itself" in e.message


def test_cycle() -> None:
    doc, data = triangle_doc()
    doc["nodes"] += [{"children": [2]}, {"children": [1]}]
    e = err_of(doc, data)
    assert "cycle" in e.message and e.pointer in ("/nodes/1", "/nodes/2")


def test_two_parents() -> None:
    doc, data = triangle_doc()
    doc["nodes"] += [{"children": [0]}, {"children": [0]}]
    doc["scenes"][0]["nodes"] = [1, 2]
    e = err_of(doc, data)
    assert "two parents" in e.message and e.pointer == "/nodes/2/children/0"


def test_scene_root_with_parent() -> None:
    doc, data = triangle_doc()
    doc["nodes"].append({"children": [0]})
    assert err_of(doc, data).pointer == "/scenes/0/nodes/0"


def test_100k_deep_chain_iterative_with_depth_cap() -> None:
    n = 100_000
    doc, data = triangle_doc()
    doc["nodes"] = [{"children": [i + 1]} for i in range(n - 1)] + [{"mesh": 0}]
    raw = glb(doc, data)
    t = time.perf_counter()
    with pytest.raises(InputFileError) as ei:
        read_gltf(raw)
    assert "deeper than 1024" in ei.value.message and ei.value.pointer == "/nodes/1025"
    # raising the cap: the iterative walk handles the whole chain (no recursion)
    d = read_gltf(raw, max_depth=n)
    w = d.world_matrices()
    assert w.shape == (n, 4, 4) and d.order[-1] == n - 1
    assert time.perf_counter() - t < 30


# ----------------------------------------------------------------------------------------------------- URIs


def external(tmp_path: Path, uri: str) -> Path:
    doc, _data = triangle_doc()
    doc["buffers"][0]["uri"] = uri
    model = tmp_path / "model"
    model.mkdir(exist_ok=True)
    p = model / "m.gltf"
    p.write_text(json.dumps(doc))
    return p


@pytest.mark.parametrize(
    "uri",
    ["../secret.bin", "sub/../../secret.bin", "/etc/passwd", "file:///etc/passwd", "http://example.com/a.bin",
     "..%2Fsecret.bin", "%2E%2E/secret.bin", "..\\secret.bin", "C:/secret.bin", "//host/share/a.bin"],
)
def test_uri_escapes_refused(tmp_path: Path, uri: str) -> None:
    _doc, data = triangle_doc()
    (tmp_path / "secret.bin").write_bytes(data)
    p = external(tmp_path, uri)
    with pytest.raises(InputFileError) as ei:
        read_gltf(p)
    assert ei.value.pointer == "/buffers/0/uri" and "refused URI" in ei.value.message


def test_symlink_out_of_folder_refused(tmp_path: Path) -> None:
    _, data = triangle_doc()
    (tmp_path / "secret.bin").write_bytes(data)
    p = external(tmp_path, "link.bin")
    os.symlink(tmp_path / "secret.bin", p.parent / "link.bin")
    with pytest.raises(InputFileError) as ei:
        read_gltf(p)
    assert "outside" in ei.value.message


def test_dotted_names_and_subfolders_load(tmp_path: Path) -> None:
    _, data = triangle_doc()
    p = external(tmp_path, "A..B.bin")
    (p.parent / "A..B.bin").write_bytes(data)
    want = np.frombuffer(data, dtype="<f4").reshape(3, 3)
    np.testing.assert_array_equal(read_gltf(p).meshes[0].primitives[0].positions, want)
    p = external(tmp_path, "sub%20dir/x.bin")
    (p.parent / "sub dir").mkdir()
    (p.parent / "sub dir" / "x.bin").write_bytes(data)
    np.testing.assert_array_equal(read_gltf(p).meshes[0].primitives[0].positions, want)


def test_external_file_shorter_than_bytelength(tmp_path: Path) -> None:
    _, data = triangle_doc()
    p = external(tmp_path, "short.bin")
    (p.parent / "short.bin").write_bytes(data[:20])
    with pytest.raises(InputFileError) as ei:
        read_gltf(p)
    assert ei.value.pointer == "/buffers/0/byteLength"


def test_mutated_files_never_crash() -> None:
    """Random byte flips and truncations of real files: each loads or raises InputFileError, nothing else."""
    from _helpers import DATA

    rng = np.random.default_rng(4)
    srcs = [DATA / "gltf" / "RiggedSimple" / "glTF-Binary" / "RiggedSimple.glb",
            DATA / "gltf" / "InterpolationTest" / "glTF-Binary" / "InterpolationTest.glb"]
    for src in srcs:
        raw = src.read_bytes()
        jlen = struct.unpack_from("<I", raw, 12)[0]
        for k in range(150):
            b = bytearray(raw)
            if k % 5 == 0:
                b = b[: int(rng.integers(0, len(b)))]
            else:
                # mostly inside the JSON chunk, where structure lives
                hi = 20 + jlen if k % 2 else len(b)
                for pos in rng.integers(0, hi, int(rng.integers(1, 4))):
                    b[pos] = int(rng.integers(0, 256))
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                try:
                    read_gltf(bytes(b))
                except InputFileError:
                    pass


def test_mutated_json_fields_never_crash() -> None:
    """Type confusion in every field of a valid document: InputFileError (or a clean load), never another error."""
    doc, data = anim_doc([0.0, 1.0], np.array([[0, 0, 0, 1.0], [0, 0, 1.0, 0]]))
    paths: list[tuple[Any, ...]] = []

    def walk(x: Any, path: tuple[Any, ...]) -> None:
        paths.append(path)
        if isinstance(x, dict):
            for k, v in x.items():
                walk(v, (*path, k))
        elif isinstance(x, list):
            for i, v in enumerate(x):
                walk(v, (*path, i))

    walk(doc, ())
    for path in paths[1:]:
        for bad in (None, -1, 2**70, 1.5, "x", [], {}, True, [0] * 17):
            d = copy.deepcopy(doc)
            tgt = d
            for k in path[:-1]:
                tgt = tgt[k]
            tgt[path[-1]] = bad
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                try:
                    load(d, data)
                except InputFileError:
                    pass
