"""Receding-horizon control under position-measurement noise on m3pi_dynamic (issue 27, item 1).

Run:  python benchmarks/bench_noise.py [--sigmas 0.001 0.002] [--seeds 20] [--budget S]

The model plant's measured position carries seeded Gaussian error (``NoisyMeasurement``); the
controller runs with ``strict_budget=False`` and a budget no step reaches (``--budget``, default
60 s), so every run is deterministic, whatever the load.  Per noise level and seed it records the
step statuses, the verdict and the executed (measured) robustness, and whether the run reaches the
goal: every sample of ``G[17.5,20] goal`` inside the goal box, measured and true.  Per step it
records the CPU seconds of ``controller.step`` (``time.process_time``), and classes the re-plans
(``planned`` steps) as *after a shortfall* (the measured past alone kept ``rho_d`` out of reach,
``past_robustness`` set) or *ordinary*; a noise-free run gives the baseline re-plan (the event step)
and kept steps.

Targets: no ``infeasible`` step; no ``violated`` verdict where the executed robustness is ``>= 0``;
every run reaches the goal; the median CPU of a step after a shortfall no higher than that of an
ordinary re-plan (pooled), and within 10% of it at the same step index (paired: later steps have
shorter remainders, so pooled medians favour the shortfall steps, which come late).  Runs with the library of the current PYTHONPATH (``past_robustness`` and the
``satisfied_below_margin`` verdict are read where they exist, so an older library can be compared).
"""

import argparse
import statistics
import time

import numpy as np

from mtlmilp.control import ModelPlant, controller_for_scenario
from mtlmilp.scenarios import load_scenario

try:
    from mtlmilp.control import NoisyMeasurement
except ImportError:  # an older library: the same seeded error, here
    class NoisyMeasurement:  # noqa: D101 - mirrors mtlmilp.control.plants.NoisyMeasurement
        def __init__(self, plant, sigma, states, seed=0):
            self.plant, self.sigma, self.states, self.seed = plant, sigma, tuple(states), seed
            self.name = "model+noise"

        def _measured(self, x):
            self._true = np.array(x, float)
            out = self._true.copy()
            out[list(self.states)] += self._rng.normal(0.0, self.sigma, len(self.states))
            return out

        @property
        def true_state(self):
            return self._true.copy()

        def reset(self, x0):
            self._rng = np.random.default_rng(self.seed)
            return self._measured(self.plant.reset(x0))

        def step(self, u):
            return self._measured(self.plant.step(u))


def in_box(y, box) -> bool:
    return bool(np.all((y >= box[:, 0]) & (y <= box[:, 1])))


def run_once(sc, sigma: float, seed: int, budget: float) -> dict:
    P = sc.problem
    plant = NoisyMeasurement(ModelPlant(P.system), sigma, (0, 1), seed)
    c = controller_for_scenario(sc, plant=plant, strict_budget=False, budget=budget)
    x = plant.reset(P.x0)
    true = [plant.true_state]
    steps = []
    for i in range(P.horizon_steps):
        t0 = time.process_time()
        rec = c.step(i * P.dt, x)
        cpu = time.process_time() - t0
        steps.append((rec, cpu))
        x = plant.step(rec.applied)
        true.append(plant.true_state)
    r = c.result(x)
    goal = np.array([[-0.65, -0.35], [0.2, 0.5]])
    window = range(int(round(17.5 / P.dt)), P.horizon_steps + 1)
    true_y = np.array(true)[:, :2]
    return {
        "sigma": sigma, "seed": seed, "verdict": str(r.status), "robustness": float(r.robustness),
        "statuses": [str(s.status) for s, _ in steps],
        "fallbacks": [s.fallback for s, _ in steps],
        "shortfall_steps": [s.step for s, _ in steps if getattr(s, "past_robustness", None) is not None],
        "cpu": [(str(s.status), getattr(s, "past_robustness", None) is not None, cpu) for s, cpu in steps],
        "wall": [s.solve_s for s, _ in steps],
        "goal_measured": all(in_box(r.y[k], goal) for k in window),
        "goal_true": all(in_box(true_y[k], goal) for k in window),
    }


