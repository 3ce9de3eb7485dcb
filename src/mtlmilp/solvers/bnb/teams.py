"""``bnb`` on a team: independence detection over the separation conjuncts, bnb inside each group.

A team problem (:mod:`mtlmilp.team`) is a conjunction :math:`\\varphi = \\bigwedge_c \\varphi_c`
whose conjuncts each read the outputs (and inputs) of a set :math:`S_c` of agents, with a cost that
is a sum over the agents.  One branch-and-bound over the whole stack multiplies the agents' search
trees: a node in which agent 1 took a choice slightly worse than its best still has to re-explore
agent 2's alternatives beneath it, because the node LP only bounds the sum.  Two independent swaps
of two robots each took 237 nodes apart and more than 9,000 together.

**Independence detection** (Standley, AAAI 2010, for path finding) removes that product.  Partition
the agents into groups :math:`G_1, \\dots, G_m` such that every conjunct that is not a separation
conjunct ``G[0,T] !sep.i.j`` lies inside one group (agents named together by the joint formula start
together), and let :math:`P_g` be the problem of group :math:`g`: its agents' stacked system and the
conjuncts inside :math:`G_g` (its own separation pairs included).  Dropping the conjuncts *between*
groups is a relaxation of the team problem :math:`P`, and it separates:

.. math::

    \\min P \\;\\ge\\; \\sum_g \\min P_g ,

with equality attained by the group optima together whenever they satisfy the dropped conjuncts.
So: solve every :math:`P_g` exactly (``bnb``, lazy inside the group as in :mod:`mtlmilp.solvers.bnb`);
evaluate the dropped separation conjuncts on the combined trajectory (the monitor, on the
strengthened formula in continuous time); if all hold, the combination is optimal; otherwise merge the
two groups of the conjunct of least robustness (the witness again) and solve the merged group, its
dive warm-started with the two groups' commitments and decisions.  A group that is infeasible proves
the team infeasible (its problem is a relaxation too).  At most ``n - 1`` merges; in the worst case the
last group is the whole team, i.e. plain ``bnb``.  The lower bound reported is :math:`\\sum_g` of the
groups' bounds.

Only sums separate: ``max_robustness`` (a min over everything) and a problem whose inter-sample path
is another system's (``path_system``) are solved as one stack.
"""

from __future__ import annotations

import math
import time
from dataclasses import replace

import numpy as np

from ...geometry import Polytope
from ...geometry.lifted import LiftedPolytope
from ...logic.instances import window
from ...logic import Monitor, nnf
from ...logic.transform import interval_steps
from ...logic.ast import Always, And, LinearPredicate, Not, Region
from ...problem import Problem
from ...status import Status
from ...systems import LinearSystem
from ...team import (
    SEPARATION_PREFIX, AgentLayout, Team, closest_pair, conjunction, required_distance, rewrite_names,
)
from ..backends import SolverOptions
from ...result import Counts, SynthesisResult, Timings, WarmStart, verified_result

__all__ = ["decomposes", "solve_team"]


def decomposes(problem: Problem) -> bool:
    """Whether :func:`solve_team` applies: a team of two or more agents with a cost that is a sum."""
    team = problem.team
    return (team is not None and len(team.agents) > 1 and not problem.objective.maximises_robustness
            and problem.path_system is None and isinstance(problem.system, LinearSystem))


def _conjuncts(f):
    """The operands of the top-level ``&`` chain of ``f``, left to right."""
    out, stack = [], [f]
    while stack:
        g = stack.pop()
        if isinstance(g, And):
            stack += [g.right, g.left]
        else:
            out.append(g)
    return out


def _is_plain_separation(f) -> bool:
    return (isinstance(f, Always) and isinstance(f.operand, Not) and isinstance(f.operand.operand, Region)
            and f.operand.operand.name.startswith(SEPARATION_PREFIX + "."))


