"""Which target bone follows which source bone: names, conventions, structure, and user maps.

:func:`map_bones` pairs the bones of a source skeleton (the motion's) with those of a target skeleton (the
character's) and returns a :class:`BoneMapping`: the pairs with a confidence each, and the unmapped bones of both
sides.  It works in three layers:

1. **Names.**  A bone name is read as ``<namespace>:<prefix><side><body part><side><index>``: namespaces
   (``mixamorig:``, ``Armature|``) and rig prefixes (``DEF-``, ``ORG-``, ``Bip01``, ``CC_Base_``...) are dropped;
   the side comes from ``Left``/``Right``, ``L``/``R`` before a capital (CMU's ``LHipJoint``), ``.L``/``_l``/
   ``-R``/`` L`` suffixes or ``_L_`` infixes (Blender, Rigify, glTF samples); the body part is looked up in the
   aliases of CMU/BVH (``LeftUpLeg``, ``LeftLeg``, ``LowerBack``, ``LHipJoint``; the 3ds Max release's
   ``LeftHip``, ``LeftKnee``, ``LeftCollar``, ``LeftWrist``), Mixamo, Blender/Rigify (``thigh.L``, ``shin.L``,
   ``upper_arm.L``, ``forearm.L``), Unreal (``upperarm_l``, ``calf_l``, ``ball_l``) and the built-in humanoid
   (:data:`animkit.characters.BONE_NAMES`).  Some words mean different bones in different conventions
   (``Shoulder`` is the collarbone for Mixamo and CMU's MotionBuilder release, the upper arm for its 3ds Max
   release; a sided ``Hip`` is a thigh or a pelvis connector): those are resolved by the structure.
2. **Structure** (the fallback for names that say nothing, such as CesiumMan's ``leg_joint_L_1``): the hips are
   the bone where two downward chains (legs) and one upward chain branch, the chest is where two sideways chains
   (arms) and one upward chain (neck) branch, the head ends the neck chain.  Along a leg the thigh and shin are
   the two longest consecutive segments (foot and toe follow; a bone before the thigh is a pelvis connector such
   as CMU's ``LHipJoint``); along an arm the hand is the first bone where the fingers branch (or the chain's end),
   the forearm and upper arm are the two segments before it (zero-length bones skipped), a bone before them is the
   collarbone.  Sides without a name token come from the rest position: ``+x`` is the character's left (glTF,
   BVH and the built-in humanoid face ``+z`` with ``y`` up).
3. **Spine and neck chains** have different bone counts in every convention (CMU: ``LowerBack, Spine`` between
   hips and chest; the humanoid: ``spine``; Mixamo: ``Spine, Spine1``).  Their bones are paired in order by how
   much of the hips-to-chest (chest-to-head) height their segments share, with a bonus for equal names.

Bones with the same role on both sides pair; bones without a role pair when their names are equal (fingers of two
rigs of one convention).  Each bone is used once.  A user map (``{target: source}``, e.g. from ``--map
MAP.json``) overrides the automatic pairs of the bones it names (``null`` unmaps a target bone).  With the world-
space transfer of :mod:`animkit.retarget.solve`, a source bone without a target *folds* its rotation into its
mapped descendants (their world orientation includes it: CMU's ``LHipJoint`` and ``LowerBack``), and a target bone
without a source keeps its rest pose relative to its parent.
"""

from __future__ import annotations

import json
import os
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._fileio import read_json
from ..errors import InputFileError, InvalidInputError
from ..rig import Skeleton, bind_pose

__all__ = [
    "BoneMapping",
    "BonePair",
    "BoneRoles",
    "bone_roles",
    "load_bone_map",
    "map_bones",
    "name_parts",
]

Array = NDArray[np.float64]

# ------------------------------------------------------------------------------------------------ names

# rig prefixes dropped before reading the body part (case-insensitive, after the namespace)
_PREFIXES = ("mixamorig", "def-", "org-", "mch-", "cc_base_", "bip001", "bip01", "j_bip_c_", "j_bip_", "bn_",
             "b_", "jnt_", "skeleton_")

