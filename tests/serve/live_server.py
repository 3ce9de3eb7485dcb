"""Start `mtlmilp serve` as a subprocess on 127.0.0.1 with a free port (port 0), and stop it.

Shared by tests/test_serve_protocol.py and tests/test_serve_browser.py. Every server is bounded:
it is terminated (then killed) when the `with` block ends, and waiting for its start times out.
"""

from __future__ import annotations

import contextlib
import functools
import json
import os
import re
import selectors
import subprocess
import sys
import time

from mtlmilp.serve.protocol import schema, validate


@contextlib.contextmanager
def serve(*args: str, start_timeout: float = 60.0):
    """Yield ``(base_url, process)`` for ``mtlmilp serve ARGS --port 0``."""
    cmd = [sys.executable, "-m", "mtlmilp", "serve", *args, "--port", "0"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=os.environ.copy())
    try:
        sel = selectors.DefaultSelector()
        sel.register(proc.stdout, selectors.EVENT_READ)
        deadline = time.monotonic() + start_timeout
        line = ""
        while time.monotonic() < deadline and not line:
            if proc.poll() is not None:
                raise RuntimeError(f"mtlmilp serve exited {proc.returncode}: {proc.stderr.read()}")
            if sel.select(timeout=0.5):
                line = proc.stdout.readline()
        match = re.search(r"http://(127\.0\.0\.1:\d+)/", line)
        if not match:
            raise RuntimeError(f"mtlmilp serve did not start: {line!r}")
        yield f"127.0.0.1:{match.group(1).split(':')[1]}", proc
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=10)
        for stream in (proc.stdout, proc.stderr):
            stream.close()


def checked(text: str) -> dict:
    """A server message, decoded and validated against the protocol's schema."""
    assert "\n" not in text, "every server message is one line of JSON"
    message = json.loads(text)
    validate(message)
    reference = _reference_validator()
    if reference is not None:
        reference.validate(message)
    return message


@functools.lru_cache(maxsize=1)
def _reference_validator():
    """The reference implementation too, where it is installed (it is not a dependency)."""
    try:
        import jsonschema
    except ImportError:
        return None
    return jsonschema.Draft202012Validator(schema())


def recv(ws, timeout: float = 30.0, skip_world: bool = True) -> dict:
    """The next server message (``world`` broadcasts skipped unless asked for)."""
    deadline = time.monotonic() + timeout
    while True:
        message = checked(ws.recv(timeout=max(deadline - time.monotonic(), 0.01)))
        if not (skip_world and message["type"] == "world"):
            return message


#: Where a browser may be (Debian's first); MTLMILP_CHROMIUM overrides.
CHROMIUM_NAMES = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")


def launch_chromium(playwright):
    """Debian's Chromium (or MTLMILP_CHROMIUM) through ``executable_path``; Playwright's own as a last resort."""
    import shutil

    import pytest

    path = os.environ.get("MTLMILP_CHROMIUM") or next(filter(None, map(shutil.which, CHROMIUM_NAMES)), None)
    try:
        return playwright.chromium.launch(executable_path=path, headless=True) if path else \
            playwright.chromium.launch(headless=True)
    except Exception as exc:  # noqa: BLE001 - turned into one actionable line
        pytest.fail(f"no Chromium for the browser test ({type(exc).__name__}): `sudo apt-get install -y chromium`, "
                    "or point MTLMILP_CHROMIUM at a Chromium binary", pytrace=False)


def wait_js(page, expression: str, what: str = "", timeout: float = 60.0):
    """Poll a JS expression until truthy; the bound only turns a hang into a failure (not a timing claim)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = page.evaluate(expression)
        if value:
            return value
        time.sleep(0.05)
    raise AssertionError(f"timed out waiting for {what or expression}")
