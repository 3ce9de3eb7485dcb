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

**Stopping one method of several** (the ``auto`` portfolio, :mod:`mtlmilp.solvers.portfolio`): a
thread can run a method inside :func:`stoppable` with a :class:`threading.Event` of its own.
:func:`requested` is then also true once that event is set, so the same polls stop that method
alone, as a time limit would; the Ctrl-C flag still stops every method at once.
"""

from __future__ import annotations

import signal
import threading
from typing import Any
from contextlib import contextmanager

__all__ = ["catching_sigint", "note", "requested", "stop_check", "stoppable", "user_requested"]

_flag: dict[str, Any] = {"requested": False, "depth": 0}
_thread = threading.local()  # .stop: the Event of the method this thread runs (stoppable), or None


def requested() -> bool:
    """Whether this thread's method should stop: Ctrl-C was pressed, or its :func:`stoppable` event is set."""
    if _flag["requested"]:
        return True
    stop = getattr(_thread, "stop", None)
    return stop is not None and stop.is_set()


def user_requested() -> bool:
    """Whether Ctrl-C was pressed during the current :func:`catching_sigint` block (any thread's event aside)."""
    return _flag["requested"]


def stop_check():
    """:func:`requested` for the calling thread, as a function another thread may call.

    HiGHS runs its interrupt callback wherever its scheduler runs it; the backend takes this
    check when it arms the callback, in the thread that called ``solve``.
    """
    stop = getattr(_thread, "stop", None)
    if stop is None:
        return user_requested
    return lambda: _flag["requested"] or stop.is_set()


@contextmanager
def stoppable(event: threading.Event):
    """Run the block so that setting ``event`` (from any thread) stops the method it runs, as a time limit does."""
    previous = getattr(_thread, "stop", None)
    _thread.stop = event
    try:
        yield
    finally:
        _thread.stop = previous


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
        _flag["requested"] = False  # a Ctrl-C belongs to its block: code that polls outside one never sees it
