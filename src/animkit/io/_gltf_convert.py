"""Conversions between BVH motion (:class:`animkit.rig.Motion`) and glTF documents.

* :func:`document_from_motion` -- a BVH skeleton + motion as glTF, through the binding and the rig writer: one
  node per joint (translation = OFFSET, plus the position channels as a translation track), joint rotations as FK
  poses them (LINEAR slerp, one key per frame), a tip joint per End Site, and optionally a bone mesh (an
  octahedron from each joint to its tip, rigidly skinned).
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
from ._gltf_read import GltfWarning
from ._gltf_types import GltfAnimation, GltfChannel, GltfDocument, GltfPointerChannel, GltfSampler

__all__ = ["bone_mesh", "document_from_motion", "document_with_clip", "motion_from_document", "skin_joint_table",
           "tip_joints"]

Array = NDArray[np.float64]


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
    """glTF document of a :class:`animkit.rig.Motion` (skeleton + per-frame joint values and translations).

    The motion goes through the binding (:func:`animkit.animation.clip_from_motion`, ``rotation="quat"``) and the
    rig writer (:func:`animkit.io._gltf_rig.document_from_rig`): frame k is keyed at ``k * frame_time``; ball /
    free joints get their joint-rotation quaternions (LINEAR = slerp between frames, the motion's own
    interpolation), hinges their angle and pistons their slide as FK poses them (any axis, any Euler order), and
    joints whose translations move a translation track.  Leaves get a tip joint at their extent (BVH End Sites),
    and the skin is named ``name`` (default the motion's name).
    """
    from ..animation.binding import clip_from_motion
    from ..rig.fk import forward_kinematics
    from ._gltf_rig import document_from_rig

    skel = motion.skeleton
    label = name or motion.name or "motion"
    clip = clip_from_motion(motion, rotation="quat", kind="linear", name=label) if motion.n_frames else None
    meshes = []
    if with_mesh:
        world = np.asarray(forward_kinematics(skel, skel.zero_pose()).local_from_bone, dtype=float)
        pos, tris, owner = bone_mesh(world, np.asarray(skel.extents, dtype=float), 0.12)
        if pos.shape[0]:
            joints = np.zeros((owner.size, 4), dtype=np.int64)
            joints[:, 0] = owner
            weights = np.zeros((owner.size, 4))
            weights[:, 0] = 1.0
            meshes.append({"name": "bones", "positions": pos, "triangles": tris, "joints": joints,
                           "weights": weights})
    fps = 1.0 / float(motion.frame_time) if motion.frame_time > 0 else 30.0
    return document_from_rig(skel, meshes, [clip] if clip is not None else [], fps=fps, name=label)


def tip_joints(doc: GltfDocument, skin: int = 0) -> dict[int, int]:
    """animkit's leaf-bone tip joints of skin ``skin``: ``{bone node: tip node}``.

    A tip joint is a skin joint node without children, marked ``extras.animkit_tip`` and hanging directly below
    another joint of the skin (what :func:`animkit.io._gltf_rig.document_from_rig` writes at each leaf bone's
    extent).  It is not a bone: readers fold it into its bone's extent.
    """
    joints = {int(j) for j in doc.skins[skin].joints}
    out: dict[int, int] = {}
    for j in doc.skins[skin].joints.tolist():
        nd = doc.nodes[j]
        p = int(doc.parents[j])
        if isinstance(nd.extras, dict) and nd.extras.get("animkit_tip") is True and not nd.children and p in joints:
            out.setdefault(p, int(j))
    return out


def skin_joint_table(doc: GltfDocument, skin: int = 0) -> tuple[list[str], list[int], list[int], list[int]]:
    """The BVH-style joints of skin ``skin`` (as :func:`motion_from_document` builds them): joint names
    (whitespace -> ``_``, made unique), parent joint indices (-1 for roots), the joint nodes, and for each
    joint the node of its parent joint (-1 for roots), joints in depth-first order of the node tree.  Tip joints
    (:func:`tip_joints`) are left out: they are their bones' extents."""
    tips = set(tip_joints(doc, skin).values())
    sk0 = doc.skins[skin]
    sk = sk0 if not tips else type(sk0)(sk0.name, np.array([j for j in sk0.joints.tolist() if j not in tips],
                                                           dtype=np.int64), sk0.inverse_bind_matrices, sk0.skeleton)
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
    return names, parents, joint_nodes, parent_nodes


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
    ai = doc.animation_index(animation)
    if ai is None:
        times = np.zeros(1)
    else:
        from ..rig.motion import frame_times

        # the one sampling rule: every 1/fps and the end key (the BVH labels frame k at k / fps)
        times = frame_times(doc.animations[ai].duration, fps)
        n_frames = times.size
        # world and local matrices of every node per frame, a few copies: refuse before allocating
        n_bytes = n_frames * max(1, len(doc.nodes)) * 128 * 4
        if n_bytes > (4 << 30):
            raise InvalidInputError(
                f"{n_frames} frames at fps={fps:g} x {len(doc.nodes)} nodes would need {n_bytes / 2**30:.1f} GiB; "
                "use a lower fps")
    world_t = world_from_local(doc, local_matrices(doc, ai, times))  # (T, N, 4, 4)
    world_r = world_from_local(doc, doc.rest_local_matrices()[None])[0]
    names, parents, joint_nodes, parent_nodes = skin_joint_table(doc, skin)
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
    extents = None
    tips = tip_joints(doc, skin)
    if tips:  # animkit's tip joints: the leaves' extents (BVH End Sites), not joints
        extents = np.zeros_like(offsets)
        for b in range(len(names) - 1, -1, -1):  # first child's offset, as Skeleton.from_arrays does
            if parents[b] >= 0:
                extents[parents[b]] = offsets[b]
        for b, node in enumerate(joint_nodes):
            if node in tips:
                extents[b] = np.linalg.solve(world_r[node], world_r[tips[node]])[:3, 3]
    skel = Skeleton.from_arrays(names, parents, offsets, extents)
    ang = joint_angles_from_local(skel, rmat)  # (T, J, 3): ZYX, continuous over the frames
    trans = anim_local[..., :3, 3] - offsets
    # float noise of re-derived locals is not motion: joints that barely move get no position channels
    scale_len = max(float(np.abs(offsets).max(initial=0.0)), 1e-9)
    still = np.abs(trans).max(axis=0).max(axis=-1) <= 1e-6 * scale_len
    trans[:, still] = 0.0
    name = doc.animations[ai].name if ai is not None else "rest"
    return Motion.from_arrays(skel, ang, trans if np.abs(trans).max(initial=0) > 1e-12 else None, 1.0 / fps,
                              name)


def document_with_clip(doc: GltfDocument, clip: Any, *, skin: int = 0, animation: int | str | None = None,
                       name: str | None = None) -> GltfDocument:
    """``doc`` with the skin's joint rotations and translations in one animation taken from ``clip``.

    ``clip`` holds ``bones/<joint>/rotation`` (x y z w quaternions: slerp, step, or 4-float Hermite) and
    ``bones/<joint>/translation`` channels in the terms of :func:`motion_from_document` (joint names, full local
    rotation relative to the parent *joint*, translation = the Motion's translation row, added to the offset), e.g. a cleaned motion or a reduced
    clip.  Animation ``animation`` (default the first; a new one when the document has none) loses its
    rotation / translation channels on the skin's joints and gets the clip's instead, as STEP, LINEAR or
    CUBICSPLINE samplers that reproduce the clip's curves; its other channels (scale, morph weights, other nodes),
    the other animations, meshes and skins are kept.

    A joint whose node hangs below non-joint nodes gets the clip's values expressed in its own parent's frame,
    which needs those in-between nodes unanimated and unscaled.

    Raises
    ------
    InvalidInputError
        No such skin or animation, a channel naming no joint, or animated / scaled nodes between joints.
    """
    from dataclasses import replace as dc_replace

    from ..animation import Channel
    from ..animation.paths import parse_path
    from ..transforms import quat_multiply
    from ._gltf_anim import world_from_local
    from ._gltf_rig import _sampler_for

    if not 0 <= skin < len(doc.skins):
        raise InvalidInputError(f"skin must be in [0, {len(doc.skins)}), got {skin}")
    names, _, joint_nodes, parent_nodes = skin_joint_table(doc, skin)
    ai = doc.animation_index(animation)
    old = doc.animations[ai] if ai is not None else GltfAnimation(name or clip.name, (), ())
    animated = {c.node for c in old.channels if c.path in ("translation", "rotation", "scale")}
    rest_world = world_from_local(doc, doc.rest_local_matrices()[None])[0]
    joints = {nm: (node, pn) for nm, node, pn in zip(names, joint_nodes, parent_nodes)}
    samplers: list[GltfSampler] = []
    channels: list[GltfChannel] = []
    replaced: set[tuple[int, str]] = set()
    for ch in clip.channels:
        cp = parse_path(ch.path, strict=False)
        if cp is None or cp.family != "bones" or cp.prop not in ("rotation", "translation"):
            raise InvalidInputError(f"channel {ch.path!r} is not bones/<joint>/rotation or .../translation")
        parts = (cp.family, cp.name, cp.prop)
        if parts[1] not in joints:
            raise InvalidInputError(f"channel {ch.path!r} names no joint of skin {skin}")
        node, pnode = joints[parts[1]]
        # nodes between the parent joint (or the scene root) and this joint's own parent
        between = []
        p = int(doc.parents[node])
        while p >= 0 and p != pnode:
            between.append(p)
            p = int(doc.parents[p])
        if any(b in animated for b in between):
            raise InvalidInputError(f"joint {parts[1]!r} hangs below animated non-joint nodes; its clip values "
                                    "cannot be written back into the document (write a .bvh instead)")
        parent_world = rest_world[doc.parents[node]] if doc.parents[node] >= 0 else np.eye(4)
        joint_world = rest_world[pnode] if pnode >= 0 else np.eye(4)
        corr = np.linalg.solve(parent_world, joint_world)  # node local = corr @ joint local
        sc = np.linalg.norm(corr[:3, :3], axis=0)
        if np.abs(sc - 1).max() > 1e-6:
            raise InvalidInputError(f"joint {parts[1]!r} hangs below scaled non-joint nodes; its clip values "
                                    "cannot be written back into the document (write a .bvh instead)")
        if parts[2] == "translation":  # the grammar's translation row is added to the joint's rest offset
            offset = np.linalg.solve(joint_world, rest_world[node])[:3, 3]
            ch = Channel(ch.path, ch.times, np.asarray(ch.values, dtype=float) + offset, ch.kind,
                         value_type=ch.value_type, extrapolate=ch.extrapolate,
                         **{k: v for k, v in ch.options.items() if k in ("tangents", "in_tangents")})
        if not np.allclose(corr, np.eye(4), atol=1e-12):
            ch = _transform_channel(Channel, quat_multiply, ch, corr)
        samplers.append(_sampler_for(ch, "exact", 30.0))
        channels.append(GltfChannel(len(samplers) - 1, node, parts[2]))
        replaced.add((node, parts[2]))
    joint_set = set(joint_nodes)
    for c in old.channels:  # keep what the clip does not replace
        if c.node in joint_set and c.path in ("rotation", "translation"):
            continue
        samplers.append(old.samplers[c.sampler])
        channels.append(GltfChannel(len(samplers) - 1, c.node, c.path))
    pointers = []
    for pc in old.pointer_channels:  # material / light / camera tracks stay too
        samplers.append(old.samplers[pc.sampler])
        pointers.append(GltfPointerChannel(len(samplers) - 1, pc.pointer))
    new = GltfAnimation(name or old.name, tuple(channels), tuple(samplers), tuple(pointers))
    anims = list(doc.animations)
    if ai is None:
        anims.append(new)
    else:
        anims[ai] = new
    return dc_replace(doc, animations=tuple(anims))


def _transform_channel(Channel: Any, quat_multiply: Any, ch: Any, corr: Array) -> Any:
    """A bones/... channel re-expressed in a node's parent frame: ``node local = corr @ joint local``."""
    from ..transforms import quat_from_matrix

    rot = corr[:3, :3]
    if ch.path.endswith("/rotation"):
        qc = quat_from_matrix(rot)
        vals = quat_multiply(qc, np.asarray(ch.values, dtype=float))
        opts = {k: quat_multiply(qc, np.asarray(v, dtype=float)) for k, v in ch.options.items()
                if k in ("tangents", "in_tangents")}  # Hermite tangents: linear in the components
        return Channel(ch.path, ch.times, vals, ch.kind, value_type=ch.value_type, extrapolate=ch.extrapolate,
                       **opts)
    vals = np.asarray(ch.values, dtype=float) @ rot.T + corr[:3, 3]
    opts = {k: np.asarray(v, dtype=float) @ rot.T for k, v in ch.options.items() if k in ("tangents", "in_tangents")}
    return Channel(ch.path, ch.times, vals, ch.kind, value_type=ch.value_type, extrapolate=ch.extrapolate, **opts)
