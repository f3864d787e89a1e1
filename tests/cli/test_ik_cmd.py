"""``animkit ik``: JSON rig in, result JSON / BVH / glb out, clear errors."""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner
from numpy.testing import assert_allclose

import animkit
from animkit.cli.ik_cmd import ik
from animkit.rig.fk import forward_kinematics

RIG = {"base": [0, 0, 0], "bones": [
    {"name": "upper", "parent": None, "extent": [0, 1, 0], "joint": "ball",
     "limits": {"x": [-120, 120], "y": [-90, 90], "z": [-120, 120]}},
    {"name": "fore", "parent": "upper", "extent": [0, 1, 0], "joint": "hinge", "axis": "x", "limits": [0, 150]},
    {"name": "hand", "parent": "fore", "extent": [0, 0.3, 0], "joint": "ball"}]}


@pytest.fixture
def rig(tmp_path):
    p = tmp_path / "arm.json"
    p.write_text(json.dumps(RIG))
    return p


def _run(*args):
    return CliRunner().invoke(ik, [str(a) for a in args], catch_exceptions=False)


def test_ik_json_result(rig, tmp_path):
    out = tmp_path / "r.json"
    r = _run(rig, "--handle", "fore=0.5,1.2,0.6", "--out", out)
    assert r.exit_code == 0, r.output
    assert "status CONVERGED" in r.output and "steps" in r.output and "loss" in r.output
    doc = json.loads(out.read_text())
    assert set(doc) >= {"pose", "tips", "loss", "steps", "status"}
    assert doc["status"] == "CONVERGED"
    assert len(doc["pose"]["upper"]) == 3 and len(doc["pose"]["fore"]) == 1
    assert 0 <= doc["pose"]["fore"][0] <= 150  # degrees, inside the hinge limits
    assert_allclose(doc["tips"]["fore"], [0.5, 1.2, 0.6], atol=1e-5)
    # the pose in degrees reproduces the tips through FK
    skel = animkit.load(rig).skeleton
    pose = np.zeros((3, 3))
    pose[0] = np.deg2rad(doc["pose"]["upper"])
    pose[1, 0] = np.deg2rad(doc["pose"]["fore"][0])
    pose[2] = np.deg2rad(doc["pose"]["hand"])
    assert_allclose(forward_kinematics(skel, pose).tips[1], doc["tips"]["fore"], atol=1e-9)
    # the result is a valid start pose: solving again takes 0 steps
    out2 = tmp_path / "r2.json"
    r = _run(rig, "--handle", "fore=0.5,1.2,0.6", "--pose", out, "--method", "ccd", "--out", out2)
    assert r.exit_code == 0, r.output
    assert json.loads(out2.read_text())["steps"] == 0


def test_ik_bvh_and_glb_out(rig, tmp_path):
    for name in ("r.bvh", "r.glb"):
        r = _run(rig, "--handle", "fore=0.5,1.2,0.6", "--handle", "hand=0.6,1.3,0.9@0.5", "--out",
                 tmp_path / name)
        assert r.exit_code == 0, r.output
        assert (tmp_path / name).stat().st_size > 0
    scene = animkit.load(tmp_path / "r.bvh")
    assert scene.skeleton.n_bones >= 3


def test_ik_errors(rig, tmp_path):
    from animkit.cli.main import main

    def err(*args):
        with pytest.raises(SystemExit) as e:
            main(["ik", *map(str, args)])
        return e.value.code

    out = tmp_path / "x.json"
    assert err(rig, "--handle", "nope=1,2,3", "--out", out) == 1
    assert err(rig, "--handle", "fore=1,2", "--out", out) == 1
    assert err(rig, "--handle", "fore=nan,1,2", "--out", out) == 1
    assert err(rig, "--handle", "fore=1,2,3", "--out", tmp_path / "x.txt") == 1
    bad = tmp_path / "bad.json"
    bad.write_text('{"pose": {"upper": [1, 2]}}')
    assert err(rig, "--handle", "fore=1,2,3", "--pose", bad, "--out", out) == 1
    assert not out.exists()


