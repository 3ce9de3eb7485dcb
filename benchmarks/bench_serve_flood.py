"""Another client's reply time while one client floods `mtlmilp serve` (issue 27).

Each run starts `mtlmilp serve SCENARIO` (a subprocess on 127.0.0.1, a free port) and two clients, each
in its own process so that neither waits for the other's interpreter: the *flooder* sends as fast as it
can for `--flood-s` seconds (by default `pause` messages alternating true/false, the issue's flood), and
the *probe* sends `{"type": "remove", "name": "nothing", "id": k}` every 50 ms from the flood's start
until one second after its end, and times each reply (wall clock, send to the reply with its id).  The
probe's median, p95 and maximum are reported per run and as the median over the runs, with the
server's CPU seconds and the flood's counts (accepted, refused, broadcasts the probe received).

    python3 benchmarks/bench_serve_flood.py                        # phi2, simulate mode, 3 runs
    python3 benchmarks/bench_serve_flood.py --mode robot           # --no-simulate: no solve at all
    python3 benchmarks/bench_serve_flood.py --src /tmp/old/src --src src   # A/B, runs interleaved
    python3 benchmarks/bench_serve_flood.py --flood none           # the probe alone (baseline)

`--src DIR` (repeatable) runs the server with `PYTHONPATH=DIR`: two trees give interleaved runs
(A, B, A, B, ...), so an old copy of the package can be compared with the working tree.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import statistics
import subprocess
import sys
import threading
import time

PROBE_PERIOD_S = 0.05
FLOODS = {
    "toggle": lambda k: '{"type": "pause", "paused": %s}' % ("true" if k % 2 else "false"),
    "resume": lambda k: '{"type": "pause", "paused": false}',
    "junk": lambda k: '{"type": "remove", "name": "nothing"}',
}


# --- the two clients (run as subprocesses of this script) ---------------------------------------

def _client_ready(address: str):
    from websockets.sync.client import connect

    ws = connect(f"ws://{address}/ws", open_timeout=30, max_queue=None, max_size=None).__enter__()
    json.loads(ws.recv(timeout=30))  # the world on connect
    print("ready", flush=True)
    sys.stdin.readline()  # go
    return ws


def probe(address: str, seconds: float) -> None:
    ws = _client_ready(address)
    latencies: list[float] = []
    sent_at: list[float] = []
    seen: dict[str, int] = {}
    k, end = 0, time.monotonic() + seconds
    while time.monotonic() < end:
        t0 = time.perf_counter()
        sent_at.append(time.monotonic())
        ws.send(json.dumps({"type": "remove", "name": "nothing", "id": k}))
        while True:
            message = json.loads(ws.recv(timeout=120))
            if message.get("id") == k:
                break
            seen[message["type"]] = seen.get(message["type"], 0) + 1
        latencies.append(time.perf_counter() - t0)
        k += 1
        time.sleep(PROBE_PERIOD_S)
    ws.close()
    print(json.dumps({"latency_s": latencies, "sent_at": sent_at, "seen": seen}), flush=True)


def flood(address: str, seconds: float, kind: str) -> None:
    ws = _client_ready(address)
    make = FLOODS[kind]
    counts: dict[str, int] = {}
    stop = threading.Event()

    def drain():
        while not stop.is_set():
            try:
                message = json.loads(ws.recv(timeout=0.5))
            except TimeoutError:
                continue
            except Exception:  # noqa: BLE001 - closed
                return
            key = message["type"]
            if key == "error":
                key = "refused" if message["message"].startswith(("rate limit", "busy")) else "error"
            counts[key] = counts.get(key, 0) + 1

    reader = threading.Thread(target=drain, daemon=True)
    reader.start()
    sent, end = 0, time.monotonic() + seconds
    while time.monotonic() < end:
        ws.send(make(sent))
        sent += 1
    time.sleep(1.5)  # the replies still on their way
    stop.set()
    reader.join(timeout=5)
    ws.close()
    print(json.dumps({"sent": sent, "replies": counts}), flush=True)


# --- one run --------------------------------------------------------------------------------------

def _cpu_s(pid: int) -> float:
    with open(f"/proc/{pid}/stat", encoding="ascii") as fh:
        fields = fh.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _spawn(args: list[str], env: dict) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, os.path.abspath(__file__), *args], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, text=True, env=env)


def one_run(src: str | None, scenario: str, mode: str, kind: str, flood_s: float) -> dict:
    env = os.environ.copy()
    if src is not None:
        env["PYTHONPATH"] = os.path.abspath(src)
    extra = ["--no-simulate"] if mode == "robot" else ["--speed", "1"]
    server = subprocess.Popen([sys.executable, "-m", "mtlmilp", "serve", scenario, "--port", "0", *extra],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    try:
        match = re.search(r"http://(127\.0\.0\.1:\d+)/", server.stdout.readline())  # type: ignore[union-attr]
        if not match:
            raise SystemExit(f"the server did not start: {server.stderr.read()}")  # type: ignore[union-attr]
        address = match.group(1)
        clients = [_spawn(["--role", "probe", address, "--flood-s", str(flood_s + 1)], env)]
        if kind != "none":
            clients.append(_spawn(["--role", "flood", address, "--flood-s", str(flood_s), "--flood", kind], env))
        for c in clients:
            assert c.stdout.readline().strip() == "ready"  # type: ignore[union-attr]
        time.sleep(1.0 if mode == "simulate" else 0.2)  # simulate: the first plan (no budget) is made
        cpu0 = _cpu_s(server.pid)
        for c in clients:
            c.stdin.write("go\n")  # type: ignore[union-attr]
            c.stdin.flush()  # type: ignore[union-attr]
        results = [json.loads(c.stdout.readline()) for c in clients]  # type: ignore[union-attr]
        cpu = _cpu_s(server.pid) - cpu0
        for c in clients:
            c.wait(timeout=30)
    finally:
        server.terminate()
        server.wait(timeout=10)
    lat = sorted(x * 1e3 for x in results[0]["latency_s"])
    return {"src": src, "p50_ms": statistics.median(lat), "p95_ms": lat[int(0.95 * (len(lat) - 1))],
            "max_ms": lat[-1], "probes": len(lat), "worst_sent_at": results[0]["sent_at"][
                max(range(len(lat)), key=results[0]["latency_s"].__getitem__)], "seen": results[0]["seen"], "server_cpu_s": cpu,
            "flood": results[1] if len(results) > 1 else None}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="phi2")
    ap.add_argument("--mode", choices=("simulate", "robot"), default="simulate",
                    help="simulate: the server steps the plant (a solve every dt); robot: --no-simulate, nothing solves")
    ap.add_argument("--flood", choices=(*FLOODS, "none"), default="toggle")
    ap.add_argument("--flood-s", type=float, default=3.0, help="seconds of flood per run")
    ap.add_argument("--runs", type=int, default=3, help="runs per source tree")
    ap.add_argument("--src", action="append", default=None, help="PYTHONPATH of the server (repeat to compare)")
    ap.add_argument("--json", default=None)
    ap.add_argument("--role", choices=("probe", "flood"), default=None, help=argparse.SUPPRESS)
    ap.add_argument("address", nargs="?", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.role == "probe":
        probe(args.address, args.flood_s)
        return 0
    if args.role == "flood":
        flood(args.address, args.flood_s, args.flood)
        return 0

    sources = args.src or [None]
    load = os.getloadavg()
    rows = []
    for r in range(args.runs):
        for src in sources:  # interleaved: A, B, A, B, ...
            row = one_run(src, args.scenario, args.mode, args.flood, args.flood_s)
            rows.append(row)
            f = row["flood"] or {}
            print(f"run {r + 1} {src or '(installed)'}: probe p50 {row['p50_ms']:.1f} p95 {row['p95_ms']:.1f} "
                  f"max {row['max_ms']:.1f} ms ({row['probes']} probes; saw {row['seen']}); server CPU "
                  f"{row['server_cpu_s']:.2f} s; flood sent {f.get('sent', 0)} replies {f.get('replies', {})}",
                  flush=True)
    load_after = os.getloadavg()
    print(f"\n{args.scenario}, {args.mode} mode, flood {args.flood} for {args.flood_s:g} s; load average "
          f"{load[0]:.2f} before, {load_after[0]:.2f} after ({os.cpu_count()} cores)")
    print("| server | runs | probe p50 (ms) | p95 (ms) | max (ms) | max over runs (ms) | server CPU (s) |")
    print("|---|---|---|---|---|---|---|")
    for src in sources:
        mine = [r for r in rows if r["src"] == src]

        def med(key, mine=mine):
            return statistics.median(r[key] for r in mine)

        print(f"| {src or '(installed)'} | {len(mine)} | {med('p50_ms'):.1f} | {med('p95_ms'):.1f} | "
              f"{med('max_ms'):.1f} | {max(r['max_ms'] for r in mine):.1f} | {med('server_cpu_s'):.2f} |")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump({"load_before": load, "load_after": load_after, "args": vars(args), "runs": rows}, fh, indent=2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
