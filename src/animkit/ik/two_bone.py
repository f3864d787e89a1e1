"""Analytic two-bone IK (hip-knee-ankle, shoulder-elbow-wrist), batched over any leading dimensions.

:func:`two_bone_ik` works on points only: given the joint positions of a chain ``root -> mid -> tip`` and a
target, it returns two world-frame rotations that put the tip on the target (or as close as the chain reaches):

1. ``mid_rotation`` turns the lower bone about the knee (through the mid joint) so that the root-to-tip distance
   equals the root-to-target distance (clamped to what the chain can reach).  The axis is ``mid_axis`` when given
   (a hinge knee) or the normal of the chain's own plane (a ball knee: the knee keeps bending the way it bends,
   the smaller of the two solutions is taken; a straight chain bends towards the pole), so the distance is
   ``A cos(phi) + B sin(phi) + C`` in the angle and is solved in closed form;
2. ``root_rotation`` turns the whole chain about the root: the shortest arc from the new tip direction to the
   target direction, then (when a ``pole`` is given) a twist about the root-to-target axis that puts the knee in
   the half-plane of the pole (the knee hint).  Where the knee or the pole lies within 5% of the chain length of
   the root-to-target line the swivel is ill-defined (a straight leg): the twist fades out there, so a leg that
   straightens never spins about its own axis from one frame to the next.

Apply ``mid_rotation`` first (about the mid joint, in the original pose), then ``root_rotation`` (about the root):
``mid' = root + R1 (mid - root)`` and ``tip' = root + R1 (mid + R2 (tip - mid) - root)``.

:func:`solve_two_bone` does the same on a skeleton pose: it runs forward kinematics (:mod:`animkit.rig`), solves,
and writes the new local rotations back as joint values (Euler angles in each joint's order; a hinge knee moves
only its hinge angle), optionally keeping the tip bone's world orientation (a planted foot keeps its angle to the
floor).  Joint limits are not applied.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._shapes import as_float_array
from ..errors import InvalidInputError
from ..rig import Skeleton, forward_kinematics
from ..rig.motion import joint_euler_from_matrix
from ..transforms import matrix_from_quat, quat_from_axis_angle, quat_multiply, quat_normalize

__all__ = ["TwoBoneResult", "TwoBoneSolution", "solve_two_bone", "two_bone_ik"]

Array = NDArray[np.float64]
_EPS = 1e-12
_SWIVEL = 0.05  # knee / pole closer than this fraction of the chain length to the root-target line: no twist


@dataclass(frozen=True, eq=False)
class TwoBoneResult:
    """Output of :func:`two_bone_ik`; every array has the broadcast batch shape ``(...)`` in front.

    Attributes
    ----------
    root_rotation : ndarray (..., 4)
        World-frame rotation about the root joint (x, y, z, w), applied second.
    mid_rotation : ndarray (..., 4)
        World-frame rotation about the mid joint (x, y, z, w), applied first (in the input pose).
    mid, tip : ndarray (..., 3)
        The new mid and tip positions.
    reached : ndarray (...) of bool
        The target is within reach (then ``tip`` equals ``target`` to rounding); otherwise ``tip`` is the reachable
        point closest to the target along the root-to-target ray.
    """

    root_rotation: Array
    mid_rotation: Array
    mid: Array
    tip: Array
    reached: NDArray[np.bool_]


def _unit(v: Array) -> tuple[Array, Array]:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.where(n > _EPS, n, 1.0), n[..., 0]


def _rotate(q: Array, v: Array) -> Array:
    u, w = q[..., :3], q[..., 3:]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def _any_perpendicular(v: Array) -> Array:
    """A unit vector perpendicular to each ``v`` (..., 3) (cross product with the least aligned basis axis)."""
    e = np.zeros(v.shape)
    k = np.argmin(np.abs(v), axis=-1)
    np.put_along_axis(e, k[..., None], 1.0, axis=-1)
    return _unit(np.cross(v, e))[0]


def _shortest_arc(x: Array, y: Array) -> Array:
    """Unit quaternions (..., 4) of the smallest rotation taking direction ``x`` to direction ``y`` (..., 3)."""
    xu, nx = _unit(x)
    yu, ny = _unit(y)
    d = np.sum(xu * yu, axis=-1, keepdims=True)
    q = np.concatenate([np.cross(xu, yu), 1.0 + d], axis=-1)
    opposite = (d[..., 0] < -1.0 + 1e-12)
    if np.any(opposite):  # 180 degrees: any axis perpendicular to x
        perp = _any_perpendicular(xu)
        q = np.where(opposite[..., None], np.concatenate([perp, np.zeros(d.shape)], axis=-1), q)
    idle = (nx < _EPS) | (ny < _EPS)
    q = np.where(idle[..., None], np.array([0.0, 0.0, 0.0, 1.0]), q)
    return quat_normalize(q)


def two_bone_ik(root: ArrayLike, mid: ArrayLike, tip: ArrayLike, target: ArrayLike, pole: ArrayLike | None = None,
                *, mid_axis: ArrayLike | None = None) -> TwoBoneResult:
    """Analytic IK of a two-bone chain: world-frame rotations putting ``tip`` on ``target``.

    Parameters
    ----------
    root, mid, tip : array_like (..., 3)
        Positions of the chain's joints (e.g. hip, knee, ankle) in one frame of reference (world or rig-local).
    target : array_like (..., 3)
        Where the tip should go.
    pole : array_like (..., 3), optional
        Knee hint: a point the knee should point towards.  The knee ends in the half-plane bounded by the
        root-to-target line that contains the pole (the twist fades out where knee or pole come within 5% of the
        chain length of that line).  Without it the chain turns by the smallest rotation (the knee keeps its
        swivel angle).
    mid_axis : array_like (..., 3), optional
        Hinge axis of the mid joint in the same frame (a knee that bends about one axis).  Without it the knee
        bends in the plane of the chain (a ball joint).

    Returns
    -------
    TwoBoneResult
        Rotations (x, y, z, w) and the new mid / tip positions (see the module docstring for how to apply them).
        Out of reach (too far, too close, or a hinge that cannot make the distance) the chain stretches or folds
        towards the target and ``reached`` is False.  Degenerate input (straight or folded chain, target at the
        root, zero-length bones) gives finite output.

    Raises
    ------
    InvalidInputError
        Shapes that do not broadcast, or non-finite values.
    """
    a = as_float_array("root", root, trailing=(3,))
    b = as_float_array("mid", mid, trailing=(3,))
    c = as_float_array("tip", tip, trailing=(3,))
    t = as_float_array("target", target, trailing=(3,))
    pv = None if pole is None else as_float_array("pole", pole, trailing=(3,))
    ax = None if mid_axis is None else as_float_array("mid_axis", mid_axis, trailing=(3,))
    try:
        shape = np.broadcast_shapes(*(x.shape for x in (a, b, c, t, pv, ax) if x is not None))
    except ValueError as err:
        raise InvalidInputError(f"root, mid, tip, target (and pole, mid_axis) must broadcast: {err}") from None
    a, b, c, t = (np.broadcast_to(x, shape) for x in (a, b, c, t))
    if pv is not None:
        pv = np.broadcast_to(pv, shape)
    g = b - a  # thigh, root -> mid
    w = c - b  # shin, mid -> tip
    l1 = np.linalg.norm(g, axis=-1)
    l2 = np.linalg.norm(w, axis=-1)
    to_t = t - a
    d = np.linalg.norm(to_t, axis=-1)
    scale = np.maximum(l1 + l2, _EPS)
    # knee axis: the hinge, or the chain's plane normal (any perpendicular when the chain is straight / folded)
    if ax is not None:
        n, n_len = _unit(np.broadcast_to(ax, shape))
        if np.any(n_len < _EPS):
            raise InvalidInputError("mid_axis must be non-zero")
    else:
        n, n_len = _unit(np.cross(g, w))
        flat = n_len < 1e-3 * np.maximum(l1 * l2, _EPS)  # interior angle within ~0.06 degrees of 0 or 180
        if np.any(flat):
            alt = _any_perpendicular(np.where((l1 > _EPS)[..., None], g, np.where((l2 > _EPS)[..., None], w,
                                                                                np.array([0.0, 1.0, 0.0]))))
            if pv is not None:  # bend towards the pole: axis normal to the thigh and the pole direction
                pa, pn = _unit(np.cross(g, pv - b))
                alt = np.where((pn > _EPS)[..., None], pa, alt)
            n = np.where(flat[..., None], alt, n)
    # |tip' - root|^2 = l1^2 + l2^2 + 2 (C0 + A cos(phi) + B sin(phi)) with tip' = mid + R(n, phi) w
    w_par = np.sum(w * n, axis=-1, keepdims=True) * n
    w_perp = w - w_par
    c0 = np.sum(g * w_par, axis=-1)
    amp_a = np.sum(g * w_perp, axis=-1)
    amp_b = np.sum(g * np.cross(n, w), axis=-1)
    amp = np.hypot(amp_a, amp_b)
    want = 0.5 * (d * d - l1 * l1 - l2 * l2) - c0
    ratio = want / np.where(amp > _EPS * scale * scale, amp, 1.0)
    reach_ok = (amp > _EPS * scale * scale) & (np.abs(ratio) <= 1.0 + 1e-12)
    delta = np.arccos(np.clip(ratio, -1.0, 1.0))
    psi = np.arctan2(amp_b, amp_a)
    phi1 = np.remainder(psi + delta + np.pi, 2 * np.pi) - np.pi
    phi2 = np.remainder(psi - delta + np.pi, 2 * np.pi) - np.pi
    phi = np.where(np.abs(phi1) <= np.abs(phi2), phi1, phi2)
    if pv is not None and ax is None and np.any(flat):
        # a straight (or folded) chain bends either way: bend so that the knee ends towards the pole, i.e. the
        # tip swings away from the pole's side
        side = pv - b
        s1 = np.sum((_rotate(quat_from_axis_angle(n, phi1), w) - w) * side, axis=-1)
        s2 = np.sum((_rotate(quat_from_axis_angle(n, phi2), w) - w) * side, axis=-1)
        phi = np.where(flat, np.where(s1 <= s2, phi1, phi2), phi)
    phi = np.where(amp > _EPS * scale * scale, phi, 0.0)
    q2 = quat_from_axis_angle(n, phi)
    c1 = b + _rotate(q2, w)
    # aim the chain at the target, then twist the knee towards the pole
    q1 = _shortest_arc(c1 - a, to_t)
    if pv is not None:
        m, _ = _unit(to_t)
        k1 = _rotate(q1, g)
        pr = pv - a
        kp = k1 - np.sum(k1 * m, axis=-1, keepdims=True) * m
        pp = pr - np.sum(pr * m, axis=-1, keepdims=True) * m
        # the swivel is ill-defined when the knee (or the pole) is near the root-target line: fade the twist out
        # over the last 5% of the chain length, so a straightening leg never spins about its own axis
        near = np.minimum(np.linalg.norm(kp, axis=-1), np.linalg.norm(pp, axis=-1)) / (_SWIVEL * scale)
        weight = np.where(d > _EPS * scale, np.clip(near, 0.0, 1.0), 0.0)
        theta = np.arctan2(np.sum(m * np.cross(kp, pp), axis=-1), np.sum(kp * pp, axis=-1))
        q1 = quat_multiply(quat_from_axis_angle(m, weight * theta), q1)
    new_mid = a + _rotate(q1, g)
    new_tip = a + _rotate(q1, c1 - a)
    reached = reach_ok & (np.linalg.norm(new_tip - t, axis=-1) <= 1e-9 * scale)
    return TwoBoneResult(q1, q2, new_mid, new_tip, reached)


@dataclass(frozen=True, eq=False)
class TwoBoneSolution:
    """Output of :func:`solve_two_bone`.

    Attributes
    ----------
    pose : ndarray (..., J, 3)
        The new joint values (only the chain's three joints changed).
    tip : ndarray (..., 3)
        Where the tip joint is now (rig-local space).
    reached : ndarray (...) of bool
        The target was within reach.
    """

    pose: Array
    tip: Array
    reached: NDArray[np.bool_]


def _joint(skeleton: Skeleton, j: int | str, what: str) -> int:
    if isinstance(j, str):
        return skeleton.index(j)
    if not isinstance(j, (int, np.integer)) or not 0 <= int(j) < skeleton.n_bones:
        raise InvalidInputError(f"{what} must be a joint name or an index in [0, {skeleton.n_bones}), got {j!r}")
    return int(j)


def _is_ancestor(skeleton: Skeleton, anc: int, j: int) -> bool:
    p = int(skeleton.parents[j])
    while p >= 0:
        if p == anc:
            return True
        p = int(skeleton.parents[p])
    return False


def _pose_from_local(skeleton: Skeleton, j: int, local: Array, reference: Array) -> Array:
    """Joint values (..., 3) of joint ``j`` whose parent-from-bone rotation is ``local`` (..., 3, 3).

    The rig's model is ``R_rest A R_joint A^T``; ball / free joints get Euler angles in their order (shifted by
    multiples of 2 pi towards ``reference``), hinges the angle of the rotation's twist about their axis.
    """
    A = np.asarray(skeleton.axes[j], dtype=float)
    rest = matrix_from_quat(np.asarray(skeleton.rest_rotations[j], dtype=float))
    r_joint = A.T @ rest.T @ local @ A
    kind = skeleton.joint_kinds[j]
    out = np.array(reference, dtype=float, copy=True)
    if kind in ("ball", "free"):
        e = joint_euler_from_matrix(r_joint, skeleton.euler_orders[j])
        e = e + 2 * np.pi * np.round((reference - e) / (2 * np.pi))
        out = np.where(skeleton.dof_mask[j], e, 0.0)
    elif kind == "hinge":
        from ..transforms import quat_from_matrix

        q = quat_from_matrix(r_joint)
        ax = np.asarray(skeleton.joint_axis[j], dtype=float)
        ang = 2.0 * np.arctan2(q[..., :3] @ ax, q[..., 3])
        out[..., 0] = ang + 2 * np.pi * np.round((reference[..., 0] - ang) / (2 * np.pi))
    return out


def solve_two_bone(
    skeleton: Skeleton,
    pose: ArrayLike,
    chain: Sequence[int | str],
    target: ArrayLike,
    *,
    translations: ArrayLike | None = None,
    pole: ArrayLike | None = None,
    keep_tip_orientation: bool = True,
    local_from_bone: ArrayLike | None = None,
    backend: str = "auto",
) -> TwoBoneSolution:
    """Solve a skeleton's two-bone chain analytically so that the tip joint reaches ``target``.

    Parameters
    ----------
    skeleton : Skeleton
    pose : array_like (..., J, 3)
        Joint values (Euler angles in each joint's order, radians; hinge angle in component 0).
    chain : (root, mid, tip)
        Joint names or indices, each an ancestor of the next (e.g. ``("LeftUpLeg", "LeftLeg", "LeftFoot")``).
        Joints between them keep their values.  The root must be a ball or free joint; the mid joint a ball or a
        hinge (then only its hinge angle changes).
    target : array_like (..., 3)
        Tip joint position wanted, in rig-local space (the space of :attr:`FKResult.positions`).
    translations : array_like (..., J, 3), optional
        As for :func:`animkit.rig.forward_kinematics`.
    pole : array_like (..., 3), optional
        Knee hint in rig-local space (see :func:`two_bone_ik`); default: the smallest change.
    keep_tip_orientation : bool
        Re-solve the tip joint's rotation so the tip bone keeps its world orientation (ball / free tips).
    local_from_bone : array_like (..., J, 4, 4), optional
        Forward kinematics of ``pose`` already computed (saves a pass).
    backend : str
        Forward-kinematics backend (see :func:`animkit.rig.forward_kinematics`).

    Returns
    -------
    TwoBoneSolution
    """
    if len(chain) != 3:
        raise InvalidInputError(f"chain must name 3 joints (root, mid, tip), got {len(chain)}")
    ja, jb, jc = (_joint(skeleton, j, w) for j, w in zip(chain, ("chain root", "chain mid", "chain tip")))
    if not (_is_ancestor(skeleton, ja, jb) and _is_ancestor(skeleton, jb, jc)):
        names = skeleton.names
        raise InvalidInputError(f"chain {names[ja]!r} -> {names[jb]!r} -> {names[jc]!r}: each joint must be an "
                                "ancestor of the next")
    if skeleton.joint_kinds[ja] not in ("ball", "free"):
        raise InvalidInputError(f"chain root {skeleton.names[ja]!r} must be a ball or free joint, "
                                f"got {skeleton.joint_kinds[ja]}")
    if skeleton.joint_kinds[jb] not in ("ball", "free", "hinge"):
        raise InvalidInputError(f"chain mid {skeleton.names[jb]!r} must be a ball or hinge joint, "
                                f"got {skeleton.joint_kinds[jb]}")
    p = as_float_array("pose", pose, trailing=(skeleton.n_bones, 3))
    tgt = as_float_array("target", target, trailing=(3,))
    if local_from_bone is None:
        lfb = forward_kinematics(skeleton, p, translations, backend=backend).local_from_bone
    else:
        lfb = as_float_array("local_from_bone", local_from_bone, trailing=(skeleton.n_bones, 4, 4))
    lfb = np.asarray(lfb, dtype=float)
    pos = lfb[..., :3, 3]
    rot = lfb[..., :3, :3]
    axis = None
    if skeleton.joint_kinds[jb] == "hinge":
        ax = np.asarray(skeleton.axes[jb], dtype=float) @ np.asarray(skeleton.joint_axis[jb], dtype=float)
        axis = rot[..., jb, :, :] @ ax
    res = two_bone_ik(pos[..., ja, :], pos[..., jb, :], pos[..., jc, :], tgt, pole, mid_axis=axis)
    r1 = matrix_from_quat(res.root_rotation)
    r2 = matrix_from_quat(res.mid_rotation)
    batch = res.tip.shape[:-1]
    out = np.array(np.broadcast_to(p, (*batch, skeleton.n_bones, 3)), dtype=float, copy=True)
    rot = np.broadcast_to(rot, (*batch, *rot.shape[-3:]))
    eye = np.eye(3)

    def world_of_parent(j: int) -> Any:
        q = int(skeleton.parents[j])
        return eye if q < 0 else rot[..., q, :, :]

    def tr(m: Any) -> Any:
        return np.swapaxes(m, -1, -2)

    local_a = tr(world_of_parent(ja)) @ r1 @ rot[..., ja, :, :]
    out[..., ja, :] = _pose_from_local(skeleton, ja, local_a, out[..., ja, :])
    if skeleton.joint_kinds[jb] == "hinge":
        q2 = res.mid_rotation
        # R2 is a rotation about the hinge's world axis: the hinge angle moves by its signed angle
        ang = 2.0 * np.arctan2(np.sum(q2[..., :3] * _unit(np.asarray(axis))[0], axis=-1), q2[..., 3])
        out[..., jb, 0] = out[..., jb, 0] + ang
    else:
        local_b = tr(world_of_parent(jb)) @ r2 @ rot[..., jb, :, :]
        out[..., jb, :] = _pose_from_local(skeleton, jb, local_b, out[..., jb, :])
    if keep_tip_orientation and skeleton.joint_kinds[jc] in ("ball", "free"):
        local_c = tr(world_of_parent(jc)) @ tr(r2) @ tr(r1) @ rot[..., jc, :, :]
        out[..., jc, :] = _pose_from_local(skeleton, jc, local_c, out[..., jc, :])
    return TwoBoneSolution(out, res.tip, res.reached)
