"""Strict glTF 2.0 reader over ``json`` and numpy.

Every check happens before the data it guards is touched: GLB lengths against the real file size, buffer view
and accessor extents by integer arithmetic before any array is made, URIs against the model's folder before a
file is opened.  Errors are :class:`~animkit.errors.InputFileError` with a byte offset (GLB container) or a JSON
pointer (document fields).  Recoverable oddities (non-unit quaternions, weights not summing to 1) are repaired
and reported with :class:`GltfWarning`.
"""

from __future__ import annotations

import base64
import binascii
import gc
import json
import os
import re
import struct
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputFileError
from ._gltf_access import (
    _MORPH_BUDGET_BASE,
    GltfWarning,
    _Ctx,
    _get,
    _index,
    _list,
    _numbers,
    _view,
    check_uri,
)
from ._gltf_props import POINTER, read_properties, resolve_pointer
from ._gltf_types import (
    GltfAnimation,
    GltfChannel,
    GltfDocument,
    GltfMesh,
    GltfNode,
    GltfPointerChannel,
    GltfPrimitive,
    GltfSampler,
    GltfSkin,
)

__all__ = ["GltfWarning", "read_document"]

GLB_MAGIC = 0x46546C67  # b"glTF"
CHUNK_JSON = 0x4E4F534A
CHUNK_BIN = 0x004E4942
MAX_JSON_DEPTH = 64
DEFAULT_MAX_DEPTH = 1024  # node hierarchy depth cap

COMPONENT = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16, 5125: np.uint32, 5126: np.float32}
N_COMP = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}
FLOAT = 5126
# extensions that change nothing animkit reads (materials, textures, lights): allowed even when required
_HARMLESS_PREFIXES = ("KHR_materials_", "KHR_texture_", "EXT_texture_", "KHR_lights_punctual", "KHR_xmp")
_UNIT_TOL = 1e-3  # |‖q‖ - 1| above this warns (sample files store 0.707 for 1/√2: 1.5e-4 off)
_WEIGHT_TOL = 2e-3


# ------------------------------------------------------------------------------------------------- container


def split_glb(data: bytes, path: Path | None) -> tuple[bytes, bytes | None]:
    """Return (JSON chunk, BIN chunk or None) of a GLB file, checking every length against ``len(data)``."""

    def err(msg: str, off: int) -> InputFileError:
        return InputFileError(msg, path, offset=off)

    n = len(data)
    if n < 12:
        raise err(f"GLB header needs 12 bytes, the file has {n}", 0)
    magic, version, length = struct.unpack_from("<III", data, 0)
    if magic != GLB_MAGIC:
        raise err(f"bad GLB magic {data[:4]!r}; expected b'glTF'", 0)
    if version != 2:
        raise err(f"GLB version must be 2, got {version}", 4)
    if length != n:
        raise err(f"GLB header declares length {length} but the file has {n} bytes", 8)
    pos = 12
    chunks: list[tuple[int, int, int]] = []  # (type, start, length)
    while pos < n:
        if n - pos < 8:
            raise err(f"chunk header needs 8 bytes, {n - pos} left", pos)
        clen, ctype = struct.unpack_from("<II", data, pos)
        if clen > n - pos - 8:
            raise err(f"chunk of {clen} bytes runs past the end of the file ({n - pos - 8} bytes left)", pos)
        if clen % 4:
            raise err(f"chunk length {clen} is not a multiple of 4", pos)
        chunks.append((ctype, pos + 8, clen))
        pos += 8 + clen
    if not chunks or chunks[0][0] != CHUNK_JSON:
        raise err("the first GLB chunk must be JSON", 12)
    json_chunk = data[chunks[0][1] : chunks[0][1] + chunks[0][2]]
    bin_chunk = None
    if len(chunks) > 1 and chunks[1][0] == CHUNK_BIN:
        bin_chunk = data[chunks[1][1] : chunks[1][1] + chunks[1][2]]
    for k, (ctype, start, _) in enumerate(chunks[1:], start=1):
        if ctype == CHUNK_JSON:
            raise err("a GLB file may hold only one JSON chunk", start - 8)
        if ctype == CHUNK_BIN and k != 1:
            # glTF 2.0 "Chunks": 0 or 1 BIN chunk, and it MUST be the second chunk; readers that took this
            # one instead of (or as well as) the first would see other data
            what = "a second BIN chunk" if bin_chunk is not None else f"a BIN chunk as chunk {k + 1}"
            raise err(f"{what}: a GLB file holds at most one BIN chunk, and only as its second chunk", start - 8)
    return json_chunk, bin_chunk


_STRING = re.compile(r'"(?:[^"\\]|\\.)*"', re.S)
_TOKEN = re.compile(r'"(?:[^"\\]|\\.)*"|[\[\]{}]', re.S)


def _warn_file(path: Path | None, where: str, msg: str) -> None:
    warnings.warn(f"{path or '<input>'} {where}: {msg}", GltfWarning, stacklevel=5)


def _escape_pointer(key: str) -> str:
    return key.replace("~", "~0").replace("/", "~1")


def _duplicate_key_pointers(doc: Any, dups: list[tuple[dict[str, Any], str]]) -> list[str]:
    """JSON pointers of the duplicated keys (found by walking to the objects that hold them)."""
    want = {id(d): [k for dd, k in dups if dd is d] for d, _ in dups}
    out: list[str] = []
    stack: list[tuple[Any, str]] = [(doc, "")]
    while stack and len(out) < len(dups):
        obj, ptr = stack.pop()
        if isinstance(obj, dict):
            for k in want.get(id(obj), ()):
                out.append(f"{ptr}/{_escape_pointer(k)}")
            stack.extend((v, f"{ptr}/{_escape_pointer(k)}") for k, v in obj.items() if isinstance(v, (dict, list)))
        else:
            stack.extend((v, f"{ptr}/{i}") for i, v in enumerate(obj) if isinstance(v, (dict, list)))
    return out