# body part word (lower case, separators removed) -> the roles it can mean; sided roles get ".l"/".r" later
_SIDED: dict[str, tuple[str, ...]] = {
    "hipjoint": ("hip_joint",), "pelvis": ("hip_joint",), "hip": ("thigh", "hip_joint"),
    "upleg": ("thigh",), "upperleg": ("thigh",), "thigh": ("thigh",), "femur": ("thigh",),
    "leg": ("shin",), "lowerleg": ("shin",), "shin": ("shin",), "calf": ("shin",), "knee": ("shin",),
    "tibia": ("shin",), "foot": ("foot",), "ankle": ("foot",), "toebase": ("toe",), "toe": ("toe",),
    "toes": ("toe",), "ball": ("toe",),
    "clavicle": ("clavicle",), "collar": ("clavicle",), "collarbone": ("clavicle",),
    "shoulder": ("clavicle", "upper_arm"), "arm": ("upper_arm",), "upperarm": ("upper_arm",),
    "humerus": ("upper_arm",), "forearm": ("forearm",), "lowerarm": ("forearm",), "elbow": ("forearm",),
    "hand": ("hand",), "wrist": ("hand",),
}
_UNSIDED: dict[str, tuple[str, ...]] = {"hips": ("hips",), "hip": ("hips",), "pelvis": ("hips",),
                                        "head": ("head",)}
_SIDE_WORDS = {"left": "l", "right": "r", "l": "l", "r": "r"}
_ROLE_ORDER = ("hips", "chest", "head", "hip_joint", "thigh", "shin", "foot", "toe", "clavicle", "upper_arm",
               "forearm", "hand")


@dataclass(frozen=True)
class NameParts:
    """What a bone name says: ``side`` ("l", "r" or ""), the body-part ``word`` (lower case, no separators,
    no digits), the trailing ``index`` ("" when none) and the ``key`` (namespace-free, lower-case name used
    for equal-name matching)."""

    side: str
    word: str
    index: str
    key: str


def name_parts(name: str) -> NameParts:
    """Split a bone name into side, body-part word and index (see the module docstring).

    Examples: ``"mixamorig:LeftUpLeg"`` -> ("l", "upleg", ""); ``"LHipJoint"`` -> ("l", "hipjoint", "");
    ``"DEF-upper_arm.L.001"`` -> ("l", "upperarm", "001"); ``"leg_joint_R_2"`` -> ("r", "legjoint", "2");
    ``"Spine1"`` -> ("", "spine", "1"); ``"forearm_l"`` -> ("l", "forearm", "").
    """
    base = re.split(r"[:|]", name)[-1].strip()
    key = base.lower()
    low = base.lower()
    for p in _PREFIXES:
        if low.startswith(p) and len(base) > len(p):
            base = base[len(p):].lstrip("_-. ")
            low = base.lower()
            break
    side = ""
    # trailing index (".001", "_02", "1"): kept apart so that the side suffix before it is found
    m = re.search(r"[._\- ]?(\d+)$", base)
    index = ""
    if m:
        index = m.group(1)
        base = base[: m.start()]
    patterns = [
        (r"^(Left|Right)(?=[A-Z0-9_\-. ]|$)", 1),
        (r"^(left|right)[_\-. ]", 1),
        (r"^(L|R)(?=[A-Z][a-z])", 1),
        (r"^(L|R|l|r)[_\-. ]", 1),
        (r"[_\-. ](L|R|l|r|Left|Right|left|right)$", 1),
        (r"(?<=[a-z])(Left|Right)$", 1),
        (r"[_\-. ](L|R|l|r)[_\-. ]", 1),
    ]
    for pat, grp in patterns:
        mm = re.search(pat, base)
        if mm:
            side = _SIDE_WORDS[mm.group(grp).lower()]
            base = (base[: mm.start()] + " " + base[mm.end():]).strip()
            break
    if not side:
        # CMU's 3ds Max release: lower-case "lhand", "rhand"; only in front of a known body part
        mm = re.match(r"^([lr])([a-z]+)$", base)
        if mm and mm.group(2) in _SIDED:
            side, base = mm.group(1), mm.group(2)
    word = re.sub(r"[^a-z]", "", base.lower())
    if not index:
        m2 = re.search(r"(\d+)$", re.sub(r"[^a-z0-9]", "", base.lower()))
        index = m2.group(1) if m2 else ""
    return NameParts(side, word, index, key)


