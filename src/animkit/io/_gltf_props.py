"""glTF materials, textures, images, cameras, ``KHR_lights_punctual`` lights and ``KHR_animation_pointer``.

Reading (:func:`read_properties`, :func:`resolve_pointer`) keeps what a file has so that a glb -> glb round trip
writes it back (:func:`properties_json`): materials as their JSON objects (with their material and texture
extensions, which only reference textures by index), textures, texture samplers, images (bytes from a buffer view,
a ``data:`` URI or a file beside the model, re-embedded in the BIN chunk), cameras, lights, node ``camera`` /
``light`` / ``extras`` and the root ``extras``.  Extensions that live elsewhere (on meshes, primitives, nodes, the
root) are not kept: :func:`read_properties` names them in one :class:`GltfWarning`.

Animated properties (``KHR_animation_pointer``): pointers to node TRS and morph weights become ordinary channels;
pointers to material factors, light colour / intensity / range / cone angles and camera projection values become
:class:`GltfPointerChannel` s, whose widths (1, 3 or 4 floats) are checked here.
"""

from __future__ import annotations

import base64
import binascii
import re
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ._gltf_access import _Ctx, _get, _index, _list, _numbers, _view, check_uri
from ._gltf_types import GltfCamera, GltfImage, GltfLight, GltfMaterial, GltfNode, GltfTexture

if TYPE_CHECKING:
    from ._gltf_types import GltfDocument

__all__ = ["KEPT_EXTENSIONS", "POINTER_PROPERTIES", "pointer_of", "properties_json", "read_properties",
           "resolve_pointer"]

LIGHTS = "KHR_lights_punctual"
POINTER = "KHR_animation_pointer"
# extensions kept on a round trip: those inside materials and textures (JSON that references textures / images by
# index only, and those indices are kept), lights, animation pointers
KEPT_PREFIXES = ("KHR_materials_", "KHR_texture_", "EXT_texture_", "KHR_lights_punctual", "KHR_animation_pointer")
KEPT_EXTENSIONS = KEPT_PREFIXES
_NOT_KEPT = ("KHR_materials_variants",)  # lives on the root and on primitives

# pointer -> (collection, property words, width); the collection index is the first number of the pointer
_POINTER_RE = re.compile(r"^/(materials|cameras|extensions/KHR_lights_punctual/lights)/(\d+)/(.+)$")
_POINTER_WIDTH: dict[tuple[str, str], int] = {
    ("materials", "pbrMetallicRoughness/baseColorFactor"): 4,
    ("materials", "emissiveFactor"): 3,
    ("materials", "pbrMetallicRoughness/metallicFactor"): 1,
    ("materials", "pbrMetallicRoughness/roughnessFactor"): 1,
    ("materials", "alphaCutoff"): 1,
    ("materials", "normalTexture/scale"): 1,
    ("materials", "occlusionTexture/strength"): 1,
    ("materials", "extensions/KHR_materials_emissive_strength/emissiveStrength"): 1,
    ("lights", "color"): 3,
    ("lights", "intensity"): 1,
    ("lights", "range"): 1,
    ("lights", "spot/innerConeAngle"): 1,
    ("lights", "spot/outerConeAngle"): 1,
    ("cameras", "perspective/yfov"): 1,
    ("cameras", "perspective/znear"): 1,
    ("cameras", "perspective/zfar"): 1,
    ("cameras", "perspective/aspectRatio"): 1,
    ("cameras", "orthographic/xmag"): 1,
    ("cameras", "orthographic/ymag"): 1,
    ("cameras", "orthographic/znear"): 1,
    ("cameras", "orthographic/zfar"): 1,
}
# the grammar's paths (animkit.animation.paths) <-> pointer properties
POINTER_PROPERTIES: dict[tuple[str, str], str] = {
    ("materials", "color"): "pbrMetallicRoughness/baseColorFactor",
    ("materials", "emissive"): "emissiveFactor",
    ("lights", "color"): "color",
    ("lights", "intensity"): "intensity",
    ("cameras", "yfov"): "perspective/yfov",
}
_NODE_RE = re.compile(r"^/nodes/(\d+)/(translation|rotation|scale|weights)$")


def _collection(word: str) -> str:
    return "lights" if word.startswith("extensions/") else word


def pointer_of(family: str, index: int, prop: str) -> str:
    """The JSON pointer of grammar property ``prop`` of item ``index`` of ``family`` (see POINTER_PROPERTIES)."""
    where = {"materials": "/materials", "cameras": "/cameras", "lights": f"/extensions/{LIGHTS}/lights"}[family]
    return f"{where}/{index}/{POINTER_PROPERTIES[(family, prop)]}"


