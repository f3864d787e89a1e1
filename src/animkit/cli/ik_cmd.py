"""``animkit ik RIG_FILE --handle BONE=x,y,z [...] --out RESULT.json``: solve inverse kinematics from the shell.

RIG_FILE is anything :func:`animkit.load` reads (JSON rig, BVH, glTF).  Each ``--handle`` pulls the TIP of a bone to
a point in the rig's local space (``BONE=x,y,z``, optionally ``BONE=x,y,z@weight``).  ``--pose START.json`` gives
the start pose as ``{"pose": {"BONE": [x, y, z]}}`` (or the bare mapping), degrees for rotations, one value for
hinges and pistons (pistons in length units), plus free-root ``"translations"`` if given; the output of this
command is a valid start pose.

``--frame N`` starts from frame N of the file's motion (BVH frames; glTF: the first clip at N / 30 s) instead.
``--chain-root BONE`` lets only the bones from BONE down to the handles' bones move, ``--pin BONE`` (repeatable)
holds a bone at its start values (both through ``animkit.ik.solve(..., active=mask)``); ``--tau`` and
``--threshold`` set the gradient method's step size and stopping threshold.

``--out`` ``.json`` writes ``{"pose": {...}, "tips": {"BONE": [x, y, z]}, "loss", "steps", "status", "error",
"method"}`` (plus ``"translations"`` for free roots); ``.glb`` / ``.bvh`` writes the posed rig with the io writers
(a glTF character keeps its mesh, materials and everything else: its joints are set to the pose,
:func:`animkit.io.gltf.posed_document`).  Every file is written atomically.  The command prints loss, steps and
status.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import click
import numpy as np

from ..errors import InputFileError, InvalidInputError
from .splines_cmd import OneLineUsageCommand

_MAX_STEPS = 1_000_000


def _parse_handle(text: str) -> tuple[str, list[float], float]:
    if "=" not in text:
        raise InvalidInputError(f"--handle {text!r}: expected BONE=x,y,z (optionally @weight)")
    bone, _, rest = text.rpartition("=")
    bone = bone.strip()
    weight = 1.0
    if "@" in rest:
        rest, _, w = rest.partition("@")
        try:
            weight = float(w)
        except ValueError:
            raise InvalidInputError(f"--handle {text!r}: weight {w!r} is not a number") from None
    if not bone:
        raise InvalidInputError(f"--handle {text!r}: the bone name before '=' is empty")
    parts = rest.replace(" ", "").split(",")
    if any(not p for p in parts):
        raise InvalidInputError(f"--handle {text!r}: empty number in the target (expected x,y,z)")
    try:
        xyz = [float(p) for p in parts]
    except ValueError:
        raise InvalidInputError(f"--handle {text!r}: target must be three numbers x,y,z") from None
    if len(xyz) != 3:
        raise InvalidInputError(f"--handle {text!r}: expected BONE=x,y,z, got {len(xyz)} number(s)")
    if not all(math.isfinite(v) for v in xyz) or not math.isfinite(weight):
        raise InvalidInputError(f"--handle {text!r}: target and weight must be finite")
    return bone, xyz, weight


def _is_angle(skel: Any, j: int) -> bool:
    return str(skel.joint_kinds[j]) != "piston"


def pose_to_json(skel: Any, pose: np.ndarray) -> dict[str, list[float]]:
    """Pose (J, 3) radians -> {bone: [x, y, z] degrees} (hinge: [deg], piston: [length]; fixed joints left out)."""
    out: dict[str, list[float]] = {}
    for j, name in enumerate(skel.names):
        kind = str(skel.joint_kinds[j])
        if kind == "fixed":
            continue
        vals = pose[j, :1] if kind in ("hinge", "piston") else pose[j]
        vals = np.rad2deg(vals) if _is_angle(skel, j) else vals
        out[name] = [float(v) for v in vals]
    return out


def pose_from_json(skel: Any, doc: Any, path: str) -> np.ndarray:
    """Inverse of :func:`pose_to_json`; unknown bones and bad values raise :class:`InputFileError`."""
    data = doc.get("pose", doc) if isinstance(doc, dict) else None
    if not isinstance(data, dict):
        raise InputFileError("expected an object {\"pose\": {BONE: [x, y, z]}}", path, pointer="")
    pose = np.zeros((skel.n_bones, 3))
    names = list(skel.names)
    for bone, vals in data.items():
        ptr = f"/pose/{bone}" if "pose" in doc else f"/{bone}"
        if bone not in names:
            raise InputFileError(f"unknown bone {bone!r}", path, pointer=ptr)
        j = names.index(bone)
        if not isinstance(vals, list) or not all(isinstance(v, (int, float)) and not isinstance(v, bool)
                                                 for v in vals):
            raise InputFileError("expected a list of numbers", path, pointer=ptr)
        arr = np.asarray(vals, dtype=float)
        want = 1 if str(skel.joint_kinds[j]) in ("hinge", "piston") else 3
        if arr.shape not in ((want,), (3,)) or not np.isfinite(arr).all():
            raise InputFileError(f"expected {want} finite number(s), got {vals!r}", path, pointer=ptr)
        pose[j, : arr.shape[0]] = np.deg2rad(arr) if _is_angle(skel, j) else arr
    return pose


def translations_from_json(skel: Any, doc: Any, path: str) -> np.ndarray | None:
    """Free-root start translations from a result file's ``"translations": {BONE: [x, y, z]}`` (None if absent)."""
    data = doc.get("translations") if isinstance(doc, dict) else None
    if data is None:
        return None
    if not isinstance(data, dict):
        raise InputFileError("expected an object {BONE: [x, y, z]}", path, pointer="/translations")
    names = list(skel.names)
    out = np.zeros((skel.n_bones, 3))
    for bone, vals in data.items():
        ptr = f"/translations/{bone}"
        if bone not in names:
            raise InputFileError(f"unknown bone {bone!r}", path, pointer=ptr)
        j = names.index(bone)
        if str(skel.joint_kinds[j]) != "free":
            raise InputFileError(f"bone {bone!r} is a {skel.joint_kinds[j]} joint; only free roots translate",
                                 path, pointer=ptr)
        ok = isinstance(vals, list) and len(vals) == 3 and all(
            isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in vals)
        if not ok:
            raise InputFileError(f"expected 3 finite numbers, got {vals!r}", path, pointer=ptr)
        out[j] = vals
    return out


