"""Static figures of a synthesis problem and its result.

Every function draws on a given ``ax`` (or a new one), returns what it drew and never
calls ``plt.show()``.  What a figure shows follows what the outputs are
(:func:`plot_layout`):

* ``"plane"``: two outputs and regions (positions): the output plane with the regions;
* ``"space"``: three outputs and regions: the projections x-y, x-z and y-z, each with the
  regions' projections;
* ``"time"``: one output, or outputs that are not positions (no regions, or more than
  three outputs): ``y_j(t)`` against time, one panel per output, with the thresholds of the
  linear atoms over that output drawn where the formula reads them, and regions as bands.

The path drawn through the samples comes from one function, :func:`output_path`.

A team (:attr:`Problem.team`, :mod:`mtlmilp.team`) is drawn in one agent's output space: the
shared regions once (:func:`world_regions`: not every agent's lifted copy ``r1.goal``, nor the
separation regions ``sep.i.j``), and each agent's own path in its own colour, labelled by its
name (:func:`path_groups`); the pair that comes closest is marked with the ``d``-sided squares
around both agents at that step (two such squares are disjoint exactly when the agents are at
infinity-norm distance ``>= d``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Mapping, Sequence

import numpy as np

from ..geometry import Polytope
from .labels import place_labels

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["PathGroup", "ScenarioPlot", "axis_specs", "closest_approach", "output_path", "path_groups",
           "plot_inputs", "plot_layout", "plot_regions", "plot_scenario", "plot_trajectory", "world_polarity",
           "world_regions"]

SAFE_COLOR = "tab:green"
UNSAFE_COLOR = "tab:red"
OTHER_COLOR = "tab:gray"
TRAJECTORY_COLOR = "tab:blue"
CRITICAL_COLOR = "tab:orange"
THRESHOLD_COLOR = "tab:purple"

#: Projections drawn for three outputs: (horizontal output, vertical output).
SPACE_PROJECTIONS = ((0, 1), (0, 2), (1, 2))

#: Agents' colours (none of the regions' green, red and gray); a larger team samples AGENT_CMAP.
AGENT_COLORS = ("tab:blue", "tab:orange", "tab:purple", "tab:brown", "tab:pink", "tab:olive", "tab:cyan", "navy",
                "goldenrod", "teal")
AGENT_CMAP = "turbo"
#: Step labels ("k") are written on the paths of teams of at most this many agents.
LABELLED_TEAM = 3
#: The ``gid`` of each kind of label: region names and the critical point's text move clear of one another
#: and of the step numbers (:func:`~mtlmilp.plotting.labels.place_labels`).
REGION_LABEL, STEP_LABEL, CRITICAL_LABEL = "region-label", "step-label", "critical-label"


@dataclass(frozen=True)
class PathGroup:
    """One path to draw: an agent of a team (its output columns of the stacked ``y``), or the whole output."""

    name: str | None
    columns: slice
    color: object


def agent_colors(n: int) -> tuple:
    """``n`` distinct colours for the agents of a team."""
    if n <= len(AGENT_COLORS):
        return AGENT_COLORS[:n]
    import matplotlib

    cmap = matplotlib.colormaps[AGENT_CMAP]
    return tuple(cmap(v) for v in np.linspace(0.05, 0.95, n))


def path_groups(problem) -> tuple[PathGroup, ...]:
    """The paths a figure of ``problem`` draws: one per agent of a team (in stacking order), else one."""
    team = getattr(problem, "team", None)
    if team is None:
        return (PathGroup(None, slice(None), TRAJECTORY_COLOR),)
    return tuple(PathGroup(a.name, a.output_slice, c) for a, c in zip(team.agents, agent_colors(len(team.agents))))


def world_regions(problem, regions: Mapping[str, Polytope] | None = None) -> dict[str, Polytope]:
    """The regions to draw, in the space of the drawn outputs.

    For a single system, ``regions`` (default ``problem.regions``) as they are.  For a team, each shared
    region once, in one agent's output space: the first agent's lifted copy ``r1.NAME`` restricted to its
    output columns (so a world changed by events, with every copy changed at once, is drawn as it is);
    the other agents' copies and the separation regions are not drawn.
    """
    regions = problem.regions if regions is None else regions
    team = getattr(problem, "team", None)
    if team is None:
        return dict(regions)
    first = team.agents[0]
    prefix = f"{first.name}."
    out = {}
    for name, poly in regions.items():
        if not name.startswith(prefix):
            continue
        A = poly.A[:, first.output_slice]
        rows = np.any(A != 0, axis=1)
        if not rows.any() or np.any(poly.b[~rows] < 0):  # a row 0 <= b < 0: empty in this agent's space
            continue
        key = name[len(prefix):]
        out[key] = Polytope(A[rows], poly.b[rows], key)
    return out


def world_polarity(problem) -> tuple[set, set]:
    """:func:`mtlmilp.polarity` of the formula, by the names :func:`world_regions` draws.

    A team's shared region is safe (unsafe) when any agent's copy of it is.
    """
    from ..logic import polarity

    safe, unsafe = polarity(problem.formula)
    team = getattr(problem, "team", None)
    if team is None:
        return set(safe), set(unsafe)

    def shared(names):
        return {s for s in map(team.shared_of, names) if s is not None}

    return shared(safe), shared(unsafe)


def drawn_output_names(problem) -> tuple[str, ...]:
    """The names of the drawn outputs: a team's agent's own (``x``, ``y``), else the system's."""
    team = getattr(problem, "team", None)
    return tuple(team.agents[0].output_names) if team is not None else tuple(problem.output_names)