def resolve_pointer(ctx: _Ctx, pointer: str, ptr: str, n_nodes: int, counts: dict[str, int]
                    ) -> tuple[str, int, str | None, int]:
    """Check a ``KHR_animation_pointer`` pointer.

    Returns ``("node", node, path, 0)`` for node TRS / weights, ``("pointer", index, None, width)`` for a
    material, light or camera property, or ``("unknown", -1, None, 0)`` for a pointer animkit does not model
    (the caller skips the channel with a warning).  Indices beyond their collection are an error.
    """
    m = _NODE_RE.match(pointer)
    if m is not None:
        node = int(m.group(1))
        if node >= n_nodes:
            raise ctx.err(f"pointer {pointer!r} names node {node} but the file has {n_nodes}", ptr)
        return "node", node, m.group(2), 0
    m = _POINTER_RE.match(pointer)
    if m is None:
        return "unknown", -1, None, 0
    coll = _collection(m.group(1))
    width = _POINTER_WIDTH.get((coll, m.group(3)))
    if width is None:
        return "unknown", -1, None, 0
    idx = int(m.group(2))
    if idx >= counts.get(coll, 0):
        raise ctx.err(f"pointer {pointer!r} names {coll[:-1]} {idx} but the file has {counts.get(coll, 0)}", ptr)
    return "pointer", idx, None, width


# ------------------------------------------------------------------------------------------------- reading


def _extension_names(obj: Any, out: set[str]) -> None:
    """Every key of every ``extensions`` object inside ``obj`` (recursively)."""
    stack = [obj]
    while stack:
        o = stack.pop()
        if isinstance(o, dict):
            ext = o.get("extensions")
            if isinstance(ext, dict):
                out.update(str(k) for k in ext)
            stack.extend(o.values())
        elif isinstance(o, list):
            stack.extend(o)


def _sniff_mime(data: bytes, uri: str | None) -> str | None:
    if data[:8] == b"\x89PNG\r\n\x1a\n":
        return "image/png"
    if data[:3] == b"\xff\xd8\xff":
        return "image/jpeg"
    if data[:4] == b"RIFF" and data[8:12] == b"WEBP":
        return "image/webp"
    if data[:12] == b"\xabKTX 20\xbb\r\n\x1a\n":
        return "image/ktx2"
    if uri:
        suffix = Path(uri.split("?")[0]).suffix.lower()
        return {".png": "image/png", ".jpg": "image/jpeg", ".jpeg": "image/jpeg", ".webp": "image/webp",
                ".ktx2": "image/ktx2"}.get(suffix)
    return None


def _image(ctx: _Ctx, im: dict[str, Any], ptr: str, folder: Path | None) -> GltfImage:
    name = _get(ctx, im, "name", ptr, "str", "")
    mime = _get(ctx, im, "mimeType", ptr, "str")
    uri = _get(ctx, im, "uri", ptr, "str")
    iv = _index(ctx, im, "bufferView", ptr, "bufferViews")
    if (uri is None) == (iv is None):
        raise ctx.err("an image needs exactly one of uri and bufferView", ptr)
    if iv is not None:
        if mime is None:
            raise ctx.err("an image in a bufferView needs a mimeType", ptr)
        buf, off, length, _ = _view(ctx, iv)
        data = bytes(buf[off:off + length])
    else:
        assert uri is not None
        if uri.startswith("data:"):
            m = re.match(r"^data:([^,;]*)(;base64)?,", uri)
            if m is None or m.group(2) is None:
                raise ctx.err("image data: URIs must be base64 encoded", f"{ptr}/uri")
            try:
                data = base64.b64decode(uri[m.end():], validate=True)
            except (binascii.Error, ValueError) as e:
                raise ctx.err(f"bad base64 in the image data: URI ({e})", f"{ptr}/uri") from e
            mime = mime or m.group(1) or None
        else:
            target = check_uri(uri, folder, ctx.path, f"{ptr}/uri")
            try:
                data = target.read_bytes()
            except OSError as e:
                raise ctx.err(f"cannot read image {uri!r}: {e.strerror}", f"{ptr}/uri") from e
    mime = mime or _sniff_mime(data, uri)
    if mime is None:
        raise ctx.err("cannot tell the image's type (no mimeType; not PNG, JPEG, WebP or KTX2)", ptr)
    keep = {k: v for k, v in im.items() if k in ("extras", "extensions")}
    return GltfImage(name, mime, data, keep)


