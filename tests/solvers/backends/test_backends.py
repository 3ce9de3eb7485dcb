"""MILP/LP backends: known optima, brute force, statuses, warm LP re-solves, limits."""

from __future__ import annotations

import itertools
import time

import numpy as np
import pytest
from scipy.optimize import linprog

from mtlmilp.encoding.dynamics import encode_dynamics
from mtlmilp.encoding.model import MilpBuilder, MilpModel
from mtlmilp.errors import BackendIndexError, MtlMilpError, SolverError, SolverLicenseError, SolverOptionsError
from mtlmilp.solvers.backends import BACKENDS, SolverOptions, make_backend
from mtlmilp.status import Status
from mtlmilp.systems import double_integrator, thruster_double_integrator

try:
    import gurobipy  # noqa: F401

    HAVE_GUROBI = True
except ImportError:  # pragma: no cover
    HAVE_GUROBI = False


def backend_or_skip(name, model, options=None, relax=False):
    if name == "gurobi" and not HAVE_GUROBI:
        pytest.skip("gurobipy is not installed")
    return make_backend(name, model, options, relax=relax)


def solve_or_skip(backend):
    try:
        return backend.solve()
    except SolverLicenseError as exc:
        pytest.skip(f"Gurobi licence: {exc}")


backends = pytest.mark.parametrize("name", BACKENDS)


def tiny_milp() -> MilpModel:
    """min -(5a + 4b + 3c) - y  s.t. 2a+3b+c <= 5, 4a+b+2c <= 11, 3a+4b+2c <= 8, y - 2c <= 1.

    a, b, c binary, y in [0, 4].  By hand: {a,b,c} violates row 1; {a,b}: 9 + y(=1) = 10;
    {a,c}: 8 + y(=3) = 11; {b,c}: 7 + 3 = 10.  Optimum -11 at a = c = 1, b = 0, y = 3.
    """
    bld = MilpBuilder()
    abc = bld.add_vars(3, 0, 1, cost=[-5, -4, -3], integer=True, name="abc")
    y = bld.add_vars(1, 0, 4, cost=-1.0, name="y")
    rows = [0, 0, 0, 1, 1, 1, 2, 2, 2, 3, 3]
    cols = [*abc, *abc, *abc, y[0], abc[2]]
    vals = [2, 3, 1, 4, 1, 2, 3, 4, 2, 1, -2]
    bld.add_rows(rows, cols, vals, -np.inf, [5, 11, 8, 1], name="caps")
    return bld.build()


@backends
def test_tiny_milp_known_optimum(name):
    m = tiny_milp()
    res = solve_or_skip(backend_or_skip(name, m))
    assert res.status is Status.OPTIMAL
    assert res.objective == pytest.approx(-11.0)
    np.testing.assert_allclose(res.x, [1, 0, 1, 3], atol=1e-7)
    assert res.bound == pytest.approx(-11.0, abs=1e-5)
    assert m.max_violation(res.x) < 1e-7


def test_tiny_milp_matches_brute_force_over_binaries():
    m = tiny_milp()
    A = m.A.toarray()
    best = np.inf
    for bits in itertools.product([0, 1], repeat=3):
        bounds = [(b, b) for b in bits] + [(0, 4)]
        lp = linprog(m.c, A_ub=A, b_ub=m.row_hi, bounds=bounds)
        if lp.status == 0:
            best = min(best, lp.fun)
    res = make_backend("highs", m).solve()
    assert res.objective == pytest.approx(best)
    # and by our own LP backend, fixing the binaries through column bounds on one live model
    lp_backend = make_backend("highs", m, relax=True)
    best_ours = np.inf
    for bits in itertools.product([0, 1], repeat=3):
        lp_backend.change_col_bounds([0, 1, 2], bits, bits)
        r = lp_backend.solve()
        if r.status is Status.OPTIMAL:
            best_ours = min(best_ours, r.objective)
        else:
            assert r.status is Status.INFEASIBLE
    assert best_ours == pytest.approx(best)


