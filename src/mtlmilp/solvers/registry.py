"""Which synthesis methods exist, what each can solve, and how ``auto`` chooses: the one home of that knowledge.

Every layer asks this module instead of deciding on its own: :func:`mtlmilp.solve`
(``method="auto"``), the CLI's ``--method`` choices and help, the receding-horizon
controller's default method, ``mtlmilp demo`` and every benchmark label.

A method is a :class:`MethodInfo` record in :data:`REGISTRY`.  What a method can
solve is declared per *capability dimension* (:data:`DIMENSIONS`): for each
dimension the record lists the values it supports.  What a problem's objective
needs is a *set* of attributes (:data:`ATTRIBUTES`, after Drake's
``solvers/program_attribute.h``): ``quadratic_cost``, ``robustness_objective``;
each record lists the attributes it supports on each backend, and a request is
served when its required set is a subset of that (HiGHS has no MIQP follows
from ``{quadratic_cost}`` not in ``full``'s HiGHS set).
:meth:`MethodInfo.accepts` returns the reason for a refusal (or ``None``)::

    >>> from mtlmilp.solvers.registry import method_info
    >>> method_info("bnb").accepts(solver="gurobi")
    "method 'bnb' supports solver highs only, not 'gurobi' (its node LPs are warm-started HiGHS LPs)"

Adding a dimension (an objective kind, continuous-time semantics, ...) is one
:class:`Dimension` in :data:`DIMENSIONS` (how to read the value from a
:class:`Request`, the error class of a refusal) plus the supported values in each
record's ``supports``; a record that does not list a dimension supports only its
``default`` value.  Nothing outside this module needs to change.

The check runs once, before dispatch (as Drake's ``SolverBase::Solve`` before
``DoSolve``): :func:`mtlmilp.solve` checks and then runs :meth:`MethodInfo.body`;
a caller that skips ``solve`` calls :meth:`MethodInfo.function`, which checks the
request and then runs the body.
"""

from __future__ import annotations

import importlib
import importlib.util
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping

from ..errors import MtlMilpError, SolverOptionsError, SpecError
from ..systems.kind import system_kind

__all__ = [
    "ATTRIBUTES", "AUTO_ORDER", "BENCH_LABELS", "BenchLabel", "DIMENSIONS", "Dimension", "MethodInfo", "REGISTRY",
    "Request", "bench_label", "check", "method_help", "method_info", "method_names", "required_attributes", "select",
    "solver_installed",
]


@dataclass(frozen=True)
class Request:
    """What a caller asks a method to do: the problem (``None``: not known yet), the backend, the encoding.

    ``encoding=None`` means "the method's default encoding".  ``options`` holds further
    request values that later dimensions may read (e.g. an objective kind).
    """

    problem: Any = None
    solver: str = "highs"
    encoding: str | None = None
    options: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Dimension:
    """One capability dimension: how to read its value from a request, and what a refusal raises.

    ``value(request)`` returns the requested value, or ``None`` when the request does not
    say (then every method accepts); ``default`` is the value a record supports when it
    does not list the dimension.
    """

    name: str
    what: str
    value: Callable[[Request], Any]
    error: type[MtlMilpError] = SpecError
    default: Any = None


def _problem_system_kind(request: Request):
    return None if request.problem is None else system_kind(request.problem.system)


def _problem_atoms(request: Request):
    """``"inputs"`` when the formula has a predicate on an input (``u0 <= 0.5``); else no constraint."""
    return "inputs" if request.problem is not None and request.problem.uses_inputs else None


def _problem_robust(request: Request):
    """``"robust"`` for a robust synthesis problem (a policy for every disturbance); else no constraint."""
    return "robust" if request.problem is not None and getattr(request.problem, "robust", False) else None


#: The capability dimensions every method declares (see the module docstring to add one).
DIMENSIONS: tuple[Dimension, ...] = (
    Dimension("solver", "solver", lambda r: r.solver, SolverOptionsError, "highs"),
    Dimension("encoding", "encoding", lambda r: r.encoding, SpecError, "boolean"),
    Dimension("system", "system", _problem_system_kind, SpecError, "linear"),
    Dimension("atoms", "atoms over", _problem_atoms, SpecError, "outputs"),
    Dimension("synthesis", "synthesis", _problem_robust, SpecError, "nominal"),
)

