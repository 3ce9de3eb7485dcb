"""Algorithm 1 (``method="critical"``): Theorem 1 against the full MILP, phi2, the trace, every stop."""

from __future__ import annotations

import json

import numpy as np
import pytest

import mtlmilp
from mtlmilp import Polytope, Problem, Status, parse
from mtlmilp.errors import SpecError
from mtlmilp.logic import Not, Region
from mtlmilp.solvers import critical
from mtlmilp.solvers.critical import candidate_steps, in_theorem1_fragment, solve_critical
from mtlmilp.result import WarmStart
from mtlmilp.systems import double_integrator

PHI1 = "G !unsafe & G[8.5,10] goal"
PHI2 = "G !unsafe & F[5.5,7.5] G[0,1.5] goal"


def robot():
    return double_integrator(2, 0.5, position_bounds=(0, 10), velocity_bounds=(-2, 2), input_bounds=(-1, 1))


def paper_problem(formula: str, horizon: float = 10.0, **regions) -> Problem:
    regs = {"unsafe": Polytope.box([3.5, 2.0], [5.5, 6.5]), "goal": Polytope.box([7.0, 3.0], [9.0, 5.0])}
    regs.update(regions)
    return Problem.create(robot(), [0.5, 4.0, 0.0, 0.0], formula, regs, rho_d=0.5, horizon=horizon)


@pytest.fixture(scope="module")
def phi1():
    p = paper_problem(PHI1)
    return p, mtlmilp.solve(p, "full"), mtlmilp.solve(p, "critical")


def assert_same_optimum(full, crit, label=""):
    assert crit.status is full.status, (label, full.status, crit.status, crit.message)
    if full.status is Status.OPTIMAL:
        assert crit.cost == pytest.approx(full.cost, rel=1e-6, abs=1e-9), label
        assert crit.robustness >= crit.rho_d - 1e-6


# --- Theorem 1 ------------------------------------------------------------------


def test_phi1_critical_matches_full(phi1):
    _, full, crit = phi1
    assert full.status is Status.OPTIMAL
    assert_same_optimum(full, crit, "phi1")
    assert crit.method == "critical" and crit.message == ""
    # the point of the method: fewer binaries than the full MILP
    assert 0 < crit.counts.binaries < full.counts.binaries
    assert crit.counts.lps == len(crit.iterations)


