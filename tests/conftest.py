"""Shared test set-up: make ``tests/strategies.py`` importable as ``strategies``
whether or not ``tests`` is a package, and a hypothesis profile for CI."""

from __future__ import annotations

import os
import sys

import pytest
from hypothesis import HealthCheck, settings

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

# Strategies build nested formulas; generation can be slow on a cold start.
settings.register_profile("mtlmilp", suppress_health_check=[HealthCheck.too_slow])
settings.load_profile("mtlmilp")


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
