"""Suite orchestration for ``mtlmilp bench``: run a suite, write ``SUITE.md``, ``SUITE.csv`` and plots.

A suite is a function ``(options, progress) -> SuiteResult``; :data:`SUITES`
lists them.  Every method runs on every case in the same process and the
same run, so the tables compare methods by ratios measured side by side, not
absolute times taken on different days.  Every solve gets the same time
limit (``options.time_limit``, or the suite's default), and a solve stopped
by it is reported as such (``>LIMIT``), never as a time.

Method labels, shared by every suite (``--methods``), each combined with
every solver of ``--solvers`` (``highs`` is the default; ``bnb`` and
``critical`` run on HiGHS whatever the solvers are):

==============  ============================================================
``bnb``         exact critical-point branch-and-bound over LPs
``full``        one MILP, Boolean encoding
``full-rob``    one MILP, BluSTL's robustness encoding (the paper's baseline)
``critical``    the paper's Algorithm 1 (exact for ``G``/``&`` formulas only)
==============  ============================================================
"""

from __future__ import annotations

import csv
import importlib.metadata
import math
import os
import platform
import statistics
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Sequence

__all__ = [
    "BenchOptions", "MethodSpec", "Progress", "SuiteResult", "SUITES", "DEFAULT_METHODS", "method_specs",
    "markdown_table", "write_csv", "run_suite", "run_suites", "fmt_time", "mean_std",
]

#: label -> (method, encoding)
METHOD_LABELS: dict[str, tuple[str, str]] = {
    "bnb": ("bnb", "boolean"),
    "full": ("full", "boolean"),
    "full-rob": ("full", "robustness"),
    "critical": ("critical", "boolean"),
}
#: Methods that only run on HiGHS (``bnb`` drives one live HiGHS LP; ``critical`` is run there too).
HIGHS_ONLY = ("bnb", "critical")

#: Each suite's default methods.
DEFAULT_METHODS: dict[str, tuple[str, ...]] = {
    "table1": ("full-rob", "full", "critical", "bnb"),
    "scaling": ("bnb", "full", "full-rob", "critical"),
    "stlpy": ("bnb", "full"),
}


@dataclass(frozen=True)
class MethodSpec:
    """One column (or row) of a benchmark: a method, its encoding and a solver."""

    label: str
    method: str
    encoding: str
    solver: str

    @property
    def solve_kwargs(self) -> dict[str, str]:
        return {"encoding": self.encoding, "solver": self.solver}


def method_specs(labels: Sequence[str], solvers: Sequence[str] = ("highs",)) -> list[MethodSpec]:
    """Every label with every solver (``label-solver`` unless the solver is ``highs``).

    Raises
    ------
    ValueError
        An unknown label or solver, named.
    """
    out = []
    for solver in solvers:
        if solver not in ("highs", "gurobi"):
            raise ValueError(f"unknown solver {solver!r} in --solvers; choose from highs, gurobi")
    for label in labels:
        if label not in METHOD_LABELS:
            raise ValueError(f"unknown method {label!r} in --methods; choose from {', '.join(METHOD_LABELS)}")
        method, encoding = METHOD_LABELS[label]
        for solver in solvers:
            if label in HIGHS_ONLY and solver != "highs":
                if "highs" in solvers:
                    continue
                solver = "highs"
            name = label if solver == "highs" else f"{label}-{solver}"
            spec = MethodSpec(name, method, encoding, solver)
            if spec not in out:
                out.append(spec)
    return out


def available(specs: Sequence[MethodSpec]) -> tuple[list[MethodSpec], list[str]]:
    """``specs`` whose method module and solver library import, and a note for each one dropped."""
    import importlib

    from ..solvers.api import METHODS

    keep, notes = [], []
    for s in specs:
        module = METHODS[s.method].split(":")[0]
        try:
            importlib.import_module(module)
            if s.solver == "gurobi":
                importlib.import_module("gurobipy")
        except ImportError as exc:
            notes.append(f"`{s.label}` skipped: {exc}")
            continue
        keep.append(s)
    return keep, notes


