"""Receding-horizon figures: a static summary and a GIF of the run, step by step.

Both take a :class:`~mtlmilp.control.RecedingHorizonResult` and its scenario, and draw on
the panels :func:`~mtlmilp.plotting.trajectory.plot_layout` picks for its outputs (the
output plane, three projections, or each output over time).  The regions drawn at step
``i`` are the ones known then (the scenario's events up to ``i dt``); placeholders of
regions not (yet) present lie outside the workspace and are not drawn.  Legends sit
outside the axes, so that they never cover the map.
"""

from __future__ import annotations

import numpy as np

from ..logic import polarity
from .trajectory import ScenarioPlot, _coords, _label_axes, _region_artists, _threshold_artists, axis_specs, panel_axes

__all__ = ["animate_rhc", "plot_rhc"]

EXECUTED_COLOR = "tab:blue"
PLAN_COLOR = "tab:orange"
PLAN_CMAP = "Oranges"

#: Plan labels ("plan @ 3s") closer than this share of the axes' span to one already written are left out.
LABEL_SPACING = 0.06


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


def executed_path(result) -> tuple[np.ndarray, np.ndarray]:
    """The executed output path to draw: times (s) and outputs.

    The true path between samples when the run recorded it (``result.path``: the plant's integrated
    path, or the model's zero-order-hold curve), else the samples of the run.
    """
    path = getattr(result, "path", None)
    if path is not None and path.n_intervals:
        return path.times(), path.points()
    return np.asarray(result.t, float), np.asarray(result.y, float)


def plan_path(problem, rec, dt: float) -> tuple[np.ndarray, np.ndarray] | None:
    """The outputs a step planned, from its measured state on (times ``i dt .. N dt``), or None."""
    plan = np.asarray(rec.plan)
    if not len(plan):
        return None
    Y = problem.outputs(plan)
    return rec.step * dt + np.arange(len(Y)) * dt, Y


def _limits(ax, spec, ws, problem) -> None:
    a, b = spec
    if a == "t":
        ax.set_xlim(0, problem.horizon_steps * problem.dt)
    elif ws is not None:
        ax.set_xlim(ws[0][a], ws[1][a])
    if ws is not None:
        ax.set_ylim(ws[0][b], ws[1][b])
    if a != "t":
        ax.set_aspect("equal")


def _legend_outside(ax, fontsize=7):
    """The legend to the right of the axes (never over the map)."""
    return ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0, fontsize=fontsize)


def _draw_world(axes, specs, regions, problem, ws) -> list:
    safe, unsafe = polarity(problem.formula)
    drawn = []
    for ax, spec in zip(axes, specs):
        drawn += _region_artists(ax, spec, _visible(regions, ws), problem.rho_d, sorted(safe), sorted(unsafe), ws)
        if spec[0] == "t":
            drawn += _threshold_artists(ax, spec[1], problem)
        _label_axes(ax, spec, problem.output_names)
        ax.grid(True, lw=0.3, alpha=0.5)
    return drawn


def _frame(axes, specs, result, scenario, step: int):
    problem = scenario.problem
    ws = getattr(scenario, "workspace", None)
    for ax in axes:
        ax.clear()
    drawn = _draw_world(axes, specs, _regions_at(result, scenario, step), problem, ws)
    rec = result.steps[min(step, len(result.steps) - 1)]
    t_exec, y_exec = executed_path(result)
    upto = t_exec <= step * result.dt + 1e-9  # the path (dense or sampled) up to this step's sample
    samples_t, samples_y = np.asarray(result.t, float)[: step + 1], np.asarray(result.y, float)[: step + 1]
    plan = plan_path(problem, rec, result.dt)
    for ax, spec in zip(axes, specs):
        drawn += ax.plot(*_coords(spec, t_exec[upto], y_exec[upto]), "-", color=EXECUTED_COLOR, lw=1.2,
                         label="executed")
        drawn += ax.plot(*_coords(spec, samples_t, samples_y), "o", color=EXECUTED_COLOR, ms=3)
        if plan is not None:
            drawn += ax.plot(*_coords(spec, *plan), ".--", color=PLAN_COLOR, ms=3, label=f"plan at step {rec.step}")
        _limits(ax, spec, ws, problem)
    extra = f", {rec.fallback}" if rec.fallback else ""
    changed = f", new: {', '.join(rec.regions_changed)}" if rec.regions_changed else ""
    axes[0].set_title(f"t = {rec.time:.1f} s  step {rec.step}: {rec.status}{extra}{changed}", fontsize=9)
    _legend_outside(axes[0])
    return drawn


