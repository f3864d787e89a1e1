"""Blender 5.0 (``pip install bpy``) reads animkit's files as animkit does: joints, skinned vertices, BVH from both
of animkit's BVH writers' sources, leaf bones, the armature's name, and the demo's keyed light / camera / colour.

Blender runs in a subprocess (``blender_probe.py``) with a Python that has bpy: ``ANIMKIT_BPY_PYTHON`` (e.g. a
venv with ``pip install bpy``), or this interpreter when it can import bpy.  Skips otherwise (bpy is a 400 MB
wheel: not a CI dependency).  Blender is Z-up: its importers map Y-up (x, y, z) to (x, -z, y), and so do the
comparisons here.
"""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from _helpers import DATA, SHARED, run_cli
from animkit.animation import frame_times

PROBE = Path(__file__).with_name("blender_probe.py")
CMU = DATA / "bvh" / "cmu_02_01.bvh"
FOX = DATA / "gltf" / "Fox" / "glTF-Binary" / "Fox.glb"
CESIUM = SHARED / "gltf" / "CesiumMan" / "glTF-Binary" / "CesiumMan.glb"
Z_UP = np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])  # Blender's importers: (x, y, z) -> (x, -z, y)


def _bpy_python() -> str | None:
    env = os.environ.get("ANIMKIT_BPY_PYTHON")
    if env:
        return env
    return sys.executable if importlib.util.find_spec("bpy") is not None else None


BPY = _bpy_python()
if BPY is None and os.environ.get("ANIMKIT_REQUIRE_BPY") == "1":  # CI installed it: these tests must run
    raise RuntimeError("ANIMKIT_REQUIRE_BPY=1 but no Python with bpy (set ANIMKIT_BPY_PYTHON)")
pytestmark = pytest.mark.skipif(BPY is None, reason="no Python with bpy (pip install bpy; set ANIMKIT_BPY_PYTHON)")


def blender(path: Path, times: Any, animation: str | None = None, vertices: bool = False) -> dict[str, Any]:
    out = path.with_suffix(".blender.json")
    cmd = [str(BPY), str(PROBE), str(path), str(out), "--times", ",".join(f"{t:.9f}" for t in times)]
    if animation is not None:
        cmd += ["--animation", animation]
    if vertices:
        cmd.append("--vertices")
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=600, check=False)
    assert res.returncode == 0, res.stderr[-2000:]
    data: dict[str, Any] = json.loads(out.read_text())
    return data


def _joint_errors(bl: dict[str, Any], ours: dict[str, np.ndarray]) -> np.ndarray:
    """Distances (F, J) between Blender's bone heads and our joint positions (Y-up, mapped to Z-up), by name."""
    names = [n for n in ours if n in bl["frames"][0]["bones"]]
    assert len(names) >= 0.9 * len(ours), (len(names), len(ours))
    got = np.array([[fr["bones"][n] for n in names] for fr in bl["frames"]])
    want = np.stack([ours[n] for n in names], axis=1) @ Z_UP.T
    return np.asarray(np.linalg.norm(got - want, axis=-1))


def _gltf_joints(path: Path, animation: str | None, times: Any) -> dict[str, np.ndarray]:
    from animkit.io.gltf import bake, read_gltf

    doc = read_gltf(path)
    w = bake(doc, animation, times=times)["node_world"][..., :3, 3]
    joints = {int(j) for sk in doc.skins for j in sk.joints}
    return {doc.nodes[j].name: w[:, j] for j in sorted(joints)}


@pytest.mark.parametrize("model,animation", [(FOX, "Walk"), (CESIUM, None)])
def test_glb_copy_in_blender(tmp_path: Path, model: Path, animation: str | None) -> None:
    if not model.exists():
        pytest.skip(f"{model.name} not available")
    from animkit.io.gltf import bake, read_gltf

    out = tmp_path / f"{model.stem}.glb"
    assert run_cli("convert", model, out) == 0
    doc = read_gltf(out)
    name = animation or doc.animations[0].name
    # at the file's own key times: Blender interpolates quaternion keys component-wise (then normalizes) where
    # glTF slerps, so between keys they differ by design (measured below, not asserted)
    a = doc.animations[doc.animation_index(name)]
    times = a.samplers[0].input[::3]
    between = frame_times(a.duration, 30)[1::4]
    e_between = _joint_errors(blender(out, between, name), _gltf_joints(out, name, between))
    bl = blender(out, times, name, vertices=True)
    err = _joint_errors(bl, _gltf_joints(out, name, times))
    b = bake(doc, name, times=times)
    key = next(k for k in b if k.startswith("vertices"))
    ours_v = b[key] @ Z_UP.T
    mesh = max(bl["frames"][0]["vertices"], key=lambda k: len(bl["frames"][0]["vertices"][k]))
    from scipy.spatial import cKDTree

    v_err = 0.0
    for f, fr in enumerate(bl["frames"]):
        got = np.asarray(fr["vertices"][mesh])
        d1, _ = cKDTree(got).query(ours_v[f])
        d2, _ = cKDTree(ours_v[f]).query(got)
        v_err = max(v_err, float(d1.max()), float(d2.max()))
    size = float(np.ptp(ours_v.reshape(-1, 3), axis=0).max())
    print(f"Blender vs animkit on the {model.name} copy: joints median {np.median(err) / size:.2e}, max "
          f"{err.max() / size:.2e}; vertices max {v_err / size:.2e} of the {size:.4g}-unit size (between keys, "
          f"where Blender lerps quaternion components: joints max {e_between.max() / size:.2e})")
    assert err.max() < 1e-5 * size and v_err < 1e-5 * size


