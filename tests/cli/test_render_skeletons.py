"""``animkit render`` on skeleton-only files: a glb without meshes falls back to its bones, JSON rigs render their
rest pose, and capsule radii follow the skeleton's size (a metre-scale and a CMU-unit BVH look alike)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from _helpers import DATA, run_cli
from animkit.io.bvh import read_bvh, write_bvh
from animkit.render import load_drawables

CMU = DATA / "bvh" / "cmu_02_01.bvh"




def test_skeleton_only_glb_renders_its_bones(tmp_path: Path) -> None:
    glb = tmp_path / "w.glb"
    assert run_cli("convert", CMU, glb, "--no-mesh") == 0
    src = load_drawables(glb, still=True)
    assert len(src.meshes) == 1 and "no mesh, the skeleton" in src.description
    assert run_cli("render", glb, "-o", tmp_path / "w.png", "--backend", "numpy", "--size", "64x48") == 0
    assert (tmp_path / "w.png").read_bytes()[:4] == b"\x89PNG"
    # and the demo on it (its summary lists the render)
    assert run_cli("demo", "--model", glb, "--out", tmp_path / "demo", "--frames", "3", "--size", "64x48") == 0


def test_json_rig_renders_its_rest_pose(tmp_path: Path) -> None:
    rig = {"bones": [{"name": "upper", "parent": None, "extent": [0, 1, 0], "radius": 5.0},
                     {"name": "fore", "parent": "upper", "extent": [1, 0, 0]}]}
    p = tmp_path / "arm.json"
    p.write_text(json.dumps(rig))
    src = load_drawables(p, still=True)
    pos = np.asarray(src.meshes[0].positions)[0]
    # radius 5 on a 1-unit bone is capped at a quarter of the length
    assert np.ptp(pos[:, 2]) <= 2 * 0.25 + 1e-9
    assert run_cli("render", p, "-o", tmp_path / "arm.png", "--backend", "numpy", "--size", "64x48") == 0


def test_capsule_radii_follow_the_skeleton_size(tmp_path: Path) -> None:
    d = read_bvh(CMU)
    from animkit.rig.motion import Motion

    m = d.motion
    f = 0.056444  # CMU units -> metres
    from dataclasses import replace

    small = Motion.from_arrays(replace(d.skeleton, offsets=d.skeleton.offsets * f, extents=d.skeleton.extents * f),
                               m.rotations, None if m.translations is None else m.translations * f,
                               frame_time=m.frame_time)
    write_bvh(tmp_path / "m.bvh", small)
    a = np.asarray(load_drawables(CMU, still=True).meshes[0].positions)[0]
    b = np.asarray(load_drawables(tmp_path / "m.bvh", still=True).meshes[0].positions)[0]
    # the same figure at 1/17.7 the size: the capsule mesh scales with it (not one blob of fixed radius)
    assert a.shape == b.shape
    np.testing.assert_allclose(np.ptp(b, axis=0) / f, np.ptp(a, axis=0), rtol=1e-3)
