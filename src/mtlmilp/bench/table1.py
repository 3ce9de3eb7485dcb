"""The paper's Table 1: encode time and open-loop time of phi1 and phi2, per method.

Saha & Julius (ACC 2016), section 5: a 2-D double integrator (the
feedback-linearised m3pi robot), ``dt = 0.5`` s, horizon 10 s (N = 20),
workspace ``[0, 10]^2``, start ``(0.5, 4)`` at rest, unsafe
``[3.5, 5.5] x [2, 6.5]``, goal ``[7, 9] x [3, 5]``, ``rho_d = 0.5``::

    phi1 = G !unsafe & G[8.5,10] goal
    phi2 = G !unsafe & F[5.5,7.5] G[0,1.5] goal

Methods (each a row per formula): ``full`` with ``encoding="robustness"``
(BluSTL's encoding, the paper's baseline), ``full`` with the Boolean
encoding, ``critical`` (the paper's Algorithm 1) and ``bnb`` when
:mod:`mtlmilp.solvers.bnb` imports.  "Encode" is ``timings.encode_s``
(building the MILP; the paper's "YALMIP time"); "open loop" is
``total_s - encode_s`` (loading the model, every solve and, for the lazy
methods, the monitor calls between them; the paper's "Open Loop Time").
Both are mean and sample standard deviation over ``repeats`` runs in one
process; the first run is not discarded.
"""

from __future__ import annotations

import math
import statistics
from dataclasses import dataclass
from typing import Any, Iterable, Sequence

from ..errors import MtlMilpError
from ..geometry import Polytope
from ..problem import Problem
from ..solvers.api import solve
from ..solvers.registry import bench_label, method_info, method_names
from ..systems import double_integrator
from .methods import MethodSpec, time_limited
from ..report import fmt_num, fmt_time, machine_summary, mean_std
from ..report import markdown_table as pipe_table
from .common import BenchOptions, SuiteResult

__all__ = ["TABLE1_FORMULAS", "Table1Method", "DEFAULT_METHODS", "available_methods", "paper_problem",
           "table1_rows", "markdown_table", "machine_summary", "run_table1_suite"]

TABLE1_FORMULAS = {
    "phi1": "G !unsafe & G[8.5,10] goal",
    "phi2": "G !unsafe & F[5.5,7.5] G[0,1.5] goal",
}


@dataclass(frozen=True)
class Table1Method:
    """One row label of the table: a synthesis method and its encoding."""

    label: str
    method: str
    encoding: str = "boolean"


#: The table's rows per formula, in the paper's order (labels and titles from the method registry).
DEFAULT_LABELS = ("full-rob", "full", "critical", "bnb")
DEFAULT_METHODS = tuple(Table1Method(b.title, b.method, b.encoding) for b in map(bench_label, DEFAULT_LABELS))


def available_methods(methods: Iterable[Table1Method] = DEFAULT_METHODS) -> list[Table1Method]:
    """``methods`` whose method the registry knows (every method is part of the package)."""
    known = set(method_names())
    return [m for m in methods if m.method in known]


def paper_problem(spec: str) -> Problem:
    """The synthesis problem of the paper's section 5 for ``spec`` in ``{"phi1", "phi2"}``."""
    if spec not in TABLE1_FORMULAS:
        raise KeyError(f"unknown Table 1 formula {spec!r}; choose one of {', '.join(TABLE1_FORMULAS)}")
    system = double_integrator(2, 0.5, position_bounds=(0, 10), velocity_bounds=(-2, 2), input_bounds=(-1, 1))
    regions = {"unsafe": Polytope.box([3.5, 2.0], [5.5, 6.5]), "goal": Polytope.box([7.0, 3.0], [9.0, 5.0])}
    return Problem.create(system, [0.5, 4.0, 0.0, 0.0], TABLE1_FORMULAS[spec], regions, rho_d=0.5,
                          horizon=10.0, name=spec)


