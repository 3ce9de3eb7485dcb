"""The command line: in-process through ``main``, and once as ``python -m mtlmilp``."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from mtlmilp.cli import SUBCOMMANDS, build_parser, main
from mtlmilp.solvers.api import METHODS

REQUIRED = {"status", "cost", "robustness", "method", "solver", "horizon_steps", "timings", "counts", "trajectory"}


def _json(capsys):
    out = capsys.readouterr()
    return json.loads(out.out), out.err


def test_solve_json_stdout_in_process(capsys):
    assert main(["solve", "phi1", "--json", "-"]) == 0
    data, err = _json(capsys)
    assert REQUIRED <= set(data)
    assert {"encode_s", "solve_s", "total_s"} <= set(data["timings"])
    assert {"binaries", "rows", "columns", "iterations"} <= set(data["counts"])
    assert {"t", "x", "u"} <= set(data["trajectory"])
    # the scenario asks for method "auto": bnb on a linear system with HiGHS
    assert data["status"] == "optimal" and data["method"] == "bnb" and data["solver"] == "highs"
    assert abs(data["cost"] - 7.355897435897) < 1e-6
    assert data["horizon_steps"] == 20 and len(data["trajectory"]["x"]) == 21 and len(data["trajectory"]["u"]) == 20
    assert data["robustness"] >= 0.5 - 1e-6
    assert "phi1: optimal" in err  # the summary goes to stderr when stdout carries the JSON


def test_solve_summary_and_json_file(tmp_path, capsys):
    path = tmp_path / "r.json"
    assert main(["solve", "phi1", "--encoding", "robustness", "--json", str(path)]) == 0
    out = capsys.readouterr().out
    assert "phi1: optimal" in out and "cost J =" in out and "binaries" in out and "robustness" in out
    data = json.loads(path.read_text())
    assert data["encoding"] == "robustness" and data["scenario"]["source"] == "bundled:phi1"


def test_subprocess_python_m():
    proc = subprocess.run([sys.executable, "-m", "mtlmilp", "solve", "phi1", "--json", "-"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    data = json.loads(proc.stdout)
    assert REQUIRED <= set(data) and data["status"] == "optimal"


def test_infeasible_exit_code(capsys):
    assert main(["solve", "infeasible"]) == 3
    assert "infeasible" in capsys.readouterr().out


@pytest.mark.parametrize("argv, pattern", [
    (["solve", "no_such_scenario"], "no scenario file 'no_such_scenario'"),
    (["solve", "phi1", "--method", "magic"], "invalid choice: 'magic'"),
    (["solve", "phi1", "--time-limit", "abc"], "invalid float value"),
    (["solve", "phi1", "--time-limit", "-1"], "--time-limit must be positive"),
    (["frobnicate"], "invalid choice"),
])
def test_bad_input_exit_2_one_line(capsys, argv, pattern):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("mtlmilp: error: ") and pattern in lines[0]


def test_invalid_scenario_file(tmp_path, capsys):
    f = tmp_path / "broken.toml"
    f.write_text('dt = 0.5\n[system]\nx0 = [0.0, 0.0, 0.0]\n[spec]\nformula = "F[0,1] goal"\n')
    assert main(["solve", str(f)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "system.x0: has 3 entries, the system has 4 states" in err


def test_unreadable_json_target_is_bad_input(tmp_path, capsys):
    assert main(["solve", "thruster", "--json", str(tmp_path / "missing_dir" / "r.json")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("mtlmilp: error: ") and "Traceback" not in err


def test_subprocess_bad_input_has_no_traceback():
    proc = subprocess.run([sys.executable, "-m", "mtlmilp", "solve", "nope.toml"],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr and proc.stderr.count("\n") == 1


def test_plot_writes_png(tmp_path):
    png = tmp_path / "phi1.png"
    assert main(["solve", "thruster", "--plot", str(png)]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_help_documents_exit_codes(capsys):
    assert main(["solve", "--help"]) == 0
    out = capsys.readouterr().out
    for code in ("0", "2", "3", "4", "5"):
        assert f"  {code}  " in out
    for method in METHODS:
        assert method in out


def test_every_listed_subcommand_is_registered():
    parser = build_parser()
    choices = next(a for a in parser._actions if a.dest == "command").choices
    assert list(choices) == SUBCOMMANDS

def test_time_limit_exit_code(monkeypatch, capsys):
    """Status -> exit code mapping, without depending on the solver's speed."""
    import mtlmilp.solvers.api as api
    from mtlmilp.result import SynthesisResult
    from mtlmilp.status import Status

    def fake(problem, method, **kw):
        status = Status.TIME_LIMIT if kw["time_limit"] == 1.0 else Status.ERROR
        return SynthesisResult(status=status, method=method, solver=kw["solver"], encoding=kw["encoding"],
                               horizon_steps=problem.horizon_steps, dt=problem.dt, rho_d=problem.rho_d)

    monkeypatch.setattr(api, "solve", fake)
    assert main(["solve", "phi1", "--time-limit", "1"]) == 4
    assert main(["solve", "phi1", "--time-limit", "2"]) == 5
