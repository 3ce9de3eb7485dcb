"""Multi-agent teams (issue 16): bnb vs full on the seeded crossing / doorway / random family.

The cases, the checks and the table are :mod:`mtlmilp.bench.multiagent`'s (also behind
``mtlmilp bench multiagent``); this script picks a part of the grid.  Every plan is re-checked by
the monitor and its separation again with numpy; bnb and full are compared on the optimal cost
(relative 1e-6); the issue's targets (bnb, N = 40: 8 agents < 5 s, 16 agents < 30 s) are judged
at the end.  Say the machine's load (``uptime``) when you quote the numbers.

Run:  python3 benchmarks/bench_multiagent.py [--agents 2,4,8,16,32] [--N 20,40] [--families crossing,doorway,random]
                                             [--methods bnb,full,full-gurobi] [--time-limit 60] [--quick]
"""

from __future__ import annotations

import argparse
import os

from mtlmilp.bench.multiagent import (
    DEFAULT_LABELS, FAMILIES, MULTIAGENT_FULL, MULTIAGENT_QUICK, MULTIAGENT_QUICK_TIME_LIMIT, MULTIAGENT_TIME_LIMIT,
    make_case, run_multiagent, table, target_notes,
)
from mtlmilp.bench.runner import machine_summary


def _ints(text: str) -> tuple[int, ...]:
    return tuple(int(v) for v in text.split(",") if v.strip())


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--agents", type=_ints, default=None, help="team sizes (default 2,4,8,16,32; --quick 2,4,8,16)")
    ap.add_argument("--N", type=_ints, default=None, help="horizons in steps (default 20,40; --quick 40)")
    ap.add_argument("--families", default=",".join(FAMILIES))
    ap.add_argument("--methods", default=",".join(DEFAULT_LABELS))
    ap.add_argument("--time-limit", type=float, default=None, help="seconds per solve (default 60, --quick 20)")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--no-alone", action="store_true", help="skip the solves without the separation")
    args = ap.parse_args(argv)
    grid = MULTIAGENT_QUICK if args.quick else MULTIAGENT_FULL
    limit = args.time_limit or (MULTIAGENT_QUICK_TIME_LIMIT if args.quick else MULTIAGENT_TIME_LIMIT)
    families = [f.strip() for f in args.families.split(",") if f.strip()]
    labels = [m.strip() for m in args.methods.split(",") if m.strip()]
    cases = [make_case(f, n, N, args.seed) for N in (args.N or grid["Ns"]) for n in (args.agents or grid["agents"])
             for f in families]
    print(f"machine: {machine_summary()}; load average {', '.join(f'{v:.2f}' for v in os.getloadavg())}")
    print(f"time limit per solve {limit:g} s, methods {', '.join(labels)}\n", flush=True)

    def show(row):
        cells = ", ".join(f"{lab} {r['status']}" + ("" if r["time"] is None else f" {r['time']:.2f} s")
                          for lab, r in row["results"].items())
        print(f"  {row['case']}: {cells}", flush=True)

    rows = run_multiagent(cases, labels, time_limit=limit, progress=show, alone=not args.no_alone)
    shown = [lab for lab in labels if rows and lab in rows[0]["results"]]
    print()
    print(table(rows, shown, limit))
    for note in target_notes(rows, limit):
        print(f"\n{note}")
    print(f"\nload average at the end {', '.join(f'{v:.2f}' for v in os.getloadavg())}")


if __name__ == "__main__":
    main()
