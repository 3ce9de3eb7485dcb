"""The multi-agent family of ``mtlmilp bench multiagent`` (issue 16): teams that have to make room.

Every agent is the planar double integrator ``double_integrator(2, 0.5)`` (positions in
``[0, 10]^2``, velocities in ``[-2, 2]^2``, inputs in ``[-1, 1]^2``) starting at rest; a case
has ``n`` agents, ``N`` steps (``T = N dt`` seconds), the separation ``d`` (infinity norm,
every pair, every sample) and, for agent ``i``, the formula ``G[T-1, T] g_i`` (be in its goal
box ``g_i``, half-width :data:`GOAL_HALF`, for the last second) ``& G !o_1 & ...`` over the
family's obstacles.  Three families, each a pure function of ``(family, n, N, seed)``:

* ``crossing``: the agents on a circle of radius :data:`CIRCLE_RADIUS` around the centre, each
  bound for the antipodal point (every straight path runs through the centre at the same time:
  every pair would collide there);
* ``doorway``: a wall ``x in [4.5, 5.5]`` with one door (``y in [5 - w/2, 5 + w/2]``,
  ``w = 2.2 d``: two agents pass abreast, not three); half of the agents start in a column on the
  west (``x = 1.5``) and must reach the mirror point on the east (``x = 8.5``), the other half
  the other way: everyone goes through the door, against the traffic;
* ``random``: starts and goals at random cells of a grid, a random assignment among three random
  obstacles; drawn again (seeded) until at least half of the agents' straight constant-speed
  paths run into another's (within ``d / 2`` at the same time, see :func:`conflicts`).

``d`` is at most 1 and at most 0.8 of the least start-to-start (and goal-to-goal) distance, so
that the start is feasible and the goals can all be held.  The cases are genuinely
interacting: :attr:`MultiAgentCase.conflicts` counts the pairs whose straight paths meet, and
the suite also solves every case without the separation (``J w/o sep``: the agents alone) so
that the table shows what keeping apart costs.

Every solve is re-checked by the monitor (verified results), and the separation is checked
again here, independently, with numpy on the returned trajectory (:func:`min_separation`).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, cast

import numpy as np

from ..geometry import Polytope
from ..problem import Problem
from ..team import Team
from .methods import spec_named, time_limited
from ..report import markdown_table
from .common import BenchOptions, SuiteResult

__all__ = ["FAMILIES", "MultiAgentCase", "conflicts", "make_case", "min_separation", "multiagent_case_list",
           "run_multiagent", "run_multiagent_suite", "run_one"]

DT = 0.5
FAMILIES = ("crossing", "doorway", "random")
GOAL_HALF = 0.4
CIRCLE_RADIUS = 4.0
WALL = (4.5, 5.5)
#: The door's width in separations: two agents abreast fit, three do not.
DOOR_WIDTHS = 2.2
MAX_SEPARATION = 1.0
#: Separation tolerance of the independent check (the monitor's own tolerance is 1e-6 too).
SEPARATION_TOL = 1e-6

#: The suite's grid: every family at every team size and horizon (``--quick``: a subset).
MULTIAGENT_FULL = {"agents": (2, 4, 8, 16, 32), "Ns": (20, 40)}
MULTIAGENT_QUICK = {"agents": (2, 4, 8, 16), "Ns": (40,)}
MULTIAGENT_TIME_LIMIT = 60.0
MULTIAGENT_QUICK_TIME_LIMIT = 20.0
DEFAULT_LABELS = ("bnb", "full", "full-gurobi")
#: The issue's targets (issues 16 and 23), bnb on HiGHS at N = 40: agents -> seconds to the proof (32 agents
#: also a verified plan within 1 s).
TARGETS = {8: 5.0, 16: 30.0, 32: 120.0}


@dataclass(frozen=True)
class MultiAgentCase:
    """One team problem of the family."""

    name: str
    family: str
    n_agents: int
    N: int
    seed: int
    separation: float
    starts: np.ndarray = field(repr=False)
    goals: np.ndarray = field(repr=False)
    obstacles: tuple = field(repr=False, default=())
    problem: Problem | None = field(repr=False, compare=False, default=None)

    @property
    def conflicts(self) -> int:
        """Pairs whose straight constant-speed paths come within the separation at the same time."""
        return conflicts(self.starts, self.goals, self.separation)


def conflicts(starts: np.ndarray, goals: np.ndarray, d: float, samples: int = 81) -> int:
    """How many pairs ``(i, j)`` of straight paths ``p_i(s) = start_i + s (goal_i - start_i)``, ``s in [0, 1]``
    (all at constant speed, leaving and arriving together) come within infinity-norm distance ``d / 2``: they
    would run into each other, not merely pass close (a fuel-optimal agent alone coasts at nearly constant
    speed over the horizon, so this is about where it would go without the others)."""
    s = np.linspace(0.0, 1.0, samples)[:, None, None]
    paths = starts[None] + s * (goals - starts)[None]  # (samples, agents, 2)
    n = len(starts)
    count = 0
    for i in range(n - 1):
        gap = np.abs(paths[:, i:i + 1] - paths[:, i + 1:]).max(axis=2).min(axis=0)
        count += int(np.sum(gap < d / 2))
    return count


def _least_distance(points: np.ndarray) -> float:
    diff = np.abs(points[:, None] - points[None]).max(axis=2)
    return float(diff[np.triu_indices(len(points), 1)].min()) if len(points) > 1 else math.inf


def _separation_for(starts: np.ndarray, goals: np.ndarray) -> float:
    return round(min(MAX_SEPARATION, 0.8 * _least_distance(starts), 0.8 * _least_distance(goals)), 3)


def _crossing(n: int, rng):
    phase = rng.uniform(0, 2 * math.pi / n)
    angles = phase + 2 * math.pi * np.arange(n) / n
    starts = 5.0 + CIRCLE_RADIUS * np.column_stack([np.cos(angles), np.sin(angles)])
    return starts, 10.0 - starts, ()


def _doorway(n: int, rng):
    west = (n + 1) // 2
    east = n - west

    def column(k, x):
        ys = np.linspace(0.7, 9.3, k) if k > 1 else np.array([5.0 + rng.uniform(-0.3, 0.3)])  # head-on
        return np.column_stack([np.full(k, x), ys])

    starts = np.vstack([column(west, 1.5), column(east, 8.5)])
    goals = starts.copy()
    goals[:, 0] = 10.0 - goals[:, 0]
    d = _separation_for(starts, goals)
    half = DOOR_WIDTHS * d / 2
    walls = (Polytope.box([WALL[0], 0.0], [WALL[1], 5.0 - half]), Polytope.box([WALL[0], 5.0 + half], [WALL[1], 10.0]))
    return starts, goals, walls


def _random(n: int, rng):
    cells = max(4, math.ceil(math.sqrt(2.5 * n)))  # a grid with room for starts and goals
    centres = (np.arange(cells) + 0.5) * (10.0 / cells)
    grid = np.array([(x, y) for x in centres for y in centres])
    best: tuple[np.ndarray, np.ndarray, int] | None = None
    for _ in range(200):
        pick = rng.choice(len(grid), size=2 * n, replace=False)
        starts, goals = grid[pick[:n]], grid[pick[n:]]
        d = _separation_for(starts, goals)
        c = conflicts(starts, goals, d)
        if best is None or c > best[2]:
            best = (starts, goals, c)
        if c >= max(1, n // 2):
            break
    assert best is not None  # the first draw sets it
    starts, goals, _ = best
    d = _separation_for(starts, goals)
    keep_clear = np.vstack([starts, goals])
    obstacles = []
    for _ in range(3):
        for _attempt in range(500):
            size = rng.uniform(0.8, 1.6, 2)
            lo = rng.uniform(1.0, 9.0 - size)
            hi = lo + size
            margin = GOAL_HALF + d
            if not np.any(np.all((keep_clear > lo - margin) & (keep_clear < hi + margin), axis=1)):
                obstacles.append(Polytope.box(lo, hi))
                break
    return starts, goals, tuple(obstacles)


def make_case(family: str, n_agents: int, N: int, seed: int = 0, separation: bool = True,
              only: int | None = None) -> MultiAgentCase:
    """The case ``(family, n_agents, N, seed)`` (see the module docstring); ``separation=False``: the same
    agents and goals without the separation; ``only=i``: agent ``i`` of the case alone (a team of one)."""
    from ..systems import double_integrator
    from ..team import Agent

    if family not in FAMILIES:
        raise ValueError(f"family must be one of {', '.join(FAMILIES)}, got {family!r}")
    if n_agents < 1 or N < 4:
        raise ValueError(f"need at least one agent and 4 steps, got {n_agents} agents and N = {N}")
    rng = np.random.default_rng([seed, n_agents, N, FAMILIES.index(family)])
    starts, goals, obstacles = {"crossing": _crossing, "doorway": _doorway, "random": _random}[family](n_agents, rng)
    d = _separation_for(starts, goals)
    T = N * DT
    regions = {f"o{k + 1}": poly for k, poly in enumerate(obstacles)}
    avoid = "".join(f" & G !o{k + 1}" for k in range(len(obstacles)))
    agents = []
    for i, (s, g) in enumerate(zip(starts, goals)):
        regions[f"g{i + 1}"] = Polytope.box(g - GOAL_HALF, g + GOAL_HALF)
        agents.append(Agent(f"a{i + 1}", [*s, 0.0, 0.0], formula=f"G[{T - 1:g},{T:g}] g{i + 1}{avoid}"))
    robot = double_integrator(2, DT, position_bounds=(0, 10), velocity_bounds=(-2, 2), input_bounds=(-1, 1))
    name = f"{family}-n{n_agents}-N{N}-s{seed}"
    if only is not None:
        agents, separation = [agents[only]], False
        regions = {k: v for k, v in regions.items() if k.startswith("o") or k == f"g{only + 1}"}
        name += f"-a{only + 1}"
    problem = Problem.multi_agent(agents, regions, separation=d if separation and n_agents > 1 else None,
                                  system=robot, horizon=T, name=name)
    return MultiAgentCase(name, family, n_agents, N, seed, d, starts, goals, obstacles, problem)


def multiagent_case_list(quick: bool = False, families=None, seed: int = 0) -> list[MultiAgentCase]:
    """The suite's cases in order of growing size (deterministic); ``families`` default :data:`FAMILIES`."""
    grid = MULTIAGENT_QUICK if quick else MULTIAGENT_FULL
    return [make_case(f, n, N, seed) for N in grid["Ns"] for n in grid["agents"] for f in (families or FAMILIES)]


