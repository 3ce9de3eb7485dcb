"""What the guarantee between samples costs: sample mode vs ``continuous_time=True``, side by side.

For each case, ``bnb`` (and optionally ``full``) is run in both modes, alternating, ``--repeats``
times; the table gives the median CPU seconds of the solving process (wall seconds beside them),
the CPU ratio, the optimal costs and their ratio, and the dense-time robustness of each plan
(``robustness_continuous``; negative = the path enters an obstacle between samples).  Issue 24's
targets: <= 3x the sampled CPU time for ``bnb`` on the 4-obstacle N = 40 cases (``four_obstacles``,
``corridor4``) and <= 1.10x the sampled cost on phi1, phi2 and the corner cases.

Run::

    python benchmarks/bench_continuous.py --repeats 3
    python benchmarks/bench_continuous.py --cases four_obstacles --methods bnb,full --repeats 5
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import statistics
import sys
import time

import numpy as np

import mtlmilp
from mtlmilp import Polytope, Problem
from mtlmilp.scenarios import load_scenario
from mtlmilp.systems import double_integrator


def four_obstacles() -> Problem:
    """Planar double integrator, dt = 0.5 s, N = 40 (20 s): four box obstacles between start and goal."""
    sysm = double_integrator(2, 0.5, position_bounds=(0, 10), velocity_bounds=1.0, input_bounds=0.5)
    regions = {
        "o1": Polytope.box([2.0, 1.0], [3.5, 4.5]),
        "o2": Polytope.box([4.5, 3.5], [6.0, 7.0]),
        "o3": Polytope.box([6.5, 0.5], [8.0, 4.0]),
        "o4": Polytope.box([2.5, 6.0], [4.0, 9.0]),
        "goal": Polytope.box([8.0, 7.5], [9.5, 9.0]),
    }
    text = "G !o1 & G !o2 & G !o3 & G !o4 & F[15,20] G[0,2] goal"
    return Problem.create(sysm, [0.5, 0.5, 0, 0], text, regions, rho_d=0.1, horizon=22.0, name="four_obstacles")


def corridor4() -> Problem:
    """Four obstacles, N = 40: two of them leave a corridor exactly 2 rho_d wide at x = 3.5 (issue 24's false
    infeasible: the global margin closed it for a plan that does not accelerate across it)."""
    sysm = double_integrator(2, 0.5, position_bounds=(0, 10), velocity_bounds=1.0, input_bounds=0.5)
    rho = 0.1
    regions = {
        "o1": Polytope.box([0.5, 3.0], [3.5 - rho, 6.0]),
        "o2": Polytope.box([3.5 + rho, 3.0], [9.5, 6.0]),
        "o3": Polytope.box([5.0, 0.5], [8.0, 2.0]),
        "o4": Polytope.box([0.5, 7.0], [2.5, 9.5]),
        "goal": Polytope.box([3.0, 8.0], [4.5, 9.5]),
    }
    text = "G !o1 & G !o2 & G !o3 & G !o4 & F[14,18] G[0,2] goal"
    return Problem.create(sysm, [3.5, 0.5, 0, 0], text, regions, rho_d=rho, horizon=20.0, name="corridor4")


def scenario(name: str):
    return lambda: load_scenario(name).problem


CASES = {
    "four_obstacles": four_obstacles,
    "corridor4": corridor4,
    "phi1": scenario("phi1"),
    "phi2": scenario("phi2"),
    "stlpy_reach_avoid": scenario("stlpy_reach_avoid"),
    "m3pi_static": scenario("m3pi_static"),
}


def run(problem, method, time_limit):
    """``(CPU s, wall s, result)`` of one solve."""
    c0, t0 = time.process_time(), time.perf_counter()
    r = mtlmilp.solve(problem, method, time_limit=time_limit)
    return time.process_time() - c0, time.perf_counter() - t0, r


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--cases", default=",".join(CASES), help=f"comma-separated ({', '.join(CASES)})")
    ap.add_argument("--methods", default="bnb", help="comma-separated methods (bnb, full, critical)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--time-limit", type=float, default=300.0)
    args = ap.parse_args(argv)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"load average at start: {load:.2f} (2 cores shared)")
    print("| case | method | sample CPU s (wall) | continuous CPU s (wall) | CPU ratio | sample cost | continuous cost "
          "| cost ratio | sample rho_cont | continuous rho_cont |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for name in args.cases.split(","):
        base = CASES[name]()
        cont = dataclasses.replace(base, continuous_time=True)
        for method in args.methods.split(","):
            times: dict[bool, list] = {False: [], True: []}
            walls: dict[bool, list] = {False: [], True: []}
            last = {}
            for _ in range(args.repeats):
                for flag, P in ((False, base), (True, cont)):
                    cpu, wall, r = run(P, method, args.time_limit)
                    times[flag].append(cpu)
                    walls[flag].append(wall)
                    last[flag] = r
            ts, tc = statistics.median(times[False]), statistics.median(times[True])
            ws, wc = statistics.median(walls[False]), statistics.median(walls[True])
            cs, cc = last[False].cost, last[True].cost

            def fmt(v, spec=".4g"):
                return "-" if v is None else format(v, spec)

            ratio_c = None if cs in (None, 0) or cc is None else cc / cs
            print(f"| {name} | {method} | {ts:.3f} ({ws:.3f}) | {tc:.3f} ({wc:.3f}) | {tc / ts:.2f} | {fmt(cs)} | {fmt(cc)} | "
                  f"{fmt(ratio_c, '.3f')} | {fmt(last[False].robustness_continuous)} | "
                  f"{fmt(last[True].robustness_continuous)} |", flush=True)
            for flag in (False, True):
                if not last[flag].ok:
                    print(f"  ({name}, {method}, continuous={flag}: {last[flag].status}: {last[flag].message})")
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"load average at end: {load:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
