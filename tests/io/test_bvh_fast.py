"""The BVH frame parser at speed: the compiled twin equals the numpy path bit for bit (and both equal Python's
``float`` on the file's tokens), loading builds no clip until asked, and memory stays in proportion to the file."""

from __future__ import annotations

import tracemalloc
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import animkit
from _helpers import DATA
from animkit import backend
from animkit.io.bvh import read_bvh
from animkit.io.scene import LazyClips

HEAD = """HIERARCHY
ROOT r
{
\tOFFSET 0 0 0
\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
\tJOINT a
\t{
\t\tOFFSET 0 1 0
\t\tCHANNELS 3 Zrotation Yrotation Xrotation
\t\tEnd Site
\t\t{
\t\t\tOFFSET 0 1 0
\t\t}
\t}
}
MOTION
"""

numba_only = pytest.mark.skipif(not backend.numba_available(), reason="numba not installed")


def tokens_reference(path: Path, n_head_lines: int) -> np.ndarray:
    """The MOTION table by Python's float() on every token (the independent reference)."""
    lines = path.read_bytes().splitlines()[n_head_lines:]
    return np.array([[float(t) for t in ln.split()] for ln in lines if ln.strip()])


def write_table(path: Path, table_text: list[str], frame_time: str = "0.04") -> Path:
    path.write_text(HEAD + f"Frames: {len(table_text)}\nFrame Time: {frame_time}\n" + "\n".join(table_text) + "\n")
    return path


@numba_only
@pytest.mark.parametrize("fmt", ["%.6f", "%.9g", "%.17g", "%.3e", "%.0f", "%r"])
def test_compiled_parser_equals_numpy_and_float_bit_for_bit(tmp_path: Path, fmt: str) -> None:
    rng = np.random.default_rng(7)
    vals = rng.standard_normal((200, 9)) * rng.choice([1e-8, 1e-3, 1.0, 180.0, 1e6], size=(200, 9))
    vals[::17, 3] = 0.0
    vals[5, 4] = -0.0
    rows = [" ".join((fmt % v) if fmt != "%r" else repr(float(v)) for v in row) for row in vals]
    p = write_table(tmp_path / "t.bvh", rows)
    a = read_bvh(p, backend="numba")
    b = read_bvh(p, backend="numpy")
    for x, y in ((a.motion.rotations, b.motion.rotations), (a.motion.translations, b.motion.translations)):
        assert x is not None and y is not None
        assert x.tobytes() == y.tobytes()  # bit for bit, signed zeros included
    ref = tokens_reference(p, HEAD.count("\n") + 2)
    # the translations are the file's numbers exactly; the rotations are deg2rad of them
    assert b.motion.translations is not None
    assert np.array_equal(b.motion.translations[:, 0], ref[:, :3])
    assert np.array_equal(b.motion.rotations[:, 0, [2, 0, 1]], np.deg2rad(ref[:, 3:6]))
    assert np.array_equal(b.motion.rotations[:, 1, [2, 1, 0]], np.deg2rad(ref[:, 6:9]))


@numba_only
def test_compiled_parser_on_real_files_and_errors_are_the_same(tmp_path: Path) -> None:
    for f in sorted((DATA / "bvh").glob("*.bvh")):
        a, b = read_bvh(f, backend="numba"), read_bvh(f, backend="numpy")
        assert a.motion.rotations.tobytes() == b.motion.rotations.tobytes()
        assert a.motion.translations is not None and b.motion.translations is not None
        assert a.motion.translations.tobytes() == b.motion.translations.tobytes()
    # a bad token: the compiled path hands the block to numpy, which names the line and column
    rows = ["0 0 0 0 0 0 0 0 0", "0 0 0 0 1.5.3 0 0 0 0", "0 0 0 0 0 0 0 0 0"]
    p = write_table(tmp_path / "bad.bvh", rows)
    msgs = []
    for be in ("numba", "numpy"):
        with pytest.raises(animkit.InputFileError) as ei:
            read_bvh(p, backend=be)
        msgs.append((ei.value.line, ei.value.column, str(ei.value)))
    assert msgs[0] == msgs[1] and msgs[0][0] == HEAD.count("\n") + 4
    # a short line followed by a long one is not two frames
    p = write_table(tmp_path / "ragged.bvh", ["0 " * 8, "0 " * 10, "0 " * 9])
    for be in ("numba", "numpy"):
        with pytest.raises(animkit.InputFileError, match="expected 9 values, got 8"):
            read_bvh(p, backend=be)


