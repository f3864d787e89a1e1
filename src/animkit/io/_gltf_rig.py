"""Bridge between glTF documents and animkit's rig, mesh and clip types.

Channel paths follow the grammar of :mod:`animkit.animation.paths` (names escaped, see ``docs/animation.md``):

* reading: a skin joint's node animates ``bones/<bone>/rotation`` (the joint rotation relative to the rest,
  ``q_rest_node^-1 q_node``), ``bones/<bone>/translation`` (the Motion translation row: the node translation minus
  its rest, in the skeleton's parent frame) and ``bones/<bone>/scale`` (the node scale); every other node
  ``nodes/<node>/translation|rotation|scale|weights`` as glTF stores it.  Both conversions are exact (a constant
  rotation and offset of the keys and tangents).
* writing (:func:`document_from_rig`): ``bones/<bone>/rotation`` becomes the node rotation ``q_rest A q A^T``;
  ``bones/<bone>/euler`` / ``angle`` (and ``pose``) are baked at ``fps`` to quaternion tracks by the rig's own
  bone-to-parent transform, so hinges (any axis), fixed joints and non-identity joint ``axes`` are exported as FK
  computes them; a piston's ``length`` becomes a translation track ``offset + value * R_rest A axis``;
  ``translation`` becomes ``offset + row`` (``position``: the node translation itself).  Two channels animating
  the same node property are refused.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..animation.binding import bind, channel_path, find_bone, parse_path
from ..animation.channel import Channel
from ..animation.clip import Clip
from ..animation.paths import legacy_name
from ..errors import AnimkitError, InvalidInputError
from ..transforms import matrix_from_quat, quat_conjugate, quat_from_matrix, quat_multiply, quat_normalize
from ._gltf_types import (
    GltfAnimation,
    GltfCamera,
    GltfChannel,
    GltfDocument,
    GltfLight,
    GltfMaterial,
    GltfMesh,
    GltfNode,
    GltfPointerChannel,
    GltfPrimitive,
    GltfSampler,
    GltfSkin,
)

__all__ = ["JointRest", "clips_from_document", "document_from_rig"]

Array = NDArray[np.float64]


class JointRest:
    """What the reader needs of a skin joint: its bone name, the skeleton's rest rotation (x, y, z, w) of it and,
    optionally, the (3, 3) map from its node's translation to the bone's Motion translation row (scale included;
    default: the rotation ``R_rest(skeleton) R_rest(node)^-1``, exact without scaled ancestors)."""

    __slots__ = ("name", "rest_rotation", "translation_map")

    def __init__(self, name: str, rest_rotation: Any, translation_map: Any = None) -> None:
        self.name = name
        self.rest_rotation = quat_normalize(np.asarray(rest_rotation, dtype=float))
        self.translation_map = None if translation_map is None else np.asarray(translation_map, dtype=float)


# ------------------------------------------------------------------------------------------------ glTF -> Clip


def clips_from_document(doc: GltfDocument, joints: Mapping[int, JointRest] | None = None,
                        rotation_fps: float = 60.0) -> list[Clip]:
    """One :class:`animkit.animation.Clip` per glTF animation (paths and values: see the module docstring).

    ``joints`` maps a skin joint's node to its bone (name and the skeleton's rest rotation).  STEP -> ``"step"``;
    LINEAR -> ``"linear"`` (``"slerp"`` for rotations); CUBICSPLINE floats -> ``"hermite"`` with the file's in/out
    tangents (exact); CUBICSPLINE rotations are sampled at ``rotation_fps`` (and at every key) by the spec formula
    and keyed as slerp (an approximation between samples).  A channel that cannot be read is skipped with a
    :class:`GltfWarning`.
    """
    import warnings

    from ._gltf_anim import sample_sampler
    from ._gltf_read import GltfWarning

    jr = joints or {}
    clips = []
    for a in doc.animations:
        chans = []
        seen: set[str] = set()
        for c in a.channels:
            s = a.samplers[c.sampler]
            nd = doc.nodes[c.node]
            joint = jr.get(c.node)
            try:
                path = (channel_path("bones", joint.name, c.path) if joint is not None and c.path != "weights"
                        else channel_path("nodes", nd.name, c.path))
                if path in seen:  # two channels on one target: the spec leaves it undefined; keep the first
                    continue
                seen.add(path)
                left = right = None
                offset = None
                if joint is not None and c.path == "rotation":
                    left = quat_conjugate(quat_normalize(np.asarray(nd.rotation, dtype=float)))
                elif joint is not None and c.path == "translation":
                    # M_R = R_rest(skeleton) R_rest(node)^-1 turns node-frame displacements into the parent's
                    # (the reader's translation_map: the same with the parent node's scale, into world units)
                    if joint.translation_map is not None:
                        right = joint.translation_map
                    else:
                        right = matrix_from_quat(quat_multiply(joint.rest_rotation, quat_conjugate(quat_normalize(
                            np.asarray(nd.rotation, dtype=float)))))
                    offset = -np.asarray(nd.translation, dtype=float)
                chans.append(_channel_of(sample_sampler, path, s, c.path == "rotation", rotation_fps, left, right,
                                         offset))
            except AnimkitError as err:  # keep the rest of the clip
                warnings.warn(f"animation {a.name!r}: channel on node {nd.name!r} ({c.path}) skipped: {err}",
                              GltfWarning, stacklevel=2)
        for pc in a.pointer_channels:
            ppath = _path_of_pointer(doc, pc.pointer)
            if ppath is None or ppath in seen:  # a property outside the grammar: kept in the document only
                continue
            seen.add(ppath)
            chans.append(_float_channel(ppath, a.samplers[pc.sampler]))
        clips.append(Clip(a.name, a.duration, chans))
    return clips


def _path_of_pointer(doc: GltfDocument, pointer: str) -> str | None:
    """The grammar's path (``materials/<name>/color`` ...) of a pointer, or None for other properties."""
    from ._gltf_props import POINTER_PROPERTIES, pointer_of

    for (family, prop) in POINTER_PROPERTIES:
        items = {"materials": doc.materials, "lights": doc.lights, "cameras": doc.cameras}[family]
        head = pointer_of(family, 0, prop).split("/0/", 1)
        if pointer.startswith(head[0] + "/") and pointer.endswith("/" + head[1]):
            idx = pointer[len(head[0]) + 1: len(pointer) - len(head[1]) - 1]
            if idx.isdigit() and int(idx) < len(items):
                return channel_path(family, _unique_name(items, int(idx)), prop)
    return None


