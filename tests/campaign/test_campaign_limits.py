"""Campaign limits and selections (issue 27): the case cap, repeated grid values, a damaged results.csv,
`sweep --only/--limit`, `show` of a bundled campaign, the CaseStatus enum, and Ctrl-C of a Dask sweep."""

from __future__ import annotations

import csv
import dataclasses
import os
import signal
import subprocess
import sys
import time
import tomllib
from importlib import resources
from pathlib import Path

import pytest

from mtlmilp.campaign import load_campaign, parse_campaign
from mtlmilp.campaign.guard import CaseStatus, Outcome
from mtlmilp.campaign.spec import MAX_CASES, GridAxis, list_campaigns, select_cases
from mtlmilp.campaign.store import cell_value
from mtlmilp.campaign.sweep import campaign_columns, case_row
from mtlmilp.cli import main
from mtlmilp.errors import CampaignError
from mtlmilp.scenarios import list_scenarios

from user_scenarios import csv_rows as _rows, write_campaign as _write

#: 12 quick solve cases on the paper's phi1: 2 methods x 3 robustness values x 2 horizons.
SMALL = """\
name = "small"
base = "phi1"
job = "solve"
time_limit = 30
[grid]
method = ["bnb", "full"]
"spec.robustness" = [0.0, 1.0, 1.5]
horizon = [10.0, 12.0]
"""


def _one_line_exit_2(capsys, argv, *names):
    """``argv`` fails with exit 2 and one line that names every one of ``names``; returns the line."""
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("mtlmilp: error: "), err
    for name in names:
        assert name in err, (name, err)
    return err


# --- 1. unbounded campaigns ---------------------------------------------------------------------------

@pytest.mark.parametrize("text, cases", [
    ('base = "phi1"\njob = "solve"\nrepeat = 1000000000000\n[grid]\nmethod = ["bnb", "full"]\n', 2 * 10 ** 12),
    ('base = "m3pi_dynamic"\njob = "rhc"\n[random_world]\nseeds = 9223372036854775807\n', 2 ** 63 - 1),
    # a grid product: 2 x 40 x 40 values, 50 repeats
    ('base = "phi1"\njob = "solve"\nrepeat = 50\n[grid]\nmethod = ["bnb", "full"]\n'
     f'horizon = {[10.0 + i for i in range(40)]}\n"spec.robustness" = {[i / 100 for i in range(40)]}\n',
     2 * 40 * 40 * 50),
], ids=["repeat", "seeds", "grid-product"])
def test_a_campaign_above_the_cap_is_refused_by_its_count_before_anything_runs(tmp_path, capsys, text, cases):
    assert cases > MAX_CASES
    path = _write(tmp_path, text)
    _one_line_exit_2(capsys, ["sweep", str(path), "--scheduler", "serial", "--out", str(tmp_path / "out")],
                     f"{cases} cases", str(MAX_CASES))
    assert not (tmp_path / "out").exists()


