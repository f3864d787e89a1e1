"""The BVH writer: a layout for any :class:`~animkit.rig.motion.Motion` and the text writer.

See :mod:`animkit.io.bvh` for the conventions and :func:`animkit.io.bvh.write_bvh` for the public entry point.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import IO, Any

import numpy as np
from numpy.typing import NDArray

from ..errors import InvalidInputError
from ..rig.motion import Motion
from ..rig.skeleton import Skeleton
from ._bvh_types import _CHANNELS, BVHData

Array = NDArray[np.float64]


def bvh_from_motion(motion: Motion, *, channels: Sequence[Sequence[str]] | None = None,
                    end_sites: Sequence[tuple[int, Any]] | None = None, position_mode: str = "add") -> BVHData:
    """A :class:`BVHData` layout for ``motion`` (for writing motions that did not come from a BVH file).

    Default channels: each joint's rotations in its Euler order (only the axes of its ``dof_mask``; fixed joints
    none), with ``Xposition Yposition Zposition`` first on roots and on any joint whose translation moves.  With
    the default channels the motion is first put in the form every BVH reader agrees on: a joint that carries
    position channels has OFFSET 0 (the channels hold offset + translation), a joint whose translation is
    constant has it folded into its OFFSET, so ``position_mode="add"`` and ``"replace"`` read the same joints.
    Default End Sites: one per leaf joint at its ``extent``.
    """
    if channels is None and _needs_plain(motion.skeleton):
        motion = _plain_motion(motion)
    if channels is None:  # the form every reader agrees on (no position channels beside a non-zero OFFSET)
        from ._bvh_portable import portable_motion

        motion = portable_motion(motion)
    skel = motion.skeleton
    if channels is None:
        chans = []
        tr = motion.translations
        for j in range(skel.n_bones):
            ch = []
            if skel.parents[j] < 0 or (tr is not None and np.any(tr[:, j] != 0)):
                ch += ["Xposition", "Yposition", "Zposition"]
            if skel.joint_kinds[j] != "fixed":
                if len(set(skel.euler_orders[j])) != 3:
                    raise InvalidInputError(
                        f"joint {skel.names[j]!r}: BVH cannot store the proper Euler order {skel.euler_orders[j]} "
                        "(a CHANNELS line cannot repeat an axis)")
                ch += [f"{a}rotation" for a in skel.euler_orders[j] if skel.dof_mask[j, "XYZ".index(a)]]
            chans.append(tuple(ch))
    else:
        chans = [tuple(_CHANNELS[c.upper()][0] for c in ch) for ch in channels]
    if end_sites is None:
        es = tuple((j, np.asarray(skel.extents[j], dtype=float)) for j in range(skel.n_bones)
                   if not skel.children[j])
    else:
        es = tuple((int(p), np.asarray(o, dtype=float)) for p, o in end_sites)
    return BVHData(skel, motion, tuple(chans), es, skel.names, position_mode, None)


def _needs_plain(skel: Skeleton) -> bool:
    """Whether ``skel`` has what a CHANNELS line cannot say: joint axes frames, rest rotations, hinges, pistons."""
    eye = np.eye(3)
    axes = np.asarray(skel.axes)
    rest = np.asarray(skel.rest_rotations)
    return bool(any(k in ("hinge", "piston") for k in skel.joint_kinds)
                or not np.allclose(axes, eye, atol=1e-15) or not np.allclose(rest[:, 3], 1.0, atol=1e-15))


def _plain_motion(motion: Motion) -> Motion:
    """``motion`` re-expressed on a BVH-plain skeleton (identity axes and rest rotations; hinges and pistons as
    ball joints with position channels): each joint's parent-from-bone transform from forward kinematics becomes
    ``translate(offset + position) rotate(Euler in the joint's order)``, so world transforms are unchanged."""
    from ..rig.angles import joint_angles_from_local
    from ..rig.fk import forward_kinematics

    skel = motion.skeleton
    pfb = forward_kinematics(skel, motion.rotations, motion.translations).parent_from_bone  # (F, J, 4, 4)
    offsets = np.asarray(skel.offsets, dtype=float)
    orders = tuple(o if len(set(o)) == 3 else "ZYX" for o in skel.euler_orders)
    # every joint a 3-DoF ball of the plain rig first: its Euler angles, continuous over the frames
    balls = Skeleton.from_arrays(skel.names, skel.parents, offsets, skel.extents, euler_orders=orders)
    rot = joint_angles_from_local(balls, pfb[..., :3, :3])
    pos = pfb[..., :3, 3] - offsets
    scale = 1.0 + float(np.abs(offsets).max(initial=0.0))
    pos[np.abs(pos) < 1e-12 * scale] = 0.0  # no position channels from rounding noise
    rot[np.abs(rot) < 1e-15] = 0.0
    still = np.all(rot == 0, axis=(0, 2))
    kinds = tuple("fixed" if k == "fixed" and still[j] else ("free" if k == "free" else "ball")
                  for j, k in enumerate(skel.joint_kinds))
    plain = Skeleton.from_arrays(skel.names, skel.parents, offsets, skel.extents, joint_kinds=kinds,
                                 euler_orders=orders, radii=skel.radii)
    trans = pos if motion.translations is not None or np.any(pos != 0) else None
    return Motion.from_arrays(plain, rot, trans, frame_time=motion.frame_time, name=motion.name)


def _fmt_num(x: float) -> str:
    s = np.format_float_positional(float(x), trim="-", precision=9)
    return "0" if s in ("-0", "0") else s


def _depth_first(data: BVHData) -> BVHData:
    """``data`` with joints reordered depth-first (BVH nests each subtree), unchanged when already so."""
    skel = data.skeleton
    order: list[int] = []
    todo = list(reversed(skel.roots))
    while todo:
        j = todo.pop()
        order.append(j)
        todo.extend(reversed(skel.children[j]))
    if order == list(range(skel.n_bones)):
        return data
    perm = np.array(order)
    inv = np.empty_like(perm)
    inv[perm] = np.arange(len(perm))
    par = np.asarray(skel.parents)[perm]
    par = np.where(par >= 0, inv[np.maximum(par, 0)], -1)
    sk = Skeleton.from_arrays([skel.names[j] for j in order], par, skel.offsets[perm], skel.extents[perm],
                              axes=skel.axes[perm], rest_rotations=skel.rest_rotations[perm],
                              joint_kinds=[skel.joint_kinds[j] for j in order],
                              euler_orders=[skel.euler_orders[j] for j in order], joint_axis=skel.joint_axis[perm],
                              lower=skel.lower[perm], upper=skel.upper[perm], radii=skel.radii[perm],
                              dof_mask=skel.dof_mask[perm], rolls=skel.rolls[perm])
    m = data.motion
    motion = Motion(sk, m.rotations[:, perm], None if m.translations is None else m.translations[:, perm],
                    m.frame_time, m.name)
    return BVHData(sk, motion, tuple(data.channels[j] for j in order),
                   tuple((int(inv[p]), o) for p, o in data.end_sites), tuple(data.file_names[j] for j in order),
                   data.position_mode, data.source)


def _write(fh: IO[str], data: BVHData, precision: int) -> None:
    data = _depth_first(data)
    skel = data.skeleton
    J = skel.n_bones
    ends_of: dict[int, list[Array]] = {}
    for p, off in data.end_sites:
        ends_of.setdefault(p, []).append(off)
    out: list[str] = ["HIERARCHY"]
    # iterative depth-first walk in index order (children sorted), closing blocks as we go
    stack: list[tuple[int, int]] = []  # (joint, depth)

    def off_line(o: Any, depth: int) -> str:
        return "\t" * depth + "OFFSET " + " ".join(_fmt_num(v) for v in o)

    depth_of = np.asarray(skel.depths)
    for j in range(J):
        d = int(depth_of[j])
        while stack and stack[-1][1] >= d:
            jj, dd = stack.pop()
            for e in ends_of.get(jj, []):
                ind = "\t" * (dd + 1)
                out += [f"{ind}End Site", f"{ind}{{", off_line(e, dd + 2), f"{ind}}}"]
            out.append("\t" * dd + "}")
        ind = "\t" * d
        out.append(f"{ind}{'ROOT' if skel.parents[j] < 0 else 'JOINT'} {data.file_names[j]}")
        out.append(f"{ind}{{")
        out.append(off_line(skel.offsets[j], d + 1))
        ch = data.channels[j]
        out.append(f"{ind}\tCHANNELS {len(ch)}" + "".join(f" {c}" for c in ch))
        stack.append((j, d))
    while stack:
        jj, dd = stack.pop()
        for e in ends_of.get(jj, []):
            ind = "\t" * (dd + 1)
            out += [f"{ind}End Site", f"{ind}{{", off_line(e, dd + 2), f"{ind}}}"]
        out.append("\t" * dd + "}")
    m = data.motion
    out += ["MOTION", f"Frames: {m.n_frames}", f"Frame Time: {_fmt_num(m.frame_time)}"]
    fh.write("\n".join(out) + "\n")
    table = data.channel_values()
    if table.shape[1] == 0:
        fh.write("\n" * m.n_frames)
        return
    table = np.round(table, precision) + 0.0  # + 0.0 turns -0.0 into 0.0
    fmt = " ".join([f"%.{precision}f"] * table.shape[1]) + "\n"
    step = 4096
    for a in range(0, table.shape[0], step):
        fh.write("".join(fmt % tuple(row) for row in table[a:a + step].tolist()))
