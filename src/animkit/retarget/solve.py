"""Rest alignment and motion transfer: a source motion's world-space bone orientations onto another skeleton.

For each mapped pair (target bone ``k`` follows source bone ``j``) the transfer keeps the *world-space* change of
the source bone since its rest pose, and applies it to the target bone after a per-bone **rest alignment**::

    W_t[k](f) = W_s[j](f) @ Rs0[j]^T @ A_k @ Rt0[k]            (rotations, world space)

``Rs0``/``Rt0`` are the rest-pose world rotations of the bones (bone frames may differ arbitrarily: glTF joints with
rest rotations, BVH offsets along other axes), ``A_k`` the rotation that turns the target's rest bone directions
onto the source's (a T-pose source and an A-pose target: the arms' ``A`` is the 20-odd degrees between them).
``A_k`` comes from the vectors to the first mapped descendants of both bones (CMU's zero-length bones are looked
through): one vector gives the minimal rotation (swing), left and right children (hips, chest) give a full frame
(the up or neck direction, then the left-right direction), a leaf uses its bone extents, and a bone without any
keeps its parent's ``A``.  The mapped bone nearest the root (the hips) is aligned about the up axis only (its
facing), so that hip joints placed differently by two skeletons do not tilt the pelvis.  With equal rest
directions ``A = I``, so a target whose proportions equal the source's reproduces the source's joint positions
exactly, whatever its bone frames and names.

World orientations become target joint values through :func:`animkit.rig.joint_angles_from_local` (each joint's
kind, Euler order and axes; one continuity rule), level by level from the root, each joint relative to its
parent's *achieved* orientation: a hinge (the humanoid's knees and elbows) takes the twist about its axis, a joint
limit clamps the value (counted), and the child then still turns to the source's world orientation.  Before that,
:meth:`RetargetPlan.calibrated` rolls each hinge's parent about its length so that the hinge axis is the axis the
source's joint bends about in the clip (CMU's elbows bend 30 degrees off the humanoid's elbow axis).  Unmapped
target bones keep their rest pose relative to their parent; unmapped source bones fold their rotation into their
mapped descendants (their world orientation includes it).

The **root motion** goes onto the mapped bone nearest the target's root (its "hips"): its world position is the
source hips' world position times ``scale`` (by default the ratio of the hip heights above the lowest rest point,
:func:`hip_height`; a CMU clip in its file units onto a character in metres comes out metre-sized).  Both worlds
have the floor at height 0 along ``up_axis``.  ``in_place=True`` holds the hips over their rest position (no
horizontal root motion; height and facing kept).  Translations of other source joints are not transferred.

Everything is batched over frames (chunks of :data:`CHUNK` frames bound the memory); the only Python loops run over
the target's depth levels.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._shapes import as_float_array
from ..cleanup.body import Foot
from ..errors import InvalidInputError
from ..rig import Skeleton, bind_pose, forward_kinematics, joint_angles_from_local, local_from_bone_last
from ..rig.motion import Motion
from .mapping import BoneMapping, bone_roles, map_bones
from .report import RetargetReport, quality_report, segment_vectors

__all__ = ["CHUNK", "RetargetPlan", "RetargetResult", "hip_height", "leg_length", "plan_retarget", "retarget"]

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]

CHUNK = 8192  # frames per batch: bounds the temporaries (a few 100 MB at 45k frames otherwise)


# ------------------------------------------------------------------------------------------------ small math


def _unit(v: Array) -> Array:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.asarray(v / np.where(n > 0, n, 1.0))


def _swing(u: Array, v: Array) -> Array:
    """The smallest rotation (3, 3) turning direction ``u`` onto direction ``v``."""
    a, b = _unit(u), _unit(v)
    c = float(np.clip(a @ b, -1.0, 1.0))
    axis = np.cross(a, b)
    s = float(np.linalg.norm(axis))
    if s < 1e-15:
        if c > 0:
            return np.eye(3)
        # opposite: half a turn about any axis perpendicular to u
        p = np.cross(a, np.eye(3)[int(np.argmin(np.abs(a)))])
        p = _unit(p)
        return np.asarray(2.0 * np.outer(p, p) - np.eye(3))
    k = axis / s
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.asarray(np.eye(3) + s * K + (1 - c) * K @ K)


def _frame(primary: Array, secondary: Array) -> Array | None:
    """Orthonormal frame (columns) from a primary direction and a secondary one (None when degenerate)."""
    e1 = _unit(primary)
    s = secondary - (secondary @ e1) * e1
    if float(np.linalg.norm(s)) < 1e-6 * max(float(np.linalg.norm(secondary)), 1e-300):
        return None
    e2 = _unit(s)
    return np.stack([e1, e2, np.cross(e1, e2)], axis=-1)


def _heading(u: Array, v: Array, up: int) -> Array:
    """Rotation about the up axis turning the horizontal part of ``u`` onto that of ``v`` (identity if vertical)."""
    hu, hv = u.copy(), v.copy()
    hu[up] = 0.0
    hv[up] = 0.0
    nu, nv = float(np.linalg.norm(hu)), float(np.linalg.norm(hv))
    if nu < 1e-9 * max(float(np.linalg.norm(u)), 1e-300) or nv < 1e-9 * max(float(np.linalg.norm(v)), 1e-300):
        return np.eye(3)
    return _swing(hu, hv)


def _rest(sk: Skeleton) -> tuple[Array, Array, Array]:
    """Rest world rotations (J, 3, 3), joint positions (J, 3) and bone tips (J, 3)."""
    b = np.asarray(bind_pose(sk).local_from_bind, dtype=float)
    rot = b[:, :3, :3]
    pos = b[:, :3, 3]
    tips = np.asarray(np.einsum("jik,jk->ji", rot, np.asarray(sk.extents, dtype=float)) + pos, dtype=float)
    return rot, pos, tips


def _mul(a: Array, b: Array) -> Array:
    """Products of component-major rotation arrays (3, 3, f) @ (3, 3, f)."""
    return np.asarray((a[:, :, None, :] * b[None, :, :, :]).sum(axis=1))


def _mul_const(a: Array, c: Array) -> Array:
    """``a @ c`` for a component-major array (3, 3, f) and a constant (3, 3)."""
    return np.asarray((a[:, :, None, :] * c[None, :, :, None]).sum(axis=1))


def _const_mul(c: Array, a: Array) -> Array:
    """``c @ a`` for a constant (3, 3) and a component-major array (3, 3, f)."""
    return np.asarray((c[:, :, None, None] * a[None, :, :, :]).sum(axis=1))


def _descends(sk: Skeleton, a: int, b: int) -> bool:
    """True when ``b`` is ``a`` or below it."""
    while b >= 0:
        if b == a:
            return True
        b = int(sk.parents[b])
    return False


def hip_height(skeleton: Skeleton, bone: int | str | None = None, up_axis: int = 1) -> float:
    """Rest-pose height of ``bone`` (default: the first root) above the skeleton's lowest joint or bone tip.

    For a standing character whose root is the hips this is the hip (leg) height: CMU clips about 17 file units,
    the built-in humanoid 0.91 m.  When the bone is not above anything (a rig that hangs down or lies flat) the
    largest distance from it to any joint or tip is returned instead.
    """
    if skeleton.n_bones == 0:
        raise InvalidInputError("skeleton has no joints")
    if up_axis not in (0, 1, 2):
        raise InvalidInputError(f"up_axis must be 0, 1 or 2, got {up_axis!r}")
    j = skeleton.roots[0] if bone is None else (skeleton.index(bone) if isinstance(bone, str) else int(bone))
    _, pos, tips = _rest(skeleton)
    pts = np.concatenate([pos, tips])
    h = float(pos[j, up_axis] - pts[:, up_axis].min())
    if h > 1e-9 * max(float(np.abs(pts).max()), 1e-300):
        return h
    return float(np.linalg.norm(pts - pos[j], axis=-1).max())


def leg_length(skeleton: Skeleton, up_axis: int = 1) -> float:
    """Hip height of the first root (:func:`hip_height`); the name the earlier ``animkit.rig.retarget`` used."""
    return hip_height(skeleton, None, up_axis)


# ------------------------------------------------------------------------------------------------ the plan


@dataclass(frozen=True)
class _Level:
    joints: IntArray  # target joints of this depth
    parents: IntArray
    unmapped: IntArray  # positions (into joints) of unmapped joints
    mapped: IntArray  # positions of mapped joints
    mapped_joints: IntArray  # their target indices
    pair: IntArray  # their pair indices
    limited: NDArray[np.bool_]  # (m, 3) components with finite limits
    lo: Array
    hi: Array
    exact: NDArray[np.bool_]  # (m,) ball / free joints with every component free: achieved == intended
    sub: Skeleton | None  # the mapped joints as roots (their achieved local rotation from their values)
    source: IntArray  # (m,) source bone of each mapped joint
    offset: Array  # (m, 3, 3) C: intended world rotation = source world rotation @ C
    offset_axes: Array  # (m, 3, 3) C @ axes
    rest_axes: Array  # (m, 3, 3) rest rotation @ axes (the joint rotation is (P rest_axes)^T W C axes)
    parent_of: NDArray[np.bool_]  # (m,) the joint has children (its achieved world rotation is needed)


@dataclass(frozen=True, eq=False)
class RetargetPlan:
    """Everything about a source/target pair that does not depend on the motion (build with :func:`plan_retarget`).

    Attributes
    ----------
    mapping : BoneMapping
        The bone pairs.
    alignment : (n, 3, 3)
        Rest alignment ``A_k`` per pair (world space; see the module docstring).
    offset : (n, 3, 3)
        ``Rs0[j]^T A_k Rt0[k]``: a pair's target world rotation is the source's times this.
    scale : float
        Root motion scale (target units per source unit).
    hips, hips_source : int
        The target bone that carries the root motion and the source bone it follows.
    up_axis : int
    directions : tuple of (int, int, int, int)
        Per pair ``(target bone, target child, source bone, source child)`` of the segment the quality report
        measures (-1 children when the pair has no segment: a leaf without extents); a child equal to the bone
        means its tip.
    feet : tuple of animkit.cleanup.Foot
        The target's legs (named "l", "r"): thigh, shin, foot and toe bones (toe None when the leg has none), whose
        contacts the quality report detects.
    """

    mapping: BoneMapping
    alignment: Array
    offset: Array
    scale: float
    hips: int
    hips_source: int
    up_axis: int
    directions: tuple[tuple[int, int, int, int], ...]
    feet: tuple[Foot, ...]
    _levels: tuple[_Level, ...] = field(repr=False)
    _rest_local: Array = field(repr=False)  # (Jt, 3, 3) rest local rotation of each target joint
    _hips_parent: tuple[Array, Array] = field(repr=False)  # rest world rotation and position of the hips' parent
    _keep: IntArray = field(repr=False)  # source bones forward kinematics needs (mapped ones and their ancestors)
    _pruned: Skeleton = field(repr=False)  # the source skeleton of those bones only
    _hinges: tuple[tuple[int, int], ...] = field(repr=False, default=())  # (hinge pair, its ball parent's pair)

    @property
    def source(self) -> Skeleton:
        return self.mapping.source

    @property
    def target(self) -> Skeleton:
        return self.mapping.target

    def apply(
        self,
        motion: Motion | None = None,
        *,
        world_from_bone: ArrayLike | None = None,
        frame_time: float | None = None,
        name: str | None = None,
        in_place: bool = False,
        limits: bool = True,
        report: bool = True,
        calibrate: bool = True,
        backend: str | None = None,
    ) -> RetargetResult:
        """Retarget a motion (or the source's per-frame world transforms) onto the target.

        Parameters
        ----------
        motion : Motion, optional
            A motion of :attr:`source`.
        world_from_bone : array_like (F, Js, 4, 4), optional
            Instead of ``motion``: the source bones' world transforms per frame (rigid; e.g. sampled from a glTF
            animation), with ``frame_time``.
        frame_time : float, optional
            Seconds per frame (default: the motion's).
        name : str, optional
            Name of the result (default the motion's).
        in_place : bool
            Hold the hips over their rest position (no horizontal root motion).
        limits : bool
            Clamp to the target's joint limits (counted in the report).
        report : bool
            Compute the quality report (needs a forward kinematics pass of the target).
        calibrate : bool
            Turn the hinges' axes to the axis the source's joint bends about in this motion
            (:meth:`calibrated`; default True).
        backend : {"auto", "numpy", "numba"}, optional
            Forward kinematics backend (default: the environment's choice).

        Returns
        -------
        RetargetResult
        """
        src = self.source
        Js = src.n_bones
        if (motion is None) == (world_from_bone is None):
            raise InvalidInputError("give a motion or world_from_bone (not both)")
        be = "auto" if backend is None else backend
        if motion is not None:
            if not isinstance(motion, Motion):
                raise InvalidInputError(f"motion must be an animkit.rig.motion.Motion, got {type(motion).__name__}")
            if motion.skeleton is not src and (motion.skeleton.names != src.names
                                               or not np.array_equal(motion.skeleton.parents, src.parents)):
                raise InvalidInputError("motion is not on the plan's source skeleton (other bone names)")
            F = motion.n_frames
            ft = motion.frame_time if frame_time is None else float(frame_time)
            nm = motion.name if name is None else name
            world = None
        else:
            assert world_from_bone is not None
            world = as_float_array("world_from_bone", world_from_bone, trailing=(Js, 4, 4))
            if world.ndim != 4:
                raise InvalidInputError(f"world_from_bone must have shape (F, {Js}, 4, 4), got {world.shape}")
            F = world.shape[0]
            if frame_time is None:
                raise InvalidInputError("world_from_bone needs frame_time")
            ft = float(frame_time)
            nm = name or "retarget"
        if not np.isfinite(ft) or ft <= 0:
            raise InvalidInputError(f"frame_time must be a positive number of seconds, got {frame_time!r}")
        if F == 0:
            raise InvalidInputError("the motion has no frames")
        if calibrate and self._hinges:
            cal = self.calibrated(motion, world_from_bone=world, backend=backend)
            if cal is not self:
                return cal.apply(motion, world_from_bone=world, frame_time=ft, name=nm, in_place=in_place,
                                 limits=limits, report=report, calibrate=False, backend=backend)
        tgt = self.target
        Jt = tgt.n_bones
        rot = np.zeros((F, Jt, 3))
        trans = np.zeros((F, Jt, 3))
        clamps = np.zeros((Jt, 3), dtype=np.int64)
        clamped_frames = np.zeros(F, dtype=bool)
        src_segs = []
        ref: Array | None = None
        up = self.up_axis
        sdirs = [(self._pos(j), self._pos(jd) if jd >= 0 else -1) for _, _, j, jd in self.directions]
        ext_s = np.asarray(self._pruned.extents, dtype=float)
        rest_pos = _rest(tgt)[1]
        for c0 in range(0, F, CHUNK):
            c1 = min(F, c0 + CHUNK)
            keep = self._keep
            # source world transforms batch-last (Js, 4, 4, f): the layout of the rotation algebra below
            if motion is not None:  # forward kinematics of the bones that matter (fingers and toes do not)
                tr = None if motion.translations is None else motion.translations[c0:c1, keep]
                wl = np.asarray(local_from_bone_last(self._pruned, motion.rotations[c0:c1, keep], tr, backend=be),
                                dtype=np.float64)
            else:
                assert world is not None
                wl = np.ascontiguousarray(np.moveaxis(world[c0:c1, keep], 0, -1), dtype=np.float64)
            a, cl, clf = self._solve_levels(wl, ref, limits, be)
            rot[c0:c1] = a
            clamps += cl
            clamped_frames[c0:c1] = clf
            ref = a[-1]
            # root motion
            p = self.scale * wl[self._pos(self.hips_source), :3, 3].T
            if in_place:
                hor = [i for i in range(3) if i != up]
                p[:, hor] = rest_pos[self.hips, hor]
            r_pw, p_pw = self._hips_parent
            trans[c0:c1, self.hips] = (p - p_pw) @ r_pw - np.asarray(tgt.offsets[self.hips])
            if report:
                src_segs.append(segment_vectors(np.ascontiguousarray(np.moveaxis(wl, -1, 0)), ext_s, sdirs))
            del wl
        out = Motion(tgt, rot, trans, ft, nm)
        rep = None
        if report:
            rep = quality_report(self.mapping, out, np.concatenate(src_segs), self.directions, self.feet,
                                 scale=self.scale, clamps=clamps, clamped_frames=clamped_frames, up_axis=up,
                                 backend=be)
        return RetargetResult(out, self, rep, clamps, int(clamped_frames.sum()), in_place)

    def calibrated(self, motion: Motion | None = None, *, world_from_bone: ArrayLike | None = None,
                   max_frames: int = 1024, backend: str | None = None) -> RetargetPlan:
        """This plan with each target hinge's axis turned to the axis its source joint bends about in ``motion``.

        A hinge (the humanoid's elbows and knees) only takes the twist about its own axis.  Where the source's
        joint bends about another axis (CMU's elbows bend 30 degrees off the humanoid's elbow axis in the T-pose),
        the hinge's parent bone (a ball joint: the upper arm) is rolled about its own length, and the hinge with
        it, so that the hinge axis matches the principal axis of the source joint's rotations over the motion
        (up to ``max_frames`` frames, evenly spaced).  Bone directions are unchanged.  Returns ``self`` when no
        hinge needs it (a turn below 1 degree, or a source joint that hardly bends).
        """
        if not self._hinges:
            return self
        keep = self._keep
        if motion is not None:
            F = motion.n_frames
            idx = np.unique(np.linspace(0, F - 1, min(F, max_frames)).astype(np.int64))
            tr = None if motion.translations is None else motion.translations[idx][:, keep]
            ws = forward_kinematics(self._pruned, motion.rotations[idx][:, keep], tr,
                                    backend="auto" if backend is None else backend).local_from_bone
        elif world_from_bone is not None:
            w = np.asarray(world_from_bone, dtype=float)
            idx = np.unique(np.linspace(0, w.shape[0] - 1, min(w.shape[0], max_frames)).astype(np.int64))
            ws = w[idx][:, keep]
        else:
            raise InvalidInputError("calibrated needs a motion or world_from_bone")
        from ..transforms import matrix_from_quat, quat_from_axis_angle, quat_from_matrix, quat_log

        b0 = np.asarray(bind_pose(self._pruned).local_from_bind, dtype=float)
        rs0, ps0 = b0[:, :3, :3], b0[:, :3, 3]
        tgt = self.target
        offset, align = self.offset.copy(), self.alignment.copy()
        tix, six = self.mapping.target_index, self.mapping.source_index
        changed = False
        for ih, ip in self._hinges:
            h = int(tix[ih])
            jh, jp = self._pos(int(six[ih])), self._pos(int(six[ip]))
            s0 = rs0[jp].T @ rs0[jh]
            e = np.swapaxes(ws[:, jp, :3, :3], -1, -2) @ ws[:, jh, :3, :3] @ s0.T  # deviation, parent frame
            rv = quat_log(quat_from_matrix(e))
            if np.linalg.norm(rv, axis=-1).max(initial=0.0) < np.radians(10.0):
                continue
            omega = np.linalg.svd(rv, full_matrices=False)[2][0]
            u_p = self._rest_local[h] @ np.asarray(tgt.axes[h]) @ np.asarray(tgt.joint_axis[h])
            u = offset[ip] @ u_p  # the hinge axis in the source parent's frame
            t = _unit(rs0[jp].T @ (ps0[jh] - ps0[jp]))  # the parent bone's length
            v = omega * (1.0 if u @ omega >= 0 else -1.0)
            uu, vv = u - (u @ t) * t, v - (v @ t) * t
            if np.linalg.norm(uu) < 1e-3 or np.linalg.norm(vv) < 1e-3:
                continue
            phi = float(np.arctan2(t @ np.cross(uu, vv), uu @ vv))
            if abs(phi) < np.radians(1.0):
                continue
            turn = matrix_from_quat(quat_from_axis_angle(t, phi))
            offset[ip] = turn @ offset[ip]
            offset[ih] = s0.T @ turn @ s0 @ offset[ih]
            world_turn = rs0[jp] @ turn @ rs0[jp].T
            align[ip] = world_turn @ align[ip]
            align[ih] = world_turn @ align[ih]
            changed = True
        if not changed:
            return self
        axes = np.asarray(tgt.axes, dtype=float)
        levels = tuple(replace(lv, offset=offset[lv.pair], offset_axes=offset[lv.pair] @ axes[lv.mapped_joints])
                       for lv in self._levels)
        return replace(self, alignment=align, offset=offset, _levels=levels)

    def _pos(self, source_bone: int) -> int:
        """Position of a source bone in the pruned source skeleton."""
        return int(np.searchsorted(self._keep, source_bone))

    def _solve_levels(self, wl: Array, ref: Array | None, limits: bool, backend: str
                      ) -> tuple[Array, NDArray[np.int64], NDArray[np.bool_]]:
        """Joint values (f, Jt, 3) of the target for source world transforms ``wl`` (Js, 4, 4, f), level by level
        (see the module docstring); also the clamp counts (Jt, 3) and the frames with clamps (f,).

        The rotation algebra runs on component-major arrays (3, 3, f): every 3x3 product is then 27 multiply-adds
        over contiguous frame vectors, four times faster than numpy's batched 3x3 ``matmul``.
        """
        tgt = self.target
        f = wl.shape[-1]
        Jt = tgt.n_bones
        angles = np.zeros((f, Jt, 3))
        rs = wl[:, :3, :3]  # (Js, 3, 3, f) source world rotations
        ach = np.empty((Jt, 3, 3, f))  # achieved world rotations (filled for joints with children)
        clamps = np.zeros((Jt, 3), dtype=np.int64)
        clamped_frames = np.zeros(f, dtype=bool)
        for lv in self._levels:
            parent_rot = [None if p < 0 else ach[p] for p in lv.parents.tolist()]
            for i in lv.unmapped.tolist():
                j = int(lv.joints[i])
                pr = parent_rot[i]
                rl = self._rest_local[j]
                ach[j] = np.broadcast_to(rl[..., None], (3, 3, f)) if pr is None else _mul_const(pr, rl)
            m = lv.mapped.size
            if not m:
                continue
            mj = lv.mapped_joints
            rj = np.empty((m, 3, 3, f))
            for i in range(m):  # a loop over the level's joints
                w_a = _mul_const(rs[lv.source[i]], lv.offset_axes[i])  # W C A
                pr = parent_rot[lv.mapped[i]]
                x = w_a if pr is None else _mul(np.swapaxes(pr, 0, 1), w_a)  # P^T W C A
                rj[i] = _const_mul(lv.rest_axes[i].T, x)  # R_joint = (R_rest A)^T P^T W C A
            a = joint_angles_from_local(tgt, np.moveaxis(rj, -1, 0), frame="joint", joints=mj.tolist(),
                                        reference=None if ref is None else ref[mj])
            changed = np.zeros(a.shape, dtype=bool)
            if limits and lv.limited.any():
                lim = lv.limited
                mid = 0.5 * (np.where(lim, lv.lo, 0.0) + np.where(lim, lv.hi, 0.0))
                # values the continuity rule carried past +-pi: the turn nearest the limits' middle first
                wrapped = np.where(lim, a + 2 * np.pi * np.round((mid - a) / (2 * np.pi)), a)
                c = np.clip(wrapped, lv.lo, lv.hi)
                changed = lim & (np.abs(c - wrapped) > 1e-12)
                a = np.where(lim, c, a)
                clamps[mj] += changed.sum(axis=0)
                clamped_frames |= changed.any(axis=(1, 2))
            angles[:, mj] = a
            # achieved world rotations, for joints with children: the intended one where the joint could take
            # it, else from its values (hinges, partial joints, clamped frames)
            redo = ~lv.exact[None, :] | changed.any(axis=-1)  # (f, m)
            for i in np.flatnonzero(lv.parent_of & lv.exact).tolist():
                ach[mj[i]] = _mul_const(rs[lv.source[i]], lv.offset[i])
            cols = np.flatnonzero(lv.parent_of & redo.any(axis=0))
            if cols.size and lv.sub is not None:
                rows = np.flatnonzero(redo[:, cols].any(axis=1))
                every = rows.size > f // 4  # then every frame: slices are cheaper than gathers and scatters
                pose = np.zeros((f if every else rows.size, lv.sub.n_bones, 3))
                pose[:, cols] = a[:, cols] if every else a[rows][:, cols]
                lr_s = local_from_bone_last(lv.sub, pose, backend=backend)[:, :3, :3]  # (m, 3, 3, frames)
                for i in cols.tolist():
                    pr = parent_rot[lv.mapped[i]]
                    if every:
                        ach[mj[i]] = lr_s[i] if pr is None else _mul(pr, lr_s[i])
                    else:
                        ach[mj[i]][..., rows] = lr_s[i] if pr is None else _mul(pr[..., rows], lr_s[i])
        return angles, clamps, clamped_frames


@dataclass(frozen=True, eq=False)
class RetargetResult:
    """What :meth:`RetargetPlan.apply` returns.

    Attributes
    ----------
    motion : Motion
        The motion on the target skeleton: joint values (F, Jt, 3) and translations (F, Jt, 3) (the hips' only).
    plan : RetargetPlan
    report : RetargetReport or None
        Quality figures (``report=False``: None).
    clamps : (Jt, 3) int
        Values clamped to joint limits, per joint and component.
    clamped_frames : int
        Frames in which any value was clamped.
    in_place : bool
    """

    motion: Motion
    plan: RetargetPlan
    report: RetargetReport | None
    clamps: NDArray[np.int64]
    clamped_frames: int
    in_place: bool

    @property
    def mapping(self) -> BoneMapping:
        return self.plan.mapping

    @property
    def n_clamped(self) -> int:
        """Total number of clamped values."""
        return int(self.clamps.sum())


def _direction_pairs(mapping: BoneMapping, k: int, j: int, pairs: Mapping[int, int], pt: Array, ps: Array,
                     eps_t: float, eps_s: float) -> list[tuple[int, int]]:
    """(target descendant, source descendant) of the first mapped descendants of ``k`` whose vectors from the
    pair are non-zero on both sides (zero-length ones are looked through)."""
    tgt, src = mapping.target, mapping.source
    out: list[tuple[int, int]] = []
    todo = list(tgt.children[k])
    while todo:
        d = todo.pop(0)
        if d in pairs:
            jd = pairs[d]
            if _descends(src, j, jd) and jd != j:
                if np.linalg.norm(pt[d] - pt[k]) > eps_t and np.linalg.norm(ps[jd] - ps[j]) > eps_s:
                    out.append((d, jd))
                    continue
        todo.extend(tgt.children[d])
    return out


def plan_retarget(
    source: Skeleton,
    target: Skeleton,
    bone_map: Mapping[str, str | None] | None = None,
    *,
    mapping: BoneMapping | None = None,
    auto: bool = True,
    scale: float | None = None,
    up_axis: int = 1,
) -> RetargetPlan:
    """Map the bones and compute the rest alignment, root and limit data of a source/target pair.

    Parameters
    ----------
    source, target : Skeleton
    bone_map : mapping of str to str or None, optional
        ``{target bone: source bone}`` overrides (see :func:`animkit.retarget.map_bones`).
    mapping : BoneMapping, optional
        A mapping made before (then ``bone_map`` must be None).
    auto : bool
        Pair the bones ``bone_map`` does not name automatically (default True).
    scale : float, optional
        Root motion scale (target units per source unit).  Default: the ratio of the hips' heights above the
        lowest joint or bone tip, the source's in its rest pose, the target's in the source's rest directions (its
        rest pose turned by the alignment, so that spread legs stand lower); for equal rest directions that is
        ``hip_height(target, hips) / hip_height(source, hips_source)``.
    up_axis : int
        Up axis of both worlds (1 = y, as glTF, BVH and the built-in humanoid).

    Raises
    ------
    InvalidInputError
        See :func:`animkit.retarget.map_bones`; a non-positive ``scale``.
    """
    if mapping is None:
        mapping = map_bones(source, target, bone_map, auto=auto, up_axis=up_axis)
    elif bone_map is not None:
        raise InvalidInputError("give bone_map or mapping, not both")
    if up_axis not in (0, 1, 2):
        raise InvalidInputError(f"up_axis must be 0, 1 or 2, got {up_axis!r}")
    src, tgt = mapping.source, mapping.target
    tix, six = mapping.target_index, mapping.source_index
    pairs = {int(k): int(j) for k, j in zip(tix, six)}
    pair_of = {int(k): i for i, k in enumerate(tix)}
    rs0, ps0, tips_s = _rest(src)
    rt0, pt0, tips_t = _rest(tgt)
    span_s = float(np.ptp(np.concatenate([ps0, tips_s]), axis=0).max()) or 1.0
    span_t = float(np.ptp(np.concatenate([pt0, tips_t]), axis=0).max()) or 1.0
    eps_s, eps_t = 1e-6 * span_s, 1e-6 * span_t
    sides = bone_roles(tgt, up_axis).sides
    # the hips: the mapped target bone nearest the root
    hips = min(pairs, key=lambda k: (int(tgt.depths[k]), k))
    hips_source = pairs[hips]
    A = np.empty((len(tix), 3, 3))
    directions: list[tuple[int, int, int, int]] = []
    for i, (k, j) in enumerate(zip(tix.tolist(), six.tolist())):
        dp = _direction_pairs(mapping, k, j, pairs, pt0, ps0, eps_t, eps_s)
        vt = [pt0[d] - pt0[k] for d, _ in dp]
        vs = [ps0[jd] - ps0[j] for _, jd in dp]
        sd = [sides[d] for d, _ in dp]
        lat_t = sum((v * (1 if s == "l" else -1) for v, s in zip(vt, sd) if s), np.zeros(3))
        lat_s = sum((v * (1 if s == "l" else -1) for v, s in zip(vs, sd) if s), np.zeros(3))
        has_lat = {"l", "r"} <= set(sd)
        unsided = [n for n, s in enumerate(sd) if not s]
        ext_t = rt0[k] @ np.asarray(tgt.extents[k], dtype=float)
        ext_s = rs0[j] @ np.asarray(src.extents[j], dtype=float)
        if k == hips:
            if has_lat:
                a = _heading(lat_t, lat_s, up_axis)
            elif dp:
                a = _heading(sum(vt, np.zeros(3)), sum(vs, np.zeros(3)), up_axis)
            else:
                a = np.eye(3)
        elif has_lat:
            prim_t = sum((_unit(vt[n]) for n in unsided), np.zeros(3)) if unsided else sum(
                (_unit(v) for v in vt), np.zeros(3))
            prim_s = sum((_unit(vs[n]) for n in unsided), np.zeros(3)) if unsided else sum(
                (_unit(v) for v in vs), np.zeros(3))
            ft_, fs_ = _frame(prim_t, lat_t), _frame(prim_s, lat_s)
            a = fs_ @ ft_.T if ft_ is not None and fs_ is not None else _swing(lat_t, lat_s)
        elif dp:
            a = _swing(sum((_unit(v) for v in vt), np.zeros(3)), sum((_unit(v) for v in vs), np.zeros(3)))
        elif np.linalg.norm(ext_t) > eps_t and np.linalg.norm(ext_s) > eps_s:
            a = _swing(ext_t, ext_s)
        else:
            p = int(tgt.parents[k])
            while p >= 0 and p not in pair_of:
                p = int(tgt.parents[p])
            a = A[pair_of[p]] if p >= 0 else np.eye(3)
        A[i] = a
        # the segment the report measures: the unsided child (spine, neck), else the first; leaves: the tips
        if dp:
            n = unsided[0] if unsided else 0
            directions.append((k, dp[n][0], j, dp[n][1]))
        elif np.linalg.norm(ext_t) > eps_t and np.linalg.norm(ext_s) > eps_s:
            directions.append((k, k, j, j))
        else:
            directions.append((k, -1, j, -1))
    offset = np.swapaxes(rs0[six], -1, -2) @ A @ rt0[tix]
    if scale is not None:
        scale_v = float(scale)
        if not np.isfinite(scale_v) or scale_v <= 0:
            raise InvalidInputError(f"scale must be a positive number, got {scale!r}")
    # the source bones forward kinematics needs: the mapped ones and their ancestors
    keep_set: set[int] = set()
    for j in six.tolist():
        while j >= 0 and j not in keep_set:
            keep_set.add(j)
            j = int(src.parents[j])
    keep = np.array(sorted(keep_set), dtype=np.int64)
    pos_of = {int(j): i for i, j in enumerate(keep)}
    pruned = Skeleton.from_arrays(
        [src.names[j] for j in keep], [pos_of[int(src.parents[j])] if src.parents[j] >= 0 else -1 for j in keep],
        np.asarray(src.offsets)[keep], np.asarray(src.extents)[keep], axes=np.asarray(src.axes)[keep],
        rest_rotations=np.asarray(src.rest_rotations)[keep], joint_kinds=[src.joint_kinds[j] for j in keep],
        euler_orders=[src.euler_orders[j] for j in keep], joint_axis=np.asarray(src.joint_axis)[keep],
        dof_mask=np.asarray(src.dof_mask)[keep])
    # per-level data
    from ..transforms import matrix_from_quat

    rest_local = matrix_from_quat(np.asarray(tgt.rest_rotations, dtype=float))
    depths = np.asarray(tgt.depths)
    levels = []
    lower, upper = np.asarray(tgt.lower), np.asarray(tgt.upper)
    mask = np.asarray(tgt.dof_mask)
    for d in range(int(depths.max()) + 1 if tgt.n_bones else 0):
        js = np.flatnonzero(depths == d)
        par = np.asarray(tgt.parents)[js]
        mpos = np.array([i for i, j in enumerate(js) if int(j) in pair_of], dtype=np.int64)
        upos = np.array([i for i, j in enumerate(js) if int(j) not in pair_of], dtype=np.int64)
        mj = js[mpos] if mpos.size else np.zeros(0, dtype=np.int64)
        lo, hi = lower[mj], upper[mj]
        limited = np.isfinite(lo) & np.isfinite(hi) & mask[mj]
        exact = np.array([tgt.joint_kinds[j] in ("ball", "free") and bool(mask[j].all()) for j in mj], dtype=bool)
        # fixed joints (and pistons, which do not turn) keep their rest rotation: treated as unmapped
        still = np.array([tgt.joint_kinds[j] in ("fixed", "piston") for j in mj], dtype=bool)
        if still.any():
            upos = np.sort(np.concatenate([upos, mpos[still]]))
            mpos, mj, lo, hi, limited, exact = (mpos[~still], mj[~still], lo[~still], hi[~still], limited[~still],
                                                exact[~still])
        sub = None
        if mj.size and (not exact.all() or limited.any()):
            sub = Skeleton.from_arrays(
                [tgt.names[j] for j in mj], -np.ones(mj.size, dtype=np.int64), axes=np.asarray(tgt.axes)[mj],
                rest_rotations=np.asarray(tgt.rest_rotations)[mj],
                joint_kinds=[tgt.joint_kinds[j] if tgt.joint_kinds[j] != "free" else "ball" for j in mj],
                euler_orders=[tgt.euler_orders[j] for j in mj], joint_axis=np.asarray(tgt.joint_axis)[mj],
                dof_mask=mask[mj])
        pidx = np.array([pair_of[int(j)] for j in mj], dtype=np.int64)
        ax = np.asarray(tgt.axes, dtype=float)[mj]
        levels.append(_Level(js, par, upos, mpos, mj, pidx, limited, np.where(limited, lo, -np.inf),
                             np.where(limited, hi, np.inf), exact, sub,
                             np.array([pos_of[int(j)] for j in six[pidx]], dtype=np.int64), offset[pidx],
                             offset[pidx] @ ax,
                             rest_local[mj] @ ax, np.array([bool(tgt.children[j]) for j in mj], dtype=bool)))
    hp = int(tgt.parents[hips])
    if hp >= 0:
        hips_parent = (rt0[hp], pt0[hp])
    else:
        hips_parent = (np.eye(3), np.zeros(3))
    roles_t = bone_roles(tgt, up_axis).roles
    feet = []
    for s in ("l", "r"):  # each leg as animkit.cleanup's Foot (its contact detector reads ankle and toe)
        role = {r.split(".")[0]: j for j, r in enumerate(roles_t) if r.endswith(f".{s}")}
        if "foot" in role:
            ankle = role["foot"]
            knee = role.get("shin", max(int(tgt.parents[ankle]), 0))
            feet.append(Foot(s, role.get("thigh", max(int(tgt.parents[knee]), 0)), knee, ankle, role.get("toe")))
    hinges = []
    for i, k in enumerate(tix.tolist()):  # hinges whose parent is a mapped ball joint (it can roll)
        p = int(tgt.parents[k])
        if tgt.joint_kinds[k] == "hinge" and p in pair_of and tgt.joint_kinds[p] in ("ball", "free") and \
                bool(np.asarray(tgt.dof_mask)[p].all()):
            hinges.append((i, pair_of[p]))
    plan = RetargetPlan(mapping, A, offset, 1.0, hips, hips_source, up_axis, tuple(directions), tuple(feet),
                        tuple(levels), rest_local, hips_parent, keep, pruned, tuple(hinges))
    if scale is None:
        # the hip heights of the source's rest pose and of the target *in the source's rest directions* (the
        # target's rest turned by the alignment: spread legs stand lower), so that feet that touch the floor in
        # the source's rest pose touch it on the target too
        rest_s = np.asarray(bind_pose(pruned).local_from_bind, dtype=float)[..., None]  # (Js, 4, 4, 1)
        angles = plan._solve_levels(rest_s, None, True, "numpy")[0]
        lfb = forward_kinematics(tgt, angles[0], backend="numpy").local_from_bone
        pts = np.concatenate([lfb[:, :3, 3], np.einsum("jik,jk->ji", lfb[:, :3, :3],
                                                       np.asarray(tgt.extents, dtype=float)) + lfb[:, :3, 3]])
        h_t = float(lfb[hips, up_axis, 3] - pts[:, up_axis].min())
        h_s = hip_height(src, hips_source, up_axis)
        if not h_t > 1e-9 * span_t:
            h_t = hip_height(tgt, hips, up_axis)
        scale_v = h_t / h_s
        if not np.isfinite(scale_v) or scale_v <= 0:
            raise InvalidInputError(f"cannot scale the root motion: hip heights {h_t!r} (target) and {h_s!r} "
                                    "(source); pass scale=")
    return replace(plan, scale=scale_v)


def retarget(
    motion: Motion,
    target: Skeleton,
    joint_map: Mapping[str, str] | None = None,
    *,
    bone_map: Mapping[str, str | None] | None = None,
    scale: float | None = None,
    up_axis: int = 1,
    in_place: bool = False,
    limits: bool = True,
    backend: str | None = None,
) -> Motion:
    """``motion`` played on ``target``: the one-call form of :func:`plan_retarget` and :meth:`RetargetPlan.apply`.

    Parameters
    ----------
    motion : Motion
        Source motion (e.g. ``animkit.load("walk.bvh").motion``).
    target : Skeleton
        Skeleton to drive.
    joint_map : mapping of str to str, optional
        ``{source bone: target bone}``, the earlier ``animkit.rig.retarget`` form: only these pairs (no automatic
        mapping of the other bones, which keep their rest pose).  New code passes ``bone_map``.
    bone_map : mapping of str to str or None, optional
        ``{target bone: source bone}`` overriding the automatic mapping (see :func:`animkit.retarget.map_bones`).
    scale, up_axis
        See :func:`plan_retarget`.
    in_place, limits, backend
        See :meth:`RetargetPlan.apply`.

    Returns
    -------
    Motion
        On ``target``, same frame time and name; use :meth:`RetargetPlan.apply` for the mapping and the report.
    """
    if joint_map is not None:
        if bone_map is not None:
            raise InvalidInputError("give joint_map ({source: target}) or bone_map ({target: source}), not both")
        bone_map = {str(t): str(s) for s, t in joint_map.items()}
        if len(bone_map) != len(joint_map):
            raise InvalidInputError("joint_map sends two source bones to one target bone")
    if not isinstance(motion, Motion):
        raise InvalidInputError(f"motion must be an animkit.rig.motion.Motion, got {type(motion).__name__}")
    plan = plan_retarget(motion.skeleton, target, bone_map, auto=joint_map is None, scale=scale, up_axis=up_axis)
    return plan.apply(motion, in_place=in_place, limits=limits, report=False, backend=backend).motion
