"""The bundled rhc campaigns (issue 27: the bundled campaign should finish in a few minutes).

``rhc_random_worlds`` runs 20 random worlds (60 runs, a few minutes on 2 cores); ``rhc_random_worlds_100``
is the same campaign over 100 worlds.  The worlds and case ids of the small one are the big one's first
20, so a finished small run is the first part of the big one: ``sweep rhc_random_worlds_100 --resume``
in the small one's folder runs only the other 80 worlds.
"""

from __future__ import annotations

from importlib import resources

import pytest

from mtlmilp.campaign import list_campaigns, load_campaign

try:
    import tomllib
except ImportError:  # Python 3.10
    import tomli as tomllib


def _data(name: str) -> dict:
    return tomllib.loads(resources.files("mtlmilp.campaign").joinpath(f"data/{name}.toml").read_text())


def test_the_default_is_twenty_worlds_and_the_big_one_is_kept():
    assert {"rhc_random_worlds", "rhc_random_worlds_100"} <= set(list_campaigns())
    small, big = load_campaign("rhc_random_worlds"), load_campaign("rhc_random_worlds_100")
    assert list(small.world.seeds) == list(range(20)) and list(big.world.seeds) == list(range(100))
    assert small.case_count == 60 and big.case_count == 300
    # the same campaign but for its name, its description and the seeds
    a, b = _data("rhc_random_worlds"), _data("rhc_random_worlds_100")
    for d in (a, b):
        d.pop("name"), d.pop("description"), d["random_world"].pop("seeds")
    assert a == b
    # each names the other, so a user finds the big one from the small one
    assert "rhc_random_worlds_100" in small.description and "20 seeded random worlds" in small.description
    assert "first 20 worlds" in big.description


def test_the_small_campaigns_cases_are_the_big_ones_first_twenty_worlds():
    small, big = load_campaign("rhc_random_worlds"), load_campaign("rhc_random_worlds_100")
    first = [c for c in big.cases() if c.seed < 20]
    assert [(c.id, c.params) for c in small.cases()] == [(c.id, c.params) for c in first]
    assert [small.task_kwargs(c) for c in small.cases()] == [big.task_kwargs(c) for c in first]


@pytest.mark.slow
def test_the_big_campaign_resumes_where_the_small_one_stopped(tmp_path, capsys):
    from mtlmilp.cli import main

    out = tmp_path / "out"
    one = ["--only", "seed=0", "--only", "method=bnb", "--scheduler", "serial", "--out", str(out)]
    assert main(["sweep", "rhc_random_worlds", *one]) == 0
    assert main(["sweep", "rhc_random_worlds_100", *one, "--resume"]) == 0
    said = capsys.readouterr().out.split("rhc_random_worlds_100: ", 1)[1]
    assert said.startswith("1 of 300 cases recorded (0 run now"), said  # the small run's case counted, not rerun
    assert (out / "results.csv").read_text().count("\n") == 2  # the header and the one case, not run twice
