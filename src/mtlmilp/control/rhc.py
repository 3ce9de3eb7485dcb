"""Receding-horizon control in a changing world: the paper's Algorithm 2.

At step ``i = 0 .. N-1`` (time ``t_i = i dt``) the controller
(:meth:`RecedingHorizonController.step`, which :meth:`~RecedingHorizonController.run` calls
for every step of a scripted run)

1. takes the plant's measured state ``x_i``; the inputs ``u_0 .. u_{i-1}`` already
   applied are history (:meth:`Problem.with_fixed_inputs`), so the past trajectory is fixed and
   the formula is judged on *past and plan together* over the full horizon ``0 .. N`` (steps
   stay absolute, which is why active constraints carry over between steps without any shift);
2. updates the world from every event with ``time <= t_i`` and from the regions measured now.
   **A region that appears, moves or disappears at ``t_s`` changes the world from ``t_s`` on**;
   the past is judged against the world as it was (:attr:`Problem.region_history`,
   :class:`~mtlmilp.geometry.RegionSchedule`, docs/conventions.md).  An obstacle that appears
   over a place the robot has already passed is no violation; one that appears on the robot is;
   the future is planned against the world as known now;
3. plans ``u_i .. u_{N-1}`` with the chosen method under a compute budget
   (default ``dt``) such that :math:`\\rho_\\phi(x_{0..i}, \\hat x_{i+1..N}) \\ge \\rho_d`
   at minimum cost, with the measured past judged at what it allows: when the past alone keeps
   ``rho_d`` out of reach (a measurement a millimetre off a plan at ``rho_d``), at the best
   robustness any continuation can have, and the plan ahead still at ``rho_d``
   (:meth:`~RecedingHorizonController._judge_past`, docs/conventions.md, "Measurement error");
4. returns the first planned input ``u_i``, which the plant holds until ``t_{i+1}``.

Real time.  The controller always has an input.  If no verified plan arrives within the budget
(a time-out, an error, or a plan that came too late with ``strict_budget=True``), or the remainder
is proven infeasible (``status="infeasible"``), the step falls back (``over_budget``,
``fallback``).  After a proof of infeasibility with a past that violates the formula it first plans
for *the rest* of the formula: the same problem with every unsafe region forgiven at the steps
already done (``fallback="rest"``: an obstacle the robot was in cannot be undone, the goal can still
be reached).  Then it plans the most robust continuation (``fallback="max_robustness"``: the
continuation that maximises ``min(rho, rho_d)``, of the rest after a violation), so that a step that
cannot keep ``rho_d`` ahead still drives the best it can.  Both solves share the step's budget with
the proof.  Otherwise, of the
method's own last iterate (unverified: the paper's example drives on such
iterates), the previous plan and braking at every step, it applies the one with the highest
robustness (past forgiven) **among those that keep clear of every known unsafe region** (bloated by ``rho_d``)
from the next step on.  If none does, it solves for a plan that only avoids the unsafe regions
(``fallback="avoid"``); if that fails too, the candidate that comes least deep into an obstacle.
A stale plan is never replayed into an obstacle the controller knows about.  Nothing here raises
once the arguments of a step are valid.

Warm starts.  When nothing changed (no region event, the plant landed where
the model predicted) and the previous plan was proven optimal, its tail is
still optimal (principle of optimality on the fixed-past problem): it is
re-checked with the monitor and kept without solving (``status="kept"``).
A plant that lands within ``replan_tolerance`` of the prediction also keeps
the plan, re-simulated from the measured state, if it still has robustness
``>= rho_d`` (it is then near-optimal, not re-proven optimal).
Otherwise the method gets a :class:`~mtlmilp.result.WarmStart`
(``warm_start=``, which every method takes) built from the previous step's
result: ``critical`` uses its active set, ``bnb`` the previous plan as
incumbent when it still satisfies the formula under the new regions and its
commitments and decisions.

Teams.  For a team problem (:attr:`Problem.team`) an event, an ``initial_regions`` entry or a
measured region may name a *shared* region (``block``, in one agent's output space): it changes
every agent's lifted copy ``r1.block, r2.block, ...`` at once, so every agent avoids a new
obstacle from its appearance on; the step records and the JSON name the shared region.  The
brake (:func:`~mtlmilp.control.brake.brake_input`) acts on the stacked system (every agent
brakes), and the result carries the team's layout (:attr:`RecedingHorizonResult.agents`).

Regions that are not there.  A region that has not appeared yet, or has
vanished (an event with ``polytope=None``), is replaced by a tiny box far
outside the output bounds (:func:`absent_region`): an unsafe region there is
never near, so it constrains nothing; a safe region there cannot be reached,
so a formula that needs it becomes infeasible (what a vanished goal means).
By default a region whose *first* event (at ``t > 0``) gives a polytope is
taken to appear then and is absent before it; pass ``initial_regions=`` to
say otherwise.

Off the plan.  A measured state that differs from the model's prediction (the unicycle plant,
a disturbance, a robot that was pushed) is handled by re-planning from the *measured* state:
the model is augmented with a disturbance input ``w`` (``x_{k+1} = A x_k + B u_k + w_k``,
bounds ``w = 0``), and the past ``w_k = x^{meas}_{k+1} - A x^{meas}_k - B u_k`` is fixed with
the applied inputs, so the fixed past is exactly the measured past and the future is the model's.
With an exact plant no augmentation happens.

The verdict (:meth:`RecedingHorizonController.result`) is the monitor's robustness of the executed
(measured) trajectory against the world as it was at every step: ``satisfied`` (``>= rho_d``),
``satisfied_below_margin`` (in ``[0, rho_d)``, with the shortfall, its sample and atom) or
``violated`` (``< 0``).
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass, replace
from typing import Any, Callable, Mapping, Sequence, cast

import numpy as np

from ..errors import ControllerError, MtlMilpError, SpecError
from ..geometry import Polytope, RegionSchedule
from ..logic import Formula, LinearPredicate, Not, Region, polarity
from ..objective import Objective
from ..problem import Problem
from ..solvers.api import solve
from ..result import WarmStart
from ..solvers.registry import check, method_names, select
from ..status import Status
from .brake import brake_input
from .records import (
    MarginShortfall, RecedingHorizonResult, RunVerdict, StepRecord, StepStatus, _atom_text, shared_name,
)
from .plants import make_plant, saturation_warning

__all__ = [
    "MarginShortfall", "RecedingHorizonController", "RecedingHorizonResult", "RunVerdict", "StepRecord", "StepStatus", "absent_region",
    "available_methods", "controller_for_scenario", "default_method", "run_receding_horizon",
]

#: Measured-vs-predicted state difference below which the plant counts as "where the model said".
MATCH_TOLERANCE = 1e-9

#: Share of the remaining budget given to the method as its time limit (the rest covers model build and checks).
BUDGET_SHARE = 0.85

#: Environment variable that multiplies every per-step budget: for a machine far slower than the one the
#: budgets were chosen for, and for the test suite, whose correctness checks must not depend on the load of
#: a shared machine (real-time claims are measured in ``benchmarks/bench_rhc.py`` instead).
BUDGET_SCALE_VARIABLE = "MTLMILP_BUDGET_SCALE"


def budget_scale() -> float:
    """The factor of :data:`BUDGET_SCALE_VARIABLE` (1 when unset); a bad value is a :class:`ControllerError`."""
    text = os.environ.get(BUDGET_SCALE_VARIABLE, "").strip()
    if not text:
        return 1.0
    try:
        scale = float(text)
    except ValueError:
        scale = math.nan
    if not (math.isfinite(scale) and scale > 0):
        raise ControllerError(f"{BUDGET_SCALE_VARIABLE} must be a positive number, got {text!r}")
    return scale


#: A fallback solve (``rest``, ``max_robustness``, ``avoid``) starts only with this share of the budget left.
MIN_FALLBACK_SHARE = 0.1

#: The most robust continuation keeps the input cost as a tie-break worth at most this share of ``rho_d``.
MAX_ROBUST_PENALTY = 1e-3


def available_methods() -> tuple[str, ...]:
    """Every synthesis method the controller can drive (:func:`mtlmilp.solvers.registry.method_names`)."""
    return method_names()


def default_method(problem: Problem | None = None, solver: str = "highs", encoding: str | None = None) -> str:
    """The method the controller runs when none is given: what ``auto`` picks for the request.

    That is ``bnb`` on HiGHS (exact and, warm-started, within the real-time budget on the
    bundled dynamic scenario, see ``benchmarks/bench_rhc.py``), else ``full``
    (:func:`mtlmilp.solvers.registry.select`).
    """
    return select(problem, solver, encoding).name


def absent_region(problem: Problem, name: str) -> Polytope:
    """A tiny box far outside the outputs' reach, standing in for a region that is not there."""
    lo, hi = problem.system.output_bounds()
    lo = np.where(np.isfinite(lo), lo, -1e3)
    hi = np.where(np.isfinite(hi), hi, 1e3)
    span = float(np.max(hi - lo)) if len(hi) else 1.0
    corner = hi + 10.0 * max(span, 1.0)
    return Polytope.box(corner, corner + 1e-3 * max(span, 1.0), name=name)


