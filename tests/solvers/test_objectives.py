"""Objective kinds l1 | quadratic | max_robustness: every method against the others and a brute force.

The brute force is our own: the disjunctive normal form of the formula over half-space literals
(``a.y_k + r <= b``, with ``r`` the robustness margin), then per term one LP (scipy: maximise
``r``) or one convex QP (highspy, directly: minimise the quadratic cost at ``r = rho_d``).  The
best term is the optimum.
"""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

import mtlmilp
from mtlmilp import Polytope, Problem, SolverError, SpecError, Status, solve
from mtlmilp.systems import double_integrator

from dnf_brute_force import brute_max_robustness, brute_quadratic
from repo_paths import README

try:
    import gurobipy  # noqa: F401

    HAVE_GUROBI = True
except ImportError:  # pragma: no cover
    HAVE_GUROBI = False


# --- instances ---------------------------------------------------------------------------------

def _robot(dim=1, dt=1.0):
    return double_integrator(dim, dt=dt, position_bounds=(0, 10), velocity_bounds=(-2, 2), input_bounds=(-1, 1))


def _box1(lo, hi):
    return Polytope.box([lo], [hi])


INSTANCES = {
    "reach_or": (1, [1.0, 0.0], "F (a | b) & G !c", {"a": (8, 9), "b": (0.0, 0.5), "c": (4, 5)}, 0.0, 4),
    "visit_two": (1, [2.0, 0.0], "F[0,2] a & F[2,4] b", {"a": (3, 4), "b": (0.5, 2)}, 0.1, 4),
    "stay": (1, [6.0, 0.0], "G[1,3] (a | b)", {"a": (6, 7.5), "b": (2, 3)}, 0.0, 3),
}


def _problem(name, objective="l1", **kw):
    dim, x0, formula, boxes, rho, N = INSTANCES[name]
    regions = {k: _box1(*v) for k, v in boxes.items()}
    return Problem.create(_robot(dim), x0, formula, regions, rho_d=rho, horizon=float(N), objective=objective, **kw)


def _gurobi_or_skip(problem, **kw):
    if not HAVE_GUROBI:
        pytest.skip("gurobipy is not installed")
    try:
        res = solve(problem, "full", solver="gurobi", **kw)
    except mtlmilp.errors.SolverLicenseError as exc:
        pytest.skip(f"Gurobi licence: {exc}")
    return res


@pytest.mark.parametrize("name", sorted(INSTANCES))
def test_max_robustness_bnb_full_and_brute_force_agree(name):
    problem = _problem(name, "max_robustness")
    expected = brute_max_robustness(problem)
    assert expected is not None
    results = [solve(problem, "bnb"), solve(problem, "full"), solve(problem, "full", encoding="robustness")]
    for res in results:
        assert res.status is Status.OPTIMAL, (res.method, res.message)
        assert res.objective == "max_robustness"
        assert res.cost == pytest.approx(-expected, abs=1e-6), res.method
        # the trajectory's own (monitor) robustness is the optimum
        assert res.robustness == pytest.approx(expected, abs=1e-6)
    res = _gurobi_or_skip(problem)
    assert res.status is Status.OPTIMAL and res.cost == pytest.approx(-expected, abs=1e-6)


@pytest.mark.parametrize("name", sorted(INSTANCES))
def test_quadratic_bnb_and_brute_force_agree(name):
    problem = _problem(name, "quadratic")
    expected = brute_quadratic(problem)
    assert expected is not None
    res = solve(problem, "bnb")
    assert res.status is Status.OPTIMAL, res.message
    assert res.objective == "quadratic"
    assert res.cost == pytest.approx(expected, abs=1e-6)
    assert res.cost == pytest.approx(float((res.u ** 2).sum()), abs=1e-12)  # J recomputed from the inputs
    gurobi = _gurobi_or_skip(problem)
    assert gurobi.status is Status.OPTIMAL and gurobi.cost == pytest.approx(expected, abs=1e-6)


