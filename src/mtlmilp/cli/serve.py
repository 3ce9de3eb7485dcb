"""``mtlmilp serve SCENARIO``: the receding-horizon controller live over a WebSocket, with a page at ``/``."""

from __future__ import annotations

import argparse
import ipaddress
import socket
import sys

from . import EXIT_BAD_INPUT, EXIT_OK, error, warn_unused_regions

#: Ctrl-C, as everywhere in the CLI.
EXIT_INTERRUPTED = 130

LOOPBACK_NAMES = ("localhost",)


def register(subparsers) -> argparse.ArgumentParser:
    from ..control.plants import PLANT_ALIASES, PLANTS
    from ..scenarios import list_scenarios
    from ..solvers.api import METHODS

    p = subparsers.add_parser(
        "serve", help="run the controller live: WebSocket /ws and an interactive page",
        description="Serve a scenario's receding-horizon controller: an interactive page at / and the JSON "
                    "WebSocket protocol at /ws (docs/protocol.md). Binds 127.0.0.1 unless told otherwise; "
                    "any other address needs --token.")
    p.add_argument("scenario", metavar="SCENARIO",
                   help=f"a scenario TOML file or a bundled name ({', '.join(list_scenarios())})")
    p.add_argument("--host", default="127.0.0.1", help="address to bind (default 127.0.0.1: this machine only)")
    p.add_argument("--port", type=int, default=8765, help="TCP port (default 8765; 0 picks a free one)")
    p.add_argument("--plant", choices=(*PLANTS, *PLANT_ALIASES), default="model",
                   help="the simulated plant: the planning model itself (default; 'double_integrator' is an old "
                        "name of it) or the m3pi unicycle")
    p.add_argument("--speed", type=float, default=1.0, help="simulated time per wall-clock second (default 1)")
    p.add_argument("--token", default=None, help="shared secret: clients add ?token=T (required off loopback)")
    p.add_argument("--allow-host", action="append", default=[], metavar="NAME",
                   help="a further name of this machine that requests may carry in Host/Origin (repeatable; "
                        "localhost, loopback addresses and --host are always allowed)")
    p.add_argument("--simulate", action=argparse.BooleanOptionalAction, default=True,
                   help="the server runs the plant in real time (default); --no-simulate waits for a robot's "
                        "`state` messages")
    p.add_argument("--method", choices=tuple(METHODS), default=None, help="synthesis method (default: bnb if available)")
    p.add_argument("--budget", type=float, default=None, metavar="S",
                   help="compute seconds per step (default dt / speed)")
    p.add_argument("--user-regions", type=int, default=4, metavar="K",
                   help="how many regions the clients may draw (default 4)")
    p.set_defaults(func=run)
    return p


def is_loopback(host: str) -> bool:
    if host.lower() in LOOPBACK_NAMES:
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def run(args: argparse.Namespace) -> int:
    try:
        import uvicorn

        from ..serve.app import make_app
    except ImportError as exc:
        error(f"mtlmilp serve needs the `serve` extra ({exc.name} is missing): pip install 'mtlmilp[serve]'")
        return EXIT_BAD_INPUT
    from ..scenarios import load_scenario
    from ..serve.session import LiveSession

    if not 0 <= args.port <= 65535:
        error(f"--port must be in 0..65535, got {args.port}")
        return EXIT_BAD_INPUT
    if args.budget is not None and not args.budget > 0:
        error(f"--budget must be positive seconds, got {args.budget:g}")
        return EXIT_BAD_INPUT
    if not 0 <= args.user_regions <= 16:
        error(f"--user-regions must be in 0..16, got {args.user_regions}")
        return EXIT_BAD_INPUT
    if args.token is not None and len(args.token) < 8:
        error("--token must be at least 8 characters")
        return EXIT_BAD_INPUT
    for name in args.allow_host:
        if not name or any(c in name for c in ":/@?#[] *"):
            error(f"--allow-host takes a host name (no port, scheme or wildcard), got {name!r}")
            return EXIT_BAD_INPUT
    if not is_loopback(args.host):
        print(f"mtlmilp serve: warning: binding {args.host} makes the controller reachable from other machines; "
              "anyone with the token can move the robot", file=sys.stderr)
        if args.token is None:
            error(f"--host {args.host} is not this machine only: give --token T (clients then add ?token=T)")
            return EXIT_BAD_INPUT
    scenario = load_scenario(args.scenario)
    warn_unused_regions(scenario)
    session = LiveSession(scenario, simulate=args.simulate, plant=args.plant, speed=args.speed, method=args.method,
                          budget=args.budget, max_user_regions=args.user_regions)
    if session.problem.system.n_outputs != 2:
        print(f"mtlmilp serve: note: {scenario.name} has {session.problem.system.n_outputs} outputs; the page draws "
              "2-D workspaces only (the WebSocket protocol works for any)", file=sys.stderr)
    family = socket.AF_INET6 if ":" in args.host else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_STREAM)
    try:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        sock.bind((args.host, args.port))
        sock.listen(128)  # connections queue from now on, so the printed address is usable at once
    except OSError as exc:
        sock.close()
        error(f"cannot listen on {args.host}:{args.port}: {exc.strerror or exc}")
        return EXIT_BAD_INPUT
    host, port = sock.getsockname()[:2]
    shown = f"[{host}]" if family == socket.AF_INET6 else host
    query = "?token=<T>" if args.token else ""
    print(f"mtlmilp serve: {scenario.name} at http://{shown}:{port}/{query} (WebSocket /ws; "
          f"{'simulating the ' + args.plant if args.simulate else 'waiting for a robot'}); Ctrl-C stops",
          flush=True)
    from ..serve.protocol import TRANSPORT_MAX_BYTES
    from ..serve.transport import websocket_protocol

    app = make_app(session, args.token, host=args.host, allowed_hosts=args.allow_host)
    config = uvicorn.Config(app, log_level="warning", access_log=False, ws=websocket_protocol(),
                            ws_max_size=TRANSPORT_MAX_BYTES, lifespan="on")
    server = uvicorn.Server(config)
    try:
        server.run(sockets=[sock])
    except KeyboardInterrupt:  # uvicorn shuts down cleanly on Ctrl-C, then re-raises it
        print("mtlmilp serve: stopped", file=sys.stderr)
        return EXIT_INTERRUPTED
    finally:
        sock.close()
    return EXIT_OK
