"""save_image / save_animation: formats by suffix, frame counts, non-blank content, atomic writes."""

from __future__ import annotations

import itertools
import sys

import numpy as np
import pytest

from animkit.errors import InvalidInputError, MissingDependencyError
from animkit.render import Mesh, box_mesh, iter_frames, render_frames, save_animation, save_image
from animkit.render.video import gif_durations_ms

Image = pytest.importorskip("PIL.Image")
ImageSequence = pytest.importorskip("PIL.ImageSequence")


@pytest.fixture(scope="module")
def moving_frames():
    box = box_mesh()
    t = np.linspace(0.0, 1.0, 6)
    angle = t * np.pi / 2
    c, s = np.cos(angle), np.sin(angle)
    rot = np.zeros((6, 3, 3))
    rot[:, 0, 0], rot[:, 0, 2], rot[:, 1, 1], rot[:, 2, 0], rot[:, 2, 2] = c, s, 1, -s, c
    positions = np.einsum("fij,vj->fvi", rot, box.positions[0]) + np.array([0, 0.5, 0]) * t[:, None, None]
    return render_frames(Mesh(positions, box.triangles), size=(96, 72), backend="numpy")


def _gif_frames(path):
    with Image.open(path) as im:
        assert im.format == "GIF"
        frames = [np.asarray(f.convert("RGB")) for f in ImageSequence.Iterator(im)]
        durations = []
        im.seek(0)
        for i in range(im.n_frames):
            im.seek(i)
            durations.append(im.info["duration"])
    return np.stack(frames), durations


def test_gif_has_every_frame_is_not_blank_and_changes(tmp_path, moving_frames):
    out = tmp_path / "spin.gif"
    assert save_animation(out, moving_frames, fps=10) == [out]
    frames, durations = _gif_frames(out)
    assert frames.shape == (6, 72, 96, 3)
    assert durations == [100] * 6
    assert frames.reshape(6, -1).astype(float).var(axis=1).min() > 100.0  # not blank
    for a, b in itertools.pairwise(frames):
        assert np.abs(a.astype(int) - b.astype(int)).mean() > 0.5  # changes over time
    # the palette quantization keeps the picture close to the render
    assert np.abs(frames.astype(int) - np.asarray(moving_frames).astype(int)).mean() < 4.0


def test_gif_from_a_stream(tmp_path):
    box = box_mesh()
    positions = box.positions[0][None] + np.linspace(0, 1, 4)[:, None, None] * np.array([1.0, 0, 0])
    stream = iter_frames(Mesh(positions, box.triangles), size=(40, 30), backend="numpy")
    save_animation(tmp_path / "s.gif", stream, fps=25)
    frames, durations = _gif_frames(tmp_path / "s.gif")
    assert frames.shape[0] == 4 and durations == [40] * 4
    # the streamed frames are the same pictures as one batched render (up to the GIF palette)
    whole = np.asarray(render_frames(Mesh(positions, box.triangles), size=(40, 30), backend="numpy"))
    assert np.abs(frames.astype(int) - whole.astype(int)).mean() < 4.0
    assert frames.reshape(4, -1).astype(float).var(axis=1).min() > 100.0


def test_gif_durations_keep_the_average_rate():
    d = gif_durations_ms(24, 24.0)
    assert sum(d) == 1000 and set(d) <= {40, 50}
    assert gif_durations_ms(3, 10.0) == [100, 100, 100]


def test_png_round_trip_is_exact(tmp_path, moving_frames):
    p = save_image(tmp_path / "f.png", moving_frames[2])
    with Image.open(p) as im:
        np.testing.assert_array_equal(np.asarray(im.convert("RGB")), moving_frames[2])
    floats = np.asarray(moving_frames[2]) / 255.0
    save_image(tmp_path / "g.png", floats)
    with Image.open(tmp_path / "g.png") as im:
        np.testing.assert_array_equal(np.asarray(im), moving_frames[2])


def test_png_sequence_names(tmp_path, moving_frames):
    paths = save_animation(tmp_path / "seq.png", moving_frames[:3])
    assert [p.name for p in paths] == ["seq_0000.png", "seq_0001.png", "seq_0002.png"]
    with Image.open(paths[1]) as im:
        np.testing.assert_array_equal(np.asarray(im.convert("RGB")), moving_frames[1])
    assert save_animation(tmp_path / "one.png", moving_frames[:1]) == [tmp_path / "one.png"]


def test_mp4_without_imageio_ffmpeg_says_what_to_install(tmp_path, moving_frames, monkeypatch):
    monkeypatch.setitem(sys.modules, "imageio_ffmpeg", None)
    with pytest.raises(MissingDependencyError, match=r"animkit\[video\]"):
        save_animation(tmp_path / "a.mp4", moving_frames)
    assert not list(tmp_path.iterdir())


def test_mp4_when_available(tmp_path, moving_frames):
    pytest.importorskip("imageio_ffmpeg")
    iio = pytest.importorskip("imageio.v3")
    out = tmp_path / "a.mp4"
    save_animation(out, moving_frames[:, :71, :95], fps=12)  # odd size: padded to even
    back = iio.imread(out)
    assert back.shape[0] == 6 and back.shape[1:3] == (72, 96)
    # lossy H.264, but each decoded frame is the render it came from (padding by edge pixels kept aside)
    src = np.asarray(moving_frames)[:, :71, :95].astype(int)
    err = np.abs(back[:, :71, :95].astype(int) - src).mean(axis=(1, 2, 3))
    assert err.max() < 6.0, err
    # and the frames are in order: each decoded frame is closest to its own source frame
    d = np.abs(back[:, None, :71, :95].astype(int) - src[None]).mean(axis=(2, 3, 4))
    np.testing.assert_array_equal(d.argmin(axis=1), np.arange(6))


def test_failed_write_leaves_nothing_and_keeps_the_old_file(tmp_path, moving_frames):
    out = tmp_path / "keep.gif"
    out.write_bytes(b"old")
    with pytest.raises(InvalidInputError, match="same size"):
        save_animation(out, [moving_frames[0], moving_frames[0][:10]])
    assert out.read_bytes() == b"old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["keep.gif"]


def test_bad_arguments(tmp_path, moving_frames):
    with pytest.raises(InvalidInputError, match="suffix"):
        save_animation(tmp_path / "a.avi", moving_frames)
    with pytest.raises(InvalidInputError, match="suffix"):
        save_image(tmp_path / "a.gif", moving_frames[0])
    with pytest.raises(InvalidInputError, match="fps"):
        save_animation(tmp_path / "a.gif", moving_frames, fps=0)
    with pytest.raises(InvalidInputError, match="one frame"):
        save_image(tmp_path / "a.png", moving_frames)
    with pytest.raises(InvalidInputError, match="shape"):
        save_image(tmp_path / "a.png", np.zeros((4, 4)))
    with pytest.raises(InvalidInputError, match="empty"):
        save_animation(tmp_path / "a.gif", [])


def test_gif_keeps_repeated_frames(tmp_path, moving_frames):
    # a held pose: frames 1, 2, 3 identical; Pillow alone would merge them into one longer frame
    held = np.asarray(moving_frames)[[0, 1, 1, 1, 2]]
    save_animation(tmp_path / "held.gif", held, fps=10)
    frames, durations = _gif_frames(tmp_path / "held.gif")
    assert frames.shape[0] == 5 and durations == [100] * 5
    np.testing.assert_array_equal(frames[1], frames[2])
    np.testing.assert_array_equal(frames[2], frames[3])
    assert np.abs(frames.astype(int) - held.astype(int)).mean() < 4.0
