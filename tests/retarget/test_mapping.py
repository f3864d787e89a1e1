"""Automatic bone mapping: the naming conventions (CMU/BVH in both releases, Mixamo, Blender/Rigify, Unreal,
Unity, 3ds Max Biped, the built-in humanoid), the structural fallback (names that say nothing, sides from the rest
pose), spine and neck chains of different lengths, and user maps on top."""

from __future__ import annotations

import pytest

from _helpers import DATA
from animkit.characters import BONE_NAMES, humanoid_bones, humanoid_skeleton
from animkit.characters.humanoid import PONYTAIL
from animkit.io.bvh import read_bvh
from animkit.retarget import bone_roles, map_bones, name_parts
from animkit.rig import Skeleton


@pytest.fixture(scope="module")
def cmu():
    return read_bvh(DATA / "bvh" / "cmu_02_01.bvh").skeleton


@pytest.fixture(scope="module")
def hum():
    return humanoid_skeleton()


def renamed(sk: Skeleton, names: dict[str, str]) -> Skeleton:
    return Skeleton.from_arrays([names.get(n, n) for n in sk.names], sk.parents, sk.offsets, sk.extents,
                                axes=sk.axes, rest_rotations=sk.rest_rotations, joint_kinds=sk.joint_kinds,
                                euler_orders=sk.euler_orders, joint_axis=sk.joint_axis, lower=sk.lower,
                                upper=sk.upper, dof_mask=sk.dof_mask)


@pytest.mark.parametrize("name, side, word, index", [
    ("mixamorig:LeftUpLeg", "l", "upleg", ""), ("LHipJoint", "l", "hipjoint", ""),
    ("DEF-upper_arm.L.001", "l", "upperarm", "001"), ("leg_joint_R_2", "r", "legjoint", "2"),
    ("Spine1", "", "spine", "1"), ("forearm_l", "l", "forearm", ""), ("thigh.L", "l", "thigh", ""),
    ("Thigh_R", "r", "thigh", ""), ("lhand", "l", "hand", ""), ("RFingers", "r", "fingers", ""),
    ("Bip01 L Thigh", "l", "thigh", ""), ("Armature|mixamorig:RightHand", "r", "hand", ""),
    ("Skeleton_arm_joint_L__4_", "l", "armjoint", "4"), ("calf_l", "l", "calf", ""), ("Head", "", "head", ""),
    ("LeftUpperArm", "l", "upperarm", ""), ("hand-R", "r", "hand", ""), ("foot L", "l", "foot", ""),
])
def test_name_parts(name, side, word, index):
    p = name_parts(name)
    assert (p.side, p.word, p.index) == (side, word, index)


CONVENTIONS = {
    "mixamo": {"hips": "mixamorig:Hips", "spine": "mixamorig:Spine", "chest": "mixamorig:Spine1",
               "neck": "mixamorig:Neck", "head": "mixamorig:Head", "pelvis_l": "mixamorig:LeftHipJoint",
               "pelvis_r": "mixamorig:RightHipJoint", **{f"{a}_{s}": f"mixamorig:{S}{b}" for s, S in
                                                         (("l", "Left"), ("r", "Right")) for a, b in
                                                         (("shoulder", "Shoulder"), ("upper_arm", "Arm"),
                                                          ("forearm", "ForeArm"), ("hand", "Hand"),
                                                          ("thigh", "UpLeg"), ("shin", "Leg"), ("foot", "Foot"))}},
    "rigify": {"hips": "DEF-spine", "spine": "DEF-spine.001", "chest": "DEF-spine.002", "neck": "DEF-spine.004",
               "head": "DEF-spine.006", **{f"{a}_{s}": f"DEF-{b}.{s.upper()}" for s in ("l", "r") for a, b in
                                            (("shoulder", "shoulder"), ("upper_arm", "upper_arm"),
                                             ("forearm", "forearm"), ("hand", "hand"), ("pelvis", "pelvis"),
                                             ("thigh", "thigh"), ("shin", "shin"), ("foot", "foot"))}},
    "unreal": {"hips": "pelvis", "spine": "spine_01", "chest": "spine_02", "neck": "neck_01", "head": "head",
               **{f"{a}_{s}": f"{b}_{s}" for s in ("l", "r") for a, b in
                  (("shoulder", "clavicle"), ("upper_arm", "upperarm"), ("forearm", "lowerarm"), ("hand", "hand"),
                   ("pelvis", "hip"), ("thigh", "thigh"), ("shin", "calf"), ("foot", "foot"))}},
    "unity": {"hips": "Hips", "spine": "Spine", "chest": "Chest", "neck": "Neck", "head": "Head",
              **{f"{a}_{s}": f"{S}{b}" for s, S in (("l", "Left"), ("r", "Right")) for a, b in
                 (("shoulder", "Shoulder"), ("upper_arm", "UpperArm"), ("forearm", "LowerArm"), ("hand", "Hand"),
                  ("pelvis", "Hip"), ("thigh", "UpperLeg"), ("shin", "LowerLeg"), ("foot", "Foot"))}},
    "biped": {"hips": "Bip01 Pelvis", "spine": "Bip01 Spine", "chest": "Bip01 Spine1", "neck": "Bip01 Neck",
              "head": "Bip01 Head", **{f"{a}_{s}": f"Bip01 {s.upper()} {b}" for s in ("l", "r") for a, b in
                                       (("shoulder", "Clavicle"), ("upper_arm", "UpperArm"),
                                        ("forearm", "Forearm"), ("hand", "Hand"), ("pelvis", "HipJoint"),
                                        ("thigh", "Thigh"), ("shin", "Calf"), ("foot", "Foot"))}},
    "no names": {n: f"j{k:02d}" for k, n in enumerate(b for b in BONE_NAMES if b not in ("hair", *PONYTAIL))},  # structure only, sides from the rest pose
}


