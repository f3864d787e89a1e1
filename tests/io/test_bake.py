"""The bake schema (animkit.bake/2): every option against an independent computation (scipy forward kinematics from
the raw channel table, matrix columns for 6D, scipy quaternions and rotation vectors, exact unit factors, hand
finite differences, the facing rule from the hips), the table outputs, glTF, and bad options."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal
from scipy.spatial.transform import Rotation, Slerp

from _helpers import DATA, scipy_bvh_world
from animkit.errors import InvalidInputError
from animkit.io.bake import SCHEMA, BakeOptions, bake, bake_file, load_bake
from animkit.io.bvh import read_bvh, write_bvh
from animkit.rig import Skeleton
from animkit.rig.motion import Motion
from animkit.rig.units import rest_height

CLIP = DATA / "bvh" / "cmu_02_01.bvh"
MAX = DATA / "bvh" / "cmu_131_01_max.bvh"  # two Euler orders (arms ZXY)


def scipy_world(path, frames=None):
    """World rotations (F, J) scipy Rotation list, positions (F, J, 3), End Sites (F, E, 3), straight from the
    file's channel table (Rotation.from_euler in CHANNELS order, degrees)."""
    d = read_bvh(path)
    R, T, ends = scipy_bvh_world(d, frames)
    return d, R, T, ends


@pytest.fixture(scope="module")
def ref():
    return scipy_world(MAX)


def test_default_schema_keys_dtypes_and_positions(ref) -> None:
    d, _, T, _ = ref
    z = bake(MAX)
    assert set(z) == {"schema", "source", "joint_names", "joint_parents", "fps", "times", "units", "scale", "up",
                      "positions", "options"}
    assert str(z["schema"]) == SCHEMA and str(z["units"]) == "file" and str(z["up"]) == "y"
    assert z["positions"].dtype == np.float32 and z["positions"].shape == (994, 31, 3)
    assert z["times"].dtype == np.float64 and float(z["fps"]) == pytest.approx(1 / 0.0083333)
    assert_allclose(z["times"], np.arange(994) * 0.0083333)
    assert z["joint_names"].tolist() == list(d.skeleton.names)
    assert z["joint_parents"].tolist() == d.skeleton.parents.tolist()
    assert_allclose(z["positions"], T, atol=2e-5 * np.abs(T).max())  # float32
    z64 = bake(MAX, dtype="float64")
    assert_allclose(z64["positions"], T, atol=1e-9)


def test_rotations_world_and_local_in_every_representation(ref) -> None:
    d, R, _, _ = ref
    frames = np.arange(0, 994, 97)
    opts = BakeOptions(positions=False, dtype="float64", frames=tuple(frames.tolist()))
    world = np.stack([R[j][frames].as_matrix() for j in range(31)], 1)  # (F, J, 3, 3)
    par = d.skeleton.parents
    local = np.stack([world[:, j] if par[j] < 0 else np.swapaxes(world[:, par[j]], -1, -2) @ world[:, j]
                      for j in range(31)], 1)
    for space, mats in (("world", world), ("local", local)):
        m = bake(MAX, opts, rotations="matrix", rotation_space=space)["rotations"]
        assert_allclose(m, mats, atol=1e-12)
        six = bake(MAX, opts, rotations="6d", rotation_space=space)["rotations"]
        # Zhou et al. 2019: the first two columns of the rotation matrix, first column first
        assert_allclose(six, np.concatenate([mats[..., :, 0], mats[..., :, 1]], -1), atol=1e-12)
        q = bake(MAX, opts, rotations="quat", rotation_space=space)["rotations"]
        qs = Rotation.from_matrix(mats.reshape(-1, 3, 3)).as_quat().reshape(q.shape)  # x y z w, like ours
        assert_allclose(np.abs(np.sum(q * qs, -1)), 1.0, atol=1e-12)  # same rotation (q ~ -q)
        aa = bake(MAX, opts, rotations="axis-angle", rotation_space=space)["rotations"]
        want = Rotation.from_matrix(mats.reshape(-1, 3, 3)).as_rotvec().reshape(aa.shape)
        assert_allclose(aa, want, atol=1e-9)
    z = bake(MAX, rotations="6d")
    assert z["rotations"].shape == (994, 31, 6) and z["rotations"].dtype == np.float32
    assert str(z["rotation_format"]) == "6d" and str(z["rotation_space"]) == "local"