def min_separation(case: MultiAgentCase, y) -> float:
    """The least infinity-norm distance between two agents at any sample of the stacked outputs ``y`` (numpy)."""
    Y = np.asarray(y, dtype=float)
    assert case.problem is not None and case.problem.team is not None  # make_case builds a team problem
    parts = np.stack([Y[:, a.output_slice] for a in case.problem.team.agents])
    best = math.inf
    for i in range(len(parts) - 1):
        best = min(best, float(np.abs(parts[i][None] - parts[i + 1:]).max(axis=2).min()))
    return best


def run_one(case: MultiAgentCase, label: str, time_limit: float, problem: Problem | None = None) -> dict:
    """Solve one case with one method; never raises (a refusal or a failure is the row's ``status``).

    The returned plan's separation is checked here with numpy (``separation_ok``), whatever the monitor said.
    """
    from .. import solve
    from ..errors import SolverLicenseError

    spec = spec_named(label)
    problem = case.problem if problem is None else problem
    assert problem is not None  # make_case sets a case's problem
    row: dict[str, Any] = {"label": label, "status": None, "time": None, "cost": None, "nodes": None, "lps": None,
           "verified": None, "separation_ok": None, "min_separation": None, "timed_out": False, "reason": ""}
    t0 = time.perf_counter()
    try:
        r = solve(problem, method=spec.method, time_limit=time_limit, **spec.solve_kwargs)
    except SolverLicenseError as exc:  # the pip licence's size limit: said in the table, not a failure
        size = str(exc).split(";")[0]
        return {**row, "status": "skipped", "reason": f"licence: {size}"}
    except MemoryError:
        return {**row, "status": "skipped", "reason": "out of memory building the model"}
    except Exception as exc:  # noqa: BLE001 - a benchmark reports, it does not stop
        return {**row, "status": f"error: {type(exc).__name__}", "reason": str(exc)[:120]}
    wall = time.perf_counter() - t0
    row.update(status=r.status.value, time=wall, cost=r.cost, nodes=r.counts.nodes, lps=r.counts.lps,
               verified=r.ok if r.status.has_solution else None,
               timed_out=time_limited(r.status.value, wall, time_limit))
    if r.y is not None and case.n_agents > 1:
        gap = min_separation(case, r.y)
        row["min_separation"] = gap
        if cast(Team, problem.team).separation is not None:  # more than one agent: a team problem
            row["separation_ok"] = gap >= case.separation - SEPARATION_TOL
    return row


