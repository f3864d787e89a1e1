"""Pure-numpy fallback backend: a z-buffer rasterizer for triangles and wide lines, batched over frames.

How it works, per chunk of frames: every triangle of every frame is projected; triangles are grouped by the
power-of-two size of their pixel bounding box, and each group tests all pixel centres of its boxes at once with
edge functions (so there is no per-triangle or per-pixel Python loop). Covered pixels become fragments
``(pixel id, depth, colour)``; colours are interpolated perspective-correctly from the shaded vertices (Gouraud),
depth is NDC z (affine in screen space). Lines are sampled every pixel along their projection and widened to every
pixel centre within ``width / 2`` of the segment. A ``np.minimum.at`` z-buffer picks the nearest fragment per
pixel. Triangles with a vertex behind the near plane are dropped (the default camera never makes any); lines are
clipped against it.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ._job import Prepared, shade, to_uint8

NAME = "numpy"
FRAGMENT_BUDGET = 3_000_000  # candidate pixels tested at once (bounds memory to ~200 MB)
_ON_TOP_OFFSET = -4.0  # depth offset that puts on-top lines in front of every NDC depth in [-1, 1]

FloatArray = NDArray[np.float64]


def renderer_name() -> str:
    return "numpy z-buffer rasterizer"


def unavailable_reason() -> str | None:
    return None


def _to_clip(m: FloatArray, pts: FloatArray) -> FloatArray:
    """clip_from_world (n, 4, 4) applied to points (n, ..., 3) -> (n, ..., 4)."""
    n = pts.shape[0]
    flat = pts.reshape(n, -1, 3)
    out = np.einsum("fij,fpj->fpi", m[:, :, :3], flat) + m[:, None, :, 3]
    result: FloatArray = out.reshape(*pts.shape[:-1], 4)
    return result


# bounding-box size classes (growing by ~1.5x): a box is tested as the smallest class that holds it, so at most
# ~2.25x of the tested pixel centres lie outside the box
_SIZE_CLASSES = np.unique(np.concatenate([[1, 2, 3], np.round(4 * 1.5 ** np.arange(0, 40)).astype(np.int64)]))


def _size_class(x: NDArray[np.int64]) -> NDArray[np.int64]:
    return np.asarray(_SIZE_CLASSES[np.searchsorted(_SIZE_CLASSES, x)], dtype=np.int64)


class _Fragments:
    def __init__(self) -> None:
        self.pid: list[NDArray[np.int64]] = []
        self.depth: list[FloatArray] = []
        self.color: list[NDArray[np.float32]] = []

    def add(self, pid: NDArray[np.int64], depth: FloatArray, color: NDArray[Any]) -> None:
        if pid.size:
            self.pid.append(pid)
            self.depth.append(depth)
            self.color.append(color.astype(np.float32, copy=False))


def _raster_triangles(clip: FloatArray, vcol: FloatArray, tris: NDArray[np.int64], width: int, height: int,
                      frags: _Fragments) -> None:
    """clip (n, V, 4) and shaded colours (n, V, 3) of a chunk of frames; tris (T, 3)."""
    tc = clip[:, tris]  # (n, T, 3, 4)
    w = tc[..., 3]
    # drop triangles touching the near plane (z_clip < -w) or behind the eye
    keep = np.all((w > 1e-12) & (tc[..., 2] >= -w), axis=-1)
    fi, ti = np.nonzero(keep)
    if fi.size == 0:
        return
    t = tc[fi, ti]  # (m, 3, 4)
    inv_w = 1.0 / t[..., 3]
    sx = (t[..., 0] * inv_w + 1.0) * (0.5 * width)
    sy = (1.0 - t[..., 1] * inv_w) * (0.5 * height)
    sz = t[..., 2] * inv_w
    col = vcol[fi[:, None], tris[ti]]  # (m, 3, 3)
    ix0 = np.maximum(np.ceil(sx.min(axis=1) - 0.5), 0).astype(np.int64)
    ix1 = np.minimum(np.floor(sx.max(axis=1) - 0.5), width - 1).astype(np.int64)
    iy0 = np.maximum(np.ceil(sy.min(axis=1) - 0.5), 0).astype(np.int64)
    iy1 = np.minimum(np.floor(sy.max(axis=1) - 0.5), height - 1).astype(np.int64)
    area = (sx[:, 1] - sx[:, 0]) * (sy[:, 2] - sy[:, 0]) - (sx[:, 2] - sx[:, 0]) * (sy[:, 1] - sy[:, 0])
    ok = (ix1 >= ix0) & (iy1 >= iy0) & (np.abs(area) > 1e-12)
    if not ok.any():
        return
    sel_all = np.flatnonzero(ok)
    bw = _size_class(ix1[sel_all] - ix0[sel_all] + 1)
    bh = _size_class(iy1[sel_all] - iy0[sel_all] + 1)
    key = bw * (1 << 20) + bh
    order = np.argsort(key, kind="stable")
    key_sorted = key[order]
    starts = np.flatnonzero(np.r_[True, key_sorted[1:] != key_sorted[:-1]])
    ends = np.r_[starts[1:], key_sorted.size]
    frame_base = fi * (width * height)
    for s0, s1 in zip(starts, ends):
        k = int(key_sorted[s0])
        gw, gh = k >> 20, k & ((1 << 20) - 1)
        group = sel_all[order[s0:s1]]
        step = max(1, FRAGMENT_BUDGET // (gw * gh))
        for g0 in range(0, group.size, step):
            g = group[g0:g0 + step]
            _cover(g, gw, gh, ix0, ix1, iy0, iy1, sx, sy, sz, inv_w, area, col, frame_base, width, frags)


def _cover(g: NDArray[np.int64], gw: int, gh: int, ix0: Any, ix1: Any, iy0: Any, iy1: Any, sx: FloatArray,
           sy: FloatArray, sz: FloatArray, inv_w: FloatArray, area: FloatArray, col: FloatArray,
           frame_base: NDArray[np.int64], width: int, frags: _Fragments) -> None:
    """Test the gw x gh pixel centres at each triangle g's box corner; emit the covered ones."""
    # barycentric weights are affine in the pixel centre: l_i = a_i + b_i * ox + c_i * oy with offsets
    # (ox, oy) from the box's first pixel centre (small numbers, so no cancellation)
    x = sx[g] - (ix0[g] + 0.5)[:, None]
    y = sy[g] - (iy0[g] + 0.5)[:, None]
    inv_area = 1.0 / area[g]
    a0 = (x[:, 1] * y[:, 2] - x[:, 2] * y[:, 1]) * inv_area
    b0 = (y[:, 1] - y[:, 2]) * inv_area
    c0 = (x[:, 2] - x[:, 1]) * inv_area
    a1 = (x[:, 2] * y[:, 0] - x[:, 0] * y[:, 2]) * inv_area
    b1 = (y[:, 2] - y[:, 0]) * inv_area
    c1 = (x[:, 0] - x[:, 2]) * inv_area
    a2, b2, c2 = 1.0 - a0 - a1, -b0 - b1, -c0 - c1
    ox = np.arange(gw, dtype=np.float64)[None, :]
    oy = np.arange(gh, dtype=np.float64)[None, :]
    # pixel centres past the triangle's own box (the class is larger) get -inf so they fail every test
    out_x = np.where(ox <= (ix1[g] - ix0[g])[:, None], 0.0, -np.inf)
    out_y = np.where(oy <= (iy1[g] - iy0[g])[:, None], 0.0, -np.inf)
    rows = [(a[:, None] + c[:, None] * oy + out_y)[:, :, None] for a, c in ((a0, c0), (a1, c1), (a2, c2))]
    cols = [(b[:, None] * ox + out_x)[:, None, :] for b in (b0, b1, b2)]
    inside = rows[0] + cols[0] >= 0
    inside &= rows[1] + cols[1] >= 0
    inside &= rows[2] + cols[2] >= 0
    tri_i, yy, xx = np.nonzero(inside)
    if tri_i.size == 0:
        return
    gi = g[tri_i]
    fx, fy = xx.astype(np.float64), yy.astype(np.float64)
    l0 = a0[tri_i] + b0[tri_i] * fx + c0[tri_i] * fy
    l1 = a1[tri_i] + b1[tri_i] * fx + c1[tri_i] * fy
    lam = np.stack([l0, l1, 1.0 - l0 - l1], axis=-1)  # (k, 3)
    depth = np.einsum("ki,ki->k", lam, sz[gi])
    front = (depth >= -1.0) & (depth <= 1.0)
    q = lam * inv_w[gi]
    q /= q.sum(axis=1, keepdims=True)
    color = np.einsum("ki,kic->kc", q, col[gi])
    pid = frame_base[gi] + (iy0[gi] + yy) * width + ix0[gi] + xx
    frags.add(pid[front], depth[front], color[front])


