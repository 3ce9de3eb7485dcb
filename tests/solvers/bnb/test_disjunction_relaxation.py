"""bnb's disjunctive hull (``relaxation=``, solvers/bnb/relax.py): it never cuts off a trajectory that
satisfies its instance (checked against the robustness monitor on random input sequences), the
optimum with it is the full MILP's for L1 and max_robustness, and a bad value is a typed error."""

from __future__ import annotations

import math

import numpy as np
import pytest

import mtlmilp
from mtlmilp import Polytope
from mtlmilp.errors import SolverOptionsError
from mtlmilp.problem import Problem
from mtlmilp.solvers.backends import SolverOptions
from mtlmilp.solvers.bnb import RELAXATIONS, solve_bnb
from mtlmilp.solvers.bnb.search import Search
from mtlmilp.status import Status
from mtlmilp.systems import double_integrator

FORMULA = "G[0,1] (a | b | c | e) & F[0.5,3] c & (!d U[0,3] e) & G[1,3] !d & (a | F[1,3] (b | e))"


def small_problem(seed: int, objective: str = "l1", N_time: float = 3.0) -> Problem:
    rng = np.random.default_rng(seed)
    system = double_integrator(2, 0.5, position_bounds=(0, 4), velocity_bounds=(-2, 2), input_bounds=(-1.5, 1.5))
    regions = {}
    for name in "abcde":
        lo = rng.uniform(0, 3, size=2)
        regions[name] = Polytope.box(lo, lo + rng.uniform(0.8, 2.0, size=2))
    x0 = [*rng.uniform(0.5, 3.5, size=2), 0.0, 0.0]
    return Problem.create(system, x0, FORMULA, regions, rho_d=float(rng.choice([0.0, 0.05])), horizon=N_time,
                          objective=objective)


class _AllViolated:
    """Signals that are -inf everywhere: every pending instance gets its block."""

    def __getitem__(self, g):
        return _Row()


class _Row:
    def __getitem__(self, k):
        return -math.inf


@pytest.mark.slow
@pytest.mark.parametrize("objective", ["l1", "max_robustness"])
def test_hull_never_cuts_a_trajectory_that_satisfies_its_instance(objective):
    """Each globally required instance alone: its block admits every simulated trajectory the monitor says
    satisfies it (fix the LP's states and inputs to the trajectory; for max_robustness also r = its robustness)."""
    checked = 0
    for seed in range(4):
        problem = small_problem(seed, objective)
        N = problem.horizon_steps
        probe = Search(problem, SolverOptions(), "hybrid", True, True, True, True, "hull-all")
        instances = list(probe.hull.pending)
        probe_lo, probe_hi = probe.hull.y_lo, probe.hull.y_hi
        probe.lp.close()
        assert instances
        rng = np.random.default_rng(100 + seed)
        lo_u, hi_u = np.asarray(problem.system.input_lower, float), np.asarray(problem.system.input_upper, float)
        trajs = []
        for _ in range(300):
            u = rng.uniform(0.4 * lo_u, 0.4 * hi_u, size=(N, lo_u.size))
            x = problem.system.simulate(problem.x0, u)
            y = problem.system.outputs(x)
            # the hull is valid for the formula's solutions, which lie in the static box (states within
            # their bounds, outputs in the box the formula implies): other trajectories are no test of it
            inside = (np.all(x >= problem.system.state_lower - 1e-9) and np.all(x <= problem.system.state_upper + 1e-9)
                      and np.all(y >= probe_lo - 1e-9) and np.all(y <= probe_hi + 1e-9))
            if not inside:
                continue
            sig = problem.monitor().evaluate(y, witness=False).signals
            trajs.append((x, u, [np.asarray(v) for v in sig.values()]))
        for g, k in instances:
            search = Search(problem, SolverOptions(), "hybrid", True, True, True, True, "hull-all")
            search.hull.pending = [(g, k)]
            if not search.hull.add_violated(_AllViolated(), 0.0):
                search.lp.close()
                continue  # no relaxation for this one (an alternative without conjuncts)
            backend, traj = search.lp.lp, search.traj
            for x, u, sig in trajs:
                rho = float(sig[g][k])
                if rho < problem.rho_d + 1e-4:
                    continue  # the monitor says it does not satisfy the instance: nothing to check
                cols = np.concatenate([traj.x.reshape(-1), traj.u.reshape(-1)])
                vals = np.concatenate([x.reshape(-1), u.reshape(-1)])
                backend.change_col_bounds(cols, vals - 1e-7, vals + 1e-7)
                if search.rho_col is not None:
                    r = min(rho, search.rho_cap) - 1e-6
                    backend.change_col_bounds([search.rho_col], r, r)
                res = backend.solve()
                assert res.status is Status.OPTIMAL, (seed, search.walk.formulas[g], k, rho, res.status)
                checked += 1
            search.lp.close()
    assert checked > 20  # the random trajectories did exercise the blocks


