"""Inputs at the numeric edges: a polytope row of huge norm, copies of x0/x_ref and numpy scalars, a flat
conjunction of 300 atoms."""

from __future__ import annotations


import numpy as np
import pytest
from mtlmilp import Polytope, Problem, RegionError, parse

from user_scenarios import phi1_scaled as _phi1_scaled


def test_a_polytope_row_of_huge_norm_is_not_the_whole_space():
    P = Polytope([[1e200, 0.0], [-1e200, 0.0]], [1e200, 1e200])  # |x| <= 1, written with rows of norm 1e200
    assert P.contains([0.5, 0.0]) and not P.contains([5.0, 0.0])
    with pytest.raises(RegionError, match="double precision"):
        Polytope([[1e308, 1e308, 1e308, 1e308]], [1.0])  # norm 2e308: beyond double precision


def test_problem_inputs_x_ref_x0_copy_and_numpy_scalars():
    p = _phi1_scaled(1.0)
    x0 = p.x0.copy()
    q = Problem.create(p.system, x0, p.formula, p.regions, rho_d=np.float32(0.5), horizon=np.int64(10))
    x0[0] = 99.0
    assert q.x0[0] == 0.5 and q.rho_d == 0.5 and q.horizon_steps == 20
    with pytest.raises(Exception, match="x_ref"):
        Problem.create(p.system, p.x0, p.formula, p.regions, horizon=10.0, state_weights=[1, 1, 1, 1],
                       x_ref=[np.nan, 0, 0, 0])


def test_a_flat_conjunction_of_300_atoms_is_not_too_deep():
    text = " & ".join(f"G (x >= {-i - 1})" for i in range(300))
    f = parse(text)
    from mtlmilp.logic.parser import _depth

    assert _depth(f) <= 12
    p = _phi1_scaled(1.0)
    q = Problem.create(p.system, p.x0, f"{text} & G[8.5,10] goal", p.regions, horizon=10.0)
    y = np.tile([8.0, 4.0], (q.horizon_steps + 1, 1))  # the goal's centre: margin 1; every x >= -k holds by >= 9
    assert q.monitor().evaluate(y).value == pytest.approx(1.0)
    assert Problem.create(p.system, p.x0, text, p.regions, horizon=10.0).monitor().evaluate(y).value == \
        pytest.approx(9.0)
