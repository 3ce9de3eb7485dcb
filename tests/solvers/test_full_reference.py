"""``method="full"`` against optima known independently of the package.

A library of tiny reference problems (1-D and 2-D double integrators, N of 2-4, a box
or two) whose optimum is known by hand, or by brute force: every assignment of the
disjunctive choices (which face of each bloated unsafe box at each step, which step
for an ``F``, which operand of an ``|``) fixes a convex problem, solved as one LP
with ``scipy.optimize.linprog`` from our own dynamics matrices; the optimum is the
least of them.  Run on both encodings and on every available backend.  Then the
bundled scenarios: both encodings agree, trajectories satisfy the dynamics and the
formula with robustness >= rho_d, and the infeasible one is reported as such.
"""

from __future__ import annotations

import functools
import itertools
from dataclasses import dataclass, field

import numpy as np
import pytest
from scipy.optimize import linprog

import mtlmilp
from mtlmilp import Polytope, Problem, Status
from mtlmilp.errors import SolverError, SolverLicenseError
from mtlmilp.scenarios import load_scenario
from mtlmilp.systems import double_integrator

ENCODINGS = ("boolean", "robustness")
COST_RTOL = 1e-6


# --- the independent oracle -----------------------------------------------------------------

@dataclass(frozen=True)
class Clause:
    """``kind`` is "avoid" (G over ``steps`` of !box), "stay" (G of box), "reach" (F of box), or "any"
    (a disjunction of single-choice "reach"/"stay" clauses in ``parts``)."""

    kind: str
    lo: tuple = ()
    hi: tuple = ()
    steps: tuple = ()
    parts: tuple = ()


@dataclass(frozen=True)
class Reference:
    name: str
    dim: int
    dt: float
    N: int
    x0: tuple
    formula: str
    regions: dict = field(hash=False)
    clauses: tuple = ()
    rho_d: float = 0.0
    pos: tuple = (-10.0, 10.0)
    vel: float = 2.0
    u_max: float = 1.0
    hand: float | None = None  # the optimum worked out by hand (None: brute force only; inf: infeasible)

    def problem(self) -> Problem:
        sysm = double_integrator(self.dim, self.dt, position_bounds=self.pos, velocity_bounds=self.vel,
                                 input_bounds=self.u_max)
        regions = {k: Polytope.box(lo, hi) for k, (lo, hi) in self.regions.items()}
        return Problem.create(sysm, self.x0, self.formula, regions, rho_d=self.rho_d, horizon=self.N * self.dt,
                              name=self.name)


def _options(clause: Clause, rho: float, d: int) -> list[list[list[tuple]]]:
    """Factors of the choice: a list of factors, each a list of options, each a list of (step, a, c): a.p_k <= c."""
    lo, hi = np.asarray(clause.lo, float), np.asarray(clause.hi, float)
    eye = np.eye(d)

    def inside(k, r):
        return [(k, eye[i], hi[i] - r) for i in range(d)] + [(k, -eye[i], -(lo[i] + r)) for i in range(d)]

    if clause.kind == "avoid":  # one factor per step: leave the bloated box through one of its faces
        return [[[(k, -eye[i], -(hi[i] + rho))] for i in range(d)] + [[(k, eye[i], lo[i] - rho)] for i in range(d)]
                for k in clause.steps]
    if clause.kind == "stay":
        return [[[c for k in clause.steps for c in inside(k, rho)]]]
    if clause.kind == "reach":
        return [[inside(k, rho) for k in clause.steps]]
    if clause.kind == "any":
        opts = []
        for part in clause.parts:
            (factor,) = _options(part, rho, d)
            opts += factor
        return [opts]
    raise ValueError(clause.kind)


