"""One reformulation between the user's problem and a method, after cvxpy's ``reductions/reduction.py``.

A :class:`Reduction` maps a problem to an equivalent one that a method solves better
(:meth:`~Reduction.apply`, which also returns what it needs to map back), and maps the method's
answer back to the problem it was given (:meth:`~Reduction.invert`), re-verified there.  The answer
the user sees is always judged on the user's problem, never on a reformulation of it.

A reduction that is sufficient but not equivalent (the dense-time strengthening: a plan of the reduced
problem is a plan of the user's, not the other way round) proves less by an ``infeasible`` of the
reduced problem; :meth:`~Reduction.decide` settles what such an answer proves, and may solve another
problem for it with the rest of the chain.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any, Callable

from ..problem import Problem
from ..result import SynthesisResult

__all__ = ["Reduction"]


class Reduction(ABC):
    """``accepts`` / ``apply`` / ``invert``: a problem in, an equivalent problem out, the answer mapped back."""

    #: Shown in messages and in the chain's ``repr``.
    name: str = "reduction"

    def accepts(self, problem: Problem) -> bool:
        """Whether this reduction applies to ``problem`` (a chain skips it otherwise)."""
        return True

    @abstractmethod
    def apply(self, problem: Problem, method_options: dict[str, Any]) -> tuple[Problem, dict[str, Any], Any]:
        """The reduced problem, the method's options in its terms (a warm start, say) and the inverse data."""

    @abstractmethod
    def invert(self, result: SynthesisResult, inverse_data: Any) -> SynthesisResult:
        """The answer to the reduced problem as an answer to the problem :meth:`apply` was given."""

    def decide(self, result: SynthesisResult, inverse_data: Any,
               solve: Callable[[Problem, dict[str, Any]], SynthesisResult]) -> SynthesisResult:
        """What the inverted ``result`` proves about the problem :meth:`apply` was given (default: what it says).

        ``solve(problem, method_options)`` runs the rest of the chain and the method on another problem
        (within what is left of the time limit).
        """
        return result

    def __repr__(self) -> str:
        return f"{type(self).__name__}()"
