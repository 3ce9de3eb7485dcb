"""The MTL syntax tree: immutable nodes, one class per operator.

Every operator of the language is a node of its own (``Always`` is not an
``Until`` in disguise), so that an encoder, a monitor or a printer can treat
each one as the paper does.  Time bounds are kept in **seconds**, as written;
they are turned into sample steps with :func:`mtlmilp.logic.steps.interval_steps`
once the sample time ``dt`` is known.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Iterator, Union


@dataclass(frozen=True)
class Interval:
    """A closed time interval ``[lo, hi]`` in seconds; ``hi = inf`` means "up to the horizon"."""

    lo: float = 0.0
    hi: float = math.inf

    def __post_init__(self) -> None:
        from ..errors import SpecError

        if not (math.isfinite(self.lo) and self.lo >= 0.0):
            raise SpecError(f"interval lower bound {self.lo!r} must be a finite number >= 0")
        if math.isnan(self.hi) or self.hi < self.lo:
            raise SpecError(f"interval [{self.lo!r}, {self.hi!r}] has its upper bound below its lower bound")

    @property
    def bounded(self) -> bool:
        return math.isfinite(self.hi)

    def __str__(self) -> str:
        hi = "inf" if not self.bounded else _num(self.hi)
        return f"[{_num(self.lo)},{hi}]"


UNBOUNDED = Interval(0.0, math.inf)


def _num(value: float) -> str:
    """Shortest text that parses back to the same float."""
    if float(value).is_integer() and abs(value) < 1e15:
        return str(int(value))
    return repr(float(value))


class Formula:
    """Base of all formula nodes.  Nodes are frozen dataclasses compared by structure."""

    __slots__ = ()

    def children(self) -> tuple["Formula", ...]:
        return ()

    def walk(self) -> Iterator["Formula"]:
        """Every node of the tree, parents before children (left to right; iterative: a nested generator per
        level made a walk over a balanced tree of n nodes cost n log n resumptions)."""
        stack: list[Formula] = [self]
        while stack:
            node = stack.pop()
            yield node
            stack.extend(reversed(node.children()))

    def __str__(self) -> str:
        from .printer import to_text

        return to_text(self)

    # Operator sugar for building formulas in Python.
    def __and__(self, other: "Formula") -> "Formula":
        return And(self, other)

    def __or__(self, other: "Formula") -> "Formula":
        return Or(self, other)

    def __invert__(self) -> "Formula":
        return Not(self)

    def __rshift__(self, other: "Formula") -> "Formula":
        return Implies(self, other)


# --- atoms -------------------------------------------------------------------


@dataclass(frozen=True)
class Constant(Formula):
    """``true`` or ``false``; its robustness is +inf or -inf."""

    value: bool


TRUE = Constant(True)
FALSE = Constant(False)


@dataclass(frozen=True)
class Region(Formula):
    """The output lies in the polytope called ``name`` (robustness: the signed distance)."""

    name: str


@dataclass(frozen=True)
class LinearPredicate(Formula):
    """``sum_i coeffs[i] * outputs[i]  <=  bound`` (``strict`` for ``<``).

    Robustness is the slack ``bound - a.y`` (not normalised, as in RTAMT and
    stlpy).  ``>=`` and ``>`` are stored with negated coefficients, so every
    linear atom has one orientation and the negation of an atom is again an
    atom (:meth:`negated`).
    """

    terms: tuple[tuple[str, float], ...]  # (output name, coefficient), in written order
    bound: float
    strict: bool = False
    # Written as >= or >: only changes how it prints.
    flipped: bool = field(default=False, compare=False)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(name for name, _ in self.terms)

    def negated(self) -> "LinearPredicate":
        """``not (a.y <= c)`` is ``-a.y < -c``: same robustness, negated."""
        return LinearPredicate(
            tuple((n, -c) for n, c in self.terms), -self.bound, not self.strict, not self.flipped
        )


# --- Boolean connectives -----------------------------------------------------------


@dataclass(frozen=True)
class Not(Formula):
    operand: Formula

    def children(self) -> tuple[Formula, ...]:
        return (self.operand,)


@dataclass(frozen=True)
class And(Formula):
    left: Formula
    right: Formula

    def children(self) -> tuple[Formula, ...]:
        return (self.left, self.right)


@dataclass(frozen=True)
class Or(Formula):
    left: Formula
    right: Formula

    def children(self) -> tuple[Formula, ...]:
        return (self.left, self.right)


@dataclass(frozen=True)
class Implies(Formula):
    left: Formula
    right: Formula

    def children(self) -> tuple[Formula, ...]:
        return (self.left, self.right)


# --- temporal operators ---------------------------------------------------------


@dataclass(frozen=True)
class Always(Formula):
    """``G[a,b] f``: f holds at every step of ``[t+a, t+b]``."""

    operand: Formula
    interval: Interval = UNBOUNDED

    def children(self) -> tuple[Formula, ...]:
        return (self.operand,)


@dataclass(frozen=True)
class Eventually(Formula):
    """``F[a,b] f``: f holds at some step of ``[t+a, t+b]``."""

    operand: Formula
    interval: Interval = UNBOUNDED

    def children(self) -> tuple[Formula, ...]:
        return (self.operand,)


@dataclass(frozen=True)
class Until(Formula):
    """``l U[a,b] r``: r at some ``t'`` in ``[t+a, t+b]`` and l on every step of ``[t, t')``."""

    left: Formula
    right: Formula
    interval: Interval = UNBOUNDED

    def children(self) -> tuple[Formula, ...]:
        return (self.left, self.right)


@dataclass(frozen=True)
class Release(Formula):
    """``l R[a,b] r`` = ``!(!l U[a,b] !r)``: r at every ``t'`` in ``[t+a, t+b]`` unless l held on ``[t, t')``."""

    left: Formula
    right: Formula
    interval: Interval = UNBOUNDED

    def children(self) -> tuple[Formula, ...]:
        return (self.left, self.right)


Atom = Union[Constant, Region, LinearPredicate]
TEMPORAL = (Always, Eventually, Until, Release)


def _cache_hash(cls) -> None:
    """Keep a composite node's structural hash after the first use: the generated one hashes the whole
    subtree every time, which made dict lookups of a team's 45,000-conjunct formula quadratic.  The
    cache is dropped when pickled (string hashes differ between processes)."""
    structural = cls.__hash__

    def __hash__(self) -> int:
        cached = self.__dict__.get("_hash")
        if cached is None:
            cached = structural(self)
            object.__setattr__(self, "_hash", cached)
        return cached

    cls.__hash__ = __hash__


def _state_without_hash(self) -> dict:
    state = dict(self.__dict__)
    state.pop("_hash", None)
    return state


_COMPOSITES: tuple[type, ...] = (Not, And, Or, Implies, Always, Eventually, Until, Release)
for _composite in _COMPOSITES:
    _cache_hash(_composite)
    setattr(_composite, "__getstate__", _state_without_hash)
