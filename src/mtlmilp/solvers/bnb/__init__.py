"""``method="bnb"``: exact critical-point branch-and-bound over linear programs.

The problem (the paper's Problem 1, section 3) is

.. math::

    \\min_u J(u) \\quad \\text{s.t.} \\quad \\text{dynamics, bounds}, \\quad
    \\rho_\\varphi(y(u)) \\ge \\rho_d .

With the margin semantics, :math:`\\rho_\\varphi \\ge \\rho_d` is the Boolean
formula :math:`\\varphi` over *tightened* atoms: a safe region ``p`` holds at
step ``k`` iff :math:`a_i^\\top y_k \\le b_i - \\rho_d` for all faces ``i``
(a conjunction of linear rows), an unsafe region ``!p`` iff *some* face
separates, :math:`\\exists i: a_i^\\top y_k \\ge b_i + \\rho_d` (a
disjunction), a linear atom ``a.y <= c`` iff :math:`a^\\top y_k \\le c - \\rho_d`.

**The live LP.**  One HiGHS LP holds ``base_model(problem)`` (dynamics,
bounds, L1 cost) plus a bank of atom rows :math:`a_i^\\top y_k` for every
(atom, face ``i``, step ``k``) the formula can reach, all with bounds
:math:`(-\\infty, \\infty)` (off).  A *commitment* switches one side of a row
on: ``hi = b_i - rho_d`` (a safe atom's face) or ``lo = b_i + rho_d`` (the
chosen separating face of an unsafe region).  No big-M and no binaries: a
search node differs from another only in row bounds, and HiGHS re-solves
with warm dual simplex from the last basis (presolve off).

**A node** is a pair ``(C, D)``: ``C`` a set of committed row sides, ``D`` a
map from disjunctive *instances* ``(psi, k)`` (``psi`` an NNF node of kind
``!p``, ``|``, ``F``, ``U``, ``R``) to the chosen alternative.  Its LP is

.. math::

    \\beta(C) = \\min_u J(u) \\ \\text{s.t. dynamics, bounds, and the rows of } C,

a lower bound on every solution in the node's subtree.  Processing a node:

1. Solve the LP (results cached by ``C``).  Infeasible, or
   :math:`\\beta(C) \\ge J^* - \\tau`, prunes the node (:math:`J^*` the
   incumbent, :math:`\\tau` a tolerance of ``0.1 * mip_gap`` relative).
2. Evaluate the robustness signals :math:`\\rho_\\psi(k)` of the LP
   trajectory for every NNF node.  If :math:`\\rho_\\varphi(0) \\ge \\rho_d`
   the trajectory is a new incumbent (it is the LP optimum of the node, so
   the node is closed).
3. Otherwise walk the formula from :math:`(\\varphi, 0)` through the
   *required* instances only: below ``&`` and ``G`` into every violated
   operand instance (:math:`\\rho < \\rho_d`), below a disjunction decided in
   ``D`` into the obligations of the chosen alternative.  Every violated
   safe atom met this way is required in the whole subtree: its rows are
   committed at this node and the LP re-solved (step 1, no branching).
   Only when none is left does the node branch, on the undecided violated
   disjunctive instance of least robustness (the critical witness of the
   constrained search), one child per alternative:

   * ``!p`` at ``k``: face ``i`` (faces that cannot separate inside the
     output bounds are dropped), committing ``lo = b_i + rho_d`` on row ``(p, i, k)``;
   * ``l | r``: the arm;  ``F[a,b] f`` at ``k``: ``j`` in ``[k+a, k+b]`` (cut at ``N``);
   * ``l U[a,b] r`` at ``k``: the release point ``j`` (``r`` at ``j``, ``l`` on ``[k, j)``);
   * ``l R[a,b] r`` at ``k``: "``l`` first holds at ``i``" for ``i`` in
     ``[k, k+b)`` (``l`` at ``i``, ``r`` at the window's steps ``<= i``), or
     "never" (``r`` on the whole window),

   exactly the alternatives of :mod:`mtlmilp.encoding.boolean`.  Children
   are ordered by the robustness of each alternative at the current LP
   point, best first.

Every row a node adds is implied by the formula together with the
decisions on its path, and the alternatives of a disjunction cover it, so
the search is exact for the whole language; a search that ends without an
incumbent is a proof of infeasibility.

**Objectives** (:mod:`mtlmilp.objective`).  ``quadratic``: the node
problems are convex QPs (the base model's diagonal Hessian; HiGHS's QP
solver), everything else as above -- exact quadratic-cost synthesis with no
mixed-integer QP solver.  ``max_robustness``: the margin becomes an LP column
:math:`r \\in [\\rho_d, \\bar\\rho]` with cost :math:`-1` (plus the penalty), every
committed side carries it (:math:`a_i^\\top y_k + r \\le b_i`, resp.
:math:`a_i^\\top y_k - r \\ge b_i`), and a node's *target* is its own LP value
:math:`r^*`: instances with robustness below :math:`r^*` count as violated.
A solution in the subtree with robustness :math:`\\rho \\ge \\rho_d` whose
choices agree with the node's satisfies every committed row with
:math:`r = \\min(\\rho, \\bar\\rho)`, so :math:`-r^* + P` still bounds the subtree;
a node whose LP trajectory reaches its target is closed, and any LP
trajectory with robustness :math:`\\ge \\rho_d` is offered as an incumbent at its
true objective :math:`-\\min(\\rho(y), \\bar\\rho) + P`.

**Node selection.** ``"hybrid"`` (default): depth-first dives until the
first incumbent, then best-bound (a heap keyed by the parent's LP bound; on
ties the child of the parent whose LP trajectory was most robust, then the
deeper, then the newer: :mod:`.nodequeue`) with *plunging*: after a node branches its best child
is processed next and the siblings go to the heap.  ``"best"``: best-bound
from the start (with plunging); ``"depth"``: depth-first throughout.  The
search stops with ``OPTIMAL`` when no open node has a bound below
:math:`J^* - \\tau`, ``INFEASIBLE`` when it ends without incumbent, and at
``time_limit`` with ``FEASIBLE`` (incumbent) or ``TIME_LIMIT``.  The final
``bound`` is the least open bound (the incumbent's cost at optimality).

**Implementation choices** (measured on the scaling family of
:mod:`mtlmilp.bench.scaling`, 2 cores):

* presolve off and one live HiGHS object: a re-solve without changes costs
  0.8 ms at N = 80; a node LP ~3-6 ms there (30-40 dual simplex iterations);
* the row bank is virtual: a bank row enters the live LP (free) the first
  time some node commits it.  Against all 2600 bank rows pre-loaded, LP time
  fell from 3.58 s to 2.19 s (eventually-stay, N = 80, 4 obstacles) and from
  0.99 s to 0.58 s (reach-and-stay, N = 80, 8 obstacles);
* all violated required safe atoms are committed in one re-solve, not one
  per LP;
* LP results are cached (the last 16, an LRU) by the committed row set: choosing an arm, a step of
  ``F`` or a release point changes no row, so such a child costs no LP;
* the faces an unsafe region could use are filtered once, vectorised, by the
  interval-reachable output box from ``x0`` (``reachability=True``); on the
  scaling family it changed no node count (obstacles lie away from the start);
* implied output boxes (``implied_bounds=True``): the box each step's outputs
  must lie in for the formula to hold (``&``/``G`` intersect, ``|``/``F`` take
  the bounding box of the alternatives the reachable box allows) bounds the
  output columns of every node's LP, tightens that face filter, and drops the
  alternatives of ``|``, ``F`` and ``U`` that cannot hold in it.  Stepping
  stones (N = 15): 33307 nodes / 17133 LPs -> 17265 / 7684, 14.2 s -> 6.4 s;
  door puzzle 28424 -> 27623 LPs; the quick obstacle family unchanged or
  fewer LPs.

**A relaxation of the undecided disjunctions** (``relaxation=``, :mod:`.relax`).  An
instance the formula requires whatever is decided (reached through ``&`` and ``G`` only)
gets, the first time a node's LP point violates it, the convex hull of its alternatives
within the static output box (Balas; with the robustness column disaggregated for
``max_robustness``) as rows and columns of the live LP, kept for every node (it is implied
by the formula alone, so bounds, nogoods and infeasibility proofs stay sound).  Measured
(docs/benchmarks/bnb_search.md): for ``max_robustness`` on stepping stones the single-step
hulls of ``G (stone1 | ... | goal)`` cut the nodes 71,161 -> ~4,700 and the CPU about 4x;
the hulls of ``F``/``U`` windows and of ``!p`` changed few node counts and made each LP
several times dearer, so ``auto`` (the default) is ``step`` for ``max_robustness`` and
``off`` for the other objectives.

**Conflict learning** (``learning=True``, :mod:`.conflict`, :mod:`.propagate`).
Each decision is a literal "alternative ``a`` of instance ``(psi, k)`` holds";
each committed row side keeps its *reason*, the literals on the walk's path to
it (:math:`\\varphi \\wedge R \\Rightarrow` the side).  An infeasible node LP gives
a *nogood* (a literal set no solution satisfies): the reasons of the sides in
HiGHS's dual ray, kept only once that subset is re-solved and found infeasible.
When every alternative of a branching is refuted, the branching instance's
reason plus the children's nogoods minus their own literals is a nogood of
the parent (resolution), so refutations climb the tree; a node containing a
nogood is closed without an LP, and the empty nogood ends the search with
``INFEASIBLE``.  Per node, the axis-aligned committed sides give a box per
step; a face of ``!p`` that cannot separate inside it is *dead* (a nogood with
the reasons of the bounds used), and the walk branches *fail first*: a required
``!p`` with no live face refutes the node, one with a single live face is
branched on before the least robust instance.  On the infeasible-root family
(:mod:`mtlmilp.bench.infeasible`) this took bnb from up to 47k nodes (60 s
limit) to 9-32 nodes; nogoods only remove sets with no solution, so optima
are unchanged.

**Teams** (:mod:`mtlmilp.team`).  The separation of two agents is the unsafe
region ``sep.i.j = {|y^i - y^j|_inf <= d}`` of the stacked outputs, read as
``G[0,T] !sep.i.j``: a lazy family like every unsafe region -- the walk
descends only into its violated instances, the candidate is (fail first aside) the violated
``!sep`` instance of least robustness over all pairs and steps, and each
child commits one separating face ``+-(y^i_l - y^j_l) >= d + sqrt(2) rho_d`` (one
bank row); a pair that is never the worst violation adds no row.  On top of
that, a team whose cost is a sum is first split into groups of agents solved
separately, merged only where their plans violate a separation between them
(independence detection, :mod:`.teams`): one search over independent agents
would multiply their trees.

**Where the parts live.**  :mod:`.bounds` (the reachable and implied output
boxes), :mod:`.bank` (the virtual row bank and the live LP with its cache),
:mod:`.search` (the integer formula tables, the walk and the driver that calls the plugins below),
:mod:`.nodequeue` (the open nodes and their order), :mod:`.branching` (which instance a node
branches on: ``branching=``), :mod:`.conflict` (literals, nogoods, the conflict handler:
LP conflicts and resolution), :mod:`.propagate` (per-node
boxes, dead faces), :mod:`.relax` (the disjunctive hull of undecided disjunctions), :mod:`.heuristic`
(primal dives, through the search's API only),
:mod:`.kinds` (the node kinds of the formula tables), :mod:`.warmstart` (incumbents and earlier commitments as
warm starts), :mod:`.teams` (independence detection for teams); this module
validates the call and builds the result.
"""

