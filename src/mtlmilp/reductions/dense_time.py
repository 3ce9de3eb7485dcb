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

**The one-step facts: control points.**  Under zero-order hold an integrator chain's output over
one step is a polynomial, a Bézier curve whose control points are linear in the state
(:func:`~mtlmilp.systems.intersample.bezier_points`): for the double integrator
``y_k``, ``m_k = p_k + v_k dt/2`` and ``y_{k+1}``.  The curve lies in the convex hull of its
control points, so a half-space ``d.y >= c`` that holds with slack ``>= rho`` at every control
point holds on the whole arc.  The reduced problem has the interior control points as more
outputs (``x.arc1``, ...; a team keeps each agent's together), and on the interval ``[k, k+1]``:

* a safe region holds on the arc if every control point lies in it shrunk by ``rho``;
* an unsafe polytope is avoided on the arc if every control point lies beyond **one common
  half-space** bloated by ``rho``: one of its faces, or, after a refinement, the mean of two faces
  (:func:`~mtlmilp.logic.dense.separating_rows`: ``(a_i+a_j)/2 . y >= (b_i+b_j)/2``, whose value is
  at most the region's ``-margin``), which lets an arc pass a corner whose ends lie beyond different
  faces.  Faces come first: the corners double the alternatives (four_obstacles: 1.4 s instead of
  12 s of CPU, the same optimum), and :meth:`StrengthenForDenseTime.decide` refines to them only when
  the faces alone are infeasible;
* a linear atom ``a.y <= c`` holds on the arc if it holds at every control point.

The margin is paid only where the path curves: a plan that holds ``x = 3.5`` with ``u_x = 0`` has
every control point on that line, and one that brakes to rest has ``m_k = p_k`` there.

**Other paths: the margin.**  A general ZOH path (not a polynomial), or one whose interior
control points move with the input (a velocity output), is bounded by its chord: let ``delta(a)``
bound how far the arc strays from its chord along ``a`` in one step
(:func:`~mtlmilp.systems.intersample.chord_deviation_bound`, from the state and input bounds); a
half-space holds with slack ``>= rho`` on the arc if it holds with slack ``>= rho + delta(a)`` at
both samples (the slack is affine on the chord, the arc within ``delta`` of it).  Straight chords
(systems known only in discrete time) have ``delta = 0`` and no control points.

**Atoms as regions of each step.**  Every strengthened atom is a region of the reduced problem,
derived from the user's region with the schedule its atom needs (:class:`_Arcs`): ``R.arcI`` (the
region read at control point ``I``), ``R.chord`` (shrunk face by face by ``delta``), ``O.rowJ``
(the ``J``-th separating half-space ``{d.y >= c}``, moved by ``rho_d (1 - |d|)`` so that a unit
row's margin ``>= rho_d`` is the row's own ``d.y - c >= rho_d``).  With a region history
(:attr:`Problem.region_history`) each derived region changes where its source does, so a wall that
stands on steps 0-9 only is judged there only; as the dense monitor does, the arc of step ``k``
is judged against step ``k``'s polytope (its end sample too: the ``.prev`` regions, shifted by a
step) and the end sample against its own as well.

**The rewrite.**  For each NNF subformula two sampled formulas: ``f^P``
(its sampled robustness ``>= rho`` implies the dense bound ``P_f[k] >= rho``
at the sample) and ``f^I`` (implies ``I_f[k] >= rho`` on ``[k, k+1]``), with
``NEXT = F[dt,dt] true`` ("a next sample exists"), and with a region history
``G[0,dt] p`` read as ``p & G[dt,dt] (p.prev & p)``::

    p^P = p        p^I = G[0,dt] p & &_i p.arcI                           (a safe region; p.chord with a margin)
    !p^P = !p      !p^I = |_J (G[0,dt] p.rowJ & &_i p.rowJ.arcI)            (an unsafe region)
    (a.y<=c)^I = G[0,dt] (a.y <= c - delta(a)) & &_i (a.y.arcI <= c)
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
``rho(phi^P, 0) >= rho_d  =>  robustness_continuous >= rho_d`` (for any level ``r <= rho_d``:
``min(rho(phi^P), rho_d)`` is a lower bound of the dense bound).  At the end
of the trace (windows cut at ``N``, only with unbounded operators) the
sampled windows keep the terms at step ``N`` that the dense ones drop; such a
term only adds a constraint (the last sample with the ``delta`` margin, or
its control points), so the implication still holds, and ``NEXT`` switches off the shifted witnesses
whose interval would start at ``N``.

