"""The live page in a real headless Chromium (Playwright): the robot moves, a drawn obstacle is avoided.

Chromium comes from the system (Debian's `chromium`, which `.ci/run` installs when it is missing), or
from Playwright's own download (`python3 -m playwright install --with-deps chromium`, where
downloads are allowed; the README's test line installs Debian's). Without either the test fails with one line saying how to get one; it is never skipped.
"""

from __future__ import annotations

import json
import os
import shutil
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest
from live_server import serve

from mtlmilp.geometry import Polytope

pytestmark = pytest.mark.slow

#: Where a browser may be; MTLMILP_CHROMIUM overrides.
CHROMIUM_NAMES = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")


def _executable() -> str | None:
    if os.environ.get("MTLMILP_CHROMIUM"):
        return os.environ["MTLMILP_CHROMIUM"]
    for name in CHROMIUM_NAMES:
        path = shutil.which(name)
        if path:
            return path
    return None


def _launch(playwright):
    path = _executable()
    try:
        return playwright.chromium.launch(executable_path=path, headless=True) if path else \
            playwright.chromium.launch(headless=True)
    except Exception as exc:  # noqa: BLE001 - turned into one actionable line
        pytest.fail(f"no Chromium for the browser test ({type(exc).__name__}): install one with "
                    "`sudo apt-get install -y chromium` or `python3 -m playwright install --with-deps chromium`, "
                    "or point MTLMILP_CHROMIUM at a Chromium binary", pytrace=False)


