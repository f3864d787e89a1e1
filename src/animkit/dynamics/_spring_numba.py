"""Compiled twin of the spring-bone stepper (imported only when :mod:`animkit.backend` picks numba).

Same update, same order of operations as the numpy path in :mod:`animkit.dynamics.springbone` (``_steps``),
one loop over systems, steps and joints (chain order: a joint's previous joint comes first).  Module-level
``njit(cache=True)`` functions so numba's on-disk cache is reused across processes.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True, inline="always")
def _on_sphere(p, c, r, fb, out):  # type: ignore[no-untyped-def]
    dx, dy, dz = p[0] - c[0], p[1] - c[1], p[2] - c[2]
    n = math.sqrt(dx * dx + dy * dy + dz * dz)
    if n > 1e-12:
        out[0], out[1], out[2] = c[0] + dx / n * r, c[1] + dy / n * r, c[2] + dz / n * r
    else:
        out[0], out[1], out[2] = c[0] + fb[0] * r, c[1] + fb[1] * r, c[2] + fb[2] * r


@njit(cache=True, boundscheck=False)
def spring_steps(anchor, local, col, center, chain, prev_joint, axis, length, stiffness, gpower, gdir,  # type: ignore[no-untyped-def]
                 hit, coef, scale, mask, kind, coff, ctail, crad, passes, first, cur, prv, swing, tails):
    B, T = anchor.shape[0], anchor.shape[1]
    K = axis.shape[0]
    M = kind.shape[0]
    wr = np.empty((K, 3, 4))  # this step's world frame of every joint (after its swing): rows of [R | p]
    p = np.empty(3)
    pos = np.empty(3)
    aw = np.empty(3)
    nxt = np.empty(3)
    tmp = np.empty(3)
    rr = np.empty((3, 3))
    par = np.empty((3, 4))
    heads = np.empty((M, 3))
    ends = np.empty((M, 3))
    for b in range(B):
        bl = b if local.shape[0] > 1 else 0
        for s in range(T):
            sl = s if local.shape[1] > 1 else 0
            init = first and s == 0
            # this step's collider shapes in world space (once per step, not per joint)
            for m in range(M):
                for i in range(3):
                    heads[m, i] = (col[b, s, m, i, 0] * coff[m, 0] + col[b, s, m, i, 1] * coff[m, 1]
                                   + col[b, s, m, i, 2] * coff[m, 2]) + col[b, s, m, i, 3]
                    ends[m, i] = (col[b, s, m, i, 0] * ctail[m, 0] + col[b, s, m, i, 1] * ctail[m, 1]
                                  + col[b, s, m, i, 2] * ctail[m, 2]) + col[b, s, m, i, 3]
            for k in range(K):
                c = chain[k]
                pj = prev_joint[k]
                for i in range(3):
                    for j in range(4):
                        par[i, j] = anchor[b, s, c, i, j] if pj < 0 else wr[pj, i, j]
                # rest frame now: parent @ local
                for i in range(3):
                    for j in range(3):
                        rr[i, j] = (par[i, 0] * local[bl, sl, k, 0, j] + par[i, 1] * local[bl, sl, k, 1, j]
                                    + par[i, 2] * local[bl, sl, k, 2, j])
                    pos[i] = (par[i, 0] * local[bl, sl, k, 0, 3] + par[i, 1] * local[bl, sl, k, 1, 3]
                              + par[i, 2] * local[bl, sl, k, 2, 3]) + par[i, 3]
                for i in range(3):
                    aw[i] = rr[i, 0] * axis[k, 0] + rr[i, 1] * axis[k, 1] + rr[i, 2] * axis[k, 2]
                L = length[k]
                if init:
                    for i in range(3):
                        nxt[i] = pos[i] + aw[i] * L
                else:
                    for i in range(3):
                        p[i] = cur[b, k, i] - prv[b, k, i]
                    for i in range(3):
                        cw = (center[b, s, c, i, 0] * cur[b, k, 0] + center[b, s, c, i, 1] * cur[b, k, 1]
                              + center[b, s, c, i, 2] * cur[b, k, 2]) + center[b, s, c, i, 3]
                        inertia = center[b, s, c, i, 0] * p[0] + center[b, s, c, i, 1] * p[1] + center[b, s, c, i, 2] * p[2]
                        force = stiffness[k] * aw[i] + gpower[k] * gdir[k, i]
                        tmp[i] = cw + coef[k] * inertia + scale[s, k] * force
                    _on_sphere(tmp, pos, L, aw, nxt)
                    for _ in range(passes):
                        pushed = False
                        for m in range(M):
                            if not mask[k, m]:
                                continue
                            hx, hy, hz = heads[m, 0], heads[m, 1], heads[m, 2]
                            dx, dy, dz = nxt[0] - hx, nxt[1] - hy, nxt[2] - hz
                            if kind[m] == 1:
                                tx, ty, tz = ends[m, 0], ends[m, 1], ends[m, 2]
                                sx, sy, sz = tx - hx, ty - hy, tz - hz
                                len2 = sx * sx + sy * sy + sz * sz
                                dot = sx * dx + sy * dy + sz * dz
                                if dot <= 0.0:
                                    u = 0.0
                                elif len2 <= dot:
                                    u = 1.0
                                else:
                                    u = dot / len2
                                dx, dy, dz = dx - u * sx, dy - u * sy, dz - u * sz
                            dc = math.sqrt(dx * dx + dy * dy + dz * dz)
                            dist = dc - hit[k] - crad[m]
                            if dist < 0.0:
                                if dc > 0:
                                    tmp[0] = nxt[0] - dx / dc * dist
                                    tmp[1] = nxt[1] - dy / dc * dist
                                    tmp[2] = nxt[2] - dz / dc * dist
                                else:
                                    tmp[0], tmp[1], tmp[2] = nxt[0], nxt[1], nxt[2]
                                _on_sphere(tmp, pos, L, aw, nxt)
                                pushed = True
                        if not pushed:
                            break
                # store the tail in centre space: R^T (next - t)
                for i in range(3):
                    p[i] = nxt[i] - center[b, s, c, i, 3]
                for i in range(3):
                    v = center[b, s, c, 0, i] * p[0] + center[b, s, c, 1, i] * p[1] + center[b, s, c, 2, i] * p[2]
                    if init:
                        prv[b, k, i] = v
                    else:
                        prv[b, k, i] = cur[b, k, i]
                    cur[b, k, i] = v
                for i in range(3):
                    tails[b, s, k, i] = nxt[i]
                if init:
                    qx, qy, qz, qw = 0.0, 0.0, 0.0, 1.0
                else:
                    # to = R^T (next - pos); swing = shortest arc from axis to to (as quat_from_two_vectors)
                    for i in range(3):
                        p[i] = nxt[i] - pos[i]
                    t0 = rr[0, 0] * p[0] + rr[1, 0] * p[1] + rr[2, 0] * p[2]
                    t1 = rr[0, 1] * p[0] + rr[1, 1] * p[1] + rr[2, 1] * p[2]
                    t2 = rr[0, 2] * p[0] + rr[1, 2] * p[1] + rr[2, 2] * p[2]
                    na = math.sqrt(axis[k, 0] ** 2 + axis[k, 1] ** 2 + axis[k, 2] ** 2)
                    nb = math.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
                    ax, ay, az = axis[k, 0] / na, axis[k, 1] / na, axis[k, 2] / na
                    if nb > 1e-12:
                        bx, by, bz = t0 / nb, t1 / nb, t2 / nb
                    else:
                        bx, by, bz = t0, t1, t2
                    qw = 1.0 + (ax * bx + ay * by + az * bz)
                    qx, qy, qz = ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx
                    if qw < 1e-12:
                        qx, qy, qz = 0.0, az, -ay  # a x e_x
                        if math.sqrt(qy * qy + qz * qz) <= 1e-6:
                            qx, qy, qz = -az, 0.0, ax  # a x e_y
                        qw = 0.0
                    n = math.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
                    if n > 1e-12:
                        qx, qy, qz, qw = qx / n, qy / n, qz / n, qw / n
                    else:
                        qx, qy, qz, qw = 0.0, 0.0, 0.0, 1.0
                swing[b, s, k, 0] = qx
                swing[b, s, k, 1] = qy
                swing[b, s, k, 2] = qz
                swing[b, s, k, 3] = qw
                # joint frame = [R @ matrix(swing) | pos]
                n = math.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
                x, y, z, w = qx / n, qy / n, qz / n, qw / n
                m00, m01, m02 = 1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)
                m10, m11, m12 = 2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)
                m20, m21, m22 = 2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)
                for i in range(3):
                    wr[k, i, 0] = rr[i, 0] * m00 + rr[i, 1] * m10 + rr[i, 2] * m20
                    wr[k, i, 1] = rr[i, 0] * m01 + rr[i, 1] * m11 + rr[i, 2] * m21
                    wr[k, i, 2] = rr[i, 0] * m02 + rr[i, 1] * m12 + rr[i, 2] * m22
                    wr[k, i, 3] = pos[i]