#: What a problem's objective can require of a method and its backend (name -> how a refusal names it).
ATTRIBUTES: Mapping[str, str] = {
    "quadratic_cost": "quadratic costs",
    "robustness_objective": "robustness maximisation",
}
#: A refusal of an attribute is a request the backend cannot serve.
ATTRIBUTE_ERROR = SolverOptionsError


def required_attributes(problem) -> frozenset[str]:
    """The attributes of :data:`ATTRIBUTES` that ``problem``'s objective requires (none for ``l1``)."""
    if problem is None:
        return frozenset()
    goal = problem.objective
    return frozenset({"quadratic_cost"} if goal.is_quadratic else ()) | \
        frozenset({"robustness_objective"} if goal.maximises_robustness else ())


_NO_MIQP = ("HiGHS has no mixed-integer QP solver: use method 'bnb' (linear systems; its node problems are "
            "QPs HiGHS solves) or solver 'gurobi'")


@dataclass(frozen=True)
class MethodInfo:
    """A synthesis method and what it can solve.

    Attributes
    ----------
    name : str
        The ``method=`` name.
    target : str
        ``"module:function"``; the function is called as
        ``fn(problem, *, encoding, solver, options, **method_options)``.
    title : str
        The label of benchmark tables (e.g. ``"critical (Algorithm 1)"``).
    summary : str
        One line for ``--help`` and the docs.
    exactness : str
        What the method proves: ``"exact"`` (optimal or infeasible is proven), or the
        fragment where it is exact.
    supports : mapping of str to tuple
        For each dimension of :data:`DIMENSIONS`, the values the method accepts (the first
        is its default); a dimension not listed supports only its ``default``.
    attributes : mapping of str to frozenset
        For each backend, the attributes of :data:`ATTRIBUTES` the method supports there (a
        backend not listed: none).
    reasons : mapping of str to str
        Why a dimension or an attribute is restricted (appended to a refusal).
    reports_encoding : bool
        ``False`` when the method has no MILP encoding of its own (``bnb``): its results
        carry ``encoding=None``.
    """

    name: str
    target: str
    title: str
    summary: str
    exactness: str
    supports: Mapping[str, tuple] = field(default_factory=dict)
    attributes: Mapping[str, frozenset] = field(default_factory=dict)
    reasons: Mapping[str, str] = field(default_factory=dict)
    reports_encoding: bool = True

    def supported(self, dimension: str) -> tuple:
        """The values of ``dimension`` this method accepts (first: its default)."""
        dim = _dimension(dimension)
        return tuple(self.supports.get(dim.name, (dim.default,)))

    @property
    def encodings(self) -> tuple[str, ...]:
        return self.supported("encoding")

    @property
    def solvers(self) -> tuple[str, ...]:
        return self.supported("solver")

    @property
    def exact(self) -> bool:
        """Proves optimality (or infeasibility) on every problem it accepts."""
        return self.exactness == "exact"

    def body(self) -> Callable:
        """The method's function itself (imported on first use), for a caller that has checked the request."""
        module, func = self.target.split(":")
        return getattr(importlib.import_module(module), func)

    def function(self) -> Callable:
        """The method's function behind the registry's gate: the request is checked, then the body runs.

        Called as ``fn(problem, *, encoding=None, solver="highs", options=None, **method_options)``.
        """
        body = self.body()

        def checked(problem, *args, encoding: str | None = None, solver: str = "highs", **kwargs):
            check(self.name, problem, solver, encoding)
            return body(problem, *args, encoding=encoding, solver=solver, **kwargs)

        checked.__name__, checked.__qualname__, checked.__doc__ = body.__name__, body.__qualname__, body.__doc__
        checked.__wrapped__ = body  # type: ignore[attr-defined]  # functools' convention, not a declared attribute
        return checked

    def supported_attributes(self, solver: str) -> frozenset[str]:
        """The attributes of :data:`ATTRIBUTES` this method supports on backend ``solver``."""
        return frozenset(self.attributes.get(solver, ()))

    def refusal(self, problem=None, solver: str = "highs", encoding: str | None = None,
                **options) -> tuple[Any, str] | None:
        """What this method cannot serve for the request, as ``(dimension or error class, reason)``; else ``None``.

        The dimensions in the order of :data:`DIMENSIONS` first, then the objective's attributes.
        """
        request = Request(problem, solver, encoding, options)
        for dim in DIMENSIONS:
            value = dim.value(request)
            if value is None:
                continue
            allowed = self.supported(dim.name)
            if value not in allowed:
                why = self.reasons.get(dim.name)
                text = (f"method '{self.name}' supports {dim.what} {' or '.join(map(str, allowed))} only, "
                        f"not {value!r}")
                return dim, text + (f" ({why})" if why else "")
        missing = sorted(required_attributes(problem) - self.supported_attributes(solver))
        if missing:
            what = " with ".join(ATTRIBUTES[a] for a in missing)
            elsewhere = [b for b, attrs in self.attributes.items() if set(missing) <= attrs]
            text = (f"method '{self.name}' supports {what} on {' or '.join(elsewhere)} only, not on {solver!r}"
                    if elsewhere else f"method '{self.name}' supports no {what}")
            whys = [self.reasons[a] for a in missing if a in self.reasons]
            return _AttributeRefusal, text + (f" ({'; '.join(whys)})" if whys else "")
        return None

    def accepts(self, problem=None, solver: str = "highs", encoding: str | None = None, **options) -> str | None:
        """``None`` when this method can solve the request, else the reason it cannot (one line).

        Parameters
        ----------
        problem : Problem, optional
            The problem (``None``: judge the other dimensions only).
        solver : str
            The backend asked for.
        encoding : str, optional
            The encoding asked for (``None``: the method's default).
        **options
            Further request values, read by dimensions that need them.
        """
        refused = self.refusal(problem, solver, encoding, **options)
        return None if refused is None else refused[1]


