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
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import backend as _backend
from .._shapes import as_float_array
from ..errors import InvalidInputError
from ..rig import Skeleton
from ..rig.dofs import DofModel
from ._model import Handles, _quick_float, make_handles, require_skeleton
from .objective import Kinematics

__all__ = ["METHODS", "IKResult", "IKStatus", "solve"]

Array = NDArray[Any]
METHODS = ("dls", "gradient", "ccd", "fabrik")


class IKStatus(enum.IntEnum):
    """Why a solve stopped (``print(status)`` shows the name).

    CONVERGED
        Every enabled handle is within ``tol`` of its target (and orientation handles within ``rot_tol``).
    MAX_STEPS
        The step budget ran out first (``converged`` False; the best pose found is returned).
    UNREACHABLE
        No pose can meet the tolerance, and this is proven by a bound on the rig's reach (below); the result is
        the closest pose the solver found.
    STALLED
        The solver stopped at a local optimum above tolerance after its random restarts, and no bound proves the
        target out of reach: it may be reachable from elsewhere, or out of reach for a reason the bounds do not
        see (joint limits; handles that compete in ways other than the two below).

    The rule for UNREACHABLE: some enabled handle's target lies farther from the fixed origin of its bone's
    chain than the chain can stretch, or nearer than it can fold (:attr:`animkit.rig.dofs.DofModel.reach`: the
    segments between joint origins act as rods; pistons stretch them; a free root makes the bound infinite), or
    two enabled handles' targets lie farther apart than their bones' tips can ever be
    (:meth:`~animkit.rig.dofs.DofModel.tip_distance_bound`; e.g. two handles on one bone with different
    targets).  Each test allows ``tol`` of slack, so a target that some pose reaches within ``tol`` is never
    UNREACHABLE.
    """

    CONVERGED = 0
    MAX_STEPS = 1
    UNREACHABLE = 2
    STALLED = 3

    def __str__(self) -> str:
        return self.name

    def __format__(self, spec: str) -> str:
        return format(self.name, spec)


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
    def converged(self) -> bool | NDArray[np.bool_]:
        """True where the status is CONVERGED (bool, or a bool array for batches)."""
        c = self.status_code == IKStatus.CONVERGED
        return bool(c) if c.ndim == 0 else c

    @property
    def status(self) -> Any:  # IKStatus, or an object array for batches (a union would make every caller narrow)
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

    kin: Kinematics           # the skeleton, the translations held per problem (B, J, 3) or None, the FK backend
    handles: Handles          # targets (B, H, 3), rot_targets (B, H, 3, 3)
    q0: Array                 # (B, D), clamped
    batch: tuple[int, ...]
    tol: float
    rot_tol: float
    provably_out: NDArray[np.bool_]  # (B,): a handle alone proven out of reach (see IKStatus; finish adds pairs)
    lower: Array              # (D,) limits of the active DoFs, -inf / inf for the others (np.clip bounds)
    upper: Array

    @property
    def n(self) -> int:
        return int(self.q0.shape[0])

    @property
    def dofs(self) -> DofModel:
        return self.kin.dofs

    def sub(self, idx: Any, q0: Array | None = None) -> Problem:
        """The problems ``idx`` (an index array or a slice) as a problem of their own."""
        h = self.handles
        hs = Handles(bones=h.bones, targets=h.targets[idx], sw=h.sw, has_rot=h.has_rot,
                     rot_targets=h.rot_targets[idx], sw_rot=h.sw_rot)
        t = self.kin.translations
        kin = self.kin if t is None else Kinematics(self.kin.skeleton, t[idx], self.kin.backend, self.kin.held)
        q = self.q0[idx] if q0 is None else q0
        return Problem(kin, hs, q, (int(q.shape[0]),), self.tol, self.rot_tol, self.provably_out[idx], self.lower,
                       self.upper)