def _name_roles(parts: NameParts) -> tuple[str, ...]:
    """Roles a name can mean.  Indexed names ("b_LeftUpperArm_06", "upper_arm.L.001") keep their word's roles
    (:func:`bone_roles` gives them less confidence, so "upper_arm.L" wins over its twist segment "upper_arm.L.001");
    spine and neck words never get one (their bones pair as chains)."""
    if parts.side:
        return _SIDED.get(parts.word, ())
    return _UNSIDED.get(parts.word, ())


# ------------------------------------------------------------------------------------------------ structure


@dataclass(frozen=True)
class BoneRoles:
    """The body-part reading of one skeleton (see the module docstring).

    Attributes
    ----------
    roles : tuple of str
        Per bone: ``"hips"``, ``"chest"``, ``"head"``, ``"thigh.l"``, ... or ``""``.
    confidence : (J,) float
        How sure the role is: 0.95 name and structure agree, 0.8 name only, 0.6 structure only or an ambiguous
        name, 0.5 name and structure disagree (the name wins).
    spine, neck : tuple of int
        Bones strictly between hips and chest, and between chest and head, in order (hips side first).
    spine_spans, neck_spans : (n, 2) float
        Each such bone's segment as a fraction of the hips-to-chest (chest-to-head) height, in [0, 1].
    sides : tuple of str
        Per bone "l", "r" or "" (from the name, else from the rest position of its limb).
    """

    roles: tuple[str, ...]
    confidence: Array
    spine: tuple[int, ...]
    spine_spans: Array
    neck: tuple[int, ...]
    neck_spans: Array
    sides: tuple[str, ...]


def _rest_points(sk: Skeleton) -> tuple[Array, Array]:
    """Joint origins (J, 3) and bone tips (J, 3) in the rest pose."""
    b = np.asarray(bind_pose(sk).local_from_bind, dtype=float)
    pos = b[:, :3, 3]
    tips = np.einsum("jik,jk->ji", b[:, :3, :3], np.asarray(sk.extents, dtype=float)) + pos
    return pos, np.asarray(tips, dtype=float)


def _subtree(sk: Skeleton, j: int) -> list[int]:
    out, todo = [], [j]
    while todo:
        b = todo.pop()
        out.append(b)
        todo.extend(sk.children[b])
    return out