def test_quaternions_are_continuous_over_time() -> None:
    q = bake(CLIP, rotations="quat", dtype="float64")["rotations"]
    assert np.all(np.sum(q[1:] * q[:-1], -1) >= 0)
    assert np.all(q[0, :, 3] >= 0)
    assert_allclose(np.linalg.norm(q, axis=-1), 1.0, atol=1e-12)


def test_end_sites_root_translation_and_root_relative(ref) -> None:
    d, _, T, ends = ref
    z = bake(MAX, end_sites=True, root_translation=True, dtype="float64")
    assert z["end_names"].tolist() == list(d.end_names)
    assert z["end_parents"].tolist() == d.end_parents.tolist()
    assert_allclose(z["end_positions"], ends, atol=1e-9)
    assert_allclose(z["root_translation"], T[:, 0], atol=1e-9)
    r = bake(MAX, end_sites=True, root_translation=True, root_relative=True, dtype="float64")
    assert_allclose(r["positions"][:, 0], 0.0, atol=1e-12)
    assert_allclose(r["positions"] + r["root_translation"][:, None], T, atol=1e-9)
    assert_allclose(r["end_positions"] + r["root_translation"][:, None], ends, atol=1e-9)


def test_velocities_are_finite_differences_of_positions() -> None:
    z = bake(CLIP, velocities=True, dtype="float64")
    p, t, v = z["positions"], z["times"], z["velocities"]
    central = (p[2:] - p[:-2]) / (t[2:] - t[:-2])[:, None, None]
    assert_allclose(v[1:-1], central, rtol=1e-9, atol=1e-9)
    assert_allclose(v[0], (p[1] - p[0]) / (t[1] - t[0]), atol=1e-9)
    assert_allclose(v[-1], (p[-1] - p[-2]) / (t[-1] - t[-2]), atol=1e-9)


def inch_file(tmp_path):
    """The CMU walk on a rig without CMU names, 68 inches tall: a file in inches."""
    d = read_bvh(CLIP)
    sk = d.skeleton
    plain = Skeleton.from_arrays([f"j{k}" for k in range(sk.n_bones)], sk.parents, sk.offsets, sk.extents,
                                 joint_kinds=sk.joint_kinds, euler_orders=sk.euler_orders, dof_mask=sk.dof_mask)
    f = 68.0 / rest_height(plain)
    plain = Skeleton.from_arrays(plain.names, plain.parents, plain.offsets * f, plain.extents * f,
                                 joint_kinds=sk.joint_kinds, euler_orders=sk.euler_orders, dof_mask=sk.dof_mask)
    m = Motion.from_arrays(plain, d.motion.rotations[:40], d.motion.translations[:40] * f, d.motion.frame_time)
    p = tmp_path / "inches.bvh"
    write_bvh(p, m)
    return p


def test_to_meters_from_inches_exactly_and_from_cmu_units(tmp_path) -> None:
    p = inch_file(tmp_path)
    raw = bake(p, dtype="float64")
    m = bake(p, dtype="float64", to_meters=True, end_sites=True)
    assert float(m["scale"]) == 0.0254 and str(m["units"]) == "m (from inch)"
    assert_allclose(m["positions"], raw["positions"] * 0.0254, rtol=1e-13, atol=1e-15)
    cmu = bake(CLIP, dtype="float64", to_meters=True)
    assert float(cmu["scale"]) == (1.0 / 0.45) * 2.54 / 100 and str(cmu["units"]) == "m (from cmu)"
    assert_allclose(cmu["positions"], bake(CLIP, dtype="float64")["positions"] * (1.0 / 0.45) * 2.54 / 100,
                    rtol=1e-12, atol=1e-14)
    s = bake(CLIP, dtype="float64", scale=2.5)
    assert_allclose(s["positions"], bake(CLIP, dtype="float64")["positions"] * 2.5, rtol=1e-12, atol=1e-12)


def test_up_z_maps_y_up_coordinates(ref) -> None:
    _, _, T, _ = ref
    z = bake(MAX, up="z", dtype="float64")
    assert str(z["up"]) == "z"
    want = np.stack([T[..., 0], -T[..., 2], T[..., 1]], -1)  # (x, y, z) -> (x, -z, y)
    assert_allclose(z["positions"], want, atol=1e-9)


