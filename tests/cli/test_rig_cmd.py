"""``animkit info`` and ``animkit bake``: output, npz keys and values, frame selection, glTF dispatch, errors."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from _helpers import DATA, run_cli_captured, scipy_bvh_world
from animkit.io.bvh import read_bvh

CLIP = DATA / "bvh" / "cmu_131_01_max.bvh"


run = run_cli_captured  # (exit status, stdout, stderr) of `animkit ARGS` in-process


def test_info_bvh(capsys):
    code, out, _ = run(capsys, "info", str(CLIP))
    assert code == 0
    assert "31 joints" in out and "7 end sites" in out and "96 channels" in out
    assert "frames: 994" in out and "120 fps" in out and "duration 8.2750 s" in out
    assert "rotation orders: ZXY, ZYX" in out
    assert "Hips  [free, 6 ch: Xposition Yposition Zposition Zrotation Yrotation Xrotation]" in out
    assert "LeftShoulder  [ball, 3 ch: Zrotation Xrotation Yrotation]" in out
    assert "LeftToe_End  [end site]" in out


def test_info_json_rig(capsys, tmp_path):
    p = tmp_path / "r.json"
    p.write_text('{"base": [0,0,0], "bones": [{"name": "a", "parent": null, "extent": [0,1,0], '
                 '"limits": {"x": [-90, 90]}}, {"name": "b", "parent": "a", "extent": [0,1,0], "joint": "hinge"}]}')
    code, out, _ = run(capsys, "info", str(p))
    assert code == 0
    assert "json-rig" in out and "2 joints" in out
    assert "a  [ball (ZYX) limits x[-90,90]]" in out
    assert "  b  [hinge]" in out


def reference_world(data, frames):
    """Joint and End Site world transforms by scipy, straight from the channel table."""
    R, T, ends = scipy_bvh_world(data, frames)
    return (np.stack([r.as_matrix() for r in R], 1), T, ends,
            np.stack([R[p].as_matrix() for p, _ in data.end_sites], 1))


@pytest.mark.parametrize(
    ("args", "frames"),
    [((), None), (("--frames", "0,10,20"), [0, 10, 20]), (("--start", "5", "--end", "25", "--step", "10"), [5, 15, 25]),
     (("--start", "990",), [990, 991, 992, 993])],
)
def test_bake_bvh(capsys, tmp_path, args, frames):
    out = tmp_path / "o.npz"
    code, msg, err = run(capsys, "bake", str(CLIP), "--out", str(out), "--matrices", *args)
    assert code == 0, err
    assert "wrote" in msg
    z = np.load(out)
    assert set(z.files) == {"joint_names", "joint_parents", "frames", "times", "joint_world", "end_names", "end_world"}
    d = read_bvh(CLIP)
    idx = np.arange(994) if frames is None else np.array(frames)
    assert z["joint_names"].tolist() == list(d.skeleton.names)
    assert z["joint_parents"].tolist() == d.skeleton.parents.tolist()
    assert z["frames"].tolist() == idx.tolist()
    assert_allclose(z["times"], idx * 0.0083333)
    assert z["joint_world"].shape == (len(idx), 31, 4, 4)
    assert z["end_world"].shape == (len(idx), 7, 4, 4)
    assert z["end_names"].tolist() == [f"{d.skeleton.names[p]}_End" for p, _ in d.end_sites]
    assert "LeftToe_End" in z["end_names"].tolist()
    sub = idx[:: max(1, len(idx) // 50)]
    rows = np.searchsorted(idx, sub)
    R, T, TE, RE = reference_world(d, sub)
    jw = z["joint_world"][rows]
    assert_allclose(jw[..., :3, 3], T, atol=1e-9)  # row-major: translation in [..., :3, 3]
    assert_allclose(jw[..., :3, :3], R, atol=1e-12)
    assert_allclose(jw[..., 3, :], np.broadcast_to([0, 0, 0, 1], (*jw.shape[:-2], 4)))
    assert_allclose(z["end_world"][rows][..., :3, 3], TE, atol=1e-9)
    assert_allclose(z["end_world"][rows][..., :3, :3], RE, atol=1e-12)


@pytest.mark.parametrize(
    ("args", "match"),
    [(("--frames", "0,1000"), "outside 0..993"), (("--frames", "0,a"), "not an integer"),
     (("--frames", "1", "--start", "2"), "not both"), (("--step", "0"), "step must be >= 1"),
     (("--start", "50", "--end", "10"), "before start"), (("--end", "994"), "outside"),
     (("--fps", "30", "--matrices"), "for glTF"), (("--fps", "0"), "fps must be a positive number"),
     (("--frames", "1", "--fps", "30"), "cannot be combined"),
     (("--rotations", "quat", "--matrices"), "takes no rotations")],
)
def test_bake_bad_options(capsys, tmp_path, args, match):
    out = tmp_path / "o.npz"
    code, _, err = run(capsys, "bake", str(CLIP), "--out", str(out), *args)
    assert code == 1
    assert match in err and "Traceback" not in err
    assert not out.exists()


def test_bake_bad_file_reports_line(capsys, tmp_path):
    p = tmp_path / "bad.bvh"
    p.write_text("HIERARCHY\nROOT a\n{\nOFFSET 0 0\n}\n")
    code, _, err = run(capsys, "bake", str(p), "--out", str(tmp_path / "o.npz"))
    assert code == 1
    assert f"{p}:4" in err and "OFFSET needs 3 numbers" in err


def test_bake_is_atomic(capsys, tmp_path, monkeypatch):
    out = tmp_path / "o.npz"
    out.write_bytes(b"previous")

    def boom(*a, **k):
        raise OSError("disk full")

    monkeypatch.setattr(np, "savez", boom)
    code, _, err = run(capsys, "bake", str(CLIP), "--out", str(out), "--frames", "0")
    assert code == 1 and "disk full" in err
    assert out.read_bytes() == b"previous"
    assert [p.name for p in tmp_path.iterdir()] == ["o.npz"]  # no temp file left behind


def test_bake_gltf_options_reach_the_library(capsys, tmp_path, monkeypatch):
    import animkit.io.bake as bk

    calls = {}

    def fake(path, options=None, progress=None, **fields):
        calls.update(path=path, options=options)
        return {"times": np.zeros(3), "node_world": np.zeros((3, 1, 4, 4))}

    monkeypatch.setattr(bk, "bake", fake)
    src = tmp_path / "m.glb"
    src.write_bytes(b"glTF")
    code, _, err = run(capsys, "bake", str(src), "--out", str(tmp_path / "o.npz"), "--matrices", "--animation", "2",
                       "--times", "0,0.5,1")
    assert code == 0, err
    o = calls["options"]
    assert o.animation == 2 and o.fps is None and o.matrices
    assert_allclose(o.times, [0, 0.5, 1])
    code, _, _ = run(capsys, "bake", str(src), "--out", str(tmp_path / "o.npz"), "--animation", "Walk", "--fps", "24")
    assert calls["options"].animation == "Walk" and calls["options"].fps == 24
    code, _, err = run(capsys, "bake", str(src), "--out", str(tmp_path / "o.npz"), "--times", "0")
    assert code == 1 and "times" in err and "matrices" in err


def test_bake_gltf_without_skin_is_refused_clearly(capsys, tmp_path):
    src = DATA / "gltf" / "AnimatedMorphCube" / "glTF-Binary" / "AnimatedMorphCube.glb"
    code, _, err = run(capsys, "bake", str(src), "--out", str(tmp_path / "o.npz"))
    assert code == 1 and "has no skin" in err and "matrices" in err
    assert not (tmp_path / "o.npz").exists()
    code, _, err = run(capsys, "bake", str(src), "--out", str(tmp_path / "o.npz"), "--matrices")
    assert code == 0, err


def test_bake_gltf_real_file(capsys, tmp_path):
    src = DATA / "gltf" / "RiggedSimple"
    files = sorted(src.rglob("*.glb")) if src.exists() else []
    if not files:
        pytest.skip("no RiggedSimple glTF in tests/data")
    out = tmp_path / "o.npz"
    code, _, err = run(capsys, "bake", str(files[0]), "--out", str(out), "--fps", "10")
    assert code == 0, err
    assert "times" in np.load(out).files


@pytest.fixture()
def progress_updates(monkeypatch):
    """Every update of the bake's progress bar, as (task description, keywords); the bar is shown for any file."""
    from rich.progress import Progress

    import animkit.cli.rig_cmd as rc

    monkeypatch.setattr(rc, "_PROGRESS_BYTES", 0)
    calls = []
    real_update = Progress.update

    def update(self, task_id, **kw):
        calls.append((self.tasks[task_id].description if task_id < len(self.tasks) else task_id, kw))
        return real_update(self, task_id, **kw)

    monkeypatch.setattr(Progress, "update", update)
    return calls


