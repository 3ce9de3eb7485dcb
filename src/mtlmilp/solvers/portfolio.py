"""``method="auto"`` as a portfolio: ``bnb`` and ``full`` side by side, the first proven answer wins.

Neither exact method dominates (issue 17): ``bnb`` is 4-51x ahead of the full MILP on obstacle
fields, ``full`` ahead on disjunction-heavy formulas (a one-door puzzle: 7.8 s against 57 s).
Both prove what they return, so running both and keeping the first *proof* (``optimal`` or
``infeasible``) costs one more core and returns

.. math::

    t_{auto} \\approx \\min(t_{bnb},\\; g + t_{full}) + \\text{overhead},

where :math:`g` is the grace period below.

**When.**  :func:`portfolio_refusal` says why not, or ``None``: more than one core in this
process's affinity mask, and half a core idle on average (:func:`idle_cores`: the cores minus
the 1-minute load average, which counts this solve's own thread), both methods accept the request
(:mod:`.registry`), no option that only one of them has (``node_selection=`` goes to ``bnb``
alone, sequentially) and one solver thread (``threads=1``, the default: one core each).
Otherwise ``auto`` is the sequential rule, the first of :data:`~.registry.AUTO_ORDER` that
accepts.  Why the idle core: Linux shares a busy machine's CPU fairly between sessions
(autogroups), not threads, so on a machine whose cores are all in use the second thread takes
its time from the first -- measured on this 2-core machine at load 7-9, ``auto`` took up to 4.0x
``bnb``'s time where ``bnb`` won.  ``solve(..., parallel=True)`` runs the portfolio anyway,
``parallel=False`` never.

**Small problems pay nothing.**  ``bnb`` starts at once in the calling thread; ``full`` waits
:data:`GRACE_S` seconds in its thread before it builds anything.  A problem that ``bnb`` solves
within the grace period (phi1, phi2: 50-150 ms) ends the portfolio before ``full`` has started:
no model built, no second core used, and the only cost is starting and joining an idle thread
(about 0.1 ms).

**Threads and stopping.**  ``full`` runs on HiGHS in a worker thread: ``Highs.run`` releases the
GIL (highspy binds it with ``gil_scoped_release``; measured: a Python loop in the main thread runs
at its full rate while a MILP solves beside it), so the two really run in parallel; only
``full``'s model building (Python) competes with ``bnb``'s Python.  Each method runs inside
:func:`.interrupt.stoppable` with an event of its own: the winner sets the loser's event, which
the loser polls where it polls its time limit (HiGHS's interrupt callback, bnb between nodes),
and the loser's thread is joined before the result is returned.

**Time limit and Ctrl-C.**  The time limit is for the whole portfolio: ``full`` gets what is left
of it when it starts.  When neither proves anything in time, the answer is the better verified
plan of the two (``feasible``), with the larger of the two proven lower bounds (each is a bound on
the same optimum) and the gap between them.  Ctrl-C stops both (the shared flag of
:mod:`.interrupt`); the better verified plan is kept and :func:`mtlmilp.solve` marks it
``interrupted``.

**What the result says.**  ``result.method`` is the method whose answer is returned (``bnb`` or
``full``); ``result.portfolio`` (:class:`PortfolioReport`) names the winner and what each entrant
did (its status and seconds), and ``to_dict()`` writes it under ``"portfolio"``.

The receding-horizon controller keeps the sequential rule (:func:`.registry.select`): each step has
a real-time budget on a machine that also runs the plant, its solves are small and warm-started
from the previous step's ``bnb`` commitments, which ``full`` cannot use.
"""

from __future__ import annotations

import math
import os
import threading
import time
from typing import cast
from dataclasses import dataclass, field, replace

from ..errors import SpecError
from ..problem import Problem
from ..status import Status
from . import interrupt, registry
from .backends import SolverOptions
from ..result import SynthesisResult
from ..reductions.scaling import check_conditioning

__all__ = ["GRACE_S", "PortfolioEntry", "PortfolioReport", "available_cores", "portfolio_refusal", "solve_portfolio"]

#: Seconds ``bnb`` runs alone before ``full`` starts beside it (see the module docstring).
GRACE_S = 0.3

#: Idle cores (:func:`idle_cores`) the portfolio needs: on a busy machine its second thread halves the first's share.
MIN_IDLE_CORES = 0.5

#: The entrants, in the order they start.
ENTRANTS = ("bnb", "full")

#: Seconds to wait for a stopped entrant's thread (HiGHS polls its interrupt many times a second).
JOIN_S = 30.0


