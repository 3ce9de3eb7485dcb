"""Predicates on inputs (``u0 <= 0.5``, stlpy's ``D`` matrix): parser, monitor, encoders, verification, refusal by bnb."""

from __future__ import annotations

import numpy as np
import pytest

from mtlmilp import Problem, SpecError, solve
from mtlmilp.cli import main
from mtlmilp.scenarios import load_scenario
from mtlmilp.diagnose import explain_infeasible
from mtlmilp.systems import double_integrator

PHI1 = "G !unsafe & G[8.5,10] goal"


def _phi1(formula: str, rho_d: float = 0.5, system=None) -> Problem:
    base = load_scenario("phi1").problem
    return Problem.create(system or base.system, base.x0, formula, base.regions, rho_d=rho_d, horizon=10)


@pytest.mark.slow
@pytest.mark.parametrize("method,encoding", [("full", None), ("full", "robustness"), ("critical", None)])
def test_always_on_an_input_equals_tighter_input_bounds(method, encoding):
    """An independent oracle: G |u0| <= 0.9 with rho_d = 0.5 is the input bound |u0| <= 0.4 at every step."""
    with_atoms = solve(_phi1(f"{PHI1} & G (u0 <= 0.9 & u0 >= -0.9)"), method, encoding=encoding)
    tight = double_integrator(2, dt=0.5, position_bounds=(0, 10), velocity_bounds=(-2, 2), input_bounds=(-1, 1))
    tight = type(tight)(A=tight.A, B=tight.B, C=tight.C, dt=tight.dt, state_lower=tight.state_lower,
                        state_upper=tight.state_upper, input_lower=[-0.4, -1.0], input_upper=[0.4, 1.0])
    bounded = solve(_phi1(PHI1, system=tight), "full")
    assert with_atoms.status.value == bounded.status.value == "optimal"
    assert with_atoms.cost == pytest.approx(bounded.cost, abs=1e-6)
    assert with_atoms.cost > solve(_phi1(PHI1), "full").cost + 0.1  # the cap costs something
    assert np.abs(with_atoms.u[:, 0]).max() <= 0.4 + 1e-7
    assert with_atoms.robustness >= 0.5 - 1e-6  # judged by the monitor on outputs and inputs


def test_eventually_on_an_input_and_the_held_last_input():
    problem = _phi1(f"{PHI1} & F[0,2] (u1 >= 0.2) & G[10,10] (u0 >= -0.7)", rho_d=0.1)
    res = solve(problem, "full")
    assert res.ok
    # checked on the raw inputs, not with the monitor: some u1 in steps 0..4 is >= 0.3, and the input
    # held at t = 10 s (u_{N-1}) is >= -0.6
    assert res.u[:5, 1].max() >= 0.3 - 1e-7
    assert res.u[-1, 0] >= -0.6 - 1e-7
    sig = problem.signal(res.y, res.u)
    assert sig.shape == (21, 4) and np.allclose(sig[-1, 2:], res.u[-1])


def test_bnb_refuses_input_predicates_and_auto_picks_full(capsys):
    problem = _phi1(f"{PHI1} & G (u0 <= 0.9)")
    with pytest.raises(SpecError, match=r"method 'bnb' supports atoms over outputs only.*use method 'full'"):
        solve(problem, "bnb")
    assert solve(problem).method == "full"
    assert solve(_phi1(PHI1)).method == "bnb"  # formulas over outputs only: unchanged


def test_unknown_names_list_outputs_and_inputs():
    with pytest.raises(SpecError, match=r"unknown output 'u2' in the formula \(outputs: x, y; inputs: u0, u1\)"):
        _phi1(f"{PHI1} & G (u2 <= 1)")


def test_an_unreachable_input_threshold_is_named():
    problem = _phi1(f"{PHI1} & F[0,2] (u0 >= 1.5)", rho_d=0.0)
    cause = explain_infeasible(problem)
    assert cause is not None and cause.atom == "u0 >= 1.5"
    assert solve(problem).status.value == "infeasible"


def test_cli_scenario_with_an_input_predicate_solves_and_runs_rhc(tmp_path, capsys):
    path = tmp_path / "capped.toml"
    from mtlmilp.scenarios import scenario_text

    path.write_text(scenario_text("phi1").replace('formula = "G !unsafe & G[8.5,10] goal"',
                                              'formula = "G !unsafe & G[8.5,10] goal & G[0,3] (u0 <= 0.8)"'))
    assert main(["solve", str(path), "--method", "bnb"]) == 2
    assert "predicates on inputs" in capsys.readouterr().err
    assert main(["solve", str(path)]) == 0
    assert "method full" in capsys.readouterr().out
    assert main(["rhc", str(path)]) == 0
    assert "method full" in capsys.readouterr().out
