"""Teams of agents (issue 16): one stacked problem, separation checked independently of the monitor."""

from __future__ import annotations

import copy
import json
import math

import numpy as np
import pytest
import tomllib
from user_scenarios import random_team, random_team_parts

from mtlmilp import (
    Polytope,
    Problem,
    SpecError,
    Status,
    SystemModelError,
    double_integrator,
    parse,
    solve,
)
from mtlmilp.cli import main
from mtlmilp.scenarios import load_scenario, parse_scenario, scenario_text
from mtlmilp.solvers.backends import SolverOptions
from mtlmilp.solvers.bnb.search import Search
from mtlmilp.team import Agent, Team

ROBOT = double_integrator(2, dt=0.5, position_bounds=(0, 6), velocity_bounds=2.0, input_bounds=1.0)
LANES = {"west": Polytope.box([0.5, 2], [1.5, 4]), "east": Polytope.box([4.5, 2], [5.5, 4])}
SWAPPERS = [Agent("r1", [1, 3, 0, 0], formula="F[0,4] G[0,1] east"),
            Agent("r2", [5, 3, 0, 0], formula="F[0,4] G[0,1] west"),
            Agent("r3", [3, 0.5, 0, 0], formula="F[0,4] G[0,1] (y >= 5)")]


def crossing(n: int, continuous_time: bool = False) -> Problem:
    """Two robots swap along y = 3 (head-on), a third crosses their path from below."""
    return Problem.multi_agent(SWAPPERS[:n], LANES, separation=1.0, system=ROBOT, continuous_time=continuous_time)


def min_distance_at_samples(result) -> float:
    """The least infinity-norm distance between any two agents at the samples (numpy, not the monitor)."""
    ys = [a.y for a in result.agents.values()]
    return min(float(np.abs(ys[i] - ys[j]).max(axis=1).min()) for i in range(len(ys)) for j in range(i + 1, len(ys)))


def min_distance_between_samples(result, dt: float, points: int = 400) -> float:
    """The same on the agents' true double-integrator paths, resampled densely inside every interval:
    ``p(k dt + s) = p_k + v_k s + u_k s^2 / 2``."""
    s = np.linspace(0.0, dt, points)[None, :, None]
    paths = []
    for a in result.agents.values():
        p, v, u = a.x[:-1, None, :2], a.x[:-1, None, 2:], a.u[:, None, :]
        paths.append((p + v * s + 0.5 * u * s * s).reshape(-1, 2))
    return min(float(np.abs(paths[i] - paths[j]).max(axis=1).min())
               for i in range(len(paths)) for j in range(i + 1, len(paths)))


@pytest.mark.slow
@pytest.mark.parametrize("n", [2, 3])
def test_bnb_and_full_agree_and_the_agents_stay_apart(n):
    problem = crossing(n)
    bnb, full = solve(problem, "bnb"), solve(problem, "full")
    assert bnb.status is Status.OPTIMAL and full.status is Status.OPTIMAL
    assert bnb.cost == pytest.approx(full.cost, rel=1e-6)
    for r in (bnb, full):
        assert min_distance_at_samples(r) >= 1.0 - 1e-6
        assert set(r.agents) == {a.name for a in SWAPPERS[:n]}
    # the sampled plan cuts the corner between samples (so the dense check below is not vacuous)
    assert min_distance_between_samples(bnb, problem.dt) < 1.0 - 1e-3


def test_continuous_time_keeps_the_agents_apart_between_samples():
    problem = crossing(2, continuous_time=True)
    bnb, full = solve(problem, "bnb"), solve(problem, "full")
    assert bnb.status is Status.OPTIMAL and full.status is Status.OPTIMAL
    assert bnb.cost == pytest.approx(full.cost, rel=1e-6)
    for r in (bnb, full):
        assert min_distance_between_samples(r, problem.dt) >= 1.0 - 1e-6
        assert r.robustness_continuous >= -1e-6
    assert bnb.cost > solve(crossing(2), "bnb").cost  # dense time costs something here


