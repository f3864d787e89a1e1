"""Numpy kernels of forward kinematics: the DoF walk of :mod:`animkit.rig.dofs`, and hierarchy chaining.

The walk
--------
One formula (the module docstring of :mod:`animkit.rig.dofs`), written once: :func:`_generate` emits it for one
skeleton as straight-line Python, with the skeleton's constants folded in (zero and unit entries of the frames
vanish, identity ``pre``/``post`` rotations cost nothing, a rotation about a coordinate axis only mixes two
columns).  Every 3x3 entry is a local variable, so the same code runs on

* Python floats, one pose at a time (small batches: no numpy call per operation, ~0.1 ms for 31 joints), or
* numpy rows ``(n,)`` of a batch-last chunk of poses (large batches: one broadcast multiply-add per entry, the
  structure-of-arrays speed of a compiled loop up to a constant).

Generated functions are cached on the skeleton's :class:`~animkit.rig.dofs.DofModel` (``_plans``), keyed by what
changes the folding: which joints carry translations, whether DoF axes/pivots are wanted, and whether joints are
chained (``chain=False`` gives every joint's parent-from-bone transform).  Like ``dataclasses`` and
``namedtuple``, this is code generation with ``exec`` of text built here from numbers only.

The compiled twin is :mod:`animkit.rig.kernels` (numba); the tests hold the two equal.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..transforms.quaternion import matrix_from_quat
from .dofs import ROTATION, SLIDE, TRANSLATION, DofModel

__all__ = ["by_levels", "chain", "chain_in_place", "chain_levels", "fk_by_levels", "frames", "frames_last",
           "local_transforms", "model_levels", "parent_from_bone", "quaternion_locals", "walk"]

Array = NDArray[Any]
Entry = float | str  # a constant folded at generation time, or the name of a local variable
Walk = Callable[..., None]

SMALL = 16  # up to this many poses the walk runs on Python floats, one pose at a time
CHUNK = 16384  # poses per batch-last chunk (temporaries stay in cache)
# up to this many poses FK without DoF outputs goes joint-vectorized (fk_by_levels): measured on the 31-joint CMU
# skeleton, the crossover with the batch-last walk lies near 1500 poses in float64 and 500 in float32
LEVELS_MAX: dict[Any, int] = {np.float64: 1024, np.float32: 384}


# --------------------------------------------------------------------------------------------- generator
class _Code:
    """Straight-line code being emitted: every computed entry becomes a fresh local variable."""

    def __init__(self) -> None:
        self.lines: list[str] = []
        self.n = 0

    def let(self, expr: str) -> str:
        name = f"v{self.n}"
        self.n += 1
        self.lines.append(f"    {name} = {expr}")
        return name

    def lin(self, terms: Sequence[tuple[float, Entry, Entry]]) -> Entry:
        """``sum coef * a * b`` with constants folded; returns a constant, an existing variable or a new one."""
        const = 0.0
        parts: list[tuple[float, str]] = []
        for coef, a, b in terms:
            if isinstance(a, float):
                coef, a = coef * a, b
            elif isinstance(b, float):
                coef = coef * b
            else:
                if coef != 0.0:
                    parts.append((coef, f"{a}*{b}"))
                continue
            if coef == 0.0:
                continue
            if isinstance(a, float):
                const += coef * a
            else:
                parts.append((coef, a))
        if not parts:
            return const
        if len(parts) == 1 and parts[0][0] == 1.0 and const == 0.0 and "*" not in parts[0][1]:
            return parts[0][1]  # an existing variable (or input row): no new line
        expr = ""
        for coef, x in parts:
            sign = "-" if coef < 0 else "+"
            mag = abs(coef)
            term = x if mag == 1.0 else f"{mag!r}*{x}"
            expr += f" {sign} {term}" if expr else (f"-{term}" if sign == "-" else term)
        if const != 0.0:
            expr += f" + {const!r}" if const > 0 else f" - {-const!r}"
        return self.let(expr)


def _matmul(code: _Code, a: list[Entry], b: list[Entry]) -> list[Entry]:
    return [code.lin([(1.0, a[3 * i + m], b[3 * m + k]) for m in range(3)]) for i in range(3) for k in range(3)]


def _rotate(code: _Code, r: list[Entry], k: int, cs: Entry, sn: Entry) -> list[Entry]:
    """``r @ R_k(angle)`` (``cs``, ``sn`` its cosine and sine): the two columns other than ``k`` mix."""
    i1, i2 = (k + 1) % 3, (k + 2) % 3
    r = list(r)
    for i in range(3):
        a, b = r[3 * i + i1], r[3 * i + i2]
        r[3 * i + i1] = code.lin([(1.0, a, cs), (1.0, b, sn)])
        r[3 * i + i2] = code.lin([(1.0, b, cs), (-1.0, a, sn)])
    return r


def _const3x3(m: Array) -> list[Entry]:
    return [float(x) for x in np.asarray(m, dtype=float).reshape(9)]


def _generate(model: DofModel, moving: tuple[int, ...], dofs: bool, chain: bool, arrays: bool) -> Walk:
    """The walk of ``model`` as a Python function ``walk(P, T, C, S, O)`` (see the module docstring).

    ``P[3j + k]`` is pose component k of joint j, ``T[3i + k]`` the translation of joint ``moving[i]`` (the
    other joints have none), ``C[d]``/``S[d]`` the cosine and sine of rotation DoF ``d``.  The walk writes
    ``O[16 j + 4 i + k]`` = entry (i, k < 4, i < 3) of joint j's ``local_from_bone`` (``parent_from_bone`` when
    ``chain`` is False; the last rows are the caller's), and with ``dofs`` ``O[16 J + 6 d + c]`` = DoF d's axis
    (c < 3) and pivot (c >= 3).  ``O`` is a list of floats or the rows of a 2-D array.  Each entry is written as
    soon as it is final; for ``arrays`` (rows of a batch-last chunk) every temporary is deleted after its last
    use, so the working set stays small and numpy reuses the freed buffers (3x faster than keeping them).
    """
    code = _Code()
    eye: list[Entry] = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
    zero3: list[Entry] = [0.0, 0.0, 0.0]
    trow = {j: 3 * i for i, j in enumerate(moving)}  # T holds the translation rows of the moving joints only
    nj = model.n_joints
    world_r: list[list[Entry]] = []
    world_t: list[list[Entry]] = []

    def put(slot: int, e: Entry) -> None:
        code.lines.append(f"    O[{slot}] = {e!r}" if isinstance(e, float) else f"    O[{slot}] = {e}")

    for j in range(nj):
        p = int(model.parents[j])
        wp, tp = (world_r[p], world_t[p]) if (chain and p >= 0) else (eye, zero3)
        off: list[Entry] = [float(x) for x in model.offsets[j]]
        if j in trow:
            off = [code.lin([(1.0, off[k], 1.0), (1.0, f"T[{trow[j] + k}]", 1.0)]) for k in range(3)]
        t = [code.lin([(1.0, wp[3 * i + k], off[k]) for k in range(3)] + [(1.0, tp[i], 1.0)]) for i in range(3)]
        plain = bool(model.plain[j])
        r = wp if plain else _matmul(code, wp, _const3x3(model.pre_rotation[j]))
        for d in range(int(model.joint_start[j]), int(model.joint_start[j + 1])):
            kind, k = int(model.kind[d]), int(model.axis[d])
            frame, origin = (wp, tp) if kind == TRANSLATION else (r, t)
            axis = [frame[3 * i + k] for i in range(3)]
            if dofs:  # recorded before the DoF acts (the lecture's convention)
                for c in range(3):
                    put(16 * nj + 6 * d + c, axis[c])
                    put(16 * nj + 6 * d + 3 + c, origin[c])
            if kind == ROTATION:
                r = _rotate(code, r, k, f"C[{d}]", f"S[{d}]")
            elif kind == SLIDE:
                x = f"P[{int(model.source[d])}]"
                t = [code.lin([(1.0, t[i], 1.0), (1.0, axis[i], x)]) for i in range(3)]
        if not plain:
            r = _matmul(code, r, _const3x3(model.post_rotation[j]))
        for i in range(3):  # rows of [R | t]
            for k in range(3):
                put(16 * j + 4 * i + k, r[3 * i + k])
            put(16 * j + 4 * i + 3, t[i])
        world_r.append(r)
        world_t.append(t)
    lines = _allocate(code.lines, free=arrays)
    src = "def walk(P, T, C, S, O):\n" + ("\n".join(lines) or "    pass") + "\n"
    namespace: dict[str, Any] = {}
    exec(compile(src, f"<animkit.rig walk of {nj} joints>", "exec"), namespace)
    fn: Walk = namespace["walk"]
    fn.__doc__ = src  # the generated source, for whoever debugs it
    return fn


_VAR = re.compile(r"\bv\d+\b")
_DEF = re.compile(r"    (v\d+) = (.*)")


def _allocate(lines: list[str], free: bool) -> list[str]:
    """Rename the temporaries of straight-line code onto few local names (a free name is reused as soon as its
    value is dead), and with ``free`` ``del`` every name whose value died and was not reused on that line.

    Python's compiler slows down with the number of distinct locals (1000 joints: ~20k temporaries, ~1 s); after
    this pass a function has about as many locals as values live at once.
    """
    last: dict[str, int] = {}
    for i, ln in enumerate(lines):
        for v in _VAR.findall(ln):
            last[v] = i
    name: dict[str, str] = {}
    pool: list[str] = []  # free names, reused last-in first-out
    n_names = 0
    out = []
    for i, ln in enumerate(lines):
        m = _DEF.match(ln)
        target, rhs = (m.group(1), m.group(2)) if m else (None, ln)
        uses = _VAR.findall(rhs)
        rhs = _VAR.sub(lambda mo: name[mo.group(0)], rhs)
        dead = list(dict.fromkeys(name[v] for v in uses if last[v] == i))
        pool.extend(dead)
        reused = None
        if target is None:
            out.append(rhs)
        else:
            if pool:
                reused = new = pool.pop()
            else:
                new = f"r{n_names}"
                n_names += 1
            name[target] = new
            out.append(f"    {new} = {rhs}")
            if last.get(target, i) == i:  # computed but never read
                pool.append(new)
                reused = None
        if free:
            gone = [d for d in dead if d != reused]
            if gone:
                out.append(f"    del {', '.join(gone)}")
    return out


def _walk_fn(model: DofModel, moving: tuple[int, ...], dofs: bool, chain: bool, arrays: bool) -> Walk:
    key = ("walk", moving, dofs, chain, arrays)
    fn = model._plans.get(key)
    if fn is None:
        if len(model._plans) > 64:  # a few variants per skeleton in practice; never unbounded
            model._plans.clear()
        fn = model._plans[key] = _generate(model, moving, dofs, chain, arrays)
    return fn


# --------------------------------------------------------------------------------------------- driver
def _angle_rows(model: DofModel) -> NDArray[np.int64]:
    """Pose row of every DoF's angle (rotations; 0 for the others, whose cosines are never read)."""
    hit = model._plans.get("angle_rows")
    if hit is None:
        hit = model._plans["angle_rows"] = np.where(model.kind == ROTATION, model.source, 0)
    return hit


