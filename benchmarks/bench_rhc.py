"""Receding-horizon per-step latency of critical, bnb and full, side by side (issue 6).

Run:  python benchmarks/bench_rhc.py [--budget S] [--repeats K]

Per scenario and method: median, p95 and max of the per-step decision time (solve, or the
check of a kept plan), the total over the run (the paper's Table 1 "RHC time": 10.02 s for
phi1/phi2 there, which is the wall time of 20 real-time steps of 0.5 s; ours is compute only),
steps over budget (after step 0, which is planned before the start), and the executed robustness.
Target: p95 of the default method (bnb) <= dt / 5 = 0.1 s.
"""

import argparse

from mtlmilp.bench.rhc import format_rows, run_rhc_latency
from mtlmilp.control import default_method

if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--budget", type=float, default=None, help="seconds per step (default dt)")
    ap.add_argument("--repeats", type=int, default=1)
    args = ap.parse_args()
    rows = run_rhc_latency(budget=args.budget, repeats=args.repeats)
    print(format_rows(rows))
    d = default_method()
    for r in rows:
        if r["method"] == d and r["scenario"] == "m3pi_dynamic":
            ok = r["p95_s"] <= r["dt"] / 5
            print(f"default method {d} on m3pi_dynamic: p95 {r['p95_s'] * 1e3:.2f} ms vs target {r['dt'] / 5 * 1e3:.0f} ms: "
                  f"{'met' if ok else 'NOT met'}")
