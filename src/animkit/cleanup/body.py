"""What cleanup needs to know about a body: its height and its legs, derived from the skeleton's rest pose.

* :func:`body_height` -- the rest pose's extent along the up axis (joints and bone tips), the unit of every
  threshold in :mod:`animkit.cleanup` ("body heights" and "body heights per second"), so that the defaults work
  in metres, centimetres or CMU's units alike.
* :func:`find_feet` -- each leg as a :class:`Foot` (hip, knee, ankle, toe joints), found by name for the CMU
  (``LeftUpLeg/LeftLeg/LeftFoot/LeftToeBase``, ``LeftHip/LeftKnee/LeftAnkle/LeftToe``), Mixamo
  (``mixamorig:LeftFoot``) and animkit's humanoid (``thigh_l/shin_l/foot_l``) conventions, or named explicitly
  (``feet_joints=["LeftFoot", "RightFoot:RightToeBase"]``, the CLI's ``--feet-joints``).

The ankle is the "heel" point of contact detection, the toe joint (the ball of the foot) the "toe" point; a foot
without a toe joint uses the tip of its ankle bone.  Knee and hip are the nearest ancestors at least 5% of the
body height away (zero-length BVH helper joints such as CMU's ``LHipJoint`` are skipped).
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import InvalidInputError
from ..rig import Skeleton, bind_pose

__all__ = ["Foot", "body_height", "find_feet", "rest_points"]

Array = NDArray[Any]


@dataclass(frozen=True)
class Foot:
    """One leg of a skeleton, by joint index.

    Attributes
    ----------
    name : str
        ``"left"``, ``"right"`` or the ankle joint's name.
    hip, knee, ankle : int
        The two-bone chain solved by foot-skate cleanup (hip -> knee -> ankle).
    toe : int or None
        Toe (ball of the foot) joint; None when the skeleton has none (then the ankle bone's tip is the toe).
    """

    name: str
    hip: int
    knee: int
    ankle: int
    toe: int | None


def rest_points(skeleton: Skeleton) -> tuple[Array, Array]:
    """Joint origins (J, 3) and bone tips (J, 3) of the rest pose, in rig-local space."""
    b = bind_pose(skeleton).local_from_bind
    pos = b[:, :3, 3]
    tips = np.einsum("jik,jk->ji", b[:, :3, :3], np.asarray(skeleton.extents, dtype=float)) + pos
    return pos, tips


def body_height(skeleton: Skeleton, up_axis: int = 1) -> float:
    """Height of the rest pose along ``up_axis`` (0, 1 or 2): highest minus lowest joint or bone tip.

    Raises
    ------
    InvalidInputError
        A skeleton without joints, or one that is flat along the up axis.
    """
    if up_axis not in (0, 1, 2):
        raise InvalidInputError(f"up_axis must be 0, 1 or 2, got {up_axis!r}")
    if skeleton.n_bones == 0:
        raise InvalidInputError("skeleton has no joints")
    pos, tips = rest_points(skeleton)
    pts = np.concatenate([pos, tips])[:, up_axis]
    h = float(pts.max() - pts.min())
    if not h > 1e-12:
        raise InvalidInputError(f"the skeleton's rest pose has no height along axis {'xyz'[up_axis]}; "
                                "pass up_axis or a body height")
    return h


def _side(name: str) -> str | None:
    n = re.split(r"[:|]", name)[-1]
    low = n.lower()
    if "left" in low:
        return "left"
    if "right" in low:
        return "right"
    tokens = [t for t in re.split(r"[_.\s\-]+", low) if t]
    if "l" in tokens:
        return "left"
    if "r" in tokens:
        return "right"
    if re.match(r"^L[A-Z]", n):
        return "left"
    if re.match(r"^R[A-Z]", n):
        return "right"
    return None


def _is_ankle(name: str) -> bool:
    low = re.split(r"[:|]", name)[-1].lower()
    return bool(re.search(r"foot|ankle", low)) and not re.search(r"toe|end|ball|heel|index|finger|thumb", low)


def _is_toe(name: str) -> bool:
    low = re.split(r"[:|]", name)[-1].lower()
    return bool(re.search(r"toe|ball", low)) and "end" not in low


def _ancestor_away(skeleton: Skeleton, j: int, pos: Array, min_dist: float) -> int | None:
    p = int(skeleton.parents[j])
    while p >= 0:
        if np.linalg.norm(pos[p] - pos[j]) > min_dist:
            return p
        p = int(skeleton.parents[p])
    return None


def _leg(skeleton: Skeleton, name: str, ankle: int, toe: int | None, pos: Array, height: float) -> Foot:
    knee = _ancestor_away(skeleton, ankle, pos, 0.05 * height)
    hip = None if knee is None else _ancestor_away(skeleton, knee, pos, 0.05 * height)
    if knee is None or hip is None:
        raise InvalidInputError(f"foot joint {skeleton.names[ankle]!r} has no knee and hip above it (two ancestors "
                                "at least 5% of the body height apart); pass other ankles with --feet-joints")
    return Foot(name, hip, knee, ankle, toe)


def _toe_of(skeleton: Skeleton, ankle: int, pos: Array, height: float) -> int | None:
    todo = list(skeleton.children[ankle])
    named = []
    while todo:
        k = todo.pop(0)
        if _is_toe(skeleton.names[k]):
            named.append(k)
        todo.extend(skeleton.children[k])
    if named:
        return int(named[0])
    for k in skeleton.children[ankle]:  # an unnamed child away from the ankle (a toe by position)
        if np.linalg.norm(pos[k] - pos[ankle]) > 0.01 * height:
            return int(k)
    return None


def find_feet(skeleton: Skeleton, feet_joints: Sequence[str] | str | None = None, *, up_axis: int = 1
              ) -> tuple[Foot, ...]:
    """The skeleton's legs (left first), found by joint names or given as ``feet_joints``.

    Parameters
    ----------
    skeleton : Skeleton
    feet_joints : sequence of str or str, optional
        Ankle joint names, each optionally followed by ``:<toe joint>`` (``"LeftFoot:LeftToeBase"``); a string
        is split at commas.  Without it, the ankles are the joints named like a foot or ankle on a left / right
        side (the shallowest per side), the toes their descendants named like a toe.
    up_axis : int
        For the body height (the scale of the knee / hip search).

    Raises
    ------
    InvalidInputError
        No foot identifiable (the message names ``--feet-joints``), an unknown joint name, or an ankle without a
        knee and hip above it.
    """
    height = body_height(skeleton, up_axis)
    pos, _ = rest_points(skeleton)
    if feet_joints is not None:
        items = [s.strip() for s in feet_joints.split(",")] if isinstance(feet_joints, str) else list(feet_joints)
        items = [s for s in items if s]
        if not items:
            raise InvalidInputError("--feet-joints is empty; give ankle joint names such as LeftFoot,RightFoot")
        feet = []
        for item in items:
            ankle_name, _, toe_name = item.partition(":")
            for nm in (ankle_name, toe_name):
                if nm and nm not in skeleton.names:
                    raise InvalidInputError(f"--feet-joints: no joint named {nm!r}; the skeleton has "
                                            f"{', '.join(skeleton.names[:40])}")
            ankle = skeleton.index(ankle_name)
            toe = skeleton.index(toe_name) if toe_name else _toe_of(skeleton, ankle, pos, height)
            feet.append(_leg(skeleton, _side(ankle_name) or ankle_name, ankle, toe, pos, height))
        return tuple(feet)
    found: dict[str, int] = {}
    depths = skeleton.depths
    for j, nm in enumerate(skeleton.names):
        side = _side(nm)
        if side is None or not _is_ankle(nm):
            continue
        if side not in found or depths[j] < depths[found[side]]:
            found[side] = j
    if not found:
        sample = ", ".join(skeleton.names[:12]) + (", ..." if skeleton.n_bones > 12 else "")
        raise InvalidInputError(f"no feet found in the skeleton (joints: {sample}); name the ankle joints with "
                                "--feet-joints (feet_joints=), e.g. --feet-joints LeftFoot,RightFoot")
    return tuple(_leg(skeleton, side, found[side], _toe_of(skeleton, found[side], pos, height), pos, height)
                 for side in ("left", "right") if side in found)


def _describe(skeleton: Skeleton, feet: Sequence[Foot]) -> list[dict[str, Any]]:
    """Joint names of each foot (for reports)."""
    nm = skeleton.names
    return [{"foot": f.name, "hip": nm[f.hip], "knee": nm[f.knee], "ankle": nm[f.ankle],
             "toe": None if f.toe is None else nm[f.toe]} for f in feet]
