"""glTF 2.0 in and out: a strict reader over ``json`` + numpy, a validator-clean ``.glb`` writer, and baking.

* :func:`read_gltf` -- the low-level :class:`GltfDocument` (nodes with TRS, meshes, skins, animations as numpy
  arrays; world matrices by an iterative walk).
* :func:`load_scene` -- what :func:`animkit.load` returns for ``.gltf``/``.glb``: an :class:`animkit.io.Scene`
  with one skeleton per skin, one :class:`SkinnedMesh` per mesh primitive instance, and the animations.
* :func:`save_glb` -- write a document (or a rig + skinned mesh + clips via :func:`build_document`) to ``.glb``.
* :func:`bake` -- world matrices of every node and deformed vertices of every skinned/morphed primitive at given
  times (``animkit bake --matrices`` writes them: :mod:`animkit.io.bake`).
* :func:`document_from_motion` / :func:`motion_from_document` -- a :class:`animkit.rig.Motion` (BVH-style
  skeleton and frames) as a glTF document, and a skin's animation sampled back into a Motion.

Loading costs memory in proportion to the file: nothing is sampled over time until asked (``extras["sampled"]``
samples an animation when it is first looked up).  Calls that sample over a whole animation (:func:`bake`, the
render, the glTF -> BVH conversion) refuse, before allocating, arrays over :data:`MAX_SAMPLE_BYTES` (1 GiB) with
an :class:`~animkit.errors.InvalidInputError` that names the size and how to ask for less.

Conventions: matrices are numpy row-major acting on column vectors (translation in ``[..., :3, 3]``); quaternions
(x, y, z, w); seconds.  Skinning follows the spec: ``v' = sum_j w_j World(joint_j) IBM_j v`` and the skinned mesh
node's own transform is ignored; morph targets apply first (``base + sum_k w_k delta_k``).
"""

from __future__ import annotations

import os
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import InvalidInputError
from ..rig.skeleton import Skeleton
from ._gltf_anim import (
    MAX_SAMPLE_BYTES,
    check_sample_bytes,
    local_from_trs,
    morph,
    pose_bytes,
    sample_limit,
    sample_pose,
    sample_sampler,
    skin_vertices,
    world_from_local,
)
from ._gltf_convert import document_from_motion, motion_from_document
from ._gltf_read import DEFAULT_MAX_DEPTH, GltfWarning, read_document
from ._gltf_rig import JointRest, clips_from_document
from ._gltf_types import (
    GltfAnimation,
    GltfCamera,
    GltfChannel,
    GltfDocument,
    GltfImage,
    GltfLight,
    GltfMaterial,
    GltfMesh,
    GltfNode,
    GltfPointerChannel,
    GltfPrimitive,
    GltfSampler,
    GltfSkin,
    GltfTexture,
)
from .scene import LazyClips, Scene

if TYPE_CHECKING:
    from ..animation import Clip

__all__ = [
    "MAX_SAMPLE_BYTES",
    "GltfAnimation",
    "GltfCamera",
    "GltfChannel",
    "GltfDocument",
    "GltfImage",
    "GltfLight",
    "GltfMaterial",
    "GltfMesh",
    "GltfNode",
    "GltfPointerChannel",
    "GltfPrimitive",
    "GltfSampler",
    "GltfSkin",
    "GltfTexture",
    "GltfWarning",
    "SkinnedMesh",
    "add_animation",
    "bake",
    "bake_bytes",
    "check_sample_bytes",
    "deformed_vertices",
    "document_from_motion",
    "export_glb",
    "export_motion_glb",
    "frame_count",
    "frame_times",
    "load_scene",
    "motion_from_document",
    "posed_document",
    "read_gltf",
    "replace_skin_animation",
    "sample_pose",
    "sample_sampler",
    "save_glb",
    "save_scene",
    "transform_document",
]

Array = NDArray[np.float64]


def read_gltf(
    source: str | os.PathLike[str] | bytes,
    *,
    max_depth: int = DEFAULT_MAX_DEPTH,
    folder: str | os.PathLike[str] | None = None,
) -> GltfDocument:
    """Read and validate a ``.glb`` or ``.gltf`` file.

    Parameters
    ----------
    source : path or bytes
        The file, or its bytes (then external buffers resolve inside ``folder``, if given).
    max_depth : int
        Node hierarchy depth cap (default 1024); deeper files are refused.
    folder : path, optional
        Where relative buffer URIs resolve (default: the file's folder).  URIs may not leave it: ``..``, absolute
        paths, schemes (``file:``, ``http:``), percent-encoded escapes and symlinks pointing out are refused.

    Raises
    ------
    animkit.errors.InputFileError
        With a byte offset (GLB container) or JSON pointer (field) naming what is wrong.

    Warns
    -----
    GltfWarning
        Non-unit or zero quaternions (normalized / identity), skin weights not summing to 1 (renormalized).
    """
    return read_document(source, max_depth=max_depth, folder=folder)


