"""A brute force for small problems, independent of the package's encoders and solvers: the disjunctive
normal form of the formula over half-space literals ``a.y_k + r <= b``, one LP (scipy) or convex QP (highspy
directly) per term, the best term's value returned.  Exponential in the formula: tiny instances only."""

from __future__ import annotations

import numpy as np
from scipy.optimize import linprog

from mtlmilp.logic import Always, And, Not, Or, Region
from mtlmilp.logic.transform import interval_steps


def _terms(f, k, regions, N, dt):
    """DNF of "f holds at k with margin r": a list of frozensets of literals (a, k, b): a.y_k + r <= b."""
    if isinstance(f, Region):
        P = regions[f.name]
        return [frozenset((tuple(a), k, float(b)) for a, b in zip(P.A, P.b))]
    if isinstance(f, Not):
        P = regions[f.operand.name]
        return [frozenset([(tuple(-a), k, float(-b))]) for a, b in zip(P.A, P.b)]
    if isinstance(f, (And, Or)):
        parts = [_terms(f.left, k, regions, N, dt), _terms(f.right, k, regions, N, dt)]
    else:
        lo, hi = interval_steps(f.interval, dt)
        end = N if hi is None else min(k + hi, N)
        parts = [_terms(f.operand, j, regions, N, dt) for j in range(k + lo, end + 1)]
    if isinstance(f, (And, Always)):
        out = [frozenset()]
        for p in parts:
            out = list({s | t for s in out for t in p})
        return out
    return list({t for p in parts for t in p})


def _dynamics(problem):
    """Equality rows over z = [x_0..x_N, u_0..u_{N-1}]: x_0 = x0, x_{k+1} = A x_k + B u_k; bounds."""
    s = problem.system
    n, m, N = s.n_states, s.n_inputs, problem.horizon_steps
    nz = (N + 1) * n + N * m
    rows, rhs = [], []
    for i in range(n):
        r = np.zeros(nz)
        r[i] = 1.0
        rows.append(r)
        rhs.append(problem.x0[i])
    for k in range(N):
        for i in range(n):
            r = np.zeros(nz)
            r[(k + 1) * n + i] = 1.0
            r[k * n:(k + 1) * n] -= s.A[i]
            r[(N + 1) * n + k * m:(N + 1) * n + (k + 1) * m] -= s.B[i]
            rows.append(r)
            rhs.append(0.0)
    bounds = [(lo, hi) for _ in range(N + 1) for lo, hi in zip(s.state_lower, s.state_upper)]
    bounds += [(lo, hi) for _ in range(N) for lo, hi in zip(s.input_lower, s.input_upper)]
    return np.array(rows), np.array(rhs), bounds, nz


def _literal_row(problem, a, k, nz):
    n = problem.system.n_states
    row = np.zeros(nz)
    row[k * n:(k + 1) * n] = np.asarray(a) @ np.asarray(problem.system.C)
    return row


def brute_max_robustness(problem) -> float | None:
    """max over DNF terms of the LP max r s.t. dynamics, a.y_k + r <= b, r >= rho_d (None: infeasible)."""
    terms = _terms(problem.normal_form, 0, problem.regions, problem.horizon_steps, problem.dt)
    A_eq, b_eq, bounds, nz = _dynamics(problem)
    A_eq = np.hstack([A_eq, np.zeros((A_eq.shape[0], 1))])
    c = np.zeros(nz + 1)
    c[-1] = -1.0
    best = None
    for t in terms:
        A_ub = np.array([np.append(_literal_row(problem, a, k, nz), 1.0) for a, k, b in t])
        b_ub = np.array([b for a, k, b in t])
        res = linprog(c, A_ub=A_ub, b_ub=b_ub, A_eq=A_eq, b_eq=b_eq, bounds=bounds + [(problem.rho_d, None)],
                      method="highs")
        if res.status == 0 and (best is None or -res.fun > best):
            best = -res.fun
    return best


def brute_quadratic(problem) -> float | None:
    """min over DNF terms of the convex QP sum u'Ru s.t. dynamics, a.y_k <= b - rho_d (highspy directly)."""
    import highspy

    terms = _terms(problem.normal_form, 0, problem.regions, problem.horizon_steps, problem.dt)
    A_eq, b_eq, bounds, nz = _dynamics(problem)
    s = problem.system
    n, m, N = s.n_states, s.n_inputs, problem.horizon_steps
    R = np.ones(m) if problem.input_weights is None else problem.input_weights
    hess = np.zeros(nz)
    hess[(N + 1) * n:] = 2.0 * np.tile(R, N)
    best = None
    for t in terms:
        A = np.vstack([A_eq] + [_literal_row(problem, a, k, nz)[None, :] for a, k, b in t])
        lo = np.concatenate([b_eq, np.full(len(t), -np.inf)])
        hi = np.concatenate([b_eq, [b - problem.rho_d for a, k, b in t]])
        h = highspy.Highs()
        h.setOptionValue("output_flag", False)
        h.addVars(nz, np.array([b[0] for b in bounds], float), np.array([b[1] for b in bounds], float))
        for r in range(A.shape[0]):
            idx = np.flatnonzero(A[r])
            h.addRow(lo[r], hi[r], idx.size, idx.astype(np.int32), A[r, idx])
        diag = np.flatnonzero(hess)
        start = np.searchsorted(diag, np.arange(nz + 1)).astype(np.int32)
        h.passHessian(nz, diag.size, 1, start, diag.astype(np.int32), hess[diag])
        h.run()
        if h.getModelStatus() == highspy.HighsModelStatus.kOptimal:
            value = h.getInfo().objective_function_value
            if best is None or value < best:
                best = value
    return best
