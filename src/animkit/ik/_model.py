"""Normalized IK handles, and the bone lookup the handle parser needs.

The rig's degree-of-freedom view (which joint components move, their axes and kinds) belongs to the rig:
:attr:`animkit.rig.Skeleton.dofs` (:class:`animkit.rig.dofs.DofModel`), cached on the frozen skeleton; the solvers
take its DoF vector ``q`` (..., D) and run the rig's forward kinematics on it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._shapes import as_float_array
from ..errors import InvalidInputError
from ..rig import Skeleton
from ..transforms import matrix_from_quat

__all__ = ["Handles", "bone_index", "make_handles", "require_skeleton"]

Array = NDArray[Any]


def require_skeleton(skeleton: Any) -> Skeleton:
    """``skeleton`` if it is an :class:`animkit.rig.Skeleton`, else an :class:`InvalidInputError`."""
    if not isinstance(skeleton, Skeleton):
        raise InvalidInputError(f"skeleton must be an animkit.rig.Skeleton, got {type(skeleton).__name__}")
    return skeleton


def bone_index(skeleton: Skeleton, bone: Any) -> int:
    """Index of a bone given by name or index (an :class:`InvalidInputError` lists the names otherwise)."""
    n = skeleton.n_bones
    if isinstance(bone, str):
        try:
            return skeleton.index(bone)  # a dict lookup on the frozen skeleton
        except InvalidInputError:
            shown = ", ".join(skeleton.names[:12]) + (" ..." if n > 12 else "")
            raise InvalidInputError(f"handle bone {bone!r} is not in the skeleton (bones: {shown})") from None
    if isinstance(bone, (int, np.integer)) and not isinstance(bone, bool):
        if not -n <= int(bone) < n:
            raise InvalidInputError(f"handle bone index {bone} out of range for {n} bones")
        return int(bone) % n
    raise InvalidInputError(f"handle bone must be a name or an index, got {type(bone).__name__}")


@dataclass(frozen=True, eq=False)
class Handles:
    """Normalized handles: H bones, targets (..., H, 3), per-handle weights, optional orientation targets.

    ``sw``/``sw_rot`` are the square roots of the position/orientation weights (residual row scales);
    ``rot_targets`` (..., H, 3, 3) is used where ``has_rot`` is True.
    """

    bones: NDArray[np.int64]
    targets: Array
    sw: Array
    has_rot: NDArray[np.bool_]
    rot_targets: Array
    sw_rot: Array

    @property
    def n(self) -> int:
        return int(self.bones.shape[0])


_EYE3 = np.eye(3)
_EYE3.setflags(write=False)


def _parse_target(name: str, value: Any) -> Array:
    arr = _quick_float(value)
    if arr is None or arr.shape[-1:] != (3,):
        arr = as_float_array(name, value, trailing=(3,))
    if float(np.abs(arr).max(initial=0.0)) > 1e150:
        raise InvalidInputError(f"{name} must be a finite point of reasonable size, got {arr.reshape(-1)[:3]!r}"
                                " (|value| > 1e150)")
    return arr


def _quick_float(value: Any) -> Array | None:
    """``value`` itself when it is already a finite float64 array (the common case, checked in one pass), else
    None (then :func:`animkit._shapes.as_float_array` converts it or names the bad entry)."""
    if isinstance(value, np.ndarray) and value.dtype == np.float64 and math.isfinite(value.sum()):
        return value
    return None


def make_handles(skeleton: Skeleton, handles: Any, *, name: str = "handles") -> Handles:
    """Normalize the ``handles`` argument of :func:`animkit.ik.solve`.

    Accepted forms: a mapping ``{bone: target}``, ``{bone: {"target": xyz, "weight": w, "orientation": R,
    "orientation_weight": wr}}`` or a sequence of ``(bone, target)`` / ``(bone, target, weight)`` tuples, where
    ``bone`` is a name or an index, ``target`` has shape (..., 3) (leading batch dims allowed) and
    ``orientation`` is a (..., 3, 3) rotation matrix or an (..., 4) quaternion (x, y, z, w) of the bone frame in
    rig-local space.  A weight of 0 disables the handle.
    """
    if isinstance(handles, Handles):
        return handles
    items: list[tuple[Any, Any]]
    if isinstance(handles, Mapping):
        items = list(handles.items())
    elif isinstance(handles, Sequence) and not isinstance(handles, str):
        items = []
        for k, h in enumerate(handles):
            if not isinstance(h, Sequence) or len(h) not in (2, 3):
                raise InvalidInputError(f"{name}[{k}] must be (bone, target) or (bone, target, weight), got {h!r}")
            items.append((h[0], h[1] if len(h) == 2 else {"target": h[1], "weight": h[2]}))
    else:
        raise InvalidInputError(f"{name} must be a mapping bone -> target, got {type(handles).__name__}")
    if not items:
        raise InvalidInputError(f"{name} must hold at least one handle")
    bones, targets, ws, has_rot, rots, wrs = [], [], [], [], [], []
    for bone, spec in items:
        b = bone_index(skeleton, bone)
        label = f"{name}[{bone!r}]"
        if isinstance(spec, Mapping):
            unknown = set(spec) - {"target", "weight", "orientation", "orientation_weight", "enabled"}
            if unknown:
                raise InvalidInputError(f"{label} has unknown keys {sorted(unknown)}")
            if "target" not in spec:
                raise InvalidInputError(f"{label} needs a 'target'")
            tgt = _parse_target(f"{label}.target", spec["target"])
            w = float(spec.get("weight", 1.0)) * (1.0 if spec.get("enabled", True) else 0.0)
            ori = spec.get("orientation")
            wr = float(spec.get("orientation_weight", 1.0))
        else:
            tgt = _parse_target(f"{label}", spec)
            w, ori, wr = 1.0, None, 1.0
        if not np.isfinite(w) or w < 0 or not np.isfinite(wr) or wr < 0:
            raise InvalidInputError(f"{label} weights must be finite and >= 0, got {w!r}, {wr!r}")
        r: Array
        if ori is None:
            r = _EYE3
            has_rot.append(False)
        else:
            o = as_float_array(f"{label}.orientation", ori)
            if o.shape[-1:] == (4,):
                nrm = np.linalg.norm(o, axis=-1, keepdims=True)
                if (nrm < 1e-9).any():
                    raise InvalidInputError(f"{label}.orientation quaternion must be non-zero")
                r = matrix_from_quat(o / nrm)
            elif o.shape[-2:] == (3, 3):
                if not np.allclose(o @ np.swapaxes(o, -1, -2), np.eye(3), atol=1e-6) or \
                        not np.allclose(np.linalg.det(o), 1.0, atol=1e-6):
                    raise InvalidInputError(f"{label}.orientation must be a rotation matrix (orthonormal, det +1)")
                r = o
            else:
                raise InvalidInputError(f"{label}.orientation must be (..., 3, 3) or (..., 4), got {o.shape}")
            has_rot.append(True)
        bones.append(b)
        targets.append(tgt)
        ws.append(w)
        rots.append(r)
        wrs.append(wr)
    tshapes = {t.shape[:-1] for t in targets}
    rshapes = {r.shape[:-2] for r in rots if r is not _EYE3}
    any_rot = any(has_rot)
    hr = np.array(has_rot, dtype=bool)
    if len(tshapes | rshapes) == 1:
        tb = next(iter(tshapes))
        # one handle: a view (the common single-target call); several: one stack
        tg = targets[0][..., None, :] if len(targets) == 1 else np.stack(targets, axis=-2)
    else:
        try:
            tb = np.broadcast_shapes(*tshapes, *rshapes)
        except ValueError as err:
            raise InvalidInputError(f"{name}: target batch shapes do not broadcast: "
                                    f"{[t.shape for t in targets]}") from err
        tg = np.stack([np.broadcast_to(t, (*tb, 3)) for t in targets], axis=-2)
    if any_rot:
        rt = np.stack([np.broadcast_to(r, (*tb, 3, 3)) for r in rots], axis=-3)
    else:  # no orientation target: identities (never read), without building them per handle
        rt = np.empty((*tb, len(rots), 3, 3))
        rt[...] = _EYE3
    return Handles(
        bones=np.array(bones, dtype=np.int64), targets=np.ascontiguousarray(tg),
        sw=np.sqrt(np.array(ws)), has_rot=hr, rot_targets=np.ascontiguousarray(rt),
        sw_rot=np.sqrt(np.array(wrs)) * hr,
    )
