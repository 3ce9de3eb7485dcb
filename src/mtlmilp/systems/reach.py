"""Interval reachability of a linear system: a box around every state and output it can reach.

From :math:`[x_0] = \\{x_0\\}`,

.. math::

    [x_{k+1}] = \\big(A [x_k] + B [u_k]\\big) \\cap [\\underline{x}, \\overline{x}], \\qquad
    [y_k] = C [x_k],

with :func:`~mtlmilp.systems.linear.interval_image` for each product and
:math:`[u_k]` the input box (a single point for an input that is already
fixed).  The boxes are outer bounds: every trajectory that respects the
dynamics and the bounds has :math:`y_k \\in [y_k]`.
"""

from __future__ import annotations

import numpy as np

from mtlmilp.systems.linear import LinearSystem, interval_image

__all__ = ["reachable_output_box"]


def reachable_output_box(system: LinearSystem, x0, horizon_steps: int, fixed_inputs=None):
    """Per-step output boxes ``(y_lo, y_hi)``, each of shape ``(horizon_steps + 1, p)``, reachable from ``x0``.

    Parameters
    ----------
    system : LinearSystem
    x0 : array_like, shape (n,)
        The initial state.
    horizon_steps : int
        ``N``: boxes for the steps ``0 .. N``.
    fixed_inputs : array_like, shape (i, m), optional
        Inputs ``u_0 .. u_{i-1}`` that are already applied (points instead of the input box).
    """
    A, B, C = np.asarray(system.A), np.asarray(system.B), np.asarray(system.C)
    u_lo, u_hi = np.asarray(system.input_lower, float), np.asarray(system.input_upper, float)
    x_lo = x_hi = np.asarray(x0, float)
    N = horizon_steps
    y_lo = np.empty((N + 1, C.shape[0]))
    y_hi = np.empty((N + 1, C.shape[0]))
    for k in range(N + 1):
        y_lo[k], y_hi[k] = interval_image(C, x_lo, x_hi)
        if k == N:
            break
        if fixed_inputs is not None and k < fixed_inputs.shape[0]:
            ul = uh = fixed_inputs[k]
        else:
            ul, uh = u_lo, u_hi
        a_lo, a_hi = interval_image(A, x_lo, x_hi)
        b_lo, b_hi = interval_image(B, ul, uh)
        x_lo = np.maximum(a_lo + b_lo, system.state_lower)
        x_hi = np.minimum(a_hi + b_hi, system.state_upper)
    return y_lo, y_hi
