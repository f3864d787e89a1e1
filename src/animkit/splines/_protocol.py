"""The :class:`Spline` protocol: what every curve in animkit offers, whatever its family.

Families and what ``derivative()`` returns (one precise type per family):

=====================================  ===================================  =====================================
family                                 built by                             ``derivative(nu)`` returns
=====================================  ===================================  =====================================
:class:`~animkit.splines.PiecewiseCubic` ``make`` (every polynomial kind)   a :class:`PiecewiseCubic` (kind
                                                                            ``"derivative"``)
:class:`~animkit.splines.EasedSpline`  ``make("eased")``                    an :class:`EasedSpline` of higher
                                                                            ``order``
:class:`~animkit.splines.BSpline`      ``BSpline(knots, ctrl, degree)``     a :class:`BSpline` of lower degree
:class:`~animkit.splines.QuaternionSpline` ``make_rotation``                an
                                                                            :class:`~animkit.splines.AngularVelocity`
                                                                            (world frame, rad/s, values ``(3,)``)
=====================================  ===================================  =====================================
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["Spline"]


@runtime_checkable
class Spline(Protocol):
    """A curve over time: callable at times of any shape ``S`` (seconds), returning ``S + value_shape``.

    Attributes
    ----------
    knots : ndarray
        Key times or breakpoints (seconds), read-only.
    value_shape : tuple of int
        Trailing shape of one value (``()`` scalars, ``(3,)`` vectors, ``(4,)`` quaternions...).
    extrapolate : str
        Out-of-range mode, one of :data:`animkit.splines.EXTRAPOLATION_MODES`.
    kind : str
        How the curve interpolates (``"natural"``, ``"squad"``, ``"derivative"``...).

    Calling ``s(t, nu=0, *, backend=None)`` gives values (``nu=0``) or analytic time derivatives (``nu >= 1``, as
    far as the family has them); ``backend`` is the :mod:`animkit.backend` choice for curves with a compiled
    kernel (validated and otherwise ignored).  ``s.derivative(nu)`` is the ``nu``-th derivative as a curve of
    its own (see the module docstring for its type).
    """

    @property
    def knots(self) -> NDArray[np.float64]: ...

    @property
    def value_shape(self) -> tuple[int, ...]: ...

    @property
    def extrapolate(self) -> str: ...

    @property
    def kind(self) -> str: ...

    def __call__(self, t: ArrayLike, nu: int = 0, *, backend: str | None = None) -> NDArray[np.float64]: ...

    def derivative(self, nu: int = 1) -> Spline: ...
