"""A hard wall-clock limit per task: each task runs in a child process that is killed when it overruns.

A solver stuck inside C code cannot be interrupted from Python, so a limit that must hold is enforced
from outside: :class:`CaseRunner` keeps one child process (``python -m mtlmilp.campaign._child``) that
imports the solvers once and then runs tasks one after the other, sent and answered as length-prefixed
pickles over its stdin/stdout.  The parent waits for the answer with ``select`` until the task's
``wall_limit``; past it, the child is killed (SIGKILL) and the task's outcome is ``wall_limit``.  A child
that dies on its own (a crash, the out-of-memory killer) gives ``crashed`` with its exit signal.  The next
task starts a fresh child.

The child runs single-threaded numerics (``OMP_NUM_THREADS=1`` and friends), ignores SIGINT (the
parent decides what an interrupt means: no half-finished case is ever reported) and dies with the
thread that started it (Linux ``PR_SET_PDEATHSIG``), so killing a Dask worker also kills its case.
"""

from __future__ import annotations

import os
import pickle
import select
import signal
import socket
import struct
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from typing import IO, Any

from ..status import StrEnum

__all__ = ["Task", "Outcome", "CaseStatus", "CaseRunner", "run_guarded", "run_guarded_group", "THREAD_ENV"]

#: Environment of every process that runs a solver: one thread each, so N workers use N cores.
THREAD_ENV = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1",
              "VECLIB_MAXIMUM_THREADS": "1", "NUMEXPR_NUM_THREADS": "1"}

#: Seconds a new child may take to import the solvers (not counted against any task).
STARTUP_LIMIT = 180.0

_HEADER = struct.Struct("!Q")


@dataclass(frozen=True)
class Task:
    """A unit of work: ``target`` (``"module:function"``) called with ``args`` and ``kwargs``, ``wall_limit`` s."""

    id: str
    target: str
    kwargs: dict = field(default_factory=dict)
    wall_limit: float = 60.0
    args: tuple = ()
    #: Tasks with one group run one after the other in one worker's child (they share what it cached).
    group: str | None = None


class CaseStatus(StrEnum):
    """What became of a task (a ``str`` enum: ``outcome.status == "ok"`` holds, the CSV carries the value).

    ``OK``          ``value`` is what the target returned.
    ``ERROR``       the target raised (``message``).
    ``WALL_LIMIT``  killed after the task's ``wall_limit`` seconds.
    ``CRASHED``     the child process died on its own (a crash, the out-of-memory killer).
    ``WORKER_DIED`` the Dask workers running it died, twice.
    ``LOST``        any other failure of the executor: not a result of the case, which ``--resume`` runs again.
    """

    OK = "ok"
    ERROR = "error"
    WALL_LIMIT = "wall_limit"
    CRASHED = "crashed"
    WORKER_DIED = "worker_died"
    LOST = "lost"

    @property
    def recorded(self) -> bool:
        """Whether the outcome is a result of the case (a row of ``results.csv``); only ``lost`` is not."""
        return self is not CaseStatus.LOST


@dataclass(frozen=True)
class Outcome:
    """What became of a task: its :class:`CaseStatus` (a string is converted, an unknown one refused)."""

    status: CaseStatus
    value: Any = None
    message: str = ""
    wall_s: float = 0.0
    worker: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(self, "status", CaseStatus(self.status))


def send_frame(stream, obj) -> None:
    data = pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
    stream.write(_HEADER.pack(len(data)) + data)
    stream.flush()


def read_frame(stream):
    """The next frame from a blocking stream, or ``None`` at end of file."""
    head = stream.read(_HEADER.size)
    if len(head) < _HEADER.size:
        return None
    (n,) = _HEADER.unpack(head)
    data = stream.read(n)
    if len(data) < n:
        return None
    return pickle.loads(data)


class _Timeout(Exception):
    pass


class _Closed(Exception):
    pass


def _read_exact(fd: int, n: int, deadline: float | None) -> bytes:
    chunks, got = [], 0
    while got < n:
        wait = None if deadline is None else deadline - time.monotonic()
        if wait is not None and wait <= 0:
            raise _Timeout
        ready, _, _ = select.select([fd], [], [], wait)
        if not ready:
            raise _Timeout
        chunk = os.read(fd, n - got)
        if not chunk:
            raise _Closed
        chunks.append(chunk)
        got += len(chunk)
    return b"".join(chunks)


