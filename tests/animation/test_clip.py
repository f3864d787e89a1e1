"""Channels and clips: packed sampling vs per-channel splines and a naive reference, types, JSON, bad input."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from numpy.testing import assert_allclose, assert_array_equal
from scipy.spatial.transform import Rotation

from animkit import backend as backend_policy
from animkit.animation import Channel, Clip, _packed, load_clip, save_clip
from animkit.errors import InputFileError, InvalidInputError
from animkit.splines import make
from animkit.splines.rotation import make_rotation

FLOAT_KINDS = ["step", "linear", "natural", "catmull-rom", "monotone", "tcb", "bspline", "hermite"]
QUAT_KINDS = ["step", "linear", "squad", "bspline"]
MODES = ["hold", "linear", "cycle", "ping-pong"]
NUMBA = backend_policy.numba_available()
BACKENDS = ["numpy"] + (["numba"] if NUMBA else [])


@pytest.fixture(autouse=True)
def _numpy_reference_splines(monkeypatch):
    """The per-channel reference splines run on numpy here (no JIT warm-up inside these tests); sampling calls
    that name a backend still get it."""
    monkeypatch.setenv(backend_policy.ENV_VAR, "numpy")


def _times(rng: np.random.Generator, n: int) -> np.ndarray:
    t = np.cumsum(rng.uniform(0.02, 0.2, n))
    return t - t[0] + rng.uniform(-0.3, 0.3)


def _rig(rng: np.random.Generator, n_channels: int = 60, kmin: int = 1, kmax: int = 12) -> Clip:
    chans = []
    for c in range(n_channels):
        n = int(rng.integers(kmin, kmax + 1))
        t = _times(rng, n)
        mode = MODES[c % 4]
        r = c % 7
        if r < 2:
            kind = QUAT_KINDS[(c // 7) % 4]
            chans.append(Channel(f"bones/b{c}/rotation", t, Rotation.random(n, rng=rng).as_quat(), kind,
                                 extrapolate=mode))
        elif r < 5:
            kind = FLOAT_KINDS[(c // 7 + r) % len(FLOAT_KINDS)]
            shape = [(n, 3), (n,), (n, 4)][r - 2]
            opts = {"tangents": rng.normal(size=shape)} if kind == "hermite" else {}
            if kind in ("bspline", "natural") and n < 4:
                kind = "linear"
            chans.append(Channel(f"obj/o{c}/prop{r}", t, rng.normal(size=shape), kind, extrapolate=mode, **opts))
        elif r == 5:
            chans.append(Channel(f"nodes/n{c}/visible", t, rng.random(n) > 0.5, extrapolate=mode))
        else:
            chans.append(Channel(f"nodes/n{c}/mode", t, rng.choice(["idle", "walk", "run"], n), extrapolate=mode))
    return Clip("rig", None, chans)


def _naive_float(ch: Channel, t: np.ndarray) -> np.ndarray:
    """Second opinion: map time by hand, searchsorted + Horner on the spline's coefficient arrays."""
    s = ch.spline
    k, c = np.asarray(s.knots), np.asarray(s.coeffs)
    t0, t1 = k[0], k[-1]
    span = t1 - t0
    if ch.extrapolate in ("hold", "linear") or span == 0:
        tm = np.clip(t, t0, t1)
    elif ch.extrapolate == "cycle":
        tm = np.where((t >= t0) & (t <= t1), t, t0 + np.mod(t - t0, span))
    else:
        p = np.mod(t - t0, 2 * span)
        tm = np.where((t >= t0) & (t <= t1), t, t0 + np.where(p > span, 2 * span - p, p))
    if ch.kind == "step":
        i = np.clip(np.searchsorted(k, tm, side="right") - 1, 0, len(k) - 1)
        return np.asarray(ch.codes)[i]
    i = np.clip(np.searchsorted(k, tm, side="right") - 1, 0, c.shape[1] - 1)
    x = (tm - k[i]).reshape(-1, *([1] * (c.ndim - 2)))
    v = ((c[0, i] * x + c[1, i]) * x + c[2, i]) * x + c[3, i]
    if ch.extrapolate == "linear" and len(k) > 1:
        h = k[-1] - k[-2]
        d1 = (3 * c[0, -1] * h + 2 * c[1, -1]) * h + c[2, -1]
        extra = (t - tm).reshape(x.shape)
        v = v + np.where(extra < 0, extra * c[2, 0], extra * d1)
    return v


