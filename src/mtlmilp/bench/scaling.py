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

import statistics
import time
from typing import Any
from dataclasses import dataclass, field

import numpy as np

from ..geometry import Polytope
from ..problem import Problem
from .methods import ALL_SPECS, available, first_plan_recorder, is_exact_label, portfolio_winner, spec_named, time_limited
from ..report import markdown_table as pipe_table
from .common import BenchOptions, SuiteResult

__all__ = ["ScalingCase", "make_case", "scaling_cases", "run_scaling", "markdown_table", "METHODS", "run_scaling_suite",
           "scaling_case_list"]

DT = 0.5
RHO_D = 0.3
LANE_CLEARANCE = 0.35
GOAL_LO = np.array([7.5, 4.0])
GOAL_SIZE = 2.0

#: label -> (method, keyword arguments of mtlmilp.solve): every benchmark label on every backend it
#: runs on (:mod:`mtlmilp.bench.methods`).
METHODS: dict[str, tuple[str, dict]] = {s.label: (s.method, s.solve_kwargs) for s in ALL_SPECS}
#: What :func:`run_scaling` runs unless told otherwise.
DEFAULT_LABELS = ("bnb", "full", "full-rob", "critical", "full-gurobi")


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
    """The labels whose solver library imports here (gurobipy is optional)."""
    return [s.label for s in available([spec_named(label) for label in labels])[0]]


def run_one(case: ScalingCase, label: str, time_limit: float, solve_progress=None) -> dict:
    """Solve one case with one method; never raises (failures become the row's ``status``).

    ``solve_progress`` is called with the solve's :class:`~mtlmilp.solvers.progress.Progress` events.
    """
    from .. import solve
    from ..errors import SolverLicenseError

    method, kw = METHODS[label]
    recorder, first = first_plan_recorder(solve_progress)
    t0 = time.perf_counter()
    try:
        r = solve(case.problem, method=method, time_limit=time_limit, progress=recorder, **kw)
    except SolverLicenseError:
        return {"label": label, "status": "licence", "time": None, "nodes": None, "cost": None}
    except Exception as exc:  # noqa: BLE001 - a benchmark reports, it does not stop
        return {"label": label, "status": f"error: {type(exc).__name__}", "time": None, "nodes": None,
                "cost": None}
    wall = time.perf_counter() - t0
    return {"label": label, "status": r.status.value, "time": wall, "nodes": r.counts.nodes,
            "lps": r.counts.lps, "cost": r.cost, "gap": r.gap, "first": first[0] if first else None,
            "winner": portfolio_winner(r) if r.portfolio is not None else (r.method if method == "auto" else None),
            # Algorithm 1 also says "feasible" when it stops unproven before the limit
            "timed_out": time_limited(r.status.value, wall, time_limit)}


#: Labels this process has warmed up (imports, first HiGHS/Gurobi environment) for run_one_by_key.
_WARM: set[str] = set()


def run_one_by_key(seed: int, N: int, n_obstacles: int, kind: str, label: str, time_limit: float) -> dict:
    """:func:`run_one` on ``make_case(seed, N, n_obstacles, kind)``: the task a ``--scheduler`` run sends.

    The first call per method in a process first solves the smallest case, untimed, as :func:`run_scaling`
    warms up before it measures.
    """
    if label not in _WARM:
        run_one(make_case(0, 20, 1, "reach"), label, min(time_limit, 5.0))
        _WARM.add(label)
    return run_one(make_case(seed, N, n_obstacles, kind), label, time_limit)


def _run_scaling_on(cases, labels, time_limit, progress, scheduler, workers) -> list[dict]:
    """:func:`run_scaling` with every (case, method) solve a task on ``scheduler`` (see mtlmilp.campaign)."""
    from ..campaign.executor import map_calls
    from ..campaign.spec import default_wall_limit

    calls: list[tuple[tuple, dict]] = [((c.seed, c.N, c.n_obstacles, c.kind, label, time_limit), {}) for c in cases for label in labels]
    rows = [{"case": c.name, "N": c.N, "obstacles": c.n_obstacles, "kind": c.kind, "results": [None] * len(labels)}
            for c in cases]
    missing = [len(labels)] * len(cases)

    def record(i, outcome):
        ci, li = divmod(i, len(labels))
        if outcome.status == "ok":
            res = outcome.value
        else:  # killed at the wall limit, crashed, or lost with its worker: a row that says so
            res = {"label": labels[li], "status": outcome.status, "time": None, "nodes": None, "cost": None,
                   "timed_out": outcome.status == "wall_limit"}
        rows[ci]["results"][li] = res
        missing[ci] -= 1
        if missing[ci] == 0 and progress is not None:
            progress(rows[ci])

    map_calls("mtlmilp.bench.scaling:run_one_by_key", calls, scheduler=scheduler, workers=workers,
              wall_limit=default_wall_limit(time_limit), on_result=record)
    return rows


