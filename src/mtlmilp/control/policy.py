"""A certified disturbance-feedback policy kept from step to step of a robust receding-horizon run.

A robust re-plan at step ``i`` returns a policy ``u_k = v_k + sum_{i<=j<k} K_kj w_j`` certified (the
adversary's proven minimum ``worst_robustness >= rho_d``) for *every* disturbance sequence
``w_i .. w_{N-1}`` of the box, with the past up to ``x_i`` fixed.  When the next measured state is the
model's prediction ``x_{k+1} = A x_k + B u_k + E w_k`` for some ``w_k`` in the box, the realised prefix
is one of those sequences, so the policy's certificate still holds for the run ahead: the controller
applies ``u_{k+1} = v_{k+1} + sum_{j<=k} K_{k+1,j} w_j`` without solving (``status="kept"``,
``solver_status="policy_kept"``).  ``w_k`` is recovered by least squares on ``E``; it is accepted only when
the residual ``|E w_k - (x_{k+1} - A x_k - B u_k)|_inf`` and the box violation are both within
:data:`KEEP_TOLERANCE` (scaled by the size of the numbers).  Anything else (a state off the model, a
push outside the box, a changed world, a fallback step, an input replaced) makes the controller re-plan.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..systems.disturbance import Disturbance, DisturbancePolicy

__all__ = ["KEEP_TOLERANCE", "KeptPolicy", "recover_disturbance"]

#: Relative tolerance of the residual and of the box when a measured step is explained by a disturbance.
KEEP_TOLERANCE = 1e-7


def recover_disturbance(dist: Disturbance, deviation: np.ndarray,
                        tolerance: float = KEEP_TOLERANCE) -> np.ndarray | None:
    """The ``w`` in the box with ``E w = deviation`` (least squares), or ``None`` when there is none.

    ``deviation`` is ``x_{k+1} - A x_k - B u_k``.  The residual must be within ``tolerance`` times
    ``max(1, |deviation|_inf)`` and ``w`` within ``[lower, upper]`` up to ``tolerance`` times
    ``max(1, |bounds|)``; the returned ``w`` is clipped into the box (the certificate's set).
    """
    E = np.asarray(dist.matrix, float)
    d = np.asarray(deviation, float).reshape(-1)
    w, *_ = np.linalg.lstsq(E, d, rcond=None)
    scale = max(1.0, float(np.abs(d).max(initial=0.0)))
    if not np.all(np.isfinite(w)) or np.abs(E @ w - d).max(initial=0.0) > tolerance * scale:
        return None
    lo, hi = np.asarray(dist.lower, float), np.asarray(dist.upper, float)
    slack = tolerance * max(1.0, float(np.abs(np.concatenate([lo, hi])).max(initial=0.0)))
    if np.any(w < lo - slack) or np.any(w > hi + slack):
        return None
    return np.clip(w, lo, hi)


@dataclass
class KeptPolicy:
    """The certified policy of the robust re-plan at step ``start``, and the disturbances realised since.

    ``feedforward`` (N, m) and ``gains`` (N, N, m, q) are over the model's inputs only (the controller's
    augmented disturbance inputs are fixed history); ``worst_robustness`` is the certificate.
    """

    start: int
    feedforward: np.ndarray
    gains: np.ndarray | None
    worst_robustness: float
    realised: np.ndarray = field(repr=False)  # (N, q): w_start .. recovered so far (zeros elsewhere)

    @classmethod
    def of(cls, policy: DisturbancePolicy, start: int, n_model_inputs: int, n_components: int,
           worst_robustness: float) -> KeptPolicy:
        m = n_model_inputs
        gains = None if policy.gains is None else np.array(policy.gains[:, :, :m, :])
        N = policy.horizon_steps
        return cls(start, np.array(policy.feedforward[:, :m]), gains, float(worst_robustness),
                   np.zeros((N, n_components)))

    def input_at(self, k: int) -> np.ndarray:
        """``u_k = v_k + sum_{start<=j<k} K_kj w_j`` with the realised ``w``."""
        u = np.array(self.feedforward[k])
        if self.gains is not None and k > self.start:
            u = u + np.einsum("jmq,jq->m", self.gains[k, self.start:k], self.realised[self.start:k])
        return u

    def midpoint_inputs(self, k: int, midpoint: np.ndarray) -> np.ndarray:
        """Inputs ``u_k .. u_{N-1}`` (rows ``k..``) with the realised past and ``w_j = c`` from ``k`` on."""
        w = np.array(self.realised)
        w[k:] = midpoint
        w[: self.start] = 0.0
        u = np.array(self.feedforward)
        if self.gains is not None:
            u = u + np.einsum("kjmq,jq->km", self.gains, w)
        return u[k:]
