"""Figures and animations of a team: one path per agent in its colour, each shared region once, every agent
animated."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.patches import Polygon
from mtlmilp import Polytope, Status, solve
from mtlmilp.cli import main
from mtlmilp.plotting import closest_approach, plot_layout, plot_scenario, world_regions
from mtlmilp.scenarios import load_scenario
from PIL import Image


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


@pytest.mark.slow
def test_solve_writes_the_plot_and_an_animation_of_every_agent(tmp_path, capsys):
    png, gif = tmp_path / "out.png", tmp_path / "out.gif"
    assert main(["solve", "swap2", "--method", "bnb", "--plot", str(png), "--animate", str(gif)]) == 0
    assert png.stat().st_size > 0
    with Image.open(gif) as im:
        assert im.n_frames == load_scenario("swap2").problem.horizon_steps + 1
    assert main(["solve", "swap2", "--animate", str(tmp_path / "out.txt")]) == 2  # refused before solving
    assert "--animate" in capsys.readouterr().err
