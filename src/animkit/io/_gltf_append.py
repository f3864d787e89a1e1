"""Add an animation to an existing glTF file and write it back as ``.glb`` with everything else kept.

The document is handled as JSON plus its buffers, so whatever animkit does not model survives untouched: meshes,
skins, materials, textures, images, samplers, cameras, lights, extensions, extras and the other animations.  Only
what a single-file ``.glb`` needs changes:

* every buffer goes into the one BIN chunk (each starting on an 8-byte boundary, so the views' alignment holds) and
  the buffer views are re-pointed there; external and ``data:`` images become buffer views with a ``mimeType``;
* a skinned mesh node that has a parent or a transform (the validator warns: the spec ignores both) gives its mesh,
  skin and morph weights to a new scene root without transform, as :func:`animkit.io.gltf.save_glb` does, and
  morph weight channels follow it;
* the new animation's keys go into new buffer views (times with ``min``/``max``, unit rotations, float32).
"""

from __future__ import annotations

import base64
import binascii
import copy
import os
import re
from pathlib import Path
from typing import Any

import numpy as np

from .._fileio import atomic_write
from ..errors import InputFileError, InvalidInputError
from ._gltf_access import _Ctx, check_uri
from ._gltf_read import load_buffers, parse_json, read_document, split_glb
from ._gltf_types import GltfAnimation
from ._gltf_write import _pack, _times32, _unit

__all__ = ["add_animation"]

_MIME = {".png": "image/png", ".jpg": "image/jpeg", ".jpeg": "image/jpeg", ".webp": "image/webp",
         ".ktx2": "image/ktx2"}


def _mime_of(data: bytes, name: str) -> str:
    if data[:8] == b"\x89PNG\r\n\x1a\n":
        return "image/png"
    if data[:3] == b"\xff\xd8\xff":
        return "image/jpeg"
    if data[:4] == b"RIFF" and data[8:12] == b"WEBP":
        return "image/webp"
    return _MIME.get(Path(name).suffix.lower(), "application/octet-stream")


class _Blob:
    def __init__(self) -> None:
        self.data = bytearray()
        self.views: list[dict[str, Any]] = []
        self.accessors: list[dict[str, Any]] = []

    def align(self, n: int) -> None:
        self.data += b"\0" * (-len(self.data) % n)

    def view(self, raw: bytes) -> int:
        self.align(4)
        self.views.append({"buffer": 0, "byteOffset": len(self.data), "byteLength": len(raw)})
        self.data += raw
        return len(self.views) - 1

    def accessor(self, arr: np.ndarray, atype: str, minmax: bool = False) -> int:
        a = np.ascontiguousarray(arr, dtype="<f4")
        acc: dict[str, Any] = {"bufferView": self.view(a.tobytes()), "componentType": 5126,
                               "count": int(a.shape[0]), "type": atype}
        if minmax:
            flat = a.reshape(a.shape[0], -1)
            acc["min"] = [float(x) for x in flat.min(axis=0)]
            acc["max"] = [float(x) for x in flat.max(axis=0)]
        self.accessors.append(acc)
        return len(self.accessors) - 1


def _has_transform(node: dict[str, Any]) -> bool:
    m = node.get("matrix")
    if m is not None and not np.allclose(np.asarray(m, dtype=float), np.eye(4).reshape(-1), atol=0):
        return True
    return bool(np.any(np.asarray(node.get("translation", [0, 0, 0]), dtype=float) != 0)
                or np.any(np.asarray(node.get("rotation", [0, 0, 0, 1]), dtype=float) != [0, 0, 0, 1])
                or np.any(np.asarray(node.get("scale", [1, 1, 1]), dtype=float) != 1))


def _skinned_meshes_to_roots(doc: dict[str, Any], parents: np.ndarray) -> None:
    """Move the mesh, skin and weights of skinned nodes that have a parent or a transform to new scene roots."""
    nodes = doc.get("nodes", [])
    moved: dict[int, int] = {}
    for i in range(len(nodes)):
        nd = nodes[i]
        if "skin" not in nd or (parents[i] < 0 and not _has_transform(nd)):
            continue
        new: dict[str, Any] = {"name": nd.get("name", f"node{i}")}
        for key in ("mesh", "skin", "weights"):
            if key in nd:
                new[key] = nd.pop(key)
        nodes.append(new)
        moved[i] = len(nodes) - 1
    if not moved:
        return

    def root_of(i: int) -> int:
        while parents[i] >= 0:
            i = int(parents[i])
        return i

    scenes = doc.get("scenes") or [{"nodes": [i for i in range(len(parents)) if parents[i] < 0]}]
    doc["scenes"] = scenes
    for old, new_i in moved.items():
        r = root_of(old)
        for sc in scenes:
            if r in sc.get("nodes", []):
                sc["nodes"] = [*sc["nodes"], new_i]
    for anim in doc.get("animations", []):
        for ch in anim.get("channels", []):
            tg = ch.get("target", {})
            if tg.get("path") == "weights" and tg.get("node") in moved:
                tg["node"] = moved[tg["node"]]


def _unique_name(doc: dict[str, Any], name: str) -> str:
    names = {a.get("name") for a in doc.get("animations", [])}
    if name not in names:
        return name
    k = 1
    while f"{name}.{k:03d}" in names:
        k += 1
    return f"{name}.{k:03d}"


