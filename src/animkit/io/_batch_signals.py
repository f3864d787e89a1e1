"""A Dask worker preload of ``animkit batch``'s local cluster, never imported by users.

A terminal's Ctrl-C sends SIGINT to the command's whole process group, the cluster's worker processes included.
The command itself handles it (cancels the futures, closes the cluster, prints one line, exits 130); a worker
that took it too would die printing a raw traceback before the command can close it.  So the local cluster's
workers ignore SIGINT and are stopped by the command.  Workers of a ``--scheduler`` cluster are not touched.
"""

from __future__ import annotations

import signal
from typing import Any


def dask_setup(worker: Any) -> None:
    """Dask's preload hook, run in each worker process as it starts: ignore SIGINT there."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