from __future__ import annotations

import math
import time
from typing import cast
from dataclasses import replace

from ...errors import SolverError, SolverOptionsError
from ...problem import Problem
from ...status import Status
from ..backends import SolverOptions
from ...result import Counts, SynthesisResult, Timings, WarmStart, verified_result
from .branching import BRANCHINGS
from .heuristic import latest_step_dive
from .relax import RELAXATIONS
from .search import NODE_SELECTIONS, Search
from .cbs import cbs_applies, solve_cbs
from .teams import decomposes, solve_team
from .warmstart import describe_state, external_incumbent, hint_node

__all__ = ["solve_bnb", "BRANCHINGS", "NODE_SELECTIONS", "RELAXATIONS", "TEAM_SEARCHES"]

#: How a team is searched: ``cbs`` (:mod:`.cbs`, where it applies), ``detection`` (:mod:`.teams`), ``auto``.
TEAM_SEARCHES = ("auto", "cbs", "detection")

#: With a time limit, the share of it a team's independence detection gets before one search over the stack.
TEAM_SHARE = 0.5
#: A team with more regions than this gets the whole time limit for its groups: one search over the stack
#: would spend it building the row bank of every pair (300 robots: 45,000 pairs, a minute and 1.6 GB).
STACK_FALLBACK_REGIONS = 2000