def brute_force(ref: Reference) -> tuple[float, int]:
    """Least cost over every assignment of the disjunctive choices (inf when none is feasible), and the LP count."""
    d, N, dt = ref.dim, ref.N, ref.dt
    # our own ZOH double integrator: x = (p, v), p+ = p + dt v + dt^2/2 u, v+ = v + dt u
    I = np.eye(d)
    A = np.block([[I, dt * I], [np.zeros((d, d)), I]])
    B = np.vstack([0.5 * dt**2 * I, dt * I])
    n, m = 2 * d, d
    x0 = np.asarray(ref.x0, float)
    Phi = [np.linalg.matrix_power(A, k) for k in range(N + 1)]
    Gam = np.zeros((N + 1, n, N * m))  # x_k = Phi_k x0 + Gam_k u
    for k in range(1, N + 1):
        for j in range(k):
            Gam[k][:, j * m:(j + 1) * m] = Phi[k - 1 - j] @ B
    free = [Phi[k] @ x0 for k in range(N + 1)]
    nu = N * m
    c = np.concatenate([np.zeros(nu), np.ones(nu)])  # variables [u, s], |u| <= s
    rows, rhs = [np.hstack([np.eye(nu), -np.eye(nu)]), np.hstack([-np.eye(nu), -np.eye(nu)])], [np.zeros(nu)] * 2
    x_hi = np.concatenate([np.full(d, ref.pos[1]), np.full(d, ref.vel)])
    x_lo = np.concatenate([np.full(d, ref.pos[0]), np.full(d, -ref.vel)])
    for k in range(1, N + 1):
        G = np.hstack([Gam[k], np.zeros((n, nu))])
        rows += [G, -G]
        rhs += [x_hi - free[k], -(x_lo - free[k])]
    A_base, b_base = np.vstack(rows), np.concatenate(rhs)
    bounds = [(-ref.u_max, ref.u_max)] * nu + [(0, None)] * nu

    factors = [f for cl in ref.clauses for f in _options(cl, ref.rho_d, d)]
    best, lps = np.inf, 0
    for choice in itertools.product(*factors):
        cons = [c_ for opt in choice for c_ in opt]
        # step-0 constraints are constants: drop the assignment without an LP when one fails
        if any(k == 0 and a @ x0[:d] > cval + 1e-12 for k, a, cval in cons):
            continue
        extra = [(np.concatenate([a @ Gam[k][:d], np.zeros(nu)]), cval - a @ free[k][:d]) for k, a, cval in cons if k]
        A_ub = np.vstack([A_base] + [r for r, _ in extra]) if extra else A_base
        b_ub = np.concatenate([b_base, [v for _, v in extra]]) if extra else b_base
        res = linprog(c, A_ub=A_ub, b_ub=b_ub, bounds=bounds, method="highs")
        lps += 1
        if res.status == 0:
            best = min(best, res.fun)
    return best, lps


def _steps(lo, hi):
    return tuple(range(lo, hi + 1))


