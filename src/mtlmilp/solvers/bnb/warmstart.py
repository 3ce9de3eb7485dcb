"""Warm starts of ``bnb``: a known incumbent, and the commitments/decisions of an earlier solve.

* :func:`external_incumbent` checks a caller's ``(x, u)`` with the search's own
  monitor and the dynamics; a satisfying one gives the first upper bound.
* :func:`describe_state` turns the incumbent's node ``(rows, D)`` into the
  problem-independent form ``{"commitments": [(atom, step, face, "lo"|"hi")],
  "decisions": {(formula node, step): choice}}`` (``state_out``);
* :func:`hint_node` maps such a description back onto a new search (e.g. the
  next receding-horizon step), dropping what does not fit, as the start of a
  heuristic dive.  The search itself stays exact.
"""

from __future__ import annotations

import math

import numpy as np

from ...problem import Problem
from ..result import dynamics_residual, problem_cost
from .search import Node, Search

__all__ = ["describe_state", "external_incumbent", "hint_node"]


def external_incumbent(search: Search, problem: Problem, incumbent):
    """``(x, u)`` of ``incumbent`` if it satisfies the formula and the dynamics, else ``None`` (then ignored).

    When it fits, its cost becomes the search's first upper bound.
    """
    xi, ui = (np.asarray(a, float) for a in incumbent)
    try:
        rob = search.monitor.evaluate(problem.outputs(xi, ui), witness=False).value
    except Exception:  # noqa: BLE001 - a malformed warm start is only ignored
        rob = -math.inf
    if rob >= problem.rho_d:
        if dynamics_residual(problem, xi, ui) <= 1e-7 * (1 + np.abs(xi).max()):
            search.set_external_incumbent(problem_cost(problem, xi, ui))
            return xi, ui
    return None


def describe_state(search: Search, state) -> dict:
    """The commitments and decisions of the node ``state = (rows, D)`` in problem-independent terms."""
    if state is None:
        return {"commitments": [], "decisions": {}}
    rows, D = state
    where = {}
    for atom, idx in search.bank.rows.items():
        for k, i in zip(*np.nonzero(idx >= 0)):
            where[int(idx[k, i])] = (atom, int(k), int(i))
    commitments = []
    for s in sorted(rows):
        atom, k, i = where[s >> 1]
        commitments.append((atom, k, i, "hi" if s & 1 else "lo"))
    walk = search.walk
    return {"commitments": commitments, "decisions": {walk.instance(key): c for key, c in D.items()}}


def hint_node(search: Search, state: dict) -> Node | None:
    """The node of an earlier solve's ``state`` in this search (``None`` if nothing of it fits)."""
    rows = set()
    bank, walk, N = search.bank, search.walk, search.N
    for atom, k, i, side in state.get("commitments", ()):
        idx = bank.rows.get(atom)
        if idx is None or not (0 <= k <= N) or i >= idx.shape[1] or idx[k, i] < 0:
            continue
        rows.add(2 * int(idx[k, i]) + (1 if side == "hi" else 0))
    D = {walk.key_of(*key): c for key, c in dict(state.get("decisions", {})).items()
         if isinstance(key, tuple) and len(key) == 2 and key[0] in walk.index and 0 <= key[1] <= N}
    if not rows and not D:
        return None
    return Node((-math.inf, 0, -1), frozenset(rows), D, -math.inf, 0)
