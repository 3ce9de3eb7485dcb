"""Executors: run :class:`~mtlmilp.campaign.guard.Task` s serially or on Dask, yield outcomes as they finish.

Both go through :func:`mtlmilp.campaign.guard.run_guarded` (a child process per worker thread, killed at
the task's wall limit), and both are driven the same way::

    with make_executor("local", workers=2) as ex:
        for task, outcome in ex.run(tasks):
            ...                                  # record it; a task is yielded exactly once

``SerialExecutor`` runs in this process's thread (the default when Dask is not installed).
``DaskExecutor("local", workers=N)`` starts a ``dask.distributed.LocalCluster`` on 127.0.0.1 with N
worker processes of one thread each (and one solver thread each: :data:`~mtlmilp.campaign.guard.THREAD_ENV`);
Its workers never act on a terminal's Ctrl-C (they start with SIGINT ignored, and a preload,
:mod:`._dask_worker`, ignores it in restarted ones too): an interrupt is the sweep's to handle, in one line.
``DaskExecutor("tcp://host:port")`` connects to a running scheduler (its workers need mtlmilp installed).
Every task is one Dask task, but tasks with one ``group`` are one Dask task that runs them in turn in one
worker's child process (a campaign's cases of one random world: the world is drawn once, not once per
worker that gets one of its methods).  A task whose worker dies is run again on another worker once; if that worker
dies too, the outcome is ``worker_died`` (the local cluster sets the scheduler's ``allowed-failures`` to 1;
a scheduler you run yourself applies its own setting, Dask's default is 3).
"""

from __future__ import annotations

import contextlib
import logging
import os
import signal
import threading
from typing import TYPE_CHECKING, Iterable, Iterator, Sequence

from ..errors import CampaignError
from .guard import THREAD_ENV, CaseStatus, Outcome, Task, close_runner, run_guarded, run_guarded_group

if TYPE_CHECKING:
    from distributed import Client, Future, LocalCluster

__all__ = ["SerialExecutor", "DaskExecutor", "make_executor", "map_calls", "dask_available", "default_scheduler"]


#: The local cluster's worker preload: the workers ignore a terminal's Ctrl-C (see its docstring).
WORKER_SETUP = "mtlmilp.campaign._dask_worker"


def dask_available() -> bool:
    """``dask.distributed`` imports."""
    try:
        import distributed  # noqa: F401
    except ImportError:
        return False
    return True


def default_scheduler() -> str:
    """``local`` when Dask is installed, else ``serial``."""
    return "local" if dask_available() else "serial"


class SerialExecutor:
    """Tasks one after the other, in submission order (through the same guarded runner)."""

    description = "serial (in process)"
    dashboard_link: str | None = None
    workers = 1

    def __enter__(self) -> "SerialExecutor":
        return self

    def __exit__(self, *exc) -> None:
        close_runner()

    def run(self, tasks: Iterable[Task]) -> Iterator[tuple[Task, Outcome]]:
        for task in tasks:
            yield task, run_guarded(task)


def _local_env() -> dict[str, str]:
    env = dict(THREAD_ENV)
    if os.environ.get("PYTHONPATH"):
        env["PYTHONPATH"] = os.environ["PYTHONPATH"]
    return env


@contextlib.contextmanager
def _sigint_ignored_while_starting():
    """SIGINT ignored (in the main thread) while the local cluster starts: its workers inherit that.

    A spawned process keeps an ignored signal ignored (a handled one is reset), so the worker processes never
    die of a terminal's Ctrl-C while they import, before their preload (:mod:`._dask_worker`) runs; and an
    interrupt cannot leave a half-started cluster behind (Dask's exit handler then fails on it with a traceback).
    The price: a Ctrl-C during the start-up (a few seconds) is lost; the next one stops the sweep.
    """
    if threading.current_thread() is not threading.main_thread():
        yield  # only the main thread may set handlers; a thread's caller handles its own interrupts
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


