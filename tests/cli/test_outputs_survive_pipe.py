"""Issue 27, item 3: ``--json PATH``, ``--plot`` and ``--animate`` are written whatever happens to stdout.

``mtlmilp solve X --json p.json | head -1`` used to exit 141 at the summary and leave the previous
run's ``p.json`` in place.  The reproducer runs through a real pipe here; each file must be the new
run's (checked by re-evaluating the written trajectory with the monitor), not the stale one.
"""

from __future__ import annotations

import io
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from mtlmilp.cli import EXIT_BROKEN_PIPE, main
from mtlmilp.scenarios import load_scenario

from user_scenarios import COURIER as USER_COURIER

COURIER = USER_COURIER + '[solver]\nmethod = "bnb"\n'

#: The courier's world changes at 2 s: rhc re-plans.
EVENTS = """
[[events]]
time = 2.0
region = "wall2"
box = [[6.0, 6.5], [0.0, 9.0]]
"""

STALE = "stale output of a previous run\n"
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
GIF_MAGIC = (b"GIF87a", b"GIF89a")


def _scenario(tmp_path, rhc=False):
    path = tmp_path / ("courier_rhc.toml" if rhc else "courier.toml")
    path.write_text(COURIER + (EVENTS if rhc else ""))
    return path


def _stale(*paths):
    for p in paths:
        p.write_text(STALE)


def _check_record(path, scenario_path):
    """The JSON is this run's: its trajectory meets rho_d by the monitor's own evaluation."""
    assert path.read_text() != STALE
    record = json.loads(path.read_text())
    problem = load_scenario(str(scenario_path)).problem
    y = np.asarray(record["trajectory"]["y"] if "trajectory" in record else record["y"])
    value = problem.sampled_monitor().evaluate(problem.signal(y, None)).value
    assert value >= problem.rho_d - 1e-6
    assert record["robustness"] == pytest.approx(value, abs=1e-6)
    return record


def _shell(command, env_extra):
    env = {**os.environ, **env_extra}
    run = subprocess.run(["bash", "-c", f"{command}; echo \"rc=${{PIPESTATUS[0]}}\" >&2"],
                         capture_output=True, text=True, timeout=600, env=env)
    rc = int(run.stderr.strip().splitlines()[-1].removeprefix("rc="))
    return rc, run


@pytest.mark.slow  # an interpreter per run, and a GIF
@pytest.mark.parametrize("buffering", ["1", ""])  # PYTHONUNBUFFERED: every print writes at once, or at exit
@pytest.mark.parametrize("reader", ["head -1", "true"])
def test_solve_writes_its_files_into_a_closed_pipe(tmp_path, buffering, reader):
    sc = _scenario(tmp_path)
    record, plot, gif = tmp_path / "p.json", tmp_path / "p.png", tmp_path / "p.gif"
    _stale(record, plot, gif)
    rc, run = _shell(f"{sys.executable} -m mtlmilp solve {sc} --json {record} --plot {plot} --animate {gif} "
                     f"| {reader}", {"PYTHONUNBUFFERED": buffering})
    if reader == "true":  # the reader is gone before the interpreter has even started: the pipe surely broke
        assert rc == EXIT_BROKEN_PIPE, run.stderr
    else:
        assert rc in (0, EXIT_BROKEN_PIPE), run.stderr
    assert "Traceback" not in run.stderr and "Exception ignored" not in run.stderr and "error" not in run.stderr
    _check_record(record, sc)
    assert plot.read_bytes().startswith(PNG_MAGIC)
    assert gif.read_bytes()[:6] in GIF_MAGIC
    if reader == "head -1":
        assert run.stdout.startswith("courier: optimal")


@pytest.mark.slow  # an interpreter, and a receding-horizon run
def test_rhc_writes_its_files_into_a_closed_pipe(tmp_path):
    sc = _scenario(tmp_path, rhc=True)
    record, plot = tmp_path / "r.json", tmp_path / "r.png"
    _stale(record, plot)
    rc, run = _shell(f"{sys.executable} -m mtlmilp rhc {sc} --json {record} --plot {plot} | true",
                     {"PYTHONUNBUFFERED": "1"})
    assert rc == EXIT_BROKEN_PIPE, run.stderr
    assert "Traceback" not in run.stderr and "error" not in run.stderr
    data = json.loads(record.read_text())
    assert data["status"] == "satisfied" and len(data["steps"]) == 8
    # this run's: the executed trajectory, judged by hand in the world as it changed (wall2 grows at step 2)
    from mtlmilp.geometry import Polytope

    y = np.asarray(data["trajectory"]["y"])
    wall1, goal = Polytope.box([3.0, 0.0], [3.5, 8.0]), Polytope.box([8.5, 0.5], [9.5, 1.5])
    walls2 = [Polytope.box([6.0, 0.0], [6.5, 8.0 if k < 2 else 9.0]) for k in range(len(y))]
    value = min(min(-wall1.margin(p) for p in y), min(-w.margin(p) for w, p in zip(walls2, y)),
                max(goal.margin(p) for p in y))
    assert value >= 0.05 - 1e-6 and data["robustness"] == pytest.approx(value, abs=1e-6)
    assert plot.read_bytes().startswith(PNG_MAGIC)


class _ClosedPipe(io.StringIO):
    def write(self, text):
        raise BrokenPipeError(32, "Broken pipe")


def test_a_closed_stdout_in_process_still_writes_the_files(tmp_path, monkeypatch, capsys):
    """The same without a subprocess: stdout raises at the first write, the files are still this run's."""
    sc = _scenario(tmp_path)
    record, plot = tmp_path / "p.json", tmp_path / "p.png"
    _stale(record, plot)
    saved = os.dup(1)  # a closed pipe's stream is pointed at /dev/null: give fd 1 back afterwards
    try:
        monkeypatch.setattr(sys, "stdout", _ClosedPipe())
        assert main(["solve", str(sc), "--json", str(record), "--plot", str(plot)]) == EXIT_BROKEN_PIPE
    finally:
        os.dup2(saved, 1)
        os.close(saved)
    assert "error" not in capsys.readouterr().err
    _check_record(record, sc)
    assert plot.read_bytes().startswith(PNG_MAGIC)


def test_json_to_a_closed_stdout_still_writes_the_plot(tmp_path, monkeypatch, capsys):
    """``--json -`` into a closed pipe: the record is lost with the pipe, the plot is not; the summary goes to stderr."""
    sc = _scenario(tmp_path)
    plot = tmp_path / "p.png"
    _stale(plot)
    saved = os.dup(1)
    try:
        monkeypatch.setattr(sys, "stdout", _ClosedPipe())
        assert main(["solve", str(sc), "--json", "-", "--plot", str(plot)]) == EXIT_BROKEN_PIPE
    finally:
        os.dup2(saved, 1)
        os.close(saved)
    err = capsys.readouterr().err
    assert err.startswith("courier: optimal") and "error" not in err
    assert plot.read_bytes().startswith(PNG_MAGIC)
