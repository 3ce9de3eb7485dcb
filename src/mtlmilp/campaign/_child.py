"""The case runner's child process (see :mod:`mtlmilp.campaign.guard`): ``python -m mtlmilp.campaign._child``.

Reads ``(target, args, kwargs)`` frames on stdin, answers ``("ok", value)`` or ``("error", "Type: message")``
on the original stdout; anything the solvers print goes to stderr, never into the protocol.
"""

from __future__ import annotations

import importlib
import os
import signal
import sys


def _die_with_parent() -> None:
    """Linux: SIGKILL this process when the thread that started it ends (a Dask worker killed mid-case)."""
    try:
        import ctypes

        libc = ctypes.CDLL("libc.so.6", use_errno=True)
        libc.prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):  # not Linux: the closed stdin still ends the loop after the case
        pass
    parent = os.environ.get("MTLMILP_CASE_PARENT")
    if parent and parent.isdigit() and os.getppid() != int(parent):
        os._exit(1)  # the parent died before prctl took effect


def main() -> None:
    from mtlmilp.campaign.guard import read_frame, send_frame

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _die_with_parent()
    protocol = os.fdopen(os.dup(sys.stdout.fileno()), "wb")
    os.dup2(sys.stderr.fileno(), sys.stdout.fileno())  # prints by solvers go to stderr
    commands = sys.stdin.buffer
    # the imports every case needs, once, before the first task's clock starts
    import mtlmilp.campaign.jobs  # noqa: F401
    import mtlmilp.control  # noqa: F401
    import mtlmilp.solvers.api  # noqa: F401
    from mtlmilp.solvers.api import METHODS

    for target in METHODS.values():
        try:
            importlib.import_module(target.split(":")[0])
        except ImportError:
            pass
    send_frame(protocol, ("ready",))
    while True:
        frame = read_frame(commands)
        if frame is None:
            return
        target, args, kwargs = frame
        try:
            module, func = target.split(":")
            value = getattr(importlib.import_module(module), func)(*args, **kwargs)
            reply = ("ok", value)
        except Exception as exc:  # noqa: BLE001 - reported as the case's error, the runner goes on
            reply = ("error", f"{type(exc).__name__}: {' '.join(str(exc).split())}")
        try:
            send_frame(protocol, reply)
        except BrokenPipeError:
            return


if __name__ == "__main__":
    main()
