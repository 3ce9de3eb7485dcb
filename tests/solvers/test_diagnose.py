"""The infeasibility diagnosis names the cause: a region emptied by rho_d (with the largest rho_d that keeps
it), x0 inside an obstacle, a deadline shorter than the travel time, a linear atom false at step 0, the
part of the formula that cannot be met; and never a cause for a feasible problem."""

from __future__ import annotations

import numpy as np
import pytest
from mtlmilp import Problem, solve
from mtlmilp.cli import main
from mtlmilp.scenarios import list_scenarios, load_scenario
from mtlmilp.diagnose import explain_infeasible, reachable_output_box
from mtlmilp.systems import double_integrator

from user_scenarios import WAREHOUSE, write_scenario as _write


@pytest.mark.parametrize("method", ["bnb", "full", "critical"])
def test_a_rho_d_that_empties_a_region_names_it_and_the_largest_rho_d(tmp_path, method):
    sc = load_scenario(_write(tmp_path, WAREHOUSE, robustness="robustness = 0.6"))
    res = solve(sc.problem, method)
    assert res.status.value == "infeasible"
    assert "region 'pickup' is empty once shrunk by rho_d = 0.6" in res.message
    assert "the largest rho_d it allows is 0.5" in res.message


def test_x0_inside_a_shelf_is_named(tmp_path):
    sc = load_scenario(_write(tmp_path, WAREHOUSE, x0="x0 = [4.0, 1.0, 0.0, 0.0]"))
    res = solve(sc.problem)
    assert res.status.value == "infeasible"
    assert "'G !shelf' cannot be met: at t = 0 the output (4, 1) is inside region 'shelf'" in res.message


def test_a_deadline_shorter_than_the_travel_time_is_named(tmp_path):
    sc = load_scenario(_write(tmp_path, WAREHOUSE, formula='formula = "F[0,3] pickup"'))
    res = solve(sc.problem)
    assert res.status.value == "infeasible"
    assert "'F[0,3] pickup' cannot be met: the outputs cannot be in region 'pickup'" in res.message
    assert "between t = 0 s and 3 s" in res.message
    # the stated bound is a true lower bound of the travel time: 7.1 - 1 = 6.1 m at <= 1 m/s needs > 6 s
    cause = explain_infeasible(sc.problem)
    assert cause is not None and cause.atom == "pickup"


def test_a_linear_atom_false_at_step_0_is_named():
    robot = double_integrator(1, dt=0.5, position_bounds=(0, 10), velocity_bounds=(-1, 1), input_bounds=(-1, 1))
    problem = Problem.create(robot, [2.0, 0.0], "x >= 3 & F[0,2] x >= 5", {}, rho_d=0.0)
    cause = explain_infeasible(problem)
    assert cause is not None and cause.part == "x >= 3" and "at t = 0 the output (2)" in cause.reason
    assert solve(problem).status.value == "infeasible"


def test_the_diagnosis_never_claims_a_cause_for_a_feasible_problem():
    """Every bundled scenario that has a solution: no 'proof' of infeasibility (the checks are sound)."""
    for name in list_scenarios():
        if name == "infeasible":
            continue
        sc = load_scenario(name)
        assert explain_infeasible(sc.problem) is None, name


def test_reachable_box_contains_simulated_trajectories():
    """An independent check of the interval bound: random admissible inputs stay inside it."""
    rng = np.random.default_rng(3)
    sc = load_scenario("phi2")
    P = sc.problem
    lo, hi = reachable_output_box(P)
    sysm = P.system
    for _ in range(30):
        u = rng.uniform(sysm.input_lower, sysm.input_upper, size=(P.horizon_steps, sysm.n_inputs))
        x = sysm.simulate(P.x0, u)
        inside = np.all((x >= sysm.state_lower - 1e-9) & (x <= sysm.state_upper + 1e-9), axis=1)
        k_end = int(np.argmin(inside)) if not inside.all() else len(x)  # up to the first state-bound violation
        y = P.outputs(x)[:k_end]
        assert np.all(y >= lo[:k_end] - 1e-9) and np.all(y <= hi[:k_end] + 1e-9)


def test_otherwise_the_part_of_the_formula_that_cannot_be_met_is_named(tmp_path, capsys):
    """No cheap cause: the CLI solves parts of the formula (exact method) and names the pair that conflicts."""
    from mtlmilp.solvers.explain import conflicting_parts

    path = _write(tmp_path, WAREHOUSE, formula='formula = "G !shelf & G[9,10] pickup & G[0,10] (x >= 0)"')
    sc = load_scenario(path)
    assert explain_infeasible(sc.problem) is None  # nothing cheap proves it
    assert main(["solve", path]) == 3
    out = capsys.readouterr().out
    assert "'G !shelf' and 'G[9,10] pickup' cannot both be met (each can on its own)" in out
    # each part alone is feasible, as the message says (checked independently of the search)
    for part in ("G !shelf", "G[9,10] pickup"):
        alone = Problem.create(sc.problem.system, sc.problem.x0, part, sc.problem.regions, rho_d=0.1, horizon=10)
        assert solve(alone, "full").ok
    assert conflicting_parts(load_scenario("phi1").problem) is None  # feasible: no conflict to name
