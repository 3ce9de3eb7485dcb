"""Issue 13: what a new user ran into, each reproducer as a regression test.

The user's own scenarios (a thermal zone, a warehouse robot, a 3-D quadrotor) are written
here as TOML, as they would write them.
"""

from __future__ import annotations

import io
import subprocess
import sys

import matplotlib
import numpy as np
import pytest

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from mtlmilp import Polytope, Problem, SpecError, solve  # noqa: E402
from mtlmilp.cli import EXIT_BROKEN_PIPE, main  # noqa: E402
from mtlmilp.errors import ScenarioError  # noqa: E402
from mtlmilp.scenarios import list_scenarios, load_scenario  # noqa: E402
from mtlmilp.solvers.diagnose import explain_infeasible, reachable_output_box  # noqa: E402
from mtlmilp.systems import double_integrator  # noqa: E402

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


def _write(tmp_path, text, name="s.toml", **replace):
    for old, new in replace.items():
        text = "\n".join(new if line.startswith(old) else line for line in text.splitlines())
    path = tmp_path / name
    path.write_text(text)
    return str(path)


# --- 1. rhc --plot / --animate on a one-output system; the plant's name -------------------------------


@pytest.mark.slow  # 25 GIF frames
def test_rhc_plot_and_animation_of_a_one_output_system(tmp_path, capsys):
    from PIL import Image

    scenario = _write(tmp_path, THERMAL)
    png, gif = tmp_path / "t.png", tmp_path / "t.gif"
    assert main(["rhc", scenario, "--plot", str(png), "--animate", str(gif)]) == 0
    out = capsys.readouterr().out
    assert "plant model" in out and "double_integrator" not in out
    with Image.open(gif) as im:
        assert im.n_frames == 24 + 1  # one frame per step and the final one
    assert png.stat().st_size > 0


def test_old_plant_name_is_still_accepted(tmp_path, capsys):
    assert main(["rhc", _write(tmp_path, THERMAL), "--plant", "double_integrator"]) == 0
    assert "plant model" in capsys.readouterr().out


# --- 3. a negative rho_d -----------------------------------------------------------------------------------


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


# --- 4 and 11. infeasible answers name their cause -------------------------------------------------------


@pytest.mark.parametrize("method", ["bnb", "full", "critical"])
def test_a_rho_d_that_empties_a_region_names_it_and_the_largest_rho_d(tmp_path, method):
    sc = load_scenario(_write(tmp_path, WAREHOUSE, robustness="robustness = 0.6"))
    res = solve(sc.problem, method)
    assert res.status.value == "infeasible"
    assert "region 'pickup' is empty once shrunk by rho_d = 0.6" in res.message
    assert "the largest rho_d it allows is 0.5" in res.message


def test_x0_inside_a_shelf_is_named(tmp_path):
    sc = load_scenario(_write(tmp_path, WAREHOUSE, x0="x0 = [4.0, 1.0, 0.0, 0.0]"))
    res = solve(sc.problem)
    assert res.status.value == "infeasible"
    assert "'G !shelf' cannot be met: at t = 0 the output (4, 1) is inside region 'shelf'" in res.message


def test_a_deadline_shorter_than_the_travel_time_is_named(tmp_path):
    sc = load_scenario(_write(tmp_path, WAREHOUSE, formula='formula = "F[0,3] pickup"'))
    res = solve(sc.problem)
    assert res.status.value == "infeasible"
    assert "'F[0,3] pickup' cannot be met: the outputs cannot be in region 'pickup'" in res.message
    assert "between t = 0 s and 3 s" in res.message
    # the stated bound is a true lower bound of the travel time: 7.1 - 1 = 6.1 m at <= 1 m/s needs > 6 s
    cause = explain_infeasible(sc.problem)
    assert cause is not None and cause.atom == "pickup"


def test_a_linear_atom_false_at_step_0_is_named():
    robot = double_integrator(1, dt=0.5, position_bounds=(0, 10), velocity_bounds=(-1, 1), input_bounds=(-1, 1))
    problem = Problem.create(robot, [2.0, 0.0], "x >= 3 & F[0,2] x >= 5", {}, rho_d=0.0)
    cause = explain_infeasible(problem)
    assert cause is not None and cause.part == "x >= 3" and "at t = 0 the output (2)" in cause.reason
    assert solve(problem).status.value == "infeasible"


