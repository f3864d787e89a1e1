"""Compiled building blocks of forward kinematics (numba): the DoF walk of :mod:`animkit.rig.dofs`.

Importing this module imports numba (and compiles or loads the kernels on first call): only code that the
backend policy (:mod:`animkit.backend`) sent to numba imports it.  Other packages' compiled kernels call
:func:`walk` from their own ``@numba.njit`` code (IK's damped least squares does, once per iteration), so the
rig's walk is the only compiled FK.  The numpy twin is :mod:`animkit.rig._fk_numpy`; the tests hold them equal.

Parameters of a skeleton come from :func:`params` (cached on its :class:`~animkit.rig.dofs.DofModel`):

* ``ip`` (J, 2) int64: parent, plain (1 when ``pre`` and ``post`` are the identity);
* ``fp`` (J, 21) float: ``pre`` 3x3 (row-major), ``post`` 3x3, offset (3);
* ``dp`` (D, 4) int64: kind (0 rotation, 1 slide, 2 translation), axis (0-2), pose component (0-2), joint;
* ``js`` (J + 1,) int64: the DoFs of joint ``j`` are ``js[j]:js[j + 1]``.
"""

from __future__ import annotations

from typing import Any

import numba
import numpy as np

from .dofs import DofModel

__all__ = ["fk_batch", "params", "walk"]


