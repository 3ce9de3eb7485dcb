"""Numbers at the edges for the methods: lengths of 1e9 and 1e-6 (the rescaling is exact), extreme
coefficients, loose bounds and big-M refusals."""

from __future__ import annotations

from importlib import resources

import numpy as np
import pytest
from mtlmilp import SpecError, Status, solve
from mtlmilp.cli import main
from mtlmilp.scenarios.loader import parse_scenario

from user_scenarios import phi1_data as _phi1, phi1_scaled as _phi1_scaled

PHI1_OPTIMUM = 7.355897435897431


METHODS = [("full", "boolean"), ("full", "robustness"), ("critical", "boolean"), ("bnb", "boolean")]


@pytest.mark.slow
@pytest.mark.parametrize("method,encoding", METHODS)
@pytest.mark.parametrize("s", [1e9, 1e-6])
def test_phi1_scaled_has_the_scaled_optimum(method, encoding, s):
    """Before: 1e9 -> robustness encoding 7.83e9 'optimal', critical 7.51e9; 1e-6 -> 'infeasible' (full,
    critical) and bnb 'optimal' with robustness 6.6e-8 < rho_d = 5e-7."""
    p = _phi1_scaled(s)
    assert p.length_scale != 1.0
    r = solve(p, method, encoding=encoding)
    assert r.status is Status.OPTIMAL, r.message
    assert r.cost == pytest.approx(PHI1_OPTIMUM * s, rel=1e-6)
    assert r.robustness >= p.rho_d - 1e-6 * p.rho_d        # checked in the user's units
    assert "lengths divided by 2^" in r.message


def test_scaling_is_exact_and_ordinary_problems_are_left_alone():
    from mtlmilp.scenarios import list_scenarios, load_scenario
    from mtlmilp.reductions.scaling import scaled_problem

    for name in list_scenarios():
        assert load_scenario(name).problem.length_scale == 1.0, name
    p = _phi1_scaled(1e9)
    s = p.length_scale
    q = scaled_problem(p, s)
    x = np.linspace(0, 1, p.horizon_steps + 1)[:, None] * p.x0[None, :] + p.x0
    # robustness of any trajectory divides by s exactly (powers of two)
    assert q.monitor().evaluate(q.outputs(x / s)).value * s == p.monitor().evaluate(p.outputs(x)).value
    assert p.robustness_tolerance == pytest.approx(1e-6 * s)


@pytest.mark.slow
def test_extreme_coefficients_are_normalised():
    """phi1's obstacle as linear atoms with coefficients of 1e9 (before: the robustness encoding said
    'infeasible'); its optimum is the one with unit coefficients."""
    d = _phi1()
    k = 1e9
    d["spec"]["formula"] = (f"G ({k:g}*x <= {3.5 * k:g} | {k:g}*x >= {5.5 * k:g} | {0.8 * k:g}*y <= {1.6 * k:g} | "
                            f"{0.8 * k:g}*y >= {5.2 * k:g}) & G[8.5,10] goal")
    p = parse_scenario(d).problem
    ref = solve(p, "bnb")
    assert ref.status is Status.OPTIMAL
    r = solve(p, "full", encoding="robustness")
    assert r.status is Status.OPTIMAL and r.cost == pytest.approx(ref.cost, rel=1e-6)
    assert r.robustness >= p.rho_d - 1e-6 and "normalised" in r.message


def test_loose_state_bounds_do_not_spoil_the_big_m():
    """State bounds of 3e8 with bounded inputs: the big-M values come from the reachable outputs."""
    d = _phi1()
    d["system"]["state_lower"] = [-3e8] * 4
    d["system"]["state_upper"] = [3e8] * 4
    r = solve(parse_scenario(d).problem, "full")
    assert r.status is Status.OPTIMAL and r.cost == pytest.approx(PHI1_OPTIMUM, rel=1e-6)


def test_outputs_far_wider_than_the_problem_are_refused_by_big_m_methods(tmp_path, capsys):
    """Every state and input bound at 1e5: HiGHS said 'optimal' 7.21 (robustness encoding) and Gurobi 7.74
    where the optimum is 7.18; now full/critical refuse in one line and bnb (no big-M) solves it."""
    d = _phi1()
    d["system"]["state_lower"] = [-1e5] * 4
    d["system"]["state_upper"] = [1e5] * 4
    d["system"]["input_lower"] = [-1e5] * 2
    d["system"]["input_upper"] = [1e5] * 2
    p = parse_scenario(d).problem
    for method in ("full", "critical"):
        with pytest.raises(SpecError, match="cannot be solved reliably.*use method bnb"):
            solve(p, method)
    assert solve(p, "bnb").cost == pytest.approx(7.183589736, rel=1e-6)
    text = resources.files("mtlmilp.scenarios").joinpath("data/phi1.toml").read_text()
    for old, new in (("state_lower = [0.0, 0.0, -2.0, -2.0]", "state_lower = [-1e5, -1e5, -1e5, -1e5]"),
                     ("state_upper = [10.0, 10.0, 2.0, 2.0]", "state_upper = [1e5, 1e5, 1e5, 1e5]"),
                     ("input_lower = [-1.0, -1.0]", "input_lower = [-1e5, -1e5]"),
                     ("input_upper = [1.0, 1.0]", "input_upper = [1e5, 1e5]")):
        assert old in text
        text = text.replace(old, new)
    path = tmp_path / "wide.toml"
    path.write_text(text)
    assert main(["solve", str(path), "--method", "full"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "use method bnb" in err[0]


def test_a_result_below_rho_d_at_small_scale_is_no_success():
    from dataclasses import replace

    from mtlmilp.result import verified_result

    p = _phi1_scaled(1e-6)
    good = solve(p, "bnb")
    assert good.status is Status.OPTIMAL and good.robustness >= p.rho_d * (1 - 1e-6)
    # the same trajectory against rho_d 1e-7 above its robustness (20 % of rho_d): a failing solution,
    # which the absolute tolerance 1e-6 (twice rho_d itself) used to accept
    stricter = replace(p, rho_d=good.robustness + 1e-7)
    bad = verified_result(stricter, Status.OPTIMAL, good.x, good.u, method="bnb", solver="highs")
    assert bad.status is Status.ERROR and "robustness" in bad.message
    ok = verified_result(p, Status.OPTIMAL, good.x, good.u, method="bnb", solver="highs")
    assert ok.status is Status.OPTIMAL


@pytest.mark.slow
@pytest.mark.parametrize("s", [1e9, 1e-6])
def test_continuous_time_is_unit_free(s):
    """The rescaled problem keeps the continuous-time model (Ac, Bc): the arcs, not the chords, are
    bounded, so phi1 in nanometres-like units has the continuous-time optimum of phi1 scaled (issue 24: x 1e9
    gave 8.68e9 'optimal' instead of 1e9 x 9.09, a strengthening with straight chords)."""
    from dataclasses import replace

    from mtlmilp.reductions.scaling import scaled_problem

    plain = replace(_phi1_scaled(1.0), continuous_time=True)
    scaled = replace(_phi1_scaled(s), continuous_time=True)
    assert scaled_problem(scaled, scaled.length_scale).system.Ac is not None
    ref, res = solve(plain, "bnb"), solve(scaled, "bnb")
    assert ref.status is Status.OPTIMAL and res.status is Status.OPTIMAL, res.message
    assert res.cost == pytest.approx(ref.cost * s, rel=1e-6)
    assert res.robustness_continuous >= scaled.rho_d * (1 - 1e-6)
