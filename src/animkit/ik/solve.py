"""``animkit.ik.solve``: one entry point for every IK solver, batched over independent problems.

The result carries the solved pose, the loss, the number of steps, ``converged`` and a :class:`IKStatus`.  A batch
(leading dimensions of the start pose and/or of the handle targets) is solved in one call: the compiled DLS kernel
loops over problems in machine code, the numpy solvers advance all problems together with batched Jacobians
(``einsum``) and batched small linear solves.
"""

from __future__ import annotations

import enum
import importlib
import inspect
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._shapes import as_float_array
from ..errors import InvalidInputError
from ._model import ROOT_TRANS, TRANS, Handles, IKModel, make_handles
from .objective import fk_dofs

__all__ = ["METHODS", "IKResult", "IKStatus", "solve"]

Array = NDArray[Any]
METHODS = ("dls", "gradient", "ccd", "fabrik")


class IKStatus(enum.IntEnum):
    """Why a solve stopped.

    CONVERGED
        Every enabled handle is within ``tol`` of its target (and orientation handles within ``rot_tol``).
    MAX_STEPS
        The step budget ran out first (``converged`` False; the best pose found is returned).
    UNREACHABLE
        The solver is stationary at a pose that does not meet the tolerance, after the random restarts (or the
        target is provably out of reach): the result is the closest pose found (a local optimum of the loss).
    """

    CONVERGED = 0
    MAX_STEPS = 1
    UNREACHABLE = 2


@dataclass(frozen=True, eq=False)
class IKResult:
    """Result of :func:`solve`; every array has the problem's batch shape in front.

    Attributes
    ----------
    pose : (..., J, 3)
        Solved joint values (radians; pistons length), inside the limits, rotation angles without limits wrapped
        to [-pi, pi).
    translations : (..., J, 3) or None
        Free-root translations (when the rig has a free joint or translations were passed), else None.
    loss : (...)
        Final loss (``sum w/2 |p - h|^2`` + orientation terms).
    steps : (...) int
        Iterations taken (summed over restarts).
    status_code : (...) int
        :class:`IKStatus` values.
    tips : (..., J, 3)
        Bone tips of the solved pose in rig-local space.
    error : (...)
        Largest distance between an enabled handle's tip and its target.
    history : (..., n_steps + 1) or None
        Best loss so far after each step (``record_history=True``), padded with the final value.
    """

    pose: Array
    translations: Array | None
    loss: Array
    steps: NDArray[np.int64]
    status_code: NDArray[np.int64]
    tips: Array
    error: Array
    method: str
    history: Array | None = None
    extras: dict[str, Any] = field(default_factory=dict)

    @property
    def converged(self) -> Any:
        """True where the status is CONVERGED (bool, or a bool array for batches)."""
        c = self.status_code == IKStatus.CONVERGED
        return bool(c) if c.ndim == 0 else c

    @property
    def status(self) -> Any:
        """:class:`IKStatus` (or an object array of them for batches)."""
        if self.status_code.ndim == 0:
            return IKStatus(int(self.status_code))
        out = np.empty(self.status_code.shape, dtype=object)
        for idx in np.ndindex(self.status_code.shape):
            out[idx] = IKStatus(int(self.status_code[idx]))
        return out

    def __repr__(self) -> str:
        if self.status_code.ndim == 0:
            return (f"IKResult(method={self.method!r}, status={self.status.name}, loss={float(self.loss):.3g}, "
                    f"steps={int(self.steps)}, error={float(self.error):.3g})")
        n = self.status_code.size
        ok = int(np.count_nonzero(self.status_code == 0))
        return f"IKResult(method={self.method!r}, batch={self.status_code.shape}, converged {ok}/{n})"


@dataclass(frozen=True, eq=False)
class Problem:
    """A validated, flattened batch of B problems handed to the solvers."""

    model: IKModel
    handles: Handles          # targets (B, H, 3), rot_targets (B, H, 3, 3)
    q0: Array                 # (B, D), clamped
    batch: tuple[int, ...]
    tol: float
    rot_tol: float
    provably_out: NDArray[np.bool_]  # (B,)

    @property
    def n(self) -> int:
        return int(self.q0.shape[0])


