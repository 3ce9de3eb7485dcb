"""One validator for a Problem: create, direct construction and dataclasses.replace all pass through it."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from mtlmilp import Polytope, Problem
from mtlmilp.errors import SpecError, SystemModelError
from mtlmilp.systems import DiscreteSystem, double_integrator


@pytest.fixture
def problem():
    sysm = double_integrator(1, 0.5, position_bounds=(0, 4), velocity_bounds=(-1, 1), input_bounds=(-1, 1))
    return Problem.create(sysm, [0.5, 0.0], "F[0,2] goal", {"goal": Polytope.box([1.0], [2.0])}, rho_d=0.1,
                          state_weights=[1.0, 0.0], x_ref=[1.5, 0.0])


@pytest.mark.parametrize("change, error, words", [
    ({"x0": [9.0, 0.0]}, SystemModelError, r"`x0\[0\]` = 9 is outside the state bounds \[0, 4\]"),
    ({"x0": [0.5]}, SystemModelError, "`x0` has 1 entries, the system has 2 states"),
    ({"x0": [np.nan, 0.0]}, SystemModelError, "`x0` must be finite"),
    ({"rho_d": -1.0}, SpecError, "rho_d must be >= 0"),
    ({"rho_d": float("inf")}, SpecError, "finite number"),
    ({"rho_d": True}, SpecError, "finite number"),
    ({"horizon_steps": 0}, SpecError, "at least one sample step"),
    ({"horizon_steps": 2.5}, SpecError, "`horizon_steps` must be an integer"),
    ({"x_ref": [np.nan, 0.0]}, SystemModelError, "`x_ref` must be finite"),
    ({"x_ref": [1.0, 2.0, 3.0]}, SystemModelError, r"`x_ref` has shape \(3,\)"),
    ({"input_weights": [-1.0]}, SystemModelError, r"`input_weights\[0\]` must be non-negative"),
    ({"state_weights": [1.0]}, SystemModelError, "`state_weights` has 1 entries, expected 2"),
    ({"fixed_inputs": np.zeros((9, 1))}, SystemModelError, "9 fixed inputs, but the horizon has only 4 steps"),
    ({"regions": {"goal": Polytope.box([0, 0], [1, 1])}}, SpecError, "region 'goal' is 2-dimensional"),
    ({"regions": {}}, SpecError, "goal"),
    ({"system": object()}, SystemModelError, "DiscreteSystem protocol"),
])
def test_replace_and_direct_construction_cannot_skip_validation(problem, change, error, words):
    with pytest.raises(error, match=words):
        dataclasses.replace(problem, **change)
    fields = {f.name: getattr(problem, f.name) for f in dataclasses.fields(problem) if f.init}
    with pytest.raises(error, match=words):
        Problem(**{**fields, **change})


def test_arrays_are_private_read_only_copies(problem):
    x0 = np.array([0.5, 0.0])
    p = dataclasses.replace(problem, x0=x0)
    x0[0] = 3.0
    assert p.x0[0] == 0.5
    for arr in (p.x0, p.state_weights, p.x_ref):
        with pytest.raises(ValueError):
            arr[0] = 1.0


def test_numpy_scalars_are_numbers(problem):
    p = Problem.create(problem.system, problem.x0, "F[0,2] goal", problem.regions, rho_d=np.float32(0.25),
                       horizon=np.int64(3))
    assert type(p.rho_d) is float and p.rho_d == pytest.approx(0.25)
    assert type(p.horizon_steps) is int and p.horizon_steps == 6
    q = dataclasses.replace(p, horizon_steps=np.int64(8))
    assert type(q.horizon_steps) is int and q.horizon_steps == 8
    with pytest.raises(SpecError, match="finite number of seconds"):
        Problem.create(problem.system, problem.x0, "F[0,2] goal", problem.regions, horizon=True)


def test_the_system_protocol_includes_C(problem):
    assert isinstance(problem.system, DiscreteSystem)

    class NoOutputs:  # everything the protocol names but C
        n_states = n_inputs = n_outputs = 1
        dt = 1.0
        state_lower = state_upper = input_lower = input_upper = np.zeros(1)
        output_names = ("x",)

        def output_bounds(self):
            return np.zeros(1), np.zeros(1)

    assert not isinstance(NoOutputs(), DiscreteSystem)
    with pytest.raises(SystemModelError, match="DiscreteSystem protocol"):
        Problem.create(NoOutputs(), [0.0], "true", horizon=1.0)


def test_region_history_is_checked_by_the_validator_too(problem):
    goal2 = Polytope.box([1.5], [2.5])
    ok = dataclasses.replace(problem, region_history={"goal": [(np.int64(2), goal2)]})
    assert ok.region_history == {"goal": ((2, goal2.renamed("goal")),)}
    with pytest.raises(SpecError, match=r"history step 99 is outside 1 \.\. 4"):
        dataclasses.replace(problem, region_history={"goal": [(99, goal2)]})
    with pytest.raises(SpecError, match="which the problem does not have"):
        dataclasses.replace(problem, region_history={"door": [(1, goal2)]})
