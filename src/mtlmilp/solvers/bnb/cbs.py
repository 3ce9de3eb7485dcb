"""``bnb`` on a team by conflict-based search over separations (Sharon et al., AIJ 2015), bnb as the low level.

The groups :math:`G_1, \\dots, G_m` of :mod:`.teams` (agents tied by a conjunct other than a separation)
share nothing but the separation conjuncts between them.  A *high-level node* is a set of *keep-outs*
per group; a keep-out :math:`(i, k, c, h)` asks agent :math:`i`'s outputs at step :math:`k` to leave the
open box of half-width :math:`h` around :math:`c`,

.. math::

    \\| y^i_k - c \\|_\\infty \\ \\ge\\ h ,

which the group's bnb reads as one more unsafe region at one step (``G[k dt, k dt] !box``, its
margin ``rho_d`` folded into the box).  Its *cost* is :math:`\\sum_g \\min P_g(K_g)`, each group
solved exactly under its own keep-outs: a lower bound of every team solution that meets them,
because the separations between groups are dropped and nothing else couples the groups.

**Branching** (the conflict of CBS).  Let :math:`D = d + \\sqrt 2 \\rho_d` be the distance a pair needs
(:func:`mtlmilp.team.required_distance`).  A node whose plans put agents :math:`i` and :math:`j` of
different groups closer than :math:`D` at step :math:`k` branches on the midpoint
:math:`c = (y^i_k + y^j_k)/2` into "agent :math:`i` out of :math:`B(c, D/2)`" and "agent :math:`j` out of
:math:`B(c, D/2)`".  The children cover every solution: two points both inside the open box are closer
than :math:`D`.  Both children exclude the node's plans (each agent is inside, at distance :math:`< D/2`).
So the search is exact: best-first on the cost, the first node whose plans keep every pair apart is
optimal, and at any time the least open cost bounds the optimum.

* **Which conflict**: the first few, deepest first, are *probed* (both children solved, and cached);
  a *cardinal* one, both children dearer than the node, is taken first, then a semi-cardinal one, then
  the deepest.  A child of the node's cost whose plans have fewer conflicts is a *bypass*: the node takes
  its plan (it meets the node's keep-outs too) and is searched again, without branching.
* **Low level**: bnb per group, warm-started with the parent's commitments and decisions; results are
  cached by (group, keep-outs), and a keep-out set that contains an infeasible one is infeasible
  without a solve (a *nogood*).
* **Merging** (Sharon et al.'s meta-agents): when two groups have conflicted more than
  :data:`MERGE_AFTER` times, the node that meets them again merges them into one group (their
  separations become its own conjuncts, both keep-out sets carry over), which independence detection
  would have done on the first conflict.
* **Anytime**: before the search, *priority planning* (each group in turn, kept :math:`D` away from the
  plans of the groups before it by keep-outs around their points, added where its plan comes too close)
  gives a verified first plan, an upper bound that prunes the search; at a time limit the answer is the
  best plan with the least open cost as its bound and the gap.

Every answer is re-checked by the monitor on the whole stacked problem (:func:`verified_result`).
Sample mode only: between samples the separation of two moving agents is not a box around one of them.
"""

from __future__ import annotations

import heapq
import itertools
import math
import time
from dataclasses import dataclass, field, replace
from typing import Callable, NamedTuple

import numpy as np

from ...geometry import Polytope
from ...logic.ast import Always, And, Interval, Not, Region
from ...problem import Problem
from ...result import Counts, SynthesisResult, Timings, WarmStart, verified_result
from ...status import Status
from ...team import conjunction, required_distance
from ..backends import SolverOptions
from .teams import (
    _conjuncts, _index, _is_separation, _Owners, _pair_faces, _value, coupled_groups, group_problem,
    too_close_at_start,
)

__all__ = ["cbs_applies", "solve_cbs"]

#: Conflicts probed per node (both children solved) to find a cardinal one.
PROBED_CONFLICTS = 3
#: Two groups that conflicted more often than this in the search are merged where they meet again.
MERGE_AFTER = 8
#: A pair closer than the distance it needs by more than this is a conflict (the monitor's tolerance is 1e-6).
CONFLICT_TOLERANCE = 1e-7


class KeepOut(NamedTuple):
    """Agent ``agent`` (an index into the team) outside the open box ``|y_k - centre|_inf < half`` at ``step``."""

    agent: int
    step: int
    centre: tuple[float, ...]
    half: float