def add_animation(
    source: str | os.PathLike[str],
    out: str | os.PathLike[str],
    animation: GltfAnimation,
) -> dict[str, Any]:
    """Write ``source`` (``.glb`` or ``.gltf``) to ``out`` as ``.glb`` with ``animation`` appended.

    Parameters
    ----------
    source : path
        The glTF file; read with the strict reader first (bad files raise :class:`InputFileError`).
    out : path
        The ``.glb`` to write (atomically; may equal ``source``).
    animation : GltfAnimation
        Channels target node indices of ``source``; samplers hold times (seconds, strictly increasing after the
        cast to float32) and values (unit quaternions for rotations).  A name already taken gets ``.001``, ...

    Returns
    -------
    dict
        The JSON written.

    Raises
    ------
    InvalidInputError
        A channel names a node the file does not have, or a sampler's shapes do not match its path.
    """
    src = Path(os.fspath(source))
    parsed = read_document(src)  # validates everything (and the node graph) before anything is written
    n_nodes = len(parsed.nodes)
    for c in animation.channels:
        if not 0 <= c.node < n_nodes:
            raise InvalidInputError(f"animation channel targets node {c.node}; {src.name} has {n_nodes} nodes")
        if c.path not in ("translation", "rotation", "scale"):
            raise InvalidInputError(f"animation channel path must be translation, rotation or scale, got {c.path!r}")
    with open(src, "rb") as fh:
        raw = fh.read()
    if raw[:4] == b"glTF":
        json_bytes, bin_chunk = split_glb(raw, src)
        doc = parse_json(json_bytes, src, 20)
    else:
        bin_chunk = None
        doc = parse_json(raw, src)
    doc = copy.deepcopy(doc)
    ctx = _Ctx(src, 1024)
    ctx.doc = doc
    load_buffers(ctx, bin_chunk, src.parent)
    blob = _Blob()
    base = []
    for i, b in enumerate(doc.get("buffers", [])):
        blob.align(8)
        base.append(len(blob.data))
        data = ctx.buffers[i]
        assert data is not None
        blob.data += data[: int(b["byteLength"])]
    views = doc.get("bufferViews", [])
    for v in views:
        v["byteOffset"] = int(v.get("byteOffset", 0)) + base[int(v["buffer"])]
        v["buffer"] = 0
        if v["byteOffset"] == 0:
            v.pop("byteOffset")
    blob.views = views
    # images: into the BIN chunk
    for ii, img in enumerate(doc.get("images", [])):
        uri = img.get("uri")
        if uri is None:
            continue
        ptr = f"/images/{ii}/uri"
        if uri.startswith("data:"):
            m = re.match(r"^data:([^,;]*)[^,]*?(;base64)?,", uri)
            if m is None or m.group(2) is None:
                raise InputFileError("image data: URIs must be base64 encoded", src, pointer=ptr)
            try:
                data = base64.b64decode(uri[m.end():], validate=True)
            except (binascii.Error, ValueError) as err:
                raise InputFileError(f"bad base64 in image data: URI ({err})", src, pointer=ptr) from err
            mime = m.group(1) or _mime_of(data, "")
        else:
            target = check_uri(uri, src.parent, src, ptr)
            try:
                data = target.read_bytes()
            except OSError as err:
                raise InputFileError(f"cannot read image {uri!r}: {err.strerror}", src, pointer=ptr) from err
            mime = _mime_of(data, uri)
        img.pop("uri")
        img["bufferView"] = blob.view(data)
        img["mimeType"] = img.get("mimeType", mime)
    _skinned_meshes_to_roots(doc, np.asarray(parsed.parents))
    # the animation
    blob.accessors = doc.get("accessors", [])
    samplers, channels = [], []
    used = sorted({c.sampler for c in animation.channels})
    remap = {s: i for i, s in enumerate(used)}
    paths = {c.sampler: c.path for c in animation.channels}
    for si in used:
        s = animation.samplers[si]
        path = paths[si]
        width = 4 if path == "rotation" else 3
        vals = np.asarray(s.output, dtype=np.float64)
        if vals.shape != (s.input.shape[0], width):
            raise InvalidInputError(f"sampler {si} ({path}): output must have shape ({s.input.shape[0]}, {width}), "
                                    f"got {vals.shape}")
        if s.interpolation not in ("LINEAR", "STEP"):
            raise InvalidInputError(f"sampler {si}: interpolation must be LINEAR or STEP, got {s.interpolation!r}")
        if not np.isfinite(vals).all():
            raise InvalidInputError(f"sampler {si} ({path}) has non-finite values")
        if path == "rotation":
            vals = _unit(vals)
        t32 = _times32(s.input, f"animation {animation.name!r} sampler {si}")
        inp = blob.accessor(t32[:, None], "SCALAR", minmax=True)
        outp = blob.accessor(vals, "VEC4" if width == 4 else "VEC3")
        samplers.append({"input": inp, "output": outp, "interpolation": s.interpolation})
    for c in animation.channels:
        channels.append({"sampler": remap[c.sampler], "target": {"node": int(c.node), "path": c.path}})
    doc.setdefault("animations", []).append({"name": _unique_name(doc, animation.name), "channels": channels,
                                             "samplers": samplers})
    doc["accessors"] = blob.accessors
    doc["bufferViews"] = blob.views
    blob.align(4)
    doc["buffers"] = [{"byteLength": len(blob.data)}]
    with atomic_write(out) as fh:
        fh.write(_pack(doc, bytes(blob.data)))
    return doc