def _is_separation(f) -> bool:
    """``G[a,b] !sep.i.j``, or its dense-time strengthening (reductions/dense_time.py), which reads only
    regions derived from ``sep.i.j`` (their names keep the prefix)."""
    if _is_plain_separation(f):
        return True
    if not isinstance(f, Always):
        return False
    atoms = [g for g in f.walk() if isinstance(g, (Region, LinearPredicate))]
    return bool(atoms) and all(isinstance(g, Region) and g.name.startswith(SEPARATION_PREFIX + ".") for g in atoms)


class _Owners:
    """Which agents a formula reads: regions by the output columns their faces touch, linear atoms by name."""

    def __init__(self, problem: Problem):
        team = problem.team
        assert team is not None  # decomposes() accepted the problem
        self.out_agent = np.empty(problem.system.n_outputs, dtype=np.int64)
        self.in_agent = np.empty(problem.system.n_inputs, dtype=np.int64)
        for i, a in enumerate(team.agents):
            self.out_agent[a.output_slice] = i
            self.in_agent[a.input_slice] = i
        self.out_index = {n: j for j, n in enumerate(problem.output_names)}
        self.in_index = {n: j for j, n in enumerate(problem.input_names)}
        self.problem = problem
        self._regions: dict[str, frozenset] = {}
        self._of: dict[int, tuple] = {}
        self._by_agent: dict[int, list] | None = None

    def inside(self, conjuncts, members) -> list:
        """The conjuncts that read only agents of ``members``, in their order (indexed by their first agent)."""
        if self._by_agent is None:
            self._by_agent = {}
            for pos, c in enumerate(conjuncts):
                who = self.of(c)
                self._by_agent.setdefault(min(who) if who else -1, []).append((pos, c))
        keep = set(members)
        found = [(pos, c) for a in [-1, *sorted(keep)] for pos, c in self._by_agent.get(a, ()) if self.of(c) <= keep]
        return [c for _, c in sorted(found, key=lambda t: t[0])]

    def region(self, name: str) -> frozenset:
        if name not in self._regions:
            polys = [self.problem.regions[name]] + [p for _, p in (self.problem.region_history or {}).get(name, ())]
            cols = np.flatnonzero(np.any(np.vstack([np.asarray(p.A) for p in polys]) != 0, axis=0))
            self._regions[name] = frozenset(self.out_agent[cols].tolist())
        return self._regions[name]

    def of(self, f) -> frozenset:
        """The agents ``f`` reads (cached by node identity: the conjuncts are asked once per group)."""
        key = id(f)
        hit = self._of.get(key)
        if hit is not None and hit[0] is f:
            return hit[1]
        found = self._read(f)
        self._of[key] = (f, found)
        return found

    def _read(self, f) -> frozenset:
        if isinstance(f, Always) and isinstance(f.operand, Not) and isinstance(f.operand.operand, Region):
            poly = self.problem.regions.get(f.operand.operand.name)
            if isinstance(poly, LiftedPolytope) and not (self.problem.region_history or {}).get(poly.name):
                return frozenset(self.out_agent[poly.columns].tolist())
        out: set[int] = set()
        stack = [f]
        while stack:
            g = stack.pop()
            if isinstance(g, Region):
                out |= self.region(g.name)
            elif isinstance(g, LinearPredicate):
                for name, _ in g.terms:
                    j = self.out_index.get(name)
                    out.add(int(self.out_agent[j]) if j is not None else int(self.in_agent[self.in_index[name]]))
            else:
                stack.extend(g.children())
        return frozenset(out)


