"""Problem.create validation: horizons, names, shapes."""

import numpy as np
import pytest

import mtlmilp as m
from mtlmilp.logic.transform import minimum_horizon
from mtlmilp.systems import double_integrator

SYSTEM = double_integrator(2, 0.5, position_bounds=(0, 10), velocity_bounds=(-2, 2), input_bounds=(-1, 1))
REGIONS = {"unsafe": m.Polytope.box([3.5, 2], [5.5, 6.5]), "goal": m.Polytope.box([7, 3], [9, 5])}
X0 = [0.5, 4.0, 0.0, 0.0]


def test_unbounded_formula_needs_a_horizon():
    with pytest.raises(m.SpecError, match="unbounded operator: give the horizon"):
        m.Problem.create(SYSTEM, X0, "G !unsafe & G[8.5,10] goal", REGIONS)


def test_horizon_shorter_than_the_bounded_part_is_rejected():
    # G[8.5,10] needs samples up to 10 s even though G !unsafe is unbounded.
    with pytest.raises(m.SpecError, match=r"horizon 5 s is shorter than the formula's horizon 10 s"):
        m.Problem.create(SYSTEM, X0, "G !unsafe & G[8.5,10] goal", REGIONS, horizon=5)
    assert m.Problem.create(SYSTEM, X0, "G !unsafe & G[8.5,10] goal", REGIONS, horizon=12).horizon_steps == 24


@pytest.mark.parametrize(
    "text, seconds",
    [("G !unsafe & G[8.5,10] goal", 10.0), ("F[2,inf] G[0,1] goal", 3.0), ("goal U[1,inf] F[0,2] goal", 3.0),
     ("G goal", 0.0)],
)
def test_minimum_horizon(text, seconds):
    assert minimum_horizon(m.parse(text)) == seconds


def test_bad_inputs_name_what_is_wrong():
    with pytest.raises(m.UnknownRegionError, match="unknown region 'gaol'"):
        m.Problem.create(SYSTEM, X0, "F[0,1] gaol", REGIONS)
    with pytest.raises(m.SpecError, match="unknown output 'w'"):
        m.Problem.create(SYSTEM, X0, "F[0,1] w <= 2", REGIONS)
    with pytest.raises(m.SystemModelError, match="`x0` has 3 entries, the system has 4 states"):
        m.Problem.create(SYSTEM, X0[:3], "F[0,1] goal", REGIONS)
    with pytest.raises(m.SpecError, match="is 3-dimensional, the system has 2 outputs"):
        m.Problem.create(SYSTEM, X0, "F[0,1] box3", {"box3": m.Polytope.box([0, 0, 0], [1, 1, 1])})
    with pytest.raises(m.SpecError, match="not a multiple of dt"):
        m.Problem.create(SYSTEM, X0, "F[0,1.2] goal", REGIONS)


def test_fixed_inputs_fix_the_past():
    p = m.Problem.create(SYSTEM, X0, "G !unsafe & G[8.5,10] goal", REGIONS, rho_d=0.5, horizon=10)
    past = np.array([[1.0, 0.0], [1.0, 0.0]])
    r = m.solve(p.with_fixed_inputs(past))
    assert r.ok
    np.testing.assert_allclose(r.u[:2], past, atol=1e-9)
    assert r.robustness >= 0.5 - 1e-6


def test_mld_feedthrough_outputs_are_verified_with_their_d_terms():
    """y_k = x_k + u_k (D1 = 1): the goal must be reached by the output, not the state."""
    from mtlmilp.systems import MLDSystem

    sysm = MLDSystem(A=[[1.0]], B1=[[1.0]], C=[[1.0]], D1=[[1.0]], dt=1.0, state_lower=[-5.0], state_upper=[5.0],
                     input_lower=[-1.0], input_upper=[1.0])
    goal = {"goal": m.Polytope.box([2.0], [3.0])}
    # y_1 = x_1 + u_1 = (x0 + u0) + u1 must lie in [2, 3]: from x0 = 0, u0 = u1 = 1 gives y_1 = 2.
    p = m.Problem.create(sysm, [0.0], "F[1,1] goal", goal, horizon=2)
    r = m.solve(p, method="full")
    assert r.status is m.Status.OPTIMAL, r.message
    assert abs(r.cost - 2.0) < 1e-7
    assert r.y[1, 0] == pytest.approx(r.x[1, 0] + r.u[1, 0])
    assert r.robustness >= -1e-6


@pytest.mark.parametrize("encoding", ["boolean", "robustness"])
def test_mld_terminal_output_range_sets_the_big_m(encoding):
    """y_k = x_k + u_k with u in [1, 2], but y_N = x_N has no input term: its range reaches 1 lower.

    The big-M of ``x >= 3`` at step N must come from y_N's own bounds; taken from the range of
    y_0..y_{N-1} it was 1 too small, and the Boolean encoding called this feasible problem infeasible.
    """
    from mtlmilp.systems import MLDSystem

    sysm = MLDSystem(A=[[1.0]], B1=[[-1.0]], C=[[1.0]], D1=[[1.0]], dt=1.0, state_lower=[-5.0],
                     state_upper=[5.0], input_lower=[1.0], input_upper=[2.0])
    p = m.Problem.create(sysm, [-3.0], "F[1,1] (x >= 3 | x <= -4.5)", {}, horizon=1)
    r = m.solve(p, method="full", encoding=encoding)
    assert r.status is m.Status.OPTIMAL, r.message
    assert r.cost == pytest.approx(1.5, abs=1e-7)  # x_1 = -3 - u_0 <= -4.5