@dataclass(frozen=True)
class _Event:
    time: float
    step: int
    region: str
    polytope: Polytope | None
    label: str = ""  # what the step records say changed (a team's shared region)


@dataclass(frozen=True)
class _Past:
    """A measured past that keeps ``rho_d`` out of reach (:meth:`RecedingHorizonController._judge_past`)."""

    cap: float                # the best robustness any continuation can reach
    step: int | None          # where the past decides it (the monitor's witness)
    atom: str
    problem: Problem          # the step's problem with the past judged at ``cap`` (or as it is)
    monitor: Any              # of the true problem (the record's robustness)
    moved: bool

    def describe(self, P: Problem) -> str:
        where = "" if self.step is None else f" at t = {self.step * P.dt:g} s ('{self.atom}')"
        if self.cap < 0:
            return f"the measured past violates the formula (robustness {self.cap:.4g}{where})"
        how = ("the past was judged at that margin, the plan ahead at rho_d" if self.moved else
               "a region of both polarities or a linear atom decides it: the past keeps rho_d")
        return (f"the measured past allows robustness {self.cap:.4g} < rho_d = {P.rho_d:g} "
                f"(short by {P.rho_d - self.cap:.3g}{where}); {how}")


#: Relative tolerance for an event time to count as a multiple of dt (the scenario loader's).
_STEP_TOL = 1e-9


def _finite_vector(value, size: int, what: str) -> np.ndarray:
    """``value`` as a flat float array of ``size`` finite entries, or a ControllerError naming ``what``."""
    try:
        v = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ControllerError(f"{what} must be numeric, got {value!r:.60}") from None
    if v.size != size or not np.all(np.isfinite(v)):
        raise ControllerError(f"{what} must be {size} finite numbers, got {np.array2string(v, precision=4)}")
    return v


