"""Robust synthesis: the cheapest disturbance-feedback policy that meets ``rho_d`` for every disturbance.

``Problem(robust=True, disturbance=Disturbance(E, lower, upper), policy="affine" | "open-loop")``,
solved by ``method="full"`` (the registry's ``synthesis`` dimension; ``bnb`` and ``critical`` refuse).

1. **The robust MILP.**  The nominal trajectory at the box's midpoint ``c`` (its cost is the
   objective: ``w = 0`` need not lie in the box), the policy ``u_k = ubar_k + sum_{j<k} K_kj (w_j - c)``
   and the robust counterpart of every row of the Boolean encoding, of the state bounds and of the
   input bounds (:mod:`mtlmilp.encoding.counterpart`).  A disjunction's choice is made once for all
   disturbances: what this MILP finds is sound, and its optimum is the optimum over the policies
   whose choices are fixed.
2. **The certificate.**  The exact adversary (:mod:`mtlmilp.solvers.adversary`) minimises the
   robustness of the policy over the box; its proven minimum is ``robust.worst_robustness``.
3. **Counterexample-guided synthesis**, when the robust MILP is infeasible (its fixed choices may
   lose every plan) or, which step 1 rules out, the certificate falls short: each counterexample
   ``w^(i)`` is a scenario, a copy of the trajectory with its own choices that shares the policy; all
   are kept, and the MILP of all of them is solved again until the adversary's proven minimum is
   ``>= rho_d``.  The scenario MILP relaxes the robust problem, so an infeasible one proves that no
   policy of the class exists, and an optimal one whose policy is certified is the class's optimum.

Statuses: ``optimal`` when the MILP that produced the policy was solved to optimality and the policy
is certified; ``feasible`` when it is certified but not proven cheapest; ``infeasible`` only when a
scenario MILP (a relaxation) is infeasible; ``not_found`` otherwise, with the reason.
"""

from __future__ import annotations

import math
import time
from dataclasses import replace
from typing import Any, cast

import numpy as np

from ..encoding.boolean import BooleanEncoder
from ..encoding.counterpart import RobustAtomEncoder, encode_policy, history_steps, robust_state_bounds
from ..encoding.dynamics import TrajectoryVars, encode_dynamics
from ..encoding.model import MilpBuilder, MilpModel
from ..encoding.predicates import AtomEncoder
from ..errors import SpecError
from ..problem import Problem
from ..result import Counts, RobustReport, SynthesisResult, Timings, verified_result
from ..status import Status
from ..systems.disturbance import DisturbancePolicy
from ..systems.linear import LinearSystem
from .adversary import AdversaryResult, worst_case
from .backends import SolverOptions, make_backend

__all__ = ["build_robust_model", "build_scenario_model", "solve_robust"]

#: At most this many counterexamples (scenario MILPs) before the answer is ``not_found``.
MAX_COUNTEREXAMPLES = 25


def _nominal(builder: MilpBuilder, problem: Problem, drift, cost: str | None) -> TrajectoryVars:
    traj = encode_dynamics(builder, problem.system, problem.x0, problem.horizon_steps,
                           input_weights=problem.input_weights, state_weights=problem.state_weights,
                           x_ref=problem.x_ref, cost=cost, drift=drift)
    if problem.fixed_inputs is not None:  # a re-plan's applied inputs are history (as in encoding.base)
        builder.fix_columns(traj.u[: problem.fixed_inputs.shape[0]].reshape(-1), problem.fixed_inputs.reshape(-1))
    return traj


def _in_future(problem: Problem, w: np.ndarray) -> np.ndarray:
    """``w`` (N, q) with the measured past's rows zeroed: those disturbances are in the fixed inputs."""
    w = np.array(w, dtype=float)
    w[: history_steps(problem)] = 0.0
    return w


def _midpoint_drift(problem: Problem) -> np.ndarray:
    """``E c`` at every step from the first uncertain one on (N, n)."""
    dist = problem.disturbance
    assert dist is not None
    return dist.nominal_sequence(problem.horizon_steps, history_steps(problem)) @ _E(problem).T


