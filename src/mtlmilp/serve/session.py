"""One live run: a scenario's controller, the world the clients change, and the executed path.

The server holds one :class:`LiveSession` (one robot, one world); every connected client sees
it and may change it.  Two modes:

* **simulate** (the default): the session owns the plant (:mod:`mtlmilp.control.plants`) and
  :meth:`LiveSession.simulate_step` measures it, asks the controller for the input, applies it;
  the server calls it every ``dt / speed`` seconds of wall-clock time.
* **robot**: a client (the robot) sends its measured state at each sample time;
  :meth:`LiveSession.robot_step` answers with the input to apply.

Regions.  The formula names its regions; a client may move or remove any of them, and draw new
obstacles.  A new obstacle needs a name in the formula, so the session adds
``max_user_regions`` unsafe *slots* to it when it starts: ``phi & G !live_slot_1 & ...``, each
slot absent (a tiny box far outside the workspace, :func:`mtlmilp.control.rhc.absent_region`),
so it constrains nothing and costs next to no solve time (measured: m3pi_dynamic and phi2 run
with and without four slots in the same per-step time).  A client's new name is bound to a
free slot; ``remove`` frees it.  Every change is queued and given to the controller at its next
step, so it takes effect from that sample on.

Steps the controller cannot plan with ``rho_d``.  A shortfall of the margin never stops the robot:
a measured past below ``rho_d`` (sensor noise on a plan that sat at ``rho_d``) is judged at what it
allows and the controller plans the rest with ``rho_d`` (a ``replanned`` step), and a step that cannot
meet ``rho_d`` ahead applies the most robust continuation (``infeasible`` with fallback
``max_robustness``, or ``rest`` after a violation).  Both are verified plans, and the session applies
them.  Only when the controller has no such plan for a remainder proven infeasible (the formula cannot
be satisfied at all, e.g. its goal was removed) does the session brake instead of replaying an old
plan, and say so (docs/conventions.md, "Measurement error").
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass, replace
from typing import Any, Mapping

import numpy as np

from ..control.plants import make_plant
from ..control.rhc import RecedingHorizonController, StepRecord, absent_region
from ..errors import MtlMilpError
from ..geometry import Polytope
from ..logic import parse, polarity
from ..logic.printer import to_text
from ..control.brake import brake_input
from .protocol import ProtocolError

__all__ = ["LiveSession", "SLOT_PREFIX", "VERIFIED_FALLBACKS", "step_label", "verdict_label"]

#: Fallbacks of an ``infeasible`` step that are verified plans the session applies (it brakes otherwise).
VERIFIED_FALLBACKS = ("max_robustness", "rest")

#: Names of the unsafe slots added to the formula for regions the clients draw (reserved names).
SLOT_PREFIX = "live_slot_"

#: A region may extend at most this many workspace widths (anything larger is a typo or an attack).
MAX_REGION_EXTENT = 10.0

#: Sample-time tolerance of a robot's ``t`` (relative to dt).
TIME_TOLERANCE = 1e-6


def step_label(status: str) -> str:
    """The page's word for a controller step status: replanned, kept, fallback, infeasible, error."""
    return {"planned": "replanned", "kept": "kept", "fallback": "fallback", "infeasible": "infeasible"}.get(
        str(getattr(status, "value", status)), "error")


def verdict_label(verdict: Mapping[str, Any]) -> str:
    """The sentence the page shows for a run's verdict (``{status, robustness, rho_d, margin_shortfall}``)."""
    status, rho, rho_d = verdict.get("status"), verdict.get("robustness"), verdict.get("rho_d")
    shown = "unknown" if rho is None else f"{rho:.3g}"
    required = "" if rho_d is None else f" {rho_d:g}"
    if status == "satisfied":
        return f"the executed path satisfies the specification (robustness {shown}, at least rho_d{required})"
    if status == "satisfied_below_margin":
        short = verdict.get("margin_shortfall") or {}
        where = "between samples" if short.get("step") is None else \
            f"at t = {short.get('time', 0):g} s ('{short.get('atom', '')}')"
        by = f" by {short['by']:.3g} {where}" if "by" in short else ""
        return (f"the executed path satisfies the specification, but below the required margin: robustness "
                f"{shown} < rho_d{required}{by}")
    if status == "violated":
        return f"the executed path violates the specification (robustness {shown} < 0)"
    if status == "incomplete":
        return "the run ended before its last step and was not judged"
    if status == "error":
        return f"the run could not be judged: {verdict.get('message', 'error')}"
    return f"verdict: {status}"


