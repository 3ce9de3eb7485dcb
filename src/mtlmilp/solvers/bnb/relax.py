"""A convex relaxation of the undecided disjunctions of ``bnb``'s node LP (the disjunctive hull, added lazily).

A node's LP holds only the committed rows, so an undecided disjunction adds nothing to its bound
(for ``max_robustness`` the robustness column stays at its cap).  This module gives every
*globally required* disjunctive instance -- one the formula requires whatever is decided: reached
from :math:`(\\varphi, 0)` through ``&`` and ``G`` only -- the convex hull of its alternatives
within the static output box (Balas' disjunctive programming; the perspective formulation of
Marcucci & Tedrake 2019), as extra LP rows and columns.

**Alternatives as polyhedra.**  An instance ``|``, ``F[a,b]`` or ``U[a,b]`` (and ``!p`` with
``relaxation="hull-all"``) is flattened into alternatives :math:`A`, each an outer bound of one
way to satisfy it: a set of *conjuncts* :math:`a^\\top y_j + m \\le c` (a face of a safe atom
at step ``j``, or for ``!p`` a separating face :math:`-a_i^\\top y_k + m \\le -b_i`), with the
margin :math:`m = \\rho_d` (or the robustness column ``r`` for ``max_robustness``).  Nested
``|``/``F`` are flattened; ``&``/``G`` take the union of their conjuncts; anything else inside
an alternative (``!p``, a nested ``U``) is left out, which only enlarges it.  An alternative with
no conjunct would make the hull trivial: such an instance gets no relaxation.

**The hull.**  With :math:`B_j = [\\underline y_j, \\overline y_j]` the static box of
:mod:`mtlmilp.solvers.bnb.bounds` (every solution's outputs lie in it) and :math:`S_A = \\{(Y, r) : Y \\in B,
r \\in [\\rho_d, \\bar\\rho], \\text{the conjuncts of } A\\}`, the rows and columns

.. math::

    \\sum_A \\lambda_A = 1,\\ \\lambda \\ge 0, \\qquad
    \\lambda_A \\underline y_j \\le z_{A,j} \\le \\lambda_A \\overline y_j, \\qquad
    a^\\top z_{A,j} + r_A \\le c\\, \\lambda_A, \\qquad
    \\rho_d \\lambda_A \\le r_A \\le \\bar\\rho\\, \\lambda_A, \\qquad r \\le \\textstyle\\sum_A r_A,

    y_j - \\textstyle\\sum_{A \\ni j} z_{A,j} \\in (1 - \\Lambda_j) B_j, \\quad
    \\Lambda_j = \\textstyle\\sum_{A \\ni j} \\lambda_A

(the alternatives that do not constrain step ``j`` contribute a point of :math:`\\Lambda` times
:math:`B_j`, a convex set) describe :math:`\\operatorname{conv} \\bigcup_A S_A` projected on
:math:`(Y, r)`; for the L1 and quadratic objectives :math:`r_A = \\rho_d \\lambda_A` and no ``r``.
*Valid*: a trajectory of the node's subtree satisfies the instance with robustness
:math:`\\ge \\rho` (``max_robustness``: :math:`r = \\min(\\rho, \\bar\\rho)`), so some
alternative's conjuncts hold with that margin and :math:`(Y, r) \\in S_A` -- the rows never cut
off a solution, at any node (the instance is required everywhere), and the node's LP value stays
a lower bound.  Infeasibility proofs and nogoods stay sound too: the rows are implied by the
formula alone, so they need no literals (:mod:`.conflict` treats them as base rows).

**Laziness.**  A block enters the live LP the first time a node's LP point violates its
instance (robustness below the node's threshold) and stays (it is valid everywhere); the LP
cache is cleared then, since cached values came from the weaker LP.
"""

from __future__ import annotations

from typing import cast

import numpy as np

from .kinds import K_AND, K_ATOM, K_CONST, K_F, K_G, K_NOT, K_OR, K_U

__all__ = ["RELAXATIONS", "DisjunctiveHull"]

#: ``relaxation=`` values of :func:`mtlmilp.solvers.bnb.solve_bnb`: ``step`` only the instances whose
#: alternatives all constrain the instance's own step (``G (p1 | ... | pm)``), ``hull`` also ``F``,
#: ``U`` and ``|`` across steps, ``hull-all`` also ``!p``; ``auto`` is ``step`` for ``max_robustness``
#: and ``off`` otherwise (measured: docs/benchmarks/bnb_search.md).
RELAXATIONS = ("auto", "off", "step", "hull", "hull-all")


def resolve_relaxation(relaxation: str, maximises_robustness: bool) -> str:
    """The relaxation ``auto`` stands for (see :data:`RELAXATIONS`)."""
    if relaxation == "auto":
        return "step" if maximises_robustness else "off"
    return relaxation

#: An instance with more alternatives, or more conjunct-steps in all, gets no relaxation (LP size).
MAX_ALTERNATIVES = 64
MAX_ALT_STEPS = 256