def test_quadratic_with_state_tracking_agrees_with_gurobi():
    problem = _problem("stay", "quadratic", input_weights=[0.5], state_weights=[1.0, 0.2], x_ref=[6.5, 0.0])
    res = solve(problem, "bnb")
    assert res.status is Status.OPTIMAL
    x, u = res.x, res.u
    direct = 0.5 * (u ** 2).sum() + ((x[1:, 0] - 6.5) ** 2).sum() + 0.2 * (x[1:, 1] ** 2).sum()
    assert res.cost == pytest.approx(direct, abs=1e-12)
    gurobi = _gurobi_or_skip(problem)
    assert gurobi.cost == pytest.approx(res.cost, abs=1e-6)


@pytest.mark.parametrize("penalty", ["l1", "quadratic"])
def test_max_robustness_with_a_penalty(penalty):
    problem = _problem("reach_or", "max_robustness", penalty=penalty, input_weights=[0.2])
    res = solve(problem, "bnb")
    assert res.status is Status.OPTIMAL
    power = 1 if penalty == "l1" else 2
    assert res.cost == pytest.approx(-res.robustness + 0.2 * (np.abs(res.u) ** power).sum(), abs=1e-9)
    if penalty == "l1":
        for other in (solve(problem, "full"), solve(problem, "full", encoding="robustness")):
            assert other.cost == pytest.approx(res.cost, abs=1e-6)
    else:
        gurobi = _gurobi_or_skip(problem)
        assert gurobi.cost == pytest.approx(res.cost, abs=1e-6)
    # the penalty trades robustness for input: the plain maximum is at least as robust
    plain = solve(_problem("reach_or", "max_robustness"), "bnb")
    assert plain.robustness >= res.robustness - 1e-9


def test_l1_is_the_default_and_unchanged():
    default = _problem("visit_two")
    explicit = _problem("visit_two", "l1")
    assert default.objective == explicit.objective
    for method in ("bnb", "full"):
        a, b = solve(default, method), solve(explicit, method)
        assert a.cost == b.cost and a.objective == "l1"


def test_rho_max_caps_the_robustness_and_rho_d_stays_a_lower_bound():
    capped = _problem("reach_or", "max_robustness", rho_max=0.2)
    for method in ("bnb", "full"):
        res = solve(capped, method)
        assert res.status is Status.OPTIMAL
        assert res.cost == pytest.approx(-0.2, abs=1e-9)
        assert res.robustness >= 0.2 - 1e-6
    too_much = _problem("reach_or", "max_robustness")
    best = -solve(too_much, "bnb").cost
    dim, x0, formula, boxes, _, N = INSTANCES["reach_or"]
    hard = Problem.create(_robot(dim), x0, formula, {k: _box1(*v) for k, v in boxes.items()}, rho_d=best + 0.05,
                          horizon=float(N), objective="max_robustness")
    for method in ("bnb", "full"):
        assert solve(hard, method).status is Status.INFEASIBLE


def test_unbounded_robustness_is_an_error_naming_the_formula_unless_capped():
    free = double_integrator(1, dt=1.0, input_bounds=(-1, 1))  # no state bounds: unbounded outputs
    regions = {"unsafe": _box1(4, 5)}
    with pytest.raises(SpecError, match=r"'G !unsafe'.*unbounded.*rho_max"):
        Problem.create(free, [0.0, 0.0], "G !unsafe", regions, horizon=3.0, objective="max_robustness")
    problem = Problem.create(free, [0.0, 0.0], "G !unsafe", regions, horizon=3.0, objective="max_robustness",
                             rho_max=2.0)
    res = solve(problem, "bnb")  # no big-M: bnb takes unbounded outputs (full needs bounds for its big-M)
    assert res.status is Status.OPTIMAL and res.cost == pytest.approx(-2.0)
    with pytest.raises(SpecError, match="rho_max"):
        Problem.create(free, [0.0, 0.0], "G !unsafe", regions, horizon=3.0, objective="max_robustness",
                       rho_max=-1.0, rho_d=0.5)


def test_bad_combinations_are_one_line_errors():
    with pytest.raises(SpecError, match="objective kind"):
        _problem("stay", "cheapest")
    with pytest.raises(SpecError, match="max_robustness"):
        _problem("stay", "l1", penalty="l1")
    quadratic = _problem("stay", "quadratic")
    with pytest.raises(SolverError, match="bnb"):
        solve(quadratic, "full", solver="highs")
    with pytest.raises(SolverError, match="bnb"):
        solve(quadratic, "critical", solver="highs")
    with pytest.raises(SolverError, match="cannot maximise robustness"):
        solve(_problem("stay", "max_robustness"), "critical")


