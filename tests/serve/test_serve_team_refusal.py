"""serve refuses a team in one line."""

from __future__ import annotations

from mtlmilp.cli import main


def test_serve_refuses_a_team_in_one_line(capsys):
    assert main(["serve", "swap2", "--port", "0"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "team of 2 agents" in err[0] and "mtlmilp rhc swap2" in err[0]
