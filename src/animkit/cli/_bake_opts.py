"""The bake options shared by ``animkit bake`` and ``animkit batch`` (click decorators -> :class:`BakeOptions`)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import click

from ..errors import InvalidInputError

ROTATION_CHOICES = ("quat", "6d", "axis-angle", "matrix")
FACE_CHOICES = ("+x", "-x", "+y", "-y", "+z", "-z")


def parse_int_list(text: str, what: str) -> list[int]:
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


def parse_float_list(text: str, what: str) -> list[float]:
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


_OPTIONS: list[Callable[[Any], Any]] = [
    click.option("--matrices", is_flag=True,
                 help="The pre-schema layout: joint_world[F,J,4,4] + end_world (BVH), node_world + vertices (glTF)."),
    click.option("--positions/--no-positions", default=True, show_default=True,
                 help="positions[F,J,3]: world positions of the joints."),
    click.option("--rotations", type=click.Choice(ROTATION_CHOICES), default=None,
                 help="rotations[F,J,...] as quat (xyzw), 6d (Zhou et al. 2019), axis-angle or matrix."),
    click.option("--rotation-space", type=click.Choice(["local", "world"]), default="local", show_default=True,
                 help="Rotations relative to the parent joint or to the world."),
    click.option("--root-translation", is_flag=True, help="root_translation[F,3]: the root's world position."),
    click.option("--velocities", is_flag=True, help="velocities[F,J,3]: d positions / dt (units per second)."),
    click.option("--foot-contacts", is_flag=True,
                 help="foot_contacts[F,K], heel_contacts, toe_contacts (bool) per foot (animkit.cleanup's detector)."),
    click.option("--feet-joints", default=None,
                 help="With --foot-contacts: ankle joints, e.g. LeftFoot,RightFoot (ankle:toe), when not found by name."),
    click.option("--end-sites", is_flag=True, help="end_positions[F,E,3] of the BVH End Sites."),
    click.option("--fps", type=float, default=None,
                 help="Resample to this rate (rotations by slerp); glTF default 30."),
    click.option("--scale", type=float, default=None, help="Multiply every length by this factor."),
    click.option("--to-meters", is_flag=True,
                 help="Scale to metres (CMU factor 0.056444, or the unit a human rest height fits)."),
    click.option("--up", type=click.Choice(["y", "z"]), default=None, help="Up axis of the output."),
    click.option("--source-up", type=click.Choice(["y", "z"]), default="y", show_default=True,
                 help="Up axis of the files."),
    click.option("--root-relative", is_flag=True, help="Positions relative to the root in each frame."),
    click.option("--face", type=click.Choice(FACE_CHOICES), default=None,
                 help="Turn the clip so that the first frame faces this way (e.g. +z)."),
    click.option("--float32/--float64", "float32", default=True, show_default=True, help="Float arrays' dtype."),
    click.option("--compress", is_flag=True, help="Zip-deflate the .npz."),
    click.option("--frames", default=None, help="BVH: comma-separated 0-based frame indices, e.g. 0,10,20."),
    click.option("--start", type=int, default=None, help="BVH: first frame (default 0)."),
    click.option("--end", type=int, default=None, help="BVH: last frame, inclusive (default the last)."),
    click.option("--step", type=int, default=None, help="BVH: frame step (default 1)."),
    click.option("--position-mode", type=click.Choice(["add", "replace"]), default="add", show_default=True,
                 help="BVH: position channels add to OFFSET or replace it."),
    click.option("--animation", default=None, help="glTF: animation index or name (default the first)."),
    click.option("--times", default=None, help="glTF with --matrices: comma-separated sample times in seconds."),
]

OPTION_NAMES = ("matrices", "positions", "rotations", "rotation_space", "root_translation", "velocities",
                "foot_contacts", "feet_joints", "end_sites", "fps", "scale", "to_meters", "up", "source_up", "root_relative", "face",
                "float32", "compress", "frames", "start", "end", "step", "position_mode", "animation", "times")


def bake_options(fn: Callable[..., Any]) -> Callable[..., Any]:
    """Add every bake option to a click command (the keyword names of :data:`OPTION_NAMES`)."""
    for opt in reversed(_OPTIONS):
        fn = opt(fn)
    return fn


def options_from_cli(kw: dict[str, Any]) -> Any:
    """Pop the bake options out of a command's keywords into a checked :class:`animkit.io.bake.BakeOptions`."""
    from ..io.bake import BakeOptions

    v = {k: kw.pop(k) for k in OPTION_NAMES}
    anim: int | str | None = v["animation"]
    if isinstance(anim, str) and anim.strip().lstrip("-").isdigit():
        anim = int(anim)
    return BakeOptions(
        positions=v["positions"], rotations=v["rotations"], rotation_space=v["rotation_space"],
        root_translation=v["root_translation"], velocities=v["velocities"], foot_contacts=v["foot_contacts"],
        feet_joints=v["feet_joints"], end_sites=v["end_sites"], fps=v["fps"], scale=v["scale"], to_meters=v["to_meters"], up=v["up"],
        source_up=v["source_up"], root_relative=v["root_relative"], face=v["face"],
        dtype="float32" if v["float32"] else "float64", compress=v["compress"], matrices=v["matrices"],
        frames=None if v["frames"] is None else tuple(parse_int_list(v["frames"], "--frames")),
        start=v["start"], end=v["end"], step=v["step"],
        times=None if v["times"] is None else tuple(parse_float_list(v["times"], "--times")),
        animation=anim, position_mode=v["position_mode"],
    ).check()