def run_alone(case: MultiAgentCase, time_limit: float) -> dict:
    """The team's optimum without the separation: the sum of each agent's own optimum (bnb), exact because
    the cost and every formula then split by agent (solved one by one: the stacked problem without the
    separation is the product of the agents' searches for bnb)."""
    from .. import solve

    total, wall, status = 0.0, 0.0, "optimal"
    for i in range(case.n_agents):
        one = cast(Problem, make_case(case.family, case.n_agents, case.N, case.seed, only=i).problem)  # always set
        t0 = time.perf_counter()
        r = solve(one, "bnb", time_limit=time_limit)
        wall += time.perf_counter() - t0
        if r.status.value != "optimal":
            status = r.status.value
            break
        total += cast(float, r.cost)  # optimal: it has a cost
    ok = status == "optimal"
    return {"label": "bnb-alone", "status": status, "time": wall, "cost": total if ok else None, "nodes": None,
            "lps": None, "verified": ok or None, "separation_ok": None, "min_separation": None, "timed_out": False,
            "reason": "sum of the agents' own optima"}


def agree(results: dict) -> str:
    """Whether bnb and the full MILPs that proved optimality found the same cost (relative 1e-6):
    ``yes (full, full-gurobi)`` names them, ``NO (...)`` the ones that differ, ``—`` when bnb or every full
    MILP did not prove its optimum."""
    a = results.get("bnb")
    proved = [(label, r) for label, r in results.items() if label.startswith("full") and r["status"] == "optimal"]
    if not a or a["status"] != "optimal" or not proved:
        return "—"
    bad = [label for label, r in proved if abs(a["cost"] - r["cost"]) > 1e-6 * max(1.0, abs(r["cost"]))]
    return f"NO ({', '.join(bad)})" if bad else f"yes ({', '.join(label for label, _ in proved)})"