# ------------------------------------------------------------------------------------------------ packed sampling
@pytest.mark.parametrize("backend", BACKENDS)
def test_packed_equals_each_channel_spline(rng, backend):
    clip = _rig(rng)
    tq = rng.uniform(-1.5, 4.0, 300)
    keys = np.concatenate([ch.times for ch in clip.channels])
    tq = np.concatenate([tq, keys])  # exactly at every key of every channel
    packed = clip.sample_packed(tq, backend=backend)
    lay = clip.layout
    assert packed.shape == (tq.size, lay.width)
    for i, ch in enumerate(clip.channels):
        ref = np.asarray(ch.spline(tq), dtype=float).reshape(tq.size, -1)
        assert_allclose(packed[:, lay.starts[i]:lay.stops[i]], ref, atol=1e-12, rtol=1e-12, err_msg=repr(ch))


def test_packed_equals_naive_reference(rng):
    clip = _rig(rng, 80)
    tq = np.concatenate([rng.uniform(-2.0, 5.0, 200), np.concatenate([ch.times for ch in clip.channels])])
    got = clip.sample(tq)
    for ch in clip.channels:
        if ch.value_type == "quat":
            continue
        ref = _naive_float(ch, tq)
        g = got[ch.path]
        if ch.value_type == "enum":
            g = np.searchsorted(np.asarray(ch.labels), g)
        assert_allclose(np.asarray(g, dtype=float).reshape(ref.shape), ref, atol=1e-12, err_msg=repr(ch))


@pytest.mark.parametrize("backend", BACKENDS)
def test_single_time_and_batch_shapes(rng, backend):
    clip = _rig(rng, 21)
    w = clip.layout.width
    assert clip.sample_packed(0.3, backend=backend).shape == (w,)
    assert clip.sample_packed(np.zeros((2, 3)), backend=backend).shape == (2, 3, w)
    one = clip.sample(0.3)
    many = clip.sample(np.array([[0.3, 0.1]]))
    for ch in clip.channels:
        assert one[ch.path].shape == ch.value_shape
        assert many[ch.path].shape == (1, 2, *ch.value_shape)
        assert_array_equal(many[ch.path][0, 0], one[ch.path])


@given(seed=st.integers(0, 2**32 - 1))
def test_packed_matches_splines_property(seed):
    rng = np.random.default_rng(seed)
    clip = _rig(rng, 14, kmin=1, kmax=6)
    tq = rng.uniform(-2, 3, 40)
    packed = clip.sample_packed(tq, backend="numpy")
    for ch, a, b in zip(clip.channels, clip.layout.starts, clip.layout.stops):
        ref = np.asarray(ch.spline(tq), dtype=float).reshape(tq.size, -1)
        assert_allclose(packed[:, a:b], ref, atol=1e-12)


def test_huge_time_offsets(rng):
    t = np.round(_times(rng, 8) * 64) / 64
    v = rng.normal(size=(8, 3))
    q = Rotation.random(8, rng=rng).as_quat()
    tq = np.round(rng.uniform(t[0], t[-1], 50) * 1024) / 1024
    off = 1.5e9
    a = Clip("a", None, [Channel("x/p", t, v, "natural"), Channel("x/rotation", t, q, "squad")])
    b = Clip("b", None, [Channel("x/p", t + off, v, "natural"), Channel("x/rotation", t + off, q, "squad")])
    assert_allclose(b.sample_packed(tq + off), a.sample_packed(tq), atol=1e-7)


