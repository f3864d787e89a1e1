"""BVH reader / writer on small hand-written files: conventions, round trips and every bad-input case."""

from __future__ import annotations

import io
import time
import warnings

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.spatial.transform import Rotation

from animkit.errors import InputFileError, InvalidInputError
from animkit.io.bvh import BVHWarning, bvh_from_motion, read_bvh, write_bvh

SMALL = """HIERARCHY
ROOT Hips
{
\tOFFSET 1 2 3
\tCHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation
\tJOINT Spine
\t{
\t\tOFFSET 0 1 0
\t\tCHANNELS 3 Zrotation Xrotation Yrotation
\t\tEnd Site
\t\t{
\t\t\tOFFSET 0 2 0
\t\t}
\t}
\tJOINT Leg
\t{
\t\tOFFSET 1 -1 0
\t\tCHANNELS 6 Xposition Yposition Zposition Xrotation Yrotation Zrotation
\t\tEnd Site
\t\t{
\t\t\tOFFSET 0 -3 0
\t\t}
\t}
}
MOTION
Frames: 3
Frame Time: 0.04
0 0 0 0 0 0 0 0 0 0 0 0 0 0 0
10 20 30 40 50 60 70 80 90 0.5 0.25 -0.5 15 -25 35
-1 -2 -3 -10 -20 -30 5 -5 15 0 0 0 0 0 0
"""


def write(tmp_path, text, name="t.bvh", mode="w"):
    p = tmp_path / name
    if isinstance(text, bytes):
        p.write_bytes(text)
    else:
        p.write_text(text, encoding="utf-8", newline="")
    return p


def rot(order, angles_deg):
    """Scipy reference: intrinsic rotations in the CHANNELS order (upper case = intrinsic = left-to-right product)."""
    return Rotation.from_euler(order, angles_deg, degrees=True).as_matrix()


def test_small_file_parse_and_fk(tmp_path):
    d = read_bvh(write(tmp_path, SMALL))
    sk, m = d.skeleton, d.motion
    assert sk.names == ("Hips", "Spine", "Leg")
    assert list(sk.parents) == [-1, 0, 0]
    assert sk.euler_orders == ("ZYX", "ZXY", "XYZ")
    assert sk.joint_kinds == ("free", "ball", "ball")
    assert_allclose(sk.offsets, [[1, 2, 3], [0, 1, 0], [1, -1, 0]])
    assert_allclose(sk.extents, [[0, 1, 0], [0, 2, 0], [0, -3, 0]])  # root: first child; others: End Site
    assert d.end_names == ("Spine_End", "Leg_End")
    assert m.n_frames == 3 and m.frame_time == 0.04
    assert_allclose(m.duration, 0.08)
    assert_allclose(m.rotations[1, 0], np.deg2rad([60, 50, 40]))  # (x, y, z) from Z=40 Y=50 X=60
    assert_allclose(m.rotations[1, 1], np.deg2rad([80, 90, 70]))  # Z=70 X=80 Y=90
    assert_allclose(m.translations[1, 0], [10, 20, 30])
    assert_allclose(m.translations[1, 2], [0.5, 0.25, -0.5])
    # FK of frame 1 against scipy, translate(OFFSET + channels) then rotate
    fk = m.fk()
    P = fk.local_from_bone[1]
    R0 = rot("ZYX", [40, 50, 60])
    assert_allclose(P[0, :3, :3], R0, atol=1e-12)
    assert_allclose(P[0, :3, 3], [11, 22, 33], atol=1e-12)
    assert_allclose(P[1, :3, :3], R0 @ rot("ZXY", [70, 80, 90]), atol=1e-12)
    assert_allclose(P[1, :3, 3], [11, 22, 33] + R0 @ [0, 1, 0], atol=1e-12)
    assert_allclose(P[2, :3, 3], [11, 22, 33] + R0 @ [1.5, -0.75, -0.5], atol=1e-12)
    assert_allclose(P[2, :3, :3], R0 @ rot("XYZ", [15, -25, 35]), atol=1e-12)
    # rest pose (frame 0, all zeros) = offsets chained
    assert_allclose(fk.positions[0], [[1, 2, 3], [1, 3, 3], [2, 1, 3]])