def _moving(tf: Array | None) -> tuple[int, ...]:
    """Joints whose translation is non-zero somewhere in the batch (the others fold away)."""
    if tf is None:
        return ()
    n, nj = tf.shape[:2]
    return tuple(int(j) for j in np.flatnonzero(tf.reshape(n, 3 * nj).any(axis=0).reshape(nj, 3).any(axis=1)))


def walk(model: DofModel, pf: Array, tf: Array | None, dtype: Any, *, dofs: bool = False,
         chain: bool = True, last: bool = False) -> tuple[Array, Array | None, Array | None]:
    """Frames (n, J, 4, 4) and, with ``dofs``, DoF axes and pivots (n, D, 3) of poses ``pf`` (n, J, 3).

    ``tf`` (n, J, 3) or None are the translations.  Computed in ``dtype`` (float32 or float64); small batches
    compute in float64 and round once.  With ``chain`` False the frames are every joint's ``parent_from_bone``.
    With ``last`` (not with ``dofs``) the frames come batch-last, (J, 4, 4, n): the walk's own layout above
    ``SMALL`` poses, without the transposing copy (a view of the walk's buffer when one chunk holds every pose).
    """
    n, nj = pf.shape[:2]
    nd = model.n_dofs
    n_rows = 16 * nj + (6 * nd if dofs else 0)
    if n == 0 or nj == 0:
        fr = np.zeros((n, nj, 4, 4), dtype=dtype)
        fr[..., 3, 3] = 1
        empty = np.zeros((n, nd, 3), dtype=dtype) if dofs else None
        return fr, empty, None if empty is None else empty.copy()
    moving = _moving(tf)
    fn = _walk_fn(model, moving, dofs, chain, n > SMALL)
    cidx = _angle_rows(model)
    if n <= SMALL:
        flat = pf.reshape(n, 3 * nj).astype(float)
        ang = flat[:, cidx]
        cs = np.cos(ang).tolist()
        sn = np.sin(ang).tolist()
        rows = flat.tolist()
        trows = tf[:, moving].reshape(n, 3 * len(moving)).astype(float).tolist() if (tf is not None and moving) \
            else None
        template = [0.0] * n_rows
        template[15:16 * nj:16] = [1.0] * nj
        res = []
        for b in range(n):
            o = template.copy()
            fn(rows[b], trows[b] if trows is not None else (), cs[b], sn[b], o)
            res.append(o)
        arr = np.array(res, dtype=dtype)
        frames = arr[:, :16 * nj].reshape(n, nj, 4, 4)
        if not dofs:
            return (np.moveaxis(frames, 0, -1) if last else frames), None, None
        dp = arr[:, 16 * nj:].reshape(n, nd, 2, 3)
        return frames, dp[:, :, 0], dp[:, :, 1]
    # batch-last chunks: every output entry is a row of a buffer padded off a power-of-two stride (cache aliasing
    # made the transposing copy 5x slower without the pad); one transposing copy per chunk writes the results
    frames = np.empty((nj, 4, 4, n) if last else (n, nj, 4, 4), dtype=dtype)
    ax = np.empty((n, nd, 3), dtype=dtype) if dofs else None
    pv = np.empty((n, nd, 3), dtype=dtype) if dofs else None
    m = min(n, CHUNK)
    buf = np.zeros((n_rows, m + 24), dtype=dtype)
    buf[15:16 * nj:16] = 1
    fbuf = buf[:16 * nj].reshape(nj, 4, 4, m + 24)
    dbuf = buf[16 * nj:].reshape(nd, 2, 3, m + 24) if dofs else buf[:0]
    for a in range(0, n, CHUNK):
        b = min(n, a + CHUNK)
        w = b - a
        pt = np.ascontiguousarray(pf[a:b].reshape(w, 3 * nj).T)
        tt = np.ascontiguousarray(tf[a:b, moving].reshape(w, 3 * len(moving)).T) if (tf is not None and moving) \
            else ()
        ang = pt[cidx]
        fn(pt, tt, np.cos(ang), np.sin(ang), buf[:, :w] if w < m + 24 else buf)
        if last and w == n:
            return fbuf[..., :w], None, None
        if last:
            frames[..., a:b] = fbuf[..., :w]
            continue
        frames[a:b] = np.moveaxis(fbuf[..., :w], -1, 0)
        if ax is not None and pv is not None:
            ax[a:b] = np.moveaxis(dbuf[:, 0, :, :w], -1, 0)
            pv[a:b] = np.moveaxis(dbuf[:, 1, :, :w], -1, 0)
    return frames, ax, pv


