"""Branching rules of ``bnb``: which undecided disjunctive instance a node branches on.

After SCIP's branching rules (``type_branch.h``: a rule is asked for a branching on the node's
candidates, and learns from what its branchings did).  The driver (:mod:`.search`) hands a rule
the violated undecided instances its walk met, each ``(value, g, k, reason)`` (robustness at the
node's LP point, formula node number, step, reason), and the walk's least robust one; the rule
returns the one to branch on (:meth:`BranchingRule.select`).  After each child is processed the
driver reports the child's LP bound (:meth:`BranchingRule.observe`).  Fail-first on ``!p``
(:mod:`.propagate`) still overrides the rule: a required instance with one live face is a forced
move, not a choice.

Rules (:data:`BRANCHINGS`):

* ``robust`` -- the least robust instance at the LP point (the critical witness of the
  constrained search; the rule since the first ``bnb``).
* ``pseudocost`` -- *pseudo-costs with reliability*: each formula node ``g`` keeps the mean bound
  gain :math:`\\psi_g = \\operatorname{mean}(\\beta_{child} - \\beta_{parent})` of the children its
  instances' branchings made (an infeasible or refuted child counts as the largest gain seen);
  the node branches on the candidate of largest :math:`\\psi_g` once every candidate is reliable
  (at least :data:`RELIABLE` observations), and on the least robust unreliable candidate before
  that (which measures it).  SCIP initialises unreliable pseudo-costs by strong branching; here
  a child's bound is only known after its walk has committed rows and re-solved (an ``F``
  alternative changes no row by itself), so strong branching would cost a whole child per
  alternative, and the rule measures on the way instead.
* ``auto`` -- ``robust`` (measured: docs/benchmarks/bnb_search.md).

Every rule branches on an instance the walk proved required and violated, over all of its
alternatives, so any rule keeps the search exact; only the tree's size changes.
"""

from __future__ import annotations

import math

__all__ = ["BRANCHINGS", "RELIABLE", "BranchingRule", "LeastRobust", "PseudoCost", "make_branching"]

#: ``branching=`` values of :func:`mtlmilp.solvers.bnb.solve_bnb`.
BRANCHINGS = ("auto", "robust", "pseudocost")

#: Observations after which a formula node's pseudo-cost is trusted.
RELIABLE = 4


class BranchingRule:
    """The interface: ``select`` a candidate, ``observe`` a child's bound.  ``wants_candidates``: the
    driver collects every candidate only for a rule that looks at them."""

    name = ""
    wants_candidates = False

    def select(self, candidates: list, least_robust: tuple) -> tuple:
        """The candidate ``(value, g, k, reason)`` to branch on."""
        raise NotImplementedError

    def observe(self, g: int, parent_bound: float, child_bound: float | None) -> None:
        """A child of a branching on an instance of formula node ``g`` has LP bound ``child_bound``
        (``None``: infeasible or refuted)."""


class LeastRobust(BranchingRule):
    """``robust``: the walk's least robust instance."""

    name = "robust"

    def select(self, candidates: list, least_robust: tuple) -> tuple:
        return least_robust


class PseudoCost(BranchingRule):
    """``pseudocost``: the largest mean bound gain per formula node, once reliable (see the module docstring)."""

    name = "pseudocost"
    wants_candidates = True

    def __init__(self, n_nodes: int, step_key: int) -> None:
        self.step_key = step_key      # instance key = g * step_key + k
        self.total = [0.0] * n_nodes  # summed gains per formula node
        self.count = [0] * n_nodes
        self.pending_infeasible = [0] * n_nodes
        self.max_gain = 0.0

    def observe(self, g: int, parent_bound: float, child_bound: float | None) -> None:
        if child_bound is None or not math.isfinite(parent_bound):
            if child_bound is None:
                self.pending_infeasible[g] += 1
            return
        gain = max(0.0, child_bound - parent_bound)
        self.max_gain = max(self.max_gain, gain)
        self.total[g] += gain
        self.count[g] += 1

    def score(self, g: int) -> float | None:
        n = self.count[g] + self.pending_infeasible[g]
        if n < RELIABLE:
            return None
        return (self.total[g] + self.pending_infeasible[g] * self.max_gain) / n

    def select(self, candidates: list, least_robust: tuple) -> tuple:
        best: tuple = least_robust
        best_score = -math.inf
        for c in candidates:
            s = self.score(c[1])
            if s is None:  # an unreliable candidate: branch on the least robust of those (and measure it)
                if best_score == math.inf and c[0] >= best[0]:
                    continue
                best, best_score = c, math.inf
            elif best_score != math.inf and (s > best_score or (s == best_score and c[0] < best[0])):
                best, best_score = c, s
        return best


def make_branching(name: str, n_nodes: int, step_key: int) -> BranchingRule:
    """The rule ``name`` of :data:`BRANCHINGS` (``auto`` is ``robust``)."""
    if name == "pseudocost":
        return PseudoCost(n_nodes, step_key)
    return LeastRobust()
