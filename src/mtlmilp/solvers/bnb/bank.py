"""The virtual row bank of ``bnb`` and the live node LP it feeds.

**The bank.**  For every atom the formula can read (positive form: a region
``p`` or a linear predicate) and every step ``k`` at which it can be read,
one row :math:`a_i^\\top y_k` per face ``i`` of its half-space form.  Bank rows
are numbered after the rows of ``base_model(problem)``
(``first_row, first_row + 1, ...``); ``RowBank.rows[atom][k, i]`` is that
number (``-1`` if step ``k`` is never read).

**Row sides.**  A commitment switches one side of a bank row on:

* *lo* (side 0): :math:`a_i^\\top y_k \\ge b_i + \\rho_d` -- the chosen
  separating face of an unsafe region ``!p``;
* *hi* (side 1): :math:`a_i^\\top y_k \\le b_i - \\rho_d` -- a face of a safe atom.

**A robustness column** (objective ``max_robustness``): the tightening is
then the LP column :math:`r \\in [\\rho_d, \\bar\\rho]` instead of the constant
:math:`\\rho_d`, so the two sides differ in their coefficients --
:math:`a_i^\\top y_k - r \\ge b_i` (lo) and :math:`a_i^\\top y_k + r \\le b_i`
(hi) -- and each side that some node commits becomes a live row of its own.

The search keeps sets of row sides as plain integers packed as
``2 * row + side`` (see :func:`lo_side`, :func:`hi_side`, :func:`side_row`):
``s >> 1`` is the row and ``s & 1`` the side, so a node's commitments are a
``frozenset`` of ints that hashes fast and doubles as the LP cache key.

**The live LP.**  :class:`LiveLP` holds one HiGHS LP of the base model.  The
bank is *virtual*: a bank row enters the live LP (free, then bounded) the
first time some node commits it, so the LP only carries rows some node has
needed (measured at N = 80 with 8 obstacles: 0.1 ms -> 0.03 ms per simplex
iteration against all 2600 bank rows).  Moving from one node to the next only
changes the bounds of the rows whose sides differ; HiGHS re-solves with warm
dual simplex from the last basis (presolve off).  Results, including the
robustness signals of the LP trajectory, are cached by the set of row sides (a small LRU).
"""

from __future__ import annotations

import math
import time
from typing import Any
from collections import OrderedDict
from dataclasses import dataclass, field

import numpy as np

from ...logic.instances import reachable_atom_steps
from ...logic.atoms import atom_halfspaces
from ...errors import SolverError
from ...logic import Constant, Not, Region
from ...problem import Problem
from ...status import Status
from ..backends import SolverOptions, make_backend

__all__ = ["LiveLP", "NodeStopped", "RowBank", "build_bank", "hi_side", "lo_side", "side_row"]

#: HiGHS statuses of a node solve that our deadline or Ctrl-C stopped (not a solver failure).
_STOPPED = frozenset(("kTimeLimit", "kInterrupt", "kHighsInterrupt"))


class NodeStopped(SolverError):
    """A node QP stopped by the search's deadline or by Ctrl-C: the node stays open (its bound is kept)."""

#: LP results kept (least recently used dropped first).  Each holds the node's solution and
#: robustness signals, so an unbounded cache grew to hundreds of MB; the only re-asks are of
#: the node just solved (a new incumbent re-walks the same LP), so a few entries serve them all
#: (measured: 5 hits in 4,770 LPs, the same with 10 entries).
_LP_CACHE_SIZE = 16

#: the side bit of a packed row side ``2 * row + side``
LO, HI = 0, 1


def lo_side(row: int) -> int:
    """The packed side "``a . y >= b + rho_d``" (an unsafe region's separating face) of bank row ``row``."""
    return 2 * row + LO


def hi_side(row: int) -> int:
    """The packed side "``a . y <= b - rho_d``" (a safe atom's face) of bank row ``row``."""
    return 2 * row + HI


def side_row(side: int) -> int:
    """The bank row of a packed row side."""
    return side >> 1


