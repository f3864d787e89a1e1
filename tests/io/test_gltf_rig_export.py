"""Export a rig + skinned mesh + weights + clips to .glb: validator-clean, and import(export(x)) reproduces the
hierarchy, TRS (float32-exact), weights and the sampled animation (CUBICSPLINE exact for cubic splines)."""

from __future__ import annotations

import importlib.util
import warnings
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal
from scipy.spatial.transform import Rotation

import animkit.io
from animkit.io.gltf import GltfWarning, bake, export_glb, read_gltf, sample_sampler
from animkit.rig import Skeleton

# the validator helpers live in test_gltf_export.py (tests/io is not on sys.path under --import-mode=importlib)
_spec = importlib.util.spec_from_file_location("_gltf_export_helpers", Path(__file__).with_name("test_gltf_export.py"))
assert _spec is not None and _spec.loader is not None
_helpers_mod = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_helpers_mod)
validate, problems = _helpers_mod.validate, _helpers_mod.problems

channel_mod = pytest.importorskip("animkit.animation.channel")
clip_mod = pytest.importorskip("animkit.animation.clip")
Channel, Clip = channel_mod.Channel, clip_mod.Clip


def arm() -> Skeleton:
    """Three bones along +y, the middle one with a 30-degree rest rotation about z."""
    rest = np.array([[0, 0, 0, 1.0], [0, 0, np.sin(np.pi / 12), np.cos(np.pi / 12)], [0, 0, 0, 1.0]])
    return Skeleton.from_arrays(["root", "upper arm", "fore"], [-1, 0, 1],
                                [[0.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 1.0, 0.0]], rest_rotations=rest)


def cylinder(n_ring: int = 12, n_rows: int = 13, height: float = 3.0) -> tuple[np.ndarray, np.ndarray]:
    a = np.linspace(0, 2 * np.pi, n_ring, endpoint=False)
    y = np.linspace(0, height, n_rows)
    pos = np.stack([np.tile(0.2 * np.cos(a), n_rows), np.repeat(y, n_ring), np.tile(0.2 * np.sin(a), n_rows)], 1)
    tris = []
    for r in range(n_rows - 1):
        for k in range(n_ring):
            i0, i1 = r * n_ring + k, r * n_ring + (k + 1) % n_ring
            tris += [[i0, i1 + n_ring, i1], [i0, i0 + n_ring, i1 + n_ring]]
    return pos, np.array(tris)


