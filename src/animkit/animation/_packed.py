"""Packed, vectorized sampling of many channels at once (the engine behind :meth:`Clip.sample_packed`).

Every channel's curve is flattened into a few tables when the sampler is built, so sampling all channels at a
time (or at F times) is a fixed number of numpy calls, independent of the number of channels.  The sampler owns
only the batching; the curve mathematics is the splines package's, called once for all channels:

1. *time mapping*: :func:`animkit.splines.wrap_time` (its prepared form :class:`animkit.splines.TimeRanges`, built
   once per sampler) maps the query times into every channel's own key range at once (per-channel ranges and mode
   codes, one ``(F, C)`` array);
2. *segment search*: channel ``c``'s range is cut into ``B_c = 4 n_keys_c`` equal buckets, and a ragged table
   stores the segment range each bucket can hold.  A query's bucket (one multiply) bounds its segment to a few
   candidates, and a fixed number of vectorized bisection steps against the exact breakpoints (all channels'
   breakpoints concatenated, with per-channel offsets) finishes the search, so a time equal to a key is found
   exactly.  Ordinary key spacings need 1-2 steps; clustered keys only add steps, never errors.  Memory is
   O(total keys), so one long channel does not inflate the short ones;
3. *float lanes*: every scalar component of every float / stepped channel is a lane with its own rows in one
   coefficient table ``(n_rows, 4)`` (the channel splines' own PPoly coefficients); one gather and one
   :func:`animkit.splines.ppoly.horner` pass evaluate all lanes; ``"linear"`` extrapolation adds
   ``(t - t_clamped) * end_slope`` for the lanes that use it;
4. *quaternion groups*: slerp, squad and cumulative B-spline channels each concatenate their curves'
   :attr:`~animkit.splines.QuaternionSpline.segment_tables` and are evaluated by one
   :func:`animkit.splines.rotation.eval_segments` call per group (at most three, whatever the channel count);
   ``"linear"`` extrapolation is :func:`animkit.splines.rotation.continue_rotation`.

Step curves get one extra row per channel (the last key, reached at and after the last key time), so stepped
channels return the key they reach, as glTF STEP does.  Splines without piecewise-cubic coefficients (an
``"eased"`` float channel) are evaluated one by one; everything else is vectorized.

The compiled twin (:mod:`._packed_numba`, :data:`KERNEL`) runs the same steps in one loop over (frame, channel)
with the splines' compiled twins (:mod:`animkit.splines.numba_kernels`).
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..backend import Kernel, choose, requested
from ..errors import AnimkitWarning, InvalidInputError
from ..splines import MODE_CODES, PiecewiseCubic, QuaternionSpline, TimeRanges
from ..splines.ppoly import horner
from ..splines.rotation import SEGMENT_TABLES, continue_rotation, eval_segments
from .channel import Channel

# The compiled sampler; one unit of work is one channel at one frame.  Measured on the 2-core benchmark machine
# (numba 0.68, load ~5; the 1,000-channel rig clip of benchmarks/bench_clips.py): numpy 0.16-0.2 us per
# channel-frame over 1,000 frames (0.5 us at a single frame, where the fixed number of numpy calls dominates),
# numba 0.065 us; a cold compile 7.9 s (first call with an empty NUMBA_CACHE_DIR); a load from numba's disk cache
# 0.13 s beyond numba's runtime start (backend.RUNTIME_SECONDS, paid once per process; benchmarks/run.py backend).
# The compiled pass is faster at every size once ready.
KERNEL = Kernel(
    name="animation.packed",
    module="animkit.animation._packed_numba",
    numpy_seconds=1.6e-7,
    numba_seconds=6.5e-8,
    compile_seconds=7.9,
    load_seconds=0.13,
    min_work=1,
)

_NUMBA_BROKEN = False


_compiled: Any = None


def _kernel() -> Any:
    """The compiled sampler (imports numba and loads or compiles the kernel on first use)."""
    global _compiled
    if _compiled is None:
        from ._packed_numba import sample

        _compiled = sample
    return _compiled


def _mark_numba_broken(err: Exception) -> None:
    global _NUMBA_BROKEN
    _NUMBA_BROKEN = True
    warnings.warn(f"numba clip kernel failed ({type(err).__name__}: {err}); using the numpy sampler",
                  AnimkitWarning, stacklevel=4)


Array = NDArray[np.float64]
_H_INDEX = {g: len(names) for g, names in SEGMENT_TABLES.items()}  # position of the segment-length table


class PackedSampler:
    """Tables for sampling ``channels`` in one vectorized pass; output columns follow the channel order."""

    def __init__(self, channels: Sequence[Channel]) -> None:
        C = len(channels)
        self.n_channels = C
        widths = np.array([ch.width for ch in channels], dtype=np.int64)
        col0 = np.concatenate([[0], np.cumsum(widths)]).astype(np.int64)
        self.width = int(col0[-1])
        self.col0 = col0

        breaks: list[np.ndarray] = []
        maxidx = np.zeros(C, dtype=np.int64)
        lanes_cols: list[np.ndarray] = []
        lanes_chan: list[np.ndarray] = []
        lanes_base: list[np.ndarray] = []
        rows: list[np.ndarray] = []
        slope0: list[np.ndarray] = []
        slope1: list[np.ndarray] = []
        n_rows = 0
        groups: dict[str, dict[str, list[Any]]] = {
            g: {"chan": [], "base": [], "tables": []} for g in ("slerp", "squad", "bspline")
        }
        group_rows = {"slerp": 0, "squad": 0, "bspline": 0}
        opaque: list[int] = []
        modes = np.zeros(C, dtype=np.int64)
        # per-channel records for the compiled kernel
        ctype = np.zeros(C, dtype=np.int64)  # 0 lanes, 1 slerp, 2 squad, 3 bspline, 4 opaque
        rowbase = np.zeros(C, dtype=np.int64)
        nrows = np.zeros(C, dtype=np.int64)
        qbase = np.zeros(C, dtype=np.int64)
        om0_c = np.zeros((C, 3))
        om1_c = np.zeros((C, 3))
        for c, ch in enumerate(channels):
            s = ch.spline
            modes[c] = MODE_CODES[ch.extrapolate]
            cols = np.arange(col0[c], col0[c + 1])
            w = int(widths[c])
            if isinstance(s, QuaternionSpline):
                if s.kind == "step" or s.n_keys == 1:
                    k = s.knots
                    tab = np.zeros((len(k), 4, 4))
                    tab[:, 3, :] = s.keys
                    coef = np.transpose(tab, (0, 2, 1))  # (n_rows, lane, 4)
                    maxidx[c] = len(k) - 1
                    breaks.append(k)
                    sl0 = sl1 = np.zeros(4)
                else:
                    g = s.kind
                    seg = s.segment_tables
                    br = s.breaks
                    breaks.append(br)
                    maxidx[c] = len(br) - 2
                    groups[g]["chan"].append(c)
                    groups[g]["base"].append(group_rows[g])
                    h = np.diff(br)
                    tabs = (*(seg[name] for name in SEGMENT_TABLES[g]), h)
                    om0 = s.angular_velocity(br[0])
                    om1 = s.angular_velocity(br[-1])
                    ctype[c] = {"slerp": 1, "squad": 2, "bspline": 3}[g]
                    qbase[c] = group_rows[g]
                    om0_c[c] = om0
                    om1_c[c] = om1
                    groups[g]["tables"].append((tabs, om0, om1))
                    group_rows[g] += len(h)
                    continue
            elif isinstance(s, PiecewiseCubic):
                k = np.asarray(s.knots, dtype=float)
                cf = np.asarray(s.coeffs, dtype=float).reshape(4, -1, w)  # (4, n_seg, w)
                coef = np.transpose(cf, (1, 2, 0))  # (n_seg, w, 4)
                if ch.kind == "step" and len(k) > 1:
                    end = np.zeros((1, w, 4))
                    end[0, :, 3] = np.asarray(ch.codes, dtype=np.float64).reshape(len(k), w)[-1]
                    coef = np.concatenate([coef, end])
                    maxidx[c] = len(k) - 1
                    sl0 = sl1 = np.zeros(w)
                else:
                    maxidx[c] = max(len(k) - 2, 0)
                    if len(k) > 1:  # the one-sided end slopes, from the spline itself
                        sl0 = np.asarray(s(float(k[0]), nu=1), dtype=float)
                        sl1 = np.asarray(s(float(k[-1]), nu=1), dtype=float)
                    else:
                        sl0 = sl1 = np.zeros(w)
                breaks.append(k)
            else:
                ctype[c] = 4
                opaque.append(c)
                breaks.append(np.asarray(ch.times, dtype=float))
                maxidx[c] = max(len(ch.times) - 2, 0)
                continue
            nr, lw = coef.shape[0], coef.shape[1]
            rowbase[c] = n_rows
            nrows[c] = nr
            # lane j of this channel owns rows n_rows + j*nr ... + (j+1)*nr - 1
            rows.append(np.transpose(coef, (1, 0, 2)).reshape(lw * nr, 4))
            lanes_cols.append(cols)
            lanes_chan.append(np.full(lw, c, dtype=np.int64))
            lanes_base.append(n_rows + nr * np.arange(lw, dtype=np.int64))
            slope0.append(np.asarray(sl0, dtype=float).reshape(lw))
            slope1.append(np.asarray(sl1, dtype=float).reshape(lw))
            n_rows += lw * nr

        # ---- time ranges and modes
        self.t0 = np.array([b[0] for b in breaks], dtype=float)
        self.t1 = np.array([b[-1] for b in breaks], dtype=float)
        span = self.t1 - self.t0
        self.span = span
        live = span > 0
        self.lin = np.nonzero((modes == 1) & live)[0]
        self.maxidx = maxidx
        self.ranges = TimeRanges(self.t0, self.t1, modes)

        # ---- ragged breakpoints and bucket tables for the segment search (memory O(total keys): one long
        # channel does not inflate the others)
        nb = np.array([len(b) for b in breaks], dtype=np.int64)
        self.kbase = np.concatenate([[0], np.cumsum(nb)[:-1]]).astype(np.int64) if C else np.zeros(0, np.int64)
        self.kp_flat = np.concatenate(breaks) if C else np.zeros(1)
        nbk = np.maximum(8, 4 * nb)  # buckets per channel
        self.n_buckets = nbk - 1  # largest bucket index per channel
        self.bbase = np.concatenate([[0], np.cumsum(nbk)[:-1]]).astype(np.int64) if C else np.zeros(0, np.int64)
        self.inv_w = np.where(span > 0, nbk / np.where(span > 0, span, 1.0), 0.0)
        lo_parts: list[np.ndarray] = []
        hi_parts: list[np.ndarray] = []
        rng_max = 0
        for c, b in enumerate(breaks):
            B = int(nbk[c])
            e = self.t0[c] + (np.arange(B + 1) / B) * span[c]
            edges = np.clip(np.searchsorted(b, e, side="right") - 1, 0, maxidx[c])
            edges[B] = maxidx[c]
            jj = np.arange(B)
            lo_c = edges[np.maximum(jj - 1, 0)]
            hi_c = edges[np.minimum(jj + 2, B)]
            rng_max = max(rng_max, int((hi_c - lo_c).max(initial=0)))
            lo_parts.append(lo_c)
            hi_parts.append(hi_c)
        self.lo_tab = np.concatenate(lo_parts).astype(np.int64) if C else np.zeros(1, np.int64)
        self.hi_tab = np.concatenate(hi_parts).astype(np.int64) if C else np.zeros(1, np.int64)
        self.n_iter = int(np.ceil(np.log2(rng_max + 1))) if rng_max > 0 else 0

        # ---- float lanes
        def cat(parts: list[np.ndarray], dtype: Any, empty_shape: tuple[int, ...] = (0,)) -> np.ndarray:
            return np.concatenate(parts).astype(dtype) if parts else np.zeros(empty_shape, dtype=dtype)

        self.lane_cols = cat(lanes_cols, np.int64)
        self.lane_chan = cat(lanes_chan, np.int64)
        self.lane_base = cat(lanes_base, np.int64)
        self.table = np.ascontiguousarray(cat(rows, float, (0, 4)))
        s0 = cat(slope0, float)
        s1 = cat(slope1, float)
        lin_mask = np.isin(self.lane_chan, self.lin)
        self.lin_lanes = np.nonzero(lin_mask)[0]
        self.lin_slope0 = s0[self.lin_lanes]
        self.lin_slope1 = s1[self.lin_lanes]
        self.all_lanes_contiguous = bool(
            self.lane_cols.size == self.width and np.array_equal(self.lane_cols, np.arange(self.width))
        )

        # ---- quaternion groups
        self.groups: list[tuple[str, np.ndarray, np.ndarray, np.ndarray, tuple[np.ndarray, ...],
                                np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []
        for g, info in groups.items():
            if not info["chan"]:
                continue
            chan = np.array(info["chan"], dtype=np.int64)
            base = np.array(info["base"], dtype=np.int64)
            parts = info["tables"]
            ntab = len(parts[0][0])
            tables = tuple(np.ascontiguousarray(np.concatenate([p[0][i] for p in parts])) for i in range(ntab))
            om0 = np.array([p[1] for p in parts])
            om1 = np.array([p[2] for p in parts])
            cols = (col0[chan][:, None] + np.arange(4)).ravel()
            lin_local = np.nonzero(np.isin(chan, self.lin))[0]
            self.groups.append((g, chan, base, cols, tables, lin_local, om0[lin_local], om1[lin_local],
                                chan[lin_local]))
        self.opaque = opaque
        self.channels = list(channels)
        # all quaternion channels in group order, one linear-extrapolation pass for all of them
        qchan = [grp[1] for grp in self.groups]
        self.quat_chan = np.concatenate(qchan) if qchan else np.zeros(0, dtype=np.int64)
        self.quat_cols = np.concatenate([grp[3] for grp in self.groups]) if qchan else np.zeros(0, np.int64)
        self.quat_slices: list[slice] = []
        start = 0
        for grp in self.groups:
            self.quat_slices.append(slice(start, start + len(grp[1])))
            start += len(grp[1])
        qlin = np.nonzero(np.isin(self.quat_chan, self.lin))[0]
        self.qlin_local = qlin
        self.qlin_chan = self.quat_chan[qlin]
        self.qlin_om0 = om0_c[self.qlin_chan]
        self.qlin_om1 = om1_c[self.qlin_chan]
        self.t0_max = float(self.t0.max(initial=-np.inf))
        self.t1_min = float(self.t1.min(initial=np.inf))
        slope0_col = np.zeros(self.width)
        slope1_col = np.zeros(self.width)
        if self.lane_cols.size:
            slope0_col[self.lane_cols] = s0
            slope1_col[self.lane_cols] = s1

        def gtab(g: str, i: int, shape: tuple[int, ...]) -> np.ndarray:
            for gg, _chan, _base, _cols, tabs, *_rest in self.groups:
                if gg == g:
                    return np.ascontiguousarray(tabs[i], dtype=np.float64)
            return np.zeros(shape)

        one4 = (1, 4)
        # group tables in SEGMENT_TABLES order, then the segment lengths
        self._nb_args = (
            ctype, modes, self.t0, self.t1, self.kbase, maxidx, col0[:-1].copy(), widths, self.kp_flat,
            rowbase, nrows, self.table if self.table.size else np.zeros(one4), slope0_col, slope1_col,
            qbase, om0_c, om1_c,
            gtab("slerp", 0, one4), gtab("slerp", 1, one4), gtab("slerp", 2, (1,)), gtab("slerp", 3, (1,)),
            gtab("squad", 0, (1, 2, 4)), gtab("squad", 1, (1, 2, 4)), gtab("squad", 2, (1, 2)),
            gtab("squad", 3, (1,)),
            gtab("bspline", 0, one4), gtab("bspline", 1, (1, 3, 3)), gtab("bspline", 2, (1, 3)),
            gtab("bspline", 3, (1, 3, 4)), gtab("bspline", 4, (1,)),
        )
        self.group_tables = {g: dict(zip(SEGMENT_TABLES[g], tabs)) for g, _c, _b, _cols, tabs, *_r in self.groups}

    # ------------------------------------------------------------------------------------------------------
    def map_times(self, t: Array, inside: bool | None = None) -> Array:
        """Per-channel mapped times ``(F, C)`` inside each channel's range (:func:`animkit.splines.wrap_time`);
        ``inside`` is :meth:`all_inside` of ``t`` when the caller knows it."""
        T = t[:, None]
        if self.all_inside(t) if inside is None else inside:  # inside every channel's range: nothing to map
            return np.repeat(T, self.n_channels, axis=1)
        return self.ranges.wrap(T)  # type: ignore[return-value]

    def all_inside(self, t: Array) -> bool:
        """Whether every time lies inside every channel's key range (no mapping, no extrapolation)."""
        return bool(t.min() >= self.t0_max and t.max() <= self.t1_min)

    def locate(self, tm: Array) -> tuple[NDArray[np.int64], Array]:
        """Segment index ``(F, C)`` and local time ``t - break[idx]`` for mapped times."""
        j = ((tm - self.t0) * self.inv_w).astype(np.int64)
        np.minimum(j, self.n_buckets, out=j)
        jf = j + self.bbase
        lo = self.lo_tab.take(jf)
        if self.n_iter:
            hi = self.hi_tab.take(jf)
            kb = self.kbase
            kp = self.kp_flat
            for _ in range(self.n_iter):  # fixed, small number of bisection steps (not a loop over channels)
                mid = (lo + hi + 1) >> 1
                ok = kp.take(kb + mid) <= tm
                lo = np.where(ok, mid, lo)
                hi = np.where(ok, hi, mid - 1)
        return lo, tm - self.kp_flat.take(self.kbase + lo)

    def sample(self, t: NDArray[Any], backend: str | None = None) -> NDArray[Any]:
        """Packed values ``(F, width)`` at flat times ``t`` (F,), already validated finite.

        ``backend`` as :func:`animkit.backend.choose` for :data:`KERNEL` (work = frames x channels).  When
        ``"auto"`` chose the compiled sampler and it fails (a broken numba install), sampling falls back to numpy
        for the rest of the process with one :class:`~animkit.errors.AnimkitWarning`.

        Raises
        ------
        InvalidInputError
            An unknown backend, or a ``"linear"`` continuation that overflows float64 far from the keys.
        """
        req = requested(backend)
        if t.shape[0] == 0:
            return np.empty((0, self.width))
        choice = choose(KERNEL, t.shape[0] * max(self.n_channels, 1), req)
        if choice == "numba" and req == "numba":
            return self._sample_numba(t, req)
        if choice == "numba" and not _NUMBA_BROKEN:
            try:
                return self._sample_numba(t, req)
            except InvalidInputError:
                raise
            except Exception as err:  # a broken numba install must not break sampling: fall back, once loudly
                _mark_numba_broken(err)
        return self._sample_numpy(t, req)

    def _sample_numba(self, t: NDArray[Any], backend: str) -> NDArray[Any]:
        out = np.empty((t.shape[0], self.width))
        n_bad = _kernel()(np.ascontiguousarray(t, dtype=np.float64), *self._nb_args, out)
        if n_bad:  # a linear continuation overflowed float64
            raise _overflow(t, ~np.isfinite(out).all(axis=1))
        for c in self.opaque:
            ch = self.channels[c]
            out[:, self.col0[c]:self.col0[c + 1]] = np.asarray(ch.spline(t, backend=backend),
                                                               dtype=np.float64).reshape(len(t), -1)
        return out

    def _sample_numpy(self, t: NDArray[Any], backend: str) -> NDArray[Any]:
        # blocks of frames keep the (frames x channels) temporaries cache-sized; one block for a single frame
        block = max(1, 32768 // max(self.n_channels, 1))
        if t.shape[0] <= block:
            return self._sample_block(t, backend)
        return np.concatenate([self._sample_block(t[i:i + block], backend) for i in range(0, t.shape[0], block)])

    def _sample_block(self, t: NDArray[Any], backend: str) -> NDArray[Any]:
        F = t.shape[0]
        inside = self.all_inside(t)
        tm = self.map_times(t, inside)
        idx, dt = self.locate(tm)
        out: Array = np.empty((F, self.width))
        if self.lane_chan.size:
            lc = self.lane_chan
            r = self.table.take(self.lane_base + idx.take(lc, axis=1), axis=0)  # (F, L, 4)
            v = horner([r[..., m] for m in range(4)], dt.take(lc, axis=1))
            if self.lin_lanes.size and not inside:
                ll = self.lin_lanes
                extra = (t[:, None] - tm).take(lc[ll], axis=1)
                with np.errstate(over="ignore", invalid="ignore"):
                    v[:, ll] += extra * np.where(extra < 0, self.lin_slope0, self.lin_slope1)
                    ok = np.isfinite(np.add.reduce(v[:, ll], axis=None))
                if not ok and not np.isfinite(v[:, ll]).all():
                    raise _overflow(t, ~np.isfinite(v[:, ll]).all(axis=1))
            if self.all_lanes_contiguous:
                out = v
            else:
                out[:, self.lane_cols] = v
        if self.quat_chan.size:
            Q = np.empty((F, self.quat_chan.size, 4))
            for (g, chan, base, _cols, tabs, *_rest), sl in zip(self.groups, self.quat_slices):
                rr = base + idx.take(chan, axis=1)  # (F, Cg)
                u = dt.take(chan, axis=1) / tabs[_H_INDEX[g]].take(rr)
                Q[:, sl] = eval_segments(g, self.group_tables[g], rr, u)
            if self.qlin_local.size and not inside:
                ql = self.qlin_local
                extra = t[:, None] - tm.take(self.qlin_chan, axis=1)
                om = np.where((extra < 0)[..., None], self.qlin_om0, self.qlin_om1)
                Q[:, ql] = continue_rotation(Q[:, ql], om, extra)
            out[:, self.quat_cols] = Q.reshape(F, -1)
        for c in self.opaque:
            ch = self.channels[c]
            out[:, self.col0[c]:self.col0[c + 1]] = np.asarray(ch.spline(t, backend=backend),
                                                               dtype=np.float64).reshape(F, -1)
        return out


def _overflow(t: NDArray[Any], bad: Any) -> InvalidInputError:
    i = int(np.argmax(bad))
    return InvalidInputError(f"linear extrapolation overflows float64 at t={float(t[i])!r} (frame {i}): query "
                             "closer to the keys or rescale the times")