def _E(problem: Problem) -> np.ndarray:
    assert problem.disturbance is not None
    return problem.disturbance.matrix


def build_robust_model(problem: Problem, all_state_bounds: bool = True):
    """The robust MILP of step 1: ``(model, nominal trajectory, gain columns)``.

    ``all_state_bounds=False`` leaves out the robust bounds of the states no formula row and no margin
    relies on (a relaxation: its policy's bounds are checked over the box by the adversary).
    """
    dist = problem.disturbance
    assert dist is not None
    builder = MilpBuilder()
    traj = _nominal(builder, problem, _midpoint_drift(problem), problem.objective.cost_kind)
    pc = encode_policy(builder, problem, traj, affine=problem.policy == "affine")
    atoms = RobustAtomEncoder(builder, traj.y, traj.y_lower, traj.y_upper, problem.region_schedule,
                              problem.signal_names, problem.rho_d, policy=pc, C=np.asarray(problem.system.C, float))
    BooleanEncoder(builder, atoms, problem.dt, problem.horizon_steps).encode(problem.normal_form)
    atoms.sink.flush(builder, "formula")
    robust_state_bounds(pc, traj, None if all_state_bounds else ())
    return builder.build(), traj, (pc.Kp, pc.Km)


def build_scenario_model(problem: Problem, scenarios: list[np.ndarray]):
    """The scenario MILP of step 3: the midpoint trajectory (with the cost) and one trajectory per
    disturbance sequence of ``scenarios`` (N, q), each with its own Boolean encoding, all under one policy.

    Returns ``(model, nominal trajectory, gain columns)``.
    """
    dist = problem.disturbance
    assert dist is not None
    N, m, q = problem.horizon_steps, problem.system.n_inputs, dist.n_components
    c, r = dist.midpoint, dist.radius
    affine = problem.policy == "affine"
    builder = MilpBuilder()
    traj = _nominal(builder, problem, _midpoint_drift(problem), problem.objective.cost_kind)
    first = history_steps(problem)
    K = -np.ones((N, N, m, q), dtype=np.int64)
    if affine:
        span = np.asarray(problem.system.input_upper, float) - np.asarray(problem.system.input_lower, float)
        with np.errstate(divide="ignore", invalid="ignore"):
            # implied by the robust input bounds (2 sum r_q |K| <= hi - lo): valid in the relaxation
            kmax = np.where(r[None, :] > 0, span[:, None] / (2.0 * np.where(r > 0, r, 1.0))[None, :], 0.0)
        for k in range(first + 1, N):
            for j in range(first, k):
                K[k, j] = builder.add_vars(m * q, (-kmax).reshape(-1), kmax.reshape(-1), name="gain").reshape(m, q)
    trajs = [traj]
    for w in scenarios:
        w = _in_future(problem, w)
        trajs.append(_nominal(builder, problem, w @ _E(problem).T, None))
        # u^(i)_k - ubar_k - sum_j K_kj (w_j - c) = 0
        rows, cols, vals = [], [], []
        row = 0
        for k in range(N):
            for i in range(m):
                rows += [row, row]
                cols += [int(trajs[-1].u[k, i]), int(traj.u[k, i])]
                vals += [1.0, -1.0]
                for j in range(k):
                    for qq in range(q):
                        dev = float(w[j, qq] - c[qq])
                        if K[k, j, i, qq] >= 0 and dev != 0:
                            rows.append(row)
                            cols.append(int(K[k, j, i, qq]))
                            vals.append(-dev)
                row += 1
        builder.add_rows(rows, cols, vals, 0.0, 0.0, name="policy", n_rows=row)
    for t in trajs:
        atoms = AtomEncoder(builder, t.y, t.y_lower, t.y_upper, problem.region_schedule, problem.signal_names,
                            problem.rho_d)
        BooleanEncoder(builder, atoms, problem.dt, problem.horizon_steps).encode(problem.normal_form)
        atoms.sink.flush(builder, "formula")
    return builder.build(), traj, K