@dataclass
class RowBank:
    """Pre-encoded atom rows: ``rows[atom][k, i]`` is the LP row of ``a_i . y_k`` (-1 if the step is never reached)."""

    rows: dict = field(default_factory=dict)          # atom node -> int array (N+1, faces)
    A: dict = field(default_factory=dict)             # atom node -> (N+1, faces, p): its faces at each step
    b: dict = field(default_factory=dict)             # atom node -> (N+1, faces)
    can_separate: dict = field(default_factory=dict)  # atom node -> bool array (N+1, faces)
    thr_lo: np.ndarray | None = None                  # per bank row: the "lo" value of an unsafe commitment
    thr_hi: np.ndarray | None = None                  # per bank row: the "hi" value of a safe commitment
    first_row: int = 0
    n: int = 0                                        # number of bank rows
    # CSR of the bank rows (local row i = bank row first_row + i): ptr[i]:ptr[i+1] into cols/vals
    ptr: np.ndarray | None = None
    cols: np.ndarray | None = None
    vals: np.ndarray | None = None


def _reached_atoms(f, N: int, dt: float) -> dict:
    """Every atom (positive form: ``p`` for ``p`` and ``!p``) and the steps at which the formula can read it."""
    out: dict = {}
    for leaf, steps in reachable_atom_steps(f, dt, N).items():
        if isinstance(leaf, Constant):
            continue
        out.setdefault(leaf.operand if isinstance(leaf, Not) else leaf, set()).update(steps)
    return out


def atom_faces(atom, problem: Problem, N: int) -> tuple[np.ndarray, np.ndarray]:
    """``A`` (N+1, faces, p) and ``b`` (N+1, faces) of a positive atom at every step.

    A region that changes over time (:attr:`Problem.region_history`) has the faces of its polytope
    at each step; versions with fewer faces are padded with ``0 . y <= inf`` (never binding, never
    separating).  An atom that does not change is one (faces, p) block broadcast over the steps
    (a view, no copy).
    """
    schedule = problem.region_schedule
    if not (isinstance(atom, Region) and atom.name in schedule.changing):
        hs = atom_halfspaces(atom, schedule, problem.output_names)
        A, b = np.asarray(hs.A, float), np.asarray(hs.b, float)
        return np.broadcast_to(A, (N + 1, *A.shape)), np.broadcast_to(b, (N + 1, b.size))
    polys = [schedule.at(atom.name, k) for k in range(N + 1)]
    nf = max(p.n_faces for p in polys)
    A = np.zeros((N + 1, nf, problem.system.n_outputs))
    b = np.full((N + 1, nf), np.inf)
    for k, poly in enumerate(polys):
        A[k, : poly.n_faces], b[k, : poly.n_faces] = poly.A, poly.b
    return A, b