@pytest.mark.parametrize("up", ["y", "z"])
def test_face_turns_the_first_frame_heading_along_plus_z_or_x(up) -> None:
    """The heading of frame 0 from the hips, (left hip - right hip) x up, computed from the baked positions."""
    base = bake(CLIP, dtype="float64", up=up)
    names = base["joint_names"].tolist()
    lh, rh = names.index("LeftUpLeg"), names.index("RightUpLeg")
    ax = {"y": 1, "z": 2}[up]
    upv = np.eye(3)[ax]
    for face in (("+z", "-z", "+x") if up == "y" else ("+x", "-y")):
        z = bake(CLIP, dtype="float64", up=up, face=face)
        p = z["positions"]
        f = np.cross(p[0, lh] - p[0, rh], upv)
        f -= f[ax] * upv
        want = np.zeros(3)
        want["xyz".index(face[1])] = 1.0 if face[0] == "+" else -1.0
        assert_allclose(f / np.linalg.norm(f), want, atol=1e-9)
        # a rotation about the vertical through the first root: that root stays, distances stay, heights stay
        assert_allclose(p[0, 0], base["positions"][0, 0], atol=1e-9)
        assert_allclose(p[..., ax], base["positions"][..., ax], atol=1e-9)
        d0 = np.linalg.norm(base["positions"][::40, :, None] - base["positions"][::40, None], axis=-1)
        assert_allclose(np.linalg.norm(p[::40, :, None] - p[::40, None], axis=-1), d0, atol=1e-9)


def test_fps_resamples_rotations_by_slerp(tmp_path) -> None:
    d = read_bvh(CLIP)
    m = d.motion.take(np.arange(60))
    src = tmp_path / "100fps.bvh"
    write_bvh(src, d.with_motion(Motion.from_arrays(m.skeleton, m.rotations, m.translations, 0.01)))
    z = bake(src, rotations="quat", rotation_space="local", dtype="float64", fps=200)
    full = bake(src, rotations="quat", rotation_space="local", dtype="float64")
    assert float(z["fps"]) == 200 and len(z["times"]) == 2 * 59 + 1
    assert_allclose(z["times"], np.arange(119) / 200)
    q = full["rotations"]
    for j in (0, 5, 17):
        s = Slerp(full["times"], Rotation.from_quat(q[:, j]))(z["times"]).as_quat()
        assert_allclose(np.abs(np.sum(z["rotations"][:, j] * s, -1)), 1.0, atol=1e-9)
    assert_allclose(z["positions"][::2], full["positions"], atol=1e-9)  # frames on the grid are the file's


def test_frame_selection_keeps_source_times() -> None:
    z = bake(CLIP, start=10, end=30, step=5)
    assert_allclose(z["times"], np.array([10, 15, 20, 25, 30]) * 0.0083333)
    assert float(z["fps"]) == pytest.approx(1 / 0.0083333 / 5)
    assert_array_equal(z["positions"], bake(CLIP)["positions"][10:31:5])


