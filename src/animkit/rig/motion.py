"""Sampled motion as arrays: :class:`Motion` (per-frame joint rotations, translations, frame time).

A motion is what a BVH file's MOTION section holds, in animkit's units: ``rotations`` (F, J, 3) are each joint's
Euler angles ``(x, y, z)`` in radians in that joint's order (``skeleton.euler_orders``), ``translations``
(F, J, 3) are added to the joints' offsets (BVH position channels; None when the motion has none), and
``frame_time`` is the sampling step in seconds.  Frame ``k`` sits at time ``k * frame_time``.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._shapes import as_float_array
from ..errors import InvalidInputError
from ..transforms.quaternion import matrix_from_quat, quat_from_matrix, quat_slerp
from .angles import joint_angles_from_local, joint_euler_from_matrix, joint_rotations, matrix_from_joint_euler
from .fk import FKResult, forward_kinematics
from .skeleton import Skeleton

__all__ = ["Motion", "euler_from_quat_per_joint", "frame_times", "joint_euler_from_matrix", "matrix_from_joint_euler",
           "quat_from_euler_per_joint"]

Array = NDArray[np.floating[Any]]
MAX_FRAMES = 10_000_000


def frame_times(duration: float, fps: float, *, start: float = 0.0) -> NDArray[np.float64]:
    """The one rule for sampling ``[start, start + duration]`` at ``fps``: every frame, and the end key kept.

    Times ``start + k / fps`` for ``k = 0 .. floor(duration * fps + 1e-4)``, plus ``start + duration`` itself when
    it is not on that grid (a 0.7083 s clip at 30 fps gives 23 times: 0, 1/30, ..., 21/30 and 0.7083).  An end
    within 1e-4 frames of the grid counts as on it: glTF key times are float32, so a 3.4167 s clip at 24 fps
    (82 frame intervals) must not get a second end frame 1e-7 s after the last one.  Every
    sampler in animkit (``render``, ``convert``, baking, ``Clip.resample``, the demo and the editor) uses it, so
    the same clip at the same rate gives the same frames everywhere.  A format with a uniform frame time (BVH,
    :class:`Motion`) stores the same samples labelled ``k / fps``: its last frame holds the end key.

    Parameters
    ----------
    duration : float
        Seconds, >= 0 (0 gives the single time ``start``).
    fps : float
        Frames per second, > 0.
    start : float
        Time of the first frame.

    Returns
    -------
    (n,) float64
        Strictly increasing seconds; ``n = ceil(duration * fps - 1e-4) + 1``.

    Raises
    ------
    InvalidInputError
        A non-finite or negative duration, an fps that is not positive, or more than 10,000,000 frames.
    """
    try:
        d, f, t0 = float(duration), float(fps), float(start)
    except (TypeError, ValueError) as err:
        raise InvalidInputError(f"duration, fps and start must be numbers, got {duration!r}, {fps!r}, {start!r}"
                                ) from err
    if not (np.isfinite(f) and f > 0):
        raise InvalidInputError(f"fps must be finite and > 0, got {fps!r}")
    if not (np.isfinite(d) and d >= 0) or not np.isfinite(t0):
        raise InvalidInputError(f"duration must be finite and >= 0 (and start finite), got {duration!r}, {start!r}")
    n = int(np.floor(d * f + 1e-4)) + 1
    if n > MAX_FRAMES:
        raise InvalidInputError(f"{d:g} s at {f:g} fps asks for {n} frames; at most {MAX_FRAMES} are allowed")
    t = np.arange(n) / f
    if (d - t[-1]) * f > 1e-4:
        t = np.append(t, d)
    return t0 + t


def quat_from_euler_per_joint(skeleton: Skeleton, rotations: ArrayLike) -> Array:
    """Joint-rotation quaternions (..., J, 4) of pose rows (..., J, 3), in each joint's axes frame.

    The rotation forward kinematics applies (:func:`animkit.rig.angles.joint_rotations`): the Euler product of a
    ball / free joint, the rotation of a hinge about its axis, identity for pistons and fixed joints.
    """
    return quat_from_matrix(joint_rotations(skeleton, rotations))


def euler_from_quat_per_joint(skeleton: Skeleton, quats: ArrayLike, reference: ArrayLike | None = None) -> Array:
    """Pose rows (..., J, 3) of joint-rotation quaternions (..., J, 4) (inverse of :func:`quat_from_euler_per_joint`).

    Each entry independently (no time axis): the principal values, or with ``reference`` (..., J, 3) the
    representation nearest to it (:func:`animkit.rig.joint_angles_from_local` with ``frame="joint"``,
    ``chain=False``).  Components outside ``skeleton.dof_mask`` are 0; pistons get 0 (a rotation holds no length).
    """
    return joint_angles_from_local(skeleton, matrix_from_quat(np.asarray(quats, dtype=float)), frame="joint",
                                   reference=reference, chain=False)


@dataclass(frozen=True, eq=False)
class Motion:
    """Per-frame joint values of one skeleton, sampled every ``frame_time`` seconds.

    Attributes
    ----------
    skeleton : Skeleton
    rotations : ndarray (F, J, 3)
        Euler angles (x, y, z), radians, each joint in its ``euler_orders`` entry (the FK ``pose``).
    translations : ndarray (F, J, 3) or None
        Added to the joints' offsets (BVH position channels).
    frame_time : float
        Seconds per frame (> 0).
    name : str
        Label (file stem for BVH).
    """

    skeleton: Skeleton
    rotations: Array
    translations: Array | None
    frame_time: float
    name: str = ""

    @classmethod
    def from_arrays(cls, skeleton: Skeleton, rotations: ArrayLike, translations: ArrayLike | None = None,
                    frame_time: float = 1 / 30, name: str = "") -> Motion:
        """Validated constructor (see the class attributes for shapes and units)."""
        J = skeleton.n_bones
        r = as_float_array("rotations", rotations, trailing=(J, 3))
        if r.ndim != 3:
            raise InvalidInputError(f"rotations must have shape (F, {J}, 3), got {r.shape}")
        t = None
        if translations is not None:
            t = as_float_array("translations", translations, trailing=(J, 3))
            if t.shape != r.shape:
                raise InvalidInputError(f"translations must have shape {r.shape} like rotations, got {t.shape}")
        ft = float(frame_time)
        if not np.isfinite(ft) or ft <= 0:
            raise InvalidInputError(f"frame_time must be a positive number of seconds, got {frame_time!r}")
        return cls(skeleton, r, t, ft, name)

    # ---------------------------------------------------------------- timing
    @property
    def n_frames(self) -> int:
        """Number of frames F."""
        return int(self.rotations.shape[0])

    @property
    def fps(self) -> float:
        """Frames per second, ``1 / frame_time``."""
        return 1.0 / self.frame_time

    @property
    def duration(self) -> float:
        """Seconds from the first to the last frame, ``(F - 1) * frame_time`` (0 for one frame)."""
        return max(0, self.n_frames - 1) * self.frame_time

    @property
    def times(self) -> Array:
        """Frame times (F,) in seconds."""
        return np.arange(self.n_frames) * self.frame_time

    # ---------------------------------------------------------------- views
    @property
    def root_translation(self) -> Array:
        """Translation channels of the first root (F, 3) (zeros when the motion has none)."""
        if self.translations is None:
            return np.zeros((self.n_frames, 3))
        return self.translations[:, self.skeleton.roots[0]]

    @property
    def root_position(self) -> Array:
        """Position of the first root in local space (F, 3): its offset plus its translation channels."""
        result: Array = self.root_translation + self.skeleton.offsets[self.skeleton.roots[0]]
        return result

    def quaternions(self) -> Array:
        """Joint rotations as quaternions (F, J, 4) (x, y, z, w), in each joint's axes frame (as FK applies them:
        see :func:`quat_from_euler_per_joint`)."""
        return quat_from_euler_per_joint(self.skeleton, self.rotations)

    def fk(self, frames: ArrayLike | slice | None = None, *, backend: str | None = None) -> FKResult:
        """Forward kinematics of all (or the selected) frames; see :func:`animkit.rig.forward_kinematics`."""
        sel: Any = slice(None) if frames is None else frames
        if not isinstance(sel, slice):
            sel = self._check_frames(sel)
        t = None if self.translations is None else self.translations[sel]
        return forward_kinematics(self.skeleton, self.rotations[sel], t, backend=backend)

    def _check_frames(self, frames: ArrayLike) -> NDArray[np.int64]:
        idx = np.asarray(frames)
        if idx.dtype.kind not in "iu":
            raise InvalidInputError(f"frames must be integer indices, got dtype {idx.dtype}")
        idx = idx.astype(np.int64)
        bad = (idx < 0) | (idx >= self.n_frames)
        if np.any(bad):
            raise InvalidInputError(
                f"frames must lie in 0..{self.n_frames - 1}; got {int(idx[bad].reshape(-1)[0])}")
        return idx

    def take(self, frames: ArrayLike) -> Motion:
        """A motion of the given frame indices (frame time kept)."""
        idx = self._check_frames(frames)
        t = None if self.translations is None else self.translations[idx]
        return replace(self, rotations=self.rotations[idx], translations=t)

    # ---------------------------------------------------------------- resampling
    def sample(self, times: ArrayLike) -> tuple[Array, Array | None]:
        """Rotations (T, J, 3) and translations at arbitrary times (seconds), clamped to the clip.

        Rotations interpolate by slerp of the joint rotations (shortest path; a hinge's angle therefore
        linearly) and are converted back to pose rows nearest to the linear interpolation of the stored rows
        (:func:`animkit.rig.joint_angles_from_local`); piston lengths and translations interpolate linearly.  A
        time equal to a frame time returns that frame exactly.
        """
        ts = as_float_array("times", times, min_ndim=1).reshape(-1)
        F = self.n_frames
        u = np.clip(ts / self.frame_time, 0.0, F - 1)
        k0 = np.minimum(np.floor(u).astype(np.int64), max(F - 2, 0))
        k1 = np.minimum(k0 + 1, F - 1)
        w = (u - k0)[:, None]
        q = self.quaternions()
        qs = quat_slerp(q[k0], q[k1], w)
        lin = self.rotations[k0] * (1 - w[..., None]) + self.rotations[k1] * w[..., None]
        rot = euler_from_quat_per_joint(self.skeleton, qs, reference=lin)
        piston = [j for j, k in enumerate(self.skeleton.joint_kinds) if k == "piston"]
        rot[:, piston, 0] = lin[:, piston, 0]
        exact = w[:, 0] == 0.0
        rot[exact] = self.rotations[k0[exact]]
        tr = None
        if self.translations is not None:
            tr = self.translations[k0] * (1 - w[..., None]) + self.translations[k1] * w[..., None]
        return rot, tr

    def resample(self, fps: float) -> Motion:
        """The same motion sampled at ``fps`` frames per second over the same duration (see :meth:`sample`).

        The frames are :func:`frame_times` of the duration: the last source frame (the end key) is kept, as the
        last new frame, also when the duration is not a multiple of ``1 / fps``.
        """
        f = float(fps)
        if not np.isfinite(f) or f <= 0:
            raise InvalidInputError(f"fps must be a positive number, got {fps!r}")
        rot, tr = self.sample(frame_times(self.duration, f))
        return replace(self, rotations=rot, translations=tr, frame_time=1.0 / f)

    def __repr__(self) -> str:
        return (f"Motion({self.name!r}, {self.n_frames} frames at {self.fps:.6g} fps, "
                f"{self.skeleton.n_bones} joints)")
