"""DisturbedPlant and ``mtlmilp rhc --disturbance``: the plant is pushed by w_k in the box, the JSON lists them."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from mtlmilp import Disturbance, double_integrator
from mtlmilp.cli import main
from mtlmilp.control import DisturbedPlant, ModelPlant
from mtlmilp.errors import SystemModelError

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "robust_two_obstacles.toml"


def test_the_plant_moves_by_the_model_plus_the_drawn_disturbance():
    s = double_integrator(2, dt=0.5)
    d = Disturbance([[0, 0], [0, 0], [1, 0], [0, 1]], [-0.1, 0.0], [0.1, 0.2])
    plant = DisturbedPlant(ModelPlant(s), d, seed=5)
    x = plant.reset(np.zeros(4))
    rng = np.random.default_rng(7)
    for _ in range(6):
        u = rng.uniform(-1, 1, size=2)
        nxt = plant.step(u)
        w = np.asarray(plant.applied[-1])
        assert np.all(w >= d.lower) and np.all(w <= d.upper)
        np.testing.assert_allclose(nxt, s.A @ x + s.B @ u + d.matrix @ w)
        x = nxt
    first = list(plant.applied)
    plant.reset(np.zeros(4))
    for _ in range(6):
        plant.step(np.zeros(2))
    assert plant.applied == first  # the same seed replays the same draws


def test_a_sequence_is_replayed_then_the_midpoint():
    s = double_integrator(1, dt=1.0)
    d = Disturbance([[0], [1]], [-1.0], [3.0])
    plant = DisturbedPlant(ModelPlant(s), d, sequence=[[2.5]])
    plant.reset([0.0, 0.0])
    plant.step([0.0])
    plant.step([0.0])
    assert plant.applied == [[2.5], [1.0]]


def test_only_the_model_plant_is_pushed():
    with pytest.raises(SystemModelError, match="model plant only"):
        DisturbedPlant(object(), Disturbance([[1.0]], 0.0, 1.0))


@pytest.mark.slow
def test_rhc_json_lists_the_applied_disturbances(tmp_path, capsys):
    out = tmp_path / "run.json"
    main(["rhc", str(EXAMPLE), "--disturbance-seed", "4", "--budget", "30", "--json", str(out)])
    d = json.loads(out.read_text())
    applied = np.asarray(d["disturbances"]["applied"])
    x, u = np.asarray(d["trajectory"]["x"]), np.asarray(d["trajectory"]["u"])
    assert applied.shape == (len(u), 2)
    assert np.all(np.abs(applied) <= 0.05 + 1e-12)
    s = double_integrator(2, dt=0.5)
    E = np.array([[0, 0], [0, 0], [1, 0], [0, 1]], float)
    for k in range(len(u)):  # the executed path is the model pushed by exactly the listed disturbances
        np.testing.assert_allclose(x[k + 1], s.A @ x[k] + s.B @ u[k] + E @ applied[k], atol=1e-9)
