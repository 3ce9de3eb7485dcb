"""The fixed past of a receding-horizon step: a plan simulated and judged with it, and what it allows.

At step ``i`` the outputs ``y_0 .. y_i`` are measured and the inputs ``u_0 .. u_{i-1}`` applied: the
step's problem fixes them (:meth:`Problem.with_fixed_inputs`).  :func:`simulate` and :func:`evaluate`
run a sequence of model inputs on that problem, the fixed past included.  :class:`PastJudge` judges the
measured past at what it allows: when the past alone keeps ``rho_d`` out of reach (a measurement a
millimetre off a plan at ``rho_d``), the step plans with the past judged at the best robustness any
continuation can have and the plan ahead still at ``rho_d`` (docs/conventions.md, "Measurement error").
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import cast

import numpy as np

from ..errors import ControllerError
from ..geometry import Polytope
from ..logic import Formula, LinearPredicate, Monitor, Not, Region
from ..problem import Problem
from ..systems.kind import is_linear
from ..systems.linear import DiscreteSystem, LinearSystem
from .records import _atom_text
from .world import absent_region

__all__ = ["Past", "PastJudge", "evaluate", "linear_model", "simulate"]


def linear_model(system: DiscreteSystem) -> LinearSystem:
    """``system`` as the linear model ``x_{k+1} = A x_k + B u_k`` the controller needs, or a ControllerError.

    The controller simulates its model, augments it with a disturbance input and brakes on it, which
    needs ``A`` and ``B``: a hybrid (MLD) model has neither.
    """
    if not is_linear(system):
        raise ControllerError(f"the receding-horizon controller needs a linear model (x+ = A x + B u), "
                              f"got a {type(system).__name__}")
    return system


def simulate(Pi: Problem, u_full: np.ndarray, n_model_inputs: int) -> tuple[np.ndarray, np.ndarray]:
    """States and full input matrix of the fixed-past problem with the model inputs ``u_full`` (N, m)."""
    sysm = linear_model(Pi.system)
    U = np.zeros((Pi.horizon_steps, sysm.n_inputs))
    U[:, :n_model_inputs] = u_full
    if Pi.fixed_inputs is not None:
        U[: Pi.fixed_inputs.shape[0]] = Pi.fixed_inputs
    return sysm.simulate(Pi.x0, U), U


def evaluate(Pi: Problem, u_full: np.ndarray, n_model_inputs: int,
             monitor: Monitor | None = None) -> tuple[np.ndarray, np.ndarray, float]:
    """Simulate the fixed-past problem with the model inputs ``u_full`` (N, m); states, inputs and robustness."""
    x, U = simulate(Pi, u_full, n_model_inputs)
    rob = (monitor or Pi.monitor()).evaluate(Pi.signal(Pi.outputs(x), U), witness=False).value
    return x, U, rob


@dataclass(frozen=True)
class Past:
    """A measured past that keeps ``rho_d`` out of reach (:meth:`PastJudge.judge`)."""

    cap: float                # the best robustness any continuation can reach
    step: int | None          # where the past decides it (the monitor's witness)
    atom: str
    problem: Problem          # the step's problem with the past judged at ``cap`` (or as it is)
    monitor: Monitor          # of the true problem (the record's robustness)
    moved: bool

    def describe(self, P: Problem) -> str:
        where = "" if self.step is None else f" at t = {self.step * P.dt:g} s ('{self.atom}')"
        if self.cap < 0:
            return f"the measured past violates the formula (robustness {self.cap:.4g}{where})"
        how = ("the past was judged at that margin, the plan ahead at rho_d" if self.moved else
               "a region of both polarities or a linear atom decides it: the past keeps rho_d")
        return (f"the measured past allows robustness {self.cap:.4g} < rho_d = {P.rho_d:g} "
                f"(short by {P.rho_d - self.cap:.3g}{where}); {how}")


class PastJudge:
    """Judges the measured past of every step of one run; keeps the moved regions from step to step.

    Parameters
    ----------
    problem : Problem
        The full-horizon problem (``rho_d``, ``N``, its tolerance).
    safe, unsafe : frozenset of str
        The formula's regions by polarity (:func:`mtlmilp.logic.polarity`).
    """

    def __init__(self, problem: Problem, safe: frozenset[str], unsafe: frozenset[str]) -> None:
        self.problem = problem
        self.safe, self.unsafe = safe, unsafe
        self._inradius: dict[Polytope, float] = {}
        self._moved: dict[tuple[Polytope, float, bool], Polytope] = {}

    def judge(self, i: int, Pi: Problem, u_applied: np.ndarray) -> Past | None:
        """The measured past as the measurements allow: ``None`` when it does not keep ``rho_d`` out of reach.

        The past is fixed: the outputs ``y_0 .. y_i`` are measured and the inputs ``u_0 .. u_{i-1}``
        applied (``u_applied``, the model inputs of the run).  An upper bound of the robustness of *every*
        continuation is the monitor's value with every future atom instance (outputs at ``k > i``, inputs
        at ``k >= i``) set to ``+inf`` (min/max are monotone).  When that bound ``rho_p`` is in
        ``[0, rho_d)`` the past alone rules ``rho_d`` out, typically by a measurement a millimetre off a
        plan that sat exactly at ``rho_d``.  The step then plans on the same problem with the past judged
        at ``rho_p`` and the future at ``rho_d``: on steps ``0 .. i`` every region is moved by
        ``delta = rho_d - rho_p`` (a safe one bloated, an unsafe one shrunk; rows have unit length, so
        every margin there gains exactly ``delta``), so ``rho_d`` on the moved regions is ``rho_p`` on the
        past.  A region that is both safe and unsafe, or a linear atom, cannot be moved one way: it keeps
        ``rho_d`` (and a step that then cannot meet it plans the most robust continuation).  In
        continuous-time mode the strengthened formula's atoms are fixed when the problem is built:
        nothing is moved.  A past below 0 violates the formula: it is reported, and the fallbacks forgive
        it (``fallback="rest"``).
        """
        P = self.problem
        if P.rho_d <= 0 or Pi.continuous_time:
            return None
        m = P.system.n_inputs
        x, U = simulate(Pi, u_applied, m)  # the past and any continuation (the bound ignores the latter)
        mon = Pi.monitor()
        sig = Pi.signal(Pi.outputs(x), U)
        signals = mon.evaluate(sig, witness=False).signals
        outputs = set(Pi.output_names)
        atoms: dict[Formula, np.ndarray] = {}
        for node in mon.nodes:
            if isinstance(node, (Region, Not)):
                first = i + 1
            elif isinstance(node, LinearPredicate):
                first = i + 1 if set(node.names) <= outputs else i
            else:
                continue
            free = np.array(signals[node], dtype=float)
            free[first:] = math.inf
            atoms[node] = free
        bound = mon.evaluate(sig, witness=True, atom_signals=atoms)
        cap = float(bound.value)
        if not cap < P.rho_d - P.robustness_tolerance:
            return None
        w = bound.critical
        step = None if w is None else int(w.step)
        atom = "" if w is None else _atom_text(w)
        if cap < 0:
            return Past(cap, step, atom, Pi, mon, moved=False)
        # a hair more than the shortfall, so that the past's deciding atom is not exactly on the threshold
        tol = P.robustness_tolerance
        delta = min(P.rho_d - cap + tol, P.rho_d)
        # Only the past instances in [cap, rho_d) change truth at the threshold rho_d when moved by delta:
        # a region is moved on the past segments that hold one (fewer new polytopes for the solvers).
        touched: dict[str, np.ndarray] = {}
        for node in mon.nodes:
            if isinstance(node, (Region, Not)):
                name = node.name if isinstance(node, Region) else cast(Region, node.operand).name  # ! on a region
                v = np.asarray(signals[node][: i + 1])
                hit = (v >= cap - tol) & (v < P.rho_d)
                touched[name] = hit | touched[name] if name in touched else hit
        history = dict(Pi.region_history or {})
        schedule = Pi.region_schedule
        T = P.horizon_steps + 1
        y_past = Pi.outputs(x[: i + 1])
        moved = False
        for name in sorted((self.safe | self.unsafe) - (self.safe & self.unsafe)):
            past_hit = touched.get(name)
            if past_hit is None or not past_hit.any():
                continue
            safe = name in self.safe
            pieces = []
            for a, b, poly in schedule.segments(name, T):
                if a <= i:
                    stop = min(b, i + 1)
                    past_poly = poly
                    if past_hit[a:stop].any():
                        past_poly = self._moved_polytope(name, poly, delta, cap, safe, y_past[a:stop])
                    pieces.append((stop, past_poly))
                    moved |= past_poly is not poly
                if b > i + 1:
                    pieces.append((b, poly))
            history[name] = tuple(pieces[:-1])  # the last piece is the current polytope (steps i+1 .. N)
        history = {k: v for k, v in history.items() if v}
        return Past(cap, step, atom, Pi.with_region_history(history) if moved else Pi, mon, moved=moved)

    def _moved_polytope(self, name: str, poly: Polytope, delta: float, cap: float, safe: bool,
                        y_past: np.ndarray) -> Polytope:
        """``poly`` on the past samples ``y_past``: bloated by ``delta`` (safe) or shrunk by it (unsafe).

        The same object for the same request, so that the per-polytope caches of the solvers and the
        monitor keep working from step to step.  An unsafe region no larger than ``delta`` (its inradius)
        would be emptied: if every one of those samples is at least ``cap`` outside it, ``!name`` holds
        there at the past's margin whatever the region is, so it is replaced by the region that is not
        there (:func:`~mtlmilp.control.world.absent_region`); otherwise it is left as it is (the past
        keeps ``rho_d`` there).
        """
        key = (poly, delta, safe)
        out = self._moved.get(key)
        if out is not None:
            return out
        if not safe:
            radius = self._inradius.get(poly)
            if radius is None:
                radius = self._inradius[poly] = float(poly.chebyshev()[1])
            if not radius > delta + 1e-9 * max(1.0, abs(delta)):  # decided by the samples: not cached
                if len(y_past) and np.all(-np.asarray(poly.margin(y_past)) >= cap):
                    return absent_region(self.problem, name)
                return poly
        out = self._moved[key] = poly.bloat(delta) if safe else poly.shrink(delta)
        return out
