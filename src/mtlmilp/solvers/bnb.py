"""``method="bnb"``: exact critical-point branch-and-bound over linear programs.

The problem (the paper's Problem 1, section 3) is

.. math::

    \\min_u J(u) \\quad \\text{s.t.} \\quad \\text{dynamics, bounds}, \\quad
    \\rho_\\varphi(y(u)) \\ge \\rho_d .

With the margin semantics, :math:`\\rho_\\varphi \\ge \\rho_d` is the Boolean
formula :math:`\\varphi` over *tightened* atoms: a safe region ``p`` holds at
step ``k`` iff :math:`a_i^\\top y_k \\le b_i - \\rho_d` for all faces ``i``
(a conjunction of linear rows), an unsafe region ``!p`` iff *some* face
separates, :math:`\\exists i: a_i^\\top y_k \\ge b_i + \\rho_d` (a
disjunction), a linear atom ``a.y <= c`` iff :math:`a^\\top y_k \\le c - \\rho_d`.

**The live LP.**  One HiGHS LP holds ``base_model(problem)`` (dynamics,
bounds, L1 cost) plus a bank of atom rows :math:`a_i^\\top y_k` for every
(atom, face ``i``, step ``k``) the formula can reach, all with bounds
:math:`(-\\infty, \\infty)` (off).  A *commitment* switches one side of a row
on: ``hi = b_i - rho_d`` (a safe atom's face) or ``lo = b_i + rho_d`` (the
chosen separating face of an unsafe region).  No big-M and no binaries: a
search node differs from another only in row bounds, and HiGHS re-solves
with warm dual simplex from the last basis (presolve off).

**A node** is a pair ``(C, D)``: ``C`` a set of committed row sides, ``D`` a
map from disjunctive *instances* ``(psi, k)`` (``psi`` an NNF node of kind
``!p``, ``|``, ``F``, ``U``, ``R``) to the chosen alternative.  Its LP is

.. math::

    \\beta(C) = \\min_u J(u) \\ \\text{s.t. dynamics, bounds, and the rows of } C,

a lower bound on every solution in the node's subtree.  Processing a node:

1. Solve the LP (results cached by ``C``).  Infeasible, or
   :math:`\\beta(C) \\ge J^* - \\tau`, prunes the node (:math:`J^*` the
   incumbent, :math:`\\tau` a tolerance of ``0.1 * mip_gap`` relative).
2. Evaluate the robustness signals :math:`\\rho_\\psi(k)` of the LP
   trajectory for every NNF node.  If :math:`\\rho_\\varphi(0) \\ge \\rho_d`
   the trajectory is a new incumbent (it is the LP optimum of the node, so
   the node is closed).
3. Otherwise walk the formula from :math:`(\\varphi, 0)` through the
   *required* instances only: below ``&`` and ``G`` into every violated
   operand instance (:math:`\\rho < \\rho_d`), below a disjunction decided in
   ``D`` into the obligations of the chosen alternative.  Every violated
   safe atom met this way is required in the whole subtree: its rows are
   committed at this node and the LP re-solved (step 1, no branching).
   Only when none is left does the node branch, on the undecided violated
   disjunctive instance of least robustness (the critical witness of the
   constrained search), one child per alternative:

   * ``!p`` at ``k``: face ``i`` (faces that cannot separate inside the
     output bounds are dropped), committing ``lo = b_i + rho_d`` on row ``(p, i, k)``;
   * ``l | r``: the arm;  ``F[a,b] f`` at ``k``: ``j`` in ``[k+a, k+b]`` (cut at ``N``);
   * ``l U[a,b] r`` at ``k``: the release point ``j`` (``r`` at ``j``, ``l`` on ``[k, j)``);
   * ``l R[a,b] r`` at ``k``: "``l`` first holds at ``i``" for ``i`` in
     ``[k, k+b)`` (``l`` at ``i``, ``r`` at the window's steps ``<= i``), or
     "never" (``r`` on the whole window),

   exactly the alternatives of :mod:`mtlmilp.encoding.boolean`.  Children
   are ordered by the robustness of each alternative at the current LP
   point, best first.

Every row a node adds is implied by the formula together with the
decisions on its path, and the alternatives of a disjunction cover it, so
the search is exact for the whole language; a search that ends without an
incumbent is a proof of infeasibility.

**Node selection.** ``"hybrid"`` (default): depth-first dives until the
first incumbent, then best-bound (a heap keyed by the parent's LP bound,
deeper first on ties) with *plunging*: after a node branches its best child
is processed next and the siblings go to the heap.  ``"best"``: best-bound
from the start (with plunging); ``"depth"``: depth-first throughout.  The
search stops with ``OPTIMAL`` when no open node has a bound below
:math:`J^* - \\tau`, ``INFEASIBLE`` when it ends without incumbent, and at
``time_limit`` with ``FEASIBLE`` (incumbent) or ``TIME_LIMIT``.  The final
``bound`` is the least open bound (the incumbent's cost at optimality).

**Implementation choices** (measured on the scaling family of
:mod:`mtlmilp.bench.scaling`, 2 cores):

* presolve off and one live HiGHS object: a re-solve without changes costs
  0.8 ms at N = 80; a node LP ~3-6 ms there (30-40 dual simplex iterations);
* the row bank is virtual: a bank row enters the live LP (free) the first
  time some node commits it.  Against all 2600 bank rows pre-loaded, LP time
  fell from 3.58 s to 2.19 s (eventually-stay, N = 80, 4 obstacles) and from
  0.99 s to 0.58 s (reach-and-stay, N = 80, 8 obstacles);
* all violated required safe atoms are committed in one re-solve, not one
  per LP;
* LP results are cached by the committed row set: choosing an arm, a step of
  ``F`` or a release point changes no row, so such a child costs no LP;
* the faces an unsafe region could use are filtered once, vectorised, by the
  interval-reachable output box from ``x0`` (``reachability=True``); on the
  scaling family it changed no node count (obstacles lie away from the start);
* implied output boxes (``implied_bounds=True``): the box each step's outputs
  must lie in for the formula to hold (``&``/``G`` intersect, ``|``/``F`` take
  the bounding box of the alternatives the reachable box allows) bounds the
  output columns of every node's LP, tightens that face filter, and drops the
  alternatives of ``|``, ``F`` and ``U`` that cannot hold in it.  Stepping
  stones (N = 15): 33307 nodes / 17133 LPs -> 17265 / 7684, 14.2 s -> 6.4 s;
  door puzzle 28424 -> 27623 LPs; the quick obstacle family unchanged or
  fewer LPs.
"""