def test_load_builds_the_clip_only_when_asked() -> None:
    path = DATA / "bvh" / "cmu_02_01.bvh"
    sc = animkit.load(path)
    assert isinstance(sc.clips, LazyClips) and not sc.clips.built
    assert len(sc.clips) == 1 and sc.clips  # no work for len / truth
    assert not sc.clips.built
    clip = sc.clips[0]
    assert sc.clips.built
    from animkit.io.bvh import clip_from_motion

    eager = clip_from_motion(read_bvh(path).motion)
    assert clip.paths == eager.paths
    t = np.linspace(0, clip.duration, 7)
    a, b = clip.sample(t), eager.sample(t)
    for p in ("bones/Hips/translation", "bones/LeftArm/rotation"):
        np.testing.assert_array_equal(a[p], b[p])
    assert next(iter(animkit.load(path).clips)).paths == eager.paths  # iteration builds too
    assert animkit.load(path, clip=False).clips == []


def _peak_of_load(path: Path) -> int:
    tracemalloc.start()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            sc = animkit.load(path)
        assert sc.motion is not None and sc.motion.n_frames > 0
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def _repeat(src: Path, dst: Path, times: int) -> Path:
    data = src.read_bytes()
    i = data.index(b"MOTION")
    head, motion = data[:i], data[i:].split(b"\n")
    frames = [ln for ln in motion[3:] if ln.strip()]
    with open(dst, "wb") as fh:
        fh.write(head + b"MOTION\nFrames: %d\n" % (len(frames) * times) + motion[2] + b"\n")
        for _ in range(times):
            fh.write(b"\n".join(frames) + b"\n")
    return dst


def test_load_memory_is_in_proportion_to_the_file(tmp_path: Path) -> None:
    """Scaled-down version of the 446 MB check in benchmarks/bench_dataset.py: the peak traced memory of
    ``animkit.load`` is the motion arrays (about 2x the text for CMU files) plus a fixed few MB of parse block,
    so each further byte of file costs at most 3 bytes (no clip of splines, no (F, C) table kept beside them)."""
    src = DATA / "bvh" / "cmu_02_01.bvh"
    small = _repeat(src, tmp_path / "x4.bvh", 4)
    large = _repeat(src, tmp_path / "x16.bvh", 16)
    p_small, p_large = _peak_of_load(small), _peak_of_load(large)
    s_small, s_large = small.stat().st_size, large.stat().st_size
    assert (p_large - p_small) <= 3 * (s_large - s_small), (p_small, p_large, s_small, s_large)
    assert p_large <= 3 * s_large + (6 << 20), (p_large, s_large)


# ---------------------------------------------------------------- the vectorized numpy parser (io._bvh_read)
def _plain(text: str, C: int) -> np.ndarray | None:
    from animkit.io._bvh_read import _parse_plain

    return _parse_plain(text.encode(), C)


def _by_float(text: str, C: int) -> np.ndarray:
    return np.array([float(t) for t in text.split()]).reshape(-1, C)


@pytest.mark.parametrize("fmt", ["%.4f", "%.6f", "%.9g", "%.0f", "%.15g"])
def test_vectorized_parser_equals_float_bit_for_bit(fmt: str) -> None:
    rng = np.random.default_rng(11)
    vals = rng.standard_normal((300, 7)) * rng.choice([1e-6, 1e-2, 1.0, 180.0, 1e6], size=(300, 7))
    vals[::13, 2] = 0.0
    vals[4, 5] = -0.0
    rows = [[fmt % v for v in row] for row in vals]

    def plain(t: str) -> bool:  # what the fast path takes: no exponent, at most 15 digits
        return "e" not in t and sum(c.isdigit() for c in t) <= 15

    text = "".join(" ".join(r) + " \n" for r in rows)
    if not all(plain(t) for r in rows for t in r):  # it declines the whole block, as it must
        assert _plain(text, 7) is None
        text = "".join(" ".join(r) + "\n" for r in rows if all(plain(t) for t in r))
    got = _plain(text, 7)
    assert got is not None and got.shape[0] > 0
    assert got.tobytes() == _by_float(text, 7).tobytes()  # signed zeros included


@settings(max_examples=300, deadline=None)
@given(st.lists(st.tuples(st.sampled_from(["", "-", "+"]), st.text("0123456789", min_size=0, max_size=9),
                          st.sampled_from(["", "."]), st.text("0123456789", min_size=0, max_size=9)),
                min_size=3, max_size=3 * 6),
       st.sampled_from([" ", "\t", "  ", " \t "]))
