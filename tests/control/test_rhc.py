"""Receding-horizon controller (Algorithm 2) on the bundled dynamic scenario and under faults."""

import json

import numpy as np
import pytest

from mtlmilp import Polytope
from mtlmilp.control import RecedingHorizonController, available_methods, controller_for_scenario
from mtlmilp.scenarios.loader import load_scenario

RHO_D = 0.05


@pytest.fixture(scope="module")
def scenario():
    return load_scenario("m3pi_dynamic")


def _check_dynamic_run(r, sc):
    unsafe2 = sc.events[0].polytope
    assert r.status == "satisfied"
    assert r.robustness >= RHO_D - 1e-6
    # independent check: every executed point from 7.5 s on is outside unsafe2 bloated by rho_d
    assert np.all(unsafe2.margin(r.y[15:]) <= -RHO_D + 1e-6)
    step15 = r.steps[15]
    assert step15.regions_changed == ("unsafe2",)
    assert step15.status == "planned"
    assert all(not s.regions_changed for k, s in enumerate(r.steps) if k != 15)


@pytest.mark.slow
@pytest.mark.parametrize("method", [m for m in ("bnb", "full") if m in available_methods()])
def test_dynamic_scenario_replans_at_7_5s(scenario, method):
    budget = 30.0  # correctness, not real time (benchmarks/bench_rhc.py measures that): generous under load
    r = controller_for_scenario(scenario, method=method, budget=budget).run()
    _check_dynamic_run(r, scenario)
    # the plan made before unsafe2 appeared went through it: the re-planning was needed
    before = scenario.problem.outputs(r.steps[0].plan)
    assert np.any(scenario.events[0].polytope.margin(before) > 0)
    # unchanged world: the plan is kept without solving
    assert sum(s.status == "kept" for s in r.steps) >= 30


def test_unicycle_plant_satisfies(scenario):
    r = controller_for_scenario(scenario, plant="unicycle").run()
    _check_dynamic_run(r, scenario)
    assert r.deviation["max_open_loop_m"] < 1e-3
    d = r.to_dict()
    json.dumps(d)
    for key in ("status", "robustness", "trajectory", "steps"):
        assert key in d
    for key in ("step", "solve_s", "iterations", "over_budget", "robustness", "regions_changed"):
        assert key in d["steps"][0]


def _short_problem(sc, seconds=6.0):
    from dataclasses import replace
    return replace(sc.problem, horizon_steps=int(seconds / sc.problem.dt))


@pytest.mark.slow
def test_tiny_budget_falls_back_without_crashing(scenario):
    c = controller_for_scenario(scenario, method="full", budget=1e-4, initial_budget=1e-4)
    r = c.run()
    assert len(r.steps) == scenario.problem.horizon_steps
    assert r.steps[0].over_budget and r.steps[0].fallback == "brake"
    assert any(s.fallback == "brake" for s in r.steps)
    assert np.all(np.isfinite(r.u))


@pytest.mark.slow
def test_region_on_top_of_robot_reports_infeasible(scenario):
    on_top = Polytope.box([0.4, -0.5], [0.9, 0.1])  # covers the robot's position at 2.5 s
    r = RecedingHorizonController(scenario.problem, [(2.5, "unsafe2", on_top)], method="bnb").run()
    assert r.steps[5].regions_changed == ("unsafe2",)
    assert r.steps[5].status == "infeasible"
    assert all(s.status == "infeasible" for s in r.steps[5:])
    assert all(s.fallback is not None for s in r.steps[5:])
    assert r.status == "violated"
    assert np.all(np.isfinite(r.u)) and len(r.u) == scenario.problem.horizon_steps


@pytest.mark.slow
def test_goal_vanishes_infeasible_remainder(scenario):
    r = RecedingHorizonController(scenario.problem, [(5.0, "goal", None)], method="bnb").run()
    assert r.steps[10].status == "infeasible"
    assert r.steps[9].status in ("kept", "planned")
    assert r.status == "violated"


def test_cli_rhc_json(tmp_path):
    from mtlmilp.cli import main
    out = tmp_path / "r.json"
    assert main(["rhc", "m3pi_dynamic", "--json", str(out)]) == 0
    d = json.loads(out.read_text())
    assert d["status"] == "satisfied" and d["steps"][15]["regions_changed"] == ["unsafe2"]


def test_the_controller_brakes_with_the_servers_brake(scenario):
    # one braking input for the controller and the live server: -v/dt for the double integrator, so the
    # model is at rest after one sample when the input bounds allow it (it used to remove ~24% of v)
    from mtlmilp.control.brake import brake_input

    ctl = controller_for_scenario(scenario, method="bnb")
    system = ctl.problem.system
    x = np.array([0.1, 0.0, 0.02, -0.01])
    u = ctl.brake_input(x)
    assert np.allclose(u, brake_input(system, x))
    after = np.asarray(system.A) @ x + np.asarray(system.B) @ u
    assert np.abs(after[2:]).max() < 1e-9
