"""The one type :func:`animkit.load` returns for every file format."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, SupportsIndex

from ..errors import InvalidInputError
from ..rig.motion import Motion
from ..rig.skeleton import Skeleton

if TYPE_CHECKING:  # typing only: a BVH load never imports animkit.animation (splines) until a clip is asked for
    from ..animation.clip import Clip
    from .gltf import SkinnedMesh

__all__ = ["LazyClips", "Scene"]


class LazyClips(list):  # type: ignore[type-arg]
    """A list of clips built on first use: ``len()`` and truth need no work, anything that reads a clip builds.

    A BVH loader hands one of these to :class:`Scene` so that :func:`animkit.load` costs what reading the file
    costs: the clip (one quaternion spline per joint, keyed at every frame) is built from the motion only when
    asked for.  It is a real ``list`` in every other respect.

    Parameters
    ----------
    count : int
        How many clips ``build`` returns (what ``len()`` says before building).
    build : callable returning list of Clip
    """

    def __init__(self, count: int, build: Callable[[], list[Clip]]) -> None:
        super().__init__()
        self._count = int(count)
        self._build: Callable[[], list[Clip]] | None = build

    @property
    def built(self) -> bool:
        """Whether the clips exist yet."""
        return self._build is None

    def _fill(self) -> None:
        build = self._build
        if build is not None:
            clips = build()
            if len(clips) != self._count:
                raise InvalidInputError(f"LazyClips: build returned {len(clips)} clips, expected {self._count}")
            super().extend(clips)
            self._build = None

    def __len__(self) -> int:
        return self._count if self._build is not None else super().__len__()

    def __bool__(self) -> bool:
        return len(self) > 0

    def __iter__(self) -> Iterator[Clip]:
        self._fill()
        return super().__iter__()

    def __reversed__(self) -> Iterator[Clip]:
        self._fill()
        return super().__reversed__()

    def __getitem__(self, i: Any) -> Any:
        self._fill()
        return super().__getitem__(i)

    def __contains__(self, x: object) -> bool:
        self._fill()
        return super().__contains__(x)

    def __eq__(self, other: object) -> bool:
        self._fill()
        return list.__eq__(self, other)

    def __ne__(self, other: object) -> bool:
        return not self == other

    __hash__ = None

    def __repr__(self) -> str:
        if self._build is not None:
            return f"LazyClips({self._count} clip(s), not built yet)"
        return super().__repr__()

    def __add__(self, other: Any) -> Any:
        self._fill()
        return list(self) + list(other)

    def copy(self) -> list[Clip]:
        self._fill()
        return list(self)

    def index(self, x: Any, *args: Any) -> int:
        self._fill()
        return super().index(x, *args)

    def count(self, x: Any) -> int:
        self._fill()
        return super().count(x)

    def append(self, x: Any) -> None:
        self._fill()
        super().append(x)

    def extend(self, xs: Any) -> None:
        self._fill()
        super().extend(xs)

    def insert(self, i: SupportsIndex, x: Any) -> None:
        self._fill()
        super().insert(i, x)

    def pop(self, i: SupportsIndex = -1) -> Any:
        self._fill()
        return super().pop(i)

    def remove(self, x: Any) -> None:
        self._fill()
        super().remove(x)

    def clear(self) -> None:
        self._build = None
        super().clear()

    def __setitem__(self, i: Any, v: Any) -> None:
        self._fill()
        super().__setitem__(i, v)

    def __delitem__(self, i: Any) -> None:
        self._fill()
        super().__delitem__(i)

    def __iadd__(self, other: Any) -> Any:
        self._fill()
        return super().__iadd__(other)

    def sort(self, *args: Any, **kwargs: Any) -> None:
        self._fill()
        super().sort(*args, **kwargs)

    def reverse(self) -> None:
        self._fill()
        super().reverse()

    def __reduce__(self) -> Any:  # pickles (e.g. to a Dask worker) as the plain list of clips
        self._fill()
        return (list, (list(self),))


@dataclass(frozen=True)
class Scene:
    """What a file holds, in animkit's types.

    Attributes
    ----------
    skeletons : list of Skeleton
        The rigs (one per BVH file or JSON rig; one per glTF skin).
    clips : list of Clip
        Animations (BVH motion, glTF animations) as channels of splines, on the paths of
        :mod:`animkit.animation.paths`; :func:`animkit.animation.sample_pose` turns one into pose arrays.  For BVH
        a :class:`LazyClips`: built from :attr:`motion` on first use, so loading costs only the read.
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
