"""The controller needs a linear model (it simulates it, augments it with a disturbance input and brakes
on it): a problem over an MLD system is refused when the controller is made, with a typed error.

Regression: with a plant of its own, an MLD problem used to pass the constructor and fail at the first
step with ``AttributeError: 'MLDSystem' object has no attribute 'B'`` (issue 26, the type checker's
errors in control/rhc.py).
"""

import numpy as np
import pytest

from mtlmilp import Polytope, Problem
from mtlmilp.control import RecedingHorizonController
from mtlmilp.errors import ControllerError, MtlMilpError
from mtlmilp.systems import MLDSystem, double_integrator


class HoldPlant:
    """A plant of the caller's own: it stays where it is."""

    name = "hold"

    def reset(self, x0):
        self.x = np.asarray(x0, float)
        return self.x

    def step(self, u):
        return self.x


def mld_problem():
    sysm = MLDSystem(A=[[1.0]], B1=[[1.0]], C=[[1.0]], dt=1.0, state_lower=[-5.0], state_upper=[5.0],
                     input_lower=[-1.0], input_upper=[1.0])
    return Problem.create(sysm, [0.0], "F[0,3] goal", {"goal": Polytope.box([2.0], [3.0])})


@pytest.mark.parametrize("plant", ["model", HoldPlant()])
def test_an_mld_problem_is_refused_when_the_controller_is_made(plant):
    P = mld_problem()
    with pytest.raises(ControllerError, match="needs a linear model.*MLDSystem") as info:
        RecedingHorizonController(P, plant=plant, method="full")
    assert isinstance(info.value, (MtlMilpError, ValueError))


def test_a_linear_problem_gives_the_controller_its_model():
    sysm = double_integrator(1, 1.0, position_bounds=(-5, 5), velocity_bounds=(-2, 2), input_bounds=(-1, 1))
    P = Problem.create(sysm, [0.0, 0.0], "F[0,3] goal", {"goal": Polytope.box([1.0], [2.0])})
    c = RecedingHorizonController(P, plant=HoldPlant(), method="full", strict_budget=False, budget=60.0)
    assert c.model is P.system
    rec = c.step(0.0, P.x0)  # the first step runs (it used to be the step that raised for an MLD system)
    # by hand: x1 = A x0 + B u0 with the applied input, as the controller predicts it
    assert np.allclose(c._x[1], sysm.A @ P.x0 + sysm.B @ rec.applied)
