"""Scenario files: a system, regions, a formula, a required robustness and a cost, in TOML.

The layout (issue 3, part 6) is::

    name = "phi1"                     # optional, default: the file's stem
    description = "..."               # optional, free text
    dt = 0.5                          # seconds
    [system]
    kind = "double_integrator"        # | "linear" | "mld" | "thruster"
    dim = 2
    x0 = [0.5, 4.0, 0.0, 0.0]
    state_lower = [...]; state_upper = [...]; input_lower = [...]; input_upper = [...]
    outputs = [0, 1]                  # the state components the regions live in
    output_names = ["x", "y"]         # optional
    [regions.NAME]
    box = [[lo, hi], ...]             # one pair per output, or
    A = [[...], ...]; b = [...]       # an H-polytope {y : A y <= b}
    [spec]
    formula = "G !unsafe & G[8.5,10] goal"
    robustness = 0.5                  # rho_d (margin semantics)
    horizon = 10.0                    # seconds; optional when every operator is bounded
    continuous_time = false           # true: rho_d between samples too (mtlmilp.continuous)
    robust = false                    # true: a policy for every disturbance of [disturbance]
    policy = "affine"                 # or "open-loop" (robust synthesis's policy class)
    [disturbance]                     # x_{k+1} = A x_k + B u_k + E w_k, lower <= w_k <= upper
    matrix = [[0, 0], [0, 0], [1, 0], [0, 1]]   # E (n x q)
    lower = [-0.1, -0.1]; upper = [0.1, 0.1]
    [objective]
    kind = "l1"                       # or "quadratic" or "max_robustness" (mtlmilp.objective)
    input_weights = [1.0, 1.0]        # R of J = sum_k ||diag(R) u_k||_1 (quadratic: u_k' R u_k)
    state_weights = [...]; x_ref = [...]   # optional tracking term
    penalty = "l1"                    # max_robustness only, optional: subtract this cost
    rho_max = 2.0                     # max_robustness only, optional: cap the robustness
    [solver]                          # defaults for `mtlmilp solve`
    method = "auto"; encoding = "boolean"; solver = "highs"; time_limit = 60.0
    [workspace]
    box = [[lo, hi], ...]             # the plotted area (output space)
    [[events]]                        # receding horizon: a region appears, moves or goes
    time = 7.5                        # seconds, a multiple of dt
    region = "unsafe2"
    box = [[0.0, 1.0], [0.0, 1.0]]    # or A/b, or remove = true

Teams
-----
``[[agents]]`` entries (``name``, ``x0``, optional ``[agents.system]`` and ``formula``) make the
scenario a team (:mod:`mtlmilp.team`): ``[system]`` is then the model of every agent without its own
(and has no ``x0``), ``[spec] separation = d`` keeps every pair ``d`` apart (infinity norm), the
optional ``[spec] formula`` names each agent's atoms qualified (``a.east``), ``[regions]`` and
``[workspace]`` live in one agent's output space, and an ``[[events]]`` entry changes its region for
every agent (one event per agent on its lifted region ``agent.region``).  ``objective.input_weights``
may be one agent's (repeated for every agent) or the whole team's.

System kinds
------------
``double_integrator``
    ``dim`` axes, state ``[p, v]`` (:func:`mtlmilp.systems.double_integrator`).
``linear``
    ``A``, ``B``, optional ``C`` (identity), ``continuous = true`` to discretise
    ``(A, B)`` with an exact zero-order hold at ``dt``.
``mld``
    The Bemporad--Morari matrices ``A, B1, B2, B3, C, D1, D2, D3, E1..E5`` with
    ``aux_lower``/``aux_upper`` and ``binary_inputs`` (:class:`mtlmilp.systems.MLDSystem`).
``thruster``
    :func:`mtlmilp.systems.thruster_double_integrator` (``dim``, ``max_accel``);
    its input bounds are fixed by the model (throttle in [-1, 1], switch in {0, 1}).

``outputs`` (a list of state indices) and ``C`` are alternatives; without
either, the double integrator's outputs are its positions and a linear/MLD
system's outputs are its full state.

Regions introduced by an event
------------------------------
A region that only an ``[[events]]`` entry defines may already be named in
the formula (``G !unsafe2``).  Until it appears, the problem uses a
*placeholder*: a tiny box (side 1e-3) beyond the upper corner of the known
output space, at a distance larger than the output range plus ``rho_d``, so
that ``!unsafe2`` holds everywhere with room to spare and the problem stays
buildable.  Such a region must occur only negated (unsafe); a safe region
has to be defined in ``[regions]``.  :meth:`Scenario.regions_at` applies the
events up to a time (a removed region becomes the placeholder again).

An event changes the world from its time on (docs/conventions.md, "Regions that
change over time").  Its time is a multiple of ``dt`` strictly before the horizon
(the controller's last decision is one step before it), and one region changes at
most once at a time.
"""

from __future__ import annotations

import math
import re
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Protocol, cast

import numpy as np

from ..bundled import bundled_dir, bundled_names, bundled_text
from ..errors import MtlMilpError, ScenarioError, SpecError
from ..geometry import Polytope
from ..logic import parse, polarity
from ..logic import regions as formula_regions
from ..problem import Problem, negative_rho_d_message
from ..systems.checks import check_weights, check_x0
from ..systems.disturbance import POLICIES, Disturbance

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = [
    "RegionEvent", "Scenario", "SolverDefaults", "list_scenarios", "load_scenario", "parse_scenario",
    "placeholder_polytope",
]

#: The largest magnitude a finite number in a scenario may have: beyond it, products in the MILP leave the
#: solvers' range (HiGHS treats 1e20 as infinite) and double precision leaves nothing of the solver tolerances.
MAX_MAGNITUDE = 1e12

#: Side length of a placeholder box, and how far beyond the output space it is put (relative + absolute).
PLACEHOLDER_SIDE = 1e-3

_TOP_KEYS = ("name", "description", "dt", "system", "agents", "regions", "spec", "objective", "solver", "workspace",
             "events", "disturbance")