def out_of_reach(skeleton: Skeleton, h: Handles, targets: Array, translations: Array | None,
                 tol: float, pairs: bool = True) -> NDArray[np.bool_]:
    """(B,) True where the handles' targets (B, H, 3) are provably unreachable (the rule in :class:`IKStatus`).

    ``translations`` (B, J, 3) are the held translations: a root's shifts its chain's origin; where one moves a
    joint inside a chain (or below the common ancestor of a handle pair), that bound is not used.  ``pairs``
    False tests each handle alone (what :func:`prepare` needs to skip hopeless restarts; :func:`finish` adds the
    pair test for the problems that did not converge).  The bounds of the handles' bones are gathered once per
    set of bones (:meth:`animkit.rig.dofs.DofModel.handle_bounds`).
    """
    model = skeleton.dofs
    b = targets.shape[0]
    on = h.sw > 0
    if b == 0 or not on.any():
        return np.zeros(b, dtype=bool)
    origin, lo, hi, pair_bound, roots, chains = model.handle_bounds(tuple(h.bones.tolist()))
    moved = None
    if translations is None:
        d = targets - origin
    else:
        moved = np.any(translations != 0, axis=-1)                             # (B, J)
        d = targets - (origin + translations[:, roots])
    dist = np.sqrt(np.einsum("bhk,bhk->bh", d, d))                              # (B, H)
    far = on & ((dist > hi + tol) | (dist < lo - tol))
    if moved is not None:
        inner = chains & (np.asarray(skeleton.parents) >= 0)                   # chain joints but the root
        far &= ~(moved[:, None, :] & inner).any(-1)                            # (B, H) bounds still valid
    out: NDArray[np.bool_] = far.any(-1)
    nh = h.n
    if pairs and nh > 1:
        pair = on[:, None] & on[None, :] & np.isfinite(pair_bound) & ~np.eye(nh, dtype=bool)
        if pair.any():
            sep = np.linalg.norm(targets[:, :, None] - targets[:, None, :], axis=-1)   # (B, H, H)
            apart = pair & (sep > np.where(pair, pair_bound, 0.0) + 2 * tol)
            if moved is not None:  # joints under a pair's common ancestor: held moves void its bound
                below = chains[:, None, :] ^ chains[None, :, :]                # (H, H, J)
                apart &= ~(moved[:, None, None, :] & below).any(-1)
            out |= apart.any((-1, -2))
    return out


def prepare(skeleton: Any, handles: Any, pose: ArrayLike | None, translations: ArrayLike | None,
            tol: float | None, rot_tol: float | None, backend: str | None = None, *,
            held: NDArray[np.bool_] | None = None) -> Problem:
    """Validate the inputs of :func:`solve` and flatten the batch (``held``: (D,) DoFs kept at their start
    values besides the skeleton's inactive ones, see :func:`_restricted`)."""
    sk = require_skeleton(skeleton)
    kin = Kinematics(sk, None, backend, held)
    model = kin.dofs
    h = make_handles(sk, handles)
    n = sk.n_bones
    nd = model.n_dofs
    p: Array | None = np.zeros((n, 3)) if pose is None else _quick_float(pose)  # one finiteness pass
    if p is None or p.shape[-2:] != (n, 3):
        p = as_float_array("pose", np.zeros((n, 3)) if pose is None else pose, trailing=(n, 3), min_ndim=2)
    t = None if translations is None else as_float_array("translations", translations, trailing=(n, 3),
                                                         min_ndim=2)
    q = model.q_from_pose(p, t)
    tshape = h.targets.shape[:-2]
    if q.ndim == 1 and not tshape:
        batch: tuple[int, ...] = ()
    else:
        try:
            batch = np.broadcast_shapes(q.shape[:-1], tshape)
        except ValueError as err:
            raise InvalidInputError(f"pose batch shape {p.shape[:-2]} and handle target batch shape "
                                    f"{tshape} do not broadcast") from err
    b = math.prod(batch)
    lo, hi = model.clip_bounds
    q0 = np.clip(q.reshape(1, nd) if b == 1 else np.broadcast_to(q, (*batch, nd)).reshape(b, nd), lo, hi)
    if tshape == batch:
        tg = np.ascontiguousarray(h.targets.reshape(b, h.n, 3))
        rt = np.ascontiguousarray(h.rot_targets.reshape(b, h.n, 3, 3))
    else:
        tg = np.ascontiguousarray(np.broadcast_to(h.targets, (*batch, h.n, 3)).reshape(b, h.n, 3))
        rt = np.ascontiguousarray(np.broadcast_to(h.rot_targets, (*batch, h.n, 3, 3)).reshape(b, h.n, 3, 3))
    tb = None
    if t is not None:
        try:
            tb = np.ascontiguousarray((t if t.shape == (*batch, n, 3) else np.broadcast_to(t, (*batch, n, 3)))
                                      .reshape(b, n, 3))
        except ValueError as err:
            raise InvalidInputError(f"translations batch shape {t.shape[:-2]} does not broadcast to the problem "
                                    f"batch {batch}") from err
    hb = Handles(bones=h.bones, targets=tg, sw=h.sw, has_rot=h.has_rot, rot_targets=rt, sw_rot=h.sw_rot)
    tol_v = 1e-6 * model.size if tol is None else float(tol)
    rot_v = 1e-6 if rot_tol is None else float(rot_tol)
    if not math.isfinite(tol_v) or tol_v <= 0 or not math.isfinite(rot_v) or rot_v <= 0:
        raise InvalidInputError(f"tol and rot_tol must be finite and > 0, got {tol!r}, {rot_tol!r}")
    out = out_of_reach(sk, hb, tg, tb, tol_v, pairs=False)
    return Problem(Kinematics(sk, tb, backend, held), hb, q0, tuple(batch), tol_v, rot_v, out, lo, hi)


