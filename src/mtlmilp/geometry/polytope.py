"""Convex polytopes ``{y : A y <= b}`` with unit-length rows.

The paper (section 2) assumes every predicate set is such a polytope with the
rows of ``A`` normalised, so that ``b_i - a_i . y`` is the Euclidean distance
from ``y`` to the i-th face's hyperplane.  Two robustness measures follow:

* the **margin** ``m(y) = min_i (b_i - a_i . y)``: the exact signed distance
  inside, and outside a lower bound ``-max_i(a_i . y - b_i) >= -dist(y, P)``
  that is linear per face (what the MILP encodings use);
* the exact **signed Euclidean distance** (S-TaLiRo's): the margin inside,
  ``-dist(y, P)`` outside, which can be larger in magnitude near corners.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from ..errors import RegionError

_ROW_TOL = 1e-12
#: :meth:`Polytope.distance` keeps the projections of every face set up to this many numbers.
_CACHED_PROJECTIONS = 200_000


@dataclass(frozen=True, eq=False)
class Polytope:
    """``{y : A y <= b}``; rows of ``A`` are rescaled to unit length at construction.

    Parameters
    ----------
    A : array_like, shape (f, d)
        One row per face; a zero row is an error.
    b : array_like, shape (f,)
    name : str, optional
        Used in error messages only.
    """

    A: np.ndarray
    b: np.ndarray
    name: str = ""

    def __init__(self, A, b, name: str = ""):
        label = _label(name)
        A = _floats(A, "A", label, ndmin=2)
        b = _floats(b, "b", label).reshape(-1)
        if A.ndim != 2 or A.shape[0] == 0 or A.shape[1] == 0:
            raise RegionError(f"{label}: `A` must be a non-empty (faces x dimension) matrix, got shape {A.shape}")
        if b.shape[0] != A.shape[0]:
            raise RegionError(f"{label}: `b` has {b.shape[0]} entries, `A` has {A.shape[0]} rows")
        if not (np.all(np.isfinite(A)) and np.all(np.isfinite(b))):
            raise RegionError(f"{label}: `A` and `b` must be finite")
        # the norm of each row, computed on the row divided by its largest entry: ``np.linalg.norm``
        # overflows to inf for rows above ~1e154 (and a row divided by inf is 0: the whole space)
        with np.errstate(over="ignore"):
            norms = np.linalg.norm(A, axis=1)
        huge = ~np.isfinite(norms)
        if huge.any():
            peak = np.abs(A[huge]).max(axis=1)
            with np.errstate(over="ignore"):  # beyond double precision stays inf: the error below names the row
                norms[huge] = peak * np.linalg.norm(A[huge] / peak[:, None], axis=1)
        zero = np.flatnonzero(norms < _ROW_TOL)
        if zero.size:
            raise RegionError(f"{label}: row {int(zero[0])} of `A` is zero")
        if not np.all(np.isfinite(norms)):
            bad = int(np.flatnonzero(~np.isfinite(norms))[0])
            raise RegionError(f"{label}: row {bad} of `A` is too large to normalise in double precision")
        A = A / norms[:, None]
        b = b / norms
        if not (np.all(np.isfinite(A)) and np.all(np.isfinite(b))):
            raise RegionError(f"{label}: `b` divided by the row norms of `A` leaves double precision")
        A.setflags(write=False)
        b.setflags(write=False)
        object.__setattr__(self, "A", A)
        object.__setattr__(self, "b", b)
        object.__setattr__(self, "name", name)

    # --- construction ---------------------------------------------------------
    @classmethod
    def box(cls, lo: ArrayLike, hi: ArrayLike, name: str = "") -> "Polytope":
        """The axis-aligned box ``lo <= y <= hi`` (faces ordered +e0, -e0, +e1, -e1, ...)."""
        label = _label(name, "box")
        lo = _floats(lo, "lo", label).reshape(-1)
        hi = _floats(hi, "hi", label).reshape(-1)
        if lo.shape != hi.shape:
            raise RegionError(f"{label}: `lo` has {lo.size} entries, `hi` has {hi.size}")
        bad = np.flatnonzero(lo > hi)
        if bad.size:
            i = int(bad[0])
            raise RegionError(f"{label} is empty: lower bound {lo[i]:g} exceeds upper bound {hi[i]:g} in dimension {i}")
        d = lo.size
        A = np.zeros((2 * d, d))
        A[0::2] = np.eye(d)
        A[1::2] = -np.eye(d)
        b = np.empty(2 * d)
        b[0::2] = hi
        b[1::2] = -lo
        return cls(A, b, name)

    def bloat(self, r: float) -> "Polytope":
        """``{y : A y <= b + r}`` (the paper's eq. predRobust for unsafe sets)."""
        return Polytope(self.A, self.b + r, self.name)

    def shrink(self, r: float) -> "Polytope":
        """``{y : A y <= b - r}`` (for safe sets); may be empty."""
        return Polytope(self.A, self.b - r, self.name)

    def renamed(self, name: str) -> "Polytope":
        return Polytope(self.A, self.b, name)

    # --- shape --------------------------------------------------------------
    @property
    def dim(self) -> int:
        return int(self.A.shape[1])

    @property
    def n_faces(self) -> int:
        return int(self.A.shape[0])

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Polytope):
            return NotImplemented
        return self.A.shape == other.A.shape and bool(np.array_equal(self.A, other.A) and np.array_equal(self.b, other.b))

    def __hash__(self) -> int:
        return hash((self.A.tobytes(), self.b.tobytes()))

    def __repr__(self) -> str:
        label = f" {self.name!r}" if self.name else ""
        return f"Polytope{label}(faces={self.n_faces}, dim={self.dim})"

    # --- measures -------------------------------------------------------------
    def _points(self, y) -> tuple[np.ndarray, bool]:
        Y = np.asarray(y, dtype=float)
        single = Y.ndim == 1
        Y = Y.reshape(1, -1) if single else Y
        if Y.ndim != 2 or Y.shape[1] != self.dim:
            raise RegionError(f"{_label(self.name)} is {self.dim}-dimensional, points have shape {np.shape(y)}")
        return Y, single

    # ``b_i - a_i . y`` is summed output by output, ``b_i - ((a_i0 y_0 + a_i1 y_1) + ...)``, never by a
    # matrix product: ``Y @ A.T`` of a (T x d) by (d x f) matrix goes to BLAS, whose threads make it
    # several times slower on a long trajectory than these d broadcast passes.  The order of the sums is
    # fixed, so slacks and margins agree bit for bit whichever of them is asked.
    def _slacks(self, Y: np.ndarray) -> np.ndarray:
        S = Y[:, 0:1] * self.A[:, 0]
        for j in range(1, self.dim):
            S += Y[:, j : j + 1] * self.A[:, j]
        return np.subtract(self.b, S, out=S)

    def slacks(self, y) -> np.ndarray:
        """``b - A y`` per point and face: shape (T, f), or (f,) for one point."""
        Y, single = self._points(y)
        S = self._slacks(Y)
        return S[0] if single else S

    def _margin(self, Y: np.ndarray) -> np.ndarray:
        if Y.shape[0] * self.n_faces <= 4096:
            return self._slacks(Y).min(axis=1)
        # a long trajectory: face by face into two buffers (no (T x f) matrix; fresh memory is slow)
        out, term = np.full(Y.shape[0], np.inf), np.empty(Y.shape[0])
        acc = np.empty(Y.shape[0])
        for i in range(self.n_faces):
            np.multiply(Y[:, 0], self.A[i, 0], out=acc)
            for j in range(1, self.dim):
                acc += np.multiply(Y[:, j], self.A[i, j], out=term)
            np.minimum(out, np.subtract(self.b[i], acc, out=acc), out=out)
        return out

    def margin(self, y):
        """``min_i (b_i - a_i . y)``: positive inside; vectorised over the rows of ``y``."""
        Y, single = self._points(y)
        m = self._margin(Y)
        return float(m[0]) if single else m

    def contains(self, y, tol: float = 0.0):
        m = self.margin(y)
        return m >= -tol

    def signed_distance(self, y):
        """Exact signed Euclidean distance: the margin inside, ``-dist(y, P)`` outside.

        The projection onto ``P`` lies in the relative interior of some face
        ``{A_S z = b_S}`` with ``|S| <= d`` active rows; every feasible
        projection onto such an affine set is a point of ``P``, so the smallest
        distance over the feasible candidates is the distance to ``P``.  Exact,
        and vectorised over points; meant for low dimensions and few faces.
        """
        Y, single = self._points(y)
        margin = self._margin(Y)
        out = np.asarray(margin, dtype=float).copy()
        outside = margin < 0
        if np.any(outside):
            out[outside] = -self.distance(Y[outside])
        return float(out[0]) if single else out

    def distance(self, y) -> np.ndarray:
        """Euclidean distance from each point to ``P`` (0 inside)."""
        Y, single = self._points(y)
        self.require_nonempty()
        best = np.where((self.b[None, :] - Y @ self.A.T).min(axis=1) >= 0, 0.0, np.inf)
        tol = 1e-9 * (1.0 + np.abs(self.b).max())
        face_sets = sum(math.comb(self.n_faces, k) for k in range(1, min(self.dim, self.n_faces) + 1))
        if face_sets * self.dim ** 2 > _CACHED_PROJECTIONS:
            return self._distance_by_face_sets(Y, best, tol, single)
        P, q = self._projections()
        if len(P):
            # the step onto each candidate face {A_S z = b_S}: Y @ P_S - q_S (one pass over every candidate)
            steps = np.einsum("td,cde->cte", Y, P) - q[:, None, :]          # (C, T, d)
            Z = Y[None] - steps
            feasible = (np.einsum("cte,fe->ctf", Z, self.A) - self.b).max(axis=2) <= tol
            dist = np.linalg.norm(steps, axis=2)
            dist = np.where(feasible, dist, np.inf).min(axis=0)
            best = np.minimum(best, dist)
        return best[0] if single else best

    def _distance_by_face_sets(self, Y, best, tol, single):
        """:meth:`distance` one face set at a time (a polytope too large to keep every projection)."""
        for rows, As, gram in self._independent_face_sets():
            resid = Y @ As.T - self.b[rows]                # (T, size)
            step = np.linalg.solve(gram, resid.T).T @ As   # (T, d)
            Z = Y - step
            feasible = (Z @ self.A.T - self.b[None, :]).max(axis=1) <= tol
            dist = np.linalg.norm(step, axis=1)
            best = np.where(feasible & (dist < best), dist, best)
        return best[0] if single else best

    def _independent_face_sets(self):
        """Every set ``S`` of at most ``dim`` faces with independent rows, as ``(S, A_S, A_S A_S^T)``."""
        for size in range(1, min(self.dim, self.n_faces) + 1):
            for combo in itertools.combinations(range(self.n_faces), size):
                rows = list(combo)
                As = self.A[rows]
                gram = As @ As.T
                if np.linalg.matrix_rank(gram) == size:
                    yield rows, As, gram

    def _projections(self) -> tuple[np.ndarray, np.ndarray]:
        """For every set ``S`` of at most ``dim`` faces with independent rows, the projection onto
        ``{A_S z = b_S}`` as ``y -> y - (y P_S - q_S)``: ``P_S = A_S^T G^-1 A_S``, ``q_S = b_S^T G^-1 A_S``
        (``G = A_S A_S^T``).  Cached: they depend on the polytope only."""
        cached = self.__dict__.get("_projection_cache")
        if cached is None:
            Ps, qs = [], []
            for rows, As, gram in self._independent_face_sets():
                inv = np.linalg.inv(gram)
                Ps.append(As.T @ inv @ As)
                qs.append(self.b[rows] @ inv @ As)
            d = self.dim
            cached = (np.array(Ps).reshape(-1, d, d), np.array(qs).reshape(-1, d))
            object.__setattr__(self, "_projection_cache", cached)
        return cached

    # --- checks -----------------------------------------------------------------
    def chebyshev(self) -> tuple[np.ndarray | None, float]:
        """Centre and radius of the largest inscribed ball (radius < 0: empty; capped at 1e9 when unbounded)."""
        from .small_lp import solve_small_lp

        d = self.dim
        c = np.zeros(d + 1)
        c[-1] = -1.0
        A_ub = np.hstack([self.A, np.ones((self.n_faces, 1))])
        res = solve_small_lp(c, A_ub, self.b, [(None, None)] * d + [(None, 1e9)])
        if res.status != "optimal" or res.x is None:
            return None, -np.inf
        return res.x[:d], float(res.x[-1])

    def is_empty(self) -> bool:
        # Cached: a polytope is immutable, and the monitor asks on every Euclidean evaluation.
        cached = self.__dict__.get("_empty")
        if cached is None:
            _, radius = self.chebyshev()
            cached = radius < -1e-12
            object.__setattr__(self, "_empty", cached)
        return cached

    def is_bounded(self) -> bool:
        """True when ``{A y <= 0} = {0}``, i.e. no direction escapes every face."""
        from .small_lp import solve_small_lp

        for j in range(self.dim):
            for sign in (1.0, -1.0):
                c = np.zeros(self.dim)
                c[j] = -sign
                res = solve_small_lp(c, self.A, np.zeros(self.n_faces), [(-1, 1)] * self.dim)
                if res.status == "optimal" and res.fun is not None and -res.fun > 1e-9:
                    return False
        return True

    def require_nonempty(self) -> None:
        if self.is_empty():
            raise RegionError(f"{_label(self.name)} is empty: no point satisfies all {self.n_faces} faces")

    def require_bounded(self) -> None:
        if not self.is_bounded():
            raise RegionError(f"{_label(self.name)} is unbounded, but a bounded region is needed here")

    def bounding_box(self) -> tuple[np.ndarray, np.ndarray]:
        """Per-dimension [lo, hi] by LP (may be infinite)."""
        from .small_lp import solve_small_lp

        lo = np.empty(self.dim)
        hi = np.empty(self.dim)
        for j in range(self.dim):
            for sign, store in ((1.0, lo), (-1.0, hi)):
                c = np.zeros(self.dim)
                c[j] = sign
                res = solve_small_lp(c, self.A, self.b, [(None, None)] * self.dim)
                store[j] = sign * res.fun if res.status == "optimal" and res.fun is not None else (-np.inf if sign > 0 else np.inf)
        return lo, hi

    def vertices(self) -> np.ndarray:
        """Vertices of a bounded, non-empty 2-D polytope in counter-clockwise order (for plots)."""
        if self.dim != 2:
            raise RegionError(f"vertices are only computed for 2-D polytopes, this one is {self.dim}-D")
        self.require_nonempty()
        self.require_bounded()
        pts = []
        for i, j in itertools.combinations(range(self.n_faces), 2):
            M = self.A[[i, j]]
            if abs(np.linalg.det(M)) < 1e-12:
                continue
            p = np.linalg.solve(M, self.b[[i, j]])
            if np.all(self.A @ p - self.b <= 1e-9):
                pts.append(p)
        P = np.unique(np.round(np.array(pts), 12), axis=0) + 0.0  # no -0.0
        centre = P.mean(axis=0)
        order = np.argsort(np.arctan2(P[:, 1] - centre[1], P[:, 0] - centre[0]))
        return P[order]


def _label(name: str, unnamed: str = "polytope") -> str:
    """How error messages name a polytope: ``region 'name'``, or ``unnamed`` when it has no name."""
    return f"region {name!r}" if name else unnamed


def _floats(value, what: str, label: str, ndmin: int = 0) -> np.ndarray:
    """``value`` as a float array, or a :class:`RegionError` naming the argument."""
    try:
        return np.array(value, dtype=float, ndmin=ndmin)
    except (TypeError, ValueError) as exc:
        raise RegionError(f"{label}: `{what}` must be numeric, got {value!r:.60}: {exc}") from None
