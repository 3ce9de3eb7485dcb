"""The live page with real mouse input (Playwright's ``page.mouse``, not synthetic DOM events).

Issue 27: a double-click on a drawn obstacle did not remove it with real mouse events, because the
page rebuilt every polygon on ``mouseup``, so the second click of the pair landed on a new element and
the browser fired no ``dblclick``.  The server runs in robot mode (``--no-simulate``): nothing moves and
nothing is solved, so every step of the test waits for a message, never for the clock.
"""

from __future__ import annotations

import json
import os
import shutil
import time
import urllib.request

import numpy as np
import pytest
from live_server import serve

from mtlmilp.geometry import Polytope

pytestmark = pytest.mark.slow

CHROMIUM_NAMES = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")


def _launch(playwright):
    """Debian's Chromium (or MTLMILP_CHROMIUM) through ``executable_path``; Playwright's own as a last resort."""
    path = os.environ.get("MTLMILP_CHROMIUM") or next(filter(None, map(shutil.which, CHROMIUM_NAMES)), None)
    try:
        return playwright.chromium.launch(executable_path=path, headless=True) if path else \
            playwright.chromium.launch(headless=True)
    except Exception as exc:  # noqa: BLE001 - turned into one actionable line
        pytest.fail(f"no Chromium for the browser test ({type(exc).__name__}): `sudo apt-get install -y chromium`, "
                    "or point MTLMILP_CHROMIUM at a Chromium binary", pytrace=False)


def _wait(page, expression: str, what: str, timeout: float = 60.0):
    """Poll a JS expression until truthy; the bound only turns a hang into a failure."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = page.evaluate(expression)
        if value:
            return value
        time.sleep(0.05)
    raise AssertionError(f"timed out waiting for {what}")


def _server_world(address: str) -> dict:
    return json.loads(urllib.request.urlopen(f"http://{address}/api/world", timeout=30).read())


def _centre(shape: dict) -> np.ndarray:
    return np.mean(np.array(shape["vertices"]), axis=0)


@pytest.fixture(scope="module")
def page_and_address():
    from playwright.sync_api import sync_playwright

    with serve("phi2", "--no-simulate") as (address, _), sync_playwright() as pw:
        browser = _launch(pw)
        try:
            page = browser.new_page(viewport={"width": 1120, "height": 680})
            page.goto(f"http://{address}/")
            _wait(page, "window.mtl.world && document.querySelectorAll('polygon.region').length === 2", "the page")
            yield page, address
        finally:
            browser.close()


def _screen(page, x, y) -> dict:
    return page.evaluate(f"window.mtl.toScreen({x}, {y})")


def test_the_page_has_axes_whose_ticks_sit_at_their_values(page_and_address):
    page, address = page_and_address
    world = _server_world(address)
    (x0, x1), (y0, y1) = world["workspace"]
    for axis, lo, hi in (("x", x0, x1), ("y", y0, y1)):
        labels = page.locator(f"text.tick.{axis}")
        values = [float(labels.nth(k).get_attribute("data-value")) for k in range(labels.count())]
        texts = [float(labels.nth(k).text_content()) for k in range(labels.count())]
        assert np.allclose(values, texts)  # the printed number is the tick's value
        assert 4 <= len(values) <= 12 and values[0] >= lo - 1e-9 and values[-1] <= hi + 1e-9
        steps = np.diff(values)
        assert np.allclose(steps, steps[0]) and steps[0] * len(values) >= 0.5 * (hi - lo)  # even, and they span it
        for k in (0, len(values) - 1):  # the label is drawn where the value is on the page (the same map as the mouse)
            box = labels.nth(k).bounding_box()
            at = _screen(page, values[k], y0) if axis == "x" else _screen(page, x0, values[k])
            if axis == "x":
                assert abs(box["x"] + box["width"] / 2 - at["x"]) < 2 and box["y"] > at["y"]  # centred, below
            else:
                assert abs(box["y"] + box["height"] / 2 - at["y"]) < 3 and box["x"] + box["width"] < at["x"]  # left
    names = [page.locator(f"text.axis-name.{a}").text_content() for a in ("x", "y")]
    assert names == world["output_names"]


def test_a_real_double_click_removes_a_drawn_obstacle_and_leaves_the_scenarios_own(page_and_address, tmp_path):
    page, address = page_and_address
    # draw an obstacle with the mouse, away from the scenario's regions
    a, b = _screen(page, 3.0, 8.0), _screen(page, 4.0, 7.0)
    page.mouse.move(a["x"], a["y"])
    page.mouse.down()
    page.mouse.move(b["x"], b["y"], steps=5)
    page.mouse.up()
    _wait(page, "window.mtl.world.regions.obstacle1", "the drawn obstacle in the world")
    before = _server_world(address)["regions"]
    drawn = before["obstacle1"]
    lo, hi = Polytope(np.array(drawn["A"]), np.array(drawn["b"])).bounding_box()
    assert drawn["user"] and np.allclose(lo, [3, 7], atol=0.05) and np.allclose(hi, [4, 8], atol=0.05)

    # a real double-click on the scenario's own obstacle: only drawn ones are removed by it
    own = _screen(page, *_centre(before["unsafe"]))
    page.mouse.dblclick(own["x"], own["y"])
    # ... and on the drawn one: the server's world loses it
    c = _screen(page, *_centre(drawn))
    page.mouse.dblclick(c["x"], c["y"])
    _wait(page, "!window.mtl.world.regions.obstacle1", "the double-clicked obstacle to go")
    after = _server_world(address)["regions"]
    assert set(after) == {"goal", "unsafe"}  # obstacle1 went; the scenario's regions are all still there
    assert after["unsafe"] == before["unsafe"] and after["goal"] == before["goal"]  # and did not move
    assert page.locator("polygon.region").count() == 2 and page.locator("polygon.region.user").count() == 0
    assert not page.evaluate("window.mtl.errors")  # no message of the page was refused
    page.screenshot(path=str(tmp_path / "after_dblclick.png"))
