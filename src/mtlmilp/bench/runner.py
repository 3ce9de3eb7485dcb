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

import sys
import time
from pathlib import Path
from typing import Callable, Sequence

# fmt_num, machine_summary & co. are re-exported from their old home for one release
from ..report import ProgressBar, fmt_num, fmt_time, machine_summary, markdown_table, mean_std, write_csv  # noqa: F401
from .common import DEFAULT_METHODS, BenchOptions, SuiteResult
from .methods import HIGHS_ONLY, METHOD_LABELS, MethodSpec, method_specs, time_limited  # noqa: F401
from .multiagent import run_multiagent_suite
from .scaling import run_scaling_suite
from .stlpy_peer import run_stlpy_peer_suite
from .stlpy_suite import run_stlpy_suite
from .table1 import run_table1_suite

__all__ = [
    "BenchOptions", "MethodSpec", "Progress", "SuiteResult", "SUITES", "DEFAULT_METHODS", "method_specs",
    "markdown_table", "write_csv", "run_suite", "run_suites", "fmt_time", "mean_std",
]

#: The bar's old name (:class:`mtlmilp.report.ProgressBar`; ``Progress`` is also a search event of
#: :mod:`mtlmilp.solvers.progress`), kept for one release.
Progress = ProgressBar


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

def _suites() -> dict[str, Callable[[BenchOptions, Callable[[int, str], ProgressBar]], SuiteResult]]:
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

    def progress(total: int, label: str) -> ProgressBar:
        return ProgressBar(total, label, progress_stream)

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
