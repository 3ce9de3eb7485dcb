"""The scaling family of ``mtlmilp bench scaling``: seeded obstacle fields, every method side by side.

A case is the 2-D double integrator ``double_integrator(2, 0.5)`` (positions
in ``[0, 10]^2``, velocities in ``[-2, 2]^2``, inputs in ``[-1, 1]^2``)
starting at rest at ``(0.5, y_s)``, a 2 x 2 goal box on the right
(``x in [7.5, 9.5]``), ``n_obstacles`` random boxes, ``N`` steps
(``T = N dt`` seconds), ``rho_d = 0.3``, and one of the formulas

* ``reach``:      ``G (!o1 & ... & !on) & G[T-1.5, T] goal``       (reach and stay);
* ``eventually``: ``G (!o1 & ... & !on) & F[T/2, T-1.5] G[0,1.5] goal`` (eventually stay).

Feasibility by construction: a *free lane* (a polyline from the start
through two random waypoints to the goal's centre) is drawn first and
every obstacle box is drawn uniformly (sides 1-3) and rejected while it
comes within ``rho_d + 0.35`` of the lane, so a corridor always exists;
obstacles lie in the band ``x in [2, 7.5]``, their centres first drawn near
the straight segment from start to goal (so that they block it and the
search has choices to make), uniformly after 300 rejected draws.
Everything is a pure function of ``(seed, N, n_obstacles, kind)``.

:func:`run_scaling` solves each case with ``bnb``, ``full`` (Boolean encoding,
HiGHS), ``full`` (robustness encoding, HiGHS), ``critical`` (when the module
imports) and ``full`` on Gurobi (when gurobipy imports and the model fits its
licence), each under the same per-solve time limit, and
:func:`markdown_table` prints times, nodes, costs and the time ratio to
``bnb`` (``> 1``: ``bnb`` is faster).
"""

from __future__ import annotations

import importlib
import time
from dataclasses import dataclass, field

import numpy as np

from ..geometry import Polytope
from ..problem import Problem
from ..status import Status

__all__ = ["ScalingCase", "make_case", "scaling_cases", "run_scaling", "markdown_table", "METHODS"]

DT = 0.5
RHO_D = 0.3
LANE_CLEARANCE = 0.35
GOAL_LO = np.array([7.5, 4.0])
GOAL_SIZE = 2.0

#: label -> (method, keyword arguments of mtlmilp.solve)
METHODS: dict[str, tuple[str, dict]] = {
    "bnb": ("bnb", {}),
    "full": ("full", {"encoding": "boolean", "solver": "highs"}),
    "full-rob": ("full", {"encoding": "robustness", "solver": "highs"}),
    "critical": ("critical", {}),
    "full-gurobi": ("full", {"encoding": "boolean", "solver": "gurobi"}),
}


@dataclass(frozen=True)
class ScalingCase:
    """One scenario of the family."""

    name: str
    N: int
    n_obstacles: int
    kind: str
    seed: int
    problem: Problem = field(repr=False, compare=False)