def _wait(page, expression: str, timeout: float = 120.0, what: str = ""):
    """Poll a JS expression until truthy (the bound turns a hang into a failure; it is not a timing claim)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = page.evaluate(expression)
        if value:
            return value
        time.sleep(0.05)
    raise AssertionError(f"timed out waiting for {what or expression}")


def _inside(poly: Polytope, points) -> np.ndarray:
    return np.all(np.asarray(points) @ poly.A.T <= poly.b + 1e-9, axis=1)


@pytest.mark.slow
def test_the_page_shows_the_robot_and_a_drawn_obstacle_is_avoided(tmp_path):
    from playwright.sync_api import sync_playwright

    # phi2 at twice real time, with a budget no step reaches: every step solves to completion, so what the
    # test asserts (a re-plan around the obstacle, `infeasible` for an obstacle over the goal) does not
    # depend on how loaded the machine is; load only makes the run slower (the waits are bounds, not clocks)
    with serve("phi2", "--speed", "2", "--budget", "600") as (address, _), sync_playwright() as pw:
        browser = _launch(pw)
        try:
            page = browser.new_page(viewport={"width": 1120, "height": 680})
            page.goto(f"http://{address}/")
            _wait(page, "window.mtl.world && window.mtl.frames >= 1", what="the first frame")
            assert page.inner_text("#scenario") == "phi2"
            assert page.locator("polygon.region").count() == 2  # unsafe and goal
            first = page.evaluate("window.mtl.last.y")
            _wait(page, f"window.mtl.last.step >= 2 && window.mtl.last.y[0] > {first[0] + 1e-3}", what="the robot to move")
            cx = float(page.get_attribute("circle.robot", "cx"))
            assert cx > first[0]  # the robot's circle moved on the page too

            # pause and resume with the buttons
            page.click("#pause")
            _wait(page, "window.mtl.world.phase === 'paused'", what="paused")
            assert page.inner_text("#pause") == "Resume"
            held = page.evaluate("window.mtl.frames")
            time.sleep(1.0)
            assert page.evaluate("window.mtl.frames") <= held + 1  # at most the step that was in flight
            # while paused: draw an obstacle across the plan, a few steps ahead of the robot
            frame = page.evaluate("window.mtl.last")
            plan = np.array(frame["plan_y"])
            k = min(5, len(plan) - 1)
            centre, half = plan[k], 0.45
            assert np.linalg.norm(centre - plan[0]) > 3 * half  # the robot is well away from it
            a = page.evaluate(f"window.mtl.toScreen({centre[0] - half}, {centre[1] + half})")
            b = page.evaluate(f"window.mtl.toScreen({centre[0] + half}, {centre[1] - half})")
            page.mouse.move(a["x"], a["y"])
            page.mouse.down()
            page.mouse.move((a["x"] + b["x"]) / 2, (a["y"] + b["y"]) / 2, steps=4)
            page.mouse.move(b["x"], b["y"], steps=4)
            page.mouse.up()
            _wait(page, "window.mtl.world.regions.obstacle1", what="the obstacle in the world")
            shape = page.evaluate("window.mtl.world.regions.obstacle1")
            obstacle = Polytope(np.array(shape["A"]), np.array(shape["b"]))
            assert shape["kind"] == "unsafe" and shape["user"]
            lo, hi = obstacle.bounding_box()
            assert np.allclose(lo, centre - half, atol=0.05) and np.allclose(hi, centre + half, atol=0.05)
            assert _inside(obstacle, plan).any()  # it really is across the current plan
            assert page.locator("polygon.region.user").count() == 1

            page.click("#pause")
            _wait(page, "window.mtl.world.phase === 'running'", what="running again")
            step0 = frame["step"]
            # within a few steps the plan goes around it (counted in steps, not seconds)
            deadline = time.monotonic() + 300
            while True:
                now = page.evaluate("window.mtl.last")
                if now["step"] > step0 and not _inside(obstacle, now["plan_y"]).any():
                    break
                assert now["step"] <= step0 + 3, "the plan still crosses the obstacle 3 steps after it was drawn"
                assert time.monotonic() < deadline, "no step in 300 s"
                time.sleep(0.05)
            assert now["status"] in ("replanned", "kept") and now["robustness"] >= 0.5 - 1e-6
            page.screenshot(path=str(tmp_path / "serve_page.png"))
            _wait(page, "window.mtl.world.phase === 'finished'", timeout=300, what="the end of the run")
            banner = page.inner_text("#banner")
            assert "Run over" in banner and "satisfies" in banner
            page.screenshot(path=str(tmp_path / "serve_page_end.png"))
            if os.environ.get("MTLMILP_SCREENSHOT"):
                shutil.copy(tmp_path / "serve_page.png", os.environ["MTLMILP_SCREENSHOT"])

            # the executed path, as the server recorded it, never entered the obstacle
            run = json.loads(urllib.request.urlopen(f"http://{address}/api/run", timeout=10).read())
            executed = np.array([s["y"] for s in run["executed"]])
            assert len(executed) == 21 and run["verdict"]["status"] == "satisfied"
            assert not _inside(obstacle, executed).any()
            assert [c["name"] for c in run["region_changes"]] == ["obstacle1"]
            assert all(s["status"] in ("planned", "kept", "final") for s in run["executed"])

            page.click("#reset")
            _wait(page, "window.mtl.world.phase === 'running' && !window.mtl.world.regions.obstacle1", what="reset")
            _wait(page, "window.mtl.last && window.mtl.last.step >= 1", what="the new run")
            # an obstacle over the goal: the page says the spec can no longer be met, and the robot brakes
            a = page.evaluate("window.mtl.toScreen(6.8, 5.2)")
            b = page.evaluate("window.mtl.toScreen(9.2, 2.8)")
            page.mouse.move(a["x"], a["y"])
            page.mouse.down()
            page.mouse.move(b["x"], b["y"], steps=5)
            page.mouse.up()
            _wait(page, "window.mtl.last.status === 'infeasible'", what="an infeasible step")
            assert "can no longer be met" in page.inner_text("#banner") and "brakes" in page.inner_text("#banner")
            assert page.evaluate("window.mtl.last.braking")
            assert "braking" in page.get_attribute("circle.robot", "class")
            # drag that obstacle up by 3 m with the mouse: the server's world has it moved, all its faces
            before = page.evaluate("window.mtl.world.regions.obstacle2")
            c = page.evaluate("window.mtl.toScreen(8.0, 4.0)")
            d = page.evaluate("window.mtl.toScreen(8.0, 7.0)")
            page.mouse.move(c["x"], c["y"])
            page.mouse.down()
            page.mouse.move(d["x"], d["y"], steps=6)
            page.mouse.up()
            _wait(page, f"window.mtl.world.regions.obstacle2.b.join() !== '{','.join(map(str, before['b']))}'",
                  what="the dragged obstacle")
            after = page.evaluate("window.mtl.world.regions.obstacle2")
            lo, hi = Polytope(np.array(after["A"]), np.array(after["b"])).bounding_box()
            assert np.allclose(lo, [6.8, 5.8], atol=0.05) and np.allclose(hi, [9.2, 8.2], atol=0.05)
            assert Path(tmp_path / "serve_page.png").stat().st_size > 10_000
        finally:
            browser.close()
