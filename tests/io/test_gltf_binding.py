"""glTF clips through the binding: a glTF animation read as bone channels, bound to the file's skeleton and run
through animkit's FK, gives the file's own joint world transforms; canonical paths export and read back."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.spatial.transform import Rotation

import animkit
from _helpers import DATA, shared_file
from animkit.animation import Channel, Clip, clip_from_poses, sample_pose
from animkit.errors import InvalidInputError
from animkit.io._gltf_anim import local_matrices, world_from_local
from animkit.io.gltf import export_glb
from animkit.rig import Skeleton, forward_kinematics


def joint_worlds(scene: animkit.io.Scene, animation: int, t: np.ndarray) -> np.ndarray:
    doc = scene.extras["document"]
    nodes = doc.skins[0].joints[scene.extras["skeleton_joint_order"][0]]
    w = world_from_local(doc, local_matrices(doc, animation, t))[:, nodes]
    w[..., :3, :3] /= np.linalg.norm(w[..., :3, :3], axis=-2, keepdims=True)  # the skeleton has no scale
    return w


@pytest.mark.parametrize("path", [DATA / "gltf" / "Fox" / "glTF-Binary" / "Fox.glb", "CesiumMan"])
def test_gltf_clip_bound_to_its_skeleton_reproduces_the_file(path: object) -> None:
    if path == "CesiumMan":
        path = shared_file("gltf", "CesiumMan", "glTF-Binary", "CesiumMan.glb")
    scene = animkit.load(path)
    sk = scene.skeleton
    assert not np.allclose(sk.rest_rotations[:, 3], 1.0)  # rest rotations: joint rotation != node rotation
    for ai, clip in enumerate(scene.clips):
        t = np.linspace(0.0, clip.duration, 23)
        rot, trans = sample_pose(clip, sk, t)
        fk = forward_kinematics(sk, rot, trans).local_from_bone
        want = joint_worlds(scene, ai, t)
        scale = float(np.abs(want[..., :3, 3]).max())
        # float32 keys are normalized by the channel and by the file's sampler at different points: ~1e-7
        assert_allclose(fk[..., :3, 3], want[..., :3, 3], atol=1e-6 * scale)
        assert_allclose(fk[..., :3, :3], want[..., :3, :3], atol=1e-6)


def test_clip_of_many_skins_binds_to_each() -> None:
    """RecursiveSkeletons: one clip animates the joints of 84 skins; strict=False binds it to one skin."""
    scene = animkit.load(shared_file("gltf", "RecursiveSkeletons", "glTF-Binary", "RecursiveSkeletons.glb"))
    clip = scene.clips[0]
    sk = scene.skeletons[1]
    with pytest.raises(InvalidInputError, match="names no bone"):
        sample_pose(clip, sk, [0.0])
    rot, _ = sample_pose(clip, sk, np.linspace(0, clip.duration, 5), strict=False)
    assert rot.shape == (5, sk.n_bones, 3) and np.abs(rot).max() > 0.1


def test_bone_channels_are_relative_to_the_rest() -> None:
    scene = animkit.load(DATA / "gltf" / "Fox" / "glTF-Binary" / "Fox.glb")
    doc, sk = scene.extras["document"], scene.skeleton
    clip = scene.clips[0]
    ch = next(c for c in clip.channels if c.path.endswith("/rotation"))
    name = ch.path.split("/")[1]
    node = doc.nodes[doc.node_names.index(name)]
    a = doc.animations[0]
    s = next(a.samplers[c.sampler] for c in a.channels if c.node == doc.node_names.index(name) and c.path == "rotation")
    # q_joint = q_rest_node^-1 q_node, key by key
    want = (Rotation.from_quat(node.rotation).inv() * Rotation.from_quat(s.output)).as_quat()
    assert_allclose(np.abs(np.sum(ch.values * want, axis=-1)), 1.0, atol=1e-6)
    assert sk.index(name) >= 0


def test_canonical_paths_export_and_read_back(tmp_path: object) -> None:
    """euler / angle / length / translation / rotation channels of a rig with rest rotations and joint axes:
    glb -> load -> bind gives the same FK as the source clip."""
    rng = np.random.default_rng(3)
    sk = Skeleton.from_arrays(
        ["root", "hinge", "piston", "ball", "tip"], [-1, 0, 1, 2, 3],
        [[0.1, 0.2, 0.3], [0, 1, 0], [0, 0.8, 0.1], [0.2, 0.7, 0], [0, 0.5, 0]],
        rest_rotations=Rotation.random(5, rng=rng).as_quat(), axes=Rotation.random(5, rng=rng).as_matrix(),
        joint_kinds=["free", "hinge", "piston", "ball", "fixed"], euler_orders=["ZYX", "ZYX", "ZYX", "XZY", "ZYX"],
        joint_axis=[[1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 0, 0], [1, 0, 0]])
    t = np.array([0.0, 0.3, 0.7, 1.2])
    rot = np.where(sk.dof_mask, rng.uniform(-1.2, 1.2, (4, 5, 3)), 0.0)
    trans = np.zeros((4, 5, 3))
    trans[:, 0] = rng.uniform(-0.5, 0.5, (4, 3))
    for rotation in ("euler", "quat"):
        src = clip_from_poses(sk, t, rot, trans, rotation=rotation, name=rotation)
        p = tmp_path / f"{rotation}.glb"  # type: ignore[operator]
        export_glb(p, sk, [], [src], fps=480)
        back = animkit.load(p)
        tt = np.concatenate([t, np.linspace(0, 1.2, 9)])
        r0, t0 = sample_pose(src, sk, tt)
        r1, t1 = sample_pose(back.clips[0], back.skeleton, tt)
        want = forward_kinematics(sk, r0, t0).local_from_bone
        got = forward_kinematics(back.skeleton, r1, t1).local_from_bone
        assert_allclose(got, want, atol=2e-5)  # float32 storage; Euler baked at 480 fps (slerp between samples)
        assert_allclose(got[:4], want[:4], atol=2e-6)  # at the keys exact up to float32


def test_euler_keys_read_back_as_joint_rotations(tmp_path: object) -> None:
    sk = Skeleton.from_arrays(["a", "b"], [-1, 0], [[0, 0, 0], [0, 1, 0]],
                              rest_rotations=[[0, 0, 0, 1], [0, 0, np.sin(0.3), np.cos(0.3)]])
    clip = Clip("c", None, [Channel("bones/b/euler", [0.0, 1.0], [[0, 0, 0], [0.5, 0, 0]])])
    p = tmp_path / "two.glb"  # type: ignore[operator]
    export_glb(p, sk, [], [clip])
    back = animkit.load(p).clips[0]
    assert back.paths == ("bones/b/rotation",)
    q = back.sample(1.0)["bones/b/rotation"]  # the joint rotation, without the 0.6 rad rest about z
    assert_allclose(np.abs(q @ Rotation.from_rotvec([0.5, 0, 0]).as_quat()), 1.0, atol=1e-6)
