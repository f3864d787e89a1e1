"""Body height and feet found by name (CMU, Mixamo, the humanoid), the --feet-joints override and its errors."""

from __future__ import annotations

import pytest
from _synth import leg_skeleton

from animkit.characters import humanoid_skeleton
from animkit.cleanup import body_height, find_feet
from animkit.errors import InvalidInputError
from animkit.rig import Skeleton


def names(sk, feet):
    return [(f.name, sk.names[f.hip], sk.names[f.knee], sk.names[f.ankle], None if f.toe is None else sk.names[f.toe])
            for f in feet]


def test_cmu_releases(walk, walk131):
    sk = walk.skeleton
    assert names(sk, find_feet(sk)) == [("left", "LeftUpLeg", "LeftLeg", "LeftFoot", "LeftToeBase"),
                                        ("right", "RightUpLeg", "RightLeg", "RightFoot", "RightToeBase")]
    sk = walk131.skeleton
    assert names(sk, find_feet(sk)) == [("left", "LeftHip", "LeftKnee", "LeftAnkle", "LeftToe"),
                                        ("right", "RightHip", "RightKnee", "RightAnkle", "RightToe")]


def test_humanoid_and_its_height():
    sk = humanoid_skeleton()
    assert names(sk, find_feet(sk)) == [("left", "thigh_l", "shin_l", "foot_l", None),
                                        ("right", "thigh_r", "shin_r", "foot_r", None)]
    assert body_height(sk) == pytest.approx(1.71, abs=1e-9)  # bottom of the feet to the top of the head


def test_mixamo_names():
    base = leg_skeleton()
    mix = Skeleton.from_arrays(["mixamorig:" + n for n in base.names], base.parents, base.offsets, base.extents)
    assert names(mix, find_feet(mix))[0] == ("left", "mixamorig:LeftUpLeg", "mixamorig:LeftLeg",
                                             "mixamorig:LeftFoot", "mixamorig:LeftToeBase")
    assert body_height(mix) == pytest.approx((0.95 + 0.3 + 0.4 + 0.05) - (0.95 - 0.43 - 0.42 - 0.06))  # toe to head


@pytest.mark.parametrize("left, right", [("L_Ankle", "R_Ankle"), ("Foot.L", "Foot.R"), ("foot_l", "foot_r"),
                                         ("LeftFoot", "RightFoot")])
def test_side_and_foot_name_patterns(left, right):
    base = leg_skeleton()
    names = [n.replace("LeftFoot", left).replace("RightFoot", right) for n in base.names]
    sk = Skeleton.from_arrays(names, base.parents, base.offsets, base.extents)
    feet = find_feet(sk)
    assert [(f.name, sk.names[f.ankle]) for f in feet] == [("left", left), ("right", right)]


def test_feet_joints_override(walk):
    sk = walk.skeleton
    feet = find_feet(sk, "RightFoot, LeftFoot:LeftToeBase")
    assert [f.name for f in feet] == ["right", "left"]
    with pytest.raises(InvalidInputError, match="--feet-joints: no joint named 'Lfoot'"):
        find_feet(sk, ["Lfoot"])


def test_no_identifiable_feet_names_the_option():
    sk = Skeleton.from_arrays(["root", "a", "b", "c"], [-1, 0, 1, 2], [[0, 1, 0], [0, -0.5, 0], [0, -0.5, 0],
                                                                        [0, -0.1, 0.1]])
    with pytest.raises(InvalidInputError, match="--feet-joints"):
        find_feet(sk)
    feet = find_feet(sk, "c")
    assert (feet[0].hip, feet[0].knee, feet[0].ankle) == (1, 2, 3)