@dataclass(frozen=True)
class SkinnedMesh:
    """One mesh primitive placed by a node, in animkit's terms.

    Attributes
    ----------
    name : str
        ``"<mesh name>"`` or ``"<mesh name>/<primitive>"`` when the mesh has several primitives.
    node, primitive : int
        glTF node index and primitive index.
    positions : (V, 3) float64
        Bind-pose positions (mesh space).
    normals : (V, 3) or None
    triangles : (F, 3) int64 or None
    joints : (V, K) int64 or None
        Indices into the skin's joints (= the skeleton's bones, see ``skeleton_index``); unused slots are 0.
    weights : (V, K) float64 or None
        Per-vertex skin weights, summing to 1.
    inverse_bind_matrices : (J, 4, 4) or None
        ``bind_from_world`` per skin joint (row-major).
    skin : int or None
        glTF skin index; ``Scene.skeletons[skin]`` is its skeleton.
    joint_nodes : (J,) int64 or None
        glTF node of each skin joint.
    morph_positions, morph_normals : (M, V, 3) or None
        Morph target deltas; ``morph_weights`` (M,) the default weights.
    """

    name: str
    node: int
    primitive: int
    positions: Array
    normals: Array | None = None
    triangles: NDArray[np.int64] | None = None
    joints: NDArray[np.int64] | None = None
    weights: Array | None = None
    inverse_bind_matrices: Array | None = None
    skin: int | None = None
    joint_nodes: NDArray[np.int64] | None = None
    morph_positions: Array | None = None
    morph_normals: Array | None = None
    morph_weights: Array | None = None
    extras: dict[str, Any] = field(default_factory=dict)


def _skeleton_from_skin(doc: GltfDocument, skin: GltfSkin, local: Array | None = None, world: Array | None = None
                        ) -> tuple[Skeleton, NDArray[np.int64]]:
    """An :class:`animkit.rig.Skeleton` of a skin's joints, ordered parents first; returns (skeleton, order)
    where ``order[b]`` is the skin joint index of bone b.  Non-joint nodes between joints are folded into the
    child's rest offset and rotation; scale is dropped (kept in the document), lengths are world units
    (:func:`_in_world_units`).

    ``parent_from_node`` of a bone is the product of the rest local matrices from its parent joint down (roots:
    from the scene root), never an inverse, so zero scales are fine: the offset is that product's translation,
    the rotation its polar rotation (:func:`animkit.transforms.polar_rotation`); where a zero scale leaves the
    rotation undetermined, the product of the nodes' own TRS rotations on the path is used instead, with a
    :class:`GltfWarning` naming the joints.
    """
    import warnings

    from ..transforms import matrix_from_quat, polar_rotation, quat_from_matrix
    from ._gltf_anim import ancestor_from_node

    if local is None:
        local = doc.rest_local_matrices()
    # tip joints (animkit's leaf-bone ends) are not bones: they give their parent bone its extent
    from ._gltf_convert import tip_joints

    k_skin = next((i for i, s in enumerate(doc.skins) if s is skin), None)
    tip_of = tip_joints(doc, k_skin) if k_skin is not None else {}
    kept = np.arange(skin.joints.size, dtype=np.int64)
    if tip_of:
        tips = set(tip_of.values())
        kept = np.array([k for k, j in enumerate(skin.joints.tolist()) if j not in tips], dtype=np.int64)
        skin = GltfSkin(skin.name, skin.joints[kept], skin.inverse_bind_matrices[kept], skin.skeleton)
    joint_set = {int(j): k for k, j in enumerate(skin.joints)}
    # keep the skin's joint order when it already lists parents first (the usual case); else depth-first order
    def joint_parent(node: int) -> int:
        p = int(doc.parents[node])
        while p >= 0 and p not in joint_set:
            p = int(doc.parents[p])
        return p

    pos_in_skin = {int(j): k for k, j in enumerate(skin.joints)}
    if all(joint_parent(int(j)) < 0 or pos_in_skin[joint_parent(int(j))] < k for k, j in enumerate(skin.joints)):
        order = np.arange(skin.joints.size, dtype=np.int64)
    else:
        dfs: list[int] = []
        stack = [int(r) for r in np.nonzero(doc.parents < 0)[0]][::-1]
        while stack:
            i = stack.pop()
            dfs.append(i)
            stack.extend(reversed(doc.nodes[i].children))
        rank = np.empty(len(doc.nodes), dtype=np.int64)
        rank[np.array(dfs, dtype=np.int64)] = np.arange(len(doc.nodes))
        order = np.array(sorted(range(skin.joints.size), key=lambda k: rank[skin.joints[k]]), dtype=np.int64)
    bone_of = {int(skin.joints[k]): b for b, k in enumerate(order)}
    parents: list[int] = []
    names: list[str] = []
    above: list[int] = []
    seen: dict[str, int] = {}
    for k in order:
        node = int(skin.joints[k])
        p = joint_parent(node)
        parents.append(bone_of[p] if p >= 0 else -1)
        above.append(p)  # roots carry everything above them (-1: from the scene root)
        name = doc.nodes[node].name
        if name in seen:
            seen[name] += 1
            name = f"{name}.{seen[name]:03d}"
        seen.setdefault(name, 0)
        names.append(name)
    nodes = skin.joints[order]
    parent_from_node = ancestor_from_node(doc, local, nodes, above)
    offsets = parent_from_node[:, :3, 3]
    rot, undetermined = polar_rotation(parent_from_node[:, :3, :3])
    if undetermined.any():
        trs_rot = np.zeros((len(doc.nodes), 4, 4))
        trs_rot[:, :3, :3] = matrix_from_quat(np.array([nd.rotation for nd in doc.nodes]))
        trs_rot[:, 3, 3] = 1.0
        bad = np.flatnonzero(undetermined)
        rot[bad] = ancestor_from_node(doc, trs_rot, nodes[bad], [above[b] for b in bad])[:, :3, :3]
        warnings.warn(f"skin {skin.name!r}: joint(s) "
                      f"{', '.join(repr(doc.nodes[int(nodes[b])].name) for b in bad[:5])}"
                      f"{' ...' if bad.size > 5 else ''} have a zero scale (on them or above them) in the rest pose; "
                      "their rest rotations come from the nodes' rotations, scale ignored", GltfWarning, stacklevel=3)
    extents = None
    if tip_of:
        ext = np.zeros((len(names), 3))
        for b in range(len(names) - 1, -1, -1):  # first child's offset, as Skeleton.from_arrays does
            if parents[b] >= 0:
                ext[parents[b]] = offsets[b]
        for b, node in enumerate(nodes.tolist()):
            if node in tip_of:  # the tip in its bone's frame: the local matrices below the bone, no inverse
                ext[b] = ancestor_from_node(doc, local, [tip_of[node]], [node])[0, :3, 3]
        extents = ext
    skel = Skeleton.from_arrays(names, parents, offsets, extents, rest_rotations=quat_from_matrix(rot))
    bone_nodes = skin.joints[order]
    if world is None:  # rest world matrices, for the lengths in world units (no inverse taken)
        world = world_from_local(doc, local[None])[0]
    tip_world = np.full((len(names), 3), np.nan)
    for b, node in enumerate(bone_nodes.tolist()):
        if node in tip_of:
            tip_world[b] = world[tip_of[node], :3, 3]
    skel = _in_world_units(skel, world[bone_nodes], tip_world)
    return skel, kept[order]  # indices into the file's skin joints (tip joints skipped)


