"""A team that cannot keep its separation, refused at once where that is a proof (issue 23): starts closer
than the separation, goals whose points are all closer; bnb proves a too-close start at once too."""

from __future__ import annotations

import dataclasses
import tomllib

import numpy as np
import pytest

from mtlmilp import Polytope, Problem, SpecError, Status, double_integrator, solve
from mtlmilp.cli import main
from mtlmilp.scenarios import scenario_text
from mtlmilp.team import Agent

ROBOT = double_integrator(2, 0.5, position_bounds=(0, 10), velocity_bounds=(-2, 2), input_bounds=(-1, 1))


def _row(n: int, gap: float, formula=lambda i: "F[0,2] G[0,0.5] x >= 0") -> list[Agent]:
    return [Agent(f"a{i}", [0.5 + gap * i, 1.0, 0.0, 0.0], formula=formula(i)) for i in range(n)]


def test_two_starts_closer_than_the_separation_are_named_with_their_distance():
    agents = _row(12, 0.8)
    agents[7] = Agent("a7", [0.5 + 0.8 * 6 + 0.3, 1.0, 0.0, 0.0], formula="F[0,2] G[0,0.5] x >= 0")
    y0 = np.array([[a.x0[0], a.x0[1]] for a in agents])
    dist = np.abs(y0[6] - y0[7]).max()
    assert dist < 0.5
    with pytest.raises(SpecError, match=rf"agents a6 and a7 {dist:.6g} apart at the start.*separation 0.5"):
        Problem.multi_agent(agents, separation=0.5, system=ROBOT)


def test_starts_exactly_at_the_separation_are_kept_and_solved():
    problem = Problem.multi_agent(_row(3, 0.5), separation=0.5, system=ROBOT)
    r = solve(problem, "bnb")
    assert r.status is Status.OPTIMAL and r.ok
    assert problem.monitor().evaluate(r.y).value >= -1e-9  # the monitor agrees: the plan keeps them apart


def test_rho_d_widens_the_distance_a_start_needs():
    # sqrt(2) * 0.1 more than d: 0.6 apart is enough for d = 0.5, not with rho_d = 0.1 (needs 0.641)
    Problem.multi_agent(_row(2, 0.6), separation=0.5, system=ROBOT)
    with pytest.raises(SpecError, match=r"0.6 apart.*0.641421"):
        Problem.multi_agent(_row(2, 0.6), separation=0.5, system=ROBOT, rho_d=0.1)


def _goals(n: int, spacing: float) -> dict[str, Polytope]:
    return {f"g{i}": Polytope.box([1 + i * spacing, 5], [1.2 + i * spacing, 5.2]) for i in range(n)}


def test_goals_too_close_to_hold_two_agents_are_refused_naming_both():
    agents = _row(4, 1.2, lambda i: f"F[0,2] G[0,1] g{i} & G[4,5] g{i}")
    # g0 and g1: their farthest points are 0.3 + 0.2 = 0.5 apart, closer than 0.6
    with pytest.raises(SpecError, match=r"at t = 4 s agent a0 must be in g0 and agent a1 in g1, whose points are at "
                                        r"most 0.5 apart.*closer than 0.6"):
        Problem.multi_agent(agents, _goals(4, 0.3), separation=0.6, system=ROBOT)


def test_goals_that_can_hold_two_agents_or_are_not_required_together_are_not_refused():
    # 0.5 apart at most: fine for d = 0.5 (the corners)
    Problem.multi_agent(_row(4, 1.2, lambda i: f"G[4,5] g{i}"), _goals(4, 0.3), separation=0.5, system=ROBOT)
    # required at different steps: no proof
    Problem.multi_agent(_row(2, 1.2, lambda i: f"G[{2 * i},{2 * i + 1}] g{i}"), _goals(2, 0.3), separation=0.6,
                        system=ROBOT)
    # only eventually: no proof from the geometry alone (F is not a fixed step)
    Problem.multi_agent(_row(2, 1.2, lambda i: f"F[3,5] g{i}"), _goals(2, 0.3), separation=0.6, system=ROBOT)


def test_bnb_proves_a_too_close_start_at_once_and_full_agrees():
    problem = Problem.multi_agent(_row(3, 1.0), separation=0.5, system=ROBOT)
    x0 = np.array(problem.x0, dtype=float)
    x0[4] = x0[0] + 0.2  # agent a1 moved next to a0 (as a measured state in the controller would be)
    moved = dataclasses.replace(problem, x0=x0)
    r = solve(moved, "bnb")
    assert r.status is Status.INFEASIBLE
    assert "agents a0 and a1 start 0.2 apart" in r.message
    assert r.timings.total_s < 1.0  # not a search (counts are zero)
    assert r.counts.nodes == 0
    assert solve(moved, "full").status is Status.INFEASIBLE


def _toml(data) -> str:
    """The scenario dict back as TOML (scalars and lists first, then tables, their sub-tables, arrays of tables)."""
    import json

    def pairs(table):
        return [f"{k} = {json.dumps(v)}" for k, v in table.items() if not isinstance(v, dict)]

    lines = pairs({k: v for k, v in data.items() if not (isinstance(v, list) and v and isinstance(v[0], dict))})
    for key, v in data.items():
        if isinstance(v, dict):
            lines += [f"[{key}]", *pairs(v)]
            for k, w in v.items():
                if isinstance(w, dict):
                    lines += [f"[{key}.{k}]", *pairs(w)]
        elif isinstance(v, list) and v and isinstance(v[0], dict):
            for entry in v:
                lines += [f"[[{key}]]", *pairs(entry)]
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize("change, pattern", [
    (lambda d: d["agents"][1].update(x0=[1.5, 5.0, 0.0, 0.0]),
     r"agents\[1\]\.x0: puts agents r1 and r2 0.5 apart at the start.*separation 1"),
    (lambda d: (d["regions"].update(east={"box": [[7.5, 7.8], [4.0, 4.3]]},
                                   west={"box": [[7.6, 7.9], [4.0, 4.3]]}),
                d["agents"][0].update(formula="G[8,9] east"), d["agents"][1].update(formula="G[8,9] west")),
     r"spec\.separation: .*agent r1 must be in east and agent r2 in west, whose points are at most .* closer than 1"),
])
def test_the_cli_says_it_in_one_line_and_exits_2(tmp_path, capsys, change, pattern):
    import re

    data = tomllib.loads(scenario_text("swap2"))
    change(data)
    path = tmp_path / "team.toml"
    path.write_text(_toml(data))
    assert main(["solve", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    assert re.search(pattern, err), err
