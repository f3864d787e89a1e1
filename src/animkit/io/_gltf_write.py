"""glTF 2.0 ``.glb`` writer whose output passes the Khronos glTF-Validator with no errors and no warnings.

Rules it follows (each one a validator check or a spec MUST):

* one buffer in the BIN chunk; every buffer view starts on a 4-byte boundary and is tightly packed (no
  ``byteStride``), vertex data views carry ``target`` 34962, index views 34963;
* ``min``/``max`` on every POSITION accessor (also morph target deltas) and every animation input, computed from
  the float32 data actually written;
* skin weights are written so that their float32 sum is exactly 1 (the largest weight absorbs the rounding), unused
  slots have joint 0 and weight 0, a joint never repeats within a vertex, JOINTS_n/WEIGHTS_n come in sets of 4;
* a skinned mesh node sits at the scene root with no transform (the spec ignores it anyway); joints share a common
  root; normals are unit; rotations are unit; key times stay strictly increasing after the cast to float32.
"""

from __future__ import annotations

import json
import os
import struct
import warnings
from dataclasses import replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._fileio import atomic_write
from .._version import __version__
from ..errors import InvalidInputError
from ._gltf_read import GltfWarning
from ._gltf_types import GltfAnimation, GltfChannel, GltfDocument, GltfNode, GltfSampler

__all__ = ["exact_weights", "prepare_for_export", "to_glb_bytes", "write_glb"]

ARRAY_BUFFER = 34962
ELEMENT_ARRAY_BUFFER = 34963


