"""The binding layer: the channel-path grammar (escapes round-trip), resolving clips against skeletons with clear
errors, clips -> pose arrays / Motion and poses / Motion -> clips, and clip files of animkit 0.1 (version 1)."""

from __future__ import annotations

import json
import re
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from numpy.testing import assert_allclose
from scipy.spatial.transform import Rotation

from _helpers import DATA
from animkit.animation import Channel, Clip, load_clip, save_clip
from animkit.animation.binding import (
    PROPERTIES,
    LegacyPathWarning,
    bind,
    bone_channels,
    bone_path,
    channel_path,
    clip_from_motion,
    clip_from_poses,
    escape_name,
    motion_from_clip,
    parse_path,
    sample_pose,
    unescape_name,
)
from animkit.errors import InputFileError, InvalidInputError
from animkit.io.bvh import read_bvh
from animkit.rig import Skeleton, forward_kinematics
from animkit.rig.motion import Motion

CLIPS = DATA / "clips"
ROOT = Path(__file__).resolve().parents[2]


def kinds_rig(names: tuple[str, ...] = ("root", "hinge", "piston", "ball", "tip")) -> Skeleton:
    rng = np.random.default_rng(8)
    return Skeleton.from_arrays(
        list(names), [-1, 0, 1, 2, 3], rng.normal(size=(5, 3)),
        rest_rotations=Rotation.random(5, rng=rng).as_quat(), axes=Rotation.random(5, rng=rng).as_matrix(),
        joint_kinds=["free", "hinge", "piston", "ball", "fixed"], euler_orders=["ZYX", "ZYX", "ZYX", "XZY", "XYZ"],
        joint_axis=[[1, 0, 0], [0.3, -0.5, 0.8], [0, 0, 1], [1, 0, 0], [1, 0, 0]])


def kinds_motion(sk: Skeleton, n: int = 25) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    t = np.arange(n) / 24.0
    rot = np.zeros((n, 5, 3))
    rot[:, 0] = np.stack([np.sin(t), 0.5 * np.cos(2 * t), t], -1)
    rot[:, 1, 0] = 2.0 * t  # a hinge past pi
    rot[:, 2, 0] = 0.3 * np.sin(3 * t)  # piston
    rot[:, 3] = np.stack([0.4 * t, -0.2 + t, 0.9 * np.sin(t)], -1)
    trans = np.zeros((n, 5, 3))
    trans[:, 0] = np.stack([0.1 * t, 0.0 * t, -0.3 * t], -1)
    return t, rot, trans


# ------------------------------------------------------------------------------------------------ grammar
@given(st.text(min_size=1, max_size=20))
def test_escape_round_trips_every_name(name: str) -> None:
    seg = escape_name(name)
    assert "/" not in seg and not re.search(r"\s", seg)
    assert unescape_name(seg) == name
    p = channel_path("bones", name, "euler")
    assert parse_path(p).name == name and parse_path(p).prop == "euler"
    Channel(p, [0.0], [[0.0, 0.0, 0.0]])  # a valid channel path (no whitespace)


def test_escape_examples_and_errors() -> None:
    assert channel_path("bones", "upper arm", "rotation") == "bones/upper%20arm/rotation"
    assert escape_name("a/b%c") == "a%2Fb%25c" and unescape_name("a%2fb%25c") == "a/b%c"
    assert bone_path("Hips", "translation") == "bones/Hips/translation"
    assert str(parse_path("lights/key%201/color")) == "lights/key%201/color"
    with pytest.raises(InvalidInputError, match="must not be empty"):
        channel_path("bones", "", "euler")
    with pytest.raises(InvalidInputError, match=r"bones have the properties \['angle', 'euler'"):
        channel_path("bones", "arm", "quaternion")
    with pytest.raises(InvalidInputError, match="family must be one of"):
        channel_path("bone", "arm", "euler")
    with pytest.raises(InvalidInputError, match="two hex digits"):
        parse_path("bones/a%2/euler")
    with pytest.raises(InvalidInputError, match="not UTF-8"):
        parse_path("bones/a%FF/euler")
    with pytest.raises(InvalidInputError, match=r"must read bones/<name>/<property> \(a '/' inside a name"):
        parse_path("bones/a/b/euler")
    with pytest.raises(InvalidInputError, match=r"'bones/arm/spin'.*properties"):
        parse_path("bones/arm/spin")
    with pytest.raises(InvalidInputError, match="family must be one of"):
        parse_path("characters/bob/state")
    assert parse_path("characters/bob/state", strict=False) is None


