"""The conventions of the public API, enforced (as python-control's docstrings_test/kwargs_test do).

* every parameter of a public function or class is documented in its numpydoc ``Parameters``
  (or, for a dataclass, ``Attributes``) section;
* every method either uses ``encoding``/``solver`` (the result says which ran) or rejects them;
* every pass over formulas covers every node class, and a node class it does not know is a typed
  error, never an ``AttributeError``;
* the docstring examples run.
"""

from __future__ import annotations

import dataclasses
import doctest
import importlib
import inspect
import pkgutil
import re

import pytest

import mtlmilp
from mtlmilp import Polytope, Problem
from mtlmilp.errors import MtlMilpError, SolverError
from mtlmilp.logic import ast as formula_ast
from mtlmilp.solvers import registry
from mtlmilp.solvers.backends import BACKENDS
from mtlmilp.systems import double_integrator

# --- numpydoc parameters ------------------------------------------------------------------------------


def _public_api():
    """The objects users call: the top level, each method, and the controller and scenario entry points."""
    from mtlmilp.control import RecedingHorizonController, controller_for_scenario, run_receding_horizon
    from mtlmilp.scenarios import load_scenario
    from mtlmilp.result import WarmStart

    objs = {name: getattr(mtlmilp, name) for name in mtlmilp.__all__
            if inspect.isfunction(getattr(mtlmilp, name)) or inspect.isclass(getattr(mtlmilp, name))}
    objs = {k: v for k, v in objs.items() if not issubclass_safe(v, BaseException) and k != "Status"}
    objs["Problem.create"] = Problem.create
    for m in registry.REGISTRY:
        objs[m.target] = m.function()
    objs.update({"RecedingHorizonController": RecedingHorizonController,
                 "controller_for_scenario": controller_for_scenario,
                 "run_receding_horizon": run_receding_horizon, "load_scenario": load_scenario,
                 "WarmStart": WarmStart, "MethodInfo.accepts": registry.MethodInfo.accepts})
    return objs


def issubclass_safe(obj, cls) -> bool:
    return inspect.isclass(obj) and issubclass(obj, cls)


def _documented(doc: str, sections=("Parameters", "Attributes", "Other Parameters")) -> set[str]:
    """Names in the numpydoc sections of ``doc`` (``a, b : type`` documents both)."""
    names: set[str] = set()
    lines = inspect.cleandoc(doc or "").splitlines()
    for i, line in enumerate(lines[:-1]):
        if line.strip() in sections and set(lines[i + 1].strip()) == {"-"}:
            for entry in lines[i + 2:]:
                if entry.strip() and set(entry.strip()) == {"-"}:
                    break  # the next section's underline
                if entry and not entry.startswith(" "):
                    head = entry.split(" : ")[0].strip()
                    if head in ("Returns", "Raises", "Examples", "Notes", "See Also", "Yields", *sections):
                        break
                    names.update(n.strip().lstrip("*") for n in head.split(","))
    return names


def _parameters(obj) -> list[str]:
    target = obj.__init__ if inspect.isclass(obj) else obj
    sig = inspect.signature(target)
    return [p.name for p in sig.parameters.values() if p.name not in ("self", "cls") and not p.name.startswith("_")]


@pytest.mark.parametrize("name", sorted(_public_api()))
def test_every_public_parameter_is_documented(name):
    obj = _public_api()[name]
    doc = obj.__doc__ or ""
    missing = [p for p in _parameters(obj) if p not in _documented(doc)]
    assert not missing, f"{name}: parameters not in its numpydoc Parameters/Attributes: {', '.join(missing)}"


def test_the_parameter_checker_can_fail():
    def f(a, b, *, c=1):
        """Doc.

        Parameters
        ----------
        a, b : int
            Numbers.
        """

    assert [p for p in _parameters(f) if p not in _documented(f.__doc__)] == ["c"]


# --- every method uses or rejects encoding and solver ---------------------------------------------


def _tiny_problem():
    sysm = double_integrator(1, 0.5, position_bounds=(0, 4), velocity_bounds=(-1, 1), input_bounds=(-1, 1))
    # in the G/& fragment, so that every method (critical too) must find the optimum
    return Problem.create(sysm, [0.0, 0.0], "G[1,1.5] goal", {"goal": Polytope.box([0.2], [1.0])}, rho_d=0.05)


ASKED = [(m.name, solver, encoding) for m in registry.REGISTRY
         for solver in (*BACKENDS, "cplex") for encoding in (None, "boolean", "robustness", "stl")]


@pytest.mark.parametrize("method, solver, encoding", ASKED)
def test_every_method_uses_or_rejects_encoding_and_solver(method, solver, encoding):
    info = registry.method_info(method)
    fn = info.function()
    reason = info.accepts(_tiny_problem(), solver=solver, encoding=encoding)
    if reason is not None:
        with pytest.raises(MtlMilpError, match=re.escape(reason)):
            fn(_tiny_problem(), solver=solver, encoding=encoding)
        return
    if solver == "gurobi" and not registry.solver_installed("gurobi"):
        pytest.skip("gurobipy is not installed")
    try:
        result = fn(_tiny_problem(), solver=solver, encoding=encoding)
    except SolverError as exc:  # e.g. a size-limited licence: the request was not ignored
        pytest.skip(f"{solver}: {exc}")
    assert result.ok and result.method == method and result.solver == solver
    expected = (encoding or info.encodings[0]) if info.reports_encoding else None
    assert result.encoding == expected


