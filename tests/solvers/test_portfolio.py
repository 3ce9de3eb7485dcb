"""``method="auto"`` as a portfolio of bnb and full (mtlmilp.solvers.portfolio), and anytime answers.

No timed assertions: the checks are what is returned (same optimum as each method alone, a named
winner, no thread left running, a verified plan with a bound at a limit or on Ctrl-C)."""

from __future__ import annotations

import json
import math
import os
import signal
import threading

import pytest

from mtlmilp import solve
from mtlmilp.bench.scaling import make_case
from mtlmilp.scenarios import load_scenario
from mtlmilp.solvers import portfolio
from mtlmilp.solvers.backends import SolverOptions
from mtlmilp.status import Status

needs_two_cores = pytest.mark.skipif(portfolio.available_cores() < 2, reason="the portfolio needs two cores")


def _portfolio_threads():
    return [t for t in threading.enumerate() if t.name.startswith("mtlmilp-portfolio") and t.is_alive()]


def _monitor_ok(problem, res):
    rob = problem.monitor().evaluate(problem.outputs(res.x)).value
    return rob >= problem.rho_d - 1e-6


@pytest.fixture(autouse=True)
def idle_machine(monkeypatch):
    """The portfolio's rule sees an idle core whatever the load of the machine running the tests."""
    monkeypatch.setattr(portfolio, "idle_cores", lambda: 1.0)


@pytest.fixture
def no_grace(monkeypatch):
    """full starts at once beside bnb, so that both really run (whichever wins)."""
    monkeypatch.setattr(portfolio, "GRACE_S", 0.0)


@needs_two_cores
@pytest.mark.parametrize("name", ["phi1", "phi2", "stlpy_reach_avoid"])
def test_portfolio_returns_the_optimum_of_both_methods_and_names_the_winner(no_grace, name):
    p = load_scenario(name).problem
    alone = {m: solve(p, m) for m in ("bnb", "full")}
    res = solve(p)  # auto
    assert res.status is Status.OPTIMAL and res.portfolio is not None
    assert res.portfolio.winner in ("bnb", "full") and res.method == res.portfolio.winner
    for m, r in alone.items():
        assert r.status is Status.OPTIMAL
        assert res.cost == pytest.approx(r.cost, rel=1e-5, abs=1e-6), m
    assert _monitor_ok(p, res)
    entries = {e.method: e for e in res.portfolio.entries}
    assert entries[res.portfolio.winner].status == "optimal" and not entries[res.portfolio.winner].stopped
    assert _portfolio_threads() == []
    data = res.to_dict()
    assert data["portfolio"]["winner"] == res.method and set(data["portfolio"]["entrants"]) == {"bnb", "full"}
    json.dumps(data)


@needs_two_cores
def test_portfolio_proves_infeasibility(no_grace):
    res = solve(load_scenario("infeasible").problem)
    assert res.status is Status.INFEASIBLE and res.portfolio.winner == res.method
    assert _portfolio_threads() == []


@needs_two_cores
def test_a_small_problem_never_starts_full():
    """bnb solves phi1 within the grace period (tens of ms): full is never started (the default grace)."""
    res = solve(load_scenario("phi1").problem, time_limit=60)
    if res.portfolio.entries[0].seconds >= portfolio.GRACE_S:  # a very loaded machine: nothing to check
        pytest.skip("bnb took longer than the grace period here")
    full = {e.method: e for e in res.portfolio.entries}["full"]
    assert res.portfolio.winner == "bnb" and full.status is None
    assert _portfolio_threads() == []