_BOUND_KEYS = ("state_lower", "state_upper", "input_lower", "input_upper")
_SYSTEM_KEYS = {
    "double_integrator": ("kind", "dim", "x0", *_BOUND_KEYS, "outputs", "output_names"),
    "linear": ("kind", "A", "B", "C", "continuous", "x0", *_BOUND_KEYS, "outputs", "output_names"),
    "mld": ("kind", "A", "B1", "B2", "B3", "C", "D1", "D2", "D3", "E1", "E2", "E3", "E4", "E5", "x0",
            *_BOUND_KEYS, "aux_lower", "aux_upper", "binary_inputs", "outputs", "output_names"),
    "thruster": ("kind", "dim", "max_accel", "x0", "state_lower", "state_upper", "output_names"),
}
_REGION_KEYS = ("box", "A", "b")
#: A shared region's name in a team (it is qualified per agent: ``r1.NAME``).
_IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
_SPEC_KEYS = ("formula", "robustness", "horizon", "continuous_time", "separation", "robust", "policy")
_DISTURBANCE_KEYS = ("matrix", "lower", "upper")
_AGENT_KEYS = ("name", "x0", "system", "formula")
#: A team problem's argument -> its TOML key; else the first key whose words occur in the message.
_TEAM_KEYS: dict[str | None, str] = {"separation": "spec.separation", "formula": "spec.formula", "input_weights": "objective.input_weights",
              "state_weights": "objective.state_weights", "x_ref": "objective.x_ref"}
_TEAM_MESSAGE_KEYS = (("`formula`", "spec.formula"), ("horizon", "spec.horizon"), ("objective", "objective"),
                      ("rho_max", "objective"), ("penalty", "objective"), ("region '", "regions"),
                      ("bound of", "spec.formula"), ("unknown output", "spec.formula"))
_OBJECTIVE_KEYS = ("kind", "input_weights", "state_weights", "x_ref", "penalty", "rho_max")
#: Problem argument -> the TOML key it comes from (for errors of Problem's validator).
_PROBLEM_KEYS: dict[str | None, str] = {"x0": "system.x0", "input_weights": "objective.input_weights",
                 "state_weights": "objective.state_weights", "x_ref": "objective.x_ref"}
_SOLVER_KEYS = ("method", "encoding", "solver", "time_limit")
_WORKSPACE_KEYS = ("box",)
_EVENT_KEYS = ("time", "region", "box", "A", "b", "remove")



class _ArgumentError(Protocol):
    """What :func:`~mtlmilp.systems.checks.argument_error` sets on the error it builds."""

    argument: str
    index: int | None
    detail: str


@dataclass(frozen=True)
class RegionEvent:
    """At ``time`` seconds (``step = time / dt``) region ``region`` becomes ``polytope``; ``None`` removes it."""

    time: float
    step: int
    region: str
    polytope: Polytope | None

    def __post_init__(self) -> None:
        # checked where an event is made: a NaN time would sort anywhere and block the events after it
        if isinstance(self.time, bool) or not isinstance(self.time, (int, float, np.integer, np.floating)) \
                or not math.isfinite(self.time) or self.time < 0:
            raise ScenarioError(f"an event's time must be finite, non-negative seconds, got {self.time!r:.40}")
        if isinstance(self.step, bool) or not isinstance(self.step, (int, np.integer)) or self.step < 0:
            raise ScenarioError(f"an event's step must be a non-negative integer, got {self.step!r:.40}")
        if not isinstance(self.region, str) or not self.region:
            raise ScenarioError(f"an event's region must be a non-empty name, got {self.region!r:.40}")
        if self.polytope is not None and not isinstance(self.polytope, Polytope):
            raise ScenarioError(f"the event of region '{self.region}' needs a Polytope or None (removal), "
                                f"got {type(self.polytope).__name__}")


@dataclass(frozen=True)
class SolverDefaults:
    """The ``[solver]`` table: what ``mtlmilp solve`` uses unless told otherwise."""

    method: str = "auto"
    encoding: str = "boolean"
    solver: str = "highs"
    time_limit: float | None = None


@dataclass(frozen=True)
class Scenario:
    """A validated scenario.

    Attributes
    ----------
    name, description : str
    problem : Problem
        The problem at time 0 (event regions not yet present are placeholders).
    events : tuple of RegionEvent
        Sorted by time.
    workspace : (lo, hi) arrays of shape (p,), or None
        The plotted part of the output space.
    solver : SolverDefaults
    placeholders : dict of str to Polytope
        The placeholder of every region that an event introduces.
    source : str
        Where it was read from (a path, ``bundled:NAME`` or ``<dict>``).
    raw : dict
        The parsed TOML, as read.
    """

    name: str
    problem: Problem
    events: tuple[RegionEvent, ...] = ()
    workspace: tuple[np.ndarray, np.ndarray] | None = None
    solver: SolverDefaults = field(default_factory=SolverDefaults)
    placeholders: Mapping[str, Polytope] = field(default_factory=dict)
    source: str = "<dict>"
    raw: Mapping[str, Any] = field(default_factory=dict, repr=False)
    description: str = ""

    @property
    def unused_regions(self) -> tuple[str, ...]:
        """The names under ``[regions]`` that no formula reads (a typo in the formula, or a forgotten
        requirement): the solve ignores them, so the command line warns about each."""
        named = formula_regions(self.problem.formula)
        declared = self.raw.get("regions", {}) if isinstance(self.raw, Mapping) else {}
        # a team's shared region R is read as its lifted copies 'agent.R'
        return tuple(sorted(name for name in declared
                            if name not in named and not any(n.endswith("." + name) for n in named)))

    def regions_at(self, time: float) -> dict[str, Polytope]:
        """The regions after every event with ``event.time <= time`` (removed ones are placeholders again)."""
        regions = dict(self.problem.regions)
        for ev in self.events:
            if ev.time <= time + 1e-9:
                if ev.polytope is None:
                    regions[ev.region] = self.placeholders.get(ev.region) or _far_box(self, ev.region)
                else:
                    regions[ev.region] = ev.polytope.renamed(ev.region)
        return regions


