"""``mtlmilp solve --robust``: the JSON's policy and certificate, the figure, and every refusal line (exit 2)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from mtlmilp.cli import main
from mtlmilp.scenarios import load_scenario
from mtlmilp.solvers.adversary import policy_trajectory
from mtlmilp.systems import DisturbancePolicy

SCENARIO = """
name = "robust_small"
dt = 0.5
[system]
kind = "double_integrator"
dim = 2
x0 = [0.0, 0.0, 0.0, 0.0]
state_lower = [-1.0, -1.0, -2.0, -2.0]
state_upper = [11.0, 11.0, 2.0, 2.0]
input_lower = [-1.0, -1.0]
input_upper = [1.0, 1.0]
outputs = [0, 1]
[regions.goal]
box = [[3.0, 5.0], [3.0, 5.0]]
[regions.obs]
box = [[1.2, 2.0], [1.0, 1.8]]
[spec]
formula = "G !obs & F[0,5] goal"
robustness = 0.05
horizon = 5.0
{spec_extra}
{disturbance}
"""

DISTURBANCE = """[disturbance]
matrix = [[0, 0], [0, 0], [1, 0], [0, 1]]
lower = [-0.03, -0.02]
upper = [0.03, 0.04]
"""


def _write(tmp_path, disturbance=DISTURBANCE, spec_extra=""):
    path = tmp_path / "robust_small.toml"
    path.write_text(SCENARIO.format(disturbance=disturbance, spec_extra=spec_extra))
    return str(path)


@pytest.mark.slow
def test_robust_json_carries_policy_and_certificate(tmp_path, capsys):
    out = tmp_path / "r.json"
    plot = tmp_path / "r.png"
    assert main(["solve", _write(tmp_path), "--robust", "--json", str(out), "--plot", str(plot)]) == 0
    text = capsys.readouterr().out
    assert "robust (affine policy): certified" in text
    d = json.loads(out.read_text())
    assert d["status"] == "optimal"
    N, m, q = d["horizon_steps"], 2, 2
    v = np.asarray(d["policy"]["feedforward"])
    K = np.asarray(d["policy"]["gains"])
    assert v.shape == (N, m) and K.shape == (N, N, m, q)
    assert np.all(K[np.triu_indices(N)] == 0)
    rob = d["robust"]
    assert rob["certified"] and rob["worst_robustness"] >= 0.05 - 1e-6
    assert np.shape(rob["worst_disturbance"]) == (N, q)
    assert rob["counterexamples"] == []
    # the JSON's policy, replayed independently against the JSON's worst disturbance, gives the monitor's value
    problem = load_scenario(_write(tmp_path)).problem
    x, _ = policy_trajectory(problem, DisturbancePolicy(v, K), np.asarray(rob["worst_disturbance"]))
    value = problem.monitor().evaluate(problem.outputs(x), witness=False).value
    assert value == pytest.approx(rob["worst_sampled"], abs=1e-9)
    assert value >= rob["worst_robustness"] - 1e-9
    assert plot.stat().st_size > 0


@pytest.mark.slow
def test_scenario_robust_and_open_loop_policy(tmp_path, capsys):
    out = tmp_path / "o.json"
    path = _write(tmp_path, spec_extra='robust = true\npolicy = "open-loop"')
    code = main(["solve", path, "--json", str(out)])
    d = json.loads(out.read_text())
    assert code in (0, 3)
    assert d["policy"] is None or d["policy"]["gains"] is None
    assert d["robust"] is None or d["robust"]["policy"] == "open-loop"


def _refused(capsys, argv) -> str:
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    return err


def test_robust_without_a_disturbance_is_refused(tmp_path, capsys):
    err = _refused(capsys, ["solve", _write(tmp_path, disturbance=""), "--robust"])
    assert "--robust needs a [disturbance] table" in err


def test_spec_robust_without_a_disturbance_is_refused(tmp_path, capsys):
    err = _refused(capsys, ["solve", _write(tmp_path, disturbance="", spec_extra="robust = true"), "--robust"])
    assert "disturbance" in err and "is missing" in err


def test_robust_with_continuous_time_is_refused(tmp_path, capsys):
    err = _refused(capsys, ["solve", _write(tmp_path), "--robust", "--continuous-time"])
    assert "continuous_time" in err


def test_robust_with_bnb_is_refused_by_the_registry(tmp_path, capsys):
    err = _refused(capsys, ["solve", _write(tmp_path), "--robust", "--method", "bnb"])
    assert "method 'bnb'" in err and "robust" in err


def test_robust_with_an_mld_system_is_refused(tmp_path, capsys):
    path = tmp_path / "mld.toml"
    path.write_text("""
dt = 1.0
[system]
kind = "mld"
A = [[1.0]]
B1 = [[1.0]]
C = [[1.0]]
x0 = [0.0]
state_lower = [-5.0]
state_upper = [5.0]
input_lower = [-1.0]
input_upper = [1.0]
[spec]
formula = "F[0,3] x >= 1"
[disturbance]
matrix = [[1.0]]
lower = [-0.1]
upper = [0.1]
""")
    err = _refused(capsys, ["solve", str(path), "--robust"])
    assert "linear systems only" in err


def test_a_bad_disturbance_names_its_key(tmp_path, capsys):
    bad = DISTURBANCE.replace("upper = [0.03, 0.04]", "upper = [0.03, -0.04]")
    err = _refused(capsys, ["solve", _write(tmp_path, disturbance=bad), "--robust"])
    assert "disturbance.lower[1]" in err