def _policy(problem: Problem, x: np.ndarray, traj: TrajectoryVars, K) -> DisturbancePolicy:
    """The policy ``u_k = v_k + sum K_kj w_j`` from a solution (``ubar`` is about the midpoint)."""
    dist = problem.disturbance
    assert dist is not None
    ubar = x[traj.u]
    if problem.policy != "affine":
        return DisturbancePolicy(ubar, None, kind="open-loop")
    if isinstance(K, tuple):  # K = K+ - K- (the robust MILP)
        Kp, Km = K
        gains = np.where(Kp >= 0, x[np.maximum(Kp, 0)] - x[np.maximum(Km, 0)], 0.0)
    else:
        gains = np.where(K >= 0, x[np.maximum(K, 0)], 0.0)
    v = ubar - np.einsum("kjmq,q->km", gains, dist.midpoint)
    return DisturbancePolicy(v, gains, kind="affine")


def _solve_model(model: MilpModel, solver: str, options: SolverOptions, start: np.ndarray | None = None):
    """Solve (from ``start``, if given), and polish a solution: the LP with the integers fixed at their
    rounded values."""
    with make_backend(solver, model, options) as backend:
        if start is not None:
            backend.set_start(start)
        res = backend.solve()
        if res.status.has_solution and res.x is not None and model.n_integers:
            ints = np.flatnonzero(model.integrality)
            values = np.round(res.x[ints])
            backend.change_col_bounds(ints, values, values)
            backend.set_integrality(ints, False)
            lp = backend.solve()
            if lp.status is Status.OPTIMAL and lp.x is not None:
                res = replace(res, x=lp.x, iterations=(res.iterations or 0) + (lp.iterations or 0))
    return res


def _solve_midpoint(problem: Problem, solver: str, deadline: float | None):
    """The problem at the box's midpoint, ``w_k = c`` (the robust model with a box of radius 0), solved.

    ``w = c`` is a disturbance of the box: a policy that meets the formula for every disturbance meets it there,
    at the cost it is charged.  So this problem's infeasibility proves the robust problem's, and its optimum is a
    lower bound on the cost of every policy of the class."""
    dist = problem.disturbance
    assert dist is not None
    midpoint = replace(problem, disturbance=dist.scaled(0.0), policy="open-loop")
    model, _, _ = build_robust_model(midpoint)
    return _solve_model(model, solver, SolverOptions(time_limit=_left(deadline)))


def _midpoint_infeasible(problem: Problem, solver: str, deadline: float | None) -> bool:
    """Whether the problem at the box's midpoint is proven infeasible (:func:`_solve_midpoint`)."""
    return _solve_midpoint(problem, solver, deadline).status is Status.INFEASIBLE


def _midpoint_optimum(problem: Problem, solver: str, deadline: float | None) -> float | None:
    """The optimum of the problem at the box's midpoint (:func:`_solve_midpoint`), or ``None`` if not proven."""
    res = _solve_midpoint(problem, solver, deadline)
    return float(res.objective) if res.status is Status.OPTIMAL and res.objective is not None else None


def _corner_scenarios(problem: Problem) -> list[np.ndarray]:
    """The box's constant corners as disturbance sequences (at most 8: the first three components')."""
    dist = problem.disturbance
    assert dist is not None
    lo, hi, q, N = dist.lower, dist.upper, dist.n_components, problem.horizon_steps
    out = []
    for corner in range(2 ** min(q, 3)):
        wc = np.array([hi[i] if (corner >> i) & 1 else lo[i] for i in range(q)])
        out.append(_in_future(problem, np.repeat(wc[None, :], N, axis=0)))
    return out