def build_bank(problem: Problem, f, y_y, first_row: int, y_lo: np.ndarray, y_hi: np.ndarray,
               margin_column: bool = False) -> RowBank:
    """The bank rows of NNF formula ``f`` (columns ``y_y[k]`` hold ``y_k``), numbered from ``first_row``.

    ``can_separate[atom][k, i]`` says whether face ``i`` can separate (``>= b_i + rho_d``)
    anywhere inside the output box ``[y_lo[k], y_hi[k]]``; the search offers only those
    faces as alternatives of ``!p``.  With ``margin_column`` the side values are ``b_i``
    itself (the robustness column carries the margin).
    """
    N = problem.horizon_steps
    rho = problem.rho_d
    side_margin = 0.0 if margin_column else rho
    bank = RowBank(first_row=first_row)
    reached = _reached_atoms(f, N, problem.dt)
    coo_r, coo_c, coo_v, lo_thr, hi_thr = [], [], [], [], []
    n = 0
    for atom, steps in reached.items():
        A, b = atom_faces(atom, problem, N)  # per step: (N+1, faces, p), (N+1, faces)
        nf = A.shape[1]
        idx = np.full((N + 1, nf), -1, dtype=np.int64)
        ks = np.array(sorted(steps), dtype=np.int64)
        block = np.arange(ks.size * nf).reshape(ks.size, nf) + n
        idx[ks] = block + bank.first_row
        # groups of steps with the same faces (one group, unless the region changes over time)
        if isinstance(atom, Region) and atom.name in problem.region_schedule.changing:
            versions = np.array([problem.region_schedule.version(atom.name, int(k)) for k in ks])
        else:
            versions = np.zeros(ks.size, dtype=np.int64)
        for v in sorted(set(versions.tolist())):  # not np.unique: it imports numpy.ma (30 ms of start-up)
            sel = np.flatnonzero(versions == v)
            Av = A[ks[sel[0]]]
            for i in range(nf):
                nz = np.flatnonzero(Av[i])
                # rows block[sel, i], one entry per (step, nonzero output)
                coo_r.append(np.repeat(block[sel, i], nz.size))
                coo_c.append(y_y[ks[sel]][:, nz].reshape(-1))
                coo_v.append(np.tile(Av[i, nz], sel.size))
        lo_thr.append((b[ks] + side_margin).reshape(-1))
        hi_thr.append((b[ks] - side_margin).reshape(-1))
        n += ks.size * nf
        # max of a_i . y_k over the output box at step k, for all (k, i) at once
        with np.errstate(invalid="ignore"):
            hi_part = np.maximum(A * y_lo[:, None, :], A * y_hi[:, None, :])
        mx = np.where(A != 0, hi_part, 0.0).sum(axis=2)
        sep = mx >= b + rho - 1e-9
        bank.rows[atom], bank.A[atom], bank.b[atom], bank.can_separate[atom] = idx, A, b, sep
    pad = np.full(bank.first_row, np.nan)
    bank.thr_lo = np.concatenate([pad, *lo_thr]) if n else pad
    bank.thr_hi = np.concatenate([pad, *hi_thr]) if n else pad
    bank.n = n
    if n:
        r_all, c_all, v_all = np.concatenate(coo_r), np.concatenate(coo_c), np.concatenate(coo_v)
        order = np.argsort(r_all, kind="stable")
        bank.ptr = np.searchsorted(r_all[order], np.arange(n + 1))
        bank.cols, bank.vals = c_all[order], v_all[order]
    return bank


