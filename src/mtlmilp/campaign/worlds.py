"""Seeded random worlds for campaigns: box obstacles, a goal, a start, obstacles that appear on the plan.

A campaign's ``[random_world]`` table::

    [random_world]
    seeds = 100                     # seeds 0..99, or a list of seeds
    obstacles = 2                   # boxes known from t = 0, named o1, o2, ...
    events = 1                      # boxes that appear during an rhc run, named e1, ... (job = "rhc")
    obstacle_size = [0.15, 0.35]    # side lengths, drawn uniformly per axis (default 10-25 % of the
                                    #   workspace's smallest side)
    goal_size = 0.3                 # side of the goal box (default 20 % of the smallest side)
    goal_hold = 2.5                 # seconds at the end of the horizon spent in the goal (default 10 %)
    event_time = [0.2, 0.6]         # when an event happens, as fractions of the horizon
    clearance = 0.08                # extra distance kept between boxes, start and goal (default 5 %)
    random_start = true             # a random start (at the base's velocity), else the base's x0
    random_goal = true              # a random goal, else the base's region "goal"
    max_draws = 20                  # draws per seed before the seed's case is recorded as no_world

The base scenario gives the system, ``dt``, the horizon ``T``, ``rho_d``, the
objective and the ``[workspace]`` box; a world replaces its regions, events,
start and formula with::

    G[T - hold, T] goal & G !o1 & ... & G !on & G !e1 & ...

How a world is drawn
--------------------
Everything is a pure function of the seed, the ``[random_world]`` table and
the (overridden) base scenario; draws follow each other in one random stream
of the seed.  A draw puts the goal uniformly in the workspace, the start
uniformly at least 30 % of the smallest side away from the goal, and each
obstacle uniformly, redrawing a box that comes within ``rho_d + clearance``
of the start or the goal.  The draw is kept only if the world is feasible at
``t = 0``: the reference plan (``mtlmilp.solve(method="auto")`` under the
campaign's time limit) exists.  Each event then takes a random time
``t_e`` (a multiple of ``dt`` in the ``event_time`` window) and a box (sides
drawn like an obstacle's) centred on the *current plan* ahead of the robot: on
a planned position ``y_k``, ``k > t_e / dt``, drawn uniformly among those
where the box stays farther than ``rho_d + clearance`` from the robot's own
position at ``t_e`` and from the goal.  The current plan of event ``j`` is the
reference plan with the earlier events' boxes known from the start (what an
exact controller follows when event ``j`` fires, up to ties between optima).
Finally, the world with every box known from the start must be feasible
too, so every world has a solution for a controller that knows the future:
the campaign measures how often the receding-horizon controller finds one
while learning of the boxes only as they appear.  The same seed gives every
method the same world.
"""

from __future__ import annotations

import copy
import math
import time
from dataclasses import asdict, dataclass
from typing import Any, Callable, Mapping, Sequence, cast

import numpy as np

from ..errors import CampaignError

__all__ = ["WorldSpec", "World", "parse_world", "build_world", "NoWorldError"]

_KEYS = ("seeds", "obstacles", "events", "obstacle_size", "goal_size", "goal_hold", "event_time",
         "clearance", "random_start", "random_goal", "max_draws")

#: Attempts at placing one event box (or one obstacle box) before the whole draw is discarded.
PLACEMENT_TRIES = 200

#: The start is at least this share of the workspace's smallest side away from the goal box.
START_GOAL_DISTANCE = 0.3


class NoWorldError(CampaignError):
    """No draw of a seed gave a world that is feasible at t = 0 (and with every box known)."""


@dataclass(frozen=True)
class WorldSpec:
    """The validated ``[random_world]`` table; sizes are absolute (output units), ``None`` = the default."""

    seeds: Sequence[int]  # a range for ``seeds = N`` (counted without being listed), else a tuple
    obstacles: int = 2
    events: int = 0
    obstacle_size: tuple[float, float] | None = None
    goal_size: float | None = None
    goal_hold: float | None = None
    event_time: tuple[float, float] = (0.2, 0.6)
    clearance: float | None = None
    random_start: bool = True
    random_goal: bool = True
    max_draws: int = 20

    def definition(self) -> dict[str, Any]:
        """The settings as a plain dict (without the seed list): what a case id and a worker see."""
        d = asdict(self)
        d.pop("seeds")
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in d.items()}

    @classmethod
    def from_definition(cls, d: Mapping[str, Any], seed: int) -> "WorldSpec":
        settings: dict[str, Any] = {k: (tuple(v) if isinstance(v, list) else v) for k, v in d.items()}
        return cls(seeds=(seed,), **settings)


