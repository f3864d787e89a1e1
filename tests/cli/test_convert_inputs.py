"""``animkit convert``: JSON rigs as input (rest pose to glb / BVH) and ``--fps`` on BVH -> glb."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numpy.testing import assert_allclose

from _helpers import DATA, run_cli
from animkit.animation import frame_times
from animkit.io.bvh import read_bvh
from animkit.io.gltf import bake, load_scene, read_gltf
from animkit.rig import forward_kinematics

RIG = Path(__file__).resolve().parents[2] / "src" / "animkit" / "data" / "humanoid.rig.json"
CMU = DATA / "bvh" / "cmu_02_01.bvh"


def test_json_rig_to_glb_and_bvh(tmp_path: Path) -> None:
    import animkit

    sk = animkit.load(RIG).skeleton
    ref = forward_kinematics(sk, sk.zero_pose())
    assert run_cli("convert", RIG, tmp_path / "h.glb") == 0
    back = load_scene(tmp_path / "h.glb").skeletons[0]
    assert back.names == sk.names
    assert_allclose(forward_kinematics(back, back.zero_pose()).positions, ref.positions, atol=1e-6)
    assert doc_skin_name(tmp_path / "h.glb") == "humanoid.rig"
    assert run_cli("convert", RIG, tmp_path / "h.bvh") == 0
    d = read_bvh(tmp_path / "h.bvh")
    fk = forward_kinematics(d.skeleton, d.motion.rotations[0], d.motion.translations[0])
    order = [d.skeleton.index(n) for n in sk.names]  # BVH nests subtrees: its joints are depth-first
    assert_allclose(fk.positions[order], ref.positions, atol=1e-6)


def doc_skin_name(p: Path) -> str:
    return read_gltf(p).skins[0].name


def test_bvh_to_glb_with_fps_resamples_keeping_the_end(tmp_path: Path) -> None:
    src = read_bvh(CMU)
    out = tmp_path / "w.glb"
    assert run_cli("convert", CMU, out, "--fps", "30") == 0
    doc = read_gltf(out)
    t = frame_times(src.motion.duration, 30)
    assert doc.animations[0].samplers[0].input.size == t.size
    # frame k of the glb (at k / 30) is the source at frame_times' k-th time; the last is the source's last
    world = bake(doc, 0, times=np.arange(t.size) / 30)["node_world"]
    root = doc.node_names.index(src.skeleton.names[0])
    m = src.motion
    fk_last = forward_kinematics(src.skeleton, m.rotations[-1], m.translations[-1])
    assert_allclose(world[-1, root, :3, 3], fk_last.positions[0], atol=1e-4)
    fk0 = forward_kinematics(src.skeleton, m.rotations[0], m.translations[0])
    assert_allclose(world[0, root, :3, 3], fk0.positions[0], atol=1e-4)


def test_bake_accepts_a_json_rig(tmp_path: Path) -> None:
    import animkit

    out = tmp_path / "h.npz"
    assert run_cli("bake", RIG, "--out", out) == 0
    z = np.load(out)
    sk = animkit.load(RIG).skeleton
    idx = [list(z["joint_names"]).index(n) for n in sk.names]
    assert_allclose(z["positions"][0, idx], forward_kinematics(sk, sk.zero_pose()).positions, atol=1e-6)
