"""What every MILP/LP backend offers: options, the result record, the interface.

A backend owns one live solver model built from a
:class:`~mtlmilp.encoding.model.MilpModel` and solves

.. math::

    \\min_x c^\\top x \\;\\text{s.t.}\\; r^{lo} \\le A x \\le r^{hi},\\;
    l \\le x \\le u,\\; x_j \\in \\mathbb{Z}\\ (j \\in \\mathcal{I})

(or its LP relaxation with ``relax=True``).  Edits (bounds, integrality, new
columns and rows, a start) are applied to the live model so the next
:meth:`Backend.solve` can reuse the solver's state: the previous solution as a
MIP start, the previous basis for an LP re-solve.

The interface is closed: the synthesis algorithms use only the methods of
:class:`Backend` (solve, edits, :meth:`~Backend.set_time_limit`,
:meth:`~Backend.set_presolve`, :meth:`~Backend.close`), never the solver
library's own objects.  Every error a backend raises is an
:class:`~mtlmilp.errors.MtlMilpError` (an index outside the model is a
:class:`~mtlmilp.errors.BackendIndexError`, also an ``IndexError``).
"""

from __future__ import annotations

import abc
from dataclasses import dataclass, replace
from numbers import Real
from typing import Any, Callable

import numpy as np

from mtlmilp.encoding.model import MilpModel
from mtlmilp.errors import BackendIndexError, SolverError, SolverOptionsError
from mtlmilp.status import Status

__all__ = ["Backend", "BackendResult", "ClosedModel", "SolverOptions", "csr_pieces", "model_names"]


#: Most solver threads accepted (far above any machine here; HiGHS kills the process near 100000).
MAX_THREADS = 1024


@dataclass(frozen=True)
class SolverOptions:
    """Solver settings shared by all backends.

    Attributes
    ----------
    time_limit : float or None
        Wall-clock limit per :meth:`Backend.solve`, in seconds (``None``: none).
    threads : int
        Solver threads (default 1, which makes runs reproducible).
    seed : int
        Random seed.
    mip_gap : float
        Relative MIP gap at which the search stops (default ``1e-6``).
    verbose : bool
        Let the solver print its log.
    progress : callable, optional
        Called with a :class:`~mtlmilp.solvers.progress.Progress` on every new incumbent and
        periodically while searching (see :mod:`mtlmilp.solvers.progress`).
    """

    time_limit: float | None = None
    threads: int = 1
    seed: int = 0
    mip_gap: float = 1e-6
    verbose: bool = False
    progress: Callable[[Any], None] | None = None

    def __post_init__(self) -> None:
        for name in ("time_limit", "mip_gap"):
            value = getattr(self, name)
            if (value is not None or name == "mip_gap") and (isinstance(value, bool) or not isinstance(value, Real)):
                raise SolverOptionsError(f"`{name}` must be a number, got {value!r}")
        if isinstance(self.threads, bool) or not isinstance(self.threads, Real):
            raise SolverOptionsError(f"`threads` must be a positive integer, got {self.threads!r}")
        if self.time_limit is not None and not self.time_limit > 0:
            raise SolverOptionsError(f"`time_limit` must be positive seconds or None, got {self.time_limit}")
        if int(self.threads) != self.threads or self.threads < 1:
            raise SolverOptionsError(f"`threads` must be a positive integer, got {self.threads}")
        if self.threads > MAX_THREADS:  # HiGHS aborts the process (std::terminate) with ~100000
            raise SolverOptionsError(f"`threads` must be at most {MAX_THREADS}, got {self.threads}")
        if not 0 <= self.mip_gap < 1:
            raise SolverOptionsError(f"`mip_gap` must lie in [0, 1), got {self.mip_gap}")


@dataclass(frozen=True, eq=False)
class BackendResult:
    """Outcome of one :meth:`Backend.solve`.

    Attributes
    ----------
    status : Status
        Our status (see :class:`~mtlmilp.status.Status`).
    raw_status : str
        The solver's own status name (e.g. ``"kTimeLimit"``, ``"TIME_LIMIT"``).
    x : numpy.ndarray or None
        Primal values of all current columns when a solution exists.
    objective : float or None
        :math:`c^\\top x` of ``x``.
    bound : float or None
        Best proven lower bound (equals ``objective`` for a solved LP).
    gap : float or None
        Relative MIP gap reported by the solver (0 for LPs).
    iterations : int
        Simplex iterations.
    nodes : int
        Branch-and-bound nodes (0 for LPs).
    solve_s : float
        Wall-clock seconds spent in the solver call.
    message : str
        Why, when the solver's status was one the backend does not know
        (then ``status`` is ``ERROR``); empty otherwise.
    """

    status: Status
    raw_status: str
    x: np.ndarray | None
    objective: float | None
    bound: float | None
    gap: float | None
    iterations: int
    nodes: int
    solve_s: float
    message: str = ""


def csr_pieces(rows, cols, vals, n_rows: int):
    """Local COO triplets -> ``(starts, index, value)`` of a CSR block (int32 indices)."""
    rows = np.asarray(rows, dtype=np.int64).reshape(-1)
    cols = np.asarray(cols, dtype=np.int64).reshape(-1)
    vals = np.asarray(vals, dtype=float).reshape(-1)
    order = np.argsort(rows, kind="stable")
    counts = np.bincount(rows, minlength=n_rows) if rows.size else np.zeros(n_rows, dtype=np.int64)
    starts = np.zeros(n_rows, dtype=np.int32)
    if n_rows > 1:
        starts[1:] = np.cumsum(counts[:-1])
    return starts, cols[order].astype(np.int32), vals[order]


