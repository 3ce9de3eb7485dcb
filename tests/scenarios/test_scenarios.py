"""Scenario files: every bundled scenario validates; every error names the key path and the problem."""

from __future__ import annotations

import copy
import tomllib

import numpy as np
import pytest

import mtlmilp
from mtlmilp import Polytope, ScenarioError
from mtlmilp.scenarios import RegionEvent, list_scenarios, load_scenario, parse_scenario
from mtlmilp.systems import LinearSystem, MLDSystem, thruster_double_integrator

BUNDLED = ["infeasible", "m3pi_static", "phi1", "phi2", "thruster"]


@pytest.fixture
def base() -> dict:
    """phi1 as a dict, to be broken one key at a time."""
    return copy.deepcopy(load_scenario("phi1").raw)


def test_bundled_list():
    assert set(BUNDLED) <= set(list_scenarios())


@pytest.mark.parametrize("name", BUNDLED)
def test_bundled_scenario_validates(name):
    s = load_scenario(name)
    assert s.name == name
    assert s.source == f"bundled:{name}"
    assert s.description.strip()
    assert isinstance(s.problem, mtlmilp.Problem)
    lo, hi = s.problem.system.state_lower, s.problem.system.state_upper
    assert np.all(lo <= s.problem.x0) and np.all(s.problem.x0 <= hi)


def test_phi1_matches_the_issue_layout():
    s = load_scenario("phi1")
    p = s.problem
    assert p.dt == 0.5 and p.horizon_steps == 20 and p.rho_d == 0.5
    assert p.regions["unsafe"] == Polytope.box([3.5, 2.0], [5.5, 6.5])
    assert p.regions["goal"] == Polytope.box([7.0, 3.0], [9.0, 5.0])
    assert p.formula == mtlmilp.parse("G !unsafe & G[8.5,10] goal")
    np.testing.assert_array_equal(s.workspace[0], [0, 0])
    np.testing.assert_array_equal(s.workspace[1], [10, 10])
    np.testing.assert_array_equal(p.system.C, np.eye(4)[:2])
    assert s.solver.method == "auto" and s.solver.encoding == "boolean"


def test_phi2_and_m3pi_settings():
    p2 = load_scenario("phi2").problem
    assert p2.formula == mtlmilp.parse("G !unsafe & F[5.5,7.5] G[0,1.5] goal")
    assert (p2.dt, p2.horizon_steps, p2.rho_d) == (0.5, 20, 0.5)
    m = load_scenario("m3pi_static").problem
    assert (m.dt, m.horizon_steps, m.rho_d) == (0.5, 40, 0.05)
    np.testing.assert_allclose(m.x0, [0.65, -0.3, 0, 0])
    np.testing.assert_allclose(m.system.input_upper, [0.25, 0.25])
    np.testing.assert_allclose(m.system.state_lower[:2], [-0.8, -0.6])


@pytest.mark.parametrize("name", ["phi1", "phi2", "m3pi_static"])
def test_unconstrained_optimum_violates_the_formula(name):
    """The geometry is not trivial: without the obstacle, the optimum goes through it."""
    s = load_scenario(name)
    p = s.problem
    free = mtlmilp.Problem.create(p.system, p.x0, "G[0,0] true & " + _goal_part(p), p.regions,
                                  rho_d=p.rho_d, horizon=p.horizon_steps * p.dt)
    r = mtlmilp.solve(free)
    assert r.ok
    assert p.monitor().evaluate(r.y).value < p.rho_d - 1e-6


def _goal_part(p):
    text = {"phi1": "G[8.5,10] goal", "phi2": "F[5.5,7.5] G[0,1.5] goal", "m3pi_static": "G[17.5,20] goal"}
    return text[p.name]


def test_load_from_path_and_name_default(tmp_path):
    text = (load_scenario("phi1").raw)
    f = tmp_path / "mine.toml"
    f.write_text(_dump_phi1_without_name())
    s = load_scenario(f)
    assert s.name == "mine" and s.source == str(f)
    assert s.problem.horizon_steps == 20
    assert text["name"] == "phi1"


def _dump_phi1_without_name() -> str:
    from importlib import resources

    raw = resources.files("mtlmilp.scenarios").joinpath("data/phi1.toml").read_text()
    return "\n".join(line for line in raw.splitlines() if not line.startswith("name ="))


# --- errors -------------------------------------------------------------------------------

def test_missing_file_or_name():
    with pytest.raises(ScenarioError, match="no scenario file 'nope'.*bundled: .*phi1"):
        load_scenario("nope")
    with pytest.raises(ScenarioError, match="no scenario file"):
        load_scenario("/does/not/exist.toml")