@dataclass(frozen=True)
class World:
    """A drawn world: the scenario table to run, and how it was found."""

    raw: dict
    draws: int
    seconds: float
    reference_cost: float | None


def parse_world(table, scenario, job: str, fail: Callable[[str, str], Exception], overridden=()) -> WorldSpec:
    """Check a ``[random_world]`` table against the base scenario (``fail(key, message)`` makes the error)."""
    if not isinstance(table, Mapping):
        raise fail("random_world", "must be a table")
    unknown = [k for k in table if k not in _KEYS]
    if unknown:
        raise fail(f"random_world.{unknown[0]}", f"unknown key (allowed: {', '.join(_KEYS)})")

    def key(k):
        return f"random_world.{k}"

    def integer(k, default, minimum):
        v = table.get(k, default)
        if isinstance(v, bool) or not isinstance(v, int) or v < minimum:
            raise fail(key(k), f"must be an integer >= {minimum}, got {v!r}")
        return v

    def positive(k, v):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
            raise fail(key(k), f"must be a positive number, got {v!r}")
        return float(v)

    def pair(k, default, *, fraction=False):
        v = table.get(k, default)
        if v is None:
            return None
        if not isinstance(v, list) or len(v) != 2:
            raise fail(key(k), f"must be [low, high], got {v!r}")
        lo, hi = (positive(k, x) if not fraction or x != 0 else 0.0 for x in v)
        if lo > hi:
            raise fail(key(k), f"low {lo:g} is above high {hi:g}")
        if fraction and hi > 1:
            raise fail(key(k), f"fractions of the horizon must be at most 1, got {hi:g}")
        return (lo, hi)

    def flag(k, default):
        v = table.get(k, default)
        if not isinstance(v, bool):
            raise fail(key(k), f"must be true or false, got {v!r}")
        return v

    seeds = table.get("seeds")
    if seeds is None:
        raise fail(key("seeds"), "is missing (a count, or a list of seeds)")
    if isinstance(seeds, int) and not isinstance(seeds, bool):
        if seeds < 1:
            raise fail(key("seeds"), f"must be at least 1, got {seeds}")
        seeds = range(seeds)  # not a tuple: a huge count is refused by its length, never listed
    elif isinstance(seeds, list) and seeds and all(isinstance(s, int) and not isinstance(s, bool) and s >= 0
                                                   for s in seeds):
        seen: set[int] = set()
        for s in seeds:
            if s in seen:
                raise fail(key("seeds"), f"lists seed {s} twice (its cases would share one id)")
            seen.add(s)
        seeds = tuple(seeds)
    else:
        raise fail(key("seeds"), f"must be a count or a non-empty list of non-negative integers, got {seeds!r}")

    spec = WorldSpec(
        seeds=seeds,
        obstacles=integer("obstacles", 2, 0),
        events=integer("events", 0, 0),
        obstacle_size=pair("obstacle_size", None),
        goal_size=positive("goal_size", table["goal_size"]) if "goal_size" in table else None,
        goal_hold=positive("goal_hold", table["goal_hold"]) if "goal_hold" in table else None,
        event_time=pair("event_time", [0.2, 0.6], fraction=True),
        clearance=(None if "clearance" not in table else
                   0.0 if table["clearance"] == 0 else positive("clearance", table["clearance"])),
        random_start=flag("random_start", True),
        random_goal=flag("random_goal", True),
        max_draws=integer("max_draws", 20, 1),
    )
    if spec.events and job != "rhc":
        raise fail(key("events"), 'obstacles that appear during a run need job = "rhc"')
    for path in overridden:
        clash = (path == "spec.formula" or path.startswith("regions") or path.startswith("events")
                 or (path == "system.x0" and spec.random_start))
        if clash:
            raise fail(key(""), f"draws what grid key `{path}` sets (regions, events, formula"
                                f"{', start' if spec.random_start else ''})")
    if scenario.workspace is None:
        raise fail("base", f"{scenario.source} has no [workspace] box: a random world draws its boxes in it")
    if not spec.random_goal and "goal" not in scenario.problem.regions:
        raise fail(key("random_goal"), f"is false, but {scenario.source} has no region named 'goal'")
    if spec.random_start:
        try:
            _output_states(scenario.problem.system)
        except CampaignError as exc:
            raise fail(key("random_start"), str(exc)) from None
    lo, hi = scenario.workspace
    T = scenario.problem.horizon_steps * scenario.problem.dt
    sizes = _sizes(spec, np.asarray(lo, float), np.asarray(hi, float), T)
    if sizes["goal_size"] <= 2 * scenario.problem.rho_d:
        raise fail(key("goal_size"), f"{sizes['goal_size']:g} leaves no room in the goal for rho_d = "
                                     f"{scenario.problem.rho_d:g} on both sides")
    if sizes["goal_hold"] >= T:
        raise fail(key("goal_hold"), f"{sizes['goal_hold']:g} s is not shorter than the horizon ({T:g} s)")
    return spec


