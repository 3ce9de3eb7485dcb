"""Peak memory of ``bnb`` against the full MILP on HiGHS, each solve alone in a fresh process.

For phi1, phi2, cases of the seeded scaling family (:mod:`mtlmilp.bench.scaling`, ``KIND-N-OBSTACLES``)
and bundled scenarios (``stlpy_door_puzzle``, ...), every method
solves in its own child process; the child reports its peak resident set size (``ru_maxrss``), the
resident size after the imports and before the solve (the baseline both methods share), and the status,
nodes and time of the solve.  The cases run one after the other, the methods of a case side by side.

Run:  python3 benchmarks/bench_memory.py [--time-limit 60] [--cases phi1 phi2 reach-40-4 eventually-60-4]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys

CHILD = r"""
import json, resource, sys, time
case, label, limit = sys.argv[1], sys.argv[2], float(sys.argv[3])
sys.path.insert(0, sys.argv[4])
import numpy as np
import mtlmilp
from mtlmilp.bench.scaling import METHODS, make_case
from bench_bnb import paper_cases
if case in ("phi1", "phi2"):
    problem = {c.name: c.problem for c in paper_cases()}[case]
elif case.count("-") == 2:
    kind, N, n = case.split("-")
    problem = make_case(0, int(N), int(n), kind).problem
else:  # a bundled scenario or a scenario file
    from mtlmilp.scenarios import load_scenario
    problem = load_scenario(case).problem
method, kwargs = METHODS[label]
with open("/proc/self/status") as fh:
    before = next(int(l.split()[1]) for l in fh if l.startswith("VmRSS"))
t0 = time.perf_counter()
r = mtlmilp.solve(problem, method=method, time_limit=limit, **kwargs)
wall = time.perf_counter() - t0
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
print(json.dumps({"peak_kb": peak, "before_kb": before, "status": r.status.value, "nodes": r.counts.nodes,
                  "cost": r.cost, "wall_s": wall}))
"""


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--time-limit", type=float, default=60.0)
    ap.add_argument("--cases", nargs="+",
                    default=["phi1", "phi2", "reach-40-4", "eventually-40-4", "eventually-60-4", "reach-80-8"])
    ap.add_argument("--methods", nargs="+", default=["bnb", "full"])
    args = ap.parse_args(argv)
    here = os.path.dirname(os.path.abspath(__file__))
    print(f"load average: {' '.join(f'{x:.2f}' for x in os.getloadavg())}; one fresh process per solve; "
          f"{args.time_limit:g} s per solve")
    print("| case | " + " | ".join(f"{m} peak MB (solve only) | {m} status, nodes, s" for m in args.methods) +
          " | bnb / full peak |")
    print("|---|" + "---|---|" * len(args.methods) + "---|")
    for case in args.cases:
        cells, peaks = [], {}
        for label in args.methods:
            out = subprocess.run([sys.executable, "-c", CHILD, case, label, str(args.time_limit), here],
                                 capture_output=True, text=True)
            if out.returncode != 0:
                cells += ["error", out.stderr.strip().splitlines()[-1][:60] if out.stderr.strip() else "?"]
                continue
            rec = json.loads(out.stdout.strip().splitlines()[-1])
            peaks[label] = rec["peak_kb"] / 1024
            cells += [f"{rec['peak_kb'] / 1024:.0f} ({(rec['peak_kb'] - rec['before_kb']) / 1024:+.0f})",
                      f"{rec['status']}, {rec['nodes']}, {rec['wall_s']:.2f}"]
        ratio = f"{peaks['bnb'] / peaks['full']:.2f}" if "bnb" in peaks and "full" in peaks else "-"
        print(f"| {case} | " + " | ".join(cells) + f" | {ratio} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
