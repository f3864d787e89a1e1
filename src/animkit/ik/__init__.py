"""Inverse kinematics: the lecture's loss and analytic gradient, the Jacobian, and batched solvers.

``solve(skeleton, handles, pose=None, method="dls")`` moves bone tips onto targets (``chain_mask`` picks the
bones it may move); ``loss``,
``gradient_in_current_pose`` and ``jacobian`` are the pieces; ``animate`` drives a clip from keyed handle
targets; ``two_bone_ik`` / ``solve_two_bone`` are the analytic two-bone solver (knee hint).  See ``docs/ik.md``.
"""

from .objective import gradient_in_current_pose, ik_loss, jacobian, loss
from .solve import METHODS, IKResult, IKStatus, chain_mask, solve
from .two_bone import TwoBoneResult, TwoBoneSolution, solve_two_bone, two_bone_ik

__all__ = [
    "METHODS",
    "IKResult",
    "IKStatus",
    "TwoBoneResult",
    "TwoBoneSolution",
    "chain_mask",
    "gradient_in_current_pose",
    "ik_loss",
    "jacobian",
    "loss",
    "solve",
    "solve_two_bone",
    "two_bone_ik",
]