class RecedingHorizonController:
    """The paper's Algorithm 2, one step at a time (see the module docstring for the loop).

    Use it live: ``controller.step(t, x_measured, regions)`` at every sample returns the input to
    apply (:class:`StepRecord`); ``controller.result(x_final)`` judges the run so far;
    ``controller.reset()`` starts over.  :meth:`run` drives the plant over the whole horizon
    with the scripted ``events``, through the same :meth:`step`.

    Parameters
    ----------
    problem : Problem
        The full-horizon problem (``x0``, formula, regions at ``t = 0``, ``rho_d``, ``N``).
    events : sequence
        Scripted changes of the world: objects with ``time`` (s), ``region`` and ``polytope``
        (``None``: the region vanishes), e.g. the scenario loader's ``RegionEvent``, or
        ``(time, region, polytope)`` tuples.  Each is checked here (:class:`ControllerError`):
        a finite time, a multiple of ``dt``, before the horizon ``N dt`` (the last decision is at
        ``(N - 1) dt``; a change at ``N dt`` could not be acted on), a region of the problem,
        a :class:`Polytope` of the output dimension or ``None``, and no two events for the
        same region at the same time.
    method : str, optional
        ``critical``, ``bnb`` or ``full`` (default or ``"auto"``: :func:`default_method`); a method that
        cannot solve the problem with ``solver``/``encoding`` is refused here with the reason
        (:mod:`mtlmilp.solvers.registry`).
    budget : float, optional
        Seconds of compute per step (default ``dt``); the method gets ``0.85`` of what is left as its
        ``time_limit``.  Both budgets are multiplied by ``$MTLMILP_BUDGET_SCALE`` when it is set.
    initial_budget : float, optional
        Budget of step 0.  Default ``None``: unlimited, because Algorithm 2 line 1 computes the first
        plan before the robot starts.
    plant : str or plant object, optional
        ``"model"`` (default: the planning model itself, whatever linear system it is) or ``"unicycle"``
        (the m3pi), or an object with ``reset``/``step``/``measure`` (and a ``name``); used by :meth:`run` only.
    strict_budget : bool
        A verified plan that arrives after the budget is not applied (real-time semantics).
    reuse : bool
        Keep the previous optimal plan when nothing changed (see the module docstring).
    replan_tolerance : float
        A plant that lands within this distance (inf-norm of the state, model units) of the model's
        prediction counts as "nothing changed": the previous plan, re-simulated from the measured
        state, is kept if it still has robustness >= rho_d (near-optimal rather than re-proven).
    initial_regions : mapping, optional
        Regions known at ``t = 0`` (default: the problem's, minus regions that appear later).
    solver, encoding : str
        Passed to :func:`mtlmilp.solve`.
    method_options : dict, optional
        Extra keyword arguments of the method.
    progress : callable, optional
        Called as ``progress(step_record, n_steps)`` after every step of :meth:`run`.
    """

    def __init__(self, problem: Problem, events: Sequence = (), *, method: str | None = None,
                 budget: float | None = None, plant="model", strict_budget: bool = True,
                 reuse: bool = True, initial_regions: Mapping[str, Polytope] | None = None,
                 solver: str = "highs", encoding: str | None = None, method_options: dict | None = None,
                 progress: Callable[[StepRecord, int], None] | None = None,
                 replan_tolerance: float = 1e-3, initial_budget: float | None = None) -> None:
        # refused up front (with the registry's reason), not at every step of the run
        info = select(problem, solver, encoding) if method in (None, "auto") else check(method, problem, solver, encoding)
        self.method = info.name
        self.problem = problem
        self.budget = float(problem.dt if budget is None else budget)
        if not self.budget > 0:
            raise SpecError(f"`budget` must be positive seconds, got {budget}")
        self.budget *= budget_scale()
        self.events = self._check_events(events)
        self.plant = make_plant(plant, problem.system) if isinstance(plant, str) else plant
        #: Warnings about the run, given before it starts (also issued with :func:`warnings.warn`).
        self.warnings: list[str] = []
        if getattr(self.plant, "name", "") == "unicycle":
            why = saturation_warning(problem.system, getattr(self.plant, "L", 0.5))
            if why is not None:
                self.warnings.append(why)
                import warnings

                warnings.warn(why, UserWarning, stacklevel=2)
        self.plant_name = getattr(self.plant, "name", type(self.plant).__name__)
        self.strict_budget = strict_budget
        self.reuse = reuse
        self.solver = solver
        self.encoding = encoding
        self.method_options = dict(method_options or {})
        self.progress = progress
        self.replan_tolerance = float(replan_tolerance)
        self.initial_budget = None if initial_budget is None else float(initial_budget) * budget_scale()
        if initial_regions is None:
            regions = dict(problem.regions)
            first: dict[str, _Event] = {}
            for e in self.events:
                first.setdefault(e.region, e)
            for name, e in first.items():
                if e.step > 0 and e.polytope is not None:
                    regions[name] = absent_region(problem, name)
        else:
            given = {}
            for k, v in dict(initial_regions).items():
                given.update(self._changes_of(k, v, "initial_regions", allow_none=False))
            regions = {**problem.regions, **given}
        self.initial_regions = regions
        self._safe, self._unsafe = polarity(problem.formula)
        self.reset()

    # --- validation -------------------------------------------------------------
    def _shared(self, name) -> bool:
        """``name`` is a team's shared region (each agent has a lifted copy of it), not a region of its own."""
        team = self.problem.team
        return team is not None and isinstance(name, str) and name in team.regions and name not in self.problem.regions

    def _changes_of(self, name, poly, where: str, allow_none: bool = True) -> dict:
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

    def _check_polytope(self, name, poly, where: str) -> Polytope:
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

    def _check_events(self, events) -> tuple[_Event, ...]:
        P = self.problem
        dt, N = P.dt, P.horizon_steps
        out: list[_Event] = []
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
            changes = self._changes_of(region, poly, where)
            if (region, k) in seen:
                raise ControllerError(f"{where}: region '{region}' already has event {seen[region, k]} at {t:g} s; "
                                      "two changes of one region at one time are ambiguous")
            seen[region, k] = j
            label = shared_name(P.team, region)  # a team's lifted r1.block is shown as block
            out += [_Event(t, k, name, lifted, label) for name, lifted in changes.items()]
        return tuple(sorted(out, key=lambda e: e.step))

    def _step_index(self, t) -> int:
        P = self.problem
        if isinstance(t, bool) or not isinstance(t, (int, float, np.integer, np.floating)) or not math.isfinite(t):
            raise ControllerError(f"the step time must be finite seconds, got {t!r:.40}")
        i = int(round(float(t) / P.dt))
        if i < 0:
            raise ControllerError(f"the step time {float(t):g} s is negative")
        if i >= P.horizon_steps:
            raise ControllerError(f"t = {float(t):g} s is at or after the horizon's last decision "
                                  f"({(P.horizon_steps - 1) * P.dt:g} s); call reset() to start over")
        if self._next == 0 and i != 0:
            raise ControllerError(f"the first step must be at t = 0 (got {float(t):g} s)")
        if i < self._next:
            raise ControllerError(f"t = {float(t):g} s is step {i}, but step {self._next - 1} was already taken; "
                                  "steps go forward (call reset() to start over)")
        return i

    # --- state ----------------------------------------------------------------
    def reset(self) -> None:
        """Forget the run: back to ``t = 0``, the initial regions and no plan."""
        P = self.problem
        N, n, m = P.horizon_steps, P.system.n_states, P.system.n_inputs
        self._x = np.zeros((N + 1, n))
        self._u = np.zeros((N, m))
        self._w = np.zeros((N, n))
        self._mismatch = False
        self._next = 0                     # the next step to be taken
        self._ev_i = 0
        self._regions = dict(self.initial_regions)  # the world as known now
        self._changes: list[tuple[int, str, Polytope]] = []  # (step, name, polytope from that step on)
        self._prev_u: np.ndarray | None = None
        self._prev_optimal = False
        self._hints: dict[str, Any] = {}
        self._fallback_sequence: np.ndarray | None = None
        self._past: _Past | None = None
        self._inradius: dict[Polytope, float] = {}
        self._moved: dict[tuple, Polytope] = {}
        self.records: list[StepRecord] = []

    @property
    def region_schedule(self) -> RegionSchedule:
        """The world as it was at every step so far, and as it is now from the last change on."""
        return RegionSchedule.from_changes(self.initial_regions, self._changes)

    def _apply_change(self, i: int, name: str, poly: Polytope | None, changed: list[str], label: str = "") -> None:
        new = poly if poly is not None else absent_region(self.problem, name)
        if new == self._regions.get(name):
            return
        self._regions[name] = new
        self._changes.append((i, name, new))
        label = label or name
        if label not in changed:
            changed.append(label)

    # --- one step -------------------------------------------------------------
    def step(self, t: float, x_measured, regions: Mapping[str, Polytope | None] | None = None) -> StepRecord:
        """Decide the input to apply at ``t`` from the measured state and the world as now known.

        Parameters
        ----------
        t : float
            Seconds since the start; the step is ``i = round(t / dt)``.  The first call is at
            ``t = 0``, then ``i`` must increase and stay below ``N``.  Skipped steps are filled
            as if the last input had been held (zero-order hold) and the plant had followed the
            model; the measurement at ``t`` then shows any difference.
        x_measured : array_like, shape (n,)
            The plant's state in the model's coordinates.  It may be off the plan (a disturbance,
            a plant that is not the model, a robot that was pushed): the difference from the
            model's prediction is recorded as a disturbance ``w_{i-1}`` of the fixed past, so the
            past is exactly what was measured, and the controller re-plans from it (unless it is
            within ``replan_tolerance`` and the previous plan still satisfies the formula).  At
            ``t = 0`` it replaces the problem's ``x0``.
        regions : mapping of str to Polytope or None, optional
            Regions as measured now: each replaces the known region from this step on
            (``None``: the region is gone).  The scripted ``events`` up to ``t`` are applied first.

        Returns
        -------
        StepRecord
            ``applied`` is the input to hold until the next step; never missing, whatever happened.

        Raises
        ------
        ControllerError
            Bad arguments (a step out of order or past the horizon, a state of the wrong size or not
            finite, an unknown region or a region of the wrong dimension).  Nothing raises once the
            arguments are valid.
        """
        P = self.problem
        N, n = P.horizon_steps, P.system.n_states
        i = self._step_index(t)
        x = _finite_vector(x_measured, n, "`x_measured`")
        live = {}
        if regions is not None:
            if not isinstance(regions, Mapping):
                raise ControllerError(f"`regions` must be a mapping of names to Polytope or None, "
                                      f"got {type(regions).__name__}")
            for k, v in regions.items():
                label = shared_name(P.team, k)
                live.update({name: (label, poly) for name, poly in self._changes_of(k, v, "regions").items()})
        A, B = np.asarray(P.system.A), np.asarray(P.system.B)
        for j in range(self._next, i):  # skipped steps: the last input held, the model followed
            self._u[j] = self._u[j - 1] if j > 0 else 0.0
            self._x[j + 1] = A @ self._x[j] + B @ self._u[j]
        self._x[i] = x
        if i > 0:
            self._w[i - 1] = x - (A @ self._x[i - 1] + B @ self._u[i - 1])
            if np.abs(self._w[i - 1]).max() > MATCH_TOLERANCE:
                self._mismatch = True
        changed: list[str] = []
        while self._ev_i < len(self.events) and self.events[self._ev_i].step <= i:
            e = self.events[self._ev_i]
            self._apply_change(e.step, e.region, e.polytope, changed, e.label)  # then, even if e.step was skipped
            self._ev_i += 1
        for name, (label, poly) in live.items():
            self._apply_change(i, name, poly, changed, label)
        rec, full_u, optimal = self._decide(i, i * P.dt, tuple(changed))
        self.records.append(rec)
        self._prev_u, self._prev_optimal = full_u, optimal
        self._u[i] = rec.applied
        self._next = i + 1
        if i + 1 <= N:  # the model's prediction until the next measurement
            self._x[i + 1] = A @ x + B @ rec.applied
        return rec

    def replace_applied(self, u) -> None:
        """Say that the last step's input was ``u``, not the one returned (a caller that braked instead).

        The fixed past then holds ``u``, and the next measurement is compared with the model's
        prediction under ``u``.
        """
        if self._next == 0:
            raise ControllerError("no step has been taken yet")
        P = self.problem
        m = P.system.n_inputs
        u = _finite_vector(u, m, "the input")
        i = self._next - 1
        self._u[i] = np.clip(u, np.asarray(P.system.input_lower, float), np.asarray(P.system.input_upper, float))
        self._x[i + 1] = np.asarray(P.system.A) @ self._x[i] + np.asarray(P.system.B) @ self._u[i]
        if self._prev_u is not None:
            self._prev_u = self._prev_u.copy()
            self._prev_u[i] = self._u[i]
        self._prev_optimal = False  # the plan it belonged to is not being followed

    def brake_input(self, x) -> np.ndarray:
        """The input that leaves the model at rest from state ``x`` as far as the input bounds allow
        (:func:`mtlmilp.control.brake.brake_input`: ``-v/dt`` for the double integrator)."""
        return brake_input(self.problem.system, x)

    # --- the scripted loop ------------------------------------------------------
    def run(self) -> RecedingHorizonResult:
        """Run Algorithm 2 over the whole horizon with the scripted events; never raises once started."""
        P = self.problem
        N = P.horizon_steps
        self.reset()
        x = self.plant.reset(P.x0)
        for i in range(N):
            rec = self.step(i * P.dt, x)
            try:
                x = self.plant.step(rec.applied)
            except MtlMilpError as exc:  # pragma: no cover - plant failure: hold the state
                x = self._x[i].copy()
                self.records[-1] = replace(rec, status=StepStatus.ERROR, message=f"{rec.message}; plant: {exc}")
            if self.progress is not None:
                self.progress(self.records[-1], N)
        return self.result(x)

    def _problem_at(self, i) -> Problem:
        """Step ``i``'s problem: the world as known (past as it was), the measured past fixed."""
        x_meas, u_app, w_past = self._x, self._u, self._w
        P = replace(self.problem, x0=x_meas[0].copy()).with_regions(self._regions)
        P = P.with_region_history(self.region_schedule.history)
        if not self._mismatch:
            return P.with_fixed_inputs(u_app[:i])
        sysm = P.system
        n, m = sysm.n_states, sysm.n_inputs
        aug = type(sysm)(
            A=sysm.A, B=np.hstack([sysm.B, np.eye(n)]), C=sysm.C, dt=sysm.dt,
            state_lower=sysm.state_lower, state_upper=sysm.state_upper,
            input_lower=np.concatenate([sysm.input_lower, np.zeros(n)]),
            input_upper=np.concatenate([sysm.input_upper, np.zeros(n)]),
            output_names=sysm.output_names,
        )
        R = np.ones(m) if P.input_weights is None else P.input_weights
        # the disturbance inputs are jumps at the samples; between them the model's own path runs
        # (a team's layout does not tile the augmented inputs: the step's problem is solved without it)
        P = replace(P, system=aug, input_weights=np.concatenate([R, np.zeros(n)]), path_system=sysm, team=None)
        return P.with_fixed_inputs(np.hstack([u_app[:i], w_past[:i]]))

    def _judge_past(self, i: int, Pi: Problem) -> "_Past | None":
        """The measured past as the measurements allow: ``None`` when it does not keep ``rho_d`` out of reach.

        The past is fixed: the outputs ``y_0 .. y_i`` are measured and the inputs ``u_0 .. u_{i-1}``
        applied.  An upper bound of the robustness of *every* continuation is the monitor's value with
        every future atom instance (outputs at ``k > i``, inputs at ``k >= i``) set to ``+inf``
        (min/max are monotone).  When that bound ``rho_p`` is in ``[0, rho_d)`` the past alone
        rules ``rho_d`` out, typically by a measurement a millimetre off a plan that sat exactly at
        ``rho_d``.  The step then plans on the same problem with the past judged at ``rho_p`` and the
        future at ``rho_d``: on steps ``0 .. i`` every region is moved by ``delta = rho_d - rho_p``
        (a safe one bloated, an unsafe one shrunk; rows have unit length, so every margin there
        gains exactly ``delta``), so ``rho_d`` on the moved regions is ``rho_p`` on the past.  A region
        that is both safe and unsafe, or a linear atom, cannot be moved one way: it keeps ``rho_d``
        (and a step that then cannot meet it plans the most robust continuation).  In continuous-time
        mode the strengthened formula's atoms are fixed when the problem is built: nothing is moved.
        A past below 0 violates the formula: it is reported, and the fallbacks forgive it
        (``fallback="rest"``).
        """
        P = self.problem
        if P.rho_d <= 0 or Pi.continuous_time:
            return None
        m = P.system.n_inputs
        x, U = self._simulate(Pi, self._u, m)  # the past and any continuation (the bound ignores the latter)
        mon = Pi.monitor()
        sig = Pi.signal(Pi.outputs(x), U)
        signals = mon.evaluate(sig, witness=False).signals
        outputs = set(Pi.output_names)
        atoms: dict[Formula, np.ndarray] = {}
        for node in mon.nodes:
            if isinstance(node, (Region, Not)):
                first = i + 1
            elif isinstance(node, LinearPredicate):
                first = i + 1 if set(node.names) <= outputs else i
            else:
                continue
            free = np.array(signals[node], dtype=float)
            free[first:] = math.inf
            atoms[node] = free
        bound = mon.evaluate(sig, witness=True, atom_signals=atoms)
        cap = float(bound.value)
        if not cap < P.rho_d - P.robustness_tolerance:
            return None
        w = bound.critical
        step = None if w is None else int(w.step)
        atom = "" if w is None else _atom_text(w)
        if cap < 0:
            return _Past(cap, step, atom, Pi, mon, moved=False)
        # a hair more than the shortfall, so that the past's deciding atom is not exactly on the threshold
        tol = P.robustness_tolerance
        delta = min(P.rho_d - cap + tol, P.rho_d)
        # Only the past instances in [cap, rho_d) change truth at the threshold rho_d when moved by delta:
        # a region is moved on the past segments that hold one (fewer new polytopes for the solvers).
        touched: dict[str, np.ndarray] = {}
        for node in mon.nodes:
            if isinstance(node, (Region, Not)):
                name = node.name if isinstance(node, Region) else cast(Region, node.operand).name  # ! on a region
                v = np.asarray(signals[node][: i + 1])
                hit = (v >= cap - tol) & (v < P.rho_d)
                touched[name] = hit | touched[name] if name in touched else hit
        history = dict(Pi.region_history or {})
        schedule = Pi.region_schedule
        T = P.horizon_steps + 1
        y_past = Pi.outputs(x[: i + 1])
        moved = False
        for name in sorted((self._safe | self._unsafe) - (self._safe & self._unsafe)):
            past_hit = touched.get(name)
            if past_hit is None or not past_hit.any():
                continue
            safe = name in self._safe
            pieces = []
            for a, b, poly in schedule.segments(name, T):
                if a <= i:
                    stop = min(b, i + 1)
                    past_poly = poly
                    if past_hit[a:stop].any():
                        past_poly = self._moved_polytope(name, poly, delta, cap, safe, y_past[a:stop])
                    pieces.append((stop, past_poly))
                    moved |= past_poly is not poly
                if b > i + 1:
                    pieces.append((b, poly))
            history[name] = tuple(pieces[:-1])  # the last piece is the current polytope (steps i+1 .. N)
        history = {k: v for k, v in history.items() if v}
        return _Past(cap, step, atom, Pi.with_region_history(history) if moved else Pi, mon, moved=moved)

    def _moved_polytope(self, name, poly, delta, cap, safe, y_past) -> Polytope:
        """``poly`` on the past samples ``y_past``: bloated by ``delta`` (safe) or shrunk by it (unsafe).

        The same object for the same request, so that the per-polytope caches of the solvers and the
        monitor keep working from step to step.  An unsafe region no larger than ``delta`` (its inradius)
        would be emptied: if every one of those samples is at least ``cap`` outside it, ``!name`` holds
        there at the past's margin whatever the region is, so it is replaced by the region that is not
        there (:func:`absent_region`); otherwise it is left as it is (the past keeps ``rho_d`` there).
        """
        key = (poly, delta, safe)
        out = self._moved.get(key)
        if out is not None:
            return out
        if not safe:
            radius = self._inradius.get(poly)
            if radius is None:
                radius = self._inradius[poly] = float(poly.chebyshev()[1])
            if not radius > delta + 1e-9 * max(1.0, abs(delta)):  # decided by the samples: not cached
                if len(y_past) and np.all(-np.asarray(poly.margin(y_past)) >= cap):
                    return absent_region(self.problem, name)
                return poly
        out = self._moved[key] = poly.bloat(delta) if safe else poly.shrink(delta)
        return out

    @staticmethod
    def _simulate(Pi: Problem, u_full: np.ndarray, n_model_inputs: int):
        """States and full input matrix of the fixed-past problem with the model inputs ``u_full`` (N, m)."""
        sysm = Pi.system
        U = np.zeros((Pi.horizon_steps, sysm.n_inputs))
        U[:, :n_model_inputs] = u_full
        if Pi.fixed_inputs is not None:
            U[: Pi.fixed_inputs.shape[0]] = Pi.fixed_inputs
        return sysm.simulate(Pi.x0, U), U

    def _evaluate(self, Pi: Problem, u_full: np.ndarray, n_model_inputs: int, monitor=None):
        """Simulate the fixed-past problem with the model inputs ``u_full`` (N, m); robustness and states."""
        x, U = self._simulate(Pi, u_full, n_model_inputs)
        rob = (monitor or Pi.monitor()).evaluate(Pi.signal(Pi.outputs(x), U), witness=False).value
        return x, U, rob

    def _decide(self, i, t_i, changed):
        """Step ``i``'s decision: the plan, or what replaces it, recorded against the world as it is.

        The measured past is judged at what it allows (:meth:`_judge_past`): the methods plan on that
        problem, and the record's robustness is the monitor's on the true past and the plan.
        """
        t0 = time.perf_counter()
        self._past = None
        try:
            Pi = self._problem_at(i)
            self._past = self._judge_past(i, Pi)
        except MtlMilpError as exc:
            return self._fallback_record(i, t_i, changed, t0, self._prev_u, None, StepStatus.ERROR, str(exc),
                                         ""), self._prev_u, False
        past = self._past
        Pq = Pi if past is None else past.problem
        rec, full_u, optimal = self._plan(i, t_i, changed, Pq, t0)
        if past is None:
            return rec, full_u, optimal
        rob = None  # the record's own value was judged with the past moved: up to the shortfall too high
        if full_u is not None:
            try:
                rob = float(self._evaluate(Pi, full_u, self.problem.system.n_inputs, past.monitor)[2])
            except MtlMilpError:
                pass
        return replace(rec, robustness=rob, past_robustness=past.cap,
                       message=f"{rec.message}; {past.describe(self.problem)}".lstrip("; ")), full_u, optimal

    def _plan(self, i, t_i, changed, Pi, t0):
        """Algorithm 2's lines 3-4 on the fixed-past problem ``Pi``: keep, plan, or fall back."""
        P = self.problem
        m = P.system.n_inputs
        rho_d = P.rho_d
        prev_u, prev_optimal, hints = self._prev_u, self._prev_optimal, self._hints
        u_app, w_past = self._u, self._w
        candidate = None
        cand_rob = -math.inf
        if prev_u is not None:
            cand_u = prev_u.copy()
            cand_u[:i] = u_app[:i]
            try:
                cx, cU, cand_rob = self._evaluate(Pi, cand_u, m)
                candidate = (cx, cU, cand_u)
            except MtlMilpError:
                candidate = None
        landed = i == 0 or np.abs(w_past[i - 1]).max() <= max(MATCH_TOLERANCE, self.replan_tolerance)
        if (self.reuse and candidate is not None and not changed and landed and prev_optimal
                and cand_rob >= rho_d - P.robustness_tolerance):
            rec = StepRecord(i, t_i, time.perf_counter() - t0, 0, False, cand_rob, changed, StepStatus.KEPT, None,
                             candidate[0][i:], cand_u[i].copy(), "reused",
                             "previous optimal plan still satisfies the formula; kept without solving")
            return rec, cand_u, True

        kwargs = dict(self.method_options)
        # every method takes a WarmStart and uses what it can: critical the active pairs, bnb the
        # incumbent (the previous plan, when it still satisfies the formula) and the commitments
        warm = hints.get("warm_start") or WarmStart()
        if candidate is not None and cand_rob >= rho_d - P.robustness_tolerance:
            warm = replace(warm, incumbent=(candidate[0], candidate[1]))
        kwargs["warm_start"] = warm
        budget = self.budget if i > 0 else self.initial_budget
        limit = None
        if budget is not None:
            limit = max(BUDGET_SHARE * (budget - (time.perf_counter() - t0)), 1e-3)
        try:
            res = solve(Pi, self.method, encoding=self.encoding, solver=self.solver, time_limit=limit, **kwargs)
        except Exception as exc:  # noqa: BLE001 - the controller must always have an input
            return self._fallback_record(i, t_i, changed, t0, prev_u, None, StepStatus.ERROR,
                                         f"{type(exc).__name__}: {exc}", "error", Pi=Pi, budget=budget), prev_u, False
        if res.status is Status.INTERRUPTED:
            raise KeyboardInterrupt  # Ctrl-C during the solve: stop the run (the caller decides what follows)
        elapsed = time.perf_counter() - t0
        learnt = res.warm_start or WarmStart()
        hints["warm_start"] = self._harvest(hints.get("warm_start"), res.warm_start)
        iters = int(res.counts.nodes or 0) if self.method == "bnb" else (
            len(res.iterations) if self.method == "critical" else int(res.counts.nodes or 0))
        late = budget is not None and elapsed > budget and self.strict_budget
        if res.ok and not late:
            u_full = np.asarray(res.u)[:, :m]
            over = budget is not None and elapsed > budget
            rec = StepRecord(i, t_i, elapsed, iters, over, float(res.robustness), changed, StepStatus.PLANNED, None,
                             np.asarray(res.x)[i:], u_full[i].copy(), res.status.value, res.message)
            return rec, u_full, res.status is Status.OPTIMAL
        status = StepStatus.INFEASIBLE if res.status is Status.INFEASIBLE else StepStatus.FALLBACK
        msg = res.message or res.status.value
        if status is StepStatus.INFEASIBLE:  # say from where: the solver's diagnosis reads the whole fixed past
            y_i = Pi.outputs(self._x[i:i + 1])[0]
            msg = (f"from the output measured at t = {t_i:g} s, "
                   f"({', '.join(f'{v:.4g}' for v in y_i)}), no continuation meets rho_d = {rho_d:g}: {msg}")
        if late and res.ok:
            msg = f"a verified plan arrived after {elapsed:.3g} s > budget {budget:g} s"
        iterate = None
        if res.u is not None and np.all(np.isfinite(res.u)):
            iterate = np.asarray(res.u)[:, :m]  # unverified, or verified but late
        elif learnt.iterate is not None:  # critical: its last MILP trajectory, unverified
            iterate = np.asarray(learnt.iterate[1])[:, :m]
        rec = self._fallback_record(i, t_i, changed, t0, prev_u, iterate, status, msg, res.status.value,
                                    iters=iters, Pi=Pi, budget=budget)
        # the sequence applied is the "previous plan" of the next step
        nxt = self._fallback_sequence
        if nxt is not None:
            nxt = nxt.copy()
            nxt[i] = rec.applied
        return rec, nxt, False

    # --- when there is no plan ----------------------------------------------------
    def _safety_formula(self, i: int):
        """``G[(i+1) dt, N dt] (!U_1 & ...)`` over the formula's unsafe regions: keep away from every known
        obstacle from the first step the input can still move (``None`` without unsafe regions)."""
        if not self._unsafe:
            return None
        from ..logic import parse

        P = self.problem
        avoid = " & ".join(f"!{name}" for name in sorted(self._unsafe))
        return parse(f"G[{(i + 1) * P.dt!r},{P.horizon_steps * P.dt!r}] ({avoid})")

    def _fallback_record(self, i, t_i, changed, t0, prev_u, iterate, status, msg, solver_status, *,
                         iters=0, Pi=None, budget=None):
        """The input when no fresh plan can be applied; never one that drives into a known obstacle.

        After a proof that no continuation meets ``rho_d`` (``INFEASIBLE``): with a past that violates
        the formula, a plan for the rest of it (``rest``, the past forgiven); then the most robust
        continuation (``max_robustness``, :meth:`_most_robust`; of the rest when the past violates).
        Both are verified plans, solved with what is left of the budget.  Otherwise, or when neither is
        found: candidates: the method's iterate, the previous plan, and braking at every step (each with the
        measured past).  A candidate is *safe* when it keeps the outputs outside every unsafe region
        of the formula (as known now, bloated by ``rho_d``) from step ``i + 1`` on, the first step the
        input can still change.  Of the safe candidates the one with the highest robustness of the
        whole formula is applied.  If none is safe, a plan that only avoids the unsafe regions is
        solved for (``avoid``, with what is left of the budget, :meth:`_solve_within`); if even that
        fails, the candidate that comes least deep into an obstacle (usually braking) is applied.
        """
        P = self.problem
        m = P.system.n_inputs
        u_lo = np.asarray(P.system.input_lower, float)
        u_hi = np.asarray(P.system.input_upper, float)
        self._fallback_sequence = prev_u
        if Pi is None:
            u = brake_input(P.system, self._x[i])
            return StepRecord(i, t_i, time.perf_counter() - t0, iters, True, None, changed, status, "brake",
                              self._x[i:i + 1].copy(), u, solver_status, f"{msg}; applied the brake")
        # "the rest of the spec": the same problem with the past forgiven (no known obstacle at steps <= i,
        # which no input can change any more); it ranks the candidates, and after a proof of infeasibility
        # with a past that violates the formula it is solved for first, so that a violation that already
        # happened does not stop the robot from doing the rest (reaching the goal, avoiding what is ahead)
        rest = self._forgiving(i, Pi)
        if status is StepStatus.INFEASIBLE:
            past = getattr(self, "_past", None)
            # without a judgement of the past (rho_d = 0, continuous time) try the rest whenever it differs,
            # as before the past was judged: a robot that clipped an obstacle still goes on to the goal
            violated = past.cap < 0 if past is not None else rest is not Pi
            base = rest if violated else Pi
            if violated and rest is not Pi:
                planned = self._solve_within(rest, t0, budget)
                if planned is not None:
                    seq = np.asarray(planned.u)[:, :m]
                    rec = self._verified_record(
                        i, t_i, changed, t0, iters, status, "rest", Pi, seq, solver_status, budget,
                        f"{msg}; the past already violates the formula: applied a plan for the rest "
                        f"of it (robustness {float(planned.robustness):.4g} with the past forgiven)")
                    if rec is not None:
                        return rec
            robust = self._most_robust(base, t0, budget)
            if robust is not None:
                seq = np.asarray(robust.u)[:, :m]
                best = "the best any continuation reaches" if robust.status is Status.OPTIMAL else \
                    "the best found within the budget"
                rec = self._verified_record(
                    i, t_i, changed, t0, iters, status, "max_robustness", Pi, seq, solver_status, budget,
                    f"{msg}; applied the most robust continuation instead (robustness "
                    f"{float(robust.robustness):.4g} < rho_d = {P.rho_d:g}{' with the past forgiven' if violated else ''}"
                    f", {best})")
                if rec is not None:
                    return rec
        safety = self._safety_formula(i)
        safety_mon = None
        if safety is not None:
            from ..logic import Monitor

            safety_mon = Monitor(safety, Pi.regions, P.dt, Pi.output_names)
        brake_seq = self._brake_sequence(i, Pi)
        options = [(k, q) for k, q in (("iterate", iterate), ("previous_plan", prev_u), ("brake", brake_seq))
                   if q is not None]
        scored = []  # (safe, safety robustness, robustness, order, kind, sequence, planned states)
        for order, (kind, seq) in enumerate(options):
            seq = np.vstack([self._u[:i], np.clip(seq[i:], u_lo, u_hi)])
            try:
                x, _U, rob = self._evaluate(Pi, seq, m)
                y = Pi.outputs(x)
                rest_rob = rob if rest is Pi else rest.monitor().evaluate(rest.signal(y, _U), witness=False).value
                srob = math.inf if safety_mon is None else safety_mon.evaluate(y, witness=False).value
            except MtlMilpError:
                continue
            safe = srob >= P.rho_d - P.robustness_tolerance
            scored.append((safe, srob, rest_rob, -order, kind, seq, x[i:], rob))
        safe_ones = [c for c in scored if c[0]]
        if safe_ones:
            best = max(safe_ones, key=lambda c: (c[2], c[3]))
        else:
            best = self._avoid_plan(i, Pi, safety, t0, budget)
            if best is None and scored:
                best = max(scored, key=lambda c: (c[1], c[3]))
        if best is None:
            u = brake_input(P.system, self._x[i])
            return StepRecord(i, t_i, time.perf_counter() - t0, iters, True, None, changed, status, "brake",
                              self._x[i:i + 1].copy(), u, solver_status, f"{msg}; applied the brake")
        _safe, _srob, _rest_rob, _o, kind, seq, plan, rob = best
        self._fallback_sequence = seq
        note = "" if best[0] else " (no input keeps clear of every unsafe region: the least deep one)"
        return StepRecord(i, t_i, time.perf_counter() - t0, iters, True, None if not np.isfinite(rob) else float(rob),
                          changed, status, kind, plan, np.clip(seq[i], u_lo, u_hi), solver_status,
                          f"{msg}; applied the {kind.replace('_', ' ')}{note}")

    def _verified_record(self, i, t_i, changed, t0, iters, status, kind, Pi, seq, solver_status, budget, message):
        """The record applying the verified fallback plan ``seq`` (``rest``, ``max_robustness``), or None."""
        P = self.problem
        m = P.system.n_inputs
        try:
            x, _U, rob = self._evaluate(Pi, seq, m)
        except MtlMilpError:
            return None
        elapsed = time.perf_counter() - t0
        share = self.budget if budget is None else budget
        self._fallback_sequence = seq
        applied = np.clip(seq[i], np.asarray(P.system.input_lower, float), np.asarray(P.system.input_upper, float))
        return StepRecord(i, t_i, elapsed, iters, elapsed > share, None if not np.isfinite(rob) else float(rob),
                          changed, status, kind, x[i:], applied, solver_status, message)

    def _most_robust(self, Pi: Problem, t0: float, budget):
        """The most robust continuation of ``Pi`` up to ``rho_d`` (a verified result), or None.

        ``Pi`` with ``objective = max_robustness`` capped at ``rho_max = rho_d`` and ``rho_d = 0``: it
        maximises ``min(rho, rho_d)`` over the continuations whose robustness is ``>= 0``.  The problem's
        input cost is kept as a tie-break, scaled so that the whole of it is worth at most
        ``MAX_ROBUST_PENALTY * rho_d`` of robustness: among (nearly) equally robust plans the cheapest.
        ``None`` when no continuation satisfies the formula, when the method (and ``full``) cannot
        maximise robustness (continuous-time mode), or when the budget is spent.
        """
        P = self.problem
        if P.rho_d <= 0:
            return None
        sysm = Pi.system
        R = np.ones(sysm.n_inputs) if Pi.input_weights is None else np.broadcast_to(
            np.asarray(Pi.input_weights, float), (sysm.n_inputs,))
        reach = np.maximum(np.abs(np.asarray(sysm.input_lower, float)), np.abs(np.asarray(sysm.input_upper, float)))
        worst = float(np.sum(np.abs(R) * reach)) * P.horizon_steps
        penalty = "l1" if math.isfinite(worst) and worst > 0 else None
        scale = MAX_ROBUST_PENALTY * P.rho_d / worst if penalty else 1.0
        try:
            Pm = replace(Pi, rho_d=0.0, objective=Objective("max_robustness", penalty, P.rho_d),
                         input_weights=scale * R,
                         state_weights=None if Pi.state_weights is None else scale * np.asarray(Pi.state_weights))
            method = self.method
            try:
                check(method, Pm, self.solver, self.encoding)
            except MtlMilpError:
                method = "full"
                check(method, Pm, self.solver, self.encoding)
        except MtlMilpError:
            return None
        return self._solve_within(Pm, t0, budget, method=method)

    def _forgiving(self, i: int, Pi: Problem) -> Problem:
        """``Pi`` with every unsafe-only region absent on steps ``0 .. i`` (what is done cannot be undone)."""
        names = sorted(self._unsafe - self._safe)
        if not names:
            return Pi
        history = dict(Pi.region_history or {})
        for name in names:
            history[name] = ((i + 1, absent_region(self.problem, name)),)
        try:
            return Pi.with_region_history(history)
        except MtlMilpError:  # pragma: no cover - the names and steps come from Pi itself
            return Pi

    def _solve_within(self, Pq: Problem, t0: float, budget, method: str | None = None):
        """A verified plan of ``Pq`` within what is left of the step's budget, or None.

        The method gets ``BUDGET_SHARE`` of what is left; with less than ``MIN_FALLBACK_SHARE`` of the
        budget left it is not started (the candidates, checked in milliseconds, follow), and with
        ``strict_budget`` a plan that arrives after the budget is not used.  Step 0 without an
        ``initial_budget`` (planned before the robot starts) gives each fallback solve at least a fifth
        of the per-step budget.
        """
        spent = time.perf_counter() - t0
        if budget is None:
            share, limit = None, max(BUDGET_SHARE * (self.budget - spent), 0.2 * self.budget)
        else:
            share = budget
            left = share - spent
            if left < MIN_FALLBACK_SHARE * share:
                return None
            limit = BUDGET_SHARE * left
        try:
            res = solve(Pq, method or self.method, encoding=self.encoding, solver=self.solver, time_limit=limit)
        except Exception:  # noqa: BLE001 - a fallback of the fallback: the candidates follow
            return None
        if res.status is Status.INTERRUPTED:
            raise KeyboardInterrupt
        if share is not None and self.strict_budget and time.perf_counter() - t0 > share:
            return None
        return res if res.ok else None

    def _avoid_plan(self, i, Pi, safety, t0, budget):
        """Solve for inputs that only keep clear of the unsafe regions (from step ``i + 1`` on)."""
        if safety is None:
            return None
        m = self.problem.system.n_inputs
        res = self._solve_within(replace(Pi, formula=safety), t0, budget)
        if res is None:
            return None
        seq = np.asarray(res.u)[:, :m]
        try:
            x, _U, rob = self._evaluate(Pi, seq, m)
        except MtlMilpError:
            return None
        return (True, float(res.robustness), rob, 1, "avoid", seq, x[i:], rob)

    def _brake_sequence(self, i, Pi) -> np.ndarray | None:
        """Braking at every step from ``i`` on, simulated on the model from the measured state."""
        P = self.problem
        sysm = P.system
        A, B = np.asarray(sysm.A), np.asarray(sysm.B)
        seq = self._u.copy()
        x = self._x[i].copy()
        for k in range(i, P.horizon_steps):
            seq[k] = brake_input(sysm, x)
            x = A @ x + B @ seq[k]
        return seq

    @staticmethod
    def _harvest(previous: WarmStart | None, learnt: WarmStart | None) -> WarmStart | None:
        """What the next step's solve starts from: the method's latest warm start, keeping the last
        non-empty active set (a solve that ended without one does not forget it)."""
        if learnt is None:
            return previous
        active = learnt.active or (previous.active if previous is not None else frozenset())
        return WarmStart(active=active, commitments=learnt.commitments, decisions=learnt.decisions)

    def result(self, x_final=None) -> RecedingHorizonResult:
        """The run so far, judged against the world as it was at every step.

        ``x_final`` is the state measured after the last step's input (default: the model's prediction).
        The executed trajectory is ``x_0 .. x_{i+1}`` for the steps taken; a run that stopped early is
        judged on the samples it has (windows cut at the end).
        """
        P = self.problem
        taken = self._next
        x_meas = self._x[: taken + 1].copy()
        if x_final is not None and taken > 0:
            x_meas[taken] = np.asarray(x_final, dtype=float).reshape(-1)
        u_app = self._u[:taken].copy()
        schedule = self.region_schedule
        final = replace(P, x0=x_meas[0].copy()).with_regions(self._regions).with_region_history(schedule.history)
        sysm = P.system
        x_model = sysm.simulate(x_meas[0], u_app)
        y = final.outputs(x_meas)
        mon = final.sampled_monitor()  # the formula as given (in continuous-time mode normal_form is strengthened)
        partial = taken < P.horizon_steps
        witness = None
        try:
            judged = mon.evaluate(final.signal(y, u_app), witness=not partial, allow_partial=partial)
            rob, witness = float(judged.value), judged.critical
        except MtlMilpError:
            rob = -math.inf
        dev_pos = np.linalg.norm(final.outputs(x_model) - y, axis=1)
        A, B = np.asarray(sysm.A), np.asarray(sysm.B)
        one_step = np.array([0.0] + [float(np.linalg.norm(
            final.outputs((A @ x_meas[k] + B @ u_app[k])[None])[0] - y[k + 1])) for k in range(len(u_app))])
        try:
            rob_model = float(mon.evaluate(final.signal(final.outputs(x_model), u_app), witness=False,
                                           allow_partial=partial).value)
        except MtlMilpError:
            rob_model = -math.inf
        deviation = {
            "max_open_loop_m": float(dev_pos.max()),
            "max_one_step_m": float(one_step.max()),
            "mean_one_step_m": float(one_step.mean()),
            "robustness_model": rob_model,
        }
        if hasattr(self.plant, "saturated_s"):
            deviation["wheel_saturated_s"] = float(self.plant.saturated_s)
        path = self._executed_path(final, x_meas, u_app)
        dense = self._dense(final, path)
        status, shortfall = self._verdict(P, rob, dense, witness, partial)
        return RecedingHorizonResult(
            status=status, method=self.method, plant=self.plant_name, dt=P.dt, rho_d=P.rho_d,
            budget_s=self.budget, t=np.arange(taken + 1) * P.dt, x=x_meas, u=u_app, y=y, robustness=rob,
            steps=tuple(self.records), regions=dict(self._regions), x_model=x_model, deviation=deviation,
            name=P.name, region_changes=tuple(self._changes), region_schedule=schedule,
            robustness_continuous=dense, continuous_time=P.continuous_time, path=path, team=P.team,
            shortfall=shortfall,
        )

    @staticmethod
    def _verdict(P: Problem, rob: float, dense: float, witness, partial: bool):
        """The run's verdict and, for ``satisfied_below_margin``, its shortfall (see :class:`RunVerdict`).

        The formula holds when the sampled robustness is ``>= 0`` (in continuous-time mode also the
        dense bound); it holds with the margin when the judged value is ``>= rho_d`` (within the
        problem's robustness tolerance).
        """
        if partial:
            return RunVerdict.INCOMPLETE, None
        judged = min(rob, dense) if P.continuous_time else rob
        if judged >= P.rho_d - P.robustness_tolerance:
            return RunVerdict.SATISFIED, None
        if not judged >= 0.0:
            return RunVerdict.VIOLATED, None
        if P.continuous_time and dense < rob:  # decided between the samples: no sample to name
            return RunVerdict.SATISFIED_BELOW_MARGIN, MarginShortfall(P.rho_d - judged, None, None, "")
        step = None if witness is None else int(witness.step)
        atom = "" if witness is None else _atom_text(witness)
        return RunVerdict.SATISFIED_BELOW_MARGIN, MarginShortfall(
            P.rho_d - judged, step, None if step is None else step * P.dt, atom)

    def _executed_path(self, final: Problem, x_meas: np.ndarray, u_app: np.ndarray):
        """The plant's own recorded path between samples, else the model's (exact ZOH or chords)."""
        from ..systems.intersample import output_path

        path = self.plant.path() if hasattr(self.plant, "path") else None
        if path is None:
            path = output_path(final.continuous_system, x_meas, u_app, final.outputs(x_meas))
        return path

    @staticmethod
    def _dense(final: Problem, path) -> float:
        """Dense-time robustness bound of the executed path."""
        from ..logic import nnf
        from ..logic.dense import dense_robustness

        try:
            return float(dense_robustness(nnf(final.formula), path, final.region_schedule, final.dt,
                                          final.output_names).value)
        except MtlMilpError:
            return -math.inf


