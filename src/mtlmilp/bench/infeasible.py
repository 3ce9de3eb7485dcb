"""Small infeasible problems that the full MILP proves at its root (issue 17): the infeasible-root family.

Each case is the planar double integrator of :mod:`mtlmilp.bench.scaling` (its seeded obstacle
fields, ``rho_d = 0.3``, ``N = 20``), made infeasible by a combination that no single atom shows
(so :mod:`mtlmilp.diagnose` finds no cheap cause):

* ``core``: an obstacle ``core`` of side 1 at the goal's centre; the goal (side 2) shrunk by
  ``rho_d`` is inside ``core`` bloated by ``rho_d``, so "in the goal" and "out of ``core``" never hold
  at one step;  ``F``: ``G (!o_i & !core) & F[0,T] goal``; ``FG``: ``... & F[T/2,T-1.5] G[0,1.5] goal``;
* ``cover2``: the same with two obstacles (the goal's left and right halves, each a little smaller),
  whose bloated union covers the shrunk goal while neither covers it alone;
* ``late``: a wall across the field with its gap at the far side: the goal is reachable by the
  deadline along a straight line (interval reachability allows it), not around the wall;
* ``early``: the goal must be reached and kept from a time no trajectory can get there by.

:func:`infeasible_cases` returns them by name; ``benchmarks/bench_infeasible.py`` times every
method on them side by side, and the tests prove each one infeasible.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..geometry import Polytope
from ..problem import Problem
from .scaling import RHO_D, make_case

__all__ = ["InfeasibleCase", "infeasible_cases"]

N_STEPS = 20


@dataclass(frozen=True)
class InfeasibleCase:
    """A named infeasible problem and why it is infeasible."""

    name: str
    why: str
    problem: Problem = field(repr=False, compare=False)


def _field(seed: int, n_obstacles: int):
    case = make_case(seed, N_STEPS, n_obstacles, "eventually").problem
    lo, hi = case.regions["goal"].bounding_box()
    return case, np.asarray(lo, float), np.asarray(hi, float)


def _problem(base: Problem, formula: str, regions: dict, name: str) -> Problem:
    return Problem.create(base.system, base.x0, formula, regions, rho_d=RHO_D, horizon=N_STEPS * base.dt, name=name)


def infeasible_cases(seeds=(0, 1), obstacles=(2, 4)) -> list[InfeasibleCase]:
    """The family (see the module docstring): ``core`` and ``cover2`` per seed, obstacle count and
    goal formula, then ``late`` and ``early``."""
    T = N_STEPS * 0.5
    goals = {"F": f"F[0,{T:g}] goal", "FG": f"F[{T / 2:g},{T - 1.5:g}] G[0,1.5] goal"}
    out = []
    for n_obs in obstacles:
        for seed in seeds:
            base, lo, hi = _field(seed, n_obs)
            centre = (lo + hi) / 2
            avoid = " & ".join(f"!o{i + 1}" for i in range(n_obs))
            core = dict(base.regions, core=Polytope.box(centre - 0.5, centre + 0.5))
            mid = centre[0]
            halves = dict(base.regions,
                          left=Polytope.box([lo[0] + 0.35, lo[1] + 0.35], [mid - 0.05, hi[1] - 0.35]),
                          right=Polytope.box([mid + 0.05, lo[1] + 0.35], [hi[0] - 0.35, hi[1] - 0.35]))
            for gname, goal in goals.items():
                name = f"core-{gname}-obs{n_obs}-s{seed}"
                out.append(InfeasibleCase(name, "shrink(goal) lies inside bloat(core)",
                                          _problem(base, f"G ({avoid} & !core) & {goal}", core, name)))
                name = f"cover2-{gname}-obs{n_obs}-s{seed}"
                out.append(InfeasibleCase(name, "bloat(left) | bloat(right) covers shrink(goal)",
                                          _problem(base, f"G ({avoid} & !left & !right) & {goal}", halves, name)))
    # a wall at x in [3, 4] from y = 0 to 9: the only way round is the gap y in [9, 10], too far by T = 7.5 s
    from ..systems import double_integrator

    system = double_integrator(2, 0.5, position_bounds=(0, 10), velocity_bounds=(-2, 2), input_bounds=(-1, 1))
    regions = {"wall": Polytope.box([3.0, 0.0], [4.0, 9.0]), "goal": Polytope.box([7.5, 0.5], [9.5, 2.5])}
    out.append(InfeasibleCase(
        "late", "the goal is within reach by the deadline in a straight line, not around the wall",
        Problem.create(system, [0.5, 1.0, 0.0, 0.0], "G !wall & F[0,7.5] goal", regions, rho_d=RHO_D,
                       horizon=7.5, name="late")))
    regions = {"o1": Polytope.box([3.0, 3.0], [5.0, 6.0]), "goal": Polytope.box([7.5, 3.5], [9.5, 5.5])}
    out.append(InfeasibleCase(
        "early", "the goal cannot be reached by t = 3 s", Problem.create(
            system, [0.5, 4.5, 0.0, 0.0], "G !o1 & G[3,10] goal", regions, rho_d=RHO_D, horizon=10, name="early")))
    return out
