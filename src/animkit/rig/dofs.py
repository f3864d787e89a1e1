"""The degree-of-freedom view of a skeleton: every joint motion as a flat list of elementary DoFs.

:attr:`animkit.rig.Skeleton.dofs` (cached on the frozen skeleton) is a :class:`DofModel`.  Forward kinematics
walks it (:func:`animkit.rig.forward_kinematics`), IK solves for its values, and with ``dofs=True`` FK returns
every DoF's axis and pivot in the rig's space, so the lecture's gradient ``(axis x (p - r)) . (p - h)`` and the
Jacobian are one product over FK output (:func:`animkit.rig.point_jacobian`).

The walk, per joint ``j`` in parent order (``W_p``, ``t_p`` the parent's frame, identity / 0 for roots)::

    t = t_p + W_p (offset_j + translation_j)       # translation_j: the free joint's DoFs, else held values
    R = W_p @ pre_j                                 # pre_j = R_rest A B: the joint's DoF frame
    for each DoF d of j, in the order of the joint's product:
        axis_d = R[:, k_d]; pivot_d = t             # recorded before the DoF acts: the lecture's convention
        rotation: R = R @ R_k(q_d)                  # about coordinate axis k_d of the current frame
        slide:    t = t + axis_d q_d                # piston
    R = R @ post_j                                  # post_j = B^T A^T: back to the bone frame

``A`` is the joint's ``axes`` frame; ``B`` turns e_x onto the hinge / piston axis (identity otherwise), so every
DoF acts along a coordinate axis of its frame.  A ball joint ``"ZYX"`` gives z, y, x in that order: the lecture's
"x axis through the full frame, y with x undone, z with x and y undone" read from the root side.  It equals the
skeleton's ``T(offset) R_rest A R_joint(pose) A^T`` (a rotation about ``A e_k`` is ``A R_k A^T``).  A free joint's
three translation DoFs come first; their axes are the parent frame's and they act before ``pre``.

DoF values live in the pose arrays: ``source[d]`` indexes ``concatenate([pose.reshape(3J),
translations.reshape(3J)])`` (:meth:`DofModel.q_from_pose`, :meth:`DofModel.pose_from_q`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace
from functools import cached_property
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import InvalidInputError
from ..transforms.quaternion import matrix_from_quat

__all__ = ["ROTATION", "SLIDE", "TRANSLATION", "DofModel"]

ROTATION, SLIDE, TRANSLATION = 0, 1, 2
_AX = {"X": 0, "Y": 1, "Z": 2}
_BOUNDS_CAP = 4096

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]


def _ro(a: ArrayLike, dtype: Any = None) -> NDArray[Any]:
    out = np.array(a, dtype=dtype)
    out.setflags(write=False)
    return out


def _frame_with_x(v: Array) -> Array:
    """A rotation matrix whose first column is the unit vector ``v`` (identity when ``v`` is e_x)."""
    if np.array_equal(v, [1.0, 0.0, 0.0]):
        return np.eye(3)
    # second column: the coordinate axis least aligned with v, made orthogonal (Gram-Schmidt)
    e = np.eye(3)[int(np.argmin(np.abs(v)))]
    y = e - np.dot(e, v) * v
    y = y / np.linalg.norm(y)
    return np.column_stack([v, y, np.cross(v, y)])


@dataclass(frozen=True, eq=False)
class DofModel:
    """Flat degree-of-freedom description of a skeleton (read-only arrays; D DoFs, J joints).

    Attributes
    ----------
    parents : (J,) int
        Parent of each joint (-1 for roots), parents before children.
    joint : (D,) int
        Joint moved by each DoF.
    kind : (D,) int
        :data:`ROTATION` (ball, free, hinge; radians), :data:`SLIDE` (piston; length) or :data:`TRANSLATION`
        (a free joint's translation; length).
    axis : (D,) int
        Coordinate axis (0, 1, 2) of the DoF's frame it acts along (TRANSLATION: of the parent's frame).
    source : (D,) int
        Index of each DoF's value in ``concatenate([pose.reshape(3J), translations.reshape(3J)])``.
    joint_start : (J + 1,) int
        The DoFs of joint ``j`` are ``joint_start[j]:joint_start[j + 1]``, in the order of the joint's product.
    lower, upper : (D,)
        Limits from the skeleton (``-inf``/``inf`` when unlimited; translations are unlimited).
    active : (D,) bool
        DoFs that IK may move: the skeleton's ``dof_mask`` (translations of free joints always).
    pre_rotation, post_rotation : (J, 3, 3)
        ``R_rest A B`` and ``B^T A^T`` of every joint (see the module docstring).
    plain : (J,) bool
        Joints whose ``pre_rotation`` and ``post_rotation`` are the identity (BVH rigs: every joint).
    offsets, extents : (J, 3)
        The skeleton's offsets and bone extents.
    """

    names: tuple[str, ...]
    parents: IntArray
    joint: IntArray
    kind: IntArray
    axis: IntArray
    source: IntArray
    joint_start: IntArray
    lower: Array
    upper: Array
    active: NDArray[np.bool_]
    pre_rotation: Array
    post_rotation: Array
    plain: NDArray[np.bool_]
    offsets: Array
    extents: Array
    # per-instance caches of derived plans (compiled walks, kernel parameters), filled on first use
    _plans: dict[Any, Any] = field(default_factory=dict, repr=False, compare=False)
    # bounds per bone pair / handle set (IK's proof of "out of reach"), capped at _BOUNDS_CAP entries
    _bounds: dict[Any, Any] = field(default_factory=dict, repr=False, compare=False)

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_skeleton_arrays(cls, *, names: tuple[str, ...], parents: ArrayLike, offsets: ArrayLike,
                             extents: ArrayLike, axes: ArrayLike, rest_rotations: ArrayLike,
                             joint_kinds: tuple[str, ...], euler_orders: tuple[str, ...],
                             angle_index: tuple[tuple[int, int, int], ...], joint_axis: ArrayLike,
                             lower: ArrayLike, upper: ArrayLike, dof_mask: ArrayLike) -> DofModel:
        """Build from a skeleton's (already validated) fields; :attr:`animkit.rig.Skeleton.dofs` calls this.

        ``angle_index[j]`` is :func:`animkit.rig.skeleton.euler_angle_index` of joint ``j``'s Euler order: which
        pose component feeds each factor of the product.
        """
        par = np.asarray(parents, dtype=np.int64)
        n = par.shape[0]
        ax = np.asarray(axes, dtype=float).reshape(n, 3, 3)
        rest = matrix_from_quat(np.asarray(rest_rotations, dtype=float).reshape(n, 4)) if n else np.zeros((0, 3, 3))
        jax = np.asarray(joint_axis, dtype=float).reshape(n, 3)
        lo = np.asarray(lower, dtype=float).reshape(n, 3)
        hi = np.asarray(upper, dtype=float).reshape(n, 3)
        mask = np.asarray(dof_mask, dtype=bool).reshape(n, 3)
        d_joint: list[int] = []
        d_kind: list[int] = []
        d_axis: list[int] = []
        d_src: list[int] = []
        d_lo: list[float] = []
        d_hi: list[float] = []
        d_act: list[bool] = []
        start = [0]
        pre = np.empty((n, 3, 3))
        post = np.empty((n, 3, 3))
        eye = np.eye(3)

        def add(j: int, kind: int, axis: int, src: int, lo_: float, hi_: float, act: bool) -> None:
            d_joint.append(j)
            d_kind.append(kind)
            d_axis.append(axis)
            d_src.append(src)
            d_lo.append(lo_)
            d_hi.append(hi_)
            d_act.append(act)

        for j in range(n):
            kind = joint_kinds[j]
            frame = ax[j]
            if kind == "free":
                for k in range(3):
                    add(j, TRANSLATION, k, 3 * n + 3 * j + k, -np.inf, np.inf, True)
            if kind in ("ball", "free"):
                order = euler_orders[j]
                for ch, comp in zip(order, angle_index[j]):
                    add(j, ROTATION, _AX[ch], 3 * j + comp, float(lo[j, comp]), float(hi[j, comp]),
                        bool(mask[j, comp]))
            elif kind in ("hinge", "piston"):
                frame = ax[j] @ _frame_with_x(jax[j])
                add(j, ROTATION if kind == "hinge" else SLIDE, 0, 3 * j, float(lo[j, 0]), float(hi[j, 0]),
                    bool(mask[j, 0]))
            pre[j] = rest[j] @ frame
            post[j] = frame.T
            start.append(len(d_joint))
        plain = np.array([np.array_equal(pre[j], eye) and np.array_equal(post[j], eye) for j in range(n)],
                         dtype=bool)
        return cls(
            names=tuple(names), parents=_ro(par), joint=_ro(d_joint, np.int64), kind=_ro(d_kind, np.int64),
            axis=_ro(d_axis, np.int64), source=_ro(d_src, np.int64), joint_start=_ro(start, np.int64),
            lower=_ro(d_lo, float), upper=_ro(d_hi, float), active=_ro(d_act, bool), pre_rotation=_ro(pre),
            post_rotation=_ro(post), plain=_ro(plain), offsets=_ro(np.asarray(offsets, dtype=float)),
            extents=_ro(np.asarray(extents, dtype=float)))

    # ------------------------------------------------------------------ sizes and derived tables
    @property
    def n_joints(self) -> int:
        """Number of joints J."""
        return int(self.parents.shape[0])

    @property
    def n_dofs(self) -> int:
        """Number of DoFs D."""
        return int(self.joint.shape[0])

    @cached_property
    def ancestors(self) -> NDArray[np.bool_]:
        """(J, J) bool: ``ancestors[i, j]`` when joint ``j`` is ``i`` or one of ``i``'s ancestors."""
        n = self.n_joints
        anc = np.zeros((n, n), dtype=bool)
        for i in range(n):  # parents come first: a joint's row is its parent's plus itself
            p = int(self.parents[i])
            if p >= 0:
                anc[i] = anc[p]
            anc[i, i] = True
        return _ro(anc)

    @cached_property
    def roots_of(self) -> IntArray:
        """(J,) int: the root joint of every joint's chain."""
        out = np.arange(self.n_joints)
        for i in range(self.n_joints):
            p = int(self.parents[i])
            if p >= 0:
                out[i] = out[p]
        return _ro(out)

    @cached_property
    def affects(self) -> NDArray[np.bool_]:
        """(J, D) bool: DoF ``d`` moves bone ``i`` (its joint is ``i`` or one of ``i``'s ancestors)."""
        return _ro(self.ancestors[:, self.joint])

    @cached_property
    def size(self) -> float:
        """Rig size: the summed lengths of offsets and extents (at least 1e-12), the length scale of tolerances."""
        s = float(np.linalg.norm(self.extents, axis=-1).sum() + np.linalg.norm(self.offsets, axis=-1).sum())
        return max(s, 1e-12)

    @cached_property
    def clip_bounds(self) -> tuple[Array, Array]:
        """``(lower, upper)`` (D,) with the inactive DoFs unbounded: ``np.clip(q, *clip_bounds)`` clamps the rest."""
        return (_ro(np.where(self.active, self.lower, -np.inf)), _ro(np.where(self.active, self.upper, np.inf)))

    @cached_property
    def full_turns(self) -> NDArray[np.bool_]:
        """(D,) bool: active rotation DoFs whose limits span the full circle (IK wraps them into [-pi, pi))."""
        return _ro((self.kind == ROTATION) & (self.lower <= -np.pi) & (self.upper >= np.pi) & self.active)

    @cached_property
    def reads_translations(self) -> bool:
        """True when some DoF is a translation (the skeleton has a free joint)."""
        return bool(np.any(self.kind == TRANSLATION))

    @cached_property
    def names_of_dofs(self) -> tuple[str, ...]:
        """Readable DoF names: ``"elbow.x"`` (rotation / slide about pose component x), ``"hips.tx"``."""
        n = self.n_joints
        out = []
        for d in range(self.n_dofs):
            s = int(self.source[d])
            j = int(self.joint[d])
            out.append(f"{self.names[j]}.t{'xyz'[s - 3 * n - 3 * j]}" if s >= 3 * n else f"{self.names[j]}."
                       f"{'xyz'[s - 3 * j]}")
        return tuple(out)

    # ------------------------------------------------------------------ pose <-> DoF vector
    def q_from_pose(self, pose: ArrayLike, translations: ArrayLike | None = None) -> Array:
        """Gather the DoF vector (..., D) from a pose (..., J, 3) and optional translations (..., J, 3)."""
        p = np.asarray(pose, dtype=float)
        n = self.n_joints
        if p.shape[-2:] != (n, 3):
            raise InvalidInputError(f"pose must have shape (..., {n}, 3), got {p.shape}")
        if not self.reads_translations:
            return p.reshape(*p.shape[:-2], 3 * n)[..., self.source]
        t = np.zeros_like(p) if translations is None else np.asarray(translations, dtype=float)
        if t.shape != p.shape:
            batch = np.broadcast_shapes(p.shape[:-2], t.shape[:-2])
            p, t = np.broadcast_to(p, (*batch, n, 3)), np.broadcast_to(t, (*batch, n, 3))
        flat = np.concatenate([p.reshape(*p.shape[:-2], 3 * n), t.reshape(*t.shape[:-2], 3 * n)], -1)
        return flat[..., self.source]

    def pose_from_q(self, q: ArrayLike, pose: ArrayLike | None = None,
                    translations: ArrayLike | None = None) -> tuple[Array, Array]:
        """Scatter ``q`` (..., D) into copies of ``pose`` and ``translations`` (..., J, 3) (zeros where absent).

        Returns ``(pose, translations)``; components that are not DoFs keep the given values.
        """
        qa = np.asarray(q, dtype=float)
        n = self.n_joints
        batch = qa.shape[:-1]
        flat = np.zeros((*batch, 6 * n))
        if pose is not None:
            flat[..., : 3 * n] = np.broadcast_to(np.asarray(pose, dtype=float), (*batch, n, 3)).reshape(*batch, 3 * n)
        if translations is not None:
            flat[..., 3 * n:] = np.broadcast_to(np.asarray(translations, dtype=float),
                                                (*batch, n, 3)).reshape(*batch, 3 * n)
        flat[..., self.source] = qa
        return flat[..., : 3 * n].reshape(*batch, n, 3), flat[..., 3 * n:].reshape(*batch, n, 3)

    # ------------------------------------------------------------------ workspace bounds
    @cached_property
    def reach(self) -> tuple[Array, Array, Array]:
        """Workspace bounds of every bone tip: ``(origin (J, 3), lo (J,), hi (J,))``.

        Over every pose (any joint values within the limits, translations held at zero), bone ``i``'s tip lies
        at a distance in ``[lo[i], hi[i]]`` from ``origin[i]``, the origin of its chain's root joint (fixed
        while the root is not translated).  Rotations about a joint's origin keep distances to it, so the
        segments from joint origin to joint origin (and to the tip) bound the distance like a chain of rods:
        ``hi`` is their summed length, ``lo = max(0, 2 max - sum)``; a piston on the chain adds its largest
        extension to ``hi`` and drops the inner bound (``lo = 0``).  A free joint on the chain makes both
        unbounded (``hi = inf``, ``lo = 0``).  Limits are not used (they only shrink the workspace).
        """
        n = self.n_joints
        origin = np.zeros((n, 3))
        lo = np.zeros(n)
        hi = np.zeros(n)
        seg_len = np.linalg.norm(self.offsets, axis=-1)
        tip_len = np.linalg.norm(self.extents, axis=-1)
        for i in range(n):
            chain = []
            j = i
            while j >= 0:
                chain.append(j)
                j = int(self.parents[j])
            root = chain[-1]
            segs = [float(tip_len[i])] + [float(seg_len[j]) for j in chain if j != root]
            slide = 0.0
            free = False
            for j in chain:
                for d in range(int(self.joint_start[j]), int(self.joint_start[j + 1])):
                    if self.kind[d] == TRANSLATION:
                        free = True
                    elif self.kind[d] == SLIDE:
                        slide += max(abs(float(self.lower[d])), abs(float(self.upper[d])))
            origin[i] = self.offsets[root]
            if free:
                hi[i], lo[i] = np.inf, 0.0
                continue
            total = sum(segs)
            hi[i] = total + slide
            lo[i] = 0.0 if slide > 0 else max(0.0, 2.0 * max(segs) - total)
        return _ro(origin), _ro(lo), _ro(hi)

    def holding(self, held: ArrayLike) -> DofModel:
        """This model with the DoFs ``held`` ((D,) bool) inactive: solvers keep their start values (a free
        joint's translation, which :attr:`active` otherwise always includes).  The derived caches start empty."""
        h = np.asarray(held)
        if h.dtype != np.bool_ or h.shape != (self.n_dofs,):
            raise InvalidInputError(f"held must be a bool array of shape ({self.n_dofs},), got {h.dtype} {h.shape}")
        return replace(self, active=_ro(self.active & ~h, bool), _plans={}, _bounds={})

    def memo(self, key: Any, make: Callable[[], Any]) -> Any:
        """A value derived from this model, computed by ``make()`` on first use and kept with the model (the
        constant arrays a compiled kernel takes, say).  ``key``: a tuple naming the owner first, e.g.
        ``("ik.dls", "kernel args")``.  Nothing is keyed by ``id()``: the cache lives and dies with the model."""
        hit = self._plans.get(key)
        if hit is None:
            hit = self._plans[key] = make()
        return hit

    def handle_bounds(self, bones: tuple[int, ...]
                      ) -> tuple[Array, Array, Array, Array, IntArray, NDArray[np.bool_]]:
        """The workspace bounds of a set of bones, gathered once per set (cached): what IK's per-call proof of
        "out of reach" reads.

        Returns ``(origin (H, 3), lo (H,), hi (H,), pair (H, H), roots (H,), chains (H, J))``: :attr:`reach` of
        each bone's tip (``lo * (1 - 1e-9)`` and ``hi * (1 + 1e-9)``, the round-off slack the proof allows),
        :meth:`tip_distance_bound` of every pair times ``1 + 1e-9`` (0 on the diagonal), the root of each bone's
        chain and its chain as a (H, J) float mask (1 for the bone and its ancestors).  Read-only arrays.
        """
        key = ("handle bounds", bones)
        hit = self._bounds.get(key)
        if hit is None:
            origin, lo, hi = self.reach
            b = np.asarray(bones, dtype=np.int64)
            pair = np.array([[self.tip_distance_bound(x, y) for y in bones] for x in bones], dtype=float)
            hit = (_ro(origin[b]), _ro(lo[b] * (1 - 1e-9)), _ro(hi[b] * (1 + 1e-9)), _ro(pair * (1 + 1e-9)),
                   _ro(self.roots_of[b]), _ro(self.ancestors[b]))
            self._remember(key, hit)
        return hit

    def tip_distance_bound(self, a: int, b: int) -> float:
        """An upper bound on the distance between the tips of bones ``a`` and ``b`` over every pose.

        Both tips hang from their lowest common ancestor ``c``: on each side the first fixed vector in ``c``'s
        bone frame is ``c``'s extent (when the bone is ``c``) or the offset of ``c``'s child on the way, and
        these two are rigidly placed, so the bound is their distance plus the lengths of the segments further
        down (joint offsets, the bone's extent, the largest extension of pistons on the way).  ``inf`` when a
        free joint's translation lies below ``c`` on either side, or when the bones share no root.  Translations
        are held at zero.
        """
        if a == b:
            return 0.0
        key = ("tip distance bound", min(a, b), max(a, b))
        hit = self._bounds.get(key)
        if hit is None:
            hit = self._tip_distance_bound(a, b)
            self._remember(key, hit)
        return float(hit)

    def _remember(self, key: Any, value: Any) -> None:
        if len(self._bounds) >= _BOUNDS_CAP:  # many handle sets over a long session: start again, never unbounded
            self._bounds.clear()
        self._bounds[key] = value

    def _tip_distance_bound(self, a: int, b: int) -> float:
        up_a = self._path(a)
        up_b = self._path(b)
        common = set(up_a) & set(up_b)
        if not common:
            return float("inf")
        firsts = []
        total = 0.0
        for bone, path in ((a, up_a), (b, up_b)):
            below = []  # joints under the common ancestor, from its child down to the bone
            for j in path:
                if j in common:
                    break
                below.append(j)
            below.reverse()
            if not below:  # the bone is the common ancestor: its tip is fixed in its frame
                firsts.append(np.asarray(self.extents[bone], dtype=float))
                continue
            firsts.append(np.asarray(self.offsets[below[0]], dtype=float))
            total += float(np.linalg.norm(self.extents[bone]))
            total += sum(float(np.linalg.norm(self.offsets[j])) for j in below[1:])
            for j in below:
                for d in range(int(self.joint_start[j]), int(self.joint_start[j + 1])):
                    if self.kind[d] == TRANSLATION:
                        return float("inf")
                    if self.kind[d] == SLIDE:
                        total += max(abs(float(self.lower[d])), abs(float(self.upper[d])))
        return total + float(np.linalg.norm(firsts[0] - firsts[1]))

    def _path(self, i: int) -> list[int]:
        """Joint indices from ``i`` up to its root (``i`` first)."""
        out = []
        while i >= 0:
            out.append(i)
            i = int(self.parents[i])
        return out
