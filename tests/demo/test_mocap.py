"""``animkit demo --mocap FILE.bvh``: a CMU clip retargeted onto the built-in humanoid, skinned, rendered, exported."""

from __future__ import annotations

import numpy as np
import pytest

from _helpers import DATA
from animkit.characters import BONE_NAMES
from animkit.cli.main import main
from animkit.demo.mocap import run_mocap_demo
from animkit.errors import InvalidInputError
from animkit.io.gltf import read_gltf

WALK = DATA / "bvh" / "cmu_02_01.bvh"


def test_mocap_demo_writes_gif_glb_and_summary(tmp_path):
    res = run_mocap_demo(WALK, tmp_path, fps=24, frames=5, size=(96, 72), progress=False, backend="numpy")
    n_bones = len(BONE_NAMES)  # the humanoid with its ponytail (26 bones)
    assert res.n_frames == 5 and res.poses.shape == (5, n_bones, 3)
    assert {"glb", "summary"} <= set(res.files) and ("gif" in res.files or "frames" in res.files)
    assert res.files["glb"].name == "mocap.glb"
    doc = read_gltf(res.files["glb"])
    assert [a.name for a in doc.animations] == ["cmu_02_01"] and doc.meshes[0].primitives[0].positions.shape[0] > 1000
    # the whole clip (2.858 s) resampled to 24 fps by frame_times: 69 frames, the end key the last at 69 / 24
    assert doc.animations[0].duration == pytest.approx(69 / 24, abs=1e-6)
    text = res.files["summary"].read_text()
    assert "21 of 26 bones mapped" in text and "thigh_l" in text and "bone directions: median" in text
    if "gif" in res.files:
        from PIL import Image

        with Image.open(res.files["gif"]) as im:
            assert im.n_frames == 5 and im.size == (96, 72)
            im.seek(3)
            px = np.asarray(im.convert("RGB"))
        assert (np.abs(px.astype(int) - px[0, 0]).sum(axis=-1) > 60).mean() > 0.02  # the character is in view


def test_mocap_demo_command_and_errors(tmp_path, capsys):
    main(["demo", "--mocap", str(WALK), "--out", str(tmp_path), "--frames", "3", "--size", "64x48", "--no-progress",
          "--backend", "numpy"])
    out = capsys.readouterr().out
    assert out.startswith("animkit demo --mocap") and "mocap.glb" in out and "3 rendered" in out
    with pytest.raises(InvalidInputError, match=r"needs a \.bvh"):
        run_mocap_demo(DATA / "gltf" / "Fox" / "glTF-Binary" / "Fox.glb", tmp_path)
    with pytest.raises(SystemExit) as ex:
        main(["demo", "--mocap", str(WALK), "--model", str(WALK), "--out", str(tmp_path)])
    assert ex.value.code == 1
