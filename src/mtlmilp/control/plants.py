"""Plants the receding-horizon controller drives: the model itself, and the m3pi unicycle.

A plant holds a true state, takes the planned input ``u_k`` held over one
sample (zero-order hold, ``dt`` seconds) and returns the *measured* state in
the planning model's coordinates (for the double integrator ``(p_x, p_y,
v_x, v_y)``), which is what the controller re-plans from.

:class:`UnicyclePlant` is the paper's section 5.2 robot.  Its kinematics are

.. math::

    \\dot x = v\\cos\\theta, \\quad \\dot y = v\\sin\\theta, \\quad \\dot\\theta = \\omega,

with the linear speed ``v`` a *dynamic extension* state.  Differentiating the
position twice gives :math:`(\\ddot x, \\ddot y) = R(\\theta)(\\dot v, v\\omega)`,
so the paper's feedback law (eq. non-linear-ctrl)

.. math::

    \\begin{bmatrix}\\dot v \\\\ v\\omega\\end{bmatrix} =
    \\begin{bmatrix}\\cos\\theta & \\sin\\theta \\\\ -\\sin\\theta & \\cos\\theta\\end{bmatrix}
    \\begin{bmatrix}u_x \\\\ u_y\\end{bmatrix}

makes :math:`(\\ddot x, \\ddot y) = (u_x, u_y)`: the double integrator the
MILP plans for.  The wheel speeds are :math:`v_r = v + d\\omega`,
:math:`v_l = v - d\\omega`.

Where the linearisation breaks, and what we do:

* **``v = 0`` (singular).**  ``omega = (v omega) / v`` is undefined.  We divide by
  ``sign(v) max(|v|, v_min)`` (``v_min`` default 1 mm/s), and when a sample
  starts with ``|v| < v_min`` and a non-zero input, the robot first turns *in
  place* to the input's direction (or its opposite, whichever is closer; ``v``
  may be negative, the robot then drives backwards).  The turn is treated as
  instantaneous: on an m3pi at the default wheel limit a half turn takes about
  0.3 s, which the sampled model does not account for.  This is what happens
  at the start (at rest) and whenever the plan stops the robot.
* **Wheel limits.**  ``|v_r|, |v_l| <= wheel_speed_limit``: ``v`` is kept in
  ``[-L, L]`` and ``omega`` is clipped to ``|omega| <= (L - |v|) / d``, so a
  large lateral acceleration at low speed is *not* delivered; the path then
  leaves the planned double-integrator path, which the controller corrects at
  the next sample (it re-plans from the measured state).

Between samples the ODE is integrated with :func:`scipy.integrate.solve_ivp`
(RK45, ``rtol=1e-8``).  Its dense output is kept at ``PATH_POINTS + 1``
times per sample (:meth:`UnicyclePlant.path`); since ``|v| <= L``, the
position between two of them is within ``L h / 2`` of the nearer one, which
is what the controller's dense check of the executed path uses
(:func:`mtlmilp.systems.intersample.sampled_path`): proven up to the
integrator's tolerance.
"""

from __future__ import annotations

import math
from typing import Any, cast

import numpy as np

from ..errors import SystemModelError
from ..systems.kind import is_linear

__all__ = ["saturation_warning", "DisturbedPlant", "DoubleIntegratorPlant", "ModelPlant", "NoisyMeasurement", "UnicyclePlant",
           "make_plant", "PLANTS"]

#: Positions kept per sample interval from the integrator's dense output (UnicyclePlant.path).
PATH_POINTS = 64

#: Half the wheel base of the m3pi (its wheels are about 9.5 cm apart), metres.
M3PI_HALF_WHEELBASE = 0.0475


class ModelPlant:
    """The planning model itself: ``x_{k+1} = A x_k + B u_k`` (a perfect plant), named ``"model"``.

    Whatever linear system the problem has (a thermal zone as well as a double integrator) is
    driven exactly; the old plant name ``"double_integrator"`` is still accepted as an alias.

    Parameters
    ----------
    system : LinearSystem
        The discrete model (any linear system, not only a double integrator).
    """

    name = "model"
    exact = True

    def __init__(self, system) -> None:
        if not is_linear(system):
            raise SystemModelError("`system` must be a LinearSystem (with A and B) for ModelPlant")
        self.system = system
        self._x: Any = None  # an ndarray from reset() on

    def reset(self, x0) -> np.ndarray:
        self._x = np.array(x0, dtype=float).reshape(-1)
        return self.measure()

    def measure(self) -> np.ndarray:
        return self._x.copy()

    def step(self, u) -> np.ndarray:
        u = np.asarray(u, dtype=float).reshape(-1)
        self._x = self.system.A @ self._x + self.system.B @ u
        return self.measure()

    def sampled_outputs(self, x_measured: np.ndarray) -> np.ndarray:
        return np.asarray(x_measured) @ np.asarray(self.system.C).T


