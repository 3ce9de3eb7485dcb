"""The package's own statuses, independent of any solver library.

Every status is a ``str`` enum, so ``result.status == "optimal"`` holds and the JSON
records carry the plain value.
"""

from __future__ import annotations

import enum

__all__ = ["Status", "StrEnum"]


class StrEnum(str, enum.Enum):
    """An enum whose members are their string values (``str(m) == m.value``)."""

    def __str__(self) -> str:
        return self.value

    def __format__(self, spec: str) -> str:
        return format(self.value, spec)


class Status(StrEnum):
    """Outcome of a synthesis run, and what it proves.

    ``OPTIMAL``
        proven optimal (within the MIP gap).
    ``FEASIBLE``
        a verified solution, but not proven optimal: the search stopped at a limit, or the
        method is not exact for this formula (``critical`` outside the ``G``/``&`` fragment).
    ``INFEASIBLE``
        proven infeasible: no trajectory satisfies the formula with the required robustness.
    ``NOT_FOUND``
        no solution found and nothing proven: the problem may still be feasible
        (``critical`` outside the ``G``/``&`` fragment, or stopped by its iteration budget or
        callback: an exact method, ``full`` or ``bnb``, decides it; or a continuous-time problem whose
        strengthening, a sufficient condition, is infeasible while the sampled problem is feasible).
    ``TIME_LIMIT``
        stopped by the time limit without any solution.
    ``ERROR``
        anything else; the result's ``message`` says why.
    ``INTERRUPTED``
        stopped by Ctrl-C; the best verified plan found until then, if any, is kept in the result
        (but it is no answer: ``has_solution`` is false).
    """

    OPTIMAL = "optimal"
    FEASIBLE = "feasible"
    INFEASIBLE = "infeasible"
    NOT_FOUND = "not_found"
    TIME_LIMIT = "time_limit"
    ERROR = "error"
    INTERRUPTED = "interrupted"

    @property
    def has_solution(self) -> bool:
        """A verified trajectory comes with this status."""
        return self in (Status.OPTIMAL, Status.FEASIBLE)

    @property
    def proven(self) -> bool:
        """The status is a proof: optimality, or infeasibility."""
        return self in (Status.OPTIMAL, Status.INFEASIBLE)
