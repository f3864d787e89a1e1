"""Weight painting: the selected bone's weights, brush dabs (:func:`animkit.skinning.paint`) and capsule weights."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import InvalidInputError
from .keys import Keys

__all__ = ["PAINT_MODES", "Painting"]

Array = NDArray[np.float64]

PAINT_MODES = ("add", "subtract", "smooth", "set")


class Painting(Keys):
    """Skin weights: read, paint, recompute."""

    # ------------------------------------------------------------------ weight painting
    def bone_weights(self, bone: int | str | None = None) -> Array:
        """Weight of ``bone`` (default: selected) at every vertex (V,)."""
        if self.doc.weights is None:
            raise InvalidInputError("this document has no mesh: no weights")
        b = self.selected if bone is None else self.bone_index(bone)
        w = self.doc.weights
        return np.asarray(np.where(np.asarray(w.indices) == b, np.asarray(w.weights), 0.0).sum(axis=1))

    def weight_colors(self, bone: int | str | None = None) -> Array:
        """Heat-map colours (V, 3) of ``bone``'s weights (:func:`animkit.skinning.weight_colors`)."""
        from ..skinning import weight_colors

        return np.asarray(weight_colors(self.bone_weights(bone)))

    def paint(self, point: ArrayLike, *, bone: int | str | None = None, mode: str = "add", radius: float = 0.05,
              strength: float = 0.5, space: str = "pose") -> Any:
        """One brush dab at ``point`` (3,); returns the new weights (rows keep summing to 1).

        ``space="pose"``: the point lies on the posed mesh (a click); the brush is centred on the bind position
        of the nearest posed vertex, so it paints what the user sees.  ``space="bind"``: ``point`` is in bind
        space.  Dabs of one stroke (same bone and mode) merge into one undo step until :meth:`commit`.
        """
        from ..skinning import paint, vertex_adjacency

        if self.doc.weights is None or self.model.positions is None:
            raise InvalidInputError("this document has no mesh to paint")
        if mode not in PAINT_MODES:
            raise InvalidInputError(f"mode must be one of {PAINT_MODES}, got {mode!r}")
        b = self.selected if bone is None else self.bone_index(bone)
        p = np.asarray(point, dtype=float)
        if p.shape != (3,) or not np.isfinite(p).all():
            raise InvalidInputError(f"point must be 3 finite numbers, got {point!r}")
        if space == "pose":
            v = self.skinned_vertices()
            assert v is not None
            center = self.model.positions[int(np.argmin(((v - p) ** 2).sum(axis=1)))]
        elif space == "bind":
            center = p
        else:
            raise InvalidInputError(f"space must be 'pose' or 'bind', got {space!r}")
        if self._adjacency is None and self.model.triangles is not None:
            self._adjacency = vertex_adjacency(self.model.triangles, self.model.positions.shape[0])
        self._edit(("paint", b, mode))
        self.doc.weights = paint(self.doc.weights, self.model.positions, b, center, radius, mode=mode,  # type: ignore[arg-type]
                                 strength=strength, adjacency=self._adjacency)
        return self.doc.weights

    def recompute_weights(self, radii: ArrayLike | None = None) -> Any:
        """Replace the weights by the lecture's capsule weights from the bone radii (or ``radii`` (J,))."""
        from ..skinning import skeleton_capsule_weights

        if self.model.positions is None:
            raise InvalidInputError("this document has no mesh")
        w = skeleton_capsule_weights(self.skeleton, self.model.positions, 4, radii=radii)
        self._edit()
        self.doc.weights = w
        return w