def _unique_name(items: Sequence[Any], i: int) -> str:
    """``items[i].name``, or ``<name>.<i>`` when an earlier item has the same name (or ``<family>_<i>``)."""
    name = items[i].name or f"item_{i}"
    if any((x.name or f"item_{k}") == name for k, x in enumerate(items[:i])):
        return f"{name}.{i}"
    return name


def _float_channel(path: str, s: GltfSampler) -> Channel:
    """A float Channel reproducing a glTF sampler exactly (width-1 samplers give scalar values)."""
    def shape(v: Any) -> Array:
        a = np.asarray(v, dtype=float)
        return a[:, 0] if a.shape[1] == 1 else a

    if s.interpolation == "STEP":
        return Channel(path, s.input, shape(s.output), "step", value_type="float")
    if s.interpolation == "LINEAR":
        return Channel(path, s.input, shape(s.output), "linear", value_type="float")
    assert s.in_tangents is not None and s.out_tangents is not None
    return Channel(path, s.input, shape(s.output), "hermite", value_type="float", tangents=shape(s.out_tangents),
                   in_tangents=shape(s.in_tangents))


def _channel_of(sample_sampler: Any, path: str, s: GltfSampler, rot: bool, rotation_fps: float,
                left: Array | None, lin: Array | None, offset: Array | None) -> Channel:
    """The Channel reproducing one glTF sampler (see :func:`clips_from_document`).

    Rotations: keys ``left * q`` (a constant rotation applied to every key keeps slerp and step exact).  Floats:
    ``lin @ (v + offset)``, tangents ``lin @ tangent`` (exact for every interpolation).
    """
    def floats(v: Array, shift: bool) -> Array:
        out = np.asarray(v, dtype=float)
        if shift and offset is not None:
            out = out + offset
        return out if lin is None else out @ lin.T

    def quats(q: Array) -> Array:
        return q if left is None else quat_multiply(left, q)

    vt = "quat" if rot else "float"
    if s.interpolation == "STEP":
        return Channel(path, s.input, quats(s.output) if rot else floats(s.output, True), "step", value_type=vt)
    if s.interpolation == "LINEAR":
        if rot:
            return Channel(path, s.input, quats(s.output), "slerp", value_type=vt)
        return Channel(path, s.input, floats(s.output, True), "linear", value_type=vt)
    if not rot:
        assert s.in_tangents is not None and s.out_tangents is not None
        return Channel(path, s.input, floats(s.output, True), "hermite", value_type="float",
                       tangents=floats(s.out_tangents, False), in_tangents=floats(s.in_tangents, False))
    t0, t1 = float(s.input[0]), float(s.input[-1])
    grid = np.arange(int(np.floor((t1 - t0) * rotation_fps)) + 1) / rotation_fps + t0
    t = np.unique(np.concatenate([s.input, grid[grid < t1]]))
    return Channel(path, t, quats(sample_sampler(s, t, rotation=True)), "slerp", value_type="quat")


# ------------------------------------------------------------------------------------------------ rig -> glTF


def _frame_grid(t0: float, t1: float, fps: float) -> Array:
    from ..rig.motion import frame_times

    return frame_times(t1 - t0, fps, start=t0)