def _pair_faces(polys) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The faces of the separation regions on the columns each reads: ``A`` (L, F, q), ``b`` (L, F) and the
    columns (L, q), for :class:`LiftedPolytope` s without a dense matrix (else every column)."""
    if all(isinstance(p, LiftedPolytope) for p in polys):
        return (np.stack([np.asarray(p.base.A) for p in polys]), np.stack([np.asarray(p.b) for p in polys]),
                np.stack([p.columns for p in polys]))
    dim = polys[0].dim
    return (np.stack([np.asarray(p.A) for p in polys]), np.stack([np.asarray(p.b) for p in polys]),
            np.tile(np.arange(dim), (len(polys), 1)))


def _value(v: float | None) -> float:
    """The cost (or bound) of a group's result with a plan: set by :func:`verified_result`."""
    assert v is not None
    return float(v)


def _index(parts, field_name: str) -> np.ndarray:
    return np.concatenate([np.arange(*getattr(a, field_name)) for a in parts]).astype(np.int64)


def group_problem(problem: Problem, members: tuple[int, ...], conjuncts, owners: _Owners) -> Problem:
    """The problem of the agents ``members`` (indices into the team): their blocks of the stacked system
    and every conjunct that reads only them (names unchanged, inputs renumbered)."""
    team = problem.team
    assert team is not None  # decomposes() accepted the problem
    parts = [team.agents[i] for i in members]
    xs, us, ys = _index(parts, "states"), _index(parts, "inputs"), _index(parts, "outputs")
    sysm = problem.system
    assert isinstance(sysm, LinearSystem)  # decomposes() accepted the problem

    def cut(M, rows, cols):
        return np.asarray(M)[np.ix_(rows, cols)]

    system = LinearSystem(cut(sysm.A, xs, xs), cut(sysm.B, xs, us), cut(sysm.C, ys, xs), sysm.dt,
                          sysm.state_lower[xs], sysm.state_upper[xs], sysm.input_lower[us], sysm.input_upper[us],
                          output_names=tuple(np.asarray(sysm.output_names, dtype=object)[ys].tolist()),
                          Ac=None if sysm.Ac is None else cut(sysm.Ac, xs, xs),
                          Bc=None if sysm.Bc is None else cut(sysm.Bc, xs, us))
    chosen = owners.inside(conjuncts, members)
    mapping = {f"u{j}": f"u{k}" for k, j in enumerate(us.tolist()) if j != k}
    formula = conjunction(chosen)
    if mapping:  # a group's inputs are numbered from u0
        formula = rewrite_names(formula, lambda name: name, lambda name: mapping.get(name, name))
    from ...logic import regions as formula_regions

    names = formula_regions(formula)

    def sliced(p: Polytope) -> Polytope:
        if isinstance(p, LiftedPolytope):
            return p.restricted(ys.tolist())
        return Polytope(np.asarray(p.A)[:, ys], p.b, p.name)

    regions = {k: sliced(problem.regions[k]) for k in names}
    history = {k: tuple((s, sliced(p)) for s, p in v) for k, v in (problem.region_history or {}).items()
               if k in names} or None
    layouts, ns, ms, ps = [], 0, 0, 0
    for a in parts:
        dn, dm, dp = (a.states[1] - a.states[0]), (a.inputs[1] - a.inputs[0]), (a.outputs[1] - a.outputs[0])
        layouts.append(AgentLayout(a.name, (ns, ns + dn), (ms, ms + dm), (ps, ps + dp), a.output_names))
        ns, ms, ps = ns + dn, ms + dm, ps + dp
    x_ref = problem.x_ref
    if x_ref is not None:
        x_ref = x_ref[..., xs]
    return Problem(
        system=system, x0=problem.x0[xs], formula=formula, regions=regions, horizon_steps=problem.horizon_steps,
        rho_d=problem.rho_d, input_weights=None if problem.input_weights is None else problem.input_weights[us],
        state_weights=None if problem.state_weights is None else problem.state_weights[xs], x_ref=x_ref,
        name=problem.name, fixed_inputs=None if problem.fixed_inputs is None else problem.fixed_inputs[:, us],
        region_history=history, objective=problem.objective, continuous_time=problem.continuous_time,
        team=Team(tuple(layouts), team.separation, team.shared_regions),
    )


