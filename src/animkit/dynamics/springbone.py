"""Secondary motion on rigs: spring bones (hair, tails, antennae) with the VRMC_springBone 1.0 parameters.

A spring chain is a run of bones hanging from a parent bone that the keyframes, IK or mocap move.  Each bone's
*tail* (the next chain bone's origin, or for the last bone its tip) is a point mass that keeps its velocity
(inertia, reduced by ``drag_force``), is pulled back towards the bone's rest direction (``stiffness``) and by
gravity (``gravity_power`` along ``gravity_dir``), is kept at the bone's length from the bone's origin, and is
pushed out of sphere and capsule colliders on the body (``hit_radius`` is the tail's own radius).  Each bone
then turns by the shortest arc from its rest direction to its tail.  Names and defaults are the spec's:
``stiffness`` 1, ``gravity_power`` 0, ``gravity_dir`` (0, -1, 0), ``drag_force`` 0.5, ``hit_radius`` 0, colliders
``sphere`` (offset, radius) and ``capsule`` (offset, tail, radius) in their bone's frame, and ``center`` (a bone
whose frame the inertia is measured in, so that a character walking or a warp does not shake the hair).

Two modes (``mode=``):

``"spec"``
    One update per sampled frame, exactly the spec's (non-normative) reference update, with ``deltaTime`` the
    frame interval: ``next = cur + (cur - prev) (1 - drag) + dt (stiffness * axis + gravity_power * dir)``,
    length constraint, collisions (push out, then length constraint, per collider), rotation by the shortest arc.
    Like every VRM runtime, the motion depends on the frame rate it is sampled at.
``"substep"`` (default)
    The same update run on a fixed clock of ``rate`` steps per second (default 240) whatever the output frames,
    with coefficients that make it the spec's update at ``reference_fps`` (default 60, what VRM models are tuned
    at) and converge as the step shrinks: with ``Delta = 1 / reference_fps`` and step ``h``,
    ``c = (1 - drag) ** (h / Delta)`` and ``next = cur + c (cur - prev) + h (1 - c) / drag (stiffness * axis +
    gravity_power * dir)`` (``h^2 / Delta`` when ``drag = 0``), i.e. the ODE ``x'' = -gamma x' + (gamma / drag) f``
    with ``gamma = -ln(1 - drag) / Delta``; at ``h = Delta`` it is the spec's update exactly.  The parent motion is
    interpolated at the sub-step times (Catmull-Rom on positions and sign-continuous quaternions), outputs are the
    states at the frame times (slerp between sub-steps when a frame falls between them), and each step pushes the
    tails out of the colliders ``collision_passes`` times.  Sampling the same motion at 30, 60, 120 or 240 fps
    gives the same angles at shared times (measured within 0.1 degree; identical for a continuous source).

Rest direction (``rest=``): ``"bind"`` (the spec's: the bone's rest pose relative to its animated parent) or
``"animated"`` (the bone's keyframed rotation: the spring adds secondary motion on top of the keys).

The model (:class:`SpringBones`: chains, colliders, collider groups over a :class:`animkit.rig.Skeleton`) is
static; :func:`simulate_spring_bones` returns a :class:`SpringResult` (per-frame swing and joint quaternions,
tails, and :meth:`SpringResult.motion` to put the chain into a :class:`animkit.rig.motion.Motion`).  Leading
dimensions of a world-transform source are independent systems.  Units are the rig's (metres for glTF/VRM);
times in seconds.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import backend as _backend
from .._shapes import as_float_array
from ..errors import InvalidInputError
from ..rig import Skeleton, forward_kinematics
from ..rig.motion import Motion, euler_from_quat_per_joint
from ..transforms import (
    matrix_from_quat,
    quat_conjugate,
    quat_from_matrix,
    quat_from_two_vectors,
    quat_multiply,
    quat_normalize,
    quat_slerp,
)
from .integrate import SimulationDivergedError, check_step

__all__ = [
    "MODES",
    "SPRING_KERNEL",
    "ColliderGroup",
    "SpringBones",
    "SpringChain",
    "SpringCollider",
    "SpringResult",
    "simulate_spring_bones",
]

Array = NDArray[Any]
IntArray = NDArray[np.int64]

MODES = ("spec", "substep")
_CHUNK = 512  # sub-steps whose parent transforms are evaluated at once (bounds memory for long clips)

# work unit: one microsecond of estimated numpy time: ~600 us per chain level and step (small-array overhead, with
# collider passes) plus ~6 us per joint update; the compiled loop takes ~0.3 us per joint update, about 1/20 of
# numpy's time or less (benchmarks/bench_dynamics.py); a cold compile took 5-20 s on the busy 2-core machine
SPRING_KERNEL = _backend.Kernel("dynamics.springbone", "animkit.dynamics._spring_numba", numpy_seconds=1e-6,
                                numba_seconds=5e-8, compile_seconds=10.0, load_seconds=0.17)
_LEVEL_US, _JOINT_US = 600.0, 6.0


# ------------------------------------------------------------------------------------------------ model
@dataclass(frozen=True)
class SpringCollider:
    """A sphere (``tail`` None) or capsule collider fixed to ``bone``.

    ``offset`` (sphere centre / capsule head) and ``tail`` (capsule end) are in the bone's frame (rig units);
    ``radius`` >= 0.
    """

    bone: str
    radius: float
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    tail: tuple[float, float, float] | None = None
    name: str = ""

    @property
    def shape(self) -> str:
        return "sphere" if self.tail is None else "capsule"


@dataclass(frozen=True)
class ColliderGroup:
    """A named set of collider indices (into :attr:`SpringBones.colliders`)."""

    colliders: tuple[int, ...]
    name: str = ""


@dataclass(frozen=True)
class SpringChain:
    """One spring: ``bones`` root first, each an ancestor of the next (bones between them are carried along).

    Parameters (a number for the whole chain, or one per bone): ``stiffness`` (>= 0), ``gravity_power``
    (>= 0), ``gravity_dir`` ((3,) or (n, 3), world, normalized), ``drag_force`` (in [0, 1]), ``hit_radius``
    (>= 0, rig units).  ``collider_groups``: indices into :attr:`SpringBones.collider_groups`.  ``center``: a
    bone (the first bone or an ancestor) whose frame the inertia lives in, or None (world).  ``tail``: a bone
    below the last one whose origin is the last bone's tail (VRM's final joint); default: the last bone's tip
    (``skeleton.extents``); or a point (3,) in the last bone's frame (rig units).
    """

    bones: tuple[str, ...]
    stiffness: float | Sequence[float] = 1.0
    gravity_power: float | Sequence[float] = 0.0
    gravity_dir: Sequence[float] | Sequence[Sequence[float]] = (0.0, -1.0, 0.0)
    drag_force: float | Sequence[float] = 0.5
    hit_radius: float | Sequence[float] = 0.0
    collider_groups: tuple[int, ...] = ()
    center: str | None = None
    tail: str | Sequence[float] | None = None
    name: str = ""


def _per_bone(name: str, chain: str, value: Any, n: int, lo: float, hi: float = math.inf) -> Array:
    arr = np.asarray(value, dtype=float)
    try:
        arr = np.broadcast_to(arr, (n,)).astype(float)
    except ValueError as err:
        raise InvalidInputError(f"spring {chain!r}: {name} must be a number or {n} numbers (one per bone), got "
                                f"shape {arr.shape}") from err
    bad = ~np.isfinite(arr) | (arr < lo) | (arr > hi)
    if bad.any():
        i = int(np.argmax(bad))
        rng = f"[{lo:g}, {hi:g}]" if math.isfinite(hi) else f">= {lo:g}"
        raise InvalidInputError(f"spring {chain!r}: {name} must be {rng}; bone {i} has {float(arr[i])!r}")
    return arr


def _ro(a: Any, dtype: Any = np.float64) -> Any:
    out = np.array(a, dtype=dtype, copy=True)
    out.setflags(write=False)
    return out


class SpringBones:
    """Spring chains and colliders over a skeleton (the static model of :func:`simulate_spring_bones`).

    Parameters
    ----------
    skeleton : Skeleton
    chains : sequence of SpringChain
    colliders : sequence of SpringCollider
    collider_groups : sequence of ColliderGroup

    Raises
    ------
    InvalidInputError
        A bone, tail, center or collider bone the skeleton does not have; bones not in ancestor order; a bone in
        two chains; a chain starting at a root or using a hinge, piston or fixed joint; a zero-length bone;
        parameters out of range; collider or group indices out of range.

    Attributes (read-only arrays over the K chain bones, in chain order)
    --------------------------------------------------------------------
    joint_bone (K,), joint_chain (K,), joint_prev (K,) (previous joint, -1 for a chain's first), joint_level (K,),
    bone_axis (K, 3) (unit rest direction of the tail in the bone's frame), length (K,), stiffness, gravity_power,
    drag_force, hit_radius (K,), gravity_dir (K, 3), collider_mask (K, M); anchor_bone (C,) (parent of each chain),
    center_bone (C,) (-1: world).
    """

    def __init__(self, skeleton: Skeleton, chains: Sequence[SpringChain], colliders: Sequence[SpringCollider] = (),
                 collider_groups: Sequence[ColliderGroup] = ()) -> None:
        if not isinstance(skeleton, Skeleton):
            raise InvalidInputError(f"skeleton must be an animkit.rig.Skeleton, got {type(skeleton).__name__}")
        sk = skeleton
        self.skeleton = sk
        self.chains: tuple[SpringChain, ...] = tuple(chains)
        self.colliders: tuple[SpringCollider, ...] = tuple(colliders)
        self.collider_groups: tuple[ColliderGroup, ...] = tuple(collider_groups)
        if not self.chains:
            raise InvalidInputError("SpringBones needs at least one chain")

        def bone_index(name: Any, what: str) -> int:
            if not isinstance(name, str) or name not in sk.names:
                raise InvalidInputError(f"{what}: the skeleton has no bone {name!r}")
            return sk.index(name)

        M = len(self.colliders)
        col_bone = np.zeros(M, dtype=np.int64)
        col_kind = np.zeros(M, dtype=np.int64)
        col_off = np.zeros((M, 3))
        col_tail = np.zeros((M, 3))
        col_r = np.zeros(M)
        for m, cl in enumerate(self.colliders):
            col_bone[m] = bone_index(cl.bone, f"collider {m}")
            col_off[m] = as_float_array(f"collider {m} offset", cl.offset, trailing=(3,))
            if cl.tail is not None:
                col_kind[m] = 1
                col_tail[m] = as_float_array(f"collider {m} tail", cl.tail, trailing=(3,))
            else:
                col_tail[m] = col_off[m]
            r = float(cl.radius)
            if not (math.isfinite(r) and r >= 0):
                raise InvalidInputError(f"collider {m} radius must be >= 0, got {cl.radius!r}")
            col_r[m] = r
        for g, grp in enumerate(self.collider_groups):
            for mi in grp.colliders:
                if isinstance(mi, bool) or not isinstance(mi, (int, np.integer)) or not 0 <= int(mi) < M:
                    raise InvalidInputError(f"collider group {g} ({grp.name!r}) names collider {mi!r}; there are {M}")

        bind = forward_kinematics(sk, sk.zero_pose(), backend="numpy").local_from_bone  # (J, 4, 4)
        inv_bind = np.linalg.inv(bind)
        joint_bone: list[int] = []
        joint_chain: list[int] = []
        joint_prev: list[int] = []
        joint_level: list[int] = []
        tails: list[Array] = []
        params: dict[str, list[Array]] = {k: [] for k in ("stiffness", "gravity_power", "drag_force", "hit_radius")}
        gdirs: list[Array] = []
        masks: list[Array] = []
        anchor = np.zeros(len(self.chains), dtype=np.int64)
        center = np.full(len(self.chains), -1, dtype=np.int64)
        seen: dict[int, str] = {}
        for c, ch in enumerate(self.chains):
            label = ch.name or f"chain {c}"
            bones = tuple(ch.bones) if not isinstance(ch.bones, str) else (ch.bones,)
            if not bones:
                raise InvalidInputError(f"spring {label!r} has no bones")
            idx = [bone_index(b, f"spring {label!r}") for b in bones]
            for b, j in zip(bones, idx):
                if j in seen:
                    raise InvalidInputError(f"bone {b!r} is in two springs ({seen[j]!r} and {label!r})")
                seen[j] = label
                if sk.joint_kinds[j] not in ("ball", "free"):
                    raise InvalidInputError(f"spring {label!r}: bone {b!r} is a {sk.joint_kinds[j]} joint; spring "
                                            "bones turn freely (ball joints)")
            p0 = int(sk.parents[idx[0]])
            if p0 < 0:
                raise InvalidInputError(f"spring {label!r} starts at the root bone {bones[0]!r}; a spring hangs "
                                        "from a parent bone")
            anchor[c] = p0
            for k in range(1, len(idx)):
                if idx[k - 1] not in sk.chain(idx[k])[:-1]:
                    raise InvalidInputError(f"spring {label!r}: {bones[k - 1]!r} is not an ancestor of {bones[k]!r}")
            n = len(idx)
            for k, j in enumerate(idx):
                if k + 1 < n:
                    tail = (inv_bind[j] @ bind[idx[k + 1]])[:3, 3]
                elif ch.tail is not None and not isinstance(ch.tail, str):
                    tail = as_float_array(f"spring {label!r} tail", ch.tail, trailing=(3,)).reshape(3)
                elif ch.tail is not None:
                    tj = bone_index(ch.tail, f"spring {label!r} tail")
                    if j not in sk.chain(tj)[:-1]:
                        raise InvalidInputError(f"spring {label!r}: tail {ch.tail!r} is not below {bones[-1]!r}")
                    tail = (inv_bind[j] @ bind[tj])[:3, 3]
                else:
                    tail = np.asarray(sk.extents[j], dtype=float)
                if np.linalg.norm(tail) < 1e-9:
                    raise InvalidInputError(f"spring {label!r}: bone {bones[k]!r} has zero length (its tail is at "
                                            "its origin); give the last bone an extent or a tail bone")
                tails.append(np.asarray(tail, dtype=float))
                joint_bone.append(j)
                joint_chain.append(c)
                joint_level.append(k)
                joint_prev.append(len(joint_bone) - 2 if k else -1)
            params["stiffness"].append(_per_bone("stiffness", label, ch.stiffness, n, 0.0))
            params["gravity_power"].append(_per_bone("gravity_power", label, ch.gravity_power, n, 0.0))
            params["drag_force"].append(_per_bone("drag_force", label, ch.drag_force, n, 0.0, 1.0))
            params["hit_radius"].append(_per_bone("hit_radius", label, ch.hit_radius, n, 0.0))
            gd = as_float_array(f"spring {label!r} gravity_dir", ch.gravity_dir, trailing=(3,))
            gd = np.broadcast_to(gd, (n, 3)) if gd.ndim == 1 else gd
            if gd.shape != (n, 3):
                raise InvalidInputError(f"spring {label!r}: gravity_dir must be (3,) or ({n}, 3), got {gd.shape}")
            gn = np.linalg.norm(gd, axis=-1, keepdims=True)
            if np.any(gn < 1e-12):
                raise InvalidInputError(f"spring {label!r}: gravity_dir must not be zero")
            gdirs.append(gd / gn)
            mask = np.zeros(M, dtype=bool)
            for g in ch.collider_groups:
                if isinstance(g, bool) or not isinstance(g, (int, np.integer)) or not 0 <= int(g) < len(
                        self.collider_groups):
                    raise InvalidInputError(f"spring {label!r} names collider group {g!r}; there are "
                                            f"{len(self.collider_groups)}")
                mask[list(self.collider_groups[int(g)].colliders)] = True
            masks.append(np.broadcast_to(mask, (n, M)))
            if ch.center is not None:
                cj = bone_index(ch.center, f"spring {label!r} center")
                if cj not in sk.chain(idx[0]):
                    raise InvalidInputError(f"spring {label!r}: center {ch.center!r} must be its first bone or an "
                                            "ancestor of it")
                center[c] = cj
        tail_arr = np.asarray(tails)
        length = np.linalg.norm(tail_arr, axis=-1)
        self.joint_bone: IntArray = _ro(joint_bone, np.int64)
        self.joint_chain: IntArray = _ro(joint_chain, np.int64)
        self.joint_prev: IntArray = _ro(joint_prev, np.int64)
        self.joint_level: IntArray = _ro(joint_level, np.int64)
        self.tail_local: Array = _ro(tail_arr)
        self.length: Array = _ro(length)
        self.bone_axis: Array = _ro(tail_arr / length[:, None])
        self.stiffness: Array = _ro(np.concatenate(params["stiffness"]))
        self.gravity_power: Array = _ro(np.concatenate(params["gravity_power"]))
        self.drag_force: Array = _ro(np.concatenate(params["drag_force"]))
        self.hit_radius: Array = _ro(np.concatenate(params["hit_radius"]))
        self.gravity_dir: Array = _ro(np.concatenate(gdirs))
        self.collider_mask: NDArray[np.bool_] = _ro(np.concatenate(masks), np.bool_)
        self.anchor_bone: IntArray = _ro(anchor, np.int64)
        self.center_bone: IntArray = _ro(center, np.int64)
        self.collider_bone: IntArray = _ro(col_bone, np.int64)
        self.collider_kind: IntArray = _ro(col_kind, np.int64)
        self.collider_offset: Array = _ro(col_off)
        self.collider_tail: Array = _ro(col_tail)
        self.collider_radius: Array = _ro(col_r)
        # rest transform of each joint relative to the previous joint's frame (or its chain's anchor), bind pose
        prev_frame = np.array([bind[anchor[joint_chain[k]]] if joint_prev[k] < 0 else bind[joint_bone[joint_prev[k]]]
                               for k in range(len(joint_bone))])
        self.rest_local: Array = _ro(np.linalg.inv(prev_frame) @ bind[self.joint_bone])
        self._levels = [np.flatnonzero(self.joint_level == lv) for lv in range(int(self.joint_level.max()) + 1)]

    @property
    def n_joints(self) -> int:
        """K, the number of spring bones (all chains)."""
        return int(self.joint_bone.shape[0])

    @property
    def bone_names(self) -> tuple[str, ...]:
        """Names of the K spring bones, in chain order."""
        return tuple(self.skeleton.names[j] for j in self.joint_bone.tolist())

    def clearance(self, world_from_bone: ArrayLike, tails: ArrayLike) -> Array:
        """Gap (..., K) between each tail's sphere (``hit_radius``) and the nearest collider it tests.

        ``world_from_bone`` (..., J, 4, 4) poses the collider bones, ``tails`` (..., K, 3) are tail positions in
        the same space (e.g. :attr:`SpringResult.tails` with the source's transforms); negative = inside,
        ``inf`` for a bone that tests no collider.
        """
        J = self.skeleton.n_bones
        w = as_float_array("world_from_bone", world_from_bone, trailing=(J, 4, 4))
        p = as_float_array("tails", tails, trailing=(self.n_joints, 3))
        batch = np.broadcast_shapes(w.shape[:-3], p.shape[:-2])
        wb = np.broadcast_to(w, (*batch, J, 4, 4)).reshape(-1, J, 4, 4)
        pb = np.broadcast_to(p, (*batch, self.n_joints, 3)).reshape(-1, self.n_joints, 3)
        out = np.full(pb.shape[:2], np.inf)
        for m in range(len(self.colliders)):
            cw = wb[:, self.collider_bone[m]]
            head = np.einsum("bij,j->bi", cw[:, :3, :3], self.collider_offset[m]) + cw[:, :3, 3]
            end = np.einsum("bij,j->bi", cw[:, :3, :3], self.collider_tail[m]) + cw[:, :3, 3]
            _, dist = _collide(int(self.collider_kind[m]), float(self.collider_radius[m]), head, end, pb,
                               self.hit_radius)
            out = np.where(self.collider_mask[:, m], np.minimum(out, dist), out)
        return out.reshape(*batch, self.n_joints)

    def __repr__(self) -> str:
        return (f"SpringBones({len(self.chains)} chains, {self.n_joints} bones, {len(self.colliders)} colliders, "
                f"{self.skeleton!r})")


# ------------------------------------------------------------------------------------------------ sources
def _rigid_parts(world: Array) -> tuple[Array, Array]:
    """Positions (..., 3) and sign-continuous (along axis -3, the time axis) quaternions (..., 4)."""
    q = quat_from_matrix(world[..., :3, :3])
    if q.shape[-3] > 1:
        dots = np.sum(q[..., 1:, :, :] * q[..., :-1, :, :], axis=-1)
        flips = np.cumprod(np.where(dots < 0, -1.0, 1.0), axis=-2)
        q = np.concatenate([q[..., :1, :, :], q[..., 1:, :, :] * flips[..., None]], axis=-3)
    return world[..., :3, 3], q


class _FrameSource:
    """World transforms of bones sampled at frame times, interpolated at any time (clamped to the frames).

    Times that are frame times return the frames themselves; others are interpolated from splines built (once per
    set of bones) over the bones asked for only.
    """

    def __init__(self, times: Array, world: Array, interpolation: str) -> None:
        self.times = times
        self.world = world  # (..., F, J, 4, 4)
        self.kind = "catmull-rom" if interpolation == "catmull-rom" else "linear"
        self._splines: dict[bytes, Any] = {}

    def __call__(self, ts: Array, bones: IntArray) -> Array:
        F = self.times.size
        k = np.clip(np.searchsorted(self.times, ts), 0, F - 1)
        if F == 1 or np.array_equal(self.times[k], ts):
            return np.asarray(self.world[..., k[:, None], bones[None, :], :, :])
        key = bones.tobytes()
        if key not in self._splines:
            from ..splines import make

            pos, q = _rigid_parts(self.world[..., bones, :, :])
            vals = np.concatenate([pos, q], axis=-1)  # (..., F, n, 7)
            self._splines = {key: make(self.kind, self.times, np.moveaxis(vals, -3, 0))}
        v = np.moveaxis(np.asarray(self._splines[key](np.clip(ts, self.times[0], self.times[-1]))), 0, -3)
        out = np.zeros((*v.shape[:-1], 4, 4))
        out[..., :3, :3] = matrix_from_quat(v[..., 3:])
        out[..., :3, 3] = v[..., :3]
        out[..., 3, 3] = 1.0
        # frame times keep the frames' own transforms exactly
        exact = self.times[k] == ts
        if exact.any():
            out[..., exact, :, :, :] = self.world[..., k[exact][:, None], bones[None, :], :, :]
        return out


class _CallableSource:
    def __init__(self, fn: Callable[[Array], ArrayLike], n_bones: int) -> None:
        self.fn = fn
        self.n_bones = n_bones
        self.batch: tuple[int, ...] | None = None

    def __call__(self, ts: Array, bones: IntArray) -> Array:
        w = as_float_array("source(times)", self.fn(ts), trailing=(ts.size, self.n_bones, 4, 4))
        if self.batch is None:
            self.batch = w.shape[:-4]
        elif w.shape[:-4] != self.batch:
            raise InvalidInputError(f"source(times) changed its batch shape from {self.batch} to {w.shape[:-4]}")
        return np.asarray(w[..., bones, :, :])


def _make_source(springs: SpringBones, source: Any, times: ArrayLike | None, interpolation: str
                 ) -> tuple[Any, Array, tuple[int, ...]]:
    sk = springs.skeleton
    J = sk.n_bones
    if isinstance(source, Motion):
        if not source.skeleton.same_as(sk):
            raise InvalidInputError("the motion's skeleton is not the springs' skeleton")
        world = np.asarray(source.fk(backend="numpy").local_from_bone)
        src: Any = _FrameSource(source.times, world, interpolation)
        default_times = source.times
        batch: tuple[int, ...] = ()
    elif callable(source):
        if times is None:
            raise InvalidInputError("a callable source needs times=")
        src = _CallableSource(source, J)
        default_times = np.zeros(0)
        batch = ()
    elif isinstance(source, tuple) and len(source) == 2:
        ft = as_float_array("source times", source[0], min_ndim=1).reshape(-1)
        if ft.size > 1 and np.any(np.diff(ft) <= 0):
            raise InvalidInputError("source times must be strictly increasing")
        world = as_float_array("source world_from_bone", source[1], trailing=(ft.size, J, 4, 4))
        src = _FrameSource(ft, world, interpolation)
        default_times = ft
        batch = world.shape[:-4]
    else:
        raise InvalidInputError("source must be a Motion, a (times, world_from_bone (..., F, J, 4, 4)) pair or a "
                                f"callable times -> world_from_bone; got {type(source).__name__}")
    ts = default_times if times is None else as_float_array("times", times, min_ndim=1).reshape(-1)
    if ts.size == 0:
        raise InvalidInputError("times must list at least one time")
    if ts.size > 1 and np.any(np.diff(ts) <= 0):
        i = int(np.argmax(np.diff(ts) <= 0))
        raise InvalidInputError(f"times must be strictly increasing; times[{i + 1}]={ts[i + 1]!r} after "
                                f"times[{i}]={ts[i]!r}")
    return src, np.asarray(ts, dtype=float), batch


# ------------------------------------------------------------------------------------------------ result
@dataclass(frozen=True, eq=False)
class SpringResult:
    """What :func:`simulate_spring_bones` returns.

    Attributes
    ----------
    springs : SpringBones
    times : (F,)
        Output times, seconds.
    swing : (..., F, K, 4)
        Each spring bone's rotation in its rest frame (the spec's ``fromTo(boneAxis, to)``), x y z w.
    rotations : (..., F, K, 4)
        Joint rotations as forward kinematics applies them (quaternion pose of the bone, in its ``axes`` frame).
    tails : (..., F, K, 3)
        Tail positions in the source's space.
    mode : str
    """

    springs: SpringBones
    times: Array
    swing: Array
    rotations: Array
    tails: Array
    mode: str
    extras: dict[str, Any] = field(default_factory=dict)

    @property
    def bone_names(self) -> tuple[str, ...]:
        return self.springs.bone_names

    def pose(self, base: ArrayLike) -> Array:
        """Euler poses (F, J, 3) (radians, each joint's order): ``base`` (F, J, 3) with the spring bones replaced.

        Angles are unwrapped towards ``base`` (continuous curves).  Only for an unbatched result.
        """
        sk = self.springs.skeleton
        b = as_float_array("base", base, trailing=(self.times.size, sk.n_bones, 3))
        if self.rotations.ndim != 3:
            raise InvalidInputError("pose() needs an unbatched result (rotations (F, K, 4))")
        j = self.springs.joint_bone
        full = np.asarray(_quat_pose(sk, b))
        full[:, j] = self.rotations
        eul = euler_from_quat_per_joint(sk, full, reference=b)
        out = np.array(b)
        out[:, j] = eul[:, j]
        return out

    def motion(self, base: Motion) -> Motion:
        """``base`` (a motion sampled at :attr:`times`) with the spring bones' rotations replaced."""
        if base.n_frames != self.times.size or not np.allclose(base.times, self.times, atol=1e-9):
            raise InvalidInputError(f"base must be sampled at the result's {self.times.size} times")
        return Motion(base.skeleton, self.pose(base.rotations), base.translations, base.frame_time,
                      base.name or "springs")


def _quat_pose(sk: Skeleton, euler: Array) -> Array:
    from ..rig.motion import quat_from_euler_per_joint

    return quat_from_euler_per_joint(sk, euler)


# ------------------------------------------------------------------------------------------------ simulation
def simulate_spring_bones(
    springs: SpringBones,
    source: Any,
    times: ArrayLike | None = None,
    *,
    mode: str = "substep",
    rate: float = 240.0,
    reference_fps: float = 60.0,
    rest: str = "bind",
    interpolation: str = "catmull-rom",
    collision_passes: int | None = None,
    preroll: float = 0.0,
    backend: str | None = None,
) -> SpringResult:
    """Swing the spring chains of ``springs`` along with the parent motion ``source``.

    Parameters
    ----------
    springs : SpringBones
    source : Motion, (times (F,), world_from_bone (..., F, J, 4, 4)) or callable
        The keyframed / IK / mocap motion of the whole rig: a :class:`animkit.rig.motion.Motion`, world (or
        local-space) transforms of every bone per frame (leading dimensions: independent systems), or a callable
        ``times (T,) -> world_from_bone (..., T, J, 4, 4)`` (a continuous source: a clip, a function).  The spring
        bones' own entries are read only with ``rest="animated"``.
    times : array_like (F,), optional
        Strictly increasing output times in seconds (default: the source's frame times).  The simulation starts at
        ``times[0] - preroll`` with every spring at its rest direction.
    mode : {"substep", "spec"}
        See the module docstring.
    rate : float
        Sub-steps per second in ``"substep"`` mode (default 240).
    reference_fps : float
        Frame rate whose spec update the sub-stepped one reproduces (default 60).
    rest : {"bind", "animated"}
        The direction each bone springs back to: its bind pose under the animated parent (spec), or its animated
        pose.
    interpolation : {"catmull-rom", "linear"}
        How frame-sampled sources are interpolated at sub-step times.
    collision_passes : int, optional
        Times each step pushes the tails out of the colliders (default 1 in ``"spec"`` mode, as the spec; 8 in
        ``"substep"`` mode).
    preroll : float
        Seconds simulated before ``times[0]`` with the source held at its first pose, so that the springs start
        settled (e.g. hanging under gravity) instead of at their rest direction (default 0).
    backend : {"auto", "numpy", "numba"} or None
        Kernel choice (see :mod:`animkit.backend`); both give the same numbers.

    Returns
    -------
    SpringResult

    Raises
    ------
    InvalidInputError
        Bad arguments or a source that does not match the skeleton.
    SimulationDivergedError
        A non-finite state (e.g. a non-finite source).
    """
    if not isinstance(springs, SpringBones):
        raise InvalidInputError(f"springs must be SpringBones, got {type(springs).__name__}")
    if mode not in MODES:
        raise InvalidInputError(f"mode must be one of {', '.join(map(repr, MODES))}, got {mode!r}")
    if rest not in ("bind", "animated"):
        raise InvalidInputError(f"rest must be 'bind' or 'animated', got {rest!r}")
    if interpolation not in ("catmull-rom", "linear"):
        raise InvalidInputError(f"interpolation must be 'catmull-rom' or 'linear', got {interpolation!r}")
    h = 1.0 / check_step(rate, "rate")
    delta = 1.0 / check_step(reference_fps, "reference_fps")
    passes = (1 if mode == "spec" else 8) if collision_passes is None else int(collision_passes)
    if not 1 <= passes <= 100:
        raise InvalidInputError(f"collision_passes must be in [1, 100], got {collision_passes!r}")
    src, ts, _ = _make_source(springs, source, times, interpolation)
    drag = springs.drag_force
    pre = float(preroll)
    if not (math.isfinite(pre) and 0.0 <= pre <= 3600.0):
        raise InvalidInputError(f"preroll must be between 0 and 3600 seconds, got {preroll!r}")
    if mode == "spec":
        dt0 = float(ts[1] - ts[0]) if ts.size > 1 else delta
        n_pre = math.ceil(pre / dt0 - 1e-9) if pre > 0 else 0
        step_times = np.concatenate([ts[0] - dt0 * np.arange(n_pre, 0, -1), ts])
        coef = 1.0 - drag
        scale = np.concatenate([[0.0], np.diff(step_times)])[:, None] * np.ones_like(drag)  # (S, K)
    else:
        n_pre = math.ceil(pre / h - 1e-9) if pre > 0 else 0
        n_grid = math.ceil((ts[-1] - ts[0]) / h - 1e-9)
        step_times = ts[0] + h * np.arange(-n_pre, n_grid + 1)
        coef = (1.0 - drag) ** (h / delta)
        with np.errstate(divide="ignore", invalid="ignore"):
            gain = np.where(drag > 0, h * (1.0 - coef) / np.where(drag > 0, drag, 1.0), h * h / delta)
        scale = np.broadcast_to(gain, (step_times.size, drag.size)).copy()
        scale[0] = 0.0
    swing, tails = _run(springs, src, step_times, float(ts[0]), coef, scale, rest, passes, backend)
    if mode == "substep":
        swing, tails = _resample(ts, step_times, h, swing, tails)
    else:
        swing, tails = swing[..., n_pre:, :, :], tails[..., n_pre:, :, :]
    rot = _joint_rotations(springs, src, ts, swing, rest)
    if not (np.isfinite(swing).all() and np.isfinite(tails).all()):
        raise SimulationDivergedError("spring bones: the state is not finite (check the source transforms)")
    return SpringResult(springs, ts, swing, rot, tails, mode, {"rate": rate if mode == "substep" else None,
                                                               "reference_fps": reference_fps, "rest": rest})


def _needed_bones(springs: SpringBones, rest: str) -> tuple[IntArray, dict[str, IntArray]]:
    """Bones whose animated transforms the simulation reads, and where each role sits in that list."""
    sk = springs.skeleton
    roles = {"anchor": springs.anchor_bone, "collider": springs.collider_bone,
             "center": np.where(springs.center_bone >= 0, springs.center_bone, springs.anchor_bone)}
    if rest == "animated":
        prev_bone = np.where(springs.joint_prev >= 0, springs.joint_bone[np.maximum(springs.joint_prev, 0)],
                             springs.anchor_bone[springs.joint_chain])
        roles["joint"] = springs.joint_bone
        roles["prev"] = prev_bone
        roles["parent"] = np.asarray(sk.parents)[springs.joint_bone]
    allb = np.unique(np.concatenate([v for v in roles.values()]))
    where = {k: np.searchsorted(allb, v) for k, v in roles.items()}
    return allb.astype(np.int64), where


def _run(springs: SpringBones, src: Any, step_times: Array, t_first: float, coef: Array, scale: Array, rest: str,
         passes: int, backend: str | None) -> tuple[Array, Array]:
    """Step the springs at ``step_times`` (step 0 = rest; the source is held at ``t_first`` before it); returns
    swing (..., S, K, 4) and tails (..., S, K, 3)."""
    bones, where = _needed_bones(springs, rest)
    K = springs.n_joints
    S = step_times.size
    state: dict[str, Any] = {}
    out_s: list[Array] = []
    out_t: list[Array] = []
    has_center = springs.center_bone >= 0
    for a in range(0, S, _CHUNK):
        tt = step_times[a:a + _CHUNK]
        w = src(np.maximum(tt, t_first), bones)  # (..., T, n, 4, 4)
        batch = w.shape[:-4]
        nb = math.prod(batch)
        w = w.reshape(nb, tt.size, *w.shape[-3:])
        anchor = w[:, :, where["anchor"]]
        col = w[:, :, where["collider"]]
        center = np.where(has_center[None, None, :, None, None], w[:, :, where["center"]], np.eye(4))
        if rest == "animated":
            local = np.linalg.inv(w[:, :, where["prev"]]) @ w[:, :, where["joint"]]
        else:
            local = np.broadcast_to(springs.rest_local, (1, 1, K, 4, 4))
        work = tt.size * (len(springs._levels) * _LEVEL_US + nb * K * _JOINT_US)
        choice = _backend.choose(SPRING_KERNEL, work, backend)
        sw, tl = _steps(springs, anchor, local, col, center, has_center, coef, scale[a:a + _CHUNK], passes, state,
                        a == 0, choice)
        out_s.append(sw.reshape(*batch, tt.size, K, 4))
        out_t.append(tl.reshape(*batch, tt.size, K, 3))
    return np.concatenate(out_s, axis=-3), np.concatenate(out_t, axis=-3)


def _steps(springs: SpringBones, anchor: Array, local: Array, col: Array, center: Array, has_center: Any,
           coef: Array, scale: Array, passes: int, state: dict[str, Any], first: bool, choice: str
           ) -> tuple[Array, Array]:
    """Run ``T`` steps for a batch ``B``: anchor (B, T, C, 4, 4), local (B|1, T|1, K, 4, 4), col (B, T, M, 4, 4),
    center (B, T, C, 4, 4); ``state`` carries cur / prev tails (B, K, 3) in centre space between chunks."""
    B, T = anchor.shape[:2]
    K = springs.n_joints
    if first:
        state["cur"] = np.zeros((B, K, 3))
        state["prev"] = np.zeros((B, K, 3))
    if choice == "numba":
        from ._spring_numba import spring_steps

        swing = np.empty((B, T, K, 4))
        tails = np.empty((B, T, K, 3))
        spring_steps(np.ascontiguousarray(anchor), np.ascontiguousarray(local), np.ascontiguousarray(col),
                     np.ascontiguousarray(center), springs.joint_chain, springs.joint_prev, springs.bone_axis,
                     springs.length, springs.stiffness, springs.gravity_power, springs.gravity_dir,
                     springs.hit_radius, np.ascontiguousarray(coef), np.ascontiguousarray(scale),
                     springs.collider_mask, springs.collider_kind, springs.collider_offset, springs.collider_tail,
                     springs.collider_radius, passes, first, state["cur"], state["prev"], swing, tails)
        return swing, tails
    swing = np.zeros((B, T, K, 4))
    tails = np.zeros((B, T, K, 3))
    cur, prev = state["cur"], state["prev"]
    world_j = np.zeros((B, K, 4, 4))
    axis = springs.bone_axis
    length = springs.length
    # colliders any joint of each level tests (keyed by the level's first joint)
    used = {int(lv[0]): [m for m in range(len(springs.colliders)) if springs.collider_mask[lv, m].any()]
            for lv in springs._levels}
    for s in range(T):
        init = first and s == 0
        cw = col[:, s]  # (B, M, 4, 4)
        heads = np.einsum("bmij,mj->bmi", cw[..., :3, :3], springs.collider_offset) + cw[..., :3, 3]
        ends = np.einsum("bmij,mj->bmi", cw[..., :3, :3], springs.collider_tail) + cw[..., :3, 3]
        for lv in springs._levels:
            ch = springs.joint_chain[lv]
            pj = springs.joint_prev[lv]
            parent = anchor[:, s, ch] if pj[0] < 0 else world_j[:, pj]
            loc = local[:, s if local.shape[1] > 1 else 0][:, lv]
            wr = parent @ loc  # (B, n, 4, 4) the bone's rest frame now
            pos = wr[..., :3, 3]
            rot = wr[..., :3, :3]
            axis_w = np.einsum("bnij,nj->bni", rot, axis[lv])
            mc = center[:, s, ch]  # (B, n, 4, 4)
            rc = mc[..., :3, :3]
            if init:
                nxt = pos + axis_w * length[lv][:, None]
                cur_c = np.einsum("bnji,bnj->bni", rc, nxt - mc[..., :3, 3])
                cur[:, lv] = cur_c
                prev[:, lv] = cur_c
                swing[:, s, lv] = (0.0, 0.0, 0.0, 1.0)
                tails[:, s, lv] = nxt
                world_j[:, lv] = wr
                continue
            cur_w = np.einsum("bnij,bnj->bni", rc, cur[:, lv]) + mc[..., :3, 3]
            inertia = np.einsum("bnij,bnj->bni", rc, cur[:, lv] - prev[:, lv])
            force = (springs.stiffness[lv][:, None] * axis_w
                     + (springs.gravity_power[lv][:, None] * springs.gravity_dir[lv])[None])
            nxt = cur_w + coef[lv][:, None] * inertia + scale[s, lv][:, None] * force
            nxt = _on_sphere(nxt, pos, length[lv], axis_w)
            for _ in range(passes if len(used[lv[0]]) else 0):
                pushed = False
                for m in used[lv[0]]:
                    hit = springs.collider_mask[lv, m]
                    direction, dist = _collide(int(springs.collider_kind[m]), float(springs.collider_radius[m]),
                                               heads[:, m], ends[:, m], nxt, springs.hit_radius[lv])
                    push = (dist < 0.0) & hit[None, :]
                    if push.any():
                        pushed = True
                        moved = nxt - direction * dist[..., None]
                        moved = _on_sphere(moved, pos, length[lv], axis_w)
                        nxt = np.where(push[..., None], moved, nxt)
                if not pushed:  # nothing moved: further passes would not either
                    break
            prev[:, lv] = cur[:, lv]
            cur[:, lv] = np.einsum("bnji,bnj->bni", rc, nxt - mc[..., :3, 3])
            to = np.einsum("bnji,bnj->bni", rot, nxt - pos)
            q = quat_from_two_vectors(np.broadcast_to(axis[lv], to.shape), to)
            swing[:, s, lv] = q
            tails[:, s, lv] = nxt
            wj = np.array(wr)
            wj[..., :3, :3] = rot @ matrix_from_quat(q)
            world_j[:, lv] = wj
    return swing, tails


def _on_sphere(p: Array, center: Array, radius: Array, fallback: Array) -> Array:
    """``center + radius * normalize(p - center)`` (along ``fallback`` when ``p`` is at the centre)."""
    d = p - center
    n = np.sqrt(np.sum(d * d, axis=-1, keepdims=True))
    unit = np.where(n > 1e-12, d / np.where(n > 1e-12, n, 1.0), fallback)
    result: Array = center + unit * radius[..., None]
    return result


def _collide(kind: int, radius: float, head: Array, tail: Array, p: Array, hit_radius: Array
             ) -> tuple[Array, Array]:
    """Push direction (B, n, 3) and signed distance (B, n) of tails ``p`` (B, n, 3) to one collider whose
    sphere centre / capsule head and capsule end are ``head``, ``tail`` (B, 3) (the spec's shape tests)."""
    d = p - head[:, None]
    if kind == 1:
        seg = (tail - head)[:, None]
        len2 = np.sum(seg * seg, axis=-1)
        dot = np.sum(seg * d, axis=-1)
        u = np.where(dot <= 0.0, 0.0, np.where(len2 <= dot, 1.0, dot / np.where(len2 > 0, len2, 1.0)))
        d = d - u[..., None] * seg
    dist_c = np.sqrt(np.sum(d * d, axis=-1))
    dist = dist_c - hit_radius[None, :] - radius
    direction = d / np.where(dist_c > 0, dist_c, np.inf)[..., None]
    return direction, dist


def _resample(ts: Array, grid: Array, h: float, swing: Array, tails: Array) -> tuple[Array, Array]:
    """States at output times ``ts`` from the sub-step grid (exact at grid times, slerp / lerp between)."""
    u = (ts - grid[0]) / h
    k0 = np.clip(np.floor(u + 1e-9).astype(np.int64), 0, grid.size - 1)
    frac = np.clip(u - k0, 0.0, 1.0)
    frac = np.where(frac < 1e-9, 0.0, frac)
    k1 = np.minimum(k0 + 1, grid.size - 1)
    sw = swing[..., k0, :, :]
    tl = tails[..., k0, :, :]
    between = np.flatnonzero(frac > 0)
    if between.size:  # frames between two sub-steps: slerp the swing, lerp the tail
        a, b = k0[between], k1[between]
        f = np.broadcast_to(frac[between][:, None], sw[..., between, :, 0].shape)
        sw[..., between, :, :] = quat_slerp(swing[..., a, :, :], swing[..., b, :, :], f)
        tl[..., between, :, :] += frac[between][:, None, None] * (tails[..., b, :, :] - tails[..., a, :, :])
    return sw, tl


def _joint_rotations(springs: SpringBones, src: Any, ts: Array, swing: Array, rest: str) -> Array:
    """Joint quaternions as FK applies them: ``R_joint = A^T R_rest^T (R_local0 S) A`` per spring bone (with
    ``R_local0 = R_rest`` for ``rest="bind"``), as quaternion products."""
    sk = springs.skeleton
    j = springs.joint_bone
    qa = quat_from_matrix(np.asarray(sk.axes)[j])  # (K, 4)
    if rest == "animated":
        bones, where = _needed_bones(springs, rest)
        w = src(ts, bones)
        loc = np.linalg.inv(w[..., where["parent"], :, :]) @ w[..., where["joint"], :, :]
        q_rest = quat_normalize(np.asarray(sk.rest_rotations)[j])
        r = quat_multiply(quat_conjugate(q_rest), quat_multiply(quat_from_matrix(loc[..., :3, :3]), swing))
    else:
        r = swing
    if not np.allclose(qa, [0.0, 0.0, 0.0, 1.0], atol=0.0, rtol=0.0):
        r = quat_multiply(quat_conjugate(qa), quat_multiply(r, qa))
    return quat_normalize(r)
