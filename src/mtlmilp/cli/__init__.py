"""The ``mtlmilp`` command line: one module per subcommand, each with ``register(subparsers)``.

To add a subcommand, write ``cli/NAME.py`` with ``register(subparsers)`` (which adds its
parser and sets ``func=run``, ``run(args) -> int``) and add ``"NAME"`` to :data:`SUBCOMMANDS`.
A listed module that does not exist (yet) is skipped.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from typing import Sequence

from ..errors import MtlMilpError, SolverError, SolverOptionsError

#: Subcommand modules, in the order ``--help`` lists them.
SUBCOMMANDS = ["solve", "rhc", "bench", "demo"]

EXIT_OK = 0
EXIT_BAD_INPUT = 2
EXIT_INFEASIBLE = 3
EXIT_TIME_LIMIT = 4
EXIT_SOLVER_ERROR = 5

EXIT_CODES_HELP = """exit codes:
  0  success (optimal, or feasible when a limit stopped the search)
  2  bad input (unreadable or invalid scenario, bad option); one line on stderr
  3  infeasible: no trajectory satisfies the formula with the required robustness
  4  time limit reached without any solution
  5  solver error (or a solution that failed the robustness/dynamics re-check)"""


class _Parser(argparse.ArgumentParser):
    """argparse with one-line usage errors: ``mtlmilp: error: ...`` and exit code 2."""

    def error(self, message: str):  # noqa: D102 - argparse API
        self.exit(EXIT_BAD_INPUT, f"mtlmilp: error: {message} (see `{self.prog} --help`)\n")


def build_parser() -> argparse.ArgumentParser:
    from .. import __version__

    parser = _Parser(
        prog="mtlmilp",
        description="Optimal controller synthesis from MTL specifications with MILP.",
        epilog=EXIT_CODES_HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"mtlmilp {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name in SUBCOMMANDS:
        module_name = f"{__name__}.{name}"
        try:
            module = importlib.import_module(module_name)
        except ModuleNotFoundError as exc:
            if exc.name == module_name:
                continue  # listed, not written yet
            raise
        module.register(sub)
    return parser


def write_record(record: dict, scenario, destination: str) -> None:
    """Write a result's JSON record (with the scenario's name and source) to a file, or stdout for ``-``."""
    import json

    record = {**record, "scenario": {"name": scenario.name, "source": scenario.source}}
    text = json.dumps(record, indent=2)
    if destination == "-":
        print(text)
    else:
        with open(destination, "w", encoding="utf-8") as fh:
            fh.write(text + "\n")


def error(message: str) -> None:
    """Print the one-line error the CLI uses for every failure."""
    print(f"mtlmilp: error: {' '.join(str(message).split())}", file=sys.stderr)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit code (see :data:`EXIT_CODES_HELP`)."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help, --version, usage errors
        return int(exc.code or 0) if not isinstance(exc.code, str) else EXIT_BAD_INPUT
    if not getattr(args, "func", None):
        parser.print_help(sys.stderr)
        return EXIT_BAD_INPUT
    try:
        return int(args.func(args))
    except SolverOptionsError as exc:
        error(exc)
        return EXIT_BAD_INPUT
    except SolverError as exc:
        error(exc)
        return EXIT_SOLVER_ERROR
    except MtlMilpError as exc:
        error(exc)
        return EXIT_BAD_INPUT
    except OSError as exc:  # FileNotFoundError, PermissionError, ...
        error(f"{exc.strerror or exc}: {exc.filename}" if getattr(exc, "filename", None) else exc)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        error("interrupted")
        return 130
