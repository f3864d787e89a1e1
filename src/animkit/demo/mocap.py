"""``animkit demo --mocap FILE.bvh``: a motion capture clip played on the built-in skinned humanoid.

:func:`run_mocap_demo` retargets the clip onto :func:`animkit.characters.default_character`
(:func:`animkit.io.retargeting.retarget_file`, resampled to the demo's frame rate), swings the ponytail's spring bones
on top of the retargeted body (:func:`animkit.demo.secondary.swing_springs`, the main demo's secondary motion: the
mocap has no ponytail, so without it the ponytail would stay at rest), skins every frame, renders them with a camera
that follows the hips (GIF, and MP4 with the ``video`` extra) and writes the character with the clip (ponytail
included) as ``.glb`` and the bone mapping, spring figures and quality report as ``summary.txt``.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np

from .._fileio import atomic_write
from .output import DemoResult, progress_stages, write_animation

__all__ = ["run_mocap_demo"]


def run_mocap_demo(
    bvh: str | Path,
    out_dir: str | Path = "animkit-demo",
    *,
    fps: float = 24.0,
    frames: int | None = None,
    size: tuple[int, int] = (480, 360),
    progress: bool = True,
    backend: str = "auto",
) -> DemoResult:
    """Retarget ``bvh`` onto the built-in humanoid and write ``mocap.gif`` (``mocap.mp4``), ``mocap.glb`` and
    ``summary.txt`` into ``out_dir``.

    Parameters
    ----------
    bvh : path
        A BVH clip (CMU, Mixamo BVH exports, ...; bones map automatically, see :func:`animkit.retarget.map_bones`).
    out_dir : path
        Output folder (created if needed).
    fps : float
        Frame rate of the rendering and of the glb clip (the motion is resampled).
    frames : int, optional
        Render at most this many frames (default: the whole clip).
    size : (int, int)
        Image width and height.
    progress : bool
        Show a progress bar.
    backend : {"auto", "moderngl", "numpy"}
        Render backend.

    Returns
    -------
    DemoResult
        ``poses``/``translations`` hold the retargeted motion with the ponytail swung; ``extras["retarget"]`` the
        :class:`animkit.io.retargeting.RetargetFileResult`, ``extras["springs"]`` the spring figures
        (:func:`animkit.demo.secondary.swing_springs`).
    """
    from dataclasses import replace

    from ..characters import default_character
    from ..errors import InvalidInputError
    from ..io.retargeting import retarget_file
    from ..render import Camera, Mesh, fit_camera, iter_frames
    from ..rig.motion import Motion
    from .secondary import swing_springs

    path = Path(bvh)
    if path.suffix.lower() != ".bvh":
        raise InvalidInputError(f"--mocap needs a .bvh file, got {path.name!r}")
    if not path.exists():
        raise FileNotFoundError(2, "No such file", str(path))
    if frames is not None and frames < 1:
        raise InvalidInputError(f"frames must be >= 1, got {frames}")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    timings: dict[str, float] = {}
    notes: list[str] = []
    files: dict[str, Path] = {}
    t_all = time.perf_counter()
    swing: dict[str, Any] = {}
    springs_s = [0.0]

    def swing_ponytail(m: Motion) -> Motion:  # secondary motion on the retargeted body, before the glb is written
        t = time.perf_counter()
        poses, info = swing_springs(default_character(), m.rotations, m.translations, m.fps)
        swing.update(info)
        springs_s[0] = time.perf_counter() - t
        return replace(m, rotations=poses)

    with progress_stages(4, progress) as step:
        step("retarget + springs")
        t0 = time.perf_counter()
        files["glb"] = out / "mocap.glb"
        rf = retarget_file(path, "humanoid", files["glb"], fps=fps, postprocess=swing_ponytail)
        res = rf.result
        motion = res.motion
        ch = rf.target.character
        timings["retarget"] = time.perf_counter() - t0 - springs_s[0]
        timings["springs"] = springs_s[0]

        step("skinning")
        t0 = time.perf_counter()
        n = motion.n_frames if frames is None else min(frames, motion.n_frames)
        poses, trans = motion.rotations[:n], motion.translations[:n]
        verts = ch.skin(poses, trans, backend="numpy")
        timings["skinning"] = time.perf_counter() - t0

        step("render")
        t0 = time.perf_counter()
        # a camera that follows the hips over the floor (3/4 view), framed on the first frames' extent
        hips = motion.fk().positions[:n, res.plan.hips]
        shift = hips - hips[:1]
        shift[:, 1] = 0.0
        local = verts - shift[:, None, :]
        base = fit_camera(local.reshape(-1, 3), aspect=size[0] / size[1], azimuth=np.radians(60.0),
                          elevation=np.radians(12.0), margin=0.05)
        cams = [Camera(base.eye + d, base.target + d, base.up, base.fov_y, base.near, base.far) for d in shift]
        stream = iter_frames([Mesh(verts, ch.triangles, ch.colors)], camera=cams, size=size, backend=backend,
                             ambient=0.35)
        chunks = []
        for chunk in stream:
            chunks.append(np.asarray(chunk))
            step(f"render {sum(len(c) for c in chunks)}/{n} frames", advance=False)
        images = np.concatenate(chunks)
        info = stream.info
        if info is not None and info.fallback_reason:
            notes.append(f"render fell back to numpy: {info.fallback_reason}")
        timings["render"] = time.perf_counter() - t0

        step("GIF / MP4")
        t0 = time.perf_counter()
        write_animation(files, out, images, fps, notes, stem="mocap")
        timings["write animation"] = time.perf_counter() - t0
    timings["total"] = time.perf_counter() - t_all
    rep = res.report
    lines = [
        "animkit demo --mocap",
        "====================",
        f"clip        : {path.name} ({rf.source.skeleton.n_bones} joints), resampled to {fps:g} fps: "
        f"{rf.source.n_frames} frames ({n} rendered)",
        f"character   : {ch.name}: {ch.skeleton.n_bones} bones, {ch.n_vertices} vertices",
        f"retarget    : {len(res.mapping.pairs)} of {ch.skeleton.n_bones} bones mapped, root motion scale "
        f"{res.plan.scale:.6g}, {res.n_clamped} values clamped to joint limits",
        (f"springs     : {', '.join(swing['bones'])} (unmapped, swung by spring bones on the retargeted body): "
         f"swing up to {swing['max_swing_deg']:.1f} deg, closest tail {swing['min_clearance_m'] * 1000:.1f} mm "
         "from a collider" if swing else "springs     : none"),
        f"render      : backend {info.backend if info is not None else '?'}, {size[0]}x{size[1]}",
        "files       :",
    ]
    lines += [f"  {role:8s} {p}" for role, p in files.items()]
    files["summary"] = out / "summary.txt"
    lines.append(f"  {'summary':8s} {files['summary']}")
    lines.append("timings [s] : " + ", ".join(f"{k} {v:.2f}" for k, v in timings.items()))
    if notes:
        lines += ["notes       :", *[f"  - {x}" for x in notes]]
    lines += ["", "bone mapping", "------------", res.mapping.table()]
    if rep is not None:
        lines += ["", "quality", "-------", rep.table()]
    text = "\n".join(lines) + "\n"
    with atomic_write(files["summary"], "w", encoding="utf-8") as fh:
        fh.write(text)
    return DemoResult(out, files, n, fps, size, "mocap", str(info.backend if info is not None else ""), timings,
                      notes, np.arange(n) / fps, poses, trans, summary=text,
                      extras={"retarget": rf, "springs": swing})
