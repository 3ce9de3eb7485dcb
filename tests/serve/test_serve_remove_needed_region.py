"""Removing a region the formula needs (a goal) over the WebSocket is accepted, but said in the ack (issue
27: it was accepted silently); removing an obstacle says nothing more."""

from __future__ import annotations

from mtlmilp.logic import polarity
from mtlmilp.scenarios import load_scenario
from mtlmilp.serve.session import LiveSession


def test_removing_the_goal_says_the_formula_needs_it():
    sc = load_scenario("m3pi_dynamic")
    assert "goal" in polarity(sc.problem.formula)[0] and "unsafe1" not in polarity(sc.problem.formula)[0]
    s = LiveSession(sc, simulate=False)
    said = s.remove_region("goal")
    assert said.startswith("region 'goal' removed from step 0 on") and "the formula needs 'goal'" in said
    assert s.remove_region("unsafe1") == "region 'unsafe1' removed from step 0 on"