# glTF stores key times as float32.  Two rules keep every valid clip exportable (strictly increasing float32 times),
# for the tracks whose times would collide after rounding (any other keeps its float64 times; the writer rounds):
# a baked track is sampled at float32 times (its keys and a frame grid rounded to float32, merged where they round
# to the same value: a 1/120 s key and a 1/30 s grid point 1e-17 s apart are one sample), so it holds the curve
# exactly at the times written; a track written key for key keeps its values and moves a key that would collide
# with the one before it to the next float32 time after it (with a warning: keys less than a float32 step apart).
def _collide32(t: Array) -> bool:
    return bool(t.size > 1 and np.any(np.diff(np.asarray(t, dtype=np.float64).astype(np.float32)) <= 0))


def _bake_times(times: Array, t0: float, t1: float, fps: float) -> tuple[Array, Array]:
    """Times (T,) of a track baked at ``fps`` over the keys ``times``, and where to sample the curve for them:
    the keys and the frame grid, or, where two of them round to one float32 time, the distinct float32 values
    (sampled at those times, clamped to [t0, t1])."""
    t = np.unique(np.concatenate([times, _frame_grid(t0, t1, fps)]))
    if not _collide32(t):
        return t, t
    t = np.unique(t.astype(np.float32)).astype(np.float64)
    return t, np.clip(t, t0, t1)


def _key_times(times: Array, path: str) -> Array:
    """Key times, strictly increasing after rounding to float32: where a key rounds onto (or before) the previous
    one, the keys become float32 values and that key moves to the next float32 number after the previous one (a
    :class:`GltfWarning` says how many moved and how far)."""
    if not _collide32(times):
        return np.asarray(times, dtype=np.float64)
    t32 = np.asarray(times, dtype=np.float64).astype(np.float32)
    import warnings

    from ._gltf_read import GltfWarning

    out = t32.copy()
    moved = 0
    for k in range(1, out.size):  # only reached for a track with colliding keys
        if out[k] <= out[k - 1]:
            out[k] = np.nextafter(out[k - 1], np.float32(np.inf))
            moved += 1
    shift = float(np.abs(out.astype(np.float64) - np.asarray(times, dtype=np.float64)).max())
    warnings.warn(f"channel {path!r}: {moved} key time(s) less than a float32 step after the previous key moved "
                  f"to the next float32 time (glTF stores float32 times; at most {shift:.3g} s)", GltfWarning,
                  stacklevel=4)
    return out.astype(np.float64)


def _bone_rotations(skel: Any, bone: int, angles: Array) -> Array:
    """Local rotation matrices (T, 3, 3) of ``bone`` posed by ``angles`` (T, 3), by the rig's FK model."""
    from ..rig.fk import parent_from_bone_transforms

    pose = np.zeros((angles.shape[0], len(skel.names), 3))
    pose[:, bone] = angles
    return np.asarray(parent_from_bone_transforms(skel, pose)[:, bone, :3, :3], dtype=float)


