"""``mtlmilp bench stlpy --peer``: stlpy itself and mtlmilp side by side on stlpy's own problems.

Needs the optional extra ``peers`` (``pip install -e ".[peers]"``: stlpy 0.3.0) and gurobipy.
For each of stlpy's six benchmarks (the classes of ``stlpy.benchmarks`` with the example
scripts' parameters) the same run

1. builds the benchmark with stlpy (``GetSpecification``, ``GetSystem``) and solves it with
   stlpy's own MICP solver (``GurobiMICPSolver``, big-M 1000, control and state bounds as in
   stlpy's examples);
2. solves the same problem with mtlmilp: ``bnb`` (HiGHS) and ``full`` (Boolean encoding;
   HiGHS and Gurobi);
3. checks every trajectory with stlpy's ``robustness`` and with mtlmilp's monitor.

Two objectives, each as stlpy states it:

* **max robustness**: stlpy ``robustness_cost=True`` and no quadratic cost, i.e.
  :math:`\\max \\rho` s.t. :math:`\\rho \\ge 0`; mtlmilp ``objective="max_robustness"``,
  ``rho_d = 0``.  Compared: stlpy's optimal ``rho`` against ``-J``.
* **quadratic**: stlpy ``robustness_cost=False`` plus ``AddQuadraticCost(Q, R)``, i.e.
  :math:`\\min \\sum_{t=0}^{T} x_t^\\top Q x_t + u_t^\\top R u_t` s.t. :math:`\\rho \\ge 0`;
  mtlmilp ``objective="quadratic"``, ``rho_d = 0``, ``state_weights = diag(Q)``,
  ``input_weights = diag(R)``.  stlpy's sum has two more terms than ours: ``x_0' Q x_0`` (a
  constant, 0 here: every benchmark starts at rest and Q weighs only velocities) and
  ``u_T' R u_T`` (``u_T`` only enters the output ``y_T``, on which no predicate depends, so it is
  0 at the optimum).  The optimal values are therefore the same number.

**Where the semantics could differ, and how they are made to coincide.**

* *Dynamics.*  stlpy's ``DoubleIntegrator(2)`` is :math:`p^+ = p + v`, :math:`v^+ = v + u`
  (no :math:`u/2` term), while mtlmilp's bundled ``stlpy_*`` scenarios use the exact
  discretisation.  Here the mtlmilp problem takes stlpy's own ``A`` and ``B`` (and outputs
  ``C[:2]``, the positions, the only outputs stlpy's predicates read).
* *Robustness.*  stlpy's predicates are ``a' y - b`` with ``a = ±e_i`` for its rectangles: a
  rectangle's robustness is the min over its four faces, an obstacle's ``outside`` the max,
  exactly mtlmilp's margin semantics of ``p`` and ``!p`` on boxes.  Every stlpy ``[0, T]`` is
  "to the horizon"; either-or's ``F[0,T-tau] G[0,tau] T_i`` is mtlmilp's
  ``F (G[0,tau] T_i & F[tau,tau] T_i)`` (the same windows); stlpy's ``until`` (0.3.0) takes the
  left operand on ``[t1, t')`` with ``t1 = 0`` here, as mtlmilp's ``U``.  The table's
  "rho check" column confirms it: each trajectory's robustness by stlpy's function equals
  mtlmilp's monitor to 1e-9.
* *Gaps.*  stlpy leaves Gurobi's default ``MIPGap`` (1e-4); here it is set to mtlmilp's 1e-6 so
  that both sides prove the same thing.  stlpy's time is the wall time of building and
  solving (its own ``solve_time`` is Gurobi's ``Runtime`` only: the ``gurobi s`` column).

stlpy's Gurobi runs under the same pip licence as ours (2000 variables and constraints, 200
variables once the objective is quadratic); a model it refuses is reported as such.
"""

from __future__ import annotations

import contextlib
import io
import math
import time
from dataclasses import dataclass
from typing import Any, Callable, cast

import numpy as np

#: Agreement tolerance of two proven optima.
AGREEMENT = 1e-6

#: Per-solve time limits (seconds): default, and ``--quick``.
PEER_TIME_LIMIT = 120.0
PEER_QUICK_TIME_LIMIT = 30.0

#: The objectives compared.
OBJECTIVES = ("max_robustness", "quadratic")

#: mtlmilp's side: (label, method, solver).
MTLMILP_RUNS = (("bnb", "bnb", "highs"), ("full", "full", "highs"), ("full-gurobi", "full", "gurobi"))