def test_position_mode_replace(tmp_path):
    """Non-zero root OFFSET and position channels on a non-root joint: 'replace' uses the channels instead."""
    p = write(tmp_path, SMALL)
    add = read_bvh(p)
    rep = read_bvh(p, position_mode="replace")
    P = rep.motion.fk().local_from_bone[1]
    R0 = rot("ZYX", [40, 50, 60])
    assert_allclose(P[0, :3, 3], [10, 20, 30], atol=1e-12)  # OFFSET (1,2,3) replaced
    assert_allclose(P[2, :3, 3], [10, 20, 30] + R0 @ [0.5, 0.25, -0.5], atol=1e-12)
    # frame 0 (zeros) puts the root at the origin under 'replace'
    assert_allclose(rep.motion.fk().positions[0, 0], [0, 0, 0], atol=1e-12)
    # both write back the file's numbers
    assert_allclose(rep.channel_values(), add.channel_values(), atol=1e-12)
    with pytest.raises(InvalidInputError, match="position_mode"):
        read_bvh(p, position_mode="ignore")


def test_round_trip_small(tmp_path):
    d = read_bvh(write(tmp_path, SMALL))
    out1 = tmp_path / "o1.bvh"
    write_bvh(out1, d)
    d2 = read_bvh(out1)
    assert_allclose(d2.channel_values(), d.channel_values(), atol=1e-6)
    assert d2.skeleton.same_as(d.skeleton)
    out2 = tmp_path / "o2.bvh"
    write_bvh(out2, d2)
    assert out1.read_bytes() == out2.read_bytes()
    # replace mode writes the same numbers back
    r = read_bvh(write(tmp_path, SMALL), position_mode="replace")
    out3 = tmp_path / "o3.bvh"
    write_bvh(out3, r)
    assert out3.read_bytes() == out1.read_bytes()


def test_motion_without_layout_writes(tmp_path, rng):
    d = read_bvh(write(tmp_path, SMALL))
    m = d.motion
    rt = bvh_from_motion(m)
    assert rt.channels[0] == ("Xposition", "Yposition", "Zposition", "Zrotation", "Yrotation", "Xrotation")
    assert rt.channels[1] == ("Zrotation", "Xrotation", "Yrotation")
    out = tmp_path / "m.bvh"
    write_bvh(out, m)
    back = read_bvh(out)
    assert_allclose(back.motion.fk().local_from_bone, m.fk().local_from_bone, atol=1e-5)


def test_one_and_two_rotation_channels_map_exactly(tmp_path):
    text = """HIERARCHY
ROOT r
{
 OFFSET 0 0 0
 CHANNELS 2 Yrotation Xrotation
 JOINT a
 {
  OFFSET 0 1 0
  CHANNELS 1 Zrotation
  JOINT b
  {
   OFFSET 0 1 0
   CHANNELS 0
   End Site
   {
    OFFSET 0 1 0
   }
  }
 }
}
MOTION
Frames: 1
Frame Time: 0.1
30 -40 25
"""
    d = read_bvh(write(tmp_path, text))
    sk = d.skeleton
    assert sk.euler_orders[0] == "YXZ" and sk.euler_orders[1] == "ZXY"
    assert sk.joint_kinds == ("ball", "ball", "fixed")
    assert sk.dof_mask.tolist() == [[True, True, False], [False, False, True], [False, False, False]]
    assert_allclose(d.motion.rotations[0], np.deg2rad([[-40, 30, 0], [0, 0, 25], [0, 0, 0]]))
    P = d.motion.fk().local_from_bone[0]
    Rr = rot("YX", [30, -40])
    assert_allclose(P[0, :3, :3], Rr, atol=1e-12)
    assert_allclose(P[1, :3, :3], Rr @ rot("Z", [25])[0] if rot("Z", [25]).ndim == 3 else Rr @ rot("Z", 25),
                    atol=1e-12)
    out = tmp_path / "o.bvh"
    write_bvh(out, d)
    assert "CHANNELS 2 Yrotation Xrotation" in out.read_text()
    assert "CHANNELS 1 Zrotation" in out.read_text()
    assert "CHANNELS 0" in out.read_text()


