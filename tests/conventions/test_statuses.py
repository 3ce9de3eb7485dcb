"""Statuses that say what was proven: the str enum, `not_found` and its exit code, the controller's enums."""

from __future__ import annotations

import json

import pytest

from mtlmilp import Polytope, Problem, Status, solve
from mtlmilp.cli import EXIT_CODES_HELP, EXIT_NOT_FOUND, main
from mtlmilp.systems import double_integrator

# outside the G/& fragment: the branch closest to the zero trajectory (a, emptied by rho_d) is chosen first,
# so MILP-cur becomes infeasible although b is reachable (the issue 12 reproducer)
UNPROVEN_TOML = """
name = "unproven"
dt = 0.5

[system]
kind = "double_integrator"
dim = 1
x0 = [0.0, 0.0]
state_lower = [-5.0, -2.0]
state_upper = [5.0, 2.0]
input_lower = [-1.0]
input_upper = [1.0]

[regions.a]
box = [[0.1, 0.2]]

[regions.b]
box = [[1.0, 1.5]]

[spec]
formula = "F[0,2] (a | b)"
robustness = 0.1
"""


def _unproven_problem():
    sysm = double_integrator(1, 0.5, position_bounds=(-5, 5), velocity_bounds=(-2, 2), input_bounds=(-1, 1))
    regions = {"a": Polytope.box([0.1], [0.2]), "b": Polytope.box([1.0], [1.5])}
    return Problem.create(sysm, [0.0, 0.0], "F[0,2] (a | b)", regions, rho_d=0.1)


def test_status_is_a_str_enum():
    assert Status.OPTIMAL == "optimal" and str(Status.NOT_FOUND) == "not_found"
    assert f"{Status.TIME_LIMIT:<12}|" == "time_limit  |"
    assert json.dumps({"s": Status.INFEASIBLE}) == '{"s": "infeasible"}'
    assert Status.OPTIMAL.proven and Status.INFEASIBLE.proven
    assert not Status.NOT_FOUND.proven and not Status.FEASIBLE.proven and not Status.NOT_FOUND.has_solution


def test_critical_outside_the_fragment_proves_nothing_when_it_finds_nothing():
    problem = _unproven_problem()
    crit = solve(problem, "critical")
    assert crit.status == "not_found" and "does not prove" in crit.message
    exact = solve(problem, "full")
    assert exact.status is Status.OPTIMAL and exact.ok  # the problem was feasible all along
    assert solve(problem, "bnb").status is Status.OPTIMAL


def test_critical_inside_the_fragment_still_proves_infeasibility():
    sysm = double_integrator(1, 0.5, position_bounds=(-5, 5), velocity_bounds=(-2, 2), input_bounds=(-1, 1))
    problem = Problem.create(sysm, [0.0, 0.0], "G[0,2] a", {"a": Polytope.box([0.1], [0.2])}, rho_d=0.1)
    assert solve(problem, "critical").status is Status.INFEASIBLE
    assert solve(problem, "full").status is Status.INFEASIBLE


def test_not_found_has_its_own_documented_exit_code(tmp_path, capsys):
    path = tmp_path / "unproven.toml"
    path.write_text(UNPROVEN_TOML)
    assert main(["solve", str(path), "--method", "critical", "--json", str(tmp_path / "r.json")]) == EXIT_NOT_FOUND
    assert "not_found" in capsys.readouterr().out
    assert json.loads((tmp_path / "r.json").read_text())["status"] == "not_found"
    assert main(["solve", str(path), "--method", "full"]) == 0
    assert f"  {EXIT_NOT_FOUND}  no solution found, nothing proven" in EXIT_CODES_HELP
    assert main(["solve", "--help"]) == 0
    assert "not_found" in capsys.readouterr().out


def test_bnb_keeps_counters_out_of_raw_status_and_prints_no_encoding(capsys):
    result = solve(_unproven_problem(), "bnb")
    assert result.raw_status == "" and result.encoding is None
    assert set(result.extra_stats) == {"lp_s", "monitor_s", "conflicts", "resolvents", "nogoods", "pruned_by_nogood",
                                       "pruned_by_box", "heuristic_nodes", "hull_blocks", "hull_rows"}
    assert result.to_dict()["extra_stats"]["lp_s"] >= 0
    assert main(["solve", "phi1", "--method", "bnb"]) == 0
    assert "encoding None" not in capsys.readouterr().out


def test_controller_statuses_are_enums_with_the_same_json():
    from mtlmilp.control import RunVerdict, StepStatus, controller_for_scenario
    from mtlmilp.scenarios import load_scenario

    result = controller_for_scenario(load_scenario("phi1")).run()
    assert result.status is RunVerdict.SATISFIED and result.status == "satisfied"
    assert all(isinstance(s.status, StepStatus) for s in result.steps)
    data = json.loads(json.dumps(result.to_dict()))
    assert data["status"] == "satisfied"
    assert {s["status"] for s in data["steps"]} <= {m.value for m in StepStatus}


@pytest.mark.parametrize("status", list(Status))
def test_every_status_has_an_exit_code(status):
    from mtlmilp.cli.solve import STATUS_EXIT

    assert status in STATUS_EXIT
