"""Ctrl-C during a solve: stop the search, keep the best plan found, report ``interrupted``.

While :func:`mtlmilp.solve` runs (in the main thread), a first SIGINT does not raise
``KeyboardInterrupt`` in the middle of whatever runs (a HiGHS callback, a bnb node, a
MILP being built, where it left HiGHS in an error state and the answer was ``error``):
it sets a flag that every method polls where it also checks its time limit --
HiGHS's interrupt callbacks (the MIP stops with its incumbent), Gurobi's callback
(``terminate``), the bnb search between nodes, critical's loop between MILPs.  The
method returns what it has, verified as always, and :func:`mtlmilp.solve` marks it
``Status.INTERRUPTED``.  A second Ctrl-C raises ``KeyboardInterrupt`` at once (a way out
of a step that does not poll).
"""

from __future__ import annotations

import signal
import threading
from contextlib import contextmanager

__all__ = ["catching_sigint", "note", "requested"]

_flag = {"requested": False, "depth": 0}


def requested() -> bool:
    """Whether Ctrl-C was pressed during the current :func:`catching_sigint` block."""
    return _flag["requested"]


def note() -> None:
    """Record a Ctrl-C that a solver caught itself (Gurobi stops with status INTERRUPTED on SIGINT)."""
    _flag["requested"] = True


def _handler(signum, frame):  # noqa: ARG001 - the signal module's signature
    if _flag["requested"]:
        raise KeyboardInterrupt  # the second Ctrl-C: out now
    _flag["requested"] = True


@contextmanager
def catching_sigint():
    """Turn the first SIGINT into :func:`requested` for the block (nested blocks share one flag).

    Outside the main thread (where no signal handler can be set) it does nothing.
    """
    if threading.current_thread() is not threading.main_thread() or _flag["depth"]:
        _flag["depth"] += 1
        try:
            yield
        finally:
            _flag["depth"] -= 1
        return
    previous = signal.getsignal(signal.SIGINT)
    if previous is signal.SIG_IGN:  # e.g. a background job: nothing to catch
        yield
        return
    _flag["requested"] = False
    _flag["depth"] = 1
    signal.signal(signal.SIGINT, _handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
        _flag["depth"] = 0
