"""Shared test set-up: make ``tests/strategies.py`` importable as ``strategies``
whether or not ``tests`` is a package, and a hypothesis profile for CI."""

from __future__ import annotations

import os
import sys

from hypothesis import HealthCheck, settings

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

# Strategies build nested formulas; generation can be slow on a cold start.
settings.register_profile("mtlmilp", suppress_health_check=[HealthCheck.too_slow])
settings.load_profile("mtlmilp")
