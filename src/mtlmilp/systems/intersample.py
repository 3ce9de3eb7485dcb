"""The output path between samples, and certified bounds of half-spaces along it.

A plan is a sequence of samples, but the system moves in continuous time.
Under zero-order hold the input is constant, ``u(t) = u_k`` on
``[k dt, (k+1) dt)``, and a system with a known continuous-time model
:math:`\\dot x = A_c x + B_c u` (``LinearSystem.from_continuous``,
:func:`~mtlmilp.systems.double_integrator`, a scenario's ``continuous = true``)
follows, for :math:`\\tau \\in [0, dt]`,

.. math::

    x(k\\,dt + \\tau) = e^{A_c \\tau} x_k + \\int_0^\\tau e^{A_c s} ds\\, B_c u_k,
    \\qquad y = C x .

A system known only in discrete time (a plain ``LinearSystem``, an MLD
system) has no path between samples; there the path is taken to be the
**straight chord** from ``y_k`` to ``y_{k+1}`` (documented, not proven
physical).

**What is bounded.**  For a half-space slack :math:`g(\\tau) = c - a \\cdot y(k\\,dt+\\tau)`
this module returns, on each of ``PIECES`` equal sub-intervals of every
sample interval, a lower and an upper bound of :math:`g`:

* *quadratic paths* (:math:`C A_c^2 = 0`, the double integrator): ``y`` is
  exactly a quadratic in :math:`\\tau` on the interval, with
  :math:`\\ddot y = C A_c B_c u_k`, so the bounds are the exact minimum and
  maximum of a quadratic (end points and the vertex), up to rounding;
* *general ZOH paths*: with :math:`w = a C A_c`, the second derivative is
  :math:`g''(s) = -w\\, e^{A_c s} \\dot x(\\tau_0)` on a piece that starts at
  :math:`\\tau_0` (the input is constant), and since
  :math:`e^{A_c s} - I = A_c \\int_0^s e^{A_c r} dr`,

  .. math::

      |g''| \\le M := |w \\dot x(\\tau_0)| + \\|w A_c\\|_2\\, h\\, e^{\\|A_c\\|_2 h}\\, \\|\\dot x(\\tau_0)\\|_2

  on a piece of length :math:`h`.  Linear interpolation of a :math:`C^2`
  function errs by at most :math:`M h^2 / 8`, so
  :math:`\\min g \\ge \\min(g(\\tau_0), g(\\tau_0 + h)) - M h^2/8` (and the
  maximum symmetrically).  Every piece also takes the same bound computed
  for the whole interval (:math:`h = dt`, :math:`\\tau_0 = 0`), so a piece's
  bound is never weaker than the whole interval's: that is the bound the
  synthesis relies on (:func:`chord_deviation_bound`);
* *chords*: ``g`` is linear on each piece, the bounds are its end values;
* *speed-bounded paths* (:func:`sampled_path`, a robot plant's integrated
  path): the end values minus ``|a| * speed * h / 2``.

:func:`chord_deviation_bound` is the same second-derivative bound taken over
the whole state and input boxes, :math:`\\delta(a) = dt^2/8 \\cdot \\sup M`:
how far the true arc can stray from its chord in the direction ``a`` over one
step.  For the double integrator it is :math:`dt^2/8 \\cdot \\max |a \\cdot u|`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from mtlmilp.errors import SpecError, SystemModelError
from mtlmilp.systems.linear import interval_image, zoh

__all__ = ["PIECES", "OutputPath", "output_path", "sampled_path", "chord_deviation_bound", "check_path_bounded",
           "path_kind"]

#: Sub-intervals per sample interval on which the bounds are computed (tighter near corners).
PIECES = 8


def path_kind(system) -> str:
    """``"quadratic"``, ``"zoh"`` or ``"chord"``: how the path between samples of ``system`` is known."""
    Ac = getattr(system, "Ac", None)
    if Ac is None:
        return "chord"
    C = np.asarray(system.C)
    return "quadratic" if not np.any(C @ Ac @ Ac) else "zoh"


@dataclass(frozen=True, eq=False)
class OutputPath:
    """The output path of a trajectory between its samples.

    Attributes
    ----------
    y : numpy.ndarray, shape (T, p)
        The samples ``y_0 .. y_{T-1}``.
    kind : str
        ``"quadratic"``, ``"zoh"`` or ``"chord"`` (see the module docstring).
    dt : float
        Sample time in seconds.
    """

    y: np.ndarray
    kind: str
    dt: float
    # per interval k and piece i (start times tau_i = i h): output, its first derivative, and for "zoh"
    # the state derivative; shapes (T-1, pieces+1, p) etc.
    _y_at: np.ndarray
    _ydot_at: Any = None  # an ndarray where kind is "quadratic" or "zoh", else None
    _yddot: Any = None  # quadratic: (T-1, p), constant per interval
    _zoh: Any = None  # zoh: (C Ac, Ac, ||Ac||_2, xdot at the piece starts (T-1, pieces+1, n))
    _speed: float = 0.0  # lipschitz: a bound on |dy/dt| (Euclidean)

    @property
    def n_intervals(self) -> int:
        return self.y.shape[0] - 1

    @property
    def pieces(self) -> int:
        return self._y_at.shape[1] - 1

    def times(self) -> np.ndarray:
        """The times (s) of :meth:`points`."""
        T = self.y.shape[0]
        return np.linspace(0.0, (T - 1) * self.dt, (T - 1) * self.pieces + 1)

    def points(self) -> np.ndarray:
        """The path at the piece boundaries, shape ((T-1) * pieces + 1, p): for drawing it."""
        if self.n_intervals == 0:
            return self.y.copy()
        inner = self._y_at[:, :-1, :].reshape(-1, self.y.shape[1])
        return np.vstack([inner, self.y[-1:]])

    def slack_bounds(self, a: np.ndarray, c: float) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper bounds of ``c - a.y(t)`` on every piece, each of shape (T-1, PIECES).

        The bounds hold for every ``t`` of the closed piece (see the module docstring).
        """
        a = np.asarray(a, dtype=float)
        P = self.pieces
        h = self.dt / P
        g = c - self._y_at @ a  # (K, PIECES+1)
        g0, g1 = g[:, :-1], g[:, 1:]
        lo, hi = np.minimum(g0, g1), np.maximum(g0, g1)
        if self.kind == "quadratic":
            q1 = -(self._ydot_at[:, :-1, :] @ a)  # g'(tau_i)
            q2 = -(self._yddot @ a)[:, None] * np.ones((1, P))  # g'' (constant per interval)
            with np.errstate(divide="ignore", invalid="ignore"):
                s_star = np.where(q2 != 0, -q1 / q2, -1.0)
            inside = (s_star > 0) & (s_star < h)
            vertex = g0 + q1 * s_star + 0.5 * q2 * s_star ** 2
            lo = np.where(inside & (q2 > 0), np.minimum(lo, vertex), lo)
            hi = np.where(inside & (q2 < 0), np.maximum(hi, vertex), hi)
        elif self.kind == "zoh":
            CAc, Ac, norm_Ac, xdot_at = self._zoh
            w = a @ CAc  # (n,)
            wA = float(np.linalg.norm(w @ Ac))

            def second_derivative_bound(xdot, length):
                M = np.abs(xdot @ w)
                if wA > 0.0:
                    M = M + wA * length * math.exp(norm_Ac * length) * np.linalg.norm(xdot, axis=-1)
                return M

            dev_piece = second_derivative_bound(xdot_at[:, :-1, :], h) * h * h / 8.0
            dev_whole = second_derivative_bound(xdot_at[:, 0, :], self.dt) * self.dt ** 2 / 8.0  # (K,)
            ge0, ge1 = g[:, 0], g[:, -1]
            lo_whole = (np.minimum(ge0, ge1) - dev_whole)[:, None]
            hi_whole = (np.maximum(ge0, ge1) + dev_whole)[:, None]
            lo = np.maximum(lo - dev_piece, lo_whole)
            hi = np.minimum(hi + dev_piece, hi_whole)
        elif self.kind == "lipschitz":
            # |y(t) - y(t_i)| <= speed |t - t_i|: inside a piece no point is farther than speed h / 2
            # from the nearer end, and a.y moves by at most |a| times that.
            slack = float(np.linalg.norm(a)) * self._speed * h / 2.0
            lo, hi = lo - slack, hi + slack
        return lo, hi


