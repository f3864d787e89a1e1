"""glTF files that used to load in silence: each is now an InputFileError naming the field (JSON pointer or byte
offset) or a GltfWarning where glTF 2.0 makes the case recoverable (rules and spec sections in docs/gltf.md).

Files are built here from the Khronos samples in tests/data (SimpleSkin: embedded data: URIs; RiggedSimple: GLB).
"""

from __future__ import annotations

import base64
import copy
import json
import struct
import warnings
from typing import Any

import numpy as np
import pytest

from _helpers import DATA
from animkit.errors import InputFileError
from animkit.io.gltf import GltfWarning, read_gltf

SIMPLE_SKIN = DATA / "gltf" / "SimpleSkin" / "glTF-Embedded" / "SimpleSkin.gltf"
RIGGED_SIMPLE = DATA / "gltf" / "RiggedSimple" / "glTF-Binary" / "RiggedSimple.glb"
JSON_T, BIN_T = 0x4E4F534A, 0x004E4942


def skin_doc() -> dict[str, Any]:
    return json.loads(SIMPLE_SKIN.read_text(encoding="utf-8"))


def buffer_bytes(doc: dict[str, Any], i: int) -> bytearray:
    uri = doc["buffers"][i]["uri"]
    return bytearray(base64.b64decode(uri.split(",", 1)[1]))


def joints_weights(jw: bytearray) -> tuple[np.ndarray, np.ndarray]:
    """SimpleSkin's buffer 1: JOINTS_0 (u16 VEC4, byteStride 16) then WEIGHTS_0 (f32 VEC4) from byte 160."""
    j = np.frombuffer(bytes(jw[:160]), dtype="<u2").reshape(10, 8)[:, :4].copy()
    w = np.frombuffer(bytes(jw[160:320]), dtype="<f4").reshape(10, 4).copy()
    return j, w


def put_joints_weights(jw: bytearray, j: np.ndarray, w: np.ndarray) -> None:
    rows = np.frombuffer(bytes(jw[:160]), dtype="<u2").reshape(10, 8).copy()
    rows[:, :4] = j
    jw[:160] = rows.tobytes()
    jw[160:320] = np.asarray(w, dtype="<f4").tobytes()


def set_buffer(doc: dict[str, Any], i: int, data: bytes) -> None:
    doc["buffers"][i]["uri"] = "data:application/gltf-buffer;base64," + base64.b64encode(bytes(data)).decode()


def read_text(text: str | bytes) -> Any:
    return read_gltf(text.encode("utf-8") if isinstance(text, str) else text)


def read_doc(doc: dict[str, Any]) -> Any:
    return read_text(json.dumps(doc))


def no_warnings(fn: Any, *args: Any) -> Any:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        return fn(*args)


def chunks(raw: bytes) -> list[tuple[int, bytes]]:
    out, pos = [], 12
    while pos < len(raw):
        n, t = struct.unpack_from("<II", raw, pos)
        out.append((t, raw[pos + 8: pos + 8 + n]))
        pos += 8 + n
    return out


def assemble(parts: list[tuple[int, bytes]]) -> bytes:
    body = b"".join(struct.pack("<II", len(d), t) + d for t, d in parts)
    return struct.pack("<III", 0x46546C67, 2, 12 + len(body)) + body


def test_samples_load_without_warnings() -> None:
    no_warnings(read_gltf, SIMPLE_SKIN)
    no_warnings(read_gltf, RIGGED_SIMPLE)
    no_warnings(read_doc, skin_doc())


# ------------------------------------------------------------------------------ animation targets used twice


def test_two_channels_on_one_node_path_refused() -> None:
    doc = skin_doc()
    doc["animations"][0]["channels"].append({"sampler": 0, "target": {"node": 2, "path": "rotation"}})
    with pytest.raises(InputFileError) as ei:
        read_doc(doc)
    e = ei.value
    assert e.pointer == "/animations/0/channels/1/target"
    assert "channels 0 and 1" in e.message and "rotation of node 2" in e.message


