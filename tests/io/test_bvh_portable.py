"""BVH that every reader agrees on, and leaf bones / skin names in glTF exports.

Readers split on position channels beside a non-zero OFFSET (three.js adds, Blender replaces): every BVH animkit
writes reads back as the same joints under both conventions (``position_mode="add"`` and ``"replace"``), equal to
the source's joints, for ``convert`` from glTF (Fox "Walk", CesiumMan) and ``ik --out x.bvh``.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from _helpers import DATA, SHARED, run_cli
from animkit.animation import frame_times
from animkit.io._bvh_portable import portable_motion
from animkit.io.bvh import read_bvh, write_bvh
from animkit.io.gltf import bake, load_scene, read_gltf
from animkit.rig import Skeleton, forward_kinematics
from animkit.rig.motion import Motion

FOX = DATA / "gltf" / "Fox" / "glTF-Binary" / "Fox.glb"
CESIUM = SHARED / "gltf" / "CesiumMan" / "glTF-Binary" / "CesiumMan.glb"
CMU = DATA / "bvh" / "cmu_02_01.bvh"


def joints_of(path: Path, position_mode: str) -> np.ndarray:
    """Joint world transforms (F, J, 4, 4) of a BVH file read with ``position_mode`` (what ``bake`` writes)."""
    d = read_bvh(path, position_mode=position_mode)
    return np.asarray(forward_kinematics(d.skeleton, d.motion.rotations, d.motion.translations).local_from_bone)


def both_conventions(path: Path, tmp_path: Path) -> np.ndarray:
    """Joint world transforms (F, J, 4, 4) of a BVH file, checked equal under add and replace."""
    add, rep = joints_of(path, "add"), joints_of(path, "replace")
    scale = float(np.abs(add[..., :3, 3]).max())
    assert_allclose(rep, add, atol=1e-12 * scale)
    return add


def test_portable_motion_keeps_every_transform(rng: np.random.Generator) -> None:
    # a root away from the origin, a joint whose translation moves, one whose translation is constant
    sk = Skeleton.from_arrays(["root", "a", "b", "c"], [-1, 0, 1, 1],
                              [[1.0, 2.0, 3.0], [0, 1, 0], [0.5, 1, 0], [-0.5, 1, 0]],
                              joint_kinds=["free", "ball", "ball", "ball"], euler_orders=["ZYX", "XYZ", "YZX", "ZXY"])
    rot = rng.uniform(-1, 1, (6, 4, 3))
    tr = np.zeros((6, 4, 3))
    tr[:, 0] = rng.uniform(-1, 1, (6, 3))
    tr[:, 1] = rng.uniform(-0.2, 0.2, (6, 3))
    tr[:, 2] = [0.1, -0.2, 0.3]
    m = Motion.from_arrays(sk, rot, tr, frame_time=0.1)
    p = portable_motion(m)
    assert_allclose(p.skeleton.offsets, [[0, 0, 0], [0, 0, 0], [0.6, 0.8, 0.3], [-0.5, 1, 0]])
    ref = forward_kinematics(sk, rot, tr).local_from_bone
    assert_allclose(forward_kinematics(p.skeleton, p.rotations, p.translations).local_from_bone, ref, atol=1e-12)
    assert portable_motion(p) is p


def test_the_naive_layout_is_convention_dependent(tmp_path: Path, rng: np.random.Generator) -> None:
    """Why: the same motion written with position channels beside its OFFSETs reads differently add vs replace."""
    from animkit.io.bvh import BVHData, bvh_from_motion

    sk = Skeleton.from_arrays(["root", "a"], [-1, 0], [[1.0, 2.0, 3.0], [0, 1, 0]], joint_kinds=["free", "ball"])
    m = Motion.from_arrays(sk, rng.uniform(-1, 1, (3, 2, 3)), rng.uniform(-1, 1, (3, 2, 3)), frame_time=0.1)
    d = bvh_from_motion(m, channels=[("Xposition", "Yposition", "Zposition", "Zrotation", "Yrotation",
                                      "Xrotation")] * 2)
    write_bvh(tmp_path / "naive.bvh", BVHData(sk, m, d.channels, d.end_sites, sk.names))
    add, rep = joints_of(tmp_path / "naive.bvh", "add"), joints_of(tmp_path / "naive.bvh", "replace")
    assert np.abs(add - rep).max() > 0.5
    write_bvh(tmp_path / "portable.bvh", m)
    both_conventions(tmp_path / "portable.bvh", tmp_path)


def test_written_motion_reads_the_same_both_ways(tmp_path: Path, rng: np.random.Generator) -> None:
    sk = Skeleton.from_arrays(["root", "a", "b"], [-1, 0, 1], [[1.0, 2.0, 3.0], [0, 1, 0], [0.5, 1, 0]],
                              joint_kinds=["free", "ball", "ball"])
    rot = rng.uniform(-1, 1, (5, 3, 3))
    tr = rng.uniform(-0.3, 0.3, (5, 3, 3))
    out = tmp_path / "m.bvh"
    write_bvh(out, Motion.from_arrays(sk, rot, tr, frame_time=0.1))
    world = both_conventions(out, tmp_path)
    assert_allclose(world, forward_kinematics(sk, rot, tr).local_from_bone, atol=1e-5)


def _source_joints(doc, animation: str | None, fps: float, names: list[str]) -> np.ndarray:
    ai = doc.animation_index(animation)
    t = frame_times(doc.animations[ai].duration, fps)
    world = bake(doc, ai, times=t)["node_world"]
    node = {n.name.replace(" ", "_"): i for i, n in enumerate(doc.nodes)}
    return world[:, [node[n] for n in names]]


@pytest.mark.parametrize("model,animation", [(FOX, "Walk"), (CESIUM, None)])
def test_convert_gltf_to_bvh_reads_the_same_both_ways(tmp_path: Path, model: Path, animation: str | None) -> None:
    if not model.exists():
        pytest.skip(f"{model.name} not available")
    out = tmp_path / "c.bvh"
    args = ["convert", model, out] + (["--animation", animation] if animation else [])
    assert run_cli(*args) == 0
    world = both_conventions(out, tmp_path)
    d = read_bvh(out)
    ref = _source_joints(read_gltf(model), animation, 30.0, list(d.skeleton.names))
    size = float(np.ptp(ref[..., :3, 3].reshape(-1, 3), axis=0).max())
    err = np.linalg.norm(world[..., :3, 3] - ref[..., :3, 3], axis=-1)
    assert err.max() < 1e-5 * size, err.max() / size  # 6-decimal channels in the file
    for j, ch in enumerate(d.channels):
        assert d.skeleton.parents[j] < 0 or not any("position" in c for c in ch) or not np.any(
            d.skeleton.offsets[j]), (d.skeleton.names[j], ch)


def test_ik_bvh_out_reads_the_same_both_ways(tmp_path: Path) -> None:
    res, out = tmp_path / "r.json", tmp_path / "r.bvh"
    args = ("ik", CMU, "--handle", "LeftHand=10,15,5", "--handle", "RightFoot=0,0,0")
    assert run_cli(*args, "--out", res) == 0
    assert run_cli(*args, "--out", out) == 0
    world = both_conventions(out, tmp_path)
    tips = json.loads(res.read_text())["tips"]
    d = read_bvh(out)
    fk = forward_kinematics(d.skeleton, d.motion.rotations, d.motion.translations)
    for j, name in enumerate(d.skeleton.names):
        if not d.skeleton.children[j]:  # a leaf's tip is its End Site
            assert_allclose(fk.tips[0, j], tips[name], atol=1e-4)
    assert_allclose(world[0, :, :3, 3], fk.positions[0], atol=1e-12)


# ------------------------------------------------------------------------------------- leaf bones, skin names


def test_bvh_to_glb_keeps_every_end_site_as_a_tip_joint(tmp_path: Path) -> None:
    out = tmp_path / "walk.glb"
    assert run_cli("convert", CMU, out) == 0
    src = read_bvh(CMU)
    doc = read_gltf(out)
    skin = doc.skins[0]
    assert skin.name == "cmu_02_01"
    n_points = src.skeleton.n_bones + len(src.end_sites)
    assert skin.joints.size == n_points == 38
    # every End Site is a joint of the glb at its place in every frame
    t = src.motion.times[:40]
    world = bake(doc, 0, times=t)["node_world"]
    fk = forward_kinematics(src.skeleton, src.motion.rotations[:40], src.motion.translations[:40])
    ew = fk.local_from_bone[:, src.end_parents]
    ref = np.einsum("fejk,ek->fej", ew[..., :3, :3], src.end_offsets) + ew[..., :3, 3]
    node = {n.name: i for i, n in enumerate(doc.nodes)}
    ends = [node[f"{src.skeleton.names[p]}_end"] for p, _ in src.end_sites]
    assert_allclose(world[:, ends][..., :3, 3], ref, atol=1e-4)
    # read back: the tips are extents again, not bones
    sk = load_scene(out).skeletons[0]
    assert sk.names == src.skeleton.names
    leaves = [j for j in range(sk.n_bones) if not sk.children[j]]
    assert_allclose(sk.extents[leaves], src.skeleton.extents[leaves], atol=1e-5)


def test_two_bone_lecture_rig_shows_both_segments(tmp_path: Path) -> None:
    """The lecture's two-bone arm: its glb has a tip joint, so a display joining joints to their parents
    (three.js SkeletonHelper, ``render --bones``) draws two segments, the second ending at the tip."""
    from animkit.io.gltf import export_glb
    from animkit.render import load_drawables

    sk = Skeleton.from_lecture([{"name": "upper", "parent": None, "extent": [0, 1, 0]},
                                {"name": "fore", "parent": "upper", "extent": [1, 0, 0]}])
    out = tmp_path / "arm.glb"
    export_glb(out, sk, name="arm")
    doc = read_gltf(out)
    assert doc.skins[0].name == "arm" and doc.skins[0].joints.size == 3
    src = load_drawables(out, bones=True, still=True)
    seg = src.lines[0].segments if hasattr(src.lines[0], "segments") else src.lines[0].points
    seg = np.asarray(seg).reshape(-1, 2, 3)
    assert seg.shape[0] == 2
    tip = forward_kinematics(sk, sk.zero_pose()).tips[1]
    assert np.min(np.linalg.norm(seg[:, 1] - tip, axis=-1)) < 1e-6