def _sampler_for(channel: Channel, cubic: str, fps: float, euler: tuple[Any, int] | None = None, *,
                 offset: Array | None = None, left: Array | None = None, right: Array | None = None
                 ) -> GltfSampler:
    """A glTF sampler reproducing ``channel`` (see the module docstring for the path conventions).

    ``euler=(skeleton, bone)``: the channel holds the bone's pose values (a row (3,), or a hinge angle ()); they
    are baked to the node's rotation.  Quaternion keys become ``left * q * right``; float values get ``offset``
    added (both exact: slerp and step commute with constant rotations, splines with constant offsets).
    """
    times = np.asarray(channel.times, dtype=float)
    t0, t1 = float(times[0]), float(times[-1])
    if t0 < 0:
        raise InvalidInputError(f"channel {channel.path!r}: glTF key times must be >= 0, got {t0}")
    if euler is not None:
        # joint angles -> full local rotation quaternions, baked (Euler interpolation is not slerp); the rig's own
        # bone-to-parent transform gives R_rest A R(pose) A^T for every joint kind (ball, hinge, ...)
        skel, bone = euler
        t, ts = _bake_times(times, t0, t1, fps) if times.size > 1 else (_key_times(times, channel.path), times)
        ang = np.asarray(channel.sample(ts), dtype=float)
        if ang.ndim == 1:  # a hinge angle: component 0 of the pose row
            ang = np.stack([ang, np.zeros_like(ang), np.zeros_like(ang)], axis=-1)
        local = _bone_rotations(skel, bone, ang)
        q = quat_from_matrix(local)
        # keep the track on one hemisphere so LINEAR slerp takes the short way between neighbours
        for k in range(1, q.shape[0]):
            if np.dot(q[k], q[k - 1]) < 0:
                q[k] = -q[k]
        return GltfSampler(t, q, "LINEAR" if t.size > 1 else "STEP")
    kind = channel.kind
    if channel.value_type == "quat":
        def frame(q: Array) -> Array:
            q = quat_normalize(q)
            if left is not None:
                q = quat_multiply(left, q)
            if right is not None:
                q = quat_multiply(q, right)
            return q

        vals = frame(np.asarray(channel.values, dtype=float))
        if kind == "step" or times.size == 1:
            return GltfSampler(_key_times(times, channel.path), vals, "STEP")
        if kind in ("slerp", "linear"):
            return GltfSampler(_key_times(times, channel.path), vals, "LINEAR")
        t, ts = _bake_times(times, t0, t1, fps)
        return GltfSampler(t, frame(np.asarray(channel.sample(ts), dtype=float)), "LINEAR")
    if channel.value_type != "float":
        raise InvalidInputError(f"channel {channel.path!r}: glTF animates numbers only, got {channel.value_type}")
    if (left is not None or right is not None) and tuple(channel.value_shape) == (4,):
        # quaternion components on a float curve (a CUBICSPLINE rotation): left * q * right is linear in the
        # components, so keys and tangents map exactly
        def comps(q: Array) -> Array:
            q = np.asarray(q, dtype=float)
            q = q if left is None else quat_multiply(left, q)
            return q if right is None else quat_multiply(q, right)

        channel = Channel(channel.path, channel.times, comps(channel.values), channel.kind, value_type="float",
                          extrapolate=channel.extrapolate,
                          **{k: comps(v) if k in ("tangents", "in_tangents") else v
                             for k, v in channel.options.items()})
    width = int(np.prod(channel.value_shape)) if channel.value_shape else 1
    shift = 0.0 if offset is None else np.asarray(offset, dtype=float).reshape(1, width)
    vals = np.asarray(channel.values, dtype=float).reshape(times.size, width) + shift
    if kind == "step" or times.size == 1:
        return GltfSampler(_key_times(times, channel.path), vals, "STEP")
    if kind == "linear":
        return GltfSampler(_key_times(times, channel.path), vals, "LINEAR")
    spline = channel.spline
    coeffs = getattr(spline, "coeffs", None)
    knots = getattr(spline, "knots", None)
    if cubic == "exact" and coeffs is not None and knots is not None and kind != "eased":
        c = np.asarray(coeffs, dtype=float).reshape(4, -1, width)  # PPoly: c[m] * (t - t_i)^(3 - m)
        kn = np.asarray(knots, dtype=float)
        h = np.diff(kn)[:, None]
        v = np.empty((kn.size, width))
        v[:-1] = c[3]
        v[-1] = ((c[0, -1] * h[-1] + c[1, -1]) * h[-1] + c[2, -1]) * h[-1] + c[3, -1]
        out_t = np.empty((kn.size, width))
        in_t = np.empty((kn.size, width))
        out_t[:-1] = c[2]
        in_t[1:] = 3 * c[0] * h**2 + 2 * c[1] * h + c[2]
        in_t[0] = out_t[0]
        out_t[-1] = in_t[-1]
        return GltfSampler(_key_times(kn, channel.path), v + shift, "CUBICSPLINE", in_t, out_t)
    t, ts = _bake_times(times, t0, t1, fps)
    return GltfSampler(t, np.asarray(channel.sample(ts), dtype=float).reshape(t.size, width) + shift, "LINEAR")


def _piston_sampler(channel: Channel, skel: Any, bone: int, fps: float) -> GltfSampler:
    """Translation track ``offset + value * (R_rest A axis)`` of a piston joint's DoF channel (component 0)."""
    from ..rig.fk import parent_from_bone_transforms

    times = np.asarray(channel.times, dtype=float)
    t0, t1 = float(times[0]), float(times[-1])
    if t0 < 0:
        raise InvalidInputError(f"channel {channel.path!r}: glTF key times must be >= 0, got {t0}")
    kind = channel.kind
    if kind in ("step", "linear") or times.size == 1:
        t, ts = _key_times(times, channel.path), times  # the translation is affine in the DoF: keys reproduce it
    else:
        t, ts = _bake_times(times, t0, t1, fps)
    vals = np.asarray(channel.sample(ts), dtype=float).reshape(t.size, -1)
    pose = np.zeros((t.size, len(skel.names), 3))
    pose[:, bone, 0] = vals[:, 0]
    trans = np.asarray(parent_from_bone_transforms(skel, pose)[:, bone, :3, 3], dtype=float)
    interp = "STEP" if kind == "step" or t.size == 1 else "LINEAR"
    return GltfSampler(t, trans, interp)


def _mesh_arrays(mesh: Any) -> dict[str, Any]:
    """positions / normals / triangles / joints / weights of a SkinnedMesh-like object or a mapping."""
    get = mesh.get if isinstance(mesh, dict) else (lambda k, d=None: getattr(mesh, k, d))
    out = {k: get(k) for k in ("positions", "normals", "triangles", "joints", "weights", "morph_positions",
                               "morph_normals", "morph_weights", "name", "material")}
    if out["positions"] is None:
        out["positions"] = get("vertices")
    w = out["weights"]
    if w is not None and hasattr(w, "indices") and hasattr(w, "weights"):  # animkit.skinning.SkinWeights
        out["joints"], out["weights"] = np.asarray(w.indices), np.asarray(w.weights)
    if out["positions"] is None:
        raise InvalidInputError("mesh needs positions (V, 3)")
    return out


