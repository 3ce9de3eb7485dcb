"""The ASGI application of ``mtlmilp serve``: the page, ``/ws`` and ``/api/run`` (Starlette on uvicorn).

Routes
------
``GET /``            the interactive page (``static/index.html``; no build step)
``GET /static/...``  its script and style
``WS  /ws``          the protocol of ``docs/protocol.md``
``GET /api/run``     the run recorded so far (JSON): executed states and inputs, region changes
``GET /api/world``   the ``world`` message

Safety.  One gate (:class:`Gate`, an ASGI middleware in the manner of Starlette's
``TrustedHostMiddleware`` and ``AuthenticationMiddleware``) stands in front of every route and the
WebSocket handshake: the ``Host`` header must be one of this server's names and a browser's
``Origin`` must name this server too (:class:`HostPolicy`: a page of another site, even one whose
name it made resolve to 127.0.0.1, cannot drive the robot through the user's browser); with a
``token``, every route but ``/static`` needs ``?token=...`` (compared in constant time).

Connections.  Each client has its own reader (the rate limit is a token bucket checked as messages
arrive, before anything else), its own worker (the accepted messages, in order) and its own outbox
(sent by its own task), so a client that floods, solves or stops reading holds up nobody else and
never the real-time loop.  Every message is checked (:mod:`.protocol`); whatever a message does
wrong, the reply is one ``error`` line and the session is unchanged.  uvicorn runs this app with
:mod:`.transport`'s WebSocket protocol, which parses a connection's bytes a slice per event-loop turn
(a flood parsed a read at a time held up every other client for 0.2 s).
"""

from __future__ import annotations

import asyncio
import contextlib
import hmac
import ipaddress
import json
import time
from collections import deque
from collections.abc import Iterable
from importlib import resources
from typing import Any
from urllib.parse import urlsplit

from starlette.applications import Starlette
from starlette.datastructures import Headers, QueryParams
from starlette.middleware import Middleware
from starlette.responses import HTMLResponse, JSONResponse, PlainTextResponse, Response
from starlette.routing import Mount, Route, WebSocketRoute
from starlette.staticfiles import StaticFiles
from starlette.websockets import WebSocket, WebSocketDisconnect

from ..errors import MtlMilpError
from .protocol import RATE_BURST, ProtocolError, RateLimiter, one_line, parse_client_message
from .session import LiveSession

__all__ = ["Gate", "HostPolicy", "LiveServer", "make_app", "split_host"]

#: A client that has not taken a message within this many seconds gets no more broadcasts.
SEND_TIMEOUT_S = 2.0
#: Messages waiting in one client's outbox; a client that lets more pile up (it does not read) is disconnected.
OUTBOX_MAX = 1000
#: Accepted messages of one client waiting to be handled; beyond it a message gets a ``busy`` error.
INBOX_MAX = RATE_BURST
#: Names that always mean this machine (addresses are judged as addresses: every loopback one is).
LOOPBACK_NAMES = ("localhost",)
#: Bound to one of these, the server answers on every address of the machine.
WILDCARD_ADDRESSES = ("0.0.0.0", "::")


# --- who may talk to the server -----------------------------------------------------------------

def split_host(value: str | None) -> tuple[str, str | None] | None:
    """``(host, port)`` of a ``Host`` value (``name``, ``name:port``, ``[v6]``, ``[v6]:port``, lower case,
    brackets and a final dot dropped); ``None`` when it is malformed."""
    if not value:
        return None
    value = value.strip().lower()
    if value.startswith("["):
        end = value.find("]")
        if end < 0:
            return None
        host, rest = value[1:end], value[end + 1:]
        if rest and not rest.startswith(":"):
            return None
        port = rest[1:] or None
        try:
            ipaddress.IPv6Address(host)
        except ValueError:
            return None
    else:
        host, _, port = value.partition(":")
        port = port or None
        if not host or any(c in host for c in "/@?#[] "):
            return None
    if port is not None and not (port.isdigit() and len(port) <= 5):
        return None
    return host.rstrip("."), port


