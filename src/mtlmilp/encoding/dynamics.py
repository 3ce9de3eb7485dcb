"""MILP rows and columns for a system's trajectory and the paper's input cost.

:func:`encode_dynamics` adds to a :class:`~mtlmilp.encoding.model.MilpBuilder`
the base problem of Algorithm 1 ("MILP-cur" before any formula constraint),
for a horizon of :math:`N` steps:

.. math::

    \\min \\; \\sum_{k=0}^{N-1} \\|\\operatorname{diag}(R)\\, u_k\\|_1
        + \\sum_{k=1}^{N} \\|\\operatorname{diag}(Q)(x_k - x^{ref}_k)\\|_1

subject to, for :math:`k = 0, \\dots, N-1`,

.. math::

    x_{k+1} &= A x_k + B_1 u_k + B_2 \\delta_k + B_3 z_k, \\\\
    E_2 \\delta_k + E_3 z_k &\\le E_1 u_k + E_4 x_k + E_5 \\quad \\text{(MLD only)}, \\\\
    y_k &= C x_k + D_1 u_k + D_2 \\delta_k + D_3 z_k, \\qquad y_N = C x_N,

with :math:`x_0` fixed, box bounds on :math:`x_k` (:math:`k \\ge 1`),
:math:`u_k`, :math:`z_k`, and :math:`y_k` bounded by
``system.output_bounds()`` (these column bounds are what per-row big-M
constants are computed from).  For a :class:`~mtlmilp.systems.LinearSystem`
:math:`B_1 = B` and the auxiliaries are absent.  The L1 norms are linearised
with slack columns :math:`s \\ge R u`, :math:`s \\ge -R u`.  With
``cost="quadratic"`` the objective is instead
:math:`\\sum_k u_k^\\top \\mathrm{diag}(R) u_k + \\sum_{k \\ge 1} (x_k - x^{ref}_k)^\\top
\\mathrm{diag}(Q) (x_k - x^{ref}_k)` (a diagonal quadratic term on the ``u`` and
``x`` columns, the constant :math:`x^{ref\\top} Q x^{ref}` left out); with
``cost=None`` there is no input or state cost (``max_robustness`` without penalty).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import cast

import numpy as np

from mtlmilp.encoding.model import MilpBuilder
from mtlmilp.errors import SystemModelError
from mtlmilp.systems.checks import check_weights, check_x0, check_x_ref
from mtlmilp.systems.linear import DiscreteSystem, LinearSystem, interval_image
from mtlmilp.systems.mld import MLDSystem

__all__ = ["TrajectoryVars", "encode_dynamics"]

_EMPTY = np.zeros((0, 0), dtype=np.int64)


@dataclass(frozen=True, eq=False)
class TrajectoryVars:
    """Column indices of a trajectory inside a MILP.

    Attributes
    ----------
    x : numpy.ndarray of int, shape (N + 1, n)
        States :math:`x_0 .. x_N`.
    u : numpy.ndarray of int, shape (N, m)
        Inputs :math:`u_0 .. u_{N-1}`.
    y : numpy.ndarray of int, shape (N + 1, p)
        Outputs :math:`y_0 .. y_N` (what formulas refer to).
    delta : numpy.ndarray of int, shape (N, r_l)
        MLD binary auxiliaries (width 0 for linear systems).
    z : numpy.ndarray of int, shape (N, r_c)
        MLD continuous auxiliaries (width 0 for linear systems).
    input_slack : numpy.ndarray of int, shape (N, m')
        L1 slacks of the inputs with non-zero weight.
    state_slack : numpy.ndarray of int, shape (N, n') or (0, 0)
        L1 slacks of the state-tracking term, for :math:`k = 1 .. N`.
    dt : float
        Sampling period (s) of the system.
    y_lower, y_upper : numpy.ndarray, shape (N + 1, p)
        The bounds put on the output columns (per step: ``y_N`` of an MLD
        system with feed-through has its own range); the encoders take their
        big-M values from these.
    """

    x: np.ndarray
    u: np.ndarray
    y: np.ndarray
    delta: np.ndarray
    z: np.ndarray
    input_slack: np.ndarray
    state_slack: np.ndarray
    dt: float
    y_lower: np.ndarray
    y_upper: np.ndarray

    @property
    def horizon_steps(self) -> int:
        """:math:`N`."""
        return self.u.shape[0]

    def extract(self, solution) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Pick ``(x, u, y)`` out of a full solution vector.

        Returns arrays of shapes ``(N + 1, n)``, ``(N, m)``, ``(N + 1, p)``.
        """
        v = np.asarray(solution, dtype=float)
        return v[self.x], v[self.u], v[self.y]

    def extract_aux(self, solution) -> tuple[np.ndarray, np.ndarray]:
        """Pick ``(delta, z)`` (MLD auxiliaries) out of a full solution vector."""
        v = np.asarray(solution, dtype=float)
        return v[self.delta], v[self.z]


def _apply(M: np.ndarray, cols: np.ndarray, stride: int, sign: float = 1.0):
    """COO triplets of :math:`\\pm M v_k` stacked over steps ``k`` of ``cols`` (K, q).

    Row ``k * stride + i`` receives ``sign * M[i, j]`` on column ``cols[k, j]``.
    """
    ri, ci = np.nonzero(M)
    K = cols.shape[0]
    if ri.size == 0 or K == 0:
        empty = np.zeros(0, dtype=np.int64)
        return empty, empty, np.zeros(0)
    rows = (np.arange(K, dtype=np.int64)[:, None] * stride + ri[None, :]).ravel()
    return rows, cols[:, ci].ravel(), np.tile(sign * M[ri, ci], K)


def _stack(*triplets) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rows, cols, vals = (np.concatenate(parts) for parts in zip(*triplets))
    return rows, cols, vals


def encode_dynamics(
    builder: MilpBuilder,
    system: DiscreteSystem,
    x0,
    horizon_steps: int,
    input_weights=None,
    state_weights=None,
    x_ref=None,
    cost: str | None = "l1",
    drift=None,
) -> TrajectoryVars:
    """Add the trajectory of ``system`` over ``horizon_steps`` steps to ``builder``.

    See the module docstring for the exact problem.

    Parameters
    ----------
    builder : MilpBuilder
    system : LinearSystem or MLDSystem
    x0 : array_like, shape (n,)
        Initial state; must lie within the state bounds.
    horizon_steps : int
        :math:`N \\ge 1`.
    input_weights : float or array_like, shape (m,), optional
        :math:`R` of the cost; default all ones (the paper's
        :math:`J = \\sum_k \\|u_k\\|_1`).  Zero weights get no slack.
    state_weights : float or array_like, shape (n,), optional
        :math:`Q` of the optional tracking term; omitted means no term.
    x_ref : array_like, shape (n,) or (N + 1, n), optional
        Reference for the tracking term (default zero).
    cost : {"l1", "quadratic"} or None
        The form of the cost (see the module docstring).
    drift : array_like, shape (n,) or (N, n), optional
        A known term added to the dynamics, :math:`x_{k+1} = \\dots + e_k` (a disturbance
        ``E w_k`` fixed in advance: robust synthesis's midpoint or one of its scenarios).

    Returns
    -------
    TrajectoryVars

    Raises
    ------
    SystemModelError
        If ``x0`` has the wrong length or lies outside the state bounds, or a
        weight has the wrong shape.

    Notes
    -----
    Row blocks: ``"dynamics"``, ``"outputs"``, ``"mld"``, ``"input_cost"``,
    ``"state_cost"``; column blocks ``"x"``, ``"u"``, ``"y"``, ``"delta"``,
    ``"z"``, ``"input_slack"``, ``"state_slack"``.  Index arrays are
    time-major: ``x[k, i]`` is state ``i`` at step ``k``.
    """
    N = int(horizon_steps)
    if N != horizon_steps or N < 1:
        raise SystemModelError(f"`horizon_steps` must be a positive integer, got {horizon_steps}")
    x0 = check_x0(system, x0)  # the rules of Problem's validator, for callers that build a model directly
    n, m, p = system.n_states, system.n_inputs, system.n_outputs
    if isinstance(system, MLDSystem):
        B1, B2, B3 = system.B1, system.B2, system.B3
        r_l, r_c = system.n_delta, system.n_aux
        binary_u = system.binary_inputs
    else:
        B1 = cast(LinearSystem, system).B
        r_l = r_c = 0
        binary_u = np.zeros(m, dtype=bool)

    # -- columns ----------------------------------------------------------
    x_lo = np.concatenate([x0, np.tile(system.state_lower, N)])
    x_hi = np.concatenate([x0, np.tile(system.state_upper, N)])
    x = builder.add_vars((N + 1) * n, x_lo, x_hi, name="x").reshape(N + 1, n)
    u = builder.add_vars(
        N * m, np.tile(system.input_lower, N), np.tile(system.input_upper, N),
        integer=np.tile(binary_u, N), name="u",
    ).reshape(N, m)
    if isinstance(system, MLDSystem):
        delta = builder.add_vars(N * r_l, 0.0, 1.0, integer=True, name="delta").reshape(N, r_l)
        z = builder.add_vars(
            N * r_c, np.tile(system.aux_lower, N), np.tile(system.aux_upper, N), name="z"
        ).reshape(N, r_c)
    else:
        delta = np.zeros((N, 0), dtype=np.int64)
        z = np.zeros((N, 0), dtype=np.int64)
    y_lo, y_hi = system.output_bounds()
    if isinstance(system, MLDSystem) and system.has_feedthrough:
        # y_N = C x_N has no input terms, so its range is that of C x alone
        c_lo, c_hi = interval_image(system.C, system.state_lower, system.state_upper)
        yN_lo, yN_hi = np.minimum(y_lo, c_lo), np.maximum(y_hi, c_hi)
    else:
        yN_lo, yN_hi = y_lo, y_hi
    y_lower = np.vstack([np.tile(y_lo, (N, 1)), yN_lo])
    y_upper = np.vstack([np.tile(y_hi, (N, 1)), yN_hi])
    y = builder.add_vars((N + 1) * p, y_lower.reshape(-1), y_upper.reshape(-1), name="y").reshape(N + 1, p)

    # -- dynamics: x_{k+1} - A x_k - B1 u_k - B2 delta_k - B3 z_k = 0 -----
    parts = [
        _apply(np.eye(n), x[1:], n),
        _apply(system.A, x[:-1], n, -1.0),
        _apply(B1, u, n, -1.0),
    ]
    if isinstance(system, MLDSystem):
        parts += [_apply(B2, delta, n, -1.0), _apply(B3, z, n, -1.0)]
    offset = 0.0 if drift is None else np.broadcast_to(np.asarray(drift, dtype=float), (N, n)).reshape(-1)
    builder.add_rows(*_stack(*parts), offset, offset, name="dynamics", n_rows=N * n)

    # -- outputs: y_k - C x_k - D1 u_k - D2 delta_k - D3 z_k = 0 ----------
    parts = [_apply(np.eye(p), y, p), _apply(system.C, x, p, -1.0)]
    if isinstance(system, MLDSystem) and system.has_feedthrough:
        parts += [
            _apply(system.D1, u, p, -1.0),
            _apply(system.D2, delta, p, -1.0),
            _apply(system.D3, z, p, -1.0),
        ]
    builder.add_rows(*_stack(*parts), 0.0, 0.0, name="outputs", n_rows=(N + 1) * p)

    # -- MLD inequalities: E2 delta + E3 z - E1 u - E4 x <= E5 -----------
    if isinstance(system, MLDSystem) and system.n_inequalities:
        q = system.n_inequalities
        parts = [
            _apply(system.E2, delta, q),
            _apply(system.E3, z, q),
            _apply(system.E1, u, q, -1.0),
            _apply(system.E4, x[:-1], q, -1.0),
        ]
        builder.add_rows(*_stack(*parts), -np.inf, np.tile(system.E5, N), name="mld", n_rows=N * q)

    R = cast(np.ndarray, check_weights(1.0 if input_weights is None else input_weights, m, "input_weights"))
    ref = None
    if state_weights is not None:
        Q = cast(np.ndarray, check_weights(state_weights, n, "state_weights"))  # not None: weights given
        ref = np.zeros((N + 1, n)) if x_ref is None else check_x_ref(x_ref, n, N)
        ref = np.broadcast_to(cast(np.ndarray, ref), (N + 1, n))
    input_slack = np.zeros((N, 0), dtype=np.int64)
    state_slack = _EMPTY
    if cost == "l1":
        # -- L1 input cost ------------------------------------------------
        active = np.flatnonzero(R > 0)
        input_slack = _l1_slack(builder, u[:, active], R[active], np.zeros((N, active.size)),
                                "input_slack", "input_cost")
        # -- optional L1 state tracking (k = 1..N; x_0 is fixed) ----------
        if ref is not None:
            active = np.flatnonzero(Q > 0)
            state_slack = _l1_slack(builder, x[1:, active], Q[active], ref[1:, active],
                                    "state_slack", "state_cost")
    elif cost == "quadratic":
        # w (v - r)^2 = w v^2 - 2 w r v + const: diagonal terms and a linear part on the x columns
        active = np.flatnonzero(R > 0)
        builder.add_quadratic(u[:, active].reshape(-1), np.tile(R[active], N))
        if ref is not None:
            active = np.flatnonzero(Q > 0)
            cols = x[1:, active]
            builder.add_quadratic(cols.reshape(-1), np.tile(Q[active], N))
            builder.set_cost(cols.reshape(-1), (-2.0 * Q[active][None, :] * ref[1:, active]).reshape(-1))
    elif cost is not None:
        raise SystemModelError(f"`cost` must be 'l1', 'quadratic' or None, got {cost!r}")

    return TrajectoryVars(x=x, u=u, y=y, delta=delta, z=z, input_slack=input_slack,
                          y_lower=y_lower, y_upper=y_upper,
                          state_slack=state_slack, dt=system.dt)


def _l1_slack(builder: MilpBuilder, cols: np.ndarray, w: np.ndarray, ref: np.ndarray,
              col_name: str, row_name: str) -> np.ndarray:
    """Slacks :math:`s \\ge |w (v - ref)|` with unit cost: rows ``s - w v >= -w ref``, ``s + w v >= w ref``."""
    K, q = cols.shape
    if K * q == 0:
        return np.zeros((K, 0), dtype=np.int64)
    s = builder.add_vars(K * q, 0.0, np.inf, cost=1.0, name=col_name).reshape(K, q)
    r = np.arange(K * q, dtype=np.int64)
    wv = np.tile(w, K)
    wr = (ref * w).ravel()
    rows = np.concatenate([r, r, r + K * q, r + K * q])
    cidx = np.concatenate([s.ravel(), cols.ravel(), s.ravel(), cols.ravel()])
    vals = np.concatenate([np.ones(K * q), -wv, np.ones(K * q), wv])
    builder.add_rows(rows, cidx, vals, np.concatenate([-wr, wr]), np.inf, name=row_name)
    return s
