"""Loading the Khronos sample models: real values against hand-computed spec formulas and independent references."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.spatial.transform import Rotation, Slerp

import animkit.io
from _helpers import DATA, shared_file
from animkit.io.gltf import bake, read_gltf, sample_sampler
from animkit.skinning import SkinWeights, skin

G = DATA / "gltf"
INTERP = G / "InterpolationTest" / "glTF-Binary" / "InterpolationTest.glb"


def model(name: str) -> Path:
    local = sorted((G / name).glob("glTF*/*.gl*")) if (G / name).exists() else []
    if local:
        return local[0]
    folder = shared_file("gltf", name)
    return sorted(folder.glob("glTF*/*.gl*"))[0]


@pytest.mark.parametrize(
    "name",
    ["RiggedSimple", "SimpleSkin", "RiggedFigure", "CesiumMan", "Fox", "InterpolationTest", "AnimatedTriangle",
     "BoxAnimated", "SimpleMorph", "AnimatedMorphCube", "MorphStressTest", "RecursiveSkeletons"],
)
def test_every_sample_loads_cleanly(name: str) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        scene = animkit.io.load(model(name))
    assert scene.format == "gltf"
    doc = scene.extras["document"]
    assert len(scene.meshes) >= 1 and len(doc.animations) >= 1
    # parents before children
    rank = np.empty(len(doc.nodes), dtype=int)
    rank[doc.order] = np.arange(len(doc.nodes))
    par = doc.parents
    assert (rank[par[par >= 0]] < rank[np.nonzero(par >= 0)[0]]).all()


def test_interpolation_test_step_linear_cubic_by_hand() -> None:
    d = read_gltf(INTERP)
    by_name = {a.name: a for a in d.animations}
    # STEP scale: keys (1/24, 1), (5/12, 0.5), (0.875, 1), ...; holds the previous key, clamps before the first
    s = by_name["Step Scale"].samplers[0]
    t = np.array([0.0, 0.2, 0.41666666, 0.6, 1.0, 5.0], dtype=float)
    got = sample_sampler(s, t)[:, 0]
    assert_allclose(got, [1.0, 1.0, 0.5, 0.5, 1.0, 1.0])
    # LINEAR scale between keys 0 and 1: 1 + (0.5 - 1) * u
    s = by_name["Linear Scale"].samplers[0]
    t0, t1 = s.input[0], s.input[1]
    tq = t0 + 0.3 * (t1 - t0)
    assert_allclose(sample_sampler(s, np.array([tq]))[0], [0.85] * 3, rtol=1e-12)
    # CUBICSPLINE scale: spec Hermite with tangents scaled by t_d (here zero tangents: smoothstep)
    s = by_name["CubicSpline Scale"].samplers[0]
    u = 0.3
    h00, h01 = 2 * u**3 - 3 * u**2 + 1, -2 * u**3 + 3 * u**2
    assert_allclose(sample_sampler(s, np.array([tq]))[0], h00 * 1.0 + h01 * 0.5, rtol=1e-12)
    # CUBICSPLINE translation y between keys 1 and 2 (10 -> 6)
    s = by_name["CubicSpline Translation"].samplers[0]
    ta, tb = s.input[1], s.input[2]
    td = tb - ta
    u = 0.25
    want = ((2 * u**3 - 3 * u**2 + 1) * s.output[1] + td * (u**3 - 2 * u**2 + u) * s.out_tangents[1]
            + (-2 * u**3 + 3 * u**2) * s.output[2] + td * (u**3 - u**2) * s.in_tangents[2])
    assert_allclose(sample_sampler(s, np.array([ta + u * td]))[0], want, rtol=1e-12)
    assert_allclose(want[1], 10 + (6 - 10) * (3 * u**2 - 2 * u**3))


def test_cubic_rotation_tangents_scaled_and_normalized() -> None:
    d = read_gltf(INTERP)
    s = next(a for a in d.animations if a.name == "CubicSpline Rotation").samplers[0]
    t = np.linspace(s.input[0], s.input[-1], 37)
    q = sample_sampler(s, t, rotation=True)
    assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-12)
    k, u = 2, 0.6
    td = s.input[k + 1] - s.input[k]
    raw = ((2 * u**3 - 3 * u**2 + 1) * s.output[k] + td * (u**3 - 2 * u**2 + u) * s.out_tangents[k]
           + (-2 * u**3 + 3 * u**2) * s.output[k + 1] + td * (u**3 - u**2) * s.in_tangents[k + 1])
    assert_allclose(sample_sampler(s, np.array([s.input[k] + u * td]), rotation=True)[0],
                    raw / np.linalg.norm(raw), rtol=1e-12)


def test_linear_rotation_is_slerp_like_scipy() -> None:
    d = read_gltf(INTERP)
    s = next(a for a in d.animations if a.name == "Linear Rotation").samplers[0]
    t = np.linspace(s.input[0], s.input[-1], 50)
    got = sample_sampler(s, t, rotation=True)
    ref = Slerp(s.input, Rotation.from_quat(s.output))(t).as_matrix()
    assert_allclose(Rotation.from_quat(got).as_matrix(), ref, atol=1e-9)
    # keys are hit exactly; outside the keys the value clamps
    assert_allclose(sample_sampler(s, s.input, rotation=True), s.output, atol=1e-15)
    assert_allclose(sample_sampler(s, np.array([-1.0, 99.0]), rotation=True), s.output[[0, -1]])


def test_interpolation_world_matrices_follow_channels() -> None:
    d = read_gltf(INTERP)
    ai = [a.name for a in d.animations].index("Linear Translation")
    node = d.animations[ai].channels[0].node
    s = d.animations[ai].samplers[0]
    w = d.world_matrices(ai, [s.input[1]])
    parent = d.parents[node]
    base = np.eye(4) if parent < 0 else d.world_matrices()[parent]
    assert_allclose(w[0, node, :3, 3], (base @ np.r_[s.output[1], 1.0])[:3], atol=1e-12)


def test_fox_clip_names_and_durations() -> None:
    scene = animkit.io.load(G / "Fox" / "glTF-Binary" / "Fox.glb")
    anims = scene.extras["animations"]
    assert [a.name for a in anims] == ["Survey", "Walk", "Run"]
    assert_allclose([a.duration for a in anims], [3.4166667, 0.7083333, 1.1583333], atol=1e-6)
    assert len(scene.skeletons) == 1 and scene.skeleton.n_bones == 24
    mesh = scene.meshes[0]
    assert mesh.positions.shape == (1728, 3) and mesh.joints.shape == (1728, 4)
    assert_allclose(mesh.weights.sum(axis=1), 1.0, atol=1e-12)


def skin_reference(doc, node: int, prim: int, t: float, ai: int = 0) -> np.ndarray:
    """Per-vertex loop of the spec's skinning formula (slow, independent of the library's kernel)."""
    world = doc.world_matrices(ai, [t])[0]
    nd = doc.nodes[node]
    skin = doc.skins[nd.skin]
    pr = doc.meshes[nd.mesh].primitives[prim]
    out = np.zeros_like(pr.positions)
    for v in range(pr.positions.shape[0]):
        m = np.zeros((4, 4))
        for j, w in zip(pr.joints[v], pr.weights[v]):
            m += w * world[skin.joints[j]] @ skin.inverse_bind_matrices[j]
        out[v] = (m @ np.r_[pr.positions[v], 1.0])[:3]
    return out


def test_cesium_man_skinned_bounds_and_reference() -> None:
    path = model("CesiumMan")
    doc = read_gltf(path)
    b = bake(doc, times=[0.0, 1.0])
    v = b["vertices_n2_p0"]
    assert v.shape == (2, 3273, 3)
    # Y-up after the Z_UP root: a 1.45 m tall man standing on y = 0 (the mesh node's transform is ignored)
    assert_allclose(v[0].min(axis=0)[1], -0.0106, atol=2e-3)
    assert_allclose(v[0].max(axis=0)[1], 1.447, atol=2e-3)
    assert_allclose(v[1], skin_reference(doc, 2, 0, 1.0), atol=1e-10)


def test_simple_skin_external_bin_and_embedded_agree() -> None:
    a = read_gltf(G / "SimpleSkin" / "glTF" / "SimpleSkin.gltf")
    b = read_gltf(G / "SimpleSkin" / "glTF-Embedded" / "SimpleSkin.gltf")
    assert_allclose(a.meshes[0].primitives[0].positions, b.meshes[0].primitives[0].positions)
    ba, bb = bake(a, times=[0.0, 2.5]), bake(b, times=[0.0, 2.5])
    assert_allclose(ba["vertices_n0_p0"], bb["vertices_n0_p0"])
    # SimpleSkin: the second joint rotates the top of the strip about z; bottom row stays at y = 0
    v = ba["vertices_n0_p0"][1]
    assert_allclose(v[:2, 1], 0.0, atol=1e-12)
    assert_allclose(v, skin_reference(a, 0, 0, 2.5), atol=1e-12)


def test_simple_morph_base_plus_weighted_deltas() -> None:
    d = read_gltf(G / "SimpleMorph" / "glTF-Embedded" / "SimpleMorph.gltf")
    pr = d.meshes[0].primitives[0]
    s = d.animations[0].samplers[0]
    t = 0.5 * (s.input[0] + s.input[1])
    w = 0.5 * (s.output[0] + s.output[1])
    got = bake(d, times=[t])["vertices_n0_p0"][0]
    want = pr.positions + w[0] * pr.morph_positions[0] + w[1] * pr.morph_positions[1]
    world = d.world_matrices()[0]
    assert_allclose(got, want @ world[:3, :3].T + world[:3, 3], atol=1e-12)


def test_recursive_skeletons_84_skins() -> None:
    scene = animkit.io.load(model("RecursiveSkeletons"))
    doc = scene.extras["document"]
    assert len(doc.skins) == 84 and len(scene.skeletons) == 84


def test_brainstem_59_primitives_local_only() -> None:
    path = shared_file("gltf", "BrainStem", "glTF-Binary", "BrainStem.glb")
    doc = read_gltf(path)
    assert sum(len(m.primitives) for m in doc.meshes) == 59
    b = bake(doc, times=[1.0])
    assert sum(k.startswith("vertices_") for k in b) == 59
    assert all(np.isfinite(v).all() for v in b.values() if v.dtype.kind == "f")
    # one skinned primitive against the library's LBS kernel fed the spec's joint matrices (World(joint) IBM)
    node = next(i for i, n in enumerate(doc.nodes) if n.skin is not None and n.mesh is not None)
    nd = doc.nodes[node]
    sk = doc.skins[nd.skin]
    pr = doc.meshes[nd.mesh].primitives[3]
    world = doc.world_matrices(0, [1.0])[0]
    mats = world[list(sk.joints)] @ sk.inverse_bind_matrices
    w = SkinWeights(pr.joints.astype(np.int32), pr.weights, len(sk.joints))
    assert_allclose(b[f"vertices_n{node}_p3"][0], skin(pr.positions, w, mats), atol=1e-9)
    assert_allclose(b[f"vertices_n{node}_p3"][0], skin_reference(doc, node, 3, 1.0), atol=1e-9)
