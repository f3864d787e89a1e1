"""Fuzz targets for animkit's file readers: BVH, glTF / GLB and JSON rigs.

Each target writes the input to a file in a private temporary folder (on ``/dev/shm`` when there is one) and
reads it with :func:`animkit.load` as ``animkit info`` / ``convert`` / ``edit`` do (default options: loading samples
nothing, so memory follows the file).  The contract checked:

* only animkit's own errors (:class:`animkit.errors.AnimkitError` and its subclasses) come out; any other
  exception is a crash;
* any warning that is not an :class:`animkit.errors.AnimkitWarning` (e.g. numpy's ``RuntimeWarning: overflow``,
  a sign of silent NaNs) is raised as an error, hence a crash;
* no hang (the runner gives libFuzzer ``-timeout``) and memory in proportion to the input (``-rss_limit_mb`` and an
  address-space limit set by the runner).

Usage: ``python fuzz/targets.py TARGET [libFuzzer options and corpus folders]`` runs atheris (see
``fuzz/run.py`` for the runner that CI and campaigns use); ``python fuzz/targets.py TARGET --seeds DIR`` writes
the seed corpus, built at run time from ``tests/data`` and ``src/animkit/data``.
"""

from __future__ import annotations

import json
import os
import shutil
import struct
import sys
import tempfile
import warnings
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "tests" / "data"
TARGETS = ("bvh", "gltf", "rig")
MAX_SEED_BYTES = 48 << 10

_SRC = ROOT / "src"
if _SRC.is_dir() and str(_SRC) not in sys.path:  # the checkout's animkit, also when installed elsewhere
    sys.path.insert(0, str(_SRC))


def _import_animkit() -> None:
    """Import every module the readers reach (atheris instruments what is imported inside its context)."""
    import animkit.animation
    import animkit.animation.binding
    import animkit.animation.paths
    import animkit.io
    import animkit.io._gltf_anim
    import animkit.io._gltf_convert
    import animkit.io._gltf_read
    import animkit.io._gltf_rig
    import animkit.io._gltf_vrm
    import animkit.io.bvh
    import animkit.io.gltf
    import animkit.io.rigjson
    import animkit.rig
    import animkit.splines
    import animkit.transforms  # noqa: F401


# ---------------------------------------------------------------------------------------------------- targets

# Crashes already found and reported whose fix belongs to other work: (exception class name, the innermost
# animkit function in the traceback).  The fuzzer skips them so that it keeps looking for new ones; the stored
# inputs in tests/data/fuzz still fail their regression test (which runs without this list) until fixed.
KNOWN_OPEN: dict[tuple[str, str], str] = {}

_TMP: Path | None = None


def _tmpdir() -> Path:
    global _TMP
    if _TMP is None:
        given = os.environ.get("ANIMKIT_FUZZ_TMP")  # the runner's, removed by it (libFuzzer exits abruptly)
        if given:
            _TMP = Path(given)
            _TMP.mkdir(parents=True, exist_ok=True)
        else:
            base = "/dev/shm" if os.path.isdir("/dev/shm") and os.access("/dev/shm", os.W_OK) else None
            _TMP = Path(tempfile.mkdtemp(prefix="animkit-fuzz-", dir=base))
    return _TMP


def _innermost_animkit_function(err: BaseException) -> str:
    tb = err.__traceback__
    name = ""
    while tb is not None:
        if "animkit" in tb.tb_frame.f_code.co_filename and "fuzz" not in tb.tb_frame.f_code.co_filename:
            name = tb.tb_frame.f_code.co_name
        tb = tb.tb_next
    return name


def _read(data: bytes, suffix: str, *, skip_known: bool = True) -> None:
    from animkit.errors import AnimkitError, AnimkitWarning
    from animkit.io import load

    folder = _tmpdir()
    for p in folder.iterdir():  # a .gltf may have had us write nothing else, but keep the folder clean
        p.unlink()
    path = folder / f"input{suffix}"
    path.write_bytes(data)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        warnings.simplefilter("ignore", AnimkitWarning)
        try:
            load(path)
        except AnimkitError:
            pass
        except Exception as err:
            if not (skip_known and (type(err).__name__, _innermost_animkit_function(err)) in KNOWN_OPEN):
                raise


def _suffix(target: str, data: bytes) -> str:
    if target == "gltf":
        return ".glb" if data[:4] == b"glTF" else ".gltf"
    return {"bvh": ".bvh", "rig": ".json"}[target]


def check(target: str, data: bytes) -> None:
    """Run one input through ``target`` with no known crash skipped (what the regression tests use)."""
    _read(data, _suffix(target, data), skip_known=False)


def target_bvh(data: bytes) -> None:
    _read(data, ".bvh")


def target_gltf(data: bytes) -> None:
    _read(data, _suffix("gltf", data))


def target_rig(data: bytes) -> None:
    _read(data, ".json")


TARGET_FUNCTIONS: dict[str, Callable[[bytes], None]] = {"bvh": target_bvh, "gltf": target_gltf, "rig": target_rig}


# ------------------------------------------------------------------------------------------------------ seeds


