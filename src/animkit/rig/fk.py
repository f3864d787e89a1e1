"""Forward kinematics: poses (..., J, 3) to bone-to-local transforms (..., J, 4, 4), batched, no per-frame loop.

Bone-to-parent of joint ``j`` (see :mod:`animkit.rig.skeleton`)::

    parent_from_bone = T(offset_j + translation_j) @ R_rest_j @ A_j @ R_joint(pose_j) @ A_j^T

with ``R_joint`` the Euler product in the joint's order (ball / free; ``"ZYX"`` = Rz Ry Rx, x applied first), the
rotation about ``joint_axis`` by ``pose[..., j, 0]`` (hinge), identity (fixed), or for a piston identity with an
extra translation ``pose[..., j, 0] * R_rest A joint_axis``.  ``local_from_bone`` is the product down the chain
(roots: their own ``parent_from_bone``).  The lecture rig gets ``T(parent extent) Rz Ry Rx`` about the bone's axes
and roots ``T(base + base_offset)``, with ``base_offset`` passed as the root's ``translations``.

FK walks the skeleton's degree-of-freedom view (:attr:`Skeleton.dofs`, :mod:`animkit.rig.dofs`): with
``dofs=True`` it also returns every DoF's axis and pivot as they stand when the DoF acts, which is what the IK
gradient and Jacobian need (:func:`point_jacobian`).

A pose may also be given as quaternions (..., J, 4) (x, y, z, w): then every joint rotates by its quaternion
(in the joint's axes frame), joint kinds and limits are not applied, and pistons do not slide.

Kernels: :mod:`animkit.rig._fk_numpy` (the walk generated per skeleton as straight-line numpy code) and its
compiled twin :mod:`animkit.rig.kernels` (numba), chosen per call by :mod:`animkit.backend` (``backend=``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import backend as _backend
from .._shapes import as_float_array
from ..errors import InvalidInputError
from ..transforms.quaternion import matrix_from_quat
from ..transforms.rigid import invert_rigid
from . import _fk_numpy
from .dofs import ROTATION
from .skeleton import Skeleton

__all__ = [
    "FK_KERNEL",
    "BindPose",
    "FKResult",
    "bind_pose",
    "chain_transforms",
    "forward_kinematics",
    "local_from_bone_last",
    "parent_from_bone_transforms",
    "point_jacobian",
]

Array = NDArray[np.floating[Any]]

#: The compiled FK family (:mod:`animkit.rig.kernels`); a unit of work is one joint transform (pose x joint).
#: Measured by ``python benchmarks/run.py backend`` (20000 frames of the 31-joint CMU skeleton, float64, with
#: translations) on the shared 2-core machine at load ~4.5: numpy 5.1e-7 s and numba 2.6e-7 s per unit, 6.0 s to
#: compile cold, 0.17 s to load from numba's disk cache beyond numba's runtime start (``backend.RUNTIME_SECONDS``,
#: paid once per process).  Once ready, the compiled kernel wins at every size (one pose: ~20 us against ~100 us).
FK_KERNEL = _backend.Kernel(
    name="rig.fk", module="animkit.rig.kernels", numpy_seconds=5.1e-7, numba_seconds=2.6e-7, compile_seconds=6.0,
    load_seconds=0.17, min_work=0.0)

_NUMBA_CHUNK = 4096  # poses per chunk when numpy computes the trigonometry for the compiled loop
_DUMMY: dict[Any, np.ndarray] = {np.float64: np.zeros((1, 1, 3)), np.float32: np.zeros((1, 1, 3), dtype=np.float32)}
_kernels: Any = None  # animkit.rig.kernels once imported (it imports numba)
_NUMBA_SMALL = 64  # up to this many poses the compiled kernel computes its own trigonometry (one dispatch)


# --------------------------------------------------------------------------------------------- results
class FKResult:
    """Output of :func:`forward_kinematics` (read-only attributes).

    Attributes
    ----------
    skeleton : Skeleton
    local_from_bone : ndarray (..., J, 4, 4)
        Bone (pose space) to local (model) space: the lecture's ``P_j``.
    world_from_local : ndarray (4, 4) or (..., 4, 4) or None
        Object transform, when given.
    pose, translations : ndarray
        The inputs (as arrays), kept for the lazily computed fields.
    dof_axes, dof_pivots : ndarray (..., D, 3) or None
        With ``dofs=True``: every DoF's unit axis and pivot (a point on the axis) in local space, as they stand
        when the DoF acts (:mod:`animkit.rig.dofs`); DoF order of ``skeleton.dofs``.

    Lazily computed: ``parent_from_bone`` (..., J, 4, 4), ``tips`` (..., J, 3) (bone tips in local space),
    ``positions`` (..., J, 3) (joint origins), ``world_from_bone``, ``pose_from_bind`` (``P_j B_j^-1``, the
    skinning matrices) and ``bind`` (:class:`BindPose`).
    """

    skeleton: Skeleton
    local_from_bone: Array
    pose: Array
    translations: Array | None
    world_from_local: Array | None
    dof_axes: Array | None
    dof_pivots: Array | None

    def __init__(self, skeleton: Skeleton, local_from_bone: Array, pose: Array, translations: Array | None = None,
                 world_from_local: Array | None = None, dof_axes: Array | None = None,
                 dof_pivots: Array | None = None) -> None:
        # a plain __dict__ update: a frozen dataclass' __init__ cost more than the whole compiled FK of one pose
        self.__dict__.update(skeleton=skeleton, local_from_bone=local_from_bone, pose=pose,
                             translations=translations, world_from_local=world_from_local, dof_axes=dof_axes,
                             dof_pivots=dof_pivots)

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError(f"FKResult is read-only (cannot set {name!r})")

    def __repr__(self) -> str:
        return f"FKResult(local_from_bone {self.local_from_bone.shape}, {self.skeleton!r})"

    @cached_property
    def parent_from_bone(self) -> Array:
        """Bone-to-parent transforms (..., J, 4, 4) (roots: bone to local)."""
        return parent_from_bone_transforms(self.skeleton, self.pose, self.translations)

    @cached_property
    def positions(self) -> Array:
        """Joint origins (bone bases) in local space (..., J, 3)."""
        return self.local_from_bone[..., :3, 3]

    @cached_property
    def tips(self) -> Array:
        """Bone tips ``local_from_bone @ (extent, 1)`` in local space (..., J, 3)."""
        m = self.local_from_bone
        ext = self.skeleton.extents.astype(m.dtype)
        result: Array = np.einsum("...ij,...j->...i", m[..., :3, :3], ext) + m[..., :3, 3]
        return result

    @cached_property
    def world_from_bone(self) -> Array:
        """``world_from_local @ local_from_bone`` (..., J, 4, 4) (``local_from_bone`` when no object transform)."""
        if self.world_from_local is None:
            return self.local_from_bone
        w = np.asarray(self.world_from_local, dtype=self.local_from_bone.dtype)
        return w[..., None, :, :] @ self.local_from_bone

    @cached_property
    def bind(self) -> BindPose:
        """The skeleton's bind pose."""
        return bind_pose(self.skeleton)

    @cached_property
    def pose_from_bind(self) -> Array:
        """Skinning matrices ``local_from_bone @ bind_from_local`` (..., J, 4, 4) (the lecture's P_j B_j^-1).

        They map a bind-pose point in local space to its posed position in local space.
        """
        b = self.bind.bind_from_local.astype(self.local_from_bone.dtype)
        return self.local_from_bone @ b


