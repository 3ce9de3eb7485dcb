"""Frozen result objects shared by every synthesis method, and the final check.

A method never reports success on the solver's word: :func:`verified_result`
recomputes the robustness of the returned trajectory with the monitor and
the dynamics residual, and turns a solution that fails either into an
``error`` result that says why.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any, Hashable, Mapping, cast

import numpy as np

from .logic import CriticalWitness
from .logic.dense import DenseDip
from .diagnose import explain_infeasible
from .errors import SpecError
from .problem import Problem
from .team import AgentTrajectory, Team
from .status import Status
from .systems.disturbance import DisturbancePolicy
from .systems.kind import is_linear, is_mld

DYNAMICS_TOLERANCE = 1e-7


@dataclass(frozen=True)
class Timings:
    """Seconds spent building the model (``encode_s``), in the solver (``solve_s``) and in all (``total_s``)."""

    encode_s: float = 0.0
    solve_s: float = 0.0
    total_s: float = 0.0


@dataclass(frozen=True)
class Counts:
    """Model and search sizes: binaries, rows, columns, simplex iterations, B&B nodes, LPs solved."""

    binaries: int = 0
    rows: int = 0
    columns: int = 0
    iterations: int = 0
    nodes: int = 0
    lps: int = 0


@dataclass(frozen=True)
class IterationRecord:
    """One iteration of a lazy method (Algorithm 1): the critical atom constrained and what followed."""

    iteration: int
    atom: str
    step: int
    safe: bool
    robustness: float
    solve_s: float
    binaries: int
    cost: float | None = None

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True)
class Commitment:
    """A row ``bnb`` committed to: face ``face`` of ``atom`` (an NNF atom node) at ``step``, on side ``lo``/``hi``."""

    atom: Hashable
    step: int
    face: int
    side: str


@dataclass(frozen=True)
class WarmStart:
    """What one solve hands the next (e.g. the next receding-horizon step); every field is optional.

    A method takes the fields it can use and ignores the others, and a warm start never
    changes what is proven: a field that does not fit the new problem is dropped.

    Attributes
    ----------
    incumbent : tuple (x, u) of numpy.ndarray, optional
        A known trajectory.  ``bnb`` uses it as the first upper bound when it satisfies the
        formula and the dynamics (and returns it if nothing better is found).
    active : frozenset of (NNF atom node, step)
        ``critical``: the pairs switched on at the end (switched on before the first solve next time).
    commitments : tuple of Commitment
        ``bnb``: the rows committed at the incumbent's node (the start of a heuristic dive next time).
    decisions : mapping of (formula node, step) to int
        ``bnb``: the alternative chosen for each branched (node, step) at the incumbent's node.
    iterate : tuple (x, u) of numpy.ndarray, optional
        ``critical``: the last MILP trajectory, verified or not; a receding-horizon controller applies
        it only when the budget ends before a verified plan (as the paper's example does).
    """

    incumbent: tuple[np.ndarray, np.ndarray] | None = None
    active: frozenset = frozenset()
    commitments: tuple[Commitment, ...] = ()
    decisions: Mapping[tuple[Hashable, int], int] = field(default_factory=dict)
    iterate: tuple[np.ndarray, np.ndarray] | None = None

    def __repr__(self) -> str:
        return (f"WarmStart(incumbent={'yes' if self.incumbent is not None else None}, active={len(self.active)}, "
                f"commitments={len(self.commitments)}, decisions={len(self.decisions)}, "
                f"iterate={'yes' if self.iterate is not None else None})")


@dataclass(frozen=True, eq=False)
class RobustReport:
    """What robust synthesis proved about its policy (:mod:`mtlmilp.solvers.robust`).

    Attributes
    ----------
    worst_robustness : float
        The adversary's proven minimum of the robustness over every disturbance of the box (a lower
        bound, equal up to the MIP gap); ``-inf`` when not proven.
    worst_disturbance : numpy.ndarray, shape (N, q)
        A disturbance sequence that attains it.
    worst_sampled : float
        The monitor's robustness of the policy's trajectory under ``worst_disturbance``.
    certified : bool
        ``worst_robustness >= rho_d`` and every state and input bound holds over the box (proven).
    counterexamples : tuple of numpy.ndarray
        Every disturbance sequence the adversary found against an earlier policy (each a scenario of
        the counterexample-guided synthesis); empty when the first policy was certified.
    policy : str
        ``affine`` or ``open-loop``.
    bounds_margin : float
        The least slack of the state and input bounds over the box.
    rounds : int
        Synthesis MILPs solved.
    adversary_s : float
        Seconds in the adversary's MILPs.
    """

    worst_robustness: float
    worst_disturbance: np.ndarray
    worst_sampled: float
    certified: bool
    counterexamples: tuple[np.ndarray, ...] = ()
    policy: str = "affine"
    bounds_margin: float = math.inf
    rounds: int = 1
    adversary_s: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        def num(v):
            return None if v is None or not np.isfinite(v) else float(v)

        return {"worst_robustness": num(self.worst_robustness),
                "worst_disturbance": np.asarray(self.worst_disturbance).tolist(),
                "worst_sampled": num(self.worst_sampled), "certified": self.certified,
                "counterexamples": [np.asarray(w).tolist() for w in self.counterexamples],
                "policy": self.policy, "bounds_margin": num(self.bounds_margin), "rounds": self.rounds,
                "adversary_s": self.adversary_s}


@dataclass(frozen=True)
class SynthesisResult:
    """What a synthesis method returns (see :func:`mtlmilp.solve`).

    ``robustness`` is always recomputed by the monitor (margin semantics, the
    one the encodings use) for the formula as given, at the samples;
    ``robustness_euclidean`` is S-TaLiRo's.

    Attributes
    ----------
    status : Status
        What was found and proven (a ``str`` enum: ``status == "optimal"`` works).
    method : str
        The method that ran (``auto`` is resolved).
    solver : str
        The backend (``highs``, ``gurobi``).
    encoding : str or None
        The MILP encoding; ``None`` for ``bnb``, which has none.
    horizon_steps : int
        ``N``.
    dt : float
        Seconds per step.
    rho_d : float
        The required robustness.
    t : numpy.ndarray, shape (N + 1,), optional
        Times in seconds (``None`` without a solution, as are ``x``, ``u``, ``y``).
    x : numpy.ndarray, shape (N + 1, n), optional
        States ``x_0 .. x_N``.
    u : numpy.ndarray, shape (N, m), optional
        Inputs ``u_0 .. u_{N-1}``.
    y : numpy.ndarray, shape (N + 1, p), optional
        Outputs.
    cost : float, optional
        The objective's value J (minimised; for ``max_robustness`` :math:`-\\min(\\rho, \\rho_{max}) + P`),
        evaluated directly from ``x``, ``u`` and the monitor's robustness.
    robustness : float, optional
        Recomputed by the monitor (margin semantics).
    robustness_euclidean : float, optional
        The same with S-TaLiRo's Euclidean distances.
    robustness_continuous : float, optional
        The certified dense-time bound on the path between samples (:mod:`mtlmilp.logic.dense`),
        reported in every mode (``None`` for a formula with predicates on inputs).
    continuous_dip : DenseDip, optional
        Where the dense bound is decided (atom, sample interval, value).
    continuous_dips : tuple of DenseDip
        Every atom and sample interval where the dense bound is below ``rho_d``, in time order
        (:meth:`~mtlmilp.logic.dense.DenseRobustness.dips_below`): each wall a chord cuts, not only the deepest.
    continuous_time : bool
        The plan was required to meet ``rho_d`` over dense time.
    critical : CriticalWitness, optional
        The atom and step that attain the robustness.
    timings : Timings
        Seconds spent encoding, solving and in all.
    counts : Counts
        Model and search sizes.
    bound : float, optional
        The best proven lower bound on J.
    gap : float, optional
        Relative gap between ``cost`` and ``bound``.
    raw_status : str
        The MILP solver's own last status (empty for ``bnb``, which has no single solver status).
    message : str
        Why, for anything but a plain optimum.
    iterations : tuple of IterationRecord
        One record per MILP solve of a lazy method (``critical``); empty otherwise.
    name : str
        The problem's name.
    extra_stats : mapping of str to float
        Method-specific measurements (``bnb``: ``lp_s``, ``monitor_s`` seconds, ``heuristic_nodes``).
    objective : str
        The objective kind (``l1``, ``quadratic``, ``max_robustness``).
    warm_start : WarmStart, optional
        What this solve learnt for the next one (``critical``: active pairs and last iterate;
        ``bnb``: commitments and decisions); pass it as ``warm_start=``.
    team : Team, optional
        A team problem's layout (:attr:`Problem.team`): :meth:`agent` and :attr:`agents` split the
        stacked trajectory per agent; ``None`` for a single system.
    portfolio : PortfolioReport, optional
        ``method="auto"`` run as a portfolio (:mod:`mtlmilp.solvers.portfolio`): which entrant won and
        what each did; ``None`` when one method ran alone.
    policy : DisturbancePolicy, optional
        Robust synthesis: ``u_k = v_k + sum_{j<k} K_kj w_j`` (``x``, ``u`` are then the trajectory at the
        disturbance box's midpoint); ``None`` otherwise.
    robust : RobustReport, optional
        Robust synthesis: the adversary's certificate (worst robustness and disturbance, counterexamples).
    """

    status: Status
    method: str
    solver: str
    encoding: str | None
    horizon_steps: int
    dt: float
    rho_d: float
    t: np.ndarray | None = None
    x: np.ndarray | None = None
    u: np.ndarray | None = None
    y: np.ndarray | None = None
    cost: float | None = None
    robustness: float | None = None
    robustness_euclidean: float | None = None
    robustness_continuous: float | None = None
    continuous_dip: DenseDip | None = None
    continuous_dips: tuple[DenseDip, ...] = ()
    continuous_time: bool = False
    critical: CriticalWitness | None = None
    timings: Timings = field(default_factory=Timings)
    counts: Counts = field(default_factory=Counts)
    bound: float | None = None
    gap: float | None = None
    raw_status: str = ""
    message: str = ""
    iterations: tuple[IterationRecord, ...] = ()
    name: str = ""
    extra_stats: Mapping[str, float] = field(default_factory=dict)
    warm_start: WarmStart | None = field(default=None, compare=False)
    objective: str = "l1"
    team: Team | None = field(default=None, repr=False, compare=False)
    portfolio: Any = field(default=None, compare=False)
    policy: DisturbancePolicy | None = field(default=None, compare=False)
    robust: RobustReport | None = field(default=None, compare=False)

    @property
    def agents(self) -> dict[str, AgentTrajectory]:
        """A team's trajectory per agent, in stacking order (read-only views; empty for a single system)."""
        if self.team is None:
            return {}
        return self.team.split(self.t, self.x, self.u, self.y)

    def agent(self, name: str) -> AgentTrajectory:
        """One agent's ``t, x, u, y`` (``None`` arrays without a solution).

        Raises
        ------
        SpecError
            Not a team result, or no agent of that name.
        """
        if self.team is None:
            raise SpecError("this result is not a team's (its problem has no agents)")
        self.team.agent(name)  # the error names the agents
        return self.agents[name]

    @property
    def ok(self) -> bool:
        """A verified trajectory is available."""
        return self.status.has_solution

    def __repr__(self) -> str:
        cost = "" if self.cost is None else f", cost={self.cost:.6g}"
        rob = "" if self.robustness is None else f", robustness={self.robustness:.6g}"
        return (f"SynthesisResult(status={self.status.value!r}, method={self.method!r}, solver={self.solver!r}"
                f"{cost}{rob}, horizon_steps={self.horizon_steps}, total_s={self.timings.total_s:.3g})")

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dict (the CLI's ``--json``)."""

        def arr(a):
            return None if a is None else np.asarray(a).tolist()

        def num(v):
            return None if v is None or not np.isfinite(v) else float(v)

        crit = None
        if self.critical is not None:
            crit = {"atom": self.critical.atom, "step": self.critical.step, "face": self.critical.face,
                    "safe": self.critical.safe, "value": num(self.critical.value)}
        trajectory = {"t": arr(self.t), "x": arr(self.x), "u": arr(self.u), "y": arr(self.y)}
        if self.team is not None:
            trajectory["agents"] = {k: v.to_dict() for k, v in self.agents.items()}
        out = {
            "name": self.name,
            "status": self.status.value,
            "message": self.message,
            "raw_status": self.raw_status,
            "method": self.method,
            "solver": self.solver,
            "encoding": self.encoding,
            "horizon_steps": self.horizon_steps,
            "dt": self.dt,
            "rho_d": self.rho_d,
            "objective": self.objective,
            "cost": num(self.cost),
            "robustness": num(self.robustness),
            "robustness_euclidean": num(self.robustness_euclidean),
            "robustness_continuous": num(self.robustness_continuous),
            "continuous_time": self.continuous_time,
            "continuous_dip": None if self.continuous_dip is None else asdict(self.continuous_dip),
            "continuous_dips": [asdict(d) for d in self.continuous_dips],
            "bound": num(self.bound),
            "gap": num(self.gap),
            "critical": crit,
            "timings": asdict(self.timings),
            "counts": asdict(self.counts),
            "iterations": [it.to_dict() for it in self.iterations],
            "extra_stats": {k: num(v) for k, v in self.extra_stats.items()},
            "trajectory": trajectory,
            "portfolio": None if self.portfolio is None else self.portfolio.to_dict(),
            "policy": None if self.policy is None else self.policy.to_dict(),
            "robust": None if self.robust is None else self.robust.to_dict(),
        }
        if self.team is not None:
            out["team"] = self.team.to_dict()
        return out


def problem_cost(problem: Problem, x: np.ndarray, u: np.ndarray, robustness: float | None = None) -> float:
    """The objective ``J`` of ``problem`` (:mod:`mtlmilp.objective`) evaluated directly, not read from the solver.

    ``l1``: the paper's eq. (objfunc); ``quadratic``: the sum of squares;
    ``max_robustness``: ``-min(robustness, rho_max) + penalty`` (``robustness``,
    the monitor's value, is then required).
    """
    goal = problem.objective
    kind = goal.cost_kind
    R = np.ones(problem.system.n_inputs) if problem.input_weights is None else problem.input_weights
    cost = 0.0
    ref = None
    if problem.state_weights is not None:
        ref = np.zeros_like(x) if problem.x_ref is None else np.broadcast_to(problem.x_ref, x.shape)
    if kind == "l1":
        cost = float(np.abs(u * R[None, :]).sum())
        if ref is not None:
            cost += float(np.abs((x[1:] - ref[1:]) * cast(np.ndarray, problem.state_weights)[None, :]).sum())
    elif kind == "quadratic":
        cost = float((u * u * R[None, :]).sum())
        if ref is not None:
            cost += float(((x[1:] - ref[1:]) ** 2 * cast(np.ndarray, problem.state_weights)[None, :]).sum())
    if goal.maximises_robustness:
        if robustness is None:
            raise ValueError("the max_robustness objective needs the trajectory's robustness")
        rho = robustness if goal.rho_max is None else min(robustness, goal.rho_max)
        cost -= float(rho)
    return cost


def dynamics_residual(problem: Problem, x: np.ndarray, u: np.ndarray) -> float:
    """Largest ``|x_0 - x0|`` and ``|x_{k+1} - A x_k - B u_k|`` (linear systems; ``+ E c`` for a robust
    problem, whose reported trajectory is the one at the disturbance box's midpoint ``c``).

    An MLD system's equations need the auxiliary variables: :func:`verified_result` checks them
    with ``aux``; here only the initial state is compared.
    """
    sysm = problem.system
    start = float(np.abs(x[0] - problem.x0).max())
    if is_linear(sysm):
        pred = x[:-1] @ np.asarray(sysm.A).T + u @ np.asarray(sysm.B).T
        if problem.robust and problem.disturbance is not None:  # the trajectory at the box's midpoint
            history = 0 if problem.fixed_inputs is None else problem.fixed_inputs.shape[0]  # measured past: no c
            pred = pred + problem.disturbance.nominal_sequence(len(u), history) @ problem.disturbance.matrix.T
        res = float(np.abs(x[1:] - pred).max()) if len(u) else 0.0
        return max(res, start)
    return start


def _with_cause(problem: Problem, message: str) -> tuple[str, bool]:
    """``message`` with the cheap cause of infeasibility appended (:mod:`.diagnose`), and whether one was found.

    A cause is a proof of infeasibility, so it also turns a method's unproven ``NOT_FOUND`` into
    ``INFEASIBLE``.
    """
    try:
        cause = explain_infeasible(problem)
    except Exception:  # noqa: BLE001 - a diagnosis must never turn an answer into a crash
        return message, False
    if cause is None:
        return message, False
    return (f"{message}; {cause}" if message else str(cause)), True


#: In sample mode, the informational dense-time bound of a result is computed for at most this many regions.
DENSE_REPORT_REGIONS = 2000


def verified_result(
    problem: Problem,
    status: Status,
    x: np.ndarray | None,
    u: np.ndarray | None,
    *,
    method: str,
    solver: str,
    encoding: str | None = None,
    extra_residual: float = 0.0,
    aux: tuple[np.ndarray, np.ndarray] | None = None,
    message: str = "",
    outputs: np.ndarray | None = None,
    **fields: Any,
) -> SynthesisResult:
    """Build the result, re-checking a claimed solution with the monitor and the dynamics.

    A solution whose robustness is below ``rho_d - 1e-6`` (in continuous-time
    mode: whose dense robustness bound is) or whose dynamics
    residual exceeds ``1e-7`` (scaled by the state's magnitude) becomes an
    ``ERROR`` result with the reason in ``message``; its trajectory is kept
    for inspection.  For an MLD system pass ``aux = (delta, z)``: the outputs
    (with their feed-through terms) and the residual of every MLD equation,
    inequality, bound and integrality come from the system itself.  ``outputs``: an MLD trajectory's
    outputs when they are known and its auxiliaries are not (a reduction re-verifying an answer that was
    checked with them); a linear system's outputs are always ``C x``.
    """
    base: dict[str, Any] = dict(method=method, solver=solver, encoding=encoding, horizon_steps=problem.horizon_steps,
                dt=problem.dt, rho_d=problem.rho_d, name=problem.name, objective=problem.objective.kind,
                continuous_time=problem.continuous_time, team=problem.team)
    if not status.has_solution or x is None or u is None:
        if status in (Status.INFEASIBLE, Status.NOT_FOUND):
            message, proven = _with_cause(problem, message)
            status = Status.INFEASIBLE if proven else status
        return SynthesisResult(status=status, message=message, **base, **fields)
    x = np.asarray(x, dtype=float)
    u = np.asarray(u, dtype=float)
    mld_residual = 0.0
    if aux is not None and is_mld(problem.system):
        delta, z = aux
        sysm = problem.system
        y = np.vstack([sysm.outputs(x, u, delta, z), x[-1:] @ np.asarray(sysm.C).T])
        mld_residual = sysm.check_trajectory(x, u, delta, z).max
    elif outputs is not None and is_mld(problem.system):
        y = np.asarray(outputs, dtype=float)
    else:
        y = problem.outputs(x)
    signal = problem.signal(y, u)  # the outputs, and the inputs when the formula reads them
    rob = problem.monitor().evaluate(signal)
    rob_e = problem.monitor(semantics="euclidean").evaluate(signal, witness=False).value
    # the dense bound is only reported in sample mode; for a formula over thousands of regions (a team's
    # pairs) it would cost more than the solve, so it is left out there (None, as for input atoms)
    dense = problem.dense_robustness(x, u, y) if problem.continuous_time or \
        len(problem.regions) <= DENSE_REPORT_REGIONS else None
    cost = problem_cost(problem, x, u, rob.value)
    residual = max(dynamics_residual(problem, x, u), extra_residual, mld_residual)
    scale = problem.length_scale + float(np.abs(x).max())
    if residual > DYNAMICS_TOLERANCE * scale:
        status, message = Status.ERROR, f"the solver's trajectory violates the dynamics by {residual:.3g}"
    elif rob.value < problem.rho_d - problem.robustness_tolerance:
        status = Status.ERROR
        message = (f"the solver's trajectory has robustness {rob.value:.6g} < rho_d = {problem.rho_d:g} "
                   f"(critical: {rob.critical.atom if rob.critical else '?'} at step "
                   f"{rob.critical.step if rob.critical else '?'})")
    elif problem.continuous_time and dense is not None and dense.value < problem.rho_d - problem.robustness_tolerance:
        status = Status.ERROR
        dip = dense.dip
        where = f"{dip.atom} between t={dip.t_start:g} s and {dip.t_end:g} s" if dip else "?"
        message = (f"the solver's trajectory has continuous-time robustness {dense.value:.6g} < "
                   f"rho_d = {problem.rho_d:g} (critical: {where})")
    return SynthesisResult(
        status=status, t=problem.times, x=x, u=u, y=y, cost=cost, robustness=rob.value,
        robustness_euclidean=rob_e, robustness_continuous=None if dense is None else dense.value,
        continuous_dip=None if dense is None else dense.dip,
        continuous_dips=() if dense is None else dense.dips_below(problem.rho_d - problem.robustness_tolerance),
        critical=rob.critical, message=message, **base, **fields,
    )
