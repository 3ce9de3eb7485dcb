"""The ASGI application of ``mtlmilp serve``: the page, ``/ws`` and ``/api/run`` (Starlette on uvicorn).

Routes
------
``GET /``            the interactive page (``static/index.html``; no build step)
``GET /static/...``  its script and style
``WS  /ws``          the protocol of ``docs/protocol.md``
``GET /api/run``     the run recorded so far (JSON): executed states and inputs, region changes
``GET /api/world``   the ``world`` message

Safety.  With a ``token`` every route but ``/static`` needs ``?token=...`` (compared in constant
time).  A WebSocket handshake whose ``Origin`` is not this server's own host is refused, so a
web page on another site cannot drive the robot through the user's browser.  Every message is
checked (:mod:`.protocol`); whatever a message does wrong, the reply is one ``error`` line and
the session is unchanged.
"""

from __future__ import annotations

import asyncio
import contextlib
import hmac
import json
import time
from importlib import resources
from typing import Any
from urllib.parse import urlsplit

from starlette.applications import Starlette
from starlette.responses import HTMLResponse, JSONResponse, Response
from starlette.routing import Mount, Route, WebSocketRoute
from starlette.staticfiles import StaticFiles
from starlette.websockets import WebSocket, WebSocketDisconnect

from ..errors import MtlMilpError
from .protocol import ProtocolError, RateLimiter, one_line, parse_client_message
from .session import LiveSession

__all__ = ["LiveServer", "make_app"]

#: A client that has not taken a message within this many seconds is dropped (the loop goes on).
SEND_TIMEOUT_S = 2.0