@dataclass(frozen=True)
class BenchOptions:
    """What ``mtlmilp bench`` was asked for; ``None`` means the suite's default."""

    out: Path = Path("bench-out")
    repeats: int | None = None
    methods: tuple[str, ...] | None = None
    solvers: tuple[str, ...] = ("highs",)
    time_limit: float | None = None
    quick: bool = False
    horizon: int | None = None

    def specs(self, suite: str) -> tuple[list[MethodSpec], list[str]]:
        return available(method_specs(self.methods or DEFAULT_METHODS[suite], self.solvers))


@dataclass
class SuiteResult:
    """What a suite produced: the Markdown body, the CSV rows and the figures to save."""

    name: str
    title: str
    markdown: str
    rows: list[dict[str, Any]]
    settings: dict[str, Any] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    figures: dict[str, Any] = field(default_factory=dict)  # file name -> matplotlib Figure
    elapsed_s: float = 0.0


class Progress:
    """A one-line progress bar on a terminal (``stream.isatty()``); silent otherwise."""

    def __init__(self, total: int, label: str, stream=None, width: int = 28):
        self.total = max(int(total), 1)
        self.label = label
        self.stream = sys.stderr if stream is None else stream
        self.width = width
        self.done = 0
        self.t0 = time.perf_counter()
        self.enabled = bool(getattr(self.stream, "isatty", lambda: False)())

    def advance(self, text: str = "", n: int = 1) -> None:
        self.done = min(self.done + n, self.total)
        if not self.enabled:
            return
        fill = int(self.width * self.done / self.total)
        elapsed = time.perf_counter() - self.t0
        line = (f"\r{self.label} [{'#' * fill}{'.' * (self.width - fill)}] {self.done}/{self.total} "
                f"{elapsed:6.1f}s {text}")
        cols = _terminal_columns()
        self.stream.write(line[:cols - 1].ljust(cols - 1))
        self.stream.flush()

    def close(self) -> None:
        if self.enabled:
            self.stream.write("\n")
            self.stream.flush()


def _terminal_columns() -> int:
    try:
        return os.get_terminal_size().columns
    except OSError:
        return 100


# --- formatting --------------------------------------------------------------

def mean_std(values: Sequence[float]) -> tuple[float, float]:
    """Mean and sample standard deviation (0 for one value)."""
    values = list(values)
    return statistics.fmean(values), (statistics.stdev(values) if len(values) > 1 else 0.0)


def fmt_time(mean: float | None, std: float | None = None, *, limited: bool = False,
             limit: float | None = None, digits: int = 3) -> str:
    """``0.123 ± 0.004``; ``>60 s (limit)`` for a solve the time limit stopped; ``—`` for none."""
    if limited and limit is not None:
        return f">{limit:g} (limit)"
    if mean is None or not math.isfinite(mean):
        return "—"
    if std is None:
        return f"{mean:.{digits}f}"
    return f"{mean:.{digits}f} ± {std:.{digits}f}"


def fmt_num(v, fmt: str = ".4f") -> str:
    return "—" if v is None or (isinstance(v, float) and not math.isfinite(v)) else format(v, fmt)


def markdown_table(header: Sequence[str], lines: Sequence[Sequence[Any]]) -> str:
    """A GitHub Markdown table."""
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(str(c) for c in line) + " |" for line in lines]
    return "\n".join(out)


def _csv_value(v):
    if v is None:
        return ""
    if isinstance(v, (list, tuple, set)):
        return "/".join(str(x) for x in v)
    if isinstance(v, dict):
        return "; ".join(f"{k}={x}" for k, x in v.items())
    return v


def write_csv(rows: Sequence[dict], path: Path) -> Path:
    """The rows as CSV, the union of their keys as columns (first-seen order)."""
    keys: list[str] = []
    for r in rows:
        keys += [k for k in r if k not in keys]
    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.DictWriter(fh, fieldnames=keys)
        w.writeheader()
        for r in rows:
            w.writerow({k: _csv_value(r.get(k)) for k in keys})
    return Path(path)


def machine_summary() -> str:
    """Platform, Python, CPU count and solver versions, for the benchmark's header."""
    parts = [platform.platform(), f"Python {platform.python_version()}", f"{os.cpu_count()} CPUs"]
    proc = platform.processor()
    if proc:
        parts.insert(1, proc)
    for dist, name in (("highspy", "HiGHS"), ("gurobipy", "gurobipy")):
        try:
            parts.append(f"{name} {importlib.metadata.version(dist)}")
        except importlib.metadata.PackageNotFoundError:
            pass
    return ", ".join(parts)


