"""Run a campaign: every case a task on an executor, every outcome a row of ``DIR/results.csv`` at once.

:func:`run_campaign` is what ``mtlmilp sweep`` calls.  Recording happens here, in the calling process, for
every executor: a row is appended (and flushed) as soon as its case's outcome arrives, a case id already in
the file is never written twice (so a case that ran twice - its worker died after finishing - counts
once), and on ``resume`` the cases already recorded are not submitted.  An interrupt stops the loop; what
was recorded stays, and ``--resume`` runs the rest.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping

from ..errors import CampaignError
from .guard import CaseStatus, Outcome, Task
from .jobs import MEASURED_COLUMNS
from .spec import Campaign, Case, select_cases
from .store import ResultStore

__all__ = ["run_campaign", "CampaignRun", "campaign_columns", "case_row", "case_tasks", "write_summary"]

#: Outcomes that are results of the case (recorded); anything else (``lost``) leaves the case to --resume.
RECORDED = tuple(s for s in CaseStatus if s.recorded)


@dataclass
class CampaignRun:
    """What a run did: cases in the campaign, already recorded before, chosen to run now, recorded now, lost."""

    campaign: Campaign
    out: Path
    total: int
    skipped: int
    to_run: int = 0
    recorded: int = 0
    lost: list[str] = field(default_factory=list)
    interrupted: bool = False
    elapsed_s: float = 0.0
    executor: str = ""
    summary_paths: list[Path] = field(default_factory=list)
    rows: list[dict[str, str]] = field(default_factory=list)

    @property
    def complete(self) -> bool:
        return self.skipped + self.recorded == self.total


def campaign_columns(campaign: Campaign) -> list[str]:
    """The CSV header: the case's identity and parameters, then what was measured."""
    measured = [c for c in MEASURED_COLUMNS if c != "message"]
    return ["case_id", "index", "job", "method", "solver", "encoding", *campaign.grid_columns, "seed", "repeat",
            *measured, "wall_s", "worker", "message"]


def case_tasks(campaign: Campaign, cases) -> list[Task]:
    """One task per case; with random worlds, the cases of one world (cell and seed) form a group.

    A group runs in one worker's child, which draws the world once (:mod:`.jobs` caches it): drawing costs
    solves, as much as a third of a run of the bundled campaign when each worker drew the worlds of its cases.
    """
    def group(c: Case) -> str | None:
        return None if campaign.world is None else json.dumps([c.cell, c.seed], default=str)

    return [Task(id=c.id, target="mtlmilp.campaign.jobs:run_case", kwargs=campaign.task_kwargs(c),
                 wall_limit=campaign.wall_limit, group=group(c)) for c in cases]


def case_row(campaign: Campaign, case: Case, outcome: Outcome) -> dict[str, Any]:
    """The row of ``case``: its parameters, then the job's measurements or what stopped it."""
    row: dict[str, Any] = {"case_id": case.id, "index": case.index, "job": campaign.job, **case.params}
    if outcome.status is CaseStatus.OK:
        row.update(outcome.value)
    else:
        row.update(status=outcome.status, success=False, message=outcome.message)
    row["wall_s"] = outcome.wall_s
    row["worker"] = outcome.worker
    return row


