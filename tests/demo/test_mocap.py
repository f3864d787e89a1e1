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


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    return run_mocap_demo(WALK, tmp_path_factory.mktemp("mocap"), fps=24, frames=5, size=(96, 72), progress=False,
                          backend="numpy")


def test_mocap_demo_writes_gif_glb_and_summary(demo):
    res = demo
    n_bones = len(BONE_NAMES)  # the humanoid with its ponytail (26 bones)
    assert res.n_frames == 5 and res.poses.shape == (5, n_bones, 3)
    assert {"glb", "summary"} <= set(res.files) and ("gif" in res.files or "frames" in res.files)
    assert res.files["glb"].name == "mocap.glb"
    doc = read_gltf(res.files["glb"])
    assert [a.name for a in doc.animations] == ["cmu_02_01"] and doc.meshes[0].primitives[0].positions.shape[0] > 1000
    # the whole clip (2.858 s) resampled to 24 fps by frame_times: 70 frames, the end key the last at 69 / 24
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


def _segment_distance(p, a, b):
    """Distance (...,) of points p to segments a-b (..., 3), by hand."""
    ab = b - a
    u = np.clip(np.sum((p - a) * ab, -1) / np.maximum(np.sum(ab * ab, -1), 1e-300), 0.0, 1.0)
    return np.linalg.norm(p - (a + u[..., None] * ab), axis=-1)


def test_the_ponytail_swings_on_the_mocap_and_stays_out_of_the_body(demo):
    from animkit.characters import PONYTAIL, default_character

    ch = default_character()
    sk = ch.skeleton
    tail = [sk.index(n) for n in PONYTAIL]
    motion = demo.extras["retarget"].result.motion  # the whole clip, as written to the glb
    assert motion.n_frames == 70  # frame_times: 0 .. 68 / 24 and the end key (labelled 69 / 24)
    # the ponytail has no mocap counterpart: the spring bones swing it, frame to frame
    swing_deg = np.degrees(np.ptp(motion.rotations[:, tail], axis=0).max())
    assert swing_deg > 10.0, swing_deg
    assert np.array_equal(demo.poses, motion.rotations[:5])
    # every ponytail joint and tip stays outside the head sphere and the neck and upper-back capsules (by hand)
    fk = motion.fk(backend="numpy")
    w = fk.local_from_bone
    pts = np.concatenate([fk.positions[:, tail[1:]], fk.tips[:, tail]], axis=1)  # (F, 7, 3): ponytail_1 sits on hair
    springs = ch.springs
    hit = float(springs.hit_radius.max())
    for c in springs.colliders:
        cw = w[:, sk.index(c.bone)]
        head = np.einsum("fij,j->fi", cw[:, :3, :3], c.offset) + cw[:, :3, 3]
        end = head if c.tail is None else np.einsum("fij,j->fi", cw[:, :3, :3], c.tail) + cw[:, :3, 3]
        gap = _segment_distance(pts, head[:, None], end[:, None]) - c.radius - hit
        assert gap.min() > -1e-6, (c.name, gap.min())
    sw = demo.extras["springs"]
    assert sw["bones"] == PONYTAIL and sw["max_swing_deg"] > 10.0 and sw["min_clearance_m"] >= 0.0
    # the glb plays the swung ponytail: its ponytail_3 node's rotation keys vary over the clip
    doc = read_gltf(demo.files["glb"])
    node = [n.name for n in doc.nodes].index("ponytail_3")
    anim = doc.animations[0]
    ch3 = next(c for c in anim.channels if c.node == node and c.path == "rotation")
    q = anim.samplers[ch3.sampler].output
    assert np.degrees(2 * np.arccos(np.clip(np.abs(q @ q[0]), 0, 1))).max() > 5.0
    assert "springs     : ponytail_1, ponytail_2, ponytail_3, ponytail_4 (unmapped, swung by spring bones" \
        in demo.summary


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