@pytest.mark.slow
@pytest.mark.parametrize("objective", ["l1", "max_robustness"])
@pytest.mark.parametrize("relaxation", ["hull-all", "step"])
def test_optimum_with_the_hull_is_the_full_milps(objective, relaxation):
    feasible = 0
    for seed in range(8):
        problem = small_problem(seed, objective)
        full = mtlmilp.solve(problem, method="full", mip_gap=1e-9)
        feasible += full.status is Status.OPTIMAL
        bnb = mtlmilp.solve(problem, method="bnb", relaxation=relaxation, mip_gap=1e-9)
        assert bnb.status is full.status, (seed, bnb.status, full.status, bnb.message)
        if full.status is Status.OPTIMAL:
            assert bnb.cost == pytest.approx(full.cost, rel=1e-6, abs=1e-6), seed
            assert bnb.bound <= bnb.cost + 1e-7  # (the monitor recomputes the cost: round-off)
            assert bnb.robustness >= problem.rho_d - 1e-6  # re-checked by the monitor
    assert feasible >= 2


@pytest.mark.slow
def test_hull_bounds_max_robustness_at_the_root():
    """Stepping stones, max_robustness: the root LP with every single-step hull of G (stone1 | ... | goal) is a
    valid bound (>= the full MILP's optimum robustness); so is a node's with some stones committed."""
    from mtlmilp.scenarios import load_scenario

    problem = load_scenario("stlpy_stepping_stones").problem.with_objective("max_robustness")
    full = mtlmilp.solve(problem, method="full", mip_gap=1e-9)
    assert full.status is Status.OPTIMAL
    s_off = Search(problem, SolverOptions(), "hybrid", True, True, True, True, "off")
    s_on = Search(problem, SolverOptions(), "hybrid", True, True, True, True, "step")
    assert s_on.hull.add_violated(_AllViolated(), 0.0) >= 10
    off, _, _ = s_off.lp.solve(frozenset())
    on, _, _ = s_on.lp.solve(frozenset())
    # LP values are -r: the hull's is a valid bound (<= the optimum's cost), never weaker than without
    assert off == pytest.approx(-s_off.rho_cap)
    assert off - 1e-9 <= on <= full.cost + 1e-7
    # the optimum's own decisions: commit the stone each step of full's plan is deepest in
    sig = problem.monitor().evaluate(full.y, witness=False).signals
    walk = s_on.walk
    rows = set()
    for g, f in enumerate(walk.formulas):
        if walk.kind[g] == 0 and walk.safe_sides[g] is not None:  # a safe atom: commit it where full's plan is in it
            vals = np.asarray(sig[f])
            for k in range(problem.horizon_steps + 1):
                if vals[k] >= -full.cost - 1e-7:
                    rows.update(walk.safe_sides[g][k])
    both = [s.lp.solve(frozenset(rows))[0] for s in (s_off, s_on)]
    assert both[0] - 1e-9 <= both[1] <= full.cost + 1e-6


@pytest.mark.parametrize("bad", ["hul", "", None, 1, "HULL"])
def test_a_bad_relaxation_is_a_typed_error(bad):
    problem = small_problem(0)
    with pytest.raises(SolverOptionsError, match="relaxation"):
        solve_bnb(problem, relaxation=bad)
    assert "auto" in RELAXATIONS and "off" in RELAXATIONS
