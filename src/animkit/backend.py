"""One policy for compiled kernels: every hot call runs numpy or numba, decided here and nowhere else.

Choosing
--------
* The caller's ``backend=`` keyword (``"auto"``, ``"numpy"`` or ``"numba"``) wins; ``None`` means "what the
  environment says".
* The environment variable ``ANIMKIT_BACKEND`` (``auto`` | ``numpy`` | ``numba``, default ``auto``) is read at
  every call, so a test or a user can change it while a process runs.  There is no global setter.
* ``"numba"`` always takes the compiled kernel (an error naming the ``fast`` extra when numba is missing);
  ``"numpy"`` never does.
* ``"auto"`` takes numba only when it pays, *counting the cost of getting the kernel ready*
  (:func:`readying_seconds`): importing numba (:data:`IMPORT_SECONDS`), starting numba's runtime when this is the
  first compiled kernel of the process (:data:`RUNTIME_SECONDS`), then loading the kernel from numba's on-disk
  cache (``Kernel.load_seconds``) or, on a first run, compiling it (``Kernel.compile_seconds``), all in seconds.
  Each kernel declares what numpy and numba cost per unit of work (a :class:`Kernel`, measured on the benchmark
  machine); the policy adds up the numpy work this process has already done with a kernel, and switches to numba
  once the time numba would have saved on that work covers the cost of readying it (the ski-rental rule: never
  more than about twice the better choice's cost).  A kernel once compiled or loaded in this process is ready,
  and from then on ``auto`` uses it for every call of at least ``Kernel.min_work``.  So a one-shot command on a
  small file never imports numba, a long job (a batch, the editor) moves to compiled kernels as soon as they pay,
  and installing the ``fast`` extra never makes a command markedly slower, first run included.

Compiled kernels are cached on disk by numba (``cache=True``, beside their module in ``__pycache__``, or under
``NUMBA_CACHE_DIR``); :func:`cached_on_disk` looks for that cache without importing numba.

Threads
-------
:func:`use_threads` decides whether a parallel numba kernel may use numba's threads: not for small work, and not
while the 1-minute load average leaves no idle core (a parallel loop waits for its slowest thread, so on a busy
machine two threads measured 5-20x slower than one).
"""

from __future__ import annotations

import importlib.util
import os
import sys
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from .errors import InvalidInputError, MissingDependencyError

__all__ = [
    "BACKENDS",
    "ENV_VAR",
    "Kernel",
    "cached_on_disk",
    "choose",
    "mark_ready",
    "numba_available",
    "readying_seconds",
    "requested",
    "use_threads",
]

BACKENDS: tuple[str, ...] = ("auto", "numpy", "numba")
ENV_VAR = "ANIMKIT_BACKEND"

Choice = Literal["numpy", "numba"]

# Measured by `python benchmarks/run.py backend` on the shared 2-core machine (numba 0.68), medians of fresh
# processes in two runs: `import numba` 0.45 s and 0.78 s; what the first compiled kernel of a process costs beyond
# its own load (numba's runtime and LLVM start, paid once) 0.98 s and 1.51 s.  A kernel's `load_seconds` is what
# loading it costs after that (0.01-0.17 s).  docs/design.md, "Backend policy", has the table.
IMPORT_SECONDS = 0.6
RUNTIME_SECONDS = 1.2
# below this much parallel work one thread is as fast as two (thread start-up and the final barrier dominate)
PARALLEL_MIN_WORK = 50_000


@dataclass(frozen=True)
class Kernel:
    """What the policy needs to know about one compiled kernel (or one family compiled together).

    Parameters
    ----------
    name : str
        Label, e.g. ``"rig.fk"``; one :class:`Kernel` object per kernel family, defined beside its call site.
    module : str
        Dotted name of the module holding the ``@numba.njit(cache=True)`` functions (used to find numba's disk
        cache without importing numba).
    numpy_seconds : float
        Seconds the numpy twin takes per unit of work (the unit is the call site's: frames x joints, vertices,
        queries...).
    numba_seconds : float
        Seconds the compiled kernel takes per unit of work, once loaded.
    compile_seconds : float
        Seconds to compile the kernel cold (first run, no disk cache), beyond numba's runtime start.
    load_seconds : float
        Seconds to load it from numba's disk cache, beyond numba's runtime start (:data:`RUNTIME_SECONDS`).
    min_work : float
        Work below which even a ready compiled kernel loses to numpy (call overhead, argument packing).
    """

    name: str
    module: str
    numpy_seconds: float
    numba_seconds: float
    compile_seconds: float
    load_seconds: float = 0.1
    min_work: float = 0.0


_lock = threading.Lock()
_ready: set[str] = set()  # kernels compiled or loaded in this process
_numpy_work: dict[str, float] = {}  # numpy work done so far per kernel (auto mode)
_available: bool | None = None
_disk: dict[str, bool] = {}


def numba_available() -> bool:
    """True when numba can be imported (checked once per process, without importing it)."""
    global _available
    if _available is None:
        try:
            _available = importlib.util.find_spec("numba") is not None
        except (ImportError, ValueError):  # pragma: no cover - broken installs
            _available = False
    return _available