@pytest.mark.parametrize(
    ("extra", "code", "match"),
    [(("--handle", "fore=1,,2,3"), 1, "empty number"),
     (("--handle", "fore=1,2,3,"), 1, "empty number"),
     (("--handle", "=1,2,3"), 1, "bone name before '=' is empty"),
     (("--handle", "fore=1,2,3@x"), 1, "weight 'x' is not a number"),
     (("--handle", "fore=1e300,0,0"), 1, "finite"),
     (("--handle", "fore=1,2,3", "--steps", "99999999999999999999"), 1, "--steps must be in 0..1000000"),
     (("--handle", "fore=1,2,3", "--method", "bogus"), 2, "'bogus' is not one of"),
     ((), 2, "Missing option '--handle'")],
)
def test_ik_errors_are_one_line(rig, tmp_path, capsys, extra, code, match):
    from animkit.cli.main import main

    out = tmp_path / "x.json"
    with pytest.raises(SystemExit) as e:
        main(["ik", str(rig), *extra, "--out", str(out)])
    assert e.value.code == code
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("animkit: error:") and match in lines[0], lines
    assert not out.exists()


def test_ik_missing_files_are_named(rig, tmp_path, capsys):
    from animkit.cli.main import main

    cases = [([str(tmp_path / "none.json"), "--handle", "fore=1,2,3", "--out", str(tmp_path / "x.json")],
              "none.json: No such file"),
             ([str(rig), "--handle", "fore=1,2,3", "--out", str(tmp_path / "nodir" / "x.json")],
              "output folder"),
             ([str(rig), "--handle", "fore=1,2,3", "--pose", str(tmp_path / "nopose.json"),
               "--out", str(tmp_path / "x.json")], "nopose.json")]
    for argv, match in cases:
        with pytest.raises(SystemExit) as e:
            main(["ik", *argv])
        assert e.value.code == 1
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and match in err and ".tmp" not in err, err
    assert not (tmp_path / "x.json").exists()


def test_ik_bvh_out_matches_json_tips_on_rolled_hinged_rig(tmp_path):
    """--out .bvh writes the solved pose itself: FK of the re-read BVH puts every tip where the JSON result says,
    also with roll, a hinge about y and a piston (which BVH can only store as Euler + position channels)."""
    from animkit.io.bvh import read_bvh

    rig = {"base": [0, 0, 0], "bones": [
        {"name": "upper", "parent": None, "extent": [0, 1, 0.2], "joint": "ball", "roll": 25},
        {"name": "fore", "parent": "upper", "extent": [0, 1, 0], "joint": "hinge", "axis": "y"},
        {"name": "slide", "parent": "fore", "extent": [0, 0.2, 0], "joint": "piston", "axis": "y"},
        {"name": "hand", "parent": "slide", "extent": [0, 0.3, 0], "joint": "ball", "roll": -30}]}
    p = tmp_path / "arm.json"
    p.write_text(json.dumps(rig))
    args = ("--handle", "fore=0.5,1.2,0.6", "--handle", "hand=0.6,1.3,0.9@0.5")
    assert _run(p, *args, "--out", tmp_path / "r.json").exit_code == 0
    assert _run(p, *args, "--out", tmp_path / "r.bvh").exit_code == 0
    res = json.loads((tmp_path / "r.json").read_text())
    d = read_bvh(tmp_path / "r.bvh")
    tr = None if d.motion.translations is None else d.motion.translations[0]
    fk = forward_kinematics(d.skeleton, d.motion.rotations[0], tr)
    # one frame: every joint's translation is constant, so it is in its OFFSET (no position channels off the
    # root, the form every BVH reader agrees on); a bone ends where its first child starts (the piston's slide
    # included), the leaves at their End Sites
    kids = d.skeleton.children
    tip_of = {n: fk.positions[kids[j][0]] if kids[j] else fk.tips[j] for j, n in enumerate(d.skeleton.names)}
    assert_allclose(tip_of["hand"], res["tips"]["hand"], atol=1e-5)
    assert_allclose(tip_of["slide"], res["tips"]["slide"], atol=1e-5)
    assert_allclose(fk.positions[d.skeleton.index("hand")], res["tips"]["slide"], atol=1e-5)
    assert all(len(c) == 3 for c in d.channels[1:])  # rotations only off the root


