"""The ``bnb`` search: the formula as integer tables, the walk through required instances, node selection.

* :class:`Walk` numbers the NNF nodes as the monitor orders its signals and
  holds, per node number, its kind, operands and step windows.  Given the
  signals of an LP trajectory it finds the violated required safe rows
  (:meth:`Walk.collect`), the obligations of a chosen alternative
  (:meth:`Walk.obligations`) and the alternatives of an undecided disjunctive
  instance, best first (:meth:`Walk.alternatives`).
* :class:`Search` is the driver: it builds the base model, the bounds, the
  bank and the live LP, keeps the incumbent, processes nodes (solve, commit,
  branch) and runs the node selection (a warm-start dive, then depth-first /
  best-bound with plunging).  The mathematics is in :mod:`mtlmilp.solvers.bnb`.

An *instance* ``(g, k)`` (node number ``g`` at step ``k``) is keyed by the
integer ``g * (N + 1) + k``.
"""

from __future__ import annotations

import itertools
import math
import time
from dataclasses import dataclass, field
from typing import Any, cast

import numpy as np

from .. import interrupt
from ...logic.instances import window
from ...errors import EncodingError, SolverError
from ...logic import Always, And, Constant, Eventually, Formula, LinearPredicate, Not, Or, Region, Release, Until
from ...logic.transform import interval_steps
from ...problem import Problem
from ..backends import SolverOptions
from ..progress import Ticker
from ...encoding.base import base_model, robustness_column
from .bank import LiveLP, NodeStopped, build_bank
from .bounds import implied_output_box, output_box
from .branching import make_branching
from .conflict import Branch, ConflictHandler, NogoodStore
from .kinds import K_AND, K_ATOM, K_CONST, K_F, K_G, K_NOT, K_OR, K_R, K_U
from .nodequeue import NODE_SELECTIONS, NodeQueue
from .propagate import StepBoxes
from .relax import DisjunctiveHull, resolve_relaxation

__all__ = ["NODE_SELECTIONS", "Node", "Search", "Walk"]

# A signal value below rho_d - _VIOLATION_TOL counts as violated (the LP's own
# primal tolerance is 1e-7; the verifier accepts rho_d - 1e-6).
_VIOLATION_TOL = 5e-7

# node kinds of the integer tables
_K_ATOM, _K_NOT, _K_CONST, _K_AND, _K_OR, _K_G, _K_F, _K_U, _K_R = K_ATOM, K_NOT, K_CONST, K_AND, K_OR, K_G, K_F, K_U, K_R


class _Undecided:
    pass


_UNDECIDED = _Undecided()
_NO_REASON: frozenset = frozenset()
# what a processed node keeps of its rows and decisions (its children have their own)
_DROPPED_ROWS: frozenset = frozenset()
_DROPPED_D: dict = {}


@dataclass(order=True)
class Node:
    """A search node: committed row sides ``rows`` and decisions ``D`` (instance key -> choice).

    Ordered by ``key``: ``(parent bound, -depth, counter)`` for the best-bound heap.  For conflict
    learning (:mod:`.conflict`) a node also knows its ``parent``, the literal ``lit`` of the
    decision that made it, the reasons of the row sides it added itself (``delta``: side ->
    frozenset of literals; the others are its ancestors'), and, once it branches, its
    :class:`~.conflict.Branch`.  ``learn`` is false on a warm-start dive, whose rows have no
    reasons.  A processed node drops ``rows`` and ``D`` (its children have their own).
    ``made_by`` is ``(instance key, choice, value at the parent's LP point)`` of the decision that
    made it (``()`` at the root), for the primal heuristics of :mod:`.heuristic`.
    """

    key: tuple
    rows: frozenset = field(compare=False)
    D: dict = field(compare=False)
    bound: float = field(compare=False)
    depth: int = field(compare=False)
    parent: "Node | None" = field(default=None, compare=False)
    lit: int | None = field(default=None, compare=False)
    delta: dict = field(default_factory=dict, compare=False)
    learn: bool = field(default=False, compare=False)
    branch: Branch | None = field(default=None, compare=False)
    made_by: tuple = field(default=(), compare=False)