def _clip_near(c0: FloatArray, c1: FloatArray) -> tuple[FloatArray, FloatArray, NDArray[np.bool_]]:
    """Clip clip-space segments (m, 4) to the near half-space z >= -w; returns new ends and a keep mask."""
    d0 = c0[:, 2] + c0[:, 3]
    d1 = c1[:, 2] + c1[:, 3]
    keep = (d0 >= 0) | (d1 >= 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(d0 != d1, d0 / (d0 - d1), 0.0)[:, None]
    hit = c0 + t * (c1 - c0)
    c0 = np.where((d0 < 0)[:, None], hit, c0)
    c1 = np.where((d1 < 0)[:, None], hit, c1)
    return c0, c1, keep


def _clip_rect(p0: FloatArray, p1: FloatArray, lo: float, hi_x: float, hi_y: float
               ) -> tuple[FloatArray, FloatArray, NDArray[np.bool_]]:
    """Liang-Barsky: parameters t0 <= t1 of the part of p0 + t (p1 - p0) inside [lo, hi_x] x [lo, hi_y]."""
    d = p1 - p0
    t0 = np.zeros(p0.shape[0])
    t1 = np.ones(p0.shape[0])
    keep = np.ones(p0.shape[0], bool)
    for axis, hi in ((0, hi_x), (1, hi_y)):
        for p, q in ((-d[:, axis], p0[:, axis] - lo), (d[:, axis], hi - p0[:, axis])):
            par = np.abs(p) < 1e-12
            keep &= ~(par & (q < 0))
            with np.errstate(divide="ignore", invalid="ignore"):
                r = np.where(par, 0.0, q / np.where(par, 1.0, p))
            t0 = np.where(~par & (p < 0), np.maximum(t0, r), t0)
            t1 = np.where(~par & (p > 0), np.minimum(t1, r), t1)
    keep &= t0 <= t1
    return t0, t1, keep


def _raster_lines(clip_seg: FloatArray, colors: FloatArray, line_width: float, on_top: bool, width: int,
                  height: int, frags: _Fragments) -> None:
    """clip_seg (n, S, 2, 4), colours (n, S, 3)."""
    n, s = clip_seg.shape[:2]
    c0 = clip_seg[:, :, 0].reshape(-1, 4)
    c1 = clip_seg[:, :, 1].reshape(-1, 4)
    frame = np.repeat(np.arange(n), s)
    col = colors.reshape(-1, 3)
    c0, c1, keep = _clip_near(c0, c1)
    if not keep.any():
        return
    c0, c1, frame, col = c0[keep], c1[keep], frame[keep], col[keep]

    def screen(c: FloatArray) -> tuple[FloatArray, FloatArray]:
        w = np.maximum(c[:, 3], 1e-12)
        xy = np.stack([(c[:, 0] / w + 1.0) * 0.5 * width, (1.0 - c[:, 1] / w) * 0.5 * height], -1)
        return xy, c[:, 2] / w

    p0, z0 = screen(c0)
    p1, z1 = screen(c1)
    half = 0.5 * max(line_width, 1.0)
    # cut to the image (plus the half width) so that a grid line passing near the eye cannot be miles long
    t0, t1, keep = _clip_rect(p0, p1, -half - 1.0, width + half + 1.0, height + half + 1.0)
    if not keep.any():
        return
    d = p1 - p0
    dz = z1 - z0
    q0 = p0 + t0[:, None] * d
    q1 = p0 + t1[:, None] * d
    qz0, qz1 = z0 + t0 * dz, z0 + t1 * dz
    q0, q1, qz0, qz1 = q0[keep], q1[keep], qz0[keep], qz1[keep]
    frame, col = frame[keep], col[keep]
    # scan along each segment's major axis: one sample per pixel column (or row), and across it every pixel
    # centre within the half width measured perpendicular to the line (half / cos of the slope); the ends are
    # extended by half a width (square caps, as the moderngl backend draws them)
    d = q1 - q0
    major = (np.abs(d[:, 1]) > np.abs(d[:, 0])).astype(np.int64)  # 0: x-major, 1: y-major
    ar = np.arange(q0.shape[0])
    m0, m1 = q0[ar, major], q1[ar, major]
    n0, n1 = q0[ar, 1 - major], q1[ar, 1 - major]
    dm, dn = m1 - m0, n1 - n0
    length = np.hypot(dm, dn)
    cos = np.where(length > 1e-12, np.abs(dm) / np.maximum(length, 1e-300), 1.0)
    half_minor = half / cos
    lo_m = np.minimum(m0, m1) - half * cos
    hi_m = np.maximum(m0, m1) + half * cos
    c0_ = np.ceil(lo_m - 0.5).astype(np.int64)
    c1_ = np.floor(hi_m - 0.5).astype(np.int64)
    limit = np.where(major == 0, width, height) - 1
    c0_ = np.maximum(c0_, 0)
    c1_ = np.minimum(c1_, limit)
    n_col = np.maximum(c1_ - c0_ + 1, 0)
    seg_i = np.repeat(ar, n_col)
    if seg_i.size == 0:
        return
    first = np.cumsum(n_col) - n_col
    col_idx = c0_[seg_i] + (np.arange(seg_i.size) - first[seg_i])
    cm = col_idx + 0.5
    with np.errstate(divide="ignore", invalid="ignore"):
        u = np.where(np.abs(dm[seg_i]) > 1e-12, (cm - m0[seg_i]) / dm[seg_i], 0.0)
    u = np.clip(u, 0.0, 1.0)
    centre_n = n0[seg_i] + u * dn[seg_i]
    k_max = int(np.ceil(half_minor.max() + 0.5)) if half_minor.size else 1
    offs = np.arange(-k_max, k_max + 1)
    step = max(1, FRAGMENT_BUDGET // offs.size)
    for b0 in range(0, seg_i.size, step):
        sl = slice(b0, b0 + step)
        si, cn, cc, uu = seg_i[sl], centre_n[sl], col_idx[sl], u[sl]
        rows_ = np.floor(cn)[:, None].astype(np.int64) + offs  # (k, n_off) minor-axis pixel indices
        inside = np.abs(rows_ + 0.5 - cn[:, None]) <= half_minor[si][:, None]
        mi = major[si][:, None]
        ix = np.where(mi == 0, cc[:, None], rows_)
        iy = np.where(mi == 0, rows_, cc[:, None])
        inside &= (ix >= 0) & (ix < width) & (iy >= 0) & (iy < height)
        r_, c_ = np.nonzero(inside)
        if r_.size == 0:
            continue
        sidx = si[r_]
        depth = qz0[sidx] + uu[r_] * (qz1 - qz0)[sidx]
        pid = frame[sidx] * (width * height) + iy[r_, c_] * width + ix[r_, c_]
        if on_top:
            depth = depth + _ON_TOP_OFFSET
            vis = depth <= 1.0 + _ON_TOP_OFFSET
        else:
            vis = (depth >= -1.0) & (depth <= 1.0)
        frags.add(pid[vis], depth[vis], col[sidx][vis])


def _resolve(frags: _Fragments, n: int, width: int, height: int, background: FloatArray) -> NDArray[np.uint8]:
    image = np.empty((n * height * width, 3), np.uint8)
    image[:] = to_uint8(background)
    if frags.pid:
        pid = np.concatenate(frags.pid)
        depth = np.concatenate(frags.depth)
        zbuf = np.full(n * height * width, np.inf)
        np.minimum.at(zbuf, pid, depth)
        win = np.flatnonzero(depth <= zbuf[pid])
        color = np.concatenate(frags.color)[win]
        image[pid[win]] = to_uint8(color)
    return image.reshape(n, height, width, 3)


def _chunk_frames(prep: Prepared, ss: int) -> int:
    w, h = prep.size
    # the fragment lists hold ~ a few times the pixel count per frame; keep a chunk near 2 M pixels
    return max(1, min(prep.n_frames, 2_000_000 // (w * h * ss * ss)))


def render_chunks(prep: Prepared) -> Iterator[NDArray[np.uint8]]:
    """Yield uint8 frames (n, H, W, 3), chunk by chunk.

    With ``prep.antialias`` every frame is rasterized at twice the width and height and averaged over 2 x 2
    blocks (supersampling; about 4x the time).
    """
    ss = 2 if prep.antialias else 1
    width, height = prep.size
    big_w, big_h = width * ss, height * ss
    step = _chunk_frames(prep, ss)
    for f0 in range(0, prep.n_frames, step):
        f1 = min(prep.n_frames, f0 + step)
        n = f1 - f0
        m = prep.clip_from_world[f0:f1]
        frags = _Fragments()
        for mesh in prep.meshes:
            pos, nrm, col = mesh.chunk(f0, f1)
            shaded = shade(nrm, col, prep.light_dir[f0:f1], prep.light_intensity[f0:f1], prep.ambient)
            _raster_triangles(_to_clip(m, pos), shaded, mesh.triangles, big_w, big_h, frags)
        for ln in prep.lines:
            seg, col = ln.chunk(f0, f1)
            _raster_lines(_to_clip(m, seg), col, ln.width * ss, ln.on_top, big_w, big_h, frags)
        image = _resolve(frags, n, big_w, big_h, prep.background)
        if ss > 1:
            blocks = image.reshape(n, height, ss, width, ss, 3).astype(np.uint16).sum(axis=(2, 4))
            image = ((blocks + (ss * ss) // 2) // (ss * ss)).astype(np.uint8)
        yield image
