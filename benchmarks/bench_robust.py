"""Robust synthesis against the nominal solve (issue 25's speed target).

Run:  python benchmarks/bench_robust.py [--repeats 3] [--policy affine] [--radius 0.05]

A planar double integrator (dt = 0.5 s, |u| <= 1, |v| <= 2), N = 18 steps, two obstacles and a goal
(``G !obs1 & G !obs2 & F[0,9] goal``, rho_d = 0.1), a velocity disturbance of each axis in
``[-radius, radius]`` (E = [0; I], q = 2).  Nominal (method full) and robust (full, the policy class
given) are run interleaved, ``repeats`` times each; the CPU seconds of each solve
(``time.process_time``) and the wall seconds are reported with their medians and the ratio.

Target: the robust median CPU within 10x the nominal one (affine feedback).
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from dataclasses import replace

from mtlmilp import Disturbance, Problem, double_integrator, solve
from mtlmilp.geometry import Polytope


def case(radius: float, policy: str) -> Problem:
    s = double_integrator(2, dt=0.5, position_bounds=(-1, 11), velocity_bounds=(-2, 2), input_bounds=(-1, 1))
    regions = {"goal": Polytope.box([8, 8], [10, 10]), "obs1": Polytope.box([2, 1], [4, 5]),
               "obs2": Polytope.box([5, 4], [7, 9])}
    d = Disturbance([[0, 0], [0, 0], [1, 0], [0, 1]], [-radius, -radius], [radius, radius])
    return Problem.create(s, [0, 0, 0, 0], "G !obs1 & G !obs2 & F[0,9] goal", regions, rho_d=0.1, horizon=9.0,
                          disturbance=d, robust=True, policy=policy, name="two_obstacles_N18")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--policy", default="affine", choices=("affine", "open-loop"))
    ap.add_argument("--radius", type=float, default=0.05)
    args = ap.parse_args()
    robust = case(args.radius, args.policy)
    nominal = replace(robust, robust=False)
    rows: dict[str, list[tuple[float, float]]] = {"nominal": [], "robust": []}
    for _ in range(args.repeats):
        for label, problem in (("nominal", nominal), ("robust", robust)):
            c0, w0 = time.process_time(), time.perf_counter()
            res = solve(problem, "full")
            cpu, wall = time.process_time() - c0, time.perf_counter() - w0
            rows[label].append((cpu, wall))
            extra = "" if res.robust is None else (f" worst={res.robust.worst_robustness:.6g} "
                                                   f"certified={res.robust.certified} rounds={res.robust.rounds}")
            print(f"{label:8s} {res.status.value:10s} J={res.cost if res.cost is None else round(res.cost, 6)} "
                  f"cpu={cpu:.3f}s wall={wall:.3f}s rows={res.counts.rows} cols={res.counts.columns} "
                  f"binaries={res.counts.binaries} nodes={res.counts.nodes}{extra}")
    med = {k: (statistics.median(c for c, _ in v), statistics.median(w for _, w in v)) for k, v in rows.items()}
    ratio = med["robust"][0] / med["nominal"][0]
    print(f"median CPU: nominal {med['nominal'][0]:.3f} s (wall {med['nominal'][1]:.3f}), robust {args.policy} "
          f"{med['robust'][0]:.3f} s (wall {med['robust'][1]:.3f}); ratio {ratio:.2f}x "
          f"({'met' if ratio <= 10 else 'missed'}: target <= 10x); load {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