def _address(host: str):
    try:
        return ipaddress.ip_address(host)
    except ValueError:
        return None


class HostPolicy:
    """Which ``Host`` and ``Origin`` values name this server: the defence against DNS rebinding.

    A page of another site can make its own name resolve to 127.0.0.1 (DNS rebinding); the browser
    then sends that name in ``Host`` and in ``Origin``, so comparing the two proves nothing.  A
    request is served only when its ``Host`` is one of this server's own names: ``localhost``, a
    loopback address, the address it is bound to, the names given with ``--allow-host``, and, when
    bound to every address (``0.0.0.0``, ``::``), any IP address (an address is not a name, it cannot
    be rebound).  An ``Origin`` (which browsers send; robots and scripts need not) must be an
    ``http``/``https`` origin whose host is allowed by the same rule and whose port is the ``Host``'s.
    """

    def __init__(self, bound: str | None = None, names: Iterable[str] = ()) -> None:
        self.bound = (bound or "127.0.0.1").strip("[]").lower()
        self.names = {n.lower().rstrip(".") for n in (*LOOPBACK_NAMES, self.bound, *names)}
        self.any_address = self.bound in WILDCARD_ADDRESSES

    def allows(self, host: str) -> bool:
        if host in self.names:
            return True
        address = _address(host)
        if address is None:
            return False
        return address.is_loopback or self.any_address or address == _address(self.bound)

    def shown(self) -> str:
        extra = " (and any address)" if self.any_address else ""
        return ", ".join(sorted(self.names | {"127.0.0.1", "::1"})) + extra

    def refusal(self, headers: Headers) -> tuple[int, str] | None:
        """``(HTTP status, one-line reason)`` when a request must be refused, else ``None``."""
        host = split_host(headers.get("host"))
        if host is None:
            return 400, "refused: the request has no valid Host header"
        if not self.allows(host[0]):
            return 400, (f"refused: Host {host[0]!r} is not a name of this server ({self.shown()}); "
                         "a name of your own needs `mtlmilp serve --allow-host NAME`")
        origin = headers.get("origin")
        if origin is None:
            return None
        try:
            parts = urlsplit(origin)
            o_host, o_port = (parts.hostname or "").rstrip("."), parts.port
        except ValueError:
            return 403, "refused: the Origin header is malformed"
        if parts.scheme not in ("http", "https") or not self.allows(o_host):
            return 403, f"refused: a page of another site ({one_line(origin)[:80]}) may not use this server"
        if o_port != (int(host[1]) if host[1] else None):
            return 403, f"refused: the page's origin ({one_line(origin)[:80]}) is another port than this server's"
        return None


class Gate:
    """ASGI middleware in front of every route and the WebSocket handshake: :class:`HostPolicy`, then the token.

    A refused HTTP request gets its status (400 Host, 403 Origin, 401 token) with a one-line reason
    (JSON under ``/api``); a refused handshake gets the same as an HTTP response where the server
    supports the WebSocket denial response (uvicorn does), a close with code 1008 otherwise.
    """

    def __init__(self, app, policy: HostPolicy, token: str | None = None) -> None:
        self.app, self.policy, self.token = app, policy, token

    def refusal(self, scope) -> tuple[int, str] | None:
        found = self.policy.refusal(Headers(scope=scope))
        if found is not None or self.token is None or scope.get("path", "").startswith("/static/"):
            return found
        given = QueryParams(scope.get("query_string", b"").decode("latin-1")).get("token", "")
        if hmac.compare_digest(given.encode(), self.token.encode()):
            return None
        return 401, "a token is needed: open /?token=..."

    async def __call__(self, scope, receive, send) -> None:
        if scope["type"] not in ("http", "websocket"):
            await self.app(scope, receive, send)
            return
        found = self.refusal(scope)
        if found is None:
            await self.app(scope, receive, send)
            return
        status, text = found
        response: Response = (JSONResponse({"error": text}, status_code=status)
                              if scope.get("path", "").startswith("/api/")
                              else PlainTextResponse(text + "\n", status_code=status))
        if scope["type"] == "websocket" and "websocket.http.response" not in scope.get("extensions", {}):
            await send({"type": "websocket.close", "code": 1008})
            return
        await response(scope, receive, send)


