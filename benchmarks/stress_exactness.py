"""Stress test of the exactness claims: random small instances, every method, an independent brute force.

For each seeded random instance (1-D or 2-D double integrator, N = 4..14, random boxes, start and
formula over G, F, U, R, &, |, !, ->, linear atoms, nesting depth <= 3, rho_d in {0, 0.1, 0.3}):

1. ``full`` boolean and ``full`` robustness agree on status and optimal cost;
2. ``bnb`` agrees with them;
3. ``critical`` agrees on G/& formulas (Theorem 1); elsewhere its cost is >= the optimum;
4. on small instances an independent brute force agrees: the formula (this script's own tree, not
   the package's AST) is expanded into its DNF over half-space literals at steps (a safe box is a
   conjunction of faces shrunk by rho_d, a negated box a disjunction of its faces bloated by
   rho_d, a linear atom a.y <= c - rho_d), and one scipy ``linprog`` LP per term gives the
   optimum as the least term cost (exact: the formula is monotone in its literals);
5. every returned trajectory has robustness >= rho_d - 1e-6 by this script's own robustness
   recursion (also compared with the package monitor), and a consistent status.

With ``--continuous-time`` every problem asks for ``rho_d`` over dense time (``mtlmilp.continuous``):
(1)-(3) then compare the methods on the strengthened formula; (4) the brute force of the *sampled*
problem must not be dearer than the continuous optimum (the strengthening only removes plans);
(5) every returned plan is re-sampled independently, with the double integrator's closed form
``p(t) = p_k + v_k tau + u_k tau^2 / 2`` at ``FINE`` points per step, and this script's own
robustness recursion on that fine grid (windows scaled to it) must be ``>= rho_d - 1e-6``.

Run::

    python benchmarks/stress_exactness.py --count 400 --seed 0 --time-limit 10
    python benchmarks/stress_exactness.py --count 150 --continuous-time --budget 300
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import sys
import time
from collections import Counter
from dataclasses import dataclass

import numpy as np
from scipy.optimize import linprog

import mtlmilp
from mtlmilp import Polytope, Problem, Status
from mtlmilp.solvers.critical import in_theorem1_fragment
from mtlmilp.systems import double_integrator

REL, ABS = 1e-6, 1e-7
ROB_TOL = 1e-6
ABS_GAP = 1e-6  # HiGHS's default mip_abs_gap: a MILP optimum may be this much above the true one
EXACT = ("full_boolean", "full_robustness", "bnb")
FINE = 16  # points per sample interval of the independent dense re-sampling (--continuous-time)


# --- formulas: own tree ----------------------------------------------------------------------
# ("reg", name) ("lin", coeffs, c, strict) ("const", bool) ("not", f) ("and", f, g) ("or", f, g)
# ("imp", f, g) ("G"|"F", lo, hi, f) ("U"|"R", lo, hi, l, r); lo, hi in steps, hi None = unbounded.


def fmt_num(v: float) -> str:
    return repr(float(v)) if not float(v).is_integer() else str(int(v))


def to_text(f, dt: float) -> str:
    kind = f[0]
    if kind == "reg":
        return f[1]
    if kind == "const":
        return "true" if f[1] else "false"
    if kind == "lin":
        coeffs, c, strict = f[1], f[2], f[3]
        names = ("x", "y")
        parts = []
        for n, a in zip(names, coeffs):
            if a == 0:
                continue
            sign = "-" if a < 0 else "+"
            mag = abs(a)
            t = n if mag == 1 else f"{fmt_num(mag)}*{n}"
            parts.append((sign, t))
        s = ("-" if parts[0][0] == "-" else "") + parts[0][1]
        for sign, t in parts[1:]:
            s += f" {sign} {t}"
        return f"({s} {'<' if strict else '<='} {fmt_num(c)})"
    if kind == "not":
        return f"!({to_text(f[1], dt)})"
    if kind in ("and", "or", "imp"):
        op = {"and": "&", "or": "|", "imp": "->"}[kind]
        return f"(({to_text(f[1], dt)}) {op} ({to_text(f[2], dt)}))"

    def iv(lo, hi):
        if hi is None:
            return "" if lo == 0 else f"[{fmt_num(lo * dt)},inf]"
        return f"[{fmt_num(lo * dt)},{fmt_num(hi * dt)}]"

    if kind in ("G", "F"):
        return f"({kind}{iv(f[1], f[2])} ({to_text(f[3], dt)}))"
    if kind in ("U", "R"):
        return f"(({to_text(f[3], dt)}) {kind}{iv(f[1], f[2])} ({to_text(f[4], dt)}))"
    raise TypeError(kind)


def win(k, lo, hi, N):
    end = N if hi is None else min(k + hi, N)
    return range(k + lo, end + 1)


def is_g_and(f, neg=False) -> bool:
    """True when the NNF of f uses only atoms, & and G (own check)."""
    kind = f[0]
    if kind in ("reg", "lin", "const"):
        return True
    if kind == "not":
        return is_g_and(f[1], not neg)
    if kind == "and":
        return not neg and is_g_and(f[1], neg) and is_g_and(f[2], neg)
    if kind == "or":
        return neg and is_g_and(f[1], neg) and is_g_and(f[2], neg)
    if kind == "imp":
        return neg and is_g_and(f[1], False) and is_g_and(f[2], True)
    if kind == "G":
        return not neg and is_g_and(f[3], neg)
    if kind == "F":
        return neg and is_g_and(f[3], neg)
    return False


# --- own robustness (margin semantics, conventions.md's table) -------------------------------


class Rob:
    def __init__(self, boxes, Y):
        self.boxes, self.Y, self.T = boxes, Y, Y.shape[0]
        self.memo = {}

    def __call__(self, f, k):
        key = (id(f), k)
        if key not in self.memo:
            self.memo[key] = self._r(f, k)
        return self.memo[key]

    def _r(self, f, k):
        kind, T, Y = f[0], self.T, self.Y
        if kind == "const":
            return math.inf if f[1] else -math.inf
        if kind == "reg":
            lo, hi = self.boxes[f[1]]
            y = Y[k]
            return float(min(np.min(hi - y), np.min(y - lo)))
        if kind == "lin":
            return float(f[2] - np.dot(f[1], Y[k]))
        if kind == "not":
            return -self(f[1], k)
        if kind == "and":
            return min(self(f[1], k), self(f[2], k))
        if kind == "or":
            return max(self(f[1], k), self(f[2], k))
        if kind == "imp":
            return max(-self(f[1], k), self(f[2], k))
        lo, hi = f[1], f[2]
        W = win(k, lo, hi, T - 1)
        if kind == "G":
            return min((self(f[3], j) for j in W), default=math.inf)
        if kind == "F":
            return max((self(f[3], j) for j in W), default=-math.inf)
        if kind == "U":
            best = -math.inf
            for j in W:
                v = min([self(f[4], j)] + [self(f[3], i) for i in range(k, j)])
                best = max(best, v)
            return best
        if kind == "R":  # -( !l U !r )
            best = math.inf
            for j in W:
                v = max([self(f[4], j)] + [self(f[3], i) for i in range(k, j)])
                best = min(best, v)
            return best
        raise TypeError(kind)


# --- own brute force: DNF over half-space literals, one LP per term ------------------------


class TooBig(Exception):
    pass


def _absorb(terms):
    terms = sorted(set(terms), key=len)
    out = []
    for t in terms:
        if not any(s <= t for s in out):
            out.append(t)
    return out


class DNF:
    """Terms of the DNF of ``rho(f, 0) >= rho_d``: frozensets of literals (coeffs, step, rhs): coeffs.y_k <= rhs."""

    def __init__(self, boxes, N, dim, rho, cap):
        self.boxes, self.N, self.dim, self.rho, self.cap = boxes, N, dim, rho, cap
        self.memo = {}

    def lit(self, a, k, rhs):
        return (tuple(float(v) for v in a), k, float(rhs))

    def AND(self, lists):
        acc = [frozenset()]
        for terms in lists:
            if not terms:
                return []
            if len(acc) * len(terms) > self.cap * 4:
                raise TooBig
            new = [s | t for s in acc for t in terms]
            acc = _absorb(new)
            if len(acc) > self.cap:
                raise TooBig
        return acc

    def OR(self, lists):
        acc = []
        for terms in lists:
            acc.extend(terms)
        acc = _absorb(acc)
        if len(acc) > self.cap:
            raise TooBig
        return acc

    def __call__(self, f, k, neg=False):
        key = (id(f), k, neg)
        if key not in self.memo:
            self.memo[key] = self._t(f, k, neg)
        return self.memo[key]

    def _t(self, f, k, neg):
        kind, N, rho, dim = f[0], self.N, self.rho, self.dim
        if kind == "const":
            return [frozenset()] if (f[1] != neg) else []
        if kind == "reg":
            lo, hi = self.boxes[f[1]]
            faces = []
            for i in range(dim):
                e = np.zeros(dim)
                e[i] = 1.0
                faces.append((e, hi[i]))
                faces.append((-e, -lo[i]))
            if not neg:  # every face: a.y <= b - rho
                return [frozenset(self.lit(a, k, b - rho) for a, b in faces)]
            # some face: a.y >= b + rho  <=>  -a.y <= -b - rho
            return _absorb([frozenset([self.lit(-a, k, -b - rho)]) for a, b in faces])
        if kind == "lin":
            a, c = np.asarray(f[1], float), f[2]
            if not neg:
                return [frozenset([self.lit(a, k, c - rho)])]
            return [frozenset([self.lit(-a, k, -c - rho)])]
        if kind == "not":
            return self(f[1], k, not neg)
        if kind in ("and", "or"):
            parts = [self(f[1], k, neg), self(f[2], k, neg)]
            return self.AND(parts) if (kind == "and") != neg else self.OR(parts)
        if kind == "imp":  # !l | r
            parts = [self(f[1], k, not neg), self(f[2], k, neg)]
            return self.OR(parts) if not neg else self.AND(parts)
        lo, hi = f[1], f[2]
        W = win(k, lo, hi, N)
        if kind in ("G", "F"):
            parts = [self(f[3], j, neg) for j in W]
            return self.AND(parts) if (kind == "G") != neg else self.OR(parts)
        if kind in ("U", "R"):
            l, r = f[3], f[4]
            until = (kind == "U") != neg  # U, or !R = !l U !r (operands negated via neg)
            if until:
                # OR_j ( r(j) & AND_{i in [k,j)} l(i) )
                return self.OR([self.AND([self(r, j, neg)] + [self(l, i, neg) for i in range(k, j)]) for j in W])
            # release: AND_j ( r(j) | OR_{i in [k,j)} l(i) )
            return self.AND([self.OR([self(r, j, neg)] + [self(l, i, neg) for i in range(k, j)]) for j in W])
        raise TypeError(kind)


def brute_force(inst, cap=1500):
    """Optimal cost (None if infeasible) by one LP per DNF term; raises TooBig."""
    N, dim, dt = inst.N, inst.dim, inst.dt
    terms = DNF(inst.boxes, N, dim, inst.rho_d, cap)(inst.tree, 0)
    if not terms:
        return None, 0
    I, Z = np.eye(dim), np.zeros((dim, dim))
    A = np.block([[I, dt * I], [Z, I]])
    B = np.vstack([dt * dt / 2 * I, dt * I])
    n, m = 2 * dim, dim
    # x_k = A^k x0 + sum_j A^{k-1-j} B u_j : affine in u (N*m); variables [u (N*m), s (N*m)]
    nv = 2 * N * m
    Phi = [np.zeros((n, N * m))]
    free = [inst.x0.copy()]
    for k in range(N):
        P = A @ Phi[-1]
        P[:, k * m:(k + 1) * m] += B
        Phi.append(P)
        free.append(A @ free[-1])
    rows, rhs = [], []

    def add(coef_u, b):
        row = np.zeros(nv)
        row[: N * m] = coef_u
        rows.append(row)
        rhs.append(b)

    xlo = np.concatenate([np.full(dim, 0.0), np.full(dim, -2.0)])
    xhi = np.concatenate([np.full(dim, 10.0), np.full(dim, 2.0)])
    for k in range(1, N + 1):
        for i in range(n):
            add(Phi[k][i], xhi[i] - free[k][i])
            add(-Phi[k][i], -(xlo[i] - free[k][i]))
    for j in range(N * m):  # |u| <= s
        r1 = np.zeros(nv); r1[j] = 1; r1[N * m + j] = -1
        r2 = np.zeros(nv); r2[j] = -1; r2[N * m + j] = -1
        rows += [r1, r2]; rhs += [0.0, 0.0]
    base_A, base_b = np.array(rows), np.array(rhs)
    cost = np.concatenate([np.zeros(N * m), np.ones(N * m)])
    bounds = [(-1, 1)] * (N * m) + [(0, 1)] * (N * m)
    best = None
    for t in terms:
        extra_A, extra_b = [], []
        for a, k, b in t:
            a = np.asarray(a)
            row = np.zeros(nv)
            row[: N * m] = a @ Phi[k][:dim]
            extra_A.append(row)
            extra_b.append(b - a @ free[k][:dim])
        Aub = np.vstack([base_A, np.array(extra_A)]) if extra_A else base_A
        bub = np.concatenate([base_b, extra_b]) if extra_b else base_b
        res = linprog(cost, A_ub=Aub, b_ub=bub, bounds=bounds, method="highs")
        if res.status == 0 and (best is None or res.fun < best):
            best = float(res.fun)
    return best, len(terms)


# --- random instances ------------------------------------------------------------------------


@dataclass
class Instance:
    seed: int
    dim: int
    dt: float
    N: int
    x0: np.ndarray
    boxes: dict
    tree: tuple
    rho_d: float
    continuous: bool = False

    @property
    def text(self):
        return to_text(self.tree, self.dt)

    def problem(self):
        sysm = double_integrator(self.dim, self.dt, position_bounds=(0, 10), velocity_bounds=(-2, 2),
                                 input_bounds=(-1, 1))
        regions = {k: Polytope.box(lo, hi) for k, (lo, hi) in self.boxes.items()}
        return Problem.create(sysm, self.x0, self.text, regions, rho_d=self.rho_d, horizon=self.N * self.dt,
                              continuous_time=self.continuous)

    def describe(self):
        return {"seed": self.seed, "dim": self.dim, "dt": self.dt, "N": self.N, "x0": self.x0.tolist(),
                "boxes": {k: [lo.tolist(), hi.tolist()] for k, (lo, hi) in self.boxes.items()},
                "formula": self.text, "rho_d": self.rho_d, "continuous_time": self.continuous}


def scale_tree(f, M):
    """The same formula with every window in steps of dt / M."""
    kind = f[0]
    if kind in ("G", "F"):
        return (kind, f[1] * M, None if f[2] is None else f[2] * M, scale_tree(f[3], M))
    if kind in ("U", "R"):
        return (kind, f[1] * M, None if f[2] is None else f[2] * M, scale_tree(f[3], M), scale_tree(f[4], M))
    if kind in ("not",):
        return (kind, scale_tree(f[1], M))
    if kind in ("and", "or", "imp"):
        return (kind, scale_tree(f[1], M), scale_tree(f[2], M))
    return f


def fine_positions(x, u, dim, dt, M=FINE):
    """The double integrator's true positions at M points per step, by its closed form (not expm)."""
    out = []
    for k in range(u.shape[0]):
        p, v = x[k, :dim], x[k, dim:2 * dim]
        for i in range(M):
            tau = i * dt / M
            out.append(p + v * tau + 0.5 * u[k] * tau * tau)
    out.append(x[-1, :dim])
    return np.array(out)