@pytest.mark.parametrize("source", ["cesium", "fox", "ik"])
def test_bvh_in_blender(tmp_path: Path, source: str) -> None:
    """Blender's BVH importer lets the root's position channels replace its OFFSET (three.js adds them): the
    written files read the same joints in Blender as in animkit (the issue measured a median error of 0.82 units
    on the 1.15-unit CesiumMan and 50.6 on the 111-unit Fox before)."""
    from animkit.io.bvh import read_bvh
    from animkit.rig import forward_kinematics

    out = tmp_path / f"{source}.bvh"
    if source == "cesium":
        if not CESIUM.exists():
            pytest.skip("CesiumMan not available")
        assert run_cli("convert", CESIUM, out) == 0
    elif source == "fox":
        assert run_cli("convert", FOX, out, "--animation", "Walk") == 0
    else:
        assert run_cli("ik", CMU, "--handle", "LeftHand=10,15,5", "--out", out) == 0
    d = read_bvh(out)
    times = d.motion.times[:: max(1, d.motion.n_frames // 6)]
    idx = np.rint(times / d.motion.frame_time).astype(int)
    fk = forward_kinematics(d.skeleton, d.motion.rotations[idx],
                            None if d.motion.translations is None else d.motion.translations[idx])
    ours = {n: fk.positions[:, j] for j, n in enumerate(d.skeleton.names)}
    err = _joint_errors(blender(out, times), ours)
    size = float(np.ptp(fk.positions.reshape(-1, 3), axis=0).max())
    print(f"Blender BVH import vs animkit on {source}.bvh: median {np.median(err):.3g}, max {err.max():.3g} units "
          f"({err.max() / size:.2e} of the {size:.4g}-unit size)")
    assert err.max() < 1e-4 * size


def test_bvh_to_glb_armature_name_and_leaf_bones_in_blender(tmp_path: Path) -> None:
    from animkit.io.bvh import read_bvh

    out = tmp_path / "walk.glb"
    assert run_cli("convert", CMU, out) == 0
    bl = blender(out, [0.0])
    assert [a["data"] for a in bl["armatures"]] == ["cmu_02_01"]  # was "skin" for every export
    src = read_bvh(CMU)
    # every joint and every End Site is a bone: 31 + 7 points, each leaf segment visible
    assert len(bl["frames"][0]["bones"]) == src.skeleton.n_bones + len(src.end_sites) == 38


def test_demo_glb_light_camera_colour_in_blender(tmp_path: Path) -> None:
    from animkit.demo import run_demo
    from animkit.demo.scenario import KNOB_COLOR, LIGHT, ZOOM

    r = run_demo(tmp_path / "demo", frames=12, size=(64, 48), progress=False)
    times = r.times[::2]
    bl = blender(r.files["glb"], times, "demo")
    keyed = {c.path: c for c in r.extras["clip"].channels}
    frames = bl["frames"]
    light_name = next(iter(frames[0]["lights"]))
    energy = np.array([fr["lights"][light_name]["energy"] for fr in frames])
    cam_name = next(iter(frames[0]["cameras"]))
    angle = np.array([fr["cameras"][cam_name]["angle_y"] for fr in frames])
    knob = np.array([fr["materials"]["knob"][:3] for fr in frames])
    want_i = keyed[LIGHT].sample(times)
    e_light = float(np.abs(energy / energy[0] - want_i / want_i[0]).max())  # Blender's units differ: ratios
    from animkit.io.gltf import read_gltf

    yfov0 = read_gltf(r.files["glb"]).cameras[0].yfov
    zoom = np.tan(yfov0 / 2) / np.tan(angle / 2)
    e_zoom = float(np.abs(zoom - keyed[ZOOM].sample(times)).max())
    e_knob = float(np.abs(knob - keyed[KNOB_COLOR].sample(times)).max())
    print(f"Blender vs the demo's keys: light (ratio) {e_light:.2e}, zoom {e_zoom:.2e}, knob colour {e_knob:.2e}")
    assert e_light < 1e-4 and e_zoom < 1e-3 and e_knob < 1e-4