def test_auto_picks_a_method_that_works_for_every_kind():
    for kind in ("l1", "quadratic", "max_robustness"):
        res = solve(_problem("visit_two", kind))
        assert res.status is Status.OPTIMAL and res.method == "bnb" and res.objective == kind


def test_bnb_warm_start_incumbent_counts_the_objective():
    problem = _problem("reach_or", "max_robustness")
    first = solve(problem, "bnb")
    from mtlmilp.result import WarmStart

    again = solve(problem, "bnb", warm_start=WarmStart(incumbent=(first.x, first.u)))
    assert again.status is Status.OPTIMAL and again.cost == pytest.approx(first.cost, abs=1e-9)


# --- scenario files and the command line ---------------------------------------------------------

_SCENARIO = """
name = "objective_demo"
dt = 1.0
[system]
kind = "double_integrator"
dim = 1
x0 = [1.0, 0.0]
state_lower = [0.0, -2.0]
state_upper = [10.0, 2.0]
input_lower = [-1.0]
input_upper = [1.0]
[regions.a]
box = [[8.0, 9.0]]
[regions.c]
box = [[4.0, 5.0]]
[spec]
formula = "F a & G !c"
horizon = 5.0
[objective]
{objective}
"""


def _write(tmp_path, objective_lines):
    path = tmp_path / "scenario.toml"
    path.write_text(_SCENARIO.format(objective=objective_lines))
    return str(path)


def test_scenario_kind_and_cli_objective(tmp_path, capsys):
    from mtlmilp.cli import main

    path = _write(tmp_path, 'kind = "max_robustness"')
    out = tmp_path / "r.json"
    assert main(["solve", path, "--json", str(out)]) == 0
    record = json.loads(out.read_text())
    assert record["objective"] == "max_robustness"
    assert record["cost"] == pytest.approx(-record["robustness"], abs=1e-6)
    assert main(["solve", path, "--objective", "quadratic", "--json", str(out)]) == 0
    record = json.loads(out.read_text())
    assert record["objective"] == "quadratic"
    u = np.asarray(record["trajectory"]["u"])
    assert record["cost"] == pytest.approx(float((u ** 2).sum()), abs=1e-9)
    capsys.readouterr()


@pytest.mark.parametrize("args, lines, needle", [
    (["--objective", "quadratic", "--method", "full", "--solver", "highs"], 'kind = "l1"', "bnb"),
    (["--objective", "max_robustness", "--method", "critical"], 'kind = "l1"', "cannot maximise"),
    ([], 'kind = "cheapest"', "objective.kind"),
    ([], 'kind = "l1"\npenalty = "l1"', "objective.penalty"),
    ([], 'kind = "max_robustness"\nrho_max = "big"', "objective.rho_max"),
    (["--objective", "fastest"], 'kind = "l1"', "--objective"),
])
def test_cli_bad_combinations_exit_2_with_one_line(tmp_path, capsys, args, lines, needle):
    from mtlmilp.cli import main

    code = main(["solve", _write(tmp_path, lines), *args])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1 and needle in err[0], err


def test_receding_horizon_takes_every_kind(tmp_path):
    from mtlmilp.cli import main

    path = _write(tmp_path, 'kind = "l1"')
    for kind in ("max_robustness", "quadratic"):
        out = tmp_path / f"{kind}.json"
        assert main(["rhc", path, "--objective", kind, "--json", str(out)]) == 0
        record = json.loads(out.read_text())
        assert record["robustness"] >= -1e-6


def test_readme_example_with_max_robustness(capsys):
    text = README.read_text()
    block = re.search(r"```python\n(.*?)```", text, re.S).group(1)
    block = block.replace("rho_d=0.5, horizon=10)", 'rho_d=0.5, horizon=10, objective="max_robustness")')
    assert 'objective="max_robustness"' in block
    namespace: dict = {}
    exec(compile(block, "README.md", "exec"), namespace)  # noqa: S102 - our own README
    result = namespace["result"]
    assert result.status is Status.OPTIMAL and result.objective == "max_robustness"
    # the goal is a 2 x 2 box: no trajectory can be more than 1 inside it
    assert result.robustness == pytest.approx(1.0, abs=1e-6) and result.cost == pytest.approx(-1.0, abs=1e-6)
    capsys.readouterr()


