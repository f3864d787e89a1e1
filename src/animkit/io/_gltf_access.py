"""The reading context and typed field access shared by the glTF readers (:mod:`._gltf_read` for the document,
:mod:`._gltf_props` for materials, cameras, lights and animation pointers).

:class:`_Ctx` carries the file's path, its JSON, its buffers and the decoded-bytes budget; every accessor raises an
:class:`~animkit.errors.InputFileError` with the JSON pointer of the field at fault.
"""

from __future__ import annotations

import math
import re
import urllib.parse
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import AnimkitWarning, InputFileError

__all__ = ["GltfWarning", "check_uri"]


class GltfWarning(AnimkitWarning):
    """A glTF file had a recoverable problem that animkit repaired (normalized quaternion, renormalized weights)."""


_MORPH_BUDGET_BASE = 16 << 20  # plus 4x the input size (float32 -> float64 positions and normals)


class _Ctx:
    def __init__(self, path: Path | None, max_depth: int) -> None:
        self.path = path
        self.max_depth = max_depth
        self.buffers: list[bytes | None] = []
        self.doc: dict[str, Any] = {}
        self.cache: dict[int, np.ndarray] = {}
        self.lists: dict[str, list[Any]] = {}
        # bytes that decoded data built from shared accessors may take (morph target stacks): repeated references
        # to one accessor would otherwise amplify a small file into gigabytes; set from the input size
        self.budget = _MORPH_BUDGET_BASE

    def err(self, msg: str, pointer: str | None = None, offset: int | None = None) -> InputFileError:
        return InputFileError(msg, self.path, offset=offset, pointer=pointer)

    def charge(self, n_bytes: int, what: str, pointer: str) -> None:
        """Take ``n_bytes`` of per-primitive decoded data from the budget (refuse when it would run out)."""
        if n_bytes > self.budget:
            raise self.err(f"{what} would decode to {n_bytes / 2**20:.1f} MiB, more than the "
                           f"{self.budget / 2**20:.1f} MiB left of what this file's size allows (repeated "
                           "accessor references?)", pointer)
        self.budget -= n_bytes

    def warn(self, msg: str, pointer: str) -> None:
        warnings.warn(f"{self.path or '<input>'} at {pointer}: {msg}", GltfWarning, stacklevel=4)


_KINDS: dict[str, type] = {"str": str, "list": list, "dict": dict, "bool": bool}


def _get(ctx: _Ctx, obj: Any, key: str, ptr: str, kind: str, default: Any = None, required: bool = False) -> Any:
    """Typed field access: kind is 'int' (>= 0), 'num', 'str', 'list', 'dict', 'bool'."""
    if not isinstance(obj, dict):
        raise ctx.err(f"expected an object, got {type(obj).__name__}", ptr)
    if key not in obj:
        if required:
            raise ctx.err(f"required field {key!r} is missing", ptr)
        return default
    v = obj[key]
    if kind == "int":
        ok = isinstance(v, int) and not isinstance(v, bool) and v >= 0
    elif kind == "num":
        ok = isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
    else:
        ok = isinstance(v, _KINDS[kind])
    if not ok:
        want = {"int": "a non-negative integer", "num": "a finite number"}.get(kind, f"a {kind}")
        p = f"{ptr}/{key}"
        raise ctx.err(f"{key} must be {want}, got {v!r:.60}", p)
    return v


def _index(ctx: _Ctx, obj: Any, key: str, ptr: str, target: str, required: bool = False) -> int | None:
    v = _get(ctx, obj, key, ptr, "int", required=required)
    if v is None:
        return None
    n = len(_list(ctx, target))
    if v >= n:
        raise ctx.err(f"{key}={v} but the file has {n} {target}", f"{ptr}/{key}")
    return int(v)


def _numbers(ctx: _Ctx, obj: Any, key: str, ptr: str, n: int, default: list[float]) -> np.ndarray:
    v = _get(ctx, obj, key, ptr, "list", default=None)
    if v is None:
        return np.array(default, dtype=float)
    if len(v) != n or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v):
        raise ctx.err(f"{key} must be {n} numbers, got {v!r:.80}", f"{ptr}/{key}")
    a = np.array(v, dtype=float)
    if not np.isfinite(a).all():
        raise ctx.err(f"{key} must be finite, got {v!r:.80}", f"{ptr}/{key}")
    return a


def _list(ctx: _Ctx, key: str) -> list[Any]:
    if key in ctx.lists:
        return ctx.lists[key]
    v = ctx.doc.get(key, [])
    if not isinstance(v, list):
        raise ctx.err(f"{key} must be an array", f"/{key}")
    for i, item in enumerate(v):
        if not isinstance(item, dict):
            raise ctx.err(f"{key}[{i}] must be an object", f"/{key}/{i}")
    ctx.lists[key] = v
    return v


def check_uri(uri: str, folder: Path | None, path: Path | None, ptr: str) -> Path:
    """Resolve a relative URI inside ``folder``; refuse schemes, absolute paths, ``..`` and symlink escapes."""

    def err(msg: str) -> InputFileError:
        return InputFileError(f"refused URI {uri!r:.80}: {msg}", path, pointer=ptr)

    if folder is None:
        raise err("external files need a file path (the document was read from bytes)")
    if re.match(r"^[A-Za-z][A-Za-z0-9+.\-]*:", uri):
        raise err("URIs with a scheme (file:, http:, ...) are not read; use a relative path")
    decoded = urllib.parse.unquote(uri)
    if "\x00" in decoded:
        raise err("NUL byte in path")
    if decoded.startswith(("/", "\\")) or re.match(r"^[A-Za-z]:", decoded) or uri.startswith("//"):
        raise err("absolute paths are not read")
    parts = re.split(r"[/\\]", decoded)
    if any(p == ".." for p in parts):
        raise err("'..' would leave the model's folder")
    base = folder.resolve()
    target = (base / decoded).resolve()
    try:
        target.relative_to(base)
    except ValueError:
        raise err(f"it resolves to {target}, outside {base} (symlink?)") from None
    return target


def _view(ctx: _Ctx, iv: int) -> tuple[bytes, int, int, int | None]:
    """(buffer, byteOffset, byteLength, byteStride) of buffer view ``iv``, checked to lie inside its buffer."""
    views = _list(ctx, "bufferViews")
    ptr = f"/bufferViews/{iv}"
    v = views[iv]
    ib = _index(ctx, v, "buffer", ptr, "buffers", required=True)
    assert ib is not None
    off = _get(ctx, v, "byteOffset", ptr, "int", 0)
    length = _get(ctx, v, "byteLength", ptr, "int", required=True)
    stride = _get(ctx, v, "byteStride", ptr, "int")
    if stride is not None and not (4 <= stride <= 252 and stride % 4 == 0):
        raise ctx.err(f"byteStride must be a multiple of 4 in [4, 252], got {stride}", f"{ptr}/byteStride")
    blen = _get(ctx, _list(ctx, "buffers")[ib], "byteLength", f"/buffers/{ib}", "int")
    if off + length > blen:
        raise ctx.err(f"view [{off}, {off + length}) runs past buffer {ib} ({blen} bytes)", ptr)
    buf = ctx.buffers[ib]
    assert buf is not None
    return buf, off, length, stride
