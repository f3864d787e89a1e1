"""Units and up axis of whole files: a Motion or a glTF document in metres (or scaled) and Y-up.

The conversions behind ``--scale F``, ``--to-meters`` and ``--up y|z`` of ``animkit convert``, ``render`` and
``retarget``:
``up`` names the *source's* up axis (BVH and glTF are Y-up by convention; a Z-up export says ``--up z``), and the
result is Y-up, as both formats expect.  ``--to-meters`` takes the factor from the rest height
(:func:`animkit.rig.units.meters_per_unit`: CMU's own factor for CMU skeletons, else the one of m, cm, mm, inch,
ft in which the skeleton stands 1.0 to 2.5 m tall), except for glTF, which is in metres by the spec (factor 1, as
``animkit bake --to-meters`` does: pass ``meters_per_unit=1.0``).
"""

from __future__ import annotations

from typing import Any

from ..errors import InvalidInputError
from ..rig.motion import Motion
from ..rig.units import change_up_axis, scale_motion, up_axis_rotation
from ..rig.units import meters_per_unit as guess_meters

__all__ = ["document_in_units", "motion_in_units", "units_factor"]


def units_factor(skeleton: Any, scale: float | None, to_meters: bool, meters_per_unit: float | None = None
                 ) -> float:
    """The length factor of ``scale`` / ``to_meters`` (1 with neither) for a Y-up ``skeleton``; with
    ``meters_per_unit`` (the format's own unit) ``to_meters`` uses it instead of guessing."""
    if scale is not None and to_meters:
        raise InvalidInputError("give either --scale or --to-meters, not both")
    if to_meters and meters_per_unit is not None:
        return float(meters_per_unit)
    if to_meters:
        if skeleton is None:
            raise InvalidInputError("--to-meters needs a skeleton to measure (the file has no skin)")
        return guess_meters(skeleton, up_axis=1)[0]
    return 1.0 if scale is None else float(scale)


def motion_in_units(motion: Motion, *, scale: float | None = None, to_meters: bool = False,
                    up: str = "y", meters_per_unit: float | None = None, rest: bool = False) -> Motion:
    """``motion`` turned from ``up`` to Y-up, then scaled by ``scale`` or to metres (see the module docstring);
    ``rest=True`` turns the rest pose too (:func:`animkit.rig.units.rotate_motion`: what a retarget source
    needs; the default keeps a BVH skeleton plain)."""
    m = change_up_axis(motion, up, "y", rest=rest)
    f = units_factor(m.skeleton, scale, to_meters, meters_per_unit)
    return m if f == 1.0 else scale_motion(m, f)


def document_in_units(doc: Any, *, scale: float | None = None, to_meters: bool = False, up: str = "y",
                      skeleton: Any = None, meters_per_unit: float | None = 1.0) -> Any:
    """A :class:`~animkit.io.gltf.GltfDocument` turned from ``up`` to Y-up and scaled (baked into the data:
    :func:`animkit.io.gltf.transform_document`); ``skeleton`` (the file's skin 0, in its own axes) is measured
    along ``up`` for ``to_meters`` when ``meters_per_unit`` is None (default 1.0: glTF is in metres)."""
    from ._gltf_units import transform_document

    rot = up_axis_rotation(up, "y")
    if scale is not None and to_meters:
        raise InvalidInputError("give either --scale or --to-meters, not both")
    if to_meters and meters_per_unit is not None:
        f = float(meters_per_unit)
    elif to_meters:
        if skeleton is None:
            raise InvalidInputError("--to-meters needs a skeleton to measure (the file has no skin)")
        f = guess_meters(skeleton, up_axis={"y": 1, "z": 2}[up])[0]  # measured along the source's up
    else:
        f = 1.0 if scale is None else float(scale)
    return transform_document(doc, f, rot)
