"""Compiled skinning kernels (numba): LBS positions / normals, DQS, capsule weights and Morton codes.

Importing this module imports numba; :mod:`animkit.skinning.lbs`, :mod:`~animkit.skinning.dqs` and
:mod:`~animkit.skinning.weights` import it only when :mod:`animkit.backend` chose numba for a call.  The kernels
are module-level functions, compiled on first use (one signature per dtype) and cached on disk by numba; they
run in parallel over vertices.  Every kernel has a numpy twin in the module that calls it; the tests run both and
compare them.

Threads: :func:`call` runs a kernel on numba's threads only when :func:`animkit.backend.use_threads` says so (not
for small work, not while the machine has no idle core: a parallel loop waits for its slowest thread, and on a
busy 2-core machine two threads measured 5-20x slower than one).
"""

from __future__ import annotations

from typing import Any

import numba
import numpy as np

from ..backend import use_threads

__all__ = ["call", "capsule_topk", "dqs", "lbs_positions", "lbs_positions_normals", "morton_codes"]


@numba.njit(parallel=True, cache=True, boundscheck=False)
def lbs_positions(verts: Any, idx: Any, w: Any, mats: Any, out: Any) -> None:  # pragma: no cover - compiled
    # verts (Fv, V, 3) with Fv in {1, F}; idx, w (V, K); mats (F, J, 12) rows of the 3x4 matrix; out (F, V, 3).
    # sum_k w_k (M_k v) equals (sum_k w_k M_k) v and skips the blended matrix; one parallel loop per frame
    # (a flat frame x vertex index cost a division per vertex: 1.7x slower)
    n_f = mats.shape[0]
    n_v = idx.shape[0]
    n_k = idx.shape[1]
    for f in range(n_f):
        fv = 0 if verts.shape[0] == 1 else f
        for i in numba.prange(n_v):
            x = verts[fv, i, 0]
            y = verts[fv, i, 1]
            zz = verts[fv, i, 2]
            ox = x - x
            oy = ox
            oz = ox
            tot = w[i, 0] - w[i, 0]
            for k in range(n_k):
                wk = w[i, k]
                j = idx[i, k]
                ox += wk * (mats[f, j, 0] * x + mats[f, j, 1] * y + mats[f, j, 2] * zz + mats[f, j, 3])
                oy += wk * (mats[f, j, 4] * x + mats[f, j, 5] * y + mats[f, j, 6] * zz + mats[f, j, 7])
                oz += wk * (mats[f, j, 8] * x + mats[f, j, 9] * y + mats[f, j, 10] * zz + mats[f, j, 11])
                tot += wk
            if tot == 0:
                out[f, i, 0] = x
                out[f, i, 1] = y
                out[f, i, 2] = zz
            else:
                out[f, i, 0] = ox
                out[f, i, 1] = oy
                out[f, i, 2] = oz