def wrap_angles(model: DofModel, q: Array) -> Array:
    """Wrap rotation DoFs whose limits span the full circle into [-pi, pi) (the pose is unchanged)."""
    full = model.full_turns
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


_SOLVERS: dict[str, tuple[Any, frozenset[str]]] = {}


def _solver(method: str) -> tuple[Any, frozenset[str]]:
    """A method's ``run`` and the options it takes (looked up once per process: ``inspect.signature`` per call
    cost a tenth of a single solve)."""
    hit = _SOLVERS.get(method)
    if hit is None:
        run = importlib.import_module(f"animkit.ik.solvers.{method}").run
        allowed = frozenset(inspect.signature(run).parameters) - {"prob", "steps", "record_history"}
        hit = _SOLVERS[method] = (run, allowed)
    return hit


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
    held = None
    if active is not None:
        skeleton, held = _restricted(skeleton, active)
    opts = dict(options)
    be = opts.pop("backend", None)
    _backend.requested(be)  # an unknown name fails before any work
    prob = prepare(skeleton, handles, pose, translations, tol, rot_tol, be, held=held)
    steps = _take_steps(opts, {"dls": 500, "gradient": 1000, "ccd": 500, "fabrik": 300}[m])
    run, allowed = _solver(m)
    unknown = set(opts) - allowed
    if unknown:
        raise InvalidInputError(f"unknown option(s) {sorted(unknown)} for method {m!r}; it takes steps, tol, "
                                f"rot_tol, record_history and {', '.join(sorted(allowed))}")
    q, f, n_steps, status, hist, *frames = run(prob, steps=steps, record_history=record_history, **opts)
    return finish(prob, q, f, n_steps, status, hist, m, translations is not None,
                  frames=frames[0] if frames else None)


def chain_mask(skeleton: Skeleton, bones: Any, *, chain_root: str | None = None, pins: Any = ()
               ) -> NDArray[np.bool_] | None:
    """The bones IK may move, as the ``active`` argument of :func:`solve` (``(J,)`` bool), or None (all).

    ``chain_root``: only the bones from it down to each of ``bones`` (the handles' bones, names) move; it must be
    an ancestor of (or one of) them.  ``pins``: bone names held at their start values.  With neither, None.
    """
    pins = tuple(pins)
    if chain_root is None and not pins:
        return None
    names = list(skeleton.names)
    for b in (*([chain_root] if chain_root else []), *pins):
        if b not in names:
            raise InvalidInputError(f"no bone {b!r} in the rig (bones: {', '.join(names[:12])})")
    active = np.ones(skeleton.n_bones, dtype=bool)
    if chain_root is not None:
        root = names.index(chain_root)
        active[:] = False
        for hb in bones:
            chain = list(reversed(skeleton.chain(hb)))  # root .. bone
            if root not in chain:
                raise InvalidInputError(f"--chain-root {chain_root!r} is not above handle bone {hb!r}")
            active[chain[chain.index(root):]] = True
    for b in pins:
        active[names.index(b)] = False
    return active


