"""Campaigns (`mtlmilp sweep`): the file format, case ids, the hard wall limit, the results file, random
worlds, and runs on a 2-worker Dask LocalCluster against the same cases run serially (a worker killed
mid-campaign, an interrupted run resumed)."""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from mtlmilp.campaign import DaskExecutor, SerialExecutor, load_campaign, parse_campaign, run_campaign
from mtlmilp.campaign.guard import CaseRunner, Task
from mtlmilp.campaign.spec import apply_overrides
from mtlmilp.campaign.store import ResultStore, read_results
from mtlmilp.campaign.summary import wilson_interval
from mtlmilp.cli import main
from mtlmilp.errors import CampaignError

from user_scenarios import csv_rows as _rows, write_campaign as _write

#: 20 solve cases on the paper's phi1: 5 robustness values (the last three infeasible) x 2 horizons x 2 methods.
SMALL = """\
name = "small"
base = "phi1"
job = "solve"
time_limit = 30
[grid]
method = ["bnb", "full"]
"spec.robustness" = [0.0, 1.0, 1.5, 2.0, 2.5]
horizon = [10.0, 12.0]
"""


def _same_results(rows, reference):
    """Same case ids, each once, with the same status and cost (1e-6 relative) as ``reference``."""
    ids = [r["case_id"] for r in rows]
    assert len(ids) == len(set(ids)), "a case was recorded twice"
    ref = {r["case_id"]: r for r in reference}
    assert set(ids) == set(ref)
    for r in rows:
        s = ref[r["case_id"]]
        assert r["status"] == s["status"], (r["case_id"], r["status"], s["status"])
        if s["cost"]:
            assert math.isclose(float(r["cost"]), float(s["cost"]), rel_tol=1e-6, abs_tol=1e-7)
        else:
            assert r["cost"] == ""


# --- the file format ------------------------------------------------------------------------------

