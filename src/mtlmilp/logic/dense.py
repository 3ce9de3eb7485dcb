"""Robustness over dense time: a certified lower bound, between the samples too.

The sampled monitor (:mod:`mtlmilp.logic.monitor`) judges a trajectory at
``t = k dt`` only.  Here the signal is the system's path ``y(t)`` for every
``t`` in ``[0, T]``, ``T = N dt`` (:mod:`mtlmilp.systems.intersample`), and the
semantics is the usual continuous-time one, with windows in seconds and cut
at ``T``::

    rho(p, t)          = margin of y(t) in O(p)         (-margin for !p, c - a.y(t) for a linear atom)
    rho(G[a,b] f, t)   = inf_{t' in [t+a, t+b] ∩ [0,T]} rho(f, t')          F: sup
    rho(l U[a,b] r, t) = sup_{t' in W(t)} min(rho(r, t'), inf_{t'' in [t, t')} rho(l, t''))
    rho(l R[a,b] r, t) = inf_{t' in W(t)} max(rho(r, t'), sup_{t'' in [t, t')} rho(l, t''))

(empty ``inf`` = +inf, empty ``sup`` = -inf, as in the sampled monitor).

**What is computed.**  For every NNF subformula ``f`` two signals:

* ``P[k] <= rho(f, k dt)``, at the samples ``k = 0 .. N``;
* ``I[k] <= inf_{t in [k dt, (k+1) dt]} rho(f, t)``, on the closed sample
  intervals ``k = 0 .. N-1``.

The value reported is ``P[0]`` of the root.  Rules (steps ``lo = a/dt``,
``hi = b/dt``; "end" is ``min(k+hi, N)``, or ``N`` when unbounded):

* atoms: ``P`` exact at the sample; ``I`` from the path's certified piece
  bounds: a safe region ``min_faces min_pieces`` of the slack lower bounds
  (exact for the margin), an unsafe region ``min_pieces max_rows`` of the
  lower bounds of ``d.y - c`` over the rows of :func:`separating_rows` (each
  row's value is below ``-margin``, and ``max_r min <= min max_r``), a linear
  atom ``min_pieces``;
* ``&``: min of the operands' bounds (exact: ``inf min = min inf``); ``|``: max
  (``inf max >= max inf``);
* ``G`` (a *for all*: bounds must cover the window): ``P[k]`` = min of ``I[j]``
  over the intervals ``j in [k+lo, end-1]`` that cover ``[k+lo, end]``, or
  ``P[k+lo]`` when that window is one point; ``I[k]`` = min of ``I[j]``,
  ``j in [k+lo, min(k+hi, N-1)]``, which covers ``∪_{t in [k,k+1]} W(t)``;
* ``F`` (an *exists*: only witnesses that lie in the window for every ``t``
  count): ``P[k]`` = max of ``P[j]``, ``j in [k+lo, end]``; ``I[k]`` = max of
  the samples ``P[j]``, ``j in [k+1+lo, end]`` (inside ``W(t)`` for every
  ``t in [k, k+1]``), and of the shifted intervals ``I[k+lo]`` (the point
  ``t+a``) and ``I[k+hi]`` (the point ``t+b``) when they lie inside ``[0, T]``;
* ``U``: candidates ``t'`` as for ``F`` (samples ``j`` for ``P``; samples
  ``j >= k+1+lo`` and the shift ``t+a`` for ``I``), each with ``l`` bounded by
  the intervals that cover ``[t, t')``;
* ``R``: like ``G`` over the right operand's intervals, each relaxed by the
  left operand at the samples that surely lie in ``[t, t')``.

Each rule only takes a min over a *superset* of the window (for all) or a max
over a *subset* (exists), of quantities that are themselves lower bounds, so
by induction ``P`` and ``I`` are lower bounds of the dense robustness of the
path: ``robustness_continuous <= rho over dense time``.  The same induction
with the fine-grid semantics shows that the value is also never above the
sampled robustness evaluated on any finer grid that contains the samples
(``dt / M``): that is what the tests check against an independent evaluation.
It is exact up to the piece bounds for formulas whose dense value is decided
by ``G``/``&`` over atoms (the typical "always avoid"), and conservative where
an *exists* would be attained between samples.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence, cast

import numpy as np

from ..errors import SpecError, TrajectoryError
from ..geometry import Polytope, RegionSchedule
from .ast import Always, And, Constant, Eventually, Formula, LinearPredicate, Not, Or, Region, Release, Until
from .transform import check_regions, interval_steps, nnf

__all__ = ["DenseRobustness", "DenseDip", "dense_robustness", "separating_rows"]

_INF = math.inf

#: Face pairs are added for polytopes with at most this many faces (else faces only).
MAX_FACES_FOR_PAIRS = 8


def separating_rows(poly: Polytope) -> list[tuple[np.ndarray, float]]:
    """Half-spaces ``d.y >= c`` whose value ``d.y - c`` is at most ``-margin(y)`` for every ``y``.

    Each face ``a_i.y >= b_i`` (value ``a_i.y - b_i``), and for polytopes with
    few faces each pair of non-opposite faces averaged:
    ``(a_i + a_j)/2 . y >= (b_i + b_j)/2``, whose value is the mean of two face
    values, so at most their max, which is at most ``-margin(y) = max_i (a_i.y - b_i)``.
    A pair is what lets a chord pass a corner of an unsafe polytope: its two
    ends may lie beyond different faces, but beyond one common pair half-space.
    """
    A, b = np.asarray(poly.A), np.asarray(poly.b)
    rows = [(A[i].copy(), float(b[i])) for i in range(A.shape[0])]
    if A.shape[0] <= MAX_FACES_FOR_PAIRS:
        for i in range(A.shape[0]):
            for j in range(i + 1, A.shape[0]):
                d = 0.5 * (A[i] + A[j])
                if np.linalg.norm(d) > 0.25:  # opposite or nearly opposite faces separate nothing new
                    rows.append((d, 0.5 * float(b[i] + b[j])))
    return rows


@dataclass(frozen=True)
class DenseDip:
    """Where the dense robustness is decided: ``atom`` on ``[t_start, t_end]`` s (sample interval ``step``).

    ``between`` is True when the value comes from the path between the two
    samples (an interval bound below both sample values), False when it is a
    sample value itself.  ``safe`` is False for a negated region.
    """

    atom: str
    region: str | None
    safe: bool
    step: int
    t_start: float
    t_end: float
    value: float
    between: bool


@dataclass(frozen=True)
class DenseRobustness:
    """The dense-time robustness bound of one trajectory (see the module docstring)."""

    value: float
    point: np.ndarray  # P of the root, shape (N+1,)
    interval: np.ndarray  # I of the root, shape (N,)
    dip: DenseDip | None
    path_kind: str
    signals: Mapping[Formula, tuple[np.ndarray, np.ndarray]] = field(repr=False, default_factory=dict)
    _evaluator: "_Dense | None" = field(repr=False, compare=False, default=None)

    def dips_below(self, threshold: float) -> tuple[DenseDip, ...]:
        """Every atom and sample interval that keeps the value below ``threshold``, in time order.

        :attr:`dip` names one place (the minimum); a path that cuts two walls between samples has
        two.  From the root: under a *for all* (``G``, ``&``, ``R``) every term below ``threshold``
        is a cause, and of its disjuncts the nearest to ``threshold``; under an *exists* (``F``,
        ``|``, ``U``) the best witness, and each of its conjuncts below ``threshold``.  Empty
        when the value is at least ``threshold`` (or for a value built without the evaluator).
        """
        if self._evaluator is None or not self.value < threshold:
            return ()
        return self._evaluator.dips_below(threshold)


def _linear_row(node: LinearPredicate, names: Sequence[str]) -> np.ndarray:
    a = np.zeros(len(names))
    for name, coeff in node.terms:
        if name not in names:
            raise SpecError(f"unknown output '{name}' in '{node}' (outputs: {', '.join(names)})")
        a[list(names).index(name)] += coeff
    return a


class _Dense:
    def __init__(self, formula: Formula, regions: Mapping[str, Polytope], dt: float, path, names):
        self.regions = regions
        self.dt = dt
        self.path = path
        self.names = tuple(names)
        self.y = np.asarray(path.y, dtype=float)
        self.N = self.y.shape[0] - 1
        self.sig: dict[Formula, tuple[np.ndarray, np.ndarray]] = {}
        self.root = formula

    # --- atoms -------------------------------------------------------------
    def _atom(self, f) -> tuple[np.ndarray, np.ndarray]:
        N, y = self.N, self.y
        if isinstance(f, Constant):
            v = _INF if f.value else -_INF
            return np.full(N + 1, v), np.full(N, v)
        if isinstance(f, LinearPredicate):
            a = _linear_row(f, self.names)
            lo, _ = self.path.slack_bounds(a, f.bound)
            return f.bound - y @ a, lo.min(axis=1) if N else np.zeros(0)
        node = cast(Region, f.operand if isinstance(f, Not) else f)  # the remaining atoms: a region or its negation
        if isinstance(self.regions, RegionSchedule):
            # a region that changes at step s is the new polytope from t = s dt on: samples k >= s and the
            # pieces [k dt, (k+1) dt] with k >= s (a piece before s is judged against the old polytope)
            point, interval = np.empty(N + 1), np.empty(N)
            for start, stop, poly in self.regions.segments(node.name, N + 1):
                p, i = self._region_signals(f, node.name, poly)
                point[start:stop] = p[start:stop]
                interval[start:min(stop, N)] = i[start:min(stop, N)]
            # the closed piece [k dt, (k+1) dt] holds its end point, which a change at step k+1 judges against
            # the new polytope: the piece's bound is at most that sample's value (without this, a G window
            # ending at the change would never see the new polytope, and the bound could exceed the sampled value)
            if N:
                interval = np.minimum(interval, point[1:])
            return point, interval
        return self._region_signals(f, node.name, self.regions[node.name])

    def _region_signals(self, f, name: str, poly: Polytope) -> tuple[np.ndarray, np.ndarray]:
        """The atom ``f`` (a region or its negation) if region ``name`` were ``poly`` at every step."""
        N, y = self.N, self.y
        if poly.dim != y.shape[1]:
            raise TrajectoryError(f"region '{name}' is {poly.dim}-dimensional, the trajectory has {y.shape[1]} outputs")
        margin = np.asarray(poly.margin(y), dtype=float)
        if N == 0:
            interval = np.zeros(0)
        elif isinstance(f, Not):
            # min over the piece of max over separating rows >= max over rows of the min (d.y - c >= ...)
            best: Any = None  # an ndarray after the first row (a polytope has at least one)
            for d, c in separating_rows(poly):
                _, hi = self.path.slack_bounds(d, c)
                best = -hi if best is None else np.maximum(best, -hi)
            interval = best.min(axis=1)
        else:
            worst = np.full(N, _INF)
            for a, b in zip(np.asarray(poly.A), np.asarray(poly.b)):
                lo, _ = self.path.slack_bounds(a, b)
                worst = np.minimum(worst, lo.min(axis=1))
            interval = worst
        return (-margin if isinstance(f, Not) else margin), interval

    # --- the rules as terms: value = outer over groups of (inner over refs) ---------
    def terms(self, f, kind: str, k: int):
        """``(outer, groups)``: the bound of ``f`` (``kind`` "P" at sample ``k`` or "I" on interval ``k``).

        ``outer`` is "min" or "max"; each group is a list of references
        ``(subformula, kind, index)`` combined with the other operation.
        """
        N = self.N
        if isinstance(f, (And, Or)):
            return ("min" if isinstance(f, And) else "max"), [[(f.left, kind, k)], [(f.right, kind, k)]]
        lo, hi = interval_steps(f.interval, self.dt)
        end = N if hi is None else min(k + hi, N)
        start = k + lo
        if isinstance(f, Always):
            g = f.operand
            if kind == "P":
                if start > end:
                    return "min", []
                if start == end:
                    return "min", [[(g, "P", start)]]
                return "min", [[(g, "I", j)] for j in range(start, end)]
            if start <= N - 1:
                last = N - 1 if hi is None else min(k + hi, N - 1)
                return "min", [[(g, "I", j)] for j in range(start, last + 1)]
            return "min", [[(g, "P", N)]] if start == N else []
        if isinstance(f, Eventually):
            g = f.operand
            if kind == "P":
                return "max", [[(g, "P", j)] for j in range(start, end + 1)]
            groups = [[(g, "P", j)] for j in range(start + 1, end + 1)]
            if start <= N - 1:
                groups.append([(g, "I", start)])
            if hi is not None and hi != lo and k + hi <= N - 1:
                groups.append([(g, "I", k + hi)])
            return "max", groups
        if isinstance(f, Until):
            l, r = f.left, f.right
            first = start if kind == "P" else start + 1
            groups = [[(r, "P", j)] + [(l, "I", i) for i in range(k, j)] for j in range(first, end + 1)]
            if kind == "I" and start <= N - 1:
                groups.append([(r, "I", start)] + ([(l, "I", i) for i in range(k, start + 1)] if lo else []))
            return "max", groups
        if isinstance(f, Release):
            l, r = f.left, f.right
            first_l = k if kind == "P" else k + 1
            if kind == "P":
                if start > end:
                    return "min", []
                if start == end:
                    return "min", [[(r, "P", start)] + [(l, "P", i) for i in range(k, start)]]
                return "min", [[(r, "I", j)] + [(l, "P", i) for i in range(k, j)] for j in range(start, end)]
            if start <= N - 1:
                last = N - 1 if hi is None else min(k + hi, N - 1)
                return "min", [[(r, "I", j)] + [(l, "P", i) for i in range(first_l, j)] for j in range(start, last + 1)]
            if start == N:
                return "min", [[(r, "P", N)] + [(l, "P", i) for i in range(first_l, N)]]
            return "min", []
        raise TypeError(f"the dense monitor has no case for formula node {type(f).__name__}")

    def signals(self, f) -> tuple[np.ndarray, np.ndarray]:
        if f in self.sig:
            return self.sig[f]
        if isinstance(f, (Constant, Region, Not, LinearPredicate)):
            if isinstance(f, Not) and not isinstance(f.operand, Region):
                raise TypeError("the dense monitor expects negation normal form")
            out = self._atom(f)
        else:
            for child in f.children():
                self.signals(child)
            P = np.array([self._value(f, "P", k) for k in range(self.N + 1)])
            I = np.array([self._value(f, "I", k) for k in range(self.N)])
            out = (P, I)
        self.sig[f] = out
        return out

    def _ref(self, ref) -> float:
        g, kind, j = ref
        P, I = self.sig[g]
        return float(P[j] if kind == "P" else I[j])

    def _group(self, outer: str, group) -> float:
        vals = [self._ref(r) for r in group]
        return max(vals) if outer == "min" else min(vals)

    def _value(self, f, kind: str, k: int) -> float:
        outer, groups = self.terms(f, kind, k)
        if not groups:
            return _INF if outer == "min" else -_INF
        vals = [self._group(outer, g) for g in groups]
        return min(vals) if outer == "min" else max(vals)

    # --- where the value comes from -----------------------------------------
    def _leaf_dip(self, f, kind: str, k: int) -> DenseDip | None:
        """The :class:`DenseDip` of atom ``f`` at sample ``k`` (``kind`` "P") or on interval ``k`` ("I")."""
        if isinstance(f, Constant):
            return None
        P, I = self.sig[f]
        node = f.operand if isinstance(f, Not) else f
        region = node.name if isinstance(node, Region) else None
        atom = region if region is not None else str(f)
        if kind == "P":
            return DenseDip(atom, region, not isinstance(f, Not), k, k * self.dt, k * self.dt, float(P[k]), False)
        between = bool(I[k] < min(P[k], P[k + 1]) - 1e-12)
        return DenseDip(atom, region, not isinstance(f, Not), k, k * self.dt, (k + 1) * self.dt, float(I[k]), between)

    def dips_below(self, threshold: float) -> tuple[DenseDip, ...]:
        """See :meth:`DenseRobustness.dips_below`; each (subformula, kind, index) is visited once."""
        seen: set = set()
        found: dict[tuple, DenseDip] = {}
        stack = [(self.root, "P", 0)]
        while stack:
            ref = stack.pop()
            if ref in seen:
                continue
            seen.add(ref)
            f, kind, k = ref
            if isinstance(f, (Constant, Region, Not, LinearPredicate)):
                d = self._leaf_dip(f, kind, k)
                if d is not None and d.value < threshold:
                    found[(d.atom, d.safe, kind, k)] = d
                continue
            outer, groups = self.terms(f, kind, k)
            if outer == "min":  # every failing term; of its disjuncts the one nearest to holding
                for group in groups:
                    inner = [self._ref(r) for r in group]
                    if max(inner) < threshold:
                        stack.append(group[int(np.argmax(inner))])
            elif groups:  # the best witness; each of its failing conjuncts
                vals = [self._group(outer, g) for g in groups]
                group = groups[int(np.argmax(vals))]
                stack.extend(r for r in group if self._ref(r) < threshold)
        return tuple(sorted(found.values(), key=lambda d: (d.t_start, d.t_end, d.atom)))

    def dip(self) -> DenseDip | None:
        f, kind, k = self.root, "P", 0
        for _ in range(10_000):
            if isinstance(f, (Constant, Region, Not, LinearPredicate)):
                break
            outer, groups = self.terms(f, kind, k)
            if not groups:
                return None
            vals = [self._group(outer, g) for g in groups]
            gi = int(np.argmin(vals) if outer == "min" else np.argmax(vals))
            group = groups[gi]
            inner = [self._ref(r) for r in group]
            ri = int(np.argmax(inner) if outer == "min" else np.argmin(inner))
            f, kind, k = group[ri]
        return self._leaf_dip(f, kind, k)


def dense_robustness(
    formula: Formula | str,
    path,
    regions: Mapping[str, Polytope] | None = None,
    dt: float = 1.0,
    output_names: Sequence[str] | None = None,
) -> DenseRobustness:
    """A certified lower bound of the robustness of ``formula`` over dense time along ``path``.

    Parameters
    ----------
    formula : Formula or str
    path : OutputPath
        The path between samples, from :func:`mtlmilp.systems.intersample.output_path`.
    regions : mapping of name to Polytope, or RegionSchedule
        A :class:`~mtlmilp.geometry.RegionSchedule` for regions that change over time: a change at
        step ``s`` holds from ``t = s dt`` on, so the piece between samples ``s - 1`` and ``s`` is
        judged against the polytope before it.
    dt : float
        Sample time in seconds (the path's).
    output_names : sequence of str, optional
        Names of the outputs for linear atoms (default ``x, y, z`` / ``y0, ...``).

    Returns
    -------
    DenseRobustness
        ``value`` (at t = 0, margin semantics) and ``dip``: the atom and the
        sample interval that decide it.
    """
    from .monitor import default_output_names
    from .parser import parse

    if isinstance(formula, str):
        formula = parse(formula)
    f = nnf(formula)
    if not isinstance(regions, RegionSchedule):
        regions = dict(regions or {})
    check_regions(f, regions)
    y = np.asarray(path.y)
    if y.ndim != 2 or y.shape[0] == 0:
        raise TrajectoryError(f"a trajectory must be a (steps x outputs) array, got shape {y.shape}")
    if not np.all(np.isfinite(y)):
        raise TrajectoryError("the trajectory contains NaN or infinite values")
    names = tuple(output_names) if output_names is not None else default_output_names(y.shape[1])
    ev = _Dense(f, regions, float(dt), path, names)
    P, I = ev.signals(f)
    return DenseRobustness(float(P[0]), P, I, ev.dip(), path.kind, dict(ev.sig), ev)
