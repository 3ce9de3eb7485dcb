"""The synthesis problem: the paper's Problem 1.

Given a system ``x_{k+1} = F(x_k, u_k)``, an initial state ``x_0``, a
trajectory length ``N``, an MTL formula ``phi`` over regions of the output
space, a required robustness ``rho_d`` and the cost

.. math::

    J(u) = \\sum_{k=0}^{N-1} \\| \\mathrm{diag}(R)\\, u_k \\|_1
           \\; (+ \\sum_{k=1}^{N} \\| \\mathrm{diag}(Q) (x_k - x^{ref}_k) \\|_1),

find :math:`\\arg\\min_u J(u)` subject to :math:`\\rho_\\phi(y(u)) \\ge \\rho_d`.
That is the default objective kind ``l1``; ``objective="quadratic"`` and
``objective="max_robustness"`` are the others (:mod:`mtlmilp.objective`).

With the margin semantics this constraint is exactly "``phi`` holds when
every region that occurs positively (safe) is shrunk by ``rho_d`` and every
region that occurs negated (unsafe) is bloated by ``rho_d``" (the paper's
eq. predRobust), and every linear atom ``a.y <= c`` is tightened to
``a.y <= c - rho_d``.  Every encoding and solver of this package works on
that form; every solution is re-checked with :class:`~mtlmilp.logic.Monitor`.

With ``continuous_time=True`` the requirement is over dense time, on the
system's path between samples; the problem still states only that (one
formula, one monitor): :func:`mtlmilp.solve` hands the methods the strengthened
sampled problem of :mod:`mtlmilp.reductions.dense_time` and re-checks every
solution with the dense monitor (:mod:`mtlmilp.logic.dense`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Mapping

import numpy as np

from .errors import SpecError, SystemModelError
from .geometry import Polytope, RegionSchedule
from .logic import Formula, Monitor, check_bounds, check_regions, nnf, parse, polarity
from .logic import horizon as formula_horizon
from .logic.bounds import robustness_cap
from .systems.checks import argument_error, check_weights, check_x0, check_x_ref, float_array, is_real, read_only
from .systems.intersample import check_path_bounded
from .systems.kind import system_kind
from .systems.disturbance import POLICIES, Disturbance
from .systems.linear import DiscreteSystem
from .logic.transform import minimum_horizon, output_names as formula_output_names, seconds_to_steps
from .objective import Objective
from .team import Team
from .team import stack as stack_team

# A solution passes when its recomputed robustness is at least rho_d minus this (times the problem's
# length scale, :attr:`Problem.robustness_tolerance`: the tolerance scales with the problem).
ROBUSTNESS_TOLERANCE = 1e-6

#: Problems whose typical length (:func:`problem_length`) lies in ``[2**SCALE_BAND[0], 2**SCALE_BAND[1]]``
#: are solved as they are; others with their lengths divided by a power of two (:mod:`mtlmilp.reductions.scaling`).
SCALE_BAND = (-7, 13)

#: The typical length a rescaled problem is brought to.
SCALE_TARGET = 8.0


def scale_band() -> tuple[float, float]:
    """The typical lengths (:func:`problem_length`) solved without rescaling, as ``(lo, hi)``."""
    return 2.0 ** SCALE_BAND[0], 2.0 ** SCALE_BAND[1]


def problem_length(problem: "Problem") -> float:
    """The typical length of a problem: the median magnitude of what its formula measures.

    That is the distances of the regions' faces from the origin (``|b_i|``, rows of unit length),
    the bounds of the linear atoms, the outputs of ``x0`` and ``rho_d``; zeros say nothing and are
    left out.  The median, so that one far-away placeholder of an absent region does not decide it.
    ``1.0`` when nothing is known.
    """
    from .logic import regions as formula_regions
    from .logic.ast import LinearPredicate

    values: list[float] = []
    names = formula_regions(problem.formula)
    for name in names:
        values.extend(np.abs(np.asarray(problem.regions[name].b, float)).tolist())
        for _step, poly in (problem.region_history or {}).get(name, ()):
            values.extend(np.abs(np.asarray(poly.b, float)).tolist())
    stack = [problem.formula]
    while stack:
        g = stack.pop()
        if isinstance(g, LinearPredicate):
            values.append(abs(g.bound))
        stack.extend(g.children())
    y0 = np.asarray(problem.x0, float) @ np.asarray(problem.system.C, float).T
    values.extend(np.abs(y0).tolist())
    values.append(abs(problem.rho_d))
    values = sorted(v for v in values if v > 0 and math.isfinite(v))
    if not values:
        return 1.0
    # the median by hand: np.median imports numpy.ma (about 35 ms of start-up)
    mid = len(values) // 2
    return float(values[mid]) if len(values) % 2 else (values[mid - 1] + values[mid]) / 2

#: The longest trajectory (in sample steps) a problem may ask for; beyond it the MILP does not fit in memory.
MAX_HORIZON_STEPS = 100_000


def default_input_names(n_inputs: int) -> tuple[str, ...]:
    """``u0, u1, ...``: how linear atoms name the inputs (``u0 <= 0.5``)."""
    return tuple(f"u{i}" for i in range(n_inputs))


def negative_rho_d_message(rho_d: float) -> str:
    """Why a negative ``rho_d`` is refused (shared by :meth:`Problem.create` and the scenario loader)."""
    return (f"the required robustness rho_d must be >= 0, got {rho_d:g}: a trajectory with negative "
            "robustness violates the formula (rho_d = 0 asks for plain satisfaction)")


def _check_region_history(problem: "Problem", history) -> dict | None:
    """:attr:`Problem.region_history` normalised (integer steps, renamed polytopes), or the error naming it."""
    if not history:
        return None
    if not isinstance(history, Mapping):
        raise SpecError(f"`region_history` must be a mapping of region names, got {type(history).__name__}")
    out: dict[str, tuple[tuple[int, Polytope], ...]] = {}
    for name, entries in history.items():
        if name not in problem.regions:
            raise SpecError(f"`region_history` names region '{name}', which the problem does not have")
        clean = []
        for entry in entries:
            try:
                step, poly = entry
            except (TypeError, ValueError):
                raise SpecError(f"region '{name}': a history entry must be (step, Polytope), got {entry!r:.60}")
            if isinstance(step, bool) or not isinstance(step, (int, np.integer)):
                raise SpecError(f"region '{name}': a history step must be an integer, got {step!r:.40}")
            if not 1 <= int(step) <= problem.horizon_steps:
                raise SpecError(f"region '{name}': history step {step} is outside 1 .. {problem.horizon_steps}")
            if not isinstance(poly, Polytope):
                raise SpecError(f"region '{name}': history entries need a Polytope, got {type(poly).__name__}")
            if poly.dim != problem.system.n_outputs:
                raise SpecError(f"region '{name}' is {poly.dim}-dimensional at step {step}, "
                                f"the system has {problem.system.n_outputs} outputs")
            clean.append((int(step), poly if poly.name == name else poly.renamed(name)))
        steps = [s for s, _ in clean]
        if any(b <= a for a, b in zip(steps, steps[1:])):
            raise SpecError(f"region '{name}': history steps must increase, got {steps}")
        if clean:
            out[name] = tuple(clean)
    return out or None


def is_known_system(system) -> bool:
    return system_kind(system) != "other"


#: id(formula) -> (formula, (dt, region names, output names, input names)) it passed the formula checks
#: with: a replace() that keeps the formula (the controller's with_regions / with_fixed_inputs every
#: step) does not walk and print it again.  The formula is held, so its id is not reused meanwhile.
_FORMULAS_CHECKED: dict[int, tuple[Formula, tuple]] = {}


def _problem_iv(problem: "Problem") -> None:
    """Validate every field of ``problem`` and normalise its arrays (the only validator of a Problem).

    Runs in ``__post_init__``, so :meth:`Problem.create`, direct construction and
    :func:`dataclasses.replace` all pass through it; the encoders and methods trust its result.
    """
    set_ = object.__setattr__
    system = problem.system
    # the package's own models first: a runtime Protocol check costs more than the rest of a replace()
    if not is_known_system(system) and not isinstance(system, DiscreteSystem):
        missing = [a for a in ("dt", "n_states", "n_inputs", "n_outputs", "output_names", "C", "state_lower",
                               "state_upper", "input_lower", "input_upper", "output_bounds") if not hasattr(system, a)]
        raise argument_error(SystemModelError, "system", f"must be a LinearSystem or MLDSystem (the DiscreteSystem "
                                                          f"protocol), got {type(system).__name__} (it has no "
                                                          f"`{missing[0] if missing else '?'}`)")
    formula = problem.formula
    if not isinstance(formula, Formula):
        raise SpecError(f"`formula` must be a Formula or its text, got {type(formula).__name__}")
    regions = problem.regions
    if not isinstance(regions, Mapping):
        raise SpecError(f"`regions` must be a mapping of names to Polytope, got {type(regions).__name__}")
    for key, poly in regions.items():
        if not isinstance(poly, Polytope):
            raise SpecError(f"region '{key}' must be a Polytope, got {type(poly).__name__}")
        if poly.dim != system.n_outputs:
            raise SpecError(f"region '{key}' is {poly.dim}-dimensional, the system has {system.n_outputs} outputs")
    dt = float(system.dt)
    names = tuple(system.output_names)
    inputs = default_input_names(system.n_inputs)  # atoms may read the inputs too (u0 <= 0.5)
    context = (dt, frozenset(regions), names, inputs)
    seen = _FORMULAS_CHECKED.get(id(formula))
    if seen is None or seen[0] is not formula or seen[1] != context:
        _check_formula_numbers(formula)
        check_regions(formula, regions)
        check_bounds(formula, dt)
        for out in sorted(formula_output_names(formula)):
            if out not in names and out not in inputs:
                raise SpecError(f"unknown output '{out}' in the formula (outputs: {', '.join(names)}; "
                                f"inputs: {', '.join(inputs)})")
        if len(_FORMULAS_CHECKED) >= 64:
            _FORMULAS_CHECKED.clear()
        _FORMULAS_CHECKED[id(formula)] = (formula, context)
    rho_d = problem.rho_d
    if not (is_real(rho_d) and math.isfinite(rho_d)):
        raise SpecError(f"the required robustness rho_d must be a finite number, got {rho_d!r}")
    if rho_d < 0:
        raise SpecError(negative_rho_d_message(rho_d))
    set_(problem, "rho_d", float(rho_d))
    steps = problem.horizon_steps
    if not (isinstance(steps, (int, np.integer)) and not isinstance(steps, (bool, np.bool_))):
        raise SpecError(f"`horizon_steps` must be an integer number of steps, got {steps!r}")
    if steps < 1:
        raise SpecError("the horizon must be at least one sample step")
    if steps > MAX_HORIZON_STEPS:
        raise SpecError(f"the horizon is {float(steps):.4g} steps of dt = {dt:g} s; "
                        f"at most {MAX_HORIZON_STEPS} are supported")
    set_(problem, "horizon_steps", int(steps))
    set_(problem, "x0", check_x0(system, problem.x0))
    set_(problem, "input_weights", check_weights(problem.input_weights, system.n_inputs, "input_weights"))
    set_(problem, "state_weights", check_weights(problem.state_weights, system.n_states, "state_weights"))
    set_(problem, "x_ref", check_x_ref(problem.x_ref, system.n_states, int(steps)))
    if problem.fixed_inputs is not None:
        u = float_array(problem.fixed_inputs, "fixed_inputs")
        if u.ndim != 2 or u.shape[1] != system.n_inputs:
            raise argument_error(SystemModelError, "fixed_inputs", f"has shape {u.shape}, expected "
                                                                    f"(i, {system.n_inputs})")
        if u.shape[0] > steps:
            raise SystemModelError(f"{u.shape[0]} fixed inputs, but the horizon has only {steps} steps")
        if not np.all(np.isfinite(u)):
            raise argument_error(SystemModelError, "fixed_inputs", "must be finite")
        set_(problem, "fixed_inputs", read_only(u) if u.shape[0] else None)
    set_(problem, "region_history", _check_region_history(problem, problem.region_history))
    if not isinstance(problem.objective, Objective):
        raise SpecError(f"`objective` must be an Objective (or a kind name through Problem.create), "
                        f"got {type(problem.objective).__name__}")
    if not isinstance(problem.name, str):
        raise SpecError(f"`name` must be a string, got {type(problem.name).__name__}")
    if problem.team is not None:
        _check_team(problem.team, system)


def _check_robust(problem: "Problem") -> None:
    """The rules of ``disturbance``, ``robust`` and ``policy`` (each refusal one line that says why)."""
    dist = problem.disturbance
    if dist is not None:
        if not isinstance(dist, Disturbance):
            raise SpecError(f"`disturbance` must be a mtlmilp.systems.Disturbance, got {type(dist).__name__}")
        dist.check_system(problem.system.n_states)
    if not isinstance(problem.robust, (bool, np.bool_)):
        raise SpecError(f"`robust` must be true or false, got {problem.robust!r}")
    if problem.policy not in POLICIES:
        raise SpecError(f"`policy` must be one of {', '.join(POLICIES)}, got {problem.policy!r}")
    if not problem.robust:
        return
    if dist is None:
        raise SpecError("robust synthesis needs a disturbance: give disturbance=Disturbance(E, lower, upper) "
                        "(a scenario's [disturbance] table)")
    if system_kind(problem.system) != "linear":
        raise SpecError("robust synthesis supports linear systems only (an MLD system's switching is not "
                        "affine in the disturbance)")
    if problem.continuous_time:
        raise SpecError("robust synthesis is judged at the samples: it cannot be combined with continuous_time")
    if problem.uses_inputs:
        raise SpecError("robust synthesis: predicates on inputs are not supported (the inputs depend on the "
                        "disturbance); use output predicates")
    if problem.objective.maximises_robustness:
        raise SpecError("robust synthesis: objective max_robustness is not supported; use l1 or quadratic")


def _check_team(team, system) -> None:
    """A team layout must tile the stacked system's states, inputs and outputs."""
    if not isinstance(team, Team):
        raise SpecError(f"`team` must be a mtlmilp.team.Team, got {type(team).__name__}")
    last = team.agents[-1] if team.agents else None
    sizes = (system.n_states, system.n_inputs, system.n_outputs)
    if last is None or (last.states[1], last.inputs[1], last.outputs[1]) != sizes:
        raise SpecError(f"`team` does not tile the system's (states, inputs, outputs) = {sizes}")


