"""Control that tolerates measurement error (issue 27, item 1).

The measured past is judged at what it allows and the plan ahead keeps rho_d; a step that cannot keep
rho_d ahead applies the most robust continuation; the verdict tells "satisfied below the margin" from
"violated"; serve drives through a margin shortfall.  Every run here is deterministic: seeded noise,
``strict_budget=False`` with budgets no step reaches, or a fake clock (never the wall clock).
"""

import json
from dataclasses import replace

import numpy as np
import pytest

from mtlmilp import solve
from mtlmilp.cli import main
from mtlmilp.control import (
    ModelPlant, NoisyMeasurement, RunVerdict, StepStatus, controller_for_scenario,
)
from mtlmilp.control import rhc
from mtlmilp.logic import Monitor
from mtlmilp.scenarios import load_scenario
from mtlmilp.serve.session import LiveSession

RHO_D = 0.05
WALL = np.array([[-0.25, 0.15], [-0.6, 0.15]])   # [[x_lo, x_hi], [y_lo, y_hi]]
GOAL = np.array([[0.4, 0.7], [-0.45, -0.15]])
M3PI_GOAL = np.array([[-0.65, -0.35], [0.2, 0.5]])

WALL_TOML = """
name = "wall_margin"
description = "A robot near a wall (rho_d = 5 cm) that must then stay in a goal for [3, 4] s."
dt = 0.5

[system]
kind = "double_integrator"
dim = 2
x0 = [X0, -0.3, VX0, 0.0]
state_lower = [-0.8, -0.6, -0.5, -0.5]
state_upper = [0.8, 0.6, 0.5, 0.5]
input_lower = [-0.25, -0.25]
input_upper = [0.25, 0.25]
outputs = [0, 1]

[regions.goal]
box = [[0.4, 0.7], [-0.45, -0.15]]

[regions.wall]
box = [[-0.25, 0.15], [-0.6, 0.15]]

[spec]
formula = "G[3,4] goal & G !wall"
robustness = 0.05
horizon = 6.0

[objective]
input_weights = [1.0, 1.0]
"""


#: No step reaches this budget, and a late plan is still used: the runs do not depend on the wall clock.
UNHURRIED = {"strict_budget": False, "budget": 60.0}


def wall_scenario(tmp_path, x0: float, vx0: float = 0.0):
    path = tmp_path / "wall_margin.toml"
    path.write_text(WALL_TOML.replace("VX0", repr(vx0)).replace("X0", repr(x0)))
    return load_scenario(str(path)), path


def outside_box(y: np.ndarray, box: np.ndarray) -> np.ndarray:
    """By hand: how far each point is outside a box in margin semantics (the largest face violation)."""
    y = np.atleast_2d(y)
    return np.max(np.hstack([box[:, 0] - y, y - box[:, 1]]), axis=1)


def inside_box(y: np.ndarray, box: np.ndarray) -> np.ndarray:
    """By hand: the least slack of each point to the faces of a box (negative outside)."""
    y = np.atleast_2d(y)
    return np.min(np.hstack([y - box[:, 0], box[:, 1] - y]), axis=1)


def fresh_robustness(result) -> float:
    """The executed trajectory's robustness by a monitor built here, against the world as it was."""
    P = load_scenario("m3pi_dynamic").problem if result.name == "m3pi_dynamic" else None
    formula = P.formula if P is not None else "G[3,4] goal & G !wall"
    return Monitor(formula, result.region_schedule, result.dt).evaluate(result.y, witness=False).value


# --- the past judged at what the measurements allow ---------------------------------------------