# --------------------------------------------------------------------------------------------- joint part
_ROTATIONS: dict[tuple[int, ...], Walk] = {}  # one generated product per sequence of rotation axes (<= 40 kinds)


def _rotation_fn(axes: tuple[int, ...]) -> Walk:
    """``rot(C, S, O)``: ``O[..., i, k]`` = entry (i, k) of ``R_a0(q0) R_a1(q1) ...`` for coordinate axes ``axes``,
    ``C[s]``/``S[s]`` the cosine and sine of the s-th angle: the walk's rotations (:func:`_rotate`) from the
    identity, generated as straight-line code with the constants folded (a joint's first rotation costs nothing)."""
    fn = _ROTATIONS.get(axes)
    if fn is None:
        code = _Code()
        r: list[Entry] = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
        for s, k in enumerate(axes):
            r = _rotate(code, r, k, f"C[{s}]", f"S[{s}]")
        for i in range(3):
            for k in range(3):
                e = r[3 * i + k]
                code.lines.append(f"    O[..., {i}, {k}] = {e!r}" if isinstance(e, float) else f"    O[..., {i}, {k}] = {e}")
        src = "def rot(C, S, O):\n" + "\n".join(_allocate(code.lines, free=True)) + "\n"
        namespace: dict[str, Any] = {}
        exec(compile(src, f"<animkit.rig joint rotation {axes}>", "exec"), namespace)
        fn = _ROTATIONS[axes] = namespace["rot"]
        fn.__doc__ = src
    return fn


