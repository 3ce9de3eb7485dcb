"""MilpBuilder / MilpModel assembly and encode_dynamics (checked without a solver)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from mtlmilp.encoding.dynamics import encode_dynamics
from mtlmilp.encoding.model import CscMatrix, MilpBuilder, MilpModel
from mtlmilp.errors import EncodingError, SystemModelError
from mtlmilp.systems import double_integrator, thruster_double_integrator


def test_builder_assembles_blocks_and_sums_duplicates():
    b = MilpBuilder()
    x = b.add_vars(3, lb=[0, -1, -np.inf], ub=1.0, cost=[1, 2, 3], name="x")
    d = b.add_vars(2, 0, 1, integer=True, name="d")
    r1 = b.add_rows([0, 0, 1, 1], [x[0], x[0], x[1], d[1]], [1.0, 2.0, 1.0, -4.0], -np.inf, [5.0, 0.0], name="a")
    r2 = b.add_rows([0], [x[2]], [1.0], 0.0, np.inf, name="a")
    b.set_cost(d, [7.0, 8.0])
    m = b.build()
    np.testing.assert_array_equal(x, [0, 1, 2])
    np.testing.assert_array_equal(d, [3, 4])
    np.testing.assert_array_equal(r1, [0, 1])
    np.testing.assert_array_equal(r2, [2])
    assert isinstance(m, MilpModel) and isinstance(m.A, CscMatrix) and m.A.format == "csc"
    expected = np.zeros((3, 5))
    expected[0, 0] = 3.0
    expected[1, 1], expected[1, 4] = 1.0, -4.0
    expected[2, 2] = 1.0
    np.testing.assert_array_equal(m.A.toarray(), expected)
    np.testing.assert_array_equal(m.c, [1, 2, 3, 7, 8])
    np.testing.assert_array_equal(m.row_lo, [-np.inf, -np.inf, 0.0])
    np.testing.assert_array_equal(m.row_hi, [5.0, 0.0, np.inf])
    np.testing.assert_array_equal(m.col_lo, [0, -1, -np.inf, 0, 0])
    np.testing.assert_array_equal(m.integrality, [False, False, False, True, True])
    np.testing.assert_array_equal(m.row_blocks["a"], [0, 1, 2])
    np.testing.assert_array_equal(m.col_blocks["d"], [3, 4])
    assert (m.n_rows, m.n_cols, m.n_binaries) == (3, 5, 2)
    assert m.max_violation(np.array([1.0, 0.0, 0.5, 0.0, 1.0])) == 0.0
    assert m.max_violation(np.array([1.0, 1.0, 0.5, 0.0, 0.0])) == pytest.approx(1.0)  # row 1: 1 - 0 > 0
    assert m.max_violation(np.array([1.0, 0.0, 0.5, 0.0, 0.5])) == pytest.approx(0.5)  # d1 fractional


@pytest.mark.parametrize("seed", range(8))
def test_csc_assembly_matches_scipy(seed):
    """CscMatrix.from_coo is scipy's ``csc_matrix((v, (r, c))).sum_duplicates()``: same arrays, same products."""
    rng = np.random.default_rng(seed)
    n_rows, n_cols, nnz = rng.integers(1, 30), rng.integers(1, 30), rng.integers(0, 200)
    rows, cols = rng.integers(0, n_rows, nnz), rng.integers(0, n_cols, nnz)
    vals = rng.normal(size=nnz)
    vals[rng.random(nnz) < 0.1] = 0.0  # explicit zeros are kept, as scipy keeps them
    ours = CscMatrix.from_coo(rows, cols, vals, (n_rows, n_cols))
    ref = sp.csc_matrix((vals, (rows, cols)), shape=(n_rows, n_cols))
    ref.sum_duplicates()
    np.testing.assert_array_equal(ours.indptr, ref.indptr)
    np.testing.assert_array_equal(ours.indices, ref.indices)
    np.testing.assert_allclose(ours.data, ref.data, rtol=1e-15, atol=1e-15)
    np.testing.assert_allclose(ours.toarray(), ref.toarray(), rtol=1e-15, atol=1e-15)  # 3+ duplicates: sum order
    x = rng.normal(size=n_cols)
    np.testing.assert_allclose(ours @ x, ref @ x, rtol=1e-13, atol=1e-13)
    np.testing.assert_array_equal(ours.to_scipy().toarray(), ours.toarray())
    assert ours.tocsr().format == "csr"


