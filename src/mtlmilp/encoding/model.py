"""A solver-independent MILP in matrix form, and a vectorised builder for it.

Every model the encoders produce has the form

.. math::

    \\min_x \\; c^\\top x \\,(+ \\textstyle\\sum_j q_j x_j^2) \\quad \\text{s.t.} \\quad
    r^{lo} \\le A x \\le r^{hi}, \\qquad
    l \\le x \\le u, \\qquad x_j \\in \\mathbb{Z} \\;\\; (j \\in \\mathcal{I}),

with ``±inf`` allowed in every bound and an optional diagonal quadratic
term :math:`q \\ge 0` (the ``quadratic`` objective; absent, the model is a MILP).  Encoders add whole blocks of columns
and rows at once as COO triplets; :meth:`MilpBuilder.build` concatenates them
into one CSC matrix (:class:`CscMatrix`, plain numpy arrays: ``scipy.sparse``
costs about 150 ms of start-up, and HiGHS takes the CSC arrays as they are).  Named blocks (``"dynamics"``, ``"x"``, ...) let a
solver find the rows or columns it wants to change later.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping

import numpy as np

from mtlmilp.errors import EncodingError

__all__ = ["CscMatrix", "MilpBuilder", "MilpModel"]


def _broadcast(value, size: int, name: str) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        return np.full(size, float(arr))
    arr = arr.reshape(-1)
    if arr.size != size:
        raise EncodingError(f"`{name}` has {arr.size} entries, expected {size}")
    return arr


def _freeze(arr: np.ndarray) -> np.ndarray:
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class CscMatrix:
    """A sparse matrix in canonical compressed-column form (sorted row indices, no duplicates).

    Column ``j`` holds ``data[indptr[j]:indptr[j+1]]`` in rows ``indices[indptr[j]:indptr[j+1]]``, as in
    ``scipy.sparse.csc_matrix`` (:meth:`to_scipy` gives one) and HiGHS's ``kColwise`` format.
    """

    shape: tuple[int, int]
    indptr: np.ndarray
    indices: np.ndarray
    data: np.ndarray

    format = "csc"

    @classmethod
    def from_coo(cls, rows, cols, vals, shape: tuple[int, int]) -> "CscMatrix":
        """COO triplets -> canonical CSC; duplicates are summed in the order they were given."""
        n_rows, n_cols = int(shape[0]), int(shape[1])
        rows = np.asarray(rows, dtype=np.int64).reshape(-1)
        cols = np.asarray(cols, dtype=np.int64).reshape(-1)
        vals = np.asarray(vals, dtype=float).reshape(-1)
        order = np.lexsort((rows, cols))  # by column, then row; stable, so duplicates keep their order
        rows, cols, vals = rows[order], cols[order], vals[order]
        if rows.size:
            first = np.ones(rows.size, dtype=bool)
            first[1:] = (rows[1:] != rows[:-1]) | (cols[1:] != cols[:-1])
            if not first.all():
                starts = np.flatnonzero(first)
                vals = np.add.reduceat(vals, starts)
                rows, cols = rows[starts], cols[starts]
        indptr = np.zeros(n_cols + 1, dtype=np.int64)
        np.cumsum(np.bincount(cols, minlength=n_cols), out=indptr[1:])
        return cls((n_rows, n_cols), _freeze(indptr), _freeze(rows), _freeze(vals))

    @property
    def nnz(self) -> int:
        """Number of stored entries."""
        return int(self.data.size)

    def _column_of_entry(self) -> np.ndarray:
        return np.repeat(np.arange(self.shape[1], dtype=np.int64), np.diff(self.indptr))

    def __matmul__(self, x) -> np.ndarray:
        """:math:`A x` for a vector ``x`` of length ``n_cols``."""
        x = np.asarray(x, dtype=float)
        if x.shape != (self.shape[1],):
            raise EncodingError(f"`x` has shape {x.shape}, expected ({self.shape[1]},)")
        return np.bincount(self.indices, weights=self.data * x[self._column_of_entry()], minlength=self.shape[0])

    def toarray(self) -> np.ndarray:
        """The dense matrix."""
        out = np.zeros(self.shape)
        out[self.indices, self._column_of_entry()] = self.data
        return out

    def to_scipy(self):
        """The same matrix as a ``scipy.sparse.csc_matrix`` (imports scipy)."""
        import scipy.sparse as sp  # here: only the Gurobi backend and tests need it

        return sp.csc_matrix((self.data, self.indices, self.indptr), shape=self.shape)

    def tocsr(self):
        """A ``scipy.sparse.csr_matrix`` copy (imports scipy)."""
        return self.to_scipy().tocsr()


@dataclass(frozen=True, eq=False)
class MilpModel:
    """An assembled MILP (see the module docstring for the problem).

    Attributes
    ----------
    c : numpy.ndarray, shape (n_cols,)
        Objective coefficients (minimised).
    A : CscMatrix, shape (n_rows, n_cols)
        Constraint matrix (duplicates summed).
    row_lo, row_hi : numpy.ndarray, shape (n_rows,)
        Row activity bounds.
    col_lo, col_hi : numpy.ndarray, shape (n_cols,)
        Column bounds.
    integrality : numpy.ndarray of bool, shape (n_cols,)
        ``True`` for integer columns.
    row_blocks, col_blocks : dict of str to numpy.ndarray
        Name -> row (column) indices, in the order they were added.
    q : numpy.ndarray, shape (n_cols,), or None
        Diagonal quadratic objective weights (``None``: a linear objective).
    """

    c: np.ndarray
    A: CscMatrix
    row_lo: np.ndarray
    row_hi: np.ndarray
    col_lo: np.ndarray
    col_hi: np.ndarray
    integrality: np.ndarray
    row_blocks: Mapping[str, np.ndarray] = field(default_factory=dict)
    col_blocks: Mapping[str, np.ndarray] = field(default_factory=dict)
    q: np.ndarray | None = None

    @property
    def is_quadratic(self) -> bool:
        """The objective has quadratic terms."""
        return self.q is not None and bool(np.any(self.q != 0))

    @property
    def n_quadratic(self) -> int:
        """Number of columns with a quadratic objective term."""
        return 0 if self.q is None else int(np.count_nonzero(self.q))

    @property
    def n_rows(self) -> int:
        """Number of linear constraints."""
        return self.A.shape[0]

    @property
    def n_cols(self) -> int:
        """Number of variables."""
        return self.A.shape[1]

    @property
    def n_integers(self) -> int:
        """Number of integer columns."""
        return int(np.count_nonzero(self.integrality))

    @property
    def n_binaries(self) -> int:
        """Number of integer columns whose bounds lie within ``[0, 1]``."""
        mask = self.integrality & (self.col_lo >= 0) & (self.col_hi <= 1)
        return int(np.count_nonzero(mask))

    def objective(self, x) -> float:
        """:math:`c^\\top x + \\sum_j q_j x_j^2`."""
        x = np.asarray(x, dtype=float)
        value = float(self.c @ x)
        return value + float(self.q @ (x * x)) if self.q is not None else value

    def max_violation(self, x) -> float:
        """Largest violation of a row bound, column bound or integrality at ``x``."""
        x = np.asarray(x, dtype=float)
        if x.shape != (self.n_cols,):
            raise EncodingError(f"`x` has shape {x.shape}, expected ({self.n_cols},)")
        ax = self.A @ x
        viol = [
            np.max(self.row_lo - ax, initial=0.0),
            np.max(ax - self.row_hi, initial=0.0),
            np.max(self.col_lo - x, initial=0.0),
            np.max(x - self.col_hi, initial=0.0),
        ]
        xi = x[self.integrality]
        viol.append(np.max(np.abs(xi - np.round(xi)), initial=0.0))
        return float(max(viol))


class MilpBuilder:
    """Accumulates columns and rows of a :class:`MilpModel` in blocks.

    Examples
    --------
    >>> b = MilpBuilder()
    >>> x = b.add_vars(2, 0.0, 1.0, cost=[1.0, 2.0], name="x")
    >>> b.add_rows([0, 0], x, [1.0, 1.0], 1.0, np.inf, name="cover")  # x0 + x1 >= 1
    array([0])
    >>> b.build().n_rows
    1
    """

    def __init__(self) -> None:
        self._n_cols = 0
        self._n_rows = 0
        self._c: list[np.ndarray] = []
        self._col_lo: list[np.ndarray] = []
        self._col_hi: list[np.ndarray] = []
        self._integer: list[np.ndarray] = []
        self._row_lo: list[np.ndarray] = []
        self._row_hi: list[np.ndarray] = []
        self._coo_rows: list[np.ndarray] = []
        self._coo_cols: list[np.ndarray] = []
        self._coo_vals: list[np.ndarray] = []
        self._cost_updates: list[tuple[np.ndarray, np.ndarray]] = []
        self._fixes: list[tuple[np.ndarray, np.ndarray]] = []
        self._quadratic: list[tuple[np.ndarray, np.ndarray]] = []
        self._row_blocks: dict[str, list[np.ndarray]] = {}
        self._col_blocks: dict[str, list[np.ndarray]] = {}

    @property
    def n_cols(self) -> int:
        """Columns added so far."""
        return self._n_cols

    @property
    def n_rows(self) -> int:
        """Rows added so far."""
        return self._n_rows

    def add_vars(self, n: int, lb=0.0, ub=np.inf, cost=0.0, integer=False, name: str = "") -> np.ndarray:
        """Add ``n`` columns.

        Parameters
        ----------
        n : int
            Number of columns.
        lb, ub : float or array_like, shape (n,)
            Bounds (``±inf`` allowed).
        cost : float or array_like, shape (n,)
            Objective coefficients.
        integer : bool or array_like of bool, shape (n,)
            Integrality.
        name : str
            Block name; repeated names extend the block.

        Returns
        -------
        numpy.ndarray of int64, shape (n,)
            The new column indices.
        """
        n = int(n)
        if n < 0:
            raise EncodingError(f"`n` = {n} must be non-negative")
        lo = _broadcast(lb, n, "lb")
        hi = _broadcast(ub, n, "ub")
        if np.any(lo > hi):
            i = int(np.flatnonzero(lo > hi)[0])
            raise EncodingError(f"column bounds `lb[{i}]` = {lo[i]} > `ub[{i}]` = {hi[i]} ({name or 'unnamed'})")
        self._col_lo.append(lo)
        self._col_hi.append(hi)
        self._c.append(_broadcast(cost, n, "cost"))
        integ = np.asarray(integer, dtype=bool)
        self._integer.append(np.full(n, bool(integ)) if integ.ndim == 0 else integ.reshape(-1).copy())
        if self._integer[-1].size != n:
            raise EncodingError(f"`integer` has {self._integer[-1].size} entries, expected {n}")
        idx = np.arange(self._n_cols, self._n_cols + n, dtype=np.int64)
        self._n_cols += n
        if name:
            self._col_blocks.setdefault(name, []).append(idx)
        return idx

    def add_rows(self, rows, cols, vals, lo, hi, name: str = "", n_rows: int | None = None) -> np.ndarray:
        """Add a block of rows :math:`lo \\le M v \\le hi` given as COO triplets.

        Parameters
        ----------
        rows : array_like of int
            LOCAL row numbers ``0 .. r-1`` of each nonzero.
        cols : array_like of int
            Global column indices (from :meth:`add_vars`).
        vals : array_like of float
            Coefficients; duplicates are summed.
        lo, hi : float or array_like, shape (r,)
            Row bounds (``±inf`` allowed).
        name : str
            Block name; repeated names extend the block.
        n_rows : int, optional
            Number of rows ``r``; inferred from ``lo``/``hi`` when they are
            arrays, else from ``max(rows) + 1``.

        Returns
        -------
        numpy.ndarray of int64, shape (r,)
            The new row indices.
        """
        rows = np.asarray(rows, dtype=np.int64).reshape(-1)
        cols = np.asarray(cols, dtype=np.int64).reshape(-1)
        vals = np.asarray(vals, dtype=float).reshape(-1)
        if vals.size == 1 and rows.size != 1:
            vals = np.full(rows.size, float(vals[0]))
        if not (rows.size == cols.size == vals.size):
            raise EncodingError(
                f"`rows`, `cols`, `vals` have {rows.size}, {cols.size}, {vals.size} entries; they must match"
            )
        if n_rows is None:
            for bound in (lo, hi):
                if np.ndim(bound) > 0:
                    n_rows = np.asarray(bound).size
                    break
            else:
                n_rows = int(rows.max()) + 1 if rows.size else 0
        r = int(n_rows)
        if rows.size:
            if rows.min() < 0 or rows.max() >= r:
                raise EncodingError(f"local row numbers must lie in [0, {r}), got [{rows.min()}, {rows.max()}]")
            if cols.min() < 0 or cols.max() >= self._n_cols:
                raise EncodingError(
                    f"column indices must lie in [0, {self._n_cols}), got [{cols.min()}, {cols.max()}]"
                )
            if not np.all(np.isfinite(vals)):
                raise EncodingError(f"non-finite coefficient in row block {name or 'unnamed'}")
        row_lo = _broadcast(lo, r, "lo")
        row_hi = _broadcast(hi, r, "hi")
        self._row_lo.append(row_lo)
        self._row_hi.append(row_hi)
        self._coo_rows.append(rows + self._n_rows)
        self._coo_cols.append(cols)
        self._coo_vals.append(vals)
        idx = np.arange(self._n_rows, self._n_rows + r, dtype=np.int64)
        self._n_rows += r
        if name:
            self._row_blocks.setdefault(name, []).append(idx)
        return idx

    def set_cost(self, cols, vals) -> None:
        """Overwrite the objective coefficients of ``cols`` with ``vals``."""
        cols = np.asarray(cols, dtype=np.int64).reshape(-1)
        vals = _broadcast(vals, cols.size, "vals")
        if cols.size and (cols.min() < 0 or cols.max() >= self._n_cols):
            raise EncodingError(f"column indices must lie in [0, {self._n_cols})")
        self._cost_updates.append((cols, vals))

    def add_quadratic(self, cols, weights) -> None:
        """Add :math:`\\sum_j w_j x_j^2` to the objective (``w >= 0``; repeated columns add up)."""
        cols = np.asarray(cols, dtype=np.int64).reshape(-1)
        w = _broadcast(weights, cols.size, "weights")
        if cols.size and (cols.min() < 0 or cols.max() >= self._n_cols):
            raise EncodingError(f"column indices must lie in [0, {self._n_cols})")
        if np.any(w < 0) or not np.all(np.isfinite(w)):
            raise EncodingError("quadratic weights must be finite and non-negative (a convex objective)")
        self._quadratic.append((cols, w))

    def fix_columns(self, cols, vals) -> None:
        """Fix ``cols`` to ``vals`` (both column bounds), e.g. inputs that were already applied."""
        cols = np.asarray(cols, dtype=np.int64).reshape(-1)
        vals = _broadcast(vals, cols.size, "vals")
        if cols.size and (cols.min() < 0 or cols.max() >= self._n_cols):
            raise EncodingError(f"column indices must lie in [0, {self._n_cols})")
        self._fixes.append((cols, vals))

    def col_block(self, name: str) -> np.ndarray:
        """Column indices of a named block (empty if unknown)."""
        parts = self._col_blocks.get(name, [])
        return np.concatenate(parts) if parts else np.zeros(0, dtype=np.int64)

    def row_block(self, name: str) -> np.ndarray:
        """Row indices of a named block (empty if unknown)."""
        parts = self._row_blocks.get(name, [])
        return np.concatenate(parts) if parts else np.zeros(0, dtype=np.int64)

    def build(self) -> MilpModel:
        """Assemble the accumulated blocks into a :class:`MilpModel` (one COO -> CSC)."""

        def cat(parts, dtype):
            return np.concatenate(parts).astype(dtype, copy=False) if parts else np.zeros(0, dtype)

        c = cat(self._c, float).copy()
        for cols, vals in self._cost_updates:
            c[cols] = vals
        col_lo = cat(self._col_lo, float).copy()
        col_hi = cat(self._col_hi, float).copy()
        for cols, vals in self._fixes:
            col_lo[cols] = vals
            col_hi[cols] = vals
        A = CscMatrix.from_coo(cat(self._coo_rows, np.int64), cat(self._coo_cols, np.int64),
                               cat(self._coo_vals, float), (self._n_rows, self._n_cols))
        q = None
        if self._quadratic:
            q = np.zeros(self._n_cols)
            for cols, w in self._quadratic:
                np.add.at(q, cols, w)
            q = _freeze(q)
        return MilpModel(
            c=_freeze(c),
            A=A,
            row_lo=_freeze(cat(self._row_lo, float).copy()),
            row_hi=_freeze(cat(self._row_hi, float).copy()),
            col_lo=_freeze(col_lo),
            col_hi=_freeze(col_hi),
            integrality=_freeze(cat(self._integer, bool).copy()),
            row_blocks={k: _freeze(np.concatenate(v)) for k, v in self._row_blocks.items()},
            col_blocks={k: _freeze(np.concatenate(v)) for k, v in self._col_blocks.items()},
            q=q,
        )
