"""Low-level glTF 2.0 document types: the parts animkit reads, as frozen dataclasses over numpy arrays.

Matrices are numpy row-major ``(4, 4)`` acting on column vectors, translation in ``[:3, 3]`` (glTF stores them
column-major; the reader transposes).  Quaternions are ``(x, y, z, w)`` as in glTF.  Indices refer to the
document's own lists (``nodes``, ``meshes``, ``skins``, ...), in file order.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "GltfAnimation",
    "GltfCamera",
    "GltfChannel",
    "GltfDocument",
    "GltfImage",
    "GltfLight",
    "GltfMaterial",
    "GltfMesh",
    "GltfNode",
    "GltfPointerChannel",
    "GltfPrimitive",
    "GltfSampler",
    "GltfSkin",
    "GltfTexture",
]

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]


def _ro(a: np.ndarray) -> np.ndarray:
    a.flags.writeable = False
    return a


@dataclass(frozen=True)
class GltfNode:
    """One node: local transform (TRS, or a constant ``matrix``), and what it carries.

    ``translation`` (3,), ``rotation`` (4,) unit (x, y, z, w), ``scale`` (3,).  When the file gives a ``matrix``,
    ``matrix`` holds it (row-major) and TRS hold its decomposition (exact for TRS matrices); the matrix is what
    the local transform uses.  ``parent`` is -1 for roots.  ``weights`` are the node's default morph weights.
    ``camera`` indexes ``GltfDocument.cameras``, ``light`` ``GltfDocument.lights`` (KHR_lights_punctual);
    ``extras`` is the node's ``extras`` JSON value (None when absent), written back as it was.
    """

    name: str
    parent: int
    children: tuple[int, ...]
    translation: Array
    rotation: Array
    scale: Array
    matrix: Array | None = None
    mesh: int | None = None
    skin: int | None = None
    weights: Array | None = None
    camera: int | None = None
    light: int | None = None
    extras: Any = None

    def local_matrix(self) -> Array:
        """The rest local transform ``parent_from_node`` (4, 4)."""
        if self.matrix is not None:
            return self.matrix.copy()
        from ._gltf_anim import trs_matrices

        return trs_matrices(self.translation, self.rotation, self.scale)


@dataclass(frozen=True)
class GltfPrimitive:
    """One mesh primitive (its ``mode`` is kept; ``triangles`` is set for mode 4/5/6, converted to a list).

    positions (V, 3); normals (V, 3) or None; triangles (F, 3) int64 or None (non-indexed triangle lists get
    ``arange``); joints (V, K) int64 and weights (V, K) float64 with every JOINTS_n/WEIGHTS_n set side by side
    (K = 4 * n_sets), or None; morph_positions / morph_normals (M, V, 3) deltas or None; material index;
    texcoords (V, 2) (TEXCOORD_0); ``attributes``: the other vertex attributes a material may read
    (``TEXCOORD_1``.., ``COLOR_n`` (V, 3 | 4), ``TANGENT`` (V, 4)) as float64, written back as float32.
    """

    positions: Array
    normals: Array | None = None
    triangles: IntArray | None = None
    joints: IntArray | None = None
    weights: Array | None = None
    morph_positions: Array | None = None
    morph_normals: Array | None = None
    mode: int = 4
    material: int | None = None
    indices: IntArray | None = None
    texcoords: Array | None = None
    attributes: dict[str, Array] = field(default_factory=dict)

    @property
    def n_targets(self) -> int:
        return 0 if self.morph_positions is None else int(self.morph_positions.shape[0])


@dataclass(frozen=True)
class GltfMesh:
    """A mesh: its primitives and default morph weights (M,) or None."""

    name: str
    primitives: tuple[GltfPrimitive, ...]
    weights: Array | None = None
    target_names: tuple[str, ...] = ()


@dataclass(frozen=True)
class GltfSkin:
    """A skin: joint node indices (J,), inverse bind matrices (J, 4, 4) (identity when absent), skeleton root."""

    name: str
    joints: IntArray
    inverse_bind_matrices: Array
    skeleton: int | None = None


@dataclass(frozen=True)
class GltfSampler:
    """Keys of one animation sampler.

    ``input`` (K,) seconds, strictly increasing.  ``output`` (K, C) key values; for ``CUBICSPLINE``
    ``in_tangents`` and ``out_tangents`` (K, C) hold a_k and b_k (units per second, as stored).  C is 3 for
    translation/scale, 4 for rotation, the morph target count for weights.
    """

    input: Array
    output: Array
    interpolation: str = "LINEAR"
    in_tangents: Array | None = None
    out_tangents: Array | None = None


@dataclass(frozen=True)
class GltfChannel:
    """Animation channel: ``sampler`` drives ``path`` ("translation", "rotation", "scale", "weights") of ``node``."""

    sampler: int
    node: int
    path: str


@dataclass(frozen=True)
class GltfPointerChannel:
    """A ``KHR_animation_pointer`` channel: ``sampler`` drives the JSON ``pointer`` of a non-node property.

    Pointers read (and written): ``/materials/{m}/pbrMetallicRoughness/baseColorFactor`` (4),
    ``/materials/{m}/emissiveFactor`` (3), ``/extensions/KHR_lights_punctual/lights/{l}/color`` (3) and
    ``.../intensity`` (1), ``/cameras/{c}/perspective/yfov`` (1), and any other pointer to a float property (kept
    for round trips; the width is the sampler's).  Pointers to node TRS and morph weights are read as ordinary
    :class:`GltfChannel` s.
    """

    sampler: int
    pointer: str


@dataclass(frozen=True)
class GltfAnimation:
    """A glTF animation; ``duration`` is the last key time over all samplers (clips start at time 0).

    ``pointer_channels`` are its ``KHR_animation_pointer`` channels on materials, lights and cameras.
    """

    name: str
    channels: tuple[GltfChannel, ...]
    samplers: tuple[GltfSampler, ...]
    pointer_channels: tuple[GltfPointerChannel, ...] = ()

    @property
    def start(self) -> float:
        return float(min((s.input[0] for s in self.samplers), default=0.0))

    @property
    def duration(self) -> float:
        return float(max((s.input[-1] for s in self.samplers), default=0.0))


@dataclass(frozen=True)
class GltfMaterial:
    """A material: its name, the two animatable factors, and its whole JSON object (kept for writing).

    ``base_color`` (4,) linear RGBA (``pbrMetallicRoughness.baseColorFactor``, default 1), ``emissive`` (3,)
    (``emissiveFactor``, default 0).  ``json`` is the material as the file has it (texture references index
    ``GltfDocument.textures``; material extensions such as ``KHR_materials_emissive_strength`` included); the
    writer writes it with the two factors replaced by the fields.
    """

    name: str
    base_color: Array = field(default_factory=lambda: np.ones(4))
    emissive: Array = field(default_factory=lambda: np.zeros(3))
    json: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class GltfTexture:
    """A texture: ``source`` image and ``sampler`` (indices into ``images`` / ``texture_samplers``) and its JSON."""

    name: str
    source: int | None = None
    sampler: int | None = None
    json: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class GltfImage:
    """An image's bytes (from a buffer view, a ``data:`` URI or a file beside the model) and MIME type."""

    name: str
    mime_type: str
    data: bytes
    json: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class GltfCamera:
    """A camera: ``type`` "perspective" (``yfov`` radians, ``aspect_ratio`` or None, ``znear``, ``zfar`` or None
    for infinite) or "orthographic" (``xmag``, ``ymag``, ``znear``, ``zfar``).  It looks down its node's -Z."""

    name: str
    type: str = "perspective"
    yfov: float = 0.8
    aspect_ratio: float | None = None
    znear: float = 0.01
    zfar: float | None = None
    xmag: float = 1.0
    ymag: float = 1.0
    extras: Any = None


@dataclass(frozen=True)
class GltfLight:
    """A ``KHR_lights_punctual`` light: ``type`` "directional" | "point" | "spot", linear RGB ``color`` (3,),
    ``intensity`` (candela for point / spot, lux for directional), ``range`` (None: infinite), spot cone angles
    in radians.  It shines down its node's -Z."""

    name: str
    type: str = "directional"
    color: Array = field(default_factory=lambda: np.ones(3))
    intensity: float = 1.0
    range: float | None = None
    inner_cone_angle: float = 0.0
    outer_cone_angle: float = float(np.pi / 4)
    extras: Any = None


@dataclass(frozen=True)
class GltfDocument:
    """A validated glTF 2.0 document.

    Attributes
    ----------
    nodes, meshes, skins, animations : tuple
        In file order.
    scenes : tuple of tuple of int
        Root nodes of each scene.
    scene : int or None
        Default scene.
    order : (N,) int64
        Every node, parents before children (roots in file order, then breadth first).
    parents : (N,) int64
        Parent of each node, -1 for roots.
    path : pathlib.Path or None
        The file read.
    json : dict
        The raw JSON (for round trips and fields animkit does not model).
    materials, textures, images, texture_samplers, cameras, lights : tuple
        :class:`GltfMaterial`, :class:`GltfTexture`, :class:`GltfImage`, sampler JSON objects,
        :class:`GltfCamera` and ``KHR_lights_punctual`` :class:`GltfLight` s, in file order; written back by
        :func:`animkit.io.gltf.save_glb`.
    extensions_required : tuple of str
        The kept extensions the file marked as required (written back as required).
    extras : object
        The root ``extras`` (None when absent).
    """

    nodes: tuple[GltfNode, ...]
    meshes: tuple[GltfMesh, ...] = ()
    skins: tuple[GltfSkin, ...] = ()
    animations: tuple[GltfAnimation, ...] = ()
    scenes: tuple[tuple[int, ...], ...] = ()
    scene: int | None = None
    order: IntArray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    parents: IntArray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    path: Path | None = None
    json: dict[str, Any] = field(default_factory=dict)
    materials: tuple[GltfMaterial, ...] = ()
    textures: tuple[GltfTexture, ...] = ()
    images: tuple[GltfImage, ...] = ()
    texture_samplers: tuple[dict[str, Any], ...] = ()
    cameras: tuple[GltfCamera, ...] = ()
    lights: tuple[GltfLight, ...] = ()
    extensions_required: tuple[str, ...] = ()
    extras: Any = None

    @property
    def node_names(self) -> list[str]:
        return [n.name for n in self.nodes]

    def animation_index(self, animation: int | str | None) -> int | None:
        """Resolve an animation by index or name (None -> the first one, or None when there is none)."""
        from ..errors import InvalidInputError

        if animation is None:
            return 0 if self.animations else None
        if isinstance(animation, str) and not animation.lstrip("-").isdigit():
            names = [a.name for a in self.animations]
            if animation not in names:
                raise InvalidInputError(f"animation {animation!r} not found; the file has {names}")
            return names.index(animation)
        i = int(animation)
        if not 0 <= i < len(self.animations):
            raise InvalidInputError(
                f"animation index must be in [0, {len(self.animations)}), got {i}"
            )
        return i

    def rest_local_matrices(self) -> Array:
        """Local rest transforms (N, 4, 4)."""
        from ._gltf_anim import local_matrices

        result: Array = local_matrices(self, None, np.zeros(1))[0]
        return result

    def world_matrices(self, animation: int | str | None = None, times: Any = None) -> Array:
        """World transforms ``world_from_node`` of every node.

        With ``animation`` None and ``times`` None: the rest pose, (N, 4, 4).  Otherwise (T, N, 4, 4) for the
        times (T,) in seconds (clamped to the keys); ``animation`` is an index or a name.
        """
        from ._gltf_anim import local_matrices, world_from_local

        if animation is None and times is None:
            result: Array = world_from_local(self, self.rest_local_matrices()[None])[0]
            return result
        idx = self.animation_index(animation)
        t = np.atleast_1d(np.asarray(0.0 if times is None else times, dtype=float))
        return world_from_local(self, local_matrices(self, idx, t))


def fspath(p: str | os.PathLike[str]) -> Path:
    return Path(os.fspath(p))
