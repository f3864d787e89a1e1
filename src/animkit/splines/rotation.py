"""Quaternion keyframe curves: step, slerp (C0), squad (C1) and the Kim-Kim-Shin cumulative B-spline (C2).

Quaternions are stored scalar-last ``(x, y, z, w)`` like glTF and scipy.  ``q`` and ``-q`` are the same rotation:
the keys are normalized and made *sign-continuous* (key ``i`` is flipped when ``q[i-1] . q[i] < 0``), so every
segment takes the shortest path.  Every kind returns unit quaternions.

Kinds (:data:`ROTATION_KINDS`):

``"step"``
    Holds key ``i`` on ``[t[i], t[i+1])`` (glTF STEP); the last key from ``t[-1]`` on.
``"slerp"`` (alias ``"linear"``)
    Spherical linear interpolation ``q_i exp(u log(q_i^-1 q_{i+1}))``, ``u = (t - t_i) / (t_{i+1} - t_i)``:
    constant angular velocity on each segment (glTF LINEAR for rotations), C0 at the keys.
``"squad"`` (alias ``"catmull-rom"``)
    Shoemake's spherical quadrangle ``slerp(slerp(q_i, q_{i+1}, u), slerp(a_i, b_{i+1}, u), 2u(1-u))`` with
    inner quaternions chosen so that the angular velocity at key ``i`` is the Catmull-Rom tangent of the lecture,
    ``w_i = (r_{i-1} + r_i) / (t_{i+1} - t_{i-1})`` with ``r_i = log(q_i^-1 q_{i+1})`` (a rotation vector in
    the body frame of key ``i``).  Separate outgoing (``a_i``) and incoming (``b_i``) inner quaternions make the
    curve C1 also for *uneven* key times (the classic single ``s_i`` is C1 only for even spacing; both agree
    there).  End keys use the chord: ``w_0 = r_0 / (t_1 - t_0)``, ``w_{n-1} = r_{n-2} / (t_{n-1} - t_{n-2})``,
    which equals Shoemake's end rule ``s_0 = q_0``.  Interpolates the keys.
``"bspline"``
    Kim, Kim and Shin's cumulative cubic B-spline on SO(3) (SIGGRAPH 1995):
    ``q(t) = q_0 prod_j exp(Bc_j(t) log(q_{j-1}^-1 q_j))`` with the cumulative basis ``Bc_j = sum_{k>=j} B_k``
    of a clamped cubic B-spline whose interior knots are the averages of three consecutive key times.  C2
    (angular acceleration continuous), starts at ``q_0`` and ends at ``q_{n-1}``, but *approximates* the interior
    keys (like the scalar ``"bspline"`` kind).  Fewer than 4 keys lower the degree to ``n_keys - 1``.

Derivatives: ``s(t, nu=1)`` is the analytic angular velocity in rad/s as a vector ``(..., 3)`` in the *world*
frame, ``dR/dt = [omega]x R``; :meth:`QuaternionSpline.angular_velocity` also gives the body frame.

Outside ``[t[0], t[-1]]`` the curve follows ``extrapolate`` (through :func:`animkit.splines.wrap_time`):
``"hold"`` (default, glTF), ``"linear"`` (keep turning at the end angular velocity, :func:`continue_rotation`),
``"cycle"`` (repeat with period ``t[-1] - t[0]``) or ``"ping-pong"`` (forth and back).  Times inside the key range
are never remapped, so ``t[-1]`` itself gives the last key in every mode.  A linear continuation whose angle
overflows float64 raises :class:`~animkit.errors.InvalidInputError` (never a NaN).

Evaluation is shared with the packed clip sampler of :mod:`animkit.animation`: a curve's per-segment tables
(:attr:`QuaternionSpline.segment_tables`, named in :data:`SEGMENT_TABLES`) and :func:`eval_segments` (the value
formula of each kind at gathered segment rows) are the one implementation; its compiled twins are
:func:`animkit.splines.numba_kernels.slerp_at`, ``squad_at`` and ``kks_at``.  Quaternion algebra comes from
:mod:`animkit.transforms`.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._shapes import as_float_array
from ..errors import InvalidInputError
from ..transforms import quat_conjugate, quat_exp, quat_log, quat_multiply, quat_rotate
from ._extrapolation import wrap_time
from ._validate import EXTRAPOLATION_MODES, check_backend, check_mode, validate_times
from .ppoly import horner

__all__ = [
    "EXTRAPOLATION_MODES",
    "ROTATION_KINDS",
    "SEGMENT_TABLES",
    "AngularVelocity",
    "QuaternionSpline",
    "check_key_times",
    "check_quaternion_keys",
    "continue_rotation",
    "eval_segments",
    "make_rotation",
]

Array = NDArray[np.float64]

ROTATION_KINDS = ("step", "slerp", "squad", "bspline")
_ALIASES = {"linear": "slerp", "catmull-rom": "squad", "kks": "bspline", "constant": "step"}

_SMALL = 1e-4  # below this |sin| the squad derivative switches to series expansions

# per-segment tables each kind's value formula reads (rows follow QuaternionSpline.breaks; see eval_segments)
SEGMENT_TABLES: dict[str, tuple[str, ...]] = {
    "slerp": ("q", "p", "theta"),
    "squad": ("qa", "pp", "tp"),
    "bspline": ("base", "axes", "half", "c"),
}


# ----------------------------------------------------------------------------------------------------------------
# construction helpers on (..., 4) arrays (the algebra itself is animkit.transforms)


def _half_axis_angle(x: Array, y: Array) -> tuple[Array, Array]:
    """Shortest-path half angle ``theta`` in [0, pi/2] and body unit axis of ``x^-1 y`` (from ``quat_log``).

    ``slerp(x, y, u) = cos(u theta) x + sin(u theta) p`` with ``p = x * (axis, 0)``.  Where the angle vanishes
    the axis is arbitrary (``(1, 0, 0)``); it is then multiplied by ``sin(0) = 0``.
    """
    rv = quat_log(quat_multiply(quat_conjugate(x), y))
    ang = np.sqrt(np.sum(rv * rv, axis=-1))
    ok = ang > 0.0
    axis = np.where(ok[..., None], rv / np.where(ok, ang, 1.0)[..., None], np.array([1.0, 0.0, 0.0]))
    return 0.5 * ang, axis


def _pure(v: Array) -> Array:
    return np.concatenate([v, np.zeros((*v.shape[:-1], 1))], axis=-1)


# ----------------------------------------------------------------------------------------------------------------
# kernels: gathered per-query arrays in, quaternions (and derivatives per unit u) out


def _slerp_kernel(q: Array, p: Array, theta: Array, u: Array) -> Array:
    """``cos(u theta) q + sin(u theta) p`` for per-query segment data (``q``, ``p`` (..., 4), ``theta`` (...))."""
    a = u * theta
    return np.cos(a)[..., None] * q + np.sin(a)[..., None] * p


def _slerp_kernel_d(q: Array, p: Array, theta: Array, u: Array) -> tuple[Array, Array]:
    a = u * theta
    c, s = np.cos(a)[..., None], np.sin(a)[..., None]
    return c * q + s * p, theta[..., None] * (c * p - s * q)


def _squad_kernel(
    q: Array, p: Array, th: Array, a: Array, pa: Array, ph: Array, u: Array, deriv: bool = False
) -> tuple[Array, Array | None]:
    """Squad value (and its derivative per unit ``u``) from the two inner slerps' data.

    ``S(u) = A(u) exp(h(u) log(A(u)^-1 B(u)))`` with ``A = slerp(q_i, q_{i+1})``, ``B = slerp(a_i, b_{i+1})``,
    ``h = 2u(1-u)``; the derivative is carried forward through every step (forward-mode differentiation).
    """
    if deriv:
        A, dA = _slerp_kernel_d(q, p, th, u)
        B, dB = _slerp_kernel_d(a, pa, ph, u)
    else:
        A = _slerp_kernel(q, p, th, u)
        B = _slerp_kernel(a, pa, ph, u)
    h = 2.0 * u * (1.0 - u)
    D = quat_multiply(quat_conjugate(A), B)
    sign = np.where(D[..., 3] < 0, -1.0, 1.0)[..., None]
    D = D * sign
    v, w = D[..., :3], D[..., 3]
    s = np.sqrt(np.sum(v * v, axis=-1))
    ang = np.arctan2(s, w)  # half angle of A^-1 B, in [0, pi/2]
    small = s < _SMALL
    s_safe = np.where(small, 1.0, s)
    wsafe = np.where(small, w, 1.0)
    # g = ang / s, with its series (1/w)(1 - s^2/(3w^2) + s^4/(5w^4)) near s = 0
    g = np.where(small, (1.0 - s**2 / (3 * wsafe**2) + s**4 / (5 * wsafe**4)) / wsafe, ang / s_safe)
    m = h * ang  # half angle of E = exp(h L)
    msmall = m < _SMALL
    m_safe = np.where(msmall, 1.0, m)
    k = np.where(msmall, 1.0 - m**2 / 6.0 + m**4 / 120.0, np.sin(m) / m_safe)  # sin(m)/m
    phi = (h * g)[..., None] * v  # E = (k phi, cos m)
    E = np.concatenate([k[..., None] * phi, np.cos(m)[..., None]], axis=-1)
    S = quat_multiply(A, E)
    if not deriv:
        return S, None
    dh = 2.0 - 4.0 * u
    dD = (quat_multiply(quat_conjugate(dA), B) + quat_multiply(quat_conjugate(A), dB)) * sign
    dv, dw = dD[..., :3], dD[..., 3]
    vdv = np.sum(v * dv, axis=-1)  # = s s'
    ds = vdv / s_safe
    dang = w * ds - s * dw  # |D| = 1
    dg_series = -dw / wsafe**2 - 2 * vdv / (3 * wsafe**3) + s**2 * dw / wsafe**4
    dg = np.where(small, dg_series, (dang * s - ang * ds) / s_safe**2)
    dphi = (dh * g + h * dg)[..., None] * v + (h * g)[..., None] * dv
    pdp = np.sum(phi * dphi, axis=-1)  # = m m'
    dm = np.where(msmall, 0.0, pdp / m_safe)
    dk = np.where(msmall, (-1.0 / 3.0 + m**2 / 30.0) * pdp, (m * np.cos(m) - np.sin(m)) / m_safe**2 * dm)
    # d/du cos(m) = -sin(m) m' = -k m m' = -k (phi . phi')
    dE = np.concatenate([dk[..., None] * phi + k[..., None] * dphi, (-k * pdp)[..., None]], axis=-1)
    dS = quat_multiply(dA, E) + quat_multiply(A, dE)
    return S, dS


def _squad_value(qa: Array, pp: Array, tp: Array, u: Array) -> Array:
    """Squad value only, from the two inner slerps stacked: ``qa`` = (q_i, a_i), ``pp`` = their ``p`` partners,
    ``tp`` = their half angles, shapes (..., 2, 4), (..., 2, 4), (..., 2).  Same formula as :func:`_squad_kernel`
    with fewer numpy calls."""
    ang = u[..., None] * tp
    AB = np.cos(ang)[..., None] * qa + np.sin(ang)[..., None] * pp
    A = AB[..., 0, :]
    D = quat_multiply(quat_conjugate(A), AB[..., 1, :])
    # shortest path: fold the sign of w into the vector part
    v = D[..., :3] * np.copysign(1.0, D[..., 3:])
    w = np.abs(D[..., 3])
    s = np.sqrt(np.einsum("...i,...i->...", v, v))
    # E = exp(h log D) = (sin(h ang) v / s, cos(h ang)); sin(h ang)/s is accurate for tiny s, 0/0 only at s = 0
    hang = (2.0 * (u - u * u)) * np.arctan2(s, w)
    k = np.divide(np.sin(hang), s, out=np.zeros_like(s), where=s > 0)
    E = np.concatenate([v * k[..., None], np.cos(hang)[..., None]], axis=-1)
    return quat_multiply(A, E)


def _kks_kernel(
    base: Array, w: Array, c: Array, x: Array, deriv: bool = False
) -> tuple[Array, Array | None]:
    """Cumulative B-spline ``base * prod_j exp(Bc_j w_j)`` for gathered span data.

    ``base`` (..., 4) is the key before the span's first relative rotation, ``w`` (..., 3, 3) the three
    relative rotation vectors, ``c`` (..., 3, 4) the cumulative basis polynomials on the span in the local
    variable ``x`` (coefficients of x^3, x^2, x, 1).  The derivative is per unit ``x``.
    """
    cm = [c[..., m] for m in range(4)]  # the cumulative basis cubics (..., 3), highest power first
    b = horner(cm, x[..., None])
    E = quat_exp(b[..., None] * w)  # (..., 3, 4)
    q = quat_multiply(quat_multiply(quat_multiply(base, E[..., 0, :]), E[..., 1, :]), E[..., 2, :])
    if not deriv:
        return q, None
    db = horner((np.zeros_like(cm[0]), 3.0 * cm[0], 2.0 * cm[1], cm[2]), x[..., None])
    # body angular velocity of R0 E1 E2 E3: Ad(E3^-1 E2^-1) w1 b1' + Ad(E3^-1) w2 b2' + w3 b3'
    e3 = quat_conjugate(E[..., 2, :])
    e23 = quat_multiply(e3, quat_conjugate(E[..., 1, :]))
    om = (
        quat_rotate(e23, w[..., 0, :] * db[..., 0, None])
        + quat_rotate(e3, w[..., 1, :] * db[..., 1, None])
        + w[..., 2, :] * db[..., 2, None]
    )
    return q, 0.5 * quat_multiply(q, _pure(om))


def _kks_value(base: Array, axes: Array, half: Array, c: Array, x: Array) -> Array:
    """Cumulative B-spline value only, from unit axes (..., 3, 3) and half angles (..., 3) of the factors."""
    ang = horner([c[..., m] for m in range(4)], x[..., None]) * half
    E = np.concatenate([axes * np.sin(ang)[..., None], np.cos(ang)[..., None]], axis=-1)  # (..., 3, 4)
    return quat_multiply(quat_multiply(quat_multiply(base, E[..., 0, :]), E[..., 1, :]), E[..., 2, :])


def eval_segments(kind: str, tables: Mapping[str, Array], rows: NDArray[np.intp], u: Array) -> Array:
    """Unit quaternions of a rotation kind at gathered segment rows: the one value formula of each kind.

    Parameters
    ----------
    kind : {"slerp", "squad", "bspline"}
        The curve kind.
    tables : mapping of str to ndarray
        The kind's per-segment tables, named in :data:`SEGMENT_TABLES` (:attr:`QuaternionSpline.segment_tables`
        of one curve, or several curves' tables concatenated along the first axis, as the packed clip sampler
        does): ``slerp`` ``q`` (n, 4) segment start keys, ``p`` (n, 4) their great-circle partners, ``theta``
        (n,) half angles; ``squad`` ``qa`` (n, 2, 4), ``pp`` (n, 2, 4), ``tp`` (n, 2), the same for the keys'
        and the inner quaternions' slerps stacked; ``bspline`` ``base`` (n, 4), ``axes`` (n, 3, 3), ``half``
        (n, 3) and ``c`` (n, 3, 4): the span's base key, the unit axes and half angles of its three relative
        rotations and their cumulative basis cubics (highest power first).
    rows : ndarray of int, shape S
        Segment row of each query.
    u : ndarray, shape S
        Local fraction ``(t - breaks[i]) / (breaks[i + 1] - breaks[i])`` in [0, 1].

    Returns
    -------
    ndarray, shape S + (4,)
    """

    def g(name: str) -> Array:  # row gather (ndarray.take is several times faster than fancy indexing here)
        return tables[name].take(rows, axis=0)

    if kind == "slerp":
        return _slerp_kernel(g("q"), g("p"), g("theta"), u)
    if kind == "squad":
        return _squad_value(g("qa"), g("pp"), g("tp"), u)
    if kind == "bspline":
        return _kks_value(g("base"), g("axes"), g("half"), g("c"), u)
    raise InvalidInputError(f"eval_segments evaluates 'slerp', 'squad' or 'bspline' segments, got {kind!r}")


def continue_rotation(q: Array, omega: Array, dt: Array) -> Array:
    """``exp(dt omega) q``: keep turning from ``q`` (..., 4) at the world angular velocity ``omega`` (..., 3) rad/s
    for ``dt`` (...) seconds (the ``"linear"`` extrapolation of a rotation curve).

    Raises
    ------
    InvalidInputError
        ``dt * omega`` overflows float64 (a query too far from the keys): never a NaN quaternion.
    """
    with np.errstate(over="ignore", invalid="ignore"):
        v = dt[..., None] * omega
        ok = np.isfinite(np.add.reduce(v, axis=None))  # one pass; the full check only when it fails
    if not ok and not np.isfinite(v).all():
        i = int(np.argmax(~np.isfinite(v).all(axis=-1).reshape(-1)))
        raise InvalidInputError(
            f"linear extrapolation of a rotation overflows float64 {float(dt.reshape(-1)[i])!r} s past the end key "
            f"(flat index {i}); query closer to the keys"
        )
    return quat_multiply(quat_exp(v), q)


# ----------------------------------------------------------------------------------------------------------------
# validation


def _check_kind(kind: str) -> str:
    if not isinstance(kind, str):
        raise InvalidInputError(f"kind must be a string, got {type(kind).__name__}")
    k = _ALIASES.get(kind, kind)
    if k not in ROTATION_KINDS:
        raise InvalidInputError(
            f"unknown rotation kind {kind!r}; expected one of {[*ROTATION_KINDS, *_ALIASES]}"
        )
    return k


def check_key_times(times: ArrayLike, name: str = "times") -> Array:
    """Validate key times exactly as the other splines do (1-D, finite, strictly increasing, no near-duplicates;
    messages name the index and the value)."""
    return validate_times(name, times)


def check_quaternion_keys(quats: ArrayLike, n_keys: int, name: str = "quats") -> Array:
    """Validate ``(n_keys, 4)`` quaternion keys; normalize them and make them sign-continuous."""
    q = as_float_array(name, quats, finite=False)
    if q.shape != (n_keys, 4):
        raise InvalidInputError(f"{name} must have shape (n_keys, 4) = ({n_keys}, 4) to match times ({n_keys},); "
                                f"got {q.shape}")
    bad = ~np.isfinite(q)
    if bad.any():
        i, j = (int(x) for x in np.argwhere(bad)[0])
        raise InvalidInputError(f"{name} must be finite; {name}[{i}, {j}]={float(q[i, j])!r}")
    n = np.linalg.norm(q, axis=-1)
    if (n < 1e-6).any():
        i = int(np.argmax(n < 1e-6))
        raise InvalidInputError(f"{name} must be non-zero quaternions (x, y, z, w); {name}[{i}] has norm {n[i]:.3g}")
    q = q / n[:, None]
    # sign continuity: flip each key onto the hemisphere of its predecessor
    d = np.sum(q[1:] * q[:-1], axis=-1)
    flips = np.concatenate([[1.0], np.cumprod(np.where(d < 0, -1.0, 1.0))])
    result: Array = q * flips[:, None]
    return result


# ----------------------------------------------------------------------------------------------------------------
# construction helpers


def _squad_inner(keys: Array, times: Array, periodic: bool) -> tuple[Array, Array]:
    """Outgoing ``a_i`` and incoming ``b_{i+1}`` inner quaternions of every segment (n_seg, 4) each."""
    dt = np.diff(times)
    theta, axis = _half_axis_angle(keys[:-1], keys[1:])
    r = (2.0 * theta)[:, None] * axis  # body rotation vectors of each segment
    n = len(keys)
    omega = np.empty((n, 3))
    omega[0] = r[0] / dt[0]
    omega[-1] = r[-1] / dt[-1]
    if n > 2:
        omega[1:-1] = (r[:-1] + r[1:]) / (times[2:] - times[:-2])[:, None]
    if periodic and n > 2:
        w = (r[-1] + r[0]) / (dt[-1] + dt[0])
        omega[0] = omega[-1] = w
    a = quat_multiply(keys[:-1], quat_exp(0.5 * (omega[:-1] * dt[:, None] - r)))
    b = quat_multiply(keys[1:], quat_exp(0.5 * (r - omega[1:] * dt[:, None])))
    return a, b


def _local_basis(knots: Array, degree: int, span: NDArray[np.intp], x: Array) -> Array:
    """The ``degree + 1`` non-zero B-spline basis values ``B_{span-degree..span}`` at ``x`` (M,): (M, degree + 1).

    Cox-de Boor in the triangular form of Piegl & Tiller (A2.2), vectorized over the points; ``span`` holds
    ``knots[span] <= x < knots[span + 1]``.  Memory O(M degree), whatever the number of keys.
    """
    M = x.shape[0]
    N = np.ones((M, 1))
    left = np.zeros((M, degree + 1))
    right = np.zeros((M, degree + 1))
    for j in range(1, degree + 1):  # loop over the degree (<= 3), not over keys or points
        left[:, j] = x - knots[span + 1 - j]
        right[:, j] = knots[span + j] - x
        saved = np.zeros(M)
        new = np.empty((M, j + 1))
        for r in range(j):
            temp = N[:, r] / (right[:, r + 1] + left[:, j - r])
            new[:, r] = saved + right[:, r + 1] * temp
            saved = left[:, j - r] * temp
        new[:, j] = saved
        N = new
    return N


def _kks_setup(keys: Array, times: Array) -> tuple[Array, Array, Array, Array, int]:
    """Breakpoints, span base keys, relative rotation vectors and cumulative basis polynomials.

    Returns ``breaks`` (n_span + 1,), ``base`` (n_span, 4), ``w`` (n_span, 3, 3), ``c`` (n_span, 3, 4) and the
    degree.  Degrees below 3 are padded with zero relative rotations so every span uses three factors.
    """
    n = len(keys)
    deg = min(3, n - 1)
    t0, t1 = times[0], times[-1]
    # clamped knot vector; interior knots = averages of `deg` consecutive interior key times (taken relative to
    # t0, so huge time offsets keep their precision)
    rel_t = times[1:-1] - t0
    interior = t0 + np.convolve(rel_t, np.full(deg, 1.0 / deg), mode="valid") if n > deg + 1 else np.zeros(0)
    knots = np.concatenate([np.full(deg + 1, t0), interior, np.full(deg + 1, t1)])
    breaks = np.unique(knots)
    n_span = len(breaks) - 1
    theta, axis = _half_axis_angle(keys[:-1], keys[1:])
    rel = (2.0 * theta)[:, None] * axis  # rel[j-1] = log(q_{j-1}^-1 q_j), j = 1..n-1
    # the basis is a cubic on each span: sample it at 4 inner points and fit it in x = (t - a) / (b - a)
    xs = np.array([0.125, 0.375, 0.625, 0.875])
    Vinv = np.linalg.inv(np.vander(xs, 4))  # columns x^3, x^2, x, 1
    a, b = breaks[:-1], breaks[1:]
    m = np.searchsorted(knots, a, side="right") - 1  # knots[m] <= a < knots[m+1]
    first = m - deg  # first non-zero basis function on each span
    pts = (a[:, None] + xs * (b - a)[:, None]).ravel()  # (n_span * 4,)
    Bl = _local_basis(knots, deg, np.repeat(m, 4), pts).reshape(n_span, 4, deg + 1)
    # cumulative basis Bc_{first+f} = sum_{k >= f} of the local values (the ones after the span are 0)
    cum = np.cumsum(Bl[..., ::-1], axis=-1)[..., ::-1]
    base = keys[first]
    w = np.zeros((n_span, 3, 3))
    c = np.zeros((n_span, 3, 4))
    for f in range(1, deg + 1):
        c[:, 3 - deg + f - 1] = cum[:, :, f] @ Vinv.T
        w[:, 3 - deg + f - 1] = rel[first + f - 1]
    return breaks, base, w, c, deg


# ----------------------------------------------------------------------------------------------------------------
# the public classes


class QuaternionSpline:
    """An immutable rotation curve through (or, for ``"bspline"``, near) quaternion keys.

    Build it with :func:`make_rotation`.  Call ``s(t)`` with times of any shape ``S`` (seconds) to get unit
    quaternions ``S + (4,)`` (x, y, z, w); ``s(t, nu=1)`` gives the world-frame angular velocity ``S + (3,)``
    in rad/s.  It follows the :class:`~animkit.splines.Spline` protocol; :meth:`derivative` is an
    :class:`AngularVelocity`.

    Attributes
    ----------
    kind : str
        One of :data:`ROTATION_KINDS`.
    knots : ndarray, shape (n_keys,)
        Key times (seconds), read-only.
    keys : ndarray, shape (n_keys, 4)
        Normalized, sign-continuous keys, read-only.
    extrapolate : str
        One of :data:`EXTRAPOLATION_MODES`.
    value_shape : tuple
        ``(4,)``.
    """

    value_shape: tuple[int, ...] = (4,)

    def __init__(self, kind: str, knots: Array, keys: Array, extrapolate: str = "hold") -> None:
        self.kind = kind
        self.extrapolate = extrapolate
        self.knots = knots
        self.keys = keys
        self._data: dict[str, Array] = {}
        n = len(knots)
        if n >= 2 and kind in ("slerp", "squad"):
            theta, axis = _half_axis_angle(keys[:-1], keys[1:])
            self._data.update(q=keys[:-1], p=quat_multiply(keys[:-1], _pure(axis)), theta=theta)
            if kind == "squad":
                periodic = extrapolate == "cycle" and float(abs(np.dot(keys[0], keys[-1]))) > 1 - 1e-15
                a, b = _squad_inner(keys, knots, periodic)
                ph, ax2 = _half_axis_angle(a, b)
                pa = quat_multiply(a, _pure(ax2))
                self._data.update(a=a, pa=pa, phi=ph,
                                  qa=np.stack([keys[:-1], a], axis=1),  # both inner slerps in one pass
                                  pp=np.stack([self._data["p"], pa], axis=1),
                                  tp=np.stack([theta, ph], axis=1))
        elif n >= 2 and kind == "bspline":
            breaks, base, w, c, _deg = _kks_setup(keys, knots)
            half = 0.5 * np.sqrt(np.sum(w * w, axis=-1))  # (n_span, 3) half angles of the relative rotations
            axes = np.where(half[..., None] > 0, w / np.where(half > 0, 2.0 * half, 1.0)[..., None], 0.0)
            self._data.update(breaks=breaks, base=base, w=w, c=c, half=half, axes=axes)
        self._h = np.diff(self.breaks) if n >= 2 else np.zeros(0)
        for arr in (self.knots, self.keys, self._h, *self._data.values()):
            arr.flags.writeable = False
        self._frozen = True

    def __setattr__(self, name: str, value: Any) -> None:
        if getattr(self, "_frozen", False):
            raise AttributeError("QuaternionSpline is immutable; build a new one with make_rotation")
        object.__setattr__(self, name, value)

    def __reduce__(self) -> tuple[Any, ...]:
        return (QuaternionSpline, (self.kind, self.knots, self.keys, self.extrapolate))

    def __repr__(self) -> str:
        return (f"QuaternionSpline(kind={self.kind!r}, n_keys={len(self.knots)}, "
                f"range=[{self.knots[0]:g}, {self.knots[-1]:g}], extrapolate={self.extrapolate!r})")

    @property
    def n_keys(self) -> int:
        return len(self.knots)

    @property
    def breaks(self) -> Array:
        """Segment boundaries: the key times, or the B-spline's distinct knots for ``"bspline"``."""
        return self._data["breaks"] if self.kind == "bspline" else self.knots

    @property
    def segment_tables(self) -> dict[str, Array]:
        """The per-segment tables :func:`eval_segments` reads for this kind (names in :data:`SEGMENT_TABLES`;
        row ``i`` is the segment ``breaks[i] .. breaks[i + 1]``), read-only.  Empty for ``"step"`` and one key."""
        return {name: self._data[name] for name in SEGMENT_TABLES.get(self.kind, ()) if name in self._data}

    # -- evaluation ------------------------------------------------------------------------------------------
    def _eval_in_range(self, tm: Array, deriv: bool) -> tuple[Array, Array | None]:
        """Quaternions at times already inside the key range, and world angular velocity if ``deriv``."""
        keys, d = self.keys, self._data
        n = len(self.knots)
        if n == 1 or self.kind == "step":
            idx = np.clip(np.searchsorted(self.knots, tm, side="right") - 1, 0, n - 1)
            q = keys.take(idx, axis=0)
            return q, (np.zeros((*tm.shape, 3)) if deriv else None)
        br = self.breaks
        idx = np.clip(np.searchsorted(br, tm, side="right") - 1, 0, len(br) - 2)
        h = self._h.take(idx)
        u = (tm - br.take(idx)) / h
        if not deriv:
            return eval_segments(self.kind, d, idx, u), None

        def g(name: str) -> Array:
            return d[name].take(idx, axis=0)

        if self.kind == "slerp":
            q, dq = _slerp_kernel_d(g("q"), g("p"), g("theta"), u)
        elif self.kind == "squad":
            q, dq1 = _squad_kernel(g("q"), g("p"), g("theta"), g("a"), g("pa"), g("phi"), u, True)
            assert dq1 is not None
            dq = dq1
        else:
            q, dq1 = _kks_kernel(g("base"), g("w"), g("c"), u, True)
            assert dq1 is not None
            dq = dq1
        omega = 2.0 * quat_multiply(dq, quat_conjugate(q))[..., :3] / h[..., None]
        return q, omega

    def __call__(self, t: ArrayLike, nu: int = 0, *, backend: str | None = None) -> Array:
        """Evaluate at times ``t`` (any shape ``S``, seconds).

        Parameters
        ----------
        t : array_like
            Query times.
        nu : {0, 1}
            0: unit quaternions ``S + (4,)``; 1: world-frame angular velocity ``S + (3,)`` in rad/s.
        backend : str, optional
            Validated (rotation curves evaluate with numpy; clips sample them compiled, see
            :meth:`animkit.animation.Clip.sample`).
        """
        check_backend(backend)
        if nu == 0:
            return self._evaluate(t, False)[0]
        if nu == 1:
            return self.angular_velocity(t)
        raise InvalidInputError(f"nu must be 0 (rotation) or 1 (angular velocity) for a rotation curve, got {nu!r}")

    def angular_velocity(self, t: ArrayLike, frame: str = "world") -> Array:
        """Analytic angular velocity ``S + (3,)`` in rad/s, in the ``"world"`` or ``"body"`` frame.

        World: ``dR/dt R^T = [omega]x``; body: ``R^T dR/dt = [omega_b]x``, ``omega = R omega_b``.  At a key
        where the curve is only C0 (``"slerp"``, ``"step"``) the value of the segment starting there is returned.
        """
        if frame not in ("world", "body"):
            raise InvalidInputError(f"frame must be 'world' or 'body', got {frame!r}")
        q, om = self._evaluate(t, True)
        assert om is not None
        if frame == "body":
            om = quat_rotate(quat_conjugate(q), om)
        return om

    def _evaluate(self, t: ArrayLike, deriv: bool) -> tuple[Array, Array | None]:
        tt = as_float_array("t", t)
        t0, t1 = float(self.knots[0]), float(self.knots[-1])
        tm, dmap = wrap_time(tt, t0, t1, self.extrapolate, return_sign=True)
        q, om = self._eval_in_range(tm, deriv or self.extrapolate == "linear")
        if self.extrapolate == "linear" and len(self.knots) > 1:
            assert om is not None
            q = continue_rotation(q, om, tt - tm)
            dmap = np.ones_like(tt)
        if deriv:
            assert om is not None
            om = om * dmap[..., None]
        return q, (om if deriv else None)

    def derivative(self, nu: int = 1) -> AngularVelocity:
        """The world-frame angular velocity as a curve of its own (an :class:`AngularVelocity`, rad/s); ``nu``
        must be 1 (a rotation curve has no analytic angular acceleration)."""
        if nu != 1:
            raise InvalidInputError(f"a rotation curve's derivative() is its angular velocity: nu must be 1, got {nu!r}")
        return AngularVelocity(self)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description (kind, extrapolate, times, keys)."""
        return {"kind": self.kind, "extrapolate": self.extrapolate, "times": self.knots.tolist(),
                "values": self.keys.tolist()}


class AngularVelocity:
    """The world-frame angular velocity of a :class:`QuaternionSpline`, as a curve (``derivative()``).

    ``w(t)`` is ``rotation(t, nu=1)``: ``S + (3,)`` rad/s, with the rotation curve's knots and extrapolation
    (zero outside under ``"hold"``).  It has no derivative of its own (rotation curves give no analytic angular
    acceleration): ``w(t, nu>=1)`` and :meth:`derivative` raise.
    """

    value_shape: tuple[int, ...] = (3,)
    kind = "angular-velocity"

    def __init__(self, rotation: QuaternionSpline) -> None:
        self.rotation = rotation

    def __repr__(self) -> str:
        return f"AngularVelocity({self.rotation!r})"

    @property
    def knots(self) -> Array:
        return self.rotation.knots

    @property
    def extrapolate(self) -> str:
        return self.rotation.extrapolate

    def __call__(self, t: ArrayLike, nu: int = 0, *, backend: str | None = None) -> Array:
        """Angular velocity ``S + (3,)`` rad/s at times of shape ``S`` (``nu`` must be 0)."""
        if nu != 0:
            raise InvalidInputError(f"an angular velocity curve has no analytic derivative (nu must be 0, got {nu!r})")
        return self.rotation(t, 1, backend=backend)

    def derivative(self, nu: int = 1) -> AngularVelocity:
        """Not available: rotation curves give no analytic angular acceleration (always raises)."""
        raise InvalidInputError("an angular velocity curve has no analytic derivative (angular acceleration)")


def make_rotation(kind: str, times: ArrayLike, quats: ArrayLike, *, extrapolate: str = "hold") -> QuaternionSpline:
    """Build a rotation curve.

    Parameters
    ----------
    kind : {"step", "slerp", "squad", "bspline"}
        Interpolation (aliases: ``"linear"`` = slerp, ``"catmull-rom"`` = squad, ``"kks"`` = bspline); see the
        module docstring for the continuity each gives.
    times : array_like, shape (n_keys,)
        Strictly increasing key times in seconds (gaps of at least 1e-9 of the span).
    quats : array_like, shape (n_keys, 4)
        Keys ``(x, y, z, w)``; normalized, and flipped where needed so consecutive keys lie in one hemisphere.
    extrapolate : {"hold", "linear", "cycle", "ping-pong"}
        Behaviour outside ``[times[0], times[-1]]``.  With ``"cycle"`` and matching first and last keys, squad uses
        wrapped tangents at the seam, so the loop is C1.

    Returns
    -------
    QuaternionSpline

    Raises
    ------
    InvalidInputError
        0 keys, unsorted / duplicate / near-duplicate times (naming the index), NaN/Inf, zero quaternions, or
        shapes that do not match (both shapes named).
    """
    k = _check_kind(kind)
    mode = check_mode(extrapolate)
    t = check_key_times(times)
    q = check_quaternion_keys(quats, len(t))
    return QuaternionSpline(k, t.copy(), q, mode)
