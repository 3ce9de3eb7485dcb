"""A fast seeded subset of ``benchmarks/stress_exactness.py``: every method against the others and
against an independent brute force (own DNF over half-space literals, one scipy LP per term)."""

from __future__ import annotations

import importlib.util
import sys

import numpy as np
import pytest

import mtlmilp
from mtlmilp import Status
from repo_paths import BENCHMARKS

_PATH = BENCHMARKS / "stress_exactness.py"
_spec = importlib.util.spec_from_file_location("stress_exactness", _PATH)
stress = importlib.util.module_from_spec(_spec)
sys.modules.setdefault("stress_exactness", stress)  # dataclasses look their module up there
_spec.loader.exec_module(stress)


def _instance(dim, dt, N, x0, boxes, tree, rho):
    boxes = {k: (np.array(lo, float), np.array(hi, float)) for k, (lo, hi) in boxes.items()}
    return stress.Instance(0, dim, dt, N, np.array(x0, float), boxes, tree, rho)


def _assert_ok(inst, brute=True):
    cat, problems, info = stress.check_instance(inst, time_limit=10.0, brute=brute)
    assert cat in ("ok", "invalid"), (inst.describe(), problems)
    return info


@pytest.mark.parametrize("seed", range(0, 30))
def test_tiny_random_instances_against_brute_force(seed):
    _assert_ok(stress.random_instance(seed, tiny=True))


@pytest.mark.parametrize("seed", range(1000, 1016))
def test_small_random_instances_agree(seed):
    _assert_ok(stress.random_instance(seed, hard=seed % 2 == 0), brute=True)


R0 = {"r0": ([2], [3])}
EDGE_CASES = [
    # unbounded until with a lower bound; the left operand is needed on [0, 2)
    (1, 1.0, 4, [1, 0], {"r0": ([3], [4])}, ("U", 2, None, ("lin", (1.0,), 5.0, False), ("reg", "r0")), 0.0),
    # unbounded release with a lower bound
    (1, 1.0, 4, [1, 0], {"r0": ([3], [4])}, ("R", 1, None, ("reg", "r0"), ("lin", (-1.0,), -2.0, False)), 0.1),
    # a goal thinner than 2 rho_d: shrunk to nothing
    (1, 1.0, 5, [1, 0], {"r0": ([3], [3.4])}, ("F", 0, 5, ("reg", "r0")), 0.3),
    # an obstacle past the position bound: its upper face can never separate
    (1, 1.0, 5, [1, 0], {"r0": ([9.5], [11])}, ("G", 0, 5, ("not", ("reg", "r0"))), 0.3),
    # windows cut at the horizon below an unbounded operator
    (1, 1.0, 5, [1, 0], {"r0": ([-1], [0.5])}, ("F", 0, None, ("G", 1, 3, ("not", ("reg", "r0")))), 0.3),
    (1, 1.0, 5, [1, 0], R0, ("G", 0, None, ("F", 0, 2, ("reg", "r0"))), 0.0),
    # constants inside U / R, and negated U
    (1, 1.0, 5, [1, 0], R0, ("not", ("U", 0, 3, ("not", ("reg", "r0")), ("const", True))), 0.0),
    (1, 1.0, 5, [1, 0], R0, ("R", 0, 3, ("const", False), ("not", ("reg", "r0"))), 0.1),
    (1, 1.0, 5, [1, 0], R0, ("U", 1, 3, ("const", False), ("reg", "r0")), 0.1),
    # a region both safe and unsafe
    (1, 0.5, 6, [5, 0], R0, ("R", 0, None, ("reg", "r0"), ("not", ("reg", "r0"))), 0.1),
    # 2-D: reach while avoiding, linear atom with two outputs
    (2, 1.0, 5, [1, 1, 0, 0], {"g": ([4, 4], [6, 6]), "o": ([2, 0], [3, 3.5])},
     ("and", ("F", 0, 5, ("reg", "g")), ("G", 0, 5, ("and", ("not", ("reg", "o")), ("lin", (1.0, -1.0), 1.0, False)))), 0.1),
]


@pytest.mark.parametrize("case", EDGE_CASES, ids=lambda c: stress.to_text(c[5], c[1]))
def test_edge_cases_against_brute_force(case):
    _assert_ok(_instance(*case))


def test_boolean_big_m_leak_is_polished_away():
    """HiGHS accepts a guard binary at 1 - 1.2e-7, so the big-M row ``-x + M g <= -7.1 + M``
    (M = 7.1) gave way by ~8.7e-7 and full/boolean reported a cost 1e-6 below the true optimum.
    ``full`` now re-solves the LP with the integers fixed, which lands on the exact optimum; bnb
    (no big-M) and the brute force agree."""
    inst = _instance(1, 0.5, 4, [6.65, 0.0], {"r0": ([1.08], [2.61])},
                     ("F", 0, 3, ("F", 0, None, ("lin", (-1.0,), -7.0, True))), 0.1)
    problem = inst.problem()
    exact, _ = stress.brute_force(inst)
    assert exact == pytest.approx(0.36 / 0.7, rel=1e-9)  # one push u_0 at step 0, coast to 7.1 at step 4
    for method, enc in (("bnb", "boolean"), ("full", "robustness"), ("full", "boolean")):
        r = mtlmilp.solve(problem, method=method, encoding=enc, mip_gap=1e-9)
        assert r.status is Status.OPTIMAL
        assert r.robustness >= inst.rho_d - 1e-6
        assert r.cost == pytest.approx(exact, rel=1e-9)


def test_absolute_mip_gap_near_zero_cost():
    """HiGHS's default mip_abs_gap (1e-6) let full/robustness stop at 3.5e-7 where the optimum
    (bnb, full/boolean, brute force) is 0; the backend now sets mip_abs_gap = 1e-9."""
    info = _assert_ok(stress.random_instance(60496, hard=True))
    r = mtlmilp.solve(stress.random_instance(60496, hard=True).problem(), method="full", encoding="robustness",
                      mip_gap=1e-9)
    assert r.cost == pytest.approx(0.0, abs=1e-9)
    assert info["opt"] == pytest.approx(0.0, abs=1e-9)
    assert info["brute"] == pytest.approx(0.0, abs=1e-9)