@dataclass(frozen=True)
class PeerBenchmark:
    """One stlpy benchmark: how to build it with stlpy, and its example script's settings."""

    name: str                      # our bundled scenario's name (formula and regions)
    build: Callable[[int], Any]    # T -> stlpy BenchmarkScenario
    horizon: int
    x0: tuple[float, float]
    position_upper: tuple[float, float] = (10.0, 10.0)
    velocity_limit: float = 1.0
    input_limit: float = 0.5
    q_scale: float = 0.1           # Q = q_scale * diag(0, 0, 1, 1)
    r_scale: float = 0.1           # R = r_scale * I
    simplify: bool = False         # the example calls spec.simplify() (smaller stlpy model, same robustness)


def benchmarks() -> list[PeerBenchmark]:
    """stlpy's six linear benchmarks with the parameters of its example scripts."""
    from stlpy import benchmarks as sb

    return [
        PeerBenchmark("stlpy_reach_avoid", lambda T: sb.ReachAvoid((7, 8, 8, 9), (3, 5, 4, 6), T), 10, (1.0, 2.0)),
        PeerBenchmark("stlpy_either_or",
                      lambda T: sb.EitherOr((7, 8, 8, 9), (1, 2, 6, 7), (7, 8, 4.5, 5.5), (3, 5, 4, 6), T, 5),
                      20, (2.0, 2.0), r_scale=1.0, simplify=True),
        PeerBenchmark("stlpy_narrow_passage", lambda T: sb.NarrowPassage(T), 25, (3.0, 3.6), simplify=True),
        PeerBenchmark("stlpy_multitarget", lambda T: sb.RandomMultitarget(1, 5, 2, T, seed=0), 25, (5.0, 2.0),
                      q_scale=0.01, r_scale=0.01),
        PeerBenchmark("stlpy_door_puzzle", lambda T: sb.DoorPuzzle(T, 2), 25, (6.0, 1.0), position_upper=(15.0, 10.0),
                      velocity_limit=2.0, q_scale=0.01, r_scale=0.01, simplify=True),
        PeerBenchmark("stlpy_stepping_stones", lambda T: sb.SteppingStones(15, T, seed=1), 15, (2.0, 1.3),
                      simplify=True),
    ]


def _bounds(b: PeerBenchmark):
    v = b.velocity_limit
    x_lo = np.array([0.0, 0.0, -v, -v])
    x_hi = np.array([*b.position_upper, v, v])
    u = np.full(2, b.input_limit)
    return x_lo, x_hi, -u, u


def _weights(b: PeerBenchmark):
    return b.q_scale * np.array([0.0, 0.0, 1.0, 1.0]), b.r_scale * np.ones(2)


def mtlmilp_problem(b: PeerBenchmark, stlpy_system, T: int, objective: str):
    """The mtlmilp problem of benchmark ``b`` with stlpy's own dynamics (see the module docstring)."""
    from ..geometry import Polytope
    from ..problem import Problem
    from ..systems import LinearSystem
    from .stlpy_suite import BUILDERS

    sc = BUILDERS[b.name]()
    x_lo, x_hi, u_lo, u_hi = _bounds(b)
    system = LinearSystem(A=np.asarray(stlpy_system.A, float), B=np.asarray(stlpy_system.B, float),
                          C=np.asarray(stlpy_system.C, float)[:2], dt=1.0, state_lower=x_lo, state_upper=x_hi,
                          input_lower=u_lo, input_upper=u_hi, output_names=("x", "y"))
    regions = {k: Polytope.box([x0, y0], [x1, y1]) for k, (x0, x1, y0, y1) in sc.regions.items()}
    Q, R = _weights(b)
    kwargs = {"state_weights": Q, "input_weights": R} if objective == "quadratic" else {}
    return Problem.create(system, [*b.x0, 0.0, 0.0], sc.formula, regions, rho_d=0.0, horizon=float(T),
                          objective=objective, name=b.name, **kwargs)


def _stlpy_outputs(stlpy_system, x: np.ndarray, u: np.ndarray) -> np.ndarray:
    """stlpy's ``y_t = C x_t + D u_t`` for ``t = 0..T`` (``x`` (T+1, 4), ``u`` (T, 2); ``u_T = 0``)."""
    U = np.vstack([u, np.zeros((1, u.shape[1]))])
    return np.asarray(stlpy_system.C) @ x.T + np.asarray(stlpy_system.D) @ U.T