def render_markdown(result: SuiteResult, machine: str) -> str:
    lines = [f"# {result.title}", "", f"Machine: {machine}.", ""]
    if result.settings:
        lines.append("Settings: " + "; ".join(f"{k} {v}" for k, v in result.settings.items()) + ".")
        lines.append("")
    lines.append(result.markdown)
    if result.notes:
        lines.append("")
        lines += [f"- {n}" for n in result.notes]
    lines += ["", f"Suite wall time: {result.elapsed_s:.1f} s.", ""]
    return "\n".join(lines)


# --- running -----------------------------------------------------------------

def _suites() -> dict[str, Callable[[BenchOptions, Callable[[int, str], Progress]], SuiteResult]]:
    from .stlpy_suite import run_stlpy_suite

    return {"table1": run_table1_suite, "scaling": run_scaling_suite, "stlpy": run_stlpy_suite}


SUITES = ("table1", "scaling", "stlpy")


def run_suite(name: str, options: BenchOptions, stream=None, progress_stream=None) -> tuple[SuiteResult, list[Path]]:
    """Run one suite and write ``NAME.md``, ``NAME.csv`` and its plots into ``options.out``.

    Returns the result and the paths written.  The Markdown is printed to
    ``stream`` (default stdout); the progress bar goes to ``progress_stream``
    (default stderr) when that is a terminal.
    """
    if name not in SUITES:
        raise ValueError(f"unknown suite {name!r}; choose one of {', '.join(SUITES)}, all")
    stream = sys.stdout if stream is None else stream
    out = Path(options.out)
    out.mkdir(parents=True, exist_ok=True)

    def progress(total: int, label: str) -> Progress:
        return Progress(total, label, progress_stream)

    t0 = time.perf_counter()
    result = _suites()[name](options, progress)
    result.elapsed_s = time.perf_counter() - t0
    text = render_markdown(result, machine_summary())
    paths = [out / f"{name}.md", out / f"{name}.csv"]
    paths[0].write_text(text, encoding="utf-8")
    write_csv(result.rows, paths[1])
    for fname, fig in result.figures.items():
        import matplotlib.pyplot as plt

        path = out / fname
        fig.savefig(path, dpi=120, bbox_inches="tight")
        plt.close(fig)
        paths.append(path)
    print(text, file=stream)
    for p in paths:
        print(f"wrote {p}", file=stream)
    stream.flush()
    return result, paths


def run_suites(names: Sequence[str], options: BenchOptions, stream=None, progress_stream=None):
    """Run several suites in order (``all`` = table1, scaling, stlpy); returns ``[(result, paths)]``."""
    return [run_suite(n, options, stream, progress_stream) for n in names]


# --- suite: table1 -----------------------------------------------------------

TABLE1_REPEATS = 10
TABLE1_QUICK_REPEATS = 3
TABLE1_TIME_LIMIT = 60.0


def _limited(status: str, seconds: float | None, limit: float | None) -> bool:
    """Stopped by the time limit: no solution, or a solution without proof after (almost) the whole limit."""
    if status == "time_limit":
        return True
    return status == "feasible" and limit is not None and seconds is not None and seconds >= 0.9 * limit


def _rhc_totals(spec: str, s: MethodSpec, repeats: int) -> tuple[list[float], list[str]]:
    """Per-run RHC totals (seconds, the sum of the per-step decision times) and run statuses."""
    from . import rhc

    if s.encoding == "boolean" and s.solver == "highs" and s.method in rhc.METHODS:
        rows = rhc.run_rhc_latency(scenarios=(spec,), methods=(s.method,), repeats=repeats)
        return [r["total_s"] for r in rows], [r["status"] for r in rows]
    # bench.rhc runs the Boolean encoding on HiGHS; the other rows drive the same controller directly
    from ..control import controller_for_scenario
    from ..scenarios import load_scenario

    sc = load_scenario(spec)
    totals, statuses = [], []
    for _ in range(repeats):
        r = controller_for_scenario(sc, method=s.method, encoding=s.encoding, solver=s.solver).run()
        totals.append(r.latency()["total_s"])
        statuses.append(r.status)
    return totals, statuses


