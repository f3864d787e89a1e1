"""glTF ``VRMC_springBone`` 1.0: spring chains and colliders read from and written to a document's extension.

Mapping (see :mod:`animkit.dynamics.springbone`):

* ``springs[i].joints`` ``[a, b, ..., z]`` <-> a :class:`~animkit.dynamics.SpringChain` whose rotating bones are
  ``a .. y`` (each joint's parameters are its own) and whose ``tail`` is ``z``: a bone when ``z`` is a skin joint,
  else ``z``'s rest position in ``y``'s frame.  Writing a chain whose tail is the last bone's tip (or a point)
  adds an empty child node ``<bone>_spring_tail`` there (appended: existing node indices stay valid).
* ``colliders[i]`` (node, ``sphere`` {offset, radius} | ``capsule`` {offset, tail, radius}) <->
  :class:`~animkit.dynamics.SpringCollider` (offsets in the node's frame = the bone's frame).
* ``colliderGroups``, ``center``, ``stiffness``, ``gravityPower``, ``gravityDir``, ``dragForce``, ``hitRadius``
  one to one (spec defaults when absent: 1, 0, (0, -1, 0), 0.5, 0).

Reading is strict about structure (indices in range, numbers where numbers belong: an
:class:`~animkit.errors.InputFileError` with the JSON pointer) and lenient about what animkit cannot represent (a
chain on nodes that are not skin joints, a one-joint chain): those are skipped with a
:class:`~animkit.io.gltf.GltfWarning` naming them.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import replace
from typing import Any

import numpy as np

from ..errors import InputFileError, InvalidInputError
from ._gltf_types import GltfDocument, GltfNode

__all__ = ["EXTENSION", "spring_bones_extension", "spring_bones_from_document", "with_spring_tail_nodes"]

EXTENSION = "VRMC_springBone"
_DEFAULTS = {"hitRadius": 0.0, "stiffness": 1.0, "gravityPower": 0.0, "gravityDir": [0.0, -1.0, 0.0],
             "dragForce": 0.5}


# ------------------------------------------------------------------------------------------------ read
def spring_bones_from_document(doc: GltfDocument, skeleton: Any, bone_of_node: dict[int, str]) -> Any:
    """The document's ``VRMC_springBone`` as :class:`animkit.dynamics.SpringBones` over ``skeleton``, or None.

    ``bone_of_node`` maps glTF node indices to the skeleton's bone names (the skin joints).
    """
    from ..dynamics import ColliderGroup, SpringBones, SpringChain, SpringCollider
    from ._gltf_read import GltfWarning

    ext = (doc.json.get("extensions") or {}).get(EXTENSION) if isinstance(doc.json, dict) else None
    if ext is None:
        return None
    path = doc.path
    root = f"/extensions/{EXTENSION}"

    def fail(msg: str, ptr: str) -> InputFileError:
        return InputFileError(f"{EXTENSION}: {msg}", path, pointer=ptr)

    def obj(x: Any, ptr: str) -> dict[str, Any]:
        if not isinstance(x, dict):
            raise fail(f"expected an object, got {type(x).__name__}", ptr)
        return x

    def arr(x: Any, ptr: str) -> list[Any]:
        if not isinstance(x, list):
            raise fail(f"expected an array, got {type(x).__name__}", ptr)
        return x

    def num(x: Any, ptr: str, lo: float = -math.inf, hi: float = math.inf) -> float:
        if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x) or not lo <= x <= hi:
            raise fail(f"expected a number in [{lo:g}, {hi:g}], got {x!r}", ptr)
        return float(x)

    def vec3(x: Any, ptr: str) -> tuple[float, float, float]:
        a = arr(x, ptr)
        if len(a) != 3:
            raise fail(f"expected 3 numbers, got {len(a)}", ptr)
        v = [num(c, f"{ptr}/{i}") for i, c in enumerate(a)]
        return (v[0], v[1], v[2])

    def index(x: Any, n: int, ptr: str, what: str) -> int:
        if isinstance(x, bool) or not isinstance(x, int) or not 0 <= x < n:
            raise fail(f"expected a {what} index in [0, {n}), got {x!r}", ptr)
        return int(x)

    ext = obj(ext, root)
    ver = ext.get("specVersion")
    if ver != "1.0":
        warnings.warn(f"{EXTENSION} specVersion {ver!r}: read as 1.0", GltfWarning, stacklevel=3)
    n_nodes = len(doc.nodes)
    world = doc.world_matrices()
    colliders: list[Any] = []
    col_map: dict[int, int] = {}
    for i, c in enumerate(arr(ext.get("colliders", []), f"{root}/colliders")):
        ptr = f"{root}/colliders/{i}"
        c = obj(c, ptr)
        node = index(c.get("node"), n_nodes, f"{ptr}/node", "node")
        shape = obj(c.get("shape"), f"{ptr}/shape")
        if node not in bone_of_node:
            warnings.warn(f"{EXTENSION}: collider {i} is on node {node} ({doc.nodes[node].name!r}), not a skin "
                          "joint: skipped", GltfWarning, stacklevel=3)
            continue
        if "sphere" in shape:
            s = obj(shape["sphere"], f"{ptr}/shape/sphere")
            col = SpringCollider(bone_of_node[node], num(s.get("radius", 0.0), f"{ptr}/shape/sphere/radius", 0.0),
                                 vec3(s.get("offset", [0.0, 0.0, 0.0]), f"{ptr}/shape/sphere/offset"),
                                 name=str(c.get("name", "")))
        elif "capsule" in shape:
            s = obj(shape["capsule"], f"{ptr}/shape/capsule")
            col = SpringCollider(bone_of_node[node], num(s.get("radius", 0.0), f"{ptr}/shape/capsule/radius", 0.0),
                                 vec3(s.get("offset", [0.0, 0.0, 0.0]), f"{ptr}/shape/capsule/offset"),
                                 vec3(s.get("tail", [0.0, 0.0, 0.0]), f"{ptr}/shape/capsule/tail"))
        else:
            raise fail("shape must have a sphere or a capsule", f"{ptr}/shape")
        col_map[i] = len(colliders)
        colliders.append(col)
    n_cols_file = len(ext.get("colliders", []))
    groups = []
    for g, grp in enumerate(arr(ext.get("colliderGroups", []), f"{root}/colliderGroups")):
        ptr = f"{root}/colliderGroups/{g}"
        grp = obj(grp, ptr)
        members = [index(m, n_cols_file, f"{ptr}/colliders/{k}", "collider")
                   for k, m in enumerate(arr(grp.get("colliders", []), f"{ptr}/colliders"))]
        groups.append(ColliderGroup(tuple(col_map[m] for m in members if m in col_map), str(grp.get("name", ""))))
    chains = []
    for i, sp in enumerate(arr(ext.get("springs", []), f"{root}/springs")):
        ptr = f"{root}/springs/{i}"
        sp = obj(sp, ptr)
        label = str(sp.get("name", f"spring_{i}"))
        joints = arr(sp.get("joints"), f"{ptr}/joints")
        nodes = []
        params: dict[str, list[Any]] = {k: [] for k in _DEFAULTS}
        for k, jt in enumerate(joints):
            jp = f"{ptr}/joints/{k}"
            jt = obj(jt, jp)
            nodes.append(index(jt.get("node"), n_nodes, f"{jp}/node", "node"))
            params["hitRadius"].append(num(jt.get("hitRadius", 0.0), f"{jp}/hitRadius", 0.0))
            params["stiffness"].append(num(jt.get("stiffness", 1.0), f"{jp}/stiffness", 0.0))
            params["gravityPower"].append(num(jt.get("gravityPower", 0.0), f"{jp}/gravityPower", 0.0))
            params["dragForce"].append(num(jt.get("dragForce", 0.5), f"{jp}/dragForce", 0.0, 1.0))
            gd = vec3(jt.get("gravityDir", [0.0, -1.0, 0.0]), f"{jp}/gravityDir")
            params["gravityDir"].append(gd if any(gd) else (0.0, -1.0, 0.0))
        if len(nodes) < 2:
            warnings.warn(f"{EXTENSION}: spring {label!r} has fewer than 2 joints (no tail): skipped", GltfWarning,
                          stacklevel=3)
            continue
        heads = nodes[:-1]
        if any(n not in bone_of_node for n in heads):
            bad = next(n for n in heads if n not in bone_of_node)
            warnings.warn(f"{EXTENSION}: spring {label!r} joint node {bad} ({doc.nodes[bad].name!r}) is not a skin "
                          "joint: skipped", GltfWarning, stacklevel=3)
            continue
        last = nodes[-1]
        tail: Any
        if last in bone_of_node:
            tail = bone_of_node[last]
        else:
            tail = tuple(float(x) for x in np.linalg.solve(world[heads[-1]], world[last])[:3, 3])
        group_idx = tuple(index(g, len(groups), f"{ptr}/colliderGroups/{k}", "collider group")
                          for k, g in enumerate(arr(sp.get("colliderGroups", []), f"{ptr}/colliderGroups")))
        center = None
        if "center" in sp:
            cn = index(sp["center"], n_nodes, f"{ptr}/center", "node")
            center = bone_of_node.get(cn)
            if center is None:
                warnings.warn(f"{EXTENSION}: spring {label!r} center node {cn} is not a skin joint: world space used",
                              GltfWarning, stacklevel=3)
        chains.append(SpringChain(
            tuple(bone_of_node[n] for n in heads), stiffness=params["stiffness"][:-1],
            gravity_power=params["gravityPower"][:-1], gravity_dir=params["gravityDir"][:-1],
            drag_force=params["dragForce"][:-1], hit_radius=params["hitRadius"][:-1], collider_groups=group_idx,
            center=center, tail=tail, name=label))
    if not chains:
        return None
    try:
        return SpringBones(skeleton, chains, colliders, groups)
    except InvalidInputError as err:
        raise InputFileError(f"{EXTENSION}: {err}", path, pointer=root) from err


# ------------------------------------------------------------------------------------------------ write
def with_spring_tail_nodes(doc: GltfDocument, springs: Any, node_of_bone: dict[str, int]
                           ) -> tuple[GltfDocument, dict[int, int]]:
    """``doc`` with an empty child node at each chain's tail point (chains whose tail is not a bone).

    Returns the new document and ``{chain index: tail node}`` for those chains.
    """
    nodes = list(doc.nodes)
    parents = list(doc.parents)
    added: dict[int, int] = {}
    k0 = 0
    for c, ch in enumerate(springs.chains):
        n = len(ch.bones)
        last = k0 + n - 1
        k0 += n
        if isinstance(ch.tail, str):
            continue
        parent = node_of_bone[ch.bones[-1]]
        idx = len(nodes)
        nodes.append(GltfNode(f"{ch.bones[-1]}_spring_tail", parent, (), np.asarray(springs.tail_local[last], float),
                              np.array([0.0, 0.0, 0.0, 1.0]), np.ones(3)))
        parents.append(parent)
        nodes[parent] = replace(nodes[parent], children=(*nodes[parent].children, idx))
        added[c] = idx
    if not added:
        return doc, added
    par = np.array(parents, dtype=np.int64)
    order = np.concatenate([doc.order, np.array(sorted(added.values()), dtype=np.int64)])
    return replace(doc, nodes=tuple(nodes), parents=par, order=order), added


def spring_bones_extension(springs: Any, node_of_bone: dict[str, int], tail_nodes: dict[int, int]
                           ) -> dict[str, Any]:
    """The ``VRMC_springBone`` object of ``springs`` (JSON-ready), given each bone's node and the added tails."""
    out: dict[str, Any] = {"specVersion": "1.0"}
    cols = []
    for c in springs.colliders:
        if c.tail is None:
            shape = {"sphere": {"offset": [float(x) for x in c.offset], "radius": float(c.radius)}}
        else:
            shape = {"capsule": {"offset": [float(x) for x in c.offset], "radius": float(c.radius),
                                 "tail": [float(x) for x in c.tail]}}
        cols.append({"node": int(node_of_bone[c.bone]), "shape": shape})
    if cols:
        out["colliders"] = cols
    groups: list[dict[str, Any]] = []
    for g in springs.collider_groups:
        if g.colliders:  # the schema wants at least one
            groups.append({"name": g.name or f"group_{len(groups)}", "colliders": [int(m) for m in g.colliders]})
    group_remap = {}
    kept = 0
    for i, g in enumerate(springs.collider_groups):
        if g.colliders:
            group_remap[i] = kept
            kept += 1
    if groups:
        out["colliderGroups"] = groups
    sprs = []
    k0 = 0
    for c, ch in enumerate(springs.chains):
        n = len(ch.bones)
        joints = []
        for k in range(n):
            j = k0 + k
            joints.append({"node": int(node_of_bone[ch.bones[k]]), "hitRadius": float(springs.hit_radius[j]),
                           "stiffness": float(springs.stiffness[j]), "gravityPower": float(springs.gravity_power[j]),
                           "gravityDir": [float(x) for x in springs.gravity_dir[j]],
                           "dragForce": float(springs.drag_force[j])})
        tail_node = node_of_bone[ch.tail] if isinstance(ch.tail, str) else tail_nodes[c]
        joints.append({"node": int(tail_node)})
        k0 += n
        spring: dict[str, Any] = {"name": ch.name or f"spring_{c}", "joints": joints}
        grp = [group_remap[g] for g in ch.collider_groups if g in group_remap]
        if grp:
            spring["colliderGroups"] = grp
        if ch.center is not None:
            spring["center"] = int(node_of_bone[ch.center])
        sprs.append(spring)
    out["springs"] = sprs
    return out