@backends
def test_relaxation_drops_integrality(name):
    m = tiny_milp()
    res = solve_or_skip(backend_or_skip(name, m, relax=True))
    lp = linprog(m.c, A_ub=m.A.toarray(), b_ub=m.row_hi, bounds=list(zip(m.col_lo, m.col_hi)))
    assert res.status is Status.OPTIMAL
    assert res.objective == pytest.approx(lp.fun)
    assert res.objective < -11.0 + 1e-9
    assert res.nodes == 0 and res.gap == 0.0


@backends
def test_infeasible_milp(name):
    bld = MilpBuilder()
    d = bld.add_vars(2, 0, 1, integer=True)
    bld.add_rows([0, 0], d, [1.0, 1.0], 1.5, 1.5)  # two binaries summing to 1.5
    res = solve_or_skip(backend_or_skip(name, bld.build()))
    assert res.status is Status.INFEASIBLE
    assert res.x is None and res.objective is None


def reach_model(N=20, goal=(5.0, 3.0)):
    sys = double_integrator(2, 0.5, position_bounds=10, velocity_bounds=2, input_bounds=1)
    bld = MilpBuilder()
    tv = encode_dynamics(bld, sys, np.zeros(4), N)
    bld.add_rows([0, 1], tv.y[-1], [1.0, 1.0], goal, goal, name="goal")
    return sys, tv, bld.build()


@backends
def test_solution_agrees_with_simulation(name):
    sys, tv, m = reach_model()
    res = solve_or_skip(backend_or_skip(name, m))
    assert res.status is Status.OPTIMAL
    x, u, y = tv.extract(res.x)
    np.testing.assert_allclose(sys.simulate(x[0], u), x, atol=1e-7)
    np.testing.assert_allclose(y[-1], [5.0, 3.0], atol=1e-7)
    assert res.objective == pytest.approx(np.abs(u).sum(), abs=1e-7)


@backends
def test_lp_warm_resolve_after_row_bound_change(name):
    _, _, m = reach_model()
    goal = m.row_blocks["goal"]
    warm = backend_or_skip(name, m, relax=True)
    first = solve_or_skip(warm)
    rng = np.random.default_rng(0)
    times = []
    for _ in range(10):
        target = rng.uniform(-8, 8, size=2)
        warm.change_row_bounds(goal, target, target)
        res = warm.solve()
        times.append(res.solve_s)
        cold = make_backend(name, m, relax=True)
        cold.change_row_bounds(goal, target, target)
        ref = cold.solve()
        assert res.status is Status.OPTIMAL
        assert res.objective == pytest.approx(ref.objective, abs=1e-7)
        np.testing.assert_allclose((m.A @ res.x)[goal], target, atol=1e-7)
    print(f"{name}: first LP {first.solve_s * 1e3:.2f} ms, warm re-solve median {np.median(times) * 1e3:.3f} ms")


def test_highs_warm_lp_skips_presolve_and_is_cheap():
    _, _, m = reach_model(N=40)
    goal = m.row_blocks["goal"]
    be = make_backend("highs", m, relax=True)
    be.solve()
    rng = np.random.default_rng(1)
    times, cold_times = [], []
    for _ in range(20):
        t = rng.uniform(-8, 8, 2)
        be.change_row_bounds(goal, t, t)
        times.append(be.solve().solve_s)
        assert be.highs.getModelPresolveStatus().name == "kNotPresolved"
    for _ in range(3):
        cold = make_backend("highs", m, relax=True)
        cold.change_row_bounds(goal, t, t)
        cold_times.append(cold.solve().solve_s)
    print(f"HiGHS N=40 LP ({m.n_rows} rows): warm median {np.median(times) * 1e3:.3f} ms, "
          f"cold {np.median(cold_times) * 1e3:.3f} ms")
    assert np.median(times) < np.median(cold_times)


def test_lp_hand_checked_after_bound_change():
    bld = MilpBuilder()
    xy = bld.add_vars(2, 0, np.inf, cost=[1.0, 2.0])
    bld.add_rows([0, 0], xy, [1.0, 1.0], 3.0, np.inf, name="cover")  # x + y >= b
    bld.add_rows([0], [xy[0]], [1.0], -np.inf, 2.0)  # x <= 2
    be = make_backend("highs", bld.build(), relax=True)
    assert be.solve().objective == pytest.approx(2 + 2 * 1)
    be.change_row_bounds([0], 1.0, np.inf)
    assert be.solve().objective == pytest.approx(1.0)
    be.change_row_bounds([1], -np.inf, 0.0)
    assert be.solve().objective == pytest.approx(2.0)


