"""The exact adversary of a disturbance-feedback policy: the certificate of robust synthesis.

Given a policy ``u_k = v_k + sum_{j<k} K_kj w_j`` (:class:`~mtlmilp.systems.disturbance.DisturbancePolicy`),
the outputs are affine in the disturbances,

.. math::

    y_k(w) = \\bar y_k + \\sum_{j<k} C P_{kj} (w_j - c), \\qquad P_{j+1,j} = E, \\;
    P_{k+1,j} = A P_{kj} + B K_{kj},

(``ybar`` the trajectory at the box's midpoint ``c``).  :func:`worst_case` minimises the formula's
robustness over the box with BluSTL's robustness encoding (:mod:`mtlmilp.encoding.robust`), which
encodes every min and max exactly, over the output columns ``y_k(w)``: the MILP's proven lower bound
is the least robustness any disturbance in the box can cause, and its minimiser the disturbance that
causes it.  The state and input bounds are affine in ``w``: their worst case is a vertex, computed in
closed form.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import cast

import numpy as np

from ..encoding.counterpart import history_steps
from ..encoding.model import MilpBuilder
from ..encoding.robust import RobustnessEncoder
from ..problem import Problem
from ..status import Status
from ..systems.disturbance import DisturbancePolicy
from ..systems.linear import LinearSystem
from .backends import SolverOptions, make_backend

__all__ = ["AdversaryResult", "responses", "worst_case", "policy_trajectory"]


@dataclass(frozen=True, eq=False)
class AdversaryResult:
    """What the adversary proved about a policy.

    Attributes
    ----------
    worst_robustness : float
        A proven lower bound on the robustness over every disturbance of the box (``-inf`` when the
        MILP was not solved); equal to the least robustness up to the MIP gap.
    worst_disturbance : numpy.ndarray, shape (N, q)
        The minimiser (in the user's ``w``, not the deviation from the midpoint).
    worst_sampled : float
        The monitor's robustness of the policy's trajectory under ``worst_disturbance``.
    proven : bool
        The MILP was solved to optimality (``worst_robustness`` is a proof).
    bounds_margin : float
        The least slack of the state and input bounds over the box (``< 0``: a bound can be broken).
    bounds_disturbance : numpy.ndarray, shape (N, q), optional
        A vertex disturbance that attains ``bounds_margin`` (``None`` without finite bounds).
    bounds_what : str
        Which bound attains it (``"x[3] <= 2 at step 5"``).
    solve_s : float
        Seconds in the adversary's MILP.
    """

    worst_robustness: float
    worst_disturbance: np.ndarray
    worst_sampled: float
    proven: bool
    bounds_margin: float
    bounds_disturbance: np.ndarray | None
    bounds_what: str
    solve_s: float

    def certifies(self, rho_d: float, tol: float) -> bool:
        """Every disturbance of the box keeps robustness >= rho_d and every bound (proven)."""
        return self.proven and self.worst_robustness >= rho_d - tol and self.bounds_margin >= -tol


def _linear(problem: Problem) -> LinearSystem:
    return cast(LinearSystem, problem.system)


def responses(problem: Problem, policy: DisturbancePolicy) -> tuple[np.ndarray, np.ndarray]:
    """``(P, Ku)``: ``P[k, j]`` (n, q) the state's response at step ``k`` to ``w_j``, ``Ku[k, j]`` (m, q) the input's."""
    sysm = _linear(problem)
    dist = problem.disturbance
    assert dist is not None
    A, B, E = np.asarray(sysm.A, float), np.asarray(sysm.B, float), dist.matrix
    N = problem.horizon_steps
    n, m = B.shape
    q = E.shape[1]
    K = np.zeros((N, N, m, q)) if policy.gains is None else np.asarray(policy.gains, float)
    P = np.zeros((N + 1, N, n, q))
    for j in range(history_steps(problem), N):  # a re-plan's measured past is not uncertain: no response
        P[j + 1, j] = E
        for k in range(j + 1, N):
            P[k + 1, j] = A @ P[k, j] + B @ K[k, j]
    return P, K


def policy_trajectory(problem: Problem, policy: DisturbancePolicy, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(x, u)`` of the problem's system under ``policy`` and the disturbance sequence ``w`` (N, q)."""
    sysm = _linear(problem)
    dist = problem.disturbance
    assert dist is not None
    return policy.simulate(np.asarray(sysm.A, float), np.asarray(sysm.B, float), dist.matrix, problem.x0, w)


def policy_robustness(problem: Problem, policy: DisturbancePolicy, w: np.ndarray) -> float:
    """The monitor's robustness of the policy's trajectory under ``w``."""
    x, _ = policy_trajectory(problem, policy, w)
    return float(problem.monitor().evaluate(problem.outputs(x), witness=False).value)


def _bounds_worst(problem: Problem, xbar, ubar, P, K, r, w_nominal) -> tuple[float, np.ndarray | None, str]:
    """The least slack of the finite state and input bounds over the box, a vertex attaining it, and which.

    A re-plan's past (:func:`history_steps`) is not judged: its inputs are applied and its states measured
    (the controller's fixed disturbance inputs lie outside their bounds ``[0, 0]`` by design)."""
    sysm = problem.system
    best = (math.inf, None, "")
    N = problem.horizon_steps
    first = history_steps(problem)
    for what, nominal, resp, lo, hi, k0 in (("x", xbar, P, sysm.state_lower, sysm.state_upper, first + 1),
                                           ("u", ubar, K, sysm.input_lower, sysm.input_upper, first)):
        lo, hi = np.asarray(lo, float), np.asarray(hi, float)
        for k in range(k0, len(nominal)):
            R = resp[k, :min(k, N)]  # (k, dim, q)
            spread = (np.abs(R) * r[None, None, :]).sum(axis=(0, 2)) if len(R) else np.zeros(len(lo))
            for i in range(len(lo)):
                for sign, bound in ((1.0, hi[i]), (-1.0, lo[i])):
                    if not np.isfinite(bound):
                        continue
                    slack = sign * (bound - nominal[k, i]) - spread[i]
                    if slack < best[0]:
                        d = np.zeros((N, len(r)))
                        if len(R):
                            d[: len(R)] = sign * np.sign(R[:, i, :]) * r[None, :]
                        rel = "<=" if sign > 0 else ">="
                        best = (float(slack), w_nominal + d, f"{what}[{i}] {rel} {bound:g} at step {k}")
    return best


def worst_case(problem: Problem, policy: DisturbancePolicy, *, solver: str = "highs",
               time_limit: float | None = None, bounds_only: bool = False) -> AdversaryResult:
    """Minimise the robustness of ``policy`` over the disturbance box, exactly (see the module docstring).

    ``bounds_only``: the state and input bounds only (the robustness fields are then not proven).
    """
    dist = problem.disturbance
    assert dist is not None
    N = problem.horizon_steps
    c, r = dist.midpoint, dist.radius
    q = dist.n_components
    P, K = responses(problem, policy)
    first = history_steps(problem)
    nominal = dist.nominal_sequence(N, first)  # c ahead; 0 on a re-plan's measured past (in its fixed inputs)
    xbar, ubar = policy_trajectory(problem, policy, nominal)
    C = np.asarray(problem.system.C, float)
    ybar = xbar @ C.T
    p = C.shape[0]
    margin, vertex, what = _bounds_worst(problem, xbar, ubar, P, K, r, nominal)
    if bounds_only:
        w = nominal
        return AdversaryResult(-math.inf, w, math.nan, False, margin, vertex, what, 0.0)

    t0 = time.perf_counter()
    builder = MilpBuilder()
    radius = np.repeat(r[None, :], N, axis=0)
    radius[:first] = 0.0
    d = builder.add_vars(N * q, -radius.reshape(-1), radius.reshape(-1), name="disturbance").reshape(N, q)
    CP = np.einsum("pn,kjnq->kjpq", C, P)  # (N+1, N, p, q)
    spread = np.zeros((N + 1, p))
    for k in range(1, N + 1):
        spread[k] = (np.abs(CP[k, :k]) * r[None, None, :]).sum(axis=(0, 2))
    y_lo, y_hi = ybar - spread - 1e-9, ybar + spread + 1e-9
    y = builder.add_vars((N + 1) * p, y_lo.reshape(-1), y_hi.reshape(-1), name="y").reshape(N + 1, p)
    rows, cols, vals, rhs = [], [], [], []
    row = 0
    for k in range(N + 1):
        for i in range(p):
            rows.append(row)
            cols.append(int(y[k, i]))
            vals.append(1.0)
            for j in range(k):
                for qq in range(q):
                    if CP[k, j, i, qq] != 0 and r[qq] > 0:
                        rows.append(row)
                        cols.append(int(d[j, qq]))
                        vals.append(-CP[k, j, i, qq])
            rhs.append(ybar[k, i])
            row += 1
    builder.add_rows(rows, cols, vals, np.array(rhs), np.array(rhs), name="outputs", n_rows=row)
    enc = RobustnessEncoder(builder, y, y_lo, y_hi, problem.region_schedule, problem.output_names, problem.dt, N)
    root = enc.encode(problem.normal_form, 0)
    enc.sink.flush(builder, "formula")
    if not root.cols:  # the formula's robustness does not depend on the outputs
        value = float(root.const)
        w = nominal
        return AdversaryResult(value, w, policy_robustness(problem, policy, w), True, margin, vertex, what,
                               time.perf_counter() - t0)
    builder.set_cost(np.asarray(root.cols), np.asarray(root.vals))
    model = builder.build()
    options = SolverOptions(time_limit=time_limit, mip_gap=1e-7)
    with make_backend(solver, model, options) as backend:
        res = backend.solve()
    solve_s = time.perf_counter() - t0
    if not res.status.has_solution or res.x is None:
        w = nominal
        return AdversaryResult(-math.inf, w, policy_robustness(problem, policy, w), False, margin, vertex, what,
                               solve_s)
    w = nominal + np.clip(np.asarray(res.x)[d], -radius, radius)
    sampled = policy_robustness(problem, policy, w)
    proven = res.status is Status.OPTIMAL
    if proven:
        bound = res.bound if res.bound is not None and math.isfinite(res.bound) else res.objective
        lower = float(bound) + float(root.const) if bound is not None else sampled
        # the solver's bound less its feasibility tolerance, never above a value some disturbance attains
        worst = min(lower - 1e-7, sampled)
    else:
        worst = (float(res.bound) + float(root.const)) if res.bound is not None else -math.inf
    return AdversaryResult(worst, w, sampled, proven, margin, vertex, what, solve_s)
