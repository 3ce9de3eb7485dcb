"""What one case does, in whichever process runs it: build its scenario, run its job, measure.

:func:`run_case` is the task body of every executor (serial or Dask); it runs inside the case runner's
child process (:mod:`mtlmilp.campaign.guard`), so a hanging solver can be killed without touching the
worker.  It returns the measured columns only; the case's parameters are added by whoever records it.
"""

from __future__ import annotations

import json
import time
from collections import OrderedDict
from typing import Any, Mapping

from .spec import apply_overrides
from .worlds import NoWorldError, WorldSpec, build_world

__all__ = ["run_case", "MEASURED_COLUMNS"]

#: The columns a case's job fills (empty where they do not apply: counts for rhc, steps for solve).
MEASURED_COLUMNS = (
    "status", "success", "cost", "robustness", "robustness_continuous", "method_used", "job_s", "world_s", "world_draws",
    "encode_s", "solve_s", "total_s", "binaries", "rows", "columns", "iterations", "nodes", "lps",
    "steps_planned", "steps_kept", "steps_fallback", "steps_infeasible", "steps_error", "over_budget",
    "step_median_s", "step_p95_s", "step_max_s", "step_cpu_median_s", "step_cpu_p95_s", "step_cpu_max_s",
    "steps_robust", "message",
)

#: Worlds drawn in this process, by (scenario without [solver], world settings, seed, limit): the cases of one
#: seed that differ only in the method share a world, and drawing it costs solves.
_WORLD_CACHE: "OrderedDict[str, Any]" = OrderedDict()
_WORLD_CACHE_SIZE = 16


def run_case(*, job: str, base: Mapping[str, Any], base_source: str, overrides, rhc_options: Mapping[str, Any],
             world: Mapping[str, Any] | None, seed: int | None, time_limit: float) -> dict[str, Any]:
    """Run one case; returns :data:`MEASURED_COLUMNS` (a job error is raised, and recorded by the caller)."""
    from ..scenarios import parse_scenario

    raw = apply_overrides(base, [tuple(o) for o in overrides])
    out: dict[str, Any] = {}
    if world is not None:
        try:
            drawn = _world(raw, world, seed, time_limit)
        except NoWorldError as exc:
            return {"status": "no_world", "success": False, "message": str(exc)}
        # the cached world may come from a case with another [solver] table: this case's own applies
        raw = {**{k: v for k, v in drawn.raw.items() if k != "solver"},
               **({"solver": raw["solver"]} if "solver" in raw else {})}
        out.update(world_s=drawn.seconds, world_draws=drawn.draws)
    scenario = parse_scenario(raw, source=f"{base_source} (case)")
    if job == "solve":
        out.update(_solve(scenario, time_limit))
    else:
        out.update(_rhc(scenario, rhc_options, time_limit))
    return out


def _world(raw, world, seed, time_limit):
    key = json.dumps([{k: v for k, v in raw.items() if k != "solver"}, world, seed, time_limit],
                     sort_keys=True, default=str)
    if key in _WORLD_CACHE:
        _WORLD_CACHE.move_to_end(key)
        drawn = _WORLD_CACHE[key]
        if isinstance(drawn, NoWorldError):
            raise drawn
        return drawn
    try:
        drawn = build_world(raw, WorldSpec.from_definition(world, seed), seed, time_limit)
    except NoWorldError as exc:
        drawn = exc  # remembered too: the seed's other cases need not redraw to find out
    _WORLD_CACHE[key] = drawn
    while len(_WORLD_CACHE) > _WORLD_CACHE_SIZE:
        _WORLD_CACHE.popitem(last=False)
    if isinstance(drawn, NoWorldError):
        raise drawn
    return drawn


def _value(status) -> str:
    return str(getattr(status, "value", status))


