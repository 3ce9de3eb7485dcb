"""Receding-horizon control of a robust problem: a certified robust re-plan from every measured state.

The plant is the model pushed by ``E w_k`` (:class:`DisturbedPlant`), uniformly in the box or by the
adversary's worst sequence of the first policy.  Every executed path is re-checked here by the monitor
against the disturbances the plant really applied, independently of the controller's own verdict.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from mtlmilp import solve
from mtlmilp.control import RecedingHorizonController
from mtlmilp.control import rhc as rhc_module
from mtlmilp.control.plants import DisturbedPlant, ModelPlant
from mtlmilp.control.records import RunVerdict, StepStatus
from mtlmilp.scenarios import parse_scenario
from mtlmilp.status import Status

# A short corridor (N = 8): small enough for a test, with walls 0.1 m (rho_d) plus the tube away.
CORRIDOR = {
    "name": "robust_corridor_small", "dt": 0.5,
    "system": {"kind": "double_integrator", "dim": 2, "x0": [0.5, 1.0, 0.0, 0.0],
               "state_lower": [0.0, 0.0, -2.0, -2.0], "state_upper": [5.0, 2.0, 2.0, 2.0],
               "input_lower": [-1.0, -1.0], "input_upper": [1.0, 1.0], "outputs": [0, 1]},
    "workspace": {"box": [[0.0, 5.0], [0.0, 2.0]]},
    "regions": {"goal": {"box": [[3.3, 4.3], [0.6, 1.4]]},
                "wall_low": {"box": [[1.0, 3.0], [0.0, 0.45]]},
                "wall_high": {"box": [[1.0, 3.0], [1.55, 2.0]]}},
    "spec": {"formula": "G !wall_low & G !wall_high & F[3,4] goal", "robustness": 0.1, "horizon": 4.0,
             "robust": True, "policy": "affine"},
    "disturbance": {"matrix": [[0, 0], [0, 0], [1, 0], [0, 1]], "lower": [-0.05, -0.05], "upper": [0.05, 0.05]},
}


@pytest.fixture(autouse=True)
def _unhurried(monkeypatch):
    # correctness must not depend on the machine's load: the budgets are scaled far up
    monkeypatch.setenv("MTLMILP_BUDGET_SCALE", "1000")


def _problem():
    return parse_scenario(CORRIDOR, source="test").problem


def _run(problem, plant):
    # reuse=False: these tests check the certified re-plan of every step (keeping the policy without a
    # solve is tests/control/test_robust_rhc_keep.py's)
    controller = RecedingHorizonController(problem, plant=plant, method="full", reuse=False)
    return controller, controller.run()


def _recheck(problem, result, plant: DisturbedPlant, in_box: bool = True) -> float:
    """The executed path rebuilt from the applied inputs and disturbances, judged by the monitor."""
    A, B = np.asarray(problem.system.A), np.asarray(problem.system.B)
    E = problem.disturbance.matrix
    w = np.asarray(plant.applied)
    assert w.shape == (problem.horizon_steps, E.shape[1])
    if in_box:
        assert np.all(w >= problem.disturbance.lower - 1e-12) and np.all(w <= problem.disturbance.upper + 1e-12)
    rows = [np.asarray(problem.x0, float)]
    for k in range(problem.horizon_steps):
        rows.append(A @ rows[-1] + B @ result.u[k] + E @ w[k])
    x = np.array(rows)
    np.testing.assert_allclose(result.x, x, atol=1e-9)  # the controller's record is the plant's path
    return float(problem.monitor().evaluate(problem.outputs(x), witness=False).value)


def _check_robust_steps(problem, result):
    tol = problem.robustness_tolerance
    for s in result.steps:
        assert s.status is StepStatus.PLANNED, s.message
        assert s.worst_robustness is not None and s.worst_robustness >= problem.rho_d - tol
        assert s.cpu_s is not None and s.cpu_s >= 0.0


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 1])
def test_robust_rhc_uniform_disturbances_satisfied(seed):
    problem = _problem()
    plant = DisturbedPlant(ModelPlant(problem.system), problem.disturbance, seed=seed)
    _, result = _run(problem, plant)
    _check_robust_steps(problem, result)
    rob = _recheck(problem, result, plant)
    assert rob >= problem.rho_d - problem.robustness_tolerance
    assert result.status is RunVerdict.SATISFIED
    assert abs(rob - result.robustness) < 1e-9


@pytest.mark.slow
def test_robust_rhc_worst_sequence_satisfied():
    problem = _problem()
    first = solve(problem, "full")
    assert first.status is Status.OPTIMAL and first.robust is not None and first.robust.certified
    worst = np.asarray(first.robust.worst_disturbance)
    plant = DisturbedPlant(ModelPlant(problem.system), problem.disturbance, sequence=worst)
    _, result = _run(problem, plant)
    _check_robust_steps(problem, result)
    np.testing.assert_allclose(np.asarray(plant.applied), worst)
    rob = _recheck(problem, result, plant)
    assert rob >= problem.rho_d - problem.robustness_tolerance
    assert result.status is RunVerdict.SATISFIED
    # the first step applies the policy's first input v_0 (no disturbance to feed back yet)
    np.testing.assert_allclose(result.u[0], first.policy.feedforward[0], atol=1e-6)


@pytest.mark.slow
def test_robust_replan_past_is_measured():
    """A re-plan at step i: the past is the measured one and only w_i .. w_{N-1} range over the box."""
    problem = _problem()
    plant = DisturbedPlant(ModelPlant(problem.system), problem.disturbance, seed=3)
    controller = RecedingHorizonController(problem, plant=plant, method="full")
    x = plant.reset(problem.x0)
    for i in range(3):
        rec = controller.step(i * problem.dt, x)
        x = plant.step(rec.applied)
    Pi = controller._problem_at(3)
    res = solve(Pi, "full")
    assert res.ok and res.policy is not None and res.robust is not None and res.robust.certified
    # the nominal trajectory's past is the measured past, exactly
    np.testing.assert_allclose(np.asarray(res.x)[:4], controller._x[:4], atol=1e-7)
    gains = np.asarray(res.policy.gains)
    assert np.all(gains[:, :3] == 0)  # no feedback on the measured past
    # every future disturbance sequence sampled (box corners and uniform) keeps rho_d on past + future
    rng = np.random.default_rng(0)
    E, A, B = Pi.disturbance.matrix, np.asarray(Pi.system.A), np.asarray(Pi.system.B)
    worst = np.inf
    for _ in range(200):
        w = Pi.disturbance.sample(rng, Pi.horizon_steps) if rng.random() < 0.5 else np.where(
            rng.integers(0, 2, (Pi.horizon_steps, 2)).astype(bool), Pi.disturbance.upper, Pi.disturbance.lower)
        w[:3] = 0.0
        xs, _ = res.policy.simulate(A, B, E, Pi.x0, w)
        worst = min(worst, float(problem.monitor().evaluate(problem.outputs(xs), witness=False).value))
    assert worst >= res.robust.worst_robustness - 1e-6
    assert worst >= problem.rho_d - problem.robustness_tolerance


@pytest.mark.slow
def test_failing_robust_replan_falls_back_and_is_recorded(monkeypatch):
    problem = _problem()
    real = rhc_module.solve
    calls = []

    def failing_at_step_2(P, method, **kw):
        res = real(P, method, **kw)
        if P.robust and P.fixed_inputs is not None and P.fixed_inputs.shape[0] == 2:
            calls.append(res.status)
            return replace(res, status=Status.TIME_LIMIT, x=None, u=None, policy=None, robust=None,
                           message="time limit (injected)")
        return res

    monkeypatch.setattr(rhc_module, "solve", failing_at_step_2)
    plant = DisturbedPlant(ModelPlant(problem.system), problem.disturbance, seed=5)
    _, result = _run(problem, plant)
    assert calls, "the robust re-plan of step 2 was not asked for"
    s = result.steps[2]
    assert s.status is StepStatus.FALLBACK
    assert s.fallback in ("previous_plan", "iterate", "brake", "avoid")
    assert s.worst_robustness is None
    assert "no certified robust re-plan" in s.message and "nominal fallback" in s.message
    assert s.over_budget
    for k, other in enumerate(result.steps):
        if k != 2:
            assert other.status is StepStatus.PLANNED and other.worst_robustness is not None
    rob = _recheck(problem, result, plant)
    assert result.status is (RunVerdict.SATISFIED if rob >= problem.rho_d - problem.robustness_tolerance
                             else result.status)
    assert abs(rob - result.robustness) < 1e-9


@pytest.mark.slow
def test_pushed_outside_the_box_robust_replan_infeasible_falls_back():
    """A push far beyond the box towards a wall: no policy is certified from there, the step says so and
    falls back on a nominal plan, and the record tells the truth."""
    problem = _problem()
    seq = np.zeros((problem.horizon_steps, 2))
    seq[3] = [0.0, -1.2]  # 24 times the box, in the corridor, towards wall_low
    plant = DisturbedPlant(ModelPlant(problem.system), problem.disturbance, sequence=seq)
    _, result = _run(problem, plant)
    fell = [s for s in result.steps if s.status is not StepStatus.PLANNED]
    assert fell, [s.message for s in result.steps]
    assert all(s.status is StepStatus.PLANNED for s in result.steps[:4])  # before the push: certified
    for s in fell:
        assert s.worst_robustness is None
        assert s.fallback is not None
        if s.status in (StepStatus.FALLBACK, StepStatus.INFEASIBLE):
            assert "robust re-plan failed, nominal fallback" in s.message
    assert any(s.status is StepStatus.INFEASIBLE and "no affine policy meets rho_d" in s.message for s in fell)
    rob = _recheck(problem, result, plant, in_box=False)
    assert abs(rob - result.robustness) < 1e-9