def _frame_pose(scene: Any, frame: int) -> tuple[np.ndarray, np.ndarray | None]:
    """Pose and translations (J, 3) of frame ``frame`` of a scene's motion (BVH) or first clip (at frame / 30 s)."""
    from ..animation import frame_times, sample_pose

    skel = scene.skeleton
    if scene.motion is not None:
        m = scene.motion
        if not 0 <= frame < m.n_frames:
            raise InvalidInputError(f"--frame {frame} is outside 0..{m.n_frames - 1}")
        return np.asarray(m.rotations[frame]), None if m.translations is None else np.asarray(m.translations[frame])
    if not scene.clips:
        raise InvalidInputError("--frame needs a file with a motion or an animation")
    clip = scene.clips[0]
    t = frame_times(clip.duration, 30.0)
    if not 0 <= frame < t.size:
        raise InvalidInputError(f"--frame {frame} is outside 0..{t.size - 1} (the first clip at 30 fps)")
    pose, tr = sample_pose(clip, skel, t[frame], strict=False)
    return np.asarray(pose), np.asarray(tr)


def _active_mask(skel: Any, handle_bones: list[str], chain_root: str | None, pins: tuple[str, ...]
                 ) -> np.ndarray | None:
    """The bones IK may move: from ``chain_root`` down to the handles' bones, minus the pinned ones."""
    if chain_root is None and not pins:
        return None
    names = list(skel.names)
    for b in (*([chain_root] if chain_root else []), *pins):
        if b not in names:
            raise InvalidInputError(f"no bone {b!r} in the rig (bones: {', '.join(names[:12])})")
    active = np.ones(skel.n_bones, dtype=bool)
    if chain_root is not None:
        root = names.index(chain_root)
        active[:] = False
        for hb in handle_bones:
            chain = list(reversed(skel.chain(hb)))  # root .. bone
            if root not in chain:
                raise InvalidInputError(f"--chain-root {chain_root!r} is not above handle bone {hb!r}")
            for j in chain[chain.index(root):]:
                active[j] = True
    for b in pins:
        active[names.index(b)] = False
    return active


@click.command("ik", cls=OneLineUsageCommand)
@click.argument("rig_file", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--handle", "handles", multiple=True, required=True,
              help="BONE=x,y,z[@weight]: pull the tip of BONE to (x, y, z) in rig space (repeatable).")
@click.option("--method", type=click.Choice(["dls", "gradient", "ccd", "fabrik"]), default="dls",
              show_default=True, help="Solver.")
