"""``mtlmilp show NAME``: print a bundled scenario's TOML, to start a scenario of one's own from it."""

from __future__ import annotations

import argparse
import sys

from . import EXIT_OK


def register(subparsers) -> argparse.ArgumentParser:
    from ..scenarios import list_scenarios

    p = subparsers.add_parser(
        "show", help="print a bundled scenario's TOML (start your own from it)",
        description=("Print the TOML file of a bundled scenario, e.g. `mtlmilp show phi1 > mine.toml`, then edit "
                     "it and run `mtlmilp solve mine.toml`. Without a name, list the bundled scenarios."))
    p.add_argument("name", metavar="NAME", nargs="?", default=None,
                   help=f"a bundled scenario ({', '.join(list_scenarios())})")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    from ..scenarios import list_scenarios, scenario_text

    if args.name is None:
        for name in list_scenarios():
            sys.stdout.write(f"{name}\n")
        return EXIT_OK
    sys.stdout.write(scenario_text(args.name))
    return EXIT_OK