class UnicyclePlant:
    """The m3pi differential-drive robot behind the paper's feedback linearisation.

    Parameters
    ----------
    dt : float
        Sample time in seconds (the input is held constant over it).
    half_wheelbase : float
        ``d`` in metres (wheel-to-centre distance).
    wheel_speed_limit : float
        ``L`` in m/s, bound on ``|v_r|`` and ``|v_l|``.
    v_min : float
        Speed (m/s) below which the robot counts as stopped (see the module docstring).
    rtol, atol : float
        Integrator tolerances.

    Notes
    -----
    The true state is ``(x, y, theta, v)``; :meth:`measure` returns the
    double-integrator state ``(x, y, v cos theta, v sin theta)``.
    :attr:`saturated_s` accumulates the time the wheel limits were active.
    """

    name = "unicycle"
    exact = False

    def __init__(self, dt: float, *, half_wheelbase: float = M3PI_HALF_WHEELBASE,
                 wheel_speed_limit: float = 0.5, v_min: float = 1e-3,
                 rtol: float = 1e-8, atol: float = 1e-10) -> None:
        if not dt > 0:
            raise SystemModelError(f"`dt` must be positive seconds, got {dt}")
        if not half_wheelbase > 0:
            raise SystemModelError(f"`half_wheelbase` must be positive metres, got {half_wheelbase}")
        if not wheel_speed_limit > 0:
            raise SystemModelError(f"`wheel_speed_limit` must be positive m/s, got {wheel_speed_limit}")
        self.dt = float(dt)
        self.d = float(half_wheelbase)
        self.L = float(wheel_speed_limit)
        self.v_min = float(v_min)
        self.rtol, self.atol = rtol, atol
        self._s: Any = None  # (x, y, theta, v) from reset() on
        self.saturated_s = 0.0
        self.wheel_log: list[tuple[float, float]] = []  # (v_r, v_l) at each sample start

    # --- state ------------------------------------------------------------
    def reset(self, x0) -> np.ndarray:
        """Start from a double-integrator state ``(x, y, vx, vy)``; the heading is along the velocity (0 at rest)."""
        x0 = np.asarray(x0, dtype=float).reshape(-1)
        if x0.size != 4:
            raise SystemModelError(f"`x0` has {x0.size} entries, the unicycle plant takes (x, y, vx, vy)")
        speed = float(np.hypot(x0[2], x0[3]))
        theta = math.atan2(x0[3], x0[2]) if speed > self.v_min else 0.0
        self._s = np.array([x0[0], x0[1], theta, speed])
        self.saturated_s = 0.0
        self.wheel_log = []
        self.path_log: list[np.ndarray] = []
        return self.measure()

    @property
    def true_state(self) -> np.ndarray:
        """``(x, y, theta, v)``."""
        return self._s.copy()

    def measure(self) -> np.ndarray:
        x, y, th, v = self._s
        return np.array([x, y, v * math.cos(th), v * math.sin(th)])

    # --- dynamics -----------------------------------------------------------
    def controls(self, s: np.ndarray, u: np.ndarray) -> tuple[float, float, bool]:
        """``(v_dot, omega, saturated)`` from eq. (non-linear-ctrl) with the wheel limits."""
        _, _, th, v = s
        c, sn = math.cos(th), math.sin(th)
        v_dot = c * u[0] + sn * u[1]
        v_omega = -sn * u[0] + c * u[1]
        v_eff = math.copysign(max(abs(v), self.v_min), v if v != 0 else 1.0)
        omega = v_omega / v_eff
        w_max = max(self.L - abs(v), 0.0) / self.d
        saturated = False
        if abs(omega) > w_max:
            omega = math.copysign(w_max, omega)
            saturated = True
        if (v >= self.L and v_dot > 0) or (v <= -self.L and v_dot < 0):
            v_dot = 0.0
            saturated = True
        return v_dot, omega, saturated

    def step(self, u) -> np.ndarray:
        """Hold ``u = (u_x, u_y)`` for ``dt`` seconds; return the measured double-integrator state."""
        u = np.asarray(u, dtype=float).reshape(-1)
        s = self._s.copy()
        norm = float(np.hypot(u[0], u[1]))
        if abs(s[3]) < self.v_min and norm > 0:
            # Stopped: turn in place towards +u or -u, whichever is closer (v may go negative).
            target = math.atan2(u[1], u[0])
            diff = (target - s[2] + math.pi) % (2 * math.pi) - math.pi
            if abs(diff) > math.pi / 2:
                target += math.pi
            s[2] = target
        v0 = s[3]
        _, om0, _ = self.controls(s, u)
        self.wheel_log.append((v0 + self.d * om0, v0 - self.d * om0))

        def rhs(_t, z):
            v_dot, omega, _ = self.controls(z, u)
            return [z[3] * math.cos(z[2]), z[3] * math.sin(z[2]), omega, v_dot]

        from scipy.integrate import solve_ivp  # here: scipy.integrate is slow to import, only simulation needs it

        sol = solve_ivp(rhs, (0.0, self.dt), s, method="RK45", rtol=self.rtol, atol=self.atol,
                        max_step=self.dt / 10, dense_output=True)
        if not sol.success:  # pragma: no cover - RK45 on a bounded smooth field
            raise SystemModelError(f"the unicycle integration failed: {sol.message}")
        self.path_log.append(sol.sol(np.linspace(0.0, self.dt, PATH_POINTS + 1))[:2].T.copy())
        # time spent saturated, sampled on the integrator's own grid
        ts = sol.t
        sat = [self.controls(sol.y[:, j], u)[2] for j in range(len(ts))]
        self.saturated_s += float(sum(np.diff(ts)[np.array(sat[:-1], bool)])) if len(ts) > 1 else 0.0
        self._s = sol.y[:, -1].copy()
        self._s[3] = float(np.clip(self._s[3], -self.L, self.L))
        return self.measure()

    def sampled_outputs(self, x_measured: np.ndarray) -> np.ndarray:
        return np.asarray(x_measured)[:, :2]

    def path(self):
        """The executed position path between samples (:func:`~mtlmilp.systems.intersample.sampled_path`)."""
        from ..systems.intersample import sampled_path

        if not self.path_log:
            return None
        return sampled_path(np.array(self.path_log), self.dt, self.L)


