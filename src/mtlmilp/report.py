"""Shared report helpers: Markdown tables, number and time formats, CSV, the machine line, a terminal bar.

Used by the benchmark suites (:mod:`mtlmilp.bench`), the campaigns (:mod:`mtlmilp.campaign`) and the
CLI; they sit below all three, so neither imports the other for them.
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
from pathlib import Path
from typing import Any, Sequence

__all__ = ["ProgressBar", "fmt_num", "fmt_time", "machine_summary", "markdown_table", "mean_std", "write_csv"]


class ProgressBar:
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
