"""The registry's objective capabilities as attribute sets, and its one check before dispatch."""

from __future__ import annotations

import itertools

import pytest

from mtlmilp import Polytope, Problem, solve
from mtlmilp.errors import SolverOptionsError
from mtlmilp.solvers import registry
from mtlmilp.systems import double_integrator

#: The objectives each method accepted when they were spelled as strings that named the solver (before
#: the attribute sets): the reference the sets must reproduce, case by case.
OLD_OBJECTIVES = {
    "full": ("l1", "max_robustness", "quadratic on gurobi", "max_robustness with quadratic penalty on gurobi"),
    "critical": ("l1", "quadratic on gurobi"),
    "bnb": ("l1", "quadratic on highs", "max_robustness", "max_robustness with quadratic penalty on highs"),
}

GOALS = [("l1", None), ("quadratic", None), ("max_robustness", None), ("max_robustness", "quadratic"),
         ("max_robustness", "l1")]


def _problem(kind: str, penalty: str | None, formula: str = "F[0,2] goal", x0=(1.0, 0.0)) -> Problem:
    system = double_integrator(1, 0.5, position_bounds=(0, 10), velocity_bounds=(-2, 2), input_bounds=(-1, 1))
    return Problem.create(system, list(x0), formula, {"goal": Polytope.box([3.0], [4.0])},
                          objective=kind, penalty=penalty)


def _old_value(problem: Problem, solver: str) -> str:
    goal = problem.objective
    if goal.is_quadratic:
        return f"{goal.kind} on {solver}" if goal.kind == "quadratic" else f"{goal.kind} with quadratic penalty on {solver}"
    return goal.kind


@pytest.mark.parametrize("method, solver, goal", list(itertools.product(OLD_OBJECTIVES, ("highs", "gurobi"), GOALS)))
def test_the_sets_accept_what_the_strings_accepted(method, solver, goal):
    problem = _problem(*goal)
    info = registry.method_info(method)
    if solver not in info.solvers:  # refused on the solver dimension first, as before
        assert "supports solver" in info.accepts(problem, solver=solver)
        return
    reason = info.accepts(problem, solver=solver)
    assert (reason is None) == (_old_value(problem, solver) in OLD_OBJECTIVES[method]), reason
    if reason is not None:
        assert reason.startswith(f"method '{method}' supports ") and (f"'{solver}'" in reason or "no " in reason)


def test_the_required_attributes_follow_the_objective():
    assert registry.required_attributes(_problem("l1", None)) == frozenset()
    assert registry.required_attributes(_problem("quadratic", None)) == {"quadratic_cost"}
    assert registry.required_attributes(_problem("max_robustness", "quadratic")) == {"quadratic_cost",
                                                                                       "robustness_objective"}
    assert registry.required_attributes(None) == frozenset()


def test_a_refused_attribute_is_a_typed_error_through_every_door():
    problem = _problem("quadratic", None)
    with pytest.raises(SolverOptionsError, match="quadratic costs on gurobi only"):
        solve(problem, "full")
    with pytest.raises(SolverOptionsError, match="quadratic costs on gurobi only"):
        registry.method_info("full").function()(problem)
    with pytest.raises(SolverOptionsError, match="no robustness maximisation"):
        registry.method_info("critical").function()(_problem("max_robustness", None))


@pytest.mark.parametrize("method", ["full", "critical"])
def test_solve_checks_once_before_dispatch(method, monkeypatch):
    calls = []
    real = registry.MethodInfo.refusal

    def counting(self, *args, **kwargs):  # every check of a request ends here, whoever imported `check`
        calls.append(self.name)
        return real(self, *args, **kwargs)

    monkeypatch.setattr(registry.MethodInfo, "refusal", counting)
    problem = _problem("l1", None, "G[1.5,2] goal", x0=(2.5, 0.0))  # G/&: critical proves its optimum too
    result = solve(problem, method)
    assert result.status.value == "optimal" and result.method == method and result.cost > 0
    assert calls == [method]                      # the front door only; the method body does not repeat it
    calls.clear()
    again = registry.method_info(method).function()(problem)
    assert calls == [method] and again.cost == pytest.approx(result.cost, rel=1e-9)