def params(model: DofModel, dtype: Any = np.float64) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(ip, fp, dp, js)`` of ``model`` for :func:`walk` and :func:`fk_batch` (see the module docstring);
    ``dtype`` (``np.float64`` or ``np.float32``) is that of ``fp`` and of the arithmetic."""
    key = ("kernel params", dtype)
    hit = model._plans.get(key)
    if hit is not None:
        return hit  # type: ignore[no-any-return]
    n = model.n_joints
    ip = np.ascontiguousarray(np.column_stack([model.parents, model.plain.astype(np.int64)]).reshape(n, 2),
                              dtype=np.int64)
    fp = np.ascontiguousarray(np.concatenate([model.pre_rotation.reshape(n, 9), model.post_rotation.reshape(n, 9),
                                              model.offsets.reshape(n, 3)], axis=1), dtype=dtype)
    comp = np.where(model.source < 3 * n, model.source - 3 * model.joint, model.axis)
    dp = np.ascontiguousarray(np.column_stack([model.kind, model.axis, comp, model.joint]).reshape(-1, 4),
                              dtype=np.int64)
    js = np.ascontiguousarray(model.joint_start, dtype=np.int64)
    out = (ip, fp, dp, js)
    model._plans[key] = out
    return out


@numba.njit(cache=True, nogil=True)
def _rot_cols(r00, r01, r02, r10, r11, r12, r20, r21, r22, axis, c, s):  # type: ignore[no-untyped-def]
    # R @ R_axis(angle): the two columns other than `axis` mix (the generated numpy walk does the same)
    if axis == 0:
        r01, r02 = r01 * c + r02 * s, r02 * c - r01 * s
        r11, r12 = r11 * c + r12 * s, r12 * c - r11 * s
        r21, r22 = r21 * c + r22 * s, r22 * c - r21 * s
    elif axis == 1:
        r02, r00 = r02 * c + r00 * s, r00 * c - r02 * s
        r12, r10 = r12 * c + r10 * s, r10 * c - r12 * s
        r22, r20 = r22 * c + r20 * s, r20 * c - r22 * s
    else:
        r00, r01 = r00 * c + r01 * s, r01 * c - r00 * s
        r10, r11 = r10 * c + r11 * s, r11 * c - r10 * s
        r20, r21 = r20 * c + r21 * s, r21 * c - r20 * s
    return r00, r01, r02, r10, r11, r12, r20, r21, r22


@numba.njit(cache=True, nogil=True, inline="always")
def walk(cs, sn, pose, trans, has_t, ip, fp, dp, js, out, ax, pv, want_dofs):  # type: ignore[no-untyped-def]
    """One pose: ``out`` (J, 4, 4) ``local_from_bone``; with ``want_dofs`` also ``ax``/``pv`` (D, 3).

    ``cs``/``sn`` (J, 3) are the cosines and sines of ``pose`` (J, 3) (only rotation components are read);
    ``trans`` (J, 3) is read when ``has_t``.  Arithmetic in ``out``'s dtype.
    """
    nj = ip.shape[0]
    one = out.dtype.type(1.0)
    zero = out.dtype.type(0.0)
    for j in range(nj):
        p = ip[j, 0]
        o0 = fp[j, 18]
        o1 = fp[j, 19]
        o2 = fp[j, 20]
        if has_t:
            o0 += trans[j, 0]
            o1 += trans[j, 1]
            o2 += trans[j, 2]
        if p >= 0:
            w00, w01, w02 = out[p, 0, 0], out[p, 0, 1], out[p, 0, 2]
            w10, w11, w12 = out[p, 1, 0], out[p, 1, 1], out[p, 1, 2]
            w20, w21, w22 = out[p, 2, 0], out[p, 2, 1], out[p, 2, 2]
            t0 = out[p, 0, 3] + w00 * o0 + w01 * o1 + w02 * o2
            t1 = out[p, 1, 3] + w10 * o0 + w11 * o1 + w12 * o2
            t2 = out[p, 2, 3] + w20 * o0 + w21 * o1 + w22 * o2
            tp0, tp1, tp2 = out[p, 0, 3], out[p, 1, 3], out[p, 2, 3]
        else:
            w00, w01, w02, w10, w11, w12, w20, w21, w22 = one, zero, zero, zero, one, zero, zero, zero, one
            t0, t1, t2 = o0, o1, o2
            tp0, tp1, tp2 = zero, zero, zero
        plain = ip[j, 1] == 1
        if plain:
            r00, r01, r02, r10, r11, r12, r20, r21, r22 = w00, w01, w02, w10, w11, w12, w20, w21, w22
        else:
            r00 = w00 * fp[j, 0] + w01 * fp[j, 3] + w02 * fp[j, 6]
            r01 = w00 * fp[j, 1] + w01 * fp[j, 4] + w02 * fp[j, 7]
            r02 = w00 * fp[j, 2] + w01 * fp[j, 5] + w02 * fp[j, 8]
            r10 = w10 * fp[j, 0] + w11 * fp[j, 3] + w12 * fp[j, 6]
            r11 = w10 * fp[j, 1] + w11 * fp[j, 4] + w12 * fp[j, 7]
            r12 = w10 * fp[j, 2] + w11 * fp[j, 5] + w12 * fp[j, 8]
            r20 = w20 * fp[j, 0] + w21 * fp[j, 3] + w22 * fp[j, 6]
            r21 = w20 * fp[j, 1] + w21 * fp[j, 4] + w22 * fp[j, 7]
            r22 = w20 * fp[j, 2] + w21 * fp[j, 5] + w22 * fp[j, 8]
        for d in range(js[j], js[j + 1]):
            kind = dp[d, 0]
            k = dp[d, 1]
            if kind == 2:  # a free joint's translation: along the parent frame's axis, through its origin
                if want_dofs:
                    if k == 0:
                        ax[d, 0], ax[d, 1], ax[d, 2] = w00, w10, w20
                    elif k == 1:
                        ax[d, 0], ax[d, 1], ax[d, 2] = w01, w11, w21
                    else:
                        ax[d, 0], ax[d, 1], ax[d, 2] = w02, w12, w22
                    pv[d, 0], pv[d, 1], pv[d, 2] = tp0, tp1, tp2
                continue
            c = dp[d, 2]
            if want_dofs or kind == 1:  # the axis column: recorded before the DoF acts (the lecture's convention)
                if k == 0:
                    a0, a1, a2 = r00, r10, r20
                elif k == 1:
                    a0, a1, a2 = r01, r11, r21
                else:
                    a0, a1, a2 = r02, r12, r22
                if want_dofs:
                    ax[d, 0], ax[d, 1], ax[d, 2] = a0, a1, a2
                    pv[d, 0], pv[d, 1], pv[d, 2] = t0, t1, t2
                if kind == 1:
                    x = pose[j, c]
                    t0 += a0 * x
                    t1 += a1 * x
                    t2 += a2 * x
                    continue
            r00, r01, r02, r10, r11, r12, r20, r21, r22 = _rot_cols(
                r00, r01, r02, r10, r11, r12, r20, r21, r22, k, cs[j, c], sn[j, c])
        if not plain:
            q00 = r00 * fp[j, 9] + r01 * fp[j, 12] + r02 * fp[j, 15]
            q01 = r00 * fp[j, 10] + r01 * fp[j, 13] + r02 * fp[j, 16]
            q02 = r00 * fp[j, 11] + r01 * fp[j, 14] + r02 * fp[j, 17]
            q10 = r10 * fp[j, 9] + r11 * fp[j, 12] + r12 * fp[j, 15]
            q11 = r10 * fp[j, 10] + r11 * fp[j, 13] + r12 * fp[j, 16]
            q12 = r10 * fp[j, 11] + r11 * fp[j, 14] + r12 * fp[j, 17]
            q20 = r20 * fp[j, 9] + r21 * fp[j, 12] + r22 * fp[j, 15]
            q21 = r20 * fp[j, 10] + r21 * fp[j, 13] + r22 * fp[j, 16]
            q22 = r20 * fp[j, 11] + r21 * fp[j, 14] + r22 * fp[j, 17]
            r00, r01, r02, r10, r11, r12, r20, r21, r22 = q00, q01, q02, q10, q11, q12, q20, q21, q22
        out[j, 0, 0], out[j, 0, 1], out[j, 0, 2], out[j, 0, 3] = r00, r01, r02, t0
        out[j, 1, 0], out[j, 1, 1], out[j, 1, 2], out[j, 1, 3] = r10, r11, r12, t1
        out[j, 2, 0], out[j, 2, 1], out[j, 2, 2], out[j, 2, 3] = r20, r21, r22, t2
        out[j, 3, 0], out[j, 3, 1], out[j, 3, 2], out[j, 3, 3] = zero, zero, zero, one


@numba.njit(cache=True, nogil=True)
def fk_batch(cs, sn, pose, trans, has_t, ip, fp, dp, js, out, ax, pv, want_dofs):  # type: ignore[no-untyped-def]
    """:func:`walk` for every pose of a batch: ``cs``, ``sn``, ``pose`` (n, J, 3), ``trans`` (n, J, 3) (or any
    (1, 1, 3) array when not ``has_t``), ``out`` (n, J, 4, 4), ``ax``/``pv`` (n, D, 3) (or (1, D, 3) when not
    ``want_dofs``)."""
    for b in range(pose.shape[0]):
        walk(cs[b], sn[b], pose[b], trans[b] if has_t else trans[0], has_t, ip, fp, dp, js, out[b],
             ax[b] if want_dofs else ax[0], pv[b] if want_dofs else pv[0], want_dofs)


@numba.njit(cache=True, nogil=True)
def fk_batch_trig(pose, trans, has_t, ip, fp, dp, js, out, ax, pv, want_dofs):  # type: ignore[no-untyped-def]
    """:func:`fk_batch` with the trigonometry inside (small batches: one dispatch from Python)."""
    fk_batch(np.cos(pose), np.sin(pose), pose, trans, has_t, ip, fp, dp, js, out, ax, pv, want_dofs)