def test_a_past_one_millimetre_inside_the_margin_keeps_rho_d_for_the_plan_ahead(tmp_path):
    # 4.9 cm from the wall with rho_d = 5 cm: the measured x0 alone caps the robustness at 0.049;
    # before, every step was "infeasible" and the verdict "violated" although the formula held
    sc, _ = wall_scenario(tmp_path, 0.15 + RHO_D - 0.001)
    c = controller_for_scenario(sc, **UNHURRIED)
    rec = c.step(0.0, sc.problem.x0)
    assert rec.status is StepStatus.PLANNED
    assert rec.past_robustness == pytest.approx(RHO_D - 0.001, abs=1e-9)
    assert rec.robustness == pytest.approx(RHO_D - 0.001, abs=1e-9)
    y = rec.plan[:, :2]  # planned outputs y_0 .. y_N
    assert np.all(outside_box(y[1:], WALL) >= RHO_D - 1e-6)  # the plan ahead keeps rho_d from the wall
    assert np.all(inside_box(y[6:9], GOAL) >= RHO_D - 1e-6)  # and stays rho_d inside the goal on [3, 4] s
    assert "short by 0.001 at t = 0 s ('!wall')" in rec.message

    result = c.run()
    assert not any(s.status is StepStatus.INFEASIBLE for s in result.steps)
    assert result.status is RunVerdict.SATISFIED_BELOW_MARGIN and not result.ok and result.formula_holds
    rob = float(outside_box(result.y, WALL).min())
    assert result.robustness == pytest.approx(rob, abs=1e-9)
    assert result.robustness == pytest.approx(fresh_robustness(result), abs=1e-12)
    s = result.shortfall
    assert s.by == pytest.approx(RHO_D - rob, abs=1e-12) and (s.step, s.time, s.atom) == (0, 0.0, "!wall")
    d = json.loads(json.dumps(result.to_dict()))
    assert d["status"] == "satisfied_below_margin" and d["margin_shortfall"]["atom"] == "!wall"
    assert d["steps"][0]["past_robustness"] == pytest.approx(RHO_D - 0.001, abs=1e-9)


def test_a_past_that_violates_the_formula_is_violated_and_the_rest_is_still_driven(tmp_path):
    sc, _ = wall_scenario(tmp_path, 0.14)  # 1 cm inside the wall at t = 0
    result = controller_for_scenario(sc, **UNHURRIED).run()
    first = result.steps[0]
    # the wall cannot be left by rho_d at the next sample either: the most robust rest, the past forgiven
    assert first.status is StepStatus.INFEASIBLE and first.fallback == "max_robustness"
    assert "with the past forgiven" in first.message
    assert all(s.fallback in (None, "rest", "max_robustness") for s in result.steps)
    assert result.steps[0].past_robustness == pytest.approx(-0.01, abs=1e-9)
    assert result.status is RunVerdict.VIOLATED and result.shortfall is None and not result.formula_holds
    assert result.robustness == pytest.approx(float(-inside_box(result.y[:1], WALL)[0]), abs=1e-9)
    assert result.robustness < 0
    assert np.all(outside_box(result.y[1:], WALL) >= 0) and np.all(inside_box(result.y[6:9], GOAL) >= 0)


def test_the_past_bound_never_undercuts_a_continuation(tmp_path):
    # the bound of every step is >= the robustness of the run that continued it (one of the continuations)
    sc, _ = wall_scenario(tmp_path, 0.15 + RHO_D - 0.004)
    plant = NoisyMeasurement(ModelPlant(sc.problem.system), 0.002, (0, 1), seed=0)
    result = controller_for_scenario(sc, plant=plant, strict_budget=False, budget=60.0).run()
    bounds = [s.past_robustness for s in result.steps if s.past_robustness is not None]
    assert bounds and result.robustness <= min(bounds) + 1e-9
    assert result.formula_holds


# --- the most robust continuation ------------------------------------------------------------------

