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
