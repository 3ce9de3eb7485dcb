"""Start-up of the command line: ``mtlmilp solve phi1`` from a fresh interpreter, wall and CPU time.

Each run is a new ``python -m mtlmilp solve phi1`` process; the runs of the trees being compared (this
checkout, and ``--compare SRC`` for another ``src`` directory, e.g. the main branch before a change) and
of a bare ``python -c pass`` are interleaved, so that the load of the machine falls on all of them alike.
Prints the median wall time, the median CPU time (user + system, less noisy on a shared machine) and
each tree's ``-X importtime`` total of ``import mtlmilp``.

Bytecode is compiled once into a private ``PYTHONPYCACHEPREFIX`` (as an installed package would have it)
unless ``--no-bytecode``; one warm-up run per tree fills it and mtlmilp's parser cache.

Run:  python3 benchmarks/bench_startup.py [--runs 15] [--compare /path/to/other/src] [-- solve phi2]
"""

from __future__ import annotations

import argparse
import os
import re
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parents[1] / "src"


def _env(src: Path, pycache: str | None) -> dict:
    env = {**os.environ, "PYTHONPATH": str(src)}
    if pycache:
        env.pop("PYTHONDONTWRITEBYTECODE", None)
        env["PYTHONPYCACHEPREFIX"] = pycache
    return env


def _run(argv: list[str], env: dict) -> tuple[float, float]:
    """(wall s, CPU s) of one child process."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    subprocess.run(argv, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=False)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def _import_time_ms(src: Path, env: dict) -> float:
    err = subprocess.run([sys.executable, "-X", "importtime", "-c", "import mtlmilp"], env=env,
                         capture_output=True, text=True).stderr
    cumulative = [int(m.group(1)) for m in re.finditer(r"\|\s*(\d+) \| mtlmilp$", err, re.MULTILINE)]
    return cumulative[-1] / 1000 if cumulative else float("nan")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=15)
    parser.add_argument("--compare", type=Path, action="append", default=[],
                        help="another src directory to time side by side (repeatable)")
    parser.add_argument("--no-bytecode", action="store_true", help="do not write bytecode (compile every run)")
    parser.add_argument("command", nargs="*", default=["solve", "phi1"], help="the mtlmilp command to time")
    args = parser.parse_args(argv)

    pycache = None if args.no_bytecode else tempfile.mkdtemp(prefix="mtlmilp-pyc-")
    trees = [("this checkout", HERE)] + [(str(p), p.resolve()) for p in args.compare]
    cmd = [sys.executable, "-m", "mtlmilp", *args.command]
    bare = [sys.executable, "-c", "pass"]
    for _, src in trees:  # warm-up: bytecode and the parser cache
        _run(cmd, _env(src, pycache))
    samples = {name: [] for name, _ in trees}
    samples["python -c pass"] = []
    for _ in range(args.runs):
        for name, src in trees:
            samples[name].append(_run(cmd, _env(src, pycache)))
        samples["python -c pass"].append(_run(bare, _env(HERE, pycache)))
    print(f"load average: {' '.join(f'{x:.2f}' for x in os.getloadavg())}; {os.cpu_count()} CPUs; "
          f"{args.runs} runs each, interleaved; bytecode {'off' if pycache is None else 'on'}")
    print(f"command: mtlmilp {' '.join(args.command)}")
    print(f"{'tree':<40} {'wall ms (median)':>17} {'CPU ms (median)':>16} {'import mtlmilp ms':>18}")
    for name, runs in samples.items():
        src = dict(trees).get(name)
        imp = _import_time_ms(src, _env(src, pycache)) if src else float("nan")
        wall = statistics.median(w for w, _ in runs) * 1e3
        cpu = statistics.median(c for _, c in runs) * 1e3
        print(f"{name:<40} {wall:>17.0f} {cpu:>16.0f} {imp:>18.0f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
