"""Static output boxes for ``bnb``: what the system can reach and what the formula implies.

Both are outer bounds on the outputs :math:`y_k` of *every* solution, computed
once before the search:

* :func:`output_box` -- the system's output bounds, cut (for a linear system,
  ``reachability=True``) by the interval-reachable box from ``x0``;
* :func:`implied_output_box` -- that box cut further by what the formula
  implies at each step, with a predicate telling which subformula instances
  can hold in it at all (the search drops the alternatives that cannot).
"""

from __future__ import annotations

import numpy as np

from ...logic.instances import window
from ...logic.atoms import atom_halfspaces
from ...errors import EncodingError
from ...logic import Always, And, Constant, Eventually, LinearPredicate, Not, Or, Region, Release, Until
from ...logic.transform import interval_steps
from ...problem import Problem
from ...systems.kind import is_linear
from ...systems.reach import reachable_output_box

__all__ = ["atom_box", "implied_output_box", "output_box"]


def output_box(problem: Problem, reachability: bool):
    """Per-step output bounds ``(y_lo, y_hi)``, each of shape ``(N + 1, p)``.

    The system's output bounds at every step; with ``reachability`` and a linear
    system cut by the interval-reachable output box from ``x0``
    (:func:`mtlmilp.systems.reach.reachable_output_box`).
    """
    lo, hi = problem.system.output_bounds()
    N = problem.horizon_steps
    y_lo = np.broadcast_to(np.asarray(lo, float), (N + 1, len(lo))).copy()
    y_hi = np.broadcast_to(np.asarray(hi, float), (N + 1, len(hi))).copy()
    if reachability and is_linear(problem.system):
        r_lo, r_hi = reachable_output_box(problem.system, problem.x0, N, problem.fixed_inputs)
        y_lo = np.maximum(y_lo, r_lo)
        y_hi = np.minimum(y_hi, r_hi)
    return y_lo, y_hi


def atom_box(atom, problem: Problem, rho: float, k: int = 0):
    """The box ``[lo, hi]`` on the outputs that a safe atom's axis-aligned faces give at step ``k`` (tightened by ``rho``)."""
    hs = atom_halfspaces(atom, problem.region_schedule, problem.output_names, k)
    A, b = np.asarray(hs.A, float), np.asarray(hs.b, float)
    ny = A.shape[1]
    lo, hi = np.full(ny, -np.inf), np.full(ny, np.inf)
    for a, c in zip(A, b - rho):
        nz = np.flatnonzero(a)
        if nz.size != 1:
            continue  # an oblique face gives no box bound (the box is only an outer bound)
        j = nz[0]
        if a[j] > 0:
            hi[j] = min(hi[j], c / a[j])
        else:
            lo[j] = max(lo[j], c / a[j])
    return lo, hi


def implied_output_box(f, problem: Problem, N: int, y_lo: np.ndarray, y_hi: np.ndarray):
    """Tighten the output box ``[y_lo[k], y_hi[k]]`` by what the formula implies at every step.

    ``imp(g, k)`` is a map step -> box that every trajectory satisfying ``g`` at ``k``
    (robustness >= rho_d) has its outputs in: a safe atom gives its tightened region's
    axis-aligned faces, ``&`` and ``G`` intersect, ``|`` and ``F`` take the bounding box of
    the union of their alternatives at the steps all of them constrain; an alternative
    whose box misses the (reachable) output box is impossible and is left out.  ``!p``,
    ``U``, ``R`` and ``true`` give nothing (an outer bound is always allowed), ``false``
    is impossible (``None``).  The root's map holds for every solution, so it may bound
    the LP's output columns at every node.

    Returns ``(y_lo, y_hi, steps, possible)``: the tightened boxes, the steps the
    formula bounds, and ``possible(g, k)``, false when the formula node ``g`` cannot
    hold at step ``k`` inside the box.
    """
    rho = problem.rho_d
    dt = problem.dt
    memo: dict = {}
    atom_boxes: dict = {}
    schedule = problem.region_schedule

    def fits(box):
        for j, (lo, hi) in box.items():
            if np.any(np.maximum(lo, y_lo[j]) > np.minimum(hi, y_hi[j]) + 1e-9):
                return False
        return True

    def meet(boxes):
        out: dict = {}
        for box in boxes:
            if box is None:
                return None
            for j, (lo, hi) in box.items():
                if j in out:
                    olo, ohi = out[j]
                    out[j] = (np.maximum(olo, lo), np.minimum(ohi, hi))
                else:
                    out[j] = (lo, hi)
        return out

    def join(boxes):
        alts = [b for b in boxes if b is not None and fits(b)]
        if not alts:
            return None
        steps = set(alts[0])
        for b in alts[1:]:
            steps &= set(b)
        out = {}
        for j in steps:
            lo = np.min([np.maximum(b[j][0], y_lo[j]) for b in alts], axis=0)
            hi = np.max([np.minimum(b[j][1], y_hi[j]) for b in alts], axis=0)
            out[j] = (lo, hi)
        return out

    def imp(g, k):
        key = (id(g), k)
        if key in memo:
            return memo[key]
        if isinstance(g, (Region, LinearPredicate)):
            akey = (g, schedule.version(g.name, k)) if isinstance(g, Region) else (g, 0)
            if akey not in atom_boxes:
                atom_boxes[akey] = atom_box(g, problem, rho, k)
            lo, hi = atom_boxes[akey]
            out = {k: (lo, hi)} if np.isfinite(lo).any() or np.isfinite(hi).any() else {}
        elif isinstance(g, Constant):
            out = {} if g.value else None
        elif isinstance(g, And):
            out = meet([imp(g.left, k), imp(g.right, k)])
        elif isinstance(g, Or):
            out = join([imp(g.left, k), imp(g.right, k)])
        elif isinstance(g, (Always, Eventually)):
            lo, hi = interval_steps(g.interval, dt)
            W = window(k, lo, hi, N)
            if isinstance(g, Always):
                out = meet([imp(g.operand, j) for j in W])
            else:
                out = join([imp(g.operand, j) for j in W]) if len(W) else {}
        elif isinstance(g, (Not, Until, Release)):
            out = {}  # no box: an outer bound may leave them out
        else:
            raise EncodingError(f"bnb's implied output box has no case for formula node {type(g).__name__}")
        memo[key] = out
        return out

    def possible(g, k) -> bool:
        """False when ``g`` at ``k`` cannot hold inside the implied output box (then no solution uses it)."""
        box = imp(g, k)
        return box is not None and fits(box)

    root = imp(f, 0)
    if not root or not fits(root):
        return y_lo, y_hi, [], possible  # nothing implied (or no solution: the search proves it)
    y_lo, y_hi = y_lo.copy(), y_hi.copy()
    steps = sorted(root)
    for j in steps:
        lo, hi = root[j]
        y_lo[j] = np.maximum(y_lo[j], lo)
        y_hi[j] = np.minimum(y_hi[j], hi)
    return y_lo, y_hi, steps, possible
