"""Animations and receding-horizon figures: a GIF of a solved plan, and a summary and a GIF of a run.

:func:`animate_result` moves the system (every agent of a team, each in its colour) along a
solved plan.  :func:`plot_rhc` and :func:`animate_rhc` take a
:class:`~mtlmilp.control.RecedingHorizonResult` and its scenario, and draw on
the panels :func:`~mtlmilp.plotting.trajectory.plot_layout` picks for its outputs (the
output plane, three projections, or each output over time).  The regions drawn at step
``i`` are the ones known then (the scenario's events up to ``i dt``); placeholders of
regions not (yet) present lie outside the workspace and are not drawn.  Legends sit
outside the axes, so that they never cover the map.  A team is drawn in one agent's output
space: the shared regions once, each agent's executed path and plans in its own colour
(:func:`~mtlmilp.plotting.trajectory.path_groups`).
"""

from __future__ import annotations

import numpy as np

from .trajectory import (
    ScenarioPlot, _coords, _label_axes, _region_artists, _threshold_artists, axis_specs, drawn_output_names,
    output_path, panel_axes, path_groups, separation_squares, world_polarity, world_regions,
)

__all__ = ["animate_result", "animate_rhc", "plot_rhc"]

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
    """The regions (a team's shared ones once), thresholds over time for a single system, axis labels."""
    safe, unsafe = world_polarity(problem)
    world = _visible(world_regions(problem, regions), ws)
    drawn = []
    for ax, spec in zip(axes, specs):
        drawn += _region_artists(ax, spec, world, problem.rho_d, sorted(safe), sorted(unsafe), ws)
        if spec[0] == "t" and problem.team is None:
            drawn += _threshold_artists(ax, spec[1], problem)
        _label_axes(ax, spec, drawn_output_names(problem))
        ax.grid(True, lw=0.3, alpha=0.5)
    return drawn


def _executed_style(group, what: str):
    """(colour, label) of a single system's executed path / plan, or of one agent's."""
    if group.name is None:
        return (EXECUTED_COLOR, what) if what == "executed" else (PLAN_COLOR, what)
    return group.color, (group.name if what == "executed" else None)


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
        for g in path_groups(problem):
            cols = g.columns
            color, label = _executed_style(g, "executed")
            drawn += ax.plot(*_coords(spec, t_exec[upto], y_exec[upto][:, cols]), "-", color=color, lw=1.2,
                             label=label)
            drawn += ax.plot(*_coords(spec, samples_t, samples_y[:, cols]), "o", color=color, ms=3)
            if plan is not None:
                color, _ = _executed_style(g, "plan")
                label = f"plan at step {rec.step}" if g.name is None else None
                drawn += ax.plot(*_coords(spec, plan[0], plan[1][:, cols]), ".--", color=color, ms=3, alpha=0.7,
                                 label=label)
            if g.name is not None:  # where each agent is now, inside its separation square
                here = samples_y[-1, cols]
                drawn += ax.plot(*_coords(spec, samples_t[-1:], here[None]), "o", color=g.color, ms=8, mec="black",
                                 mew=0.5)
                d = problem.team.separation
                if d is not None and spec[0] != "t":
                    drawn += separation_squares(ax, spec, [here], [g.color], d, ls="-", lw=0.8)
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
    groups = path_groups(problem)
    dense = getattr(result, "robustness_continuous", None)
    between = "" if dense is None else f", between samples {dense:.3g}"
    for ax_k, spec in zip(axes, specs):
        _limits(ax_k, spec, ws, problem)
        starts = []
        for n, rec in enumerate(replans):
            path = plan_path(problem, rec, result.dt)
            color = cmap(0.45 + 0.55 * rec.time / end)
            for g in groups:
                c = color if g.name is None else g.color
                drawn += ax_k.plot(*_coords(spec, path[0], path[1][:, g.columns]), "--", color=c, lw=0.9,
                                   alpha=0.8 if g.name is None else 0.35,
                                   label="plans (darker: later)" if n == 0 and g is groups[0] else None)
            if groups[0].name is None:
                starts.append(np.array([c[0] for c in _coords(spec, *path)]))
        if spec[0] != "t" and starts:  # over time, the plan's start is its time already
            for k in _declutter(ax_k, starts):
                drawn.append(ax_k.annotate(f"plan @{replans[k].time:g}s", starts[k], xytext=(3, -9),
                                           textcoords="offset points", fontsize=7, color=PLAN_COLOR))
        for g in groups:
            color = EXECUTED_COLOR if g.name is None else g.color
            label = (f"executed ({result.plant}), rho = {result.robustness:.3g}{between}" if g.name is None
                     else f"{g.name} executed")
            drawn += ax_k.plot(*_coords(spec, t_exec, y_exec[:, g.columns]), "-", color=color, lw=1.2, label=label)
            drawn += ax_k.plot(*_coords(spec, np.asarray(result.t, float), np.asarray(result.y, float)[:, g.columns]),
                               "o", color=color, ms=3)
    _legend_outside(axes[0], fontsize=8)
    rho = "" if groups[0].name is None else f", rho = {result.robustness:.3g}{between}"
    axes[0].set_title(f"{scenario.name}: receding horizon, {result.method}, {result.status}{rho}", fontsize=10)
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


