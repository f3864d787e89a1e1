"""Conversions between BVH motion (:class:`animkit.rig.Motion`) and glTF documents.

* :func:`document_from_motion` -- a BVH skeleton + motion as glTF: one node per joint (translation = OFFSET, plus
  the position channels as a translation track), rotation tracks (LINEAR slerp, one key per frame) of each
  joint's local rotation, and optionally a bone mesh (an octahedron from each joint to its tip, rigidly skinned).
* :func:`motion_from_document` -- a glTF skin's joints as a BVH skeleton and an animation sampled at a frame rate.
  BVH has no rest rotations: each joint's channels hold its full local rotation (rest included, order ZYX), its
  OFFSET is the rest local translation; nodes between joints (and above the root, e.g. a Z-up matrix) are folded
  in; scale is dropped (with a warning when it is not 1).
"""

from __future__ import annotations

import re
import warnings
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import InvalidInputError
from ..transforms import matrix_from_euler, matrix_from_quat, quat_from_matrix, quat_normalize
from ._gltf_read import GltfWarning
from ._gltf_types import (
    GltfAnimation,
    GltfChannel,
    GltfDocument,
    GltfMesh,
    GltfNode,
    GltfPrimitive,
    GltfSampler,
    GltfSkin,
)

__all__ = ["bone_mesh", "document_from_motion", "motion_from_document"]

Array = NDArray[np.float64]


def _rest_world(parents: NDArray[np.int64], local: Array) -> Array:
    world = local.copy()
    for j, p in enumerate(parents):  # parents precede children
        if p >= 0:
            world[j] = world[p] @ local[j]
    return world


def bone_mesh(world_from_bone: Array, extents: Array, width: float = 0.12) -> tuple[Array, NDArray[np.int64],
                                                                                    NDArray[np.int64]]:
    """Octahedral bones in bind (world) space: positions (6B, 3), triangles (8B, 3), bone of each vertex (6B,).

    Bone j runs from its origin to ``extents[j]`` (its frame); the waist sits at 20% of the length, ``width``
    times the length wide.  Bones shorter than 1e-9 get no octahedron.
    """
    pos: list[Array] = []
    tris: list[list[int]] = []
    owner: list[int] = []
    for j in range(extents.shape[0]):
        e = extents[j]
        length = float(np.linalg.norm(e))
        if length < 1e-9:
            continue
        d = e / length
        helper = np.array([1.0, 0, 0]) if abs(d[0]) < 0.9 else np.array([0, 1.0, 0])
        u = np.cross(d, helper)
        u /= np.linalg.norm(u)
        v = np.cross(d, u)
        r = width * length
        w = 0.2 * e
        local = np.array([np.zeros(3), e, w + r * u, w + r * v, w - r * u, w - r * v])
        base = len(owner)
        pos.append((world_from_bone[j, :3, :3] @ local.T).T + world_from_bone[j, :3, 3])
        for k in range(4):
            a, b = 2 + k, 2 + (k + 1) % 4
            tris.append([base, base + b, base + a])
            tris.append([base + 1, base + a, base + b])
        owner += [j] * 6
    if not pos:
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64), np.zeros(0, dtype=np.int64)
    return np.concatenate(pos), np.array(tris, dtype=np.int64), np.array(owner, dtype=np.int64)