def _bvh_seeds() -> Iterator[tuple[str, bytes]]:
    yield "tiny.bvh", (b"HIERARCHY\nROOT Hips\n{\n OFFSET 0 0 0\n CHANNELS 6 Xposition Yposition Zposition "
                       b"Zrotation Xrotation Yrotation\n JOINT Knee\n {\n  OFFSET 0 -1 0\n  CHANNELS 3 Zrotation "
                       b"Xrotation Yrotation\n  End Site\n  {\n   OFFSET 0 -1 0\n  }\n }\n}\nMOTION\nFrames: 2\n"
                       b"Frame Time: 0.0333333\n0 1 0 0 0 0 10 0 0\n0 1 0 5 0 0 20 0 0\n")
    for p in sorted((DATA / "bvh").glob("*.bvh")):
        head, _, motion = p.read_bytes().partition(b"MOTION")
        lines = motion.split(b"\n")
        frames = [ln for ln in lines[3:] if ln.strip()][:3]  # header lines: "", Frames, Frame Time
        yield p.name, head + b"MOTION\nFrames: 3\n" + lines[2] + b"\n" + b"\n".join(frames) + b"\n"


def _glb_from_embedded(doc: dict[str, Any]) -> bytes | None:
    """The GLB twin of a .gltf whose buffers are data: URIs (buffers joined into the BIN chunk)."""
    import base64

    bufs = doc.get("buffers", [])
    if not bufs or not all(str(b.get("uri", "")).startswith("data:") for b in bufs):
        return None
    blobs, starts, pos = [], [], 0
    for b in bufs:
        raw = base64.b64decode(b["uri"].split(",", 1)[1])[: b["byteLength"]]
        raw += b"\0" * (-len(raw) % 4)
        starts.append(pos)
        blobs.append(raw)
        pos += len(raw)
    d = json.loads(json.dumps(doc))
    d["buffers"] = [{"byteLength": pos}]
    for v in d.get("bufferViews", []):
        v["byteOffset"] = v.get("byteOffset", 0) + starts[v["buffer"]]
        v["buffer"] = 0
    j = json.dumps(d, separators=(",", ":")).encode()
    j += b" " * (-len(j) % 4)
    b = b"".join(blobs)
    body = struct.pack("<II", len(j), 0x4E4F534A) + j + struct.pack("<II", len(b), 0x004E4942) + b
    return struct.pack("<III", 0x46546C67, 2, 12 + len(body)) + body


def _gltf_seeds() -> Iterator[tuple[str, bytes]]:
    for p in sorted((DATA / "gltf").rglob("*.gl*")):
        if p.suffix not in (".glb", ".gltf") or p.stat().st_size > MAX_SEED_BYTES:
            continue
        raw = p.read_bytes()
        if p.suffix == ".gltf":
            doc = json.loads(raw)
            if not all(str(b.get("uri", "")).startswith("data:") for b in doc.get("buffers", [])):
                continue  # external .bin files are not beside the fuzz input
            glb = _glb_from_embedded(doc)
            if glb is not None:
                yield p.stem + ".from-embedded.glb", glb
        yield p.name, raw


def _rig_seeds() -> Iterator[tuple[str, bytes]]:
    yield "humanoid.rig.json", (ROOT / "src" / "animkit" / "data" / "humanoid.rig.json").read_bytes()
    yield "four-kinds.rig.json", json.dumps({
        "format": "animkit-rig", "version": 1, "name": "arm", "base": [0, 0, 0],
        "bones": [{"name": "upper", "parent": None, "extent": [0, 0.3, 0], "joint": "ball",
                   "limits": {"x": [-90, 90], "y": [-45, 45], "z": [-30, 30]}},
                  {"name": "lower", "parent": "upper", "extent": [0, 0.25, 0], "joint": "hinge", "axis": "x",
                   "limits": [-150, 0], "radius": 0.04, "roll": 10},
                  {"name": "slide", "parent": "lower", "extent": [0, 0.1, 0], "joint": "piston",
                   "axis": [0, 1, 0], "limits": {"x": [0, 0.2]}},
                  {"name": "tip", "parent": "slide", "extent": [0.1, 0, 0], "joint": "fixed"}]}).encode()


SEEDS: dict[str, Callable[[], Iterator[tuple[str, bytes]]]] = {"bvh": _bvh_seeds, "gltf": _gltf_seeds,
                                                               "rig": _rig_seeds}


def seeds(target: str) -> list[tuple[str, bytes]]:
    """The seed inputs of ``target`` as (name, bytes), built from the repository's own data files."""
    return list(SEEDS[target]())


def write_seeds(target: str, folder: str | os.PathLike[str]) -> int:
    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    for p in out.iterdir():
        p.unlink()
    items = seeds(target)
    for name, data in items:
        (out / name).write_bytes(data)
    return len(items)


# ------------------------------------------------------------------------------------------------------- main


def main(argv: list[str]) -> int:
    if len(argv) < 2 or argv[1] not in TARGETS:
        print(f"usage: {argv[0]} {{{','.join(TARGETS)}}} [--seeds DIR | libFuzzer args...]", file=sys.stderr)
        return 2
    target = argv[1]
    if len(argv) >= 4 and argv[2] == "--seeds":
        print(write_seeds(target, argv[3]))
        return 0
    try:
        import atheris
    except ImportError:
        print('atheris is not installed: pip install -e ".[fuzz]"', file=sys.stderr)
        return 2
    with atheris.instrument_imports(include=["animkit"]):
        _import_animkit()
    fn = TARGET_FUNCTIONS[target]
    try:
        atheris.Setup([argv[0], *argv[2:]], fn)
        atheris.Fuzz()
    finally:
        if _TMP is not None:
            shutil.rmtree(_TMP, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