class Walk:
    """The NNF formula as integer-indexed tables and the walk through required instances."""

    #: node kinds whose alternatives are steps of a time window (F: the step; U, R: the release point)
    timed_kinds = frozenset((_K_F, _K_U, _K_R))

    def __init__(self, problem: Problem, f, monitor, bank, possible_fn=None):
        self.N = problem.horizon_steps
        self.thr = problem.rho_d - _VIOLATION_TOL
        self.bank = bank
        self._possible_fn = possible_fn
        self._possible: dict = {}
        self.want_candidates = False  # collect every branching candidate (for a rule that compares them)
        self.candidates: list = []
        self._compile(problem.dt, f, monitor)
        faces = max((a.shape[1] for a in bank.A.values()), default=0)
        self.lit_width = max(self.N + 2, faces + 2)  # codes of a choice: 0 (None), 1 + step / face / arm

    def _compile(self, dt: float, f, monitor):
        """Number the NNF nodes by the monitor's node ids (:attr:`Monitor.nodes`, the order of its signals).

        Formula nodes are frozen dataclasses whose hash walks the whole subtree, so
        the search keys its sets and maps by these integers (node * (N + 1) + step)
        instead: on stepping stones hashing nodes took ~13 s of a 25 s solve.
        """
        N = self.N
        T = N + 1
        keys = monitor.nodes
        index = {g: i for i, g in enumerate(keys)}
        self.formulas = keys
        self.index = index
        self.root = index[f]
        M = len(keys)
        self.kind = [0] * M
        self.left = [-1] * M
        self.right = [-1] * M
        self.win: list[Any] = [None] * M          # G/F/U/R: per step k, (start, stop) of the window's steps
        self.safe_sides: list[Any] = [None] * M   # safe atom: per step k, the "hi" row sides of its faces
        self.atom: list[Formula | None] = [None] * M  # safe atom or !p: the positive atom node
        for i, g in enumerate(keys):
            if isinstance(g, (Region, LinearPredicate)):
                self.kind[i] = _K_ATOM
                self.atom[i] = g
                rows = self.bank.rows.get(g)
                if rows is not None:
                    self.safe_sides[i] = [(2 * r + 1).tolist() for r in rows]  # hi_side of each face
            elif isinstance(g, Not):
                self.kind[i] = _K_NOT
                self.atom[i] = g.operand
            elif isinstance(g, Constant):
                self.kind[i] = _K_CONST
            elif isinstance(g, (And, Or)):
                self.kind[i] = _K_AND if isinstance(g, And) else _K_OR
                self.left[i], self.right[i] = index[g.left], index[g.right]
            elif isinstance(g, (Always, Eventually, Until, Release)):
                if isinstance(g, (Always, Eventually)):
                    self.kind[i] = _K_G if isinstance(g, Always) else _K_F
                    self.left[i] = index[g.operand]
                else:
                    self.kind[i] = _K_U if isinstance(g, Until) else _K_R
                    self.left[i], self.right[i] = index[g.left], index[g.right]
                lo, hi = interval_steps(g.interval, dt)
                self.win[i] = [(W.start, W.stop) for W in (window(k, lo, hi, N) for k in range(T))]
            else:
                raise EncodingError(f"bnb has no case for formula node {type(g).__name__}")

    def possible(self, g: int, k: int) -> bool:
        """Whether node number ``g`` can hold at step ``k`` within the implied output box (static)."""
        if self._possible_fn is None:
            return True
        key = g * (self.N + 1) + k
        ok = self._possible.get(key)
        if ok is None:
            ok = self._possible[key] = self._possible_fn(self.formulas[g], k)
        return ok

    def key_of(self, g, k: int) -> int:
        """The integer key of the instance ``(g, k)`` (``g`` a formula node)."""
        return self.index[g] * (self.N + 1) + k

    def fits(self, g: int, k: int, choice) -> bool:
        """Whether ``choice`` is an alternative of instance ``(g, k)`` of this formula (a warm start's check).

        ``|``: 0 or 1; ``F``/``U``: a step of the window; ``R``: ``None`` or a step of the window;
        ``!p``: one of ``p``'s faces.  Other nodes are never branched on.
        """
        kd = self.kind[g]
        if kd == _K_OR:
            return choice in (0, 1)
        if kd in (_K_F, _K_U, _K_R):
            if choice is None:
                return kd == _K_R
            start, stop = self.win[g][k]
            return isinstance(choice, (int, np.integer)) and start <= choice < stop
        if kd == _K_NOT:
            faces = self.bank.A.get(self.atom[g])
            return faces is not None and isinstance(choice, (int, np.integer)) and bool(0 <= choice < len(faces))
        return False

    def instance(self, key: int):
        """The ``(node, step)`` of an integer instance key."""
        g, k = divmod(key, self.N + 1)
        return self.formulas[g], k

    def collect(self, sig, rows: frozenset, D: dict):
        """Violated required safe rows to commit, and the branching candidate ``(value, node, k)``.

        ``sig[g][k]`` is the signal of node number ``g``; ``D`` maps instance keys
        ``g * (N + 1) + k`` to choices.  The walk is a preorder from ``(root, 0)``.
        Returns ``(commits, candidate, dead)``; ``dead`` when a required ``false`` is met.
        """
        thr = self.thr
        T = self.N + 1
        W = self.lit_width
        kind, left, right, win, safe_sides = self.kind, self.left, self.right, self.win, self.safe_sides
        commits: dict = {}   # side -> its reason (the literals on the walk's path, see .conflict)
        nots: list[tuple] = []  # the violated undecided !p instances met: (g, k, reason)
        self.nots = nots
        cands: list | None = [] if self.want_candidates else None  # every violated undecided instance met
        self.candidates = cands if cands is not None else []
        best_v, best_g, best_k, best_r = math.inf, None, 0, _NO_REASON
        seen: set = set()
        stack = [(self.root, 0, _NO_REASON)]
        pop, push = stack.pop, stack.append
        while stack:
            g, k, why = pop()
            key = g * T + k
            if key in seen:
                continue
            seen.add(key)
            kd = kind[g]
            if kd == _K_ATOM:
                for s in safe_sides[g][k]:
                    if s not in rows:
                        commits[s] = why
                continue
            if kd == _K_CONST:
                return commits, (math.inf, g, k, why), True
            if kd == _K_AND:
                r = right[g]
                if sig[r][k] < thr:
                    push((r, k, why))
                c = left[g]
                if sig[c][k] < thr:
                    push((c, k, why))
                continue
            if kd == _K_G:
                c = left[g]
                sc = sig[c]
                a, b = win[g][k]
                for j in range(b - 1, a - 1, -1):
                    if sc[j] < thr:
                        push((c, j, why))
                continue
            choice = D.get(key, _UNDECIDED)
            if choice is _UNDECIDED:
                v = sig[g][k]
                if v < best_v:
                    best_v, best_g, best_k, best_r = v, g, k, why
                if cands is not None:
                    cands.append((v, g, k, why))
                if kd == _K_NOT:
                    nots.append((g, k, why))
                continue
            if kd == _K_NOT:
                continue  # its face row is committed; a residual violation is LP tolerance
            why2 = why | {key * W + (0 if choice is None else choice + 1)}
            for c, j in reversed(self.obligations(g, k, choice, sig)):
                push((c, j, why2))
        return commits, ((best_v, best_g, best_k, best_r) if best_g is not None else None), False

    def literal(self, key: int, choice) -> int:
        """The packed literal "alternative ``choice`` of instance ``key``" (see :mod:`.conflict`)."""
        return key * self.lit_width + (0 if choice is None else int(choice) + 1)

    def literals(self, D: dict) -> frozenset:
        W = self.lit_width
        return frozenset(key * W + (0 if c is None else c + 1) for key, c in D.items())

    def obligations(self, g, k, choice, sig):
        """Violated operand instances that the alternative ``choice`` of ``(g, k)`` requires."""
        thr = self.thr
        kd = self.kind[g]
        if kd == _K_OR:
            c = self.left[g] if choice == 0 else self.right[g]
            return [(c, k)] if sig[c][k] < thr else []
        if kd == _K_F:
            c = self.left[g]
            return [(c, choice)] if sig[c][choice] < thr else []
        if kd == _K_U:
            j = choice
            lft, rgt = self.left[g], self.right[g]
            out = [(rgt, j)] if sig[rgt][j] < thr else []
            sl = sig[lft]
            return out + [(lft, i) for i in range(k, j) if sl[i] < thr]
        if kd == _K_R:
            start, stop = self.win[g][k]
            lft, rgt = self.left[g], self.right[g]
            last = stop - 1 if choice is None else min(choice, stop - 1)
            out = []
            if choice is not None and sig[lft][choice] < thr:
                out.append((lft, choice))
            sr = sig[rgt]
            out += [(rgt, j) for j in range(start, last + 1) if sr[j] < thr]
            return out
        raise TypeError(type(self.formulas[g]).__name__)  # pragma: no cover

    def alternatives(self, g, k, sig, x, y_cols):
        """``[(value, choice, extra_row_side | None)]`` of an undecided instance, best first."""
        kd = self.kind[g]
        alts = []
        if kd == _K_NOT:
            atom = self.atom[g]
            A, b = self.bank.A[atom][k], self.bank.b[atom][k]
            y = x[y_cols[k]]
            slack = A @ y - b  # > rho: face i separates
            rows = self.bank.rows[atom][k]
            for i in np.flatnonzero(self.bank.can_separate[atom][k]).tolist():
                alts.append((float(slack[i]), i, 2 * int(rows[i])))  # lo_side of the face's row
        elif kd == _K_OR:
            # an arm that cannot hold inside the implied output box is dropped (no solution takes it)
            possible = self.possible
            alts = [(sig[c][k], i, None) for i, c in enumerate((self.left[g], self.right[g])) if possible(c, k)]
        elif kd == _K_F:
            start, stop = self.win[g][k]
            c = self.left[g]
            s = sig[c]
            possible = self.possible
            alts = [(s[j], j, None) for j in range(start, stop) if possible(c, j)]
        elif kd == _K_U:
            start, stop = self.win[g][k]
            if stop > start:
                left, right = sig[self.left[g]], sig[self.right[g]]
                pre = math.inf  # min of left over [k, j)
                for i in range(k, start):
                    pre = min(pre, left[i])
                r, possible = self.right[g], self.possible
                for j in range(start, stop):
                    if possible(r, j):
                        alts.append((min(right[j], pre), j, None))
                    pre = min(pre, left[j])
        elif kd == _K_R:
            start, stop = self.win[g][k]
            left, right = sig[self.left[g]], sig[self.right[g]]
            rpre = math.inf  # min of r over window steps <= i
            for i in range(k, stop - 1):
                if i >= start:
                    rpre = min(rpre, right[i])
                alts.append((min(left[i], rpre), i, None))
            for j in range(max(start, stop - 1), stop):
                rpre = min(rpre, right[j])
            alts.append((rpre, None, None))
        else:
            raise TypeError(type(self.formulas[g]).__name__)  # pragma: no cover
        alts.sort(key=lambda a: -a[0])
        return alts