def _solve(scenario, time_limit: float) -> dict[str, Any]:
    from ..solvers.api import solve

    d = scenario.solver
    t0 = time.perf_counter()
    # auto runs sequentially here: the campaign already runs one case per worker core
    extra = {"parallel": False} if d.method == "auto" else {}
    r = solve(scenario.problem, d.method, encoding=d.encoding, solver=d.solver, time_limit=time_limit, threads=1,
              **extra)
    wall = time.perf_counter() - t0
    n = r.counts
    return {
        "status": _value(r.status), "success": bool(r.ok), "cost": r.cost, "robustness": r.robustness,
        "robustness_continuous": getattr(r, "robustness_continuous", None), "method_used": r.method, "job_s": wall, "encode_s": r.timings.encode_s, "solve_s": r.timings.solve_s,
        "total_s": r.timings.total_s, "binaries": n.binaries, "rows": n.rows, "columns": n.columns,
        "iterations": n.iterations, "nodes": n.nodes, "lps": n.lps, "message": r.message,
    }


def _disturbed(scenario, plant, mode: str, seed: int, solver: str, time_limit: float):
    """``plant`` pushed by the scenario's ``[disturbance]`` (uniform draws of ``seed``, or the worst sequence of
    the scenario's first robust policy), as ``mtlmilp rhc --disturbance`` does."""
    from dataclasses import replace

    from ..control.plants import DisturbedPlant
    from ..errors import SpecError
    from ..solvers.api import solve

    problem = scenario.problem
    if problem.disturbance is None:
        raise SpecError("`disturbance`/`disturbance_seed` need a [disturbance] table in the scenario")
    sequence = None
    if mode == "worst":
        res = solve(replace(problem, robust=True), "full", solver=solver, time_limit=time_limit)
        if res.robust is None:
            raise SpecError(f"disturbance = worst: the robust solve found no policy to attack ({res.status.value})")
        sequence = res.robust.worst_disturbance
    return DisturbedPlant(plant, problem.disturbance, seed=seed, sequence=sequence)


def _rhc(scenario, options: Mapping[str, Any], time_limit: float) -> dict[str, Any]:
    from ..control import controller_for_scenario
    from ..result import problem_cost

    d = scenario.solver
    t0 = time.perf_counter()
    controller = controller_for_scenario(
        scenario, method=None if d.method == "auto" else d.method, budget=options.get("budget"),
        plant=options.get("plant", "model"), solver=d.solver, encoding=d.encoding,
        initial_budget=time_limit)
    if "disturbance" in options or "disturbance_seed" in options:
        controller.plant = _disturbed(scenario, controller.plant, options.get("disturbance", "uniform"),
                                      int(options.get("disturbance_seed", 0)), d.solver, time_limit)
    r = controller.run()
    wall = time.perf_counter() - t0
    counts: dict[str, int] = {}
    for s in r.steps:
        counts[_value(s.status)] = counts.get(_value(s.status), 0) + 1
    lat = r.latency()
    worst = [s for s in r.steps if _value(s.status) not in ("planned", "kept")]
    return {
        "status": _value(r.status), "success": bool(r.ok), "cost": problem_cost(scenario.problem, r.x, r.u),
        "robustness": r.robustness, "robustness_continuous": getattr(r, "robustness_continuous", None),
        "method_used": r.method, "job_s": wall,
        "iterations": int(sum(s.iterations for s in r.steps)),
        **{f"steps_{k}": counts.get(k, 0) for k in ("planned", "kept", "fallback", "infeasible", "error")},
        "over_budget": int(sum(bool(s.over_budget) for s in r.steps)),
        "step_median_s": lat["median_s"], "step_p95_s": lat["p95_s"], "step_max_s": lat["max_s"],
        "step_cpu_median_s": lat.get("cpu_median_s"), "step_cpu_p95_s": lat.get("cpu_p95_s"),
        "step_cpu_max_s": lat.get("cpu_max_s"), "total_s": lat["total_s"],
        # steps whose input comes from a certified robust re-plan
        "steps_robust": int(sum(s.worst_robustness is not None for s in r.steps)),
        "message": "" if not worst else f"step {worst[0].step}: {_value(worst[0].status)} {worst[0].message}".strip(),
    }