# ------------------------------------------------------------------------------------------------ value types
def test_value_type_rules(rng):
    t = np.array([0.0, 1.0, 2.0])
    q = Rotation.random(3, rng=rng).as_quat()
    assert Channel("bones/arm/rotation", t, q).value_type == "quat"  # path rule
    assert Channel("bones/arm/rotation", t, q).spline.kind == "slerp"
    assert Channel("x/q", t, q, "squad").value_type == "quat"  # rotation-only kind
    assert Channel("materials/skin/color", t, rng.random((3, 4))).value_type == "float"
    assert Channel("x/rotation", t, rng.random((3, 4)), value_type="float").value_type == "float"
    b = Channel("nodes/a/visible", t, [True, False, True], "natural")
    assert (b.value_type, b.kind) == ("bool", "step")  # booleans step whatever kind is asked
    i = Channel("x/count", t, [1, 5, 2], "catmull-rom")
    assert (i.value_type, i.kind) == ("int", "step")
    e = Channel("x/state", t, ["walk", "idle", "walk"], "linear")
    assert (e.value_type, e.kind, e.labels) == ("enum", "step", ("idle", "walk"))
    clip = Clip("c", None, [b, i, e])
    got = clip.sample(np.array([0.5, 1.0, 1.7, 2.0, 9.0]))
    assert_array_equal(got["nodes/a/visible"], [True, False, False, True, True])
    assert got["nodes/a/visible"].dtype == bool
    assert_array_equal(got["x/count"], [1, 5, 5, 2, 2])
    assert got["x/count"].dtype == np.int64
    assert_array_equal(got["x/state"], ["walk", "idle", "idle", "walk", "walk"])
    with pytest.raises(InvalidInputError, match="cannot interpolate quaternion"):
        Channel("x/rotation", t, q, "natural")


def test_quaternion_channel_is_slerp_against_scipy(rng):
    from scipy.spatial.transform import Slerp

    t = _times(rng, 10)
    q = Rotation.random(10, rng=rng).as_quat()
    clip = Clip("c", None, [Channel("bones/a/rotation", t, q)])
    tq = rng.uniform(t[0], t[-1], 100)
    got = clip.sample(tq)["bones/a/rotation"]
    ref = Slerp(t, Rotation.from_quat(q))(tq).as_quat()
    assert_allclose(np.abs(np.sum(got * ref, axis=-1)), 1.0, atol=1e-12)
    assert_allclose(np.linalg.norm(got, axis=-1), 1.0, atol=1e-14)


# ------------------------------------------------------------------------------------------------ building
def test_from_samples_and_resample(rng):
    frames = np.arange(25) / 24.0
    pos = rng.normal(size=(25, 3))
    rot = Rotation.random(25, rng=rng).as_quat()
    clip = Clip.from_samples(frames, {"bones/hip/translation": pos, "bones/hip/rotation": rot}, name="walk")
    assert clip.duration == frames[-1]
    assert clip["bones/hip/rotation"].value_type == "quat"
    got = clip.sample(frames)
    assert_allclose(got["bones/hip/translation"], pos, atol=1e-15)
    assert_allclose(np.abs(np.sum(got["bones/hip/rotation"] * rot, -1)), 1.0, atol=1e-14)
    baked = clip.resample(12)
    assert_allclose(baked["bones/hip/translation"].times, np.arange(13) / 12.0)
    assert_allclose(baked.sample(frames[::2])["bones/hip/translation"], pos[::2], atol=1e-12)
    odd = Clip("o", 1.05, [Channel("a/b", [0.0, 1.0], [0.0, 1.0])]).resample(10)
    assert_allclose(odd["a/b"].times[-2:], [1.0, 1.05])
    per_path = Clip.from_samples(frames, {"a/b": pos[:, 0]}, kind={"a/b": "natural"})
    assert per_path["a/b"].kind == "natural"


