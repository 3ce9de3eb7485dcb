"""Units the solvers can stand behind: problems of very large or very small lengths are solved rescaled.

Why.  The solvers' tolerances are absolute: HiGHS's primal feasibility (1e-7) and integrality
(1e-6) tolerances, the big-M of every disjunction (the range of ``a . y`` over the output box),
the monitor's acceptance ``rho >= rho_d - 1e-6``.  A problem whose lengths are of order 1e9 has
big-M values of 1e10 (an integrality slack of 1e-6 lets a "switched off" row move by 1e4, so a
MILP can call a cheaper, infeasible choice of disjuncts optimal); one of order 1e-6 is below the
feasibility tolerance itself (a region 1e-6 wide is a point to HiGHS, and a robustness 1e-6 too
small passes the check).

What.  For a linear system every length can be divided by one number ``s`` without changing the
problem: with ``x~ = x / s``, ``u~ = u / s``,

.. math::

    \\tilde x_{k+1} = A \\tilde x_k + B \\tilde u_k, \\qquad \\tilde y_k = C \\tilde x_k = y_k / s,

state, input and output bounds, ``x0``, ``x_ref`` and the fixed past inputs divide by ``s``; a region
``A y <= b`` becomes ``A y~ <= b / s`` (rows keep unit length, so every margin divides by ``s``); a
linear atom ``a . y <= c`` becomes ``a . y~ <= c / s`` (its robustness ``c - a.y`` divides by ``s``);
``rho_d`` divides by ``s``.  So the robustness of every trajectory divides by ``s``, the constraint
``rho >= rho_d`` is the same set of input sequences, and the cost ``sum |R u| + sum |Q (x - x_ref)|``
(and any positively homogeneous cost) is multiplied by a constant: the same optimum.  ``s`` is a
power of two, so the division and the map back (``x = s x~``, ``u = s u~``) are exact in floating
point.

When.  :func:`length_scale` measures the problem by the lengths its formula talks about (the
regions' faces, the linear atoms' bounds, ``x0``'s outputs and ``rho_d``) and rescales only when
that size is outside ``[2^-7, 2^13]`` (about 0.008 to 8000): every bundled scenario, and any problem
in metres, keeps ``s = 1`` and is solved exactly as before.  Otherwise ``s`` brings the size to about 8.

Always checked in the user's units.  :class:`Rescale` (a reduction, :mod:`mtlmilp.reductions`) maps the answer back and re-checks it with
:func:`~mtlmilp.result.verified_result` on the *original* problem, whose tolerances scale with
the problem (:attr:`Problem.robustness_tolerance`).  A problem that cannot be rescaled (an MLD system,
whose binary inputs and auxiliary variables have no common unit) but whose size is outside the band is
refused with a one-line :class:`~mtlmilp.errors.SpecError`.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from ..errors import SpecError
from ..geometry import Polytope
from ..logic.ast import (
    Always, And, Constant, Eventually, Formula, Implies, LinearPredicate, Not, Or, Region, Release, Until,
)
from ..problem import Problem, problem_length, scale_band
from ..result import SynthesisResult, verified_result
from ..systems.kind import is_linear
from .reduction import Reduction

__all__ = ["Rescale", "big_m_box", "check_conditioning", "length_scale", "scaled_problem"]

#: The widest output range a big-M method (``full``, ``critical``) is given, in typical lengths of the
#: problem: measured on phi1 with every state and input bound at B (range ~ 2B, typical length 4), HiGHS
#: stays exact up to B = 5e4 and reports a wrong optimum at B = 1e5; Gurobi is exact at B = 1e4 and wrong
#: from B = 1.6e4 (range / length ~ 8e3) on.  The limit keeps a factor of two below that.
MAX_BIG_M_RATIO = 2.0 ** 12

#: Column bounds wider than this many typical lengths are cut by reachability for the big-M values.
TIGHTEN_RATIO = 2.0 ** 8

#: Methods whose formula encoding has big-M rows (bnb solves LPs without them).
BIG_M_METHODS = ("full", "critical")


def length_scale(problem: Problem) -> float:
    """The power of two ``s`` the problem is solved in (``1.0`` for a problem of ordinary size)."""
    return problem.length_scale


#: A linear atom whose coefficient vector has a norm outside ``[2^-10, 2^10]`` is normalised for the solvers.
ATOM_BAND = (-10, 10)

#: Margin (in the solver's units) by which a normalised atom is tightened, so that rounding in the solver's
#: units never shows as a deficit once multiplied back by the atom's norm.
ATOM_MARGIN = 1e-9


def _atom_unit(f: LinearPredicate) -> float:
    """The power of two nearest the norm of ``f``'s coefficients, or 1 when that norm is ordinary."""
    norm = math.sqrt(sum(c * c for _, c in f.terms))
    if norm == 0 or 2.0 ** ATOM_BAND[0] <= norm <= 2.0 ** ATOM_BAND[1]:
        return 1.0
    return float(2.0 ** round(math.log2(norm)))