def output_path(system, x=None, u=None, y=None) -> OutputPath:
    """The path between samples of a trajectory of ``system``.

    Parameters
    ----------
    system : LinearSystem or MLDSystem, optional
        With a continuous-time model (``Ac``/``Bc``), the exact ZOH path of
        the states ``x`` (shape (T, n)) under the inputs ``u`` (shape (T-1, m));
        otherwise (or when ``system`` is None) straight chords between the
        output samples ``y``.
    x, u : array_like
        States and inputs (needed for the ZOH path).
    y : array_like, shape (T, p), optional
        Output samples; default ``C x``.
    """
    kind = path_kind(system) if system is not None else "chord"
    if kind != "chord" and (x is None or u is None):
        raise SystemModelError("the path between samples of a continuous-time system needs the states and inputs")
    if y is None:
        if x is None or system is None:
            raise SystemModelError("output_path needs the output samples `y` or the states `x` and a system")
        y = np.asarray(x, dtype=float) @ np.asarray(system.C).T
    y = np.asarray(y, dtype=float)
    if y.ndim == 1:
        y = y[:, None]
    dt = float(system.dt) if system is not None else 1.0
    K = y.shape[0] - 1
    frac = np.linspace(0.0, 1.0, PIECES + 1)
    if kind == "chord" or K == 0:
        y_at = y[:-1, None, :] + frac[None, :, None] * (y[1:, None, :] - y[:-1, None, :])
        return OutputPath(y, "chord", dt, y_at)
    x = np.asarray(x, dtype=float)
    Ac, Bc, C = np.asarray(system.Ac), np.asarray(system.Bc), np.asarray(system.C)
    # Extra input columns beyond the model's (a controller's disturbance inputs) are jumps at the
    # samples, not part of the path between them.
    u = np.asarray(u, dtype=float).reshape(K, -1)[:, : Bc.shape[1]]
    x = x[:, : Ac.shape[0]]
    h = dt / PIECES
    Ah, Bh = zoh(Ac, Bc, h)
    x_at = np.empty((K, PIECES + 1, x.shape[1]))
    x_at[:, 0] = x[:-1]
    Bu = u @ Bh.T
    for i in range(PIECES):
        x_at[:, i + 1] = x_at[:, i] @ Ah.T + Bu
    xdot_at = x_at @ Ac.T + (u @ Bc.T)[:, None, :]
    y_at = x_at @ C.T
    ydot_at = xdot_at @ C.T
    if kind == "quadratic":
        yddot = (u @ Bc.T) @ (C @ Ac).T  # C Ac (Ac x + Bc u) = C Ac Bc u when C Ac^2 = 0
        return OutputPath(y, kind, dt, y_at, ydot_at, yddot)
    return OutputPath(y, kind, dt, y_at, ydot_at, None, (C @ Ac, Ac, float(np.linalg.norm(Ac, 2)), xdot_at))