def document_from_motion(motion: Any, *, with_mesh: bool = True, name: str | None = None) -> GltfDocument:
    """glTF document of a :class:`animkit.rig.Motion` (skeleton + per-frame Euler rotations and translations).

    Frame k is keyed at ``k * frame_time``; rotations are each joint's full local rotation
    ``R_rest A R(euler) A^T`` as unit quaternions (sign-continuous, LINEAR = slerp between frames, exactly the
    motion's own interpolation); joints whose translations are all zero get no translation track.
    """
    skel = motion.skeleton
    nj = skel.n_bones
    par = np.asarray(skel.parents, dtype=np.int64)
    roots = [j for j in range(nj) if par[j] < 0]
    base = 1 if len(roots) > 1 else 0
    nodes: list[GltfNode] = []
    parents: list[int] = []
    if base:
        nodes.append(GltfNode("Armature", -1, (), np.zeros(3), np.array([0.0, 0, 0, 1]), np.ones(3)))
        parents.append(-1)
    rest_q = quat_normalize(np.asarray(skel.rest_rotations, dtype=float))
    axes = np.asarray(skel.axes, dtype=float)
    for j in range(nj):
        p = int(par[j]) + base if par[j] >= 0 else (0 if base else -1)
        nodes.append(GltfNode(skel.names[j], p, (), np.asarray(skel.offsets[j], dtype=float), rest_q[j],
                              np.ones(3)))
        parents.append(p)
    times = np.arange(motion.n_frames) * float(motion.frame_time)
    rot = np.asarray(motion.rotations, dtype=float)  # (F, J, 3)
    r = np.empty((motion.n_frames, nj, 3, 3))
    for order in set(skel.euler_orders):
        idx = [j for j, o in enumerate(skel.euler_orders) if o == order]
        r[:, idx] = matrix_from_euler(rot[:, idx], order)
    local_r = matrix_from_quat(rest_q)[None] @ axes[None] @ r @ np.swapaxes(axes, -1, -2)[None]
    q = quat_from_matrix(local_r)  # (F, J, 4)
    # sign continuity along time so slerp between neighbouring frames takes the short way
    flips = np.sum(q[1:] * q[:-1], axis=-1) < 0
    sign = np.concatenate([np.ones((1, nj)), np.cumprod(np.where(flips, -1.0, 1.0), axis=0)])
    q = q * sign[..., None]
    samplers: list[GltfSampler] = []
    channels: list[GltfChannel] = []
    interp = "LINEAR" if times.size > 1 else "STEP"
    tr = motion.translations
    for j in range(nj):
        if tr is not None and np.any(tr[:, j] != 0):
            samplers.append(GltfSampler(times, tr[:, j] + skel.offsets[j], interp))
            channels.append(GltfChannel(len(samplers) - 1, j + base, "translation"))
        if skel.joint_kinds[j] != "fixed":
            samplers.append(GltfSampler(times, q[:, j], interp))
            channels.append(GltfChannel(len(samplers) - 1, j + base, "rotation"))
    meshes: tuple[GltfMesh, ...] = ()
    skins: tuple[GltfSkin, ...] = ()
    if with_mesh:
        from ._gltf_anim import trs_matrices

        local = trs_matrices(np.asarray(skel.offsets, dtype=float), rest_q, np.ones((nj, 3)))
        world = _rest_world(par, local)
        ext = np.asarray(skel.extents, dtype=float)
        pos, tris, owner = bone_mesh(world, ext, 0.12)
        if pos.shape[0]:
            joints = np.zeros((owner.size, 4), dtype=np.int64)
            joints[:, 0] = owner
            weights = np.zeros((owner.size, 4))
            weights[:, 0] = 1.0
            meshes = (GltfMesh("bones", (GltfPrimitive(pos, None, tris, joints, weights),)),)
            ibm: Array = np.asarray(np.linalg.inv(world), dtype=np.float64)
            skins = (GltfSkin("skin", np.arange(base, base + nj, dtype=np.int64), ibm,
                              None),)
            nodes.append(GltfNode("bones", -1, (), np.zeros(3), np.array([0.0, 0, 0, 1]), np.ones(3), None, 0, 0))
            parents.append(-1)
    kids: list[list[int]] = [[] for _ in nodes]
    for i, p in enumerate(parents):
        if p >= 0:
            kids[p].append(i)
    nodes = [GltfNode(n.name, n.parent, tuple(kids[i]), n.translation, n.rotation, n.scale, n.matrix, n.mesh,
                      n.skin, n.weights) for i, n in enumerate(nodes)]
    pa = np.array(parents, dtype=np.int64)
    order = [i for i, p in enumerate(parents) if p < 0]
    head = 0
    while head < len(order):
        order.extend(kids[order[head]])
        head += 1
    anim = GltfAnimation(name or motion.name or "motion", tuple(channels), tuple(samplers))
    return GltfDocument(tuple(nodes), meshes, skins, (anim,), (tuple(i for i in range(len(nodes)) if pa[i] < 0),),
                        0, np.array(order, dtype=np.int64), pa)