def _local_plan(model: DofModel) -> dict[str, Any]:
    """Joints grouped by their sequence of rotation axes (and whether their frames are the identity), each group's
    angle columns, pre / post rotations and pistons: what :func:`local_transforms` needs, cached on the model."""
    hit = model._plans.get("local plan")
    if hit is not None:
        return hit  # type: ignore[no-any-return]
    nj = model.n_joints
    keys: dict[tuple[tuple[int, ...], bool], list[int]] = {}
    for j in range(nj):
        ds = range(int(model.joint_start[j]), int(model.joint_start[j + 1]))
        axes = tuple(int(model.axis[d]) for d in ds if model.kind[d] == ROTATION)
        keys.setdefault((axes, bool(model.plain[j])), []).append(j)
    rows: list[int] = []
    groups = []
    for (axes, plain), js in keys.items():
        idx = np.asarray(js, dtype=np.intp)
        g = len(js)
        col = len(rows)
        for s in range(len(axes)):  # column block s: the s-th rotation angle of every joint of the group
            for j in js:
                rot = [d for d in range(int(model.joint_start[j]), int(model.joint_start[j + 1]))
                       if model.kind[d] == ROTATION]
                rows.append(int(model.source[rot[s]]))
        sel: Any = slice(js[0], js[-1] + 1) if js == list(range(js[0], js[-1] + 1)) else idx
        groups.append(dict(sel=sel, g=g, col=col, n=len(axes), fn=_rotation_fn(axes), plain=plain,
                           pre=None if plain else np.array(model.pre_rotation[idx]),
                           post=None if plain else np.array(model.post_rotation[idx])))
    slide = np.flatnonzero(model.kind == SLIDE)
    pj = model.joint[slide]
    plan = dict(groups=groups, rows=np.asarray(rows, dtype=np.intp), pistons=pj,
                piston_rows=np.asarray(model.source[slide], dtype=np.intp),
                piston_axes=np.array(model.pre_rotation[pj][:, :, 0]), offsets=np.array(model.offsets),
                levels=model_levels(model))
    model._plans["local plan"] = plan
    return plan


