"""Memory in proportion to the file (issue #11): a legal glTF of under 1 KB whose animation ends at t = 333,333 s
made ``animkit info`` peak at 1.9 GB (one node) or die with a raw numpy MemoryError (40 nodes), because loading
sampled every animation at 30 fps over every node.  Loading now samples nothing; the commands that sample over
the whole animation refuse, before allocating, more than ``MAX_SAMPLE_BYTES`` with a message naming the size and
the option that asks for less, and work with a bounded peak when asked for less."""

from __future__ import annotations

import base64
import json
import tracemalloc
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.spatial.transform import Rotation, Slerp

from _helpers import DATA
from _helpers import run_cli_captured as run
from animkit.errors import InvalidInputError

END = 333_333.0
SIMPLE_SKIN = DATA / "gltf" / "SimpleSkin" / "glTF-Embedded" / "SimpleSkin.gltf"
MIB = 1 << 20


def _buffer(data: bytes) -> dict[str, Any]:
    return {"byteLength": len(data), "uri": "data:application/octet-stream;base64," + base64.b64encode(data).decode()}


def long_gltf(path: Path, n_nodes: int = 1, interpolation: str = "LINEAR", target: str = "translation") -> Path:
    """``n_nodes`` root nodes, all driven by one 2-key sampler whose last key is at END seconds."""
    t = np.array([0.0, END], dtype=np.float32)
    if target == "translation":
        v = np.array([[0, 0, 0], [1, 2, 3]], dtype=np.float32)
    else:  # rotation: identity -> 180 degrees about z
        v = np.array([[0, 0, 0, 1], [0, 0, 1, 0]], dtype=np.float32)
    if interpolation == "CUBICSPLINE":  # (in-tangent, value, out-tangent) per key, zero tangents
        z = np.zeros_like(v[0])
        v = np.array([z, v[0], z, z, v[1], z], dtype=np.float32)
    data = t.tobytes() + v.tobytes()
    doc = {
        "asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": list(range(n_nodes))}],
        "nodes": [{"name": f"n{i}"} for i in range(n_nodes)],
        "buffers": [_buffer(data)],
        "bufferViews": [{"buffer": 0, "byteLength": 8}, {"buffer": 0, "byteOffset": 8, "byteLength": len(data) - 8}],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 2, "type": "SCALAR", "min": [0.0], "max": [END]},
            {"bufferView": 1, "componentType": 5126, "count": len(v), "type": "VEC3" if v.shape[1] == 3 else "VEC4"}],
        "animations": [{"name": "long", "samplers": [{"input": 0, "output": 1, "interpolation": interpolation}],
                        "channels": [{"sampler": 0, "target": {"node": i, "path": target}} for i in range(n_nodes)]}],
    }
    path.write_text(json.dumps(doc, separators=(",", ":")))
    return path


def long_skin(path: Path) -> Path:
    """Khronos SimpleSkin with its animation replaced by one slerp from identity to 90 degrees about z on the
    second joint (node 2), keyed at 0 and END seconds."""
    d = json.loads(SIMPLE_SKIN.read_text())
    t = np.array([0.0, END], np.float32)
    q = np.array([[0, 0, 0, 1], [0, 0, np.sqrt(0.5), np.sqrt(0.5)]], np.float32)
    d["buffers"].append(_buffer(t.tobytes() + q.tobytes()))
    b = len(d["buffers"]) - 1
    d["bufferViews"] += [{"buffer": b, "byteLength": 8}, {"buffer": b, "byteOffset": 8, "byteLength": 32}]
    nv = len(d["bufferViews"])
    d["accessors"] += [
        {"bufferView": nv - 2, "componentType": 5126, "count": 2, "type": "SCALAR", "min": [0.0], "max": [END]},
        {"bufferView": nv - 1, "componentType": 5126, "count": 2, "type": "VEC4"}]
    na = len(d["accessors"])
    d["animations"] = [{"name": "long", "samplers": [{"input": na - 2, "output": na - 1}],
                        "channels": [{"sampler": 0, "target": {"node": 2, "path": "rotation"}}]}]
    path.write_text(json.dumps(d))
    return path