def solve_bnb(
    problem: Problem,
    *,
    encoding: str | None = None,
    solver: str = "highs",
    options: SolverOptions | None = None,
    node_selection: str = "hybrid",
    plunge: bool = True,
    reachability: bool = True,
    implied_bounds: bool = True,
    learning: bool = True,
    heuristics: bool = True,
    warm_start: WarmStart | None = None,
    decompose: bool = True,
    relaxation: str = "auto",
    team_search: str = "auto",
    branching: str = "auto",
) -> SynthesisResult:
    """Critical-point branch-and-bound over LPs (see the module docstring for the search).

    Parameters
    ----------
    problem : Problem
        A linear system (MLD systems need integer auxiliaries: use ``full``).
    encoding : {"boolean"}, optional
        The search branches on the formula's Boolean structure with its own
        big-M-free rows, so there is no MILP encoding to choose: ``"boolean"``
        (or the default) is accepted, any other is a
        :class:`~mtlmilp.errors.SpecError`; results carry ``encoding=None``.
    solver : {"highs"}
        The node LPs run on HiGHS (warm dual simplex).
    options : SolverOptions
        ``time_limit`` (seconds, whole search), ``threads``, ``seed``, and
        ``mip_gap``: nodes whose bound is within ``0.1 * mip_gap`` (relative)
        of the incumbent are pruned.
    node_selection : {"hybrid", "best", "depth"}
        ``hybrid``: depth-first until the first incumbent, then best-bound;
        ``best``: best-bound throughout; ``depth``: depth-first throughout.
    plunge : bool
        In best-bound mode, process the best child of a node next.
    reachability : bool
        Drop the faces of an unsafe region that cannot separate inside the
        interval-reachable output box at that step (from ``x0``).
    implied_bounds : bool
        Bound the output columns at every node by the box the formula implies
        at each step (bounding boxes of the alternatives of ``|`` and ``F``
        that the reachable box allows; see :func:`.bounds.implied_output_box`).
    learning : bool
        Conflict learning (:mod:`.conflict`): nogoods from infeasible node LPs, resolved up the
        tree; a node containing one is closed without an LP, the empty one proves infeasibility.
    heuristics : bool
        Before the exact search, a depth-first dive with a node budget that tries later steps of
        time windows first among equally robust alternatives, for a first plan early
        (:mod:`.heuristic`; the search stays exact).
    warm_start : WarmStart, optional
        ``incumbent``: a known trajectory; when it satisfies the formula and
        the dynamics its cost is the first upper bound (and it is returned if
        nothing better is found).  ``commitments`` and ``decisions`` (an
        earlier result's ``warm_start``, e.g. the previous receding-horizon
        step): a dive through those that fit this problem is tried first, as
        a heuristic (the search stays exact).  ``active`` and ``iterate`` are
        not used.
    relaxation : {"auto", "off", "step", "hull", "hull-all"}
        A convex relaxation of the undecided disjunctions (:mod:`.relax`): the convex hull of the
        alternatives of an instance the formula requires whatever is decided, within the static
        output box, enters the node LP the first time a node's LP point violates it (valid at
        every node, so the search stays exact).  ``step``: the instances whose alternatives all
        constrain their own step (``G (p1 | ... | pm)``); ``hull``: also ``F``, ``U`` and ``|``
        across steps; ``hull-all``: also ``!p``; ``off``: none.  ``auto`` (default): ``step`` for
        ``max_robustness`` (there it bounds the robustness column), ``off`` otherwise.
    team_search : {"auto", "detection", "cbs"}
        How a team (``decompose``) is searched: ``detection`` (:mod:`.teams`: groups merged where their
        plans violate a separation between them, then one search over the stack), ``cbs`` (:mod:`.cbs`:
        conflict-based search over keep-outs, bnb per group; sample mode); ``auto`` (default):
        ``detection``, measured ahead of ``cbs`` on the multi-agent families (docs/benchmarks).
    branching : {"auto", "robust", "pseudocost"}
        Which violated undecided instance a node branches on (:mod:`.branching`): ``robust`` the
        least robust at the LP point; ``pseudocost`` the one whose formula node's branchings raised
        the bound most on average, once measured (the least robust unmeasured one before);
        ``auto`` (default) is ``robust``.  Any rule is exact.
    decompose : bool
        A team (:attr:`Problem.team`, cost a sum over the agents): solve groups of agents
        separately and merge two groups only when the plans of both violate a separation
        conjunct between them (independence detection, :mod:`.teams`; exact).  With a
        ``time_limit`` it gets :data:`TEAM_SHARE` of it; unproven by then, one search over the
        stack, warm-started from it, takes the rest (so a verified plan is still returned when
        one is found); a team of more than :data:`STACK_FALLBACK_REGIONS` regions (its pairs) keeps
        the whole limit for its groups.  ``False``: one search over the whole stack, separation lazy
        as every unsafe region.

    Returns
    -------
    SynthesisResult
        ``method="bnb"``; ``counts.nodes`` (nodes processed), ``counts.lps``
        (LPs solved), ``counts.iterations`` (simplex), ``bound``, ``gap``;
        ``warm_start``: the commitments and decisions of the incumbent's node.
    """
    options = options or SolverOptions()
    if not isinstance(relaxation, str) or relaxation not in RELAXATIONS:
        raise SolverOptionsError(f"`relaxation` must be one of {', '.join(RELAXATIONS)}, got {relaxation!r}")
    if not isinstance(branching, str) or branching not in BRANCHINGS:
        raise SolverOptionsError(f"`branching` must be one of {', '.join(BRANCHINGS)}, got {branching!r}")
    if node_selection not in NODE_SELECTIONS:
        raise SolverOptionsError(f"`node_selection` must be one of {', '.join(NODE_SELECTIONS)}, got {node_selection!r}")
    if team_search not in TEAM_SEARCHES:
        raise SolverOptionsError(f"`team_search` must be one of {', '.join(TEAM_SEARCHES)}, got {team_search!r}")
    if decompose and decomposes(problem):
        def group(sub, opts, hint):
            return solve_bnb(sub, solver=solver, options=opts, node_selection=node_selection, plunge=plunge,
                             reachability=reachability, implied_bounds=implied_bounds, learning=learning,
                             warm_start=hint, decompose=False, relaxation=relaxation, branching=branching)

        if team_search == "cbs":  # auto is independence detection: measured ahead on every family (cbs.py)
            why = cbs_applies(problem)
            if why is not None:
                raise SolverOptionsError(f"team_search='cbs' does not apply to this team: {why}")
            return solve_cbs(problem, options, group, warm_start)

        if options.time_limit is None or len(problem.regions) > STACK_FALLBACK_REGIONS:
            return solve_team(problem, options, group, warm_start)
        # with a time limit: independence detection gets half of it; unproven by then, one search over the
        # stack (anytime: it returns the best verified plan it has) takes the rest, warm-started from it
        t0 = time.perf_counter()
        first = solve_team(problem, replace(options, time_limit=TEAM_SHARE * options.time_limit), group, warm_start)
        if first.status.proven:
            return first
        hint = first.warm_start or WarmStart()
        if first.ok:
            hint = replace(hint, incumbent=(first.x, first.u))
        elif warm_start is not None and warm_start.incumbent is not None:
            hint = replace(hint, incumbent=warm_start.incumbent)
        rest = max(options.time_limit - (time.perf_counter() - t0), 1e-3)
        out = solve_bnb(problem, solver=solver, options=replace(options, time_limit=rest),
                        node_selection=node_selection, plunge=plunge, reachability=reachability,
                        implied_bounds=implied_bounds, learning=learning, warm_start=hint, decompose=False,
                        relaxation=relaxation, branching=branching)
        return _after_detection(first, out, t0, TEAM_SHARE * options.time_limit)
    t_start = time.perf_counter()
    deadline = math.inf if options.time_limit is None else t_start + options.time_limit
    search = Search(problem, options, node_selection, plunge, reachability, implied_bounds, learning, relaxation,
                    branching)
    search.lp.deadline = deadline  # every node QP gets the time that is left (bank.LiveLP)
    warm_start = warm_start or WarmStart()
    ext_incumbent = None
    if warm_start.incumbent is not None:
        ext_incumbent = external_incumbent(search, problem, warm_start.incumbent)

    # 1. warm-start dive through the previous commitments (heuristic only)
    hint = hint_node(search, warm_start)
    if hint is not None:
        try:
            search.dive(hint, deadline)
        except SolverError:
            pass  # a node LP HiGHS could not finish (or stopped at the deadline): the exact search decides
    # 2. a first plan early: the root dive, later window steps first among ties (heuristic.py)
    if heuristics and search.best_x is None:
        try:
            found = latest_step_dive(search, deadline)
        except SolverError:
            found = False  # a node LP HiGHS could not finish: the exact search meets it again and reports it
        if not found and node_selection == "hybrid":
            # the budgeted dive was hybrid's depth-first part: a longer one risks the trap it avoids
            search.node_selection = "best"
    # 3. the exact search from the root
    search.run(deadline)

    best_cost, best_x, failure = search.best_cost, search.best_x, search.failure
    open_bounds = search.open_bounds()
    have = best_x is not None or ext_incumbent is not None
    if failure:
        status = Status.FEASIBLE if have else (Status.TIME_LIMIT if time.perf_counter() >= deadline
                                               else Status.ERROR)
        # the failed node's bound is still counted (Search._active_bound): the open nodes bound the rest
        bound = search.lower_bound()
    elif search.timed_out and open_bounds:
        status = Status.FEASIBLE if have else Status.TIME_LIMIT
        bound = min(min(open_bounds), best_cost)
    else:
        status = Status.OPTIMAL if have else Status.INFEASIBLE
        bound = best_cost if have else None
    if bound is not None and not math.isfinite(bound):
        root_bound = search.root_bound
        bound = root_bound if root_bound is not None and math.isfinite(root_bound) else None
    gap = None
    if have and bound is not None:
        gap = max(0.0, (best_cost - bound) / max(abs(best_cost), 1e-9))
    x = u = None
    if best_x is not None:
        x, u, _ = search.traj.extract(best_x)
    elif ext_incumbent is not None:
        x, u = ext_incumbent
    t_end = time.perf_counter()
    lp = search.lp
    counts = Counts(binaries=0, rows=lp.n_rows, columns=lp.n_cols, iterations=lp.iterations,
                    nodes=search.nodes, lps=lp.lps)
    lp.close()  # the search is over: free the HiGHS model now
    timings = Timings(encode_s=search.encode_s, solve_s=t_end - t_start - search.encode_s, total_s=t_end - t_start)
    if failure:
        message = f"the search stopped early: {failure}"
    elif status is Status.INFEASIBLE:
        message = "the search tree is exhausted: no trajectory satisfies the formula with the required robustness"
    elif status is Status.TIME_LIMIT:
        message = "the time limit was reached before any solution was found"
    else:
        message = ""
    return verified_result(
        problem, status, x, u, method="bnb", solver="highs", encoding=None, timings=timings, counts=counts,
        bound=bound, gap=gap, extra_stats={"lp_s": float(lp.lp_s), "monitor_s": float(lp.monitor_s),
                     "conflicts": search.conflicts, "resolvents": search.resolvents,
                     "nogoods": len(search.nogoods) + int(search.nogoods.empty),
                     "pruned_by_nogood": search.pruned_by_nogood, "pruned_by_box": search.pruned_by_box,
                     "heuristic_nodes": search.heuristic_nodes,
                     "hull_blocks": 0 if search.hull is None else search.hull.blocks,
                     "hull_rows": 0 if search.hull is None else search.hull.rows_added},
        message=message, warm_start=describe_state(search, search.best_state),
    )


