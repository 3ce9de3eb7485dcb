"""Static figures of a synthesis problem and its result.

Every function draws on a given ``ax`` (or a new one), returns what it drew and never
calls ``plt.show()``.  Two-output problems are drawn in the output plane; one-output
problems as the output over time with the regions as horizontal bands.
"""

from __future__ import annotations

from typing import Mapping, Sequence

import numpy as np

from ..geometry import Polytope

__all__ = ["plot_inputs", "plot_regions", "plot_scenario", "plot_trajectory"]

SAFE_COLOR = "tab:green"
UNSAFE_COLOR = "tab:red"
OTHER_COLOR = "tab:gray"
TRAJECTORY_COLOR = "tab:blue"
CRITICAL_COLOR = "tab:orange"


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
                                           va="center", fontsize=9))
            if tight is not None and rho_d:
                t_lo, t_hi = tight.bounding_box() if not tight.is_empty() else (None, None)
                if t_lo is not None:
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
            artists.append(ax.annotate(name, c, ha="center", va="center", fontsize=9, color="black"))
        if tight is not None and rho_d:
            tv = _outline(tight, clip)
            if tv is not None:
                artists.append(ax.add_patch(Polygon(tv, closed=True, fill=False, edgecolor=color, ls="--", lw=1.0)))
    return artists


def _critical_point(result):
    crit = getattr(result, "critical", None)
    if crit is None or result.y is None or not 0 <= crit.step < len(result.y):
        return None
    return crit, np.asarray(result.y)[crit.step]


def plot_trajectory(ax, result, *, label_every: int = 4, label: str | None = "trajectory",
                    color: str = TRAJECTORY_COLOR) -> list:
    """Draw the output trajectory with a marker per step, step labels, and the critical point.

    Parameters
    ----------
    ax : matplotlib Axes
    result : SynthesisResult
        With ``y`` (and ``critical``); nothing is drawn without a trajectory.
    label_every : int
        Write ``k`` next to every ``label_every``-th step (and the last one); 0 for none.

    Returns
    -------
    list of matplotlib artists
    """
    artists = []
    if result is None or getattr(result, "y", None) is None:
        return artists
    Y = np.asarray(result.y)
    t = np.asarray(result.t) if result.t is not None else np.arange(len(Y)) * result.dt
    one_d = Y.shape[1] == 1
    px, py = (t, Y[:, 0]) if one_d else (Y[:, 0], Y[:, 1])
    artists += ax.plot(px, py, "-o", color=color, ms=3, lw=1.2, label=label)
    artists += ax.plot(px[:1], py[:1], "s", color=color, ms=7)
    if label_every:
        ks = sorted(set(range(0, len(Y), label_every)) | {len(Y) - 1})
        for k in ks:
            artists.append(ax.annotate(str(k), (px[k], py[k]), xytext=(3, 3), textcoords="offset points",
                                       fontsize=7, color=color))
    cp = _critical_point(result)
    if cp is not None:
        crit, y = cp
        at = (t[crit.step], y[0]) if one_d else (y[0], y[1])
        artists += ax.plot([at[0]], [at[1]], "*", color=CRITICAL_COLOR, ms=14, mec="black", mew=0.6,
                           label="critical point", zorder=5)
        text = f"{'' if crit.safe else '!'}{crit.atom} @ k={crit.step}\nrho={crit.value:.3g}"
        artists.append(ax.annotate(text, at, xytext=(10, -18), textcoords="offset points", fontsize=8,
                                   color=CRITICAL_COLOR, arrowprops=dict(arrowstyle="-", color=CRITICAL_COLOR)))
    return artists


def plot_scenario(result_or_none, problem, ax=None, workspace=None, *, title: str | None = None,
                  label_every: int = 4):
    """The workspace, the regions with their shrunk/bloated outlines, and the trajectory if any.

    Parameters
    ----------
    result_or_none : SynthesisResult or None
    problem : Problem
    ax : matplotlib Axes, optional
    workspace : (lo, hi), optional
        The plotted output box; default: the finite output bounds of the system, else
        the extent of the regions and the trajectory.

    Returns
    -------
    matplotlib Axes
    """
    ax = _new_ax(ax)
    from ..logic import polarity

    safe, unsafe = polarity(problem.formula)
    p = problem.system.n_outputs
    if workspace is None:
        lo, hi = problem.system.output_bounds()
        if np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)):
            workspace = (np.asarray(lo), np.asarray(hi))
    clip = None if workspace is None else (np.asarray(workspace[0], float), np.asarray(workspace[1], float))
    shown = {}
    for name, poly in problem.regions.items():
        if clip is not None and _clip(poly, clip).is_empty():
            continue  # e.g. a placeholder for a region that appears later
        shown[name] = poly
    plot_regions(ax, shown, problem.rho_d, safe, unsafe, clip=clip)
    plot_trajectory(ax, result_or_none, label_every=label_every)
    names = problem.output_names
    if p == 1:
        ax.set_xlabel("t [s]")
        ax.set_ylabel(names[0])
        ax.set_xlim(0, problem.horizon_steps * problem.dt)
        if clip is not None:
            ax.set_ylim(clip[0][0], clip[1][0])
    else:
        ax.set_xlabel(names[0])
        ax.set_ylabel(names[1])
        if clip is not None:
            ax.set_xlim(clip[0][0], clip[1][0])
            ax.set_ylim(clip[0][1], clip[1][1])
            ax.add_patch(__import__("matplotlib.patches", fromlist=["Rectangle"]).Rectangle(
                clip[0][:2], *(clip[1][:2] - clip[0][:2]), fill=False, edgecolor="black", lw=1.0))
        ax.set_aspect("equal", adjustable="box")
    if title is None:
        title = problem.name or ""
        if result_or_none is not None:
            r = result_or_none
            cost = "" if r.cost is None else f", J = {r.cost:.4g}"
            rob = "" if r.robustness is None else f", rho = {r.robustness:.3g}"
            title = f"{title} ({r.status}{cost}{rob})".strip()
    ax.set_title(title, fontsize=10)
    ax.grid(True, lw=0.3, alpha=0.5)
    return ax


def plot_inputs(result, ax=None, problem=None, *, names: Sequence[str] | None = None):
    """The inputs ``u_k`` as steps over time (zero-order hold), with the input bounds dashed.

    Returns
    -------
    matplotlib Axes
    """
    ax = _new_ax(ax)
    if result is None or result.u is None:
        return ax
    U = np.asarray(result.u)
    t = np.arange(U.shape[0] + 1) * result.dt
    for j in range(U.shape[1]):
        label = names[j] if names else f"u{j}"
        line, = ax.step(t, np.append(U[:, j], U[-1, j]) if len(U) else [], where="post", label=label)
        if problem is not None:
            for bound in (problem.system.input_lower[j], problem.system.input_upper[j]):
                if np.isfinite(bound):
                    ax.axhline(bound, color=line.get_color(), ls="--", lw=0.8)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("input")
    ax.legend(fontsize=8)
    ax.grid(True, lw=0.3, alpha=0.5)
    return ax
