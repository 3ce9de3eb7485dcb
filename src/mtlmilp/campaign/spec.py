"""Campaign files for ``mtlmilp sweep``: a base scenario, a grid of overrides, random worlds, the job.

The layout::

    name = "robustness_sweep"          # optional, default: the file's stem
    description = "..."                # optional, free text
    base = "phi1"                      # a bundled scenario's name, or a scenario file (relative to this file)
    job = "solve"                      # "solve": one open-loop synthesis; "rhc": the receding-horizon controller
    time_limit = 30.0                  # seconds per case (the solver's limit; rhc: the first plan's budget)
    wall_limit = 40.0                  # optional hard limit per case, enforced even if a solver hangs;
                                       #   default time_limit + max(2, time_limit / 4)
    repeat = 1                         # runs of every case (each its own row)

    [grid]                             # every combination of the values is a case
    method = ["bnb", "full"]           # = solver.method
    "spec.robustness" = [0.0, 0.5]     # any key path of the scenario format (regions.goal.box, ...)
    horizon = [10.0, 20.0]             # = spec.horizon
    budget = [0.25, 0.5]               # rhc only: compute seconds per step; also `plant`
    disturbance_seed = [0, 1, 2]       # rhc only: push the plant by the scenario's [disturbance], uniform
                                       #   draws of this seed (or disturbance = ["worst"]); size: a grid
                                       #   key "disturbance.upper" / "disturbance.lower" like any other

    [random_world]                     # optional: seeded random worlds, see mtlmilp.campaign.worlds
    seeds = 100                        # seeds 0..99, or a list of seeds
    obstacles = 2                      # boxes known from the start
    events = 1                         # boxes that appear during an rhc run, on the current plan

Grid keys
---------
A key is a dotted path into the scenario format (``spec.robustness``,
``system.x0``, ``regions.goal.box``, ``events.0.time``) or one of the short
names ``method``, ``solver``, ``encoding`` (the ``[solver]`` table),
``horizon``, ``robustness``, ``continuous_time`` (the ``[spec]`` table),
``x0`` (``system.x0``); for ``job = "rhc"`` also ``budget`` and ``plant``
and ``disturbance``/``disturbance_seed`` (options of the controller and its plant, not of the scenario).  Every value is applied
to the base scenario and checked by the scenario loader itself when the
campaign is loaded, so a key the scenario format lacks, or a value it
rejects, is a one-line :class:`~mtlmilp.errors.CampaignError` naming the
grid key before anything runs.

Cases and their ids
-------------------
The cases are, in this order, every grid cell (the combination of the
scenario keys other than method/solver/encoding), every seed, every
method combination and every repeat.  A case's id is a hash of what
defines it: the base scenario's text, the job, the limits, its overrides,
the random-world settings, its seed and its repeat number.  The id does not
depend on the case's position, so ``--resume`` recognises a case even after
the grid was reordered or extended, and a case whose definition changed is
run again.

A campaign has at most :data:`MAX_CASES` (100 000) cases: the count (grid
values multiplied, times the seeds, times ``repeat``) is checked when the
file is loaded, before any case is listed.  A grid key that lists one value
twice (``horizon = [10.0, 10.0]``, or ``[10, 10.0]``) is refused too: it
would be the same cases twice, under one id, so ``--resume`` could never
complete them; ``repeat = N`` is how a campaign runs every case again.
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, cast

from ..bundled import bundled_dir, bundled_names, bundled_text
from ..errors import CampaignError, MtlMilpError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = ["Campaign", "Case", "GridAxis", "JOBS", "MAX_CASES", "list_campaigns", "load_campaign", "parse_campaign",
           "method_label", "apply_overrides", "campaign_text", "select_cases"]

JOBS = ("solve", "rhc")

_TOP_KEYS = ("name", "description", "base", "job", "time_limit", "wall_limit", "repeat", "grid", "random_world")

#: Short grid names -> scenario key paths.
ALIASES = {
    "method": "solver.method",
    "solver": "solver.solver",
    "encoding": "solver.encoding",
    "horizon": "spec.horizon",
    "robustness": "spec.robustness",
    "continuous_time": "spec.continuous_time",
    "x0": "system.x0",
}

#: Scenario paths whose values choose the method (a case's "method label"), not the world it solves.
METHOD_PATHS = {"solver.method": "method", "solver.solver": "solver", "solver.encoding": "encoding"}

#: Options of the receding-horizon controller that a grid may vary (``job = "rhc"`` only).
RHC_KEYS = ("budget", "plant", "disturbance", "disturbance_seed")

#: What pushes the plant (a scenario with ``[disturbance]``): ``uniform`` draws in the box, seeded by
#: ``disturbance_seed``; ``worst`` replays the worst disturbance of the scenario's first robust policy.
DISTURBANCE_MODES = ("uniform", "worst")

#: Above this many scenario grid cells, loading checks each value alone instead of every combination.
FULL_CHECK_CELLS = 256

#: Hex digits of a case id (64 bits: no collision to expect below a billion cases).
ID_LENGTH = 16

#: The most cases a campaign may have (grid cells x seeds x method combinations x repeat): every case is
#: listed in memory (about 2 kB with its task: 0.2 GB and 6 s for 100 000) before the first one runs, and at a
#: second per case a hundred thousand is already more than a day on one machine.  A larger study is several
#: campaigns.
MAX_CASES = 100_000


def default_wall_limit(time_limit: float) -> float:
    """The hard per-case limit when the file gives none: the time limit plus ``max(2 s, 25 %)``."""
    return time_limit + max(2.0, 0.25 * time_limit)


def method_label(method: str, encoding: str = "boolean", solver: str = "highs") -> str:
    """``full``, ``full-rob``, ``full-gurobi``, ``full-rob-gurobi``...: the bench's labels."""
    label = method + ("-rob" if encoding == "robustness" else "")
    return label + ("" if solver == "highs" else f"-{solver}")