def saturation_warning(system, wheel_speed_limit: float = 0.5) -> str | None:
    """Why the m3pi unicycle will saturate its wheels on plans of ``system``, or ``None``.

    The plan may drive along one axis as fast as the model's velocity bounds allow; the m3pi's
    wheels top out at ``wheel_speed_limit`` (both wheels at the limit: that speed, straight).  A
    scenario sized for a faster model (e.g. phi1's 10 m workspace at up to 2 m/s) leaves the plan:
    the run is checked on the plant's own path, and will then often be ``violated``.
    """
    lo = np.asarray(getattr(system, "state_lower", []), float)
    hi = np.asarray(getattr(system, "state_upper", []), float)
    if lo.size != 4:
        return None
    fastest = float(np.max(np.abs(np.concatenate([lo[2:], hi[2:]]))))
    if fastest <= wheel_speed_limit + 1e-12:
        return None
    return (f"the model allows speeds up to {fastest:g} m/s per axis, the m3pi's wheels at most "
            f"{wheel_speed_limit:g} m/s: the unicycle will saturate its wheels and leave the plan "
            f"(velocity bounds of at most {wheel_speed_limit:g} m/s, or a smaller scenario, avoid it)")


#: The former name of :class:`ModelPlant` (it drives any linear model, not only a double integrator).
DoubleIntegratorPlant = ModelPlant

PLANTS = ("model", "unicycle")