def parse_json(raw: bytes, path: Path | None, base_offset: int = 0) -> dict[str, Any]:
    """Decode strict UTF-8 JSON whose root is an object nested at most 64 deep.

    A UTF-8 byte order mark is skipped with a :class:`GltfWarning` (glTF 2.0 "JSON Encoding": JSON SHOULD be
    written without one; RFC 8259 section 8.1: a parser MAY ignore it).  A key repeated in one object warns with
    its JSON pointer and the last value wins, as glTF 2.0 "JSON Encoding" tells clients to do (readers that keep
    the first value would see another document).
    """
    if raw.startswith(b"\xef\xbb\xbf"):
        _warn_file(path, f"(byte {base_offset})", "the JSON starts with a UTF-8 byte order mark (glTF JSON SHOULD "
                   "be written without one); ignored")
        raw = raw[3:]
        base_offset += 3
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as e:
        raise InputFileError(f"JSON is not valid UTF-8 ({e.reason})", path, offset=base_offset + e.start) from e
    # nesting depth before json.loads (whose recursion a hostile file could exhaust): a vectorized count over the
    # text with string literals blanked; the slow token walk runs only to locate an offending bracket
    blank = _STRING.sub('""', text).encode("utf-8")
    b = np.frombuffer(blank, dtype=np.uint8)
    step = ((b == 0x5B) | (b == 0x7B)).astype(np.int32) - ((b == 0x5D) | (b == 0x7D)).astype(np.int32)
    if step.size and int(np.cumsum(step).max()) > MAX_JSON_DEPTH:
        depth = 0
        for m in _TOKEN.finditer(text):
            c = m.group()
            if c in "[{":
                depth += 1
                if depth > MAX_JSON_DEPTH:
                    off = base_offset + len(text[: m.start()].encode("utf-8"))
                    raise InputFileError(f"JSON nesting deeper than {MAX_JSON_DEPTH} levels", path, offset=off)
            elif c in "]}":
                depth -= 1

    def no_constants(name: str) -> Any:
        raise ValueError(f"{name} is not valid JSON")

    dups: list[tuple[dict[str, Any], str]] = []

    def pairs(items: list[tuple[str, Any]]) -> dict[str, Any]:
        d = dict(items)
        if len(d) != len(items):
            seen: set[str] = set()
            reported: set[str] = set()
            for k, _ in items:
                if k in seen and k not in reported:
                    dups.append((d, k))
                    reported.add(k)
                seen.add(k)
        return d

    try:
        doc = json.loads(text, parse_constant=no_constants, object_pairs_hook=pairs)
    except json.JSONDecodeError as e:
        raise InputFileError(f"invalid JSON: {e.msg}", path, e.lineno, e.colno) from e
    except (ValueError, RecursionError) as e:
        if "digits" in str(e):  # Python's int-string limit: a number with thousands of digits
            lit = re.search(r"\d{4000,}", text)
            msg = "a number with more than 4000 digits"
        else:
            lit = re.search(r"-?\b(NaN|Infinity)\b", text)
            msg = str(e)
        where = None if lit is None else base_offset + len(text[: lit.start()].encode("utf-8"))
        raise InputFileError(f"invalid JSON: {msg}", path, offset=where) from e
    if not isinstance(doc, dict):
        raise InputFileError(f"the JSON root must be an object, got {type(doc).__name__}", path, pointer="")
    if dups:
        ptrs = _duplicate_key_pointers(doc, dups)
        shown = ", ".join(ptrs[:5]) + (f" and {len(ptrs) - 5} more" if len(ptrs) > 5 else "")
        hidden = len(dups) - len(ptrs)  # inside values that a later duplicate replaced
        _warn_file(path, f"at {ptrs[0] if ptrs else '/'}", f"{len(dups)} JSON key(s) repeated in one object ({shown}"
                   + (f"{', ' if ptrs else ''}{hidden} inside replaced values" if hidden else "")
                   + "); the last value of each is used")
    return doc


# ------------------------------------------------------------------------------------------------ field access


# --------------------------------------------------------------------------------------------------- buffers


_BUFFER_MEDIA_TYPES = ("application/octet-stream", "application/gltf-buffer")


def _data_uri(ctx: _Ctx, uri: str, byte_length: int, ptr: str) -> bytes:
    m = re.match(r"^data:([^,]*?)(;base64)?,", uri)
    if m is None or m.group(2) is None:
        raise ctx.err("data: URIs must be base64 encoded", ptr)
    mediatype = m.group(1).split(";")[0].strip().lower()
    if mediatype not in _BUFFER_MEDIA_TYPES:
        # glTF 2.0 "Buffers and Buffer Views": a buffer's data: URI MUST be application/octet-stream or application/gltf-buffer
        raise ctx.err(f"a buffer's data: URI must have media type {' or '.join(_BUFFER_MEDIA_TYPES)}, got "
                      f"{mediatype or 'none'!r:.60}", ptr)
    payload = uri[m.end() :]
    # a base64 text of n characters decodes to at most 3n/4 bytes: compare before decoding
    if byte_length > (len(payload) * 3) // 4:
        raise ctx.err(
            f"byteLength {byte_length} exceeds what the data: URI can hold ({(len(payload) * 3) // 4} bytes)", ptr
        )
    try:
        data = base64.b64decode(payload, validate=True)
    except (binascii.Error, ValueError) as e:
        raise ctx.err(f"bad base64 in data: URI ({e})", ptr) from e
    if len(data) < byte_length:
        raise ctx.err(f"byteLength {byte_length} but the data: URI holds {len(data)} bytes", ptr)
    return data


def load_buffers(ctx: _Ctx, bin_chunk: bytes | None, folder: Path | None) -> None:
    bufs = _list(ctx, "buffers")
    out: list[bytes | None] = []
    for i, b in enumerate(bufs):
        ptr = f"/buffers/{i}"
        n = _get(ctx, b, "byteLength", ptr, "int", required=True)
        if n < 1:
            raise ctx.err("byteLength must be >= 1", f"{ptr}/byteLength")
        uri = _get(ctx, b, "uri", ptr, "str")
        if uri is None:
            if i != 0 or bin_chunk is None:
                raise ctx.err("a buffer without uri must be buffer 0 of a GLB file with a BIN chunk", ptr)
            if n > len(bin_chunk):
                raise ctx.err(f"byteLength {n} exceeds the BIN chunk ({len(bin_chunk)} bytes)", f"{ptr}/byteLength")
            out.append(bin_chunk)
        elif uri.startswith("data:"):
            out.append(_data_uri(ctx, uri, n, f"{ptr}/uri"))
        else:
            target = check_uri(uri, folder, ctx.path, f"{ptr}/uri")
            try:
                size = target.stat().st_size
            except OSError as e:
                raise ctx.err(f"cannot read {uri!r}: {e.strerror}", f"{ptr}/uri") from e
            if size < n:
                raise ctx.err(f"byteLength {n} but {uri!r} has {size} bytes", f"{ptr}/byteLength")
            with open(target, "rb") as fh:
                out.append(fh.read(n))
    ctx.buffers = out


# semantic -> (allowed types, allowed (componentType, normalized) pairs)
_F = {(FLOAT, False)}
_UNORM = {(5121, True), (5123, True)}
_SNORM = {(5120, True), (5122, True)}
RULES: dict[str, tuple[set[str], set[tuple[int, bool]]]] = {
    "POSITION": ({"VEC3"}, _F),
    "NORMAL": ({"VEC3"}, _F),
    "TANGENT": ({"VEC4"}, _F),
    "JOINTS": ({"VEC4"}, {(5121, False), (5123, False)}),
    "WEIGHTS": ({"VEC4"}, _F | _UNORM),
    "TEXCOORD": ({"VEC2"}, _F | _UNORM),
    "COLOR": ({"VEC3", "VEC4"}, _F | _UNORM),
    "indices": ({"SCALAR"}, {(5121, False), (5123, False), (5125, False)}),
    "input": ({"SCALAR"}, _F),
    "translation": ({"VEC3"}, _F),
    "scale": ({"VEC3"}, _F),
    "rotation": ({"VEC4"}, _F | _UNORM | _SNORM),
    "weights": ({"SCALAR"}, _F | _UNORM | _SNORM),
    "inverseBindMatrices": ({"MAT4"}, _F),
    "pointer": ({"SCALAR", "VEC2", "VEC3", "VEC4"}, _F),  # KHR_animation_pointer to float properties
}