def bone_roles(skeleton: Skeleton, up_axis: int = 1) -> BoneRoles:
    """Read the body parts of ``skeleton`` from its bone names and its rest-pose structure.

    Parameters
    ----------
    skeleton : Skeleton
    up_axis : int
        The up axis of the rest pose (1 = y, as in glTF, BVH and the built-in humanoid).

    Returns
    -------
    BoneRoles
        Non-humanoid skeletons (no hips found) get roles from names only.
    """
    sk = skeleton
    J = sk.n_bones
    parts = [name_parts(n) for n in sk.names]
    pos, tips = _rest_points(sk)
    height = float(np.ptp(np.concatenate([pos, tips])[:, up_axis])) if J else 0.0
    eps = 1e-6 * max(height, 1e-12)
    lat = 0 if up_axis != 0 else 2  # lateral axis: x (z when x is up)
    sides = [p.side for p in parts]
    struct: list[str] = [""] * J

    def reach(j: int) -> float:
        pts = np.concatenate([pos[_subtree(sk, j)], tips[_subtree(sk, j)]])
        return float(np.linalg.norm(pts - pos[j], axis=-1).max())

    def mean_dir(j: int, from_pos: Array) -> Array:
        idx = _subtree(sk, j)
        pts = np.concatenate([pos[idx], tips[idx]])
        return np.asarray(pts.mean(axis=0) - from_pos)

    def main_path(j: int) -> list[int]:
        path = [j]
        while sk.children[path[-1]]:
            kids = sk.children[path[-1]]
            path.append(max(kids, key=reach))
        return path

    def seg(path: list[int], i: int) -> float:
        j = path[i]
        nxt = pos[path[i + 1]] if i + 1 < len(path) else tips[j]
        return float(np.linalg.norm(nxt - pos[j]))

    def side_of(j: int, centre: Array) -> str:
        named = {sides[b] for b in _subtree(sk, j) if sides[b]}
        if len(named) == 1:
            return named.pop()
        d = mean_dir(j, centre)[lat]
        if abs(d) < eps:
            return ""
        return "l" if d > 0 else "r"

    def branch_info(j: int) -> tuple[list[int], list[int], list[int]]:
        """(upward, downward, sideways) children of j by the mean direction of their subtrees."""
        up, down, side = [], [], []
        for c in sk.children[j]:
            d = mean_dir(c, pos[j])
            n = np.linalg.norm(d)
            if n < eps:
                continue
            u = d[up_axis] / n
            if u > 0.5:
                up.append(c)
            elif u < -0.5:
                down.append(c)
            else:
                side.append(c)
        return up, down, side

    hips = next((j for j in range(J) if "hips" in _name_roles(parts[j])), None)
    if hips is None:
        for j in range(J):
            up, down, _ = branch_info(j)
            if up and len(down) >= 2:
                hips = j
                break
    spine: list[int] = []
    neck: list[int] = []
    spine_spans = np.zeros((0, 2))
    neck_spans = np.zeros((0, 2))
    if hips is not None:
        struct[hips] = "hips"
        up, down, side = branch_info(hips)
        # legs: the two longest-reaching non-upward children on opposite sides
        legs = sorted(down + side, key=reach, reverse=True)
        for c in legs[:2]:
            s = side_of(c, pos[hips])
            path = main_path(c)
            lens = [seg(path, i) for i in range(len(path))]
            if len(path) >= 2 and s:
                best = max(range(len(path) - 1), key=lambda i: lens[i] + lens[i + 1])
                names = {best: "thigh", best + 1: "shin", best + 2: "foot", best + 3: "toe", best - 1: "hip_joint"}
                for i, r in names.items():
                    if 0 <= i < len(path):
                        struct[path[i]] = f"{r}.{s}"
        # spine: follow the upward child to the chest (first bone with two sideways or downward limbs)
        chest = None
        if up:
            trunk = max(up, key=reach)
            path = [trunk]
            while True:
                j = path[-1]
                u2, d2, s2 = branch_info(j)
                limbs = s2 + d2
                if len(limbs) >= 2 and len({side_of(c, pos[j]) for c in limbs} - {""}) == 2:
                    chest = j
                    break
                if not sk.children[j]:
                    break
                path.append(max(u2 or list(sk.children[j]), key=reach))
            if chest is not None:
                struct[chest] = "chest"
                spine = path[:-1]
                u2, d2, s2 = branch_info(chest)
                for c in sorted(s2 + d2, key=reach, reverse=True)[:2]:
                    s = side_of(c, pos[chest])
                    apath = main_path(c)
                    if not s or len(apath) < 2:
                        continue
                    hand = len(apath) - 1
                    arm_len = reach(c)
                    named = [i for i, b in enumerate(apath) if "hand" in _name_roles(parts[b])]
                    if named:
                        hand = named[0]
                    else:  # the first bone where fingers branch (twist bones and end sites reach ~nothing)
                        for i, b in enumerate(apath):
                            big = [k for k in sk.children[b] if reach(k) > 0.02 * arm_len]
                            if len(big) >= 2:
                                hand = i
                                break
                    lens = [seg(apath, i) for i in range(len(apath))]
                    i = hand
                    found = {i: "hand"}
                    for r in ("forearm", "upper_arm"):
                        i -= 1
                        while i >= 0 and lens[i] < eps:
                            i -= 1
                        if i < 0:
                            break
                        found[i] = r
                    if i > 0:
                        found[i - 1] = "clavicle"
                    for i, r in found.items():
                        struct[apath[i]] = f"{r}.{s}"
                if u2:
                    npath = main_path(max(u2, key=reach))
                    named_head = [b for b in npath if "head" in _name_roles(parts[b])]
                    head = named_head[0] if named_head else npath[-1]
                    struct[head] = "head"
                    neck = npath[: npath.index(head)]
                    neck_spans = _spans(neck, head, chest, pos, up_axis)
                spine_spans = _spans(spine, chest, hips, pos, up_axis)
    # combine with the names
    roles: list[str] = []
    conf = np.zeros(J)
    for j in range(J):
        cands = _name_roles(parts[j])
        s = struct[j]
        sd = sides[j] or (s.split(".")[1] if "." in s else "")
        full = tuple(f"{c}.{sd}" if c in _SIDED_ROLES else c for c in cands)
        less = 0.1 if parts[j].index else 0.0  # "upper_arm.L.001" after "upper_arm.L"
        if full and s in full:
            roles.append(s)
            conf[j] = 0.95 - less
        elif len(full) == 1:
            roles.append(full[0])
            conf[j] = (0.8 if not s else 0.5) - less
        elif full and not s:
            roles.append(full[0])
            conf[j] = 0.6 - less
        elif s:
            roles.append(s)
            conf[j] = 0.6
        else:
            roles.append("")
        if roles[-1].endswith(".") or ("." in roles[-1] and not roles[-1].split(".")[1]):
            roles[-1] = ""  # a sided role without a side
            conf[j] = 0.0
        if not sides[j] and "." in roles[-1]:
            sides[j] = roles[-1].split(".")[1]
    # one bone per role: the most confident keeps it
    by_role: dict[str, list[int]] = {}
    for j, r in enumerate(roles):
        if r:
            by_role.setdefault(r, []).append(j)
    for js in by_role.values():
        if len(js) > 1:
            keep = max(js, key=lambda b: (conf[b], -sk.depths[b]))
            for b in js:
                if b != keep:
                    roles[b] = ""
                    conf[b] = 0.0
    spine_set = set(spine) | set(neck)
    for b in spine_set:  # chain bones are paired by their spans, not by a role
        roles[b] = ""
    return BoneRoles(tuple(roles), conf, tuple(spine), spine_spans, tuple(neck), neck_spans, tuple(sides))


