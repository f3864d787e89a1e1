"""``animkit demo`` end to end on a few frames: outputs exist and are right, the rig obeys its limits, IK reaches.

The glb is checked with the Khronos glTF-Validator (tools/gltf-validator; skipped when node or the npm package is
missing, failing instead with ``ANIMKIT_REQUIRE_GLTF_VALIDATOR=1``) and re-imported with :func:`animkit.load`.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from numpy.testing import assert_allclose

import animkit
from animkit.cli.demo_cmd import demo as demo_cmd
from animkit.demo import DOOR, run_demo
from animkit.errors import InvalidInputError

ROOT = Path(__file__).resolve().parents[2]
TOOL = ROOT / "tools" / "gltf-validator"
N_FRAMES, SIZE = 6, (160, 120)
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    return run_demo(tmp_path_factory.mktemp("demo"), frames=N_FRAMES, fps=24, size=SIZE, progress=False)


def _validate(path: Path) -> dict:
    if shutil.which("node") is None or not (TOOL / "node_modules" / "gltf-validator").is_dir():
        msg = f"glTF-Validator not installed (run: npm ci --prefix {TOOL})"
        if os.environ.get("ANIMKIT_REQUIRE_GLTF_VALIDATOR") == "1":
            pytest.fail(msg)
        pytest.skip(msg)
    res = subprocess.run(["node", str(TOOL / "validate.mjs"), str(path)], capture_output=True, text=True,
                         timeout=300, check=False)
    assert res.returncode == 0, res.stderr
    return json.loads(res.stdout)[0]


def test_outputs_exist(result):
    for role in ("glb", "gif", "curves", "weights", "report", "clip", "summary"):
        assert role in result.files, role
        assert result.files[role].is_file() and result.files[role].stat().st_size > 100
    for role in ("curves", "weights"):
        assert result.files[role].read_bytes()[:8] == PNG_MAGIC
    summary = result.files["summary"].read_text()
    assert f"{N_FRAMES} frames" in summary and f"backend {result.backend}" in summary
    assert "demo.glb" in summary and "timings" in summary
    assert "catmull-rom" in result.files["report"].read_text()


def test_pngs_decode(result):
    from PIL import Image

    for role in ("curves", "weights"):
        with Image.open(result.files[role]) as im:
            im.verify()
    with Image.open(result.files["weights"]) as im:
        assert im.size == SIZE
        px = np.asarray(im.convert("RGB"), dtype=float)
    # the heat map has both cold (blue) and hot (red) vertices
    assert (px[..., 0] - px[..., 2] > 80).sum() > 20 and (px[..., 2] - px[..., 0] > 80).sum() > 20


def test_gif_has_every_frame_is_not_blank_and_moves(result):
    from PIL import Image

    with Image.open(result.files["gif"]) as im:
        assert im.size == SIZE
        assert im.n_frames == N_FRAMES
        frames = []
        for k in range(im.n_frames):
            im.seek(k)
            frames.append(np.asarray(im.convert("RGB"), dtype=float))
    frames_a = np.stack(frames)
    assert frames_a.reshape(N_FRAMES, -1).var(axis=1).min() > 100.0  # not a blank image
    diffs = np.abs(np.diff(frames_a, axis=0)).mean(axis=(1, 2, 3))
    assert np.all(diffs > 0.2), diffs  # every frame differs from the one before


def test_glb_validates(result):
    report = _validate(result.files["glb"])
    bad = [(m["code"], m.get("pointer", ""), m["message"]) for m in report["issues"]["messages"]
           if m["severity"] <= 1]
    assert bad == []
    assert report["issues"]["numErrors"] == 0 and report["issues"]["numWarnings"] == 0


def test_glb_reimports_with_the_same_rig_and_duration(result):
    scene = animkit.load(result.files["glb"])
    assert len(scene.skeletons) == 1
    assert scene.skeletons[0].n_bones == 26
    assert len(scene.clips) == 1
    assert scene.clips[0].duration == pytest.approx((N_FRAMES - 1) / 24, abs=1e-6)
    skinned = [m for m in scene.meshes if m.joints is not None]
    assert len(skinned) == 1 and skinned[0].positions.shape[0] > 2000


def test_glb_holds_the_keyed_light_camera_zoom_and_colour(result):
    """The clip's cameras/main/zoom, lights/key/intensity and materials/knob/color are KHR_animation_pointer
    tracks of demo.glb (zoom as the camera's yfov), read back as the keyed curves."""
    from animkit.demo.scenario import KNOB_COLOR, LIGHT, ZOOM

    scene = animkit.load(result.files["glb"])
    doc = scene.extras["document"]
    assert [c.name for c in doc.cameras] == ["main"] and [lt.name for lt in doc.lights] == ["key"]
    assert {m.name for m in doc.materials} == {"skin", "door", "knob"}
    by = {c.path: c for c in scene.clips[0].channels}
    keyed = {c.path: c for c in result.extras["clip"].channels}
    # cubic keys are baked at the demo's frames (linear between them): exact at every frame
    f = result.times
    assert np.allclose(by["lights/key/intensity"].sample(f), keyed[LIGHT].sample(f), atol=1e-6)
    assert np.allclose(by["materials/knob/color"].sample(f)[:, :3], keyed[KNOB_COLOR].sample(f), atol=1e-6)
    yfov0 = doc.cameras[0].yfov
    zoom = np.tan(yfov0 / 2) / np.tan(by["cameras/main/yfov"].sample(f) / 2)
    assert np.allclose(zoom, keyed[ZOOM].sample(f), atol=1e-5)


def test_limits_are_respected_in_every_frame(result):
    from animkit.characters import default_character

    sk = default_character().skeleton
    poses = result.poses
    assert poses.shape == (N_FRAMES, sk.n_bones, 3)
    lo = np.where(sk.dof_mask, sk.lower, 0.0)
    hi = np.where(sk.dof_mask, sk.upper, 0.0)
    assert np.all(poses >= lo - 1e-9) and np.all(poses <= hi + 1e-9)
    # the inactive components (hinge y/z, fixed joints) stay at zero
    assert np.all(poses[:, ~sk.dof_mask] == 0.0)


def test_the_ponytail_swings_and_stays_out_of_the_body(result):
    from animkit.characters import PONYTAIL, default_character

    sk = default_character().skeleton
    swing = result.extras["springs"]
    assert swing["bones"] == PONYTAIL
    assert swing["max_swing_deg"] > 5.0 and swing["min_clearance_m"] > -1e-6
    tail = [sk.index(n) for n in PONYTAIL]
    assert np.ptp(result.poses[:, tail], axis=0).max() > np.radians(5)  # it moves over the clip
    assert "springs     : ponytail_1" in result.summary


def test_ik_reaches_the_doorknob_at_the_keyed_frames(result):
    kf = result.key_frames
    assert kf.tolist() == [0, 1, 3, 4, 5]
    knob = np.asarray(DOOR["knob"])
    for k in (kf[2], kf[4]):  # keyed on the knob
        assert np.linalg.norm(result.hand_tips[k] - knob) < 1e-3
    assert result.ik_errors.max() < 1e-3  # the hand follows its handle in every frame
    # and at the keyed frames the handle is where the keys put it
    clip = result.extras["clip"]
    ch = clip["handles/hand_r/target"]
    assert_allclose(result.targets[kf], ch.values, atol=1e-9)


def test_bad_arguments():
    with pytest.raises(InvalidInputError, match="spline"):
        run_demo("unused", spline="nope", progress=False)
    with pytest.raises(InvalidInputError, match="frames"):
        run_demo("unused", frames=1, progress=False)
    with pytest.raises(InvalidInputError, match="size"):
        run_demo("unused", size=(4, 4), progress=False)
    with pytest.raises(InvalidInputError, match="GiB"):
        run_demo("unused", frames=10_000, size=(1920, 1080), progress=False)


def test_cli_runs_and_reports(tmp_path):
    out = tmp_path / "cli"
    res = CliRunner().invoke(demo_cmd, ["--out", str(out), "--frames", "4", "--size", "96x72", "--spline",
                                        "linear", "--no-progress"])
    assert res.exit_code == 0, res.output
    assert "animkit demo" in res.output and (out / "demo.glb").is_file()
    res = CliRunner().invoke(demo_cmd, ["--spline", "wobbly"])
    assert res.exit_code != 0 and "wobbly" in res.output
    # registered in the lazy top-level group
    from animkit.cli.main import cli

    res = CliRunner().invoke(cli, ["demo", "--help"])
    assert res.exit_code == 0 and "--spline" in res.output and "--model" in res.output


def test_runs_without_the_viz_extra(tmp_path):
    """A trimmed install (no matplotlib, Pillow, imageio, moderngl, numba): numpy render, PNG frames, hints."""
    code = textwrap.dedent(f"""
        import sys
        for m in ("matplotlib", "PIL", "imageio", "imageio_ffmpeg", "moderngl", "numba"):
            sys.modules[m] = None  # makes "import m" raise ImportError
        from animkit.demo import run_demo
        r = run_demo({str(tmp_path)!r}, frames=3, size=(64, 48), progress=False)
        print(r.backend, sorted(r.files))
        print(r.summary)
    """)
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600, check=False)
    assert res.returncode == 0, res.stderr
    assert res.stdout.startswith("numpy")
    assert (tmp_path / "frames" / "frame_0002.png").read_bytes()[:8] == PNG_MAGIC
    assert (tmp_path / "weights_forearm_l.png").read_bytes()[:8] == PNG_MAGIC
    assert (tmp_path / "demo.glb").is_file()
    assert "matplotlib missing" in res.stdout and "Pillow missing" in res.stdout