def run_multiagent(cases, labels=DEFAULT_LABELS, time_limit: float = MULTIAGENT_TIME_LIMIT, progress=None,
                   alone: bool = True) -> list[dict]:
    """Solve every case with every available method (and, with ``alone``, bnb without the separation)."""
    from .methods import available

    specs, _notes = available([spec_named(label) for label in labels])
    labels = [s.label for s in specs]
    if cases:  # warm-up (imports, first HiGHS/Gurobi environment), not timed
        warm = make_case("crossing", 2, 8)
        for label in labels:
            run_one(warm, label, 5.0)
    rows = []
    for case in cases:
        results = {label: run_one(case, label, time_limit) for label in labels}
        row = {"case": case.name, "family": case.family, "agents": case.n_agents, "N": case.N,
               "separation": case.separation, "pairs": case.n_agents * (case.n_agents - 1) // 2,
               "conflicts": case.conflicts, "results": results, "alone": None}
        if alone:
            row["alone"] = run_alone(case, time_limit)
        rows.append(row)
        if progress is not None:
            progress(row)
    return rows


def _cell_time(r: dict, limit: float) -> str:
    if r["status"] == "skipped":
        return f"skipped ({r['reason']})"
    if r["time"] is None:
        return r["status"]
    if r["timed_out"]:
        return f">{limit:g} ({r['status']})"
    s = f"{r['time']:.2f}"
    return s if r["status"] in ("optimal", "infeasible") else f"{s} ({r['status']})"


def _cell_sep(r: dict) -> str:
    if r["min_separation"] is None:
        return "—"
    return f"{r['min_separation']:.3f}" + ("" if r["separation_ok"] in (True, None) else " VIOLATED")


def table(rows: list[dict], labels, limit: float) -> str:
    """One line per case: its size, then per method the time (s), and the cost; agreement; separation."""
    head = ["case", "agents", "N", "d", "pairs", "conflicts", "J w/o sep"]
    for lab in labels:
        head += [f"{lab} s", f"{lab} cost"]
    head += ["bnb = full (proved)", "min distance (bnb)"]
    lines = []
    for row in rows:
        alone = row["alone"]
        j_alone = "—" if not alone or alone["cost"] is None else f"{alone['cost']:.4f}"
        cells = [row["case"], row["agents"], row["N"], f"{row['separation']:g}", row["pairs"], row["conflicts"],
                 j_alone]
        for lab in labels:
            r = row["results"][lab]
            cells += [_cell_time(r, limit), "" if r["cost"] is None else f"{r['cost']:.4f}"]
        cells += [agree(row["results"]), _cell_sep(row["results"].get("bnb", {"min_separation": None}))]
        lines.append(cells)
    return markdown_table(head, lines)


