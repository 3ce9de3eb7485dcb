"""Linear rows of the atoms, with big-M values taken from the output bounds.

For an output vector ``y_k`` with bounds ``lo <= y_k <= hi`` (the column
bounds of the output variables) and a half-space ``a . y <= c``:

* a **safe** atom (a region under no negation, face by face, or a linear
  atom) tightened by ``rho_d`` is ``a_i . y_k <= b_i - rho_d``; guarded by a
  0/1 column ``g`` it becomes ``a_i . y_k + M_i g <= b_i - rho_d + M_i`` with
  ``M_i = max_{lo<=y<=hi} a_i . y - (b_i - rho_d)``;
* an **unsafe** region (negated) bloated by ``rho_d`` is "some face
  separates": binaries ``w_i`` with ``sum_i w_i >= g`` (or ``>= 1``) and
  ``a_i . y_k - M_i w_i >= b_i + rho_d - M_i`` with
  ``M_i = (b_i + rho_d) - min_{lo<=y<=hi} a_i . y`` (the paper's eqs. (3)-(4),
  written with ``w = 1 - z``).

Every ``M_i`` is computed per row from the bounds of the outputs the row
touches; a row that the bounds already satisfy is dropped, a face that can
never separate gets no binary, and an output without a bound that a big-M
needs is an :class:`~mtlmilp.errors.EncodingError` naming it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import cast

import numpy as np

from ..errors import EncodingError
from ..geometry import RegionSchedule
from ..logic import Not, Region
from ..logic.atoms import HalfSpaces, atom_halfspaces, box_extremes
from .model import MilpBuilder

_FEAS_TOL = 1e-9


@dataclass
class RowSink:
    """Collects COO triplets of many rows so that they are added to the builder in one call.

    ``sizes[r]`` is the number of entries of row ``r``; the row indices are made at :meth:`flush`.
    """

    sizes: list[int] = field(default_factory=list)
    cols: list[np.ndarray] = field(default_factory=list)
    vals: list[np.ndarray] = field(default_factory=list)
    lo: list[float] = field(default_factory=list)
    hi: list[float] = field(default_factory=list)

    def add(self, cols, vals, lo: float, hi: float) -> None:
        cols = np.asarray(cols, dtype=np.int64)
        self.sizes.append(cols.size)
        self.cols.append(cols)
        self.vals.append(np.asarray(vals, dtype=float))
        self.lo.append(lo)
        self.hi.append(hi)

    def flush(self, builder: MilpBuilder, name: str) -> np.ndarray:
        if not self.lo:
            return np.zeros(0, dtype=np.int64)
        n = len(self.lo)
        rows = np.repeat(np.arange(n, dtype=np.int64), np.asarray(self.sizes, dtype=np.int64))
        out = builder.add_rows(
            rows, np.concatenate(self.cols), np.concatenate(self.vals),
            np.array(self.lo), np.array(self.hi), name=name, n_rows=n,
        )
        self.__init__()  # type: ignore[misc]
        return out


class AtomEncoder:
    """Emits the rows of atom instances ``(atom, step, guard)`` into a :class:`RowSink`.

    Parameters
    ----------
    y : numpy.ndarray of int, shape (N + 1, p)
        Output columns.
    y_lo, y_hi : numpy.ndarray, shape (p,) or (N + 1, p)
        Output bounds (for the big-M values).
    rho_d : float
        Tightening of every atom (shrink safe, bloat unsafe).
    rho_col : int, optional
        A robustness column ``r`` in ``[rho_d, rho_hi]`` (``max_robustness``):
        the tightening is then ``r`` itself, ``a.y + r <= b`` (safe) and
        ``a.y - r >= b`` (a separating face), with big-M values over ``r``'s range.
    rho_hi : float, optional
        The upper bound of ``rho_col``.
    """

    def __init__(self, builder: MilpBuilder, y: np.ndarray, y_lo, y_hi, regions, output_names, rho_d: float,
                 rho_col: int | None = None, rho_hi: float | None = None):
        self.builder = builder
        self.y = y
        self.y_lo = np.broadcast_to(np.asarray(y_lo, dtype=float), y.shape)
        self.y_hi = np.broadcast_to(np.asarray(y_hi, dtype=float), y.shape)
        self.regions = regions
        self.output_names = tuple(output_names)
        self.rho = float(rho_d)
        self.rho_col = None if rho_col is None else int(rho_col)
        self.rho_hi = self.rho if rho_hi is None else float(rho_hi)
        self.sink = RowSink()
        self._cache: dict[object, HalfSpaces] = {}
        # Hot-path caches (same rows, fewer numpy calls): per atom, the nonzeros of each face; per face and
        # step, the extremes of a.y over the output box (one entry for all steps when the bounds are uniform).
        self._uniform = bool(np.array_equal(self.y_lo, np.broadcast_to(self.y_lo[0], y.shape))
                             and np.array_equal(self.y_hi, np.broadcast_to(self.y_hi[0], y.shape)))
        self._faces: dict[object, list[tuple[np.ndarray, np.ndarray]]] = {}
        self._extremes: dict[tuple, tuple[float, float]] = {}

    def _key(self, node, k: int):
        """Cache key of an atom at step ``k``: the node, and the region's segment when it changes over time."""
        key = node.operand if isinstance(node, Not) else node
        if isinstance(key, Region) and isinstance(self.regions, RegionSchedule) and key.name in self.regions.changing:
            return (key, self.regions.version(key.name, k))
        return key

    def _face_nonzeros(self, node, hs: HalfSpaces, k: int) -> list[tuple[np.ndarray, np.ndarray]]:
        key = self._key(node, k)
        faces = self._faces.get(key)
        if faces is None:
            faces = []
            for a in hs.A:
                nz = np.flatnonzero(a)
                faces.append((nz, a[nz]))
            self._faces[key] = faces
        return faces

    def halfspaces(self, node, k: int = 0) -> HalfSpaces:
        """The atom's rows at step ``k`` (the step matters only for a region that changes over time)."""
        key = self._key(node, k)
        if key not in self._cache:
            atom = node.operand if isinstance(node, Not) else node
            self._cache[key] = atom_halfspaces(atom, self.regions, self.output_names, k)
        return self._cache[key]

    def _bounds(self, a: np.ndarray, k: int, label: str, need: str) -> tuple[float, float]:
        key = (a.tobytes(), -1 if self._uniform else k)
        ext = self._extremes.get(key)
        if ext is None:
            ext = self._extremes[key] = box_extremes(a, self.y_lo[k], self.y_hi[k])
        mn, mx = ext
        if (need == "max" and not np.isfinite(mx)) or (need == "min" and not np.isfinite(mn)):
            bad = [self.output_names[j] for j in np.flatnonzero(a)
                   if not (np.isfinite(self.y_lo[k, j]) and np.isfinite(self.y_hi[k, j]))]
            raise EncodingError(
                f"output '{bad[0] if bad else '?'}' is unbounded, but '{label}' under a disjunction needs "
                "a bound on it for its big-M: give state bounds"
            )
        return mn, mx

    def safe(self, node, k: int, guard: int | None) -> None:
        """``a_i . y_k <= b_i - rho`` for every row, switched on by ``guard`` (None: always)."""
        hs = self.halfspaces(node, k)
        cols_k = self.y[k]
        if self.rho_col is not None:
            self._safe_with_column(node, hs, k, guard)
            return
        for a, b, (nz, a_nz) in zip(hs.A, hs.b, self._face_nonzeros(node, hs, k)):
            thr = b - self.rho
            if guard is None:
                self.sink.add(cols_k[nz], a_nz, -np.inf, thr)
                continue
            _, mx = self._bounds(a, k, hs.label, "max")
            M = mx - thr
            if M <= _FEAS_TOL:
                continue  # the bounds already imply the row
            self.sink.add(np.append(cols_k[nz], guard), np.append(a_nz, M), -np.inf, thr + M)

    def _safe_with_column(self, node, hs: HalfSpaces, k: int, guard: int | None) -> None:
        """``a_i . y_k + r <= b_i`` for every row, switched on by ``guard``; ``M_i = max a_i.y + rho_hi - b_i``."""
        cols_k = self.y[k]
        r = cast(int, self.rho_col)  # this encoding has the robustness column
        for a, b, (nz, a_nz) in zip(hs.A, hs.b, self._face_nonzeros(node, hs, k)):
            cols, vals = np.append(cols_k[nz], r), np.append(a_nz, 1.0)
            if guard is None:
                self.sink.add(cols, vals, -np.inf, b)
                continue
            _, mx = self._bounds(a, k, hs.label, "max")
            M = mx + self.rho_hi - b
            if M <= _FEAS_TOL:
                continue  # the bounds already imply the row
            self.sink.add(np.append(cols, guard), np.append(vals, M), -np.inf, b + M)

    def unsafe(self, node, k: int, guard: int | None) -> np.ndarray | None:
        """Some face of the bloated region separates ``y_k`` (when ``guard`` = 1); returns the face binaries.

        ``None`` means the bounds alone already keep ``y_k`` outside.  With a
        robustness column ``r`` the rows are ``a_i.y_k - r >= b_i - M_i (1 - w_i)``
        (``M_i = b_i + rho_hi - min a_i.y``).
        """
        hs = self.halfspaces(node, k)
        cols_k = self.y[k]
        faces = []
        Ms = []
        for i, (a, b) in enumerate(zip(hs.A, hs.b)):
            thr = b + self.rho
            mn, mx = self._bounds(a, k, hs.label, "min")
            if mn >= b + self.rho_hi - _FEAS_TOL:
                return None  # this face always separates
            if mx < thr - _FEAS_TOL:
                continue  # this face can never separate
            faces.append(i)
            Ms.append(b + self.rho_hi - mn)
        if not faces:  # y_k is inside the bloated region whatever the inputs
            self.false(guard)
            return np.zeros(0, dtype=np.int64)
        w = self.builder.add_vars(len(faces), 0.0, 1.0, integer=True, name="face")
        if guard is None:
            self.sink.add(w, np.ones(len(faces)), 1.0, np.inf)
        else:
            self.sink.add(np.append(w, guard), np.append(np.ones(len(faces)), -1.0), 0.0, np.inf)
        nonzeros = self._face_nonzeros(node, hs, k)
        for wi, i, M in zip(w, faces, Ms):
            nz, a_nz = nonzeros[i]
            if self.rho_col is None:
                self.sink.add(np.append(cols_k[nz], wi), np.append(a_nz, -M), hs.b[i] + self.rho - M, np.inf)
            else:
                self.sink.add(np.concatenate([cols_k[nz], [self.rho_col, wi]]), np.concatenate([a_nz, [-1.0, -M]]),
                              hs.b[i] - M, np.inf)
        return w

    def false(self, guard: int | None) -> None:
        """The guard must be 0 (an unguarded ``false`` makes the model infeasible)."""
        if guard is None:
            col = self.builder.add_vars(1, 0.0, 0.0, name="false")
            self.sink.add(col, [1.0], 1.0, np.inf)
        else:
            self.sink.add([guard], [1.0], -np.inf, 0.0)
