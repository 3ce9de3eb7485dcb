"""What the command line reports: progress for every method, incumbents, a live line on a terminal, quiet
exits on a closed pipe, rounding at the tolerance, --write-model, show, and warnings before a run."""

from __future__ import annotations

import io
import subprocess
import sys

import pytest
from mtlmilp import Polytope, Problem, SpecError, solve
from mtlmilp.cli import EXIT_BROKEN_PIPE, main
from mtlmilp.errors import ScenarioError
from mtlmilp.scenarios import load_scenario
from mtlmilp.systems import double_integrator

from user_scenarios import THERMAL, WAREHOUSE, write_scenario as _write


class _ClosedPipe(io.StringIO):
    def write(self, text):
        raise BrokenPipeError(32, "Broken pipe")


class _Terminal(io.StringIO):
    def isatty(self):
        return True


def test_old_plant_name_is_still_accepted(tmp_path, capsys):
    assert main(["rhc", _write(tmp_path, THERMAL), "--plant", "double_integrator"]) == 0
    assert "plant model" in capsys.readouterr().out


def test_negative_rho_d_is_rejected_everywhere(tmp_path, capsys):
    robot = double_integrator(2, dt=0.5, position_bounds=(0, 10), velocity_bounds=(-1, 1), input_bounds=(-1, 1))
    goal = {"goal": Polytope.box([7, 7], [8, 8])}
    with pytest.raises(SpecError, match=r"rho_d must be >= 0, got -1.*violates the formula"):
        Problem.create(robot, [1, 1, 0, 0], "F[0,5] goal", goal, rho_d=-1)
    path = _write(tmp_path, WAREHOUSE, robustness="robustness = -1")
    with pytest.raises(ScenarioError, match=r"spec\.robustness: the required robustness rho_d must be >= 0"):
        load_scenario(path)
    assert main(["solve", path]) == 2
    assert capsys.readouterr().err.count("\n") == 1  # one line, no traceback


def test_a_closed_pipe_exits_quietly_in_process(monkeypatch, capsys):
    import os

    saved = os.dup(1)  # _closed_pipe points fd 1 at /dev/null: give it back afterwards
    try:
        monkeypatch.setattr(sys, "stdout", _ClosedPipe())
        assert main(["solve", "phi1", "--json", "-"]) == EXIT_BROKEN_PIPE
    finally:
        os.dup2(saved, 1)
        os.close(saved)
    assert capsys.readouterr().err.count("error") == 0


@pytest.mark.slow  # two interpreters per reader
@pytest.mark.parametrize("reader", ["true", "head -3"])
def test_a_closed_pipe_exits_quietly_from_a_shell(reader):
    run = subprocess.run(["bash", "-c", f"{sys.executable} -m mtlmilp solve phi1 --json - 2>/dev/null | {reader} "
                          f">/dev/null; echo ${{PIPESTATUS[0]}}; {sys.executable} -m mtlmilp solve phi1 --json - "
                          f"| {reader} >/dev/null"], capture_output=True, text=True, timeout=120)
    assert run.stdout.strip() in ("0", str(EXIT_BROKEN_PIPE))  # 0 when the reader was still there
    assert "Broken pipe" not in run.stderr and "error" not in run.stderr


def test_robustness_at_the_tolerance_is_shown_rounded(tmp_path, capsys):
    assert main(["solve", _write(tmp_path, THERMAL)]) == 0
    out = capsys.readouterr().out
    assert "robustness = 0.1 (required rho_d = 0.1" in out


@pytest.mark.parametrize("method", ["bnb", "full", "critical"])
def test_every_method_reports_progress(method):
    events = []
    res = solve(load_scenario("phi2").problem, method, progress=events.append)
    assert res.ok and events
    kinds = {e.event for e in events}
    assert kinds <= {"incumbent", "tick", "iteration"}
    assert all(e.method == method for e in events)
    assert [e.elapsed_s for e in events] == sorted(e.elapsed_s for e in events)
    if method == "critical":
        assert [e.nodes for e in events if e.event == "iteration"] == list(range(1, len(res.iterations) + 1))
        return
    incumbents = [e.incumbent for e in events if e.event == "incumbent"]
    assert incumbents and incumbents == sorted(incumbents, reverse=True)  # each one better
    assert incumbents[-1] == pytest.approx(res.cost, abs=1e-6)  # the last is the optimum
    for e in events:
        if e.bound is not None and e.incumbent is not None:
            assert e.bound <= e.incumbent + 1e-6 and e.bound <= res.cost + 1e-6  # a true lower bound


