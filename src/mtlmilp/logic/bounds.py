"""An upper bound of a formula's robustness from the output bounds (for ``max_robustness``).

The margin robustness is monotone in its atoms, so replacing every atom's
signal by an upper bound over the output box *at each step* gives an upper
bound of the formula's robustness on every trajectory
(:meth:`Monitor.evaluate` with ``atom_signals`` does the min/max over the
formula's windows, cut at the horizon).  Per atom and step ``k``, with
:math:`Y_k = [y^{lo}_k, y^{hi}_k]`:

.. math::

    \\bar\\rho_k(p) &= \\max_{y \\in Y_k,\\, t} \\; t \\;\\text{s.t.}\\; a_i^\\top y + t \\le b_i \\;\\forall i
        \\quad\\text{(an LP; in closed form for a box region)},\\\\
    \\bar\\rho_k(\\neg p) &= \\max_i \\big(\\max_{y \\in Y_k} a_i^\\top y - b_i\\big), \\qquad
    \\bar\\rho_k(a^\\top y \\le c) = c - \\min_{y \\in Y_k} a^\\top y .

The tighter the boxes, the better the bound: ``bnb`` passes its interval-reachable
output boxes, in which ``y_0`` is a point, so an atom read at step 0 gives its exact
value (on stlpy's narrow passage the bound is the start's 0.4 from the first obstacle).
The robustness column of a ``max_robustness`` model lives in
:math:`[\\rho_d, \\min(\\bar\\rho, \\rho_{max})]`; its big-M values come from that range.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..errors import SpecError
from .ast import Formula, LinearPredicate, Not, Region
from .atoms import atom_halfspaces, box_extremes

__all__ = ["robustness_upper_bound", "robustness_cap"]


def _safe_region_bound(A: np.ndarray, b: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> float:
    """``max t`` s.t. ``A y + t <= b``, ``lo <= y <= hi`` (``inf`` when unbounded, ``-inf`` when empty)."""
    nz = A != 0
    if np.all(nz.sum(axis=1) == 1) and np.all(np.isin(A, (-1.0, 0.0, 1.0))) \
            and np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)):
        # faces +-e_j: per output the best y_j is as central as the box allows
        j = nz.argmax(axis=1)
        s = A[np.arange(A.shape[0]), j]
        upper = np.full(A.shape[1], np.inf)
        lower = np.full(A.shape[1], -np.inf)
        np.minimum.at(upper, j[s > 0], (b / s)[s > 0])
        np.maximum.at(lower, j[s < 0], (b / s)[s < 0])
        both = np.isfinite(upper) & np.isfinite(lower)
        centre = np.where(both, (np.where(both, upper, 0.0) + np.where(both, lower, 0.0)) / 2,
                          np.where(np.isfinite(upper), lo, hi))
        y = np.clip(centre, lo, hi)
        return float(np.min(b - A @ y))
    from ..geometry.small_lp import solve_small_lp

    p = A.shape[1]
    c = np.zeros(p + 1)
    c[-1] = -1.0
    A_ub = np.hstack([A, np.ones((A.shape[0], 1))])
    bounds = [(None if not np.isfinite(lo[j]) else lo[j], None if not np.isfinite(hi[j]) else hi[j])
              for j in range(p)] + [(None, None)]
    res = solve_small_lp(c, A_ub, b, bounds)
    if res.status == "unbounded":
        return math.inf
    if res.status != "optimal" or res.fun is None:
        return -math.inf
    return float(-res.fun)


def robustness_upper_bound(formula, regions, output_names, y_lower: np.ndarray, y_upper: np.ndarray,
                           dt: float, horizon_steps: int, n_outputs: int | None = None) -> float:
    """An upper bound of the margin robustness of NNF ``formula`` at step 0 (see the module docstring).

    ``y_lower``/``y_upper`` are the bounds of the signal's columns (named ``output_names``), shape
    ``(p,)`` or ``(N + 1, p)`` (per step); ``n_outputs``: the regions live in the first that many.
    """
    from .monitor import Monitor

    T = horizon_steps + 1
    p = len(output_names)
    lo = np.broadcast_to(np.asarray(y_lower, float), (T, p))
    hi = np.broadcast_to(np.asarray(y_upper, float), (T, p))
    changing: frozenset[str] = getattr(regions, "changing", frozenset())  # a RegionSchedule: regions that change over time
    box_keys = [lo[k].tobytes() + hi[k].tobytes() for k in range(T)]
    monitor = Monitor(formula, regions, dt, output_names, n_outputs=n_outputs)
    signals: dict[Formula, np.ndarray] = {}
    for node in monitor.nodes:
        if not isinstance(node, (Region, Not, LinearPredicate)):
            continue
        positive: Any = node.operand if isinstance(node, Not) else node  # a Region or a LinearPredicate
        moving = isinstance(positive, Region) and positive.name in changing
        # steps with the same box (and the same polytope) share one value
        groups: dict[tuple, list[int]] = {}
        for k in range(T):
            key = (box_keys[k], regions.version(positive.name, k) if moving else 0)
            groups.setdefault(key, []).append(k)
        sig = np.empty(T)
        for ks in groups.values():
            l, h = lo[ks[0]], hi[ks[0]]
            if moving:
                poly = regions.at(positive.name, ks[0])
                A, b = np.asarray(poly.A, float), np.asarray(poly.b, float)
            else:
                hs = atom_halfspaces(positive, regions, tuple(output_names))
                A, b = np.asarray(hs.A, float), np.asarray(hs.b, float)
            if isinstance(node, Not):
                value = max((box_extremes(a, l, h)[1] - bi for a, bi in zip(A, b)), default=-math.inf)
            elif isinstance(node, Region):
                value = _safe_region_bound(A, b, l, h)
            else:  # a linear atom: one row
                value = float(b[0] - box_extremes(A[0], l, h)[0])
            sig[ks] = value
        signals[node] = sig
    return monitor.evaluate(np.zeros((T, p)), atom_signals=signals, witness=False).value


def robustness_cap(problem, y_lower=None, y_upper=None) -> float:
    """The upper end of the robustness column of a ``max_robustness`` problem.

    ``min(rho_max, bound)`` with ``bound`` from :func:`robustness_upper_bound`
    (over the system's output bounds unless given, per step or for all steps).

    Raises
    ------
    SpecError
        When the bound is infinite and no ``rho_max`` is given (the message
        names the formula), or when ``rho_max < rho_d``.
    """
    if y_lower is None or y_upper is None:
        y_lower, y_upper = problem.system.output_bounds()
    names = problem.output_names
    width = np.shape(y_lower)[-1]
    if problem.uses_inputs and width == problem.system.n_outputs:  # input columns read u_k: the input bounds
        T, p = problem.horizon_steps + 1, problem.system.n_outputs
        sysm = problem.system
        y_lower = np.hstack([np.broadcast_to(np.asarray(y_lower, float), (T, p)),
                             np.broadcast_to(np.asarray(sysm.input_lower, float), (T, sysm.n_inputs))])
        y_upper = np.hstack([np.broadcast_to(np.asarray(y_upper, float), (T, p)),
                             np.broadcast_to(np.asarray(sysm.input_upper, float), (T, sysm.n_inputs))])
    if problem.uses_inputs:
        names = problem.signal_names
    bound = robustness_upper_bound(problem.normal_form, problem.region_schedule, names, y_lower, y_upper,
                                   problem.dt, problem.horizon_steps,
                                   n_outputs=problem.system.n_outputs if problem.uses_inputs else None)
    rho_max = problem.objective.rho_max
    if rho_max is not None:
        cap = min(rho_max, bound)
    elif math.isinf(bound) and bound > 0:
        raise SpecError(f"the robustness of '{problem.formula}' is unbounded (no output bound limits it), so "
                        "objective 'max_robustness' has no optimum: bound the outputs (state bounds) or give "
                        "an explicit cap rho_max")
    else:
        cap = bound
    if rho_max is not None and rho_max < problem.rho_d:
        raise SpecError(f"rho_max = {rho_max:g} is below the required robustness rho_d = {problem.rho_d:g}")
    # A bound below rho_d means no trajectory qualifies: the column is then fixed at rho_d and the
    # formula's rows make the model infeasible, a normal answer.
    return float(max(cap, problem.rho_d))
