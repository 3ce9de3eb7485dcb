"""The one braking input of the package: what the controller and the live server apply when no plan may be
followed (over budget with nothing safe, or a specification that can no longer be met)."""

from __future__ import annotations

import numpy as np

__all__ = ["brake_input"]


def brake_input(system, x) -> np.ndarray:
    """The input that leaves the plant as nearly at rest as the input bounds allow.

    "At rest" means a next state that the free system would not move from:
    :math:`u = \\arg\\min_u \\|(A - I)(A x + B u)\\|_2`, clipped to the input box.  For the double
    integrator :math:`(A - I) x' = (v' dt, 0)`, so this is :math:`u = -v / dt`: full braking (the state
    is at rest after one sample when the bounds allow it, and the speed falls as fast as they allow
    otherwise).  A non-finite solution (a degenerate model) gives zero input.
    """
    A, B = np.asarray(system.A, float), np.asarray(system.B, float)
    n, m = A.shape[0], system.n_inputs
    M = (A - np.eye(n)) @ B[:, :m]
    r = (A - np.eye(n)) @ (A @ np.asarray(x, float).reshape(-1))
    try:
        u, *_ = np.linalg.lstsq(M, -r, rcond=None)
    except np.linalg.LinAlgError:  # pragma: no cover - lstsq on finite data
        u = np.zeros(m)
    lo = np.asarray(system.input_lower, float)[:m]
    hi = np.asarray(system.input_upper, float)[:m]
    return np.clip(np.where(np.isfinite(u), u, 0.0), lo, hi)
