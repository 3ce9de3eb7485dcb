"""Issue 27 leftovers in serve: a polytope error names its region once; the verdict is shown in words.

* ``LiveSession.polytope_from`` prefixed the polytope's own error ("region 'r': ...") with the region
  again: "region 'r': region 'r': row 0 of `A` is zero".
* The page showed the verdict's raw status, and called ``satisfied_below_margin`` a violation; the
  verdict now carries a ``label``, the sentence the page shows.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from live_server import launch_chromium, serve, wait_js

from mtlmilp.control import MarginShortfall
from mtlmilp.control.plants import make_plant
from mtlmilp.scenarios import load_scenario
from mtlmilp.serve.protocol import ProtocolError
from mtlmilp.serve.session import LiveSession, verdict_label

PHI2 = load_scenario("phi2")

BAD_REGIONS = [
    {"A": [[0.0, 0.0]], "b": [1.0]},                                    # a zero row (the polytope's own check)
    {"A": [[1.0, 0.0], [-1.0, 0.0]], "b": [1.0]},                       # b shorter than A
    {"A": [[1.0, 0.0, 0.0]], "b": [1.0]},                               # a row per output
    {"A": [[1.0, 0.0], [-1.0, 0.0]], "b": [0.0, -1.0]},                 # empty
    {"A": [[1.0, 0.0]], "b": [1.0]},                                    # unbounded
    {"box": [[0.0, 1.0]]},                                              # a pair per output
    {"box": [[1.0, 0.0], [0.0, 1.0]]},                                  # lo >= hi
    {"box": [[0.0, 1e4], [0.0, 1.0]]},                                  # too large
    {"A": [[1.0, 0.0]], "b": [1.0], "box": [[0.0, 1.0], [0.0, 1.0]]},   # both
]


@pytest.mark.parametrize("shape", BAD_REGIONS)
def test_a_bad_region_is_named_once(shape):
    session = LiveSession(PHI2, simulate=False)
    with pytest.raises(ProtocolError) as err:
        session.polytope_from({"name": "rock", **shape})
    message = str(err.value)
    assert message.count("rock") == 1 and message.startswith("region 'rock'"), message


def test_the_label_of_each_verdict():
    base = {"robustness": 0.0486, "rho_d": 0.05}
    short = MarginShortfall(by=0.0014, step=12, time=6.0, atom="goal").to_dict()
    below = verdict_label({**base, "status": "satisfied_below_margin", "margin_shortfall": short})
    assert below.startswith("the executed path satisfies the specification, but below the required margin")
    assert "0.0486 < rho_d 0.05 by 0.0014 at t = 6 s ('goal')" in below
    between = verdict_label({**base, "status": "satisfied_below_margin",
                             "margin_shortfall": MarginShortfall(0.002, None, None, "").to_dict()})
    assert between.endswith("by 0.002 between samples")
    ok = verdict_label({"status": "satisfied", "robustness": 0.0512, "rho_d": 0.05})
    assert "satisfies the specification" in ok and "0.0512" in ok and "below" not in ok
    bad = verdict_label({"status": "violated", "robustness": -0.6, "rho_d": 0.05})
    assert "violates the specification" in bad and "-0.6" in bad
    assert "could not be judged: boom" in verdict_label({"status": "error", "robustness": None, "message": "boom"})
    for label in (below, between, ok, bad):
        assert not any(raw in label for raw in ("satisfied_below_margin", "violated"))  # words, not the enum


def _drive_to_the_end(session):
    """Robot mode with the model plant: every step solved to completion (a budget no step reaches)."""
    plant = make_plant("model", session.problem.system)
    x = plant.reset(session.problem.x0)
    ys = []
    for k in range(session.N):
        reply = session.robot_step(k * session.dt, x)
        ys.append(reply["y"])
        x = plant.step(np.array(reply["u"]))
    final = session.robot_step(session.N * session.dt, x)
    ys.append(final["y"])
    return final, np.array(ys)


@pytest.mark.slow  # 20 solves
def test_a_finished_run_says_its_verdict_in_words():
    session = LiveSession(PHI2, simulate=False, budget=600.0)
    final, y = _drive_to_the_end(session)
    verdict = session.world()["verdict"]
    # the verdict's status, by the monitor on the executed outputs, independently of the controller
    P = session.problem
    rho = P.sampled_monitor().evaluate(P.signal(y, None)).value
    expected = "satisfied" if rho >= P.rho_d - 1e-6 else ("satisfied_below_margin" if rho >= 0 else "violated")
    assert verdict["status"] == expected and verdict["robustness"] == pytest.approx(rho, abs=1e-6)
    assert verdict["label"] == verdict_label(verdict)
    assert final["status"] == "finished" and final["message"] == f"the horizon is over: {verdict['status']}; braking"


@pytest.mark.slow  # a browser
def test_the_page_shows_the_verdicts_label():
    from playwright.sync_api import sync_playwright
    from websockets.sync.client import connect

    with serve("phi2", "--no-simulate", "--budget", "600") as (address, _):
        with sync_playwright() as pw:
            browser = launch_chromium(pw)
            try:
                page = browser.new_page()
                page.goto(f"http://{address}/")
                wait_js(page, "window.mtl.world", "the page's first world")
                with connect(f"ws://{address}/ws", open_timeout=30) as robot:
                    json.loads(robot.recv(timeout=30))
                    plant = make_plant("model", PHI2.problem.system)
                    x = plant.reset(PHI2.problem.x0)
                    P = PHI2.problem
                    for k in range(P.horizon_steps + 1):
                        robot.send(json.dumps({"type": "state", "t": k * P.dt, "x": x.tolist()}))
                        while (reply := json.loads(robot.recv(timeout=120)))["type"] != "input":
                            pass
                        x = plant.step(np.array(reply["u"]))
                wait_js(page, "window.mtl.world && window.mtl.world.phase === 'finished'", "the finished world")
                verdict = page.evaluate("window.mtl.world.verdict")
                text = wait_js(page, "document.getElementById('banner').textContent", "the banner")
                kind = page.evaluate("document.getElementById('banner').className")
            finally:
                browser.close()
    assert text == f"Run over: {verdict['label']}. Press Reset to run again."
    assert verdict["status"] not in text  # words, not the raw status
    assert kind == "banner " + {"satisfied": "good", "satisfied_below_margin": "warn"}.get(verdict["status"], "bad")
