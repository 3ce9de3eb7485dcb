"""``DIR/summary.md`` and plots from a campaign's ``results.csv``.

Per grid cell (the values of the grid keys that change the world, not the method) and method label:

* the success rate with its 95 % Wilson score interval (:func:`wilson_interval`) - ``solve``: a verified
  solution (optimal or feasible); ``rhc``: the executed trajectory satisfies the formula with
  robustness >= rho_d;
* percentiles of the job's own wall time (``job_s``: the solve or the whole receding-horizon run, without
  drawing the world) over the cases that finished;
* the cost relative to the best method: for every instance (seed and repeat) of the cell, ``J / J_best``
  with ``J_best`` the lowest cost any method reached on it, over the instances the method succeeded on.
"""

from __future__ import annotations

import math
import statistics
from collections import defaultdict
from pathlib import Path
from typing import Mapping, Sequence

__all__ = ["wilson_interval", "summarize", "SummaryTables"]

#: Two-sided 95 % normal quantile.
Z95 = 1.959963984540054

#: Statuses of cases that did not finish (no job time to speak of).
UNFINISHED = ("wall_limit", "crashed", "error", "worker_died", "no_world")


def wilson_interval(successes: int, n: int, z: float = Z95) -> tuple[float, float]:
    """The Wilson score interval of a binomial proportion.

    .. math::
        \\frac{\\hat p + z^2/2n}{1 + z^2/n} \\pm \\frac{z}{1 + z^2/n}
        \\sqrt{\\frac{\\hat p (1-\\hat p)}{n} + \\frac{z^2}{4 n^2}},\\qquad \\hat p = k/n

    It stays inside [0, 1] and is not degenerate at ``k = 0`` or ``k = n`` (where the normal
    approximation's interval has width zero).  ``n = 0`` gives ``(0, 1)``.
    """
    if n <= 0:
        return 0.0, 1.0
    p = successes / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z / denom * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return max(0.0, centre - half), min(1.0, centre + half)


def _float(text) -> float | None:
    if text is None or text == "":
        return None
    try:
        return float(text)
    except ValueError:
        return None


def _percentile(values: Sequence[float], q: float) -> float:
    """Linear-interpolation percentile (numpy's default)."""
    s = sorted(values)
    if len(s) == 1:
        return s[0]
    pos = (len(s) - 1) * q / 100.0
    lo = math.floor(pos)
    hi = min(lo + 1, len(s) - 1)
    return s[lo] + (s[hi] - s[lo]) * (pos - lo)


def _label(row: Mapping[str, str]) -> str:
    from .spec import method_label

    return method_label(row.get("method", ""), row.get("encoding", "boolean"), row.get("solver", "highs"))