def _in_world_units(skeleton: Skeleton, world: Array, tip_world: Array) -> Skeleton:
    """``skeleton`` with its offsets and extents in world units, from the bones' rest world matrices ``world``
    (J, 4, 4) and the world positions ``tip_world`` (J, 3) of their tip joints (NaN rows: no tip joint).

    A bone whose parent joint's world matrix scales (a Mixamo armature at 0.01 above it, a scaled joint) gets as
    its offset its joint's world position relative to the parent joint's, in the parent's rest world rotation, so
    forward kinematics of the rest pose puts every joint where the file's world matrices do: a scale's only
    effect on a Skeleton is on its lengths.  Roots (whose offset is their world position) and bones under an
    unscaled parent keep the offset as built (the node's own translation: float32-exact).  Extents follow: a
    tip joint's relative world position in the bone's rest world rotation where the bone scales, else the
    first child's (new) offset as :meth:`Skeleton.from_arrays` defaults, or the extent as built.
    """
    from ..rig import bind_pose

    par = np.asarray(skeleton.parents)
    lin = world[:, :3, :3]
    rigid = np.abs(np.swapaxes(lin, -1, -2) @ lin - np.eye(3)).max(axis=(-2, -1)) < 1e-9  # no scale on or above
    redo = (par >= 0) & ~rigid[np.maximum(par, 0)]
    has_tip = np.asarray(~np.isnan(tip_world).any(axis=-1), dtype=bool)
    redo_tip = has_tip & ~rigid
    if not redo.any() and not redo_tip.any():
        return skeleton
    rot = bind_pose(skeleton).local_from_bind[:, :3, :3]  # rest world rotations (offsets play no part)
    pos = world[:, :3, 3]
    off = np.array(skeleton.offsets, dtype=float)
    off[redo] = np.einsum("bji,bj->bi", rot[par[redo]], pos[redo] - pos[par[redo]])  # R_parent^T (p - p_parent)
    ext = np.array(skeleton.extents, dtype=float)
    for b in range(len(par) - 1, -1, -1):  # the first child's offset, as Skeleton.from_arrays defaults
        if par[b] >= 0 and not has_tip[par[b]]:
            ext[par[b]] = off[b]
    ext[redo_tip] = np.einsum("bji,bj->bi", rot[redo_tip], tip_world[redo_tip] - pos[redo_tip])
    return Skeleton.from_arrays(skeleton.names, par, off, ext, rest_rotations=skeleton.rest_rotations)


def _translation_maps(doc: GltfDocument, nodes: NDArray[np.int64], skeleton: Skeleton, world: Array
                      ) -> list[Array | None]:
    """Per bone, where its node hangs below a scale: the (3, 3) map from the node's translation (in its parent
    node's frame and units) to the bone's Motion translation row (in the skeleton's parent frame, world units),
    ``R_parent^T L`` with ``L`` the linear part (scale included) of the parent node's rest world matrix and
    ``R_parent`` the parent bone's rest world rotation (identity for roots); None elsewhere (the reader's
    rotation-only map is exact there)."""
    from ..rig import bind_pose

    par = np.asarray(skeleton.parents)
    up = np.asarray(doc.parents, dtype=np.int64)[nodes]
    lin = np.where((up >= 0)[:, None, None], world[np.maximum(up, 0), :3, :3], np.eye(3))
    scaled = np.abs(np.swapaxes(lin, -1, -2) @ lin - np.eye(3)).max(axis=(-2, -1)) >= 1e-9
    if not scaled.any():
        return [None] * len(nodes)
    rot = bind_pose(skeleton).local_from_bind[:, :3, :3]
    r_par = np.where((par >= 0)[:, None, None], rot[np.maximum(par, 0)], np.eye(3))
    maps = np.swapaxes(r_par, -1, -2) @ lin
    return [maps[b] if scaled[b] else None for b in range(len(nodes))]


