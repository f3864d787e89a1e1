"""How a spline was made: :class:`Recipe`, plain data (no behaviour).

:func:`animkit.splines.make` validates its arguments into a recipe and builds the curve from it; the curve keeps the
recipe as read-only provenance (``spline.recipe``), and the key-editing functions of :mod:`animkit.splines.editing`
edit a recipe and build again.  Neither the recipe nor the curve classes know how to build or edit: that lives in
:mod:`animkit.splines._registry` and :mod:`animkit.splines.editing`, above them, so the package has no import cycle.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["Recipe"]


@dataclass(frozen=True)
class Recipe:
    """The validated keys and options of a spline: enough to build it again after editing keys.

    Attributes
    ----------
    kind : str
        Canonical kind (one of :data:`animkit.splines.KINDS`, aliases resolved).
    times : ndarray, shape (n_keys,)
        Key times in seconds, read-only (for a chord-parametrized path, the chord parameter).
    values : ndarray, shape (n_keys, *value_shape)
        Key values (for ``"bspline"``, the control points), read-only.
    extrapolate : str
        One of :data:`animkit.splines.EXTRAPOLATION_MODES`.
    options : dict
        Normalized per-kind options (per-key arrays such as ``tangents`` have ``n_keys`` rows).
    """

    kind: str
    times: NDArray[np.float64]
    values: NDArray[np.float64]
    extrapolate: str
    options: dict[str, Any] = field(default_factory=dict)
