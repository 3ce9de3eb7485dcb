"""`mtlmilp serve` over a real WebSocket: bad messages, a 10 MB message, a burst, tokens, origins, modes.

Every refused message must get exactly one one-line `error` reply naming the problem, the server must
keep serving, and the controller's run must go on as if the message had never been sent.
"""

from __future__ import annotations

import contextlib
import json
import signal
import subprocess
import sys
import time
import urllib.error
import urllib.request

import numpy as np
import pytest
from live_server import checked, recv, serve
from websockets.exceptions import InvalidStatus
from websockets.sync.client import connect

from mtlmilp.cli import main
from mtlmilp.control.plants import make_plant
from mtlmilp.scenarios import load_scenario
from mtlmilp.serve.protocol import MAX_MESSAGE_BYTES, ProtocolError, parse_client_message, validate

from repo_paths import ROOT  # noqa: E402
PHI2 = load_scenario("phi2")
X0 = PHI2.problem.x0.tolist()


@pytest.fixture(scope="module")
def robot_server():
    with serve("phi2", "--no-simulate") as (address, _proc):
        yield address


@contextlib.contextmanager
def _open(address, **kw):
    with connect(f"ws://{address}/ws", open_timeout=10, max_size=None, max_queue=4096, **kw) as ws:
        world = checked(ws.recv(timeout=10))
        assert world["type"] == "world"
        yield ws, world


def _reset(ws):
    ws.send(json.dumps({"type": "reset"}))
    assert recv(ws)["type"] == "ack"


def _expect_error(ws, text: str | bytes, *needles: str) -> str:
    ws.send(text)
    reply = recv(ws)
    assert reply["type"] == "error", (text[:80], reply)
    for needle in needles:
        assert needle in reply["message"], (text[:80], reply["message"])
    return reply["message"]


def _state(ws, k, x):
    ws.send(json.dumps({"type": "state", "t": k * PHI2.problem.dt, "x": list(map(float, x))}))
    reply = recv(ws)
    assert reply["type"] == "input", reply
    assert reply["step"] == k
    return reply


