"""Animations and receding-horizon figures: a GIF of a solved plan, and a summary and a GIF of a run.

:func:`animate_result` moves the system (every agent of a team, each in its colour) along a
solved plan.  :func:`plot_rhc` and :func:`animate_rhc` take a
:class:`~mtlmilp.control.RecedingHorizonResult` and its scenario, and draw on
the panels :func:`~mtlmilp.plotting.trajectory.plot_layout` picks for its outputs (the
output plane, three projections, or each output over time).  The regions drawn at step
``i`` are the ones known then (the run's ``region_schedule``, else the scenario's events up to
``i dt``); placeholders of regions not (yet) present lie outside the workspace and are not drawn.
The static summary shows every region's history (:func:`region_history`: ghosts where a region
was, "appears at t" / "gone at t" labels) and, below it, each world of the run with the plans made
in it (:func:`world_epochs`).  Legends sit
outside the axes, so that they never cover the map.  A team is drawn in one agent's output
space: the shared regions once, each agent's executed path and plans in its own colour
(:func:`~mtlmilp.plotting.trajectory.path_groups`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..geometry import Polytope
from .labels import place_labels
from .trajectory import (
    REGION_LABEL, SAFE_COLOR, UNSAFE_COLOR, ScenarioPlot, _clip, _coords, _label_axes, _region_artists, _role, _threshold_artists,
    axis_specs, drawn_output_names, legend_beside, output_path, panel_axes, path_groups, separation_squares,
    world_polarity, world_regions,
)

__all__ = ["RegionSpan", "animate_result", "animate_rhc", "plot_rhc", "region_history", "world_epochs"]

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
    """The regions the controller knew at ``step``: the run's own record, else the scenario's events."""
    schedule = getattr(result, "region_schedule", None)
    if schedule is not None:
        return schedule.regions_at(step)
    if hasattr(scenario, "regions_at"):
        return scenario.regions_at(step * result.dt)
    return dict(result.regions)


def _world(result, scenario, step: int) -> dict:
    """The drawn regions at ``step`` (a team's shared ones once; absent ones, outside the workspace, left out)."""
    return _visible(world_regions(scenario.problem, _regions_at(result, scenario, step)),
                    getattr(scenario, "workspace", None))


@dataclass(frozen=True)
class RegionSpan:
    """One version of a region during a run: ``polytope`` from step ``start`` to step ``stop`` (exclusive).

    ``label`` says when ("crate: appears at 2 s, gone at 5 s", "dropoff: until 4 s");
    ``current`` is True for the version that lasts to the end of the run (others are drawn as ghosts).
    """

    name: str
    polytope: Polytope
    start: int
    stop: int
    label: str
    current: bool


def _n_worlds(result) -> int:
    return max(len(result.steps), 1)


def region_history(result, scenario) -> list[RegionSpan]:
    """Every version of every drawn region over the run, in order of region and time.

    From the world the controller knew at each step (``result.region_schedule``, else the scenario's
    events).  A version starting after step 0 "appears at t" (or, after an earlier version, holds
    "from t"); one that ends before the run does is "gone at t" (or, moved, "until t").
    """
    K = _n_worlds(result)
    worlds = [_world(result, scenario, k) for k in range(K)]
    names = list(dict.fromkeys(n for w in worlds for n in w))
    dt = result.dt
    spans = []
    for name in names:
        runs: list[list] = []  # [polytope or None, start, stop]
        for k, w in enumerate(worlds):
            poly = w.get(name)
            if runs and runs[-1][0] == poly:
                runs[-1][2] = k + 1
            else:
                runs.append([poly, k, k + 1])
        for i, (poly, start, stop) in enumerate(runs):
            if poly is None:
                continue
            before = i > 0 and runs[i - 1][0] is not None
            after = i + 1 < len(runs) and runs[i + 1][0] is not None
            when = []
            if start > 0:
                when.append(f"{'from' if before else 'appears at'} {start * dt:g} s")
            if stop < K:
                when.append(f"{'until' if after else 'gone at'} {stop * dt:g} s")
            label = f"{name}: {', '.join(when)}" if when else name
            spans.append(RegionSpan(name, poly, start, stop, label, stop >= K))
    return spans


def world_epochs(result, scenario) -> list[tuple[int, int]]:
    """``[(start, stop)]``: the runs of steps with one world (a change of any drawn region starts a new one)."""
    K = _n_worlds(result)
    worlds = [_world(result, scenario, k) for k in range(K)]
    epochs, start = [], 0
    for k in range(1, K):
        if worlds[k] != worlds[k - 1]:
            epochs.append((start, k))
            start = k
    epochs.append((start, K))
    return epochs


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


def _legend_outside(axes, fontsize=7):
    """The legend of the first panel to the right of all panels (never over the map, nor over a projection)."""
    return legend_beside(axes, fontsize=fontsize)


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
        place_labels(ax, [t for t in ax.texts if t.get_gid() == REGION_LABEL])
    extra = f", {rec.fallback}" if rec.fallback else ""
    changed = f", new: {', '.join(rec.regions_changed)}" if rec.regions_changed else ""
    axes[0].set_title(f"t = {rec.time:.1f} s  step {rec.step}: {rec.status}{extra}{changed}", fontsize=9)
    _legend_outside(axes)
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


#: At most this many panels of "the world as it was" below a receding-horizon summary, this many to a row.
MAX_EPOCH_PANELS = 8
EPOCH_COLUMNS = 4
GHOST_ALPHA = 0.08
#: Region labels sit on a faint white box: readable over a path or a plan.
LABEL_BOX = dict(boxstyle="round,pad=0.15", facecolor="white", alpha=0.6, lw=0)


def _span_artists(ax, spec, span: RegionSpan, problem, ws, dt: float, *, label=True, fontsize=8) -> tuple[list, list]:
    """One version of a region on a panel: filled (``span.current``) or as a ghost (dashed, hatched, faint).

    On a panel over time the region is a band over its own time span only.  Returns (artists, labels).
    """
    from matplotlib.patches import Rectangle

    safe, unsafe = world_polarity(problem)
    a, b = spec
    labels = []
    if a == "t":
        role = _role(span.name, safe, unsafe)
        color = {"safe": SAFE_COLOR, "unsafe": UNSAFE_COLOR}.get(role, "tab:gray")
        shape = _clip(span.polytope, ws)
        if shape.is_empty():
            return [], []
        lo, hi = shape.bounding_box()
        if not (np.isfinite(lo[b]) and np.isfinite(hi[b])):
            return [], []
        t0, t1 = span.start * dt, (problem.horizon_steps * dt if span.current else span.stop * dt)
        artists = [ax.add_patch(Rectangle((t0, lo[b]), t1 - t0, hi[b] - lo[b], facecolor=color, alpha=0.2, lw=0))]
        if label:
            labels.append(ax.annotate(span.label, (t0, 0.5 * (lo[b] + hi[b])), xytext=(2, 0),
                                      textcoords="offset points", va="center", fontsize=fontsize - 1))
        return artists, labels
    artists = _region_artists(ax, spec, {span.name: span.polytope}, problem.rho_d, sorted(safe), sorted(unsafe), ws,
                              labels=False)
    for art in artists:  # the current version in the legend by its name; a ghost by the legend's "where a region was"
        if hasattr(art, "get_fill") and art.get_fill():
            art.set_label(span.name if span.current else f"_{span.name} (ghost)")
    if not span.current:
        for art in artists:
            if hasattr(art, "set_hatch"):
                art.set_linestyle("--")
                art.set_hatch("///" if art.get_fill() else None)
                if art.get_fill():
                    art.set_alpha(GHOST_ALPHA)
            art.set_gid("ghost")
    verts = [art.get_xy() for art in artists if hasattr(art, "get_xy") and art.get_fill()]
    if label and verts:
        centre = np.asarray(verts[0], float)[:-1].mean(axis=0)
        labels.append(ax.annotate(span.label, centre, ha="center", va="center", fontsize=fontsize,
                                  color="black" if span.current else "0.35", bbox=LABEL_BOX))
    return artists, labels


def _rhc_axes(ax, specs, n_epochs: int):
    """(summary panels, epoch panels): the summary on top, the worlds as they were in rows below."""
    import matplotlib.pyplot as plt

    if isinstance(ax, (list, tuple, np.ndarray)):
        axes = tuple(np.asarray(ax, dtype=object).flat)
        if len(axes) == len(specs):
            return axes, ()
        if len(axes) == len(specs) + n_epochs:
            return axes[:len(specs)], axes[len(specs):]
        raise ValueError(f"this run is drawn on {len(specs)} panels (and {n_epochs} of the world as it was), "
                         f"{len(axes)} axes were given")
    if not n_epochs or ax is not None:  # one given Axes: the summary on it, as before (the caller lays out)
        return panel_axes(ax, specs), ()
    cols = min(n_epochs, EPOCH_COLUMNS)
    rows = math.ceil(n_epochs / cols)
    ratios = [2.4 if len(specs) == 1 else 1.6, 1.0 * rows]
    width = max(7.0, 4.2 * len(specs) if specs[0][0] != "t" else 7.0, 2.6 * cols)
    fig = plt.figure(figsize=(width, 5.2 + 2.6 * rows))
    grid = fig.add_gridspec(2, 1, height_ratios=ratios, hspace=0.3)
    top = panel_axes(fig.add_subplot(grid[0]), specs)
    below = grid[1].subgridspec(rows, cols, wspace=0.25, hspace=0.5)
    return top, tuple(fig.add_subplot(below[i // cols, i % cols]) for i in range(n_epochs))


def _draw_plans(ax, spec, problem, result, replans, groups, cmap, end, drawn, *, legend=True):
    starts = []
    for n, rec in enumerate(replans):
        path = plan_path(problem, rec, result.dt)
        color = cmap(0.45 + 0.55 * rec.time / end)
        for g in groups:
            c = color if g.name is None else g.color
            drawn += ax.plot(*_coords(spec, path[0], path[1][:, g.columns]), "--", color=c, lw=0.9,
                             alpha=0.8 if g.name is None else 0.35,
                             label="plans (darker: later)" if legend and n == 0 and g is groups[0] else None)
        if groups[0].name is None:
            starts.append(np.array([c[0] for c in _coords(spec, *path)]))
    return starts


def _draw_executed(ax, spec, result, groups, drawn, *, until=None, label=True, between=""):
    t_exec, y_exec = executed_path(result)
    t_s, y_s = np.asarray(result.t, float), np.asarray(result.y, float)
    if until is not None:
        keep, keep_s = t_exec <= until + 1e-9, t_s <= until + 1e-9
        t_exec, y_exec, t_s, y_s = t_exec[keep], y_exec[keep], t_s[keep_s], y_s[keep_s]
    for g in groups:
        color = EXECUTED_COLOR if g.name is None else g.color
        text = None
        if label:
            text = (f"executed ({result.plant}), rho = {result.robustness:.3g}{between}" if g.name is None
                    else f"{g.name} executed")
        drawn += ax.plot(*_coords(spec, t_exec, y_exec[:, g.columns]), "-", color=color, lw=1.2, label=text)
        drawn += ax.plot(*_coords(spec, t_s, y_s[:, g.columns]), "o", color=color, ms=3)


def plot_rhc(result, scenario, ax=None) -> ScenarioPlot:
    """Static summary of a receding-horizon run: every region's history, the executed path, every plan.

    The summary panel (or panels: one per projection) shows each region as it was over the run:
    the version that lasts to the end filled, earlier ones as ghosts (dashed, hatched) where they
    were, each labelled with when it held ("crate: appears at 2 s, gone at 5 s", "dropoff: until
    4 s"; :func:`region_history`).  Plans are coloured by the time they were made (lighter:
    earlier); their "plan @ t" labels are written only where they do not run into one another.

    When the world changed during the run, one small panel per world (:func:`world_epochs`, at
    most :data:`MAX_EPOCH_PANELS`) follows below: the regions as they were then, the plans made
    in that world, and the executed path up to its end, so that each plan is seen against the world
    it was made in (a plan at 3 s may cross an obstacle that only appears at 6 s).

    Parameters
    ----------
    result : RecedingHorizonResult
    scenario : Scenario
    ax : matplotlib Axes or sequence of Axes, optional
        None: a new figure with the summary and the world panels.  One Axes: the summary only,
        on it (split into projections as :func:`~mtlmilp.plotting.plot_scenario` does).  A sequence:
        one Axes per summary panel, and optionally one more per world (:func:`world_epochs`).

    Returns
    -------
    ScenarioPlot
        ``axes``: the summary panels, then the world panels (``specs`` alike).
    """
    import matplotlib

    problem = scenario.problem
    specs = axis_specs(problem)
    ws = getattr(scenario, "workspace", None)
    groups = path_groups(problem)
    replans = [rec for rec in result.steps if rec.status != "kept" and len(rec.plan) >= 2]
    epochs = world_epochs(result, scenario) if result.steps else [(0, 1)]
    map_spec = next((s for s in specs if s[0] != "t"), None)
    shown_epochs = epochs[:MAX_EPOCH_PANELS] if len(epochs) > 1 and map_spec is not None else []
    axes, epoch_axes = _rhc_axes(ax, specs, len(shown_epochs))
    if len(epoch_axes) < len(shown_epochs):
        shown_epochs = []
    cmap = matplotlib.colormaps[PLAN_CMAP]
    end = max(problem.horizon_steps * problem.dt, 1e-9)
    dense = getattr(result, "robustness_continuous", None)
    between = "" if dense is None else f", between samples {dense:.3g}"
    history = region_history(result, scenario) if result.steps else [
        RegionSpan(n, p, 0, 1, n, True) for n, p in _visible(world_regions(problem, result.regions), ws).items()]
    names = drawn_output_names(problem)
    drawn: list = []
    for ax_k, spec in zip(axes, specs):
        labels = []
        for span in sorted(history, key=lambda h: h.current):  # ghosts below the current world
            art, lab = _span_artists(ax_k, spec, span, problem, ws, result.dt)
            drawn += art + lab
            labels += lab
        if spec[0] == "t" and problem.team is None:
            drawn += _threshold_artists(ax_k, spec[1], problem)
        _label_axes(ax_k, spec, names)
        ax_k.grid(True, lw=0.3, alpha=0.5)
        _limits(ax_k, spec, ws, problem)
        starts = _draw_plans(ax_k, spec, problem, result, replans, groups, cmap, end, drawn)
        plan_labels = []
        if spec[0] != "t" and starts:  # over time, the plan's start is its time already
            for k in _declutter(ax_k, starts):
                plan_labels.append(ax_k.annotate(f"plan @{replans[k].time:g}s", starts[k], xytext=(3, -9),
                                                 textcoords="offset points", fontsize=7, color=PLAN_COLOR))
            drawn += plan_labels
        _draw_executed(ax_k, spec, result, groups, drawn, between=between)
        place_labels(ax_k, labels + plan_labels)
    extra = []
    if any(not h.current for h in history):  # the ghosts' style, once
        from matplotlib.patches import Patch

        extra.append(Patch(facecolor="none", edgecolor="0.4", ls="--", hatch="///", label="where a region was"))
    legend_beside(axes, fontsize=8, extra=extra)
    rho = "" if groups[0].name is None else f", rho = {result.robustness:.3g}{between}"
    axes[0].set_title(f"{scenario.name}: receding horizon, {result.method}, {result.status}{rho}", fontsize=10)

    for ax_e, (s0, s1) in zip(epoch_axes, shown_epochs):
        assert map_spec is not None  # shown_epochs is empty without a map panel
        world = _world(result, scenario, s0)
        safe, unsafe = world_polarity(problem)
        drawn += _region_artists(ax_e, map_spec, world, problem.rho_d, sorted(safe), sorted(unsafe), ws, labels=False)
        labels = []
        for name, poly in world.items():
            vs = _clip(poly, ws)
            if vs.is_empty() or not vs.is_bounded():
                continue
            lo, hi = vs.bounding_box()
            centre = 0.5 * (np.asarray(lo)[list(map_spec)] + np.asarray(hi)[list(map_spec)])
            labels.append(ax_e.annotate(name, centre, ha="center", va="center", fontsize=6))
        drawn += labels
        _limits(ax_e, map_spec, ws, problem)
        ax_e.grid(True, lw=0.3, alpha=0.5)
        ax_e.tick_params(labelsize=6)
        made = [rec for rec in replans if s0 <= rec.step < s1]
        _draw_plans(ax_e, map_spec, problem, result, made, groups, cmap, end, drawn, legend=False)
        _draw_executed(ax_e, map_spec, result, groups, drawn, until=s1 * result.dt, label=False)
        stop = f"{s1 * result.dt:g} s" if s1 < _n_worlds(result) else "end"
        plans = ", ".join(f"{rec.time:g}" for rec in made)
        ax_e.set_title(f"world {s0 * result.dt:g} s - {stop}" + (f"\nplans @ {plans} s" if plans else "\nno re-plan"),
                       fontsize=7)
        place_labels(ax_e, labels)
    return ScenarioPlot(axes[0].figure, tuple(axes) + tuple(epoch_axes),
                        tuple(specs) + tuple(map_spec for _ in epoch_axes), "rhc", drawn)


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
            place_labels(ax, [t for t in ax.texts if t.get_gid() == REGION_LABEL])
            self.moving.append(panel)
        self.title = axes[0].set_title("", fontsize=9)
        _legend_outside(axes, fontsize=7 if len(self.groups) > 8 else 8)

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