@dataclass(frozen=True)
class PortfolioEntry:
    """What one entrant did: its status when it returned (``None``: never started), and its wall seconds."""

    method: str
    status: str | None
    seconds: float
    stopped: bool = False


@dataclass(frozen=True)
class PortfolioReport:
    """How an ``auto`` portfolio ended: the ``winner`` (``None``: no proof, the best plan returned) and each entrant."""

    winner: str | None
    entries: tuple[PortfolioEntry, ...] = field(default_factory=tuple)
    grace_s: float = GRACE_S
    wall_s: float = 0.0

    def to_dict(self) -> dict:
        return {"winner": self.winner, "grace_s": self.grace_s, "wall_s": self.wall_s,
                "entrants": {e.method: {"status": e.status, "seconds": e.seconds, "stopped": e.stopped}
                             for e in self.entries}}

    def describe(self) -> str:
        """One line for the CLI: who won, and what the others did."""
        parts = []
        for e in self.entries:
            if e.status is None:
                parts.append(f"{e.method} not started (within the {self.grace_s:g} s grace)")
            else:
                parts.append(f"{e.method} {'stopped' if e.stopped else e.status} after {e.seconds:.2f} s")
        head = f"{self.winner} won" if self.winner else "no proof in time, the better plan"
        return f"auto portfolio: {head} ({'; '.join(parts)})"


def available_cores() -> int:
    """Cores this process may run on (its affinity mask where the OS has one)."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):  # pragma: no cover - macOS, Windows
        return os.cpu_count() or 1


def idle_cores() -> float:
    """Cores not in use on average over the last minute: ``available_cores() - load average``.

    The load average counts this process's own running thread, so an otherwise idle 2-core
    machine has about 1 idle core while a solve runs.  Where the OS has no load average,
    every available core counts as idle.
    """
    try:
        load = os.getloadavg()[0]
    except (AttributeError, OSError):  # pragma: no cover - Windows
        return float(available_cores())
    return available_cores() - load


#: A team with more separated pairs than this runs ``bnb`` alone: ``full`` would spend the time limit (and
#: the GIL ``bnb`` needs) building a MILP with ``2p (N+1)`` binaries per pair (300 robots: 1.1 million).
MAX_FULL_PAIRS = 2000


def portfolio_refusal(problem: Problem, solver: str, encoding: str | None, options: SolverOptions,
                      method_options: dict, busy_ok: bool = False) -> str | None:
    """Why ``auto`` runs sequentially for this request, or ``None`` when it runs the portfolio.

    ``busy_ok``: run it even when the machine has no idle core (``solve(..., parallel=True)``).
    """
    if available_cores() < 2:
        return "one core"
    if not busy_ok and idle_cores() < MIN_IDLE_CORES:
        return f"no idle core (load average {os.getloadavg()[0]:.1f} on {available_cores()} cores)"
    if options.threads != 1:
        return "more than one solver thread asked for"
    extra = set(method_options) - {"warm_start"}
    if extra:
        return f"options of one method only ({', '.join(sorted(extra))})"
    for name in ENTRANTS:
        why = registry.method_info(name).accepts(problem, solver, encoding)
        if why is not None:
            return why
    team = problem.team
    if team is not None and team.separation is not None:
        pairs = len(team.agents) * (len(team.agents) - 1) // 2
        if pairs > MAX_FULL_PAIRS:  # full's MILP would hold 2p binaries per pair and step, built in Python
            return f"a team of {len(team.agents)} agents ({pairs} pairs: full's MILP would be built for each)"
    try:  # outputs ranging far beyond the problem's length: full's big-M rows are refused
        check_conditioning(problem, "full")
    except SpecError as exc:
        return str(exc)
    return None


class _Entrant:
    """One method run inside :func:`.interrupt.stoppable`: its stop event, result, error and times."""

    def __init__(self, name: str):
        self.name = name
        self.stop = threading.Event()
        self.result: SynthesisResult | None = None
        self.error: BaseException | None = None
        self.started: float | None = None
        self.finished: float | None = None
        self.won = False

    def run(self, problem, encoding, solver, options, method_options, on_done) -> None:
        self.started = time.perf_counter()
        try:
            with interrupt.stoppable(self.stop):
                fn = registry.method_info(self.name).body()  # portfolio_refusal checked both
                self.result = fn(problem, encoding=encoding, solver=solver, options=options, **method_options)
        except BaseException as exc:  # noqa: BLE001 - handed to the calling thread, which re-raises it
            self.error = exc
        finally:
            self.finished = time.perf_counter()
            on_done(self)

    @property
    def proven(self) -> bool:
        return self.result is not None and self.result.status.proven and not self.stop.is_set()

    def entry(self) -> PortfolioEntry:
        if self.started is None:
            return PortfolioEntry(self.name, None, 0.0)
        status = "error" if self.error is not None else (None if self.result is None else self.result.status.value)
        return PortfolioEntry(self.name, status, round((self.finished or self.started) - self.started, 4),
                              stopped=self.stop.is_set() and not self.won)


def _locked(progress):
    """``progress`` called under a lock: both entrants report from their own threads."""
    if progress is None:
        return None
    lock = threading.Lock()

    def report(event):
        with lock:
            progress(event)

    return report


def solve_portfolio(problem: Problem, *, encoding: str | None = None, solver: str = "highs",
                    options: SolverOptions | None = None, **method_options) -> SynthesisResult:
    """Run ``bnb`` here and ``full`` in a thread after :data:`GRACE_S`; return the first proof (module docstring).

    Parameters
    ----------
    problem, encoding, solver, options
        As for every method; both entrants must accept them (:func:`portfolio_refusal`).
    **method_options
        ``warm_start`` only (both methods take it).

    Returns
    -------
    SynthesisResult
        The winner's result (its own ``method``), or the better verified plan of the two when
        neither proved anything, with ``portfolio`` set.
    """
    options = options or SolverOptions()
    t0 = time.perf_counter()
    deadline = math.inf if options.time_limit is None else t0 + options.time_limit
    shared = replace(options, progress=_locked(options.progress))
    bnb, full = _Entrant("bnb"), _Entrant("full")
    first: list[_Entrant] = []
    lock = threading.Lock()

    def done(entrant: _Entrant) -> None:
        with lock:
            if entrant.proven and not first:
                first.append(entrant)
                entrant.won = True
                (full if entrant is bnb else bnb).stop.set()  # the other one stops as at a time limit

    def run_full() -> None:
        if full.stop.wait(GRACE_S):  # bnb finished (or Ctrl-C) within the grace: never start
            return
        left = deadline - time.perf_counter()
        if left <= 0 or interrupt.user_requested():
            return
        opts = shared if math.isinf(left) else replace(shared, time_limit=left)
        full.run(problem, encoding, solver, opts, method_options, done)

    thread = threading.Thread(target=run_full, name="mtlmilp-portfolio-full", daemon=True)
    thread.start()
    try:
        bnb.run(problem, encoding, solver, shared, method_options, done)
        if bnb.error is not None:
            raise bnb.error
        _join(thread, full)  # stopped if bnb won; else full has the same deadline (or the only proof to come)
    except BaseException:
        full.stop.set()
        _join(thread, full)
        raise
    if full.error is not None and not first:
        raise full.error
    return _outcome(bnb, full, first[0] if first else None, t0)


def _join(thread: threading.Thread, full: _Entrant) -> None:
    """Wait for ``full``'s thread; it polls its stop event, so this is prompt once the event is set."""
    end = time.perf_counter() + JOIN_S
    while thread.is_alive():
        thread.join(0.05)
        if time.perf_counter() > end and full.stop.is_set():  # pragma: no cover - HiGHS ignoring its interrupt
            break


