"""Guarantees between samples (issue 10): the dense robustness bound and synthesis with it.

The oracle for the dense bound is independent of the package's path code: the true path is
re-sampled on a fine grid (the double integrator by its closed form ``p + v tau + u tau^2 / 2``,
other systems with scipy's ``solve_ivp`` or straight lines), and the package's *sampled* monitor is
run on that grid with ``dt / M``.  The dense bound must never be above it (for every formula: a
*for all* may only take a smaller value, an *exists* only witnesses that the fine grid also has).
"""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import mtlmilp
from mtlmilp import Polytope, Problem, SpecError, Status, robustness
from mtlmilp.continuous import dense_robustness_of
from mtlmilp.reductions.dense_time import strengthened_problem
from mtlmilp.logic import nnf
from mtlmilp.scenarios import load_scenario
from mtlmilp.result import verified_result
from mtlmilp.systems import LinearSystem, double_integrator
from mtlmilp.systems.intersample import chord_deviation_bound, output_path

from strategies import formulas
from repo_paths import BENCHMARKS

REGIONS = {"a": Polytope.box([1.0, 1.0], [3.0, 2.5]), "b": Polytope.box([-1.0, 0.0], [0.5, 4.0]),
           "c": Polytope.box([2.0, -1.0], [4.0, 1.5])}


def di_fine(x, u, dt, M):
    """Closed-form double-integrator positions at M points per step (2-D)."""
    out = []
    for k in range(u.shape[0]):
        p, v = x[k, :2], x[k, 2:]
        for i in range(M):
            tau = i * dt / M
            out.append(p + v * tau + 0.5 * u[k] * tau * tau)
    out.append(x[-1, :2])
    return np.array(out)


def random_di_trajectory(rng, N, dt=0.5):
    sysm = double_integrator(2, dt, input_bounds=1.0)
    u = rng.uniform(-1, 1, size=(N, 2))
    x0 = np.concatenate([rng.uniform(0, 3, 2), rng.uniform(-1, 1, 2)])
    return sysm, sysm.simulate(x0, u), u


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(f=formulas(max_leaves=5, max_hi_halves=4), seed=st.integers(0, 2**31 - 1))
def test_dense_bound_never_above_a_fine_grid(f, seed):
    rng = np.random.default_rng(seed)
    dt, M = 0.5, 10
    N = 12
    sysm, x, u = random_di_trajectory(rng, N, dt)
    dense = dense_robustness_of(f, REGIONS, sysm, x, u)
    fine = robustness(f, di_fine(x, u, dt, M), REGIONS, dt=dt / M, allow_partial=True).value
    coarse = robustness(f, x[:, :2], REGIONS, dt=dt, allow_partial=True).value
    assert dense.value <= fine + 1e-9
    assert dense.value <= coarse + 1e-9


def test_dense_bound_is_tight_for_always_avoid():
    """G !c on a path that dips into c between samples: the bound is the true depth (fine grid)."""
    rng = np.random.default_rng(3)
    for _ in range(8):
        sysm, x, u = random_di_trajectory(rng, 10)
        for f in ("G !c", "G a", "G (x <= 2.5)"):
            dense = dense_robustness_of(f, REGIONS, sysm, x, u).value
            fine = robustness(f, di_fine(x, u, 0.5, 200), REGIONS, dt=0.5 / 200).value
            # margin of a box along a quadratic: the exact per-face minimum, so only the corner pieces lose
            assert fine - 0.02 <= dense <= fine + 1e-9


def test_a_dip_between_samples_is_found():
    """Both samples outside the obstacle, the arc through it: the sampled monitor says 0.5, the dense bound < 0."""
    sysm = double_integrator(1, 1.0, input_bounds=4.0)
    # p(0) = 0, v = 0, u = 4: p(tau) = 2 tau^2; sampled only at 0 and 1 (p = 2): obstacle [0.2, 1.5]
    obstacle = {"o": Polytope.box([0.2], [1.5])}
    sysm2 = double_integrator(1, 1.0, input_bounds=8.0)
    x = np.array([[0.0, 0.0], [2.0, 4.0], [2.0, -4.0]])
    u = np.array([[4.0], [-8.0]])
    assert np.allclose(sysm2.simulate(x[0], u), x)
    sampled = robustness("G !o", x[:, :1], obstacle, dt=1.0).value
    dense = dense_robustness_of("G !o", obstacle, sysm2, x, u)
    assert sampled > 0.19 and dense.value < -0.6
    assert dense.dip.region == "o" and dense.dip.between and dense.dip.step == 0
    assert sysm.is_continuous


