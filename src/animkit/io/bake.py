"""Baking motion files into arrays for machine learning: one schema for BVH and glTF, shared by ``animkit bake``,
``animkit batch`` and Python callers.

The schema (``animkit.bake/2``, every key, shape, dtype, unit and frame convention in ``docs/dataset.md``):
``schema``, ``joint_names`` (J,), ``joint_parents`` (J,), ``fps``, ``times`` (F,), and what the options ask for:
``positions`` (F, J, 3) world positions of the joints (the default), ``rotations`` in a chosen representation
(``quat`` xyzw, ``6d`` (Zhou et al. 2019), ``axis-angle``, ``matrix``), local (bone to parent) or world,
``root_translation`` (F, 3), ``velocities`` (F, J, 3), ``foot_contacts`` (F, K) per foot (the detector of
:mod:`animkit.cleanup.contacts`, with ``heel_contacts`` and ``toe_contacts``), ``end_positions`` (F, E, 3).

The pipeline on a :class:`~animkit.rig.motion.Motion`: select frames, resample (``fps``: rotations by slerp,
:meth:`Motion.resample`), scale (``scale`` or ``to_meters``: :func:`animkit.rig.units.scale_motion`), change the
up axis (:func:`animkit.rig.units.change_up_axis`), turn the heading of the first frame to ``face``
(:func:`animkit.rig.units.rotate_motion` about the vertical through the root), forward kinematics
(:func:`animkit.rig.forward_kinematics`, in chunks of frames), then the requested arrays.

``matrices=True`` keeps the layout ``animkit bake`` wrote before the schema (BVH: ``joint_world`` (F, J, 4, 4) and
``end_world``; glTF: ``node_world`` (T, N, 4, 4) and deformed vertices, :func:`animkit.io.gltf.bake`).

Outputs by suffix: ``.npz`` (``--compress``: zip-deflated), ``.csv`` and ``.parquet`` (pyarrow) hold a table of joint
positions, one row per frame; anything else is refused.  Every file is written atomically.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._fileio import atomic_write
from ..errors import InputFileError, InvalidInputError, MissingDependencyError
from ..rig.fk import forward_kinematics
from ..rig.motion import Motion
from ..rig.units import UP_AXES, change_up_axis, rotate_motion, scale_motion, up_axis_rotation
from ..rig.units import meters_per_unit as _meters_per_unit
from ..transforms.euler import rotation_about_axis
from ..transforms.quaternion import quat_from_matrix, quat_log

__all__ = [
    "BVH_SUFFIXES",
    "GLTF_SUFFIXES",
    "MOTION_SUFFIXES",
    "OUTPUT_SUFFIXES",
    "ROTATION_FORMATS",
    "SCHEMA",
    "BakeOptions",
    "bake",
    "bake_file",
    "bake_motion",
    "load_bake",
    "save_bake",
]

Array = NDArray[np.floating[Any]]
Progress = Callable[[str, int, int], None]

SCHEMA = "animkit.bake/2"  # /2: foot contacts per foot (animkit.cleanup); /1 had one per foot joint
ROTATION_FORMATS = ("quat", "6d", "axis-angle", "matrix")
BVH_SUFFIXES = (".bvh",)
GLTF_SUFFIXES = (".gltf", ".glb")
MOTION_SUFFIXES = BVH_SUFFIXES + GLTF_SUFFIXES
OUTPUT_SUFFIXES = (".npz", ".csv", ".parquet")
FACES = ("+x", "-x", "+y", "-y", "+z", "-z")
_AXIS = {"x": 0, "y": 1, "z": 2}
_FK_CHUNK = 8192  # frames per forward-kinematics call: (chunk, J, 4, 4) float64 stays a few tens of MB
# per-frame keys (leading axis F) and the static ones, as save_bake and the packer tell them apart
FRAME_KEYS = ("times", "positions", "rotations", "root_translation", "velocities", "foot_contacts", "heel_contacts",
              "toe_contacts", "end_positions")


@dataclass(frozen=True)
class BakeOptions:
    """What to bake and how (validated by :meth:`check`; every field has the default of ``animkit bake``).

    Attributes
    ----------
    positions : bool
        ``positions`` (F, J, 3): world positions of the joints.
    rotations : {"quat", "6d", "axis-angle", "matrix"} or None
        ``rotations`` (F, J, 4 | 6 | 3 | 3x3) in this representation; None: no rotations.
    rotation_space : {"local", "world"}
        Local: each joint's rotation relative to its parent (the rotation part of ``parent_from_bone``; roots
        relative to the world).  World: relative to the world.
    root_translation : bool
        ``root_translation`` (F, 3): world position of the first root (after the unit / axis / facing changes;
        kept when ``root_relative`` moves the positions).
    velocities : bool
        ``velocities`` (F, J, 3): time derivative of ``positions`` (output units per second).
    foot_contacts : bool
        Per foot (K legs, left first): ``foot_contacts``, ``heel_contacts``, ``toe_contacts`` (F, K) bool,
        ``foot_names`` (K,) and ``foot_joints`` (K, 4) (hip, knee, ankle, toe), by
        :func:`animkit.cleanup.foot_contacts` on the baked frames (after the unit, axis and facing changes).
    feet_joints : str or None
        With ``foot_contacts``: the ankle joints (``"LeftFoot,RightFoot"``, each optionally ``ankle:toe``), for
        skeletons whose feet are not found by name (:func:`animkit.cleanup.find_feet`).
    end_sites : bool
        ``end_names`` (E,), ``end_parents`` (E,), ``end_positions`` (F, E, 3) (BVH End Sites; none for glTF).
    fps : float or None
        Resample to this rate (None: the file's rate; glTF has none: 30).
    scale : float or None
        Multiply every length by this factor.
    to_meters : bool
        Scale to metres by :func:`animkit.rig.units.meters_per_unit` (exclusive with ``scale``).
    up : {"y", "z"} or None
        Up axis of the output (None: the file's, ``source_up``).
    source_up : {"y", "z"}
        Up axis of the file (BVH and glTF are Y-up by convention).
    root_relative : bool
        Positions (and End Sites) relative to the first root's position in the same frame.
    face : {"+x", "-x", "+y", "-y", "+z", "-z"} or None
        Turn the whole clip about the vertical through the first frame's root so that the first frame's heading
        points this way (horizontal axes only).
    dtype : {"float32", "float64"}
        Of the float arrays (``times`` and ``fps`` are always float64).
    compress : bool
        Zip-deflate the ``.npz``.
    matrices : bool
        The pre-schema layout (``joint_world`` / ``node_world``) instead of the schema.
    frames : tuple of int or None
        BVH: these 0-based frames.  Exclusive with ``start`` / ``end`` / ``step`` and with ``fps``.
    start, end, step : int or None
        BVH: frames ``start..end`` (inclusive) every ``step``.
    times : tuple of float or None
        glTF with ``matrices``: sample times in seconds.
    animation : int, str or None
        glTF animation index or name (default the first).
    skin : int
        glTF skin whose joints are the skeleton.
    position_mode : {"add", "replace"}
        BVH position channels (:func:`animkit.io.bvh.read_bvh`).
    """

    positions: bool = True
    rotations: str | None = None
    rotation_space: str = "local"
    root_translation: bool = False
    velocities: bool = False
    foot_contacts: bool = False
    feet_joints: str | None = None
    end_sites: bool = False
    fps: float | None = None
    scale: float | None = None
    to_meters: bool = False
    up: str | None = None
    source_up: str = "y"
    root_relative: bool = False
    face: str | None = None
    dtype: str = "float32"
    compress: bool = False
    matrices: bool = False
    frames: tuple[int, ...] | None = None
    start: int | None = None
    end: int | None = None
    step: int | None = None
    times: tuple[float, ...] | None = None
    animation: int | str | None = None
    skin: int = 0
    position_mode: str = "add"

    def check(self) -> BakeOptions:
        """Validate every field (raises :class:`~animkit.errors.InvalidInputError` naming it); returns self."""
        if self.rotations is not None and self.rotations not in ROTATION_FORMATS:
            raise InvalidInputError(f"rotations must be one of {', '.join(ROTATION_FORMATS)}, got {self.rotations!r}")
        if self.rotation_space not in ("local", "world"):
            raise InvalidInputError(f"rotation space must be 'local' or 'world', got {self.rotation_space!r}")
        if self.fps is not None and not (np.isfinite(self.fps) and self.fps > 0):
            raise InvalidInputError(f"fps must be a positive number of frames per second, got {self.fps!r}")
        if self.scale is not None and not (np.isfinite(self.scale) and self.scale > 0):
            raise InvalidInputError(f"scale must be a positive finite factor, got {self.scale!r}")
        if self.scale is not None and self.to_meters:
            raise InvalidInputError("give a scale factor or to_meters, not both")
        for name in ("up", "source_up"):
            v = getattr(self, name)
            if v is not None and v not in UP_AXES:
                raise InvalidInputError(f"{name.replace('_', ' ')} axis must be one of {', '.join(UP_AXES)}, got {v!r}")
        if self.face is not None:
            if self.face not in FACES:
                raise InvalidInputError(f"face must be one of {', '.join(FACES)}, got {self.face!r}")
            if self.face[1] == (self.up or self.source_up):
                raise InvalidInputError(f"face {self.face} is the up axis; it must be horizontal")
        if self.dtype not in ("float32", "float64"):
            raise InvalidInputError(f"dtype must be 'float32' or 'float64', got {self.dtype!r}")
        if self.position_mode not in ("add", "replace"):
            raise InvalidInputError(f"position_mode must be 'add' or 'replace', got {self.position_mode!r}")
        if self.frames is not None and (self.start is not None or self.end is not None or self.step is not None):
            raise InvalidInputError("use either frames or start/end/step, not both")
        if self.step is not None and self.step < 1:
            raise InvalidInputError(f"step must be >= 1, got {self.step}")
        if self.fps is not None and (self.frames is not None or self.step is not None):
            raise InvalidInputError("fps resamples the clip; it cannot be combined with frames or step")
        if self.times is not None and self.fps is not None:
            raise InvalidInputError("give times or fps, not both")
        if self.feet_joints is not None and not self.foot_contacts:
            raise InvalidInputError("feet_joints names the feet of foot_contacts; ask for foot_contacts too")
        if self.times is not None and not self.matrices:
            raise InvalidInputError("times (arbitrary sample times) go with matrices; use fps for the schema")
        if not self.matrices and not (self.positions or self.rotations or self.root_translation or self.velocities
                                      or self.foot_contacts or self.end_sites):
            raise InvalidInputError("nothing to bake: ask for positions, rotations, root translation, velocities, "
                                    "foot contacts or end sites")
        if self.matrices:
            extra = [n for n in ("rotations", "root_translation", "velocities", "foot_contacts", "end_sites",
                                 "scale", "to_meters", "up", "root_relative", "face")
                     if getattr(self, n) not in (None, False)]
            if extra:
                raise InvalidInputError(f"matrices is the fixed pre-schema layout; it takes no {', '.join(extra)}")
        return self

    def to_dict(self) -> dict[str, Any]:
        """The fields as plain JSON types."""
        d = dataclasses.asdict(self)
        for k in ("frames", "times"):
            if d[k] is not None:
                d[k] = list(d[k])
        return d

    def digest(self) -> str:
        """A short hash of everything that changes the output (with the schema version), for manifests."""
        d = self.to_dict()
        d["schema"] = SCHEMA
        return hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()[:16]

    @property
    def wants_only_positions(self) -> bool:
        return not (self.rotations or self.root_translation or self.velocities or self.foot_contacts
                    or self.end_sites)


# ================================================================================================ reading
def _file_kind(path: Path) -> str:
    s = path.suffix.lower()
    if s in BVH_SUFFIXES:
        return "bvh"
    if s in GLTF_SUFFIXES:
        return "gltf"
    if s == ".json":  # a JSON rig (not a motion file: batch does not collect these)
        return "rig"
    raise InvalidInputError(f"bake reads {', '.join(MOTION_SUFFIXES)} files (or a .json rig), got {path.name!r}")


def select_frames(n_frames: int, options: BakeOptions) -> NDArray[np.int64]:
    """Frame indices of ``options.frames`` or ``start..end`` (inclusive) every ``step`` (default all)."""
    if n_frames == 0:
        raise InvalidInputError("the file has no frames to bake")
    if options.frames is not None:
        idx = np.array(options.frames, dtype=np.int64).reshape(-1)
        bad = idx[(idx < 0) | (idx >= n_frames)]
        if bad.size:
            raise InvalidInputError(f"frames: frame {int(bad[0])} is outside 0..{n_frames - 1}")
        if idx.size == 0:
            raise InvalidInputError("frames is empty")
        return idx
    s = 0 if options.start is None else options.start
    e = n_frames - 1 if options.end is None else options.end
    k = 1 if options.step is None else options.step
    if not 0 <= s < n_frames:
        raise InvalidInputError(f"start {s} is outside 0..{n_frames - 1}")
    if not 0 <= e < n_frames:
        raise InvalidInputError(f"end {e} is outside 0..{n_frames - 1}")
    if e < s:
        raise InvalidInputError(f"end {e} is before start {s}")
    return np.arange(s, e + 1, k, dtype=np.int64)


@dataclass(frozen=True)
class _Source:
    motion: Motion
    end_parents: NDArray[np.int64]
    end_offsets: Array
    end_names: tuple[str, ...]
    name: str


def _read_motion(path: Path, options: BakeOptions, progress: Progress | None) -> _Source:
    kind = _file_kind(path)
    if kind == "bvh":
        from .bvh import read_bvh

        cb = None if progress is None else (lambda done, tot: progress("reading frames", done, tot))
        d = read_bvh(path, position_mode=options.position_mode, progress=cb)
        return _Source(d.motion, d.end_parents, d.end_offsets, d.end_names, path.name)
    if kind == "rig":  # its rest pose as one frame; the leaves' extents are its End Sites
        from .rigjson import load_rig_json

        sk = load_rig_json(path)
        leaves = np.array([j for j in range(sk.n_bones) if not sk.children[j]], dtype=np.int64)
        rest = Motion.from_arrays(sk, sk.zero_pose()[None], name=path.stem)
        return _Source(rest, leaves, np.asarray(sk.extents, dtype=float)[leaves],
                       tuple(f"{sk.names[j]}_End" for j in leaves), path.name)
    if options.frames is not None or options.start is not None or options.end is not None \
            or options.step is not None:
        raise InvalidInputError("frames / start / end / step select BVH frames; glTF is sampled at fps")
    from ._gltf_convert import motion_from_document
    from ._gltf_read import read_document

    if progress is not None:  # the glTF stages: reading the file, then sampling its animation
        progress("reading glTF", 0, 2)
    doc = read_document(path)
    if progress is not None:
        progress("reading glTF", 1, 2)
    if not doc.skins:
        raise InvalidInputError(f"{path.name} has no skin, so no skeleton to bake as joints (matrices bakes "
                                "every node)")
    motion = motion_from_document(doc, skin=options.skin, animation=options.animation,
                                  fps=30.0 if options.fps is None else options.fps)
    if progress is not None:
        progress("reading glTF", 2, 2)
    return _Source(motion, np.zeros(0, dtype=np.int64), np.zeros((0, 3)), (), path.name)


# ================================================================================================ the bake
def bake(path: str | os.PathLike[str], options: BakeOptions | None = None, *, progress: Progress | None = None,
         **fields: Any) -> dict[str, np.ndarray]:
    """Bake one BVH / glTF file into the arrays of the schema (or of ``matrices``); nothing is written.

    Parameters
    ----------
    path : path
        ``.bvh``, ``.gltf`` or ``.glb``.
    options : BakeOptions, optional
        Default :class:`BakeOptions`; keyword ``fields`` override single fields
        (``bake(p, rotations="6d", to_meters=True)``).
    progress : callable(stage, done, total), optional
        Called while reading (``"reading frames"``, BVH) and during forward kinematics
        (``"forward kinematics"``).

    Returns
    -------
    dict of str to ndarray
        The keys of ``docs/dataset.md``.

    Raises
    ------
    InvalidInputError
        Bad options (named), a glTF file without a skin (schema), frames outside the file.
    InputFileError
        A malformed file (with file, line or field).
    """
    opts = dataclasses.replace(options or BakeOptions(), **fields).check()
    p = Path(path)
    if not p.exists():
        raise FileNotFoundError(2, "No such file", str(p))
    if opts.matrices:
        return _bake_matrices(p, opts, progress)
    src = _read_motion(p, opts, progress)
    m = src.motion
    if _file_kind(p) == "bvh":
        idx = select_frames(m.n_frames, opts)
        times = idx * m.frame_time
        if not (idx.size == m.n_frames and np.array_equal(idx, np.arange(m.n_frames))):
            m = m.take(idx)
        fps = m.fps if opts.step is None else m.fps / opts.step
        if opts.fps is not None:  # (no step or frame list here: check() refuses them with fps)
            m = m.resample(opts.fps)
            fps = float(opts.fps)
            times = times[0] + np.arange(m.n_frames) / fps
    else:
        times = m.times
        fps = m.fps
    known = 1.0 if _file_kind(p) == "gltf" else None  # glTF lengths are metres by the spec
    return bake_motion(m, opts, times=times, fps=fps, end_parents=src.end_parents, end_offsets=src.end_offsets,
                       end_names=src.end_names, source=src.name, progress=progress, meters_per_unit=known)


def bake_motion(motion: Motion, options: BakeOptions | None = None, *, times: Array | None = None,
                fps: float | None = None, end_parents: Any = None, end_offsets: Any = None,
                end_names: Any = None, source: str = "", progress: Progress | None = None,
                meters_per_unit: float | None = None, **fields: Any) -> dict[str, np.ndarray]:
    """The schema arrays of a :class:`~animkit.rig.motion.Motion` (its frames as they are: selection and
    resampling are the caller's, see :func:`bake`).

    Parameters
    ----------
    motion : Motion
    options : BakeOptions, optional
        ``matrices``, ``frames``, ``fps`` etc. are ignored here; ``fields`` override single fields.
    times : ndarray (F,), optional
        Seconds of the frames (default ``motion.times``).
    fps : float, optional
        Rate stored in ``fps`` (default ``motion.fps``).
    end_parents, end_offsets, end_names : optional
        End Sites (E,), (E, 3) in the parent's frame, (E,) names (BVH).
    source : str
        Stored in ``source``.
    progress : callable(stage, done, total), optional
    meters_per_unit : float, optional
        The file format's own unit (glTF: 1.0, metres); ``to_meters`` then uses it instead of guessing from the
        skeleton (:func:`animkit.rig.units.meters_per_unit`).
    """
    opts = dataclasses.replace(options or BakeOptions(), **fields)
    opts = dataclasses.replace(opts, matrices=False, frames=None, start=None, end=None, step=None, times=None,
                               fps=None).check()
    F = motion.n_frames
    t = motion.times if times is None else np.asarray(times, dtype=float).reshape(-1)
    if t.shape != (F,):
        raise InvalidInputError(f"times must have shape ({F},), got {t.shape}")
    rate = motion.fps if fps is None else float(fps)
    src_up = opts.source_up
    up = opts.up or src_up
    up_axis = _AXIS[up]
    m = motion
    factor = 1.0
    units = "file"
    if opts.to_meters:
        if meters_per_unit is not None:
            factor, how = float(meters_per_unit), "the format"
        else:
            factor, how = _meters_per_unit(m.skeleton, _AXIS[src_up])
        units = f"m (from {how})"
        m = scale_motion(m, factor)
    elif opts.scale is not None:
        factor = float(opts.scale)
        units = "file x scale"
        m = scale_motion(m, factor)
    m = change_up_axis(m, src_up, up)
    if opts.face is not None and F:
        m = _face(m, opts.face, up_axis)
    sk = m.skeleton
    J = sk.n_bones
    ep = np.zeros(0, dtype=np.int64) if end_parents is None else np.asarray(end_parents, dtype=np.int64)
    eo = np.zeros((0, 3)) if end_offsets is None else np.asarray(end_offsets, dtype=float).reshape(-1, 3) * factor
    en = () if end_names is None else tuple(end_names)
    E = ep.size
    dt: Any = np.float32 if opts.dtype == "float32" else np.float64
    need_world_pos = (opts.positions or opts.velocities or opts.root_translation or opts.foot_contacts
                      or opts.root_relative)
    pos = np.empty((F, J, 3)) if need_world_pos else None
    rot_shape = {"quat": (4,), "6d": (6,), "axis-angle": (3,), "matrix": (3, 3)}
    rot = np.empty((F, J, *rot_shape[opts.rotations]), dtype=dt) if opts.rotations else None
    end_pos = np.empty((F, E, 3)) if opts.end_sites else None
    tips = np.empty((F, J, 3)) if opts.foot_contacts else None  # bone tips: the toe point of a foot without toes
    tr = m.translations
    for a in range(0, F, _FK_CHUNK):
        b = min(F, a + _FK_CHUNK)
        fk = forward_kinematics(sk, m.rotations[a:b], None if tr is None else tr[a:b])
        w = fk.local_from_bone
        if pos is not None:
            pos[a:b] = w[..., :3, 3]
        if tips is not None:
            tips[a:b] = fk.tips
        if rot is not None:
            r = w[..., :3, :3] if opts.rotation_space == "world" else fk.parent_from_bone[..., :3, :3]
            rot[a:b] = _rotation_repr(r, opts.rotations or "")
        if end_pos is not None and E:
            we = w[:, ep]  # (n, E, 4, 4): End Sites rotate with their parent
            end_pos[a:b] = np.einsum("fejk,ek->fej", we[..., :3, :3], eo) + we[..., :3, 3]
        if progress is not None:
            progress("forward kinematics", b, F)
    if rot is not None and opts.rotations == "quat":
        rot = _continuous_quats(rot)
    out: dict[str, np.ndarray] = {
        "schema": np.array(SCHEMA),
        "source": np.array(source),
        "joint_names": np.array(sk.names, dtype=str).reshape(J),
        "joint_parents": np.asarray(sk.parents, dtype=np.int64),
        "fps": np.array(rate, dtype=np.float64),
        "times": t.astype(np.float64),
        "units": np.array(units),
        "scale": np.array(factor, dtype=np.float64),
        "up": np.array(up),
    }
    root = sk.roots[0] if J else 0
    root_pos = None if pos is None else pos[:, root].copy()
    if pos is not None and tips is not None:
        out.update(_foot_contacts(m, pos, tips, t, rate, opts.feet_joints, src_up, up))
    if opts.root_relative and pos is not None and root_pos is not None:
        pos -= root_pos[:, None]
        if end_pos is not None:
            end_pos -= root_pos[:, None]
    if opts.positions and pos is not None:
        out["positions"] = pos.astype(dt, copy=False)
    if rot is not None:
        out["rotations"] = rot
        out["rotation_format"] = np.array(opts.rotations)
        out["rotation_space"] = np.array(opts.rotation_space)
    if opts.root_translation and root_pos is not None:
        out["root_translation"] = root_pos.astype(dt)
    if opts.velocities and pos is not None:
        vel: Any = np.gradient(pos, t, axis=0) if F >= 2 else np.zeros_like(pos)
        out["velocities"] = np.asarray(vel).astype(dt)
    if opts.end_sites:
        out["end_names"] = np.array(en, dtype=str).reshape(E)
        out["end_parents"] = ep
        out["end_positions"] = (np.zeros((F, 0, 3)) if end_pos is None else end_pos).astype(dt)
    out["options"] = np.array(json.dumps(opts.to_dict(), sort_keys=True))
    return out


def _rotation_repr(r: Array, fmt: str) -> Array:
    """Rotation matrices (..., 3, 3) in the representation ``fmt`` (see ``docs/dataset.md``)."""
    if fmt == "matrix":
        return r
    if fmt == "6d":  # Zhou et al. 2019: the first two columns, first column first
        return np.concatenate([r[..., :, 0], r[..., :, 1]], axis=-1)
    q = quat_from_matrix(r)
    if fmt == "quat":
        return q
    return quat_log(q)  # axis-angle: rotation vector, angle in [0, pi]


def _continuous_quats(q: Array) -> Array:
    """Flip signs so that each joint's quaternions stay in one hemisphere from frame to frame (q and -q are the
    same rotation); the first frame has w >= 0."""
    if q.shape[0] == 0:
        return q
    s: Any = np.ones(q.shape[:-1], dtype=q.dtype)
    s[0] = np.where(q[0, ..., 3] < 0, -1, 1)
    if q.shape[0] > 1:
        d = np.einsum("fjk,fjk->fj", q[1:], q[:-1])
        s[1:] = np.where(d < 0, -1, 1)
    s = np.cumprod(s, axis=0)
    out: NDArray[np.floating[Any]] = q * s[..., None]
    return out


# ================================================================================================ facing
_HIP_PAIRS = (("leftupleg", "rightupleg"), ("lefthip", "righthip"), ("leftthigh", "rightthigh"),
              ("left_hip", "right_hip"), ("l_hip", "r_hip"), ("lhip", "rhip"), ("lthigh", "rthigh"),
              ("l_thigh", "r_thigh"), ("leftarm", "rightarm"), ("leftshoulder", "rightshoulder"))


def hip_pair(names: tuple[str, ...]) -> tuple[int, int] | None:
    """Indices of the (left, right) hip joints by name (``LeftUpLeg``/``RightUpLeg``, ``LeftHip``, ``lThigh``,
    ``L_Hip``, ``mixamorig:LeftUpLeg`` ...; shoulders as a fallback), or None."""
    low = {n.lower().split(":")[-1]: j for j, n in enumerate(names)}
    for a, b in _HIP_PAIRS:
        if a in low and b in low:
            return low[a], low[b]
    return None


def heading(positions: Array, world_rotation: Array, hips: tuple[int, int] | None, up_axis: int,
            source_forward: Array) -> Array:
    """Horizontal unit facing direction (..., 3) of poses.

    With hips ``(left, right)``: ``forward = (left - right) x up`` (a Y-up character facing +Z has its left hip
    at +X), projected on the ground.  Without: the first root's rotation ``world_rotation`` (..., 3, 3) applied
    to ``source_forward`` (its rest facing), projected.
    """
    up = np.zeros(3)
    up[up_axis] = 1.0
    if hips is not None:
        f = np.cross(positions[..., hips[0], :] - positions[..., hips[1], :], up)
    else:
        f = world_rotation @ source_forward
    f = f - f[..., up_axis, None] * up
    n = np.linalg.norm(f, axis=-1, keepdims=True)
    if np.any(n < 1e-12):
        raise InvalidInputError("the first frame has no horizontal heading (hips aligned with the up axis)")
    heading: NDArray[np.floating[Any]] = f / n
    return heading


def _face(m: Motion, face: str, up_axis: int) -> Motion:
    sk = m.skeleton
    root = sk.roots[0]
    fk = forward_kinematics(sk, m.rotations[:1], None if m.translations is None else m.translations[:1])
    w = fk.local_from_bone[0]
    fwd_rest = np.zeros(3)
    fwd_rest[2 if up_axis == 1 else 1] = 1.0 if up_axis == 1 else -1.0  # +Z for Y-up, -Y for Z-up
    f = heading(w[:, :3, 3], w[root, :3, :3], hip_pair(sk.names), up_axis, fwd_rest)
    target = np.zeros(3)
    target[_AXIS[face[1]]] = 1.0 if face[0] == "+" else -1.0
    up = np.zeros(3)
    up[up_axis] = 1.0
    angle = float(np.arctan2(np.dot(up, np.cross(f, target)), np.dot(f, target)))
    return rotate_motion(m, rotation_about_axis(up_axis, angle), pivot=w[root, :3, 3])


# ================================================================================================ foot contacts
def _foot_contacts(motion: Motion, positions: Array, tips: Array, times: Array, rate: float,
                   feet_joints: str | None, src_up: str, up: str) -> dict[str, NDArray[Any]]:
    """The contact arrays of :func:`animkit.cleanup.contact_arrays` for the baked rows (positions and tips
    (F, J, 3) from the bake's own forward kinematics), which must be evenly spaced in time (one row: ``1 / rate``
    seconds).

    The skeleton's rest pose (where the detector measures the body height and finds the legs) stays in the
    file's frame while the rows are in the output's, so the points are turned back to the file's up axis first
    (the facing turn is about the vertical and the scale is in body heights: neither changes a contact).
    """
    from ..cleanup import contact_arrays

    dt = 1.0 / rate
    if times.size >= 2:
        step = np.diff(times)
        dt = float(step[0])
        if not dt > 0 or np.ptp(step) > 1e-6 * dt:
            raise InvalidInputError("foot contacts need evenly spaced frames (speeds are measured frame to frame); "
                                    "select frames with start / end / step instead of a frame list")
    m = dataclasses.replace(motion, frame_time=dt)
    if up != src_up:
        r = up_axis_rotation(src_up, up)  # output = r @ file, so file = r^T @ output: rows @ r
        positions, tips = positions @ r, tips @ r
    return contact_arrays(m, feet_joints, up_axis=_AXIS[src_up], points=(positions, tips))


# ================================================================================================ matrices
def _bake_matrices(path: Path, opts: BakeOptions, progress: Progress | None) -> dict[str, np.ndarray]:
    kind = _file_kind(path)
    if kind == "gltf":
        if opts.frames is not None or opts.start is not None or opts.end is not None or opts.step is not None:
            raise InvalidInputError("frames / start / end / step are for BVH; use times or fps for glTF")
        from .gltf import bake as gltf_bake

        times = None if opts.times is None else np.array(opts.times, dtype=float)
        if progress is not None:
            progress("baking glTF nodes", 0, 1)
        baked = gltf_bake(path, opts.animation, times, opts.fps)
        if progress is not None:
            progress("baking glTF nodes", 1, 1)
        return baked
    if opts.fps is not None or opts.times is not None or opts.animation is not None:
        raise InvalidInputError("animation / times / fps with matrices are for glTF; use frames or start/end/step")
    from .bvh import read_bvh

    cb = None if progress is None else (lambda done, tot: progress("reading frames", done, tot))
    d = read_bvh(path, position_mode=opts.position_mode, progress=cb)
    idx = select_frames(d.motion.n_frames, opts)
    m, sk = d.motion, d.skeleton
    F, J, E = len(idx), sk.n_bones, len(d.end_sites)
    joint_world = np.empty((F, J, 4, 4))
    end_world = np.empty((F, E, 4, 4))
    ep, eo = d.end_parents, d.end_offsets
    for a in range(0, F, _FK_CHUNK):
        sel = idx[a:a + _FK_CHUNK]
        t = None if m.translations is None else m.translations[sel]
        w = forward_kinematics(sk, m.rotations[sel], t).local_from_bone
        joint_world[a:a + len(sel)] = w
        if E:
            ew = w[:, ep]  # a copy (fancy indexing); End Sites rotate with their parent
            ew[..., :3, 3] = np.einsum("fejk,ek->fej", ew[..., :3, :3], eo) + ew[..., :3, 3]
            end_world[a:a + len(sel)] = ew
        if progress is not None:
            progress("forward kinematics", min(F, a + _FK_CHUNK), F)
    return {
        "joint_names": np.array(sk.names, dtype=str),
        "joint_parents": np.asarray(sk.parents, dtype=np.int64),
        "frames": idx,
        "times": idx * m.frame_time,
        "joint_world": joint_world,
        "end_names": np.array(d.end_names, dtype=str).reshape(E),
        "end_world": end_world,
    }


# ================================================================================================ writing
def _check_output(out: Path, arrays: Mapping[str, np.ndarray] | None = None) -> str:
    s = out.suffix.lower()
    if s not in OUTPUT_SUFFIXES:
        raise InvalidInputError(f"output must be {', '.join(OUTPUT_SUFFIXES)}, got {out.name!r} (a bake is never "
                                "written under another suffix)")
    return s


def check_output_for(out: str | os.PathLike[str], options: BakeOptions) -> None:
    """Refuse an output file the options cannot fill (before any work): a ``.csv`` / ``.parquet`` table holds
    joint positions only; a missing folder."""
    p = Path(out)
    s = _check_output(p)
    if s in (".csv", ".parquet"):
        if options.matrices or not options.positions or not options.wants_only_positions:
            raise InvalidInputError(f"a {s} bake is a table of joint positions (one row per frame); rotations, "
                                    "velocities, contacts, end sites and matrices need .npz")
        if options.compress:
            raise InvalidInputError("compress is for .npz")
        if s == ".parquet":
            _pyarrow()
    if not p.resolve().parent.is_dir():
        raise InvalidInputError(f"output folder {str(p.parent)!r} does not exist")
    from .._fileio import resolve_output

    resolve_output(p)  # a device node, FIFO or folder is refused now, not after the work


def _pyarrow() -> Any:
    try:
        import pyarrow
        import pyarrow.parquet
    except ImportError as err:
        raise MissingDependencyError("a .parquet bake needs pyarrow: pip install pyarrow "
                                     "(or pip install 'animkit[datasets]')") from err
    return pyarrow


def save_bake(out: str | os.PathLike[str], arrays: Mapping[str, np.ndarray], *, compress: bool = False) -> None:
    """Write baked arrays atomically by the suffix of ``out``.

    ``.npz``: every array (``compress``: zip-deflated).  ``.csv``: a header ``frame,time,<joint>.x,<joint>.y,
    <joint>.z,...`` and one row per frame (``%.9g``, exact for float32).  ``.parquet``: the same columns
    (pyarrow).  A table needs ``positions``.
    """
    p = Path(out)
    s = _check_output(p)
    if s == ".npz":
        with atomic_write(p, "wb") as fh:
            (np.savez_compressed if compress else np.savez)(fh, **arrays)  # type: ignore[arg-type]
        return
    if "positions" not in arrays:
        raise InvalidInputError(f"a {s} bake is a table of joint positions; these arrays have none")
    pos = np.asarray(arrays["positions"])
    F, J = pos.shape[:2]
    names = [str(n) for n in np.asarray(arrays["joint_names"]).reshape(-1)]
    cols = [f"{n}.{a}" for n in names for a in "xyz"]
    times = np.asarray(arrays["times"], dtype=float)
    if s == ".csv":
        table = np.concatenate([np.arange(F)[:, None].astype(float), times[:, None], pos.reshape(F, 3 * J)], axis=1)
        with atomic_write(p, "w", encoding="utf-8", newline="\n") as fh:
            fh.write(",".join(["frame", "time", *cols]) + "\n")
            fmt = ",".join(["%d", "%.17g"] + ["%.9g"] * (3 * J)) + "\n"
            for a in range(0, F, 4096):
                fh.write("".join(fmt % tuple(r) for r in table[a:a + 4096].tolist()))
        return
    pa = _pyarrow()
    flat = pos.reshape(F, 3 * J)
    data = {"frame": pa.array(np.arange(F, dtype=np.int64)), "time": pa.array(times)}
    for k, c in enumerate(cols):
        data[c] = pa.array(np.ascontiguousarray(flat[:, k]))
    tbl = pa.table(data)
    with atomic_write(p, "wb") as fh:
        pa.parquet.write_table(tbl, fh)


def load_bake(path: str | os.PathLike[str]) -> dict[str, np.ndarray]:
    """Read a ``.npz`` bake back into a dict (0-d string arrays stay arrays; ``str(d["schema"])``)."""
    p = Path(path)
    try:
        with np.load(p, allow_pickle=False) as z:
            return {k: z[k] for k in z.files}
    except (OSError, ValueError) as err:
        raise InputFileError(f"not a readable .npz bake: {err}", p) from err


def bake_file(src: str | os.PathLike[str], out: str | os.PathLike[str], options: BakeOptions | None = None, *,
              progress: Progress | None = None, **fields: Any) -> dict[str, np.ndarray]:
    """:func:`bake` ``src`` and :func:`save_bake` the arrays to ``out`` (checked before reading); returns them."""
    opts = dataclasses.replace(options or BakeOptions(), **fields).check()
    check_output_for(out, opts)
    arrays = bake(src, opts, progress=progress)
    save_bake(out, arrays, compress=opts.compress)
    return arrays