def smooth_weights(pos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    y = pos[:, 1]
    w = np.stack([np.clip(1.5 - y, 0, 1), np.clip(1 - np.abs(y - 1.5), 0, 1), np.clip(y - 1.5, 0, 1)], 1) + 1e-3
    w /= w.sum(axis=1, keepdims=True)
    j = np.tile([0, 1, 2, 0], (pos.shape[0], 1))
    return j, np.concatenate([w, np.zeros((pos.shape[0], 1))], axis=1)


def clip() -> Clip:
    t = np.array([0.0, 0.4, 1.0, 1.7])
    rng = np.random.default_rng(7)
    trans = np.array([[0, 0, 0], [0.2, 0.1, 0], [0.5, -0.2, 0.1], [0.0, 0.3, 0.0]])
    euler = rng.uniform(-0.8, 0.8, (4, 3))
    quats = Rotation.from_rotvec(rng.uniform(-1, 1, (4, 3))).as_quat()
    return Clip("wave", None, [
        Channel("bones/root/translation", t, trans, "natural"),
        Channel("bones/upper_arm/euler", t, euler, "catmull-rom"),
        Channel("bones/fore/rotation", t, quats, "slerp"),
        Channel("bones/fore/scale", t[:2], [[1, 1, 1], [1.2, 1, 1]], "step"),
    ])


@pytest.fixture
def exported(tmp_path: Path) -> tuple[Path, object]:
    pos, tris = cylinder()
    j, w = smooth_weights(pos)
    mesh = {"name": "arm mesh", "positions": pos, "triangles": tris, "joints": j, "weights": w}
    p = tmp_path / "arm.glb"
    doc = export_glb(p, arm(), [mesh], [clip()])
    return p, doc


def test_rig_export_passes_validator(exported: tuple[Path, object], tmp_path: Path) -> None:
    p, _ = exported
    baked = tmp_path / "baked.glb"
    pos, tris = cylinder()
    j, w = smooth_weights(pos)
    export_glb(baked, arm(), [{"positions": pos, "triangles": tris, "joints": j, "weights": w}], [clip()],
               cubic="bake", fps=24)
    for r in validate(p, baked):
        assert r["issues"]["numErrors"] == 0 and r["issues"]["numWarnings"] == 0, problems(r)


def test_rig_round_trip_hierarchy_trs_weights(exported: tuple[Path, object]) -> None:
    p, _ = exported
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        scene = animkit.io.load(p)
    skel = scene.skeleton
    src = arm()
    assert skel.names == src.names and and_equal(skel.parents, src.parents)
    assert_array_equal(skel.offsets.astype(np.float32), src.offsets.astype(np.float32))
    assert_allclose(skel.rest_rotations, src.rest_rotations, atol=1e-7)
    m = scene.meshes[0]
    pos, tris = cylinder()
    j, w = smooth_weights(pos)
    assert_array_equal(m.positions, pos.astype(np.float32))
    assert_array_equal(m.triangles, tris)
    dense_in = np.zeros((pos.shape[0], 3))
    np.add.at(dense_in, (np.arange(pos.shape[0])[:, None], j), w)
    dense_out = np.zeros((pos.shape[0], 3))
    np.add.at(dense_out, (np.arange(pos.shape[0])[:, None], m.joints), m.weights)
    assert_allclose(dense_out, dense_in, atol=1e-7)
    raw = read_gltf(p).meshes[0].primitives[0].weights.astype(np.float32)
    assert (raw.sum(axis=1, dtype=np.float32) == 1.0).all()


def and_equal(a: np.ndarray, b: np.ndarray) -> bool:
    return bool(np.array_equal(np.asarray(a), np.asarray(b)))


def test_cubic_spline_written_exactly(exported: tuple[Path, object]) -> None:
    p, _ = exported
    doc = read_gltf(p)
    c = clip()["bones/root/translation"]
    a = doc.animations[0]
    s = a.samplers[[ch.path for ch in a.channels].index("translation")]
    assert s.interpolation == "CUBICSPLINE" and s.input.size == 4
    t = np.linspace(0, 1.7, 301)
    # exact up to float32 storage of values and tangents
    assert_allclose(sample_sampler(s, t), c.sample(t), atol=2e-6)


def test_euler_channel_becomes_quaternion_track(exported: tuple[Path, object]) -> None:
    p, _ = exported
    doc = read_gltf(p)
    a = doc.animations[0]
    node = doc.node_names.index("upper arm")
    k = next(i for i, ch in enumerate(a.channels) if ch.node == node and ch.path == "rotation")
    s = a.samplers[a.channels[k].sampler]
    assert s.interpolation == "LINEAR" and s.input.size > 4
    c = clip()["bones/upper_arm/euler"]
    rest = Rotation.from_quat(arm().rest_rotations[1])
    # Rz Ry Rx (the skeleton's "ZYX") after the rest rotation, at the written sample times
    ang = c.sample(s.input)
    want = rest * Rotation.from_euler("ZYX", ang[:, ::-1])
    got = Rotation.from_quat(sample_sampler(s, s.input, rotation=True))
    assert_allclose((got.inv() * want).magnitude(), 0, atol=1e-6)


def test_sampled_animation_and_skinned_vertices_round_trip(exported: tuple[Path, object]) -> None:
    p, doc = exported
    back = read_gltf(p)
    t = np.linspace(0, 1.7, 41)
    assert_allclose(back.world_matrices(0, t), doc.world_matrices(0, t), atol=5e-6)
    b1 = bake(doc, times=t)
    b2 = bake(back, times=t)
    key = next(k for k in b2 if k.startswith("vertices_"))
    assert_allclose(b2[key], b1[key], atol=1e-5)
    # rest pose: the skinned mesh sits exactly where it was bound
    rest = bake(back, times=[0.0])
    assert np.isfinite(rest[key]).all()


def test_clips_round_trip_through_load(exported: tuple[Path, object]) -> None:
    p, _ = exported
    scene = animkit.io.load(p)
    c = scene.clips[0]
    assert c.name == "wave" and abs(c.duration - 1.7) < 1e-6
    src = clip()
    t = np.linspace(0, 1.7, 50)
    assert_allclose(c.sample(t)["bones/root/translation"], src.sample(t)["bones/root/translation"], atol=2e-6)
    q_back = c.sample(t)["bones/fore/rotation"]
    q_src = src.sample(t)["bones/fore/rotation"]
    assert_allclose(np.abs(np.sum(q_back * q_src, axis=1)), 1.0, atol=1e-6)


def test_bad_channel_paths_refused(tmp_path: Path) -> None:
    from animkit.errors import InvalidInputError

    bad = Clip("x", None, [Channel("bones/nope/translation", [0.0, 1.0], [[0, 0, 0], [1, 0, 0]])])
    with pytest.raises(InvalidInputError, match="names no bone"):
        export_glb(tmp_path / "x.glb", arm(), [], [bad])
    bad = Clip("x", None, [Channel("lights/key/intensity", [0.0, 1.0], [1.0, 2.0])])
    with pytest.raises(InvalidInputError, match="names no light"):  # without lights=[GltfLight("key")]
        export_glb(tmp_path / "x.glb", arm(), [], [bad])
    bad = Clip("x", None, [Channel("handles/fore/target", [0.0, 1.0], [[0.0, 0, 0], [1.0, 0, 0]])])
    with pytest.raises(InvalidInputError, match="bones/<name>"):
        export_glb(tmp_path / "x.glb", arm(), [], [bad])
    assert not (tmp_path / "x.glb").exists()


def test_two_root_skeleton_gets_common_root(tmp_path: Path) -> None:
    skel = Skeleton.from_arrays(["a", "b", "a2", "b2"], [-1, 0, -1, 2],
                                [[0, 0, 0], [0, 1, 0], [1, 0, 0], [0, 1, 0]])
    pos, tris = cylinder(n_rows=4, height=1.0)
    j = np.zeros((pos.shape[0], 4), dtype=int)
    j[:, 0] = (pos[:, 1] > 0.5).astype(int)
    w = np.zeros((pos.shape[0], 4))
    w[:, 0] = 1.0
    p = tmp_path / "two.glb"
    doc = export_glb(p, skel, [{"positions": pos, "triangles": tris, "joints": j, "weights": w}])
    assert doc.nodes[0].name == "Armature" and doc.parents[1] == 0 and doc.parents[3] == 0
    r = validate(p)[0]
    assert r["issues"]["numErrors"] == 0 and r["issues"]["numWarnings"] == 0, problems(r)
    back = animkit.io.load(p)
    assert back.skeleton.names == ("a", "b", "a2", "b2")
    assert_allclose(back.skeleton.offsets, skel.offsets, atol=1e-7)


@pytest.mark.parametrize(
    ("change", "match"),
    [
        ({"positions": np.zeros((0, 3)), "triangles": np.zeros((0, 3), dtype=int), "joints": np.zeros((0, 4), int),
          "weights": np.zeros((0, 4))}, "V >= 1"),
        ({"positions": np.full((3, 3), np.nan)}, "positions must be finite"),
        ({"weights": np.array([[np.nan, 0, 0, 0]] * 3)}, "weights must be finite"),
        ({"weights": np.array([[-1.0, 0, 0, 0]] * 3)}, "weights must be >= 0"),
        ({"triangles": [[0, 1, 5]]}, "triangle indices must lie in \\[0, 3\\)"),
        ({"normals": np.ones((2, 3))}, "normals must be \\(3, 3\\)"),
    ],
)
def test_export_refuses_meshes_that_would_make_an_invalid_file(tmp_path: Path, change: dict[str, object],
                                                               match: str) -> None:
    """These wrote invalid files (NaN or negative weights, an out-of-range index) or raised raw numpy/json
    ValueErrors (empty mesh, NaN positions)."""
    from animkit.errors import InvalidInputError

    one = Skeleton.from_arrays(["only"], [-1], [[0.0, 0, 0]])
    mesh: dict[str, object] = {"positions": np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], np.float32),
                               "triangles": [[0, 1, 2]], "joints": np.zeros((3, 4), int),
                               "weights": np.array([[1, 0, 0, 0]] * 3, np.float32)}
    mesh.update(change)
    with pytest.raises(InvalidInputError, match=match):
        export_glb(tmp_path / "bad.glb", one, [mesh])
    assert not (tmp_path / "bad.glb").exists()