@dataclass(frozen=True)
class GridAxis:
    """One grid key: its values, the scenario path it sets (``None`` for a controller option) and its column."""

    key: str
    path: str | None
    column: str
    values: tuple[Any, ...]

    @property
    def chooses_method(self) -> bool:
        return self.path in METHOD_PATHS


@dataclass(frozen=True)
class Case:
    """One row of the results: a fully specified run.

    ``params`` are the case's columns (method, solver, encoding, every grid column, seed, repeat);
    ``overrides`` the ``(path, value)`` pairs applied to the base scenario; ``rhc_options`` the
    controller's options; ``cell`` the values of the grid keys that change the world (not the method).
    """

    id: str
    index: int
    params: Mapping[str, Any]
    overrides: tuple[tuple[str, Any], ...]
    rhc_options: Mapping[str, Any]
    seed: int | None
    repeat: int
    cell: tuple[tuple[str, Any], ...]

    @property
    def label(self) -> str:
        return method_label(self.params["method"], self.params["encoding"], self.params["solver"])


@dataclass(frozen=True)
class Campaign:
    """A validated campaign (see the module docstring)."""

    name: str
    job: str
    base: str
    base_source: str
    base_raw: Mapping[str, Any] = field(repr=False)
    base_digest: str
    time_limit: float
    wall_limit: float
    repeat: int = 1
    grid: tuple[GridAxis, ...] = ()
    world: Any = None  # worlds.WorldSpec or None
    description: str = ""
    source: str = "<dict>"

    @property
    def case_count(self) -> int:
        """How many cases :meth:`cases` lists, counted without listing them."""
        seeds = len(self.world.seeds) if self.world is not None else 1
        return math.prod(len(a.values) for a in self.grid) * seeds * self.repeat

    @property
    def grid_columns(self) -> list[str]:
        """The grid's own columns (without method/solver/encoding, which every row has)."""
        return [a.column for a in self.grid if not a.chooses_method]

    def cases(self) -> list[Case]:
        """Every case, in order: grid cell, seed, method combination, repeat.

        Raises
        ------
        CampaignError
            More than :data:`MAX_CASES` cases (counted before any is listed), or two cases with one id.
        """
        check_case_count(self.case_count)
        world_axes = [a for a in self.grid if not a.chooses_method]
        method_axes = [a for a in self.grid if a.chooses_method]
        seeds = self.world.seeds if self.world is not None else (None,)
        solver_defaults = dict(self.base_raw.get("solver", {}))
        world_def = None if self.world is None else self.world.definition()
        out: list[Case] = []
        ids: dict[str, int] = {}
        for cell_values in itertools.product(*(a.values for a in world_axes)):
            for seed in seeds:
                for method_values in itertools.product(*(a.values for a in method_axes)):
                    for rep in range(self.repeat):
                        chosen = list(zip(world_axes, cell_values)) + list(zip(method_axes, method_values))
                        overrides = tuple((a.path, v) for a, v in chosen if a.path is not None)
                        rhc = {a.key: v for a, v in chosen if a.path is None}
                        solver = {**solver_defaults, **{p.split(".", 1)[1]: v for p, v in overrides
                                                        if p in METHOD_PATHS}}
                        params: dict[str, Any] = {
                            "method": solver.get("method", "auto"),
                            "solver": solver.get("solver", "highs"),
                            "encoding": solver.get("encoding", "boolean"),
                        }
                        params.update({a.column: v for a, v in zip(world_axes, cell_values)})
                        params["seed"] = seed
                        params["repeat"] = rep
                        definition = {
                            "base": self.base_digest, "job": self.job, "time_limit": self.time_limit,
                            "wall_limit": self.wall_limit, "overrides": sorted(([p, v] for p, v in overrides), key=lambda pv: pv[0]),
                            "rhc": rhc, "world": world_def, "seed": seed, "repeat": rep,
                        }
                        cid = case_id(definition)
                        if cid in ids:  # the parser rejects repeated values; this is the last line of defence
                            raise CampaignError(f"cases {ids[cid]} and {len(out)} have the same definition "
                                                f"(id {cid}): a grid or seed value is repeated")
                        ids[cid] = len(out)
                        out.append(Case(
                            id=cid, index=len(out), params=params, overrides=overrides,
                            rhc_options=rhc, seed=seed, repeat=rep,
                            cell=tuple((a.column, v) for a, v in zip(world_axes, cell_values)),
                        ))
        return out

    def task_kwargs(self, case: Case) -> dict[str, Any]:
        """What :func:`mtlmilp.campaign.jobs.run_case` needs to run ``case`` on any worker."""
        return {
            # the base is shared, not copied: run_case copies it before applying the overrides
            "job": self.job, "base": self.base_raw, "base_source": self.base_source,
            "overrides": [list(o) for o in case.overrides], "rhc_options": dict(case.rhc_options),
            "world": None if self.world is None else self.world.definition(), "seed": case.seed,
            "time_limit": self.time_limit,
        }