Group = tuple[int, ...]


@dataclass
class _Node:
    cost: float
    keepouts: dict[Group, frozenset[KeepOut]]
    results: dict[Group, SynthesisResult]
    conflicts: int = 0
    depth: int = 0
    order: int = field(default=0)

    def key(self):
        return (self.cost, self.conflicts, -self.depth, self.order)


def cbs_applies(problem: Problem) -> str | None:
    """Why the conflict-based search does not apply to a decomposable team problem, or ``None``."""
    team = problem.team
    if team is None or team.separation is None or len(team.agents) < 2:
        return "no separation"
    if problem.continuous_time:
        return "continuous time (a pair's separation between samples is no box around one agent)"
    if required_distance(team.separation, problem.rho_d) / 2 - problem.rho_d <= 0:
        return "rho_d too large for the keep-out boxes"
    return None


class _LowLevel:
    """The groups' problems under keep-outs, solved by bnb, cached; infeasible keep-out sets as nogoods."""

    def __init__(self, problem: Problem, conjuncts, owners: _Owners, solve_group, options: SolverOptions,
                 deadline: float):
        self.problem, self.conjuncts, self.owners = problem, conjuncts, owners
        self.solve_group, self.options, self.deadline = solve_group, options, deadline
        self.base: dict[Group, Problem] = {}
        self.cache: dict[tuple[Group, frozenset], SynthesisResult] = {}
        self.nogoods: dict[Group, list[frozenset]] = {}
        self.solves = self.nodes = self.lps = self.iterations = 0
        self.encode_s = self.lp_s = self.monitor_s = 0.0
        self.timed_out = False

    def group_base(self, g: Group) -> Problem:
        if g not in self.base:
            self.base[g] = group_problem(self.problem, g, self.conjuncts, self.owners)
        return self.base[g]

    def constrained(self, g: Group, keep: frozenset[KeepOut]) -> Problem:
        sub = self.group_base(g)
        if not keep:
            return sub
        team = self.problem.team
        assert team is not None  # a team problem
        dt, p = self.problem.dt, sub.system.n_outputs
        offsets, at = {}, 0
        for i in g:
            offsets[i] = at
            at += team.agents[i].outputs[1] - team.agents[i].outputs[0]
        regions = dict(sub.regions)
        parts = []
        for m, ko in enumerate(sorted(keep)):
            c, h = np.asarray(ko.centre), ko.half - self.problem.rho_d  # the bnb margin rho_d widens the box back
            box = Polytope.box(c - h, c + h)
            A = np.zeros((box.n_faces, p))
            A[:, offsets[ko.agent]: offsets[ko.agent] + len(c)] = box.A
            name = f"keepout.{team.agents[ko.agent].name}.{m}"
            regions[name] = Polytope(A, box.b, name)
            parts.append(Always(Not(Region(name)), Interval(ko.step * dt, ko.step * dt)))
        return replace(sub, formula=And(sub.formula, conjunction(parts)), regions=regions)

    def solve(self, g: Group, keep: frozenset[KeepOut], hint: WarmStart | None = None) -> SynthesisResult | None:
        """The group's optimum under ``keep`` (cached); ``None`` when it is infeasible or the time is up."""
        key = (g, keep)
        if key in self.cache:
            res = self.cache[key]
            return res if res.status is Status.OPTIMAL else None
        if any(bad <= keep for bad in self.nogoods.get(g, ())):
            return None
        left = self.deadline - time.perf_counter()
        if left <= 0:
            self.timed_out = True
            return None
        opts = replace(self.options, time_limit=None if math.isinf(self.deadline) else left)
        res = self.solve_group(self.constrained(g, keep), opts, hint)
        self.solves += 1
        self.nodes, self.lps = self.nodes + res.counts.nodes, self.lps + res.counts.lps
        self.iterations += res.counts.iterations
        self.encode_s += res.timings.encode_s
        self.lp_s += res.extra_stats.get("lp_s", 0.0)
        self.monitor_s += res.extra_stats.get("monitor_s", 0.0)
        if res.status is Status.OPTIMAL:
            self.cache[key] = res
            return res
        if res.status is Status.INFEASIBLE:
            self.cache[key] = res
            self.nogoods.setdefault(g, []).append(keep)
            return None
        self.timed_out = True  # a low-level solve stopped by the time limit (or a solver error): no claim
        return None