def test_docs_table_lists_the_grammar() -> None:
    """docs/animation.md has one table row per property of the grammar, with its value shape."""
    text = (ROOT / "docs" / "animation.md").read_text(encoding="utf-8")
    rows = re.findall(r"^\| `([a-z]+)/<[a-z]+>/([a-z]+)` \| ([^|]+) \|", text, re.M)
    documented = {(f, p): shape.strip() for f, p, shape in rows}
    assert set(documented) == set(PROPERTIES)
    for key, spec in PROPERTIES.items():
        assert documented[key].startswith(spec.value_type), key


# ------------------------------------------------------------------------------------------------ resolving
def test_the_grammar_decides_which_channels_hold_quaternions() -> None:
    from animkit.animation.paths import PROPERTIES, holds_quaternions

    for (family, prop), spec in PROPERTIES.items():  # every grammar row answers by its value type
        assert holds_quaternions(f"{family}/a%20b/{prop}") == (spec.value_type == "quat"), (family, prop)
    # paths of the caller's own families: the last part decides
    assert holds_quaternions("characters/bob/orientation") and holds_quaternions("a/rotation")
    assert not holds_quaternions("characters/bob/heading") and not holds_quaternions("bones/b/euler")
    assert not holds_quaternions("lights/key/intensity")
    # a channel infers its value type from the same answer: 4 numbers on bones/<b>/rotation are a quaternion,
    # 4 numbers on a material colour (RGBA) are floats
    q = [[0.0, 0.0, 0.0, 1.0], [0.0, 0.0, 1.0, 0.0]]
    assert Channel("bones/b/rotation", [0, 1], q).value_type == "quat"
    assert Channel("materials/m/color", [0, 1], q).value_type == "float"
    assert Channel("bones/b/rotation", [0, 1], q, value_type="float").value_type == "float"


def test_bind_errors_name_the_path() -> None:
    sk = kinds_rig()
    t = [0.0, 1.0]

    def clip(*chans: Channel) -> Clip:
        return Clip("c", None, list(chans))

    with pytest.raises(InvalidInputError, match=r"'bones/bal/euler' names no bone.*did you mean 'ball'"):
        bind(clip(Channel("bones/bal/euler", t, np.zeros((2, 3)))), sk)
    with pytest.raises(InvalidInputError, match=r"'bones/ball/euler' must hold float values of shape \(3,\).*"
                                                 r"got float values of shape \(4,\)"):
        bind(clip(Channel("bones/ball/euler", t, np.zeros((2, 4)))), sk)
    with pytest.raises(InvalidInputError, match=r"'bones/hinge/euler': 'hinge' is a hinge joint.*"
                                                 r"key 'bones/hinge/angle'"):
        bind(clip(Channel("bones/hinge/euler", t, np.zeros((2, 3)))), sk)
    with pytest.raises(InvalidInputError, match="'tip' is a fixed joint"):
        bind(clip(Channel("bones/tip/rotation", t, [[0, 0, 0, 1.0]] * 2)), sk)
    with pytest.raises(InvalidInputError, match="'bones/ball/euler' and 'bones/ball/rotation' both set the pose"):
        bind(clip(Channel("bones/ball/euler", t, np.zeros((2, 3))),
                  Channel("bones/ball/rotation", t, [[0, 0, 0, 1.0]] * 2)), sk)
    with pytest.raises(InvalidInputError, match="both set the translation"):
        bind(clip(Channel("bones/root/translation", t, np.zeros((2, 3))),
                  Channel("bones/root/position", t, np.zeros((2, 3)))), sk)
    with pytest.raises(InvalidInputError, match="handles have the properties"):
        bind(clip(Channel("handles/tip/goal", t, np.zeros((2, 3)))), sk)
    # scene properties, scales and the caller's own paths are not bone values
    b = bind(clip(Channel("lights/key/intensity", t, [1.0, 2.0]), Channel("characters/bob/state", t, ["a", "b"]),
                  Channel("bones/ball/scale", t, np.ones((2, 3))), Channel("handles/tip/target", t, np.zeros((2, 3)))),
             sk)
    assert b.unbound == ("lights/key/intensity", "characters/bob/state", "bones/ball/scale")
    assert b.handles == {4: "handles/tip/target"} and not b.posed.any()