BAD_MESSAGES = [
    ("{not json", ["not valid JSON"]),
    ("", ["empty message"]),
    ("   ", ["empty message"]),
    ("[1, 2]", ["JSON object", "array"]),
    ('"state"', ["JSON object", "string"]),
    ('{"t": 0}', ["type"]),
    ('{"type": "teleport"}', ["teleport", "expected one of"]),
    ('{"type": "input", "u": [0, 0]}', ["server message"]),
    ('{"type": "state", "x": [0, 0, 0, 0]}', ["`t` is missing"]),
    ('{"type": "state", "t": "zero", "x": [0, 0, 0, 0]}', ["t: must be number", "string"]),
    ('{"type": "state", "t": 0, "x": "0,0,0,0"}', ["x: must be array"]),
    ('{"type": "state", "t": 0, "x": [0, true, 0, 0]}', ["x[1]: must be number", "boolean"]),
    ('{"type": "state", "t": 0, "x": [NaN, 0, 0, 0]}', ["NaN", "finite"]),
    ('{"type": "state", "t": Infinity, "x": [0, 0, 0, 0]}', ["Infinity", "finite"]),
    ('{"type": "state", "t": 0, "x": [1e999, 0, 0, 0]}', ["x[0]", "finite"]),
    ('{"type": "state", "t": 0, "x": [1e300, 0, 0, 0]}', ["x[0]", "too large"]),
    ('{"type": "state", "t": -1, "x": [0, 0, 0, 0]}', ["t: must be at least 0"]),
    ('{"type": "state", "t": 0, "x": []}', ["x: has 0 entries"]),
    ('{"type": "state", "t": 0, "x": [0.5, 4, 0]}', ["x has 3 entries", "4 states"]),
    ('{"type": "state", "t": 0.3, "x": [0.5, 4, 0, 0]}', ["not a sample time"]),
    ('{"type": "state", "t": 10.5, "x": [0.5, 4, 0, 0]}', ["after the horizon"]),
    ('{"type": "state", "t": 0, "x": [0.5, 4, 0, 0], "speed": 3}', ["unknown key `speed`"]),
    ('{"type": "region", "box": [[1, 2], [1, 2]]}', ["`name` is missing"]),
    ('{"type": "region", "name": 7, "box": [[1, 2], [1, 2]]}', ["name: must be string"]),
    ('{"type": "region", "name": "", "box": [[1, 2], [1, 2]]}', ["name"]),
    ('{"type": "region", "name": "9lives", "box": [[1, 2], [1, 2]]}', ["not a valid name"]),
    ('{"type": "region", "name": "rock"}', ["needs `box`, or `A` and `b`"]),
    ('{"type": "region", "name": "rock", "box": [[1, 2]]}', ["box has 1 [lo, hi] pairs", "outputs are 2"]),
    ('{"type": "region", "name": "rock", "box": [[1, 2, 3], [1, 2]]}', ["box[0]: has 3 entries"]),
    ('{"type": "region", "name": "rock", "box": [[2, 1], [1, 2]]}', ["box[0] is empty"]),
    ('{"type": "region", "name": "rock", "box": [[1, 1], [1, 2]]}', ["box[0] is empty"]),
    ('{"type": "region", "name": "rock", "box": [[-1e6, 1e6], [1, 2]]}', ["too large"]),
    ('{"type": "region", "name": "rock", "box": [[1, 2], [1, 2]], "A": [[1, 0]], "b": [1]}', ["not both"]),
    ('{"type": "region", "name": "rock", "A": [[1, 0], [-1, 0]], "b": [1, -2]}', ["empty"]),
    ('{"type": "region", "name": "rock", "A": [[1, 0], [0, 1]], "b": [1, 1]}', ["unbounded"]),
    ('{"type": "region", "name": "rock", "A": [[1, 0, 0]], "b": [1]}', ["A[0] has 3 entries"]),
    ('{"type": "region", "name": "rock", "A": [[1, 0], [0, 1]], "b": [1]}', ["b has 1 entries", "A has 2 rows"]),
    ('{"type": "region", "name": "live_slot_1", "box": [[1, 2], [1, 2]]}', ["reserved"]),
    ('{"type": "remove", "name": "rock"}', ["unknown region 'rock'", "known: goal, unsafe"]),
    ('{"type": "remove"}', ["`name` is missing"]),
    ('{"type": "pause", "paused": "yes"}', ["paused: must be boolean"]),
    ('{"type": "reset", "hard": true}', ["unknown key `hard`"]),
    ('{"type": "reset", "id": {"a": 1}}', ["id: must be string or integer"]),
    ('{"type": "state", "t": 0, "x": ' + "[" * 5000 + "]" * 5000 + "}", ["not valid JSON"]),
]


@pytest.mark.slow
def test_every_bad_message_gets_one_error_line_and_the_run_goes_on(robot_server):
    with _open(robot_server) as (ws, world):
        _reset(ws)
        seen = set()
        for text, needles in BAD_MESSAGES:
            seen.add(_expect_error(ws, text, *needles))
        assert len(seen) > 35  # the replies name the problem, they are not one generic text
        _expect_error(ws, b"\xff\xfe{}", "not UTF-8")
        # the id is echoed, so a client can match an error to its message
        ws.send(json.dumps({"type": "remove", "name": "nothing", "id": 42}))
        reply = recv(ws)
        assert reply == {"type": "error", "message": reply["message"], "of": "remove", "id": 42}

        # nothing above changed the world or the controller: the whole run steps through and is satisfied
        plant = make_plant("model", PHI2.problem.system)
        x = plant.reset(PHI2.problem.x0)
        reply = _state(ws, 0, x)
        assert reply["status"] == "replanned" and reply["robustness"] >= PHI2.problem.rho_d - 1e-6
        for k in range(1, PHI2.problem.horizon_steps):
            x = plant.step(np.array(reply["u"]))
            reply = _state(ws, k, x)
            # errors between steps leave the step sequence alone
            _expect_error(ws, '{"type": "state", "t": 0, "x": [0.5, 4, 0, 0]}', "step 0 (t = 0 s) is already past")
        ws.send(json.dumps({"type": "pause"}))
        assert recv(ws)["type"] == "ack"
        _expect_error(ws, json.dumps({"type": "state", "t": (k + 1) * PHI2.problem.dt, "x": X0}), "paused")
        ws.send(json.dumps({"type": "pause", "paused": False}))
        assert recv(ws)["type"] == "ack"
        x = plant.step(np.array(reply["u"]))
        final = _state(ws, PHI2.problem.horizon_steps, x)
        assert final["status"] == "finished" and final["done"]
        assert "satisfied" in final["message"]
        _expect_error(ws, json.dumps({"type": "state", "t": 10.5, "x": x.tolist()}), "the run is over")
        run = json.loads(urllib.request.urlopen(f"http://{robot_server}/api/run", timeout=10).read())
        assert run["verdict"]["status"] == "satisfied"
        assert len(run["executed"]) == PHI2.problem.horizon_steps + 1


