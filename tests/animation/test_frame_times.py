"""The one rule for sampling a clip at a rate (``animkit.animation.frame_times``) and its users."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from _helpers import DATA
from animkit.animation import Channel, Clip, frame_times
from animkit.errors import InvalidInputError

FOX = DATA / "gltf" / "Fox" / "glTF-Binary" / "Fox.glb"


def test_grid_and_end_key() -> None:
    # on the grid: exactly k / fps
    assert_allclose(frame_times(1.0, 4), [0, 0.25, 0.5, 0.75, 1.0], atol=0)
    # off the grid: the end key is appended (0.7083 s at 30 fps: 22 grid times and the end)
    t = frame_times(0.7083333, 30)
    assert t.size == 23 and t[-1] == 0.7083333 and t[21] == pytest.approx(0.7)
    assert np.all(np.diff(t) > 0)
    assert_allclose(frame_times(0.0, 30), [0.0])
    assert_allclose(frame_times(1.0, 2, start=0.5), [0.5, 1.0, 1.5])
    # float noise below the grid does not add a near-duplicate end time
    assert frame_times(3 * 0.1, 10).size == 4
    # the count is ceil(d fps - 1e-4) + 1 for every duration
    rng = np.random.default_rng(4)
    for d in rng.uniform(0, 5, 50):
        assert frame_times(d, 24).size == int(np.ceil(d * 24 - 1e-4)) + 1
    # a float32 key time on the grid (Fox "Survey": 82 frames at 24 fps) gets no second end frame
    d32 = float(np.float32(82 / 24))
    assert d32 > 82 / 24 and frame_times(d32, 24).size == 83


@pytest.mark.parametrize("bad", [(-1.0, 30), (1.0, 0), (1.0, -2), (np.nan, 30), (1.0, np.inf), (1e9, 1e9)])
def test_bad_input(bad: tuple[float, float]) -> None:
    with pytest.raises(InvalidInputError):
        frame_times(*bad)


def test_every_sampler_uses_the_rule(tmp_path) -> None:
    """Fox "Walk" (0.7083 s) at 30 fps: render, convert (BVH), bake, Clip.resample and the binding all give 23."""
    from animkit.io._gltf_convert import motion_from_document
    from animkit.io.gltf import bake, read_gltf
    from animkit.render import load_drawables

    doc = read_gltf(FOX)
    walk = doc.animations[doc.animation_index("Walk")]
    expected = frame_times(walk.duration, 30)
    assert expected.size == 23
    assert_allclose(load_drawables(FOX, animation="Walk").times, expected)
    assert motion_from_document(doc, animation="Walk", fps=30).n_frames == 23
    assert_allclose(bake(doc, "Walk", fps=30)["times"], expected)
    clip = Clip("c", walk.duration, [Channel("x/a/b", [0.0, walk.duration], [0.0, 1.0], "linear")])
    assert_allclose(clip.resample(30).channels[0].times, expected)


def test_the_editor_keeps_the_end_key_as_its_last_frame() -> None:
    """A clip of 0.7083 s opened in the editor at 30 fps: its last key is frame 22 (the 23rd), as in render."""
    from animkit.editor import EditorState
    from animkit.rig import Skeleton

    sk = Skeleton.from_arrays(["a", "b"], [-1, 0], [[0, 0, 0], [0, 1, 0]])
    st = EditorState(sk, end=10, ik_backend="numpy")
    d = 0.7083333
    clip = Clip("c", d, [Channel("bones/b/euler", [0.0, 0.35, d], [[0, 0, 0], [0.2, 0, 0], [0.4, 0, 0]], "linear")])
    st._import_clip(clip)
    assert st.doc.end == frame_times(d, 30.0).size - 1 == 22
    assert sorted(st.doc.keys[1]) == [0, 10, 22]