def run_receding_horizon(problem: Problem, events: Sequence = (), **options) -> RecedingHorizonResult:
    """``RecedingHorizonController(problem, events, **options).run()``.

    Parameters
    ----------
    problem : Problem
        The full-horizon problem.
    events : sequence
        Region events (see :class:`RecedingHorizonController`).
    **options
        The controller's keyword arguments.
    """
    return RecedingHorizonController(problem, events, **options).run()


def controller_for_scenario(scenario, **options) -> RecedingHorizonController:
    """A controller for a loaded scenario (:func:`mtlmilp.scenarios.loader.load_scenario`).

    The scenario's problem already holds placeholders for the regions its events introduce,
    so its regions are the regions known at ``t = 0``.

    Parameters
    ----------
    scenario : Scenario
        A loaded scenario (its problem and ``[[events]]``).
    **options
        The controller's keyword arguments (``initial_regions`` defaults to the scenario's);
        ``continuous_time=True`` asks for ``rho_d`` between samples too (as ``--continuous-time``).
    """
    options.setdefault("initial_regions", scenario.problem.regions)
    problem = scenario.problem
    if options.pop("continuous_time", False) and not problem.continuous_time:
        problem = replace(problem, continuous_time=True)
    return RecedingHorizonController(problem, scenario.events, **options)
