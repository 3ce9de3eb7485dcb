"""The stlpy benchmark scenarios (Kurtz & Lin 2022), rebuilt as bundled scenario files.

stlpy (``stlpy/benchmarks/*.py`` and the example scripts) poses six planning
problems for a planar double integrator with ``dt = 1`` (state
``[px, py, vx, vy]``, input ``[ax, ay]``), inputs in ``[-0.5, 0.5]^2``,
positions in ``[0, 10]^2`` and velocities in ``[-1, 1]^2`` (the door puzzle:
``[0, 15] x [0, 10]`` and ``[-2, 2]^2``).  This module holds their published
geometry, writes them as scenario files ``scenarios/data/stlpy_*.toml`` and
runs them for ``mtlmilp bench stlpy``.

What we solve instead of stlpy's objective
------------------------------------------
stlpy's MICP solvers minimise ``-rho + sum_t x_t' Q x_t + u_t' R u_t``
(maximal robustness plus a quadratic cost).  Every scenario here solves the
paper's Problem 1 instead:

.. math::

    \\min_u \\; \\sum_{k=0}^{N-1} \\|u_k\\|_1
    \\quad \\text{s.t.} \\quad \\rho_\\varphi(y) \\ge \\rho_d,

with a fixed required robustness ``rho_d`` (0.1; 0.05 for the stepping
stones, where 0.1 is infeasible) and the L1 input cost, so the optimum is a number that ``full``
and ``bnb`` must agree on.

stlpy writes every outer operator as ``[0, T]``.  Here those operators carry
no bound, which means "up to the horizon", so the horizon ``T`` (in seconds,
equal to steps since ``dt = 1``) is the one parameter ``spec.horizon`` (or
``--horizon``).  Either-or's ``F[0,T-tau] G[0,tau] target`` (the dwell must
end inside the horizon) becomes ``F (G[0,tau] target & F[tau,tau] target)``:
``F[tau,tau]`` over a window cut at the last sample is false, so the dwell
cannot run off the end of the trace, exactly as in stlpy.

Seeded scenarios reproduce stlpy's own draws: ``np.random.seed(seed)``
followed by ``uniform(0, 9)`` calls, here through a private
``numpy.random.RandomState(seed)`` (the same legacy stream, no global state).
"""

from __future__ import annotations

import statistics
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from .methods import first_plan_recorder, is_exact_label, portfolio_winner, time_limited

#: The bundled scenario names, in the order the suite runs them.
SCENARIOS = (
    "stlpy_reach_avoid",
    "stlpy_either_or",
    "stlpy_narrow_passage",
    "stlpy_multitarget",
    "stlpy_door_puzzle",
    "stlpy_stepping_stones",
)

#: Required robustness of every scenario (stlpy maximises it instead).
RHO_D = 0.1

#: Stepping stones' required robustness: 0.1 is infeasible there (proven with ``full`` for T = 15 and 20).
STEPPING_STONES_RHO_D = 0.05

Box = tuple[float, float, float, float]  # stlpy's (xmin, xmax, ymin, ymax)


@dataclass(frozen=True)
class StlpyScenario:
    """One stlpy benchmark as data: enough to write its scenario file.

    ``regions`` maps a region name to a rectangle ``(xmin, xmax, ymin, ymax)``
    in stlpy's order; ``horizon`` is in seconds (= steps, ``dt = 1``).
    """

    name: str
    title: str
    description: str
    formula: str
    regions: dict[str, Box]
    x0: tuple[float, float]
    horizon: int
    position_upper: tuple[float, float] = (10.0, 10.0)
    velocity_limit: float = 1.0
    input_limit: float = 0.5
    rho_d: float = RHO_D
    input_weights: tuple[float, float] = (1.0, 1.0)
    source: str = ""


# --- seeded geometry (stlpy's random draws) -----------------------------------

def multitarget_geometry(seed: int = 0, num_obstacles: int = 1, num_groups: int = 5,
                         targets_per_group: int = 2) -> tuple[list[Box], list[list[Box]]]:
    """Obstacles (2 x 2) and target groups (1 x 1) of stlpy's ``RandomMultitarget``.

    The draws are stlpy's, in its order: for each obstacle ``x, y =
    uniform(0, 9), uniform(0, 9)``, then the same for each target of each group.
    """
    rng = np.random.RandomState(seed)
    obstacles = []
    for _ in range(num_obstacles):
        x, y = rng.uniform(0, 9), rng.uniform(0, 9)
        obstacles.append((x, x + 2, y, y + 2))
    groups = []
    for _ in range(num_groups):
        group = []
        for _ in range(targets_per_group):
            x, y = rng.uniform(0, 9), rng.uniform(0, 9)
            group.append((x, x + 1, y, y + 1))
        groups.append(group)
    return obstacles, groups


