"""The lecture's "Splines Review" table, measured: interpolation, continuity (C0/C1/C2) and locality of each kind.

:func:`property_report` builds every kind on the same random keyframes and measures

- the interpolation error at the keys, ``max |s(t_i) - f_i|``;
- the largest jump of the value, first and second derivative across the interior knots (one-sided limits of the
  pieces, relative to the size of that derivative on the curve);
- locality: the middle key's value is moved, and every key interval is sampled before and after; the report counts
  the intervals that changed.

A property gets a check when the measurement says so: error or jump below ``tol`` (1e-9), and "local" when the
move left some intervals unchanged (the lecture: "moving one control point does not modify the whole curve").  Nothing in the table is typed in.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ._registry import make
from .easing import EASINGS
from .editing import move_key

__all__ = ["LECTURE_TABLE", "PropertyRow", "SplineReport", "property_report"]

# the lecture's "Splines Review": (interpolation, continuity = C2, locality)
LECTURE_TABLE: dict[str, tuple[bool, bool, bool]] = {
    "linear": (True, False, True),
    "natural": (True, True, False),
    "hermite": (True, False, True),
    "bezier": (True, False, True),
    "catmull-rom": (True, False, True),
    "bspline": (False, True, True),
}

DEFAULT_KINDS = ("linear", "natural", "hermite", "bezier", "catmull-rom", "bspline", "step", "monotone", "tcb",
                 "centripetal", "natural-periodic", "eased")

CHECK, CROSS = "\u2713", "\u2717"


@dataclass(frozen=True)
class PropertyRow:
    """Measured properties of one kind."""

    kind: str
    interp_error: float
    jumps: tuple[float, float, float]  # relative C0, C1, C2 jumps
    changed: int  # key intervals changed by moving the middle key
    n_intervals: int
    tol: float

    @property
    def interpolates(self) -> bool:
        return self.interp_error <= self.tol

    @property
    def continuity(self) -> tuple[bool, bool, bool]:
        """(C0, C1, C2): C^k holds when the jumps of derivatives 0..k are all below ``tol``."""
        ok = [j <= self.tol for j in self.jumps]
        return ok[0], ok[0] and ok[1], ok[0] and ok[1] and ok[2]

    @property
    def c2(self) -> bool:
        return self.continuity[2]

    @property
    def local(self) -> bool:
        """Moving one key leaves part of the curve untouched (the lecture: "does not modify the whole curve")."""
        return self.changed < self.n_intervals


@dataclass(frozen=True)
class SplineReport:
    """Rows of :func:`property_report`; ``str(report)`` is the printed table."""

    rows: tuple[PropertyRow, ...]
    n_keys: int
    seed: int

    def lecture_mismatches(self) -> list[str]:
        """Lecture kinds whose measured (interpolation, C2, locality) differ from the lecture's table."""
        bad = []
        for r in self.rows:
            want = LECTURE_TABLE.get(r.kind)
            if want is not None and (r.interpolates, r.c2, r.local) != want:
                bad.append(r.kind)
        return bad

    def table(self) -> str:
        def mark(b: bool) -> str:
            return CHECK if b else CROSS

        head = (f"{'kind':<17}{'interp err':>11}{'C0 jump':>10}{'C1 jump':>10}{'C2 jump':>10}{'changed':>9}"
                f"  {'Interp':^6} {'C0':^2} {'C1':^2} {'C2':^2} {'Continuity':^10} {'Locality':^8}  lecture")
        lines = [
            f"Splines Review, measured on {self.n_keys} random keys (seed {self.seed}); tolerance "
            f"{self.rows[0].tol:g}; 'changed' = key intervals changed when the middle key moves",
            head,
            "-" * len(head),
        ]
        for r in self.rows:
            c0, c1, c2 = r.continuity
            want = LECTURE_TABLE.get(r.kind)
            lec = "-" if want is None else ("agrees" if (r.interpolates, r.c2, r.local) == want else "DIFFERS")
            lines.append(
                f"{r.kind:<17}{r.interp_error:>11.1e}{r.jumps[0]:>10.1e}{r.jumps[1]:>10.1e}{r.jumps[2]:>10.1e}"
                f"{f'{r.changed}/{r.n_intervals}':>9}  {mark(r.interpolates):^6} {mark(c0):^2} {mark(c1):^2} "
                f"{mark(c2):^2} {mark(r.c2):^10} {mark(r.local):^8}  {lec}"
            )
        bad = self.lecture_mismatches()
        lines.append("")
        lines.append("Lecture table reproduced for linear, natural, hermite, bezier, catmull-rom, bspline: "
                     + ("yes" if not bad else f"NO ({', '.join(bad)})"))
        lines.append("Continuity = C2 (the lecture's column); bspline interpolates only its end keys (clamped).")
        return "\n".join(lines)

    def __str__(self) -> str:
        return self.table()


