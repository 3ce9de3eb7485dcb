"""`mtlmilp bench` and `mtlmilp demo`: deterministic case lists, option handling, written files."""

from __future__ import annotations

import csv
import io

import numpy as np
import pytest

from mtlmilp.bench import runner, scaling
from mtlmilp.bench.methods import time_limited
from mtlmilp.bench.runner import BenchOptions, MethodSpec, Progress, fmt_time, method_specs
from mtlmilp.bench.stlpy_suite import agreement
from mtlmilp.cli import main


def _same_problem(p, q) -> bool:
    return (p.formula == q.formula and p.horizon_steps == q.horizon_steps and np.array_equal(p.x0, q.x0)
            and p.regions.keys() == q.regions.keys()
            and all(np.array_equal(p.regions[k].A, q.regions[k].A) and np.array_equal(p.regions[k].b, q.regions[k].b)
                    for k in p.regions))


# --- each suite's case list is deterministic ------------------------------------

def test_table1_cases_are_deterministic():
    from mtlmilp.bench.table1 import paper_problem

    for spec in ("phi1", "phi2"):
        assert _same_problem(paper_problem(spec), paper_problem(spec))


@pytest.mark.parametrize("quick", [True, False])
def test_scaling_case_list_is_deterministic_and_covers_the_sweeps(quick):
    a, b = scaling.scaling_case_list(quick), scaling.scaling_case_list(quick)
    assert [c.name for c in a] == [c.name for c in b]
    assert all(_same_problem(x.problem, y.problem) for x, y in zip(a, b))
    grid = scaling.SCALING_QUICK if quick else scaling.SCALING_FULL
    Ns = {c.N for c in a if c.n_obstacles == grid["N_obstacles"]}
    obstacles = {c.n_obstacles for c in a if c.N == grid["obstacles_N"]}
    assert set(grid["Ns"]) <= Ns and set(grid["obstacles"]) <= obstacles
    assert len({c.name for c in a}) == len(a)  # the overlap of the two sweeps is not run twice
    if not quick:
        assert min(Ns) == 20 and max(Ns) == 160 and min(obstacles) == 1 and max(obstacles) == 16
    # another seed gives another field (the cases depend on the seed, not on hidden state)
    other = scaling.scaling_case_list(quick, seed=1)
    assert any(not _same_problem(x.problem, y.problem) for x, y in zip(a, other))


# --- options ------------------------------------------------------------------

def test_method_specs_combine_methods_and_solvers():
    specs = method_specs(["bnb", "full", "full-rob"], ["highs", "gurobi"])
    assert [s.label for s in specs] == ["bnb", "full", "full-gurobi", "full-rob", "full-rob-gurobi"]
    assert specs[0] == MethodSpec("bnb", "bnb", "boolean", "highs")
    assert specs[3].encoding == "robustness"
    # bnb drives a live HiGHS LP: asked only for gurobi, it still runs on HiGHS
    assert method_specs(["bnb"], ["gurobi"]) == [MethodSpec("bnb", "bnb", "boolean", "highs")]
    with pytest.raises(ValueError, match="unknown method 'nope'"):
        method_specs(["nope"])
    with pytest.raises(ValueError, match="unknown solver 'cplex'"):
        method_specs(["full"], ["cplex"])


def test_time_limit_is_reported_as_such():
    assert fmt_time(1.23456, 0.01) == "1.235 ± 0.010"
    assert fmt_time(59.9, 0.0, limited=True, limit=60) == ">60 (limit)"
    assert fmt_time(None) == "—"
    assert time_limited("time_limit", 3.0, 60)
    assert time_limited("feasible", 58.0, 60) and not time_limited("feasible", 2.0, 60)
    assert not time_limited("optimal", 60.0, 60)


def test_agreement_verdicts():
    def r(status, cost=None, limited=False):
        return {"status": status, "cost": cost, "time_limited": limited}

    assert agreement({"bnb": r("optimal", 1.0), "full": r("optimal", 1.0 + 1e-9)}) == "same cost"
    assert agreement({"bnb": r("optimal", 1.0), "full": r("optimal", 1.1)}).startswith("DIFFERENT")
    assert agreement({"bnb": r("time_limit", None, True), "full": r("feasible", 2.0, True)}) == "all hit the time limit"
    assert agreement({"bnb": r("infeasible"), "full": r("infeasible")}) == "all infeasible"
    assert agreement({"bnb": r("optimal", 1.0), "full": r("time_limit", None, True)}) == "bnb optimal/full time_limit"


