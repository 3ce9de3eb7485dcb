"""``mtlmilp solve SCENARIO``: build a scenario's problem, solve it once, report, write JSON and a plot."""

from __future__ import annotations

import argparse
import sys

from . import (
    ANIMATION_SUFFIXES, EXIT_BAD_INPUT, EXIT_CODES_HELP, EXIT_INFEASIBLE, EXIT_INTERRUPTED, EXIT_NOT_FOUND, EXIT_OK, EXIT_SOLVER_ERROR,
    EXIT_TIME_LIMIT, Report, add_objective_option, atomic_output, check_output, error, plot_suffixes,
    warn_unused_regions, with_objective, write_record,
)
from ..status import Status

STATUS_EXIT = {
    Status.OPTIMAL: EXIT_OK,
    Status.FEASIBLE: EXIT_OK,
    Status.INFEASIBLE: EXIT_INFEASIBLE,
    Status.NOT_FOUND: EXIT_NOT_FOUND,
    Status.TIME_LIMIT: EXIT_TIME_LIMIT,
    Status.ERROR: EXIT_SOLVER_ERROR,
    Status.INTERRUPTED: EXIT_INTERRUPTED,
}


def register(subparsers) -> argparse.ArgumentParser:
    from ..scenarios import list_scenarios
    from ..solvers.backends import BACKENDS
    from ..solvers.full import ENCODINGS
    from ..solvers.registry import method_help, method_names

    p = subparsers.add_parser(
        "solve",
        help="solve a scenario once (optimal open-loop trajectory)",
        description="Solve a scenario's synthesis problem once and report the verified result.",
        epilog=EXIT_CODES_HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("scenario", metavar="SCENARIO",
                   help=f"a scenario TOML file, or a bundled scenario's name ({', '.join(list_scenarios())})")
    p.add_argument("--method", choices=method_names(auto=True), default=None,
                   help="synthesis method (default: the scenario's [solver] method, else auto). "
                        + method_help())
    p.add_argument("--encoding", choices=ENCODINGS, default=None,
                   help="MILP encoding (default: the scenario's, else the method's own: boolean)")
    p.add_argument("--solver", choices=BACKENDS, default=None,
                   help="MILP backend (default: the scenario's, else highs)")
    add_objective_option(p)
    p.add_argument("--bnb-relaxation", choices=_BnbChoices("RELAXATIONS"), default=None, metavar="RELAXATION",
                   help="method bnb: the relaxation of undecided disjunctions in the node LPs, one of "
                        "%(choices)s (default auto: step for max_robustness, off otherwise)")
    p.add_argument("--bnb-branching", choices=_BnbChoices("BRANCHINGS"), default=None, metavar="RULE",
                   help="method bnb: the branching rule, one of %(choices)s (default auto: robust, the least "
                        "robust instance)")
    p.add_argument("--continuous-time", action="store_true",
                   help="require rho_d between samples too, on the true path (default: the scenario's "
                        "[spec] continuous_time)")
    p.add_argument("--robust", action="store_true",
                   help="synthesise a policy that meets rho_d and every bound for every disturbance of the "
                        "scenario's [disturbance] box, certified by an exact adversary (default: [spec] robust)")
    p.add_argument("--policy", choices=("open-loop", "affine"), default=None,
                   help="robust synthesis's policy class: affine disturbance feedback u_k = v_k + sum_j<k K_kj w_j "
                        "(default: [spec] policy, else affine) or open loop (K = 0)")
    p.add_argument("--time-limit", type=float, default=None, metavar="S", help="seconds for the whole method")
    p.add_argument("--threads", type=int, default=1, help="solver threads (default 1)")
    p.add_argument("--mip-gap", type=float, default=1e-6, help="relative MIP gap (default 1e-6)")
    p.add_argument("--json", metavar="PATH|-", default=None,
                   help="write the result as JSON to PATH, or to stdout with '-' (the summary then goes to stderr)")
    p.add_argument("--plot", metavar="PATH.png", default=None, help="save a figure of the regions and trajectory")
    p.add_argument("--animate", metavar="PATH.gif", default=None,
                   help="write a GIF of the plan: the system (every agent of a team) moving along its path")
    p.add_argument("--write-model", metavar="PATH.mps|PATH.lp", default=None,
                   help="also write the full MILP (the --encoding's, for any other MILP solver) before solving")
    p.add_argument("--verbose", "-v", action="store_true",
                   help="log every incumbent as it is found (every method), and the per-iteration trace of lazy "
                        "methods; on a terminal a live progress line (nodes, incumbent, bound, gap, time) is shown "
                        "either way")
    p.add_argument("--solver-log", action="store_true", help="let the MILP solver print its log")
    p.set_defaults(func=run)
    return p


class _BnbChoices:
    """The values of a ``bnb`` option, read from :mod:`mtlmilp.solvers.bnb` only when argparse needs them
    (checking a given value, or printing help): registering the command must not import the search."""

    def __init__(self, name: str):
        self.name = name

    def _values(self) -> tuple:
        from ..solvers import bnb

        return getattr(bnb, self.name)

    def __contains__(self, value) -> bool:
        return value in self._values()

    def __iter__(self):
        return iter(self._values())


def _bnb_options(args: argparse.Namespace) -> dict:
    """The ``bnb`` method options given on the command line."""
    opts = {"relaxation": args.bnb_relaxation, "branching": args.bnb_branching}
    return {k: v for k, v in opts.items() if v is not None}


def run(args: argparse.Namespace) -> int:
    from ..scenarios import load_scenario
    from ..solvers.api import solve
    from ..solvers.full import MODEL_FORMATS, write_full_model
    from ..solvers.progress import ProgressPrinter

    scenario = with_objective(load_scenario(args.scenario), args.objective)
    warn_unused_regions(scenario)
    if args.time_limit is not None and not args.time_limit > 0:
        error(f"--time-limit must be positive, got {args.time_limit:g}")
        return EXIT_BAD_INPUT
    problem = (check_output(args.json, "--json")
               or (check_output(args.plot, "--plot", plot_suffixes()) if args.plot is not None else None)
               or check_output(args.write_model, "--write-model", MODEL_FORMATS)
               or check_output(args.animate, "--animate", ANIMATION_SUFFIXES))
    if problem:
        error(problem)
        return EXIT_BAD_INPUT
    defaults = scenario.solver
    method = args.method or defaults.method
    bnb_options = _bnb_options(args)
    if bnb_options and method != "bnb":
        given = " and ".join(f"--bnb-{k}" for k in bnb_options)
        error(f"{given} {'needs' if len(bnb_options) == 1 else 'need'} --method bnb (the method is {method})")
        return EXIT_BAD_INPUT
    encoding = args.encoding or defaults.encoding
    backend = args.solver or defaults.solver
    time_limit = args.time_limit if args.time_limit is not None else defaults.time_limit
    problem = scenario.problem
    if args.continuous_time and not problem.continuous_time:
        problem = with_continuous_time(problem)
    if args.robust or args.policy is not None:
        if problem.disturbance is None:
            error(f"{'--robust' if args.robust else '--policy'} needs a [disturbance] table (matrix, lower, upper) "
                  "in the scenario")
            return EXIT_BAD_INPUT
        problem = with_robust(problem, args.robust or problem.robust, args.policy)
    report = Report()  # a closed stdout (`| head -1`) must not cost the files asked for
    if args.write_model is not None:
        write_full_model(problem, args.write_model, encoding=encoding,
                         solver=backend if backend in ("highs", "gurobi") else "highs")
        report.print(f"{scenario.name}: wrote the full MILP ({encoding or 'boolean'} encoding) to {args.write_model}",
                     file=sys.stderr)
    live = sys.stderr.isatty()
    printer = ProgressPrinter(sys.stderr, live=live, log=args.verbose, label=scenario.name)
    try:
        result = solve(problem, method, encoding=encoding, solver=backend, time_limit=time_limit,
                       threads=args.threads, mip_gap=args.mip_gap, solver_log=args.solver_log,
                       progress=printer if (live or args.verbose) else None, **bnb_options)
    except ImportError as exc:  # a method or backend whose module is missing
        error(f"method {method!r} with solver {backend!r} is not available: {exc}")
        return EXIT_SOLVER_ERROR
    finally:
        printer.close()

    # the parts of a formula that conflict are judged on the nominal problem: not what a robust answer proves
    if result.status is Status.INFEASIBLE and "cannot be met" not in result.message and not problem.robust:
        result = _with_conflict(result, scenario.problem)
    out = sys.stderr if args.json == "-" else sys.stdout
    report.print(summary(result, scenario, verbose=args.verbose), file=out)
    warning = continuous_warning(result)
    if warning:  # right under the summary, where the robustness is read
        report.print(warning, file=out)
    if result.status is Status.INTERRUPTED:
        return STATUS_EXIT[result.status]  # Ctrl-C: the summary says what was found; no files written
    if args.json is not None:
        write_record(result.to_dict(), scenario, args.json, report)
    if args.plot is not None:
        save_plot(result, scenario, args.plot)
    if args.animate is not None:
        if result.y is None:
            report.print(f"{scenario.name}: no trajectory to animate ({result.status}); {args.animate} not written",
                         file=sys.stderr)
        else:
            from ..plotting.animation import animate_result

            with atomic_output(args.animate) as tmp:
                animate_result(result, scenario.problem, tmp, workspace=scenario.workspace)
    return report.exit_code(STATUS_EXIT[result.status])


#: Seconds the CLI spends, at most, looking for the part of an infeasible formula that cannot be met.
CONFLICT_SEARCH_S = 20.0


def _with_conflict(result, problem):
    """An infeasible ``result`` whose message also says which part of the formula cannot be met.

    Only for a proof of infeasibility (an exact method) without a cheap cause: solves parts of the
    formula (:func:`~mtlmilp.solvers.explain.conflicting_parts`), for at most about twice the time
    of the solve itself (between 2 and :data:`CONFLICT_SEARCH_S` seconds).
    """
    from dataclasses import replace

    from ..solvers.explain import conflicting_parts
    from ..solvers.registry import method_info

    if not method_info(result.method).exact:
        return result
    limit = min(CONFLICT_SEARCH_S, max(2.0, 2.0 * result.timings.total_s))
    found = conflicting_parts(problem, time_limit=limit)
    return result if found is None else replace(result, message=f"{result.message}; {found}")


def with_robust(problem, robust: bool, policy: str | None):
    """``problem`` with robust synthesis on (and its policy class, if given); the problem's rules refuse what
    cannot be robust (an MLD system, continuous time) in one line."""
    from dataclasses import replace

    return replace(problem, robust=robust, policy=policy or problem.policy)


def with_continuous_time(problem):
    """``problem`` with the dense-time requirement (its strengthened formula is built here)."""
    from dataclasses import replace

    return replace(problem, continuous_time=True)


#: The warning lists at most this many stretches of time per atom (then "and N more").
WARNING_SPANS_SHOWN = 3


def continuous_warning(result) -> str | None:
    """One line when a sample-mode answer does not meet ``rho_d`` between samples, else ``None``.

    It names every atom where the path falls below ``rho_d`` (:attr:`SynthesisResult.continuous_dips`:
    each wall a chord cuts, not only the deepest), in the order the path meets them, each with its
    worst value and when (consecutive sample intervals merged).
    """
    r = result
    if r.continuous_time or r.robustness_continuous is None or not r.ok:
        return None
    if r.robustness_continuous >= r.rho_d - 1e-6:
        return None
    v = r.robustness_continuous
    dips = r.continuous_dips or ((r.continuous_dip,) if r.continuous_dip is not None else ())
    if not dips:
        return (f"warning: the continuous-time robustness is {v:.3g} < rho_d = {r.rho_d:g} between samples; "
                "use --continuous-time")
    by_atom: dict[tuple[str, bool], list] = {}
    for dip in dips:  # in time order: the first atom met is named first
        by_atom.setdefault((dip.atom, dip.safe), []).append(dip)
    parts = [f"{_how(group[0], min(d.value for d in group))} {_when(group)}" for group in by_atom.values()]
    said = parts[0] if len(parts) == 1 else ", ".join(parts[:-1]) + ", and " + parts[-1]
    return (f"warning: the path {said} (continuous-time robustness {v:.3g} < rho_d = {r.rho_d:g}); "
            "use --continuous-time")


def _how(dip, v: float) -> str:
    """What the path does to ``dip``'s atom at worst (``v``): "comes 0.27 inside 'wall1'", ..."""
    name = f"'{dip.atom}'"
    if dip.region is None:
        return f"violates {name} by {-v:.3g}" if v < 0 else f"meets {name} with only {v:.3g}"
    if dip.safe:
        return f"is {-v:.3g} outside {name}" if v < 0 else f"is only {v:.3g} inside {name}"
    return f"comes {-v:.3g} inside {name}" if v < 0 else f"comes within {v:.3g} of {name}"


def _when(dips) -> str:
    """The stretches of time of ``dips`` (one atom's, in time order), consecutive intervals merged."""
    spans: list[list] = []  # [first dip, last dip]
    for d in dips:
        if spans and d.between == spans[-1][1].between and d.step <= spans[-1][1].step + 1 and d.between:
            spans[-1][1] = d
        else:
            spans.append([d, d])
    words = []
    for first, last in spans[:WARNING_SPANS_SHOWN]:
        if first.between:
            words.append(f"between t={first.t_start:g} s and {last.t_end:g} s (steps {first.step}-{last.step + 1})")
        else:
            words.append(f"at t={first.t_start:g} s (step {first.step})")
    more = len(spans) - WARNING_SPANS_SHOWN
    return " and ".join(words) + (f" and {more} more time{'s' if more > 1 else ''}" if more > 0 else "")


def summary(result, scenario, verbose: bool = False) -> str:
    """A few human-readable lines about ``result``."""
    r = result
    encoding = "" if r.encoding is None else f", encoding {r.encoding}"  # bnb has no MILP encoding
    lines = [f"{scenario.name}: {r.status}  (method {r.method}{encoding}, solver {r.solver}, "
             f"N = {r.horizon_steps}, dt = {r.dt:g} s)"]
    if r.objective != "l1":
        lines[0] += f"  objective {r.objective}"
    if r.message:
        lines.append(f"  {r.message}")
    if r.portfolio is not None:
        lines.append(f"  {r.portfolio.describe()}")
    if r.cost is not None:
        gap = "" if r.gap is None else f", gap {r.gap:.2g}"
        bound = "" if r.bound is None or r.status is Status.OPTIMAL else f", bound {r.bound:.6g}"
        lines.append(f"  cost J = {r.cost:.6g}{bound}{gap}")
    if r.robustness is not None:
        eu = "" if r.robustness_euclidean is None else f"; euclidean {r.robustness_euclidean:.4g}"
        lines.append(f"  robustness = {r.robustness:.6g} (required rho_d = {r.rho_d:g}{eu})")
    if r.robustness_continuous is not None:
        mode = "required" if r.continuous_time else "not required"
        lines.append(f"  continuous-time robustness >= {r.robustness_continuous:.6g} (between samples; {mode})")
    if r.robust is not None:
        rb = r.robust
        state = "certified" if rb.certified else "NOT certified"
        lines.append(f"  robust ({rb.policy} policy): {state}; worst robustness over the box {rb.worst_robustness:.6g} "
                     f"(monitor at the worst disturbance: {rb.worst_sampled:.6g}); {len(rb.counterexamples)} "
                     f"counterexamples, {rb.rounds} synthesis MILPs, adversary {rb.adversary_s * 1e3:.0f} ms")
        lines.append("  the cost and the trajectory above are those at the disturbance box's midpoint")
    if r.critical is not None:
        c = r.critical
        face = "" if c.face is None else f", face {c.face}"
        lines.append(f"  critical: {'' if c.safe else '!'}{c.atom} at step {c.step} "
                     f"(t = {c.step * r.dt:g} s{face})")
    t = r.timings
    lines.append(f"  time: encode {t.encode_s * 1e3:.1f} ms, solve {t.solve_s * 1e3:.1f} ms, "
                 f"total {t.total_s * 1e3:.1f} ms")
    n = r.counts
    extra = f", {n.lps} LPs" if n.lps else ""
    lines.append(f"  model: {n.binaries} binaries, {n.rows} rows, {n.columns} columns; "
                 f"{n.iterations} simplex iterations, {n.nodes} nodes{extra}")
    if verbose and r.iterations:
        lines.append("  iterations:")
        lines.append(f"    {'it':>3} {'atom':<16} {'step':>4} {'safe':>5} {'robustness':>11} {'cost':>10} "
                     f"{'binaries':>8} {'solve ms':>9}")
        for it in r.iterations:
            cost = "" if it.cost is None else f"{it.cost:.6g}"
            lines.append(f"    {it.iteration:>3} {it.atom:<16} {it.step:>4} {str(it.safe):>5} "
                         f"{it.robustness:>11.4g} {cost:>10} {it.binaries:>8} {it.solve_s * 1e3:>9.1f}")
    return "\n".join(lines)


#: Sampled disturbance sequences drawn in a robust result's figure.
PLOT_SAMPLES = 200


def _draw_disturbed(ax, result, problem) -> None:
    """The policy's paths under uniformly sampled disturbances, and under the adversary's worst one."""
    import numpy as np

    from ..plotting.disturbed import plot_disturbed_paths
    from ..solvers.adversary import policy_trajectory

    if problem.system.n_outputs < 2:
        return
    rng = np.random.default_rng(0)
    dist = problem.disturbance
    paths = [problem.outputs(policy_trajectory(problem, result.policy, dist.sample(rng, problem.horizon_steps))[0])
             for _ in range(PLOT_SAMPLES)]
    worst = None
    if result.robust is not None:
        worst = problem.outputs(policy_trajectory(problem, result.policy, result.robust.worst_disturbance)[0])
    plot_disturbed_paths(ax, paths, worst=worst, label=f"{PLOT_SAMPLES} sampled disturbances")
    ax.legend(fontsize=7, loc="best")


#: A team's figure shows the inputs too when it has at most this many agents.
TEAM_INPUTS_SHOWN = 3


def save_plot(result, scenario, path: str) -> None:
    """The scenario's figure (:func:`~mtlmilp.plotting.plot_scenario`) beside (or above) the inputs."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..plotting import plot_inputs, plot_layout, plot_scenario

    problem = scenario.problem
    layout = plot_layout(problem)
    team = problem.team
    if team is not None:  # the map (agents' legend to its right) above the inputs of a small team
        if len(team.agents) <= TEAM_INPUTS_SHOWN:
            fig, (ax_y, ax_u) = plt.subplots(2, 1, figsize=(8, 9.5), gridspec_kw={"height_ratios": [1.4, 1]})
        else:
            fig, ax_y = plt.subplots(figsize=(8.5, 6))
            ax_u = None
    elif layout == "space":  # three projections in a row, the inputs below
        fig, (ax_y, ax_u) = plt.subplots(2, 1, figsize=(13, 8.5), gridspec_kw={"height_ratios": [1.3, 1]})
    else:
        fig, (ax_y, ax_u) = plt.subplots(1, 2, figsize=(11, 4.8), gridspec_kw={"width_ratios": [1.3, 1]})
    try:
        plot_scenario(result, problem, ax=ax_y, workspace=scenario.workspace)
        if result.policy is not None and layout != "space":
            _draw_disturbed(ax_y, result, problem)
        if ax_u is not None:
            names = None if team is None else [f"{a.name}.u{k}" for a in team.agents
                                               for k in range(a.inputs[1] - a.inputs[0])]
            plot_inputs(result, ax=ax_u, problem=problem, names=names)
        with atomic_output(path) as tmp:
            fig.savefig(tmp, dpi=120, bbox_inches="tight")
    finally:
        plt.close(fig)
