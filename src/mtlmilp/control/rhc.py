"""Receding-horizon control in a changing world: the paper's Algorithm 2, the controller's loop.

Its parts live beside it: the changing world (regions and events) in :mod:`mtlmilp.control.world`, the
fixed past of a step and its judgement in :mod:`mtlmilp.control.past`, what a step applies without a
plan in :mod:`mtlmilp.control.fallbacks`, and what a run records in :mod:`mtlmilp.control.records`.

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
   (:meth:`~mtlmilp.control.past.PastJudge.judge`, docs/conventions.md, "Measurement error");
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
(``fallback="avoid"``); if that fails too, the candidate that comes least deep into an obstacle
(:mod:`mtlmilp.control.fallbacks`).  A stale plan is never replayed into an obstacle the controller
knows about.  Nothing here raises once the arguments of a step are valid.

Warm starts.  When nothing changed (no region event, the plant landed where
the model predicted) and the previous plan was proven optimal, its tail is
still optimal (principle of optimality on the fixed-past problem): it is
re-checked with the monitor and kept without solving (``status="kept"``).
A plant that lands within ``replan_tolerance`` of the prediction also keeps
the plan, re-simulated from the measured state, if it still has robustness
``>= rho_d`` (it is then near-optimal, not re-proven optimal).
A robust problem keeps the previous step's certified *policy* instead
(:mod:`mtlmilp.control.policy`): while each measured state is ``A x + B u + E w`` for a ``w`` of the box
and nothing changed, it applies ``u = v + K w`` without solving (``status="kept"``,
``solver_status="policy_kept"``, the policy's ``worst_robustness``), and re-plans robustly otherwise.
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
outside the output bounds (:func:`~mtlmilp.control.world.absent_region`): an unsafe region there is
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
With an exact plant no augmentation happens.  The model is therefore linear: a problem over a hybrid
(MLD) system is refused when the controller is made (:class:`~mtlmilp.errors.ControllerError`).

The verdict (:meth:`RecedingHorizonController.result`) is the monitor's robustness of the executed
(measured) trajectory against the world as it was at every step: ``satisfied`` (``>= rho_d``),
``satisfied_below_margin`` (in ``[0, rho_d)``, with the shortfall, its sample and atom) or
``violated`` (``< 0``).
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import replace
from time import process_time  # CPU seconds of a step (tests replace `time`'s wall clock)
from typing import Callable, Mapping, Sequence

import numpy as np

from ..errors import ControllerError, MtlMilpError, SpecError
from ..geometry import Polytope, RegionSchedule
from ..logic import polarity
from ..problem import Problem
from ..result import SynthesisResult, WarmStart
from ..solvers.api import solve
from ..solvers.registry import check, method_names, select
from ..status import Status
from .brake import brake_input
from .fallbacks import Fallbacks
from .past import Past, PastJudge, evaluate, linear_model
from .plants import make_plant, saturation_warning
from .policy import KeptPolicy, recover_disturbance
from .records import MarginShortfall, RecedingHorizonResult, RunVerdict, StepRecord, StepStatus, _atom_text
from .world import Event, World, absent_region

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
        The full-horizon problem (``x0``, formula, regions at ``t = 0``, ``rho_d``, ``N``) over a linear
        system (:class:`~mtlmilp.systems.LinearSystem`; an MLD system is a :class:`ControllerError`).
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
        #: The problem's system: the model the controller simulates, augments and brakes on.
        self.model = linear_model(problem.system)
        self.budget = float(problem.dt if budget is None else budget)
        if not self.budget > 0:
            raise SpecError(f"`budget` must be positive seconds, got {budget}")
        self.budget *= budget_scale()
        self.world = World(problem, events, initial_regions)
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
        safe, unsafe = polarity(problem.formula)
        self.fallbacks = Fallbacks(problem, self.method, solver, encoding, safe, unsafe)
        self._safe, self._unsafe = safe, unsafe
        self.reset()

    @property
    def events(self) -> tuple[Event, ...]:
        """The scripted events, checked and in step order (a team's shared region as every agent's copy)."""
        return self.world.events

    @property
    def initial_regions(self) -> dict[str, Polytope]:
        """The regions known at ``t = 0``."""
        return self.world.initial_regions

    @property
    def _regions(self) -> dict[str, Polytope]:
        return self.world.regions  # the world as known now

    # --- validation -------------------------------------------------------------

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
        self.world.reset()
        self._prev_u: np.ndarray | None = None
        self._prev_optimal = False
        self._warm_start: WarmStart | None = None  # what the next solve starts from (_harvest)
        self._fallback_sequence: np.ndarray | None = None
        self._past: Past | None = None
        self._policy: KeptPolicy | None = None  # a robust re-plan's certified policy, while it is followed
        self._judge = PastJudge(self.problem, self._safe, self._unsafe)  # its moved regions last one run
        self.records: list[StepRecord] = []

    @property
    def region_schedule(self) -> RegionSchedule:
        """The world as it was at every step so far, and as it is now from the last change on."""
        return self.world.schedule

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
        live = self.world.measured(regions)
        A, B = self.model.A, self.model.B
        for j in range(self._next, i):  # skipped steps: the last input held, the model followed
            self._u[j] = self._u[j - 1] if j > 0 else 0.0
            self._x[j + 1] = A @ self._x[j] + B @ self._u[j]
        self._x[i] = x
        if i > 0:
            self._w[i - 1] = x - (A @ self._x[i - 1] + B @ self._u[i - 1])
            if np.abs(self._w[i - 1]).max() > MATCH_TOLERANCE:
                self._mismatch = True
        changed = self.world.advance(i, live)
        cpu0 = process_time()
        rec, full_u, optimal = self._decide(i, i * P.dt, changed)
        rec = replace(rec, cpu_s=process_time() - cpu0)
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
        sysm = self.model
        u = _finite_vector(u, sysm.n_inputs, "the input")
        i = self._next - 1
        self._u[i] = np.clip(u, np.asarray(sysm.input_lower, float), np.asarray(sysm.input_upper, float))
        self._x[i + 1] = sysm.A @ self._x[i] + sysm.B @ self._u[i]
        if self._prev_u is not None:
            self._prev_u = self._prev_u.copy()
            self._prev_u[i] = self._u[i]
        self._prev_optimal = False  # the plan it belonged to is not being followed
        self._policy = None

    def brake_input(self, x) -> np.ndarray:
        """The input that leaves the model at rest from state ``x`` as far as the input bounds allow
        (:func:`mtlmilp.control.brake.brake_input`: ``-v/dt`` for the double integrator)."""
        return brake_input(self.model, x)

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

    def _problem_at(self, i: int) -> Problem:
        """Step ``i``'s problem: the world as known (past as it was), the measured past fixed."""
        x_meas, u_app, w_past = self._x, self._u, self._w
        P = self.world.problem_from(x_meas[0])
        if not self._mismatch:
            return P.with_fixed_inputs(u_app[:i])
        sysm = self.model
        n, m = sysm.n_states, sysm.n_inputs
        # one disturbance input per state, held at 0 ahead (the continuous model does not discretise to it)
        aug = replace(sysm, B=np.hstack([sysm.B, np.eye(n)]),
                      input_lower=np.concatenate([sysm.input_lower, np.zeros(n)]),
                      input_upper=np.concatenate([sysm.input_upper, np.zeros(n)]), Ac=None, Bc=None)
        R = np.ones(m) if P.input_weights is None else P.input_weights
        # the disturbance inputs are jumps at the samples; between them the model's own path runs
        # (a team's layout does not tile the augmented inputs: the step's problem is solved without it)
        P = replace(P, system=aug, input_weights=np.concatenate([R, np.zeros(n)]), path_system=sysm, team=None)
        return P.with_fixed_inputs(np.hstack([u_app[:i], w_past[:i]]))

    def _decide(self, i: int, t_i: float, changed: tuple[str, ...]) -> tuple[StepRecord, np.ndarray | None, bool]:
        """Step ``i``'s decision: the plan, or what replaces it, recorded against the world as it is.

        The measured past is judged at what it allows (:meth:`~mtlmilp.control.past.PastJudge.judge`): the
        methods plan on that problem, and the record's robustness is the monitor's on the true past and the plan.
        """
        t0 = time.perf_counter()
        self._past = None
        try:
            Pi = self._problem_at(i)
            self._past = self._judge.judge(i, Pi, self._u)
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
                rob = float(evaluate(Pi, full_u, self.problem.system.n_inputs, past.monitor)[2])
            except MtlMilpError:
                pass
        return replace(rec, robustness=rob, past_robustness=past.cap,
                       message=f"{rec.message}; {past.describe(self.problem)}".lstrip("; ")), full_u, optimal

    def _plan(self, i: int, t_i: float, changed: tuple[str, ...], Pi: Problem,
              t0: float) -> tuple[StepRecord, np.ndarray | None, bool]:
        """Algorithm 2's lines 3-4 on the fixed-past problem ``Pi``: keep, plan, or fall back."""
        P = self.problem
        m = P.system.n_inputs
        rho_d = P.rho_d
        prev_u, prev_optimal = self._prev_u, self._prev_optimal
        u_app, w_past = self._u, self._w
        candidate = None
        cand_rob = -math.inf
        if prev_u is not None:
            cand_u = prev_u.copy()
            cand_u[:i] = u_app[:i]
            try:
                cx, cU, cand_rob = evaluate(Pi, cand_u, m)
                candidate = (cx, cU, cand_u)
            except MtlMilpError:
                candidate = None
        landed = i == 0 or np.abs(w_past[i - 1]).max() <= max(MATCH_TOLERANCE, self.replan_tolerance)
        # a robust problem never replays the previous plan open loop (one trajectory of a policy: that drops
        # the feedback its certificate relies on); it keeps the certified policy itself, or re-plans
        if Pi.robust:
            kept = self._keep_policy(i, t_i, changed, Pi, t0)
            if kept is not None:
                return kept
            self._policy = None  # re-planned below, or a fallback that leaves the policy
        if (self.reuse and not Pi.robust and candidate is not None and not changed and landed and prev_optimal
                and cand_rob >= rho_d - P.robustness_tolerance):
            rec = StepRecord(i, t_i, time.perf_counter() - t0, 0, False, cand_rob, changed, StepStatus.KEPT, None,
                             candidate[0][i:], cand_u[i].copy(), "reused",
                             "previous optimal plan still satisfies the formula; kept without solving")
            return rec, cand_u, True

        kwargs = dict(self.method_options)
        # every method takes a WarmStart and uses what it can: critical the active pairs, bnb the
        # incumbent (the previous plan, when it still satisfies the formula) and the commitments
        warm = self._warm_start or WarmStart()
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
        self._warm_start = self._harvest(self._warm_start, res.warm_start)
        iters = len(res.iterations) if self.method == "critical" else int(res.counts.nodes or 0)
        late = budget is not None and elapsed > budget and self.strict_budget
        if res.ok and not late:
            assert res.robustness is not None  # a verified result carries its robustness
            u_full = np.asarray(res.u)[:, :m]
            over = budget is not None and elapsed > budget
            # robust: u_i = v_i, the policy's first input (it has no future disturbance to feed back yet)
            worst = res.robust.worst_robustness if Pi.robust and res.robust is not None else None
            if worst is not None and res.policy is not None and self._past is None and P.disturbance is not None:
                self._policy = KeptPolicy.of(res.policy, i, m, P.disturbance.n_components, worst)
            rec = StepRecord(i, t_i, elapsed, iters, over, float(res.robustness), changed, StepStatus.PLANNED, None,
                             np.asarray(res.x)[i:], u_full[i].copy(), res.status.value, res.message,
                             worst_robustness=worst)
            return rec, u_full, res.status is Status.OPTIMAL
        status = StepStatus.INFEASIBLE if res.status is Status.INFEASIBLE else StepStatus.FALLBACK
        msg = res.message or res.status.value
        if status is StepStatus.INFEASIBLE:  # say from where: the solver's diagnosis reads the whole fixed past
            y_i = Pi.outputs(self._x[i:i + 1])[0]
            what = (f"no {Pi.policy} policy meets rho_d = {rho_d:g} for every disturbance ahead" if Pi.robust
                    else f"no continuation meets rho_d = {rho_d:g}")
            msg = f"from the output measured at t = {t_i:g} s, ({', '.join(f'{v:.4g}' for v in y_i)}), {what}: {msg}"
        elif Pi.robust:
            msg = f"no certified robust re-plan ({res.status.value}): {msg}"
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

    def _keep_policy(self, i: int, t_i: float, changed: tuple[str, ...], Pi: Problem,
                     t0: float) -> tuple[StepRecord, np.ndarray, bool] | None:
        """Step ``i`` of a robust run without solving: the previous step's certified policy, if it still holds.

        It holds when step ``i - 1`` applied it, nothing in the world changed, the past is judged as it is,
        and the measured ``x_i`` is the model's ``A x_{i-1} + B u_{i-1} + E w_{i-1}`` for a ``w_{i-1}`` of the
        box (:func:`~mtlmilp.control.policy.recover_disturbance`): the realised prefix is then one of the
        sequences the certificate covers, so the record carries the policy's ``worst_robustness``.  The
        record's plan and robustness are the policy's continuation at the box's midpoint.
        """
        kp, P = self._policy, self.problem
        dist = P.disturbance
        if (not self.reuse or kp is None or dist is None or changed or self._past is not None
                or i == 0 or i - 1 < kp.start or not np.allclose(self._u[i - 1], kp.input_at(i - 1), atol=1e-9)):
            return None
        w = recover_disturbance(dist, self._w[i - 1])
        if w is None:
            return None
        kp.realised[i - 1] = w
        sysm = self.model
        m = sysm.n_inputs
        N = P.horizon_steps
        lo, hi = np.asarray(sysm.input_lower, float), np.asarray(sysm.input_upper, float)
        ahead = np.clip(kp.midpoint_inputs(i, dist.midpoint), lo, hi)
        Ec = dist.matrix @ dist.midpoint
        x = np.array(self._x)
        for k in range(i, N):
            x[k + 1] = sysm.A @ x[k] + sysm.B @ ahead[k - i] + Ec
        U = np.zeros((N, Pi.system.n_inputs))
        if Pi.fixed_inputs is not None:
            U[: Pi.fixed_inputs.shape[0]] = Pi.fixed_inputs
        U[i:, :m] = ahead
        if U.shape[1] > m:  # the augmented model's disturbance inputs carry E c ahead
            U[i:, m:] = Ec
        try:
            rob = float(Pi.monitor().evaluate(Pi.signal(Pi.outputs(x), U), witness=False).value)
        except MtlMilpError:
            return None
        full_u = np.vstack([self._u[:i], ahead])
        rec = StepRecord(i, t_i, time.perf_counter() - t0, 0, False, rob, changed, StepStatus.KEPT, None,
                         x[i:], ahead[0].copy(), "policy_kept",
                         f"the certified policy of step {kp.start} kept: x_{i} = A x + B u + E w with "
                         f"w = ({', '.join(f'{v:.4g}' for v in w)}) in the box; u = v + K w, no solve",
                         worst_robustness=kp.worst_robustness)
        return rec, full_u, False

    # --- when there is no plan ----------------------------------------------------
    def _fallback_record(self, i: int, t_i: float, changed: tuple[str, ...], t0: float, prev_u: np.ndarray | None,
                         iterate: np.ndarray | None, status: StepStatus, msg: str, solver_status: str, *,
                         iters: int = 0, Pi: Problem | None = None, budget: float | None = None) -> StepRecord:
        """The record of a step that applies a fallback (:mod:`mtlmilp.control.fallbacks`) instead of a plan.

        Without a step problem ``Pi`` (it could not be built) the brake; otherwise what
        :meth:`Fallbacks.choose <mtlmilp.control.fallbacks.Fallbacks.choose>` picks, its solves within
        what is left of the step's budget (:meth:`_solve_within`).  A verified fallback plan is over
        budget only when it came late; any other fallback is over budget by definition.
        """
        if Pi is None:
            chosen = self.fallbacks.brake(self._x[i], prev_u, msg)
        else:
            if Pi.robust:  # the fallbacks are nominal plans and candidates (the record says it is a fallback)
                Pi = replace(Pi, robust=False)
                msg = f"{msg}; robust re-plan failed, nominal fallback"
            past_cap = None if self._past is None else self._past.cap

            def solve_within(Pq: Problem, method: str | None) -> SynthesisResult | None:
                return self._solve_within(Pq, t0, budget, method)

            chosen = self.fallbacks.choose(i, Pi, self._x[i], self._u, prev_u, iterate, status, msg, past_cap,
                                           solve_within)
        self._fallback_sequence = chosen.sequence
        elapsed = time.perf_counter() - t0
        over = elapsed > (self.budget if budget is None else budget) if chosen.verified else True
        return StepRecord(i, t_i, elapsed, iters, over, chosen.robustness, changed, status, chosen.kind,
                          chosen.plan, chosen.applied, solver_status, chosen.message)

    def _solve_within(self, Pq: Problem, t0: float, budget: float | None,
                      method: str | None = None) -> SynthesisResult | None:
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
        schedule = self.world.schedule
        final = self.world.problem_from(x_meas[0])
        sysm = self.model
        x_model = sysm.simulate(x_meas[0], u_app)
        y = final.outputs(x_meas)
        mon = final.monitor()  # the formula as given
        partial = taken < P.horizon_steps
        witness = None
        try:
            judged = mon.evaluate(final.signal(y, u_app), witness=not partial, allow_partial=partial)
            rob, witness = float(judged.value), judged.critical
        except MtlMilpError:
            rob = -math.inf
        dev_pos = np.linalg.norm(final.outputs(x_model) - y, axis=1)
        A, B = sysm.A, sysm.B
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
            steps=tuple(self.records), regions=dict(self.world.regions), x_model=x_model, deviation=deviation,
            name=P.name, region_changes=tuple(self.world.changes), region_schedule=schedule,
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
