"""Packed datasets: every baked clip of a batch in one HDF5 file, ragged clips behind an offsets index.

Layout (``animkit.pack/1``; reading it needs numpy and h5py only, see ``docs/dataset.md`` for a data loader)::

    /                      attrs: schema, bake_schema, options (JSON), n_clips, n_skeletons
    /clips/source   (N,)   str     input file of each clip
    /clips/output   (N,)   str     its .npz beside the pack
    /clips/skeleton (N,)   int64   which /skeletons/<k> the clip belongs to
    /clips/start    (N,)   int64   first row of the clip in that skeleton's frame arrays
    /clips/stop     (N,)   int64   one past its last row
    /clips/fps      (N,)   float64
    /clips/scale    (N,)   float64 length factor applied (1 without --scale / --to-meters)
    /skeletons/<k>/joint_names (J,) str, joint_parents (J,) int64 (and end_names, end_parents, foot_names,
                                                                  foot_joints)
    /skeletons/<k>/offsets (n_k + 1,) int64   row offsets of its clips: clip i of the group is rows
                                              offsets[i]:offsets[i+1]
    /skeletons/<k>/clips   (n_k,) int64       global clip index of each
    /skeletons/<k>/<key>   (T_k, ...)         every per-frame array of the bake (times, positions, rotations,
                                              velocities, ...), the group's clips concatenated along frames
    /manifest              str                the batch manifest (JSON lines)

Clips of different joint layouts (mixed skeletons) go to different groups, so every array of a group is one dense
block.  The file is written to a temporary name and renamed when complete.
"""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .._fileio import atomic_write
from ..errors import InvalidInputError, MissingDependencyError
from .bake import FRAME_KEYS, SCHEMA, BakeOptions, load_bake

__all__ = ["PACK_SCHEMA", "check_pack_path", "write_pack"]

PACK_SCHEMA = "animkit.pack/1"
_STATIC = ("joint_names", "joint_parents", "end_names", "end_parents", "foot_names", "foot_joints", "node_names")
_PER_FRAME = (*FRAME_KEYS, "frames", "joint_world", "end_world", "node_world")  # the last three: --matrices


def _h5py() -> Any:
    try:
        import h5py
    except ImportError as err:
        raise MissingDependencyError("--pack needs h5py: pip install h5py (or pip install 'animkit[datasets]')"
                                     ) from err
    return h5py


def check_pack_path(path: str | os.PathLike[str]) -> Path:
    """Refuse a pack path that is not ``.h5`` / ``.hdf5`` in an existing folder, or without h5py (before work)."""
    p = Path(path)
    if p.suffix.lower() not in (".h5", ".hdf5"):
        raise InvalidInputError(f"--pack must name an .h5 file, got {p.name!r}")
    if not p.resolve().parent.is_dir():
        raise InvalidInputError(f"--pack: folder {str(p.parent)!r} does not exist")
    _h5py()
    return p.resolve()


def write_pack(path: str | os.PathLike[str], out_dir: str | os.PathLike[str], records: Sequence[dict[str, Any]],
               options: BakeOptions) -> Path:
    """Pack the ``.npz`` outputs of the ``ok`` / ``skipped`` records (paths relative to ``out_dir``) into one
    HDF5 file (layout in the module docstring); one clip in memory at a time.  Returns the path."""
    h5py = _h5py()
    p = check_pack_path(path)
    base = Path(out_dir)
    done = [r for r in records if r.get("status") in ("ok", "skipped")]
    groups: dict[str, list[int]] = {}
    for i, r in enumerate(done):
        groups.setdefault(str(r.get("skeleton")), []).append(i)
    skel_of = np.zeros(len(done), dtype=np.int64)
    start = np.zeros(len(done), dtype=np.int64)
    stop = np.zeros(len(done), dtype=np.int64)
    fps = np.zeros(len(done))
    scale = np.ones(len(done))
    str_dt = h5py.string_dtype()
    with atomic_write(p, "w+b") as fh, h5py.File(fh, "w") as f:
        f.attrs["schema"] = PACK_SCHEMA
        f.attrs["bake_schema"] = SCHEMA
        f.attrs["options"] = json.dumps(options.to_dict(), sort_keys=True)
        f.attrs["n_clips"] = len(done)
        f.attrs["n_skeletons"] = len(groups)
        for k, members in enumerate(groups.values()):
            g = f.create_group(f"skeletons/{k}")
            frames = [int(done[i]["frames"]) for i in members]
            offsets = np.concatenate([[0], np.cumsum(frames)]).astype(np.int64)
            g["offsets"] = offsets
            g["clips"] = np.array(members, dtype=np.int64)
            total = int(offsets[-1])
            dsets: dict[str, Any] = {}
            for m, i in enumerate(members):
                z = load_bake(base / done[i]["output"])
                if m == 0:
                    for key in _STATIC:
                        if key in z:
                            a = z[key]
                            g.create_dataset(key, data=a.astype(object) if a.dtype.kind == "U" else a,
                                             dtype=str_dt if a.dtype.kind == "U" else a.dtype)
                    for key in _PER_FRAME:
                        if key in z:
                            arr = z[key]
                            chunk = (min(max(total, 1), 4096), *arr.shape[1:])
                            dsets[key] = g.create_dataset(key, shape=(total, *arr.shape[1:]), dtype=arr.dtype,
                                                          chunks=chunk if total else None,
                                                          compression="gzip" if options.compress else None)
                if len(z["times"]) != frames[m]:
                    raise InvalidInputError(f"{done[i]['output']}: {len(z['times'])} frames, the manifest says "
                                            f"{frames[m]}")
                lo, hi = int(offsets[m]), int(offsets[m + 1])
                for key, ds in dsets.items():
                    ds[lo:hi] = z[key]
                skel_of[i], start[i], stop[i] = k, lo, hi
                fps[i] = float(z["fps"]) if "fps" in z else np.nan
                scale[i] = float(z["scale"]) if "scale" in z else 1.0
        c = f.create_group("clips")
        c.create_dataset("source", data=np.array([r["path"] for r in done], dtype=object), dtype=str_dt)
        c.create_dataset("output", data=np.array([r["output"] for r in done], dtype=object), dtype=str_dt)
        c["skeleton"], c["start"], c["stop"], c["fps"], c["scale"] = skel_of, start, stop, fps, scale
        f.create_dataset("manifest", data="".join(json.dumps(r, sort_keys=True) + "\n" for r in records),
                         dtype=str_dt)
    return p
