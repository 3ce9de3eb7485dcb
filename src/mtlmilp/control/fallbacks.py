"""What a receding-horizon step applies when no fresh plan can be: the controller always has an input.

After a proof that no continuation meets ``rho_d`` (``status="infeasible"``), with a past that violates
the formula, a plan for *the rest* of it (``rest``: the same problem with every unsafe region forgiven at
the steps already done; an obstacle the robot was in cannot be undone, the goal can still be reached).
Then the most robust continuation (``max_robustness``: the continuation that maximises
``min(rho, rho_d)``, of the rest after a violation), so that a step that cannot keep ``rho_d`` ahead
still drives the best it can.  Both are verified plans, solved with what is left of the step's budget.

Otherwise, or when neither is found, of the method's own last iterate (unverified: the paper's example
drives on such iterates), the previous plan and braking at every step, the one with the highest
robustness (past forgiven) **among those that keep clear of every known unsafe region** (bloated by
``rho_d``) from the next step on.  If none does, a plan that only avoids the unsafe regions
(``avoid``); if that fails too, the candidate that comes least deep into an obstacle.  A stale plan is
never replayed into an obstacle the controller knows about.

:class:`Fallbacks` decides *what* to apply (a :class:`Fallback`); the controller keeps the clock, the
budget and the solver call (``solve_within``), and makes the step's record.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Callable

import numpy as np

from ..errors import MtlMilpError
from ..logic import Formula, Monitor, parse
from ..objective import Objective
from ..problem import Problem
from ..result import SynthesisResult
from ..solvers.registry import check
from ..status import Status
from .brake import brake_input
from .past import evaluate, linear_model
from .records import StepStatus
from .world import absent_region

__all__ = ["MAX_ROBUST_PENALTY", "Fallback", "Fallbacks", "SolveWithin"]

#: The most robust continuation keeps the input cost as a tie-break worth at most this share of ``rho_d``.
MAX_ROBUST_PENALTY = 1e-3

#: ``solve_within(problem, method)``: a verified plan of ``problem`` within what is left of the step's
#: budget (``method`` ``None``: the controller's), or ``None``.
SolveWithin = Callable[[Problem, str | None], SynthesisResult | None]


@dataclass(frozen=True)
class Fallback:
    """The input a step applies instead of a fresh plan, and what it belongs to.

    Attributes
    ----------
    kind : str
        ``rest``, ``max_robustness``, ``iterate``, ``previous_plan``, ``brake`` or ``avoid``.
    applied : numpy.ndarray
        The input to hold until the next step (within the input bounds).
    sequence : numpy.ndarray or None
        The whole input sequence (N, m) it is the step's entry of: the next step's previous plan.
    plan : numpy.ndarray
        The planned states ``x_i .. x_N`` (``x_i`` alone for a brake without a sequence).
    robustness : float or None
        The formula's robustness of the past with ``sequence`` (None when not known or not finite).
    message : str
        What happened and what was applied.
    verified : bool
        A verified plan (``rest``, ``max_robustness``): over budget only when it came late.
    """

    kind: str
    applied: np.ndarray
    sequence: np.ndarray | None
    plan: np.ndarray
    robustness: float | None
    message: str
    verified: bool = False


#: A scored candidate: (safe, safety robustness, robustness of the rest, order, kind, sequence, planned
#: states, robustness); the best safe one has the highest robustness of the rest, ties to the earlier.
_Scored = tuple[bool, float, float, int, str, np.ndarray, np.ndarray, float]


def _finite_or_none(value: float) -> float | None:
    return None if not np.isfinite(value) else float(value)


def _robustness(res: SynthesisResult) -> float:
    """The robustness of a verified result, which carries it (``res.ok``)."""
    assert res.robustness is not None, "a verified result carries its robustness"
    return float(res.robustness)


class Fallbacks:
    """The fallbacks of one run's steps (see the module docstring).

    Parameters
    ----------
    problem : Problem
        The full-horizon problem.
    method, solver, encoding : str
        The controller's method and what it is asked with (the most robust continuation falls back to
        ``full`` when the method cannot maximise robustness).
    safe, unsafe : frozenset of str
        The formula's regions by polarity.
    """

    def __init__(self, problem: Problem, method: str, solver: str, encoding: str | None,
                 safe: frozenset[str], unsafe: frozenset[str]) -> None:
        self.problem = problem
        self.model = linear_model(problem.system)
        self.method, self.solver, self.encoding = method, solver, encoding
        self.safe, self.unsafe = safe, unsafe

    def brake(self, x_i: np.ndarray, prev_u: np.ndarray | None, msg: str) -> Fallback:
        """The brake from the measured state ``x_i``, when there is no step problem to plan on."""
        u = brake_input(self.model, x_i)
        return Fallback("brake", u, prev_u, np.asarray(x_i, float)[None].copy(), None, f"{msg}; applied the brake")

    def choose(self, i: int, Pi: Problem, x_i: np.ndarray, u_applied: np.ndarray, prev_u: np.ndarray | None,
               iterate: np.ndarray | None, status: StepStatus, msg: str, past_cap: float | None,
               solve_within: SolveWithin) -> Fallback:
        """The input when no fresh plan can be applied; never one that drives into a known obstacle.

        After a proof that no continuation meets ``rho_d`` (``INFEASIBLE``): with a past that violates
        the formula (``past_cap < 0``), a plan for the rest of it (``rest``, the past forgiven); then the
        most robust continuation (``max_robustness``, :meth:`_most_robust`; of the rest when the past
        violates).  Both are verified plans, solved with ``solve_within``.  Otherwise, or when neither is
        found: candidates: the method's ``iterate``, the previous plan ``prev_u``, and braking at every
        step (each with the measured past ``u_applied[:i]``).  A candidate is *safe* when it keeps the
        outputs outside every unsafe region of the formula (as known now, bloated by ``rho_d``) from step
        ``i + 1`` on, the first step the input can still change.  Of the safe candidates the one with the
        highest robustness of the whole formula is applied.  If none is safe, a plan that only avoids the
        unsafe regions is solved for (``avoid``, with ``solve_within``); if even that fails, the
        candidate that comes least deep into an obstacle (usually braking) is applied.
        """
        P = self.problem
        m = P.system.n_inputs
        u_lo = np.asarray(P.system.input_lower, float)
        u_hi = np.asarray(P.system.input_upper, float)
        # "the rest of the spec": the same problem with the past forgiven (no known obstacle at steps <= i,
        # which no input can change any more); it ranks the candidates, and after a proof of infeasibility
        # with a past that violates the formula it is solved for first, so that a violation that already
        # happened does not stop the robot from doing the rest (reaching the goal, avoiding what is ahead)
        rest = self._forgiving(i, Pi)
        if status is StepStatus.INFEASIBLE:
            # without a judgement of the past (rho_d = 0, continuous time) try the rest whenever it differs,
            # as before the past was judged: a robot that clipped an obstacle still goes on to the goal
            violated = past_cap < 0 if past_cap is not None else rest is not Pi
            base = rest if violated else Pi
            if violated and rest is not Pi:
                planned = solve_within(rest, None)
                if planned is not None:
                    verified = self._verified(
                        i, "rest", Pi, np.asarray(planned.u)[:, :m],
                        f"{msg}; the past already violates the formula: applied a plan for the rest "
                        f"of it (robustness {_robustness(planned):.4g} with the past forgiven)")
                    if verified is not None:
                        return verified
            robust = self._most_robust(base, solve_within)
            if robust is not None:
                best = "the best any continuation reaches" if robust.status is Status.OPTIMAL else \
                    "the best found within the budget"
                verified = self._verified(
                    i, "max_robustness", Pi, np.asarray(robust.u)[:, :m],
                    f"{msg}; applied the most robust continuation instead (robustness "
                    f"{_robustness(robust):.4g} < rho_d = {P.rho_d:g}{' with the past forgiven' if violated else ''}"
                    f", {best})")
                if verified is not None:
                    return verified
        safety = self._safety_formula(i)
        safety_mon = None if safety is None else Monitor(safety, Pi.regions, P.dt, Pi.output_names)
        brake_seq = self._brake_sequence(i, x_i, u_applied)
        options = [(k, q) for k, q in (("iterate", iterate), ("previous_plan", prev_u), ("brake", brake_seq))
                   if q is not None]
        scored: list[_Scored] = []
        for order, (kind, seq) in enumerate(options):
            seq = np.vstack([u_applied[:i], np.clip(seq[i:], u_lo, u_hi)])
            try:
                x, _U, rob = evaluate(Pi, seq, m)
                y = Pi.outputs(x)
                rest_rob = rob if rest is Pi else rest.monitor().evaluate(rest.signal(y, _U), witness=False).value
                srob = math.inf if safety_mon is None else safety_mon.evaluate(y, witness=False).value
            except MtlMilpError:
                continue
            safe = srob >= P.rho_d - P.robustness_tolerance
            scored.append((safe, srob, rest_rob, -order, kind, seq, x[i:], rob))
        safe_ones = [c for c in scored if c[0]]
        chosen: _Scored | None
        if safe_ones:
            chosen = max(safe_ones, key=lambda c: (c[2], c[3]))
        else:
            chosen = self._avoid_plan(i, Pi, safety, solve_within)
            if chosen is None and scored:
                chosen = max(scored, key=lambda c: (c[1], c[3]))
        if chosen is None:
            return self.brake(x_i, prev_u, msg)
        safe, _srob, _rest_rob, _o, kind, seq, plan, rob = chosen
        note = "" if safe else " (no input keeps clear of every unsafe region: the least deep one)"
        return Fallback(kind, np.clip(seq[i], u_lo, u_hi), seq, plan, _finite_or_none(rob),
                        f"{msg}; applied the {kind.replace('_', ' ')}{note}")

    def _verified(self, i: int, kind: str, Pi: Problem, seq: np.ndarray, message: str) -> Fallback | None:
        """Applying the verified fallback plan ``seq`` (``rest``, ``max_robustness``), or None."""
        P = self.problem
        try:
            x, _U, rob = evaluate(Pi, seq, P.system.n_inputs)
        except MtlMilpError:
            return None
        applied = np.clip(seq[i], np.asarray(P.system.input_lower, float), np.asarray(P.system.input_upper, float))
        return Fallback(kind, applied, seq, x[i:], _finite_or_none(rob), message, verified=True)

    def _most_robust(self, Pi: Problem, solve_within: SolveWithin) -> SynthesisResult | None:
        """The most robust continuation of ``Pi`` up to ``rho_d`` (a verified result), or None.

        ``Pi`` with ``objective = max_robustness`` capped at ``rho_max = rho_d`` and ``rho_d = 0``: it
        maximises ``min(rho, rho_d)`` over the continuations whose robustness is ``>= 0``.  The problem's
        input cost is kept as a tie-break, scaled so that the whole of it is worth at most
        ``MAX_ROBUST_PENALTY * rho_d`` of robustness: among (nearly) equally robust plans the cheapest.
        ``None`` when no continuation satisfies the formula, when the method (and ``full``) cannot
        maximise robustness (continuous-time mode), or when the budget is spent.
        """
        P = self.problem
        if P.rho_d <= 0:
            return None
        sysm = Pi.system
        R = np.ones(sysm.n_inputs) if Pi.input_weights is None else np.broadcast_to(
            np.asarray(Pi.input_weights, float), (sysm.n_inputs,))
        reach = np.maximum(np.abs(np.asarray(sysm.input_lower, float)), np.abs(np.asarray(sysm.input_upper, float)))
        worst = float(np.sum(np.abs(R) * reach)) * P.horizon_steps
        penalty = "l1" if math.isfinite(worst) and worst > 0 else None
        scale = MAX_ROBUST_PENALTY * P.rho_d / worst if penalty else 1.0
        try:
            Pm = replace(Pi, rho_d=0.0, objective=Objective("max_robustness", penalty, P.rho_d),
                         input_weights=scale * R,
                         state_weights=None if Pi.state_weights is None else scale * np.asarray(Pi.state_weights))
            method = self.method
            try:
                check(method, Pm, self.solver, self.encoding)
            except MtlMilpError:
                method = "full"
                check(method, Pm, self.solver, self.encoding)
        except MtlMilpError:
            return None
        return solve_within(Pm, method)

    def _forgiving(self, i: int, Pi: Problem) -> Problem:
        """``Pi`` with every unsafe-only region absent on steps ``0 .. i`` (what is done cannot be undone)."""
        names = sorted(self.unsafe - self.safe)
        if not names:
            return Pi
        history = dict(Pi.region_history or {})
        for name in names:
            history[name] = ((i + 1, absent_region(self.problem, name)),)
        try:
            return Pi.with_region_history(history)
        except MtlMilpError:  # pragma: no cover - the names and steps come from Pi itself
            return Pi

    def _safety_formula(self, i: int) -> Formula | None:
        """``G[(i+1) dt, N dt] (!U_1 & ...)`` over the formula's unsafe regions: keep away from every known
        obstacle from the first step the input can still move (``None`` without unsafe regions)."""
        if not self.unsafe:
            return None
        P = self.problem
        avoid = " & ".join(f"!{name}" for name in sorted(self.unsafe))
        return parse(f"G[{(i + 1) * P.dt!r},{P.horizon_steps * P.dt!r}] ({avoid})")

    def _avoid_plan(self, i: int, Pi: Problem, safety: Formula | None, solve_within: SolveWithin) -> _Scored | None:
        """Solve for inputs that only keep clear of the unsafe regions (from step ``i + 1`` on)."""
        if safety is None:
            return None
        m = self.problem.system.n_inputs
        res = solve_within(replace(Pi, formula=safety), None)
        if res is None:
            return None
        seq = np.asarray(res.u)[:, :m]
        try:
            x, _U, rob = evaluate(Pi, seq, m)
        except MtlMilpError:
            return None
        return (True, _robustness(res), rob, 1, "avoid", seq, x[i:], rob)

    def _brake_sequence(self, i: int, x_i: np.ndarray, u_applied: np.ndarray) -> np.ndarray:
        """The applied past, then braking at every step from ``i`` on, simulated on the model from ``x_i``."""
        sysm = self.model
        seq = np.array(u_applied, dtype=float)
        x = np.array(x_i, dtype=float)
        for k in range(i, self.problem.horizon_steps):
            seq[k] = brake_input(sysm, x)
            x = sysm.A @ x + sysm.B @ seq[k]
        return seq