def test_general_zoh_system_bound_against_solve_ivp():
    """A damped oscillator (C Ac^2 != 0): the second-derivative bound, checked against scipy's integrator."""
    from scipy.integrate import solve_ivp

    Ac = np.array([[0.0, 1.0], [-4.0, -0.4]])
    Bc = np.array([[0.0], [1.0]])
    dt = 0.5
    sysm = LinearSystem.from_continuous(Ac, Bc, np.array([[1.0, 0.0]]), dt, state_lower=[-5, -5], state_upper=[5, 5],
                                        input_lower=[-1], input_upper=[1])
    rng = np.random.default_rng(1)
    u = rng.uniform(-1, 1, size=(10, 1))
    x = sysm.simulate([1.0, 0.0], u)
    M = 50
    pts = []
    for k in range(10):
        sol = solve_ivp(lambda t, s: Ac @ s + Bc[:, 0] * u[k, 0], (0, dt), x[k], t_eval=np.arange(M) * dt / M,
                        rtol=1e-11, atol=1e-12)
        pts.append(sol.y[0])
    fine = np.concatenate(pts + [x[-1:, 0]])[:, None]
    regions = {"band": Polytope.box([-0.3], [0.3])}
    for f in ("G !band", "G (x <= 0.9)", "F[0,2] band", "G[0,3] (x >= -2)"):
        dense = dense_robustness_of(f, regions, sysm, x, u).value
        oracle = robustness(f, fine, regions, dt=dt / M).value
        assert dense <= oracle + 1e-7
        if f.startswith("G"):
            assert dense >= oracle - 0.05
    assert output_path(sysm, x, u).kind == "zoh"


def test_discrete_only_system_uses_chords():
    sysm = LinearSystem(np.eye(1), np.ones((1, 1)), dt=1.0)
    x = np.array([[0.0], [2.0]])
    u = np.array([[2.0]])
    regions = {"o": Polytope.box([0.9], [1.1])}
    dense = dense_robustness_of("G !o", regions, sysm, x, u)
    assert output_path(sysm, x, u).kind == "chord"
    assert dense.value == pytest.approx(-0.1)  # the chord passes through the middle of o
    assert chord_deviation_bound(sysm, np.array([1.0])) == 0.0


def test_chord_deviation_bound_of_the_double_integrator():
    sysm = double_integrator(2, 0.5, input_bounds=(np.array([-1.0, -2.0]), np.array([1.0, 2.0])))
    assert chord_deviation_bound(sysm, np.array([1.0, 0.0])) == pytest.approx(0.25 / 8)
    assert chord_deviation_bound(sysm, np.array([0.0, -1.0])) == pytest.approx(2 * 0.25 / 8)
    free = double_integrator(2, 0.5)
    with pytest.raises(SpecError, match="cannot be bounded"):
        chord_deviation_bound(free, np.array([1.0, 0.0]))


def strengthened_value(problem, x):
    """The sampled robustness of the reduced problem's formula (reductions/dense_time.py) on states ``x``."""
    reduced = strengthened_problem(problem)
    return reduced.monitor().evaluate(reduced.outputs(x), witness=False).value


def test_strengthened_formula_is_sound_on_random_plans():
    """``min(rho(phi^P), rho_d)`` at the samples is a lower bound of the dense bound, for every trajectory.

    The rewrite's implication ``rho(phi^P) >= r  =>  dense >= r`` holds for every ``r <= rho_d`` (the
    control points' half-spaces do not depend on the sign of ``r``; a corner row's threshold is set at
    ``rho_d``), so it is checked as an inequality between the two values, which random trajectories
    exercise at every level.
    """
    rng = np.random.default_rng(7)
    texts = ["G !c", "G[0,2] a", "F[1,3] a", "G (F[0,1] b)", "a U[0,2] b", "!c R[0.5,2] a", "F[1,1] a",
             "G[0,2] (a | !c)", "F (G[0,1] a)", "b U[1,2] (a & !c)", "G (x <= 2)", "G[0,1.5] F[0.5,1] !a",
             "G (b R[1,2] !c)", "G (a U[0.5,1] b)", "F[0,2] (G[0.5,0.5] !a)"]
    sysm = double_integrator(2, 0.5, input_bounds=1.0)
    finite = 0
    for trial in range(12):
        _, x, u = random_di_trajectory(rng, 10)
        x[:, :2] = x[:, :2] * 0.6 + 0.8  # keep the path near the regions, so that values are finite and varied
        x = sysm.simulate(x[0], u)
        rho_d = float(rng.choice([0.0, 0.05, 0.3]))
        for text in texts:
            problem = Problem.create(sysm, x[0], text, REGIONS, rho_d=rho_d, horizon=5.0, continuous_time=True)
            rho_s = strengthened_value(problem, x)
            dense = dense_robustness_of(nnf(problem.formula), REGIONS, sysm, x, u).value
            assert dense >= min(rho_s, rho_d) - 1e-9, (text, rho_d, rho_s, dense)
            finite += math.isfinite(rho_s)
    assert finite > 100