def _output_states(system) -> list[int]:
    """The state index behind each output (the outputs must be a selection of state components)."""
    C = np.asarray(system.C, dtype=float)
    idx = []
    for row in C:
        nz = np.flatnonzero(row)
        if len(nz) != 1 or row[nz[0]] != 1.0:
            raise CampaignError("a random start needs outputs that are state components (rows of C with one 1)")
        idx.append(int(nz[0]))
    return idx


def _sizes(spec: WorldSpec, lo, hi, T: float) -> dict[str, Any]:
    side = float(np.min(hi - lo))
    return {
        "obstacle_size": spec.obstacle_size or (0.10 * side, 0.25 * side),
        "goal_size": spec.goal_size or 0.2 * side,
        "goal_hold": spec.goal_hold or round(0.1 * T, 9),
        "clearance": 0.05 * side if spec.clearance is None else spec.clearance,
        "side": side,
    }


def _box_gap(a_lo, a_hi, b_lo, b_hi) -> float:
    """Chebyshev distance between two boxes (0 when they touch or overlap)."""
    return float(np.max(np.maximum(0.0, np.maximum(a_lo - b_hi, b_lo - a_hi))))


def _point_gap(p, lo, hi) -> float:
    return _box_gap(p, p, lo, hi)


def build_world(raw: Mapping[str, Any], spec: WorldSpec, seed: int, time_limit: float | None = None) -> World:
    """Draw the world of ``seed`` on the scenario table ``raw`` (the base with the case's overrides).

    Raises
    ------
    NoWorldError
        No draw among ``spec.max_draws`` passed the feasibility checks.
    """
    from ..scenarios import parse_scenario
    from ..solvers.api import solve

    t0 = time.perf_counter()
    base = parse_scenario(raw, source="")
    P = base.problem
    dt, N, rho = P.dt, P.horizon_steps, P.rho_d
    T = N * dt
    # the campaign's loader refused a base without a [workspace] box
    lo, hi = (np.asarray(v, dtype=float) for v in cast(tuple, base.workspace))
    sz = _sizes(spec, lo, hi, T)
    gap = rho + sz["clearance"]
    rng = np.random.default_rng([seed, 18])
    x0_base = np.asarray(P.x0, dtype=float)
    out_idx = _output_states(P.system) if spec.random_start else None
    goal_region = None if spec.random_goal else P.regions["goal"]

    def reference(boxes, start_x0, goal, events=()):
        world = _world_raw(raw, start_x0, goal, boxes, events, T, sz["goal_hold"])
        sc = parse_scenario(world, source="")
        # sequential and single-threaded: a world must not depend on which entrant of a portfolio won a tie
        # between optima, and a case has one core
        return sc, solve(sc.problem, "auto", time_limit=time_limit, parallel=False, threads=1)

    for draw in range(1, spec.max_draws + 1):
        # goal
        if goal_region is None:
            g = sz["goal_size"]
            g_lo = rng.uniform(lo, hi - g)
            goal: tuple[np.ndarray, ...] = (g_lo, g_lo + g)
        else:
            goal = tuple(np.asarray(v, dtype=float) for v in goal_region.bounding_box())
        # start
        if out_idx is not None:
            margin = sz["clearance"]
            for _ in range(PLACEMENT_TRIES):
                p0 = rng.uniform(lo + margin, hi - margin)
                if _point_gap(p0, *goal) >= START_GOAL_DISTANCE * sz["side"]:
                    break
            else:
                continue
            x0 = x0_base.copy()
            x0[out_idx] = p0
        else:
            x0 = x0_base
            p0 = np.asarray(P.outputs(x0[None, :])[0])
        # obstacles known from the start
        boxes = {}
        for i in range(spec.obstacles):
            box = _free_box(rng, lo, hi, sz["obstacle_size"], lambda b_lo, b_hi: (
                _point_gap(p0, b_lo, b_hi) > gap and _box_gap(b_lo, b_hi, *goal) > gap))
            if box is None:
                break
            boxes[f"o{i + 1}"] = box
        if len(boxes) < spec.obstacles:
            continue
        _, plan = reference(boxes, x0, goal)
        if not plan.ok:
            continue
        events = []
        known = dict(boxes)
        for j in range(spec.events):
            ev = _event_on_plan(rng, plan, spec, sz, lo, hi, goal, gap, dt, N)
            if ev is None:
                break
            events.append((f"e{j + 1}", *ev))
            known[f"e{j + 1}"] = ev[1:]
            if j + 1 < spec.events:  # the next event lands on the plan that knows this box
                _, plan = reference(known, x0, goal)
                if not plan.ok:
                    break
        if len(events) < spec.events:
            continue
        if events:
            _, clairvoyant = reference(known, x0, goal)
            if not clairvoyant.ok:
                continue
        world = _world_raw(raw, x0, goal, boxes, events, T, sz["goal_hold"])
        return World(raw=world, draws=draw, seconds=time.perf_counter() - t0,
                     reference_cost=None if plan.cost is None else float(plan.cost))
    raise NoWorldError(f"seed {seed}: none of {spec.max_draws} draws gave a feasible world")


