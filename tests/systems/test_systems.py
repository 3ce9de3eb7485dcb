"""System models: ZOH discretisation, validation, bounds, the MLD thruster example."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import linprog

from mtlmilp.errors import SystemModelError
from mtlmilp.systems import (
    DiscreteSystem,
    LinearSystem,
    MLDSystem,
    double_integrator,
    thruster_double_integrator,
)


# -- zero-order hold -------------------------------------------------------


@pytest.mark.parametrize("dim", [1, 2, 3])
@pytest.mark.parametrize("dt", [0.1, 0.5, 2.0])
def test_double_integrator_matches_analytic_zoh(dim, dt):
    sys = double_integrator(dim, dt)
    I = np.eye(dim)
    A = np.block([[I, dt * I], [0 * I, I]])
    B = np.vstack([dt**2 / 2 * I, dt * I])
    np.testing.assert_allclose(sys.A, A, atol=1e-14)
    np.testing.assert_allclose(sys.B, B, atol=1e-14)
    np.testing.assert_array_equal(sys.C, np.hstack([I, 0 * I]))
    assert sys.output_names == ("x", "y", "z")[:dim]
    assert (sys.n_states, sys.n_inputs, sys.n_outputs) == (2 * dim, dim, dim)


def test_zoh_matches_ode_integration_with_held_input():
    rng = np.random.default_rng(3)
    Ac = rng.normal(size=(3, 3)) - 0.5 * np.eye(3)
    Bc = rng.normal(size=(3, 2))
    dt = 0.3
    sys = LinearSystem.from_continuous(Ac, Bc, dt=dt)
    x0 = rng.normal(size=3)
    u = rng.normal(size=(6, 2))
    x_zoh = sys.simulate(x0, u)
    x = x0.copy()
    for k in range(6):
        sol = solve_ivp(lambda t, s: Ac @ s + Bc @ u[k], (0.0, dt), x, rtol=1e-11, atol=1e-12)
        x = sol.y[:, -1]
        np.testing.assert_allclose(x_zoh[k + 1], x, atol=1e-8)


def test_zoh_matches_fine_euler_for_double_integrator():
    dt, steps = 0.5, 20000
    sys = double_integrator(1, dt)
    x0 = np.array([1.0, -0.5])
    u = np.array([[0.7]])
    h = dt / steps
    x = x0.copy()
    for _ in range(steps):  # semi-implicit Euler of p'' = u
        x = x + h * np.array([x[1] + 0.5 * h * u[0, 0], u[0, 0]])
    np.testing.assert_allclose(sys.simulate(x0, u)[1], x, atol=1e-9)


def test_simulate_shapes_and_errors():
    sys = double_integrator(2, 0.5)
    x = sys.simulate(np.zeros(4), np.ones((5, 2)))
    assert x.shape == (6, 4)
    np.testing.assert_allclose(x[-1], [0.5 * 2.5**2, 0.5 * 2.5**2, 2.5, 2.5])
    with pytest.raises(SystemModelError, match="`x0` has 3 entries, the system has 4 states"):
        sys.simulate(np.zeros(3), np.ones((5, 2)))
    with pytest.raises(SystemModelError, match="`u` has shape"):
        sys.simulate(np.zeros(4), np.ones((5, 3)))


# -- validation ------------------------------------------------------------


def test_validation_messages_name_the_argument():
    with pytest.raises(SystemModelError, match="`B` has 3 rows, `A` has 4"):
        LinearSystem(np.eye(4), np.ones((3, 1)))
    with pytest.raises(SystemModelError, match="`C` has 3 columns, `A` has 2"):
        LinearSystem(np.eye(2), np.ones((2, 1)), C=np.ones((1, 3)))
    with pytest.raises(SystemModelError, match="`A` must be square"):
        LinearSystem(np.ones((2, 3)), np.ones((2, 1)))
    with pytest.raises(SystemModelError, match=r"`state_lower\[1\]` = 2.0 is above `state_upper\[1\]` = 1.0"):
        LinearSystem(np.eye(2), np.ones((2, 1)), state_lower=[0, 2], state_upper=[1, 1])
    with pytest.raises(SystemModelError, match="`input_upper` has shape"):
        LinearSystem(np.eye(2), np.ones((2, 1)), input_upper=[1, 2])
    with pytest.raises(SystemModelError, match="`output_names` has 1 entries"):
        LinearSystem(np.eye(2), np.ones((2, 1)), output_names=("a",))
    with pytest.raises(SystemModelError, match="`dt`"):
        LinearSystem(np.eye(2), np.ones((2, 1)), dt=0.0)
    with pytest.raises(SystemModelError, match="`E5` has 1 entries"):
        MLDSystem(A=np.eye(1), B1=np.ones((1, 1)), E1=np.ones((2, 1)), E5=[0.0])


def test_default_output_names():
    assert LinearSystem(np.eye(2), np.ones((2, 1))).output_names == ("x", "y")
    assert LinearSystem(np.eye(5), np.ones((5, 1))).output_names == tuple(f"y{i}" for i in range(5))


def test_arrays_are_read_only_and_bounds_broadcast():
    sys = LinearSystem(np.eye(2), np.ones((2, 1)), state_lower=-1, state_upper=1)
    np.testing.assert_array_equal(sys.state_lower, [-1, -1])
    np.testing.assert_array_equal(sys.input_lower, [-np.inf])
    with pytest.raises(ValueError):
        sys.A[0, 0] = 5.0


def test_output_bounds_interval_arithmetic():
    C = np.array([[1.0, -2.0, 0.0], [0.5, 0.0, 0.0]])
    sys = LinearSystem(np.eye(3), np.ones((3, 1)), C=C,
                       state_lower=[-1, 0, -np.inf], state_upper=[2, 3, np.inf])
    lo, hi = sys.output_bounds()
    # y0 = x0 - 2 x1: [-1 - 6, 2 - 0]; the unbounded x2 has a zero coefficient
    np.testing.assert_allclose(lo, [-7.0, -0.5])
    np.testing.assert_allclose(hi, [2.0, 1.0])
    # brute force over the box vertices
    verts = np.array(list(itertools.product([-1, 2], [0, 3], [0.0])))
    ys = verts @ C.T
    np.testing.assert_allclose(lo, ys.min(axis=0))
    np.testing.assert_allclose(hi, ys.max(axis=0))
    free = LinearSystem(np.eye(1), np.ones((1, 1)))
    assert free.output_bounds() == (np.array([-np.inf]), np.array([np.inf]))


def test_double_integrator_bounds():
    sys = double_integrator(2, 0.5, position_bounds=(0, [10, 5]), velocity_bounds=1.5, input_bounds=(-1, 2))
    np.testing.assert_array_equal(sys.state_lower, [0, 0, -1.5, -1.5])
    np.testing.assert_array_equal(sys.state_upper, [10, 5, 1.5, 1.5])
    np.testing.assert_array_equal(sys.input_upper, [2, 2])
    lo, hi = sys.output_bounds()
    np.testing.assert_array_equal(lo, [0, 0])
    np.testing.assert_array_equal(hi, [10, 5])


def test_both_models_follow_the_protocol():
    assert isinstance(double_integrator(1, 0.5), DiscreteSystem)
    assert isinstance(thruster_double_integrator(1), DiscreteSystem)


# -- the MLD thruster example ----------------------------------------------


def _z_range(mld: MLDSystem, x: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Min and max of each z_i allowed by the MLD inequalities for fixed (x, u), by LP."""
    rhs = mld.E1 @ u + mld.E4 @ x + mld.E5
    bounds = list(zip(mld.aux_lower, mld.aux_upper))
    lo, hi = [], []
    for i in range(mld.n_aux):
        c = np.zeros(mld.n_aux)
        c[i] = 1.0
        lo.append(linprog(c, A_ub=mld.E3, b_ub=rhs, bounds=bounds).fun)
        hi.append(-linprog(-c, A_ub=mld.E3, b_ub=rhs, bounds=bounds).fun)
    return np.array(lo), np.array(hi)