@pytest.fixture(scope="module")
def body():
    """The humanoid without its hair connector and ponytail: the 21 bones every body convention names."""
    return Skeleton.from_lecture([b for b in humanoid_bones() if b["name"] not in ("hair", *PONYTAIL)])


@pytest.mark.parametrize("convention", sorted(CONVENTIONS))
def test_conventions_map_back_to_the_humanoid(body, convention):
    names = CONVENTIONS[convention]
    assert set(names) == set(body.names) == set(BONE_NAMES) - {"hair", *PONYTAIL}
    hum = body
    other = renamed(hum, names)
    mp = map_bones(hum, other)
    assert mp.as_dict() == {v: k for k, v in names.items()}
    assert mp.unmapped_target == () and mp.unmapped_source == ()


def test_cmu_onto_the_humanoid(cmu, hum):
    mp = map_bones(cmu, hum).as_dict()
    assert mp == {"hips": "Hips", "spine": "Spine", "chest": "Spine1", "neck": "Neck", "head": "Head",
                  "shoulder_l": "LeftShoulder", "upper_arm_l": "LeftArm", "forearm_l": "LeftForeArm",
                  "hand_l": "LeftHand", "shoulder_r": "RightShoulder", "upper_arm_r": "RightArm",
                  "forearm_r": "RightForeArm", "hand_r": "RightHand", "pelvis_l": "LHipJoint", "thigh_l": "LeftUpLeg",
                  "shin_l": "LeftLeg", "foot_l": "LeftFoot", "pelvis_r": "RHipJoint", "thigh_r": "RightUpLeg",
                  "shin_r": "RightLeg", "foot_r": "RightFoot"}


def test_cmu_releases_shoulder_means_two_bones(cmu):
    """MotionBuilder release: LeftShoulder is the collarbone; 3ds Max release: LeftCollar, and LeftShoulder is the
    upper arm.  The structure decides."""
    mx = read_bvh(DATA / "bvh" / "cmu_131_01_max.bvh").skeleton
    mp = map_bones(cmu, mx).as_dict()
    assert mp["LeftCollar"] == "LeftShoulder" and mp["LeftShoulder"] == "LeftArm"
    assert mp["LeftElbow"] == "LeftForeArm" and mp["LeftWrist"] == "LeftHand"
    assert mp["LeftHip"] == "LeftUpLeg" and mp["LeftKnee"] == "LeftLeg" and mp["LeftAnkle"] == "LeftFoot"
    assert mp["lowerback"] == "LowerBack" and mp["Chest"] == "Spine" and mp["Chest2"] == "Spine1"
    roles = dict(zip(mx.names, bone_roles(mx).roles))
    assert roles["LeftShoulder"] == "upper_arm.l" and roles["LeftCollar"] == "clavicle.l"


def test_structural_fallback_on_cesium_man(cmu):
    from animkit.io.retargeting import load_retarget_target

    ces = load_retarget_target(DATA / "gltf" / "CesiumMan" / "glTF-Binary" / "CesiumMan.glb").skeleton
    mp = map_bones(cmu, ces)
    d = mp.as_dict()
    assert d["Skeleton_torso_joint_1"] == "Hips" and d["torso_joint_3"] == "Spine1"
    assert d["leg_joint_L_1"] == "LeftUpLeg" and d["leg_joint_R_2"] == "RightLeg" and d["leg_joint_L_3"] == "LeftFoot"
    assert d["leg_joint_L_5"] == "LeftToeBase"
    # CesiumMan's arm joints count down the arm (L__4_, L__3_, L__2_): the structure, not the index, decides
    assert d["Skeleton_arm_joint_L__4_"] == "LeftArm" and d["Skeleton_arm_joint_L__2_"] == "LeftHand"
    assert d["Skeleton_arm_joint_R"] == "RightArm"
    assert {p.how for p in mp.pairs if p.target.startswith("leg_")} == {"role thigh.l", "role thigh.r",
                                                                        "role shin.l", "role shin.r",
                                                                        "role foot.l", "role foot.r",
                                                                        "role toe.l", "role toe.r"}
    assert all(p.confidence <= 0.9 for p in mp.pairs if p.how.startswith("role"))


def test_user_map_overrides_and_unmaps(cmu, hum):
    mp = map_bones(cmu, hum, {"chest": None, "spine": "LowerBack"})
    d = mp.as_dict()
    assert "chest" not in d and d["spine"] == "LowerBack" and "chest" in mp.unmapped_target
    assert next(p for p in mp.pairs if p.target == "spine").how == "map"
    only = map_bones(cmu, hum, {"hips": "Hips", "thigh_l": "LeftUpLeg"}, auto=False)
    assert only.as_dict() == {"hips": "Hips", "thigh_l": "LeftUpLeg"}
    assert "shin_l" in only.unmapped_target and "LeftLeg" in only.unmapped_source
    text = mp.table()
    # chest, and the hair connector and ponytail that no mocap skeleton has (spring bones drive those)
    assert "spine" in text and "confidence" in text and \
        "unmapped target bones (6, keep their rest pose): chest, hair, ponytail_1, ponytail_2, ponytail_3, " \
        "ponytail_4" in text