# ------------------------------------------------------------------------------------------------ JSON
def test_json_round_trip(rng, tmp_path):
    clip = _rig(rng, 35)
    path = tmp_path / "rig.clip.json"
    save_clip(clip, path)
    doc = json.loads(path.read_text())
    assert doc["format"] == "animkit.clip" and doc["version"] == 2
    back = load_clip(path)
    assert back.paths == clip.paths and back.duration == clip.duration and back.name == clip.name
    tq = rng.uniform(-1, 3, 50)
    assert_array_equal(back.sample_packed(tq), clip.sample_packed(tq))
    for a, b in zip(clip, back):
        assert (a.kind, a.value_type, a.extrapolate, a.labels) == (b.kind, b.value_type, b.extrapolate, b.labels)
    # no temp files left behind
    assert [p.name for p in tmp_path.iterdir()] == ["rig.clip.json"]


def _doc() -> dict:
    return {
        "format": "animkit.clip",
        "version": 1,
        "name": "x",
        "duration": 2.0,
        "channels": [
            {"path": "a/p", "type": "float", "kind": "linear", "times": [0, 1, 2], "values": [0, 1, 0]},
            {"path": "a/rotation", "type": "quat", "kind": "squad", "times": [0, 1],
             "values": [[0, 0, 0, 1], [0, 0, 1, 0]]},
        ],
    }


@pytest.mark.parametrize(
    ("edit", "pointer", "words"),
    [
        (lambda d: d["channels"][0]["times"].__setitem__(2, 0.5), "/channels/0/times/2", "increasing"),
        (lambda d: d["channels"][0]["times"].__setitem__(1, "x"), "/channels/0/times/1", "numbers"),
        (lambda d: d["channels"][1]["values"][1].__setitem__(2, float("nan")), "/channels/1/values/1/2", "finite"),
        (lambda d: d["channels"][1]["values"].pop(), "/channels/1/values", "(1, 4)"),
        (lambda d: d["channels"][0].pop("times"), "/channels/0", "missing 'times'"),
        (lambda d: d["channels"][0].__setitem__("kind", "wobbly"), "/channels/0", "wobbly"),
        (lambda d: d["channels"][0].__setitem__("extrapolate", "clamp"), "/channels/0/extrapolate", "extrapolate"),
        (lambda d: d["channels"][1].__setitem__("path", "a/p"), "/channels/1/path", "repeats"),
        (lambda d: d.__setitem__("version", 7), "/version", "newer"),
        (lambda d: d.__setitem__("format", "other"), "/format", "format"),
        (lambda d: d.__setitem__("duration", -1), "/duration", ">= 0"),
        (lambda d: d["channels"][0].__setitem__("times", []), "/channels/0", "at least one key"),
        (lambda d: d["channels"][0]["values"].__setitem__(1, [1, 2]), "/channels/0/values/1", "shape"),
    ],
)
def test_bad_json_names_the_field(tmp_path, edit, pointer, words):
    doc = _doc()
    edit(doc)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(InputFileError) as info:
        load_clip(path)
    err = info.value
    assert err.pointer is not None and err.pointer.startswith(pointer), (err.pointer, str(err))
    assert words in str(err)
    assert str(path) in str(err)


def test_bad_json_syntax_has_line_and_column(tmp_path):
    path = tmp_path / "broken.json"
    path.write_text('{\n "format": "animkit.clip",\n "version": 1,,\n}')
    with pytest.raises(InputFileError) as info:
        load_clip(path)
    assert info.value.line == 3 and info.value.column is not None
    with pytest.raises(InputFileError, match="cannot read"):
        load_clip(tmp_path / "missing.json")


def test_failed_save_keeps_the_old_file(rng, tmp_path):
    path = tmp_path / "c.json"
    good = Clip("good", None, [Channel("a/b", [0.0, 1.0], [0.0, 1.0])])
    save_clip(good, path)
    before = path.read_text()

    class Boom(Clip):
        def to_dict(self):  # type: ignore[override]
            raise RuntimeError("boom")

    with pytest.raises(RuntimeError):
        Boom("bad", None, []).save(path)
    assert path.read_text() == before


