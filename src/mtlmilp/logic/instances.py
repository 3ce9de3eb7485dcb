"""Subformula instances over a horizon: step windows and the (atom, step) pairs a formula can read.

A temporal operator with step interval ``[a, b]`` evaluated at step ``k`` reads
its operand on the *window* ``W_k = [k+a, k+b]`` cut at the horizon ``N``
(:func:`window`; ``b = None`` means "to ``N``").  Following the windows down
from ``(phi, 0)`` gives every instance ``(atom, k)`` of an NNF formula that
some trajectory's robustness can depend on (:func:`reachable_atom_steps`):

* ``&``, ``|`` pass their step on to both operands;
* ``G[a,b] f``, ``F[a,b] f`` at ``k``: ``f`` on ``W_k``;
* ``l U[a,b] r``, ``l R[a,b] r`` at ``k``: ``r`` on ``W_k`` and ``l`` on
  ``[k, max W_k]``; nothing when ``W_k`` is empty (``U`` is then false and
  ``R`` true whatever ``l`` and ``r`` are).

The Boolean and robustness encoders, ``critical`` (its candidate pairs) and
``bnb`` (its row bank) all use these two definitions.
"""

from __future__ import annotations

from ..errors import EncodingError
from .ast import Always, And, Constant, Eventually, Formula, LinearPredicate, Not, Or, Region, Release, Until
from .transform import interval_steps

__all__ = ["reachable_atom_steps", "window"]


def window(k: int, lo: int, hi: int | None, N: int) -> range:
    """Steps ``[k+lo, k+hi]`` cut at ``N`` (``hi = None``: to ``N``)."""
    end = N if hi is None else min(k + hi, N)
    return range(k + lo, end + 1)


def reachable_atom_steps(formula: Formula, dt: float, N: int) -> dict[Formula, frozenset[int]]:
    """``leaf -> steps`` at which the NNF ``formula`` (evaluated at step 0) can read the leaf.

    The leaves are the NNF's atoms as they occur: ``Region``, ``LinearPredicate``,
    ``Not(Region)`` and ``Constant``.  The dict lists them in the order a depth-first
    walk from the root first meets them (``bnb`` numbers its row bank in this order).
    For the ``G``/``&`` fragment these are exactly the atom instances every solution
    must satisfy.

    Raises
    ------
    EncodingError
        For a node that is not in negation normal form or of an unknown class.
    """
    seen: set = set()
    out: dict = {}
    stack = [(formula, 0)]
    while stack:
        g, k = stack.pop()
        if (g, k) in seen:
            continue
        seen.add((g, k))
        if isinstance(g, (Region, LinearPredicate, Constant)):
            out.setdefault(g, set()).add(k)
        elif isinstance(g, Not):
            if not isinstance(g.operand, Region):
                raise EncodingError(f"'{g}' is not in negation normal form (only a region may be negated)")
            out.setdefault(g, set()).add(k)
        elif isinstance(g, (And, Or)):
            stack += [(g.left, k), (g.right, k)]
        elif isinstance(g, (Always, Eventually)):
            lo, hi = interval_steps(g.interval, dt)
            stack += [(g.operand, j) for j in window(k, lo, hi, N)]
        elif isinstance(g, (Until, Release)):
            lo, hi = interval_steps(g.interval, dt)
            W = window(k, lo, hi, N)
            if len(W):
                stack += [(g.right, j) for j in W]
                stack += [(g.left, i) for i in range(k, W[-1] + 1)]
        else:
            raise EncodingError(f"no case for formula node {type(g).__name__} in the step reachability")
    return {leaf: frozenset(ks) for leaf, ks in out.items()}
