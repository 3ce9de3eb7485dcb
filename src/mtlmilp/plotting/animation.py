"""Receding-horizon figures: a static summary and a GIF of the run, step by step.

Both take a :class:`~mtlmilp.control.RecedingHorizonResult` and its scenario.  The
regions drawn at step ``i`` are the ones known then (the scenario's events up to
``i dt``); placeholders of regions not (yet) present lie outside the workspace and
are not drawn.
"""

from __future__ import annotations

import numpy as np

from ..logic import polarity
from .trajectory import plot_regions

__all__ = ["animate_rhc", "plot_rhc"]

EXECUTED_COLOR = "tab:blue"
PLAN_COLOR = "tab:orange"


def _visible(regions, workspace):
    if workspace is None:
        return dict(regions)
    lo, hi = (np.asarray(a, float) for a in workspace)
    out = {}
    for name, poly in regions.items():
        try:
            blo, bhi = poly.bounding_box()
        except Exception:  # noqa: BLE001 - unbounded: draw it clipped
            out[name] = poly
            continue
        if np.all(blo <= hi) and np.all(bhi >= lo):
            out[name] = poly
    return out


def _regions_at(result, scenario, step: int):
    if hasattr(scenario, "regions_at"):
        return scenario.regions_at(step * result.dt)
    return dict(result.regions)


def _frame(ax, result, scenario, step: int):
    problem = scenario.problem
    safe, unsafe = polarity(problem.formula)
    ws = getattr(scenario, "workspace", None)
    ax.clear()
    drawn = plot_regions(ax, _visible(_regions_at(result, scenario, step), ws), problem.rho_d, sorted(safe),
                         sorted(unsafe), clip=ws)
    rec = result.steps[min(step, len(result.steps) - 1)]
    y_exec = result.y[: step + 1]
    drawn += ax.plot(y_exec[:, 0], y_exec[:, 1], "o-", color=EXECUTED_COLOR, ms=3, label="executed")
    plan = problem.outputs(np.asarray(rec.plan)) if len(rec.plan) else np.zeros((0, 2))
    if len(plan):
        drawn += ax.plot(plan[:, 0], plan[:, 1], ".--", color=PLAN_COLOR, ms=3, label=f"plan at step {rec.step}")
    if ws is not None:
        ax.set_xlim(ws[0][0], ws[1][0])
        ax.set_ylim(ws[0][1], ws[1][1])
    ax.set_aspect("equal")
    extra = f", {rec.fallback}" if rec.fallback else ""
    changed = f", new: {', '.join(rec.regions_changed)}" if rec.regions_changed else ""
    ax.set_title(f"t = {rec.time:.1f} s  step {rec.step}: {rec.status}{extra}{changed}", fontsize=9)
    ax.legend(loc="lower left", fontsize=7)
    return drawn


def plot_rhc(result, scenario, ax=None):
    """Static summary: final regions, the executed path, and the plan of every step that re-planned.

    Returns
    -------
    list of matplotlib artists
    """
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(7, 5.5))
    problem = scenario.problem
    safe, unsafe = polarity(problem.formula)
    ws = getattr(scenario, "workspace", None)
    drawn = plot_regions(ax, _visible(dict(result.regions), ws), problem.rho_d, sorted(safe), sorted(unsafe),
                         clip=ws)
    for rec in result.steps:
        if rec.status == "kept" or len(rec.plan) < 2:
            continue
        plan = problem.outputs(np.asarray(rec.plan))
        drawn += ax.plot(plan[:, 0], plan[:, 1], "--", color=PLAN_COLOR, lw=0.9, alpha=0.7)
        drawn.append(ax.annotate(f"plan @{rec.time:g}s", plan[0], fontsize=7, color=PLAN_COLOR))
    drawn += ax.plot(result.y[:, 0], result.y[:, 1], "o-", color=EXECUTED_COLOR, ms=3,
                     label=f"executed ({result.plant}), rho = {result.robustness:.3g}")
    if ws is not None:
        ax.set_xlim(ws[0][0], ws[1][0])
        ax.set_ylim(ws[0][1], ws[1][1])
    ax.set_aspect("equal")
    ax.legend(loc="lower left", fontsize=8)
    ax.set_title(f"{scenario.name}: receding horizon, {result.method}, {result.status}", fontsize=10)
    return drawn


def animate_rhc(result, scenario, path, *, fps: int = 4, dpi: int = 90) -> str:
    """Write a GIF with one frame per step (plan, executed path, regions as they appear); returns ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.animation import FuncAnimation, PillowWriter

    fig, ax = plt.subplots(figsize=(6.4, 5))
    try:
        frames = range(len(result.steps) + 1)
        anim = FuncAnimation(fig, lambda k: _frame(ax, result, scenario, k), frames=frames, blit=False)
        anim.save(str(path), writer=PillowWriter(fps=fps), dpi=dpi)
    finally:
        plt.close(fig)
    return str(path)
