"""The full MILP (``method="full"``) on phi1 and phi2, Boolean vs BluSTL robustness encoding.

For each scenario and encoding: the median over repeats of the model assembly time
(``build_full_model``: dynamics, cost, formula rows, CSC matrices), of the HiGHS
solve time and of the whole ``mtlmilp.solve`` call, and the model sizes (binaries,
rows, columns, nonzeros) and optimal cost.  Target: assembly for N = 20 well under 10 ms.
``--profile`` prints the top of a cProfile of the assembly.

Run:  python3 benchmarks/bench_full.py [--repeats 5] [--scenarios phi1 phi2] [--profile]
"""

from __future__ import annotations

import argparse
import cProfile
import platform
import pstats
import statistics
import sys
import time

import highspy

import mtlmilp
from mtlmilp.scenarios import load_scenario
from mtlmilp.solvers.full import ENCODINGS, build_full_model


def median_time(fn, repeats: int) -> tuple[float, float, object]:
    """Median and minimum seconds of ``fn()`` (the minimum is the least disturbed by other load)."""
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), min(times), out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--scenarios", nargs="+", default=["phi1", "phi2"])
    ap.add_argument("--profile", action="store_true", help="cProfile the assembly of each model")
    args = ap.parse_args(argv)

    print(f"mtlmilp {mtlmilp.__version__}, highspy {getattr(highspy, '__version__', '?')}, "
          f"Python {platform.python_version()}, {platform.machine()}; solve: medians of {args.repeats}, "
          f"encode: medians of {max(5 * args.repeats, 25)}")
    head = (f"{'scenario':<12} {'encoding':<11} {'N':>3} {'encode ms':>9} {'(min)':>6} {'solve ms':>9} {'total ms':>9} "
            f"{'binaries':>8} {'rows':>5} {'cols':>5} {'nnz':>6} {'cost':>10} {'status':>8}")
    print(head)
    print("-" * len(head))
    worst_encode = 0.0
    for name in args.scenarios:
        problem = load_scenario(name).problem
        for encoding in ENCODINGS:
            build_full_model(problem, encoding)  # warm imports and caches
            t_enc, t_enc_min, (model, _) = median_time(lambda: build_full_model(problem, encoding), max(5 * args.repeats, 25))
            solves = [mtlmilp.solve(problem, "full", encoding=encoding) for _ in range(args.repeats)]
            t_solve = statistics.median(r.timings.solve_s for r in solves)
            t_total = statistics.median(r.timings.total_s for r in solves)
            r = solves[0]
            nnz = getattr(model, "nnz", None)
            if nnz is None:
                A = getattr(model, "A", None)
                nnz = A.nnz if A is not None and hasattr(A, "nnz") else -1
            worst_encode = max(worst_encode, t_enc)
            print(f"{name:<12} {encoding:<11} {problem.horizon_steps:>3} {t_enc * 1e3:>9.2f} {t_enc_min * 1e3:>6.2f} {t_solve * 1e3:>9.1f} "
                  f"{t_total * 1e3:>9.1f} {model.n_binaries:>8} {model.n_rows:>5} {model.n_cols:>5} {nnz:>6} "
                  f"{r.cost:>10.6g} {str(r.status):>8}")
            if args.profile:
                prof = cProfile.Profile()
                prof.enable()
                for _ in range(50):
                    build_full_model(problem, encoding)
                prof.disable()
                pstats.Stats(prof, stream=sys.stdout).sort_stats("cumulative").print_stats(15)
    verdict = "ok" if worst_encode < 0.010 else "ABOVE TARGET"
    print(f"\nslowest assembly: {worst_encode * 1e3:.2f} ms (target: well under 10 ms) -> {verdict}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
