"""Convex polytopes in H-representation."""

from .polytope import Polytope

__all__ = ["Polytope"]
