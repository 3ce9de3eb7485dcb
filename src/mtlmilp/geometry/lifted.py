"""A polytope of a high-dimensional space whose faces read only a few coordinates, stored sparsely.

A team of ``n`` agents lives in a stacked output space of ``n p`` coordinates, and the separation of
agents ``i`` and ``j`` is a polytope whose ``2p`` faces read only their ``2p`` outputs.  Stored densely,
the ``n (n - 1) / 2`` pair regions take ``n^3 p^2`` numbers (300 planar robots: 860 MB); stored as

.. math::

    L = \\{ y \\in \\mathbb{R}^D : A_c\\, y_S \\le b \\}, \\qquad S = (s_1, \\dots, s_m),

the compact polytope :math:`\\{z \\in \\mathbb{R}^m : A_c z \\le b\\}` (``base``) and the coordinates
``S`` it reads, each takes ``O(p^2)``.  Every measure reads only ``y_S``: the slacks and margin are the
base's at ``y_S``, and so is the Euclidean distance (the other coordinates are free, so the nearest point
of :math:`L` differs from ``y`` only in ``S``); the Chebyshev radius is the base's.  ``A`` is still
there for code that reads it, built dense on every access and never kept.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from ..errors import RegionError
from .polytope import Polytope

__all__ = ["LiftedPolytope"]


class LiftedPolytope(Polytope):
    """``{y in R^dim : base.A @ y[columns] <= base.b}`` (see the module docstring).

    Parameters
    ----------
    base : Polytope
        The compact polytope, of dimension ``len(columns)``.
    columns : sequence of int
        The coordinates of the big space it reads, distinct, in ``[0, dim)``.
    dim : int
        The dimension of the big space.
    """

    def __init__(self, base: Polytope, columns: Sequence[int], dim: int, name: str = ""):
        cols = np.asarray(columns, dtype=np.int64).reshape(-1)
        if cols.size != base.dim or len(set(cols.tolist())) != cols.size or cols.size == 0 \
                or cols.min() < 0 or cols.max() >= dim:
            raise RegionError(f"a lifted polytope needs {base.dim} distinct columns in [0, {dim}), got "
                              f"{cols.tolist()!r:.60}")
        cols.setflags(write=False)
        object.__setattr__(self, "base", base)
        object.__setattr__(self, "columns", cols)
        object.__setattr__(self, "_dim", int(dim))
        object.__setattr__(self, "name", name)

    base: Polytope
    columns: np.ndarray
    _dim: int

    @property
    def A(self) -> np.ndarray:  # noqa: N802 - the name of the matrix everywhere
        """The dense ``(faces, dim)`` matrix, built on every access (read-only; never kept)."""
        out = np.zeros((self.base.n_faces, self._dim))
        out[:, self.columns] = self.base.A
        out.setflags(write=False)
        return out

    @property
    def b(self) -> np.ndarray:
        return self.base.b

    @property
    def dim(self) -> int:
        return self._dim

    @property
    def n_faces(self) -> int:
        return self.base.n_faces

    def _lifted(self, base: Polytope, name: str) -> "LiftedPolytope":
        return LiftedPolytope(base, self.columns.tolist(), self._dim, name)

    def bloat(self, r: float) -> "LiftedPolytope":
        return self._lifted(self.base.bloat(r), self.name)

    def shrink(self, r: float) -> "LiftedPolytope":
        return self._lifted(self.base.shrink(r), self.name)

    def renamed(self, name: str) -> "LiftedPolytope":
        return self._lifted(self.base, name)

    def restricted(self, kept: Sequence[int]) -> Polytope:
        """The polytope in the coordinates ``kept`` of the big space (in that order), which must hold every
        column it reads: lifted again when that space is much larger than its own, else dense."""
        where = {int(c): k for k, c in enumerate(kept)}
        try:
            cols = [where[int(c)] for c in self.columns]
        except KeyError:
            raise RegionError(f"{self.name or 'a lifted polytope'} reads a coordinate outside the kept ones") from None
        if len(kept) > 4 * len(cols):
            return LiftedPolytope(self.base, cols, len(kept), self.name)
        A = np.zeros((self.n_faces, len(kept)))
        A[:, cols] = self.base.A
        return Polytope(A, self.b, self.name)

    def __eq__(self, other: object) -> bool:
        if isinstance(other, LiftedPolytope):
            return self._dim == other._dim and bool(np.array_equal(self.columns, other.columns)) \
                and self.base == other.base
        if isinstance(other, Polytope):
            return self.dim == other.dim and self.n_faces == other.n_faces and \
                bool(np.array_equal(self.A, other.A) and np.array_equal(self.b, other.b))
        return NotImplemented

    def __hash__(self) -> int:  # equal to a dense Polytope's with the same A and b (computed once)
        cached = self.__dict__.get("_hash")
        if cached is None:
            cached = hash((self.A.tobytes(), self.b.tobytes()))
            object.__setattr__(self, "_hash", cached)
        return cached

    # --- measures: the base's, at the coordinates it reads ------------------------
    def _slacks(self, Y: np.ndarray) -> np.ndarray:
        return self.base._slacks(Y[:, self.columns])

    def _margin(self, Y: np.ndarray) -> np.ndarray:
        return self.base._margin(Y[:, self.columns])

    def distance(self, y) -> np.ndarray:
        Y, single = self._points(y)
        out = self.base.distance(Y[:, self.columns])
        return out[0] if single else out

    def chebyshev(self) -> tuple[np.ndarray | None, float]:
        centre, radius = self.base.chebyshev()
        if centre is None:
            return None, radius
        full = np.zeros(self._dim)
        full[self.columns] = centre
        return full, radius

    def is_empty(self) -> bool:
        return self.base.is_empty()

    def is_bounded(self) -> bool:
        return self._dim == self.base.dim and self.base.is_bounded()

    def bounding_box(self) -> tuple[np.ndarray, np.ndarray]:
        lo, hi = np.full(self._dim, -np.inf), np.full(self._dim, np.inf)
        b_lo, b_hi = self.base.bounding_box()
        lo[self.columns], hi[self.columns] = b_lo, b_hi
        return lo, hi

    def __repr__(self) -> str:
        label = f" {self.name!r}" if self.name else ""
        return f"LiftedPolytope{label}(faces={self.n_faces}, dim={self.dim}, columns={self.columns.tolist()})"
