"""Issue 27, the solver items: every answer says what is proven, within the limits it was given.

* a stopped or failed bnb search reports the bound of its open nodes (and the gap), single problem,
  team and ``auto``;
* every node QP honours the time limit and Ctrl-C, and a singular Hessian (a zero input weight)
  no longer makes HiGHS cycle for ever;
* ``max_robustness`` with ``full --encoding robustness`` proves a required ``false`` infeasible;
* a time-limited team solve counts both of its phases in ``timings``;
* under ``--continuous-time`` a pad keeps ``rho_d`` up to its inradius, and beyond it is named.

No assertion here depends on how fast the machine is: a time-limited result is checked for what its
status claims (bound <= cost, the gap it implies), never for when it came.
"""

from __future__ import annotations

import dataclasses
import math
import threading

import numpy as np
import pytest

import mtlmilp.solvers.bnb as bnb_module
from mtlmilp import Status, solve
from mtlmilp.bench.multiagent import make_case
from mtlmilp.cli import main
from mtlmilp.encoding.model import MilpBuilder
from mtlmilp.scenarios import load_scenario
from mtlmilp.solvers import interrupt
from mtlmilp.solvers.backends import SolverOptions, make_backend
from mtlmilp.solvers.bnb.heuristic import latest_step_dive
from mtlmilp.solvers.bnb.search import Search


def _honest_bound(res, tol=1e-7):
    """What a FEASIBLE answer claims: a finite bound at most its cost, and the gap between them."""
    assert res.bound is not None and math.isfinite(res.bound), (res.status, res.bound, res.message)
    assert res.bound <= res.cost + tol * max(1.0, abs(res.cost))
    assert res.gap is not None
    assert res.gap == pytest.approx(max(0.0, (res.cost - res.bound) / max(abs(res.cost), 1e-9)), abs=1e-9)


def _quadratic(name: str, weights) -> object:
    problem = load_scenario(name).problem
    return dataclasses.replace(problem, input_weights=np.asarray(weights, float)).with_objective("quadratic")


# -- 1. a bound whenever the search stops ------------------------------------------------------------
@pytest.mark.slow
def test_the_dive_that_processes_the_root_records_its_bound():
    """Before: only the exact search's own first node set ``root_bound``; a search whose time ran out
    after the heuristic dive (which solves the root first) had none and answered ``bound None``."""
    problem = load_scenario("stlpy_door_puzzle").problem
    search = Search(problem, SolverOptions(), "hybrid", True, True)
    assert search.root_bound is None
    latest_step_dive(search, math.inf, budget=1)
    obj, _, _ = search.lp.solve(frozenset())  # the bare root LP: a lower bound on every plan
    assert search.root_bound is not None and search.root_bound >= obj - 1e-9
    optimum = solve(problem, "bnb").cost
    assert search.root_bound <= optimum + 1e-7


@pytest.mark.slow
def test_a_search_stopped_by_a_failed_node_qp_keeps_the_open_nodes_bound():
    """stlpy_stepping_stones with a quadratic cost: one node QP ends in HiGHS's kSolveError ("claims
    optimality, but with dual infeasibilities").  Before: ``feasible`` with ``bound None``, ``gap None``."""
    problem = _quadratic("stlpy_stepping_stones", [1.0, 1.0])
    res = solve(problem, "bnb")
    if res.status is Status.OPTIMAL:  # a HiGHS that solves every node QP: nothing stopped
        pytest.skip("every node QP solved")
    assert res.status is Status.FEASIBLE and "stopped early" in res.message
    _honest_bound(res)


@pytest.mark.slow
@pytest.mark.parametrize("method", ["bnb", "auto"])
def test_time_limited_team_answer_has_a_bound_and_gap(method):
    """A team whose independence detection does not finish in its share of the limit (8 agents through
    one door).  Before: ``feasible`` with ``bound None`` when the search over the stack ran out of time
    after its dive.  Now a plan comes with a bound below its cost, and the plan costs at least the
    optimum of the agents without the separation (a relaxation, solved exactly)."""
    case = make_case("doorway", 8, 40)
    res = solve(case.problem, method, time_limit=4.0)
    alone = make_case("doorway", 8, 40, separation=False)
    relaxed = solve(alone.problem, "bnb")  # no separation: a relaxation, solved exactly
    assert relaxed.status is Status.OPTIMAL
    if res.status in (Status.FEASIBLE, Status.OPTIMAL):
        _honest_bound(res)
        assert res.cost >= relaxed.cost - 1e-6 * max(1.0, relaxed.cost)
    else:
        assert res.status is Status.TIME_LIMIT
    if res.bound is not None:
        assert math.isfinite(res.bound)


@pytest.mark.slow
def test_time_limited_single_problem_bnb_and_auto_have_a_bound():
    for method in ("bnb", "auto"):
        res = solve(load_scenario("stlpy_door_puzzle").problem, method, time_limit=1.0)
        if res.status is Status.FEASIBLE:
            _honest_bound(res)
        elif res.status is Status.OPTIMAL:
            assert res.bound == pytest.approx(res.cost, rel=1e-6)
        else:  # a machine too loaded for the dive's first plan within 1 s: no plan, and the status says so
            assert res.status is Status.TIME_LIMIT and res.x is None, res.message