def read_accessor(ctx: _Ctx, ia: int, semantic: str | None = None, finite: bool = True) -> np.ndarray:
    """Accessor ``ia`` as float64 (count, n) (or int64 for integer semantics), bounds checked before reading."""
    key = ia
    ptr = f"/accessors/{ia}"
    acc = _list(ctx, "accessors")[ia]
    ctype = _get(ctx, acc, "componentType", ptr, "int", required=True)
    if ctype not in COMPONENT:
        raise ctx.err(f"componentType {ctype} is not one of {sorted(COMPONENT)}", f"{ptr}/componentType")
    atype = _get(ctx, acc, "type", ptr, "str", required=True)
    if atype not in N_COMP:
        raise ctx.err(f"type {atype!r} is not one of {list(N_COMP)}", f"{ptr}/type")
    normalized = bool(_get(ctx, acc, "normalized", ptr, "bool", False))
    count = _get(ctx, acc, "count", ptr, "int", required=True)
    if count < 1:
        raise ctx.err("count must be >= 1", f"{ptr}/count")
    if semantic is not None:
        base = (semantic.split("_")[0] if semantic.split("_")[0] in ("JOINTS", "WEIGHTS", "TEXCOORD", "COLOR")
                else semantic)
        if base in RULES:
            types, comps = RULES[base]
            if atype not in types or (ctype, normalized) not in comps:
                raise ctx.err(
                    f"{semantic} needs type {sorted(types)} with (componentType, normalized) in {sorted(comps)}, "
                    f"got {atype} ({ctype}, {normalized})",
                    ptr,
                )
    if key in ctx.cache:
        return ctx.cache[key]
    dt = np.dtype(COMPONENT[ctype]).newbyteorder("<")
    csize = dt.itemsize
    ncomp = N_COMP[atype]
    # matrix columns start on 4-byte boundaries (MAT2/MAT3 of 1- or 2-byte components are padded)
    rows = {"MAT2": 2, "MAT3": 3, "MAT4": 4}.get(atype)
    if rows is not None:
        col_bytes = -(-rows * csize // 4) * 4
        elem = col_bytes * rows
    else:
        col_bytes = 0
        elem = ncomp * csize
    iv = _index(ctx, acc, "bufferView", ptr, "bufferViews")
    aoff = _get(ctx, acc, "byteOffset", ptr, "int", 0)
    if iv is None:
        if aoff:
            raise ctx.err("byteOffset needs a bufferView", f"{ptr}/byteOffset")
        # all zeros (plus sparse values): legitimate ones mirror real data (e.g. a morph target of a mesh), so
        # bound them by the largest data-backed accessor, which the file's own bytes bound
        limit = max(1 << 20, _largest_backed(ctx))
        if count * ncomp > limit:
            raise ctx.err(f"count {count} x {ncomp} components is too large for an accessor without a bufferView "
                          f"(the largest accessor with data has {limit} components)", f"{ptr}/count")
        out = np.zeros((count, ncomp), dtype=dt)
    else:
        buf, voff, vlen, vstride = _view(ctx, iv)
        stride = vstride if vstride is not None else elem
        if stride < elem:
            raise ctx.err(f"byteStride {stride} is smaller than the element size {elem}", f"/bufferViews/{iv}")
        # pure integer arithmetic: a huge count fails here, before any allocation
        end = aoff + stride * (count - 1) + elem
        if end > vlen:
            raise ctx.err(
                f"accessor needs {end} bytes (byteOffset {aoff} + stride {stride} x (count {count} - 1) + element "
                f"{elem}) but bufferView {iv} has {vlen}",
                ptr,
            )
        if (voff + aoff) % csize:
            raise ctx.err(
                f"data offset {voff + aoff} (view {voff} + accessor {aoff}) is not a multiple of the component "
                f"size {csize}",
                f"{ptr}/byteOffset",
            )
        if stride % csize:
            raise ctx.err(f"byteStride {stride} is not a multiple of the component size {csize}", ptr)
        start = voff + aoff
        if rows is None:
            out = np.ndarray((count, ncomp), dtype=dt, buffer=buf, offset=start, strides=(stride, csize)).copy()
        else:
            out = np.ndarray(
                (count, rows, rows), dtype=dt, buffer=buf, offset=start, strides=(stride, col_bytes, csize)
            ).reshape(count, ncomp).copy()
    sparse = _get(ctx, acc, "sparse", ptr, "dict")
    if sparse is not None:
        sp = f"{ptr}/sparse"
        scount = _get(ctx, sparse, "count", sp, "int", required=True)
        if not 1 <= scount <= count:
            raise ctx.err(f"sparse count must be in [1, {count}], got {scount}", f"{sp}/count")
        ind = _get(ctx, sparse, "indices", sp, "dict", required=True)
        val = _get(ctx, sparse, "values", sp, "dict", required=True)
        ictype = _get(ctx, ind, "componentType", f"{sp}/indices", "int", required=True)
        if ictype not in (5121, 5123, 5125):
            raise ctx.err("sparse indices must be unsigned byte/short/int", f"{sp}/indices/componentType")
        idt = np.dtype(COMPONENT[ictype]).newbyteorder("<")
        idx = _sparse_block(ctx, ind, f"{sp}/indices", scount, idt, 1)[:, 0].astype(np.int64)
        if (np.diff(idx) <= 0).any() or idx[-1] >= count:
            raise ctx.err(f"sparse indices must increase strictly and stay below count {count}", f"{sp}/indices")
        vals = _sparse_block(ctx, val, f"{sp}/values", scount, dt, ncomp)
        out = out.copy()
        out[idx] = vals
    if ctype == FLOAT:
        with np.errstate(invalid="ignore"):  # a signalling NaN raises FE_INVALID in the cast; it is refused below
            res = out.astype(np.float64)
        if finite and not np.isfinite(res).all():
            bad = np.argwhere(~np.isfinite(res))[0]
            raise ctx.err(f"non-finite value {res[tuple(bad)]} at element {bad[0]}", ptr)
    elif normalized:
        res = out.astype(np.float64) / float(np.iinfo(dt).max)  # type: ignore[type-var]
        res = np.maximum(res, -1.0)
    else:
        res = out.astype(np.int64)
    if rows is not None:
        # column-major in the file -> row-major numpy matrices
        res = res.reshape(count, rows, rows).transpose(0, 2, 1).reshape(count, ncomp)
    res.flags.writeable = False
    ctx.cache[key] = res
    return res


def _largest_backed(ctx: _Ctx) -> int:
    """Component count of the largest accessor that has a bufferView and fits it (cached)."""
    if "largest" not in ctx.lists:
        best = 0
        views = ctx.doc.get("bufferViews", [])
        for acc in _list(ctx, "accessors"):
            iv, cnt, at = acc.get("bufferView"), acc.get("count"), acc.get("type")
            if not (isinstance(iv, int) and isinstance(cnt, int) and at in N_COMP and 0 <= iv < len(views)):
                continue
            vlen = views[iv].get("byteLength", 0) if isinstance(views[iv], dict) else 0
            if isinstance(vlen, int) and cnt <= vlen:  # a count beyond the view's bytes is checked elsewhere
                best = max(best, cnt * N_COMP[at])
        ctx.lists["largest"] = [best]
    return int(ctx.lists["largest"][0])


def _sparse_block(ctx: _Ctx, obj: dict[str, Any], ptr: str, count: int, dt: np.dtype, ncomp: int) -> np.ndarray:
    iv = _index(ctx, obj, "bufferView", ptr, "bufferViews", required=True)
    assert iv is not None
    off = _get(ctx, obj, "byteOffset", ptr, "int", 0)
    buf, voff, vlen, _ = _view(ctx, iv)
    elem = dt.itemsize * ncomp
    if off + count * elem > vlen:
        raise ctx.err(f"needs {off + count * elem} bytes but bufferView {iv} has {vlen}", ptr)
    if (voff + off) % dt.itemsize:
        raise ctx.err(f"offset {voff + off} is not a multiple of {dt.itemsize}", f"{ptr}/byteOffset")
    return np.frombuffer(buf, dtype=dt, count=count * ncomp, offset=voff + off).reshape(count, ncomp)


# ----------------------------------------------------------------------------------------------------- graph


def _normalize_quats(ctx: _Ctx, q: np.ndarray, ptr: str) -> np.ndarray:
    n = np.linalg.norm(q, axis=-1)
    zero = n < 1e-12
    if zero.any():
        ctx.warn(f"{int(zero.sum())} zero quaternion(s) replaced by the identity", ptr)
    off = ~zero & (np.abs(n - 1.0) > _UNIT_TOL)
    if off.any():
        i = int(np.argmax(off))
        ctx.warn(f"{int(off.sum())} non-unit quaternion(s) normalized (first: norm {n[i]:.6g})", ptr)
    safe = np.where(zero, 1.0, n)[..., None]
    out = q / safe
    out[zero] = (0.0, 0.0, 0.0, 1.0)
    return out


def _decompose(m: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    from ..transforms import quat_from_matrix

    t = m[:3, 3].copy()
    a = m[:3, :3]
    s = np.linalg.norm(a, axis=0)
    if np.linalg.det(a) < 0:
        s[0] = -s[0]
    r = a / np.where(s == 0, 1.0, s)
    q = quat_from_matrix(r) if np.all(s != 0) else np.array([0.0, 0.0, 0.0, 1.0])
    return t, q, s


def read_nodes(ctx: _Ctx) -> tuple[list[GltfNode], np.ndarray, np.ndarray]:
    raw = _list(ctx, "nodes")
    n = len(raw)
    par: list[int] = [-1] * n  # plain lists: per-element numpy indexing costs ~100 ns each
    kids: list[tuple[int, ...]] = []
    for i, nd in enumerate(raw):
        ch = nd.get("children")
        if ch is None:
            kids.append(())
            continue
        if not isinstance(ch, list):
            raise ctx.err("children must be an array of node indices", f"/nodes/{i}/children")
        for k, c in enumerate(ch):
            if not isinstance(c, int) or isinstance(c, bool) or not 0 <= c < n:
                raise ctx.err(f"child must be a node index in [0, {n}), got {c!r}", f"/nodes/{i}/children/{k}")
            if c == i:
                raise ctx.err(f"node {i} lists itself as a child", f"/nodes/{i}/children/{k}")
            if par[c] != -1:
                raise ctx.err(f"node {c} has two parents ({par[c]} and {i})", f"/nodes/{i}/children/{k}")
            par[c] = i
        kids.append(tuple(ch))
    # breadth-first from the roots: parents before children, depth capped, cycles = unreached nodes
    depth = [0] * n
    order: list[int] = [i for i in range(n) if par[i] == -1]
    head = 0
    cap = ctx.max_depth
    while head < len(order):
        i = order[head]
        head += 1
        d = depth[i] + 1
        for c in kids[i]:
            if d > cap:
                raise ctx.err(f"node hierarchy deeper than {cap} levels (max_depth)", f"/nodes/{c}")
            depth[c] = d
            order.append(c)
    if len(order) != n:
        seen = np.zeros(n, dtype=bool)
        seen[order] = True
        bad = int(np.argmin(seen))
        raise ctx.err(f"node {bad} is part of a cycle (it is not reachable from any root)", f"/nodes/{bad}")
    parents = np.array(par, dtype=np.int64)
    # TRS of all nodes in three arrays (defaults where absent), quaternions normalized in one vectorized pass
    trs_t = np.zeros((n, 3))
    trs_r = np.zeros((n, 4))
    trs_r[:, 3] = 1.0
    trs_s = np.ones((n, 3))
    mats: dict[int, np.ndarray] = {}
    has_rot = np.zeros(n, dtype=bool)
    for i, nd in enumerate(raw):
        if not ("matrix" in nd or "translation" in nd or "rotation" in nd or "scale" in nd):
            continue  # the defaults are already in place (most nodes of a big file: no per-node work)
        ptr = f"/nodes/{i}"
        if "matrix" in nd:
            if any(k in nd for k in ("translation", "rotation", "scale")):
                raise ctx.err("a node has either matrix or translation/rotation/scale, not both", ptr)
            m = _numbers(ctx, nd, "matrix", ptr, 16, [])
            mat = m.reshape(4, 4).T.copy()
            if not np.allclose(mat[3], [0, 0, 0, 1], atol=1e-6):
                raise ctx.err(f"matrix must be affine (last row 0 0 0 1), got {mat[3].tolist()}", f"{ptr}/matrix")
            mat[3] = (0.0, 0.0, 0.0, 1.0)
            mat.flags.writeable = False
            mats[i] = mat
            trs_t[i], trs_r[i], trs_s[i] = _decompose(mat)
            continue
        if "translation" in nd:
            trs_t[i] = _numbers(ctx, nd, "translation", ptr, 3, [])
        if "rotation" in nd:
            trs_r[i] = _numbers(ctx, nd, "rotation", ptr, 4, [])
            has_rot[i] = True
        if "scale" in nd:
            trs_s[i] = _numbers(ctx, nd, "scale", ptr, 3, [])
    if has_rot.any():
        idx = np.nonzero(has_rot)[0]
        nrm = np.linalg.norm(trs_r[idx], axis=1)
        bad = (nrm < 1e-12) | (np.abs(nrm - 1.0) > _UNIT_TOL)
        for i in idx[bad]:  # warn per offending node (with its pointer)
            trs_r[i] = _normalize_quats(ctx, trs_r[i][None], f"/nodes/{i}/rotation")[0]
        ok = idx[~bad]
        trs_r[ok] /= nrm[~bad][:, None]
    for arr in (trs_t, trs_r, trs_s):
        arr.flags.writeable = False
    nodes = []
    # row views made in one pass each (indexing trs_t[i] per node costs more than the rest of the loop body)
    rows_t, rows_r, rows_s = list(trs_t), list(trs_r), list(trs_s)
    for i, nd in enumerate(raw):
        name = nd["name"] if "name" in nd else f"node_{i}"
        if not isinstance(name, str):
            raise ctx.err(f"name must be a string, got {name!r:.60}", f"/nodes/{i}/name")
        mesh = skin = weights = None
        if "mesh" in nd or "skin" in nd or "weights" in nd:
            ptr = f"/nodes/{i}"
            mesh = _index(ctx, nd, "mesh", ptr, "meshes") if "mesh" in nd else None
            skin = _index(ctx, nd, "skin", ptr, "skins") if "skin" in nd else None
            if skin is not None and mesh is None:
                raise ctx.err("a node with a skin needs a mesh", f"{ptr}/skin")
            w = nd.get("weights")
            if w is not None:
                if not isinstance(w, list):
                    raise ctx.err("weights must be an array of numbers", f"{ptr}/weights")
                weights = _numbers(ctx, nd, "weights", ptr, len(w), [])
                weights.flags.writeable = False
        nodes.append(GltfNode(name, par[i], kids[i], rows_t[i], rows_r[i], rows_s[i], mats.get(i), mesh, skin,
                              weights))
    parents.flags.writeable = False
    order_a = np.array(order, dtype=np.int64)
    order_a.flags.writeable = False
    return nodes, parents, order_a


# ------------------------------------------------------------------------------------------- meshes and skins


def _check_weights(ctx: _Ctx, joints: np.ndarray, weights: np.ndarray, ptr: str) -> np.ndarray:
    if (weights < 0).any():
        v = int(np.argwhere(weights < 0)[0][0])
        raise ctx.err(f"negative skin weight at vertex {v}: {weights[v].tolist()}", ptr)
    total = weights.sum(axis=1)
    zero = total <= 0
    if zero.any():
        ctx.warn(f"{int(zero.sum())} vertices have no skin weight (they stay in the bind pose)", ptr)
    off = ~zero & (np.abs(total - 1.0) > _WEIGHT_TOL)
    if off.any():
        v = int(np.argmax(off))
        ctx.warn(f"{int(off.sum())} vertices' weights do not sum to 1 (vertex {v}: {total[v]:.6g}); renormalized",
                 ptr)
    return weights / np.where(zero, 1.0, total)[:, None]


def _merge_repeated_joints(ctx: _Ctx, joints: np.ndarray, weights: np.ndarray, ptr: str) -> None:
    """Sum, in place, the weights of a joint listed twice for one vertex (both non-zero), with a warning.

    glTF 2.0 "Skinned Mesh Attributes": joints MUST NOT hold more than one non-zero weight for a vertex.  Skinning adds
    the influences, so the sum is what the file means; the second entry becomes joint 0 with weight 0.
    """
    k = joints.shape[1]
    if k < 2:
        return
    live = weights > 0
    keyed = np.where(live, joints, -1 - np.arange(k))  # zero weights never collide
    srt = np.sort(keyed, axis=1)
    rows = (srt[:, 1:] == srt[:, :-1]).any(axis=1)
    if not rows.any():
        return
    v = int(np.argmax(rows))
    ctx.warn(f"{int(rows.sum())} vertices list a joint twice with non-zero weights (vertex {v}: joints "
             f"{joints[v].tolist()}, weights {np.round(weights[v], 6).tolist()}); the weights of each repeated "
             "joint are summed into one influence", ptr)
    for b in range(1, k):
        for a in range(b):
            same = (joints[:, a] == joints[:, b]) & (weights[:, a] > 0) & (weights[:, b] > 0)
            if same.any():
                weights[same, a] += weights[same, b]
                weights[same, b] = 0.0
                joints[same, b] = 0


def read_meshes(ctx: _Ctx) -> list[GltfMesh]:
    meshes = []
    for im, m in enumerate(_list(ctx, "meshes")):
        ptr = f"/meshes/{im}"
        prims = []
        raw_prims = _get(ctx, m, "primitives", ptr, "list", required=True)
        if not raw_prims:
            raise ctx.err("a mesh needs at least one primitive", f"{ptr}/primitives")
        for ip, p in enumerate(raw_prims):
            pp = f"{ptr}/primitives/{ip}"
            attrs = _get(ctx, p, "attributes", pp, "dict", required=True)
            mode = _get(ctx, p, "mode", pp, "int", 4)
            if mode > 6:
                raise ctx.err(f"mode must be in [0, 6], got {mode}", f"{pp}/mode")
            if "POSITION" not in attrs:
                raise ctx.err("primitive has no POSITION attribute", f"{pp}/attributes")

            def acc(sem: str, _attrs: dict[str, Any] = attrs, _pp: str = pp) -> np.ndarray | None:
                ia = _index(ctx, _attrs, sem, f"{_pp}/attributes", "accessors")
                return None if ia is None else read_accessor(ctx, ia, sem)

            pos = acc("POSITION")
            assert pos is not None
            nv = pos.shape[0]
            normals = acc("NORMAL")
            tex = acc("TEXCOORD_0")
            # the other vertex attributes a material may use (kept for writing): TEXCOORD_1.., COLOR_n, TANGENT
            others: dict[str, np.ndarray] = {}
            for sem in attrs:
                if isinstance(sem, str) and (sem == "TANGENT" or re.fullmatch(r"COLOR_\d+", sem) or (
                        re.fullmatch(r"TEXCOORD_\d+", sem) and sem != "TEXCOORD_0")):
                    a_ = acc(sem)
                    if a_ is not None:
                        others[sem] = a_
            for name, a in (("NORMAL", normals), ("TEXCOORD_0", tex), *others.items()):
                if a is not None and a.shape[0] != nv:
                    raise ctx.err(f"{name} has {a.shape[0]} elements, POSITION has {nv}", f"{pp}/attributes")
            # JOINTS_n / WEIGHTS_n sets side by side
            jsets, wsets = [], []
            k = 0
            while f"JOINTS_{k}" in attrs or f"WEIGHTS_{k}" in attrs:
                j, w = acc(f"JOINTS_{k}"), acc(f"WEIGHTS_{k}")
                if j is None or w is None:
                    raise ctx.err(f"JOINTS_{k} and WEIGHTS_{k} must come together", f"{pp}/attributes")
                if j.shape[0] != nv or w.shape[0] != nv:
                    raise ctx.err(f"JOINTS_{k}/WEIGHTS_{k} need {nv} elements", f"{pp}/attributes")
                jsets.append(j)
                wsets.append(w)
                k += 1
            # per-primitive copies (joint/weight sets side by side, the triangle list) are charged against the
            # budget before they are made, as many primitives may share one large accessor
            ctx.charge(nv * 8 * 2 * sum(j.shape[1] for j in jsets), f"skin weights of {nv} vertices", pp)
            joints = weights = None
            if jsets:
                joints = np.concatenate(jsets, axis=1)
                wcat = np.concatenate(wsets, axis=1)
                _merge_repeated_joints(ctx, joints, wcat, f"{pp}/attributes")
                weights = _check_weights(ctx, joints, wcat, f"{pp}/attributes/WEIGHTS_0")
            ind_i = _index(ctx, p, "indices", pp, "accessors")
            indices = None
            if ind_i is not None:
                indices = read_accessor(ctx, ind_i, "indices")[:, 0]
                if indices.size and int(indices.max()) >= nv:
                    raise ctx.err(f"index {int(indices.max())} >= vertex count {nv}", f"/accessors/{ind_i}")
            ctx.charge(8 * (nv if indices is None else indices.size), "triangle list", pp)
            tris = _triangles(indices, nv, mode)
            mp = mn = None
            targets = _get(ctx, p, "targets", pp, "list")
            if targets:
                ctx.charge(len(targets) * nv * 3 * 8 * (2 if normals is not None else 1),
                           f"{len(targets)} morph targets x {nv} vertices", f"{pp}/targets")
                dp, dn = [], []
                for it, tg in enumerate(targets):
                    tp = f"{pp}/targets/{it}"
                    if not isinstance(tg, dict):
                        raise ctx.err("a morph target must be an object", tp)
                    ia = _index(ctx, tg, "POSITION", tp, "accessors")
                    d = np.zeros((nv, 3)) if ia is None else read_accessor(ctx, ia, "POSITION")
                    ia_n = _index(ctx, tg, "NORMAL", tp, "accessors")
                    dnn = np.zeros((nv, 3)) if ia_n is None else read_accessor(ctx, ia_n, "NORMAL")
                    if d.shape[0] != nv or dnn.shape[0] != nv:
                        raise ctx.err(f"morph target needs {nv} elements", tp)
                    dp.append(d)
                    dn.append(dnn)
                mp = np.stack(dp)
                mn = np.stack(dn) if normals is not None else None
            arrays = [pos, normals, tris, joints, weights, mp, mn, indices, tex]
            for a in arrays:
                if a is not None and a.flags.writeable:
                    a.flags.writeable = False
            prims.append(GltfPrimitive(pos, normals, tris, joints, weights, mp, mn, mode,
                                       _index(ctx, p, "material", pp, "materials"), indices, tex, others))
        nt = {pr.n_targets for pr in prims}
        if len(nt) > 1:
            raise ctx.err(f"all primitives of a mesh need the same number of morph targets, got {sorted(nt)}", ptr)
        w = m.get("weights")
        mw = None
        if w is not None:
            mw = _numbers(ctx, m, "weights", ptr, len(w) if isinstance(w, list) else -1, [])
            if mw.shape[0] != nt.pop():
                raise ctx.err("weights must have one entry per morph target", f"{ptr}/weights")
        extras = m.get("extras") if isinstance(m.get("extras"), dict) else {}
        tn = extras.get("targetNames", []) if isinstance(extras, dict) else []
        tnames = tuple(str(x) for x in tn) if isinstance(tn, list) else ()
        meshes.append(GltfMesh(_get(ctx, m, "name", ptr, "str", f"mesh_{im}"), tuple(prims), mw, tnames))
    return meshes


def _triangles(indices: np.ndarray | None, nv: int, mode: int) -> np.ndarray | None:
    idx = np.arange(nv, dtype=np.int64) if indices is None else indices.astype(np.int64)
    if mode == 4:
        n = idx.size // 3
        return idx[: 3 * n].reshape(n, 3)
    if mode == 5 and idx.size >= 3:  # strip
        i = np.arange(idx.size - 2)
        a, b, c = idx[i], idx[i + 1], idx[i + 2]
        odd = (i % 2) == 1
        return np.stack([a, np.where(odd, c, b), np.where(odd, b, c)], axis=1)
    if mode == 6 and idx.size >= 3:  # fan
        i = np.arange(1, idx.size - 1)
        return np.stack([np.full(i.size, idx[0]), idx[i], idx[i + 1]], axis=1)
    return None


_SINGULAR_RCOND = 1e-12  # smallest / largest singular value of the 3x3 block below this: singular


def _check_ibm(ctx: _Ctx, ibm: np.ndarray, ia: int, skin_ptr: str, singular: dict[int, tuple[int, np.ndarray]]) -> None:
    """Last rows must be (0, 0, 0, 1); singular matrices are recorded (skin index -> joints) for the usage check."""
    row = ibm[:, 3, :]
    bad = np.abs(row - (0.0, 0.0, 0.0, 1.0)).max(axis=1) > 1e-6
    if bad.any():
        k = int(np.argmax(bad))
        raise ctx.err(f"inverse bind matrix {k} has last row {row[k].tolist()}; it must be [0, 0, 0, 1]",
                      f"/accessors/{ia}")
    ibm[:, 3, :] = (0.0, 0.0, 0.0, 1.0)
    sv = np.linalg.svd(ibm[:, :3, :3], compute_uv=False)
    sing = ~(sv[:, -1] > _SINGULAR_RCOND * sv[:, 0])  # also all-zero blocks
    if sing.any():
        singular[int(skin_ptr.rsplit("/", 1)[1])] = (ia, np.nonzero(sing)[0])


def read_skins(ctx: _Ctx, meshes: list[GltfMesh], nodes: list[GltfNode]) -> list[GltfSkin]:
    skins = []
    n_nodes = len(nodes)
    # skin -> (accessor, joints whose inverse bind matrix is singular): an inverse bind matrix is the inverse of
    # the joint's bind transform, so it cannot be singular; where it skins vertices it would collapse them
    singular: dict[int, tuple[int, np.ndarray]] = {}
    for i, s in enumerate(_list(ctx, "skins")):
        ptr = f"/skins/{i}"
        jl = _get(ctx, s, "joints", ptr, "list", required=True)
        if not jl:
            raise ctx.err("a skin needs at least one joint", f"{ptr}/joints")
        for k, j in enumerate(jl):
            if not isinstance(j, int) or isinstance(j, bool) or not 0 <= j < n_nodes:
                raise ctx.err(f"joint must be a node index in [0, {n_nodes}), got {j!r}", f"{ptr}/joints/{k}")
        joints = np.array(jl, dtype=np.int64)
        if np.unique(joints).size != joints.size:
            raise ctx.err("a joint is listed twice", f"{ptr}/joints")
        ia = _index(ctx, s, "inverseBindMatrices", ptr, "accessors")
        if ia is None:
            ibm = np.broadcast_to(np.eye(4), (joints.size, 4, 4)).copy()
        else:
            flat = read_accessor(ctx, ia, "inverseBindMatrices")
            if flat.shape[0] < joints.size:
                raise ctx.err(f"inverseBindMatrices has {flat.shape[0]} matrices for {joints.size} joints",
                              f"{ptr}/inverseBindMatrices")
            ibm = flat[: joints.size].reshape(-1, 4, 4).copy()
            _check_ibm(ctx, ibm, ia, ptr, singular)
        joints.flags.writeable = False
        ibm.flags.writeable = False
        skins.append(GltfSkin(_get(ctx, s, "name", ptr, "str", f"skin_{i}"), joints, ibm,
                              _index(ctx, s, "skeleton", ptr, "nodes")))
    # joint indices of every skinned primitive must stay inside its skin
    for ni, nd in enumerate(nodes):
        if nd.skin is None or nd.mesh is None:
            continue
        nj = skins[nd.skin].joints.size
        for ip, pr in enumerate(meshes[nd.mesh].primitives):
            if pr.joints is not None and pr.joints.size and int(pr.joints.max()) >= nj:
                raise ctx.err(
                    f"joint index {int(pr.joints.max())} is beyond skin {nd.skin} ({nj} joints), used by node {ni}",
                    f"/meshes/{nd.mesh}/primitives/{ip}/attributes/JOINTS_0",
                )
            if nd.skin in singular and pr.joints is not None and pr.weights is not None:
                ia, bad = singular[nd.skin]
                used = np.isin(pr.joints, bad) & (pr.weights > 0)
                if used.any():
                    v, c = (int(x) for x in np.argwhere(used)[0])
                    k = int(pr.joints[v, c])
                    raise ctx.err(
                        f"inverse bind matrix {k} (joint node {int(skins[nd.skin].joints[k])}) of skin {nd.skin} is "
                        f"singular, and vertex {v} of mesh {nd.mesh} primitive {ip} has weight "
                        f"{float(pr.weights[v, c]):.6g} on it", f"/accessors/{ia}")
    for si, (ia, bad) in singular.items():
        ctx.warn(f"{bad.size} singular inverse bind matrices (first: joint {int(bad[0])}, node "
                 f"{int(skins[si].joints[int(bad[0])])}); no vertex is weighted to them, so they skin nothing",
                 f"/accessors/{ia}")
    return skins


_PATHS = {"translation": 3, "rotation": 4, "scale": 3, "weights": -1}


def read_animations(ctx: _Ctx, nodes: list[GltfNode], meshes: list[GltfMesh],
                    counts: dict[str, int] | None = None) -> list[GltfAnimation]:
    out = []
    for ia, a in enumerate(_list(ctx, "animations")):
        ptr = f"/animations/{ia}"
        raw_s = _get(ctx, a, "samplers", ptr, "list", required=True)
        raw_c = _get(ctx, a, "channels", ptr, "list", required=True)
        # which path each sampler serves (its output layout depends on it)
        uses: dict[int, tuple[str, int]] = {}
        targets: dict[tuple[int, str], int] = {}  # (node, path) -> the channel that animates it
        channels = []
        pointers: list[GltfPointerChannel] = []
        for ic, c in enumerate(raw_c):
            cp = f"{ptr}/channels/{ic}"
            si = _get(ctx, c, "sampler", cp, "int", required=True)
            if si >= len(raw_s):
                raise ctx.err(f"sampler {si} but the animation has {len(raw_s)}", f"{cp}/sampler")
            tgt = _get(ctx, c, "target", cp, "dict", required=True)
            path = _get(ctx, tgt, "path", f"{cp}/target", "str", required=True)
            node = _get(ctx, tgt, "node", f"{cp}/target", "int")
            if path == "pointer":  # KHR_animation_pointer
                tp = f"{cp}/target/extensions/{POINTER}"
                ext = _get(ctx, _get(ctx, tgt, "extensions", f"{cp}/target", "dict", {}), POINTER,
                           f"{cp}/target/extensions", "dict", required=True)
                pointer = _get(ctx, ext, "pointer", tp, "str")
                if pointer is None:
                    ctx.warn("an animation pointer without 'pointer'; channel skipped", tp)
                    continue
                kind, idx, node_path, width = resolve_pointer(ctx, pointer, f"{tp}/pointer", len(nodes),
                                                              counts or {})
                if kind == "unknown":
                    ctx.warn(f"animation pointer {pointer!r} is not one animkit reads; channel skipped", tp)
                    continue
                if kind == "pointer":
                    if si in uses and uses[si] != ("pointer", width):
                        raise ctx.err(f"sampler {si} drives both {uses[si][0]} and {pointer}", cp)
                    uses[si] = ("pointer", width)
                    pointers.append(GltfPointerChannel(si, pointer))
                    continue
                assert node_path is not None
                path, node = node_path, idx  # a node TRS / weights pointer: an ordinary channel
            elif path not in _PATHS:
                raise ctx.err(f"path must be one of {list(_PATHS)}, got {path!r}", f"{cp}/target/path")
            if node is None:
                continue  # allowed by the spec (extensions); nothing to animate
            if node >= len(nodes):
                raise ctx.err(f"node {node} but the file has {len(nodes)}", f"{cp}/target/node")
            if nodes[node].matrix is not None:
                raise ctx.err(f"node {node} has a matrix and cannot be animated", f"{cp}/target/node")
            if path == "weights":
                mi = nodes[node].mesh
                if mi is None:
                    raise ctx.err(f"weights target node {node} has no mesh", f"{cp}/target")
                width = meshes[mi].primitives[0].n_targets
                if width == 0:
                    raise ctx.err(f"weights target mesh {mi} has no morph targets", f"{cp}/target")
            else:
                width = _PATHS[path]
            if (node, path) in targets:
                # glTF 2.0 "Animations": within one animation each target (node, path) MUST NOT be used more than
                # once; readers disagree on which channel wins
                raise ctx.err(f"channels {targets[node, path]} and {ic} both animate {path} of node {node}; an "
                              "animation may animate a node's property only once", f"{cp}/target")
            targets[node, path] = ic
            if si in uses and uses[si] != (path, width):
                raise ctx.err(f"sampler {si} drives both {uses[si][0]} and {path}", cp)
            uses[si] = (path, width)
            channels.append(GltfChannel(si, node, path))
        samplers = []
        for si, s in enumerate(raw_s):
            sp = f"{ptr}/samplers/{si}"
            interp = _get(ctx, s, "interpolation", sp, "str", "LINEAR")
            if interp not in ("LINEAR", "STEP", "CUBICSPLINE"):
                raise ctx.err(f"interpolation must be LINEAR, STEP or CUBICSPLINE, got {interp!r}",
                              f"{sp}/interpolation")
            ii = _index(ctx, s, "input", sp, "accessors", required=True)
            io_ = _index(ctx, s, "output", sp, "accessors", required=True)
            assert ii is not None and io_ is not None
            t = read_accessor(ctx, ii, "input")[:, 0]
            if (np.diff(t) <= 0).any():
                k = int(np.argmax(np.diff(t) <= 0)) + 1
                raise ctx.err(f"key times must increase strictly; input[{k}]={t[k]} after {t[k - 1]}",
                              f"/accessors/{ii}")
            if t[0] < 0:
                raise ctx.err(f"key times must be >= 0, got {t[0]}", f"/accessors/{ii}")
            path, width = uses.get(si, ("", 0))
            if not path:
                samplers.append(GltfSampler(t, np.zeros((t.size, 0)), interp))
                continue
            vals = read_accessor(ctx, io_, path)
            flat = vals.reshape(-1)
            k = t.size
            per = 3 if interp == "CUBICSPLINE" else 1
            if interp == "CUBICSPLINE" and k < 2:
                raise ctx.err("CUBICSPLINE needs at least 2 keys", f"/accessors/{ii}")
            if flat.size != per * k * width:
                raise ctx.err(
                    f"output has {flat.size} numbers; {interp} {path} with {k} keys needs {per * k * width}",
                    f"/accessors/{io_}",
                )
            blocks = flat.reshape(k, per, width).copy()
            if path == "rotation":
                if interp == "CUBICSPLINE":
                    blocks[:, 1] = _normalize_quats(ctx, blocks[:, 1], f"/accessors/{io_}")
                else:
                    blocks[:, 0] = _normalize_quats(ctx, blocks[:, 0], f"/accessors/{io_}")
            for b in (t,):
                b.flags.writeable = False
            if interp == "CUBICSPLINE":
                a_, v_, b_ = (np.ascontiguousarray(blocks[:, i]) for i in range(3))
                for x in (a_, v_, b_):
                    x.flags.writeable = False
                samplers.append(GltfSampler(t, v_, interp, a_, b_))
            else:
                v_ = np.ascontiguousarray(blocks[:, 0])
                v_.flags.writeable = False
                samplers.append(GltfSampler(t, v_, interp))
        out.append(GltfAnimation(_get(ctx, a, "name", ptr, "str", f"animation_{ia}"), tuple(channels),
                                 tuple(samplers), tuple(pointers)))
    return out


# ------------------------------------------------------------------------------------------------ top level


def read_document(
    source: str | os.PathLike[str] | bytes,
    *,
    max_depth: int = DEFAULT_MAX_DEPTH,
    folder: str | os.PathLike[str] | None = None,
) -> GltfDocument:
    """Parse and validate a ``.glb`` / ``.gltf`` file (or its bytes) into a :class:`GltfDocument`."""
    # The reader makes many small acyclic objects (JSON dicts, one node record per node): the cyclic garbage
    # collector would walk the whole heap again and again meanwhile (measured: 30-40% of reading a 100k-node file,
    # more when the caller's heap is big) and finds nothing.  Paused for the read, restored after.
    was_enabled = gc.isenabled()
    gc.disable()
    try:
        return _read_document(source, max_depth=max_depth, folder=folder)
    finally:
        if was_enabled:
            gc.enable()


def _read_document(
    source: str | os.PathLike[str] | bytes,
    *,
    max_depth: int,
    folder: str | os.PathLike[str] | None,
) -> GltfDocument:
    path: Path | None = None
    if isinstance(source, (bytes, bytearray, memoryview)):
        data = bytes(source)
        base = None if folder is None else Path(folder)
    else:
        path = Path(os.fspath(source))
        with open(path, "rb") as fh:
            data = fh.read()
        base = path.parent if folder is None else Path(folder)
    bin_chunk = None
    looks_json = data.lstrip(b"\xef\xbb\xbf \t\r\n")[:1] in (b"{", b"[")
    if data[:4] == b"glTF" or (path is not None and path.suffix.lower() == ".glb") or (path is None and not looks_json):
        json_bytes, bin_chunk = split_glb(data, path)
        doc = parse_json(json_bytes, path, 20)
    else:
        if not data:
            raise InputFileError("the file is empty", path, offset=0)
        doc = parse_json(data, path)
    ctx = _Ctx(path, max_depth)
    ctx.doc = doc
    asset = _get(ctx, doc, "asset", "", "dict", required=True)
    ver = _get(ctx, asset, "version", "/asset", "str", required=True)
    if not re.match(r"^2\.\d+$", ver):
        raise ctx.err(f"asset.version must be 2.x, got {ver!r}", "/asset/version")
    req = _get(ctx, doc, "extensionsRequired", "", "list", [])
    for i, e in enumerate(req):
        if not isinstance(e, str) or not e.startswith(_HARMLESS_PREFIXES):
            raise ctx.err(f"required extension {e!r} is not supported by animkit", f"/extensionsRequired/{i}")
    load_buffers(ctx, bin_chunk, base)
    ctx.budget = _MORPH_BUDGET_BASE + 4 * (len(data) + sum(len(b) for b in ctx.buffers if b is not None))
    nodes, parents, order = read_nodes(ctx)
    meshes = read_meshes(ctx)
    skins = read_skins(ctx, meshes, nodes)
    props = read_properties(ctx, nodes, base)
    counts = {k: len(props[k]) for k in ("materials", "cameras", "lights")}
    anims = read_animations(ctx, nodes, meshes, counts)
    scenes = []
    for i, sc in enumerate(_list(ctx, "scenes")):
        roots = _get(ctx, sc, "nodes", f"/scenes/{i}", "list", [])
        for k, r in enumerate(roots):
            if not isinstance(r, int) or isinstance(r, bool) or not 0 <= r < len(nodes):
                raise ctx.err(f"scene node must be a node index, got {r!r}", f"/scenes/{i}/nodes/{k}")
            if parents[r] != -1:
                raise ctx.err(f"scene root {r} has a parent ({int(parents[r])})", f"/scenes/{i}/nodes/{k}")
        scenes.append(tuple(int(r) for r in roots))
    scene = _index(ctx, doc, "scene", "", "scenes")
    return GltfDocument(tuple(nodes), tuple(meshes), tuple(skins), tuple(anims), tuple(scenes), scene, order,
                        parents, path, doc, **props)
