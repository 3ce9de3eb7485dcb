"""The bundled stlpy benchmark scenarios: generated deterministically, valid, solved alike by full and bnb."""

from __future__ import annotations

import importlib.util

import numpy as np
import pytest

from mtlmilp import solve
from mtlmilp.bench.stlpy_suite import (
    BUILDERS, SCENARIOS, multitarget_geometry, render_toml, scenario_path, stepping_stones_geometry, stlpy_problem,
)
from mtlmilp.logic import regions as formula_regions
from mtlmilp.scenarios import list_scenarios, load_scenario

HAVE_BNB = importlib.util.find_spec("mtlmilp.solvers.bnb") is not None

#: A horizon (steps) at which each scenario solves in a few seconds, and its optimal cost there.
#: The costs were computed once by full and by bnb (they agreed to 1e-9); kept here to catch drift.
SMALL = {
    "stlpy_reach_avoid": (10, 1.7542857142857),
    "stlpy_either_or": (16, 2.8301091269841),
    "stlpy_narrow_passage": (10, 1.1903743315508),
    "stlpy_multitarget": (15, 3.4310610580303),
    "stlpy_door_puzzle": (22, 10.070111111111),
    "stlpy_stepping_stones": (12, 4.7187687660124),
}


def test_bundled_files_are_what_the_generator_writes():
    assert set(SCENARIOS) <= set(list_scenarios())
    for name in SCENARIOS:
        assert scenario_path(name).read_text(encoding="utf-8") == render_toml(BUILDERS[name]()), (
            f"{name}.toml differs from its generator: run `python -m mtlmilp.bench.stlpy_suite`")


def test_seeded_geometry_is_stlpys_own_draws():
    # published by re-running stlpy's RNG calls (np.random.seed, uniform(0, 9)); rounded to 3 decimals
    obstacles, groups = multitarget_geometry(seed=0)
    assert np.allclose(obstacles[0], (4.939, 6.939, 6.437, 8.437), atol=5e-4)
    assert np.allclose(groups[0][0], (5.425, 6.425, 4.904, 5.904), atol=5e-4)
    assert np.allclose(groups[4][1], (8.808, 9.808, 7.192, 8.192), atol=5e-4)
    stones = stepping_stones_geometry(seed=1)
    assert len(stones) == 15
    assert np.allclose(stones[0], (3.753, 4.753, 6.483, 7.483), atol=5e-4)
    assert np.allclose(stones[-1], (1.528, 2.528, 7.903, 8.903), atol=5e-4)  # the goal
    # deterministic and free of global state: the same seed gives the same field after other draws
    np.random.seed(123)
    np.random.uniform()
    assert multitarget_geometry(seed=0) == (obstacles, groups)
    assert stepping_stones_geometry(seed=2) != stones


@pytest.mark.parametrize("name", SCENARIOS)
def test_scenario_file_validates(name):
    sc = load_scenario(name)
    p = sc.problem
    spec = BUILDERS[name]()
    assert sc.name == name and sc.description
    assert p.dt == 1.0 and p.horizon_steps == spec.horizon and p.rho_d == spec.rho_d
    assert set(formula_regions(p.formula)) == set(p.regions) == set(spec.regions)
    sysm = p.system
    assert np.allclose(sysm.input_lower, -0.5) and np.allclose(sysm.input_upper, 0.5)
    vmax = 2.0 if name == "stlpy_door_puzzle" else 1.0
    assert np.allclose(sysm.state_upper[2:], vmax) and np.allclose(sysm.state_lower, [0, 0, -vmax, -vmax])
    for rname, (x0, x1, y0, y1) in spec.regions.items():
        lo, hi = p.regions[rname].bounding_box()
        assert np.allclose(lo, [x0, y0]) and np.allclose(hi, [x1, y1])
    assert "here:" in sc.description  # says what we solve instead of stlpy's max-robustness objective


def test_horizon_is_a_parameter():
    p = stlpy_problem("stlpy_reach_avoid", 14)
    assert p.horizon_steps == 14 and p.formula == load_scenario("stlpy_reach_avoid").problem.formula
    assert stlpy_problem("stlpy_reach_avoid") is not None


def test_either_or_dwell_must_end_inside_the_horizon():
    # stlpy's F[0,T-tau] G[0,tau]: a dwell cut short by the end of the trace does not count
    from mtlmilp.logic import Monitor

    p = load_scenario("stlpy_either_or").problem
    mon = Monitor(p.normal_form, p.regions, p.dt, p.output_names)
    y = np.tile([7.5, 5.0], (p.horizon_steps + 1, 1))  # sits in target2 for the whole trace ...
    y[-1] = [7.5, 8.5]  # ... but is in the goal only at the last step: dwell fine, goal reached
    assert mon.evaluate(y).value > 0
    y2 = np.tile([7.5, 8.5], (p.horizon_steps + 1, 1))
    y2[-3:] = [7.5, 5.0]  # in target2 only for the last 3 samples: a cut dwell
    assert mon.evaluate(y2).value < 0


#: Only a guard against a hang: at load 10 the full MILP of the door puzzle took over 60 s to prove its optimum.
HANG_GUARD_S = 900


@pytest.mark.slow
@pytest.mark.parametrize("name", SCENARIOS)
def test_full_and_bnb_reach_the_same_cost_at_a_small_horizon(name):
    horizon, cost = SMALL[name]
    p = stlpy_problem(name, horizon)
    full = solve(p, "full", time_limit=HANG_GUARD_S)
    assert full.status.value == "optimal", full.message
    assert full.robustness >= p.rho_d - 1e-6
    assert full.cost == pytest.approx(cost, rel=1e-8)
    if HAVE_BNB:
        bnb = solve(p, "bnb", time_limit=HANG_GUARD_S)
        assert bnb.status.value == "optimal"
        assert abs(bnb.cost - full.cost) <= 1e-6 * max(1.0, full.cost)