``robustness`` of a result is still the sampled robustness of the formula as
given; ``robustness_continuous`` is the dense bound.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any, Callable, Sequence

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
from ..errors import SolverOptionsError
from ..systems import LinearSystem
from ..systems.intersample import bezier_points, chord_deviation_bound
from .reduction import Reduction

__all__ = ["StrengthenForDenseTime", "strengthen", "strengthened_problem"]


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


def _half_space(d: np.ndarray, c: float, rho: float) -> Polytope:
    """The region ``{y : d.y >= c}`` whose margin is ``>= rho`` exactly when ``d.y - c >= rho``.

    A face row has ``|d| = 1``; a pair row of :func:`~mtlmilp.logic.dense.separating_rows` is
    shorter, and a polytope's rows are unit: the bound is moved by ``rho (1 - |d|)`` so that the
    threshold ``rho`` (the problem's ``rho_d``) is the row's own.
    """
    norm = float(np.linalg.norm(d))
    return Polytope(-np.asarray(d, float)[None, :], [-(c + rho * (1.0 - norm))])


class _Arcs:
    """The reduced problem's output space and its regions: the user's outputs, the interior Bézier
    control points of each step's arc (:func:`~mtlmilp.systems.intersample.bezier_points`) as more
    outputs, and the regions derived for the strengthened atoms, each with its own schedule.

    A team keeps each agent's columns together (its outputs, then its control points), so that the
    layout still tiles the outputs.
    """

    def __init__(self, problem: Problem, corners: bool = False):
        sysm, path = problem.system, problem.continuous_system
        self.corners = corners
        self._unsafe: set[str] = set()  # the regions strengthened as unsafe
        self.problem = problem
        self.path = path
        self.N = problem.horizon_steps
        self.rho = problem.rho_d
        self.schedule = problem.region_schedule
        self.taken = set(problem.regions)
        self._derived: dict[str, Polytope] = {}
        self._derived_history: dict[str, tuple] = {}
        self._memo: dict[tuple[str, str], Region] = {}
        points = bezier_points(path)
        if points and np.asarray(path.C).shape[1] != sysm.n_states:
            points = None  # control points of another state space: the margin it is
        #: True: the arc is bounded by its chord and the margin delta(a) (no polynomial form in the state)
        self.margin = points is None
        self.points: tuple[np.ndarray, ...] = points or ()
        p, q = sysm.n_outputs, len(self.points)
        names = problem.output_names
        team = problem.team
        groups = [(0, p)] if team is None else [a.outputs for a in team.agents]
        self.col_y = np.arange(p)
        self.col_arc = np.zeros((q, p), dtype=np.int64)
        self.system = sysm
        self.team = team
        self.size = p
        self.names = names
        if not q:
            return
        assert isinstance(sysm, LinearSystem)  # control points need a continuous-time model: a linear system
        C = np.asarray(sysm.C, float)
        rows, out_names, layouts = [], [], []
        col = 0
        for gi, (lo, hi) in enumerate(groups):
            start = col
            for j in range(lo, hi):
                self.col_y[j] = col
                rows.append(C[j])
                out_names.append(names[j])
                col += 1
            for i, X in enumerate(self.points):
                for j in range(lo, hi):
                    self.col_arc[i, j] = col
                    rows.append(X[j])
                    out_names.append(f"{names[j]}.arc{i + 1}")
                    col += 1
            if team is not None:
                a = team.agents[gi]
                own = a.output_names + tuple(f"{nm}.arc{i + 1}" for i in range(q) for nm in a.output_names)
                layouts.append(replace(a, outputs=(start, col), output_names=own))
        self.size = col
        self.names = tuple(out_names)
        self.system = LinearSystem(sysm.A, sysm.B, np.array(rows), sysm.dt, sysm.state_lower, sysm.state_upper,
                                   sysm.input_lower, sysm.input_upper, output_names=self.names,
                                   Ac=getattr(sysm, "Ac", None), Bc=getattr(sysm, "Bc", None))
        if team is not None:
            self.team = replace(team, agents=tuple(layouts))

    # --- regions in the reduced output space ------------------------------------------------------
    def lift(self, poly: Polytope, where: int = 0) -> Polytope:
        """``poly`` (over the user's outputs) read at the outputs (``where = 0``) or at control point ``where``."""
        if self.size == len(self.col_y):
            return poly
        A = np.zeros((poly.n_faces, self.size))
        A[:, self.col_y if where == 0 else self.col_arc[where - 1]] = np.asarray(poly.A)
        return Polytope(A, poly.b, poly.name)

    def regions(self) -> tuple[dict[str, Polytope], dict | None]:
        """Every region of the user's problem lifted, and the derived ones (current, history)."""
        current = {k: self.lift(v).renamed(k) for k, v in self.problem.regions.items()}
        history = {k: tuple((s, self.lift(P).renamed(k)) for s, P in v)
                   for k, v in (self.problem.region_history or {}).items()}
        current.update(self._derived)
        history.update(self._derived_history)
        return current, (history or None)

    def derive(self, base: str, suffix: str, make, where: int = 0, shift: bool = False) -> Region:
        """A region ``base.suffix``: ``make(P)`` read at ``where`` for region ``base``'s polytope ``P`` at each
        step (with ``shift``: at the step before, so that sample ``k+1`` is judged against step ``k``'s)."""
        key = (base, suffix)
        if key in self._memo:
            return self._memo[key]
        name = f"{base}.{suffix}"
        while name in self.taken:
            name += "_"
        self.taken.add(name)
        made: dict[int, Polytope] = {}

        def region(P: Polytope) -> Polytope:
            if id(P) not in made:
                made[id(P)] = self.lift(make(P), where).renamed(name)
            return made[id(P)]

        segments = self.schedule.segments(base, self.N + 1)
        if shift:
            segments = [(0 if i == 0 else start + 1, min(stop + 1, self.N + 1), P)
                        for i, (start, stop, P) in enumerate(segments)]
            segments = [seg for seg in segments if seg[0] < seg[1]]
        self._derived[name] = region(segments[-1][2])
        if len(segments) > 1:
            self._derived_history[name] = tuple((stop, region(P)) for _start, stop, P in segments[:-1])
        self._memo[key] = Region(name)
        return self._memo[key]

    def changing(self, name: str) -> bool:
        return name in self.schedule.changing

    def polytopes(self, name: str) -> list[Polytope]:
        return [P for _s, _e, P in self.schedule.segments(name, self.N + 1)]

    def rows(self, P: Polytope) -> list[tuple[np.ndarray, float]]:
        """The half-spaces an arc may keep beyond to avoid ``P``: its faces, and with :attr:`corners` the
        mean of two faces too (:func:`~mtlmilp.logic.dense.separating_rows`), which lets an arc pass a
        corner whose two ends lie beyond different faces, at the price of twice the alternatives."""
        if self.corners:
            return separating_rows(P)
        return [(np.asarray(P.A)[i].copy(), float(np.asarray(P.b)[i])) for i in range(P.n_faces)]

    def has_corners(self) -> bool:
        """Whether :attr:`corners` would add rows to an unsafe region of the formula."""
        return any(len(separating_rows(P)) > P.n_faces for name in self._unsafe for P in self.polytopes(name))

    def delta(self, a: np.ndarray, label: str) -> float:
        """The arc-vs-chord margin along ``a`` (0 where control points bound the arc)."""
        return chord_deviation_bound(self.path, a, label=label) if self.margin else 0.0


