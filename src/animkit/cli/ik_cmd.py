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

import math
from pathlib import Path
from typing import Any

import click

from ..errors import InvalidInputError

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


@click.command("ik")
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
    from ..io.posefile import frame_pose, read_pose_file, write_ik_result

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
    start = start_t = None
    if pose_file is not None:
        start, start_t = read_pose_file(pose_file, skel)
    if frame is not None:
        if pose_file is not None:
            raise InvalidInputError("give either --pose or --frame, not both")
        start, start_t = frame_pose(scene, frame)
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
    active = ikmod.chain_mask(skel, list(spec), chain_root=chain_root, pins=pins)
    res = ikmod.solve(skel, spec, start, method=method, translations=start_t, tol=tol, active=active, **opts)
    write_ik_result(out, scene, res, method=method, name=rig_file.stem)
    click.echo(f"loss {float(res.loss):.6g}  steps {int(res.steps)}  status {res.status.name}  "
               f"error {float(res.error):.3g}")
