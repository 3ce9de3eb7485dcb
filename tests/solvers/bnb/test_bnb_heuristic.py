"""bnb's primal heuristic (solvers/bnb/heuristic.py): a first plan within its node budget, exactness kept."""

from __future__ import annotations

import math

import pytest

from mtlmilp import solve
from mtlmilp.scenarios import load_scenario
from mtlmilp.solvers.backends import SolverOptions
from mtlmilp.solvers.bnb.heuristic import DIVE_NODES, latest_step_dive
from mtlmilp.solvers.bnb.search import Search
from mtlmilp.status import Status


@pytest.mark.parametrize("name", ["warehouse", "stlpy_door_puzzle"])
def test_the_dive_finds_a_verified_plan_where_depth_first_finds_none(name):
    """Measured: depth-first from the root found no plan on these within 20-45 s (thousands of nodes)."""
    p = load_scenario(name).problem
    search = Search(p, SolverOptions(), "hybrid", True, True, True)
    try:
        assert latest_step_dive(search, math.inf)
        assert 0 < search.heuristic_nodes <= DIVE_NODES and search.nodes == 0
        x, u, _ = search.traj.extract(search.best_x)
        assert p.monitor().evaluate(p.outputs(x)).value >= p.rho_d - 1e-6
    finally:
        search.lp.close()


@pytest.mark.parametrize("name", ["phi2", "stlpy_reach_avoid", "stlpy_narrow_passage"])
def test_the_heuristic_changes_no_optimum(name):
    p = load_scenario(name).problem
    on, off = solve(p, "bnb"), solve(p, "bnb", heuristics=False)
    assert on.status is off.status is Status.OPTIMAL
    assert on.cost == pytest.approx(off.cost, rel=1e-7, abs=1e-9)