@pytest.mark.parametrize("kind", ["step", "linear", "natural", "catmull-rom", "monotone", "tcb", "bspline", "eased"])
def test_every_spline_kind_keys_the_demo(kind):
    from animkit.characters import default_character
    from animkit.demo import demo_keys

    ch = default_character()
    clip = demo_keys(ch, 2.0, kind)
    t = np.linspace(0.0, 2.0, 9)
    s = clip.sample(t, backend="numpy")
    assert clip["bones/spine/euler"].kind == kind or kind in ("bspline", "eased")
    assert np.isfinite(np.concatenate([np.ravel(v) for v in s.values()])).all()
    zoom, light = s["cameras/main/zoom"], s["lights/key/intensity"]
    assert np.ptp(zoom) > 0.05 and np.ptp(light) > 0.2  # camera and light are animated
    # the handle always passes through its keys (Catmull-Rom when the kind is approximating)
    ch_t = clip["handles/hand_r/target"]
    assert_allclose(ch_t.sample(ch_t.times), ch_t.values, atol=1e-9)


def test_model_option_on_a_bvh_and_on_the_demo_glb(result, tmp_path):
    bvh = ROOT / "tests" / "data" / "bvh" / "cmu_02_01.bvh"
    r = run_demo(tmp_path / "bvh", frames=4, size=(96, 72), model=bvh, progress=False)
    assert r.files["gif"].is_file() and r.files["glb"].is_file() and r.files["summary"].is_file()
    assert "BVH cmu_02_01.bvh" in r.summary and r.n_frames == 4
    assert animkit.load(r.files["glb"]).skeletons[0].n_bones > 10
    g = run_demo(tmp_path / "glb", frames=3, size=(96, 72), model=result.files["glb"], progress=False)
    assert g.files["gif"].is_file() and g.files["weights"].read_bytes()[:8] == PNG_MAGIC
    assert g.files["curves"].read_bytes()[:8] == PNG_MAGIC


