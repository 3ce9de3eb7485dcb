"""Small dense LPs solved with HiGHS directly (no ``scipy.optimize``).

.. math::

    \\min_x\\; c^\\top x \\quad \\text{s.t.}\\quad A x \\le b,\\quad l \\le x \\le u

Geometry checks (Chebyshev centre, boundedness, bounding box) and the robustness
caps of the encodings need a handful of such LPs with a few columns each.  They
used ``scipy.optimize.linprog(method="highs")``, which runs the same HiGHS but
costs about 200 ms of import on every CLI start; ``highspy`` is imported by the
solvers anyway.  The status words follow ``linprog``'s codes 0 / 2 / 3.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

__all__ = ["SmallLpResult", "solve_small_lp", "set_highs_threads"]

#: Thread count the process-wide HiGHS scheduler was last run with (shared by every HiGHS user here).
_scheduler_threads: int | None = None


def set_highs_threads(h, threads: int) -> None:
    """Set ``threads`` on the HiGHS object ``h``, resetting the process-wide scheduler when it changes.

    HiGHS keeps one thread scheduler per process: once a solve has run, a different
    ``threads`` option is silently ignored and the next solve does nothing (model status
    ``kNotset``) unless ``resetGlobalScheduler(True)`` runs first.
    """
    global _scheduler_threads
    if _scheduler_threads is not None and _scheduler_threads != threads:
        type(h).resetGlobalScheduler(True)
    h.setOptionValue("threads", threads)
    _scheduler_threads = threads

_INF = 1e30  # HiGHS's infinity (kHighsInf is inf; any value >= 1e20 counts as infinite)


@dataclass(frozen=True)
class SmallLpResult:
    """``status`` is ``"optimal"``, ``"infeasible"``, ``"unbounded"`` or ``"error"``; ``x``/``fun`` only when optimal."""

    status: str
    x: np.ndarray | None
    fun: float | None


def _finite_or(value: float | None, default: float) -> float:
    return default if value is None or not np.isfinite(value) else float(value)


def solve_small_lp(c: np.ndarray, A_ub: np.ndarray, b_ub: np.ndarray,
                   bounds: Sequence[tuple[float | None, float | None]]) -> SmallLpResult:
    """``min c.x`` s.t. ``A_ub x <= b_ub`` and per-column ``bounds`` (``None`` or infinite = free)."""
    import highspy

    c = np.asarray(c, dtype=float)
    A = np.atleast_2d(np.asarray(A_ub, dtype=float))
    b = np.asarray(b_ub, dtype=float)
    n = c.size
    try:  # the bare core: the public class prints a banner on construction
        from highspy._core import _Highs as make_highs
    except ImportError:  # pragma: no cover - other highspy layouts
        make_highs = highspy.Highs  # type: ignore[misc]  # the public class stands in for the bare core
    h = make_highs()
    h.setOptionValue("output_flag", False)
    set_highs_threads(h, 1)
    lower = np.array([_finite_or(lo, -_INF) for lo, _ in bounds])
    upper = np.array([_finite_or(hi, _INF) for _, hi in bounds])
    h.addVars(n, lower, upper)
    h.changeColsCost(n, np.arange(n, dtype=np.int32), c)
    rows, cols = np.nonzero(A)
    starts = np.searchsorted(rows, np.arange(A.shape[0])).astype(np.int32)
    h.addRows(A.shape[0], np.full(A.shape[0], -_INF), np.where(np.isfinite(b), b, _INF),
              rows.size, starts, cols.astype(np.int32), A[rows, cols])
    h.run()
    status = h.getModelStatus()
    if status == highspy.HighsModelStatus.kUnboundedOrInfeasible:
        # presolve may stop without telling which; the simplex without presolve does
        h.setOptionValue("presolve", "off")
        h.run()
        status = h.getModelStatus()
    if status == highspy.HighsModelStatus.kOptimal:
        x = np.array(h.getSolution().col_value[:n], dtype=float)
        return SmallLpResult("optimal", x, float(h.getInfo().objective_function_value))
    if status == highspy.HighsModelStatus.kInfeasible:
        return SmallLpResult("infeasible", None, None)
    if status == highspy.HighsModelStatus.kUnbounded:
        return SmallLpResult("unbounded", None, None)
    return SmallLpResult("error", None, None)