def closest_approach(problem, y) -> tuple[str, str, int, float] | None:
    """``(agent i, agent j, step k, distance)``: the pair of a team that comes closest, in the infinity norm,
    at a sample of the stacked outputs ``y`` (numpy, not the monitor); ``None`` for fewer than two agents."""
    team = getattr(problem, "team", None)
    if team is None or len(team.agents) < 2 or y is None:
        return None
    Y = np.asarray(y, dtype=float)
    parts = np.stack([Y[:, a.output_slice] for a in team.agents])  # (agents, steps, p)
    best = None
    for i in range(len(parts) - 1):
        d = np.abs(parts[i][None] - parts[i + 1:]).max(axis=2)  # (agents after i, steps)
        j, k = np.unravel_index(int(np.argmin(d)), d.shape)
        if best is None or d[j, k] < best[3]:
            best = (team.agents[i].name, team.agents[i + 1 + j].name, int(k), float(d[j, k]))
    return best


def legend_beside(axes, *, fontsize=8, extra=(), ncol: int = 1):
    """The first panel's legend (and the ``extra`` handles) to the right of the rightmost panel of the top row.

    Projections side by side share one legend beyond the last of them, not on the second.
    """
    axes = list(axes)
    handles, labels = axes[0].get_legend_handles_labels()
    for h in extra:
        handles.append(h)
        labels.append(h.get_label())
    if not handles:
        return None
    box = [a.get_position(original=True) for a in axes]  # the grid's cells (an equal aspect shrinks panels)
    top = max(b.y1 for b in box)
    row = [k for k, b in enumerate(box) if b.y1 >= top - 1e-6]
    anchor = axes[max(row, key=lambda k: box[k].x1)]
    return anchor.legend(handles, labels, loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0,
                         fontsize=fontsize, ncol=ncol)


def _new_ax(ax):
    if ax is None:
        import matplotlib.pyplot as plt

        _, ax = plt.subplots()
    return ax


def _clip(poly: Polytope, box) -> Polytope:
    if box is None:
        return poly
    lo, hi = (np.asarray(v, dtype=float) for v in box)
    b = Polytope.box(lo, hi)
    return Polytope(np.vstack([poly.A, b.A]), np.concatenate([poly.b, b.b]), poly.name)


def _outline(poly: Polytope, box) -> np.ndarray | None:
    """Vertices of ``poly`` (clipped to ``box``), or None when empty or unbounded."""
    p = _clip(poly, box)
    if p.is_empty() or not p.is_bounded():
        return None
    return p.vertices()


def _role(name: str, safe, unsafe) -> str:
    if name in unsafe:
        return "unsafe"
    if name in safe:
        return "safe"
    return "other"


