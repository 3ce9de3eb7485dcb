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

__all__ = ["Branch", "NogoodStore"]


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
