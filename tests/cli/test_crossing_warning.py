"""Issue 27, item 2: the sample-mode warning names every region the path crosses between samples.

A courier cuts two thin walls between samples and a quadrotor two pillars; the warning used to name
only the deepest cut.  Which walls are crossed, and when, is checked against the closed-form path of
the double integrator sampled finely (independent of the dense monitor's piece bounds).
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from mtlmilp.cli import main
from mtlmilp.scenarios import load_scenario

from user_scenarios import COURIER


QUADROTOR = """
name = "quadrotor"
dt = 1.0
[system]
kind = "double_integrator"
dim = 3
x0 = [0.5, 0.5, 1.0, 0.0, 0.0, 0.0]
state_lower = [0.0, 0.0, 0.0, -3.0, -3.0, -3.0]
state_upper = [10.0, 10.0, 4.0, 3.0, 3.0, 3.0]
input_lower = [-2.0, -2.0, -2.0]
input_upper = [2.0, 2.0, 2.0]
outputs = [0, 1, 2]
[workspace]
box = [[0.0, 10.0], [0.0, 10.0], [0.0, 4.0]]
[regions.pillar1]
box = [[2.5, 3.0], [0.0, 2.0], [0.0, 4.0]]
[regions.pillar2]
box = [[4.5, 5.0], [6.0, 8.0], [0.0, 4.0]]
[regions.pillar3]
box = [[1.0, 2.0], [7.0, 8.0], [0.0, 4.0]]
[regions.pillar4]
box = [[6.5, 7.0], [0.0, 2.0], [0.0, 4.0]]
[regions.goal]
box = [[8.5, 9.5], [0.5, 1.5], [0.5, 1.5]]
[spec]
formula = "G (!pillar1 & !pillar2 & !pillar3 & !pillar4) & F[0,8] goal"
robustness = 0.05
horizon = 8.0
"""


def _fine_crossings(record, regions, dt, points_per_step=400):
    """``{region: set of sample intervals k}`` where the closed-form ZOH path enters the region."""
    x = np.asarray(record["trajectory"]["x"])
    u = np.asarray(record["trajectory"]["u"])
    d = u.shape[1]
    hits: dict[str, set[int]] = {}
    for k in range(u.shape[0]):
        tau = np.linspace(0.0, dt, points_per_step)[:, None]
        pos = x[k, :d] + x[k, d:] * tau + 0.5 * u[k] * tau * tau
        for name, poly in regions.items():
            if np.any(np.all(pos @ np.asarray(poly.A).T <= np.asarray(poly.b) - 1e-9, axis=1)):
                hits.setdefault(name, set()).add(k)
    return hits


@pytest.mark.parametrize("text, obstacles", [(COURIER, ("wall1", "wall2")),
                                             (QUADROTOR, ("pillar1", "pillar2", "pillar3", "pillar4"))])
def test_the_warning_names_every_region_the_path_crosses(tmp_path, capsys, text, obstacles):
    path = tmp_path / "scenario.toml"
    path.write_text(text)
    out = tmp_path / "plan.json"
    assert main(["solve", str(path), "--method", "bnb", "--json", str(out)]) == 0
    printed = capsys.readouterr()
    warnings = [ln for ln in (printed.out + printed.err).splitlines() if ln.startswith("warning:")]
    assert len(warnings) == 1, printed
    line = warnings[0]
    record = json.loads(out.read_text())
    assert record["robustness"] >= 0.05 - 1e-6  # the samples are fine

    scenario = load_scenario(str(path))
    regions = {n: scenario.problem.regions[n] for n in obstacles}
    crossed = _fine_crossings(record, regions, scenario.problem.dt)
    assert len(crossed) >= 2  # the reproducer: two obstacles cut between samples
    for name in obstacles:
        assert (f"'{name}'" in line) == (name in crossed), (name, crossed, line)
    for name, steps in crossed.items():
        for k in steps:  # and when
            assert f"between t={k:g} s and {k + 1:g} s" in line or f"steps {k}-" in line, (name, k, line)
    # named in the order the path meets them
    order = sorted(crossed, key=lambda n: min(crossed[n]))
    assert [line.index(f"'{n}'") for n in order] == sorted(line.index(f"'{n}'") for n in order)

    dips = record["continuous_dips"]
    assert {d["region"] for d in dips if d["value"] < 0} == set(crossed)
    assert min(d["value"] for d in dips) == pytest.approx(record["robustness_continuous"])
    assert record["continuous_dip"] in dips  # the deepest is one of them


def test_no_dips_when_the_path_keeps_the_margin_between_samples():
    import mtlmilp
    from dataclasses import replace

    problem = replace(load_scenario("stlpy_reach_avoid").problem, continuous_time=True)
    res = mtlmilp.solve(problem, "bnb")
    assert res.ok and res.robustness_continuous >= problem.rho_d - 1e-6
    assert res.continuous_dips == ()


def test_dips_follow_the_formula_not_every_low_atom():
    """A goal the path leaves between samples is no cause when another visit satisfies F goal."""
    from mtlmilp.geometry import Polytope
    from mtlmilp.logic.dense import dense_robustness

    class Chords:  # straight segments between samples: slack bounds are the end values
        kind = "chord"

        def __init__(self, y):
            self.y = np.asarray(y, dtype=float)

        def slack_bounds(self, a, b):
            s = b - self.y @ a
            lo = np.minimum(s[:-1], s[1:])
            hi = np.maximum(s[:-1], s[1:])
            return np.stack([lo], axis=1), np.stack([hi], axis=1)

    wall1 = Polytope.box([1.0, -1.0], [1.2, 1.0])
    wall2 = Polytope.box([3.0, -1.0], [3.2, 1.0])
    goal = Polytope.box([4.5, -0.5], [5.5, 0.5])
    y = [[0.0, 0.0], [2.0, 0.0], [4.0, 0.0], [5.0, 0.0], [7.0, 0.0]]
    dense = dense_robustness("G !w1 & G !w2 & F goal", Chords(y), {"w1": wall1, "w2": wall2, "goal": goal}, dt=1.0)
    dips = dense.dips_below(0.05)
    assert [(d.atom, d.step, d.between) for d in dips] == [("w1", 0, True), ("w2", 1, True)]
    assert dense.dip in dips and dense.dips_below(dense.value - 1.0) == ()
