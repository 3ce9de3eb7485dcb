"""`mtlmilp serve` against a hostile client (issue 27): DNS rebinding, a flood, absurd numbers.

* DNS rebinding: a page of another site makes its own name resolve to 127.0.0.1, so the browser sends
  that name in both ``Host`` and ``Origin``; the server used to compare the two and let it in.  Now
  ``Host`` must be one of the server's own names and ``Origin`` must name the server too, on every
  route and the WebSocket handshake.
* A flood: the rate limit (docs/protocol.md: 50 messages/s, bursts of 100) is judged as messages
  arrive, even while the client's previous message is still being handled; a refused message costs
  the run nothing (a flood of resumes used to cut every tick short and run the plant faster than real
  time), and the other clients are served meanwhile.
* Absurd numbers (a 400-digit integer, NaN, Infinity, 1e999) get one line naming the field.
"""

from __future__ import annotations

import contextlib
import json
import socket
import threading
import time

import pytest
from live_server import checked, recv, serve
from websockets.sync.client import connect

from mtlmilp.scenarios import load_scenario
from mtlmilp.serve.app import HostPolicy, make_app, split_host
from mtlmilp.serve.protocol import RATE_BURST, ProtocolError, parse_client_message
from mtlmilp.serve.session import LiveSession

PHI2 = load_scenario("phi2")
X0 = PHI2.problem.x0.tolist()
EVIL = "rebind.evil.example"


# --- DNS rebinding --------------------------------------------------------------------------------

def _handshake(address: str, host: str, origin: str | None = None, path: str = "/ws") -> int:
    """The HTTP status of a raw WebSocket handshake with these exact headers (101: accepted)."""
    ip, port = address.split(":")
    lines = [f"GET {path} HTTP/1.1", f"Host: {host}", "Upgrade: websocket", "Connection: Upgrade",
             "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==", "Sec-WebSocket-Version: 13"]
    if origin is not None:
        lines.append(f"Origin: {origin}")
    with socket.create_connection((ip, int(port)), timeout=30) as sock:
        sock.sendall(("\r\n".join(lines) + "\r\n\r\n").encode())
        status = sock.recv(4096).split(b"\r\n", 1)[0].decode()
    return int(status.split()[1])


def _get(address: str, path: str, host: str, origin: str | None = None) -> tuple[int, str]:
    import http.client

    ip, port = address.split(":")
    conn = http.client.HTTPConnection(ip, int(port), timeout=30)
    try:
        conn.putrequest("GET", path, skip_host=True)
        conn.putheader("Host", host)
        if origin is not None:
            conn.putheader("Origin", origin)
        conn.endheaders()
        response = conn.getresponse()
        return response.status, response.read().decode()
    finally:
        conn.close()


def test_host_names_the_policy_accepts_and_refuses():
    assert split_host("127.0.0.1:8765") == ("127.0.0.1", "8765")
    assert split_host("[::1]:8765") == ("::1", "8765") and split_host("[::1]") == ("::1", None)
    assert split_host("LocalHost.:80") == ("localhost", "80")
    for bad in ("", "[::1", "[::1]x", "[nothing]:80", "a:b:c", "host:99999x", "user@host", "a b"):
        assert split_host(bad) is None, bad
    loopback = HostPolicy("127.0.0.1")
    assert all(map(loopback.allows, ("localhost", "127.0.0.1", "127.0.0.2", "::1")))
    assert not any(map(loopback.allows, (EVIL, "localhost.evil.example", "192.168.1.5", "0.0.0.0")))
    wildcard = HostPolicy("0.0.0.0", ["robot.lan"])  # every address of the machine, and a name given
    assert all(map(wildcard.allows, ("192.168.1.5", "10.0.0.7", "robot.lan", "localhost")))
    assert not wildcard.allows(EVIL)
    assert HostPolicy("192.168.1.5").allows("192.168.1.5") and not HostPolicy("192.168.1.5").allows("10.0.0.7")


@pytest.mark.slow
def test_a_rebound_name_can_neither_drive_nor_read_the_robot():
    with serve("phi2", "--speed", "4") as (address, _):
        port = address.split(":")[1]
        evil = f"{EVIL}:{port}"
        # the reproducer: Host and Origin both the attacker's name (they agree, and used to pass)
        assert _handshake(address, evil, f"http://{evil}") == 400
        assert _handshake(address, evil) == 400
        status, body = _get(address, "/api/run", evil)
        assert status == 400 and EVIL in body and "not a name of this server" in body
        assert _get(address, "/", evil)[0] == 400 and _get(address, "/static/app.js", evil)[0] == 400
        # the server's own Host with another site's Origin: a page elsewhere reaching 127.0.0.1 directly
        assert _handshake(address, address, f"http://{evil}") == 403
        assert _handshake(address, address, "null") == 403
        assert _handshake(address, address, f"http://127.0.0.1:{int(port) + 1}") == 403  # another local server
        assert _get(address, "/api/run", address, f"http://{evil}")[0] == 403
        # this server's own names pass, with or without Origin (robots send none)
        assert _handshake(address, address) == 101
        assert _handshake(address, f"localhost:{port}", f"http://localhost:{port}") == 101
        assert _handshake(address, address, f"http://localhost:{port}") == 101
        status, body = _get(address, "/api/world", f"localhost:{port}")
        world = json.loads(body)
        # none of the refused handshakes reached the session: nothing drawn, never paused
        assert status == 200 and world["phase"] == "running" and set(world["regions"]) == {"goal", "unsafe"}


