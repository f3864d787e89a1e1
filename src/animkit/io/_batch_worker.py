"""Imported by the fork server of ``animkit batch``'s local cluster, never by users: it gets the bake's compiled
kernels ready once (loaded from numba's disk cache, or compiled on a first run), so that every worker forked from
the server starts with them ready (:mod:`animkit.backend` counts them ready for the process) instead of each
loading them during its first task (about a second per worker on a busy 2-core machine).

The kernels are serial (no numba threading layer is started), so forking after them is safe.  A failure here only
loses the head start.
"""

from __future__ import annotations

import numpy as np

from .. import backend

_TINY_BVH = (b"HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\nCHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation "
             b"Xrotation\nJOINT b\n{\nOFFSET 0 1 0\nCHANNELS 3 Zrotation Yrotation Xrotation\nEnd Site\n{\n"
             b"OFFSET 0 1 0\n}\n}\n}\nMOTION\nFrames: 2\nFrame Time: 0.01\n" + b"0 1 0 10 20 30 1 2 3\n" * 2)


def warm() -> bool:
    """Load the frame parser and forward kinematics kernels through their public entry points; True if done."""
    if not backend.numba_available():
        return False
    try:
        from ..rig import forward_kinematics
        from .bvh import _as_stream, read_bvh

        d = read_bvh(_as_stream(_TINY_BVH), backend="numba")
        m = d.motion
        forward_kinematics(m.skeleton, np.ascontiguousarray(m.rotations), m.translations, backend="numba")
    except Exception:  # an optimisation only
        return False
    return True


warm()
