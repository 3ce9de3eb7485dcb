"""Teams (issue 16): bnb (independence detection over the separation pairs) vs full, side by side.

The instance family ``lanes(n, N, gap)``: ``n / 2`` horizontal lanes ``gap`` apart; in each lane two robots
(planar double integrators, dt = 0.5 s, |u| <= 1, |v| <= 2) swap ends head-on (``F[0,T-1] G[0,1]`` their
goal box at the other end), with ``separation = 1`` for every pair.  ``gap = 5``: lanes far apart (the
pairs across lanes never come close); ``gap = 1.5``: neighbouring lanes interact too.  Per case and method:
status, time (median of ``--repeat`` runs), nodes, the optimal cost, and for bnb the groups it ended with.
Gurobi (pip licence: at most 2000 variables and rows) runs only where the full model fits.

Run::

    python benchmarks/bench_team.py --agents 2 4 8 --steps 20 40 --gap 5 --time-limit 60
    python benchmarks/bench_team.py --agents 2 4 --steps 20 --gap 1.5 --methods bnb bnb-stack full
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

from mtlmilp import Polytope, Problem, double_integrator, solve
from mtlmilp.team import Agent


def lanes(n: int, N: int = 20, gap: float = 5.0, dt: float = 0.5, separation: float = 1.0) -> Problem:
    """``n`` robots (even) in ``n / 2`` lanes ``gap`` apart, each pair swapping ends of its lane."""
    pairs = n // 2
    height = gap * pairs + 2
    robot = double_integrator(2, dt=dt, position_bounds=([0, 0], [10, height]), velocity_bounds=2.0,
                              input_bounds=1.0)
    agents, regions = [], {}
    T = N * dt
    for i in range(pairs):
        yc = gap * i + 1.75
        regions[f"w{i}"] = Polytope.box([0.5, yc - 0.75], [2.0, yc + 0.75])
        regions[f"e{i}"] = Polytope.box([8.0, yc - 0.75], [9.5, yc + 0.75])
        agents.append(Agent(f"a{i}", [1.0, yc, 0, 0], formula=f"F[0,{T - 1:g}] G[0,1] e{i}"))
        agents.append(Agent(f"b{i}", [9.0, yc, 0, 0], formula=f"F[0,{T - 1:g}] G[0,1] w{i}"))
    return Problem.multi_agent(agents, regions, separation=separation, system=robot, horizon=T,
                               name=f"lanes{n}_N{N}_gap{gap:g}")


METHODS = {
    "bnb": dict(method="bnb"),
    "bnb-stack": dict(method="bnb", decompose=False),
    "full": dict(method="full"),
    "full-gurobi": dict(method="full", solver="gurobi"),
}


def run(problem: Problem, label: str, time_limit: float, repeat: int):
    times, last = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        last = solve(problem, time_limit=time_limit, **METHODS[label])
        times.append(time.perf_counter() - t0)
        if not last.status.proven:
            break
    return statistics.median(times), last


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--agents", type=int, nargs="+", default=[2, 4, 8])
    ap.add_argument("--steps", type=int, nargs="+", default=[20, 40])
    ap.add_argument("--gap", type=float, default=5.0)
    ap.add_argument("--methods", nargs="+", default=["bnb", "full", "full-gurobi"], choices=sorted(METHODS))
    ap.add_argument("--time-limit", type=float, default=60.0)
    ap.add_argument("--repeat", type=int, default=1)
    args = ap.parse_args()
    print(f"# load {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores; time limit {args.time_limit:g} s")
    print(f"{'case':<22} {'method':<12} {'status':<11} {'time s':>8} {'nodes':>7} {'cost':>10}  notes")
    for n in args.agents:
        for N in args.steps:
            problem = lanes(n, N, args.gap)
            for label in args.methods:
                try:
                    seconds, r = run(problem, label, args.time_limit, args.repeat)
                except Exception as exc:  # noqa: BLE001 - e.g. the Gurobi licence's size limit
                    print(f"{problem.name:<22} {label:<12} {'skipped':<11} {'':>8} {'':>7} {'':>10}  {exc}"[:160])
                    continue
                notes = ""
                if "groups" in r.extra_stats:
                    notes = (f"groups {r.extra_stats['groups']:.0f} (largest {r.extra_stats['largest_group']:.0f}), "
                             f"merges {r.extra_stats['merges']:.0f}")
                elif r.counts.binaries:
                    notes = f"{r.counts.binaries} binaries"
                cost = "" if r.cost is None else f"{r.cost:.6g}"
                print(f"{problem.name:<22} {label:<12} {r.status.value:<11} {seconds:>8.2f} {r.counts.nodes:>7} "
                      f"{cost:>10}  {notes}", flush=True)
    print(f"# load {os.getloadavg()[0]:.1f} at the end")


if __name__ == "__main__":
    main()