# 1-D: p2 = p0 + 2 dt v0 + dt^2 (3/2 u0 + 1/2 u1) with dt = 1.
REFERENCES = [
    # G[2,2] goal, goal = [1, 5]: need p2 >= 1; all thrust on u0 (weight 3/2): J = 2/3.
    Reference("1d_reach_at_2", 1, 1.0, 2, (0.0, 0.0), "G[2,2] goal", {"goal": ([1.0], [5.0])},
              (Clause("stay", (1.0,), (5.0,), (2,)),), u_max=1.0, hand=2 / 3),
    # ... with rho_d = 0.5 the shrunk goal starts at 1.5: u0 = 1, J = 1.
    Reference("1d_reach_at_2_robust", 1, 1.0, 2, (0.0, 0.0), "G[2,2] goal", {"goal": ([1.0], [5.0])},
              (Clause("stay", (1.0,), (5.0,), (2,)),), rho_d=0.5, hand=1.0),
    # F[1,2] goal: at step 1 (p1 = u0/2) needs u0 = 2 > u_max; at step 2, u0 = u1 = 1/2 give p2 = 1 exactly: J = 1.
    Reference("1d_eventually_bounded_input", 1, 1.0, 2, (0.0, 0.0), "F[1,2] goal", {"goal": ([1.0], [5.0])},
              (Clause("reach", (1.0,), (5.0,), (1, 2)),), u_max=0.5, hand=1.0),
    # the same goal moved to [3, 5]: p2 <= 1 with |u| <= 1/2, infeasible.
    Reference("1d_unreachable", 1, 1.0, 2, (0.0, 0.0), "F[1,2] goal", {"goal": ([3.0], [5.0])},
              (Clause("reach", (3.0,), (5.0,), (1, 2)),), u_max=0.5, hand=np.inf),
    # G !unsafe & G[3,3] goal with a thin obstacle in the way: the discrete trajectory must jump over it
    # (or go around it on the other side: impossible in 1-D); brute force over 2^4 faces.
    Reference("1d_jump_over", 1, 1.0, 3, (0.0, 0.0), "G !unsafe & G[3,3] goal",
              {"unsafe": ([0.8], [1.2]), "goal": ([2.0], [3.0])},
              (Clause("avoid", (0.8,), (1.2,), _steps(0, 3)), Clause("stay", (2.0,), (3.0,), (3,))), rho_d=0.05),
    # two goals on either side, an obstacle on each side near the start: a disjunction of eventuallies.
    Reference("1d_either_goal", 1, 1.0, 4, (0.0, 0.0),
              "G !left & G !right & (F[3,4] goal_a | F[3,4] goal_b)",
              {"left": ([-1.3], [-1.0]), "right": ([0.6], [0.9]), "goal_a": ([2.0], [2.5]), "goal_b": ([-3.0], [-2.0])},
              (Clause("avoid", (-1.3,), (-1.0,), _steps(0, 4)), Clause("avoid", (0.6,), (0.9,), _steps(0, 4)),
               Clause("any", parts=(Clause("reach", (2.0,), (2.5,), (3, 4)), Clause("reach", (-3.0,), (-2.0,), (3, 4))))),
              rho_d=0.05, u_max=1.5, vel=3.0),
    # 2-D: an obstacle between the start and the goal, the goal held at the last step.
    Reference("2d_around_box", 2, 1.0, 4, (0.0, 0.0, 0.0, 0.0), "G !unsafe & G[4,4] goal",
              {"unsafe": ([1.5, -1.0], [2.5, 1.0]), "goal": ([3.5, -0.5], [4.5, 0.5])},
              (Clause("avoid", (1.5, -1.0), (2.5, 1.0), _steps(0, 4)),
               Clause("stay", (3.5, -0.5), (4.5, 0.5), (4,))), rho_d=0.1, pos=(-1.0, 6.0)),
    # 2-D with an eventually: reach the goal at step 3 or 4.
    Reference("2d_around_box_eventually", 2, 1.0, 4, (0.0, 0.0, 0.0, 0.0), "G !unsafe & F[3,4] goal",
              {"unsafe": ([1.0, -0.6], [2.0, 0.4]), "goal": ([2.5, -0.5], [3.5, 0.5])},
              (Clause("avoid", (1.0, -0.6), (2.0, 0.4), _steps(0, 4)),
               Clause("reach", (2.5, -0.5), (3.5, 0.5), (3, 4))), rho_d=0.1, pos=(-1.0, 6.0)),
]


@functools.lru_cache(maxsize=None)
def oracle(name: str) -> float:
    ref = next(r for r in REFERENCES if r.name == name)
    value, _ = brute_force(ref)
    return value


def _solve_or_skip(problem, encoding, solver):
    try:
        return mtlmilp.solve(problem, "full", encoding=encoding, solver=solver)
    except SolverLicenseError as exc:
        pytest.skip(f"{solver}: {exc}")
    except SolverError as exc:
        if solver == "gurobi":
            pytest.skip(f"gurobi unavailable: {exc}")
        raise


def _solvers():
    try:
        import gurobipy  # noqa: F401
    except ImportError:
        return ["highs", pytest.param("gurobi", marks=pytest.mark.skip(reason="gurobipy is not installed"))]
    return ["highs", "gurobi"]


@pytest.mark.parametrize("ref", [r for r in REFERENCES if r.hand is not None], ids=lambda r: r.name)
def test_brute_force_agrees_with_hand(ref):
    assert oracle(ref.name) == pytest.approx(ref.hand, rel=1e-9) if np.isfinite(ref.hand) else np.isinf(oracle(ref.name))


