"""The infeasible-root family (issue 17): every method on small infeasible problems, side by side.

The cases are :func:`mtlmilp.bench.infeasible.infeasible_cases` (an obstacle inside the goal, two
obstacles covering it, a wall too long to go round, a deadline too early).  Each method solves each
case ``--repeats`` times in this one process; the table has the median wall time, the status and
``time / time(bnb)``.  ``bnb-nolearn`` is bnb without conflict learning (``learning=False``).

    python benchmarks/bench_infeasible.py
    python benchmarks/bench_infeasible.py --methods bnb full auto --repeats 3 --time-limit 60
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time

import mtlmilp
from mtlmilp.bench.infeasible import infeasible_cases
from mtlmilp.solvers.registry import solver_installed

#: label -> (method, keyword arguments of mtlmilp.solve)
METHODS = {
    "bnb": ("bnb", {}),
    "bnb-nolearn": ("bnb", {"learning": False}),
    "auto": ("auto", {}),
    "full": ("full", {}),
    "full-gurobi": ("full", {"solver": "gurobi"}),
}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--methods", nargs="+", default=["bnb", "bnb-nolearn", "auto", "full", "full-gurobi"],
                    choices=list(METHODS))
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--time-limit", type=float, default=60.0, help="seconds per solve (default 60)")
    args = ap.parse_args(argv)
    labels = [m for m in args.methods if m != "full-gurobi" or solver_installed("gurobi")]
    cases = infeasible_cases()
    rows = []
    for case in cases:
        row = {"case": case.name}
        for label in labels:
            method, kw = METHODS[label]
            times, status = [], None
            for _ in range(args.repeats):
                t0 = time.perf_counter()
                try:
                    res = mtlmilp.solve(case.problem, method, time_limit=args.time_limit, **kw)
                    status = res.status.value
                except mtlmilp.MtlMilpError as exc:  # e.g. Gurobi's size-limited licence
                    status = type(exc).__name__
                times.append(time.perf_counter() - t0)
            row[label] = (statistics.median(times), status)
        rows.append(row)
        print(f"  {case.name}: " + ", ".join(f"{k} {v[1]} {v[0]:.2f}s" for k, v in row.items() if k != "case"),
              file=sys.stderr, flush=True)
    head = ["case"] + [f"{m} (s)" for m in labels] + [f"{m}/bnb" for m in labels if m != "bnb" and "bnb" in labels]
    print(f"Median of {args.repeats} wall-clock seconds per solve, time limit {args.time_limit:g} s "
          "(a status other than infeasible is named).\n")
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    for row in rows:
        cells = [row["case"]]
        for m in labels:
            t, st = row[m]
            cells.append(f"{t:.3f}" + ("" if st == "infeasible" else f" ({st})"))
        if "bnb" in labels:
            cells += [f"{row[m][0] / row['bnb'][0]:.1f}" for m in labels if m != "bnb"]
        print("| " + " | ".join(cells) + " |")
    for m in labels:
        ts = [row[m][0] for row in rows]
        ok = sum(row[m][1] == "infeasible" for row in rows)
        print(f"\n- {m}: {ok}/{len(rows)} proven infeasible, median {statistics.median(ts):.3f} s, "
              f"max {max(ts):.3f} s, under 1 s: {sum(t < 1.0 for t in ts)}/{len(rows)}", end="")
    print()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
