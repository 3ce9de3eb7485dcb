"""The serve transport parses a flood a slice at a time (issue 27: another client's worst reply under a flood).

uvicorn's sans-I/O WebSocket protocol parsed everything one socket read brought (up to 256 KiB, ~6,000
small frames) in one event-loop callback: 0.21-0.25 s during which no other client was served
(benchmarks/bench_serve_flood.py).  :class:`SlicedWebSocketProtocol` parses at most ``SLICE_BYTES`` per
turn and only while the application keeps up.  These tests check the behaviour, not the timing: a read
of thousands of frames is parsed in slices, in order, with other tasks running between the slices and
the socket not read meanwhile; every frame reaches the application exactly once; the server
``mtlmilp serve`` starts uses it.  And a client's worker handles its accepted messages one per turn
(a burst of 100 accepted pauses ran as one step of the event loop).
"""

from __future__ import annotations

import asyncio

import pytest

pytest.importorskip("uvicorn")
from websockets.client import ClientProtocol  # noqa: E402
from websockets.frames import Frame, Opcode  # noqa: E402
from websockets.uri import parse_uri  # noqa: E402

from mtlmilp.serve import transport  # noqa: E402
from mtlmilp.serve.transport import QUEUE_MAX, SLICE_BYTES, SlicedWebSocketProtocol, websocket_protocol  # noqa: E402

pytestmark = pytest.mark.skipif(SlicedWebSocketProtocol is None, reason="uvicorn without the sans-I/O protocol")


class FakeTransport:
    """What the protocol calls on an asyncio transport, with the reading state recorded."""

    def __init__(self) -> None:
        self.reading = True
        self.pauses = self.resumes = 0
        self.written = bytearray()
        self.closing = False

    def get_extra_info(self, name, default=None):
        return default

    def write(self, data: bytes) -> None:
        self.written += data

    def pause_reading(self) -> None:
        self.reading = False
        self.pauses += 1

    def resume_reading(self) -> None:
        self.reading = True
        self.resumes += 1

    def is_closing(self) -> bool:
        return self.closing

    def close(self) -> None:
        self.closing = True


def _handshake_and_frames(texts: list[str]) -> bytes:
    client = ClientProtocol(parse_uri("ws://127.0.0.1:8765/ws"))
    client.send_request(client.connect())
    request = b"".join(client.data_to_send())
    frames = b"".join(Frame(Opcode.TEXT, t.encode()).serialize(mask=True) for t in texts)
    return request + frames


def _protocol(app):
    import uvicorn
    from uvicorn.server import ServerState

    config = uvicorn.Config(app, ws=SlicedWebSocketProtocol, log_level="warning")
    config.load()
    return SlicedWebSocketProtocol(config=config, server_state=ServerState(), app_state={},
                                   _loop=asyncio.get_running_loop())


def test_one_read_of_thousands_of_frames_is_parsed_in_slices_in_order():
    texts = [f'{{"type": "remove", "name": "nothing", "id": {k}}}' for k in range(6000)]
    data = _handshake_and_frames(texts)
    assert len(data) > 60 * SLICE_BYTES  # one read as a flood brings it (asyncio reads up to 256 KiB)

    async def scenario():
        received: list[str] = []
        everything = asyncio.Event()
        queued_at_most = [0]

        async def app(scope, receive, send):
            assert (await receive())["type"] == "websocket.connect"
            await send({"type": "websocket.accept"})
            while True:
                queued_at_most[0] = max(queued_at_most[0], proto.queue.qsize())
                message = await receive()
                if message["type"] == "websocket.disconnect":
                    return
                received.append(message["text"])
                if len(received) == len(texts):
                    everything.set()
                await asyncio.sleep(0)  # as the server's reader does: one message per turn

        proto = _protocol(app)
        fake = FakeTransport()
        proto.connection_made(fake)
        proto.data_received(data)
        # the one callback parsed one slice: the handshake and a few frames, the rest waits, unread
        assert proto.queue.qsize() <= SLICE_BYTES // 40 and len(proto.backlog) >= len(data) - SLICE_BYTES
        assert not fake.reading

        turns = 0
        read_again_before_the_end = []

        async def other_client():  # another task: it gets turns while the flood is parsed
            nonlocal turns
            while not everything.is_set():
                turns += 1
                if fake.reading and proto.backlog:
                    read_again_before_the_end.append(len(proto.backlog))
                await asyncio.sleep(0)

        await asyncio.wait_for(asyncio.gather(everything.wait(), other_client()), timeout=60)
        await asyncio.sleep(0)
        return received, turns, queued_at_most[0], read_again_before_the_end, fake, proto

    received, turns, queued, read_early, fake, proto = asyncio.run(scenario())
    assert received == texts  # every frame once, in the order sent
    assert turns >= len(data) // SLICE_BYTES  # at least one turn of the others per slice
    assert queued <= QUEUE_MAX + SLICE_BYTES // 40  # parsed only while the application keeps up
    assert not read_early  # the socket is not read again before the backlog is parsed
    assert fake.reading and not proto.backlog  # and is read again once it is
    assert fake.written.startswith(b"HTTP/1.1 101")


