"""Plants: the model itself, and the feedback-linearised m3pi unicycle."""

import math

import numpy as np

from mtlmilp.control import DoubleIntegratorPlant, UnicyclePlant
from mtlmilp.systems.library import double_integrator


def test_double_integrator_plant_is_the_model():
    sysm = double_integrator(2, 0.5)
    p = DoubleIntegratorPlant(sysm)
    p.reset([0, 0, 0, 0])
    u = np.array([[0.2, -0.1], [0.0, 0.3], [-0.1, 0.1]])
    xs = [p.step(uk) for uk in u]
    assert np.allclose(np.array(xs), sysm.simulate([0, 0, 0, 0], u)[1:])


def test_unicycle_tracks_double_integrator_from_rest():
    sysm = double_integrator(2, 0.5)
    plant = UnicyclePlant(0.5)
    x0 = np.array([0.65, -0.3, 0.0, 0.0])
    plant.reset(x0)
    u = np.array([[-0.1, 0.05]] * 4 + [[0.0, 0.1]] * 4 + [[0.05, -0.05]] * 4)
    xs = np.array([x0] + [plant.step(uk) for uk in u])
    ref = sysm.simulate(x0, u)
    # exact feedback linearisation away from v = 0 and the wheel limits
    assert np.abs(xs - ref).max() < 1e-6
    assert plant.saturated_s == 0.0


def test_unicycle_wheel_limit_causes_reported_deviation():
    sysm = double_integrator(2, 0.5)
    plant = UnicyclePlant(0.5, wheel_speed_limit=0.1)
    x0 = np.array([0.0, 0.0, 0.09, 0.0])
    plant.reset(x0)
    u = np.array([[0.0, 0.25]] * 4)
    xs = np.array([x0] + [plant.step(uk) for uk in u])
    assert plant.saturated_s > 0
    assert np.abs(xs - sysm.simulate(x0, u)).max() > 1e-3
    vr, vl = zip(*plant.wheel_log)
    assert max(map(abs, vr + vl)) <= 0.1 + 1e-9


def test_unicycle_measure_is_velocity_of_heading():
    plant = UnicyclePlant(0.5)
    plant.reset([0, 0, 0.0, 0.2])
    assert math.isclose(plant.true_state[2], math.pi / 2)
    assert np.allclose(plant.measure(), [0, 0, 0, 0.2])
