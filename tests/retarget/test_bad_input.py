"""Bad input gets a clear error of animkit's own types: no names in common and no map, maps naming missing bones,
two targets on one source where that is ambiguous, cyclic (hierarchy-inverting) and non-bijective maps, reversed
maps, bad map files, files without skin or animation; the command line prints one ``animkit: error:`` line."""

from __future__ import annotations

import json

import numpy as np
import pytest

from _helpers import DATA
from animkit.characters import humanoid_skeleton
from animkit.cli.main import main
from animkit.errors import InputFileError, InvalidInputError
from animkit.io.bvh import read_bvh
from animkit.io.retargeting import load_retarget_source, load_retarget_target, retarget_file
from animkit.retarget import load_bone_map, map_bones, plan_retarget, retarget
from animkit.rig import Skeleton

WALK = DATA / "bvh" / "cmu_02_01.bvh"


@pytest.fixture(scope="module")
def walk():
    return read_bvh(WALK).motion


@pytest.fixture(scope="module")
def hum():
    return humanoid_skeleton()


def tail() -> Skeleton:
    """A five-bone chain along -z: nothing humanoid, no name any convention knows."""
    return Skeleton.from_arrays([f"tail_{i}" for i in range(5)], [-1, 0, 1, 2, 3], [[0, 1, 0]] + [[0, 0, -0.2]] * 4)


def test_no_common_names_and_no_map_lists_both_sets_and_how_to_map(walk):
    with pytest.raises(InvalidInputError) as err:
        map_bones(walk.skeleton, tail())
    msg = str(err.value)
    assert "target bones (5): tail_0, tail_1, tail_2, tail_3, tail_4" in msg
    assert "source bones (31): Hips, LHipJoint, LeftUpLeg" in msg
    assert '--map MAP.json' in msg and '{"tail_0": "Hips", "tail_1": "LHipJoint"}' in msg
    with pytest.raises(InvalidInputError, match="no bone of the target matches"):
        retarget(walk, tail())
    # with a map it works: the chain follows the spine
    m = retarget(walk, tail(), bone_map={"tail_0": "Hips", "tail_1": "LowerBack", "tail_2": "Spine"})
    assert m.n_frames == walk.n_frames and np.isfinite(m.rotations).all()


def test_map_naming_missing_bones(walk, hum):
    with pytest.raises(InvalidInputError, match=r"source no joint named 'LeftUpLegg'.*did you mean 'LeftUpLeg'"):
        map_bones(walk.skeleton, hum, {"thigh_l": "LeftUpLegg"})
    with pytest.raises(InvalidInputError, match=r"target no joint named 'thighh_l'.*did you mean 'thigh_l'.*keys"):
        map_bones(walk.skeleton, hum, {"thighh_l": "LeftUpLeg"})
    with pytest.raises(InvalidInputError, match="must be names"):
        map_bones(walk.skeleton, hum, {"thigh_l": 3})


def test_two_targets_on_one_source(walk, hum):
    with pytest.raises(InvalidInputError, match=r"ambiguous: source bone 'LeftUpLeg' drives target bones "
                                                r"'thigh_l' and 'thigh_r'"):
        map_bones(walk.skeleton, hum, {"thigh_l": "LeftUpLeg", "thigh_r": "LeftUpLeg"})
    # one above the other (a split bone) is not ambiguous: the lower one just keeps the upper one's orientation
    mp = map_bones(walk.skeleton, hum, {"spine": "Spine", "chest": "Spine"})
    assert mp.source_of("spine") == mp.source_of("chest") == "Spine"
    res = plan_retarget(walk.skeleton, hum, {"spine": "Spine", "chest": "Spine"}).apply(walk, report=False)
    assert np.isfinite(res.motion.rotations).all()


def test_cyclic_map_inverting_the_hierarchy(walk, hum):
    with pytest.raises(InvalidInputError, match=r"cyclic: target 'thigh_l' is above 'shin_l', but its source "
                                                r"'LeftLeg' is below 'LeftUpLeg'.*from the map"):
        map_bones(walk.skeleton, hum, {"thigh_l": "LeftLeg", "shin_l": "LeftUpLeg"})