def _check_formula_numbers(formula: Formula) -> None:
    """Coefficients and bounds of linear atoms within the parser's magnitude cap (also for formulas built in code)."""
    from .logic.ast import LinearPredicate
    from .logic.parser import MAX_FORMULA_NUMBER

    stack = [formula]
    while stack:
        g = stack.pop()
        if isinstance(g, LinearPredicate):
            values = [c for _, c in g.terms] + [g.bound]
            if not all(math.isfinite(v) for v in values):
                raise SpecError(f"'{g}' has a number that is not finite")
            big = [v for v in values if abs(v) > MAX_FORMULA_NUMBER]
            if big:
                raise SpecError(f"'{g}': the number {big[0]:g} is too large (at most {MAX_FORMULA_NUMBER:g} in "
                                "magnitude)")
        stack.extend(g.children())


@dataclass(frozen=True)
class Problem:
    """A synthesis problem; build it with :meth:`Problem.create`, which validates everything.

    Attributes
    ----------
    system : LinearSystem or MLDSystem
    x0 : numpy.ndarray
    formula : Formula
        As given; :attr:`normal_form` is its negation normal form (what the encoders read).
    regions : dict of str to Polytope
    horizon_steps : int
        ``N``: the trajectory is ``x_0 .. x_N``, the inputs ``u_0 .. u_{N-1}``.
    rho_d : float
        Required robustness (margin semantics).
    input_weights, state_weights, x_ref : cost terms (see the module docstring).
    name : str
    fixed_inputs : numpy.ndarray, shape (i, m), optional
        Inputs ``u_0 .. u_{i-1}`` that are already applied (receding-horizon
        control): their columns are fixed, so the past trajectory is fixed and
        the formula is judged on past and plan together (the paper's Algorithm 2).
    region_history : mapping of str to tuple of (int, Polytope), optional
        Regions that were different earlier (a world that changes over time): see
        :class:`~mtlmilp.geometry.RegionSchedule`.  ``regions`` are then the regions from
        their last change on, and the formula's atoms at earlier steps use the polytopes
        they had then.  Set it with :meth:`with_region_history`.
    objective : Objective
        What is optimised (:mod:`mtlmilp.objective`); default ``l1``.
    continuous_time : bool
        Require ``rho_d`` over dense time (between samples too); :func:`mtlmilp.solve` reduces it to a
        sampled problem (:mod:`mtlmilp.reductions.dense_time`).
    path_system : LinearSystem, optional
        The system whose continuous-time path runs between the samples when
        it is not ``system`` itself (the receding-horizon controller's model
        with disturbance inputs); default ``system``.
    team : Team, optional
        Set by :meth:`multi_agent`: the agents' names and where each lives in the stacked
        states, inputs and outputs (:class:`mtlmilp.team.Team`), so results split per agent.
    disturbance : Disturbance, optional
        ``x_{k+1} = A x_k + B u_k + E w_k`` with ``w_k`` in a box (:mod:`mtlmilp.systems.disturbance`);
        read only by robust synthesis (a plain solve plans for ``w = 0``).
    robust : bool
        Plan a disturbance-feedback policy whose trajectory meets ``rho_d`` and every bound for *every*
        disturbance in the box (:mod:`mtlmilp.solvers.robust`); needs ``disturbance``.
    policy : {"affine", "open-loop"}
        The policy class of robust synthesis: ``u_k = v_k + sum_{j<k} K_kj w_j``, or ``K = 0``.
        With ``fixed_inputs`` (``i`` rows, a receding-horizon re-plan) steps ``0 .. i-1`` are history: their
        inputs are given and their disturbances already acted (the measured past; the controller carries them
        as fixed disturbance inputs), so only ``w_i .. w_{N-1}`` range over the box and the policy feeds back
        ``w_j`` for ``j >= i`` only.
    """

    system: DiscreteSystem
    x0: np.ndarray
    formula: Formula
    regions: Mapping[str, Polytope]
    horizon_steps: int
    rho_d: float = 0.0
    input_weights: np.ndarray | None = None
    state_weights: np.ndarray | None = None
    x_ref: np.ndarray | None = None
    name: str = ""
    fixed_inputs: np.ndarray | None = None
    region_history: Mapping[str, tuple[tuple[int, Polytope], ...]] | None = None
    objective: Objective = field(default_factory=Objective)
    continuous_time: bool = False
    path_system: DiscreteSystem | None = field(default=None, repr=False, compare=False)
    team: "Team | None" = field(default=None, repr=False, compare=False)
    disturbance: Disturbance | None = field(default=None, repr=False, compare=False)
    robust: bool = False
    policy: str = "affine"
    normal_form: Formula = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        _problem_iv(self)
        _check_robust(self)
        object.__setattr__(self, "normal_form", nnf(self.formula))
        if not isinstance(self.continuous_time, (bool, np.bool_)):
            raise SpecError(f"`continuous_time` must be true or false, got {self.continuous_time!r}")
        if self.continuous_time:
            if self.uses_inputs:
                raise SpecError("continuous_time: predicates on inputs are not supported (the input is held "
                                "between samples); use output predicates")
            check_path_bounded(self.continuous_system)  # what the strengthening will need, named now
        if self.objective.maximises_robustness:
            if self.continuous_time:
                raise SpecError("continuous_time: objective max_robustness is not supported (it would maximise "
                                "the strengthened sampled formula); use l1 or quadratic")
            self.robustness_cap()  # an unbounded robustness is an error now, not at solve time

    @classmethod
    def create(
        cls,
        system,
        x0,
        formula: Formula | str,
        regions: Mapping[str, Polytope] | None = None,
        *,
        rho_d: float = 0.0,
        horizon: float | None = None,
        input_weights=None,
        state_weights=None,
        x_ref=None,
        name: str = "",
        objective: "Objective | str | None" = None,
        penalty: str | None = None,
        rho_max: float | None = None,
        continuous_time: bool = False,
        team: "Team | None" = None,
        disturbance: Disturbance | None = None,
        robust: bool = False,
        policy: str = "affine",
    ) -> "Problem":
        """Validate and build a problem.

        Parameters
        ----------
        system : DiscreteSystem
            A :class:`~mtlmilp.systems.LinearSystem` or :class:`~mtlmilp.systems.MLDSystem`.
        x0 : array_like, shape (n,)
            The initial state, within the state bounds.
        formula : Formula or str
            The MTL specification (text is parsed).
        regions : mapping of str to Polytope, optional
            The regions the formula names (in the output space); each is renamed to its key.
        rho_d : float
            The required robustness, ``>= 0`` (margin semantics: safe regions shrink and unsafe
            ones grow by it).
        horizon : float, optional
            In seconds.  Needed when the formula has an unbounded operator;
            otherwise the formula's own horizon is used, and a longer one may
            be given (a shorter one is an error).
        input_weights : float or array_like, shape (m,), optional
            ``R`` of the cost; default all ones.
        state_weights : float or array_like, shape (n,), optional
            ``Q`` of the optional tracking term.
        x_ref : array_like, shape (n,) or (N + 1, n), optional
            The tracking reference (default zero).
        name : str
            Shown in reports.
        objective : {"l1", "quadratic", "max_robustness"} or Objective, optional
            What to optimise (default ``"l1"``, the paper's cost); see
            :mod:`mtlmilp.objective`.
        penalty : {"l1", "quadratic"}, optional
            With ``objective="max_robustness"``: subtract this cost of the
            inputs (weights ``input_weights``, default ones).
        rho_max : float, optional
            With ``objective="max_robustness"``: cap the maximised robustness.
            Needed when the formula's robustness has no finite bound.
        continuous_time : bool
            Require ``rho_d`` between samples too, on the system's true path
            (exact ZOH for a continuous-time model, straight chords for a
            system known only in discrete time); see :mod:`mtlmilp.reductions.dense_time`.
        team : Team, optional
            The layout of a stacked team (set by :meth:`multi_agent`).
        disturbance : Disturbance, optional
            ``E w_k`` added to the dynamics, ``w_k`` in a box (used by robust synthesis).
        robust : bool
            Synthesise a policy that meets ``rho_d`` for every disturbance (needs ``disturbance``).
        policy : {"affine", "open-loop"}
            Robust synthesis's policy class (default disturbance feedback, ``affine``).

        Returns
        -------
        Problem
            Validated by the one validator that every construction passes through.

        Raises
        ------
        SpecError, SystemModelError
            The message names the argument and the rule (``max_robustness`` with an
            unbounded robustness and no ``rho_max``: the message names the formula).
        """
        if not isinstance(system, DiscreteSystem):
            raise argument_error(SystemModelError, "system", f"must be a LinearSystem or MLDSystem (the "
                                                              f"DiscreteSystem protocol), got {type(system).__name__}")
        if isinstance(formula, str):
            formula = parse(formula)
        if not isinstance(formula, Formula):
            raise SpecError(f"`formula` must be a Formula or its text, got {type(formula).__name__}")
        if regions is not None and not isinstance(regions, Mapping):
            raise SpecError(f"`regions` must be a mapping of names to Polytope, got {type(regions).__name__}")
        for key, poly in dict(regions or {}).items():
            if not isinstance(poly, Polytope):
                raise SpecError(f"region '{key}' must be a Polytope, got {type(poly).__name__}")
        regions = {k: (v if v.name == k else v.renamed(k)) for k, v in dict(regions or {}).items()}
        dt = float(system.dt)
        check_regions(formula, regions)
        check_bounds(formula, dt)
        own = formula_horizon(formula)
        if horizon is None:
            if math.isinf(own):
                raise SpecError("the formula has an unbounded operator: give the horizon in seconds")
            steps = seconds_to_steps(own, dt, "horizon")
        else:
            if not is_real(horizon) or not math.isfinite(horizon):
                raise SpecError(f"the horizon must be a finite number of seconds, got {horizon!r}")
            horizon = float(horizon)
            steps = seconds_to_steps(float(horizon), dt, "horizon")
            need = own if not math.isinf(own) else minimum_horizon(formula)
            if steps < seconds_to_steps(need, dt, "horizon"):
                raise SpecError(f"the horizon {float(horizon):g} s is shorter than the formula's horizon {need:g} s")
        goal = Objective.of(objective)
        if penalty is not None or rho_max is not None:
            if goal.kind != "max_robustness":
                what = "penalty" if penalty is not None else "rho_max"
                raise SpecError(f"`{what}` applies to objective 'max_robustness' only, not {goal.kind!r}")
            goal = Objective(goal.kind, penalty if penalty is not None else goal.penalty,
                             rho_max if rho_max is not None else goal.rho_max)
        return cls(system=system, x0=x0, formula=formula, regions=regions, horizon_steps=steps, rho_d=rho_d,
                   input_weights=input_weights, state_weights=state_weights, x_ref=x_ref, name=name,
                   objective=goal, continuous_time=continuous_time, team=team, disturbance=disturbance,
                   robust=robust, policy=policy)

    @classmethod
    def multi_agent(cls, agents, regions=None, formula=None, separation=None, **options) -> "Problem":
        """A team of agents as one stacked problem (:func:`mtlmilp.team.stack` stacks it and documents it).

        ``agents`` is a sequence of :class:`mtlmilp.team.Agent` (name, x0, optional own system and
        formula over the shared ``regions``); ``formula`` is the joint requirement over qualified
        names (``F[0,10] (r1.goal & r2.goal)``); ``separation = d`` keeps every pair at
        infinity-norm distance ``>= d``.  ``options``: ``system`` (the default model), ``rho_d``,
        ``horizon``, ``input_weights``, ``state_weights``, ``x_ref``, ``name``, ``objective``,
        ``penalty``, ``rho_max``, ``continuous_time``.  The result carries :attr:`team`.
        """
        return cls.create(**stack_team(agents, regions, formula, separation, **options))

    def __repr__(self) -> str:
        name = f"name={self.name!r}, " if self.name else ""
        fixed = "" if self.fixed_inputs is None else f", fixed_inputs={self.fixed_inputs.shape[0]}"
        return (f"Problem({name}formula={str(self.formula)!r}, system={self.system!r}, "
                f"horizon_steps={self.horizon_steps}, rho_d={self.rho_d:g}, regions={sorted(self.regions)}{fixed})")

    # --- derived ----------------------------------------------------------
    @property
    def dt(self) -> float:
        return float(self.system.dt)

    @property
    def output_names(self) -> tuple[str, ...]:
        return tuple(self.system.output_names)

    @property
    def times(self) -> np.ndarray:
        return np.arange(self.horizon_steps + 1) * self.dt

    @property
    def unsafe_regions(self) -> frozenset[str]:
        return polarity(self.formula)[1]

    @property
    def length_scale(self) -> float:
        """The power of two the problem's lengths are divided by for the solvers (1.0 for ordinary sizes).

        See :mod:`mtlmilp.reductions.scaling`: ``1.0`` when :func:`problem_length` is in :func:`scale_band`,
        else ``2**round(log2(length / 8))``.
        """
        length = problem_length(self)
        lo, hi = scale_band()
        if lo <= length <= hi:
            return 1.0
        return float(2.0 ** round(math.log2(length / SCALE_TARGET)))

    @property
    def robustness_tolerance(self) -> float:
        """How far below ``rho_d`` a recomputed robustness may be and still pass: 1e-6 per unit of
        :attr:`length_scale` (a problem in micrometres is checked in micrometres)."""
        return ROBUSTNESS_TOLERANCE * self.length_scale

    @property
    def region_schedule(self) -> RegionSchedule:
        """The regions per step (:attr:`regions` at every step unless :attr:`region_history` says otherwise)."""
        return RegionSchedule(self.regions, self.region_history)

    @property
    def input_names(self) -> tuple[str, ...]:
        """The names linear atoms use for the inputs: ``u0, u1, ...`` (an output of the same name wins)."""
        return default_input_names(self.system.n_inputs)

    @property
    def uses_inputs(self) -> bool:
        """The formula has a predicate on an input (``u0 <= 0.5``, as stlpy's ``D`` matrix allows)."""
        return bool(formula_output_names(self.formula) - set(self.output_names))

    @property
    def signal_names(self) -> tuple[str, ...]:
        """Names of the columns the formula is judged on: the outputs, then the inputs when it reads any.

        The signal at step ``k`` is ``(y_k, u_k)``; at the last step ``N`` there is no new input and
        the signal holds ``u_{N-1}`` (zero-order hold to the end of the horizon).  Regions live in
        the output columns.
        """
        return self.output_names + self.input_names if self.uses_inputs else self.output_names

    def signal(self, y: np.ndarray, u: np.ndarray | None) -> np.ndarray:
        """The columns :meth:`monitor` reads: ``y``, with the inputs ``u`` (held at step ``N``) appended
        when the formula reads them."""
        y = np.asarray(y, dtype=float)
        if not self.uses_inputs:
            return y
        u = np.asarray(u, dtype=float).reshape(-1, self.system.n_inputs)[:, : self.system.n_inputs]
        if not len(u):  # nothing applied yet (a run stopped before its first step)
            u = np.zeros((1, self.system.n_inputs))
        held = np.vstack([u, np.repeat(u[-1:], max(len(y) - len(u), 0), axis=0)])[: len(y)]
        return np.hstack([y, held])

    def robustness_cap(self) -> float:
        """``max_robustness``: the upper end of the maximised robustness (see :mod:`mtlmilp.logic.bounds`)."""
        return robustness_cap(self)

    def with_objective(self, objective: "Objective | str", **options) -> "Problem":
        """The same problem with another objective (``options``: ``penalty``, ``rho_max``)."""
        goal = Objective.of(objective)
        if options:
            goal = Objective(goal.kind, **{"penalty": goal.penalty, "rho_max": goal.rho_max, **options})
        return replace(self, objective=goal)  # checked in __post_init__

    @property
    def continuous_system(self):
        """The system whose path between samples the dense check follows (:attr:`path_system` or :attr:`system`)."""
        return self.path_system if self.path_system is not None else self.system

    def monitor(self, regions: Mapping[str, Polytope] | None = None, semantics: str = "margin") -> Monitor:
        """The robustness monitor of the formula (:attr:`normal_form`, with the region history, if any),
        over :meth:`signal` (regions on the outputs); windows are cut at the horizon ``N``."""
        mon = Monitor(self.normal_form, regions or self.region_schedule, self.dt, self.signal_names, semantics,
                      n_outputs=len(self.output_names) if self.uses_inputs else None)
        if mon.horizon_steps is not None and mon.horizon_steps > self.horizon_steps:
            # create() refuses a horizon shorter than the formula's; a reduced problem's formula (the
            # dense-time strengthening) can count a step past N syntactically without reading past y_N
            mon.horizon_steps = self.horizon_steps
        return mon

    def sampled_monitor(self, semantics: str = "margin") -> Monitor:
        """The same as :meth:`monitor` (a problem has one formula; kept for callers of the old name)."""
        return self.monitor(semantics=semantics)

    def dense_robustness(self, x: np.ndarray, u: np.ndarray, y: np.ndarray | None = None):
        """The dense-time robustness bound of a trajectory (:func:`mtlmilp.logic.dense.dense_robustness`).

        Every step and every piece between samples is judged against the world as it was then
        (:attr:`region_schedule`).  ``None`` for a formula with predicates on inputs (not supported between samples).
        """
        from .continuous import dense_robustness_of

        if self.uses_inputs:
            return None
        return dense_robustness_of(nnf(self.formula), self.region_schedule, self.continuous_system, x, u, y,
                                   self.output_names)

    def with_regions(self, regions: Mapping[str, Polytope]) -> "Problem":
        """The same problem with some regions replaced at every step (their history, if any, is dropped)."""
        merged = {**self.regions, **{k: (v if v.name == k else v.renamed(k)) for k, v in regions.items()}}
        history = {k: v for k, v in (self.region_history or {}).items() if k not in regions} or None
        return replace(self, regions=merged, region_history=history)

    def with_region_history(self, history: Mapping[str, object] | None) -> "Problem":
        """The same problem where region ``name`` was other polytopes before: see :attr:`region_history`.

        Raises
        ------
        SpecError
            A name the problem has no region for, a step outside ``1 .. N``, steps not increasing,
            or a polytope of the wrong dimension.
        """
        return replace(self, region_history=history or None)  # type: ignore[arg-type]  # the validator checks and converts it

    def with_fixed_inputs(self, inputs) -> "Problem":
        """The same problem with the first ``len(inputs)`` inputs fixed (the past of Algorithm 2)."""
        u = np.asarray(inputs, dtype=float).reshape(-1, self.system.n_inputs)
        if u.shape[0] > self.horizon_steps:
            raise SystemModelError(f"{u.shape[0]} fixed inputs, but the horizon has only {self.horizon_steps} steps")
        return replace(self, fixed_inputs=u if u.shape[0] else None)

    def outputs(self, x: np.ndarray) -> np.ndarray:
        """Output trajectory ``y_k = C x_k`` (for MLD systems without feed-through)."""
        return np.asarray(x) @ np.asarray(self.system.C).T