@backends
def test_live_add_cols_rows_and_integrality(name):
    m = tiny_milp()
    be = backend_or_skip(name, m)
    solve_or_skip(be)
    # forbid the optimum a = c = 1 with a new row a + c <= 1
    rows = be.add_rows([0, 0], [0, 2], [1.0, 1.0], -np.inf, 1.0)
    assert rows.tolist() == [4]
    res = be.solve()
    assert res.objective == pytest.approx(-10.0)  # {a,b} or {b,c}
    # a new binary that pays 2.5 if set, and allows it only when b = 0
    col = be.add_cols(0.0, 1.0, cost=-2.5, integer=True)
    be.add_rows([0, 0], [col[0], 1], [1.0, 1.0], -np.inf, 1.0)
    res = be.solve()
    # {a}+y=1: -6 -2.5 = -8.5;  {c}+y=3: -6 - 2.5 = -8.5; {a,b}: -10; {b,c}: -10
    assert res.objective == pytest.approx(-10.0)
    assert res.x.shape == (5,)
    be.set_integrality([0, 1, 2, col[0]], False)
    relaxed = be.solve().objective
    A = np.zeros((6, 5))
    A[:4, :4] = m.A.toarray()
    A[4, [0, 2]] = 1.0
    A[5, [4, 1]] = 1.0
    lp = linprog(np.append(m.c, -2.5), A_ub=A, b_ub=[5, 11, 8, 1, 1, 1],
                 bounds=[(0, 1)] * 3 + [(0, 4), (0, 1)])
    assert relaxed == pytest.approx(lp.fun)
    be.set_integrality([0, 1, 2, col[0]], True)
    assert be.solve().objective == pytest.approx(-10.0)


@backends
def test_mip_start_is_accepted(name):
    m = tiny_milp()
    be = backend_or_skip(name, m)
    be.set_start(np.array([1.0, 1.0, 0.0, 1.0]))
    res = solve_or_skip(be)
    assert res.status is Status.OPTIMAL and res.objective == pytest.approx(-11.0)


def market_split(n=36, rows=4, slack=False, seed=0) -> MilpModel:
    """A market-split instance (Cornuéjols-Dawande): notoriously hard for branch-and-bound."""
    rng = np.random.default_rng(seed)
    a = rng.integers(0, 100, size=(rows, n)).astype(float)
    rhs = np.floor(a.sum(axis=1) / 2)
    bld = MilpBuilder()
    x = bld.add_vars(n, 0, 1, integer=True)
    r, c = np.nonzero(a)
    cols, vals = x[c], a[r, c]
    if slack:  # always feasible (x = 0): min total deviation
        s = bld.add_vars(2 * rows, 0, np.inf, cost=1.0)
        sr = np.concatenate([np.arange(rows), np.arange(rows)])
        r = np.concatenate([r, sr])
        cols = np.concatenate([cols, s])
        vals = np.concatenate([vals, np.ones(rows), -np.ones(rows)])
    bld.add_rows(r, cols, vals, rhs, rhs)
    return bld.build()


#: What a 2-core machine at load 9 may add to a 0.3 s limit (HiGHS checks its clock between nodes).
LOADED_MACHINE_SLACK_S = 10.0


def test_time_limit_without_solution():
    m = market_split()
    be = make_backend("highs", m, SolverOptions(time_limit=0.3))
    t0 = time.perf_counter()
    res = be.solve()
    elapsed = time.perf_counter() - t0
    assert res.status in (Status.TIME_LIMIT, Status.FEASIBLE)
    assert res.raw_status in ("kTimeLimit", "kInterrupt")
    if res.status is Status.TIME_LIMIT:
        assert res.x is None
    assert elapsed < 0.3 + LOADED_MACHINE_SLACK_S  # stopped by the limit (unlimited, this instance runs far longer)