def median(values):
    return statistics.median(values) if values else float("nan")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--sigmas", type=float, nargs="+", default=[0.001, 0.002], help="position noise, metres")
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--budget", type=float, default=60.0, help="seconds per step (large: deterministic runs)")
    args = ap.parse_args()
    sc = load_scenario("m3pi_dynamic")
    base = run_once(sc, 0.0, 0, args.budget)
    base_replans = [cpu for st, _, cpu in base["cpu"][1:] if st == "planned"]
    base_kept = [cpu for st, _, cpu in base["cpu"][1:] if st == "kept"]
    print(f"noise-free: {base['verdict']} rho {base['robustness']:.5f}; re-plans (after step 0) "
          f"{len(base_replans)}, CPU median {median(base_replans) * 1e3:.2f} ms; kept {len(base_kept)}, "
          f"CPU median {median(base_kept) * 1e3:.2f} ms")
    t_all = time.process_time()
    misses = []
    for sigma in args.sigmas:
        runs = [run_once(sc, sigma, seed, args.budget) for seed in range(args.seeds)]
        infeasible = sum(s == "infeasible" for r in runs for s in r["statuses"])
        other = sum(s not in ("planned", "kept") for r in runs for s in r["statuses"])
        bad_verdicts = [r for r in runs if r["verdict"] == "violated" and r["robustness"] >= 0]
        no_goal = [r for r in runs if not (r["goal_measured"] and r["goal_true"])]
        verdicts: dict[str, int] = {}
        for r in runs:
            verdicts[r["verdict"]] = verdicts.get(r["verdict"], 0) + 1
        after = [cpu for r in runs for st, short, cpu in r["cpu"][1:] if st == "planned" and short]
        ordinary = [cpu for r in runs for st, short, cpu in r["cpu"][1:] if st == "planned" and not short]
        walls = [w for r in runs for w in r["wall"][1:]]
        # the same step index in both classes (later steps have shorter remainders, so are cheaper)
        by_step: dict[int, tuple[list, list]] = {}
        for r in runs:
            for k, (st, short, cpu) in enumerate(r["cpu"]):
                if k and st == "planned":
                    by_step.setdefault(k, ([], []))[0 if short else 1].append(cpu)
        ratios = [median(a) / median(b) for a, b in by_step.values() if a and b]
        rob = [r["robustness"] for r in runs]
        print(f"\nsigma = {sigma * 1e3:g} mm, {len(runs)} seeds:")
        print(f"  verdicts: {verdicts}; executed robustness min {min(rob):.5f} median {median(rob):.5f} "
              f"max {max(rob):.5f}")
        print(f"  steps infeasible: {infeasible}; other non-planned/kept: {other}; "
              f"violated with robustness >= 0: {len(bad_verdicts)}; runs missing the goal: {len(no_goal)}")
        print(f"  steps with a past shortfall: {sum(len(r['shortfall_steps']) for r in runs)} "
              f"in {sum(bool(r['shortfall_steps']) for r in runs)} runs")
        print(f"  CPU per step (after step 0): re-plan after a shortfall median {median(after) * 1e3:.2f} ms "
              f"(n = {len(after)}), ordinary re-plan median {median(ordinary) * 1e3:.2f} ms (n = {len(ordinary)}); "
              f"wall p95 {np.percentile(walls, 95) * 1e3:.1f} ms, max {max(walls) * 1e3:.1f} ms")
        print(f"  paired by step index ({len(ratios)} steps with both): median of (after a shortfall / ordinary) "
              f"CPU {median(ratios):.2f}")
        if infeasible:
            misses.append(f"sigma {sigma}: {infeasible} infeasible steps")
        if bad_verdicts:
            misses.append(f"sigma {sigma}: {len(bad_verdicts)} violated verdicts with robustness >= 0")
        if no_goal:
            misses.append(f"sigma {sigma}: {len(no_goal)} runs miss the goal (seeds {[r['seed'] for r in no_goal]})")
        if after and ordinary and (median(after) > median(ordinary) or (ratios and median(ratios) > 1.1)):
            misses.append(f"sigma {sigma}: a step after a shortfall is slower than an ordinary re-plan")
    print(f"\ntotal CPU {time.process_time() - t_all:.1f} s")
    print("targets: " + ("all met" if not misses else "MISSED: " + "; ".join(misses)))


if __name__ == "__main__":
    main()