def stepping_stones_geometry(seed: int = 1, num_stones: int = 15) -> list[Box]:
    """The 1 x 1 stones of stlpy's ``SteppingStones``; the last one is the goal."""
    rng = np.random.RandomState(seed)
    stones = []
    for _ in range(num_stones):
        x, y = rng.uniform(0, 9), rng.uniform(0, 9)
        stones.append((x, x + 1, y, y + 1))
    return stones


# --- the six scenarios -------------------------------------------------------

def _conj(terms: Sequence[str]) -> str:
    return " & ".join(terms)


def _disj(terms: Sequence[str]) -> str:
    return " | ".join(terms)


def reach_avoid() -> StlpyScenario:
    return StlpyScenario(
        name="stlpy_reach_avoid",
        title="stlpy reach-avoid",
        description=("Reach the goal and avoid the obstacle (stlpy ReachAvoid, T = 10, x0 = (1, 2)). "
                     "stlpy: G[0,T] !O & F[0,T] G with maximal robustness; here: min sum |u|_1 "
                     f"subject to robustness >= {RHO_D}."),
        formula="G !obstacle & F goal",
        regions={"goal": (7, 8, 8, 9), "obstacle": (3, 5, 4, 6)},
        x0=(1.0, 2.0),
        horizon=10,
        source="stlpy/benchmarks/reach_avoid.py, examples/reach_avoid.py",
    )


def either_or(tau: int = 5) -> StlpyScenario:
    dwell = " | ".join(f"(G[0,{tau}] {t} & F[{tau},{tau}] {t})" for t in ("target1", "target2"))
    return StlpyScenario(
        name="stlpy_either_or",
        title="stlpy either-or",
        description=(f"Dwell {tau} s in one of two targets, avoid the obstacle, reach the goal (stlpy EitherOr, "
                     "T = 20, tau = 5, x0 = (2, 2), R = 1). stlpy: F[0,T-tau](G[0,tau] T1 | G[0,tau] T2) & "
                     f"G[0,T] !O & F[0,T] G with maximal robustness; here: F[{tau},{tau}] keeps the dwell inside "
                     f"the horizon, and we solve min sum |u|_1 subject to robustness >= {RHO_D}."),
        formula=f"F ({dwell}) & G !obstacle & F goal",
        regions={"goal": (7, 8, 8, 9), "target1": (1, 2, 6, 7), "target2": (7, 8, 4.5, 5.5),
                 "obstacle": (3, 5, 4, 6)},
        x0=(2.0, 2.0),
        horizon=20,
        source="stlpy/benchmarks/either_or.py, examples/either_or.py",
    )


def narrow_passage() -> StlpyScenario:
    obstacles = [(2, 5, 4, 6), (5.5, 9, 3.8, 5.7), (4.6, 8, 0.5, 3.5), (2.2, 4.4, 6.4, 11)]
    regions = {f"obstacle{i + 1}": box for i, box in enumerate(obstacles)}
    regions.update(goal1=(7, 8, 8, 9), goal2=(9.5, 10.5, 1.5, 2.5))
    avoid = _conj([f"!obstacle{i + 1}" for i in range(len(obstacles))])
    return StlpyScenario(
        name="stlpy_narrow_passage",
        title="stlpy narrow passage",
        description=("Reach either goal through the gaps between four obstacles (stlpy NarrowPassage, T = 25, "
                     "x0 = (3, 3.6); goal2 sticks out of the workspace x <= 10, as in stlpy). "
                     "stlpy: F[0,T](G1 | G2) & G[0,T](&_i !O_i) with maximal robustness; here: "
                     f"min sum |u|_1 subject to robustness >= {RHO_D}."),
        formula=f"F (goal1 | goal2) & G ({avoid})",
        regions=regions,
        x0=(3.0, 3.6),
        horizon=25,
        source="stlpy/benchmarks/narrow_passage.py, examples/narrow_passage.py",
    )