class DisjunctiveHull:
    """The hull blocks of the globally required disjunctive instances, added to the live LP on demand."""

    def __init__(self, walk, bank, lp, y_lo: np.ndarray, y_hi: np.ndarray, rho_d: float,
                 rho_col: int | None, rho_cap: float | None, with_not: bool = False, same_step: bool = False):

        self.walk, self.bank, self.lp = walk, bank, lp
        self.y_lo, self.y_hi = y_lo, y_hi
        self.rho_d, self.rho_col, self.rho_cap = rho_d, rho_col, rho_cap
        self.with_not = with_not
        self.same_step = same_step
        self.T = walk.N + 1
        # step: only | (its alternatives may all sit at its own step; _add checks) and !p
        kinds = ({K_OR} if same_step else {K_OR, K_F, K_U}) | ({K_NOT} if with_not else set())
        self.pending: list[tuple[int, int]] = []  # (g, k) not yet in the LP
        self.blocks = 0
        self.rows_added = 0
        self.cols_added = 0
        seen: set = set()
        stack = [(walk.root, 0)]
        while stack:
            g, k = stack.pop()
            key = g * self.T + k
            if key in seen:
                continue
            seen.add(key)
            kd = walk.kind[g]
            if kd == K_AND:
                stack += [(walk.left[g], k), (walk.right[g], k)]
            elif kd == K_G:
                a, b = walk.win[g][k]
                stack += [(walk.left[g], j) for j in range(a, b)]
            elif kd in kinds:
                self.pending.append((g, k))

    # -- alternatives ---------------------------------------------------------------------------------
    def _faces(self, g: int, k: int):
        """The conjuncts ``(step, a, c)`` of safe atom node ``g`` at ``k`` (``a . y_k + m <= c``)."""
        atom = self.walk.atom[g]
        A = self.bank.A.get(atom)
        if A is None or self.bank.rows[atom][k, 0] < 0:
            return []
        b = self.bank.b[atom][k]
        return [(k, A[k][i], float(b[i])) for i in range(A.shape[1]) if np.isfinite(b[i]) and np.any(A[k][i])]

    def _conj(self, g: int, k: int):
        """Conjuncts every solution of ``g`` at ``k`` satisfies (an outer bound), or ``None`` if it cannot hold."""
        walk = self.walk
        kd = walk.kind[g]
        if kd == K_ATOM:
            return self._faces(g, k)
        if kd == K_CONST:
            return [] if walk.formulas[g].value else None
        if kd == K_AND:
            left, right = self._conj(walk.left[g], k), self._conj(walk.right[g], k)
            return None if left is None or right is None else left + right
        if kd == K_G:
            out = []
            a, b = walk.win[g][k]
            for j in range(a, b):
                c = self._conj(walk.left[g], j)
                if c is None:
                    return None
                out += c
            return out
        return []  # !p, |, F, U, R inside an alternative: left out (an outer bound)

    def _alts(self, g: int, k: int):
        """The alternatives (lists of conjuncts) of ``g`` at ``k``; impossible ones dropped."""
        walk = self.walk
        kd = walk.kind[g]
        if kd == K_OR:
            return self._alts(walk.left[g], k) + self._alts(walk.right[g], k)
        if kd == K_F:
            a, b = walk.win[g][k]
            out = []
            for j in range(a, b):
                out += self._alts(walk.left[g], j)
                if len(out) > MAX_ALTERNATIVES:
                    return out
            return out
        if kd == K_U:
            a, b = walk.win[g][k]
            out = []
            if a >= b:
                return out  # the window is past the horizon: no release point
            pre: list | None = []
            for i in range(k, a):
                c = self._conj(walk.left[g], i)
                pre = None if c is None or pre is None else pre + c
            for j in range(a, b):
                if pre is None:
                    break
                out += [alt + pre for alt in self._alts(walk.right[g], j)]
                c = self._conj(walk.left[g], j)
                pre = None if c is None else pre + c
                if len(out) > MAX_ALTERNATIVES:
                    return out
            return out
        if kd == K_NOT and self.with_not:
            atom = walk.atom[g]
            A = self.bank.A.get(atom)
            if A is None or self.bank.rows[atom][k, 0] < 0:
                return [[]]
            b = self.bank.b[atom][k]
            return [[(k, -A[k][i], -float(b[i]))] for i in np.flatnonzero(self.bank.can_separate[atom][k]).tolist()]
        c = self._conj(g, k)
        return [] if c is None else [c]

    # -- the LP block ---------------------------------------------------------------------------------
    def add_violated(self, sig, thr: float) -> int:
        """Add the blocks of the pending instances whose robustness ``sig[g][k]`` is below ``thr``; how many."""
        added = 0
        keep = []
        for g, k in self.pending:
            if sig[g][k] < thr:
                added += self._add(g, k)
            else:
                keep.append((g, k))
        self.pending = keep
        if added:
            self.lp.invalidate()
        return added

    def _fits(self, alt) -> bool:
        """False when the axis-aligned conjuncts of ``alt`` (margin ``rho_d``) leave the static box empty."""
        lo: dict[tuple[int, int], float] = {}
        hi: dict[tuple[int, int], float] = {}
        for j, a, c in alt:
            nz = np.flatnonzero(a)
            if nz.size != 1:
                continue
            d = int(nz[0])
            v = (c - self.rho_d) / a[d]
            if a[d] > 0:
                hi[j, d] = min(hi.get((j, d), self.y_hi[j, d]), v)
            else:
                lo[j, d] = max(lo.get((j, d), self.y_lo[j, d]), v)
        for (j, d), h in hi.items():
            if h < lo.get((j, d), self.y_lo[j, d]) - 1e-9:
                return False
        for (j, d), low in lo.items():
            if low > self.y_hi[j, d] + 1e-9:
                return False
        return True

    def _add(self, g: int, k: int) -> int:
        alts = [a for a in self._alts(g, k) if self._fits(a)]
        if not alts or len(alts) > MAX_ALTERNATIVES or any(not a for a in alts):
            return 0
        steps_of = [sorted({j for j, _, _ in a}) for a in alts]
        if sum(len(s) for s in steps_of) > MAX_ALT_STEPS:
            return 0
        touched = sorted(set().union(*map(set, steps_of)))
        if self.same_step and touched != [k]:
            return 0
        y_lo, y_hi = self.y_lo, self.y_hi
        if not (np.isfinite(y_lo[touched]).all() and np.isfinite(y_hi[touched]).all()):
            return 0
        y_cols = self.lp.y_cols
        p = y_lo.shape[1]
        rob = self.rho_col is not None
        # columns: lambda_A, then z_{A,j} (p each), then s_A = r_A - rho_d lambda_A (r_A <= cap lambda_A is
        # left out: the faces bound s_A by lambda_A already, and a valid relaxation may be looser)
        n_alt = len(alts)
        z_index = {}
        n = n_alt
        for ai, steps in enumerate(steps_of):
            for j in steps:
                z_index[ai, j] = n
                n += p
        lo = np.full(n + (n_alt if rob else 0), -np.inf)
        hi = np.full(lo.size, np.inf)
        lo[:n_alt], hi[:n_alt] = 0.0, 1.0
        if rob:  # s_A = r_A - rho_d lambda_A >= 0: a column bound instead of a row
            lo[n:], hi[n:] = 0.0, cast(float, self.rho_cap) - self.rho_d  # set together with rho_col
        cols = self.lp.add_cols(lo, hi)
        lam = cols[:n_alt]
        R, C, V, L, U = [], [], [], [], []
        row = 0

        def emit(entries, lo_v, hi_v):
            nonlocal row
            for c, v in entries:
                R.append(row)
                C.append(int(c))
                V.append(float(v))
            L.append(lo_v)
            U.append(hi_v)
            row += 1

        emit([(c, 1.0) for c in lam], 1.0, 1.0)
        for ai, alt in enumerate(alts):
            la = lam[ai]
            m_entries = [(cols[n + ai], 1.0)] if rob else []
            # axis-aligned conjuncts already bound a coordinate more tightly than the box: no box row there
            covered = set()
            for j, a, c in alt:
                zc = cols[z_index[ai, j]: z_index[ai, j] + p]
                nz = np.flatnonzero(a)
                entries = [(zc[d], a[d]) for d in nz.tolist()]
                emit(entries + m_entries + [(la, self.rho_d - c)], -np.inf, 0.0)
                if nz.size == 1:
                    d = int(nz[0])
                    bound = (c - self.rho_d) / a[d]
                    if a[d] > 0 and bound <= y_hi[j, d]:
                        covered.add((j, d, 1))
                    elif a[d] < 0 and bound >= y_lo[j, d]:
                        covered.add((j, d, 0))
            for j in steps_of[ai]:
                zc = cols[z_index[ai, j]: z_index[ai, j] + p]
                for d in range(p):
                    if (j, d, 0) not in covered:
                        emit([(zc[d], 1.0), (la, -y_lo[j, d])], 0.0, np.inf)
                    if (j, d, 1) not in covered:
                        emit([(zc[d], 1.0), (la, -y_hi[j, d])], -np.inf, 0.0)
        if rob:
            # r <= sum_A r_A = rho_d + sum_A s_A
            emit([(cols[n + ai], 1.0) for ai in range(n_alt)] + [(self.rho_col, -1.0)], -self.rho_d, np.inf)
        for j in touched:
            users = [ai for ai in range(n_alt) if (ai, j) in z_index]
            every = len(users) == n_alt  # Lambda_j = 1: y_j is the sum of the copies
            for d in range(p):
                entries = [(y_cols[j][d], 1.0)] + [(cols[z_index[ai, j] + d], -1.0) for ai in users]
                if every:
                    emit(entries, 0.0, 0.0)
                else:
                    emit(entries + [(lam[ai], y_lo[j, d]) for ai in users], y_lo[j, d], np.inf)
                    emit(entries + [(lam[ai], y_hi[j, d]) for ai in users], -np.inf, y_hi[j, d])
        self.lp.add_rows(np.asarray(R), np.asarray(C), np.asarray(V), np.asarray(L), np.asarray(U))
        self.blocks += 1
        self.rows_added += row
        self.cols_added += int(cols.size)
        return 1