def test_toml_syntax_error(tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text("dt = 0.5\n[system\n")
    with pytest.raises(ScenarioError, match=r"bad.toml: not valid TOML.*line 2"):
        load_scenario(f)


def test_x0_wrong_size(base):
    base["system"]["x0"] = [0.5, 4.0, 0.0]
    with pytest.raises(ScenarioError, match=r"system\.x0: has 3 entries, the system has 4 states"):
        parse_scenario(base)


def test_x0_outside_bounds(base):
    base["system"]["x0"] = [0.5, 4.0, 3.0, 0.0]
    with pytest.raises(ScenarioError, match=r"system\.x0\[2\]: = 3 is outside the state bounds \[-2, 2\]"):
        parse_scenario(base)


def test_x0_wrong_type(base):
    base["system"]["x0"] = "origin"
    with pytest.raises(ScenarioError, match=r"system\.x0: must be a list of numbers, got 'origin'"):
        parse_scenario(base)


def test_dt_wrong_type_and_value(base):
    base["dt"] = "0.5"
    with pytest.raises(ScenarioError, match=r"dt: must be a number, got a string"):
        parse_scenario(base)
    base["dt"] = -1.0
    with pytest.raises(ScenarioError, match=r"dt: must be positive"):
        parse_scenario(base)


@pytest.mark.parametrize("where, key", [((), "colour"), (("system",), "mass"), (("regions", "goal"), "colour"),
                                        (("spec",), "rho"), (("objective",), "weights")])
def test_unknown_key_lists_allowed(base, where, key):
    t = base
    for w in where:
        t = t[w]
    t[key] = 1
    path = ".".join((*where, key))
    with pytest.raises(ScenarioError, match=rf"{path}: unknown key \(allowed: .+\)"):
        parse_scenario(base)


def test_unknown_key_message_lists_system_keys(base):
    base["system"]["mass"] = 1.0
    with pytest.raises(ScenarioError) as info:
        parse_scenario(base)
    assert "x0" in str(info.value) and "state_lower" in str(info.value) and "outputs" in str(info.value)


def test_region_box_wrong_shape(base):
    base["regions"]["goal"] = {"box": [[7.0, 9.0]]}
    with pytest.raises(ScenarioError, match=r"regions\.goal\.box: has 1 \[lo, hi\] pairs, the system has 2 outputs"):
        parse_scenario(base)
    base["regions"]["goal"] = {"box": [[7.0, 9.0], [3.0]]}
    with pytest.raises(ScenarioError, match=r"regions\.goal\.box\[1\]: must be a pair"):
        parse_scenario(base)
    base["regions"]["goal"] = {"box": [[9.0, 7.0], [3.0, 5.0]]}
    with pytest.raises(ScenarioError, match=r"regions\.goal\.box\[0\]: is empty: lo = 9 exceeds hi = 7"):
        parse_scenario(base)


def test_region_dimension_mismatch(base):
    base["regions"]["goal"] = {"A": [[1.0, 0.0, 0.0]], "b": [1.0]}
    with pytest.raises(ScenarioError, match=r"regions\.goal\.A: has 3 columns, the system has 2 outputs"):
        parse_scenario(base)


def test_region_b_size_and_both_forms(base):
    base["regions"]["goal"]["b"] = [9.0, -7.0, 5.0]
    with pytest.raises(ScenarioError, match=r"regions\.goal\.b: has 3 entries, `A` has 4 rows"):
        parse_scenario(base)
    base["regions"]["goal"] = {"box": [[7, 9], [3, 5]], "b": [1.0]}
    with pytest.raises(ScenarioError, match=r"regions\.goal: give either `box` or `A` and `b`"):
        parse_scenario(base)
    base["regions"]["goal"] = {"A": [[1.0, 0.0]]}
    with pytest.raises(ScenarioError, match=r"regions\.goal: needs `box`, or `A` and `b` \(`b` is missing\)"):
        parse_scenario(base)


def test_empty_polytope(base):
    base["regions"]["goal"] = {"A": [[1.0, 0.0], [-1.0, 0.0]], "b": [0.0, -1.0]}
    with pytest.raises(ScenarioError, match=r"regions\.goal: the polytope .* is empty"):
        parse_scenario(base)


def test_unknown_region_in_formula(base):
    base["spec"]["formula"] = "G !unsafe & G[8.5,10] gaol"
    with pytest.raises(ScenarioError, match=r"spec\.formula: unknown region 'gaol' \(defined in \[regions\]: goal, unsafe\)"):
        parse_scenario(base)


def test_bad_formula_reports_line_and_column(base):
    base["spec"]["formula"] = "G !unsafe & G[8.5,10 goal"
    with pytest.raises(ScenarioError, match=r"spec\.formula: line 1, column \d+: .*expected"):
        parse_scenario(base)


def test_missing_sections(base):
    del base["spec"]["formula"]
    with pytest.raises(ScenarioError, match=r"spec\.formula: is missing"):
        parse_scenario(base)
    b2 = copy.deepcopy(load_scenario("phi1").raw)
    del b2["system"]
    with pytest.raises(ScenarioError, match=r"system: is missing"):
        parse_scenario(b2)


def test_horizon_too_short(base):
    base["spec"]["formula"] = "G[0,10] !unsafe & G[8.5,10] goal"
    base["spec"]["horizon"] = 5.0
    with pytest.raises(ScenarioError, match=r"spec\.horizon: .*shorter than the formula's horizon"):
        parse_scenario(base)


def test_unbounded_formula_needs_a_horizon(base):
    del base["spec"]["horizon"]
    with pytest.raises(ScenarioError, match=r"spec\.horizon: .*unbounded operator"):
        parse_scenario(base)


def test_bounds_and_weights_shapes(base):
    base["system"]["input_upper"] = [1.0, 1.0, 1.0]
    with pytest.raises(ScenarioError, match=r"system\.input_upper: has 3 entries, the system has 2 inputs"):
        parse_scenario(base)
    base["system"]["input_upper"] = [-2.0, 1.0]
    with pytest.raises(ScenarioError, match=r"system\.input_lower\[0\]: = -1 is above input_upper\[0\] = -2"):
        parse_scenario(base)
    base["system"]["input_upper"] = [1.0, 1.0]
    base["objective"]["input_weights"] = [1.0]
    with pytest.raises(ScenarioError, match=r"objective\.input_weights: has 1 entries, the system has 2 inputs"):
        parse_scenario(base)
    base["objective"]["input_weights"] = [1.0, -1.0]
    with pytest.raises(ScenarioError, match=r"objective\.input_weights\[1\]: must be non-negative"):
        parse_scenario(base)


def test_system_kind_and_outputs(base):
    base["system"]["kind"] = "unicycle"
    with pytest.raises(ScenarioError, match=r"system\.kind: is 'unicycle', expected one of double_integrator"):
        parse_scenario(base)
    base["system"]["kind"] = "double_integrator"
    base["system"]["outputs"] = [0, 7]
    with pytest.raises(ScenarioError, match=r"system\.outputs: index 7 is not a state index"):
        parse_scenario(base)


def test_solver_defaults(base):
    base["solver"] = {"method": "full", "encoding": "robustness", "time_limit": 5}
    s = parse_scenario(base)
    assert (s.solver.method, s.solver.encoding, s.solver.time_limit) == ("full", "robustness", 5.0)
    base["solver"]["encoding"] = "stl"
    with pytest.raises(ScenarioError, match=r"solver\.encoding: is 'stl', expected one of boolean, robustness"):
        parse_scenario(base)


def test_output_names(base):
    base["system"]["output_names"] = ["px", "py"]
    base["spec"]["formula"] = "G !unsafe & G[8.5,10] goal & G (px <= 9.5)"
    s = parse_scenario(base)
    assert s.problem.output_names == ("px", "py")


# --- other system kinds --------------------------------------------------------------------

def _small(system: dict, regions: dict, formula: str, horizon=None) -> dict:
    d = {"dt": 0.5, "system": system, "regions": regions, "spec": {"formula": formula}}
    if horizon is not None:
        d["spec"]["horizon"] = horizon
    return d


def test_linear_kind_discrete_and_continuous():
    dis = _small({"kind": "linear", "A": [[1.0, 0.5], [0.0, 1.0]], "B": [[0.125], [0.5]], "C": [[1.0, 0.0]],
                  "x0": [0.0, 0.0], "state_lower": [-5, -1], "state_upper": [5, 1]},
                 {"goal": {"box": [[1.0, 2.0]]}}, "F[0,2] goal")
    s = parse_scenario(dis)
    assert isinstance(s.problem.system, LinearSystem) and s.problem.horizon_steps == 4
    cont = copy.deepcopy(dis)
    cont["system"].update(A=[[0.0, 1.0], [0.0, 0.0]], B=[[0.0], [1.0]], continuous=True)
    s2 = parse_scenario(cont)
    np.testing.assert_allclose(s2.problem.system.A, s.problem.system.A, atol=1e-14)
    np.testing.assert_allclose(s2.problem.system.B, s.problem.system.B, atol=1e-14)
    bad = copy.deepcopy(dis)
    bad["system"]["C"] = [[1.0, 0.0, 0.0]]
    with pytest.raises(ScenarioError, match=r"system\.C: has 3 columns, the system has 2 states"):
        parse_scenario(bad)
    bad["system"]["outputs"] = [0]
    with pytest.raises(ScenarioError, match=r"system: give either `outputs` or `C`"):
        parse_scenario(bad)


def test_mld_kind_matches_the_library_thruster():
    ref = thruster_double_integrator(1, 0.5, max_accel=2.0, position_bounds=(-1, 6), velocity_bounds=2)
    sysd = {"kind": "mld", "x0": [0.0, 0.0], "binary_inputs": [False, True]}
    for k in ("A", "B1", "B3", "C", "E1", "E3"):
        sysd[k] = np.asarray(getattr(ref, k)).tolist()
    sysd["E5"] = ref.E5.tolist()
    for k in ("state_lower", "state_upper", "input_lower", "input_upper", "aux_lower", "aux_upper"):
        sysd[k] = np.asarray(getattr(ref, k)).tolist()
    d = _small(sysd, {"far": {"box": [[3.0, 4.0]]}, "home": {"box": [[-0.5, 0.5]]}}, "F[1,3] far & G[4.5,5] home")
    d["spec"]["robustness"] = 0.1
    d["objective"] = {"input_weights": [1.0, 0.2]}
    s = parse_scenario(d)
    assert isinstance(s.problem.system, MLDSystem)
    bundled = load_scenario("thruster").problem
    for k in ("A", "B1", "B3", "E1", "E3", "E5"):
        np.testing.assert_array_equal(getattr(s.problem.system, k), getattr(bundled.system, k))
    np.testing.assert_array_equal(s.problem.system.binary_inputs, [False, True])


# --- events --------------------------------------------------------------------------------

def test_events_parse_and_placeholder(base):
    base["spec"]["formula"] = "G !unsafe & G !unsafe2 & G[8.5,10] goal"
    base["events"] = [{"time": 7.5, "region": "unsafe2", "box": [[6.0, 6.5], [6.0, 9.0]]},
                      {"time": 2.0, "region": "unsafe", "box": [[3.5, 5.5], [2.0, 7.0]]},
                      {"time": 9.0, "region": "unsafe2", "remove": True}]
    s = parse_scenario(base)
    assert [e.time for e in s.events] == [2.0, 7.5, 9.0]
    assert s.events[1] == RegionEvent(7.5, 15, "unsafe2", Polytope.box([6.0, 6.0], [6.5, 9.0], "unsafe2"))
    assert s.events[2].polytope is None
    ph = s.problem.regions["unsafe2"]
    assert s.placeholders["unsafe2"] == ph
    # the placeholder lies outside the output bounds, farther than rho_d: G !unsafe2 holds trivially
    lo, hi = ph.bounding_box()
    assert np.all(lo > 10.0 + s.problem.rho_d)
    r = mtlmilp.solve(s.problem)
    assert r.ok
    only_obstacle = mtlmilp.solve(load_scenario("phi1").problem)
    assert r.cost == pytest.approx(only_obstacle.cost, rel=1e-7)
    at8 = s.regions_at(8.0)
    assert at8["unsafe2"] == s.events[1].polytope and at8["unsafe"] == s.events[0].polytope
    assert s.regions_at(1.0)["unsafe2"] == ph
    assert s.regions_at(9.0)["unsafe2"] == ph


def test_event_errors(base):
    base["events"] = [{"time": 7.3, "region": "unsafe", "box": [[0, 1], [0, 1]]}]
    with pytest.raises(ScenarioError, match=r"events\[0\]\.time: 7\.3 s is not a multiple of dt = 0\.5 s"):
        parse_scenario(base)
    base["events"] = [{"region": "unsafe", "box": [[0, 1], [0, 1]]}]
    with pytest.raises(ScenarioError, match=r"events\[0\]\.time: is missing"):
        parse_scenario(base)
    base["events"] = [{"time": 1.0, "region": "unsafe", "box": [[0, 1]]}]
    with pytest.raises(ScenarioError, match=r"events\[0\]\.box: has 1 \[lo, hi\] pairs, the system has 2 outputs"):
        parse_scenario(base)
    base["events"] = [{"time": 1.0, "region": "unsafe", "remove": True, "box": [[0, 1], [0, 1]]}]
    with pytest.raises(ScenarioError, match=r"events\[0\]: `remove = true` takes no"):
        parse_scenario(base)
    base["events"] = [{"time": 1.0, "region": "unsafe", "when": 3}]
    with pytest.raises(ScenarioError, match=r"events\[0\]\.when: unknown key"):
        parse_scenario(base)
    base["events"] = [{"time": 12.0, "region": "unsafe", "box": [[0, 1], [0, 1]]}]
    with pytest.raises(ScenarioError, match=r"events: .* not before the horizon"):
        parse_scenario(base)


def test_event_only_region_must_be_unsafe(base):
    base["spec"]["formula"] = "G !unsafe & F[0,10] goal2 & G[8.5,10] goal"
    base["events"] = [{"time": 1.0, "region": "goal2", "box": [[0, 1], [0, 1]]}]
    with pytest.raises(ScenarioError, match=r"spec\.formula: region 'goal2' occurs positively"):
        parse_scenario(base)
