"""The conflict-based search over separations (issue 23, solvers/bnb/cbs.py): exact, checked against
independence detection, the search over the stack and the full MILP."""

from __future__ import annotations

import numpy as np
import pytest
import tomllib
from user_scenarios import random_team

from mtlmilp import Polytope, Problem, Status, double_integrator, solve
from mtlmilp.errors import SolverOptionsError
from mtlmilp.scenarios import parse_scenario, scenario_text
from mtlmilp.team import Agent

ROBOT = double_integrator(2, dt=0.5, position_bounds=(0, 6), velocity_bounds=2.0, input_bounds=1.0)
LANES = {"west": Polytope.box([0.5, 2], [1.5, 4]), "east": Polytope.box([4.5, 2], [5.5, 4])}
SWAP = [Agent("r1", [1, 3, 0, 0], formula="F[0,4] G[0,1] east"), Agent("r2", [5, 3, 0, 0], formula="F[0,4] G[0,1] west")]


def least_distance(problem: Problem, y) -> float:
    """The least infinity-norm distance of two agents at any sample (numpy, not the monitor)."""
    Y = np.asarray(y)
    parts = [Y[:, a.output_slice] for a in problem.team.agents]
    return min(float(np.abs(parts[i] - parts[j]).max(axis=1).min())
               for i in range(len(parts)) for j in range(i + 1, len(parts)))




def test_keep_out_boxes_cover_every_separated_pair_and_exclude_the_conflict():
    # the branching's soundness: two points inside B(c, D/2) are closer than D; a conflict's pair is inside
    rng = np.random.default_rng(0)
    D = 0.7
    for _ in range(2000):
        yi, yj = rng.uniform(0, 2, 2), rng.uniform(0, 2, 2)
        c = rng.uniform(0, 2, 2)
        both_inside = np.abs(yi - c).max() < D / 2 and np.abs(yj - c).max() < D / 2
        if np.abs(yi - yj).max() >= D:
            assert not both_inside  # a separated pair meets one of the two children
        if np.abs(yi - yj).max() < D:
            mid = (yi + yj) / 2
            assert np.abs(yi - mid).max() < D / 2 and np.abs(yj - mid).max() < D / 2  # both children exclude it


def test_two_robots_swapping_cbs_agrees_with_independence_detection():
    problem = Problem.multi_agent(SWAP, LANES, separation=1.0, system=ROBOT)
    cbs = solve(problem, "bnb", team_search="cbs")
    detection = solve(problem, "bnb", team_search="detection")
    assert cbs.status is Status.OPTIMAL and detection.status is Status.OPTIMAL and cbs.ok
    assert cbs.cost == pytest.approx(detection.cost, rel=1e-6)
    assert cbs.extra_stats["branchings"] >= 1  # they do meet: the search branched
    assert least_distance(problem, cbs.y) >= 1.0 - 1e-6
    assert cbs.bound == pytest.approx(cbs.cost) and cbs.gap == 0.0


def test_a_time_limited_search_reports_a_verified_plan_or_nothing_with_an_honest_bound():
    problem = Problem.multi_agent(SWAP, LANES, separation=1.0, system=ROBOT)
    best = solve(problem, "bnb", team_search="detection").cost
    r = solve(problem, "bnb", team_search="cbs", time_limit=0.3)
    assert r.status in (Status.OPTIMAL, Status.FEASIBLE, Status.TIME_LIMIT)
    if r.bound is not None:
        assert r.bound <= best + 1e-6  # a lower bound of the true optimum
    if r.status.has_solution:
        assert r.ok and r.cost >= best - 1e-6 and least_distance(problem, r.y) >= 1.0 - 1e-6


def test_a_pair_that_cannot_be_kept_apart_is_proven_infeasible():
    # both must hold a small pad together for a while (within F: no cheap proof)
    data = tomllib.loads(scenario_text("swap2"))
    data["regions"]["east"] = {"box": [[8.0, 8.5], [4.75, 5.25]]}
    data["agents"][0].update(x0=[8.25, 3.5, 0.0, 0.0], formula="F[0,3] G[0,5] east")
    data["agents"][1].update(x0=[8.25, 6.5, 0.0, 0.0], formula="F[0,3] G[0,5] east")
    problem = parse_scenario(data).problem
    r = solve(problem, "bnb", team_search="cbs", time_limit=60)
    assert r.status is Status.INFEASIBLE, r.message
    assert solve(problem, "bnb", team_search="detection").status is Status.INFEASIBLE


def test_cbs_refuses_continuous_time_and_names_why():
    problem = Problem.multi_agent(SWAP, LANES, separation=1.0, system=ROBOT, continuous_time=True)
    with pytest.raises(SolverOptionsError, match="continuous time"):
        solve(problem, "bnb", team_search="cbs")
    with pytest.raises(SolverOptionsError, match="team_search"):
        solve(problem, "bnb", team_search="nope")


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 1, 2, 4, 5, 6, 7])
def test_random_teams_cbs_equals_the_stacked_optimum_and_full(seed):
    problem = random_team(seed)
    cbs = solve(problem, "bnb", team_search="cbs")
    stacked = solve(problem, "bnb", decompose=False)
    full = solve(problem, "full")
    assert cbs.status is stacked.status is full.status, (cbs.status, stacked.status, full.status, cbs.message)
    if full.status is Status.OPTIMAL:
        assert cbs.cost == pytest.approx(stacked.cost, rel=1e-6) and cbs.cost == pytest.approx(full.cost, rel=1e-6)
        need = problem.team.separation + np.sqrt(2) * problem.rho_d
        assert least_distance(problem, cbs.y) >= need - 1e-6