@dataclass(frozen=True)
class ExecutedStep:
    """What the server recorded at one sample: the measured state and the input sent."""

    step: int
    t: float
    x: tuple[float, ...]
    y: tuple[float, ...]
    u: tuple[float, ...]
    status: str
    braking: bool


class LiveSession:
    """The live run behind ``mtlmilp serve`` (see the module docstring).

    Parameters
    ----------
    scenario : Scenario
        From :func:`mtlmilp.scenarios.load_scenario`.
    simulate : bool
        The session runs the plant itself (``True``) or waits for a robot's states.
    plant : str
        ``model`` (the planning model itself) or ``unicycle`` (simulate mode).
    speed : float
        Wall-clock speed-up of the simulation (only reported here; the server paces the steps).
    method, budget, solver : passed to :class:`RecedingHorizonController` (budget default ``dt / speed``).
    max_user_regions : int
        Slots for regions the clients draw.
    """

    def __init__(self, scenario, *, simulate: bool = True, plant: str = "model", speed: float = 1.0,
                 method: str | None = None, budget: float | None = None, solver: str = "highs",
                 max_user_regions: int = 4) -> None:
        if scenario.problem.team is not None:
            # the page, the protocol's robot state and the drawn regions are one robot's; a team would be a big job
            raise MtlMilpError(f"{scenario.name} is a team of {len(scenario.problem.team.agents)} agents: serve drives "
                               f"one robot; run `mtlmilp rhc {scenario.name}` for the team")
        if not (isinstance(speed, (int, float)) and math.isfinite(speed) and 0 < speed <= 100):
            raise MtlMilpError(f"--speed must be in (0, 100], got {speed}")
        self.scenario = scenario
        self.simulate = bool(simulate)
        self.speed = float(speed)
        base = scenario.problem
        self.slots = [f"{SLOT_PREFIX}{k}" for k in range(1, max_user_regions + 1)]
        if self.slots:
            formula = parse(f"({to_text(base.formula)}) & " + " & ".join(f"G !{s}" for s in self.slots))
            problem = replace(base, formula=formula,
                              regions={**base.regions, **{s: absent_region(base, s) for s in self.slots}})
        else:
            problem = base
        self.problem = problem
        self.dt = problem.dt
        self.N = problem.horizon_steps
        budget = problem.dt / self.speed if budget is None else budget
        self.controller = RecedingHorizonController(problem, scenario.events, method=method, budget=budget,
                                                    plant=plant, solver=solver, initial_regions=problem.regions)
        self.plant_name = plant
        self.plant = make_plant(plant, problem.system) if self.simulate else None
        # Two locks, so that a client's change is acknowledged at once even while a step is solving:
        # `lock` guards the world and the record (held briefly), `step_lock` makes steps and resets one at a time.
        self.lock = threading.RLock()
        self.step_lock = threading.Lock()
        self._solving = False
        self.names = tuple(sorted(base.regions))  # the scenario's own regions
        self.unsafe = set(problem.unsafe_regions)
        #: The scenario's regions the formula reads un-negated (a goal): removing one is said in the ack.
        self.needed = set(polarity(problem.formula)[0])
        self._vertices: dict[int, tuple[Polytope, list | None]] = {}  # id -> (polytope, vertices), see regions_view
        ws = scenario.workspace
        if ws is None:
            lo, hi = problem.system.output_bounds()
            ws = (np.where(np.isfinite(lo), lo, -10.0), np.where(np.isfinite(hi), hi, 10.0))
        self.workspace = (np.asarray(ws[0], float), np.asarray(ws[1], float))
        self.paused = False
        self._reset_state()

    # --- state --------------------------------------------------------------------------------
    def _reset_state(self) -> None:
        P, sc = self.problem, self.scenario
        self.controller.reset()
        # what the clients see: the scenario's regions that are there at t = 0 (event-only ones are not yet)
        self.present: dict[str, Polytope | None] = {}
        for name in self.names:
            ph = sc.placeholders.get(name)
            self.present[name] = None if ph is not None and sc.problem.regions[name] == ph else P.regions[name]
        self.user: dict[str, str] = {}  # client name -> slot
        self.pending: dict[str, Polytope | None] = {}  # controller name -> polytope (None: absent) at next step
        self.executed: list[ExecutedStep] = []
        self.region_log: list[tuple[int, str, Polytope | None]] = []  # (from step, client name, polytope)
        self.last_record: StepRecord | None = None
        self.verdict: dict[str, Any] | None = None
        self.next_step = 0
        self._scripted = 0  # scenario events shown so far
        self.x = np.array(P.x0, dtype=float)
        if self.plant is not None:
            self.x = self.plant.reset(P.x0)

    def reset(self) -> None:
        """Back to ``t = 0``: x0, the scenario's regions, no drawn regions, a fresh controller state."""
        with self.step_lock, self.lock:
            self._reset_state()

    def set_paused(self, paused: bool) -> None:
        with self.lock:
            self.paused = bool(paused)

    @property
    def finished(self) -> bool:
        return self.next_step > self.N or (self.simulate and self.next_step >= self.N)

    @property
    def phase(self) -> str:
        return "finished" if self.finished else ("paused" if self.paused else "running")

    # --- regions ------------------------------------------------------------------------------
    def _span(self) -> np.ndarray:
        lo, hi = self.workspace
        return np.maximum(hi - lo, 1e-9)

    def polytope_from(self, msg: Mapping[str, Any]) -> Polytope:
        """The polytope of a ``region`` message, checked against the outputs and the workspace."""
        name = msg["name"]
        p = self.problem.system.n_outputs
        outs = ", ".join(self.problem.output_names)
        if "box" in msg and ("A" in msg or "b" in msg):
            raise ProtocolError(f"region '{name}': give either `box` or `A` and `b`, not both")
        if "box" in msg:
            box = msg["box"]
            if len(box) != p:
                raise ProtocolError(f"region '{name}': box has {len(box)} [lo, hi] pairs, the outputs are {p} ({outs})")
            lo = np.array([float(a) for a, _ in box])
            hi = np.array([float(b) for _, b in box])
            for j in range(p):
                if not lo[j] < hi[j]:
                    raise ProtocolError(f"region '{name}': box[{j}] is empty: lo = {lo[j]:g} is not below hi = {hi[j]:g}")
            poly = Polytope.box(lo, hi, name)
        elif "A" in msg and "b" in msg:
            A, b = msg["A"], msg["b"]
            for r, row in enumerate(A):
                if len(row) != p:
                    raise ProtocolError(f"region '{name}': A[{r}] has {len(row)} entries, the outputs are {p} ({outs})")
            if len(b) != len(A):
                raise ProtocolError(f"region '{name}': b has {len(b)} entries, A has {len(A)} rows")
            try:
                poly = Polytope(np.array(A, float), np.array(b, float), name)
            except MtlMilpError as exc:  # the polytope's message names the region already
                raise ProtocolError(str(exc)) from None
            _, radius = poly.chebyshev()
            if radius is None or not radius > 1e-9 * float(self._span().max()):
                raise ProtocolError(f"region '{name}': the polytope {{y : A y <= b}} is empty (no interior)")
            if not poly.is_bounded():
                raise ProtocolError(f"region '{name}': the polytope is unbounded; give a bounded region")
            lo, hi = poly.bounding_box()
        else:
            raise ProtocolError(f"region '{name}': needs `box`, or `A` and `b`")
        extent = (hi - lo) / self._span()
        if np.any(extent > MAX_REGION_EXTENT):
            j = int(np.argmax(extent))
            raise ProtocolError(f"region '{name}': too large: {hi[j] - lo[j]:g} wide along "
                                f"{self.problem.output_names[j]}, more than {MAX_REGION_EXTENT:g}x the workspace")
        far = np.maximum(np.abs(lo - self.workspace[0]), np.abs(hi - self.workspace[1])) / self._span()
        if np.any(far > 100 * MAX_REGION_EXTENT):
            raise ProtocolError(f"region '{name}': too far from the workspace")
        return poly

    def _controller_name(self, name: str, *, new_ok: bool) -> str:
        if name.startswith(SLOT_PREFIX):
            raise ProtocolError(f"region name '{name}' is reserved (the server's slots for drawn regions)")
        if name in self.names:
            return name
        if name in self.user:
            return self.user[name]
        if not new_ok:
            known = ", ".join([*self.names, *self.user]) or "none"
            raise ProtocolError(f"unknown region '{name}' (known: {known})")
        free = [s for s in self.slots if s not in self.user.values()]
        if not free:
            raise ProtocolError(f"no room for region '{name}': at most {len(self.slots)} drawn regions; remove one first")
        return free[0]

    def set_region(self, msg: Mapping[str, Any]) -> str:
        """A region appears or moves from the next step on; returns a one-line description."""
        poly = self.polytope_from(msg)
        name = msg["name"]
        with self.lock:
            target = self._controller_name(name, new_ok=True)
            if target in self.slots:
                self.user[name] = target
            self.pending[target] = poly.renamed(target)
            self.present[name] = poly
            first = self.next_step + self._solving
            self.region_log.append((first, name, poly))
        return f"region '{name}' {'moved' if target in self.names else 'set'}; it counts from step {first}"

    def remove_region(self, name: str) -> str:
        with self.lock:
            target = self._controller_name(name, new_ok=False)
            if target in self.slots:
                del self.user[name]
                self.present.pop(name, None)
            else:
                if self.present.get(name) is None:
                    raise ProtocolError(f"region '{name}' is not there (it has not appeared, or was removed)")
                self.present[name] = None
            self.pending[target] = None
            first = self.next_step + self._solving
            self.region_log.append((first, name, None))
        note = ""
        if target in self.needed:  # accepted, as a world that changes is, but not silently
            note = (f"; the formula needs '{name}' (it occurs un-negated), so from then on the rest of the run "
                    "is judged without it and may no longer be met")
        return f"region '{name}' removed from step {first} on{note}"

    def regions_view(self) -> dict[str, dict]:
        out = {}
        # the vertices of the regions present, kept while they are (each `world` message needs them;
        # computing them is ~2 ms per region, a flood of pauses would pay it with every reply)
        cache, self._vertices = self._vertices, {}
        for name, poly in self.present.items():
            if poly is None:
                continue
            shape: dict[str, Any] = {"A": poly.A.tolist(), "b": poly.b.tolist(),
                                     "kind": "unsafe" if (name in self.unsafe or name in self.user) else "safe",
                                     "user": name in self.user}
            if poly.dim == 2:
                kept = cache.get(id(poly))
                if kept is None or kept[0] is not poly:
                    try:
                        kept = (poly, poly.vertices().tolist())
                    except MtlMilpError:
                        kept = (poly, None)
                self._vertices[id(poly)] = kept
                if kept[1] is not None:
                    shape["vertices"] = kept[1]
            out[name] = shape
        return out

    # --- steps --------------------------------------------------------------------------------
    def _advance(self, t: float, x: np.ndarray, tag: Any = None) -> dict[str, Any]:
        """One controller step at sample ``t`` (``>= next_step``) from the measured ``x`` (``step_lock`` held).

        The world lock is held around the bookkeeping only, not during the solve.  A robot that skips
        samples is allowed: the controller holds the last input over them (its step API).
        """
        P = self.problem
        with self.lock:
            i = int(round(t / self.dt))
            changes, self.pending = self.pending, {}
            events = self.controller.events
            while self._scripted < len(events) and events[self._scripted].time <= t + 1e-9:
                e = events[self._scripted]  # the scenario's own [[events]]: the clients see them too
                if e.region in self.present and e.region not in changes:
                    self.present[e.region] = e.polytope
                self._scripted += 1
            self._solving = True
        try:
            rec = self.controller.step(t, x, changes)
            status = getattr(rec.status, "value", rec.status)
            u = np.asarray(rec.applied, float)
            braking = rec.fallback == "brake"
            if status == "infeasible" and not braking and rec.fallback not in VERIFIED_FALLBACKS:
                # no verified plan for what is left of the spec: stop rather than replay a plan into the
                # world as it is now (a margin shortfall has a verified plan, and is driven)
                u = brake_input(P.system, x)
                self.controller.replace_applied(u)
                braking = True
        finally:
            with self.lock:
                self._solving = False
        y = P.outputs(x[None, :])[0]
        with self.lock:
            self.last_record = rec
            self.executed.append(ExecutedStep(i, t, tuple(map(float, x)), tuple(map(float, y)),
                                              tuple(map(float, u)), status, braking))
            self.next_step = i + 1
            changed = [self._client_name(r) for r in rec.regions_changed]
        plan = np.asarray(rec.plan, float)
        message = rec.message
        if status == "infeasible" and braking:
            message = "the specification can no longer be met; braking. " + message
        elif status == "infeasible":
            message = ("rho_d can no longer be met; driving the most robust continuation. " if rec.fallback ==
                       "max_robustness" else "the past violates the specification; driving the rest of it. ") + message
        reply = {
            "type": "input", "step": i, "t": float(t), "x": x.tolist(), "y": y.tolist(), "u": u.tolist(),
            "plan": plan.tolist(), "plan_y": P.outputs(plan).tolist(), "status": step_label(status),
            "controller_status": str(status), "fallback": rec.fallback,
            "robustness": None if rec.robustness is None or not math.isfinite(rec.robustness) else float(rec.robustness),
            "past_robustness": None if rec.past_robustness is None else float(rec.past_robustness),
            "solve_s": float(rec.solve_s), "over_budget": bool(rec.over_budget), "braking": braking,
            "regions_changed": changed,
            "message": " ".join(str(message).split())[:300], "done": self.next_step >= self.N,
        }
        dense = getattr(rec, "robustness_continuous", None)  # issue 10: between the samples too, when computed
        if dense is not None and math.isfinite(dense):
            reply["robustness_continuous"] = float(dense)
        if tag is not None:
            reply["id"] = tag
        return reply

    def _client_name(self, controller_name: str) -> str:
        for client, slot in self.user.items():
            if slot == controller_name:
                return client
        return controller_name

    def _conclude(self, x_final: np.ndarray) -> None:
        try:
            result = self.controller.result(x_final)
            self.verdict = {"status": str(result.status), "robustness": float(result.robustness)
                            if math.isfinite(result.robustness) else None, "rho_d": float(result.rho_d),
                            "margin_shortfall": None if result.shortfall is None else result.shortfall.to_dict()}
        except Exception as exc:  # noqa: BLE001 - the verdict is a report; the server keeps serving
            self.verdict = {"status": "error", "robustness": None, "message": str(exc)}
        self.verdict["label"] = verdict_label(self.verdict)
        y = self.problem.outputs(x_final[None, :])[0]
        self.executed.append(ExecutedStep(self.N, self.N * self.dt, tuple(map(float, x_final)),
                                          tuple(map(float, y)), (), "final", False))

    def simulate_step(self) -> dict[str, Any] | None:
        """Simulate mode: one sample (measure, decide, apply).  ``None`` when paused or finished."""
        with self.step_lock:
            with self.lock:
                if self.paused or self.finished:
                    return None
                i, x = self.next_step, self.x.copy()
            reply = self._advance(i * self.dt, x)
            try:
                x_next = self.plant.step(np.asarray(reply["u"]))  # type: ignore[union-attr]  # simulate mode has a plant
            except MtlMilpError as exc:  # pragma: no cover - plant failure: hold the state
                x_next = x
                reply["message"] = f"{reply['message']}; plant: {exc}"
            with self.lock:
                self.x = x_next
                if self.next_step >= self.N:
                    self._conclude(x_next.copy())
            return reply

    def robot_step(self, t: float, x, tag: Any = None) -> dict[str, Any]:
        """Robot mode: the state measured at ``t``; returns the ``input`` reply."""
        if self.simulate:
            raise ProtocolError("this server simulates the plant itself (mtlmilp serve --simulate); "
                                "start it with --no-simulate to send states from a robot")
        P = self.problem
        x = np.asarray(x, dtype=float)
        if x.shape != (P.system.n_states,):
            raise ProtocolError(f"state: x has {x.size} entries, the system has {P.system.n_states} states")
        with self.step_lock:
            return self._robot_step(float(t), x, tag)

    def _robot_step(self, t: float, x: np.ndarray, tag: Any) -> dict[str, Any]:
        P = self.problem
        with self.lock:
            if self.paused:
                raise ProtocolError("state: the run is paused; hold the robot still and send "
                                    "{\"type\": \"pause\", \"paused\": false} to resume")
            i = self.next_step
            k = round(t / self.dt)
            if abs(t - k * self.dt) > TIME_TOLERANCE * max(1.0, self.dt):
                raise ProtocolError(f"state: t = {t:g} s is not a sample time (a multiple of dt = {self.dt:g} s)")
            if i > self.N:
                raise ProtocolError(f"state: the run is over (the horizon is {self.N} steps); send reset to start again")
            if k < i:
                raise ProtocolError(f"state: step {k} (t = {t:g} s) is already past; the next is t = {i * self.dt:g} s")
            if k > self.N:
                raise ProtocolError(f"state: t = {t:g} s is after the horizon ({self.N * self.dt:g} s)")
            if k == self.N:  # the final measurement: the run is judged, the robot holds still
                self._conclude(x)
                self.next_step = k + 1
                u = brake_input(P.system, x)
                y = P.outputs(x[None, :])[0]
                v = self.verdict or {}
                reply = {"type": "input", "step": k, "t": float(t), "x": x.tolist(), "y": y.tolist(),
                         "u": u.tolist(), "plan": [x.tolist()], "plan_y": [y.tolist()], "status": "finished",
                         "controller_status": "finished", "fallback": "brake", "robustness": v.get("robustness"),
                         "solve_s": 0.0, "over_budget": False, "braking": True, "regions_changed": [],
                         "message": f"the horizon is over: {v.get('status')}; braking", "done": True}
                if tag is not None:
                    reply["id"] = tag
                return reply
        return self._advance(t, x, tag)

    # --- views --------------------------------------------------------------------------------
    def world(self) -> dict[str, Any]:
        P, c = self.problem, self.controller
        with self.lock:
            return {
                "type": "world", "scenario": self.scenario.name, "formula": to_text(self.scenario.problem.formula),
                "mode": "simulate" if self.simulate else "robot", "phase": self.phase, "dt": float(self.dt),
                "horizon_steps": int(self.N), "speed": self.speed, "budget_s": float(c.budget), "method": c.method,
                "plant": self.plant_name, "rho_d": float(P.rho_d), "next_step": int(self.next_step),
                "state_names": [f"x{j}" for j in range(P.system.n_states)],
                "output_names": list(P.output_names),
                "workspace": [[float(a), float(b)] for a, b in zip(*self.workspace)],
                "regions": self.regions_view(), "max_user_regions": len(self.slots),
                "executed": [list(s.y) for s in self.executed], "verdict": self.verdict,
            }

    def run_record(self) -> dict[str, Any]:
        """Everything recorded so far (``GET /api/run``): executed steps and the region changes."""
        with self.lock:
            return {
                "scenario": self.scenario.name, "dt": float(self.dt), "horizon_steps": int(self.N),
                "phase": self.phase, "next_step": int(self.next_step), "verdict": self.verdict,
                "executed": [s.__dict__ for s in self.executed],
                "region_changes": [{"step": k, "name": n, "A": None if p is None else p.A.tolist(),
                                    "b": None if p is None else p.b.tolist()} for k, n, p in self.region_log],
                "solve_s": [float(r.solve_s) for r in self.controller.records],
                "time": time.time(),
            }