class LiveServer:
    """The session, its connected clients and the real-time loop of simulate mode."""

    def __init__(self, session: LiveSession, token: str | None = None) -> None:
        self.session = session
        self.token = token
        self.clients: set[WebSocket] = set()
        self.wake = asyncio.Event()  # the loop waits on it while paused, finished or unwatched
        self.restart = asyncio.Event()  # a pause, resume or reset cuts the current tick short
        self.loop_task: asyncio.Task | None = None
        self.steps_pushed = 0

    # --- access -----------------------------------------------------------------------------
    def authorised(self, params) -> bool:
        if self.token is None:
            return True
        given = params.get("token", "")
        return hmac.compare_digest(given.encode(), self.token.encode())

    @staticmethod
    def same_origin(ws: WebSocket) -> bool:
        origin = ws.headers.get("origin")
        if origin is None:  # not a browser: robots and scripts send no Origin
            return True
        host = ws.headers.get("host", "")
        try:
            return urlsplit(origin).netloc.lower() == host.lower()
        except ValueError:
            return False

    # --- sending ----------------------------------------------------------------------------
    async def send_text(self, ws: WebSocket, text: str) -> None:
        """Send, or drop the client: one that does not read within SEND_TIMEOUT_S must not stall the loop."""
        try:
            await asyncio.wait_for(ws.send_text(text), timeout=SEND_TIMEOUT_S)
        except (WebSocketDisconnect, RuntimeError, OSError, asyncio.TimeoutError):
            self.clients.discard(ws)

    async def send(self, ws: WebSocket, message: dict) -> None:
        await self.send_text(ws, json.dumps(message, allow_nan=False))

    async def broadcast(self, message: dict, skip: WebSocket | None = None) -> None:
        text = json.dumps(message, allow_nan=False)
        for ws in list(self.clients):
            if ws is not skip:
                await self.send_text(ws, text)

    async def error(self, ws: WebSocket, text: str, msg: Any = None) -> None:
        reply: dict[str, Any] = {"type": "error", "message": one_line(text)}
        if isinstance(msg, dict):
            if isinstance(msg.get("type"), str) and len(msg["type"]) <= 16:
                reply["of"] = msg["type"]
            tag = msg.get("id")
            if isinstance(tag, (str, int)) and not isinstance(tag, bool) and len(str(tag)) <= 64:
                reply["id"] = tag
        await self.send(ws, reply)

    # --- the simulated plant in real time -----------------------------------------------------
    async def simulate_loop(self) -> None:
        """Every ``dt / speed`` seconds: one controller step on the simulated plant, pushed to all clients."""
        s = self.session
        period = s.dt / s.speed
        next_tick = time.perf_counter()
        while True:
            if s.paused or s.finished or not self.clients:  # the plant moves while someone watches
                self.wake.clear()
                await self.wake.wait()
                next_tick = time.perf_counter()
                continue
            reply = await asyncio.to_thread(s.simulate_step)
            if reply is not None:
                self.steps_pushed += 1
                await self.broadcast(reply)
                if s.finished or reply["regions_changed"]:
                    await self.broadcast(s.world())
            next_tick += period
            delay = next_tick - time.perf_counter()
            if delay < 0:  # a step overran its tick: start the next one now, without catching up
                next_tick = time.perf_counter()
                delay = 0.0
            try:
                await asyncio.wait_for(self.restart.wait(), timeout=delay)
                self.restart.clear()
                next_tick = time.perf_counter()
            except asyncio.TimeoutError:
                pass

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

    def poke(self) -> None:
        """Wake the loop after a pause, resume or reset."""
        self.wake.set()
        self.restart.set()

    # --- messages ---------------------------------------------------------------------------
    async def handle(self, ws: WebSocket, raw: str | bytes) -> None:
        msg = None
        try:
            msg = parse_client_message(raw)
            kind = msg["type"]
            s = self.session
            tag = msg.get("id")
            ack: dict[str, Any] = {"type": "ack", "of": kind}
            if tag is not None:
                ack["id"] = tag
            if kind == "state":
                reply = await asyncio.to_thread(s.robot_step, float(msg["t"]), msg["x"], tag)
                await self.send(ws, reply)
                if s.finished or reply["regions_changed"]:
                    await self.broadcast(s.world())
                # viewers (the page) see the robot's steps too
                await self.broadcast({k: v for k, v in reply.items() if k != "id"}, skip=ws)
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
                self.poke()
            elif kind == "pause":
                paused = bool(msg.get("paused", True))
                s.set_paused(paused)
                ack["message"] = "paused" if paused else "resumed"
                self.poke()
            await self.send(ws, ack)
            await self.broadcast(s.world())
        except ProtocolError as exc:
            await self.error(ws, str(exc), msg)
        except MtlMilpError as exc:
            await self.error(ws, f"refused: {exc}", msg)
        except Exception as exc:  # noqa: BLE001 - a bug of ours must not take the server down
            await self.error(ws, f"internal error: {type(exc).__name__}: {exc}", msg)

    async def websocket(self, ws: WebSocket) -> None:
        if not self.authorised(ws.query_params) or not self.same_origin(ws):
            await ws.close(code=1008)
            return
        await ws.accept()
        self.clients.add(ws)
        self.wake.set()
        limiter = RateLimiter()
        try:
            await self.send(ws, self.session.world())
            while True:
                event = await ws.receive()
                if event["type"] == "websocket.disconnect":
                    break
                raw = event.get("text")
                if raw is None:
                    raw = event.get("bytes") or b""
                if not limiter.allow():
                    await self.error(ws, f"rate limit: more than {limiter.rate:g} messages/s "
                                         f"(bursts of {limiter.burst:g}); message dropped")
                    continue
                await self.handle(ws, raw)
        except WebSocketDisconnect:
            pass
        finally:
            self.clients.discard(ws)


def _static(name: str) -> str:
    return resources.files("mtlmilp.serve").joinpath("static").joinpath(name).read_text(encoding="utf-8")


def make_app(session: LiveSession, token: str | None = None) -> Starlette:
    """The Starlette application serving ``session`` (see the module docstring)."""
    server = LiveServer(session, token)

    async def page(request):
        if not server.authorised(request.query_params):
            return Response("a token is needed: open /?token=...\n", status_code=401, media_type="text/plain")
        return HTMLResponse(_static("index.html"), headers={"Cache-Control": "no-store"})

    async def run(request):
        if not server.authorised(request.query_params):
            return JSONResponse({"error": "a token is needed"}, status_code=401)
        return JSONResponse(session.run_record())

    async def world(request):
        if not server.authorised(request.query_params):
            return JSONResponse({"error": "a token is needed"}, status_code=401)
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
        lifespan=lifespan,
    )
    app.state.live = server
    return app