def add_spring_bones(doc: GltfDocument, springs: Any, node_of_bone: dict[str, int]
                     ) -> tuple[GltfDocument, dict[str, Any]]:
    """``doc`` with the tail nodes ``springs`` needs, and the ``{"VRMC_springBone": ...}`` extensions object."""
    doc2, tails = with_spring_tail_nodes(doc, springs, node_of_bone)
    return doc2, {EXTENSION: spring_bones_extension(springs, node_of_bone, tails)}


def bone_nodes(doc: GltfDocument, skeleton: Any) -> dict[str, int]:
    """Node of every bone of ``skeleton`` in a document written by animkit (the first skin's joints, in bone
    order, then the leaves' tip joints; by name when there is no skin)."""
    if doc.skins and len(doc.skins[0].joints) >= skeleton.n_bones and all(
            doc.nodes[int(n)].name == b for b, n in zip(skeleton.names, doc.skins[0].joints)):
        return {name: int(n) for name, n in zip(skeleton.names, doc.skins[0].joints)}
    by_name = {nd.name: i for i, nd in enumerate(doc.nodes)}
    missing = [b for b in skeleton.names if b not in by_name]
    if missing:
        raise InvalidInputError(f"the document has no node for bone(s) {missing[:3]}")
    return {b: by_name[b] for b in skeleton.names}