def _class_lower_bound(problem: Problem, solver: str, deadline: float | None, cost: float,
                       tol: float) -> float | None:
    """A proven lower bound on the cost of every policy of the class: the midpoint optimum, and where that
    does not meet ``cost``, the optimum of one policy shared by the box's constant corners (a relaxation too:
    a policy for every disturbance is one for those); ``None`` if neither is proven."""
    lower = _midpoint_optimum(problem, solver, deadline)
    if lower is not None and cost <= lower + tol * max(1.0, abs(lower)):
        return lower
    smodel, _, _ = build_scenario_model(problem, _corner_scenarios(problem))
    sres = _solve_model(smodel, solver, SolverOptions(time_limit=_left(deadline)))
    if sres.status is Status.OPTIMAL and sres.objective is not None:
        # a MILP's optimum as a bound: its dual bound where the solver gives one
        scen = float(sres.bound) if sres.bound is not None else float(sres.objective)
        lower = scen if lower is None else max(lower, scen)
    return lower


def _left(deadline: float | None) -> float | None:
    return None if deadline is None else max(deadline - time.perf_counter(), 1e-3)


def _counterexample(cert: AdversaryResult, rho_d: float, tol: float) -> np.ndarray:
    """The disturbance that breaks the policy: a bound's vertex when a bound breaks, else the worst one."""
    if cert.bounds_margin < -tol and cert.bounds_disturbance is not None:
        return cert.bounds_disturbance
    return cert.worst_disturbance


def _no_input_sequence(problem: Problem, w: np.ndarray, solver: str, deadline: float | None) -> bool:
    """Whether no input sequence at all (not even one that knows ``w`` in advance) meets the problem under ``w``."""
    builder = MilpBuilder()
    traj = _nominal(builder, problem, _in_future(problem, w) @ _E(problem).T, None)
    atoms = AtomEncoder(builder, traj.y, traj.y_lower, traj.y_upper, problem.region_schedule, problem.signal_names,
                        problem.rho_d)
    BooleanEncoder(builder, atoms, problem.dt, problem.horizon_steps).encode(problem.normal_form)
    atoms.sink.flush(builder, "formula")
    with make_backend(solver, builder.build(), SolverOptions(time_limit=_left(deadline))) as backend:
        return backend.solve().status is Status.INFEASIBLE