def _factor(ctx: _Ctx, obj: Any, key: str, ptr: str, n: int, default: list[float]) -> np.ndarray:
    v = _numbers(ctx, obj, key, ptr, n, default)
    v.flags.writeable = False
    return v


def _material(ctx: _Ctx, m: dict[str, Any], i: int, n_textures: int) -> GltfMaterial:
    ptr = f"/materials/{i}"
    name = _get(ctx, m, "name", ptr, "str", f"material_{i}")
    pbr = _get(ctx, m, "pbrMetallicRoughness", ptr, "dict", {})
    base = _factor(ctx, pbr, "baseColorFactor", f"{ptr}/pbrMetallicRoughness", 4, [1.0, 1.0, 1.0, 1.0])
    emissive = _factor(ctx, m, "emissiveFactor", ptr, 3, [0.0, 0.0, 0.0])
    # every texture reference (any "index" inside a textureInfo) must name a texture
    stack: list[tuple[Any, str]] = [(m, ptr)]
    while stack:
        o, p = stack.pop()
        if isinstance(o, dict):
            if p != ptr and "index" in o and (p.endswith("Texture") or "texture" in p.rsplit("/", 1)[-1].lower()):
                k = o["index"]
                if not isinstance(k, int) or isinstance(k, bool) or not 0 <= k < n_textures:
                    raise ctx.err(f"texture index must be in [0, {n_textures}), got {k!r:.40}", f"{p}/index")
            stack.extend((v, f"{p}/{k}") for k, v in o.items())
        elif isinstance(o, list):
            stack.extend((v, f"{p}/{k}") for k, v in enumerate(o))
    return GltfMaterial(name, base, emissive, m)


def _camera(ctx: _Ctx, c: dict[str, Any], i: int) -> GltfCamera:
    ptr = f"/cameras/{i}"
    name = _get(ctx, c, "name", ptr, "str", f"camera_{i}")
    kind = _get(ctx, c, "type", ptr, "str", required=True)
    if kind not in ("perspective", "orthographic"):
        raise ctx.err(f"type must be 'perspective' or 'orthographic', got {kind!r:.40}", f"{ptr}/type")
    d = _get(ctx, c, kind, ptr, "dict", required=True)
    p = f"{ptr}/{kind}"
    extras = c.get("extras")
    if kind == "perspective":
        yfov = _get(ctx, d, "yfov", p, "num", required=True)
        znear = _get(ctx, d, "znear", p, "num", required=True)
        zfar = _get(ctx, d, "zfar", p, "num")
        aspect = _get(ctx, d, "aspectRatio", p, "num")
        if yfov <= 0 or znear <= 0 or (zfar is not None and zfar <= znear) or (aspect is not None and aspect <= 0):
            raise ctx.err("perspective needs yfov > 0, znear > 0, zfar > znear, aspectRatio > 0", p)
        return GltfCamera(name, kind, float(yfov), None if aspect is None else float(aspect), float(znear),
                          None if zfar is None else float(zfar), extras=extras)
    xmag = _get(ctx, d, "xmag", p, "num", required=True)
    ymag = _get(ctx, d, "ymag", p, "num", required=True)
    znear = _get(ctx, d, "znear", p, "num", required=True)
    zfar = _get(ctx, d, "zfar", p, "num", required=True)
    if znear < 0 or zfar <= znear:
        raise ctx.err("orthographic needs znear >= 0 and zfar > znear", p)
    return GltfCamera(name, kind, 0.8, None, float(znear), float(zfar), float(xmag), float(ymag), extras)


def _light(ctx: _Ctx, lt: Any, i: int) -> GltfLight:
    ptr = f"/extensions/{LIGHTS}/lights/{i}"
    if not isinstance(lt, dict):
        raise ctx.err("a light must be an object", ptr)
    name = _get(ctx, lt, "name", ptr, "str", f"light_{i}")
    kind = _get(ctx, lt, "type", ptr, "str", required=True)
    if kind not in ("directional", "point", "spot"):
        raise ctx.err(f"type must be directional, point or spot, got {kind!r:.40}", f"{ptr}/type")
    color = _factor(ctx, lt, "color", ptr, 3, [1.0, 1.0, 1.0])
    intensity = float(_get(ctx, lt, "intensity", ptr, "num", 1.0))
    rng = _get(ctx, lt, "range", ptr, "num")
    if rng is not None and rng <= 0:
        raise ctx.err(f"range must be > 0, got {rng}", f"{ptr}/range")
    inner, outer = 0.0, float(np.pi / 4)
    if kind == "spot":
        spot = _get(ctx, lt, "spot", ptr, "dict", {})
        inner = float(_get(ctx, spot, "innerConeAngle", f"{ptr}/spot", "num", 0.0))
        outer = float(_get(ctx, spot, "outerConeAngle", f"{ptr}/spot", "num", np.pi / 4))
        if not 0 <= inner < outer <= np.pi / 2:
            raise ctx.err("spot cone angles need 0 <= inner < outer <= pi/2", f"{ptr}/spot")
    return GltfLight(name, kind, color, intensity, None if rng is None else float(rng), inner, outer,
                     lt.get("extras"))


