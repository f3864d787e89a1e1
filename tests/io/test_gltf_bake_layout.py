"""`animkit bake` on glTF: the .npz keys and shapes exactly as issue #4 states, derived here from the raw file (GLB
JSON chunk parsed by hand, not by animkit's reader), for a skinned model whose mesh node has a parent transform
(CesiumMan, RiggedFigure: node transform ignored per spec) and a morphed, unskinned one (AnimatedMorphCube: the
node's world transform applies)."""

from __future__ import annotations

import json
import struct
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal
from scipy.spatial.transform import Rotation

from _helpers import DATA, SHARED
from animkit.cli.main import main
from animkit.io.gltf import read_gltf

G = DATA / "gltf"
MODELS = {
    "CesiumMan": SHARED / "gltf" / "CesiumMan" / "glTF-Binary" / "CesiumMan.glb",
    "AnimatedMorphCube": G / "AnimatedMorphCube" / "glTF-Binary" / "AnimatedMorphCube.glb",
    "RiggedFigure": G / "RiggedFigure" / "glTF-Binary" / "RiggedFigure.glb",
}


def raw_json(path: Path) -> dict[str, Any]:
    b = path.read_bytes()
    n, kind = struct.unpack("<II", b[12:20])
    assert kind == 0x4E4F534A
    return json.loads(b[20:20 + n])


def raw_local(node: dict[str, Any]) -> np.ndarray:
    if "matrix" in node:
        return np.array(node["matrix"], dtype=float).reshape(4, 4).T  # column-major in the file
    m = np.eye(4)
    r = Rotation.from_quat(node.get("rotation", [0, 0, 0, 1])).as_matrix()
    m[:3, :3] = r * np.array(node.get("scale", [1, 1, 1]), dtype=float)
    m[:3, 3] = node.get("translation", [0, 0, 0])
    return m


def expected_layout(j: dict[str, Any], n_times: int) -> dict[str, tuple[int, ...]]:
    nodes = j["nodes"]
    out: dict[str, tuple[int, ...]] = {"times": (n_times,), "node_names": (len(nodes),),
                                       "node_world": (n_times, len(nodes), 4, 4)}
    for i, nd in enumerate(nodes):
        if "mesh" not in nd:
            continue
        for k, prim in enumerate(j["meshes"][nd["mesh"]]["primitives"]):
            if "skin" in nd or prim.get("targets"):
                v = j["accessors"][prim["attributes"]["POSITION"]]["count"]
                out[f"vertices_n{i}_p{k}"] = (n_times, v, 3)
    return out


def bake_cli(tmp_path: Path, path: Path, *opts: str) -> dict[str, np.ndarray]:
    out = tmp_path / f"{path.stem}.npz"
    try:
        main(["bake", str(path), "--out", str(out), "--matrices", *opts])
    except SystemExit as e:
        assert not e.code, e.code
    with np.load(out) as z:
        return {k: z[k] for k in z.files}


@pytest.mark.parametrize("name", list(MODELS))
def test_bake_npz_keys_and_shapes_exactly(tmp_path: Path, name: str) -> None:
    path = MODELS[name]
    if not path.exists():
        pytest.skip(f"{name} is not in ../shared")
    j = raw_json(path)
    z = bake_cli(tmp_path, path, "--times", "0,0.5,1.0")
    want = expected_layout(j, 3)
    assert {k: v.shape for k, v in z.items()} == want
    assert_array_equal(z["times"], [0.0, 0.5, 1.0])
    assert list(z["node_names"]) == [nd.get("name", f"node_{i}") for i, nd in enumerate(j["nodes"])]
    assert z["node_world"].dtype == np.float64 and np.isfinite(z["node_world"]).all()
    # row-major world matrices, translation in [..., :3, 3]: a node's world = parent's world @ its local
    parent = {c: p for p, nd in enumerate(j["nodes"]) for c in nd.get("children", [])}
    animated = {ch["target"].get("node") for a in j.get("animations", []) for ch in a["channels"]}
    w = z["node_world"]
    for i, nd in enumerate(j["nodes"]):
        if i in animated:
            continue
        loc = raw_local(nd)
        want_w = w[:, parent[i]] @ loc if i in parent else np.broadcast_to(loc, (3, 4, 4))
        assert_allclose(w[:, i], want_w, atol=1e-6)
    assert_allclose(w[..., 3, :], np.broadcast_to([0, 0, 0, 1.0], (*w.shape[:-2], 4)), atol=0)
    # --fps: 0, 1/fps, ... and the last key
    z = bake_cli(tmp_path, path, "--fps", "10")
    t = z["times"]
    assert t[0] == 0 and np.allclose(np.diff(t)[:-1], 0.1)
    assert {k: v.shape for k, v in z.items()} == expected_layout(j, t.size)