def solve_robust(problem: Problem, *, encoding: str | None = None, solver: str = "highs",
                 options: SolverOptions | None = None, warm_start=None,
                 max_counterexamples: int = MAX_COUNTEREXAMPLES) -> SynthesisResult:
    """Robust synthesis (see the module docstring); ``method="full"`` runs it for a robust problem.

    Returns
    -------
    SynthesisResult
        ``x``, ``u``: the trajectory at the box's midpoint (its cost is ``cost``); ``policy``: the
        policy; ``robust``: the certificate.
    """
    if encoding not in (None, "boolean"):
        raise SpecError("robust synthesis has the Boolean encoding only (its rows get robust counterparts)")
    options = options or SolverOptions()
    dist = problem.disturbance
    assert dist is not None
    tol = problem.robustness_tolerance
    started = time.perf_counter()
    deadline = None if options.time_limit is None else started + options.time_limit
    model, traj, K = build_robust_model(problem)
    encoded = time.perf_counter()
    res = _solve_model(model, solver, options)
    counts = Counts(binaries=model.n_binaries, rows=model.n_rows, columns=model.n_cols,
                    iterations=int(res.iterations or 0), nodes=int(res.nodes or 0))
    adversary_s = 0.0
    counterexamples: list[np.ndarray] = []
    rounds = 1
    note = ""
    cert: AdversaryResult | None = None
    policy: DisturbancePolicy | None = None
    status = res.status
    midpoint_bound: float | None = None
    what = f"{problem.policy} policies"
    if res.status.has_solution and res.x is not None:
        policy = _policy(problem, np.asarray(res.x), traj, K)
        cert = worst_case(problem, policy, solver=solver, time_limit=_left(deadline))
        adversary_s += cert.solve_s
        if not cert.proven:
            return _finish(problem, Status.NOT_FOUND, None, cert, solver, started, encoded, counts, [], 1,
                           adversary_s, "a policy was found but the adversary did not finish (time limit): "
                                        "it is not certified")
        if cert.certifies(problem.rho_d, tol):
            note = (f"{'optimal' if status is Status.OPTIMAL else 'a plan'} among {what} whose disjunction "
                    "choices are fixed for every disturbance")
            if status is Status.OPTIMAL:
                # optimal over the whole class only where a relaxation's bound meets the cost
                cost = float(res.objective) if res.objective is not None else math.inf
                lower = _class_lower_bound(problem, solver, deadline, cost, tol)
                if lower is not None and cost <= lower + tol * max(1.0, abs(lower)):
                    note = (f"optimal among {what}: the cost equals a lower bound for every policy (the optimum "
                            "at the box's midpoint, or of the policy shared by the box's constant corners)")
                else:
                    status = Status.FEASIBLE
                    midpoint_bound = lower
                    note = (f"{note}; not proven cheapest over all {what} (a proven lower bound over the class: "
                            f"{'none' if lower is None else f'{lower:.6g}'})")
        else:
            counterexamples.append(_counterexample(cert, problem.rho_d, tol))
            note = (f"the robust MILP's policy was not certified (worst robustness {cert.worst_robustness:.6g}, "
                    f"bounds margin {cert.bounds_margin:.3g})")
    elif res.status is Status.INFEASIBLE:
        if _midpoint_infeasible(problem, solver, deadline):
            return _finish(problem, Status.INFEASIBLE, None, None, solver, started, encoded, counts, [], 1, 0.0,
                           "the problem at the disturbance box's midpoint (w_k = c at every step, a disturbance of "
                           "the box) is infeasible: no policy can meet it")
        # the fixed choices may lose every plan: start from the constant corners of the box
        counterexamples.extend(_corner_scenarios(problem))
        note = f"no {problem.policy} policy with disjunction choices fixed for every disturbance"
    else:
        return _finish(problem, Status.NOT_FOUND if res.status is not Status.TIME_LIMIT else res.status, None,
                       None, solver, started, encoded, counts, [], 1, 0.0,
                       f"the robust MILP was not solved ({res.status.value}" + (f": {res.message})" if res.message else ")"))
    while counterexamples and not (cert is not None and cert.certifies(problem.rho_d, tol)):
        if len(counterexamples) > max_counterexamples or (deadline is not None and time.perf_counter() >= deadline):
            why = "counterexample limit" if len(counterexamples) > max_counterexamples else "time limit"
            return _finish(problem, Status.NOT_FOUND, None, cert, solver, started, encoded, counts,
                           counterexamples, rounds, adversary_s,
                           f"{note}; counterexample-guided synthesis stopped at its {why} "
                           f"({len(counterexamples)} counterexamples, limit {max_counterexamples}) without a "
                           "certified policy")
        smodel, straj, sK = build_scenario_model(problem, counterexamples)
        sres = _solve_model(smodel, solver, replace(options, time_limit=_left(deadline)))
        rounds += 1
        counts = Counts(binaries=smodel.n_binaries, rows=smodel.n_rows, columns=smodel.n_cols,
                        iterations=counts.iterations + int(sres.iterations or 0),
                        nodes=counts.nodes + int(sres.nodes or 0))
        if sres.status is Status.INFEASIBLE:
            single = next((w for w in counterexamples if _no_input_sequence(problem, w, solver, deadline)), None)
            if single is not None:
                why = ("no input sequence at all meets the formula and the bounds under the disturbance sequence "
                       f"w = {np.round(single, 4).tolist()} (in the box): no causal policy can")
            else:
                why = (f"no {problem.policy} policy meets the formula and the bounds for all of the "
                       f"{len(counterexamples)} disturbance sequences found (all in the box)")
            return _finish(problem, Status.INFEASIBLE, None, cert, solver, started, encoded, counts,
                           counterexamples, rounds, adversary_s, f"{note}; {why}")
        if not sres.status.has_solution or sres.x is None:
            return _finish(problem, Status.NOT_FOUND, None, cert, solver, started, encoded, counts,
                           counterexamples, rounds, adversary_s,
                           f"{note}; a scenario MILP was not solved ({sres.status.value})")
        policy = _policy(problem, np.asarray(sres.x), straj, sK)
        cert = worst_case(problem, policy, solver=solver, time_limit=_left(deadline))
        adversary_s += cert.solve_s
        status = sres.status
        if not cert.proven:
            return _finish(problem, Status.NOT_FOUND, None, cert, solver, started, encoded, counts, counterexamples,
                           rounds, adversary_s, f"{note}; a scenario policy was found but the adversary did not "
                                                "finish (time limit): it is not certified")
        if cert.certifies(problem.rho_d, tol):
            note = (f"{note}; counterexample-guided synthesis: {'optimal' if status is Status.OPTIMAL else 'a plan'} "
                    f"among {what} after {len(counterexamples)} counterexamples (the scenario MILP relaxes the "
                    "robust problem)")
            break
        counterexamples.append(_counterexample(cert, problem.rho_d, tol))
    assert cert is not None and policy is not None
    if not cert.certifies(problem.rho_d, tol):  # only the first policy can get here (no counterexample to try)
        return _finish(problem, Status.NOT_FOUND, None, cert, solver, started, encoded, counts,
                       counterexamples, rounds, adversary_s, note)
    final = Status.OPTIMAL if status is Status.OPTIMAL else Status.FEASIBLE
    within = " (within the tolerance)" if cert.worst_robustness < problem.rho_d else ""
    out = _finish(problem, final, policy, cert, solver, started, encoded, counts, counterexamples,
                  rounds, adversary_s, f"{note}; certified: the worst robustness over the box is "
                                       f"{cert.worst_robustness:.6g} >= rho_d = {problem.rho_d:g}{within}")
    return replace(out, bound=midpoint_bound) if midpoint_bound is not None and not counterexamples else out


