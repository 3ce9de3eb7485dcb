"""Shared test set-up: the oracles importable by name (``import strategies``), a headless matplotlib, a
hypothesis profile for CI, and the two lanes.

The lanes (after scipy's ``conftest.py`` and its ``xslow``): a plain ``pytest`` runs the fast lane and
deselects the tests marked ``slow`` (each takes over about a second on an idle core: full-MILP oracle
solves, subprocesses, Dask, browsers, GIFs); ``pytest -m slow`` runs the slow lane alone, ``pytest
--run-slow`` both. A test named explicitly (``path::test``) always runs. ``.ci/run`` runs both lanes.
"""

from __future__ import annotations

import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "oracles"))
sys.path.insert(0, HERE)
os.environ.setdefault("MPLBACKEND", "Agg")  # before any test imports pyplot; subprocesses inherit it
# The controller's per-step budgets (dt of wall-clock time by default) x 20: the suite checks what the
# controller does, on a shared machine at any load; its real-time claims live in benchmarks/bench_rhc.py.
os.environ.setdefault("MTLMILP_BUDGET_SCALE", "20")

import signal  # noqa: E402

import pytest  # noqa: E402
from hypothesis import HealthCheck, settings  # noqa: E402

# A suite started in the background by a non-interactive shell inherits SIGINT ignored (POSIX), and so would
# every CLI it starts: the Ctrl-C tests would then test nothing but that.  They simulate a terminal's Ctrl-C.
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)

# Strategies build nested formulas; generation can be slow on a cold start.
settings.register_profile("mtlmilp", suppress_health_check=[HealthCheck.too_slow])
settings.load_profile("mtlmilp")


def pytest_addoption(parser):
    parser.addoption("--run-slow", action="store_true", help="run the slow lane as well as the fast one")


def pytest_collection_modifyitems(config, items):
    """Deselect the slow lane unless it was asked for (``-m``, ``--run-slow``) or a test was named."""
    if config.getoption("--run-slow") or config.getoption("markexpr") or any("::" in a for a in config.args):
        return
    slow = [item for item in items if item.get_closest_marker("slow")]
    if slow:
        config.hook.pytest_deselected(items=slow)
        items[:] = [item for item in items if not item.get_closest_marker("slow")]


@pytest.fixture(autouse=True, scope="session")
def _parser_cache_in_a_temporary_directory(tmp_path_factory):
    """The formula parser caches its tables under ~/.cache; the suite (and the CLI subprocesses it starts)
    keeps its own copy in pytest's temporary directory instead of writing to the user's home."""
    if "MTLMILP_CACHE_DIR" in os.environ:
        yield
        return
    os.environ["MTLMILP_CACHE_DIR"] = str(tmp_path_factory.mktemp("mtlmilp-cache"))
    try:
        yield
    finally:
        os.environ.pop("MTLMILP_CACHE_DIR", None)