class _Conflicts:
    """The separations between agents of different groups, read on the combined plan, vectorised over pairs."""

    def __init__(self, problem: Problem, lazy, owners: _Owners):
        self.problem = problem
        self.pairs = [tuple(sorted(owners.of(c))) for c in lazy]
        polys = [problem.regions[c.operand.operand.name] for c in lazy]
        empty = (np.zeros((0, 1, 1)), np.zeros((0, 1)), np.zeros((0, 1), dtype=np.int64))
        faces: tuple[np.ndarray, np.ndarray, np.ndarray] = _pair_faces(polys) if polys else empty
        self.A, self.b, self.cols = faces
        team = problem.team
        assert team is not None  # a team problem
        self.need = required_distance(team.separation or 0.0, problem.rho_d)
        self.slices = [a.output_slice for a in team.agents]

    def of(self, Y: np.ndarray, group_of: dict[int, Group]) -> list[tuple[float, int, int, int]]:
        """``(distance, i, j, k)`` for every pair of agents of different groups closer than they need at step
        ``k``, closest first (then earliest); agents missing from ``group_of`` are not planned yet."""
        which = [m for m, (i, j) in enumerate(self.pairs)
                 if i in group_of and j in group_of and group_of[i] != group_of[j]]  # planned agents only
        if not which:
            return []
        A, b, cols = self.A[which], self.b[which], self.cols[which]
        # sampled robustness (a.y - b over the faces, max) in margin units; separation held iff >= rho_d
        value = (np.einsum("lfq,klq->klf", A, Y[:, cols]) - b[None]).max(axis=2)  # (N+1, L)
        bad = np.argwhere(value < self.problem.rho_d - CONFLICT_TOLERANCE)
        out = []
        for k, m in bad.tolist():
            i, j = self.pairs[which[m]]
            dist = float(np.abs(Y[k, self.slices[i]] - Y[k, self.slices[j]]).max())
            out.append((dist, i, j, int(k)))
        out.sort(key=lambda t: (t[0], t[3]))
        return out


