"""The method registry: one answer to "which methods can solve this", used by every layer."""

from __future__ import annotations

import pytest

from mtlmilp import Polytope, Problem, solve
from mtlmilp.cli import main
from mtlmilp.errors import SolverOptionsError, SpecError
from mtlmilp.solvers import registry
from mtlmilp.systems import MLDSystem, double_integrator


def _linear_problem():
    sysm = double_integrator(1, 0.5, position_bounds=(0, 4), velocity_bounds=(-1, 1), input_bounds=(-1, 1))
    return Problem.create(sysm, [0.0, 0.0], "F[0,2] goal", {"goal": Polytope.box([1.0], [2.0])}, rho_d=0.1)


def _mld_problem():
    sysm = MLDSystem(A=[[1.0]], B1=[[1.0]], C=[[1.0]], dt=1.0, state_lower=[-5.0], state_upper=[5.0],
                     input_lower=[-1.0], input_upper=[1.0])
    return Problem.create(sysm, [0.0], "F[0,3] goal", {"goal": Polytope.box([2.0], [3.0])})


def test_auto_picks_bnb_where_it_applies_else_full():
    lin, mld = _linear_problem(), _mld_problem()
    assert registry.select(lin).name == "bnb"
    assert registry.select(lin, encoding="boolean").name == "bnb"
    assert registry.select(lin, solver="gurobi").name == "full"
    assert registry.select(lin, encoding="robustness").name == "full"
    assert registry.select(mld).name == "full"
    assert solve(lin).method == "bnb" and solve(mld).method == "full"
    assert all(registry.method_info(n).exact for n in registry.AUTO_ORDER)  # auto only runs exact methods


@pytest.mark.parametrize("name, kwargs, error, words", [
    ("bnb", {"solver": "gurobi"}, SolverOptionsError, "solver highs only"),
    ("bnb", {"encoding": "robustness"}, SpecError, "encoding boolean only"),
    ("critical", {"encoding": "robustness"}, SpecError, "encoding boolean only"),
    ("full", {"encoding": "stl"}, SpecError, "encoding boolean or robustness only"),
    ("full", {"solver": "cplex"}, SolverOptionsError, "solver highs or gurobi only"),
])
def test_every_method_refuses_what_the_registry_refuses(name, kwargs, error, words):
    """Called directly or through solve(), a method refuses with the registry's reason (never ignores it)."""
    problem = _linear_problem()
    reason = registry.method_info(name).accepts(problem, **{"solver": "highs", **kwargs})
    assert reason is not None and words in reason
    with pytest.raises(error, match=words):
        solve(problem, name, **kwargs)
    fn = registry.method_info(name).function()
    with pytest.raises(error, match=words):
        fn(problem, **{"solver": "highs", **kwargs})


def test_bnb_refuses_an_mld_system_with_the_reason():
    mld = _mld_problem()
    assert "MLD" in registry.method_info("bnb").accepts(mld)
    with pytest.raises(SpecError, match="system linear only"):
        solve(mld, "bnb")
    assert registry.method_info("full").accepts(mld) is None


def test_unknown_method_names_the_choices():
    with pytest.raises(SpecError, match="choose one of auto, full, critical, bnb"):
        solve(_linear_problem(), "simplex")


def test_a_new_dimension_is_one_record(monkeypatch):
    """A capability dimension added to DIMENSIONS is checked for every method without other changes."""
    # a made-up dimension (the objective kind is a real one now)
    dim = registry.Dimension("input_rates", "input rate limits", lambda r: r.options.get("input_rates"), SpecError,
                             "none")
    monkeypatch.setattr(registry, "DIMENSIONS", (*registry.DIMENSIONS, dim))
    assert registry.method_info("full").accepts(input_rates="none") is None
    assert "input rate limits none only, not 'bounded'" in registry.method_info("bnb").accepts(input_rates="bounded")
    assert registry.method_info("full").accepts() is None  # a request that does not say: accepted


def test_the_objective_dimension_says_which_method_takes_which_kind():
    problem = _linear_problem()
    for kind, takes in {"l1": {"bnb", "full", "critical"}, "max_robustness": {"bnb", "full"},
                        "quadratic": {"bnb"}}.items():
        p = problem.with_objective(kind)
        assert {m.name for m in registry.REGISTRY if m.accepts(p, solver="highs") is None} == takes, kind
    quadratic = problem.with_objective("quadratic")
    assert registry.method_info("full").accepts(quadratic, solver="gurobi") is None
    assert "mixed-integer QP" in registry.method_info("full").accepts(quadratic, solver="highs")
    assert registry.select(quadratic).name == "bnb"


def test_bench_labels_have_one_spelling_and_come_from_the_registry():
    from mtlmilp.bench import methods, scaling, table1

    labels = [b.label for b in registry.BENCH_LABELS]
    assert labels == ["full", "full-rob", "critical", "bnb"]
    assert set(methods.METHOD_LABELS) == set(labels)
    assert set(scaling.DEFAULT_LABELS) <= set(scaling.METHODS)
    assert [m.label for m in table1.DEFAULT_METHODS] == [
        "full (robustness = BluSTL)", "full (boolean)", "critical (Algorithm 1)", "bnb"]
    assert methods.HIGHS_ONLY == ("bnb",)


def test_solve_help_states_the_default_and_every_method(capsys):
    assert main(["solve", "--help"]) == 0
    out = " ".join(capsys.readouterr().out.split())
    assert "else auto" in out and "else full" not in out
    for m in registry.REGISTRY:
        assert f"{m.name}: {m.summary}" in out


def test_rhc_refuses_a_method_that_cannot_run_before_the_run(capsys):
    """Issue 13 item 2: `rhc phi1 --method bnb --solver gurobi` exits 2 with the reason, no doomed steps."""
    assert main(["rhc", "phi1", "--method", "bnb", "--solver", "gurobi"]) == 2
    err = capsys.readouterr().err
    assert "method 'bnb' supports solver highs only" in err and err.count("\n") == 1


def test_rhc_auto_on_gurobi_picks_a_method_that_works():
    pytest.importorskip("gurobipy")
    from mtlmilp.control import controller_for_scenario
    from mtlmilp.scenarios import load_scenario

    ctrl = controller_for_scenario(load_scenario("phi1"), solver="gurobi")
    assert ctrl.method == "full"
    result = ctrl.run()
    assert result.ok and not any(s.status == "fallback" for s in result.steps)


def test_no_attribute_probes_for_system_kinds():
    """MLD/linear is asked in one way (mtlmilp.systems.kind), never by probing attributes."""
    import pathlib
    import re

    import mtlmilp

    root = pathlib.Path(mtlmilp.__file__).parent
    probe = re.compile(r"hasattr\([^)]*[\"'](E1|B|B1|check_trajectory|A|C)[\"']\)")
    hits = [f"{p.relative_to(root)}:{i}" for p in root.rglob("*.py")
            for i, line in enumerate(p.read_text().splitlines(), 1) if probe.search(line)]
    assert hits == []