def test_the_diagnosis_never_claims_a_cause_for_a_feasible_problem():
    """Every bundled scenario that has a solution: no 'proof' of infeasibility (the checks are sound)."""
    for name in list_scenarios():
        if name == "infeasible":
            continue
        sc = load_scenario(name)
        assert explain_infeasible(sc.problem) is None, name


def test_reachable_box_contains_simulated_trajectories():
    """An independent check of the interval bound: random admissible inputs stay inside it."""
    rng = np.random.default_rng(3)
    sc = load_scenario("phi2")
    P = sc.problem
    lo, hi = reachable_output_box(P)
    sysm = P.system
    for _ in range(30):
        u = rng.uniform(sysm.input_lower, sysm.input_upper, size=(P.horizon_steps, sysm.n_inputs))
        x = sysm.simulate(P.x0, u)
        inside = np.all((x >= sysm.state_lower - 1e-9) & (x <= sysm.state_upper + 1e-9), axis=1)
        k_end = int(np.argmin(inside)) if not inside.all() else len(x)  # up to the first state-bound violation
        y = P.outputs(x)[:k_end]
        assert np.all(y >= lo[:k_end] - 1e-9) and np.all(y <= hi[:k_end] + 1e-9)


# --- 5. plots show what the outputs are --------------------------------------------------------------------


def test_one_output_is_plotted_against_time_with_its_thresholds(tmp_path):
    from mtlmilp.plotting import plot_layout, plot_scenario

    sc = load_scenario(_write(tmp_path, THERMAL))
    res = solve(sc.problem)
    fig, ax = plt.subplots()
    try:
        drawn = plot_scenario(res, sc.problem, ax=ax)
        assert plot_layout(sc.problem) == "time" and drawn.specs == (("t", 0),)
        levels = sorted({round(float(seg[0][1]), 6) for art in drawn.artists if hasattr(art, "get_segments")
                         for seg in art.get_segments()})
        # each threshold, and the one tightened by rho_d = 0.1, drawn where the formula reads it
        assert {15.0, 15.1, 21.0, 21.1, 23.9, 24.0} <= set(levels)
        assert ax.get_xlabel() == "t [s]" and ax.get_ylabel() == "T"
    finally:
        plt.close(fig)


def test_three_outputs_are_plotted_as_projections_with_the_regions(tmp_path):
    from matplotlib.patches import Polygon

    from mtlmilp.plotting import plot_scenario

    sc = load_scenario(_write(tmp_path, QUADROTOR))
    res = solve(sc.problem)
    assert res.ok
    fig, ax = plt.subplots()
    try:
        drawn = plot_scenario(res, sc.problem, ax=ax)
        assert drawn.layout == "space" and drawn.specs == ((0, 1), (0, 2), (1, 2))
        for axk, (a, b) in zip(drawn.axes, drawn.specs):
            assert (axk.get_xlabel(), axk.get_ylabel()) == ("xyz"[a], "xyz"[b])
            filled = [p for p in axk.patches if isinstance(p, Polygon) and p.get_fill()]
            assert len(filled) == 2  # tower and pad, projected
        # the tower's x-z projection is its box [4, 6] x [0, 4]
        tower = next(p for p in drawn.axes[1].patches if p.get_label() == "tower")
        xy = tower.get_xy()
        assert np.allclose([xy[:, 0].min(), xy[:, 0].max(), xy[:, 1].min(), xy[:, 1].max()], [4, 6, 0, 4])
    finally:
        plt.close(fig)


def test_positional_two_output_plots_are_unchanged():
    from mtlmilp.plotting import plot_scenario

    sc = load_scenario("phi2")
    fig, ax = plt.subplots()
    try:
        drawn = plot_scenario(None, sc.problem, ax=ax, workspace=sc.workspace)
        assert drawn.layout == "plane" and drawn.axes == (ax,)
        assert (ax.get_xlabel(), ax.get_ylabel()) == ("x", "y")
    finally:
        plt.close(fig)


# --- 6. the RHC legend is outside the map, plan labels do not overprint ----------------------------------


