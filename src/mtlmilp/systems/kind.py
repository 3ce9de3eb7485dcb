"""What kind of model a system is: the one place that tells linear and MLD systems apart.

Every layer that behaves differently for a hybrid (MLD) model -- the method
registry, the verification of a solution, the plants -- asks
:func:`system_kind`; nothing probes for attributes such as ``E1`` or ``B``.
"""

from __future__ import annotations

from typing import TypeGuard

from mtlmilp.systems.linear import LinearSystem
from mtlmilp.systems.mld import MLDSystem

__all__ = ["SYSTEM_KINDS", "is_linear", "is_mld", "system_kind"]

#: Every kind :func:`system_kind` returns.
SYSTEM_KINDS = ("linear", "mld")


def system_kind(system) -> str:
    """``"linear"`` for a :class:`LinearSystem`, ``"mld"`` for an :class:`MLDSystem`, else ``"other"``.

    Examples
    --------
    >>> from mtlmilp.systems import double_integrator
    >>> system_kind(double_integrator(1, 0.5))
    'linear'
    """
    if isinstance(system, MLDSystem):
        return "mld"
    if isinstance(system, LinearSystem):
        return "linear"
    return "other"


def is_linear(system) -> TypeGuard[LinearSystem]:
    """``x_{k+1} = A x_k + B u_k`` with no auxiliary variables (a :class:`LinearSystem`)."""
    return system_kind(system) == "linear"


def is_mld(system) -> TypeGuard[MLDSystem]:
    """A hybrid model with binary and continuous auxiliaries (an :class:`MLDSystem`)."""
    return system_kind(system) == "mld"