@pytest.mark.slow
def test_the_token_is_checked_by_the_same_gate_after_the_host():
    with serve("phi2", "--no-simulate", "--token", "s3cret-token") as (address, _):
        assert _get(address, "/api/run", address)[0] == 401
        assert _get(address, "/api/run?token=s3cret-token", EVIL)[0] == 400  # a token does not excuse the Host
        assert _get(address, "/api/run?token=s3cret-token", address)[0] == 200
        assert _get(address, "/static/app.js", address)[0] == 200  # the script needs no token, the page does
        assert _handshake(address, address, path="/ws?token=wrong-token") == 401
        assert _handshake(address, address, path="/ws?token=s3cret-token") == 101


# --- a flood --------------------------------------------------------------------------------------

@contextlib.contextmanager
def _in_process(app):
    """uvicorn serving ``app`` on a thread of this process (so a test can reach into the session)."""
    import uvicorn

    from mtlmilp.serve.transport import websocket_protocol

    sock = socket.socket()
    sock.bind(("127.0.0.1", 0))
    sock.listen(128)
    server = uvicorn.Server(uvicorn.Config(app, log_level="warning", lifespan="on", ws=websocket_protocol()))
    thread = threading.Thread(target=server.run, kwargs={"sockets": [sock]}, daemon=True)
    thread.start()
    try:
        deadline = time.monotonic() + 60
        while not server.started:
            assert time.monotonic() < deadline and thread.is_alive(), "uvicorn did not start"
            time.sleep(0.02)
        yield "127.0.0.1:%d" % sock.getsockname()[1]
    finally:
        server.should_exit = True
        thread.join(timeout=30)
        sock.close()


def test_a_flood_behind_a_slow_step_is_refused_on_arrival_and_others_are_served():
    """The clock of the rate limit is stopped, so exactly the burst gets through whatever the load.

    The robot's first step is held (as a long solve would be) until the flood's refusals have come
    back: they are decided and answered as the messages arrive, not after the step, and every message
    gets exactly one reply in the end.
    """
    session = LiveSession(PHI2, simulate=False)
    release = threading.Event()
    real_step = session.robot_step

    def slow_step(*args, **kwargs):
        release.wait(timeout=120)
        return real_step(*args, **kwargs)

    session.robot_step = slow_step
    flood = 3 * RATE_BURST
    with _in_process(make_app(session, clock=lambda: 0.0)) as address:
        with connect(f"ws://{address}/ws", open_timeout=30, max_queue=None) as ws, \
                connect(f"ws://{address}/ws", open_timeout=30) as other:
            assert checked(ws.recv(timeout=30))["type"] == "world"
            checked(other.recv(timeout=30))
            ws.send(json.dumps({"type": "state", "t": 0, "x": X0, "id": "step0"}))
            for k in range(flood):
                ws.send(json.dumps({"type": "remove", "name": "nothing", "id": k}))
            refused = flood - (RATE_BURST - 1)  # the step took one token of the burst
            early = [recv(ws) for _ in range(refused)]
            # while the step is still held: every refusal is back, and another client is served
            assert not release.is_set()
            assert all(r["type"] == "error" and r["message"].startswith("rate limit") for r in early)
            other.send(json.dumps({"type": "remove", "name": "nothing", "id": "other"}))
            reply = recv(other)
            assert reply["id"] == "other" and "unknown region 'nothing'" in reply["message"]
            release.set()
            step = recv(ws)
            assert step["type"] == "input" and step["id"] == "step0" and step["status"] == "replanned"
            late = [recv(ws) for _ in range(RATE_BURST - 1)]  # the accepted ones, in order, after the step
            assert [r["id"] for r in late] == list(range(RATE_BURST - 1))
            assert all("unknown region 'nothing'" in r["message"] for r in late)
            with pytest.raises(TimeoutError):  # and nothing more: one reply per message
                recv(ws, timeout=1.0)
    release.set()


