"""Mixed Logical Dynamical (MLD) systems in the form of Bemporad and Morari.

The paper admits any MLD system (its eq. (1), citing Bemporad & Morari 1999):

.. math::

    x_{k+1} &= A x_k + B_1 u_k + B_2 \\delta_k + B_3 z_k, \\\\
    y_k &= C x_k + D_1 u_k + D_2 \\delta_k + D_3 z_k, \\\\
    E_2 \\delta_k + E_3 z_k &\\le E_1 u_k + E_4 x_k + E_5,

with binary auxiliaries :math:`\\delta_k \\in \\{0,1\\}^{r_l}`, continuous
auxiliaries :math:`z_k \\in \\mathbb{R}^{r_c}` (bounded), and optionally some
inputs binary.  The next state is not a function of :math:`(x_k, u_k)` that can
be evaluated without solving a feasibility problem, so instead of ``simulate``
this class offers :meth:`MLDSystem.check_trajectory`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from mtlmilp.errors import SystemModelError
from mtlmilp.systems.linear import as_bounds, as_matrix, as_names, check_dt, interval_image

__all__ = ["MLDSystem", "TrajectoryResidual"]


@dataclass(frozen=True)
class TrajectoryResidual:
    """How far a trajectory is from satisfying an MLD model (all ``>= 0``).

    Attributes
    ----------
    dynamics : float
        :math:`\\max_k \\|x_{k+1} - A x_k - B_1 u_k - B_2\\delta_k - B_3 z_k\\|_\\infty`.
    inequality : float
        Largest violation of :math:`E_2\\delta + E_3 z \\le E_1 u + E_4 x + E_5`.
    integrality : float
        Largest distance of a binary entry (``delta`` or a binary input) to {0, 1}.
    bounds : float
        Largest violation of the state, input and ``z`` bounds.
    """

    dynamics: float
    inequality: float
    integrality: float
    bounds: float

    @property
    def max(self) -> float:
        """The largest of the four residuals."""
        return max(self.dynamics, self.inequality, self.integrality, self.bounds)

    def ok(self, tol: float = 1e-7) -> bool:
        """``True`` when every residual is at most ``tol``."""
        return self.max <= tol


def _opt(M, name: str, rows: int, cols: int) -> np.ndarray:
    if M is None:
        Z = np.zeros((rows, cols))
        Z.setflags(write=False)
        return Z
    M = np.asarray(M, dtype=float)
    if M.ndim == 1 and cols == 1 and M.size == rows:
        M = M.reshape(rows, 1)
    if M.ndim == 2 and M.shape[0] != rows:
        raise SystemModelError(f"`{name}` has {M.shape[0]} rows, expected {rows}")
    return as_matrix(M, name, (rows, cols))


def _violation(lo: np.ndarray, v: np.ndarray, hi: np.ndarray) -> float:
    if v.size == 0:
        return 0.0
    return float(max(np.max(lo - v, initial=0.0), np.max(v - hi, initial=0.0)))


@dataclass(frozen=True, eq=False)
class MLDSystem:
    """Discrete-time MLD system (see the module docstring for the equations).

    Parameters
    ----------
    A : array_like, shape (n, n)
    B1 : array_like, shape (n, m)
        Input matrix.
    B2 : array_like, shape (n, r_l), optional
        Effect of the binary auxiliaries :math:`\\delta`.
    B3 : array_like, shape (n, r_c), optional
        Effect of the continuous auxiliaries :math:`z`.
    C : array_like, shape (p, n), optional
        Identity when omitted.
    D1, D2, D3 : array_like, optional
        Feed-through of ``u``, ``delta``, ``z`` to the outputs (zero by default).
    E1, E2, E3, E4, E5 : array_like, optional
        The ``q`` mixed-integer inequalities; ``E5`` has shape ``(q,)``.
    dt : float
        Sampling period in seconds.
    state_lower, state_upper, input_lower, input_upper : array_like, optional
        Box bounds (default ``∓inf``).
    aux_lower, aux_upper : array_like, shape (r_c,), optional
        Bounds on :math:`z` (default ``∓inf``; finite bounds give tighter big-M
        constants downstream).
    binary_inputs : array_like of bool, shape (m,), optional
        Which inputs are binary; their bounds are clipped to ``[0, 1]``.
    n_delta, n_aux : int, optional
        Sizes :math:`r_l`, :math:`r_c` when the matrices that would tell them
        are all omitted.
    output_names : sequence of str, optional

    Raises
    ------
    SystemModelError
        If shapes disagree; the message names the matrix.
    """

    # array_like (or None) in, a read-only numpy.ndarray after __post_init__
    A: np.ndarray
    B1: np.ndarray
    B2: Any = None
    B3: Any = None
    C: Any = None
    D1: Any = None
    D2: Any = None
    D3: Any = None
    E1: Any = None
    E2: Any = None
    E3: Any = None
    E4: Any = None
    E5: Any = None
    dt: float = 1.0
    state_lower: Any = None
    state_upper: Any = None
    input_lower: Any = None
    input_upper: Any = None
    aux_lower: Any = None
    aux_upper: Any = None
    binary_inputs: Any = None
    n_delta: Any = None  # int | None in, an int after __post_init__
    n_aux: Any = None
    output_names: tuple[str, ...] | None = None

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        A = as_matrix(self.A, "A", (None, None))
        n = A.shape[0]
        if A.shape[1] != n:
            raise SystemModelError(f"`A` must be square, got shape {A.shape}")
        B1 = np.asarray(self.B1, dtype=float)
        if B1.ndim == 1:
            B1 = B1.reshape(-1, 1)
        if B1.ndim == 2 and B1.shape[0] != n:
            raise SystemModelError(f"`B1` has {B1.shape[0]} rows, `A` has {n}")
        B1 = as_matrix(B1, "B1", (n, None))
        m = B1.shape[1]

        def width(*cands, default: int | None) -> int:
            for M in cands:
                if M is not None:
                    return np.atleast_2d(np.asarray(M, dtype=float)).shape[1]
            return 0 if default is None else int(default)

        r_l = width(self.B2, self.D2, self.E2, default=self.n_delta)
        r_c = width(self.B3, self.D3, self.E3, default=self.n_aux)
        if self.n_delta is not None and int(self.n_delta) != r_l:
            raise SystemModelError(f"`n_delta` = {self.n_delta} but the matrices have {r_l} columns")
        if self.n_aux is not None and int(self.n_aux) != r_c:
            raise SystemModelError(f"`n_aux` = {self.n_aux} but the matrices have {r_c} columns")
        C = as_matrix(np.eye(n) if self.C is None else self.C, "C", (None, n))
        p = C.shape[0]
        q = 0
        for M in (self.E1, self.E2, self.E3, self.E4):
            if M is not None:
                q = np.atleast_2d(np.asarray(M, dtype=float)).shape[0]
                break
        if q == 0 and self.E5 is not None:
            q = np.asarray(self.E5).reshape(-1).size
        set_(self, "A", A)
        set_(self, "B1", B1)
        set_(self, "B2", _opt(self.B2, "B2", n, r_l))
        set_(self, "B3", _opt(self.B3, "B3", n, r_c))
        set_(self, "C", C)
        set_(self, "D1", _opt(self.D1, "D1", p, m))
        set_(self, "D2", _opt(self.D2, "D2", p, r_l))
        set_(self, "D3", _opt(self.D3, "D3", p, r_c))
        set_(self, "E1", _opt(self.E1, "E1", q, m))
        set_(self, "E2", _opt(self.E2, "E2", q, r_l))
        set_(self, "E3", _opt(self.E3, "E3", q, r_c))
        set_(self, "E4", _opt(self.E4, "E4", q, n))
        E5 = np.zeros(q) if self.E5 is None else np.array(self.E5, dtype=float).reshape(-1)
        if E5.shape != (q,):
            raise SystemModelError(f"`E5` has {E5.size} entries, the inequalities have {q} rows")
        if not np.all(np.isfinite(E5)):
            raise SystemModelError("`E5` contains non-finite entries")
        E5.setflags(write=False)
        set_(self, "E5", E5)
        set_(self, "dt", check_dt(self.dt))
        xl, xu = as_bounds(self.state_lower, self.state_upper, n, "state_lower", "state_upper")
        ul, uu = as_bounds(self.input_lower, self.input_upper, m, "input_lower", "input_upper")
        zl, zu = as_bounds(self.aux_lower, self.aux_upper, r_c, "aux_lower", "aux_upper")
        if self.binary_inputs is None:
            mask = np.zeros(m, dtype=bool)
        else:
            mask = np.array(self.binary_inputs, dtype=bool).reshape(-1)
            if mask.shape != (m,):
                raise SystemModelError(
                    f"`binary_inputs` has {mask.size} entries, the system has {m} inputs"
                )
        if mask.any():
            ul = np.where(mask, np.maximum(ul, 0.0), ul)
            uu = np.where(mask, np.minimum(uu, 1.0), uu)
            if np.any(ul > uu):
                raise SystemModelError("a binary input has bounds that exclude both 0 and 1")
            ul.setflags(write=False)
            uu.setflags(write=False)
        mask.setflags(write=False)
        set_(self, "state_lower", xl)
        set_(self, "state_upper", xu)
        set_(self, "input_lower", ul)
        set_(self, "input_upper", uu)
        set_(self, "aux_lower", zl)
        set_(self, "aux_upper", zu)
        set_(self, "binary_inputs", mask)
        set_(self, "n_delta", r_l)
        set_(self, "n_aux", r_c)
        set_(self, "output_names", as_names(self.output_names, p))

    def __repr__(self) -> str:
        return (f"MLDSystem(n_states={self.n_states}, n_inputs={self.n_inputs}, n_outputs={self.n_outputs}, "
                f"n_delta={self.n_delta}, n_aux={self.n_aux}, n_inequalities={self.n_inequalities}, dt={self.dt:g}, "
                f"output_names={self.output_names})")

    # -- dimensions -------------------------------------------------------
    @property
    def n_states(self) -> int:
        """Number of states :math:`n`."""
        return self.A.shape[0]

    @property
    def n_inputs(self) -> int:
        """Number of inputs :math:`m` (continuous and binary)."""
        return self.B1.shape[1]

    @property
    def n_outputs(self) -> int:
        """Number of outputs :math:`p`."""
        return self.C.shape[0]

    @property
    def n_inequalities(self) -> int:
        """Number :math:`q` of mixed-integer inequality rows per step."""
        return self.E5.shape[0]

    @property
    def has_feedthrough(self) -> bool:
        """Whether any of :math:`D_1, D_2, D_3` is non-zero."""
        return bool(np.any(self.D1) or np.any(self.D2) or np.any(self.D3))

    def output_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Interval bounds of :math:`y = Cx + D_1u + D_2\\delta + D_3z` over the boxes.

        :math:`\\delta` ranges over :math:`[0, 1]`.  Returns ``(lo, hi)`` of
        shape ``(p,)``; entries may be infinite.
        """
        M = np.hstack([self.C, self.D1, self.D2, self.D3])
        lo = np.concatenate([self.state_lower, self.input_lower, np.zeros(self.n_delta), self.aux_lower])
        hi = np.concatenate([self.state_upper, self.input_upper, np.ones(self.n_delta), self.aux_upper])
        return interval_image(M, lo, hi)

    def outputs(self, x, u, delta, z) -> np.ndarray:
        """:math:`y_k` for ``k < N`` (shape ``(N, p)``); the terminal output is ``C x_N``."""
        x = np.asarray(x, dtype=float)
        N = np.asarray(u).shape[0]
        return (x[:N] @ self.C.T + np.asarray(u, float).reshape(N, -1) @ self.D1.T
                + np.asarray(delta, float).reshape(N, -1) @ self.D2.T
                + np.asarray(z, float).reshape(N, -1) @ self.D3.T)

    def check_trajectory(self, x, u, delta, z) -> TrajectoryResidual:
        """Residuals of a candidate trajectory against the MLD constraints.

        Parameters
        ----------
        x : array_like, shape (N + 1, n)
        u : array_like, shape (N, m)
        delta : array_like, shape (N, r_l)
        z : array_like, shape (N, r_c)

        Returns
        -------
        TrajectoryResidual
            Vectorised over all steps; zero residuals mean the trajectory is a
            solution of the MLD equations.
        """
        x = np.asarray(x, dtype=float)
        if x.ndim != 2 or x.shape[1] != self.n_states or x.shape[0] < 1:
            raise SystemModelError(f"`x` has shape {x.shape}, expected (N + 1, {self.n_states})")
        N = x.shape[0] - 1
        arrays = []
        for value, name, width in ((u, "u", self.n_inputs), (delta, "delta", self.n_delta),
                                   (z, "z", self.n_aux)):
            arr = np.asarray(value, dtype=float)
            if arr.size == 0 and width == 0:
                arr = np.zeros((N, 0))
            if arr.ndim == 1 and width == 1:
                arr = arr.reshape(-1, 1)
            if arr.shape != (N, width):
                raise SystemModelError(f"`{name}` has shape {arr.shape}, expected ({N}, {width})")
            arrays.append(arr)
        u, delta, z = arrays
        pred = x[:-1] @ self.A.T + u @ self.B1.T + delta @ self.B2.T + z @ self.B3.T
        dyn = float(np.max(np.abs(x[1:] - pred), initial=0.0))
        lhs = delta @ self.E2.T + z @ self.E3.T
        rhs = u @ self.E1.T + x[:-1] @ self.E4.T + self.E5
        ineq = float(np.max(lhs - rhs, initial=0.0))
        binaries = np.concatenate([delta.ravel(), u[:, self.binary_inputs].ravel()])
        integ = float(np.max(np.minimum(np.abs(binaries), np.abs(binaries - 1.0)), initial=0.0))
        bnd = max(
            _violation(self.state_lower, x, self.state_upper),
            _violation(self.input_lower, u, self.input_upper),
            _violation(self.aux_lower, z, self.aux_upper),
        )
        return TrajectoryResidual(dyn, max(ineq, 0.0), integ, bnd)