def test_builder_rejects_bad_input():
    b = MilpBuilder()
    x = b.add_vars(2, 0, 1)
    with pytest.raises(EncodingError, match="column indices"):
        b.add_rows([0], [5], [1.0], 0, 1)
    with pytest.raises(EncodingError, match="local row numbers"):
        b.add_rows([3], [x[0]], [1.0], [0.0], [1.0])
    with pytest.raises(EncodingError, match="must match"):
        b.add_rows([0, 0], [x[0]], [1.0, 2.0], 0, 1)
    with pytest.raises(EncodingError, match=r"`lb\[0\]` = 2.0 > `ub\[0\]` = 1.0"):
        b.add_vars(1, 2.0, 1.0)
    with pytest.raises(EncodingError, match="`lo` has 2 entries, expected 3"):
        b.add_rows([0], [x[0]], [1.0], [0, 0], 1, n_rows=3)
    b.add_rows([], [], [], 0.0, 1.0, n_rows=2)  # empty rows are allowed
    assert b.build().n_rows == 2


def _base(system, x0, N, **kw):
    b = MilpBuilder()
    tv = encode_dynamics(b, system, x0, N, **kw)
    return b, tv, b.build()


def test_encode_dynamics_shapes_blocks_and_bounds():
    sys = double_integrator(2, 0.5, position_bounds=10, velocity_bounds=2, input_bounds=1)
    x0 = np.array([1.0, -2.0, 0.5, 0.0])
    N = 5
    _, tv, m = _base(sys, x0, N)
    assert tv.x.shape == (N + 1, 4) and tv.u.shape == (N, 2) and tv.y.shape == (N + 1, 2)
    assert tv.delta.shape == (N, 0) and tv.horizon_steps == N
    np.testing.assert_array_equal(m.col_lo[tv.x[0]], x0)
    np.testing.assert_array_equal(m.col_hi[tv.x[0]], x0)
    np.testing.assert_array_equal(m.col_hi[tv.x[1:]], np.tile(sys.state_upper, (N, 1)))
    np.testing.assert_array_equal(m.col_lo[tv.u], -np.ones((N, 2)))
    np.testing.assert_array_equal(m.col_hi[tv.y], 10 * np.ones((N + 1, 2)))
    assert set(m.row_blocks) == {"dynamics", "outputs", "input_cost"}
    assert m.row_blocks["dynamics"].size == N * 4
    assert m.row_blocks["outputs"].size == (N + 1) * 2
    assert m.n_binaries == 0


def _full_vector(m, tv, x, u, y, slack_u):
    v = np.zeros(m.n_cols)
    v[tv.x], v[tv.u], v[tv.y], v[tv.input_slack] = x, u, y, slack_u
    return v


def test_simulated_trajectory_satisfies_encoded_rows_and_cost_is_l1():
    sys = double_integrator(2, 0.5, input_bounds=1)
    rng = np.random.default_rng(1)
    N = 7
    u = rng.uniform(-1, 1, size=(N, 2))
    x0 = np.array([0.0, 1.0, 0.0, -0.2])
    x = sys.simulate(x0, u)
    R = np.array([1.0, 3.0])
    _, tv, m = _base(sys, x0, N, input_weights=R)
    v = _full_vector(m, tv, x, u, sys.outputs(x), np.abs(u * R))
    assert m.max_violation(v) < 1e-12
    assert m.objective(v) == pytest.approx(np.abs(u * R).sum())
    xs, us, ys = tv.extract(v)
    np.testing.assert_array_equal(xs, x)
    # a perturbed state breaks a dynamics row
    v[tv.x[3, 0]] += 0.1
    assert m.max_violation(v) == pytest.approx(0.1)


