"""Hypothesis properties: FK backends agree with the scipy reference on random rigs; BVH round trips."""

from __future__ import annotations

import io

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose
from scipy.spatial.transform import Rotation

from animkit.io.bvh import bvh_from_motion, read_bvh, write_bvh
from animkit.rig import Skeleton, chain_transforms, forward_kinematics, numba_available
from animkit.rig.motion import Motion
from rig._rigref import reference_fk

ORDERS = ("XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX")
ALL_ORDERS = (*ORDERS, "XYX", "XZX", "YXY", "YZY", "ZXZ", "ZYZ")
KINDS = ("ball", "hinge", "piston", "fixed", "free")


@st.composite
def rigs(draw, max_j=7, kinds=KINDS, generic=True, orders=ORDERS):
    J = draw(st.integers(1, max_j))
    parents = [-1] + [draw(st.integers(-1, j - 1)) for j in range(1, J)]
    seed = draw(st.integers(0, 2**31 - 1))
    rng = np.random.default_rng(seed)
    kw = {}
    if generic:
        kw = dict(axes=Rotation.random(J, random_state=seed).as_matrix(),
                  rest_rotations=Rotation.random(J, random_state=seed + 1).as_quat(),
                  joint_axis=rng.normal(size=(J, 3)))
    sk = Skeleton.from_arrays([f"j{j}" for j in range(J)], parents, rng.normal(size=(J, 3)),
                              joint_kinds=[draw(st.sampled_from(kinds)) for _ in range(J)],
                              euler_orders=[draw(st.sampled_from(orders)) for _ in range(J)], **kw)
    return sk, rng


@settings(max_examples=30)
@given(rigs(orders=ALL_ORDERS), st.sampled_from([(), (1,), (3,), (2, 2), (20,)]), st.booleans(), st.booleans())
def test_fk_matches_reference(rig, batch, with_t, f32):
    sk, rng = rig
    pose = rng.uniform(-4, 4, (*batch, sk.n_bones, 3))
    tr = rng.normal(size=(*batch, sk.n_bones, 3)) if with_t else None
    ref = reference_fk(sk, pose, tr)
    backends = ["numpy"] + (["numba"] if numba_available() else [])
    for be in backends:
        if f32:
            got = forward_kinematics(sk, pose.astype(np.float32), None if tr is None else tr.astype(np.float32),
                                     backend=be).local_from_bone
            assert got.dtype == np.float32
            assert_allclose(got, ref, atol=1e-4 * (1 + np.abs(ref).max()))
        else:
            fk = forward_kinematics(sk, pose, tr, backend=be)
            assert_allclose(fk.local_from_bone, ref, atol=1e-9)
            assert_allclose(chain_transforms(sk.parents, fk.parent_from_bone), ref, atol=1e-9)


@given(rigs(generic=False))
def test_rigid_bones_keep_their_length(rig):
    sk, rng = rig
    fk = forward_kinematics(sk, rng.uniform(-4, 4, (5, sk.n_bones, 3)))
    # BVH-like rigs (no pistons, no translations): every joint stays at |offset| from its parent
    child = np.flatnonzero((sk.parents >= 0) & np.array([k != "piston" for k in sk.joint_kinds]))
    d = np.linalg.norm(fk.positions[:, child] - fk.positions[:, sk.parents[child]], axis=-1)
    assert_allclose(d, np.broadcast_to(np.linalg.norm(sk.offsets[child], axis=-1), d.shape), atol=1e-9)


@settings(max_examples=30)
@given(rigs(kinds=("ball", "free", "fixed"), generic=False), st.integers(1, 6), st.integers(0, 3))
def test_bvh_round_trip_random(rig, n_frames, n_dropped):
    sk, rng = rig
    # drop some rotation channels (joints with 1 or 2 channels), keep the rest
    mask = np.array(sk.dof_mask)
    for _ in range(n_dropped):
        mask[rng.integers(0, sk.n_bones), rng.integers(0, 3)] = False
    sk = Skeleton.from_arrays(sk.names, sk.parents, sk.offsets, joint_kinds=sk.joint_kinds,
                              euler_orders=sk.euler_orders, dof_mask=mask)
    rot = np.where(mask, rng.uniform(-3, 3, (n_frames, sk.n_bones, 3)), 0.0)
    tr = np.zeros((n_frames, sk.n_bones, 3))
    tr[:, 0] = rng.normal(size=(n_frames, 3)) * 10
    m = Motion.from_arrays(sk, rot, tr, frame_time=1 / 30)
    data = bvh_from_motion(m)
    s1 = io.StringIO()
    write_bvh(s1, data)
    back = read_bvh(io.BytesIO(s1.getvalue().encode()))
    perm = [back.skeleton.index(n) for n in sk.names]  # BVH writes depth-first: match joints by name
    assert_allclose(np.rad2deg(back.motion.rotations[:, perm]), np.rad2deg(rot), atol=1e-6)
    # roots are written with OFFSET 0 (their channels hold offset + translation: every reader agrees)
    full = tr + np.where(np.asarray(sk.parents)[:, None] < 0, sk.offsets, 0.0)
    assert_allclose(back.motion.translations[:, perm], full, atol=1e-6)
    assert back.skeleton.dof_mask[perm].tolist() == mask.tolist()
    assert_allclose(back.motion.fk().local_from_bone[:, perm], m.fk().local_from_bone, atol=1e-5)
    s2 = io.StringIO()
    write_bvh(s2, back)
    assert s1.getvalue() == s2.getvalue()


@given(rigs())
def test_flat_dofs_round_trip(rig):
    sk, rng = rig
    pose = rng.normal(size=(2, sk.n_bones, 3))
    flat = sk.flatten_pose(pose)
    assert flat.shape == (2, sk.n_dofs)
    assert_allclose(sk.unflatten_pose(flat, base=pose), pose)
