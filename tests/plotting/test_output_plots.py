"""What the plots draw for outputs that are not a 2-D position: one output against time with its thresholds,
three outputs as projections, legends outside the axes, and the receding-horizon plot and animation of a
one-output system."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
import pytest
from mtlmilp import solve
from mtlmilp.cli import main
from mtlmilp.scenarios import load_scenario

from user_scenarios import QUADROTOR, THERMAL, write_scenario as _write


@pytest.mark.slow  # 25 GIF frames
def test_rhc_plot_and_animation_of_a_one_output_system(tmp_path, capsys):
    from PIL import Image

    scenario = _write(tmp_path, THERMAL)
    png, gif = tmp_path / "t.png", tmp_path / "t.gif"
    assert main(["rhc", scenario, "--plot", str(png), "--animate", str(gif)]) == 0
    out = capsys.readouterr().out
    assert "plant model" in out and "double_integrator" not in out
    with Image.open(gif) as im:
        assert im.n_frames == 24 + 1  # one frame per step and the final one
    assert png.stat().st_size > 0


def test_one_output_is_plotted_against_time_with_its_thresholds(tmp_path):
    from mtlmilp.plotting import plot_layout, plot_scenario

    sc = load_scenario(_write(tmp_path, THERMAL))
    res = solve(sc.problem)
    fig, ax = plt.subplots()
    try:
        drawn = plot_scenario(res, sc.problem, ax=ax)
        assert plot_layout(sc.problem) == "time" and drawn.specs == (("t", 0),)
        levels = sorted({round(float(seg[0][1]), 6) for art in drawn.artists if hasattr(art, "get_segments")
                         for seg in art.get_segments()})
        # each threshold, and the one tightened by rho_d = 0.1, drawn where the formula reads it
        assert {15.0, 15.1, 21.0, 21.1, 23.9, 24.0} <= set(levels)
        assert ax.get_xlabel() == "t [s]" and ax.get_ylabel() == "T"
    finally:
        plt.close(fig)


def test_three_outputs_are_plotted_as_projections_with_the_regions(tmp_path):
    from matplotlib.patches import Polygon
    from mtlmilp.plotting import plot_scenario

    sc = load_scenario(_write(tmp_path, QUADROTOR))
    res = solve(sc.problem)
    assert res.ok
    fig, ax = plt.subplots()
    try:
        drawn = plot_scenario(res, sc.problem, ax=ax)
        assert drawn.layout == "space" and drawn.specs == ((0, 1), (0, 2), (1, 2))
        for axk, (a, b) in zip(drawn.axes, drawn.specs):
            assert (axk.get_xlabel(), axk.get_ylabel()) == ("xyz"[a], "xyz"[b])
            filled = [p for p in axk.patches if isinstance(p, Polygon) and p.get_fill()]
            assert len(filled) == 2  # tower and pad, projected
        # the tower's x-z projection is its box [4, 6] x [0, 4]
        tower = next(p for p in drawn.axes[1].patches if p.get_label() == "tower")
        xy = tower.get_xy()
        assert np.allclose([xy[:, 0].min(), xy[:, 0].max(), xy[:, 1].min(), xy[:, 1].max()], [4, 6, 0, 4])
    finally:
        plt.close(fig)


def test_positional_two_output_plots_are_unchanged():
    from mtlmilp.plotting import plot_scenario

    sc = load_scenario("phi2")
    fig, ax = plt.subplots()
    try:
        drawn = plot_scenario(None, sc.problem, ax=ax, workspace=sc.workspace)
        assert drawn.layout == "plane" and drawn.axes == (ax,)
        assert (ax.get_xlabel(), ax.get_ylabel()) == ("x", "y")
    finally:
        plt.close(fig)


@pytest.mark.slow
def test_rhc_legend_is_outside_the_axes_and_plan_labels_keep_apart():
    from mtlmilp.control import controller_for_scenario
    from mtlmilp.plotting.animation import LABEL_SPACING, _frame, plot_rhc

    sc = load_scenario("m3pi_dynamic")
    result = controller_for_scenario(sc, reuse=False).run()  # re-plan every step: many plans, many labels
    fig, ax = plt.subplots(figsize=(7, 5.5))
    try:
        drawn = plot_rhc(result, sc, ax=ax)
        fig.canvas.draw()
        legend = ax.get_legend().get_window_extent()
        assert legend.x0 >= ax.get_window_extent().x1  # to the right of the map, not on it
        labels = [a for a in drawn.artists if hasattr(a, "get_text") and a.get_text().startswith("plan @")]
        assert 2 <= len(labels) < len(result.steps)  # some written, the crowded ones left out
        pos = np.array([ax.transAxes.inverted().transform(ax.transData.transform(a.xy)) for a in labels])
        gaps = [np.max(np.abs(p - q)) for i, p in enumerate(pos) for q in pos[:i]]
        assert min(gaps) >= LABEL_SPACING
        for axes in [(ax,)]:
            _frame(axes, ((0, 1),), result, sc, 16)
            fig.canvas.draw()
            assert ax.get_legend().get_window_extent().x0 >= ax.get_window_extent().x1
    finally:
        plt.close(fig)


def test_outputs_that_are_not_positions_get_one_time_panel_each(tmp_path):
    from mtlmilp.plotting import plot_scenario

    zone = """
name = "zone2"
dt = 0.5
[system]
kind = "linear"
A = [[0.9, 0.05], [0.05, 0.9]]
B = [[0.5, 0.0], [0.0, 0.5]]
x0 = [16.0, 40.0]
state_lower = [0.0, 0.0]
state_upper = [40.0, 100.0]
input_lower = [0.0, -5.0]
input_upper = [5.0, 5.0]
output_names = ["T", "H"]
[spec]
formula = "G[3,5] (T >= 20 & T <= 24) & F[0,5] (H <= 30)"
robustness = 0.1
horizon = 5.0
"""
    sc = load_scenario(_write(tmp_path, zone))
    res = solve(sc.problem)
    fig, ax = plt.subplots()
    try:
        drawn = plot_scenario(res, sc.problem, ax=ax)
        assert drawn.layout == "time" and drawn.specs == (("t", 0), ("t", 1))  # not a T-H phase plot
        assert [a.get_ylabel() for a in drawn.axes] == ["T", "H"]
        stars = [sum(1 for line in a.lines if line.get_marker() == "*") for a in drawn.axes]
        assert res.critical.atom == "T >= 20" and stars == [1, 0]  # marked where its output is
    finally:
        plt.close(fig)