def test_same_target_in_two_animations_and_other_paths_are_fine() -> None:
    doc = skin_doc()
    doc["animations"].append(copy.deepcopy(doc["animations"][0]))
    d = no_warnings(read_doc, doc)
    assert len(d.animations) == 2
    # another path of the same node in the same animation is legal
    doc = skin_doc()
    acc = doc["accessors"]
    inp = doc["animations"][0]["samplers"][0]["input"]
    n = acc[inp]["count"]
    t = np.zeros((n, 3), dtype="<f4")
    t[:, 1] = 1.0
    buf = bytes(t.tobytes())
    doc["buffers"].append({"byteLength": len(buf), "uri": "data:application/octet-stream;base64,"
                           + base64.b64encode(buf).decode()})
    doc["bufferViews"].append({"buffer": len(doc["buffers"]) - 1, "byteLength": len(buf)})
    acc.append({"bufferView": len(doc["bufferViews"]) - 1, "componentType": 5126, "count": n, "type": "VEC3"})
    doc["animations"][0]["samplers"].append({"input": inp, "output": len(acc) - 1})
    doc["animations"][0]["channels"].append({"sampler": 1, "target": {"node": 2, "path": "translation"}})
    d = no_warnings(read_doc, doc)
    assert {(c.node, c.path) for c in d.animations[0].channels} == {(2, "rotation"), (2, "translation")}


# ------------------------------------------------------------------------------------- inverse bind matrices


def _ibm_doc(matrix_1: np.ndarray) -> dict[str, Any]:
    """SimpleSkin with the inverse bind matrix of joint 1 replaced (row-major in, column-major in the file)."""
    doc = skin_doc()
    view = doc["bufferViews"][doc["accessors"][doc["skins"][0]["inverseBindMatrices"]]["bufferView"]]
    assert view["buffer"] == 2 and view.get("byteOffset", 0) == 0
    data = buffer_bytes(doc, 2)
    data[64:128] = np.asarray(matrix_1, dtype="<f4").T.tobytes()
    set_buffer(doc, 2, data)
    return doc


def test_singular_inverse_bind_matrix_on_a_weighted_joint_refused() -> None:
    d = read_gltf(SIMPLE_SKIN)
    pr = d.meshes[0].primitives[0]
    assert ((pr.joints == 1) & (pr.weights > 0)).any()  # joint 1 skins vertices
    flat = np.diag([1.0, 0.0, 1.0, 1.0])  # scale y to 0: rank 2
    with pytest.raises(InputFileError) as ei:
        read_doc(_ibm_doc(flat))
    e = ei.value
    assert e.pointer == f"/accessors/{skin_doc()['skins'][0]['inverseBindMatrices']}"
    assert "inverse bind matrix 1" in e.message and "singular" in e.message and "weight" in e.message
    zero = np.zeros((4, 4))
    zero[3, 3] = 1.0
    with pytest.raises(InputFileError, match="singular"):
        read_doc(_ibm_doc(zero))


def test_singular_inverse_bind_matrix_on_an_unweighted_joint_warns() -> None:
    doc = _ibm_doc(np.diag([1.0, 0.0, 1.0, 1.0]))
    # every vertex weighted to joint 0 only: the singular matrix of joint 1 skins nothing
    jw = buffer_bytes(doc, 1)
    w = np.zeros((10, 4), dtype="<f4")
    w[:, 0] = 1.0
    put_joints_weights(jw, np.zeros((10, 4), dtype="<u2"), w)
    set_buffer(doc, 1, jw)
    with pytest.warns(GltfWarning, match=r"singular inverse bind matri.*joint 1.*skin nothing"):
        d = read_doc(doc)
    assert np.isclose(d.skins[0].inverse_bind_matrices[1, 1, 1], 0.0)


def test_inverse_bind_matrix_with_projective_last_row_refused() -> None:
    m = np.eye(4)
    m[3] = (0.0, 0.5, 0.0, 1.0)
    with pytest.raises(InputFileError, match=r"last row .*0, 0, 0, 1") as ei:
        read_doc(_ibm_doc(m))
    assert ei.value.pointer == "/accessors/4"


