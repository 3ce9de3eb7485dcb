"""Receding-horizon control in a changing world: the paper's Algorithm 2.

At step ``i = 0 .. N-1`` (time ``t_i = i dt``) the controller

1. measures the plant's state ``x_i``; the inputs ``u_0 .. u_{i-1}`` already
   applied are history (:meth:`Problem.with_fixed_inputs`), so the past
   trajectory is fixed and the formula is judged on *past and plan together*
   over the full horizon ``0 .. N`` (steps stay absolute, which is why active
   constraints carry over between steps without any shift);
2. updates the regions ``(A, b)`` from every event with ``time <= t_i``
   (:meth:`Problem.with_regions`);
3. plans ``u_i .. u_{N-1}`` with the chosen method under a compute budget
   (default ``dt``) such that :math:`\\rho_\\phi(x_{0..i}, \\hat x_{i+1..N}) \\ge \\rho_d`
   at minimum cost;
4. applies the first planned input ``u_i`` to the plant.

Real time.  The controller always has an input.  If no verified plan arrives
within the budget (a time-out, an error, or a plan that came too late with
``strict_budget=True``), it applies, in this order of preference, the method's
own last iterate (unverified: the paper's example drives on such iterates for
three steps), the previous plan shifted by one step, or a braking input; the
step is recorded with ``over_budget`` and ``fallback``.  A step that *proves*
the remainder infeasible is recorded with ``status="infeasible"`` and the
same fallback.  Nothing here raises once the run has started.

Warm starts.  When nothing changed (no region event, the plant landed where
the model predicted) and the previous plan was proven optimal, its tail is
still optimal (principle of optimality on the fixed-past problem): it is
re-checked with the monitor and kept without solving (``status="kept"``).
A plant that lands within ``replan_tolerance`` of the prediction also keeps
the plan, re-simulated from the measured state, if it still has robustness
``>= rho_d`` (it is then near-optimal, not re-proven optimal).
Otherwise the method gets what its signature accepts: ``critical`` the
active set of the previous step (``initial_active=``), ``bnb`` the previous
plan as incumbent when it still satisfies the formula under the new regions
(``incumbent=``) and its commitments (``initial_commitments=``).

Regions that are not there.  A region that has not appeared yet, or has
vanished (an event with ``polytope=None``), is replaced by a tiny box far
outside the output bounds (:func:`absent_region`): an unsafe region there is
never near, so it constrains nothing; a safe region there cannot be reached,
so a formula that needs it becomes infeasible (what a vanished goal means).
By default a region whose *first* event (at ``t > 0``) gives a polytope is
taken to appear then and is absent before it; pass ``initial_regions=`` to
say otherwise.

Model mismatch.  With a plant other than the model (the unicycle), the
measured state differs slightly from the model's prediction.  The controller
re-plans from the *measured* state: it augments the model with a disturbance
input ``w`` (``x_{k+1} = A x_k + B u_k + w_k``, bounds ``w = 0``), and fixes
the past ``w_k = x^{meas}_{k+1} - A x^{meas}_k - B u_k`` with the applied
inputs, so the fixed past is exactly the measured past and the future is the
model's.  With an exact plant no augmentation happens.

The executed trajectory's robustness is computed by the monitor with the
regions known at the end of the run (an obstacle that appeared is held
against the whole path, which is stricter than at the time).
"""

from __future__ import annotations

import inspect
import math
import time
from dataclasses import dataclass, field, replace
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from ..errors import MtlMilpError, SpecError
from ..geometry import Polytope
from ..problem import ROBUSTNESS_TOLERANCE, Problem
from ..solvers.api import solve
from ..solvers.registry import check, method_names, select
from ..status import Status
from .plants import make_plant

__all__ = [
    "RecedingHorizonController", "RecedingHorizonResult", "StepRecord", "absent_region",
    "available_methods", "controller_for_scenario", "default_method", "run_receding_horizon",
]

#: Measured-vs-predicted state difference below which the plant counts as "where the model said".
MATCH_TOLERANCE = 1e-9

