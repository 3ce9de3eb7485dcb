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
    python benchmarks/bench_bnb.py --search --repeats 3 --time-limit 60  # issue 22: CPU s and nodes, L1 and
                                                                          # max_robustness, bnb vs full (HiGHS, Gurobi)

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


#: The disjunction-heavy stlpy cases of issue 22 (``--search``).
SEARCH_SCENARIOS = ("stlpy_door_puzzle", "stlpy_stepping_stones", "stlpy_multitarget", "stlpy_narrow_passage")


def _parse_variant(text: str):
    """``bnb`` or ``bnb:opt=value,opt=value`` (bnb options, e.g. ``bnb:relaxation=False``); ``full``, ``full-gurobi``."""
    import ast

    label, _, rest = text.partition(":")
    opts = {}
    for item in filter(None, rest.split(",")):
        k, _, v = item.partition("=")
        try:
            opts[k] = ast.literal_eval(v)
        except (ValueError, SyntaxError):
            opts[k] = v
    return text, label, opts


def search_bench(variants, scenarios, objectives, repeats: int, limit: float) -> list[dict]:
    """Every (scenario, objective) with every variant, interleaved (A, B, A, B), ``repeats`` times.

    Each run records the CPU seconds of the solve call (``time.process_time``; 1 solver thread, so
    the process's CPU is the solve's), its wall seconds, nodes, status and cost.
    """
    import time

    from mtlmilp import solve
    from mtlmilp.errors import SolverLicenseError
    from mtlmilp.scenarios import load_scenario

    runs = []
    parsed = [_parse_variant(v) for v in variants]
    for rep in range(repeats):
        for name in scenarios:
            base = load_scenario(name).problem
            for obj in objectives:
                p = base if obj == "l1" else base.with_objective(obj)
                for text, label, opts in parsed:
                    method = "full" if label.startswith("full") else label
                    solver = "gurobi" if label.endswith("-gurobi") else "highs"
                    c0, w0 = time.process_time(), time.perf_counter()
                    try:
                        r = solve(p, method=method, solver=solver, time_limit=limit, threads=1, **opts)
                        row = {"status": r.status.value, "nodes": r.counts.nodes, "cost": r.cost, "bound": r.bound}
                    except SolverLicenseError as exc:
                        row = {"status": "licence", "nodes": None, "cost": None, "bound": None,
                               "message": str(exc).splitlines()[0]}
                    row.update(case=name, objective=obj, variant=text, rep=rep,
                               cpu=time.process_time() - c0, wall=time.perf_counter() - w0)
                    runs.append(row)
                    print(f"  {name} {obj} {text}: {row['status']} cpu {row['cpu']:.2f} s wall {row['wall']:.2f} s "
                          f"nodes {row['nodes']} cost {row['cost']}", file=sys.stderr, flush=True)
    return runs


def search_table(runs, variants, limit: float) -> str:
    """Medians per (case, objective, variant): CPU s, wall s, nodes; ``x`` = CPU / CPU of the first variant."""
    cells: dict = {}
    for r in runs:
        cells.setdefault((r["case"], r["objective"]), {}).setdefault(r["variant"], []).append(r)
    head = ["case", "objective"]
    for v in variants:
        head += [f"{v} CPU s", f"{v} wall s", f"{v} nodes", f"{v} status"]
    head += [f"{v} / {variants[0]}" for v in variants[1:]]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for (case, obj), per in cells.items():
        row = [case.removeprefix("stlpy_"), obj]
        med = {}
        for v in variants:
            rs = per.get(v, [])
            if not rs or all(r["status"] == "licence" for r in rs):
                row += ["licence" if rs else "", "", "", rs[0]["status"] if rs else ""]
                continue
            cpu = float(np.median([r["cpu"] for r in rs]))
            med[v] = cpu
            nodes = [r["nodes"] for r in rs if r["nodes"] is not None]
            statuses = sorted({r["status"] for r in rs})
            row += [f"{cpu:.2f}", f"{np.median([r['wall'] for r in rs]):.2f}",
                    "" if not nodes else f"{int(np.median(nodes))}", "/".join(statuses)]
        for v in variants[1:]:
            row.append(f"{med[v] / med[variants[0]]:.2f}" if v in med and variants[0] in med and med[variants[0]] else "")
        lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines)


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
    ap.add_argument("--search", action="store_true",
                    help="issue 22: CPU seconds and nodes on the stlpy cases, L1 and max_robustness, --variants")
    ap.add_argument("--variants", nargs="+", default=["bnb", "full", "full-gurobi"],
                    help="--search: bnb, full, full-gurobi, or bnb:option=value,... (bnb options)")
    ap.add_argument("--scenarios", nargs="+", default=list(SEARCH_SCENARIOS), help="--search: bundled scenarios")
    ap.add_argument("--objectives", nargs="+", default=["l1", "max_robustness"], choices=["l1", "max_robustness"])
    ap.add_argument("--repeats", type=int, default=1, help="--search: interleaved repeats (medians reported)")
    args = ap.parse_args(argv)
    if args.search:
        import os

        limit = args.time_limit or 60.0
        runs = search_bench(args.variants, args.scenarios, args.objectives, args.repeats, limit)
        print(f"Per-solve time limit {limit:g} s, 1 thread, medians of {args.repeats}; CPU = process time of "
              f"the solve call; load average {' '.join(f'{x:.2f}' for x in os.getloadavg())}.\n")
        print(search_table(runs, args.variants, limit))
        for r in runs:
            if r.get("message"):
                print(f"\n{r['variant']} on {r['case']} {r['objective']}: {r['message']}")
                break
        return 0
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
