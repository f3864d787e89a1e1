"""``animkit convert`` and the bake function: BVH -> glb, glb -> glb, glb -> BVH, and .npz baking."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from _helpers import DATA
from animkit.cli.main import main
from animkit.io.bake import bake_file
from animkit.io.bvh import read_bvh
from animkit.io.gltf import bake, read_gltf

_spec = importlib.util.spec_from_file_location("_gltf_export_helpers", Path(__file__).with_name("test_gltf_export.py"))
assert _spec is not None and _spec.loader is not None
_helpers_mod = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_helpers_mod)
validate, problems = _helpers_mod.validate, _helpers_mod.problems

G = DATA / "gltf"
BVH = DATA / "bvh" / "cmu_02_01.bvh"
RIGGED = G / "RiggedFigure" / "glTF-Binary" / "RiggedFigure.glb"


def run(*args: str) -> int:
    try:
        main(list(args))
    except SystemExit as e:
        return int(e.code or 0)
    return 0


def test_bvh_to_glb_matches_fk(tmp_path: Path) -> None:
    if not BVH.exists():
        pytest.skip("BVH test data not present")
    out = tmp_path / "walk.glb"
    assert run("convert", str(BVH), str(out)) == 0
    data = read_bvh(BVH)
    doc = read_gltf(out)
    frames = np.array([0, 17, 101, data.motion.n_frames - 1])
    t = frames * data.motion.frame_time
    world = doc.world_matrices(0, t)
    fk = data.motion.fk(frames)
    names = doc.node_names
    idx = [names.index(n) for n in data.skeleton.names]
    # float32 storage of offsets / translations / quaternions: CMU units are ~10-100
    wj = world[:, idx]
    assert_allclose(wj[..., :3, 3], fk.positions, atol=2e-3)
    assert_allclose(wj[..., :3, :3], fk.local_from_bone[..., :3, :3], atol=1e-5)
    # the bone mesh follows the bones
    b = bake(doc, times=t[:2])
    assert any(k.startswith("vertices_") for k in b)
    r = validate(out)[0]
    assert r["issues"]["numErrors"] == 0 and r["issues"]["numWarnings"] == 0, problems(r)


def test_glb_to_bvh_reproduces_joint_positions(tmp_path: Path) -> None:
    out = tmp_path / "fig.bvh"
    assert run("convert", str(RIGGED), str(out), "--fps", "24") == 0
    data = read_bvh(out)
    doc = read_gltf(RIGGED)
    t = np.arange(data.motion.n_frames) / 24.0
    world = doc.world_matrices(0, t)
    joints = doc.skins[0].joints
    want = {doc.nodes[j].name.replace(" ", "_"): world[:, j, :3, 3] for j in joints}
    fk = data.motion.fk()
    for b, name in enumerate(data.skeleton.names):
        assert_allclose(fk.positions[:, b], want[name], atol=1e-5)


def test_glb_to_glb_and_back_to_bvh(tmp_path: Path) -> None:
    a = tmp_path / "fox.glb"
    assert run("convert", str(G / "Fox" / "glTF-Binary" / "Fox.glb"), str(a)) == 0
    doc = read_gltf(a)
    assert [x.name for x in doc.animations] == ["Survey", "Walk", "Run"]
    assert run("convert", str(a), str(tmp_path / "fox.bvh"), "--animation", "Walk") == 0
    assert read_bvh(tmp_path / "fox.bvh").motion.n_frames == 23  # 0.708 s at 30 fps: 0..21/30 and the end key


def test_convert_errors_are_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rc = run("convert", str(G / "BoxAnimated" / "glTF-Binary" / "BoxAnimated.glb"), str(tmp_path / "x.bvh"))
    err = capsys.readouterr().err
    assert rc == 1 and "has no skin" in err
    rc = run("convert", str(RIGGED), str(tmp_path / "x.obj"))
    assert rc == 1 and "must be .glb or .bvh" in capsys.readouterr().err


def test_bake_matrices_layout(tmp_path: Path) -> None:
    out = tmp_path / "b.npz"
    src = G / "RiggedSimple" / "glTF-Binary" / "RiggedSimple.glb"
    arrays = bake_file(src, out, matrices=True, times=(0.0, 0.5, 99.0))
    z = np.load(out)
    doc = read_gltf(src)
    assert set(z.files) == set(arrays) and list(z["node_names"]) == doc.node_names
    assert z["node_world"].shape == (3, len(doc.nodes), 4, 4)
    assert_allclose(z["node_world"][:, :, 3], np.broadcast_to([0, 0, 0, 1], (3, len(doc.nodes), 4)))
    # past the last key the pose clamps
    end = doc.animations[0].duration
    assert_allclose(z["node_world"][2], doc.world_matrices(0, [end])[0])
    key = [k for k in z.files if k.startswith("vertices_")]
    assert key == ["vertices_n2_p0"] and z[key[0]].shape[0] == 3
    # fps sampling covers [0, duration]
    b = bake(src, fps=10)
    assert b["times"][0] == 0 and abs(b["times"][-1] - end) < 1e-9
    # morphed, unskinned: the node's world transform applies
    b = bake(G / "AnimatedMorphCube" / "glTF-Binary" / "AnimatedMorphCube.glb", animation="Square", times=[1.0])
    assert "vertices_n0_p0" in b


def test_save_scene_from_bvh_and_gltf_scenes(tmp_path: Path) -> None:
    import animkit.io
    from animkit.io.gltf import save_scene

    if not BVH.exists():
        pytest.skip("BVH test data not present")
    a, b = tmp_path / "from_bvh.glb", tmp_path / "from_gltf.glb"
    save_scene(a, animkit.io.load(BVH))
    save_scene(b, animkit.io.load(RIGGED))
    assert read_gltf(a).animations[0].duration > 1 and len(read_gltf(b).skins) == 1
    for r in validate(a, b):
        assert r["issues"]["numErrors"] == 0 and r["issues"]["numWarnings"] == 0, problems(r)


def test_bake_refuses_absurd_sizes() -> None:
    from animkit.errors import InvalidInputError

    with pytest.raises(InvalidInputError, match="fps"):
        bake(RIGGED, fps=-1)
    with pytest.raises(InvalidInputError, match="frames"):
        bake(RIGGED, fps=1e8)
    with pytest.raises(InvalidInputError, match="GiB"):
        bake(RIGGED, fps=5e6)
    with pytest.raises(InvalidInputError, match="not found"):
        bake(RIGGED, animation="nope")


@pytest.mark.parametrize("fps", ["-1", "0", "nan", "inf", "1e9"])
def test_convert_to_bvh_bad_fps_is_one_line_error(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                                  fps: str) -> None:
    """Was a traceback (empty frame array for fps <= 0, a 615 GiB allocation for 1e9)."""
    out = tmp_path / "x.bvh"
    rc = run("convert", str(RIGGED), str(out), "--fps", fps)
    err = capsys.readouterr().err
    assert rc == 1 and err.startswith("animkit: error: ") and err.count("\n") == 1, err
    assert ("fps must be" in err) or ("GiB" in err)
    assert not out.exists()


def test_convert_output_folder_and_usage_errors_are_one_line(tmp_path: Path,
                                                             capsys: pytest.CaptureFixture[str]) -> None:
    rc = run("convert", str(RIGGED), str(tmp_path / "nope" / "x.glb"))
    err = capsys.readouterr().err
    assert rc == 1 and "output folder" in err and "does not exist" in err and ".tmp" not in err
    rc = run("convert", str(RIGGED), str(tmp_path))
    err = capsys.readouterr().err
    assert rc == 2 and err.startswith("animkit: error: ") and err.count("\n") == 1 and "Usage" not in err
    rc = run("convert", str(RIGGED), str(tmp_path / "x.bvh"), "--fps", "fast")
    err = capsys.readouterr().err
    assert rc == 2 and err.startswith("animkit: error: ") and "--fps" in err
