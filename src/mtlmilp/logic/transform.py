"""Operations on formulas: negation normal form, horizon, polarity, bounds in steps.

Each is a function with one case per node type; a node type without a case
raises ``TypeError`` rather than being silently skipped.
"""

from __future__ import annotations

import math
from typing import Iterable, Mapping

from ..errors import SpecError, UnknownRegionError
from .ast import (
    Always, And, Constant, Eventually, Formula, Implies, Interval, LinearPredicate, Not, Or,
    Region, Release, Until,
)

DT_TOLERANCE = 1e-9


def nnf(formula: Formula) -> Formula:
    """Negation normal form: negations only directly on :class:`Region` atoms.

    ``->`` becomes ``|``; a negated linear atom becomes the opposite
    inequality; the dualities are ``!G = F!``, ``!F = G!``,
    ``!(l U r) = !l R !r`` and ``!(l R r) = !l U !r``.  Robustness is
    unchanged (tested).

    Parameters
    ----------
    formula : Formula
        Any formula.

    Returns
    -------
    Formula
        The equivalent formula in negation normal form.

    Examples
    --------
    >>> from mtlmilp import parse
    >>> str(nnf(parse("!(G[0,2] goal)")))
    'F[0,2] !goal'
    """
    return _nnf(formula, False)


def _nnf(f: Formula, neg: bool) -> Formula:
    if isinstance(f, Constant):
        return Constant(f.value != neg)
    if isinstance(f, Region):
        return Not(f) if neg else f
    if isinstance(f, LinearPredicate):
        return f.negated() if neg else f
    if isinstance(f, Not):
        return _nnf(f.operand, not neg)
    if isinstance(f, And):
        return (Or if neg else And)(_nnf(f.left, neg), _nnf(f.right, neg))
    if isinstance(f, Or):
        return (And if neg else Or)(_nnf(f.left, neg), _nnf(f.right, neg))
    if isinstance(f, Implies):
        return And(_nnf(f.left, False), _nnf(f.right, True)) if neg else Or(_nnf(f.left, True), _nnf(f.right, False))
    if isinstance(f, Always):
        return (Eventually if neg else Always)(_nnf(f.operand, neg), f.interval)
    if isinstance(f, Eventually):
        return (Always if neg else Eventually)(_nnf(f.operand, neg), f.interval)
    if isinstance(f, Until):
        return (Release if neg else Until)(_nnf(f.left, neg), _nnf(f.right, neg), f.interval)
    if isinstance(f, Release):
        return (Until if neg else Release)(_nnf(f.left, neg), _nnf(f.right, neg), f.interval)
    raise TypeError(f"nnf has no case for formula node {type(f).__name__}")


def is_nnf(formula: Formula) -> bool:
    for node in formula.walk():
        if isinstance(node, Implies):
            return False
        if isinstance(node, Not) and not isinstance(node.operand, Region):
            return False
    return True


def horizon(formula: Formula) -> float:
    """Horizon in seconds: the maximum over the sums of nested upper bounds (inf if unbounded).

    ``hrz(atom) = 0``, ``hrz(G[a,b] f) = b + hrz(f)``, and for ``U``/``R``
    ``b + max(hrz(l), hrz(r))`` (Raman et al. 2014, as the paper uses).

    Parameters
    ----------
    formula : Formula
        Any formula.

    Examples
    --------
    >>> from mtlmilp import parse
    >>> horizon(parse("G[0,2] F[0,1.5] goal"))
    3.5
    """
    f = formula
    if isinstance(f, (Constant, Region, LinearPredicate)):
        return 0.0
    if isinstance(f, Not):
        return horizon(f.operand)
    if isinstance(f, (And, Or, Implies)):
        return max(horizon(f.left), horizon(f.right))
    if isinstance(f, (Always, Eventually)):
        return f.interval.hi + horizon(f.operand)
    if isinstance(f, (Until, Release)):
        return f.interval.hi + max(horizon(f.left), horizon(f.right))
    raise TypeError(f"horizon has no case for formula node {type(f).__name__}")


def minimum_horizon(formula: Formula) -> float:
    """Seconds a trajectory must cover for every window to be non-empty: :func:`horizon` with an
    unbounded operator counting only its lower bound (it runs to whatever horizon is chosen)."""
    f = formula
    if isinstance(f, (Constant, Region, LinearPredicate)):
        return 0.0
    if isinstance(f, Not):
        return minimum_horizon(f.operand)
    if isinstance(f, (And, Or, Implies)):
        return max(minimum_horizon(f.left), minimum_horizon(f.right))
    if not isinstance(f, (Always, Eventually, Until, Release)):  # before reading an interval it may not have
        raise TypeError(f"minimum_horizon has no case for formula node {type(f).__name__}")
    reach = f.interval.hi if f.interval.bounded else f.interval.lo
    if isinstance(f, (Always, Eventually)):
        return reach + minimum_horizon(f.operand)
    return reach + max(minimum_horizon(f.left), minimum_horizon(f.right))