def table1_rows(
    repeats: int = 10,
    methods: Iterable[Table1Method] | None = None,
    specs: Iterable[str] = ("phi1", "phi2"),
    *,
    solver: str = "highs",
    time_limit: float | None = None,
) -> list[dict]:
    """Run every (formula, method) ``repeats`` times; one dict per row.

    Keys: ``spec``, ``method`` (label), ``solver_method``, ``encoding``,
    ``solver``, ``status`` (of the last run; ``statuses`` all distinct ones),
    ``encode_mean``, ``encode_std``, ``open_loop_mean``, ``open_loop_std``,
    ``solve_mean`` (seconds), ``cost``, ``robustness``, ``binaries``,
    ``lps``, ``repeats``, ``message``.  A method that refuses the
    problem or solver (a :class:`~mtlmilp.errors.MtlMilpError`) gives a row
    with status ``"unsupported"``, ``None`` numbers and the reason.
    """
    if repeats < 1:
        raise ValueError(f"`repeats` must be at least 1, got {repeats}")
    methods = available_methods(DEFAULT_METHODS if methods is None else methods)
    rows: list[dict[str, Any]] = []
    for spec in specs:
        problem = paper_problem(spec)
        for m in methods:
            enc, loop, sol, statuses = [], [], [], []
            res = None
            try:
                first = solve(problem, m.method, encoding=m.encoding, solver=solver, time_limit=time_limit)
            except MtlMilpError as exc:  # e.g. bnb with solver="gurobi": a row that says why
                rows.append({"spec": spec, "method": m.label, "solver_method": m.method, "encoding": m.encoding,
                             "solver": solver, "status": "unsupported", "statuses": ["unsupported"],
                             "encode_mean": None, "encode_std": None, "open_loop_mean": None,
                             "open_loop_std": None, "solve_mean": None, "cost": None, "robustness": None,
                             "binaries": None, "lps": None, "repeats": 0, "message": str(exc)})
                continue
            for i in range(repeats):
                res = first if i == 0 else solve(problem, m.method, encoding=m.encoding, solver=solver,
                                                 time_limit=time_limit)
                enc.append(res.timings.encode_s)
                loop.append(res.timings.total_s - res.timings.encode_s)
                sol.append(res.timings.solve_s)
                statuses.append(res.status.value)
            assert res is not None  # repeats >= 1, checked above
            e_mean, e_std = mean_std(enc)
            l_mean, l_std = mean_std(loop)
            rows.append({
                "spec": spec, "method": m.label, "solver_method": m.method, "encoding": m.encoding,
                "solver": solver, "status": res.status.value, "statuses": sorted(set(statuses)),
                "encode_mean": e_mean, "encode_std": e_std, "open_loop_mean": l_mean, "open_loop_std": l_std,
                "solve_mean": statistics.fmean(sol), "cost": res.cost, "robustness": res.robustness,
                "binaries": res.counts.binaries, "lps": res.counts.lps, "repeats": repeats,
                "message": res.message,
            })
    return rows