def _far_box(scenario: Scenario, name: str) -> Polytope:
    lo, hi = _output_extent(scenario.problem.system, scenario.workspace, scenario.problem.regions.values(),
                            scenario.problem.outputs(scenario.problem.x0[None, :])[0])
    return placeholder_polytope(lo, hi, scenario.problem.rho_d, name)


# --- public entry points -----------------------------------------------------------------------

def _bundled_dir():
    return bundled_dir("mtlmilp.scenarios")


def list_scenarios() -> list[str]:
    """Names of the bundled scenarios (``load_scenario(name)`` loads one)."""
    return bundled_names("mtlmilp.scenarios")


def scenario_text(name: str) -> str:
    """The TOML text of the bundled scenario ``name`` (``mtlmilp show NAME``), to start a scenario of one's own.

    Raises
    ------
    ScenarioError
        If no bundled scenario has that name (the message lists them).
    """
    return bundled_text("mtlmilp.scenarios", name, "scenario", ScenarioError)


def load_scenario(path_or_name: str | Path) -> Scenario:
    """Read and validate a scenario from a TOML file, or a bundled one by name (``"phi1"``).

    Parameters
    ----------
    path_or_name : str or pathlib.Path
        A TOML file, or the name of a bundled scenario (:func:`list_scenarios`).

    Raises
    ------
    ScenarioError
        If the file does not exist (and no bundled scenario has that name), is not
        valid TOML, or does not describe a valid problem; the message names the key path.
    """
    if not str(path_or_name).strip():
        raise ScenarioError("the scenario name is empty")
    path = Path(path_or_name)
    if path.exists() and not path.is_file():
        raise ScenarioError(f"'{path}' is not a file")
    if path.is_file():
        try:
            text, source = path.read_text(encoding="utf-8"), str(path)
        except UnicodeDecodeError as exc:
            raise ScenarioError(f"{path}: not a UTF-8 text file (byte {exc.start}: {exc.reason})") from None
    else:
        name = str(path_or_name)
        stem = name[:-5] if name.endswith(".toml") else name
        candidate = _bundled_dir().joinpath(f"{stem}.toml")
        if "/" in name or "\\" in name or not candidate.is_file():
            bundled = ", ".join(list_scenarios()) or "none"
            raise ScenarioError(f"no scenario file '{name}', and no bundled scenario of that name (bundled: {bundled})")
        text, source = candidate.read_text(encoding="utf-8"), f"bundled:{stem}"
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{source}: not valid TOML: {exc}") from None
    default_name = path.stem if not source.startswith("bundled:") else source.split(":", 1)[1]
    return parse_scenario(data, source=source, default_name=default_name)


def parse_scenario(data: Mapping[str, Any], source: str = "<dict>", default_name: str = "") -> Scenario:
    """Validate a scenario given as a dict (the parsed TOML); see the module docstring for the layout."""
    try:
        return _Parser(data, source).scenario(default_name)
    except ScenarioError:
        raise
    except MtlMilpError as exc:  # a check of Problem/systems/geometry that the parser did not anticipate
        raise ScenarioError(f"{source}: {exc}") from None


def placeholder_polytope(lo, hi, rho_d: float, name: str = "") -> Polytope:
    """A tiny box beyond ``hi`` (every axis), farther from ``[lo, hi]`` than its width plus ``rho_d``.

    ``!name`` then has margin robustness above ``rho_d`` everywhere in the box ``[lo, hi]``.
    """
    lo = np.asarray(lo, dtype=float)
    hi = np.asarray(hi, dtype=float)
    span = float(np.max(hi - lo)) if lo.size else 1.0
    corner = hi + span + 1.0 + abs(float(rho_d))
    return Polytope.box(corner, corner + PLACEHOLDER_SIDE, name)


# --- the parser -------------------------------------------------------------------------------

