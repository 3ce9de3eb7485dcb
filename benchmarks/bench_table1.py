"""The paper's Table 1 (phi1, phi2): encode and open-loop time of full (BluSTL / Boolean), critical, bnb.

Mean ± standard deviation over ``--repeats`` runs, all methods side by side
in one process, printed as a Markdown table with the cost of each; ``bnb``
is skipped when :mod:`mtlmilp.solvers.bnb` does not import.  The core is
:func:`mtlmilp.bench.table1.table1_rows` (also behind ``mtlmilp bench``).

Run:  python3 benchmarks/bench_table1.py [--repeats 10] [--solver highs] [--methods full-robustness,full,critical,bnb]
"""

from __future__ import annotations

import argparse

from mtlmilp.bench.table1 import DEFAULT_METHODS, available_methods, machine_summary, markdown_table, table1_rows

KEYS = {"full-robustness": 0, "full": 1, "critical": 2, "bnb": 3}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=10)
    ap.add_argument("--solver", default="highs", choices=("highs", "gurobi"))
    ap.add_argument("--methods", default=",".join(KEYS), help=f"comma-separated subset of {', '.join(KEYS)}")
    ap.add_argument("--time-limit", type=float, default=None, help="seconds per run")
    args = ap.parse_args(argv)
    wanted = [DEFAULT_METHODS[KEYS[k.strip()]] for k in args.methods.split(",") if k.strip()]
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