def target_notes(rows: list[dict], limit: float) -> list[str]:
    """Met or missed, per family, for the issue's targets (bnb on HiGHS at N = 40)."""
    out = []
    for n, target in TARGETS.items():
        found = [row for row in rows if row["agents"] == n and row["N"] == 40 and "bnb" in row["results"]]
        if not found:
            continue
        parts = []
        for row in found:
            r = row["results"]["bnb"]
            if r["status"] == "optimal" and r["time"] is not None:
                parts.append(f"{row['family']} {r['time']:.2f} s ({'met' if r['time'] < target else 'missed'})")
            else:
                parts.append(f"{row['family']} {_cell_time(r, limit)} (missed)")
        out.append(f"Target {n} agents at N = 40 in under {target:g} s with bnb: " + "; ".join(parts) + ".")
    return out


def run_multiagent_suite(options: BenchOptions, progress) -> SuiteResult:
    """bnb vs full (HiGHS, and Gurobi where its licence allows) on the seeded multi-agent family."""
    limit = options.time_limit or (MULTIAGENT_QUICK_TIME_LIMIT if options.quick else MULTIAGENT_TIME_LIMIT)
    specs, notes = options.specs("multiagent")
    labels = [s.label for s in specs]
    cases = multiagent_case_list(options.quick)
    bar = progress(len(cases), "multiagent")
    rows = run_multiagent(cases, labels, time_limit=limit, progress=lambda row: bar.advance(row["case"]))
    bar.close()
    csv_rows = []
    for row in rows:
        for lab, r in [*row["results"].items(), ("bnb-alone", row["alone"])]:
            if r is None:
                continue
            csv_rows.append({"case": row["case"], "family": row["family"], "agents": row["agents"], "N": row["N"],
                             "separation": row["separation"], "pairs": row["pairs"], "conflicts": row["conflicts"],
                             "method": lab, "status": r["status"], "time_s": r["time"],
                             "time_limited": bool(r["timed_out"]), "cost": r["cost"], "nodes": r["nodes"],
                             "lps": r["lps"], "verified": r["verified"], "min_separation": r["min_separation"],
                             "separation_ok": r["separation_ok"], "reason": r["reason"],
                             "bnb_full_agree": agree(row["results"])})
    disagree = [f"{row['case']} {agree(row['results'])}" for row in rows if agree(row["results"]).startswith("NO")]
    broken = [f"{row['case']} ({lab})" for row in rows for lab, r in row["results"].items()
              if r["separation_ok"] is False or r["verified"] is False]
    grid = MULTIAGENT_QUICK if options.quick else MULTIAGENT_FULL
    notes = [
        "Cases: `mtlmilp.bench.multiagent.make_case(family, n_agents, N, seed=0)`: planar double integrators, "
        "each `G[T-1,T] g_i` (and `G !o_k`), every pair at infinity-norm distance >= d at every sample; "
        f"agents {grid['agents']}, N {grid['Ns']}. conflicts = pairs whose straight paths would meet; "
        "J w/o sep = the same agents without the separation (the sum of each agent's own optimum, bnb): what "
        "keeping apart costs is the difference.",
        f"Times are wall seconds per solve (one run, the model build included); >{limit:g} = stopped by the time "
        "limit; skipped = refused before solving (the reason is given).",
        "bnb and full agree on every case where both proved optimality (1e-6 relative)." if not disagree
        else "bnb and full DISAGREE on: " + ", ".join(disagree),
        "Every returned plan passed the monitor's re-check, and the separation held at every sample when checked "
        "again with numpy." if not broken else "Re-check FAILED on: " + ", ".join(broken),
        *target_notes(rows, limit),
        *notes,
    ]
    return SuiteResult(
        name="multiagent", title="Multi-agent teams: bnb vs full" + (" (quick)" if options.quick else ""),
        markdown=table(rows, labels, limit), rows=csv_rows,
        settings={"time limit per solve (s)": f"{limit:g}", "methods": ", ".join(labels)},
        notes=notes,
    )