# --- one client --------------------------------------------------------------------------------

class Connection:
    """One client's outbox, sent in order by its own task, and its rate limiter.

    The outbox holds ``[text, times]`` entries, so that a flood's identical ``rate limit`` replies
    take one entry however long the flood (one reply per refused message all the same).
    """

    def __init__(self, ws: WebSocket, limiter: RateLimiter) -> None:
        self.ws = ws
        self.limiter = limiter
        self.outbox: deque[list] = deque()
        self.inbox: asyncio.Queue = asyncio.Queue(maxsize=INBOX_MAX)
        self.ready = asyncio.Event()
        self.watching = True  # gets broadcasts (until a send times out)
        self.closed = self.overflowed = False

    def push(self, text: str) -> None:
        """Queue a message for this client (never waits)."""
        if self.closed:
            return
        last = self.outbox[-1] if self.outbox else None
        if last is not None and last[0] is text:
            last[1] += 1
        else:
            self.outbox.append([text, 1])
        if len(self.outbox) > OUTBOX_MAX:  # it does not read: let it go rather than hold its backlog
            self.closed = self.overflowed = True
            self.outbox.clear()
        self.ready.set()

    async def send_loop(self) -> None:
        while not self.closed:
            await self.ready.wait()
            self.ready.clear()
            while self.outbox and not self.closed:
                entry = self.outbox[0]
                entry[1] -= 1
                if entry[1] == 0:
                    self.outbox.popleft()
                try:
                    await asyncio.wait_for(self.ws.send_text(entry[0]), timeout=SEND_TIMEOUT_S)
                except asyncio.TimeoutError:
                    self.watching = False  # a stalled viewer gets no more broadcasts; its own replies still go
                except (WebSocketDisconnect, RuntimeError, OSError):
                    self.closed = True
                    return
        if self.overflowed:
            with contextlib.suppress(Exception):
                await asyncio.wait_for(self.ws.close(code=1008, reason="not reading its replies"), SEND_TIMEOUT_S)