# ------------------------------------------------------------------------------------------------ bad input
def test_bad_channel_and_clip_input():
    with pytest.raises(InvalidInputError, match="at least one key"):
        Channel("a/b", [], [])
    with pytest.raises(InvalidInputError, match=r"times\[2\]"):
        Channel("a/b", [0.0, 2.0, 1.0], [1.0, 2.0, 3.0])
    with pytest.raises(InvalidInputError, match=r"times\[1\]=nan"):
        Channel("a/b", [0.0, np.nan], [1.0, 2.0])
    with pytest.raises(InvalidInputError, match=r"values\[1\]"):
        Channel("a/b", [0.0, 1.0], [1.0, np.inf])
    with pytest.raises(InvalidInputError, match=r"\(3,\).*\(2, 3\)"):
        Channel("a/b", [0.0, 1.0, 2.0], np.zeros((2, 3)))
    with pytest.raises(InvalidInputError, match="path"):
        Channel("bad path", [0.0], [1.0])
    with pytest.raises(InvalidInputError, match="labels"):
        Channel("a/s", [0.0, 1.0], ["a", "b"], labels=["a"])
    with pytest.raises(InvalidInputError, match="repeats path"):
        Clip("c", None, [Channel("a/b", [0.0], [1.0]), Channel("a/b", [0.0], [2.0])])
    with pytest.raises(InvalidInputError, match="duration"):
        Clip("c", float("nan"), [])
    clip = Clip("c", None, [Channel("a/b", [0.0, 1.0], [1.0, 2.0])])
    with pytest.raises(InvalidInputError, match="finite"):
        clip.sample(np.array([0.0, np.nan]))
    with pytest.raises(InvalidInputError, match="fps"):
        clip.resample(0)
    with pytest.raises(InvalidInputError, match="frames"):
        clip.resample(1e12)
    one = Clip("c", None, [Channel("a/b", [0.5], [[1.0, 2.0]])])
    assert_allclose(one.sample(np.array([-4.0, 0.5, 9.0]))["a/b"], [[1.0, 2.0]] * 3)


def test_channel_spline_kinds_agree_with_make(rng):
    t = _times(rng, 9)
    v = rng.normal(size=(9, 2))
    ch = Channel("a/b", t, v, "natural", bc="clamped", extrapolate="linear")
    ref = make("natural", t, v, bc="clamped", extrapolate="linear")
    tq = rng.uniform(t[0] - 1, t[-1] + 1, 30)
    assert_allclose(Clip("c", None, [ch]).sample(tq)["a/b"], ref(tq), atol=1e-12)
    q = Rotation.random(9, rng=rng).as_quat()
    chq = Channel("a/rotation", t, q, "bspline", extrapolate="ping-pong")
    refq = make_rotation("bspline", t, q, extrapolate="ping-pong")
    assert_allclose(Clip("c", None, [chq]).sample(tq)["a/rotation"], refq(tq), atol=1e-12)


@pytest.mark.parametrize("backend", BACKENDS)
def test_eased_channel_without_coefficients_is_sampled_too(backend):
    eased = Channel("a/b", [0.0, 1.0, 2.0], [0.0, 1.0, 0.0], "eased", easing="sine-in-out")
    clip = Clip("c", None, [eased, Channel("a/c", [0.0, 1.0], [1.0, 2.0])])
    t = np.linspace(-1, 3, 9)
    assert_allclose(clip.sample_packed(t, backend=backend)[:, 0], eased.spline(t), atol=1e-15)
    assert_allclose(clip.sample_packed(t, backend=backend)[:, 1], np.clip(t, 0, 1) + 1, atol=1e-15)


def test_bad_backend():
    clip = Clip("c", None, [Channel("a/b", [0.0, 1.0], [1.0, 2.0])])
    with pytest.raises(InvalidInputError, match="backend"):
        clip.sample_packed(0.5, backend="gpu")


