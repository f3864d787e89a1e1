"""``animkit info FILE`` (hierarchy, channels, frames, duration) and ``animkit bake FILE --out OUT.npz``.

``bake`` on a BVH file writes (``np.savez``, atomically):

* ``joint_names[J]`` -- hierarchy order as in the file, End Sites excluded;
* ``joint_parents[J]`` -- parent index, -1 for roots;
* ``frames[F]`` -- 0-based frame indices; ``times[F]`` -- seconds (``frame * frame_time``);
* ``joint_world[F, J, 4, 4]`` -- row-major, translation in ``[..., :3, 3]``, file units and axes;
* ``end_names[E]`` -- ``"<parent joint>_End"`` per End Site; ``end_world[F, E, 4, 4]``.

On ``.gltf`` / ``.glb`` it calls :func:`animkit.io.gltf.bake_to_npz` (options ``--animation``, ``--times``,
``--fps``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import click
import numpy as np

from ..errors import AnimkitError, InvalidInputError

_GLTF = (".gltf", ".glb")
_PROGRESS_BYTES = 2 << 20  # files above this size get a progress bar


def _parse_int_list(text: str, what: str) -> list[int]:
    out = []
    for part in text.split(","):
        part = part.strip()
        if not part:
            continue
        try:
            v = int(part)
        except ValueError:
            raise InvalidInputError(f"{what}: {part!r} is not an integer") from None
        if abs(v) > 2**62:
            raise InvalidInputError(f"{what}: {part!r} is out of range")
        out.append(v)
    if not out:
        raise InvalidInputError(f"{what} is empty")
    return out


def _parse_float_list(text: str, what: str) -> list[float]:
    out = []
    for part in text.split(","):
        part = part.strip()
        if not part:
            continue
        try:
            out.append(float(part))
        except ValueError:
            raise InvalidInputError(f"{what}: {part!r} is not a number") from None
    if not out:
        raise InvalidInputError(f"{what} is empty")
    return out


def select_frames(n_frames: int, frames: str | None, start: int | None, end: int | None, step: int | None) -> np.ndarray:
    """Frame indices from ``--frames a,b,c`` or ``--start S --end E --step K`` (E inclusive; default all)."""
    if frames is not None and (start is not None or end is not None or step is not None):
        raise InvalidInputError("use either --frames or --start/--end/--step, not both")
    if n_frames == 0:
        raise InvalidInputError("the file has no frames to bake")
    if frames is not None:
        idx = np.array(_parse_int_list(frames, "--frames"), dtype=np.int64)
        bad = idx[(idx < 0) | (idx >= n_frames)]
        if bad.size:
            raise InvalidInputError(f"--frames: frame {int(bad[0])} is outside 0..{n_frames - 1}")
        return idx
    s = 0 if start is None else start
    e = n_frames - 1 if end is None else end
    k = 1 if step is None else step
    if k < 1:
        raise InvalidInputError(f"--step must be >= 1, got {k}")
    if not 0 <= s < n_frames:
        raise InvalidInputError(f"--start {s} is outside 0..{n_frames - 1}")
    if not 0 <= e < n_frames:
        raise InvalidInputError(f"--end {e} is outside 0..{n_frames - 1}")
    if e < s:
        raise InvalidInputError(f"--end {e} is before --start {s}")
    return np.arange(s, e + 1, k, dtype=np.int64)


def bake_bvh(path: str | Path, out: str | Path, frames_idx: Any = None, *, position_mode: str = "add",
             progress: Any = None) -> dict[str, np.ndarray]:
    """Bake a BVH file's joint and End Site transforms to ``out`` (.npz; keys in the module docstring).

    ``frames_idx`` selects 0-based frames (default all); ``progress`` is an optional ``callable(done, total)``
    called during forward kinematics.  Returns the arrays written.
    """
    from ..io.bvh import read_bvh

    d = read_bvh(path, position_mode=position_mode)
    n = d.motion.n_frames
    idx = np.arange(n) if frames_idx is None else np.asarray(frames_idx, dtype=np.int64)
    if idx.size and (idx.min() < 0 or idx.max() >= n):
        raise InvalidInputError(f"frames must lie in 0..{n - 1}")
    return _bake_data(d, Path(out), idx, progress)


def _print_tree(skel: Any, channels: Any = None, end_names: Any = None, end_parents: Any = None) -> None:
    depth = skel.depths
    ends: dict[int, list[str]] = {}
    if end_names is not None:
        for n, p in zip(end_names, end_parents):
            ends.setdefault(int(p), []).append(n)
    cap = 24
    for j in range(skel.n_bones):
        d = int(depth[j])
        ind = "  " * min(d, cap) + (f"[{d}] " if d > cap else "")
        info = skel.joint_kinds[j]
        if channels is not None:
            ch = channels[j]
            info += f", {len(ch)} ch: {' '.join(ch)}" if ch else ", 0 ch"
        else:
            if skel.joint_kinds[j] == "ball":
                info += f" ({skel.euler_orders[j]})"
            lim = [f"{'xyz'[k]}[{np.degrees(skel.lower[j, k]):.0f},{np.degrees(skel.upper[j, k]):.0f}]"
                   for k in range(3) if np.isfinite(skel.lower[j, k]) or np.isfinite(skel.upper[j, k])]
            if lim:
                info += " limits " + " ".join(lim)
        off = np.asarray(skel.offsets[j])
        click.echo(f"{ind}{skel.names[j]}  [{info}]  offset ({off[0]:.4g}, {off[1]:.4g}, {off[2]:.4g})")
        for e in ends.get(j, []):
            click.echo("  " * min(d + 1, cap) + f"{e}  [end site]")


@click.command("info")
@click.argument("file", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--no-tree", is_flag=True, help="Only the summary, not every joint.")
def info(file: Path, no_tree: bool) -> None:
    """Print the hierarchy (names, kinds, channels), frame count and duration of FILE (.bvh, .json, .gltf, .glb)."""
    suffix = file.suffix.lower()
    if not file.exists():
        raise FileNotFoundError(2, "No such file", str(file))
    if suffix == ".bvh":
        from ..io.bvh import read_bvh

        d = read_bvh(file)
        sk, m = d.skeleton, d.motion
        click.echo(f"{file}: BVH, {sk.n_bones} joints ({len(sk.roots)} root(s)), {len(d.end_sites)} end sites, "
                   f"{d.n_channels} channels")
        orders = sorted(set(sk.euler_orders[j] for j in range(sk.n_bones) if sk.dof_mask[j].any()))
        click.echo(f"rotation orders: {', '.join(orders) or '-'}; max depth {int(sk.depths.max()) if sk.n_bones else 0}")
        click.echo(f"frames: {m.n_frames}, frame time {m.frame_time:g} s ({m.fps:.6g} fps), "
                   f"duration {m.duration:.4f} s")
        if not no_tree:
            _print_tree(sk, d.channels, d.end_names, d.end_parents)
        return
    from .. import load

    scene = load(file)
    click.echo(f"{file}: {scene.format}, {len(scene.skeletons)} skeleton(s), {len(scene.clips)} clip(s), "
               f"{len(scene.meshes)} mesh(es)")
    for k, sk in enumerate(scene.skeletons):
        click.echo(f"skeleton {k}: {sk.n_bones} joints, {len(sk.roots)} root(s), {sk.n_dofs} DoFs")
        if not no_tree:
            _print_tree(sk)
    for c in scene.clips:
        n_ch = len(getattr(c, "channels", ()))
        click.echo(f"clip {getattr(c, 'name', '?')!r}: duration {float(getattr(c, 'duration', 0.0)):.4f} s, "
                   f"{n_ch} channels")


@click.command("bake")
@click.argument("file", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--out", "out", required=True, type=click.Path(dir_okay=False, path_type=Path),
              help="Output .npz file (written atomically).")
@click.option("--frames", default=None, help="BVH: comma-separated 0-based frame indices, e.g. 0,10,20.")
@click.option("--start", type=int, default=None, help="BVH: first frame (default 0).")
@click.option("--end", type=int, default=None, help="BVH: last frame, inclusive (default the last).")
@click.option("--step", type=int, default=None, help="BVH: frame step (default 1).")
@click.option("--position-mode", type=click.Choice(["add", "replace"]), default="add", show_default=True,
              help="BVH: position channels add to OFFSET or replace it.")
@click.option("--animation", default=None, help="glTF: animation index or name (default the first).")
@click.option("--times", default=None, help="glTF: comma-separated sample times in seconds.")
@click.option("--fps", type=float, default=None, help="glTF: sample rate from 0 to the end of the animation.")
@click.option("--quiet", is_flag=True, help="No progress bar.")
def bake(file: Path, out: Path, frames: str | None, start: int | None, end: int | None, step: int | None,
         position_mode: str, animation: str | None, times: str | None, fps: float | None, quiet: bool) -> None:
    """Bake world transforms of every joint (and BVH End Site) of FILE to OUT.npz.

    BVH keys: joint_names, joint_parents, frames, times, joint_world[F,J,4,4], end_names, end_world[F,E,4,4]
    (row-major, translation in [..., :3, 3], file units).  glTF: see animkit.io.gltf.bake_to_npz.
    """
    if not file.exists():
        raise FileNotFoundError(2, "No such file", str(file))
    if not out.resolve().parent.is_dir():
        raise InvalidInputError(f"--out: output folder {str(out.parent)!r} does not exist")
    from .._fileio import resolve_output

    resolve_output(out)  # a device node, FIFO or folder is refused now, not after the work
    suffix = file.suffix.lower()
    if suffix in _GLTF:
        if frames is not None or start is not None or end is not None or step is not None:
            raise InvalidInputError("--frames/--start/--end/--step are for BVH; use --times or --fps for glTF")
        try:
            from ..io import gltf as gltf_mod
        except ImportError as err:
            raise AnimkitError(f"glTF baking is not available: {err}") from err
        fn = getattr(gltf_mod, "bake_to_npz", None)
        if fn is None:
            raise AnimkitError("glTF baking is not available: animkit.io.gltf.bake_to_npz is missing")
        anim: int | str | None = animation
        if animation is not None and animation.strip().lstrip("-").isdigit():
            anim = int(animation)
        t = None if times is None else np.array(_parse_float_list(times, "--times"))
        res = fn(file, out, animation=anim, times=t, fps=fps)
        if not quiet:
            n = len(res.get("times", [])) if isinstance(res, dict) else "?"
            click.echo(f"wrote {out} ({n} samples)")
        return
    if suffix != ".bvh":
        raise InvalidInputError(f"bake reads .bvh, .gltf or .glb files, got {file.name!r}")
    if animation is not None or times is not None or fps is not None:
        raise InvalidInputError("--animation/--times/--fps are for glTF; use --frames or --start/--end/--step")
    from ..io.bvh import read_bvh

    # frame count first (cheap header pass is not possible without reading; read once, select, then bake)
    big = file.stat().st_size > _PROGRESS_BYTES
    if quiet or not big:
        d = read_bvh(file, position_mode=position_mode)
        idx = select_frames(d.motion.n_frames, frames, start, end, step)
        res = _bake_data(d, out, idx, None)
    else:
        from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

        with Progress(TextColumn("{task.description}"), BarColumn(), TextColumn("{task.completed}/{task.total}"),
                      TimeRemainingColumn(), transient=True) as bar:
            tr = bar.add_task("reading frames", total=None)
            d = read_bvh(file, position_mode=position_mode,
                         progress=lambda done, tot: bar.update(tr, completed=done, total=tot))
            idx = select_frames(d.motion.n_frames, frames, start, end, step)
            tf = bar.add_task("forward kinematics", total=len(idx))
            res = _bake_data(d, out, idx, lambda done, tot: bar.update(tf, completed=done, total=tot))
    if not quiet:
        click.echo(f"wrote {out}: {len(res['frames'])} frames x {len(res['joint_names'])} joints, "
                   f"{len(res['end_names'])} end sites")


def _bake_data(data: Any, out: Path, idx: np.ndarray, progress: Any, chunk: int = 8192) -> dict[str, np.ndarray]:
    from .._fileio import atomic_write
    from ..rig.fk import forward_kinematics

    m = data.motion
    sk = data.skeleton
    F, J = len(idx), sk.n_bones
    E = len(data.end_sites)
    joint_world = np.empty((F, J, 4, 4))
    end_world = np.empty((F, E, 4, 4))
    ep = data.end_parents
    eo = data.end_offsets
    for a in range(0, F, chunk):
        sel = idx[a:a + chunk]
        t = None if m.translations is None else m.translations[sel]
        w = forward_kinematics(sk, m.rotations[sel], t).local_from_bone
        joint_world[a:a + len(sel)] = w
        if E:
            ew = w[:, ep]  # a copy (fancy indexing); End Sites rotate with their parent
            ew[..., :3, 3] = np.einsum("fejk,ek->fej", ew[..., :3, :3], eo) + ew[..., :3, 3]
            end_world[a:a + len(sel)] = ew
        if progress is not None:
            progress(min(F, a + chunk), F)
    result = {
        "joint_names": np.array(sk.names, dtype=str),
        "joint_parents": np.asarray(sk.parents, dtype=np.int64),
        "frames": idx,
        "times": idx * m.frame_time,
        "joint_world": joint_world,
        "end_names": np.array(data.end_names, dtype=str).reshape(E),
        "end_world": end_world,
    }
    with atomic_write(out, "wb") as fh:
        np.savez(fh, **result)
    return result
