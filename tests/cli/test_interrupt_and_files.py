"""Ctrl-C (status interrupted, nothing written, exit 130), formula numbers out of range, and the mode of the
files the CLI writes."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from importlib import resources

import pytest
import tomllib
from mtlmilp import SpecError, Status, parse
from mtlmilp.cli import main
from mtlmilp.scenarios.loader import parse_scenario


def _phi1():
    return tomllib.loads(resources.files("mtlmilp.scenarios").joinpath("data/phi1.toml").read_text())


#: The child imports everything first (a loaded machine can take seconds), says "ready", then runs the CLI.
_CHILD = """
import sys
import highspy, matplotlib.pyplot, mtlmilp.cli, mtlmilp.scenarios, mtlmilp.solvers.bnb, mtlmilp.solvers.critical, mtlmilp.solvers.full
mtlmilp.cli.plot_suffixes()
if "gurobi" in sys.argv:
    import gurobipy
sys.stderr.write("ready\\n"); sys.stderr.flush()
sys.exit(mtlmilp.cli.main(sys.argv[1:]))
"""


def _interrupt(tmp_path, scenario, *args, after_s=2.0):
    """Run ``mtlmilp solve`` (the CLI's main) and send SIGINT ``after_s`` seconds into it."""
    out_json, out_png = tmp_path / "o.json", tmp_path / "o.png"
    cmd = [sys.executable, "-c", _CHILD, "solve", scenario, "--json", str(out_json), "--plot", str(out_png), *args]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            env={**os.environ, "PYTHONUNBUFFERED": "1"})
    ready = proc.stderr.readline()
    assert ready.strip() == b"ready", ready
    time.sleep(after_s)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=120)
    return proc.returncode, out.decode(), err.decode(), sorted(p.name for p in tmp_path.iterdir())


def test_formula_numbers_of_1e15_are_bad_input(tmp_path, capsys):
    with pytest.raises(SpecError, match="too large"):
        parse("G (1e15*x <= 2)")
    d = _phi1()
    d["spec"]["formula"] = "G !unsafe & G[8.5,10] goal & G (x <= 1e15)"
    with pytest.raises(Exception, match="too large"):
        parse_scenario(d)


@pytest.mark.slow
@pytest.mark.parametrize("scenario,args", [
    ("stlpy_door_puzzle", ("--method", "full")),
    ("stlpy_door_puzzle", ("--method", "full", "--solver", "gurobi")),
    ("stlpy_door_puzzle", ("--method", "bnb")),
    ("stlpy_door_puzzle", ("--method", "auto")),  # the portfolio: bnb here, full in a thread
    ("m3pi_static", ("--method", "critical")),
])
def test_ctrl_c_reports_interrupted_writes_nothing_exits_130(tmp_path, scenario, args):
    """Before: HiGHS full/critical -> exit 5 'error' with an empty message and the JSON and PNG written;
    Gurobi -> exit 0 'feasible'."""
    for after_s in (2.0, 5.0, 10.0):  # a very loaded machine may not have reached the solve yet: wait longer
        for leftover in tmp_path.iterdir():
            leftover.unlink()
        rc, out, err, files = _interrupt(tmp_path, scenario, *args, after_s=after_s)
        if out:
            break
    assert rc == 130, (out, err)
    assert files == [], files  # no JSON, no PNG, no temporary file left
    assert ": interrupted" in out, out
    assert "interrupted (Ctrl-C)" in out
    if "the best plan found so far" in out:
        assert "cost J =" in out and "robustness =" in out


def test_interrupted_status_and_exit_code():
    from mtlmilp.cli import EXIT_INTERRUPTED
    from mtlmilp.cli.solve import STATUS_EXIT

    assert Status("interrupted") is Status.INTERRUPTED and not Status.INTERRUPTED.has_solution
    assert STATUS_EXIT[Status.INTERRUPTED] == EXIT_INTERRUPTED == 130


def test_written_files_get_the_mode_of_a_plain_write(tmp_path, capsys):
    """The atomic write's temporary file is private (mkstemp: 0600); the result must not stay so: a new
    file gets 0666 less the umask, as ``open(path, "w")`` gives, and a rewritten file keeps its mode."""
    old = os.umask(0o022)
    try:
        out, png = tmp_path / "r.json", tmp_path / "r.png"
        assert main(["solve", "phi1", "--json", str(out), "--plot", str(png)]) == 0
        assert {p.name: p.stat().st_mode & 0o777 for p in (out, png)} == {"r.json": 0o644, "r.png": 0o644}
        out.chmod(0o640)
        assert main(["solve", "phi1", "--json", str(out)]) == 0
        assert out.stat().st_mode & 0o777 == 0o640
    finally:
        os.umask(old)
    capsys.readouterr()
