"""JSON rig files: the lecture (Scotty3D) rig, human-readable, angles in degrees.

Format::

    {"base": [0, 0, 0],
     "bones": [{"name": "upper_arm", "parent": null, "extent": [0, 1, 0], "roll": 0, "radius": 0.25,
                "joint": "ball", "limits": {"x": [-90, 90], "y": [-45, 45], "z": [0, 150]}},
               {"name": "forearm", "parent": "upper_arm", "extent": [0, 1, 0], "joint": "hinge", "axis": "x",
                "limits": {"x": [0, 150]}}]}

* ``base`` (optional, default 0): where every root starts.  ``bones`` (required) parents first; ``parent`` is a
  bone name or null.  ``extent`` (required) is base to tip in the parent's bone frame; ``roll`` degrees
  (default 0); ``radius`` capsule radius (default 0.5); ``joint`` one of ball / hinge / piston / fixed (default
  ball); ``axis`` (hinge / piston) ``"x"``, ``"y"``, ``"z"`` or a 3-vector in the bone's axes frame (default x);
  ``limits`` optional, degrees (pistons: length), as ``{"x": [lo, hi], ...}`` or, for hinge / piston, ``[lo, hi]``.
* Optional top-level ``"format": "animkit.rig"`` and ``"version": 1`` are written and checked when present
  (the formats' one naming scheme: ``animkit.rig``, ``animkit.clip``; the older ``"animkit-rig"`` is still
  read).  Unknown keys are reported with a warning (they are probably typos).
* :func:`load_scene` (what :func:`animkit.load` calls for ``.json``) also reads an animkit clip file
  (``"format": "animkit.clip"``, see :func:`animkit.animation.load_clip`) into a Scene with that clip.

Errors are :class:`~animkit.errors.InputFileError` with a JSON pointer (``/bones/2/extent``) or, for JSON
syntax errors, line and column.
"""

from __future__ import annotations

import json
import math
import os
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from .._fileio import atomic_write, read_json
from ..animation.clip import CLIP_FORMAT
from ..errors import AnimkitWarning, InputFileError, InvalidInputError
from ..rig.skeleton import BoneOptionError, Skeleton, check_bone_options, lecture_axes
from .scene import Scene

__all__ = ["dump_rig_json", "load_rig_json", "load_scene", "parse_rig_json", "save_rig_json"]

_BONE_KEYS = {"name", "parent", "extent", "roll", "radius", "joint", "axis", "limits"}
_TOP_KEYS = {"base", "bones", "format", "version", "name"}
RIG_FORMAT = "animkit.rig"
RIG_FORMATS = (RIG_FORMAT, "animkit-rig")  # the name written, and the older one still read
_MAX_BYTES = 64 << 20


def load_rig_json(path: str | os.PathLike[str]) -> Skeleton:
    """Read a JSON rig file into a :class:`Skeleton` (radians inside)."""
    p = Path(path)
    return _from_doc(read_json(p, "JSON rig", max_bytes=_MAX_BYTES), p)


def parse_rig_json(text: str, path: str | os.PathLike[str] | None = None) -> Skeleton:
    """Parse JSON rig text (see the module docstring); ``path`` only labels errors."""
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as err:
        raise InputFileError(f"invalid JSON: {err.msg}", path, err.lineno, err.colno) from err
    return _from_doc(doc, path)


def _fail(msg: str, path: Any, pointer: str) -> InputFileError:
    return InputFileError(msg, path, pointer=pointer)


def _num(v: Any, path: Any, ptr: str, what: str) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise _fail(f"{what} must be a number, got {json.dumps(v)[:40]}", path, ptr)
    f = float(v)
    if not math.isfinite(f):
        raise _fail(f"{what} must be finite, got {v}", path, ptr)
    return f


def _vec3(v: Any, path: Any, ptr: str, what: str) -> list[float]:
    if not isinstance(v, list) or len(v) != 3:
        raise _fail(f"{what} must be a list of 3 numbers, got {json.dumps(v)[:60]}", path, ptr)
    return [_num(x, path, f"{ptr}/{k}", what) for k, x in enumerate(v)]


def _range(v: Any, path: Any, ptr: str, scale: float) -> tuple[float, float]:
    if not isinstance(v, list) or len(v) != 2:
        raise _fail(f"a limit must be [lower, upper], got {json.dumps(v)[:60]}", path, ptr)
    lo = _num(v[0], path, ptr + "/0", "lower limit") * scale
    hi = _num(v[1], path, ptr + "/1", "upper limit") * scale
    if lo > hi:
        raise _fail(f"lower limit {v[0]} is above upper limit {v[1]}", path, ptr)
    return lo, hi


