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
