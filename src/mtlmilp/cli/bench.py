"""``mtlmilp bench SUITE``: run a benchmark suite and write ``SUITE.md``, ``SUITE.csv`` and plots."""

from __future__ import annotations

import argparse
from pathlib import Path

from . import EXIT_BAD_INPUT, EXIT_OK, error

SUITE_CHOICES = ("table1", "scaling", "stlpy", "multiagent", "all")

_DESCRIPTION = """\
Run a benchmark suite; every method runs on every case in the same run, under the same
per-solve time limit (a solve it stops is reported as '>LIMIT (limit)').

suites:
  table1   the paper's Table 1: phi1, phi2; encode, open-loop and RHC time (mean ± std), costs, J*
  scaling  seeded obstacle fields: horizon N 20..160 and 1..16 obstacles (--quick: a subset);
           log-log plots of time vs N and vs obstacles
  stlpy    stlpy's six benchmark scenarios (bundled stlpy_*.toml), bnb vs full to the same cost;
           with --peer: stlpy itself (its Gurobi MICP solver) vs bnb and full on stlpy's own
           objectives (max robustness, quadratic cost), values and robustness checked both ways
  multiagent  teams (issue 16): agents that swap sides through a crossing or a doorway, random goal
           assignments among obstacles; 2, 4, 8, 16, 32 agents, N 20 and 40 (--quick: 2-16 agents, N 40);
           bnb vs full on HiGHS and on Gurobi where its licence allows; separation re-checked with numpy
  all      table1, scaling, stlpy, multiagent

methods (--methods, comma separated): bnb, full (Boolean), full-rob (BluSTL's robustness
encoding), critical (Algorithm 1); each runs on every solver of --solvers (bnb and critical on
HiGHS only)."""


def _csv_list(text: str) -> tuple[str, ...]:
    items = tuple(x.strip() for x in text.split(",") if x.strip())
    if not items:
        raise argparse.ArgumentTypeError("expected a comma-separated list")
    return items


def register(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "bench",
        help="run a benchmark suite (table1, scaling, stlpy, multiagent, all) and write tables and plots",
        description=_DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("suite", choices=SUITE_CHOICES, metavar="SUITE", help=", ".join(SUITE_CHOICES))
    p.add_argument("--out", type=Path, default=Path("bench-out"), metavar="DIR",
                   help="output folder (default ./bench-out)")
    p.add_argument("--repeats", type=int, default=None,
                   help="runs per solve (default: table1 10, --quick 3; scaling and stlpy 1)")
    p.add_argument("--methods", type=_csv_list, default=None, metavar="M1,M2",
                   help="methods (default: table1 full-rob,full,critical,bnb; scaling bnb,full,full-rob,critical; "
                        "stlpy bnb,full; multiagent bnb,full,full-gurobi)")
    p.add_argument("--solvers", type=_csv_list, default=("highs",), metavar="S1,S2",
                   help="MILP backends, highs and/or gurobi (default highs)")
    p.add_argument("--time-limit", type=float, default=None, metavar="S",
                   help="seconds per solve (default: table1 60; scaling 60, --quick 20; stlpy 300, --quick 30; "
                        "multiagent 60, --quick 20)")
    p.add_argument("--quick", action="store_true",
                   help="a smaller run: table1 3 repeats, scaling N 20-80 and 1-8 obstacles, stlpy 30 s limit, "
                        "multiagent 2-16 agents at N 40 with a 20 s limit")
    p.add_argument("--horizon", type=int, default=None, metavar="N",
                   help="stlpy only: horizon in steps (= seconds, dt = 1) for every scenario "
                        "(default: each scenario's own)")
    p.add_argument("--peer", action="store_true",
                   help="stlpy only: also build and solve every benchmark with stlpy itself (its Gurobi MICP "
                        "solver) on stlpy's objectives (max robustness; quadratic cost), side by side with bnb and "
                        "full; needs pip install -e \".[peers]\" and gurobipy; writes stlpy_peer.md/.csv")
    p.add_argument("--scheduler", default=None, metavar="serial|local|tcp://HOST:PORT",
                   help="run every solve (table1: every row) as a task with a hard wall limit: serially, on a Dask "
                        "LocalCluster (local, --workers processes of one solver thread each) or on a running "
                        "Dask scheduler (default: every solve in this process, one after the other)")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="worker processes of --scheduler local (default: the CPU count)")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    from ..bench.runner import SUITES, BenchOptions, method_specs, run_suites

    if args.repeats is not None and args.repeats < 1:
        error(f"--repeats must be at least 1, got {args.repeats}")
        return EXIT_BAD_INPUT
    if args.time_limit is not None and not args.time_limit > 0:
        error(f"--time-limit must be positive seconds, got {args.time_limit:g}")
        return EXIT_BAD_INPUT
    if args.horizon is not None and args.horizon < 1:
        error(f"--horizon must be at least one step, got {args.horizon}")
        return EXIT_BAD_INPUT
    try:
        method_specs(args.methods or ("bnb",), args.solvers)
    except ValueError as exc:
        error(exc)
        return EXIT_BAD_INPUT
    if args.peer and args.suite != "stlpy":
        error(f"--peer applies to suite stlpy only, not {args.suite!r}")
        return EXIT_BAD_INPUT
    if args.scheduler is not None and args.suite == "multiagent":
        error("--scheduler applies to the table1, scaling and stlpy suites, not multiagent (its solves run here)")
        return EXIT_BAD_INPUT
    if args.workers is not None and args.scheduler is None:
        error("--workers needs --scheduler local")
        return EXIT_BAD_INPUT
    if args.scheduler is not None:
        from ..campaign.executor import make_executor

        make_executor(args.scheduler, args.workers)  # a bad scheduler/worker count fails before anything runs
    options = BenchOptions(out=args.out, repeats=args.repeats, methods=args.methods, solvers=args.solvers,
                           time_limit=args.time_limit, quick=args.quick, horizon=args.horizon, peer=args.peer,
                           scheduler=args.scheduler, workers=args.workers)
    names = SUITES if args.suite == "all" else (("stlpy_peer",) if args.peer else (args.suite,))
    run_suites(names, options)
    return EXIT_OK