def _check_mesh_arrays(a: dict[str, Any], index: int) -> None:
    """Refuse what would make an invalid file: glTF accessors need >= 1 finite element, indices in range."""
    from .._shapes import as_float_array

    name = str(a["name"] or f"mesh_{index}")
    pos = as_float_array(f"mesh {name!r} positions", a["positions"], trailing=(None, 3))
    if pos.ndim != 2 or pos.shape[0] == 0:
        raise InvalidInputError(f"mesh {name!r}: positions must be (V, 3) with V >= 1 (glTF accessors cannot be "
                                f"empty), got shape {pos.shape}")
    nv = pos.shape[0]
    for key in ("normals", "morph_positions", "morph_normals", "morph_weights"):
        if a[key] is not None:
            as_float_array(f"mesh {name!r} {key}", a[key])  # finite, numeric
    if a["normals"] is not None and np.shape(a["normals"]) != (nv, 3):
        raise InvalidInputError(f"mesh {name!r}: normals must be ({nv}, 3), got {np.shape(a['normals'])}")
    if a["triangles"] is not None:
        t = np.asarray(a["triangles"])
        if t.size and (t.ndim != 2 or t.shape[1] != 3 or not np.issubdtype(t.dtype, np.integer)):
            raise InvalidInputError(f"mesh {name!r}: triangles must be integer (F, 3), got {t.dtype} {t.shape}")
        if t.size and (t.min() < 0 or t.max() >= nv):
            raise InvalidInputError(f"mesh {name!r}: triangle indices must lie in [0, {nv}), got "
                                    f"{int(t.min())}..{int(t.max())}")
    if a["weights"] is not None:
        w = as_float_array(f"mesh {name!r} weights", a["weights"])
        if (w < 0).any():
            v = int(np.argwhere(w < 0)[0][0])
            raise InvalidInputError(f"mesh {name!r}: weights must be >= 0; vertex {v} has {w[v].tolist()}")



def _rest_skin(nodes: list[GltfNode], parents: list[int], joints: Any, roots: list[int],
               name: str = "skin") -> GltfSkin:
    """The skin of the rig's joint nodes with bind pose = rest pose (inverse rest world transforms)."""
    from ._gltf_anim import trs_matrices

    local = trs_matrices(np.array([n.translation for n in nodes]), np.array([n.rotation for n in nodes]),
                         np.array([n.scale for n in nodes]))
    world = local.copy()
    for i, p in enumerate(parents):  # parents precede children by construction
        if p >= 0:
            world[i] = world[p] @ local[i]
    ibm: Array = np.asarray(np.linalg.inv(world[joints]), dtype=np.float64)
    return GltfSkin(name, joints, ibm, int(joints[0]) if len(roots) == 1 else 0)