from __future__ import annotations

import heapq
import itertools
import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..encoding.boolean import window
from ..encoding.predicates import atom_halfspaces
from ..errors import SolverError, SolverOptionsError, SpecError
from ..logic import Always, And, Constant, Eventually, LinearPredicate, Not, Or, Region, Release, Until
from ..logic.transform import interval_steps
from ..problem import Problem
from ..status import Status
from .backends import SolverOptions
from .backends.highs import HighsBackend
from .full import base_model
from .result import Counts, SynthesisResult, Timings, verified_result

__all__ = ["solve_bnb", "NODE_SELECTIONS"]

NODE_SELECTIONS = ("hybrid", "best", "depth")

# A signal value below rho_d - _VIOLATION_TOL counts as violated (the LP's own
# primal tolerance is 1e-7; the verifier accepts rho_d - 1e-6).
_VIOLATION_TOL = 5e-7
_LP_CACHE_SIZE = 50_000


@dataclass
class _Bank:
    """Pre-encoded atom rows: ``rows[atom][k, i]`` is the LP row of ``a_i . y_k`` (-1 if the step is never reached)."""

    rows: dict = field(default_factory=dict)          # atom node -> int array (N+1, faces)
    A: dict = field(default_factory=dict)             # atom node -> (faces, p)
    b: dict = field(default_factory=dict)             # atom node -> (faces,)
    can_separate: dict = field(default_factory=dict)  # atom node -> bool array (N+1, faces)
    thr_lo: np.ndarray | None = None                  # per bank row: the "lo" value of an unsafe commitment
    thr_hi: np.ndarray | None = None                  # per bank row: the "hi" value of a safe commitment
    first_row: int = 0


def _positive(atom):
    return atom.operand if isinstance(atom, Not) else atom


def _reached_atoms(f, N: int, dt: float) -> dict:
    """Every atom (positive form) and the steps at which the formula can read it."""
    seen: set = set()
    out: dict = {}
    stack = [(f, 0)]
    while stack:
        g, k = stack.pop()
        if (g, k) in seen:
            continue
        seen.add((g, k))
        if isinstance(g, (Region, LinearPredicate)) or (isinstance(g, Not) and isinstance(g.operand, Region)):
            out.setdefault(_positive(g), set()).add(k)
        elif isinstance(g, Constant):
            pass
        elif isinstance(g, (And, Or)):
            stack += [(g.left, k), (g.right, k)]
        elif isinstance(g, (Always, Eventually)):
            lo, hi = interval_steps(g.interval, dt)
            stack += [(g.operand, j) for j in window(k, lo, hi, N)]
        elif isinstance(g, (Until, Release)):
            lo, hi = interval_steps(g.interval, dt)
            W = window(k, lo, hi, N)
            if len(W):
                stack += [(g.right, j) for j in W]
                stack += [(g.left, i) for i in range(k, W[-1] + 1)]
        else:
            raise SpecError(f"bnb has no case for formula node {type(g).__name__}")
    return out


def _atom_box(atom, problem: Problem, rho: float):
    """The box ``[lo, hi]`` on the outputs that a safe atom's axis-aligned faces give (tightened by ``rho``)."""
    hs = atom_halfspaces(atom, problem.regions, problem.output_names)
    A, b = np.asarray(hs.A, float), np.asarray(hs.b, float)
    ny = A.shape[1]
    lo, hi = np.full(ny, -np.inf), np.full(ny, np.inf)
    for a, c in zip(A, b - rho):
        nz = np.flatnonzero(a)
        if nz.size != 1:
            continue  # an oblique face gives no box bound (the box is only an outer bound)
        j = nz[0]
        if a[j] > 0:
            hi[j] = min(hi[j], c / a[j])
        else:
            lo[j] = max(lo[j], c / a[j])
    return lo, hi