def _finish(problem: Problem, status: Status, policy: DisturbancePolicy | None, cert: AdversaryResult | None,
            solver: str, started: float, encoded: float, counts: Counts, counterexamples: list, rounds: int,
            adversary_s: float, message: str) -> SynthesisResult:
    """The verified result: the midpoint trajectory of ``policy`` checked by the monitor, and the report."""
    dist = problem.disturbance
    assert dist is not None
    x = u = None
    if policy is not None:
        N = problem.horizon_steps
        sysm = cast(LinearSystem, problem.system)
        x, u = policy.simulate(np.asarray(sysm.A, float), np.asarray(sysm.B, float), dist.matrix, problem.x0,
                               dist.nominal_sequence(N, history_steps(problem)))
    report = None
    if cert is not None:
        report = RobustReport(
            worst_robustness=cert.worst_robustness, worst_disturbance=cert.worst_disturbance,
            worst_sampled=cert.worst_sampled, certified=cert.certifies(problem.rho_d, problem.robustness_tolerance),
            counterexamples=tuple(np.asarray(w) for w in counterexamples), policy=problem.policy,
            bounds_margin=cert.bounds_margin, rounds=rounds, adversary_s=adversary_s)
    now = time.perf_counter()
    timings = Timings(encode_s=encoded - started, solve_s=now - encoded, total_s=now - started)
    fields: dict[str, Any] = dict(timings=timings, counts=counts, policy=policy, robust=report,
                  extra_stats={"adversary_s": adversary_s, "rounds": float(rounds)})
    if policy is None:
        # not verified_result's cheap causes: they judge the problem at w = 0, which need not lie in the box
        return SynthesisResult(status=status, method="full", solver=solver, encoding="boolean",
                               horizon_steps=problem.horizon_steps, dt=problem.dt, rho_d=problem.rho_d,
                               name=problem.name, objective=problem.objective.kind, team=problem.team,
                               message=message, **fields)
    return verified_result(problem, status, x, u, method="full", solver=solver, encoding="boolean",
                           message=message, **fields)