def multitarget(seed: int = 0, num_obstacles: int = 1, num_groups: int = 5, targets_per_group: int = 2,
                horizon: int = 25) -> StlpyScenario:
    obstacles, groups = multitarget_geometry(seed, num_obstacles, num_groups, targets_per_group)
    regions: dict[str, Box] = {f"obstacle{i + 1}": box for i, box in enumerate(obstacles)}
    reach = []
    for g, group in enumerate(groups):
        names = [f"target{g + 1}_{j + 1}" for j in range(len(group))]
        regions.update(zip(names, group))
        reach.append(f"F ({_disj(names)})")
    avoid = _conj([f"!obstacle{i + 1}" for i in range(len(obstacles))])
    return StlpyScenario(
        name="stlpy_multitarget",
        title="stlpy random multi-target",
        description=(f"Visit one target of each of {num_groups} groups and avoid {num_obstacles} obstacle(s) "
                     f"(stlpy RandomMultitarget({num_obstacles}, {num_groups}, {targets_per_group}, T = {horizon}, "
                     f"seed = {seed}), x0 = (5, 2); geometry from stlpy's seeded draws). "
                     "stlpy: &_i F[0,T](|_j T_i^j) & G[0,T](&_k !O_k) with maximal robustness; here: "
                     f"min sum |u|_1 subject to robustness >= {RHO_D}."),
        formula=f"{_conj(reach)} & G ({avoid})",
        regions=regions,
        x0=(5.0, 2.0),
        horizon=horizon,
        source="stlpy/benchmarks/random_multitarget.py, examples/random_multitarget.py",
    )


def door_puzzle(num_doors: int = 2) -> StlpyScenario:
    obstacles = [(8, 15.01, -0.01, 4), (8, 15.01, 6, 10.01), (3.5, 5, -0.01, 2.5), (-0.01, 2.5, 4, 6),
                 (3.5, 5, 7.5, 10.01)]
    doors = [(12.8, 14, 3.99, 6.01), (11.5, 12.7, 3.99, 6.01), (10.2, 11.4, 3.99, 6.01), (8.9, 10.1, 3.99, 6.01)]
    keys = [(1, 2, 1, 2), (1, 2, 8, 9), (6, 7, 8, 9), (6, 7, 1, 2)]
    if not 1 <= num_doors <= 4:
        raise ValueError(f"`num_doors` must be 1..4 (stlpy's door puzzle has 4 doors), got {num_doors}")
    regions: dict[str, Box] = {f"obstacle{i + 1}": box for i, box in enumerate(obstacles)}
    for i in range(num_doors):
        regions[f"door{i + 1}"] = doors[i]
        regions[f"key{i + 1}"] = keys[i]
    regions["goal"] = (14.1, 14.9, 4.1, 5.9)
    keys_first = [f"(!door{i + 1} U key{i + 1})" for i in range(num_doors)]
    avoid = _conj([f"!obstacle{i + 1}" for i in range(len(obstacles))])
    return StlpyScenario(
        name="stlpy_door_puzzle",
        title="stlpy door puzzle",
        description=(f"Pick up key i before passing door i ({num_doors} doors), avoid the walls, reach the goal "
                     "(stlpy DoorPuzzle(T = 25, N = 2), x0 = (6, 1), workspace [0,15] x [0,10], velocities "
                     "in [-2,2]^2). stlpy: &_i (!D_i U[0,T] K_i) & F[0,T] G & G[0,T](&_j !O_j) with "
                     f"maximal robustness; here: min sum |u|_1 subject to robustness >= {RHO_D}."),
        formula=f"{_conj(keys_first)} & F goal & G ({avoid})",
        regions=regions,
        x0=(6.0, 1.0),
        horizon=25,
        position_upper=(15.0, 10.0),
        velocity_limit=2.0,
        source="stlpy/benchmarks/door_puzzle.py, examples/door_puzzle.py",
    )


def stepping_stones(seed: int = 1, num_stones: int = 15) -> StlpyScenario:
    stones = stepping_stones_geometry(seed, num_stones)
    regions: dict[str, Box] = {f"stone{i + 1}": box for i, box in enumerate(stones[:-1])}
    regions["goal"] = stones[-1]
    on_stone = _disj([*regions])
    return StlpyScenario(
        name="stlpy_stepping_stones",
        title="stlpy stepping stones",
        description=(f"Stand on one of {num_stones} stones at every sample and reach the last one "
                     f"(stlpy SteppingStones({num_stones}, T = 15, seed = {seed}), x0 = (2, 1.3); geometry from "
                     "stlpy's seeded draws). stlpy: G[0,T](|_i S_i) & F[0,T] G with maximal robustness; "
                     f"here: min sum |u|_1 subject to robustness >= {STEPPING_STONES_RHO_D} (the suite's "
                     f"{RHO_D} was proven infeasible by full for T = 15 and 20, and not decided within "
                     "the time limit for T = 25 and 30)."),
        formula=f"G ({on_stone}) & F goal",
        regions=regions,
        x0=(2.0, 1.3),
        horizon=15,
        rho_d=STEPPING_STONES_RHO_D,
        source="stlpy/benchmarks/stepping_stones.py, examples/stepping_stones.py",
    )


