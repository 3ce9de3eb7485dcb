"""The argument rules shared by :class:`~mtlmilp.problem.Problem`, the encoders, teams and the scenario loader.

Each raises a :class:`~mtlmilp.errors.SystemModelError` built by :func:`argument_error`, which names
the argument (and the entry) and carries them, so the scenario loader can re-raise it under the TOML
key of the argument: the rule and its wording live here only.
"""

from __future__ import annotations

import numbers

import numpy as np

from ..errors import SystemModelError
from .linear import DiscreteSystem

__all__ = ["argument_error", "check_weights", "check_x0", "check_x_ref", "float_array", "is_real", "read_only"]


def argument_error(cls, argument: str, detail: str, index: int | None = None) -> Exception:
    """``cls("`argument[index]` detail")`` that also carries ``argument``, ``index`` and ``detail``.

    The scenario loader re-raises it under the TOML key of the argument, so the rule and its
    wording live here only.
    """
    where = argument if index is None else f"{argument}[{index}]"
    exc = cls(f"`{where}` {detail}")
    exc.argument, exc.index, exc.detail = argument, index, detail
    return exc


def float_array(value, what: str) -> np.ndarray:
    """``value`` as a float array (a copy), or a :class:`SystemModelError` naming the argument."""
    try:
        return np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise argument_error(SystemModelError, what, f"must be numeric, got {value!r:.60}: {exc}") from None


def read_only(arr: np.ndarray) -> np.ndarray:
    """``arr`` itself, no longer writeable (a validated problem's arrays cannot change under it)."""
    arr.setflags(write=False)
    return arr


def is_real(value) -> bool:
    """A real number (Python or NumPy), not a bool."""
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))


def check_x0(system: DiscreteSystem, x0, tol: float = 1e-9) -> np.ndarray:
    """``x0`` as a read-only float copy of shape ``(n,)``, finite and within the state bounds.

    Raises
    ------
    SystemModelError
        Naming the entry: "`x0[2]` = 3 is outside the state bounds [-2, 2]".
    """
    x0 = float_array(x0, "x0").reshape(-1)
    n = system.n_states
    if x0.size != n:
        raise argument_error(SystemModelError, "x0", f"has {x0.size} entries, the system has {n} states")
    lo, hi = system.state_lower, system.state_upper
    # one pass: NaN fails both comparisons (the controller re-validates every step, so this is hot)
    inside = (x0 >= lo - tol) & (x0 <= hi + tol)
    if not inside.all():
        if not np.all(np.isfinite(x0)):
            raise argument_error(SystemModelError, "x0", f"must be finite, got {x0}")
        i = int(np.flatnonzero(~inside)[0])
        raise argument_error(SystemModelError, "x0", f"= {x0[i]:g} is outside the state bounds "
                                                      f"[{lo[i]:g}, {hi[i]:g}]", i)
    if not np.isfinite(x0).all():  # within infinite bounds
        raise argument_error(SystemModelError, "x0", f"must be finite, got {x0}")
    return read_only(x0)


def check_weights(value, size: int, name: str) -> np.ndarray | None:
    """A cost weight (``input_weights``/``state_weights``): ``None``, or a read-only ``(size,)`` array >= 0.

    A scalar is broadcast.
    """
    if value is None:
        return None
    w = float_array(value, name)
    if w.ndim == 0:
        w = np.full(size, float(w))
    if w.shape != (size,):
        raise argument_error(SystemModelError, name, f"has {w.size} entries, expected {size}")
    ok = (w >= 0) & (w < np.inf)  # one pass: NaN fails it too
    if not ok.all():
        if not np.all(np.isfinite(w)):
            raise argument_error(SystemModelError, name, "must be finite")
        raise argument_error(SystemModelError, name, "must be non-negative", int(np.flatnonzero(~ok)[0]))
    return read_only(w)


def check_x_ref(value, n_states: int, horizon_steps: int) -> np.ndarray | None:
    """The tracking reference: ``None``, or a finite read-only array of shape ``(n,)`` or ``(N + 1, n)``."""
    if value is None:
        return None
    ref = float_array(value, "x_ref")
    if ref.shape not in ((n_states,), (horizon_steps + 1, n_states)):
        raise argument_error(SystemModelError, "x_ref", f"has shape {ref.shape}, expected ({n_states},) or "
                                                         f"({horizon_steps + 1}, {n_states})")
    if not np.all(np.isfinite(ref)):
        raise argument_error(SystemModelError, "x_ref", "must be finite")
    return read_only(ref)