class SummaryTables:
    """The aggregated numbers (what summary.md shows), computed from result rows."""

    def __init__(self, rows: Sequence[Mapping[str, str]], cell_columns: Sequence[str]):
        self.cell_columns = list(cell_columns)
        self.rows = list(rows)
        groups: dict[tuple, dict[str, list]] = defaultdict(lambda: defaultdict(list))
        for r in self.rows:
            groups[self.cell(r)][_label(r)].append(r)
        self.groups = groups
        self.methods = sorted({_label(r) for r in self.rows})

    def cell(self, row) -> tuple:
        return tuple((c, row.get(c, "")) for c in self.cell_columns)

    @staticmethod
    def cell_name(cell: tuple) -> str:
        return ", ".join(f"{k} = {v}" for k, v in cell) or "all"

    def success(self):
        """``[(cell, method, n, successes, rate, lo, hi, status counts)]``."""
        out = []
        for cell, by_method in self.groups.items():
            for m in sorted(by_method):
                rs = by_method[m]
                k = sum(r.get("success") == "True" for r in rs)
                lo, hi = wilson_interval(k, len(rs))
                counts: dict[str, int] = defaultdict(int)
                for r in rs:
                    counts[r.get("status", "")] += 1
                out.append((cell, m, len(rs), k, k / len(rs), lo, hi, dict(sorted(counts.items()))))
        return out

    def times(self):
        """``[(cell, method, finished, p50, p90, p95, max, unfinished)]`` of ``job_s``."""
        out = []
        for cell, by_method in self.groups.items():
            for m in sorted(by_method):
                rs = by_method[m]
                t = [v for r in rs if r.get("status") not in UNFINISHED
                     for v in [_float(r.get("job_s"))] if v is not None]
                unfinished = sum(r.get("status") in UNFINISHED for r in rs)
                if t:
                    out.append((cell, m, len(t), _percentile(t, 50), _percentile(t, 90), _percentile(t, 95),
                                max(t), unfinished))
                else:
                    out.append((cell, m, 0, None, None, None, None, unfinished))
        return out

    def cost_ratios(self):
        """``{(cell, method): [J / J_best per instance]}`` and ``{(cell, method): times best}``."""
        ratios: dict[tuple, list[float]] = defaultdict(list)
        best_count: dict[tuple, int] = defaultdict(int)
        for cell, by_method in self.groups.items():
            instances: dict[tuple, dict[str, float]] = defaultdict(dict)
            for m, rs in by_method.items():
                for r in rs:
                    cost = _float(r.get("cost"))
                    if r.get("success") == "True" and cost is not None:
                        instances[(r.get("seed", ""), r.get("repeat", ""))][m] = cost
            for costs in instances.values():
                best = min(costs.values())
                for m, c in costs.items():
                    ratio = 1.0 if c == best else (c / best if best > 0 else math.inf)
                    ratios[(cell, m)].append(ratio)
                    if ratio <= 1 + 1e-6:
                        best_count[(cell, m)] += 1
        return ratios, best_count


def summarize(rows: Sequence[Mapping[str, str]], folder: Path, *, title: str, header_lines: Sequence[str] = (),
              cell_columns: Sequence[str] = ()) -> tuple[str, list[Path]]:
    """Write ``summary.md`` and the plots into ``folder``; returns the Markdown and the paths written."""
    from ..report import markdown_table

    folder = Path(folder)
    tables = SummaryTables(rows, cell_columns)
    lines = [f"# {title}", "", *header_lines, ""]
    if not rows:
        lines.append("No cases recorded yet.")
        text = "\n".join(lines) + "\n"
        path = folder / "summary.md"
        path.write_text(text, encoding="utf-8")
        return text, [path]

    lines += ["## Success rate", "",
              "Success: a verified solution (solve) or an executed trajectory that satisfies the formula with "
              "robustness >= rho_d (rhc). Interval: 95 % Wilson score interval.", ""]
    body = []
    for cell, m, n, k, rate, lo, hi, counts in tables.success():
        body.append([tables.cell_name(cell), m, n, k, f"{100 * rate:.1f} %", f"[{100 * lo:.1f}, {100 * hi:.1f}] %",
                     ", ".join(f"{s} {c}" for s, c in counts.items())])
    lines += [markdown_table(["cell", "method", "cases", "successes", "rate", "95 % CI", "statuses"], body), ""]

    lines += ["## Time per case", "",
              "`job_s`: wall seconds of the job (the solve, or the whole receding-horizon run), over the cases that "
              "finished; 'unfinished' counts cases stopped by the wall limit, crashed, errored or without a world.",
              ""]
    body = []
    for cell, m, n, p50, p90, p95, mx, unfinished in tables.times():
        def f(v):
            return "—" if v is None else f"{v:.3g}"
        body.append([tables.cell_name(cell), m, n, f(p50), f(p90), f(p95), f(mx), unfinished])
    lines += [markdown_table(["cell", "method", "finished", "p50 s", "p90 s", "p95 s", "max s", "unfinished"], body),
              ""]

    ratios, best_count = tables.cost_ratios()
    lines += ["## Cost relative to the best method", "",
              "Per instance (seed, repeat) of a cell: J / J_best, J_best = the lowest cost any method reached on it; "
              "over the instances the method succeeded on.", ""]
    body = []
    for (cell, m), rs in sorted(ratios.items(), key=lambda kv: (tables.cell_name(kv[0][0]), kv[0][1])):
        finite = [r for r in rs if math.isfinite(r)]
        body.append([tables.cell_name(cell), m, len(rs), best_count[(cell, m)],
                     f"{statistics.median(finite):.4f}" if finite else "—",
                     f"{max(finite):.4f}" if finite else "—"])
    lines += [markdown_table(["cell", "method", "instances", "best on", "median J/J_best", "max J/J_best"], body), ""]

    paths = _plots(tables, ratios, folder)
    lines += [f"![{p.stem}]({p.name})" for p in paths] + [""]
    text = "\n".join(lines)
    path = folder / "summary.md"
    path.write_text(text, encoding="utf-8")
    return text, [path, *paths]


