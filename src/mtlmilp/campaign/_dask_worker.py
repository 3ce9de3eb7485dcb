"""What every worker of the local Dask cluster runs as it starts (a Dask preload: Dask calls ``dask_setup``).

A terminal's Ctrl-C sends SIGINT to the whole foreground process group, the cluster's worker processes
included.  Left alone, each worker's event loop dies of it and prints its traceback before ``mtlmilp sweep``
prints its one line; the sweep alone decides what an interrupt means (it cancels the cases and closes the
cluster, which stops the workers), so the workers ignore SIGINT, as the case processes already do.
A restarted worker runs this again.
"""

from __future__ import annotations

import signal


def dask_setup(worker) -> None:  # noqa: ARG001 - Dask's preload interface
    """Ignore SIGINT in this worker process (Dask runs preloads in the worker's main thread)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
