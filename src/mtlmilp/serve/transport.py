"""The WebSocket transport of ``mtlmilp serve``: uvicorn's protocol, reading each connection a slice at a time.

Why.  uvicorn's sans-I/O WebSocket protocol (the one it picks with ``websockets`` >= 13 installed) parses
everything one read of the socket brought, up to asyncio's read size of 256 KiB, in one callback of the
event loop, and queues every message for the application.  A client that sends small messages as fast
as it can fills each read with ~6,000 frames: measured 0.21-0.25 s per read of parsing during which no
other client is served, the whole of the worst reply another client saw under a flood (issue 27:
`benchmarks/bench_serve_flood.py`; its median reply was 2 ms).  The rate limit cannot help: it judges
messages only once they are parsed.

What.  :class:`SlicedWebSocketProtocol` keeps what a read brings (the socket is not read again until it
is used up) and gives the parser :data:`SLICE_BYTES` of it per turn of the event loop, and only while
fewer than :data:`QUEUE_MAX` parsed messages wait for the application: a flooding connection is parsed
at the pace the application takes its messages, in turns with every other connection and task.  Every
byte is parsed, in the order it came; only the moment a message is parsed changes, so the rate limit
(``docs/protocol.md``) still sees, and answers, every message.

uvicorn versions before the sans-I/O protocol (0.35) read a WebSocket frame by frame already;
:func:`websocket_protocol` then leaves uvicorn's own choice.
"""

from __future__ import annotations

from typing import Any

__all__ = ["QUEUE_MAX", "SLICE_BYTES", "SlicedWebSocketProtocol", "websocket_protocol"]

#: Bytes handed to the frame parser per turn of the event loop (~50 small messages: ~2 ms under load).
SLICE_BYTES = 2048
#: Parsed messages waiting for the application beyond which no more is parsed until it takes one.
QUEUE_MAX = 16

try:
    from uvicorn.protocols.websockets.websockets_sansio_impl import WebSocketsSansIOProtocol
except ImportError:  # uvicorn < 0.35 (reads frame by frame), or without websockets
    WebSocketsSansIOProtocol = None  # type: ignore[assignment,misc]


if WebSocketsSansIOProtocol is not None:

    class SlicedWebSocketProtocol(WebSocketsSansIOProtocol):
        """uvicorn's sans-I/O WebSocket protocol, parsing at most :data:`SLICE_BYTES` per event-loop turn."""

        def __init__(self, *args: Any, **kwargs: Any) -> None:
            super().__init__(*args, **kwargs)
            self.backlog = bytearray()  # read from the socket, not parsed yet
            self.feed_scheduled = False

        def data_received(self, data: bytes) -> None:
            self.backlog += data
            if not self.read_paused:  # nothing more from the socket until the backlog is parsed
                self.read_paused = True
                self.transport.pause_reading()
            if not self.feed_scheduled:
                self.feed()

        def feed(self) -> None:
            """Parse one slice of the backlog; schedule the next while the application keeps up."""
            self.feed_scheduled = False
            if self.disconnected:
                self.backlog.clear()
                return
            if self.backlog and self.has_room():
                piece = bytes(self.backlog[:SLICE_BYTES])
                del self.backlog[:SLICE_BYTES]
                super().data_received(piece)
            if self.backlog:
                if self.has_room():
                    self.schedule_feed()
                # else: receive() schedules the next slice when the application takes a message
            elif self.read_paused and self.queue.empty():  # all parsed, nothing waiting: read the socket again
                self.read_paused = False
                self.transport.resume_reading()

        def has_room(self) -> bool:
            # after our close the application reads no more: parse on, to find the peer's close reply
            return self.close_sent or self.queue.qsize() < QUEUE_MAX

        def schedule_feed(self) -> None:
            if not self.feed_scheduled:
                self.feed_scheduled = True
                self.loop.call_soon(self.feed)

        async def send(self, message: Any) -> None:
            await super().send(message)
            if message.get("type") == "websocket.close" and self.backlog:
                self.schedule_feed()  # the application reads no more: parse on, for the peer's close reply

        async def receive(self) -> Any:
            message = await self.queue.get()
            if self.backlog:
                if self.has_room():
                    self.schedule_feed()
            elif self.read_paused and self.queue.empty():
                self.read_paused = False
                self.transport.resume_reading()
            return message

else:  # pragma: no cover - old uvicorn
    SlicedWebSocketProtocol = None  # type: ignore[assignment,misc]


def websocket_protocol() -> Any:
    """The ``ws`` argument of :class:`uvicorn.Config` for ``mtlmilp serve``: the sliced protocol where
    uvicorn has the sans-I/O one, else ``"auto"`` (uvicorn's own choice, which reads frame by frame)."""
    return SlicedWebSocketProtocol if SlicedWebSocketProtocol is not None else "auto"