def _from_doc(doc: Any, path: Any) -> Skeleton:
    if not isinstance(doc, dict):
        raise _fail(f"the top level must be an object, got {type(doc).__name__}", path, "")
    for k in doc:
        if k not in _TOP_KEYS:
            warnings.warn(f"{path}: unknown top-level key {k!r} ignored", AnimkitWarning, stacklevel=4)
    if "format" in doc and doc["format"] not in RIG_FORMATS:
        hint = " (a clip file: read it with animkit.animation.load_clip or animkit.load)" if doc[
            "format"] == CLIP_FORMAT else ""
        raise _fail(f"format must be {RIG_FORMAT!r}, got {doc['format']!r}{hint}", path, "/format")
    if "version" in doc and doc["version"] != 1:
        raise _fail(f"unsupported version {doc['version']!r} (this reader knows 1)", path, "/version")
    base = _vec3(doc.get("base", [0, 0, 0]), path, "/base", "base")
    bones = doc.get("bones")
    if not isinstance(bones, list):
        raise _fail("'bones' must be a list of bone objects", path, "/bones")
    names: dict[str, int] = {}
    out = []
    for j, b in enumerate(bones):
        ptr = f"/bones/{j}"
        if not isinstance(b, dict):
            raise _fail(f"a bone must be an object, got {type(b).__name__}", path, ptr)
        for k in b:
            if k not in _BONE_KEYS:
                warnings.warn(f"{path}: unknown key {k!r} at {ptr} ignored", AnimkitWarning, stacklevel=4)
        name = b.get("name", f"bone{j}")
        if not isinstance(name, str) or not name:
            raise _fail("name must be a non-empty string", path, ptr + "/name")
        if name in names:
            raise _fail(f"duplicate bone name {name!r} (first at /bones/{names[name]})", path, ptr + "/name")
        parent = b.get("parent")
        if parent is not None:
            if not isinstance(parent, str):
                raise _fail(f"parent must be a bone name or null, got {json.dumps(parent)}", path, ptr + "/parent")
            if parent not in names:
                raise _fail(f"parent {parent!r} is not a bone listed before {name!r}", path, ptr + "/parent")
        if "extent" not in b:
            raise _fail(f"bone {name!r} needs an extent", path, ptr)
        extent = _vec3(b["extent"], path, ptr + "/extent", "extent")
        roll = _num(b.get("roll", 0.0), path, ptr + "/roll", "roll")
        radius = _num(b.get("radius", 0.5), path, ptr + "/radius", "radius")
        if radius < 0:
            raise _fail(f"radius must be >= 0, got {radius}", path, ptr + "/radius")
        joint = b.get("joint", "ball")
        if joint not in ("ball", "hinge", "piston", "fixed"):
            raise _fail(f"joint must be ball, hinge, piston or fixed, got {json.dumps(joint)}", path, ptr + "/joint")
        bone: dict[str, Any] = dict(name=name, parent=parent, extent=extent, roll=math.radians(roll), radius=radius,
                                    joint=joint)
        try:  # the rig's rule for what each joint kind may use (the same as Skeleton.from_lecture's)
            check_bone_options(joint, b, f"bone {name!r}")
        except BoneOptionError as err:
            raise _fail(str(err), path, f"{ptr}/{err.key}") from None
        if "axis" in b:
            ax = b["axis"]
            if isinstance(ax, str):
                if ax.lower() not in ("x", "y", "z"):
                    raise _fail(f"axis must be 'x', 'y', 'z' or a vector, got {ax!r}", path, ptr + "/axis")
                bone["axis"] = ax.lower()
            else:
                v = _vec3(ax, path, ptr + "/axis", "axis")
                if math.hypot(*v) < 1e-12:
                    raise _fail("axis must not be the zero vector", path, ptr + "/axis")
                bone["axis"] = v
        if "limits" in b:
            lim = b["limits"]
            scale = 1.0 if joint == "piston" else math.pi / 180.0
            if isinstance(lim, list):
                bone["limits"] = _range(lim, path, ptr + "/limits", scale)
            elif isinstance(lim, dict):
                bone["limits"] = {k: _range(v, path, f"{ptr}/limits/{k}", scale) for k, v in lim.items()}
            else:
                raise _fail("limits must be an object {x: [lo, hi], ...} or [lo, hi]", path, ptr + "/limits")
        names[name] = j
        out.append(bone)
    try:
        return Skeleton.from_lecture(out, base=base)
    except InvalidInputError as err:
        raise InputFileError(str(err), path, pointer="/bones") from err


