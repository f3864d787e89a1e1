"""animkit.load returns a typed Scene: a BVH file's Motion is a field (with the older extras["motion"] alias)."""

from __future__ import annotations

import typing

import numpy as np

import animkit
from _helpers import DATA
from animkit.animation import Clip, motion_from_clip
from animkit.io import Scene
from animkit.rig import Skeleton
from animkit.rig.motion import Motion


def test_load_is_typed() -> None:
    hints = typing.get_type_hints(animkit.load, localns={"Scene": Scene})  # (imported lazily by animkit)
    assert hints["return"] is Scene
    from animkit.io.gltf import SkinnedMesh

    fields = typing.get_type_hints(Scene, localns={"SkinnedMesh": SkinnedMesh, "Clip": Clip})  # both typing-only
    assert fields["motion"] == Motion | None and fields["skeletons"] == list[Skeleton]
    assert fields["clips"] == list[Clip]


def test_bvh_motion_is_a_field() -> None:
    sc = animkit.load(DATA / "bvh" / "cmu_02_01.bvh")
    assert isinstance(sc.motion, Motion) and sc.motion is sc.extras["motion"]
    assert sc.motion.n_frames == 344 and sc.motion.skeleton is sc.skeleton
    # the scene's clip binds back to the same motion
    back = motion_from_clip(sc.clips[0], sc.skeleton)
    np.testing.assert_allclose(back.rotations, sc.motion.rotations, atol=1e-9)
    fox = animkit.load(DATA / "gltf" / "Fox" / "glTF-Binary" / "Fox.glb")
    assert fox.motion is None and "motion" not in fox.extras


def test_extras_alias_both_ways() -> None:
    sk = Skeleton.from_arrays(["a"], [-1])
    m = Motion.from_arrays(sk, np.zeros((2, 1, 3)))
    assert Scene(extras={"motion": m}).motion is m
    s = Scene(motion=m)
    assert s.extras["motion"] is m