@pytest.mark.slow
def test_three_agents_in_continuous_time():
    problem = crossing(3, continuous_time=True)
    bnb, full = solve(problem, "bnb"), solve(problem, "full")
    assert bnb.status is Status.OPTIMAL and bnb.cost == pytest.approx(full.cost, rel=1e-6)
    assert min_distance_between_samples(bnb, problem.dt) >= 1.0 - 1e-6


def test_a_doorway_too_narrow_for_both_before_the_deadline_is_infeasible():
    """Each robot alone gets through the door by 3.5 s; both cannot (one has to fall in behind)."""
    data = tomllib.loads(scenario_text("doorway2"))
    data["spec"]["formula"] = ("F[0,3.5] G[0,1] (a.east & b.east) "
                               "& G (!a.wall_north & !a.wall_south & !b.wall_north & !b.wall_south)")
    data["spec"]["horizon"] = 4.5
    team = parse_scenario(data).problem
    for method in ("bnb", "full", "auto"):
        assert solve(team, method).status is Status.INFEASIBLE, method
    alone = copy.deepcopy(data)
    alone["spec"]["formula"] = "F[0,3.5] G[0,1] a.east & G (!a.wall_north & !a.wall_south)"
    assert solve(parse_scenario(alone).problem, "bnb").status is Status.OPTIMAL


@pytest.mark.slow
def test_bnb_commits_separation_rows_only_for_pairs_that_come_close():
    """Two swaps in lanes far apart: the pairs across the lanes never get a row in bnb's LP."""
    robot = double_integrator(2, dt=0.5, position_bounds=(0, 10), velocity_bounds=2.0, input_bounds=1.0)
    regions = {"west": Polytope.box([0.5, 0], [1.5, 10]), "east": Polytope.box([4.5, 0], [5.5, 10])}
    agents = [Agent("a1", [1, 2, 0, 0], formula="F[0,4] G[0,1] east"),
              Agent("a2", [5, 2, 0, 0], formula="F[0,4] G[0,1] west"),
              Agent("b1", [1, 8, 0, 0], formula="F[0,4] G[0,1] east"),
              Agent("b2", [5, 8, 0, 0], formula="F[0,4] G[0,1] west")]
    problem = Problem.multi_agent(agents, regions, separation=1.0, system=robot)
    search = Search(problem, SolverOptions(), "hybrid", True, True)
    search.run(math.inf)
    assert search.best_x is not None
    live = search.lp.live
    rows = {atom.name: int((live[idx[idx >= 0]] >= 0).sum())
            for atom, idx in search.bank.rows.items() if atom.name.startswith("sep.")}
    assert len(rows) == 6 and rows["sep.a1.a2"] > 0 and rows["sep.b1.b2"] > 0
    assert all(v == 0 for k, v in rows.items() if k not in ("sep.a1.a2", "sep.b1.b2")), rows
    r = solve(problem, "bnb")
    assert r.cost == pytest.approx(solve(problem, "full").cost, rel=1e-6)
    assert min_distance_at_samples(r) >= 1.0 - 1e-6


