"""``mtlmilp sweep CAMPAIGN``: run a campaign of cases (serially or on Dask) into ``DIR/results.csv`` + summary."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from . import EXIT_OK, error

EXIT_INTERRUPTED = 130

_DESCRIPTION = """\
Run every case of a campaign file - a base scenario, a grid of overrides, optional seeded random
worlds, the job (solve | rhc), a per-case time limit and a repeat count; see mtlmilp.campaign.spec -
and write one row per case to DIR/results.csv as each finishes (flushed, so an interrupt loses
nothing), then DIR/summary.md with success rates (95 % Wilson interval), time percentiles per
method and cost ratios to the best method per grid cell, and plots.

Each case runs in a child process killed at the campaign's hard wall limit; a case that errors,
crashes or hits a limit is recorded as such and the campaign goes on.  --resume skips the cases
already in DIR/results.csv (matched by a stable case id).  A campaign has at most 100000 cases.

Fewer cases: --only KEY=VALUE runs the cases with that value in that column (method, solver, encoding,
a grid key, seed, repeat; --only seed=3 --only seed=4 runs both seeds, --only method=bnb --only seed=3
one case per other grid value), --only ID one case by its id in results.csv; --limit N runs the first N
cases still to run.  Run the same command with --resume for the next ones, or without --only/--limit
(and with --resume) for all the rest.

schedulers:
  local             a Dask LocalCluster on 127.0.0.1: --workers processes, one solver thread each
                    (the default when Dask is installed: pip install 'mtlmilp[dask]')
  tcp://HOST:PORT   a running Dask scheduler; every worker needs mtlmilp installed
  serial            one case after the other in this process's own child process
                    (the default without Dask)"""


def register(subparsers) -> argparse.ArgumentParser:
    from ..campaign import list_campaigns

    p = subparsers.add_parser(
        "sweep", help="run a campaign of solves or receding-horizon runs (serially or on Dask)",
        description=_DESCRIPTION, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("campaign", metavar="CAMPAIGN",
                   help=f"a campaign TOML file or a bundled campaign ({', '.join(list_campaigns())})")
    p.add_argument("--scheduler", default=None, metavar="local|serial|tcp://HOST:PORT",
                   help="where the cases run (default: local with Dask installed, else serial)")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="worker processes of the local cluster (default: the CPU count)")
    p.add_argument("--out", type=Path, default=None, metavar="DIR",
                   help="output folder (default ./sweep-out/NAME)")
    p.add_argument("--resume", action="store_true",
                   help="continue the campaign in DIR: skip the cases already in DIR/results.csv")
    p.add_argument("--only", action="append", default=[], metavar="KEY=VALUE|ID",
                   help="run only the cases with this value in this column (or this case id); repeatable: "
                        "one key's values are alternatives, different keys must all hold")
    p.add_argument("--limit", type=_count, default=None, metavar="N",
                   help="run at most N of the cases still to run, in campaign order (--resume runs the next N)")
    p.set_defaults(func=run)
    return p


def _count(text: str) -> int:
    """``--limit``'s value: a whole number >= 1 (argparse turns the ValueError into a one-line usage error)."""
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number of cases, got {text!r}") from None
    if n < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {n}")
    return n


def run(args: argparse.Namespace) -> int:
    from ..campaign import load_campaign, run_campaign
    from ..campaign.executor import make_executor

    import signal

    # Ctrl-C (or kill -INT) stops the campaign cleanly even when started in the background by a shell
    # that ignores SIGINT for background jobs: what was recorded stays, --resume does the rest
    signal.signal(signal.SIGINT, signal.default_int_handler)
    campaign = load_campaign(args.campaign)
    out = args.out if args.out is not None else Path("sweep-out") / campaign.name
    make_executor(args.scheduler, args.workers)  # a bad --scheduler/--workers fails before anything starts

    def announce(text: str) -> None:
        print(text, file=sys.stderr, flush=True)

    try:
        result = run_campaign(campaign, out, scheduler=args.scheduler, workers=args.workers, resume=args.resume,
                              announce=announce, only=args.only, limit=args.limit)
    except KeyboardInterrupt:  # while the executor starts or stops, or the summary is written (the loop stops itself)
        error(f"interrupted: the cases recorded so far stay in {out / 'results.csv'}; run the same command with "
              "--resume to finish")
        return EXIT_INTERRUPTED
    if result.interrupted:
        error(f"interrupted: {result.skipped + result.recorded} of {result.total} cases are recorded in "
              f"{out / 'results.csv'}; run the same command with --resume to finish")
        return EXIT_INTERRUPTED
    print(_report(result, narrowed=bool(args.only) or args.limit is not None))
    if result.lost:
        error(f"{len(result.lost)} cases were not recorded (the executor lost them: {result.lost[0]}); "
              "run again with --resume")
        return EXIT_INTERRUPTED
    return EXIT_OK


def _report(result, narrowed: bool = False) -> str:
    from ..campaign.summary import SummaryTables

    rows = result.rows
    tables = SummaryTables(rows, [])
    lines = [f"{result.campaign.name}: {len(rows)} of {result.total} cases recorded "
             f"({result.recorded} run now in {result.elapsed_s:.1f} s on {result.executor or 'nothing'})"]
    for _, method, n, k, rate, lo, hi, counts in tables.success():
        lines.append(f"  {method:<14} success {k}/{n} = {100 * rate:5.1f} % (95 % CI {100 * lo:.1f}-{100 * hi:.1f} %)"
                     f"  {', '.join(f'{s} {c}' for s, c in counts.items())}")
    left = result.total - len(rows)
    if left:
        lines.append(f"{left} of {result.total} cases not run yet: run the same command with --resume"
                     + (" (without --only and --limit for all of them)" if narrowed else ""))
    lines += [f"wrote {p}" for p in [result.out / "results.csv", *result.summary_paths]]
    return "\n".join(lines)