def _after_detection(first: SynthesisResult, out: SynthesisResult, t0: float, share: float) -> SynthesisResult:
    """The search over the stack ``out`` that followed an unproven independence detection ``first``.

    Both phases count: the timings run from ``t0`` (the whole solve), the counts add up, and the
    bound is the larger of the two (each bounds the same optimum: the detection's is the sum over
    its groups, a relaxation of the team).
    """
    bounds = [r.bound for r in (first, out) if r.bound is not None and math.isfinite(r.bound)]
    bound = max(bounds) if bounds else None
    gap = None
    if out.ok and bound is not None:
        cost = cast(float, out.cost)  # an ok result carries its cost
        bound = min(bound, cost)
        gap = max(0.0, (cost - bound) / max(abs(cost), 1e-9))
    total = time.perf_counter() - t0
    encode = first.timings.encode_s + out.timings.encode_s
    timings = Timings(encode_s=encode, solve_s=total - encode, total_s=total)
    counts = replace(out.counts, nodes=first.counts.nodes + out.counts.nodes, lps=first.counts.lps + out.counts.lps,
                     iterations=first.counts.iterations + out.counts.iterations)
    note = (f"independence detection was unproven after {share:g} s "
            f"({first.extra_stats.get('merges', 0):.0f} merges); then one search over the stack")
    return replace(out, bound=bound, gap=gap, timings=timings, counts=counts,
                   message=f"{note}; {out.message}" if out.message else note)