def plot_regions(ax, regions: Mapping[str, Polytope], rho_d: float = 0.0, safe: Sequence[str] = (),
                 unsafe: Sequence[str] = (), *, clip=None, labels: bool = True) -> list:
    """Draw each region filled, and dashed its shrunk (safe) or bloated (unsafe) outline.

    Parameters
    ----------
    ax : matplotlib Axes
    regions : dict of str to Polytope
        Two-dimensional (one-dimensional regions are drawn as horizontal bands).
    rho_d : float
        The required robustness: safe regions are shrunk by it, unsafe ones bloated
        (the sets the encodings actually use).
    safe, unsafe : collections of region names
        From :func:`mtlmilp.polarity`; a region in both is drawn as unsafe.
    clip : (lo, hi), optional
        Clip unbounded regions to this box.

    Returns
    -------
    list of matplotlib artists
    """
    from matplotlib.patches import Polygon

    artists = []
    for name, poly in regions.items():
        role = _role(name, safe, unsafe)
        color = {"safe": SAFE_COLOR, "unsafe": UNSAFE_COLOR}.get(role, OTHER_COLOR)
        tight = poly.bloat(rho_d) if role == "unsafe" else poly.shrink(rho_d) if role == "safe" else None
        if poly.dim == 1:
            lo, hi = _clip(poly, clip).bounding_box() if clip is not None else poly.bounding_box()
            artists.append(ax.axhspan(lo[0], hi[0], color=color, alpha=0.25, lw=0, label=name if labels else None))
            if labels and np.isfinite(lo[0]) and np.isfinite(hi[0]):
                artists.append(ax.annotate(name, (0.01, 0.5 * (lo[0] + hi[0])), xycoords=("axes fraction", "data"),
                                           va="center", fontsize=9, gid=REGION_LABEL))
            if tight is not None and rho_d:
                t_lo, t_hi = tight.bounding_box() if not tight.is_empty() else (None, None)
                if t_lo is not None and t_hi is not None:
                    for v in (t_lo[0], t_hi[0]):
                        if np.isfinite(v):
                            artists.append(ax.axhline(v, color=color, ls="--", lw=1))
            continue
        if poly.dim != 2:
            continue
        verts = _outline(poly, clip)
        if verts is None:
            continue
        artists.append(ax.add_patch(Polygon(verts, closed=True, facecolor=color, alpha=0.3, edgecolor=color,
                                            lw=1.2, label=name if labels else None)))
        if labels:
            c = verts.mean(axis=0)
            artists.append(ax.annotate(name, c, ha="center", va="center", fontsize=9, color="black", gid=REGION_LABEL))
        if tight is not None and rho_d:
            tv = _outline(tight, clip)
            if tv is not None:
                artists.append(ax.add_patch(Polygon(tv, closed=True, fill=False, edgecolor=color, ls="--", lw=1.0)))
    return artists


@dataclass
class ScenarioPlot:
    """What :func:`plot_scenario` drew (python-control's habit: one object back, nothing shown).

    Attributes
    ----------
    figure : matplotlib Figure
    axes : tuple of Axes
        One per panel (one for ``"plane"``; three projections for ``"space"``; one per output for ``"time"``).
    specs : tuple
        Per axes, what its two axes show: ``(i, j)`` outputs, or ``("t", j)`` output ``j`` over time.
    layout : str
        ``"plane"``, ``"space"`` or ``"time"`` (see :func:`plot_layout`).
    artists : list
        Every artist drawn.
    paths : dict
        A team's figure: each agent's name -> its path line on every panel (a tuple, in the order of
        ``axes``); empty for a single system.
    """

    figure: Figure
    axes: tuple
    specs: tuple
    layout: str
    artists: list = field(default_factory=list)
    paths: dict = field(default_factory=dict)


def plot_layout(problem) -> str:
    """``"plane"``, ``"space"`` or ``"time"``: how the outputs of ``problem`` are drawn.

    Regions live in the output space, so a problem with regions and two or three outputs
    has positions; anything else (one output, only linear atoms such as ``T >= 21``, or more
    than three outputs) is drawn against time.
    """
    team = getattr(problem, "team", None)
    if team is not None:  # one agent's output space, shared by every agent
        p = team.n_outputs_per_agent
        located = bool(world_regions(problem)) or team.separation is not None
    else:
        p, located = problem.system.n_outputs, bool(problem.regions)
    if located and p == 2:
        return "plane"
    if located and p == 3:
        return "space"
    return "time"


def axis_specs(problem) -> tuple:
    """Per panel of :func:`plot_layout`, the pair it shows: ``(i, j)`` outputs or ``("t", j)``."""
    layout = plot_layout(problem)
    if layout == "plane":
        return ((0, 1),)
    if layout == "space":
        return SPACE_PROJECTIONS
    return tuple(("t", j) for j in range(len(drawn_output_names(problem))))


def output_path(result, problem=None) -> tuple[np.ndarray, np.ndarray] | None:
    """The output path to draw through the samples of ``result``: times (s) and outputs, one row per point.

    With ``problem``, the system's true path between samples
    (:func:`mtlmilp.systems.intersample.output_path`: the exact zero-order-hold curve, or straight
    chords for a system known only in discrete time); else the samples themselves
    (``result.t``, ``result.y``).  ``None`` without a trajectory.
    """
    if result is None or getattr(result, "y", None) is None:
        return None
    Y = np.asarray(result.y, dtype=float)
    t = np.asarray(result.t, dtype=float) if getattr(result, "t", None) is not None else np.arange(len(Y)) * result.dt
    if problem is not None and getattr(result, "x", None) is not None and getattr(result, "u", None) is not None:
        from ..errors import MtlMilpError
        from ..systems.intersample import output_path as true_path

        try:
            path = true_path(problem.continuous_system, result.x, result.u, Y)
        except MtlMilpError:
            return t, Y
        if path.n_intervals:
            return t[0] + path.times(), path.points()
    return t, Y