def run_scaling(cases, labels=DEFAULT_LABELS, time_limit: float = 60.0,
                progress=None, solve_progress=None, scheduler: str | None = None,
                workers: int | None = None) -> list[dict]:
    """Solve every case with every available method; one dict per case with a ``results`` list.

    ``progress(row)`` after each case; ``solve_progress(case, label, event)`` while each solve runs (in
    this process only).  ``scheduler`` (``serial``, ``local`` or a Dask scheduler's address): every solve
    is a task on the campaign executor, each under a hard wall limit; ``None`` (default) solves here.
    """
    labels = available_methods(labels)
    if scheduler is not None:
        return _run_scaling_on(cases, labels, time_limit, progress, scheduler, workers)
    if cases:  # warm-up (imports, first HiGHS/Gurobi environment), not timed
        for label in labels:
            run_one(cases[0], label, min(time_limit, 5.0))
    rows = []
    for case in cases:
        results = [run_one(case, label, time_limit,
                           None if solve_progress is None else
                           (lambda event, c=case, lab=label: solve_progress(c, lab, event)))
                   for label in labels]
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
        head += [f"{lab} s", f"{lab} 1st plan s", f"{lab} nodes", f"{lab} cost"] + \
            ([] if lab == "bnb" else [f"{lab}/bnb"])
    lines = []
    for row in rows:
        res = {r["label"]: r for r in row["results"]}
        tb = res.get("bnb", {}).get("time")
        cells = [row["case"]]
        for lab in labels:
            r = res[lab]
            cost = "" if r.get("cost") is None else f"{r['cost']:.4f}"
            time_cell = _fmt_time(r, time_limit) + (f" ({r['winner']} won)" if r.get("winner") else "")
            first = "" if r.get("first") is None else f"{r['first']:.2f}"
            cells += [time_cell, first, "" if r.get("nodes") is None else str(r["nodes"]), cost]
            if lab != "bnb":
                if r["time"] is None or not tb:
                    cells.append("")
                else:
                    ratio = r["time"] / tb
                    cells.append((">" if r.get("timed_out") else "") + f"{ratio:.1f}x")
        lines.append(cells)
    return pipe_table(head, lines)


# --- suite: scaling ----------------------------------------------------------

#: Full mode: a horizon sweep at a fixed obstacle count, and an obstacle sweep at a fixed horizon.
SCALING_FULL: dict[str, Any] = {"Ns": (20, 40, 80, 120, 160), "N_obstacles": 4, "obstacles": (1, 2, 4, 8, 16), "obstacles_N": 40}
SCALING_QUICK: dict[str, Any] = {"Ns": (20, 40, 80), "N_obstacles": 2, "obstacles": (1, 2, 4, 8), "obstacles_N": 40}
SCALING_TIME_LIMIT = 60.0
SCALING_QUICK_TIME_LIMIT = 20.0


def scaling_case_list(quick: bool = False, kinds=("reach", "eventually"), seed: int = 0):
    """The cases of the suite (deterministic): the N sweep, then the obstacle sweep, without repeats."""
    grid = SCALING_QUICK if quick else SCALING_FULL
    keys = [(N, grid["N_obstacles"]) for N in grid["Ns"]]
    keys += [(grid["obstacles_N"], n) for n in grid["obstacles"] if (grid["obstacles_N"], n) not in keys]
    return [make_case(seed, N, n, kind) for N, n in keys for kind in kinds]


def _solve_line(case, label: str, p) -> str:
    """The running solve, for the progress bar: case, method, nodes, incumbent, gap, seconds."""
    inc = "-" if p.incumbent is None else f"{p.incumbent:.5g}"
    gap = "" if p.gap is None else f", gap {100 * p.gap:.2g}%"
    return f"{case.name} {label}: {p.nodes} nodes, incumbent {inc}{gap}, {p.elapsed_s:.1f} s"


