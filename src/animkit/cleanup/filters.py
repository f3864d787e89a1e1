"""Low-pass filters for motion capture: zero-phase Butterworth, Savitzky-Golay, Gaussian, smoothing spline.

Every filter takes a **cut-off in Hz**: the frequency where the filter's (zero-phase) gain is 1/sqrt(2)
(-3 dB), so the four methods are comparable and a setting means the same at 30 or 120 fps:

* ``"butterworth"`` -- :func:`scipy.signal.sosfiltfilt` of a Butterworth low-pass of ``order`` (default 2),
  run forward and backward (no lag).  The double pass squares the gain, so the design cut-off is raised by
  Winter's correction (``(sqrt(2) - 1) ** (1 / (2 order))``, 0.802 for order 2, applied to the prewarped
  frequency) to keep -3 dB at ``cutoff``.  Ends are padded by odd reflection over three periods of the cut-off.
* ``"savgol"`` -- :func:`scipy.signal.savgol_filter`, cubic by default, with the longest window whose gain at the
  cut-off is still at least 1/sqrt(2) (computed from the filter's coefficients; Schafer's 2011 rule
  ``fc / (fs / 2) = (N + 1) / (3.2 M - 4.6)`` is close for even degrees, and degrees 2k and 2k+1 smooth alike).
  Ends are fitted (``mode="interp"``).
* ``"gaussian"`` -- :func:`scipy.ndimage.gaussian_filter1d` with ``sigma = sqrt(ln 2) / (2 pi fc)`` seconds,
  ends padded by odd reflection.
* ``"spline"`` -- :func:`scipy.interpolate.make_smoothing_spline` with ``lam = (sqrt(2) - 1) / (h (2 pi fc)^4)``
  (``h`` the frame time), whose gain is ``1 / (1 + lam h w^4)`` away from the ends.

The default, 6 Hz Butterworth, is the usual choice for human body capture (Winter's recommendation for gait;
body motion has little power above 6-10 Hz while marker jitter is broadband); raise it for fast motion (sport,
dance) and at high frame rates where detail matters.  The cut-off must be below the Nyquist frequency
``fps / 2``.

**Rotations** are filtered on the rotation manifold, never as Euler angles: each joint's quaternions are made
hemisphere-continuous (``q`` and ``-q`` are one rotation; a flip would filter into a spurious half-turn), their
components filtered and normalized (the chordal mean), then the residual rotation vectors
``log(r^-1 q)`` about that running mean ``r`` are filtered and added back, ``q' = r exp(F[log(r^-1 q)])`` (one
Gauss-Newton step towards the rotation-space weighted mean).  Outputs are unit quaternions, continuous, with no
flips; Euler angles are recovered continuous with the input's.

**Cuts.**  A T-pose frame before the take (the CMU conversions have one), or a splice, is a jump no filter should
smooth across: :func:`find_cuts` finds frames where a joint moves more than 0.25 body heights in one frame and
faster than 20 body heights per second, and :func:`filter_motion` filters the pieces between cuts separately
(pieces too short for the filter are left as they are).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import replace
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._shapes import as_float_array
from ..errors import InvalidInputError
from ..rig import joint_angles_from_local
from ..rig.motion import Motion
from ..transforms import matrix_from_quat, quat_conjugate, quat_exp, quat_log, quat_multiply, quat_normalize

if TYPE_CHECKING:
    from ..animation import Clip

__all__ = ["DEFAULT_CUTOFF", "FILTERS", "filter_clip", "filter_min_frames", "filter_motion", "filter_rotations",
           "filter_signal", "find_cuts", "hemisphere_continuous"]

Array = NDArray[Any]
FILTERS = ("butterworth", "savgol", "gaussian", "spline")
DEFAULT_CUTOFF = 6.0


def _butter_design(fc: float, fs: float, order: int) -> float:
    """Design cut-off of a digital Butterworth whose forward-backward gain is 1/sqrt(2) at ``fc``.

    The double pass squares the gain; with scipy's bilinear design ``|H(f)|^2 = 1 / (1 + (tan(pi f / fs) /
    tan(pi fd / fs))^(2 n))``, so ``tan(pi fd / fs) = tan(pi fc / fs) / (sqrt(2) - 1)^(1 / (2 n))`` (Winter's
    correction, exact in the digital domain, and always below Nyquist).
    """
    c = (math.sqrt(2.0) - 1.0) ** (1.0 / (2 * order))
    return fs / math.pi * math.atan(math.tan(math.pi * fc / fs) / c)


def _check(method: str, fps: float, cutoff: float, order: int, polyorder: int) -> tuple[str, float, float]:
    if method not in FILTERS:
        raise InvalidInputError(f"filter must be one of {', '.join(FILTERS)}, got {method!r}")
    fs = float(fps)
    if not (np.isfinite(fs) and fs > 0):
        raise InvalidInputError(f"fps must be a positive number, got {fps!r}")
    fc = float(cutoff)
    if not (np.isfinite(fc) and fc > 0):
        raise InvalidInputError(f"cutoff must be a positive frequency in Hz, got {cutoff!r}")
    nyq = 0.5 * fs
    if fc >= nyq:
        raise InvalidInputError(f"cutoff {fc:g} Hz must be below the Nyquist frequency {nyq:g} Hz (fps / 2 at "
                                f"{fs:g} fps)")
    if method == "butterworth" and not (isinstance(order, (int, np.integer)) and 1 <= order <= 8):
        raise InvalidInputError(f"order must be an integer in 1..8, got {order!r}")
    if method == "savgol" and not (isinstance(polyorder, (int, np.integer)) and 0 <= polyorder <= 6):
        raise InvalidInputError(f"polyorder must be an integer in 0..6, got {polyorder!r}")
    return method, fs, fc


def _savgol_window(fs: float, fc: float, polyorder: int) -> int:
    """The longest window (odd) whose Savitzky-Golay gain at ``fc`` is still at least 1/sqrt(2)."""
    from scipy.signal import savgol_coeffs

    half = polyorder // 2 + 1
    w = 2.0 * math.pi * fc / fs
    while half < 100_000:
        c = savgol_coeffs(2 * (half + 1) + 1, polyorder)
        k = np.arange(c.size) - (c.size - 1) / 2
        if abs(np.sum(c * np.exp(-1j * w * k))) < 1.0 / math.sqrt(2.0):
            break
        half += 1
    return 2 * half + 1


def _gauss_sigma(fs: float, fc: float) -> float:
    return math.sqrt(math.log(2.0)) / (2.0 * math.pi * fc) * fs  # frames


def filter_min_frames(method: str, fps: float, cutoff: float, *, order: int = 2, polyorder: int = 3) -> int:
    """Fewest frames a clip needs for ``method`` at ``cutoff`` (the edge padding or window must fit)."""
    method, fs, fc = _check(method, fps, cutoff, order, polyorder)
    if method == "butterworth":
        n_sections = (int(order) + 1) // 2
        return 3 * (2 * n_sections + 1) + 1  # scipy's default padlen, plus one
    if method == "savgol":
        return _savgol_window(fs, fc, polyorder)
    if method == "gaussian":
        return math.ceil(4.0 * _gauss_sigma(fs, fc)) + 2
    return 5


def _odd_pad(x: Array, n: int) -> Array:
    left = 2 * x[:1] - x[n:0:-1]
    right = 2 * x[-1:] - x[-2:-n - 2:-1]
    return np.concatenate([left, x, right], axis=0)


def _filter0(x: Array, method: str, fs: float, fc: float, order: int, polyorder: int) -> Array:
    """Filter along axis 0 of a finite (F, ...) array (validated, long enough)."""
    F = x.shape[0]
    flat = x.reshape(F, -1)
    if method == "butterworth":
        from scipy.signal import butter, sosfiltfilt

        sos = butter(int(order), _butter_design(fc, fs, int(order)), btype="low", fs=fs, output="sos")
        # pad (odd reflection) over about three periods of the cut-off, so ramps at the ends settle
        pad = min(F - 1, max(3 * (2 * sos.shape[0] + 1), round(3.0 * fs / fc)))
        out = sosfiltfilt(sos, flat, axis=0, padlen=pad)
    elif method == "savgol":
        from scipy.signal import savgol_filter

        out = savgol_filter(flat, _savgol_window(fs, fc, polyorder), polyorder, axis=0, mode="interp")
    elif method == "gaussian":
        from scipy.ndimage import gaussian_filter1d

        sigma = _gauss_sigma(fs, fc)
        pad = min(math.ceil(4.0 * sigma) + 1, F - 1)
        out = gaussian_filter1d(_odd_pad(flat, pad), sigma, axis=0, mode="nearest", truncate=4.0)[pad:pad + F]
    else:
        from scipy.interpolate import make_smoothing_spline

        h = 1.0 / fs
        lam = (math.sqrt(2.0) - 1.0) / (h * (2.0 * math.pi * fc) ** 4)
        t = np.arange(F) * h
        try:
            out = make_smoothing_spline(t, flat, lam=lam, axis=0)(t)
        except TypeError:  # scipy < 1.13: one column at a time
            out = np.stack([make_smoothing_spline(t, flat[:, k], lam=lam)(t) for k in range(flat.shape[1])],
                           axis=1)
    return np.asarray(out, dtype=float).reshape(x.shape)


def filter_signal(values: ArrayLike, fps: float, method: str = "butterworth", cutoff: float = DEFAULT_CUTOFF, *,
                  order: int = 2, polyorder: int = 3) -> Array:
    """Low-pass filter plain channels along axis 0 (frames).

    Parameters
    ----------
    values : array_like (F, ...)
        Samples at ``fps`` frames per second (any trailing shape: positions (F, J, 3), curves (F, C), ...).
    fps : float
        Sampling rate in Hz.
    method : {"butterworth", "savgol", "gaussian", "spline"}
    cutoff : float
        -3 dB frequency in Hz (see the module docstring for each method's rule); below ``fps / 2``.
    order : int
        Butterworth order (each pass); default 2.
    polyorder : int
        Savitzky-Golay polynomial degree; default 3.

    Returns
    -------
    ndarray (F, ...)

    Raises
    ------
    InvalidInputError
        Unknown method, cut-off not below Nyquist, a clip shorter than :func:`filter_min_frames`, NaN / inf.
    """
    method, fs, fc = _check(method, fps, cutoff, order, polyorder)
    x = as_float_array("values", values, min_ndim=1)
    need = filter_min_frames(method, fs, fc, order=order, polyorder=polyorder)
    if x.shape[0] < need:
        raise InvalidInputError(f"the clip is too short for the {method} filter at {fc:g} Hz and {fs:g} fps: "
                                f"{x.shape[0]} frames, it needs at least {need}")
    return _filter0(x, method, fs, fc, order, polyorder)


def hemisphere_continuous(q: ArrayLike) -> Array:
    """Quaternions (F, ..., 4) with signs flipped so that consecutive frames have a non-negative dot product."""
    qq = np.array(q, dtype=float, copy=True)
    if qq.shape[0] < 2:
        return qq
    flip = np.sum(qq[1:] * qq[:-1], axis=-1) < 0
    sign = np.concatenate([np.ones((1, *flip.shape[1:])), np.cumprod(np.where(flip, -1.0, 1.0), axis=0)])
    result: Array = qq * sign[..., None]
    return result


def filter_rotations(quats: ArrayLike, fps: float, method: str = "butterworth", cutoff: float = DEFAULT_CUTOFF,
                     *, order: int = 2, polyorder: int = 3) -> Array:
    """Low-pass filter rotations (F, ..., 4) (x, y, z, w) on the rotation manifold (see the module docstring).

    Returns unit quaternions (F, ..., 4), hemisphere-continuous along the frames, on the input's first frame's
    hemisphere.  Raises as :func:`filter_signal`; zero quaternions are refused.
    """
    q = as_float_array("quats", quats, trailing=(4,), min_ndim=2)
    n = np.linalg.norm(q, axis=-1)
    if np.any(n < 1e-12):
        idx = tuple(int(i) for i in np.argwhere(n < 1e-12)[0])
        raise InvalidInputError(f"quats{list(idx)} is a zero quaternion")
    q = hemisphere_continuous(q / n[..., None])
    r = quat_normalize(filter_signal(q, fps, method, cutoff, order=order, polyorder=polyorder))
    # residual rotation vectors about the running chordal mean, filtered and added back
    e = quat_log(quat_multiply(quat_conjugate(r), q))
    ef = _filter0(e, method, float(fps), float(cutoff), order, polyorder)
    out = quat_normalize(quat_multiply(r, quat_exp(ef)))
    out = hemisphere_continuous(out)
    return np.where(np.sum(out[:1] * q[:1], axis=-1, keepdims=True) < 0, -out, out)


def find_cuts(positions: ArrayLike, frame_time: float, body_height: float, *, jump: float = 0.25,
              speed: float = 20.0) -> NDArray[np.int64]:
    """Frames ``k`` such that some joint moves more than ``jump`` body heights (and faster than ``speed`` body
    heights per second) from frame ``k - 1`` to ``k``: the first frames of new pieces (a T-pose frame, a splice).

    ``positions`` is (F, J, 3) joint positions (file units).
    """
    p = as_float_array("positions", positions, trailing=(None, 3))
    if p.shape[0] < 2:
        return np.zeros(0, dtype=np.int64)
    step = np.linalg.norm(np.diff(p, axis=0), axis=-1).max(axis=-1) / float(body_height)
    cut = (step > jump) & (step / float(frame_time) > speed)
    return (np.flatnonzero(cut) + 1).astype(np.int64)


def _pieces(n: int, cuts: Sequence[int] | NDArray[np.int64]) -> list[tuple[int, int]]:
    edges = [0, *sorted(int(c) for c in cuts if 0 < int(c) < n), n]
    return [(a, b) for a, b in itertools.pairwise(edges) if b > a]


def resolve_cuts(cuts: Sequence[int] | str | None, n_frames: int, positions: Any, frame_time: float,
                 body_height: float) -> tuple[NDArray[np.int64], list[tuple[int, int]]]:
    """Cut frames and the pieces ``(start, end)`` between them, for a ``cuts`` argument: ``"auto"``
    (:func:`find_cuts` of ``positions``, a callable returning (F, J, 3) joint positions), frames, or None."""
    if cuts == "auto":
        cut_frames = find_cuts(positions(), frame_time, body_height)
    elif cuts is None:
        cut_frames = np.zeros(0, dtype=np.int64)
    elif isinstance(cuts, str):
        raise InvalidInputError(f"cuts must be 'auto', a list of frames or None, got {cuts!r}")
    else:
        cut_frames = np.asarray(cuts, dtype=np.int64).reshape(-1)
    return cut_frames, _pieces(n_frames, cut_frames)


def filter_motion(motion: Motion, method: str = "butterworth", cutoff: float = DEFAULT_CUTOFF, *,
                  joints: Sequence[str | int] | None = None, translations: bool = True,
                  cuts: Sequence[int] | str | None = "auto", order: int = 2, polyorder: int = 3,
                  backend: str | None = None, quaternions: Array | None = None) -> Motion:
    """Low-pass filter a motion's joint rotations (on the manifold) and translations.

    Parameters
    ----------
    motion : Motion
    method, cutoff, order, polyorder
        As for :func:`filter_signal` (cut-off in Hz at the motion's frame rate).
    joints : sequence of joint names or indices, optional
        Filter only these joints (rotations and translations); default every joint with rotation channels.
    translations : bool
        Filter translation channels too (joints with non-zero translations).
    cuts : "auto", sequence of int or None
        Frames starting a new piece (filtered separately): ``"auto"`` uses :func:`find_cuts`, None filters
        the whole clip as one piece.
    backend : str, optional
        Forward kinematics backend (for ``cuts="auto"``).
    quaternions : ndarray (F, J, 4), optional
        ``motion.quaternions()``, when already computed.

    Returns
    -------
    Motion
        Same skeleton, frame time and name; untouched joints keep their exact values.

    Raises
    ------
    InvalidInputError
        As :func:`filter_signal` (a clip, or with ``cuts`` every piece, too short for the filter).
    """
    method, fs, fc = _check(method, motion.fps, cutoff, order, polyorder)
    skel = motion.skeleton
    F = motion.n_frames
    need = filter_min_frames(method, fs, fc, order=order, polyorder=polyorder)
    from ._fk import motion_points
    from .body import body_height

    cut_frames, pieces = resolve_cuts(cuts, F, lambda: motion_points(motion, backend)[0], motion.frame_time,
                                      body_height(skel))
    pieces = [(a, b) for a, b in pieces if b - a >= need]
    if not pieces:
        raise InvalidInputError(f"the clip is too short for the {method} filter at {fc:g} Hz and {fs:g} fps: "
                                f"{F} frames" + (f" in pieces cut at frames {cut_frames.tolist()}"
                                                 if cut_frames.size else "") + f", it needs at least {need}")
    if joints is None:
        sel = [j for j in range(skel.n_bones) if skel.dof_mask[j].any() and skel.joint_kinds[j] != "fixed"]
        tsel = list(range(skel.n_bones))
    else:
        sel = [skel.index(j) if isinstance(j, str) else int(j) for j in joints]
        tsel = sel
    rot = np.array(motion.rotations, copy=True)
    if sel:
        full = motion.quaternions() if quaternions is None else np.array(quaternions, copy=True)
        q = full[:, sel]
        qf = q.copy()
        for a, b in pieces:
            qf[a:b] = filter_rotations(q[a:b], fs, method, fc, order=order, polyorder=polyorder)
        # each frame's angles nearest the input's (the one joint-angle conversion)
        eul = joint_angles_from_local(skel, matrix_from_quat(qf), frame="joint", joints=sel,
                                      reference=motion.rotations[:, sel], chain=False)
        for a, b in pieces:  # frames of pieces too short to filter keep their exact values
            rot[a:b, sel] = eul[a:b]
    tr = motion.translations
    if translations and tr is not None:
        moving = [j for j in tsel if np.any(tr[:, j] != tr[0, j])]
        if moving:
            tr = np.array(tr, copy=True)
            for a, b in pieces:
                tr[a:b, moving] = _filter0(tr[a:b, moving], method, fs, fc, order, polyorder)
    return replace(motion, rotations=rot, translations=tr)


def filter_clip(clip: Clip, method: str = "butterworth", cutoff: float = DEFAULT_CUTOFF, *,
                paths: Sequence[str] | None = None, order: int = 2, polyorder: int = 3) -> Clip:
    """Low-pass filter the keys of a clip's float and quaternion channels (keys evenly spaced in time).

    Each channel is filtered at its own key rate (``1 / key spacing``); quaternion channels on the manifold
    (:func:`filter_rotations`).  Channels named in ``paths`` (default all float / quaternion channels) must have
    evenly spaced keys (resample the clip first otherwise: ``clip.resample(fps)``) and enough of them.  Returns
    a new :class:`animkit.animation.Clip`; other channels are kept as they are.
    """
    from ..animation import Clip

    chosen = set(clip.paths if paths is None else paths)
    unknown = chosen - set(clip.paths)
    if unknown:
        raise InvalidInputError(f"paths not in the clip: {sorted(unknown)}")
    out = []
    for ch in clip.channels:
        if ch.path not in chosen or ch.value_type not in ("float", "quat"):
            out.append(ch)
            continue
        t = np.asarray(ch.times)
        dt = np.diff(t)
        if t.size < 2 or np.ptp(dt) > 1e-6 * max(float(dt.mean()), 1e-12):
            if paths is None:
                out.append(ch)  # irregular channels are left alone unless asked for by name
                continue
            raise InvalidInputError(f"channel {ch.path!r}: keys are not evenly spaced; resample the clip first")
        fs = 1.0 / float(dt.mean())
        vals = np.asarray(ch.values, dtype=float)
        if ch.value_type == "quat":
            new = filter_rotations(vals, fs, method, cutoff, order=order, polyorder=polyorder)
        else:
            new = filter_signal(vals, fs, method, cutoff, order=order, polyorder=polyorder)
        out.append(ch.with_keys(t, new))
    return Clip(clip.name, clip.duration, out)