def test_rhc_legend_is_outside_the_axes_and_plan_labels_keep_apart():
    from mtlmilp.control import controller_for_scenario
    from mtlmilp.plotting.animation import LABEL_SPACING, _frame, plot_rhc

    sc = load_scenario("m3pi_dynamic")
    result = controller_for_scenario(sc, reuse=False).run()  # re-plan every step: many plans, many labels
    fig, ax = plt.subplots(figsize=(7, 5.5))
    try:
        drawn = plot_rhc(result, sc, ax=ax)
        fig.canvas.draw()
        legend = ax.get_legend().get_window_extent()
        assert legend.x0 >= ax.get_window_extent().x1  # to the right of the map, not on it
        labels = [a for a in drawn.artists if hasattr(a, "get_text") and a.get_text().startswith("plan @")]
        assert 2 <= len(labels) < len(result.steps)  # some written, the crowded ones left out
        pos = np.array([ax.transAxes.inverted().transform(ax.transData.transform(a.xy)) for a in labels])
        gaps = [np.max(np.abs(p - q)) for i, p in enumerate(pos) for q in pos[:i]]
        assert min(gaps) >= LABEL_SPACING
        for axes in [(ax,)]:
            _frame(axes, ((0, 1),), result, sc, 16)
            fig.canvas.draw()
            assert ax.get_legend().get_window_extent().x0 >= ax.get_window_extent().x1
    finally:
        plt.close(fig)


# --- 9. a closed pipe ----------------------------------------------------------------------------------------


class _ClosedPipe(io.StringIO):
    def write(self, text):
        raise BrokenPipeError(32, "Broken pipe")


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


# --- 10c. robustness shown rounded ------------------------------------------------------------------------


def test_robustness_at_the_tolerance_is_shown_rounded(tmp_path, capsys):
    assert main(["solve", _write(tmp_path, THERMAL)]) == 0
    out = capsys.readouterr().out
    assert "robustness = 0.1 (required rho_d = 0.1" in out


# --- 7. long solves are not silent --------------------------------------------------------------------------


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


class _Terminal(io.StringIO):
    def isatty(self):
        return True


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


# --- features: --write-model, show --------------------------------------------------------------------------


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


# --- README gaps: the examples of defining a system and of the receding-horizon API run: since issue 26
# they live in docs/guide/ and tests/conventions/test_doc_examples.py runs them ---------------------------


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


def test_otherwise_the_part_of_the_formula_that_cannot_be_met_is_named(tmp_path, capsys):
    """No cheap cause: the CLI solves parts of the formula (exact method) and names the pair that conflicts."""
    from mtlmilp.solvers.diagnose import conflicting_parts

    path = _write(tmp_path, WAREHOUSE, formula='formula = "G !shelf & G[9,10] pickup & G[0,10] (x >= 0)"')
    sc = load_scenario(path)
    assert explain_infeasible(sc.problem) is None  # nothing cheap proves it
    assert main(["solve", path]) == 3
    out = capsys.readouterr().out
    assert "'G !shelf' and 'G[9,10] pickup' cannot both be met (each can on its own)" in out
    # each part alone is feasible, as the message says (checked independently of the search)
    for part in ("G !shelf", "G[9,10] pickup"):
        alone = Problem.create(sc.problem.system, sc.problem.x0, part, sc.problem.regions, rho_d=0.1, horizon=10)
        assert solve(alone, "full").ok
    assert conflicting_parts(load_scenario("phi1").problem) is None  # feasible: no conflict to name


def test_outputs_that_are_not_positions_get_one_time_panel_each(tmp_path):
    from mtlmilp.plotting import plot_scenario

    zone = """
name = "zone2"
dt = 0.5
[system]
kind = "linear"
A = [[0.9, 0.05], [0.05, 0.9]]
B = [[0.5, 0.0], [0.0, 0.5]]
x0 = [16.0, 40.0]
state_lower = [0.0, 0.0]
state_upper = [40.0, 100.0]
input_lower = [0.0, -5.0]
input_upper = [5.0, 5.0]
output_names = ["T", "H"]
[spec]
formula = "G[3,5] (T >= 20 & T <= 24) & F[0,5] (H <= 30)"
robustness = 0.1
horizon = 5.0
"""
    sc = load_scenario(_write(tmp_path, zone))
    res = solve(sc.problem)
    fig, ax = plt.subplots()
    try:
        drawn = plot_scenario(res, sc.problem, ax=ax)
        assert drawn.layout == "time" and drawn.specs == (("t", 0), ("t", 1))  # not a T-H phase plot
        assert [a.get_ylabel() for a in drawn.axes] == ["T", "H"]
        stars = [sum(1 for line in a.lines if line.get_marker() == "*") for a in drawn.axes]
        assert res.critical.atom == "T >= 20" and stars == [1, 0]  # marked where its output is
    finally:
        plt.close(fig)
