"""io.motionfile and io.gltf.replace_skin_animation: motions and clips back into BVH layouts and glTF documents."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from numpy.testing import assert_allclose

from _helpers import DATA
from animkit.cleanup import reduce_motion
from animkit.errors import InvalidInputError
from animkit.io.bvh import clip_from_motion, read_bvh
from animkit.io.gltf import GltfAnimation, GltfChannel, GltfSampler, read_gltf, replace_skin_animation
from animkit.io.motionfile import load_motion, save_clip_file, save_motion

FOX = DATA / "gltf" / "Fox" / "glTF-Binary" / "Fox.glb"
FIGURE = DATA / "gltf" / "RiggedFigure" / "glTF-Binary" / "RiggedFigure.glb"
WALK = DATA / "bvh" / "cmu_02_01.bvh"


def joint_worlds(doc, animation, times):
    return doc.world_matrices(animation, times)[:, doc.skins[0].joints]


@pytest.mark.parametrize("path, animation", [(FOX, "Walk"), (FIGURE, None)])
def test_a_motions_own_clip_reproduces_the_document(path, animation):
    src = load_motion(path, animation=animation)
    ai = src.animation
    doc = replace_skin_animation(src.document, clip_from_motion(src.motion), animation=ai)
    t = src.motion.times
    # the joints' world transforms of the rewritten animation equal the original ones (RiggedFigure's root joint
    # hangs below a Z-up node and an Armature node: its values are re-expressed in its parent's frame)
    assert_allclose(joint_worlds(doc, ai, t), joint_worlds(src.document, ai, t), atol=2e-6)
    assert len(doc.meshes) == len(src.document.meshes) and len(doc.animations) == len(src.document.animations)
    others = [k for k in range(len(doc.animations)) if k != ai]
    for k in others:
        assert doc.animations[k] is src.document.animations[k]


def test_fox_keeps_its_key_rate_and_writes_cubic_splines(tmp_path):
    src = load_motion(FOX, animation="Survey")
    assert src.fps == 24.0 and src.motion.n_frames == 83
    clip, rep = reduce_motion(src.motion, 0.01)
    out = tmp_path / "fox.glb"
    save_clip_file(out, clip, source=src)
    doc = read_gltf(out)
    assert "CUBICSPLINE" in {s.interpolation for s in doc.animations[0].samplers}
    back = load_motion(out, animation="Survey", fps=24.0)  # reduced keys are irregular: say the rate
    d = np.linalg.norm(back.motion.fk(backend="numpy").positions - src.motion.fk(backend="numpy").positions, axis=-1)
    assert d.max() <= rep.tolerance * (1 + 1e-4)


def test_animated_nodes_between_joints_are_refused():
    src = load_motion(FIGURE)
    doc = src.document
    z_up = next(i for i, n in enumerate(doc.nodes) if n.name == "Z_UP")
    a = doc.animations[0]
    spin = GltfSampler(np.array([0.0, 1.0]), np.array([[0.0, 0, 0, 1], [0.0, 0.0, 0.6, 0.8]]), "LINEAR")
    moving = replace(doc, animations=(GltfAnimation(a.name, (*a.channels, GltfChannel(len(a.samplers), z_up,
                                                                                       "rotation")),
                                                    (*a.samplers, spin)),))
    with pytest.raises(InvalidInputError, match="animated non-joint nodes"):
        replace_skin_animation(moving, clip_from_motion(src.motion))


def test_bvh_layout_is_kept_and_a_new_root_translation_falls_back(tmp_path):
    src = load_motion(WALK)
    out = tmp_path / "same.bvh"
    save_motion(out, src.motion, src)
    assert read_bvh(out).channels == src.bvh.channels
    # a motion whose joint gets translations the layout has no channels for is written with the default layout
    tr = src.motion.translations.copy()
    j = src.motion.skeleton.index("LeftArm")
    tr[:, j] = [0.0, 0.1, 0.0]
    out2 = tmp_path / "moved.bvh"
    save_motion(out2, replace(src.motion, translations=tr), src)
    got = read_bvh(out2)
    # the default layout is the one every BVH reader agrees on: the constant shift is in LeftArm's OFFSET
    assert_allclose(got.skeleton.offsets[j], src.motion.skeleton.offsets[j] + [0.0, 0.1, 0.0], atol=1e-9)
    moved = replace(src.motion, translations=tr)
    assert_allclose(got.motion.fk(backend="numpy").positions, moved.fk(backend="numpy").positions, atol=1e-4)


def test_bad_outputs(tmp_path):
    src = load_motion(WALK)
    with pytest.raises(InvalidInputError, match="output must be"):
        save_motion(tmp_path / "x.fbx", src.motion, src)
    with pytest.raises(InvalidInputError, match="does not exist"):
        save_motion(tmp_path / "nope" / "x.bvh", src.motion, src)
    clip = clip_from_motion(src.motion)
    with pytest.raises(InvalidInputError, match="needs its skeleton"):
        save_clip_file(tmp_path / "x.glb", clip)
    with pytest.raises(InvalidInputError, match="input must be"):
        load_motion(DATA / "bvh" / "SOURCE_AND_LICENSE.md")
    with pytest.raises(InvalidInputError, match="names no joint"):
        replace_skin_animation(read_gltf(FOX), clip)
