"""The robustness-based MILP encoding of BluSTL (Raman et al., CDC 2014): ``encoding="robustness"``.

A continuous variable ``r_{phi,k}`` stands for the robustness of every
subformula instance the root needs, and every min or max is encoded exactly
(both directions) with one binary per operand::

    r = min(o_1 .. o_m):   p in {0,1}^m, sum p = 1,
                           r <= o_j,   r >= o_j - M_j (1 - p_j),   M_j = hi(o_j) - lo(r)
    r = max(o_1 .. o_m):   r >= o_j,   r <= o_j + M_j (1 - p_j),   M_j = hi(r) - lo(o_j)

    region p:   r = min_i (b_i - a_i.y_k)          !p: r = max_i (a_i.y_k - b_i)
    a.y <= c:   r = c - a.y_k  (an expression, no variable)
    &, G:       min over the operands / the window;   |, F: max
    l U r:      pre_{k,0} = +inf, pre_{k,d} = min(pre_{k,d-1}, r_l(k+d-1)),
                r_U(k) = max_{d in [a,b]} min(r_r(k+d), pre_{k,d})
    l R r:      the dual, with max/min exchanged
    root:       r_{phi,0} >= rho_d

The bounds ``lo``/``hi`` of every expression are propagated bottom-up from
the output bounds, so each big-M is per row.  Regions are not shrunk or
bloated here: the threshold ``rho_d`` sits on the root.  This encoding has
many more binaries than :mod:`mtlmilp.encoding.boolean` (one per operand of
every min/max, conjunctions included) and is the baseline of the paper's
Table 1.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import EncodingError
from ..geometry import RegionSchedule
from ..logic import Always, And, Constant, Eventually, LinearPredicate, Not, Or, Region, Release, Until
from ..logic.transform import interval_steps
from ..logic.instances import window
from .model import MilpBuilder
from .predicates import RowSink, atom_halfspaces, box_extremes


@dataclass(frozen=True)
class Expr:
    """A linear expression ``sum vals * cols + const`` with bounds ``[lo, hi]``; ``cols`` empty for constants."""

    cols: tuple[int, ...]
    vals: tuple[float, ...]
    const: float
    lo: float
    hi: float

    @staticmethod
    def constant(value: float) -> "Expr":
        return Expr((), (), value, value, value)

    @staticmethod
    def column(col: int, lo: float, hi: float) -> "Expr":
        return Expr((col,), (1.0,), 0.0, lo, hi)


class RobustnessEncoder:
    """Adds BluSTL's robustness encoding of an NNF formula to a builder."""

    def __init__(self, builder: MilpBuilder, y: np.ndarray, y_lo, y_hi, regions, output_names, dt: float,
                 horizon_steps: int):
        self.builder = builder
        self.y = y
        self.y_lo = np.broadcast_to(np.asarray(y_lo, dtype=float), y.shape)
        self.y_hi = np.broadcast_to(np.asarray(y_hi, dtype=float), y.shape)
        self.regions = regions
        self.output_names = tuple(output_names)
        self.dt = dt
        self.N = horizon_steps
        self.sink = RowSink()
        self._memo: dict[tuple[object, int], Expr] = {}
        self._uniform = bool(np.array_equal(self.y_lo, np.broadcast_to(self.y_lo[0], self.y_lo.shape))
                             and np.array_equal(self.y_hi, np.broadcast_to(self.y_hi[0], self.y_hi.shape)))
        self._face_cache: dict[tuple[object, int], list] = {}

    # --- min / max of expressions -------------------------------------------------
    def _extreme(self, ops: list[Expr], kind: str) -> Expr:
        """``min`` or ``max`` of expressions, exact, with one binary per operand."""
        if kind == "min":
            ops = [o for o in ops if o.lo != math.inf or o.cols]  # +inf operands drop out
            if any(not o.cols and o.const == -math.inf for o in ops):
                return Expr.constant(-math.inf)
            if not ops:
                return Expr.constant(math.inf)
        else:
            ops = [o for o in ops if o.hi != -math.inf or o.cols]
            if any(not o.cols and o.const == math.inf for o in ops):
                return Expr.constant(math.inf)
            if not ops:
                return Expr.constant(-math.inf)
        if len(ops) == 1:
            return ops[0]
        if kind == "min":
            lo, hi = min(o.lo for o in ops), min(o.hi for o in ops)
        else:
            lo, hi = max(o.lo for o in ops), max(o.hi for o in ops)
        if not (math.isfinite(lo) and math.isfinite(hi)):
            raise EncodingError("the robustness encoding needs bounded outputs: give state bounds for every output")
        r = int(self.builder.add_vars(1, lo, hi, name="rho")[0])
        p = self.builder.add_vars(len(ops), 0.0, 1.0, integer=True, name="rho_choice")
        self.sink.add(p, np.ones(len(ops)), 1.0, 1.0)
        for o, pj in zip(ops, p):
            cols = [r, *o.cols]
            vals = [1.0, *(-v for v in o.vals)]
            if kind == "min":
                M = o.hi - lo
                self.sink.add(cols, vals, -np.inf, o.const)                      # r <= o
                self.sink.add(cols + [int(pj)], vals + [-M], o.const - M, np.inf)  # r >= o - M(1-p)
            else:
                M = hi - o.lo
                self.sink.add(cols, vals, o.const, np.inf)                       # r >= o
                self.sink.add(cols + [int(pj)], vals + [M], -np.inf, o.const + M)  # r <= o + M(1-p)
        return Expr.column(r, lo, hi)

    def _faces(self, node, k: int) -> list[tuple[np.ndarray, float, np.ndarray, float, float]]:
        """Per face ``(a, b, nonzeros, min a.y, max a.y)`` at step ``k`` (cached; the bounds are often uniform)."""
        key = (node, -1 if self._uniform else k)
        if (isinstance(node, Region) and isinstance(self.regions, RegionSchedule)
                and node.name in self.regions.changing):
            key = (node, k)  # a region that changes over time: its faces at this step
        faces = self._face_cache.get(key)
        if faces is None:
            hs = atom_halfspaces(node, self.regions, self.output_names, k)
            faces = []
            for a, b in zip(hs.A, hs.b):
                mn, mx = box_extremes(a, self.y_lo[k], self.y_hi[k])
                faces.append((a, b, np.flatnonzero(a), mn, mx))
            self._face_cache[key] = faces
        return faces

    def _face_exprs(self, node, k: int, sign: float) -> list[Expr]:
        out = []
        for a, b, nz, mn, mx in self._faces(node, k):
            # sign = +1: b - a.y ;  sign = -1: a.y - b
            if sign > 0:
                out.append(Expr(tuple(self.y[k, nz]), tuple(-a[nz]), b, b - mx, b - mn))
            else:
                out.append(Expr(tuple(self.y[k, nz]), tuple(a[nz]), -b, mn - b, mx - b))
        return out

    # --- formulas ------------------------------------------------------------
    def encode(self, f, k: int = 0) -> Expr:
        key = (f, k)
        if key not in self._memo:
            self._memo[key] = self._encode(f, k)
        return self._memo[key]

    def _encode(self, f, k: int) -> Expr:
        if isinstance(f, Constant):
            return Expr.constant(math.inf if f.value else -math.inf)
        if isinstance(f, Region):
            return self._extreme(self._face_exprs(f, k, +1.0), "min")
        if isinstance(f, Not):
            return self._extreme(self._face_exprs(f.operand, k, -1.0), "max")
        if isinstance(f, LinearPredicate):
            (e,) = self._face_exprs(f, k, +1.0)
            return e
        if isinstance(f, And):
            return self._extreme([self.encode(f.left, k), self.encode(f.right, k)], "min")
        if isinstance(f, Or):
            return self._extreme([self.encode(f.left, k), self.encode(f.right, k)], "max")
        if not isinstance(f, (Always, Eventually, Until, Release)):  # before reading an interval it may not have
            raise EncodingError(f"the robustness encoding has no case for {type(f).__name__}")
        lo, hi = interval_steps(f.interval, self.dt)
        steps = window(k, lo, hi, self.N)
        if isinstance(f, Always):
            return self._extreme([self.encode(f.operand, j) for j in steps], "min")
        if isinstance(f, Eventually):
            return self._extreme([self.encode(f.operand, j) for j in steps], "max")
        # Until or Release
        inner, outer = ("min", "max") if isinstance(f, Until) else ("max", "min")
        identity = Expr.constant(math.inf if inner == "min" else -math.inf)
        prefix = identity  # pre_{k,0}
        terms = []
        last = steps[-1] if len(steps) else k - 1
        for j in range(k, last + 1):
            if j >= k + lo:
                terms.append(self._extreme([self.encode(f.right, j), prefix], inner))
            prefix = self._extreme([prefix, self.encode(f.left, j)], inner)
        return self._extreme(terms, outer)

    def require(self, f, rho_d: float) -> Expr:
        """Encode ``f`` at step 0 and add ``r_{f,0} >= rho_d``."""
        root = self.encode(f, 0)
        if not root.cols:
            if root.const < rho_d:
                col = self.builder.add_vars(1, 0.0, 0.0, name="false")
                self.sink.add(col, [1.0], 1.0, np.inf)
        else:
            self.sink.add(list(root.cols), list(root.vals), rho_d - root.const, np.inf)
        return root