@dataclass(frozen=True, eq=False)
class BindPose:
    """Bind-pose transforms of a skeleton (J, 4, 4): ``local_from_bind`` (the lecture's ``B_j``) and its inverse.

    For rigs without rest rotations (lecture, BVH) ``B_j`` is a pure translation T(u0) T(u1) ... .
    """

    local_from_bind: Array
    bind_from_local: Array

    @property
    def positions(self) -> Array:
        """Joint origins in bind pose (J, 3)."""
        return self.local_from_bind[..., :3, 3]


def bind_pose(skeleton: Skeleton) -> BindPose:
    """Bind pose of ``skeleton``: the rest pose (all joint values zero, no translations).

    Lecture and BVH rigs (identity ``rest_rotations``) give pure translations, the lecture's T(u0) T(u1) ...;
    glTF-built skeletons include their rest rotations.
    """
    # the zero pose, built without the A I A^T round-off: the chain of T(offset) R_rest
    J = skeleton.n_bones
    local = np.zeros((J, 4, 4))
    local[:, :3, :3] = matrix_from_quat(np.asarray(skeleton.rest_rotations)) if J else np.zeros((0, 3, 3))
    local[:, :3, 3] = skeleton.offsets
    local[:, 3, 3] = 1.0
    m = chain_transforms(skeleton.parents, local)
    return BindPose(m, invert_rigid(m))