def test_the_case_count_is_the_number_of_cases_listed(tmp_path):
    camp = load_campaign(_write(tmp_path, SMALL.replace("time_limit = 30", "time_limit = 30\nrepeat = 2")))
    assert camp.case_count == len(camp.cases()) == 24
    for name, count in (("rhc_random_worlds", 60), ("rhc_random_worlds_100", 300)):
        bundled = load_campaign(name)
        assert bundled.case_count == len(bundled.cases()) == count
    at_cap = dataclasses.replace(camp, repeat=MAX_CASES // 12)
    assert at_cap.case_count <= MAX_CASES
    with pytest.raises(CampaignError, match=f"{12 * (MAX_CASES // 12 + 1)} cases"):
        dataclasses.replace(camp, repeat=MAX_CASES // 12 + 1).cases()


# --- 2. a repeated grid value ------------------------------------------------------------------------

@pytest.mark.parametrize("grid, names", [
    ('method = ["bnb", "full", "bnb"]', ('grid.method', '"bnb" twice')),
    ('horizon = [10.0, 12.0, 10.0]', ("grid.horizon", "10.0 twice")),
    ('horizon = [10, 10.0]', ("grid.horizon", "10 and 10.0")),  # the loader reads both as 10.0
    ('"spec.robustness" = [0.5, 0.5]', ('grid."spec.robustness"', "0.5 twice")),
])
def test_a_grid_value_listed_twice_is_refused_naming_the_key_and_value(tmp_path, capsys, grid, names):
    path = _write(tmp_path, f'base = "phi1"\njob = "solve"\n[grid]\n{grid}\n')
    err = _one_line_exit_2(capsys, ["sweep", str(path), "--scheduler", "serial", "--out", str(tmp_path / "out")],
                           *names)
    assert "repeat" in err  # says how to run a case twice on purpose
    assert not (tmp_path / "out").exists()


def test_a_seed_listed_twice_is_refused(tmp_path, capsys):
    path = _write(tmp_path, 'base = "m3pi_dynamic"\njob = "rhc"\n[random_world]\nseeds = [4, 7, 4]\n')
    _one_line_exit_2(capsys, ["sweep", str(path), "--scheduler", "serial", "--out", str(tmp_path / "out")],
                     "random_world.seeds", "seed 4 twice")


def test_cases_with_one_id_are_refused_even_past_the_parser(tmp_path):
    camp = load_campaign(_write(tmp_path, SMALL))
    # the reproducer's campaign, built without the parser's check: two cases would share every id
    doubled = tuple(dataclasses.replace(a, values=a.values + a.values[:1]) if a.key == "horizon" else a
                    for a in camp.grid)
    assert any(isinstance(a, GridAxis) and len(a.values) == 3 for a in doubled)
    with pytest.raises(CampaignError, match="same definition"):
        dataclasses.replace(camp, grid=doubled).cases()
    ids = [c.id for c in camp.cases()]
    assert len(ids) == len(set(ids)) == 12


# --- 3. a damaged results file -----------------------------------------------------------------------

def _results_file(tmp_path: Path, camp, body: bytes) -> Path:
    out = tmp_path / "out"
    out.mkdir()
    header = ",".join(campaign_columns(camp)).encode() + b"\n"
    (out / "results.csv").write_bytes(header + body)
    return out


def test_a_non_utf8_byte_in_results_is_one_line_naming_the_file_and_line(tmp_path, capsys):
    path = _write(tmp_path, SMALL)
    camp = load_campaign(path)
    first = camp.cases()[0]
    row = f"{first.id},0,solve,bnb,highs,boolean,0.0,10.0,,0,optimal".encode()
    out = _results_file(tmp_path, camp, row + b"\n" + b"caf\xe9,1\n")
    err = _one_line_exit_2(capsys, ["sweep", str(path), "--scheduler", "serial", "--out", str(out), "--resume"],
                           str(out / "results.csv"), "line 3", "UTF-8")
    assert "internal error" not in err


def test_a_row_csv_cannot_read_is_one_line_naming_the_file_and_line(tmp_path, capsys):
    path = _write(tmp_path, SMALL)
    camp = load_campaign(path)
    out = _results_file(tmp_path, camp, b'x,"' + b"y" * (csv.field_size_limit() + 10) + b'"\n')
    _one_line_exit_2(capsys, ["sweep", str(path), "--scheduler", "serial", "--out", str(out), "--resume"],
                     str(out / "results.csv"), "line 2", "not a CSV row")


# --- 5. --only, --limit, show ------------------------------------------------------------------------

def test_only_filters_match_a_brute_force_selection(tmp_path):
    cases = load_campaign(_write(tmp_path, SMALL)).cases()

    def brute(pred):
        return [c.id for c in cases if pred(c.params)]

    assert [c.id for c in select_cases(cases, ["method=bnb"])] == brute(lambda p: p["method"] == "bnb")
    got = select_cases(cases, ["horizon=12", "spec.robustness=1", "spec.robustness=1.5", "method=full"])
    assert [c.id for c in got] == brute(lambda p: p["horizon"] == 12.0 and p["spec.robustness"] in (1.0, 1.5)
                                        and p["method"] == "full")
    assert len(got) == 2
    assert [c.id for c in select_cases(cases, [cases[5].id, f"case_id={cases[7].id}"])] == [cases[5].id, cases[7].id]


@pytest.mark.parametrize("filters, names", [
    (["foo"], ("--only foo", "KEY=VALUE", "case id")),
    (["colour=red"], ("`colour` is not a column", "method, solver, encoding")),
    (["horizon=11"], ("horizon = 11", "10.0, 12.0")),
    (["seed=3"], ("seed = 3", "(none)")),
    (["0123456789abcdef"], ("no case", "0123456789abcdef")),
])
def test_a_bad_only_filter_is_one_line_before_anything_runs(tmp_path, capsys, filters, names):
    path = _write(tmp_path, SMALL)
    argv = ["sweep", str(path), "--scheduler", "serial", "--out", str(tmp_path / "out")]
    for f in filters:
        argv += ["--only", f]
    _one_line_exit_2(capsys, argv, *names)
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("value, says", [("0", "at least 1"), ("-3", "at least 1"), ("two", "whole number")])
def test_a_bad_limit_is_one_line(tmp_path, capsys, value, says):
    path = _write(tmp_path, SMALL)
    _one_line_exit_2(capsys, ["sweep", str(path), "--scheduler", "serial", "--out", str(tmp_path / "out"),
                              "--limit", value], "--limit", says)
    assert not (tmp_path / "out").exists()


@pytest.mark.slow
def test_limit_runs_the_first_cases_and_resume_the_next(tmp_path, capsys):
    path = _write(tmp_path, SMALL)
    cases = load_campaign(path).cases()
    out = tmp_path / "out"
    base = ["sweep", str(path), "--scheduler", "serial", "--out", str(out)]
    assert main(base + ["--only", "method=bnb", "--limit", "2"]) == 0
    text = capsys.readouterr().out
    bnb = [c.id for c in cases if c.params["method"] == "bnb"]
    assert [r["case_id"] for r in _rows(out / "results.csv")] == bnb[:2]
    assert "10 of 12 cases not run yet" in text and "--resume" in text
    assert main(base + ["--only", "method=bnb", "--limit", "2", "--resume"]) == 0
    assert [r["case_id"] for r in _rows(out / "results.csv")] == bnb[:4]
    capsys.readouterr()
    assert main(base + ["--resume"]) == 0  # the rest, and each case once
    rows = _rows(out / "results.csv")
    assert sorted(r["case_id"] for r in rows) == sorted(c.id for c in cases)
    assert "not run yet" not in capsys.readouterr().out
    assert "incomplete" not in (out / "summary.md").read_text()


def test_show_prints_and_lists_the_bundled_campaign(capsys):
    assert not set(list_campaigns()) & set(list_scenarios())  # `show NAME` is never ambiguous
    assert main(["show", "rhc_random_worlds"]) == 0
    text = capsys.readouterr().out
    bundled = resources.files("mtlmilp.campaign").joinpath("data/rhc_random_worlds.toml").read_text()
    assert text == bundled
    assert parse_campaign(tomllib.loads(text), source="shown").case_count == 60
    assert main(["show"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert "rhc_random_worlds (campaign)" in lines and "phi1" in lines
    assert main(["show", "nope"]) == 2
    assert "rhc_random_worlds" in capsys.readouterr().err  # the error lists the campaigns too


# --- 7. the outcome's status is an enum ----------------------------------------------------------------

def test_outcome_status_is_a_case_status(tmp_path):
    assert Outcome("wall_limit").status is CaseStatus.WALL_LIMIT
    with pytest.raises(ValueError):
        Outcome("timeout")
    camp = load_campaign(_write(tmp_path, SMALL))
    row = case_row(camp, camp.cases()[0], Outcome(CaseStatus.CRASHED, message="killed by signal SIGKILL"))
    assert cell_value(row["status"]) == "crashed" and row["success"] is False
    assert [s.value for s in CaseStatus if not s.recorded] == ["lost"]


# --- 4. Ctrl-C of a Dask-backed sweep ------------------------------------------------------------------

@pytest.mark.slow
def test_ctrl_c_of_a_dask_sweep_prints_one_line_and_no_worker_traceback(tmp_path):
    pytest.importorskip("distributed")
    path = _write(tmp_path, SMALL)
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "mtlmilp", "sweep", str(path), "--scheduler", "local", "--workers", "2",
           "--out", str(out)]
    # its own process group, which gets SIGINT as a terminal's Ctrl-C gives it: the workers too
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    results = out / "results.csv"
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline and proc.poll() is None:
        if results.is_file() and len(results.read_text().splitlines()) >= 1 + 2:
            break
        time.sleep(0.02)
    assert proc.poll() is None, proc.communicate()
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    lines = err.strip().splitlines()
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err
    assert lines[-1].startswith("mtlmilp: error: interrupted: ") and "--resume" in lines[-1]
    assert len(lines) == 2 and "cases to run" in lines[0], err  # the announcement, then the one line
    assert 2 <= len(_rows(results)) < 12
