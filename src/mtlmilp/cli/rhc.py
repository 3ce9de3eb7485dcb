"""``mtlmilp rhc SCENARIO``: run the receding-horizon controller (Algorithm 2) over a scenario's events."""

from __future__ import annotations

import argparse
import sys

from . import (
    ANIMATION_SUFFIXES, EXIT_BAD_INPUT, EXIT_CODES_HELP, EXIT_INFEASIBLE, EXIT_OK, Report, add_objective_option,
    atomic_output, check_output, error, plot_suffixes, warn_unused_regions, with_objective, write_record,
)

RHC_EXIT_HELP = EXIT_CODES_HELP + """
for rhc: 0 when the executed trajectory satisfies the formula with robustness >= rho_d,
  3 when it does not: satisfied_below_margin (the formula holds, with less than rho_d; the summary
  says by how much and when) or violated (the steps say why: fallbacks, infeasible remainders)"""


def register(subparsers) -> argparse.ArgumentParser:
    from ..control.plants import PLANT_ALIASES, PLANTS
    from ..scenarios import list_scenarios
    from ..solvers.backends import BACKENDS
    from ..solvers.registry import AUTO_ORDER, method_names

    p = subparsers.add_parser(
        "rhc", help="receding-horizon control in a changing world (Algorithm 2)",
        description="Run the receding-horizon controller on a scenario, applying its [[events]] as they happen.",
        epilog=RHC_EXIT_HELP, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("scenario", metavar="SCENARIO",
                   help=f"a scenario TOML file or a bundled name ({', '.join(list_scenarios())})")
    p.add_argument("--method", choices=method_names(auto=True), default=None,
                   help=f"synthesis method (default auto: the first of {', '.join(AUTO_ORDER)} that accepts the "
                        "scenario and --solver; a method that cannot is refused before the run, exit 2)")
    add_objective_option(p)
    p.add_argument("--budget", type=float, default=None, metavar="S", help="compute seconds per step (default dt)")
    p.add_argument("--plant", choices=(*PLANTS, *PLANT_ALIASES), default="model",
                   help="the plant driven: the planning model itself (default; 'double_integrator' is an old name "
                        "for it) or the m3pi unicycle, which needs the 2-D double integrator")
    p.add_argument("--solver", choices=BACKENDS, default="highs", help="MILP/LP backend (default highs)")
    p.add_argument("--continuous-time", action="store_true",
                   help="plan every step with rho_d between samples too (default: the scenario's [spec] continuous_time)")
    p.add_argument("--disturbance", choices=("uniform", "worst"), default=None,
                   help="push the plant with the scenario's [disturbance]: w_k drawn uniformly in the box every step "
                        "(seeded by --disturbance-seed), or 'worst', the robust policy's worst disturbance sequence "
                        "(the adversary's, from a robust solve of the scenario); the controller re-plans from the "
                        "measured state (robustly when the scenario has [spec] robust = true, else nominally) and "
                        "the JSON lists the disturbances applied")
    p.add_argument("--disturbance-seed", type=int, default=None, metavar="S",
                   help="seed of the uniform disturbance draws (implies --disturbance uniform)")
    p.add_argument("--json", metavar="PATH|-", default=None, help="write the run as JSON (to stdout with '-')")
    p.add_argument("--animate", metavar="PATH.gif", default=None, help="write a GIF of the run")
    p.add_argument("--plot", metavar="PATH.png", default=None, help="save a summary figure")
    p.add_argument("--verbose", "-v", action="store_true", help="print every step")
    p.set_defaults(func=run)
    return p


def _progress_bar(stream):
    """The benchmarks' one-line progress bar (:class:`mtlmilp.report.ProgressBar`), one tick per step."""
    from ..report import ProgressBar as Progress

    bar = None

    def show(rec, n):
        nonlocal bar
        if bar is None:
            bar = Progress(n, "rhc", stream)
        bar.done = rec.step  # steps are reported in order; advance() counts this one
        bar.advance(f"step {rec.step + 1}/{n} {rec.status}")
        if rec.step + 1 == n:
            bar.close()
    return show


def run(args: argparse.Namespace) -> int:
    from ..control import controller_for_scenario
    from ..scenarios import load_scenario

    scenario = with_objective(load_scenario(args.scenario), args.objective)
    warn_unused_regions(scenario)
    if args.budget is not None and not args.budget > 0:
        error(f"--budget must be positive seconds, got {args.budget:g}")
        return EXIT_BAD_INPUT
    problem = (check_output(args.json, "--json")
               or (check_output(args.plot, "--plot", plot_suffixes()) if args.plot is not None else None)
               or check_output(args.animate, "--animate", ANIMATION_SUFFIXES))
    if problem:
        error(problem)
        return EXIT_BAD_INPUT
    progress = _progress_bar(sys.stderr) if sys.stderr.isatty() else None
    import warnings

    with warnings.catch_warnings():  # said once, as one line, below
        warnings.simplefilter("ignore", UserWarning)
        controller = controller_for_scenario(scenario, method=args.method, budget=args.budget, plant=args.plant,
                                             solver=args.solver, progress=progress,
                                             continuous_time=args.continuous_time)
    pushed = None
    if args.disturbance is not None or args.disturbance_seed is not None:
        pushed = disturbed_plant(scenario, controller.plant, args.disturbance or "uniform", args.disturbance_seed or 0,
                                 args.solver)
        controller.plant = pushed
    report = Report()  # a closed stdout (`| head -1`) must not cost the files asked for
    for why in controller.warnings:  # before the run: it may take a while and then end "violated"
        report.print(f"mtlmilp: warning: {why}", file=sys.stderr)
    result = controller.run()
    out = sys.stderr if args.json == "-" else sys.stdout
    report.print(summary(result, scenario, verbose=args.verbose), file=out)
    if pushed is not None:
        report.print(f"  disturbances: {args.disturbance or 'uniform'}"
                     + (f" (seed {args.disturbance_seed or 0})" if (args.disturbance or "uniform") == "uniform" else "")
                     + f", {len(pushed.applied)} applied", file=out)
    if args.json is not None:
        record = result.to_dict()
        if pushed is not None:
            record["disturbances"] = {"mode": args.disturbance or "uniform", "seed": args.disturbance_seed,
                                      "applied": pushed.applied}
        write_record(record, scenario, args.json, report)
    if args.plot is not None:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        from ..plotting.animation import plot_rhc

        fig = plot_rhc(result, scenario).figure  # sized for the summary and the worlds below it
        try:
            with atomic_output(args.plot) as tmp:
                fig.savefig(tmp, dpi=120, bbox_inches="tight")  # the legend sits outside the axes
        finally:
            plt.close(fig)
    if args.animate is not None:
        from ..plotting.animation import animate_rhc

        with atomic_output(args.animate) as tmp:
            animate_rhc(result, scenario, tmp)
    return report.exit_code(EXIT_OK if result.ok else EXIT_INFEASIBLE)


def disturbed_plant(scenario, plant, mode: str, seed: int, solver: str):
    """``plant`` pushed by the scenario's disturbance (:class:`~mtlmilp.control.plants.DisturbedPlant`).

    ``worst`` replays the worst disturbance of the scenario's robust policy (a robust solve with method
    ``full``); a scenario without ``[disturbance]``, or without a certified robust policy, is refused.
    """
    from dataclasses import replace

    from ..control.plants import DisturbedPlant
    from ..errors import SpecError
    from ..solvers.api import solve

    problem = scenario.problem
    if problem.disturbance is None:
        raise SpecError("--disturbance needs a [disturbance] table (matrix, lower, upper) in the scenario")
    sequence = None
    if mode == "worst":
        res = solve(replace(problem, robust=True), "full", solver=solver)
        if res.robust is None:
            raise SpecError(f"--disturbance worst: the robust solve found no policy to attack ({res.status.value}: "
                            f"{res.message})")
        sequence = res.robust.worst_disturbance
    return DisturbedPlant(plant, problem.disturbance, seed=seed, sequence=sequence)


def summary(result, scenario, verbose: bool = False) -> str:
    r = result
    lat = r.latency()
    counts: dict[str, int] = {}
    for s in r.steps:
        counts[s.status] = counts.get(s.status, 0) + 1
    lines = [f"{scenario.name}: {r.status}  (receding horizon, method {r.method}, plant {r.plant}, "
             f"{len(r.steps)} steps of {r.dt:g} s, budget {r.budget_s:g} s)",
             f"  robustness of the executed trajectory = {r.robustness:.6g} (required rho_d = {r.rho_d:g})",
             *([f"  the formula holds, {r.shortfall}"] if r.shortfall is not None else []),
             f"  continuous-time robustness of the executed path >= "
             f"{r.robustness_continuous if r.robustness_continuous is not None else float('nan'):.6g} "
             f"({'required' if r.continuous_time else 'not required'})",
             "  steps: " + ", ".join(f"{k} {v}" for k, v in sorted(counts.items())),
             f"  per-step time: median {lat['median_s'] * 1e3:.2f} ms, p95 {lat['p95_s'] * 1e3:.2f} ms, "
             f"max {lat['max_s'] * 1e3:.2f} ms, total {lat['total_s']:.3f} s"]
    if r.plant != "model":
        d = r.deviation
        lines.append(f"  plant vs model: max open-loop deviation {d.get('max_open_loop_m', 0):.3g} m, "
                     f"max one-step {d.get('max_one_step_m', 0):.3g} m, wheel saturation "
                     f"{d.get('wheel_saturated_s', 0):.3g} s")
    for s in r.steps:
        if verbose or s.regions_changed or s.status not in ("kept", "planned"):
            changed = f" regions changed: {', '.join(s.regions_changed)};" if s.regions_changed else ""
            rob = "-" if s.robustness is None else f"{s.robustness:.4g}"
            lines.append(f"  step {s.step:>3} t={s.time:5.1f}s {s.status:<10}{changed} rho(past+plan)={rob} "
                         f"{s.solve_s * 1e3:.1f} ms{(' — ' + s.message) if s.message and s.status != 'kept' else ''}")
    return "\n".join(lines)