# --------------------------------------------------------------------------------------------- chaining
def chain_transforms(parents: ArrayLike, parent_from_bone: ArrayLike) -> Array:
    """Compose bone-to-parent transforms down the hierarchy: ``local_from_bone`` (..., J, 4, 4).

    Parameters
    ----------
    parents : array_like of int (J,)
        ``parents[j] < j`` or -1 (roots).  Checked.
    parent_from_bone : array_like (..., J, 4, 4)
        Any affine transforms (glTF TRS with scale works too).  float32 stays float32.

    Notes
    -----
    Processes joints level by level (all joints of one depth in one batched matmul), so the Python loop runs
    over the depth of the tree, not over frames.
    """
    par = np.asarray(parents, dtype=np.int64).reshape(-1)
    m = np.asarray(parent_from_bone)
    if m.dtype.kind != "f":
        m = m.astype(float)
    J = par.shape[0]
    if m.shape[-3:] != (J, 4, 4):
        raise InvalidInputError(f"parent_from_bone must have shape (..., {J}, 4, 4), got {m.shape}")
    bad = np.flatnonzero((par < -1) | (par >= np.arange(J)))
    if bad.size:
        j = int(bad[0])
        raise InvalidInputError(f"parents[{j}]={int(par[j])}: a parent must come before its child (-1 <= p < {j})")
    return _fk_numpy.chain(par, m)


# --------------------------------------------------------------------------------------------- entry point
def _prepare(skeleton: Skeleton, pose: ArrayLike, translations: ArrayLike | None,
             ) -> tuple[np.ndarray, np.ndarray | None, tuple[int, ...], Any, np.ndarray, np.ndarray | None]:
    """Validate ``pose`` / ``translations``; returns them as arrays, the batch shape, the dtype and flat views."""
    if not isinstance(skeleton, Skeleton):
        raise InvalidInputError(f"skeleton must be an animkit.rig.Skeleton, got {type(skeleton).__name__}")
    J = skeleton.n_bones
    p = np.asarray(pose)
    dtype: Any = np.float32 if p.dtype == np.float32 else np.float64
    # sum() is NaN/inf when any entry is (one pass, no temporary); the exact check only runs then
    if p.dtype != dtype or not math.isfinite(p.sum()):
        p = as_float_array("pose", p, dtype=dtype)  # converts, or raises naming the bad entry
    if p.ndim < 2 or p.shape[-2] != J or p.shape[-1] not in (3, 4):
        raise InvalidInputError(f"pose must have shape (..., {J}, 3) or (..., {J}, 4), got {p.shape}")
    batch = p.shape[:-2]
    t = None
    if translations is not None:
        t = np.asarray(translations)
        if t.dtype != dtype or not math.isfinite(t.sum()):
            t = as_float_array("translations", t, dtype=dtype)
        if t.ndim < 2 or t.shape[-2:] != (J, 3):
            raise InvalidInputError(f"translations must have shape (..., {J}, 3), got {t.shape}")
        if t.shape[:-2] != batch:
            try:
                batch = np.broadcast_shapes(batch, t.shape[:-2])
            except ValueError as err:
                raise InvalidInputError(
                    f"pose batch shape {p.shape[:-2]} and translations batch shape {t.shape[:-2]} do not broadcast"
                ) from err
    n = math.prod(batch)
    pf = (p if p.shape[:-2] == batch else np.broadcast_to(p, (*batch, *p.shape[-2:]))).reshape(n, J, p.shape[-1])
    tf = None
    if t is not None:
        tf = (t if t.shape[:-2] == batch else np.broadcast_to(t, (*batch, J, 3))).reshape(n, J, 3)
    return p, t, batch, dtype, pf, tf