def test_time_limit_with_solution_is_feasible():
    m = market_split(slack=True)
    be = make_backend("highs", m, SolverOptions(time_limit=0.3))
    start = np.zeros(m.n_cols)  # x = 0 with the deviations that make it feasible
    start[36:40] = m.row_lo
    be.set_start(start)
    res = be.solve()
    if res.status is Status.OPTIMAL:  # pragma: no cover - would need a lucky zero-deviation split
        pytest.skip("solved to optimality within the limit")
    assert res.status is Status.FEASIBLE
    assert res.x is not None and m.max_violation(res.x) < 1e-6
    assert res.bound is not None and res.bound <= res.objective + 1e-9


def test_gurobi_time_limit():
    m = market_split(slack=True)
    be = backend_or_skip("gurobi", m, SolverOptions(time_limit=0.3))
    res = solve_or_skip(be)
    assert res.status in (Status.FEASIBLE, Status.OPTIMAL)
    if res.status is Status.FEASIBLE:
        assert res.raw_status == "TIME_LIMIT"


@backends
def test_set_time_limit_applies_to_the_next_solve(name):
    m = market_split(slack=True)
    be = backend_or_skip(name, m)  # built without a limit
    be.set_time_limit(0.3)
    assert be.options.time_limit == 0.3
    t0 = time.perf_counter()
    res = solve_or_skip(be)
    assert time.perf_counter() - t0 < 0.3 + LOADED_MACHINE_SLACK_S
    assert res.status in (Status.FEASIBLE, Status.TIME_LIMIT, Status.OPTIMAL)
    be.set_time_limit(None)
    assert be.options.time_limit is None


@backends
def test_presolve_switch_keeps_the_optimum(name):
    for on in (False, True):
        be = backend_or_skip(name, tiny_milp())
        be.set_presolve(on)
        res = be.solve()
        assert res.status is Status.OPTIMAL and res.objective == pytest.approx(-11.0)


def test_highs_presolve_off_is_what_the_solver_runs():
    _, _, m = reach_model(N=10)
    be = make_backend("highs", m)
    be.set_presolve(False)
    be.solve()
    assert be.highs.getModelPresolveStatus().name == "kNotPresolved"


@backends
def test_close_frees_the_model_and_later_use_is_a_typed_error(name):
    be = backend_or_skip(name, tiny_milp())
    assert be.solve().status is Status.OPTIMAL
    be.close()
    be.close()  # idempotent
    with pytest.raises(SolverError, match="closed"):
        be.solve()
    with backend_or_skip(name, tiny_milp()) as ctx:  # a context manager closes on exit
        assert ctx.solve().status is Status.OPTIMAL
    with pytest.raises(SolverError, match="closed"):
        ctx.change_col_bounds([0], 0.0, 1.0)


@backends
@pytest.mark.parametrize("edit", ["row_bounds", "col_bounds", "integrality", "add_rows"])
def test_indices_outside_the_model_are_typed_errors(name, edit):
    be = backend_or_skip(name, tiny_milp())
    call = {
        "row_bounds": lambda: be.change_row_bounds([be.n_rows], 0.0, 1.0),
        "col_bounds": lambda: be.change_col_bounds([-1], 0.0, 1.0),
        "integrality": lambda: be.set_integrality([be.n_cols], True),
        "add_rows": lambda: be.add_rows([0], [be.n_cols + 3], [1.0], 0.0, 1.0),
    }[edit]
    with pytest.raises(BackendIndexError, match=r"indices must lie in \[0, \d+\)") as info:
        call()
    assert isinstance(info.value, MtlMilpError) and isinstance(info.value, IndexError)


def test_unrecognised_highs_status_is_an_error_that_says_so(monkeypatch):
    from mtlmilp.solvers.backends import highs

    trimmed = {k: v for k, v in highs.HIGHS_STATUS_MAP.items() if k != "kOptimal"}
    monkeypatch.setattr(highs, "HIGHS_STATUS_MAP", trimmed)
    res = make_backend("highs", tiny_milp()).solve()
    assert res.status is Status.ERROR and res.raw_status == "kOptimal"
    assert "`kOptimal` is not recognised" in res.message
    assert make_backend("highs", tiny_milp(), relax=True).solve().message.startswith("HiGHS model status")


def test_highs_status_map_is_exhaustive():
    import highspy

    from mtlmilp.solvers.backends.highs import HIGHS_STATUS_MAP

    names = set(highspy.HighsModelStatus.__members__)
    assert names <= set(HIGHS_STATUS_MAP), names - set(HIGHS_STATUS_MAP)
    assert HIGHS_STATUS_MAP["kTimeLimit"] == (Status.FEASIBLE, Status.TIME_LIMIT)