@numba.njit(parallel=True, cache=True, boundscheck=False)
def lbs_positions_normals(
    verts: Any, nrm: Any, idx: Any, w: Any, mats: Any, out: Any, out_n: Any
) -> None:  # pragma: no cover - compiled
    n_f = mats.shape[0]
    n_v = idx.shape[0]
    n_k = idx.shape[1]
    shared = verts.shape[0] == 1
    shared_n = nrm.shape[0] == 1
    for f in range(n_f):  # one parallel loop per frame (no division per vertex)
        fv = 0 if shared else f
        fn = 0 if shared_n else f
        for i in numba.prange(n_v):
            z = mats[0, 0, 0] - mats[0, 0, 0]
            m0 = m1 = m2 = m3 = m4 = m5 = m6 = m7 = m8 = m9 = m10 = m11 = z
            tot = w[i, 0] - w[i, 0]
            for k in range(n_k):
                wk = w[i, k]
                j = idx[i, k]
                m0 += wk * mats[f, j, 0]
                m1 += wk * mats[f, j, 1]
                m2 += wk * mats[f, j, 2]
                m3 += wk * mats[f, j, 3]
                m4 += wk * mats[f, j, 4]
                m5 += wk * mats[f, j, 5]
                m6 += wk * mats[f, j, 6]
                m7 += wk * mats[f, j, 7]
                m8 += wk * mats[f, j, 8]
                m9 += wk * mats[f, j, 9]
                m10 += wk * mats[f, j, 10]
                m11 += wk * mats[f, j, 11]
                tot += wk
            x = verts[fv, i, 0]
            y = verts[fv, i, 1]
            zz = verts[fv, i, 2]
            nx = nrm[fn, i, 0]
            ny = nrm[fn, i, 1]
            nz = nrm[fn, i, 2]
            if tot == 0:
                out[f, i, 0] = x
                out[f, i, 1] = y
                out[f, i, 2] = zz
                out_n[f, i, 0] = nx
                out_n[f, i, 1] = ny
                out_n[f, i, 2] = nz
                continue
            out[f, i, 0] = m0 * x + m1 * y + m2 * zz + m3
            out[f, i, 1] = m4 * x + m5 * y + m6 * zz + m7
            out[f, i, 2] = m8 * x + m9 * y + m10 * zz + m11
            # cofactor matrix of the 3x3 part (= det * inverse transpose), times the sign of det
            c00 = m5 * m10 - m6 * m9
            c01 = m6 * m8 - m4 * m10
            c02 = m4 * m9 - m5 * m8
            c10 = m2 * m9 - m1 * m10
            c11 = m0 * m10 - m2 * m8
            c12 = m1 * m8 - m0 * m9
            c20 = m1 * m6 - m2 * m5
            c21 = m2 * m4 - m0 * m6
            c22 = m0 * m5 - m1 * m4
            det = m0 * c00 + m1 * c01 + m2 * c02
            ox = c00 * nx + c01 * ny + c02 * nz
            oy = c10 * nx + c11 * ny + c12 * nz
            oz = c20 * nx + c21 * ny + c22 * nz
            norm = (ox * ox + oy * oy + oz * oz) ** 0.5
            if det < 0:
                norm = -norm
            if norm == 0:
                out_n[f, i, 0] = nx
                out_n[f, i, 1] = ny
                out_n[f, i, 2] = nz
            else:
                out_n[f, i, 0] = ox / norm
                out_n[f, i, 1] = oy / norm
                out_n[f, i, 2] = oz / norm

@numba.njit(parallel=True, cache=True, boundscheck=False)
def capsule_topk(
    p: Any, order: Any, chunk: int, a: Any, b: Any, r: Any, lo: Any, hi: Any, idx: Any, w: Any, count: Any
) -> None:  # pragma: no cover - compiled
    # p (V, 3); order (V,) vertices in a spatially coherent order (Morton); a, b (J, 3); r (J,); lo, hi (J, 3)
    # capsule boxes; out: idx (V, K) int32 and w (V, K) zero-filled, count (V,) influences found.
    # Chunks of `chunk` consecutive vertices of `order` share a tight bounding box: bones whose box misses it
    # are skipped for the whole chunk, the rest get a per-vertex box test, then the exact distance.
    n_v = order.shape[0]
    n_j = a.shape[0]
    n_k = idx.shape[1]
    n_c = (n_v + chunk - 1) // chunk
    for c in numba.prange(n_c):
        s0 = c * chunk
        s1 = min(n_v, s0 + chunk)
        bmin = np.full(3, np.inf)
        bmax = np.full(3, -np.inf)
        for s in range(s0, s1):
            i = order[s]
            for q in range(3):
                bmin[q] = min(bmin[q], p[i, q])
                bmax[q] = max(bmax[q], p[i, q])
        bones = np.empty(n_j, dtype=np.int64)
        n_b = 0
        for j in range(n_j):
            if r[j] == 0.0:
                continue
            if (lo[j, 0] > bmax[0] or hi[j, 0] < bmin[0] or lo[j, 1] > bmax[1] or hi[j, 1] < bmin[1]
                    or lo[j, 2] > bmax[2] or hi[j, 2] < bmin[2]):
                continue
            bones[n_b] = j
            n_b += 1
        for s in range(s0, s1):
            i = order[s]
            x = p[i, 0]
            y = p[i, 1]
            z = p[i, 2]
            found = 0
            for bb in range(n_b):
                j = bones[bb]  # increasing bone order
                if (x < lo[j, 0] or x > hi[j, 0] or y < lo[j, 1] or y > hi[j, 1]
                        or z < lo[j, 2] or z > hi[j, 2]):
                    continue
                # the very operations of weights._segment_distance, in the same order (bit-identical)
                ex = b[j, 0] - a[j, 0]
                ey = b[j, 1] - a[j, 1]
                ez = b[j, 2] - a[j, 2]
                px = x - a[j, 0]
                py = y - a[j, 1]
                pz = z - a[j, 2]
                ee = ex * ex + ey * ey + ez * ez
                pe = px * ex + py * ey + pz * ez
                t = pe / ee if ee > 0 else 0.0
                t = min(max(t, 0.0), 1.0)
                if t >= 1.0:
                    dx = x - b[j, 0]
                    dy = y - b[j, 1]
                    dz = z - b[j, 2]
                else:
                    dx = x - (a[j, 0] + t * ex)
                    dy = y - (a[j, 1] + t * ey)
                    dz = z - (a[j, 2] + t * ez)
                d = np.sqrt(dx * dx + dy * dy + dz * dz)
                wh = max(0.0, r[j] - d) / r[j]
                if wh <= 0.0:
                    continue
                found += 1
                # insert into slots sorted by decreasing weight; equal weights keep bone order (lower first)
                if wh <= w[i, n_k - 1]:
                    continue
                q = n_k - 1
                while q > 0 and w[i, q - 1] < wh:
                    w[i, q] = w[i, q - 1]
                    idx[i, q] = idx[i, q - 1]
                    q -= 1
                w[i, q] = wh
                idx[i, q] = j
            count[i] = found  # the caller normalizes (as the numpy path does, for identical bits)