BUILDERS: dict[str, Callable[[], StlpyScenario]] = {
    "stlpy_reach_avoid": reach_avoid,
    "stlpy_either_or": either_or,
    "stlpy_narrow_passage": narrow_passage,
    "stlpy_multitarget": multitarget,
    "stlpy_door_puzzle": door_puzzle,
    "stlpy_stepping_stones": stepping_stones,
}


def stlpy_scenarios() -> list[StlpyScenario]:
    """The six scenarios, in :data:`SCENARIOS` order (deterministic: fixed seeds)."""
    return [BUILDERS[name]() for name in SCENARIOS]


# --- scenario files ----------------------------------------------------------

def _num(v: float) -> str:
    return repr(float(v))


def _vec(values) -> str:
    return "[" + ", ".join(_num(v) for v in values) + "]"


def render_toml(sc: StlpyScenario) -> str:
    """The scenario file of ``sc`` (the format of issue 3 part 6), byte for byte as bundled."""
    vmax, umax = sc.velocity_limit, sc.input_limit
    lines = [
        f"# {sc.title}: generated by `python -m mtlmilp.bench.stlpy_suite`; do not edit by hand.",
        f"# Source: {sc.source} (Kurtz & Lin 2022).",
        f"name = \"{sc.name}\"",
        'description = """',
        *_wrap(sc.description, 100),
        '"""',
        "dt = 1.0",
        "",
        "[system]",
        "kind = \"double_integrator\"",
        "dim = 2",
        f"x0 = {_vec([*sc.x0, 0.0, 0.0])}",
        f"state_lower = {_vec([0.0, 0.0, -vmax, -vmax])}",
        f"state_upper = {_vec([*sc.position_upper, vmax, vmax])}",
        f"input_lower = {_vec([-umax, -umax])}",
        f"input_upper = {_vec([umax, umax])}",
        "outputs = [0, 1]",
        "",
        "[workspace]",
        f"box = [{_vec([0.0, sc.position_upper[0]])}, {_vec([0.0, sc.position_upper[1]])}]",
    ]
    for rname, (x0, x1, y0, y1) in sc.regions.items():
        lines += ["", f"[regions.{rname}]", f"box = [{_vec([x0, x1])}, {_vec([y0, y1])}]"]
    lines += [
        "",
        "[spec]",
        f"formula = \"{sc.formula}\"",
        f"robustness = {_num(sc.rho_d)}",
        f"horizon = {_num(sc.horizon)}",
        "",
        "[objective]",
        f"input_weights = {_vec(sc.input_weights)}",
        "",
    ]
    return "\n".join(lines)


def _wrap(text: str, width: int) -> list[str]:
    out, line = [], ""
    for word in text.split():
        if line and len(line) + 1 + len(word) > width:
            out.append(line)
            line = word
        else:
            line = f"{line} {word}" if line else word
    return out + ([line] if line else [])


def data_dir() -> Path:
    """The folder of the bundled scenario files."""
    return Path(__file__).resolve().parent.parent / "scenarios" / "data"


def scenario_path(name: str) -> Path:
    return data_dir() / f"{name}.toml"


def write_scenario_files(folder: Path | None = None) -> list[Path]:
    """(Re)write the bundled ``stlpy_*.toml`` files from :func:`stlpy_scenarios`."""
    folder = Path(folder) if folder is not None else data_dir()
    paths = []
    for sc in stlpy_scenarios():
        path = folder / f"{sc.name}.toml"
        path.write_text(render_toml(sc), encoding="utf-8")
        paths.append(path)
    return paths


# --- the suite ----------------------------------------------------------------

#: Per-solve time limit of the suite (seconds); ``--quick``: the shorter one.
STLPY_TIME_LIMIT = 300.0
STLPY_QUICK_TIME_LIMIT = 30.0
COST_TOLERANCE = 1e-6