def test_legacy_float_rotation_is_read_as_the_pose_row() -> None:
    sk = kinds_rig()
    rows = np.array([[0.2, 0.0, 0.0], [0.5, 0.0, 0.0]])
    clip = Clip("c", None, [Channel("bones/hinge/rotation", [0.0, 1.0], rows)])
    with pytest.warns(LegacyPathWarning, match="read as the pose row 'bones/hinge/pose'"):
        rot, _ = sample_pose(clip, sk, [0.0, 0.5, 1.0])
    assert_allclose(rot[:, 1, 0], [0.2, 0.35, 0.5])
    # and animkit 0.1's glTF names (whitespace written '_') still find their bone
    sk2 = kinds_rig(("root", "upper arm", "piston", "ball", "tip"))
    clip = Clip("c", None, [Channel("bones/upper_arm/angle", [0.0, 1.0], [0.1, 0.2])])
    assert bind(clip, sk2).channels[0].joint == 1


# ------------------------------------------------------------------------------------------------ poses <-> clips
@pytest.mark.parametrize("rotation", ["euler", "quat"])
def test_clip_from_poses_round_trip_every_joint_kind(rotation: str) -> None:
    sk = kinds_rig()
    t, rot, trans = kinds_motion(sk)
    clip = clip_from_poses(sk, t, rot, trans, rotation=rotation, name="k")
    want = {"euler": ["bones/root/euler", "bones/root/translation", "bones/hinge/angle", "bones/piston/length",
                      "bones/ball/euler"],
            "quat": ["bones/root/rotation", "bones/root/translation", "bones/hinge/angle", "bones/piston/length",
                     "bones/ball/rotation"]}[rotation]
    assert list(clip.paths) == want
    got_r, got_t = sample_pose(clip, sk, t)
    assert_allclose(got_r, rot, atol=1e-9)  # quaternion channels come back continuous: the keyed angles
    assert_allclose(got_t, trans, atol=1e-15)
    # between keys: the same FK as the channels' own interpolation (Euler: componentwise; quat: slerp)
    tm = (t[:-1] + t[1:]) / 2
    r_mid, t_mid = sample_pose(clip, sk, tm)
    fk = forward_kinematics(sk, r_mid, t_mid).parent_from_bone
    if rotation == "euler":
        ref = 0.5 * (rot[:-1] + rot[1:])
        assert_allclose(r_mid, ref, atol=1e-12)
    else:
        q = clip.sample(tm)["bones/ball/rotation"]
        r_joint = Rotation.from_quat(q).as_matrix()
        A = sk.axes[3]
        rest = Rotation.from_quat(sk.rest_rotations[3]).as_matrix()
        assert_allclose(fk[:, 3, :3, :3], rest @ A @ r_joint @ A.T, atol=1e-12)
    assert np.isfinite(fk).all()


@pytest.mark.parametrize("shape", [(), (5,), (2, 3)])
def test_sample_batch_shapes(shape: tuple[int, ...]) -> None:
    sk = kinds_rig()
    t, rot, trans = kinds_motion(sk)
    clip = clip_from_poses(sk, t, rot, trans, rotation="quat")
    times = np.random.default_rng(1).uniform(0, 1, shape)
    r, tr = sample_pose(clip, sk, times)
    assert r.shape == (*shape, 5, 3) and tr.shape == (*shape, 5, 3)
    flat_r, _ = sample_pose(clip, sk, times.reshape(-1))
    assert_allclose(forward_kinematics(sk, r.reshape(-1, 5, 3)).parent_from_bone,
                    forward_kinematics(sk, flat_r).parent_from_bone, atol=1e-12)


def test_names_with_reserved_characters_round_trip_through_a_file(tmp_path: Path) -> None:
    names = ("root/top", "hinge 1", "pis%ton", "bäll\t", "tip")
    sk = kinds_rig(names)
    t, rot, trans = kinds_motion(sk)
    clip = clip_from_poses(sk, t, rot, trans)
    assert "bones/root%2Ftop/euler" in clip and "bones/bäll%09/euler" in clip
    save_clip(clip, tmp_path / "n.clip.json")
    back = load_clip(tmp_path / "n.clip.json")
    assert back.paths == clip.paths
    assert_allclose(sample_pose(back, sk, t)[0], rot, atol=1e-12)