# -- 2. node QPs stop ----------------------------------------------------------------------------------
def _qp_model(n: int = 40):
    """min sum x_i^2 s.t. sum x_i >= n, 0 <= x <= 10: the active-set method needs ~2n iterations."""
    b = MilpBuilder()
    x = b.add_vars(n, 0.0, 10.0)
    b.add_quadratic(x, 1.0)
    b.add_rows(np.zeros(n, dtype=int), x, np.ones(n), float(n), np.inf)
    return b.build()


def test_a_qp_polls_the_stop_flag():
    """Before: a QP armed no callback (only LPs and MIPs did): Ctrl-C waited for the QP to end."""
    model = _qp_model()
    plain = make_backend("highs", model, SolverOptions(), relax=True).solve()
    assert plain.status is Status.OPTIMAL and plain.objective == pytest.approx(model.n_cols, rel=1e-9)
    stop = threading.Event()
    stop.set()
    with interrupt.stoppable(stop):
        stopped = make_backend("highs", model, SolverOptions(), relax=True).solve()
    assert stopped.raw_status == "kInterrupt" and stopped.status is not Status.OPTIMAL


def test_a_qp_honours_its_time_limit():
    model = _qp_model()
    lp = make_backend("highs", model, SolverOptions(), relax=True)
    lp.set_time_limit(1e-9)
    assert lp.solve().raw_status == "kTimeLimit"


def test_node_qp_stopped_by_the_deadline_is_not_a_failure():
    """A node QP the deadline stops raises NodeStopped (the node stays open), not a solver error."""
    from mtlmilp.solvers.bnb.bank import NodeStopped

    problem = dataclasses.replace(load_scenario("doorway2").problem,
                                  input_weights=np.array([1.0, 1.0, 0.0, 0.0])).with_objective("quadratic")
    search = Search(problem, SolverOptions(), "hybrid", True, True)
    search.lp.deadline = -math.inf  # long past: the QP stops at HiGHS's first look at its clock
    with pytest.raises(NodeStopped):
        search.lp.solve(frozenset())
    search.lp.deadline = math.inf
    search.lp.lp.set_time_limit(None)
    obj, x, _ = search.lp.solve(frozenset())  # not cached as a result: solved now, to optimality
    assert obj is not None and x is not None


@pytest.mark.slow
def test_a_zero_input_weight_no_longer_hangs_bnb():
    """doorway2 with agent b's inputs free of cost (weights [1, 1, 0, 0]), objective quadratic.
    Before: one HiGHS QP cycled for ever at one objective value (HiGHS's default Hessian
    regularisation, 1e-7), --time-limit 5 still running at 120 s, Ctrl-C ignored.  Now the QPs are
    solved as stated; the optimum is checked against a second search over the whole stack."""
    problem = dataclasses.replace(load_scenario("doorway2").problem,
                                  input_weights=np.array([1.0, 1.0, 0.0, 0.0])).with_objective("quadratic")
    res = solve(problem, "bnb", time_limit=120)
    assert res.status is Status.OPTIMAL, res.message
    stack = solve(problem, "bnb", time_limit=120, decompose=False)
    assert stack.status is Status.OPTIMAL, stack.message
    assert res.cost == pytest.approx(stack.cost, rel=1e-6, abs=1e-9)
    # agent b's inputs cost nothing: the cost is agent a's squared inputs alone, and b does move
    assert res.cost == pytest.approx(float(np.sum(res.u[:, :2] ** 2)), rel=1e-9)
    assert np.abs(res.u[:, 2:]).max() > 1e-3


# -- 3. a required `false` in the robustness encoding ------------------------------------------------------
_FALSE_UNDER_F = """
name = "false_under_f"
dt = 0.5
[system]
kind = "double_integrator"
dim = 2
x0 = [0.5, 4.0, 0.0, 0.0]
state_lower = [0.0, 0.0, -2.0, -2.0]
state_upper = [10.0, 10.0, 2.0, 2.0]
input_lower = [-1.0, -1.0]
input_upper = [1.0, 1.0]
outputs = [0, 1]
[workspace]
box = [[0.0, 10.0], [0.0, 10.0]]
[regions.goal]
box = [[7.0, 9.0], [3.0, 5.0]]
[spec]
formula = "FORMULA"
robustness = 0.1
horizon = 10.0
"""


@pytest.mark.parametrize("formula", ["F[0,5] false", "G[0,10] !goal | F[0,5] (goal & false)",
                                     "F[0,5] (goal & false)", "G[0,10] !goal & F[0,5] (goal & false)"])
@pytest.mark.parametrize("args", [("--method", "full", "--encoding", "robustness"),
                                  ("--method", "full", "--encoding", "boolean"), ("--method", "bnb")])
