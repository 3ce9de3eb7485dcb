"""What a receding-horizon run records: each step's :class:`StepRecord` (with its :class:`StepStatus`),
and the whole run's :class:`RecedingHorizonResult` with its :class:`RunVerdict` and, below the margin, its
:class:`MarginShortfall`.  Frozen records, separate from the controller that makes them
(:mod:`mtlmilp.control.rhc`) and from the plots that draw them (:mod:`mtlmilp.plotting`)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from ..geometry import Polytope, RegionSchedule
from ..logic import Not
from ..status import StrEnum

__all__ = [
    "MarginShortfall", "RecedingHorizonResult", "RunVerdict", "STEP_STATUSES", "StepRecord", "StepStatus", "shared_name",
]


class StepStatus(StrEnum):
    """What one step of Algorithm 2 did (a ``str`` enum; the JSON carries the value).

    ``PLANNED``: a verified plan within the budget; ``KEPT``: the previous plan re-checked, no solve, or on a
    robust problem the previous certified policy followed (``solver_status="policy_kept"``)
    (both with the measured past judged at what it allows, :attr:`StepRecord.past_robustness`);
    ``FALLBACK``: no verified plan within the budget (see :attr:`StepRecord.fallback`); ``INFEASIBLE``:
    the remainder was proven infeasible with ``rho_d`` (the fallback may still be a verified plan: the
    most robust continuation, or the rest of a violated formula); ``ERROR``: the method or the plant failed.
    """

    PLANNED = "planned"
    KEPT = "kept"
    FALLBACK = "fallback"
    INFEASIBLE = "infeasible"
    ERROR = "error"


class RunVerdict(StrEnum):
    """A whole run, by the monitor's robustness ``rho`` of the executed (measured) trajectory.

    ``SATISFIED``: ``rho >= rho_d``.  ``SATISFIED_BELOW_MARGIN``: ``0 <= rho < rho_d``, the formula holds
    but with less than the required margin (:attr:`RecedingHorizonResult.shortfall` says by how much,
    where and when).  ``VIOLATED``: ``rho < 0``, the formula does not hold.  ``INCOMPLETE``: a run judged
    before its last step.  In continuous-time mode the dense-time bound is judged too (see
    :class:`RecedingHorizonResult`).
    """

    SATISFIED = "satisfied"
    SATISFIED_BELOW_MARGIN = "satisfied_below_margin"
    VIOLATED = "violated"
    INCOMPLETE = "incomplete"


@dataclass(frozen=True)
class MarginShortfall:
    """How far a run that satisfies its formula falls short of ``rho_d``, and where.

    Attributes
    ----------
    by : float
        ``rho_d - rho`` (> 0), in output units.
    step : int or None
        The sample whose atom decides the robustness (the monitor's critical witness); ``None`` when the
        dense-time bound between samples decides it.
    time : float or None
        ``step * dt`` seconds.
    atom : str
        The deciding atom (``goal``, ``!unsafe1``, ``x <= 3``), or ``""`` between samples.
    """

    by: float
    step: int | None
    time: float | None
    atom: str

    def __str__(self) -> str:
        where = "between samples" if self.step is None else f"at t = {self.time:g} s ('{self.atom}')"
        return f"margin below rho_d by {self.by:.3g} {where}"

    def to_dict(self) -> dict[str, Any]:
        return {"by": float(self.by), "step": self.step, "time": self.time, "atom": self.atom}


STEP_STATUSES = tuple(s.value for s in StepStatus)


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
        Of the combined past-and-plan trajectory (monitor, regions of this step), for the plan adopted;
        at most :attr:`past_robustness` when that is set.
    regions_changed : tuple of str
        Regions whose events fired at this step.
    status : str
        ``planned`` (a verified plan in budget), ``kept`` (the previous plan re-checked, no solve),
        ``fallback`` (no plan in budget), ``infeasible`` (the remainder was proven infeasible), ``error``.
    fallback : str or None
        What was applied instead of a fresh plan: ``iterate``, ``previous_plan``, ``brake``, ``rest`` (a plan
        for the rest of the formula when the past already violates it), ``max_robustness`` (after a proof
        that ``rho_d`` is out of reach: the verified continuation of highest robustness, up to ``rho_d``), or
        ``avoid`` (a plan solved for that only keeps clear of the unsafe regions).
    plan : numpy.ndarray
        Planned (model) states ``x_i .. x_N`` from this step's measured state.
    applied : numpy.ndarray
        The input to apply (held until the next step); also :attr:`u`.
    solver_status : str
        The method's own status.
    message : str
    cpu_s : float or None
        CPU seconds of the controller's process spent deciding (``time.process_time``; the in-process
        solvers run there): unlike ``solve_s``, not inflated by other load on the machine.
    worst_robustness : float or None
        A robust re-plan's certificate (:attr:`Problem.robust`): the least robustness of the measured past
        and the policy ahead over every disturbance of the box still to come (the adversary's proven
        minimum, ``>= rho_d``); ``None`` for a nominal plan and for every fallback.
    past_robustness : float or None
        When the measured past alone keeps the robustness below ``rho_d`` (measurement error, a
        disturbance): the best robustness any continuation can reach, at which the past was judged
        for this step's plan (docs/conventions.md, "Measurement error"); ``None`` otherwise.
    """

    step: int
    time: float
    solve_s: float
    iterations: int
    over_budget: bool
    robustness: float | None
    regions_changed: tuple[str, ...]
    status: StepStatus
    fallback: str | None
    plan: np.ndarray
    applied: np.ndarray
    solver_status: str = ""
    message: str = ""
    past_robustness: float | None = None
    worst_robustness: float | None = None
    cpu_s: float | None = None

    @property
    def u(self) -> np.ndarray:
        """The input to apply (``applied``)."""
        return self.applied

    def to_dict(self) -> dict[str, Any]:
        return {
            "step": self.step, "time": self.time, "solve_s": self.solve_s, "iterations": self.iterations,
            "over_budget": self.over_budget, "robustness": _num(self.robustness),
            "regions_changed": list(self.regions_changed), "status": str(self.status), "fallback": self.fallback,
            "solver_status": self.solver_status, "message": self.message,
            "past_robustness": _num(self.past_robustness), "worst_robustness": _num(self.worst_robustness),
            "cpu_s": _num(self.cpu_s),
            "applied": np.asarray(self.applied).tolist(), "plan": np.asarray(self.plan).tolist(),
        }


@dataclass(frozen=True)
class RecedingHorizonResult:
    """A whole receding-horizon run.

    ``status``: ``satisfied`` (executed robustness >= rho_d), ``satisfied_below_margin``
    (in ``[0, rho_d)``: the formula holds, ``shortfall`` says by how much and when), ``violated``
    (below 0; see the steps for why), all by the monitor on the executed
    trajectory against the world as it was at every step (``region_schedule``;
    ``regions`` are the final ones, ``region_changes`` the ``(step, region, polytope)``
    changes in order); ``incomplete`` for a run judged before its last step.
    ``deviation`` summarises model-vs-plant differences.
    In continuous-time mode the verdict judges ``min(robustness, robustness_continuous)``:
    ``robustness_continuous`` is the dense-time bound of the executed path (the model's exact ZOH
    path for the model plant, the integrator's dense output with the speed bound for the unicycle,
    :meth:`~mtlmilp.control.plants.UnicyclePlant.path`), reported in every mode.  It is a certified
    *lower* bound, so there a negative bound with sampled robustness ``>= 0`` is ``violated`` in the
    sense "not shown to hold between the samples".
    """

    status: RunVerdict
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
    region_changes: tuple[tuple[int, str, Polytope], ...] = ()
    region_schedule: RegionSchedule | None = None
    robustness_continuous: float | None = None
    continuous_time: bool = False
    path: Any = field(default=None, repr=False, compare=False)  # the executed OutputPath, for plots
    team: Any = field(default=None, repr=False, compare=False)  # a team problem's layout (mtlmilp.team.Team)
    shortfall: MarginShortfall | None = None

    @property
    def agents(self) -> dict:
        """A team's executed trajectory per agent (:class:`mtlmilp.team.AgentTrajectory`); empty otherwise."""
        return {} if self.team is None else self.team.split(self.t, self.x, self.u, self.y)

    @property
    def ok(self) -> bool:
        """The run met its requirement: robustness ``>= rho_d`` (``satisfied``)."""
        return self.status is RunVerdict.SATISFIED

    @property
    def formula_holds(self) -> bool:
        """The formula holds on the executed trajectory, with or without the margin ``rho_d``."""
        return self.status in (RunVerdict.SATISFIED, RunVerdict.SATISFIED_BELOW_MARGIN)

    @property
    def total_solve_s(self) -> float:
        return float(sum(s.solve_s for s in self.steps))

    def latency(self) -> dict[str, float]:
        """Per-step decision time: median, p95, max (seconds)."""
        a = np.array([s.solve_s for s in self.steps]) if self.steps else np.zeros(1)
        out = {"median_s": float(np.median(a)), "p95_s": float(np.percentile(a, 95)), "max_s": float(a.max()),
               "total_s": float(a.sum())}
        cpu = np.array([s.cpu_s for s in self.steps if s.cpu_s is not None])
        if len(cpu):  # CPU seconds beside the wall seconds (a loaded machine inflates only the latter)
            out.update(cpu_median_s=float(np.median(cpu)), cpu_p95_s=float(np.percentile(cpu, 95)),
                       cpu_max_s=float(cpu.max()))
        return out

    def to_dict(self) -> dict[str, Any]:
        counts: dict[str, int] = {}
        for s in self.steps:
            counts[str(s.status)] = counts.get(str(s.status), 0) + 1
        trajectory = {"t": self.t.tolist(), "x": self.x.tolist(), "u": self.u.tolist(), "y": self.y.tolist()}
        changes: list[dict[str, Any]] = []
        for k, name, _ in self.region_changes:  # a team's shared region once, not once per agent's copy
            shown = shared_name(self.team, name)
            if not changes or (changes[-1]["step"], changes[-1]["region"]) != (k, shown):
                changes.append({"step": k, "time": k * self.dt, "region": shown})
        if self.team is not None:
            trajectory["agents"] = {k: v.to_dict() for k, v in self.agents.items()}
        out = {
            "name": self.name, "status": str(self.status), "method": self.method, "plant": self.plant,
            "dt": self.dt, "rho_d": self.rho_d, "budget_s": self.budget_s,
            "robustness": _num(self.robustness),
            "margin_shortfall": None if self.shortfall is None else self.shortfall.to_dict(),
            "robustness_continuous": _num(self.robustness_continuous), "continuous_time": self.continuous_time,
            "trajectory": trajectory,
            "x_model": self.x_model.tolist(),
            "deviation": {k: _num(v) for k, v in self.deviation.items()},
            "latency": self.latency(), "step_status_counts": counts,
            "region_changes": changes,
            "steps": [s.to_dict() for s in self.steps],
        }
        if self.team is not None:
            out["team"] = self.team.to_dict()
        return out


def _num(v):
    return None if v is None or not np.isfinite(v) else float(v)


def _atom_text(witness) -> str:
    """A critical witness's atom as the formula writes it (``!unsafe1`` for a negated region)."""
    return f"!{witness.region}" if witness.region is not None and isinstance(witness.node, Not) else witness.atom


def shared_name(team, name: str) -> str:
    """A team's lifted region ``r1.NAME`` as the shared region ``NAME`` it copies (other names as they are)."""
    shared = None if team is None else team.shared_of(name)
    return name if shared is None else shared
