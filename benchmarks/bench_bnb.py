"""``bnb`` against ``full`` (HiGHS Boolean, HiGHS robustness, Gurobi) and ``critical``, side by side.

Runs the paper's phi1 and phi2 and the seeded scaling family of
:mod:`mtlmilp.bench.scaling` (N in {20, 40, 60, 80}, 1-8 obstacles,
reach-and-stay and eventually-stay), every method under the same per-solve
time limit, and prints a Markdown table of wall times, nodes, costs and
``time / time(bnb)``, then the issue-5 targets read from it.

    python benchmarks/bench_bnb.py                 # full family, 60 s per solve
    python benchmarks/bench_bnb.py --quick         # N in {20, 40}, 2 and 4 obstacles, 20 s per solve
    python benchmarks/bench_bnb.py --time-limit 30 --methods bnb full full-gurobi
    python benchmarks/bench_bnb.py --methods bnb full auto --extra      # + stlpy scenarios and the warehouse

Every method's column has its time to the first incumbent ("1st plan s"); an ``auto`` row says which
method of the portfolio won.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from mtlmilp import Polytope
from mtlmilp.bench.scaling import DEFAULT_LABELS, METHODS, ScalingCase, markdown_table, run_scaling, scaling_cases
from mtlmilp.problem import Problem
from mtlmilp.systems import double_integrator


def paper_cases() -> list[ScalingCase]:
    system = double_integrator(2, 0.5, position_bounds=(0, 10), velocity_bounds=(-2, 2), input_bounds=(-1, 1))
    regions = {"unsafe": Polytope.box([3.5, 2], [5.5, 6.5]), "goal": Polytope.box([7, 3], [9, 5])}
    out = []
    for name, f in [("phi1", "G !unsafe & G[8.5,10] goal"), ("phi2", "G !unsafe & F[5.5,7.5] G[0,1.5] goal")]:
        p = Problem.create(system, [0.5, 4, 0, 0], f, regions, rho_d=0.5, horizon=10, name=name)
        out.append(ScalingCase(name, 20, 1, name, 0, p))
    return out


#: Bundled scenarios run with --extra: disjunction-heavy formulas (issue 17).
EXTRA_SCENARIOS = ("stlpy_reach_avoid", "stlpy_either_or", "stlpy_narrow_passage", "stlpy_multitarget",
                   "stlpy_door_puzzle", "stlpy_stepping_stones", "warehouse")


def extra_cases() -> list[ScalingCase]:
    from mtlmilp.scenarios import load_scenario

    out = []
    for name in EXTRA_SCENARIOS:
        p = load_scenario(name).problem
        out.append(ScalingCase(name, p.horizon_steps, 0, "scenario", 0, p))
    return out


def targets(rows) -> list[str]:
    """The issue's targets, checked on the table's rows."""
    lines = []

    def t(row, lab):
        return {r["label"]: r for r in row["results"]}.get(lab)

    big = [r for r in rows if r["N"] >= 40 and r["obstacles"] >= 4 and r["kind"] in ("reach", "eventually")]
    ratios = []
    for row in big:
        b, f = t(row, "bnb"), t(row, "full")
        if b and f and b["time"] and f["time"]:
            ratios.append((f["time"] / b["time"], row["case"], f.get("timed_out", False)))
    if ratios:
        worst = min(ratios)
        ok = all(r >= 3 for r, _, _ in ratios)
        lines.append(f"- bnb >= 3x faster than full (HiGHS) for N >= 40, >= 4 obstacles: {'met' if ok else 'MISSED'}; "
                     f"worst {worst[0]:.1f}x on {worst[1]}, median {np.median([r for r, _, _ in ratios]):.1f}x")
    for row in rows:
        if row["kind"] in ("phi1", "phi2"):
            b, f = t(row, "bnb"), t(row, "full")
            if b and f and b["time"] and f["time"]:
                lines.append(f"- {row['case']}: bnb {b['time']:.2f} s vs full {f['time']:.2f} s "
                             f"({'met' if b['time'] <= f['time'] else 'MISSED'}, {f['time'] / b['time']:.1f}x)")
    # issue 17, anytime: a first verified plan within 1 s, or within 10 % of the time to optimal
    late = []
    for row in rows:
        b = t(row, "bnb")
        if b and b["status"] != "infeasible":  # no plan exists for an infeasible case
            first = b.get("first")
            allowed = max(1.0, 0.1 * b["time"]) if b["status"] == "optimal" and b["time"] else 1.0
            if first is None or first > allowed:
                late.append(f"{row['case']} ({'none' if first is None else f'{first:.2f} s'})")
    lines.append(f"- bnb's first plan within 1 s or 10 % of its time to optimal: "
                 f"{'met' if not late else 'MISSED on ' + ', '.join(late)}")
    # issue 17, portfolio: auto no slower than the better of bnb and full (plus its overhead)
    over = []
    for row in rows:
        a, b, f = t(row, "auto"), t(row, "bnb"), t(row, "full")
        if a and b and f and a["time"] and b["time"] and f["time"]:
            best = min(b["time"], f["time"])
            over.append((a["time"] - best, a["time"] / best, row["case"]))
    if over:
        worst = max(over)
        lines.append(f"- auto vs the better of bnb and full: worst {worst[0]:+.2f} s ({worst[1]:.2f}x) on {worst[2]}; "
                     f"median {np.median([o[0] for o in over]):+.3f} s")
    g = [row for row in rows if row["N"] == 40 and row["obstacles"] == 4 and row["kind"] in ("reach", "eventually")]
    for row in g:
        b, f = t(row, "bnb"), t(row, "full-gurobi")
        if b and f and b["time"] and f["time"]:
            lines.append(f"- {row['case']}: bnb {b['time']:.2f} s vs Gurobi {f['time']:.2f} s "
                         f"({'met' if b['time'] < f['time'] else 'MISSED'}, {f['time'] / b['time']:.1f}x)")
        elif b and f:
            lines.append(f"- {row['case']}: Gurobi {f['status']}")
    return lines


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="N in {20, 40}, 2 and 4 obstacles, 20 s per solve")
    ap.add_argument("--time-limit", type=float, default=None, help="seconds per solve (default 60, quick 20)")
    ap.add_argument("--methods", nargs="+", default=list(DEFAULT_LABELS), choices=list(METHODS))
    ap.add_argument("--seeds", type=int, nargs="+", default=[0])
    ap.add_argument("--N", type=int, nargs="+", default=None)
    ap.add_argument("--obstacles", type=int, nargs="+", default=None)
    ap.add_argument("--extra", action="store_true",
                    help="also the bundled scenarios where bnb's search is hardest: the stlpy suite and the warehouse")
    args = ap.parse_args(argv)
    limit = args.time_limit or (20.0 if args.quick else 60.0)
    Ns = args.N or ([20, 40] if args.quick else [20, 40, 60, 80])
    obs = args.obstacles or ([2, 4] if args.quick else [1, 2, 4, 8])
    cases = paper_cases() + scaling_cases(Ns, obs, seeds=tuple(args.seeds))
    if args.extra:
        cases += extra_cases()

    def progress(row):
        print(f"  {row['case']}: " + ", ".join(
            f"{r['label']} {r['status']} " + ("" if r["time"] is None else f"{r['time']:.2f}s") for r in row["results"]),
            file=sys.stderr, flush=True)

    rows = run_scaling(cases, labels=args.methods, time_limit=limit, progress=progress)
    print(f"Per-solve time limit {limit:g} s; times are wall-clock seconds (">" = stopped by the limit); "
          "x/bnb = time(x) / time(bnb).\n")
    print(markdown_table(rows, limit))
    print("\nTargets (issue 5):")
    print("\n".join(targets(rows)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