def markdown_table(rows: Sequence[dict]) -> str:
    """The rows as a Markdown table (times in seconds, mean ± std).

    "binaries": of the last MILP solved (``critical``: switched on; ``bnb``:
    none, it branches over LPs); "solver calls": MILPs (``critical``) or LPs
    (``bnb``) solved, 1 for ``full``.
    """

    def num(v, fmt):
        return "—" if v is None else format(v, fmt)

    lines = [
        "| MTL spec | method | encode time (s) | open-loop time (s) | cost J | robustness | binaries | solver calls | status |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        if r["encode_mean"] is None:
            lines.append(f"| {r['spec']} | {r['method']} | — | — | — | — | — | — | {r['status']} |")
            continue
        lines.append(
            f"| {r['spec']} | {r['method']} | {r['encode_mean']:.4f} ± {r['encode_std']:.4f} | "
            f"{r['open_loop_mean']:.3f} ± {r['open_loop_std']:.3f} | {num(r['cost'], '.4f')} | "
            f"{num(r['robustness'], '.3f')} | {r['binaries']} | {r['lps'] or 1} | {'/'.join(r['statuses'])} |"
        )
    return "\n".join(lines)


# --- suite: table1 -----------------------------------------------------------

TABLE1_REPEATS = 10
TABLE1_QUICK_REPEATS = 3
TABLE1_TIME_LIMIT = 60.0


def _rhc_totals(spec: str, s: MethodSpec, repeats: int) -> tuple[list[float], list[str]]:
    """Per-run RHC totals (seconds, the sum of the per-step decision times) and run statuses."""
    from . import rhc

    if s.encoding == "boolean" and s.solver == "highs" and s.method in rhc.METHODS:
        rows = rhc.run_rhc_latency(scenarios=(spec,), methods=(s.method,), repeats=repeats)
        return [r["total_s"] for r in rows], [r["status"] for r in rows]
    # bench.rhc runs the Boolean encoding on HiGHS; the other rows drive the same controller directly
    from ..control import controller_for_scenario
    from ..scenarios import load_scenario

    sc = load_scenario(spec)
    totals: list[float] = []
    statuses: list[str] = []
    for _ in range(repeats):
        r = controller_for_scenario(sc, method=s.method, encoding=s.encoding, solver=s.solver).run()
        totals.append(r.latency()["total_s"])
        statuses.append(r.status)
    return totals, statuses


def table1_suite_row(spec: str, s: MethodSpec, repeats: int, limit: float, bar=None) -> dict:
    """One row of the suite: ``spec`` solved ``repeats`` times by ``s``, and its receding-horizon runs."""
    def advance(text=""):
        if bar is not None:
            bar.advance(text)

    tm = Table1Method(bench_label(s.label.removesuffix(f"-{s.solver}")).title, s.method, s.encoding)
    advance(f"{spec} {s.label} open loop")
    (row,) = table1_rows(repeats=repeats, methods=[tm], specs=(spec,), solver=s.solver, time_limit=limit)
    row["label"] = s.label
    row["time_limited"] = time_limited(row["status"], row.get("open_loop_mean"), limit)
    row["rhc_mean"] = row["rhc_std"] = None
    row["rhc_status"] = ""
    if row["status"] != "unsupported":
        advance(f"{spec} {s.label} receding horizon")
        totals, statuses = _rhc_totals(spec, s, repeats)
        row["rhc_mean"], row["rhc_std"] = mean_std(totals)
        row["rhc_status"] = "/".join(sorted(set(statuses)))
    else:
        advance()
    return row


def _table1_rows_on(pairs, repeats, limit, options, bar) -> list[dict]:
    """Every row a task on ``options.scheduler`` (its repeats stay together, in one process, as serially)."""
    from ..campaign.executor import map_calls

    # a row runs 2 x repeats solves and controller runs of up to `limit` each: its hard wall limit
    wall = 2 * repeats * limit + 60.0

    def done(i, outcome):
        s, spec = pairs[i]
        bar.advance(f"{spec} {s.label} {outcome.status}", n=2)

    outcomes = map_calls("mtlmilp.bench.table1:table1_suite_row",
                         [((spec, s, repeats, limit), {}) for s, spec in pairs],
                         scheduler=options.scheduler, workers=options.workers, wall_limit=wall, on_result=done)
    rows = []
    for (s, spec), outcome in zip(pairs, outcomes):
        if outcome.status == "ok":
            rows.append(outcome.value)
            continue
        rows.append({"spec": spec, "method": s.label, "label": s.label, "solver_method": s.method,
                     "encoding": s.encoding, "solver": s.solver, "status": "unsupported",
                     "statuses": [outcome.status], "message": f"{outcome.status}: {outcome.message}",
                     "encode_mean": None, "encode_std": None, "open_loop_mean": None, "open_loop_std": None,
                     "solve_mean": None, "cost": None, "robustness": None, "binaries": None, "lps": None,
                     "repeats": 0, "time_limited": outcome.status == "wall_limit", "rhc_mean": None,
                     "rhc_std": None, "rhc_status": ""})
    return rows


def run_table1_suite(options: BenchOptions, progress) -> SuiteResult:
    """The paper's Table 1 (phi1, phi2): encode, open-loop and RHC time per method, costs and J*."""
    repeats = options.repeats or (TABLE1_QUICK_REPEATS if options.quick else TABLE1_REPEATS)
    limit = TABLE1_TIME_LIMIT if options.time_limit is None else options.time_limit
    specs, notes = options.specs("table1")
    formulas = ("phi1", "phi2")
    bar = progress(len(specs) * len(formulas) * 2, "table1")
    pairs = [(s, spec) for s in specs for spec in formulas]
    if options.scheduler is None:
        rows = [table1_suite_row(spec, s, repeats, limit, bar) for s, spec in pairs]
    else:
        rows = _table1_rows_on(pairs, repeats, limit, options, bar)
    bar.close()
    rows.sort(key=lambda r: formulas.index(r["spec"]))  # stable: methods in the order asked, per formula

    best: dict[str, float] = {}
    for r in rows:
        if r["status"] == "optimal" and method_info(r["solver_method"]).exact and r["cost"] is not None:
            best[r["spec"]] = min(best.get(r["spec"], math.inf), r["cost"])
    for r in rows:
        j = best.get(r["spec"])
        r["optimal_cost"] = j
        r["cost_ratio"] = None if j is None or r["cost"] is None or j == 0 else r["cost"] / j
    header = ["MTL spec", "method", "solver", "encode time (s)", "open-loop time (s)", "RHC time (s)", "cost J",
              "J / J*", "robustness", "binaries", "solver calls", "status"]
    lines = []
    for r in rows:
        if r["status"] == "unsupported":
            lines.append([r["spec"], r["method"], r["solver"], *["—"] * 8, f"unsupported: {r['message']}"])
            continue
        rhc = "—" if r["rhc_mean"] is None else f"{fmt_time(r['rhc_mean'], r['rhc_std'])} ({r['rhc_status']})"
        lines.append([
            r["spec"], r["method"], r["solver"], fmt_time(r["encode_mean"], r["encode_std"], digits=4),
            fmt_time(r["open_loop_mean"], r["open_loop_std"], limited=r["time_limited"], limit=limit), rhc,
            fmt_num(r["cost"]), fmt_num(r["cost_ratio"], ".3f"), fmt_num(r["robustness"], ".3f"),
            r["binaries"], r["lps"] or 1, "/".join(r["statuses"]),
        ])
    notes = [
        "Encode: building the MILP (the paper's YALMIP time). Open loop: everything after encoding "
        "(model load, every solve, monitor calls of the lazy methods). RHC: the receding-horizon run "
        "(Algorithm 2, budget dt per step) summed over the steps. Mean ± sample std over the repeats, one process.",
        "J* = the best proven-optimal cost of an exact method (full, bnb); J / J* > 1 means a suboptimal "
        "answer (critical is exact only for G/& formulas: phi2 is not).",
        *(f"{spec}: J* = {j:.4f}" for spec, j in best.items()),
        *notes,
    ]
    return SuiteResult(
        name="table1", title="Table 1: phi1 and phi2 (Saha & Julius, ACC 2016)",
        markdown=pipe_table(header, lines), rows=rows,
        settings={"repeats": repeats, "time limit per solve (s)": f"{limit:g}",
                  "methods": ", ".join(s.label for s in specs), **options.executor_setting()},
        notes=notes,
    )