def _position_at(t_path: np.ndarray, Y_path: np.ndarray, t: float) -> np.ndarray:
    """The output on the path at time ``t`` (linear between the path's points)."""
    return np.array([np.interp(t, t_path, Y_path[:, j]) for j in range(Y_path.shape[1])])


class _SolutionFrames:
    """The figure of :func:`animate_result`: the world and the faint paths drawn once, then per frame only
    the driven part of each path, the agents' positions and their separation squares move."""

    def __init__(self, axes, specs, problem, ws, t_path, Y_path):
        from matplotlib.patches import Rectangle

        self.axes, self.specs, self.problem = axes, specs, problem
        self.t_path, self.Y_path = t_path, Y_path
        self.groups = path_groups(problem)
        team = problem.team
        self.d = None if team is None or team.separation is None else team.separation
        _draw_world(axes, specs, problem.regions, problem, ws)
        self.moving = []  # per panel: (group, driven line, marker, square or None)
        for ax, spec in zip(axes, specs):
            panel = []
            for g in self.groups:
                cols = g.columns
                ax.plot(*_coords(spec, t_path, Y_path[:, cols]), "-", color=g.color, lw=0.8, alpha=0.25)
                line, = ax.plot([], [], "-", color=g.color, lw=1.4, label="trajectory" if g.name is None else g.name)
                marker, = ax.plot([], [], "o", color=g.color, ms=8, mec="black", mew=0.5)
                square = None
                if self.d is not None and spec[0] != "t":
                    square = ax.add_patch(Rectangle((0, 0), self.d, self.d, fill=False, edgecolor=g.color, lw=0.8))
                panel.append((g, line, marker, square))
            _limits(ax, spec, ws, problem)
            self.moving.append(panel)
        self.title = axes[0].set_title("", fontsize=9)
        _legend_outside(axes[0], fontsize=7 if len(self.groups) > 8 else 8)

    def show(self, time: float) -> None:
        upto = self.t_path <= time + 1e-9
        for spec, panel in zip(self.specs, self.moving):
            for g, line, marker, square in panel:
                Y = self.Y_path[:, g.columns]
                line.set_data(*_coords(spec, self.t_path[upto], Y[upto]))
                y = _position_at(self.t_path, Y, time)
                px, py = _coords(spec, np.array([time]), y[None])
                marker.set_data(px, py)
                if square is not None:
                    square.set_xy((px[0] - self.d / 2, py[0] - self.d / 2))
        self.title.set_text(f"{self.problem.name}: t = {time:.2f} s")


def animate_result(result, problem, path, *, workspace=None, fps: int = 4, dpi: int = 90,
                   substeps: int = 1) -> str:
    """Write a GIF of a solved plan: the system, or every agent of a team, moving along its path.

    Each frame shows the whole path faintly, the part already driven, and where each agent is (for a
    team with a separation ``d``, the ``d``-sided square around each agent: the squares of two agents
    never overlap while they keep their distance).  ``substeps`` frames per sample (the position between
    samples is on the true path, :func:`~mtlmilp.plotting.output_path`).  Returns ``path``.

    Raises
    ------
    ValueError
        ``result`` has no trajectory.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.animation import PillowWriter

    drawn_path = output_path(result, problem)
    if drawn_path is None:
        raise ValueError("the result has no trajectory to animate")
    t_path, Y_path = (np.asarray(a, dtype=float) for a in drawn_path)
    if workspace is None:
        lo, hi = (np.asarray(v, dtype=float) for v in problem.system.output_bounds())
        groups = path_groups(problem)
        lo = np.min([lo[g.columns] for g in groups], axis=0)
        hi = np.max([hi[g.columns] for g in groups], axis=0)
        workspace = (lo, hi) if np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)) else None
    specs = axis_specs(problem)
    axes = panel_axes(None, specs)
    fig = axes[0].figure
    width, height = fig.get_size_inches()
    fig.set_size_inches(width + 2.2, height)
    fig.subplots_adjust(left=0.1, right=0.72, top=0.9, bottom=0.14)
    substeps = max(int(substeps), 1)
    times = t_path[0] + np.arange(problem.horizon_steps * substeps + 1) * problem.dt / substeps
    try:
        frames = _SolutionFrames(axes, specs, problem, workspace, t_path, Y_path)
        writer = PillowWriter(fps=fps * substeps)
        with writer.saving(fig, str(path), dpi):  # one draw per frame (FuncAnimation draws each twice)
            for time in times:
                frames.show(float(time))
                writer.grab_frame()
    finally:
        plt.close(fig)
    return str(path)
