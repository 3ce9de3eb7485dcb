"""``mtlmilp demo``: solve the bundled paper scenarios and the reactive one, write their pictures."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from . import EXIT_OK, EXIT_SOLVER_ERROR, atomic_output
from ..solvers.registry import method_names, select

#: Open-loop scenarios (one optimal trajectory each) and the receding-horizon one.
OPEN_LOOP = ("phi1", "phi2", "m3pi_static")
RECEDING_HORIZON = "m3pi_dynamic"

#: The receding-horizon run keeps rho_d between samples too (issue 10: ``--continuous-time``); its
#: re-plan when the obstacle appears takes a few times longer than in sample mode, so each step gets
#: this many sample times of compute (on a shared 2-core machine the default budget of one dt can run out).
RHC_BUDGET_STEPS = 5


def register(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "demo",
        help="solve the paper's scenarios and the dynamic one; write plots and an animation",
        description=("Solve the bundled paper scenarios (" + ", ".join(OPEN_LOOP) + ") once each and run the "
                     f"receding-horizon controller on {RECEDING_HORIZON} (an obstacle appears at 7.5 s) with the "
                     "guarantee between samples (--continuous-time); write a "
                     "plot per scenario and a GIF of the reactive run into the output folder. Exit 0 only if "
                     "every result is verified (robustness >= rho_d by the monitor, dynamics satisfied)."),
    )
    p.add_argument("--out", type=Path, default=Path("mtlmilp-demo"), metavar="DIR",
                   help="output folder (default ./mtlmilp-demo)")
    p.add_argument("--method", default=None, choices=method_names(),
                   help="synthesis method (default: what auto picks, bnb on these scenarios)")
    p.set_defaults(func=run)
    return p


def default_method() -> str:
    """The method ``auto`` picks for the bundled scenarios on HiGHS (:func:`mtlmilp.solvers.registry.select`)."""
    from ..scenarios import load_scenario

    return select(load_scenario(OPEN_LOOP[0]).problem).name


def solve_open_loop(name: str, method: str, out: Path):
    """Solve bundled scenario ``name`` and save its figure; returns ``(result, path)``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..plotting.trajectory import plot_inputs, plot_scenario
    from ..scenarios import load_scenario
    from ..solvers.api import solve

    sc = load_scenario(name)
    result = solve(sc.problem, method)
    fig, (ax, ax_u) = plt.subplots(1, 2, figsize=(11, 4.8), gridspec_kw={"width_ratios": [1.35, 1]})
    try:
        plot_scenario(result if result.ok else None, sc.problem, ax=ax, workspace=sc.workspace)
        if result.ok:
            plot_inputs(result, ax=ax_u, problem=sc.problem)
            ax_u.set_title("inputs u_k", fontsize=10)
        else:
            ax_u.set_visible(False)
        ax.set_title(f"{name}: {method}, {result.status}"
                     + ("" if result.cost is None else f", J = {result.cost:.4g}")
                     + ("" if result.robustness is None else f", rho = {result.robustness:.3g}"), fontsize=10)
        path = out / f"{name}.png"
        with atomic_output(str(path)) as tmp:
            fig.savefig(tmp, dpi=110, bbox_inches="tight")
    finally:
        plt.close(fig)
    return result, path


def run_receding_horizon(name: str, method: str, out: Path):
    """Run Algorithm 2 on ``name``; save the summary plot and the GIF. Returns ``(result, [paths])``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..control import controller_for_scenario
    from ..plotting.animation import animate_rhc, plot_rhc
    from ..scenarios import load_scenario

    sc = load_scenario(name)
    result = controller_for_scenario(sc, method=method, continuous_time=True,
                                     budget=RHC_BUDGET_STEPS * sc.problem.dt).run()
    fig, ax = plt.subplots(figsize=(7, 5.5))
    try:
        plot_rhc(result, sc, ax=ax)
        png = out / f"{name}.png"
        with atomic_output(str(png)) as tmp:
            fig.savefig(tmp, dpi=110, bbox_inches="tight")
    finally:
        plt.close(fig)
    gif = out / f"{name}.gif"
    with atomic_output(str(gif)) as tmp:
        animate_rhc(result, sc, tmp)
    return result, [png, gif]


def run(args: argparse.Namespace) -> int:
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    method = args.method or default_method()
    t0 = time.perf_counter()
    all_ok = True
    for name in OPEN_LOOP:
        t = time.perf_counter()
        result, path = solve_open_loop(name, method, out)
        all_ok &= result.ok
        what = (f"{result.status}, J = {result.cost:.4f}, robustness {result.robustness:.3f} >= rho_d {result.rho_d:g}"
                if result.ok else f"{result.status}: {result.message}")
        print(f"{path}  {name} ({method}): {what}  [{time.perf_counter() - t:.1f} s]", flush=True)
    t = time.perf_counter()
    rhc, paths = run_receding_horizon(RECEDING_HORIZON, method, out)
    all_ok &= rhc.ok
    replans = sum(s.status == "planned" for s in rhc.steps)
    what = (f"{rhc.status}, executed robustness {rhc.robustness:.3f} at the samples and "
            f"{rhc.robustness_continuous:.3f} between them (rho_d {rhc.rho_d:g}, --continuous-time), "
            f"{len(rhc.steps)} steps, {replans} planned")
    for p in paths:
        print(f"{p}  {RECEDING_HORIZON} (receding horizon, {method}): {what}  [{time.perf_counter() - t:.1f} s]",
              flush=True)
    print(f"demo {'verified' if all_ok else 'FAILED'}: {len(OPEN_LOOP) + 1} scenarios, "
          f"{time.perf_counter() - t0:.1f} s, files in {out}/")
    return EXIT_OK if all_ok else EXIT_SOLVER_ERROR