# --- synthesis ---------------------------------------------------------------------------------


def _scenario_problem(name, continuous):
    P = load_scenario(name).problem
    return dataclasses.replace(P, continuous_time=continuous)


def test_reach_avoid_continuous_mode_removes_the_collision():
    sample = mtlmilp.solve(_scenario_problem("stlpy_reach_avoid", False), "bnb")
    assert sample.status is Status.OPTIMAL and sample.robustness >= 0.1 - 1e-6
    assert sample.robustness_continuous < -0.25  # the chord from x[5] to x[6] cuts the obstacle
    dip = sample.continuous_dip
    assert dip.region == "obstacle" and dip.between and dip.step == 5

    res = mtlmilp.solve(_scenario_problem("stlpy_reach_avoid", True), "bnb")
    assert res.status is Status.OPTIMAL and res.continuous_time
    assert res.robustness_continuous >= 0.1 - 1e-6
    obstacle = load_scenario("stlpy_reach_avoid").problem.regions["obstacle"]
    fine = di_fine(res.x, res.u, 1.0, 200)
    assert np.min(-np.asarray(obstacle.margin(fine))) >= 0.1 - 1e-6  # independent dense sampler
    assert res.cost <= 1.3 * sample.cost
    assert json.loads(json.dumps(res.to_dict()))["robustness_continuous"] == pytest.approx(res.robustness_continuous)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["phi1", "stlpy_reach_avoid"])
def test_methods_agree_in_continuous_mode(name):
    P = _scenario_problem(name, True)
    bnb = mtlmilp.solve(P, "bnb")
    full = mtlmilp.solve(P, "full")
    assert bnb.status is Status.OPTIMAL and full.status is Status.OPTIMAL
    assert bnb.cost == pytest.approx(full.cost, rel=1e-6)
    for r in (bnb, full):
        assert r.robustness_continuous >= P.rho_d - 1e-6
    crit = mtlmilp.solve(P, "critical")
    # G !unsafe strengthens to a disjunction: outside Theorem 1, critical is a heuristic
    assert crit.status is not Status.OPTIMAL
    if crit.status.has_solution:
        assert crit.cost >= bnb.cost * (1 - 1e-6) and crit.robustness_continuous >= P.rho_d - 1e-6


@pytest.mark.slow
@pytest.mark.parametrize("name, encodings", [("phi2", ("boolean",)), ("stlpy_reach_avoid", ("robustness",))])
def test_full_encodings_agree_with_bnb_in_continuous_mode(name, encodings):
    # BluSTL's robustness encoding of phi1/phi2's strengthened formula (8 alternatives per step) does not
    # finish within minutes on HiGHS (phi1: still 'feasible' at J = 32.7 after 60 s): only reach_avoid here.
    P = _scenario_problem(name, True)
    bnb = mtlmilp.solve(P, "bnb")
    assert bnb.status is Status.OPTIMAL
    for encoding in encodings:
        full = mtlmilp.solve(P, "full", encoding=encoding)
        assert full.status is Status.OPTIMAL
        assert bnb.cost == pytest.approx(full.cost, rel=1e-6)
        assert full.robustness_continuous >= P.rho_d - 1e-6


def test_a_plan_that_fails_between_samples_is_an_error():
    Ps = _scenario_problem("stlpy_reach_avoid", False)
    sample = mtlmilp.solve(Ps, "bnb")
    Pc = dataclasses.replace(Ps, continuous_time=True)
    checked = verified_result(Pc, Status.OPTIMAL, sample.x, sample.u, method="test", solver="none")
    assert checked.status is Status.ERROR
    assert "continuous-time robustness" in checked.message and "obstacle" in checked.message


def test_continuous_time_needs_bounded_inputs_where_only_the_margin_bounds_the_arc():
    # a damped oscillator's path is no polynomial: the arc-vs-chord margin needs input bounds
    osc = LinearSystem.from_continuous(np.array([[0.0, 1.0], [-4.0, -0.4]]), np.array([[0.0], [1.0]]),
                                       np.array([[1.0, 0.0]]), 0.5)
    with pytest.raises(SpecError, match="continuous_time"):
        Problem.create(osc, [0, 0], "G !o", {"o": Polytope.box([1], [2])}, horizon=2.0, continuous_time=True)
    # the double integrator's arcs are bounded by their control points, whatever the inputs (issue 24)
    sysm = double_integrator(2, 0.5)
    Problem.create(sysm, [0, 0, 0, 0], "G !o", {"o": Polytope.box([1, 1], [2, 2])}, horizon=2.0,
                   continuous_time=True)
    with pytest.raises(SpecError, match="continuous_time"):
        Problem.create(sysm, [0, 0, 0, 0], "G !o", {"o": Polytope.box([1, 1], [2, 2])}, horizon=2.0,
                       continuous_time="yes")


