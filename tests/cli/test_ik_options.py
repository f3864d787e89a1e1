"""``animkit ik`` options (--frame, --chain-root, --pin, --tau/--threshold, --out X.glb on a glTF character) and the
active-DoF mask of ``animkit.ik.solve`` (ikpy's ``active_links_mask``)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from _helpers import DATA, assert_gltf_clean, run_cli
from animkit import ik
from animkit.errors import InvalidInputError
from animkit.io.bvh import read_bvh
from animkit.rig import Skeleton, forward_kinematics

CMU = DATA / "bvh" / "cmu_02_01.bvh"
FOX = DATA / "gltf" / "Fox" / "glTF-Binary" / "Fox.glb"


def chain3() -> Skeleton:
    return Skeleton.from_arrays(["a", "b", "c"], [-1, 0, 1], [[0, 0, 0], [0, 1, 0], [0, 1, 0]],
                                [[0, 1, 0], [0, 1, 0], [0, 1, 0]])


@pytest.mark.parametrize("method", ["dls", "gradient", "ccd", "fabrik"])
def test_active_mask_holds_the_other_dofs(method: str) -> None:
    sk = chain3()
    start = np.zeros((3, 3))
    start[0] = [0.3, 0.2, 0.1]
    target = [0.5, 2.0, 0.3]
    r = ik.solve(sk, {"c": target}, start, method=method, active=np.array([False, True, True]))
    assert_allclose(r.pose[0], start[0], atol=0)
    assert r.converged
    assert_allclose(forward_kinematics(sk, r.pose).tips[2], target, atol=1e-4)
    # per DoF: only z of b and c
    mask = np.zeros((3, 3), dtype=bool)
    mask[1:, 2] = True
    r = ik.solve(sk, {"c": [0.3, 1.9, 0.0]}, start, method=method, active=mask)
    assert_allclose(r.pose[:, :2], start[:, :2], atol=0)
    assert_allclose(r.pose[0], start[0], atol=0)


@pytest.mark.parametrize("method", ["dls", "gradient", "ccd", "fabrik"])
def test_active_mask_holds_a_free_roots_translation(method: str) -> None:
    # a free root IK may not move keeps its place as well as its rotation; an active one still translates
    sk = Skeleton.from_arrays(["root", "b", "c"], [-1, 0, 1], [[0, 0, 0], [0, 1, 0], [0, 1, 0]],
                              [[0, 1, 0], [0, 1, 0], [0, 1, 0]], joint_kinds=["free", "ball", "ball"])
    start = np.zeros((3, 3))
    t0 = np.zeros((3, 3))
    t0[0] = [0.2, 0.1, -0.3]
    target = [1.0, 2.2, 0.4]
    r = ik.solve(sk, {"c": target}, start, translations=t0, method=method, active=np.array([False, True, True]))
    assert r.translations is not None
    assert_allclose(r.translations[0], t0[0], atol=0)
    assert_allclose(r.pose[0], start[0], atol=0)
    assert not np.allclose(r.pose[1:], start[1:])
    free = ik.solve(sk, {"c": [5.0, 0.5, 0.0]}, start, translations=t0, method=method)
    assert free.translations is not None and not np.allclose(free.translations[0], t0[0])


def test_one_restricted_rig_per_mask() -> None:
    # the rig IK solves for a mask is built once and kept with the rig's DoF model (its FK walk is generated once)
    from animkit.ik.solve import _restricted

    sk = chain3()
    a = np.array([False, True, True])
    r1, h1 = _restricted(sk, a)
    r2, h2 = _restricted(sk, a.copy())
    assert r1 is r2 and r1.dofs is r2.dofs and not h1.any() and not h2.any()
    assert_allclose(np.asarray(r1.dof_mask), np.asarray(sk.dof_mask) & a[:, None])
    r3, _ = _restricted(sk, np.array([True, True, False]))
    assert r3 is not r1


def test_active_mask_bad_shapes() -> None:
    for bad in (np.ones(2, dtype=bool), np.ones((3, 2), dtype=bool), np.ones(3)):
        with pytest.raises(InvalidInputError, match="active"):
            ik.solve(chain3(), {"c": [0, 2, 0]}, active=bad)


def test_frame_chain_root_and_pin(tmp_path: Path) -> None:
    m = read_bvh(CMU).motion
    sk = m.skeleton
    out = tmp_path / "r.json"
    assert run_cli("ik", CMU, "--handle", "LeftHand=10,15,5", "--frame", 100, "--steps", 0, "--out", out) == 0
    res = json.loads(out.read_text())
    assert_allclose(np.deg2rad(res["pose"]["LeftShoulder"]), m.rotations[100, sk.index("LeftShoulder")],
                    atol=1e-9)
    assert_allclose(res["translations"]["Hips"], m.translations[100, 0], atol=1e-9)
    assert run_cli("ik", CMU, "--handle", "LeftHand=10,15,5", "--frame", 100, "--chain-root", "LeftShoulder",
               "--pin", "LeftForeArm", "--out", out) == 0
    res = json.loads(out.read_text())
    arm = {"LeftShoulder", "LeftArm", "LeftHand", "LeftFingerBase", "LeftHandIndex1", "LThumb"} & set(sk.names)
    for j, name in enumerate(sk.names):
        if name in res["pose"] and name not in arm - {"LeftForeArm"}:
            assert_allclose(np.deg2rad(res["pose"][name]), m.rotations[100, j], atol=1e-9, err_msg=name)
    assert res["status"] in ("CONVERGED", "UNREACHABLE", "STALLED", "MAX_STEPS")
    assert_allclose(res["translations"]["Hips"], m.translations[100, 0], atol=1e-9)  # the root stays put
    # a chain from the spine: the hips (a free root above it) neither turn nor move
    hand = forward_kinematics(sk, m.rotations[100], m.translations[100]).tips[sk.index("LeftHand")]
    goal = ",".join(f"{v:.6f}" for v in hand + np.array([3.0, -4.0, 2.0]))
    assert run_cli("ik", CMU, "--handle", f"LeftHand={goal}", "--frame", 100, "--chain-root", "LowerBack",
                   "--out", out) == 0
    res = json.loads(out.read_text())
    assert_allclose(res["translations"]["Hips"], m.translations[100, 0], atol=1e-9)
    assert_allclose(np.deg2rad(res["pose"]["Hips"]), m.rotations[100, 0], atol=1e-9)
    assert not np.allclose(np.deg2rad(res["pose"]["LowerBack"]), m.rotations[100, sk.index("LowerBack")])
    assert run_cli("ik", CMU, "--handle", "LeftHand=1,1,1", "--chain-root", "RightShoulder", "--out", out) == 1
    assert run_cli("ik", CMU, "--handle", "LeftHand=1,1,1", "--frame", 5000, "--out", out) == 1


def test_tau_and_threshold_are_gradient_options(tmp_path: Path) -> None:
    out = tmp_path / "r.json"
    args = ("ik", CMU, "--handle", "LeftHand=10,15,5", "--method", "gradient", "--steps", 50)
    assert run_cli(*args, "--tau", 0.01, "--out", out) == 0
    small = json.loads(out.read_text())["loss"]
    assert run_cli(*args, "--tau", 0.5, "--out", out) == 0
    assert json.loads(out.read_text())["loss"] != small
    assert run_cli(*args, "--threshold", 1e30, "--out", out) == 0
    assert json.loads(out.read_text())["steps"] <= 1  # stops at once under a huge threshold
    assert run_cli("ik", CMU, "--handle", "LeftHand=1,1,1", "--tau", 0.1, "--out", out) == 1


def test_glb_out_on_a_gltf_character_keeps_its_mesh(tmp_path: Path) -> None:
    from animkit.io.gltf import bake, read_gltf

    out, res = tmp_path / "fox.glb", tmp_path / "fox.json"
    args = ("ik", FOX, "--handle", "b_Head_05=0,100,80")
    assert run_cli(*args, "--out", out) == 0 and run_cli(*args, "--out", res) == 0
    src, doc = read_gltf(FOX), read_gltf(out)
    assert len(doc.meshes) == len(src.meshes) and doc.materials and doc.images
    assert doc.images[0].data == src.images[0].data
    tips = json.loads(res.read_text())["tips"]
    # the posed rest: each joint's node sits where the solved pose puts the joint (its parent's tip for chains)
    world = doc.world_matrices()
    node = {n.name: i for i, n in enumerate(doc.nodes)}
    from animkit.io.gltf import load_scene

    scene = load_scene(out)
    sk = scene.skeletons[0]
    pose_fk = forward_kinematics(sk, sk.zero_pose())  # the file's rest IS the solved pose
    for j, name in enumerate(sk.names):
        assert_allclose(world[node[name], :3, 3], pose_fk.positions[j], atol=1e-3)
    head = sk.index("b_Head_05")
    assert_allclose(pose_fk.tips[head], tips["b_Head_05"], atol=1e-3)
    # skinning of the rest (bind matrices kept) moves the mesh with the pose
    v = bake(doc, None, times=[0.0])
    v0 = bake(src, None, times=[0.0])
    key = next(k for k in v if k.startswith("vertices"))
    assert np.abs(v[key] - v0[key]).max() > 1.0


def test_glb_out_is_validator_clean(tmp_path: Path) -> None:
    outs = [tmp_path / "fox.glb", tmp_path / "cmu.glb"]
    assert run_cli("ik", FOX, "--handle", "b_Head_05=0,100,80", "--out", outs[0]) == 0
    assert run_cli("ik", CMU, "--handle", "LeftHand=10,15,5", "--out", outs[1]) == 0
    assert_gltf_clean(*outs)


def test_chain_mask_is_the_chain_from_the_root_minus_the_pins() -> None:
    sk = read_bvh(CMU).skeleton
    mask = ik.chain_mask(sk, ["LeftHand", "LeftFingerBase"], chain_root="LeftArm", pins=["LeftForeArm"])
    want = {"LeftArm", "LeftHand", "LeftFingerBase"}  # LeftArm .. LeftHand .. LeftFingerBase, forearm pinned
    assert mask is not None and {sk.names[j] for j in np.flatnonzero(mask)} == want
    assert ik.chain_mask(sk, ["LeftHand"]) is None
    assert list(np.flatnonzero(~ik.chain_mask(sk, ["LeftHand"], pins=["Hips"]))) == [0]
    with pytest.raises(InvalidInputError, match="not above"):
        ik.chain_mask(sk, ["RightHand"], chain_root="LeftArm")
    with pytest.raises(InvalidInputError, match="no bone 'Nope'"):
        ik.chain_mask(sk, ["LeftHand"], pins=["Nope"])


def test_pose_file_round_trip(tmp_path: Path) -> None:
    from animkit.io.posefile import pose_to_json, read_pose_file

    m = read_bvh(CMU).motion
    sk = m.skeleton
    p = tmp_path / "pose.json"
    tr = {"Hips": [float(v) for v in m.translations[7, 0]]}
    p.write_text(json.dumps({"pose": pose_to_json(sk, m.rotations[7]), "translations": tr}))
    pose, t = read_pose_file(p, sk)
    assert_allclose(pose, m.rotations[7], atol=1e-12)
    assert t is not None
    assert_allclose(t[0], m.translations[7, 0], atol=0)
    assert np.all(t[1:] == 0)