@numba.njit(parallel=True, cache=True, boundscheck=False)
def morton_codes(p: Any, lo: Any, scale: Any, out: Any) -> None:  # pragma: no cover - compiled
    # 10 bits per axis, interleaved x0 y0 z0 x1 ...: the same codes as weights._morton_order's numpy twin
    for i in numba.prange(p.shape[0]):
        code = 0
        for ax in range(3):
            q = int((p[i, ax] - lo[ax]) * scale[ax])
            q = min(max(q, 0), 1023)
            for bit in range(10):
                code |= ((q >> bit) & 1) << (3 * bit + ax)
        out[i] = code

@numba.njit(parallel=True, cache=True, boundscheck=False)
def dqs(
    verts: Any, nrm: Any, idx: Any, w: Any, dq: Any, stretch: Any, out: Any, out_n: Any
) -> None:  # pragma: no cover - compiled
    # verts (Fv, V, 3), nrm (Fn, V, 3) or (0, V, 3) = no normals; idx, w (V, K); dq (F, J, 8) unit dual
    # quaternions (real xyzw, dual xyzw); stretch (F, J, 9) row-major 3x3 or (0, J, 9) = rigid; out (F, V, 3)
    n_f = dq.shape[0]
    n_v = idx.shape[0]
    n_k = idx.shape[1]
    has_n = nrm.shape[0] > 0
    has_s = stretch.shape[0] > 0
    for f in range(n_f):  # one parallel loop per frame (no division per vertex)
        fv = 0 if verts.shape[0] == 1 else f
        for i in numba.prange(n_v):
            x = verts[fv, i, 0]
            y = verts[fv, i, 1]
            z = verts[fv, i, 2]
            if has_n:
                fn = 0 if nrm.shape[0] == 1 else f
                nx = nrm[fn, i, 0]
                ny = nrm[fn, i, 1]
                nz = nrm[fn, i, 2]
            else:
                nx = ny = nz = 0.0
            best = 0
            for k in range(1, n_k):
                if w[i, k] > w[i, best]:
                    best = k
            jp = idx[i, best]
            b0 = b1 = b2 = b3 = b4 = b5 = b6 = b7 = 0.0
            s0 = s1 = s2 = s3 = s4 = s5 = s6 = s7 = s8 = 0.0
            for k in range(n_k):
                wk = w[i, k]
                if wk == 0:
                    continue
                j = idx[i, k]
                dot = (dq[f, j, 0] * dq[f, jp, 0] + dq[f, j, 1] * dq[f, jp, 1] + dq[f, j, 2] * dq[f, jp, 2]
                       + dq[f, j, 3] * dq[f, jp, 3])
                sw = -wk if dot < 0 else wk
                b0 += sw * dq[f, j, 0]
                b1 += sw * dq[f, j, 1]
                b2 += sw * dq[f, j, 2]
                b3 += sw * dq[f, j, 3]
                b4 += sw * dq[f, j, 4]
                b5 += sw * dq[f, j, 5]
                b6 += sw * dq[f, j, 6]
                b7 += sw * dq[f, j, 7]
                if has_s:
                    s0 += wk * stretch[f, j, 0]
                    s1 += wk * stretch[f, j, 1]
                    s2 += wk * stretch[f, j, 2]
                    s3 += wk * stretch[f, j, 3]
                    s4 += wk * stretch[f, j, 4]
                    s5 += wk * stretch[f, j, 5]
                    s6 += wk * stretch[f, j, 6]
                    s7 += wk * stretch[f, j, 7]
                    s8 += wk * stretch[f, j, 8]
            norm = (b0 * b0 + b1 * b1 + b2 * b2 + b3 * b3) ** 0.5
            if not norm > 1e-12:
                out[f, i, 0] = x
                out[f, i, 1] = y
                out[f, i, 2] = z
                if has_n:
                    out_n[f, i, 0] = nx
                    out_n[f, i, 1] = ny
                    out_n[f, i, 2] = nz
                continue
            rx, ry, rz, rw = b0 / norm, b1 / norm, b2 / norm, b3 / norm
            dx, dy, dz, dw = b4 / norm, b5 / norm, b6 / norm, b7 / norm
            if has_s:
                px = s0 * x + s1 * y + s2 * z
                py = s3 * x + s4 * y + s5 * z
                pz = s6 * x + s7 * y + s8 * z
                x, y, z = px, py, pz
                if has_n:  # cofactor of the blended stretch (= det * inverse transpose), sign of det
                    c00 = s4 * s8 - s5 * s7
                    c01 = s5 * s6 - s3 * s8
                    c02 = s3 * s7 - s4 * s6
                    c10 = s2 * s7 - s1 * s8
                    c11 = s0 * s8 - s2 * s6
                    c12 = s1 * s6 - s0 * s7
                    c20 = s1 * s5 - s2 * s4
                    c21 = s2 * s3 - s0 * s5
                    c22 = s0 * s4 - s1 * s3
                    det = s0 * c00 + s1 * c01 + s2 * c02
                    sg = -1.0 if det < 0 else 1.0
                    qx = sg * (c00 * nx + c01 * ny + c02 * nz)
                    qy = sg * (c10 * nx + c11 * ny + c12 * nz)
                    qz = sg * (c20 * nx + c21 * ny + c22 * nz)
                    nx, ny, nz = qx, qy, qz
            # rotate p by (r, rw): p + rw t + r x t with t = 2 r x p
            tx = 2.0 * (ry * z - rz * y)
            ty = 2.0 * (rz * x - rx * z)
            tz = 2.0 * (rx * y - ry * x)
            ox = x + rw * tx + (ry * tz - rz * ty)
            oy = y + rw * ty + (rz * tx - rx * tz)
            oz = z + rw * tz + (rx * ty - ry * tx)
            # translation 2 (rw d - dw r + r x d)
            out[f, i, 0] = ox + 2.0 * (rw * dx - dw * rx + (ry * dz - rz * dy))
            out[f, i, 1] = oy + 2.0 * (rw * dy - dw * ry + (rz * dx - rx * dz))
            out[f, i, 2] = oz + 2.0 * (rw * dz - dw * rz + (rx * dy - ry * dx))
            if has_n:
                tx = 2.0 * (ry * nz - rz * ny)
                ty = 2.0 * (rz * nx - rx * nz)
                tz = 2.0 * (rx * ny - ry * nx)
                mx = nx + rw * tx + (ry * tz - rz * ty)
                my = ny + rw * ty + (rz * tx - rx * tz)
                mz = nz + rw * tz + (rx * ty - ry * tx)
                ln = (mx * mx + my * my + mz * mz) ** 0.5
                if ln > 1e-300:
                    out_n[f, i, 0] = mx / ln
                    out_n[f, i, 1] = my / ln
                    out_n[f, i, 2] = mz / ln
                else:
                    out_n[f, i, 0] = nrm[0 if nrm.shape[0] == 1 else f, i, 0]
                    out_n[f, i, 1] = nrm[0 if nrm.shape[0] == 1 else f, i, 1]
                    out_n[f, i, 2] = nrm[0 if nrm.shape[0] == 1 else f, i, 2]


_KERNELS: dict[str, Any] = {"dqs": dqs, "morton_codes": morton_codes, "capsule_topk": capsule_topk, "lbs_positions": lbs_positions,
            "lbs_positions_normals": lbs_positions_normals}


def call(name: str, work: int, *args: Any) -> None:
    """Run kernel ``name`` on ``args``, with numba's threads or on one thread (see the module docstring)."""
    fn = _KERNELS[name]
    if use_threads(work):
        fn(*args)
        return
    old = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        fn(*args)
    finally:
        numba.set_num_threads(old)
