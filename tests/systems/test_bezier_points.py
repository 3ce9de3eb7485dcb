"""The arcs' Bézier control points (systems/intersample.py, issue 24): linear in the state, and the
convex hull of the control points holds the arc, checked against scipy's ODE integrator."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from mtlmilp.systems import LinearSystem, double_integrator
from mtlmilp.systems.intersample import bezier_points, check_path_bounded


def _triple(dt=0.3):
    Ac = np.array([[0, 1, 0], [0, 0, 1], [0, 0, 0.0]])
    return LinearSystem.from_continuous(Ac, np.array([[0], [0], [1.0]]), np.array([[1.0, 0, 0]]), dt,
                                        input_lower=[-1], input_upper=[1])


def _true_arc(system, x, u, M=200):
    Ac, Bc, C = np.asarray(system.Ac), np.asarray(system.Bc), np.asarray(system.C)
    sol = solve_ivp(lambda t, s: Ac @ s + Bc @ u, (0, system.dt), x, t_eval=np.linspace(0, system.dt, M),
                    rtol=1e-11, atol=1e-12)
    return sol.y.T @ C.T


@pytest.mark.parametrize("system", [double_integrator(2, 0.5), _triple()], ids=["double", "triple"])
def test_every_direction_is_bounded_by_the_control_points(system):
    rng = np.random.default_rng(0)
    points = bezier_points(system)
    assert len(points) == {4: 1, 3: 2}[system.n_states]  # degree 2 and 3: one and two interior points
    for _ in range(20):
        x = rng.uniform(-2, 2, system.n_states)
        u = rng.uniform(-1, 1, system.n_inputs)
        arc = _true_arc(system, x, u)
        ends = [system.C @ x, system.C @ (system.A @ x + system.B @ u)]
        hull = np.array(ends + [X @ x for X in points])
        assert np.allclose(arc[0], ends[0]) and np.allclose(arc[-1], ends[1], atol=1e-8)
        for a in rng.normal(size=(10, system.n_outputs)):
            assert (arc @ a).min() >= (hull @ a).min() - 1e-8


def test_the_double_integrators_point_is_p_plus_v_dt_over_2():
    (X,) = bezier_points(double_integrator(1, 0.5))
    assert np.allclose(X, [[1.0, 0.25]])


def test_paths_without_a_state_polynomial_keep_the_margin():
    osc = LinearSystem.from_continuous(np.array([[0, 1], [-4, -0.4]]), np.array([[0], [1.0]]), np.array([[1.0, 0]]),
                                       0.5)
    both = LinearSystem.from_continuous(np.array([[0, 1], [0, 0.0]]), np.array([[0], [1.0]]), np.eye(2), 0.5)
    assert bezier_points(osc) is None  # not a polynomial
    assert bezier_points(both) is None  # the velocity output's control point moves with the input
    chord = LinearSystem(np.eye(1), np.ones((1, 1)), dt=1.0)
    assert bezier_points(chord) == ()
    check_path_bounded(double_integrator(2, 0.5))  # control points need no bounds
    with pytest.raises(Exception, match="cannot be bounded"):
        check_path_bounded(osc)  # the margin needs them
