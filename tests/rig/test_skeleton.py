"""Skeleton construction, lecture axes, queries and the flat DoF view."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.spatial.transform import Rotation

from animkit.errors import InvalidInputError
from animkit.rig import Skeleton, lecture_axes


def test_lecture_axes_parallel_fallback():
    # extent along x: y = e_x, x falls back to e_z, z = x cross y = e_y
    a = lecture_axes([1.0, 0.0, 0.0])
    assert_allclose(a, np.column_stack([[0, 0, 1], [1, 0, 0], [0, 1, 0]]), atol=1e-15)


def test_lecture_axes_generic_and_roll(rng):
    ext = rng.normal(size=(20, 3))
    roll = rng.uniform(-3, 3, 20)
    a = lecture_axes(ext, roll)
    assert_allclose(a @ np.swapaxes(a, -1, -2), np.broadcast_to(np.eye(3), (20, 3, 3)), atol=1e-12)
    assert_allclose(np.linalg.det(a), 1.0, atol=1e-12)
    y = ext / np.linalg.norm(ext, axis=-1, keepdims=True)
    assert_allclose(a[..., 1], y, atol=1e-12)
    # roll = rotating the roll-0 x and z about y (Scotty3D: angle_axis(roll, y))
    a0 = lecture_axes(ext, 0.0)
    rot = Rotation.from_rotvec(y * roll[:, None]).as_matrix()
    assert_allclose(a[..., 0], np.einsum("nij,nj->ni", rot, a0[..., 0]), atol=1e-12)
    assert_allclose(a[..., 2], np.einsum("nij,nj->ni", rot, a0[..., 2]), atol=1e-12)
    # roll-0 x is e_x with its y-component removed
    x0 = np.array([1.0, 0, 0]) - y[:, :1] * y
    assert_allclose(a0[..., 0], x0 / np.linalg.norm(x0, axis=-1, keepdims=True), atol=1e-12)


def test_lecture_axes_zero_extent():
    assert_allclose(lecture_axes([0.0, 0.0, 0.0]), np.eye(3), atol=1e-15)


def test_from_lecture_offsets_and_queries():
    sk = Skeleton.from_lecture(
        [dict(name="a", extent=(1, 0, 0)), dict(name="b", parent="a", extent=(0, 2, 0)),
         dict(name="c", parent="b", extent=(0, 0, 3), joint="hinge", axis="z", limits=(-1.0, 1.0)),
         dict(name="d", parent=None, extent=(0, 1, 0), radius=0.1)],
        base=(0, 0, 1))
    assert sk.n_bones == 4
    assert sk.names == ("a", "b", "c", "d")
    assert_allclose(sk.offsets, [[0, 0, 1], [1, 0, 0], [0, 2, 0], [0, 0, 1]])
    assert_allclose(sk.bone_length, [1, 2, 3, 1])
    assert sk.children == ((1,), (2,), (), ())
    assert sk.roots == (0, 3)
    assert sk.index("c") == 2
    assert sk.chain("c") == (2, 1, 0)
    assert sk.joint_kinds[2] == "hinge"
    assert_allclose(sk.joint_axis[2], [0, 0, 1])
    assert sk.lower[2, 0] == -1.0 and sk.upper[2, 0] == 1.0
    assert np.isinf(sk.upper[0]).all()
    assert sk.radii[3] == 0.1 and sk.radii[0] == 0.5
    assert sk.n_dofs == 3 + 3 + 1 + 3
    with pytest.raises(ValueError):
        sk.offsets[0, 0] = 5.0  # read-only


def test_index_unknown_name_suggests():
    sk = Skeleton.from_arrays(["LeftArm", "LeftForeArm"], [-1, 0])
    with pytest.raises(InvalidInputError, match="LeftArm"):
        sk.index("LeftArn")


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (dict(names=["a", "a"], parents=[-1, 0]), "unique"),
        (dict(names=["a", "b"], parents=[1, -1]), "before its child"),
        (dict(names=["a", "b"], parents=[-1]), "shape"),
        (dict(names=["a"], parents=[-1], joint_kinds=["elbow"]), "joint_kinds"),
        (dict(names=["a"], parents=[-1], euler_orders=["XXY"]), "euler_orders"),
        (dict(names=["a"], parents=[-1], lower=[[1, 0, 0]], upper=[[0, 0, 0]]), "lower"),
        (dict(names=["a"], parents=[-1], offsets=[[np.nan, 0, 0]]), "finite"),
        (dict(names=["a"], parents=[-1], axes=[np.diag([1.0, 1, -1])]), "rotation"),
    ],
)
def test_from_arrays_rejects(kwargs, match):
    with pytest.raises(InvalidInputError, match=match):
        Skeleton.from_arrays(**kwargs)


def test_from_lecture_rejects_unknown_parent():
    with pytest.raises(InvalidInputError, match="parent 'x'"):
        Skeleton.from_lecture([dict(name="a", parent="x", extent=(0, 1, 0))])


def test_default_extents_first_child():
    sk = Skeleton.from_arrays(["r", "a", "b"], [-1, 0, 0], offsets=[[0, 0, 0], [1, 0, 0], [0, 1, 0]])
    assert_allclose(sk.extents, [[1, 0, 0], [0, 0, 0], [0, 0, 0]])


def test_flat_dof_view_round_trip(rng):
    sk = Skeleton.from_arrays(["r", "h", "f", "p"], [-1, 0, 1, 2], joint_kinds=["free", "hinge", "fixed", "piston"])
    assert sk.n_dofs == 5
    assert sk.dof_names() == ["r.x", "r.y", "r.z", "h.x", "p.x"]
    pose = rng.normal(size=(2, 3, 4, 3))
    flat = sk.flatten_pose(pose)
    assert flat.shape == (2, 3, 5)
    back = sk.unflatten_pose(flat)
    assert_allclose(back, np.where(sk.dof_mask, pose, 0.0))
    assert_allclose(sk.unflatten_pose(flat, base=pose), pose)
    # the flat view is the DoF model's active pose entries (its free translations are not pose entries)
    jj, kk = sk.dof_index
    assert np.array_equal(jj, np.nonzero(sk.dof_mask)[0]) and np.array_equal(kk, np.nonzero(sk.dof_mask)[1])
    assert sk.dofs.n_dofs == sk.n_dofs + 3
    q = sk.dofs.q_from_pose(pose[0, 0], np.zeros((4, 3)))
    assert_allclose(np.sort(q[sk.dofs.source < 12]), np.sort(flat[0, 0]))


def test_clamp_pose():
    sk = Skeleton.from_arrays(["a"], [-1], lower=[[-1, -2, -3]], upper=[[1, 2, 3]])
    assert_allclose(sk.clamp_pose([[5.0, -5.0, 0.5]]), [[1, -2, 0.5]])


# ----------------------------------------------------------------------------- options a joint kind cannot use
ARM = [dict(name="upper", extent=(0, 1, 0)), dict(name="fore", parent="upper", extent=(0, 1, 0))]

BAD_OPTIONS = [
    # (joint options of the second bone, the key the error names, words of the message)
    (dict(joint="hinge", axis="z", limits={"z": [0, 0.1]}), "limits/z", "one DoF"),
    (dict(joint="piston", limits={"y": [0, 1]}), "limits/y", "one DoF"),
    (dict(joint="ball", limits=[0, 1]), "limits", "hinge / piston"),
    (dict(joint="ball", axis="x"), "axis", "only for hinge and piston"),
    (dict(joint="fixed", axis="y"), "axis", "only for hinge and piston"),
    (dict(joint="fixed", limits={"x": [0, 1]}), "limits", "fixed joint"),
    (dict(joint="ball", limits={"w": [0, 1]}), "limits/w", "x, y, z"),
]


@pytest.mark.parametrize(("options", "key", "words"), BAD_OPTIONS)
def test_options_a_joint_kind_cannot_use_are_errors_in_code_and_in_json(tmp_path, options, key, words):
    """One validator (rig.check_bone_options) for Skeleton.from_lecture and the JSON reader: the same rig fails
    the same way in both, and the file error points at the field."""
    import json

    from animkit.errors import InputFileError
    from animkit.io.rigjson import load_rig_json
    from animkit.rig.skeleton import BoneOptionError

    with pytest.raises(BoneOptionError, match=words) as ei:
        Skeleton.from_lecture([ARM[0], {**ARM[1], **options}])
    assert ei.value.key == key and isinstance(ei.value, InvalidInputError)
    bones = [{**ARM[0], "extent": list(ARM[0]["extent"])},
             {**ARM[1], "extent": list(ARM[1]["extent"]), **options}]
    f = tmp_path / "rig.json"
    f.write_text(json.dumps({"bones": bones}))
    with pytest.raises(InputFileError, match=words) as fe:
        load_rig_json(f)
    assert fe.value.pointer == f"/bones/1/{key}"


def test_hinge_limit_lands_in_the_slot_ik_reads():
    """The issue's rig, written as the validator asks: a z hinge limited to [0, 0.1] rad stays inside it under IK
    (the slot-z limit used to be ignored and IK answered 0.444 rad)."""
    import animkit.ik as ik

    for lim in ({"x": [0.0, 0.1]}, [0.0, 0.1]):
        sk = Skeleton.from_lecture([ARM[0], {**ARM[1], "joint": "hinge", "axis": "z", "limits": lim}])
        assert_allclose([sk.lower[1, 0], sk.upper[1, 0]], [0.0, 0.1])
        res = ik.solve(sk, {"fore": [-0.8, 1.6, 0.0]})
        assert 0.0 <= res.pose[1, 0] <= 0.1 + 1e-12


def test_unknown_bone_keys_warn_in_code_as_in_json():
    from animkit.errors import AnimkitWarning

    with pytest.warns(AnimkitWarning, match="limit"):
        Skeleton.from_lecture([dict(name="a", extent=(0, 1, 0), limit={"x": [0, 1]})])