def check_indices(idx: np.ndarray, n_total: int, what: str) -> None:
    """Raise :class:`~mtlmilp.errors.BackendIndexError` unless every index lies in ``[0, n_total)``."""
    if idx.size and (idx.min() < 0 or idx.max() >= n_total):
        raise BackendIndexError(f"{what} indices must lie in [0, {n_total}), got [{idx.min()}, {idx.max()}]")


def bounds_pair(idx, lo, hi, n_total: int, what: str):
    """Validate indices and broadcast a pair of bounds to them."""
    idx = np.asarray(idx, dtype=np.int64).reshape(-1)
    check_indices(idx, n_total, what)
    lo = np.broadcast_to(np.asarray(lo, dtype=float), idx.shape).astype(float)
    hi = np.broadcast_to(np.asarray(hi, dtype=float), idx.shape).astype(float)
    return idx, lo, hi


class ClosedModel:
    """Stands in for a solver library's object after :meth:`Backend.close`: any use raises ``SolverError``."""

    def __init__(self, solver: str):
        self._solver = solver

    def __getattr__(self, name: str):
        raise SolverError(f"the {self._solver} backend was closed; build a new one to solve again")


class Backend(abc.ABC):
    """Interface of a live solver model (see the module docstring).

    A backend is also a context manager that closes itself on exit.
    """

    model: MilpModel
    options: SolverOptions
    relax: bool

    @property
    @abc.abstractmethod
    def n_cols(self) -> int:
        """Current number of columns (grows with :meth:`add_cols`)."""

    @property
    @abc.abstractmethod
    def n_rows(self) -> int:
        """Current number of rows (grows with :meth:`add_rows`)."""

    @abc.abstractmethod
    def solve(self) -> BackendResult:
        """Solve the current model."""

    @abc.abstractmethod
    def change_row_bounds(self, idx, lo, hi) -> None:
        """Set :math:`r^{lo}_i, r^{hi}_i` for rows ``idx`` (scalars broadcast)."""

    @abc.abstractmethod
    def change_col_bounds(self, idx, lo, hi) -> None:
        """Set :math:`l_j, u_j` for columns ``idx`` (scalars broadcast)."""

    @abc.abstractmethod
    def set_integrality(self, idx, integer) -> None:
        """Mark columns ``idx`` integer (``True``) or continuous."""

    @abc.abstractmethod
    def add_cols(self, lb, ub, cost=0.0, integer=False) -> np.ndarray:
        """Append columns (no matrix entries); returns their indices."""

    @abc.abstractmethod
    def add_rows(self, rows, cols, vals, lo, hi) -> np.ndarray:
        """Append rows given as local COO triplets; returns their indices."""

    @abc.abstractmethod
    def change_costs(self, idx, costs) -> None:
        """Set the objective coefficients :math:`c_j` of columns ``idx`` (scalars broadcast)."""

    @abc.abstractmethod
    def set_start(self, x) -> None:
        """Offer a full primal vector as a MIP start."""

    def write_model(self, path: str) -> None:
        """Write the current model to ``path`` (``.mps`` or ``.lp``), for any other MILP solver."""
        raise SolverError(f"the {type(self).__name__} backend cannot write models")

    def set_time_limit(self, seconds: float | None) -> None:
        """Wall-clock limit of each following :meth:`solve`, in seconds (``None``: none).

        Updates :attr:`options`; a backend whose library keeps the limit as its own
        parameter overrides this to set it too.
        """
        self.options = replace(self.options, time_limit=seconds)

    @abc.abstractmethod
    def set_presolve(self, on: bool) -> None:
        """Switch the solver's presolve on (the default) or off.

        Off suits an LP that is re-solved warm after small edits: presolve would
        discard the basis the next solve starts from.
        """

    @abc.abstractmethod
    def close(self) -> None:
        """Free the solver's model now (idempotent); any later use raises ``SolverError``."""

    def tune_for_resolves(self) -> None:
        """Prefer options that make many small warm re-solves of one LP cheap (a no-op where none apply)."""

    def dual_ray(self):
        """After an LP solve that proved infeasibility: a Farkas ray over the rows (length ``n_rows``), or ``None``.

        Rows with a nonzero entry form an infeasible subsystem together with the column bounds (a hint:
        callers that rely on it re-check it).  A backend that cannot tell returns ``None``.
        """
        return None

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def model_names(model: MilpModel) -> tuple[list[str], list[str]]:
    """Column and row names for a written model: ``BLOCK_i`` from the model's named blocks, else ``c_j`` / ``r_i``.

    Names keep only letters, digits and ``_`` (what both the LP and the MPS formats accept).
    """
    import re

    def names(count: int, blocks, fallback: str) -> list[str]:
        out = [f"{fallback}_{j}" for j in range(count)]
        for block, idx in blocks.items():
            stem = re.sub(r"[^A-Za-z0-9_]", "_", str(block)) or fallback
            for i, j in enumerate(np.asarray(idx, dtype=int)):
                if 0 <= j < count:
                    out[j] = f"{stem}_{i}"
        seen: dict[str, int] = {}
        for j, name in enumerate(out):  # a column in two blocks: keep every name unique
            if name in seen:
                out[j] = f"{name}_{j}"
            seen[out[j]] = j
        return out

    return names(model.n_cols, model.col_blocks, "c"), names(model.n_rows, model.row_blocks, "r")