def run_campaign(campaign: Campaign, out: Path, *, executor=None, scheduler: str | None = None,
                 workers: int | None = None, resume: bool = False, progress_stream=None,
                 on_row: Callable[[Mapping[str, Any]], None] | None = None, summary: bool = True,
                 announce: Callable[[str], None] | None = None, only=(), limit: int | None = None) -> CampaignRun:
    """Run ``campaign``'s cases not yet in ``out/results.csv``; write the summary.

    Parameters
    ----------
    only : sequence of str, optional
        ``--only`` filters (:func:`~mtlmilp.campaign.spec.select_cases`): run only the cases they select.
    limit : int, optional
        Run at most this many of the cases still to run (in campaign order); ``--resume`` runs the next ones.
    executor : SerialExecutor or DaskExecutor, optional
        An executor already entered (kept open); default: ``make_executor(scheduler, workers)``, opened
        and closed here.
    on_row : callable, optional
        Called with every row as it is recorded (after it is on disk).
    announce : callable, optional
        Called with one-line messages (the executor, the dashboard link).
    """
    from ..report import ProgressBar as Progress
    from .executor import make_executor

    out = Path(out)
    if limit is not None and (isinstance(limit, bool) or not isinstance(limit, int) or limit < 1):
        raise CampaignError(f"--limit must be a whole number of cases >= 1, got {limit!r}")
    cases = campaign.cases()
    chosen = select_cases(cases, only) if only else cases  # a bad filter fails before the results file exists
    by_id = {c.id: c for c in cases}
    store = ResultStore(out, campaign_columns(campaign), resume=resume)
    pending = [c for c in chosen if c.id not in store.done]
    if limit is not None:
        pending = pending[:limit]
    run = CampaignRun(campaign, out, total=len(cases), skipped=sum(c.id in store.done for c in cases),
                      to_run=len(pending))
    t0 = time.perf_counter()
    own = executor is None
    try:
        if pending:
            ex = make_executor(scheduler, workers) if own else executor
            if own:
                try:
                    ex.__enter__()
                except BaseException:
                    store.discard_if_empty()  # a campaign that never started leaves no results file behind
                    raise
            try:
                run.executor = ex.description
                if announce is not None:
                    chose = ", ".join(p for p in (
                        f"--only chose {len(chosen)}" if only else "", f"--limit {limit}" if limit is not None else "")
                        if p)
                    announce(f"{campaign.name}: {len(pending)} of {len(cases)} cases to run "
                             f"({run.skipped} already in {store.path}{'; ' + chose if chose else ''}), "
                             f"job {campaign.job}, on {ex.description}")
                    if ex.dashboard_link:
                        announce(f"dashboard: {ex.dashboard_link}")
                bar = Progress(len(pending), campaign.name, progress_stream)
                for task, outcome in ex.run(case_tasks(campaign, pending)):
                    case = by_id[task.id]
                    if not outcome.status.recorded:
                        run.lost.append(f"{case.id} ({outcome.status}: {outcome.message})")
                        bar.advance(f"{case.label} {outcome.status}")
                        continue
                    row = case_row(campaign, case, outcome)
                    if store.add(row):
                        run.recorded += 1
                        if on_row is not None:
                            on_row(row)
                    bar.advance(f"{case.label} {row['status']}")
                bar.close()
            except KeyboardInterrupt:
                run.interrupted = True
            finally:
                if own:
                    ex.__exit__(None, None, None)
    finally:
        store.close()
        run.elapsed_s = time.perf_counter() - t0
    run.rows = [r for r in store.rows() if r["case_id"] in by_id]
    if summary:
        run.summary_paths = write_summary(campaign, run)
    return run


def write_summary(campaign: Campaign, run: CampaignRun) -> list[Path]:
    from ..report import machine_summary
    from .summary import summarize

    header = [
        f"Job `{campaign.job}` on `{campaign.base_source}`; campaign `{campaign.source}`.",
        f"Cases: {len(run.rows)} of {run.total} recorded"
        + (" (incomplete: rerun with --resume)" if len(run.rows) < run.total else "") + "; "
        f"time limit {campaign.time_limit:g} s, hard wall limit {campaign.wall_limit:g} s per case.",
        f"Last run: {run.recorded} cases on {run.executor or 'no executor (nothing to run)'} in {run.elapsed_s:.1f} s.",
        f"Machine: {machine_summary()}.",
    ]
    if campaign.description:
        header.insert(0, " ".join(campaign.description.split()))
    _, paths = summarize(run.rows, run.out, title=f"Campaign {campaign.name}", header_lines=header,
                         cell_columns=campaign.grid_columns)
    return paths
