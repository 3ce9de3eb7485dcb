"""The benchmark method labels, derived from the method registry, and what a benchmark row's outcome means.

Every suite (``mtlmilp bench``, ``benchmarks/*.py``) names a method column the same
way: a label of :data:`mtlmilp.solvers.registry.BENCH_LABELS` (``bnb``, ``full``,
``full-rob``, ``critical``), with a ``-SOLVER`` suffix for a backend other than
HiGHS (``full-gurobi``).  A method that runs on HiGHS only (``bnb``) is never
combined with another backend.  ``auto`` is a label too: ``method="auto"`` on HiGHS, the
portfolio of ``bnb`` and ``full`` (:mod:`mtlmilp.solvers.portfolio`; sequential on one core).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

from ..solvers.backends import BACKENDS
from ..solvers.registry import BENCH_LABELS, bench_label, method_info, solver_installed

__all__ = ["ALL_SPECS", "AUTO_LABEL", "AUTO_SPEC", "HIGHS_ONLY", "METHOD_LABELS", "MethodSpec", "available",
           "first_plan_recorder", "is_exact_label", "method_specs", "portfolio_winner", "spec_named", "time_limited"]

#: label -> (method, encoding)
METHOD_LABELS: dict[str, tuple[str, str]] = {b.label: (b.method, b.encoding) for b in BENCH_LABELS}
#: The label of ``method="auto"`` (not a registry method: it runs one or two of them).
AUTO_LABEL = "auto"
#: Labels whose method runs on HiGHS only.
HIGHS_ONLY = tuple(b.label for b in BENCH_LABELS if method_info(b.method).solvers == ("highs",))


@dataclass(frozen=True)
class MethodSpec:
    """One column (or row) of a benchmark: a method, its encoding and a solver."""

    label: str
    method: str
    encoding: str
    solver: str

    @property
    def solve_kwargs(self) -> dict[str, Any]:
        return {"encoding": self.encoding, "solver": self.solver}

    @property
    def title(self) -> str:
        """How a table names it: the label's title, with the solver when it is not HiGHS."""
        if self.method == AUTO_LABEL:
            return "auto (portfolio of bnb and full)"
        base = bench_label(self.label.removesuffix(f"-{self.solver}")).title
        return base if self.solver == "highs" else f"{base}, {self.solver}"


def method_specs(labels: Sequence[str], solvers: Sequence[str] = ("highs",)) -> list[MethodSpec]:
    """Every label with every solver (``label-solver`` unless the solver is ``highs``).

    A label whose method does not run on a solver is left out for it, or run on its
    own default solver when none of ``solvers`` suits it.

    Raises
    ------
    ValueError
        An unknown label or solver, named.
    """
    out = []
    for solver in solvers:
        if solver not in BACKENDS:
            raise ValueError(f"unknown solver {solver!r} in --solvers; choose from {', '.join(BACKENDS)}")
    for label in labels:
        if label == AUTO_LABEL:  # the portfolio runs on HiGHS (bnb has no other backend)
            if AUTO_SPEC not in out:
                out.append(AUTO_SPEC)
            continue
        if label not in METHOD_LABELS:
            raise ValueError(f"unknown method {label!r} in --methods; choose from {', '.join(METHOD_LABELS)}")
        method, encoding = METHOD_LABELS[label]
        info = method_info(method)
        usable = [s for s in solvers if info.accepts(solver=s, encoding=encoding) is None] or [info.solvers[0]]
        for solver in usable:
            name = label if solver == "highs" else f"{label}-{solver}"
            spec = MethodSpec(name, method, encoding, solver)
            if spec not in out:
                out.append(spec)
    return out


#: ``method="auto"``, the Boolean encoding, HiGHS.
AUTO_SPEC = MethodSpec(AUTO_LABEL, AUTO_LABEL, "boolean", "highs")

#: Every spec any suite can run: each label on each backend it accepts, and ``auto``.
ALL_SPECS: tuple[MethodSpec, ...] = (*method_specs(list(METHOD_LABELS), BACKENDS), AUTO_SPEC)


def spec_named(name: str) -> MethodSpec:
    """The spec called ``name`` (``full-rob-gurobi``); a ``ValueError`` naming the choices."""
    for s in ALL_SPECS:
        if s.label == name:
            return s
    raise ValueError(f"unknown method {name!r}; choose from {', '.join(s.label for s in ALL_SPECS)}")


def is_exact_label(name: str) -> bool:
    """Whether the method behind a spec's label proves its optimum (the registry's exactness claim)."""
    method = spec_named(name).method
    return True if method == AUTO_LABEL else method_info(method).exact  # auto runs exact methods only


def available(specs: Sequence[MethodSpec]) -> tuple[list[MethodSpec], list[str]]:
    """``specs`` whose solver library imports, and a note for each one dropped."""
    keep, notes = [], []
    for s in specs:
        if not solver_installed(s.solver):
            notes.append(f"`{s.label}` skipped: the {s.solver} library is not installed")
            continue
        keep.append(s)
    return keep, notes


def time_limited(status: str, seconds: float | None, limit: float | None) -> bool:
    """Stopped by the time limit: no solution, or a solution without proof after (almost) the whole limit.

    ``critical`` also says "feasible" when it stops unproven before the limit, which is why a
    ``feasible`` counts only after 90 % of the limit.
    """
    if status == "time_limit":
        return True
    return status == "feasible" and limit is not None and seconds is not None and seconds >= 0.9 * limit


def first_plan_recorder(then=None):
    """``(callback, first)``: a ``progress=`` callback that keeps in ``first`` the seconds to the first incumbent.

    The clock starts when this is called (just before the solve); ``then`` (optional) receives every event too.
    The incumbent reported is the method's own (bnb: a node LP the monitor found satisfying; full:
    the MILP's), before the final re-check of the result.
    """
    import time

    t0 = time.perf_counter()
    first: list[float] = []

    def callback(event):
        if event.event == "incumbent" and not first:
            first.append(time.perf_counter() - t0)
        if then is not None:
            then(event)

    return callback, first


def portfolio_winner(result) -> str | None:
    """For an ``auto`` row: the winner of the portfolio, ``"-"`` when none proved in time, else ``None``."""
    report = getattr(result, "portfolio", None)
    if report is None:
        return None
    return report.winner or "-"
