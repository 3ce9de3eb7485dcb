"""The dense-time reduction (reductions/dense_time.py, issue 24): exact arcs instead of a global margin.

Oracle: the double integrator's true path re-sampled on a fine grid by its closed form
``p + v tau + u tau^2 / 2`` (independent of the package's path code), judged with the package's
*sampled* monitor at ``dt / M`` or with plain numpy margins.
"""

from __future__ import annotations

import numpy as np
import pytest

import mtlmilp
from mtlmilp import Polytope, Problem, Status, solve
from mtlmilp.reductions import StrengthenForDenseTime, solving_chain
from mtlmilp.reductions.dense_time import strengthened_problem
from mtlmilp.systems import double_integrator

ROBOT_1D = double_integrator(1, dt=0.5, position_bounds=(-10, 10), velocity_bounds=(-2, 2), input_bounds=(-1, 1))


def fine_path(x, u, dt, M=200):
    """Closed-form double-integrator positions at M points per step (any number of axes)."""
    d = u.shape[1]
    s = (np.arange(M) * dt / M)[None, :, None]
    inner = x[:-1, None, :d] + x[:-1, None, d:] * s + 0.5 * u[:, None, :] * s * s
    return np.vstack([inner.reshape(-1, d), x[-1:, :d]])


def fine_robustness(problem, res, M=200):
    """The sampled monitor of the user's formula on the fine grid (a finer grid that contains the samples)."""
    return mtlmilp.robustness(problem.formula, fine_path(res.x, res.u, problem.dt, M), problem.regions,
                              dt=problem.dt / M, allow_partial=True).value


# --- the architecture: one formula, one monitor; the reduction does the rest ---------------------------

def test_a_continuous_time_problem_keeps_its_own_formula():
    p = Problem.create(ROBOT_1D, [0.6, -1.0], "G (x >= 0)", rho_d=0.1, horizon=2.0, continuous_time=True)
    assert p.normal_form == mtlmilp.logic.nnf(p.formula)  # no strengthened formula on the user's problem
    reduced = strengthened_problem(p)
    assert not reduced.continuous_time and reduced.system.output_names == ("x", "x.arc1")
    assert str(reduced.formula) != str(p.formula)
    chain = solving_chain(p, "bnb")
    assert isinstance(chain.reductions[0], StrengthenForDenseTime) and chain.reductions[0].accepts(p)
    assert not chain.reductions[0].accepts(Problem.create(ROBOT_1D, [0.6, -1.0], "G (x >= 0)", horizon=2.0))


# --- the reproducers of issue 24: false infeasible --------------------------------------------------------

@pytest.mark.parametrize("method", ["bnb", "full"])
def test_braking_to_rest_exactly_at_the_floor_margin_solves(method):
    """From 0.6 m at -1 m/s, full braking comes to rest at 0.1 = rho_d above the floor (at a sample).  The
    global margin asked x >= 0.725 at t = 1 s, which full braking cannot reach: a false infeasible."""
    p = Problem.create(ROBOT_1D, [0.6, -1.0], "G (x >= 0)", rho_d=0.1, horizon=2.0, continuous_time=True)
    res = solve(p, method)
    assert res.status is Status.OPTIMAL, res.message
    assert res.robustness_continuous >= 0.1 - 1e-6
    assert fine_path(res.x, res.u, p.dt).min() >= 0.1 - 1e-6  # independent: the true path keeps the floor
    assert fine_robustness(p, res) >= 0.1 - 1e-6


def _corridor(rho=0.25):
    """A corridor exactly 2 rho wide around x = 3.5 from y = 1 to 5, the goal above it; the robot starts
    below at x = 3.5 and can go straight up with u_x = 0."""
    robot = double_integrator(2, dt=0.5, position_bounds=(0, 10), velocity_bounds=2.0, input_bounds=1.0)
    regions = {"left": Polytope.box([0.0, 1.0], [3.5 - rho, 5.0]), "right": Polytope.box([3.5 + rho, 1.0], [7.0, 5.0]),
               "goal": Polytope.box([3.0, 6.0], [4.0, 7.0])}
    return Problem.create(robot, [3.5, 0.5, 0.0, 0.0], "G (!left & !right) & F[0,6] goal", regions, rho_d=rho,
                          horizon=6.0, continuous_time=True)