def requested(backend: str | None = None) -> str:
    """The backend asked for: ``backend`` when given, else ``$ANIMKIT_BACKEND``, else ``"auto"`` (validated).

    Raises
    ------
    InvalidInputError
        An unknown name, from the argument or from the environment variable (named).
    """
    if backend is None:
        raw = os.environ.get(ENV_VAR, "").strip().lower() or "auto"
        if raw not in BACKENDS:
            raise InvalidInputError(f"environment variable {ENV_VAR} must be one of {', '.join(BACKENDS)}, "
                                    f"got {raw!r}")
        return raw
    if backend not in BACKENDS:
        raise InvalidInputError(f"backend must be one of {', '.join(map(repr, BACKENDS))}, got {backend!r}")
    return backend


def cached_on_disk(kernel: Kernel) -> bool:
    """Whether numba's disk cache holds ``kernel``'s module compiled after its source last changed.

    Looks for numba's index files (``<module>.<function>-<line>.py<ver>.nbi``) beside the module or under
    ``NUMBA_CACHE_DIR``, newer than the source; never imports numba.  A heuristic: when it is wrong, the cost is
    one compile, which numba does anyway.
    """
    hit = _disk.get(kernel.module)
    if hit is not None:
        return hit
    hit = False
    try:
        spec = importlib.util.find_spec(kernel.module)
    except (ImportError, ValueError):
        spec = None
    if spec is not None and spec.origin:
        src = Path(spec.origin)
        try:
            stamp = src.stat().st_mtime
        except OSError:
            stamp = None
        if stamp is not None:
            pattern = f"{src.stem}.*.py{sys.version_info[0]}{sys.version_info[1]}.nbi"
            roots = [src.parent / "__pycache__"]
            env = os.environ.get("NUMBA_CACHE_DIR")
            if env:
                roots = [Path(env)]
            for root in roots:
                try:
                    found = root.rglob(pattern) if env else root.glob(pattern)
                    hit = any(p.stat().st_mtime >= stamp for p in found)
                except OSError:
                    hit = False
                if hit:
                    break
    _disk[kernel.module] = hit
    return hit


def choose(kernel: Kernel, work: float, backend: str | None = None) -> Choice:
    """Pick the kernel for one call of ``work`` units (see the module docstring for the rule).

    Parameters
    ----------
    kernel : Kernel
        The kernel family being called.
    work : float
        Size of this call in the kernel's unit of work (>= 0).
    backend : {"auto", "numpy", "numba"} or None
        The caller's request; ``None`` reads ``ANIMKIT_BACKEND``.

    Returns
    -------
    "numpy" or "numba"
        Choosing ``"numba"`` marks the kernel ready for the rest of the process.

    Raises
    ------
    MissingDependencyError
        ``"numba"`` was asked for and numba is not installed.
    InvalidInputError
        An unknown backend name.
    """
    b = requested(backend)
    if b == "numpy":
        return "numpy"
    if b == "numba":
        if not numba_available():
            raise MissingDependencyError(f"backend 'numba' ({kernel.name}) needs numba: pip install 'animkit[fast]'")
        mark_ready(kernel)
        return "numba"
    if not numba_available() or work < kernel.min_work:
        return "numpy"
    with _lock:
        if kernel.name in _ready:
            return "numba"
        done = _numpy_work.get(kernel.name, 0.0) + work
        saving = done * max(kernel.numpy_seconds - kernel.numba_seconds, 0.0)
        if saving < _readying_seconds(kernel):
            _numpy_work[kernel.name] = done
            return "numpy"
        _ready.add(kernel.name)
        return "numba"


def readying_seconds(kernel: Kernel) -> float:
    """What getting ``kernel`` ready would cost this process now, in seconds: ``import numba`` unless numba is
    imported, numba's runtime start unless a compiled kernel is already ready, then the kernel's load from the disk
    cache (or its compile when :func:`cached_on_disk` finds no cache)."""
    with _lock:
        return _readying_seconds(kernel)


def _readying_seconds(kernel: Kernel) -> float:
    return ((0.0 if "numba" in sys.modules else IMPORT_SECONDS) + (0.0 if _ready else RUNTIME_SECONDS)
            + (kernel.load_seconds if cached_on_disk(kernel) else kernel.compile_seconds))


def mark_ready(kernel: Kernel) -> None:
    """Record that ``kernel`` is compiled or loaded in this process (e.g. after a deliberate warm-up), so that
    ``auto`` uses it from now on for calls of at least ``kernel.min_work``."""
    with _lock:
        _ready.add(kernel.name)


def use_threads(work: float, min_work: float = PARALLEL_MIN_WORK) -> bool:
    """Whether a parallel compiled kernel of ``work`` iterations should run on numba's threads (see the module
    docstring): False below ``min_work`` or while no core looks idle."""
    if work < min_work:
        return False
    try:
        load = os.getloadavg()[0]
    except (AttributeError, OSError):  # pragma: no cover - platforms without getloadavg
        return True
    # this process counts in the load too: parallel only while at least one other core looks idle
    return load <= (os.cpu_count() or 1) - 0.5


def _reset() -> None:
    """Forget what this process has learnt (tests only)."""
    with _lock:
        _ready.clear()
        _numpy_work.clear()
        _disk.clear()