def forward_kinematics(
    skeleton: Skeleton,
    pose: ArrayLike,
    translations: ArrayLike | None = None,
    *,
    world_from_local: ArrayLike | None = None,
    dofs: bool = False,
    backend: str | None = None,
) -> FKResult:
    """Bone-to-local transforms of every joint for poses with any leading batch shape.

    Parameters
    ----------
    skeleton : Skeleton
    pose : array_like (..., J, 3) or (..., J, 4)
        Joint values in radians (pistons: length): ball / free: Euler ``(x, y, z)`` in the joint's order about its
        axes; hinge / piston: ``[value, *, *]`` (only component 0 is read); fixed: ignored.  Or quaternions
        (x, y, z, w) per joint (trailing 4).  float32 input computes in float32; anything else in float64.
    translations : array_like (..., J, 3), optional
        Added to each joint's offset (BVH position channels, the lecture's animatable ``base_offset`` on roots;
        a free joint's translation DoFs).  Broadcasts against the pose's batch shape.
    world_from_local : array_like (4, 4) or (..., 4, 4), optional
        Object transform kept in the result (``world_from_bone``).
    dofs : bool
        Also return every DoF's axis and pivot (``FKResult.dof_axes`` / ``dof_pivots``, (..., D, 3), local
        space), computed in the same pass.  Not for quaternion poses.
    backend : {"auto", "numpy", "numba"} or None
        Kernel choice (:mod:`animkit.backend`; None reads ``ANIMKIT_BACKEND``, default ``"auto"``: numba only
        once it pays for its import and compilation).  Quaternion poses always run numpy.

    Returns
    -------
    FKResult
        ``local_from_bone`` (..., J, 4, 4) and lazily ``parent_from_bone``, ``tips``, ``pose_from_bind``, ...

    Raises
    ------
    InvalidInputError
        Wrong shapes, non-finite values or an unknown backend.
    """
    p, t, batch, dtype, pf, tf = _prepare(skeleton, pose, translations)
    J = skeleton.n_bones
    wfl = None
    if world_from_local is not None:
        wfl = as_float_array("world_from_local", world_from_local, trailing=(4, 4), dtype=dtype)
    model = skeleton.dofs
    n = pf.shape[0]
    ax = pv = None
    if pf.shape[-1] == 4:
        if dofs:
            raise InvalidInputError("dofs=True needs Euler poses (..., J, 3), not quaternions")
        _backend.requested(backend)  # validated even though quaternion poses always run numpy
        out = _fk_numpy.chain_in_place(_fk_numpy.model_levels(model), _quaternion_locals(skeleton, pf, tf, dtype))
    elif _backend.choose(FK_KERNEL, n * J, backend) == "numba" and J:
        out, ax, pv = _walk_compiled(model, pf, tf, dtype, dofs)
    elif dofs:
        out, ax, pv = _fk_numpy.walk(model, pf, tf, dtype, dofs=True)
    else:
        out = _fk_numpy.frames(model, pf, tf, dtype)
    D = model.n_dofs
    return FKResult(skeleton, out.reshape(*batch, J, 4, 4), p, t, wfl,
                    None if ax is None else ax.reshape(*batch, D, 3), None if pv is None else pv.reshape(*batch, D, 3))


def local_from_bone_last(skeleton: Skeleton, pose: ArrayLike, translations: ArrayLike | None = None, *,
                         backend: str | None = None) -> Array:
    """:attr:`FKResult.local_from_bone` of :func:`forward_kinematics` with the batch axes last: (J, 4, 4, ...).

    The same values (the same kernel and form), in the layout the numpy walk computes for more than a handful of
    poses, without its transposing copy: for callers whose own algebra runs on contiguous frame vectors
    (component-major, e.g. retargeting).  The result may be a non-contiguous view (rows padded).

    Parameters
    ----------
    skeleton : Skeleton
    pose : array_like (..., J, 3) or (..., J, 4)
        As :func:`forward_kinematics`.
    translations : array_like (..., J, 3), optional
    backend : {"auto", "numpy", "numba"} or None

    Returns
    -------
    ndarray, shape (J, 4, 4, ...)
    """
    _, _, batch, dtype, pf, tf = _prepare(skeleton, pose, translations)
    J = skeleton.n_bones
    model = skeleton.dofs
    n = pf.shape[0]
    if pf.shape[-1] == 4:
        _backend.requested(backend)
        locals_ = _quaternion_locals(skeleton, pf, tf, dtype)
        out = np.moveaxis(_fk_numpy.chain_in_place(_fk_numpy.model_levels(model), locals_), 0, -1)
    elif _backend.choose(FK_KERNEL, n * J, backend) == "numba" and J:
        out = np.moveaxis(_walk_compiled(model, pf, tf, dtype, False)[0], 0, -1)
    else:
        out = _fk_numpy.frames_last(model, pf, tf, dtype)
    return out.reshape(J, 4, 4, *batch)


def parent_from_bone_transforms(skeleton: Skeleton, pose: ArrayLike, translations: ArrayLike | None = None) -> Array:
    """Bone-to-parent transforms (..., J, 4, 4) of ``pose`` (see the module docstring for the formula)."""
    _, _, batch, dtype, pf, tf = _prepare(skeleton, pose, translations)
    J = skeleton.n_bones
    if pf.shape[-1] == 4:
        out = _quaternion_locals(skeleton, pf, tf, dtype)
    else:
        out = _fk_numpy.parent_from_bone(skeleton.dofs, pf, tf, dtype)
    return out.reshape(*batch, J, 4, 4)


