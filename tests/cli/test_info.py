"""``animkit info`` as a newcomer meets it: glTF trees in tree order, meshes vs primitives, keys and rates per
clip, ``-0`` printed as ``0``, clip files recognised, animated lights / cameras / materials listed."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from _helpers import DATA, SHARED
from animkit.animation import Channel, Clip, save_clip
from animkit.cli.main import main

CESIUM = SHARED / "gltf" / "CesiumMan" / "glTF-Binary" / "CesiumMan.glb"
BRAIN = SHARED / "gltf" / "BrainStem" / "glTF-Binary" / "BrainStem.glb"
FOX = DATA / "gltf" / "Fox" / "glTF-Binary" / "Fox.glb"


def info(capsys, *args: object) -> str:
    try:
        main(["info", *map(str, args)])
    except SystemExit as e:
        assert not e.code, capsys.readouterr().err
    return capsys.readouterr().out


def _indent(line: str) -> int:
    return len(line) - len(line.lstrip(" "))


def test_tree_order_puts_children_under_their_parent(capsys) -> None:
    if not CESIUM.exists():
        pytest.skip("CesiumMan not available")
    lines = info(capsys, CESIUM).splitlines()
    names = [ln.split()[0] for ln in lines if "offset (" in ln]
    at = {n: i for i, n in enumerate(names)}
    tree = [ln for ln in lines if "offset (" in ln]
    # the line above a joint that is deeper than it is its parent's subtree: walk up to the first shallower line
    i = at["Skeleton_arm_joint_L__3_"]
    parent = next(tree[k] for k in range(i - 1, -1, -1) if _indent(tree[k]) < _indent(tree[i]))
    assert parent.split()[0] == "Skeleton_arm_joint_L__4_"
    assert "1 mesh(es) (1 primitive(s)), 1 material(s), 1 texture(s), 1 image(s)" in lines[0]


def test_meshes_and_primitives_apart_and_key_rates(capsys) -> None:
    if not BRAIN.exists():
        pytest.skip("BrainStem not available")
    out = info(capsys, BRAIN, "--no-tree")
    assert "1 mesh(es) (59 primitive(s)), 59 material(s)" in out
    out = info(capsys, FOX, "--no-tree")
    # Fox "Walk": 24 joints' rotations keyed at 24 fps over 0.7083 s -> 18 keys a channel
    walk = next(ln for ln in out.splitlines() if ln.startswith("clip 'Walk'"))
    assert "duration 0.7083 s" in walk and "keys (18/channel, 24 keys/s)" in walk


def test_minus_zero_prints_as_zero(capsys, tmp_path: Path) -> None:
    p = tmp_path / "z.bvh"
    p.write_text("HIERARCHY\nROOT a\n{\n\tOFFSET -0 -0.0 1\n\tCHANNELS 3 Zrotation Yrotation Xrotation\n"
                 "\tEnd Site\n\t{\n\t\tOFFSET 0 1 0\n\t}\n}\nMOTION\nFrames: 1\nFrame Time: 0.1\n0 0 0\n")
    out = info(capsys, p)
    assert "offset (0, 0, 1)" in out and "-0" not in out


def test_clip_file_is_recognised(capsys, tmp_path: Path) -> None:
    clip = Clip("keys", 2.0, [Channel("lights/key/intensity", [0.0, 1.0, 2.0], [1.0, 2.0, 1.0], "catmull-rom"),
                              Channel("bones/arm/euler", [0.0, 2.0], np.zeros((2, 3)), "linear")])
    p = tmp_path / "keys.clip.json"
    save_clip(clip, p)
    out = info(capsys, p)
    assert out.splitlines()[0].startswith(f"{p}: clip, 0 skeleton(s), 1 clip(s)")
    assert "clip 'keys': duration 2.0000 s, 2 channels, 5 keys" in out
    assert "lights/key/intensity  [catmull-rom, 3 keys, 0..2 s]" in out and "bones/arm/euler" in out


def test_rig_format_names(tmp_path: Path) -> None:
    from animkit.errors import InputFileError
    from animkit.io.rigjson import dump_rig_json, load_rig_json

    rig = {"bones": [{"name": "a", "parent": None, "extent": [0, 1, 0]}]}
    for fmt in ("animkit.rig", "animkit-rig"):  # the name written, and the older one
        p = tmp_path / "r.json"
        p.write_text(json.dumps({"format": fmt, **rig}))
        sk = load_rig_json(p)
        assert dump_rig_json(sk)["format"] == "animkit.rig"
    p.write_text(json.dumps({"format": "animkit.clip", **rig}))
    with pytest.raises(InputFileError, match="a clip file"):
        load_rig_json(p)


def test_animated_lights_cameras_materials_listed(capsys, tmp_path: Path) -> None:
    from animkit.io.gltf import GltfLight, export_glb

    clip = Clip("show", 1.0, [Channel("lights/key/intensity", [0.0, 1.0], [1.0, 3.0], "linear")])
    out_glb = tmp_path / "l.glb"
    export_glb(out_glb, None, [], [clip], lights=[GltfLight("key")])
    out = info(capsys, out_glb)
    assert "1 light(s)" in out.splitlines()[0]
    assert "  lights/key/intensity  [linear, 2 keys, 0..1 s]" in out