def test_several_roots(tmp_path):
    text = SMALL.replace("MOTION", "ROOT Prop\n{\n OFFSET 5 0 0\n CHANNELS 3 Xposition Yposition Zposition\n}\nMOTION")
    text = text.replace(" 15 -25 35\n", " 15 -25 35 1 1 1\n").replace(" 0 0 0 0 0 0\n", " 0 0 0 0 0 0 0 0 0\n")
    d = read_bvh(write(tmp_path, text))
    assert d.skeleton.roots == (0, 3)
    assert d.skeleton.joint_kinds[3] == "free"
    assert_allclose(d.motion.fk().positions[1, 3], [6, 1, 1])
    out = tmp_path / "o.bvh"
    write_bvh(out, d)
    assert_allclose(read_bvh(out).channel_values(), d.channel_values(), atol=1e-6)


def test_duplicate_joint_names_renamed(tmp_path):
    text = SMALL.replace("JOINT Leg", "JOINT Spine")
    with pytest.warns(BVHWarning, match="duplicate joint name"):
        d = read_bvh(write(tmp_path, text))
    assert d.skeleton.names == ("Hips", "Spine", "Spine.1")
    out = tmp_path / "o.bvh"
    write_bvh(out, d)
    assert out.read_text().count("JOINT Spine\n") == 2


@pytest.mark.parametrize("variant", ["crlf", "cr", "tabs", "bom", "mixed", "no-final-newline", "blank-lines"])
def test_line_endings_tabs_bom(tmp_path, variant):
    ref = read_bvh(write(tmp_path, SMALL, "ref.bvh"))
    text = SMALL
    if variant == "crlf":
        data = text.replace("\n", "\r\n").encode()
    elif variant == "cr":
        data = text.replace("\n", "\r").encode()
    elif variant == "tabs":
        data = text.replace(" ", "\t").encode()
    elif variant == "bom":
        data = b"\xef\xbb\xbf" + text.encode()
    elif variant == "mixed":
        lines = text.split("\n")
        data = "".join(ln + ("\r\n" if k % 3 == 0 else "\r" if k % 3 == 1 else "\n")
                       for k, ln in enumerate(lines[:-1])).encode()
    elif variant == "no-final-newline":
        data = text.rstrip("\n").encode()
    else:
        data = text.replace("MOTION", "\n\nMOTION").replace("\n10 20", "\n\n10 20").encode() + b"\n\n"
    d = read_bvh(write(tmp_path, data))
    assert_allclose(d.channel_values(), ref.channel_values())
    assert d.skeleton.same_as(ref.skeleton)


def test_crlf_split_across_chunks(tmp_path, monkeypatch):
    import animkit.io._bvh_read as bvh_read

    monkeypatch.setattr(bvh_read, "_CHUNK", 7)  # chunk boundaries fall everywhere, including between \r and \n
    ref = read_bvh(write(tmp_path, SMALL, "ref.bvh"))
    for ending in ("\r\n", "\r"):
        d = read_bvh(write(tmp_path, SMALL.replace("\n", ending)))
        assert_allclose(d.channel_values(), ref.channel_values())


def test_stream_input():
    d = read_bvh(io.BytesIO(SMALL.encode()))
    assert d.motion.n_frames == 3


# ------------------------------------------------------------------------------------------- bad input
def lines_of(text):
    return text.split("\n")


def expect_error(tmp_path, text, line, match):
    p = write(tmp_path, text)
    with pytest.raises(InputFileError, match=match) as ei:
        read_bvh(p)
    err = ei.value
    assert err.path == str(p)
    assert err.line == line, (str(err), line)
    assert str(err).startswith(f"{p}:{line}" if line is not None else f"{p}:")
    return err


def replace_line(text, lineno, new):
    ls = text.split("\n")
    ls[lineno - 1] = new
    return "\n".join(ls)