_SIDED_ROLES = {r for rs in _SIDED.values() for r in rs}


def _spans(chain: Sequence[int], end: int, start: int, pos: Array, up_axis: int) -> Array:
    """Segments of ``chain`` bones (pivot to next pivot, the last one to ``end``) as fractions of the height
    from ``start``'s pivot to ``end``'s pivot (distance along the chain when it is not vertical)."""
    if not chain:
        return np.zeros((0, 2))
    pts = [pos[start]] + [pos[b] for b in chain] + [pos[end]]
    steps = np.array([np.linalg.norm(pts[i + 1] - pts[i]) for i in range(len(pts) - 1)])
    cum = np.concatenate([[0.0], np.cumsum(steps)])
    total = cum[-1] if cum[-1] > 0 else 1.0
    u = cum / total
    return np.stack([u[1:-1], u[2:]], axis=-1)


# ------------------------------------------------------------------------------------------------ mapping


@dataclass(frozen=True)
class BonePair:
    """One mapped bone: ``target`` follows ``source``; ``confidence`` in (0, 1]; ``how`` says why."""

    target: str
    source: str
    confidence: float
    how: str


@dataclass(frozen=True, eq=False)
class BoneMapping:
    """Pairs of target and source bones, and what stays unmapped.

    Attributes
    ----------
    source, target : Skeleton
    pairs : tuple of BonePair
        In target skeleton order.
    unmapped_target, unmapped_source : tuple of str
        Bones of each side without a partner (skeleton order).
    """

    source: Skeleton
    target: Skeleton
    pairs: tuple[BonePair, ...]
    unmapped_target: tuple[str, ...]
    unmapped_source: tuple[str, ...]

    @cached_property
    def target_index(self) -> NDArray[np.int64]:
        """Target bone index of each pair (n,)."""
        return np.array([self.target.index(p.target) for p in self.pairs], dtype=np.int64)

    @cached_property
    def source_index(self) -> NDArray[np.int64]:
        """Source bone index of each pair (n,)."""
        return np.array([self.source.index(p.source) for p in self.pairs], dtype=np.int64)

    def as_dict(self) -> dict[str, str]:
        """``{target: source}``: what a map file for this mapping holds."""
        return {p.target: p.source for p in self.pairs}

    def source_of(self, target_bone: str) -> str | None:
        """The source bone that ``target_bone`` follows, or None."""
        return next((p.source for p in self.pairs if p.target == target_bone), None)

    def table(self) -> str:
        """The mapping as text: one line per pair with its confidence, then the unmapped bones of both sides."""
        w = max([len("target")] + [len(p.target) for p in self.pairs])
        ws = max([len("source")] + [len(p.source) for p in self.pairs])
        lines = [f"{'target':<{w}}  {'source':<{ws}}  confidence  how"]
        lines += [f"{p.target:<{w}}  {p.source:<{ws}}  {p.confidence:10.2f}  {p.how}" for p in self.pairs]
        lines.append(f"unmapped target bones ({len(self.unmapped_target)}, keep their rest pose): "
                     + (", ".join(self.unmapped_target) or "none"))
        lines.append(f"unmapped source bones ({len(self.unmapped_source)}, folded into mapped descendants): "
                     + (", ".join(self.unmapped_source) or "none"))
        return "\n".join(lines)

    def __repr__(self) -> str:
        return (f"BoneMapping({len(self.pairs)} pairs, {len(self.unmapped_target)} unmapped target, "
                f"{len(self.unmapped_source)} unmapped source bones)")