def _restricted(skeleton: Any, active: ArrayLike) -> tuple[Any, NDArray[np.bool_]]:
    """``skeleton`` with its ``dof_mask`` limited to ``active`` ((J,) per bone or (J, 3) per DoF, bool), and the
    (D,) DoFs held besides: the translation of a free joint none of whose components is active (a bone IK may
    not move keeps its place too)."""
    from dataclasses import replace

    from ..rig.dofs import TRANSLATION

    sk = require_skeleton(skeleton)
    n = int(sk.n_bones)
    a = np.asarray(active)
    if a.dtype != np.bool_ or a.shape not in ((n,), (n, 3)):
        raise InvalidInputError(f"active must be a bool array of shape ({n},) or ({n}, 3), got {a.dtype} {a.shape}")
    rows = a[:, None] if a.ndim == 1 else a
    mask = np.asarray(sk.dof_mask, dtype=bool) & rows
    mask.flags.writeable = False
    model = sk.dofs
    bone_moves = np.asarray(rows.any(axis=1), dtype=bool)
    held = (np.asarray(model.kind) == TRANSLATION) & ~bone_moves[np.asarray(model.joint)]
    # one restricted rig per mask, kept with the rig's DoF model: its own model (and the FK walk generated for
    # it, ~60 ms) is then built once, not on every call with the same mask
    restricted = model.memo(("ik.solve", "restricted", mask.tobytes()), lambda: replace(sk, dof_mask=mask))
    return restricted, held


def finish(prob: Problem, q: Array, f: Array, steps: Array, status: Array, hist: Array | None, method: str,
           had_translations: bool, wrap: bool = True, frames: Array | None = None) -> IKResult:
    """Wrap angles (unless ``wrap`` is False), scatter the DoFs into pose arrays, compute tips and errors, settle
    the status (:class:`IKStatus`: CONVERGED when within tolerance, UNREACHABLE when proven, else the solver's)
    and build the result.  ``frames`` (B, J, 4, 4): the bone frames of ``q`` when the solver has them (the
    compiled DLS kernel does), else the rig's FK computes them."""
    model = prob.dofs
    if wrap:
        q = wrap_angles(model, q)  # whole turns: the frames do not change
    lfb = prob.kin.fk(q, dofs=False).local_from_bone if frames is None else frames
    tips = np.einsum("...ij,...j->...i", lfb[..., :3, :3], model.extents) + lfb[..., :3, 3]
    h = prob.handles
    dv = tips[:, h.bones, :] - h.targets
    d_pos = np.sqrt(np.einsum("bhk,bhk->bh", dv, dv))
    err = np.where(h.sw > 0, d_pos, 0.0).max(-1) if h.n else np.zeros(prob.n)
    st = np.asarray(status, dtype=np.int64)
    # within tolerance is CONVERGED whatever the solver's last move was (a solver may also declare it on its own
    # criterion, e.g. gradient descent's loss ``threshold``); a proof of unreachability overrides the rest
    within = err <= prob.tol
    if h.has_rot.any():
        rot = lfb[:, h.bones, :3, :3]
        d_rot = np.linalg.norm((rot - h.rot_targets).reshape(prob.n, h.n, 9), axis=-1)
        within &= np.where(h.sw_rot > 0, d_rot, 0.0).max(-1) <= prob.rot_tol
    converged = (st == int(IKStatus.CONVERGED)) | within
    if not converged.all():
        proven = prob.provably_out.copy()
        rest = np.flatnonzero(~converged & ~proven)
        if rest.size and h.n > 1:  # the pair bounds, only where they can still matter
            t = prob.kin.translations
            proven[rest] = out_of_reach(prob.kin.skeleton, h, h.targets[rest], None if t is None else t[rest],
                                        prob.tol)
        st = np.where(converged, int(IKStatus.CONVERGED), np.where(proven, int(IKStatus.UNREACHABLE), st))
    else:
        st = np.zeros_like(st)
    pose_out, tr_out = model.pose_from_q(q, None, prob.kin.translations)
    bs = prob.batch
    has_tr = had_translations or model.reads_translations
    # a sum is NaN / inf when an entry is (one pass); the exact test only runs then
    if not math.isfinite(float(q.sum()) + float(np.sum(f))) and not (np.isfinite(q).all() and np.isfinite(f).all()):
        raise FloatingPointError(  # pragma: no cover - guarded by construction
            "IK produced a non-finite result; please report this rig and target")
    J = model.n_joints
    return IKResult(
        pose=np.asarray(pose_out).reshape(*bs, J, 3),
        translations=tr_out.reshape(*bs, J, 3) if has_tr else None,
        loss=np.asarray(f, dtype=float).reshape(bs),
        steps=np.asarray(steps, dtype=np.int64).reshape(bs),
        status_code=st.reshape(bs),
        tips=tips.reshape(*bs, J, 3),
        error=err.reshape(bs),
        method=method,
        history=None if hist is None else hist.reshape(*bs, hist.shape[-1]),
    )