class _Parser:
    def __init__(self, data: Mapping[str, Any], source: str):
        self.data = data
        self.source = source

    # errors and typed access
    def fail(self, path: str, message: str) -> ScenarioError:
        where = f"{self.source}: " if self.source else ""
        return ScenarioError(f"{where}{path}: {message}" if path else f"{where}{message}")

    def table(self, value, path: str, allowed) -> dict:
        if not isinstance(value, Mapping):
            raise self.fail(path, f"must be a table, got {_type(value)}")
        unknown = [k for k in value if k not in allowed]
        if unknown:
            raise self.fail(f"{path}.{unknown[0]}" if path else unknown[0],
                            f"unknown key (allowed: {', '.join(allowed)})")
        return dict(value)

    def number(self, value, path: str, *, positive=False, nonneg=False) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.fail(path, f"must be a number, got {_type(value)}")
        v = float(value)
        if not math.isfinite(v):
            raise self.fail(path, f"must be finite, got {v}")
        if abs(v) > MAX_MAGNITUDE:
            raise self.fail(path, f"{v:g} is too large (at most {MAX_MAGNITUDE:g} in magnitude)")
        if positive and v <= 0:
            raise self.fail(path, f"must be positive, got {v:g}")
        if nonneg and v < 0:
            raise self.fail(path, f"must be non-negative, got {v:g}")
        return v

    def integer(self, value, path: str, minimum: int | None = None) -> int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.fail(path, f"must be an integer, got {_type(value)}")
        if minimum is not None and value < minimum:
            raise self.fail(path, f"must be at least {minimum}, got {value}")
        return int(value)

    def string(self, value, path: str, choices=None) -> str:
        if not isinstance(value, str):
            raise self.fail(path, f"must be a string, got {_type(value)}")
        if choices is not None and value not in choices:
            raise self.fail(path, f"is {value!r}, expected one of {', '.join(choices)}")
        return value

    def vector(self, value, path: str, size: int | None = None, what: str = "", allow_inf=False) -> np.ndarray:
        if isinstance(value, (int, float)) and not isinstance(value, bool) and size is not None:
            value = [value] * size  # a scalar broadcasts
        if not isinstance(value, list) or any(isinstance(v, (list, dict, bool)) or not isinstance(v, (int, float))
                                              for v in value):
            raise self.fail(path, f"must be a list of numbers, got {_short(value)}")
        arr = np.array(value, dtype=float)
        if size is not None and arr.size != size:
            raise self.fail(path, f"has {arr.size} entries, {what or f'expected {size}'}")
        if np.any(np.isnan(arr)) or (not allow_inf and not np.all(np.isfinite(arr))):
            raise self.fail(path, "must contain finite numbers")
        big = np.flatnonzero(np.isfinite(arr) & (np.abs(arr) > MAX_MAGNITUDE))
        if big.size:
            j = int(big[0])
            raise self.fail(f"{path}[{j}]", f"= {arr[j]:g} is too large (at most {MAX_MAGNITUDE:g} in magnitude"
                                            f"{'; use inf for no bound' if allow_inf else ''})")
        return arr

    def matrix(self, value, path: str, rows: int | None = None, cols: int | None = None,
               what_rows: str = "", what_cols: str = "") -> np.ndarray:
        if not isinstance(value, list) or not value or not all(isinstance(r, list) for r in value):
            raise self.fail(path, f"must be a non-empty list of rows (a matrix), got {_short(value)}")
        width = len(value[0])
        for i, r in enumerate(value):
            if len(r) != width:
                raise self.fail(f"{path}[{i}]", f"has {len(r)} entries, row 0 has {width}")
            self.vector(r, f"{path}[{i}]")
        M = np.array(value, dtype=float)
        if rows is not None and M.shape[0] != rows:
            raise self.fail(path, f"has {M.shape[0]} rows, {what_rows or f'expected {rows}'}")
        if cols is not None and M.shape[1] != cols:
            raise self.fail(path, f"has {M.shape[1]} columns, {what_cols or f'expected {cols}'}")
        return M

    def box(self, value, path: str, dim: int) -> tuple[np.ndarray, np.ndarray]:
        if not isinstance(value, list) or not all(isinstance(r, list) for r in value):
            raise self.fail(path, f"must be a list of [lo, hi] pairs, one per output, got {_short(value)}")
        if len(value) != dim:
            raise self.fail(path, f"has {len(value)} [lo, hi] pairs, the system has {dim} outputs")
        lo, hi = np.empty(dim), np.empty(dim)
        for i, pair in enumerate(value):
            v = self.vector(pair, f"{path}[{i}]")
            if v.size != 2:
                raise self.fail(f"{path}[{i}]", f"must be a pair [lo, hi], got {len(pair)} entries")
            if v[0] > v[1]:
                raise self.fail(f"{path}[{i}]", f"is empty: lo = {v[0]:g} exceeds hi = {v[1]:g}")
            lo[i], hi[i] = v
        return lo, hi

    def polytope(self, table: Mapping, path: str, name: str, dim: int) -> Polytope:
        has_box = "box" in table
        has_h = "A" in table or "b" in table
        if has_box and has_h:
            raise self.fail(path, "give either `box` or `A` and `b`, not both")
        if has_box:
            lo, hi = self.box(table["box"], f"{path}.box", dim)
            return Polytope.box(lo, hi, name)
        if "A" not in table or "b" not in table:
            missing = "A" if "A" not in table else "b"
            raise self.fail(path, f"needs `box`, or `A` and `b` (`{missing}` is missing)")
        A = self.matrix(table["A"], f"{path}.A", cols=dim, what_cols=f"the system has {dim} outputs")
        b = self.vector(table["b"], f"{path}.b", A.shape[0], f"`A` has {A.shape[0]} rows")
        try:
            poly = Polytope(A, b, name)
        except MtlMilpError as exc:
            raise self.fail(path, str(exc)) from None
        if poly.is_empty():
            raise self.fail(path, "the polytope {y : A y <= b} is empty")
        return poly

    # sections
    def scenario(self, default_name: str) -> Scenario:
        data = self.table(self.data, "", _TOP_KEYS)
        name = self.string(data.get("name", default_name or "scenario"), "name")
        description = self.string(data.get("description", ""), "description")
        if "dt" not in data:
            raise self.fail("dt", "is missing (the sampling period in seconds)")
        dt = self.number(data["dt"], "dt", positive=True)
        if "agents" in data:
            return self.team_scenario(data, name, description, dt)
        if "system" not in data:
            raise self.fail("system", "is missing")
        system, x0 = self.system(data["system"], dt)
        p = system.n_outputs
        regions, workspace = self.regions(data, p)

        spec = self.table(data.get("spec"), "spec", _SPEC_KEYS) if "spec" in data else None
        if spec is None or "formula" not in spec:
            raise self.fail("spec.formula", "is missing")
        if "separation" in spec:
            raise self.fail("spec.separation", "needs a team: describe the agents in [[agents]] entries")
        formula = self.formula(spec["formula"], "spec.formula")
        rho_d, horizon, continuous_time = self.spec_numbers(spec)

        events = self.events(data.get("events", []), dt, p)
        event_names = {ev.region for ev in events}
        safe_names = polarity(formula)[0]
        placeholders: dict[str, Polytope] = {}
        for rname in sorted(formula_regions(formula)):
            if rname in regions:
                continue
            if rname not in event_names:
                defined = ", ".join(sorted(regions)) or "none"
                raise self.fail("spec.formula", f"unknown region '{rname}' (defined in [regions]: {defined})")
            if rname in safe_names:
                raise self.fail("spec.formula", f"region '{rname}' occurs positively but only an event defines it; "
                                "define it in [regions] (only unsafe regions may appear later)")
        y0 = x0 @ np.asarray(system.C).T
        lo, hi = _output_extent(system, workspace, regions.values(), y0,
                                [ev.polytope for ev in events if ev.polytope is not None])
        for rname in sorted(event_names - set(regions)):
            placeholders[rname] = placeholder_polytope(lo, hi, rho_d, rname)

        objective = self.table(data.get("objective", {}), "objective", _OBJECTIVE_KEYS)
        m, n = system.n_inputs, system.n_states
        weights = {}
        if "input_weights" in objective:
            weights["input_weights"] = self.weights(objective["input_weights"], "objective.input_weights", m, "inputs")
        if "state_weights" in objective:
            weights["state_weights"] = self.weights(objective["state_weights"], "objective.state_weights", n, "states")
        if "x_ref" in objective:
            weights["x_ref"] = self.vector(objective["x_ref"], "objective.x_ref", n, f"the system has {n} states")
        weights.update(self.objective(objective))

        solver = self.solver(data.get("solver", {}))
        robust = self.robust_options(spec, data.get("disturbance"), system.n_states)

        all_regions = {**regions, **{k: v for k, v in placeholders.items() if k in formula_regions(formula)}}
        try:
            problem = Problem.create(system, x0, formula, all_regions, rho_d=rho_d, horizon=horizon, name=name,
                                     continuous_time=continuous_time, **weights, **robust)
        except MtlMilpError as exc:
            key = _PROBLEM_KEYS.get(getattr(exc, "argument", None))
            if key is not None:  # one of Problem's rules, under the TOML key of its argument
                carried = cast(_ArgumentError, exc)  # it names an argument: argument_error built it
                raise self.fail(key if carried.index is None else f"{key}[{carried.index}]", carried.detail) from None
            msg = str(exc)
            path = ("objective" if "objective" in msg or "rho_max" in msg or "penalty" in msg else
                    "spec.horizon" if "horizon" in msg else
                    "spec.formula" if "bound of" in msg or "unknown output" in msg else "spec")
            raise self.fail(path, msg) from None
        last = max((ev.step for ev in events), default=0)
        if last >= problem.horizon_steps:
            # the controller's last decision is at (N - 1) dt: a change at N dt could never be acted on
            ev = max(events, key=lambda e: e.step)
            raise self.fail("events", f"the event of region '{ev.region}' at {ev.time:g} s is not before the "
                                      f"horizon ({problem.horizon_steps * dt:g} s); the controller's last "
                                      f"decision is at {(problem.horizon_steps - 1) * dt:g} s")
        return Scenario(name=name, problem=problem, events=events, workspace=workspace, solver=solver,
                        placeholders=placeholders, source=self.source, raw=self.data, description=description)

    def regions(self, data, p: int) -> tuple[dict, tuple[np.ndarray, np.ndarray] | None]:
        """``[regions]`` and ``[workspace]`` in a ``p``-dimensional output space."""
        regions = {}
        reg_table = data.get("regions", {})
        if not isinstance(reg_table, Mapping):
            raise self.fail("regions", f"must be a table of regions, got {_type(reg_table)}")
        for key, value in reg_table.items():
            path = f"regions.{key}"
            regions[key] = self.polytope(self.table(value, path, _REGION_KEYS), path, key, p)
        workspace = None
        if "workspace" in data:
            ws = self.table(data["workspace"], "workspace", _WORKSPACE_KEYS)
            if "box" not in ws:
                raise self.fail("workspace", "needs `box`")
            workspace = self.box(ws["box"], "workspace.box", p)
        return regions, workspace

    def formula(self, value, path: str):
        text = self.string(value, path)
        try:
            return parse(text)
        except SpecError as exc:  # ParseError, and the checks of intervals and comparisons
            raise self.fail(path, f"{exc} in {_short(text)}") from None

    def spec_numbers(self, spec) -> tuple[float, float | None, bool]:
        """``robustness`` (rho_d), ``horizon`` and ``continuous_time`` of ``[spec]``."""
        rho_d = self.number(spec.get("robustness", 0.0), "spec.robustness")
        if rho_d < 0:
            raise self.fail("spec.robustness", negative_rho_d_message(rho_d))
        horizon = self.number(spec["horizon"], "spec.horizon", positive=True) if "horizon" in spec else None
        continuous_time = spec.get("continuous_time", False)
        if not isinstance(continuous_time, bool):
            raise self.fail("spec.continuous_time", f"must be true or false, got {_type(continuous_time)}")
        return rho_d, horizon, continuous_time

    def robust_options(self, spec, table, n_states: int) -> dict:
        """``disturbance``, ``robust`` and ``policy`` for :meth:`Problem.create` from ``[disturbance]`` and ``[spec]``."""
        out: dict[str, Any] = {}
        robust = spec.get("robust", False)
        if not isinstance(robust, bool):
            raise self.fail("spec.robust", f"must be true or false, got {_type(robust)}")
        if "policy" in spec:
            out["policy"] = self.string(spec["policy"], "spec.policy", POLICIES)
        if table is not None:
            t = self.table(table, "disturbance", _DISTURBANCE_KEYS)
            for key in _DISTURBANCE_KEYS:
                if key not in t:
                    raise self.fail(f"disturbance.{key}", "is missing")
            E = self.matrix(t["matrix"], "disturbance.matrix", rows=n_states, what_rows=f"the system has {n_states} states")
            q = E.shape[1]
            lower = self.vector(t["lower"], "disturbance.lower", q, f"one entry per column of the matrix ({q})")
            upper = self.vector(t["upper"], "disturbance.upper", q, f"one entry per column of the matrix ({q})")
            try:
                out["disturbance"] = Disturbance(E, lower, upper)
            except MtlMilpError as exc:
                carried = cast(_ArgumentError, exc)
                key = getattr(exc, "argument", "disturbance")
                raise self.fail(key if getattr(exc, "index", None) is None else f"{key}[{carried.index}]",
                                getattr(exc, "detail", str(exc))) from None
        elif robust:
            raise self.fail("disturbance", "is missing: `[spec] robust = true` needs a [disturbance] table "
                                           "(matrix, lower, upper)")
        out["robust"] = robust
        return out

    def team_scenario(self, data, name: str, description: str, dt: float) -> Scenario:
        """A team (``[[agents]]``): one stacked problem (:mod:`mtlmilp.team`)."""
        from ..team import Agent

        template = None
        if "system" in data:
            if isinstance(data["system"], Mapping) and "x0" in data["system"]:
                raise self.fail("system.x0", "a team's initial states are the [[agents]] entries' x0; "
                                             "[system] is the model every agent without its own uses")
            template, _ = self.system(data["system"], dt, need_x0=False)
        entries = data["agents"]
        if not isinstance(entries, list) or not entries:
            raise self.fail("agents", f"must be a non-empty array of tables ([[agents]]), got {_short(entries)}")
        agents = []
        first: dict[str, int] = {}
        for i, entry in enumerate(entries):
            path = f"agents[{i}]"
            t = self.table(entry, path, _AGENT_KEYS)
            if "name" not in t:
                raise self.fail(f"{path}.name", "is missing")
            agent_name = self.string(t["name"], f"{path}.name")
            if agent_name in first:
                raise self.fail(f"{path}.name", f"= {agent_name!r} repeats the name of agents[{first[agent_name]}]")
            first[agent_name] = i
            if "x0" not in t:
                raise self.fail(f"{path}.x0", "is missing (the agent's initial state)")
            if "system" in t:
                if isinstance(t["system"], Mapping) and "x0" in t["system"]:
                    raise self.fail(f"{path}.system.x0", f"the agent's initial state is {path}.x0")
                sysm, _ = self.system(t["system"], dt, path=f"{path}.system", need_x0=False)
            elif template is None:
                raise self.fail(f"{path}.system", "is missing and there is no [system] for every agent")
            else:
                sysm = template
            x0 = self.vector(t["x0"], f"{path}.x0", sysm.n_states, f"the agent's system has {sysm.n_states} states")
            own = self.formula(t["formula"], f"{path}.formula") if "formula" in t else None
            agents.append(Agent(agent_name, x0, sysm, own))
        p = agents[0].system.n_outputs
        regions, workspace = self.regions(data, p)
        spec = self.table(data.get("spec", {}), "spec", _SPEC_KEYS)
        if "disturbance" in data or spec.get("robust", False):
            raise self.fail("disturbance" if "disturbance" in data else "spec.robust",
                            "robust synthesis of a team is not supported yet (one system only)")
        joint = self.formula(spec["formula"], "spec.formula") if "formula" in spec else None
        separation = None
        if "separation" in spec:
            separation = self.number(spec["separation"], "spec.separation", positive=True)
        rho_d, horizon, continuous_time = self.spec_numbers(spec)
        # events change a shared region for every agent: in one agent's output space here, lifted below
        events = self.events(data.get("events", []), dt, p, team=True)
        placeholders: dict[str, Polytope] = {}
        if events:
            y0s = np.array([np.asarray(a.system.C) @ np.asarray(a.x0, float) for a in agents])
            lo, hi = _output_extent(agents[0].system, workspace, regions.values(), y0s.min(axis=0),
                                    [ev.polytope for ev in events if ev.polytope is not None] +
                                    [Polytope.box(y0s.min(axis=0), y0s.max(axis=0))])
            placeholders = {ev.region: placeholder_polytope(lo, hi, rho_d, ev.region) for ev in events}
            regions = {**{k: v for k, v in placeholders.items() if k not in regions}, **regions}
        objective = self.table(data.get("objective", {}), "objective", _OBJECTIVE_KEYS)
        weights = {}
        sizes = {"input_weights": (sum(a.system.n_inputs for a in agents), agents[0].system.n_inputs, "inputs"),
                 "state_weights": (sum(a.system.n_states for a in agents), agents[0].system.n_states, "states"),
                 "x_ref": (sum(a.system.n_states for a in agents), None, "states")}
        for key, (total, one, what) in sizes.items():
            if key in objective:
                value = objective[key]
                size = one if one is not None and isinstance(value, list) and len(value) == one else total
                weights[key] = self.vector(value, f"objective.{key}", size,
                                           f"expected {total} (the team's {what})"
                                           + (f" or {one} (one agent's, for every agent)" if one else ""))
        weights.update(self.objective(objective))
        solver = self.solver(data.get("solver", {}))
        try:
            problem = Problem.multi_agent(agents, regions, joint, separation, rho_d=rho_d, horizon=horizon,
                                          name=name, continuous_time=continuous_time, **weights)
        except MtlMilpError as exc:
            argument = getattr(exc, "argument", None)
            msg = str(exc)
            if argument is not None and argument.startswith("agents["):
                carried = cast(_ArgumentError, exc)  # it names an argument: argument_error built it
                where = argument if carried.index is None else f"{argument}[{carried.index}]"
                raise self.fail(where, carried.detail) from None
            key = _TEAM_KEYS.get(argument) or next((k for w, k in _TEAM_MESSAGE_KEYS if w in msg), "spec")
            raise self.fail(key, msg) from None
        team = problem.team
        assert team is not None  # Problem.multi_agent builds a team
        only_events = {ev.region for ev in events} - set(data.get("regions", {}) or {})
        for qualified in sorted(polarity(problem.formula)[0]):
            shared = qualified.split(".", 1)[-1]
            if shared in only_events:
                raise self.fail("spec.formula" if joint is not None else "agents", f"region '{shared}' occurs "
                                "positively but only an event defines it; define it in [regions] (only unsafe "
                                "regions may appear later)")
        lifted = []
        for ev in events:  # one event per agent, on its lifted region
            polys = team.lift({ev.region: ev.polytope}) if ev.polytope is not None else \
                {f"{a}.{ev.region}": None for a in team.names}
            lifted += [RegionEvent(ev.time, ev.step, key, poly) for key, poly in polys.items()]
        last = max((ev.step for ev in events), default=0)
        if last >= problem.horizon_steps:
            ev = max(events, key=lambda e: e.step)
            raise self.fail("events", f"the event of region '{ev.region}' at {ev.time:g} s is not before the "
                                      f"horizon ({problem.horizon_steps * dt:g} s)")
        return Scenario(name=name, problem=problem, events=tuple(lifted), workspace=workspace, solver=solver,
                        placeholders=team.lift(placeholders), source=self.source, raw=self.data,
                        description=description)

    def objective(self, table) -> dict:
        """``kind``, ``penalty``, ``rho_max`` of the ``[objective]`` table as Problem.create arguments."""
        from ..objective import OBJECTIVE_KINDS, PENALTIES

        out: dict[str, Any] = {}
        kind = self.string(table.get("kind", "l1"), "objective.kind", OBJECTIVE_KINDS)
        out["objective"] = kind
        for key in ("penalty", "rho_max"):
            if key in table and kind != "max_robustness":
                raise self.fail(f"objective.{key}", f"applies to kind = \"max_robustness\" only, not {kind!r}")
        if "penalty" in table:
            out["penalty"] = self.string(table["penalty"], "objective.penalty", PENALTIES)
        if "rho_max" in table:
            out["rho_max"] = self.number(table["rho_max"], "objective.rho_max")
        return out

    def weights(self, value, path, size, what):
        w = self.vector(value, path, size, f"the system has {size} {what}")
        return self.problem_rule(check_weights, w, size, path.split(".")[-1])

    def problem_rule(self, rule, *args):
        """Apply one of :class:`Problem`'s validation rules, its error re-raised under the TOML key."""
        try:
            return rule(*args)
        except MtlMilpError as exc:
            key = _PROBLEM_KEYS.get(getattr(exc, "argument", None))
            if key is None:
                raise
            carried = cast(_ArgumentError, exc)  # it names an argument: argument_error built it
            raise self.fail(key if carried.index is None else f"{key}[{carried.index}]", carried.detail) from None

    def solver(self, value) -> SolverDefaults:
        from ..solvers.backends import BACKENDS
        from ..solvers.full import ENCODINGS
        from ..solvers.registry import method_names

        t = self.table(value, "solver", _SOLVER_KEYS)
        out = SolverDefaults()
        kw: dict[str, Any] = {}
        if "method" in t:
            kw["method"] = self.string(t["method"], "solver.method", method_names(auto=True))
        if "encoding" in t:
            kw["encoding"] = self.string(t["encoding"], "solver.encoding", ENCODINGS)
        if "solver" in t:
            kw["solver"] = self.string(t["solver"], "solver.solver", BACKENDS)
        if "time_limit" in t:
            kw["time_limit"] = self.number(t["time_limit"], "solver.time_limit", positive=True)
        return SolverDefaults(**{**out.__dict__, **kw})

    def events(self, value, dt: float, p: int, team: bool = False) -> tuple[RegionEvent, ...]:
        """``[[events]]`` sorted by time; in a team (``team``) each names a shared region, unqualified."""
        if not isinstance(value, list):
            raise self.fail("events", f"must be an array of tables ([[events]]), got {_type(value)}")
        out: list[RegionEvent] = []
        for i, item in enumerate(value):
            path = f"events[{i}]"
            t = self.table(item, path, _EVENT_KEYS)
            for key in ("time", "region"):
                if key not in t:
                    raise self.fail(f"{path}.{key}", "is missing")
            time = self.number(t["time"], f"{path}.time", nonneg=True)
            steps = time / dt
            if not math.isfinite(steps) or steps > 1e9:
                raise self.fail(f"{path}.time", f"{time:g} s is too far beyond the horizon (dt = {dt:g} s)")
            if abs(steps - round(steps)) > 1e-9 * max(1.0, steps):
                raise self.fail(f"{path}.time", f"{time:g} s is not a multiple of dt = {dt:g} s")
            region = self.string(t["region"], f"{path}.region")
            if team and not _IDENTIFIER.match(region):
                raise self.fail(f"{path}.region", f"a team's event names a shared region, an identifier (it changes "
                                                  f"every agent's copy, r1.NAME, r2.NAME, ...), got {region!r:.40}")
            remove = t.get("remove", False)
            if not isinstance(remove, bool):
                raise self.fail(f"{path}.remove", f"must be true or false, got {_type(remove)}")
            geometry = {k: t[k] for k in ("box", "A", "b") if k in t}
            if remove:
                if geometry:
                    raise self.fail(path, "`remove = true` takes no `box`/`A`/`b`")
                poly = None
            else:
                poly = self.polytope(geometry, path, region, p)
            ev = RegionEvent(time=time, step=int(round(steps)), region=region, polytope=poly)
            twin = next((j for j, o in enumerate(out) if o.region == region and o.step == ev.step), None)
            if twin is not None:
                raise self.fail(path, f"region '{region}' already changes at {time:g} s (events[{twin}]); "
                                      "two changes of one region at one time are ambiguous")
            out.append(ev)
        out.sort(key=lambda e: e.time)
        return tuple(out)

    def system(self, value, dt: float, path: str = "system", need_x0: bool = True):
        from ..systems import LinearSystem, MLDSystem, double_integrator, thruster_double_integrator

        if not isinstance(value, Mapping):
            raise self.fail(path, f"must be a table, got {_type(value)}")
        kind = self.string(value.get("kind", "double_integrator"), f"{path}.kind", tuple(_SYSTEM_KEYS))
        allowed = _SYSTEM_KEYS[kind] if need_x0 else tuple(k for k in _SYSTEM_KEYS[kind] if k != "x0")
        t = self.table(value, path, allowed)
        if need_x0 and "x0" not in t:
            raise self.fail(f"{path}.x0", "is missing (the initial state)")
        names = t.get("output_names")
        if names is not None and (not isinstance(names, list) or not all(isinstance(s, str) for s in names)):
            raise self.fail(f"{path}.output_names", f"must be a list of strings, got {_short(names)}")
        if "outputs" in t and "C" in t:
            raise self.fail(path, "give either `outputs` or `C`, not both")

        def bounds(n, m, keys=_BOUND_KEYS):
            out = {}
            for key in keys:
                if key in t:
                    size = n if key.startswith("state") else m
                    out[key] = self.vector(t[key], f"{path}.{key}", size,
                                           f"the system has {size} {'states' if key.startswith('state') else 'inputs'}",
                                           allow_inf=True)
            for a, b in (("state_lower", "state_upper"), ("input_lower", "input_upper")):
                if a in out and b in out:
                    bad = np.flatnonzero(out[a] > out[b])
                    if bad.size:
                        j = int(bad[0])
                        raise self.fail(f"{path}.{a}[{j}]", f"= {out[a][j]:g} is above {b}[{j}] = {out[b][j]:g}")
            return out

        try:
            if kind in ("double_integrator", "thruster"):
                dim = self.integer(t.get("dim", 2), f"{path}.dim", minimum=1)
                n, m = 2 * dim, (dim if kind == "double_integrator" else 2 * dim)
                b = bounds(n, m, _BOUND_KEYS if kind == "double_integrator" else _BOUND_KEYS[:2])
                sl = b.get("state_lower", np.full(n, -np.inf))
                su = b.get("state_upper", np.full(n, np.inf))
                if kind == "double_integrator":
                    ub = (b.get("input_lower", np.full(m, -np.inf)), b.get("input_upper", np.full(m, np.inf)))
                    system: LinearSystem | MLDSystem = double_integrator(dim, dt, position_bounds=(sl[:dim], su[:dim]),
                                               velocity_bounds=(sl[dim:], su[dim:]), input_bounds=ub)
                else:
                    accel = self.number(t.get("max_accel", 1.0), f"{path}.max_accel", positive=True)
                    system = thruster_double_integrator(dim, dt, max_accel=accel, position_bounds=(sl[:dim], su[:dim]),
                                                        velocity_bounds=(sl[dim:], su[dim:]))
                if "outputs" in t or names is not None:
                    C: np.ndarray | None = self.selector(t, n, path) if "outputs" in t else np.asarray(system.C)
                    system = _with_outputs(system, C, names)
            elif kind == "linear":
                for key in ("A", "B"):
                    if key not in t:
                        raise self.fail(f"{path}.{key}", "is missing")
                A = self.matrix(t["A"], f"{path}.A")
                if A.shape[0] != A.shape[1]:
                    raise self.fail(f"{path}.A", f"must be square, got {A.shape[0]} x {A.shape[1]}")
                n = A.shape[0]
                B = self.matrix(t["B"], f"{path}.B", rows=n, what_rows=f"`A` has {n}")
                C = (self.matrix(t["C"], f"{path}.C", cols=n, what_cols=f"the system has {n} states") if "C" in t
                     else self.selector(t, n, path) if "outputs" in t else None)
                continuous = t.get("continuous", False)
                if not isinstance(continuous, bool):
                    raise self.fail(f"{path}.continuous", f"must be true or false, got {_type(continuous)}")
                kw: dict[str, Any] = dict(bounds(n, B.shape[1]), output_names=names)
                system = (LinearSystem.from_continuous(A, B, C, dt, **kw) if continuous
                          else LinearSystem(A, B, C, dt, **kw))
            else:  # mld
                for key in ("A", "B1"):
                    if key not in t:
                        raise self.fail(f"{path}.{key}", "is missing")
                A = self.matrix(t["A"], f"{path}.A")
                n = A.shape[0]
                mats = {k: self.matrix(t[k], f"{path}.{k}") for k in
                        ("B1", "B2", "B3", "C", "D1", "D2", "D3", "E1", "E2", "E3", "E4") if k in t}
                if "outputs" in t:
                    mats["C"] = self.selector(t, n, path)
                if "E5" in t:
                    mats["E5"] = self.vector(t["E5"], f"{path}.E5")
                m = mats["B1"].shape[1]
                kw = bounds(n, m)
                for key in ("aux_lower", "aux_upper"):
                    if key in t:
                        kw[key] = self.vector(t[key], f"{path}.{key}", allow_inf=True)
                if "binary_inputs" in t:
                    bi = t["binary_inputs"]
                    if not isinstance(bi, list) or not all(isinstance(v, bool) for v in bi):
                        raise self.fail(f"{path}.binary_inputs", f"must be a list of true/false, got {_short(bi)}")
                    kw["binary_inputs"] = np.array(bi, dtype=bool)
                system = MLDSystem(A=A, dt=dt, output_names=names, **mats, **kw)  # type: ignore[arg-type]  # a sequence, made a tuple by as_names
        except ScenarioError:
            raise
        except MtlMilpError as exc:
            raise self.fail(path, str(exc)) from None

        if not need_x0:
            return system, None
        n = system.n_states
        x0 = self.vector(t["x0"], f"{path}.x0", n, f"the system has {n} states")
        return system, self.problem_rule(check_x0, system, x0)

    def selector(self, t, n: int, path: str = "system") -> np.ndarray:
        idx = t["outputs"]
        if not isinstance(idx, list) or not idx or not all(isinstance(i, int) and not isinstance(i, bool) for i in idx):
            raise self.fail(f"{path}.outputs", f"must be a non-empty list of state indices, got {_short(idx)}")
        bad = [i for i in idx if not 0 <= i < n]
        if bad:
            raise self.fail(f"{path}.outputs", f"index {bad[0]} is not a state index (the system has {n} states)")
        if len(set(idx)) != len(idx):
            raise self.fail(f"{path}.outputs", f"has duplicates: {idx}")
        return np.eye(n)[idx]


