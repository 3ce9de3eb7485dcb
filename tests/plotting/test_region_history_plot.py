"""Issue 27, item 6: the static ``rhc --plot`` shows each region's history and each plan in its own world.

A courier's world changes four times: a crate appears at 2 s and is gone at 5 s, the drop-off moves
at 4 s, a pillar appears at 6 s.  The figure used to draw only the final world (no crate, the
drop-off at its new place only, the early plans through the pillar).  The expected boxes below
are read from the scenario text itself, not from the code under test.
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from mtlmilp.control import controller_for_scenario  # noqa: E402
from mtlmilp.plotting.animation import plot_rhc, region_history, world_epochs  # noqa: E402
from mtlmilp.plotting.labels import overlapping_pairs  # noqa: E402
from mtlmilp.scenarios import load_scenario  # noqa: E402

WORLD = """
name = "courier_world"
dt = 1.0
[system]
kind = "double_integrator"
dim = 2
x0 = [0.5, 0.5, 0.0, 0.0]
state_lower = [0.0, 0.0, -2.0, -2.0]
state_upper = [10.0, 10.0, 2.0, 2.0]
input_lower = [-1.0, -1.0]
input_upper = [1.0, 1.0]
outputs = [0, 1]
[workspace]
box = [[0.0, 10.0], [0.0, 10.0]]
[regions.wall]
box = [[4.0, 4.5], [0.0, 6.0]]
[regions.dropoff]
box = [[8.0, 9.5], [8.0, 9.5]]
[spec]
formula = "G (!wall & !crate & !pillar) & F[10,12] dropoff"
robustness = 0.05
horizon = 12.0
[solver]
method = "bnb"
[[events]]
time = 2.0
region = "crate"
box = [[6.0, 7.0], [6.0, 7.0]]
[[events]]
time = 4.0
region = "dropoff"
box = [[8.0, 9.5], [1.0, 2.5]]
[[events]]
time = 5.0
region = "crate"
remove = true
[[events]]
time = 6.0
region = "pillar"
box = [[6.5, 7.5], [2.5, 4.0]]
"""

#: (x range, y range) of each region, and the seconds [from, until) it is there: from the text above.
BOXES = {
    "wall": ((4.0, 4.5), (0.0, 6.0)),
    "dropoff@old": ((8.0, 9.5), (8.0, 9.5)),
    "dropoff@new": ((8.0, 9.5), (1.0, 2.5)),
    "crate": ((6.0, 7.0), (6.0, 7.0)),
    "pillar": ((6.5, 7.5), (2.5, 4.0)),
}
PRESENT = {"wall": (0, 99), "dropoff@old": (0, 4), "dropoff@new": (4, 99), "crate": (2, 5), "pillar": (6, 99)}


def _corners(box):
    (x0, x1), (y0, y1) = box
    return {(x0, y0), (x1, y0), (x1, y1), (x0, y1)}


def _bodies(ax):
    """The filled region polygons of a panel: their corner sets (rounded) -> the patch."""
    out = {}
    for p in ax.patches:
        if p.get_fill() and hasattr(p, "get_xy"):
            out[frozenset((round(x, 6), round(y, 6)) for x, y in np.asarray(p.get_xy())[:-1])] = p
    return out


def _which(corners):
    for key, box in BOXES.items():
        if corners == frozenset(_corners(box)):
            return key
    return None


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    path = tmp_path_factory.mktemp("world") / "world.toml"
    path.write_text(WORLD)
    sc = load_scenario(str(path))
    return sc, controller_for_scenario(sc, method="bnb").run()


def test_region_history_says_when_each_region_was_there(run):
    sc, res = run
    labels = {(h.name, h.label, h.current) for h in region_history(res, sc)}
    assert labels == {("wall", "wall", True),
                      ("dropoff", "dropoff: until 4 s", False), ("dropoff", "dropoff: from 4 s", True),
                      ("crate", "crate: appears at 2 s, gone at 5 s", False),
                      ("pillar", "pillar: appears at 6 s", True)}
    assert world_epochs(res, sc) == [(0, 2), (2, 4), (4, 5), (5, 6), (6, len(res.steps))]


def test_the_summary_draws_every_version_and_each_plan_in_its_world(run):
    sc, res = run
    drawn = plot_rhc(res, sc)
    try:
        summary, worlds = drawn.axes[0], drawn.axes[1:]

        # the summary: every version of every region, the ones gone by the end as ghosts, with when
        bodies = {_which(c): p for c, p in _bodies(summary).items()}
        assert set(BOXES) <= set(bodies), bodies.keys()
        for key, patch in bodies.items():
            if key is None:
                continue
            ghost = PRESENT[key][1] != 99
            assert (patch.get_gid() == "ghost") == ghost, key
            assert (patch.get_linestyle() in ("--", "dashed")) == ghost, (key, patch.get_linestyle())
        texts = [t.get_text() for t in summary.texts]
        for label in ("crate: appears at 2 s, gone at 5 s", "dropoff: until 4 s", "dropoff: from 4 s",
                      "pillar: appears at 6 s", "wall"):
            assert label in texts

        # one panel per world, each with exactly the regions there then (from the scenario text)
        epochs = world_epochs(res, sc)
        assert len(worlds) == len(epochs)
        replans = [r for r in res.steps if r.status != "kept" and len(r.plan) >= 2]
        seen_plans = []
        for ax, (s0, s1) in zip(worlds, epochs):
            t = s0 * res.dt
            expected = {k for k, (a, b) in PRESENT.items() if a <= t < b}
            assert {_which(c) for c in _bodies(ax)} == expected, (t, expected)
            # the plans drawn here are exactly those made in this world (their lines' points)
            plans_here = [r for r in replans if s0 <= r.step < s1]
            dashed = [np.column_stack(line.get_data()) for line in ax.lines if line.get_linestyle() == "--"]
            assert len(dashed) == len(plans_here)
            for r, xy in zip(plans_here, dashed):
                np.testing.assert_allclose(xy, sc.problem.outputs(np.asarray(r.plan)))
                seen_plans.append(r.step)
        assert seen_plans == [r.step for r in replans]  # every plan, each once, in its own world
        assert any(r.step < 6 for r in replans)  # some plans were made before the pillar appeared (checked above)

        # the labels of the summary do not run into one another
        fig = drawn.figure
        fig.canvas.draw()
        assert overlapping_pairs(summary.texts) == []
        # the legend is beside the map, not on it
        legend = summary.get_legend()
        assert legend is not None and legend.get_window_extent().x0 >= summary.get_window_extent().x1
    finally:
        plt.close(drawn.figure)


def test_a_run_without_changes_has_one_panel(run):
    sc, res = run
    from dataclasses import replace

    still = replace(sc, events=())
    res2 = controller_for_scenario(still, method="bnb").run()
    drawn = plot_rhc(res2, still)
    try:
        assert len(drawn.axes) == 1
        assert all(h.current for h in region_history(res2, still))
        assert not any(p.get_gid() == "ghost" for p in drawn.axes[0].patches)
    finally:
        plt.close(drawn.figure)
