"""The changing world of a receding-horizon run: which region is where, from which step on.

A :class:`World` holds the scripted events (checked once, when the run is set up), the regions known at
``t = 0``, the regions as known now and every change so far.  **A region that appears, moves or
disappears at ``t_s`` changes the world from ``t_s`` on**: :attr:`World.schedule` is the world as it was
at every step (a :class:`~mtlmilp.geometry.RegionSchedule`, the problem's ``region_history``), and as it
is now from the last change on.

Regions that are not there.  A region that has not appeared yet, or has vanished (an event with
``polytope=None``), is replaced by a tiny box far outside the output bounds (:func:`absent_region`): an
unsafe region there is never near, so it constrains nothing; a safe region there cannot be reached, so
a formula that needs it becomes infeasible (what a vanished goal means).  By default a region whose
*first* event (at ``t > 0``) gives a polytope is taken to appear then and is absent before it.

Teams.  An event, an ``initial_regions`` entry or a measured region may name a team's *shared* region
(``block``, in one agent's output space): it changes every agent's lifted copy ``r1.block, r2.block,
...`` at once, and the step records name the shared region.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any, Mapping

import numpy as np

from ..errors import ControllerError
from ..geometry import Polytope, RegionSchedule
from ..problem import Problem
from .records import shared_name

__all__ = ["Event", "World", "absent_region"]

#: Relative tolerance for an event time to count as a multiple of dt (the scenario loader's).
_STEP_TOL = 1e-9


def absent_region(problem: Problem, name: str) -> Polytope:
    """A tiny box far outside the outputs' reach, standing in for a region that is not there."""
    lo, hi = problem.system.output_bounds()
    lo = np.where(np.isfinite(lo), lo, -1e3)
    hi = np.where(np.isfinite(hi), hi, 1e3)
    span = float(np.max(hi - lo)) if len(hi) else 1.0
    corner = hi + 10.0 * max(span, 1.0)
    return Polytope.box(corner, corner + 1e-3 * max(span, 1.0), name=name)


@dataclass(frozen=True)
class Event:
    """A checked scripted change: ``region`` (a problem region) is ``polytope`` from ``step`` on."""

    time: float
    step: int
    region: str
    polytope: Polytope | None
    label: str = ""  # what the step records say changed (a team's shared region)