def _build(kind: str, t: np.ndarray, v: np.ndarray, rng: np.random.Generator) -> Any:
    n = t.size
    if kind == "hermite":
        return make("hermite", t, v, tangents=rng.normal(size=v.shape))
    if kind == "bezier":
        return make("bezier", t, v, controls=v[:-1, None] + rng.normal(size=(n - 1, 2)))
    if kind == "tcb":
        tcb = rng.uniform(-0.5, 0.5, (3, n))
        return make("tcb", t, v, tension=tcb[0], continuity=tcb[1], bias=tcb[2])
    if kind == "natural-periodic":
        vv = v.copy()
        vv[-1] = vv[0]
        return make("natural", t, vv, bc="periodic")
    if kind == "eased":
        names = [EASINGS[int(i)] for i in rng.integers(2, len(EASINGS), n - 1)]
        return make("eased", t, v, easing=names)
    if kind == "centripetal":
        return make("catmull-rom", t, v, alpha=0.5)
    return make(kind, t, v)


def _measure(kind: str, t: np.ndarray, v: np.ndarray, seed: int, tol: float) -> PropertyRow:
    s = _build(kind, t, v, np.random.default_rng(seed + 1))
    vals = v.copy()
    if kind == "natural-periodic":
        vals[-1] = vals[0]
    interp = float(np.abs(s(t) - vals).max())
    # sample each key interval densely (for relative jump scales and locality)
    u = np.linspace(0.0, 1.0, 41)
    q = (t[:-1, None] + np.diff(t)[:, None] * u).reshape(-1)
    jumps = []
    for nu in range(3):
        left, right = s.limits(nu)
        if left.size == 0:
            jumps.append(0.0)
            continue
        scale = max(1.0, float(np.abs(s(q, nu)).max()))
        jumps.append(float(np.abs(right - left).max()) / scale)
    # locality: move the middle key and compare every interval
    mid = t.size // 2
    moved = move_key(s, mid, value=s.keys[1][mid] + 1.0)
    diff = np.abs(moved(q) - s(q)).reshape(t.size - 1, u.size).max(axis=1)
    changed = int((diff > tol).sum())
    return PropertyRow(kind, interp, (jumps[0], jumps[1], jumps[2]), changed, t.size - 1, tol)


MAX_KEYS = 100_000


def property_report(kinds: Any = None, n_keys: int = 12, seed: int = 0, tol: float = 1e-9) -> SplineReport:
    """Measure interpolation, C0/C1/C2 and locality of spline kinds on random keyframes.

    Parameters
    ----------
    kinds : sequence of str, optional
        Kinds to measure (default: the lecture's six, then step, monotone, tcb, centripetal, natural-periodic,
        eased).  ``"natural-periodic"`` is ``make("natural", ..., bc="periodic")``.
    n_keys : int
        Number of random keys (at least 6 so the middle key has untouched intervals around it).
    seed : int
        Seed of the random keys (uneven times in [0.3, 1.5] s steps, values N(0, 1)).
    tol : float
        Threshold below which a measured error or jump counts as zero.
    """
    from ..errors import InvalidInputError

    if n_keys < 6:
        raise InvalidInputError(f"n_keys must be at least 6 for the locality measurement, got {n_keys}")
    if n_keys > MAX_KEYS:
        raise InvalidInputError(f"n_keys must be at most {MAX_KEYS} (the report samples 41 points per piece), "
                                f"got {n_keys}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InvalidInputError(f"seed must be a non-negative integer, got {seed!r}")
    rng = np.random.default_rng(seed)
    t = np.cumsum(rng.uniform(0.3, 1.5, n_keys))
    v = rng.normal(size=n_keys)
    rows = tuple(_measure(k, t, v, seed, tol) for k in (kinds or DEFAULT_KINDS))
    return SplineReport(rows, n_keys, seed)
