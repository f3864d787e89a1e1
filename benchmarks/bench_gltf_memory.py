"""Memory of loading a glTF file in proportion to the file, not to its duration x nodes (issue #11).

Files built here: one 2-key animation ending at t = 333,333 s on 1 or 40 nodes (LINEAR translations; CUBICSPLINE
rotations), under 3.5 KB each.  animkit's figures: the peak of traced allocations (tracemalloc) of
:func:`animkit.io.gltf.load_scene`, and the peak RSS of ``animkit info FILE`` in a fresh process.  Peers, measured
in the same run: the same on Khronos SimpleSkin (a 5.5 s animation: what any small file costs), and, computed
but not run (it needs gigabytes), what loading sampled eagerly before (every animation at 30 fps over every node:
80 bytes per node and frame).  And a BVH of 3 frames with a Frame Time of 100,000 s: ``animkit bake --fps 30``
(6,000,001 frames: refused before allocating; before the check it peaked at 4.4 GB in 51 s) against the same bake at the file's own rate, and at 5 fps (fits).
"""

from __future__ import annotations

import base64
import json
import subprocess
import sys
import tempfile
import tracemalloc
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import Row, print_table
from animkit.io.gltf import frame_count, load_scene, pose_bytes

ROOT = Path(__file__).resolve().parents[1]
SIMPLE_SKIN = ROOT / "tests" / "data" / "gltf" / "SimpleSkin" / "glTF-Embedded" / "SimpleSkin.gltf"
END = 333_333.0


def _long_file(folder: Path, n_nodes: int, interpolation: str) -> Path:
    t = np.array([0.0, END], dtype=np.float32)
    if interpolation == "CUBICSPLINE":
        z = [0, 0, 0, 0]
        v = np.array([z, [0, 0, 0, 1], z, z, [0, 0, 1, 0], z], dtype=np.float32)
        path, typ = "rotation", "VEC4"
    else:
        v = np.array([[0, 0, 0], [1, 2, 3]], dtype=np.float32)
        path, typ = "translation", "VEC3"
    data = t.tobytes() + v.tobytes()
    doc = {
        "asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": list(range(n_nodes))}],
        "nodes": [{"name": f"n{i}"} for i in range(n_nodes)],
        "buffers": [{"byteLength": len(data),
                     "uri": "data:application/octet-stream;base64," + base64.b64encode(data).decode()}],
        "bufferViews": [{"buffer": 0, "byteLength": 8}, {"buffer": 0, "byteOffset": 8, "byteLength": len(data) - 8}],
        "accessors": [{"bufferView": 0, "componentType": 5126, "count": 2, "type": "SCALAR", "min": [0.0],
                       "max": [END]},
                      {"bufferView": 1, "componentType": 5126, "count": len(v), "type": typ}],
        "animations": [{"name": "long", "samplers": [{"input": 0, "output": 1, "interpolation": interpolation}],
                        "channels": [{"sampler": 0, "target": {"node": i, "path": path}} for i in range(n_nodes)]}],
    }
    p = folder / f"long_{n_nodes}_{interpolation.lower()}.gltf"
    p.write_text(json.dumps(doc, separators=(",", ":")))
    return p


def _traced_peak(path: Path) -> float:
    load_scene(path)  # imports and caches outside the measurement
    tracemalloc.start()
    try:
        load_scene(path)
        return tracemalloc.get_traced_memory()[1] / 2**20
    finally:
        tracemalloc.stop()


def _cli_rss(*args: str) -> float:
    """Peak RSS (MiB) of ``animkit ARGS`` in a fresh process (the interpreter and imports included)."""
    code = ("import resource, sys; from animkit.cli.main import main\n"
            "try:\n    main(sys.argv[1:])\nexcept SystemExit:\n    pass\n"
            "print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)")
    out = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, check=True)
    return int(out.stdout.split()[-1]) / 1024


def _info_rss(path: Path) -> float:
    """Peak RSS (MiB) of ``animkit info FILE`` in a fresh process."""
    return _cli_rss("info", "--no-tree", str(path))


def _long_bvh(folder: Path) -> Path:
    """2 joints, 3 frames, Frame Time 100,000 s: 200,000 s of motion in 336 bytes."""
    p = folder / "long_frame_time.bvh"
    p.write_text("HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0 0\n  CHANNELS 6 Xposition Yposition Zposition Zrotation "
                 "Xrotation Yrotation\n  JOINT Chest\n  {\n    OFFSET 0 10 0\n    CHANNELS 3 Zrotation Xrotation "
                 "Yrotation\n    End Site\n    {\n      OFFSET 0 10 0\n    }\n  }\n}\nMOTION\nFrames: 3\n"
                 "Frame Time: 100000\n0 0 0 0 0 0 0 0 0\n1 0 0 10 0 0 20 0 0\n2 0 0 20 0 0 40 0 0\n")
    return p


def run(quick: bool = False) -> list[Row]:
    rows: list[Row] = []
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        base_traced = _traced_peak(SIMPLE_SKIN)
        base_rss = _info_rss(SIMPLE_SKIN)
        cases = [(1, "LINEAR"), (40, "LINEAR")] if quick else [(1, "LINEAR"), (40, "LINEAR"), (40, "CUBICSPLINE")]
        for n_nodes, interp in cases:
            p = _long_file(folder, n_nodes, interp)
            doc = load_scene(p).extras["document"]
            label = f"{n_nodes} node(s), {interp}, 333,333 s, {p.stat().st_size} B"
            rows.append(Row(f"load_scene peak, {label}", _traced_peak(p), "MiB", "SimpleSkin (5.5 s)", base_traced,
                            target="~ the peer (duration costs nothing)"))
            eager = pose_bytes(doc, frame_count(doc.animations[0], 30.0)) / 2**20
            rows.append(Row(f"load_scene peak, {label}", _traced_peak(p), "MiB",
                            "eager 30 fps sampling (computed, not run)", eager, target="> 100x less"))
            rows.append(Row(f"animkit info peak RSS, {label}", _info_rss(p), "MiB", "SimpleSkin (5.5 s)", base_rss,
                            target="~ the peer"))
        # BVH: resampling is what grows (Motion.resample counts frames x joints first)
        b = _long_bvh(folder)
        out = str(folder / "o.npz")
        own = _cli_rss("bake", str(b), "--out", out, "--quiet")
        rows.append(Row(f"animkit bake --fps 30 peak RSS, BVH 3 frames x 100,000 s, {b.stat().st_size} B (refused)",
                        _cli_rss("bake", str(b), "--out", out, "--quiet", "--fps", "30"), "MiB",
                        "the same bake at the file's rate", own, target="~ the peer"))
        rows.append(Row("animkit bake --fps 5 peak RSS (fits: 1,000,001 frames)",
                        _cli_rss("bake", str(b), "--out", out, "--quiet", "--fps", "5"), "MiB",
                        "limit (MAX_SAMPLE_BYTES)", 1024.0, target="< the limit"))
    return rows


if __name__ == "__main__":
    print_table("glTF memory", run(quick="--quick" in sys.argv))
