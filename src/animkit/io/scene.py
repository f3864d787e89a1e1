"""The one type :func:`animkit.load` returns for every file format."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..animation.clip import Clip
from ..errors import InvalidInputError
from ..rig.motion import Motion
from ..rig.skeleton import Skeleton

if TYPE_CHECKING:  # typing only: gltf.py builds Scenes
    from .gltf import SkinnedMesh

__all__ = ["Scene"]


@dataclass(frozen=True)
class Scene:
    """What a file holds, in animkit's types.

    Attributes
    ----------
    skeletons : list of Skeleton
        The rigs (one per BVH file or JSON rig; one per glTF skin).
    clips : list of Clip
        Animations (BVH motion, glTF animations) as channels of splines, on the paths of
        :mod:`animkit.animation.paths`; :func:`animkit.animation.sample_pose` turns one into pose arrays.
    meshes : list of animkit.io.gltf.SkinnedMesh
        Skinned or static meshes (glTF).
    motion : Motion or None
        The sampled motion of a BVH file (frames as the file stores them); None for other formats.
    source : pathlib.Path or None
        The file read.
    format : str
        ``"json-rig"``, ``"bvh"`` or ``"gltf"``.
    extras : dict
        Format-specific data kept for round trips (e.g. the glTF node graph, BVH channel layout).
        ``extras["motion"]`` is the same object as :attr:`motion` (kept for existing code).
    """

    skeletons: list[Skeleton] = field(default_factory=list)
    clips: list[Clip] = field(default_factory=list)
    meshes: list[SkinnedMesh] = field(default_factory=list)
    source: Path | None = None
    format: str = ""
    extras: dict[str, Any] = field(default_factory=dict)
    motion: Motion | None = None

    def __post_init__(self) -> None:
        # one motion under two names: the field and the older extras["motion"]
        if self.motion is None and isinstance(self.extras.get("motion"), Motion):
            object.__setattr__(self, "motion", self.extras["motion"])
        elif self.motion is not None:
            self.extras.setdefault("motion", self.motion)

    @property
    def skeleton(self) -> Skeleton:
        """The first skeleton (most files have exactly one)."""
        if not self.skeletons:
            raise InvalidInputError(f"{self.source or 'scene'} has no skeleton")
        return self.skeletons[0]
