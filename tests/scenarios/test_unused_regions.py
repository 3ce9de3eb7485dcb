"""A region that no formula reads is named in a warning (a typo in the formula is otherwise silent)."""

from __future__ import annotations

import tomllib
from importlib import resources

from mtlmilp.cli import main
from mtlmilp.scenarios import list_scenarios, load_scenario
from mtlmilp.scenarios.loader import parse_scenario

PHI1 = resources.files("mtlmilp.scenarios").joinpath("data/phi1.toml").read_text()
EXTRA = '\n[regions.chargre]\nbox = [[1.0, 2.0], [1.0, 2.0]]\n'


def test_a_region_the_formula_does_not_read_is_listed():
    sc = parse_scenario(tomllib.loads(PHI1.replace("\n[spec]", EXTRA + "\n[spec]")))
    assert sc.unused_regions == ("chargre",)
    assert load_scenario("phi1").unused_regions == ()


def test_bundled_scenarios_use_every_region_they_declare():
    """Teams included: a shared region counts as read when a lifted copy ('r1.goal') is."""
    for name in list_scenarios():
        assert load_scenario(name).unused_regions == (), name


def test_solve_warns_in_one_line_and_still_solves(tmp_path, capsys):
    path = tmp_path / "typo.toml"
    path.write_text(PHI1.replace("\n[spec]", EXTRA + "\n[spec]"))
    assert main(["solve", str(path)]) == 0
    err = [line for line in capsys.readouterr().err.splitlines() if "warning" in line]
    assert err == ["mtlmilp: warning: region 'chargre' is not used by the formula of phi1"]
