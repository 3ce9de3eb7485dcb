"""``mtlmilp solve --bnb-relaxation / --bnb-branching``: bnb's search options on the command line.

A bad value or an option given to another method is one line on stderr and exit 2; a good one
reaches the search (checked by the JSON record of a solve, against the API's own answer).
"""

from __future__ import annotations

import json

import pytest

import mtlmilp
from mtlmilp.cli import main
from mtlmilp.scenarios import load_scenario
from mtlmilp.solvers.bnb import BRANCHINGS, RELAXATIONS


@pytest.mark.parametrize("argv", [
    ["--method", "bnb", "--bnb-relaxation", "hull-some"],
    ["--method", "bnb", "--bnb-branching", "random"],
    ["--method", "full", "--bnb-branching", "robust"],          # not a bnb solve
    ["--bnb-relaxation", "off"],                                # auto is not bnb either
])
def test_bad_bnb_option_is_one_line_and_exit_2(argv, capsys):
    assert main(["solve", "phi1", *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("mtlmilp: error:"), err
    assert "--bnb-" in err[0]


def test_bad_value_names_the_choices(capsys):
    main(["solve", "phi1", "--method", "bnb", "--bnb-branching", "random"])
    err = capsys.readouterr().err
    for rule in BRANCHINGS:
        assert repr(rule) in err


@pytest.mark.parametrize("relaxation, branching", [("hull", "pseudocost"), ("off", "robust")])
def test_options_reach_the_search(relaxation, branching, tmp_path, capsys):
    out = tmp_path / "r.json"
    code = main(["solve", "phi1", "--method", "bnb", "--bnb-relaxation", relaxation, "--bnb-branching", branching,
                 "--json", str(out)])
    assert code == 0
    record = json.loads(out.read_text())
    # the same solve through the API: the same optimum, and the same tree (the options were used)
    api = mtlmilp.solve(load_scenario("phi1").problem, method="bnb", relaxation=relaxation, branching=branching)
    result = record.get("result", record)
    assert result["cost"] == pytest.approx(api.cost, rel=1e-9)
    assert result["counts"]["nodes"] == api.counts.nodes
    assert relaxation in RELAXATIONS and branching in BRANCHINGS
