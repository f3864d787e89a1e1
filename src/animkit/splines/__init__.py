"""Keyframe splines: ``make(kind, times, values, **options)`` and the pieces behind it.

Kinds: step, linear, natural (bc natural / clamped / not-a-knot / periodic), hermite, bezier, catmull-rom
(lecture tangents; centripetal / chordal paths with ``alpha``), monotone (PCHIP / Fritsch-Carlson), tcb
(Kochanek-Bartels), bspline (approximating), eased (Penner easing per segment).  Every polynomial kind only computes
coefficients and is a :class:`PiecewiseCubic` (see :mod:`animkit.splines.piecewise` for the attribute contract),
evaluated by the one evaluator of :mod:`animkit.splines.ppoly`; :class:`BSpline` is the general Cox-de Boor curve;
quaternion curves are :func:`make_rotation`.  Every curve follows the :class:`Spline` protocol.  Key editing is
:func:`insert_key`, :func:`move_key`, :func:`delete_key`; :func:`validate_times` and :func:`validate_values`
are the key checks every curve (and :class:`animkit.animation.Channel`) uses.  See ``docs/splines.md``.
"""

from ._extrapolation import EXTRAPOLATION_MODES, MODE_CODES, TimeRanges, wrap_time
from ._protocol import Spline
from ._recipe import Recipe
from ._registry import KINDS, make, make_recipe
from ._validate import validate_times, validate_values
from .bspline import BSpline
from .easing import EASINGS, EasedSpline, ease
from .editing import delete_key, insert_key, move_key
from .hermite import bezier_from_hermite, hermite_from_bezier
from .piecewise import PiecewiseCubic
from .rotation import ROTATION_KINDS, AngularVelocity, QuaternionSpline, make_rotation

__all__ = [
    "EASINGS",
    "EXTRAPOLATION_MODES",
    "KINDS",
    "MODE_CODES",
    "ROTATION_KINDS",
    "AngularVelocity",
    "BSpline",
    "EasedSpline",
    "PiecewiseCubic",
    "QuaternionSpline",
    "Recipe",
    "Spline",
    "TimeRanges",
    "bezier_from_hermite",
    "delete_key",
    "ease",
    "hermite_from_bezier",
    "insert_key",
    "make",
    "make_recipe",
    "make_rotation",
    "move_key",
    "validate_times",
    "validate_values",
    "wrap_time",
]
