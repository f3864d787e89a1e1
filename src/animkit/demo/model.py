"""``animkit demo --model FILE``: the demo's render, curves, weights, glb and summary on a user's glTF or BVH file."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from .._fileio import atomic_write
from .output import (
    DemoResult,
    channel_label,
    has_module,
    plot_curves,
    progress_stages,
    write_animation,
    write_png,
)

__all__ = ["run_model_demo"]


def run_model_demo(path: Path, out: Path, n_frames: int, fps: float, wh: tuple[int, int], progress: bool,
               backend: str) -> DemoResult:
    """The demo on a user's glTF or BVH file: render its animation, plot its curves, glb, summary."""
    from .. import load
    from ..render import render_frames
    from ..render.drawables import load_drawables

    if not path.exists():
        raise FileNotFoundError(2, "No such file", str(path))
    timings: dict[str, float] = {}
    notes: list[str] = []
    files: dict[str, Path] = {}
    t_all = time.perf_counter()
    with progress_stages(5, progress) as step:
        step("load")
        t0 = time.perf_counter()
        scene = load(path)
        src = load_drawables(path, fps=fps, frames=f"0:{n_frames}")
        timings["load"] = time.perf_counter() - t0

        step("render")
        t0 = time.perf_counter()
        frames_img = render_frames(src.meshes, src.lines, size=wh, backend=backend, ambient=src.ambient)
        info = frames_img.info
        if info is not None and info.fallback_reason:
            notes.append(f"render fell back to numpy: {info.fallback_reason}")
        timings["render"] = time.perf_counter() - t0

        step("GIF / MP4")
        t0 = time.perf_counter()
        write_animation(files, out, frames_img, fps, notes)
        timings["write animation"] = time.perf_counter() - t0

        step("glb / plots")
        t0 = time.perf_counter()
        if scene.format == "bvh":
            from ..io.gltf import save_scene

            files["glb"] = out / f"{path.stem}.glb"
            save_scene(files["glb"], scene)
        if scene.clips and has_module("matplotlib"):
            clip = scene.clips[0]
            chans = [(c.path, 0 if c.value_shape else None, channel_label(c.path)) for c in clip.channels
                     if c.value_type == "float" and c.n_keys > 1][:4]
            if chans:
                files["curves"] = plot_curves(clip, out / "curves.png", channels=chans, title=path.name)
        elif scene.clips:
            notes.append("curves plot skipped (matplotlib missing)")
        skinned = [m for m in scene.meshes if getattr(m, "joints", None) is not None]
        if skinned and scene.skeletons:
            m = skinned[0]
            tot = np.zeros(int(np.max(np.asarray(m.joints))) + 1)
            np.add.at(tot, np.asarray(m.joints), np.asarray(m.weights))
            order = scene.extras.get("skeleton_joint_order") or []
            doc = scene.extras.get("document")
            if doc is not None and m.joint_nodes is not None:
                bone = doc.nodes[int(m.joint_nodes[int(np.argmax(tot))])].name
                wsrc = load_drawables(path, fps=fps, frames="0", weights=bone)
                img = render_frames(wsrc.meshes, size=wh, backend=backend, ambient=wsrc.ambient, grid=False)
                files["weights"] = write_png(out / "weights.png", np.asarray(img[0]))
            del order
        timings["glb / plots"] = time.perf_counter() - t0

        step("summary")
    timings["total"] = time.perf_counter() - t_all
    nf = int(frames_img.shape[0])
    lines = ["animkit demo (--model)", "======================", f"model       : {src.description}",
             f"render      : backend {frames_img.backend}, {wh[0]}x{wh[1]}, {nf} frames at {fps:g} fps",
             "files       :"]
    lines += [f"  {role:8s} {p}" for role, p in files.items()]
    files["summary"] = out / "summary.txt"
    lines.append(f"  {'summary':8s} {files['summary']}")
    lines.append("timings [s] : " + ", ".join(f"{k} {v:.2f}" for k, v in timings.items()))
    if notes:
        lines += ["notes       :", *[f"  - {n}" for n in notes]]
    text = "\n".join(lines) + "\n"
    with atomic_write(files["summary"], "w", encoding="utf-8") as fh:
        fh.write(text)
    return DemoResult(out, files, nf, fps, wh, "", str(frames_img.backend), timings, notes,
                      np.asarray(src.times, dtype=float), summary=text)