def test_morphed_unskinned_vertices_get_the_node_world_transform(tmp_path: Path) -> None:
    path = MODELS["AnimatedMorphCube"]
    j = raw_json(path)
    z = bake_cli(tmp_path, path, "--times", "0,0.9,1.7,100")
    doc = read_gltf(path)  # only for the accessor arrays
    prim = doc.meshes[0].primitives[0]
    s = doc.animations[0].samplers[0]
    assert s.interpolation == "LINEAR"
    keys, vals = s.input, s.output.reshape(s.input.size, -1)
    times = np.array([0, 0.9, 1.7, 100.0])
    w = np.stack([np.interp(times, keys, vals[:, m]) for m in range(vals.shape[1])], axis=1)  # clamps outside
    morphed = prim.positions[None] + np.einsum("tm,mvc->tvc", w, prim.morph_positions)
    world = raw_local(j["nodes"][0])  # rotation + scale 100 of the mesh node (a root)
    want = morphed @ world[:3, :3].T + world[:3, 3]
    assert_allclose(z["vertices_n0_p0"], want, atol=1e-9 * 100)
    # the node transform matters here (scale 100): without it the answer would be 100 times smaller
    assert np.abs(z["vertices_n0_p0"]).max() > 50 * np.abs(morphed).max()


@pytest.mark.parametrize("name", ["CesiumMan", "RiggedFigure"])
def test_skinned_mesh_node_transform_is_ignored(tmp_path: Path, name: str) -> None:
    """Per spec, skinned vertices = sum_j w_j world(joint_j) IBM_j v; the mesh node's own world (here a non-identity
    Z_UP parent matrix) is not applied."""
    path = MODELS[name]
    if not path.exists():
        pytest.skip(f"{name} is not in ../shared")
    j = raw_json(path)
    z = bake_cli(tmp_path, path, "--times", "0.25")
    doc = read_gltf(path)
    mesh_node = next(i for i, nd in enumerate(j["nodes"]) if "skin" in nd)
    assert not np.allclose(z["node_world"][0, mesh_node], np.eye(4))  # the rule is tested, not trivially true
    skin = doc.skins[j["nodes"][mesh_node]["skin"]]
    prim = doc.meshes[j["nodes"][mesh_node]["mesh"]].primitives[0]
    wj = z["node_world"][0][skin.joints] @ skin.inverse_bind_matrices  # (J, 4, 4)
    blend = np.einsum("vk,vkij->vij", prim.weights, wj[prim.joints])
    want = np.einsum("vij,vj->vi", blend[:, :3, :3], prim.positions) + blend[:, :3, 3]
    assert_allclose(z[f"vertices_n{mesh_node}_p0"][0], want, atol=1e-9)


def test_bake_counts_deformed_vertices_in_its_size_bound() -> None:
    """600k times on RiggedFigure: node_world alone is 1.6 GiB (under the 4 GiB bound) but the 370 deformed
    vertices add 5 GiB more; refused before allocating (only the world matrices were counted before)."""
    import tracemalloc

    from animkit.errors import InvalidInputError
    from animkit.io.gltf import bake

    tracemalloc.start()
    try:
        with pytest.raises(InvalidInputError, match="GiB"):
            bake(MODELS["RiggedFigure"], times=np.zeros(600_000))
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 64 << 20
