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

from .methods import HIGHS_ONLY, METHOD_LABELS, MethodSpec, available, method_specs, time_limited

__all__ = [
    "BenchOptions", "MethodSpec", "Progress", "SuiteResult", "SUITES", "DEFAULT_METHODS", "method_specs",
    "markdown_table", "write_csv", "run_suite", "run_suites", "fmt_time", "mean_std",
]

#: Each suite's default methods.
DEFAULT_METHODS: dict[str, tuple[str, ...]] = {
    "table1": ("full-rob", "full", "critical", "bnb"),
    "scaling": ("bnb", "full", "full-rob", "critical"),
    "stlpy": ("bnb", "full"),
    "multiagent": ("bnb", "full", "full-gurobi"),
}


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
    peer: bool = False
    scheduler: str | None = None
    workers: int | None = None

    def executor_setting(self) -> dict[str, str]:
        """The ``executor`` entry of a suite's settings line (empty when the solves ran in this process)."""
        if self.scheduler is None:
            return {}
        where = self.scheduler + (f", {self.workers} workers" if self.workers and self.scheduler == "local" else "")
        return {"executor": f"{where} (one task per solve, hard wall limit per task)"}

    def specs(self, suite: str) -> tuple[list[MethodSpec], list[str]]:
        if self.methods is None and any("-" in label for label in DEFAULT_METHODS[suite]):
            # a suite whose defaults name their solvers (multiagent: full-gurobi where the licence allows)
            from .methods import spec_named

            return available([spec_named(label) for label in DEFAULT_METHODS[suite]])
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
        self.show(text)

    def show(self, text: str = "") -> None:
        """Redraw the bar with ``text`` (e.g. the running solve's nodes and incumbent) without advancing."""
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
    from .multiagent import run_multiagent_suite
    from .scaling import run_scaling_suite
    from .stlpy_peer import run_stlpy_peer_suite
    from .stlpy_suite import run_stlpy_suite
    from .table1 import run_table1_suite

    return {"table1": run_table1_suite, "scaling": run_scaling_suite, "stlpy": run_stlpy_suite,
            "stlpy_peer": run_stlpy_peer_suite, "multiagent": run_multiagent_suite}


SUITES = ("table1", "scaling", "stlpy", "multiagent")
#: Suites that run other tools too (``mtlmilp bench stlpy --peer``); not part of ``all``.
PEER_SUITES = ("stlpy_peer",)


def run_suite(name: str, options: BenchOptions, stream=None, progress_stream=None) -> tuple[SuiteResult, list[Path]]:
    """Run one suite and write ``NAME.md``, ``NAME.csv`` and its plots into ``options.out``.

    Returns the result and the paths written.  The Markdown is printed to
    ``stream`` (default stdout); the progress bar goes to ``progress_stream``
    (default stderr) when that is a terminal.
    """
    if name not in SUITES + PEER_SUITES:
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
