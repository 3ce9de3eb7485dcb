"""Discrete-time linear systems and the protocol every system model follows.

The synthesis problem of the paper (Problem 1) is posed over a discrete-time
model :math:`x_{k+1} = F(x_k, u_k)` whose trajectory constraints are linear
(possibly mixed-integer).  This module holds the purely linear case

.. math::

    x_{k+1} = A x_k + B u_k, \\qquad y_k = C x_k,

with box bounds on states and inputs, and the helpers shared with
:mod:`mtlmilp.systems.mld`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol, Sequence, runtime_checkable

import numpy as np

from mtlmilp.errors import SystemModelError
from mtlmilp.logic.monitor import default_output_names

__all__ = ["DiscreteSystem", "LinearSystem", "default_output_names", "interval_image"]


@runtime_checkable
class DiscreteSystem(Protocol):
    """What the encoders need from a system model (linear or MLD).

    Attributes
    ----------
    n_states, n_inputs, n_outputs : int
        Dimensions of :math:`x`, :math:`u` and :math:`y`.
    dt : float
        Sampling period in seconds; time step :math:`k` is time :math:`k\\,dt`.
    state_lower, state_upper : numpy.ndarray
        Box bounds on :math:`x_k`, shape ``(n_states,)``, may hold ``±inf``.
    input_lower, input_upper : numpy.ndarray
        Box bounds on :math:`u_k`, shape ``(n_inputs,)``, may hold ``±inf``.
    output_names : tuple of str
        Names of the outputs, used by formulas to refer to :math:`y_k`.
    C : numpy.ndarray
        Output matrix, shape ``(n_outputs, n_states)``: :math:`y_k = C x_k` (plus an MLD
        system's feed-through terms).
    """

    @property
    def n_states(self) -> int: ...

    @property
    def n_inputs(self) -> int: ...

    @property
    def n_outputs(self) -> int: ...

    # read-only: the systems are frozen dataclasses
    @property
    def A(self) -> np.ndarray: ...

    @property
    def dt(self) -> float: ...

    @property
    def state_lower(self) -> np.ndarray: ...

    @property
    def state_upper(self) -> np.ndarray: ...

    @property
    def input_lower(self) -> np.ndarray: ...

    @property
    def input_upper(self) -> np.ndarray: ...

    @property
    def output_names(self) -> tuple[str, ...]: ...

    @property
    def C(self) -> np.ndarray: ...

    def output_bounds(self) -> tuple[np.ndarray, np.ndarray]: ...


def interval_image(
    M: np.ndarray, lower: np.ndarray, upper: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Tight bounds of :math:`M v` over the box :math:`lower \\le v \\le upper`.

    .. math::

        \\underline{(Mv)}_i = \\sum_j \\min(M_{ij} l_j, M_{ij} u_j), \\qquad
        \\overline{(Mv)}_i = \\sum_j \\max(M_{ij} l_j, M_{ij} u_j),

    where a zero coefficient contributes zero even against an infinite bound.
    """
    M = np.asarray(M, dtype=float)
    if M.size == 0:
        return np.zeros(M.shape[0]), np.zeros(M.shape[0])
    pos = M > 0
    neg = M < 0
    with np.errstate(invalid="ignore"):
        lo_terms = np.where(pos, M * lower, 0.0) + np.where(neg, M * upper, 0.0)
        hi_terms = np.where(pos, M * upper, 0.0) + np.where(neg, M * lower, 0.0)
    return lo_terms.sum(axis=1), hi_terms.sum(axis=1)


# ---------------------------------------------------------------------------
# validation helpers shared with mld.py
# ---------------------------------------------------------------------------


def as_matrix(value, name: str, shape: tuple[int | None, int | None]) -> np.ndarray:
    """Convert ``value`` to a read-only float matrix, checking its shape.

    ``None`` entries of ``shape`` are free.  Messages name the argument.
    """
    try:
        M = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise SystemModelError(f"`{name}` is not a numeric matrix: {exc}") from exc
    if M.ndim == 1 and shape[0] is not None and shape[0] == 1 and shape[1] is None:
        M = M.reshape(1, -1)
    if M.ndim != 2:
        raise SystemModelError(f"`{name}` must be 2-D, got an array of shape {M.shape}")
    rows, cols = shape
    if rows is not None and M.shape[0] != rows:
        raise SystemModelError(f"`{name}` has {M.shape[0]} rows, expected {rows}")
    if cols is not None and M.shape[1] != cols:
        raise SystemModelError(f"`{name}` has {M.shape[1]} columns, expected {cols}")
    if not np.all(np.isfinite(M)):
        raise SystemModelError(f"`{name}` contains non-finite entries")
    M.setflags(write=False)
    return M


def as_bounds(
    lower, upper, size: int, lower_name: str, upper_name: str
) -> tuple[np.ndarray, np.ndarray]:
    """Broadcast a pair of bounds to ``(size,)`` read-only arrays (default ``∓inf``)."""
    out = []
    for value, name, default in ((lower, lower_name, -np.inf), (upper, upper_name, np.inf)):
        if value is None:
            arr = np.full(size, default)
        else:
            arr = np.array(value, dtype=float)
            if arr.ndim == 0:
                arr = np.full(size, float(arr))
            if arr.shape != (size,):
                raise SystemModelError(
                    f"`{name}` has shape {arr.shape}, expected ({size},)"
                )
            if np.any(np.isnan(arr)):
                raise SystemModelError(f"`{name}` contains NaN")
        arr.setflags(write=False)
        out.append(arr)
    lo, hi = out
    bad = np.flatnonzero(lo > hi)
    if bad.size:
        i = int(bad[0])
        raise SystemModelError(
            f"`{lower_name}[{i}]` = {lo[i]} is above `{upper_name}[{i}]` = {hi[i]}"
        )
    return lo, hi


def as_names(names: Sequence[str] | None, n_outputs: int) -> tuple[str, ...]:
    """Validate ``output_names`` (one distinct string per output)."""
    if names is None:
        return default_output_names(n_outputs)
    names = tuple(names)
    if len(names) != n_outputs:
        raise SystemModelError(
            f"`output_names` has {len(names)} entries, the system has {n_outputs} outputs"
        )
    if not all(isinstance(s, str) and s for s in names):
        raise SystemModelError("`output_names` must be non-empty strings")
    if len(set(names)) != len(names):
        raise SystemModelError(f"`output_names` has duplicates: {names}")
    return names


def check_dt(dt: float) -> float:
    dt = float(dt)
    if not np.isfinite(dt) or dt <= 0:
        raise SystemModelError(f"`dt` must be a positive number of seconds, got {dt}")
    return dt


def zoh(Ac: np.ndarray, Bc: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation.

    .. math::

        \\exp\\left(\\begin{bmatrix} A_c & B_c \\\\ 0 & 0 \\end{bmatrix} dt\\right)
        = \\begin{bmatrix} A & B \\\\ 0 & I \\end{bmatrix},
        \\qquad A = e^{A_c dt},\\; B = \\int_0^{dt} e^{A_c s} ds\\, B_c .
    """
    n, m = Bc.shape
    block = np.zeros((n + m, n + m))
    block[:n, :n] = Ac
    block[:n, n:] = Bc
    with np.errstate(over="ignore", invalid="ignore"):
        E = _nilpotent_expm(block * dt)
        if E is None:
            import scipy.linalg  # here, not at module level: it costs start-up time (chains of integrators skip it)

            E = scipy.linalg.expm(block * dt)
    # e^{A_c dt} is too large to be a usable model long before it overflows (cf. the loader's 1e12 limit)
    if not np.all(np.isfinite(E)) or np.max(np.abs(E)) > ZOH_MAX_ENTRY:
        raise SystemModelError(f"the zero-order hold of `Ac` over dt = {dt:g} s has entries beyond "
                               f"{ZOH_MAX_ENTRY:g} (the largest eigenvalue of Ac * dt is too large)")
    return E[:n, :n].copy(), E[:n, n:].copy()


def _nilpotent_expm(M: np.ndarray) -> np.ndarray | None:
    """``e^M = sum_{i<k} M^i / i!`` when ``M^k = 0`` exactly for some ``k <= dim`` (else ``None``).

    Integrator chains (the double integrator and its kin) have a nilpotent ZOH block, so the
    series is finite and exact; this avoids importing ``scipy.linalg`` at start-up.
    """
    E = np.eye(M.shape[0])
    term = np.eye(M.shape[0])
    for i in range(1, M.shape[0] + 1):
        term = term @ M / i
        if not np.any(term):
            return E
        E = E + term
    return None


#: Largest entry of e^{A_c dt} accepted by :func:`zoh`.
ZOH_MAX_ENTRY = 1e12


@dataclass(frozen=True, eq=False)
class LinearSystem:
    """Discrete-time linear system with box bounds.

    .. math::

        x_{k+1} = A x_k + B u_k, \\qquad y_k = C x_k, \\qquad
        \\underline{x} \\le x_k \\le \\overline{x}, \\quad
        \\underline{u} \\le u_k \\le \\overline{u}.

    Parameters
    ----------
    A : array_like, shape (n, n)
        State matrix.
    B : array_like, shape (n, m)
        Input matrix.
    C : array_like, shape (p, n), optional
        Output matrix; identity when omitted.
    dt : float
        Sampling period in seconds.
    state_lower, state_upper : array_like, shape (n,), optional
        State bounds (scalars broadcast; default ``∓inf``).
    input_lower, input_upper : array_like, shape (m,), optional
        Input bounds (scalars broadcast; default ``∓inf``).
    output_names : sequence of str, optional
        Default ``("x", "y", "z")[:p]`` for ``p <= 3`` else ``("y0", ...)``.
    Ac, Bc : array_like, optional
        The continuous-time model :math:`\\dot x = A_c x + B_c u` that ``A``, ``B``
        are the zero-order hold of (set by :meth:`from_continuous`).  With them
        the path between samples is known exactly
        (:mod:`mtlmilp.systems.intersample`); they must discretise to ``A``, ``B``.

    Raises
    ------
    SystemModelError
        If a shape or a bound is inconsistent; the message names the argument.
    """

    # array_like (or None) in, a read-only numpy.ndarray after __post_init__
    A: np.ndarray
    B: np.ndarray
    C: Any = None
    dt: float = 1.0
    state_lower: Any = None
    state_upper: Any = None
    input_lower: Any = None
    input_upper: Any = None
    output_names: Any = field(default=None)  # a tuple of str after __post_init__
    Ac: np.ndarray | None = field(default=None, repr=False)
    Bc: np.ndarray | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        A = as_matrix(self.A, "A", (None, None))
        n = A.shape[0]
        if A.shape[1] != n:
            raise SystemModelError(f"`A` must be square, got shape {A.shape}")
        B = np.asarray(self.B, dtype=float)
        if B.ndim == 1:
            B = B.reshape(-1, 1)
        if B.ndim == 2 and B.shape[0] != n:
            raise SystemModelError(f"`B` has {B.shape[0]} rows, `A` has {n}")
        B = as_matrix(B, "B", (n, None))
        C = np.eye(n) if self.C is None else self.C
        C = as_matrix(C, "C", (None, None))
        if C.shape[1] != n:
            raise SystemModelError(f"`C` has {C.shape[1]} columns, `A` has {n}")
        set_ = object.__setattr__
        set_(self, "A", A)
        set_(self, "B", B)
        set_(self, "C", C)
        set_(self, "dt", check_dt(self.dt))
        xl, xu = as_bounds(self.state_lower, self.state_upper, n, "state_lower", "state_upper")
        ul, uu = as_bounds(
            self.input_lower, self.input_upper, B.shape[1], "input_lower", "input_upper"
        )
        set_(self, "state_lower", xl)
        set_(self, "state_upper", xu)
        set_(self, "input_lower", ul)
        set_(self, "input_upper", uu)
        set_(self, "output_names", as_names(self.output_names, C.shape[0]))
        if (self.Ac is None) != (self.Bc is None):
            raise SystemModelError("`Ac` and `Bc` go together: give both or neither")
        if self.Ac is not None:
            Ac = as_matrix(self.Ac, "Ac", (n, n))
            Bc = as_matrix(np.asarray(self.Bc, dtype=float).reshape(n, -1), "Bc", (n, B.shape[1]))
            # The inter-sample path is derived from (Ac, Bc): they must be the model that was discretised.
            Ad, Bd = zoh(Ac, Bc, self.dt)
            scale = 1.0 + max(np.abs(A).max(), np.abs(B).max() if B.size else 0.0)
            if max(np.abs(Ad - A).max(), np.abs(Bd - B).max() if B.size else 0.0) > 1e-9 * scale:
                raise SystemModelError("`A`, `B` are not the zero-order hold of `Ac`, `Bc` over dt")
            set_(self, "Ac", Ac)
            set_(self, "Bc", Bc)

    def __repr__(self) -> str:
        return (f"LinearSystem(n_states={self.n_states}, n_inputs={self.n_inputs}, n_outputs={self.n_outputs}, "
                f"dt={self.dt:g}, output_names={self.output_names})")

    # -- dimensions -------------------------------------------------------
    @property
    def n_states(self) -> int:
        """Number of states :math:`n`."""
        return self.A.shape[0]

    @property
    def n_inputs(self) -> int:
        """Number of inputs :math:`m`."""
        return self.B.shape[1]

    @property
    def n_outputs(self) -> int:
        """Number of outputs :math:`p`."""
        return self.C.shape[0]

    # -- constructors -----------------------------------------------------
    @classmethod
    def from_continuous(
        cls,
        Ac,
        Bc,
        C=None,
        dt: float = 1.0,
        **bounds,
    ) -> "LinearSystem":
        """Discretise :math:`\\dot x = A_c x + B_c u` exactly under zero-order hold.

        Parameters
        ----------
        Ac : array_like, shape (n, n)
        Bc : array_like, shape (n, m)
        C : array_like, shape (p, n), optional
        dt : float
            Sampling period in seconds.
        **bounds
            ``state_lower``, ``state_upper``, ``input_lower``, ``input_upper``,
            ``output_names`` as in :class:`LinearSystem`.

        Returns
        -------
        LinearSystem
            With :math:`A = e^{A_c dt}` and
            :math:`B = \\int_0^{dt} e^{A_c s}\\,ds\\,B_c`, computed from the
            exponential of the block matrix (exact, also for singular
            :math:`A_c`).
        """
        Ac = as_matrix(Ac, "Ac", (None, None))
        if Ac.shape[0] != Ac.shape[1]:
            raise SystemModelError(f"`Ac` must be square, got shape {Ac.shape}")
        Bc = np.asarray(Bc, dtype=float)
        if Bc.ndim == 1:
            Bc = Bc.reshape(-1, 1)
        if Bc.ndim == 2 and Bc.shape[0] != Ac.shape[0]:
            raise SystemModelError(f"`Bc` has {Bc.shape[0]} rows, `Ac` has {Ac.shape[0]}")
        Bc = as_matrix(Bc, "Bc", (Ac.shape[0], None))
        A, B = zoh(Ac, Bc, check_dt(dt))
        return cls(A, B, C, dt, **bounds, Ac=Ac, Bc=Bc)

    @property
    def is_continuous(self) -> bool:
        """``True`` when the continuous-time model (``Ac``, ``Bc``) is known."""
        return self.Ac is not None

    # -- behaviour --------------------------------------------------------
    def simulate(self, x0, u) -> np.ndarray:
        """Roll the dynamics forward (bounds are not enforced).

        Parameters
        ----------
        x0 : array_like, shape (n,)
        u : array_like, shape (N, m)
            Inputs :math:`u_0, \\dots, u_{N-1}`.

        Returns
        -------
        numpy.ndarray, shape (N + 1, n)
            States :math:`x_0, \\dots, x_N`.
        """
        x0 = np.asarray(x0, dtype=float).reshape(-1)
        if x0.shape != (self.n_states,):
            raise SystemModelError(
                f"`x0` has {x0.size} entries, the system has {self.n_states} states"
            )
        u = np.asarray(u, dtype=float)
        if u.ndim == 1 and self.n_inputs == 1:
            u = u.reshape(-1, 1)
        if u.ndim != 2 or u.shape[1] != self.n_inputs:
            raise SystemModelError(
                f"`u` has shape {u.shape}, expected (N, {self.n_inputs})"
            )
        x = np.empty((u.shape[0] + 1, self.n_states))
        x[0] = x0
        Bu = u @ self.B.T
        for k in range(u.shape[0]):
            x[k + 1] = self.A @ x[k] + Bu[k]
        return x

    def outputs(self, x) -> np.ndarray:
        """:math:`y_k = C x_k` for a state trajectory of shape ``(N + 1, n)``."""
        return np.asarray(x, dtype=float) @ self.C.T

    def output_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Bounds of :math:`y = Cx` over the state box (interval arithmetic).

        Returns
        -------
        lo, hi : numpy.ndarray, shape (p,)
            May contain ``±inf`` when a state bound is infinite.  Used to derive
            per-row big-M constants.
        """
        return interval_image(self.C, self.state_lower, self.state_upper)
