"""``animkit clean`` and ``animkit reduce``: BVH and glTF in and out, reports, one-line errors."""

from __future__ import annotations

import numpy as np
import pytest

from _helpers import DATA, run_cli_captured
from animkit.io.bvh import read_bvh
from animkit.io.gltf import read_gltf
from animkit.io.motionfile import load_motion

WALK = DATA / "bvh" / "cmu_02_01.bvh"
WALK131 = DATA / "bvh" / "cmu_131_01_max.bvh"
FOX = DATA / "gltf" / "Fox" / "glTF-Binary" / "Fox.glb"


run = run_cli_captured  # (exit status, stdout, stderr) of `animkit ARGS` in-process


def test_help_lists_the_commands(capsys):
    code, out, _ = run(capsys, "--help")
    assert code == 0 and "clean" in out and "reduce" in out


def test_clean_bvh_to_bvh_with_report(capsys, tmp_path):
    out = tmp_path / "clean.bvh"
    png = tmp_path / "clean.png"
    code, text, err = run(capsys, "clean", str(WALK), "--out", str(out), "--despike", "--feet", "--report", str(png))
    assert code == 0, err
    assert "butterworth at 6 Hz" in text and "left skate, toe on the ground" in text and f"wrote {out}" in text
    assert png.read_bytes()[:4] == b"\x89PNG"
    src, got = read_bvh(WALK), read_bvh(out)
    assert got.motion.n_frames == src.motion.n_frames and got.channels == src.channels  # the file's layout
    assert np.abs(got.motion.rotations[0] - src.motion.rotations[0]).max() < 1e-7  # T-pose frame kept (6 decimals)
    assert np.abs(got.motion.rotations[1:] - src.motion.rotations[1:]).max() > 1e-3  # the take was cleaned


def test_clean_gltf_keeps_the_document(capsys, tmp_path):
    out = tmp_path / "fox.glb"
    code, _, err = run(capsys, "clean", str(FOX), "--out", str(out), "--animation", "Survey", "--report")
    assert code == 0, err
    src, got = read_gltf(FOX), read_gltf(out)
    assert len(got.meshes) == len(src.meshes) and len(got.skins) == len(src.skins)
    assert [a.name for a in got.animations] == [a.name for a in src.animations]
    # the cleaned animation plays the cleaned motion; the others are untouched
    assert got.animations[1].samplers[0].input.size == src.animations[1].samplers[0].input.size
    m_src = load_motion(FOX, animation="Survey").motion
    m_got = load_motion(out, animation="Survey").motion
    d = np.abs(m_got.fk(backend="numpy").positions - m_src.fk(backend="numpy").positions).max()
    assert 0 < d < 0.05 * 42.7  # filtered, but not far from the take (Fox is 42.7 units tall)


def test_reduce_to_glb_and_json(capsys, tmp_path):
    glb = tmp_path / "walk.glb"
    code, text, err = run(capsys, "reduce", str(WALK131), "--out", str(glb), "--tolerance", "0.01", "--report")
    assert code == 0, err
    assert "bounded, 1% of body height" in text and "greedy peer, 0.0001 per value" in text  # the peer rows
    doc = read_gltf(glb)
    kinds = {s.interpolation for s in doc.animations[0].samplers}
    assert "CUBICSPLINE" in kinds and "LINEAR" in kinds
    src = load_motion(WALK131)
    back = load_motion(glb, fps=src.motion.fps)  # the glTF sampler formulas at the original frames
    d = np.linalg.norm(back.motion.fk(backend="numpy").positions - src.motion.fk(backend="numpy").positions, axis=-1)
    from animkit.cleanup import body_height

    assert d.max() <= 0.01 * body_height(src.motion.skeleton) * (1 + 1e-4)  # float32 storage
    js = tmp_path / "walk.clip.json"
    code, _, err = run(capsys, "reduce", str(WALK131), "--out", str(js), "--tolerance", "0.5", "--units", "file")
    assert code == 0, err
    from animkit.animation import load_clip

    assert len(load_clip(js).channels) == 32


@pytest.mark.parametrize("args, message", [
    (["reduce", str(WALK), "--out", "{tmp}/x.bvh", "--tolerance", "0.01"], "BVH stores every frame"),
    (["reduce", str(WALK), "--out", "{tmp}/x.glb", "--tolerance", "0"], "--tolerance must be positive"),
    (["clean", str(WALK), "--out", "{tmp}/x.bvh", "--cutoff", "70"], "Nyquist"),
    (["clean", str(WALK), "--out", "{tmp}/x.bvh", "--report", "{tmp}/r.txt"], "--report writes a .png"),
    (["clean", str(WALK), "--out", "{tmp}/x.fbx"], "--out must be .bvh or .glb"),
    (["clean", str(WALK), "--out", "{tmp}/x.bvh", "--feet", "--feet-joints", "Lfoot"], "no joint named 'Lfoot'"),
])
def test_errors_are_one_line(capsys, tmp_path, args, message):
    code, _, err = run(capsys, *[a.format(tmp=tmp_path) for a in args])
    assert code == 1
    assert err.startswith("animkit: error:") and message in err and err.count("\n") == 1


def test_no_feet_names_the_option(capsys, tmp_path):
    text = WALK.read_text().replace("Foot", "Paw")
    src = tmp_path / "paws.bvh"
    src.write_text(text)
    code, _, err = run(capsys, "clean", str(src), "--out", str(tmp_path / "o.bvh"), "--feet")
    assert code == 1 and "--feet-joints" in err
    code, _, err = run(capsys, "clean", str(src), "--out", str(tmp_path / "o.bvh"), "--feet", "--feet-joints",
                       "LeftPaw,RightPaw")
    assert code == 0, err


def test_too_short_for_the_filter(capsys, tmp_path):
    lines = WALK.read_text().splitlines()
    i = next(k for k, ln in enumerate(lines) if ln.startswith("Frames:"))
    short = "\n".join([*lines[:i], "Frames: 5", lines[i + 1], *lines[i + 2:i + 7]]) + "\n"
    src = tmp_path / "short.bvh"
    src.write_text(short)
    code, _, err = run(capsys, "clean", str(src), "--out", str(tmp_path / "o.bvh"))
    assert code == 1 and "too short" in err
