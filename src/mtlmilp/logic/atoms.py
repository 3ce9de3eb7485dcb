"""The half-spaces of a formula's atoms over the signal: a region's faces or one linear inequality.

Shared by the monitor's bounds (:mod:`mtlmilp.logic.bounds`), the MILP encoders
(:mod:`mtlmilp.encoding.predicates`, :mod:`mtlmilp.encoding.robust`) and ``bnb``'s row bank.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

import numpy as np

from ..geometry import Polytope, RegionSchedule
from .ast import LinearPredicate, Not, Region

__all__ = ["HalfSpaces", "atom_halfspaces", "box_extremes"]


def box_extremes(a: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[float, float]:
    """``(min, max)`` of ``a . y`` over the box ``lo <= y <= hi`` (±inf when a touched bound is infinite)."""
    nz = a != 0
    if not nz.any():
        return 0.0, 0.0
    an = a[nz]
    p, q = an * lo[nz], an * hi[nz]  # only touched outputs: no 0 * inf
    return float(np.minimum(p, q).sum()), float(np.maximum(p, q).sum())


@dataclass(frozen=True)
class HalfSpaces:
    """Rows ``A y <= b`` over the output vector, for one atom of the formula (``b`` not yet tightened)."""

    A: np.ndarray
    b: np.ndarray
    label: str


def atom_halfspaces(node, regions: Mapping[str, Polytope], output_names: tuple[str, ...],
                    step: int | None = None) -> HalfSpaces:
    """The half-spaces of a positive atom: a region's faces, or one linear inequality.

    With a :class:`~mtlmilp.geometry.RegionSchedule` and a ``step``, a region's faces are those
    it has at that step (a world that changes over time).
    """
    if isinstance(node, Not):
        node = node.operand
    if isinstance(node, Region):
        if step is not None and isinstance(regions, RegionSchedule):
            poly = regions.at(node.name, step)
        else:
            poly = regions[node.name]
        A = np.asarray(poly.A)
        if A.shape[1] < len(output_names):  # the signal also has input columns: a region does not read them
            A = np.hstack([A, np.zeros((A.shape[0], len(output_names) - A.shape[1]))])
        return HalfSpaces(A, np.asarray(poly.b), node.name)
    if isinstance(node, LinearPredicate):
        a = np.zeros(len(output_names))
        for name, coeff in node.terms:
            a[output_names.index(name)] += coeff
        return HalfSpaces(a[None, :], np.array([node.bound]), str(node))
    raise TypeError(f"not an atom: {type(node).__name__}")
