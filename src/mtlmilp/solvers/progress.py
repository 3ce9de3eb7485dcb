"""Progress of a running solve: what the methods report while they search.

Every method takes a ``progress`` callable through :class:`~mtlmilp.solvers.backends.SolverOptions`
(``mtlmilp.solve(..., progress=f)``) and calls it with a :class:`Progress`:

* ``event="incumbent"`` whenever a better solution is found (bnb: a node LP whose trajectory
  satisfies the formula; full: the MILP solver's improving-solution callback);
* ``event="tick"`` about every :data:`TICK_S` seconds while searching (nodes, bound, gap);
* ``event="iteration"`` after each re-solve of ``critical`` (Algorithm 1).

Incumbents are the solver's values, not yet re-checked by the monitor; the final result is.
:class:`ProgressPrinter` turns the events into the CLI's live line (on a TTY) and log.
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass
from typing import Callable, TextIO

__all__ = ["Progress", "ProgressCallback", "ProgressPrinter", "Ticker", "TICK_S", "relative_gap"]

#: Seconds between two ``tick`` events of one solve.
TICK_S = 0.25

EVENTS = ("incumbent", "tick", "iteration")


@dataclass(frozen=True)
class Progress:
    """One report of a running solve.

    Attributes
    ----------
    method : str
        ``bnb``, ``full`` or ``critical``.
    event : str
        ``incumbent``, ``tick`` or ``iteration`` (see the module docstring).
    elapsed_s : float
        Seconds since the method started.
    nodes : int
        Search nodes so far (bnb: nodes processed; full: the MILP solver's B&B nodes;
        critical: iterations).
    incumbent : float or None
        Cost of the best solution found so far.
    bound : float or None
        A lower bound on the optimal cost (None when not known yet).
    gap : float or None
        ``(incumbent - bound) / max(|incumbent|, 1e-9)``.
    detail : str
        Free text (critical: the atom constrained).
    """

    method: str
    event: str
    elapsed_s: float
    nodes: int = 0
    incumbent: float | None = None
    bound: float | None = None
    gap: float | None = None
    detail: str = ""


ProgressCallback = Callable[[Progress], None]


def relative_gap(incumbent: float | None, bound: float | None) -> float | None:
    """The relative gap of an incumbent and a bound, or None when either is missing."""
    if incumbent is None or bound is None or not (math.isfinite(incumbent) and math.isfinite(bound)):
        return None
    return max(0.0, (incumbent - bound) / max(abs(incumbent), 1e-9))


class Ticker:
    """Rate-limits ``tick`` events: :meth:`due` is true at most every :data:`TICK_S` seconds."""

    def __init__(self, callback: ProgressCallback | None, method: str, period_s: float = TICK_S):
        self.callback = callback
        self.method = method
        self.period_s = period_s
        self.t0 = time.perf_counter()
        self._next = self.t0 + period_s

    def due(self) -> bool:
        if self.callback is None:
            return False
        now = time.perf_counter()
        if now < self._next:
            return False
        self._next = now + self.period_s
        return True

    def emit(self, event: str, nodes: int = 0, incumbent=None, bound=None, detail: str = "") -> None:
        if self.callback is None:
            return
        inc = None if incumbent is None or not math.isfinite(incumbent) else float(incumbent)
        bnd = None if bound is None or not math.isfinite(bound) else float(bound)
        self.callback(Progress(self.method, event, time.perf_counter() - self.t0, int(nodes), inc, bnd,
                               relative_gap(inc, bnd), detail))


def _num(v) -> str:
    return "-" if v is None else f"{v:.6g}"


class ProgressPrinter:
    """The CLI's view of :class:`Progress` events.

    Parameters
    ----------
    stream : file
        Where to write (the CLI uses stderr, so that ``--json -`` stays clean).
    live : bool
        Keep one line updated in place (``\\r``), for a terminal.
    log : bool
        Write a line per incumbent and per ``critical`` iteration (``--verbose``).
    label : str
        Prefix of every line (e.g. the scenario's name).
    """

    def __init__(self, stream: TextIO | None = None, *, live: bool = False, log: bool = False, label: str = ""):
        self.stream = stream if stream is not None else sys.stderr
        self.live = live
        self.log = log
        self.label = f"{label}: " if label else ""
        self._shown = 0

    def __call__(self, p: Progress) -> None:
        try:
            self._show(p)
        except BrokenPipeError:  # stderr's reader went away (`2>&1 | head`): stop showing, keep solving
            self.live = self.log = False

    def _show(self, p: Progress) -> None:
        if self.log and p.event in ("incumbent", "iteration"):
            self._clear()
            if p.event == "incumbent":
                gap = "" if p.gap is None else f", gap {100 * p.gap:.3g}%"
                text = f"incumbent: cost {_num(p.incumbent)}, bound {_num(p.bound)}{gap}, {p.nodes} nodes"
            else:  # critical: the cost of this iteration's MILP, and what it constrains next
                text = f"iteration {p.nodes}: cost {_num(p.incumbent)}" + (f", {p.detail}" if p.detail else "")
            self.stream.write(f"{self.label}[{p.elapsed_s:8.2f} s] {p.method} {text}\n")
        if self.live:
            gap = "-" if p.gap is None else f"{100 * p.gap:.3g}%"
            line = (f"{self.label}{p.method}: {p.nodes} nodes, incumbent {_num(p.incumbent)}, bound {_num(p.bound)}, "
                    f"gap {gap}, {p.elapsed_s:.1f} s")
            self.stream.write("\r" + line.ljust(self._shown))
            self._shown = len(line)
        self.stream.flush()

    def _clear(self) -> None:
        if self.live and self._shown:
            self.stream.write("\r" + " " * self._shown + "\r")
            self._shown = 0

    def close(self) -> None:
        """Remove the live line (before the summary is printed)."""
        try:
            self._clear()
            self.stream.flush()
        except BrokenPipeError:
            self.live = self.log = False
