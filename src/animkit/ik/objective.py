"""The IK objective: loss, the lecture's analytic gradient and the Jacobian, batched over poses (pure numpy).

A handle ``(i, h)`` pulls the TIP ``p_i(q)`` of bone ``i`` towards the target ``h`` (rig-local space).  With
weights ``w`` the loss is ``f(q) = sum_(i,h) w/2 |p_i(q) - h|^2`` plus, for handles with an orientation target
``R_t``, ``w_rot/2 |R_i(q) - R_t|_F^2`` (the bone frame's three axes pulled onto the target's axes; zero exactly
when the orientations agree, and smooth everywhere).

The gradient follows the lecture: for every joint ``k`` on the chain from bone ``i`` up to the root, with origin
``r_k`` and the rotation axis as it stands when that rotation is applied (the x axis through the full frame, y with
x undone, z with x and y undone for the default ``"ZYX"`` order),
``df/dtheta_k = (p_i - h) . (axis_k x (p_i - r_k))``, per radian.  Pistons and free-root translations contribute
``(p_i - h) . axis``.  The axes and pivots come from the rig's forward kinematics (``dofs=True``) and the
Jacobian is :func:`animkit.rig.point_jacobian`: the gradient is one product over FK output.  Everything here is
vectorized over leading batch dimensions.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._shapes import as_float_array
from ..rig import FKResult, Skeleton, forward_kinematics, point_jacobian
from ..rig.dofs import ROTATION, DofModel
from ._model import Handles, make_handles, require_skeleton

__all__ = ["gradient_in_current_pose", "ik_loss", "jacobian", "loss"]

Array = NDArray[Any]


def _skew(u: Array) -> Array:
    x, y, z = u[..., 0], u[..., 1], u[..., 2]
    o = np.zeros_like(x)
    return np.stack([np.stack([o, -z, y], -1), np.stack([z, o, -x], -1), np.stack([-y, x, o], -1)], -2)


@dataclass(frozen=True, eq=False)
class Kinematics:
    """A skeleton as the solvers see it: its DoF view, the translations held per problem, the FK backend.

    ``translations`` (B, J, 3) or None: values of the translations that are not DoFs (the DoFs of a free joint
    come from ``q``).  :meth:`fk` runs the rig's forward kinematics on DoF vectors.
    """

    skeleton: Skeleton
    translations: Array | None = None
    backend: str | None = None
    held: NDArray[np.bool_] | None = None  # (D,) DoFs kept at their start values besides the skeleton's own

    @cached_property
    def dofs(self) -> DofModel:
        model = self.skeleton.dofs
        if self.held is None or not self.held.any():
            return model
        held = self.held
        out: DofModel = model.memo(("ik.kinematics", "held", held.tobytes()), lambda: model.holding(held))
        return out

    def fk(self, q: Array, rows: Any = None, *, dofs: bool = True) -> FKResult:
        """Forward kinematics (with DoF axes and pivots when ``dofs``) of DoF vectors ``q`` (B, D); ``rows``
        selects the problems' held translations (default: all, in order)."""
        t = self.translations
        if t is not None and rows is not None:
            t = t[rows]
        pose, trans = self.dofs.pose_from_q(q, None, t)
        keep_t = t is not None or self.dofs.reads_translations
        return forward_kinematics(self.skeleton, pose, trans if keep_t else None, dofs=dofs, backend=self.backend)


def residuals(kin: Kinematics, h: Handles, q: Array, rows: Any = None, *,
              jac: bool = True) -> tuple[Array, Array | None, Array]:
    """Weighted residual vectors (..., M) and their Jacobian (..., M, D); also the handle tips (..., H, 3).

    Rows: ``3 H`` position rows ``sqrt(w) (p_i - h)``, then, when any handle has an orientation target, ``9 H``
    rows ``sqrt(w_rot) (R_i - R_t)`` (zero rows for handles without one).  ``loss = |r|^2 / 2``.  The position
    Jacobian is the rig's :func:`animkit.rig.point_jacobian` (the lecture's ``axis x (p - r)``) times the weights.
    """
    fk = kin.fk(q, rows, dofs=jac)
    tips = fk.tips
    p = tips[..., h.bones, :]                                          # (..., H, 3)
    rp = h.sw[:, None] * (p - h.targets)
    batch = rp.shape[:-2]
    parts = [rp.reshape(*batch, 3 * h.n)]
    any_rot = bool(h.has_rot.any())
    ri = fk.local_from_bone[..., h.bones, :3, :3] if any_rot else None
    if ri is not None:
        parts.append((h.sw_rot[:, None, None] * (ri - h.rot_targets)).reshape(*batch, 9 * h.n))
    r = np.concatenate(parts, -1) if len(parts) > 1 else parts[0]
    if not jac:
        return r, None, p
    nd = kin.dofs.n_dofs
    jp = (point_jacobian(fk, h.bones) * h.sw[:, None, None]).reshape(*batch, 3 * h.n, nd)
    if ri is None:
        return r, jp, p
    # d R_i / d theta = skew(axis) R_i for rotations; translations leave orientations alone
    model = kin.dofs
    assert fk.dof_axes is not None
    dr = _skew(fk.dof_axes)[..., None, :, :, :] @ ri[..., :, None, :, :]      # (..., H, D, 3, 3)
    dr = dr * ((model.affects[h.bones] & (model.kind == ROTATION)) * h.sw_rot[:, None])[..., None, None]
    jo = np.moveaxis(dr, -3, -1).reshape(*batch, 9 * h.n, nd)
    return r, np.concatenate([jp, jo], -2), p


