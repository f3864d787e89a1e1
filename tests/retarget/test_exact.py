"""Retargeting reproduces the source where the target has the source's proportions.

* The CMU walk onto itself with every bone renamed (``mixamorig:`` prefix) and every rest frame turned by a random
  rotation, through a glb written here: the joint world positions equal the source's to 1e-9 of the body height.
  The glb stores float32 rest transforms, so "the source" there is the clip on the proportions the file holds
  (they equal the CMU file's to float32 round-off, checked too); the same target built in memory (float64) is
  compared with the CMU clip itself.
* Onto a copy scaled by 0.0254 (inches to metres): every position scales exactly.
"""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.spatial.transform import Rotation

from _helpers import DATA
from animkit.io.bvh import read_bvh
from animkit.io.gltf import export_glb, read_gltf
from animkit.io.retargeting import load_retarget_target, retarget_file
from animkit.retarget import map_bones, plan_retarget
from animkit.rig import Skeleton, bind_pose

WALK = DATA / "bvh" / "cmu_02_01.bvh"


@pytest.fixture(scope="module")
def walk():
    return read_bvh(WALK).motion


def height(sk: Skeleton) -> float:
    b = bind_pose(sk).local_from_bind[:, :3, 3]
    return float(np.ptp(b[:, 1]))


def rotated_copy(sk: Skeleton, seed: int, prefix: str = "mixamorig:") -> Skeleton:
    """``sk`` renamed, with bone j's rest world rotation a random Q_j (offsets expressed in the turned frames)."""
    q = Rotation.random(sk.n_bones, random_state=seed).as_matrix()
    rest_local = np.empty((sk.n_bones, 3, 3))
    offsets = np.empty((sk.n_bones, 3))
    ext = np.empty((sk.n_bones, 3))
    for j, p in enumerate(sk.parents):
        qp = np.eye(3) if p < 0 else q[p]
        rest_local[j] = qp.T @ q[j]
        offsets[j] = qp.T @ sk.offsets[j]
        ext[j] = q[j].T @ sk.extents[j]
    return Skeleton.from_arrays([prefix + n for n in sk.names], sk.parents, offsets, ext,
                                rest_rotations=Rotation.from_matrix(rest_local).as_quat())


def test_renamed_rotated_copy_in_memory_reproduces_positions(walk):
    src = walk.skeleton
    tgt = rotated_copy(src, seed=7)
    assert_allclose(bind_pose(tgt).positions, bind_pose(src).positions, atol=1e-12)
    plan = plan_retarget(src, tgt)
    assert len(plan.mapping.pairs) == src.n_bones and not plan.mapping.unmapped_target
    assert all(p.target == "mixamorig:" + p.source for p in plan.mapping.pairs)
    res = plan.apply(walk)
    got = res.motion.fk().positions
    want = walk.fk().positions
    assert np.abs(got - want).max() <= 1e-9 * height(src)
    assert res.report is not None and res.report.median_angle_deg < 1e-6
    assert res.n_clamped == 0


def test_renamed_rotated_copy_through_glb_reproduces_positions(walk, tmp_path):
    src = walk.skeleton
    glb = tmp_path / "renamed.glb"
    export_glb(glb, rotated_copy(src, seed=11))
    target = load_retarget_target(glb)
    tgt = target.skeleton
    # the file's proportions are the CMU file's up to float32
    H = height(src)
    assert np.abs(bind_pose(tgt).positions - bind_pose(src).positions).max() <= 1e-6 * H
    # the clip on the file's proportions (BVH-style: offsets = rest world differences)
    p0 = bind_pose(tgt).positions
    par = np.asarray(src.parents)
    offs = np.where((par >= 0)[:, None], p0 - p0[np.maximum(par, 0)], p0)
    same = Skeleton.from_arrays(src.names, src.parents, offs, src.extents, euler_orders=src.euler_orders,
                                joint_kinds=src.joint_kinds)
    from animkit.rig.motion import Motion

    clip = Motion(same, walk.rotations, walk.translations, walk.frame_time, walk.name)
    plan = plan_retarget(same, tgt)
    assert [p.target for p in plan.mapping.pairs] == list(tgt.names)
    res = plan.apply(clip)
    got = res.motion.fk().positions
    want = clip.fk().positions
    assert np.abs(got - want).max() <= 1e-9 * H
    # the written glb plays it: joint node world positions (float32 keys) against the source's
    out = tmp_path / "out.glb"
    retarget_file(WALK, glb, out)
    doc = read_gltf(out)
    assert [a.name for a in doc.animations] == ["cmu_02_01"]
    frames = np.arange(0, walk.n_frames, 7)
    world = doc.world_matrices("cmu_02_01", frames * walk.frame_time)[:, target.joint_nodes]
    assert np.abs(world[..., :3, 3] - walk.fk().positions[frames]).max() <= 2e-6 * H


def test_scaled_copy_inches_to_metres_scales_positions_exactly(walk):
    src = walk.skeleton
    s = 0.0254
    tgt = Skeleton.from_arrays(src.names, src.parents, np.asarray(src.offsets) * s, np.asarray(src.extents) * s,
                               euler_orders=src.euler_orders, joint_kinds=src.joint_kinds)
    plan = plan_retarget(src, tgt)
    assert plan.scale == pytest.approx(s, rel=1e-14)
    res = plan.apply(walk)
    got = res.motion.fk().positions
    want = walk.fk().positions * s
    assert np.abs(got - want).max() <= 1e-9 * height(tgt)
    # and with bone frames turned as well (a scaled Mixamo-named copy)
    tgt2 = rotated_copy(tgt, seed=3)
    got2 = plan_retarget(src, tgt2).apply(walk, report=False).motion.fk().positions
    assert np.abs(got2 - want).max() <= 1e-9 * height(tgt)


def test_mapping_of_the_copy_is_by_role_and_name(walk):
    mp = map_bones(walk.skeleton, rotated_copy(walk.skeleton, seed=1))
    assert all(p.confidence >= 0.9 for p in mp.pairs)
    assert mp.unmapped_source == () and mp.unmapped_target == ()
