"""The controller's world: regions that change over time, the step-by-step API, events checked where made.

Issue 14 items 1-4 and issue 15 item 1.  The reproducers of the issue are here as regression tests, and a
fuzz test checks, with an evaluator written here (not the monitor), that a run reported ``satisfied``
respects every region as it stood at every sample.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from mtlmilp import ControllerError, Polytope, Problem, ScenarioError, solve
from mtlmilp.control import RecedingHorizonController, controller_for_scenario
from mtlmilp.geometry import RegionSchedule
from mtlmilp.scenarios.loader import RegionEvent, parse_scenario
from mtlmilp.systems import double_integrator

RHO = 0.2


def _scenario(events, formula="G !A & G !B & G[8,10] goal", x0=(1.0, 5.0), horizon=10.0):
    return parse_scenario({
        "name": "world", "dt": 0.5,
        "system": {"kind": "double_integrator", "dim": 2, "x0": [*x0, 0.0, 0.0],
                   "state_lower": [0, 0, -2, -2], "state_upper": [10, 10, 2, 2],
                   "input_lower": [-1, -1], "input_upper": [1, 1], "outputs": [0, 1]},
        "regions": {"goal": {"box": [[7.5, 9.5], [4, 6]]}},
        "spec": {"formula": formula, "robustness": RHO, "horizon": horizon},
        "events": events,
    })


B_AT_3 = {"time": 3.0, "region": "B", "box": [[5.5, 7.0], [4.0, 6.5]]}
A_ON_START_AT_3 = {"time": 3.0, "region": "A", "box": [[0.5, 1.5], [4.5, 5.5]]}


# --- the semantics: the region of each step ------------------------------------------------------

def test_schedule_lookup_and_segments():
    old, mid, new = Polytope.box([0], [1]), Polytope.box([2], [3]), Polytope.box([5], [6])
    s = RegionSchedule.from_changes({"A": old}, [(3, "A", mid), (5, "A", new)])
    assert [s.version("A", k) for k in range(7)] == [0, 0, 0, 1, 1, 2, 2]
    assert [s.at("A", k) for k in (0, 2, 3, 4, 5, 9)] == [old, old, mid, mid, new, new]
    assert s["A"] == new and s.changing == {"A"}
    assert [(a, b) for a, b, _ in s.segments("A", 7)] == [(0, 3), (3, 5), (5, 7)]
    assert [(a, b) for a, b, _ in s.segments("A", 4)] == [(0, 3), (3, 4)]


def test_monitor_judges_each_sample_against_its_region():
    sysm = double_integrator(1, 1.0, position_bounds=(-10, 10), velocity_bounds=(-5, 5), input_bounds=(-1, 1))
    near, far = Polytope.box([-0.5], [0.5]), Polytope.box([8], [9])
    P = Problem.create(sysm, [0.0, 0.0], "G !A", {"A": far}, horizon=3.0)
    y = np.array([[0.0], [1.0], [2.0], [3.0]])
    assert P.monitor().evaluate(y).value == pytest.approx(5.0)     # far at every step
    Ph = P.with_region_history({"A": ((1, near),)})                 # near at step 0 only
    r = Ph.monitor().evaluate(y)
    assert r.value == pytest.approx(-0.5) and r.critical.step == 0 and r.critical.face is not None
    Ph2 = P.with_region_history({"A": ((2, Polytope.box([2.5], [3.5])),)})  # [2.5,3.5] on steps 0, 1
    assert Ph2.monitor().evaluate(y).value == pytest.approx(1.5)    # step 1: y=1 is 1.5 from it


def _static_twin_cost(problem_kw, formula, regions):
    sysm = problem_kw["system"]
    P = Problem.create(sysm, problem_kw["x0"], formula, regions, rho_d=problem_kw["rho_d"],
                       horizon=problem_kw["horizon"])
    res = solve(P, "full")
    return res


@pytest.mark.parametrize("method,encoding", [("full", "boolean"), ("full", "robustness"), ("critical", "boolean"),
                                             ("bnb", "boolean")])
def test_every_method_uses_the_region_of_each_step(method, encoding):
    """A wall on the straight path until step 4, then moved aside, against its static twin (two regions, split windows)."""
    sysm = double_integrator(2, 0.5, position_bounds=([0, 0], [10, 10]), velocity_bounds=([-2, -2], [2, 2]),
                             input_bounds=([-1, -1], [1, 1]))
    wall, aside = Polytope.box([1.5, 3.0], [2.5, 5.0]), Polytope.box([8.5, 0.0], [9.5, 1.0])
    goal = Polytope.box([3.0, 3.5], [4.0, 4.5])
    kw = dict(system=sysm, x0=[0.5, 4.0, 0.0, 0.0], rho_d=0.1, horizon=4.0)
    P = Problem.create(sysm, kw["x0"], "G !W & G[3,4] goal", {"W": aside, "goal": goal}, rho_d=0.1, horizon=4.0)
    Ph = P.with_region_history({"W": ((4, wall),)})  # the wall on steps 0..3 (t < 2 s), aside after
    twin = _static_twin_cost(kw, "G[0,1.5] !W1 & G[2,4] !W2 & G[3,4] goal", {"W1": wall, "W2": aside, "goal": goal})
    static = solve(P, "full")
    assert twin.status.value == "optimal" and static.status.value == "optimal"
    assert twin.cost > static.cost + 1e-3  # the wall's history matters
    res = solve(Ph, method, encoding=encoding)
    assert res.status.value == "optimal"
    assert res.cost == pytest.approx(twin.cost, rel=1e-6, abs=1e-6)
    assert res.robustness >= 0.1 - 1e-6


# --- issue 14 item 1 ------------------------------------------------------------------------------

def test_obstacle_over_the_passed_start_is_no_violation():
    """A covers the start (passed long ago) when it appears at 3 s with B: the run still avoids B."""
    sc = _scenario([B_AT_3, A_ON_START_AT_3])
    r = controller_for_scenario(sc, method="bnb", budget=30.0).run()
    B = next(e.polytope for e in sc.events if e.region == "B")
    assert r.status == "satisfied" and r.robustness >= RHO - 1e-6
    assert np.all(B.margin(r.y[6:]) <= -RHO + 1e-6)
    assert all(s.status in ("planned", "kept") for s in r.steps)
    assert r.steps[6].regions_changed == ("A", "B") or set(r.steps[6].regions_changed) == {"A", "B"}
    assert {name for _, name, _ in r.region_changes} == {"A", "B"}


@pytest.mark.slow
def test_fallback_never_replays_a_plan_into_a_known_obstacle():
    """The goal vanishes at 3 s (nothing satisfies the rest) while B appears across the stale plan."""
    sc = _scenario([B_AT_3, {"time": 3.0, "region": "goal", "remove": True},
                    {"time": 9.5, "region": "A", "box": [[9.5, 9.9], [0.1, 0.3]]}])
    B = next(e.polytope for e in sc.events if e.region == "B")
    before = controller_for_scenario(_scenario([{"time": 9.5, "region": "A", "box": [[9.5, 9.9], [0.1, 0.3]]},
                                                {"time": 9.5, "region": "B", "box": [[9.5, 9.9], [0.5, 0.7]]}]),
                                     method="bnb").run()
    assert np.any(B.margin(before.y) > 0)  # the plan made without B goes through it
    for method in ("bnb", "full"):
        r = controller_for_scenario(sc, method=method, budget=30.0).run()
        assert r.status == "violated"
        assert r.steps[6].status == "infeasible" and r.steps[6].fallback is not None
        assert np.all(B.margin(r.y[6:]) <= -RHO + 1e-6), method
        assert np.all(np.isfinite(r.u))


# --- items 2, 3, 4: events -------------------------------------------------------------------------

def test_event_at_the_horizon_is_rejected_at_load_time():
    with pytest.raises(ScenarioError, match=r"events: .* at 10 s is not before the horizon"):
        _scenario([{"time": 10.0, "region": "B", "box": [[5.5, 7.0], [4.0, 6.5]]}], formula="G !B & G[8,10] goal")
    sc = _scenario([], formula="G[8,10] goal")
    with pytest.raises(ControllerError, match="at or after the horizon"):
        RecedingHorizonController(sc.problem, [(10.0, "goal", None)])


@pytest.mark.slow
def test_obstacle_on_the_robot_at_0_removed_at_0_5_is_a_violation():
    sc = _scenario([{"time": 0.0, "region": "B", "box": [[0.5, 1.5], [4.5, 5.5]]},
                    {"time": 0.5, "region": "B", "remove": True}], formula="G !B & G[8,10] goal")
    r = controller_for_scenario(sc, method="bnb").run()
    assert r.status == "violated"
    # the robot sat at (1, 5), 0.5 inside B's faces, at step 0: -(0.5) for !B, the verdict's minimum
    assert r.robustness == pytest.approx(-0.5, abs=1e-9)
    assert r.steps[0].status == "infeasible" and r.steps[0].fallback is not None


def test_api_events_are_checked_where_made():
    sc = _scenario([], formula="G[8,10] goal")
    P = sc.problem
    box = Polytope.box([1, 1], [2, 2])
    with pytest.raises(ControllerError, match="finite"):
        RecedingHorizonController(P, [(float("nan"), "goal", box)])
    with pytest.raises(ControllerError, match="two changes of one region at one time"):
        RecedingHorizonController(P, [(1.0, "goal", box), (1.0, "goal", None)])
    with pytest.raises(ControllerError, match="must be a Polytope"):
        RecedingHorizonController(P, [(1.0, "goal", "not a polytope")])
    with pytest.raises(ControllerError, match="1-dimensional"):
        RecedingHorizonController(P, [(1.0, "goal", Polytope.box([1], [2]))])
    with pytest.raises(ControllerError, match="not a region of the problem"):
        RecedingHorizonController(P, [(1.0, "nowhere", box)])
    with pytest.raises(ControllerError, match="not a multiple of dt"):
        RecedingHorizonController(P, [(0.3, "goal", box)])
    with pytest.raises(ScenarioError, match="finite"):
        RegionEvent(time=float("nan"), step=0, region="goal", polytope=None)
    with pytest.raises(ScenarioError, match="Polytope"):
        RegionEvent(time=1.0, step=2, region="goal", polytope=[[0, 1]])


def test_duplicate_event_in_a_scenario_names_the_path():
    with pytest.raises(ScenarioError, match=r"events\[1\]: region 'B' already changes at 3 s"):
        _scenario([B_AT_3, {**B_AT_3, "box": [[1, 2], [1, 2]]}], formula="G !B & G[8,10] goal")


# --- the step API (issue 15 item 1) ------------------------------------------------------------------

def test_step_api_is_what_run_uses():
    sc = _scenario([B_AT_3, A_ON_START_AT_3])
    scripted = controller_for_scenario(sc, method="bnb").run()
    c = controller_for_scenario(sc, method="bnb")
    x = sc.problem.x0.copy()
    A, Bm = np.asarray(sc.problem.system.A), np.asarray(sc.problem.system.B)
    for i in range(sc.problem.horizon_steps):
        rec = c.step(i * sc.problem.dt, x)
        assert rec.u.shape == (2,) and rec.status in ("planned", "kept")
        x = A @ x + Bm @ rec.u
    live = c.result(x)
    assert live.status == scripted.status == "satisfied"
    assert np.allclose(live.y, scripted.y, atol=1e-9)
    c.reset()
    assert c.step(0.0, sc.problem.x0).step == 0


def test_step_api_regions_argument_and_off_plan_state():
    sc = _scenario([{"time": 9.5, "region": "B", "box": [[9.5, 9.9], [0.1, 0.3]]}], formula="G !B & G[8,10] goal")
    P = sc.problem
    c = controller_for_scenario(sc, method="bnb")
    A, Bm = np.asarray(P.system.A), np.asarray(P.system.B)
    x = P.x0.copy()
    wall = Polytope.box([5.5, 3.0], [7.0, 7.0])
    for i in range(P.horizon_steps):
        regions = {"B": wall} if i == 4 else None
        rec = c.step(i * P.dt, x, regions)
        if i == 4:
            assert rec.regions_changed == ("B",) and rec.status == "planned"
        x = A @ x + Bm @ rec.u
        if i == 2:
            x = x + np.array([0.0, 0.3, 0.0, 0.1])  # pushed off the plan: re-planned from the measurement
    r = c.result(x)
    assert r.status == "satisfied", [(s.step, s.status, s.message) for s in r.steps]
    assert r.steps[3].status == "planned"  # off the plan by more than replan_tolerance
    assert np.all(wall.margin(r.y[4:]) <= -RHO + 1e-6)


def test_step_api_rejects_bad_calls_and_keeps_its_state():
    sc = _scenario([], formula="G[8,10] goal")
    P = sc.problem
    c = controller_for_scenario(sc, method="bnb")
    with pytest.raises(ControllerError, match="first step must be at t = 0"):
        c.step(1.0, P.x0)
    c.step(0.0, P.x0)
    for bad, match in (((0.0, P.x0), "already taken"), ((10.0, P.x0), "horizon"), ((0.5, [1, 2]), "4 finite"),
                       ((0.5, [np.nan] * 4), "4 finite"), ((math.inf, P.x0), "finite seconds")):
        with pytest.raises(ControllerError, match=match):
            c.step(*bad)
    with pytest.raises(ControllerError, match="not a region"):
        c.step(0.5, P.x0, {"nope": Polytope.box([0, 0], [1, 1])})
    rec = c.step(1.0, P.x0 + np.array([0.0, 0.0, 0.0, 0.0]))  # step 1 skipped: the held input filled in
    assert rec.step == 2
    assert c.result().status == "incomplete"


# --- fuzz: random worlds, an evaluator written here ---------------------------------------------------

def _region_at(initial, events, k, dt):
    """Replay the raw events: the polytope of every region at step k (None: not there)."""
    world = dict(initial)
    for t, name, poly in sorted(events, key=lambda e: e[0]):
        if round(t / dt) <= k:
            world[name] = poly
    return world


def _respects(y, world_at, unsafe, goal, goal_steps, rho):
    """Every sample outside every unsafe region bloated by rho; inside the goal shrunk by rho on goal_steps."""
    for k, yk in enumerate(y):
        for name in unsafe:
            poly = world_at(k).get(name)
            if poly is None:
                continue
            A, b = np.asarray(poly.A), np.asarray(poly.b)
            # outside the bloated set: some face has a.y >= b + rho
            if not np.any(A @ yk - b >= rho - 1e-6):
                return False, f"step {k} inside {name}"
    for k in goal_steps:
        A, b = np.asarray(goal.A), np.asarray(goal.b)
        if not np.all(b - A @ y[k] >= rho - 1e-6):
            return False, f"step {k} not in goal"
    return True, ""


@pytest.mark.slow
def test_fuzz_satisfied_runs_respect_the_world_as_it_was():
    rng = np.random.default_rng(14)
    dt, N = 0.5, 16
    formula = "G !A & G !B & G[6,8] goal"
    goal = Polytope.box([7.5, 4.0], [9.5, 6.0])
    satisfied = violated = 0
    for trial in range(12):
        events = []
        for name in ("A", "B"):
            for _ in range(int(rng.integers(1, 3))):
                t = float(rng.integers(0, N)) * dt
                if any(e[1] == name and e[0] == t for e in events):
                    continue
                if rng.random() < 0.2:
                    events.append((t, name, None))
                else:
                    c = rng.uniform([1.0, 2.0], [9.0, 8.0])
                    w = rng.uniform(0.5, 2.0, size=2)
                    events.append((t, name, Polytope.box(c - w / 2, c + w / 2)))
        toml_events = []
        for t, name, poly in events:
            if poly is None:
                toml_events.append({"time": t, "region": name, "remove": True})
            else:
                lo, hi = poly.bounding_box()
                toml_events.append({"time": t, "region": name, "box": [[lo[0], hi[0]], [lo[1], hi[1]]]})
        if not any(e[2] is not None for e in events if e[1] == "A") or \
                not any(e[2] is not None for e in events if e[1] == "B"):
            continue  # the loader needs a polytope for a region only events define
        try:
            sc = _scenario(toml_events, formula=formula, horizon=8.0)
        except ScenarioError:
            continue  # e.g. a removal of a region before any polytope
        r = controller_for_scenario(sc, method="bnb", budget=30.0).run()
        ok, why = _respects(r.y, lambda k: _region_at({}, events, k, dt), ("A", "B"), goal, range(12, 17), RHO)
        if r.status == "satisfied":
            satisfied += 1
            assert ok, f"trial {trial}: satisfied, but {why}; events {toml_events}"
        else:
            violated += 1
            assert not ok, f"trial {trial}: {r.status}, but the evaluator finds no violation; events {toml_events}"
        assert np.all(np.isfinite(r.u))
    assert satisfied >= 3 and violated >= 1, (satisfied, violated)


@pytest.mark.parametrize("appears_at, crossed", [(3, False), (2, True)])
def test_the_dense_check_judges_each_piece_against_the_world_as_it_was(appears_at, crossed):
    # constant speed 1 along a line: samples at 0, 1, 2, 3, ... miss the box [2.2, 2.8]; the piece between
    # samples 2 and 3 crosses it.  A box that appears at step 3 was not there during that piece
    from mtlmilp.continuous import dense_robustness_of

    line = double_integrator(1, dt=1.0, position_bounds=(-100, 100), velocity_bounds=(-5, 5), input_bounds=(-1, 1))
    x = np.array([[k, 1.0] for k in range(6)])
    u = np.zeros((5, 1))
    far, box = Polytope.box([50], [51]).renamed("obs"), Polytope.box([2.2], [2.8]).renamed("obs")
    schedule = RegionSchedule({"obs": box}, {"obs": ((appears_at, far),)})
    dense = dense_robustness_of("G !obs", schedule, line, x, u)
    assert (dense.value < 0) == crossed
    assert dense_robustness_of("G !obs", {"obs": box}, line, x, u).value < 0  # the current world alone: crossed