def test_the_parser_never_gets_more_than_a_slice(monkeypatch):
    """Against the base class itself: each call of uvicorn's parser gets at most SLICE_BYTES."""
    from uvicorn.protocols.websockets.websockets_sansio_impl import WebSocketsSansIOProtocol

    sizes: list[int] = []
    base = WebSocketsSansIOProtocol.data_received

    def recorded(self, data):
        sizes.append(len(data))
        base(self, data)

    monkeypatch.setattr(WebSocketsSansIOProtocol, "data_received", recorded)
    texts = [f"m{k}" for k in range(3000)]
    data = _handshake_and_frames(texts)

    async def scenario():
        got: list[str] = []

        async def app(scope, receive, send):
            await receive()
            await send({"type": "websocket.accept"})
            while len(got) < len(texts):
                got.append((await receive())["text"])

        proto = _protocol(app)
        proto.connection_made(FakeTransport())
        # the data in reads of uneven sizes, as a socket gives them
        cut = [0, 7, 300, 5000, 5001, 70000, len(data)]
        for a, b in zip(cut, cut[1:]):
            proto.data_received(data[a:b])
        for _ in range(100000):
            if len(got) == len(texts):
                break
            await asyncio.sleep(0)
        return got

    assert asyncio.run(scenario()) == texts
    assert max(sizes) <= SLICE_BYTES and sum(sizes) == len(data)


def test_serve_uses_the_sliced_protocol(monkeypatch):
    """``mtlmilp serve`` hands uvicorn this protocol (else a flood is parsed a read at a time again)."""
    import uvicorn

    seen = {}

    def fake_run(self, sockets=None):
        seen["ws"] = self.config.ws
        raise KeyboardInterrupt  # what Ctrl-C gives: the CLI stops cleanly

    monkeypatch.setattr(uvicorn.Server, "run", fake_run)
    from mtlmilp.cli import main

    main(["serve", "phi2", "--no-simulate", "--port", "0"])
    assert seen["ws"] is websocket_protocol() is transport.SlicedWebSocketProtocol


def test_after_the_server_closes_the_peers_close_reply_is_still_found():
    """The application closes with QUEUE_MAX messages unread and reads no more; the backlog behind them
    must still be parsed, or the peer's close reply in it would wait for uvicorn's 10 s close timer."""
    from websockets.frames import Close

    texts = [f"m{k}" for k in range(QUEUE_MAX * 20)]
    close = Frame(Opcode.CLOSE, Close(1000, "").serialize()).serialize(mask=True)

    async def scenario():
        go = asyncio.Event()

        async def app(scope, receive, send):
            await receive()
            await send({"type": "websocket.accept"})
            await go.wait()
            await send({"type": "websocket.close", "code": 1000})  # and reads nothing more

        proto = _protocol(app)
        fake = FakeTransport()
        proto.connection_made(fake)
        proto.data_received(_handshake_and_frames(texts) + close)
        for _ in range(1000):
            await asyncio.sleep(0)
        assert proto.queue.qsize() >= QUEUE_MAX and proto.backlog  # full, and more behind
        go.set()
        for _ in range(10000):
            if fake.closing:
                break
            await asyncio.sleep(0)
        return fake, proto

    fake, proto = asyncio.run(scenario())
    assert fake.closing and not proto.backlog  # the close reply was parsed and the connection closed


def test_a_burst_of_accepted_messages_is_handled_one_per_turn():
    """A client's worker gives up the event loop after each message: 100 accepted pauses (each building and
    broadcasting the world) no longer run as one step while every other client waits."""
    from mtlmilp.scenarios import load_scenario
    from mtlmilp.serve.app import Connection, LiveServer
    from mtlmilp.serve.protocol import RateLimiter
    from mtlmilp.serve.session import LiveSession

    session = LiveSession(load_scenario("phi2"), simulate=False)

    async def scenario():
        server = LiveServer(session)
        conn = Connection(ws=None, limiter=RateLimiter())  # no socket: the replies only queue up
        server.clients.add(conn)
        burst = 20
        for k in range(burst):
            conn.inbox.put_nowait('{"type": "pause", "paused": %s, "id": %d}' % ("true" if k % 2 == 0 else "false", k))
        turns_between: list[int] = []
        turns = 0
        real_handle = server.handle

        async def counted(c, raw):
            turns_between.append(turns)
            await real_handle(c, raw)

        server.handle = counted
        worker = asyncio.create_task(server.work(conn))
        while len(turns_between) < burst:
            turns += 1
            await asyncio.sleep(0)
        worker.cancel()
        return turns_between, conn

    turns_between, conn = asyncio.run(scenario())
    # another task ran between every two messages of the burst
    assert all(b > a for a, b in zip(turns_between, turns_between[1:])), turns_between
    import json

    acks = [json.loads(text) for text, _ in conn.outbox if '"ack"' in text]
    assert [a["id"] for a in acks] == list(range(20)) and {a["message"] for a in acks} == {"paused", "resumed"}
