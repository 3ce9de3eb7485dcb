"""Continuous time never says ``infeasible`` without proof (issue 24): an infeasible strengthened problem is
``not_found`` when the sampled problem has a plan, and ``infeasible`` only when the sampled one is too."""

from __future__ import annotations

import numpy as np
import pytest

import mtlmilp
from mtlmilp import Problem, Status, solve
from mtlmilp.cli import EXIT_NOT_FOUND, main
from mtlmilp.systems import double_integrator

ROBOT = double_integrator(1, dt=0.5, position_bounds=(-10, 10), velocity_bounds=(-2, 2), input_bounds=(-1, 1))


def _braking(x0=0.6, floor="x >= 0", rho_d=0.1, horizon=2.0):
    """From x = 0.6 at -1 m/s, full braking (u = +1 for 1 s) comes to rest at x = 0.1 = rho_d above the floor.

    That plan's path is monotone, so its dense robustness is 0.1 >= rho_d: a certified plan exists.  The
    strengthening asks for the arc-vs-chord margin dt^2/8 = 0.03125 at every sample, which no input can give.
    """
    return Problem.create(ROBOT, [x0, -1.0], f"G ({floor})", rho_d=rho_d, horizon=horizon, continuous_time=True)


def test_the_braking_plan_is_certified_densely():
    """The oracle of the test below: the plan exists and the dense monitor certifies it."""
    p = _braking()
    u = np.ones((p.horizon_steps, 1))
    u[2:] = 0.0  # at rest from t = 1 s
    x = [np.array([0.6, -1.0])]
    for k in range(p.horizon_steps):
        x.append(ROBOT.A @ x[-1] + ROBOT.B @ u[k])
    x = np.array(x)
    assert x[-1] == pytest.approx([0.1, 0.0])
    dense = mtlmilp.robustness("G (x >= 0)", x, dt=0.5, continuous_time=True, system=ROBOT, inputs=u)
    assert dense.value >= 0.1 - 1e-9


@pytest.mark.parametrize("method", ["bnb", "full"])
def test_an_infeasible_strengthening_with_a_feasible_sampled_problem_is_not_found(method):
    p = _braking()
    res = solve(p, method)
    assert res.status is Status.NOT_FOUND, res.message
    assert "sampled problem is feasible" in res.message and "between-sample guarantee" in res.message
    sampled = solve(replace_continuous(p, False), method)
    assert sampled.status is Status.OPTIMAL and res.bound == pytest.approx(sampled.cost)


def test_infeasible_stands_when_the_sampled_problem_is_infeasible_too():
    p = _braking(floor="x >= 0.4")  # braking stops at 0.1: even the samples cannot keep 0.1 above 0.4
    res = solve(p, "bnb")
    assert res.status is Status.INFEASIBLE and "sampled problem is infeasible too" in res.message
    assert solve(replace_continuous(p, False), "bnb").status is Status.INFEASIBLE


def test_the_cli_exits_not_found_in_one_line(tmp_path, capsys):
    path = tmp_path / "brake.toml"
    path.write_text("""name = "brake"
dt = 0.5
[system]
kind = "double_integrator"
dim = 1
x0 = [0.6, -1.0]
state_lower = [-10.0, -2.0]
state_upper = [10.0, 2.0]
input_lower = [-1.0]
input_upper = [1.0]
[spec]
formula = "G (x >= 0)"
robustness = 0.1
horizon = 2.0
""")
    assert main(["solve", str(path), "--continuous-time", "--method", "bnb"]) == EXIT_NOT_FOUND
    out = capsys.readouterr()
    assert "not_found" in out.out + out.err and "Traceback" not in out.err


def replace_continuous(problem, flag):
    from dataclasses import replace

    return replace(problem, continuous_time=flag)
