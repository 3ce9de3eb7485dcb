"""Scenario files (TOML) and the bundled examples in ``scenarios/data``.

``load_scenario("phi1")`` loads a bundled scenario by name; ``load_scenario(path)`` a file;
``parse_scenario(dict)`` validates an already-parsed table.  The layout is documented in
:mod:`mtlmilp.scenarios.loader`.
"""

from .loader import (
    RegionEvent, Scenario, SolverDefaults, list_scenarios, load_scenario, parse_scenario, placeholder_polytope,
    scenario_text,
)

__all__ = [
    "RegionEvent", "Scenario", "SolverDefaults", "list_scenarios", "load_scenario", "parse_scenario",
    "placeholder_polytope", "scenario_text",
]