def _chain_pairs(tc: Sequence[int], ts: Array, sc: Sequence[int], ss: Array, tnames: Sequence[str],
                 snames: Sequence[str]) -> list[tuple[int, int, float]]:
    """Order-keeping pairing of two chains maximizing the shared span (+1 per equal name): (t, s, score)."""
    n, m = len(tc), len(sc)
    if not n or not m:
        return []
    score = np.zeros((n, m))
    for i in range(n):
        for k in range(m):
            ov = max(0.0, min(ts[i, 1], ss[k, 1]) - max(ts[i, 0], ss[k, 0]))
            longest = max(ts[i, 1] - ts[i, 0], ss[k, 1] - ss[k, 0], 1e-12)
            score[i, k] = ov / longest + (1.0 if tnames[i] == snames[k] else 0.0)
    best = np.zeros((n + 1, m + 1))
    for i in range(n - 1, -1, -1):
        for k in range(m - 1, -1, -1):
            take = score[i, k] + best[i + 1, k + 1] if score[i, k] > 1e-9 else -1.0
            best[i, k] = max(take, best[i + 1, k], best[i, k + 1])
    out = []
    i = k = 0
    while i < n and k < m:
        if score[i, k] > 1e-9 and np.isclose(best[i, k], score[i, k] + best[i + 1, k + 1]):
            out.append((tc[i], sc[k], float(min(score[i, k], 1.0))))
            i += 1
            k += 1
        elif np.isclose(best[i, k], best[i + 1, k]):
            i += 1
        else:
            k += 1
    return out


def _auto_pairs(source: Skeleton, target: Skeleton, up_axis: int) -> list[tuple[int, int, float, str]]:
    """(target bone, source bone, confidence, how) from roles, chains and equal names."""
    rs, rt = bone_roles(source, up_axis), bone_roles(target, up_axis)
    sp = [name_parts(n) for n in source.names]
    tp = [name_parts(n) for n in target.names]
    used_s: set[int] = set()
    used_t: set[int] = set()
    out: list[tuple[int, int, float, str]] = []
    src_role = {r: j for j, r in enumerate(rs.roles) if r}
    for k, r in enumerate(rt.roles):
        if r and r in src_role:
            j = src_role[r]
            c = float(min(rt.confidence[k], rs.confidence[j]))
            same = tp[k].key == sp[j].key
            out.append((k, j, min(1.0, c + (0.05 if same else 0.0)) if not same else 1.0, f"role {r}"))
            used_s.add(j)
            used_t.add(k)
    for tc, ts, sc, ss, what in ((rt.spine, rt.spine_spans, rs.spine, rs.spine_spans, "spine"),
                                 (rt.neck, rt.neck_spans, rs.neck, rs.neck_spans, "neck")):
        tcf = [b for b in tc if b not in used_t]
        scf = [b for b in sc if b not in used_s]
        tsf = np.array([ts[list(tc).index(b)] for b in tcf]).reshape(-1, 2)
        ssf = np.array([ss[list(sc).index(b)] for b in scf]).reshape(-1, 2)
        for k, j, score in _chain_pairs(tcf, tsf, scf, ssf, [tp[b].key for b in tcf], [sp[b].key for b in scf]):
            same = tp[k].key == sp[j].key
            out.append((k, j, 1.0 if same else round(0.4 + 0.5 * score, 2), f"{what} chain"))
            used_s.add(j)
            used_t.add(k)
    by_key: dict[str, int] = {}
    for j, p in enumerate(sp):
        if j not in used_s and not rs.roles[j]:
            by_key.setdefault(p.key, j)
    for k, p in enumerate(tp):
        if k in used_t or rt.roles[k]:
            continue
        js = by_key.get(p.key)
        if js is not None and js not in used_s:
            out.append((k, js, 0.9, "same name"))
            used_s.add(js)
            used_t.add(k)
    return out