@click.option("--pose", "pose_file", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Start pose JSON ({\"pose\": {BONE: [x, y, z] degrees}}).")
@click.option("--steps", type=int, default=None, help="Step budget (solver default if omitted).")
@click.option("--tol", type=float, default=None, help="Position tolerance in rig units (default 1e-6 x rig size).")
@click.option("--frame", type=int, default=None, help="Start from this frame of the file's motion (0-based).")
@click.option("--chain-root", "chain_root", default=None, metavar="BONE",
              help="Move only the bones from BONE down to the handles' bones.")
@click.option("--pin", "pins", multiple=True, metavar="BONE", help="Hold BONE at its start values (repeatable).")
@click.option("--tau", type=float, default=None, help="Gradient method: step size.")
@click.option("--threshold", type=float, default=None, help="Gradient method: stop when the loss falls below it.")
@click.option("--out", "out", type=click.Path(dir_okay=False, path_type=Path), required=True,
              help="RESULT.json, or .glb / .bvh for the posed rig.")
def ik(rig_file: Path, handles: tuple[str, ...], method: str, pose_file: Path | None, steps: int | None,
       tol: float | None, frame: int | None, chain_root: str | None, pins: tuple[str, ...], tau: float | None,
       threshold: float | None, out: Path) -> None:
    """Solve IK on RIG_FILE for the given handles and write the result."""
    import animkit

    from .. import ik as ikmod
    from .._fileio import atomic_write

    suffix = out.suffix.lower()
    if suffix not in (".json", ".glb", ".bvh"):
        raise InvalidInputError(f"--out must end in .json, .glb or .bvh, got {out.name!r}")
    if not out.resolve().parent.is_dir():
        raise InvalidInputError(f"--out: output folder {str(out.parent)!r} does not exist")
    if steps is not None and not 0 <= steps <= _MAX_STEPS:
        raise InvalidInputError(f"--steps must be in 0..{_MAX_STEPS}, got {steps}")
    scene = animkit.load(rig_file)
    skel = scene.skeleton
    spec: dict[str, Any] = {}
    for text in handles:
        bone, xyz, w = _parse_handle(text)
        if bone in spec:
            raise InvalidInputError(f"--handle: bone {bone!r} given twice")
        if bone not in skel.names:
            raise InvalidInputError(f"--handle {text!r}: no bone {bone!r} in {rig_file.name} "
                                    f"(bones: {', '.join(list(skel.names)[:12])})")
        spec[bone] = {"target": xyz, "weight": w}
    start = None
    start_t = None
    if pose_file is not None:
        try:
            doc = json.loads(Path(pose_file).read_text(encoding="utf-8"))
        except json.JSONDecodeError as err:
            raise InputFileError(err.msg, pose_file, err.lineno, err.colno) from err
        start = pose_from_json(skel, doc, str(pose_file))
        start_t = translations_from_json(skel, doc, str(pose_file))
    if frame is not None:
        if pose_file is not None:
            raise InvalidInputError("give either --pose or --frame, not both")
        start, start_t = _frame_pose(scene, frame)
    opts: dict[str, Any] = {}
    if steps is not None:
        opts["steps"] = steps
    for key, val in (("tau", tau), ("threshold", threshold)):
        if val is not None:
            if method != "gradient":
                raise InvalidInputError(f"--{key} is an option of --method gradient, not {method}")
            if not (math.isfinite(val) and val > 0):
                raise InvalidInputError(f"--{key} must be a positive number, got {val!r}")
            opts[key] = val
    active = _active_mask(skel, list(spec), chain_root, pins)
    res = ikmod.solve(skel, spec, start, method=method, translations=start_t, tol=tol, active=active, **opts)
    if suffix == ".json":
        doc_out: dict[str, Any] = {
            "pose": pose_to_json(skel, res.pose),
            "tips": {n: [float(v) for v in res.tips[j]] for j, n in enumerate(skel.names)},
            "loss": float(res.loss), "steps": int(res.steps), "status": res.status.name,
            "error": float(res.error), "method": method,
        }
        if res.translations is not None:
            doc_out["translations"] = {skel.names[j]: [float(v) for v in res.translations[j]]
                                       for j in range(skel.n_bones) if skel.joint_kinds[j] == "free"}
        with atomic_write(out, "w") as fh:
            json.dump(doc_out, fh, indent=1)
            fh.write("\n")
    elif suffix == ".bvh":
        from ..io.bvh import write_bvh
        from ..rig.motion import Motion

        write_bvh(out, Motion.from_arrays(skel, res.pose[None], None if res.translations is None
                                          else res.translations[None], name=rig_file.stem))
    elif scene.format == "gltf":
        from ..io.gltf import posed_document, save_glb

        # the character itself (mesh, materials, ...) with its joints set to the solved pose
        save_glb(out, posed_document(scene, res.pose, res.translations))
    else:
        from ..animation import clip_from_poses
        from ..io.gltf import export_glb

        # the solved pose held for one frame: bones/<b>/euler, .../angle, .../length (the binding's channels)
        tr = None if res.translations is None else np.stack([res.translations, res.translations])
        clip = clip_from_poses(skel, [0.0, 1.0 / 30.0], np.stack([res.pose, res.pose]), tr, name="ik")
        export_glb(out, skel, clips=[clip], name=rig_file.stem)
    click.echo(f"loss {float(res.loss):.6g}  steps {int(res.steps)}  status {res.status.name}  "
               f"error {float(res.error):.3g}")
