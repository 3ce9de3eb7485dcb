"""Regressions from the review of robust synthesis: the latest disturbance's own term in every margin, and
``optimal`` claimed only where a lower bound over the whole policy class meets the cost."""

import itertools

import numpy as np
import pytest

from mtlmilp import Disturbance, LinearSystem, Problem, solve
from mtlmilp.solvers.backends import SolverOptions, make_backend
from mtlmilp.solvers.robust import build_robust_model
from mtlmilp.status import Status

INTEGRATOR = LinearSystem(A=[[1.0]], B=[[1.0]], dt=1.0, state_lower=[-5.0], state_upper=[5.0],
                          input_lower=[-2.0], input_upper=[2.0])


def _position_disturbed():
    # x_{k+1} = x_k + u_k + w_k, w in [-0.5, 0.5]: the disturbance moves the constrained coordinate directly
    return Problem.create(INTEGRATOR, [0.0], "G[2,2] (x <= -0.5)", rho_d=0.0, horizon=2.0,
                          disturbance=Disturbance([[1.0]], [-0.5], [0.5]), robust=True)


def test_the_margin_keeps_the_latest_disturbance_term():
    # the cheapest causal policy: u_0 = -0.5, u_1 = -0.5 - w_0 (x_2 = -1 + w_1 <= -0.5), cost 1; a margin
    # without w_1's term (r |E| = 0.5) made the robust MILP's optimum 0.5, a policy the adversary refuted
    problem = _position_disturbed()
    model, _, _ = build_robust_model(problem)
    with make_backend("highs", model, SolverOptions()) as backend:
        milp = backend.solve()
    assert milp.status is Status.OPTIMAL and milp.objective == pytest.approx(1.0, abs=1e-6)
    res = solve(problem, "full")
    assert res.robust is not None and res.robust.certified and res.robust.rounds == 1
    assert res.cost == pytest.approx(1.0, abs=1e-6)
    # every vertex sequence of the box, simulated with the returned policy (independent of the adversary)
    for w in itertools.product([-0.5, 0.5], repeat=2):
        x, _ = res.policy.simulate(np.eye(1), np.eye(1), np.eye(1), np.zeros(1), np.array(w)[:, None])
        assert x[2, 0] <= -0.5 + 1e-6


def test_optimal_only_where_a_bound_over_the_class_meets_the_cost():
    # x_1 = u_0 + w_0, w_0 in [0, 1]: u = 0 meets one side of the disjunction for every w_0 (cost 0), but a
    # side fixed for all w_0 costs 0.5; that plan is certified, yet not the cheapest policy: not `optimal`
    problem = Problem.create(INTEGRATOR, [0.0], "G[1,1] (x <= 0.5 | x >= 0.5)", rho_d=0.0, horizon=1.0,
                             disturbance=Disturbance([[1.0]], [0.0], [1.0]), robust=True)
    res = solve(problem, "full")
    assert res.robust is not None and res.robust.certified
    assert res.status is Status.FEASIBLE, res.message
    assert res.bound is not None and res.bound <= 1e-6 <= res.cost
    assert "not proven cheapest" in res.message