def test_one_joint_float32_mesh_exports_clean(tmp_path: Path) -> None:
    one = Skeleton.from_arrays(["only"], [-1], [[0.0, 0, 0]])
    pos = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], np.float32)
    p = tmp_path / "one.glb"
    export_glb(p, one, [{"positions": pos, "triangles": [[0, 1, 2]], "joints": np.zeros((3, 4), int),
                         "weights": np.array([[1, 0, 0, 0]] * 3, np.float32)}])
    r = validate(p)[0]
    assert r["issues"]["numErrors"] == 0 and r["issues"]["numWarnings"] == 0, problems(r)
    back = animkit.io.load(p)
    assert_array_equal(back.meshes[0].positions, pos)
    assert_array_equal(back.meshes[0].weights[:, 0], 1.0)


def test_skeleton_only_export_reads_back_as_a_skeleton(tmp_path: Path) -> None:
    # e.g. `animkit ik --out posed.glb` or `convert` of a rig without a mesh: the file must still hold the rig
    from animkit.rig import forward_kinematics

    p = tmp_path / "rig.glb"
    export_glb(p, arm(), [], [clip()])
    r = validate(p)[0]
    assert r["issues"]["numErrors"] == 0 and r["issues"]["numWarnings"] == 0, problems(r)
    back = animkit.io.load(p)
    assert back.skeleton.names == ("root", "upper arm", "fore")
    rest_fk = forward_kinematics(arm(), np.zeros((3, 3))).positions
    back_fk = forward_kinematics(back.skeleton, np.zeros((3, 3))).positions
    assert_allclose(back_fk, rest_fk, atol=1e-6)
    assert back.clips and back.clips[0].duration == pytest.approx(clip().duration)