def _lane(rng, start, goal_c, n=400):
    w1 = np.array([rng.uniform(2.5, 4.5), rng.uniform(1.0, 9.0)])
    w2 = np.array([rng.uniform(5.0, 7.0), rng.uniform(1.0, 9.0)])
    pts = [start, w1, w2, goal_c]
    out = []
    for a, b in zip(pts[:-1], pts[1:]):
        t = np.linspace(0, 1, n // 3)[:, None]
        out.append(a + t * (b - a))
    return np.vstack(out)


def make_case(seed: int, N: int, n_obstacles: int, kind: str = "reach") -> ScalingCase:
    """The case ``(seed, N, n_obstacles, kind)`` (see the module docstring)."""
    from ..systems import double_integrator

    if kind not in ("reach", "eventually"):
        raise ValueError(f"kind must be 'reach' or 'eventually', got {kind!r}")
    rng = np.random.default_rng([seed, N, n_obstacles, 0 if kind == "reach" else 1])
    start = np.array([0.5, rng.uniform(1.0, 9.0)])
    goal_lo = np.array([GOAL_LO[0], rng.uniform(0.5, 7.5)])
    goal = Polytope.box(goal_lo, goal_lo + GOAL_SIZE)
    goal_c = goal_lo + GOAL_SIZE / 2
    lane = _lane(rng, start, goal_c)
    clear = RHO_D + LANE_CLEARANCE
    regions = {"goal": goal}
    for i in range(n_obstacles):
        for attempt in range(10_000):
            size = rng.uniform(1.0, 3.0, 2)
            if attempt < 300:  # centred near the straight line start -> goal, so that it blocks it
                t = rng.uniform(0.25, 0.8)
                centre = start + t * (goal_c - start) + rng.normal(0.0, 1.0, 2)
                lo = np.clip(centre - size / 2, [2.0, 0.0], [7.5 - size[0], 10.0 - size[1]])
            else:
                lo = np.array([rng.uniform(2.0, 7.5 - size[0]), rng.uniform(0.0, 10.0 - size[1])])
            hi = lo + size
            near = np.all((lane > lo - clear) & (lane < hi + clear), axis=1).any()
            if not near:
                break
        regions[f"o{i + 1}"] = Polytope.box(lo, hi)
    T = N * DT
    avoid = " & ".join(f"!o{i + 1}" for i in range(n_obstacles)) or "true"
    if kind == "reach":
        formula = f"G ({avoid}) & G[{T - 1.5:g},{T:g}] goal"
    else:
        formula = f"G ({avoid}) & F[{T / 2:g},{T - 1.5:g}] G[0,1.5] goal"
    system = double_integrator(2, DT, position_bounds=(0, 10), velocity_bounds=(-2, 2), input_bounds=(-1, 1))
    name = f"{kind}-N{N}-obs{n_obstacles}-s{seed}"
    problem = Problem.create(system, [*start, 0.0, 0.0], formula, regions, rho_d=RHO_D, horizon=T, name=name)
    return ScalingCase(name, N, n_obstacles, kind, seed, problem)


def scaling_cases(Ns=(20, 40, 60, 80), obstacles=(1, 2, 4, 8), kinds=("reach", "eventually"), seeds=(0,)):
    """Every combination, in order of growing size."""
    return [make_case(s, N, n, kind) for N in Ns for n in obstacles for kind in kinds for s in seeds]


def available_methods(labels) -> list[str]:
    """The labels whose method can run here (``critical`` and gurobipy are optional)."""
    out = []
    for label in labels:
        method, kw = METHODS[label]
        if method == "critical":
            try:
                importlib.import_module("mtlmilp.solvers.critical")
            except ImportError:
                continue
        if kw.get("solver") == "gurobi":
            try:
                importlib.import_module("gurobipy")
            except ImportError:
                continue
        out.append(label)
    return out


def run_one(case: ScalingCase, label: str, time_limit: float) -> dict:
    """Solve one case with one method; never raises (failures become the row's ``status``)."""
    from .. import solve
    from ..errors import SolverLicenseError

    method, kw = METHODS[label]
    t0 = time.perf_counter()
    try:
        r = solve(case.problem, method=method, time_limit=time_limit, **kw)
    except SolverLicenseError:
        return {"label": label, "status": "licence", "time": None, "nodes": None, "cost": None}
    except Exception as exc:  # noqa: BLE001 - a benchmark reports, it does not stop
        return {"label": label, "status": f"error: {type(exc).__name__}", "time": None, "nodes": None,
                "cost": None}
    wall = time.perf_counter() - t0
    return {"label": label, "status": r.status.value, "time": wall, "nodes": r.counts.nodes,
            "lps": r.counts.lps, "cost": r.cost, "gap": r.gap,
            # Algorithm 1 also says "feasible" when it stops unproven before the limit
            "timed_out": r.status in (Status.FEASIBLE, Status.TIME_LIMIT) and wall >= 0.9 * time_limit}


def run_scaling(cases, labels=("bnb", "full", "full-rob", "critical", "full-gurobi"), time_limit: float = 60.0,
                progress=None) -> list[dict]:
    """Solve every case with every available method; one dict per case with a ``results`` list."""
    labels = available_methods(labels)
    if cases:  # warm-up (imports, first HiGHS/Gurobi environment), not timed
        for label in labels:
            run_one(cases[0], label, min(time_limit, 5.0))
    rows = []
    for case in cases:
        results = [run_one(case, label, time_limit) for label in labels]
        row = {"case": case.name, "N": case.N, "obstacles": case.n_obstacles, "kind": case.kind,
               "results": results}
        rows.append(row)
        if progress is not None:
            progress(row)
    return rows


def _fmt_time(r, time_limit):
    if r["time"] is None:
        return r["status"]
    s = f"{r['time']:.2f}"
    if r.get("timed_out"):
        s = f">{time_limit:g} ({r['status']})"
    elif r["status"] not in ("optimal", "infeasible"):
        s += f" ({r['status']})"
    return s


def markdown_table(rows: list[dict], time_limit: float) -> str:
    """Times (s), nodes, costs and ``time / time(bnb)`` of each method, one line per case."""
    if not rows:
        return ""
    labels = [r["label"] for r in rows[0]["results"]]
    head = ["case"]
    for lab in labels:
        head += [f"{lab} s", f"{lab} nodes", f"{lab} cost"] + ([] if lab == "bnb" else [f"{lab}/bnb"])
    from .runner import markdown_table as pipe_table

    lines = []
    for row in rows:
        res = {r["label"]: r for r in row["results"]}
        tb = res.get("bnb", {}).get("time")
        cells = [row["case"]]
        for lab in labels:
            r = res[lab]
            cost = "" if r.get("cost") is None else f"{r['cost']:.4f}"
            cells += [_fmt_time(r, time_limit), "" if r.get("nodes") is None else str(r["nodes"]), cost]
            if lab != "bnb":
                if r["time"] is None or not tb:
                    cells.append("")
                else:
                    ratio = r["time"] / tb
                    cells.append((">" if r.get("timed_out") else "") + f"{ratio:.1f}x")
        lines.append(cells)
    return pipe_table(head, lines)
