"""Campaigns: many independent solves or receding-horizon runs, on one machine or a Dask cluster.

``mtlmilp sweep CAMPAIGN.toml`` (:mod:`mtlmilp.cli.sweep`) loads a campaign (:mod:`.spec`: a base
scenario, a grid of overrides, seeded random worlds from :mod:`.worlds`, the job and its limits), runs
every case as a task on an executor (:mod:`.executor`: serial, or Dask; each case in a child process
with a hard wall limit, :mod:`.guard`), streams one row per case to ``DIR/results.csv`` (:mod:`.store`)
and writes ``DIR/summary.md`` with plots (:mod:`.summary`).

Python::

    from mtlmilp.campaign import load_campaign, run_campaign
    run = run_campaign(load_campaign("rhc_random_worlds"), "out", scheduler="local", workers=2)
"""

from .executor import DaskExecutor, SerialExecutor, dask_available, make_executor
from .spec import Campaign, Case, list_campaigns, load_campaign, parse_campaign
from .summary import wilson_interval
from .sweep import CampaignRun, run_campaign

__all__ = [
    "Campaign", "CampaignRun", "Case", "DaskExecutor", "SerialExecutor", "dask_available", "list_campaigns",
    "load_campaign", "make_executor", "parse_campaign", "run_campaign", "wilson_interval",
]