@pytest.mark.parametrize("method", ["bnb", "full"])
def test_a_corridor_exactly_two_rho_wide_is_passed(method):
    """The global margin dt^2/8 max|u_x| closed the corridor even for a plan that does not accelerate
    across it (was a false infeasible); a plan that holds x = 3.5 with u_x = 0 has its control points on
    the line x = 3.5."""
    p = _corridor()
    assert p.horizon_steps == 12
    res = solve(p, method)
    assert res.status is Status.OPTIMAL, res.message
    assert res.robustness_continuous >= p.rho_d - 1e-6
    path = fine_path(res.x, res.u, p.dt)
    for wall in ("left", "right"):
        assert np.min(-np.asarray(p.regions[wall].margin(path))) >= p.rho_d - 1e-6


# --- soundness against the dense oracle on random small cases ---------------------------------------------

def _random_case(seed):
    rng = np.random.default_rng(seed)
    robot = double_integrator(2, dt=0.5, position_bounds=(0, 8), velocity_bounds=2.0, input_bounds=1.0)
    c = rng.uniform(2.5, 5.5, 2)
    w = rng.uniform(0.4, 1.4, 2)
    regions = {"obs": Polytope.box(c - w, c + w), "goal": Polytope.box([6.0, 6.0], [7.5, 7.5]),
               "stop": Polytope.box([0.5, 6.0], [2.0, 7.5])}
    formula = ["G !obs & F[0,6] G[0,0.5] goal", "G !obs & F[1,6] stop",
               "G (!obs & x <= 7.6) & F[3,6] goal"][seed % 3]
    x0 = [rng.uniform(0.5, 1.5), rng.uniform(0.5, 1.5), 0.0, 0.0]
    return Problem.create(robot, x0, formula, regions, rho_d=float(rng.uniform(0.05, 0.3)), horizon=7.0,
                          continuous_time=True)


@pytest.mark.parametrize("seed", range(12))
def test_random_plans_are_certified_by_a_fine_grid(seed):
    """Every continuous-time plan keeps rho_d on a 200-points-per-step re-sampling of its true path; an
    infeasible answer has an infeasible sampled problem (the dense bound is never above it)."""
    p = _random_case(seed)
    res = solve(p, "bnb", time_limit=60)
    if res.status.has_solution:
        assert fine_robustness(p, res) >= p.rho_d - 1e-6
        assert res.robustness_continuous <= fine_robustness(p, res) + 1e-9
        sampled = solve(Problem.create(p.system, p.x0, p.formula, p.regions, rho_d=p.rho_d, horizon=7.0), "bnb")
        assert sampled.status is Status.OPTIMAL and sampled.cost <= res.cost * (1 + 1e-6)
    elif res.status is Status.INFEASIBLE:
        plain = Problem.create(p.system, p.x0, p.formula, p.regions, rho_d=p.rho_d, horizon=7.0)
        assert solve(plain, "bnb").status is Status.INFEASIBLE


def test_a_strengthened_plan_is_never_below_the_oracle_on_random_trajectories():
    """The strengthened formula's robustness (at rho_d) implies the fine grid's, for random inputs."""
    rng = np.random.default_rng(5)
    checked = 0
    for seed in range(6):
        p = _random_case(seed)
        reduced = strengthened_problem(p)
        mon = reduced.monitor()
        for _ in range(15):
            u = rng.uniform(-1, 1, size=(p.horizon_steps, 2))
            x = p.system.simulate(p.x0, u)
            rho_s = mon.evaluate(reduced.outputs(x), witness=False).value
            fine = mtlmilp.robustness(p.formula, fine_path(x, u, p.dt), p.regions, dt=p.dt / 200,
                                      allow_partial=True).value
            assert fine >= min(rho_s, p.rho_d) - 1e-9
            checked += 1
    assert checked == 90


# --- the region history: each step's polytope ------------------------------------------------------------

FAR = Polytope.box([50.0], [51.0])


def _wall_problem(history, current, formula="G !wall & F[0,7] (x >= 4)", x0=(0.5, 0.0)):
    p = Problem.create(ROBOT_1D, list(x0), formula, {"wall": current}, rho_d=0.1, horizon=8.0, continuous_time=True)
    return p.with_region_history({"wall": history})


