"""Issue 27, item 7 (figures): labels that do not overlap, a 3-D legend beside the panels, team inputs in
the agents' colours.  Checked on the artists (text boxes, legend and axes extents, line colours)."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.colors import to_rgba  # noqa: E402

import mtlmilp  # noqa: E402
from mtlmilp.plotting import plot_inputs, plot_scenario  # noqa: E402
from mtlmilp.plotting import trajectory  # noqa: E402
from mtlmilp.plotting.labels import overlapping_pairs  # noqa: E402
from mtlmilp.scenarios import load_scenario, parse_scenario  # noqa: E402

#: Three narrow regions side by side: their names, written at their centres, run into one another.
CROWDED = {
    "name": "crowded", "dt": 1.0,
    "system": {"kind": "double_integrator", "dim": 2, "x0": [0.5, 0.5, 0.0, 0.0],
               "state_lower": [0.0, 0.0, -2.0, -2.0], "state_upper": [10.0, 10.0, 2.0, 2.0],
               "input_lower": [-1.0, -1.0], "input_upper": [1.0, 1.0], "outputs": [0, 1]},
    "workspace": {"box": [[0.0, 10.0], [0.0, 10.0]]},
    "regions": {"left_shelf": {"box": [[4.0, 4.6], [3.0, 7.0]]},
                "middle_shelf": {"box": [[4.6, 5.2], [3.0, 7.0]]},
                "right_shelf": {"box": [[5.2, 5.8], [3.0, 7.0]]},
                "goal": {"box": [[7.0, 9.0], [4.0, 6.0]]}},
    "spec": {"formula": "G (!left_shelf & !middle_shelf & !right_shelf) & F[0,10] goal", "robustness": 0.05,
             "horizon": 10.0},
    "solver": {"method": "bnb"},
}


def _labels(ax):
    return [t for t in ax.texts if t.get_gid() in (trajectory.REGION_LABEL, trajectory.CRITICAL_LABEL)]


def test_region_and_critical_labels_do_not_overlap(monkeypatch):
    sc = parse_scenario(CROWDED)
    res = mtlmilp.solve(sc.problem, "bnb")
    assert res.ok and res.critical is not None

    def drawn_labels():
        fig, ax = plt.subplots(figsize=(6, 5))
        plot_scenario(res, sc.problem, ax=ax, workspace=sc.workspace)
        fig.canvas.draw()
        return fig, ax

    fig, ax = drawn_labels()
    try:
        texts = _labels(ax)
        assert {t.get_text() for t in texts} >= {"left_shelf", "middle_shelf", "right_shelf", "goal"}
        assert any(t.get_gid() == trajectory.CRITICAL_LABEL for t in texts)
        assert overlapping_pairs(texts) == []
        # and every label stays near what it names: within a few of its own sizes of its anchor
        for t in texts:
            ext = t.get_window_extent()
            w, h = ext.width * 72 / fig.dpi, ext.height * 72 / fig.dpi
            dx, dy = t.xyann
            assert abs(dx) <= 2.4 * w + 12 and abs(dy) <= 4.4 * h + 20, (t.get_text(), t.xyann)
    finally:
        plt.close(fig)

    monkeypatch.setattr(trajectory, "place_labels", lambda *a, **k: None)  # the figure as it was drawn before
    fig, ax = drawn_labels()
    try:
        assert overlapping_pairs(_labels(ax)) != []  # the crowd the placement resolves is real
    finally:
        plt.close(fig)


QUADROTOR = dict(CROWDED, name="quadrotor",
                 system={"kind": "double_integrator", "dim": 3, "x0": [0.5, 0.5, 1.0, 0.0, 0.0, 0.0],
                         "state_lower": [0.0, 0.0, 0.0, -3.0, -3.0, -3.0], "state_upper": [10.0, 10.0, 4.0, 3.0, 3.0, 3.0],
                         "input_lower": [-2.0, -2.0, -2.0], "input_upper": [2.0, 2.0, 2.0], "outputs": [0, 1, 2]},
                 workspace={"box": [[0.0, 10.0], [0.0, 10.0], [0.0, 4.0]]},
                 regions={"pillar": {"box": [[4.0, 5.0], [0.0, 2.0], [0.0, 4.0]]},
                          "goal": {"box": [[8.5, 9.5], [0.5, 1.5], [0.5, 1.5]]}},
                 spec={"formula": "G !pillar & F[0,8] goal", "robustness": 0.05, "horizon": 8.0})


def _overlap(a, b) -> bool:
    return min(a.x1, b.x1) > max(a.x0, b.x0) and min(a.y1, b.y1) > max(a.y0, b.y0)


def test_the_3d_animation_legend_covers_no_panel():
    from mtlmilp.plotting.animation import _SolutionFrames, _frame
    from mtlmilp.plotting.trajectory import axis_specs, output_path, panel_axes

    sc = parse_scenario(QUADROTOR)
    res = mtlmilp.solve(sc.problem, "bnb")
    assert res.ok
    specs = axis_specs(sc.problem)
    assert len(specs) == 3  # x-y, x-z, y-z side by side
    axes = panel_axes(None, specs)
    fig = axes[0].figure
    width, height = fig.get_size_inches()
    fig.set_size_inches(width + 2.2, height)  # as animate_result lays out its frames
    fig.subplots_adjust(left=0.1, right=0.72, top=0.9, bottom=0.14)
    try:
        t_path, Y_path = output_path(res, sc.problem)
        frames = _SolutionFrames(axes, specs, sc.problem, sc.workspace, t_path, Y_path)
        frames.show(2.0)
        fig.canvas.draw()
        legends = [ax.get_legend() for ax in axes if ax.get_legend() is not None]
        assert len(legends) == 1
        box = legends[0].get_window_extent()
        assert not any(_overlap(box, ax.get_window_extent()) for ax in axes)
        assert box.x0 >= max(ax.get_window_extent().x1 for ax in axes)
    finally:
        plt.close(fig)
    assert _frame  # the rhc GIF draws its frames with the same legend helper


def test_team_inputs_use_the_agents_colours():
    sc = load_scenario("swap2")
    problem = sc.problem
    team = problem.team
    N = problem.horizon_steps
    u = np.column_stack([np.linspace(-1, 1, N) * (j + 1) / 4 for j in range(problem.system.n_inputs)])

    class Plan:  # what plot_inputs reads of a result
        dt = problem.dt

    Plan.u = u
    fig, ax = plt.subplots()
    try:
        plot_inputs(Plan, ax=ax, problem=problem)
        steps = [line for line in ax.get_lines() if len(line.get_xdata()) > 2]
        assert len(steps) == problem.system.n_inputs
        map_colours = {g.name: to_rgba(g.color) for g in trajectory.path_groups(problem)}
        for agent in team.agents:
            for k, j in enumerate(range(*agent.inputs)):
                line = steps[j]
                assert line.get_label() == f"{agent.name}.u{k}"
                assert to_rgba(line.get_color()) == map_colours[agent.name]
                np.testing.assert_allclose(line.get_ydata()[:-1], u[:, j])
        # one agent's inputs are told apart by their line style
        for agent in team.agents:
            styles = [steps[j].get_linestyle() for j in range(*agent.inputs)]
            assert len(set(styles)) == len(styles)
    finally:
        plt.close(fig)
