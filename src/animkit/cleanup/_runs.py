"""Private helpers on boolean frame masks (runs, hysteresis, minimum durations), vectorized over frames."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

BoolArray = NDArray[np.bool_]
IntArray = NDArray[np.int64]


def runs(mask: BoolArray) -> tuple[IntArray, IntArray]:
    """Starts and ends (exclusive) of the runs of True in a 1-D mask."""
    d = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return np.flatnonzero(d == 1).astype(np.int64), np.flatnonzero(d == -1).astype(np.int64)


def run_labels(mask: BoolArray) -> IntArray:
    """1-based label of each True frame's run, 0 for False frames."""
    starts = np.diff(np.concatenate([[0], mask.astype(np.int8)])) == 1
    return np.where(mask, np.cumsum(starts), 0).astype(np.int64)


def hysteresis(on: BoolArray, hold: BoolArray) -> BoolArray:
    """Frames in runs of ``hold`` that contain at least one ``on`` frame (``on`` implies ``hold``)."""
    hold = hold | on
    lab = run_labels(hold)
    has_on = np.bincount(lab[on], minlength=int(lab.max(initial=0)) + 1) > 0
    has_on[0] = False
    return np.asarray(has_on[lab], dtype=bool)


def drop_short(mask: BoolArray, min_len: int) -> BoolArray:
    """``mask`` without its runs shorter than ``min_len`` frames."""
    if min_len <= 1:
        return mask.copy()
    s, e = runs(mask)
    out = mask.copy()
    for a, b in zip(s[(e - s) < min_len].tolist(), e[(e - s) < min_len].tolist()):
        out[a:b] = False
    return out


def fill_short_gaps(mask: BoolArray, min_len: int) -> BoolArray:
    """``mask`` with its interior False runs shorter than ``min_len`` frames set to True."""
    if min_len <= 1:
        return mask.copy()
    s, e = runs(~mask)
    out = mask.copy()
    inner = (s > 0) & (e < mask.size) & ((e - s) < min_len)
    for a, b in zip(s[inner].tolist(), e[inner].tolist()):
        out[a:b] = True
    return out
