"""Joint values from local rotations: the inverse of the joint part of forward kinematics, with one continuity rule.

Forward kinematics (:mod:`animkit.rig.fk`) builds each joint's bone-to-parent transform from its pose row::

    parent_from_bone = T(offset + translation + s u) @ R_rest @ A @ R_joint(pose) @ A^T,   u = R_rest A joint_axis

with ``R_joint`` the Euler product in the joint's order (ball / free), the rotation about ``joint_axis`` by
``pose[0]`` (hinge), identity (fixed, piston) and ``s = pose[0]`` for a piston (0 otherwise).
:func:`joint_angles_from_local` goes back: from local rotations (or transforms) to pose rows.

Every rotation has many pose rows: each angle may move by 2 pi, a Tait-Bryan triple ``(a, b, c)`` (sequence
order, ``b`` the middle angle) equals ``(a + pi, pi - b, c + pi)`` and a proper Euler triple equals
``(a + pi, -b, c + pi)``; at gimbal lock (middle angle at +-pi/2, or 0 / pi for proper orders) only ``a + q c``
is fixed (``q = +-1``).  The **continuity rule** picks, among all of them, the one nearest (Euclidean distance of
the angle differences wrapped into [-pi, pi)) to a reference: the previous frame's result along a sequence of
frames, or a given reference.  Without a reference the first frame takes the principal values (Tait-Bryan:
middle angle in [-pi/2, pi/2], outer angles in (-pi, pi]; hinge angle in [-pi, pi]).  Joints with fewer than
three active Euler components (BVH joints with one or two rotation channels) take, frame by frame, the branch
whose inactive components are nearest 0 (the one their rotation can be written in), and only move by 2 pi.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._shapes import as_float_array
from ..errors import InvalidInputError
from ..transforms.euler import euler_from_matrix, matrix_from_euler, matrix_from_euler_seq
from ..transforms.quaternion import matrix_from_quat, quat_from_matrix
from .fk import parent_from_bone_transforms
from .skeleton import Skeleton, euler_angle_index

__all__ = ["joint_angles_from_local", "joint_euler_from_matrix", "joint_rotations", "matrix_from_joint_euler"]

Array = NDArray[np.float64]

_TWO_PI = 2.0 * np.pi
# |cos b| (Tait-Bryan) or |sin b| (proper) below this is gimbal lock: the same threshold euler_from_matrix uses
_LOCK = 1e-7
_AX = {"X": 0, "Y": 1, "Z": 2}


def matrix_from_joint_euler(angles: ArrayLike, order: str) -> Array:
    """Rotation matrices (..., 3, 3) of pose components (..., 3) of a joint with Euler ``order``.

    Tait-Bryan orders read the angles by axis, proper Euler orders in sequence (see
    :func:`animkit.rig.skeleton.euler_angle_index`).
    """
    if len(set(order)) == 3:
        return matrix_from_euler(angles, order)
    return matrix_from_euler_seq(angles, order)


def joint_euler_from_matrix(m: ArrayLike, order: str) -> Array:
    """Inverse of :func:`matrix_from_joint_euler`: principal values, no continuity (no gimbal-lock warning).

    Use :func:`joint_angles_from_local` for sequences of frames (it applies the continuity rule).
    """
    if len(set(order)) == 3:
        return euler_from_matrix(m, order, warn=False)
    from scipy.spatial.transform import Rotation

    mm = np.asarray(m, dtype=float)
    flat = mm.reshape(-1, 3, 3)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # scipy warns at gimbal lock
        out = Rotation.from_matrix(flat).as_euler(order) if len(flat) else np.zeros((0, 3))
    return np.asarray(out, dtype=float).reshape(*mm.shape[:-2], 3)


def joint_rotations(skeleton: Skeleton, pose: ArrayLike, *, joints: Sequence[int | str] | None = None) -> Array:
    """The joint rotations ``R_joint`` (..., n, 3, 3) that forward kinematics applies for pose rows (..., J, 3).

    ``R_joint`` acts in the joint's axes frame: ``parent_from_bone = T(...) R_rest A R_joint A^T``.  Ball / free:
    the Euler product in the joint's order; hinge: the rotation about ``joint_axis`` by component 0; piston and
    fixed: identity.  Its quaternion is what :func:`animkit.rig.forward_kinematics` takes as a quaternion pose
    and what the ``bones/<bone>/rotation`` channel holds; :func:`joint_angles_from_local` with
    ``frame="joint"`` inverts it.  ``joints`` selects the output joints (default all).
    """
    sel = _selection(skeleton, joints)
    p = as_float_array("pose", pose, trailing=(skeleton.n_bones, 3))
    pfb = parent_from_bone_transforms(skeleton, p)
    local = pfb[..., :3, :3] if joints is None else pfb[..., sel, :3, :3]
    axes = np.asarray(skeleton.axes)[sel]
    ra = matrix_from_quat(np.asarray(skeleton.rest_rotations)[sel]) @ axes
    if _is_identity(ra) and _is_identity(axes):  # BVH rigs: R_joint is the local rotation itself
        return np.ascontiguousarray(local)
    return np.asarray(np.swapaxes(ra, -1, -2) @ local @ axes)


def _is_identity(m: Array) -> bool:
    """Every matrix of ``m`` (..., 3, 3) is exactly the identity (a product with it changes nothing)."""
    return bool(np.array_equal(m, np.broadcast_to(np.eye(3), m.shape)))


def _selection(skeleton: Skeleton, joints: Sequence[int | str] | None) -> NDArray[np.int64]:
    if joints is None:
        return np.arange(skeleton.n_bones)
    sel = np.asarray([skeleton.index(j) if isinstance(j, str) else int(j) for j in joints], dtype=np.int64)
    if sel.size and (sel.min() < 0 or sel.max() >= skeleton.n_bones):
        raise InvalidInputError(f"joints must be indices in [0, {skeleton.n_bones}) or names, got {list(joints)}")
    return sel


def _wrap(x: Array) -> Array:
    """Angles wrapped into [-pi, pi)."""
    return np.remainder(x + np.pi, _TWO_PI) - np.pi


def _dist2(u: Array, v: Array) -> Array:
    """Squared distance of angle triples (..., 3), each difference wrapped into [-pi, pi] (only compared)."""
    d = np.subtract(u, v)
    w = d * (1.0 / _TWO_PI)
    np.rint(w, out=w)
    w *= -_TWO_PI
    d += w
    d *= d
    return np.asarray(d.sum(axis=-1))


def _unwrap(p: Array) -> Array:
    """``np.unwrap(p, axis=0)`` (the same arithmetic), run only on the columns with a step of pi or more (the
    others it leaves as they are)."""
    flat = p.reshape(p.shape[0], -1)
    out = np.array(flat, copy=True)
    if p.shape[0] > 1:
        jumps = np.flatnonzero((np.abs(np.diff(flat, axis=0)) >= np.pi).any(axis=0))
        if jumps.size:
            out[:, jumps] = np.unwrap(flat[:, jumps], axis=0)
    return out.reshape(p.shape)


class _Order:
    """Branch and gimbal structure of one Euler order, in sequence layout ``(a, b, c)`` (factor 0, 1, 2)."""

    def __init__(self, order: str) -> None:
        self.order = order
        self.index = np.asarray(euler_angle_index(order))  # sequence k -> pose component
        self.proper = len(set(order)) != 3
        i, j = _AX[order[0]], _AX[order[1]]
        self.eps = 1.0 if (j - i) % 3 == 1 else -1.0

    def alt(self, s: Array) -> Array:
        """The other branch of triples ``s`` (..., 3): same rotation."""
        out = s + np.pi
        out[..., 1] = -s[..., 1] if self.proper else np.pi - s[..., 1]
        return out

    def lock(self, s: Array) -> tuple[NDArray[np.bool_], Array]:
        """(gimbal-locked mask (...), q (...)) where only ``a + q c`` is determined."""
        b = s[..., 1]
        if self.proper:
            return np.abs(np.sin(b)) < _LOCK, np.where(np.cos(b) >= 0, 1.0, -1.0)
        return np.abs(np.cos(b)) < _LOCK, self.eps * np.where(np.sin(b) >= 0, 1.0, -1.0)


def _project(s: Array, ref: Array, q: Array) -> Array:
    """Locked triples ``s`` (k, 3) moved along their lock family to the member nearest ``ref`` (k, 3).

    The family is ``{(a, b, c): a + q c = const (mod 2 pi)}``; the nearest member keeps ``b`` (shifted by 2 pi
    towards the reference) and splits the change of ``a + q c`` evenly between ``a`` and ``c``.
    """
    delta = _wrap((s[:, 0] + q * s[:, 2]) - (ref[:, 0] + q * ref[:, 2]))
    out = np.empty_like(s)
    out[:, 0] = ref[:, 0] + 0.5 * delta
    out[:, 2] = ref[:, 2] + 0.5 * q * delta
    out[:, 1] = s[:, 1] + _TWO_PI * np.round((ref[:, 1] - s[:, 1]) / _TWO_PI)
    return out


def _continuous_triples(s: Array, od: _Order, active: NDArray[np.bool_], ref: Array | None, chain: bool
                        ) -> Array:
    """Apply the continuity rule to Euler triples in sequence layout.

    ``chain=True``: ``s`` is (F, M, 3), frames along axis 0, ``ref`` (M, 3) or None.  ``chain=False``: ``s`` is
    (M, 3) and ``ref`` (M, 3) or None.  ``active`` (M, 3): the columns' active components (sequence layout).
    Columns with all three active may take the other branch and move along a lock; the others take, per frame,
    the branch whose inactive components are nearest 0 (the one their rotation is representable in).
    """
    full: NDArray[np.bool_] = np.asarray(active.all(axis=-1))
    if not full.all():
        alt0 = od.alt(s)
        off = ~active
        d_s = np.sum(np.where(off, _wrap(s), 0.0) ** 2, axis=-1)
        d_a = np.sum(np.where(off, _wrap(alt0), 0.0) ** 2, axis=-1)
        s = np.where((~full & (d_a < d_s))[..., None], alt0, s)
    if not chain:
        if ref is None:
            return s  # principal values
        locked, q = od.lock(s)
        locked &= full
        p = s.copy()
        if locked.any():
            p[locked] = _project(s[locked], ref[locked], q[locked])
        alt = od.alt(p)
        flip = full & (_dist2(alt, ref) < _dist2(p, ref) - 1e-12)
        p = np.where(flip[..., None], alt, p)
        return p + _TWO_PI * np.round((ref - p) / _TWO_PI)
    F = s.shape[0]
    p = s.copy()
    locked, q = od.lock(s)
    locked &= full[None, :]
    # the one sequential part: a locked frame's member depends on the frame before it (only locked frames loop)
    for f in np.flatnonzero(locked.any(axis=1)).tolist():
        cols = locked[f]
        prev = p[f - 1, cols] if f > 0 else (None if ref is None else ref[cols])
        if prev is not None:
            p[f, cols] = _project(p[f, cols], prev, q[f, cols])
    # branch: frame f takes the other branch of its raw triple when that is nearer to frame f-1's raw triple;
    # the branches compose (both maps are isometries), so the parity of the flips so far picks each frame's branch
    alt = od.alt(p)
    if ref is not None:
        prev_raw = np.concatenate([ref[None], p[:-1]], axis=0)
        flip = _dist2(alt, prev_raw) < _dist2(p, prev_raw) - 1e-12
    else:
        flip = np.zeros(p.shape[:2], dtype=bool)
        if F > 1:
            flip[1:] = _dist2(alt[1:], p[:-1]) < _dist2(p[1:], p[:-1]) - 1e-12
    flip &= full[None, :]
    odd = (np.cumsum(flip, axis=0) % 2).astype(bool)
    chosen = np.where(odd[..., None], alt, p)
    # 2 pi: every angle nearest the one before it (np.unwrap), the first one nearest the reference
    if ref is not None:
        return _unwrap(np.concatenate([ref[None], chosen], axis=0))[1:]
    return _unwrap(chosen)


def _continuous_angles(theta: Array, ref: Array | None, chain: bool) -> Array:
    """Single angles (F, M) (chain) or (M,) nearest (mod 2 pi) to the previous frame / the reference."""
    if not chain:
        return theta if ref is None else theta + _TWO_PI * np.round((ref - theta) / _TWO_PI)
    if ref is not None:
        return _unwrap(np.concatenate([ref[None], theta], axis=0))[1:]
    return _unwrap(theta)


def joint_angles_from_local(
    skeleton: Skeleton,
    local: ArrayLike,
    *,
    frame: str = "parent",
    joints: Sequence[int | str] | None = None,
    reference: ArrayLike | None = None,
    chain: bool = True,
) -> Array:
    """Pose rows (..., n, 3) of the joints' local rotations or transforms, continuous over frames.

    Parameters
    ----------
    skeleton : Skeleton
    local : array_like, shape (..., n, 3, 3) or (..., n, 4, 4)
        One rotation matrix (or rigid transform) per selected joint, ``n = len(joints)`` (default: all J).
        ``frame="parent"``: the joint's bone-to-parent transform as :func:`animkit.rig.forward_kinematics`
        builds it (``parent_from_bone``; rotation ``R_rest A R_joint A^T``, translation
        ``offset + translation + s u`` with ``u = R_rest A joint_axis``).  ``frame="joint"``: the joint rotation
        ``R_joint`` itself, in the joint's axes frame (what a quaternion pose of ``forward_kinematics`` and the
        ``bones/<bone>/rotation`` channel hold); a 4x4 translation is then the piston displacement in that frame.
    frame : {"parent", "joint"}
    joints : sequence of int or str, optional
        The joints ``local`` describes (indices or names); default every joint, in skeleton order.
    reference : array_like, optional
        Pose rows to stay nearest to.  With ``chain=True``: shape (n, 3) (or broadcastable to one frame,
        ``batch[1:] + (n, 3)``) for frame 0; later frames stay nearest to the frame before them.  With
        ``chain=False``: broadcastable to the output; every entry stays nearest to its own reference (without
        one: the principal values).
    chain : bool
        True (default): axis 0 of the batch is time, and the continuity rule follows it (see the module
        docstring).  A single pose (no batch axis) only uses ``reference``.  False: no time axis.

    Returns
    -------
    ndarray, shape (..., n, 3)
        Radians (pistons: length).  Ball / free joints: Euler angles in the joint's order and pose layout
        (Tait-Bryan by axis, proper Euler in sequence), inactive components (``dof_mask``) 0.  Hinge: the twist
        about ``joint_axis`` (swing-twist; a rotation off the axis loses its swing) in component 0.  Piston: the
        slide along its axis in component 0 (0 for 3x3 input, which carries no translation), assuming no
        translation channel along the axis.  Fixed: zeros.

    Raises
    ------
    InvalidInputError
        Wrong shapes, non-finite values, unknown joints or a bad ``frame``.
    """
    if frame not in ("parent", "joint"):
        raise InvalidInputError(f"frame must be 'parent' or 'joint', got {frame!r}")
    sel = _selection(skeleton, joints)
    n = sel.size
    m = as_float_array("local", local)
    if m.ndim < 3 or m.shape[-2:] not in ((3, 3), (4, 4)) or m.shape[-3] != n:
        raise InvalidInputError(f"local must have shape (..., {n}, 3, 3) or (..., {n}, 4, 4), got {m.shape}")
    batch = m.shape[:-3]
    rot = m[..., :3, :3]
    trans = m[..., :3, 3] if m.shape[-1] == 4 else None
    axes = np.asarray(skeleton.axes)[sel]
    rest = matrix_from_quat(np.asarray(skeleton.rest_rotations)[sel])
    if frame == "parent" and not (_is_identity(rest) and _is_identity(axes)):
        # R_joint = A^T R_rest^T R_local A
        pre = np.swapaxes(rest @ axes, -1, -2)
        r_joint: Array = np.asarray(pre @ rot @ axes, dtype=float)
    else:  # frame "joint", or "parent" with identity rest rotations and axes (BVH): R_joint = R_local
        r_joint = np.asarray(rot, dtype=float)

    # frames along axis 0 (a single pose is one frame), every other batch axis with the joints into columns
    if chain:
        F = batch[0] if batch else 1
        inner = batch[1:]
        ref = None
        if reference is not None:
            ref = np.broadcast_to(as_float_array("reference", reference), (*inner, n, 3))
    else:
        F = 1
        inner = batch
        ref = None
        if reference is not None:
            ref = np.broadcast_to(as_float_array("reference", reference), (*batch, n, 3))
    cols = int(np.prod(inner, dtype=np.int64)) * n
    rj = r_joint.reshape(F, cols, 3, 3)
    rf = None if ref is None else np.asarray(ref, dtype=float).reshape(cols, 3)
    out = np.zeros((F, cols, 3))
    joint_of_col = np.tile(sel, cols // n) if n else sel
    kinds = [skeleton.joint_kinds[int(j)] for j in sel]
    mask = np.asarray(skeleton.dof_mask)[sel]

    # ball / free: Euler per order group
    by_order: dict[str, list[int]] = {}
    for k, j in enumerate(sel.tolist()):
        if kinds[k] in ("ball", "free"):
            by_order.setdefault(skeleton.euler_orders[j], []).append(k)
    for order, ks in by_order.items():
        od = _Order(order)
        cmask = np.isin(np.arange(cols) % n, ks) if n else np.zeros(0, dtype=bool)
        c_idx = np.flatnonzero(cmask)
        every = c_idx.size == cols  # one order for every column (BVH): slices, not gathers
        cs: slice | NDArray[np.int64] = slice(None) if every else c_idx
        raw = joint_euler_from_matrix(rj[:, cs], order)  # pose layout
        s = raw[..., od.index]  # sequence layout
        active = mask[c_idx % n][:, od.index]
        rs = None if rf is None else rf[cs][..., od.index]
        if chain:
            res = _continuous_triples(s, od, active, rs, True)
        else:
            res = _continuous_triples(s[0], od, active, rs, False)[None]
        if every:
            out[..., od.index] = res
            continue
        pose = np.empty_like(res)
        pose[..., od.index] = res
        out[:, c_idx] = pose
    # hinge: twist about the joint axis
    hinge = [k for k in range(n) if kinds[k] == "hinge"]
    if hinge:
        c_idx = np.flatnonzero(np.isin(np.arange(cols) % n, hinge))
        q = quat_from_matrix(rj[:, c_idx])
        q = np.where(q[..., 3:] < 0, -q, q)
        ax = np.asarray(skeleton.joint_axis)[joint_of_col[c_idx]]
        theta = 2.0 * np.arctan2(np.sum(q[..., :3] * ax, axis=-1), q[..., 3])
        r0 = None if rf is None else rf[c_idx, 0]
        out[:, c_idx, 0] = _continuous_angles(theta if chain else theta[0], r0, chain)
    # piston: slide along the joint axis
    piston = [k for k in range(n) if kinds[k] == "piston"]
    if piston and trans is not None:
        c_idx = np.flatnonzero(np.isin(np.arange(cols) % n, piston))
        tj = trans.reshape(F, cols, 3)[:, c_idx]
        jj = joint_of_col[c_idx]
        jax = np.asarray(skeleton.joint_axis)[jj]
        if frame == "parent":
            u = np.einsum("kij,kj->ki", rest[c_idx % n] @ axes[c_idx % n], jax)
            out[:, c_idx, 0] = np.sum((tj - np.asarray(skeleton.offsets)[jj]) * u, axis=-1)
        else:
            out[:, c_idx, 0] = np.sum(tj * jax, axis=-1)
    full_mask = np.asarray(skeleton.dof_mask)[joint_of_col]
    out = np.where(full_mask, out, 0.0)
    return out.reshape(*batch, n, 3)