def _outcome(bnb: _Entrant, full: _Entrant, winner: _Entrant | None, t0: float) -> SynthesisResult:
    """The winner's result, else the better verified plan, with the bounds of both combined."""
    report = PortfolioReport(None if winner is None else winner.name, (bnb.entry(), full.entry()),
                             wall_s=round(time.perf_counter() - t0, 4))
    if winner is not None:
        return replace(cast(SynthesisResult, winner.result), portfolio=report)  # a winner is proven: it has one
    results = [e.result for e in (bnb, full) if e.result is not None]
    with_plan = [r for r in results if r.ok]
    if not with_plan:  # neither has a plan: the most informative status (time_limit over error)
        best = min(results, key=lambda r: (r.status is Status.ERROR, r.method != "bnb"))
        return replace(best, portfolio=report)
    best = min(with_plan, key=lambda r: cast(float, r.cost))  # a result with a plan carries its cost
    best_cost = cast(float, best.cost)
    # each entrant's bound is a lower bound on the same optimum: keep the larger
    bounds = [r.bound for r in results if r.bound is not None and math.isfinite(r.bound)]
    bound = min(max(bounds), best_cost) if bounds else None
    gap = None if bound is None else max(0.0, (best_cost - bound) / max(abs(best_cost), 1e-9))
    status = best.status if best.status is not Status.OPTIMAL else Status.FEASIBLE
    return replace(best, status=status, bound=bound, gap=gap, portfolio=report)
