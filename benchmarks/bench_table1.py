"""The paper's Table 1 (phi1, phi2): encode and open-loop time of full (BluSTL / Boolean), critical, bnb.

Mean ± standard deviation over ``--repeats`` runs, all methods side by side
in one process, printed as a Markdown table with the cost of each.  The
method labels are the benchmarks' shared ones (:mod:`mtlmilp.bench.methods`).  The core is
:func:`mtlmilp.bench.table1.table1_rows` (also behind ``mtlmilp bench``).

Run:  python3 benchmarks/bench_table1.py [--repeats 10] [--solver highs] [--methods full-rob,full,critical,bnb]
"""

from __future__ import annotations

import argparse

from mtlmilp.bench.table1 import (
    DEFAULT_LABELS, Table1Method, available_methods, machine_summary, markdown_table, table1_rows,
)
from mtlmilp.solvers.registry import bench_label


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=10)
    ap.add_argument("--solver", default="highs", choices=("highs", "gurobi"))
    ap.add_argument("--methods", default=",".join(DEFAULT_LABELS),
                    help=f"comma-separated subset of {', '.join(DEFAULT_LABELS)}")
    ap.add_argument("--time-limit", type=float, default=None, help="seconds per run")
    args = ap.parse_args(argv)
    labels = [bench_label(k.strip()) for k in args.methods.split(",") if k.strip()]
    wanted = [Table1Method(b.title, b.method, b.encoding) for b in labels]
    methods = available_methods(wanted)
    skipped = [m.label for m in wanted if m not in methods]
    print(f"machine: {machine_summary()}")
    print(f"solver: {args.solver}, threads 1, repeats {args.repeats}" +
          (f"; skipped (module missing): {', '.join(skipped)}" if skipped else ""))
    print()
    rows = table1_rows(args.repeats, methods, solver=args.solver, time_limit=args.time_limit)
    print(markdown_table(rows))
    notes = {r["message"] for r in rows if r["message"]}
    for note in sorted(notes):
        print(f"\nnote: {note}")


if __name__ == "__main__":
    main()
