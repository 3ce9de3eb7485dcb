"""``mtlmilp.solve``: one entry point for every synthesis method."""

from __future__ import annotations

import importlib

from ..errors import SpecError
from ..problem import Problem
from .backends import SolverOptions
from .result import SynthesisResult

#: method name -> "module:function"; each function takes (problem, *, encoding, solver, options, **options).
METHODS = {
    "auto": "mtlmilp.solvers.api:solve_auto",
    "full": "mtlmilp.solvers.full:solve_full",
    "critical": "mtlmilp.solvers.critical:solve_critical",
    "bnb": "mtlmilp.solvers.bnb:solve_bnb",
}


def solve_auto(problem: Problem, *, encoding: str = "boolean", solver: str = "highs",
               options: SolverOptions | None = None, **method_options) -> SynthesisResult:
    """``bnb`` where it applies (a linear system, HiGHS, no encoding asked for but the Boolean one), else ``full``.

    An explicit ``encoding="robustness"`` means the full MILP in BluSTL's encoding.  The result's
    ``method`` says which method ran.
    """
    from ..systems import LinearSystem

    if isinstance(problem.system, LinearSystem) and solver == "highs" and encoding == "boolean":
        from .bnb import solve_bnb

        return solve_bnb(problem, encoding=encoding, solver=solver, options=options, **method_options)
    from .full import solve_full

    return solve_full(problem, encoding=encoding, solver=solver, options=options, **method_options)


def solve(
    problem: Problem,
    method: str = "auto",
    *,
    encoding: str = "boolean",
    solver: str = "highs",
    time_limit: float | None = None,
    threads: int = 1,
    seed: int = 0,
    mip_gap: float = 1e-6,
    verbose: bool = False,
    **method_options,
) -> SynthesisResult:
    """Find the cheapest input sequence whose trajectory satisfies ``problem``'s formula with robustness ``rho_d``.

    Parameters
    ----------
    problem : Problem
    method : {"auto", "full", "critical", "bnb"}
        ``auto`` (default): ``bnb`` for a linear system on HiGHS with the
        Boolean encoding, else ``full``.
        ``full``: one MILP of the whole formula (exact); ``critical``: the
        paper's Algorithm 1 (lazy, exact only for ``G``/``&`` formulas);
        ``bnb``: critical-point branch-and-bound over LPs (exact, no big-M).
    encoding : {"boolean", "robustness"}
        For ``full``: the Boolean encoding, or BluSTL's robustness encoding.
    solver : {"highs", "gurobi"}
    time_limit : float, optional
        Seconds for the whole method.
    method_options
        Passed to the method (see each method's docstring).

    Returns
    -------
    SynthesisResult
        Always re-checked by the robustness monitor.
    """
    if not isinstance(problem, Problem):
        raise SpecError(f"`problem` must be a Problem (build one with Problem.create), got {type(problem).__name__}")
    if method not in METHODS:
        raise SpecError(f"unknown method {method!r}; choose one of {', '.join(METHODS)}")
    module, func = METHODS[method].split(":")
    fn = getattr(importlib.import_module(module), func)
    options = SolverOptions(time_limit=time_limit, threads=threads, seed=seed, mip_gap=mip_gap, verbose=verbose)
    return fn(problem, encoding=encoding, solver=solver, options=options, **method_options)
