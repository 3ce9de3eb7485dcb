"""Why a problem is infeasible, where that is cheap to prove.

A solver that finds no trajectory says only that its search is exhausted.  This module
looks for a cause that needs no search: an atom instance ``(atom, k)`` that no trajectory
can satisfy with margin ``rho_d``, because

* a safe region is **emptied** by ``rho_d``: rows have unit length, so ``shrink(rho_d)``
  is empty exactly when ``rho_d`` exceeds the region's inradius (its Chebyshev radius),
  the largest ``rho_d`` the region allows;
* the outputs **cannot be there at step k**: :func:`reachable_output_box` bounds
  ``y_k`` from ``x_0``, the input bounds and the state bounds (interval arithmetic on
  ``x_{k+1} = A x_k + B u_k``, cut by the state box each step; exact at ``k = 0``).  A safe
  region whose shrunk bounding box misses that box, an unsafe region whose bloated set
  contains the whole box, or a linear atom ``a.y <= c - rho_d`` whose least value over the
  box is above ``c - rho_d`` is false at ``k`` for every input sequence.

**Continuous time**: :func:`mtlmilp.solve` hands the methods the strengthened sampled problem
(:mod:`mtlmilp.reductions.dense_time`), and the verification of each answer diagnoses the problem it
was given; a cause found on the user's problem holds in dense time too (the dense bound is never above
the sampled robustness).

Each atom instance then gets the signal ``-1`` (proven false) or ``+1`` (not proven), and
the robustness monitor combines them with the formula's own min/max semantics
(``Monitor.evaluate(atom_signals=...)``).  A negative value at step 0 proves the problem
infeasible; the monitor's witness chain leads from the root to one atom instance that
makes it so, which is what :func:`explain_infeasible` reports, together with the part of
the formula (the top-level conjunct) that cannot be met.  The bounds are outer bounds, so
a cause is only ever reported when it is one; when none is found, the problem may still be
infeasible for reasons that need the search (a combination of requirements).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import cast

import numpy as np

from .logic import And, Constant, Eventually, LinearPredicate, Not, Region, Until
from .problem import Problem

__all__ = ["InfeasibilityCause", "explain_infeasible", "reachable_output_box"]

# conflicting_parts, which calls solve, lives above the methods: mtlmilp.solvers.explain.

#: An atom counts as unsatisfiable at a step only when it misses by more than this.
PROOF_TOLERANCE = 1e-9

#: Box corners tested for "an unsafe region covers every reachable output" (2**p of them).
MAX_CORNER_OUTPUTS = 8


@dataclass(frozen=True)
class InfeasibilityCause:
    """A proof that no trajectory satisfies the formula with robustness ``rho_d``.

    Attributes
    ----------
    part : str
        The part of the formula that cannot be met (a top-level conjunct of the NNF).
    atom : str
        The atom that makes it so (``goal``, ``!shelf``, ``T >= 21``).
    step : int
        The step at which the witness reads the atom.
    reason : str
        Why that atom cannot hold there, in words.
    """

    part: str
    atom: str
    step: int
    reason: str

    def __str__(self) -> str:
        return f"'{self.part}' cannot be met: {self.reason}"


def reachable_output_box(problem: Problem) -> tuple[np.ndarray, np.ndarray]:
    """Outer bounds of ``y_k`` for ``k = 0 .. N`` over every admissible input sequence of ``problem``.

    A linear system: :func:`mtlmilp.systems.reach.reachable_output_box` from ``x_0`` (inputs already
    applied, ``problem.fixed_inputs``, are points), cut by the output bounds of the state box.  Other
    systems (MLD): only the output bounds of the state box.

    Returns
    -------
    lo, hi : numpy.ndarray, shape (N + 1, p)
    """
    from .systems.kind import is_linear
    from .systems.reach import reachable_output_box as linear_reach

    sysm = problem.system
    N = problem.horizon_steps
    o_lo, o_hi = (np.asarray(v, float) for v in sysm.output_bounds())
    lo = np.tile(o_lo, (N + 1, 1))
    hi = np.tile(o_hi, (N + 1, 1))
    if not is_linear(sysm):
        return lo, hi
    r_lo, r_hi = linear_reach(sysm, problem.x0, N, problem.fixed_inputs)
    return np.maximum(lo, r_lo), np.minimum(hi, r_hi)


def _inradius(poly) -> float:
    cached = poly.__dict__.get("_inradius")
    if cached is None:
        cached = float(poly.chebyshev()[1])
        object.__setattr__(poly, "_inradius", cached)
    return cached


def _bounding_box(poly):
    cached = poly.__dict__.get("_bbox")
    if cached is None:
        cached = poly.bounding_box()
        object.__setattr__(poly, "_bbox", cached)
    return cached


def _fmt(v) -> str:
    return "(" + ", ".join(f"{float(a):.4g}" for a in np.atleast_1d(v)) + ")"


class _Atoms:
    """Per atom instance: proven false or not, and the words for why."""

    def __init__(self, problem: Problem):
        self.problem = problem
        self.schedule = problem.region_schedule
        self.rho = problem.rho_d
        self.dt = problem.dt
        lo, hi = reachable_output_box(problem)
        self.p = lo.shape[1]
        self.names = problem.signal_names
        if problem.uses_inputs:  # the input columns of the signal: the input box (a point once applied)
            m = problem.system.n_inputs
            u_lo = np.tile(np.asarray(problem.system.input_lower, float), (len(lo), 1))
            u_hi = np.tile(np.asarray(problem.system.input_upper, float), (len(lo), 1))
            fixed = problem.fixed_inputs
            if fixed is not None:
                held = np.vstack([fixed, fixed[-1:]])[: len(lo)] if len(fixed) >= len(lo) - 1 else fixed
                u_lo[: len(held)] = held[:, :m]
                u_hi[: len(held)] = held[:, :m]
            lo, hi = np.hstack([lo, u_lo]), np.hstack([hi, u_hi])
        self.lo, self.hi = lo, hi

    def false_steps(self, atom) -> np.ndarray:
        """Boolean mask over ``k = 0 .. N``: the atom is false at ``k`` for every trajectory.

        A region that changes over time is judged per segment, with the polytope it has there;
        regions live in the output columns of the signal.
        """
        if isinstance(atom, (Region, Not)):
            name = atom.name if isinstance(atom, Region) else cast(Region, atom.operand).name  # an atom's ! is on a region
            lo, hi = self.lo[:, : self.p], self.hi[:, : self.p]
            out = np.zeros(len(lo), bool)
            for a, b, poly in self.schedule.segments(name, len(lo)):
                out[a:b] = self._region_false(atom, poly, lo[a:b], hi[a:b])
            return out
        return self._linear_false(atom)

    def _region_false(self, atom, poly, lo, hi) -> np.ndarray:
        rho = self.rho
        if isinstance(atom, Region):
            if _inradius(poly) < rho - PROOF_TOLERANCE:
                return np.ones(len(lo), bool)
            r_lo, r_hi = _bounding_box(poly.shrink(rho))
            return np.any((hi < r_lo - PROOF_TOLERANCE) | (lo > r_hi + PROOF_TOLERANCE), axis=1)
        # an unsafe region: false where the bloated set covers the whole box
        poly = poly.bloat(rho)
        p = lo.shape[1]
        if p > MAX_CORNER_OUTPUTS or not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
            return np.zeros(len(lo), bool)
        out = np.zeros(len(lo), bool)
        for k in range(len(lo)):
            corners = np.array(list(itertools.product(*zip(lo[k], hi[k]))))
            out[k] = bool(np.all(poly.margin(corners) > PROOF_TOLERANCE))
        return out

    def _linear_false(self, atom) -> np.ndarray:
        lo, hi, rho = self.lo, self.hi, self.rho
        if isinstance(atom, LinearPredicate):
            a = np.zeros(len(self.names))
            for name, c in atom.terms:
                a[self.names.index(name)] += c
            with np.errstate(invalid="ignore"):
                least = np.where(a > 0, a * lo, np.where(a < 0, a * hi, 0.0)).sum(axis=1)
            return least > atom.bound - rho + PROOF_TOLERANCE
        return np.zeros(len(lo), bool)

    def reason(self, atom, step: int, mask: np.ndarray, window: tuple[int, int] | None) -> str:
        """Why ``atom`` cannot hold at ``step`` (or anywhere in ``window``, for an F / U)."""
        rho, dt = self.rho, self.dt
        possible = np.flatnonzero(~mask)
        if window is not None and window[0] != window[1]:
            where = f"between t = {window[0] * dt:g} s and {window[1] * dt:g} s"
        else:
            where = f"at t = {step * dt:g} s"
        if isinstance(atom, Region):
            poly = self.schedule.at(atom.name, step)
            radius = _inradius(poly)
            if radius < rho - PROOF_TOLERANCE:
                return (f"region '{atom.name}' is empty once shrunk by rho_d = {rho:g}; the largest rho_d it "
                        f"allows is {max(radius, 0.0):.4g} (its inradius)")
            what = f"region '{atom.name}'" + (f" shrunk by rho_d = {rho:g}" if rho else "")
            if step == 0 and (window is None or window[1] == 0):
                return f"at t = 0 the output {_fmt(self.lo[0, : self.p])} is outside {what}"
            return f"the outputs cannot be in {what} {where}{self._earliest(possible)}"
        if isinstance(atom, Not):
            name = cast(Region, atom.operand).name  # an atom's ! is on a region
            what = f"region '{name}'" + (f" bloated by rho_d = {rho:g}" if rho else "")
            if step == 0:
                return f"at t = 0 the output {_fmt(self.lo[0, : self.p])} is inside {what}, which '!{name}' forbids"
            return f"every output reachable {where} lies inside {what}, which '!{name}' forbids"
        need = f"'{atom}'" + (f" with margin rho_d = {rho:g}" if rho else "")
        if step == 0 and (window is None or window[1] == 0):
            return f"at t = 0 the output {_fmt(self.lo[0, : self.p])} does not satisfy {need}"
        return f"no reachable value satisfies {need} {where}{self._earliest(possible)}"

    def _earliest(self, possible: np.ndarray) -> str:
        fixed = self.problem.fixed_inputs  # a receding-horizon step: the past is applied, the state now is known
        start = "x0" if fixed is None else f"the state at t = {len(fixed) * self.dt:g} s"
        if not len(possible):
            return f" (nor at any step of the horizon, from {start} and the state and input bounds)"
        return (f" (from {start} within the state and input bounds it cannot be reached before "
                f"t = {possible[0] * self.dt:g} s)")


def _atoms_of(formula):
    return {g for g in formula.walk()
            if isinstance(g, (Region, LinearPredicate)) or (isinstance(g, Not) and isinstance(g.operand, Region))}


def explain_infeasible(problem: Problem) -> InfeasibilityCause | None:
    """A cheap proof that ``problem`` is infeasible, or ``None`` when none is found.

    See the module docstring for the checks; costs one interval propagation over the horizon
    and a few LPs per region (cached on the polytope).
    """
    f = problem.normal_form
    monitor = problem.monitor()
    checker = _Atoms(problem)
    T = problem.horizon_steps + 1
    masks = {atom: checker.false_steps(atom) for atom in _atoms_of(f)}
    required_false = any(isinstance(g, Constant) and not g.value for g in f.walk())
    if not required_false and not any(m.any() for m in masks.values()):
        return None
    signals = {atom: np.where(m, -1.0, 1.0) for atom, m in masks.items()}
    result = monitor.evaluate(np.zeros((T, len(problem.signal_names))), atom_signals=signals)
    if not result.value < 0 or result.critical is None:
        return None
    chain = result.critical.chain
    part = next((link.node for link in chain if not isinstance(link.node, And)), chain[-1].node)
    atom, step = chain[-1].node, chain[-1].step
    window = None
    if len(chain) >= 2 and isinstance(chain[-2].node, (Eventually, Until)) and chain[-2].child in (0, 1):
        parent = chain[-2]
        if isinstance(parent.node, Eventually) or parent.child == 1:
            from .logic import interval_steps

            lo, hi = interval_steps(cast("Eventually | Until", parent.node).interval, problem.dt)
            end = T - 1 if hi is None else min(parent.step + hi, T - 1)
            window = (parent.step + lo, end)
    if isinstance(atom, Constant):  # the witness ends at a `false` the formula requires
        return InfeasibilityCause(str(part), str(atom), step, "it requires 'false', which no trajectory satisfies")
    return InfeasibilityCause(str(part), str(atom), step, checker.reason(atom, step, masks[atom], window))


def _conjuncts(f) -> list:
    """The operands of the ``&`` chain ``f``, left to right (``f`` itself when it is no ``&``)."""
    if isinstance(f, And):
        return _conjuncts(f.left) + _conjuncts(f.right)
    return [f]