def gait(fps: float = 60.0, n_steps: int = 6, step_frames: int = 30, speed: float = 1.2):
    """A synthetic walk with known contacts: hips moving forward at ``speed`` m/s, each foot (ankle and toe)
    planted on the floor for ``step_frames`` frames, then swung forward a stride in the next ``step_frames``
    (an arc 10 cm high), the feet alternating (left planted on even steps).  Every rotation is zero; the feet are
    placed by translation rows (world = hips + leg offsets + row).  Returns the motion and the expected
    contacts (F, 2) (left, right)."""
    names = ["Hips", "Spine", "Head", "LeftUpLeg", "LeftLeg", "LeftFoot", "LeftToeBase",
             "RightUpLeg", "RightLeg", "RightFoot", "RightToeBase"]
    parents = [-1, 0, 1, 0, 3, 4, 5, 0, 7, 8, 9]
    offsets = [(0, 0.95, 0), (0, 0.25, 0), (0, 0.5, 0), (0.1, -0.05, 0), (0, -0.42, 0), (0, -0.4, 0), (0, -0.08, 0.12),
               (-0.1, -0.05, 0), (0, -0.42, 0), (0, -0.4, 0), (0, -0.08, 0.12)]
    sk = Skeleton.from_arrays(names, parents, np.array(offsets, dtype=float))
    F = n_steps * step_frames
    f = np.arange(F)
    dt = 1.0 / fps
    hips = np.stack([np.zeros(F), np.full(F, 0.95), speed * f * dt], -1)
    stride = 2 * speed * step_frames * dt
    trans = np.zeros((F, len(names), 3))
    trans[:, 0] = hips - sk.offsets[0]
    expected = np.zeros((F, 2), dtype=bool)
    for side, (ankle, lateral) in enumerate(((5, 0.1), (9, -0.1))):
        ankle_w = np.zeros((F, 3))
        ankle_w[:, 0] = lateral
        for k in range(n_steps):
            fr = slice(k * step_frames, (k + 1) * step_frames)
            planted = (k + side) % 2 == 0
            z_stance = stride * ((k + side) // 2) - (stride / 2 if side else 0.0)  # this plant (swing: the last one)
            if planted:
                expected[fr, side] = True
                ankle_w[fr, 1] = 0.08
                ankle_w[fr, 2] = z_stance
            else:  # from the previous plant (frame start - 1) to the next (frame end), evenly
                u = (f[fr] - (k * step_frames - 1)) / (step_frames + 1)
                ankle_w[fr, 2] = z_stance + stride * u
                ankle_w[fr, 1] = 0.08 + 0.1 * np.sin(np.pi * u)
        # world ankle = hips + (lateral, -0.87, 0) + row (zero rotations)
        trans[:, ankle] = ankle_w - hips - np.array([lateral, -0.87, 0.0])
    return Motion.from_arrays(sk, np.zeros((F, len(names), 3)), trans, dt, "gait"), expected


def test_foot_contacts_of_a_synthetic_gait_are_its_planted_frames(tmp_path) -> None:
    from animkit.io.bake import bake_motion
    from animkit.rig import forward_kinematics

    m, expected = gait()
    # the construction: planted ankles stay still 8 cm up; swinging ones move 2.3 m/s forward
    pos = forward_kinematics(m.skeleton, m.rotations, m.translations).positions
    left = pos[:, 5]
    assert_allclose(left[expected[:, 0], 1], 0.08, atol=1e-12)
    assert_allclose(np.linalg.norm(np.diff(left[:30], axis=0), axis=-1), 0.0, atol=1e-12)
    assert (left[31, 2] - left[30, 2]) * 60 == pytest.approx(1.2 * 60 / 31)  # a 1.2 m stride in 31 intervals
    z = bake_motion(m, foot_contacts=True, dtype="float64")
    assert z["foot_names"].tolist() == ["left", "right"]
    assert z["foot_joints"].tolist() == [["LeftUpLeg", "LeftLeg", "LeftFoot", "LeftToeBase"],
                                         ["RightUpLeg", "RightLeg", "RightFoot", "RightToeBase"]]
    for key in ("foot_contacts", "heel_contacts", "toe_contacts"):
        assert z[key].dtype == bool and z[key].shape == (180, 2)
        assert_array_equal(z[key], expected)  # heel and toe are down together: all three are the plants
    # the same through a BVH file, with the output scaled, Z-up, turned and root-relative
    write_bvh(tmp_path / "gait.bvh", m)
    zf = bake(tmp_path / "gait.bvh", foot_contacts=True, scale=100.0, up="z", face="-x", root_relative=True)
    assert_array_equal(zf["foot_contacts"], expected)
    # every other frame (30 fps rows): the plants of those frames
    zs = bake(tmp_path / "gait.bvh", foot_contacts=True, step=2)
    assert_array_equal(zs["foot_contacts"], expected[::2])


def test_foot_contacts_of_the_walk_are_the_cleanup_detectors() -> None:
    from animkit.cleanup import foot_contacts

    fc = foot_contacts(read_bvh(CLIP).motion)
    assert fc.spans("left") == [(3, 88), (136, 212), (269, 343)]  # CMU 02_01, 120 fps: three left plants
    for kw in ({}, {"to_meters": True, "up": "z", "face": "+x", "root_relative": True}, {"scale": 0.5}):
        z = bake(CLIP, foot_contacts=True, **kw)
        assert z["foot_names"].tolist() == ["left", "right"]
        assert_array_equal(z["foot_contacts"], fc.contact)
        assert_array_equal(z["heel_contacts"], fc.heel)
        assert_array_equal(z["toe_contacts"], fc.toe)
    assert z["foot_joints"][:, 2].tolist() == ["LeftFoot", "RightFoot"]
    z = bake(CLIP, foot_contacts=True, feet_joints="LeftFoot:LeftToeBase")
    assert z["foot_names"].tolist() == ["left"]
    assert_array_equal(z["foot_contacts"][:, 0], fc.contact[:, 0])
    with pytest.raises(InvalidInputError, match="evenly spaced"):
        bake(CLIP, foot_contacts=True, frames=(0, 1, 5))
    with pytest.raises(InvalidInputError, match="ask for foot_contacts"):
        bake(CLIP, feet_joints="LeftFoot")
    with pytest.raises(InvalidInputError, match="no joint named 'Lfoot'"):
        bake(CLIP, foot_contacts=True, feet_joints="Lfoot")


def test_csv_and_parquet_tables_hold_the_positions(tmp_path) -> None:
    z = bake_file(CLIP, tmp_path / "w.npz")
    bake_file(CLIP, tmp_path / "w.csv")
    rows = np.loadtxt(tmp_path / "w.csv", delimiter=",", skiprows=1)
    header = (tmp_path / "w.csv").read_text().splitlines()[0].split(",")
    assert header[:5] == ["frame", "time", "Hips.x", "Hips.y", "Hips.z"] and len(header) == 2 + 93
    assert_array_equal(rows[:, 0], np.arange(344))
    assert_array_equal(rows[:, 1], z["times"])
    assert_array_equal(rows[:, 2:].astype(np.float32), z["positions"].reshape(344, 93))  # %.9g: float32 exact
    pq = pytest.importorskip("pyarrow.parquet")
    bake_file(CLIP, tmp_path / "w.parquet")
    t = pq.read_table(tmp_path / "w.parquet")
    assert t.column_names == header
    assert_array_equal(np.stack([t[c].to_numpy() for c in header[2:]], 1), z["positions"].reshape(344, 93))


def test_outputs_refused_clearly(tmp_path) -> None:
    with pytest.raises(InvalidInputError, match="table of joint positions"):
        bake_file(CLIP, tmp_path / "w.csv", rotations="quat")
    with pytest.raises(InvalidInputError, match=r"output must be \.npz, \.csv, \.parquet"):
        bake_file(CLIP, tmp_path / "w.h5")
    assert not list(tmp_path.iterdir())
    with pytest.raises(InvalidInputError, match="rotations must be one of"):
        bake(CLIP, rotations="euler")
    with pytest.raises(InvalidInputError, match="fps must be a positive"):
        bake(CLIP, fps=0)
    with pytest.raises(InvalidInputError, match="must be horizontal"):
        bake(CLIP, face="+y")
    with pytest.raises(InvalidInputError, match="not both"):
        bake(CLIP, scale=2.0, to_meters=True)
    with pytest.raises(InvalidInputError, match="nothing to bake"):
        bake(CLIP, positions=False)


def test_gltf_bake_positions_are_the_skin_joints_world_positions() -> None:
    """RiggedFigure: the schema's joint positions equal the document's own world matrices of the skin joints
    (glTF node evaluation, an independent path from the Motion + forward kinematics of the bake)."""
    from animkit.io.gltf import bake as node_bake
    from animkit.io.gltf import read_gltf

    path = DATA / "gltf" / "RiggedFigure" / "glTF-Binary" / "RiggedFigure.glb"
    z = bake(path, fps=24, dtype="float64", rotations="matrix", rotation_space="world")
    doc = read_gltf(path)
    nodes = node_bake(path, times=z["times"])
    by_name = {doc.nodes[int(n)].name: int(n) for n in doc.skins[0].joints}
    assert sorted(z["joint_names"].tolist()) == sorted(by_name)  # every skin joint, once
    w = nodes["node_world"][:, [by_name[n] for n in z["joint_names"].tolist()]]
    assert_allclose(z["positions"], w[..., :3, 3], atol=1e-6)
    r = w[..., :3, :3] / np.linalg.norm(w[..., :3, :3], axis=-2, keepdims=True)  # drop any scale
    assert_allclose(z["rotations"], r, atol=1e-6)
    assert float(z["fps"]) == 24 and not bake(path, fps=24, end_sites=True)["end_positions"].size
    m = bake(path, fps=24, dtype="float64", to_meters=True)  # glTF is metres by the spec: nothing to guess
    assert float(m["scale"]) == 1.0 and str(m["units"]) == "m (from the format)"
    assert_array_equal(m["positions"], z["positions"])


def test_round_trip_through_npz(tmp_path) -> None:
    z = bake_file(CLIP, tmp_path / "c.npz", compress=True, rotations="6d")
    back = load_bake(tmp_path / "c.npz")
    assert set(back) == set(z)
    for k in z:
        assert_array_equal(back[k], z[k])