def point_jacobian(fk: FKResult, bones: ArrayLike, points: ArrayLike | None = None) -> Array:
    """Jacobian (..., P, 3, D) of points fixed to ``bones`` with respect to the DoF vector of ``fk.skeleton.dofs``.

    Column ``d`` is the lecture's ``axis_d x (p - pivot_d)`` for a rotation and ``axis_d`` for a slide or a
    translation, and zero where DoF ``d`` does not move the bone.  So the gradient of ``sum 1/2 |p - h|^2`` is
    ``J^T (p - h)``: per DoF ``(axis x (p - r)) . (p - h)``.

    Parameters
    ----------
    fk : FKResult
        From ``forward_kinematics(..., dofs=True)``.
    bones : array_like of int (P,)
        The bone each point moves with.
    points : array_like (..., P, 3), optional
        Points in local space (default: the tips of ``bones``).
    """
    if fk.dof_axes is None or fk.dof_pivots is None:
        raise InvalidInputError("point_jacobian needs forward_kinematics(..., dofs=True)")
    model = fk.skeleton.dofs
    b = np.asarray(bones, dtype=np.int64).reshape(-1)
    p = fk.tips[..., b, :] if points is None else as_float_array("points", points, trailing=(b.shape[0], 3))
    ax = fk.dof_axes
    diff = p[..., :, None, :] - fk.dof_pivots[..., None, :, :]            # (..., P, D, 3)
    axb = np.broadcast_to(ax[..., None, :, :], diff.shape)
    col = np.where((model.kind == ROTATION)[:, None], np.cross(axb, diff), axb)
    col = col * model.affects[b][..., None]
    return np.swapaxes(col, -1, -2)


# --------------------------------------------------------------------------------------------- kernels
def _quaternion_locals(skeleton: Skeleton, qf: np.ndarray, tf: np.ndarray | None, dtype: Any) -> np.ndarray:
    J = skeleton.n_bones
    axes = np.asarray(skeleton.axes)
    rest = matrix_from_quat(np.asarray(skeleton.rest_rotations)) if J else np.zeros((0, 3, 3))
    return _fk_numpy.quaternion_locals(rest @ axes, axes, np.asarray(skeleton.offsets), qf, tf, dtype)


def _walk_compiled(model: Any, pf: np.ndarray, tf: np.ndarray | None, dtype: Any,
                   dofs: bool) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
    """The compiled twin of :func:`animkit.rig._fk_numpy.walk` (same arguments and results)."""
    global _kernels
    if _kernels is None:
        from . import kernels as _k

        _kernels = _k
    kernels = _kernels
    n, J, _ = pf.shape
    D = model.n_dofs
    ip, fp, dp, js = kernels.params(model, dtype)
    p = pf if pf.flags.c_contiguous else np.ascontiguousarray(pf)
    has_t = tf is not None
    dummy = _DUMMY[dtype]  # stands for absent translations / DoF outputs (never read or written)
    t = np.ascontiguousarray(tf) if tf is not None else dummy
    out = np.empty((n, J, 4, 4), dtype=dtype)
    ax = np.empty((n, max(D, 1), 3), dtype=dtype) if dofs else dummy
    pv = np.empty_like(ax) if dofs else dummy
    if n <= _NUMBA_SMALL:  # one dispatch, trig in the compiled code: the single-pose call stays cheap
        kernels.fk_batch_trig(p, t, has_t, ip, fp, dp, js, out, ax, pv, dofs)
    else:
        # trig by numpy (SIMD: float32 ~20x faster than libm calls from the loop) on cache-sized chunks
        m = _NUMBA_CHUNK
        cs = np.empty((min(n, m), J, 3), dtype=dtype)
        sn = np.empty_like(cs)
        for a in range(0, n, m):
            b = min(n, a + m)
            c_v, s_v = cs[: b - a], sn[: b - a]
            np.cos(p[a:b], out=c_v)
            np.sin(p[a:b], out=s_v)
            kernels.fk_batch(c_v, s_v, p[a:b], t[a:b] if has_t else t, has_t, ip, fp, dp, js, out[a:b],
                             ax[a:b] if dofs else ax, pv[a:b] if dofs else pv, dofs)
    if not dofs:
        return out, None, None
    return out, ax[:, :D], pv[:, :D]
