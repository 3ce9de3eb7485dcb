"""``method="critical"``: the paper's Algorithm 1, lazy synthesis from the critical time and predicate.

Saha & Julius (ACC 2016), section 3.  Write :math:`\\mathcal{D}` for the
dynamics, bounds and L1 cost of :func:`~mtlmilp.encoding.base.base_model`,
and :math:`S` for the set of *active* (atom, step) pairs.  Iteration ``i``
solves

.. math::

    \\text{MILP-cur}(S) := \\min_{u} J(u) \\;\\text{s.t.}\\; \\mathcal{D}, \\quad
    \\begin{cases}
      A_p y_k \\le b_p - \\rho_d & (p, k) \\in S,\\ p \\text{ safe (or } a.y \\le c\\text{)},\\\\
      a_i . y_k \\ge b_i + \\rho_d - M_i (1 - w_i),\\ \\sum_i w_i \\ge 1,\\ w \\in \\{0,1\\}^f
        & (\\neg p, k) \\in S,
    \\end{cases}

(the paper's eqs. (1), (3)-(4) on the sets resized by eq. (predRobust),
written with :math:`w = 1 - z`; :math:`M_i` per row from the output bounds,
:mod:`mtlmilp.encoding.predicates`).  It then evaluates the robustness
:math:`\\rho` of the trajectory and its critical witness ``(p*, k*)`` with
:class:`~mtlmilp.logic.Monitor` (margin semantics, the paper's TaLiRo step)
and, while :math:`\\rho < \\rho_d`, sets :math:`S \\leftarrow S \\cup \\{(p^*, k^*)\\}`
and re-solves.

**The sigma switch.** The paper multiplies every candidate row by a 0/1
parameter :math:`\\sigma_{(p, k)}` so that nothing is re-encoded per
iteration.  Here every (atom, step) pair the formula can ask for is encoded
once, before the first solve, with its rows *off*: row bounds
:math:`(-\\infty, \\infty)` (:math:`\\sigma = 0`) and the face binaries ``w``
continuous.  Setting :math:`\\sigma_{(p,k)} = 1` restores the rows' bounds and,
for an unsafe atom, the integrality of its ``w`` -- two edits of the live
solver model (:mod:`mtlmilp.solvers.backends`), which then re-solves from
its previous solution.  Inactive pairs therefore cost neither a binary nor
a binding row.

**Which atom.** The witness decides: below a conjunction or ``G`` the
operand and step with the smallest robustness; below ``F``, ``|``, ``U``,
``R`` the branch that attains the value (the witness chain).  Committing to
that branch is what the paper does, and it is a heuristic: by Theorem 1's
proof, for formulas with a disjunction (``|``, ``F``, ``U``, ``R``) the
search space of MILP-cur need not contain the feasible set of Problem 1, so
the result can be more expensive than the optimum, and an infeasible
MILP-cur does not prove that Problem 1 is infeasible.  Only for formulas made
of ``&`` and ``G`` (the fragment of Theorem 1) is the returned trajectory
optimal and "infeasible" a proof; this module reports ``OPTIMAL`` only there,
and only when the final MILP-cur was solved to optimality, otherwise
``FEASIBLE`` ("Algorithm 1 is optimal only for G/& formulas").

**Objectives.** ``quadratic`` works as ``l1`` (the same loop; MILP-cur is a
mixed-integer QP, so Gurobi only); ``max_robustness`` is refused: the loop
stops at the first trajectory with robustness :math:`\\ge \\rho_d`.

**Termination, made safe.**  A re-solve without solution: infeasible ->
``INFEASIBLE`` ("No feasible trajectory exists") inside the G/& fragment (or
when the dynamics and bounds alone are infeasible), ``NOT_FOUND`` ("No
trajectory found": nothing is proven) outside it; a time limit ->
``TIME_LIMIT``.  A critical pair that is already active means the solver
returned a point that violates a row it was given: if the robustness is
still within :data:`~mtlmilp.problem.ROBUSTNESS_TOLERANCE` of ``rho_d``
the trajectory is returned (the solver's feasibility tolerance, accepted by
:func:`~mtlmilp.result.verified_result`); otherwise ``ERROR`` with
the reason.  The iteration budget (``max_iterations``), the time budget
(``options.time_limit``, over the whole loop) and a ``callback`` that
returns ``True`` stop the loop with ``NOT_FOUND`` (``TIME_LIMIT`` for the time
budget), or with the last trajectory, ``FEASIBLE``, when it already satisfies
the formula.  Each pair is switched
on at most once, so the loop ends after at most ``|pairs| + 1`` solves.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace
from typing import Callable, Hashable

import numpy as np

from ..logic.instances import reachable_atom_steps
from ..encoding.predicates import AtomEncoder
from ..errors import SpecError
from ..logic import Always, And, Constant, Formula, LinearPredicate, Not, Region
from ..problem import Problem
from ..status import Status
from ..systems.kind import is_mld
from .registry import method_info
from .backends import SolverOptions, make_backend
from .progress import Ticker
from ..encoding.base import base_model
from . import interrupt
from ..reductions.scaling import big_m_box
from ..result import Counts, IterationRecord, SynthesisResult, Timings, WarmStart, verified_result

__all__ = ["solve_critical", "candidate_steps", "in_theorem1_fragment", "LOOP_TOLERANCE"]

#: The loop runs while robustness < rho_d - LOOP_TOLERANCE.
LOOP_TOLERANCE = 1e-9

ATOMS = (Constant, Region, LinearPredicate, Not)
_NOT_OPTIMAL = "Algorithm 1 is optimal only for G/& formulas"


# --- the pairs the formula can ask for ---------------------------------------------


def candidate_steps(formula, dt: float, N: int) -> dict[Formula, frozenset[int]]:
    """``atom -> steps`` at which the NNF ``formula`` (evaluated at step 0) can ask about the atom.

    The reachable (atom, step) pairs of :func:`mtlmilp.logic.instances.reachable_atom_steps`
    (atoms as they occur in the NNF: ``p``, ``!p``, linear predicates, constants).  For
    the ``G``/``&`` fragment these are exactly the atom instances every solution must satisfy.
    """
    return reachable_atom_steps(formula, dt, N)


def in_theorem1_fragment(formula) -> bool:
    """True when the NNF ``formula`` uses only atoms, ``&`` and ``G`` (the paper's Theorem 1)."""
    if isinstance(formula, ATOMS):
        return True
    if isinstance(formula, And):
        return in_theorem1_fragment(formula.left) and in_theorem1_fragment(formula.right)
    if isinstance(formula, Always):
        return in_theorem1_fragment(formula.operand)
    return False


# --- pre-encoded sigma blocks ----------------------------------------------------


@dataclass
class _Pair:
    """The pre-encoded rows of one (atom, step) pair (sigma off until :meth:`switch_on`)."""

    atom: Hashable
    step: int
    safe: bool
    rows: np.ndarray  # global row indices
    row_lo: np.ndarray  # bounds when on
    row_hi: np.ndarray
    binaries: np.ndarray  # face binaries (unsafe atoms), continuous while off
    active: bool = False


def _atom_label(node) -> str:
    inner = node.operand if isinstance(node, Not) else node
    return inner.name if isinstance(inner, Region) else str(inner)


def _pre_encode(problem: Problem, builder, traj) -> dict[tuple[Formula, int], _Pair]:
    """Encode every candidate pair once into ``builder``, with its rows switched off."""
    y_lo, y_hi = big_m_box(problem, traj.y_lower, traj.y_upper)
    enc = AtomEncoder(builder, traj.y, y_lo, y_hi, problem.region_schedule, problem.signal_names,
                      problem.rho_d)
    cands = candidate_steps(problem.normal_form, problem.dt, problem.horizon_steps)
    spans = []  # (atom, step, safe, first local row, end local row, first col, end col)
    for atom in sorted(cands, key=str):
        if isinstance(atom, Constant):
            continue  # true: nothing to ask; false: infeasible when critical (handled in the loop)
        safe = not isinstance(atom, Not)
        for k in sorted(cands[atom]):
            r0, c0 = len(enc.sink.lo), builder.n_cols
            if safe:
                enc.safe(atom, k, None)
            else:
                enc.unsafe(atom, k, None)
            spans.append((atom, k, safe, r0, len(enc.sink.lo), c0, builder.n_cols))
    on_lo = np.array(enc.sink.lo, dtype=float)
    on_hi = np.array(enc.sink.hi, dtype=float)
    n = on_lo.size
    enc.sink.lo = [-np.inf] * n  # sigma = 0: every candidate row is free
    enc.sink.hi = [np.inf] * n
    rows = enc.sink.flush(builder, "critical_candidates")
    pairs = {}
    for atom, k, safe, r0, r1, c0, c1 in spans:
        cols = np.arange(c0, c1, dtype=np.int64)
        pairs[(atom, k)] = _Pair(atom, k, safe, rows[r0:r1], on_lo[r0:r1], on_hi[r0:r1],
                                 cols if not safe else np.zeros(0, dtype=np.int64))
    return pairs


def _switch_on(backend, pair: _Pair) -> None:
    """sigma_(p, k) := 1 on the live model."""
    if pair.binaries.size:
        backend.set_integrality(pair.binaries, True)
    if pair.rows.size:
        backend.change_row_bounds(pair.rows, pair.row_lo, pair.row_hi)
    pair.active = True


# --- the loop -----------------------------------------------------------------------


def solve_critical(
    problem: Problem,
    *,
    encoding: str | None = None,
    solver: str = "highs",
    options: SolverOptions | None = None,
    max_iterations: int | None = None,
    warm_start: WarmStart | None = None,
    callback: Callable[[IterationRecord], bool | None] | None = None,
) -> SynthesisResult:
    """Algorithm 1 of the paper (see the module docstring for the MILP and its guarantees).

    Parameters
    ----------
    problem : Problem
    encoding : {"boolean"}, optional
        Algorithm 1 has one encoding of its critical constraints; any other
        value is a :class:`~mtlmilp.errors.SpecError`.
    solver : {"highs", "gurobi"}
        The MILP backend.
    options : SolverOptions, optional
        ``time_limit`` (seconds) bounds the whole loop, not each solve.
    max_iterations : int, optional
        Most critical constraints to switch on (default: all candidate pairs,
        which is also the most the loop can ever take).
    warm_start : WarmStart, optional
        Its ``active`` pairs are switched on before the first solve (warm
        start between receding-horizon steps, e.g. an earlier result's
        ``warm_start``); each must be a pair the formula can ask for.  The
        other fields are not used.
    callback : callable, optional
        ``callback(record)`` after every solve with a trajectory; returning
        ``True`` stops the loop with ``NOT_FOUND`` unless that trajectory
        already satisfies the formula (then the result is as without it).
    Returns
    -------
    SynthesisResult
        ``iterations``: one :class:`IterationRecord` per solve that gave a
        trajectory, with that trajectory's robustness and critical (atom,
        step) -- the pair the next solve constrains when the robustness is
        below ``rho_d`` -- the solve's seconds, the binaries switched on in
        it and its cost.  ``counts.binaries``: binaries switched on at the
        end; ``counts.lps``: MILP solves; ``iterations``/``nodes``: summed
        over the solves; ``rows``/``columns``: of the model with every
        candidate pre-encoded.  ``timings.encode_s``: building the model
        with every candidate (as for ``full``); ``solve_s``: the MILP solves;
        ``total_s``: everything, including loading the model into the solver,
        the switches and the monitor.  ``warm_start``: ``active`` (the pairs
        switched on at the end, for the next solve) and ``iterate`` (the last
        MILP trajectory, verified or not, ``None`` if there was none).
    """
    encoding = encoding or method_info("critical").encodings[0]  # the request was checked before dispatch
    if max_iterations is not None and (int(max_iterations) != max_iterations or max_iterations < 0):
        raise SpecError(f"`max_iterations` must be a non-negative integer, got {max_iterations!r}")
    options = options or SolverOptions()
    t_start = time.perf_counter()
    deadline = math.inf if options.time_limit is None else t_start + options.time_limit

    builder, traj = base_model(problem)
    pairs = _pre_encode(problem, builder, traj)
    model = builder.build()
    encode_s = time.perf_counter() - t_start  # as for `full`: loading into the solver counts as solving
    pair: _Pair | None
    for pair in pairs.values():  # keep the face binaries only (not a column fixed to 0 by an impossible face)
        pair.binaries = pair.binaries[model.integrality[pair.binaries]]
    # the inner MILPs report nothing themselves: progress is per iteration of Algorithm 1
    backend = make_backend(solver, model, replace(options, time_limit=None, progress=None))
    ticker = Ticker(options.progress, "critical")
    all_binaries = np.concatenate([p.binaries for p in pairs.values()] + [np.zeros(0, dtype=np.int64)])
    if all_binaries.size:
        backend.set_integrality(all_binaries, False)  # sigma = 0: the binaries are free continuous columns

    budget = len(pairs) if max_iterations is None else int(max_iterations)
    monitor = problem.monitor()
    theorem1 = in_theorem1_fragment(problem.normal_form)
    records: list[IterationRecord] = []
    solve_s = 0.0
    simplex = nodes = lps = 0
    n_bin = 0
    switched = 0

    initial_active = warm_start.active if warm_start is not None else frozenset()
    for key in initial_active:
        if key not in pairs:
            node, step = key
            raise SpecError(f"`warm_start.active` pair ({node}, step {step}) is not an atom instance this formula "
                            "can ask for")
        if not pairs[key].active:
            _switch_on(backend, pairs[key])
            n_bin += pairs[key].binaries.size

    x = u = None
    last_iterate = None  # the latest MILP trajectory, verified or not (the controller drives on it)
    status, message = Status.ERROR, ""
    last = None
    final_optimal = False
    raw = ""
    while True:
        remaining = deadline - time.perf_counter()
        if interrupt.requested():
            status, message = Status.TIME_LIMIT, f"interrupted after {lps} MILP solves"
            break
        if remaining <= 0:
            status, message = Status.TIME_LIMIT, (
                f"the time limit ({options.time_limit:g} s) was reached after {lps} MILP solves")
            break
        backend.set_time_limit(None if math.isinf(remaining) else remaining)  # what is left of the budget
        res = backend.solve()
        lps += 1
        solve_s += res.solve_s
        simplex += int(res.iterations or 0)
        nodes += int(res.nodes or 0)
        raw = res.raw_status
        if not res.status.has_solution or res.x is None:
            x = u = None
            if res.status is Status.INFEASIBLE:
                # MILP-cur is a relaxation of Problem 1 only inside the G/& fragment (Theorem 1), or
                # before any critical constraint was chosen (then the dynamics and bounds alone fail)
                proven = theorem1 or (last is None and not initial_active)
                status = Status.INFEASIBLE if proven else Status.NOT_FOUND
                message = "No feasible trajectory exists" if proven else "No trajectory found"
                if last is not None:
                    message += f" (MILP-cur became infeasible when {_atom_label(last[0])} at step {last[1]} was constrained"
                    message += ")" if proven else ("; outside the G/& fragment this does not prove Problem 1 "
                                                   "infeasible: method full or bnb decides it)")
            elif res.status is Status.TIME_LIMIT:
                status, message = Status.TIME_LIMIT, f"the time limit was reached in MILP solve {lps} without a solution"
            else:
                why = f"; {res.message}" if res.message else ""
                status, message = Status.ERROR, f"MILP solve {lps} failed ({res.raw_status}{why})"
            break
        x, u, y = traj.extract(res.x)
        last_iterate = (x, u)
        final_optimal = res.status is Status.OPTIMAL
        rob = monitor.evaluate(y)
        crit = rob.critical
        record = IterationRecord(
            iteration=len(records), atom=crit.atom if crit is not None else "", step=crit.step if crit else -1,
            safe=bool(crit.safe) if crit is not None else True, robustness=float(rob.value), solve_s=res.solve_s,
            binaries=n_bin, cost=res.objective,
        )
        records.append(record)
        ticker.emit("iteration", len(records), res.objective, None,
                    detail=f"robustness {rob.value:.4g}; critical {'' if record.safe else '!'}{record.atom} "
                           f"at step {record.step}")
        stop = bool(callback(record)) if callback is not None else False
        if rob.value >= problem.rho_d - LOOP_TOLERANCE:
            status = Status.OPTIMAL if final_optimal else Status.FEASIBLE
            break
        if crit is None or isinstance(crit.node, Constant):
            x = u = None
            what = "a window past the horizon" if crit is None else crit.atom
            if theorem1:  # under G and & alone, that part is required of every trajectory
                status = Status.INFEASIBLE
                message = f"No feasible trajectory exists (the critical part of the formula is {what}, which no " \
                          "trajectory satisfies)"
            else:
                status = Status.NOT_FOUND
                message = (f"No trajectory found (the critical part of this trajectory is {what}, which no "
                           "trajectory satisfies; outside the G/& fragment another alternative of the formula "
                           "may hold: method full or bnb decides it)")
            break
        key = (crit.node, crit.step)
        pair = pairs.get(key)
        if pair is None:
            status, message = Status.ERROR, f"the critical pair ({crit.atom}, step {crit.step}) was not pre-encoded"
            break
        if pair.active:
            if rob.value >= problem.rho_d - problem.robustness_tolerance:
                status = Status.OPTIMAL if final_optimal else Status.FEASIBLE
                break
            status = Status.ERROR
            message = (f"the critical atom {crit.atom} at step {crit.step} is already constrained, yet the "
                       f"trajectory's robustness {rob.value:.9g} is below rho_d = {problem.rho_d:g}: the solver "
                       "returned a point that violates a row it was given (numerical tolerance)")
            break
        if stop:
            status, message = Status.NOT_FOUND, f"stopped by the callback after {lps} MILP solves"
            break
        if switched >= budget:
            status, message = Status.NOT_FOUND, (
                f"the iteration budget (max_iterations = {budget}) was used up before the robustness "
                f"reached rho_d (last: {rob.value:.6g})")
            break
        _switch_on(backend, pair)
        switched += 1
        n_bin += pair.binaries.size
        last = key

    if status is Status.OPTIMAL and not theorem1:
        status = Status.FEASIBLE
    if status.has_solution and not theorem1:
        message = _NOT_OPTIMAL
    # The iterate is unverified: a receding-horizon controller applies it only when nothing verified is
    # at hand, as the paper's example does for three steps after the new region appears.
    learnt = WarmStart(active=frozenset(k for k, p in pairs.items() if p.active), iterate=last_iterate)
    aux = None
    if status.has_solution and is_mld(problem.system):  # checked by the system's own equations
        aux = traj.extract_aux(res.x)
    counts = Counts(binaries=n_bin, rows=backend.n_rows, columns=backend.n_cols, iterations=simplex,
                    nodes=nodes, lps=lps)
    backend.close()  # free the solver's model now (Gurobi: its licence and environment)
    timings = Timings(encode_s=encode_s, solve_s=solve_s, total_s=time.perf_counter() - t_start)
    return verified_result(
        problem, status, x, u, method="critical", solver=solver, encoding=encoding, aux=aux,
        timings=timings, counts=counts, raw_status=raw, message=message, iterations=tuple(records),
        warm_start=learnt,
    )
