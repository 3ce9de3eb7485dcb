"""The Boolean MILP encoding of an NNF formula (``encoding="boolean"``).

One-directional ("the formula holds if the binaries say so") and monotone,
which is exact for NNF: a formula holds with robustness ``>= rho_d`` iff it
holds on the tightened atoms (shrunk safe regions, bloated unsafe regions,
``a.y <= c - rho_d``).  Every subformula instance ``(phi, k)`` is encoded
under a *guard* ``g`` (a 0/1 column, or the constant 1 at the root and
below conjunctions only) that means "phi must hold at step k"::

    atom p (safe)          A_p y_k <= b_p - rho_d + M (1 - g)            no binary when g = 1
    !p (unsafe)            w in {0,1}^f, sum_i w_i >= g,
                           a_i.y_k >= b_i + rho_d - M_i (1 - w_i)
    f & g, G[a,b] f        every operand instance under the same guard   no new variable
    f | g                  b_l + b_r >= g, operands under b_l, b_r       binaries
    F[a,b] f               sum_{j in W_k} b_j >= g, f at j under b_j     binaries
    l U[a,b] r             sum_j c_j = g (one-hot release point j),
                           r at j under c_j, l at i under h_i = sum_{j>i} c_j
    l R[a,b] r             one-hot over "l first holds at i" (i in [k, k+b)) or "never":
                           l at i under c_i, r at j under g - sum_{i<j} c_i

with ``W_k = [k+a, k+b]`` cut at ``N``; an empty window makes ``G``/``R``
true and ``F``/``U`` false.  The ``h`` columns are continuous but take 0/1
values whenever the binaries do.  Big-M values come per row from the output
bounds (:mod:`mtlmilp.encoding.predicates`).  The whole model is

    min  J(u)   s.t.  dynamics, bounds, and the rows above with the root guard = 1.
"""

from __future__ import annotations

import numpy as np

from ..errors import EncodingError
from ..logic import Always, And, Constant, Eventually, LinearPredicate, Not, Or, Region, Release, Until
from ..logic.transform import interval_steps
from ..logic.instances import window
from .model import MilpBuilder
from .predicates import AtomEncoder


class BooleanEncoder:
    """Adds the Boolean encoding of ``formula`` (NNF) at step 0 to a builder."""

    def __init__(self, builder: MilpBuilder, atoms: AtomEncoder, dt: float, horizon_steps: int):
        self.builder = builder
        self.atoms = atoms
        self.dt = dt
        self.N = horizon_steps

    def _binaries(self, n: int) -> np.ndarray:
        return self.builder.add_vars(n, 0.0, 1.0, integer=True, name="choice")

    def _sum_at_least(self, cols, guard: int | None) -> None:
        """``sum(cols) >= guard`` (or ``>= 1``)."""
        cols = np.asarray(cols, dtype=np.int64)
        if guard is None:
            self.atoms.sink.add(cols, np.ones(cols.size), 1.0, np.inf)
        else:
            self.atoms.sink.add(np.append(cols, guard), np.append(np.ones(cols.size), -1.0), 0.0, np.inf)

    def _sum_equal(self, cols, guard: int | None) -> None:
        cols = np.asarray(cols, dtype=np.int64)
        if guard is None:
            self.atoms.sink.add(cols, np.ones(cols.size), 1.0, 1.0)
        else:
            self.atoms.sink.add(np.append(cols, guard), np.append(np.ones(cols.size), -1.0), 0.0, 0.0)

    def _column(self, plus=(), minus=(), guard: int | None = None, with_guard: bool = False) -> int:
        """A continuous column ``h = sum(plus) - sum(minus) (+ guard, or + 1 when guard is None)``.

        ``h`` is 0/1 whenever the binaries it sums are, so it can guard rows.
        """
        col = int(self.builder.add_vars(1, 0.0, 1.0, name="guard")[0])
        cols = [col, *plus, *minus]
        vals = [1.0] + [-1.0] * len(plus) + [1.0] * len(minus)
        rhs = 0.0
        if with_guard:
            if guard is None:
                rhs = 1.0
            else:
                cols.append(guard)
                vals.append(-1.0)
        self.atoms.sink.add(cols, vals, rhs, rhs)
        return col

    def encode(self, f, k: int = 0, guard: int | None = None) -> None:
        if isinstance(f, Constant):
            if not f.value:
                self.atoms.false(guard)
            return
        if isinstance(f, (Region, LinearPredicate)):
            self.atoms.safe(f, k, guard)
            return
        if isinstance(f, Not):
            self.atoms.unsafe(f, k, guard)
            return
        if isinstance(f, And):
            self.encode(f.left, k, guard)
            self.encode(f.right, k, guard)
            return
        if isinstance(f, Or):
            b = self._binaries(2)
            self._sum_at_least(b, guard)
            self.encode(f.left, k, int(b[0]))
            self.encode(f.right, k, int(b[1]))
            return
        if not isinstance(f, (Always, Eventually, Until, Release)):  # before reading an interval it may not have
            raise EncodingError(f"the Boolean encoding has no case for {type(f).__name__}")
        lo, hi = interval_steps(f.interval, self.dt)
        steps = window(k, lo, hi, self.N)
        if isinstance(f, Always):
            for j in steps:
                self.encode(f.operand, j, guard)
            return
        if isinstance(f, Eventually):
            if len(steps) == 0:
                self.atoms.false(guard)
                return
            if len(steps) == 1:
                self.encode(f.operand, steps[0], guard)
                return
            b = self._binaries(len(steps))
            self._sum_at_least(b, guard)
            for j, bj in zip(steps, b):
                self.encode(f.operand, j, int(bj))
            return
        if isinstance(f, Until):
            if len(steps) == 0:
                self.atoms.false(guard)
                return
            c = self._binaries(len(steps))
            self._sum_equal(c, guard)
            for j, cj in zip(steps, c):
                self.encode(f.right, j, int(cj))
            # l must hold at i in [k, j) for the chosen j: guard h_i = sum_{j > i} c_j.
            for i in range(k, steps[-1]):
                later = [int(cj) for j, cj in zip(steps, c) if j > i]
                # Every release point after i: the sum is the guard itself.
                h = guard if len(later) == len(steps) else self._column(plus=later)
                self.encode(f.left, i, h)
            return
        if isinstance(f, Release):  # the last temporal case
            if len(steps) == 0:
                return
            # choices: l first holds at i in [k, last) ... or never (r on the whole window)
            firsts = list(range(k, steps[-1]))
            c = self._binaries(len(firsts) + 1)
            self._sum_equal(c, guard)
            for i, ci in zip(firsts, c):
                self.encode(f.left, i, int(ci))
            for j in steps:
                earlier = [int(ci) for i, ci in zip(firsts, c) if i < j]
                g = self._column(minus=earlier, guard=guard, with_guard=True) if earlier else guard
                self.encode(f.right, j, g)
