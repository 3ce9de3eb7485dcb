"""A closed pipe does not hide the run's status (issue 27, a leftover of the outputs item).

``mtlmilp solve X | head -1`` exits 141 when the run succeeded (the output was cut, as for Unix tools),
but a run whose status has a code of its own keeps it: an infeasible courier exits 3 whether or not
the reader of stdout went away, and its ``--json`` record is written either way.  Both paths are
checked: a summary printed through the report (in process, stdout raising at once) and a block-
buffered summary that meets the closed pipe only at the final flush (a real pipe, ``| true``).
"""

from __future__ import annotations

import io
import json
import os
import subprocess
import sys

import pytest

from mtlmilp.cli import EXIT_BROKEN_PIPE, EXIT_INFEASIBLE, EXIT_OK, after_closed_pipe, main

from user_scenarios import COURIER, write_scenario

#: The goal is a 1 m box: no point of it lies 0.6 m inside, so no trajectory meets rho_d (proven).
INFEASIBLE = dict(robustness="robustness = 0.6")


class _ClosedPipe(io.StringIO):
    def write(self, text):
        raise BrokenPipeError(32, "Broken pipe")


def _main_into_closed_stdout(monkeypatch, argv):
    saved = os.dup(1)  # a closed pipe's stream is pointed at /dev/null: give fd 1 back afterwards
    try:
        monkeypatch.setattr(sys, "stdout", _ClosedPipe())
        return main(argv)
    finally:
        os.dup2(saved, 1)
        os.close(saved)


def test_the_rule():
    assert after_closed_pipe(EXIT_OK) == EXIT_BROKEN_PIPE
    assert [after_closed_pipe(c) for c in (2, 3, 4, 5, 6, 130)] == [2, 3, 4, 5, 6, 130]


def test_an_infeasible_run_into_a_closed_pipe_exits_3_and_writes_its_record(tmp_path, monkeypatch, capsys):
    sc = write_scenario(tmp_path, COURIER + '[solver]\nmethod = "bnb"\n', **INFEASIBLE)
    assert main(["solve", str(sc)]) == EXIT_INFEASIBLE  # the status, with a reader
    capsys.readouterr()
    record = tmp_path / "p.json"
    assert _main_into_closed_stdout(monkeypatch, ["solve", str(sc), "--json", str(record)]) == EXIT_INFEASIBLE
    assert json.loads(record.read_text())["status"] == "infeasible"
    assert "error" not in capsys.readouterr().err
    # a successful run into the same closed pipe still says the output was cut
    ok = write_scenario(tmp_path, COURIER + '[solver]\nmethod = "bnb"\n', name="ok.toml")
    assert _main_into_closed_stdout(monkeypatch, ["solve", str(ok)]) == EXIT_BROKEN_PIPE


@pytest.mark.slow  # an interpreter
def test_a_block_buffered_summary_meeting_the_closed_pipe_at_exit_keeps_the_status(tmp_path):
    sc = write_scenario(tmp_path, COURIER + '[solver]\nmethod = "bnb"\n', **INFEASIBLE)
    record = tmp_path / "p.json"
    env = {k: v for k, v in os.environ.items() if k != "PYTHONUNBUFFERED"}  # the summary waits in the buffer
    run = subprocess.run(["bash", "-c", f"{sys.executable} -m mtlmilp solve {sc} --json {record} | true; "
                          "echo \"rc=${PIPESTATUS[0]}\" >&2"], capture_output=True, text=True, timeout=300, env=env)
    rc = int(run.stderr.strip().splitlines()[-1].removeprefix("rc="))
    assert rc == EXIT_INFEASIBLE, run.stderr
    assert "Traceback" not in run.stderr and "Exception ignored" not in run.stderr
    assert json.loads(record.read_text())["status"] == "infeasible"