def read_properties(ctx: _Ctx, nodes: list[GltfNode], folder: Path | None) -> dict[str, Any]:
    """Materials, textures, images, texture samplers, cameras, lights, node camera / light / extras.

    Returns the :class:`GltfDocument` fields as a dict (``nodes`` updated in place in the list).  Warns once
    (:class:`GltfWarning`) naming the extensions of ``extensionsUsed`` that are not kept.
    """
    doc = ctx.doc
    textures_raw = _list(ctx, "textures")
    materials = tuple(_material(ctx, m, i, len(textures_raw)) for i, m in enumerate(_list(ctx, "materials")))
    samplers_raw = _list(ctx, "samplers")
    for i, s in enumerate(samplers_raw):
        for key in ("magFilter", "minFilter", "wrapS", "wrapT"):
            _get(ctx, s, key, f"/samplers/{i}", "int")
    images = tuple(_image(ctx, im, f"/images/{i}", folder) for i, im in enumerate(_list(ctx, "images")))
    textures = []
    for i, t in enumerate(textures_raw):
        ptr = f"/textures/{i}"
        src = _index(ctx, t, "source", ptr, "images")
        smp = _index(ctx, t, "sampler", ptr, "samplers")
        ext = t.get("extensions")
        if isinstance(ext, dict):  # EXT_texture_webp, KHR_texture_basisu, ...: their "source" is an image too
            for name, e in ext.items():
                if isinstance(e, dict) and "source" in e:
                    _index(ctx, e, "source", f"{ptr}/extensions/{name}", "images")
        textures.append(GltfTexture(_get(ctx, t, "name", ptr, "str", ""), src, smp, t))
    cameras = tuple(_camera(ctx, c, i) for i, c in enumerate(_list(ctx, "cameras")))
    root_ext = _get(ctx, doc, "extensions", "", "dict", {})
    lights_obj = root_ext.get(LIGHTS, {}) if isinstance(root_ext, dict) else {}
    lights_raw = lights_obj.get("lights", []) if isinstance(lights_obj, dict) else None
    if not isinstance(lights_raw, list):
        raise ctx.err("lights must be an array", f"/extensions/{LIGHTS}/lights")
    lights = tuple(_light(ctx, lt, i) for i, lt in enumerate(lights_raw))
    raw_nodes = _list(ctx, "nodes")
    for i, nd in enumerate(raw_nodes):
        if not ("camera" in nd or "extensions" in nd or "extras" in nd):
            continue
        ptr = f"/nodes/{i}"
        cam = _index(ctx, nd, "camera", ptr, "cameras")
        light = None
        ext = _get(ctx, nd, "extensions", ptr, "dict", {})
        if LIGHTS in ext:
            le = ext[LIGHTS]
            light = _get(ctx, le, "light", f"{ptr}/extensions/{LIGHTS}", "int", required=True)
            if light >= len(lights):
                raise ctx.err(f"light={light} but the file has {len(lights)} lights",
                              f"{ptr}/extensions/{LIGHTS}/light")
        nodes[i] = replace(nodes[i], camera=cam, light=light, extras=nd.get("extras"))
    # which extensions survive a round trip
    kept: set[str] = set()
    _extension_names(list(_list(ctx, "materials")) + list(textures_raw), kept)
    if lights:
        kept.add(LIGHTS)
    kept = {k for k in kept if k.startswith(KEPT_PREFIXES) and k not in _NOT_KEPT}
    used = _get(ctx, doc, "extensionsUsed", "", "list", [])
    # an extension of a kept kind that nothing uses is not lost; VRMC_springBone is read by load_scene
    dropped = sorted({u for u in used if isinstance(u, str) and not (u.startswith(KEPT_PREFIXES) and
                                                                      u not in _NOT_KEPT)} - {"VRMC_springBone"})
    if dropped:
        ctx.warn(f"extensions not kept when the document is written again: {', '.join(dropped)}", "/extensionsUsed")
    kept.add(POINTER)  # written only when an animation has pointer channels
    required = tuple(sorted(str(r) for r in _get(ctx, doc, "extensionsRequired", "", "list", [])
                            if isinstance(r, str) and r in kept))
    return {"materials": materials, "textures": tuple(textures), "images": images,
            "texture_samplers": tuple(dict(s) for s in samplers_raw), "cameras": cameras, "lights": lights,
            "extensions_required": required, "extras": doc.get("extras")}