def exact_weights(joints: NDArray[Any], weights: NDArray[Any]) -> tuple[NDArray[np.integer[Any]], NDArray[np.float32]]:
    """Joints (V, K') and float32 weights (V, K') with K' a multiple of 4, ready to write.

    Negative weights are clipped, repeated joints merged, weights renormalized; every float32 row sums to exactly
    1.0 (summed left to right in float32 and in float64); unused slots hold joint 0 and weight 0.  A vertex with
    no weight at all is bound to joint 0 (with a :class:`GltfWarning`).
    """
    j = np.asarray(joints, dtype=np.int64).copy()
    w = np.clip(np.asarray(weights, dtype=np.float64), 0.0, None)
    nv, k = w.shape
    # merge repeated joints within a vertex into the first slot that has it
    for a in range(k):
        for b in range(a + 1, k):
            same = (j[:, a] == j[:, b]) & (w[:, b] > 0)
            w[same, a] += w[same, b]
            w[same, b] = 0.0
    total = w.sum(axis=1)
    empty = total <= 0
    if empty.any():
        warnings.warn(f"{int(empty.sum())} vertices have no skin weight; bound to joint 0 for export",
                      GltfWarning, stacklevel=3)
        w[empty] = 0.0
        w[empty, 0] = 1.0
        j[empty, 0] = 0
        total = w.sum(axis=1)
    w /= total[:, None]
    # most influential first, zero slots last (joint 0)
    order = np.argsort(-w, axis=1, kind="stable")
    w = np.take_along_axis(w, order, axis=1)
    j = np.take_along_axis(j, order, axis=1)
    kp = -(-k // 4) * 4
    w32 = np.zeros((nv, kp), dtype=np.float32)
    jo = np.zeros((nv, kp), dtype=np.int64)
    w32[:, :k] = w.astype(np.float32)
    jo[:, :k] = j
    # a weight that rounds to 0 in float32 becomes an unused slot
    jo[w32 == 0] = 0
    # the last used slot (the smallest weight) absorbs the rounding: with P the left-to-right float32 sum of the
    # others (P >= 1/2 since they are the larger ones), 1 - P is exact in float32 (Sterbenz), so P + (1 - P)
    # sums to exactly 1 the way the validator adds them
    for _ in range(k):
        nnz = (w32 > 0).sum(axis=1)
        last = np.maximum(nnz - 1, 0)
        part = np.zeros(nv, dtype=np.float32)
        for c in range(kp):
            part = np.where(c < last, (part + w32[:, c]).astype(np.float32), part)
        c_last = (1.0 - part.astype(np.float64)).astype(np.float32)
        rows = np.arange(nv)
        neg = c_last <= 0  # the others already reach 1: drop the tiny last weight and try again
        w32[rows, last] = np.where(neg, 0.0, c_last)
        jo[rows[neg], last[neg]] = 0
        if not neg.any():
            break
    top = int(jo.max(initial=0))
    if top > 65535:
        raise InvalidInputError(f"joint index {top} does not fit glTF's JOINTS_n (unsigned short, at most 65535)")
    dt = np.uint8 if top < 256 else np.uint16
    return jo.astype(dt), w32


def prepare_for_export(doc: GltfDocument) -> GltfDocument:
    """A copy of ``doc`` where every skinned mesh node is a scene root without transform.

    A skinned mesh node that has a parent or a transform gives its mesh and skin to a new root node of the same
    name (appended, so existing node indices stay valid); the old node keeps its transform and children.
    """
    nodes = list(doc.nodes)
    parents = list(doc.parents)
    new_roots = []
    moved: dict[int, int] = {}
    for i, nd in enumerate(doc.nodes):
        if nd.skin is None:
            continue
        has_tf = (nd.matrix is not None and not np.allclose(nd.matrix, np.eye(4), atol=0)) or (
            nd.matrix is None and (np.any(nd.translation != 0) or np.any(nd.rotation != (0, 0, 0, 1))
                                   or np.any(nd.scale != 1)))
        if nd.parent < 0 and not has_tf:
            continue
        k = len(nodes)
        nodes[i] = replace(nd, mesh=None, skin=None, weights=None)
        z = np.zeros(3)
        nodes.append(GltfNode(nd.name, -1, (), z, np.array([0.0, 0, 0, 1]), np.ones(3), None, nd.mesh, nd.skin,
                              nd.weights))
        parents.append(-1)
        new_roots.append(k)
        moved[i] = k  # morph weight channels follow the mesh to its new node
    if not new_roots:
        return doc
    anims = []
    for a in doc.animations:
        chans = tuple(GltfChannel(c.sampler, moved.get(c.node, c.node) if c.path == "weights" else c.node, c.path)
                      for c in a.channels)
        anims.append(replace(a, channels=chans))
    scenes = tuple(tuple(s) + tuple(new_roots) for s in doc.scenes) or (tuple(
        [i for i, p in enumerate(parents) if p < 0]),)
    par = np.array(parents, dtype=np.int64)
    order = np.concatenate([doc.order, np.array(new_roots, dtype=np.int64)])
    return replace(doc, nodes=tuple(nodes), animations=tuple(anims), scenes=scenes,
                   scene=0 if doc.scene is None else doc.scene, parents=par, order=order)


class _Builder:
    def __init__(self) -> None:
        self.blob = bytearray()
        self.views: list[dict[str, Any]] = []
        self.accessors: list[dict[str, Any]] = []

    def view(self, data: bytes, target: int | None = None) -> int:
        self.blob += b"\0" * (-len(self.blob) % 4)
        v: dict[str, Any] = {"buffer": 0, "byteOffset": len(self.blob), "byteLength": len(data)}
        if target is not None:
            v["target"] = target
        self.blob += data
        self.views.append(v)
        return len(self.views) - 1

    def accessor(self, arr: NDArray[Any], atype: str, target: int | None = None, minmax: bool = False,
                 normalized: bool = False) -> int:
        ctype = {np.dtype(np.float32): 5126, np.dtype(np.uint8): 5121, np.dtype(np.uint16): 5123,
                 np.dtype(np.uint32): 5125}[arr.dtype]
        a = np.ascontiguousarray(arr)
        count = a.shape[0]
        if atype.startswith("MAT"):
            # row-major numpy matrices -> column-major glTF
            a = np.ascontiguousarray(np.swapaxes(a, -1, -2))
        data = a.astype(a.dtype.newbyteorder("<"), copy=False).tobytes()
        acc: dict[str, Any] = {"bufferView": self.view(data, target), "componentType": ctype, "count": count,
                               "type": atype}
        if normalized:
            acc["normalized"] = True
        if minmax:
            flat = a.reshape(count, -1)
            lo, hi = flat.min(axis=0), flat.max(axis=0)
            conv = float if ctype == 5126 else int
            acc["min"] = [conv(x) for x in lo]
            acc["max"] = [conv(x) for x in hi]
        self.accessors.append(acc)
        return len(self.accessors) - 1


def _unit(v: NDArray[Any]) -> NDArray[np.float64]:
    v = np.asarray(v, dtype=np.float64)
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.where(n > 1e-12, v / np.where(n > 1e-12, n, 1.0), 0.0)


def _unit32(v: NDArray[Any], fallback: tuple[float, ...]) -> NDArray[np.float32]:
    u = _unit(v)
    bad = np.linalg.norm(u, axis=-1) == 0
    u[bad] = fallback
    return u.astype(np.float32)


def _times32(t: NDArray[Any], where: str) -> NDArray[np.float32]:
    t32 = np.asarray(t, dtype=np.float64).astype(np.float32)
    if t32.size > 1 and (np.diff(t32) <= 0).any():
        raise InvalidInputError(f"{where}: key times collide after rounding to float32; space keys further apart")
    if t32.size and t32[0] < 0:
        raise InvalidInputError(f"{where}: key times must be >= 0, got {t32[0]}")
    return t32


def to_glb_bytes(doc: GltfDocument, *, generator: str | None = None,
                 extensions: dict[str, Any] | None = None) -> bytes:
    """Serialize ``doc`` (after :func:`prepare_for_export`) to GLB bytes.

    ``extensions``: root-level extension objects by name (e.g. ``VRMC_springBone``), written under
    ``extensions`` and declared in ``extensionsUsed``.
    """
    doc = prepare_for_export(doc)
    b = _Builder()
    nodes_json: list[dict[str, Any]] = []
    for nd in doc.nodes:
        n: dict[str, Any] = {"name": nd.name}
        if nd.children:
            n["children"] = list(nd.children)
        if nd.matrix is not None:
            if not np.array_equal(nd.matrix, np.eye(4)):
                n["matrix"] = [float(x) for x in nd.matrix.T.reshape(-1)]
        else:
            if np.any(nd.translation != 0):
                n["translation"] = [float(x) for x in nd.translation]
            q = _unit(nd.rotation)
            if not np.array_equal(q, [0, 0, 0, 1]):
                n["rotation"] = [float(x) for x in q]
            if np.any(nd.scale != 1):
                n["scale"] = [float(x) for x in nd.scale]
        if nd.mesh is not None:
            n["mesh"] = nd.mesh
        if nd.skin is not None:
            n["skin"] = nd.skin
        if nd.weights is not None and nd.mesh is not None:
            n["weights"] = [float(x) for x in nd.weights]
        if nd.camera is not None and nd.camera < len(doc.cameras):
            n["camera"] = nd.camera
        if nd.light is not None and nd.light < len(doc.lights):
            n["extensions"] = {"KHR_lights_punctual": {"light": nd.light}}
        if nd.extras is not None:
            n["extras"] = nd.extras
        nodes_json.append(n)
    # children lists follow the parents array (prepare_for_export may have moved nodes)
    kids: list[list[int]] = [[] for _ in doc.nodes]
    for i, p in enumerate(doc.parents):
        if p >= 0:
            kids[int(p)].append(i)
    for i, n in enumerate(nodes_json):
        if kids[i]:
            n["children"] = kids[i]
        else:
            n.pop("children", None)
    skinned_meshes = {nd.mesh for nd in doc.nodes if nd.skin is not None}
    meshes_json = []
    for mi, m in enumerate(doc.meshes):
        prims = []
        for pr in m.primitives:
            pos = pr.positions.astype(np.float32)
            attrs: dict[str, int] = {"POSITION": b.accessor(pos, "VEC3", ARRAY_BUFFER, minmax=True)}
            if pr.normals is not None:
                attrs["NORMAL"] = b.accessor(_unit32(pr.normals, (0.0, 0.0, 1.0)), "VEC3", ARRAY_BUFFER)
            if pr.texcoords is not None:
                attrs["TEXCOORD_0"] = b.accessor(pr.texcoords.astype(np.float32), "VEC2", ARRAY_BUFFER)
            for sem, arr in pr.attributes.items():
                a32 = np.asarray(arr, dtype=np.float32)
                attrs[sem] = b.accessor(a32, f"VEC{a32.shape[1]}", ARRAY_BUFFER)
            if pr.joints is not None and pr.weights is not None and mi in skinned_meshes:
                j, w = exact_weights(pr.joints, pr.weights)
                for s in range(j.shape[1] // 4):
                    attrs[f"JOINTS_{s}"] = b.accessor(j[:, 4 * s : 4 * s + 4], "VEC4", ARRAY_BUFFER)
                    attrs[f"WEIGHTS_{s}"] = b.accessor(w[:, 4 * s : 4 * s + 4], "VEC4", ARRAY_BUFFER)
            prim: dict[str, Any] = {"attributes": attrs, "mode": pr.mode}
            if pr.indices is not None or pr.triangles is not None:
                idx = pr.indices if pr.indices is not None else pr.triangles
                assert idx is not None
                flat = np.asarray(idx).reshape(-1)
                dt = np.uint16 if pos.shape[0] < 65535 else np.uint32
                prim["indices"] = b.accessor(flat.astype(dt)[:, None], "SCALAR", ELEMENT_ARRAY_BUFFER)
                if pr.indices is None:
                    prim["mode"] = 4
            if pr.morph_positions is not None:
                targets = []
                for k in range(pr.morph_positions.shape[0]):
                    tg = {"POSITION": b.accessor(pr.morph_positions[k].astype(np.float32), "VEC3", ARRAY_BUFFER,
                                                 minmax=True)}
                    if pr.morph_normals is not None and pr.normals is not None:
                        tg["NORMAL"] = b.accessor(pr.morph_normals[k].astype(np.float32), "VEC3", ARRAY_BUFFER)
                    targets.append(tg)
                prim["targets"] = targets
            if prim["mode"] == 4:
                prim.pop("mode")
            if pr.material is not None and pr.material < len(doc.materials):
                prim["material"] = pr.material
            prims.append(prim)
        mj: dict[str, Any] = {"name": m.name, "primitives": prims}
        if m.weights is not None:
            mj["weights"] = [float(x) for x in m.weights]
        if m.target_names:
            mj["extras"] = {"targetNames": list(m.target_names)}
        meshes_json.append(mj)
    skins_json = []
    for sk in doc.skins:
        ibm = sk.inverse_bind_matrices.astype(np.float32).copy()
        ibm[:, 3] = (0.0, 0.0, 0.0, 1.0)
        skins_json.append({"name": sk.name, "joints": [int(x) for x in sk.joints],
                           "inverseBindMatrices": b.accessor(ibm, "MAT4")})
    anims_json = []
    for a in doc.animations:
        anims_json.append(_animation_json(b, doc, a))
    from ._gltf_props import POINTER, lights_json, properties_json

    props, used = properties_json(doc, lambda data: b.view(bytes(data)))
    if any(a.pointer_channels for a in doc.animations):
        used.add(POINTER)
    root_ext: dict[str, Any] = dict(extensions or {})
    lights = lights_json(doc)
    if lights is not None:
        root_ext["KHR_lights_punctual"] = lights
    used |= set(root_ext)
    out: dict[str, Any] = {"asset": {"version": "2.0", "generator": generator or f"animkit {__version__}"}}
    scenes = doc.scenes or (tuple(int(i) for i in np.nonzero(doc.parents < 0)[0]),)
    out["scene"] = doc.scene if doc.scene is not None else 0
    out["scenes"] = [{"nodes": list(s)} for s in scenes]
    out["nodes"] = nodes_json
    if meshes_json:
        out["meshes"] = meshes_json
    if skins_json:
        out["skins"] = skins_json
    if anims_json:
        out["animations"] = anims_json
    out.update(props)
    if used:
        out["extensionsUsed"] = sorted(used)
    required = sorted(set(doc.extensions_required) & used)
    if required:
        out["extensionsRequired"] = required
    if root_ext:
        out["extensions"] = root_ext
    if doc.extras is not None:
        out["extras"] = doc.extras
    if b.accessors:
        out["accessors"] = b.accessors
    if b.views:
        out["bufferViews"] = b.views
        out["buffers"] = [{"byteLength": len(b.blob)}]
    return _pack(out, bytes(b.blob))


def _animation_json(b: _Builder, doc: GltfDocument, a: GltfAnimation) -> dict[str, Any]:
    used = sorted({c.sampler for c in a.channels} | {c.sampler for c in a.pointer_channels})
    remap = {s: i for i, s in enumerate(used)}
    paths = {c.sampler: c.path for c in a.channels}
    paths.update({c.sampler: "pointer" for c in a.pointer_channels})
    samplers = []
    for si in used:
        s: GltfSampler = a.samplers[si]
        path = paths[si]
        t32 = _times32(s.input, f"animation {a.name!r} sampler {si}")
        inp = b.accessor(t32[:, None], "SCALAR", minmax=True)
        vals = np.asarray(s.output, dtype=np.float64)
        if path == "rotation":
            vals = _unit(vals)
        if s.interpolation == "CUBICSPLINE":
            assert s.in_tangents is not None and s.out_tangents is not None
            blocks = np.stack([s.in_tangents, vals, s.out_tangents], axis=1)  # (K, 3, C)
            flat = blocks.reshape(-1, vals.shape[1])
        else:
            flat = vals
        atype = {2: "VEC2", 3: "VEC3", 4: "VEC4"}.get(flat.shape[1], "SCALAR") if path != "weights" else "SCALAR"
        arr = flat.reshape(-1, 1) if atype == "SCALAR" else flat
        outp = b.accessor(arr.astype(np.float32), atype)
        samplers.append({"input": inp, "output": outp, "interpolation": s.interpolation})
    chans = [{"sampler": remap[c.sampler], "target": {"node": c.node, "path": c.path}} for c in a.channels]
    chans += [{"sampler": remap[c.sampler], "target": {"path": "pointer", "extensions": {
        "KHR_animation_pointer": {"pointer": c.pointer}}}} for c in a.pointer_channels]
    return {"name": a.name, "channels": chans, "samplers": samplers}


def _pack(doc: dict[str, Any], blob: bytes) -> bytes:
    j = json.dumps(doc, separators=(",", ":"), allow_nan=False).encode("utf-8")
    j += b" " * (-len(j) % 4)
    body = struct.pack("<II", len(j), 0x4E4F534A) + j
    if blob:
        bb = blob + b"\0" * (-len(blob) % 4)
        body += struct.pack("<II", len(bb), 0x004E4942) + bb
    return struct.pack("<III", 0x46546C67, 2, 12 + len(body)) + body


def write_glb(path: str | os.PathLike[str], doc: GltfDocument, **options: Any) -> None:
    """Write ``doc`` to ``path`` as ``.glb``, atomically (temp file + fsync + rename)."""
    data = to_glb_bytes(doc, **options)
    with atomic_write(path) as fh:
        fh.write(data)