def delete_line(text, lineno):
    ls = text.split("\n")
    del ls[lineno - 1]
    return "\n".join(ls)


def test_empty_file(tmp_path):
    err = expect_error(tmp_path, "", None, "empty file")
    assert str(err).startswith(str(tmp_path / "t.bvh"))


def test_blank_file(tmp_path):
    expect_error(tmp_path, "\n\n  \n", 3, "no HIERARCHY")


def test_no_hierarchy(tmp_path):
    expect_error(tmp_path, SMALL.replace("HIERARCHY", "HIERARCHI"), 1, "expected HIERARCHY")


def test_no_root(tmp_path):
    expect_error(tmp_path, "HIERARCHY\nMOTION\nFrames: 0\nFrame Time: 0.1\n", 2, "no ROOT")
    expect_error(tmp_path, "HIERARCHY\n", 1, "no ROOT")


def test_no_motion(tmp_path):
    text = SMALL[: SMALL.index("MOTION")]
    expect_error(tmp_path, text, 24, "no MOTION")


def test_missing_open_brace(tmp_path):
    expect_error(tmp_path, delete_line(SMALL, 7), 7, "expected '\\{' after joint 'Spine'")


def test_missing_close_brace(tmp_path):
    # drop the End Site's closing brace of Spine: the MOTION line finds the root still open
    expect_error(tmp_path, delete_line(SMALL, 14), 24, "MOTION before the '}' closing joint 'Hips'")
    # drop the final brace and MOTION: end of file inside the root
    text = SMALL[: SMALL.index("}\nMOTION")]
    expect_error(tmp_path, text, 23, "missing '}' for joint 'Hips' opened at line 2")


def test_extra_close_brace(tmp_path):
    expect_error(tmp_path, SMALL.replace("}\nMOTION", "}\n}\nMOTION"), 25, "extra '}'")


def test_joint_outside_root(tmp_path):
    expect_error(tmp_path, SMALL.replace("}\nMOTION", "}\nJOINT x\n{\nOFFSET 0 0 0\n}\nMOTION"), 25,
                 "outside any ROOT")


def test_offset_wrong_count_and_missing(tmp_path):
    expect_error(tmp_path, replace_line(SMALL, 8, "\t\tOFFSET 0 1"), 8, "OFFSET needs 3 numbers, got 2")
    expect_error(tmp_path, replace_line(SMALL, 8, "\t\tOFFSET 0 1 a"), 8, "not a number")
    expect_error(tmp_path, delete_line(SMALL, 8), 13, "joint 'Spine' \\(line 6\\) has no OFFSET")


def test_channels_count_mismatch(tmp_path):
    expect_error(tmp_path, replace_line(SMALL, 9, "\t\tCHANNELS 3 Zrotation Xrotation"), 9, "says 3 channels but lists 2")
    expect_error(tmp_path, replace_line(SMALL, 9, "\t\tCHANNELS 2 Zrotation Xrotation Yrotation"), 9, "says 2")
    expect_error(tmp_path, replace_line(SMALL, 9, "\t\tCHANNELS x Zrotation"), 9, "count must be an integer")


def test_unknown_and_duplicate_channels(tmp_path):
    err = expect_error(tmp_path, replace_line(SMALL, 9, "\t\tCHANNELS 3 Zrotation Xrotation Wrotation"), 9,
                       "unknown channel 'Wrotation'")
    assert err.column == len("\t\tCHANNELS 3 Zrotation Xrotation ") + 1
    err = expect_error(tmp_path, replace_line(SMALL, 9, "\t\tCHANNELS 3 Zrotation Xrotation Zrotation"), 9,
                       "duplicate channel 'Zrotation'")
    assert err.column == len("\t\tCHANNELS 3 Zrotation Xrotation ") + 1  # the second one


def test_frames_missing_negative_noninteger(tmp_path):
    expect_error(tmp_path, delete_line(SMALL, 26), 26, "expected 'Frames: <count>'")
    expect_error(tmp_path, SMALL.replace("Frames: 3", "Frames: -1"), 26, "Frames must be >= 0")
    expect_error(tmp_path, SMALL.replace("Frames: 3", "Frames: 2.5"), 26, "Frames must be an integer")
    expect_error(tmp_path, SMALL.replace("Frames: 3", "Frames:"), 26, "Frames must be an integer")