def random_tree(rng, names, dim, budget, depth, leaf=0.25):
    """A random formula with horizon <= budget steps and nesting depth <= depth."""
    if depth == 0 or rng.random() < leaf:
        r = rng.random()
        if r < 0.6:
            return ("reg", str(rng.choice(names)))
        if r < 0.97:
            if dim == 1 or rng.random() < 0.5:
                i = int(rng.integers(dim))
                coeffs = [0.0] * dim
                coeffs[i] = float(rng.choice([1.0, -1.0]))
            else:
                coeffs = [1.0, float(rng.choice([1.0, -1.0, 2.0]))]
            c = float(np.round(np.dot(coeffs, rng.uniform(0, 10, size=dim))))
            return ("lin", tuple(coeffs), c, bool(rng.random() < 0.2))
        return ("const", bool(rng.random() < 0.5))
    ops = ["not", "and", "or", "imp", "G", "F", "U", "R"]
    w = np.array([1, 2, 2, 1, 3, 3, 2, 1.5])
    op = str(rng.choice(ops, p=w / w.sum()))
    if op == "not":
        return ("not", random_tree(rng, names, dim, budget, depth - 1, leaf))
    if op in ("and", "or", "imp"):
        left = random_tree(rng, names, dim, budget, depth - 1, leaf)
        right = left if rng.random() < 0.1 else random_tree(rng, names, dim, budget, depth - 1, leaf)
        return (op, left, right)
    if rng.random() < 0.1:  # unbounded: runs to the horizon; children get no budget
        lo = int(rng.integers(0, budget // 2 + 1)) if rng.random() < 0.3 else 0
        hi = None
        sub = budget - lo  # windows below are cut at the horizon
    else:
        hi = int(rng.integers(0, budget + 1))
        lo = int(rng.integers(0, hi + 1)) if rng.random() < 0.6 else 0
        sub = budget - hi
    if op in ("G", "F"):
        return (op, lo, hi, random_tree(rng, names, dim, sub, depth - 1, leaf))
    left = random_tree(rng, names, dim, sub, depth - 1, leaf)
    right = left if rng.random() < 0.1 else random_tree(rng, names, dim, sub, depth - 1, leaf)
    return (op, lo, hi, left, right)


def random_box(rng, dim):
    lo = rng.uniform(0, 8.5, size=dim)
    size = rng.uniform(0.3, 4.0, size=dim)
    hi = np.minimum(lo + size, 10.0)
    if rng.random() < 0.15:  # on the edge of (or past) the position bounds
        i = int(rng.integers(dim))
        if rng.random() < 0.5:
            lo[i] = float(rng.choice([0.0, -1.0]))
        else:
            hi[i] = float(rng.choice([10.0, 11.0]))
    return np.round(lo, 2), np.round(hi, 2)


def random_instance(seed, tiny=False, hard=False):
    rng = np.random.default_rng(seed)
    dim = 1 if tiny else int(rng.choice([1, 2]))
    dt = float(rng.choice([0.5, 1.0]))
    N = int(rng.integers(4, 6)) if tiny else int(rng.integers(4, 15))
    nreg = int(rng.integers(2, 5)) if hard else int(rng.integers(1, 4))
    names = [f"r{i}" for i in range(nreg)]
    boxes = {n: random_box(rng, dim) for n in names}
    pos = np.round(rng.uniform(0, 10, size=dim), 2)
    vel = np.round(rng.uniform(-1, 1, size=dim), 2) if rng.random() < 0.5 else np.zeros(dim)
    x0 = np.concatenate([pos, vel])
    depth = 3 if hard else int(rng.integers(1, 4))
    tree = random_tree(rng, names, dim, N, depth, 0.1 if hard else 0.25)
    rho = float(rng.choice([0.0, 0.1, 0.3]))
    return Instance(seed, dim, dt, N, x0, boxes, tree, rho)


# --- checks ----------------------------------------------------------------------------------


def close(a, b):
    return abs(a - b) <= max(REL * max(abs(a), abs(b)), ABS)


#: bnb's options for every instance (``--bnb-relaxation``, ``--bnb-branching``, ``--bnb-node-selection``).
BNB_OPTIONS: dict = {}


def run_methods(problem, time_limit):
    out = {}
    for key, method, enc in (("full_boolean", "full", "boolean"), ("full_robustness", "full", "robustness"),
                             ("bnb", "bnb", "boolean"), ("critical", "critical", "boolean")):
        t0 = time.perf_counter()
        try:
            r = mtlmilp.solve(problem, method=method, encoding=enc, time_limit=time_limit, mip_gap=1e-9,
                              **(BNB_OPTIONS if method == "bnb" else {}))
        except Exception as exc:  # noqa: BLE001
            out[key] = ("exception", repr(exc), None)
            continue
        out[key] = (r, None, time.perf_counter() - t0)
    return out


def check_instance(inst, time_limit=10.0, brute=None, brute_cap=1500):
    """Return (category, list of discrepancy strings, info)."""
    problems = []
    try:
        problem = inst.problem()
    except mtlmilp.MtlMilpError as exc:
        return "invalid", [], {"error": str(exc)}
    res = run_methods(problem, time_limit)
    for key, (r, err, _) in res.items():
        if r == "exception":
            problems.append(f"{key} raised {err}")
    if problems:
        return "discrepancy", problems, {}
    exact = {k: res[k][0] for k in EXACT}
    slow = sorted(k for k, r in exact.items() if r.status in (Status.TIME_LIMIT, Status.FEASIBLE))
    if slow:
        return "timeout", [], {"timed_out": slow}
    # (5) statuses and robustness of every returned solution, by the own recursion
    for key, (r, _, _) in res.items():
        if r.status is Status.ERROR:
            problems.append(f"{key}: status error: {r.message}")
            continue
        if r.status.has_solution and inst.continuous:
            dense = Rob(inst.boxes, fine_positions(r.x, r.u, inst.dim, inst.dt))(scale_tree(inst.tree, FINE), 0)
            if dense < inst.rho_d - ROB_TOL:
                problems.append(f"{key}: own fine-grid robustness {dense:.9g} < rho_d {inst.rho_d}")
            if r.robustness_continuous > dense + 1e-9:
                problems.append(f"{key}: robustness_continuous {r.robustness_continuous!r} above the fine grid's {dense!r}")
        if r.status.has_solution:
            mine = Rob(inst.boxes, r.y)(inst.tree, 0)
            if mine < inst.rho_d - ROB_TOL:
                problems.append(f"{key}: own robustness {mine:.9g} < rho_d {inst.rho_d}")
            if not (abs(mine - r.robustness) <= 1e-7 * max(1, abs(mine)) or mine == r.robustness):
                problems.append(f"{key}: monitor robustness {r.robustness!r} != own {mine!r}")
    ref = exact["full_boolean"]
    opt = ref.cost if ref.status is Status.OPTIMAL else None
    tolerance_notes = []

    def leak(cheap, dear):
        # A cheaper solution that is below rho_d (accepted by the verifier's 1e-6) and close in cost:
        # the solver's feasibility tolerance (big-M rows: M * integrality tolerance), not a wrong optimum.
        return cheap.robustness < inst.rho_d - 1e-9 and abs(cheap.cost - dear.cost) <= 1e-4 * max(1.0, abs(dear.cost))

    for key in ("full_robustness", "bnb"):
        r = exact[key]
        if r.status is Status.ERROR:
            continue
        if (r.status is Status.OPTIMAL) != (opt is not None):
            problems.append(f"{key}: status {r.status} vs full_boolean {ref.status}")
        elif opt is not None and not close(r.cost, opt):
            cheap, dear = (r, ref) if r.cost < opt else (ref, r)
            if abs(r.cost - opt) <= ABS_GAP and dear.method == "full":
                tolerance_notes.append(f"{dear.method}/{dear.encoding} cost {dear.cost!r} above {cheap.method}/"
                                       f"{cheap.encoding} {cheap.cost!r}: within HiGHS's mip_abs_gap (1e-6)")
            elif leak(cheap, dear):
                tolerance_notes.append(f"{cheap.method}/{cheap.encoding} cost {cheap.cost!r} (robustness "
                                       f"{cheap.robustness!r}) below {dear.method}/{dear.encoding} {dear.cost!r}")
            else:
                problems.append(f"{key}: cost {r.cost!r} vs full_boolean {opt!r}")
    # the reference optimum for the brute force and critical: bnb's (no big-M rows, no absolute MIP gap)
    if opt is not None:
        dearest = exact["bnb"] if exact["bnb"].status is Status.OPTIMAL else ref
        opt = dearest.cost
    crit = res["critical"][0]
    g_and = in_theorem1_fragment(problem.normal_form) if inst.continuous else is_g_and(inst.tree)
    if not inst.continuous and g_and != in_theorem1_fragment(problem.normal_form):
        problems.append(f"in_theorem1_fragment {not g_and} but own check {g_and}")
    crit_note = None
    if crit.status is not Status.ERROR:
        if g_and and crit.status not in (Status.TIME_LIMIT, Status.NOT_FOUND):
            if (crit.status is Status.OPTIMAL) != (opt is not None):
                problems.append(f"critical (G/&): status {crit.status} vs full_boolean {ref.status}")
            elif opt is not None and not close(crit.cost, opt):
                if crit.cost > opt and crit.cost - opt <= ABS_GAP:
                    tolerance_notes.append(f"critical cost {crit.cost!r} above {opt!r}: within HiGHS's mip_abs_gap")
                elif crit.cost < opt and leak(crit, dearest):
                    tolerance_notes.append(f"critical cost {crit.cost!r} (robustness {crit.robustness!r}) below {opt!r}")
                else:
                    problems.append(f"critical (G/&): cost {crit.cost!r} vs {opt!r}")
        elif not g_and:
            if crit.status is Status.OPTIMAL:
                problems.append("critical reports OPTIMAL outside the G/& fragment")
            if crit.status.has_solution:
                if opt is None:
                    problems.append("critical found a solution where full_boolean says infeasible")
                elif crit.cost < opt - max(REL * abs(opt), ABS) and leak(crit, dearest):
                    tolerance_notes.append(f"critical cost {crit.cost!r} (robustness {crit.robustness!r}) below {opt!r}")
                elif crit.cost < opt - max(REL * abs(opt), ABS):
                    problems.append(f"critical cost {crit.cost!r} below the optimum {opt!r}")
                elif not close(crit.cost, opt):
                    crit_note = "suboptimal"
                else:
                    crit_note = "optimal"
            elif crit.status is Status.INFEASIBLE and opt is not None:
                problems.append(f"critical claims proven infeasibility outside G/&, but the optimum is {opt!r}")
            elif crit.status is Status.NOT_FOUND and opt is not None:
                crit_note = "not-found"  # nothing proven, and rightly so: the problem is feasible
            elif crit.status in (Status.INFEASIBLE, Status.NOT_FOUND):
                crit_note = "infeasible"
            else:
                crit_note = "time_limit"
    info = {"opt": opt, "g_and": g_and, "crit": crit_note, "tolerance": tolerance_notes}
    do_brute = brute if brute is not None else (inst.dim == 1 and inst.N <= 5)
    if do_brute:
        try:
            bf, nterms = brute_force(inst, cap=brute_cap)
            info["brute_terms"] = nterms
            if inst.continuous:  # the sampled optimum: never dearer than the continuous one
                if opt is not None and (bf is None or bf > opt + max(REL * abs(opt), ABS_GAP)):
                    problems.append(f"sampled brute force {bf} above the continuous optimum {opt!r}")
                info["brute"] = bf
            elif (bf is None) != (opt is None):
                problems.append(f"brute force {'infeasible' if bf is None else bf} vs full_boolean {ref.status} {opt}")
            elif bf is not None and not close(bf, opt) and abs(bf - opt) <= ABS_GAP and dearest.method == "full":
                tolerance_notes.append(f"brute force {bf!r} vs {opt!r}: within HiGHS's mip_abs_gap")
            elif bf is not None and not close(bf, opt):
                problems.append(f"brute force cost {bf!r} vs the exact methods' {opt!r}")
            info["brute"] = bf
        except TooBig:
            info["brute"] = "too big"
    return ("discrepancy" if problems else "ok"), problems, info


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--count", type=int, default=200)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--tiny-fraction", type=float, default=0.35, help="share of tiny (1-D, N <= 5) instances")
    ap.add_argument("--time-limit", type=float, default=10.0)
    ap.add_argument("--budget", type=float, default=None, help="stop after this many seconds")
    ap.add_argument("--hard", action="store_true", help="depth 3, fewer early leaves, 2-4 regions")
    ap.add_argument("--brute-all", action="store_true", help="brute force every instance (capped DNF)")
    ap.add_argument("--json", default=None, help="write discrepancies here")
    ap.add_argument("--continuous-time", action="store_true", help="require rho_d over dense time (see above)")
    ap.add_argument("--bnb-relaxation", default=None, help="bnb's relaxation= (default: bnb's own)")
    ap.add_argument("--bnb-branching", default=None, help="bnb's branching= (default: bnb's own)")
    ap.add_argument("--bnb-node-selection", default=None, help="bnb's node_selection= (default: bnb's own)")
    args = ap.parse_args(argv)
    if args.bnb_relaxation is not None:
        BNB_OPTIONS["relaxation"] = args.bnb_relaxation
    if args.bnb_branching is not None:
        BNB_OPTIONS["branching"] = args.bnb_branching
    if args.bnb_node_selection is not None:
        BNB_OPTIONS["node_selection"] = args.bnb_node_selection
    t0 = time.perf_counter()
    cats = Counter()
    detail = Counter()
    found = []
    for n in range(args.count):
        if args.budget is not None and time.perf_counter() - t0 > args.budget:
            break
        seed = args.seed + n
        tiny = (n % 100) < args.tiny_fraction * 100
        inst = random_instance(seed, tiny=tiny, hard=args.hard)
        inst.continuous = args.continuous_time
        cat, probs, info = check_instance(inst, args.time_limit, brute=True if args.brute_all else None)
        cats[cat] += 1
        if cat == "timeout":
            print(f"[seed {seed}] timeout: {', '.join(map(str, info['timed_out']))} hit the {args.time_limit:g} s limit",
                  flush=True)
        if cat in ("ok", "discrepancy"):
            detail["tiny" if tiny else "small"] += 1
            detail["feasible" if info.get("opt") is not None else "infeasible"] += 1
            detail["G/&" if info.get("g_and") else "general"] += 1
            if info.get("crit"):
                detail[f"critical {info['crit']}"] += 1
            b = info.get("brute")
            if b == "too big":
                detail["brute too big"] += 1
            elif "brute" in info:
                detail["brute checked"] += 1
        for note in info.get("tolerance", ()):
            detail["tolerance leak"] += 1
            print(f"[seed {seed}] tolerance: {note}", flush=True)
        if probs:
            found.append({"instance": inst.describe(), "problems": probs})
            print(f"[seed {seed}] DISCREPANCY {inst.text!r} N={inst.N} dim={inst.dim} rho={inst.rho_d}", flush=True)
            for p in probs:
                print("    " + p, flush=True)
    print(f"{sum(cats.values())} instances in {time.perf_counter() - t0:.0f} s: {dict(cats)}")
    print("checked:", dict(detail))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(found, fh, indent=1)
    return 1 if found else 0


if __name__ == "__main__":
    sys.exit(main())
