"""Bad input never crashes: typed errors from the API, one line and exit 2 from the CLI.

Each case below was a traceback, a hard crash or a wrong exit code before it was fixed.
"""

from __future__ import annotations

import copy
import sys

import numpy as np
import pytest

import mtlmilp
from mtlmilp.cli import main
from mtlmilp.errors import MtlMilpError, ParseError, RegionError, SolverOptionsError, SpecError, TrajectoryError
from mtlmilp.scenarios import parse_scenario
from mtlmilp.systems import LinearSystem, double_integrator

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

PHI1 = """
dt = 0.5
[system]
kind = "double_integrator"
dim = 2
x0 = [0.5, 4.0, 0.0, 0.0]
state_lower = [0.0, 0.0, -2.0, -2.0]
state_upper = [10.0, 10.0, 2.0, 2.0]
input_lower = [-1.0, -1.0]
input_upper = [1.0, 1.0]
[regions.unsafe]
box = [[3.5, 5.5], [2.0, 6.5]]
[regions.goal]
box = [[7.0, 9.0], [3.0, 5.0]]
[spec]
formula = "G !unsafe & G[8.5,10] goal"
robustness = 0.5
horizon = 10.0
"""


def _one_line_error(capsys, argv, code=2):
    assert main(argv) == code
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert "Traceback" not in err and len(lines) == 1 and lines[0].startswith("mtlmilp: error: "), err
    return lines[0]


def _scenario(**changes):
    data = tomllib.loads(PHI1)
    for dotted, value in changes.items():
        *head, last = dotted.split(".")
        table = data
        for key in head:
            table = table.setdefault(key, {})
        table[last] = value
    return data


@pytest.mark.parametrize("changes, pattern", [
    ({"dt": 1e-300}, "spec.horizon: the horizon is 1e+301 steps of dt = 1e-300 s; at most 100000"),  # was an OverflowError in np.tile (N = 2e301)
    ({"spec.horizon": 1e9}, "at most 100000"),  # was a 60 GiB allocation
    ({"spec.formula": "G[0,1e308] goal"}, "spec.formula: bound of 'G[0,1e+308] goal' 1e+308 s is not a finite number of steps"),  # was OverflowError in seconds_to_steps
    ({"spec.formula": "x >= 1e400"}, "spec.formula: line 1, column 6: the number '1e400' is too large"),
    ({"spec.formula": "!" * 5000 + "goal"}, "nested too deeply"),  # was RecursionError in lark
    ({"spec.formula": "1 >= 2"}, "spec.formula: line 1, column 3: comparison '>=' has no output"),
    ({"spec.formula": "G[2,1] goal"}, "spec.formula: line 1, column 3: interval"),
    ({"spec.formula": "z >= 2"}, "spec.formula: unknown output 'z'"),
    ({"events": [{"time": 1e308, "region": "goal", "box": [[0, 1], [0, 1]]}]}, "events[0].time"),
    ({"objective.input_weights": [1e308, 1e308]}, "objective.input_weights[0]: = 1e+308 is too large"),
    ({"system.input_upper": [1e300, 1.0]}, "system.input_upper[0]: = 1e+300 is too large"),
    ({"system": {"kind": "linear", "A": [[1e308]], "B": [[1.0]], "x0": [0.0]}}, "system.A[0][0]"),
    ({"system": {"kind": "linear", "A": [[1e3]], "B": [[1.0]], "x0": [0.0], "continuous": True}},
     "zero-order hold"),  # was overflow warnings, then an exit-5 HiGHS failure
    ({"system": {"kind": "linear", "A": [[1, 0], [0, 1]], "B": [[1, 0], [0, 1]], "x0": [0, 0],
                 "input_lower": [-1]}}, "system.input_lower: has 1 entries, the system has 2 inputs"),
])
def test_scenario_errors_name_the_key(changes, pattern):
    with pytest.raises(mtlmilp.errors.ScenarioError) as info:
        parse_scenario(_scenario(**changes))
    assert pattern in str(info.value)


@pytest.mark.parametrize("make_file, pattern", [
    (lambda p: p.write_bytes(bytes(range(128, 256)) * 3), "not a UTF-8 text file"),
    (lambda p: p.write_text(PHI1.replace("dt = 0.5", "dt = 0.5\n[system")), "not valid TOML"),
])
def test_cli_bad_files(tmp_path, capsys, make_file, pattern):
    f = tmp_path / "s.toml"
    make_file(f)
    assert pattern in _one_line_error(capsys, ["solve", str(f)])


def test_cli_empty_scenario_name(capsys):
    assert "empty" in _one_line_error(capsys, ["solve", ""])


@pytest.mark.parametrize("argv, pattern", [
    (["solve", "phi1", "--plot", "{tmp}/p.xyz"], "unsupported file type '.xyz'"),  # was a matplotlib ValueError
    (["solve", "phi1", "--plot", "{tmp}/missing/p.png"], "does not exist"),
    (["solve", "phi1", "--plot", "{tmp}"], "is a folder"),
    (["solve", "phi1", "--json", "{tmp}/missing/r.json"], "does not exist"),
    (["rhc", "phi1", "--animate", "{tmp}/a.xyz"], "unsupported file type '.xyz'"),  # was a PIL ValueError
    (["rhc", "phi1", "--plot", "{tmp}/a.xyz"], "unsupported file type"),
    (["solve", "phi1", "--threads", "100000"], "at most 1024"),  # HiGHS aborted the process
])
def test_cli_bad_options(tmp_path, capsys, argv, pattern):
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    assert pattern in _one_line_error(capsys, argv)


