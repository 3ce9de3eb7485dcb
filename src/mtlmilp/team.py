"""Teams of agents stacked into the ingredients of one :class:`~mtlmilp.problem.Problem` (:func:`stack`).

:meth:`Problem.multi_agent <mtlmilp.problem.Problem.multi_agent>` builds the problem from them, so this
module, below ``problem.py``, never imports it (the stacking of systems belongs to the systems layer,
as python-control's ``bdalg.append``).

A team of ``n`` agents, agent ``i`` with its own linear system
:math:`x^i_{k+1} = A_i x^i_k + B_i u^i_k,\\ y^i_k = C_i x^i_k` (all with the
same ``dt`` and the same number ``p`` of outputs, its *position*), is one
ordinary problem over the stacked system

.. math::

    x = (x^1, \\dots, x^n), \\quad u = (u^1, \\dots, u^n), \\quad y = (y^1, \\dots, y^n), \\qquad
    A = \\mathrm{diag}(A_i),\\ B = \\mathrm{diag}(B_i),\\ C = \\mathrm{diag}(C_i)

(and :math:`A_c, B_c` block-diagonal when every agent has a continuous-time
model), so every pass of the package -- the monitor and its critical
witness, both ``full`` encodings, ``bnb``, the continuous-time
strengthening, verification, rescaling -- works on it unchanged.  The cost
is the stacked objective: the sum of the agents' costs.

**Names.**  Stacked outputs are qualified by the agent: ``r1.x, r1.y, r2.x, ...``.
A *shared* region ``goal`` (a polytope ``{y : A y <= b}`` in one agent's
output space) is lifted once per agent to ``r1.goal = {y : A y^1 <= b}``
(``A`` placed in agent 1's output columns).  An agent's own ``formula`` names
the shared regions and its own outputs unqualified (``F[0,10] goal``,
``x >= 2``, ``u0 <= 1``); it is rewritten onto the agent's qualified atoms
(inputs ``uK`` onto the stacked input ``u{offset + K}``).  The joint formula
names everything qualified: ``F[0,10] (r1.goal & r2.goal)``, ``r1.x - r2.x >= 1``,
``r1.u0 <= 0.5``.

**Separation.**  ``separation = d`` asks that at every sample (and between
samples with ``continuous_time``) every pair ``i < j`` is at infinity-norm
distance at least ``d``.  For each pair it is the conjunct
``G[0,T] !sep.i.j`` over the stacked polytope

.. math::

    \\mathrm{sep}_{ij} = \\{ y : |y^i_l - y^j_l| \\le d,\\ l = 1..p \\}
    = \\{ y : \\pm (e^i_l - e^j_l)^\\top y \\le d \\},

``2p`` faces (4 for planar positions) with unit rows
:math:`a = \\pm (e^i_l - e^j_l) / \\sqrt 2`, :math:`b = d / \\sqrt 2`.  The
negation holds at step ``k`` iff some face separates,
:math:`a^\\top y_k \\ge b + \\rho_d`, i.e. :math:`\\|y^i_k - y^j_k\\|_\\infty \\ge d + \\sqrt 2 \\rho_d`:
``rho_d`` is measured, as for every region, in the Euclidean norm of the
stacked output space (moving both agents), so a perturbation of each agent by
at most :math:`\\rho_d / \\sqrt 2` keeps them ``d`` apart.  ``full`` encodes every
pair's disjunction at every step (``2p`` binaries per pair and step); ``bnb``
treats the family lazily: the witness walk descends only into the violated
``!sep`` instances, branches on the one of least robustness over all pairs
and steps, and each child commits a single separating face (one LP row), so
a pair that is never close enough to be the worst violation adds no row.
Between samples the strengthening of :mod:`mtlmilp.continuous` applies to
``sep`` as to any unsafe polytope: the difference of two ZOH paths strays
from its chord along ``a`` by at most
:math:`\\delta(a) = dt^2/8 \\max |a^\\top C A_c B_c u|`, the two agents'
deviations together (:func:`~mtlmilp.systems.intersample.chord_deviation_bound`
on the stacked system).

:class:`Team` is the frozen layout a team problem carries
(:attr:`Problem.team`): agent names, their state/input/output slices and the
shared regions; :class:`AgentTrajectory` is one agent's share of a result
(``result.agent("r1")``).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np

from .errors import ParseError, SpecError, SystemModelError
from .geometry import Polytope
from .geometry.lifted import LiftedPolytope
from .logic import Formula, parse
from .logic.ast import TRUE, Always, And, Interval, Not, Region
from .logic import horizon as formula_horizon
from .logic.transform import interval_steps, rewrite_names  # rewrite_names lived here; importable from here still
from .systems import LinearSystem
from .systems.checks import argument_error, check_x0
from .systems.kind import is_linear

__all__ = ["Agent", "AgentLayout", "AgentTrajectory", "Team", "conjunction", "rewrite_names", "stack",
           "separation_name"]

#: An agent's name: an identifier (it prefixes the agent's atoms, ``r1.goal``).
_AGENT_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
#: The prefix of the separation regions, ``sep.r1.r2`` (two dots: never an agent's lifted region).
SEPARATION_PREFIX = "sep"


def separation_name(first: str, second: str) -> str:
    """The stacked region whose complement is "agents ``first`` and ``second`` are separated": ``sep.first.second``."""
    return f"{SEPARATION_PREFIX}.{first}.{second}"


@dataclass(frozen=True)
class Agent:
    """One member of a team (:meth:`Problem.multi_agent`).

    Parameters
    ----------
    name : str
        An identifier; it qualifies the agent's atoms (``r1.goal``, ``r1.x``).
    x0 : array_like, shape (n_i,)
        The agent's initial state.
    system : LinearSystem, optional
        The agent's own model (default: the team's ``system``).
    formula : Formula or str, optional
        The agent's own requirement over the shared regions and its own outputs/inputs, unqualified.
    """

    name: str
    x0: Any
    system: Any = None
    formula: Formula | str | None = None


@dataclass(frozen=True)
class AgentLayout:
    """Where one agent lives in the stacked problem: half-open ``(start, stop)`` index ranges.

    Attributes
    ----------
    name : str
    states, inputs, outputs : tuple (start, stop)
        Its columns of the stacked ``x``, ``u`` and ``y``.
    output_names : tuple of str
        Its own (unqualified) output names; the stacked ones are ``name.output``.
    """

    name: str
    states: tuple[int, int]
    inputs: tuple[int, int]
    outputs: tuple[int, int]
    output_names: tuple[str, ...]

    @property
    def state_slice(self) -> slice:
        return slice(*self.states)

    @property
    def input_slice(self) -> slice:
        return slice(*self.inputs)

    @property
    def output_slice(self) -> slice:
        return slice(*self.outputs)

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "states": list(self.states), "inputs": list(self.inputs),
                "outputs": list(self.outputs), "output_names": list(self.output_names)}


@dataclass(frozen=True)
class AgentTrajectory:
    """One agent's share of a team's trajectory (``None`` arrays without a solution)."""

    name: str
    t: np.ndarray | None
    x: np.ndarray | None
    u: np.ndarray | None
    y: np.ndarray | None

    def to_dict(self) -> dict[str, Any]:
        def arr(a):
            return None if a is None else np.asarray(a).tolist()

        return {"t": arr(self.t), "x": arr(self.x), "u": arr(self.u), "y": arr(self.y)}


@dataclass(frozen=True)
class Team:
    """The frozen layout of a team problem (:attr:`Problem.team`).

    Attributes
    ----------
    agents : tuple of AgentLayout
        In stacking order.
    separation : float or None
        The required infinity-norm distance between every pair of agents' outputs.
    shared_regions : tuple of (str, Polytope)
        The regions as given, in one agent's output space (each lifted per agent as ``agent.name``).
    """

    agents: tuple[AgentLayout, ...]
    separation: float | None = None
    shared_regions: tuple[tuple[str, Polytope], ...] = ()

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(a.name for a in self.agents)

    @property
    def regions(self) -> dict[str, Polytope]:
        """The shared regions by name (one agent's output space)."""
        return dict(self.shared_regions)

    @property
    def n_outputs_per_agent(self) -> int:
        a = self.agents[0]
        return a.outputs[1] - a.outputs[0]

    @property
    def pairs(self) -> tuple[tuple[str, str], ...]:
        """Every pair ``(i, j)``, ``i`` before ``j`` in stacking order."""
        names = self.names
        return tuple((names[i], names[j]) for i in range(len(names)) for j in range(i + 1, len(names)))

    def agent(self, name: str) -> AgentLayout:
        for a in self.agents:
            if a.name == name:
                return a
        raise SpecError(f"no agent is called {name!r} (agents: {', '.join(self.names)})")

    def shared_of(self, name: str) -> str | None:
        """The shared region a lifted name copies (``r1.goal`` -> ``goal``); ``None`` for any other name."""
        head, dot, rest = name.partition(".")
        return rest if dot and head in self.names and any(k == rest for k, _ in self.shared_regions) else None

    def lift(self, regions: Mapping[str, Polytope]) -> dict[str, Polytope]:
        """Shared regions -> the stacked regions ``agent.name`` of every agent (e.g. for a world that changes)."""
        out: dict[str, Polytope] = {}
        total = self.agents[-1].outputs[1]
        for key, poly in regions.items():
            for a in self.agents:
                out[f"{a.name}.{key}"] = _lift_polytope(poly, a.outputs[0], total, f"{a.name}.{key}")
        return out

    def split(self, t, x, u, y) -> dict[str, AgentTrajectory]:
        """Stacked arrays -> one :class:`AgentTrajectory` per agent (read-only views; ``None`` stays ``None``)."""
        def part(arr, sl):
            if arr is None:
                return None
            view = np.asarray(arr)[:, sl]
            view.setflags(write=False)
            return view

        return {a.name: AgentTrajectory(a.name, t, part(x, a.state_slice), part(u, a.input_slice),
                                        part(y, a.output_slice)) for a in self.agents}

    def to_dict(self) -> dict[str, Any]:
        return {"agents": [a.to_dict() for a in self.agents], "separation": self.separation,
                "regions": sorted(k for k, _ in self.shared_regions)}


def _lift_polytope(poly: Polytope, offset: int, total: int, name: str) -> Polytope:
    A = np.zeros((poly.n_faces, total))
    A[:, offset: offset + poly.dim] = poly.A
    return Polytope(A, poly.b, name)


def pair_polytope(p: int, d: float) -> Polytope:
    """``{(z^i, z^j) in R^2p : |z^i - z^j|_inf <= d}``: the separation region of any pair, in the pair's own
    outputs (faces ``+l, -l`` per output ``l``)."""
    A = np.zeros((2 * p, 2 * p))
    for ell in range(p):
        A[2 * ell, ell], A[2 * ell, p + ell] = 1.0, -1.0
        A[2 * ell + 1] = -A[2 * ell]
    return Polytope(A, np.full(2 * p, float(d)), "sep")


def separation_polytope(first: AgentLayout, second: AgentLayout, total: int, d: float,
                        base: Polytope | None = None) -> LiftedPolytope:
    """``{y : |y^i - y^j|_inf <= d}`` in the stacked output space, stored on the two agents' outputs only
    (:class:`~mtlmilp.geometry.lifted.LiftedPolytope`; ``base``: :func:`pair_polytope`, shared by every pair)."""
    p = first.outputs[1] - first.outputs[0]
    base = pair_polytope(p, d) if base is None else base
    columns = [*range(*first.outputs), *range(*second.outputs)]
    return LiftedPolytope(base, columns, total, separation_name(first.name, second.name))


def _block_diag(blocks: Sequence[np.ndarray]) -> np.ndarray:
    rows = sum(b.shape[0] for b in blocks)
    cols = sum(b.shape[1] for b in blocks)
    out = np.zeros((rows, cols))
    r = c = 0
    for b in blocks:
        out[r: r + b.shape[0], c: c + b.shape[1]] = b
        r += b.shape[0]
        c += b.shape[1]
    return out


def conjunction(parts: Sequence[Formula]) -> Formula:
    """``parts[0] & parts[1] & ...`` as a balanced tree (depth log2 n: 496 pairs are no deep nesting)."""
    parts = list(parts)
    if not parts:
        return TRUE
    while len(parts) > 1:
        parts = [And(parts[j], parts[j + 1]) if j + 1 < len(parts) else parts[j] for j in range(0, len(parts), 2)]
    return parts[0]


def _input_index(name: str) -> int | None:
    m = re.fullmatch(r"u(\d+)", name)
    return int(m.group(1)) if m else None


def _formula(value, where: str) -> Formula | None:
    if value is None:
        return None
    if isinstance(value, str):
        try:
            return parse(value)
        except ParseError as exc:
            raise ParseError(f"`{where}`: {exc}", exc.line, exc.column, exc.expected) from None
    if not isinstance(value, Formula):
        raise SpecError(f"`{where}` must be a Formula or its text, got {type(value).__name__}")
    return value


_error = argument_error


def stack(agents: Sequence[Agent], regions: Mapping[str, Polytope] | None = None,
                formula: Formula | str | None = None, separation: float | None = None, *, system=None,
                rho_d: float = 0.0, horizon: float | None = None, input_weights=None, state_weights=None,
                x_ref=None, name: str = "", objective=None, penalty: str | None = None,
                rho_max: float | None = None, continuous_time: bool = False):
    """The ingredients of a team's stacked problem (see the module docstring), as keyword arguments of
    :meth:`Problem.create <mtlmilp.problem.Problem.create>`; :meth:`Problem.multi_agent` builds the problem.

    Parameters
    ----------
    agents : sequence of Agent
        At least one; names distinct identifiers.
    regions : mapping of str to Polytope, optional
        The shared regions, in one agent's output space.
    formula : Formula or str, optional
        The joint requirement over qualified names (``r1.goal``, ``r1.x - r2.x >= 1``).
    separation : float, optional
        ``d > 0``: every pair at infinity-norm output distance ``>= d`` at all times.
    system : LinearSystem, optional
        The model of every agent that has none of its own.
    rho_d, horizon, objective, penalty, rho_max, continuous_time, name
        As in :meth:`Problem.create` (``horizon`` in seconds: needed when no formula bounds it).
    input_weights, state_weights, x_ref
        Of the stacked problem; ``input_weights`` (and ``state_weights``) may also be given per agent
        (the size of one agent's inputs), repeated for every agent.

    Returns
    -------
    dict
        ``system`` (the block-diagonal stack), ``x0``, ``formula`` (over qualified names, with the
        separation conjuncts), ``regions`` (lifted per agent), ``horizon``, ``team`` (the layout) and
        the other options, passed on.

    Raises
    ------
    SpecError, SystemModelError
        The message names the argument (``agents[1].name``, ``agents[0].x0``, ``separation``, ...).
    """
    agents = list(agents) if isinstance(agents, (list, tuple)) else agents
    if not isinstance(agents, list) or not agents:
        raise SpecError("`agents` must be a non-empty list of Agent")
    seen: dict[str, int] = {}
    systems: list[Any] = []
    x0s: list[Any] = []
    for i, ag in enumerate(agents):
        if not isinstance(ag, Agent):
            raise SpecError(f"`agents[{i}]` must be an Agent, got {type(ag).__name__}")
        if not isinstance(ag.name, str) or not _AGENT_NAME.match(ag.name):
            raise _error(SpecError, f"agents[{i}].name", f"must be an identifier (letters, digits, _), got "
                                                         f"{ag.name!r:.40}")
        if ag.name in seen:
            raise _error(SpecError, f"agents[{i}].name", f"= {ag.name!r} repeats the name of agents[{seen[ag.name]}]")
        seen[ag.name] = i
        sysm = ag.system if ag.system is not None else system
        if sysm is None:
            raise _error(SystemModelError, f"agents[{i}].system", "is missing and no team `system` is given")
        if not is_linear(sysm):
            raise _error(SystemModelError, f"agents[{i}].system", f"must be a LinearSystem (a team is one stacked "
                                                                  f"linear system), got {type(sysm).__name__}")
        if systems:
            first = systems[0]
            if abs(float(sysm.dt) - float(first.dt)) > 1e-12 * max(1.0, float(first.dt)):
                raise _error(SystemModelError, f"agents[{i}].system", f"has dt = {sysm.dt:g} s, agents[0] has "
                                                                      f"{first.dt:g} s (a team has one sample time)")
            if sysm.n_outputs != first.n_outputs:
                raise _error(SystemModelError, f"agents[{i}].system",
                             f"has {sysm.n_outputs} outputs, agents[0] has {first.n_outputs}: a team's agents share "
                             "one output space (their positions), for the shared regions and the separation")
        try:
            x0 = check_x0(sysm, ag.x0)
        except (SystemModelError, SpecError) as exc:
            detail = getattr(exc, "detail", str(exc))
            raise _error(SystemModelError, f"agents[{i}].x0", detail, getattr(exc, "index", None)) from None
        systems.append(sysm)
        x0s.append(x0)
    p = systems[0].n_outputs
    shared = {}
    if regions is not None and not isinstance(regions, Mapping):
        raise SpecError(f"`regions` must be a mapping of names to Polytopes, got {type(regions).__name__}")
    for key, poly in dict(regions or {}).items():
        if not isinstance(key, str):
            raise SpecError(f"region names must be strings, got {key!r:.40} ({type(key).__name__})")
        if not isinstance(poly, Polytope):
            raise SpecError(f"region '{key}' must be a Polytope, got {type(poly).__name__}")
        if poly.dim != p:
            raise SpecError(f"region '{key}' is {poly.dim}-dimensional, each agent has {p} outputs")
        if "." in key or not _AGENT_NAME.match(key):
            raise SpecError(f"region '{key}': a shared region's name must be an identifier (it is qualified "
                            "per agent, as r1.{key})")
        shared[key] = poly if poly.name == key else poly.renamed(key)
    if separation is not None:
        if isinstance(separation, bool) or not isinstance(separation, (int, float, np.integer, np.floating)) \
                or not math.isfinite(separation) or separation <= 0:
            raise _error(SpecError, "separation", f"must be a positive finite distance, got {separation!r:.40}")
        separation = float(separation)

    # the layout
    layout, ns, ms, ps = [], 0, 0, 0
    for ag, sysm in zip(agents, systems):
        layout.append(AgentLayout(ag.name, (ns, ns + sysm.n_states), (ms, ms + sysm.n_inputs),
                                  (ps, ps + sysm.n_outputs), tuple(sysm.output_names)))
        ns, ms, ps = ns + sysm.n_states, ms + sysm.n_inputs, ps + sysm.n_outputs
    team = Team(tuple(layout), separation, tuple(sorted(shared.items())))

    # the stacked system (its continuous-time model when every agent has one)
    continuous = all(getattr(s, "Ac", None) is not None for s in systems)
    cat = np.concatenate
    stacked = LinearSystem(
        _block_diag([np.asarray(s.A) for s in systems]), _block_diag([np.asarray(s.B) for s in systems]),
        _block_diag([np.asarray(s.C) for s in systems]), float(systems[0].dt),
        cat([s.state_lower for s in systems]), cat([s.state_upper for s in systems]),
        cat([s.input_lower for s in systems]), cat([s.input_upper for s in systems]),
        output_names=tuple(f"{a.name}.{o}" for a in layout for o in a.output_names),
        Ac=_block_diag([np.asarray(s.Ac) for s in systems]) if continuous else None,
        Bc=_block_diag([np.asarray(s.Bc) for s in systems]) if continuous else None,
    )

    # the formulas
    parts: list[Formula] = []
    owns: list[Formula | None] = []
    for i, (ag, lay) in enumerate(zip(agents, layout)):
        own = _formula(ag.formula, f"agents[{i}].formula")
        owns.append(own)
        if own is not None:
            parts.append(_qualify_own(own, lay, shared, f"agents[{i}].formula"))
    joint = _formula(formula, "formula")
    if joint is not None:
        parts.append(_qualify_joint(joint, team, shared))
    body = conjunction(parts)
    if horizon is None:
        own_h = formula_horizon(body) if parts else math.inf
        if math.isinf(own_h):
            why = "no formula bounds it" if not parts else "the formula has an unbounded operator"
            raise SpecError(f"give the team's horizon in seconds: {why}")
        horizon = own_h
    if isinstance(horizon, bool) or not isinstance(horizon, (int, float, np.integer, np.floating)) \
            or not math.isfinite(horizon) or horizon <= 0:
        raise _error(SpecError, "horizon", f"must be a positive finite time in seconds, got {horizon!r:.40}")
    all_regions = team.lift(shared)
    if separation is not None and len(layout) > 1:
        T = float(horizon)
        seps = []
        base = pair_polytope(p, separation)
        for i in range(len(layout)):
            for j in range(i + 1, len(layout)):
                poly = separation_polytope(layout[i], layout[j], ps, separation, base)
                all_regions[poly.name] = poly
                seps.append(Always(Not(Region(poly.name)), Interval(0.0, T)))
        parts.append(conjunction(seps))
    if separation is not None and len(layout) > 1:
        _check_room(owns, layout, systems, x0s, shared, separation, rho_d, float(systems[0].dt),
                    round(float(horizon) / float(systems[0].dt)))
    full_formula = conjunction(parts)
    n_agents = len(layout)
    input_weights = _per_agent(input_weights, ms, [s.n_inputs for s in systems], n_agents)
    state_weights = _per_agent(state_weights, ns, [s.n_states for s in systems], n_agents)
    return dict(system=stacked, x0=cat(x0s), formula=full_formula, regions=all_regions, rho_d=rho_d,
                horizon=horizon, input_weights=input_weights, state_weights=state_weights, x_ref=x_ref, name=name,
                objective=objective, penalty=penalty, rho_max=rho_max, continuous_time=continuous_time, team=team)


def _per_agent(value, total: int, sizes: list[int], n_agents: int):
    """A weight of one agent's size (all agents alike) repeated for every agent; anything else as given."""
    if value is None or n_agents == 1 or len(set(sizes)) != 1 or np.ndim(value) != 1 or len(value) != sizes[0]:
        return value  # Problem's validator judges it (and names `input_weights` / `state_weights`)
    return np.tile(np.asarray(value, dtype=float), n_agents)


def _qualify_own(f: Formula, agent: AgentLayout, shared: Mapping[str, Polytope], where: str) -> Formula:
    """An agent's own formula onto its qualified atoms (unknown names are errors naming ``where``)."""
    n_in = agent.inputs[1] - agent.inputs[0]

    def region(name: str) -> str:
        if "." in name:
            raise _error(SpecError, where, f"'{name}' is qualified; an agent's own formula names the shared regions "
                                           "unqualified (use the joint [spec] formula for other agents' atoms)")
        if name not in shared:
            known = ", ".join(sorted(shared)) or "none"
            raise _error(SpecError, where, f"unknown region '{name}' (shared regions: {known})")
        return f"{agent.name}.{name}"

    def term(name: str) -> str:
        if "." in name:
            raise _error(SpecError, where, f"'{name}' is qualified; an agent's own formula names its outputs "
                                           "unqualified (use the joint [spec] formula for other agents' outputs)")
        if name in agent.output_names:
            return f"{agent.name}.{name}"
        k = _input_index(name)
        if k is not None and k < n_in:
            return f"u{agent.inputs[0] + k}"
        raise _error(SpecError, where, f"unknown output '{name}' (outputs: {', '.join(agent.output_names)}; inputs: "
                                       f"{', '.join(f'u{i}' for i in range(n_in))})")

    return rewrite_names(f, region, term)


def _qualify_joint(f: Formula, team: Team, shared: Mapping[str, Polytope]) -> Formula:
    """The joint formula: every name ``agent.atom``; ``agent.uK`` onto the stacked input."""
    names = team.names
    pairs = {separation_name(a, b) for a, b in team.pairs} if team.separation is not None else set()

    def split(name: str, what: str) -> tuple[AgentLayout, str]:
        head, dot, rest = name.partition(".")
        if not dot:
            example = f"{names[0]}.{name}"
            raise _error(SpecError, "formula", f"{what} '{name}' must name its agent, e.g. '{example}' (agents: "
                                               f"{', '.join(names)})")
        if head not in names:
            raise _error(SpecError, "formula", f"unknown agent '{head}' in '{name}' (agents: {', '.join(names)})")
        return team.agent(head), rest

    def region(name: str) -> str:
        if name in pairs:
            return name
        agent, rest = split(name, "region")
        if rest not in shared:
            raise _error(SpecError, "formula", f"unknown region '{rest}' in '{name}' (shared regions: "
                                               f"{', '.join(sorted(shared)) or 'none'})")
        return name

    def term(name: str) -> str:
        agent, rest = split(name, "output")
        if rest in agent.output_names:
            return name
        k = _input_index(rest)
        if k is not None and k < agent.inputs[1] - agent.inputs[0]:
            return f"u{agent.inputs[0] + k}"
        raise _error(SpecError, "formula", f"unknown output '{rest}' of agent '{agent.name}' in '{name}' (outputs: "
                                           f"{', '.join(agent.output_names)})")

    return rewrite_names(f, region, term)


#: A start or goal pair counts as too close only when it misses the separation by more than this.
ROOM_TOLERANCE = 1e-9


def required_distance(separation: float, rho_d: float) -> float:
    """The infinity-norm distance two agents' outputs need at a sample: ``d + sqrt(2) rho_d`` (module docstring)."""
    return float(separation) + math.sqrt(2.0) * float(rho_d)


def closest_pair(points: np.ndarray, need: float) -> tuple[int, int, float] | None:
    """The first pair ``(i, j)`` (``i < j``, stacking order) of ``points`` (one row per agent) at infinity-norm
    distance below ``need`` (by more than :data:`ROOM_TOLERANCE`), with that distance; ``None`` if there is none."""
    P = np.asarray(points, dtype=float)
    for i in range(len(P) - 1):
        dist = np.abs(P[i + 1:] - P[i]).max(axis=1)
        close = np.flatnonzero(dist < need - ROOM_TOLERANCE)
        if close.size:
            j = i + 1 + int(close[0])
            return i, j, float(dist[close[0]])
    return None


def _required_boxes(f: Formula | None, shared: Mapping[str, Polytope], rho_d: float, dt: float, N: int,
                    p: int, boxes: dict) -> tuple[np.ndarray, np.ndarray, list]:
    """Outer bounds ``lo[k] <= y_k <= hi[k]`` (shape (N+1, p), infinite where nothing is known) that every
    solution of the agent's own formula ``f`` satisfies, from the regions it must be in at fixed steps
    (``G[a,b] goal`` and ``&`` of them at the top level; any other operator adds nothing), with the region
    names per step.  A safe region shrunk by ``rho_d`` lies in its bounding box (exact, by LP)."""
    lo, hi = np.full((N + 1, p), -np.inf), np.full((N + 1, p), np.inf)
    names: list[list[str]] = [[] for _ in range(N + 1)]
    stack_: list[tuple[Formula, int, int]] = [(f, 0, 0)] if f is not None else []
    while stack_:
        g, a, b = stack_.pop()
        if isinstance(g, And):
            stack_ += [(g.left, a, b), (g.right, a, b)]
        elif isinstance(g, Always):
            try:
                s_lo, s_hi = interval_steps(g.interval, dt)
            except SpecError:
                continue  # the problem's validator names the bound
            stack_.append((g.operand, a + s_lo, N if s_hi is None else min(b + s_hi, N)))
        elif isinstance(g, Region) and g.name in shared and a <= min(b, N):
            if g.name not in boxes:
                poly = shared[g.name].shrink(rho_d)
                boxes[g.name] = poly.bounding_box() if poly.chebyshev()[1] >= 0 else None  # empty: diagnose's case
            box = boxes[g.name]
            if box is not None:
                steps = slice(a, min(b, N) + 1)
                lo[steps] = np.maximum(lo[steps], box[0])
                hi[steps] = np.minimum(hi[steps], box[1])
                for k in range(a, min(b, N) + 1):
                    names[k].append(g.name)
    return lo, hi, names


def _check_room(owns, layout, systems, x0s, shared, separation: float, rho_d: float, dt: float, N: int) -> None:
    """Refuse a team that cannot keep its separation, where that is a proof: two agents whose starts are closer
    than the separation, or two agents that must both be inside regions (at the same step) no two points of
    which are far enough apart (their bounding boxes, exact, bound every point)."""
    need = required_distance(separation, rho_d)
    y0 = np.array([np.asarray(s.C, float) @ x for s, x in zip(systems, x0s)])
    close = closest_pair(y0, need)
    if close is not None:
        i, j, dist = close
        raise _error(SpecError, f"agents[{j}].x0", f"puts agents {layout[i].name} and {layout[j].name} "
                     f"{dist:.6g} apart at the start (infinity norm of their outputs), closer than the separation "
                     f"{need:g}{' (d + sqrt(2) rho_d)' if rho_d else ''}: no plan can keep them apart")
    p = y0.shape[1]
    boxes: dict = {}
    cached = {}
    for i, own in enumerate(owns):
        if own is not None:
            cached[i] = _required_boxes(own, shared, rho_d, dt, N, p, boxes)
    held = sorted(cached)
    if len(held) < 2:
        return
    lo = np.stack([cached[i][0] for i in held])  # (agents, N+1, p)
    hi = np.stack([cached[i][1] for i in held])
    for a in range(len(held) - 1):
        # the largest distance two points of the boxes can have, per later agent and step
        with np.errstate(invalid="ignore"):
            spread = np.maximum(hi[a][None] - lo[a + 1:], hi[a + 1:] - lo[a][None]).max(axis=2)  # (later, N+1)
        bad = np.argwhere(spread < need - ROOM_TOLERANCE)
        if bad.size:
            b, k = int(bad[0][0]) + a + 1, int(bad[0][1])
            i, j = held[a], held[b]
            regions_i, regions_j = " & ".join(cached[i][2][k]), " & ".join(cached[j][2][k])
            raise _error(SpecError, "separation", f"= {separation:g} cannot hold: at t = {k * dt:g} s agent "
                         f"{layout[i].name} must be in {regions_i} and agent {layout[j].name} in {regions_j}, "
                         f"whose points are at most {float(spread[b - a - 1, k]):.6g} apart (infinity norm), closer "
                         f"than {need:g}{' (d + sqrt(2) rho_d)' if rho_d else ''}")