def test_integer_literal_quaternions_and_untyped_json_numbers(tmp_path):
    ch = Channel("bones/a/rotation", [0, 1], [[0, 0, 0, 1], [0, 0, 1, 0]])
    assert ch.value_type == "quat"
    assert_allclose(ch.sample(0.5), [0, 0, np.sqrt(0.5), np.sqrt(0.5)], atol=1e-15)
    assert Channel("a/count", [0, 1], [1, 3]).value_type == "int"
    doc = {"format": "animkit.clip", "version": 1, "channels": [
        {"path": "a/x", "times": [0, 2], "values": [0, 1]},
        {"path": "a/rotation", "times": [0, 1], "values": [[0, 0, 0, 1], [0, 0, 1, 0]]},
        {"path": "a/n", "type": "int", "times": [0, 1], "values": [4, 7]},
        {"path": "a/on", "times": [0, 1], "values": [False, True]},
    ]}
    path = tmp_path / "c.json"
    path.write_text(json.dumps(doc))
    clip = load_clip(path)
    assert [c.value_type for c in clip] == ["float", "quat", "int", "bool"]
    got = clip.sample(0.5)
    assert_allclose(got["a/x"], 0.25)
    assert got["a/n"] == 4 and got["a/on"].item() is False


@pytest.mark.parametrize("backend", BACKENDS)
def test_uneven_key_counts_and_clustered_keys(rng, backend):
    long_t = np.linspace(0.0, 10.0, 20_000)
    clustered = np.concatenate([[0.0], 1.0 - np.geomspace(1.0, 1e-6, 40), [1.0]])
    clustered = np.unique(np.concatenate([clustered, np.linspace(0, 1, 5)]))
    chans = [Channel("long/x", long_t, np.sin(long_t), "linear"),
             Channel("clustered/x", clustered, rng.normal(size=clustered.size), "step"),
             Channel("clustered/rotation", clustered, Rotation.random(clustered.size, rng=rng).as_quat(), "squad")]
    chans += [Channel(f"short/{i}/x", [0.0, 1.0 + i], [0.0, 1.0], "linear") for i in range(200)]
    clip = Clip("c", None, chans)
    tq = np.concatenate([rng.uniform(-1, 11, 300), clustered, long_t[::997]])
    packed = clip.sample_packed(tq, backend=backend)
    for ch, a, b in zip(clip.channels, clip.layout.starts, clip.layout.stops):
        ref = np.asarray(ch.spline(tq), dtype=float).reshape(tq.size, -1)
        assert_allclose(packed[:, a:b], ref, atol=1e-12, err_msg=repr(ch))
    s = clip._sampler
    assert s.lo_tab.size < 5 * (20_000 + 2 * clustered.size + 200 * 8)  # O(total keys), not O(C * Kmax)


def test_sample_mapping_equals_unpacked_dict(rng):
    clip = _rig(rng, 30)
    tq = rng.uniform(-1, 3, (2, 5))
    lazy = clip.sample(tq)
    full = clip.unpack(clip.sample_packed(tq))
    assert list(lazy) == list(full) == list(clip.paths) and len(lazy) == len(clip)
    for path, v in dict(lazy).items():
        assert v.dtype == full[path].dtype
        assert_array_equal(v, full[path])
    assert "nope" not in lazy
    with pytest.raises(KeyError, match="nope"):
        lazy["nope"]


def test_bad_json_options_point_at_the_option(tmp_path):
    doc = {"format": "animkit.clip", "version": 1, "channels": [
        {"path": "a/p", "kind": "hermite", "times": [0, 1, 2], "values": [0, 1, 0], "options": {"tangents": [1, 2]}}]}
    path = tmp_path / "o.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(InputFileError) as info:
        load_clip(path)
    assert info.value.pointer == "/channels/0/options/tangents"


