"""animkit: keyframe character animation in numpy.

Subpackages, lowest first (each uses only the ones before it; the layer table of ``docs/design.md``, checked by
``tests/test_architecture.py``): :mod:`animkit.transforms` (quaternions, Euler angles, 4x4), :mod:`animkit.splines`
(keyframe interpolation), :mod:`animkit.rig` (skeletons, forward kinematics, motions), :mod:`animkit.skinning`
(capsule weights, LBS, DQS), :mod:`animkit.ik` (inverse kinematics) and :mod:`animkit.dynamics` (spring bones),
:mod:`animkit.animation` (channels, clips, the channel-path binding), :mod:`animkit.cleanup` (mocap cleanup),
:mod:`animkit.retarget` (motion onto another skeleton) and :mod:`animkit.characters` (the built-in humanoid),
:mod:`animkit.io` (BVH, glTF, JSON rigs behind :func:`load`), :mod:`animkit.render`, then the applications
(:mod:`animkit.editor`, :mod:`animkit.demo`) and :mod:`animkit.cli`.

Conventions: SI-free "file units" for lengths, seconds for time, radians for angles in the API; quaternions are
``(x, y, z, w)``; Euler angles are stored ``(x, y, z)`` and default to ``Rz @ Ry @ Rx``; 4x4 matrices act on column
vectors with translation in ``[..., :3, 3]``; batch dimensions lead, item dimensions trail.
"""

from __future__ import annotations

import os
from typing import TYPE_CHECKING, Any

from ._version import __version__
from .errors import AnimkitError, AnimkitWarning, InputFileError, InvalidInputError, MissingDependencyError

if TYPE_CHECKING:  # the io package is imported on the first load() (nothing heavy at import time)
    from .io.scene import Scene

__all__ = [
    "AnimkitError",
    "AnimkitWarning",
    "InputFileError",
    "InvalidInputError",
    "MissingDependencyError",
    "__version__",
    "load",
]


def load(path: str | os.PathLike[str], **options: Any) -> Scene:
    """Read a JSON rig, a BVH file or a glTF 2.0 file into a :class:`animkit.io.Scene`.

    The scene holds ``skeletons``, ``clips``, ``meshes`` and, for BVH, ``motion`` (a
    :class:`animkit.rig.motion.Motion`).  See :func:`animkit.io.load` for the options.
    """
    from .io import load as _load

    return _load(path, **options)