@dataclass(frozen=True)
class _Refused:
    """The refusal of an attribute: raised as :data:`ATTRIBUTE_ERROR` (as a dimension's refusal is its ``error``)."""

    error: type[MtlMilpError]


_AttributeRefusal = _Refused(ATTRIBUTE_ERROR)


def _dimension(name: str) -> Dimension:
    for dim in DIMENSIONS:
        if dim.name == name:
            return dim
    raise KeyError(f"unknown capability dimension {name!r}; known: {', '.join(d.name for d in DIMENSIONS)}")


#: Every synthesis method, in the order ``--help`` lists them.
REGISTRY: tuple[MethodInfo, ...] = (
    MethodInfo(
        "full", "mtlmilp.solvers.full:solve_full", "full",
        "one MILP of the whole formula (Boolean or BluSTL's robustness encoding)", "exact",
        supports={"solver": ("highs", "gurobi"), "encoding": ("boolean", "robustness"), "system": ("linear", "mld"),
                  "atoms": ("outputs", "inputs"), "synthesis": ("nominal", "robust")},
        attributes={"highs": frozenset({"robustness_objective"}),
                    "gurobi": frozenset({"robustness_objective", "quadratic_cost"})},
        reasons={"quadratic_cost": _NO_MIQP},
    ),
    MethodInfo(
        "critical", "mtlmilp.solvers.critical:solve_critical", "critical (Algorithm 1)",
        "the paper's Algorithm 1: lazy MILPs over critical (atom, step) pairs",
        "exact for G/& formulas only (elsewhere a found plan is feasible, and no plan proves nothing)",
        supports={"solver": ("highs", "gurobi"), "encoding": ("boolean",), "system": ("linear", "mld"),
                  "atoms": ("outputs", "inputs")},
        attributes={"gurobi": frozenset({"quadratic_cost"})},
        reasons={"encoding": "Algorithm 1 has one encoding of its critical constraints",
                 "robustness_objective": "Algorithm 1 stops at the first trajectory with robustness >= rho_d, so it "
                                         "cannot maximise robustness",
                 "synthesis": "its critical atoms are those of one trajectory, not of every disturbance: use "
                              "method 'full'",
                 "quadratic_cost": _NO_MIQP},
    ),
    MethodInfo(
        "bnb", "mtlmilp.solvers.bnb:solve_bnb", "bnb",
        "critical-point branch-and-bound over LPs (no big-M)", "exact",
        supports={"solver": ("highs",), "encoding": ("boolean",), "system": ("linear",)},
        attributes={"highs": frozenset({"quadratic_cost", "robustness_objective"})},
        reasons={"solver": "its node LPs are warm-started HiGHS LPs",
                 "encoding": "it branches on the formula's Boolean structure with its own big-M-free rows",
                 "system": "an MLD system has integer auxiliaries: use method 'full'",
                 "atoms": "its row bank and output boxes cover the outputs only, not predicates on inputs "
                          "such as 'u0 <= 0.5': use method 'full'",
                 "synthesis": "its row bank has no robust counterparts of the rows and it searches one trajectory, "
                              "not a disturbance-feedback policy: use method 'full'"},
        reports_encoding=False,
    ),
)

