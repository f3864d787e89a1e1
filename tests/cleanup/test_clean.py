"""The clean() pipeline: the synthetic-noise figure, steps composed, reports and figures."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from _synth import add_mocap_noise, rms_joint_error

from animkit.cleanup import body_height, clean, reduce_motion
from animkit.cleanup.report import clean_rows, plot_clean, plot_reduce, reduce_rows
from animkit.errors import InvalidInputError


def calibrated_noise(m, rng, target=0.005):
    """Rotation jitter giving ``target`` body heights RMS joint error, plus 1% spike frames."""
    h = body_height(m.skeleton)
    probe, _ = add_mocap_noise(m, np.random.default_rng(0), 0.004)
    sigma = 0.004 * target / rms_joint_error(probe, m, h)
    return add_mocap_noise(m, rng, sigma, spike_fraction=0.01)


@pytest.mark.parametrize("fixture", ["walk", "walk131"])
def test_clean_reduces_mocap_noise_at_least_threefold(fixture, request, rng):
    m = request.getfixturevalue(fixture)
    h = body_height(m.skeleton)
    noisy, truth = calibrated_noise(m, rng)
    before = rms_joint_error(noisy, m, h)
    result = clean(noisy, despike=True, backend="numpy")
    after = rms_joint_error(result.motion, m, h)
    assert before > 0.005  # 0.5% jitter plus the spikes
    assert before / after >= 3.0
    assert result.changes.summary()["spike"] >= truth.sum()


def test_steps_compose_and_report(walk):
    rot = walk.rotations.copy()
    j = walk.skeleton.index("LeftForeArm")
    rot[100, j] += np.deg2rad(40.0)  # a spike
    rot[200:210, j] = 0.0  # a zeroed dropout
    m = replace(walk, rotations=rot)
    result = clean(m, despike=True, fill_gaps=True, feet=True, backend="numpy")
    s = result.changes.summary()
    assert s["gap"] == 10 and s["spike"] == 1 and s["frames"] == 11
    assert result.skate is not None and result.contacts is not None
    assert result.filter == "butterworth" and result.cutoff == 6.0
    rows = dict(clean_rows(result, backend="numpy"))
    assert rows["filter"] == "butterworth at 6 Hz"
    assert rows["spikes repaired"] == "1 joint values" and rows["gaps filled"] == "10 joint values"
    assert "left skate, toe on the ground" in rows and "% of body height" in rows["largest joint move"]
    assert result.displacement(backend="numpy").shape == (walk.n_frames, walk.skeleton.n_bones)


def test_no_filter_and_nothing_else_changes_nothing(walk):
    result = clean(walk, filter=None, backend="numpy")
    assert np.array_equal(result.motion.rotations, walk.rotations)
    with pytest.raises(InvalidInputError, match="cutoff needs a filter"):
        clean(walk, filter=None, cutoff=5.0)
    with pytest.raises(InvalidInputError, match="filter must be one of"):
        clean(walk, filter="kalman")


def test_figures_are_png(walk, tmp_path):
    result = clean(walk, despike=True, feet=True, backend="numpy")
    p = plot_clean(result, tmp_path / "clean.png", backend="numpy")
    assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    clip, rep = reduce_motion(walk, 0.01, backend="numpy")
    q = plot_reduce(walk, clip, rep, tmp_path / "reduce.png", backend="numpy")
    assert q.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    rows = reduce_rows([rep])
    assert rows[0][0].startswith("bounded, ") and "%" in rows[0][1]