def _implied_output_box(f, problem: Problem, N: int, y_lo: np.ndarray, y_hi: np.ndarray):
    """Tighten the output box ``[y_lo[k], y_hi[k]]`` by what the formula implies at every step.

    ``imp(g, k)`` is a map step -> box that every trajectory satisfying ``g`` at ``k``
    (robustness >= rho_d) has its outputs in: a safe atom gives its tightened region's
    axis-aligned faces, ``&`` and ``G`` intersect, ``|`` and ``F`` take the bounding box of
    the union of their alternatives at the steps all of them constrain; an alternative
    whose box misses the (reachable) output box is impossible and is left out.  ``!p``,
    ``U``, ``R`` and ``true`` give nothing (an outer bound is always allowed), ``false``
    is impossible (``None``).  The root's map holds for every solution, so it may bound
    the LP's output columns at every node.
    """
    rho = problem.rho_d
    dt = problem.dt
    memo: dict = {}
    atom_boxes: dict = {}

    def fits(box):
        for j, (lo, hi) in box.items():
            if np.any(np.maximum(lo, y_lo[j]) > np.minimum(hi, y_hi[j]) + 1e-9):
                return False
        return True

    def meet(boxes):
        out: dict = {}
        for box in boxes:
            if box is None:
                return None
            for j, (lo, hi) in box.items():
                if j in out:
                    olo, ohi = out[j]
                    out[j] = (np.maximum(olo, lo), np.minimum(ohi, hi))
                else:
                    out[j] = (lo, hi)
        return out

    def join(boxes):
        alts = [b for b in boxes if b is not None and fits(b)]
        if not alts:
            return None
        steps = set(alts[0])
        for b in alts[1:]:
            steps &= set(b)
        out = {}
        for j in steps:
            lo = np.min([np.maximum(b[j][0], y_lo[j]) for b in alts], axis=0)
            hi = np.max([np.minimum(b[j][1], y_hi[j]) for b in alts], axis=0)
            out[j] = (lo, hi)
        return out

    def imp(g, k):
        key = (id(g), k)
        if key in memo:
            return memo[key]
        if isinstance(g, (Region, LinearPredicate)):
            if g not in atom_boxes:
                atom_boxes[g] = _atom_box(g, problem, rho)
            lo, hi = atom_boxes[g]
            out = {k: (lo, hi)} if np.isfinite(lo).any() or np.isfinite(hi).any() else {}
        elif isinstance(g, Constant):
            out = {} if g.value else None
        elif isinstance(g, And):
            out = meet([imp(g.left, k), imp(g.right, k)])
        elif isinstance(g, Or):
            out = join([imp(g.left, k), imp(g.right, k)])
        elif isinstance(g, (Always, Eventually)):
            lo, hi = interval_steps(g.interval, dt)
            W = window(k, lo, hi, N)
            if isinstance(g, Always):
                out = meet([imp(g.operand, j) for j in W])
            else:
                out = join([imp(g.operand, j) for j in W]) if len(W) else {}
        else:  # !p, U, R: no bound
            out = {}
        memo[key] = out
        return out

    def possible(g, k) -> bool:
        """False when ``g`` at ``k`` cannot hold inside the implied output box (then no solution uses it)."""
        box = imp(g, k)
        return box is not None and fits(box)

    root = imp(f, 0)
    if not root or not fits(root):
        return y_lo, y_hi, [], possible  # nothing implied (or no solution: the search proves it)
    y_lo, y_hi = y_lo.copy(), y_hi.copy()
    steps = sorted(root)
    for j in steps:
        lo, hi = root[j]
        y_lo[j] = np.maximum(y_lo[j], lo)
        y_hi[j] = np.minimum(y_hi[j], hi)
    return y_lo, y_hi, steps, possible