def solve_cbs(problem: Problem, options: SolverOptions, solve_group: Callable, warm_start: WarmStart | None = None,
              *, priority_plan: bool = True) -> SynthesisResult:
    """The conflict-based search of the module docstring; ``solve_group(problem, options, warm_start)`` is
    plain bnb on a group's problem."""
    t_start = time.perf_counter()
    deadline = math.inf if options.time_limit is None else t_start + options.time_limit
    early = too_close_at_start(problem, t_start)
    if early is not None:
        return early
    team = problem.team
    assert team is not None  # cbs_applies / decomposes accepted the problem
    n = len(team.agents)
    owners = _Owners(problem)
    conjuncts = _conjuncts(problem.formula)
    lazy = [c for c in conjuncts if _is_separation(c) and len(owners.of(c)) > 1]
    low = _LowLevel(problem, conjuncts, owners, solve_group, options, deadline)
    conflicts = _Conflicts(problem, lazy, owners)
    need = conflicts.need
    N = problem.horizon_steps
    stats: dict[str, float] = {"high_nodes": 0, "branchings": 0, "bypasses": 0, "cbs_merges": 0, "cardinal": 0, "semi_cardinal": 0,
             "probed": 0}
    seen_conflicts: dict[tuple[Group, Group], int] = {}
    warm = warm_start or WarmStart()

    def hint_of(res: SynthesisResult | None) -> WarmStart:
        ws = res.warm_start if res is not None else None
        return ws if ws is not None else WarmStart(commitments=warm.commitments, decisions=warm.decisions)

    def combined(results: dict[Group, SynthesisResult]) -> tuple[np.ndarray, np.ndarray]:
        x = np.zeros((N + 1, problem.system.n_states))  # agents not planned yet stay at 0 (never read)
        u = np.zeros((N, problem.system.n_inputs))
        for g, r in results.items():
            parts = [team.agents[i] for i in g]
            x[:, _index(parts, "states")] = r.x
            u[:, _index(parts, "inputs")] = r.u
        return x, u

    def conflicts_of(results: dict[Group, SynthesisResult]):
        group_of = {i: g for g in results for i in g}
        x, _ = combined(results)
        return conflicts.of(problem.outputs(x), group_of)

    # the root: every group alone
    groups = coupled_groups(n, conjuncts, owners)
    root_results: dict[Group, SynthesisResult] = {}
    status: Status | None = None
    failed_group: Group | None = None
    for g in groups:
        res = low.solve(g, frozenset(), hint_of(None))
        if res is None:
            status, failed_group = (Status.TIME_LIMIT if low.timed_out else Status.INFEASIBLE), g
            break
        root_results[g] = res
    incumbent: tuple[float, dict[Group, SynthesisResult]] | None = None
    open_nodes: list = []
    counter = itertools.count()
    root: _Node | None = None
    if status is None:
        root = _Node(sum(_value(r.cost) for r in root_results.values()), {g: frozenset() for g in groups}, root_results,
                     order=next(counter))
        found = conflicts_of(root_results)
        root.conflicts = len(found)
        if not found:
            incumbent = (root.cost, root_results)
            stats["first_plan_s"] = time.perf_counter() - t_start
        else:
            if priority_plan:
                t_pp = time.perf_counter()
                planned = _priority_plan(groups, root_results, low, conflicts_of, combined, problem, need, hint_of)
                stats["priority_plan_s"] = time.perf_counter() - t_pp
                if planned is not None:
                    incumbent = (sum(_value(r.cost) for r in planned.values()), planned)
                    stats["first_plan_s"] = time.perf_counter() - t_start
            heapq.heappush(open_nodes, (root.key(), root))

    # the high level: best first
    while open_nodes and status is None:
        if incumbent is not None and open_nodes[0][1].cost >= incumbent[0] - _tolerance(incumbent[0], options):
            break  # nothing open can beat the incumbent: it is optimal
        if time.perf_counter() >= deadline or low.timed_out:
            status = Status.TIME_LIMIT
            break
        _, node = heapq.heappop(open_nodes)
        stats["high_nodes"] += 1
        found = conflicts_of(node.results)
        if not found:
            incumbent = (node.cost, node.results)
            stats.setdefault("first_plan_s", time.perf_counter() - t_start)
            continue
        group_of = {i: g for g in node.results for i in g}
        # merge two groups that keep conflicting (their separations then inside one group's search)
        _, i, j, k = found[0]
        pair = tuple(sorted((group_of[i], group_of[j])))
        seen_conflicts[pair] = seen_conflicts.get(pair, 0) + 1
        if seen_conflicts[pair] > MERGE_AFTER:
            merged_node = _merge(node, pair, low, hint_of)
            stats["cbs_merges"] += 1
            if merged_node is None and low.timed_out:
                heapq.heappush(open_nodes, (node.key(), node))
                status = Status.TIME_LIMIT
                break
            if merged_node is not None:
                merged_node.order = next(counter)
                heapq.heappush(open_nodes, (merged_node.key(), merged_node))
            continue
        choice = _choose(node, found, low, group_of, need, hint_of, stats)
        if choice is None:  # out of time while probing: the node stays open (its cost still bounds)
            heapq.heappush(open_nodes, (node.key(), node))
            status = Status.TIME_LIMIT
            break
        kind, children = choice
        if kind == "bypass":
            stats["bypasses"] += 1
            child = children[0]
            child.order = next(counter)
            heapq.heappush(open_nodes, (child.key(), child))
            continue
        stats["branchings"] += 1
        if low.timed_out:  # a child may be unsolved rather than refuted: keep the node open instead
            heapq.heappush(open_nodes, (node.key(), node))
            status = Status.TIME_LIMIT
            break
        for child in children:
            if incumbent is not None and child.cost >= incumbent[0] - _tolerance(incumbent[0], options):
                continue
            child.order = next(counter)
            child.conflicts = len(conflicts_of(child.results))
            heapq.heappush(open_nodes, (child.key(), child))

    # the answer
    x = u = None
    bound: float | None = None
    message = ""
    if status is None or (status is Status.TIME_LIMIT and incumbent is not None):
        if incumbent is not None:
            x, u = combined(incumbent[1])
            open_costs = [nd.cost for _, nd in open_nodes]
            if status is None:
                status, bound = Status.OPTIMAL, incumbent[0]
                if open_costs and min(open_costs) < incumbent[0] - _tolerance(incumbent[0], options):
                    status = Status.FEASIBLE  # unreachable: the loop ends on the bound or the time
            else:
                status = Status.FEASIBLE
                bound = min([incumbent[0], *open_costs])
                message = "the time limit was reached before the search over separations ended"
        else:  # the open list ran dry without a plan: every leaf was refuted
            status = Status.INFEASIBLE
            message = "the agents cannot be kept apart: every branching of the search over separations is refuted"
    elif status is Status.INFEASIBLE:
        assert failed_group is not None
        names = ", ".join(team.agents[i].name for i in failed_group)
        message = (f"agent {names} cannot meet its part of the formula even on its own" if len(failed_group) == 1
                   else f"the agents {names} cannot meet their part of the formula together (kept apart)")
    else:
        message = "the time limit was reached before the search over separations found a plan"
        if open_nodes:
            bound = min(nd.cost for _, nd in open_nodes)
        elif root_results and len(root_results) == len(groups):
            bound = sum(_value(r.cost) for r in root_results.values())
    gap = None
    if bound is not None and incumbent is not None and x is not None:
        bound = min(bound, incumbent[0])
        gap = max(0.0, (incumbent[0] - bound) / max(abs(incumbent[0]), 1e-9))
    t_end = time.perf_counter()
    final = incumbent[1] if incumbent is not None else root_results
    counts = Counts(binaries=0, rows=sum(r.counts.rows for r in final.values()),
                    columns=sum(r.counts.columns for r in final.values()), iterations=low.iterations,
                    nodes=low.nodes, lps=low.lps)
    timings = Timings(encode_s=low.encode_s, solve_s=t_end - t_start - low.encode_s, total_s=t_end - t_start)
    largest = max((len(g) for g in final), default=0)
    extra = {"groups": float(len(final)), "largest_group": float(largest), "low_level_solves": float(low.solves),
             "cache_entries": float(len(low.cache)), "lp_s": low.lp_s, "monitor_s": low.monitor_s,
             **{k: float(v) for k, v in stats.items()}}
    commitments: list = []
    decisions: dict = {}
    for r in final.values():
        if r.warm_start is not None:
            commitments += list(r.warm_start.commitments)
            decisions.update(r.warm_start.decisions)
    return verified_result(problem, status, x, u, method="bnb", solver="highs", encoding=None, timings=timings,
                           counts=counts, bound=bound, gap=gap, extra_stats=extra, message=message,
                           warm_start=WarmStart(commitments=tuple(commitments), decisions=decisions))