#: Share of the remaining budget given to the method as its time limit (the rest covers model build and checks).
BUDGET_SHARE = 0.85

STEP_STATUSES = ("planned", "kept", "fallback", "infeasible", "error")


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
class StepRecord:
    """One step of Algorithm 2.

    Attributes
    ----------
    step : int
        ``i``: the input ``u_i`` applied at ``t = i dt``.
    time : float
        Seconds.
    solve_s : float
        Wall-clock seconds spent deciding (the solve, or the check of a kept plan).
    iterations : int
        Iterations of ``critical``, nodes of ``bnb``, B&B nodes of ``full``.
    over_budget : bool
        No verified plan within the budget.
    robustness : float or None
        Of the combined past-and-plan trajectory (monitor, regions of this step), for the plan adopted.
    regions_changed : tuple of str
        Regions whose events fired at this step.
    status : str
        ``planned`` (a verified plan in budget), ``kept`` (the previous plan re-checked, no solve),
        ``fallback`` (no plan in budget), ``infeasible`` (the remainder was proven infeasible), ``error``.
    fallback : str or None
        What was applied instead of a fresh plan: ``iterate``, ``previous_plan``, ``brake``.
    plan : numpy.ndarray
        Planned (model) states ``x_i .. x_N`` from this step's measured state.
    applied : numpy.ndarray
        The input applied.
    solver_status : str
        The method's own status.
    message : str
    """

    step: int
    time: float
    solve_s: float
    iterations: int
    over_budget: bool
    robustness: float | None
    regions_changed: tuple[str, ...]
    status: str
    fallback: str | None
    plan: np.ndarray
    applied: np.ndarray
    solver_status: str = ""
    message: str = ""

    def to_dict(self) -> dict[str, Any]:
        return {
            "step": self.step, "time": self.time, "solve_s": self.solve_s, "iterations": self.iterations,
            "over_budget": self.over_budget, "robustness": _num(self.robustness),
            "regions_changed": list(self.regions_changed), "status": self.status, "fallback": self.fallback,
            "solver_status": self.solver_status, "message": self.message,
            "applied": np.asarray(self.applied).tolist(), "plan": np.asarray(self.plan).tolist(),
        }


@dataclass(frozen=True)
class RecedingHorizonResult:
    """A whole receding-horizon run.

    ``status``: ``satisfied`` (executed robustness >= rho_d), ``violated``
    (below; see the steps for why), both by the monitor on the executed
    trajectory with the final regions.  ``robustness_plant`` is the same
    check on the plant's own sampled outputs (equal to ``robustness`` for
    the exact plant); ``deviation`` summarises model-vs-plant differences.
    """

    status: str
    method: str
    plant: str
    dt: float
    rho_d: float
    budget_s: float
    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    y: np.ndarray
    robustness: float
    steps: tuple[StepRecord, ...]
    regions: Mapping[str, Polytope]
    x_model: np.ndarray
    deviation: Mapping[str, float] = field(default_factory=dict)
    name: str = ""

    @property
    def ok(self) -> bool:
        return self.status == "satisfied"

    @property
    def total_solve_s(self) -> float:
        return float(sum(s.solve_s for s in self.steps))

    def latency(self) -> dict[str, float]:
        """Per-step decision time: median, p95, max (seconds)."""
        a = np.array([s.solve_s for s in self.steps]) if self.steps else np.zeros(1)
        return {"median_s": float(np.median(a)), "p95_s": float(np.percentile(a, 95)), "max_s": float(a.max()),
                "total_s": float(a.sum())}

    def to_dict(self) -> dict[str, Any]:
        counts: dict[str, int] = {}
        for s in self.steps:
            counts[s.status] = counts.get(s.status, 0) + 1
        return {
            "name": self.name, "status": self.status, "method": self.method, "plant": self.plant,
            "dt": self.dt, "rho_d": self.rho_d, "budget_s": self.budget_s,
            "robustness": _num(self.robustness),
            "trajectory": {"t": self.t.tolist(), "x": self.x.tolist(), "u": self.u.tolist(), "y": self.y.tolist()},
            "x_model": self.x_model.tolist(),
            "deviation": {k: _num(v) for k, v in self.deviation.items()},
            "latency": self.latency(), "step_status_counts": counts,
            "steps": [s.to_dict() for s in self.steps],
        }