def test_key_times_and_kinds() -> None:
    sk = kinds_rig()
    t, rot, trans = kinds_motion(sk)
    clip = clip_from_poses(sk, t, rot, trans, key_times=t[::6], kind={"ball": "catmull-rom"})
    assert_allclose(clip["bones/ball/euler"].times, t[::6])
    assert clip["bones/ball/euler"].kind == "catmull-rom" and clip["bones/hinge/angle"].kind == "linear"
    assert_allclose(sample_pose(clip, sk, t[::6])[0], rot[::6], atol=1e-12)
    with pytest.raises(InvalidInputError, match=r"key_times\[0\]=0.01 is not one of the frame times"):
        clip_from_poses(sk, t, rot, key_times=[0.01])
    with pytest.raises(InvalidInputError, match="rotation_kind"):
        clip_from_poses(sk, t, rot, rotation="quat", kind="natural")
    eased = clip_from_poses(sk, t[:3], rot[:3], kind="eased", easing="sine-in-out", joints=["ball"])
    assert eased.paths == ("bones/ball/euler",) and eased["bones/ball/euler"].options == {"easing": "sine-in-out"}
    with pytest.raises(InvalidInputError, match="shape"):
        clip_from_poses(sk, t, rot[:, :4])
    one = bone_channels(sk, "hinge", [0.0, 1.0], [[0.1, 0, 0], [0.2, 0, 0]], [[0, 0, 0], [1, 0, 0]])
    assert [c.path for c in one] == ["bones/hinge/angle", "bones/hinge/translation"]


def test_bvh_motion_round_trips_through_a_quaternion_clip() -> None:
    """A real file: Motion -> clip of slerp quaternions (as BVH scenes hold) -> Motion gives the file's angles."""
    m = read_bvh(DATA / "bvh" / "cmu_02_01.bvh").motion
    clip = clip_from_motion(m, rotation="quat")
    assert clip.duration == pytest.approx(m.duration) and "bones/Hips/translation" in clip
    back = motion_from_clip(clip, m.skeleton)
    assert back.n_frames == m.n_frames and back.frame_time == pytest.approx(m.frame_time)
    # the continuity rule recovers the file's own angle curves (not only the same matrices)
    assert_allclose(back.rotations, m.rotations, atol=1e-9)
    assert_allclose(back.translations, m.translations, atol=1e-12)
    # a clip off the frame grid needs fps; then frames are k / fps
    kt = np.array([0.0, 0.3, 1.1, 2.0, m.duration])
    thin = clip_from_motion(m, key_times=kt, rotation="quat")
    with pytest.raises(InvalidInputError, match="give fps"):
        motion_from_clip(thin, m.skeleton)
    at = motion_from_clip(thin, m.skeleton, fps=10)
    assert at.n_frames == int(np.ceil(m.duration * 10 - 1e-4)) + 1 and at.frame_time == pytest.approx(0.1)
    # keys resampled by Motion.sample (slerp): the same rotations as the motion at those times
    r_ref, _ = m.sample(kt)
    assert_allclose(forward_kinematics(m.skeleton, sample_pose(thin, m.skeleton, kt)[0]).parent_from_bone,
                    forward_kinematics(m.skeleton, r_ref).parent_from_bone, atol=1e-9)


def test_sample_over_a_base_pose() -> None:
    """``base=``: joints without a channel keep the base's pose and translation rows (a clip played over a
    motion), driven joints take the clip's, and quaternion channels start nearest the base's first row."""
    sk = kinds_rig()
    t, rot, trans = kinds_motion(sk)
    rot[:, 3, 0] += 2 * np.pi  # a ball joint's angle a turn away from its principal value
    clip = clip_from_poses(sk, t, rot, trans, rotation="quat", rotation_kind="slerp", joints=["ball"])
    base_rot = np.full((t.size, 5, 3), 0.25)
    base_rot[:, 3] = rot[0, 3] + 0.1  # near the turned representation
    base_tr = np.full((t.size, 5, 3), -0.5)
    r, tr = bind(clip, sk).sample(t, base=(base_rot, base_tr))
    assert_allclose(r[:, 3], rot[:, 3], atol=1e-9)  # nearest the base at frame 0, then continuous
    others = [0, 1, 2, 4]
    assert_allclose(r[:, others], base_rot[:, others]) and assert_allclose(tr, base_tr)
    r0, tr0 = bind(clip, sk).sample(t)  # without a base: the rest pose, principal values at frame 0
    assert_allclose(r0[:, others], 0.0) and assert_allclose(tr0, 0.0)
    assert_allclose(r0[:, 3, 0], rot[:, 3, 0] - 2 * np.pi, atol=1e-9)
    # broadcasting base rows (one pose for every time), and None translations
    r1, tr1 = bind(clip, sk).sample(t[:3], base=(base_rot[0], None))
    assert_allclose(r1[:, others], base_rot[:3, others]) and assert_allclose(tr1, 0.0)
    with pytest.raises(InvalidInputError, match="broadcast"):
        bind(clip, sk).sample(t, base=(np.zeros((2, 5, 3)), None))