@pytest.mark.slow
def test_a_flood_of_resumes_does_not_run_the_plant_faster_than_real_time():
    """Each step is due one period after the last; before, every accepted resume cut the tick short."""
    period = PHI2.problem.dt / 1.0
    with serve("phi2", "--speed", "1", "--budget", "600") as (address, _):
        with connect(f"ws://{address}/ws", open_timeout=30, max_queue=None) as ws:
            checked(ws.recv(timeout=30))
            first = recv(ws, timeout=120)
            assert first["type"] == "input" and first["step"] == 0
            n, t0 = 2000, time.monotonic()
            for _ in range(n):
                ws.send('{"type": "pause", "paused": false}')
            replies, frames = [], []
            while len(replies) < n:
                m = recv(ws, timeout=120)
                (frames if m["type"] == "input" else replies).append(m)
            span = time.monotonic() - t0
        acks = [r for r in replies if r["type"] == "ack"]
        assert all(r["message"] == "already running" for r in acks)
        assert all(r["type"] == "ack" or r["message"].startswith("rate limit") for r in replies)
        assert RATE_BURST <= len(acks) <= RATE_BURST + 50 * span + 1  # the bucket, whatever the server's speed
        assert len(frames) <= span / period + 2, (len(frames), span)  # real time (the step in flight, one due)
        assert [f["step"] for f in frames] == list(range(1, len(frames) + 1))


# --- absurd numbers -------------------------------------------------------------------------------

ABSURD = [
    ('{"type": "state", "t": 0, "x": [' + "9" * 400 + ', 4, 0, 0]}', "x[0]: a 400-digit integer is too large"),
    ('{"type": "state", "t": -' + "9" * 400 + ', "x": [0.5, 4, 0, 0]}', "t: a 400-digit integer is too large"),
    ('{"type": "reset", "id": ' + "1" * 400 + "}", "id: a 400-digit integer is too large"),
    ('{"type": "region", "name": "r", "box": [[0, 1], [0, ' + "7" * 30 + "]]}", "box[1][1]: a 30-digit integer"),
    ('{"type": "state", "t": 0, "x": [0.5, NaN, 0, 0]}', "x[1]: NaN is not a number in JSON"),
    ('{"type": "state", "t": Infinity, "x": [0.5, 4, 0, 0]}', "t: Infinity is not a number in JSON"),
    ('{"type": "region", "name": "r", "A": [[1, -Infinity]], "b": [1]}', "A[0][1]: -Infinity is not a number"),
    ('{"type": "state", "t": 0, "x": [0.5, 4, 1e999, 0]}', "x[2]: 1e999 overflows to infinity"),
    ('{"type": "state", "t": 0, "x": [0.5, 4, 0, -1e309]}', "x[3]: -1e309 overflows to infinity"),
    ('{"type": "pause", "paused": 1e400}', "paused: 1e400 overflows to infinity"),
    ('{"type": "state", "t": 0, "x": [0.5, 4, 0, 1e300]}', "x[3]: 1e+300 is too large"),
    ('{"type": "state", "t": 0, "x": [123456789012345, 4, 0, 0]}', "x[0]: 1.23e+14 is too large"),
    ('{"type": ' + "5" * 5000 + "}", "type: a 5000-digit integer is too large"),
]


@pytest.mark.parametrize(("text", "expected"), ABSURD)
def test_an_absurd_number_is_refused_naming_its_field(text, expected):
    with pytest.raises(ProtocolError) as err:
        parse_client_message(text)
    message = str(err.value)
    assert message.startswith(expected) and "\n" not in message and "internal" not in message


def test_numbers_that_fit_still_parse_exactly():
    m = parse_client_message('{"type": "state", "t": 0.5, "x": [999999999999, -1e12, 1e-300, 0], "id": 123456789012}')
    assert m["x"] == [999999999999, -1e12, 1e-300, 0] and isinstance(m["x"][0], int) and m["id"] == 123456789012


@pytest.mark.slow
def test_absurd_numbers_over_the_socket_get_one_line_and_the_run_goes_on():
    with serve("phi2", "--no-simulate") as (address, _):
        with connect(f"ws://{address}/ws", open_timeout=30, max_size=None) as ws:
            checked(ws.recv(timeout=30))
            for text, expected in ABSURD:
                ws.send(text)
                reply = recv(ws)
                assert reply["type"] == "error" and reply["message"].startswith(expected), (text[:60], reply)
            ws.send(json.dumps({"type": "state", "t": 0, "x": X0}))
            reply = recv(ws, timeout=120)
            assert reply["type"] == "input" and reply["step"] == 0 and reply["status"] == "replanned"


def test_allow_host_takes_a_bare_name(capsys):
    from mtlmilp.cli import main

    for bad in ("evil.example:80", "http://evil.example", "*.example", ""):
        assert main(["serve", "phi2", "--allow-host", bad]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "--allow-host" in err, err