def test_progress_bar_only_on_a_terminal():
    class Tty(io.StringIO):
        def isatty(self):
            return True

    tty, pipe = Tty(), io.StringIO()
    for stream in (tty, pipe):
        bar = Progress(4, "suite", stream)
        bar.advance("case a")
        bar.advance("case b")
        bar.close()
    assert "suite [" in tty.getvalue() and "2/4" in tty.getvalue() and "case b" in tty.getvalue()
    assert pipe.getvalue() == ""


def test_write_csv_unions_the_keys(tmp_path):
    path = runner.write_csv([{"a": 1, "b": [1, 2]}, {"a": 2, "c": None}], tmp_path / "t.csv")
    rows = list(csv.DictReader(open(path)))
    assert rows == [{"a": "1", "b": "1/2", "c": ""}, {"a": "2", "b": "", "c": ""}]


@pytest.mark.parametrize("argv, message", [
    (["bench", "table1", "--methods", "nope"], "unknown method 'nope'"),
    (["bench", "table1", "--repeats", "0"], "--repeats must be at least 1"),
    (["bench", "stlpy", "--time-limit", "0"], "--time-limit must be positive"),
    (["bench", "nosuch"], "invalid choice"),
])
def test_bench_bad_options_exit_2_with_one_line(argv, message, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1


# --- suites write their files ---------------------------------------------------

@pytest.mark.slow
def test_bench_table1_quick_writes_markdown_and_csv(tmp_path, capsys):
    out = tmp_path / "bench"
    assert main(["bench", "table1", "--repeats", "1", "--quick", "--methods", "bnb,full", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    md = (out / "table1.md").read_text()
    assert md.strip() in printed  # the table is printed as written
    assert "| MTL spec | method |" in md and "RHC time (s)" in md and "Machine:" in md
    rows = list(csv.DictReader(open(out / "table1.csv")))
    assert [(r["spec"], r["label"]) for r in rows] == [("phi1", "bnb"), ("phi1", "full"), ("phi2", "bnb"),
                                                       ("phi2", "full")]
    assert all(r["status"] == "optimal" for r in rows)
    for spec in ("phi1", "phi2"):  # both exact methods reach the same optimum
        costs = [float(r["cost"]) for r in rows if r["spec"] == spec]
        assert max(costs) - min(costs) < 1e-6
        assert f"{spec}: J* = " in md
    assert all(float(r["rhc_mean"]) > 0 for r in rows)


@pytest.mark.slow
def test_scaling_suite_writes_table_csv_and_both_plots(tmp_path, monkeypatch, capsys):
    # one tiny case per sweep keeps this fast; the real grids are checked above
    monkeypatch.setattr(scaling, "SCALING_QUICK", {"Ns": (20,), "N_obstacles": 1, "obstacles": (1, 2),
                                                  "obstacles_N": 20})
    opts = BenchOptions(out=tmp_path, quick=True, methods=("bnb", "full"), time_limit=20)
    result, paths = runner.run_suite("scaling", opts, stream=io.StringIO())
    names = {p.name for p in paths}
    assert names == {"scaling.md", "scaling.csv", "scaling_time_vs_N.png", "scaling_time_vs_obstacles.png"}
    assert all(p.stat().st_size > 0 for p in paths)
    assert {r["case"] for r in result.rows} == {"reach-N20-obs1-s0", "eventually-N20-obs1-s0",
                                                "reach-N20-obs2-s0", "eventually-N20-obs2-s0"}
    assert {r["method"] for r in result.rows} == {"bnb", "full"}
    assert any("same cost" in n for n in result.notes)


def test_stlpy_suite_small_horizon_writes_files(tmp_path, monkeypatch):
    from mtlmilp.bench import stlpy_suite

    monkeypatch.setattr(stlpy_suite, "SCENARIOS", ("stlpy_reach_avoid",))
    opts = BenchOptions(out=tmp_path, methods=("bnb", "full"), time_limit=20, horizon=10)
    result, paths = runner.run_suite("stlpy", opts, stream=io.StringIO())
    assert {p.name for p in paths} == {"stlpy.md", "stlpy.csv", "stlpy_trajectories.png"}
    assert [r["agreement"] for r in result.rows] == ["same cost", "same cost"]


# --- demo (its pieces: the receding-horizon run alone takes ~15 s) ----------------

def test_demo_open_loop_piece_writes_a_verified_plot(tmp_path):
    from mtlmilp.cli.demo import default_method, solve_open_loop

    result, path = solve_open_loop("phi1", default_method(), tmp_path)
    assert result.ok and result.robustness >= 0.5 - 1e-6
    assert path == tmp_path / "phi1.png" and path.stat().st_size > 10_000


def test_demo_exit_code_follows_verification(tmp_path, monkeypatch, capsys):
    from types import SimpleNamespace

    from mtlmilp.cli import demo

    def fake_open_loop(name, method, out):
        path = out / f"{name}.png"
        path.write_bytes(b"png")
        return SimpleNamespace(ok=True, status="optimal", cost=1.0, robustness=0.5, rho_d=0.5, message=""), path

    def fake_rhc(ok):
        def run(name, method, out):
            steps = (SimpleNamespace(status="planned"),)
            return SimpleNamespace(ok=ok, status="satisfied" if ok else "violated", robustness=0.05, rho_d=0.05,
                                   robustness_continuous=0.055, steps=steps), [out / f"{name}.png", out / f"{name}.gif"]
        return run

    monkeypatch.setattr(demo, "solve_open_loop", fake_open_loop)
    monkeypatch.setattr(demo, "run_receding_horizon", fake_rhc(True))
    assert main(["demo", "--out", str(tmp_path / "d")]) == 0
    out = capsys.readouterr().out
    assert "demo verified" in out and out.count("\n") == len(demo.OPEN_LOOP) + 2 + 1
    monkeypatch.setattr(demo, "run_receding_horizon", fake_rhc(False))
    assert main(["demo", "--out", str(tmp_path / "d")]) == 5
    assert "demo FAILED" in capsys.readouterr().out


# --- multiagent (issue 16) -------------------------------------------------------

def test_multiagent_cases_are_seeded_and_interacting():
    from mtlmilp.bench.multiagent import FAMILIES, conflicts, make_case

    for family in FAMILIES:
        for n in (2, 8):
            a, b = make_case(family, n, 40), make_case(family, n, 40)
            assert np.array_equal(a.starts, b.starts) and np.array_equal(a.goals, b.goals)
            assert _same_problem(a.problem, b.problem)
            assert a.conflicts >= 1, (family, n)  # straight paths would meet: the agents have to make room
            assert len(a.problem.team.pairs) == n * (n - 1) // 2
            d = a.separation  # the start is feasible and the goals can all be held
            gaps = np.abs(a.starts[:, None] - a.starts[None]).max(axis=2)[np.triu_indices(n, 1)]
            assert 0 < d <= 1.0 and gaps.min() > d
    assert conflicts(np.array([[0.0, 0.0], [4.0, 0.0]]), np.array([[4.0, 0.0], [0.0, 0.0]]), 1.0) == 1
    assert conflicts(np.array([[0.0, 0.0], [0.0, 4.0]]), np.array([[4.0, 0.0], [4.0, 4.0]]), 1.0) == 0


@pytest.mark.parametrize("family, N", [("crossing", 12), ("doorway", 14), ("random", 14)])
def test_multiagent_bnb_and_full_agree_and_the_separation_is_rechecked(family, N):
    from mtlmilp.bench.multiagent import agree, make_case, min_separation, run_alone, run_one

    case = make_case(family, 2, N)
    results = {label: run_one(case, label, 60.0) for label in ("bnb", "full")}
    assert agree(results) == "yes (full)", results
    for r in results.values():
        assert r["verified"] is True and r["separation_ok"] is True
        assert r["min_separation"] >= case.separation - 1e-6
    # the independent check is not vacuous: the same agents without the separation come closer
    from mtlmilp import solve

    free = solve(make_case(family, 2, N, separation=False).problem, "bnb")
    assert free.ok and min_separation(case, free.y) < case.separation - 1e-3
    assert free.cost < results["bnb"]["cost"] - 1e-6  # keeping apart costs something
    assert run_alone(case, 60.0)["cost"] == pytest.approx(free.cost, rel=1e-6)  # the agents one by one


def test_multiagent_suite_writes_its_table(tmp_path, monkeypatch):
    from mtlmilp.bench import multiagent

    monkeypatch.setattr(multiagent, "MULTIAGENT_QUICK", {"agents": (2,), "Ns": (16,)})
    monkeypatch.setattr(multiagent, "FAMILIES", ("crossing",))
    opts = BenchOptions(out=tmp_path, quick=True, methods=("bnb", "full"), time_limit=30)
    result, paths = runner.run_suite("multiagent", opts, stream=io.StringIO())
    assert {p.name for p in paths} == {"multiagent.md", "multiagent.csv"}
    md = (tmp_path / "multiagent.md").read_text()
    assert "| crossing-n2-N16-s0 | 2 | 16 |" in md and "| yes (full) |" in md
    assert {r["method"] for r in result.rows} == {"bnb", "full", "bnb-alone"}
    assert any("agree on every case" in n for n in result.notes)
    assert any("held at every sample" in n for n in result.notes)


def test_bench_multiagent_refuses_a_scheduler(capsys):
    assert main(["bench", "multiagent", "--scheduler", "serial"]) == 2
    err = capsys.readouterr().err
    assert "--scheduler applies to" in err and err.count("\n") == 1