def sampled_path(points: np.ndarray, dt: float, speed: float) -> OutputPath:
    """A path known at ``pieces + 1`` points per sample interval, with a speed bound (a robot's integrator).

    ``points`` has shape (K, pieces + 1, p): the positions at ``pieces + 1``
    equally spaced times of each of the ``K`` sample intervals (from a dense
    ODE output).  Between two points the path moves at most ``speed * h / 2``
    from the nearer one (``h`` the spacing), which is the bound used.  It is
    as exact as the points are (the integrator's tolerance).
    """
    pts = np.asarray(points, dtype=float)
    y = np.vstack([pts[:, 0, :], pts[-1:, -1, :]])
    return OutputPath(y, "lipschitz", float(dt), pts, _speed=float(speed))


def chord_deviation_bound(system, a, *, label: str = "") -> float:
    """How far the true output arc can stray from its chord along ``a`` in one step (0 for chords).

    .. math::

        \\delta(a) = \\frac{dt^2}{8} \\sup_{x \\in X,\\, u \\in U}
            \\Big(|w\\,(A_c x + B_c u)| + \\|w A_c\\|_2\\, dt\\, e^{\\|A_c\\|_2 dt} \\|A_c x + B_c u\\|_2\\Big),
        \\qquad w = a\\,C A_c,

    over the state and input boxes ``X``, ``U`` (interval arithmetic; see the
    module docstring for why ``|g''|`` is below the bracket).  For the double
    integrator :math:`w A_c = 0` and this is :math:`dt^2/8 \\cdot \\max_U |a \\cdot u|`.

    Raises
    ------
    SpecError
        When the bound is infinite because a state or input it needs is unbounded.
    """
    if path_kind(system) == "chord":
        return 0.0
    a = np.asarray(a, dtype=float)
    Ac, Bc, C = np.asarray(system.Ac), np.asarray(system.Bc), np.asarray(system.C)
    dt = float(system.dt)
    lo = np.concatenate([system.state_lower, system.input_lower])
    hi = np.concatenate([system.state_upper, system.input_upper])
    w = a @ C @ Ac
    G = np.hstack([Ac, Bc])  # xdot = G (x, u)
    wlo, whi = interval_image((w @ G)[None, :], lo, hi)
    M = max(abs(float(wlo[0])), abs(float(whi[0])))
    wA = float(np.linalg.norm(w @ Ac))
    if wA > 0.0:
        vlo, vhi = interval_image(G, lo, hi)
        vmax = np.maximum(np.abs(vlo), np.abs(vhi))
        M += wA * dt * math.exp(float(np.linalg.norm(Ac, 2)) * dt) * float(np.linalg.norm(vmax))
    if not math.isfinite(M):
        raise SpecError(f"continuous_time: the path between samples {label or 'of a face'} cannot be bounded: "
                        "give finite state and input bounds")
    return M * dt * dt / 8.0