#: ``method="auto"`` takes the first of these that accepts the request (all exact).
AUTO_ORDER = ("bnb", "full")


def method_names(*, auto: bool = False) -> tuple[str, ...]:
    """Every method name (with ``"auto"`` first when ``auto=True``)."""
    names = tuple(m.name for m in REGISTRY)
    return ("auto", *names) if auto else names


def method_info(name: str) -> MethodInfo:
    """The record of method ``name``; a :class:`SpecError` naming the choices for an unknown one."""
    for m in REGISTRY:
        if m.name == name:
            return m
    raise SpecError(f"unknown method {name!r}; choose one of {', '.join(method_names(auto=True))}")


def select(problem=None, solver: str = "highs", encoding: str | None = None, **options) -> MethodInfo:
    """What ``auto`` runs: the first method of :data:`AUTO_ORDER` that accepts the request.

    Raises
    ------
    SpecError or SolverOptionsError
        When none does; the message gives every method's reason.
    """
    reasons = []
    for name in AUTO_ORDER:
        info = method_info(name)
        why = info.refusal(problem, solver, encoding, **options)
        if why is None:
            return info
        reasons.append(why)
    raise reasons[-1][0].error("no method can solve this: " + "; ".join(text for _, text in reasons))


def check(name: str, problem=None, solver: str = "highs", encoding: str | None = None,
          **options) -> MethodInfo:
    """The record of ``name`` if it accepts the request (``"auto"`` resolves), else the typed refusal.

    The one gate before dispatch: :func:`mtlmilp.solve` calls it, and so does every
    :meth:`MethodInfo.function`, so that a method asked for something it would ignore or
    cannot do refuses with the same reason everywhere.
    """
    if name == "auto":
        return select(problem, solver, encoding, **options)
    info = method_info(name)
    refused = info.refusal(problem, solver, encoding, **options)
    if refused is not None:
        raise refused[0].error(refused[1])
    return info


def method_help() -> str:
    """The ``--method`` help text: the choices, what ``auto`` picks, and what each method proves."""
    parts = [f"auto: the first of {', '.join(AUTO_ORDER)} that accepts the problem, solver and encoding"]
    parts += [f"{m.name}: {m.summary} [{m.exactness}]" for m in REGISTRY]
    return "; ".join(parts)


def solver_installed(solver: str) -> bool:
    """Whether the library of backend ``solver`` imports here (gurobipy is optional)."""
    module = {"highs": "highspy", "gurobi": "gurobipy"}.get(solver)
    return module is not None and importlib.util.find_spec(module) is not None


# --- benchmark labels ------------------------------------------------------------------------------


#: Short names of the non-default encodings in benchmark labels (``full-rob``).
ENCODING_TAGS = {"robustness": "rob"}
#: How a benchmark table names an encoding of a method with several.
ENCODING_TITLES = {"boolean": "boolean", "robustness": "robustness = BluSTL"}


@dataclass(frozen=True)
class BenchLabel:
    """One method/encoding pair as the benchmarks name it: ``label`` on the command line, ``title`` in tables."""

    label: str
    method: str
    encoding: str
    title: str


def _bench_labels() -> tuple[BenchLabel, ...]:
    out = []
    for m in REGISTRY:
        for i, enc in enumerate(m.encodings):
            label = m.name if i == 0 else f"{m.name}-{ENCODING_TAGS.get(enc, enc)}"
            title = m.title if len(m.encodings) == 1 else f"{m.title} ({ENCODING_TITLES.get(enc, enc)})"
            out.append(BenchLabel(label, m.name, enc, title))
    return tuple(out)


#: Every benchmark label (``bnb``, ``full``, ``full-rob``, ``critical``); a solver other than HiGHS is a
#: ``-SOLVER`` suffix (``full-gurobi``).
BENCH_LABELS: tuple[BenchLabel, ...] = _bench_labels()


def bench_label(label: str) -> BenchLabel:
    """The :class:`BenchLabel` called ``label``; a :class:`SpecError` (a ``ValueError``) naming the choices."""
    for b in BENCH_LABELS:
        if b.label == label:
            return b
    raise SpecError(f"unknown method {label!r}; choose from {', '.join(b.label for b in BENCH_LABELS)}")