def test_the_stacked_problem_and_its_names():
    problem = Problem.multi_agent(SWAPPERS[:2], LANES, formula="F[0,4] r1.x - r2.x >= 1 & G r1.u0 <= 1",
                                  separation=1.5, system=ROBOT, horizon=5.0)
    assert problem.output_names == ("r1.x", "r1.y", "r2.x", "r2.y")
    assert problem.team.names == ("r1", "r2") and problem.team.separation == 1.5
    assert problem.team.agent("r2").states == (4, 8) and problem.team.agent("r2").inputs == (2, 4)
    assert {"r1.east", "r2.west", "sep.r1.r2"} <= set(problem.regions)
    assert "G r1.u0 <= 1" not in str(problem.formula) and "u0 <= 1" in str(problem.formula)
    sep = problem.regions["sep.r1.r2"]
    y = np.array([0.0, 0.0, 1.2, 0.3])
    assert sep.contains(y) and not sep.contains(np.array([0.0, 0.0, 1.6, 0.0]))
    r = solve(problem)  # auto: full (bnb has no rows for predicates on inputs)
    assert r.ok and r.agent("r1").x.shape == (problem.horizon_steps + 1, 4)
    np.testing.assert_array_equal(r.agent("r2").u, r.u[:, 2:4])
    with pytest.raises(ValueError):
        r.agent("r1").x[0, 0] = 1.0  # read-only views
    with pytest.raises(SpecError, match="no agent is called 'r9'"):
        r.agent("r9")
    assert parse(str(problem.formula)) == problem.formula  # dotted names print and parse back


@pytest.mark.parametrize("kwargs, error, pattern", [
    (dict(agents=[Agent("r1", [1, 3, 0, 0]), Agent("r1", [5, 3, 0, 0])]), SpecError, r"agents\[1\].name.*repeats"),
    (dict(formula="F r3.east"), SpecError, "unknown agent 'r3' in 'r3.east'"),
    (dict(formula="F east"), SpecError, "must name its agent, e.g. 'r1.east'"),
    (dict(agents=[Agent("r1", [1, 3, 0, 0], formula="F r2.east")]), SpecError, "is qualified"),
    (dict(separation=0.0), SpecError, "`separation` must be a positive"),
    (dict(separation=float("nan")), SpecError, "`separation` must be a positive"),
    (dict(agents=[Agent("r1", [1, 3, 0])]), SystemModelError, r"agents\[0\].x0.*4 states"),
    (dict(agents=[Agent("1r", [1, 3, 0, 0])]), SpecError, "identifier"),
    (dict(regions=[Polytope.box([4, 4], [5, 5])]), SpecError, "`regions` must be a mapping"),
    (dict(regions={1: Polytope.box([4, 4], [5, 5])}), SpecError, "region names must be strings"),
    (dict(horizon=float("nan")), SpecError, "`horizon` must be a positive finite time"),
    (dict(horizon=-1.0), SpecError, "`horizon` must be a positive finite time"),
    (dict(agents=[Agent("r1", [1, 3, 0, 0]), Agent("r2", [1, 3, 0, 0, 0, 0], double_integrator(3, dt=0.5))]),
     SystemModelError, "3 outputs, agents\\[0\\] has 2"),
])
def test_bad_team_arguments_name_the_argument(kwargs, error, pattern):
    args = dict(agents=SWAPPERS[:2], regions=LANES, formula=None, separation=1.0, horizon=5.0)
    args.update(kwargs)
    with pytest.raises(error, match=pattern):
        Problem.multi_agent(args.pop("agents"), args.pop("regions"), system=ROBOT, **args)


def _swap2() -> dict:
    return tomllib.loads(scenario_text("swap2"))


def _edit(change):
    data = _swap2()
    change(data)
    return data