def stlpy_problem(name: str, horizon: int | None = None):
    """The bundled scenario ``name`` as a :class:`~mtlmilp.Problem`, optionally at another horizon (steps)."""
    from ..problem import Problem
    from ..scenarios import load_scenario

    p = load_scenario(name).problem
    if horizon is None or int(horizon) == p.horizon_steps:
        return p
    return Problem.create(p.system, p.x0, p.formula, p.regions, rho_d=p.rho_d, horizon=float(horizon) * p.dt,
                          input_weights=p.input_weights, state_weights=p.state_weights, x_ref=p.x_ref,
                          name=p.name)


def _solve_row(problem, spec, time_limit: float, repeats: int):
    """Solve ``problem`` ``repeats`` times with one method: ``(row, last result or None)``; never raises."""
    from ..solvers.api import solve

    times, firsts, res = [], [], None
    for _ in range(repeats):
        recorder, first = first_plan_recorder()
        t0 = time.perf_counter()
        try:
            res = solve(problem, spec.method, time_limit=time_limit, progress=recorder, **spec.solve_kwargs)
        except Exception as exc:  # noqa: BLE001 - a benchmark reports, it does not stop
            return {"status": f"error: {type(exc).__name__}: {exc}", "time_s": None, "time_std_s": None,
                    "time_limited": False, "cost": None, "robustness": None, "binaries": None, "nodes": None,
                    "lps": None}, None
        times.append(time.perf_counter() - t0)
        firsts.extend(first[:1])
    mean = statistics.fmean(times)
    std = statistics.stdev(times) if len(times) > 1 else 0.0
    assert res is not None  # repeats >= 1: fmean raised on no times
    status = res.status.value
    limited = time_limited(status, max(times), time_limit)
    return {"status": status, "time_s": mean, "time_std_s": std, "time_limited": limited, "cost": res.cost,
            "robustness": res.robustness, "binaries": res.counts.binaries, "nodes": res.counts.nodes,
            "lps": res.counts.lps, "gap": res.gap, "message": res.message,
            "first_plan_s": statistics.median(firsts) if len(firsts) == len(times) else None,
            "winner": portfolio_winner(res) if res.portfolio is not None else
            (res.method if spec.method == "auto" else None)}, res


def agreement(results: dict[str, dict]) -> str:
    """``same cost`` when every exact method proved the same optimum; otherwise what happened."""
    exact = {k: r for k, r in results.items() if is_exact_label(k)}
    statuses = {r["status"] for r in exact.values()}
    if statuses == {"optimal"}:
        costs = [r["cost"] for r in exact.values()]
        spread = max(costs) - min(costs)
        if spread <= COST_TOLERANCE * max(1.0, abs(min(costs))):
            return "same cost"
        return f"DIFFERENT costs (spread {spread:.2e})"
    if statuses == {"infeasible"}:
        return "all infeasible"
    if all(r["time_limited"] for r in exact.values()):
        return "all hit the time limit"
    return "/".join(f"{k} {r['status']}" for k, r in exact.items())


def solve_row_by_name(name: str, horizon: int | None, spec, time_limit: float, repeats: int):
    """:func:`_solve_row` on the bundled scenario ``name``: the task a ``--scheduler`` run sends."""
    return _solve_row(stlpy_problem(name, horizon), spec, time_limit, repeats)


def _solve_rows_on(scenarios, specs, limit, repeats, options, bar) -> dict:
    """Every (scenario, method) a task on ``options.scheduler``: ``{(name, label): (row, result)}``."""
    from ..campaign.executor import map_calls
    from ..campaign.spec import default_wall_limit

    pairs = [(sc.name, spec) for sc in scenarios for spec in specs]
    outcomes = map_calls("mtlmilp.bench.stlpy_suite:solve_row_by_name",
                         [((name, options.horizon, spec, limit, repeats), {}) for name, spec in pairs],
                         scheduler=options.scheduler, workers=options.workers,
                         wall_limit=repeats * default_wall_limit(limit),
                         on_result=lambda i, o: bar.advance(f"{pairs[i][0]} {pairs[i][1].label} {o.status}"))
    out = {}
    for (name, spec), outcome in zip(pairs, outcomes):
        if outcome.status == "ok":
            out[(name, spec.label)] = outcome.value
        else:
            out[(name, spec.label)] = ({"status": outcome.status, "time_s": None, "time_std_s": None,
                                        "time_limited": outcome.status == "wall_limit", "cost": None,
                                        "robustness": None, "binaries": None, "nodes": None, "lps": None,
                                        "message": outcome.message}, None)
    return out


