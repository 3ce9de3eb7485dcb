"""Per-step latency of the receding-horizon controller, per method, on bundled scenarios.

``run_rhc_latency()`` runs Algorithm 2 over each scenario with each available method and
returns rows with the per-step decision time (median, p95, max), the run's total (the
paper's Table 1 "RHC time" column, which there is the sum over the N steps), the steps
that re-planned, fell back or were kept, and the executed robustness.
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING

from ..solvers.registry import method_names

SCENARIOS = ("m3pi_dynamic", "phi1", "phi2")
#: Every synthesis method (the registry's).
METHODS = method_names()

if TYPE_CHECKING:
    from ..control.rhc import StepStatus


def run_rhc_latency(scenarios=SCENARIOS, methods=METHODS, *, budget: float | None = None, repeats: int = 1,
                    budget_by_method: dict | None = None) -> list[dict]:
    from ..control import available_methods, controller_for_scenario
    from ..scenarios import load_scenario

    avail = available_methods()
    rows = []
    for name in scenarios:
        sc = load_scenario(name)
        for method in methods:
            if method not in avail:
                continue
            b = (budget_by_method or {}).get(method, budget)
            for rep in range(repeats):
                t0 = time.perf_counter()
                r = controller_for_scenario(sc, method=method, budget=b).run()
                wall = time.perf_counter() - t0
                lat = r.latency()
                counts: dict[StepStatus, int] = {}
                for s in r.steps:
                    counts[s.status] = counts.get(s.status, 0) + 1
                rows.append({"scenario": name, "method": method, "repeat": rep, "budget_s": r.budget_s,
                             "dt": r.dt, "steps": len(r.steps), **lat, "wall_s": wall,
                             "status": r.status, "robustness": r.robustness, "counts": counts,
                             "over_budget": sum(s.over_budget for s in r.steps[1:])})
    return rows


def format_rows(rows) -> str:
    # the status column is as wide as its longest verdict (satisfied_below_margin is 22 characters)
    width = max([len("satisfied"), *(len(str(r["status"])) for r in rows)]) + 1
    head = (f"{'scenario':<14}{'method':<10}{'budget':>7}{'median ms':>11}{'p95 ms':>9}{'max ms':>9}"
            f"{'RHC total s':>12}{'over':>6}  {'status':<{width}}{'rho':>8}  steps")
    lines = [head]
    for r in rows:
        c = ", ".join(f"{k} {v}" for k, v in sorted(r["counts"].items()))
        lines.append(f"{r['scenario']:<14}{r['method']:<10}{r['budget_s']:>7.3g}{r['median_s'] * 1e3:>11.2f}"
                     f"{r['p95_s'] * 1e3:>9.2f}{r['max_s'] * 1e3:>9.1f}{r['total_s']:>12.3f}{r['over_budget']:>6}"
                     f"  {str(r['status']):<{width}}{r['robustness']:>8.3g}  {c}")
    return "\n".join(lines)