@pytest.mark.parametrize("switch", [0, 1])
@pytest.mark.parametrize("throttle", [-1.0, -0.3, 0.0, 0.6, 1.0])
def test_thruster_inequalities_force_z_to_switch_times_throttle(switch, throttle):
    mld = thruster_double_integrator(1, 0.5, max_accel=2.0)
    u = np.array([throttle, float(switch)])
    lo, hi = _z_range(mld, np.zeros(2), u)
    np.testing.assert_allclose(lo, [switch * throttle], atol=1e-9)
    np.testing.assert_allclose(hi, [switch * throttle], atol=1e-9)


def test_thruster_trajectory_matches_hybrid_behaviour():
    dt, a_max = 0.5, 2.0
    mld = thruster_double_integrator(2, dt, max_accel=a_max)
    assert mld.n_inputs == 4 and mld.n_aux == 2 and mld.n_delta == 0
    np.testing.assert_array_equal(mld.binary_inputs, [False, False, True, True])
    rng = np.random.default_rng(0)
    N = 8
    w = rng.uniform(-1, 1, size=(N, 2))
    s = rng.integers(0, 2, size=(N, 2)).astype(float)
    # the intended behaviour: a double integrator with acceleration a_max * w when on
    lin = double_integrator(2, dt)
    x = lin.simulate(np.zeros(4), a_max * s * w)
    res = mld.check_trajectory(x, np.hstack([w, s]), np.zeros((N, 0)), s * w)
    assert res.ok(1e-12), res
    # thrust while switched off violates the inequalities
    z_bad = w.copy()
    res_bad = mld.check_trajectory(lin.simulate(np.zeros(4), a_max * w), np.hstack([w, s]),
                                   np.zeros((N, 0)), z_bad)
    assert res_bad.dynamics < 1e-12
    assert np.any((s == 0) & (np.abs(w) > 0.1))  # the seed does switch a thruster off
    assert res_bad.inequality > 0.1
    # a non-binary switch is flagged
    s_frac = s.copy()
    s_frac[0, 0] = 0.5
    assert mld.check_trajectory(x, np.hstack([w, s_frac]), np.zeros((N, 0)), s * w).integrality == 0.5


