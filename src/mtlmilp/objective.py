"""What a synthesis problem optimises: the objective kinds.

Three kinds, all subject to the dynamics, the bounds and
:math:`\\rho_\\varphi(y) \\ge \\rho_d` (``rho_d`` stays a lower bound in every kind):

``l1`` (the default, the paper's eq. (objfunc))
    :math:`J = \\sum_{k=0}^{N-1} \\|\\mathrm{diag}(R) u_k\\|_1
    + \\sum_{k=1}^{N} \\|\\mathrm{diag}(Q)(x_k - x^{ref}_k)\\|_1`.
``quadratic``
    :math:`J = \\sum_{k=0}^{N-1} u_k^\\top \\mathrm{diag}(R) u_k
    + \\sum_{k=1}^{N} (x_k - x^{ref}_k)^\\top \\mathrm{diag}(Q) (x_k - x^{ref}_k)`
    (``x_0`` is fixed, so its term is a constant and left out).
``max_robustness``
    maximise :math:`\\min(\\rho_\\varphi(y), \\rho_{max}) - P(u, x)`, reported
    (and minimised) as :math:`J = -\\min(\\rho_\\varphi(y), \\rho_{max}) + P`,
    where :math:`P` is ``0`` or, with ``penalty = "l1"`` / ``"quadratic"``,
    the ``l1`` / ``quadratic`` cost above with the problem's weights.
    :math:`\\rho_\\varphi` is the margin robustness at step 0 (the one the
    encodings use).  :math:`\\rho_{max}` is an explicit cap (``rho_max``) or,
    when none is given, an upper bound of the robustness that follows from
    the output bounds (:func:`mtlmilp.logic.bounds.robustness_upper_bound`);
    a formula whose robustness has no finite bound (``G !unsafe`` on
    unbounded outputs, ``true``) is an error unless ``rho_max`` is given.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

from .errors import SpecError

__all__ = ["OBJECTIVE_KINDS", "PENALTIES", "Objective"]

#: The objective kinds, default first.
OBJECTIVE_KINDS = ("l1", "quadratic", "max_robustness")

#: The penalties ``max_robustness`` may subtract.
PENALTIES = ("l1", "quadratic")


@dataclass(frozen=True)
class Objective:
    """An objective kind with its options (see the module docstring).

    Attributes
    ----------
    kind : {"l1", "quadratic", "max_robustness"}
    penalty : {"l1", "quadratic"} or None
        ``max_robustness`` only: subtract this cost of the inputs (and states,
        with ``state_weights``).
    rho_max : float or None
        ``max_robustness`` only: cap the robustness that is maximised.
    """

    kind: str = "l1"
    penalty: str | None = None
    rho_max: float | None = None

    def __post_init__(self) -> None:
        if self.kind not in OBJECTIVE_KINDS:
            raise SpecError(f"objective kind must be one of {', '.join(OBJECTIVE_KINDS)}, got {self.kind!r}")
        if self.penalty is not None:
            if self.kind != "max_robustness":
                raise SpecError(f"an objective penalty applies to kind 'max_robustness' only, not {self.kind!r}")
            if self.penalty not in PENALTIES:
                raise SpecError(f"objective penalty must be one of {', '.join(PENALTIES)}, got {self.penalty!r}")
        if self.rho_max is not None:
            if self.kind != "max_robustness":
                raise SpecError(f"rho_max applies to kind 'max_robustness' only, not {self.kind!r}")
            if isinstance(self.rho_max, bool) or not isinstance(self.rho_max, (int, float)) \
                    or not math.isfinite(self.rho_max):
                raise SpecError(f"rho_max must be a finite number, got {self.rho_max!r}")
            object.__setattr__(self, "rho_max", float(self.rho_max))

    @classmethod
    def of(cls, value: "Objective | str | Mapping[str, Any] | None") -> "Objective":
        """An :class:`Objective` from itself, a kind name, a mapping of its fields, or ``None`` (l1)."""
        if value is None:
            return cls()
        if isinstance(value, Objective):
            return value
        if isinstance(value, str):
            return cls(kind=value)
        if isinstance(value, Mapping):
            unknown = sorted(set(value) - {"kind", "penalty", "rho_max"})
            if unknown:
                raise SpecError(f"unknown objective option {unknown[0]!r} (kind, penalty, rho_max)")
            return cls(**dict(value))
        raise SpecError(f"`objective` must be a kind name ({', '.join(OBJECTIVE_KINDS)}) or an Objective, "
                        f"got {type(value).__name__}")

    @property
    def maximises_robustness(self) -> bool:
        """The robustness itself is optimised (a robustness column in the model)."""
        return self.kind == "max_robustness"

    @property
    def cost_kind(self) -> str | None:
        """The input/state cost in the model: ``"l1"``, ``"quadratic"``, or ``None`` (none)."""
        return self.penalty if self.kind == "max_robustness" else self.kind

    @property
    def is_quadratic(self) -> bool:
        """The model has quadratic terms (MIQP for a MILP method)."""
        return self.cost_kind == "quadratic"
