"""The receding-horizon controller for a team: events on shared regions, the new obstacle avoided with the
separation kept, its figures."""

from __future__ import annotations

import json

import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.patches import Polygon
from mtlmilp import ControllerError, Polytope
from mtlmilp.control import RecedingHorizonController, controller_for_scenario
from mtlmilp.errors import ScenarioError
from mtlmilp.plotting import world_regions
from mtlmilp.plotting.animation import _frame, plot_rhc
from mtlmilp.scenarios import load_scenario, parse_scenario

BLOCK = (np.array([4.5, 4.3]), np.array([5.5, 5.7]))  # swap2_dynamic's block, appearing at 2 s (step 4)


def min_separation(agents) -> float:
    """The least infinity-norm distance between two agents at any sample (numpy)."""
    ys = [np.asarray(a.y) for a in agents.values()]
    return min(float(np.abs(ys[i] - ys[j]).max(axis=1).min()) for i in range(len(ys)) for j in range(i + 1, len(ys)))


@pytest.fixture(scope="module")
def dynamic_run():
    sc = load_scenario("swap2_dynamic")
    # a generous budget: the run is judged on what it plans, not on this machine's load
    return sc, controller_for_scenario(sc, method="bnb", budget=10.0).run()


def test_rhc_for_a_team_avoids_the_new_obstacle_and_keeps_the_separation(dynamic_run):
    sc, run = dynamic_run
    assert run.ok, [(s.step, s.status, s.message) for s in run.steps if s.status not in ("kept", "planned")]
    assert set(run.agents) == {"r1", "r2"}
    lo, hi = BLOCK
    for name, agent in run.agents.items():
        y = np.asarray(agent.y)[4:]  # from the block's appearance on
        inside = np.all((y > lo + 1e-6) & (y < hi - 1e-6), axis=1)
        assert not inside.any(), (name, np.flatnonzero(inside) + 4)
    # the block is where the first plan went: the controller had to re-plan around it
    first_plan = sc.problem.outputs(run.steps[0].plan)
    assert any(np.all((first_plan[:, c] > lo) & (first_plan[:, c] < hi), axis=1).any() for c in (slice(0, 2), slice(2, 4)))
    assert min_separation(run.agents) >= 1.0 - 1e-6
    changed = [s for s in run.steps if s.regions_changed]
    assert [(s.step, s.regions_changed) for s in changed] == [(4, ("block",))]
    record = json.loads(json.dumps(run.to_dict()))
    assert set(record["trajectory"]["agents"]) == {"r1", "r2"}
    assert np.allclose(record["trajectory"]["agents"]["r2"]["y"], np.asarray(run.y)[:, 2:4])
    assert record["region_changes"] == [{"step": 4, "time": 2.0, "region": "block"}]
    assert record["team"]["separation"] == 1.0


def test_rhc_figures_of_a_team_draw_each_agent(dynamic_run):
    sc, run = dynamic_run
    fig, ax = plt.subplots()
    try:
        drawn = plot_rhc(run, sc, ax=ax)
        labels = [line.get_label() for line in ax.get_lines()]
        assert labels.count("r1 executed") == 1 and labels.count("r2 executed") == 1
        assert sorted(p.get_label() for p in ax.patches if isinstance(p, Polygon)) == sorted(sc.problem.team.regions)
        assert drawn.layout == "rhc"
    finally:
        plt.close(fig)
    fig, ax = plt.subplots()
    try:  # one frame of the animation, after the block appeared: it is drawn once, with the agents' paths
        _frame((ax,), ((0, 1),), run, sc, 6)
        assert [p.get_label() for p in ax.patches if isinstance(p, Polygon)].count("block") == 1
        assert {"r1", "r2"} <= {line.get_label() for line in ax.get_lines()}
    finally:
        plt.close(fig)


def test_team_events_name_shared_regions_and_are_checked():
    sc = load_scenario("swap2_dynamic")
    P = sc.problem
    assert set(sc.regions_at(2.0)) == set(P.regions)
    assert np.allclose(world_regions(P, sc.regions_at(2.0))["block"].bounding_box(), BLOCK)
    with pytest.raises(ControllerError, match="each agent has 2 outputs"):
        RecedingHorizonController(P, [(1.0, "block", Polytope.box([0, 0, 0, 0], [1, 1, 1, 1]))])
    with pytest.raises(ControllerError, match="not a region of the problem.*block"):
        RecedingHorizonController(P, [(1.0, "nowhere", Polytope.box([0, 0], [1, 1]))])
    with pytest.raises(ControllerError, match="already has event"):
        RecedingHorizonController(P, [(1.0, "block", None), (1.0, "block", Polytope.box([0, 0], [1, 1]))])
    controller = RecedingHorizonController(P, [], method="bnb", budget=10.0)
    record = controller.step(0.0, P.x0, regions={"block": Polytope.box([0, 0], [0.5, 0.5])})  # measured live
    assert record.regions_changed == ("block",)
    assert all(controller._regions[f"{a}.block"].dim == 4 for a in P.team.names)


def test_a_team_event_only_region_must_be_unsafe():
    import tomllib
    from mtlmilp.scenarios import scenario_text

    data = tomllib.loads(scenario_text("swap2_dynamic"))
    data["agents"][0]["formula"] = "F[0,8] G[0,1] block"
    with pytest.raises(ScenarioError, match="block.*occurs positively"):
        parse_scenario(data)
    data = tomllib.loads(scenario_text("swap2_dynamic"))
    data["events"][0]["time"] = 9.0
    with pytest.raises(ScenarioError, match="events.*not before the horizon"):
        parse_scenario(data)
