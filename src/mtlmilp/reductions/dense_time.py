"""Synthesis with a guarantee between samples: the reduction from dense time to a sampled problem.

``Problem.create(..., continuous_time=True)`` asks for plans whose robustness
over **dense time** (:mod:`mtlmilp.logic.dense`, on the system's true path
between samples, :mod:`mtlmilp.systems.intersample`) is at least ``rho_d``.
No solver changes for that: :class:`StrengthenForDenseTime` (a
:class:`~mtlmilp.reductions.Reduction` that :func:`mtlmilp.solve` runs) hands
the method a *sampled* problem whose formula is a strengthened ``phi^P``, whose
sampled robustness ``>= rho_d`` implies the dense bound ``>= rho_d``, and maps
the answer back (re-verified densely on the user's problem).  Every method (``full`` in both
encodings, ``critical``, ``bnb``) then solves ``phi^P`` with the claims it
makes for any formula: ``full`` and ``bnb`` return the optimum **of the
strengthened problem** (exact relative to ``phi^P``, which is a sufficient
condition: the dense-feasible set can be larger, so the dense optimum can be
cheaper), ``critical`` is optimal only when ``phi^P`` is in Theorem 1's
``G``/``&`` fragment (an unsafe region never is: its strengthening is a
disjunction).  Every returned plan is re-checked with the dense monitor on the
user's problem (:meth:`StrengthenForDenseTime.invert`, through
:func:`mtlmilp.result.verified_result`): below ``rho_d`` is an ``error``,
never a success.  An infeasible strengthened problem proves nothing about
dense time by itself: :meth:`StrengthenForDenseTime.decide` solves the
sampled problem, and only when that is infeasible too is the answer
``infeasible`` (the dense bound is never above the sampled robustness);
otherwise ``not_found``, with the sampled optimum as a lower bound.

**The one-step facts.**  Let ``delta(a)`` bound how far the arc strays from
its chord along a unit direction ``a`` in one step
(:func:`~mtlmilp.systems.intersample.chord_deviation_bound`; ``dt^2/8 max|a.u|``
for the double integrator; 0 for chords).  On the interval ``[k, k+1]``:

* a half-space ``a.y <= c`` holds with slack ``>= rho`` on the whole arc if it
  holds with slack ``>= rho + delta(a)`` at both samples (the slack is affine
  on the chord, the arc is within ``delta`` of it);
* so a convex region holds on the arc if both samples lie in it shrunk by
  ``rho + delta`` face by face, and an unsafe polytope is avoided on the arc
  if both samples lie beyond **one common separating half-space**, bloated
  by ``rho + delta``: a face, or the mean of two faces
  (:func:`~mtlmilp.logic.dense.separating_rows`: ``(a_i+a_j)/2 . y >= (b_i+b_j)/2``,
  whose value is at most the region's ``-margin``; tightened by ``rho`` it
  keeps the sample out of the region bloated by ``rho``).  The pairs let a
  chord pass a corner, whose two ends lie beyond different faces.

**The rewrite.**  For each NNF subformula two sampled formulas: ``f^P``
(its sampled robustness ``>= rho`` implies the dense bound ``P_f[k] >= rho``
at the sample) and ``f^I`` (implies ``I_f[k] >= rho`` on ``[k, k+1]``), with
``NEXT = F[dt,dt] true`` ("a next sample exists")::

    p^P = p        p^I = G[0,dt] &_i (a_i.y <= b_i - delta_i)          (a safe region)
    !p^P = !p      !p^I = |_r G[0,dt] (d_r.y >= c_r + delta(d_r))      (an unsafe region, rows r of separating_rows)
    (a.y<=c)^I = G[0,dt] (a.y <= c - delta(a))
    (f & g)^X = f^X & g^X,  (f | g)^X = f^X | g^X,  constants unchanged
    (G[a,b] f)^P = G[a,b-dt] f^I    (G[a,a] f)^P = G[a,a] f^P      (G[a,b] f)^I = G[a,b] f^I
    (F[a,b] f)^P = F[a,b] f^P       (F[a,b] f)^I = F[a+dt,b] f^P | F[a,a](f^I & NEXT)   (f^I when a = 0)
    (l U[a,b] r)^P = l^I U[a,b] r^P
    (l U[a,b] r)^I = l^I U[a+dt,b] r^P | (G[0,a] l^I & F[a,a](r^I & NEXT))           (r^I when a = 0)
    (l R[a,b] r)^P = l^P R[a,b-dt] r^I    (l R[a,a] r)^P = l^P R[a,a] r^P            (l R[a,b] r)^I = G[a,b] r^I

(the ``F[a+dt,b]`` / ``U[a+dt,b]`` disjuncts only when ``a < b``; unbounded
windows keep ``inf``).  Each line mirrors the dense rule of the same operator
in :mod:`mtlmilp.logic.dense`: a *for all* window ``[a,b]`` is the union of
the sample intervals ``[j, j+1]``, ``j in [k+a, k+b-1]``; an *exists* uses
the samples that lie in the window for every ``t`` of the interval, and the
point ``t + a`` (whose interval is ``k+a``).  The proof is by induction on the
formula, one case per line; with the atoms' one-step facts it gives
``rho(phi^P, 0) >= rho_d  =>  robustness_continuous >= rho_d``.  At the end
of the trace (windows cut at ``N``, only with unbounded operators) the
sampled windows keep the terms at step ``N`` that the dense ones drop; such a
term only adds a constraint (the last sample with the ``delta`` margin), so
the implication still holds, and ``NEXT`` switches off the shifted witnesses
whose interval would start at ``N``.

``robustness`` of a result is still the sampled robustness of the formula as
given; ``robustness_continuous`` is the dense bound.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from ..geometry import Polytope
from ..logic import (
    TRUE, Always, And, Constant, Eventually, Formula, Interval, LinearPredicate, Not, Or, Region, Release, Until,
)
from ..logic.dense import separating_rows
from ..logic.transform import interval_steps
from ..problem import Problem
from ..result import SynthesisResult, verified_result
from ..status import Status
from ..systems.intersample import chord_deviation_bound
from .reduction import Reduction

__all__ = ["StrengthenForDenseTime", "strengthen", "strengthened_problem"]


def _predicate(names: Sequence[str], a: np.ndarray, c: float) -> LinearPredicate:
    """``a.y <= c`` as a linear atom over the named outputs (zero coefficients left out)."""
    terms = tuple((names[i], float(a[i])) for i in range(len(a)) if a[i] != 0.0)
    return LinearPredicate(terms, float(c))


def _disjunction(parts: Sequence[Formula]) -> Formula:
    # A left-nested chain, faces first (a balanced tree was not faster for bnb on four_obstacles).
    out = parts[0]
    for p in parts[1:]:
        out = Or(out, p)
    return out


def _conjunction(parts: Sequence[Formula]) -> Formula:
    out = parts[0]
    for p in parts[1:]:
        out = And(out, p)
    return out


class _Strengthen:
    def __init__(self, regions: Mapping[str, Polytope], system, names: Sequence[str], dt: float):
        self.regions = regions
        self.system = system
        self.names = tuple(names)
        self.dt = dt
        self._delta = chord_deviation_bound
        self.step = Interval(0.0, dt)
        self.next = Eventually(TRUE, Interval(dt, dt))
        self._memo: dict[tuple[Formula, str], Formula] = {}

    def delta(self, a: np.ndarray, label: str) -> float:
        return self._delta(self.system, a, label=label)

    def interval(self, lo: int, hi: int | None) -> Interval:
        return Interval(lo * self.dt, math.inf if hi is None else hi * self.dt)

    def P(self, f: Formula) -> Formula:
        return self._get(f, "P")

    def I(self, f: Formula) -> Formula:
        return self._get(f, "I")

    def _get(self, f: Formula, kind: str) -> Formula:
        key = (f, kind)
        if key not in self._memo:
            self._memo[key] = self._rewrite(f, kind)
        return self._memo[key]

    def _rewrite(self, f: Formula, kind: str) -> Formula:
        P, I = self.P, self.I
        if isinstance(f, Constant):
            return f
        if isinstance(f, Region):
            if kind == "P":
                return f
            poly = self.regions[f.name]
            faces: list[Formula] = [_predicate(self.names, a, b - self.delta(a, f"for region '{f.name}'"))
                     for a, b in zip(np.asarray(poly.A), np.asarray(poly.b))]
            return Always(_conjunction(faces), self.step)
        if isinstance(f, Not):
            if not isinstance(f.operand, Region):
                raise TypeError("strengthen expects negation normal form")
            if kind == "P":
                return f
            name = f.operand.name
            faces = [Always(_predicate(self.names, -d, -(c + self.delta(d, f"for region '{name}'"))), self.step)
                     for d, c in separating_rows(self.regions[name])]
            return _disjunction(faces)
        if isinstance(f, LinearPredicate):
            if kind == "P":
                return f
            a = np.zeros(len(self.names))
            for name, coeff in f.terms:
                a[self.names.index(name)] += coeff
            return Always(LinearPredicate(f.terms, f.bound - self.delta(a, f"for '{f}'"), f.strict), self.step)
        if isinstance(f, And):
            return And(self._get(f.left, kind), self._get(f.right, kind))
        if isinstance(f, Or):
            return Or(self._get(f.left, kind), self._get(f.right, kind))
        lo, hi = interval_steps(f.interval, self.dt)  # type: ignore[attr-defined]  # the temporal operators remain
        point = hi is not None and hi == lo
        if isinstance(f, Always):
            if kind == "I":
                return Always(I(f.operand), f.interval)
            if point:
                return Always(P(f.operand), f.interval)
            return Always(I(f.operand), self.interval(lo, None if hi is None else hi - 1))
        if isinstance(f, Eventually):
            if kind == "P":
                return Eventually(P(f.operand), f.interval)
            shifted = I(f.operand) if lo == 0 else Eventually(And(I(f.operand), self.next), self.interval(lo, lo))
            if point:
                return shifted
            return Or(Eventually(P(f.operand), self.interval(lo + 1, hi)), shifted)
        if isinstance(f, Until):
            if kind == "P":
                return Until(I(f.left), P(f.right), f.interval)
            if lo == 0:
                shifted = I(f.right)
            else:
                shifted = And(Always(I(f.left), self.interval(0, lo)),
                              Eventually(And(I(f.right), self.next), self.interval(lo, lo)))
            if point:
                return shifted
            return Or(Until(I(f.left), P(f.right), self.interval(lo + 1, hi)), shifted)
        if isinstance(f, Release):
            if kind == "I":
                return Always(I(f.right), f.interval)
            if point:
                return Release(P(f.left), P(f.right), f.interval)
            return Release(P(f.left), I(f.right), self.interval(lo, None if hi is None else hi - 1))
        raise TypeError(f"strengthen has no case for formula node {type(f).__name__}")


def strengthen(formula: Formula, regions: Mapping[str, Polytope], system, output_names: Sequence[str]) -> Formula:
    """The sampled formula ``phi^P`` whose robustness ``>= rho`` implies dense robustness ``>= rho``.

    ``formula`` must be in negation normal form; see the module docstring for
    the rules and the proof.  ``system`` gives ``dt`` and the arc-vs-chord
    bound (its continuous-time model, or chords).

    Raises
    ------
    SpecError
        When the path between samples cannot be bounded (unbounded states or inputs).
    """
    return _Strengthen(regions, system, output_names, float(system.dt)).P(formula)


def strengthened_problem(problem: Problem) -> Problem:
    """The sampled problem :class:`StrengthenForDenseTime` hands the method: ``problem`` with the
    strengthened formula ``phi^P`` and ``continuous_time`` off (one formula, one monitor)."""
    form = strengthen(problem.normal_form, problem.regions, problem.continuous_system, problem.output_names)
    return replace(problem, formula=form, continuous_time=False, path_system=None)


class StrengthenForDenseTime(Reduction):
    """Dense time as a reduction: the method solves :func:`strengthened_problem`, the answer is
    re-verified over dense time on the user's problem, and an infeasible strengthening is settled
    against the sampled problem (:meth:`decide`)."""

    name = "dense_time"

    def accepts(self, problem: Problem) -> bool:
        return bool(problem.continuous_time)

    def apply(self, problem: Problem, method_options: dict[str, Any]) -> tuple[Problem, dict[str, Any], Problem]:
        # a warm start's trajectories and commitments are the reduced problem's own (same states, inputs and
        # formula from one receding-horizon step to the next): it passes unchanged
        return strengthened_problem(problem), method_options, problem

    def invert(self, result: SynthesisResult, problem: Problem) -> SynthesisResult:
        """The answer as an answer to the user's problem: a plan re-verified there (its dense bound must
        reach ``rho_d``); no plan: the reduced problem's status, settled by :meth:`decide`."""
        if not result.status.has_solution or result.x is None or result.u is None:
            return replace(result, continuous_time=True, rho_d=problem.rho_d, name=problem.name, team=problem.team)
        out = verified_result(problem, result.status, result.x, result.u, method=result.method,
                              solver=result.solver, encoding=result.encoding, message=result.message,
                              outputs=result.y, timings=result.timings, counts=result.counts, gap=result.gap,
                              raw_status=result.raw_status, iterations=result.iterations,
                              extra_stats=result.extra_stats)
        return replace(out, bound=result.bound, warm_start=result.warm_start, portfolio=result.portfolio)

    def decide(self, result: SynthesisResult, problem: Problem,
               solve: Callable[[Problem, dict[str, Any]], SynthesisResult]) -> SynthesisResult:
        """An infeasible *strengthened* problem as what it proves about the continuous-time one.

        The strengthening is sufficient, not necessary: its infeasibility proves nothing by itself.  What
        does: the certified dense bound is never above the sampled robustness, so if the sampled problem
        is infeasible too, no plan can be certified (``infeasible`` stands).  If the sampled problem has a
        plan, the answer is ``not_found`` (a certified plan may exist), with the sampled optimum as a lower
        bound on the continuous-time one; if that solve is not decided either, ``not_found`` too.
        """
        if result.status is not Status.INFEASIBLE:
            return result
        plain = replace(problem, continuous_time=False)
        sampled = solve(plain, {})  # no warm start: the one given is the strengthened problem's
        if sampled.status is Status.INFEASIBLE:
            return replace(result, message=f"{result.message}; the sampled problem is infeasible too, so no plan "
                                           "has a certified robustness >= rho_d between samples (the dense bound "
                                           "is never above the sampled robustness)".lstrip("; "))
        why = ("no plan with the between-sample guarantee: the strengthened formula (a sufficient condition for "
               "dense time) is infeasible" + (f" (its search: {result.message})" if result.message else ""))
        if sampled.status.has_solution:
            optimum = sampled.status is Status.OPTIMAL
            assert sampled.cost is not None  # a verified plan has a cost
            return replace(result, status=Status.NOT_FOUND, bound=sampled.cost if optimum else None,
                           message=f"{why}, but the sampled problem is feasible ({'optimal' if optimum else 'a plan with'}"
                                   f" J = {sampled.cost:.6g}, a lower bound on the continuous-time cost); a plan "
                                   "that meets rho_d between samples may still exist (a finer dt shrinks the "
                                   "margin the strengthening asks for)")
        state = f"{sampled.status.value}: {sampled.message}" if sampled.message else sampled.status.value
        return replace(result, status=Status.NOT_FOUND,
                       message=f"{why}, and whether the sampled problem is feasible was not decided ({state})")
