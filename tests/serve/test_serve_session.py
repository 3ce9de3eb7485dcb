"""The live session without a server: braking, region checks and the slots, in-process and fast."""

from __future__ import annotations

import numpy as np
import pytest

from mtlmilp.scenarios import load_scenario
from mtlmilp.serve.protocol import ProtocolError, RateLimiter
from mtlmilp.control.brake import brake_input
from mtlmilp.serve.session import LiveSession
from mtlmilp.systems import double_integrator


def test_brake_input_stops_a_double_integrator_as_hard_as_the_bounds_allow():
    di = double_integrator(2, dt=0.5, position_bounds=(0, 10), velocity_bounds=(-2, 2), input_bounds=(-1, 1))
    assert np.allclose(brake_input(di, [1, 1, 0.3, -0.2]), [-0.6, 0.4])  # -v/dt: at rest after one sample
    assert np.allclose(brake_input(di, [1, 1, 1.9, -0.2]), [-1.0, 0.4])  # clipped to the input box
    x = np.array([1.0, 1.0, 1.9, -0.2])
    for _ in range(4):
        x = di.A @ x + di.B @ brake_input(di, x)
    assert np.abs(x[2:]).max() < 1e-12


def test_the_formula_gets_unsafe_slots_and_the_world_view_follows_the_clients():
    s = LiveSession(load_scenario("m3pi_dynamic"), simulate=False, max_user_regions=2)
    assert "G !live_slot_1" in str(s.problem.formula) and "G !live_slot_2" in str(s.problem.formula)
    assert set(s.regions_view()) == {"goal", "unsafe1"}  # unsafe2 only appears at 7.5 s
    s.set_region({"name": "rock", "box": [[0.3, 0.4], [0.0, 0.1]]})
    s.set_region({"name": "stone", "box": [[0.3, 0.4], [-0.2, -0.1]]})
    with pytest.raises(ProtocolError, match="no room for region 'pebble'"):
        s.set_region({"name": "pebble", "box": [[0.3, 0.4], [-0.4, -0.3]]})
    view = s.regions_view()
    assert view["rock"]["user"] and view["rock"]["kind"] == "unsafe" and not view["goal"]["user"]
    assert view["goal"]["kind"] == "safe" and len(view["rock"]["vertices"]) == 4
    assert set(s.pending) == {"live_slot_1", "live_slot_2"}
    s.remove_region("rock")
    assert s.pending["live_slot_1"] is None and "rock" not in s.regions_view()
    s.reset()
    assert set(s.regions_view()) == {"goal", "unsafe1"} and not s.pending and s.next_step == 0


def test_rate_limiter_allows_bursts_then_refills():
    now = [0.0]
    r = RateLimiter(rate=10, burst=3, clock=lambda: now[0])
    assert [r.allow() for _ in range(4)] == [True, True, True, False]
    now[0] += 0.1
    assert r.allow() and not r.allow()


def test_an_obstacle_drawn_over_the_path_already_driven_counts_from_now_on():
    from mtlmilp.control.plants import make_plant

    s = LiveSession(load_scenario("phi2"), simulate=False)
    plant = make_plant("model", s.problem.system)
    x = plant.reset(s.problem.x0)
    for k in range(3):
        reply = s.robot_step(k * s.dt, x)
        x = plant.step(np.array(reply["u"]))
    s.set_region({"name": "rock", "box": [[0.2, 0.8], [3.7, 4.3]]})  # over the start, behind the robot
    reply = s.robot_step(3 * s.dt, x)
    assert reply["status"] in ("replanned", "kept") and reply["robustness"] >= s.problem.rho_d - 1e-6
    assert reply["regions_changed"] == ["rock"]


def test_a_client_a_little_above_the_rate_gets_the_rate_through():
    """A robot at 60 Hz against 50/s: about 50 of every 60 pass, for as long as it sends (the bucket kept
    no refill on a refusal, so such a client was refused for ever once its burst was spent)."""
    now = [0.0]
    r = RateLimiter(rate=50, burst=100, clock=lambda: now[0])
    passed = []
    for k in range(60 * 20):  # 20 s at 60 Hz
        now[0] = k / 60
        passed.append(r.allow())
    late = passed[-600:]  # the last 10 s, long after the burst
    assert 495 <= sum(late) <= 505