# -- public pieces --------------------------------------------------------------------------------------------
def _prepare(skeleton: Any, handles: Any, pose: ArrayLike | None,
             translations: ArrayLike | None) -> tuple[Kinematics, Handles, Array]:
    """Validate the public pieces' arguments; returns the kinematics, the handles and the DoF vectors (..., D)."""
    sk = require_skeleton(skeleton)
    h = make_handles(sk, handles)
    n = sk.n_bones
    p = np.zeros((n, 3)) if pose is None else as_float_array("pose", pose, trailing=(n, 3))
    t = None if translations is None else as_float_array("translations", translations, trailing=(n, 3))
    q = sk.dofs.q_from_pose(p, t)
    batch = np.broadcast_shapes(q.shape[:-1], h.targets.shape[:-2], () if t is None else t.shape[:-2])
    q = np.broadcast_to(q, (*batch, sk.dofs.n_dofs))
    tb = None if t is None else np.broadcast_to(t, (*batch, n, 3))
    return Kinematics(sk, tb), h, q


def loss(skeleton: Skeleton, handles: Any, pose: ArrayLike | None = None, translations: ArrayLike | None = None) -> Array:
    """The lecture's loss ``sum w/2 |p_i(q) - h|^2`` (plus orientation terms), shape = batch shape.

    Parameters
    ----------
    skeleton : animkit.rig.Skeleton
    handles : mapping
        Bone name or index -> target (..., 3), or -> ``{"target", "weight", "orientation", ...}``
        (see :func:`animkit.ik.solve`).
    pose : array_like (..., J, 3), optional
        Joint values in radians (Euler x, y, z about the joint's axes; ``[angle, 0, 0]`` for hinges,
        ``[distance, 0, 0]`` for pistons).  Default: the bind pose (zeros).
    translations : array_like (..., J, 3), optional
        Free-root translations.
    """
    kin, h, q = _prepare(skeleton, handles, pose, translations)
    r, _, _ = residuals(kin, h, q, jac=False)
    result: Array = 0.5 * np.einsum("...m,...m->...", r, r)
    return result


ik_loss = loss


def gradient_in_current_pose(skeleton: Skeleton, handles: Any, pose: ArrayLike | None = None,
                             translations: ArrayLike | None = None) -> Array:
    """The lecture's analytic gradient ``df/dpose`` (..., J, 3), per radian (per length unit for pistons).

    Entry ``[j, k]`` is the derivative with respect to ``pose[..., j, k]``: the sum over handles of
    ``w (p_i - h) . (axis x (p_i - r_j))`` for rotations (``axis . (p_i - h)`` for pistons), with the axis as the
    lecture defines it.  Entries that are not degrees of freedom (fixed joints, the unused slots of hinges and
    pistons) are 0; a disabled handle (weight 0) contributes 0.  Free-root translation derivatives are not part of
    the pose layout: use :func:`jacobian` for them.
    """
    kin, h, q = _prepare(skeleton, handles, pose, translations)
    r, jm, _ = residuals(kin, h, q)
    assert jm is not None
    g = np.einsum("...md,...m->...d", jm, r)
    grad, _ = kin.dofs.pose_from_q(g)
    return grad


def jacobian(skeleton: Skeleton, handles: Any, pose: ArrayLike | None = None,
             translations: ArrayLike | None = None) -> Array:
    """Jacobian of the handle tips with respect to the pose, shape (..., H, 3, J, 3), unweighted.

    ``J[..., a, c, j, k] = d p_(bone of handle a)[c] / d pose[j, k]``; rotation columns are
    ``axis x (p - r)``, piston columns the piston axis, zero for non-DoF slots and for joints off the handle's
    chain.  Handles keep their order (a mapping's insertion order).
    """
    kin, h, q = _prepare(skeleton, handles, pose, translations)
    jm = point_jacobian(kin.fk(q), h.bones)                           # (..., H, 3, D)
    batch = jm.shape[:-3]
    n = kin.skeleton.n_bones
    out = np.zeros((*batch, h.n, 3, 6 * n))
    out[..., kin.dofs.source] = jm
    return out[..., : 3 * n].reshape(*batch, h.n, 3, n, 3)


def dof_frames(kin: Kinematics, q: Array, rows: Any = None) -> tuple[Array, Array, Array, Array, Array]:
    """Bone rotations (B, J, 3, 3) and origins (B, J, 3), DoF axes and pivots (B, D, 3) and tips (B, J, 3) of DoF
    vectors ``q`` (B, D): the rig's FK with ``dofs=True``, unpacked for the coordinate-descent solvers."""
    fk = kin.fk(q, rows)
    assert fk.dof_axes is not None and fk.dof_pivots is not None
    m = fk.local_from_bone
    return m[..., :3, :3], m[..., :3, 3], fk.dof_axes, fk.dof_pivots, fk.tips
