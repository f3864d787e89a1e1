"""Export of Euler-angle channels for every joint kind: a hinge about y and z, a piston along z, a ball joint
with a non-default Euler order and non-identity joint axes.  glb -> re-import -> world joint positions at sampled
times equal animkit's own FK of the clip (the contract: the rig's model ``T(offset) R_rest A R_joint A^T``)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from animkit.io.gltf import export_glb, read_gltf
from animkit.rig import Skeleton
from animkit.rig.fk import forward_kinematics

_spec = importlib.util.spec_from_file_location("_gltf_export_helpers", Path(__file__).with_name("test_gltf_export.py"))
assert _spec is not None and _spec.loader is not None
_helpers_mod = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_helpers_mod)
validate, problems = _helpers_mod.validate, _helpers_mod.problems

channel_mod = pytest.importorskip("animkit.animation.channel")
clip_mod = pytest.importorskip("animkit.animation.clip")
Channel, Clip = channel_mod.Channel, clip_mod.Clip

NAMES = ["root", "hinge_y", "hinge_z", "piston_z", "ball_xzy", "tip"]


def kinds_rig() -> Skeleton:
    rng = np.random.default_rng(3)
    rest = rng.normal(size=(6, 4))
    rest /= np.linalg.norm(rest, axis=1, keepdims=True)
    # non-identity joint axes on the ball joint (an orthonormal frame with det +1)
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    q *= np.sign(np.linalg.det(q))
    axes = np.tile(np.eye(3), (6, 1, 1))
    axes[4] = q
    return Skeleton.from_arrays(
        NAMES, [-1, 0, 1, 2, 3, 4],
        [[0.1, 0.2, 0.3], [0, 1, 0], [0, 0.8, 0.1], [0.2, 0.7, 0], [0, 0.5, 0], [0, 0.4, 0.1]],
        rest_rotations=rest, axes=axes,
        joint_kinds=["free", "hinge", "hinge", "piston", "ball", "fixed"],
        euler_orders=["ZYX", "ZYX", "ZYX", "ZYX", "XZY", "ZYX"],
        joint_axis=[[1, 0, 0], [0, 1, 0], [0, 0, 1], [0, 0, 1], [1, 0, 0], [1, 0, 0]])


T_KEYS = np.array([0.0, 0.3, 0.7, 1.2])


def kinds_clip() -> tuple[Clip, dict[str, np.ndarray]]:
    rng = np.random.default_rng(11)
    vals = {n: rng.uniform(-1.2, 1.2, (4, 3)) for n in NAMES[:5]}
    for n in ("hinge_y", "hinge_z", "piston_z"):
        vals[n][:, 1:] = 0.0  # only component 0 is a hinge's / piston's DoF
    chans = [Channel(f"bones/{n}/pose", T_KEYS, vals[n], "linear") for n in NAMES[:5]]
    return Clip("kinds", None, chans), vals


def animkit_world_positions(skel: Skeleton, clip: Clip, t: np.ndarray) -> np.ndarray:
    s = clip.sample(t)
    pose = np.zeros((t.size, len(NAMES), 3))
    for j, n in enumerate(NAMES[:5]):
        pose[:, j] = s[f"bones/{n}/pose"]
    return np.asarray(forward_kinematics(skel, pose).positions)


def test_every_joint_kind_exports_to_the_rigs_fk(tmp_path: Path) -> None:
    skel = kinds_rig()
    clip, _ = kinds_clip()
    p = tmp_path / "kinds.glb"
    # the rate only matters between keys (joint angles are interpolated linearly, glTF slerps the baked quaternions)
    export_glb(p, skel, [], [clip], fps=480)
    back = read_gltf(p)
    t = np.concatenate([T_KEYS, np.linspace(0, 1.2, 25), [-0.5, 2.0]])  # keys, between keys, clamped outside
    want = animkit_world_positions(skel, clip, np.clip(t, 0, 1.2))
    nodes = [back.node_names.index(n) for n in NAMES]
    got = back.world_matrices(0, t)[:, nodes][..., :3, 3]
    assert_allclose(got, want, atol=1e-5)
    # at the keys and at the rate's sample times the baked track is exact up to float32 storage
    r = validate(p)[0]
    assert r["issues"]["numErrors"] == 0 and r["issues"]["numWarnings"] == 0, problems(r)


def test_piston_translation_is_not_lost(tmp_path: Path) -> None:
    """A piston moves its child: the exported file must move it too (it was written as a rotation-only track)."""
    skel = kinds_rig()
    clip, _ = kinds_clip()
    p = tmp_path / "kinds.glb"
    export_glb(p, skel, [], [clip], fps=60)
    back = read_gltf(p)
    node = back.node_names.index("piston_z")
    at0 = back.world_matrices(0, np.array([0.0, 0.3]))
    ref = animkit_world_positions(skel, clip, np.array([0.0, 0.3]))
    # the piston's own origin moves by its DoF along its axis between the keys
    moved = np.linalg.norm(ref[1, 3] - ref[0, 3])
    assert moved > 0.1
    assert_allclose(at0[:, node][..., :3, 3], ref[:, 3], atol=1e-5)


def test_hinge_about_y_is_not_a_rotation_about_x(tmp_path: Path) -> None:
    """The demo author's report: a hinge's DoF is an angle about its own axis, not an Euler x angle."""
    skel = Skeleton.from_arrays(["a", "b", "c"], [-1, 0, 1], [[0, 0, 0], [1, 0, 0], [1, 0, 0]],
                                joint_kinds=["hinge", "hinge", "fixed"], joint_axis=[[0, 1, 0], [0, 0, 1], [1, 0, 0]])
    clip = Clip("h", None, [Channel("bones/a/pose", [0.0, 1.0], [[0, 0, 0], [np.pi / 2, 0, 0]], "linear"),
                            Channel("bones/b/pose", [0.0, 1.0], [[0, 0, 0], [np.pi / 2, 0, 0]], "linear")])
    p = tmp_path / "h.glb"
    export_glb(p, skel, [], [clip])
    back = read_gltf(p)
    w = back.world_matrices(0, np.array([1.0]))[0]
    # a: +90 deg about y sends +x to -z; b: +90 deg about (a's) z sends its +x to a's +y = world +y
    assert_allclose(w[back.node_names.index("b"), :3, 3], [0, 0, -1], atol=1e-6)
    assert_allclose(w[back.node_names.index("c"), :3, 3], [0, 1, -1], atol=1e-6)


def test_two_channels_on_one_target_refused(tmp_path: Path) -> None:
    from animkit.errors import InvalidInputError

    skel = kinds_rig()
    clip = Clip("dup", None, [Channel("bones/piston_z/pose", [0.0, 1.0], [[0.0, 0, 0], [1.0, 0, 0]], "linear"),
                              Channel("bones/piston_z/translation", [0.0, 1.0], [[0.0, 0, 0], [1.0, 0, 0]], "linear")])
    with pytest.raises(InvalidInputError, match="both animate the translation"):
        export_glb(tmp_path / "d.glb", skel, [], [clip])
    assert not (tmp_path / "d.glb").exists()