class _Search:
    """The live LP, the row bank and the branch-and-bound (see the module docstring)."""

    def __init__(self, problem: Problem, options: SolverOptions, node_selection: str, plunge: bool,
                 reachability: bool, implied_bounds: bool = True):
        self.problem = problem
        self.options = options
        self.node_selection = node_selection
        self.plunge = plunge
        self.N = problem.horizon_steps
        self.rho = problem.rho_d
        self.thr = problem.rho_d - _VIOLATION_TOL
        self.f = problem.normal_form
        t0 = time.perf_counter()
        builder, traj = base_model(problem)
        self.traj = traj
        y_lo, y_hi = self._output_box(problem, reachability)
        self.implied_steps = []
        self._possible_fn = None
        if implied_bounds:
            y_lo, y_hi, self.implied_steps, self._possible_fn = _implied_output_box(self.f, problem, self.N, y_lo, y_hi)
        self._possible: dict = {}
        bank = _Bank(first_row=builder.n_rows)
        reached = _reached_atoms(self.f, self.N, problem.dt)
        coo_r, coo_c, coo_v, lo_thr, hi_thr = [], [], [], [], []
        n = 0
        for atom, steps in reached.items():
            hs = atom_halfspaces(atom, problem.regions, problem.output_names)
            A, b = np.asarray(hs.A, float), np.asarray(hs.b, float)
            nf = A.shape[0]
            idx = np.full((self.N + 1, nf), -1, dtype=np.int64)
            ks = np.array(sorted(steps), dtype=np.int64)
            block = np.arange(ks.size * nf).reshape(ks.size, nf) + n
            idx[ks] = block + bank.first_row
            for i in range(nf):
                nz = np.flatnonzero(A[i])
                # rows block[:, i], one entry per (step, nonzero output)
                coo_r.append(np.repeat(block[:, i], nz.size))
                coo_c.append(traj.y[ks][:, nz].reshape(-1))
                coo_v.append(np.tile(A[i, nz], ks.size))
            lo_thr.append(np.broadcast_to(b + self.rho, (ks.size, nf)).reshape(-1))
            hi_thr.append(np.broadcast_to(b - self.rho, (ks.size, nf)).reshape(-1))
            n += ks.size * nf
            # max of a_i . y_k over the output box at step k, for all (k, i) at once
            with np.errstate(invalid="ignore"):
                hi_part = np.maximum(A[None, :, :] * y_lo[:, None, :], A[None, :, :] * y_hi[:, None, :])
            mx = np.where(A[None, :, :] != 0, hi_part, 0.0).sum(axis=2)
            sep = mx >= b[None, :] + self.rho - 1e-9
            bank.rows[atom], bank.A[atom], bank.b[atom], bank.can_separate[atom] = idx, A, b, sep
        # The bank is virtual: a row enters the live LP (free, then bounded) the first time a
        # node commits it, so the LP only carries rows some node has needed (measured at N = 80
        # with 8 obstacles: 0.1 ms -> 0.03 ms per simplex iteration against all 2600 bank rows).
        pad = np.full(bank.first_row, np.nan)
        bank.thr_lo = np.concatenate([pad, *lo_thr]) if n else pad
        bank.thr_hi = np.concatenate([pad, *hi_thr]) if n else pad
        if n:
            r_all, c_all, v_all = np.concatenate(coo_r), np.concatenate(coo_c), np.concatenate(coo_v)
            order = np.argsort(r_all, kind="stable")
            self._bank_ptr = np.searchsorted(r_all[order], np.arange(n + 1))
            self._bank_cols, self._bank_vals = c_all[order], v_all[order]
        self.live = np.full(bank.first_row + n, -1, dtype=np.int64)  # virtual bank row -> live LP row
        self.live[: bank.first_row] = np.arange(bank.first_row)
        self.bank = bank
        self.model = builder.build()
        lp_options = SolverOptions(time_limit=None, threads=options.threads, seed=options.seed,
                                   mip_gap=options.mip_gap, verbose=options.verbose)
        self.lp = HighsBackend(self.model, lp_options, relax=True)
        h = self.lp.highs
        h.setOptionValue("presolve", "off")
        if self.implied_steps:
            # the output box the formula implies at these steps (see _implied_output_box)
            ks = np.asarray(self.implied_steps, dtype=np.int64)
            cols = traj.y[ks].reshape(-1)
            lo = np.maximum(self.model.col_lo[cols], y_lo[ks].reshape(-1) - 1e-9)
            hi = np.minimum(self.model.col_hi[cols], y_hi[ks].reshape(-1) + 1e-9)
            self.lp.change_col_bounds(cols, lo, hi)
        self.monitor = problem.monitor()
        self._compile()
        self.encode_s = time.perf_counter() - t0
        # live state
        self.active: frozenset = frozenset()   # committed row sides: 2 * row + (0: lo, 1: hi)
        self.cache: dict = {}
        self.lps = 0
        self.iterations = 0
        self.nodes = 0
        self.lp_s = 0.0
        self.monitor_s = 0.0

    @staticmethod
    def _output_box(problem: Problem, reachability: bool):
        lo, hi = problem.system.output_bounds()
        N = problem.horizon_steps
        y_lo = np.broadcast_to(np.asarray(lo, float), (N + 1, len(lo))).copy()
        y_hi = np.broadcast_to(np.asarray(hi, float), (N + 1, len(hi))).copy()
        sysm = problem.system
        if reachability and hasattr(sysm, "B") and not hasattr(sysm, "E1"):
            # interval reachability from x0: x_{k+1} in A [x_k] + B [u], cut by the state box
            from ..systems.linear import interval_image

            A, B, C = np.asarray(sysm.A), np.asarray(sysm.B), np.asarray(sysm.C)
            u_lo, u_hi = np.asarray(sysm.input_lower, float), np.asarray(sysm.input_upper, float)
            x_lo = x_hi = np.asarray(problem.x0, float)
            fixed = problem.fixed_inputs
            for k in range(N + 1):
                c_lo, c_hi = interval_image(C, x_lo, x_hi)
                y_lo[k] = np.maximum(y_lo[k], c_lo)
                y_hi[k] = np.minimum(y_hi[k], c_hi)
                if k == N:
                    break
                if fixed is not None and k < fixed.shape[0]:
                    ul = uh = fixed[k]
                else:
                    ul, uh = u_lo, u_hi
                a_lo, a_hi = interval_image(A, x_lo, x_hi)
                b_lo, b_hi = interval_image(B, ul, uh)
                x_lo = np.maximum(a_lo + b_lo, sysm.state_lower)
                x_hi = np.minimum(a_hi + b_hi, sysm.state_upper)
        return y_lo, y_hi

    # --- the formula as integer-indexed nodes ------------------------------------
    def _compile(self):
        """Number the NNF nodes as the monitor's signals are ordered (equal subformulas share a number).

        Formula nodes are frozen dataclasses whose hash walks the whole subtree, so
        the search keys its sets and maps by these integers (node * (N + 1) + step)
        instead: on stepping stones hashing nodes took ~13 s of a 25 s solve.
        """
        N = self.N
        T = N + 1
        dt = self.problem.dt
        ny = len(self.traj.y[0])
        keys = list(self.monitor.evaluate(np.zeros((T, ny)), witness=False).signals)
        index = {g: i for i, g in enumerate(keys)}
        self.formulas = keys
        self.index = index
        self.root = index[self.f]
        M = len(keys)
        self.kind = [0] * M
        self.left = [-1] * M
        self.right = [-1] * M
        self.win = [None] * M          # G/F/U/R: per step k, (start, stop) of the window's steps
        self.safe_sides = [None] * M   # safe atom: per step k, the "hi" row sides of its faces
        self.atom = [None] * M         # safe atom or !p: the positive atom node
        for i, g in enumerate(keys):
            if isinstance(g, (Region, LinearPredicate)):
                self.kind[i] = _K_ATOM
                self.atom[i] = g
                rows = self.bank.rows.get(g)
                if rows is not None:
                    self.safe_sides[i] = [(2 * r + 1).tolist() for r in rows]
            elif isinstance(g, Not):
                self.kind[i] = _K_NOT
                self.atom[i] = g.operand
            elif isinstance(g, Constant):
                self.kind[i] = _K_CONST
            elif isinstance(g, (And, Or)):
                self.kind[i] = _K_AND if isinstance(g, And) else _K_OR
                self.left[i], self.right[i] = index[g.left], index[g.right]
            elif isinstance(g, (Always, Eventually, Until, Release)):
                if isinstance(g, (Always, Eventually)):
                    self.kind[i] = _K_G if isinstance(g, Always) else _K_F
                    self.left[i] = index[g.operand]
                else:
                    self.kind[i] = _K_U if isinstance(g, Until) else _K_R
                    self.left[i], self.right[i] = index[g.left], index[g.right]
                lo, hi = interval_steps(g.interval, dt)
                self.win[i] = [(W.start, W.stop) for W in (window(k, lo, hi, N) for k in range(T))]
            else:
                raise SpecError(f"bnb has no case for formula node {type(g).__name__}")

    def possible(self, g: int, k: int) -> bool:
        """Whether node number ``g`` can hold at step ``k`` within the implied output box (static)."""
        if self._possible_fn is None:
            return True
        key = g * (self.N + 1) + k
        ok = self._possible.get(key)
        if ok is None:
            ok = self._possible[key] = self._possible_fn(self.formulas[g], k)
        return ok

    def key_of(self, g, k: int) -> int:
        """The integer key of the instance ``(g, k)`` (``g`` a formula node)."""
        return self.index[g] * (self.N + 1) + k

    def instance(self, key: int):
        """The ``(node, step)`` of an integer instance key."""
        g, k = divmod(key, self.N + 1)
        return self.formulas[g], k

    # --- LP -------------------------------------------------------------------
    def solve_lp(self, rows: frozenset):
        hit = self.cache.get(rows)
        if hit is not None:
            return hit
        cur = self.active
        changed = np.fromiter({s >> 1 for s in (rows ^ cur)}, dtype=np.int64)
        new = changed[self.live[changed] < 0]
        if new.size:
            local = new - self.bank.first_row
            starts, stops = self._bank_ptr[local], self._bank_ptr[local + 1]
            sel = np.concatenate([np.arange(a, b) for a, b in zip(starts.tolist(), stops.tolist())])
            lrows = np.repeat(np.arange(new.size), stops - starts)
            self.live[new] = self.lp.add_rows(lrows, self._bank_cols[sel], self._bank_vals[sel],
                                              np.full(new.size, -np.inf), np.inf)
        if changed.size:
            lo = np.full(changed.size, -np.inf)
            hi = np.full(changed.size, np.inf)
            for j, r in enumerate(changed.tolist()):
                if 2 * r in rows:
                    lo[j] = self.bank.thr_lo[r]
                if 2 * r + 1 in rows:
                    hi[j] = self.bank.thr_hi[r]
            self.lp.change_row_bounds(self.live[changed], lo, hi)
        self.active = rows
        t0 = time.perf_counter()
        res = self.lp.solve()
        self.lp_s += time.perf_counter() - t0
        self.lps += 1
        self.iterations += res.iterations
        if res.status is Status.OPTIMAL and res.x is not None:
            x = res.x
            t1 = time.perf_counter()
            Y = x[self.traj.y]
            # the signals in node-number order, as lists of floats (fast scalar reads)
            sig = [a.tolist() for a in self.monitor.evaluate(Y, witness=False).signals.values()]
            self.monitor_s += time.perf_counter() - t1
            out = (res.objective, x, sig)
        elif res.status is Status.INFEASIBLE:
            out = (None, None, None)
        else:
            raise SolverError(f"a node LP ended with status {res.status} ({res.raw_status})")
        if len(self.cache) >= _LP_CACHE_SIZE:
            self.cache.clear()
        self.cache[rows] = out
        return out

    # --- the walk through required instances ------------------------------------
    def collect(self, sig, rows: frozenset, D: dict):
        """Violated required safe rows to commit, and the branching candidate ``(value, node, k)``.

        ``sig[g][k]`` is the signal of node number ``g``; ``D`` maps instance keys
        ``g * (N + 1) + k`` to choices.  The walk is a preorder from ``(root, 0)``.
        """
        thr = self.thr
        T = self.N + 1
        kind, left, right, win, safe_sides = self.kind, self.left, self.right, self.win, self.safe_sides
        commits: set = set()
        best_v, best_g, best_k = math.inf, None, 0
        seen: set = set()
        stack = [(self.root, 0)]
        pop, push = stack.pop, stack.append
        while stack:
            g, k = pop()
            key = g * T + k
            if key in seen:
                continue
            seen.add(key)
            kd = kind[g]
            if kd == _K_ATOM:
                for s in safe_sides[g][k]:
                    if s not in rows:
                        commits.add(s)
                continue
            if kd == _K_CONST:
                return commits, None, True
            if kd == _K_AND:
                r = right[g]
                if sig[r][k] < thr:
                    push((r, k))
                c = left[g]
                if sig[c][k] < thr:
                    push((c, k))
                continue
            if kd == _K_G:
                c = left[g]
                sc = sig[c]
                a, b = win[g][k]
                for j in range(b - 1, a - 1, -1):
                    if sc[j] < thr:
                        push((c, j))
                continue
            choice = D.get(key, _UNDECIDED)
            if choice is _UNDECIDED:
                v = sig[g][k]
                if v < best_v:
                    best_v, best_g, best_k = v, g, k
                continue
            if kd == _K_NOT:
                continue  # its face row is committed; a residual violation is LP tolerance
            for item in reversed(self.obligations(g, k, choice, sig)):
                push(item)
        return commits, ((best_v, best_g, best_k) if best_g is not None else None), False

    def obligations(self, g, k, choice, sig):
        """Violated operand instances that the alternative ``choice`` of ``(g, k)`` requires."""
        thr = self.thr
        kd = self.kind[g]
        if kd == _K_OR:
            c = self.left[g] if choice == 0 else self.right[g]
            return [(c, k)] if sig[c][k] < thr else []
        if kd == _K_F:
            c = self.left[g]
            return [(c, choice)] if sig[c][choice] < thr else []
        if kd == _K_U:
            j = choice
            lft, rgt = self.left[g], self.right[g]
            out = [(rgt, j)] if sig[rgt][j] < thr else []
            sl = sig[lft]
            return out + [(lft, i) for i in range(k, j) if sl[i] < thr]
        if kd == _K_R:
            start, stop = self.win[g][k]
            lft, rgt = self.left[g], self.right[g]
            last = stop - 1 if choice is None else min(choice, stop - 1)
            out = []
            if choice is not None and sig[lft][choice] < thr:
                out.append((lft, choice))
            sr = sig[rgt]
            out += [(rgt, j) for j in range(start, last + 1) if sr[j] < thr]
            return out
        raise TypeError(type(self.formulas[g]).__name__)  # pragma: no cover

    def alternatives(self, g, k, sig, x):
        """``[(value, choice, extra_row_side | None)]`` of an undecided instance, best first."""
        kd = self.kind[g]
        alts = []
        if kd == _K_NOT:
            atom = self.atom[g]
            A, b = self.bank.A[atom], self.bank.b[atom]
            y = x[self.traj.y[k]]
            slack = A @ y - b  # > rho: face i separates
            rows = self.bank.rows[atom][k]
            for i in np.flatnonzero(self.bank.can_separate[atom][k]).tolist():
                alts.append((float(slack[i]), i, 2 * int(rows[i])))
        elif kd == _K_OR:
            # an arm that cannot hold inside the implied output box is dropped (no solution takes it)
            possible = self.possible
            alts = [(sig[c][k], i, None) for i, c in enumerate((self.left[g], self.right[g])) if possible(c, k)]
        elif kd == _K_F:
            start, stop = self.win[g][k]
            c = self.left[g]
            s = sig[c]
            possible = self.possible
            alts = [(s[j], j, None) for j in range(start, stop) if possible(c, j)]
        elif kd == _K_U:
            start, stop = self.win[g][k]
            if stop > start:
                left, right = sig[self.left[g]], sig[self.right[g]]
                pre = math.inf  # min of left over [k, j)
                for i in range(k, start):
                    pre = min(pre, left[i])
                r, possible = self.right[g], self.possible
                for j in range(start, stop):
                    if possible(r, j):
                        alts.append((min(right[j], pre), j, None))
                    pre = min(pre, left[j])
        elif kd == _K_R:
            start, stop = self.win[g][k]
            left, right = sig[self.left[g]], sig[self.right[g]]
            rpre = math.inf  # min of r over window steps <= i
            for i in range(k, stop - 1):
                if i >= start:
                    rpre = min(rpre, right[i])
                alts.append((min(left[i], rpre), i, None))
            for j in range(max(start, stop - 1), stop):
                rpre = min(rpre, right[j])
            alts.append((rpre, None, None))
        else:
            raise TypeError(type(self.formulas[g]).__name__)  # pragma: no cover
        alts.sort(key=lambda a: -a[0])
        return alts