@pytest.mark.parametrize("backend", BACKENDS)
def test_step_channels_at_wrapped_key_images_match_the_spline_exactly(backend):
    t = np.array([0.1, 0.2, 0.4])  # span 0.30000000000000004: wrapped images of the keys round
    span = t[-1] - t[0]
    chans = [Channel("a/x", t, [1.0, 2.0, 3.0], "step", extrapolate="cycle"),
             Channel("a/y", t, [1.0, 2.0, 3.0], "step", extrapolate="ping-pong"),
             Channel("a/rotation", t, Rotation.random(3, rng=1).as_quat(), "step", extrapolate="cycle")]
    clip = Clip("c", None, chans)
    tq = np.concatenate([t + k * span for k in range(-6, 7)])
    packed = clip.sample_packed(tq, backend=backend)
    for ch, a, b in zip(clip.channels, clip.layout.starts, clip.layout.stops):
        assert_array_equal(packed[:, a:b], np.asarray(ch.spline(tq)).reshape(tq.size, -1))


@pytest.mark.skipif(not NUMBA, reason="numba not installed")
def test_auto_backend_falls_back_to_numpy_when_numba_breaks(monkeypatch):
    from animkit.errors import AnimkitWarning

    clip = Clip("c", None, [Channel("a/b", [0.0, 1.0], [1.0, 2.0])])
    monkeypatch.setenv(backend_policy.ENV_VAR, "auto")
    monkeypatch.setattr(_packed, "_NUMBA_BROKEN", False)
    # auto takes the compiled sampler once it is ready (as after a compile or a load from the disk cache)
    monkeypatch.setattr(backend_policy, "_ready", {_packed.KERNEL.name})

    def broken():
        raise RuntimeError("no LLVM today")

    monkeypatch.setattr(_packed, "_kernel", broken)
    frames = np.linspace(0.0, 1.0, 401)  # enough work for the compiled path (KERNEL.min_work)
    with pytest.warns(AnimkitWarning, match="no LLVM today"):
        assert_allclose(clip.sample_packed(frames)[:, 0], 1.0 + frames)
    assert_allclose(clip.sample_packed(frames)[:, 0], 1.0 + frames)  # no second warning, numpy from now on
    with pytest.raises(RuntimeError, match="no LLVM"):  # an explicit choice is not second-guessed
        clip.sample_packed(0.75, backend="numba")


@pytest.mark.skipif(not NUMBA, reason="numba not installed")
def test_auto_takes_the_compiled_sampler_once_it_pays(monkeypatch):
    clip = Clip("c", None, [Channel("a/b", [0.0, 1.0], [1.0, 2.0])])
    monkeypatch.setenv(backend_policy.ENV_VAR, "auto")
    monkeypatch.setattr(backend_policy, "_ready", set())
    monkeypatch.setattr(backend_policy, "_numpy_work", {})
    used = []
    real = _packed.PackedSampler._sample_numba

    def spy(self, t, backend):
        used.append(t.size)
        return real(self, t, backend)

    monkeypatch.setattr(_packed.PackedSampler, "_sample_numba", spy)
    clip.sample_packed(np.linspace(0, 1, 1000))  # 1000 channel-frames: far from paying a compile
    assert used == []
    backend_policy.mark_ready(_packed.KERNEL)
    clip.sample_packed(np.linspace(0, 1, 1000))
    assert used == [1000]


def test_channel_does_not_freeze_the_callers_arrays(rng):
    t = np.array([0.0, 1.0, 2.0])
    v = rng.normal(size=(3, 2))
    tan = rng.normal(size=(3, 2))
    ch = Channel("a/b", t, v, "hermite", tangents=tan)
    assert t.flags.writeable and v.flags.writeable and tan.flags.writeable
    assert not ch.times.flags.writeable and not ch.values.flags.writeable
    t[0] = -5.0  # editing the caller's array later does not change the channel
    assert ch.times[0] == 0.0


def test_clips_pickle(rng):
    import pickle

    clip = _rig(rng, 21)
    back = pickle.loads(pickle.dumps(clip))
    tq = rng.uniform(-1, 3, 20)
    assert back.paths == clip.paths
    assert_array_equal(back.sample_packed(tq), clip.sample_packed(tq))
    q = clip.channels[0].spline
    assert_array_equal(pickle.loads(pickle.dumps(q))(tq), q(tq))
