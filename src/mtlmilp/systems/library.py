"""Ready-made system models: the paper's double integrator and a hybrid example.

The paper's experiments (Section V) feedback-linearise a unicycle into a
double integrator in :math:`X` and :math:`Y` and discretise it with a 0.5 s
sample time; :func:`double_integrator` builds that model.
:func:`thruster_double_integrator` is an MLD example with on/off thrusters.
"""

from __future__ import annotations

import numpy as np

from mtlmilp.errors import SystemModelError
from mtlmilp.systems.linear import LinearSystem, check_dt
from mtlmilp.systems.mld import MLDSystem

__all__ = ["double_integrator", "thruster_double_integrator"]



def _axis_bounds(value, dim: int, name: str) -> tuple[np.ndarray, np.ndarray]:
    """``None`` -> free; scalar ``b`` -> ``[-b, b]``; pair ``(lo, hi)`` (scalars or per axis)."""
    if value is None:
        return np.full(dim, -np.inf), np.full(dim, np.inf)
    if np.isscalar(value) or (isinstance(value, np.ndarray) and value.ndim == 0):
        b = float(np.asarray(value))
        if not b >= 0:
            raise SystemModelError(f"`{name}` = {b} must be a non-negative half-width")
        return np.full(dim, -b), np.full(dim, b)
    if len(value) != 2:
        raise SystemModelError(f"`{name}` must be a half-width or a pair (lo, hi), got {value!r}")
    lo = np.broadcast_to(np.asarray(value[0], dtype=float), (dim,)).copy()
    hi = np.broadcast_to(np.asarray(value[1], dtype=float), (dim,)).copy()
    return lo, hi


def _check_dim(dim: int) -> int:
    if int(dim) != dim or dim < 1:
        raise SystemModelError(f"`dim` must be a positive integer, got {dim}")
    return int(dim)


def double_integrator(
    dim: int = 2,
    dt: float = 0.5,
    *,
    position_bounds=None,
    velocity_bounds=None,
    input_bounds=None,
) -> LinearSystem:
    """Exact zero-order-hold discretisation of :math:`\\ddot p = u` in ``dim`` axes.

    With state :math:`x = (p, v)` and :math:`I = I_{dim}`:

    .. math::

        A = \\begin{bmatrix} I & dt\\,I \\\\ 0 & I \\end{bmatrix}, \\qquad
        B = \\begin{bmatrix} \\tfrac{dt^2}{2} I \\\\ dt\\,I \\end{bmatrix}, \\qquad
        y = p.

    Parameters
    ----------
    dim : int
        Number of axes (outputs named ``x``, ``y``, ``z``).
    dt : float
        Sampling period in seconds (the paper uses 0.5 s).
    position_bounds, velocity_bounds, input_bounds : float or (lo, hi), optional
        A scalar ``b`` means ``[-b, b]`` on every axis; a pair gives lower and
        upper bounds (scalars or per-axis arrays).  Omitted means unbounded.

    Returns
    -------
    LinearSystem
    """
    dim = _check_dim(dim)
    dt = check_dt(dt)
    I = np.eye(dim)
    Z = np.zeros((dim, dim))
    Ac = np.block([[Z, I], [Z, Z]])
    Bc = np.vstack([Z, I])
    C = np.hstack([I, Z])
    pl, pu = _axis_bounds(position_bounds, dim, "position_bounds")
    vl, vu = _axis_bounds(velocity_bounds, dim, "velocity_bounds")
    ul, uu = _axis_bounds(input_bounds, dim, "input_bounds")
    return LinearSystem.from_continuous(
        Ac, Bc, C, dt,
        state_lower=np.concatenate([pl, vl]),
        state_upper=np.concatenate([pu, vu]),
        input_lower=ul,
        input_upper=uu,
    )


def thruster_double_integrator(
    dim: int = 1,
    dt: float = 0.5,
    *,
    max_accel: float = 1.0,
    position_bounds=None,
    velocity_bounds=None,
) -> MLDSystem:
    """Double integrator driven by on/off thrusters with a continuous throttle.

    Per axis :math:`i` the inputs are a throttle :math:`w_i \\in [-1, 1]` and a
    binary switch :math:`s_i \\in \\{0, 1\\}`; the thruster produces the
    acceleration :math:`a_{\\max} w_i` when on and nothing when off.  The
    product :math:`z_i = s_i w_i` is the MLD auxiliary, exact thanks to the
    throttle bounds :math:`|w_i| \\le 1`:

    .. math::

        -s_i \\le z_i \\le s_i, \\qquad
        w_i - (1 - s_i) \\le z_i \\le w_i + (1 - s_i),

    so :math:`s_i = 0 \\Rightarrow z_i = 0` and :math:`s_i = 1 \\Rightarrow z_i = w_i`.
    Dynamics :math:`x_{k+1} = A x_k + a_{\\max} B z_k` with :math:`(A, B)` of
    :func:`double_integrator`; :math:`y = p`.

    Parameters
    ----------
    dim : int
        Number of axes.
    dt : float
        Sampling period in seconds.
    max_accel : float
        Acceleration at full throttle (m/s²).
    position_bounds, velocity_bounds : float or (lo, hi), optional
        As in :func:`double_integrator`.

    Returns
    -------
    MLDSystem
        Inputs ordered ``[w_1..w_dim, s_1..s_dim]``; ``binary_inputs`` marks
        the switches; no binary auxiliaries, ``dim`` continuous ones.
    """
    dim = _check_dim(dim)
    if not max_accel > 0:
        raise SystemModelError(f"`max_accel` = {max_accel} must be positive")
    lin = double_integrator(dim, dt, position_bounds=position_bounds, velocity_bounds=velocity_bounds)
    I = np.eye(dim)
    Z = np.zeros((dim, dim))
    # rows: z - s <= 0, -z - s <= 0, z - w + s <= 1, -z + w + s <= 1
    E3 = np.vstack([I, -I, I, -I])
    E1 = -np.block([[Z, -I], [Z, -I], [-I, I], [I, I]])  # moved to the right-hand side
    E5 = np.concatenate([np.zeros(2 * dim), np.ones(2 * dim)])
    return MLDSystem(
        A=lin.A,
        B1=np.zeros((2 * dim, 2 * dim)),
        B3=max_accel * lin.B,
        C=lin.C,
        E1=E1,
        E3=E3,
        E5=E5,
        dt=lin.dt,
        state_lower=lin.state_lower,
        state_upper=lin.state_upper,
        input_lower=np.concatenate([-np.ones(dim), np.zeros(dim)]),
        input_upper=np.ones(2 * dim),
        aux_lower=-np.ones(dim),
        aux_upper=np.ones(dim),
        binary_inputs=np.concatenate([np.zeros(dim, bool), np.ones(dim, bool)]),
        output_names=lin.output_names,
    )