@pytest.mark.slow
def test_regions_appear_move_and_go_and_slots_run_out(robot_server):
    with _open(robot_server) as (ws, world):
        _reset(ws)
        for k in range(1, 5):
            ws.send(json.dumps({"type": "region", "name": f"rock{k}", "box": [[8, 8.5], [k, k + 0.5]]}))
            assert recv(ws)["type"] == "ack"
        _expect_error(ws, json.dumps({"type": "region", "name": "rock5", "box": [[1, 2], [1, 2]]}), "no room",
                      "at most 4")
        ws.send(json.dumps({"type": "remove", "name": "rock4"}))
        assert recv(ws)["type"] == "ack"
        ws.send(json.dumps({"type": "region", "name": "rock5", "box": [[8, 8.5], [7, 7.5]]}))
        ack = recv(ws)
        assert ack["type"] == "ack" and ack["name"] == "rock5"
        world = checked(ws.recv(timeout=10))
        assert world["type"] == "world"
        assert {"rock1", "rock2", "rock3", "rock5"} <= set(world["regions"]) and "rock4" not in world["regions"]
        assert world["regions"]["rock5"]["kind"] == "unsafe" and world["regions"]["rock5"]["user"]
        # move the scenario's own obstacle as A/b (what the page sends when a region is dragged)
        u = world["regions"]["unsafe"]
        moved_b = [bi + row[1] * 0.5 for bi, row in zip(u["b"], u["A"])]
        ws.send(json.dumps({"type": "region", "name": "unsafe", "A": u["A"], "b": moved_b}))
        assert recv(ws)["type"] == "ack"
        # a drawn obstacle on the straight line to the goal: the first plan goes around it and around `unsafe`
        ws.send(json.dumps({"type": "region", "name": "rock1", "box": [[1.5, 2.5], [3, 5]]}))
        assert recv(ws)["type"] == "ack"
        reply = _state(ws, 0, X0)
        plan_y = np.array(reply["plan_y"])
        inside = np.all((plan_y >= [1.5, 3]) & (plan_y <= [2.5, 5]), axis=1)
        assert reply["status"] == "replanned" and not inside.any()
        assert reply["robustness"] >= PHI2.problem.rho_d - 1e-6
        ws.send(json.dumps({"type": "remove", "name": "goal"}))
        assert recv(ws)["type"] == "ack"
        _expect_error(ws, json.dumps({"type": "remove", "name": "goal"}), "is not there")
        # without its goal the rest of the spec cannot be met: the server says so and brakes
        plant = make_plant("model", PHI2.problem.system)
        plant.reset(PHI2.problem.x0)
        x = plant.step(np.array(reply["u"]))
        for k in (1, 2):
            reply = _state(ws, k, x)
            assert reply["status"] == "infeasible" and reply["braking"]
            assert reply["message"].startswith("the specification can no longer be met; braking")
            x = plant.step(np.array(reply["u"]))
        assert np.abs(x[2:]).max() < 1e-9  # at most 1 m/s^2 stops phi2's robot within two samples here
        # the goal comes back: the controller plans again from where the robot stopped
        ws.send(json.dumps({"type": "region", "name": "goal", "box": [[7, 9], [3, 5]]}))
        assert recv(ws)["type"] == "ack"
        reply = _state(ws, 3, x)
        assert reply["status"] == "replanned" and not reply["braking"]


