"""The reductions ``solve`` runs between the user's problem and the method, after cvxpy's ``solving_chain.py``.

:func:`solving_chain` builds the chain for a method; :meth:`Chain.solve` applies each reduction in
order, runs the method on the last problem and inverts the answer in reverse order, so the result is
in the user's units and verified on the user's problem.  The chain is the dense-time strengthening
(:class:`~mtlmilp.reductions.dense_time.StrengthenForDenseTime`: a continuous-time problem becomes a
sampled one), then the rescaling of lengths (:class:`~mtlmilp.reductions.scaling.Rescale`); each is
skipped where it does not apply.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable

from ..problem import Problem
from ..result import SynthesisResult
from .dense_time import StrengthenForDenseTime
from .reduction import Reduction
from .scaling import Rescale

__all__ = ["Chain", "solving_chain"]


@dataclass(frozen=True)
class Chain:
    """Reductions applied in order, inverted in reverse order."""

    reductions: tuple[Reduction, ...]

    def apply(self, problem: Problem, method_options: dict[str, Any]) -> tuple[Problem, dict[str, Any], list]:
        """The problem and options the method sees, and what :meth:`invert` needs (one entry per applied reduction)."""
        applied = []
        for reduction in self.reductions:
            if reduction.accepts(problem):
                problem, method_options, inverse = reduction.apply(problem, method_options)
                applied.append((reduction, inverse))
        return problem, method_options, applied

    def invert(self, result: SynthesisResult, applied: list) -> SynthesisResult:
        for reduction, inverse in reversed(applied):
            result = reduction.invert(result, inverse)
        return result

    def solve(self, problem: Problem, run: Callable[..., SynthesisResult],
              method_options: dict[str, Any]) -> SynthesisResult:
        """``run(reduced problem, **reduced options)``, its answer mapped back to ``problem``: each reduction
        inverts it and then decides what it proves (:meth:`Reduction.decide`, which may solve another
        problem with the reductions after it)."""
        return self._solve(0, problem, run, method_options)

    def _solve(self, i: int, problem: Problem, run: Callable[..., SynthesisResult],
               method_options: dict[str, Any]) -> SynthesisResult:
        while i < len(self.reductions) and not self.reductions[i].accepts(problem):
            i += 1
        if i == len(self.reductions):
            return run(problem, **method_options)
        reduction = self.reductions[i]
        reduced, options, inverse = reduction.apply(problem, method_options)
        result = reduction.invert(self._solve(i + 1, reduced, run, options), inverse)
        return reduction.decide(result, inverse, lambda p, o: self._solve(i + 1, p, run, o))


def solving_chain(problem: Problem, method: str) -> Chain:
    """The reductions ``solve`` runs for ``method`` on ``problem``: dense time to samples, then the lengths."""
    return Chain((StrengthenForDenseTime(), Rescale(method)))