_K_ATOM, _K_NOT, _K_CONST, _K_AND, _K_OR, _K_G, _K_F, _K_U, _K_R = range(9)


class _Undecided:
    pass


_UNDECIDED = _Undecided()


@dataclass(order=True)
class _Node:
    key: tuple
    rows: frozenset = field(compare=False)
    D: dict = field(compare=False)
    bound: float = field(compare=False)
    depth: int = field(compare=False)


def solve_bnb(
    problem: Problem,
    *,
    encoding: str = "boolean",
    solver: str = "highs",
    options: SolverOptions | None = None,
    node_selection: str = "hybrid",
    plunge: bool = True,
    reachability: bool = True,
    implied_bounds: bool = True,
    incumbent=None,
    initial_commitments=None,
    state_out: dict | None = None,
) -> SynthesisResult:
    """Critical-point branch-and-bound over LPs (see the module docstring for the search).

    Parameters
    ----------
    problem : Problem
        A linear system (MLD systems need integer auxiliaries: use ``full``).
    encoding : str
        Ignored (the method has its own, big-M-free rows); reported as ``None``.
    solver : {"highs"}
        The node LPs run on HiGHS (warm dual simplex).
    options : SolverOptions
        ``time_limit`` (seconds, whole search), ``threads``, ``seed``, and
        ``mip_gap``: nodes whose bound is within ``0.1 * mip_gap`` (relative)
        of the incumbent are pruned.
    node_selection : {"hybrid", "best", "depth"}
        ``hybrid``: depth-first until the first incumbent, then best-bound;
        ``best``: best-bound throughout; ``depth``: depth-first throughout.
    plunge : bool
        In best-bound mode, process the best child of a node next.
    reachability : bool
        Drop the faces of an unsafe region that cannot separate inside the
        interval-reachable output box at that step (from ``x0``).
    implied_bounds : bool
        Bound the output columns at every node by the box the formula implies
        at each step (bounding boxes of the alternatives of ``|`` and ``F``
        that the reachable box allows; see :func:`_implied_output_box`).
    incumbent : tuple (x, u), optional
        A known trajectory; when it satisfies the formula its cost is the
        first upper bound (and it is returned if nothing better is found).
    initial_commitments : dict, optional
        A ``state_out`` of an earlier solve (e.g. the previous receding-horizon
        step): a dive through those decisions is tried first, as a heuristic
        (the search stays exact).
    state_out : dict, optional
        Filled with ``"commitments"`` (``[(atom, step, face, side)]``) and
        ``"decisions"`` (``{(node, step): choice}``) of the incumbent's node.

    Returns
    -------
    SynthesisResult
        ``method="bnb"``; ``counts.nodes`` (nodes processed), ``counts.lps``
        (LPs solved), ``counts.iterations`` (simplex), ``bound``, ``gap``.
    """
    options = options or SolverOptions()
    if node_selection not in NODE_SELECTIONS:
        raise SolverOptionsError(f"`node_selection` must be one of {', '.join(NODE_SELECTIONS)}, got {node_selection!r}")
    if solver != "highs":
        raise SolverOptionsError(f"bnb solves its node LPs with HiGHS only, got solver={solver!r}")
    if hasattr(problem.system, "E1"):
        raise SpecError("bnb needs a linear system (an MLD system has integer auxiliaries): use method='full'")
    t_start = time.perf_counter()
    deadline = math.inf if options.time_limit is None else t_start + options.time_limit
    S = _Search(problem, options, node_selection, plunge, reachability, implied_bounds)
    tol_rel = 0.1 * options.mip_gap

    best_cost = math.inf
    best_x = None
    best_state = None
    ext_incumbent = None
    if incumbent is not None:
        xi, ui = (np.asarray(a, float) for a in incumbent)
        try:
            rob = S.monitor.evaluate(problem.outputs(xi, ui), witness=False).value
        except Exception:  # noqa: BLE001 - a malformed warm start is only ignored
            rob = -math.inf
        if rob >= problem.rho_d:
            from .result import dynamics_residual, problem_cost

            if dynamics_residual(problem, xi, ui) <= 1e-7 * (1 + np.abs(xi).max()):
                best_cost = problem_cost(problem, xi, ui)
                ext_incumbent = (xi, ui)

    def prune_level():
        return best_cost - max(1e-9, tol_rel * abs(best_cost)) if math.isfinite(best_cost) else math.inf

    counter = itertools.count()
    timed_out = False
    T = S.N + 1

    def process(node: _Node):
        """Solve, tighten and branch one node; returns its children (best first)."""
        nonlocal best_cost, best_x, best_state
        S.nodes += 1
        rows, D = node.rows, node.D
        while True:
            obj, x, sig = S.solve_lp(rows)
            if obj is None or obj >= prune_level():
                return [], obj
            root = sig[S.root][0]
            if root >= S.thr:
                best_cost, best_x, best_state = obj, x, (rows, D)
                return [], obj
            commits, cand, dead = S.collect(sig, rows, D)
            if dead:
                return [], obj
            if commits:
                rows = rows | commits
                continue
            if cand is None:
                # violated only within LP tolerance on committed rows
                if root >= problem.rho_d - 1e-6:
                    best_cost, best_x, best_state = obj, x, (rows, D)
                return [], obj
            _, g, k = cand
            kids = []
            key = g * T + k
            for rank, (val, choice, extra) in enumerate(S.alternatives(g, k, sig, x)):
                D2 = dict(D)
                D2[key] = choice
                r2 = rows | {extra} if extra is not None else rows
                kids.append(_Node((obj, -(node.depth + 1), next(counter)), r2, D2, obj, node.depth + 1))
            return kids, obj

    # 1. warm-start dive through the previous commitments (heuristic only)
    if initial_commitments:
        hint = _hint_node(S, initial_commitments)
        if hint is not None:
            stack = [hint]
            try:
                while stack and time.perf_counter() < deadline and best_x is None:
                    kids, _ = process(stack.pop())
                    stack.extend(reversed(kids[:1]))
            except (IndexError, KeyError, TypeError):
                pass  # decisions of another problem that do not fit this one: only a heuristic was lost

    # 2. the exact search from the root
    root_node = _Node((-math.inf, 0, next(counter)), frozenset(), {}, -math.inf, 0)
    stack: list = [root_node]   # depth-first part
    heap: list = []             # best-bound part
    root_bound = None

    def depth_mode():
        if node_selection == "depth":
            return True
        if node_selection == "best":
            return False
        return best_x is None and ext_incumbent is None

    failure = ""  # a node LP the solver could not finish (numerical trouble, its own limit)
    try:
        while stack or heap:
            if time.perf_counter() >= deadline:
                timed_out = True
                break
            if not depth_mode() and stack:
                for n in stack:
                    heapq.heappush(heap, n)
                stack = []
            if stack:
                node = stack.pop()
            else:
                node = heapq.heappop(heap)
                if node.bound >= prune_level():
                    heap.clear()
                    break
            # plunge: follow the best child while in best-bound mode
            while node is not None:
                if node.bound >= prune_level():
                    break
                kids, obj = process(node)
                if root_bound is None:
                    root_bound = obj
                if not kids:
                    break
                if depth_mode():
                    stack.extend(reversed(kids))
                    break
                for n in kids[1:]:
                    heapq.heappush(heap, n)
                if plunge:
                    node = kids[0]
                    if time.perf_counter() >= deadline:
                        heapq.heappush(heap, node)
                        break
                else:
                    heapq.heappush(heap, kids[0])
                    break
    except SolverError as exc:
        failure = str(exc)

    open_bounds = [n.bound for n in itertools.chain(stack, heap) if n.bound < prune_level()]
    have = best_x is not None or ext_incumbent is not None
    if failure:
        status = Status.FEASIBLE if have else (Status.TIME_LIMIT if time.perf_counter() >= deadline
                                               else Status.ERROR)
        bound = None
    elif timed_out and open_bounds:
        status = Status.FEASIBLE if have else Status.TIME_LIMIT
        bound = min(min(open_bounds), best_cost)
    else:
        status = Status.OPTIMAL if have else Status.INFEASIBLE
        bound = best_cost if have else None
    if bound is not None and not math.isfinite(bound):
        bound = root_bound if root_bound is not None and math.isfinite(root_bound) else None
    gap = None
    if have and bound is not None:
        gap = max(0.0, (best_cost - bound) / max(abs(best_cost), 1e-9))
    x = u = None
    if best_x is not None:
        x, u, _ = S.traj.extract(best_x)
    elif ext_incumbent is not None:
        x, u = ext_incumbent
    if state_out is not None:
        state_out.clear()
        state_out.update(_describe_state(S, best_state) if best_state is not None else
                         {"commitments": [], "decisions": {}})
    t_end = time.perf_counter()
    counts = Counts(binaries=0, rows=S.lp.n_rows, columns=S.lp.n_cols, iterations=S.iterations,
                    nodes=S.nodes, lps=S.lps)
    timings = Timings(encode_s=S.encode_s, solve_s=t_end - t_start - S.encode_s, total_s=t_end - t_start)
    message = f"the search stopped early: {failure}" if failure else ""
    if failure:
        pass  # the message says why
    elif status is Status.INFEASIBLE:
        message = "the search tree is exhausted: no trajectory satisfies the formula with the required robustness"
    elif status is Status.TIME_LIMIT:
        message = "the time limit was reached before any solution was found"
    return verified_result(
        problem, status, x, u, method="bnb", solver="highs", encoding=None, timings=timings, counts=counts,
        bound=bound, gap=gap, raw_status=f"nodes={S.nodes} lps={S.lps} lp_s={S.lp_s:.3f} monitor_s={S.monitor_s:.3f}",
        message=message,
    )


def _describe_state(S: _Search, state) -> dict:
    rows, D = state
    where = {}
    for atom, idx in S.bank.rows.items():
        for k, i in zip(*np.nonzero(idx >= 0)):
            where[int(idx[k, i])] = (atom, int(k), int(i))
    commitments = []
    for s in sorted(rows):
        atom, k, i = where[s >> 1]
        commitments.append((atom, k, i, "hi" if s & 1 else "lo"))
    return {"commitments": commitments, "decisions": {S.instance(key): c for key, c in D.items()}}


def _hint_node(S: _Search, state: dict) -> _Node | None:
    rows = set()
    for atom, k, i, side in state.get("commitments", ()):
        idx = S.bank.rows.get(atom)
        if idx is None or not (0 <= k <= S.N) or i >= idx.shape[1] or idx[k, i] < 0:
            continue
        rows.add(2 * int(idx[k, i]) + (1 if side == "hi" else 0))
    D = {S.key_of(*key): c for key, c in dict(state.get("decisions", {})).items()
         if isinstance(key, tuple) and len(key) == 2 and key[0] in S.index and 0 <= key[1] <= S.N}
    if not rows and not D:
        return None
    return _Node((-math.inf, 0, -1), frozenset(rows), D, -math.inf, 0)