def seconds_to_steps(seconds: float, dt: float, what: str) -> int:
    """``seconds / dt`` as an integer, or a :class:`SpecError` naming ``what``."""
    if not (dt > 0 and math.isfinite(dt)):
        raise SpecError(f"the sample time dt must be a positive number, got {dt!r}")
    ratio = seconds / dt
    if not math.isfinite(ratio):
        raise SpecError(f"{what} {seconds:g} s is not a finite number of steps of dt = {dt:g} s")
    steps = round(ratio)
    if abs(steps * dt - seconds) > DT_TOLERANCE * max(1.0, abs(seconds)):
        raise SpecError(f"{what} {seconds:g} s is not a multiple of dt = {dt:g} s")
    return int(steps)


def interval_steps(interval: Interval, dt: float, where: str = "") -> tuple[int, int | None]:
    """``[a, b]`` in seconds -> ``(a/dt, b/dt)`` in steps; ``None`` for an unbounded end."""
    label = f"bound of {where}" if where else "time bound"
    lo = seconds_to_steps(interval.lo, dt, label)
    hi = seconds_to_steps(interval.hi, dt, label) if interval.bounded else None
    return lo, hi


def horizon_steps(formula: Formula, dt: float) -> int | None:
    """The horizon in sample steps, or ``None`` when an operator is unbounded.

    Every time bound is checked to be a multiple of ``dt``.
    """
    check_bounds(formula, dt)
    h = horizon(formula)
    return None if math.isinf(h) else seconds_to_steps(h, dt, "horizon")


def check_bounds(formula: Formula, dt: float) -> None:
    """Raise :class:`SpecError` naming the first time bound that is not a multiple of ``dt``."""
    for node in formula.walk():
        interval = getattr(node, "interval", None)
        if interval is not None:
            try:
                interval_steps(interval, dt)
            except SpecError:  # the same check again, naming the operator (printing is the costly part)
                interval_steps(interval, dt, f"'{node}'")


def regions(formula: Formula) -> set[str]:
    return {node.name for node in formula.walk() if isinstance(node, Region)}


def output_names(formula: Formula) -> set[str]:
    return {name for node in formula.walk() if isinstance(node, LinearPredicate) for name in node.names}


def polarity(formula: Formula) -> tuple[frozenset[str], frozenset[str]]:
    """``(safe, unsafe)`` region names: those that occur positively / negated in the NNF.

    The paper shrinks safe regions and bloats unsafe ones by ``rho_d``
    (eq. predRobust).  A region can be in both sets.

    Parameters
    ----------
    formula : Formula
        Any formula (its NNF decides the polarity).
    """
    normal = nnf(formula)
    negated = {n.operand.name for n in normal.walk() if isinstance(n, Not)}  # type: ignore[attr-defined]
    positive = {n.name for n in _positive_regions(normal)}
    return frozenset(positive), frozenset(negated)


def _positive_regions(f: Formula) -> Iterable[Region]:
    if isinstance(f, Region):
        yield f
    elif isinstance(f, Not):
        return
    else:
        for child in f.children():
            yield from _positive_regions(child)


def check_regions(formula: Formula, known: Mapping[str, object] | Iterable[str]) -> None:
    """Raise :class:`UnknownRegionError` for the first region name that is not defined."""
    names = set(known)
    for name in sorted(regions(formula)):
        if name not in names:
            choices = ", ".join(sorted(names)) or "none"
            raise UnknownRegionError(f"unknown region '{name}' in the formula (defined: {choices})")


def rewrite_names(f: Formula, region, term) -> Formula:
    """``f`` with every region name mapped by ``region(name)`` and every linear-atom name by ``term(name)``."""
    if isinstance(f, Constant):
        return f
    if isinstance(f, Region):
        return Region(region(f.name))
    if isinstance(f, LinearPredicate):
        return LinearPredicate(tuple((term(n), c) for n, c in f.terms), f.bound, f.strict, f.flipped)
    if isinstance(f, Not):
        return Not(rewrite_names(f.operand, region, term))
    if isinstance(f, (And, Or, Implies)):
        return type(f)(rewrite_names(f.left, region, term), rewrite_names(f.right, region, term))
    if isinstance(f, (Always, Eventually)):
        return type(f)(rewrite_names(f.operand, region, term), f.interval)
    if isinstance(f, (Until, Release)):
        return type(f)(rewrite_names(f.left, region, term), rewrite_names(f.right, region, term), f.interval)
    raise TypeError(f"the name rewrite has no case for formula node {type(f).__name__}")
