"""Per-node output boxes of ``bnb``: what a node's own commitments say about each step, and the faces they rule out.

A committed row side whose face is axis-aligned, :math:`c\\, y_{k,d} \\le v` or
:math:`c\\, y_{k,d} \\ge v` (``c`` its only nonzero coefficient), bounds one output at one
step.  Intersected with the static box :math:`[\\underline y_k, \\overline y_k]` of
:mod:`~mtlmilp.solvers.bnb.bounds` (which holds for every solution), these bounds give the node's box
:math:`B_k(C)`, an outer bound on :math:`y_k` over the node's subtree.  Oblique faces are
left out (an outer bound may ignore them).

**Dead faces.**  Face ``i`` of an unsafe region ``p`` can separate at step ``k`` only if

.. math::

    \\max_{y \\in B_k(C)} a_i^\\top y \\;=\\; \\sum_d \\max(a_{id} \\underline B_{kd}, a_{id} \\overline B_{kd})
    \\;\\ge\\; b_i + \\rho_d ;

a face that fails it by more than :data:`DEAD_TOL` is *dead* at the node: no trajectory of
the subtree takes it.  Its **reason** is the union of the reasons of the sides that set the
bounds it used (for each output ``d`` with :math:`a_{id} \\ne 0`, the upper bound when
:math:`a_{id} > 0`, else the lower; a bound that is the static box's needs no reason), so
:math:`\\{\\ell_i\\} \\cup` reason is a nogood (:mod:`.conflict`): the literal "face ``i``
separates at ``k``" contradicts sides that the reason implies.

The search uses this *fail first*: among the violated undecided ``!p`` instances the walk
meets, one whose faces are all dead refutes the node at once (the instance's reason plus the
faces' reasons is a nogood, a resolution with no children), one with a single live face is
branched on before the least robust instance (its only child is the face forced by the
others' deaths), and the dead faces of any ``!p`` branched on are refuted without an LP.
"""

from __future__ import annotations

import numpy as np

__all__ = ["DEAD_TOL", "StepBoxes"]

#: A face counts as dead only when it misses separating by more than this (the LP's primal
#: feasibility tolerance is 1e-7: a face that only just fails is left to the LP).
DEAD_TOL = 1e-6


class StepBoxes:
    """The axis-aligned bound of every bank row side, and the per-step boxes of a node's sides."""

    def __init__(self, bank, y_lo: np.ndarray, y_hi: np.ndarray, rho: float, margin_column: bool):
        n_tot = bank.first_row + bank.n
        self.bank = bank
        self.rho = rho
        self.y_lo, self.y_hi = y_lo, y_hi
        step = np.full(n_tot, -1, dtype=np.int64)
        dim = np.full(n_tot, -1, dtype=np.int64)
        coef = np.zeros(n_tot)
        for atom, idx in bank.rows.items():
            ks, fs = np.nonzero(idx >= 0)
            if not ks.size:
                continue
            rows = idx[ks, fs]
            a = np.asarray(bank.A[atom])[ks, fs]  # (m, p)
            nz = a != 0
            axis = nz.sum(axis=1) == 1
            d = np.argmax(nz, axis=1)
            step[rows] = ks
            dim[rows[axis]] = d[axis]
            coef[rows[axis]] = a[axis, d[axis]]
        # the side's own value: with a margin column the sides hold b itself, the margin is r >= rho_d
        shift = rho if margin_column else 0.0
        hi_val = np.where(coef != 0, (bank.thr_hi - shift) / np.where(coef != 0, coef, 1.0), np.nan)
        lo_val = np.where(coef != 0, (bank.thr_lo + shift) / np.where(coef != 0, coef, 1.0), np.nan)
        # packed side 2r (lo: c y >= v) and 2r + 1 (hi: c y <= v); an upper bound on y_d when
        # (hi and c > 0) or (lo and c < 0)
        self.side_step = np.repeat(step, 2)
        self.side_dim = np.repeat(np.where(coef != 0, dim, -1), 2)
        self.side_val = np.column_stack([lo_val, hi_val]).reshape(-1)
        self.side_upper = np.column_stack([coef < 0, coef > 0]).reshape(-1)

    def boxes(self, rows: frozenset):
        """``(lo, hi, sides)``: the node's per-step boxes (copies of the static box, tightened) and the
        axis-aligned sides used, as an int array (``None`` when no side tightens anything)."""
        if not rows:
            return self.y_lo, self.y_hi, None
        s = np.fromiter(rows, dtype=np.int64, count=len(rows))
        s = s[self.side_dim[s] >= 0]
        if not s.size:
            return self.y_lo, self.y_hi, None
        lo, hi = self.y_lo.copy(), self.y_hi.copy()
        k, d, v, up = self.side_step[s], self.side_dim[s], self.side_val[s], self.side_upper[s]
        np.minimum.at(hi, (k[up], d[up]), v[up])
        np.maximum.at(lo, (k[~up], d[~up]), v[~up])
        return lo, hi, s

    def dead_faces(self, atom, ks: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """``dead[m, i]``: face ``i`` of unsafe ``atom`` cannot separate at step ``ks[m]`` inside the boxes."""
        bank = self.bank
        A = np.asarray(bank.A[atom])[ks]          # (m, faces, p)
        b = np.asarray(bank.b[atom])[ks]          # (m, faces)
        L, H = lo[ks][:, None, :], hi[ks][:, None, :]
        with np.errstate(invalid="ignore"):
            part = np.maximum(A * L, A * H)
        mx = np.where(A != 0, part, 0.0).sum(axis=2)
        return bank.can_separate[atom][ks] & (mx < b + self.rho - DEAD_TOL)

    def binding_sides(self, atom, k: int, face: int, lo, hi, sides: np.ndarray) -> list:
        """The sides among ``sides`` that set the bounds face ``face`` of ``atom`` at step ``k`` was judged on."""
        a = np.asarray(self.bank.A[atom])[k, face]
        out = []
        at_k = sides[self.side_step[sides] == k]
        for d in np.flatnonzero(a).tolist():
            upper = a[d] > 0
            bound = hi[k, d] if upper else lo[k, d]
            static = self.y_hi[k, d] if upper else self.y_lo[k, d]
            if bound == static:
                continue  # the static box: holds for every solution
            cand = at_k[(self.side_dim[at_k] == d) & (self.side_upper[at_k] == upper)]
            vals = self.side_val[cand]
            out.append(int(cand[np.argmin(vals) if upper else np.argmax(vals)]))
        return out
