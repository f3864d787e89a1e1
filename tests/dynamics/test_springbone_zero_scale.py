"""Spring bones on sources with zero scales (a valid pose) and scaled matrices (issue #11)."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.spatial.transform import Rotation, Slerp


@pytest.mark.parametrize("rest", ["bind", "animated"])
def test_spring_bones_on_a_source_with_zero_scales(rest: str) -> None:
    """A (times, world) source whose first spring joint is scaled to 0 from frame 5 (all bones in a second
    system): finite results (``rest="animated"`` inverted the singular matrix: LinAlgError)."""
    from animkit.characters.humanoid import humanoid_skeleton, humanoid_springs
    from animkit.dynamics import simulate_spring_bones
    from animkit.rig import forward_kinematics

    sk = humanoid_skeleton()
    springs = humanoid_springs(sk)
    t = np.arange(12) / 30
    pose = np.zeros((12, sk.n_bones, 3))
    pose[:, 1, 1] = np.linspace(0, 1.0, 12)
    world = np.asarray(forward_kinematics(sk, pose).local_from_bone)
    hidden = np.stack([world.copy(), world.copy()])
    hidden[0, 5:, springs.joint_bone[0], :3, :3] = 0.0
    hidden[1, 5:, :, :3, :3] = 0.0
    for backend in ("numpy", "numba"):
        res = simulate_spring_bones(springs, (t, hidden), rest=rest, backend=backend)
        assert np.isfinite(res.tails).all()


def test_spring_source_between_frames_reads_rotations_of_scaled_matrices() -> None:
    """Between a source's frames the bones are interpolated rigidly: the rotation of ``s R`` is R (polar; it
    was quat_from_matrix(s R), 25 degrees off at s = 2) and of a zero-scaled bone the identity."""
    from animkit.dynamics.springbone import _FrameSource

    r = Rotation.from_euler("xyz", [[0.2, -0.4, 0.9], [0.3, -0.3, 1.0]])
    world = np.zeros((2, 2, 4, 4))
    world[:, 0, :3, :3] = 2.0 * r.as_matrix()
    world[:, 1, :3, :3] = 0.0
    world[..., 3, 3] = 1.0
    src = _FrameSource(np.array([0.0, 1.0]), world, "linear")
    mid = src(np.array([0.5]), np.array([0, 1]))[0]
    want = Slerp([0.0, 1.0], r)([0.5]).as_matrix()[0]
    assert_allclose(mid[0, :3, :3], want, atol=1e-3)  # linear quaternion blend, normalized: close to slerp
    assert_allclose(mid[1, :3, :3], np.eye(3), atol=1e-12)