def test_a_wall_that_exists_only_on_steps_0_to_9_is_crossed_after():
    """The wall [2, 3] stands on steps 0-9 (t < 5 s) and is gone after: the plan waits and crosses later.
    The strengthening of the current polytope alone would ignore the wall (unsound, then an error); each
    step's polytope keeps the plan out of it while it stands."""
    wall = Polytope.box([2.0], [3.0])
    p = _wall_problem(((10, wall),), FAR)
    res = solve(p, "bnb")
    assert res.status is Status.OPTIMAL, res.message
    t = np.arange(len(fine_path(res.x, res.u, p.dt))) * p.dt / 200
    path = fine_path(res.x, res.u, p.dt)[:, 0]
    standing = t < 10 * p.dt  # the piece [9, 10] is judged against the wall too (the world as it was)
    assert np.all((path[standing] <= 2.0 - 0.1 + 1e-6) | (path[standing] >= 3.0 + 0.1 - 1e-6))
    assert path[-1] >= 4.0 - 1e-9 and np.any(path[~standing] > 3.0)


def test_a_wall_that_appears_at_step_8_over_the_start_is_left_in_time():
    """The wall covers the start but only from step 8 (t = 4 s): the plan leaves before.  Treating the wall
    as always there made the arcs from the start impossible (a false infeasible)."""
    wall = Polytope.box([0.0], [1.0])
    p = _wall_problem(((8, FAR),), wall)
    res = solve(p, "bnb")
    assert res.status is Status.OPTIMAL, res.message
    path = fine_path(res.x, res.u, p.dt)[:, 0]
    t = np.arange(len(path)) * p.dt / 200
    assert np.all(path[t >= 8 * p.dt - 1e-12] >= 1.0 + 0.1 - 1e-6)
    assert res.robustness_continuous >= 0.1 - 1e-6


@pytest.mark.slow
def test_rhc_with_an_obstacle_appearing_over_the_start_keeps_planning():
    """rhc --continuous-time: A appears at 3 s over the robot's long-left start point; the re-plans stay
    feasible (the strengthening of A on steps before 3 s uses the world as it was) and the run is
    satisfied between samples."""
    from mtlmilp.control import controller_for_scenario
    from mtlmilp.scenarios import parse_scenario

    sc = parse_scenario({
        "name": "world", "dt": 0.5,
        "system": {"kind": "double_integrator", "dim": 2, "x0": [1.0, 5.0, 0.0, 0.0],
                   "state_lower": [0, 0, -2, -2], "state_upper": [10, 10, 2, 2],
                   "input_lower": [-1, -1], "input_upper": [1, 1], "outputs": [0, 1]},
        "regions": {"goal": {"box": [[7.5, 9.5], [4, 6]]}},
        "spec": {"formula": "G !A & G !B & G[8,10] goal", "robustness": 0.2, "horizon": 10.0},
        "events": [{"time": 3.0, "region": "B", "box": [[5.5, 7.0], [4.0, 6.5]]},
                   {"time": 3.0, "region": "A", "box": [[0.5, 1.5], [4.5, 5.5]]}],
    })
    r = controller_for_scenario(sc, method="bnb", continuous_time=True, budget=30.0).run()
    assert all(s.status in ("planned", "kept") for s in r.steps), [s.status for s in r.steps]
    assert r.status == "satisfied" and r.robustness_continuous >= 0.2 - 1e-6


# --- refinement: faces first, corners when the faces alone are infeasible ---------------------------------

def test_corners_are_tried_when_the_faces_alone_are_infeasible():
    """stlpy_reach_avoid's plan passes the obstacle's corner within one step: the arcs kept beyond one face
    are infeasible, the refinement (mean of two faces too) solves it, and the fine grid certifies it."""
    from dataclasses import replace

    from mtlmilp.scenarios import load_scenario

    p = replace(load_scenario("stlpy_reach_avoid").problem, continuous_time=True)
    assert solve(strengthened_problem(p), "bnb").status is Status.INFEASIBLE  # faces only
    assert solve(strengthened_problem(p, corners=True), "bnb").status is Status.OPTIMAL
    res = solve(p, "bnb")
    assert res.status is Status.OPTIMAL and "refined after the faces alone were infeasible" in res.message
    obstacle = p.regions["obstacle"]
    assert np.min(-np.asarray(obstacle.margin(fine_path(res.x, res.u, p.dt)))) >= p.rho_d - 1e-6
