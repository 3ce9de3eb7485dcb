"""A team of many trivially separable robots (issue 23): the pair regions are sparse, bnb answers."""

from __future__ import annotations

import numpy as np

from mtlmilp import Problem, Status, double_integrator, parse, solve
from mtlmilp.geometry.lifted import LiftedPolytope
from mtlmilp.team import Agent

ROBOT = double_integrator(2, 0.5, position_bounds=(-100, 100), velocity_bounds=(-2, 2), input_bounds=(-1, 1))


def _row(n: int) -> Problem:
    agents = [Agent(f"r{i}", [1.0 + i % 20, 1.0 + i // 20, 0, 0], formula="F[0,2] G[0,0.5] x >= 0") for i in range(n)]
    return Problem.multi_agent(agents, separation=0.1, system=ROBOT)


def test_pair_regions_read_only_their_two_agents_outputs():
    problem = _row(30)
    seps = {k: v for k, v in problem.regions.items() if k.startswith("sep.")}
    assert len(seps) == 30 * 29 // 2
    team = problem.team
    for name, poly in seps.items():
        _, a, b = name.split(".")
        assert isinstance(poly, LiftedPolytope) and poly.dim == 60
        cols = [*range(*team.agent(a).outputs), *range(*team.agent(b).outputs)]
        assert poly.columns.tolist() == cols
        nonzero = np.flatnonzero(np.any(poly.A != 0, axis=0)).tolist()  # the dense matrix, built on request
        assert nonzero == sorted(cols)


def test_many_separable_robots_are_solved_optimally_and_verified():
    problem = _row(40)
    r = solve(problem, "bnb", time_limit=60)
    assert r.status is Status.OPTIMAL and r.ok and r.cost == 0.0
    assert r.extra_stats["groups"] == 40 and r.extra_stats["merges"] == 0
    Y = np.asarray(r.y)
    parts = [Y[:, a.output_slice] for a in problem.team.agents]
    least = min(float(np.abs(parts[i] - parts[j]).max(axis=1).min()) for i in range(40) for j in range(i + 1, 40))
    assert least >= 0.1 - 1e-9  # numpy, not the monitor
    assert problem.monitor().evaluate(Y).value >= -1e-9


def test_walk_is_the_same_preorder_as_the_recursive_one():
    def recursive(f):
        yield f
        for c in f.children():
            yield from recursive(c)

    f = parse("F[0,2] (a & !(b | G[0,1] x >= 1)) U[0,3] (c R[1,2] d) & G !e")
    assert [id(n) for n in f.walk()] == [id(n) for n in recursive(f)]