def local_transforms(model: DofModel, pf: Array, tf: Array | None, dtype: Any) -> Array:
    """Every joint's ``parent_from_bone`` (n, J, 4, 4) of poses ``pf`` (n, J, 3) and translations ``tf``: the joint
    part of the walk, ``T(offset + translation + slide) pre R_dofs post``, vectorized over the joints of each group
    (same rotation axes) and the poses; computed in ``dtype``."""
    plan = _local_plan(model)
    n, nj = pf.shape[:2]
    out = np.empty((n, nj, 4, 4), dtype=dtype)
    out[..., 3, :3] = 0.0
    out[..., 3, 3] = 1.0
    flat = pf.reshape(n, 3 * nj)
    rows = plan["rows"]
    if rows.size:
        ang = flat[:, rows]
        if ang.dtype != dtype:
            ang = ang.astype(dtype)
        c, s = np.cos(ang), np.sin(ang)
    for gr in plan["groups"]:
        g, a, sel = gr["g"], gr["col"], gr["sel"]
        cs = [c[:, a + g * k: a + g * (k + 1)] for k in range(gr["n"])] if gr["n"] else []
        sn = [s[:, a + g * k: a + g * (k + 1)] for k in range(gr["n"])] if gr["n"] else []
        if gr["plain"] and isinstance(sel, slice):
            gr["fn"](cs, sn, out[:, sel, :3, :3])  # straight into the result
            continue
        r = np.empty((n, g, 3, 3), dtype=dtype)
        gr["fn"](cs, sn, r)
        out[:, sel, :3, :3] = r if gr["plain"] else gr["pre"] @ r @ gr["post"]
    t = out[..., :3, 3]
    t[...] = plan["offsets"] if tf is None else plan["offsets"] + tf
    pj = plan["pistons"]
    if pj.size:  # a piston slides along its DoF frame's x axis, R_rest A joint_axis
        t[:, pj] += flat[:, plan["piston_rows"], None] * plan["piston_axes"]
    return out


