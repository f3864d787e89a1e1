"""The end-to-end demo: key a humanoid, reach for a doorknob with IK, skin, render, export, plot, report.

:func:`run_demo` exercises every subsystem on the built-in character (:func:`animkit.characters.default_character`):

1. **Keyframes** (:class:`animkit.animation.Channel` / :class:`~animkit.animation.Clip`): five body poses
   (Euler angles per joint, the rig's pose layout) and the hips' translation, interpolated with the chosen
   spline kind (``spline=``, any float kind of :func:`animkit.splines.make`); samples outside a joint's limits
   (spline overshoot) are clamped to the limits.
2. **"Keyframe anything"**: the same clip keys a camera zoom (``cameras/main/zoom``, a magnification: the camera
   distance is divided by it), a light intensity (``lights/key/intensity``) and the IK handle's target path
   (``handles/hand_r/target``); every path comes from the binding's grammar (:mod:`animkit.animation.paths`).
3. **IK reach** (:func:`animkit.ik.solve`, damped least squares): the right hand's tip follows the handle to the
   doorknob and turns it; every frame is solved from the previous frame's answer (warm start) on the arm chain
   (upper arm, elbow hinge, wrist) placed where the keyed body puts the shoulder.  Then the ponytail's spring
   bones swing along with the body (:func:`animkit.demo.secondary.swing_springs`).
4. **Skinning** (:func:`animkit.skinning.skin`): capsule weights, linear blend skinning of every frame at once.
5. **Render** (:mod:`animkit.render`): the skinned mesh, a door and its knob, the keyed camera and light, to a GIF
   (and MP4 with the ``video`` extra); a weight heat map of one bone (bind pose).
6. **Export** (:func:`animkit.io.gltf.export_glb`): rig + skinned mesh + door + the baked animation as ``.glb``;
   the keyed clip (all channels, incl. camera and light) as animkit clip JSON.
7. **Plots and report**: the keyed curves with their keys and first derivatives (matplotlib), the spline property
   report (:func:`animkit.splines.report.property_report`), and ``summary.txt``.

Without the ``viz`` extra the demo still runs: the numpy rasterizer renders, PNGs are written by a small
built-in encoder, the GIF becomes a PNG sequence when Pillow is missing, and plots are skipped; the summary says
what was skipped and why.  ``model=`` runs a shorter pipeline on a glTF or BVH file instead (render, curves,
weights when skinned, glb, summary: :mod:`animkit.demo.model`).

This module holds the run itself; the scene it keys is :mod:`animkit.demo.scenario`, the computing stages
(IK reach, heat map, export) :mod:`animkit.demo.steps`, and what it writes :mod:`animkit.demo.output`.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._fileio import atomic_write
from ..animation.paths import bone_path
from ..errors import InvalidInputError
from ..rig.motion import frame_times
from .model import run_model_demo
from .output import DemoResult, has_module, plot_curves, progress_stages, write_animation
from .scenario import DEG, DEMO_SPLINES, DOOR, HAND, LIGHT, TARGET, ZOOM, demo_keys, key_frames
from .steps import export_glb_and_clip, solve_reach, weights_png

__all__ = ["run_demo"]

_MAX_FRAME_BYTES = 1 << 30  # every frame is held for the GIF writer: bound the memory


def _check_args(spline: str, frames: int, fps: float, size: Any) -> tuple[str, int, float, tuple[int, int]]:
    kind = str(spline).lower()
    if kind not in DEMO_SPLINES:
        raise InvalidInputError(f"spline must be one of {', '.join(DEMO_SPLINES)}, got {spline!r}")
    try:
        n = int(frames)
    except (TypeError, ValueError) as err:
        raise InvalidInputError(f"frames must be an integer, got {frames!r}") from err
    if n != frames or not 2 <= n <= 10_000:
        raise InvalidInputError(f"frames must be an integer in [2, 10000], got {frames!r}")
    f = float(fps)
    if not (0 < f <= 240):
        raise InvalidInputError(f"fps must be in (0, 240], got {fps!r}")
    try:
        w, h = (int(s) for s in size)
    except (TypeError, ValueError) as err:
        raise InvalidInputError(f"size must be (width, height), got {size!r}") from err
    if not (16 <= w <= 4096 and 16 <= h <= 4096):
        raise InvalidInputError(f"size must be between 16x16 and 4096x4096 pixels, got {w}x{h}")
    if n * w * h * 3 > _MAX_FRAME_BYTES:
        raise InvalidInputError(
            f"{n} frames of {w}x{h} need {n * w * h * 3 / 2**30:.1f} GiB of frames in memory (the GIF is written "
            f"at once); the demo allows {_MAX_FRAME_BYTES / 2**30:.0f} GiB: lower frames or size")
    return kind, n, f, (w, h)


def run_demo(
    out_dir: str | Path = "animkit-demo",
    spline: str = "catmull-rom",
    frames: int = 48,
    fps: float = 24.0,
    size: tuple[int, int] = (480, 360),
    model: str | Path | None = None,
    progress: bool = True,
    *,
    backend: str = "auto",
) -> DemoResult:
    """Run the end-to-end demo and write its outputs into ``out_dir`` (created if needed).

    Parameters
    ----------
    out_dir : path
        Output folder (default ``./animkit-demo``); existing files of the same names are replaced atomically.
    spline : str
        Interpolation of every keyed channel: one of :data:`DEMO_SPLINES` (default ``"catmull-rom"``).
    frames : int
        Number of frames (2..10000, default 48); frame ``k`` is at ``k / fps`` seconds.
    fps : float
        Frame rate (default 24).
    size : (int, int)
        Image width and height in pixels (default 480 x 360).
    model : path, optional
        A glTF / BVH file to demo instead of the built-in character (see the module docstring).
    progress : bool
        Show a rich progress bar (default True).
    backend : {"auto", "moderngl", "numpy"}
        Render backend (``"auto"``: moderngl with EGL when it works, else numpy).

    Returns
    -------
    DemoResult

    Raises
    ------
    InvalidInputError
        Bad arguments (unknown spline kind, frame count, size).
    """
    kind, n_frames, fps_v, wh = _check_args(spline, frames, fps, size)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if model is not None:
        return run_model_demo(Path(model), out, n_frames, fps_v, wh, progress, backend)
    from ..animation import sample_pose, save_clip
    from ..characters import default_character
    from ..render import Mesh, box_mesh, capsule_mesh, fit_camera, iter_frames
    from .secondary import swing_springs

    timings: dict[str, float] = {}
    notes: list[str] = []
    files: dict[str, Path] = {}
    t_all = time.perf_counter()
    cpu0 = time.process_time()

    def timed(name: str, t0: float) -> None:
        timings[name] = time.perf_counter() - t0

    with progress_stages(9, progress) as step:
        step("character")
        t0 = time.perf_counter()
        ch = default_character()
        sk = ch.skeleton
        timed("character", t0)

        step("keys")
        t0 = time.perf_counter()
        times = frame_times((n_frames - 1) / fps_v, fps_v)  # the one sampling rule: n_frames frames k / fps
        duration = float(times[-1])
        kf = key_frames(n_frames)
        clip = demo_keys(ch, duration, kind, key_times=np.asarray(kf, dtype=float) / fps_v)
        sampled = clip.sample(times, backend="numpy")
        body, trans = sample_pose(clip, sk, times, backend="numpy")  # the keyed bones and the hips' shift
        clamped = sk.clamp_pose(body)
        n_clamped = int(np.count_nonzero(np.abs(clamped - body) > 1e-12))
        if n_clamped:
            notes.append(f"{n_clamped} sampled joint value(s) overshot their limits ({kind} spline) and were "
                         "clamped to them")
        body = clamped
        zoom = np.clip(np.asarray(sampled[ZOOM]), 0.2, 5.0)
        light = np.maximum(np.asarray(sampled[LIGHT]), 0.0)
        targets = np.asarray(sampled[TARGET])
        timed("keys", t0)

        step("IK reach")
        t0 = time.perf_counter()
        poses, tips, stats = solve_reach(sk, body, trans, targets)
        ik_err = np.linalg.norm(tips - targets, axis=-1)
        timed("ik", t0)
        t0 = time.perf_counter()
        poses, swing = swing_springs(ch, poses, trans, fps_v)  # secondary motion on top of keys + IK
        timed("springs", t0)

        step("skinning")
        t0 = time.perf_counter()
        verts = ch.skin(poses, trans, backend="numpy")
        timed("skinning", t0)

        step("render")
        t0 = time.perf_counter()
        door = box_mesh(DOOR["lo"], DOOR["hi"], colors=(0.55, 0.38, 0.22))
        knob_c = np.asarray(DOOR["knob"])
        stem = np.array([[knob_c - np.array([0.1, 0.0, 0.0]), knob_c]])
        knob = capsule_mesh(stem, radius=DOOR["knob_radius"], colors=(0.85, 0.7, 0.2), n_around=14, n_cap=4)
        body_mesh = Mesh(verts, ch.triangles, ch.colors)
        pts = np.concatenate([verts.reshape(-1, 3), np.asarray(door.positions)[0]])
        cam = fit_camera(pts, aspect=wh[0] / wh[1], azimuth=50 * DEG, elevation=12 * DEG, margin=0.03)
        cams = [cam.with_distance(1.0 / float(s)) for s in zoom]  # zoom: magnification
        stream = iter_frames([body_mesh, door, knob], camera=cams, size=wh, backend=backend,
                             light_intensity=light, ambient=0.35)
        chunks: list[NDArray[np.uint8]] = []
        for chunk in stream:  # chunks of frames: the bar shows how far the render is
            chunks.append(np.asarray(chunk))
            step(f"render {sum(len(c) for c in chunks)}/{n_frames} frames", advance=False)
        frames_img = np.concatenate(chunks)
        info = stream.info
        render_backend = str(info.backend)
        if info is not None and info.fallback_reason:
            notes.append(f"render fell back to numpy: {info.fallback_reason}")
        timed("render", t0)

        step("GIF / MP4")
        t0 = time.perf_counter()
        write_animation(files, out, frames_img, fps_v, notes)
        timed("write animation", t0)

        step("glTF export")
        t0 = time.perf_counter()
        files["glb"], files["clip"] = export_glb_and_clip(out, ch, poses, trans, times, fps_v, clip, door, knob, cam)
        timed("glb", t0)

        step("plots")
        t0 = time.perf_counter()
        weights_png(files, out, ch, wh, backend)
        if has_module("matplotlib"):
            files["curves"] = plot_curves(clip, out / "curves.png", channels=[
                (bone_path("spine", "euler"), 1, "spine twist (y) [rad]"),
                (bone_path("forearm_l", "angle"), None, "left elbow (hinge) [rad]"),
                (bone_path("hips", "translation"), 1, "hips shift up [m]"),
                (TARGET, 2, "IK target z [m]"),
                (ZOOM, None, "camera zoom"),
                (LIGHT, None, "light intensity"),
            ], title=f"keyed channels ({kind}): keys, values, first derivatives")
        else:
            notes.append("curves plot skipped (matplotlib missing: pip install matplotlib)")
        timed("plots", t0)

        step("report")
        t0 = time.perf_counter()
        from ..splines.report import property_report

        report = property_report().table()
        files["report"] = out / "spline_report.txt"
        with atomic_write(files["report"], "w", encoding="utf-8") as fh:
            fh.write(report + "\n")
        timed("report", t0)
    del save_clip
    timings["total"] = time.perf_counter() - t_all
    timings["cpu"] = time.process_time() - cpu0
    reach = [int(k) for k in np.atleast_1d(kf)[[2, 4]]] if np.asarray(kf).dtype.kind == "i" else []
    knob_err = [float(np.linalg.norm(tips[k] - knob_c)) for k in reach]
    lines = [
        "animkit demo",
        "============",
        f"character   : {ch.name}: {sk.n_bones} bones, {ch.n_vertices} vertices, {len(ch.triangles)} triangles, "
        f"capsule weights ({ch.weights.n_influences} per vertex)",
        f"animation   : {n_frames} frames at {fps_v:g} fps ({duration:.3f} s), spline {kind!r}, "
        f"{len(clip.channels)} keyed channels, keys at frames {np.round(np.atleast_1d(kf), 2).tolist()}",
        f"IK reach    : {HAND} tip to its handle: max {ik_err.max() * 1000:.2f} mm over all frames "
        f"({int(stats['converged'].sum())}/{n_frames} frames converged, {int(stats['steps'].sum())} DLS steps)"
        + (f"; distance to the doorknob at frames {reach}: "
           + ", ".join(f"{e * 1000:.2f} mm" for e in knob_err) if reach else ""),
        (f"springs     : {', '.join(swing['bones'])}: swing up to {swing['max_swing_deg']:.1f} deg, closest tail "
         f"{swing['min_clearance_m'] * 1000:.1f} mm from a collider" if swing else "springs     : none"),
        f"render      : backend {render_backend}"
        + (f" ({info.renderer})" if info is not None else "") + f", {wh[0]}x{wh[1]}",
        "files       :",
    ]
    lines += [f"  {role:8s} {p}" for role, p in files.items()]
    files["summary"] = out / "summary.txt"
    lines.append(f"  {'summary':8s} {files['summary']}")
    lines.append("timings [s] : " + ", ".join(f"{k} {v:.2f}" for k, v in timings.items())
                 + " (wall clock per stage; cpu = this process's CPU time)")
    if notes:
        lines.append("notes       :")
        lines += [f"  - {n}" for n in notes]
    text = "\n".join(lines) + "\n"
    with atomic_write(files["summary"], "w", encoding="utf-8") as fh:
        fh.write(text)
    return DemoResult(out, files, n_frames, fps_v, wh, kind, render_backend, timings, notes, times, poses, trans,
                      np.asarray(kf), targets, tips, ik_err, text,
                      extras={"clip": clip, "body": body, "zoom": zoom, "light": light, "stats": stats,
                              "springs": swing})