class _Strengthen:
    def __init__(self, arcs: _Arcs, dt: float):
        self.arcs = arcs
        self.dt = dt
        self.step = Interval(0.0, dt)
        self.after = Interval(dt, dt)  # the next sample (vacuous at the last one)
        self.next = Eventually(TRUE, Interval(dt, dt))
        self._memo: dict[tuple[Formula, str], Formula] = {}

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

    # --- atoms over one sample interval [k, k+1] --------------------------------------------------
    def _over_arc(self, at_y: Region, at_points: list[Formula], prev: Region | None, sample: Formula | None):
        """``at_y`` at both samples and ``at_points`` at step ``k``; with a history, the end sample against
        step ``k``'s polytope (``prev``) and against its own (``sample``)."""
        if prev is None:
            parts: list[Formula] = [Always(at_y, self.step)]
        else:
            parts = [at_y, Always(prev if sample is None else And(prev, sample), self.after)]
        return _conjunction(parts + at_points)

    def safe_interval(self, name: str) -> Formula:
        """``y(t)`` in region ``name`` (shrunk by ``rho``) on the whole arc of step ``k``."""
        arcs = self.arcs
        label = f"for region '{name}'"
        if arcs.margin:
            def make(P: Polytope) -> Polytope:
                deltas = [arcs.delta(a, label) for a in np.asarray(P.A)]
                return Polytope(P.A, np.asarray(P.b) - np.array(deltas))

            at_y = arcs.derive(name, "chord", make)
        else:
            def make(P: Polytope) -> Polytope:
                return P

            at_y = Region(name)
        points: list[Formula] = [arcs.derive(name, f"arc{i}", make, where=i) for i in range(1, len(arcs.points) + 1)]
        if not arcs.changing(name):
            return self._over_arc(at_y, points, None, None)
        prev = arcs.derive(name, "chord.prev" if arcs.margin else "prev", make, shift=True)
        return self._over_arc(at_y, points, prev, Region(name))

    def unsafe_interval(self, name: str) -> Formula:
        """The arc of step ``k`` outside region ``name`` (bloated by ``rho``): every control point beyond one
        common separating half-space (:func:`~mtlmilp.logic.dense.separating_rows`)."""
        arcs = self.arcs
        arcs._unsafe.add(name)
        label = f"for region '{name}'"
        rows = {id(P): arcs.rows(P) for P in arcs.polytopes(name)}
        count = max(len(r) for r in rows.values())
        alternatives = []
        for r in range(count):
            def make(P: Polytope, r: int = r) -> Polytope:
                own = rows.get(id(P)) or arcs.rows(P)
                d, c = own[r] if r < len(own) else own[0]  # fewer rows at this step: repeat the first
                return _half_space(d, c + arcs.delta(d, label), arcs.rho)

            at_y = arcs.derive(name, f"row{r}", make)
            points: list[Formula] = [arcs.derive(name, f"row{r}.arc{i}", make, where=i)
                                     for i in range(1, len(arcs.points) + 1)]
            prev = arcs.derive(name, f"row{r}.prev", make, shift=True) if arcs.changing(name) else None
            alternatives.append(self._over_arc(at_y, points, prev, None))
        out = _disjunction(alternatives)
        if arcs.changing(name):  # the end sample outside the region as it is there
            out = And(out, Always(Not(Region(name)), self.after))
        return out

    def linear_interval(self, f: LinearPredicate) -> Formula:
        arcs = self.arcs
        a = np.zeros(len(arcs.problem.output_names))
        for name, coeff in f.terms:
            a[arcs.problem.output_names.index(name)] += coeff
        tight = replace(f, bound=f.bound - arcs.delta(a, f"for '{f}'"))
        points: list[Formula] = [replace(f, terms=tuple((f"{name}.arc{i}", c) for name, c in f.terms))
                                 for i in range(1, len(arcs.points) + 1)]
        return _conjunction([Always(tight, self.step)] + points)

    def _rewrite(self, f: Formula, kind: str) -> Formula:
        P, I = self.P, self.I
        if isinstance(f, Constant):
            return f
        if isinstance(f, (Region, LinearPredicate)):
            if kind == "P":
                return f
            return self.safe_interval(f.name) if isinstance(f, Region) else self.linear_interval(f)
        if isinstance(f, Not):
            if not isinstance(f.operand, Region):
                raise TypeError("strengthen expects negation normal form")
            return f if kind == "P" else self.unsafe_interval(f.operand.name)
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