def test_frames_larger_than_data(tmp_path):
    expect_error(tmp_path, SMALL.replace("Frames: 3", "Frames: 5"), 30, "Frames: 5 but the file ends after 3")


def test_frames_huge_header_is_bounded(tmp_path):
    t0 = time.perf_counter()
    expect_error(tmp_path, SMALL.replace("Frames: 3", "Frames: 1000000000000"), 30, "ends after 3")
    assert time.perf_counter() - t0 < 5


def test_frames_smaller_than_data_warns_and_keeps(tmp_path):
    with pytest.warns(BVHWarning, match="more frame lines"):
        d = read_bvh(write(tmp_path, SMALL.replace("Frames: 3", "Frames: 2")))
    assert d.motion.n_frames == 2


def test_frame_time_zero_negative_bad(tmp_path):
    expect_error(tmp_path, SMALL.replace("Frame Time: 0.04", "Frame Time: 0"), 27, "positive")
    expect_error(tmp_path, SMALL.replace("Frame Time: 0.04", "Frame Time: -0.1"), 27, "positive")
    expect_error(tmp_path, SMALL.replace("Frame Time: 0.04", "Frame Time: nan"), 27, "positive")
    expect_error(tmp_path, SMALL.replace("Frame Time: 0.04", "Frame Time: abc"), 27, "must be a number")
    expect_error(tmp_path, SMALL.replace("Frame Time: 0.04", "Frame Time: 1e-320"), 27, "below 1e-09 s")
    expect_error(tmp_path, SMALL.replace("Frame Time: 0.04", "Frame Tim 0.04"), 27, "expected 'Frame Time")


def test_truncated_last_line(tmp_path):
    text = SMALL.rstrip("\n")
    text = text[: text.rindex(" 5 -5")]
    expect_error(tmp_path, text, 30, "expected 15 values, got 6 \\(truncated last line\\?\\)")


def test_too_many_and_too_few_values(tmp_path):
    expect_error(tmp_path, replace_line(SMALL, 30, "1 " * 16), 30, "expected 15 values, got 16")
    expect_error(tmp_path, replace_line(SMALL, 30, "1 " * 14), 30, "expected 15 values, got 14")


@pytest.mark.parametrize("token", ["abc", "1,5", "0x10", "--1", "nan", "inf", "-inf", "NaN"])
def test_non_numeric_and_non_finite(tmp_path, token):
    ls = lines_of(SMALL)
    vals = ls[29].split()
    vals[4] = token
    ls[29] = " ".join(vals)
    err = expect_error(tmp_path, "\n".join(ls), 30, "not a number|non-finite")
    assert err.column == len(" ".join(vals[:4])) + 2


def test_deep_hierarchy_5000_parses(tmp_path):
    n = 5000
    parts = ["HIERARCHY", "ROOT j0", "{", "OFFSET 0 0 0", "CHANNELS 3 Zrotation Yrotation Xrotation"]
    for k in range(1, n):
        parts += [f"JOINT j{k}", "{", "OFFSET 0 1 0", "CHANNELS 1 Zrotation"]
    parts += ["End Site", "{", "OFFSET 0 1 0", "}"] + ["}"] * n
    parts += ["MOTION", "Frames: 1", "Frame Time: 0.1", " ".join(["0"] * 3 + [f"{360 / n}"] * (n - 1))]
    d = read_bvh(write(tmp_path, "\n".join(parts) + "\n"))
    assert d.skeleton.n_bones == n
    fk = d.motion.fk()
    assert np.isfinite(fk.tips).all()
    out = tmp_path / "o.bvh"
    write_bvh(out, d)
    assert read_bvh(out).skeleton.n_bones == n