def _needs_atoms(f: Formula) -> bool:
    stack = [f]
    while stack:
        g = stack.pop()
        if isinstance(g, LinearPredicate) and _atom_unit(g) != 1.0:
            return True
        stack.extend(g.children())
    return False


def _scale_formula(f: Formula, s: float, rho: float, normalise: bool) -> Formula:
    """Every linear atom's bound divided by ``s`` (its coefficients are per unit length: unchanged).

    With ``normalise``, an atom ``a . y <= c`` with an extreme norm ``|a|`` (outside :data:`ATOM_BAND`)
    becomes ``(a / l) . y <= (c - rho) / l + rho - ATOM_MARGIN`` with ``l`` the power of two nearest
    ``|a|``: it holds with robustness ``rho`` exactly when the original does (up to the margin), so the
    constraint ``rho_phi >= rho`` is the same, while big-M values and tolerances see unit rows.  (The
    robustness *values* inside the solver then differ, which is why a ``max_robustness`` objective is
    not normalised.)
    """
    if isinstance(f, LinearPredicate):
        bound = f.bound / s
        unit = _atom_unit(f) if normalise else 1.0
        if unit == 1.0:
            return LinearPredicate(f.terms, bound, f.strict, f.flipped)
        terms = tuple((name, c / unit) for name, c in f.terms)
        return LinearPredicate(terms, (bound - rho) / unit + rho - ATOM_MARGIN, f.strict, f.flipped)
    if isinstance(f, (Constant, Region)):
        return f
    if isinstance(f, Not):
        return Not(_scale_formula(f.operand, s, rho, normalise))
    if isinstance(f, (And, Or, Implies)):
        return type(f)(_scale_formula(f.left, s, rho, normalise), _scale_formula(f.right, s, rho, normalise))
    if isinstance(f, (Always, Eventually)):
        return type(f)(_scale_formula(f.operand, s, rho, normalise), f.interval)
    if isinstance(f, (Until, Release)):
        return type(f)(_scale_formula(f.left, s, rho, normalise), _scale_formula(f.right, s, rho, normalise),
                       f.interval)
    raise TypeError(f"no case for formula node {type(f).__name__}")  # pragma: no cover


def _scale_system(system, s: float):
    from ..systems import LinearSystem

    # x/s and u/s obey the same dynamics, discrete and continuous: A, B, C and (Ac, Bc) are unchanged.  The
    # continuous-time model must come along, or the path between samples would be taken as the chords.
    return LinearSystem(system.A, system.B, system.C, system.dt,
                        np.asarray(system.state_lower, float) / s, np.asarray(system.state_upper, float) / s,
                        np.asarray(system.input_lower, float) / s, np.asarray(system.input_upper, float) / s,
                        output_names=system.output_names, Ac=system.Ac, Bc=system.Bc)


def _poly(p: Polytope, s: float) -> Polytope:
    return Polytope(p.A, np.asarray(p.b) / s, p.name)


def _keeps_values(problem: Problem) -> bool:
    """Whether the objective reads robustness values (then linear atoms keep their own units)."""
    goal = getattr(problem, "objective", None)
    return getattr(goal, "kind", "l1") == "max_robustness"