def test_mld_output_bounds_include_feedthrough():
    mld = MLDSystem(A=np.eye(1), B1=np.ones((1, 1)), C=np.ones((1, 1)), D1=[[2.0]], D2=[[-1.0]],
                    state_lower=[0], state_upper=[1], input_lower=[-1], input_upper=[1])
    lo, hi = mld.output_bounds()
    np.testing.assert_allclose(lo, [0 - 2 - 1])
    np.testing.assert_allclose(hi, [1 + 2 + 0])
    assert mld.has_feedthrough and mld.n_delta == 1


# -- interval reachability ---------------------------------------------------


def test_reachable_output_box_by_hand():
    # x_{k+1} = x_k + v_k + u_k / 2, v_{k+1} = v_k + u_k, |u| <= 1 from rest: u = +-1 throughout
    # reaches both ends, so the interval boxes are exact: |x_k| <= k^2 / 2.
    from mtlmilp.systems.reach import reachable_output_box

    sysm = double_integrator(1, 1.0, input_bounds=(-1, 1))
    lo, hi = reachable_output_box(sysm, [0.0, 0.0], 4)
    k = np.arange(5)
    np.testing.assert_allclose(hi[:, 0], k**2 / 2)
    np.testing.assert_allclose(lo[:, 0], -(k**2) / 2)
    # an applied input is a point: u_0 = 1 fixes x_1 = 1/2 and v_1 = 1, then x_2 in [1, 2]
    lo, hi = reachable_output_box(sysm, [0.0, 0.0], 2, fixed_inputs=np.array([[1.0]]))
    assert (lo[1, 0], hi[1, 0]) == (0.5, 0.5) and (lo[2, 0], hi[2, 0]) == (1.0, 2.0)


def test_reachable_output_box_contains_simulated_trajectories():
    from mtlmilp.systems.reach import reachable_output_box

    sysm = double_integrator(2, 0.5, position_bounds=(0, 10), velocity_bounds=(-2, 2), input_bounds=(-1, 1))
    x0 = np.array([1.0, 9.0, 1.5, -1.0])
    lo, hi = reachable_output_box(sysm, x0, 12)
    rng = np.random.default_rng(0)
    for _ in range(200):
        u = rng.uniform(-1, 1, size=(12, 2))
        x = sysm.simulate(x0, u)
        if np.all((x >= sysm.state_lower - 1e-12) & (x <= sysm.state_upper + 1e-12)):
            y = x @ np.asarray(sysm.C).T
            assert np.all(y >= lo - 1e-9) and np.all(y <= hi + 1e-9)
