"""Conflict learning for ``bnb``: nogoods over decisions, learned from infeasible node LPs and resolved upwards.

**Literals.**  A decision of the search, "alternative ``a`` of the disjunctive
instance ``(psi, k)``", is read as the *literal* :math:`\\ell = (\\psi, k, a)`:
"the trajectory satisfies alternative ``a`` of ``psi`` at ``k``" (face ``i`` of
``!p`` separates, :math:`a_i^\\top y_k \\ge b_i + \\rho_d`; arm ``i`` of ``|``
holds; the operand of ``F`` holds at ``j``; the release point of ``U`` is
``j``; ...), always with margin :math:`\\rho_d`.  Literals are not exclusive:
a trajectory may satisfy several alternatives of one instance.  They are
packed as integers ``key * W + code(a)`` (``key`` the instance key of
:mod:`.search`, ``code(None) = 0``, ``code(a) = a + 1``).

**Reasons.**  The walk reaches an instance from :math:`(\\varphi, 0)` through
``&``, ``G`` and decided disjunctions only; the set :math:`R` of the literals
of the decided disjunctions on that path is its *reason*:
:math:`\\varphi \\wedge R \\Rightarrow` the instance holds (by induction along
the path: ``&``/``G`` pass truth to their operands, a literal to the
obligations of its alternative).  A row side committed for a safe atom reached
with reason :math:`R` has reason :math:`R`; the separating face of ``!p`` chosen by
literal :math:`\\ell` has reason :math:`\\{\\ell\\}`.

**Nogoods.**  A set :math:`L` of literals is a *nogood* when no trajectory
satisfying the dynamics, the bounds and :math:`\\varphi` (robustness
:math:`\\ge \\rho_d`) satisfies every literal of :math:`L`.  Two rules make them:

1. *LP conflict.*  A node LP with row sides :math:`C` is infeasible.  HiGHS's
   dual (Farkas) ray names a subset :math:`S \\subseteq C` that is infeasible
   on its own with the base model; :math:`S` is kept only once proven infeasible,
   by the ray's Farkas certificate checked in our own arithmetic
   (:meth:`.bank.LiveLP.farkas_certifies`: the multipliers :math:`w` give
   :math:`\\min_{r \\in [L, U]} w^\\top r > \\max_{x \\in [l, u]} (A^\\top w)^\\top x`
   over the base rows and :math:`S` alone), or else by **re-solving** :math:`S` as
   an LP (if that LP is feasible, :math:`S = C`).  Then
   :math:`L = \\bigcup_{s \\in S} R(s)` is a nogood: every trajectory that
   satisfies :math:`\\varphi \\wedge L` satisfies every side of :math:`S`.  The
   implied output box bounding the LP's columns holds for every solution, so it
   may stay.  (With ``max_robustness`` the sides carry the margin column
   :math:`r \\ge \\rho_d`; infeasible for every such ``r`` means infeasible at
   :math:`r = \\rho_d`.)
2. *Resolution.*  A node branches on an instance required with reason
   :math:`R` into alternatives :math:`a_1 .. a_m`, the complete list (the
   filtered-out alternatives cannot hold anywhere in the implied output box).
   When the child of every :math:`a_j` is refuted by a nogood :math:`L_j`, then

   .. math::

       R \\cup \\bigcup_j (L_j \\setminus \\{\\ell_j\\})

   is a nogood: a trajectory satisfying it satisfies the instance, hence
   some :math:`a_j`, hence all of :math:`L_j`.  A child refuted by an
   :math:`L_j` without :math:`\\ell_j` refutes its parent by :math:`L_j` itself.
   Refutations thus climb the tree; the **empty nogood** proves
   :math:`\\varphi` infeasible and ends the search at once.

A node whose decisions contain a nogood is closed without an LP (its subtree
holds no solution).  Every nogood is a consequence of LPs proven infeasible
and of the formula's own semantics, so the search stays exact.
"""

from __future__ import annotations

from typing import cast

import numpy as np

__all__ = ["Branch", "ConflictHandler", "NogoodStore"]


class Branch:
    """The branching of one node: its instance's reason and the refutations of its children so far."""

    __slots__ = ("acc", "open", "done")

    def __init__(self, reason: frozenset, n_children: int):
        self.acc = set(reason)   # R and the L_j minus l_j of the refuted children
        self.open = n_children   # children not refuted yet
        self.done = False        # resolved, or the node itself refuted


