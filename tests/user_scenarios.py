"""The users' own scenarios that several test modules run (a thermal zone, a warehouse robot, a 3-D
quadrotor), written as TOML as they would write them; a helper that writes one with lines replaced; phi1 with
every length scaled; campaign files and their results."""

import csv
from importlib import resources
from pathlib import Path

import numpy as np
import tomllib

from mtlmilp import Polytope, Problem, double_integrator
from mtlmilp.scenarios.loader import parse_scenario
from mtlmilp.team import Agent

THERMAL = """
name = "thermal"
dt = 0.5
[system]
kind = "linear"
continuous = true
A = [[-0.2, 1.0], [0.0, 0.0]]
B = [[4.0], [0.0]]
C = [[1.0, 0.0]]
x0 = [16.0, 1.0]
state_lower = [0.0, 1.0]
state_upper = [40.0, 1.0]
input_lower = [0.0]
input_upper = [1.0]
output_names = ["T"]
[spec]
formula = "G (T >= 15) & G[8,12] (T >= 21 & T <= 24)"
robustness = 0.1
horizon = 12.0
"""

WAREHOUSE = """
name = "warehouse"
dt = 0.5
[system]
kind = "double_integrator"
dim = 2
x0 = [1.0, 1.0, 0.0, 0.0]
state_lower = [0.0, 0.0, -1.0, -1.0]
state_upper = [10.0, 10.0, 1.0, 1.0]
input_lower = [-1.0, -1.0]
input_upper = [1.0, 1.0]
[regions.shelf]
box = [[3.0, 5.0], [0.0, 6.0]]
[regions.pickup]
box = [[7.0, 8.0], [7.0, 8.0]]
[spec]
formula = "G !shelf & F[0,8] G[0,1] pickup"
robustness = 0.1
horizon = 10
"""

QUADROTOR = """
name = "quadrotor"
dt = 0.5
[system]
kind = "double_integrator"
dim = 3
x0 = [1.0, 1.0, 0.5, 0.0, 0.0, 0.0]
state_lower = [0.0, 0.0, 0.0, -1.0, -1.0, -1.0]
state_upper = [10.0, 10.0, 5.0, 1.0, 1.0, 1.0]
input_lower = [-1.0, -1.0, -1.0]
input_upper = [1.0, 1.0, 1.0]
[regions.tower]
box = [[4.0, 6.0], [3.0, 7.0], [0.0, 4.0]]
[regions.pad]
box = [[7.0, 9.0], [7.0, 9.0], [2.0, 3.0]]
[spec]
formula = "G !tower & F[6,9] G[0,1] pad"
robustness = 0.1
horizon = 10
"""


# a courier robot between two 0.5 m walls that a sampled plan cuts between samples (issue 27)
COURIER = """
name = "courier"
dt = 1.0
[system]
kind = "double_integrator"
dim = 2
x0 = [0.5, 0.5, 0.0, 0.0]
state_lower = [0.0, 0.0, -3.0, -3.0]
state_upper = [10.0, 10.0, 3.0, 3.0]
input_lower = [-2.0, -2.0]
input_upper = [2.0, 2.0]
outputs = [0, 1]
[workspace]
box = [[0.0, 10.0], [0.0, 10.0]]
[regions.wall1]
box = [[3.0, 3.5], [0.0, 8.0]]
[regions.wall2]
box = [[6.0, 6.5], [0.0, 8.0]]
[regions.goal]
box = [[8.5, 9.5], [0.5, 1.5]]
[spec]
formula = "G (!wall1 & !wall2) & F[0,8] goal"
robustness = 0.05
horizon = 8.0
"""


def write_scenario(tmp_path, text, name="s.toml", **replace):
    """``text`` written to ``tmp_path / name``, each line that starts with a key of ``replace`` replaced by its value."""
    for old, new in replace.items():
        text = "\n".join(new if line.startswith(old) else line for line in text.splitlines())
    path = tmp_path / name
    path.write_text(text)
    return str(path)


def phi1_data() -> dict:
    """The bundled phi1 scenario as parsed TOML, to change before parsing it."""
    return tomllib.loads(resources.files("mtlmilp.scenarios").joinpath("data/phi1.toml").read_text())


def phi1_scaled(s):
    """phi1 with every length (positions, velocities, inputs, regions, rho_d) multiplied by ``s``."""
    d = phi1_data()
    sy = d["system"]
    for k in ("x0", "state_lower", "state_upper", "input_lower", "input_upper"):
        sy[k] = [v * s for v in sy[k]]
    d["regions"]["unsafe"]["box"] = [[a * s, b * s] for a, b in d["regions"]["unsafe"]["box"]]
    d["regions"]["goal"]["b"] = [v * s for v in d["regions"]["goal"]["b"]]
    d["spec"]["robustness"] *= s
    d["workspace"]["box"] = [[a * s, b * s] for a, b in d["workspace"]["box"]]
    return parse_scenario(d).problem


def write_campaign(tmp_path: Path, text: str, name: str = "camp.toml") -> Path:
    """``text`` written as the campaign file ``tmp_path / name`` (UTF-8)."""
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def csv_rows(path: Path) -> list[dict]:
    """The rows of a results.csv as dicts."""
    with open(path, newline="", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


# --- random small teams (2-3 robots), shared by the team tests of problem/ and solvers/bnb/ ---

def random_team(seed: int) -> Problem:
    """2-3 robots with random goals (reach within a deadline, or visit and stay), a random obstacle, separation."""
    agents, regions, separation, rho_d = random_team_parts(seed)
    return Problem.multi_agent(agents, regions, separation=separation, system=ROBOT_6, horizon=4.0, rho_d=rho_d)


ROBOT_6 = double_integrator(2, dt=0.5, position_bounds=(0, 6), velocity_bounds=2.0, input_bounds=1.0)


def random_team_parts(seed: int):
    """The agents, regions, separation and rho_d of :func:`random_team` (the same draws)."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 4))
    lo = rng.uniform(1.5, 3.5, 2)
    regions = {"rock": Polytope.box(lo, lo + rng.uniform(0.5, 1.5, 2))}
    agents = []
    for i in range(n):
        g = rng.uniform(0.5, 4.5, 2)
        regions[f"g{i}"] = Polytope.box(g, g + 1.0)
        start = rng.uniform(0.5, 5.5, 2)
        while regions["rock"].contains(start):
            start = rng.uniform(0.5, 5.5, 2)
        goal = f"F[0,3] g{i}" if rng.random() < 0.5 else f"F[0,2.5] G[0,1] g{i}"
        agents.append(Agent(f"r{i}", [*start, 0, 0], formula=f"{goal} & G !rock"))
    separation = float(rng.uniform(0.5, 1.5))
    return agents, regions, separation, float(rng.choice([0.0, 0.1]))
