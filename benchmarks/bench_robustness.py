"""Robustness of a 10,000-step trajectory: mtlmilp's monitor against RTAMT 0.4.10.

Formula (linear atoms for both, so that like is compared with like)::

    G[0,50] (F[0,20] a) & (b U[0,50] c)      a: x <= 0.5,  b: y >= -0.8,  c: x + y >= 1.2

with dt = 0.5 s, so the bounds are 100, 40 and 100 steps.  Prints the median
time over repeats (``time.perf_counter``) for each, the ratio, and checks that
both give the same value at step 0.  Targets: ours >= 5x faster than RTAMT and
under 10 ms.

Run:  python3 benchmarks/bench_robustness.py [--steps 10000] [--repeats 7]
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import time

import numpy as np

from mtlmilp.logic import Monitor

OURS = "G[0,50] (F[0,20] x <= 0.5) & (y >= -0.8 U[0,50] x + y >= 1.2)"
THEIRS = "(always[0:50] (eventually[0:20] (x <= 0.5))) and ((y >= -0.8) until[0:50] (x + y >= 1.2))"
DT = 0.5


def trajectory(steps: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    t = np.arange(steps) * DT
    x = np.sin(0.05 * t) + 0.3 * rng.standard_normal(steps)
    y = np.cos(0.03 * t) + 0.3 * rng.standard_normal(steps)
    return np.column_stack([x, y])


def median_time(fn, repeats: int) -> tuple[float, object]:
    times, out = [], None
    for _ in range(repeats):
        start = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times), out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=10_000)
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--rtamt-repeats", type=int, default=3)
    args = parser.parse_args(argv)

    Y = trajectory(args.steps)
    print(f"machine: {platform.platform()}, {platform.processor() or platform.machine()}, "
          f"{os.cpu_count()} CPUs, Python {platform.python_version()}, numpy {np.__version__}")
    print(f"formula: {OURS}   ({args.steps} samples, dt = {DT} s)")

    monitor = Monitor(OURS, None, DT, output_names=("x", "y"))
    monitor.evaluate(Y)  # warm-up: resolves the output columns once
    ours_t, ours = median_time(lambda: monitor.evaluate(Y), args.repeats)
    ours_nw_t, _ = median_time(lambda: monitor.evaluate(Y, witness=False), args.repeats)
    print(f"mtlmilp  : {ours_t * 1e3:9.2f} ms  (median of {args.repeats}, with witness; "
          f"{ours_nw_t * 1e3:.2f} ms without)   value {ours.value:+.6f}")

    try:
        import rtamt
    except ImportError:
        print("rtamt is not installed: no comparison")
        return 0

    def run_rtamt():
        spec = rtamt.StlDiscreteTimeSpecification()
        spec.declare_var("x", "float")
        spec.declare_var("y", "float")
        spec.spec = THEIRS
        spec.set_sampling_period(DT, "s", 0.1)
        spec.parse()
        return spec.evaluate({"time": list(range(args.steps)), "x": Y[:, 0].tolist(), "y": Y[:, 1].tolist()})

    theirs_t, theirs = median_time(run_rtamt, args.rtamt_repeats)
    theirs_value = float(theirs[0][1])
    print(f"RTAMT    : {theirs_t * 1e3:9.2f} ms  (median of {args.rtamt_repeats}, parse + evaluate)"
          f"   value {theirs_value:+.6f}")
    ratio = theirs_t / ours_t
    same = abs(ours.value - theirs_value) <= 1e-9
    signal = np.array([v for _, v in theirs], dtype=float)
    both = np.isfinite(signal) & np.isfinite(ours.signal)
    print(f"signals  : agree at {int(both.sum())} finite steps: {bool(np.allclose(signal[both], ours.signal[both]))}")
    print(f"ratio    : {ratio:9.1f}x faster   same value: {same}")
    print(f"targets  : >= 5x faster: {ratio >= 5}   < 10 ms: {ours_t < 0.010}")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
