"""The dense bound with regions that change: never above the sampled robustness, also when a change falls
on the last sample of a window (issue 24: a 1-D case gave a dense bound of 48.0 against a sampled -0.2)."""

from __future__ import annotations

import numpy as np
import pytest

import mtlmilp
from mtlmilp import Polytope
from mtlmilp.continuous import dense_robustness_of
from mtlmilp.geometry import RegionSchedule
from mtlmilp.systems import double_integrator

LINE = double_integrator(1, dt=1.0, position_bounds=(-100, 100), velocity_bounds=(-5, 5), input_bounds=(-1, 1))


def _at_rest(n=6, where=0.0):
    return np.array([[where, 0.0]] * n), np.zeros((n - 1, 1))


@pytest.mark.parametrize("change_at", [1, 2, 3, 4])
def test_a_change_at_the_end_of_a_g_window_is_seen(change_at):
    """The robot rests at 0, inside A until A moves away at step ``change_at``, the last step of G[0,change_at]."""
    x, u = _at_rest()
    old, new = Polytope.box([-1], [1]).renamed("A"), Polytope.box([5], [6]).renamed("A")
    schedule = RegionSchedule({"A": new}, {"A": ((change_at, old),)})
    formula = f"G[0,{change_at}] A"
    sampled = mtlmilp.robustness(formula, x[:, :1], schedule, dt=1.0).value
    dense = dense_robustness_of(formula, schedule, LINE, x, u).value
    assert sampled == pytest.approx(-5.0)  # the sample at the change is judged against the new A
    assert dense <= sampled + 1e-12


def test_random_schedules_never_put_the_dense_bound_above_the_sampled_value():
    rng = np.random.default_rng(7)
    formulas = ["G A", "G[0,2] A", "G !B", "F[1,3] A", "A U[0,3] !B", "G[1,4] (A | !B)", "!B R[0,2] A"]
    checked = 0
    for _ in range(60):
        n = 6
        u = rng.uniform(-1, 1, size=(n - 1, 1))
        x = np.zeros((n, 2))
        x[0] = [rng.uniform(-2, 2), rng.uniform(-1, 1)]
        for k in range(n - 1):
            x[k + 1] = LINE.A @ x[k] + LINE.B @ u[k]
        boxes = {name: [Polytope.box([c - w], [c + w]).renamed(name)
                        for c, w in zip(rng.uniform(-3, 3, 3), rng.uniform(0.3, 2, 3))] for name in "AB"}
        history = {name: ((s, boxes[name][1]),) for name, s in zip("AB", rng.integers(1, n, size=2))}
        schedule = RegionSchedule({name: boxes[name][0] for name in "AB"}, history)
        for formula in formulas:
            sampled = mtlmilp.robustness(formula, x[:, :1], schedule, dt=1.0).value
            dense = dense_robustness_of(formula, schedule, LINE, x, u).value
            assert dense <= sampled + 1e-9, (formula, dense, sampled, history)
            checked += 1
    assert checked == 60 * len(formulas)