class DaskExecutor:
    """Tasks on a Dask cluster: a local one (``"local"``) or a running scheduler's address."""

    def __init__(self, scheduler: str = "local", workers: int | None = None, dashboard: bool = True,
                 quiet: bool = True) -> None:
        if scheduler != "local" and not scheduler.startswith(("tcp://", "tls://", "inproc://", "ucx://")):
            raise CampaignError(f"--scheduler {scheduler!r}: expected serial, local or an address "
                                "such as tcp://127.0.0.1:8786")
        self.scheduler = scheduler
        self.requested_workers = workers
        self.dashboard = dashboard
        self.quiet = quiet
        self.cluster: LocalCluster | None = None
        self.client: Client | None = None

    # --- lifetime -----------------------------------------------------------------
    def __enter__(self) -> "DaskExecutor":
        try:
            import dask
            from distributed import Client, LocalCluster
        except ImportError as exc:
            raise CampaignError(f"--scheduler {self.scheduler} needs Dask ({exc}); install it with "
                                "pip install 'mtlmilp[dask]', or use --scheduler serial") from None
        if self.quiet:
            for name in ("distributed", "distributed.nanny", "distributed.scheduler", "distributed.worker"):
                logging.getLogger(name).setLevel(logging.ERROR)
        if self.scheduler == "local":
            n = self.requested_workers or max(1, os.cpu_count() or 1)
            try:
                with _sigint_ignored_while_starting(), dask.config.set({"distributed.scheduler.allowed-failures": 1}):
                    self.cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                                host="127.0.0.1", dashboard_address="127.0.0.1:0", env=_local_env(),
                                                silence_logs=logging.ERROR if self.quiet else logging.WARNING,
                                                preload=[WORKER_SETUP])
                    self.client = Client(self.cluster)
            except BaseException:  # a failed start leaves nothing running
                self.__exit__(None, None, None)
                raise
        else:
            try:
                self.client = Client(self.scheduler, timeout="10s")
            except (OSError, TimeoutError) as exc:
                raise CampaignError(f"--scheduler {self.scheduler}: cannot connect ({exc})") from None
        return self

    def __exit__(self, *exc) -> None:
        if self.client is not None:
            self.client.close()
            self.client = None
        if self.cluster is not None:
            self.cluster.close()
            self.cluster = None

    # --- what it is -----------------------------------------------------------------
    @property
    def address(self) -> str:
        assert self.client is not None  # entered
        return self.client.scheduler.address

    @property
    def workers(self) -> int:
        return len(self.client.scheduler_info(n_workers=-1)["workers"]) if self.client is not None else 0

    @property
    def description(self) -> str:
        where = "LocalCluster" if self.cluster is not None else self.scheduler
        return f"dask {where} ({self.workers} workers)"

    @property
    def dashboard_link(self) -> str | None:
        """The scheduler's dashboard, if it has one (a local cluster's only with bokeh installed)."""
        if not self.dashboard:
            return None
        if self.cluster is not None:
            try:
                import bokeh  # noqa: F401 - without it the scheduler's web server has no dashboard pages
            except ImportError:
                return None
        assert self.client is not None  # entered
        try:
            info = self.client.scheduler_info(n_workers=0)
        except Exception:  # noqa: BLE001 - only a link
            return None
        if "dashboard" not in info.get("services", {}):
            return None
        return self.client.dashboard_link

    def worker_pids(self) -> dict[str, int]:
        """Worker address -> process id (tests kill one)."""
        assert self.client is not None  # entered
        return self.client.run(os.getpid)

    # --- running -----------------------------------------------------------------
    def run(self, tasks: Sequence[Task]) -> Iterator[tuple[Task, Outcome]]:
        from distributed import as_completed

        assert self.client is not None  # entered
        groups: dict[object, list[Task]] = {}
        for i, task in enumerate(tasks):
            groups.setdefault(task.group if task.group is not None else ("alone", i), []).append(task)
        futures: dict[Future, list[Task]] = {}
        for members in groups.values():
            fut: Future[Outcome | list[Outcome]]
            if len(members) == 1:
                fut = self.client.submit(run_guarded, members[0], key=f"mtlmilp-case-{members[0].id}", pure=False)
            else:
                fut = self.client.submit(run_guarded_group, members, key=f"mtlmilp-cases-{members[0].id}",
                                         pure=False)
            futures[fut] = members
        try:
            pending = as_completed(list(futures))
            for fut in pending:
                members = futures.pop(fut)
                result = self._outcome(fut)
                fut.release()
                if not isinstance(result, list) and len(members) > 1:
                    # the group failed as a whole: which of its cases had finished is lost with the worker,
                    # so each runs again as a task of its own (and gets its own outcome)
                    for task in members:
                        alone = self.client.submit(run_guarded, task, key=f"mtlmilp-case-{task.id}-alone", pure=False)
                        futures[alone] = [task]
                        pending.add(alone)
                    continue
                outcomes = result if isinstance(result, list) else [result]
                for task, one in zip(members, outcomes):
                    yield task, one
        finally:
            if futures:  # interrupted: drop what is still queued or running
                self.client.cancel(list(futures))

    @staticmethod
    def _outcome(fut) -> Outcome | list[Outcome]:
        from distributed import KilledWorker

        if fut.status == "finished":
            return fut.result()
        try:
            exc = fut.exception()
        except Exception as err:  # noqa: BLE001 - a cancelled future raises here
            exc = err
        if isinstance(exc, KilledWorker):
            return Outcome(CaseStatus.WORKER_DIED, message="the workers running this case died (the case ran twice)")
        return Outcome(CaseStatus.LOST, message=f"{type(exc).__name__}: {' '.join(str(exc).split())}"[:300])


def make_executor(scheduler: str | None = None, workers: int | None = None, dashboard: bool = True):
    """``serial``, ``local`` or a scheduler address (``None``: :func:`default_scheduler`)."""
    scheduler = scheduler or default_scheduler()
    if workers is not None and workers < 1:
        raise CampaignError(f"--workers must be at least 1, got {workers}")
    if scheduler == "serial":
        return SerialExecutor()
    return DaskExecutor(scheduler, workers=workers, dashboard=dashboard)


def map_calls(target: str, calls: Sequence[tuple[tuple, dict]], *, scheduler: str, workers: int | None = None,
              wall_limit: float, on_result=None) -> list[Outcome]:
    """``target(*args, **kwargs)`` for every call, as tasks on ``scheduler``; the outcomes in call order.

    What ``mtlmilp bench --scheduler`` runs its suites' solves through: each call a task with the same
    hard wall limit, guarded like a campaign's case.  ``on_result(index, outcome)`` is called as each
    one finishes.
    """
    tasks = [Task(id=str(i), target=target, args=tuple(args), kwargs=dict(kwargs), wall_limit=wall_limit)
             for i, (args, kwargs) in enumerate(calls)]
    outcomes: list[Outcome | None] = [None] * len(tasks)
    with make_executor(scheduler, workers) as ex:
        for task, outcome in ex.run(tasks):
            i = int(task.id)
            outcomes[i] = outcome
            if on_result is not None:
                on_result(i, outcome)
    return [o if o is not None else Outcome(CaseStatus.LOST, message="never finished") for o in outcomes]
