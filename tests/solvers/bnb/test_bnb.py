"""Tests of ``method="bnb"``: its optimum is the full MILP's (an independent oracle), on the paper's
phi1/phi2 and on seeded random instances covering G, F, |, U, R and nested F G; infeasible exactly
when ``full`` is; the time-limit path; counts and warm starts."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

import mtlmilp
from mtlmilp import Polytope
from mtlmilp.logic import Region
from mtlmilp.problem import Problem
from mtlmilp.result import Commitment, WarmStart
from mtlmilp.status import Status
from mtlmilp.systems import double_integrator

REL = 1e-6


def di():
    return double_integrator(2, 0.5, position_bounds=(0, 10), velocity_bounds=(-2, 2), input_bounds=(-1, 1))


PAPER_REGIONS = {"unsafe": Polytope.box([3.5, 2], [5.5, 6.5]), "goal": Polytope.box([7, 3], [9, 5])}
PHI1 = "G !unsafe & G[8.5,10] goal"
PHI2 = "G !unsafe & F[5.5,7.5] G[0,1.5] goal"


def paper_problem(formula):
    return Problem.create(di(), [0.5, 4, 0, 0], formula, PAPER_REGIONS, rho_d=0.5, horizon=10)


def assert_same(p, **kw):
    full = mtlmilp.solve(p, method="full")
    bnb = mtlmilp.solve(p, method="bnb", **kw)
    assert full.status in (Status.OPTIMAL, Status.INFEASIBLE), full.message
    assert bnb.status is full.status, (bnb.status, full.status, bnb.message)
    if full.status is Status.OPTIMAL:
        assert bnb.cost == pytest.approx(full.cost, rel=REL, abs=1e-7)
        assert bnb.robustness >= p.rho_d - 1e-6
        assert bnb.gap == pytest.approx(0.0, abs=1e-6)
        assert bnb.bound == pytest.approx(bnb.cost, rel=REL, abs=1e-7)
    return full, bnb


@pytest.mark.parametrize("formula", [PHI1, PHI2])
def test_paper_formulas_match_full(formula):
    _, bnb = assert_same(paper_problem(formula))
    assert bnb.counts.nodes >= 1 and bnb.counts.lps >= bnb.counts.nodes
    assert bnb.counts.iterations > 0 and bnb.counts.binaries == 0
    assert bnb.method == "bnb"


@pytest.mark.parametrize("node_selection", ["best", "depth"])
def test_node_selections_agree(node_selection):
    assert_same(paper_problem(PHI2), node_selection=node_selection)


# --- seeded random instances ---------------------------------------------------------------

TEMPLATES = [
    "G !o1 & F[{a},{b}] g1",
    "G (!o1 & !o2) & (F[{a},{b}] g1 | F[{a},{b}] g2)",
    "G !o1 & F[{a},{b}] G[0,{c}] g1",
    "!o1 U[{a},{b}] g1",
    "(G !o2) & (g1 R[0,{b}] !o1)",
    "G !o1 & F[{a},{b}] (g1 | g2) & G[{a},{b}] !o2",
    "G !o2 & F[{a},{b}] (x >= 6.5)",
    "F[0,{b}] G[0,{c}] (g1 | g2) & G !o1",
    "(!o1 & !o2) U[{a},{b}] (g1 | g2)",
    "G[0,{b}] (!o1 | x <= 1.5)",
]


def random_box(rng, lo=0.5, hi=9.5, size=(1.0, 3.0)):
    w = rng.uniform(*size, 2)
    c = rng.uniform(lo + w / 2, hi - w / 2)
    return Polytope.box(c - w / 2, c + w / 2)


def random_problem(seed):
    rng = np.random.default_rng(seed)
    N = int(rng.integers(6, 17))
    T = N * 0.5
    template = TEMPLATES[seed % len(TEMPLATES)]
    a = 0.5 * int(rng.integers(0, max(1, N // 2)))
    b = min(T - 1.0, a + 0.5 * int(rng.integers(1, max(2, N // 2))))
    b = max(b, a)
    c = 0.5 * int(rng.integers(0, 3))
    formula = template.format(a=a, b=b, c=c)
    start = rng.uniform(1.0, 5.0, 2)
    regions = {
        "o1": random_box(rng, 2.0, 8.0),
        "o2": random_box(rng, 2.0, 8.0),
        "g1": random_box(rng, start.min(), start.max() + 4.0, (1.5, 3.0)),
        "g2": random_box(rng, 1.0, 9.0, (1.5, 3.0)),
    }
    used = {k: v for k, v in regions.items() if k in formula}
    rho = float(rng.choice([0.0, 0.2, 0.5]))
    return Problem.create(di(), [*start, 0, 0], formula, used, rho_d=rho, horizon=T)


@pytest.mark.slow
def test_random_instances_match_full():
    statuses = []
    for seed in range(80):
        p = random_problem(seed)
        full, _ = assert_same(p)
        statuses.append(full.status)
    # the family must exercise both outcomes, or the test proves little
    assert statuses.count(Status.OPTIMAL) >= 10
    assert statuses.count(Status.INFEASIBLE) >= 3


def test_infeasible_start_inside_obstacle():
    p = Problem.create(di(), [4.5, 4, 0, 0], "G !unsafe & F[4,5] goal", PAPER_REGIONS, rho_d=0.0, horizon=5)
    r = mtlmilp.solve(p, method="bnb")
    assert r.status is Status.INFEASIBLE and r.x is None


def test_time_limit_path():
    p = paper_problem(PHI2)
    r = mtlmilp.solve(p, method="bnb", time_limit=1e-3)
    assert r.status in (Status.FEASIBLE, Status.TIME_LIMIT, Status.OPTIMAL)
    assert r.timings.total_s < 2.0
    # stopped before the proof: a FEASIBLE result carries a verified trajectory and a bound below it
    if r.status is Status.FEASIBLE:
        assert r.robustness >= p.rho_d - 1e-6 and r.bound <= r.cost + 1e-9


def test_warm_starts_keep_the_optimum():
    p = paper_problem(PHI2)
    first = mtlmilp.solve(p, method="bnb")
    state = first.warm_start
    assert state.commitments and state.decisions
    again = mtlmilp.solve(p, method="bnb", warm_start=replace(state, incumbent=(first.x, first.u)))
    assert again.status is Status.OPTIMAL and again.cost == pytest.approx(first.cost, rel=REL)
    # receding horizon: fix the first inputs of the optimum, the plan stays optimal
    q = p.with_fixed_inputs(first.u[:3])
    r = mtlmilp.solve(q, method="bnb", warm_start=state)
    assert r.status is Status.OPTIMAL and r.cost == pytest.approx(first.cost, rel=REL)


def test_a_warm_start_of_another_problem_is_dropped_not_an_error():
    """Decisions and commitments that do not fit (other formula, steps past the horizon, bad choices)."""
    p = paper_problem(PHI2)
    other = paper_problem(PHI1)
    first = mtlmilp.solve(other, method="bnb")
    node = next(iter(first.warm_start.decisions), None)
    junk = WarmStart(commitments=(Commitment(Region("goal"), 999, 0, "lo"), Commitment(Region("nope"), 0, 0, "hi")),
                     decisions={**first.warm_start.decisions, **({(node[0], 999): 1} if node else {}),
                                **{key: 10**6 for key in mtlmilp.solve(p, method="bnb").warm_start.decisions}})
    r = mtlmilp.solve(p, method="bnb", warm_start=junk)
    assert r.status is Status.OPTIMAL and r.cost == pytest.approx(mtlmilp.solve(p, "full").cost, rel=REL)


def test_a_failing_node_lp_is_an_error_result_not_an_exception(monkeypatch):
    """A node LP the solver cannot finish ends the search with a typed status and a message."""
    from mtlmilp.solvers.backends.base import BackendResult
    from mtlmilp.solvers.backends.highs import HighsBackend

    calls = {"n": 0}
    real_solve = HighsBackend.solve

    def flaky(self):
        calls["n"] += 1
        if calls["n"] > 3:
            return BackendResult(status=Status.ERROR, raw_status="kSolveError", x=None, objective=None,
                                 bound=None, gap=None, iterations=0, nodes=0, solve_s=0.0)
        return real_solve(self)

    monkeypatch.setattr(HighsBackend, "solve", flaky)
    r = mtlmilp.solve(paper_problem("G !unsafe & F[5.5,7.5] G[0,1.5] goal"), method="bnb")
    assert r.status in (Status.ERROR, Status.FEASIBLE)
    assert "kSolveError" in r.message
    if r.status is Status.FEASIBLE:
        assert r.robustness >= 0.5 - 1e-6