def test_bake_with_progress_bar(capsys, tmp_path, progress_updates):
    calls = progress_updates
    out = tmp_path / "o.npz"
    code, _, err = run(capsys, "bake", str(CLIP), "--out", str(out), "--matrices", "--step", "100")
    assert code == 0, err
    assert np.load(out)["frames"].tolist() == list(range(0, 994, 100))
    # both stages report progress, and each ends complete
    fk = [kw for d, kw in calls if d == "forward kinematics"]
    rd = [kw for d, kw in calls if d == "reading frames"]
    assert fk and fk[-1]["completed"] == fk[-1]["total"] == 10
    assert rd and rd[-1]["completed"] == rd[-1]["total"] == 994


@pytest.mark.parametrize(("args", "frames"), [(("--step", "3"), 332), (("--fps", "30"), 250),
                                             (("--start", "10", "--end", "19", "--foot-contacts"), 10)])
def test_bake_schema_progress_totals_are_the_frames(capsys, tmp_path, progress_updates, args, frames):
    """The schema bake's bar: reading counts the file's frames (994), forward kinematics the rows written
    (994 / 3 rounded up; 993 x 0.0083333 s = 8.275 s at 30 fps: frames 0 .. 248 and the end key, 250; a 10-frame
    range);
    each ends complete."""
    calls = progress_updates
    out = tmp_path / "o.npz"
    code, _, err = run(capsys, "bake", str(CLIP), "--out", str(out), *args)
    assert code == 0, err
    assert np.load(out)["positions"].shape[0] == frames
    for stage, total in (("reading frames", 994), ("forward kinematics", frames)):
        got = [kw for d, kw in calls if d == stage]
        assert got and {kw["total"] for kw in got} == {total}, stage
        done = [kw["completed"] for kw in got]
        assert done == sorted(done) and done[-1] == total, stage


