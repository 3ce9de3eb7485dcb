"""Continuous time never says ``infeasible`` without proof (issue 24): an infeasible strengthened problem is
``not_found`` when the sampled problem has a plan, and ``infeasible`` only when the sampled one is too."""

from __future__ import annotations

import numpy as np
import pytest

import mtlmilp
from mtlmilp import Problem, Status, solve
from mtlmilp.cli import EXIT_NOT_FOUND, main
from mtlmilp.systems import double_integrator

ROBOT = double_integrator(1, dt=1.0, position_bounds=(-10, 10), velocity_bounds=(-2, 2), input_bounds=(-1, 1))


def _braking(x0=0.225, floor="x >= 0", rho_d=0.1, horizon=3.0):
    """From x = 0.225 at -0.5 m/s, full braking (u = +1) comes to rest at t = 0.5 s, at x = 0.1 = rho_d above
    the floor: mid-step, so no sample sees the lowest point.

    That plan's dense robustness is 0.1 >= rho_d: a certified plan exists.  The strengthening asks for the
    arc's Bézier control point p_0 + v_0 dt/2 = -0.025 to keep rho_d too, which no input can give (the
    control points bound the arc, they are not on it).  Before issue 24's arcs this was the reproducer
    that stopped at rest exactly at the margin; that one now solves (tests/reductions/test_dense_time.py).
    """
    return Problem.create(ROBOT, [x0, -0.5], f"G ({floor})", rho_d=rho_d, horizon=horizon, continuous_time=True)


def test_the_braking_plan_is_certified_densely():
    """The oracle of the test below: the plan exists and the dense monitor certifies it."""
    p = _braking()
    u = np.ones((p.horizon_steps, 1))
    u[1:] = -1.0 / 3.0  # after the bounce: back to rest by t = 3 s... any input, the floor is far
    x = [np.array([0.225, -0.5])]
    for k in range(p.horizon_steps):
        x.append(ROBOT.A @ x[-1] + ROBOT.B @ u[k])
    x = np.array(x)
    dense = mtlmilp.robustness("G (x >= 0)", x, dt=1.0, continuous_time=True, system=ROBOT, inputs=u)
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
    p = _braking(floor="x >= 0.3")  # x0 = 0.225 is below 0.3 + rho_d: even the samples cannot keep it
    res = solve(p, "bnb")
    assert res.status is Status.INFEASIBLE and "sampled problem is infeasible too" in res.message
    assert solve(replace_continuous(p, False), "bnb").status is Status.INFEASIBLE


def test_the_cli_exits_not_found_in_one_line(tmp_path, capsys):
    path = tmp_path / "brake.toml"
    path.write_text("""name = "brake"
dt = 1.0
[system]
kind = "double_integrator"
dim = 1
x0 = [0.225, -0.5]
state_lower = [-10.0, -2.0]
state_upper = [10.0, 2.0]
input_lower = [-1.0]
input_upper = [1.0]
[spec]
formula = "G (x >= 0)"
robustness = 0.1
horizon = 3.0
""")
    assert main(["solve", str(path), "--continuous-time", "--method", "bnb"]) == EXIT_NOT_FOUND
    out = capsys.readouterr()
    assert "not_found" in out.out + out.err and "Traceback" not in out.err


def replace_continuous(problem, flag):
    from dataclasses import replace

    return replace(problem, continuous_time=flag)
