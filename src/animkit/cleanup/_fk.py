"""Forward kinematics of motions for cleanup, through the rig's public API only (one place to change)."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from .. import backend as _backend
from ..rig import forward_kinematics
from ..rig.motion import Motion

Array = NDArray[np.float64]


def fk_backend(backend: str | None) -> str:
    """The backend name to pass to :func:`animkit.rig.forward_kinematics` (``None``: what the environment says)."""
    return _backend.requested(backend)


def motion_fk(motion: Motion, backend: str | None = None, rotations: Array | None = None,
              translations: Array | str | None = "motion") -> Any:
    """FK result of ``motion`` (or of other rotations / translations on its skeleton)."""
    rot = motion.rotations if rotations is None else rotations
    tr = motion.translations if isinstance(translations, str) else translations
    return forward_kinematics(motion.skeleton, rot, tr, backend=fk_backend(backend))


def motion_points(motion: Motion, backend: str | None = None) -> tuple[Array, Array]:
    """Joint positions and bone tips (F, J, 3) of every frame, rig-local space."""
    fk = motion_fk(motion, backend)
    return np.asarray(fk.positions), np.asarray(fk.tips)
