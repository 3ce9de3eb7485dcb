"""Primal heuristics of ``bnb``: a first verified plan early, before the exact search proves anything.

**Why a heuristic is needed.**  The exact search (:mod:`.search`) branches on the least robust
undecided disjunctive instance and orders the children by the robustness of each alternative at
the node's LP point.  At the root that point is the cheapest trajectory that ignores the formula
(for an L1 cost from rest: standing still), where every step of a window ``F[a,b]`` (and every
release point of an ``U``) has the *same* robustness: the order is then the window's own, earliest
step first.  The earliest step is the hardest to reach; its subtree is often infeasible, and a
depth-first search proves that by exhausting every face of every obstacle below it before it tries
a later step.  Measured on the warehouse scenario (N = 50, "pick up, then within 12 s drop off"):
no plan within 45 s depth-first; on the door puzzle none within 20 s.

**The dive.**  :func:`latest_step_dive` is a depth-first search from the root with a node budget
that reorders each node's children: the alternatives stay ordered by their robustness at the LP
point, and among *equal* values a later step of an ``F``/``U``/``R`` window comes first -- the
most time to get there, which is what a plan from rest needs, and which costs the least input
to reach.  It stops at the first incumbent, at its budget or at the deadline.  Every incumbent it
finds is a node LP whose trajectory the search's monitor found satisfying (``Search._close``), and
the final result is re-checked by the monitor as always (:func:`~mtlmilp.result.verified_result`).

**Exactness.**  The dive only offers an incumbent (an upper bound on the optimum, from a
trajectory that satisfies the formula) and, with conflict learning (:mod:`.conflict`), nogoods:
each is derived from an infeasible node LP and the decisions on its path, so it holds in any tree
(an infeasible problem's empty nogood may come from the dive itself).  The exact search then
starts from the root with both, so nothing it proves depends on the dive's order.  Its nodes are
not reused (the cost of a dive that finds nothing is its budget); ``counts.nodes`` counts the
exact search's nodes (those it meets again cost no LP: they are cached), and
``extra_stats["heuristic_nodes"]`` the dive's.

Measured (``benchmarks/bench_bnb.py --extra``, 2 cores under load; README): the warehouse's first
plan after 21 nodes instead of none in 45 s, the door puzzle's after 20 instead of none in 30 s,
stepping stones' after 120 (with the nogoods the dive learns) instead of after 19 s; on the
infeasible-root family the dive itself derives the empty nogood, in the node count the exact
search needed.
"""

from __future__ import annotations

import time

from .. import interrupt

__all__ = ["DIVE_NODES", "latest_step_dive"]

#: Node budget of the root dive (a dive that finds a plan needs tens of nodes on every benchmark case).
DIVE_NODES = 200


def _latest_first(search, kids):
    """``kids`` (best first) with ties in robustness broken towards the later step of a time window."""
    if len(kids) < 2:
        return kids
    walk = search.walk
    timed = walk.timed_kinds

    def order(node):
        key, choice, value = node.made_by
        g = key // (search.N + 1)
        later = choice if walk.kind[g] in timed and isinstance(choice, int) else 0
        return (-value, -later)

    return sorted(kids, key=order)


def latest_step_dive(search, deadline: float, budget: int = DIVE_NODES) -> bool:
    """Depth-first from the root, later window steps first among ties, until an incumbent (True) or ``budget`` nodes.

    Node limits of the exact search do not apply; prunes by the incumbent do (there is none yet,
    unless a warm start gave one).
    """
    stack = [search.root_node(learn=True)]  # its nogoods are sound for the exact search too
    start = search.nodes
    try:
        while stack and search.best_x is None and not search.nogoods.empty:
            if search.nodes - start >= budget or time.perf_counter() >= deadline or interrupt.requested():
                return False
            kids, _ = search.process(stack.pop())
            stack.extend(reversed(_latest_first(search, kids)))
        return search.best_x is not None
    finally:
        # the dive's nodes are counted apart (extra_stats), the exact search counts its own
        search.heuristic_nodes += search.nodes - start
        search.nodes = start