class NogoodStore:
    """The learned nogoods, each watched by one of its literals (a node must contain that one to contain it)."""

    def __init__(self):
        self.watch: dict[int, list] = {}
        self._known: set = set()
        self.empty = False       # the empty nogood: the formula is infeasible
        self.count = 0

    def __len__(self) -> int:
        return self.count

    def add(self, nogood: frozenset) -> None:
        if not nogood:
            self.empty = True
            return
        if nogood in self._known:
            return
        self._known.add(nogood)
        self.watch.setdefault(min(nogood), []).append(nogood)
        self.count += 1

    def find(self, lits) -> frozenset | None:
        """A stored nogood contained in the literal set ``lits``, or ``None``."""
        if self.empty:
            return frozenset()
        watch = self.watch
        for lit in lits:
            for ng in watch.get(lit, ()):
                if ng <= lits:
                    return ng
        return None


class ConflictHandler:
    """The search's conflict analysis (SCIP's ``type_conflict.h``): LP conflicts into nogoods, and resolution.

    The driver calls :meth:`lp_conflict` on an infeasible node LP, :meth:`refute` when a nogood
    refutes a node, and :meth:`refute_child` when a child is refuted before it exists.  A search
    node is anything with ``parent``, ``lit`` (the literal of the decision that made it),
    ``delta`` (its own sides' reasons) and ``branch`` (its :class:`Branch`, once it branched).
    """

    def __init__(self, lp) -> None:
        self.lp = lp                       # the live LP (.bank.LiveLP): rays, Farkas checks, re-solves
        self.nogoods = NogoodStore()
        self.conflicts = 0                 # infeasible node LPs analysed
        self.resolvents = 0                # nogoods learned by resolution
        self.ray_rejected = 0              # dual-ray subsets whose LP was feasible after all (the node's rows kept)
        self.ray_resolved = 0              # dual-ray subsets proven by their LP (no Farkas certificate checked here)
        self.log: list | None = None       # a list to record (infeasible sides, nogood, ray) in (tests)

    def reason(self, node, side: int) -> frozenset:
        """The reason of row side ``side`` at ``node``: kept by the node that committed it."""
        n = node
        while n is not None:
            r = n.delta.get(side)
            if r is not None:
                return r
            n = n.parent
        raise AssertionError(f"row side {side} has no reason")  # pragma: no cover - every side is committed with one

    def lp_conflict(self, node, rows: frozenset) -> frozenset:
        """The nogood of an infeasible node LP: the reasons of a verified infeasible subset of its sides."""
        lp = self.lp
        sides = lp.conflict_sides(rows)
        # the ray is a hint: its rows are kept once their infeasibility is proven, by the ray's own Farkas
        # certificate checked here or else by their LP
        # conflict_sides keeps the ray it read whenever it returns sides
        if sides is not None and sides != rows and not lp.farkas_certifies(cast(np.ndarray, lp.last_ray), sides):
            obj, _, _ = lp.solve(sides)
            if obj is not None:
                self.ray_rejected += 1
                sides = None
            else:
                self.ray_resolved += 1
        if sides is None:
            sides = rows
        out: set = set()
        for s in sides:
            out |= self.reason(node, s)
        self.conflicts += 1
        if self.log is not None:
            self.log.append((sides, frozenset(out), lp.last_ray))
        return frozenset(out)

    def refute(self, node, nogood: frozenset) -> None:
        """``nogood`` (a subset of ``node``'s literals) refutes ``node``: store it and resolve upwards."""
        self.nogoods.add(nogood)
        while not self.nogoods.empty and node.parent is not None:
            parent, lit = node.parent, node.lit
            assert lit is not None  # a node with a parent was made by a decision
            node = parent
            if not self.refute_child(parent, lit, nogood):
                return
            if lit in nogood:  # the branching is resolved: its resolvent refutes the parent
                assert parent.branch is not None  # refute_child is true only for a branched parent
                nogood = frozenset(parent.branch.acc)
                self.nogoods.add(nogood)
                self.resolvents += 1

    def refute_child(self, parent, lit: int, nogood: frozenset) -> bool:
        """Count the child ``lit`` of ``parent`` as refuted; true when that refutes ``parent`` too."""
        branch = parent.branch
        if branch is None or branch.done:
            return False
        if lit not in nogood:  # the nogood holds in the parent already
            branch.done = True
            return True
        branch.acc.update(nogood)
        branch.acc.discard(lit)
        branch.open -= 1
        if branch.open:
            return False
        branch.done = True
        return True