def test_sequential_rule_where_the_portfolio_does_not_apply(monkeypatch):
    p = load_scenario("phi1").problem
    opts = SolverOptions()
    assert portfolio.portfolio_refusal(p, "highs", "robustness", opts, {}) is not None  # bnb has no such encoding
    assert "node_selection" in portfolio.portfolio_refusal(p, "highs", None, opts, {"node_selection": "best"})
    assert portfolio.portfolio_refusal(p, "highs", None, SolverOptions(threads=2), {}) is not None
    assert solve(p, parallel=False).portfolio is None  # asked for the sequential rule (a campaign worker)
    monkeypatch.setattr(portfolio, "idle_cores", lambda: 0.2)  # a busy machine: sequential unless asked
    assert "no idle core" in portfolio.portfolio_refusal(p, "highs", None, opts, {})
    assert portfolio.portfolio_refusal(p, "highs", None, opts, {}, busy_ok=True) is None
    assert solve(p).portfolio is None and solve(p, parallel=True).portfolio is not None
    monkeypatch.setattr(portfolio, "available_cores", lambda: 1)
    assert portfolio.portfolio_refusal(p, "highs", None, opts, {}) == "one core"
    res = solve(p)
    assert res.method == "bnb" and res.portfolio is None and res.to_dict()["portfolio"] is None


def _hard():
    """bnb's dive finds a plan within about 0.3 s and the proof takes over 15 s of CPU (stlpy's door puzzle;
    the 8-obstacle eventually case it replaced is proved within 1.5 s since conflict learning, which made
    the time-limit tests below skip on an idle machine)."""
    return load_scenario("stlpy_door_puzzle").problem


@pytest.mark.slow
def test_time_limited_bnb_returns_a_verified_plan_with_bound_and_gap():
    p = _hard()
    res = solve(p, "bnb", time_limit=3)
    if res.status is Status.OPTIMAL:  # a fast machine proved it: nothing left to check
        pytest.skip("proved optimal within the limit")
    assert res.status is Status.FEASIBLE and _monitor_ok(p, res)
    assert math.isfinite(res.bound) and res.bound <= res.cost + 1e-9
    assert 0 <= res.gap <= 1 and res.gap == pytest.approx((res.cost - res.bound) / abs(res.cost))
    data = res.to_dict()
    assert data["status"] == "feasible" and data["bound"] == res.bound and data["gap"] == res.gap


@pytest.mark.slow
def test_time_limited_full_returns_a_verified_plan_with_bound_and_gap():
    """The full MILP of this case finds plans within seconds and is far from optimal at 10 s (measured)."""
    p = make_case(0, 60, 4, "reach").problem
    res = solve(p, "full", time_limit=10)
    if res.status is Status.TIME_LIMIT:  # a very loaded machine: no plan yet, which the status says
        pytest.skip("no plan within the limit here")
    assert res.status is Status.FEASIBLE and _monitor_ok(p, res)
    assert math.isfinite(res.bound) and res.bound <= res.cost + 1e-6 and 0 <= res.gap <= 1
    data = res.to_dict()
    assert data["status"] == "feasible" and data["bound"] == res.bound and data["gap"] == res.gap


@pytest.mark.slow
@needs_two_cores
def test_time_limited_portfolio_keeps_the_better_plan_and_the_larger_bound(no_grace):
    p = _hard()
    res = solve(p, time_limit=3)
    if res.status is Status.OPTIMAL:
        pytest.skip("proved optimal within the limit")
    assert res.status is Status.FEASIBLE and res.portfolio.winner is None and _monitor_ok(p, res)
    assert math.isfinite(res.bound) and res.bound <= res.cost + 1e-9 and 0 <= res.gap <= 1
    assert _portfolio_threads() == []
    assert "no proof in time" in res.portfolio.describe()


@pytest.mark.slow
@needs_two_cores
def test_ctrl_c_during_a_portfolio_returns_the_best_verified_plan(no_grace):
    """SIGINT at the first incumbent: both entrants stop, the plan is kept, the status is interrupted."""
    p = _hard()
    sent = []

    def on_progress(event):
        if event.event == "incumbent" and not sent:
            sent.append(event.method)
            os.kill(os.getpid(), signal.SIGINT)  # delivered to the main thread, as a Ctrl-C

    res = solve(p, time_limit=120, progress=on_progress)
    assert sent and res.status is Status.INTERRUPTED
    assert res.x is not None and _monitor_ok(p, res) and res.cost is not None
    assert res.portfolio is not None
    assert _portfolio_threads() == []