def _coords(spec, t: np.ndarray, Y: np.ndarray):
    """The (horizontal, vertical) coordinates of points for a panel ``spec``."""
    a, b = spec
    return (t if a == "t" else Y[:, a]), Y[:, b]


def _label_axes(ax, spec, names) -> None:
    a, b = spec
    ax.set_xlabel("t [s]" if a == "t" else names[a])
    ax.set_ylabel(names[b])


def _projected_outline(poly: Polytope, dims, box) -> np.ndarray | None:
    """Vertices (counter-clockwise) of the projection of ``poly`` (clipped to ``box``) onto outputs ``dims``."""
    p = _clip(poly, box)
    if p.is_empty() or not p.is_bounded():
        return None
    if p.dim == 2 and tuple(dims) == (0, 1):
        return p.vertices()
    import itertools

    pts = []
    for rows in itertools.combinations(range(p.n_faces), p.dim):
        M = p.A[list(rows)]
        if abs(np.linalg.det(M)) < 1e-12:
            continue
        v = np.linalg.solve(M, p.b[list(rows)])
        if np.all(p.A @ v - p.b <= 1e-9):
            pts.append(v[list(dims)])
    if len(pts) < 3:
        return None
    P = np.unique(np.round(np.array(pts), 12), axis=0)
    try:
        from scipy.spatial import ConvexHull

        return P[ConvexHull(P).vertices]
    except Exception:  # noqa: BLE001 - a flat projection (a segment): nothing to fill
        return None


def _region_artists(ax, spec, regions, rho_d, safe, unsafe, clip, labels=True) -> list:
    """Regions on one panel: polygons of their projection, or (over time) bands of their extent."""
    from matplotlib.patches import Polygon

    a, b = spec
    if a != "t" and all(poly.dim == 2 for poly in regions.values()) and (a, b) == (0, 1):
        return plot_regions(ax, regions, rho_d, safe, unsafe, clip=clip, labels=labels)
    artists = []
    for name, poly in regions.items():
        role = _role(name, safe, unsafe)
        color = {"safe": SAFE_COLOR, "unsafe": UNSAFE_COLOR}.get(role, OTHER_COLOR)
        tight = poly.bloat(rho_d) if role == "unsafe" else poly.shrink(rho_d) if role == "safe" else None
        if a == "t":  # the region's extent along output b, over the whole time axis
            shape = _clip(poly, clip)
            if shape.is_empty():
                continue
            lo, hi = shape.bounding_box()
            if not (np.isfinite(lo[b]) and np.isfinite(hi[b])):
                continue
            artists.append(ax.axhspan(lo[b], hi[b], color=color, alpha=0.2, lw=0, label=name if labels else None))
            if labels:
                artists.append(ax.annotate(name, (0.01, 0.5 * (lo[b] + hi[b])), xycoords=("axes fraction", "data"),
                                           va="center", fontsize=8, gid=REGION_LABEL))
            if tight is not None and rho_d and not _clip(tight, clip).is_empty():
                t_lo, t_hi = _clip(tight, clip).bounding_box()
                for v in (t_lo[b], t_hi[b]):
                    if np.isfinite(v):
                        artists.append(ax.axhline(v, color=color, ls="--", lw=0.8))
            continue
        verts = _projected_outline(poly, (a, b), clip)
        if verts is None:
            continue
        artists.append(ax.add_patch(Polygon(verts, closed=True, facecolor=color, alpha=0.25, edgecolor=color,
                                            lw=1.0, label=name if labels else None)))
        if labels:
            artists.append(ax.annotate(name, verts.mean(axis=0), ha="center", va="center", fontsize=8, gid=REGION_LABEL))
        if tight is not None and rho_d:
            tv = _projected_outline(tight, (a, b), clip)
            if tv is not None:
                artists.append(ax.add_patch(Polygon(tv, closed=True, fill=False, edgecolor=color, ls="--", lw=0.9)))
    return artists


def atom_steps(problem) -> dict:
    """Every atom of the NNF and the steps ``0 .. N`` at which the formula reads it (a boolean mask each).

    From :func:`mtlmilp.logic.instances.reachable_atom_steps`; used to draw a threshold only where
    it is required.
    """
    from ..logic.instances import reachable_atom_steps

    N = problem.horizon_steps
    out = {}
    for atom, steps in reachable_atom_steps(problem.normal_form, problem.dt, N).items():
        mask = np.zeros(N + 1, bool)
        mask[sorted(steps)] = True
        out[atom] = mask
    return out