def test_ik_result_is_a_start_pose_with_free_root_translations(tmp_path, capsys):
    """On a BVH rig (free root) the result's pose AND root translation feed back via --pose: already solved."""
    from _helpers import DATA

    bvh = DATA / "bvh" / "cmu_02_01.bvh"
    args = ("--handle", "LeftHand=10,10,10", "--handle", "RightFoot=0,0,0")
    first, second = tmp_path / "a.json", tmp_path / "b.json"
    assert _run(bvh, *args, "--out", first).exit_code == 0
    a = json.loads(first.read_text())
    assert a["status"] == "CONVERGED" and a["translations"]["Hips"] != [0.0, 0.0, 0.0]
    assert _run(bvh, *args, "--pose", first, "--out", second).exit_code == 0
    b = json.loads(second.read_text())
    assert b["status"] == "CONVERGED" and b["steps"] <= 1
    assert_allclose(b["translations"]["Hips"], a["translations"]["Hips"], atol=1e-6)
    assert_allclose(b["tips"]["LeftHand"], [10, 10, 10], atol=1e-4)


@pytest.mark.parametrize(("translations", "match"), [
    ({"Nope": [0, 0, 0]}, "unknown bone"), ({"LeftHand": [0, 0, 0]}, "only free roots translate"),
    ({"Hips": [0, 0]}, "3 finite numbers"), ([1, 2, 3], "expected an object")])
def test_ik_bad_start_translations(tmp_path, capsys, translations, match):
    from _helpers import DATA
    from animkit.cli.main import main

    p = tmp_path / "start.json"
    p.write_text(json.dumps({"pose": {}, "translations": translations}))
    with pytest.raises(SystemExit) as e:
        main(["ik", str(DATA / "bvh" / "cmu_02_01.bvh"), "--handle", "LeftHand=1,2,3", "--pose", str(p),
              "--out", str(tmp_path / "r.json")])
    assert e.value.code == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "/translations" in err and match in err, err


def test_ik_glb_out_places_joints_at_parent_tips(tmp_path):
    """--out .glb: the exported node world positions (sampled at t=0) sit at the JSON result's parent tips."""
    pytest.importorskip("animkit.io.gltf")
    from animkit.io.bake import bake_file

    rig = {"base": [0, 0, 0], "bones": [
        {"name": "upper", "parent": None, "extent": [0, 1, 0.2], "joint": "ball", "roll": 25},
        {"name": "fore", "parent": "upper", "extent": [0, 1, 0], "joint": "hinge", "axis": "y"},
        {"name": "hand", "parent": "fore", "extent": [0, 0.3, 0], "joint": "ball", "roll": -30}]}
    p = tmp_path / "arm.json"
    p.write_text(json.dumps(rig))
    args = ("--handle", "fore=0.5,1.2,0.6", "--handle", "hand=0.6,1.3,0.9@0.5")
    assert _run(p, *args, "--out", tmp_path / "r.json").exit_code == 0
    assert _run(p, *args, "--out", tmp_path / "r.glb").exit_code == 0
    res = json.loads((tmp_path / "r.json").read_text())
    z = bake_file(tmp_path / "r.glb", tmp_path / "g.npz", matrices=True, times=(0.0,))
    names = [str(n) for n in z["node_names"]]
    pos = {n: z["node_world"][0, i, :3, 3] for i, n in enumerate(names)}
    assert_allclose(pos["fore"], res["tips"]["upper"], atol=1e-5)
    assert_allclose(pos["hand"], res["tips"]["fore"], atol=1e-5)
