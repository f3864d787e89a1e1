"""Space conversions under a singular (zero-scaled) object transform (issue #11)."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from _helpers import DATA

SIMPLE_SKIN = DATA / "gltf" / "SimpleSkin" / "glTF-Embedded" / "SimpleSkin.gltf"


def test_world_to_local_under_a_singular_object_transform() -> None:
    """Into world space works (everything collapses onto the object's origin); out of it is refused."""
    import animkit
    from animkit.errors import InvalidInputError
    from animkit.rig import forward_kinematics
    from animkit.rig.spaces import convert_points

    sk = animkit.load(SIMPLE_SKIN).skeleton
    fk = forward_kinematics(sk, sk.zero_pose())
    w = np.diag([0.0, 0.0, 0.0, 1.0])
    w[:3, 3] = [1, 2, 3]
    assert_allclose(convert_points(np.ones(3), fk, "bone", "world", 1, world_from_local=w), [1, 2, 3])
    with pytest.raises(InvalidInputError, match="singular"):
        convert_points(np.ones(3), fk, "world", "bone", 1, world_from_local=w)