def test_thread_count_can_change_between_solves():
    m = tiny_milp()
    for threads in (1, 2, 1):
        res = make_backend("highs", m, SolverOptions(threads=threads)).solve()
        assert res.status is Status.OPTIMAL and res.objective == pytest.approx(-11.0)


def test_same_seed_is_reproducible():
    _, _, m = reach_model()
    a = make_backend("highs", m, SolverOptions(seed=3)).solve()
    b = make_backend("highs", m, SolverOptions(seed=3)).solve()
    np.testing.assert_array_equal(a.x, b.x)


def test_unknown_backend_names_the_choices():
    with pytest.raises(SolverOptionsError, match="choose one of highs, gurobi"):
        make_backend("cplex", tiny_milp())
    with pytest.raises(ValueError):
        make_backend("cplex", tiny_milp())


def test_options_validation():
    with pytest.raises(SolverOptionsError, match="`time_limit`"):
        SolverOptions(time_limit=0)
    with pytest.raises(SolverOptionsError, match="`threads`"):
        SolverOptions(threads=0)


def test_highs_is_silent(capfd):
    make_backend("highs", tiny_milp()).solve()
    out, err = capfd.readouterr()
    assert out == "" and err == ""


def test_gurobi_licence_limit_is_reported():
    if not HAVE_GUROBI:
        pytest.skip("gurobipy is not installed")
    bld = MilpBuilder()
    x = bld.add_vars(2100, 0, 1, cost=1.0)
    bld.add_rows(np.zeros(2100, dtype=int), x, 1.0, 1.0, np.inf)
    be = make_backend("gurobi", bld.build())
    try:
        res = be.solve()
    except SolverLicenseError as exc:
        assert "2000" in str(exc) and isinstance(exc, SolverError)
    else:  # a full licence is installed
        assert res.status is Status.OPTIMAL


@backends
def test_mld_thruster_solution_is_hybrid_consistent(name):
    mld = thruster_double_integrator(1, 0.5, max_accel=1.0, velocity_bounds=2.0)
    N = 10
    bld = MilpBuilder()
    # cost: switching a thruster on costs 1, throttle costs 0.1
    tv = encode_dynamics(bld, mld, np.zeros(2), N, input_weights=[0.1, 1.0])
    bld.add_rows([0, 1], [tv.y[-1, 0], tv.x[-1, 1]], [1.0, 1.0], [2.0, 0.0], [2.0, 0.0], name="goal")
    m = bld.build()
    res = solve_or_skip(backend_or_skip(name, m))
    assert res.status is Status.OPTIMAL
    x, u, y = tv.extract(res.x)
    delta, z = tv.extract_aux(res.x)
    assert mld.check_trajectory(x, u, delta, z).ok(1e-6)
    np.testing.assert_allclose(z[:, 0], u[:, 0] * u[:, 1], atol=1e-6)
    # the plant really is the switched double integrator
    np.testing.assert_allclose(double_integrator(1, 0.5).simulate(np.zeros(2), z), x, atol=1e-6)
    assert np.all(np.isclose(u[:, 1], 0) | np.isclose(u[:, 1], 1))
    # switching costs: reaching p=2, v=0 needs at least an accelerate and a brake step
    assert u[:, 1].sum() >= 2 - 1e-9


def test_wall_clock_guard_stops_highs_when_its_own_limit_does_not(monkeypatch):
    from mtlmilp.solvers.backends.highs import HighsBackend

    original = HighsBackend._arm_guard

    def arm_then_disable_highs_limit(self):
        original(self)
        self.highs.setOptionValue("time_limit", np.inf)  # pretend HiGHS ignores its limit

    monkeypatch.setattr(HighsBackend, "_arm_guard", arm_then_disable_highs_limit)
    be = make_backend("highs", market_split(), SolverOptions(time_limit=0.2))
    res = be.solve()
    assert res.raw_status == "kInterrupt"
    assert res.status in (Status.TIME_LIMIT, Status.FEASIBLE)
    assert res.solve_s < 0.2 + 0.25 + 0.5