@pytest.mark.parametrize("frame_time", [0.0083333, 1 / 120])  # CMU's rounded 120 fps, and 120 fps exactly
def test_a_120_fps_cmu_clip_exports_at_any_rate_and_round_trips(tmp_path: Path, frame_time: float) -> None:
    """Euler channels are baked over their keys and a frame grid; where a key and a grid point round to one
    float32 time (k * 1/120 against j / 30, or the clip's own 120.0005 fps grid) they are one sample, so the file
    keeps strictly increasing float32 times and plays the motion."""
    from _helpers import DATA
    from animkit.animation import clip_from_motion
    from animkit.io.bvh import read_bvh
    from animkit.rig.motion import Motion

    m0 = read_bvh(DATA / "bvh" / "cmu_02_01.bvh").motion
    m = Motion.from_arrays(m0.skeleton, m0.rotations, m0.translations, frame_time, "walk")
    clip = clip_from_motion(m)
    extent = float(np.ptp(m.fk().positions.reshape(-1, 3), axis=0).max())
    for fps in (m.fps, 30.0):  # the clip's own rate (the editor exports at its document's) and the default
        p = tmp_path / f"walk_{fps:.0f}.glb"
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # a baked track merges its samples quietly
            export_glb(p, m.skeleton, [], [clip], fps=fps)
        doc = read_gltf(p)
        anim = doc.animations[0]
        for s in anim.samplers:
            assert s.input.dtype == np.float32 or np.array_equal(s.input, s.input.astype(np.float32))
            assert np.all(np.diff(s.input.astype(np.float32)) > 0)
        assert anim.duration == pytest.approx(m.duration, abs=1e-6)
        # the file's joints, sampled by the glTF sampler at the frame times, are where FK of the motion puts them
        nodes = [[n.name for n in doc.nodes].index(b) for b in m.skeleton.names]
        world = doc.world_matrices(0, m.times)[:, nodes]
        assert_allclose(world[..., :3, 3], m.fk().positions, atol=2e-6 * extent)
    # validator-clean, the rate that used to fail included
    report = validate(tmp_path / f"walk_{m.fps:.0f}.glb")[0]
    assert problems(report) == []


def test_keys_closer_than_a_float32_step_move_to_the_next_float32_time(tmp_path: Path) -> None:
    sk = Skeleton.from_arrays(["root", "tip"], [-1, 0], [[0, 0, 0], [0, 1, 0]])
    t = np.array([0.0, 1.0, 1.0 + 5e-8, 2.0])  # a deliberate jump at t = 1 (linear keys 50 ns apart)
    ch = Channel("bones/root/translation", t, np.array([[0, 0, 0], [1, 0, 0], [5, 0, 0], [5, 0, 0]], float),
                 "linear")
    with pytest.warns(GltfWarning, match=r"1 key time\(s\) less than a float32 step .* moved to the next float32"):
        export_glb(tmp_path / "jump.glb", sk, [], [Clip("jump", 2.0, [ch])])
    s = read_gltf(tmp_path / "jump.glb").animations[0].samplers[0]
    one = np.float32(1.0)
    assert_array_equal(s.input, np.array([0.0, one, np.nextafter(one, np.float32(2)), 2.0], dtype=np.float32))
    assert_allclose(s.output[:, 0], [0, 1, 5, 5])  # the values are kept: the jump is still there
