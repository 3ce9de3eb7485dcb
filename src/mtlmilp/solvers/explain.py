"""Which part of an infeasible problem's formula cannot be met, found by solving parts of it.

Above the methods because it calls :func:`~mtlmilp.solvers.api.solve`; the cheap static proofs it
reports with are :func:`mtlmilp.diagnose.explain_infeasible`.
"""

from __future__ import annotations

import time
from dataclasses import replace

from ..diagnose import _conjuncts, explain_infeasible
from ..logic import And
from ..problem import Problem
from ..status import Status
from .api import solve

__all__ = ["conflicting_parts"]


def conflicting_parts(problem: Problem, time_limit: float = 10.0) -> str | None:
    """Which part of the formula an infeasible ``problem`` cannot meet, found by solving parts of it.

    Not cheap, so not part of every answer: the top-level conjuncts of the NNF are solved on their
    own (exact method, ``auto``), then in pairs, until one is infeasible or ``time_limit`` seconds are
    spent.  Returns ``"'c' cannot be met on its own"``, ``"'a' and 'b' cannot both be met (each can
    on its own)"``, or ``None`` (one conjunct only, every tested part feasible, or out of time).
    """
    parts = _conjuncts(problem.normal_form)
    if len(parts) < 2:
        return None
    deadline = time.perf_counter() + time_limit
    feasible = []

    def infeasible(formula) -> bool | None:
        left = deadline - time.perf_counter()
        if left <= 0:
            return None
        res = solve(replace(problem, formula=formula), "auto", time_limit=left)
        if res.status is Status.INFEASIBLE:
            return True
        return False if res.ok else None

    for part in parts:
        verdict = infeasible(part)
        if verdict is None:
            return None
        if verdict:
            cause = explain_infeasible(replace(problem, formula=part))
            return f"'{part}' cannot be met on its own" + (f" ({cause.reason})" if cause else "")
        feasible.append(part)
    for i, a in enumerate(parts):
        for b in parts[i + 1:]:
            verdict = infeasible(And(a, b))
            if verdict is None:
                return None
            if verdict:
                return f"'{a}' and '{b}' cannot both be met (each can on its own)"
    return None
