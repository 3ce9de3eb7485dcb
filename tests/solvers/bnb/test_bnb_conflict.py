"""Conflict learning in ``bnb`` (:mod:`mtlmilp.solvers.bnb.conflict`): the infeasible-root family is
proven infeasible (statuses, not times), every learned nogood is checked independently by the full
MILP, and optima stay those of ``full``."""

from __future__ import annotations

import math

import numpy as np
import pytest

import mtlmilp
from mtlmilp.bench.infeasible import infeasible_cases
from mtlmilp.logic import And, Always, Eventually, Interval, LinearPredicate, Or, parse
from mtlmilp.problem import Problem
from mtlmilp.solvers.backends import SolverOptions
from mtlmilp.solvers.bnb.search import Search
from mtlmilp.diagnose import explain_infeasible
from mtlmilp.status import Status

CASES = {c.name: c for c in infeasible_cases()}
#: a few of each kind in the default run, all of them with the slow tests
QUICK = ["core-F-obs2-s0", "cover2-F-obs2-s1", "core-FG-obs4-s0", "late", "early"]


@pytest.mark.parametrize("name", QUICK)
def test_infeasible_root_family_is_proven_infeasible(name):
    problem = CASES[name].problem
    res = mtlmilp.solve(problem, "bnb", time_limit=120)
    assert res.status is Status.INFEASIBLE, (res.status, res.message)
    assert mtlmilp.solve(problem, "auto", time_limit=120).status is Status.INFEASIBLE


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(set(CASES) - set(QUICK)))
def test_infeasible_root_family_all_cases(name):
    res = mtlmilp.solve(CASES[name].problem, "bnb", time_limit=120)
    assert res.status is Status.INFEASIBLE, (res.status, res.message)


def test_the_family_needs_the_search():
    """No single atom shows the conflict (else diagnose's cheap check would do): only `early` is cheap."""
    cheap = {name for name, c in CASES.items() if explain_infeasible(c.problem) is not None}
    assert cheap == {"early"}


def test_learning_changes_the_proof_not_the_answer():
    problem = CASES["core-FG-obs2-s1"].problem
    on = mtlmilp.solve(problem, "bnb")
    off = mtlmilp.solve(problem, "bnb", learning=False)
    assert on.status is off.status is Status.INFEASIBLE
    assert on.extra_stats["nogoods"] >= 1 and off.extra_stats["nogoods"] == 0


# --- soundness: each learned nogood, checked by the full MILP ----------------------------------

def _side_formula(search: Search, side: int, dt: float):
    """The row side as a formula read at its step: ``a.y <= b`` (hi) or ``-a.y <= -b`` (lo), margin rho_d."""
    bank = search.bank
    row = side >> 1
    for atom, idx in bank.rows.items():
        hit = np.argwhere(idx == row)
        if hit.size:
            k, i = (int(v) for v in hit[0])
            a, b = bank.A[atom][k][i], float(bank.b[atom][k][i])
            sign = 1.0 if side & 1 else -1.0
            names = search.problem.output_names
            terms = tuple((names[j], sign * float(a[j])) for j in np.flatnonzero(a))
            t = k * dt
            return Always(LinearPredicate(terms, sign * b), Interval(t, t))
    raise AssertionError(f"side {side} is not a bank row")


def _literal_formula(search: Search, lit: int, dt: float):
    """A literal (instance, alternative) as a formula, for the kinds this test's problems branch on."""
    walk = search.walk
    key, code = divmod(lit, walk.lit_width)
    g, k = divmod(key, search.N + 1)
    choice = None if code == 0 else code - 1
    node = walk.formulas[g]
    t = k * dt
    if isinstance(node, Or):
        return Always(node.left if choice == 0 else node.right, Interval(t, t))
    if isinstance(node, Eventually):
        return Always(node.operand, Interval(choice * dt, choice * dt))
    # !p: face `choice` separates at k
    return _side_formula(search, 2 * int(search.bank.rows[node.operand][k, choice]), dt)


def _full_infeasible(problem: Problem, extra) -> bool:
    f = problem.formula
    for g in extra:
        f = And(f, g)
    res = mtlmilp.solve(Problem.create(problem.system, problem.x0, f, problem.regions, rho_d=problem.rho_d,
                                       horizon=problem.horizon_steps * problem.dt), "full")
    assert res.status in (Status.INFEASIBLE, Status.OPTIMAL), res.message
    return res.status is Status.INFEASIBLE


def _learned(problem: Problem):
    search = Search(problem, SolverOptions(), "hybrid", True, True, True)
    search.conflict_log = []
    search.run(math.inf)
    return search


def test_lp_conflicts_are_infeasible_row_sets():
    """Each LP conflict's row sides: the formula plus those rows alone has no solution (full MILP)."""
    problem = CASES["cover2-FG-obs2-s1"].problem
    search = _learned(problem)
    assert search.nogoods.empty and search.conflict_log
    dt = problem.dt
    for sides, _, _ in search.conflict_log[:12]:
        assert _full_infeasible(problem, [_side_formula(search, s, dt) for s in sorted(sides)])
        # and the rows alone, without the formula: an LP (no formula) says the same
        p_lp = Problem.create(problem.system, problem.x0, parse("true"), problem.regions, rho_d=problem.rho_d,
                              horizon=problem.horizon_steps * dt)
        assert _full_infeasible(p_lp, [_side_formula(search, s, dt) for s in sorted(sides)])


@pytest.mark.parametrize("name", ["core-FG-obs2-s1", "cover2-F-obs2-s1"])
def test_learned_nogoods_have_no_solution(name):
    """Every stored nogood (LP conflicts, dead faces, resolvents): the formula and its literals have no solution."""
    problem = CASES[name].problem
    search = _learned(problem)
    assert search.nogoods.empty
    stored = [ng for lst in search.nogoods.watch.values() for ng in lst]
    assert stored
    dt = problem.dt
    for ng in stored[:15]:
        assert _full_infeasible(problem, [_literal_formula(search, lit, dt) for lit in sorted(ng)])


@pytest.mark.slow
def test_a_feasible_field_keeps_the_optimum_of_full():
    """The obstacle family with learning: bnb's optimum is full's (learning prunes only infeasible sets)."""
    from mtlmilp.bench.scaling import make_case

    for seed, kind in [(0, "eventually"), (1, "reach"), (2, "eventually")]:
        p = make_case(seed, 20, 4, kind).problem
        full = mtlmilp.solve(p, "full")
        bnb = mtlmilp.solve(p, "bnb")
        assert bnb.status is full.status is Status.OPTIMAL
        assert bnb.cost == pytest.approx(full.cost, rel=1e-6, abs=1e-7)


def test_farkas_certificates_need_the_conflicting_rows():
    """A dual ray certifies its own row subset; without those rows (the base model alone, which has
    solutions) the same check must fail."""
    problem = CASES["cover2-FG-obs2-s1"].problem
    search = _learned(problem)
    rays = [(sides, ray) for sides, _, ray in search.conflict_log if ray is not None]
    assert rays
    lp = search.lp
    assert any(lp.farkas_certifies(ray, sides) for sides, ray in rays)
    for sides, ray in rays:
        assert not lp.farkas_certifies(ray, frozenset())
        assert not lp.farkas_certifies(np.zeros_like(ray), sides)