def _runs(mask: np.ndarray):
    """(first, last) index of each run of True in ``mask``."""
    idx = np.flatnonzero(mask)
    if not len(idx):
        return []
    breaks = np.flatnonzero(np.diff(idx) > 1)
    starts = np.concatenate([[idx[0]], idx[breaks + 1]])
    ends = np.concatenate([idx[breaks], [idx[-1]]])
    return list(zip(starts, ends))


def _threshold_artists(ax, j, problem) -> list:
    """On the panel of output ``j`` (an index, or a signal name such as ``"u0"``) over time: each
    linear atom over it alone, as its threshold line (solid) and the threshold tightened by ``rho_d``
    (dashed), where the formula reads the atom."""
    from ..logic import LinearPredicate

    name = problem.output_names[j] if isinstance(j, (int, np.integer)) else j
    dt, rho = problem.dt, problem.rho_d
    artists = []
    labelled = set()
    for atom, mask in atom_steps(problem).items():
        if not isinstance(atom, LinearPredicate) or set(atom.names) != {name}:
            continue
        coeff = sum(c for _, c in atom.terms)
        if coeff == 0:
            continue
        level, tight = atom.bound / coeff, (atom.bound - rho) / coeff
        text = f"{name} {'<' if coeff > 0 else '>'}{'' if atom.strict else '='} {level:g}"
        for first, last in _runs(mask):
            t0, t1 = first * dt, max(last, first) * dt
            if t1 == t0:  # one step: a short tick
                t0, t1 = t0 - 0.25 * dt, t1 + 0.25 * dt
            artists.append(ax.hlines(level, t0, t1, color=THRESHOLD_COLOR, lw=1.6,
                                     label=text if text not in labelled else None))
            if rho:
                artists.append(ax.hlines(tight, t0, t1, color=THRESHOLD_COLOR, lw=0.9, ls="--"))
            if text not in labelled:  # at the start of its first segment, inside the axes
                artists.append(ax.annotate(text, (t0, level), xytext=(2, 2), textcoords="offset points",
                                           fontsize=7, color=THRESHOLD_COLOR))
            labelled.add(text)
    return artists


def _critical_point(result):
    crit = getattr(result, "critical", None)
    if crit is None or result.y is None or not 0 <= crit.step < len(result.y):
        return None
    return crit, np.asarray(result.y)[crit.step]


def _draw_path(ax, spec, t, Y, t_path, Y_path, *, color, label, label_every: int) -> list:
    """One path on one panel: the line through ``(t_path, Y_path)``, a marker per sample, a square at the
    start and ``k`` written at every ``label_every``-th sample (and the last)."""
    px, py = _coords(spec, t, Y)
    lx, ly = _coords(spec, t_path, Y_path)
    artists = list(ax.plot(lx, ly, "-", color=color, lw=1.2, label=label))
    artists += ax.plot(px, py, "o", color=color, ms=3)
    artists += ax.plot(px[:1], py[:1], "s", color=color, ms=7)
    if label_every:
        ks = sorted(set(range(0, len(Y), label_every)) | {len(Y) - 1})
        for k in ks:
            artists.append(ax.annotate(str(k), (px[k], py[k]), xytext=(3, 3), textcoords="offset points",
                                       fontsize=7, color=color, gid=STEP_LABEL))
    return artists


def _team_paths(ax, spec, result, problem, groups, *, label_every: int, separation: str | None) -> tuple[list, dict]:
    """Every agent's path in its colour (label: its name), its critical point, and the separation mark.

    Returns the artists and, per agent, its path line on this panel.
    """
    path = output_path(result, problem)
    if path is None:
        return [], {}
    t_path, Y_path = path
    Y = np.asarray(result.y, dtype=float)
    t = np.asarray(result.t, dtype=float) if result.t is not None else np.arange(len(Y)) * result.dt
    every = label_every if len(groups) <= LABELLED_TEAM else 0
    artists, lines = [], {}
    for g in groups:
        drawn = _draw_path(ax, spec, t, Y[:, g.columns], t_path, Y_path[:, g.columns], color=g.color,
                           label=g.name, label_every=every)
        lines[g.name] = drawn[0]
        artists += drawn
    artists += _team_critical(ax, spec, result, problem, groups, t, Y)
    if separation and spec[0] != "t":
        artists += _separation_artists(ax, spec, result, problem, groups, separation)
    return artists, lines


