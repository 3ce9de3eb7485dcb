"""bnb's node queue (nodequeue.py) and branching rules (branching.py): their order and choices as
specified, and the optimum unchanged by any rule -- against the full MILP (L1 and max_robustness)
and against the independent brute force of benchmarks/stress_exactness.py."""

from __future__ import annotations

import importlib.util
import random
import sys

import numpy as np
import pytest

import mtlmilp
from mtlmilp import Polytope
from mtlmilp.errors import SolverOptionsError
from mtlmilp.problem import Problem
from mtlmilp.solvers.bnb import BRANCHINGS, solve_bnb
from mtlmilp.solvers.bnb.branching import RELIABLE, LeastRobust, PseudoCost, make_branching
from mtlmilp.solvers.bnb.nodequeue import NodeQueue
from mtlmilp.solvers.bnb.search import Node
from mtlmilp.status import Status
from mtlmilp.systems import double_integrator
from repo_paths import BENCHMARKS

_spec = importlib.util.spec_from_file_location("stress_exactness", BENCHMARKS / "stress_exactness.py")
stress = importlib.util.module_from_spec(_spec)
sys.modules.setdefault("stress_exactness", stress)
_spec.loader.exec_module(stress)

FORMULA = "G[0,1.5] (a | b | c | e) & F[1,4] (c | e) & G[0.5,4] !d & (a | F[1,4] (b | e)) & F[2,4] G[0,0.5] (a | c)"


def disjunctive_problem(seed: int, objective: str) -> Problem:
    """Five random boxes, the start at the centre of ``a``: feasible, and tens of nodes for bnb."""
    rng = np.random.default_rng(seed)
    system = double_integrator(2, 0.5, position_bounds=(0, 5), velocity_bounds=(-2, 2), input_bounds=(-1, 1))
    regions = {}
    for name in "abcde":
        lo = rng.uniform(0, 4, size=2)
        regions[name] = Polytope.box(lo, lo + rng.uniform(1.0, 2.0, size=2))
    x0 = [*np.mean(regions["a"].bounding_box(), axis=0), 0.0, 0.0]
    return Problem.create(system, x0, FORMULA, regions, rho_d=float(rng.choice([0.0, 0.05])), horizon=4.5,
                          objective=objective)


def _node(key):
    return Node(key, frozenset(), {}, key[0], 0)


def test_queue_order_bound_then_estimate_then_depth_then_newest():
    q = NodeQueue()
    made = []  # (bound, estimate, depth, creation order)
    rnd = random.Random(0)
    for i in range(60):
        b, e, d = rnd.choice([1.0, 2.0]), rnd.choice([-1.0, 0.5]), rnd.choice([1, 2, 3])
        n = _node(q.key(b, d, e))
        n.spec = (b, e, d, i)
        made.append(n)
        q.push(n)
    got = [q.pop(depth_mode=False).spec for _ in made]
    # independent: least bound, highest estimate, deepest, created last
    want = sorted((n.spec for n in made), key=lambda s: (s[0], -s[1], -s[2], -s[3]))
    assert got == want
    assert len(q) == 0


def test_queue_depth_mode_pops_the_best_child_first_and_best_mode_takes_the_stack_in():
    q = NodeQueue()
    kids = [_node(q.key(0.0, 1, e)) for e in (3.0, 2.0, 1.0)]  # best first
    q.push_children(kids)
    assert q.pop(depth_mode=True) is kids[0]
    assert sorted(q.bounds()) == [0.0, 0.0]
    q.push(_node(q.key(-1.0, 0)))
    assert q.pop(depth_mode=False).bound == -1.0   # the stack joined the heap: the least bound wins
    assert q.pop(depth_mode=False) is kids[1]     # then the higher estimate
    q.clear()
    assert len(q) == 0 and list(q.bounds()) == []


def test_pseudocost_measures_unreliable_candidates_then_takes_the_largest_gain():
    rule = make_branching("pseudocost", n_nodes=4, step_key=10)
    assert isinstance(rule, PseudoCost) and rule.wants_candidates
    cands = [(-2.0, 1, 0, frozenset()), (-1.0, 2, 3, frozenset()), (-3.0, 3, 1, frozenset())]
    least = min(cands)
    assert rule.select(cands, least) == least          # nothing measured: the least robust
    for _ in range(RELIABLE):
        rule.observe(1, 0.0, 0.5)
        rule.observe(2, 0.0, 2.0)
    # node 3 is still unreliable: it is the one measured next, whatever the others' scores
    assert rule.select(cands, least)[1] == 3
    for _ in range(RELIABLE):
        rule.observe(3, 1.0, 1.1)
    assert rule.select(cands, least)[1] == 2           # all reliable: the largest mean gain (2.0)
    for _ in range(3 * RELIABLE):
        rule.observe(3, 0.0, None)                     # refuted children count as the largest gain seen
    assert rule.score(3) == pytest.approx((0.1 * RELIABLE + 3 * RELIABLE * 2.0) / (4 * RELIABLE))
    assert isinstance(make_branching("auto", 4, 10), LeastRobust)


def test_bad_branching_is_a_typed_error():
    p = disjunctive_problem(0, "l1")
    for bad in ("random", None, 3):
        with pytest.raises(SolverOptionsError, match="branching"):
            solve_bnb(p, branching=bad)
    assert set(BRANCHINGS) == {"auto", "robust", "pseudocost"}


@pytest.mark.parametrize("objective", ["l1", "max_robustness"])
@pytest.mark.parametrize("seed", [0, 1, 2, 9, 10])
def test_every_rule_finds_the_full_milps_optimum(seed, objective):
    p = disjunctive_problem(seed, objective)
    ref = mtlmilp.solve(p, method="full", mip_gap=1e-9)
    for branching in ("robust", "pseudocost"):
        for selection in ("hybrid", "best"):
            r = mtlmilp.solve(p, method="bnb", branching=branching, node_selection=selection, mip_gap=1e-9)
            assert r.status == ref.status, (seed, objective, branching, selection)
            assert r.counts.nodes > 1 or ref.status is not Status.OPTIMAL or ref.cost == 0
            if ref.status is Status.OPTIMAL:
                assert r.cost == pytest.approx(ref.cost, rel=1e-6, abs=1e-6), (seed, objective, branching, selection)
                assert r.robustness >= p.rho_d - 1e-6


@pytest.mark.parametrize("seed", range(6))
def test_pseudocost_against_the_brute_force(seed, monkeypatch):
    """Tiny random instances (1-D, N <= 5) of the stress script, bnb with pseudo-costs: every method and
    the script's own DNF brute force agree."""
    monkeypatch.setitem(stress.BNB_OPTIONS, "branching", "pseudocost")
    cat, problems, info = stress.check_instance(stress.random_instance(seed, tiny=True), time_limit=10.0, brute=True)
    assert cat in ("ok", "invalid"), problems


def test_queue_without_tie_break_is_the_old_order():
    """L1 and quadratic objectives: least bound, deepest, oldest (estimates ignored)."""
    q = NodeQueue(tie_break=False)
    made = []
    rnd = random.Random(1)
    for i in range(40):
        b, e, d = rnd.choice([1.0, 2.0]), rnd.choice([-1.0, 0.5]), rnd.choice([1, 2])
        n = _node(q.key(b, d, e))
        n.spec = (b, e, d, i)
        made.append(n)
        q.push(n)
    got = [q.pop(depth_mode=False).spec for _ in made]
    assert got == sorted((n.spec for n in made), key=lambda s: (s[0], -s[2], s[3]))