@pytest.mark.parametrize(
    ("args", "code", "match"),
    [(("--frames", "99999999999999999999999"), 1, "out of range"),
     (("--start", "x"), 2, "'x' is not a valid integer"), (("--rotations", "euler"), 2, "'euler' is not one of"),
     (("--frames", "0", "--out", "/nonexistent-dir-r3/o.npz"), 1, "output folder '/nonexistent-dir-r3'")],
)
def test_bake_usage_errors_are_one_line(capsys, tmp_path, args, code, match):
    argv = ["bake", str(CLIP), *args]
    if "--out" not in args:
        argv += ["--out", str(tmp_path / "o.npz")]
    got, _, err = run(capsys, *argv)
    assert got == code
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("animkit: error:") and match in lines[0]
    assert ".tmp" not in err
    assert not (tmp_path / "o.npz").exists()


def test_info_missing_argument_is_one_line(capsys):
    code, _, err = run(capsys, "info")
    assert code == 2
    assert err.strip().startswith("animkit: error:") and len(err.strip().splitlines()) == 1


@pytest.mark.parametrize("matrices", [False, True])
def test_gltf_bake_progress_has_stages_that_end_complete(capsys, tmp_path, progress_updates, matrices):
    """A glTF bake's bar is never empty: reading the file and sampling its animation (or baking every node with
    --matrices) are stages with totals, each ending complete, and the schema bake's forward kinematics counts the
    rows written (Fox "Survey", 3.4 s at 30 fps: 104 rows with the end key)."""
    calls = progress_updates
    fox = DATA / "gltf" / "Fox" / "glTF-Binary" / "Fox.glb"
    out = tmp_path / "o.npz"
    extra = ["--matrices"] if matrices else ["--animation", "Survey"]
    code, _, err = run(capsys, "bake", str(fox), "--out", str(out), *extra)
    assert code == 0, err
    stages = {d for d, _ in calls}
    want = {"baking glTF nodes"} if matrices else {"reading glTF", "forward kinematics"}
    assert want <= stages, stages
    for stage in want:
        got = [kw for d, kw in calls if d == stage]
        done = [kw["completed"] for kw in got]
        assert done == sorted(done) and done[-1] == got[-1]["total"] > 0, stage
    if not matrices:
        rows = np.load(out)["positions"].shape[0]
        assert [kw for d, kw in calls if d == "forward kinematics"][-1]["total"] == rows