class Search:
    """The branch-and-bound driver: the model, the incumbent, node processing and node selection.

    After :meth:`run`, ``best_cost``/``best_x``/``best_state`` describe the best
    trajectory the search found (``best_state`` its node's ``(rows, D)``),
    ``timed_out``, ``failure`` (the message of a node LP the solver could not
    finish), ``root_bound`` and :meth:`open_bounds` the proof state.
    """

    def __init__(self, problem: Problem, options: SolverOptions, node_selection: str, plunge: bool,
                 reachability: bool, implied_bounds: bool = True, learning: bool = True,
                 relaxation: str = "auto", branching: str = "auto"):
        self.problem = problem
        self.node_selection = node_selection
        self.plunge = plunge
        self.N = problem.horizon_steps
        self.thr = problem.rho_d - _VIOLATION_TOL
        f = problem.normal_form
        t0 = time.perf_counter()
        goal = problem.objective
        lazy = goal.maximises_robustness and goal.penalty is None
        # pure max_robustness: L1 input slacks at zero cost, priced only by LiveLP's least-effort re-solve
        builder, traj = base_model(problem, cost="l1" if lazy else "objective")
        if lazy:
            builder.set_cost(traj.input_slack.reshape(-1), 0.0)
            builder.set_cost(traj.state_slack.reshape(-1), 0.0)
        self.traj = traj
        y_lo, y_hi = output_box(problem, reachability)
        implied_steps, possible_fn = [], None
        if implied_bounds:
            y_lo, y_hi, implied_steps, possible_fn = implied_output_box(f, problem, self.N, y_lo, y_hi)
        # max_robustness: the margin is the LP column r (cost -1), see the package docstring; its cap
        # comes from the per-step boxes (y_0 is a point: atoms read at step 0 count exactly)
        self.rho_col = self.rho_cap = None
        if problem.objective.maximises_robustness:
            self.rho_col, self.rho_cap = robustness_column(builder, problem, traj, y_lo, y_hi)
        self.bank = build_bank(problem, f, traj.y, builder.n_rows, y_lo, y_hi, margin_column=self.rho_col is not None)
        model = builder.build()
        self.monitor = problem.monitor()
        self.lp = LiveLP(model, self.bank, traj.y, self.monitor, options, implied_steps, y_lo, y_hi, self.rho_col,
                         lazy_cols=traj.input_slack.reshape(-1) if lazy else None)
        self.walk = Walk(problem, f, self.monitor, self.bank, possible_fn)
        # the plugins: the branching rule (.branching) and the open nodes (.nodequeue)
        self.branching = make_branching(branching, len(self.walk.formulas), self.N + 1)
        self.walk.want_candidates = self.branching.wants_candidates
        self.queue = NodeQueue(tie_break=goal.maximises_robustness)  # see .nodequeue: where bounds tie
        # the disjunctive hull of the globally required disjunctions (.relax), added lazily
        self.hull = None
        relaxation = resolve_relaxation(relaxation, goal.maximises_robustness)
        if relaxation != "off":
            self.hull = DisjunctiveHull(self.walk, self.bank, self.lp, y_lo, y_hi, problem.rho_d, self.rho_col,
                                        self.rho_cap, with_not=relaxation == "hull-all",
                                        same_step=relaxation == "step")
        self.encode_s = time.perf_counter() - t0
        self.tol_rel = 0.1 * options.mip_gap
        self.nodes = 0
        self.heuristic_nodes = 0       # nodes processed by the primal heuristics (heuristic.py)
        self.ticker = Ticker(options.progress, "bnb")
        self._active_bound: float | None = None  # bound of the node being processed (for progress reports)
        self._exact = False            # the exact search (run) has started: its open nodes bound the rest
        # the incumbent
        self.best_cost = math.inf
        self.best_x = None
        self.best_state = None
        self.have_external = False     # an incumbent given by the caller set best_cost
        # the proof state (the open nodes are self.queue)
        self.root_bound = None
        self.timed_out = False
        self.failure = ""
        # conflict learning (see .conflict)
        self.learning = learning
        self.conflict = ConflictHandler(self.lp)  # nogoods, LP conflicts, resolution up the tree
        self.pruned_by_nogood = 0      # nodes closed by a stored nogood, without an LP
        self.pruned_by_box = 0         # faces (or nodes) ruled out by the node's own boxes (.propagate)
        self.boxes = StepBoxes(self.bank, y_lo, y_hi, problem.rho_d, self.rho_col is not None) if learning else None

    def set_external_incumbent(self, cost: float) -> None:
        """A verified trajectory of cost ``cost`` known before the search: the first upper bound."""
        self.best_cost = cost
        self.have_external = True

    def prune_level(self) -> float:
        best = self.best_cost
        return best - max(1e-9, self.tol_rel * abs(best)) if math.isfinite(best) else math.inf

    def depth_mode(self) -> bool:
        if self.node_selection == "depth":
            return True
        if self.node_selection == "best":
            return False
        return self.best_x is None and not self.have_external

    def process(self, node: Node):
        """Solve, tighten and branch one node; returns its children (best first) and its LP bound."""
        is_root = node.parent is None and not node.rows and not node.D
        kids, obj = self._process(node)
        if is_root and obj is not None:  # whoever processes the root (a dive too): a bound on everything
            self.root_bound = obj if self.root_bound is None else max(self.root_bound, obj)
        if node.made_by:  # what the branching that made this node did to the bound
            self.branching.observe(node.made_by[0] // (self.N + 1), node.bound, obj)
        if node.learn:
            node.rows, node.D = _DROPPED_ROWS, _DROPPED_D  # kept only as a link of the tree (parent, lit, delta, branch)
        return kids, obj

    def _process(self, node: Node):
        walk, lp = self.walk, self.lp
        rows, D = node.rows, node.D
        learn = node.learn and self.learning
        if learn and len(self.nogoods):
            ng = self.nogoods.find(walk.literals(D))
            if ng is not None:  # not counted as a node: no LP, no walk
                self.pruned_by_nogood += 1
                self.refute(node, ng)
                return [], None
        self.nodes += 1
        while True:
            obj, x, sig = lp.solve(rows)
            if obj is None:
                if learn:
                    self.refute(node, self._lp_conflict(node, rows))
                return [], obj
            if obj >= self.prune_level():
                return [], obj
            hull = self.hull
            if hull is not None and hull.pending:
                thr = self.thr if self.rho_col is None else self._target(float(x[self.rho_col])) - _VIOLATION_TOL
                if hull.add_violated(sig, thr):
                    continue  # the same rows, a tighter LP (the cache was cleared)
            root = sig[walk.root][0]
            if self.rho_col is not None:
                r_lp = float(x[self.rho_col])
                if root >= r_lp - _VIOLATION_TOL:  # the LP's own best: the node is solved
                    self._close(obj, x, (rows, D), root)
                    return [], obj
                if root >= self.problem.rho_d - _VIOLATION_TOL:  # feasible, below the node's bound
                    self._offer(obj + r_lp - min(root, cast(float, self.rho_cap)), x, (rows, D))  # set with rho_col
                # below the node's target an instance counts as violated (see the package docstring)
                walk.thr = self.thr = self._target(r_lp) - _VIOLATION_TOL
                if root >= self.thr:
                    continue  # a new incumbent raised the target: walk the same LP again (cached)
            if root >= self.thr:
                self._close(obj, x, (rows, D), root)
                return [], obj
            commits, cand, dead = walk.collect(sig, rows, D)
            if dead:
                if learn:  # a required `false`: its reason is a nogood
                    self.refute(node, cand[3])
                return [], obj
            if commits:
                rows = rows.union(commits)
                node.delta.update(commits)
                continue
            if cand is None:
                # violated only within LP tolerance on committed rows
                target = self.problem.rho_d if self.rho_col is None else float(x[self.rho_col])
                if root >= target - 1e-6:
                    self._close(obj, x, (rows, D), root)
                return [], obj
            if self.walk.want_candidates:
                cand = self.branching.select(walk.candidates, cand)
            _, g, k, why = cand
            dead_faces = {}
            if learn and self.boxes is not None and walk.nots:
                pick = self._fail_first(node, rows, cand)
                if pick is None:
                    return [], obj  # refuted: a required !p with every face dead
                g, k, why, dead_faces = pick
            kids = []
            key = g * (self.N + 1) + k
            queue = self.queue
            alts = walk.alternatives(g, k, sig, x, self.traj.y)
            if not learn:
                for val, choice, extra in alts:
                    D2 = dict(D)
                    D2[key] = choice
                    r2 = rows | {extra} if extra is not None else rows
                    kids.append(Node(queue.key(obj, node.depth + 1, root), r2, D2, obj, node.depth + 1,
                                     made_by=(key, choice, val)))
                return kids, obj
            node.branch = branch = Branch(why, len(alts))
            lits = walk.literals(D) if len(self.nogoods) else None
            for val, choice, extra in alts:
                lit = walk.literal(key, choice)
                dead = dead_faces.get(choice)
                if dead is not None:  # the node's boxes rule this face out: refuted without an LP
                    ng = dead | {lit}
                    self.nogoods.add(ng)
                    self.pruned_by_box += 1
                    if self._refute_child(node, lit, ng):
                        self.refute(node, frozenset(branch.acc))
                        return [], obj
                    continue
                if lits is not None:
                    ng = self.nogoods.find(lits | {lit})
                    if ng is not None:  # refuted before it exists
                        self.pruned_by_nogood += 1
                        if self._refute_child(node, lit, ng):  # ... and with it this node
                            self.refute(node, ng if lit not in ng else frozenset(branch.acc))
                            return [], obj
                        continue
                D2 = dict(D)
                D2[key] = choice
                delta = {}
                r2 = rows
                if extra is not None:
                    r2 = rows | {extra}
                    delta[extra] = frozenset((lit,))
                kids.append(Node(queue.key(obj, node.depth + 1, root), r2, D2, obj, node.depth + 1,
                                 parent=node, lit=lit, delta=delta, learn=True,
                                 made_by=(key, choice, val)))
            if not alts:  # no alternative can hold: the instance's reason is a nogood
                self.refute(node, why)
            return kids, obj

    # -- conflict learning (see .conflict) ---------------------------------------------------------
    def _fail_first(self, node: Node, rows: frozenset, cand):
        """The instance to branch on, fail first (see .propagate), with its dead faces and their reasons.

        Returns ``(g, k, reason, {face: reason of its death})``, or ``None`` after refuting the node
        (a required ``!p`` whose faces are all dead).  Without a ``!p`` of fewer than two live faces
        the walk's least robust instance ``cand`` is kept.
        """
        boxes, walk = self.boxes, self.walk
        assert boxes is not None  # called only when learning, which builds them
        lo, hi, sides = boxes.boxes(rows)
        if sides is None:
            return cand[1], cand[2], cand[3], {}
        by_atom: dict = {}
        for item in walk.nots:
            by_atom.setdefault(walk.atom[item[0]], []).append(item)
        best = None  # (live faces, item, dead row)
        for atom, items in by_atom.items():
            ks = np.fromiter((it[1] for it in items), dtype=np.int64, count=len(items))
            dead = boxes.dead_faces(atom, ks, lo, hi)
            if not dead.any():
                continue
            live = (self.bank.can_separate[atom][ks] & ~dead).sum(axis=1)
            m = int(np.argmin(live))
            if best is None or live[m] < best[0]:
                best = (int(live[m]), items[m], dead[m], atom)
                if best[0] == 0:
                    break
        if best is None or best[0] >= 2:
            g, k, why = cand[1], cand[2], cand[3]
            if walk.kind[g] != _K_NOT:
                return g, k, why, {}
            atom = walk.atom[g]
            dead_row = boxes.dead_faces(atom, np.array([k]), lo, hi)[0]
        else:
            _, (g, k, why), dead_row, atom = best
        reasons = {}
        for i in np.flatnonzero(dead_row).tolist():
            r: set = set()
            for s in boxes.binding_sides(atom, k, i, lo, hi, sides):
                r |= self._reason(node, s)
            reasons[i] = frozenset(r)
        if best is not None and best[0] == 0 and best[1] == (g, k, why):
            ng = set(why)
            for reason in reasons.values():
                ng |= reason
            self.pruned_by_box += 1
            self.refute(node, frozenset(ng))
            return None
        return g, k, why, reasons

    # -- the conflict handler's entry points (.conflict.ConflictHandler) -------------------------------
    def refute(self, node: Node, nogood: frozenset) -> None:
        """``nogood`` (a subset of ``node``'s literals) refutes ``node``: store it and resolve upwards."""
        self.conflict.refute(node, nogood)

    def _refute_child(self, parent: Node, lit: int, nogood: frozenset) -> bool:
        return self.conflict.refute_child(parent, lit, nogood)

    def _reason(self, node: Node, side: int) -> frozenset:
        return self.conflict.reason(node, side)

    def _lp_conflict(self, node: Node, rows: frozenset) -> frozenset:
        return self.conflict.lp_conflict(node, rows)

    @property
    def nogoods(self) -> NogoodStore:
        return self.conflict.nogoods

    @property
    def conflicts(self) -> int:
        return self.conflict.conflicts

    @property
    def resolvents(self) -> int:
        return self.conflict.resolvents

    @property
    def conflict_log(self) -> list | None:
        return self.conflict.log

    @conflict_log.setter
    def conflict_log(self, log: list | None) -> None:
        self.conflict.log = log

    def _target(self, r_lp: float) -> float:
        """``max_robustness``: the robustness a trajectory of this node must reach to matter.

        Without a penalty, anything not above the incumbent's robustness is pruned anyway, so the
        target is just above it (at least ``rho_d``, at most the node's bound ``r_lp``): far fewer
        instances count as violated than against ``r_lp``.  With a penalty a less robust
        trajectory can still be cheaper, so the target is ``r_lp`` itself.
        """
        if self.problem.objective.penalty is not None or not math.isfinite(self.best_cost):
            return r_lp if self.problem.objective.penalty is not None else min(r_lp, self.problem.rho_d)
        return min(r_lp, max(self.problem.rho_d, -self.best_cost + 2 * _VIOLATION_TOL))

    def _close(self, obj: float, x, state, root: float) -> None:
        """The node's LP point satisfies its target: it is the node's optimum, a new incumbent."""
        if self.rho_col is None:
            self._incumbent(obj, x, state)
            return
        # the LP's cost counts r; the trajectory's own robustness (capped) may be higher
        self._offer(obj + float(x[self.rho_col]) - min(root, cast(float, self.rho_cap)), x, state)  # set with rho_col

    def _offer(self, cost: float, x, state) -> None:
        """A feasible trajectory of objective ``cost``: the incumbent if it is the best so far."""
        if cost < self.best_cost:
            self._incumbent(cost, x, state)

    def _incumbent(self, cost: float, x, state) -> None:
        self.best_cost, self.best_x, self.best_state = cost, x, state
        self.ticker.emit("incumbent", self.nodes, cost, self.lower_bound())

    def lower_bound(self) -> float | None:
        """The least bound of the open nodes (capped by the incumbent), or None before the root is solved."""
        if self.root_bound is None:
            return None
        if not self._exact:  # a dive before the exact search: its open nodes are not tracked, the root bounds all
            return min(self.root_bound, self.best_cost)
        bounds = list(self.queue.bounds())
        if self._active_bound is not None:  # the node being processed is in neither list
            bounds.append(self._active_bound)
        low = min(bounds, default=self.best_cost)
        return min(low, self.best_cost) if math.isfinite(self.best_cost) else low

    def dive(self, hint: Node, deadline: float) -> None:
        """Follow the best child from ``hint`` until an incumbent, a dead end or the deadline (a heuristic)."""
        stack = [hint]  # built by warmstart.hint_node from decisions this formula has (Walk.fits)
        while stack and time.perf_counter() < deadline and self.best_x is None and not interrupt.requested():
            kids, _ = self.process(stack.pop())
            stack.extend(reversed(kids[:1]))

    def root_node(self, learn: bool = False) -> Node:
        """The root: nothing committed, nothing decided (``learn``: with conflict learning, see :class:`Node`)."""
        return Node(self.queue.key(-math.inf, 0), frozenset(), {}, -math.inf, 0, learn=learn)

    def run(self, deadline: float) -> None:
        """The exact search from the root until it is exhausted, proven optimal or the deadline."""
        self.queue.start(self.root_node(learn=True))
        self._exact = True
        try:
            self._select(deadline)
        except SolverError as exc:
            self.failure = str(exc)

    def _select(self, deadline: float) -> None:
        queue = self.queue
        while len(queue):
            if self.nogoods.empty:  # the empty nogood: no trajectory satisfies the formula
                queue.clear()
                break
            if time.perf_counter() >= deadline or interrupt.requested():
                self.timed_out = True  # Ctrl-C stops the search like the time limit (solve() says which)
                break
            if self.ticker.due():
                self.ticker.emit("tick", self.nodes, self.best_cost, self.lower_bound())
            from_heap = not queue.stack or not self.depth_mode()
            node: Node | None = queue.pop(self.depth_mode())
            assert node is not None
            if from_heap and node.bound >= self.prune_level():
                queue.clear()  # the least open bound cannot beat the incumbent: neither can the rest
                break
            # plunge: follow the best child while in best-bound mode
            while node is not None:
                if node.bound >= self.prune_level():
                    break
                self._active_bound = node.bound
                try:
                    kids, obj = self.process(node)
                except NodeStopped:  # the deadline or Ctrl-C inside its QP: the node stays open
                    self._active_bound = None
                    queue.push(node)
                    self.timed_out = True
                    return
                self._active_bound = None
                if not kids:
                    break
                if self.depth_mode():
                    queue.push_children(kids)
                    break
                for n in kids[1:]:
                    queue.push(n)
                if self.plunge:
                    node = kids[0]
                    if time.perf_counter() >= deadline or interrupt.requested():
                        queue.push(node)
                        break
                else:
                    queue.push(kids[0])
                    break

    def open_bounds(self) -> list:
        """The bounds of the open nodes that could still beat the incumbent."""
        level = self.prune_level()
        return [b for b in self.queue.bounds() if b < level]
