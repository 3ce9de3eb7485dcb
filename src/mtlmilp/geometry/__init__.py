"""Convex polytopes in H-representation, and regions that change over time."""

from .polytope import Polytope
from .schedule import RegionSchedule

__all__ = ["Polytope", "RegionSchedule"]