def _declutter(ax, points, spacing: float = LABEL_SPACING):
    """Indices of ``points`` (data coordinates) to label: each at least ``spacing`` of the axes apart."""
    trans = ax.transAxes.inverted().transform
    placed: list[np.ndarray] = []
    keep = []
    for k, p in enumerate(points):
        q = trans(ax.transData.transform(p))
        if all(np.max(np.abs(q - r)) >= spacing for r in placed):
            placed.append(q)
            keep.append(k)
    return keep


def plot_rhc(result, scenario, ax=None) -> ScenarioPlot:
    """Static summary: final regions, the executed path, and the plan of every step that re-planned.

    Plans are coloured by the time they were made (lighter: earlier); their "plan @ t" labels are
    written only where they do not run into one another.

    Parameters
    ----------
    result : RecedingHorizonResult
    scenario : Scenario
    ax : matplotlib Axes or sequence of Axes, optional
        As for :func:`~mtlmilp.plotting.plot_scenario`.

    Returns
    -------
    ScenarioPlot
    """
    import matplotlib

    problem = scenario.problem
    specs = axis_specs(problem)
    axes = panel_axes(ax, specs)
    ws = getattr(scenario, "workspace", None)
    drawn = _draw_world(axes, specs, dict(result.regions), problem, ws)
    replans = [rec for rec in result.steps if rec.status != "kept" and len(rec.plan) >= 2]
    cmap = matplotlib.colormaps[PLAN_CMAP]
    end = max(problem.horizon_steps * problem.dt, 1e-9)
    t_exec, y_exec = executed_path(result)
    for ax_k, spec in zip(axes, specs):
        _limits(ax_k, spec, ws, problem)
        starts = []
        for n, rec in enumerate(replans):
            path = plan_path(problem, rec, result.dt)
            color = cmap(0.45 + 0.55 * rec.time / end)
            drawn += ax_k.plot(*_coords(spec, *path), "--", color=color, lw=0.9, alpha=0.8,
                               label="plans (darker: later)" if n == 0 else None)
            starts.append(np.array([c[0] for c in _coords(spec, *path)]))
        if spec[0] != "t" and starts:  # over time, the plan's start is its time already
            for k in _declutter(ax_k, starts):
                drawn.append(ax_k.annotate(f"plan @{replans[k].time:g}s", starts[k], xytext=(3, -9),
                                           textcoords="offset points", fontsize=7, color=PLAN_COLOR))
        dense = getattr(result, "robustness_continuous", None)
        between = "" if dense is None else f", between samples {dense:.3g}"
        drawn += ax_k.plot(*_coords(spec, t_exec, y_exec), "-", color=EXECUTED_COLOR, lw=1.2,
                           label=f"executed ({result.plant}), rho = {result.robustness:.3g}{between}")
        drawn += ax_k.plot(*_coords(spec, np.asarray(result.t, float), np.asarray(result.y, float)), "o",
                           color=EXECUTED_COLOR, ms=3)
    _legend_outside(axes[0], fontsize=8)
    axes[0].set_title(f"{scenario.name}: receding horizon, {result.method}, {result.status}", fontsize=10)
    return ScenarioPlot(axes[0].figure, tuple(axes), specs, "rhc", drawn)


def animate_rhc(result, scenario, path, *, fps: int = 4, dpi: int = 90) -> str:
    """Write a GIF with one frame per step (plan, executed path, regions as they appear); returns ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.animation import FuncAnimation, PillowWriter

    specs = axis_specs(scenario.problem)
    axes = panel_axes(None, specs)
    fig = axes[0].figure
    width, height = fig.get_size_inches()
    fig.set_size_inches(width + 2.2, height)  # room for the legend to the right of the axes
    fig.subplots_adjust(left=0.1, right=0.72, top=0.9, bottom=0.14)
    try:
        frames = range(len(result.steps) + 1)
        anim = FuncAnimation(fig, lambda k: _frame(axes, specs, result, scenario, k), frames=frames, blit=False)
        anim.save(str(path), writer=PillowWriter(fps=fps), dpi=dpi)
    finally:
        plt.close(fig)
    return str(path)