def scaled_problem(problem: Problem, s: float, normalise: bool = True) -> Problem:
    """``problem`` with every length divided by ``s``, and extreme linear atoms normalised (module docstring)."""
    normalise = normalise and not _keeps_values(problem)
    if s != 1.0 and not is_linear(problem.system):  # pragma: no cover - check_scalable refuses it
        raise SpecError("only a linear system can be rescaled")
    system = problem.system if s == 1.0 else _scale_system(problem.system, s)
    history = None
    if problem.region_history:
        history = {k: tuple((step, _poly(p, s)) for step, p in v) for k, v in problem.region_history.items()}
    out = replace(
        problem,
        system=system,
        x0=np.asarray(problem.x0, float) / s,
        formula=_scale_formula(problem.formula, s, problem.rho_d / s, normalise),
        regions={k: _poly(p, s) for k, p in problem.regions.items()},
        rho_d=problem.rho_d / s,
        x_ref=None if problem.x_ref is None else np.asarray(problem.x_ref, float) / s,
        fixed_inputs=None if problem.fixed_inputs is None else np.asarray(problem.fixed_inputs, float) / s,
        region_history=history,
    )
    return out


def big_m_box(problem: Problem, y_lo: np.ndarray, y_hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The output box ``(N+1, p)`` the big-M values are taken from: the columns' bounds cut by interval
    reachability from ``x0`` (:func:`~mtlmilp.systems.reach.reachable_output_box`) for a linear system.

    Every trajectory that respects the dynamics and the bounds lies in it, so a big-M taken from it
    is valid, and it is far tighter than the state bounds when those are loose but the inputs are not.
    Bounds within :data:`TIGHTEN_RATIO` typical lengths are kept as they are (the same model as ever).
    """
    y_lo = np.asarray(y_lo, float)
    y_hi = np.asarray(y_hi, float)
    if not is_linear(problem.system):
        return y_lo, y_hi
    width = y_hi - y_lo
    width = width[np.isfinite(width)]
    if width.size == y_hi.size and float(width.max(initial=0.0)) <= TIGHTEN_RATIO * problem_length(problem):
        return y_lo, y_hi  # bounds of the problem's own size: the model stays as it always was
    from ..systems.reach import reachable_output_box

    r_lo, r_hi = reachable_output_box(problem.system, problem.x0, problem.horizon_steps, problem.fixed_inputs)
    lo = np.maximum(np.broadcast_to(y_lo, r_lo.shape), r_lo)
    hi = np.minimum(np.broadcast_to(y_hi, r_hi.shape), r_hi)
    # an empty box (a problem infeasible from its bounds) keeps the columns' own bounds: the solver says so
    return np.where(lo <= hi, lo, y_lo), np.where(lo <= hi, hi, y_hi)


def check_conditioning(problem: Problem, method: str) -> None:
    """Refuse a big-M method on a problem whose outputs range over far more than its typical length.

    Raises
    ------
    SpecError
        One line: the range, the length and what to do (tighter bounds, or ``bnb``).
    """
    if method not in BIG_M_METHODS or not is_linear(problem.system):
        return
    from ..systems.reach import reachable_output_box

    lo, hi = (np.asarray(v, float) for v in problem.system.output_bounds())
    r_lo, r_hi = reachable_output_box(problem.system, problem.x0, problem.horizon_steps, problem.fixed_inputs)
    width = np.minimum(hi, r_hi) - np.maximum(lo, r_lo)
    width = width[np.isfinite(width)]
    if not width.size:
        return
    span = float(width.max())
    length = problem_length(problem)
    if span > MAX_BIG_M_RATIO * length:
        raise SpecError(f"the outputs can range over {span:.3g} (from the state and input bounds), "
                        f"{span / length:.2g} times the problem's typical length {length:.3g}: the big-M rows "
                        f"of method '{method}' cannot be solved reliably there; give tighter state/input "
                        "bounds, or use method bnb (no big-M)")


def check_scalable(problem: Problem) -> float:
    """The scale to solve ``problem`` in, or a :class:`SpecError` when it needs one it cannot have."""
    s = problem.length_scale
    if s != 1.0 and _keeps_values(problem):
        lo, hi = scale_band()
        raise SpecError(f"the problem's lengths are of order {problem_length(problem):.3g}, outside {lo:g} .. "
                        f"{hi:g}, where the solvers' absolute tolerances hold; a max_robustness objective is "
                        "not rescaled internally: state the problem in other units")
    if s != 1.0 and not is_linear(problem.system):
        lo, hi = scale_band()
        raise SpecError(f"the problem's lengths are of order {problem_length(problem):.3g}, outside "
                        f"{lo:g} .. {hi:g}, where the solvers' absolute tolerances hold, and an MLD system "
                        "cannot be rescaled internally: state it in other units")
    return s


def _scale_warm_start(warm, factor: float):
    """A :class:`~mtlmilp.result.WarmStart` with its trajectories (incumbent, iterate) times ``factor``."""
    def scaled(pair):
        return None if pair is None else (np.asarray(pair[0], float) * factor, np.asarray(pair[1], float) * factor)

    return replace(warm, incumbent=scaled(warm.incumbent), iterate=scaled(warm.iterate))


class Rescale(Reduction):
    """The rescaling as a reduction: lengths divided by ``s`` (and extreme linear atoms normalised) for the
    method, the answer multiplied back and re-verified on the original problem.

    ``method`` decides the conditioning check (:func:`check_conditioning`, for the big-M methods), made
    on the problem the method will see.  For a problem of ordinary size (``s = 1``, no extreme atom) it
    is the identity.
    """

    name = "rescale"

    def __init__(self, method: str = "") -> None:
        self.method = method

    def accepts(self, problem: Problem) -> bool:
        # a robust problem's disturbance box is in the user's units (it is not rescaled yet): solved as it is
        return not problem.robust

    def apply(self, problem: Problem, method_options: dict) -> tuple[Problem, dict, tuple | None]:
        s = check_scalable(problem)
        atoms = not _keeps_values(problem) and _needs_atoms(problem.formula)
        if s == 1.0 and not atoms:
            check_conditioning(problem, self.method)
            return problem, method_options, None
        scaled = scaled_problem(problem, s)
        check_conditioning(scaled, self.method)
        opts = dict(method_options)
        if opts.get("warm_start") is not None:
            opts["warm_start"] = _scale_warm_start(opts["warm_start"], 1.0 / s)
        return scaled, opts, (problem, s, atoms)

    def invert(self, result: SynthesisResult, inverse_data: tuple | None) -> SynthesisResult:
        """The answer (``x``, ``u``) multiplied back and re-verified on the original problem; the bound and
        the iterations' costs follow the cost's ratio, their robustness is multiplied by ``s``, a warm
        start's trajectories by ``s``."""
        if inverse_data is None:
            return result
        problem, s, atoms = inverse_data
        res = result
        x = None if res.x is None else np.asarray(res.x, float) * s
        u = None if res.u is None else np.asarray(res.u, float) * s
        out = verified_result(problem, res.status, x, u, method=res.method, solver=res.solver,
                              encoding=res.encoding, message=res.message, timings=res.timings, counts=res.counts,
                              gap=res.gap, raw_status=res.raw_status, iterations=())
        ratio = (out.cost / res.cost) if (out.cost is not None and res.cost) else s
        bound = None if res.bound is None else res.bound * ratio
        iterations = tuple(replace(it, robustness=it.robustness * s,
                                   cost=None if it.cost is None else it.cost * ratio) for it in res.iterations)
        warm = getattr(res, "warm_start", None)
        if warm is not None:
            out = replace(out, warm_start=_scale_warm_start(warm, s))
        note = "; ".join(([f"solved with lengths divided by 2^{int(math.log2(s))}"] if s != 1.0 else [])
                         + (["linear atoms of extreme norm normalised"] if atoms else []))
        return replace(out, bound=bound, iterations=iterations, portfolio=getattr(res, "portfolio", None),
                       message=f"{out.message}; {note}" if out.message else note)