def test_a_step_that_cannot_keep_rho_d_ahead_applies_the_most_robust_continuation(tmp_path):
    # 11 cm from the wall at 0.2 m/s towards it: full braking stops 3.5 cm from it, inside rho_d
    sc, _ = wall_scenario(tmp_path, 0.26, -0.2)
    c = controller_for_scenario(sc, **UNHURRIED)
    rec = c.step(0.0, sc.problem.x0)
    assert rec.status is StepStatus.INFEASIBLE and rec.fallback == "max_robustness"
    assert rec.message.startswith("from the output measured at t = 0 s, (0.26, -0.3), no continuation meets rho_d")
    # a second method, on the problem written out here: max min(rho, rho_d) over rho >= 0
    P = sc.problem
    best = solve(replace(P, rho_d=0.0).with_objective("max_robustness", rho_max=RHO_D), "full")
    assert best.status.value == "optimal" and 0 < best.robustness < RHO_D
    assert best.robustness - 1e-3 * RHO_D - 1e-6 <= rec.robustness <= best.robustness + 1e-6
    assert rec.robustness == pytest.approx(float(outside_box(rec.plan[:, :2], WALL).min()), abs=1e-9)

    result = c.run()  # the plant is the model: the run follows, the next step re-plans with the past judged
    assert result.status is RunVerdict.SATISFIED_BELOW_MARGIN
    assert result.robustness == pytest.approx(best.robustness, abs=1e-3 * RHO_D + 1e-6)
    assert np.all(inside_box(result.y[6:9], GOAL) >= RHO_D - 1e-6)
    s1 = result.steps[1]
    assert s1.status is StepStatus.INFEASIBLE and s1.fallback == "max_robustness"
    y1 = result.y[1]
    assert f"measured at t = 0.5 s, ({y1[0]:.4g}, {y1[1]:.4g})" in s1.message  # the state now, not at t = 0
    assert all(s.status is StepStatus.PLANNED or s.status is StepStatus.KEPT for s in result.steps[2:])


class FakeClock:
    """``time.perf_counter`` for the controller: a solve costs ``solve_s`` of fake time, nothing else does."""

    def __init__(self, solve_s: float):
        self.now, self.solve_s, self.limits = 0.0, solve_s, []

    def perf_counter(self) -> float:
        return self.now

    def solve(self, problem, method, **options):
        self.limits.append(options.pop("time_limit", None))
        self.now += self.solve_s
        return solve(problem, method, **options)  # to the end, whatever the real clock says


@pytest.mark.parametrize("solve_s, solves", [(0.46, 1), (0.1, 2)])
def test_an_infeasible_step_stays_within_its_budget(tmp_path, monkeypatch, solve_s, solves):
    # the fallback solves used to get at least a fifth of the budget each, after the proof had spent it
    sc, _ = wall_scenario(tmp_path, 0.26, -0.2)
    monkeypatch.setenv("MTLMILP_BUDGET_SCALE", "1")  # the budget as given: the fake clock makes it deterministic
    c = controller_for_scenario(sc, budget=0.5)  # strict: the fake clock decides what is late
    c.step(0.0, sc.problem.x0)
    x1 = ModelPlant(sc.problem.system).reset(sc.problem.x0)
    x1 = sc.problem.system.A @ x1 + sc.problem.system.B @ c.records[0].applied
    clock = FakeClock(solve_s)
    monkeypatch.setattr(rhc, "time", clock)
    monkeypatch.setattr(rhc, "solve", clock.solve)
    rec = c.step(0.5, x1)
    assert rec.status is StepStatus.INFEASIBLE
    assert len(clock.limits) == solves and rec.solve_s <= 0.5
    if solves == 2:  # the most robust continuation, with what was left of the budget
        assert rec.fallback == "max_robustness" and not rec.over_budget
        assert clock.limits[1] == pytest.approx(rhc.BUDGET_SHARE * (0.5 - solve_s))
    else:  # no time left to solve: a candidate that keeps clear of the wall, checked without solving
        assert rec.fallback in ("iterate", "previous_plan", "brake")


# --- noisy measurements, replayed -------------------------------------------------------------------

def noisy_run(sigma: float, seed: int):
    sc = load_scenario("m3pi_dynamic")
    plant = NoisyMeasurement(ModelPlant(sc.problem.system), sigma, (0, 1), seed)
    c = controller_for_scenario(sc, plant=plant, strict_budget=False, budget=60.0)
    x = plant.reset(sc.problem.x0)
    true = [plant.true_state]
    for i in range(sc.problem.horizon_steps):
        x = plant.step(c.step(i * sc.problem.dt, x).applied)
        true.append(plant.true_state)
    return c.result(x), np.array(true)