def run_stlpy_suite(options, progress):
    """``mtlmilp bench stlpy``: every scenario with every method, side by side (see the module docstring)."""
    from ..report import fmt_num, fmt_time, markdown_table
    from .common import SuiteResult

    limit = options.time_limit or (STLPY_QUICK_TIME_LIMIT if options.quick else STLPY_TIME_LIMIT)
    repeats = options.repeats or 1
    specs, notes = options.specs("stlpy")
    scenarios = stlpy_scenarios()
    bar = progress(len(scenarios) * len(specs), "stlpy")
    computed = None
    if options.scheduler is not None:
        computed = _solve_rows_on(scenarios, specs, limit, repeats, options, bar)
    rows, lines, solved = [], [], {}
    for sc in scenarios:
        problem = stlpy_problem(sc.name, options.horizon)
        results, shown = {}, None
        for spec in specs:
            if computed is None:
                bar.advance(f"{sc.name} {spec.label}")
                results[spec.label], res = _solve_row(problem, spec, limit, repeats)
            else:
                results[spec.label], res = computed[(sc.name, spec.label)]
            if shown is None and res is not None and res.ok:
                shown = (spec.label, res)
        verdict = agreement(results)
        for label, r in results.items():
            rows.append({"scenario": sc.name, "horizon_steps": problem.horizon_steps, "rho_d": problem.rho_d,
                         "method": label, **r, "agreement": verdict})
            lines.append([sc.name, problem.horizon_steps, f"{problem.rho_d:g}", label,
                          fmt_time(r["time_s"], r["time_std_s"] if repeats > 1 else None,
                                   limited=r["time_limited"], limit=limit),
                          fmt_num(r.get("first_plan_s"), ".2f"),
                          r["status"] + (f" ({r['winner']} won)" if r.get("winner") else ""),
                          fmt_num(r["cost"]), fmt_num(r["robustness"], ".3f"),
                          "—" if r["binaries"] is None else r["binaries"],
                          "—" if r["nodes"] is None else r["nodes"], verdict])
        solved[sc.name] = (problem, shown)
    bar.close()
    header = ["scenario", "N", "rho_d", "method", "time (s)", "1st plan (s)", "status", "cost J", "robustness",
              "binaries",
              "nodes", "bnb vs full"]
    notes = [
        "Scenarios: stlpy's benchmarks (Kurtz & Lin 2022) from their published geometry, bundled as "
        "`scenarios/data/stlpy_*.toml`; dt = 1, u in [-0.5,0.5]^2, positions in [0,10]^2, velocities in "
        "[-1,1]^2 (door puzzle: [0,15]x[0,10], [-2,2]^2).",
        "Objective: stlpy maximises robustness (plus a quadratic cost); we solve min sum_k |u_k|_1 subject to "
        "robustness >= rho_d, so bnb and full must reach the same optimum J.",
        f"time: wall seconds per solve ({'mean ± std of ' + str(repeats) if repeats > 1 else 'one run'}); "
        f">{limit:g} = stopped by the per-solve time limit.",
        *notes,
    ]
    return SuiteResult(
        name="stlpy", title="stlpy benchmark scenarios" + (" (quick)" if options.quick else ""),
        markdown=markdown_table(header, lines), rows=rows,
        settings={"time limit per solve (s)": f"{limit:g}", "repeats": repeats,
                  "horizon": "scenario default" if options.horizon is None else f"{options.horizon} steps",
                  "methods": ", ".join(s.label for s in specs), **options.executor_setting()},
        notes=notes, figures={"stlpy_trajectories.png": trajectory_figure(solved)},
    )


def trajectory_figure(solved):
    """One panel per scenario: regions and the trajectory of the first method with a verified solution."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(solved)
    cols = 3
    rows = -(-n // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(5 * cols, 4.6 * rows), squeeze=False)
    for ax, (name, (problem, shown)) in zip(axes.flat, solved.items()):
        _plot_one(ax, name, problem, shown)
    for ax in list(axes.flat)[n:]:
        ax.set_visible(False)
    fig.tight_layout()
    return fig


def _plot_one(ax, name, problem, shown) -> None:
    from ..plotting.trajectory import plot_scenario
    from ..scenarios import load_scenario

    ws = load_scenario(name).workspace
    if shown is None:
        plot_scenario(None, problem, ax=ax, workspace=ws, title=f"{name}: no solution")
        return
    label, res = shown
    plot_scenario(res, problem, ax=ax, workspace=ws,
                  title=f"{name} ({label}, J = {res.cost:.4g}, rho = {res.robustness:.3g})")


if __name__ == "__main__":  # pragma: no cover - maintenance entry point
    for p in write_scenario_files():
        print(p)