_REACH: dict[int, tuple[IKModel, Array, Array]] = {}


def _reach(model: IKModel, h: Handles) -> tuple[Array, Array]:
    """Per handle: the fixed origin of its chain (rest root origin, (H, 3)) and an upper bound on the distance
    from it to the handle's tip over every pose (inf when a translation DoF is on the chain)."""
    hit = _REACH.get(id(model))
    if hit is None or hit[0] is not model:
        o, r = _reach_bones(model)
        if len(_REACH) > 64:
            _REACH.clear()
        _REACH[id(model)] = hit = (model, o, r)
    return hit[1][h.bones], hit[2][h.bones]


def _reach_bones(model: IKModel) -> tuple[Array, Array]:
    origins = np.zeros((model.n_bones, 3))
    reach = np.zeros(model.n_bones)
    for a in range(model.n_bones):
        i = a
        chain = []
        j = int(i)
        while j >= 0:
            chain.append(j)
            j = int(model.parents[j])
        root = chain[-1]
        r = float(np.linalg.norm(model.extents[i]))
        for j in chain:
            if j != root:
                r += float(np.linalg.norm(model.pre_t[j]))
            for d in range(int(model.joint_start[j]), int(model.joint_start[j + 1])):
                if model.dof_type[d] == ROOT_TRANS:  # solved or held per pose: no fixed bound
                    r = np.inf
                elif not model.dof_active[d]:
                    continue
                elif model.dof_type[d] == TRANS:
                    r += max(abs(model.lower[d]), abs(model.upper[d]))
        origins[a] = model.pre_t[root]
        reach[a] = r
    return origins, reach


def prepare(skeleton: Any, handles: Any, pose: ArrayLike | None, translations: ArrayLike | None,
            tol: float | None, rot_tol: float | None) -> Problem:
    """Validate the inputs of :func:`solve` and flatten the batch."""
    model = IKModel.from_skeleton(skeleton, with_translations=translations is not None)
    h = make_handles(model, handles)
    n = model.n_bones
    p = np.zeros((n, 3)) if pose is None else as_float_array("pose", pose, trailing=(n, 3), min_ndim=2)
    t = None if translations is None else as_float_array("translations", translations, trailing=(n, 3),
                                                         min_ndim=2)
    q = model.q_from_pose(p, t)
    try:
        batch = np.broadcast_shapes(q.shape[:-1], h.targets.shape[:-2])
    except ValueError as err:
        raise InvalidInputError(f"pose batch shape {p.shape[:-2]} and handle target batch shape "
                                f"{h.targets.shape[:-2]} do not broadcast") from err
    b = int(np.prod(batch)) if batch else 1
    lo, hi = model.clip_bounds
    q0 = np.clip(np.broadcast_to(q, (*batch, model.n_dofs)).reshape(b, model.n_dofs), lo, hi)
    if h.targets.shape[:-2] == batch:
        tg = np.ascontiguousarray(h.targets.reshape(b, h.n, 3))
        rt = np.ascontiguousarray(h.rot_targets.reshape(b, h.n, 3, 3))
    else:
        tg = np.ascontiguousarray(np.broadcast_to(h.targets, (*batch, h.n, 3)).reshape(b, h.n, 3))
        rt = np.ascontiguousarray(np.broadcast_to(h.rot_targets, (*batch, h.n, 3, 3)).reshape(b, h.n, 3, 3))
    hb = Handles(bones=h.bones, targets=tg, sw=h.sw, has_rot=h.has_rot, rot_targets=rt, sw_rot=h.sw_rot)
    tol_v = 1e-6 * model.size if tol is None else float(tol)
    rot_v = 1e-6 if rot_tol is None else float(rot_tol)
    if not np.isfinite(tol_v) or tol_v <= 0 or not np.isfinite(rot_v) or rot_v <= 0:
        raise InvalidInputError(f"tol and rot_tol must be finite and > 0, got {tol!r}, {rot_tol!r}")
    origins, reach = _reach(model, h)
    dist = np.linalg.norm(tg - origins, axis=-1)                       # (B, H)
    out = ((dist > reach * (1 + 1e-9) + tol_v) & (h.sw > 0)).any(-1)
    return Problem(model, hb, q0, tuple(batch), tol_v, rot_v, out)