class LiveServer:
    """The session, its connected clients and the real-time loop of simulate mode."""

    def __init__(self, session: LiveSession, clock=time.monotonic) -> None:
        self.session = session
        self.clock = clock  # of the rate limiters (a test may stop it)
        self.clients: set[Connection] = set()
        self.wake = asyncio.Event()  # the loop waits on it while paused, finished or unwatched
        self.restart = asyncio.Event()  # a pause, resume or reset cuts the current tick short
        self.loop_task: asyncio.Task | None = None
        self.steps_pushed = 0
        self.rate_text = self.dumps({"type": "error", "message": RateLimiter().refusal()})
        self.busy_text = self.dumps({"type": "error", "message": f"busy: {INBOX_MAX} messages of this client "
                                                                 "are waiting to be handled; message dropped"})

    # --- sending (never waits: each client's own task sends its outbox) ------------------------
    @staticmethod
    def dumps(message: dict) -> str:
        return json.dumps(message, allow_nan=False)

    def send(self, conn: Connection, message: dict) -> None:
        conn.push(self.dumps(message))

    def broadcast(self, message: dict, skip: Connection | None = None) -> None:
        text = self.dumps(message)
        for conn in list(self.clients):
            if conn is not skip and conn.watching:
                conn.push(text)

    def error(self, conn: Connection, text: str, msg: Any = None) -> None:
        reply: dict[str, Any] = {"type": "error", "message": one_line(text)}
        if isinstance(msg, dict):
            if isinstance(msg.get("type"), str) and len(msg["type"]) <= 16:
                reply["of"] = msg["type"]
            tag = msg.get("id")
            if isinstance(tag, (str, int)) and not isinstance(tag, bool) and len(str(tag)) <= 64:
                reply["id"] = tag
        self.send(conn, reply)

    # --- the simulated plant in real time -----------------------------------------------------
    async def simulate_loop(self) -> None:
        """Every ``dt / speed`` seconds: one controller step on the simulated plant, pushed to all clients.

        A step is due one period after the previous one was due; a step that overran its tick delays the
        next (no catching up).  A pause and a resume leave the schedule alone (a client toggling them
        cannot make the plant run faster than real time); a reset starts the new run at once.
        """
        s = self.session
        period = s.dt / s.speed
        due = time.perf_counter()
        while True:
            if s.paused or s.finished or not self.clients:  # the plant moves while someone watches
                self.wake.clear()
                await self.wake.wait()
                due = max(due, time.perf_counter())  # a step due during a short pause is still due then
                continue
            delay = due - time.perf_counter()
            if delay > 0:
                try:
                    await asyncio.wait_for(self.restart.wait(), timeout=delay)
                    self.restart.clear()
                    due = time.perf_counter()  # a reset: the new run starts now
                except asyncio.TimeoutError:
                    pass
                continue  # paused meanwhile? look again
            self.restart.clear()
            reply = await asyncio.to_thread(s.simulate_step)
            if reply is not None:
                self.steps_pushed += 1
                self.broadcast(reply)
                if s.finished or reply["regions_changed"]:
                    self.broadcast(s.world())
            due = max(due + period, time.perf_counter())
            if self.restart.is_set():  # reset during the step
                self.restart.clear()
                due = time.perf_counter()

    async def startup(self) -> None:
        if self.session.simulate:
            self.loop_task = asyncio.create_task(self.simulate_loop())

    async def shutdown(self) -> None:
        if self.loop_task is not None:
            self.loop_task.cancel()
            try:
                await self.loop_task
            except (asyncio.CancelledError, Exception):  # noqa: BLE001 - shutting down
                pass

    def poke(self, restart: bool = False) -> None:
        """Wake the loop after a resume; ``restart``: a reset, so the new run's first step is due now."""
        self.wake.set()
        if restart:
            self.restart.set()

    # --- messages ---------------------------------------------------------------------------
    async def handle(self, conn: Connection, raw: str | bytes) -> None:
        msg = None
        try:
            msg = parse_client_message(raw)
            kind = msg["type"]
            s = self.session
            tag = msg.get("id")
            ack: dict[str, Any] = {"type": "ack", "of": kind}
            if tag is not None:
                ack["id"] = tag
            changed = True
            if kind == "state":
                reply = await asyncio.to_thread(s.robot_step, float(msg["t"]), msg["x"], tag)
                self.send(conn, reply)
                if s.finished or reply["regions_changed"]:
                    self.broadcast(s.world())
                # viewers (the page) see the robot's steps too
                self.broadcast({k: v for k, v in reply.items() if k != "id"}, skip=conn)
                return
            if kind == "region":
                ack["name"] = msg["name"]
                ack["message"] = await asyncio.to_thread(s.set_region, msg)
            elif kind == "remove":
                ack["name"] = msg["name"]
                ack["message"] = await asyncio.to_thread(s.remove_region, msg["name"])
            elif kind == "reset":
                await asyncio.to_thread(s.reset)
                ack["message"] = "back to t = 0"
                self.poke(restart=True)
            elif kind == "pause":
                paused = bool(msg.get("paused", True))
                # a pause of a paused run (or a resume of a running one) changes nothing: no early tick
                changed = paused != s.paused
                if changed:
                    s.set_paused(paused)
                    self.poke()
                ack["message"] = ("paused" if paused else "resumed") if changed else \
                    ("already paused" if paused else "already running")
            self.send(conn, ack)
            world = s.world()
            if changed:
                self.broadcast(world)
            else:
                self.send(conn, world)
        except ProtocolError as exc:
            self.error(conn, str(exc), msg)
        except MtlMilpError as exc:
            self.error(conn, f"refused: {exc}", msg)
        except Exception as exc:  # noqa: BLE001 - a bug of ours must not take the server down
            self.error(conn, f"internal error: {type(exc).__name__}: {exc}", msg)

    async def work(self, conn: Connection) -> None:
        """One client's accepted messages, one at a time and in order, one per turn of the event loop.

        Neither ``inbox.get()`` with messages waiting nor a message handled without a solve (a pause, a
        region) gives up the loop, so without the explicit turn a burst of 100 accepted pauses, each
        building and broadcasting the world, ran as one 40-50 ms step while the other clients waited.
        """
        while True:
            raw = await conn.inbox.get()
            await self.handle(conn, raw)
            await asyncio.sleep(0)

    async def websocket(self, ws: WebSocket) -> None:
        """Read one client: the rate limit is checked on arrival, so a message waiting behind a slow one
        (a solve) is judged by when it came, and a flood is refused while it floods, not later."""
        await ws.accept()
        conn = Connection(ws, RateLimiter(clock=self.clock))
        tasks = [asyncio.create_task(conn.send_loop()), asyncio.create_task(self.work(conn))]
        self.clients.add(conn)
        self.wake.set()
        try:
            self.send(conn, self.session.world())
            while not conn.closed:
                event = await ws.receive()
                if event["type"] == "websocket.disconnect":
                    break
                raw = event.get("text")
                if raw is None:
                    raw = event.get("bytes") or b""
                if not conn.limiter.allow():
                    conn.push(self.rate_text)
                else:
                    try:
                        conn.inbox.put_nowait(raw)
                    except asyncio.QueueFull:
                        conn.push(self.busy_text)
                await asyncio.sleep(0)  # one message per turn: the other clients and the loop go on
        except (WebSocketDisconnect, RuntimeError):  # RuntimeError: it was closed for not reading
            pass
        finally:
            self.clients.discard(conn)
            conn.closed = True
            for task in tasks:
                task.cancel()
            for task in tasks:
                with contextlib.suppress(asyncio.CancelledError, Exception):
                    await task


