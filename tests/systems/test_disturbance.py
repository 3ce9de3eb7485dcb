"""Disturbance and DisturbancePolicy: validation that names the field, and the policy's simulation."""

from __future__ import annotations

import numpy as np
import pytest

from mtlmilp import Disturbance, DisturbancePolicy, Problem, double_integrator
from mtlmilp.errors import SpecError, SystemModelError
from mtlmilp.systems import LinearSystem, MLDSystem

E4 = [[0, 0], [0, 0], [1, 0], [0, 1]]


def test_a_valid_box_has_midpoint_and_radius():
    d = Disturbance(E4, [-0.1, 0.0], [0.1, 0.4])
    assert d.n_components == 2 and d.n_states == 4
    np.testing.assert_allclose(d.midpoint, [0.0, 0.2])
    np.testing.assert_allclose(d.radius, [0.1, 0.2])
    assert not d.matrix.flags.writeable


@pytest.mark.parametrize("kwargs, field", [
    (dict(matrix=E4, lower=[0.2, 0.0], upper=[0.1, 0.1]), "`disturbance.lower[0]`"),
    (dict(matrix=E4, lower=[0.0], upper=[0.1, 0.1]), "`disturbance.lower`"),
    (dict(matrix=E4, lower=[0.0, 0.0], upper=[0.1, np.inf]), "`disturbance.upper[1]`"),
    (dict(matrix=E4, lower=[np.nan, 0.0], upper=[0.1, 0.1]), "`disturbance.lower[0]`"),
    (dict(matrix=[[np.inf, 0.0]], lower=[0.0, 0.0], upper=[0.1, 0.1]), "`disturbance.matrix`"),
    (dict(matrix=[["a"]], lower=[0.0], upper=[0.1]), "`disturbance.matrix`"),
])
def test_bad_boxes_are_typed_errors_naming_the_field(kwargs, field):
    with pytest.raises(SystemModelError) as info:
        Disturbance(**kwargs)
    assert str(info.value).startswith(field), str(info.value)


def test_the_matrix_must_fit_the_system():
    with pytest.raises(SystemModelError, match="disturbance.matrix.*3 rows, the system has 4 states"):
        Problem.create(double_integrator(2), [0, 0, 0, 0], "F[0,2] x >= 1",
                       disturbance=Disturbance([[1], [0], [0]], [0], [1]))


def _system():
    return double_integrator(2, dt=0.5, position_bounds=(-5, 5), velocity_bounds=(-2, 2), input_bounds=(-1, 1))


@pytest.mark.parametrize("change, words", [
    (dict(robust=True), "robust synthesis needs a disturbance"),
    (dict(robust=True, continuous_time=True, disturbance=Disturbance(E4, -0.1, 0.1)), "continuous_time"),
    (dict(robust=True, disturbance=Disturbance(E4, -0.1, 0.1), policy="closed"), "`policy` must be one of"),
    (dict(robust=True, disturbance=Disturbance(E4, -0.1, 0.1), objective="max_robustness", rho_max=1.0),
     "max_robustness"),
])
def test_robust_refusals_are_one_line(change, words):
    with pytest.raises(SpecError) as info:
        Problem.create(_system(), [0, 0, 0, 0], "F[0,2] x >= 1", **change)
    assert words in str(info.value) and "\n" not in str(info.value)


def test_robust_refuses_an_mld_system_and_input_atoms():
    mld = MLDSystem(A=[[1.0]], B1=[[1.0]], C=[[1.0]], dt=1.0, state_lower=[-5], state_upper=[5],
                    input_lower=[-1], input_upper=[1])
    with pytest.raises(SpecError, match="linear systems only"):
        Problem.create(mld, [0.0], "F[0,2] x >= 1", disturbance=Disturbance([[1.0]], -0.1, 0.1), robust=True)
    lin = LinearSystem(A=[[1.0]], B=[[1.0]], dt=1.0, state_lower=[-5], state_upper=[5], input_lower=[-1],
                       input_upper=[1])
    with pytest.raises(SpecError, match="predicates on inputs"):
        Problem.create(lin, [0.0], "F[0,2] u0 >= 0.5", disturbance=Disturbance([[1.0]], -0.1, 0.1), robust=True)


def test_the_policy_is_causal_and_simulates_the_disturbed_model():
    rng = np.random.default_rng(3)
    N, m, q, n = 4, 1, 1, 2
    A = np.array([[1.0, 1.0], [0.0, 1.0]])
    B = np.array([[0.5], [1.0]])
    E = np.array([[0.0], [1.0]])
    K = np.zeros((N, N, m, q))
    for k in range(N):
        for j in range(k):
            K[k, j] = rng.normal(size=(m, q))
    v = rng.normal(size=(N, m))
    pol = DisturbancePolicy(v, K)
    w = rng.normal(size=(N, q))
    x, u = pol.simulate(A, B, E, np.zeros(n), w)
    # an independent loop: u_k from the disturbances seen so far only
    xs = np.zeros(n)
    for k in range(N):
        uk = v[k] + sum(K[k, j] @ w[j] for j in range(k))
        np.testing.assert_allclose(u[k], uk)
        np.testing.assert_allclose(pol.input_at(k, w[:k]), uk)
        xs = A @ xs + B @ uk + E @ w[k]
        np.testing.assert_allclose(x[k + 1], xs)
    bad = K.copy()
    bad[1, 1] = 1.0
    with pytest.raises(SystemModelError, match="causal"):
        DisturbancePolicy(v, bad)
