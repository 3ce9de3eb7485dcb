"""Robust synthesis (issue 25): certified policies, the exact adversary, counterexample-guided synthesis.

Every certified policy is simulated against box vertices, constant extremes and thousands of uniform
samples (an independent check: the policy's own simulation and the monitor), and the certificate is
compared with the worst sampled value.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from mtlmilp import Disturbance, DisturbancePolicy, Problem, double_integrator, solve
from mtlmilp.errors import SpecError
from mtlmilp.geometry import Polytope
from mtlmilp.solvers.adversary import policy_trajectory, responses, worst_case
from mtlmilp.solvers.registry import check
from mtlmilp.status import Status
from mtlmilp.systems import LinearSystem
from mtlmilp.systems.disturbance import box_vertices_samples

E4 = [[0, 0], [0, 0], [1, 0], [0, 1]]
TOL = 1e-6


def _planar(N_s: float, regions, formula, box, rho_d=0.05, policy="affine", **kw):
    s = double_integrator(2, dt=0.5, position_bounds=(-1, 11), velocity_bounds=(-2, 2), input_bounds=(-1, 1))
    lo, hi = box
    return Problem.create(s, [0, 0, 0, 0], formula, regions, rho_d=rho_d, horizon=N_s,
                          disturbance=Disturbance(E4, lo, hi), robust=True, policy=policy, **kw)


def _sampled_worst(problem, policy, n_uniform: int, seed: int = 0) -> tuple[float, float]:
    """(least robustness, least bound slack) over vertices, constant extremes and uniform samples."""
    rng = np.random.default_rng(seed)
    ws = box_vertices_samples(problem.disturbance, problem.horizon_steps, rng, n_random_vertices=200,
                              n_uniform=n_uniform)
    mon = problem.monitor()
    sysm = problem.system
    worst, slack = np.inf, np.inf
    for w in ws:
        x, u = policy_trajectory(problem, policy, w)
        worst = min(worst, mon.evaluate(problem.outputs(x), witness=False).value)
        slack = min(slack, float(np.min(np.concatenate([
            (x[1:] - sysm.state_lower).ravel(), (sysm.state_upper - x[1:]).ravel(),
            (u - sysm.input_lower).ravel(), (sysm.input_upper - u).ravel()]))))
    return worst, slack


def _random_case(seed: int, policy: str):
    rng = np.random.default_rng(seed)
    goal_lo = rng.uniform(3.0, 4.0, size=2)
    obs_lo = rng.uniform(1.0, 1.8, size=2)
    regions = {"goal": Polytope.box(goal_lo, goal_lo + 2.0),
               "obs": Polytope.box(obs_lo, obs_lo + rng.uniform(0.5, 1.0, size=2))}
    r = rng.uniform(0.01, 0.05)
    lo = -r + rng.uniform(-0.01, 0.01, size=2)  # the midpoint is not zero
    return _planar(5.0, regions, "G !obs & F[0,5] goal", (lo, lo + 2 * r), policy=policy)


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("policy", ["affine", "open-loop"])
def test_no_sampled_disturbance_breaks_a_certified_policy(seed, policy):
    problem = _random_case(seed, policy)
    res = solve(problem, "full")
    assert res.status in (Status.OPTIMAL, Status.FEASIBLE, Status.INFEASIBLE, Status.NOT_FOUND), res.message
    if not res.ok:
        return
    assert res.robust.certified
    worst, slack = _sampled_worst(problem, res.policy, n_uniform=2500, seed=seed)
    assert worst >= problem.rho_d - TOL, (worst, res.robust.worst_robustness)
    assert slack >= -TOL
    assert res.robust.worst_robustness <= worst + TOL  # the certificate is never above a sampled value
    # the adversary's minimiser is in the box and its value is what the monitor says there
    w = res.robust.worst_disturbance
    assert np.all(w >= problem.disturbance.lower - 1e-9) and np.all(w <= problem.disturbance.upper + 1e-9)
    assert res.robust.worst_sampled >= res.robust.worst_robustness - TOL


@pytest.mark.slow
def test_the_sampling_harness_breaks_the_nominal_plan():
    """The check above can fail: the nominal optimum (planned for w = 0, at exactly rho_d) is broken."""
    problem = _random_case(0, "affine")
    nominal = solve(replace(problem, robust=False), "full")
    assert nominal.status is Status.OPTIMAL
    worst, _ = _sampled_worst(problem, DisturbancePolicy(nominal.u, None, kind="open-loop"), n_uniform=200)
    assert worst < problem.rho_d - 1e-3


def test_a_case_solves_certified_and_the_json_has_the_policy():
    problem = _random_case(0, "affine")
    res = solve(problem, "full")
    assert res.status is Status.OPTIMAL, res.message
    N, m, q = problem.horizon_steps, 2, 2
    d = res.to_dict()
    assert np.shape(d["policy"]["feedforward"]) == (N, m)
    gains = np.asarray(d["policy"]["gains"])
    assert gains.shape == (N, N, m, q)
    assert np.all(gains[np.triu_indices(N)] == 0)
    assert d["robust"]["certified"] and d["robust"]["worst_robustness"] >= problem.rho_d - TOL
    assert np.shape(d["robust"]["worst_disturbance"]) == (N, q)
    # the reported trajectory is the policy's at the box's midpoint, and the monitor passed it
    mid = np.repeat(problem.disturbance.midpoint[None, :], N, axis=0)
    x, u = policy_trajectory(problem, res.policy, mid)
    np.testing.assert_allclose(res.x, x, atol=1e-9)
    np.testing.assert_allclose(res.u, u, atol=1e-9)
    assert res.robustness >= problem.rho_d - TOL


@pytest.mark.slow
def test_affine_feedback_is_never_dearer_than_open_loop():
    a = solve(_random_case(1, "affine"), "full")
    o = solve(_random_case(1, "open-loop"), "full")
    assert a.ok
    if o.ok:
        assert a.cost <= o.cost + 1e-6
        assert o.to_dict()["policy"]["gains"] is None


def test_the_adversary_is_exact_against_a_fine_grid():
    """One disturbance component, three steps: the adversary's minimum equals the least value on a grid
    of the box (the robustness is piecewise linear, so a fine grid comes within its slope times the spacing)."""
    sysm = LinearSystem(A=[[1.0, 1.0], [0.0, 1.0]], B=[[0.5], [1.0]], dt=1.0, state_lower=[-10, -3],
                        state_upper=[10, 3], input_lower=[-1], input_upper=[1], C=[[1.0, 0.0]])
    regions = {"goal": Polytope.box([1.0], [3.0]), "bad": Polytope.box([-0.2], [0.2])}
    problem = Problem.create(sysm, [-1.0, 0.0], "F[0,3] goal & G !bad", regions, rho_d=0.0, horizon=3.0,
                             disturbance=Disturbance([[0.0], [1.0]], [-0.3], [0.2]), robust=True)
    res = solve(problem, "full")
    assert res.ok, res.message
    cert = worst_case(problem, res.policy)
    grid = np.linspace(-0.3, 0.2, 26)
    mon = problem.monitor()
    values = []
    for a in grid:
        for b in grid:
            for c in grid:
                x, _ = policy_trajectory(problem, res.policy, np.array([[a], [b], [c]]))
                values.append(mon.evaluate(problem.outputs(x), witness=False).value)
    brute = min(values)
    assert cert.proven
    assert cert.worst_robustness <= brute + TOL
    assert cert.worst_robustness >= brute - 0.02 * 3  # slope <= 3 along any axis, spacing 0.02


def _integrator(u_max: float, **kw):
    return LinearSystem(A=[[1.0]], B=[[1.0]], dt=1.0, state_lower=[-5.0], state_upper=[5.0],
                        input_lower=[-u_max], input_upper=[u_max], **kw)


def test_honesty_nominal_feasible_robust_infeasible():
    """A drift the inputs cannot cancel: w_k in [-0.3, 0.3], |u_k| <= 0.1, and |x| <= 1 for 10 steps.
    The nominal problem is feasible (u = 0); under w = +0.3 every step no input sequence keeps x <= 1."""
    sysm = _integrator(0.1)
    dist = Disturbance([[1.0]], [-0.3], [0.3])
    formula = "G (x <= 1 & x >= -1)"
    nominal = solve(Problem.create(sysm, [0.0], formula, rho_d=0.0, horizon=10.0, disturbance=dist), "full")
    assert nominal.status is Status.OPTIMAL
    for policy in ("affine", "open-loop"):
        robust = solve(Problem.create(sysm, [0.0], formula, rho_d=0.0, horizon=10.0, disturbance=dist, robust=True,
                                      policy=policy), "full")
        assert robust.status is Status.INFEASIBLE, robust.message
        assert "no causal policy can" in robust.message
        assert robust.robust is None or not robust.robust.certified


def test_counterexample_guided_synthesis_recovers_what_fixed_choices_lose():
    """x_1 = u_0 + w_0 with w_0 in [0, 1] and |u_0| <= 0.1 must satisfy x_1 <= 0.5 | x_1 >= 0.5: no single
    side holds for every w_0 (the robust MILP is infeasible), but u_0 = 0 satisfies one side for each."""
    sysm = _integrator(0.1)
    problem = Problem.create(sysm, [0.0], "G[1,1] (x <= 0.5 | x >= 0.5)", rho_d=0.0, horizon=1.0,
                             disturbance=Disturbance([[1.0]], [0.0], [1.0]), robust=True)
    res = solve(problem, "full")
    assert res.status is Status.OPTIMAL, res.message
    assert res.robust.certified and len(res.robust.counterexamples) >= 1
    assert res.robust.worst_robustness == pytest.approx(0.0, abs=1e-6)
    worst, _ = _sampled_worst(problem, res.policy, n_uniform=500)
    assert worst >= -TOL


def test_methods_without_robust_synthesis_refuse_through_the_registry():
    problem = _random_case(0, "affine")
    for method in ("bnb", "critical"):
        with pytest.raises(SpecError) as info:
            check(method, problem)
        assert "robust" in str(info.value) and "use method 'full'" in str(info.value)
        with pytest.raises(SpecError):
            solve(problem, method)
    assert check("auto", problem).name == "full"


def test_a_time_limit_never_claims_more_than_it_proved():
    problem = _random_case(0, "affine")
    res = solve(problem, "full", time_limit=0.02)
    assert res.status in (Status.TIME_LIMIT, Status.NOT_FOUND, Status.FEASIBLE, Status.OPTIMAL), res.status
    if res.ok:
        assert res.robust.certified
    else:
        assert res.x is None and res.policy is None


@pytest.mark.parametrize("formula", [
    "F[0,3] goal & G !bad",
    "G[0,3] (goal | !bad)",
    "(x >= -2) U[0,3] goal",
    "!bad R[0,3] (x <= 2.5)",
    "F[1,2] G[0,1] goal",
])
def test_the_adversary_matches_a_grid_on_random_policies(formula):
    """The certificate alone, on policies drawn at random (not synthesised): the adversary's proven minimum is
    never above the least value on a grid of the box, and at most its slope times half the spacing below."""
    rng = np.random.default_rng(sum(map(ord, formula)))
    sysm = LinearSystem(A=[[1.0, 1.0], [0.0, 1.0]], B=[[0.5], [1.0]], dt=1.0, state_lower=[-20, -10],
                        state_upper=[20, 10], input_lower=[-5], input_upper=[5], C=[[1.0, 0.0]])
    regions = {"goal": Polytope.box([0.5], [2.0]), "bad": Polytope.box([-0.3], [0.3])}
    dist = Disturbance([[0.2], [1.0]], [-0.4], [0.3])
    problem = Problem.create(sysm, [-1.0, 0.3], formula, regions, horizon=3.0, disturbance=dist, robust=True)
    N = problem.horizon_steps
    K = np.zeros((N, N, 1, 1))
    for k in range(N):
        for j in range(k):
            K[k, j] = rng.normal(scale=0.8)
    policy = DisturbancePolicy(rng.normal(scale=0.5, size=(N, 1)), K)
    cert = worst_case(problem, policy)
    assert cert.proven
    grid = np.linspace(-0.4, 0.3, 15)
    mon = problem.monitor()
    brute = np.inf
    for a in grid:
        for b in grid:
            for c in grid:
                x, _ = policy_trajectory(problem, policy, np.array([[a], [b], [c]]))
                brute = min(brute, mon.evaluate(problem.outputs(x), witness=False).value)
    P, _ = responses(problem, policy)
    slope = max(float(np.abs(P[k, :k, 0, 0]).sum()) for k in range(1, N + 1))
    half = (grid[1] - grid[0]) / 2
    assert cert.worst_robustness <= brute + TOL
    assert cert.worst_robustness >= brute - slope * half - TOL
    assert cert.worst_sampled == pytest.approx(
        mon.evaluate(problem.outputs(policy_trajectory(problem, policy, cert.worst_disturbance)[0]),
                     witness=False).value)