def chain_in_place(levels: list[tuple[NDArray[np.intp], NDArray[np.int64]]], m: Array) -> Array:
    """Turn ``parent_from_bone`` (..., J, 4, 4) into ``local_from_bone`` in place, one batched product per depth
    (``levels`` from :func:`chain_levels`)."""
    for idx, pidx in levels:
        m[..., idx, :, :] = m[..., pidx, :, :] @ m[..., idx, :, :]
    return m


def fk_by_levels(model: DofModel, pf: Array, tf: Array | None, dtype: Any) -> Array:
    """``local_from_bone`` (n, J, 4, 4) as the chain of the joints' ``parent_from_bone`` (the definition of FK;
    equal to the walk): few numpy calls whatever the number of poses, the fast form for a handful of poses."""
    return chain_in_place(_local_plan(model)["levels"], local_transforms(model, pf, tf, dtype))


def by_levels(n: int, nj: int, dtype: Any) -> bool:
    """Whether ``n`` poses of ``nj`` joints go joint-vectorized (:func:`fk_by_levels`, :func:`local_transforms`)
    rather than through the batch-last walk: from 2 to ``LEVELS_MAX`` poses (per dtype), where the walk's fixed
    cost of one numpy call per entry still dominates (31 joints: 0.11 ms for 2 poses against 0.2 ms, 0.2 ms for 16
    against 1 ms); one pose runs the walk on Python floats (as fast, no numpy call per joint)."""
    return 1 < n <= LEVELS_MAX[np.dtype(dtype).type] and nj > 0