def _team_critical(ax, spec, result, problem, groups, t, Y) -> list:
    """The critical point on the path of the agent it belongs to (both agents for a separation)."""
    crit = getattr(result, "critical", None)
    if crit is None or not 0 <= crit.step < len(Y):
        return []
    by_name = {g.name: g for g in groups}
    head, _dot, rest = crit.atom.partition(".")
    if head == "sep":
        owners = [by_name[n] for n in rest.split(".") if n in by_name]
    else:
        owners = [by_name[head]] if head in by_name else []
    artists = []
    for n, g in enumerate(owners):
        y = Y[crit.step, g.columns]
        a, b = spec
        at = (t[crit.step] if a == "t" else y[a], y[b])
        artists += ax.plot([at[0]], [at[1]], "*", color=CRITICAL_COLOR, ms=14, mec="black", mew=0.6,
                           label="critical point" if n == 0 else None, zorder=5)
        if n == 0:
            text = f"{'' if crit.safe else '!'}{crit.atom} @ k={crit.step}\nrho={crit.value:.3g}"
            artists.append(ax.annotate(text, at, xytext=(10, -18), textcoords="offset points", fontsize=8,
                                       color=CRITICAL_COLOR, arrowprops=dict(arrowstyle="-", color=CRITICAL_COLOR),
                                       gid=CRITICAL_LABEL))
    return artists


def separation_squares(ax, spec, points, colors, d: float, *, ls="--", lw=1.0) -> list:
    """A ``d``-sided square around each point (outputs ``spec``): two are disjoint iff the points are at
    infinity-norm distance ``>= d``."""
    from matplotlib.patches import Rectangle

    a, b = spec
    return [ax.add_patch(Rectangle((y[a] - d / 2, y[b] - d / 2), d, d, fill=False, edgecolor=c, ls=ls, lw=lw))
            for y, c in zip(points, colors)]


def _separation_artists(ax, spec, result, problem, groups, which: str) -> list:
    """The pair to show (``"closest"``: the closest approach at the samples; ``"critical"``: the critical
    separation when the witness is one, else the closest), with its squares and distance."""
    team = problem.team
    if team.separation is None or len(groups) < 2:
        return []
    Y = np.asarray(result.y, dtype=float)
    crit = getattr(result, "critical", None)
    pick = None
    if which == "critical" and crit is not None and crit.atom.startswith("sep.") and 0 <= crit.step < len(Y):
        i, j = crit.atom.split(".")[1:3]
        ci, cj = team.agent(i).output_slice, team.agent(j).output_slice
        pick = (i, j, crit.step, float(np.abs(Y[crit.step, ci] - Y[crit.step, cj]).max()))
    if pick is None:
        pick = closest_approach(problem, Y)
    if pick is None:
        return []
    i, j, k, dist = pick
    by_name = {g.name: g for g in groups}
    gi, gj = by_name[i], by_name[j]
    yi, yj = Y[k, gi.columns], Y[k, gj.columns]
    a, b = spec
    artists = separation_squares(ax, spec, (yi, yj), (gi.color, gj.color), team.separation)
    artists += ax.plot([yi[a], yj[a]], [yi[b], yj[b]], ":", color="black", lw=1.0,
                       label=f"closest: {i}-{j} at k={k}, {dist:.3g} (d = {team.separation:g})")
    return artists


def plot_trajectory(ax, result, *, label_every: int = 4, label: str | None = "trajectory",
                    color: str = TRAJECTORY_COLOR, spec=None, output_names: Sequence[str] | None = None,
                    problem=None) -> list:
    """Draw the output trajectory with a marker per step, step labels, and the critical point.

    Parameters
    ----------
    ax : matplotlib Axes
    result : SynthesisResult
        With ``y`` (and ``critical``); nothing is drawn without a trajectory.
    label_every : int
        Write ``k`` next to every ``label_every``-th step (and the last one); 0 for none.
    spec : tuple, optional
        What the panel shows: ``(i, j)`` outputs ``i`` and ``j``, or ``("t", j)`` output ``j`` over
        time (see :func:`axis_specs`).  Default: ``("t", 0)`` for one output, else ``(0, 1)``.
    output_names : sequence of str, optional
        With them, the critical point of a linear atom is marked only on the panels of the
        outputs it reads (``T >= 20`` not on the panel of ``H``).
    problem : Problem, optional
        With it the line between the markers is the true path between samples (:func:`output_path`).

    Returns
    -------
    list of matplotlib artists
    """
    path = output_path(result, problem)
    if path is None:
        return []
    t_path, Y_path = path
    Y = np.asarray(result.y)
    t = np.asarray(result.t) if result.t is not None else np.arange(len(Y)) * result.dt
    if spec is None:
        spec = ("t", 0) if Y.shape[1] == 1 else (0, 1)
    artists = _draw_path(ax, spec, t, Y, t_path, Y_path, color=color, label=label, label_every=label_every)
    cp = _critical_point(result)
    if cp is not None and output_names is not None and spec[0] == "t":
        reads = getattr(cp[0].node, "names", None)  # a linear atom: the outputs it reads
        if reads is not None and output_names[spec[1]] not in reads:
            cp = None
    if cp is not None:
        crit, y = cp
        a, b = spec
        at = (t[crit.step] if a == "t" else y[a], y[b])
        artists += ax.plot([at[0]], [at[1]], "*", color=CRITICAL_COLOR, ms=14, mec="black", mew=0.6,
                           label="critical point", zorder=5)
        text = f"{'' if crit.safe else '!'}{crit.atom} @ k={crit.step}\nrho={crit.value:.3g}"
        artists.append(ax.annotate(text, at, xytext=(10, -18), textcoords="offset points", fontsize=8,
                                   color=CRITICAL_COLOR, arrowprops=dict(arrowstyle="-", color=CRITICAL_COLOR),
                                       gid=CRITICAL_LABEL))
    return artists


