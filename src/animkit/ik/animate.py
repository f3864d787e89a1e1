"""IK-driven animation: keyframed handle targets -> a solved pose per frame -> a clip.

Each handle's target path is a spline through its keys (:func:`animkit.splines.make`, Catmull-Rom by default), or
any callable ``t -> (..., 3)`` (a spline you built).  Frames are solved in time order, each one starting from the
previous frame's solution (warm start), with the random restarts off except for one small perturbation, so the
pose changes continuously: no flips to another IK branch between frames.  Angles are not wrapped into
[-pi, pi) (unlike :func:`animkit.ik.solve`): they stay continuous in time, so the curves have no 2 pi jumps.  The compiled DLS kernel runs the whole frame sequence in one
call.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._shapes import as_float_array
from ..errors import InvalidInputError
from .solve import IKResult, finish, prepare

if TYPE_CHECKING:
    from ..rig import Skeleton
    from ..rig.motion import Motion

__all__ = ["IKAnimation", "animate"]

Array = NDArray[Any]


@dataclass(frozen=True, eq=False)
class IKAnimation:
    """Result of :func:`animate`.

    Attributes
    ----------
    times : (F,)
        Frame times in seconds.
    targets : dict of str to (F, 3)
        The sampled handle targets per bone name.
    result : IKResult
        The per-frame solve, batch shape (F,): ``result.pose`` (F, J, 3) (unwrapped in time), ``status``,
        ``error``, ``steps``.
    skeleton : Skeleton
    """

    times: Array
    targets: dict[str, Array]
    result: IKResult
    skeleton: Skeleton

    @property
    def poses(self) -> Array:
        """Solved poses (F, J, 3), radians."""
        return self.result.pose

    @property
    def translations(self) -> Array | None:
        """Solved joint translations (F, J, 3) (free roots), or None when the solve had no translations."""
        return self.result.translations

    def motion(self, name: str = "ik") -> Motion:
        """The animation as an :class:`animkit.rig.motion.Motion` (for :func:`animkit.io.bvh.write_bvh`), frames
        one ``times`` step apart from 0.

        A clip of the solve: ``animkit.animation.clip_from_poses(anim.skeleton, anim.times, anim.poses,
        anim.translations)`` (``ik`` sits below ``animation``: the binding makes clips, not this module).
        """
        from ..rig.motion import Motion

        ft = float(self.times[1] - self.times[0]) if self.times.shape[0] > 1 else 1.0 / 30.0
        return Motion.from_arrays(self.skeleton, self.result.pose, self.result.translations, frame_time=ft,
                                  name=name)


def _target_curve(bone: Any, spec: Any, default_kind: str) -> tuple[Callable[[Array], Array], float, float, dict[str, Any]]:
    """(curve, t_first, t_last, extra handle fields) for one handle spec."""
    extra: dict[str, Any] = {}
    if callable(spec):
        return spec, np.nan, np.nan, extra
    if not isinstance(spec, Mapping):
        raise InvalidInputError(f"handle_keys[{bone!r}] must be a mapping with 'times' and 'values', or a callable "
                                f"t -> (..., 3), got {type(spec).__name__}")
    unknown = set(spec) - {"times", "values", "kind", "weight", "orientation", "orientation_weight", "options"}
    if unknown:
        raise InvalidInputError(f"handle_keys[{bone!r}] has unknown keys {sorted(unknown)}")
    if "times" not in spec or "values" not in spec:
        raise InvalidInputError(f"handle_keys[{bone!r}] needs 'times' and 'values'")
    times = as_float_array(f"handle_keys[{bone!r}].times", spec["times"], min_ndim=1)
    values = as_float_array(f"handle_keys[{bone!r}].values", spec["values"], trailing=(3,))
    if times.ndim != 1 or values.shape != (times.shape[0], 3):
        raise InvalidInputError(f"handle_keys[{bone!r}]: times (n,) and values (n, 3) must match, got "
                                f"{times.shape} and {values.shape}")
    for k in ("weight", "orientation", "orientation_weight"):
        if k in spec:
            extra[k] = spec[k]
    if times.shape[0] == 1:
        v0 = values[0]
        return (lambda t: np.broadcast_to(v0, (*np.shape(t), 3))), float(times[0]), float(times[0]), extra
    kind = str(spec.get("kind", default_kind))
    from ..splines import make

    curve = make(kind if times.shape[0] > 2 or kind in ("linear", "step") else "linear", times, values,
                 **dict(spec.get("options", {})))
    return curve, float(times[0]), float(times[-1]), extra


def animate(
    skeleton: Any,
    handle_keys: Mapping[Any, Any],
    times: ArrayLike | None = None,
    *,
    fps: float = 30.0,
    kind: str = "catmull-rom",
    pose: ArrayLike | None = None,
    translations: ArrayLike | None = None,
    restarts: int = 1,
    **options: Any,
) -> IKAnimation:
    """Solve IK over time for keyframed handle targets.

    Parameters
    ----------
    skeleton : animkit.rig.Skeleton
    handle_keys : mapping
        Bone (name or index) -> ``{"times": (n,), "values": (n, 3), "kind": "catmull-rom", "weight": 1.0,
        "orientation": ..., "options": {...}}`` (keys interpolated with :func:`animkit.splines.make`), or
        bone -> a callable ``t -> (..., 3)`` such as a spline.
    times : array_like (F,), optional
        Frame times (seconds, increasing).  Default: every ``1 / fps`` s from the first to the last key time.
    fps : float
        Frame rate for the default ``times``.
    kind : str
        Default spline kind of the handle paths (``"linear"`` with two keys).
    pose : array_like (J, 3), optional
        Start pose for the first frame (default bind pose).
    translations : array_like (J, 3), optional
        Start translations (free roots).
    restarts : int
        Random restarts per frame (default 1: only the small perturbation; more may jump to another branch).
    **options
        Passed to the DLS solver (``tol``, ``steps``, ...).

    Returns
    -------
    IKAnimation
        Times, sampled targets, the per-frame :class:`IKResult` (``poses``, ``translations``) and ``motion()``;
        :func:`animkit.animation.clip_from_poses` makes a clip of it.
    """
    if not isinstance(handle_keys, Mapping) or not handle_keys:
        raise InvalidInputError("handle_keys must be a non-empty mapping bone -> keys")
    curves = {}
    t0, t1 = np.inf, -np.inf
    for bone, spec in handle_keys.items():
        c, a, b, extra = _target_curve(bone, spec, kind)
        curves[bone] = (c, extra)
        if np.isfinite(a):
            t0, t1 = min(t0, a), max(t1, b)
    if times is None:
        if not np.isfinite(t0):
            raise InvalidInputError("times must be given when every handle is a callable")
        if not np.isfinite(fps) or fps <= 0:
            raise InvalidInputError(f"fps must be > 0, got {fps!r}")
        n = int(np.floor((t1 - t0) * fps + 1e-9)) + 1
        ft: Array = t0 + np.arange(n) / fps
    else:
        ft = as_float_array("times", times, min_ndim=1)
        if ft.ndim != 1 or ft.shape[0] == 0 or np.any(np.diff(ft) <= 0):
            raise InvalidInputError(f"times must be a non-empty increasing 1-D array, got shape {ft.shape}")
    handles: dict[Any, Any] = {}
    sampled: dict[str, Array] = {}
    for bone, (c, extra) in curves.items():
        tg = np.asarray(c(ft), dtype=float)
        if tg.shape != (ft.shape[0], 3):
            raise InvalidInputError(f"handle_keys[{bone!r}] gives targets of shape {tg.shape}, expected "
                                    f"({ft.shape[0]}, 3)")
        handles[bone] = {"target": tg, **extra}
        sampled[str(bone)] = tg
    opts = dict(options)
    tol = opts.pop("tol", None)
    rot_tol = opts.pop("rot_tol", None)
    steps = int(opts.pop("steps", opts.pop("max_steps", 500)))
    seed = int(opts.pop("seed", 0))
    backend = opts.pop("backend", None)
    if opts:
        raise InvalidInputError(f"unknown options for animate: {sorted(opts)}")
    prob = prepare(skeleton, handles, pose, translations, tol, rot_tol, backend)
    from .solvers import dls

    q, out_f, out_s, out_st, frames = dls.run_sequence(prob, steps, restarts, seed)
    # no wrapping into [-pi, pi): the warm-started angles are continuous in time (no 2 pi jumps in the curves)
    res = finish(prob, q, out_f, out_s, out_st, None, "dls", translations is not None, wrap=False, frames=frames)
    return IKAnimation(times=ft, targets=sampled, result=res, skeleton=skeleton)