def test_glb_animation_reproduces_the_demo_skinning(result):
    """What a glTF player shows (the spec's skinning of the exported clip) is the demo's own LBS, frame by frame."""
    from animkit.characters import default_character
    from animkit.io.gltf import deformed_vertices, read_gltf

    doc = read_gltf(result.files["glb"])
    out = deformed_vertices(doc, 0, result.times)
    assert len(out) == 1
    player = next(iter(out.values()))
    ours = default_character().skin(result.poses, result.translations, backend="numpy")
    assert player.shape == ours.shape
    assert np.abs(player - ours).max() < 2e-4  # float32 file


def test_cli_bad_options_are_one_line_errors(tmp_path, capsys):
    from animkit.cli.main import main

    cases = [
        (["--spline", "wobbly"], 2, "'wobbly' is not one of"),
        (["--size", "abc"], 1, "--size must look like 480x360"),
        (["--size", "0x0"], 1, "size must be between"),
        (["--frames", "0"], 1, "frames must be an integer in [2, 10000]"),
        (["--frames", "x"], 2, "'x' is not a valid integer"),
        (["--fps", "nan"], 1, "fps must be in (0, 240]"),
        (["--model", str(tmp_path / "nofile.glb")], 2, "does not exist"),
        (["--bogus"], 2, "No such option '--bogus'"),
    ]
    for args, want_code, text in cases:
        try:
            code = main(["demo", "--out", str(tmp_path / "out"), "--no-progress", *args]) or 0
        except SystemExit as err:
            code = int(err.code or 0)
        lines = capsys.readouterr().err.strip().splitlines()
        assert code == want_code and len(lines) == 1, (args, lines)
        assert lines[0].startswith("animkit: error: ") and text in lines[0], (args, lines)
    assert not (tmp_path / "out").exists()
