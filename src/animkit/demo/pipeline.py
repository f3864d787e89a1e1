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
weights when skinned, glb, summary).
"""

from __future__ import annotations

import math
import struct
import time
import zlib
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._fileio import atomic_write
from ..animation.paths import bone_path, channel_path, parse_path
from ..errors import InvalidInputError, MissingDependencyError
from ..rig.motion import frame_times

__all__ = ["DEMO_SPLINES", "DOOR", "DemoResult", "demo_keys", "plot_curves", "run_demo", "write_png"]

Array = NDArray[np.float64]

# spline kinds the demo accepts (float kinds of animkit.splines.make that need no per-key extra data)
DEMO_SPLINES = ("step", "linear", "natural", "catmull-rom", "monotone", "tcb", "bspline", "eased")
_INTERPOLATING = ("step", "linear", "natural", "catmull-rom", "monotone", "tcb", "eased")

# the door (a slab facing +x on the character's right) and its knob (centre, radius), metres
DOOR: dict[str, Any] = {"lo": (-0.70, 0.0, -0.55), "hi": (-0.66, 2.05, 0.45), "knob": (-0.56, 1.02, 0.30),
                        "knob_radius": 0.035}
HAND = "hand_r"
HEAT_BONE = "forearm_l"

# key times as fractions of the clip, and the keyed values at each
_KEY_U = (0.0, 0.28, 0.52, 0.76, 1.0)
_ZOOM = (1.0, 1 / 0.96, 1 / 0.84, 1 / 0.8, 1 / 0.92)  # magnification (the camera distance divides by it)
_LIGHT = (0.55, 0.85, 1.05, 1.15, 0.75)
# the knob's colour: gold, lit up green while the hand turns it, back to gold
_KNOB = ((0.85, 0.7, 0.2), (0.85, 0.7, 0.2), (0.95, 0.8, 0.3), (0.35, 0.85, 0.35), (0.85, 0.7, 0.2))

_D = math.pi / 180.0
ZOOM = channel_path("cameras", "main", "zoom")
LIGHT = channel_path("lights", "key", "intensity")
KNOB_COLOR = channel_path("materials", "knob", "color")
TARGET = channel_path("handles", HAND, "target")
_MAX_FRAME_BYTES = 1 << 30  # every frame is held for the GIF writer: bound the memory


def _body_keys() -> dict[str, list[tuple[float, float, float]]]:
    """Euler (x, y, z) keys in degrees per bone, one per key time (see humanoid's axis conventions)."""
    z = (0.0, 0.0, 0.0)
    return {
        "spine": [z, (3, -14, 3), (9, -22, 6), (11, -24, 7), (5, -12, 3)],
        "chest": [(1, 0, 0), (2, -10, 2), (4, -12, 3), (5, -14, 4), (2, -6, 1)],
        "neck": [z, (2, -22, 0), (4, -26, 2), (5, -28, 2), (2, -16, 0)],
        "head": [(-3, 0, 0), (4, -10, 0), (8, -12, -4), (9, -14, -5), (2, -6, 0)],
        "shoulder_l": [z, z, (0, 0, -6), (0, 0, -8), z],
        "upper_arm_l": [(4, 0, 6), (24, 10, 4), (34, 14, -6), (36, 16, -10), (14, 4, 2)],
        "forearm_l": [(-12, 0, 0), (-38, 0, 0), (-62, 0, 0), (-70, 0, 0), (-30, 0, 0)],
        "hand_l": [(6, 0, 0), (10, 0, 4), (14, 0, 6), (12, 0, 6), (8, 0, 2)],
        "upper_arm_r": [(2, 0, -6), z, z, z, z],
        "forearm_r": [(-16, 0, 0), z, z, z, z],
        "thigh_l": [z, (-6, 0, 2), (-12, -6, 4), (-14, -6, 4), (-4, 0, 0)],
        "shin_l": [(2, 0, 0), (12, 0, 0), (22, 0, 0), (26, 0, 0), (8, 0, 0)],
        "foot_l": [z, (-4, 0, 0), (-10, 0, 0), (-12, 0, 0), (-3, 0, 0)],
        "thigh_r": [z, (-10, 0, 8), (-20, 8, 12), (-22, 10, 12), (-8, 4, 4)],
        "shin_r": [(2, 0, 0), (16, 0, 0), (30, 0, 0), (34, 0, 0), (12, 0, 0)],
        "foot_r": [z, (-6, 0, 0), (-14, 0, 0), (-16, 0, 0), (-6, 0, 0)],
    }


# hips translation keys (metres, added to the rest offset): sink into the knees and shift towards the door
_HIPS = ((0.0, 0.0, 0.0), (-0.03, -0.015, 0.02), (-0.07, -0.04, 0.04), (-0.08, -0.05, 0.05), (-0.03, -0.015, 0.02))


@dataclass(frozen=True, eq=False)
class DemoResult:
    """What :func:`run_demo` made.

    Attributes
    ----------
    out_dir : Path
    files : dict of str to Path
        Output files by role: ``"glb"``, ``"gif"`` (or ``"frames"``: first PNG of a sequence), ``"mp4"``,
        ``"curves"``, ``"weights"``, ``"report"``, ``"clip"``, ``"summary"`` (only those written).
    n_frames, fps, size, spline
        As run.
    backend : str
        Render backend that ran (``"moderngl"`` or ``"numpy"``).
    timings : dict of str to float
        Seconds per stage, and ``"total"``.
    notes : list of str
        What was skipped or adapted, and why.
    times : (F,)
        Frame times, seconds.
    poses, translations : (F, J, 3)
        Final joint values (radians) and joint translations of every frame (demo on the built-in character).
    key_frames : (K,) int
        Frames that carry the keys.
    targets : (F, 3)
        IK handle target of every frame (world space).
    hand_tips : (F, 3)
        The handle bone's tip after IK.
    summary : str
        The text of ``summary.txt``.
    """

    out_dir: Path
    files: dict[str, Path]
    n_frames: int
    fps: float
    size: tuple[int, int]
    spline: str
    backend: str
    timings: dict[str, float]
    notes: list[str]
    times: Array
    poses: Array | None = None
    translations: Array | None = None
    key_frames: NDArray[np.int64] | None = None
    targets: Array | None = None
    hand_tips: Array | None = None
    ik_errors: Array | None = None
    summary: str = ""
    extras: dict[str, Any] = field(default_factory=dict)


# ------------------------------------------------------------------------------------------------- helpers
def write_png(path: str | Path, image: NDArray[Any]) -> Path:
    """Write an RGB image ``(H, W, 3)`` (uint8, or floats in [0, 1]) as PNG with Pillow, or without it.

    The fallback is a minimal encoder (zlib, filter 0, 8-bit RGB), so the demo writes pictures even after a
    bare ``pip install animkit``.  Atomic either way.
    """
    img = np.asarray(image)
    if img.ndim != 3 or img.shape[-1] != 3:
        raise InvalidInputError(f"image must have shape (H, W, 3), got {img.shape}")
    if img.dtype != np.uint8:
        img = np.clip(np.rint(np.asarray(img, dtype=float) * 255.0), 0, 255).astype(np.uint8)
    target = Path(path)
    try:
        from ..render import save_image

        return save_image(target, img)
    except MissingDependencyError:
        pass
    h, w = img.shape[:2]
    raw = np.concatenate([np.zeros((h, 1), dtype=np.uint8), img.reshape(h, w * 3)], axis=1).tobytes()

    def chunk(tag: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF)

    png = (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
           + chunk(b"IDAT", zlib.compress(raw, 6)) + chunk(b"IEND", b""))
    with atomic_write(target, "wb") as fh:
        fh.write(png)
    return target


def _has(module: str) -> bool:
    """True when ``module`` imports (an optional dependency of the viz / video extras)."""
    import importlib

    try:
        importlib.import_module(module)
    except ImportError:
        return False
    return True


@contextmanager
def _stages(total: int, enabled: bool) -> Iterator[Callable[..., None]]:
    """A rich progress bar over the demo's stages; yields ``step(label, advance=True)`` to call as each stage
    starts (``advance=False`` only updates the label, e.g. frames rendered so far)."""
    if not enabled:
        yield lambda label, advance=True: None
        return
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    with Progress(TextColumn("[bold blue]animkit demo"), BarColumn(), TextColumn("{task.completed}/{task.total}"),
                  TextColumn("{task.description}"), TimeElapsedColumn(), transient=False) as prog:
        task = prog.add_task("starting", total=total)
        started = [False]

        def step(label: str, advance: bool = True) -> None:
            if started[0] and advance:
                prog.advance(task)
            started[0] = True
            prog.update(task, description=label)

        yield step
        prog.update(task, completed=total, description="done")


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


def _options(kind: str) -> dict[str, Any]:
    return {"easing": "sine-in-out"} if kind == "eased" else {}


def _key_frames(n_frames: int) -> NDArray[np.int64]:
    k = np.rint(np.asarray(_KEY_U) * (n_frames - 1)).astype(np.int64)
    if np.any(np.diff(k) <= 0):
        # too few frames for five distinct key frames: spread the keys over sub-frame times instead
        return np.asarray(_KEY_U) * (n_frames - 1)  # type: ignore[return-value]
    return k


# ------------------------------------------------------------------------------------------------- keys
def demo_keys(character: Any, duration: float, spline: str = "catmull-rom", key_times: Any = None) -> Any:
    """The demo's keyed :class:`animkit.animation.Clip` for ``character`` (the default humanoid).

    Channels (times in seconds, ``key_times`` default: five keys spread over ``[0, duration]``), made by
    :func:`animkit.animation.bone_channels`: ``bones/<bone>/euler`` (3,) and ``bones/<hinge>/angle`` radians for
    the keyed bones, ``bones/hips/translation`` (3,) (the keyed shift from the rest offset), ``cameras/main/zoom``
    (magnification), ``lights/key/intensity``, ``materials/knob/color`` (linear RGB), and
    ``handles/hand_r/target`` (3,) world-space IK target (from the hand's rest position to the doorknob, a turn
    of the knob, back on the knob).  Every channel uses ``spline`` except the handle path, which uses
    Catmull-Rom when ``spline`` does not interpolate its keys (B-spline): the hand has to reach the knob.
    """
    from ..animation import Channel, Clip, bone_channels
    from ..rig import forward_kinematics

    sk = character.skeleton
    kind = str(spline).lower()
    opts = _options(kind)
    kt = np.asarray(_KEY_U) * duration if key_times is None else np.asarray(key_times, dtype=float)
    chans = []
    pose0 = sk.zero_pose()
    for bone, keys in _body_keys().items():
        vals = np.asarray(keys, dtype=float) * _D
        chans += bone_channels(sk, bone, kt, vals, kind=kind, **opts)
        pose0[sk.index(bone)] = vals[0]
    chans += bone_channels(sk, "hips", kt, None, np.asarray(_HIPS), kind=kind, **opts)
    chans.append(Channel(ZOOM, kt, np.asarray(_ZOOM), kind, **opts))
    chans.append(Channel(LIGHT, kt, np.asarray(_LIGHT), kind, **opts))
    chans.append(Channel(KNOB_COLOR, kt, np.asarray(_KNOB), kind, **opts))
    # the handle path: hand's start position -> above the knob -> knob -> knob turned down -> knob
    tip0 = forward_kinematics(sk, pose0, backend="numpy").tips[sk.index(HAND)]
    knob = np.asarray(DOOR["knob"])
    path = np.array([tip0, 0.45 * tip0 + 0.55 * knob + np.array([0.04, 0.10, 0.06]), knob,
                     knob + np.array([0.0, -0.045, -0.01]),
                     knob])
    hkind = kind if kind in _INTERPOLATING else "catmull-rom"
    chans.append(Channel(TARGET, kt, path, hkind, **_options(hkind)))
    return Clip("demo-keys", duration, chans)


def _arm_chain(sk: Any) -> tuple[Any, tuple[int, ...]]:
    """The right arm (upper arm, forearm, hand) as its own rig rooted at the shoulder joint, for IK."""
    from ..rig import Skeleton

    idx = (sk.index("upper_arm_r"), sk.index("forearm_r"), sk.index(HAND))
    ix = list(idx)
    off = np.array(sk.offsets[ix])
    off[0] = 0.0  # the chain's root sits at the shoulder; its placement comes from the keyed body per frame
    sub = Skeleton.from_arrays(
        [sk.names[i] for i in idx], [-1, 0, 1], off, sk.extents[ix], axes=sk.axes[ix],
        rest_rotations=sk.rest_rotations[ix], joint_kinds=[sk.joint_kinds[i] for i in idx],
        euler_orders=[sk.euler_orders[i] for i in idx], joint_axis=sk.joint_axis[ix], lower=sk.lower[ix],
        upper=sk.upper[ix], radii=sk.radii[ix])
    return sub, idx


def _solve_reach(sk: Any, body: Array, trans: Array, targets: Array, ik_backend: str = "numpy"
                 ) -> tuple[Array, Array, dict[str, Any]]:
    """IK per frame (warm starts) for the right arm; returns the full poses, the hand tips and solver stats."""
    from ..ik import solve
    from ..rig import forward_kinematics

    sub, idx = _arm_chain(sk)
    fk = forward_kinematics(sk, body, trans, backend="numpy")
    ua = idx[0]
    parent = int(sk.parents[ua])
    shift = np.eye(4)
    shift[:3, 3] = sk.offsets[ua]
    world_from_chain = np.asarray(fk.local_from_bone)[:, parent] @ shift  # (F, 4, 4)
    chain_from_world = np.linalg.inv(world_from_chain)
    local_t = np.einsum("fij,fj->fi", chain_from_world[:, :3, :3], targets) + chain_from_world[:, :3, 3]
    poses = np.array(body)
    q = np.asarray(body[0, list(idx)])
    steps = np.zeros(len(targets), dtype=np.int64)
    conv = np.zeros(len(targets), dtype=bool)
    for f in range(len(targets)):  # frame f starts from frame f-1's answer: continuous, no branch flips
        res = solve(sub, {HAND: local_t[f]}, pose=q, method="dls", tol=1e-5, restarts=0, backend=ik_backend)
        q = np.asarray(res.pose)
        poses[f, list(idx)] = q
        steps[f] = int(res.steps)
        conv[f] = bool(res.converged)
    tips = np.asarray(forward_kinematics(sk, poses, trans, backend="numpy").tips, dtype=np.float64)[:, sk.index(HAND)]
    return poses, tips, {"steps": steps, "converged": conv}


# ------------------------------------------------------------------------------------------------- plots
def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_curves(clip: Any, path: str | Path, *, channels: Any = None, title: str = "") -> Path:
    """Keyed curves of ``clip`` with their keys (dots) and first derivatives, one column per channel.

    ``channels``: ``[(path, component or None, label), ...]`` (default: up to six float channels).  Needs
    matplotlib (``viz`` extra).
    """
    plt = _pyplot()
    if channels is None:
        channels = []
        for ch in clip.channels:
            if ch.value_type == "float" and len(channels) < 6:
                channels.append((ch.path, 0 if ch.value_shape else None, ch.path))
    n = len(channels)
    if n == 0:
        raise InvalidInputError("plot_curves needs at least one float channel")
    t = np.linspace(0.0, clip.duration, 400)
    fig, axes = plt.subplots(2, n, figsize=(2.6 * n, 4.4), sharex=True, squeeze=False)
    for j, (p, comp, label) in enumerate(channels):
        ch = clip[p]
        sp = ch.spline
        v = np.asarray(sp(t))
        d = np.asarray(sp(t, nu=1))
        kv = np.asarray(ch.values, dtype=float)
        if comp is not None:
            v, d, kv = v[..., comp], d[..., comp], kv[..., comp]
        ax, ax1 = axes[0, j], axes[1, j]
        ax.plot(t, v, lw=1.6, color="C0")
        ax.plot(ch.times, kv, "o", ms=4, color="C3")
        ax.set_title(label, fontsize=9)
        ax1.plot(t, d, lw=1.2, color="C2")
        ax1.axhline(0.0, color="0.8", lw=0.6)
        for k in ch.times:
            ax.axvline(k, color="0.9", lw=0.6, zorder=0)
            ax1.axvline(k, color="0.9", lw=0.6, zorder=0)
        ax1.set_xlabel("t [s]")
        ax.tick_params(labelsize=7)
        ax1.tick_params(labelsize=7)
    axes[0, 0].set_ylabel("value")
    axes[1, 0].set_ylabel("d/dt")
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    out = Path(path)
    with atomic_write(out, "wb") as fh:
        fig.savefig(fh, dpi=90, format="png")
    plt.close(fig)
    return out


def _write_animation(files: dict[str, Path], out: Path, frames: Any, fps: float, notes: list[str],
                     stem: str = "demo") -> None:
    from ..render import save_animation

    if _has("PIL"):
        files["gif"] = save_animation(out / f"{stem}.gif", frames, fps)[0]
    else:
        seq = out / "frames"
        seq.mkdir(exist_ok=True)
        paths = [write_png(seq / f"frame_{k:04d}.png", fr) for k, fr in enumerate(np.asarray(frames))]
        files["frames"] = paths[0]
        notes.append("GIF skipped (Pillow missing: pip install pillow); wrote a PNG sequence in frames/")
    if _has("imageio_ffmpeg"):
        files["mp4"] = save_animation(out / f"{stem}.mp4", frames, fps)[0]
    else:
        notes.append("MP4 skipped (imageio-ffmpeg missing: pip install 'animkit[video]')")


# ------------------------------------------------------------------------------------------------- the demo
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
        return _run_model(Path(model), out, n_frames, fps_v, wh, progress, backend)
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

    with _stages(9, progress) as step:
        step("character")
        t0 = time.perf_counter()
        ch = default_character()
        sk = ch.skeleton
        timed("character", t0)

        step("keys")
        t0 = time.perf_counter()
        times = frame_times((n_frames - 1) / fps_v, fps_v)  # the one sampling rule: n_frames frames k / fps
        duration = float(times[-1])
        kf = _key_frames(n_frames)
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
        poses, tips, stats = _solve_reach(sk, body, trans, targets)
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
        cam = fit_camera(pts, aspect=wh[0] / wh[1], azimuth=50 * _D, elevation=12 * _D, margin=0.03)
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
        _write_animation(files, out, frames_img, fps_v, notes)
        timed("write animation", t0)

        step("glTF export")
        t0 = time.perf_counter()
        files["glb"], files["clip"] = _export(out, ch, poses, trans, times, fps_v, clip, door, knob, cam)
        timed("glb", t0)

        step("plots")
        t0 = time.perf_counter()
        _weights_png(files, out, ch, wh, backend)
        if _has("matplotlib"):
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


def _export(out: Path, ch: Any, poses: Array, trans: Array, times: Array, fps: float, clip: Any, door: Any,
            knob: Any, cam: Any) -> tuple[Path, Path]:
    """glb (rig + skinned mesh + door and knob with their materials + the camera and key light + the baked
    animation with the keyed zoom, light and knob colour as KHR_animation_pointer tracks) and the clip as JSON."""
    from ..animation import Clip, clip_from_poses, save_clip
    from ..io.gltf import GltfCamera, GltfLight, GltfMaterial, export_glb
    from ..skinning import vertex_normals

    sk = ch.skeleton
    # every frame a key: bones/<b>/euler (ball), .../angle (hinge), bones/hips/translation; the keyed camera
    # zoom (written as the camera's yfov), light intensity and knob colour as they were keyed
    baked = clip_from_poses(sk, times, poses, trans, kind="linear", name="demo")
    keyed = [c for c in clip.channels if c.path in (ZOOM, LIGHT, KNOB_COLOR)]
    baked = Clip("demo", baked.duration, list(baked.channels) + keyed)
    dpos, kpos = np.asarray(door.positions)[0], np.asarray(knob.positions)[0]
    dtri, ktri = np.asarray(door.triangles), np.asarray(knob.triangles)
    meshes = [
        {"name": "humanoid", "positions": ch.positions, "normals": ch.normals, "triangles": ch.triangles,
         "weights": ch.weights, "material": "skin"},
        {"name": "door", "positions": dpos, "normals": vertex_normals(dpos, dtri), "triangles": dtri,
         "material": "door"},
        {"name": "knob", "positions": kpos, "normals": vertex_normals(kpos, ktri), "triangles": ktri,
         "material": "knob"},
    ]
    materials = [GltfMaterial("skin", np.array([0.80, 0.64, 0.52, 1.0])),
                 GltfMaterial("door", np.array([0.55, 0.38, 0.22, 1.0])),
                 GltfMaterial("knob", np.array([*_KNOB[0], 1.0]))]
    # the fitted camera of the render (before its keyed zoom), and the key light shining the way it looks (the
    # renderer's light sits over the camera's shoulder)
    world_from_camera = np.linalg.inv(cam.camera_from_world())
    camera = GltfCamera("main", yfov=float(cam.fov_y), znear=float(cam.near), zfar=float(cam.far))
    light = GltfLight("key", "directional", intensity=1.0)
    glb = out / "demo.glb"
    export_glb(glb, sk, meshes, [baked], fps=fps, materials=materials, cameras=[(camera, world_from_camera)],
               lights=[(light, world_from_camera)])
    cpath = out / "demo_keys.clip.json"
    save_clip(clip, cpath)
    return glb, cpath


def _label(path: str) -> str:
    """A plot label for a channel path: ``"<name> <property>"`` for the grammar's paths."""
    cp = parse_path(path, strict=False)
    return path if cp is None else f"{cp.name} {cp.prop}"


def _weights_png(files: dict[str, Path], out: Path, ch: Any, wh: tuple[int, int], backend: str) -> None:
    """The capsule weights of :data:`HEAT_BONE` as a heat map on the bind-pose mesh (blue 0 -> red 1)."""
    from ..render import Mesh, fit_camera, render_frames

    w = ch.bone_weights(HEAT_BONE)
    try:
        from ..skinning import weight_colors

        colors = np.asarray(weight_colors(w))
    except (ImportError, MissingDependencyError):  # pragma: no cover - skinning ships with animkit
        from ..render import heat_colors

        colors = heat_colors(w)
    sk = ch.skeleton
    from ..rig import forward_kinematics

    fk = forward_kinematics(sk, sk.zero_pose(), backend="numpy")
    j = sk.index(HEAT_BONE)
    # frame the upper body around the bone, from the front-left
    sel = np.linalg.norm(ch.positions - 0.5 * (fk.positions[j] + fk.tips[j]), axis=1) < 0.55
    cam = fit_camera(ch.positions[sel], aspect=wh[0] / wh[1], azimuth=25 * _D, elevation=10 * _D, margin=0.02)
    img = render_frames(Mesh(ch.positions, ch.triangles, colors), camera=cam, size=wh, backend=backend,
                        ambient=0.55, grid=False)
    files["weights"] = write_png(out / f"weights_{HEAT_BONE}.png", np.asarray(img[0]))


# ------------------------------------------------------------------------------------------------- --model
def _run_model(path: Path, out: Path, n_frames: int, fps: float, wh: tuple[int, int], progress: bool,
               backend: str) -> DemoResult:
    """The demo on a user's glTF or BVH file: render its animation, plot its curves, glb, summary."""
    from .. import load
    from ..cli.render_cmd import load_drawables
    from ..render import render_frames

    if not path.exists():
        raise FileNotFoundError(2, "No such file", str(path))
    timings: dict[str, float] = {}
    notes: list[str] = []
    files: dict[str, Path] = {}
    t_all = time.perf_counter()
    with _stages(5, progress) as step:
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
        _write_animation(files, out, frames_img, fps, notes)
        timings["write animation"] = time.perf_counter() - t0

        step("glb / plots")
        t0 = time.perf_counter()
        if scene.format == "bvh":
            from ..io.gltf import save_scene

            files["glb"] = out / f"{path.stem}.glb"
            save_scene(files["glb"], scene)
        if scene.clips and _has("matplotlib"):
            clip = scene.clips[0]
            chans = [(c.path, 0 if c.value_shape else None, _label(c.path)) for c in clip.channels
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
