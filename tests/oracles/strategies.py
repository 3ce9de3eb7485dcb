"""Hypothesis strategies shared by the logic tests: formulas, intervals, trajectories.

Formulas range over the regions ``a, b, c`` and linear atoms over the outputs
``x, y``; every time bound is a multiple of 0.5 s so that ``dt = 0.5`` fits
all of them.
"""

from __future__ import annotations

import math

import numpy as np
from hypothesis import strategies as st

from mtlmilp.logic import (
    FALSE, TRUE, Always, And, Eventually, Implies, Interval, LinearPredicate, Not, Or, Region, Release,
    Until,
)

REGION_NAMES = ("a", "b", "c")
OUTPUT_NAMES = ("x", "y")

halves = st.integers(min_value=-8, max_value=8).map(lambda k: k / 2)
nonzero_halves = st.integers(1, 8).flatmap(lambda k: st.sampled_from([k / 2, -k / 2]))


@st.composite
def intervals(draw, max_hi_halves: int = 6, unbounded: bool = True) -> Interval:
    """``[lo, hi]`` with both ends multiples of 0.5 s; sometimes ``[lo, inf]``."""
    lo = draw(st.integers(0, max_hi_halves)) / 2
    if unbounded and draw(st.integers(0, 4)) == 0:
        return Interval(lo, math.inf)
    hi = lo + draw(st.integers(0, max_hi_halves)) / 2
    return Interval(lo, hi)


@st.composite
def linear_atoms(draw, names=OUTPUT_NAMES) -> LinearPredicate:
    """An inequality over a non-empty subset of ``names``, built as the parser builds it."""
    chosen = draw(st.lists(st.sampled_from(names), min_size=1, max_size=len(names), unique=True))
    terms = tuple((n, draw(nonzero_halves)) for n in chosen)
    bound = draw(halves)
    # ``flipped`` only changes the text (``-a.y >= -c`` instead of ``a.y <= c``).
    return LinearPredicate(terms, bound, draw(st.booleans()), draw(st.booleans()))


def atoms(linear: bool = True, regions: bool = True, constants: bool = True):
    choices = []
    if regions:
        choices.append(st.sampled_from([Region(n) for n in REGION_NAMES]))
    if linear:
        choices.append(linear_atoms())
    if constants:
        choices.append(st.sampled_from([TRUE, FALSE]))
    return st.one_of(*choices)


def formulas(
    leaves=None, *, max_leaves: int = 8, bounded_only: bool = False, max_hi_halves: int = 6,
    implies: bool = True, release: bool = True,
):
    """Random formulas with every operator (``Release``/``Implies`` optional)."""
    leaves = atoms() if leaves is None else leaves
    iv = intervals(max_hi_halves=max_hi_halves, unbounded=not bounded_only)

    def extend(children):
        options = [
            children.map(Not),
            st.builds(And, children, children),
            st.builds(Or, children, children),
            st.builds(Always, children, iv),
            st.builds(Eventually, children, iv),
            st.builds(Until, children, children, iv),
        ]
        if implies:
            options.append(st.builds(Implies, children, children))
        if release:
            options.append(st.builds(Release, children, children, iv))
        return st.one_of(*options)

    return st.recursive(leaves, extend, max_leaves=max_leaves)


def trajectories(min_len: int = 1, max_len: int = 12, dim: int = 2):
    """``(T, dim)`` arrays of multiples of 0.25 in [-3, 3] (ties happen often, on purpose)."""
    return st.integers(min_len, max_len).flatmap(
        lambda T: st.lists(
            st.lists(st.integers(-12, 12), min_size=dim, max_size=dim), min_size=T, max_size=T
        ).map(lambda rows: np.array(rows, dtype=float) / 4.0)
    )
