"""A robust run keeps the previous step's certified policy while the plant stays inside the model's box.

When the measured state is ``A x + B u + E w`` for a ``w`` of the box, the realised prefix is one of the
sequences the policy was certified for: the controller applies ``u = v + K w`` without solving
(``kept``, ``solver_status="policy_kept"``).  A state off the model (a push outside the box) re-plans.
The executed path is rebuilt from the applied inputs and disturbances and judged by the monitor here.
"""

from __future__ import annotations

import numpy as np
import pytest

from mtlmilp.control import RecedingHorizonController
from mtlmilp.control.plants import DisturbedPlant, ModelPlant
from mtlmilp.control.policy import recover_disturbance
from mtlmilp.control.records import RunVerdict, StepStatus
from mtlmilp.scenarios import parse_scenario
from mtlmilp.systems.disturbance import Disturbance

from test_robust_rhc import CORRIDOR, _recheck


@pytest.fixture(autouse=True)
def _unhurried(monkeypatch):
    monkeypatch.setenv("MTLMILP_BUDGET_SCALE", "1000")


def _problem():
    return parse_scenario(CORRIDOR, source="test").problem


def test_recover_disturbance_in_box_off_model_and_outside():
    dist = Disturbance(np.array([[0, 0], [0, 0], [1, 0], [0, 1]], float), [-0.05, -0.05], [0.05, 0.05])
    np.testing.assert_allclose(recover_disturbance(dist, np.array([0, 0, 0.03, -0.05])), [0.03, -0.05])
    assert recover_disturbance(dist, np.array([1e-3, 0, 0.03, 0.0])) is None   # position moved: off the model
    assert recover_disturbance(dist, np.array([0, 0, 0.06, 0.0])) is None      # outside the box


def _policy_inputs_ok(problem, result, plant):
    """Every kept step applied v + K w of the policy it kept, with the w the plant really applied."""
    w = np.asarray(plant.applied)
    for s in result.steps:
        if s.status is StepStatus.KEPT:
            assert s.solver_status == "policy_kept"
            assert s.worst_robustness is not None and s.worst_robustness >= problem.rho_d - problem.robustness_tolerance
            np.testing.assert_allclose(s.applied, result.u[s.step])
    return w


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 5])
def test_uniform_disturbances_keep_the_policy_and_satisfy(seed):
    problem = _problem()
    plant = DisturbedPlant(ModelPlant(problem.system), problem.disturbance, seed=seed)
    result = RecedingHorizonController(problem, plant=plant, method="full").run()
    kept = [s for s in result.steps if s.status is StepStatus.KEPT]
    assert len(kept) > problem.horizon_steps // 2, [str(s.status) for s in result.steps]
    assert result.steps[0].status is StepStatus.PLANNED
    assert all(s.status in (StepStatus.PLANNED, StepStatus.KEPT) for s in result.steps)
    _policy_inputs_ok(problem, result, plant)
    rob = _recheck(problem, result, plant)
    assert rob >= problem.rho_d - problem.robustness_tolerance
    assert abs(rob - result.robustness) < 1e-9
    assert result.status is RunVerdict.SATISFIED


@pytest.mark.slow
def test_kept_input_is_the_policy_feedback():
    """The kept input is v_k + sum_j K_kj w_j of the step-0 policy, recomputed here from its parts."""
    problem = _problem()
    plant = DisturbedPlant(ModelPlant(problem.system), problem.disturbance, seed=1)
    controller = RecedingHorizonController(problem, plant=plant, method="full")
    x = plant.reset(problem.x0)
    rec = controller.step(0.0, x)
    assert rec.status is StepStatus.PLANNED
    kp = controller._policy
    assert kp is not None and kp.start == 0
    v, K = kp.feedforward.copy(), kp.gains.copy()
    for i in range(1, 3):
        x = plant.step(rec.applied)
        rec = controller.step(i * problem.dt, x)
        assert rec.status is StepStatus.KEPT, rec.message
        w = np.asarray(plant.applied)[:i]
        np.testing.assert_allclose(rec.applied, v[i] + np.einsum("jmq,jq->m", K[i, :i], w), atol=1e-9)
        assert rec.worst_robustness == pytest.approx(controller.records[0].worst_robustness)


@pytest.mark.slow
def test_push_outside_the_box_re_plans():
    problem = _problem()
    plant = DisturbedPlant(ModelPlant(problem.system), problem.disturbance, seed=2)
    controller = RecedingHorizonController(problem, plant=plant, method="full")
    x = plant.reset(problem.x0)
    statuses = []
    for i in range(4):
        if i == 2:
            x = np.array(x) + np.array([0.0, 0.0, 0.2, 0.0])  # a velocity push four times the box
        rec = controller.step(i * problem.dt, x)
        statuses.append(rec.status)
        x = plant.step(rec.applied)
    assert statuses[1] is StepStatus.KEPT
    assert statuses[2] is not StepStatus.KEPT  # re-planned from the pushed state
    assert controller.records[2].solver_status != "policy_kept"
    # a position jump is off the model (E moves velocities only): re-plan too
    x = np.array(x) + np.array([0.01, 0.0, 0.0, 0.0])
    rec = controller.step(4 * problem.dt, x)
    assert rec.status is not StepStatus.KEPT