def document_from_rig(
    skeleton: Any = None,
    meshes: Sequence[Any] = (),
    clips: Sequence[Any] = (),
    *,
    cubic: str = "exact",
    fps: float = 30.0,
    materials: Sequence[GltfMaterial] = (),
    cameras: Sequence[Any] = (),
    lights: Sequence[Any] = (),
    name: str | None = None,
    tips: bool = True,
) -> GltfDocument:
    """A :class:`GltfDocument` holding a rig, skinned meshes and clips, ready for :func:`animkit.io.gltf.save_glb`.

    Parameters
    ----------
    skeleton : animkit.rig.Skeleton, optional
        One node per bone (translation = offset, rotation = rest rotation); several roots get a common
        ``"Armature"`` parent node (the validator wants one root for a skin's joints).  Bind pose = rest pose.
    meshes : sequence
        SkinnedMesh-like objects (attributes or keys ``positions`` (V, 3), optional ``normals``, ``triangles``
        (F, 3), ``joints``/``weights`` (V, K) (or an :class:`animkit.skinning.SkinWeights` as ``weights``),
        ``morph_positions`` (M, V, 3)) in the skeleton's bind space.  Each goes to a root node; with joints it is
        skinned by the skeleton.
    clips : sequence of animkit.animation.Clip
        Channels named as in the module docstring.
    cubic : {"exact", "bake"}
        Piecewise-cubic float channels become CUBICSPLINE samplers reproducing the spline exactly (values and
        tangents per key; glTF scales tangents by the key interval), or are baked to LINEAR keys at ``fps``.
    fps : float
        Rate for baked channels (Euler rotations, squad/B-spline quaternions, ``cubic="bake"``).
    materials : sequence of GltfMaterial
        Materials; a mesh names its own with a ``material`` key / attribute (index or name).
    cameras, lights : sequence of GltfCamera / GltfLight, or of (item, world_from_item (4, 4)) pairs
        Each placed on its own root node named after it (a camera looks and a light shines down the node's -Z).
        Clip channels ``cameras/<name>/yfov|zoom``, ``lights/<name>/intensity|color`` and
        ``materials/<name>/color|emissive`` become ``KHR_animation_pointer`` channels (``zoom`` z is written as
        ``yfov = 2 atan(tan(yfov0 / 2) / z)``, baked at ``fps``; an RGB ``color`` gets the material's alpha);
        STEP and LINEAR curves are written as such, cubic ones baked to LINEAR keys at ``fps`` and at every key
        (three.js's pointer plugin misreads CUBICSPLINE pointer samplers).
    name : str, optional
        The skin's name (what Blender names the armature; default ``"armature"``).
    tips : bool
        Give every leaf bone with a length a tip joint ``<bone>_end`` at its extent (a skin joint without
        weights, marked ``extras.animkit_tip``), so that bone displays (Blender, three.js's SkeletonHelper) show
        the leaf segments; :func:`animkit.io.gltf.load_scene` folds tips back into the leaves' extents.
    """
    if cubic not in ("exact", "bake"):
        raise InvalidInputError(f"cubic must be 'exact' or 'bake', got {cubic!r}")
    skin_name = name or "armature"
    if not (fps > 0 and np.isfinite(fps)):
        raise InvalidInputError(f"fps must be positive, got {fps}")
    nodes: list[GltfNode] = []
    parents: list[int] = []
    skins: list[GltfSkin] = []
    base = 0
    if skeleton is not None:
        j = len(skeleton.names)
        roots = [b for b in range(j) if skeleton.parents[b] < 0]
        if len(roots) > 1:
            nodes.append(GltfNode("Armature", -1, (), np.zeros(3), np.array([0.0, 0, 0, 1]), np.ones(3)))
            parents.append(-1)
            base = 1
        rest_q = quat_normalize(np.asarray(skeleton.rest_rotations, dtype=float))
        for b in range(j):
            p = int(skeleton.parents[b])
            parent_node = p + base if p >= 0 else (0 if base else -1)
            nodes.append(GltfNode(skeleton.names[b], parent_node, (), np.asarray(skeleton.offsets[b], dtype=float),
                                  rest_q[b], np.ones(3)))
            parents.append(parent_node)
        joints = np.arange(base, base + j, dtype=np.int64)
        if tips:
            taken = set(skeleton.names)
            ext = np.asarray(skeleton.extents, dtype=float)
            scale = max(float(np.abs(np.asarray(skeleton.offsets)).max(initial=0.0)),
                        float(np.abs(ext).max(initial=0.0)), 1e-300)
            extra = []
            for b in range(j):
                if skeleton.children[b] or np.linalg.norm(ext[b]) <= 1e-9 * scale:
                    continue
                tip, k = f"{skeleton.names[b]}_end", 1
                while tip in taken:
                    tip, k = f"{skeleton.names[b]}_end.{k}", k + 1
                taken.add(tip)
                nodes.append(GltfNode(tip, b + base, (), ext[b].copy(), np.array([0.0, 0, 0, 1]), np.ones(3),
                                      extras={"animkit_tip": True}))
                parents.append(b + base)
                extra.append(len(nodes) - 1)
            joints = np.concatenate([joints, np.array(extra, dtype=np.int64)])
    gmeshes: list[GltfMesh] = []
    for mi, m in enumerate(meshes):
        a = _mesh_arrays(m)
        _check_mesh_arrays(a, mi)
        pos = np.asarray(a["positions"], dtype=float)
        jn = a["joints"]
        skinned = skeleton is not None and jn is not None and a["weights"] is not None
        tris = None if a["triangles"] is None else np.asarray(a["triangles"], dtype=np.int64)
        mp = None if a["morph_positions"] is None else np.asarray(a["morph_positions"], dtype=float)
        prim = GltfPrimitive(
            pos, None if a["normals"] is None else np.asarray(a["normals"], dtype=float), tris,
            np.asarray(jn, dtype=np.int64) if skinned else None,
            np.asarray(a["weights"], dtype=float) if skinned else None,
            mp, None if a["morph_normals"] is None else np.asarray(a["morph_normals"], dtype=float),
            4 if tris is not None else 0,
        )
        name = str(a["name"] or f"mesh_{mi}")
        mat = a.get("material")
        if mat is not None:
            names = [m.name for m in materials]
            if isinstance(mat, str) and mat in names:
                mat = names.index(mat)
            if not isinstance(mat, (int, np.integer)) or not 0 <= int(mat) < len(materials):
                raise InvalidInputError(f"mesh {name!r}: material {mat!r} is not one of the {len(materials)} "
                                        f"materials {names}")
            prim = replace(prim, material=int(mat))
        mw = None if a["morph_weights"] is None else np.asarray(a["morph_weights"], dtype=float)
        gmeshes.append(GltfMesh(name, (prim,), mw))
        skin_index = None
        if skinned:
            assert prim.joints is not None
            if prim.joints.shape != pos.shape[:1] + prim.joints.shape[1:] or prim.joints.ndim != 2:
                raise InvalidInputError(f"mesh {name!r}: joints must be (V, K) with V = {pos.shape[0]}")
            if int(np.max(prim.joints, initial=0)) >= len(skeleton.names) or int(np.min(prim.joints)) < 0:
                raise InvalidInputError(f"mesh {name!r}: joint index outside the skeleton's {len(skeleton.names)}")
            skin_index = 0
        nodes.append(GltfNode(name, -1, (), np.zeros(3), np.array([0.0, 0, 0, 1]), np.ones(3), None, mi,
                              skin_index, mw))
        parents.append(-1)
        if skinned and not skins:
            skins.append(_rest_skin(nodes, parents, joints, roots, skin_name))
    if skeleton is not None and not skins:
        # a rig without a skinned mesh still gets its skin, so that the file reads back as a skeleton
        skins.append(_rest_skin(nodes, parents, joints, roots, skin_name))
    cams, cam_nodes = _placed(cameras, GltfCamera, "cameras")
    lits, lit_nodes = _placed(lights, GltfLight, "lights")
    for i, node in enumerate(cam_nodes):
        nodes.append(replace(node, camera=i))
        parents.append(-1)
    for i, node in enumerate(lit_nodes):
        nodes.append(replace(node, light=i))
        parents.append(-1)
    # children from parents
    kids: list[list[int]] = [[] for _ in nodes]
    for i, p in enumerate(parents):
        if p >= 0:
            kids[p].append(i)
    nodes = [replace(n, children=tuple(kids[i])) for i, n in enumerate(nodes)]
    node_of: dict[str, int] = {}
    for i, n in enumerate(nodes):
        node_of.setdefault(n.name, i)
    props = {"materials": tuple(materials), "cameras": cams, "lights": lits}
    anims = [_animation(clip, skeleton, base, nodes, node_of, cubic, fps, props) for clip in clips]
    par = np.array(parents, dtype=np.int64)
    order = np.array(_order(par), dtype=np.int64)
    roots_all = tuple(int(i) for i in np.nonzero(par < 0)[0])
    return GltfDocument(tuple(nodes), tuple(gmeshes), tuple(skins), tuple(anims), (roots_all,), 0, order, par,
                        materials=tuple(materials), cameras=cams, lights=lits)


