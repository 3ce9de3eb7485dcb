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

import importlib
import statistics
from dataclasses import dataclass
from typing import Iterable, Sequence

from ..errors import MtlMilpError
from ..geometry import Polytope
from ..problem import Problem
from ..solvers.api import solve
from ..systems import double_integrator
from .runner import machine_summary, mean_std

__all__ = ["TABLE1_FORMULAS", "Table1Method", "DEFAULT_METHODS", "available_methods", "paper_problem",
           "table1_rows", "markdown_table", "machine_summary"]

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


DEFAULT_METHODS = (
    Table1Method("full (robustness = BluSTL)", "full", "robustness"),
    Table1Method("full (boolean)", "full", "boolean"),
    Table1Method("critical (Algorithm 1)", "critical", "boolean"),
    Table1Method("bnb", "bnb", "boolean"),
)


def available_methods(methods: Iterable[Table1Method] = DEFAULT_METHODS) -> list[Table1Method]:
    """``methods`` without those whose solver module does not import (``bnb`` may be missing)."""
    from ..solvers.api import METHODS

    out = []
    for m in methods:
        module = METHODS.get(m.method, "").split(":")[0]
        try:
            importlib.import_module(module)
        except ImportError:
            continue
        out.append(m)
    return out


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
    rows = []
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
