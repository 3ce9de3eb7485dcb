"""The open nodes of ``bnb``'s search: a depth-first stack and a best-bound heap (the node selector).

After HiGHS's ``HighsNodeQueue`` (open nodes ordered by bound, with a depth-first part while
plunging) and SCIP's node selector (``type_nodesel.h``: *select* the next node, *compare* two):
:class:`NodeQueue` holds every open node of the exact search and answers the driver's three
questions -- which node next (:meth:`NodeQueue.pop`), where do a node's children go
(:meth:`NodeQueue.push_children`), and what do the open nodes still bound
(:meth:`NodeQueue.bounds`).

**The order.**  A node's key is ``(bound, -estimate, -depth, -serial)``: least bound first; among
equal bounds the highest *estimate* (the robustness of the parent's LP trajectory, which the
child starts from: how near the parent came to satisfying the formula), then the deepest, then
the one created *last* (LIFO) -- HiGHS's best-bound pop likewise breaks ties of the lower bound
by the node's estimate.  The tie-breaks matter for ``max_robustness``: there every node's
bound is the robustness cap until the committed rows squeeze the trajectory, so the heap is one
long tie, and the old ``(bound, -depth, +serial)`` (oldest first) made best-bound search a
breadth-first sweep of equal nodes.  Measured on door puzzle, multitarget and narrow passage with
``max_robustness``, over 3 HiGHS seeds and 2 other ``rho_d`` each (15 solves,
docs/benchmarks/bnb_search.md): 80 s of CPU -> 16 s.  With the L1 and quadratic objectives
bounds rarely tie; there the search keeps the old order, ``(bound, -depth, +serial)``
(``tie_break=False``): the new one moved their node counts by a few per cent either way (stlpy
-3 % to -17 %, phi1 +6 %, phi2 +6 %), within noise, and the paper's cases must not get slower.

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

    def __init__(self, tie_break: bool = True) -> None:
        self.stack: list = []
        self.heap: list = []
        self._serial = itertools.count()
        self._sign = -1 if tie_break else 1  # without the tie-break: estimate ignored, oldest first

    def key(self, bound: float, depth: int, estimate: float = 0.0) -> tuple:
        """The heap key of a new node: least bound, then highest estimate, deepest, newest (module docstring)."""
        if self._sign > 0:
            return (bound, 0.0, -depth, next(self._serial))
        return (bound, -estimate, -depth, -next(self._serial))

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