def test_four_float_rotation_curves_are_normalized_quaternions() -> None:
    """A bones/<b>/rotation channel may hold quaternion components on a float curve (glTF CUBICSPLINE
    rotations): its samples are normalized, so it plays the rotation of the normalized curve."""
    sk = kinds_rig()
    t = np.linspace(0, 1, 5)
    q = Rotation.from_rotvec(np.outer(t, [0.3, -1.0, 0.5])).as_quat()
    tangents = np.gradient(q, t, axis=0)
    cubic = Clip("c", None, [Channel("bones/ball/rotation", t, 2.0 * q, "hermite", value_type="float",
                                     tangents=2.0 * tangents)])
    tt = np.linspace(0, 1, 17)
    r, _ = bind(cubic, sk).sample(tt)
    raw = np.asarray(cubic.sample(tt)["bones/ball/rotation"])
    want = Rotation.from_quat(raw / np.linalg.norm(raw, axis=-1, keepdims=True))
    got = forward_kinematics(sk, r).parent_from_bone[:, 3, :3, :3]
    a = np.asarray(sk.axes[3])
    rest = Rotation.from_quat(sk.rest_rotations[3]).as_matrix()
    assert_allclose(got, rest @ a @ want.as_matrix() @ a.T, atol=1e-12)  # R_rest A R_joint A^T
    with pytest.raises(InvalidInputError, match="must hold quat values"):
        bind(Clip("c", None, [Channel("bones/ball/rotation", t, np.zeros((5, 5)), "linear")]), sk)


def test_euler_clip_to_motion_and_frame_times() -> None:
    sk = kinds_rig()
    t, rot, trans = kinds_motion(sk)
    m = Motion.from_arrays(sk, rot, trans, frame_time=1 / 24.0, name="m")
    back = motion_from_clip(clip_from_motion(m), sk)
    assert_allclose(back.rotations, rot, atol=1e-12) and back.name == "m"
    assert_allclose(back.translations, trans, atol=1e-15)
    none = motion_from_clip(clip_from_poses(sk, t, rot), sk)
    assert none.translations is None
    with pytest.raises(InvalidInputError, match="0 frames"):
        clip_from_motion(Motion.from_arrays(sk, np.zeros((0, 5, 3))))


# ------------------------------------------------------------------------------------------------ version 1 files
def test_version_1_files_are_converted_on_load(tmp_path: Path) -> None:
    from animkit.characters import default_character

    exp = np.load(CLIPS / "v1_expected.npz")
    body = default_character().skeleton
    demo = load_clip(CLIPS / "demo_keys_v1.clip.json")
    assert "bones/spine/pose" in demo and "bones/hips/position" in demo and "handles/hand_r/target" in demo
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # converted paths need no legacy handling
        rot, trans = sample_pose(demo, body, exp["demo_times"])
    # the file predates the humanoid's ponytail: its 21 bones come back as main posed them, the 5 new ones at rest
    n_old = exp["demo_pose"].shape[1]
    assert_allclose(rot[:, :n_old], exp["demo_pose"], atol=1e-12)
    assert_allclose(rot[:, n_old:], 0.0, atol=0)
    assert_allclose(trans[:, :n_old], exp["demo_trans"], atol=1e-12)
    assert_allclose(trans[:, n_old:], 0.0, atol=0)
    # BVH clip of animkit 0.1: quaternion rotations keep their path, the offset-included translation is a position
    walk = load_clip(CLIPS / "bvh_walk5_v1.clip.json")
    bvh = read_bvh(DATA / "bvh" / "cmu_02_01.bvh")
    m = motion_from_clip(walk, bvh.skeleton)
    assert_allclose(m.rotations, exp["bvh_rot"], atol=1e-9)
    assert_allclose(m.translations[:, 0], exp["bvh_trans"][:, 0], atol=1e-12)
    # saving writes the current version; the file reads back the same
    save_clip(walk, tmp_path / "w.clip.json")
    doc = json.loads((tmp_path / "w.clip.json").read_text())
    assert doc["version"] == 2 and "bones/Hips/position" in [c["path"] for c in doc["channels"]]
    assert load_clip(tmp_path / "w.clip.json").paths == walk.paths
    doc["version"] = 3
    (tmp_path / "w3.clip.json").write_text(json.dumps(doc))
    with pytest.raises(InputFileError, match="newer"):
        load_clip(tmp_path / "w3.clip.json")