def test_vectorized_parser_is_float_or_declines(parts: list[tuple[str, str, str, str]], sep: str) -> None:
    toks = [(s + a + d + b) or "0" for s, a, d, b in parts]  # (an empty token would just be more blank)
    toks = toks[:len(toks) // 3 * 3]
    text = "".join(sep.join(toks[i:i + 3]) + "\n" + ("\n" if i % 2 else "") for i in range(0, len(toks), 3))
    got = _plain(text, 3)
    try:
        ref = _by_float(text, 3)
    except ValueError:  # "", "-", "." ...: not numbers; the fast path must decline them
        assert got is None
        return
    if got is not None:
        assert got.tobytes() == ref.tobytes()
    else:  # it declines only numbers with more than 15 digits
        assert any(sum(c.isdigit() for c in t) > 15 for t in toks)


@pytest.mark.parametrize("text", [
    "1 2 3\n4 5\n6\n",  # rows split over lines
    "1 2 3 4 5 6\n",  # two rows on one line
    "1 2 3\n4 5 6 7\n",  # a line too long
    "1e3 2 3\n", "nan 1 2\n", "inf 1 2\n", "1 2 #3\n", "1 2 3\x0b\n", "1.2.3 4 5\n", "1 2- 3\n", "--1 2 3\n",
    "1 . 3\n", "1 - 3\n", "1 2 1234567890123456\n", "", "\n\n",
])
def test_vectorized_parser_declines_what_it_cannot_prove(text: str) -> None:
    assert _plain(text, 3) is None


def test_vectorized_parser_edge_forms() -> None:
    text = ".5 -.25 +7\n5. -0 -0.000\n\n 123456789012345 0.00000000000001 -99.999999999999\n"
    got = _plain(text, 3)
    assert got is not None and got.tobytes() == _by_float(text, 3).tobytes()
    assert np.signbit(got[1, 1]) and np.signbit(got[1, 2])


def test_real_files_parse_the_same_with_and_without_the_vectorized_parser(monkeypatch: pytest.MonkeyPatch) -> None:
    import animkit.io._bvh_read as reader

    for f in sorted((DATA / "bvh").glob("*.bvh")):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            a = read_bvh(f, backend="numpy")
            monkeypatch.setattr(reader, "_parse_plain", lambda *args: None)
            b = read_bvh(f, backend="numpy")
            monkeypatch.undo()
        assert a.motion.rotations.tobytes() == b.motion.rotations.tobytes(), f.name
        ta, tb = a.motion.translations, b.motion.translations
        assert (ta is None and tb is None) or (ta is not None and tb is not None and ta.tobytes() == tb.tobytes())


_HEAVY_PROBE = """
import sys
import animkit
scene = animkit.load(sys.argv[1])
assert scene.motion is not None and scene.motion.n_frames > 300 and len(scene.clips) == 1
import animkit.io.bvh
animkit.io.bvh.read_bvh(sys.argv[1])
heavy = {"scipy", "numba", "llvmlite", "matplotlib", "rich", "dask", "distributed", "pandas", "viser", "h5py"}
print(" ".join(sorted(m for m in sys.modules if m.split(".")[0] in heavy or m.startswith("animkit.animation"))))
scene.clips[0]  # the clip, asked for: now animkit.animation is imported
print("animkit.animation" in sys.modules)
"""


def test_a_bvh_load_imports_no_heavy_module() -> None:
    """A fresh `import animkit; animkit.load(bvh)` (and `read_bvh`) imports numpy and the reader only."""
    import os
    import subprocess
    import sys

    env = {k: v for k, v in os.environ.items() if k != backend.ENV_VAR}
    out = subprocess.run([sys.executable, "-c", _HEAVY_PROBE, str(DATA / "bvh" / "cmu_02_01.bvh")], env=env,
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    heavy, clip_built = out.stdout.splitlines()
    assert heavy == ""  # no scipy, numba, matplotlib, rich, dask, ... nor the clip machinery
    assert clip_built == "True"


@pytest.mark.parametrize("on_disk", [True, False])
def test_policy_keeps_one_fresh_cmu_load_on_numpy_and_switches_in_a_long_process(
        monkeypatch: pytest.MonkeyPatch, on_disk: bool) -> None:
    """With the measured io.bvh_frames costs: one 34 MB file stays on numpy (readying numba costs more than it
    would save), cached or not; the compiled parser takes over once the saving on the files read so far covers
    readying it (the ski-rental rule of animkit.backend)."""
    import math

    from animkit.io._bvh_read import FRAMES_KERNEL

    monkeypatch.delenv(backend.ENV_VAR, raising=False)
    monkeypatch.setattr(backend, "_available", True)
    monkeypatch.setattr(backend, "cached_on_disk", lambda kernel: on_disk)
    backend._reset()
    try:
        size = 34_114_930  # the MOTION text of the 45,110-frame CMU file
        ready = backend.readying_seconds(FRAMES_KERNEL)
        saving = size * (FRAMES_KERNEL.numpy_seconds - FRAMES_KERNEL.numba_seconds)
        assert ready > saving  # one file: not worth it, in a fresh process or one that imported numba already
        expected = math.ceil(ready / saving) - 1  # index of the first call that switches
        choices = [backend.choose(FRAMES_KERNEL, size) for _ in range(expected + 2)]
        assert choices[0] == "numpy" and choices.index("numba") == expected
        assert backend.choose(FRAMES_KERNEL, 100_000) == "numpy"  # below min_work: never worth the call
    finally:
        backend._reset()