def run_table1_suite(options: BenchOptions, progress) -> SuiteResult:
    """The paper's Table 1 (phi1, phi2): encode, open-loop and RHC time per method, costs and J*."""
    import importlib.util

    from .table1 import Table1Method, table1_rows

    repeats = options.repeats or (TABLE1_QUICK_REPEATS if options.quick else TABLE1_REPEATS)
    limit = TABLE1_TIME_LIMIT if options.time_limit is None else options.time_limit
    specs, notes = options.specs("table1")
    have_rhc = importlib.util.find_spec("mtlmilp.bench.rhc") is not None
    labels = {"full-rob": "full (robustness = BluSTL)", "full": "full (boolean)",
              "critical": "critical (Algorithm 1)", "bnb": "bnb"}
    formulas = ("phi1", "phi2")
    bar = progress(len(specs) * len(formulas) * (2 if have_rhc else 1), "table1")
    rows: list[dict] = []
    for s in specs:
        base = s.label.split("-gurobi")[0]
        tm = Table1Method(labels.get(base, s.label), s.method, s.encoding)
        for spec in formulas:
            bar.advance(f"{spec} {s.label} open loop")
            (row,) = table1_rows(repeats=repeats, methods=[tm], specs=(spec,), solver=s.solver, time_limit=limit)
            row["label"] = s.label
            row["time_limited"] = _limited(row["status"], row.get("open_loop_mean"), limit)
            row["rhc_mean"] = row["rhc_std"] = None
            row["rhc_status"] = ""
            if have_rhc and row["status"] != "unsupported":
                bar.advance(f"{spec} {s.label} receding horizon")
                totals, statuses = _rhc_totals(spec, s, repeats)
                row["rhc_mean"], row["rhc_std"] = mean_std(totals)
                row["rhc_status"] = "/".join(sorted(set(statuses)))
            elif have_rhc:
                bar.advance()
            rows.append(row)
    bar.close()
    rows.sort(key=lambda r: formulas.index(r["spec"]))  # stable: methods in the order asked, per formula
    if not have_rhc:
        notes.append("RHC column empty: `mtlmilp.bench.rhc` is not installed.")

    best: dict[str, float] = {}
    for r in rows:
        if r["status"] == "optimal" and r["solver_method"] in ("full", "bnb") and r["cost"] is not None:
            best[r["spec"]] = min(best.get(r["spec"], math.inf), r["cost"])
    for r in rows:
        j = best.get(r["spec"])
        r["optimal_cost"] = j
        r["cost_ratio"] = None if j is None or r["cost"] is None or j == 0 else r["cost"] / j
    header = ["MTL spec", "method", "solver", "encode time (s)", "open-loop time (s)", "RHC time (s)", "cost J",
              "J / J*", "robustness", "binaries", "solver calls", "status"]
    lines = []
    for r in rows:
        if r["status"] == "unsupported":
            lines.append([r["spec"], r["method"], r["solver"], *["—"] * 8, f"unsupported: {r['message']}"])
            continue
        rhc = "—" if r["rhc_mean"] is None else f"{fmt_time(r['rhc_mean'], r['rhc_std'])} ({r['rhc_status']})"
        lines.append([
            r["spec"], r["method"], r["solver"], fmt_time(r["encode_mean"], r["encode_std"], digits=4),
            fmt_time(r["open_loop_mean"], r["open_loop_std"], limited=r["time_limited"], limit=limit), rhc,
            fmt_num(r["cost"]), fmt_num(r["cost_ratio"], ".3f"), fmt_num(r["robustness"], ".3f"),
            r["binaries"], r["lps"] or 1, "/".join(r["statuses"]),
        ])
    notes = [
        "Encode: building the MILP (the paper's YALMIP time). Open loop: everything after encoding "
        "(model load, every solve, monitor calls of the lazy methods). RHC: the receding-horizon run "
        "(Algorithm 2, budget dt per step) summed over the steps. Mean ± sample std over the repeats, one process.",
        "J* = the best proven-optimal cost of an exact method (full, bnb); J / J* > 1 means a suboptimal "
        "answer (critical is exact only for G/& formulas: phi2 is not).",
        *(f"{spec}: J* = {j:.4f}" for spec, j in best.items()),
        *notes,
    ]
    return SuiteResult(
        name="table1", title="Table 1: phi1 and phi2 (Saha & Julius, ACC 2016)",
        markdown=markdown_table(header, lines), rows=rows,
        settings={"repeats": repeats, "time limit per solve (s)": f"{limit:g}",
                  "methods": ", ".join(s.label for s in specs)},
        notes=notes,
    )


