"""Message-to-input latency of `mtlmilp serve` over its WebSocket, beside the controller's own compute time.

For each scenario a server is started in robot mode (`--no-simulate`, 127.0.0.1, a free port) and a
client plays the robot: it simulates the plant locally, sends `state` at every sample and waits for the
`input`.  The latency is the wall-clock time from just before `send` to the reply's arrival; `solve_s` is
what the controller itself reports for the step (solve, or check of a kept plan).  Runs are repeated
with `reset` until `--steps` steps are measured.  Step 0 (the first plan, computed before the robot
starts, with no budget) is reported apart.  Target: p95 latency < dt / 5.

    python3 benchmarks/bench_serve.py                       # m3pi_dynamic and phi2, 200 steps each
    python3 benchmarks/bench_serve.py --scenarios phi2 --steps 50 --json out.json
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import time

import numpy as np
from websockets.sync.client import connect

from mtlmilp.control.plants import make_plant
from mtlmilp.scenarios import load_scenario


def start_server(scenario: str, extra=()) -> tuple[subprocess.Popen, str]:
    proc = subprocess.Popen([sys.executable, "-m", "mtlmilp", "serve", scenario, "--no-simulate", "--port", "0", *extra],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    line = proc.stdout.readline()
    match = re.search(r"http://(127\.0\.0\.1:\d+)/", line)
    if not match:
        proc.kill()
        raise SystemExit(f"server did not start: {line!r} {proc.stderr.read()}")
    return proc, match.group(1)


def measure(scenario_name: str, steps: int, plant_name: str) -> dict:
    scenario = load_scenario(scenario_name)
    P = scenario.problem
    proc, address = start_server(scenario_name, ["--plant", plant_name])
    latency, solve, first_latency, first_solve, statuses = [], [], [], [], {}
    try:
        with connect(f"ws://{address}/ws", open_timeout=30, max_size=None) as ws:
            world = json.loads(ws.recv(timeout=30))
            assert world["type"] == "world"
            while len(latency) < steps:
                ws.send(json.dumps({"type": "reset"}))
                while json.loads(ws.recv(timeout=30))["type"] != "ack":
                    pass
                plant = make_plant(plant_name, P.system)
                x = plant.reset(P.x0)
                for k in range(P.horizon_steps):
                    message = json.dumps({"type": "state", "t": k * P.dt, "x": x.tolist()})
                    t0 = time.perf_counter()
                    ws.send(message)
                    while (reply := json.loads(ws.recv(timeout=60)))["type"] == "world":
                        pass
                    elapsed = time.perf_counter() - t0
                    if reply["type"] != "input":
                        raise SystemExit(f"{scenario_name} step {k}: {reply}")
                    statuses[reply["status"]] = statuses.get(reply["status"], 0) + 1
                    if k == 0:
                        first_latency.append(elapsed)
                        first_solve.append(reply["solve_s"])
                    else:
                        latency.append(elapsed)
                        solve.append(reply["solve_s"])
                    x = plant.step(np.array(reply["u"]))
                    if len(latency) >= steps:
                        break
    finally:
        proc.terminate()
        proc.wait(timeout=10)

    def stats(a):
        a = np.asarray(a) * 1e3
        return {"p50_ms": float(np.median(a)), "p95_ms": float(np.percentile(a, 95)), "max_ms": float(a.max())}

    lat = np.asarray(latency)
    return {"scenario": scenario_name, "dt_s": P.dt, "target_p95_ms": P.dt / 5 * 1e3, "steps": len(latency),
            "plant": plant_name, "latency": stats(latency), "solve": stats(solve),
            "overhead": stats(lat - np.asarray(solve)), "step0_latency": stats(first_latency),
            "step0_solve": stats(first_solve), "statuses": statuses,
            "meets_target": bool(np.percentile(lat, 95) < P.dt / 5)}


def screenshot(path: str, scenario: str = "m3pi_dynamic", draw_at_step: int = 4, shot_at_step: int = 19) -> None:
    """A picture of the page for the README: an obstacle drawn across the plan, then the run goes on."""
    from playwright.sync_api import sync_playwright

    proc = subprocess.Popen([sys.executable, "-m", "mtlmilp", "serve", scenario, "--port", "0", "--speed", "2",
                             "--budget", "1"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    address = re.search(r"http://(127\.0\.0\.1:\d+)/", proc.stdout.readline()).group(1)

    def wait(page, expr, timeout=60):
        deadline = time.monotonic() + timeout
        while not page.evaluate(expr):
            if time.monotonic() > deadline:
                raise SystemExit(f"timed out: {expr}")
            time.sleep(0.05)

    try:
        with sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=os.environ.get("MTLMILP_CHROMIUM", "/usr/bin/chromium"))
            page = browser.new_page(viewport={"width": 1120, "height": 660})
            page.goto(f"http://{address}/")
            wait(page, f"window.mtl.last && window.mtl.last.step >= {draw_at_step}")
            page.click("#pause")
            wait(page, "window.mtl.world.phase === 'paused'")
            plan = page.evaluate("window.mtl.last.plan_y")
            cx, cy = plan[min(6, len(plan) - 1)]
            a = page.evaluate(f"window.mtl.toScreen({cx - 0.05}, {cy + 0.05})")
            b = page.evaluate(f"window.mtl.toScreen({cx + 0.05}, {cy - 0.05})")
            page.mouse.move(a["x"], a["y"])
            page.mouse.down()
            page.mouse.move(b["x"], b["y"], steps=6)
            page.mouse.up()
            wait(page, "window.mtl.world.regions.obstacle1")
            page.click("#pause")
            wait(page, f"window.mtl.last.step >= {shot_at_step}")
            page.screenshot(path=path)
            browser.close()
    finally:
        proc.terminate()
        proc.wait(timeout=10)
    print(f"wrote {path}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenarios", nargs="+", default=["m3pi_dynamic", "phi2"])
    ap.add_argument("--steps", type=int, default=200, help="measured steps per scenario (after step 0)")
    ap.add_argument("--plant", default="model")
    ap.add_argument("--json", default=None, help="write the results as JSON")
    ap.add_argument("--screenshot", default=None, metavar="PNG",
                    help="only take the README's picture of the page (m3pi_dynamic; needs playwright + chromium)")
    args = ap.parse_args(argv)
    if args.screenshot:
        screenshot(args.screenshot)
        return 0
    load = os.getloadavg()
    rows = [measure(name, args.steps, args.plant) for name in args.scenarios]
    load_after = os.getloadavg()
    print(f"load average before {load[0]:.2f}, after {load_after[0]:.2f} ({os.cpu_count()} cores)")
    print("| scenario | dt | steps | latency p50 / p95 / max (ms) | controller solve_s p50 / p95 / max (ms) "
          "| overhead p50 / p95 (ms) | target p95 < dt/5 | step 0 latency (ms) | statuses |")
    print("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        L, S, O = r["latency"], r["solve"], r["overhead"]
        print(f"| {r['scenario']} | {r['dt_s']:g} s | {r['steps']} | {L['p50_ms']:.2f} / {L['p95_ms']:.2f} / "
              f"{L['max_ms']:.1f} | {S['p50_ms']:.2f} / {S['p95_ms']:.2f} / {S['max_ms']:.1f} | "
              f"{O['p50_ms']:.2f} / {O['p95_ms']:.2f} | {r['target_p95_ms']:.0f} ms: "
              f"{'met' if r['meets_target'] else 'NOT met'} | {r['step0_latency']['p50_ms']:.0f} | "
              f"{', '.join(f'{k} {v}' for k, v in sorted(r['statuses'].items()))} |")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump({"load_before": load, "load_after": load_after, "results": rows}, fh, indent=2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