def motion_from_document(doc: GltfDocument, *, skin: int = 0, animation: int | str | None = None,
                         fps: float = 30.0) -> Any:
    """A :class:`animkit.rig.Motion` of skin ``skin``'s joints, animation ``animation`` sampled at ``fps``.

    Raises
    ------
    InvalidInputError
        The document has no skin (BVH needs a skeleton).
    """
    from ..rig import Skeleton, joint_angles_from_local
    from ..rig.motion import Motion
    from ._gltf_anim import local_matrices, world_from_local

    if not doc.skins:
        raise InvalidInputError(f"{doc.path or 'document'} has no skin, so no skeleton to write as BVH")
    if not 0 <= skin < len(doc.skins):
        raise InvalidInputError(f"skin must be in [0, {len(doc.skins)}), got {skin}")
    if not (isinstance(fps, (int, float)) and fps > 0 and np.isfinite(fps)):
        raise InvalidInputError(f"fps must be positive and finite, got {fps}")
    sk = doc.skins[skin]
    ai = doc.animation_index(animation)
    if ai is None:
        times = np.zeros(1)
    else:
        from ..rig.motion import frame_times

        end = doc.animations[ai].duration
        n_frames = int(np.ceil(end * fps - 1e-9)) + 1
        # world and local matrices of every node per frame, a few copies: refuse before allocating
        n_bytes = n_frames * max(1, len(doc.nodes)) * 128 * 4
        if n_frames > 10_000_000 or n_bytes > (4 << 30):
            raise InvalidInputError(
                f"{n_frames} frames at fps={fps:g} x {len(doc.nodes)} nodes would need {n_bytes / 2**30:.1f} GiB; "
                "use a lower fps")
        # the one sampling rule: every 1/fps and the end key (the BVH labels frame k at k / fps)
        times = frame_times(end, fps)
    world_t = world_from_local(doc, local_matrices(doc, ai, times))  # (T, N, 4, 4)
    world_r = world_from_local(doc, doc.rest_local_matrices()[None])[0]
    # depth-first preorder (BVH writes each joint's subtree contiguously)
    dfs: list[int] = []
    stack = [int(r) for r in np.nonzero(doc.parents < 0)[0]][::-1]
    while stack:
        i = stack.pop()
        dfs.append(i)
        stack.extend(reversed(doc.nodes[i].children))
    rank = np.empty(len(doc.nodes), dtype=np.int64)
    rank[np.array(dfs, dtype=np.int64)] = np.arange(len(doc.nodes))
    order = sorted(range(sk.joints.size), key=lambda k: rank[sk.joints[k]])
    bone_of = {int(sk.joints[k]): b for b, k in enumerate(order)}
    names, parents = [], []
    seen: set[str] = set()
    joint_nodes = [int(sk.joints[k]) for k in order]
    parent_nodes = []
    for node in joint_nodes:
        p = int(doc.parents[node])
        while p >= 0 and p not in bone_of:
            p = int(doc.parents[p])
        parents.append(bone_of[p] if p >= 0 else -1)
        parent_nodes.append(p)
        nm = re.sub(r"\s", "_", doc.nodes[node].name) or f"joint{node}"
        base_nm, k = nm, 1
        while nm in seen:
            nm = f"{base_nm}.{k}"
            k += 1
        seen.add(nm)
        names.append(nm)

    def locals_of(world: Array) -> Array:
        out = np.empty((*world.shape[:-3], len(joint_nodes), 4, 4))
        for b, (node, p) in enumerate(zip(joint_nodes, parent_nodes)):
            out[..., b, :, :] = world[..., node, :, :] if p < 0 else np.linalg.solve(world[..., p, :, :],
                                                                                    world[..., node, :, :])
        return out

    rest_local = locals_of(world_r)
    anim_local = locals_of(world_t)
    sc = np.linalg.norm(anim_local[..., :3, :3], axis=-2)
    if np.abs(sc - 1).max(initial=0) > 1e-4:
        warnings.warn("BVH has no scale: joint scales other than 1 were dropped", GltfWarning, stacklevel=2)
    rmat = anim_local[..., :3, :3] / np.where(sc > 0, sc, 1.0)[..., None, :]
    offsets = rest_local[:, :3, 3]
    skel = Skeleton.from_arrays(names, parents, offsets)
    ang = joint_angles_from_local(skel, rmat)  # (T, J, 3): ZYX, continuous over the frames
    trans = anim_local[..., :3, 3] - offsets
    # float noise of re-derived locals is not motion: joints that barely move get no position channels
    scale_len = max(float(np.abs(offsets).max(initial=0.0)), 1e-9)
    still = np.abs(trans).max(axis=0).max(axis=-1) <= 1e-6 * scale_len
    trans[:, still] = 0.0
    name = doc.animations[ai].name if ai is not None else "rest"
    return Motion.from_arrays(skel, ang, trans if np.abs(trans).max(initial=0) > 1e-12 else None, 1.0 / fps,
                              name)
