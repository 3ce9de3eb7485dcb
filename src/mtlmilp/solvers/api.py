"""``mtlmilp.solve``: one entry point for every synthesis method (see :mod:`mtlmilp.solvers.registry`)."""

from __future__ import annotations

import time
import warnings
from dataclasses import replace

from ..errors import SpecError
from ..problem import Problem
from ..status import Status
from . import interrupt, portfolio, registry
from .backends import SolverOptions
from ..result import SynthesisResult, verified_result
from ..reductions import solving_chain

#: Method name -> ``"module:function"`` (derived from :data:`~mtlmilp.solvers.registry.REGISTRY`; kept for
#: callers that used it).
METHODS = {"auto": "mtlmilp.solvers.api:solve_auto", **{m.name: m.target for m in registry.REGISTRY}}


def solve_auto(problem: Problem, *, encoding: str | None = None, solver: str = "highs",
               options: SolverOptions | None = None, parallel: bool | None = None,
               **method_options) -> SynthesisResult:
    """``bnb`` and ``full`` side by side when both can run, else the first of ``AUTO_ORDER`` that accepts.

    The portfolio (:mod:`mtlmilp.solvers.portfolio`) runs when this process has more than one
    core and the machine has an idle one, both methods accept the request and no option of one
    method only is given; it returns the first proven answer and says who won in
    ``result.portfolio``.  Otherwise:
    the first method of :data:`~mtlmilp.solvers.registry.AUTO_ORDER` that accepts (``bnb``
    for a linear system on HiGHS with the Boolean or default encoding, else ``full``).
    Either way the result's ``method`` is the method whose answer it is.  ``parallel=False`` asks
    for the sequential rule (a caller that runs many solves side by side already, such as a
    campaign worker, should not double its cores); ``parallel=True`` for the portfolio even on a
    busy machine; ``None`` (default): the rule above.
    """
    options = options or SolverOptions()
    if parallel is not False and portfolio.portfolio_refusal(problem, solver, encoding, options, method_options,
                                                             busy_ok=bool(parallel)) is None:
        return portfolio.solve_portfolio(problem, encoding=encoding, solver=solver, options=options,
                                         **method_options)
    info = registry.select(problem, solver, encoding)
    return info.body()(problem, encoding=encoding, solver=solver, options=options, **method_options)


def solve(
    problem: Problem,
    method: str = "auto",
    *,
    encoding: str | None = None,
    solver: str = "highs",
    time_limit: float | None = None,
    threads: int = 1,
    seed: int = 0,
    mip_gap: float = 1e-6,
    solver_log: bool = False,
    progress=None,
    verbose: bool | None = None,
    **method_options,
) -> SynthesisResult:
    """Find the cheapest input sequence whose trajectory satisfies ``problem``'s formula with robustness ``rho_d``.

    Parameters
    ----------
    problem : Problem
        The synthesis problem (:meth:`Problem.create`).
    method : {"auto", "full", "critical", "bnb"}
        ``auto`` (default): ``bnb`` and ``full`` side by side on two cores when
        both accept the problem (the first proof wins; ``result.portfolio``
        names the winner; :mod:`mtlmilp.solvers.portfolio`), else the first of
        ``bnb``, ``full`` that accepts the problem, solver and encoding (``bnb``
        for a linear system on HiGHS with the Boolean encoding, else ``full``).
        ``full``: one MILP of the whole formula (exact); ``critical``: the
        paper's Algorithm 1 (lazy, exact only for ``G``/``&`` formulas);
        ``bnb``: critical-point branch-and-bound over LPs (exact, no big-M).
        :mod:`mtlmilp.solvers.registry` says what each method accepts.
    encoding : {"boolean", "robustness"}, optional
        The MILP encoding of the formula: the Boolean one or BluSTL's
        robustness encoding (``full`` only).  Default: the method's own
        (Boolean); a method refuses an encoding it does not have.
    solver : {"highs", "gurobi"}
        The MILP/LP backend (``bnb`` runs on HiGHS only).
    time_limit : float, optional
        Seconds for the whole method (default: none).
    threads : int
        Solver threads (default 1, for reproducible timings).
    seed : int
        The solver's random seed.
    mip_gap : float
        Relative MIP gap at which a solution counts as optimal (default 1e-6).
    solver_log : bool
        Let the MILP/LP solver print its own log (the CLI's ``--solver-log``).
    progress : callable, optional
        Called with a :class:`~mtlmilp.solvers.progress.Progress` on every new incumbent and
        about every 0.25 s while the method searches (nodes, incumbent, bound, gap, elapsed).
    verbose : bool, optional
        Deprecated name of ``solver_log`` (a ``DeprecationWarning``).
    **method_options
        Passed to the method (see each method's docstring); an option the
        method does not have is a ``TypeError``.

    Returns
    -------
    SynthesisResult
        Always re-checked by the robustness monitor.

    Raises
    ------
    SpecError
        An unknown method, or one that cannot solve this problem (the message says why).
    SolverOptionsError
        A backend the method does not run on.
    """
    if not isinstance(problem, Problem):
        raise SpecError(f"`problem` must be a Problem (build one with Problem.create), got {type(problem).__name__}")
    if verbose is not None:
        warnings.warn("`verbose=` of solve() is the solver's log: use `solver_log=`", DeprecationWarning,
                      stacklevel=2)
        solver_log = solver_log or bool(verbose)
    # the one capability check, before dispatch ("auto": what it runs alone; a typed refusal if none)
    info = registry.check(method, problem, solver, encoding)
    options = SolverOptions(time_limit=time_limit, threads=threads, seed=seed, mip_gap=mip_gap, verbose=solver_log,
                            progress=progress)
    fn = solve_auto if method == "auto" else info.body()
    started = time.perf_counter()

    def run(p, **opts):
        # every solve of the chain (a reduction may ask for a second one) shares the one time limit
        left = None if time_limit is None else time_limit - (time.perf_counter() - started)
        if interrupt.user_requested():
            return verified_result(p, Status.INTERRUPTED, None, None, method=info.name, solver=solver,
                                   encoding=encoding, message="interrupted (Ctrl-C) before this solve")
        if left is not None and left <= 0:
            return verified_result(p, Status.TIME_LIMIT, None, None, method=info.name, solver=solver,
                                   encoding=encoding, message="the time limit was spent before this solve")
        return fn(p, encoding=encoding, solver=solver, options=replace(options, time_limit=left), **opts)

    # the reductions (reductions/: dense time to samples, lengths far from 1 rescaled) run between the
    # problem and the method, whose answer comes back verified on the user's problem; Ctrl-C stops the
    # method, which returns what it has (solvers/interrupt.py)
    with interrupt.catching_sigint():
        result = solving_chain(problem, info.name).solve(problem, run, method_options)
        hit = interrupt.user_requested()
    return interrupted_result(result) if hit else result


def interrupted_result(result: SynthesisResult) -> SynthesisResult:
    """``result`` marked :attr:`Status.INTERRUPTED`: its verified plan kept, anything unverified dropped."""
    if result.status is Status.INTERRUPTED:
        return result
    if result.ok:
        what = f"interrupted (Ctrl-C); the best plan found so far, {result.status.value} when stopped"
        return replace(result, status=Status.INTERRUPTED, message=f"{what}; {result.message}" if result.message
                       else what)
    return replace(result, status=Status.INTERRUPTED, message="interrupted (Ctrl-C) before any plan was found",
                   t=None, x=None, u=None, y=None, cost=None, robustness=None, robustness_euclidean=None,
                   critical=None)
