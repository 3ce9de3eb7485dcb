"""Bounded additive disturbances and the disturbance-feedback policies that counter them.

The disturbed model is

.. math::

    x_{k+1} = A x_k + B u_k + E w_k, \\qquad
    \\underline{w} \\le w_k \\le \\overline{w} \\quad (k = 0 .. N-1),

with ``E`` of shape ``(n, q)``.  A policy of the class of Goulart, Kerrigan and Maciejowski
(Automatica 2006) is affine in the past disturbances,

.. math::

    u_k = v_k + \\sum_{j<k} K_{kj} w_j ,

(open loop: ``K = 0``), and :meth:`DisturbancePolicy.simulate` runs it against a disturbance
sequence.  The synthesis (:mod:`mtlmilp.solvers.robust`) works with the box's midpoint
``c = (lower + upper) / 2`` and radius ``r = (upper - lower) / 2``: ``w_j = c + d_j`` with
``|d_j| <= r``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import SystemModelError
from .checks import argument_error, float_array, read_only

__all__ = ["Disturbance", "DisturbancePolicy", "box_vertices_samples", "POLICIES"]

#: The policy classes of robust synthesis: ``affine`` (disturbance feedback, the default) and ``open-loop``.
POLICIES = ("affine", "open-loop")


@dataclass(frozen=True, eq=False)
class Disturbance:
    """An additive disturbance ``E w_k`` with ``w_k`` in the box ``[lower, upper]``.

    Parameters
    ----------
    matrix : array_like, shape (n, q)
        ``E``: how each disturbance component enters the state.
    lower, upper : array_like, shape (q,)
        The box; finite, ``lower <= upper`` (scalars broadcast to ``q``).

    Raises
    ------
    SystemModelError
        Naming the field: "`disturbance.lower[1]` = 0.2 is above `disturbance.upper[1]` = 0.1".
    """

    matrix: np.ndarray
    lower: np.ndarray
    upper: np.ndarray

    def __post_init__(self) -> None:
        E = float_array(self.matrix, "disturbance.matrix")
        if E.ndim == 1:
            E = E.reshape(-1, 1)
        if E.ndim != 2 or E.size == 0:
            raise argument_error(SystemModelError, "disturbance.matrix",
                                 f"must be a non-empty (n, q) matrix, got shape {E.shape}")
        if not np.all(np.isfinite(E)):
            raise argument_error(SystemModelError, "disturbance.matrix", "must be finite")
        q = E.shape[1]
        bounds = []
        for what, value in (("lower", self.lower), ("upper", self.upper)):
            arr = float_array(value, f"disturbance.{what}")
            if arr.ndim == 0:
                arr = np.full(q, float(arr))
            arr = arr.reshape(-1) if arr.ndim == 1 else arr
            if arr.shape != (q,):
                raise argument_error(SystemModelError, f"disturbance.{what}",
                                     f"has shape {arr.shape}, expected ({q},) (one entry per column of the matrix)")
            bad = np.flatnonzero(~np.isfinite(arr))
            if bad.size:
                raise argument_error(SystemModelError, f"disturbance.{what}", f"= {arr[bad[0]]} must be finite",
                                     index=int(bad[0]))
            bounds.append(arr)
        lo, hi = bounds
        bad = np.flatnonzero(lo > hi)
        if bad.size:
            i = int(bad[0])
            raise argument_error(SystemModelError, "disturbance.lower",
                                 f"= {lo[i]:g} is above `disturbance.upper[{i}]` = {hi[i]:g}", index=i)
        object.__setattr__(self, "matrix", read_only(E))
        object.__setattr__(self, "lower", read_only(lo))
        object.__setattr__(self, "upper", read_only(hi))

    @property
    def n_states(self) -> int:
        return int(self.matrix.shape[0])

    @property
    def n_components(self) -> int:
        """``q``, the size of ``w_k``."""
        return int(self.matrix.shape[1])

    @property
    def midpoint(self) -> np.ndarray:
        """``c = (lower + upper) / 2``: the nominal disturbance (``w = 0`` need not lie in the box)."""
        return (self.lower + self.upper) / 2.0

    @property
    def radius(self) -> np.ndarray:
        """``r = (upper - lower) / 2``."""
        return (self.upper - self.lower) / 2.0

    def check_system(self, n_states: int) -> None:
        """``E`` must have one row per state."""
        if self.n_states != n_states:
            raise argument_error(SystemModelError, "disturbance.matrix",
                                 f"has {self.n_states} rows, the system has {n_states} states")

    def sample(self, rng: np.random.Generator, steps: int) -> np.ndarray:
        """``steps`` disturbances drawn uniformly in the box, shape ``(steps, q)``."""
        return rng.uniform(self.lower, self.upper, size=(steps, self.n_components))

    def nominal_sequence(self, steps: int, history: int = 0) -> np.ndarray:
        """The sequence of the synthesis's nominal trajectory, shape ``(steps, q)``: the midpoint ``c`` from
        step ``history`` on, 0 before it (a receding-horizon re-plan's measured past, whose disturbances
        already acted and are carried by its fixed inputs)."""
        w = np.repeat(self.midpoint[None, :], steps, axis=0)
        w[: max(0, min(int(history), steps))] = 0.0
        return w

    def scaled(self, factor: float) -> "Disturbance":
        """The box scaled about its midpoint by ``factor``."""
        c, r = self.midpoint, self.radius * float(factor)
        return Disturbance(self.matrix, c - r, c + r)

    def to_dict(self) -> dict:
        return {"matrix": self.matrix.tolist(), "lower": self.lower.tolist(), "upper": self.upper.tolist()}

    def __repr__(self) -> str:
        return f"Disturbance(n={self.n_states}, q={self.n_components}, lower={self.lower.tolist()}, " \
               f"upper={self.upper.tolist()})"


@dataclass(frozen=True, eq=False)
class DisturbancePolicy:
    """A disturbance-feedback policy ``u_k = v_k + sum_{j<k} K_kj w_j``.

    Parameters
    ----------
    feedforward : array_like, shape (N, m)
        ``v``.
    gains : array_like, shape (N, N, m, q), optional
        ``K``, zero for ``j >= k`` (causal); ``None`` in open loop.
    kind : {"affine", "open-loop"}
        The policy class it was synthesised in.
    """

    feedforward: np.ndarray
    gains: np.ndarray | None = None
    kind: str = field(default="affine")

    def __post_init__(self) -> None:
        v = np.array(self.feedforward, dtype=float)
        if v.ndim != 2:
            raise argument_error(SystemModelError, "feedforward", f"must be (N, m), got shape {v.shape}")
        object.__setattr__(self, "feedforward", read_only(v))
        if self.gains is not None:
            K = np.array(self.gains, dtype=float)
            N, m = v.shape
            if K.ndim != 4 or K.shape[:3] != (N, N, m):
                raise argument_error(SystemModelError, "gains", f"must be (N, N, m, q) = ({N}, {N}, {m}, q), "
                                                                f"got shape {K.shape}")
            if np.any(K[np.triu_indices(N)[0], np.triu_indices(N)[1]] != 0):
                raise argument_error(SystemModelError, "gains", "must be zero for j >= k (the policy is causal)")
            object.__setattr__(self, "gains", read_only(K))
        if self.kind not in POLICIES:
            raise argument_error(SystemModelError, "kind", f"must be one of {', '.join(POLICIES)}, got {self.kind!r}")

    @property
    def horizon_steps(self) -> int:
        return int(self.feedforward.shape[0])

    def inputs(self, w: np.ndarray) -> np.ndarray:
        """The inputs ``u_0 .. u_{N-1}`` the policy applies against ``w`` (N, q)."""
        u = np.array(self.feedforward)
        if self.gains is not None:
            u = u + np.einsum("kjmq,jq->km", self.gains, np.asarray(w, float))
        return u

    def input_at(self, k: int, w_past: np.ndarray) -> np.ndarray:
        """``u_k`` from the disturbances ``w_0 .. w_{k-1}`` seen so far (rows of ``w_past``)."""
        u = np.array(self.feedforward[k])
        if self.gains is not None and k > 0:
            u = u + np.einsum("jmq,jq->m", self.gains[k, :k], np.asarray(w_past, float)[:k])
        return u

    def simulate(self, A: np.ndarray, B: np.ndarray, E: np.ndarray, x0: np.ndarray,
                 w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(x, u)`` of ``x_{k+1} = A x_k + B u_k + E w_k`` under the policy; ``w`` is (N, q)."""
        w = np.asarray(w, float)
        u = self.inputs(w)
        x = np.zeros((len(u) + 1, len(x0)))
        x[0] = x0
        for k in range(len(u)):
            x[k + 1] = A @ x[k] + B @ u[k] + E @ w[k]
        return x, u

    def to_dict(self) -> dict:
        return {"kind": self.kind, "feedforward": self.feedforward.tolist(),
                "gains": None if self.gains is None else self.gains.tolist()}


def box_vertices_samples(disturbance: Disturbance, steps: int, rng: np.random.Generator,
                         n_random_vertices: int = 64, n_uniform: int = 0) -> np.ndarray:
    """Test sequences, shape (S, steps, q): the constant corners of the box, random vertex sequences
    (each ``w_k`` a random corner) and ``n_uniform`` uniform samples."""
    lo, hi = disturbance.lower, disturbance.upper
    q = disturbance.n_components
    corners = np.array([[hi[i] if (c >> i) & 1 else lo[i] for i in range(q)] for c in range(2 ** min(q, 10))])
    out = [np.repeat(c[None, :], steps, axis=0) for c in corners]
    out.append(np.repeat(disturbance.midpoint[None, :], steps, axis=0))
    for _ in range(n_random_vertices):
        bits = rng.integers(0, 2, size=(steps, q)).astype(bool)
        out.append(np.where(bits, hi, lo))
    for _ in range(n_uniform):
        out.append(disturbance.sample(rng, steps))
    return np.stack(out)