def _tolerance(cost: float, options: SolverOptions) -> float:
    """Nodes within this of the incumbent cannot improve it (bnb's own pruning tolerance, ``0.1 * mip_gap``)."""
    gap = options.mip_gap if options.mip_gap is not None else 1e-6
    return 0.1 * gap * max(abs(cost), 1.0)


def _children(node: _Node, conflict, low: _LowLevel, group_of, need: float, hint_of) -> list[_Node | None]:
    """The two children of ``node`` for ``conflict = (distance, i, j, k)`` (``None`` for a refuted one)."""
    _, i, j, k = conflict
    Y = {}
    for a in (i, j):
        r = node.results[group_of[a]]
        g = group_of[a]
        layout = low.problem.team.agents  # type: ignore[union-attr]  # a team problem
        offset = sum(layout[b].outputs[1] - layout[b].outputs[0] for b in g[: g.index(a)])
        p = layout[a].outputs[1] - layout[a].outputs[0]
        Y[a] = np.asarray(r.y)[k, offset: offset + p]
    centre = tuple(float(v) for v in (Y[i] + Y[j]) / 2)
    out: list[_Node | None] = []
    for a in (i, j):
        g = group_of[a]
        keep = node.keepouts[g] | {KeepOut(a, k, centre, need / 2)}
        res = low.solve(g, keep, hint_of(node.results[g]))
        if res is None:
            out.append(None)
            continue
        results = {**node.results, g: res}
        cost = node.cost - _value(node.results[g].cost) + _value(res.cost)
        out.append(_Node(cost, {**node.keepouts, g: keep}, results, depth=node.depth + 1))
    return out