class NoisyMeasurement:
    """A plant whose measurements carry seeded Gaussian error: ``x_meas = x_true + e``, ``e_j ~ N(0, sigma^2)``.

    The error is added to the measured states ``states`` only (e.g. ``(0, 1)``, the positions of the
    2-D double integrator: a position sensor); the plant itself moves from its true state, so the
    controller sees a measured past that is off the true one by the error of each sample.  The same
    ``seed`` replays the same errors (``numpy.random.default_rng``), which is what the noise tests
    and ``benchmarks/bench_noise.py`` use.

    Parameters
    ----------
    plant : plant object
        The plant measured (``reset``/``step``/``measure``), e.g. :class:`ModelPlant`.
    sigma : float
        Standard deviation of the error, in the states' units (metres for positions), ``>= 0``.
    states : sequence of int
        The measured states that carry the error.
    seed : int
    """

    def __init__(self, plant, sigma: float, states, seed: int = 0) -> None:
        if isinstance(sigma, bool) or not isinstance(sigma, (int, float)) or not math.isfinite(sigma) or sigma < 0:
            raise SystemModelError(f"`sigma` must be a finite number >= 0, got {sigma!r}")
        self.plant = plant
        self.sigma = float(sigma)
        self.states = tuple(int(j) for j in states)
        self.seed = seed
        self.name = f"{getattr(plant, 'name', type(plant).__name__)}+noise"
        self.exact = False
        self._rng = np.random.default_rng(seed)
        self._true: np.ndarray | None = None

    @property
    def true_state(self) -> np.ndarray:
        """The plant's state without the measurement error (after the last reset or step)."""
        return cast(np.ndarray, self._true).copy()  # set by reset(), which a run calls first

    def _measured(self, x) -> np.ndarray:
        self._true = np.array(x, dtype=float).reshape(-1)
        out = self._true.copy()
        out[list(self.states)] += self._rng.normal(0.0, self.sigma, len(self.states))
        return out

    def reset(self, x0) -> np.ndarray:
        self._rng = np.random.default_rng(self.seed)
        return self._measured(self.plant.reset(x0))

    def step(self, u) -> np.ndarray:
        return self._measured(self.plant.step(u))

    def measure(self) -> np.ndarray:
        return self._measured(self.plant.measure())

class DisturbedPlant:
    """A plant pushed by a bounded disturbance: after each step the state gains ``E w_k``.

    ``w_k`` is drawn uniformly in the box of ``disturbance`` (seeded, ``numpy.random.default_rng``) or
    read from ``sequence`` (N, q), e.g. the adversary's worst disturbance of a robust policy (after its
    last row, the box's midpoint).  ``applied`` lists the disturbances applied so far, in order.

    Parameters
    ----------
    plant : plant object
        The plant pushed (``reset``/``step``/``measure``), e.g. :class:`ModelPlant`.
    disturbance : Disturbance
        ``E`` and the box.
    seed : int
        The uniform draws' seed (ignored with ``sequence``).
    sequence : array_like, shape (N, q), optional
        A fixed disturbance sequence to replay instead of random draws.
    """

    def __init__(self, plant, disturbance, seed: int = 0, sequence=None) -> None:
        if not isinstance(plant, ModelPlant):
            raise SystemModelError("a disturbance pushes the model plant only (the unicycle's state is not the "
                                   "model's): use --plant model")
        self.plant = plant
        self.disturbance = disturbance
        self.seed = seed
        self.sequence = None if sequence is None else np.asarray(sequence, dtype=float)
        self.name = getattr(plant, "name", type(plant).__name__)
        self.exact = False
        self.applied: list[list[float]] = []
        self._rng = np.random.default_rng(seed)
        self._x: np.ndarray | None = None

    def reset(self, x0) -> np.ndarray:
        self._rng = np.random.default_rng(self.seed)
        self.applied = []
        self._x = np.array(self.plant.reset(x0), dtype=float)
        return self._x.copy()

    def _next(self) -> np.ndarray:
        k = len(self.applied)
        if self.sequence is not None:
            return self.sequence[k] if k < len(self.sequence) else self.disturbance.midpoint
        return self.disturbance.sample(self._rng, 1)[0]

    def step(self, u) -> np.ndarray:
        w = self._next()
        x = np.array(self.plant.step(u), dtype=float) + self.disturbance.matrix @ w
        self.plant.reset(x)  # the model plant moves on from the pushed state
        self.applied.append([float(v) for v in w])
        self._x = x
        return x.copy()

    def measure(self) -> np.ndarray:
        return cast(np.ndarray, self._x).copy()

    def sampled_outputs(self, x_measured: np.ndarray) -> np.ndarray:
        return self.plant.sampled_outputs(x_measured)


#: Older names of plants, still accepted: the exact plant was called after the m3pi's model.
PLANT_ALIASES = {"double_integrator": "model"}


def make_plant(name: str, system, **options):
    """``"model"`` (the planning model itself) or ``"unicycle"`` (needs a 2-D double integrator)."""
    name = PLANT_ALIASES.get(name, name)
    if name == "model":
        return ModelPlant(system)
    if name == "unicycle":
        if getattr(system, "n_states", None) != 4 or getattr(system, "n_inputs", None) != 2:
            raise SystemModelError("the unicycle plant needs the 2-D double integrator (4 states, 2 inputs)")
        return UnicyclePlant(system.dt, **options)
    raise SystemModelError(f"unknown plant {name!r}; choose one of {', '.join(PLANTS)}")
