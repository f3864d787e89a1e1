"""Compiled twin of the BVH frame-block parser (numba; imported only when :mod:`animkit.backend` picks it).

:func:`parse_block` reads whole frame lines (each ending in ``\\n``) into rows of C numbers.  It takes only the
numbers it can convert *exactly as strtod does*: a decimal ``[+-]digits[.digits][(e|E)[+-]digits]`` whose
significant digits form an integer ``m <= 2**53`` and whose decimal exponent ``e`` has ``|e| <= 22``.  Then ``m``
and ``10**|e|`` are exact doubles and one IEEE multiplication or division rounds correctly, so the result is the
correctly rounded value of the decimal, bit for bit what ``float()`` / ``np.fromstring`` return (Clinger's fast
path).  Anything else (more digits, huge exponents, ``nan``, a stray byte, a line of the wrong length) returns
status 1 and the caller parses the block with the numpy path, which also locates errors.
"""

from __future__ import annotations

import numba
import numpy as np

_POW10 = np.array([10.0 ** k for k in range(23)])
_MAX_EXACT = 1 << 53


@numba.njit(cache=True, nogil=True)
def parse_block(buf: np.ndarray, C: int, out: np.ndarray) -> tuple[int, int]:  # pragma: no cover - compiled
    """Parse ``buf`` (uint8, whole lines) into ``out`` (rows, C); returns (rows written, status 0 ok / 1 refuse)."""
    n = buf.size
    pow10 = _POW10
    i = 0
    row = 0
    col = 0
    while i < n:
        c = buf[i]
        if c == 10:  # end of line: blank or exactly C numbers
            if col != 0:
                if col != C:
                    return row, 1
                row += 1
                col = 0
            i += 1
            continue
        if c <= 32:
            i += 1
            continue
        # a number
        neg = False
        if c == 45 or c == 43:
            neg = c == 45
            i += 1
        m = 0
        nd = 0  # significant digits kept in m
        dexp = 0  # decimal exponent adjustment from the fraction
        seen = False
        while i < n and 48 <= buf[i] <= 57:
            seen = True
            d = buf[i] - 48
            if m > 0 or d > 0:
                nd += 1
                if nd > 17:
                    return row, 1
                m = m * 10 + d
            i += 1
        if i < n and buf[i] == 46:  # '.'
            i += 1
            while i < n and 48 <= buf[i] <= 57:
                seen = True
                d = buf[i] - 48
                if m > 0 or d > 0:
                    nd += 1
                    if nd > 17:
                        return row, 1
                    m = m * 10 + d
                dexp -= 1
                i += 1
        if not seen:
            return row, 1
        if i < n and (buf[i] == 101 or buf[i] == 69):  # e / E
            i += 1
            eneg = False
            if i < n and (buf[i] == 45 or buf[i] == 43):
                eneg = buf[i] == 45
                i += 1
            e = 0
            got = False
            while i < n and 48 <= buf[i] <= 57:
                got = True
                if e < 10000:
                    e = e * 10 + (buf[i] - 48)
                i += 1
            if not got:
                return row, 1
            dexp += -e if eneg else e
        if i < n and buf[i] > 32:  # the number must end at whitespace
            return row, 1
        if col >= C or row >= out.shape[0]:
            return row, 1
        if m == 0:
            v = 0.0
        elif m > _MAX_EXACT or dexp > 22 or dexp < -22:
            return row, 1
        elif dexp >= 0:
            v = float(m) * pow10[dexp]
        else:
            v = float(m) / pow10[-dexp]
        out[row, col] = -v if neg else v
        col += 1
    if col != 0:
        return row, 1
    return row, 0