def test_deep_hierarchy_100000_hits_depth_cap(tmp_path):
    n = 100_000
    body = "HIERARCHY\nROOT j0\n{\nOFFSET 0 0 0\n" + "".join(f"JOINT j{k}\n{{\nOFFSET 0 1 0\n" for k in range(1, n))
    t0 = time.perf_counter()
    err = expect_error(tmp_path, body, 3 * 10_000 + 3, "deeper than max_depth=10000")
    assert time.perf_counter() - t0 < 20
    assert err.line is not None


def test_50mb_line_without_newline(tmp_path):
    p = tmp_path / "long.bvh"
    with open(p, "wb") as fh:
        fh.write(b"HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\nCHANNELS 1 Xrotation\n}\nMOTION\nFrames: 1\nFrame Time: 0.1\n")
        chunk = b"1 " * (1 << 19)
        for _ in range(50):
            fh.write(chunk)
    with pytest.raises(InputFileError, match="line longer than") as ei:
        read_bvh(p)
    assert ei.value.line == 10
    # in the header too
    q = write(tmp_path, "HIERARCHY\nROOT " + "a" * (1 << 20))
    with pytest.raises(InputFileError, match="line longer than"):
        read_bvh(q)


def test_every_truncation_terminates_with_clean_error(tmp_path):
    """Every prefix of a file either parses or raises InputFileError (never hangs, never another exception)."""
    data = SMALL.encode()
    p = tmp_path / "cut.bvh"
    t0 = time.perf_counter()
    n_ok = 0
    for cut in range(len(data)):
        p.write_bytes(data[:cut])
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                read_bvh(p)
            n_ok += 1
        except InputFileError as err:
            assert err.path == str(p)
    assert n_ok >= 1  # the cut after the last full line parses
    assert time.perf_counter() - t0 < 30


def test_motion_keyword_with_content_after_it(tmp_path):
    expect_error(tmp_path, SMALL.replace("MOTION", "MOTION Frames"), 25, "Frames")


def test_streaming_reads_bounded_chunks_and_memory(tmp_path):
    """A 20 MB file (frame lines padded with 200 kB of blanks) parses with a few MB of peak memory."""
    import tracemalloc

    p = tmp_path / "padded.bvh"
    head = SMALL[: SMALL.index("Frames:")]
    pad = " " * 200_000
    with open(p, "w") as fh:
        fh.write(head + "Frames: 100\nFrame Time: 0.04\n")
        for k in range(100):
            fh.write(" ".join(str(k + c) for c in range(15)) + pad + "\n")
    reads = []

    class Spy(io.FileIO):
        def read(self, size=-1):
            reads.append(size)
            return super().read(size)

    tracemalloc.start()
    try:
        with Spy(p, "rb") as fh:
            d = read_bvh(fh)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert d.motion.n_frames == 100
    assert_allclose(d.channel_values()[7], np.arange(15) + 7)
    assert all(0 < s <= (1 << 20) for s in reads)  # never a whole-file read
    assert peak < 12e6, peak  # the file is 20 MB


def test_scene_clip_matches_motion():
    import animkit
    from _helpers import DATA

    sc = animkit.load(DATA / "bvh" / "cmu_02_01.bvh")
    clip = sc.clips[0]
    m = sc.extras["motion"]
    assert clip.duration == pytest.approx(m.duration)
    assert "bones/Hips/translation" in clip.paths and "bones/LeftArm/rotation" in clip.paths
    assert animkit.load(DATA / "bvh" / "cmu_02_01.bvh", clip=False).clips == []


def test_zero_frames(tmp_path):
    import animkit

    text = SMALL[: SMALL.index("Frames:")] + "Frames: 0\nFrame Time: 0.04\n"
    p = write(tmp_path, text)
    d = read_bvh(p)
    assert d.motion.n_frames == 0 and d.motion.rotations.shape == (0, 3, 3)
    assert d.motion.fk().local_from_bone.shape == (0, 3, 4, 4)
    sc = animkit.load(p)
    assert sc.clips == [] and sc.skeleton.n_bones == 3
    out = tmp_path / "o.bvh"
    write_bvh(out, d)
    assert read_bvh(out).motion.n_frames == 0