def check_path_bounded(system) -> None:
    """Refuse, with the reason, a system whose path between samples needs the arc-vs-chord margin
    (no :func:`bezier_points`) and whose margin :func:`chord_deviation_bound` cannot bound.

    Raises
    ------
    SpecError
        When an output's arc-vs-chord deviation is infinite (a state or input it needs is unbounded).
    """
    if bezier_points(system) is not None:
        return  # control points bound the arc whatever the bounds (reductions/dense_time.py)
    for i, name in enumerate(system.output_names):
        a = np.zeros(system.n_outputs)
        a[i] = 1.0
        chord_deviation_bound(system, a, label=f"along output '{name}'")


def bezier_points(system) -> tuple[np.ndarray, ...] | None:
    """The interior Bézier control points of the output arc over one step, as matrices of the state.

    Under zero-order hold with a nilpotent output part (:math:`C A_c^d = 0`: integrator chains, the
    double integrator) the output over a step is a polynomial in :math:`s = \\tau / dt \\in [0, 1]`,

    .. math::

        y(s) = \\sum_{j=0}^{D} c_j s^j, \\qquad
        c_j = \\frac{dt^j}{j!} \\left(C A_c^j x_k + C A_c^{j-1} B_c u_k\\right)
        \\quad (\\text{the } u \\text{ term for } j \\ge 1),

    whose Bernstein (Bézier) control points are :math:`b_i = \\sum_{j \\le i} \\binom{i}{j}
    \\binom{D}{j}^{-1} c_j`, ``b_0 = y_k`` and ``b_D = y_{k+1}``.  The arc lies in the convex hull
    of its control points, so a half-space that holds at all of them holds on the whole arc.
    Returned: the matrices ``X_i`` with :math:`b_i = X_i x_k`, ``i = 1 .. D-1`` (the double
    integrator: one, :math:`p_k + v_k\\, dt/2`); ``()`` for a path that is its chord (chords, or
    degree 1); ``None`` when the path is not such a polynomial (a general ZOH system) or an interior
    point depends on the input (then only the arc-vs-chord margin bounds it,
    :func:`chord_deviation_bound`).
    """
    kind = path_kind(system)
    if kind == "chord":
        return ()
    Ac, Bc, C = np.asarray(system.Ac, float), np.asarray(system.Bc, float), np.asarray(system.C, float)
    dt = float(system.dt)
    n = Ac.shape[0]
    xs, us = [C], [np.zeros((C.shape[0], Bc.shape[1]))]  # per j: the state and input parts of c_j / (dt^j / j!)
    power = C
    for j in range(1, n + 2):
        us.append(power @ Bc)
        power = power @ Ac
        xs.append(power)
        if not np.any(power) and not np.any(us[-1]):
            break
    else:
        return None  # C Ac^j never vanishes: not a polynomial
    scale = [dt ** j / math.factorial(j) for j in range(len(xs))]
    cx = [s * X for s, X in zip(scale, xs)]
    cu = [s * U for s, U in zip(scale, us)]
    D = max((j for j in range(len(cx)) if np.any(cx[j]) or np.any(cu[j])), default=0)
    points = []
    tol = 1e-12 * (1.0 + max(float(np.abs(X).max()) for X in cx[: D + 1]))
    for i in range(1, D):
        X = sum(math.comb(i, j) / math.comb(D, j) * cx[j] for j in range(i + 1))
        U = sum(math.comb(i, j) / math.comb(D, j) * cu[j] for j in range(i + 1))
        if np.abs(U).max(initial=0.0) > tol:
            return None  # the control point moves with the input: not a constraint on the state
        points.append(np.asarray(X, float))
    return tuple(points)
