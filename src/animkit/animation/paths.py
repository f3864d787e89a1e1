"""The channel-path grammar: one documented path per animated property (three.js's ``parseTrackName``).

A path reads ``<family>/<name>/<property>``: ``bones/upper_arm/rotation``, ``lights/key/intensity``.  The name is
the bone's, node's, light's ... own name, *escaped*: ``%``, ``/``, whitespace and non-printable characters are
written as ``%XX`` (the UTF-8 bytes, upper-case hex), so ``"upper arm"`` reads ``bones/upper%20arm/rotation`` and
every name round-trips; an empty name is refused.  :data:`PROPERTIES` is the table of known properties (also in
``docs/animation.md``); paths of other families (``characters/bob/state``) are the caller's own ("keyframe
anything") and pass through untouched.

This module is the grammar only (strings in, strings out); :mod:`animkit.animation.binding` re-exports it and
resolves paths against a :class:`~animkit.rig.Skeleton`.  It sits below :mod:`animkit.animation.clip` so that
:func:`~animkit.animation.load_clip` can convert the paths of older files (:func:`upgrade_channel`).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any, Literal, overload

from ..errors import InvalidInputError

__all__ = [
    "FAMILIES",
    "PROPERTIES",
    "ChannelPath",
    "PropertySpec",
    "bone_path",
    "channel_path",
    "escape_name",
    "holds_quaternions",
    "legacy_name",
    "parse_path",
    "unescape_name",
    "upgrade_channel",
]


@dataclass(frozen=True)
class PropertySpec:
    """One row of the grammar.

    Attributes
    ----------
    family, prop : str
        The path is ``<family>/<name>/<prop>``.
    value_type : {"quat", "float"}
        Channel value type.
    shapes : tuple of tuple
        Accepted value shapes; ``(-1,)`` is a vector of any length.
    meaning, units, interpolation : str
        What the value is, its units, which interpolation kinds apply (for the docs and error messages).
    written : bool
        False for the compatibility forms: read (files written by animkit 0.1, older code), never written.
    """

    family: str
    prop: str
    value_type: str
    shapes: tuple[tuple[int, ...], ...]
    meaning: str
    units: str
    interpolation: str
    written: bool = True

    def accepts(self, value_type: str, shape: tuple[int, ...]) -> bool:
        """Whether a channel of this value type and value shape fits the row."""
        if value_type != self.value_type:
            return False
        return any(s == shape or (s == (-1,) and len(shape) == 1) for s in self.shapes)

    @property
    def shape_text(self) -> str:
        return " or ".join("(M,)" if s == (-1,) else str(s) for s in self.shapes)


_FLOAT = "any float kind (step, linear, natural, catmull-rom, hermite, bspline, ...)"
_QUAT = "step, linear (= slerp), catmull-rom (= squad), bspline"
_ROWS: tuple[PropertySpec, ...] = (
    PropertySpec("bones", "rotation", "quat", ((4,),),
                 "joint rotation R_joint as a unit quaternion (x, y, z, w), in the joint's axes frame: "
                 "parent_from_bone = T(offset + translation) R_rest A R_joint A^T (the quaternion pose of "
                 "forward_kinematics); ball, free and hinge joints (a hinge keeps the twist about its axis)",
                 "-", _QUAT),
    PropertySpec("bones", "euler", "float", ((3,),),
                 "Euler angles of a ball / free joint in its euler_orders order, in the pose layout "
                 "(Tait-Bryan by axis (x, y, z), proper Euler in sequence)", "rad", _FLOAT),
    PropertySpec("bones", "angle", "float", ((),), "hinge angle about joint_axis", "rad", _FLOAT),
    PropertySpec("bones", "length", "float", ((),), "piston slide along joint_axis", "length", _FLOAT),
    PropertySpec("bones", "translation", "float", ((3,),),
                 "the Motion translation row: added to the joint's offset, in the parent's frame", "length",
                 _FLOAT),
    PropertySpec("bones", "scale", "float", ((3,),),
                 "glTF node scale of a joint (kept for glTF round trips; not a pose input)", "ratio", _FLOAT),
    PropertySpec("bones", "pose", "float", ((3,),),
                 "compatibility: the whole pose row as forward_kinematics reads it (animkit 0.1's float "
                 "bones/<b>/rotation)", "rad / length", _FLOAT, written=False),
    PropertySpec("bones", "position", "float", ((3,),),
                 "compatibility: offset + translation (animkit 0.1's bones/<b>/translation, the glTF node "
                 "translation)", "length", _FLOAT, written=False),
    PropertySpec("nodes", "translation", "float", ((3,),),
                 "local translation of a glTF node that is not a skin joint", "length", _FLOAT),
    PropertySpec("nodes", "rotation", "quat", ((4,),), "local rotation of a glTF node (x, y, z, w)", "-", _QUAT),
    PropertySpec("nodes", "scale", "float", ((3,),), "local scale of a glTF node", "ratio", _FLOAT),
    PropertySpec("nodes", "weights", "float", ((-1,),), "morph target weights of the node's mesh (M,)", "-",
                 _FLOAT),
    PropertySpec("lights", "intensity", "float", ((),),
                 "light intensity (glTF KHR_lights_punctual: candela, lux for directional lights; the editor "
                 "and renderer: a multiplier of the default light)", "cd / lx / ratio", _FLOAT),
    PropertySpec("lights", "color", "float", ((3,),), "light colour, linear RGB", "[0, 1]", _FLOAT),
    PropertySpec("cameras", "zoom", "float", ((),),
                 "framing scale (1 = the fitted framing; larger shows less: distance and field of view divide "
                 "by it)", "ratio", _FLOAT),
    PropertySpec("cameras", "yfov", "float", ((),), "vertical field of view (glTF perspective yfov)", "rad",
                 _FLOAT),
    PropertySpec("materials", "color", "float", ((3,), (4,)),
                 "base colour factor, linear RGB or RGBA", "[0, 1]", _FLOAT),
    PropertySpec("materials", "emissive", "float", ((3,),), "emissive factor, linear RGB", "[0, 1]", _FLOAT),
    PropertySpec("handles", "target", "float", ((3,),),
                 "IK handle target pulling the tip of the named bone, rig-local (model) space", "length",
                 _FLOAT),
)
PROPERTIES: dict[tuple[str, str], PropertySpec] = {(r.family, r.prop): r for r in _ROWS}
FAMILIES: tuple[str, ...] = tuple(dict.fromkeys(r.family for r in _ROWS))
# last path parts that hold quaternions on a path outside the grammar (a caller's own "keyframe anything" path)
QUATERNION_NAMES = ("rotation", "quaternion", "orientation")


def holds_quaternions(path: str) -> bool:
    """Whether a channel on ``path`` holds unit quaternions (when its keys have 4 numbers each).

    A path of the grammar says so by its row of :data:`PROPERTIES` (``bones/<b>/rotation``,
    ``nodes/<n>/rotation``; ``bones/<b>/euler`` and every other row hold floats); any other path does when its
    last part is one of :data:`QUATERNION_NAMES` (``characters/bob/orientation``).  Never raises: a malformed
    path is the caller's to report.
    """
    family, _, rest = path.partition("/")
    prop = rest.rpartition("/")[2]
    spec = PROPERTIES.get((family, prop))
    if spec is not None and rest.count("/") == 1:
        return spec.value_type == "quat"
    return prop in QUATERNION_NAMES


@dataclass(frozen=True)
class ChannelPath:
    """A parsed path: ``family``, the unescaped ``name`` and ``prop``; ``str()`` gives the path back."""

    family: str
    name: str
    prop: str

    @property
    def spec(self) -> PropertySpec:
        """The grammar row of this path."""
        return PROPERTIES[(self.family, self.prop)]

    def __str__(self) -> str:
        return f"{self.family}/{escape_name(self.name)}/{self.prop}"


def _needs_escape(ch: str) -> bool:
    return ch in "%/" or ch.isspace() or not ch.isprintable()


def escape_name(name: str) -> str:
    """``name`` as a path segment: ``%``, ``/``, whitespace and non-printable characters become ``%XX``.

    Raises
    ------
    InvalidInputError
        ``name`` is not a string or is empty.
    """
    if not isinstance(name, str):
        raise InvalidInputError(f"a name in a channel path must be a string, got {type(name).__name__}")
    if not name:
        raise InvalidInputError("a name in a channel path must not be empty")
    if not any(_needs_escape(ch) for ch in name):
        return name
    return "".join("".join(f"%{b:02X}" for b in ch.encode("utf-8")) if _needs_escape(ch) else ch for ch in name)


_ESCAPE_RE = re.compile(r"%([0-9A-Fa-f]{2})")


def unescape_name(segment: str) -> str:
    """Inverse of :func:`escape_name`.

    Raises
    ------
    InvalidInputError
        An empty segment, a ``%`` not followed by two hex digits, or escapes that are not UTF-8.
    """
    if not segment:
        raise InvalidInputError("a name in a channel path must not be empty")
    if "%" not in segment:
        return segment
    bad = re.search(r"%(?![0-9A-Fa-f]{2})", segment)
    if bad:
        raise InvalidInputError(f"name {segment!r}: '%' must be followed by two hex digits (an escape such as %2F "
                                f"for '/'), at character {bad.start()}")
    out = bytearray()
    pos = 0
    for m in _ESCAPE_RE.finditer(segment):
        out += segment[pos:m.start()].encode("utf-8")
        out.append(int(m.group(1), 16))
        pos = m.end()
    out += segment[pos:].encode("utf-8")
    try:
        return out.decode("utf-8")
    except UnicodeDecodeError as err:
        raise InvalidInputError(f"name {segment!r}: its %XX escapes are not UTF-8 ({err.reason})") from None


def legacy_name(name: str) -> str:
    """How animkit 0.1 wrote ``name`` in glTF channel paths (whitespace and ``/`` as ``_``); still resolved when
    it names exactly one bone or node."""
    return re.sub(r"[\s/]", "_", name) or "_"


def channel_path(family: str, name: str, prop: str) -> str:
    """The path of property ``prop`` of the thing called ``name`` in ``family`` (see :data:`PROPERTIES`).

    ``channel_path("bones", "upper arm", "rotation")`` is ``"bones/upper%20arm/rotation"``.

    Raises
    ------
    InvalidInputError
        A family / property pair that is not in the grammar, or an empty name.
    """
    if (family, prop) not in PROPERTIES:
        known = sorted(p for f, p in PROPERTIES if f == family)
        if not known:
            raise InvalidInputError(f"family must be one of {list(FAMILIES)}, got {family!r}")
        raise InvalidInputError(f"{family} have the properties {known}, got {prop!r}")
    return f"{family}/{escape_name(name)}/{prop}"


def bone_path(bone: str, prop: str) -> str:
    """``channel_path("bones", bone, prop)``: e.g. ``bone_path("elbow", "angle")`` is ``"bones/elbow/angle"``."""
    return channel_path("bones", bone, prop)


@overload
def parse_path(path: str, *, strict: Literal[True] = ...) -> ChannelPath: ...
@overload
def parse_path(path: str, *, strict: bool) -> ChannelPath | None: ...
def parse_path(path: str, *, strict: bool = True) -> ChannelPath | None:
    """Split a path into family, unescaped name and property, checking it against the grammar.

    Parameters
    ----------
    path : str
    strict : bool
        True: a path outside the grammar's families is an error.  False: it gives None (a caller's own
        "keyframe anything" property); a malformed path of a grammar family is still an error.

    Raises
    ------
    InvalidInputError
        Naming the path: not three ``/``-separated parts, an unknown property of the family (listing the known
        ones), or a bad escape.
    """
    if not isinstance(path, str):
        raise InvalidInputError(f"a channel path must be a string, got {type(path).__name__}")
    family = path.split("/", 1)[0]
    if family not in FAMILIES:
        if strict:
            raise InvalidInputError(f"channel path {path!r}: the family must be one of {list(FAMILIES)}, "
                                    f"got {family!r}")
        return None
    parts = path.split("/")
    if len(parts) != 3:
        raise InvalidInputError(f"channel path {path!r} must read {family}/<name>/<property> (a '/' inside a name "
                                "is written %2F)")
    _, seg, prop = parts
    if (family, prop) not in PROPERTIES:
        known = sorted(p for f, p in PROPERTIES if f == family)
        raise InvalidInputError(f"channel path {path!r}: {family} have the properties {known}, got {prop!r}")
    try:
        name = unescape_name(seg)
    except InvalidInputError as err:
        raise InvalidInputError(f"channel path {path!r}: {err}") from None
    return ChannelPath(family, name, prop)


def upgrade_channel(doc: dict[str, Any], version: int) -> dict[str, Any]:
    """A channel's JSON object of clip file ``version`` in the current grammar (a new dict; ``doc`` is kept).

    Version 1 (animkit 0.1) held a bone's Euler / hinge / piston pose row as a float ``bones/<b>/rotation``
    (-> ``bones/<b>/pose``) and its offset plus translation as ``bones/<b>/translation``
    (-> ``bones/<b>/position``); both are exact renames, no rig needed.  Its quaternion ``bones/<b>/rotation``
    keeps its path: a joint rotation for BVH and lecture rigs (and glTF joints without a rest rotation).  A
    ``%`` in a version-1 name is escaped (version 1 had no escapes).
    """
    if version >= 2 or not isinstance(doc.get("path"), str):
        return doc
    parts = doc["path"].split("/")
    if len(parts) != 3 or parts[0] not in FAMILIES or not parts[1]:
        return doc
    out = dict(doc)
    # version 1 wrote names as they were (it had no escapes; whitespace and '/' could not occur): escape a '%'
    parts[1] = escape_name(parts[1])
    out["path"] = "/".join(parts)
    if parts[0] != "bones":
        return out
    if parts[2] == "translation":
        out["path"] = f"bones/{parts[1]}/position"
    elif parts[2] == "rotation" and _holds_three_floats(doc):
        out["path"] = f"bones/{parts[1]}/pose"
        out.setdefault("type", "float")
    return out


def _holds_three_floats(doc: dict[str, Any]) -> bool:
    t = doc.get("type")
    if t not in (None, "float"):
        return False
    vals = doc.get("values")
    first = vals[0] if isinstance(vals, list) and vals else None
    return isinstance(first, list) and len(first) == 3