# ------------------------------------------------------------------------------------------------- writing


def _num(x: Any) -> float:
    return float(x)


def _camera_json(c: GltfCamera) -> dict[str, Any]:
    out: dict[str, Any] = {"type": c.type}
    if c.name:
        out["name"] = c.name
    if c.type == "perspective":
        p: dict[str, Any] = {"yfov": _num(c.yfov), "znear": _num(c.znear)}
        if c.zfar is not None:
            p["zfar"] = _num(c.zfar)
        if c.aspect_ratio is not None:
            p["aspectRatio"] = _num(c.aspect_ratio)
        out["perspective"] = p
    else:
        out["orthographic"] = {"xmag": _num(c.xmag), "ymag": _num(c.ymag), "znear": _num(c.znear),
                               "zfar": _num(c.zfar if c.zfar is not None else c.znear + 1.0)}
    if c.extras is not None:
        out["extras"] = c.extras
    return out


def _light_json(lt: GltfLight) -> dict[str, Any]:
    out: dict[str, Any] = {"type": lt.type}
    if lt.name:
        out["name"] = lt.name
    if np.any(np.asarray(lt.color) != 1.0):
        out["color"] = [_num(x) for x in lt.color]
    if lt.intensity != 1.0:
        out["intensity"] = _num(lt.intensity)
    if lt.range is not None and lt.type != "directional":
        out["range"] = _num(lt.range)
    if lt.type == "spot":
        out["spot"] = {"innerConeAngle": _num(lt.inner_cone_angle), "outerConeAngle": _num(lt.outer_cone_angle)}
    if lt.extras is not None:
        out["extras"] = lt.extras
    return out


def _material_json(m: GltfMaterial) -> dict[str, Any]:
    import copy

    out = copy.deepcopy(m.json)
    out["name"] = m.name
    pbr = out.setdefault("pbrMetallicRoughness", {})
    base = [_num(x) for x in m.base_color]
    if base != [1.0, 1.0, 1.0, 1.0]:
        pbr["baseColorFactor"] = base
    else:
        pbr.pop("baseColorFactor", None)
    if not pbr:
        out.pop("pbrMetallicRoughness")
    em = [_num(x) for x in m.emissive]
    if em != [0.0, 0.0, 0.0]:
        out["emissiveFactor"] = em
    else:
        out.pop("emissiveFactor", None)
    return out


def properties_json(doc: GltfDocument, view: Any) -> tuple[dict[str, Any], set[str]]:
    """The top-level JSON of the document's materials, textures, samplers, images, cameras and lights.

    ``view(data: bytes) -> int`` stores image bytes in the BIN chunk and returns the buffer view.  Returns (the
    top-level members to add, the extension names they use).
    """
    out: dict[str, Any] = {}
    used: set[str] = set()
    if doc.materials:
        out["materials"] = [_material_json(m) for m in doc.materials]
    if doc.textures:
        out["textures"] = []
        for t in doc.textures:
            tj = {k: v for k, v in t.json.items() if k not in ("source", "sampler", "name")}
            if t.name:
                tj["name"] = t.name
            if t.source is not None:
                tj["source"] = t.source
            if t.sampler is not None:
                tj["sampler"] = t.sampler
            out["textures"].append(tj)
    if doc.texture_samplers:
        out["samplers"] = [dict(s) for s in doc.texture_samplers]
    if doc.images:
        out["images"] = []
        for im in doc.images:
            ij: dict[str, Any] = dict(im.json)
            if im.name:
                ij["name"] = im.name
            ij["mimeType"] = im.mime_type
            ij["bufferView"] = view(im.data)
            out["images"].append(ij)
    if doc.cameras:
        out["cameras"] = [_camera_json(c) for c in doc.cameras]
    for key in ("materials", "textures", "images", "samplers"):
        _extension_names(out.get(key, []), used)
    if doc.lights:
        used.add(LIGHTS)
    used = {u for u in used if u.startswith(KEPT_PREFIXES) and u not in _NOT_KEPT}
    return out, used


def lights_json(doc: GltfDocument) -> dict[str, Any] | None:
    """The root ``KHR_lights_punctual`` extension object, or None without lights."""
    if not doc.lights:
        return None
    return {"lights": [_light_json(lt) for lt in doc.lights]}