def wrap_angles(model: IKModel, q: Array) -> Array:
    """Wrap rotation DoFs whose limits span the full circle into [-pi, pi) (the pose is unchanged)."""
    full = model.wrap_mask
    if full.any():
        q = q.copy()
        q[..., full] = (q[..., full] + np.pi) % (2 * np.pi) - np.pi
    return q


def _take_steps(options: dict[str, Any], default: int) -> int:
    s = options.pop("steps", None)
    m = options.pop("max_steps", None)
    if s is not None and m is not None and s != m:
        raise InvalidInputError("give either steps or max_steps, not both")
    v = default if s is None and m is None else int(s if s is not None else m)
    if v < 0:
        raise InvalidInputError(f"steps must be >= 0, got {v}")
    return v


def solve(
    skeleton: Any,
    handles: Any,
    pose: ArrayLike | None = None,
    method: str = "dls",
    *,
    translations: ArrayLike | None = None,
    tol: float | None = None,
    rot_tol: float | None = None,
    record_history: bool = False,
    active: ArrayLike | None = None,
    **options: Any,
) -> IKResult:
    """Solve inverse kinematics: move the handles' bone tips onto their targets.

    Parameters
    ----------
    skeleton : animkit.rig.Skeleton
        The rig (joint kinds, axes and limits are respected).
    handles : mapping
        ``{bone: target}`` with ``bone`` a name or an index and ``target`` (..., 3) in rig-local space, or
        ``{bone: {"target": (..., 3), "weight": 1.0, "orientation": (..., 3, 3) or quaternion (..., 4),
        "orientation_weight": 1.0, "enabled": True}}``; or a list of ``(bone, target[, weight])``.  A handle
        pulls the TIP of its bone.  Weight 0 (or ``enabled=False``) disables a handle.
    pose : array_like (..., J, 3), optional
        Start pose in radians (default: bind pose).  Clamped into the limits first.  Its leading dimensions and
        those of the targets broadcast to the batch of independent problems solved in this one call.
    method : {"dls", "gradient", "ccd", "fabrik"}
        ``"dls"`` (default): Levenberg-Marquardt on the analytic Jacobian with adaptive damping, projected limits
        and TRAC-IK-style random restarts.  ``"gradient"``: the lecture's gradient descent (``tau``,
        ``threshold``, ``steps``; ``backtracking=True`` halves tau until the loss falls).  ``"ccd"``: cyclic
        coordinate descent.  ``"fabrik"``: FABRIK on positions with angle recovery.
    translations : array_like (..., J, 3), optional
        Joint translations (free roots: solved for; other joints: held).
    tol : float, optional
        Position tolerance (rig units); default ``1e-6 * rig size``.
    rot_tol : float, optional
        Orientation tolerance (Frobenius norm of ``R - R_target``), default 1e-6.
    record_history : bool
        Keep the best-so-far loss after every step in ``result.history``.
    active : array_like of bool, (J,) or (J, 3), optional
        Which bones (or which of each bone's three pose values) the solver may move, as ikpy's
        ``active_links_mask``; the others hold their start values (``pose``).  Combined with the skeleton's own
        ``dof_mask``.  Default: every DoF.
    **options
        Solver options: ``steps`` (or ``max_steps``), ``restarts``, ``seed``, ``parallel`` (dls),
        ``tau``, ``threshold``, ``backtracking`` (gradient), ``backend`` ("auto", "numba", "numpy").

    Returns
    -------
    IKResult
        ``pose``, ``loss``, ``steps``, ``converged``, ``status`` (:class:`IKStatus`), ``tips``, ``error``.

    Raises
    ------
    InvalidInputError
        Unknown bone or method, NaN/Inf or absurd (> 1e150) targets, bad shapes, ``lower > upper`` limits.
    """
    m = str(method).lower()
    if m not in METHODS:
        raise InvalidInputError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    if active is not None:
        skeleton = _restricted(skeleton, active)
    prob = prepare(skeleton, handles, pose, translations, tol, rot_tol)
    opts = dict(options)
    steps = _take_steps(opts, {"dls": 500, "gradient": 1000, "ccd": 500, "fabrik": 300}[m])
    run = importlib.import_module(f"animkit.ik.solvers.{m}").run
    allowed = set(inspect.signature(run).parameters) - {"prob", "steps", "record_history"}
    unknown = set(opts) - allowed
    if unknown:
        raise InvalidInputError(f"unknown option(s) {sorted(unknown)} for method {m!r}; it takes steps, tol, "
                                f"rot_tol, record_history and {', '.join(sorted(allowed))}")
    q, f, n_steps, status, hist = run(prob, steps=steps, record_history=record_history, **opts)
    return finish(prob, q, f, n_steps, status, hist, m, translations is not None)