def test_nearly_singular_but_regular_inverse_bind_matrix_loads() -> None:
    # a centimetre rig: uniform scale 0.01 is far from singular (condition number 1)
    m = np.diag([0.01, 0.01, 0.01, 1.0])
    m[:3, 3] = (0.0, -0.01, 0.0)
    d = no_warnings(read_doc, _ibm_doc(m))
    np.testing.assert_allclose(d.skins[0].inverse_bind_matrices[1], m, rtol=1e-6)


# ---------------------------------------------------------------------------- a joint listed twice per vertex


def test_vertex_listing_a_joint_twice_warns_and_sums_the_weights() -> None:
    doc = skin_doc()
    jw = buffer_bytes(doc, 1)
    j, w = joints_weights(jw)
    j[4] = (0, 1, 0, 1)
    w[4] = (0.25, 0.125, 0.5, 0.125)  # joint 0: 0.75 in two entries, joint 1: 0.25 in two
    j[5] = (1, 1, 1, 0)
    w[5] = (0.5, 0.25, 0.25, 0.0)  # three entries of joint 1; the zero-weight joint 0 is not a repeat
    put_joints_weights(jw, j, w)
    set_buffer(doc, 1, jw)
    dense_file = np.zeros((10, 2))
    np.add.at(dense_file, (np.arange(10)[:, None], j), w)  # what linear blend skinning of the file means
    with pytest.warns(GltfWarning, match=r"2 vertices list a joint twice.*vertex 4: joints \[0, 1, 0, 1\]") as rec:
        d = read_doc(doc)
    assert any("/meshes/0/primitives/0/attributes" in str(r.message) for r in rec)
    pr = d.meshes[0].primitives[0]
    np.testing.assert_allclose(pr.weights[4], [0.75, 0.25, 0.0, 0.0], atol=1e-7)
    np.testing.assert_array_equal(pr.joints[4], [0, 1, 0, 0])
    np.testing.assert_allclose(pr.weights[5], [1.0, 0.0, 0.0, 0.0], atol=1e-7)
    dense_read = np.zeros((10, 2))
    np.add.at(dense_read, (np.arange(10)[:, None], pr.joints), pr.weights)
    np.testing.assert_allclose(dense_read, dense_file, atol=1e-7)  # same skin, one influence per joint
    live = pr.weights > 0
    for row, m in zip(pr.joints, live):
        assert len(set(row[m].tolist())) == int(m.sum())


def test_repeated_joint_with_zero_weight_is_not_a_repeat() -> None:
    # unused slots (weight 0) SHOULD hold joint 0: a vertex [0, 0, 0, 0] / [1, 0, 0, 0] is fine
    d = no_warnings(read_gltf, SIMPLE_SKIN)
    assert (d.meshes[0].primitives[0].joints == 0).sum() > 10


# --------------------------------------------------------------------------------------------------- GLB chunks


def test_second_bin_chunk_refused() -> None:
    raw = RIGGED_SIMPLE.read_bytes()
    parts = chunks(raw)
    assert [t for t, _ in parts] == [JSON_T, BIN_T]
    evil = assemble([*parts, (BIN_T, b"\0" * 16)])
    with pytest.raises(InputFileError, match="second BIN chunk") as ei:
        read_text(evil)
    assert ei.value.offset == len(raw)  # the extra chunk's header


def test_bin_chunk_after_an_unknown_chunk_refused_and_unknown_chunks_ignored() -> None:
    parts = chunks(RIGGED_SIMPLE.read_bytes())
    unknown = (0x12345678, b"abcd")
    evil = assemble([parts[0], unknown, parts[1]])
    with pytest.raises(InputFileError, match="BIN chunk as chunk 3") as ei:
        read_text(evil)
    assert ei.value.offset == 12 + 8 + len(parts[0][1]) + 8 + 4
    # an unknown chunk after the BIN chunk MUST be ignored (glTF 2.0 "Chunks")
    d = no_warnings(read_text, assemble([*parts, unknown]))
    assert len(d.skins) == 1