def test_a_robot_may_start_off_x0_and_skip_a_sample(robot_server):
    with _open(robot_server) as (ws, _):
        _reset(ws)
        start = [0.6, 3.9, 0.0, 0.0]
        reply = _state(ws, 0, start)
        assert reply["status"] == "replanned" and np.allclose(reply["plan"][0], start)
        plant = make_plant("model", PHI2.problem.system)
        plant.reset(start)
        plant.step(np.array(reply["u"]))
        x2 = plant.step(np.array(reply["u"]))  # the robot held u_0 over two samples and reports at t = 1 s
        reply = _state(ws, 2, x2)
        assert reply["robustness"] >= PHI2.problem.rho_d - 1e-6 and np.allclose(reply["plan"][0], x2)


@pytest.mark.slow
def test_a_10_megabyte_message_and_a_burst_of_1000_each_get_an_error(robot_server):
    with _open(robot_server) as (ws, _):
        _reset(ws)
        _expect_error(ws, "x" * (10 * 1024 * 1024), "too large", str(MAX_MESSAGE_BYTES))
        _expect_error(ws, json.dumps({"type": "region", "name": "big", "box": [[0, 1], [0, 1]], "pad": "y" * 70000}),
                      "too large")
        t0 = time.monotonic()
        for k in range(1000):
            ws.send('{"type": "state", "t": 0, "x": [' if k % 2 else '{"type": "pause", "paused": 1}')
        replies = [recv(ws, timeout=30) for _ in range(1000)]
        assert time.monotonic() - t0 < 30
        assert all(r["type"] == "error" and "\n" not in r["message"] for r in replies)
        kinds = {r["message"].split(":")[0] for r in replies}
        assert kinds <= {"not valid JSON", "paused", "rate limit"} and "rate limit" in kinds
        # another client is served meanwhile, and after a pause for the rate limit the next step still works
        with _open(robot_server) as (_, world):
            pass
        assert world["phase"] == "running" and world["next_step"] == 0
        time.sleep(0.5)
        reply = _state(ws, 0, X0)
        assert reply["status"] == "replanned" and len(reply["u"]) == 2


def test_parse_client_message_checks_before_decoding_and_the_schema_agrees_with_jsonschema():
    with pytest.raises(ProtocolError, match="too large"):
        parse_client_message(b"{" * (MAX_MESSAGE_BYTES + 1))
    good = [{"type": "state", "t": 0.5, "x": [1, 2]}, {"type": "reset", "id": "a"}, {"type": "pause"},
            {"type": "region", "name": "a_1", "A": [[1, 0]], "b": [2]}, {"type": "remove", "name": "x"}]
    bad = [{"type": "state", "t": 0.5}, {"type": "reset", "x": 1}, {"type": "pause", "paused": 0},
           {"type": "region", "name": "1a"}, {"type": "remove", "name": ["x"]}, {"type": "nope"}, {"no": "type"}]
    for m in good:
        validate(m)
        assert parse_client_message(json.dumps(m)) == m
    for m in bad:
        with pytest.raises(ProtocolError):
            validate(m)
    try:
        import jsonschema
    except ImportError:
        return
    from mtlmilp.serve.protocol import schema

    check = jsonschema.Draft202012Validator(schema())
    check.check_schema(schema())
    assert all(check.is_valid(m) for m in good)
    assert not any(check.is_valid(m) for m in bad)