def dump_rig_json(skeleton: Skeleton) -> dict[str, Any]:
    """The JSON document (a dict) of a lecture-style skeleton (degrees).

    Raises
    ------
    InvalidInputError
        The skeleton is not a lecture rig: a non-root offset differs from its parent's extent, roots start at
        different places, or the axes differ from those of extent and roll (e.g. a BVH or glTF skeleton).
    """
    sk = skeleton
    roots = sk.roots
    if not roots:
        raise InvalidInputError("skeleton has no bones")
    base = np.asarray(sk.offsets[roots[0]])
    for j in range(sk.n_bones):
        p = int(sk.parents[j])
        want = base if p < 0 else sk.extents[p]
        if not np.allclose(sk.offsets[j], want, atol=1e-9):
            raise InvalidInputError(
                f"bone {sk.names[j]!r}: offset {sk.offsets[j].tolist()} is not "
                f"{'the common base' if p < 0 else 'its parent extent'}; only lecture rigs can be saved as JSON")
    if not np.allclose(lecture_axes(sk.extents, sk.rolls), sk.axes, atol=1e-9) or not np.allclose(
            sk.rest_rotations, [0, 0, 0, 1]):
        raise InvalidInputError("skeleton axes are not the lecture's (extent + roll); cannot save as a JSON rig")
    if any(o != "ZYX" for o in sk.euler_orders):
        raise InvalidInputError("JSON rigs use the lecture's Euler order ZYX for every bone")
    bones = []
    for j in range(sk.n_bones):
        kind = sk.joint_kinds[j]
        if kind == "free":
            kind = "ball"
        b: dict[str, Any] = {"name": sk.names[j],
                             "parent": None if sk.parents[j] < 0 else sk.names[int(sk.parents[j])],
                             "extent": [float(x) for x in sk.extents[j]],
                             "roll": math.degrees(float(sk.rolls[j])),
                             "radius": float(sk.radii[j]), "joint": kind}
        scale = 1.0 if kind == "piston" else 180.0 / math.pi
        if kind in ("hinge", "piston"):
            ax = sk.joint_axis[j]
            unit = [k for k in range(3) if np.allclose(ax, np.eye(3)[k])]
            b["axis"] = "xyz"[unit[0]] if unit else [float(x) for x in ax]
        comps = range(1) if kind in ("hinge", "piston") else range(3) if kind == "ball" else range(0)
        lim = {"xyz"[k]: [float(sk.lower[j, k]) * scale, float(sk.upper[j, k]) * scale] for k in comps
               if np.isfinite(sk.lower[j, k]) or np.isfinite(sk.upper[j, k])}
        for v in lim.values():  # JSON has no infinity: a one-sided limit gets +-1e9
            v[0] = max(v[0], -1e9)
            v[1] = min(v[1], 1e9)
        if lim:
            b["limits"] = lim
        bones.append(b)
    return {"format": RIG_FORMAT, "version": 1, "base": [float(x) for x in base], "bones": bones}


def save_rig_json(path: str | os.PathLike[str], skeleton: Skeleton) -> None:
    """Write a lecture-style skeleton as a JSON rig file (atomically; see :func:`dump_rig_json`)."""
    doc = dump_rig_json(skeleton)
    with atomic_write(path, "w", encoding="utf-8") as fh:
        json.dump(doc, fh, indent=2)
        fh.write("\n")


def load_scene(path: str | os.PathLike[str], **options: Any) -> Scene:
    """Read a JSON rig into a :class:`Scene` with one skeleton (no options)."""
    if options:
        raise InvalidInputError(f"JSON rigs take no load options, got {', '.join(sorted(options))}")
    if _format_of(Path(path)) == CLIP_FORMAT:
        from ..animation.clip import load_clip

        return Scene(clips=[load_clip(path)], source=Path(path), format="clip")
    sk = load_rig_json(path)
    return Scene(skeletons=[sk], source=Path(path), format="json-rig")


def _format_of(p: Path) -> Any:
    """The top-level ``"format"`` of a JSON file (None when it has none or is not a small JSON object)."""
    try:
        if p.stat().st_size > _MAX_BYTES:
            return None
        doc = json.loads(p.read_bytes().decode("utf-8-sig"))
    except (OSError, ValueError):
        return None  # the rig reader reports it with line and column
    return doc.get("format") if isinstance(doc, dict) else None