# ------------------------------------------------------------------------------------------------ JSON encoding


def test_utf8_bom_warns_and_is_ignored() -> None:
    text = SIMPLE_SKIN.read_text(encoding="utf-8")
    ref = read_text(text)
    with pytest.warns(GltfWarning, match=r"\(byte 0\): the JSON starts with a UTF-8 byte order mark"):
        d = read_text(b"\xef\xbb\xbf" + text.encode())
    np.testing.assert_array_equal(d.meshes[0].primitives[0].positions, ref.meshes[0].primitives[0].positions)
    parts = chunks(RIGGED_SIMPLE.read_bytes())
    js = b"\xef\xbb\xbf" + parts[0][1].rstrip(b" ")
    js += b" " * (-len(js) % 4)
    with pytest.warns(GltfWarning, match=r"\(byte 20\).*byte order mark"):
        d = read_text(assemble([(JSON_T, js), parts[1]]))
    assert len(d.skins) == 1


def test_duplicate_keys_warn_with_their_pointers_and_the_last_value_wins() -> None:
    text = SIMPLE_SKIN.read_text(encoding="utf-8")
    doc = json.loads(text)
    assert doc["nodes"][2]["translation"] == [0.0, 1.0, 0.0]
    # node 2 gets a second "translation" (its last value wins), the root a second "scene", extras a key with '/'
    raw = json.dumps(doc)
    node2 = json.dumps(doc["nodes"][2])
    assert raw.count(node2) == 1
    raw = raw.replace(node2, node2[:-1] + ', "translation": [0.0, 3.0, 0.0]}')
    raw = raw[:-1] + ', "scene": 0, "extras": {"a/b~": 1, "a/b~": 2}}'
    with pytest.warns(GltfWarning) as rec:
        d = read_text(raw)
    msgs = [str(r.message) for r in rec if "repeated" in str(r.message)]
    assert len(msgs) == 1
    assert "3 JSON key(s) repeated in one object" in msgs[0]
    for ptr in ("/nodes/2/translation", "/scene", "/extras/a~1b~0"):
        assert ptr in msgs[0]
    np.testing.assert_allclose(d.nodes[2].translation, [0.0, 3.0, 0.0])


# ------------------------------------------------------------------------------------------ data: URI media type


@pytest.mark.parametrize("media", ["image/png", "text/plain", "", "application/json", "application/octet-stream2"])
def test_data_uri_with_a_non_buffer_media_type_refused(media: str) -> None:
    doc = skin_doc()
    payload = doc["buffers"][0]["uri"].split(",", 1)[1]
    doc["buffers"][0]["uri"] = f"data:{media};base64,{payload}"
    with pytest.raises(InputFileError, match="media type") as ei:
        read_doc(doc)
    assert ei.value.pointer == "/buffers/0/uri"


@pytest.mark.parametrize("media", ["application/octet-stream", "application/gltf-buffer",
                                   "Application/Octet-Stream", "application/octet-stream;name=a.bin"])
def test_data_uri_with_a_buffer_media_type_loads(media: str) -> None:
    doc = skin_doc()
    payload = doc["buffers"][0]["uri"].split(",", 1)[1]
    doc["buffers"][0]["uri"] = f"data:{media};base64,{payload}"
    d = no_warnings(read_doc, doc)
    assert d.meshes[0].primitives[0].triangles.shape == (8, 3)


def test_signalling_nan_is_refused_without_a_numpy_warning() -> None:
    # found by fuzz/run.py: the float32 -> float64 cast of a signalling NaN raised numpy's RuntimeWarning
    # ("invalid value encountered in cast") before the reader's own check
    raw = (DATA / "fuzz" / "gltf" / "snan-position.glb").read_bytes()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(InputFileError, match="non-finite") as ei:
            read_text(raw)
    assert ei.value.pointer == "/accessors/2"