class LiveLP:
    """The node LP: the base model plus the committed bank rows, re-solved warm (see the module docstring).

    :meth:`solve` returns ``(objective, x, signals)`` for a set of packed row
    sides, or ``(None, None, None)`` when that LP is infeasible; ``signals[g][k]``
    is the robustness of monitor node number ``g`` at step ``k`` on the LP
    trajectory.  Counters: ``lps`` (LPs solved), ``iterations`` (simplex),
    ``lp_s`` and ``monitor_s`` (seconds).
    """

    def __init__(self, model, bank: RowBank, y_cols, monitor, options: SolverOptions,
                 implied_steps, y_lo: np.ndarray, y_hi: np.ndarray, rho_col: int | None = None,
                 lazy_cols=None):
        self.bank = bank
        self.rho_col = rho_col
        # max_robustness without a penalty: the LP's optimal face is wide (only r is priced), so each node's
        # point is moved, at the same r, to the least input effort (second LP over the L1 slacks lazy_cols)
        self.lazy_cols = None if lazy_cols is None or not len(lazy_cols) else np.asarray(lazy_cols, np.int64)
        self._rho_bounds = None if rho_col is None else (float(model.col_lo[rho_col]), float(model.col_hi[rho_col]))
        self.live_side: dict[int, int] = {}  # with a robustness column: packed side -> live LP row
        self.y_cols = y_cols
        self.monitor = monitor
        self.live = np.full(bank.first_row + bank.n, -1, dtype=np.int64)  # virtual bank row -> live LP row
        self.live[: bank.first_row] = np.arange(bank.first_row)
        lp_options = SolverOptions(time_limit=None, threads=options.threads, seed=options.seed,
                                   mip_gap=options.mip_gap, verbose=options.verbose)
        self.lp = make_backend("highs", model, lp_options, relax=True)
        self.lp.set_presolve(False)  # presolve would drop the basis each warm re-solve starts from
        self.lp.tune_for_resolves()
        # what a Farkas certificate is checked against (see farkas_certifies)
        A = model.A  # CSC: entry e is in row indices[e] and column _entry_col[e]
        self._A_T = (np.repeat(np.arange(A.shape[1]), np.diff(A.indptr)), np.asarray(A.indices), np.asarray(A.data))
        self._row_lo, self._row_hi = np.asarray(model.row_lo, float), np.asarray(model.row_hi, float)
        self._col_lo, self._col_hi = np.asarray(model.col_lo, float).copy(), np.asarray(model.col_hi, float).copy()
        if implied_steps:
            # the output box the formula implies at these steps (see bounds.implied_output_box)
            ks = np.asarray(implied_steps, dtype=np.int64)
            cols = y_cols[ks].reshape(-1)
            lo = np.maximum(model.col_lo[cols], y_lo[ks].reshape(-1) - 1e-9)
            hi = np.minimum(model.col_hi[cols], y_hi[ks].reshape(-1) + 1e-9)
            self.lp.change_col_bounds(cols, lo, hi)
            self._col_lo[cols], self._col_hi[cols] = lo, hi
        self.active: frozenset = frozenset()   # the packed row sides now switched on
        self.solved: frozenset | None = None   # the row sides of the LP HiGHS solved last (its ray is theirs)
        self.owner: dict[int, int] = {}         # live LP row -> bank row (or packed side, with a robustness column)
        self.last_ray: np.ndarray | None = None # the dual ray conflict_sides read last
        self.cache: OrderedDict = OrderedDict()   # rows -> (objective, x, signals), an LRU
        self.lps = 0
        self.iterations = 0
        self.lp_s = 0.0
        self.monitor_s = 0.0
        # a node QP can take long (HiGHS's active-set method on a singular Hessian): each one gets the
        # time left until the search's deadline (set by the caller) and polls Ctrl-C; an LP takes
        # milliseconds and is only checked between nodes (a per-iteration callback would slow it)
        self.quadratic = bool(model.is_quadratic)
        self.deadline = math.inf

    def close(self) -> None:
        """Free the HiGHS model (the counters stay readable)."""
        self.lp.close()

    @property
    def n_rows(self) -> int:
        return self.lp.n_rows

    @property
    def n_cols(self) -> int:
        return self.lp.n_cols

    def add_cols(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """Append columns (cost 0, no entries) that every node's LP keeps (:mod:`.relax`); their indices."""
        return self.lp.add_cols(lo, hi)

    def add_rows(self, rows, cols, vals, lo, hi) -> np.ndarray:
        """Append rows valid at every node (no owner: conflict analysis treats them as base rows)."""
        return self.lp.add_rows(rows, cols, vals, lo, hi)

    def invalidate(self) -> None:
        """The LP changed for every row set (rows added): drop the cached results and the last ray's owner."""
        self.cache.clear()
        self.solved = None

    def _switch_rows(self, rows: frozenset) -> None:
        """Bring the live rows to the sides ``rows`` (one live row per bank row, both sides on its bounds)."""
        bank = self.bank
        assert bank.thr_lo is not None and bank.thr_hi is not None  # build_bank set them
        changed = np.fromiter({s >> 1 for s in (rows ^ self.active)}, dtype=np.int64)
        new = changed[self.live[changed] < 0]
        if new.size:
            self.live[new] = live_rows = self._add_bank_rows(new)
            self.owner.update(zip(live_rows.tolist(), new.tolist()))
        if changed.size:
            lo = np.full(changed.size, -np.inf)
            hi = np.full(changed.size, np.inf)
            for j, r in enumerate(changed.tolist()):
                if 2 * r in rows:          # lo_side(r)
                    lo[j] = bank.thr_lo[r]
                if 2 * r + 1 in rows:      # hi_side(r)
                    hi[j] = bank.thr_hi[r]
            self.lp.change_row_bounds(self.live[changed], lo, hi)

    def _add_bank_rows(self, new: np.ndarray, rho_coeffs: np.ndarray | None = None) -> np.ndarray:
        """Append bank rows ``new`` to the live LP, free (plus ``rho_coeffs * r``); returns their live rows."""
        bank = self.bank
        assert bank.ptr is not None and bank.cols is not None and bank.vals is not None  # build_bank filled them
        local = new - bank.first_row
        starts, stops = bank.ptr[local], bank.ptr[local + 1]
        sel = np.concatenate([np.arange(a, b) for a, b in zip(starts.tolist(), stops.tolist())])
        lrows = np.repeat(np.arange(new.size), stops - starts)
        cols, vals = bank.cols[sel], bank.vals[sel]
        if rho_coeffs is not None:
            lrows = np.concatenate([lrows, np.arange(new.size)])
            cols = np.concatenate([cols, np.full(new.size, self.rho_col)])
            vals = np.concatenate([vals, rho_coeffs])
        return self.lp.add_rows(lrows, cols, vals, np.full(new.size, -np.inf), np.inf)

    def _least_effort(self, x: np.ndarray) -> np.ndarray:
        """The point of least L1 input among the LP optima (r held at its optimum ``r*``); ``x`` if that fails.

        The bound stays the first LP's; only the trajectory the search looks at changes.
        """
        lp, r = self.lp, self.rho_col
        assert self._rho_bounds is not None  # least effort is for max_robustness: there is a robustness column
        r_star = float(x[r])
        lp.change_costs([r], 0.0)
        lp.change_costs(self.lazy_cols, 1.0)
        lp.change_col_bounds([r], max(self._rho_bounds[0], r_star), self._rho_bounds[1])
        t0 = time.perf_counter()
        try:
            res = lp.solve()
        finally:
            lp.change_costs([r], -1.0)
            lp.change_costs(self.lazy_cols, 0.0)
            lp.change_col_bounds([r], *self._rho_bounds)
        self.lp_s += time.perf_counter() - t0
        self.lps += 1
        self.iterations += res.iterations
        if res.status is not Status.OPTIMAL or res.x is None:
            return x
        out = res.x.copy()
        out[r] = r_star
        return out

    def _switch_sides(self, rows: frozenset) -> None:
        """With a robustness column: one live row per side, ``a.y - r >= b`` (lo) or ``a.y + r <= b`` (hi)."""
        bank, live = self.bank, self.live_side
        assert bank.thr_lo is not None and bank.thr_hi is not None  # build_bank set them
        changed = sorted(rows ^ self.active)
        new = [s for s in changed if s not in live]
        if new:
            sides = np.asarray(new, dtype=np.int64)
            rho_coeffs = np.where(sides & 1 == HI, 1.0, -1.0)
            for s, r in zip(new, self._add_bank_rows(sides >> 1, rho_coeffs).tolist()):
                live[s] = r
                self.owner[r] = s
        if changed:
            lo = np.full(len(changed), -np.inf)
            hi = np.full(len(changed), np.inf)
            for j, s in enumerate(changed):
                if s in rows:
                    if s & 1 == HI:
                        hi[j] = bank.thr_hi[s >> 1]
                    else:
                        lo[j] = bank.thr_lo[s >> 1]
            self.lp.change_row_bounds(np.array([live[s] for s in changed], dtype=np.int64), lo, hi)

    def _solve_live(self, rows: frozenset):
        """Switch the live LP to ``rows`` and solve it (no cache)."""
        if self.rho_col is not None:
            self._switch_sides(rows)
        else:
            self._switch_rows(rows)
        self.active = rows
        t0 = time.perf_counter()
        if self.quadratic and self.deadline < math.inf:
            self.lp.set_time_limit(max(self.deadline - t0, 1e-9))  # past the deadline: stop at once
        res = self.lp.solve()
        self.lp_s += time.perf_counter() - t0
        self.lps += 1
        self.iterations += res.iterations
        self.solved = rows
        return res

    def conflict_sides(self, rows: frozenset):
        """The sides of ``rows`` (an infeasible LP) that HiGHS's dual ray uses, or ``None`` without a ray.

        A hint only (see :mod:`.conflict`): the caller re-solves the subset before trusting it.
        """
        self.last_ray = None
        if self.solved != rows:  # the cache answered: solve it again to have its ray
            res = self._solve_live(rows)
            if res.status is not Status.INFEASIBLE:
                return None
        ray = self.lp.dual_ray()
        if ray is None:
            return None
        mag = np.abs(ray)
        top = float(mag.max()) if mag.size else 0.0
        if top <= 0.0:
            return None
        owner, out = self.owner, set()
        for r in np.flatnonzero(mag > 1e-9 * top).tolist():
            o = owner.get(r)
            if o is None:
                continue  # a row of the base model: always there
            if self.rho_col is not None:
                out.add(o)
            else:
                out.update(side for side in (2 * o, 2 * o + 1) if side in rows)
        sides = frozenset(out & rows)
        self.last_ray = ray
        return sides

    def farkas_certifies(self, ray: np.ndarray, sides: frozenset) -> bool:
        """Whether ``ray`` proves the base model plus exactly ``sides`` infeasible (Farkas' lemma, checked here).

        For multipliers :math:`w` on the rows :math:`L \\le Ax \\le U` (the base rows and the bank rows of
        ``sides``, the others free) every feasible :math:`x` in the column box :math:`[l, u]` has
        :math:`\\sum_i \\min(w_i L_i, w_i U_i) \\le w^\\top A x = (A^\\top w)^\\top x \\le
        \\sum_j \\max(z_j l_j, z_j u_j)` with :math:`z = A^\\top w`; a left side above the right one
        (by a relative margin) means there is no such :math:`x`.  Both signs of ``ray`` are tried.
        Only without a robustness column (its rows carry ``r``); otherwise ``False`` (the caller re-solves).
        """
        if self.rho_col is not None or ray is None:
            return False
        bank, first = self.bank, self.bank.first_row
        assert bank.thr_lo is not None and bank.thr_hi is not None  # build_bank set them
        # round-off multipliers (on rows the ray does not use) would make the bound -inf: drop them; any
        # multipliers give a valid inequality, so this changes which proofs are found, never their truth
        ray = np.where(np.abs(ray) > 1e-9 * float(np.abs(ray).max(initial=0.0)), ray, 0.0)
        n_live = ray.size
        L = np.full(n_live, -np.inf)
        U = np.full(n_live, np.inf)
        L[:first], U[:first] = self._row_lo, self._row_hi
        e_col, e_row, e_val = self._A_T
        z = np.bincount(e_col, weights=e_val * ray[e_row], minlength=self._col_lo.size)
        for r_live, b_row in self.owner.items():
            if r_live >= n_live:
                continue  # added after the ray's LP: free there
            w = ray[r_live]
            if b_row * 2 in sides:
                L[r_live] = bank.thr_lo[b_row]
            if b_row * 2 + 1 in sides:
                U[r_live] = bank.thr_hi[b_row]
            if w != 0.0:
                assert bank.ptr is not None and bank.cols is not None and bank.vals is not None  # it owns a row
                lo_i, hi_i = bank.ptr[b_row - first], bank.ptr[b_row - first + 1]
                np.add.at(z, bank.cols[lo_i:hi_i], w * bank.vals[lo_i:hi_i])
        for sign in (1.0, -1.0):
            w, zz = sign * ray, sign * z
            with np.errstate(invalid="ignore"):
                row_part = np.where(w > 0, w * L, np.where(w < 0, w * U, 0.0))
                col_part = np.where(zz > 0, zz * self._col_hi, np.where(zz < 0, zz * self._col_lo, 0.0))
            lower, upper = float(row_part.sum()), float(col_part.sum())
            if np.isfinite(lower) and np.isfinite(upper):
                scale = 1.0 + float(np.abs(row_part).sum() + np.abs(col_part).sum())
                if upper < lower - 1e-9 * scale:
                    return True
        return False

    def solve(self, rows: frozenset):
        """The LP with exactly the row sides ``rows`` switched on (cached)."""
        hit = self.cache.get(rows)
        if hit is not None:
            self.cache.move_to_end(rows)
            return hit
        res = self._solve_live(rows)
        out: tuple[Any, Any, list | None]  # (objective, x, signals), all None for an infeasible LP
        if res.status is Status.OPTIMAL and res.x is not None:
            x = res.x
            if self.lazy_cols is not None:
                x = self._least_effort(x)
            t1 = time.perf_counter()
            Y = x[self.y_cols]
            # the signals in node-id order (Monitor.nodes), as lists of floats (fast scalar reads)
            sig = [a.tolist() for a in self.monitor.evaluate(Y, witness=False).signals.values()]
            self.monitor_s += time.perf_counter() - t1
            out = (res.objective, x, sig)
        elif res.status is Status.INFEASIBLE:
            out = (None, None, None)
        elif res.raw_status in _STOPPED:
            raise NodeStopped(f"a node {'QP' if self.quadratic else 'LP'} was stopped ({res.raw_status})")
        else:
            why = f"; {res.message}" if res.message else ""
            raise SolverError(f"a node LP ended with status {res.status} ({res.raw_status}{why})")
        self.cache[rows] = out
        if len(self.cache) > _LP_CACHE_SIZE:
            self.cache.popitem(last=False)
        return out