def check_case_count(count: int) -> None:
    """Refuse a campaign of more than :data:`MAX_CASES` cases (before any is listed)."""
    if count > MAX_CASES:
        raise CampaignError(f"the campaign has {count} cases (grid values x seeds x repeat), more than the "
                            f"{MAX_CASES} a campaign may have: split it, or use fewer values or seeds")


def case_id(definition: Mapping[str, Any]) -> str:
    """A stable id: the first hex digits of the SHA-256 of the definition as canonical JSON."""
    text = json.dumps(definition, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:ID_LENGTH]


# --- choosing cases (``--only``) ----------------------------------------------------------------

def select_cases(cases: list[Case], filters) -> list[Case]:
    """The cases that every ``--only`` filter's key admits, in campaign order.

    A filter is ``KEY=VALUE`` (``method=bnb``, ``seed=3``, ``horizon=12.0``, ``spec.robustness=0.5``; the
    value is read as TOML, else taken as text) or a case id from ``results.csv`` (``case_id=ID`` or ``ID``).
    Filters on one key are alternatives (``--only seed=1 --only seed=2``); filters on different keys must all
    hold (``--only method=bnb --only seed=3``).  The keys are a case's columns: method, solver, encoding, the
    grid's own keys, seed and repeat.

    Raises
    ------
    CampaignError
        A filter that is not ``KEY=VALUE`` or a case id, a key that is no column, a value no case has (the
        message lists the values there are), or filters that together leave no case.
    """
    if not cases:
        return []
    columns = ["case_id", *cases[0].params]
    wanted: dict[str, list[tuple[str, str]]] = {}
    for text in filters:
        key, sep, value = str(text).partition("=")
        key, value = key.strip(), value.strip()
        if not sep:
            key, value = "case_id", str(text).strip()
        keys = ", ".join(columns[1:])
        if key not in columns:
            raise CampaignError(f"--only {text}: `{key}` is not a column of this campaign (keys: {keys})")
        if key == "case_id" and not sep and not (len(value) == ID_LENGTH and all(ch in "0123456789abcdef"
                                                                               for ch in value)):
            raise CampaignError(f"--only {text}: expected KEY=VALUE (keys: {keys}) or a case id "
                                f"({ID_LENGTH} hex digits, the case_id column of results.csv)")
        have = {_canonical(_column(c, key)): _column(c, key) for c in cases}
        canonical = _canonical(value if key == "case_id" else _filter_value(value))
        if canonical not in have:
            shown = sorted(have.values(), key=_order)
            listed = ", ".join("(none)" if v is None else _short(v) for v in shown[:8])
            listed += f", ... ({len(shown)} in all)" if len(shown) > 8 else ""
            raise CampaignError(f"--only {text}: no case of this campaign has {key} = {value}"
                                + ("" if key == "case_id" else f" ({key} takes {listed})"))
        wanted.setdefault(key, []).append((canonical, text))
    chosen = [c for c in cases
              if all(_canonical(_column(c, key)) in {v for v, _ in alts} for key, alts in wanted.items())]
    if not chosen:
        raise CampaignError("--only " + " --only ".join(t for alts in wanted.values() for _, t in alts)
                            + ": no case matches all of these (filters on different keys must all hold)")
    return chosen