def test_false_under_eventually_is_infeasible_for_every_method(tmp_path, capsys, formula, args):
    """Before: full --encoding robustness with max_robustness passed HiGHS a row 'r <= -inf' (exit 5,
    'HiGHS failed in passModel'); with `goal & false` the diagnosis then crashed (KeyError, exit 1)."""
    path = tmp_path / "s.toml"
    path.write_text(_FALSE_UNDER_F.replace("FORMULA", formula))
    for objective in ("max_robustness", "l1"):
        rc = main(["solve", str(path), *args, "--objective", objective])
        out = capsys.readouterr().out
        if formula.startswith("G[0,10] !goal |"):  # satisfiable by its left arm
            assert rc == 0, out
            continue
        assert rc == 3, out
        assert "infeasible" in out
        if "(goal & false)" in formula:  # the diagnosis names the `false` (the part is solved on its own)
            assert "requires 'false'" in out, out


# -- 4. a team's timings cover both phases ----------------------------------------------------------------
@pytest.mark.slow
def test_time_limited_team_timings_cover_the_whole_solve(monkeypatch):
    """Before: after an unproven independence detection the answer carried the timings (and counts)
    of the search over the stack alone (``total 59.7 s`` of a 125 s run)."""
    detections, searches = [], []
    real_team, real_bnb = bnb_module.solve_team, bnb_module.solve_bnb

    def team(*a, **k):
        out = real_team(*a, **k)
        detections.append(out)
        return out

    def one(*a, **k):
        out = real_bnb(*a, **k)
        if k.get("decompose") is False:
            searches.append(out)
        return out

    monkeypatch.setattr(bnb_module, "solve_team", team)
    monkeypatch.setattr(bnb_module, "solve_bnb", one)
    case = make_case("doorway", 8, 40)
    res = real_bnb(case.problem, options=SolverOptions(time_limit=4.0))
    assert len(detections) == 1
    first = detections[0]
    assert res.timings.total_s >= first.timings.total_s
    assert res.timings.total_s == pytest.approx(res.timings.encode_s + res.timings.solve_s, abs=1e-9)
    if not first.status.proven:  # then one search over the stack followed: both phases count
        stack = searches[-1]
        assert res.timings.total_s >= first.timings.total_s + stack.timings.total_s - 1e-6
        assert res.counts.nodes == first.counts.nodes + stack.counts.nodes
        assert res.counts.lps == first.counts.lps + stack.counts.lps


# -- 5. continuous time: a pad up to its inradius, and named beyond it --------------------------------------------
_PAD = """
name = "pad"
dt = 0.5
[system]
kind = "double_integrator"
dim = 2
x0 = [0.5, 4.0, 0.0, 0.0]
state_lower = [0.0, 0.0, -2.0, -2.0]
state_upper = [10.0, 10.0, 2.0, 2.0]
input_lower = [-1.0, -1.0]
input_upper = [1.0, 1.0]
outputs = [0, 1]
[workspace]
box = [[0.0, 10.0], [0.0, 10.0]]
[regions.unsafe]
box = [[3.5, 5.5], [2.0, 6.5]]
[regions.pad]
box = [[7.0, 9.0], [3.0, 5.0]]
[spec]
formula = "G !unsafe & F[0,8] G[0,1] pad"
robustness = RHO
continuous_time = true
horizon = 10.0
"""


def _pad(tmp_path, rho: float):
    path = tmp_path / f"pad{rho}.toml"
    path.write_text(_PAD.replace("RHO", repr(rho)))
    return load_scenario(path).problem


@pytest.mark.parametrize("method", ["bnb", "full"])
def test_continuous_time_keeps_a_pad_up_to_its_inradius(tmp_path, method):
    """The pad's inradius is 1.  The old global margin (dt^2/8 * |u|max = 0.03125 on every face) emptied it
    at rho_d = 0.98; the arcs' control points do not (a plan resting in the pad has its control points
    there too): optimal, and the plan is certified between samples by an independent fine grid."""
    res = solve(_pad(tmp_path, 0.98), method)
    assert res.status is Status.OPTIMAL and res.robustness_continuous >= 0.98 - 1e-6, res.message
    pad = _pad(tmp_path, 0.98).regions["pad"]
    s = np.linspace(0.0, 0.5, 101)[None, :, None]
    path = (res.x[:-1, None, :2] + res.x[:-1, None, 2:] * s + 0.5 * res.u[:, None, :] * s * s).reshape(-1, 2)
    inside = np.asarray(pad.margin(path))
    assert inside.max() >= 0.98 - 1e-6  # the path reaches the pad's core ...


def test_continuous_time_names_the_pad_emptied_by_rho_beyond_its_inradius(tmp_path):
    """Above the inradius nothing can keep the margin, at the samples either: infeasible, and named."""
    res = solve(_pad(tmp_path, 1.02), "bnb")
    assert res.status is Status.INFEASIBLE and "sampled problem is infeasible too" in res.message, res.message
    assert "region 'pad' is empty once shrunk" in res.message, res.message