def too_close_at_start(problem: Problem, t_start: float) -> SynthesisResult | None:
    """``INFEASIBLE`` at once, naming them, when two agents start closer than the separation; else ``None``."""
    team = problem.team
    assert team is not None  # decomposes() accepted the problem
    if team.separation is None or len(team.agents) < 2:
        return None
    y0 = np.asarray(problem.system.C, float) @ problem.x0
    need = required_distance(team.separation, problem.rho_d)
    close = closest_pair(np.stack([y0[a.output_slice] for a in team.agents]), need)
    if close is None:
        return None
    i, j, dist = close
    t = time.perf_counter() - t_start
    return verified_result(
        problem, Status.INFEASIBLE, None, None, method="bnb", solver="highs", encoding=None,
        timings=Timings(encode_s=0.0, solve_s=t, total_s=t), counts=Counts(binaries=0, rows=0, columns=0),
        message=f"agents {team.agents[i].name} and {team.agents[j].name} start {dist:.6g} apart (infinity "
                f"norm), closer than the separation {need:g}")


class _AgentSets:
    """Disjoint sets of the agents ``0..n-1`` (union-find with path halving), each rooted at its smallest member."""

    def __init__(self, n: int):
        self.parent = list(range(n))

    def find(self, i: int) -> int:
        parent = self.parent
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    def union(self, a: int, b: int) -> None:
        ra, rb = self.find(a), self.find(b)
        if ra != rb:
            self.parent[max(ra, rb)] = min(ra, rb)

    def groups(self) -> list[tuple[int, ...]]:
        """The sets, each in order, ordered by their smallest member."""
        out: dict[int, list[int]] = {}
        for i in range(len(self.parent)):
            out.setdefault(self.find(i), []).append(i)
        return [tuple(v) for v in out.values()]


def _coupling(n: int, conjuncts, owners: _Owners) -> _AgentSets:
    """The agents named together by a conjunct other than a separation, in one set each."""
    sets = _AgentSets(n)
    for c in conjuncts:
        if not _is_separation(c):
            who = sorted(owners.of(c))
            for j in who[1:]:
                sets.union(who[0], j)
    return sets


def coupled_groups(n: int, conjuncts, owners: _Owners) -> list[tuple[int, ...]]:
    """The agents named together by a conjunct other than a separation, as groups (union-find), in order."""
    return _coupling(n, conjuncts, owners).groups()