def load_scene(
    path: str | os.PathLike[str],
    *,
    max_depth: int = DEFAULT_MAX_DEPTH,
    sample_fps: float | None = 30.0,
) -> Scene:
    """Read a ``.gltf``/``.glb`` file into an :class:`animkit.io.Scene` (what :func:`animkit.load` returns).

    Parameters
    ----------
    path : path
        The file.
    max_depth : int
        Node hierarchy depth cap.
    sample_fps : float or None
        Rate at which ``extras["sampled"]`` samples each animation's node TRS when it is looked up (None: an
        empty mapping).

    Returns
    -------
    Scene
        ``skeletons``: one :class:`animkit.rig.Skeleton` per skin (``extras["skeleton_joint_order"][i][b]`` is
        the skin joint of bone b); ``meshes``: one :class:`SkinnedMesh` per (mesh node, primitive); ``clips``: one
        :class:`animkit.animation.Clip` per glTF animation, channels ``bones/<bone>/rotation`` (the joint rotation
        relative to the rest), ``bones/<bone>/translation`` (the Motion translation row), ``bones/<bone>/scale``
        and ``nodes/<other node>/translation|rotation|scale|weights`` (see :mod:`animkit.io._gltf_rig` and the
        grammar in ``docs/animation.md``); ``extras["document"]``: the :class:`GltfDocument`;
        ``extras["spring_bones"]``: the ``VRMC_springBone`` extension as :class:`animkit.dynamics.SpringBones` on
        ``skeletons[0]`` (None when absent);
        ``extras["animations"]``: the :class:`GltfAnimation` list; ``extras["sampled"]``: a read-only mapping,
        animation name -> dict ``times (T,), translation (T, N, 3), rotation (T, N, 4), scale (T, N, 3),
        weights {node: (T, M)}`` over all nodes at ``sample_fps``, sampled when first looked up (then kept), so
        that loading costs memory in proportion to the file, not to duration x nodes.  A lookup that would
        allocate more than :data:`MAX_SAMPLE_BYTES` raises :class:`~animkit.errors.InvalidInputError`; sample
        chosen times with :func:`sample_pose` instead.
    """
    doc = read_document(path, max_depth=max_depth)
    skeletons: list[Skeleton] = []
    joint_orders: list[NDArray[np.int64]] = []
    rest_local = doc.rest_local_matrices() if doc.skins else None
    rest_world = world_from_local(doc, rest_local[None])[0] if rest_local is not None else None
    joints: dict[int, JointRest] = {}
    for skin in doc.skins:
        skel, order = _skeleton_from_skin(doc, skin, rest_local, rest_world)
        skeletons.append(skel)
        joint_orders.append(order)
        assert rest_world is not None
        maps = _translation_maps(doc, skin.joints[order], skel, rest_world)
        for b, k in enumerate(order.tolist()):  # a joint shared by several skins: the first skin's bone
            joints.setdefault(int(skin.joints[k]), JointRest(skel.names[b], skel.rest_rotations[b], maps[b]))
    meshes: list[SkinnedMesh] = []
    for ni, nd in enumerate(doc.nodes):
        if nd.mesh is None:
            continue
        m = doc.meshes[nd.mesh]
        sk = doc.skins[nd.skin] if nd.skin is not None else None
        for ip, pr in enumerate(m.primitives):
            name = m.name if len(m.primitives) == 1 else f"{m.name}/{ip}"
            mw = nd.weights if nd.weights is not None else m.weights
            meshes.append(SkinnedMesh(
                name, ni, ip, pr.positions, pr.normals, pr.triangles,
                pr.joints if sk is not None else None, pr.weights if sk is not None else None,
                None if sk is None else sk.inverse_bind_matrices, nd.skin,
                None if sk is None else sk.joints, pr.morph_positions, pr.morph_normals, mw,
            ))
    # built on first use (what a caller that reads only meshes or skeletons does not pay for)
    clips: list[Clip] = LazyClips(len(doc.animations), lambda: clips_from_document(doc, joints))
    sampled = _SampledAnimations(doc, sample_fps)
    springs = None
    if skeletons and "VRMC_springBone" in ((doc.json or {}).get("extensions") or {}):
        from ._gltf_vrm import spring_bones_from_document

        skin0, order0 = doc.skins[0], joint_orders[0]
        springs = spring_bones_from_document(
            doc, skeletons[0], {int(skin0.joints[k]): skeletons[0].names[b] for b, k in enumerate(order0)})
    extras = {
        "document": doc,
        "spring_bones": springs,
        "animations": list(doc.animations),
        "sampled": sampled,
        "skeleton_joint_order": joint_orders,
        "node_names": doc.node_names,
    }
    return Scene(skeletons=skeletons, clips=clips, meshes=meshes, source=Path(path), format="gltf", extras=extras)