class CaseRunner:
    """One child process that runs :class:`Task` s one at a time under their wall limits."""

    def __init__(self) -> None:
        self.proc: subprocess.Popen | None = None
        self._stderr: IO[bytes] | None = None

    def _spawn(self) -> None:
        self._stderr = tempfile.TemporaryFile()
        env = {**os.environ, **THREAD_ENV, "MTLMILP_CASE_PARENT": str(os.getpid())}
        self.proc = subprocess.Popen([sys.executable, "-m", "mtlmilp.campaign._child"], stdin=subprocess.PIPE,
                                     stdout=subprocess.PIPE, stderr=self._stderr, env=env, close_fds=True)
        try:
            hello = self._receive(time.monotonic() + STARTUP_LIMIT)
        except (_Timeout, _Closed):
            detail = self._stderr_tail()
            self.close()
            raise RuntimeError("the case runner did not start" + (f": {detail}" if detail else "")) from None
        if hello != ("ready",):
            self.close()
            raise RuntimeError(f"the case runner sent {hello!r} instead of ready")

    def _receive(self, deadline: float | None):
        assert self.proc is not None and self.proc.stdout is not None  # spawned, with stdout a pipe
        fd = self.proc.stdout.fileno()
        (n,) = _HEADER.unpack(_read_exact(fd, _HEADER.size, deadline))
        return pickle.loads(_read_exact(fd, n, deadline))

    def _stderr_tail(self, limit: int = 300) -> str:
        if self._stderr is None:
            return ""
        try:
            self._stderr.seek(0)
            text = self._stderr.read().decode("utf-8", "replace").strip()
        except (OSError, ValueError):
            return ""
        lines = [ln for ln in text.splitlines() if ln.strip()]
        return " ".join(lines[-3:])[-limit:]

    def run(self, task: Task) -> Outcome:
        """Run ``task`` in the child; never raises for anything the task does."""
        worker = f"{socket.gethostname()}:{os.getpid()}"
        if self.proc is None or self.proc.poll() is not None:
            self.close()
            try:
                self._spawn()
            except RuntimeError as exc:
                return Outcome(CaseStatus.CRASHED, message=str(exc), worker=worker)
        assert self.proc is not None  # _spawn set it (or failed, returned above)
        t0 = time.monotonic()
        try:
            send_frame(self.proc.stdin, (task.target, task.args, task.kwargs))
            reply = self._receive(t0 + task.wall_limit)
        except _Timeout:
            elapsed = time.monotonic() - t0
            self.close()
            return Outcome(CaseStatus.WALL_LIMIT, message=f"killed after the wall limit of {task.wall_limit:g} s",
                           wall_s=elapsed, worker=worker)
        except (_Closed, BrokenPipeError, OSError):
            elapsed = time.monotonic() - t0
            code = self.proc.wait() if self.proc is not None else None
            how = (f"killed by signal {signal.Signals(-code).name}" if code is not None and code < 0
                   else f"exited with code {code}")
            detail = self._stderr_tail()
            self.close()
            return Outcome(CaseStatus.CRASHED, message=f"the case's process {how}" + (f": {detail}" if detail else ""),
                           wall_s=elapsed, worker=worker)
        except BaseException:  # KeyboardInterrupt while waiting: the case is abandoned, not reported
            self.close()
            raise
        elapsed = time.monotonic() - t0
        kind, payload = reply
        if kind == "ok":
            return Outcome(CaseStatus.OK, value=payload, wall_s=elapsed, worker=worker)
        return Outcome(CaseStatus.ERROR, message=payload, wall_s=elapsed, worker=worker)

    def close(self) -> None:
        """Kill the child (if any) and forget it."""
        if self.proc is not None:
            if self.proc.poll() is None:
                self.proc.kill()
            self.proc.wait()
            for stream in (self.proc.stdin, self.proc.stdout):
                assert stream is not None  # both are pipes
                try:
                    stream.close()
                except OSError:
                    pass
            self.proc = None
        if self._stderr is not None:
            self._stderr.close()
            self._stderr = None


_local = threading.local()


def run_guarded(task: Task) -> Outcome:
    """Run ``task`` in this thread's :class:`CaseRunner` (the function every executor calls)."""
    runner = getattr(_local, "runner", None)
    if runner is None:
        runner = _local.runner = CaseRunner()
    return runner.run(task)


def run_guarded_group(tasks) -> list[Outcome]:
    """:func:`run_guarded` for each task in turn, in this thread's runner (each under its own wall limit)."""
    return [run_guarded(task) for task in tasks]


def close_runner() -> None:
    """Stop this thread's case runner (the serial executor calls it when done)."""
    runner = getattr(_local, "runner", None)
    if runner is not None:
        runner.close()
        _local.runner = None