def _plots(tables: SummaryTables, ratios, folder: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paths = []
    methods = tables.methods
    cells = list(tables.groups)
    width = 0.8 / max(len(methods), 1)

    fig, ax = plt.subplots(figsize=(max(5.0, 1.2 * len(cells) * max(1, len(methods)) * 0.6 + 2), 3.8))
    for j, m in enumerate(methods):
        xs, ys = [], []
        err: list[list[float]] = [[], []]
        for i, (cell, mm, n, k, rate, lo, hi, _) in enumerate(
                [s for s in tables.success() if s[1] == m]):
            xs.append(cells.index(cell) + (j - (len(methods) - 1) / 2) * width)
            ys.append(100 * rate)
            err[0].append(100 * (rate - lo))
            err[1].append(100 * (hi - rate))
        ax.bar(xs, ys, width=width, yerr=err, capsize=3, label=m, color=f"C{j}")
    ax.set_xticks(range(len(cells)))
    ax.set_xticklabels([tables.cell_name(c) for c in cells], rotation=20 if len(cells) > 3 else 0, fontsize=8)
    ax.set_ylim(0, 105)
    ax.set_ylabel("success rate (%), 95 % Wilson interval")
    ax.legend(fontsize=8)
    fig.tight_layout()
    paths.append(folder / "success_rate.png")
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)

    data = []
    for m in methods:
        data.append([v for cell in cells for r in tables.groups[cell].get(m, [])
                     if r.get("status") not in UNFINISHED for v in [_float(r.get("job_s"))] if v is not None])
    if any(data):
        fig, ax = plt.subplots(figsize=(max(4.5, 1.1 * len(methods) + 2), 3.8))
        keep = [(m, d) for m, d in zip(methods, data) if d]
        ax.boxplot([d for _, d in keep], whis=(5, 95), showfliers=True)
        ax.set_xticks(range(1, len(keep) + 1))
        ax.set_xticklabels([m for m, _ in keep])
        ax.set_yscale("log")
        ax.set_ylabel("job wall time (s); whiskers p5-p95")
        fig.tight_layout()
        paths.append(folder / "time_per_method.png")
        fig.savefig(paths[-1], dpi=110)
        plt.close(fig)

    pooled = {m: [r for (cell, mm), rs in ratios.items() if mm == m for r in rs if math.isfinite(r)]
              for m in methods}
    if any(pooled.values()):
        fig, ax = plt.subplots(figsize=(max(4.5, 1.1 * len(methods) + 2), 3.8))
        keep = [(m, d) for m, d in pooled.items() if d]
        ax.boxplot([d for _, d in keep], whis=(5, 95))
        ax.set_xticks(range(1, len(keep) + 1))
        ax.set_xticklabels([m for m, _ in keep])
        ax.axhline(1.0, color="gray", lw=0.8, ls=":")
        ax.set_ylabel("J / J_best per instance")
        fig.tight_layout()
        paths.append(folder / "cost_ratio.png")
        fig.savefig(paths[-1], dpi=110)
        plt.close(fig)
    return paths
