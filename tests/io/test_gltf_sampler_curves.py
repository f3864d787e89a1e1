"""glTF samplers evaluate through the splines package: CUBICSPLINE is splines.make("hermite") with the file's
tangents (units per second, as the spec scales them by t_d), equal to scipy's CubicHermiteSpline and to the spec's
formula; STEP and LINEAR are make("step") / make("linear")."""

from __future__ import annotations

import numpy as np
from numpy.testing import assert_allclose
from scipy.interpolate import CubicHermiteSpline

from _helpers import DATA
from animkit.io.gltf import read_gltf, sample_sampler
from animkit.splines import make

INTERP = DATA / "gltf" / "InterpolationTest" / "glTF-Binary" / "InterpolationTest.glb"


def _samplers(interp):
    d = read_gltf(INTERP)
    return [(a.name, s) for a in d.animations for s in a.samplers if s.interpolation == interp and s.output.size]


def test_cubicspline_is_the_hermite_spline_with_the_files_tangents():
    cases = _samplers("CUBICSPLINE")
    assert cases
    for name, s in cases:
        t = np.linspace(s.input[0] - 0.5, s.input[-1] + 0.5, 301)
        rot = "Rotation" in name
        got = sample_sampler(s, t, rotation=rot)
        # independent reference: scipy's Hermite with out-tangents on each piece's start (the file's b_k) and
        # in-tangents on its end (a_{k+1}); pieces evaluated one by one, clamped outside as glTF does
        tc = np.clip(t, s.input[0], s.input[-1])
        i = np.clip(np.searchsorted(s.input, tc, side="right") - 1, 0, s.input.size - 2)
        ref = np.empty_like(got)
        for k in np.unique(i):
            seg = CubicHermiteSpline(s.input[k:k + 2], s.output[k:k + 2],
                                     np.stack([s.out_tangents[k], s.in_tangents[k + 1]]))
            ref[i == k] = seg(tc[i == k])
        if rot:
            ref /= np.linalg.norm(ref, axis=1, keepdims=True)
        assert_allclose(got, ref, rtol=1e-12, atol=1e-12, err_msg=name)
        h = make("hermite", s.input, s.output, tangents=s.out_tangents, in_tangents=s.in_tangents)
        if not rot:
            assert np.array_equal(got, h(t))


def test_step_and_linear_floats_are_the_splines_kinds():
    for interp, kind in (("STEP", "step"), ("LINEAR", "linear")):
        for name, s in _samplers(interp):
            if "Rotation" in name:
                continue
            t = np.concatenate([np.linspace(s.input[0] - 1, s.input[-1] + 1, 97), s.input])
            assert np.array_equal(sample_sampler(s, t), make(kind, s.input, s.output)(t)), name


def test_sampler_curve_is_built_once_for_read_only_keys_and_never_stale() -> None:
    """The reader's samplers (read-only arrays) keep their curve between calls; a sampler with writable arrays
    is rebuilt on each call, so keys edited in place are what it samples."""
    from animkit.io.gltf import GltfSampler

    tk = np.array([0.0, 1.0, 3.0])
    v = np.array([[0.0, 0.0, 0.0], [1.0, 2.0, 3.0], [3.0, 2.0, 1.0]])
    ro = GltfSampler(tk.copy(), v.copy())
    ro.input.flags.writeable = False
    ro.output.flags.writeable = False
    first = sample_sampler(ro, np.array([0.5, 2.0]))
    np.testing.assert_allclose(first, [[0.5, 1.0, 1.5], [2.0, 2.0, 2.0]], atol=1e-15)
    assert ro.__dict__.get("_curve") is not None
    np.testing.assert_array_equal(sample_sampler(ro, np.array([0.5, 2.0])), first)
    rw = GltfSampler(tk.copy(), v.copy())
    np.testing.assert_allclose(sample_sampler(rw, np.array([0.5])), [[0.5, 1.0, 1.5]], atol=1e-15)
    rw.output[1] = [10.0, 20.0, 30.0]
    np.testing.assert_allclose(sample_sampler(rw, np.array([0.5])), [[5.0, 10.0, 15.0]], atol=1e-15)
    assert "_curve" not in rw.__dict__