def _num(v):
    return None if v is None or not np.isfinite(v) else float(v)


@dataclass(frozen=True)
class _Event:
    time: float
    region: str
    polytope: Polytope | None


class RecedingHorizonController:
    """The paper's Algorithm 2 (see the module docstring for the exact loop).

    Parameters
    ----------
    problem : Problem
        The full-horizon problem (``x0``, formula, regions at ``t = 0``, ``rho_d``, ``N``).
    events : sequence
        Objects with ``time`` (s), ``region`` and ``polytope`` (``None``: the region vanishes),
        e.g. the scenario loader's ``RegionEvent``; ``(time, region, polytope)`` tuples also work.
    method : str, optional
        ``critical``, ``bnb`` or ``full`` (default or ``"auto"``: :func:`default_method`); a method that
        cannot solve the problem with ``solver``/``encoding`` is refused here with the reason
        (:mod:`mtlmilp.solvers.registry`).
    budget : float, optional
        Seconds of compute per step (default ``dt``); the method gets ``0.85`` of what is left as its
        ``time_limit``.
    initial_budget : float, optional
        Budget of step 0.  Default ``None``: unlimited, because Algorithm 2 line 1 computes the first
        plan before the robot starts.
    plant : str or plant object, optional
        ``"model"`` (default: the planning model itself, whatever linear system it is) or ``"unicycle"``
        (the m3pi), or an object with ``reset``/``step``/``measure`` (and a ``name``).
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
        Called as ``progress(step_record, n_steps)`` after every step.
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
        self._fn = info.function()
        self._accepts = set(inspect.signature(self._fn).parameters)
        self.problem = problem
        self.budget = float(problem.dt if budget is None else budget)
        if not self.budget > 0:
            raise SpecError(f"`budget` must be positive seconds, got {budget}")
        self.events = sorted((self._event(e) for e in events), key=lambda e: e.time)
        for e in self.events:
            if e.region not in problem.regions and e.polytope is None:
                raise SpecError(f"event at {e.time:g} s removes region '{e.region}', which the problem does not have")
        self.plant = make_plant(plant, problem.system) if isinstance(plant, str) else plant
        self.plant_name = getattr(self.plant, "name", type(self.plant).__name__)
        self.strict_budget = strict_budget
        self.reuse = reuse
        self.solver = solver
        self.encoding = encoding
        self.method_options = dict(method_options or {})
        self.progress = progress
        self.replan_tolerance = float(replan_tolerance)
        self.initial_budget = None if initial_budget is None else float(initial_budget)
        if initial_regions is None:
            regions = dict(problem.regions)
            first: dict[str, _Event] = {}
            for e in self.events:
                first.setdefault(e.region, e)
            for name, e in first.items():
                if e.time > 0 and e.polytope is not None:
                    regions[name] = absent_region(problem, name)
        else:
            regions = {**problem.regions, **dict(initial_regions)}
        self.initial_regions = regions

    @staticmethod
    def _event(e) -> _Event:
        if isinstance(e, tuple):
            t, region, poly = e
        else:
            t, region, poly = e.time, e.region, getattr(e, "polytope", None)
        return _Event(float(t), str(region), poly)

    # --- the loop -------------------------------------------------------------
    def run(self) -> RecedingHorizonResult:
        """Run Algorithm 2 over the whole horizon; never raises once started."""
        P = self.problem
        N, dt, sysm = P.horizon_steps, P.dt, P.system
        n, m = sysm.n_states, sysm.n_inputs
        A, B = np.asarray(sysm.A), np.asarray(sysm.B)
        u_lo = np.asarray(sysm.input_lower, float)
        u_hi = np.asarray(sysm.input_upper, float)
        regions = dict(self.initial_regions)
        x_meas = np.zeros((N + 1, n))
        x_meas[0] = self.plant.reset(P.x0)
        u_app = np.zeros((N, m))
        w_past = np.zeros((N, n))
        mismatch = False
        prev_u: np.ndarray | None = None  # previous full input sequence u_0..u_{N-1} (past + plan)
        prev_optimal = False
        hints: dict[str, Any] = {}
        records: list[StepRecord] = []
        ev_i = 0
        for i in range(N):
            t_i = i * dt
            changed: list[str] = []
            while ev_i < len(self.events) and self.events[ev_i].time <= t_i + 1e-9:
                e = self.events[ev_i]
                regions[e.region] = e.polytope.renamed(e.region) if e.polytope is not None else absent_region(P, e.region)
                changed.append(e.region)
                ev_i += 1
            if i > 0:
                pred = A @ x_meas[i - 1] + B @ u_app[i - 1]
                w_past[i - 1] = x_meas[i] - pred
                if np.abs(w_past[i - 1]).max() > MATCH_TOLERANCE:
                    mismatch = True
            stepped = self._step(i, t_i, regions, tuple(changed), x_meas, u_app, w_past, mismatch,
                                 prev_u, prev_optimal, hints, u_lo, u_hi)
            rec, full_u, optimal = stepped
            records.append(rec)
            prev_u, prev_optimal = full_u, optimal
            u_app[i] = rec.applied
            try:
                x_meas[i + 1] = self.plant.step(rec.applied)
            except MtlMilpError as exc:  # pragma: no cover - plant failure: hold the state
                x_meas[i + 1] = x_meas[i]
                records[-1] = replace(rec, status="error", message=f"{rec.message}; plant: {exc}")
            if self.progress is not None:
                self.progress(records[-1], N)
        return self._finish(regions, x_meas, u_app, records)

    def _problem_at(self, i, regions, x_meas, u_app, w_past, mismatch) -> Problem:
        P = self.problem.with_regions(regions)
        if not mismatch:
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
        P = replace(P, system=aug, input_weights=np.concatenate([R, np.zeros(n)]))
        return P.with_fixed_inputs(np.hstack([u_app[:i], w_past[:i]]))

    def _evaluate(self, Pi: Problem, u_full: np.ndarray, n_model_inputs: int):
        """Simulate the fixed-past problem with the model inputs ``u_full`` (N, m); robustness and states."""
        sysm = Pi.system
        m_aug = sysm.n_inputs
        U = np.zeros((Pi.horizon_steps, m_aug))
        U[:, :n_model_inputs] = u_full
        if Pi.fixed_inputs is not None:
            U[: Pi.fixed_inputs.shape[0]] = Pi.fixed_inputs
        x = sysm.simulate(Pi.x0, U)
        rob = Pi.monitor().evaluate(Pi.outputs(x), witness=False).value
        return x, U, rob

    def _step(self, i, t_i, regions, changed, x_meas, u_app, w_past, mismatch, prev_u, prev_optimal,
              hints, u_lo, u_hi):
        P = self.problem
        m = P.system.n_inputs
        rho_d = P.rho_d
        t0 = time.perf_counter()
        try:
            Pi = self._problem_at(i, regions, x_meas, u_app, w_past, mismatch)
        except MtlMilpError as exc:
            return self._fallback_record(i, t_i, changed, t0, x_meas, u_app, prev_u, None, "error", str(exc),
                                         u_lo, u_hi, ""), prev_u, False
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
                and cand_rob >= rho_d - ROBUSTNESS_TOLERANCE):
            rec = StepRecord(i, t_i, time.perf_counter() - t0, 0, False, cand_rob, changed, "kept", None,
                             candidate[0][i:], cand_u[i].copy(), "reused",
                             "previous optimal plan still satisfies the formula; kept without solving")
            return rec, cand_u, True

        kwargs = dict(self.method_options)
        state: dict[str, Any] = {}
        if "state_out" in self._accepts:
            kwargs["state_out"] = state
        if "initial_active" in self._accepts and hints.get("active"):
            kwargs["initial_active"] = hints["active"]
        if "initial_commitments" in self._accepts and hints.get("commitments") is not None:
            kwargs["initial_commitments"] = hints["commitments"]
        if ("incumbent" in self._accepts and candidate is not None
                and cand_rob >= rho_d - ROBUSTNESS_TOLERANCE):
            kwargs["incumbent"] = (candidate[0], candidate[1])
        budget = self.budget if i > 0 else self.initial_budget
        limit = None
        if budget is not None:
            limit = max(BUDGET_SHARE * (budget - (time.perf_counter() - t0)), 1e-3)
        try:
            res = solve(Pi, self.method, encoding=self.encoding, solver=self.solver, time_limit=limit, **kwargs)
        except Exception as exc:  # noqa: BLE001 - the controller must always have an input
            return self._fallback_record(i, t_i, changed, t0, x_meas, u_app, prev_u, None, "error",
                                         f"{type(exc).__name__}: {exc}", u_lo, u_hi, "error"), prev_u, False
        elapsed = time.perf_counter() - t0
        self._harvest(state, hints)
        iters = int(res.counts.nodes or 0) if self.method == "bnb" else (
            len(res.iterations) if self.method == "critical" else int(res.counts.nodes or 0))
        late = budget is not None and elapsed > budget and self.strict_budget
        if res.ok and not late:
            u_full = np.asarray(res.u)[:, :m]
            over = budget is not None and elapsed > budget
            rec = StepRecord(i, t_i, elapsed, iters, over, float(res.robustness), changed, "planned", None,
                             np.asarray(res.x)[i:], u_full[i].copy(), res.status.value, res.message)
            return rec, u_full, res.status is Status.OPTIMAL
        status = "infeasible" if res.status is Status.INFEASIBLE else "fallback"
        msg = res.message or res.status.value
        if late and res.ok:
            msg = f"a verified plan arrived after {elapsed:.3g} s > budget {budget:g} s"
        iterate = None
        if res.u is not None and np.all(np.isfinite(res.u)) and not res.ok:
            iterate = np.asarray(res.u)[:, :m]
        elif state.get("iterate") is not None:  # critical: its last MILP trajectory, unverified
            iterate = np.asarray(state["iterate"][1])[:, :m]
        rec = self._fallback_record(i, t_i, changed, t0, x_meas, u_app, prev_u, iterate, status, msg, u_lo,
                                    u_hi, res.status.value, iters=iters, Pi=Pi, elapsed=elapsed)
        # the sequence applied is the "previous plan" of the next step; a late verified plan,
        # when it was not applied, still is the best guess for the future
        if late and res.ok:
            nxt = np.asarray(res.u)[:, :m].copy()
        else:
            nxt = iterate if rec.fallback == "iterate" else prev_u
        if nxt is not None:
            nxt = nxt.copy()
            nxt[i] = rec.applied
        return rec, nxt, False

    def _fallback_record(self, i, t_i, changed, t0, x_meas, u_app, prev_u, iterate, status, msg, u_lo, u_hi,
                         solver_status, *, iters=0, Pi=None, elapsed=None):
        """Apply the best input sequence at hand: of the method's iterate and the previous plan shifted,
        the one whose past-and-plan robustness is higher (the iterate on a tie); brake without either."""
        options = [(k, q) for k, q in (("iterate", iterate), ("previous_plan", prev_u)) if q is not None]
        best = None  # (robustness, kind, sequence, planned states)
        for kind, seq in options:
            rob, plan = -math.inf, x_meas[i:i + 1].copy()
            if Pi is not None:
                try:
                    x, _, rob = self._evaluate(Pi, np.vstack([u_app[:i], seq[i:]]), u_app.shape[1])
                    plan = x[i:]
                except MtlMilpError:
                    pass
            if best is None or rob > best[0]:
                best = (rob, kind, seq, plan)
        if best is not None:
            rob, kind, seq, plan = best
            u = seq[i]
            rob = None if not np.isfinite(rob) else float(rob)
        else:
            # brake: cancel the model's velocity as far as the input bounds allow
            u, kind, rob, plan = self._brake(x_meas[i], u_lo, u_hi), "brake", None, x_meas[i:i + 1].copy()
        u = np.clip(np.asarray(u, float), u_lo, u_hi)
        solve_s = (time.perf_counter() - t0) if elapsed is None else elapsed
        return StepRecord(i, t_i, solve_s, iters, True, rob, changed, status, kind, plan, u, solver_status,
                          f"{msg}; applied the {kind.replace('_', ' ')}")

    def _brake(self, x, u_lo, u_hi):
        sysm = self.problem.system
        m = sysm.n_inputs
        try:
            B = np.asarray(sysm.B)
            u, *_ = np.linalg.lstsq(B, -(np.asarray(sysm.A) @ x - x), rcond=None)
            u = u[:m]
        except Exception:  # noqa: BLE001
            u = np.zeros(m)
        u = np.where(np.isfinite(u_lo) | np.isfinite(u_hi), u, 0.0)
        return np.clip(u, u_lo, u_hi)

    def _harvest(self, state: Mapping[str, Any], hints: dict[str, Any]) -> None:
        """Carry what the method learnt to the next step (keys as the methods publish them)."""
        for key in ("active", "active_set", "initial_active"):
            if state.get(key):
                hints["active"] = set(state[key])
                break
        if state.get("commitments") is not None:  # bnb: the whole state_out is its initial_commitments
            hints["commitments"] = dict(state)

    def _finish(self, regions, x_meas, u_app, records) -> RecedingHorizonResult:
        P = self.problem
        final = P.with_regions(regions)
        sysm = P.system
        t = P.times
        x_model = sysm.simulate(P.x0, u_app)
        y = final.outputs(x_meas)
        mon = final.monitor()
        try:
            rob = float(mon.evaluate(y, witness=False).value)
        except MtlMilpError:
            rob = -math.inf
        dev_pos = np.linalg.norm(final.outputs(x_model) - y, axis=1)
        one_step = np.array([0.0] + [float(np.linalg.norm(
            final.outputs((np.asarray(sysm.A) @ x_meas[k] + np.asarray(sysm.B) @ u_app[k])[None])[0] - y[k + 1]))
            for k in range(len(u_app))])
        deviation = {
            "max_open_loop_m": float(dev_pos.max()),
            "max_one_step_m": float(one_step.max()),
            "mean_one_step_m": float(one_step.mean()),
            "robustness_model": float(mon.evaluate(final.outputs(x_model), witness=False).value),
        }
        if hasattr(self.plant, "saturated_s"):
            deviation["wheel_saturated_s"] = float(self.plant.saturated_s)
        status = "satisfied" if rob >= P.rho_d - ROBUSTNESS_TOLERANCE else "violated"
        return RecedingHorizonResult(
            status=status, method=self.method, plant=self.plant_name, dt=P.dt, rho_d=P.rho_d,
            budget_s=self.budget, t=t, x=x_meas, u=u_app, y=y, robustness=rob, steps=tuple(records),
            regions=dict(regions), x_model=x_model, deviation=deviation, name=P.name,
        )


def run_receding_horizon(problem: Problem, events: Sequence = (), **options) -> RecedingHorizonResult:
    """``RecedingHorizonController(problem, events, **options).run()``."""
    return RecedingHorizonController(problem, events, **options).run()


def controller_for_scenario(scenario, **options) -> RecedingHorizonController:
    """A controller for a loaded scenario (:func:`mtlmilp.scenarios.loader.load_scenario`).

    The scenario's problem already holds placeholders for the regions its events introduce,
    so its regions are the regions known at ``t = 0``.
    """
    options.setdefault("initial_regions", scenario.problem.regions)
    return RecedingHorizonController(scenario.problem, scenario.events, **options)