class _SampledAnimations(Mapping[str, dict[str, Any]]):
    """``Scene.extras["sampled"]``: animation name -> its node TRS at ``fps``, sampled on first lookup, then kept.

    Names repeated in a file resolve to the last animation of that name (as the eager dict of 0.1 did).
    """

    def __init__(self, doc: GltfDocument, fps: float | None) -> None:
        self._doc = doc
        self._fps = fps
        self._index = {a.name: i for i, a in enumerate(doc.animations)} if fps else {}
        self._done: dict[str, dict[str, Any]] = {}

    def __getitem__(self, name: str) -> dict[str, Any]:
        hit = self._done.get(name)
        if hit is not None:
            return hit
        i = self._index[name]  # KeyError for unknown names, as a dict
        assert self._fps is not None
        anim = self._doc.animations[i]
        n = frame_count(anim, self._fps)
        check_sample_bytes(
            pose_bytes(self._doc, n) * 2,  # the TRS arrays and the per-channel samples made on the way
            f'extras["sampled"][{name!r}]: {n:,} frames ({anim.duration:g} s at {self._fps:g} fps) x '
            f"{len(self._doc.nodes)} nodes",
            "sample the times you need with animkit.io.gltf.sample_pose(doc, animation, times), or load with a "
            "lower sample_fps")
        times = frame_times(anim, fps=self._fps)
        tr, rot, sc, w = sample_pose(self._doc, i, times)
        out = {"times": times, "translation": tr, "rotation": rot, "scale": sc, "weights": w}
        self._done[name] = out
        return out

    def __iter__(self) -> Iterator[str]:
        return iter(self._index)

    def __len__(self) -> int:
        return len(self._index)

    def __repr__(self) -> str:
        return f"<sampled on lookup at {self._fps} fps: {', '.join(map(repr, self._index)) or 'nothing'}>"


# ------------------------------------------------------------------------------------------------------ bake


def frame_count(anim: GltfAnimation | None, fps: float = 30.0) -> int:
    """How many times :func:`frame_times` returns, without building them (:func:`animkit.rig.frame_count`)."""
    from ..rig.motion import frame_count as _frame_count

    if not (isinstance(fps, (int, float)) and fps > 0 and np.isfinite(fps)):
        raise InvalidInputError(f"fps must be positive and finite, got {fps}")
    return 1 if anim is None else _frame_count(anim.duration, fps)


def frame_times(anim: GltfAnimation | None, fps: float = 30.0) -> Array:
    """Frame times 0, 1/fps, ... up to and including the animation's last key (just [0] without animation):
    :func:`animkit.rig.frame_times` of the animation's duration."""
    from ..rig.motion import frame_times as _frame_times

    if not (isinstance(fps, (int, float)) and fps > 0 and np.isfinite(fps)):
        raise InvalidInputError(f"fps must be positive and finite, got {fps}")
    if anim is None:
        return np.zeros(1)
    return _frame_times(anim.duration, fps)


def bake_bytes(doc: GltfDocument, n_times: int) -> int:
    """Bytes of what :func:`bake` returns for ``n_times`` times: ``node_world`` (128 per node) and the deformed
    vertices (24 per vertex) of every skinned or morphed primitive, per time."""
    per = 8 + 128 * max(1, len(doc.nodes))
    for nd in doc.nodes:
        if nd.mesh is not None:
            for pr in doc.meshes[nd.mesh].primitives:
                if (nd.skin is not None and pr.joints is not None and pr.weights is not None) or pr.n_targets:
                    per += 24 * pr.positions.shape[0]
    return int(n_times) * per


def deformed_vertices(doc: GltfDocument, animation: int | str | None, times: ArrayLike) -> dict[str, Array]:
    """World-space deformed positions of every skinned or morphed primitive.

    Returns ``{"vertices_n{NODE}_p{PRIM}": (T, V, 3)}``: morph targets first, then skinning with the joints'
    world matrices (the mesh node's own transform ignored, as the spec says); morphed meshes without a skin
    use the mesh node's world transform.  A joint whose world matrix is singular (a zero scale on it or above
    it) collapses the vertices it weighs onto a point, line or plane, as three.js and the spec formula do.
    """
    idx = doc.animation_index(animation)
    t = np.atleast_1d(np.asarray(times, dtype=float))
    tr, rot, sc, weights = sample_pose(doc, idx, t)
    return _deformed(doc, world_from_local(doc, local_from_trs(doc, tr, rot, sc)), weights)


def _deformed(doc: GltfDocument, world: Array, weights: dict[int, Array]) -> dict[str, Array]:
    """:func:`deformed_vertices` from node world matrices (T, N, 4, 4) and morph weights {node: (T, M)}."""
    nt = world.shape[0]
    out: dict[str, Array] = {}
    for ni, nd in enumerate(doc.nodes):
        if nd.mesh is None:
            continue
        for ip, pr in enumerate(doc.meshes[nd.mesh].primitives):
            skinned = nd.skin is not None and pr.joints is not None and pr.weights is not None
            if not skinned and pr.n_targets == 0:
                continue
            if pr.n_targets:
                v = morph(pr.positions, pr.morph_positions, weights[ni])
            else:
                v = pr.positions
            if skinned:
                assert nd.skin is not None and pr.joints is not None and pr.weights is not None
                skin = doc.skins[nd.skin]
                mats = world[:, skin.joints] @ skin.inverse_bind_matrices
                res = skin_vertices(v, pr.joints, pr.weights, mats)
            else:
                vv = np.broadcast_to(v, (nt, *pr.positions.shape))
                w = world[:, ni]
                res = np.einsum("tij,tvj->tvi", w[:, :3, :3], vv) + w[:, None, :3, 3]
            out[f"vertices_n{ni}_p{ip}"] = np.asarray(res, dtype=float)
    return out


