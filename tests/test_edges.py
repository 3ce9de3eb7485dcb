"""Numbers at the edges (issue 14 items 5-8): lengths of 1e9 and 1e-6, extreme coefficients and bounds,
validation holes, and Ctrl-C.  The reproducers of the issue are regression tests here; every optimum is
compared with the one of the same problem at ordinary scale (phi1: 7.3558974359, the known optimum)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
import tomllib
from importlib import resources

import numpy as np
import pytest

from mtlmilp import Polytope, Problem, RegionError, SpecError, Status, parse, solve
from mtlmilp.cli import main
from mtlmilp.scenarios.loader import parse_scenario

PHI1_OPTIMUM = 7.355897435897431


def _phi1():
    return tomllib.loads(resources.files("mtlmilp.scenarios").joinpath("data/phi1.toml").read_text())


def _phi1_scaled(s):
    """phi1 with every length (positions, velocities, inputs, regions, rho_d) multiplied by ``s``."""
    d = _phi1()
    sy = d["system"]
    for k in ("x0", "state_lower", "state_upper", "input_lower", "input_upper"):
        sy[k] = [v * s for v in sy[k]]
    d["regions"]["unsafe"]["box"] = [[a * s, b * s] for a, b in d["regions"]["unsafe"]["box"]]
    d["regions"]["goal"]["b"] = [v * s for v in d["regions"]["goal"]["b"]]
    d["spec"]["robustness"] *= s
    d["workspace"]["box"] = [[a * s, b * s] for a, b in d["workspace"]["box"]]
    return parse_scenario(d).problem


METHODS = [("full", "boolean"), ("full", "robustness"), ("critical", "boolean"), ("bnb", "boolean")]


# --- item 5: big-M numerics ---------------------------------------------------------------------------

@pytest.mark.slow
@pytest.mark.parametrize("method,encoding", METHODS)
@pytest.mark.parametrize("s", [1e9, 1e-6])
def test_phi1_scaled_has_the_scaled_optimum(method, encoding, s):
    """Before: 1e9 -> robustness encoding 7.83e9 'optimal', critical 7.51e9; 1e-6 -> 'infeasible' (full,
    critical) and bnb 'optimal' with robustness 6.6e-8 < rho_d = 5e-7."""
    p = _phi1_scaled(s)
    assert p.length_scale != 1.0
    r = solve(p, method, encoding=encoding)
    assert r.status is Status.OPTIMAL, r.message
    assert r.cost == pytest.approx(PHI1_OPTIMUM * s, rel=1e-6)
    assert r.robustness >= p.rho_d - 1e-6 * p.rho_d        # checked in the user's units
    assert "lengths divided by 2^" in r.message


def test_scaling_is_exact_and_ordinary_problems_are_left_alone():
    from mtlmilp.scenarios import list_scenarios, load_scenario
    from mtlmilp.solvers.scaling import scaled_problem

    for name in list_scenarios():
        assert load_scenario(name).problem.length_scale == 1.0, name
    p = _phi1_scaled(1e9)
    s = p.length_scale
    q = scaled_problem(p, s)
    x = np.linspace(0, 1, p.horizon_steps + 1)[:, None] * p.x0[None, :] + p.x0
    # robustness of any trajectory divides by s exactly (powers of two)
    assert q.monitor().evaluate(q.outputs(x / s)).value * s == p.monitor().evaluate(p.outputs(x)).value
    assert p.robustness_tolerance == pytest.approx(1e-6 * s)


def test_extreme_coefficients_are_normalised():
    """phi1's obstacle as linear atoms with coefficients of 1e9 (before: the robustness encoding said
    'infeasible'); its optimum is the one with unit coefficients."""
    d = _phi1()
    k = 1e9
    d["spec"]["formula"] = (f"G ({k:g}*x <= {3.5 * k:g} | {k:g}*x >= {5.5 * k:g} | {0.8 * k:g}*y <= {1.6 * k:g} | "
                            f"{0.8 * k:g}*y >= {5.2 * k:g}) & G[8.5,10] goal")
    p = parse_scenario(d).problem
    ref = solve(p, "bnb")
    assert ref.status is Status.OPTIMAL
    r = solve(p, "full", encoding="robustness")
    assert r.status is Status.OPTIMAL and r.cost == pytest.approx(ref.cost, rel=1e-6)
    assert r.robustness >= p.rho_d - 1e-6 and "normalised" in r.message


def test_loose_state_bounds_do_not_spoil_the_big_m():
    """State bounds of 3e8 with bounded inputs: the big-M values come from the reachable outputs."""
    d = _phi1()
    d["system"]["state_lower"] = [-3e8] * 4
    d["system"]["state_upper"] = [3e8] * 4
    r = solve(parse_scenario(d).problem, "full")
    assert r.status is Status.OPTIMAL and r.cost == pytest.approx(PHI1_OPTIMUM, rel=1e-6)


def test_outputs_far_wider_than_the_problem_are_refused_by_big_m_methods(tmp_path, capsys):
    """Every state and input bound at 1e5: HiGHS said 'optimal' 7.21 (robustness encoding) and Gurobi 7.74
    where the optimum is 7.18; now full/critical refuse in one line and bnb (no big-M) solves it."""
    d = _phi1()
    d["system"]["state_lower"] = [-1e5] * 4
    d["system"]["state_upper"] = [1e5] * 4
    d["system"]["input_lower"] = [-1e5] * 2
    d["system"]["input_upper"] = [1e5] * 2
    p = parse_scenario(d).problem
    for method in ("full", "critical"):
        with pytest.raises(SpecError, match="cannot be solved reliably.*use method bnb"):
            solve(p, method)
    assert solve(p, "bnb").cost == pytest.approx(7.183589736, rel=1e-6)
    text = resources.files("mtlmilp.scenarios").joinpath("data/phi1.toml").read_text()
    for old, new in (("state_lower = [0.0, 0.0, -2.0, -2.0]", "state_lower = [-1e5, -1e5, -1e5, -1e5]"),
                     ("state_upper = [10.0, 10.0, 2.0, 2.0]", "state_upper = [1e5, 1e5, 1e5, 1e5]"),
                     ("input_lower = [-1.0, -1.0]", "input_lower = [-1e5, -1e5]"),
                     ("input_upper = [1.0, 1.0]", "input_upper = [1e5, 1e5]")):
        assert old in text
        text = text.replace(old, new)
    path = tmp_path / "wide.toml"
    path.write_text(text)
    assert main(["solve", str(path), "--method", "full"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "use method bnb" in err[0]


# --- item 6: tolerances scale with the problem ------------------------------------------------------------

def test_a_result_below_rho_d_at_small_scale_is_no_success():
    from mtlmilp.solvers.result import verified_result

    from dataclasses import replace

    p = _phi1_scaled(1e-6)
    good = solve(p, "bnb")
    assert good.status is Status.OPTIMAL and good.robustness >= p.rho_d * (1 - 1e-6)
    # the same trajectory against rho_d 1e-7 above its robustness (20 % of rho_d): a failing solution,
    # which the absolute tolerance 1e-6 (twice rho_d itself) used to accept
    stricter = replace(p, rho_d=good.robustness + 1e-7)
    bad = verified_result(stricter, Status.OPTIMAL, good.x, good.u, method="bnb", solver="highs")
    assert bad.status is Status.ERROR and "robustness" in bad.message
    ok = verified_result(p, Status.OPTIMAL, good.x, good.u, method="bnb", solver="highs")
    assert ok.status is Status.OPTIMAL


# --- item 7: validation holes -------------------------------------------------------------------------------

def test_formula_numbers_of_1e15_are_bad_input(tmp_path, capsys):
    with pytest.raises(SpecError, match="too large"):
        parse("G (1e15*x <= 2)")
    d = _phi1()
    d["spec"]["formula"] = "G !unsafe & G[8.5,10] goal & G (x <= 1e15)"
    with pytest.raises(Exception, match="too large"):
        parse_scenario(d)


def test_a_polytope_row_of_huge_norm_is_not_the_whole_space():
    P = Polytope([[1e200, 0.0], [-1e200, 0.0]], [1e200, 1e200])  # |x| <= 1, written with rows of norm 1e200
    assert P.contains([0.5, 0.0]) and not P.contains([5.0, 0.0])
    with pytest.raises(RegionError, match="double precision"):
        Polytope([[1e308, 1e308, 1e308, 1e308]], [1.0])  # norm 2e308: beyond double precision


def test_problem_inputs_x_ref_x0_copy_and_numpy_scalars():
    p = _phi1_scaled(1.0)
    x0 = p.x0.copy()
    q = Problem.create(p.system, x0, p.formula, p.regions, rho_d=np.float32(0.5), horizon=np.int64(10))
    x0[0] = 99.0
    assert q.x0[0] == 0.5 and q.rho_d == 0.5 and q.horizon_steps == 20
    with pytest.raises(Exception, match="x_ref"):
        Problem.create(p.system, p.x0, p.formula, p.regions, horizon=10.0, state_weights=[1, 1, 1, 1],
                       x_ref=[np.nan, 0, 0, 0])


def test_a_flat_conjunction_of_300_atoms_is_not_too_deep():
    text = " & ".join(f"G (x >= {-i - 1})" for i in range(300))
    f = parse(text)
    from mtlmilp.logic.parser import _depth

    assert _depth(f) <= 12
    p = _phi1_scaled(1.0)
    q = Problem.create(p.system, p.x0, f"{text} & G[8.5,10] goal", p.regions, horizon=10.0)
    y = np.tile([8.0, 4.0], (q.horizon_steps + 1, 1))  # the goal's centre: margin 1; every x >= -k holds by >= 9
    assert q.monitor().evaluate(y).value == pytest.approx(1.0)
    assert Problem.create(p.system, p.x0, text, p.regions, horizon=10.0).monitor().evaluate(y).value == \
        pytest.approx(9.0)


# --- item 8: Ctrl-C ---------------------------------------------------------------------------------------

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