def _choose(node: _Node, found, low: _LowLevel, group_of, need: float, hint_of, stats):
    """Probe the first conflicts: a bypass, else the first cardinal, else semi-cardinal, else the first one."""
    tol = 1e-9 * max(1.0, abs(node.cost))
    best = None
    for conflict in found[:PROBED_CONFLICTS]:
        stats["probed"] += 1
        kids = _children(node, conflict, low, group_of, need, hint_of)
        if low.timed_out:
            return None
        for kid in kids:  # a bypass: as cheap, fewer conflicts, and it meets the node's keep-outs too
            if kid is not None and kid.cost <= node.cost + tol:
                n_kid = len(_conflicts_after(kid, low, group_of))
                if n_kid < len(found):
                    bypass = _Node(node.cost, node.keepouts, kid.results, conflicts=n_kid, depth=node.depth)
                    return "bypass", [bypass]
        raised = sum(1 for kid in kids if kid is None or kid.cost > node.cost + tol)
        if raised == 2:
            stats["cardinal"] += 1
            return "branch", [kid for kid in kids if kid is not None]
        if best is None or raised > best[0]:
            best = (raised, kids)
    assert best is not None  # found is not empty
    if best[0] == 1:
        stats["semi_cardinal"] += 1
    return "branch", [kid for kid in best[1] if kid is not None]


def _conflicts_after(node: _Node, low: _LowLevel, group_of):
    """The conflicts of ``node``'s plans (the same groups as its parent)."""
    team = low.problem.team
    assert team is not None  # a team problem
    x = np.empty((low.problem.horizon_steps + 1, low.problem.system.n_states))
    for g, r in node.results.items():
        x[:, _index([team.agents[i] for i in g], "states")] = r.x
    return _conflicts_cache(low).of(low.problem.outputs(x), group_of)


def _conflicts_cache(low: _LowLevel) -> _Conflicts:
    if not hasattr(low, "_conflicts"):
        conjuncts = low.conjuncts
        lazy = [c for c in conjuncts if _is_separation(c) and len(low.owners.of(c)) > 1]
        low._conflicts = _Conflicts(low.problem, lazy, low.owners)  # type: ignore[attr-defined]
    return low._conflicts  # type: ignore[attr-defined]


def _merge(node: _Node, pair, low: _LowLevel, hint_of) -> _Node | None:
    """``node`` with the two groups of ``pair`` as one (``None``: the merged group is refuted or out of time)."""
    a, b = pair
    merged: Group = tuple(sorted(a + b))
    keep = node.keepouts[a] | node.keepouts[b]
    ws_a, ws_b = hint_of(node.results[a]), hint_of(node.results[b])
    hint = WarmStart(commitments=tuple(ws_a.commitments) + tuple(ws_b.commitments),
                     decisions={**ws_a.decisions, **ws_b.decisions})
    res = low.solve(merged, keep, hint)
    if res is None:
        return None
    results = {g: r for g, r in node.results.items() if g not in pair}
    results[merged] = res
    keepouts = {g: k for g, k in node.keepouts.items() if g not in pair}
    keepouts[merged] = keep
    return _Node(sum(_value(r.cost) for r in results.values()), keepouts, results, depth=node.depth)


def _priority_plan(groups, root_results, low: _LowLevel, conflicts_of, combined, problem: Problem, need: float,
                   hint_of) -> dict[Group, SynthesisResult] | None:
    """A first plan: the groups in turn, each kept ``need`` away from the plans of those before it (keep-outs
    of half-width ``need`` around their points, added where its plan comes too close); ``None`` if one fails."""
    team = problem.team
    assert team is not None  # a team problem
    planned: dict[Group, SynthesisResult] = {}
    for g in groups:
        res = root_results[g]
        keep: frozenset[KeepOut] = frozenset()
        while True:
            trial = {**planned, g: res}
            group_of = {i: h for h in trial for i in h}
            bad = [c for c in conflicts_of(trial) if (group_of[c[1]] == g) != (group_of[c[2]] == g)]
            if not bad:
                break
            x, _ = combined(trial)
            Y = problem.outputs(x)
            extra = set()
            for _, i, j, k in bad:  # (keep-outs at every step of a met agent were measured slower: 13 -> 18 s)
                mine, other = (i, j) if group_of[i] == g else (j, i)
                extra.add(KeepOut(mine, k, tuple(float(v) for v in Y[k, team.agents[other].output_slice]), need))
            keep = keep | extra
            nxt = low.solve(g, keep, hint_of(res))
            if nxt is None:
                return None
            res = nxt
        planned[g] = res
    return planned