# --- stlpy side by side (mtlmilp bench stlpy --peer) ---------------------------------------------

def test_bench_stlpy_peer_agrees_with_stlpy_on_reach_avoid(tmp_path, monkeypatch, capsys):
    pytest.importorskip("stlpy")
    if not HAVE_GUROBI:
        pytest.skip("gurobipy is not installed")
    from mtlmilp.bench import stlpy_peer
    from mtlmilp.cli import main

    reach_avoid = [b for b in stlpy_peer.benchmarks() if b.name == "stlpy_reach_avoid"]
    monkeypatch.setattr(stlpy_peer, "benchmarks", lambda: reach_avoid)
    assert main(["bench", "stlpy", "--peer", "--out", str(tmp_path), "--time-limit", "60"]) == 0
    capsys.readouterr()
    import csv

    rows = list(csv.DictReader((tmp_path / "stlpy_peer.csv").open()))
    by = {(r["objective"], r["run"]): r for r in rows}
    stlpy_max = by[("max_robustness", "stlpy+gurobi")]
    assert stlpy_max["status"] == "optimal" and float(stlpy_max["value"]) == pytest.approx(0.5, abs=1e-6)
    for run in ("bnb", "full", "full-gurobi"):
        r = by[("max_robustness", run)]
        assert r["status"] == "optimal" and float(r["value"]) == pytest.approx(float(stlpy_max["value"]), abs=1e-6)
        # each trajectory checked by stlpy's robustness and by ours: the same number
        assert float(r["rho_stlpy"]) == pytest.approx(float(r["rho_mtlmilp"]), abs=1e-9)
        assert r["verdict"].startswith("agree")
    # quadratic: the pip licence refuses stlpy's and full's MIQP (> 200 variables); bnb solves it
    assert by[("quadratic", "stlpy+gurobi")]["status"].startswith("licence refuses")
    assert by[("quadratic", "full")]["status"].startswith("refused")
    assert by[("quadratic", "bnb")]["status"] == "optimal"
    assert "stlpy side by side" in (tmp_path / "stlpy_peer.md").read_text()


def test_peer_problem_uses_stlpys_dynamics_and_the_same_robustness():
    pytest.importorskip("stlpy")
    from mtlmilp.bench import stlpy_peer

    b = [b for b in stlpy_peer.benchmarks() if b.name == "stlpy_either_or"][0]
    bench = b.build(b.horizon)
    spec, system = bench.GetSpecification(), bench.GetSystem()
    problem = stlpy_peer.mtlmilp_problem(b, system, b.horizon, "max_robustness")
    assert np.array_equal(problem.system.B, np.asarray(system.B))  # p+ = p + v: no u/2 term
    # a random input sequence: stlpy's robustness function and our monitor give the same value
    rng = np.random.default_rng(3)
    u = rng.uniform(-0.5, 0.5, (b.horizon, 2))
    x = [np.array([*b.x0, 0.0, 0.0])]
    for k in range(b.horizon):
        x.append(np.asarray(system.A) @ x[-1] + np.asarray(system.B) @ u[k])
    row = {"x": np.array(x), "u": u}
    assert stlpy_peer.check_robustness(row, spec, system, problem) < 1e-12


def test_peer_flag_only_for_the_stlpy_suite(capsys):
    from mtlmilp.cli import main

    assert main(["bench", "table1", "--peer"]) == 2
    assert "--peer applies to suite stlpy only" in capsys.readouterr().err


def test_max_robustness_with_a_predicate_on_inputs():
    """An input atom (u0 <= 0.5) is bounded by the input bounds; both full encodings agree."""
    problem = Problem.create(_robot(), [1.0, 0.0], "F goal & G u0 <= 0.5", {"goal": _box1(5, 6)}, horizon=6.0,
                             objective="max_robustness")
    boolean, robust = solve(problem, "full"), solve(problem, "full", encoding="robustness")
    assert boolean.status is Status.OPTIMAL and robust.status is Status.OPTIMAL
    assert boolean.cost == pytest.approx(robust.cost, abs=1e-6)
    assert boolean.robustness == pytest.approx(-boolean.cost, abs=1e-9)