def _ancestor(sk: Skeleton, a: int, b: int) -> bool:
    """True when bone ``a`` is a proper ancestor of bone ``b``."""
    p = int(sk.parents[b])
    while p >= 0:
        if p == a:
            return True
        p = int(sk.parents[p])
    return False


def _names_hint(sk: Skeleton, what: str, limit: int = 40) -> str:
    names = list(sk.names)
    more = f", ... ({len(names) - limit} more)" if len(names) > limit else ""
    return f"{what} bones ({len(names)}): " + ", ".join(names[:limit]) + more


def _check_user_map(source: Skeleton, target: Skeleton, bone_map: Mapping[str, Any]) -> dict[int, int | None]:
    if not isinstance(bone_map, Mapping):
        raise InvalidInputError(f"bone_map must be a mapping {{target bone: source bone}}, got "
                                f"{type(bone_map).__name__}")
    tnames, snames = set(target.names), set(source.names)
    keys = [str(k) for k in bone_map]
    vals = [v for v in bone_map.values() if v is not None]
    if keys and all(k not in tnames for k in keys) and all(k in snames for k in keys) and vals and all(
            str(v) in tnames for v in vals):
        raise InvalidInputError("the bone map looks reversed: its keys are source bones and its values target "
                                'bones; write it as {"<target bone>": "<source bone>"}')
    out: dict[int, int | None] = {}
    for k, v in bone_map.items():
        if not isinstance(k, str) or not (v is None or isinstance(v, str)):
            raise InvalidInputError(f"bone map entries must be names (or null), got {k!r}: {v!r}")
        try:
            tk = target.index(k)
        except InvalidInputError as err:
            raise InvalidInputError(f"bone map: target {err} (the keys of a map are target bones)") from None
        if v is None:
            out[tk] = None
            continue
        try:
            sj = source.index(v)
        except InvalidInputError as err:
            raise InvalidInputError(f"bone map: {k!r} -> {v!r}: source {err} (the values of a map are source "
                                    "bones)") from None
        out[tk] = sj
    return out


def _check_pairs(source: Skeleton, target: Skeleton, pairs: Sequence[tuple[int, int]], user: set[int]) -> None:
    """Refuse one source driving unrelated targets, and pairs that invert the hierarchy (a cycle)."""
    by_src: dict[int, list[int]] = {}
    for k, j in pairs:
        by_src.setdefault(j, []).append(k)
    for j, ks in by_src.items():
        for a in ks:
            for b in ks:
                if a < b and not (_ancestor(target, a, b) or _ancestor(target, b, a)):
                    raise InvalidInputError(
                        f"bone map is ambiguous: source bone {source.names[j]!r} drives target bones "
                        f"{target.names[a]!r} and {target.names[b]!r}, which are not in one chain; give each its "
                        "own source bone (two targets may share a source only when one is above the other, e.g. "
                        "a twist bone)")
    mapped = dict(pairs)
    for k, j in pairs:
        p = int(target.parents[k])
        while p >= 0 and p not in mapped:
            p = int(target.parents[p])
        if p < 0:
            continue
        jp = mapped[p]
        if jp != j and _ancestor(source, j, jp):
            bad = [target.names[x] for x in (k, p) if x in user]
            which = f" (from the map: {', '.join(bad)})" if bad else ""
            raise InvalidInputError(
                f"bone map is cyclic: target {target.names[p]!r} is above {target.names[k]!r}, but its source "
                f"{source.names[jp]!r} is below {source.names[j]!r}{which}; a map must keep parents above "
                "children")