def test_gurobi_reports_incumbents():
    pytest.importorskip("gurobipy")
    events = []
    res = solve(load_scenario("phi1").problem, "full", solver="gurobi", progress=events.append)
    assert res.ok
    incumbents = [e.incumbent for e in events if e.event == "incumbent"]
    assert incumbents and incumbents[-1] == pytest.approx(res.cost, abs=1e-5)


def test_verbose_logs_incumbents_and_a_terminal_gets_a_live_line(monkeypatch, capsys):
    assert main(["solve", "phi2", "--verbose"]) == 0
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if "bnb incumbent: cost" in line]
    assert len(lines) >= 2 and "cost 8.71111" in lines[-1]
    terminal = _Terminal()
    monkeypatch.setattr(sys, "stderr", terminal)
    assert main(["solve", "phi2", "--method", "full"]) == 0
    text = terminal.getvalue()
    assert "\rphi2: full: " in text and " nodes, incumbent " in text and ", bound " in text and ", gap " in text
    assert text.endswith("\r")  # the live line is wiped before the summary


def test_bench_scaling_bar_shows_the_running_solve(monkeypatch):
    from mtlmilp.bench import scaling
    from mtlmilp.bench.runner import Progress as Bar

    case = scaling.make_case(0, 20, 2, "reach")
    terminal = _Terminal()
    bar = Bar(1, "scaling", stream=terminal)
    scaling.run_scaling([case], ["bnb"], time_limit=20, progress=lambda row: bar.advance(row["case"]),
                        solve_progress=lambda c, label, p: bar.show(scaling._solve_line(c, label, p)))
    assert f"{case.name} bnb: " in terminal.getvalue() and " nodes, incumbent " in terminal.getvalue()


@pytest.mark.parametrize("suffix", [".mps", ".lp"])
def test_write_model_gives_the_full_milp_for_another_solver(tmp_path, suffix, capsys):
    import highspy

    path = tmp_path / f"phi1{suffix}"
    assert main(["solve", "phi1", "--write-model", str(path)]) == 0
    assert "wrote the full MILP" in capsys.readouterr().err
    h = highspy.Highs()
    h.setOptionValue("output_flag", False)
    assert h.readModel(str(path)) == highspy.HighsStatus.kOk
    h.run()
    # read back by HiGHS itself, the file solves to the optimum of phi1 (Table 1: 7.3559)
    assert h.getInfo().objective_function_value == pytest.approx(7.355897435897, abs=1e-5)
    names = [h.getColName(j)[1] for j in range(3)]
    assert all(n and not n.startswith("c_") for n in names)  # named after the model's blocks


def test_write_model_refuses_an_unknown_format_before_solving(tmp_path, capsys):
    assert main(["solve", "phi1", "--write-model", str(tmp_path / "m.txt")]) == 2
    err = capsys.readouterr().err
    assert "--write-model" in err and ".mps" in err and "phi1: " not in err


def test_show_prints_a_bundled_scenario_to_start_from(tmp_path, capsys):
    from mtlmilp.scenarios.loader import _bundled_dir

    assert main(["show", "phi1"]) == 0
    text = capsys.readouterr().out
    assert text == _bundled_dir().joinpath("phi1.toml").read_text()
    mine = tmp_path / "mine.toml"
    mine.write_text(text)
    assert load_scenario(str(mine)).problem.horizon_steps == 20
    assert main(["show"]) == 0 and "phi1" in capsys.readouterr().out.split()
    assert main(["show", "phi9"]) == 2
    err = capsys.readouterr().err
    assert "no bundled scenario is called 'phi9'; bundled: " in err and "infeasible, " in err


def test_unicycle_warns_before_a_run_that_will_saturate(monkeypatch, capsys):
    import warnings

    from mtlmilp.control import controller_for_scenario

    with pytest.warns(UserWarning, match=r"up to 2 m/s per axis, the m3pi's wheels at most 0.5 m/s"):
        controller_for_scenario(load_scenario("phi1"), plant="unicycle")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the m3pi's own scenarios fit its wheels: no warning
        assert controller_for_scenario(load_scenario("m3pi_static"), plant="unicycle").warnings == []
    from mtlmilp.control.rhc import RecedingHorizonController

    def not_run(self):  # the warning comes before the run: stop there
        raise KeyboardInterrupt

    monkeypatch.setattr(RecedingHorizonController, "run", not_run)
    assert main(["rhc", "phi1", "--plant", "unicycle"]) == 130
    err = capsys.readouterr().err.splitlines()
    assert err[0].startswith("mtlmilp: warning: the model allows speeds up to 2 m/s") and len(err) == 2