# --- suite: scaling ----------------------------------------------------------

#: Full mode: a horizon sweep at a fixed obstacle count, and an obstacle sweep at a fixed horizon.
SCALING_FULL = {"Ns": (20, 40, 80, 120, 160), "N_obstacles": 4, "obstacles": (1, 2, 4, 8, 16), "obstacles_N": 40}
SCALING_QUICK = {"Ns": (20, 40, 80), "N_obstacles": 2, "obstacles": (1, 2, 4, 8), "obstacles_N": 40}
SCALING_TIME_LIMIT = 60.0
SCALING_QUICK_TIME_LIMIT = 20.0


def _scaling_label(s: MethodSpec) -> str | None:
    """The label of :data:`mtlmilp.bench.scaling.METHODS` for ``s``, or None if it has none."""
    from .scaling import METHODS

    for label, (method, kw) in METHODS.items():
        if (method == s.method and kw.get("encoding", "boolean") == s.encoding
                and kw.get("solver", "highs") == s.solver):
            return label
    return None


def scaling_case_list(quick: bool = False, kinds=("reach", "eventually"), seed: int = 0):
    """The cases of the suite (deterministic): the N sweep, then the obstacle sweep, without repeats."""
    from .scaling import make_case

    grid = SCALING_QUICK if quick else SCALING_FULL
    keys = [(N, grid["N_obstacles"]) for N in grid["Ns"]]
    keys += [(grid["obstacles_N"], n) for n in grid["obstacles"] if (grid["obstacles_N"], n) not in keys]
    return [make_case(seed, N, n, kind) for N, n in keys for kind in kinds]


def run_scaling_suite(options: BenchOptions, progress) -> SuiteResult:
    """Time and cost per method on the seeded scaling family; log-log plots against N and obstacles."""
    from . import scaling

    limit = options.time_limit or (SCALING_QUICK_TIME_LIMIT if options.quick else SCALING_TIME_LIMIT)
    repeats = options.repeats or 1
    specs, notes = options.specs("scaling")
    labels = []
    for s in specs:
        lab = _scaling_label(s)
        if lab is None:
            notes.append(f"`{s.label}` skipped: the scaling family has no such method/solver pair")
        elif lab not in labels:
            labels.append(lab)
    cases = scaling_case_list(options.quick)
    labels = scaling.available_methods(labels)
    bar = progress(len(cases) * repeats, "scaling")
    runs = []
    for rep in range(repeats):
        runs.append(scaling.run_scaling(cases, labels, time_limit=limit,
                                        progress=lambda row: bar.advance(row["case"])))
    bar.close()
    rows = runs[-1]
    if repeats > 1:  # mean time over the repeats; status/cost of the last
        for i, row in enumerate(rows):
            for j, res in enumerate(row["results"]):
                times = [run[i]["results"][j]["time"] for run in runs]
                if all(t is not None for t in times):
                    res["time"] = statistics.fmean(times)
                    res["time_std"] = statistics.stdev(times)
                res["timed_out"] = any(run[i]["results"][j].get("timed_out") for run in runs)
    csv_rows = []
    for row in rows:
        for res in row["results"]:
            csv_rows.append({"case": row["case"], "N": row["N"], "obstacles": row["obstacles"], "kind": row["kind"],
                             "method": res["label"], "status": res["status"], "time_s": res.get("time"),
                             "time_std_s": res.get("time_std"), "time_limited": bool(res.get("timed_out")),
                             "nodes": res.get("nodes"), "lps": res.get("lps"), "cost": res.get("cost"),
                             "gap": res.get("gap")})
    agree = _scaling_agreement(rows)
    grid = SCALING_QUICK if options.quick else SCALING_FULL
    notes = [
        "Cases: `mtlmilp.bench.scaling.make_case(seed=0, N, n_obstacles, kind)` (seeded obstacle fields that "
        f"leave a free lane); N sweep {grid['Ns']} at {grid['N_obstacles']} obstacles, obstacle sweep "
        f"{grid['obstacles']} at N = {grid['obstacles_N']}; reach = reach and stay, eventually = eventually stay.",
        f"Times are wall seconds per solve ({'mean of ' + str(repeats) + ' runs' if repeats > 1 else 'one run'}); "
        f">{limit:g} = stopped by the time limit; X/bnb = time ratio to bnb (> 1: bnb faster).",
        agree,
        *notes,
    ]
    figures = _scaling_figures(rows, labels, grid, limit)
    return SuiteResult(
        name="scaling", title="Scaling: horizon and obstacle count" + (" (quick)" if options.quick else ""),
        markdown=scaling.markdown_table(rows, limit), rows=csv_rows,
        settings={"time limit per solve (s)": f"{limit:g}", "repeats": repeats, "methods": ", ".join(labels)},
        notes=notes, figures=figures,
    )