def _order(value):
    """Numbers by value, before everything else by its text."""
    number = isinstance(value, (int, float)) and not isinstance(value, bool)
    return (0, float(value), "") if number else (1, 0.0, _canonical(value))


def _column(case: Case, key: str):
    return case.id if key == "case_id" else case.params[key]


def _filter_value(text: str):
    """``3`` -> 3, ``0.5`` -> 0.5, ``true`` -> True, ``[0, 1]`` -> [0, 1], ``"bnb"`` or ``bnb`` -> "bnb"."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


# --- loading --------------------------------------------------------------------------------------

def _bundled_dir():
    return bundled_dir("mtlmilp.campaign")


def list_campaigns() -> list[str]:
    """Names of the bundled campaigns (``mtlmilp sweep NAME``)."""
    return bundled_names("mtlmilp.campaign")


def campaign_text(name: str) -> str:
    """The TOML text of the bundled campaign ``name`` (``mtlmilp show NAME``), to start a campaign of one's own.

    Raises
    ------
    CampaignError
        If no bundled campaign has that name (the message lists them).
    """
    return bundled_text("mtlmilp.campaign", name, "campaign", CampaignError)


def load_campaign(path_or_name: str | Path) -> Campaign:
    """Read and validate a campaign file, or a bundled campaign by name.

    Raises
    ------
    CampaignError
        One line naming the file and the key: a missing file, invalid TOML, an unknown key, a grid key
        the scenario format lacks, a value the scenario loader rejects, a bad random-world setting.
    """
    text_name = str(path_or_name)
    if not text_name.strip():
        raise CampaignError("the campaign name is empty")
    path = Path(path_or_name)
    if path.is_file():
        try:
            text = path.read_text(encoding="utf-8")
        except UnicodeDecodeError as exc:
            raise CampaignError(f"{path}: not a UTF-8 text file (byte {exc.start}: {exc.reason})") from None
        source, folder, default_name = str(path), path.parent, path.stem
    else:
        stem = text_name[:-5] if text_name.endswith(".toml") else text_name
        candidate = _bundled_dir().joinpath(f"{stem}.toml")
        if path.exists() or "/" in text_name or "\\" in text_name or not candidate.is_file():
            what = "is not a file" if path.exists() else "does not exist"
            raise CampaignError(f"campaign file '{text_name}' {what}, and no bundled campaign has that name "
                                f"(bundled: {', '.join(list_campaigns()) or 'none'})")
        text, source, folder, default_name = candidate.read_text(encoding="utf-8"), f"bundled:{stem}", None, stem
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise CampaignError(f"{source}: not valid TOML: {exc}") from None
    return parse_campaign(data, source=source, folder=folder, default_name=default_name)


def parse_campaign(data: Mapping[str, Any], source: str = "<dict>", folder: Path | None = None,
                   default_name: str = "campaign") -> Campaign:
    """Validate a campaign given as a dict (the parsed TOML); ``folder`` resolves a relative ``base`` file."""
    return _Parser(data, source, folder).campaign(default_name)


def apply_overrides(raw: Mapping[str, Any], overrides) -> dict:
    """A deep copy of the scenario table ``raw`` with every ``(path, value)`` set.

    Raises
    ------
    CampaignError
        A path that runs through a value that is not a table (or list index out of range).
    """
    out = copy.deepcopy(dict(raw))
    for path, value in overrides:
        node: Any = out
        parts = path.split(".")
        for depth, part in enumerate(parts):
            last = depth == len(parts) - 1
            where = ".".join(parts[:depth + 1])
            if isinstance(node, list):
                if not part.isdigit() or int(part) >= len(node):
                    raise CampaignError(f"`{where}`: the base scenario has {len(node)} entries there, "
                                        f"index {part!r} is not one of them")
                key: Any = int(part)
            elif isinstance(node, dict):
                key = part
            else:
                raise CampaignError(f"`{'.'.join(parts[:depth])}` is not a table in the base scenario")
            if last:
                node[key] = copy.deepcopy(value)
            else:
                if isinstance(node, dict) and key not in node:
                    node[key] = {}
                node = node[key]
    return out


class _Parser:
    def __init__(self, data: Mapping[str, Any], source: str, folder: Path | None):
        self.data = data
        self.source = source
        self.folder = folder

    def fail(self, key: str, message: str) -> CampaignError:
        return CampaignError(f"{self.source}: {key}: {message}" if key else f"{self.source}: {message}")

    def number(self, value, key: str) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise self.fail(key, f"must be a finite number, got {_short(value)}")
        if value <= 0:
            raise self.fail(key, f"must be positive, got {value:g}")
        return float(value)

    def campaign(self, default_name: str) -> Campaign:
        from ..scenarios import load_scenario

        data = self.data
        if not isinstance(data, Mapping):
            raise self.fail("", "a campaign must be a table")
        unknown = [k for k in data if k not in _TOP_KEYS]
        if unknown:
            raise self.fail(unknown[0], f"unknown key (allowed: {', '.join(_TOP_KEYS)})")
        name = data.get("name", default_name)
        if not isinstance(name, str) or not name.strip():
            raise self.fail("name", f"must be a non-empty string, got {_short(name)}")
        description = data.get("description", "")
        if not isinstance(description, str):
            raise self.fail("description", "must be a string")
        job = data.get("job")
        if job not in JOBS:
            raise self.fail("job", "is missing (solve or rhc)" if job is None
                            else f"is {_short(job)}, expected one of {', '.join(JOBS)}")
        base = data.get("base")
        if not isinstance(base, str) or not base.strip():
            raise self.fail("base", "is missing (a bundled scenario's name or a scenario file)"
                            if base is None else f"must be a string, got {_short(base)}")
        base_path = Path(base)
        if self.folder is not None and not base_path.is_absolute() and (self.folder / base_path).is_file():
            base_path = self.folder / base_path
        try:
            scenario = load_scenario(base_path if base_path.is_file() else base)
        except MtlMilpError as exc:
            raise self.fail("base", str(exc)) from None
        base_text = (Path(base_path).read_text(encoding="utf-8") if base_path.is_file()
                     else json.dumps(scenario.raw, sort_keys=True, default=str))
        digest = hashlib.sha256(base_text.encode("utf-8")).hexdigest()

        time_limit = self.number(data.get("time_limit", 60.0), "time_limit")
        wall_limit = (self.number(data["wall_limit"], "wall_limit") if "wall_limit" in data
                      else default_wall_limit(time_limit))
        if wall_limit < time_limit:
            raise self.fail("wall_limit", f"{wall_limit:g} s is below time_limit = {time_limit:g} s")
        repeat = data.get("repeat", 1)
        if isinstance(repeat, bool) or not isinstance(repeat, int) or repeat < 1:
            raise self.fail("repeat", f"must be an integer >= 1, got {_short(repeat)}")

        grid = self.grid(data.get("grid", {}), job, scenario.raw)
        world = None
        if "random_world" in data:
            from .worlds import parse_world

            world = parse_world(data["random_world"], scenario, job, self.fail,
                                overridden=[a.path for a in grid if a.path])
        campaign = Campaign(name=name, job=job, base=base, base_source=scenario.source, base_raw=scenario.raw,
                            base_digest=digest, time_limit=time_limit, wall_limit=wall_limit, repeat=repeat,
                            grid=grid, world=world, description=description, source=self.source)
        try:
            check_case_count(campaign.case_count)
        except CampaignError as exc:
            raise self.fail("", str(exc)) from None
        self.check_cells(campaign)
        return campaign

    def grid(self, table, job: str, base_raw) -> tuple[GridAxis, ...]:
        if not isinstance(table, Mapping):
            raise self.fail("grid", f"must be a table of key = [values], got {_short(table)}")
        axes: list[GridAxis] = []
        seen: dict[str, str] = {}
        for key, values in table.items():
            where = f'grid."{key}"' if "." in key else f"grid.{key}"
            if isinstance(values, Mapping):
                raise self.fail(where, "must be a list of values; write a nested key as a dotted name in quotes, "
                                       f'e.g. "{key}.{next(iter(values), "x")}" = [...]')
            if not isinstance(values, list) or not values:
                raise self.fail(where, f"must be a non-empty list of values, got {_short(values)}")
            self.distinct(values, where)
            if key in RHC_KEYS:
                if job != "rhc":
                    raise self.fail(where, f"`{key}` is an option of the receding-horizon controller (job = \"rhc\")")
                self.rhc_values(key, values, where)
                axes.append(GridAxis(key, None, key, tuple(values)))
                continue
            path = cast(str, ALIASES.get(key, key))  # a TOML key is a string
            if path in seen:
                raise self.fail(where, f"sets {path} like grid.{seen[path]} does")
            seen[path] = key
            column = cast(str, METHOD_PATHS.get(path, key))
            axes.append(GridAxis(key, path, column, tuple(values)))
        return tuple(axes)

    def distinct(self, values, where):
        """No value twice: two equal values would be one case twice, with one id (``repeat`` runs a case again)."""
        seen: dict[str, Any] = {}
        for v in values:
            same = _canonical(v)
            if same in seen:
                first, again = _short(seen[same]), _short(v)
                shown = f"{again} twice" if first == again else f"{first} and {again}, one value twice"
                raise self.fail(where, f"lists {shown} (the same cases twice; to run every case more "
                                       "than once, set repeat = N)")
            seen[same] = v

    def rhc_values(self, key, values, where):
        if key == "budget":
            for v in values:
                self.number(v, where)
        elif key == "disturbance_seed":
            for v in values:
                if isinstance(v, bool) or not isinstance(v, int) or v < 0:
                    raise self.fail(where, f"{_short(v)} is not a seed (a non-negative integer)")
        elif key == "disturbance":
            for v in values:
                if v not in DISTURBANCE_MODES:
                    raise self.fail(where, f"{_short(v)} is not a disturbance mode (choose from "
                                           f"{', '.join(DISTURBANCE_MODES)})")
        else:
            from ..control.plants import PLANTS

            for v in values:
                if v not in PLANTS:
                    raise self.fail(where, f"{_short(v)} is not a plant (choose from {', '.join(PLANTS)})")

    def check_overrides(self, base_raw, overrides, where: str):
        """The scenario loader's own verdict on ``base_raw`` with ``overrides`` applied."""
        from ..scenarios import parse_scenario

        try:
            parse_scenario(apply_overrides(base_raw, overrides), source="")
        except CampaignError as exc:
            raise self.fail(where, str(exc)) from None
        except MtlMilpError as exc:
            raise self.fail(where, str(exc).lstrip(": ")) from None

    def check_cells(self, campaign: Campaign):
        """Every grid value, then every combination of the scenario keys, is a valid scenario.

        A failing value is named alone (``grid.horizon = 8.0: ...``) when it fails by itself; only a
        combination that fails is named as a cell.  With more than :data:`FULL_CHECK_CELLS` cells, only
        each value alone is checked (a bad combination then becomes that case's ``error`` row).
        """
        axes = [a for a in campaign.grid if a.path is not None]
        world_axes = [a for a in axes if not a.chooses_method]
        cells = math.prod(len(a.values) for a in world_axes) if world_axes else 0
        full = 2 <= len(world_axes) and cells <= FULL_CHECK_CELLS

        def where(a, v):
            key = f'grid."{a.key}"' if "." in a.key else f"grid.{a.key}"
            return f"{key} = {_short(v)}"

        if full:
            for values in itertools.product(*(a.values for a in world_axes)):
                chosen = list(zip(world_axes, values))
                try:
                    self.check_overrides(campaign.base_raw, [(a.path, v) for a, v in chosen], "")
                except CampaignError:
                    for a, v in chosen:  # name the value if it fails alone
                        self.check_overrides(campaign.base_raw, [(a.path, v)], where(a, v))
                    self.check_overrides(campaign.base_raw, [(a.path, v) for a, v in chosen],
                                         "grid cell " + ", ".join(f"{a.key} = {_short(v)}" for a, v in chosen))
        for a in axes:
            if full and not a.chooses_method:
                continue
            for v in a.values:
                self.check_overrides(campaign.base_raw, [(a.path, v)], where(a, v))


def _canonical(value) -> str:
    """Equal grid values give equal text: ``1`` and ``1.0`` too (the scenario loader reads both as 1.0)."""
    def norm(v):
        if isinstance(v, bool) or v is None or isinstance(v, str):
            return v
        if isinstance(v, (int, float)):
            return float(v)
        if isinstance(v, list):
            return [norm(x) for x in v]
        if isinstance(v, Mapping):
            return {k: norm(x) for k, x in v.items()}
        return v
    return json.dumps(norm(value), sort_keys=True, default=str)


def _short(value) -> str:
    text = json.dumps(value) if isinstance(value, (list, dict, str, bool)) or value is None else repr(value)
    return text if len(text) <= 60 else text[:57] + "..."
