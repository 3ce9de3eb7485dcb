"""The package's own solve status, independent of any solver library."""

from __future__ import annotations

import enum


class Status(enum.Enum):
    """Outcome of a synthesis run.

    ``OPTIMAL``     proven optimal (within the MIP gap).
    ``FEASIBLE``    a verified solution, but the search stopped (time/iteration limit) before proving optimality.
    ``INFEASIBLE``  proven infeasible (for ``critical``: the method found no trajectory).
    ``TIME_LIMIT``  stopped by a limit without any solution.
    ``ERROR``       anything else; the result's ``message`` says why.
    """

    OPTIMAL = "optimal"
    FEASIBLE = "feasible"
    INFEASIBLE = "infeasible"
    TIME_LIMIT = "time_limit"
    ERROR = "error"

    @property
    def has_solution(self) -> bool:
        return self in (Status.OPTIMAL, Status.FEASIBLE)

    def __str__(self) -> str:
        return self.value