def test_state_tracking_cost_rows():
    sys = double_integrator(1, 0.5)
    N = 3
    ref = np.array([1.0, 0.0])
    _, tv, m = _base(sys, np.zeros(2), N, input_weights=0.0, state_weights=[2.0, 0.0], x_ref=ref)
    assert tv.input_slack.shape == (N, 0)
    assert tv.state_slack.shape == (N, 1)
    u = np.ones((N, 1))
    x = sys.simulate(np.zeros(2), u)
    v = np.zeros(m.n_cols)
    v[tv.x], v[tv.u], v[tv.y] = x, u, sys.outputs(x)
    v[tv.state_slack] = 2.0 * np.abs(x[1:, :1] - 1.0)
    assert m.max_violation(v) < 1e-12
    assert m.objective(v) == pytest.approx(2.0 * np.abs(x[1:, 0] - 1.0).sum())


def test_x0_errors_name_the_entry():
    sys = double_integrator(1, 0.5, position_bounds=(-1.0, 2.0))
    with pytest.raises(SystemModelError, match=r"`x0\[0\]` = 3 is outside the state bounds \[-1, 2\]"):
        encode_dynamics(MilpBuilder(), sys, [3.0, 0.0], 4)
    with pytest.raises(SystemModelError, match=r"`x0\[0\]` = -5 is outside the state bounds \[-1, 2\]"):
        encode_dynamics(MilpBuilder(), sys, [-5.0, 0.0], 4)
    with pytest.raises(SystemModelError, match="`x0` has 3 entries, the system has 2 states"):
        encode_dynamics(MilpBuilder(), sys, [0.0, 0.0, 0.0], 4)
    with pytest.raises(SystemModelError, match="`horizon_steps`"):
        encode_dynamics(MilpBuilder(), sys, [0.0, 0.0], 0)
    with pytest.raises(SystemModelError, match="`input_weights` has 2 entries"):
        encode_dynamics(MilpBuilder(), sys, [0.0, 0.0], 3, input_weights=[1.0, 1.0])


def test_encode_mld_adds_aux_columns_and_inequalities():
    mld = thruster_double_integrator(2, 0.5)
    N = 4
    _, tv, m = _base(mld, np.zeros(4), N)
    assert tv.z.shape == (N, 2) and tv.delta.shape == (N, 0)
    assert m.row_blocks["mld"].size == N * mld.n_inequalities
    assert m.n_binaries == N * 2  # the switches
    assert np.all(m.integrality[tv.u[:, 2:]]) and not np.any(m.integrality[tv.u[:, :2]])
    # a consistent hybrid trajectory satisfies every row
    rng = np.random.default_rng(2)
    w = rng.uniform(-1, 1, (N, 2))
    s = rng.integers(0, 2, (N, 2)).astype(float)
    x = double_integrator(2, 0.5).simulate(np.zeros(4), s * w)
    u = np.hstack([w, s])
    v = _full_vector(m, tv, x, u, x[:, :2], np.abs(u))
    v[tv.z] = s * w
    assert m.max_violation(v) < 1e-12


def test_assembly_of_the_dynamics_at_n40():
    # how fast assembly is belongs to the benchmarks: a timed assertion fails under load, not on a bug
    sys = double_integrator(2, 0.5, position_bounds=10, velocity_bounds=2, input_bounds=1)
    b = MilpBuilder()
    encode_dynamics(b, sys, np.zeros(4), 40)
    m = b.build()
    # 160 dynamics rows (4 states x 40 steps), 82 outputs (2 x 41), 160 for the L1 cost (|u| <= s, 2 sides)
    assert (m.n_rows, m.n_cols) == (402, 406)