def test_cli_internal_error_is_one_line(monkeypatch, capsys):
    import mtlmilp.cli.solve as solve_cli

    def boom(args):
        raise ZeroDivisionError("a bug")

    monkeypatch.delenv("MTLMILP_TRACEBACK", raising=False)
    monkeypatch.setattr(solve_cli, "run", boom)
    line = _one_line_error(capsys, ["solve", "phi1"], code=1)
    assert "internal error: ZeroDivisionError: a bug" in line


# --- the Python API ------------------------------------------------------------------------------

ROBOT = double_integrator(2, dt=0.5, position_bounds=(0, 10), velocity_bounds=(-2, 2), input_bounds=(-1, 1))
REGIONS = {"unsafe": mtlmilp.Polytope.box([3.5, 2], [5.5, 6.5]), "goal": mtlmilp.Polytope.box([7, 3], [9, 5])}
ARGS = dict(system=ROBOT, x0=[0.5, 4, 0, 0], formula="G !unsafe & F[5.5,7.5] G[0,1.5] goal", regions=REGIONS,
            rho_d=0.5, horizon=10)


@pytest.mark.parametrize("key, value, error, pattern", [
    ("x0", "abc", MtlMilpError, "`x0` must be numeric"),
    ("formula", 3, SpecError, "`formula` must be a Formula"),
    ("formula", None, SpecError, "`formula` must be a Formula"),
    ("regions", {"unsafe": "x", "goal": 1}, SpecError, "region 'unsafe' must be a Polytope"),
    ("regions", [1], SpecError, "`regions` must be a mapping"),
    ("horizon", float("nan"), SpecError, "horizon"),
    ("horizon", float("inf"), SpecError, "horizon"),
    ("horizon", 1e308, SpecError, "horizon"),
    ("horizon", 1e9, SpecError, "at most 100000"),
    ("input_weights", "x", MtlMilpError, "`input_weights` must be numeric"),
    ("input_weights", [np.nan, 1], MtlMilpError, "`input_weights` must be finite"),
    ("x_ref", "x", MtlMilpError, "`x_ref` must be numeric"),
    ("system", None, MtlMilpError, "`system` must be a LinearSystem"),
    ("system", "robot", MtlMilpError, "`system` must be a LinearSystem"),
])
def test_problem_create_bad_arguments(key, value, error, pattern):
    with pytest.raises(error, match=pattern) as info:
        mtlmilp.Problem.create(**{**ARGS, key: value})
    assert isinstance(info.value, ValueError)


@pytest.mark.parametrize("kwargs, pattern", [
    (dict(time_limit="x"), "`time_limit` must be a number"),
    (dict(threads=10**6), "at most 1024"),
    (dict(threads=True), "`threads`"),
])
@pytest.mark.parametrize("method", ["full", "critical", "bnb"])
def test_solve_bad_options(method, kwargs, pattern):
    problem = mtlmilp.Problem.create(**ARGS)
    with pytest.raises(SolverOptionsError, match=pattern):
        mtlmilp.solve(problem, method, **kwargs)


def test_solve_needs_a_problem():
    with pytest.raises(SpecError, match="`problem` must be a Problem"):
        mtlmilp.solve("phi1")


@pytest.mark.parametrize("args, error, pattern", [
    ((3, np.zeros((21, 2)), REGIONS, 0.5), SpecError, "`formula` must be a Formula"),
    (("G !unsafe", "x", REGIONS, 0.5), TrajectoryError, "numeric"),
    (("G !unsafe", np.zeros((21, 2)), {"unsafe": "x"}, 0.5), SpecError, "must be a Polytope"),
    (("x >= 1e400", np.zeros((3, 1)), {}, 0.5), ParseError, "too large"),
])
def test_robustness_bad_arguments(args, error, pattern):
    with pytest.raises(error, match=pattern):
        mtlmilp.robustness(*args)


@pytest.mark.parametrize("call, pattern", [
    (lambda: mtlmilp.Polytope("x", [1]), "`A` must be numeric"),
    (lambda: mtlmilp.Polytope([[1, 0]], "x"), "`b` must be numeric"),
    (lambda: mtlmilp.Polytope([[1, 0], [0]], [1, 2]), "`A` must be numeric"),
    (lambda: mtlmilp.Polytope.box("a", "b"), "`lo` must be numeric"),
])
def test_polytope_bad_arguments(call, pattern):
    with pytest.raises(RegionError, match=pattern):
        call()


def test_continuous_overflow_is_a_model_error():
    with pytest.raises(mtlmilp.errors.SystemModelError, match="zero-order hold"):
        LinearSystem.from_continuous([[1e6]], [[1.0]], dt=0.5)


def test_deep_but_allowed_formula_solves():
    robot = double_integrator(1, dt=1.0, position_bounds=(-10, 10), velocity_bounds=(-2, 2), input_bounds=(-1, 1))
    text = "F[0,0] " * 99 + "!" * 99 + "x >= 1"  # 199 levels: under the parser's limit, fine downstream
    problem = mtlmilp.Problem.create(robot, [0, 0], text, {}, horizon=2)
    assert mtlmilp.solve(problem, "full").ok
    assert copy.copy(problem.formula) == problem.formula
