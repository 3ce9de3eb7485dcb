"""Drive a plant over `mtlmilp serve --no-simulate` as a robot would: send the measured state, apply the input.

    mtlmilp serve m3pi_dynamic --no-simulate &      # the controller, waiting for a robot
    python3 examples/robot_client.py ws://127.0.0.1:8765/ws m3pi_dynamic [unicycle]
"""
import json
import sys

from websockets.sync.client import connect

from mtlmilp.control.plants import make_plant
from mtlmilp.scenarios import load_scenario

url, name = sys.argv[1], sys.argv[2]
scenario = load_scenario(name)
plant = make_plant(sys.argv[3] if len(sys.argv) > 3 else "model", scenario.problem.system)
x = plant.reset(scenario.problem.x0)  # the robot's measured state
with connect(url, open_timeout=10) as ws:
    world = json.loads(ws.recv(timeout=10))
    for k in range(world["next_step"], world["horizon_steps"] + 1):
        ws.send(json.dumps({"type": "state", "t": k * world["dt"], "x": x.tolist()}))
        reply = json.loads(ws.recv(timeout=30))
        while reply["type"] == "world":  # the server also tells every client when the world changes
            reply = json.loads(ws.recv(timeout=30))
        if reply["type"] == "error":
            sys.exit(f"server: {reply['message']}")
        print(f"t={reply['t']:5.2f}s {reply['status']:<10} u={reply['u']} {reply['solve_s'] * 1e3:6.1f} ms")
        if reply["done"] and k == world["horizon_steps"]:
            print(reply["message"])
            break
        x = plant.step(reply["u"])  # apply the input for one sample; measure again