@pytest.mark.parametrize("change, pattern", [
    (lambda d: d["agents"][1].update(name="r1"), r"agents\[1\]\.name: = 'r1' repeats the name of agents\[0\]"),
    (lambda d: d["spec"].update(formula="F r3.east"), r"spec\.formula: .*unknown agent 'r3' in 'r3.east'"),
    (lambda d: d["agents"][0].pop("x0"), r"agents\[0\]\.x0: is missing"),
    (lambda d: d["spec"].update(separation=0.0), r"spec\.separation: must be positive"),
    (lambda d: d["spec"].update(separation=float("nan")), r"spec\.separation: must be finite"),
    (lambda d: d["system"].update(x0=[1.0, 5.0, 0.0, 0.0]), r"system\.x0: a team's initial states"),
    (lambda d: d["agents"][1].update(system={"kind": "double_integrator", "dim": 3}, x0=[9.0, 5.0, 0, 0, 0, 0]),
     r"agents\[1\]\.system: has 3 outputs, agents\[0\] has 2"),
    (lambda d: d["agents"][0].update(formula="F[0,8] nowhere"), r"agents\[0\]\.formula: .*unknown region 'nowhere'"),
    (lambda d: d["agents"][0].update(colour="red"), r"agents\[0\]\.colour: unknown key"),
    (lambda d: d.update(events=[{"time": 1.0, "region": "wall_north", "remove": True},
                                {"time": 2.0, "region": "r1.wall_north", "remove": True}]),
     r"events\[1\]\.region: .*shared region.*'r1.wall_north'"),
])
def test_bad_team_keys_give_one_line_errors_from_the_cli(tmp_path, capsys, change, pattern):
    import re

    path = tmp_path / "team.toml"
    path.write_text(_toml(_edit(change)))
    assert main(["solve", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    assert re.search(pattern, err), err


def test_team_json_has_each_agents_trajectory(tmp_path, capsys):
    out = tmp_path / "r.json"
    assert main(["solve", "swap2", "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    agents = data["trajectory"]["agents"]
    N = data["horizon_steps"]
    assert list(agents) == ["r1", "r2"]
    for name, part in agents.items():
        assert set(part) == {"t", "x", "u", "y"}
        assert np.shape(part["x"]) == (N + 1, 4) and np.shape(part["u"]) == (N, 2) and np.shape(part["y"]) == (N + 1, 2)
    assert np.shape(data["trajectory"]["x"]) == (N + 1, 8)
    np.testing.assert_allclose(np.array(data["trajectory"]["y"])[:, 2:], agents["r2"]["y"])
    assert data["team"]["separation"] == 1.0
    assert [a["name"] for a in data["team"]["agents"]] == ["r1", "r2"]
    assert data["team"]["agents"][1] == {"name": "r2", "states": [4, 8], "inputs": [2, 4], "outputs": [2, 4],
                                         "output_names": ["x", "y"]}


@pytest.mark.parametrize("name", ["swap2", "doorway2"])
def test_bundled_team_scenarios_load_and_show(name, capsys):
    sc = load_scenario(name)
    assert isinstance(sc.problem.team, Team) and len(sc.problem.team.names) == 2
    assert main(["show", name]) == 0
    assert "[[agents]]" in capsys.readouterr().out


def _toml(data: dict) -> str:
    """A small TOML writer for the scenario dicts of these tests (tables, arrays of tables, scalars, lists)."""
    def value(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, float) and math.isnan(v):
            return "nan"
        if isinstance(v, (int, float)):
            return repr(v)
        if isinstance(v, str):
            return json.dumps(v)
        if isinstance(v, list):
            return "[" + ", ".join(value(x) for x in v) + "]"
        raise TypeError(type(v))

    lines: list[str] = []

    def table(prefix, t):
        scalars = {k: v for k, v in t.items() if not isinstance(v, dict) and not _is_table_array(v)}
        for k, v in scalars.items():
            lines.append(f"{k} = {value(v)}")
        for k, v in t.items():
            if isinstance(v, dict):
                lines.append(f"[{prefix}{k}]")
                table(f"{prefix}{k}.", v)
            elif _is_table_array(v):
                for item in v:
                    lines.append(f"[[{prefix}{k}]]")
                    table(f"{prefix}{k}.", item)

    table("", data)
    return "\n".join(lines) + "\n"


def _is_table_array(v) -> bool:
    return isinstance(v, list) and bool(v) and all(isinstance(x, dict) for x in v)


def far_lanes(n_pairs: int = 2, N: int = 10) -> Problem:
    """``n_pairs`` head-on swaps in lanes 5 apart: the pairs across lanes never come within 1."""
    robot = double_integrator(2, dt=0.5, position_bounds=([0, 0], [6, 5 * n_pairs]), velocity_bounds=2.0,
                              input_bounds=1.0)
    agents, regions = [], {}
    for i in range(n_pairs):
        yc = 5.0 * i + 2.5
        regions[f"w{i}"] = Polytope.box([0.5, yc - 0.75], [1.5, yc + 0.75])
        regions[f"e{i}"] = Polytope.box([4.5, yc - 0.75], [5.5, yc + 0.75])
        agents += [Agent(f"a{i}", [1, yc, 0, 0], formula=f"F[0,4] G[0,1] e{i}"),
                   Agent(f"b{i}", [5, yc, 0, 0], formula=f"F[0,4] G[0,1] w{i}")]
    return Problem.multi_agent(agents, regions, separation=1.0, system=robot, horizon=N * 0.5)


def test_independence_detection_solves_far_apart_pairs_separately_and_exactly():
    problem = far_lanes(2)
    r = solve(problem, "bnb")
    assert r.status is Status.OPTIMAL and r.bound == pytest.approx(r.cost, rel=1e-9)
    # each robot alone first, then the two head-on pairs merge; the lanes never do
    assert r.extra_stats["groups"] == 2 and r.extra_stats["largest_group"] == 2 and r.extra_stats["merges"] == 2
    stack = solve(problem, "bnb", decompose=False)
    assert stack.status is Status.OPTIMAL and "groups" not in stack.extra_stats
    assert r.cost == pytest.approx(stack.cost, rel=1e-6)
    pair = solve(far_lanes(1), "bnb")  # one lane alone: the team's optimum is twice it
    assert r.cost == pytest.approx(2 * pair.cost, rel=1e-6)
    assert min_distance_at_samples(r) >= 1.0 - 1e-6
    again = solve(problem, "bnb", warm_start=r.warm_start)  # a warm start (the receding horizon's) fits the groups
    assert again.cost == pytest.approx(r.cost, rel=1e-6)


def test_a_joint_formula_keeps_its_agents_in_one_group():
    problem = Problem.multi_agent(SWAPPERS[:2], LANES, formula="F[0,4] r1.x - r2.x >= 3", system=ROBOT,
                                  separation=1.0)
    r = solve(problem, "bnb")
    assert r.status is Status.OPTIMAL and r.extra_stats["merges"] == 0 and r.extra_stats["groups"] == 1
    assert r.cost == pytest.approx(solve(problem, "full").cost, rel=1e-6)


def test_a_group_that_cannot_meet_its_own_formula_makes_the_team_infeasible():
    agents = [SWAPPERS[0], Agent("r2", [5, 3, 0, 0], formula="F[0,1] west")]  # too far to reach in 1 s
    r = solve(Problem.multi_agent(agents, LANES, separation=1.0, system=ROBOT), "bnb")
    assert r.status is Status.INFEASIBLE and "agent r2 cannot meet its part of the formula even on its own" in r.message


def test_a_merged_group_that_cannot_keep_apart_is_not_blamed_on_its_agents_alone():
    # both robots must stay in one small pad together for a while (within F: no cheap proof): each can meet
    # its formula alone, the pair cannot be kept apart (two robots starting too close are refused at once)
    data = _swap2()
    data["regions"]["east"] = {"box": [[8.0, 8.5], [4.75, 5.25]]}
    data["agents"][0].update(x0=[8.25, 3.5, 0.0, 0.0], formula="F[0,3] G[0,5] east")
    data["agents"][1].update(x0=[8.25, 6.5, 0.0, 0.0], formula="F[0,3] G[0,5] east")
    r = solve(parse_scenario(data).problem, "bnb")
    assert r.status is Status.INFEASIBLE
    assert "cannot meet their part of the formula together (kept apart)" in r.message and "on its own" not in r.message




@pytest.mark.slow
@pytest.mark.parametrize("seed", range(12))
def test_random_teams_bnb_groups_stack_and_full_agree(seed):
    try:
        problem = random_team(seed)
    except SpecError as exc:  # two starts too close: refused at once (issue 23); numpy says they are
        agents, _, separation, rho_d = random_team_parts(seed)
        starts = np.array([a.x0[:2] for a in agents])
        least = min(float(np.abs(starts[i] - starts[j]).max()) for i in range(len(starts))
                    for j in range(i + 1, len(starts)))
        assert "apart at the start" in str(exc) and least < separation + np.sqrt(2) * rho_d
        return
    full = solve(problem, "full")
    for r in (solve(problem, "bnb"), solve(problem, "bnb", decompose=False)):
        assert r.status is full.status, (seed, r.status, full.status, r.message)
        if full.status is Status.OPTIMAL:
            assert r.cost == pytest.approx(full.cost, rel=1e-6)
            assert min_distance_at_samples(r) >= problem.team.separation + np.sqrt(2) * problem.rho_d - 1e-6


@pytest.mark.slow
def test_an_event_changes_a_shared_region_for_every_agent_and_rhc_avoids_it():
    from mtlmilp.control.rhc import controller_for_scenario

    data = _swap2()
    data["events"] = [{"time": 2.0, "region": "rock", "box": [[4.5, 5.5], [4.5, 5.5]]}]
    for agent in data["agents"]:
        agent["formula"] += " & G !rock"
    sc = parse_scenario(data)
    assert [(e.time, e.region) for e in sc.events] == [(2.0, "r1.rock"), (2.0, "r2.rock")]
    assert sc.events[1].polytope.dim == 4 and set(sc.placeholders) == {"r1.rock", "r2.rock"}
    run = controller_for_scenario(sc, method="bnb", budget=10.0).run()
    assert run.ok
    y = run.y
    for part in (y[4:, :2], y[4:, 2:]):  # from the event on, neither robot is inside the rock
        assert not np.any(np.all((part > 4.5 + 1e-6) & (part < 5.5 - 1e-6), axis=1))
    assert np.abs(y[:, :2] - y[:, 2:]).max(axis=1).min() >= 1.0 - 1e-6
    data["agents"][0]["formula"] = "F[0,8] G[0,1] rock"  # only an event defines it: it may not be a goal
    with pytest.raises(Exception, match="occurs positively but only an event defines it"):
        parse_scenario(data)


def test_separation_without_agents_is_refused():
    data = tomllib.loads(scenario_text("phi1"))
    data["spec"]["separation"] = 1.0
    with pytest.raises(Exception, match=r"spec\.separation: needs a team"):
        parse_scenario(data)


def test_full_on_gurobi_agrees_where_the_licence_allows():
    pytest.importorskip("gurobipy")
    from mtlmilp.errors import SolverLicenseError

    problem = crossing(2)
    try:
        r = solve(problem, "full", solver="gurobi")
    except SolverLicenseError as exc:  # the pip licence's size limit
        pytest.skip(str(exc))
    assert r.status is Status.OPTIMAL and r.cost == pytest.approx(solve(problem, "bnb").cost, rel=1e-6)


@pytest.mark.parametrize("time_limit", [0.3, 1.0])
def test_a_team_under_a_time_limit_keeps_its_answer_honest(time_limit):
    """Independence detection gets half the limit, then one search over the stack (anytime) the rest."""
    problem = crossing(3)
    r = solve(problem, "bnb", time_limit=time_limit)
    assert r.status in (Status.OPTIMAL, Status.FEASIBLE, Status.TIME_LIMIT), (r.status, r.message)
    if r.ok:
        assert min_distance_at_samples(r) >= 1.0 - 1e-6
    if not r.status.proven:
        assert "then one search over the stack" in r.message
    if r.status is Status.OPTIMAL:
        assert r.cost == pytest.approx(solve(problem, "bnb").cost, rel=1e-6)