def run_stlpy(spec, system, b: PeerBenchmark, T: int, objective: str, time_limit: float) -> dict:
    """stlpy's ``GurobiMICPSolver`` on the benchmark: a row dict (never raises)."""
    import gurobipy as gp

    x_lo, x_hi, u_lo, u_hi = _bounds(b)
    t0 = time.perf_counter()
    sink = io.StringIO()  # stlpy prints (a Drake warning at import, AddQuadraticCost's debug line, Gurobi's banner)
    try:
        with contextlib.redirect_stdout(sink):
            from stlpy.solvers import GurobiMICPSolver

            solver = GurobiMICPSolver(spec, system, np.array([*b.x0, 0.0, 0.0]), T,
                                      robustness_cost=(objective == "max_robustness"), verbose=False)
            solver.AddControlBounds(u_lo, u_hi)
            solver.AddStateBounds(x_lo, x_hi)
            if objective == "quadratic":
                Q, R = _weights(b)
                solver.AddQuadraticCost(np.diag(Q), np.diag(R))
            solver.model.setParam("MIPGap", 1e-6)
            solver.model.setParam("TimeLimit", float(time_limit))
            x, u, rho, runtime = solver.Solve()
    except gp.GurobiError as exc:
        m = solver.model if "solver" in locals() else None
        size = f" ({m.NumVars} variables, {m.NumConstrs} constraints)" if m is not None else ""
        refused = getattr(exc, "errno", None) == 10010
        return {"status": "licence refuses" + size if refused else f"error: {exc}", "time_s": None,
                "gurobi_s": None, "value": None, "x": None, "u": None}
    wall = time.perf_counter() - t0
    model = solver.model
    code = int(model.Status)
    status = {2: "optimal", 9: "time_limit", 3: "infeasible"}.get(code, f"gurobi status {code}")
    if status == "time_limit" and model.SolCount > 0:
        status = "feasible"
    value = None
    if x is not None:
        value = float(rho) if objective == "max_robustness" else float(model.ObjVal)
    return {"status": status, "time_s": wall, "gurobi_s": float(runtime), "value": value,
            "x": None if x is None else np.asarray(x).T, "u": None if u is None else np.asarray(u).T[:T]}


def run_mtlmilp(problem, method: str, solver: str, time_limit: float) -> dict:
    """One mtlmilp solve: a row dict (never raises; a refusal is reported)."""
    from ..errors import MtlMilpError
    from ..solvers.api import solve

    t0 = time.perf_counter()
    try:
        res = solve(problem, method, solver=solver, time_limit=time_limit)
    except MtlMilpError as exc:
        text = str(exc)
        if "licence" in text:
            status = f"licence refuses: {text.split(';')[0][:90]}"
        elif "supports" in text and "(" in text:  # a registry refusal: its reason, up to the advice
            status = f"refused: {text.split('(', 1)[1].split(':')[0]}"
        else:
            status = f"error: {text[:90]}"
        return {"status": status, "time_s": None, "value": None, "x": None, "u": None}
    wall = time.perf_counter() - t0
    value = None
    if res.ok:
        cost = cast(float, res.cost)  # an ok result carries its cost
        value = -cost if problem.objective.kind == "max_robustness" else cost
    return {"status": res.status.value, "time_s": wall, "value": value, "x": res.x, "u": res.u,
            "robustness": res.robustness, "nodes": res.counts.nodes, "lps": res.counts.lps}


def check_robustness(row: dict, spec, stlpy_system, problem) -> float | None:
    """``|rho_stlpy - rho_mtlmilp|`` of the row's trajectory (None without one); stored in ``row``."""
    if row.get("x") is None:
        return None
    x, u = np.asarray(row["x"], float), np.asarray(row["u"], float)
    rho_stlpy = float(spec.robustness(_stlpy_outputs(stlpy_system, x, u), 0)[0])
    rho_ours = problem.monitor().evaluate(problem.outputs(x), witness=False).value
    row["rho_stlpy"], row["rho_mtlmilp"] = rho_stlpy, rho_ours
    return abs(rho_stlpy - rho_ours)


def verdict(rows: dict[str, dict]) -> str:
    """``agree`` when every run that proved optimality has the same value (within :data:`AGREEMENT`)."""
    proven = {k: r["value"] for k, r in rows.items() if r["status"] == "optimal" and r["value"] is not None}
    if len(proven) < 2:
        return "fewer than two proven optima"
    spread = max(proven.values()) - min(proven.values())
    if spread <= AGREEMENT * max(1.0, max(abs(v) for v in proven.values())):
        return f"agree ({len(proven)} proven)"
    return f"DIFFER by {spread:.2e}"


