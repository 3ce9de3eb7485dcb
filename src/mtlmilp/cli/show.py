"""``mtlmilp show NAME``: print a bundled scenario's or campaign's TOML, to start one of one's own from it."""

from __future__ import annotations

import argparse
import sys

from . import EXIT_OK


def register(subparsers) -> argparse.ArgumentParser:
    from ..campaign import list_campaigns
    from ..scenarios import list_scenarios

    p = subparsers.add_parser(
        "show", help="print a bundled scenario's or campaign's TOML (start your own from it)",
        description=("Print the TOML file of a bundled scenario or campaign, e.g. `mtlmilp show phi1 > mine.toml`, "
                     "then edit it and run `mtlmilp solve mine.toml` (a campaign: `mtlmilp sweep mine.toml`). "
                     "Without a name, list the bundled scenarios on stdout, one a line, then the bundled "
                     "campaigns, each followed by '(campaign)'."))
    p.add_argument("name", metavar="NAME", nargs="?", default=None,
                   help=f"a bundled scenario ({', '.join(list_scenarios())}) or campaign "
                        f"({', '.join(list_campaigns())})")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    from ..campaign import list_campaigns
    from ..campaign.spec import campaign_text
    from ..errors import ScenarioError
    from ..scenarios import list_scenarios, scenario_text

    if args.name is None:
        for name in list_scenarios():
            sys.stdout.write(f"{name}\n")
        for name in list_campaigns():
            sys.stdout.write(f"{name} (campaign)\n")
        return EXIT_OK
    if args.name in list_campaigns() and args.name not in list_scenarios():
        sys.stdout.write(campaign_text(args.name))
        return EXIT_OK
    try:
        text = scenario_text(args.name)
    except ScenarioError as exc:
        raise ScenarioError(f"{exc}; bundled campaigns: {', '.join(list_campaigns())}") from None
    sys.stdout.write(text)
    return EXIT_OK