def _placed(items: Sequence[Any], kind: type[Any], what: str) -> tuple[tuple[Any, ...], list[GltfNode]]:
    """Cameras or lights given bare or as (item, world_from_item) pairs: the items and their root nodes."""
    from ._gltf_read import _decompose

    out, nodes = [], []
    for k, it in enumerate(items):
        m = np.eye(4)
        if isinstance(it, tuple) and len(it) == 2:
            it, m = it[0], np.asarray(it[1], dtype=float)
        if not isinstance(it, kind):
            raise InvalidInputError(f"{what}[{k}] must be a {kind.__name__} or a ({kind.__name__}, (4, 4) "
                                    f"matrix) pair, got {type(it).__name__}")
        if m.shape != (4, 4) or not np.isfinite(m).all():
            raise InvalidInputError(f"{what}[{k}]: the placement must be a finite (4, 4) matrix, got {m.shape}")
        t, q, s = _decompose(m)
        out.append(it)
        nodes.append(GltfNode(it.name or f"{what[:-1]}_{k}", -1, (), t, q, s))
    return tuple(out), nodes


def _pointer_sampler(ch: Channel, family: str, prop: str, index: int, props: dict[str, Any], cubic: str,
                     fps: float) -> tuple[str, GltfSampler]:
    """The pointer and sampler of a material / light / camera channel (see :func:`document_from_rig`)."""
    from ._gltf_props import pointer_of

    if family == "cameras" and prop == "zoom":
        cam = props["cameras"][index]
        if cam.type != "perspective":
            raise InvalidInputError(f"channel {ch.path!r}: zoom needs a perspective camera")
        times = np.asarray(ch.times, dtype=float)
        t = np.unique(np.concatenate([times, _frame_grid(float(times[0]), float(times[-1]), fps)]))
        z = np.asarray(ch.sample(t), dtype=float).reshape(t.size)
        if np.any(z <= 0):
            raise InvalidInputError(f"channel {ch.path!r}: zoom must stay > 0, got {float(z.min()):g}")
        yfov = 2.0 * np.arctan(np.tan(0.5 * cam.yfov) / z)
        interp = "LINEAR" if t.size > 1 else "STEP"
        return pointer_of("cameras", index, "yfov"), GltfSampler(t, yfov[:, None], interp)
    # cubic curves are baked to LINEAR keys at fps (and at every key): three.js's KHR_animation_pointer plugin
    # (1.0.7) reads a CUBICSPLINE pointer sampler's tangents as values; baked keys read the same everywhere
    s = _sampler_for(ch, "bake", fps)
    if family == "materials" and prop == "color" and s.output.shape[1] == 3:  # RGB: keep the material's alpha
        alpha = float(props["materials"][index].base_color[3])

        def pad(v: Array, a: float) -> Array:
            return np.concatenate([v, np.full((v.shape[0], 1), a)], axis=1)

        s = GltfSampler(s.input, pad(s.output, alpha), s.interpolation,
                        None if s.in_tangents is None else pad(s.in_tangents, 0.0),
                        None if s.out_tangents is None else pad(s.out_tangents, 0.0))
    return pointer_of(family, index, prop), s


