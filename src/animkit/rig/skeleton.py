"""The static rig: :class:`Skeleton` (bones, hierarchy, rest frames, joint kinds, limits, capsule radii).

A skeleton is an immutable description; poses are plain arrays handled by :mod:`animkit.rig.fk`.

Model (per joint ``j``, stored parents-before-children, ``parents[j] < j``, ``-1`` for roots, several roots allowed):

* ``offsets[j]`` -- joint origin in the parent's bone frame (lecture rig: the parent's ``extent``; roots: ``base``;
  BVH: ``OFFSET``).
* ``extents[j]`` -- the bone's tip in its own frame (lecture ``extent``; BVH: End Site or first child's offset).
* ``axes[j]`` -- 3x3, columns are the rotation axes x, y, z of the joint in the bone's rest frame.  Lecture rig:
  computed from extent and roll exactly as Scotty3D (:func:`lecture_axes`); BVH / glTF: identity.
* ``rest_rotations[j]`` -- quaternion (x, y, z, w) applied before the joint rotation (glTF rest pose).
* ``joint_kinds[j]`` -- ``"ball"``, ``"hinge"``, ``"piston"``, ``"fixed"`` or ``"free"`` (a root with animated
  translation and rotation; rotates like a ball).
* ``euler_orders[j]`` -- order of a ball joint's Euler angles, product left to right (``"ZYX"`` = Rz Ry Rx, the
  lecture's; BVH: as listed by CHANNELS).  Any of the 12 orders: the six Tait-Bryan ones store the pose
  axis-indexed ``(x, y, z)``; the six proper Euler ones (``"ZXZ"``, ...) store it in sequence order
  ``(a0, a1, a2)`` for ``R_Z(a0) R_X(a1) R_Z(a2)`` (see :func:`euler_angle_index`).
* ``joint_axis[j]`` -- unit axis of a hinge (rotation) or piston (translation), in the joint's ``axes`` frame.
* ``lower``/``upper`` (J, 3) -- per-DoF limits (radians; pistons: length), ``-inf``/``+inf`` when unlimited.
* ``radii[j]`` -- capsule radius for automatic skin weights.
* ``dof_mask`` (J, 3) -- which pose components are free (the active DoFs of :attr:`Skeleton.dofs`, which FK
  and IK use; :meth:`Skeleton.flatten_pose` lists them as a flat vector).

Bone-to-parent transform: ``T(offset + translation) R_rest A R_joint A^T`` (lecture rig:
``T(parent extent) Rz Ry Rx`` about the bone's axes).
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import AnimkitWarning, InvalidInputError
from ..transforms.euler import EULER_ORDERS
from .dofs import DofModel

__all__ = [
    "ALL_EULER_ORDERS",
    "JOINT_KINDS",
    "LECTURE_BONE_KEYS",
    "PROPER_EULER_ORDERS",
    "BoneOptionError",
    "Skeleton",
    "check_bone_options",
    "euler_angle_index",
    "lecture_axes",
]

JOINT_KINDS = ("ball", "hinge", "piston", "fixed", "free")
PROPER_EULER_ORDERS = ("XYX", "XZX", "YXY", "YZY", "ZXZ", "ZYZ")
ALL_EULER_ORDERS = EULER_ORDERS + PROPER_EULER_ORDERS


def euler_angle_index(order: str) -> tuple[int, int, int]:
    """Which pose component holds the angle of each factor of ``order`` (product left to right).

    Tait-Bryan orders store angles by axis: ``"ZXY"`` -> (2, 0, 1).  Proper Euler orders store them in
    sequence order: ``"ZXZ"`` -> (0, 1, 2).
    """
    o = order.upper()
    if len(set(o)) == 3:
        return ("XYZ".index(o[0]), "XYZ".index(o[1]), "XYZ".index(o[2]))
    return (0, 1, 2)

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]

LECTURE_BONE_KEYS = ("name", "parent", "extent", "roll", "radius", "joint", "axis", "limits")


class BoneOptionError(InvalidInputError):
    """A lecture bone description uses an option its joint kind cannot use; ``key`` names it (``"axis"``,
    ``"limits"`` or ``"limits/z"``), so a file reader can point at the offending field."""

    def __init__(self, message: str, key: str) -> None:
        super().__init__(message)
        self.key = key


def check_bone_options(kind: str, bone: Mapping[str, Any], label: str = "bone") -> None:
    """Reject every option of a lecture bone description that its joint kind cannot use.

    One rule for :meth:`Skeleton.from_lecture` and the JSON rig reader (:mod:`animkit.io.rigjson`):

    * ``axis`` is for hinge and piston joints only;
    * ``limits`` of a ball (or free) joint is a mapping ``{"x": (lo, hi), "y": ..., "z": ...}``;
    * a hinge or piston has one DoF: ``limits`` is ``(lo, hi)`` or ``{"x": (lo, hi)}`` (its single value is pose
      component x, whatever its ``axis``), so ``{"z": ...}`` is an error, not a limit on a slot FK never reads;
    * a fixed joint takes neither ``axis`` nor ``limits``.

    Only the structure is checked here (values are the caller's: radians in code, degrees in JSON).

    Raises
    ------
    BoneOptionError
        Naming ``label``, the option and what the kind takes.
    """
    if "axis" in bone and kind not in ("hinge", "piston"):
        raise BoneOptionError(f"{label}: axis is only for hinge and piston joints, not {kind}", "axis")
    if "limits" not in bone or bone["limits"] is None:
        return
    lim = bone["limits"]
    if kind == "fixed":
        raise BoneOptionError(f"{label}: a fixed joint has no degree of freedom to limit", "limits")
    if isinstance(lim, Mapping):
        for key in lim:
            if key not in ("x", "y", "z"):
                raise BoneOptionError(f"{label}: limits keys must be x, y, z, got {key!r}", f"limits/{key}")
            if kind in ("hinge", "piston") and key != "x":
                raise BoneOptionError(
                    f"{label}: a {kind} has one DoF (pose component x, whatever its axis): give its limits as "
                    f"[lo, hi] or {{'x': [lo, hi]}}, not {key!r}", f"limits/{key}")
        return
    if kind in ("ball", "free") and isinstance(lim, (Sequence, np.ndarray)) and not isinstance(lim, str):
        raise BoneOptionError(f"{label}: a [lower, upper] limit is for hinge / piston; {kind} joints use "
                              "{x, y, z}", "limits")


def _ro(a: np.ndarray) -> np.ndarray:
    a = np.array(a, copy=True)
    a.setflags(write=False)
    return a


def lecture_axes(extent: ArrayLike, roll: ArrayLike = 0.0) -> Array:
    """Rotation axes (..., 3, 3) of lecture bones (columns x, y, z), exactly as Scotty3D computes them.

    y = normalize(extent) (or (0, 1, 0) when the extent is ~0); x = e_x with its y component removed,
    normalized (e_z when that vanishes, i.e. the extent is parallel to e_x); z = x cross y; then x and z are
    rotated by ``roll`` (radians) about y.

    Parameters
    ----------
    extent : array_like (..., 3)
        Bone vectors, base to tip.
    roll : array_like (...)
        Roll angles in radians.
    """
    e = np.asarray(extent, dtype=float)
    r = np.asarray(roll, dtype=float)
    n = np.linalg.norm(e, axis=-1, keepdims=True)
    y = np.where(n > 1e-12, e / np.where(n > 1e-12, n, 1.0), np.array([0.0, 1.0, 0.0]))
    ex = np.array([1.0, 0.0, 0.0])
    ez = np.array([0.0, 0.0, 1.0])
    x = ex - y[..., :1] * y
    xn = np.linalg.norm(x, axis=-1, keepdims=True)
    x_alt = ez - y[..., 2:3] * y
    x = np.where(xn > 1e-6, x, x_alt)
    x = x / np.linalg.norm(x, axis=-1, keepdims=True)
    z = np.cross(x, y)
    c, s = np.cos(r)[..., None], np.sin(r)[..., None]
    # rotation about y by roll: x -> c x - s z, z -> s x + c z (right-handed, x cross y = z)
    x2 = c * x - s * z
    z2 = s * x + c * z
    return np.stack(np.broadcast_arrays(x2, y, z2), axis=-1)


def _depths(parents: np.ndarray) -> np.ndarray:
    d = np.zeros(len(parents), dtype=np.int64)
    for j, p in enumerate(parents):
        if p >= 0:
            d[j] = d[p] + 1
    return d


@dataclass(frozen=True, eq=False)
class Skeleton:
    """An immutable rig: names, hierarchy, rest frames, joint kinds, limits and capsule radii.

    Build one with :meth:`from_arrays` (validated, all but ``names``/``parents`` optional) or
    :meth:`from_lecture` (the lecture / Scotty3D rig description).  See the module docstring for each field.
    All arrays are read-only.  Two skeletons compare equal with :meth:`same_as`.
    """

    names: tuple[str, ...]
    parents: IntArray
    offsets: Array
    extents: Array
    axes: Array
    rest_rotations: Array
    joint_kinds: tuple[str, ...]
    euler_orders: tuple[str, ...]
    joint_axis: Array
    lower: Array
    upper: Array
    radii: Array
    dof_mask: NDArray[np.bool_]
    rolls: Array = field(default_factory=lambda: np.zeros(0))

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_arrays(
        cls,
        names: Sequence[str],
        parents: ArrayLike,
        offsets: ArrayLike | None = None,
        extents: ArrayLike | None = None,
        *,
        axes: ArrayLike | None = None,
        rest_rotations: ArrayLike | None = None,
        joint_kinds: Sequence[str] | str = "ball",
        euler_orders: Sequence[str] | str = "ZYX",
        joint_axis: ArrayLike | None = None,
        lower: ArrayLike | None = None,
        upper: ArrayLike | None = None,
        radii: ArrayLike | float = 0.5,
        dof_mask: ArrayLike | None = None,
        rolls: ArrayLike | None = None,
    ) -> Skeleton:
        """Validated constructor.

        Parameters
        ----------
        names : sequence of str (J,)
            Unique joint names.
        parents : array_like of int (J,)
            ``parents[j] < j`` or -1 for a root.
        offsets : (J, 3), optional
            Joint origin in the parent's bone frame (default 0).
        extents : (J, 3), optional
            Bone tip in its own frame (default: the first child's offset, or 0 for leaves).
        axes : (J, 3, 3), optional
            Rotation axes (columns) per joint; default identity.
        rest_rotations : (J, 4), optional
            Rest quaternions (x, y, z, w); default identity.
        joint_kinds : str or sequence of str
            One of ``JOINT_KINDS`` per joint (a single string applies to all).
        euler_orders : str or sequence of str
            Euler order per joint (``"ZYX"`` = Rz Ry Rx; any of ``ALL_EULER_ORDERS``).
        joint_axis : (J, 3), optional
            Hinge / piston axis in the ``axes`` frame; default x = (1, 0, 0).  Normalized.
        lower, upper : (J, 3), optional
            Limits per pose component (radians, or length for pistons); default unlimited.
        radii : float or (J,)
            Capsule radii (default 0.5 as in Scotty3D).
        dof_mask : (J, 3) bool, optional
            Active pose components; default from the kinds (ball/free 3, hinge/piston 1, fixed 0).
        rolls : (J,), optional
            Lecture roll angles (radians), kept for writing JSON rigs back; default 0.
        """
        names_t = tuple(str(n) for n in names)
        J = len(names_t)
        if len(set(names_t)) != J:
            seen: set[str] = set()
            dup = next(n for n in names_t if n in seen or seen.add(n))  # type: ignore[func-returns-value]
            raise InvalidInputError(f"names must be unique; {dup!r} appears twice")
        try:
            par = np.asarray(parents, dtype=np.int64).reshape(-1)
        except (TypeError, ValueError) as err:
            raise InvalidInputError(f"parents must be integers, got {parents!r}") from err
        if par.shape != (J,):
            raise InvalidInputError(f"parents must have shape ({J},) to match names, got {par.shape}")
        for j, p in enumerate(par):
            if p < -1 or p >= j:
                raise InvalidInputError(
                    f"parents[{j}]={int(p)} for {names_t[j]!r}: a parent must be listed before its child "
                    f"(-1 <= parent < {j})")

        def arr(name: str, v: ArrayLike | None, shape: tuple[int, ...], default: Any) -> Array:
            if v is None:
                out = np.empty(shape)
                out[...] = default
                return out
            a = np.asarray(v, dtype=float)
            try:
                a = np.broadcast_to(a, shape).astype(float)
            except ValueError as err:
                raise InvalidInputError(f"{name} must have shape {shape}, got {a.shape}") from err
            return a

        off = arr("offsets", offsets, (J, 3), 0.0)
        if not np.isfinite(off).all():
            raise InvalidInputError("offsets must be finite")
        if extents is None:
            ext = np.zeros((J, 3))
            for j in range(J - 1, -1, -1):
                p = par[j]
                if p >= 0:
                    ext[p] = off[j]  # ends as the first child's offset (reverse scan)
        else:
            ext = arr("extents", extents, (J, 3), 0.0)
        if not np.isfinite(ext).all():
            raise InvalidInputError("extents must be finite")
        ax = arr("axes", axes, (J, 3, 3), np.eye(3))
        if not np.allclose(ax @ np.swapaxes(ax, -1, -2), np.eye(3), atol=1e-6) or not np.allclose(
                np.linalg.det(ax), 1.0, atol=1e-6):
            raise InvalidInputError("axes must be rotation matrices (orthonormal columns, det +1)")
        rr = arr("rest_rotations", rest_rotations, (J, 4), np.array([0.0, 0.0, 0.0, 1.0]))
        nrm = np.linalg.norm(rr, axis=-1, keepdims=True)
        if not np.isfinite(rr).all() or np.any(nrm < 1e-9):
            raise InvalidInputError("rest_rotations must be finite non-zero quaternions (x, y, z, w)")
        rr = rr / nrm

        kinds = (joint_kinds,) * J if isinstance(joint_kinds, str) else tuple(joint_kinds)
        if len(kinds) != J:
            raise InvalidInputError(f"joint_kinds must have {J} entries, got {len(kinds)}")
        for j, k in enumerate(kinds):
            if k not in JOINT_KINDS:
                raise InvalidInputError(f"joint_kinds[{j}] must be one of {', '.join(JOINT_KINDS)}, got {k!r}")
        orders = (euler_orders,) * J if isinstance(euler_orders, str) else tuple(euler_orders)
        if len(orders) != J:
            raise InvalidInputError(f"euler_orders must have {J} entries, got {len(orders)}")
        orders = tuple(o.upper() for o in orders)
        for j, o in enumerate(orders):
            if o not in ALL_EULER_ORDERS:
                raise InvalidInputError(
                    f"euler_orders[{j}] must be one of {', '.join(ALL_EULER_ORDERS)}, got {o!r}")
        jax = arr("joint_axis", joint_axis, (J, 3), np.array([1.0, 0.0, 0.0]))
        jn = np.linalg.norm(jax, axis=-1, keepdims=True)
        if not np.isfinite(jax).all() or np.any(jn < 1e-12):
            raise InvalidInputError("joint_axis must be finite non-zero vectors")
        jax = jax / jn
        lo = arr("lower", lower, (J, 3), -np.inf)
        hi = arr("upper", upper, (J, 3), np.inf)
        if np.isnan(lo).any() or np.isnan(hi).any():
            raise InvalidInputError("lower/upper limits must not be NaN")
        bad = np.argwhere(lo > hi)
        if bad.size:
            j, k = bad[0]
            raise InvalidInputError(
                f"limits of {names_t[j]!r} component {'xyz'[k]}: lower {lo[j, k]} > upper {hi[j, k]}")
        rad = arr("radii", np.asarray(radii, dtype=float), (J,), 0.5)
        if not np.isfinite(rad).all() or np.any(rad < 0):
            raise InvalidInputError("radii must be finite and >= 0")
        if dof_mask is None:
            mask = np.zeros((J, 3), dtype=bool)
            for j, k in enumerate(kinds):
                if k in ("ball", "free"):
                    mask[j] = True
                elif k in ("hinge", "piston"):
                    mask[j, 0] = True
        else:
            mask = np.broadcast_to(np.asarray(dof_mask, dtype=bool), (J, 3)).copy()
        rl = arr("rolls", rolls, (J,), 0.0)
        return cls(names_t, _ro(par), _ro(off), _ro(ext), _ro(ax), _ro(rr), kinds, orders, _ro(jax), _ro(lo),
                   _ro(hi), _ro(rad), _ro(mask), _ro(rl))

    @classmethod
    def from_lecture(
        cls,
        bones: Sequence[dict[str, Any]],
        base: ArrayLike = (0.0, 0.0, 0.0),
    ) -> Skeleton:
        """The lecture / Scotty3D rig from bone descriptions (radians).

        Parameters
        ----------
        bones : sequence of dict
            Parents first.  Keys: ``name`` (str), ``parent`` (name, index or None), ``extent`` (3,), optional
            ``roll`` (radians, default 0), ``radius`` (default 0.5), ``joint`` (ball / hinge / piston / fixed,
            default ball), ``axis`` (hinge / piston: ``"x"``, ``"y"``, ``"z"`` or a 3-vector in the bone's axes
            frame; default x), ``limits`` (ball: ``{"x": (lo, hi), ...}`` in radians; hinge / piston: ``(lo, hi)``
            or ``{"x": (lo, hi)}``).  An option the joint kind cannot use is an error
            (:func:`check_bone_options`); an unknown key warns (:class:`~animkit.errors.AnimkitWarning`).
        base : array_like (3,)
            Where every root starts (its offset).

        Notes
        -----
        Offsets are the parent's extent (roots: ``base``); axes follow :func:`lecture_axes`; euler order ZYX.
        """
        b = np.asarray(base, dtype=float)
        if b.shape != (3,) or not np.isfinite(b).all():
            raise InvalidInputError(f"base must be 3 finite numbers, got {base!r}")
        names: list[str] = []
        index: dict[str, int] = {}
        parents: list[int] = []
        extents, rolls, radii, kinds, axis_v = [], [], [], [], []
        J = len(bones)
        lo = np.full((J, 3), -np.inf)
        hi = np.full((J, 3), np.inf)
        for j, bone in enumerate(bones):
            name = str(bone.get("name", f"bone{j}"))
            p = bone.get("parent")
            if p is None:
                pi = -1
            elif isinstance(p, str):
                if p not in index:
                    raise InvalidInputError(
                        f"bones[{j}] ({name!r}): parent {p!r} is not a bone listed before it")
                pi = index[p]
            else:
                pi = int(p)
            index[name] = j
            names.append(name)
            parents.append(pi)
            ext = np.asarray(bone.get("extent", (0.0, 1.0, 0.0)), dtype=float)
            if ext.shape != (3,):
                raise InvalidInputError(f"bones[{j}] ({name!r}): extent must have 3 numbers, got {ext.shape}")
            extents.append(ext)
            rolls.append(float(bone.get("roll", 0.0)))
            radii.append(float(bone.get("radius", 0.5)))
            kind = str(bone.get("joint", "ball"))
            if kind not in JOINT_KINDS:
                raise InvalidInputError(f"bones[{j}] ({name!r}): joint must be one of {', '.join(JOINT_KINDS)}, "
                                        f"got {kind!r}")
            unknown = [k for k in bone if k not in LECTURE_BONE_KEYS]
            if unknown:
                warnings.warn(f"bones[{j}] ({name!r}): unknown key(s) {unknown} ignored", AnimkitWarning,
                              stacklevel=2)
            check_bone_options(kind, bone, f"bones[{j}] ({name!r})")
            kinds.append(kind)
            ax = bone.get("axis", "x")
            if isinstance(ax, str):
                if ax.lower() not in ("x", "y", "z"):
                    raise InvalidInputError(f"bones[{j}] ({name!r}): axis must be x, y, z or a vector, got {ax!r}")
                v = np.zeros(3)
                v["xyz".index(ax.lower())] = 1.0
            else:
                v = np.asarray(ax, dtype=float)
            axis_v.append(v)
            lim = bone.get("limits")
            if lim is not None:
                items = lim.items() if isinstance(lim, Mapping) else [("x", lim)]
                for key, rng in items:
                    try:
                        lo_v, hi_v = (float(v) for v in rng)
                    except (TypeError, ValueError) as err:
                        raise InvalidInputError(
                            f"bones[{j}] ({name!r}): limits[{key!r}] must be two numbers (lo, hi), got {rng!r}"
                        ) from err
                    k = "xyz".index(key)
                    lo[j, k], hi[j, k] = lo_v, hi_v
        ext_a = np.asarray(extents, dtype=float).reshape(J, 3)
        par_a = np.asarray(parents, dtype=np.int64)
        offsets = np.empty((J, 3))
        for j in range(J):
            p = par_a[j]
            if p >= j:
                raise InvalidInputError(f"bones[{j}] ({names[j]!r}): parent index {p} must be < {j}")
            offsets[j] = b if p < 0 else ext_a[p]
        roll_a = np.asarray(rolls, dtype=float)
        axes = lecture_axes(ext_a, roll_a) if J else np.zeros((0, 3, 3))
        return cls.from_arrays(names, par_a, offsets, ext_a, axes=axes, joint_kinds=kinds, euler_orders="ZYX",
                               joint_axis=np.asarray(axis_v).reshape(J, 3) if J else None, lower=lo, upper=hi,
                               radii=np.asarray(radii), rolls=roll_a)

    # ------------------------------------------------------------------ queries
    @property
    def n_bones(self) -> int:
        """Number of joints / bones J."""
        return len(self.names)

    @property
    def n_joints(self) -> int:
        """Alias of :attr:`n_bones`."""
        return len(self.names)

    @property
    def bone_length(self) -> Array:
        """Length of each bone's extent (J,)."""
        result: Array = np.linalg.norm(self.extents, axis=-1)
        return result

    @cached_property
    def children(self) -> tuple[tuple[int, ...], ...]:
        """Child indices of every joint, in index order."""
        out: list[list[int]] = [[] for _ in self.names]
        for j, p in enumerate(self.parents):
            if p >= 0:
                out[p].append(j)
        return tuple(tuple(c) for c in out)

    @cached_property
    def roots(self) -> tuple[int, ...]:
        """Indices of the root joints."""
        return tuple(int(j) for j in np.flatnonzero(self.parents < 0))

    @cached_property
    def depths(self) -> IntArray:
        """Depth of each joint (roots 0)."""
        d = _depths(np.asarray(self.parents))
        d.setflags(write=False)
        return d

    @cached_property
    def _name_index(self) -> dict[str, int]:
        return {n: j for j, n in enumerate(self.names)}

    def index(self, name: str) -> int:
        """Index of the joint called ``name``; :class:`InvalidInputError` listing close names when unknown."""
        try:
            return self._name_index[name]
        except KeyError:
            import difflib

            close = difflib.get_close_matches(name, self.names, n=3)
            hint = f"; did you mean {', '.join(map(repr, close))}?" if close else ""
            raise InvalidInputError(f"no joint named {name!r} in the skeleton{hint}") from None

    def chain(self, bone: int | str) -> tuple[int, ...]:
        """Joint indices from ``bone`` up to its root (``bone`` first)."""
        j = self.index(bone) if isinstance(bone, str) else int(bone)
        out = []
        while j >= 0:
            out.append(j)
            j = int(self.parents[j])
        return tuple(out)

    def same_as(self, other: Skeleton, atol: float = 1e-12) -> bool:
        """True when both skeletons hold the same names, hierarchy, kinds and (to ``atol``) arrays."""
        if self.names != other.names or self.joint_kinds != other.joint_kinds:
            return False
        if self.euler_orders != other.euler_orders or not np.array_equal(self.parents, other.parents):
            return False
        for f in ("offsets", "extents", "axes", "rest_rotations", "joint_axis", "radii"):
            if not np.allclose(getattr(self, f), getattr(other, f), atol=atol):
                return False
        return bool(np.array_equal(self.lower, other.lower) and np.array_equal(self.upper, other.upper)
                    and np.array_equal(self.dof_mask, other.dof_mask))

    # ------------------------------------------------------------------ poses
    def zero_pose(self, batch: tuple[int, ...] = ()) -> Array:
        """The rest pose: zeros of shape ``batch + (J, 3)``."""
        return np.zeros((*batch, self.n_bones, 3))

    # The flat pose-DoF view below (flatten_pose, unflatten_pose, dof_names) is a thin view of :attr:`dofs`, the
    # one DoF model FK and IK use: its active pose entries (a free joint's translation is not a pose entry), in
    # pose order (joint-major, then component x, y, z) rather than the DoF model's product order.
    @property
    def n_dofs(self) -> int:
        """Number of active pose components (``dof_mask.sum()``; :attr:`dofs` also counts free translations)."""
        return int(self.dof_index[0].size)

    @cached_property
    def dof_index(self) -> tuple[IntArray, IntArray]:
        """(joint, component) index arrays of the active pose DoFs of :attr:`dofs`, in flat order (joint-major)."""
        d = self.dofs
        src = np.sort(d.source[d.active & (d.source < 3 * self.n_bones)])
        jj, kk = np.divmod(src, 3)
        jj.setflags(write=False)
        kk.setflags(write=False)
        return jj, kk

    def flatten_pose(self, pose: ArrayLike) -> Array:
        """Active DoFs of ``pose`` (..., J, 3) as a flat vector (..., n_dofs), joint-major."""
        p = np.asarray(pose, dtype=float)
        if p.shape[-2:] != (self.n_bones, 3):
            raise InvalidInputError(f"pose must have shape (..., {self.n_bones}, 3), got {p.shape}")
        jj, kk = self.dof_index
        return p[..., jj, kk]

    def unflatten_pose(self, flat: ArrayLike, base: ArrayLike | None = None) -> Array:
        """Inverse of :meth:`flatten_pose`: (..., n_dofs) -> (..., J, 3), inactive components from ``base`` or 0."""
        f = np.asarray(flat, dtype=float)
        if f.shape[-1:] != (self.n_dofs,):
            raise InvalidInputError(f"flat must have shape (..., {self.n_dofs}), got {f.shape}")
        if base is None:
            out = np.zeros((*f.shape[:-1], self.n_bones, 3))
        else:
            out = np.array(np.broadcast_to(np.asarray(base, dtype=float), (*f.shape[:-1], self.n_bones, 3)))
        jj, kk = self.dof_index
        out[..., jj, kk] = f
        return out

    def clamp_pose(self, pose: ArrayLike) -> Array:
        """``pose`` (..., J, 3) clipped to ``[lower, upper]``, with inactive components set to 0."""
        p = np.asarray(pose, dtype=float)
        if p.shape[-2:] != (self.n_bones, 3):
            raise InvalidInputError(f"pose must have shape (..., {self.n_bones}, 3), got {p.shape}")
        return np.where(self.dof_mask, np.clip(p, self.lower, self.upper), 0.0)

    @cached_property
    def dofs(self) -> DofModel:
        """The degree-of-freedom view (:class:`animkit.rig.dofs.DofModel`) that FK walks and IK solves for."""
        return DofModel.from_skeleton_arrays(
            names=self.names, parents=self.parents, offsets=self.offsets, extents=self.extents, axes=self.axes,
            rest_rotations=self.rest_rotations, joint_kinds=self.joint_kinds, euler_orders=self.euler_orders,
            angle_index=tuple(euler_angle_index(o) for o in self.euler_orders), joint_axis=self.joint_axis,
            lower=self.lower, upper=self.upper, dof_mask=self.dof_mask)

    def dof_names(self) -> list[str]:
        """Readable names of the flat DoFs, e.g. ``"elbow.x"``."""
        jj, kk = self.dof_index
        return [f"{self.names[j]}.{'xyz'[k]}" for j, k in zip(jj, kk)]

    def __repr__(self) -> str:
        return f"Skeleton({self.n_bones} joints, roots {[self.names[r] for r in self.roots]})"