def test_brute_force_is_not_vacuous():
    """The brute force really enumerates: the 2-D instance tries many face assignments, and the obstacle costs."""
    ref = next(r for r in REFERENCES if r.name == "2d_around_box")
    value, lps = brute_force(ref)
    assert lps >= 4**4
    free = Reference("free", 2, 1.0, 4, ref.x0, "G[4,4] goal", {"goal": ref.regions["goal"]},
                     (ref.clauses[1],), rho_d=ref.rho_d, pos=ref.pos)
    assert brute_force(free)[0] < value - 1e-3


@pytest.mark.parametrize("solver", _solvers())
@pytest.mark.parametrize("encoding", ENCODINGS)
@pytest.mark.parametrize("ref", REFERENCES, ids=lambda r: r.name)
def test_full_matches_reference(ref, encoding, solver):
    expected = oracle(ref.name)
    problem = ref.problem()
    res = _solve_or_skip(problem, encoding, solver)
    if np.isinf(expected):
        assert res.status is Status.INFEASIBLE
        return
    assert res.status is Status.OPTIMAL, res.message
    assert res.cost == pytest.approx(expected, rel=COST_RTOL, abs=1e-7)
    assert res.robustness >= ref.rho_d - 1e-6
    _check_dynamics(problem, res)


# --- bundled scenarios ------------------------------------------------------------------------

BUNDLED = ["phi1", "phi2", "m3pi_static", "thruster"]


@functools.lru_cache(maxsize=None)
def bundled_result(name: str, encoding: str):
    return mtlmilp.solve(load_scenario(name).problem, "full", encoding=encoding)


def _check_dynamics(problem, res):
    x, u = np.asarray(res.x), np.asarray(res.u)
    sysm = problem.system
    np.testing.assert_allclose(x[0], problem.x0, atol=1e-9)
    if hasattr(sysm, "B"):
        pred = x[:-1] @ sysm.A.T + u @ sysm.B.T
    else:  # the thruster MLD: z = s * w exactly, since s is binary
        w, s = u[:, : u.shape[1] // 2], u[:, u.shape[1] // 2:]
        np.testing.assert_allclose(s, np.round(s), atol=1e-9)
        pred = x[:-1] @ sysm.A.T + u @ sysm.B1.T + (np.round(s) * w) @ sysm.B3.T
    assert np.abs(x[1:] - pred).max() < 1e-7
    assert np.all(x >= sysm.state_lower - 1e-7) and np.all(x <= sysm.state_upper + 1e-7)
    assert np.all(u >= sysm.input_lower - 1e-7) and np.all(u <= sysm.input_upper + 1e-7)


@pytest.mark.slow
@pytest.mark.parametrize("name", BUNDLED)
def test_bundled_encodings_agree(name):
    a, b = bundled_result(name, "boolean"), bundled_result(name, "robustness")
    assert a.status is Status.OPTIMAL and b.status is Status.OPTIMAL
    assert a.cost == pytest.approx(b.cost, rel=COST_RTOL)


# BluSTL's encoding takes 1-3.5 s a scenario here: the slow lane runs it
@pytest.mark.parametrize("encoding", ["boolean", pytest.param("robustness", marks=pytest.mark.slow)])
@pytest.mark.parametrize("name", BUNDLED)
def test_bundled_trajectory_is_verified(name, encoding):
    problem = load_scenario(name).problem
    res = bundled_result(name, encoding)
    _check_dynamics(problem, res)
    # recomputed here from the trajectory, not read from the result
    assert problem.monitor().evaluate(problem.outputs(res.x)).value >= problem.rho_d - 1e-6
    assert res.robustness >= problem.rho_d - 1e-6


@pytest.mark.parametrize("encoding", ENCODINGS)
def test_infeasible_scenario(encoding):
    res = mtlmilp.solve(load_scenario("infeasible").problem, "full", encoding=encoding)
    assert res.status is Status.INFEASIBLE
    assert res.x is None and res.cost is None