def _restricted(skeleton: Any, active: ArrayLike) -> Any:
    """``skeleton`` with its ``dof_mask`` limited to ``active`` ((J,) per bone or (J, 3) per DoF, bool)."""
    from dataclasses import replace

    n = int(skeleton.n_bones)
    a = np.asarray(active)
    if a.dtype != np.bool_ or a.shape not in ((n,), (n, 3)):
        raise InvalidInputError(f"active must be a bool array of shape ({n},) or ({n}, 3), got {a.dtype} {a.shape}")
    mask = np.asarray(skeleton.dof_mask, dtype=bool) & (a[:, None] if a.ndim == 1 else a)
    mask.flags.writeable = False
    return replace(skeleton, dof_mask=mask)


_ZERO_POSE = np.zeros((1, 3))


def tips_of(model: IKModel, q: Array) -> Array:
    """Bone tips (B, J, 3) of DoF vectors (B, D) (compiled when numba is available)."""
    from .solvers.dls import _numba

    k = _numba()
    if k is None or q.ndim != 2:
        return fk_dofs(model, q)[4]
    out = np.empty((q.shape[0], model.n_bones, 3))
    k.fk_tips_batch(np.ascontiguousarray(q), model.parents, model.pre_R, model.pre_t, model.extents,
                    model.dof_type, model.dof_axis, model.joint_start, out)
    return out


def finish(prob: Problem, q: Array, f: Array, steps: Array, status: Array, hist: Array | None, method: str,
           had_translations: bool, wrap: bool = True) -> IKResult:
    """Wrap angles (unless ``wrap`` is False), scatter the DoFs into pose arrays, compute tips and errors, and
    build the result."""
    model = prob.model
    if wrap:
        q = wrap_angles(model, q)
    tips = tips_of(model, q)
    h = prob.handles
    err = np.linalg.norm(tips[:, h.bones, :] - h.targets, axis=-1)
    err = np.where(h.sw > 0, err, 0.0).max(-1) if h.n else np.zeros(prob.n)
    pose_out, tr_out = model.pose_from_q(q, _ZERO_POSE)
    bs = prob.batch
    has_tr = had_translations or not model.pose_only
    if not (np.isfinite(q).all() and np.isfinite(f).all()):  # pragma: no cover - guarded by construction
        raise FloatingPointError("IK produced a non-finite result; please report this rig and target")
    return IKResult(
        pose=pose_out.reshape(*bs, model.n_bones, 3),
        translations=tr_out.reshape(*bs, model.n_bones, 3) if has_tr else None,
        loss=np.asarray(f, dtype=float).reshape(bs),
        steps=np.asarray(steps, dtype=np.int64).reshape(bs),
        status_code=np.asarray(status, dtype=np.int64).reshape(bs),
        tips=tips.reshape(*bs, model.n_bones, 3),
        error=err.reshape(bs),
        method=method,
        history=None if hist is None else hist.reshape(*bs, hist.shape[-1]),
    )