def map_bones(
    source: Skeleton,
    target: Skeleton,
    bone_map: Mapping[str, str | None] | None = None,
    *,
    auto: bool = True,
    up_axis: int = 1,
) -> BoneMapping:
    """Pair the bones of ``target`` with the bones of ``source`` (see the module docstring).

    Parameters
    ----------
    source : Skeleton
        The skeleton the motion was recorded on.
    target : Skeleton
        The skeleton to drive.
    bone_map : mapping of str to str or None, optional
        ``{target bone: source bone}`` overriding the automatic pairs of the bones it names; a ``None`` value
        leaves that target bone unmapped.
    auto : bool
        Pair the bones the map does not name automatically (default True).
    up_axis : int
        Up axis of both rest poses (1 = y).

    Returns
    -------
    BoneMapping

    Raises
    ------
    InvalidInputError
        Nothing pairs (the message lists both name sets and shows how to write a map); a map names a missing bone
        (with close names) or is written source-to-target; one source bone drives two target bones in different
        chains (ambiguous); the pairs invert the hierarchy (cyclic).
    """
    if not isinstance(source, Skeleton) or not isinstance(target, Skeleton):
        raise InvalidInputError("source and target must be animkit.rig.Skeleton objects")
    if up_axis not in (0, 1, 2):
        raise InvalidInputError(f"up_axis must be 0, 1 or 2, got {up_axis!r}")
    user = _check_user_map(source, target, bone_map) if bone_map is not None else {}
    pairs: dict[int, tuple[int, float, str]] = {}
    if auto:
        user_sources = {j for j in user.values() if j is not None}
        for k, j, c, how in _auto_pairs(source, target, up_axis):
            if k in user or j in user_sources:
                continue
            pairs[k] = (j, c, how)
    for k, ju in user.items():
        if ju is None:
            pairs.pop(k, None)
        else:
            pairs[k] = (ju, 1.0, "map")
    if not pairs:
        example = json.dumps({target.names[k]: source.names[j] for k, j in
                              zip(range(min(2, target.n_bones)), range(min(2, source.n_bones)))})
        raise InvalidInputError(
            "no bone of the target matches a bone of the source by name, convention or structure; "
            f"{_names_hint(target, 'target')}; {_names_hint(source, 'source')}; write a JSON map "
            f"{{target bone: source bone}} such as {example} and pass it as --map MAP.json (bone_map= in Python)")
    order = sorted(pairs)
    _check_pairs(source, target, [(k, pairs[k][0]) for k in order], set(user))
    bp = tuple(BonePair(target.names[k], source.names[pairs[k][0]], float(pairs[k][1]), pairs[k][2])
               for k in order)
    used = {pairs[k][0] for k in order}
    return BoneMapping(source, target, bp,
                       tuple(n for k, n in enumerate(target.names) if k not in pairs),
                       tuple(n for j, n in enumerate(source.names) if j not in used))


def load_bone_map(path: str | os.PathLike[str]) -> dict[str, str | None]:
    """Read a JSON bone map ``{"<target bone>": "<source bone>" | null, ...}``.

    Raises
    ------
    InputFileError
        Not JSON, not an object, or a value that is not a string or null (with the JSON pointer).
    """
    p = Path(path)
    doc = read_json(p, "bone map")
    if not isinstance(doc, dict):
        raise InputFileError(f'a bone map must be a JSON object {{"<target bone>": "<source bone>"}}, got '
                             f"{type(doc).__name__}", p, pointer="")
    for k, v in doc.items():
        if not (v is None or isinstance(v, str)):
            ptr = "/" + k.replace("~", "~0").replace("/", "~1")
            raise InputFileError(f"the source bone of {k!r} must be a name or null, got {v!r:.40}", p, pointer=ptr)
    return doc