@contextmanager
def peak_memory() -> Iterator[Callable[[], int]]:
    """Peak of numpy and Python allocations (tracemalloc) inside the block, in bytes."""
    tracemalloc.start()
    peak = [0]
    try:
        yield lambda: peak[0]
    finally:
        peak[0] = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()


def one_line_error(code: int, err: str) -> None:
    assert code == 1 and err.startswith("animkit: error: ") and err.count("\n") == 1, err
    assert "Traceback" not in err


@pytest.fixture(params=[1, 40], ids=["1-node", "40-nodes"])
def long_file(request: pytest.FixtureRequest, tmp_path: Path) -> Path:
    return long_gltf(tmp_path / f"long{request.param}.gltf", request.param)


# --------------------------------------------------------------------------------------------------- loading


@pytest.mark.parametrize("interpolation,target", [("LINEAR", "translation"), ("STEP", "translation"),
                                                  ("LINEAR", "rotation"), ("CUBICSPLINE", "rotation"),
                                                  ("CUBICSPLINE", "translation")])
@pytest.mark.parametrize("n_nodes", [1, 40])
def test_load_costs_memory_in_proportion_to_the_file(tmp_path: Path, n_nodes: int, interpolation: str,
                                                     target: str) -> None:
    """Was 1.9 GB (1 node) and a MemoryError for 8.9 GiB (40 nodes); CUBICSPLINE rotations were resampled at
    60 fps over the whole 333,333 s for the clip (20 M keys per node)."""
    import animkit

    p = long_gltf(tmp_path / "long.gltf", n_nodes, interpolation, target)
    assert p.stat().st_size < 700 + 75 * n_nodes
    animkit.load(SIMPLE_SKIN)  # modules imported outside the measurement
    with peak_memory() as peak:
        scene = animkit.load(p)
    assert peak() < 4 * MIB, peak()
    (clip,) = scene.clips
    assert clip.duration == END and len(clip.channels) == n_nodes
    assert all(ch.n_keys <= 2 + 64 for ch in clip.channels)  # CUBICSPLINE rotations: at most 64 per interval
    assert list(scene.extras["sampled"]) == ["long"] and len(scene.extras["sampled"]) == 1


def test_clip_of_a_long_cubic_rotation_interval_follows_the_spec_curve(tmp_path: Path) -> None:
    """The samples of a long CUBICSPLINE rotation interval (64, evenly spaced) are the spec's normalized Hermite
    curve; slerp between them stays within 0.1 degree of it everywhere."""
    import animkit
    from animkit.io.gltf import read_gltf, sample_sampler

    p = long_gltf(tmp_path / "c.gltf", 1, "CUBICSPLINE", "rotation")
    ch = animkit.load(p).clips[0].channels[0]
    sampler = read_gltf(p).animations[0].samplers[0]
    assert ch.n_keys == 65
    assert_allclose(np.diff(ch.times), END / 64, rtol=1e-9)
    t = np.random.default_rng(3).uniform(0, END, 2000)
    got = Rotation.from_quat(np.asarray(ch.sample(t)))
    want = Rotation.from_quat(sample_sampler(sampler, t, rotation=True))
    assert np.degrees((got.inv() * want).magnitude()).max() < 0.1


def test_cubic_rotation_samples_keep_the_frame_grid_on_short_intervals() -> None:
    """Intervals up to 64 frames keep exactly the 60 fps grid of 0.1 (keys and ``t0 + k / 60`` inside)."""
    from animkit.io._gltf_rig import _rotation_sample_times

    rng = np.random.default_rng(11)
    for _ in range(100):
        keys = np.cumsum(rng.uniform(1e-3, 64 / 60, rng.integers(2, 30))) + rng.uniform(0, 5)
        t0, t1 = keys[0], keys[-1]
        grid = np.arange(int(np.floor((t1 - t0) * 60)) + 1) / 60 + t0
        np.testing.assert_array_equal(_rotation_sample_times(keys, 60.0),
                                      np.unique(np.concatenate([keys, grid[grid < t1]])))


