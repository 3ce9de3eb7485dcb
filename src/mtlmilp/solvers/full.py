"""``method="full"``: the whole formula encoded as one MILP and solved once.

With ``encoding="boolean"`` (default) the model is

.. math::

    \\min_{u, x, y, s, b} \\; \\sum_k \\mathbf{1}^\\top s_k
    \\quad \\text{s.t.} \\quad x_{k+1} = A x_k + B u_k,\\; y_k = C x_k,\\;
    -s_k \\le \\mathrm{diag}(R) u_k \\le s_k,\\; \\text{bounds},\\;
    \\text{the rows of } :mod:`mtlmilp.encoding.boolean` \\text{ with root guard } 1,

with ``encoding="robustness"`` the rows of :mod:`mtlmilp.encoding.robust`
(BluSTL's, the paper's Table 1 baseline) instead.  Both are exact: their
optima agree (tested).

Objective kinds (:mod:`mtlmilp.objective`): ``quadratic`` replaces the L1
slacks by :math:`\\sum_k u_k^\\top R u_k + (x_k - x^{ref})^\\top Q (x_k - x^{ref})`,
a mixed-integer QP, so it runs on Gurobi only (HiGHS has no MIQP solver: a
one-line error suggests ``bnb``).  ``max_robustness`` adds a robustness
column :math:`r \\in [\\rho_d, \\bar\\rho]` with cost :math:`-1`: in the
Boolean encoding every atom is tightened by :math:`r` instead of
:math:`\\rho_d` (:class:`~mtlmilp.encoding.predicates.AtomEncoder`), so the
rows hold iff :math:`\\rho_\\varphi \\ge r`; in the robustness encoding
:math:`r \\le r_{\\varphi,0}`.  Either way the optimum of :math:`r` is
:math:`\\min(\\rho^*, \\bar\\rho)`.
"""

from __future__ import annotations

import math
import time

import numpy as np

from ..encoding.base import base_model, robustness_column
from ..encoding.boolean import BooleanEncoder
from ..encoding.dynamics import TrajectoryVars
from ..encoding.model import MilpModel
from ..encoding.predicates import AtomEncoder
from ..encoding.robust import RobustnessEncoder
from ..errors import SpecError
from ..problem import Problem
from ..status import Status
from ..systems.kind import is_mld
from .registry import check, method_info
from .robust import build_robust_model, solve_robust
from .backends import SolverOptions, make_backend
from ..reductions.scaling import big_m_box
from ..result import Counts, SynthesisResult, Timings, WarmStart, verified_result

ENCODINGS = ("boolean", "robustness")


def build_full_model(problem: Problem, encoding: str | None = "boolean") -> tuple[MilpModel, TrajectoryVars]:
    """The complete MILP of ``problem`` in the chosen encoding (``None``: the Boolean one)."""
    encoding = encoding or ENCODINGS[0]
    if encoding not in ENCODINGS:
        raise SpecError(f"encoding must be one of {', '.join(ENCODINGS)}, got {encoding!r}")
    if problem.robust:  # the robust counterpart of the Boolean rows (mtlmilp.solvers.robust)
        if encoding != "boolean":
            raise SpecError("robust synthesis has the Boolean encoding only (its rows get robust counterparts)")
        model, traj, _gains = build_robust_model(problem)
        return model, traj
    builder, traj = base_model(problem)
    y_lo, y_hi = big_m_box(problem, traj.y_lower, traj.y_upper)
    rho_col = rho_hi = None
    if problem.objective.maximises_robustness:
        rho_col, rho_hi = robustness_column(builder, problem, traj)
    if encoding == "boolean":
        atoms = AtomEncoder(builder, traj.y, y_lo, y_hi, problem.region_schedule, problem.signal_names, problem.rho_d,
                            rho_col=rho_col, rho_hi=rho_hi)
        BooleanEncoder(builder, atoms, problem.dt, problem.horizon_steps).encode(problem.normal_form)
        atoms.sink.flush(builder, "formula")
    else:
        enc = RobustnessEncoder(builder, traj.y, y_lo, y_hi, problem.region_schedule, problem.signal_names,
                                problem.dt, problem.horizon_steps)
        root = enc.require(problem.normal_form, problem.rho_d)
        # r <= r_{phi,0}; a constant root needs no row: +inf bounds nothing, and -inf (a formula that is
        # `false`) already made require() add an infeasible column -- a row "r <= -inf" is one HiGHS rejects
        if rho_col is not None and (root.cols or math.isfinite(root.const)):
            enc.sink.add([rho_col, *root.cols], [1.0, *(-v for v in root.vals)], -np.inf, root.const)
        enc.sink.flush(builder, "formula")
    return builder.build(), traj