def _random_instance(rng: np.random.Generator) -> Problem:
    ux, uy = rng.uniform(2.5, 5.5), rng.uniform(0.5, 6.0)
    unsafe = Polytope.box([ux, uy], [ux + rng.uniform(1.0, 2.5), uy + rng.uniform(1.5, 4.5)])
    gx, gy = rng.uniform(5.5, 8.5), rng.uniform(0.5, 8.0)
    goal = Polytope.box([gx, gy], [gx + rng.uniform(1.0, 1.5), gy + rng.uniform(1.0, 2.0)])
    wall = Polytope.box([rng.uniform(0.0, 3.0), rng.uniform(7.0, 9.0)], [10.0, 10.0])
    N = int(rng.integers(10, 17))
    T = N * 0.5
    a = 0.5 * int(rng.integers(N // 2, N - 1))
    formula = rng.choice([
        f"G !unsafe & G[{a:g},{T:g}] goal",
        f"G !unsafe & G !wall & G[{a:g},{T:g}] goal",
        f"G[0,{a - 0.5:g}] (!unsafe & x <= 8.5) & G[{a:g},{T:g}] goal",
    ])
    x0 = [rng.uniform(0.2, 2.0), rng.uniform(0.5, 9.5), 0.0, 0.0]
    regions = {"unsafe": unsafe, "goal": goal, "wall": wall}
    return Problem.create(robot(), x0, str(formula), regions, rho_d=float(rng.choice([0.0, 0.25, 0.5])), horizon=T)


@pytest.mark.parametrize("seed", range(12))
def test_theorem1_random_g_and(seed):
    p = _random_instance(np.random.default_rng(1000 + seed))
    assert in_theorem1_fragment(p.normal_form)
    full = mtlmilp.solve(p, "full")
    crit = mtlmilp.solve(p, "critical")
    assert_same_optimum(full, crit, f"seed {seed}: {p.formula}")
    if full.status is Status.INFEASIBLE:
        assert crit.message.startswith("No feasible trajectory exists")


def test_theorem1_infeasible_exactly_when_full():
    # the goal lies inside the bloated unsafe set: both must say infeasible
    p = paper_problem("G !unsafe & G[8.5,10] goal", goal=Polytope.box([4.0, 3.0], [5.0, 4.0]))
    full = mtlmilp.solve(p, "full")
    crit = mtlmilp.solve(p, "critical")
    assert full.status is Status.INFEASIBLE and crit.status is Status.INFEASIBLE
    assert crit.message.startswith("No feasible trajectory exists")
    assert crit.x is None and crit.counts.lps >= 2


def test_unreachable_goal_infeasible():
    p = paper_problem("G !unsafe & G[0.5,1] goal", horizon=1.0)
    assert mtlmilp.solve(p, "full").status is Status.INFEASIBLE
    assert mtlmilp.solve(p, "critical").status is Status.INFEASIBLE


def test_constant_false_is_infeasible():
    p = paper_problem("G !unsafe & G[8.5,10] false")
    crit = mtlmilp.solve(p, "critical")
    assert crit.status is Status.INFEASIBLE
    assert "No feasible trajectory exists" in crit.message


def test_gurobi_backend_same_optimum(phi1):
    pytest.importorskip("gurobipy")
    p, full, _ = phi1
    crit = mtlmilp.solve(p, "critical", solver="gurobi")
    assert crit.solver == "gurobi"
    assert_same_optimum(full, crit, "phi1 gurobi")


# --- outside the fragment: phi2 -----------------------------------------------------


def test_phi2_feasible_not_claimed_optimal():
    p = paper_problem(PHI2)
    full = mtlmilp.solve(p, "full")
    crit = mtlmilp.solve(p, "critical")
    print(f"phi2: critical cost {crit.cost:.6g}, full optimum {full.cost:.6g}")
    assert full.status is Status.OPTIMAL
    assert crit.status is Status.FEASIBLE, crit.message
    assert crit.message == "Algorithm 1 is optimal only for G/& formulas"
    assert crit.robustness >= p.rho_d - 1e-6
    assert crit.cost >= full.cost - 1e-6, f"critical {crit.cost} below the optimum {full.cost}"


# --- the trace -----------------------------------------------------------------------


def test_iteration_records_consistent(phi1):
    p, _, crit = phi1
    its = crit.iterations
    assert [r.iteration for r in its] == list(range(len(its)))
    assert all(r.robustness < p.rho_d - 1e-9 for r in its[:-1])
    assert its[-1].robustness >= p.rho_d - 1e-9
    assert its[0].binaries == 0 and its[0].cost == pytest.approx(0.0)  # dynamics only: stand still
    assert all(r.atom in p.regions for r in its)
    assert all(r.safe == (r.atom not in p.unsafe_regions) for r in its)
    # binaries only grow, by the face count of each unsafe atom switched on (4 faces of a box)
    for prev, cur in zip(its, its[1:]):
        assert cur.binaries - prev.binaries == (0 if prev.safe else 4)
    assert its[-1].binaries == crit.counts.binaries
    # every re-solve only adds constraints: its cost never falls
    costs = [r.cost for r in its]
    assert all(b >= a - 1e-7 for a, b in zip(costs, costs[1:]))
    assert crit.timings.solve_s == pytest.approx(sum(r.solve_s for r in its), rel=1e-9)
    assert crit.timings.encode_s > 0 and crit.timings.total_s >= crit.timings.encode_s + crit.timings.solve_s


def test_json_iterations(phi1):
    _, _, crit = phi1
    data = json.loads(json.dumps(crit.to_dict()))
    assert data["method"] == "critical" and data["status"] == "optimal"
    assert len(data["iterations"]) == len(crit.iterations)
    for it in data["iterations"]:
        assert {"atom", "step", "robustness", "solve_s", "binaries"} <= set(it)


# --- stops -----------------------------------------------------------------------------


def test_iteration_budget():
    p = paper_problem(PHI1)
    crit = solve_critical(p, max_iterations=2)
    assert crit.status is Status.NOT_FOUND
    assert "iteration budget" in crit.message and "max_iterations = 2" in crit.message
    assert len(crit.iterations) == 3 and crit.counts.lps == 3


def test_time_budget():
    p = paper_problem(PHI1)
    crit = mtlmilp.solve(p, "critical", time_limit=1e-4)
    assert crit.status is Status.TIME_LIMIT
    assert "time limit" in crit.message


def test_callback_stops_the_loop():
    p = paper_problem(PHI1)
    seen = []
    crit = solve_critical(p, callback=lambda rec: seen.append(rec) or len(seen) >= 2)
    assert crit.status is Status.NOT_FOUND and "callback" in crit.message
    assert tuple(seen) == crit.iterations and len(seen) == 2


def test_already_constrained_is_an_error(monkeypatch):
    # a switch that records the pair but does not constrain it: the witness repeats
    def inert(backend, pair):
        pair.active = True

    monkeypatch.setattr(critical, "_switch_on", inert)
    crit = solve_critical(paper_problem(PHI1))
    assert crit.status is Status.ERROR
    assert "already constrained" in crit.message and "numerical tolerance" in crit.message
    assert crit.counts.lps == 2


def test_repeat_within_tolerance_is_accepted(monkeypatch, phi1):
    # demand robustness above rho_d: the binding pair repeats at rho_d, within the verifier's tolerance
    _, full, _ = phi1
    monkeypatch.setattr(critical, "LOOP_TOLERANCE", -1e-7)
    crit = solve_critical(paper_problem(PHI1))
    assert crit.status is Status.OPTIMAL
    assert crit.cost == pytest.approx(full.cost, rel=1e-6)


@pytest.mark.slow
def test_warm_start_from_active_set(phi1):
    p, full, _ = phi1
    first = solve_critical(p)
    active = first.warm_start.active
    assert len(active) == first.counts.lps - 1
    assert all(step in range(p.horizon_steps + 1) for _, step in active)
    assert first.warm_start.iterate is not None
    again = solve_critical(p, warm_start=first.warm_start)
    assert again.status is Status.OPTIMAL and again.counts.lps == 1
    assert again.cost == pytest.approx(full.cost, rel=1e-6)
    assert again.iterations[0].binaries == first.counts.binaries
    assert again.warm_start.active == active


def test_warm_start_active_must_be_a_candidate():
    p = paper_problem(PHI1)
    with pytest.raises(SpecError, match="warm_start.active"):
        solve_critical(p, warm_start=WarmStart(active=frozenset({(Region("goal"), 3)})))  # never asked at step 3


def test_encoding_is_checked():
    with pytest.raises(SpecError, match="encoding"):
        mtlmilp.solve(paper_problem(PHI1), "critical", encoding="robustness")


# --- helpers ---------------------------------------------------------------------------


def test_candidate_steps_by_hand():
    f = mtlmilp.nnf(parse("G[0,1] !unsafe & F[1,2] G[0,1] goal & (x <= 3 U[1,2] goal)"))
    steps = candidate_steps(f, 1.0, 4)
    assert steps[Not(Region("unsafe"))] == {0, 1}
    # F[1,2] at 0 -> G at 1..2 -> goal at 1..3; U right operand at 1..2
    assert steps[Region("goal")] == {1, 2, 3}
    lin = next(a for a in steps if "x" in str(a))
    assert steps[lin] == {0, 1, 2}  # left operand of U on [0, 2]
    assert candidate_steps(mtlmilp.nnf(parse("F[3,9] goal")), 1.0, 4)[Region("goal")] == {3, 4}


def test_fragment():
    assert in_theorem1_fragment(mtlmilp.nnf(parse(PHI1)))
    assert in_theorem1_fragment(mtlmilp.nnf(parse("!(F !goal)")))  # NNF: G goal
    assert not in_theorem1_fragment(mtlmilp.nnf(parse(PHI2)))
    assert not in_theorem1_fragment(mtlmilp.nnf(parse("G (goal | unsafe)")))


def test_table1_rows_smoke():
    from mtlmilp.bench.table1 import DEFAULT_METHODS, markdown_table, table1_rows

    crit = [m for m in DEFAULT_METHODS if m.method == "critical"]
    rows = table1_rows(repeats=2, methods=crit, specs=["phi2"])
    assert len(rows) == 1 and rows[0]["spec"] == "phi2" and rows[0]["status"] == "feasible"
    assert rows[0]["encode_mean"] > 0 and rows[0]["open_loop_std"] >= 0
    text = markdown_table(rows)
    assert text.splitlines()[0].startswith("| MTL spec | method | encode time (s)") and "phi2" in text
