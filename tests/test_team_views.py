"""Teams (issue 16) beyond the solve: figures and animations per agent, the receding-horizon controller
for a team (events of shared regions), and ``serve`` refusing a team.  Separation and obstacle
avoidance are checked with numpy on the executed trajectories, not with the monitor."""

from __future__ import annotations

import json

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.patches import Polygon  # noqa: E402
from PIL import Image  # noqa: E402

from mtlmilp import ControllerError, Polytope, Status, solve  # noqa: E402
from mtlmilp.errors import ScenarioError  # noqa: E402
from mtlmilp.cli import main  # noqa: E402
from mtlmilp.control import RecedingHorizonController, controller_for_scenario  # noqa: E402
from mtlmilp.plotting import closest_approach, plot_layout, plot_scenario, world_regions  # noqa: E402
from mtlmilp.plotting.animation import _frame, plot_rhc  # noqa: E402
from mtlmilp.scenarios import load_scenario, parse_scenario  # noqa: E402

BLOCK = (np.array([4.5, 4.3]), np.array([5.5, 5.7]))  # swap2_dynamic's block, appearing at 2 s (step 4)


@pytest.fixture(scope="module")
def swap2():
    sc = load_scenario("swap2")
    return sc, solve(sc.problem, "bnb")


def min_separation(agents) -> float:
    """The least infinity-norm distance between two agents at any sample (numpy)."""
    ys = [np.asarray(a.y) for a in agents.values()]
    return min(float(np.abs(ys[i] - ys[j]).max(axis=1).min()) for i in range(len(ys)) for j in range(i + 1, len(ys)))


def test_the_figure_has_one_path_per_agent_and_each_shared_region_once(swap2):
    sc, r = swap2
    assert r.status is Status.OPTIMAL
    fig, ax = plt.subplots()
    try:
        drawn = plot_scenario(r, sc.problem, ax=ax, workspace=sc.workspace)
        assert drawn.layout == plot_layout(sc.problem) == "plane"
        assert set(drawn.paths) == {"r1", "r2"}
        lines = [line for line in ax.get_lines() if line.get_label() in ("r1", "r2")]
        assert sorted(line.get_label() for line in lines) == ["r1", "r2"]  # one path artist per agent
        assert lines[0].get_color() != lines[1].get_color()
        for name, (line,) in drawn.paths.items():  # each line is that agent's own path (the dense one)
            y = r.agent(name).y
            assert np.allclose(line.get_xydata()[[0, -1]], y[[0, -1]])
        polygons = sorted(p.get_label() for p in ax.patches if isinstance(p, Polygon))
        assert polygons == sorted(sc.problem.team.regions)  # once each: no r1.east, no sep.r1.r2
        legend = [t.get_text() for t in ax.get_legend().get_texts()]
        assert "r1" in legend and "r2" in legend
        assert any(t.startswith("closest: r1-r2") for t in legend)  # the separation mark
    finally:
        plt.close(fig)
    pair = closest_approach(sc.problem, r.y)
    assert pair[:2] == ("r1", "r2") and pair[3] == pytest.approx(min_separation(r.agents))
    assert pair[3] >= 1.0 - 1e-6


def test_world_regions_unlift_a_changed_world(swap2):
    sc, _ = swap2
    team = sc.problem.team
    world = world_regions(sc.problem, {**sc.problem.regions, **team.lift({"east": Polytope.box([1, 1], [2, 2])})})
    assert set(world) == set(team.regions)
    assert np.allclose(world["east"].bounding_box(), ([1, 1], [2, 2]))


def test_solve_writes_the_plot_and_an_animation_of_every_agent(tmp_path, capsys):
    png, gif = tmp_path / "out.png", tmp_path / "out.gif"
    assert main(["solve", "swap2", "--method", "bnb", "--plot", str(png), "--animate", str(gif)]) == 0
    assert png.stat().st_size > 0
    with Image.open(gif) as im:
        assert im.n_frames == load_scenario("swap2").problem.horizon_steps + 1
    assert main(["solve", "swap2", "--animate", str(tmp_path / "out.txt")]) == 2  # refused before solving
    assert "--animate" in capsys.readouterr().err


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


def test_serve_refuses_a_team_in_one_line(capsys):
    assert main(["serve", "swap2", "--port", "0"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "team of 2 agents" in err[0] and "mtlmilp rhc swap2" in err[0]
