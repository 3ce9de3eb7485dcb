"""Campaign axes of a disturbed receding-horizon run: ``disturbance_seed`` and ``disturbance`` (issue 25)."""

from __future__ import annotations

import pytest

from mtlmilp.campaign.jobs import run_case
from mtlmilp.campaign.spec import load_campaign, parse_campaign
from mtlmilp.errors import CampaignError
from repo_paths import ROOT

EXAMPLE = ROOT / "examples" / "robust_corridor_100.toml"


def test_the_corridor_campaign_has_one_case_per_seed():
    camp = load_campaign(EXAMPLE)
    cases = camp.cases()
    assert len(cases) == 100
    assert sorted(c.rhc_options["disturbance_seed"] for c in cases) == list(range(100))
    assert len({c.id for c in cases}) == 100


@pytest.mark.parametrize("key, value, words", [
    ("disturbance_seed", -1, "not a seed"), ("disturbance_seed", 1.5, "not a seed"),
    ("disturbance", "gusty", "not a disturbance mode")])
def test_bad_disturbance_axes_are_refused(key, value, words):
    with pytest.raises(CampaignError, match=words):
        parse_campaign({"base": "robust_corridor.toml", "job": "rhc", "grid": {key: [value]}},
                       folder=EXAMPLE.parent)


def test_disturbance_axes_are_rhc_options_only():
    with pytest.raises(CampaignError, match="receding-horizon controller"):
        parse_campaign({"base": "robust_corridor.toml", "job": "solve", "grid": {"disturbance_seed": [0]}},
                       folder=EXAMPLE.parent)


@pytest.mark.slow
def test_a_disturbed_case_runs_robust_replans(monkeypatch):
    monkeypatch.setenv("MTLMILP_BUDGET_SCALE", "1000")  # correctness, not the machine's load
    camp = load_campaign(EXAMPLE)
    case = next(c for c in camp.cases() if c.rhc_options["disturbance_seed"] == 0)
    out = run_case(**camp.task_kwargs(case))
    assert out["status"] == "satisfied" and out["success"]
    assert out["steps_robust"] == 16 and out["steps_fallback"] == 0
    assert out["robustness"] >= 0.1 - 1e-6
    assert out["step_cpu_p95_s"] is not None and out["step_cpu_p95_s"] >= 0