def run_scaling_suite(options: BenchOptions, progress) -> SuiteResult:
    """Time and cost per method on the seeded scaling family; log-log plots against N and obstacles."""
    limit = options.time_limit or (SCALING_QUICK_TIME_LIMIT if options.quick else SCALING_TIME_LIMIT)
    repeats = options.repeats or 1
    specs, notes = options.specs("scaling")
    labels = [s.label for s in specs]
    cases = scaling_case_list(options.quick)
    bar = progress(len(cases) * repeats, "scaling")
    runs = []
    for rep in range(repeats):
        runs.append(run_scaling(cases, labels, time_limit=limit,
                                progress=lambda row: bar.advance(row["case"]),
                                solve_progress=(lambda case, label, p: bar.show(_solve_line(case, label, p)))
                                if bar.enabled and options.scheduler is None else None,
                                scheduler=options.scheduler, workers=options.workers))
    bar.close()
    rows = runs[-1]
    if repeats > 1:  # mean time over the repeats; status/cost of the last
        for i, row in enumerate(rows):
            for j, res in enumerate(row["results"]):
                times = [run[i]["results"][j]["time"] for run in runs]
                if all(t is not None for t in times):
                    res["time"] = statistics.fmean(times)
                    res["time_std"] = statistics.stdev(times)
                res["timed_out"] = any(run[i]["results"][j].get("timed_out") for run in runs)
    csv_rows = []
    for row in rows:
        for res in row["results"]:
            csv_rows.append({"case": row["case"], "N": row["N"], "obstacles": row["obstacles"], "kind": row["kind"],
                             "method": res["label"], "status": res["status"], "time_s": res.get("time"),
                             "time_std_s": res.get("time_std"), "time_limited": bool(res.get("timed_out")),
                             "nodes": res.get("nodes"), "lps": res.get("lps"), "cost": res.get("cost"),
                             "gap": res.get("gap"), "first_plan_s": res.get("first"), "winner": res.get("winner")})
    agree = _scaling_agreement(rows)
    grid = SCALING_QUICK if options.quick else SCALING_FULL
    notes = [
        "Cases: `mtlmilp.bench.scaling.make_case(seed=0, N, n_obstacles, kind)` (seeded obstacle fields that "
        f"leave a free lane); N sweep {grid['Ns']} at {grid['N_obstacles']} obstacles, obstacle sweep "
        f"{grid['obstacles']} at N = {grid['obstacles_N']}; reach = reach and stay, eventually = eventually stay.",
        f"Times are wall seconds per solve ({'mean of ' + str(repeats) + ' runs' if repeats > 1 else 'one run'}); "
        f">{limit:g} = stopped by the time limit; X/bnb = time ratio to bnb (> 1: bnb faster).",
        agree,
        *notes,
    ]
    figures = _scaling_figures(rows, labels, grid, limit)
    return SuiteResult(
        name="scaling", title="Scaling: horizon and obstacle count" + (" (quick)" if options.quick else ""),
        markdown=markdown_table(rows, limit), rows=csv_rows,
        settings={"time limit per solve (s)": f"{limit:g}", "repeats": repeats, "methods": ", ".join(labels),
                  **options.executor_setting()},
        notes=notes, figures=figures,
    )


def _scaling_agreement(rows) -> str:
    """Whether every method that proved optimality found the same cost, case by case."""
    bad = []
    for row in rows:
        costs = {r["label"]: r["cost"] for r in row["results"]
                 if r["status"] == "optimal" and r["cost"] is not None and is_exact_label(r["label"])}
        if costs and max(costs.values()) - min(costs.values()) > 1e-6 * max(1.0, abs(min(costs.values()))):
            bad.append(f"{row['case']} ({', '.join(f'{k} {v:.6f}' for k, v in costs.items())})")
    if bad:
        return "Exact methods DISAGREE on: " + "; ".join(bad)
    return "Every exact method (bnb, full, full-rob) that proved optimality found the same cost (1e-6 relative)."


def _scaling_figures(rows, labels, grid, limit) -> dict:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import NullFormatter, NullLocator

    figures = {}
    for fname, xkey, fixed_key, fixed, xs, xlabel in (
        ("scaling_time_vs_N.png", "N", "obstacles", grid["N_obstacles"], grid["Ns"], "horizon N (steps)"),
        ("scaling_time_vs_obstacles.png", "obstacles", "N", grid["obstacles_N"], grid["obstacles"],
         "obstacles"),
    ):
        fig, axes = plt.subplots(1, 2, figsize=(10, 4), sharey=True)
        for ax, kind in zip(axes, ("reach", "eventually")):
            for i, lab in enumerate(labels):
                pts = []
                for row in rows:
                    if row["kind"] != kind or row[fixed_key] != fixed or row[xkey] not in xs:
                        continue
                    r = next(r for r in row["results"] if r["label"] == lab)
                    if r.get("time") is None and not r.get("timed_out"):
                        continue
                    t = limit if r.get("timed_out") or r.get("time") is None else r["time"]
                    pts.append((row[xkey], t, bool(r.get("timed_out"))))
                if not pts:
                    continue
                pts.sort()
                color = f"C{i}"
                ax.plot([p[0] for p in pts], [p[1] for p in pts], "-o", color=color, label=lab, ms=4)
                lim = [p for p in pts if p[2]]
                if lim:
                    ax.plot([p[0] for p in lim], [p[1] for p in lim], "x", color=color, ms=9, mew=2)
            ax.axhline(limit, color="gray", ls=":", lw=1)
            ax.set_xscale("log")
            ax.set_yscale("log")
            ax.set_xticks(xs)
            ax.set_xticklabels([str(x) for x in xs])
            ax.xaxis.set_minor_formatter(NullFormatter())
            ax.xaxis.set_minor_locator(NullLocator())  # no "3 x 10^0" labels between the measured values
            ax.set_xlabel(xlabel)
            ax.set_title(f"{kind}, {fixed_key} = {fixed}", fontsize=10)
            ax.grid(True, which="both", lw=0.3, alpha=0.5)
        axes[0].set_ylabel(f"solve time (s); x = time limit {limit:g} s")
        axes[0].legend(fontsize=8)
        fig.tight_layout()
        figures[fname] = fig
    return figures