def _scaling_agreement(rows) -> str:
    """Whether every method that proved optimality found the same cost, case by case."""
    bad = []
    for row in rows:
        costs = {r["label"]: r["cost"] for r in row["results"]
                 if r["status"] == "optimal" and r["cost"] is not None and r["label"] != "critical"}
        if costs and max(costs.values()) - min(costs.values()) > 1e-6 * max(1.0, abs(min(costs.values()))):
            bad.append(f"{row['case']} ({', '.join(f'{k} {v:.6f}' for k, v in costs.items())})")
    if bad:
        return "Exact methods DISAGREE on: " + "; ".join(bad)
    return "Every exact method (bnb, full, full-rob) that proved optimality found the same cost (1e-6 relative)."


def _scaling_figures(rows, labels, grid, limit) -> dict:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import NullFormatter, NullLocator

    figures = {}
    for fname, xkey, fixed_key, fixed, xs, xlabel in (
        ("scaling_time_vs_N.png", "N", "obstacles", grid["N_obstacles"], grid["Ns"], "horizon N (steps)"),
        ("scaling_time_vs_obstacles.png", "obstacles", "N", grid["obstacles_N"], grid["obstacles"],
         "obstacles"),
    ):
        fig, axes = plt.subplots(1, 2, figsize=(10, 4), sharey=True)
        for ax, kind in zip(axes, ("reach", "eventually")):
            for i, lab in enumerate(labels):
                pts = []
                for row in rows:
                    if row["kind"] != kind or row[fixed_key] != fixed or row[xkey] not in xs:
                        continue
                    r = next(r for r in row["results"] if r["label"] == lab)
                    if r.get("time") is None and not r.get("timed_out"):
                        continue
                    t = limit if r.get("timed_out") or r.get("time") is None else r["time"]
                    pts.append((row[xkey], t, bool(r.get("timed_out"))))
                if not pts:
                    continue
                pts.sort()
                color = f"C{i}"
                ax.plot([p[0] for p in pts], [p[1] for p in pts], "-o", color=color, label=lab, ms=4)
                lim = [p for p in pts if p[2]]
                if lim:
                    ax.plot([p[0] for p in lim], [p[1] for p in lim], "x", color=color, ms=9, mew=2)
            ax.axhline(limit, color="gray", ls=":", lw=1)
            ax.set_xscale("log")
            ax.set_yscale("log")
            ax.set_xticks(xs)
            ax.set_xticklabels([str(x) for x in xs])
            ax.xaxis.set_minor_formatter(NullFormatter())
            ax.xaxis.set_minor_locator(NullLocator())  # no "3 x 10^0" labels between the measured values
            ax.set_xlabel(xlabel)
            ax.set_title(f"{kind}, {fixed_key} = {fixed}", fontsize=10)
            ax.grid(True, which="both", lw=0.3, alpha=0.5)
        axes[0].set_ylabel(f"solve time (s); x = time limit {limit:g} s")
        axes[0].legend(fontsize=8)
        fig.tight_layout()
        figures[fname] = fig
    return figures