def test_sampled_is_computed_on_lookup_with_the_values_of_sample_pose() -> None:
    """``extras["sampled"]`` holds what 0.1 computed at load, now on first lookup: at the key times the rotation
    of the animated joint is the file's key (SimpleSkin: node 2, keys every 0.5 s)."""
    import animkit
    from animkit.io.gltf import frame_times, sample_pose

    scene = animkit.load(SIMPLE_SKIN)
    doc = scene.extras["document"]
    sampled = scene.extras["sampled"]
    (name,) = list(sampled)
    s = sampled[name]
    assert sampled[name] is s  # kept after the first lookup
    times = frame_times(doc.animations[0], fps=30.0)
    assert_allclose(s["times"], times)
    tr, rot, sc, _ = sample_pose(doc, 0, times)
    assert_allclose(s["translation"], tr)
    assert_allclose(s["rotation"], rot)
    assert_allclose(s["scale"], sc)
    keys = doc.animations[0].samplers[0]
    on_key = np.isin(np.round(times * 30).astype(int), np.round(keys.input * 30).astype(int))
    k = np.searchsorted(keys.input, times[on_key] - 1e-9)
    assert_allclose(s["rotation"][on_key, 2], keys.output[k] / np.linalg.norm(keys.output[k], axis=1)[:, None],
                    atol=1e-6)
    with pytest.raises(KeyError):
        sampled["nope"]
    assert len(animkit.load(SIMPLE_SKIN, sample_fps=None).extras["sampled"]) == 0


def test_sampled_lookup_over_the_cap_is_refused_before_allocating(long_file: Path) -> None:
    import animkit

    sampled = animkit.load(long_file).extras["sampled"]
    with peak_memory() as peak, pytest.raises(InvalidInputError, match=r"GiB.*sample_pose") as err:
        sampled["long"]
    assert "9,999,991 frames" in str(err.value)
    assert peak() < 4 * MIB


# --------------------------------------------------------------------------------------------------- commands


