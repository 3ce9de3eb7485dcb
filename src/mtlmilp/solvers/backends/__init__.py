"""MILP/LP solver backends behind one interface (:class:`Backend`)."""

from __future__ import annotations

from mtlmilp.encoding.model import MilpModel
from mtlmilp.errors import SolverOptionsError
from mtlmilp.solvers.backends.base import Backend, BackendResult, SolverOptions

__all__ = ["BACKENDS", "Backend", "BackendResult", "SolverOptions", "make_backend"]

#: Names accepted by :func:`make_backend`.
BACKENDS = ("highs", "gurobi")


def make_backend(name: str, model: MilpModel, options: SolverOptions | None = None,
                 relax: bool = False) -> Backend:
    """Build a live solver model of ``model``.

    Parameters
    ----------
    name : {"highs", "gurobi"}
        Backend name (case-insensitive).
    model : MilpModel
    options : SolverOptions, optional
    relax : bool
        Solve the LP relaxation (integrality dropped).

    Raises
    ------
    SolverOptionsError
        For an unknown name (a ``ValueError``); the message lists the choices.
    SolverError
        If the chosen solver library is not installed.
    """
    key = str(name).strip().lower()
    if key == "highs":
        from mtlmilp.solvers.backends.highs import HighsBackend

        return HighsBackend(model, options, relax=relax)
    if key == "gurobi":
        from mtlmilp.solvers.backends.gurobi import GurobiBackend

        return GurobiBackend(model, options, relax=relax)
    raise SolverOptionsError(f"unknown backend {name!r}; choose one of {', '.join(BACKENDS)}")