def solve_team(problem: Problem, options: SolverOptions, solve_group, warm_start: WarmStart | None = None):
    """Independence detection (module docstring); ``solve_group(problem, options, warm_start)`` is plain bnb."""
    t_start = time.perf_counter()
    deadline = math.inf if options.time_limit is None else t_start + options.time_limit
    team = problem.team
    assert team is not None  # decomposes() accepted the problem
    n = len(team.agents)
    early = too_close_at_start(problem, t_start)
    if early is not None:
        return early
    owners = _Owners(problem)
    conjuncts = _conjuncts(problem.formula)
    lazy = [c for c in conjuncts if _is_separation(c) and len(owners.of(c)) > 1]
    # agents named together by a conjunct other than a separation start in one group
    sets = _coupling(n, conjuncts, owners)
    lazy_owners = [tuple(sorted(owners.of(c))) for c in lazy]
    monitors = {}

    def monitor(i):
        if i not in monitors:
            # a continuous-time team arrives here strengthened (reductions/dense_time.py): the conjunct as it is
            monitors[i] = Monitor(nnf(lazy[i]), problem.region_schedule, problem.dt, problem.output_names)
        return monitors[i]

    faces = windows = None
    if lazy and all(_is_plain_separation(c) for c in lazy):
        # sampled robustness of G[a,b] !sep at 0, all pairs at once: min over the window of max_f (a_f . y - b_f)
        polys = [problem.regions[c.operand.operand.name] for c in lazy]
        faces = _pair_faces(polys)
        windows = [window(0, *interval_steps(c.interval, problem.dt), problem.horizon_steps) for c in lazy]

    def sampled(which, Y):
        if not which:
            return []
        A, b, cols = faces[0][which], faces[1][which], faces[2][which]   # (L, F, q), (L, F), (L, q)
        signal = (np.einsum("lfq,klq->klf", A, Y[:, cols]) - b[None]).max(axis=2)  # (N+1, L)
        return [float(signal[windows[i], j].min()) if len(windows[i]) else math.inf for j, i in enumerate(which)]

    solved: dict[tuple[int, ...], SynthesisResult] = {}   # group -> its result
    x: np.ndarray | None  # the team's plan, once every group has one
    u: np.ndarray | None
    stats = {"groups_solved": 0, "merges": 0}
    nodes = lps = iterations = 0
    encode_s = 0.0
    warm = warm_start or WarmStart()

    groups = sets.groups

    def hint(members, merged_from=()):
        """The warm start of a group: the caller's incumbent and commitments, and those of the groups merged."""
        commitments = list(warm.commitments)
        decisions = dict(warm.decisions)
        for g in merged_from:
            ws = solved[g].warm_start
            if ws is not None:
                commitments += list(ws.commitments)
                decisions.update(ws.decisions)
        incumbent = None
        if warm.incumbent is not None:
            parts = [team.agents[i] for i in members]
            x, u = warm.incumbent
            incumbent = (np.asarray(x)[:, _index(parts, "states")], np.asarray(u)[:, _index(parts, "inputs")])
        return WarmStart(incumbent=incumbent, commitments=tuple(commitments), decisions=decisions)

    status, message, failed = Status.OPTIMAL, "", None
    merged_from: dict[tuple[int, ...], tuple] = {}
    while True:
        for g in groups():
            if g in solved:
                continue
            remaining = deadline - time.perf_counter()
            if remaining <= 0:
                failed = Status.TIME_LIMIT
                break
            sub = group_problem(problem, g, conjuncts, owners)
            opts = replace(options, time_limit=None if math.isinf(deadline) else remaining)
            res = solve_group(sub, opts, hint(g, merged_from.get(g, ())))
            stats["groups_solved"] += 1
            nodes, lps, iterations = nodes + res.counts.nodes, lps + res.counts.lps, iterations + res.counts.iterations
            encode_s += res.timings.encode_s
            solved[g] = res
            if res.status is not Status.OPTIMAL:
                failed = res.status
                break
        if failed is not None:
            break
        current = groups()
        x = np.empty((problem.horizon_steps + 1, problem.system.n_states))
        u = np.empty((problem.horizon_steps, problem.system.n_inputs))
        group_of = {}
        for g in current:
            parts = [team.agents[i] for i in g]
            x[:, _index(parts, "states")] = solved[g].x
            u[:, _index(parts, "inputs")] = solved[g].u
            for i in g:
                group_of[i] = g
        Y = problem.outputs(x)
        worst = None
        between = [i for i, who in enumerate(lazy_owners) if len({group_of[a] for a in who}) > 1]
        values = sampled(between, Y) if faces is not None else \
            [monitor(i).evaluate(Y, witness=False).value for i in between]
        for i, value in zip(between, values):
            if value < problem.rho_d - 1e-9 and (worst is None or value < worst[0]):
                worst = (value, i)
        if worst is None:
            break
        joined = sorted({group_of[a] for a in lazy_owners[worst[1]]})
        for g in joined[1:]:
            sets.union(joined[0][0], g[0])
        stats["merges"] += 1
        new = next(g for g in groups() if joined[0][0] in g)
        merged_from[new] = tuple(joined)

    current = groups()

    def combined():
        x = np.empty((problem.horizon_steps + 1, problem.system.n_states))
        u = np.empty((problem.horizon_steps, problem.system.n_inputs))
        for g in current:
            parts = [team.agents[i] for i in g]
            x[:, _index(parts, "states")] = solved[g].x
            u[:, _index(parts, "inputs")] = solved[g].u
        return x, u

    def group_bound(g):
        """A lower bound on the optimum of group ``g``: its own solve's, or the sum over the groups it was
        merged from (each solved to optimality; a relaxation of ``g``), the larger; ``None`` if neither."""
        r = solved.get(g)
        best = r.bound if r is not None and r.bound is not None and math.isfinite(r.bound) else None
        parts = [group_bound(h) for h in merged_from.get(g, ())]
        if parts and all(b is not None for b in parts):
            best = sum(parts) if best is None else max(best, sum(parts))
        return best

    x = u = None
    bound: float | None = None
    if failed is None:  # every group optimal: each has a cost, and its bound when it reported one
        bound = sum(_value(solved[g].bound if solved[g].bound is not None else solved[g].cost) for g in current)
        x, u = combined()
    else:
        bad = next((solved[g] for g in current if g in solved and solved[g].status is failed), None)
        names = "" if bad is None or bad.team is None else ", ".join(bad.team.names)
        if failed in (Status.INFEASIBLE, Status.ERROR):
            status = failed
            if failed is Status.INFEASIBLE and bad is not None and bad.team is not None and len(bad.team.names) == 1:
                message = f"agent {names} cannot meet its part of the formula even on its own"
            elif failed is Status.INFEASIBLE:
                message = f"the agents {names} cannot meet their part of the formula together (kept apart)"
            else:
                message = (f"the group of agents {names}: {bad.message}" if bad is not None
                           else "a group of agents ended in a solver error")
        else:
            status = Status.TIME_LIMIT
            message = "the time limit was reached before every group of agents was solved"
            if all(g in solved and solved[g].ok for g in current):
                x, u = combined()  # a plan of every group: feasible if the groups keep apart
                if problem.monitor().evaluate(problem.outputs(x), witness=False).value >= problem.rho_d - 1e-9:
                    status = Status.FEASIBLE
                else:
                    x = u = None
            # the groups of the current partition relax the team problem: the sum of their bounds bounds it
            group_bounds = [group_bound(g) for g in current]
            bound = sum(group_bounds) if group_bounds and all(b is not None for b in group_bounds) else None
    gap = None
    if bound is not None and x is not None:
        cost = sum(_value(solved[g].cost) for g in current)  # the cost is a sum over the agents (decomposes)
        bound = min(bound, cost)
        gap = max(0.0, (cost - bound) / max(abs(cost), 1e-9))
    t_end = time.perf_counter()
    largest = max(len(g) for g in current)
    counts = Counts(binaries=0, rows=sum(solved[g].counts.rows for g in current if g in solved),
                    columns=sum(solved[g].counts.columns for g in current if g in solved), iterations=iterations,
                    nodes=nodes, lps=lps)
    timings = Timings(encode_s=encode_s, solve_s=t_end - t_start - encode_s, total_s=t_end - t_start)
    extra = {"groups": float(len(current)), "largest_group": float(largest), **{k: float(v) for k, v in stats.items()},
             "lp_s": float(sum(r.extra_stats.get("lp_s", 0.0) for r in solved.values())),
             "monitor_s": float(sum(r.extra_stats.get("monitor_s", 0.0) for r in solved.values()))}
    commitments: list = []
    decisions: dict = {}
    for g in current:
        ws = solved[g].warm_start if g in solved else None
        if ws is not None:
            commitments += list(ws.commitments)
            decisions.update(ws.decisions)
    return verified_result(problem, status, x, u, method="bnb", solver="highs", encoding=None, timings=timings,
                           counts=counts, bound=bound, gap=gap, extra_stats=extra, message=message,
                           warm_start=WarmStart(commitments=tuple(commitments), decisions=decisions))