def run_stlpy_peer_suite(options, progress):
    """``mtlmilp bench stlpy --peer`` (see the module docstring)."""
    from ..errors import SolverError
    from ..report import fmt_num, fmt_time, markdown_table
    from .common import SuiteResult

    try:
        import gurobipy  # noqa: F401
        import stlpy  # noqa: F401
    except ImportError as exc:
        raise SolverError(f"`mtlmilp bench stlpy --peer` needs stlpy and gurobipy: pip install -e \".[peers]\" "
                          f"({exc})") from None
    limit = options.time_limit or (PEER_QUICK_TIME_LIMIT if options.quick else PEER_TIME_LIMIT)
    marks = list(benchmarks())
    bar = progress(len(marks) * len(OBJECTIVES) * (1 + len(MTLMILP_RUNS)), "stlpy --peer")
    rows, lines = [], []
    for b in marks:
        T = options.horizon or b.horizon
        with contextlib.redirect_stdout(io.StringIO()):
            bench = b.build(T)
        spec = bench.GetSpecification()
        if b.simplify:
            spec.simplify()
        system = bench.GetSystem()
        for objective in OBJECTIVES:
            problem = mtlmilp_problem(b, system, T, objective)
            runs: dict[str, dict] = {}
            bar.advance(f"{b.name} {objective} stlpy")
            runs["stlpy+gurobi"] = run_stlpy(spec, system, b, T, objective, limit)
            for label, method, solver in MTLMILP_RUNS:
                bar.advance(f"{b.name} {objective} {label}")
                runs[label] = run_mtlmilp(problem, method, solver, limit)
            worst = max((d for d in (check_robustness(r, spec, system, problem) for r in runs.values())
                         if d is not None), default=None)
            agreed = verdict(runs)
            for label, r in runs.items():
                rows.append({"benchmark": b.name, "T": T, "objective": objective, "run": label,
                             "status": r["status"], "time_s": r["time_s"], "gurobi_s": r.get("gurobi_s"),
                             "value": r["value"], "rho_stlpy": r.get("rho_stlpy"), "rho_mtlmilp": r.get("rho_mtlmilp"),
                             "nodes": r.get("nodes"), "verdict": agreed})
                limited = r["status"] in ("time_limit", "feasible")
                lines.append([b.name.replace("stlpy_", ""), T, objective, label, r["status"],
                              fmt_time(r["time_s"], limited=limited, limit=limit),
                              fmt_num(r.get("gurobi_s"), ".3f"), fmt_num(r["value"], ".6f"),
                              fmt_num(r.get("rho_stlpy"), ".6f"), fmt_num(r.get("rho_mtlmilp"), ".6f"), agreed])
            if worst is not None and worst > 1e-9:
                lines[-1][-1] += f"; ROBUSTNESS CHECK differs by {worst:.1e}"
    bar.close()
    header = ["benchmark", "T", "objective", "run", "status", "time (s)", "gurobi s", "optimum",
              "rho (stlpy)", "rho (mtlmilp)", "verdict"]
    notes = [
        "stlpy 0.3.0 builds every benchmark (stlpy.benchmarks, example-script parameters) and solves it with its "
        "GurobiMICPSolver (big-M 1000, MIPGap set to 1e-6 like mtlmilp's); mtlmilp solves the same problem with "
        "stlpy's own dynamics (p+ = p + v, v+ = v + u) from the bundled scenario's formula and regions.",
        "optimum: max_robustness = the maximal robustness rho (stlpy's rho, mtlmilp's -J); quadratic = "
        "sum x'Qx + u'Ru (stlpy's sum over t = 0..T; its extra terms x_0'Qx_0 and u_T'Ru_T are 0 at the optimum).",
        "rho (stlpy) / rho (mtlmilp): the run's trajectory checked by stlpy's STLFormula.robustness and by "
        "mtlmilp's monitor; verdict: the proven optima agree within 1e-6.",
        "time: wall seconds of building and solving (stlpy: model construction + Gurobi; mtlmilp: solve()); "
        f"gurobi s: Gurobi's own Runtime of stlpy's solve; >{limit:g} (limit) = stopped by the per-solve limit.",
        "The pip Gurobi licence allows 2000 variables and constraints, 200 variables once the objective is "
        "quadratic: 'licence refuses' cells are models beyond it; full on HiGHS refuses a quadratic objective "
        "(no mixed-integer QP solver), bnb solves it with HiGHS QPs at its nodes.",
    ]
    return SuiteResult(
        name="stlpy_peer", title="stlpy side by side: stlpy+Gurobi vs mtlmilp" + (" (quick)" if options.quick else ""),
        markdown=markdown_table(header, lines), rows=rows,
        settings={"time limit per solve (s)": f"{limit:g}",
                  "horizon": "each example's own" if options.horizon is None else f"{options.horizon} steps"},
        notes=notes,
    )
