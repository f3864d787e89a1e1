"""The BVH form every reader agrees on: no position channel on a joint with a non-zero OFFSET.

BVH readers split on a joint that has both an OFFSET and position channels: three.js and fairmotion add them
(``translate(OFFSET + channels)``), Blender's importer and most Python readers let the channels replace the
OFFSET (see ``docs/bvh.md``).  :func:`portable_motion` re-expresses a :class:`~animkit.rig.motion.Motion` so
that the question never comes up, without changing any joint's transform in any frame:

* a root gets OFFSET 0 and position channels ``offset + translation`` (its whole placement);
* a non-root joint whose translation is constant over the frames folds it into its OFFSET
  (``offset + translation``) and gets no position channels;
* a non-root joint whose translation moves gets OFFSET 0 and position channels ``offset + translation``.

So with either convention (``position_mode="add"`` or ``"replace"``) the file reads back as the same joints.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..rig.motion import Motion

__all__ = ["portable_motion"]


def portable_motion(motion: Motion) -> Motion:
    """``motion`` with offsets and translations arranged as in the module docstring (world transforms equal).

    Returns ``motion`` itself when it already has that form.  ``translations`` stay None only when the input
    had none and every root sits at the origin.
    """
    skel = motion.skeleton
    offsets = np.asarray(skel.offsets, dtype=float).copy()
    n_frames, n_joints = motion.n_frames, skel.n_bones
    tr = (np.zeros((n_frames, n_joints, 3)) if motion.translations is None
          else np.asarray(motion.translations, dtype=float).copy())
    scale = 1.0 + float(np.abs(offsets).max(initial=0.0)) + float(np.abs(tr).max(initial=0.0))
    roots = np.asarray(skel.parents) < 0
    moving = np.ptp(tr, axis=0).max(axis=-1) > 1e-12 * scale if n_frames else np.zeros(n_joints, dtype=bool)
    # constant translations of non-root joints: into the OFFSET
    fold = ~roots & ~moving
    if n_frames:
        offsets[fold] += tr[0, fold]
        tr[:, fold] = 0.0
    # roots and moving joints: OFFSET 0, the channels carry offset + translation
    carry = roots | moving
    tr[:, carry] += offsets[carry]
    offsets[carry] = 0.0
    same_tr = np.array_equal(tr, motion.translations) if motion.translations is not None else not np.any(tr)
    if same_tr and np.array_equal(offsets, skel.offsets):
        return motion
    offsets.flags.writeable = False
    sk = replace(skel, offsets=offsets)
    return Motion.from_arrays(sk, motion.rotations, tr if np.any(tr != 0) or motion.translations is not None
                              else None, frame_time=motion.frame_time, name=motion.name)