def bake(
    source: str | os.PathLike[str] | GltfDocument,
    animation: int | str | None = None,
    times: ArrayLike | None = None,
    fps: float | None = None,
    *,
    max_bytes: int | None = None,
) -> dict[str, np.ndarray]:
    """World matrices of every node and deformed vertices of every skinned or morphed primitive at ``times``.

    Parameters
    ----------
    source : path or GltfDocument
    animation : int or str, optional
        Animation index or name (default the first; the rest pose when the file has none).
    times : array_like (T,), optional
        Seconds; outside the keys the pose clamps to the end keys.
    fps : float, optional
        Sample from 0 to the animation's end at this rate (default 30 when ``times`` is not given).
    max_bytes : int, optional
        Refuse results larger than this (default :data:`MAX_SAMPLE_BYTES`, 1 GiB; see :func:`bake_bytes`),
        before anything is allocated.  The work runs in chunks of times, so memory peaks near the result's size.

    Returns
    -------
    dict
        ``times[T]``, ``node_names[N]`` (glTF node order), ``node_world[T, N, 4, 4]`` (row-major, translation in
        ``[..., :3, 3]``) and ``vertices_n{NODE}_p{PRIM}[T, V, 3]`` per skinned or morphed primitive (world
        space).  ``animkit bake --matrices`` writes them (:func:`animkit.io.bake.bake_file`).
    """
    doc = source if isinstance(source, GltfDocument) else read_document(source)
    idx = doc.animation_index(animation)
    if times is not None and fps is not None:
        raise InvalidInputError("give times or fps, not both")
    anim = None if idx is None else doc.animations[idx]
    rate = 30.0 if fps is None else fps
    if times is not None:
        t = np.atleast_1d(np.asarray(times, dtype=float))
        if t.ndim != 1 or not np.isfinite(t).all():
            raise InvalidInputError(f"times must be a finite 1-D array, got {t!r:.80}")
        n = t.size
    else:
        n = frame_count(anim, rate)
    n_bytes = bake_bytes(doc, n)
    cap = sample_limit(max_bytes)
    what = (f"baking {n:,} times" if times is not None else
            f"baking {n:,} frames ({0.0 if anim is None else anim.duration:g} s at {rate:g} fps)")
    fits = 0.99 * rate * cap / n_bytes if times is None and anim is not None else None
    check_sample_bytes(
        n_bytes, f"{what} x {len(doc.nodes)} nodes (world matrices and deformed vertices)",
        "bake fewer times (a lower --fps" + (f", at most {fits:.3g} fits" if fits else "") + "; or fewer --times)",
        cap)
    if times is None:
        t = frame_times(anim, fps=rate)
    # node TRS and world matrices in chunks of >= 1024 times (sampling has a per-call cost per channel; the TRS,
    # local and world temporaries are ~5x the world matrices), then the deformed vertices in one call (skinning
    # writes its (T, V, 3) result directly, blending in chunks of its own): memory peaks near the result
    n_nodes = max(1, len(doc.nodes))
    world = np.empty((n, len(doc.nodes), 4, 4))
    morph_w: dict[int, Array] = {}
    node_step = max(1024, (16 << 20) // (640 * n_nodes))
    for a in range(0, max(n, 1), node_step):  # once for no times: the keys of the empty arrays
        tt = t[a:a + node_step]
        tr, rot, sc, wts = sample_pose(doc, idx, tt)
        world[a:a + node_step] = world_from_local(doc, local_from_trs(doc, tr, rot, sc))
        for node, w in wts.items():
            if node not in morph_w:
                morph_w[node] = np.empty((n, w.shape[1]))
            morph_w[node][a:a + node_step] = w
    verts = _deformed(doc, world, morph_w)  # skinning makes its (T, V, 3) result directly, in its own chunks
    out: dict[str, np.ndarray] = {
        "times": t,
        "node_names": np.array(doc.node_names, dtype=str),
        "node_world": world,
    }
    out.update(verts)
    return out


def save_glb(path: str | os.PathLike[str], document: GltfDocument, *, generator: str | None = None,
             extensions: dict[str, Any] | None = None) -> None:
    """Write ``document`` to ``path`` as ``.glb`` (atomic: temp file, fsync, rename).

    The output passes the Khronos glTF-Validator with no errors or warnings: skinned mesh nodes are moved to the
    scene root without transform (their vertices do not move: the spec ignores that transform), skin weights are
    written with float32 sums of exactly 1 and unused slots at joint 0 / weight 0, every POSITION and animation
    input accessor has min/max, views are 4-byte aligned.  Materials, textures, images (embedded), samplers,
    cameras, ``KHR_lights_punctual`` lights, ``KHR_animation_pointer`` channels, node names and extras are written
    as the document has them.
    ``extensions``: root-level extension objects by name (declared in ``extensionsUsed``).
    """
    from ._gltf_write import write_glb

    write_glb(path, document, generator=generator, extensions=extensions)


def add_animation(
    source: str | os.PathLike[str],
    out: str | os.PathLike[str],
    animation: GltfAnimation,
) -> dict[str, Any]:
    """Write the glTF file ``source`` to ``out`` as ``.glb`` with ``animation`` appended, everything else kept.

    Unlike :func:`save_glb` (which writes what :class:`GltfDocument` models), this keeps the file's JSON and
    buffers as they are: meshes, skins, materials, textures, images, samplers, cameras, extensions, extras and the
    other animations.  Buffers and images move into the BIN chunk; a skinned mesh node with a parent or a
    transform moves to the scene root (the spec ignores both; the Khronos validator warns).  The output passes
    the validator when the input does (apart from that warning).  Channels of ``animation`` target ``source``'s
    node indices; a taken name gets a ``.001`` suffix.  Returns the JSON written.
    """
    from ._gltf_append import add_animation as _add

    return _add(source, out, animation)


def export_glb(
    path: str | os.PathLike[str],
    skeleton: Any = None,
    meshes: Any = (),
    clips: Any = (),
    *,
    cubic: str = "exact",
    fps: float = 30.0,
    spring_bones: Any = None,
    materials: Any = (),
    cameras: Any = (),
    lights: Any = (),
    name: str | None = None,
    extras: dict[str, Any] | None = None,
) -> GltfDocument:
    """Write a rig, skinned meshes and clips to ``.glb``; returns the document written.

    Parameters
    ----------
    path : path
        Output ``.glb``.
    skeleton : animkit.rig.Skeleton, optional
        One glTF node per bone; bind pose = rest pose.
    meshes : SkinnedMesh or sequence
        Mesh-like objects with ``positions`` (V, 3) and optional ``normals``, ``triangles`` (F, 3),
        ``joints``/``weights`` (V, K) or an :class:`animkit.skinning.SkinWeights`, ``morph_positions`` (M, V, 3).
    clips : Clip or sequence of animkit.animation.Clip
        Channels ``bones/<bone>/translation|rotation|scale`` (full local TRS; Euler (3,) rotations are
        converted to quaternion tracks) and ``nodes/<mesh>/weights``.
    cubic : {"exact", "bake"}
        Piecewise-cubic float channels as exact CUBICSPLINE samplers (value and in/out tangents per key, which
        glTF scales by the key interval) or baked to LINEAR keys at ``fps``.
    fps : float
        Rate of every baked track.
    spring_bones : animkit.dynamics.SpringBones, optional
        Spring chains and colliders on ``skeleton``, written as the ``VRMC_springBone`` 1.0 extension (see
        :mod:`animkit.io._gltf_vrm`).
    materials : sequence of GltfMaterial
        Materials; a mesh picks one with its ``material`` key (index or name).
    cameras, lights : sequence of GltfCamera / GltfLight or (item, world_from_item (4, 4)) pairs
        Placed on root nodes of their names; clip channels ``cameras/<n>/yfov|zoom``,
        ``lights/<n>/intensity|color`` and ``materials/<n>/color|emissive`` are written as
        ``KHR_animation_pointer`` channels (see :func:`animkit.io._gltf_rig.document_from_rig`).
    name : str, optional
        The skin's name (Blender names the armature after it; default ``"armature"``).  Leaf bones get tip joints
        ``<bone>_end`` at their extents, so that bone displays show every segment.
    extras : dict, optional
        The root object's ``extras`` (JSON-serializable application data, e.g. the editor's session record; read
        back as ``GltfDocument.extras``).
    """
    from dataclasses import replace

    from ._gltf_rig import document_from_rig

    if not isinstance(meshes, (list, tuple)):
        meshes = [meshes]
    if not isinstance(clips, (list, tuple)):
        clips = [clips]
    doc = document_from_rig(skeleton, meshes, clips, cubic=cubic, fps=fps, materials=materials, cameras=cameras,
                            lights=lights, name=name)
    if extras is not None:
        doc = replace(doc, extras=dict(extras))
    doc, ext = _spring_extension(doc, skeleton, spring_bones)
    save_glb(path, doc, extensions=ext)
    return doc


def export_motion_glb(path: str | os.PathLike[str], motion: Any, *, spring_bones: Any = None,
                      with_mesh: bool = True, name: str | None = None) -> GltfDocument:
    """Write a :class:`animkit.rig.motion.Motion` (e.g. a spring-bone bake) to ``.glb``; returns the document.

    One node per joint, a rotation track per joint (its full local rotation, one key per frame, LINEAR = slerp),
    translation tracks where the motion has them, optionally a bone mesh; ``spring_bones`` (on the motion's
    skeleton) is written as the ``VRMC_springBone`` extension.
    """
    doc = document_from_motion(motion, with_mesh=with_mesh, name=name)
    doc, ext = _spring_extension(doc, motion.skeleton, spring_bones)
    save_glb(path, doc, extensions=ext)
    return doc


def _spring_extension(doc: GltfDocument, skeleton: Any, spring_bones: Any) -> tuple[GltfDocument, Any]:
    if spring_bones is None:
        return doc, None
    from ._gltf_vrm import add_spring_bones, bone_nodes

    if skeleton is None or not spring_bones.skeleton.same_as(skeleton):
        raise InvalidInputError("spring_bones must be built on the exported skeleton")
    return add_spring_bones(doc, spring_bones, bone_nodes(doc, skeleton))


def posed_document(scene: Scene, pose: ArrayLike, translations: ArrayLike | None = None, *,
                   skin: int = 0) -> GltfDocument:
    """The glTF document of ``scene`` with skin ``skin``'s joints set to ``pose`` (everything else kept).

    The joints' node rotations become ``q_node_rest q_joint`` and their translations ``t_node_rest + M^T row``
    (the exact inverse of how :func:`load_scene` reads a joint's channels), the bind matrices stay, so every viewer
    shows the skinned mesh in the pose; materials, textures, cameras, lights and animations are kept.

    Parameters
    ----------
    scene : Scene
        What :func:`load_scene` returned for a glTF file.
    pose : array_like (J, 3)
        Joint values of ``scene.skeletons[skin]`` (radians), as :func:`animkit.rig.forward_kinematics` takes.
    translations : array_like (J, 3), optional
        Motion translation rows.
    """
    from dataclasses import replace

    from .._shapes import as_float_array
    from ..rig.angles import joint_rotations
    from ..transforms import matrix_from_quat, quat_conjugate, quat_from_matrix, quat_multiply, quat_normalize

    doc = scene.extras.get("document")
    if not isinstance(doc, GltfDocument) or not scene.skeletons:
        raise InvalidInputError("posed_document needs a glTF scene with a skin (from animkit.io.gltf.load_scene)")
    if not 0 <= skin < len(scene.skeletons):
        raise InvalidInputError(f"skin must be in [0, {len(scene.skeletons)}), got {skin}")
    sk = scene.skeletons[skin]
    p = as_float_array("pose", pose, trailing=(sk.n_bones, 3))
    tr = None if translations is None else as_float_array("translations", translations, trailing=(sk.n_bones, 3))
    if p.shape != (sk.n_bones, 3) or (tr is not None and tr.shape != p.shape):
        raise InvalidInputError(f"pose (and translations) must be ({sk.n_bones}, 3), got {p.shape}")
    order = scene.extras["skeleton_joint_order"][skin]
    joint_nodes = doc.skins[skin].joints
    # tip joints (animkit's leaf ends) are not bones: the bones are the skin joints listed by the order
    nodes = list(doc.nodes)
    q_joint = quat_from_matrix(joint_rotations(sk, p))
    for b in range(sk.n_bones):
        nd = nodes[int(joint_nodes[int(order[b])])]
        if nd.matrix is not None:
            raise InvalidInputError(f"joint node {nd.name!r} has a matrix and cannot be posed")
        q_rest = quat_normalize(np.asarray(nd.rotation, dtype=float))
        rot = quat_normalize(quat_multiply(q_rest, q_joint[b]))
        t = np.asarray(nd.translation, dtype=float)
        if tr is not None and np.any(tr[b] != 0):
            m_r = matrix_from_quat(quat_multiply(np.asarray(sk.rest_rotations[b], dtype=float),
                                                 quat_conjugate(q_rest)))
            t = t + m_r.T @ tr[b]
        nodes[int(joint_nodes[int(order[b])])] = replace(nd, rotation=rot, translation=t)
    return replace(doc, nodes=tuple(nodes))


def transform_document(doc: GltfDocument, scale: float = 1.0, rotation: Any = None) -> GltfDocument:
    """``doc`` scaled by ``scale`` and turned by ``rotation`` (3, 3) about the origin, baked into its data:
    node translations and their tracks times ``scale``, the roots' transforms and tracks rotated, mesh positions
    and morph deltas scaled, inverse bind matrices ``D IBM D^-1``; every vertex lands at ``rotation @ (scale v)``
    (see :mod:`animkit.io._gltf_units`)."""
    from ._gltf_units import transform_document as _transform

    return _transform(doc, scale, rotation)


def save_scene(path: str | os.PathLike[str], scene: Scene, **options: Any) -> GltfDocument:
    """Write an :class:`animkit.io.Scene` to ``.glb``: a glTF scene is re-written from its document (node
    graph, meshes, skins, animations kept); any other scene (e.g. BVH) from its skeleton, meshes and clips
    (``options`` go to :func:`export_glb`)."""
    doc = scene.extras.get("document")
    if isinstance(doc, GltfDocument):
        save_glb(path, doc)
        return doc
    motion = scene.motion
    if motion is not None:  # a BVH scene: the sampled motion is exact
        doc = document_from_motion(motion, with_mesh=bool(options.get("with_mesh", True)))
        save_glb(path, doc)
        return doc
    skel = scene.skeletons[0] if scene.skeletons else None
    return export_glb(path, skel, list(scene.meshes), list(scene.clips), **options)


def replace_skin_animation(document: GltfDocument, clip: Any, *, skin: int = 0, animation: int | str | None = None,
                           name: str | None = None) -> GltfDocument:
    """``document`` with one animation's joint rotations and translations of skin ``skin`` taken from ``clip``.

    ``clip`` has ``bones/<joint>/rotation`` (quaternions, x y z w: slerp, step or 4-float Hermite) and
    ``bones/<joint>/translation`` channels named and valued as :func:`animkit.io.gltf` conversion to BVH names
    the skin's joints (full local rotation relative to the parent joint; offset + translation), e.g. a cleaned
    motion's clip or a reduced clip.  The animation's other channels, the other animations, meshes and skins are
    kept; the clip's curves become STEP, LINEAR or CUBICSPLINE samplers that reproduce them.  See
    :func:`animkit.io._gltf_convert.document_with_clip` for the exact rules and errors.
    """
    from ._gltf_convert import document_with_clip

    return document_with_clip(document, clip, skin=skin, animation=animation, name=name)