def _free_box(rng, lo, hi, size_range, ok):
    for _ in range(PLACEMENT_TRIES):
        side = rng.uniform(*size_range, size=len(lo))
        centre = rng.uniform(lo, hi)
        b_lo = np.maximum(centre - side / 2, lo)
        b_hi = np.minimum(centre + side / 2, hi)
        if ok(b_lo, b_hi):
            return b_lo, b_hi
    return None


def _event_on_plan(rng, plan, spec, sz, lo, hi, goal, gap, dt, N):
    """(time, lo, hi) of a box centred on ``plan``'s path ahead of the robot at a random event time, or None.

    The box's centre is a planned position ``y_k``, ``k > k_e``, drawn uniformly among those whose box
    stays farther than ``gap`` from the robot's position ``y_{k_e}`` and from the goal.
    """
    y = np.asarray(plan.y, dtype=float)
    k_lo = max(1, math.ceil(spec.event_time[0] * N - 1e-9))
    k_hi = min(N - 1, math.floor(spec.event_time[1] * N + 1e-9))
    if k_hi < k_lo:
        return None
    for _ in range(PLACEMENT_TRIES):
        k_e = int(rng.integers(k_lo, k_hi + 1))
        side = rng.uniform(*sz["obstacle_size"], size=len(lo))
        boxes = [(np.maximum(y[k] - side / 2, lo), np.minimum(y[k] + side / 2, hi)) for k in range(k_e + 1, N + 1)]
        ahead = [b for b in boxes if _point_gap(y[k_e], *b) > gap and _box_gap(*b, *goal) > gap]
        if ahead:
            b_lo, b_hi = ahead[int(rng.integers(len(ahead)))]
            return round(k_e * dt, 9), b_lo, b_hi
    return None


def _box(lo, hi) -> list[list[float]]:
    return [[float(a), float(b)] for a, b in zip(lo, hi)]


def _world_raw(raw, x0, goal, boxes, events, T, hold) -> dict:
    world = copy.deepcopy(dict(raw))
    world["system"] = {**world["system"], "x0": [float(v) for v in x0]}
    world["regions"] = {"goal": {"box": _box(*goal)}, **{name: {"box": _box(*b)} for name, b in boxes.items()}}
    world["events"] = [{"time": float(t), "region": name, "box": _box(b_lo, b_hi)} for name, t, b_lo, b_hi in events]
    avoid = "".join(f" & G !{name}" for name in [*boxes, *(e[0] for e in events)])
    start = round(T - hold, 9)
    world["spec"] = {**world.get("spec", {}), "formula": f"G[{start:.10g},{T:.10g}] goal{avoid}",
                     "horizon": float(T)}
    return world