def solve_full(problem: Problem, *, encoding: str | None = None, solver: str = "highs",
               options: SolverOptions | None = None, warm_start: WarmStart | None = None) -> SynthesisResult:
    """Build and solve the full MILP (see the module docstring).

    Parameters
    ----------
    problem : Problem
        Any system (linear or MLD).
    encoding : {"boolean", "robustness"}, optional
        The Boolean encoding (default) or BluSTL's robustness encoding.
    solver : {"highs", "gurobi"}
        The MILP backend.
    options : SolverOptions, optional
        Time limit, threads, seed, MIP gap, solver log.
    warm_start : WarmStart, optional
        Accepted so that every method takes the same warm start; no field
        is used yet (the full MILP is solved from scratch: a MIP start from
        ``incumbent`` would need a start interface in the backends).

    Returns
    -------
    SynthesisResult
        ``method="full"``, verified by the monitor.
    """
    encoding = encoding or method_info("full").encodings[0]  # the request was checked before dispatch
    options = options or SolverOptions()
    if problem.robust:  # a policy for every disturbance, certified by the adversary
        return solve_robust(problem, encoding=encoding, solver=solver, options=options)
    t0 = time.perf_counter()
    model, traj = build_full_model(problem, encoding)
    t1 = time.perf_counter()
    backend = make_backend(solver, model, options)
    res = backend.solve()
    if res.status.has_solution and res.x is not None and model.n_integers:
        res = _polish(backend, model, res)
    t2 = time.perf_counter()
    backend.close()  # free the solver's model now (Gurobi: its licence and environment)
    x = u = aux = None
    if res.status.has_solution and res.x is not None:
        x, u, _ = traj.extract(res.x)
        if is_mld(problem.system):  # verified against the system's own equations
            aux = traj.extract_aux(res.x)
    counts = Counts(binaries=model.n_binaries, rows=model.n_rows, columns=model.n_cols,
                    iterations=int(res.iterations or 0), nodes=int(res.nodes or 0), lps=0)
    timings = Timings(encode_s=t1 - t0, solve_s=t2 - t1, total_s=time.perf_counter() - t0)
    return verified_result(
        problem, res.status, x, u, method="full", solver=solver, encoding=encoding, aux=aux,
        timings=timings, counts=counts, bound=res.bound, gap=res.gap, raw_status=res.raw_status,
        message="" if res.status.has_solution else (_message(res.status) or res.message),
    )


#: The formats ``write_full_model`` writes, by suffix.
MODEL_FORMATS = (".mps", ".lp")


def write_full_model(problem: Problem, path, *, encoding: str | None = None, solver: str = "highs") -> str:
    """Write the full MILP of ``problem`` (the one :func:`solve_full` solves) to ``path`` for any MILP solver.

    Parameters
    ----------
    problem : Problem
    path : str or Path
        Ends in ``.mps`` or ``.lp`` (the format).
    encoding : {"boolean", "robustness"}, optional
    solver : {"highs", "gurobi"}
        Whose writer to use (default HiGHS's ``writeModel``).

    Returns
    -------
    str
        ``path``.
    """
    from pathlib import Path

    from ..errors import SolverOptionsError

    suffix = Path(str(path)).suffix.lower()
    if suffix not in MODEL_FORMATS:
        raise SolverOptionsError(f"a model is written as {' or '.join(MODEL_FORMATS)}, got {str(path)!r}")
    encoding = encoding or method_info("full").encodings[0]
    check("full", problem, solver, encoding)
    model, _ = build_full_model(problem, encoding)
    with make_backend(solver, model, SolverOptions()) as backend:
        backend.write_model(str(path))
    return str(path)


def _polish(backend, model: MilpModel, res):
    """Re-solve the LP with the integers fixed at their rounded values.

    A MIP solver accepts an integer at ``1 - 1e-7`` or so; through a big-M of
    a few units that lets a guarded row give way by about 1e-6, so the
    reported optimum can be slightly cheaper than any trajectory that really
    satisfies the rows.  With the binaries fixed the LP has no such slack.
    The polished point is used only if that LP is optimal; the MIP's own
    bound and gap are kept.
    """
    from dataclasses import replace

    ints = np.flatnonzero(model.integrality)
    values = np.round(res.x[ints])
    backend.change_col_bounds(ints, values, values)
    backend.set_integrality(ints, False)
    lp = backend.solve()
    if lp.status is not Status.OPTIMAL or lp.x is None:
        return res
    return replace(res, x=lp.x, objective=lp.objective, iterations=(res.iterations or 0) + (lp.iterations or 0))


def _message(status: Status) -> str:
    return {
        Status.INFEASIBLE: "no trajectory satisfies the formula with the required robustness",
        Status.TIME_LIMIT: "the time limit was reached before any solution was found",
    }.get(status, "")