def _animation(clip: Clip, skeleton: Any, base: int, nodes: list[GltfNode], node_of: dict[str, int], cubic: str,
               fps: float, props: dict[str, Any] | None = None) -> GltfAnimation:
    """The glTF animation of one clip: a sampler and a channel per clip channel (paths: the module docstring)."""
    props = props or {"materials": (), "cameras": (), "lights": ()}
    pointers: list[GltfPointerChannel] = []
    seen_ptr: dict[str, str] = {}
    # the binding validates the bone channels (bones, value shapes, joint kinds) and reads legacy forms
    bound = {b.position: b.prop for b in bind(clip, skeleton).channels} if skeleton is not None else {}
    samplers: list[GltfSampler] = []
    chans: list[GltfChannel] = []
    targets: dict[tuple[int, str], str] = {}
    for i, ch in enumerate(clip.channels):
        cp = parse_path(ch.path, strict=False)
        if cp is not None and cp.family in ("materials", "cameras", "lights"):
            items = props[cp.family]
            names = [_unique_name(items, k) for k in range(len(items))]
            if cp.name not in names:
                raise InvalidInputError(f"clip {clip.name!r}: channel {ch.path!r} names no {cp.family[:-1]} of the "
                                        f"document (it has {names})")
            pointer, sampler = _pointer_sampler(ch, cp.family, cp.prop, names.index(cp.name), props, cubic, fps)
            if pointer in seen_ptr:
                raise InvalidInputError(f"clip {clip.name!r}: channels {seen_ptr[pointer]!r} and {ch.path!r} both "
                                        f"animate {pointer}")
            seen_ptr[pointer] = ch.path
            samplers.append(sampler)
            pointers.append(GltfPointerChannel(len(samplers) - 1, pointer))
            continue
        if cp is None or cp.family not in ("bones", "nodes"):
            raise InvalidInputError(f"clip {clip.name!r}: channel path {ch.path!r} is not bones/<name>/<property>, "
                                    "nodes/<name>/<property> or a material, camera or light property")
        if cp.family == "nodes":
            node = node_of.get(cp.name)
            if node is None:
                alias = [k for k, n in enumerate(nodes) if legacy_name(n.name) == cp.name]
                if len(alias) != 1:
                    raise InvalidInputError(f"clip {clip.name!r}: channel {ch.path!r} names no node of the document")
                node = alias[0]
            prop, sampler = cp.prop, _sampler_for(ch, cubic, fps)
        else:
            if skeleton is None:
                raise InvalidInputError(f"clip {clip.name!r}: channel {ch.path!r} needs a skeleton")
            b = find_bone(skeleton, cp.name, ch.path)
            node = b + base
            what = bound.get(i, cp.prop)  # "scale" is not a pose value: not bound
            piston = skeleton.joint_kinds[b] == "piston"
            if what == "length" or (what == "pose" and piston):
                # a piston's DoF slides the joint along its axis: a translation track (its rotation stays the rest)
                prop, sampler = "translation", _piston_sampler(ch, skeleton, b, fps)
            elif what in ("euler", "angle", "pose"):
                prop, sampler = "rotation", _sampler_for(ch, cubic, fps, (skeleton, b))
            elif what == "rotation":
                # node rotation = R_rest A R_joint A^T: constant factors on both sides of every key
                q_a = quat_from_matrix(np.asarray(skeleton.axes[b], dtype=float))
                left = quat_multiply(quat_normalize(np.asarray(skeleton.rest_rotations[b], dtype=float)), q_a)
                prop, sampler = "rotation", _sampler_for(ch, cubic, fps, left=left, right=quat_conjugate(q_a))
            elif what == "translation":
                prop = "translation"
                sampler = _sampler_for(ch, cubic, fps, offset=np.asarray(skeleton.offsets[b], dtype=float))
            else:  # position (the node translation itself), scale
                prop = "translation" if what == "position" else what
                sampler = _sampler_for(ch, cubic, fps)
        if (node, prop) in targets:
            raise InvalidInputError(
                f"clip {clip.name!r}: channels {targets[(node, prop)]!r} and {ch.path!r} both animate the "
                f"{prop} of node {nodes[node].name!r}")
        targets[(node, prop)] = ch.path
        samplers.append(sampler)
        chans.append(GltfChannel(len(samplers) - 1, node, prop))
    return GltfAnimation(clip.name, tuple(chans), tuple(samplers), tuple(pointers))


def _order(parents: NDArray[np.int64]) -> list[int]:
    kids: list[list[int]] = [[] for _ in parents]
    for i, p in enumerate(parents):
        if p >= 0:
            kids[int(p)].append(i)
    out = [i for i, p in enumerate(parents) if p < 0]
    head = 0
    while head < len(out):
        out.extend(kids[out[head]])
        head += 1
    return out