def panel_axes(ax, specs, *, figsize=None) -> tuple:
    """One Axes per panel: new ones, the given sequence, or the area of one given Axes split up.

    A single ``ax`` for a layout with several panels is replaced by a grid in its place
    (side by side for projections, stacked for outputs over time).
    """
    import matplotlib.pyplot as plt

    n = len(specs)
    time_stack = specs[0][0] == "t"
    rows, cols = (n, 1) if time_stack else (1, n)
    if ax is None:
        size = figsize or ((7, 2.2 + 1.6 * n) if time_stack else (4.2 * n if n > 1 else 6.4, 4.8))
        fig, grid_axes = plt.subplots(rows, cols, figsize=size, squeeze=False, sharex=time_stack and n > 1)
        return tuple(grid_axes.flat)
    if isinstance(ax, (list, tuple, np.ndarray)):
        given = tuple(np.asarray(ax, dtype=object).flat)
        if len(given) != n:
            raise ValueError(f"this problem is drawn on {n} panels, {len(given)} axes were given")
        return given
    if n == 1:
        return (ax,)
    fig = ax.figure
    grid = ax.get_subplotspec().subgridspec(rows, cols, hspace=0.35 if time_stack else 0.3)
    ax.remove()
    axes: list[Any] = []
    for k in range(n):
        share = axes[0] if (time_stack and axes) else None
        axes.append(fig.add_subplot(grid[k // cols, k % cols], sharex=share))
    return tuple(axes)


def plot_scenario(result_or_none, problem, ax=None, workspace=None, *, title: str | None = None,
                  label_every: int = 4, separation: str | None = "closest") -> ScenarioPlot:
    """The regions with their shrunk/bloated outlines, the thresholds, and the trajectory if any.

    Parameters
    ----------
    result_or_none : SynthesisResult or None
    problem : Problem
    ax : matplotlib Axes or sequence of Axes, optional
        Where to draw: one Axes (split into the panels of :func:`plot_layout` when there are
        several), one Axes per panel, or none (a new figure).
    workspace : (lo, hi), optional
        The plotted output box (for a team: in one agent's output space); default: the finite
        output bounds of the system (of every agent), else the extent of the regions and the trajectory.
    separation : {"closest", "critical", None}
        A team with a separation: mark the pair that comes closest at the samples (``"critical"``: the
        critical witness's pair when it is a separation) with the ``d``-sided squares around both
        agents at that step; ``None``: no mark.

    Returns
    -------
    ScenarioPlot
        For a team, :attr:`ScenarioPlot.paths` holds each agent's path line.
    """
    if separation not in ("closest", "critical", None):
        raise ValueError(f"separation must be 'closest', 'critical' or None, got {separation!r}")
    safe, unsafe = world_polarity(problem)
    specs = axis_specs(problem)
    layout = plot_layout(problem)
    axes = panel_axes(ax, specs)
    team = getattr(problem, "team", None)
    groups = path_groups(problem)
    if workspace is None:
        lo, hi = (np.asarray(v, dtype=float) for v in problem.system.output_bounds())
        if team is not None:  # the box around every agent's bounds, in one agent's space
            lo = np.min([lo[g.columns] for g in groups], axis=0)
            hi = np.max([hi[g.columns] for g in groups], axis=0)
        if np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)):
            workspace = (lo, hi)
    clip = None if workspace is None else (np.asarray(workspace[0], float), np.asarray(workspace[1], float))
    shown = {}
    for name, poly in world_regions(problem).items():
        if clip is not None and _clip(poly, clip).is_empty():
            continue  # e.g. a placeholder for a region that appears later
        shown[name] = poly
    names = drawn_output_names(problem)
    artists: list = []
    paths: dict = {}
    for k, (axk, spec) in enumerate(zip(axes, specs)):
        artists += _region_artists(axk, spec, shown, problem.rho_d, safe, unsafe, clip, labels=True)
        if team is None:
            if spec[0] == "t":
                artists += _threshold_artists(axk, spec[1], problem)
            artists += plot_trajectory(axk, result_or_none, label_every=label_every, spec=spec, output_names=names,
                                       problem=problem)
        elif result_or_none is not None and getattr(result_or_none, "y", None) is not None:
            drawn, lines = _team_paths(axk, spec, result_or_none, problem, groups, label_every=label_every,
                                       separation=separation)
            artists += drawn
            for name, line in lines.items():
                paths.setdefault(name, []).append(line)
        _label_axes(axk, spec, names)
        a, b = spec
        if a == "t":
            axk.set_xlim(0, problem.horizon_steps * problem.dt)
            if k < len(axes) - 1:
                axk.set_xlabel("")
        elif clip is not None:
            axk.set_xlim(clip[0][a], clip[1][a])
            axk.add_patch(__import__("matplotlib.patches", fromlist=["Rectangle"]).Rectangle(
                (clip[0][a], clip[0][b]), clip[1][a] - clip[0][a], clip[1][b] - clip[0][b], fill=False,
                edgecolor="black", lw=1.0))
        if clip is not None:
            axk.set_ylim(clip[0][b], clip[1][b])
        if a != "t":
            axk.set_aspect("equal", adjustable="box")
        axk.grid(True, lw=0.3, alpha=0.5)
        texts = [t for t in axk.texts if t.get_gid() in (REGION_LABEL, CRITICAL_LABEL)]
        texts.sort(key=lambda t: t.get_gid() != CRITICAL_LABEL)  # the critical point's text first, near its star
        place_labels(axk, texts, fixed=[t for t in axk.texts if t.get_gid() == STEP_LABEL])
    if team is not None and paths:  # the agents by name, outside the map (beyond the last projection)
        legend_beside(axes, fontsize=7 if len(groups) > 8 else 8, ncol=1 + len(groups) // 17)
    if title is None:
        title = problem.name or ""
        if result_or_none is not None:
            r = result_or_none
            cost = "" if r.cost is None else f", J = {r.cost:.4g}"
            rob = "" if r.robustness is None else f", rho = {r.robustness:.3g}"
            if getattr(r, "robustness_continuous", None) is not None:
                rob += f", between samples {r.robustness_continuous:.3g}"
            title = f"{title} ({r.status}{cost}{rob})".strip()
    axes[0].set_title(title, fontsize=10)
    return ScenarioPlot(axes[0].figure, tuple(axes), specs, layout, artists,
                        {name: tuple(lines) for name, lines in paths.items()})


#: Line styles of one agent's inputs (u0, u1, ...), all in the agent's colour.
INPUT_STYLES = ("-", "--", ":", "-.")


def plot_inputs(result, ax=None, problem=None, *, names: Sequence[str] | None = None):
    """The inputs ``u_k`` as steps over time (zero-order hold), with the input bounds dashed.

    A team's inputs are drawn in their agent's colour (:func:`path_groups`, as on the map), one
    line style per input of the agent, and labelled ``r1.u0``, ... (``names`` overrides the labels);
    its input bounds are drawn once each, in gray.

    Returns
    -------
    matplotlib Axes
    """
    ax = _new_ax(ax)
    if result is None or result.u is None:
        return ax
    U = np.asarray(result.u)
    t = np.arange(U.shape[0] + 1) * result.dt
    team = getattr(problem, "team", None) if problem is not None else None
    styles: list = [None] * U.shape[1]
    if team is not None:
        for agent, color in zip(team.agents, agent_colors(len(team.agents))):
            for k, j in enumerate(range(*agent.inputs)):
                styles[j] = (color, INPUT_STYLES[k % len(INPUT_STYLES)], f"{agent.name}.u{k}")
    bounds_drawn = set()
    for j in range(U.shape[1]):
        label = names[j] if names else (styles[j][2] if styles[j] else f"u{j}")
        style = {} if styles[j] is None else {"color": styles[j][0], "ls": styles[j][1]}
        line, = ax.step(t, np.append(U[:, j], U[-1, j]) if len(U) else [], where="post", label=label, **style)
        if problem is not None:
            for bound in (problem.system.input_lower[j], problem.system.input_upper[j]):
                if not np.isfinite(bound):
                    continue
                if team is None:
                    ax.axhline(bound, color=line.get_color(), ls="--", lw=0.8)
                elif bound not in bounds_drawn:
                    bounds_drawn.add(bound)
                    ax.axhline(bound, color="0.5", ls="--", lw=0.8)
            if problem.uses_inputs and j < len(problem.input_names):  # predicates on inputs: u0 <= 0.5
                _threshold_artists(ax, problem.input_names[j], problem)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("input")
    ax.legend(fontsize=8)
    ax.grid(True, lw=0.3, alpha=0.5)
    return ax