def strengthened_problem(problem: Problem, corners: bool = False) -> Problem:
    """The sampled problem :class:`StrengthenForDenseTime` hands the method (see the module docstring).

    ``problem`` with the strengthened formula ``phi^P`` over the reduced output space (the user's
    outputs, then the arcs' interior control points), the regions it derives (each with the schedule
    its atom needs), and ``continuous_time`` off: one formula, one monitor.  ``corners``: an unsafe
    region's arcs may also keep beyond the mean of two faces (twice the alternatives; what
    :meth:`StrengthenForDenseTime.decide` refines to when the faces alone are infeasible).

    Raises
    ------
    SpecError
        When the path between samples cannot be bounded (a margin with unbounded states or inputs).
    """
    return _reduce(problem, corners)[0]


def _reduce(problem: Problem, corners: bool) -> tuple[Problem, bool]:
    """:func:`strengthened_problem`, and whether the corner rows would change it."""
    arcs = _Arcs(problem, corners)
    form = _Strengthen(arcs, problem.dt).P(problem.normal_form)
    regions, history = arcs.regions()
    reduced = replace(problem, system=arcs.system, formula=form, regions=regions, region_history=history,
                      continuous_time=False, path_system=None, team=arcs.team)
    return reduced, (not corners and arcs.has_corners())