@pytest.mark.parametrize("text, names", [
    ('base = "phi1"\njob = "solve"\n[grid]\n"spec.foo" = [1]\n', 'grid."spec.foo"'),
    ('base = "phi1"\njob = "solve"\n[grid]\nhorizon = [10.0, 8.0]\n', "grid.horizon = 8.0"),
    ('base = "phi1"\njob = "solve"\n[grid]\nmethod = ["bnb", "fast"]\n', 'grid.method = "fast"'),
    ('base = "phi1"\njob = "solve"\n[grid\n', "not valid TOML"),
    ('base = "nope"\njob = "solve"\n', "base:"),
    ('base = "phi1"\njob = "solve"\ntime_limt = 3\n', "time_limt: unknown key"),
    ('base = "phi1"\njob = "walk"\n', "job:"),
    ('base = "phi1"\njob = "solve"\n[grid]\nbudget = [0.5]\n', "grid.budget"),
    ('base = "m3pi_dynamic"\njob = "solve"\n[random_world]\nseeds = 3\nevents = 1\n', "random_world.events"),
    ('base = "m3pi_dynamic"\njob = "rhc"\n[random_world]\nseeds = 3\nobstacels = 1\n', "random_world.obstacels"),
])
def test_a_malformed_campaign_is_one_line_and_exit_2(tmp_path, capsys, text, names):
    path = _write(tmp_path, text)
    assert main(["sweep", str(path), "--scheduler", "serial", "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("mtlmilp: error: ") and names in err, err
    assert not (tmp_path / "out").exists()


def test_case_ids_depend_on_the_case_not_on_its_position(tmp_path):
    a = load_campaign(_write(tmp_path, SMALL, "a.toml"))
    swapped = SMALL.replace('horizon = [10.0, 12.0]', '').replace('[grid]\n', '[grid]\nhorizon = [12.0, 10.0]\n')
    b = load_campaign(_write(tmp_path, swapped, "b.toml"))
    ids_a = {c.id: c.params for c in a.cases()}
    ids_b = {c.id: c.params for c in b.cases()}
    assert len(ids_a) == 20 and ids_a.keys() == ids_b.keys()
    assert all(ids_a[k] == ids_b[k] for k in ids_a)
    c = load_campaign(_write(tmp_path, SMALL.replace("time_limit = 30", "time_limit = 31"), "c.toml"))
    assert not ids_a.keys() & {x.id for x in c.cases()}


def test_a_case_solves_its_overridden_scenario(tmp_path):
    from mtlmilp.scenarios import parse_scenario

    camp = load_campaign(_write(tmp_path, SMALL))
    case = next(c for c in camp.cases() if c.params["spec.robustness"] == 1.0 and c.params["horizon"] == 12.0
                and c.params["method"] == "full")
    sc = parse_scenario(apply_overrides(camp.base_raw, case.overrides))
    assert sc.problem.rho_d == 1.0 and sc.problem.horizon_steps == 24 and sc.solver.method == "full"
    with pytest.raises(CampaignError, match="not a table"):
        apply_overrides(camp.base_raw, [("dt.x", 1)])


def test_continuous_time_is_a_grid_key_the_scenario_loader_checks(tmp_path):
    from mtlmilp.campaign.jobs import run_case

    text = 'base = "phi1"\njob = "solve"\n[grid]\nmethod = ["bnb"]\ncontinuous_time = [false, true]\n'
    camp = load_campaign(_write(tmp_path, text))
    sampled, dense = (run_case(**camp.task_kwargs(c)) for c in camp.cases())
    assert sampled["status"] == dense["status"] == "optimal"
    assert dense["robustness_continuous"] >= 0.5 - 1e-6  # rho_d between the samples too
    assert dense["cost"] >= sampled["cost"] - 1e-9  # the guarantee costs something or nothing, never less
    with pytest.raises(CampaignError, match="continuous_time"):
        load_campaign(_write(tmp_path, text.replace("[false, true]", '["yes"]'), "bad.toml"))


def test_wilson_interval_matches_published_values():
    # Newcombe (1998), Stat. Med. 17, table II: the score method without continuity correction
    for (k, n), (lo, hi) in {(81, 263): (0.2553, 0.3662), (15, 148): (0.0624, 0.1605), (0, 20): (0.0, 0.1611),
                             (1, 29): (0.0061, 0.1718)}.items():
        got = wilson_interval(k, n)
        assert got == pytest.approx((lo, hi), abs=6e-5), (k, n, got)
    assert wilson_interval(0, 0) == (0.0, 1.0)


def test_results_file_drops_a_cut_line_and_refuses_another_campaign(tmp_path):
    cols = ["case_id", "status", "cost"]
    with ResultStore(tmp_path, cols) as store:
        assert store.add({"case_id": "a", "status": "optimal", "cost": 1.5})
        assert store.add({"case_id": "b", "status": "infeasible", "cost": None})
        assert not store.add({"case_id": "a", "status": "optimal", "cost": 1.5})  # never twice
    with open(tmp_path / "results.csv", "a", encoding="utf-8") as fh:
        fh.write("c,opti")  # a kill in the middle of a row
    with pytest.raises(CampaignError, match="--resume"):
        ResultStore(tmp_path, cols)
    with ResultStore(tmp_path, cols, resume=True) as store:
        assert sorted(store.done) == ["a", "b"] and store.dropped_partial
    header, rows, cut = read_results(tmp_path / "results.csv")
    assert header == cols and [r["case_id"] for r in rows] == ["a", "b"] and not cut
    assert rows[0]["cost"] == "1.5" and rows[1]["cost"] == ""
    with pytest.raises(CampaignError, match="another campaign"):
        ResultStore(tmp_path, ["case_id", "status"], resume=True)


@pytest.mark.slow
def test_the_wall_limit_kills_a_hanging_task_and_the_runner_goes_on():
    runner = CaseRunner()
    try:
        t0 = time.monotonic()
        out = runner.run(Task("hang", "time:sleep", args=(60,), wall_limit=1.0))
        assert out.status == "wall_limit" and 1.0 <= out.wall_s < 5.0
        assert time.monotonic() - t0 < 60
        out = runner.run(Task("crash", "os:_exit", args=(3,)))
        assert out.status == "crashed" and "code 3" in out.message
        out = runner.run(Task("fine", "math:hypot", args=(3.0, 4.0)))
        assert out.status == "ok" and out.value == 5.0
        out = runner.run(Task("raises", "math:sqrt", args=(-1.0,)))
        assert out.status == "error" and out.message.startswith("ValueError")
    finally:
        runner.close()


@pytest.mark.slow
def test_random_worlds_are_what_they_claim():
    from mtlmilp import solve
    from mtlmilp.campaign.worlds import WorldSpec, build_world
    from mtlmilp.scenarios import parse_scenario

    camp = load_campaign("rhc_random_worlds_100")
    assert camp.job == "rhc" and len(camp.world.seeds) == 100 and len(camp.cases()) == 300
    spec = WorldSpec.from_definition(camp.world.definition(), 0)
    for seed in (1,):
        world = build_world(camp.base_raw, spec, seed, time_limit=30.0)
        again = build_world(camp.base_raw, spec, seed, time_limit=30.0)
        assert again.raw == world.raw  # a pure function of the seed
        sc = parse_scenario(world.raw)
        P = sc.problem
        assert sorted(P.regions) == ["e1", "goal", "o1", "o2"] and len(sc.events) == 1
        lo, hi = sc.workspace
        y0 = P.outputs(P.x0[None, :])[0]
        for name in ("o1", "o2", "goal"):
            b_lo, b_hi = P.regions[name].bounding_box()
            assert np.all(b_lo >= lo - 1e-12) and np.all(b_hi <= hi + 1e-12)
            if name != "goal":
                assert np.max(np.maximum(b_lo - y0, y0 - b_hi)) > P.rho_d  # the start is clear of it
        # the event's box sits on the plan the reference method follows when it appears, ahead of the robot
        ev = sc.events[0]
        known = {k: v for k, v in P.regions.items() if k != "e1"}
        plan = solve(P.with_regions({**known, "e1": sc.placeholders["e1"]}), "auto")
        k_e = ev.step
        inside = [k for k in range(k_e + 1, P.horizon_steps + 1) if ev.polytope.contains(plan.y[k])]
        assert inside and not ev.polytope.contains(plan.y[k_e])
        # a controller that knew the box from the start has a solution (checked with another method)
        # (a verified plan is the proof; the full MILP's optimality proof alone takes ~30 s here)
        clairvoyant = solve(P.with_regions({**known, "e1": ev.polytope}), "full", time_limit=10)
        assert clairvoyant.ok and clairvoyant.x is not None


# --- on a 2-worker LocalCluster ---------------------------------------------------------------------

@pytest.fixture(scope="module")
def cluster():
    with DaskExecutor("local", workers=2, dashboard=False) as ex:
        yield ex


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    folder = tmp_path_factory.mktemp("small")
    return load_campaign(_write(folder, SMALL))


@pytest.fixture(scope="module")
def serial_rows(small, tmp_path_factory):
    out = tmp_path_factory.mktemp("serial")
    with SerialExecutor() as ex:
        run = run_campaign(small, out, executor=ex, summary=False)
    assert run.complete and run.recorded == 20
    return _rows(out / "results.csv")


@pytest.mark.slow
def test_a_campaign_on_the_cluster_matches_the_same_cases_run_serially(cluster, small, serial_rows, tmp_path):
    statuses = {r["status"] for r in serial_rows}
    assert statuses == {"optimal", "infeasible"}  # both kinds of answer are compared
    run = run_campaign(small, tmp_path, executor=cluster)
    rows = _rows(tmp_path / "results.csv")
    _same_results(rows, serial_rows)
    assert len({r["worker"] for r in rows}) == 2  # both workers took cases
    assert run.complete and not run.lost
    text = (tmp_path / "summary.md").read_text()
    assert "| spec.robustness = 1.0, horizon = 10.0 | bnb | 1 | 1 | 100.0 % |" in text
    assert "| spec.robustness = 2.0, horizon = 12.0 | full | 1 | 0 | 0.0 % |" in text
    assert all((tmp_path / f).is_file() for f in ("success_rate.png", "time_per_method.png", "cost_ratio.png"))


@pytest.mark.slow
def test_resume_after_an_interrupt_completes_the_campaign(cluster, small, serial_rows, tmp_path):
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "mtlmilp", "sweep", small.source, "--scheduler", cluster.address,
           "--out", str(out)]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    results = out / "results.csv"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        if results.is_file() and len(results.read_text().splitlines()) >= 1 + 2:
            break
        time.sleep(0.02)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "--resume" in err and "Traceback" not in err
    partial = _rows(results)
    assert 2 <= len(partial) < 20
    done = subprocess.run(cmd + ["--resume"], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert f"{20 - len(partial)} of 20 cases to run ({len(partial)} already in" in done.stderr
    _same_results(_rows(results), serial_rows)


@pytest.mark.slow
def test_a_worker_killed_mid_campaign_loses_no_case_and_counts_none_twice(cluster, small, serial_rows, tmp_path):
    pids = cluster.worker_pids()
    victim = sorted(pids.values())[0]
    seen: list = []

    def kill_after_two(row):
        seen.append(row)
        if len(seen) == 2:  # 18 cases still queued or running, some of them on the victim
            os.kill(victim, signal.SIGKILL)

    run = run_campaign(small, tmp_path, executor=cluster, on_row=kill_after_two, summary=False)
    assert len(seen) == 20
    rows = _rows(tmp_path / "results.csv")
    _same_results(rows, serial_rows)
    assert run.complete and not run.lost
    assert all(r["status"] != "worker_died" for r in rows)
    assert victim not in cluster.worker_pids().values()  # it did die (the nanny started a new one)


@pytest.mark.slow
def test_the_bundled_random_world_campaign_runs_on_the_cluster(cluster, tmp_path):
    import copy
    import tomllib
    from importlib import resources

    data = tomllib.loads(resources.files("mtlmilp.campaign").joinpath("data/rhc_random_worlds.toml").read_text())
    data = copy.deepcopy(data)
    data["random_world"]["seeds"] = [0, 1]
    data["grid"]["method"] = ["bnb"]
    camp = parse_campaign(data, source="rhc_random_worlds (2 seeds)")
    run = run_campaign(camp, tmp_path, executor=cluster)
    rows = _rows(tmp_path / "results.csv")
    assert run.complete and len(rows) == 2
    for r in rows:
        assert r["status"] in ("satisfied", "violated") and r["method_used"] == "bnb"
        assert int(r["steps_planned"]) + int(r["steps_kept"]) + int(r["steps_fallback"]) \
            + int(r["steps_infeasible"]) + int(r["steps_error"]) == 40
        assert (r["success"] == "True") == (float(r["robustness"]) >= 0.05 - 1e-6)
    assert "## Success rate" in (tmp_path / "summary.md").read_text()


def test_bench_scaling_on_the_cluster_solves_like_in_process(cluster):
    from mtlmilp.bench.scaling import make_case, run_scaling

    cases = [make_case(0, 20, 1, "reach"), make_case(0, 20, 2, "eventually")]
    here = run_scaling(cases, ["bnb"], time_limit=30)
    there = run_scaling(cases, ["bnb"], time_limit=30, scheduler=cluster.address)
    assert [r["case"] for r in there] == [c.name for c in cases]
    for a, b in zip(here, there):
        (ra,), (rb,) = a["results"], b["results"]
        assert ra["status"] == rb["status"] == "optimal"
        assert rb["cost"] == pytest.approx(ra["cost"], rel=1e-9) and rb["time"] > 0


@pytest.mark.parametrize("argv, says", [
    (["bench", "scaling", "--scheduler", "nowhere"], "--scheduler 'nowhere'"),
    (["bench", "scaling", "--workers", "2"], "--workers needs --scheduler local"),
    (["bench", "scaling", "--scheduler", "local", "--workers", "0"], "--workers must be at least 1"),
])
def test_bench_scheduler_options_are_checked_first(argv, says, capsys, tmp_path):
    assert main([*argv, "--out", str(tmp_path / "b")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and says in err