def test_non_bijective_and_reversed_maps(walk, hum):
    # the earlier {source: target} form sending two sources to one target
    with pytest.raises(InvalidInputError, match="two source bones to one target bone"):
        retarget(walk, hum, {"LeftUpLeg": "thigh_l", "RightUpLeg": "thigh_l"})
    with pytest.raises(InvalidInputError, match="looks reversed"):
        map_bones(walk.skeleton, hum, {"LeftUpLeg": "thigh_l", "LeftLeg": "shin_l"})
    with pytest.raises(InvalidInputError, match="not both"):
        retarget(walk, hum, {"LeftUpLeg": "thigh_l"}, bone_map={"thigh_l": "LeftUpLeg"})


def test_bad_map_files(tmp_path):
    p = tmp_path / "map.json"
    p.write_text('{"thigh_l": "LeftUpLeg",}')
    with pytest.raises(InputFileError, match=r"map.json:1:\d+: invalid JSON"):
        load_bone_map(p)
    p.write_text('["thigh_l", "LeftUpLeg"]')
    with pytest.raises(InputFileError, match="must be a JSON object"):
        load_bone_map(p)
    p.write_text('{"thigh_l": ["LeftUpLeg"]}')
    with pytest.raises(InputFileError, match=r"at /thigh_l: the source bone of 'thigh_l' must be a name or null"):
        load_bone_map(p)
    p.write_text('{"thigh_l": null}')
    assert load_bone_map(p) == {"thigh_l": None}


def test_bad_files_and_options(tmp_path, walk, hum):
    with pytest.raises(InvalidInputError, match="has no skin"):
        load_retarget_target(DATA / "gltf" / "BoxAnimated" / "glTF-Binary" / "BoxAnimated.glb")
    with pytest.raises(InvalidInputError, match="has no skin"):
        load_retarget_source(DATA / "gltf" / "BoxAnimated" / "glTF-Binary" / "BoxAnimated.glb")
    with pytest.raises(InvalidInputError, match=r"OUT must be a \.glb, \.bvh or \.json"):
        retarget_file(WALK, "humanoid", tmp_path / "out.fbx")
    with pytest.raises(InvalidInputError, match="TARGET must be"):
        p = tmp_path / "char.fbx"
        p.write_bytes(b"x")
        load_retarget_target(p)
    with pytest.raises(FileNotFoundError):
        load_retarget_target(tmp_path / "missing.glb")
    with pytest.raises(InvalidInputError, match="fps must be a positive number"):
        load_retarget_source(WALK, fps=0)
    with pytest.raises(InvalidInputError, match="scale must be a positive number"):
        plan_retarget(walk.skeleton, hum, scale=-1.0)
    with pytest.raises(InvalidInputError, match="not on the plan's source skeleton"):
        plan_retarget(walk.skeleton, hum).apply(read_bvh(DATA / "bvh" / "cmu_131_01_max.bvh").motion)


def test_cli_errors_are_one_line(tmp_path, capsys):
    bad = tmp_path / "map.json"
    bad.write_text(json.dumps({"thigh_l": "LeftUpLegg"}))
    with pytest.raises(SystemExit) as ex:
        main(["retarget", str(WALK), "--onto", "humanoid", "--out", str(tmp_path / "o.glb"), "--map", str(bad)])
    assert ex.value.code == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("animkit: error: bone map: ") and "did you mean 'LeftUpLeg'" in err[0]
    assert not (tmp_path / "o.glb").exists()
    rig = tmp_path / "tail.json"
    rig.write_text(json.dumps({"bones": [{"name": f"tail_{i}", "parent": None if i == 0 else f"tail_{i - 1}",
                                          "extent": [0, 0, -0.2]} for i in range(3)]}))
    with pytest.raises(SystemExit) as ex:
        main(["retarget", str(WALK), "--onto", str(rig), "--out", str(tmp_path / "o.bvh")])
    assert ex.value.code == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no bone of the target matches" in err[0] and "--map MAP.json" in err[0]
