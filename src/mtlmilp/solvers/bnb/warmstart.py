"""Warm starts of ``bnb``: a known incumbent, and the commitments/decisions of an earlier solve.

* :func:`external_incumbent` checks a caller's ``(x, u)`` with the search's own
  monitor and the dynamics; a satisfying one gives the first upper bound.
* :func:`describe_state` turns the incumbent's node ``(rows, D)`` into the
  problem-independent :class:`~mtlmilp.result.WarmStart` (commitments
  ``(atom, step, face, "lo"|"hi")`` and decisions ``{(formula node, step): choice}``),
  the result's ``warm_start``;
* :func:`hint_node` maps such a warm start back onto a new search (e.g. the
  next receding-horizon step), dropping what does not fit, as the start of a
  heuristic dive.  The search itself stays exact.
"""

from __future__ import annotations

import math

import numpy as np

from ...problem import Problem
from ...result import Commitment, WarmStart, dynamics_residual, problem_cost
from .search import Node, Search

__all__ = ["describe_state", "external_incumbent", "hint_node"]


def external_incumbent(search: Search, problem: Problem, incumbent):
    """``(x, u)`` of ``incumbent`` if it satisfies the formula and the dynamics, else ``None`` (then ignored).

    When it fits, its cost becomes the search's first upper bound.
    """
    xi, ui = (np.asarray(a, float) for a in incumbent)
    try:
        rob = search.monitor.evaluate(problem.outputs(xi), witness=False).value
    except Exception:  # noqa: BLE001 - a malformed warm start is only ignored
        rob = -math.inf
    if rob >= problem.rho_d:
        if dynamics_residual(problem, xi, ui) <= 1e-7 * (1 + np.abs(xi).max()):
            search.set_external_incumbent(problem_cost(problem, xi, ui, rob))
            return xi, ui
    return None


def describe_state(search: Search, state) -> WarmStart:
    """The commitments and decisions of the node ``state = (rows, D)`` in problem-independent terms."""
    if state is None:
        return WarmStart()
    rows, D = state
    where = {}
    for atom, idx in search.bank.rows.items():
        for k, i in zip(*np.nonzero(idx >= 0)):
            where[int(idx[k, i])] = (atom, int(k), int(i))
    commitments = []
    for s in sorted(rows):
        atom, k, i = where[s >> 1]
        commitments.append(Commitment(atom, k, i, "hi" if s & 1 else "lo"))
    walk = search.walk
    return WarmStart(commitments=tuple(commitments), decisions={walk.instance(key): c for key, c in D.items()})


def hint_node(search: Search, warm_start: WarmStart) -> Node | None:
    """The node of an earlier solve's commitments and decisions in this search (``None`` if none fits).

    A commitment whose atom, step or face this problem does not have, and a decision for a
    (node, step) this formula does not have or with a choice that is not one of its
    alternatives (:meth:`Walk.fits`), is dropped: the dive only starts from what fits.
    """
    rows = set()
    bank, walk, N = search.bank, search.walk, search.N
    for c in warm_start.commitments:
        idx = bank.rows.get(c.atom)
        if idx is None or not (0 <= c.step <= N) or not (0 <= c.face < idx.shape[1]) or idx[c.step, c.face] < 0:
            continue
        rows.add(2 * int(idx[c.step, c.face]) + (1 if c.side == "hi" else 0))
    D = {}
    for (node, k), choice in warm_start.decisions.items():
        g = walk.index.get(node)
        if g is not None and 0 <= k <= N and walk.fits(g, k, choice):
            D[walk.key_of(node, k)] = choice
    if not rows and not D:
        return None
    return Node((-math.inf, 0, -1), frozenset(rows), D, -math.inf, 0)