def test_inconsistent_continuous_model_is_rejected():
    from mtlmilp import SystemModelError

    with pytest.raises(SystemModelError, match="zero-order hold"):
        LinearSystem(np.eye(2), np.ones((2, 1)), dt=0.5, Ac=np.zeros((2, 2)), Bc=np.zeros((2, 1)))


def test_scenario_key_and_cli(tmp_path, capsys):
    from mtlmilp.cli import main
    from mtlmilp.scenarios import parse_scenario

    import tomllib

    from mtlmilp.scenarios.loader import _bundled_dir

    data = tomllib.loads(_bundled_dir().joinpath("stlpy_reach_avoid.toml").read_text())
    data["spec"]["continuous_time"] = True
    assert parse_scenario(data).problem.continuous_time
    data["spec"]["continuous_time"] = "yes"
    with pytest.raises(mtlmilp.ScenarioError, match="spec.continuous_time"):
        parse_scenario(data)

    out = tmp_path / "r.json"
    assert main(["solve", "stlpy_reach_avoid", "--method", "bnb", "--json", str(out)]) == 0
    printed = capsys.readouterr()
    lines = [ln for ln in (printed.out + printed.err).splitlines() if "use --continuous-time" in ln]
    assert len(lines) == 1 and "inside 'obstacle'" in lines[0] and "between t=5 s and 6 s" in lines[0]
    record = json.loads(out.read_text())
    assert record["robustness_continuous"] < 0 and record["continuous_time"] is False

    assert main(["solve", "stlpy_reach_avoid", "--method", "bnb", "--continuous-time", "--json", str(out)]) == 0
    printed = capsys.readouterr()
    assert "use --continuous-time" not in printed.out + printed.err
    record = json.loads(out.read_text())
    assert record["continuous_time"] is True and record["robustness_continuous"] >= 0.1 - 1e-6


# --- the controller and the robot ------------------------------------------------------------


@pytest.mark.slow
def test_receding_horizon_keeps_the_guarantee_on_the_executed_path():
    from mtlmilp.control import controller_for_scenario

    sc = load_scenario("m3pi_dynamic")
    res = controller_for_scenario(sc, method="bnb", continuous_time=True, budget=30.0).run()
    assert res.status == "satisfied" and res.continuous_time
    assert res.robustness_continuous >= sc.problem.rho_d - 1e-6
    fine = di_fine(res.x, res.u, sc.problem.dt, 50)  # independent closed-form re-sampling
    for name in ("unsafe1", "unsafe2"):
        assert np.min(-np.asarray(res.regions[name].margin(fine))) >= sc.problem.rho_d - 1e-6
    assert json.loads(json.dumps(res.to_dict()))["robustness_continuous"] == pytest.approx(res.robustness_continuous)


def test_unicycle_path_is_checked_densely():
    """The robot's own integrated path: the bound is below the robustness at every recorded point."""
    from mtlmilp.control import controller_for_scenario

    sc = load_scenario("m3pi_static")
    res = controller_for_scenario(sc, method="bnb", plant="unicycle", budget=30.0).run()
    assert res.path is not None and res.path.kind == "lipschitz"
    pts = res.path.points()  # 64 integrator points per step, from solve_ivp's dense output
    fine = robustness(sc.problem.formula, pts, sc.problem.regions, dt=sc.problem.dt / res.path.pieces).value
    assert res.robustness_continuous <= fine + 1e-9
    assert res.robustness_continuous >= fine - 0.5 * res.path.dt / res.path.pieces  # within L h / 2 (L = 0.5)


# --- random instances (a small version of benchmarks/stress_exactness.py --continuous-time) -----


def _stress_module():
    import importlib.util
    import sys

    path = BENCHMARKS / "stress_exactness.py"
    if "stress_exactness" in sys.modules:
        return sys.modules["stress_exactness"]
    spec = importlib.util.spec_from_file_location("stress_exactness", path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules["stress_exactness"] = mod  # dataclasses look their module up there
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.parametrize("seed, tiny", [(s, True) for s in range(0, 12)] + [(s, False) for s in (520, 533, 547, 561)])
def test_random_instances_in_continuous_mode(seed, tiny):
    """Every method on the strengthened problem: they agree, and no plan is below rho_d on an
    independent fine-grid re-sampling of its true path (the stress script's own recursion)."""
    stress = _stress_module()
    inst = stress.random_instance(seed, tiny=tiny)
    inst.continuous = True
    cat, problems, _ = stress.check_instance(inst, time_limit=10.0, brute=tiny)
    assert cat in ("ok", "invalid", "timeout"), (inst.describe(), problems)