def strengthen(problem: Problem) -> Formula:
    """The strengthened formula ``phi^P`` of a continuous-time problem (:func:`strengthened_problem`'s)."""
    return strengthened_problem(problem).formula


class StrengthenForDenseTime(Reduction):
    """Dense time as a reduction: the method solves :func:`strengthened_problem`, the answer is
    re-verified over dense time on the user's problem, and an infeasible strengthening is settled
    against the sampled problem (:meth:`decide`)."""

    name = "dense_time"

    def accepts(self, problem: Problem) -> bool:
        return bool(problem.continuous_time)

    def apply(self, problem: Problem, method_options: dict[str, Any]) -> tuple[Problem, dict[str, Any], tuple]:
        # a warm start's trajectories and commitments are the reduced problem's own (same states, inputs and
        # formula from one receding-horizon step to the next): it passes unchanged
        if method_options.get("team_search") == "cbs":  # the reduced problem no longer says it is dense time
            raise SolverOptionsError("team_search='cbs' does not apply to this team: continuous time (a pair's "
                                     "separation between samples is no box around one agent)")
        reduced, refinable = _reduce(problem, corners=False)
        return reduced, method_options, (problem, refinable)

    def invert(self, result: SynthesisResult, inverse_data: tuple) -> SynthesisResult:
        """The answer as an answer to the user's problem: a plan re-verified there (its dense bound must
        reach ``rho_d``); no plan: the reduced problem's status, settled by :meth:`decide`."""
        problem = inverse_data[0]
        if not result.status.has_solution or result.x is None or result.u is None:
            return replace(result, continuous_time=True, rho_d=problem.rho_d, name=problem.name, team=problem.team)
        out = verified_result(problem, result.status, result.x, result.u, method=result.method,
                              solver=result.solver, encoding=result.encoding, message=result.message,
                              outputs=result.y, timings=result.timings, counts=result.counts, gap=result.gap,
                              raw_status=result.raw_status, iterations=result.iterations,
                              extra_stats=result.extra_stats)
        return replace(out, bound=result.bound, warm_start=result.warm_start, portfolio=result.portfolio)

    def decide(self, result: SynthesisResult, inverse_data: tuple,
               solve: Callable[[Problem, dict[str, Any]], SynthesisResult]) -> SynthesisResult:
        """An infeasible *strengthened* problem as what it proves about the continuous-time one.

        The strengthening is sufficient, not necessary: its infeasibility proves nothing by itself.  First
        it is refined where that can help: an unsafe region's arcs, first asked to keep beyond one of its
        faces, may then keep beyond the mean of two faces too (they pass corners).  Then what proves
        something: the certified dense bound is never above the sampled robustness, so if the sampled problem
        is infeasible too, no plan can be certified (``infeasible`` stands).  If the sampled problem has a
        plan, the answer is ``not_found`` (a certified plan may exist), with the sampled optimum as a lower
        bound on the continuous-time one; if that solve is not decided either, ``not_found`` too.
        """
        problem, refinable = inverse_data
        if result.status is not Status.INFEASIBLE:
            return result
        if refinable:  # refine: the arcs may pass corners (the mean of two faces), then judge again
            finer = self.invert(solve(strengthened_problem(problem, corners=True), {}), (problem, False))
            note = "the arcs keep beyond faces or corners (refined after the faces alone were infeasible)"
            if finer.status is not Status.INFEASIBLE:
                return replace(finer, message=f"{finer.message}; {note}" if finer.message else note)
            result = finer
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
