"""The open nodes of ``bnb``'s search: a depth-first stack and a best-bound heap (the node selector).

After HiGHS's ``HighsNodeQueue`` (open nodes ordered by bound, with a depth-first part while
plunging) and SCIP's node selector (``type_nodesel.h``: *select* the next node, *compare* two):
:class:`NodeQueue` holds every open node of the exact search and answers the driver's three
questions -- which node next (:meth:`NodeQueue.pop`), where do a node's children go
(:meth:`NodeQueue.push_children`), and what do the open nodes still bound
(:meth:`NodeQueue.bounds`).

**The order.**  A node's key is ``(bound, -depth, -serial)``: least bound first, deeper first on
ties, and among nodes of equal bound and depth the one created *last* (LIFO).  The last tie-break
matters for ``max_robustness``: there every node's bound is the robustness cap until the
committed rows squeeze the trajectory, so the heap is one long tie, and first-in-first-out made
best-bound search a breadth-first sweep of equal nodes.  Last-in-first-out resumes where the last
plunge ended, at its last sibling: for the alternatives of a time window (ordered by robustness
at the LP point, where many tie) that is the window's latest step, the one a plan from rest reaches
most easily (the observation of :mod:`.heuristic`).  Measured (docs/benchmarks/bnb_search.md):
door puzzle 3,162 -> 13 nodes, multitarget 4,397 -> ~320, narrow passage 624 -> 96; L1 node
counts within 1 %.

The node selection rules are :data:`NODE_SELECTIONS`: ``hybrid`` (depth-first until the first
incumbent, then best-bound with plunging), ``best`` and ``depth``.
"""

from __future__ import annotations

import heapq
import itertools
from typing import Iterator

__all__ = ["NODE_SELECTIONS", "NodeQueue"]

NODE_SELECTIONS = ("hybrid", "best", "depth")


class NodeQueue:
    """The open nodes: ``stack`` (depth-first part, last = next) and ``heap`` (best-bound part, by key)."""

    def __init__(self) -> None:
        self.stack: list = []
        self.heap: list = []
        self._serial = itertools.count()

    def key(self, bound: float, depth: int) -> tuple:
        """The heap key of a new node: least bound, then deepest, then newest (see the module docstring)."""
        return (bound, -depth, -next(self._serial))

    def __len__(self) -> int:
        return len(self.stack) + len(self.heap)

    def bounds(self) -> Iterator[float]:
        """The bounds of every open node."""
        return (n.bound for n in itertools.chain(self.stack, self.heap))

    def clear(self) -> None:
        self.stack = []
        self.heap = []

    def start(self, root) -> None:
        self.stack = [root]
        self.heap = []

    def pop(self, depth_mode: bool):
        """The next node: the stack's top while depth-first, else the heap's least key (the stack joins the heap)."""
        if not depth_mode and self.stack:
            for n in self.stack:
                heapq.heappush(self.heap, n)
            self.stack = []
        if self.stack:
            return self.stack.pop()
        return heapq.heappop(self.heap)

    def push(self, node) -> None:
        """An open node for best-bound order (a plunge's siblings, or a node stopped mid-solve)."""
        heapq.heappush(self.heap, node)

    def push_children(self, kids: list) -> None:
        """Children (best first) for depth-first order: the best is popped next."""
        self.stack.extend(reversed(kids))
