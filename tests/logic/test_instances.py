"""Step windows, reachable (atom, step) pairs, and typed errors for nodes these passes do not know."""

from __future__ import annotations

import gc
from dataclasses import dataclass

import numpy as np
import pytest

import mtlmilp
from mtlmilp import EncodingError, Polytope, parse
from mtlmilp.logic.instances import reachable_atom_steps, window
from mtlmilp.logic import Formula, Implies, Not, Region
from mtlmilp.problem import Problem
from mtlmilp.solvers.bnb.bounds import implied_output_box
from mtlmilp.systems import double_integrator


def test_window_by_hand():
    assert list(window(2, 1, 3, 10)) == [3, 4, 5]
    assert list(window(8, 1, 3, 10)) == [9, 10]  # cut at N
    assert list(window(2, 0, None, 5)) == [2, 3, 4, 5]  # unbounded: to N
    assert list(window(5, 2, 4, 6)) == []  # starts past N


def test_reachable_atom_steps_by_hand():
    f = mtlmilp.nnf(parse("G[0,1] !unsafe & (goal U[2,3] x <= 3) & F[1,2] G[0,1] goal"))
    steps = reachable_atom_steps(f, 1.0, 6)
    assert steps[Not(Region("unsafe"))] == {0, 1}
    lin = next(a for a in steps if "x" in str(a))
    assert steps[lin] == {2, 3}  # the right operand of U on [0+2, 0+3]
    # the left operand of U on [0, 3]; F[1,2] at 0 -> G[0,1] at 1..2 -> goal at 1..3
    assert steps[Region("goal")] == {0, 1, 2, 3}


def test_reachable_atom_steps_skip_an_until_whose_window_is_past_the_horizon():
    # U[3,4] read at steps 0..2 by G[0,2] with N = 4: only k <= 1 has a window, so goal is read on [0, 4]
    # (left, up to the window's last step) and safe on [3, 4] -- never at a step that no window reaches.
    f = mtlmilp.nnf(parse("G[0,2] (goal U[3,4] safe)"))
    steps = reachable_atom_steps(f, 1.0, 4)
    assert steps[Region("safe")] == {3, 4}
    assert steps[Region("goal")] == {0, 1, 2, 3, 4}
    f = mtlmilp.nnf(parse("F[3,3] (goal U[2,4] safe)"))
    assert reachable_atom_steps(f, 1.0, 4) == {}  # at step 3 the window [5, 7] is empty: U reads nothing


@pytest.mark.parametrize("kind", ["new class", "not NNF"])
def test_the_step_reachability_and_bnbs_implied_box_raise_a_typed_error(kind):
    # (the encoders' own refusal is in test_api_conventions.py)
    @dataclass(frozen=True)
    class Unknown(Formula):  # a node class no pass has a case for; local, so Formula's subclasses stay the real ones
        name: str = "mystery"

    node = Unknown() if kind == "new class" else Implies(Region("a"), Region("b"))
    problem = Problem.create(double_integrator(2, 1.0, input_bounds=(-1, 1)), [0, 0, 0, 0], "F[0,2] a",
                             {"a": Polytope.box([1, 1], [2, 2])})
    try:
        with pytest.raises(EncodingError, match=type(node).__name__):
            reachable_atom_steps(node, 1.0, 2)
        with pytest.raises(EncodingError, match=type(node).__name__):
            implied_output_box(node, problem, 2, np.full((3, 2), -10.0), np.full((3, 2), 10.0))
    finally:
        del node, Unknown
        gc.collect()


def test_a_negation_outside_nnf_is_a_typed_error():
    with pytest.raises(EncodingError, match="negation normal form"):
        reachable_atom_steps(Not(parse("F a")), 1.0, 3)