def _static(name: str) -> str:
    return resources.files("mtlmilp.serve").joinpath("static").joinpath(name).read_text(encoding="utf-8")


def make_app(session: LiveSession, token: str | None = None, *, host: str | None = None,
             allowed_hosts: Iterable[str] = (), clock=time.monotonic) -> Starlette:
    """The Starlette application serving ``session`` (see the module docstring).

    ``host`` is the address the server is bound to (default 127.0.0.1) and ``allowed_hosts`` further
    names of it (``--allow-host``): the ``Host`` and ``Origin`` a request may carry (:class:`HostPolicy`).
    """
    server = LiveServer(session, clock=clock)

    async def page(request):
        return HTMLResponse(_static("index.html"), headers={"Cache-Control": "no-store"})

    async def run(request):
        return JSONResponse(session.run_record())

    async def world(request):
        return JSONResponse(session.world())

    @contextlib.asynccontextmanager
    async def lifespan(_app):
        await server.startup()
        try:
            yield
        finally:
            await server.shutdown()

    static_dir = str(resources.files("mtlmilp.serve").joinpath("static"))
    app = Starlette(
        routes=[Route("/", page), Route("/api/run", run), Route("/api/world", world),
                WebSocketRoute("/ws", server.websocket), Mount("/static", StaticFiles(directory=static_dir))],
        middleware=[Middleware(Gate, policy=HostPolicy(host, allowed_hosts), token=token)],
        lifespan=lifespan,
    )
    app.state.live = server
    return app