def test_write_lecture_rig_with_axes_hinges_pistons_keeps_world_transforms(tmp_path, rng):
    """BVH has no joint axes, roll, hinges or pistons: the writer re-expresses them (FK parent-from-bone as
    OFFSET + position channels and Euler rotations), so every joint and tip lands where animkit's FK puts it."""
    import json

    import animkit
    from animkit.rig.fk import forward_kinematics
    from animkit.rig.motion import Motion

    rig = {"base": [0.5, 0, -0.2], "bones": [
        {"name": "upper", "parent": None, "extent": [0, 1, 0.2], "joint": "ball", "roll": 30},
        {"name": "fore", "parent": "upper", "extent": [0, 1, 0], "joint": "hinge", "axis": [1, 1, 0]},
        {"name": "slide", "parent": "fore", "extent": [0, 0.5, 0], "joint": "piston", "axis": "y"},
        {"name": "hand", "parent": "slide", "extent": [0.1, 0.3, 0], "joint": "ball", "roll": -40},
        {"name": "thumb", "parent": "fore", "extent": [0.2, 0, 0], "joint": "hinge", "axis": "z"}]}
    p = tmp_path / "arm.json"
    p.write_text(json.dumps(rig))
    skel = animkit.load(p).skeleton
    pose = rng.uniform(-1.2, 1.2, size=(4, skel.n_bones, 3))
    motion = Motion.from_arrays(skel, pose, frame_time=0.04, name="arm")
    out = tmp_path / "arm.bvh"
    write_bvh(out, motion)
    back = read_bvh(out)
    assert back.skeleton.names == skel.names
    ref = forward_kinematics(skel, pose)
    got = forward_kinematics(back.skeleton, back.motion.rotations, back.motion.translations)
    assert_allclose(got.positions, ref.positions, atol=1e-5)
    leaves = [j for j in range(skel.n_bones) if not skel.children[j]]
    assert_allclose(got.tips[:, leaves], ref.tips[:, leaves], atol=1e-5)  # End Sites at the leaves' extents
    assert_allclose(got.local_from_bone[..., :3, :3], ref.local_from_bone[..., :3, :3], atol=1e-6)
    # the piston slides: its joint carries position channels, with OFFSET 0 so that readers that add and
    # readers that replace agree (its parent's segment then reads as ending at the parent's origin)
    assert back.channels[2][:3] == ("Xposition", "Yposition", "Zposition")
    assert_allclose(back.skeleton.offsets[2], 0.0)
    replaced = read_bvh(out, position_mode="replace")
    got_r = forward_kinematics(replaced.skeleton, replaced.motion.rotations, replaced.motion.translations)
    assert_allclose(got_r.local_from_bone, got.local_from_bone, atol=1e-12)
    again = tmp_path / "again.bvh"
    write_bvh(again, back)
    assert again.read_bytes() == out.read_bytes()


def test_write_re_expressed_hinge_stays_continuous_through_180(tmp_path):
    """A y-hinge turning smoothly past +-180 deg: the written Euler channels do not jump by 360 between frames."""
    from animkit.rig.fk import forward_kinematics
    from animkit.rig.motion import Motion
    from animkit.rig.skeleton import Skeleton

    skel = Skeleton.from_lecture([{"name": "a", "parent": None, "extent": [0, 1, 0], "joint": "hinge",
                                   "axis": "y"},
                                  {"name": "b", "parent": "a", "extent": [1, 0, 0], "joint": "ball"}])
    pose = np.zeros((40, 2, 3))
    pose[:, 0, 0] = np.linspace(0.0, 2.5 * np.pi, 40)
    out = tmp_path / "turn.bvh"
    write_bvh(out, Motion.from_arrays(skel, pose))
    back = read_bvh(out)
    vals = back.channel_values()
    assert np.abs(np.diff(vals, axis=0)).max() < 15.0  # degrees per frame; the turn is 11.5 deg/frame
    got = forward_kinematics(back.skeleton, back.motion.rotations, back.motion.translations)
    assert_allclose(got.tips, forward_kinematics(skel, pose).tips, atol=1e-5)