def test_info_on_the_long_file(long_file: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with peak_memory() as peak:
        code, out, err = run(capsys, "info", str(long_file))
    assert code == 0, err
    assert "clip 'long': duration 333333.0000 s" in out
    assert peak() < 8 * MIB, peak()


def test_bake_refuses_with_the_size_and_the_rate_that_fits(long_file: Path, tmp_path: Path,
                                                          capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "o.npz"
    with peak_memory() as peak:
        code, _, err = run(capsys, "bake", str(long_file), "--out", str(out), "--matrices")
    one_line_error(code, err)
    assert "9,999,991 frames (333333 s at 30 fps)" in err and "GiB (limit 1.0 GiB)" in err and "--fps" in err
    assert peak() < 8 * MIB and not out.exists()
    fits = float(err.split("at most ")[1].split(" fits")[0])
    code, _, err = run(capsys, "bake", str(long_file), "--out", str(out), "--matrices", "--fps", str(fits))
    assert code == 0, err


def test_bake_at_a_low_rate_is_exact_and_bounded(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """0.01 fps: 3,335 frames (the last at the key, 333,333 s); LINEAR translation = (1, 2, 3) t / END."""
    p = long_gltf(tmp_path / "l.gltf", 40)
    out = tmp_path / "o.npz"
    run(capsys, "bake", str(p), "--out", str(out), "--matrices", "--fps", "0.0001")  # imports outside the peak
    with peak_memory() as peak:
        code, _, err = run(capsys, "bake", str(p), "--out", str(out), "--matrices", "--fps", "0.01")
    assert code == 0, err
    assert peak() < 64 * MIB
    z = np.load(out)
    t = z["times"]
    assert t.size == 3335 and t[-1] == END and t[-2] == 3333 * 100.0
    assert_allclose(z["node_world"][:, 7, :3, 3], np.outer(t / END, [1.0, 2.0, 3.0]), rtol=1e-6, atol=1e-9)


def test_schema_bake_of_a_long_skin_is_refused_with_the_rate_that_fits(tmp_path: Path,
                                                                       capsys: pytest.CaptureFixture[str]) -> None:
    """``animkit bake`` (the dataset schema: the skin's joints, through the glTF -> BVH conversion) on the long
    skin: refused before allocating, with the --fps that fits; at 0.001 fps it bakes 335 frames (0, 1000,
    ..., 333000 s and the end key, the one sampling rule of ``rig.frame_times``)."""
    p = long_skin(tmp_path / "skin.gltf")
    out = tmp_path / "s.npz"
    with peak_memory() as peak:
        code, _, err = run(capsys, "bake", str(p), "--out", str(out))
    one_line_error(code, err)
    assert "9,999,991 frames" in err and "GiB" in err and "--fps" in err
    assert peak() < 8 * MIB and not out.exists()
    code, _, err = run(capsys, "bake", str(p), "--out", str(out), "--fps", "0.001")
    assert code == 0, err
    assert np.load(out)["times"].size == 335


def test_bake_function_takes_a_larger_cap(tmp_path: Path) -> None:
    from animkit.io.gltf import bake, bake_bytes, read_gltf

    doc = read_gltf(long_gltf(tmp_path / "l.gltf", 1))
    assert bake_bytes(doc, 10) == 10 * (8 + 128)
    with pytest.raises(InvalidInputError, match=r"limit 1\.0 KiB"):
        bake(doc, times=np.linspace(0, END, 10), max_bytes=1024)
    assert bake(doc, times=np.linspace(0, END, 10), max_bytes=2048)["node_world"].shape == (10, 1, 4, 4)


def test_convert_long_file_to_glb_keeps_the_animation(long_file: Path, tmp_path: Path,
                                                      capsys: pytest.CaptureFixture[str]) -> None:
    from animkit.io.gltf import read_gltf

    out = tmp_path / "o.glb"
    with peak_memory() as peak:
        code, _, err = run(capsys, "convert", str(long_file), str(out))
    assert code == 0, err
    assert peak() < 8 * MIB
    assert read_gltf(out).animations[0].duration == END


def test_convert_long_skin_to_bvh(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """30 fps: refused with the rate that fits; 0.001 fps: 335 frames (the last holds the end key), the joint's Zrotation the slerp angle
    90 t / END degrees (scipy Slerp as the reference)."""
    from animkit.io.bvh import read_bvh

    p = long_skin(tmp_path / "skin.gltf")
    out = tmp_path / "o.bvh"
    with peak_memory() as peak:
        code, _, err = run(capsys, "convert", str(p), str(out))
    one_line_error(code, err)
    assert "9,999,991 frames" in err and "GiB" in err and "lower --fps (at most" in err
    assert peak() < 8 * MIB and not out.exists()
    code, _, err = run(capsys, "convert", str(p), str(out), "--fps", "0.001")
    assert code == 0, err
    d = read_bvh(out)
    assert d.motion.n_frames == 335
    t = np.append(np.arange(334) * 1000.0, END)  # sampled at these; BVH labels the last 334,000 s
    ref = Slerp([0.0, END], Rotation.from_quat([[0, 0, 0, 1], [0, 0, np.sqrt(0.5), np.sqrt(0.5)]]))(t)
    got = Rotation.from_euler("ZYX", np.asarray(d.motion.rotations)[:, 1, ::-1])  # stored (x, y, z)
    assert np.degrees((got.inv() * ref).magnitude()).max() < 1e-3


def test_render_long_skin(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """All frames: refused (10 M frames); a still, or the last frames, render with a bounded peak."""
    p = long_skin(tmp_path / "skin.gltf")
    code, _, err = run(capsys, "render", str(p), "-o", str(tmp_path / "a.gif"), "--backend", "numpy")
    one_line_error(code, err)
    assert "9,999,991 frames at 30 fps is too many to render" in err and "--frames" in err
    with peak_memory() as peak:
        code, _, err = run(capsys, "render", str(p), "-o", str(tmp_path / "b.gif"), "--backend", "numpy",
                           "--frames", "9999988:", "--size", "64x48")
    assert code == 0, err
    assert "3 frames" in err
    assert peak() < 64 * MIB, peak()
    code, _, err = run(capsys, "render", str(p), "-o", str(tmp_path / "c.png"), "--backend", "numpy",
                       "--size", "64x48")
    assert code == 0, err


def test_render_refuses_a_bake_over_the_cap(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                            monkeypatch: pytest.MonkeyPatch) -> None:
    import animkit.rig.motion as rig_motion

    monkeypatch.setattr(rig_motion, "MAX_SAMPLE_BYTES", 100_000)
    p = long_skin(tmp_path / "skin.gltf")
    code, _, err = run(capsys, "render", str(p), "-o", str(tmp_path / "a.gif"), "--backend", "numpy",
                       "--frames", "0:1000")
    one_line_error(code, err)
    assert "rendering 1,000 frames" in err and "lower --fps or pick fewer --frames" in err


def test_editor_refuses_a_clip_beyond_its_timeline(tmp_path: Path) -> None:
    from animkit.editor.state import EditorState

    with peak_memory() as peak, pytest.raises(InvalidInputError, match=r"keys up to 333333 s.*at most frame"):
        EditorState.from_file(long_skin(tmp_path / "skin.gltf"))
    assert peak() < 32 * MIB
    st = EditorState.from_file(SIMPLE_SKIN)
    with pytest.raises(InvalidInputError, match="at most frame"):
        st.set_range(0, 10**9)
    assert st.end < 10**9


def test_export_of_a_long_euler_clip_is_refused_before_allocating(tmp_path: Path) -> None:
    """Euler bone channels are baked at ``fps`` over their keys (pose rows and FK of every bone per sample):
    333,333 s at 30 fps would be 55 GiB; refused with the channel and the fps; 0.01 fps writes the file."""
    from animkit.animation import Channel, Clip
    from animkit.animation.paths import bone_path
    from animkit.characters.humanoid import humanoid_skeleton
    from animkit.io.gltf import export_glb, read_gltf

    sk = humanoid_skeleton()
    ch = Channel(bone_path(sk.names[3], "euler"), [0.0, 1.0, END], np.zeros((3, 3)), "catmull-rom")
    clip = Clip("long", END, [ch])
    with peak_memory() as peak, pytest.raises(InvalidInputError, match=r"bones/neck/euler.*GiB.*lower fps"):
        export_glb(tmp_path / "a.glb", sk, [], [clip])
    assert peak() < 16 * MIB
    export_glb(tmp_path / "b.glb", sk, [], [clip], fps=0.01)
    assert read_gltf(tmp_path / "b.glb").animations[0].duration == pytest.approx(END)


# --------------------------------------------------------------------------------------------------- BVH
# Memory in proportion to the file for BVH (issue #11): a 3-frame BVH whose Frame Time is 100,000 s is legal, and
# resampling it at 30 fps is 6,000,001 frames: ``animkit bake --fps 30`` peaked at 4.4 GB, ``convert --fps 30`` at
# 4.5 GB (119 s), ``retarget --fps 30`` died with a raw numpy MemoryError.  :meth:`Motion.resample` now counts the
# frames x joints first and refuses past :data:`animkit.rig.motion.MAX_SAMPLE_BYTES` with the rate that fits; the
# retarget counts the target's bones too.

LONG_BVH = """HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT Chest
  {
    OFFSET 0 10 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    End Site
    {
      OFFSET 0 10 0
    }
  }
}
MOTION
Frames: 3
Frame Time: 100000
0 0 0 0 0 0 0 0 0
1 0 0 10 0 0 20 0 0
2 0 0 20 0 0 40 0 0
"""


@pytest.fixture
def long_bvh(tmp_path: Path) -> Path:
    p = tmp_path / "long.bvh"
    p.write_text(LONG_BVH)
    return p


def fits(err: str) -> float:
    return float(err.split("at most ")[1].split(" fits")[0])


def test_resample_refuses_before_allocating_and_names_the_rate_that_fits(long_bvh: Path) -> None:
    from animkit.io.bvh import read_bvh

    m = read_bvh(long_bvh).motion
    with peak_memory() as peak, pytest.raises(InvalidInputError, match=r"resampling 6,000,001 frames \(200000 s at "
                                              r"30 fps\) x 2 joints would allocate 5\.7 GiB \(limit 1\.0 GiB\)"):
        m.resample(30.0)
    assert peak() < MIB
    r = m.resample(0.001)  # 201 frames; the Hips' Zrotation lerps 0 -> 10 -> 20 degrees over the 3 source frames
    assert r.n_frames == 201
    t = np.arange(201) * 1000.0
    assert_allclose(np.asarray(r.translations)[:, 0, 0], t / 100_000.0, atol=1e-9)
    with pytest.raises(InvalidInputError, match=r"limit 1\.0 KiB"):
        m.resample(0.001, max_bytes=1024)


@pytest.mark.parametrize("command", ["bake", "convert", "retarget"])
def test_commands_refuse_with_the_rate_that_fits_and_work_at_it(command: str, long_bvh: Path, tmp_path: Path,
                                                                capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / ("o.npz" if command == "bake" else "o.bvh")
    args = {"bake": ["bake", str(long_bvh), "--out", str(out), "--quiet"],
            "convert": ["convert", str(long_bvh), str(out)],
            "retarget": ["retarget", str(long_bvh), "--onto", "humanoid", "--out", str(out)]}[command]
    with peak_memory() as peak:
        code, _, err = run(capsys, *args, "--fps", "30")
    one_line_error(code, err)
    assert "6,000,001 frames" in err and "GiB (limit 1.0 GiB)" in err and "lower --fps" in err
    assert peak() < 8 * MIB and not out.exists()
    if command == "retarget":  # the source resamples at 1 fps; the solve onto the 26-bone humanoid does not fit
        code, _, err = run(capsys, *args, "--fps", "1")
        one_line_error(code, err)
        assert "retargeting 200,001 frames (200000 s at 1 fps) onto 26 bones" in err and "lower --fps" in err
    rate = fits(err) / 20  # a rate that fits, kept small for the test
    code, _, err = run(capsys, *args, "--fps", f"{rate:.3g}")
    assert code == 0, err
    assert out.stat().st_size > 0


def test_ik_frame_of_a_long_clip_builds_no_frame_grid(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """``animkit ik --frame`` on a glTF clip of 333,333 s: the frame's time without the 10 M-frame grid (80 MB)."""
    p = long_skin(tmp_path / "skin.gltf")
    run(capsys, "ik", str(p), "--handle", "node_2=0,1,0", "--frame", "3", "--out", str(tmp_path / "a.json"))
    with peak_memory() as peak:
        code, _, err = run(capsys, "ik", str(p), "--handle", "node_2=0,1,0", "--frame", "9999990",
                           "--out", str(tmp_path / "b.json"))
    assert code == 0, err
    assert peak() < 32 * MIB, peak()
    code, _, err = run(capsys, "ik", str(p), "--handle", "node_2=0,1,0", "--frame", "9999991",
                       "--out", str(tmp_path / "c.json"))
    one_line_error(code, err)
    assert "outside 0..9999990" in err


def test_motion_from_a_long_clip_is_refused_before_allocating() -> None:
    """``motion_from_clip(clip, skeleton, fps=30)`` of a clip keyed at 333,333 s: 10 M frames x 26 bones (the
    sampled rotations alone 6 GiB) refused with the frames and bones; 0.001 fps samples the spline exactly."""
    from animkit.animation import Channel, Clip, motion_from_clip
    from animkit.animation.paths import bone_path
    from animkit.characters.humanoid import humanoid_skeleton

    sk = humanoid_skeleton()
    ch = Channel(bone_path(sk.names[3], "euler"), [0.0, END], np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 1.0]]),
                 "linear")
    clip = Clip("long", END, [ch])
    with peak_memory() as peak, pytest.raises(InvalidInputError, match=r"9,999,991 frames .* x 26 bones.*GiB"):
        motion_from_clip(clip, sk, fps=30.0)
    assert peak() < MIB
    m = motion_from_clip(clip, sk, fps=0.001)
    assert m.n_frames == 335
    t = np.append(np.arange(334) * 1000.0, END)
    assert_allclose(np.asarray(m.rotations)[:, 3, 2], t / END, atol=1e-12)


def test_clip_resample_of_a_long_clip_is_refused_before_allocating() -> None:
    from animkit.animation import Channel, Clip

    ch = Channel("bones/hips/translation", [0.0, END], np.array([[0.0, 0.0, 0.0], [3.0, 2.0, 1.0]]), "linear")
    clip = Clip("long", END, [ch] + [Channel(f"bones/b{i}/euler", [0.0, END], np.zeros((2, 3)), "linear")
                                     for i in range(40)])
    with peak_memory() as peak, pytest.raises(InvalidInputError, match=r"9,999,991 frames .* x 123 channel "
                                                                        r"components would allocate 73\.9 GiB"):
        clip.resample(30.0)
    assert peak() < MIB
    r = clip.resample(0.001)
    t = r.channels[0].times
    assert t.size == 335 and t[-1] == END
    assert_allclose(r.channels[0].values, np.outer(t / END, [3.0, 2.0, 1.0]), atol=1e-9)