# --- every pass over formulas covers every node class ---------------------------------------------------

#: One formula per node class, the class at its root (a new node class needs a sample here).
SAMPLES = {
    "Constant": "true",
    "Region": "goal",
    "LinearPredicate": "x <= 0.8",
    "Not": "!wall",
    "And": "F[0,1.5] goal & G[0,1.5] x >= -1",
    "Or": "F[0,1.5] goal | G[0,1.5] x <= 0.2",
    "Implies": "G[0,1] (x >= 0.6 -> goal)",
    "Always": "G[0,1] !wall",
    "Eventually": "F[0,1.5] goal",
    "Until": "(x <= 0.8) U[0,1.5] goal",
    "Release": "goal R[0,1.5] !wall",
}

NODE_CLASSES = sorted(c.__name__ for c in formula_ast.Formula.__subclasses__())


def test_every_node_class_has_a_sample():
    assert sorted(SAMPLES) == NODE_CLASSES


def _node_problem(text: str):
    sysm = double_integrator(1, 0.5, position_bounds=(-2, 4), velocity_bounds=(-1, 1), input_bounds=(-1, 1))
    regions = {"goal": Polytope.box([0.5], [1.0]), "wall": Polytope.box([2.0], [3.0])}
    return Problem.create(sysm, [0.0, 0.0], text, regions, rho_d=0.05, horizon=2.0)


@pytest.mark.parametrize("node", NODE_CLASSES)
def test_every_pass_covers_every_node_class(node):
    from mtlmilp.logic import horizon, nnf, parse, polarity
    from mtlmilp.logic.transform import minimum_horizon

    formula = parse(SAMPLES[node])
    assert any(type(n).__name__ == node for n in formula.walk())
    assert parse(str(formula)) == formula  # printer and parser
    nnf(formula), horizon(formula), minimum_horizon(formula), polarity(formula)
    problem = _node_problem(SAMPLES[node])
    problem.monitor().evaluate(problem.outputs(problem.system.simulate(problem.x0, [[0.5]] * 4)))
    costs = {}
    for m in registry.REGISTRY:
        for encoding in m.encodings:
            result = mtlmilp.solve(problem, m.name, encoding=encoding)
            assert result.status.value in {s.value for s in mtlmilp.Status}
            if m.exact:
                costs[(m.name, encoding)] = (result.status, None if result.cost is None else round(result.cost, 6))
    assert len(set(costs.values())) == 1, costs  # the exact methods agree on every node class


def test_a_node_class_no_pass_knows_is_a_typed_error():
    """A node class a pass was not taught about is refused by name (the pass's own error), never an
    AttributeError from reading a field the node does not have."""
    from mtlmilp.logic import horizon, nnf
    from mtlmilp.logic.transform import minimum_horizon

    @dataclasses.dataclass(frozen=True)
    class Strange(formula_ast.Formula):
        name: str = "goal"

    refused = (MtlMilpError, TypeError)
    try:
        problem = _node_problem("F[0,1.5] goal")
        strange = Strange()
        for fn in (nnf, horizon, minimum_horizon):
            with pytest.raises(refused, match="Strange"):
                fn(strange)
        with pytest.raises(refused, match="Strange"):
            mtlmilp.Monitor(strange, problem.regions, problem.dt, problem.output_names)
        bare = dataclasses.replace(problem)
        object.__setattr__(bare, "normal_form", strange)  # past the validator: what an encoder would be given
        for m in registry.REGISTRY:
            for encoding in m.encodings:
                with pytest.raises(refused, match="Strange"):
                    m.function()(bare, encoding=encoding)
    finally:
        del Strange


# --- doctests -----------------------------------------------------------------------------------------


def _modules_with_examples():
    out = []
    for info in pkgutil.walk_packages(mtlmilp.__path__, "mtlmilp."):
        try:
            module = importlib.import_module(info.name)
        except ImportError:  # an optional extra that is not installed here
            continue
        tests = doctest.DocTestFinder(exclude_empty=True).find(module)
        if any(t.examples for t in tests):
            out.append(info.name)
    return out


@pytest.mark.parametrize("module_name", _modules_with_examples())
def test_docstring_examples_run(module_name):
    module = importlib.import_module(module_name)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert result.failed == 0 and result.attempted > 0


# --- compact reprs ------------------------------------------------------------------------------------


def test_reprs_are_compact():
    """Problem, the systems, results and warm starts print one short line, not their matrices."""
    from mtlmilp.systems import MLDSystem

    problem = _tiny_problem()
    result = mtlmilp.solve(problem)
    mld = MLDSystem(A=[[1.0]], B1=[[1.0]], C=[[1.0]], dt=1.0, state_lower=[-5.0], state_upper=[5.0])
    for obj in (problem, problem.system, mld, result, result.warm_start):
        text = repr(obj)
        assert len(text) < 300 and "\n" not in text and "array(" not in text and "[[" not in text, text
    assert "status='optimal'" in repr(result) and "horizon_steps=3" in repr(problem)