@pytest.mark.slow
@pytest.mark.parametrize("sigma, seed", [(0.001, 0), (0.001, 1), (0.002, 0)])
def test_noisy_position_measurements_on_m3pi_dynamic(sigma, seed):
    result, true = noisy_run(sigma, seed)
    assert not any(s.status is StepStatus.INFEASIBLE for s in result.steps)
    assert all(s.status in (StepStatus.PLANNED, StepStatus.KEPT) for s in result.steps)
    rob = fresh_robustness(result)
    assert result.robustness == pytest.approx(rob, abs=1e-12) and rob >= 0
    assert result.formula_holds
    if result.status is RunVerdict.SATISFIED_BELOW_MARGIN:
        assert result.shortfall.by == pytest.approx(RHO_D - rob, abs=1e-12)
    window = slice(35, 41)  # G[17.5, 20] goal: measured and true positions in the goal
    assert np.all(inside_box(result.y[window], M3PI_GOAL) >= 0)
    assert np.all(inside_box(true[window, :2], M3PI_GOAL) >= -3e-3)  # within the noise of a sample
    bounds = [s.past_robustness for s in result.steps if s.past_robustness is not None]
    assert not bounds or rob <= min(bounds) + 1e-9


@pytest.mark.slow
def test_a_noisy_replay_is_deterministic():
    a, _ = noisy_run(0.002, 7)
    b, _ = noisy_run(0.002, 7)
    assert np.array_equal(a.u, b.u) and np.array_equal(a.y, b.y) and a.status == b.status
    assert [s.status for s in a.steps] == [s.status for s in b.steps]


# --- serve ------------------------------------------------------------------------------------------

def test_serve_drives_the_most_robust_continuation_instead_of_braking(tmp_path):
    sc, _ = wall_scenario(tmp_path, 0.26, -0.2)
    session = LiveSession(sc, simulate=False, budget=60.0)
    session.controller.strict_budget = False
    reply = session.robot_step(0.0, sc.problem.x0)
    assert reply["controller_status"] == "infeasible" and reply["fallback"] == "max_robustness"
    assert not reply["braking"] and reply["message"].startswith("rho_d can no longer be met; driving")
    assert np.allclose(reply["u"], session.controller.records[0].applied)
    assert reply["u"][0] > 0  # it decelerates away from the wall, which the brake would too, but then it goes on


@pytest.mark.slow
def test_serve_robot_mode_with_noisy_measurements_never_brakes_and_reaches_the_goal():
    # issue 27: with --no-simulate the robot braked on "infeasible" and never moved again
    sc = load_scenario("m3pi_dynamic")
    session = LiveSession(sc, simulate=False, budget=60.0)
    session.controller.strict_budget = False
    plant = NoisyMeasurement(ModelPlant(sc.problem.system), 0.001, (0, 1), seed=0)
    x = plant.reset(sc.problem.x0)
    N, dt = sc.problem.horizon_steps, sc.problem.dt
    for k in range(N):
        reply = session.robot_step(k * dt, x)
        assert not reply["braking"] and reply["status"] in ("replanned", "kept"), reply["message"]
        x = plant.step(np.array(reply["u"]))
    final = session.robot_step(N * dt, x)
    assert final["status"] == "finished"
    verdict = session.verdict
    assert verdict["status"] in ("satisfied", "satisfied_below_margin") and verdict["robustness"] >= 0
    assert inside_box(plant.true_state[:2], M3PI_GOAL)[0] >= -3e-3


# --- the CLI ----------------------------------------------------------------------------------------

def test_cli_rhc_says_satisfied_below_margin(tmp_path, capsys):
    _, path = wall_scenario(tmp_path, 0.15 + RHO_D - 0.001)
    out = tmp_path / "run.json"
    assert main(["rhc", str(path), "--json", str(out)]) == 3  # rho_d was asked for and not met
    text = capsys.readouterr().out
    assert "wall_margin: satisfied_below_margin" in text
    assert "the formula holds, margin below rho_d by 0.001 at t = 0 s ('!wall')" in text
    d = json.loads(out.read_text())
    assert d["status"] == "satisfied_below_margin"
    assert d["margin_shortfall"]["by"] == pytest.approx(0.001, abs=1e-9) and d["margin_shortfall"]["step"] == 0
    assert d["step_status_counts"].get("infeasible", 0) == 0