def frames(model: DofModel, pf: Array, tf: Array | None, dtype: Any) -> Array:
    """``local_from_bone`` (n, J, 4, 4) of poses ``pf`` (n, J, 3) (translations ``tf`` or None), by the faster of
    :func:`fk_by_levels` and :func:`walk` for this size."""
    n, nj = pf.shape[:2]
    if by_levels(n, nj, dtype):
        return fk_by_levels(model, pf, tf, dtype)
    return walk(model, pf, tf, dtype)[0]


def frames_last(model: DofModel, pf: Array, tf: Array | None, dtype: Any) -> Array:
    """:func:`frames` batch-last, (J, 4, 4, n): the same values (the same form for this size), without the
    walk's transposing copy."""
    n, nj = pf.shape[:2]
    if by_levels(n, nj, dtype):
        return np.moveaxis(fk_by_levels(model, pf, tf, dtype), 0, -1)
    return walk(model, pf, tf, dtype, last=True)[0]


def parent_from_bone(model: DofModel, pf: Array, tf: Array | None, dtype: Any) -> Array:
    """Every joint's ``parent_from_bone`` (n, J, 4, 4): :func:`local_transforms`, or the walk without chaining for
    large batches (its batch-last chunks stay in cache)."""
    n, nj = pf.shape[:2]
    if by_levels(n, nj, dtype):
        return local_transforms(model, pf, tf, dtype)
    return walk(model, pf, tf, dtype, chain=False)[0]


# --------------------------------------------------------------------------------------------- chaining
def chain_levels(par: NDArray[np.int64]) -> list[tuple[NDArray[np.intp], NDArray[np.int64]]]:
    """(joints, their parents) for every hierarchy depth >= 1, shallowest first (``par[j] < j``)."""
    depth = np.zeros(len(par), dtype=np.int64)
    for j, p in enumerate(par.tolist()):
        if p >= 0:
            depth[j] = depth[p] + 1
    out = []
    for d in range(1, int(depth.max(initial=0)) + 1):
        idx = np.flatnonzero(depth == d)
        out.append((idx, par[idx]))
    return out


def model_levels(model: DofModel) -> list[tuple[NDArray[np.intp], NDArray[np.int64]]]:
    """:func:`chain_levels` of the model's hierarchy, cached on the model."""
    hit = model._plans.get("levels")
    if hit is None:
        hit = model._plans["levels"] = chain_levels(np.asarray(model.parents, dtype=np.int64))
    return hit


def chain(par: NDArray[np.int64], m: Array) -> Array:
    """``local_from_bone`` (..., J, 4, 4) from ``parent_from_bone`` ``m``: one batched product per depth."""
    out = np.array(m, copy=True)
    for idx, pidx in chain_levels(par):
        out[..., idx, :, :] = out[..., pidx, :, :] @ m[..., idx, :, :]
    return out


def quaternion_locals(rest_axes: Array, axes: Array, offsets: Array, qf: Array, tf: Array | None,
                      dtype: Any) -> Array:
    """``parent_from_bone`` (n, J, 4, 4) of quaternion poses ``qf`` (n, J, 4): ``T(offset + t) R_rest A R(q) A^T``.

    ``rest_axes`` is ``R_rest A`` (J, 3, 3) and ``axes`` is ``A``; joint kinds are not applied (the documented
    meaning of a quaternion pose).
    """
    n, nj = qf.shape[:2]
    out = np.zeros((n, nj, 4, 4), dtype=dtype)
    r = matrix_from_quat(qf.astype(float))
    eye = np.broadcast_to(np.eye(3), np.shape(axes))
    if not (np.array_equal(rest_axes, eye) and np.array_equal(axes, eye)):  # BVH rigs: the quaternion's matrix
        r = rest_axes @ r @ np.swapaxes(axes, -1, -2)
    out[..., :3, :3] = r
    out[..., :3, 3] = offsets if tf is None else offsets + tf
    out[..., 3, 3] = 1
    return out