class World:
    """The regions of one run as they change: the scripted events, the regions known at ``t = 0``, the
    regions as known now and the changes so far.

    Parameters
    ----------
    problem : Problem
        The full-horizon problem (its regions, ``dt``, ``N`` and team).
    events : sequence
        Scripted changes (see :class:`~mtlmilp.control.RecedingHorizonController`), checked here.
    initial_regions : mapping, optional
        Regions known at ``t = 0`` (default: the problem's, minus regions that appear later).

    Raises
    ------
    ControllerError
        An event or an initial region that the problem cannot take, naming which and why.
    """

    def __init__(self, problem: Problem, events: Any = (),
                 initial_regions: Mapping[str, Polytope] | None = None) -> None:
        self.problem = problem
        self.events = self._check_events(events)
        if initial_regions is None:
            regions = dict(problem.regions)
            first: dict[str, Event] = {}
            for e in self.events:
                first.setdefault(e.region, e)
            for name, e in first.items():
                if e.step > 0 and e.polytope is not None:
                    regions[name] = absent_region(problem, name)
        else:
            given: dict[str, Polytope] = {}
            for k, v in dict(initial_regions).items():
                given.update(self.changes_of(k, v, "initial_regions", allow_none=False))
            regions = {**problem.regions, **given}
        self.initial_regions: dict[str, Polytope] = regions
        self.reset()

    def reset(self) -> None:
        """Back to the regions known at ``t = 0``, with no change and no event applied."""
        self.regions = dict(self.initial_regions)  # the world as known now
        self.changes: list[tuple[int, str, Polytope]] = []  # (step, name, polytope from that step on)
        self._next_event = 0

    @property
    def schedule(self) -> RegionSchedule:
        """The world as it was at every step so far, and as it is now from the last change on."""
        return RegionSchedule.from_changes(self.initial_regions, self.changes)

    def problem_from(self, x0: np.ndarray) -> Problem:
        """The run's problem from ``x0`` in this world: as it was at every step so far, as it is now after."""
        return replace(self.problem, x0=x0.copy()).with_regions(self.regions).with_region_history(
            self.schedule.history)

    # --- validation -------------------------------------------------------------
    def _shared(self, name: object) -> bool:
        """``name`` is a team's shared region (each agent has a lifted copy of it), not a region of its own."""
        team = self.problem.team
        return team is not None and isinstance(name, str) and name in team.regions and name not in self.problem.regions

    def changes_of(self, name: Any, poly: Any, where: str, allow_none: bool = True) -> dict[str, Any]:
        """The problem regions that a change of ``name`` to ``poly`` changes: the region itself, or every
        agent's copy of a team's shared region (``poly`` in one agent's output space, lifted)."""
        if poly is None and allow_none:
            if self._shared(name):
                shared_by = self.problem.team
                assert shared_by is not None  # a shared region is a team's
                return {f"{a}.{name}": None for a in shared_by.names}
            return {name: None}
        if not self._shared(name):
            return {name: self._check_polytope(name, poly, where)}
        team = self.problem.team
        assert team is not None  # a shared region is a team's
        if not isinstance(poly, Polytope):
            raise ControllerError(f"{where}: region '{name}' must be a Polytope or None, got {type(poly).__name__}")
        p = team.n_outputs_per_agent
        if poly.dim != p:
            raise ControllerError(f"{where}: region '{name}' is {poly.dim}-dimensional, each agent has {p} outputs "
                                  "(a shared region lives in one agent's output space)")
        return team.lift({name: poly if poly.name == name else poly.renamed(name)})

    def _check_polytope(self, name: Any, poly: Any, where: str) -> Polytope:
        if not isinstance(name, str) or name not in self.problem.regions:
            team = self.problem.team
            known = ", ".join(sorted(self.problem.regions if team is None else team.regions)) or "none"
            raise ControllerError(f"{where}: region {name!r} is not a region of the problem (regions: {known})")
        if not isinstance(poly, Polytope):
            raise ControllerError(f"{where}: region '{name}' must be a Polytope or None, got {type(poly).__name__}")
        p = self.problem.system.n_outputs
        if poly.dim != p:
            raise ControllerError(f"{where}: region '{name}' is {poly.dim}-dimensional, the system has {p} outputs")
        return poly if poly.name == name else poly.renamed(name)

    def _check_events(self, events: Any) -> tuple[Event, ...]:
        P = self.problem
        dt, N = P.dt, P.horizon_steps
        out: list[Event] = []
        seen: dict[tuple[str, int], int] = {}
        try:
            items = list(events)
        except TypeError:
            raise ControllerError(f"`events` must be a sequence of events, got {type(events).__name__}") from None
        for j, e in enumerate(items):
            where = f"event {j}"
            try:
                t, region, poly = e if isinstance(e, tuple) else (e.time, e.region, getattr(e, "polytope", None))
            except (AttributeError, ValueError, TypeError):
                raise ControllerError(f"{where}: must be (time, region, polytope) or have .time/.region/.polytope, "
                                      f"got {e!r:.60}") from None
            if isinstance(t, bool) or not isinstance(t, (int, float, np.integer, np.floating)):
                raise ControllerError(f"{where}: the time must be a number of seconds, got {t!r:.40}")
            t = float(t)
            if not math.isfinite(t) or t < 0:
                raise ControllerError(f"{where}: the time must be finite and non-negative seconds, got {t}")
            steps = t / dt
            k = int(round(steps))
            if abs(steps - k) > _STEP_TOL * max(1.0, steps):
                raise ControllerError(f"{where}: {t:g} s is not a multiple of dt = {dt:g} s")
            if k >= N:
                raise ControllerError(
                    f"{where}: {t:g} s is at or after the horizon ({N * dt:g} s); the controller's last "
                    f"decision is at {(N - 1) * dt:g} s, so the change could never be acted on")
            if not isinstance(region, str):
                raise ControllerError(f"{where}: the region must be a name, got {region!r:.40}")
            if poly is None and region not in P.regions and not self._shared(region):
                raise ControllerError(f"{where}: at {t:g} s removes region '{region}', "
                                      "which the problem does not have")
            changes = self.changes_of(region, poly, where)
            if (region, k) in seen:
                raise ControllerError(f"{where}: region '{region}' already has event {seen[region, k]} at {t:g} s; "
                                      "two changes of one region at one time are ambiguous")
            seen[region, k] = j
            label = shared_name(P.team, region)  # a team's lifted r1.block is shown as block
            out += [Event(t, k, name, lifted, label) for name, lifted in changes.items()]
        return tuple(sorted(out, key=lambda e: e.step))

    def measured(self, regions: object) -> dict[str, tuple[str, Polytope | None]]:
        """The problem regions that the regions measured at a step change, each with the name the records
        show (``regions``: a mapping of names to Polytope or None, or None for no measurement)."""
        live: dict[str, tuple[str, Polytope | None]] = {}
        if regions is None:
            return live
        if not isinstance(regions, Mapping):
            raise ControllerError(f"`regions` must be a mapping of names to Polytope or None, "
                                  f"got {type(regions).__name__}")
        for k, v in regions.items():
            label = shared_name(self.problem.team, k)
            live.update({name: (label, poly) for name, poly in self.changes_of(k, v, "regions").items()})
        return live

    # --- changes ----------------------------------------------------------------
    def advance(self, i: int, live: Mapping[str, tuple[str, Polytope | None]]) -> tuple[str, ...]:
        """Step ``i``'s world: every scripted event up to step ``i`` (from its own step on, even if that step
        was skipped), then the regions measured now (from step ``i`` on).  Returns the names that changed."""
        changed: list[str] = []
        while self._next_event < len(self.events) and self.events[self._next_event].step <= i:
            e = self.events[self._next_event]
            self._apply(e.step, e.region, e.polytope, changed, e.label)
            self._next_event += 1
        for name, (label, poly) in live.items():
            self._apply(i, name, poly, changed, label)
        return tuple(changed)

    def _apply(self, i: int, name: str, poly: Polytope | None, changed: list[str], label: str = "") -> None:
        new = poly if poly is not None else absent_region(self.problem, name)
        if new == self.regions.get(name):
            return
        self.regions[name] = new
        self.changes.append((i, name, new))
        label = label or name
        if label not in changed:
            changed.append(label)