def _with_outputs(system, C, names):
    from dataclasses import replace

    from ..systems import LinearSystem

    if isinstance(system, LinearSystem):
        return LinearSystem(system.A, system.B, C, system.dt, system.state_lower, system.state_upper,
                            system.input_lower, system.input_upper, output_names=names,
                            Ac=system.Ac, Bc=system.Bc)
    return replace(system, C=C, output_names=names)


def _output_extent(system, workspace, regions, y0, more=()) -> tuple[np.ndarray, np.ndarray]:
    """A finite box containing the reachable outputs as far as they are known (for placeholders)."""
    lo, hi = (np.array(v, dtype=float) for v in system.output_bounds())
    boxes = [(np.asarray(y0), np.asarray(y0))]
    if workspace is not None:
        boxes.append(workspace)
    for poly in (*regions, *more):
        b_lo, b_hi = poly.bounding_box()
        boxes.append((np.where(np.isfinite(b_lo), b_lo, y0), np.where(np.isfinite(b_hi), b_hi, y0)))
    known_lo = np.min([b[0] for b in boxes], axis=0)
    known_hi = np.max([b[1] for b in boxes], axis=0)
    lo = np.where(np.isfinite(lo), np.minimum(lo, known_lo), known_lo)
    hi = np.where(np.isfinite(hi), np.maximum(hi, known_hi), known_hi)
    return lo, hi


def _type(value) -> str:
    return {bool: "a boolean", int: "an integer", float: "a number", str: "a string", list: "a list",
            dict: "a table"}.get(type(value), type(value).__name__)


def _short(value) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."
