"""The default character: a procedural humanoid rig, a swept-surface skin mesh and capsule skin weights.

Everything is built by code (no download, no data file needed), in the lecture's terms:

* :func:`humanoid_skeleton` -- a lecture (Scotty3D-style) rig of 26 bones: every bone starts at its parent's tip
  (``offset = parent extent``), has an ``extent`` (base to tip), a capsule ``radius`` and a joint kind with
  human-like limits: elbows and knees are hinges (flexing one way only), the neck and head are tightly limited
  ball joints, shoulders, hips, wrists and ankles are limited ball joints, the two pelvis connectors are fixed and
  the root (``hips``) is free.  The last five bones are a ponytail: a fixed connector ``hair`` from the crown to
  the back of the head and four ball joints ``ponytail_1..4`` (:data:`PONYTAIL`) that spring bones swing
  (:func:`humanoid_springs`).  Y is up, the character faces ``+z`` (glTF / three.js), its left is ``+x``; lengths
  are metres (1.75 m tall).
* :func:`humanoid_mesh` -- a closed skin around the bones, swept along Catmull-Rom curves
  (:func:`animkit.splines.make`) through the joints with a radius profile: torso (elliptic), two arms, two legs,
  head and feet, about 4000 vertices with normals and per-vertex colours (shirt, skin, trousers, shoes).
* :func:`humanoid_rig_path` -- the same rig saved as a JSON rig in the package data
  (``animkit/data/humanoid.rig.json``, degrees; ``animkit.load`` reads it; the root loads as a ball joint, the
  JSON rig format has no free joints).
* :func:`default_character` -- both plus the lecture's capsule weights
  (:func:`animkit.skinning.skeleton_capsule_weights`, four influences per vertex; the body's vertices use the body's
  bones only and the ponytail's its own bones, so a swinging ponytail never drags the scalp) and its spring bones,
  as a :class:`Character`, which can pose and skin itself (:meth:`Character.skin`).

Joint values are radians; ball joints use the lecture's Euler order ``"ZYX"`` (``Rz Ry Rx``) about each bone's
lecture axes (:func:`animkit.rig.lecture_axes`): for a bone pointing down (arms, legs), ``x`` is the lateral axis
and a positive ``x`` rotation swings the bone backwards.  Hinges turn about their bone's ``x`` axis (component 0
of the pose), so a hinge pose is also a valid Euler pose (what glTF export assumes).  :data:`LIMB_SIGNS` tells
which sign of ``x`` flexes each limb joint.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import InvalidInputError
from ..rig import Skeleton, forward_kinematics
from ..skinning import SkinWeights, capsule_weights, skin, vertex_normals
from ..skinning.lbs import Method

if TYPE_CHECKING:  # dynamics is imported when the springs are built
    from ..dynamics import SpringBones

__all__ = [
    "BONE_NAMES",
    "LIMB_SIGNS",
    "PONYTAIL",
    "Character",
    "default_character",
    "humanoid_bones",
    "humanoid_mesh",
    "humanoid_rig_path",
    "humanoid_skeleton",
    "humanoid_springs",
]

Array = NDArray[np.float64]

_D = math.pi / 180.0

PONYTAIL_BONES = 4
PONYTAIL: tuple[str, ...] = tuple(f"ponytail_{k}" for k in range(1, PONYTAIL_BONES + 1))

# Which sign of the x rotation bends a joint the natural way (flexion): +1 or -1.
LIMB_SIGNS = {"forearm": -1.0, "shin": +1.0, "thigh": -1.0, "upper_arm": -1.0, "spine": +1.0, "neck": +1.0}

COLORS = {
    "shirt": (0.20, 0.42, 0.78),
    "skin": (0.93, 0.74, 0.60),
    "trousers": (0.22, 0.24, 0.30),
    "shoes": (0.35, 0.20, 0.12),
    "hair": (0.25, 0.16, 0.10),
}


def _deg(lo: float, hi: float) -> tuple[float, float]:
    return (lo * _D, hi * _D)


def _mirror(limits: dict[str, tuple[float, float]]) -> dict[str, tuple[float, float]]:
    """Limits of the right-side twin of a left-side ball joint.

    Mirroring the rig in x keeps each bone's lecture x axis (it is built from e_x) but flips the sense of the
    y (twist) and z (swing in the frontal plane) rotations, so those ranges are negated.
    """
    out = dict(limits)
    for k in ("y", "z"):
        if k in out:
            lo, hi = out[k]
            out[k] = (-hi, -lo)
    return out


def humanoid_bones(height: float = 1.75) -> list[dict[str, Any]]:
    """The bone descriptions of the default humanoid, as :meth:`animkit.rig.Skeleton.from_lecture` takes them.

    Parameters
    ----------
    height : float
        Standing height in metres (default 1.75); every length scales with it.

    Returns
    -------
    list of dict
        Parents first; keys ``name``, ``parent``, ``extent`` (metres), ``radius`` (capsule radius of the skin
        weights, metres), ``joint`` and ``limits`` (radians).
    """
    if not (height > 0 and math.isfinite(height)):
        raise InvalidInputError(f"height must be a positive number of metres, got {height!r}")
    s = height / 1.75
    arm_dir = np.array([math.sin(18 * _D), -math.cos(18 * _D), 0.0])  # arms hang 18 degrees out (A-pose)

    def v(*xyz: float) -> list[float]:
        return [s * c for c in xyz]

    spine_lim = {"x": _deg(-25, 45), "y": _deg(-35, 35), "z": _deg(-25, 25)}
    bones: list[dict[str, Any]] = [
        {"name": "hips", "parent": None, "extent": v(0, 0.10, 0), "radius": s * 0.17, "joint": "free"},
        {"name": "spine", "parent": "hips", "extent": v(0, 0.18, 0), "radius": s * 0.19, "joint": "ball",
         "limits": spine_lim},
        {"name": "chest", "parent": "spine", "extent": v(0, 0.22, 0), "radius": s * 0.21, "joint": "ball",
         "limits": spine_lim},
        {"name": "neck", "parent": "chest", "extent": v(0, 0.09, 0.01), "radius": s * 0.08, "joint": "ball",
         "limits": {"x": _deg(-30, 40), "y": _deg(-50, 50), "z": _deg(-25, 25)}},
        {"name": "head", "parent": "neck", "extent": v(0, 0.21, 0.01), "radius": s * 0.14, "joint": "ball",
         "limits": {"x": _deg(-30, 30), "y": _deg(-30, 30), "z": _deg(-20, 20)}},
    ]
    for side, sx in (("l", 1.0), ("r", -1.0)):
        shoulder = {"x": _deg(-20, 20), "y": _deg(-10, 10), "z": _deg(-15, 25)}
        upper = {"x": _deg(-160, 50), "y": _deg(-90, 60), "z": _deg(-150, 30)}  # flex fwd < 0, raise side z < 0
        hand = {"x": _deg(-70, 80), "y": _deg(-30, 30), "z": _deg(-25, 35)}
        if side == "r":
            shoulder, upper, hand = _mirror(shoulder), _mirror(upper), _mirror(hand)
        a = arm_dir * np.array([sx, 1.0, 1.0])
        bones += [
            {"name": f"shoulder_{side}", "parent": "chest", "extent": v(sx * 0.16, -0.03, 0.0), "radius": s * 0.09,
             "joint": "ball", "limits": shoulder},
            {"name": f"upper_arm_{side}", "parent": f"shoulder_{side}", "extent": list(s * 0.28 * a),
             "radius": s * 0.085, "joint": "ball", "limits": upper},
            {"name": f"forearm_{side}", "parent": f"upper_arm_{side}", "extent": list(s * 0.26 * a),
             "radius": s * 0.075, "joint": "hinge", "axis": "x", "limits": _deg(-150, 0)},
            {"name": f"hand_{side}", "parent": f"forearm_{side}", "extent": list(s * 0.17 * a), "radius": s * 0.07,
             "joint": "ball", "limits": hand},
        ]
    for side, sx in (("l", 1.0), ("r", -1.0)):
        thigh = {"x": _deg(-110, 30), "y": _deg(-40, 40), "z": _deg(-45, 20)}  # flex fwd < 0, abduct z < 0
        foot = {"x": _deg(-45, 30), "y": _deg(-20, 20), "z": _deg(-20, 20)}
        if side == "r":
            thigh, foot = _mirror(thigh), _mirror(foot)
        bones += [
            {"name": f"pelvis_{side}", "parent": "hips", "extent": v(sx * 0.095, -0.14, 0.0), "radius": s * 0.13,
             "joint": "fixed"},
            {"name": f"thigh_{side}", "parent": f"pelvis_{side}", "extent": v(0.0, -0.41, 0.0), "radius": s * 0.12,
             "joint": "ball", "limits": thigh},
            {"name": f"shin_{side}", "parent": f"thigh_{side}", "extent": v(0.0, -0.42, 0.0), "radius": s * 0.10,
             "joint": "hinge", "axis": "x", "limits": _deg(0, 140)},
            {"name": f"foot_{side}", "parent": f"shin_{side}", "extent": v(0.0, -0.04, 0.16), "radius": s * 0.10,
             "joint": "ball", "limits": foot},
        ]
    # the ponytail: a fixed connector from the crown to the back of the head, then four free-swinging bones
    # (driven by spring bones, :func:`humanoid_springs`; their limits span every rotation: hair swings freely)
    hang = {"x": _deg(-180, 180), "y": _deg(-90, 90), "z": _deg(-180, 180)}
    bones.append({"name": "hair", "parent": "head", "extent": v(0, -0.075, -0.115), "radius": 0.0,
                  "joint": "fixed"})
    parent = "hair"
    for k in range(1, PONYTAIL_BONES + 1):
        bones.append({"name": f"ponytail_{k}", "parent": parent, "extent": v(0, -0.072, -0.022),
                      "radius": s * 0.05, "joint": "ball", "limits": hang})
        parent = f"ponytail_{k}"
    return bones


BONE_NAMES: tuple[str, ...] = tuple(b["name"] for b in humanoid_bones())


def humanoid_skeleton(height: float = 1.75) -> Skeleton:
    """The default humanoid rig (26 bones with the ponytail, lecture rig, hips at ``0.95 * height / 1.75`` above the
    ground).

    See the module docstring for axes, units and limits.  The bind pose is the rest pose (all angles 0): an
    A-pose with the arms 18 degrees out from the body.
    """
    s = height / 1.75
    return Skeleton.from_lecture(humanoid_bones(height), base=(0.0, 0.93 * s, 0.0))


def humanoid_rig_path() -> Path:
    """Path of the default humanoid as a JSON rig file shipped in the package data (``data/humanoid.rig.json``).

    ``animkit.load(humanoid_rig_path()).skeleton`` equals :func:`humanoid_skeleton` except that the root is a
    ``"ball"`` joint (JSON rigs have no free joints).  Regenerate it with
    ``python scripts/make_humanoid_rig.py``.
    """
    return Path(__file__).resolve().parents[1] / "data" / "humanoid.rig.json"


# ----------------------------------------------------------------------------------------------- the mesh
def _sweep(points: Array, radii: ArrayLike, *, ref: ArrayLike, spacing: float, n_around: int,
           scale: tuple[float, float] = (1.0, 1.0), caps: tuple[bool, bool] = (True, True),
           n_cap: int = 4) -> tuple[Array, NDArray[np.int64], Array]:
    """A closed tube swept along a Catmull-Rom curve through ``points`` (n, 3) with radii (n,) at the points.

    The curve is parameterized by chord length and sampled every ``spacing``; the cross-section is an ellipse
    with half-axes ``radius * scale`` along ``n`` (``ref`` projected off the tangent) and ``b = t x n``.  Ends
    get hemispherical caps.  Returns positions (V, 3), triangles (T, 3) (counter-clockwise seen from outside)
    and the curve parameter of each vertex in [0, 1] (for colouring).
    """
    from ..splines import make

    p = np.asarray(points, dtype=float)
    r = np.asarray(radii, dtype=float)
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])
    curve = make("catmull-rom", s, p)
    prof = make("catmull-rom", s, r) if len(p) > 2 else make("linear", s, r)
    n_rings = max(2, math.ceil(s[-1] / spacing) + 1)
    u = np.linspace(0.0, s[-1], n_rings)
    # a few hundred samples once per build: numpy (a compiled kernel would cost more to ready than it saves)
    c = np.asarray(curve(u, backend="numpy"))
    t = np.asarray(curve(u, nu=1, backend="numpy"))
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    rr = np.maximum(np.asarray(prof(u, backend="numpy")), 1e-4)
    ref_v = np.asarray(ref, dtype=float)
    n = ref_v - (t @ ref_v)[:, None] * t
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    b = np.cross(t, n)
    # caps: rings pulled in along the end tangent on a quarter circle, then a pole vertex
    centers, tangents, ring_r, offsets = [c], [t], [rr], [np.zeros(n_rings)]
    phi = np.linspace(0.0, math.pi / 2, n_cap + 1)[1:-1]
    pre = post = 0
    if caps[0] and phi.size:
        centers.insert(0, np.repeat(c[:1], phi.size, 0))
        tangents.insert(0, np.repeat(t[:1], phi.size, 0))
        ring_r.insert(0, rr[0] * np.cos(phi[::-1]))
        offsets.insert(0, -rr[0] * np.sin(phi[::-1]))
        pre = phi.size
    if caps[1] and phi.size:
        centers.append(np.repeat(c[-1:], phi.size, 0))
        tangents.append(np.repeat(t[-1:], phi.size, 0))
        ring_r.append(rr[-1] * np.cos(phi))
        offsets.append(rr[-1] * np.sin(phi))
        post = phi.size
    C = np.concatenate(centers)
    T = np.concatenate(tangents)
    R = np.concatenate(ring_r)
    O = np.concatenate(offsets)
    N = np.concatenate([np.repeat(n[:1], pre, 0), n, np.repeat(n[-1:], post, 0)])
    B = np.concatenate([np.repeat(b[:1], pre, 0), b, np.repeat(b[-1:], post, 0)])
    m = C.shape[0]
    ang = np.linspace(0.0, 2 * math.pi, n_around, endpoint=False)
    ca, sa = np.cos(ang), np.sin(ang)
    ring = (C + O[:, None] * T)[:, None, :] + R[:, None, None] * (
        scale[0] * ca[None, :, None] * N[:, None, :] + scale[1] * sa[None, :, None] * B[:, None, :])
    pos = ring.reshape(-1, 3)
    param = np.concatenate([np.zeros(pre), u / s[-1], np.ones(post)])
    par = np.repeat(param, n_around)
    # quads between consecutive rings; (n, b, t) is right-handed so (i, i+1 around, next ring) faces outward
    i = np.arange(m - 1)[:, None] * n_around
    j = np.arange(n_around)[None, :]
    j1 = (j + 1) % n_around
    a0, a1, b0, b1 = i + j, i + j1, i + n_around + j, i + n_around + j1
    tris = np.concatenate([np.stack([a0, a1, b1], -1).reshape(-1, 3), np.stack([a0, b1, b0], -1).reshape(-1, 3)])
    extra_pos, extra_tris, extra_par = [], [], []
    v0 = pos.shape[0]
    if caps[0]:
        pole = c[0] - rr[0] * t[0]
        extra_pos.append(pole)
        extra_par.append(0.0)
        k = v0
        ring0 = np.arange(n_around)
        extra_tris.append(np.stack([np.full(n_around, k), (ring0 + 1) % n_around, ring0], -1))
        v0 += 1
    if caps[1]:
        pole = c[-1] + rr[-1] * t[-1]
        extra_pos.append(pole)
        extra_par.append(1.0)
        last = (m - 1) * n_around + np.arange(n_around)
        last1 = (m - 1) * n_around + (np.arange(n_around) + 1) % n_around
        extra_tris.append(np.stack([last, last1, np.full(n_around, v0)], -1))
    if extra_pos:
        pos = np.concatenate([pos, np.asarray(extra_pos)])
        tris = np.concatenate([tris, *extra_tris])
        par = np.concatenate([par, extra_par])
    return pos, tris.astype(np.int64), par


def humanoid_mesh(skeleton: Skeleton | None = None, *, detail: float = 1.0
                  ) -> tuple[Array, NDArray[np.int64], Array, Array]:
    """A closed skin around the default humanoid's bones in bind pose.

    Parameters
    ----------
    skeleton : Skeleton, optional
        A rig with the default humanoid's bone names (default :func:`humanoid_skeleton`).
    detail : float
        Resolution factor (1: about 4000 vertices; rings every 2.2 cm).

    Returns
    -------
    positions : (V, 3)
        Bind-pose vertex positions, metres, the rig's local space.
    triangles : (T, 3) int64
        Counter-clockwise seen from outside (outward normals by the right-hand rule).
    normals : (V, 3)
        Area-weighted unit vertex normals.
    colors : (V, 3)
        RGB in [0, 1]: shirt, skin, trousers, shoes, hair.
    """
    sk = humanoid_skeleton() if skeleton is None else skeleton
    return _assemble(_mesh_parts(sk, detail))


def _mesh_parts(sk: Skeleton, detail: float) -> list[tuple[Array, NDArray[np.int64], Array]]:
    """The mesh's closed parts (positions, triangles, colours); the ponytail tube, when the rig has one, last."""
    if not (detail > 0 and math.isfinite(detail)):
        raise InvalidInputError(f"detail must be a positive number, got {detail!r}")
    fk = forward_kinematics(sk, sk.zero_pose(), backend="numpy")
    base, tip = fk.positions, fk.tips

    def J(name: str) -> int:
        return sk.index(name)

    h = float(tip[J("head"), 1])  # head top, for scale
    sc = h / 1.75
    sp = 0.022 * sc / detail
    na = max(8, round(16 * detail))
    parts: list[tuple[Array, NDArray[np.int64], Array]] = []
    zf, xl = np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0])

    # torso: pelvis bottom -> hips -> waist -> chest -> neck base -> neck top (elliptic: wide in x, thin in z)
    hb = base[J("hips")]
    up = np.array([0.0, sc, 0.0])
    pts = np.array([hb - 0.12 * up, hb, base[J("spine")] + 0.06 * up, base[J("chest")] + 0.1 * up,
                    tip[J("chest")] - 0.05 * up, tip[J("neck")]])
    rad = np.array([0.11, 0.125, 0.115, 0.13, 0.12, 0.045]) * sc
    p_, t_, u_ = _sweep(pts, rad, ref=zf, spacing=sp, n_around=int(1.5 * na), scale=(0.72, 1.35))
    col = np.where((u_ < 0.18)[:, None], COLORS["trousers"], COLORS["shirt"])
    col = np.where((u_ > 0.9)[:, None], COLORS["skin"], col)
    parts.append((p_, t_, col))
    # head: an egg from the neck top to the crown
    hd0, hd1 = base[J("head")], tip[J("head")]
    pts = np.array([hd0 + 0.05 * (hd1 - hd0), hd0 + 0.45 * (hd1 - hd0), hd1 - 0.15 * (hd1 - hd0)])
    p_, t_, u_ = _sweep(pts, np.array([0.075, 0.1, 0.09]) * sc, ref=zf, spacing=sp * 0.7, n_around=na + 4,
                        n_cap=6)
    p_ = p_ + np.array([0.0, 0.0, 0.01 * sc])
    col = np.where((u_ > 0.55)[:, None] & (p_[:, 2:3] < hd0[2] + 0.04 * sc), COLORS["hair"], COLORS["skin"])
    parts.append((p_, t_, col))
    for side in ("l", "r"):
        # arm: shoulder joint inside the chest -> elbow -> wrist -> fingertips
        sh, ua, fa, hd = (J(f"{n}_{side}") for n in ("shoulder", "upper_arm", "forearm", "hand"))
        pts = np.array([base[sh] + 0.55 * (tip[sh] - base[sh]), base[ua], base[fa], base[hd],
                        base[hd] + 0.5 * (tip[hd] - base[hd]), tip[hd]])
        rad = np.array([0.055, 0.055, 0.045, 0.034, 0.04, 0.025]) * sc
        p_, t_, u_ = _sweep(pts, rad, ref=zf, spacing=sp, n_around=na, scale=(0.9, 1.0))
        cut = 0.45
        col = np.where((u_ < cut)[:, None], COLORS["shirt"], COLORS["skin"])
        parts.append((p_, t_, col))
        # leg: hip joint -> knee -> ankle
        th, sh_, ft = (J(f"{n}_{side}") for n in ("thigh", "shin", "foot"))
        pts = np.array([base[th] + 0.08 * up, base[th], base[sh_], base[ft] + 0.02 * up])
        rad = np.array([0.085, 0.08, 0.055, 0.045]) * sc
        p_, t_, u_ = _sweep(pts, rad, ref=zf, spacing=sp, n_around=na, caps=(True, True))
        parts.append((p_, t_, np.broadcast_to(COLORS["trousers"], p_.shape)))
        # foot: heel -> toes, flat on the ground
        heel = base[ft] + np.array([0.0, -0.03 * sc, -0.035 * sc])
        toe = tip[ft] + np.array([0.0, 0.0, 0.02 * sc])
        toe[1] = heel[1] + 0.0
        pts = np.array([heel, 0.5 * (heel + toe) + 0.01 * up, toe])
        p_, t_, u_ = _sweep(pts, np.array([0.045, 0.05, 0.035]) * sc, ref=xl, spacing=sp, n_around=na,
                            scale=(1.0, 0.7))
        parts.append((p_, t_, np.broadcast_to(COLORS["shoes"], p_.shape)))
    if all(n in sk.names for n in ("hair", *PONYTAIL)):
        # ponytail: a tapered tube from the connector's tip through the ponytail bones' tips
        pts = np.array([tip[J("hair")]] + [tip[J(n)] for n in PONYTAIL])
        rad = np.linspace(0.03, 0.012, len(pts)) * sc
        p_, t_, _ = _sweep(pts, rad, ref=xl, spacing=sp, n_around=max(8, na // 2))
        parts.append((p_, t_, np.broadcast_to(COLORS["hair"], p_.shape)))
    return parts


def _assemble(parts: list[tuple[Array, NDArray[np.int64], Array]]) -> tuple[Array, NDArray[np.int64], Array, Array]:
    pos_l, tri_l, col_l = [], [], []
    off = 0
    for p_, t_, c_ in parts:
        pos_l.append(p_)
        tri_l.append(t_ + off)
        col_l.append(np.asarray(c_, dtype=float))
        off += p_.shape[0]
    positions = np.concatenate(pos_l)
    triangles = np.concatenate(tri_l).astype(np.int64)
    colors = np.concatenate(col_l)
    normals = vertex_normals(positions, triangles)
    return positions, triangles, normals, colors


# ----------------------------------------------------------------------------------------------- character
@dataclass(frozen=True, eq=False)
class Character:
    """A rig with its skin: the static model the demo animates.

    Attributes
    ----------
    name : str
    skeleton : Skeleton
    positions : (V, 3)
        Bind-pose vertices (the rig's local space, metres).
    triangles : (T, 3) int64
    normals : (V, 3)
        Bind-pose unit normals.
    colors : (V, 3)
        Per-vertex RGB in [0, 1].
    weights : SkinWeights
        Capsule weights (four influences per vertex, summing to 1).
    springs : animkit.dynamics.SpringBones or None
        The character's spring chains and colliders (the default humanoid: its ponytail, :func:`humanoid_springs`).

    Arrays are read-only.  The object also works as a mesh for :func:`animkit.io.gltf.export_glb`
    (``positions``, ``normals``, ``triangles``, ``weights``).
    """

    name: str
    skeleton: Skeleton
    positions: Array
    triangles: NDArray[np.int64]
    normals: Array
    colors: Array
    weights: SkinWeights
    springs: SpringBones | None = None

    @property
    def n_vertices(self) -> int:
        return int(self.positions.shape[0])

    def skin(self, pose: ArrayLike, translations: ArrayLike | None = None, *, method: Method = "lbs",
             backend: str = "auto") -> Array:
        """Skinned vertex positions (..., V, 3) for poses (..., J, 3) (radians) and optional translations.

        Linear blend skinning (``method="lbs"``, the lecture's) or dual quaternions (``"dqs"``) with the
        character's capsule weights; one call for any number of frames.  ``backend`` ("auto", "numpy",
        "numba") goes to forward kinematics and LBS.
        """
        fk = forward_kinematics(self.skeleton, pose, translations, backend=backend)
        return np.asarray(skin(self.positions, self.weights, fk.pose_from_bind, method=method, backend=backend))

    def bone_weights(self, bone: int | str) -> Array:
        """Weight of one bone at every vertex (V,), e.g. for a heat map."""
        j = self.skeleton.index(bone) if isinstance(bone, str) else int(bone)
        if not 0 <= j < self.skeleton.n_bones:
            raise InvalidInputError(f"bone index must be in [0, {self.skeleton.n_bones}), got {bone!r}")
        w = np.asarray(self.weights.weights)
        return np.asarray(np.where(np.asarray(self.weights.indices) == j, w, 0.0).sum(axis=1))


def _ro(a: Any) -> Any:
    a = np.array(a, copy=True)
    a.setflags(write=False)
    return a


@lru_cache(maxsize=4)
def default_character(detail: float = 1.0) -> Character:
    """The built-in humanoid: :func:`humanoid_skeleton`, :func:`humanoid_mesh` and capsule weights (k = 4).

    Cached: the same immutable object is returned for the same ``detail``.  Takes about 0.1 s to build.
    """
    sk = humanoid_skeleton()
    parts_mesh = _mesh_parts(sk, detail)
    pos, tris, nrm, col = _assemble(parts_mesh)
    # the lecture's capsules: each bone's bind-pose segment (joint origin -> tip) with the rig's radii; the
    # ponytail's vertices (the last part of the mesh, hair coloured, behind the head) bind to the ponytail's bones
    # only and every other vertex to the body's bones only (a radius of 0 gives a bone no weight)
    fk = forward_kinematics(sk, sk.zero_pose(), backend="numpy")
    hair_bones = np.isin(np.arange(sk.n_bones), [sk.index(n) for n in ("hair", *PONYTAIL)])
    n_tail = parts_mesh[-1][0].shape[0]
    body, tail = slice(0, pos.shape[0] - n_tail), slice(pos.shape[0] - n_tail, pos.shape[0])
    parts = []
    for sel, keep in ((body, ~hair_bones), (tail, hair_bones)):
        radii = np.where(keep, sk.radii, 0.0)
        parts.append(capsule_weights(pos[sel], fk.positions, fk.tips, radii, k=4, fallback="error", backend="numpy"))
    w = SkinWeights(np.concatenate([p.indices for p in parts]), np.concatenate([p.weights for p in parts]),
                    sk.n_bones)
    return Character("animkit humanoid", sk, _ro(pos), _ro(tris), _ro(nrm), _ro(col), w, humanoid_springs(sk))


def humanoid_springs(skeleton: Skeleton | None = None) -> SpringBones:
    """The ponytail's spring bones (:class:`animkit.dynamics.SpringBones`) on the default humanoid.

    One chain ``ponytail_1..4`` (stiffness 1.2, gravity_power 0.6, drag_force 0.35, hit_radius 0.02 m, the
    spec's parameters) colliding with a sphere on the head and capsules on the neck and chest.
    """
    from ..dynamics import ColliderGroup, SpringBones, SpringChain, SpringCollider

    sk = humanoid_skeleton() if skeleton is None else skeleton
    s = float(np.linalg.norm(sk.extents[sk.index("head")])) / 0.21  # height / 1.75
    colliders = [
        SpringCollider("head", 0.1 * s, (0.0, 0.095 * s, 0.015 * s), name="head"),
        SpringCollider("neck", 0.06 * s, (0.0, 0.0, 0.0), (0.0, 0.09 * s, 0.01 * s), name="neck"),
        SpringCollider("chest", 0.09 * s, (0.0, 0.05 * s, 0.0), (0.0, 0.2 * s, 0.0), name="upper back"),
    ]
    chain = SpringChain(PONYTAIL, stiffness=1.2, gravity_power=0.6, drag_force=0.35, hit_radius=0.02 * s,
                        collider_groups=(0,), name="ponytail")
    return SpringBones(sk, [chain], colliders, [ColliderGroup((0, 1, 2), "body")])