@pytest.mark.slow
def test_token_and_origin_guard_the_socket_and_the_page():
    with serve("phi2", "--no-simulate", "--token", "s3cret-token") as (address, proc):
        with pytest.raises(InvalidStatus):
            connect(f"ws://{address}/ws", open_timeout=10)
        with pytest.raises(InvalidStatus):
            connect(f"ws://{address}/ws?token=wrong-token", open_timeout=10)
        with pytest.raises(urllib.error.HTTPError) as err:
            urllib.request.urlopen(f"http://{address}/", timeout=10)
        assert err.value.code == 401
        page = urllib.request.urlopen(f"http://{address}/?token=s3cret-token", timeout=10).read().decode()
        assert "<svg" in page and "static/app.js" in page
        with pytest.raises(InvalidStatus):  # a page of another site cannot drive the robot via the browser
            connect(f"ws://{address}/ws?token=s3cret-token", open_timeout=10, origin="http://evil.example")
        with connect(f"ws://{address}/ws?token=s3cret-token", open_timeout=10,
                     origin=f"http://{address}") as ws:
            assert checked(ws.recv(timeout=10))["type"] == "world"
        proc.send_signal(signal.SIGINT)  # Ctrl-C: a clean stop, one line, exit 130 as everywhere in the CLI
        assert proc.wait(timeout=30) == 130
        assert proc.stderr.read().strip() == "mtlmilp serve: stopped"


def test_any_other_host_warns_and_needs_a_token(capsys):
    assert main(["serve", "phi2", "--host", "0.0.0.0"]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert "warning" in lines[0] and "reachable from other machines" in lines[0]
    assert lines[1].startswith("mtlmilp: error: --host 0.0.0.0") and "--token" in lines[1] and len(lines) == 2
    for bad, text in ((["--speed", "0"], "--speed"), (["--port", "70000"], "--port"),
                      (["--token", "short"], "--token"), (["--budget", "-1"], "--budget"),
                      (["--user-regions", "99"], "--user-regions")):
        assert main(["serve", "phi2", *bad]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and text in err, err


@pytest.mark.slow
def test_simulate_mode_pushes_frames_pauses_resumes_and_resets():
    with serve("phi2", "--speed", "10") as (address, _):
        with _open(address) as (ws, world):
            assert world["mode"] == "simulate"
            frames = [recv(ws) for _ in range(3)]
            assert [f["step"] for f in frames] == [0, 1, 2] and all(f["type"] == "input" for f in frames)
            _expect_error(ws, json.dumps({"type": "state", "t": 0, "x": X0}), "--no-simulate")
            ws.send(json.dumps({"type": "pause"}))
            while (m := recv(ws))["type"] != "ack":
                pass
            paused_at = checked(ws.recv(timeout=10))
            assert paused_at["type"] == "world" and paused_at["phase"] == "paused"
            time.sleep(0.3)
            ws.send(json.dumps({"type": "pause", "paused": False, "id": 7}))
            while (m := recv(ws))["type"] != "ack":
                assert m["step"] <= paused_at["next_step"]  # at most the step in flight when paused
            assert m["id"] == 7
            ws.send(json.dumps({"type": "reset"}))
            while (m := recv(ws))["type"] != "ack":
                pass
            steps = [recv(ws)["step"] for _ in range(2)]
            assert steps[0] <= 1 and steps[1] == steps[0] + 1
            while not (m := recv(ws))["done"]:
                pass
            world = recv(ws, skip_world=False)
            while world["type"] != "world":
                world = recv(ws, skip_world=False)
            assert world["phase"] == "finished" and world["verdict"]["status"] == "satisfied"


@pytest.mark.slow
def test_the_robot_client_example_drives_the_plant_over_the_socket(robot_server):
    with _open(robot_server) as (ws, _):
        _reset(ws)
    out = subprocess.run([sys.executable, str(ROOT / "examples" / "robot_client.py"), f"ws://{robot_server}/ws",
                          "phi2"], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    lines = out.stdout.strip().splitlines()
    assert len(lines) == PHI2.problem.horizon_steps + 2
    assert lines[0].startswith("t= 0.00s replanned") and lines[-1] == "the horizon is over: satisfied; braking"
